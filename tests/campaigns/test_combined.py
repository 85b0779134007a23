"""Two faults at once: the spec's [[combined]] blocks, the cases they expand into, and their
scores (detection in its own class per fault of the pair, misattributed first alarms, critical
alarms caused by sensor faults), by hand on synthetic records."""

import pytest

from articulation.campaigns import evaluation as ev
from articulation.campaigns import outcome as oc
from articulation.campaigns import scoring as sc
from articulation.campaigns import spec as sp
from articulation.errors import ConfigError
from articulation.simulator.faults import parse_fault

LEVELS = {"warning", "action", "stop"}
DOC = {
    "campaign": {"name": "c", "kind": "monitor", "seeds": [1], "duration_s": 120},
    "drive": {"trip_s": 60},
    "faults": [
        {
            "kind": "sensor_offset",
            "targets": ["pressure.left.chamber1"],
            "severities": ["10bar"],
            "onsets_s": [30],
        },
        {"kind": "bearing_play", "severities": ["action"], "onsets_s": [30]},
    ],
    "combined": [
        {
            "faults": [
                {"kind": "valve_stuck_open", "target": "valve_left", "severity": 1.0},
                {"kind": "sensor_dropout", "target": "angle.primary"},
            ],
            "onsets_s": [30],
        },
        {
            "faults": [
                {"kind": "mount_wear", "target": "mount_left", "severity": "action"},
                {"kind": "sensor_stuck", "target": "imu.front.gyro_z"},
            ],
            "onsets_s": [30],
            "label": "action + stuck",
        },
    ],
    "nominal": {"replicates": 1},
}


def _alarm(t, alarm_id, priority=2):
    return {
        "t_s": t,
        "alarm_id": alarm_id,
        "priority": priority,
        "class": oc.alarm_class(alarm_id),
        "level": oc.wear_level(alarm_id),
    }


def _records():
    """The spec's five cases with hand-made alarm journals (see each comment)."""
    cases = sp.expand_cases(sp.spec_from_dict(DOC))
    assert [c.fault_kind for c in cases] == [
        "sensor_offset",
        "bearing_play",
        "valve_stuck_open + sensor_dropout",
        "mount_wear + sensor_stuck",
        "none",
    ]
    alarms = [
        # a pressure offset judged as a stuck-open valve: misattributed, critical
        [_alarm(35.0, "valve_left.stuck_open", 4)],
        # bearing play flagged in its own class (a warning after an alarm before onset)
        [_alarm(10.0, "mount_left.wear.warning"), _alarm(100.0, "bearing.play.warning")],
        # both faults seen in their own classes; the valve's critical alarm is the valve's
        [_alarm(31.0, "angle_primary.fault", 3), _alarm(32.0, "valve_left.stuck_open", 4)],
        # the gyro's stuck reading raises a critical valve alarm first, then the mount wear
        [_alarm(40.0, "valve_left.stuck_open", 4), _alarm(50.0, "mount_left.lost_motion.action")],
        [_alarm(70.0, "bumper_left.wear.warning")],  # a nominal run's false alarm
    ]
    return [
        {
            "key": sp.case_key(c),
            "status": "ok",
            "case": c.to_dict(),
            "result": {"onset_s": None if c.nominal else 30.0, "alarms": a},
        }
        for c, a in zip(cases, alarms, strict=True)
    ]


def test_a_combined_block_expands_into_one_case_per_vehicle_with_both_faults():
    c = next(c for c in sp.expand_cases(sp.spec_from_dict(DOC)) if c.combined)
    assert c.fault_kind == "valve_stuck_open + sensor_dropout"
    assert c.target == "valve_left + angle.primary"
    assert c.severity_label == "1.0 + default"
    a, b = c.fault_objects()
    assert a == parse_fault("valve_stuck_open:valve_left=1@30s")
    assert b == parse_fault("sensor_dropout:angle.primary@30s")
    assert oc.fault_classes(c.fault_kind) == ("valve", "sensor")
    with pytest.raises(ConfigError, match="two faults"):
        c.fault_object()
    assert sp.case_from_dict(c.to_dict()) == c
    single = sp.expand_cases(sp.spec_from_dict(DOC))[0]
    assert not single.combined and single.fault_objects() == (single.fault_object(),)
    # the member fault of a pair gives the case its true wear level
    wear = next(c for c in sp.expand_cases(sp.spec_from_dict(DOC)) if "mount_wear" in c.fault_kind)
    assert sc.true_level(wear) == "action" and wear.severity_label == "action + stuck"


@pytest.mark.parametrize(
    "part, expected",
    [
        ({"kind": "sensor_dropout"}, "combined[0].faults[0].target: needs a target"),
        ({"kind": "valve_stuck_open", "target": "valve_nope"}, "combined[0].faults[0]: "),
        (
            {"kind": "bearing_play", "severity": "warning", "wear_rate": "stop@2"},
            "combined[0].faults[0].wear_rate: 'stop@2'",
        ),
    ],
)
def test_bad_combined_faults_name_their_key(part, expected):
    doc = {
        **DOC,
        "combined": [{"faults": [part, {"kind": "sensor_stuck", "target": "angle.primary"}]}],
    }
    with pytest.raises(ConfigError) as info:
        sp.spec_from_dict(doc)
    assert expected in str(info.value)


def test_a_combined_block_needs_two_different_faults():
    one = {"kind": "sensor_stuck", "target": "angle.primary"}
    for faults, expected in (
        ([one], "combined[0].faults: Tuple should have at least 2 items"),
        ([one, one, one], "combined[0].faults: Tuple should have at most 2 items"),
        ([one, one], "combined[0].faults: two sensor_stuck faults on 'angle.primary'"),
    ):
        with pytest.raises(ConfigError) as info:
            sp.spec_from_dict({**DOC, "combined": [{"faults": faults}]})
        assert expected in str(info.value)


def test_combined_detection_per_fault_of_the_pair():
    groups = ev.combined_scores(_records(), LEVELS, 0.95)
    assert [g["row"] for g in groups] == [
        "valve_stuck_open + sensor_dropout:angle.primary",
        "mount_wear + sensor_stuck:imu.front.gyro_z",
    ]
    a, b = groups
    assert [p["detected_as_class"] for p in a["parts"]] == [1, 1]
    assert [p["ttd_class_median_s"] for p in a["parts"]] == [2.0, 1.0]
    assert a["both_detected"] == 1 and a["first_alarm"] == {
        "in_pair": 1,
        "misattributed": 0,
        "none": 0,
    }
    assert [(p["class"], p["detected_as_class"]) for p in b["parts"]] == [
        ("mount", 1),
        ("sensor", 0),
    ]
    assert [p["true_level"] for p in b["parts"]] == ["action", None]
    assert b["both_detected"] == 0 and b["first_alarm"]["misattributed"] == 1
    assert b["parts"][1]["class_ci"] == [0.0, pytest.approx(sc.wilson_interval(0, 1)[1])]


def test_attribution_misattributed_first_alarms_and_critical_alarms_from_sensor_faults():
    at = ev.attribution(_records(), LEVELS, 0.95)
    assert at["fault_cases"] == 4
    assert at["first_alarm"] == {"own": 2, "misattributed": 2, "none": 0}
    assert at["misattributed_share"] == 0.5
    assert at["misattributed_ci"] == list(sc.wilson_interval(2, 4))
    assert [m["first_alarm"] for m in at["misattributed"]] == ["valve_left.stuck_open"] * 2
    crit = at["critical_from_sensor_faults"]
    # the pressure offset and the gyro stuck beside mount wear; not the valve's own alarm
    assert (crit["cases_with_sensor_faults"], crit["cases"], crit["alarms"]) == (3, 2, 2)
    assert {a["fault"].split(":")[0] for a in crit["list"]} == {"sensor_offset", "mount_wear"}


def test_the_headline_counts_each_fault_of_a_pair_in_its_own_class():
    records = _records()
    trials = ev.own_class_trials(records, LEVELS)
    assert trials == [
        ("sensor_offset:pressure.left.chamber1", "sensor", False),
        ("bearing_play", "bearing", True),
        ("valve_stuck_open", "valve", True),
        ("sensor_dropout:angle.primary", "sensor", True),
        ("mount_wear", "mount", True),
        ("sensor_stuck:imu.front.gyro_z", "sensor", False),
    ]
    summary = {
        "false_alarms": {"false_alarms": 1, "nominal_hours": 2.0, "per_1000h": 500.0, "ci": [1, 2]}
    }
    at = ev.attribution(records, LEVELS, 0.95)
    h = ev.headline(summary, records, LEVELS, 0.95, at)
    assert h["false_alarms"]["vehicles"] == 1
    assert (
        h["own_class_detection"]["all"]["detected"] == 4
        and h["own_class_detection"]["all"]["n"] == 6
    )
    assert h["own_class_detection"]["valves_and_angle_sensor"] == {
        "detected": 2,
        "n": 2,
        "rate": 1.0,
        "ci": list(sc.wilson_interval(2, 2)),
    }
    assert h["misattributed_share"] == 0.5 and h["critical_from_sensor_faults"] == 2
    table = ev.compare_table(
        {
            "a": {"campaign": "tuning", "protocol": {"role": "tuning", "headline": h}},
            "b": {"campaign": "x"},
        }
    )
    lines = table.splitlines()
    assert lines[0] == "| figure | tuning (tuning) | x |"
    assert "| first alarm misattributed | 50.0 % (15.0–85.0 %) | – |" in lines
    assert "| own class: bearing_play | 1/1 (100.0 %, 21–100 %) | – |" in lines
    assert len(lines) == 2 + len(ev.HEADLINE_ROWS) + 6  # one row per fault row


def test_a_wear_alarm_below_the_detect_levels_does_not_count():
    records = _records()
    records[1]["result"]["alarms"] = [_alarm(100.0, "bearing.play.warning")]
    at = ev.attribution(records, {"action", "stop"}, 0.95)
    assert at["first_alarm"] == {"own": 1, "misattributed": 2, "none": 1}
