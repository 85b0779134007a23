"""Campaign specs: parsing, validation, the wear-limit severity ladder, case keys."""

import copy
import math
import re
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.campaigns import spec as sp
from articulation.errors import ConfigError, ParameterError
from articulation.simulator.faults import parse_fault
from articulation.simulator.joint_mechanics import default_member_parameters, wear_quantity

BASE = {
    "campaign": {"name": "t", "kind": "monitor", "seeds": [1, 2], "duration_s": 120},
    "drive": {"trip_s": 60},
    "faults": [{"kind": "bearing_play", "severities": ["warning", "action"], "onsets_s": [10]}],
    "nominal": {"replicates": 2},
}


def _spec(**changes):
    doc = copy.deepcopy(BASE)
    for path, value in changes.items():
        node = doc
        *head, leaf = path.split("__")
        for h in head:
            node = node.setdefault(h, {})
        node[leaf] = value
    return sp.spec_from_dict(doc)


def test_expansion_counts_and_order():
    cases = sp.expand_cases(_spec())
    # 2 severities x 2 seeds of faults, then 2 seeds x 2 replicates nominal
    assert len(cases) == 8
    assert [c.fault_kind for c in cases] == ["bearing_play"] * 4 + ["none"] * 4
    assert [c.seed for c in cases[:4]] == [1, 2, 1, 2]
    assert {(c.seed, c.replicate) for c in cases[4:]} == {(1, 0), (1, 1), (2, 0), (2, 1)}


def test_severity_ladder_matches_wear_limits():
    """'warning' etc. give the severity whose wear quantity is exactly that limit."""
    for member, kind in (
        ("bearing", "bearing_play"),
        ("metalastik_left", "metalastik_wear"),
        ("mount_right", "mount_wear"),
        ("bumper_left", "bumper_wear"),
    ):
        p = default_member_parameters(member)
        lim = p.wear_limits
        for expr, want in (
            ("warning", lim.warning),
            ("action", lim.action),
            ("0.5*warning", 0.5 * lim.warning),
            ("mid(action,stop)", 0.5 * (lim.action + lim.stop)),
        ):
            sev = sp.resolve_severity(kind, member, expr)
            assert float(wear_quantity(p, sev)) == pytest.approx(want, rel=1e-12)
    # bearing play is extra play on top of the new bearing's clearance (0.05 mm)
    assert sp.resolve_severity("bearing_play", "bearing", "warning") == pytest.approx(0.45e-3)


def test_severity_units_and_numbers():
    assert sp.resolve_severity("sensor_offset", "angle.primary", "3deg") == pytest.approx(
        math.radians(3)
    )
    assert sp.resolve_severity("valve_setpoint_drift", "valve_left", "-20bar") == -2e6
    assert sp.resolve_severity("valve_stuck_open", "valve_left", 0.3) == 0.3
    with pytest.raises(ParameterError, match="wear-limit"):
        sp.resolve_severity("sensor_offset", "angle.primary", "warning")
    with pytest.raises(ParameterError):
        sp.resolve_severity("bearing_play", "bearing", "0.8")  # metres or millimetres?


def test_wear_rate_reaching_a_limit():
    s = _spec(
        faults=[
            {
                "kind": "mount_wear",
                "targets": ["mount_left"],
                "severities": ["0.5*warning"],
                "onsets_s": [20],
                "wear_rates": ["stop@0.5"],
            }
        ]
    )
    c = sp.expand_cases(s)[0]
    f = c.fault_object()
    p = default_member_parameters("mount_left")
    # reaches the stop limit after half of the 100 s after onset
    assert float(wear_quantity(p, f.severity_at(70.0))) == pytest.approx(p.wear_limits.stop)
    assert f.wear_rate_per_s > 0 and "+stop@0.5" in c.severity_label


@pytest.mark.parametrize(
    "change, match",
    [
        ({"campaign__kind": "other"}, "campaign.kind"),
        ({"campaign__seeds": [1, 1]}, "distinct"),
        ({"campaign__duration_s": 90}, "whole number of trips"),
        ({"drive__scenario": "moon"}, "drive.scenario"),
        ({"drive__batch_s": 7}, "divide trip_s"),
        ({"campaign__loads": ["heavy"]}, "campaign.loads"),
        ({"faults": [{"kind": "bearing_play", "onsets_s": [500]}]}, "onset"),
        ({"faults": [{"kind": "nosuch"}]}, "unknown fault kind"),
        ({"faults": [{"kind": "sensor_offset", "severities": ["1deg"]}]}, "needs 'targets'"),
        ({"monitor": {"baseline.nosuch": 1}}, "monitor"),
        ({"monitor": {"wear_on_delay_s": "long"}}, "monitor"),
        ({"scoring": {"confidence": 1.5}}, "confidence"),
        ({"extra": {}}, "unknown key"),
    ],
)
def test_bad_specs_name_the_key(change, match):
    with pytest.raises(ConfigError, match=match):
        _spec(**change)


_SENSOR_FAULT = {
    "kind": "sensor_offset",
    "targets": ["angle.primary"],
    "severities": ["1deg"],
    "onsets_s": [10],
}


def _message(**change) -> str:
    with pytest.raises(ConfigError) as info:
        _spec(**change)
    return str(info.value)


@pytest.mark.parametrize(
    "change, expected",
    [
        (
            {"extra": {}},
            "campaign spec: extra: unknown key; known: campaign, drive, commissioning,",
        ),
        ({"campaign__seed": [1]}, "campaign.seed: unknown key; known: name, kind, description,"),
        ({"drive__tirp_s": 60}, "drive.tirp_s: unknown key; known: scenario, speed_band_kmh,"),
        (
            {"faults": [BASE["faults"][0], {**_SENSOR_FAULT, "sevrities": ["2deg"]}]},
            "faults[1].sevrities: unknown key; known: kind, targets, severities, onsets_s, "
            "wear_rates",
        ),
        (
            {"cases": [{"fault": "none", "sed": 1}]},
            "cases[0].sed: unknown key; known: fault, load,",
        ),
        ({"scoring__roc": 3}, "scoring.roc: unknown key; known: confidence, detect_levels,"),
        ({"report__plots": 1}, "report.plots: unknown key; known: example_traces, recordings"),
    ],
)
def test_unknown_keys_are_named_by_their_path_at_every_depth(change, expected):
    assert expected in _message(**change)


@pytest.mark.parametrize(
    "change, expected",
    [
        (
            {"drive__trip_s": "600"},
            "drive.trip_s: Input should be a valid number, was '600' "
            "(length of one trip, whole seconds)",
        ),
        ({"campaign__seeds": [1.0]}, "campaign.seeds[0]: Input should be a valid integer, was 1.0"),
        ({"campaign__name": 5}, "campaign.name: Input should be a valid string, was 5"),
        (
            {"nominal__replicates": True},
            "nominal.replicates: Input should be a valid integer, was True",
        ),
        (
            {"faults": [{**_SENSOR_FAULT, "severities": [True]}]},
            "faults[0].severities[0]: Input should be a valid integer or a valid number or a valid "
            "string, was True",
        ),
        (
            {"campaign__speeds_kmh": ["fast"], "drive__scenario": "turn-15m"},
            "campaign.speeds_kmh[0]: Input should be a valid number or 'route', was 'fast'",
        ),
        ({"drive": 5}, "drive: must be a table, was 5"),
        ({"faults": {"kind": "bearing_play"}}, "faults: must be an array"),
        ({"scoring__detect_levels": "warning"}, "scoring.detect_levels: must be an array"),
    ],
)
def test_wrong_types_are_refused_not_coerced(change, expected):
    assert expected in _message(**change)


@pytest.mark.parametrize(
    "change, expected",
    [
        (
            {"drive__trip_s": 10},
            "drive.trip_s: Input should be greater than or equal to 60, was 10 "
            "(length of one trip, whole seconds)",
        ),
        ({"drive__trip_s": 60.5}, "drive.trip_s: Input should be a multiple of 1, was 60.5"),
        (
            {"drive__speed_band_kmh": [20, 130]},
            "drive.speed_band_kmh[1]: Input should be less than or equal to 120, was 130 "
            "(cruising speed band of a city route, km/h)",
        ),
        (
            {"faults": [{**_SENSOR_FAULT, "onsets_s": [-5]}]},
            "faults[0].onsets_s[0]: Input should be greater than or equal to 0, was -5",
        ),
        (
            {"campaign__duration_s": math.inf},
            "campaign.duration_s: Input should be a finite number",
        ),
        ({"scoring__lambdas": [1.0]}, "scoring.lambdas[0]: Input should be less than 1, was 1.0"),
        ({"scoring__roc_thresholds": [0.5, 0.25]}, "scoring.roc_thresholds: must increase"),
        (
            {"drive__road_class": "Z"},
            "drive.road_class: unknown road class 'Z'; expected 'A', 'B',",
        ),
    ],
)
def test_out_of_range_values_name_the_bound_and_the_unit(change, expected):
    message = _message(**change)
    assert expected in message
    assert "Tuple should have" not in message  # an array's bad item is not also "too short"


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"drive__speed_band_kmh": [60, 20]}, "drive.speed_band_kmh: need low <= high"),
        (
            {"campaign__n_seeds": 3},
            "campaign.seeds: give seeds or n_seeds (and first_seed), not both",
        ),
        (
            {"faults": [{**_SENSOR_FAULT, "onsets_s": [120]}]},
            "faults[0].onsets_s[0]: onset 120.0 s must lie before the end of the case",
        ),
        ({"faults": [], "nominal__replicates": 0}, "nominal.replicates: the spec has no cases"),
        ({"cases": [{"fault": "bearing_play=0.8mm@300s"}]}, "cases[0].fault: onset 300.0 s"),
        (
            {"faults": [{"kind": "bearing_play", "severities": ["warnin"]}]},
            "faults[0]: bearing_play on 'bearing', severity 'warnin': ",
        ),
        (
            {"faults": [{**_SENSOR_FAULT, "targets": ["angle.primry"]}]},
            "faults[0]: sensor_offset on 'angle.primry', severity '1deg': ",
        ),
        (
            {
                "faults": [
                    {"kind": "bearing_play", "severities": ["warning"], "wear_rates": ["stop@2"]}
                ]
            },
            "faults[0].wear_rates: 'stop@2' for bearing_play on 'bearing': ",
        ),
    ],
)
def test_rules_between_keys_name_the_key_they_are_about(change, expected):
    assert expected in _message(**change)


def test_seeds_are_given_one_way():
    doc = copy.deepcopy(BASE)
    del doc["campaign"]["seeds"]
    doc["campaign"]["first_seed"] = 3
    with pytest.raises(ConfigError, match="campaign.first_seed: needs n_seeds"):
        sp.spec_from_dict(doc)
    doc["campaign"]["n_seeds"] = 2
    assert sp.spec_from_dict(doc).seeds == (3, 4)


def test_every_error_of_a_spec_is_in_one_message_on_one_line():
    message = _message(
        drive__trip_s="x", drive__gap_s=-1, faults=[{"kind": "nosuch"}], scoring__alpha=2
    )
    for part in (
        "drive.trip_s: Input should be a valid number, was 'x'",
        "drive.gap_s: Input should be greater than or equal to 0, was -1",
        "faults[0].kind: unknown fault kind 'nosuch'; expected 'bearing_play',",
        "faults[0]: needs 'targets'",
        "scoring.alpha: Input should be less than 1, was 2",
    ):
        assert part in message
    assert "\n" not in message and message.count("campaign spec:") == 1
    with pytest.raises(ConfigError, match=re.escape("top level: needs 'campaign'")):
        sp.spec_from_dict({})
    with pytest.raises(
        ConfigError, match=re.escape("campaign: needs 'name'; campaign: needs 'kind'")
    ):
        sp.spec_from_dict({"campaign": {}})


def test_paper_tables_are_checked_against_table2():
    doc = {"campaign": {"name": "p", "kind": "paper"}, "paper": {"cases": [["turn-15m", 11]]}}
    with pytest.raises(
        ConfigError, match=re.escape("paper.cases: not in Table 2: [['turn-15m', 11.0]]")
    ):
        sp.spec_from_dict(doc)
    doc["paper"] = {"paper_literal_tyres": 1}
    with pytest.raises(
        ConfigError, match="paper.paper_literal_tyres: Input should be a valid boolean, was 1"
    ):
        sp.spec_from_dict(doc)


def test_road_classes_are_the_simulators():
    from articulation.simulator.road import ROAD_CLASS_GD_N0_M3

    assert sp.ROAD_CLASSES == tuple(ROAD_CLASS_GD_N0_M3)
    assert [sp.DriveSpec(road_class=c).road_class for c in ROAD_CLASS_GD_N0_M3] == list(
        ROAD_CLASS_GD_N0_M3
    )


def test_int_severities_stay_ints_in_labels_and_keys():
    s = _spec(
        faults=[
            {
                "kind": "valve_stuck_open",
                "targets": ["valve_left"],
                "severities": [1, 1.0],
                "onsets_s": [10],
            }
        ]
    )
    faulty = [c for c in sp.expand_cases(s) if not c.nominal]
    assert [c.severity_label for c in faulty] == ["1", "1", "1.0", "1.0"]
    assert len({sp.case_key(c) for c in faulty}) == 4


def test_a_stored_case_with_an_unknown_key_is_refused():
    d = sp.expand_cases(_spec())[0].to_dict()
    d["drive"]["bogus"] = 1
    with pytest.raises(ConfigError, match=r"not a stored campaign case \(bogus: unknown key"):
        sp.case_from_dict(d)


def test_the_json_schema_forbids_unknown_keys_in_every_table():
    schema = sp.SpecDocument.model_json_schema()
    assert schema["additionalProperties"] is False
    assert all(
        d.get("additionalProperties") is False
        for d in schema["$defs"].values()
        if d.get("type") == "object"
    )
    assert schema["$defs"]["DriveSpec"]["properties"]["trip_s"]["minimum"] == 60


def test_monitor_overrides_apply_together():
    cfg = sp.monitor_config(
        (("baseline.min_samples", 3), ("baseline.n_samples", 6), ("wear_on_delay_s", 5))
    )
    assert (cfg.baseline.n_samples, cfg.baseline.min_samples) == (6, 3)
    assert cfg.wear_on_delay_s == 5.0
    # one at a time would fail the BaselinePolicy check (min_samples <= n_samples)
    assert sp.monitor_config(()).baseline.n_samples == 600


def test_case_key_is_stable_and_sensitive():
    a = sp.expand_cases(_spec())
    b = sp.expand_cases(_spec())
    assert [sp.case_key(x) for x in a] == [sp.case_key(x) for x in b]
    keys = {sp.case_key(x) for x in a}
    assert len(keys) == len(a)
    other = sp.expand_cases(_spec(drive__road_class="D"))
    assert not keys & {sp.case_key(x) for x in other}
    # round trip through the stored dict
    for c in a:
        assert sp.case_from_dict(c.to_dict()) == c


def test_commissioning_shared_by_a_vehicles_cases():
    cases = sp.expand_cases(_spec())
    comm = {sp.case_key(sp.commissioning_of(c)) for c in cases}
    assert len(comm) == 2  # one per seed


def test_shipped_specs_load():
    smoke = sp.load_spec("smoke")
    assert smoke.kind == "monitor" and len(sp.expand_cases(smoke)) == 6
    det = sp.load_spec("detection")
    kinds = {c.fault_kind for c in sp.expand_cases(det)}
    assert {
        "bearing_play",
        "metalastik_wear",
        "mount_wear",
        "bumper_wear",
        "valve_stuck_open",
        "valve_stuck_closed",
        "valve_sluggish",
        "valve_setpoint_drift",
        "sensor_offset",
        "sensor_drift",
        "sensor_stuck",
        "sensor_dropout",
        "sensor_noise_burst",
        "sensor_gain",
        "none",
    } <= kinds
    t2 = sp.expand_cases(sp.load_spec("table2"))
    assert len(t2) == 60 and {c.strategy for c in t2} == {"alg", "D0", "D1", "D2", "Dmax"}
    with pytest.raises(ConfigError, match="shipped"):
        sp.load_spec("nosuch")


def test_explicit_cases_use_the_fault_grammar():
    s = _spec(cases=[{"fault": "bearing_play=0.8mm@30s", "seed": 5}, {"fault": "none", "seed": 5}])
    ex = [c for c in sp.expand_cases(s) if c.seed == 5]
    assert ex[0].fault_object() == parse_fault("bearing_play=0.8mm@30s")
    assert ex[1].nominal
    with pytest.raises(ConfigError, match="cases"):
        _spec(cases=[{"fault": "bearing_play=0.8@30s"}])


_scalar = st.one_of(
    st.integers(-(10**6), 10**6),
    st.floats(-1e6, 1e6, allow_nan=False),
    st.text(max_size=8),
    st.booleans(),
)


@settings(max_examples=60, deadline=None)
@given(
    st.dictionaries(
        st.text(min_size=1, max_size=6),
        st.one_of(
            _scalar,
            st.lists(_scalar, max_size=3),
            st.dictionaries(st.text(min_size=1, max_size=6), _scalar, max_size=3),
        ),
        max_size=4,
    )
)
def test_dump_toml_round_trip(doc):
    assert tomllib.loads(sp.dump_toml(doc)) == doc


def test_dump_toml_round_trips_the_shipped_specs():
    for name in ("smoke", "detection", "table2"):
        doc = sp.load_spec(name).to_dict()
        assert tomllib.loads(sp.dump_toml(doc)) == doc
