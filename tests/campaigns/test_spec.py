"""Campaign specs: parsing, validation, the wear-limit severity ladder, case keys."""

import copy
import math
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
    for member, kind in (("bearing", "bearing_play"), ("metalastik_left", "metalastik_wear"),
                         ("mount_right", "mount_wear"), ("bumper_left", "bumper_wear")):
        p = default_member_parameters(member)
        lim = p.wear_limits
        for expr, want in (("warning", lim.warning), ("action", lim.action),
                           ("0.5*warning", 0.5 * lim.warning),
                           ("mid(action,stop)", 0.5 * (lim.action + lim.stop))):
            sev = sp.resolve_severity(kind, member, expr)
            assert float(wear_quantity(p, sev)) == pytest.approx(want, rel=1e-12)
    # bearing play is extra play on top of the new bearing's clearance (0.05 mm)
    assert sp.resolve_severity("bearing_play", "bearing", "warning") == pytest.approx(0.45e-3)


def test_severity_units_and_numbers():
    assert sp.resolve_severity("sensor_offset", "angle.primary", "3deg") == \
        pytest.approx(math.radians(3))
    assert sp.resolve_severity("valve_setpoint_drift", "valve_left", "-20bar") == -2e6
    assert sp.resolve_severity("valve_stuck_open", "valve_left", 0.3) == 0.3
    with pytest.raises(ParameterError, match="wear-limit"):
        sp.resolve_severity("sensor_offset", "angle.primary", "warning")
    with pytest.raises(ParameterError):
        sp.resolve_severity("bearing_play", "bearing", "0.8")  # metres or millimetres?


def test_wear_rate_reaching_a_limit():
    s = _spec(faults=[{"kind": "mount_wear", "targets": ["mount_left"],
                       "severities": ["0.5*warning"], "onsets_s": [20],
                       "wear_rates": ["stop@0.5"]}])
    c = sp.expand_cases(s)[0]
    f = c.fault_object()
    p = default_member_parameters("mount_left")
    # reaches the stop limit after half of the 100 s after onset
    assert float(wear_quantity(p, f.severity_at(70.0))) == pytest.approx(p.wear_limits.stop)
    assert f.wear_rate_per_s > 0 and "+stop@0.5" in c.severity_label


@pytest.mark.parametrize("change, match", [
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
])
def test_bad_specs_name_the_key(change, match):
    with pytest.raises(ConfigError, match=match):
        _spec(**change)


def test_monitor_overrides_apply_together():
    cfg = sp.monitor_config((("baseline.min_samples", 3), ("baseline.n_samples", 6),
                             ("wear_on_delay_s", 5)))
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
    assert {"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear", "valve_stuck_open",
            "valve_stuck_closed", "valve_sluggish", "valve_setpoint_drift", "sensor_offset",
            "sensor_drift", "sensor_stuck", "sensor_dropout", "sensor_noise_burst",
            "sensor_gain", "none"} <= kinds
    t2 = sp.expand_cases(sp.load_spec("table2"))
    assert len(t2) == 60 and {c.strategy for c in t2} == {"alg", "D0", "D1", "D2", "Dmax"}
    with pytest.raises(ConfigError, match="shipped"):
        sp.load_spec("nosuch")


def test_explicit_cases_use_the_fault_grammar():
    s = _spec(cases=[{"fault": "bearing_play=0.8mm@30s", "seed": 5},
                     {"fault": "none", "seed": 5}])
    ex = [c for c in sp.expand_cases(s) if c.seed == 5]
    assert ex[0].fault_object() == parse_fault("bearing_play=0.8mm@30s")
    assert ex[1].nominal
    with pytest.raises(ConfigError, match="cases"):
        _spec(cases=[{"fault": "bearing_play=0.8@30s"}])


_scalar = st.one_of(st.integers(-10**6, 10**6), st.floats(-1e6, 1e6, allow_nan=False),
                    st.text(max_size=8), st.booleans())


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(min_size=1, max_size=6), st.one_of(
    _scalar, st.lists(_scalar, max_size=3),
    st.dictionaries(st.text(min_size=1, max_size=6), _scalar, max_size=3)), max_size=4))
def test_dump_toml_round_trip(doc):
    assert tomllib.loads(sp.dump_toml(doc)) == doc


def test_dump_toml_round_trips_the_shipped_specs():
    for name in ("smoke", "detection", "table2"):
        doc = sp.load_spec(name).to_dict()
        assert tomllib.loads(sp.dump_toml(doc)) == doc
