"""Drive conditions drawn per trip from a spec's [conditions]: the documented distribution,
reproducibility, common random numbers, drawn onsets, and the spec rules around them."""

import copy
import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from articulation.campaigns import outcome as oc
from articulation.campaigns import spec as sp
from articulation.errors import ConfigError
from articulation.plant import LOAD_FRACTIONS
from articulation.simulator.parameters import BusModel
from articulation.simulator.profiles import DRIVE_PROFILES

GOLDEN = Path(__file__).resolve().parents[1] / "golden"

CONDITIONS = {
    "seed": 5,
    "onsets_s": [30, 90],
    "profiles": {
        "city": {"weight": 3, "speed_bands_kmh": [[10, 30], [40, 60]]},
        "depot": {"weight": 1, "speed_bands_kmh": [[3, 8]]},
        "suburban": {"weight": 0, "speed_bands_kmh": [[50, 80]]},
    },
    "road_classes": {"C": 1, "E": 1, "B": 0},
    "road_class_max_kmh": {"E": 50},
    "loads": {"loaded": 3, "empty": 1},
}
DOC = {
    "campaign": {"name": "t", "kind": "monitor", "seeds": [1, 2], "duration_s": 120},
    "drive": {"trip_s": 60},
    "conditions": CONDITIONS,
    "faults": [
        {"kind": "bearing_play", "severities": ["warning", "action"], "onsets_s": ["drawn"]}
    ],
    "nominal": {"replicates": 2},
}


def _spec(**changes):
    doc = copy.deepcopy(DOC)
    for path, value in changes.items():
        node = doc
        *head, leaf = path.split("__")
        for h in head:
            node = node.setdefault(h, {})
        if value is None:
            node.pop(leaf, None)
        else:
            node[leaf] = value
    return sp.spec_from_dict(doc)


def _message(**changes) -> str:
    with pytest.raises(ConfigError) as info:
        _spec(**changes)
    return str(info.value)


def test_profiles_and_loads_are_the_simulators():
    assert sp.PROFILES == tuple(DRIVE_PROFILES)
    assert set(sp.TRIP_LOADS) == set(LOAD_FRACTIONS)


def test_probabilities_by_hand():
    """Profile by weight, band uniformly, class among those allowed at the band's top speed
    (renormalised), load independently; zero weights never drawn."""
    p = sp.trip_condition_probabilities(_spec().conditions)
    t = sp.TripConditions
    # city 3/4, band 1/2; at 30 km/h C and E (1/2 each), at 60 km/h only C; loaded 3/4
    assert p[t("city", (10.0, 30.0), "E", "empty")] == pytest.approx(0.75 * 0.5 * 0.5 * 0.25)
    assert p[t("city", (40.0, 60.0), "C", "loaded")] == pytest.approx(0.75 * 0.5 * 1.0 * 0.75)
    assert p[t("depot", (3.0, 8.0), "C", "loaded")] == pytest.approx(0.25 * 0.5 * 0.75)
    assert t("city", (40.0, 60.0), "E", "loaded") not in p  # E is not driven above 50 km/h
    assert not any(c.profile == "suburban" or c.road_class == "B" for c in p)
    assert len(p) == 2 * 2 + 2 + 2 * 2  # city 10-30: C, E; city 40-60: C; depot: C, E; x 2
    assert math.fsum(p.values()) == pytest.approx(1.0, abs=1e-12)


def test_the_draws_follow_the_stated_distribution():
    """A chi-square test of 4000 trips (four vehicles, two replicates, 500 trips) against the
    exact distribution; the same draws against the distribution without the speed coupling of
    class E fail it, so the test can fail."""
    cond = _spec().conditions
    p = sp.trip_condition_probabilities(cond)
    keys = list(p)
    counts = dict.fromkeys(keys, 0)
    n = 0
    for seed, rep, trip in itertools.product((1, 2, 3, 4), (0, 1), range(500)):
        counts[sp.draw_trip_conditions(cond, seed, 1, rep, trip)] += 1  # KeyError: not in p
        n += 1
    observed = np.array([counts[k] for k in keys])
    expected = np.array([p[k] for k in keys]) * n
    assert stats.chisquare(observed, expected).pvalue > 1e-3
    # without the coupling, class E would be as likely as C in the 40-60 km/h band
    wrong = {
        k: (q * 0.5 if k.speed_band_kmh == (40.0, 60.0) else q)
        for k, q in p.items()
        if k.road_class == "C" or k.speed_band_kmh != (40.0, 60.0)
    }
    wrong = {
        **wrong,
        **{
            sp.TripConditions(k.profile, k.speed_band_kmh, "E", k.load): q * 0.5
            for k, q in p.items()
            if k.speed_band_kmh == (40.0, 60.0)
        },
    }
    counts_w = np.array([counts.get(k, 0) for k in wrong])
    assert stats.chisquare(counts_w, np.array(list(wrong.values())) * n).pvalue < 1e-6


def test_conditions_are_reproducible_and_keyed_by_vehicle_phase_replicate_trip():
    cond = _spec().conditions

    def run(seed=1, phase=1, rep=0, cond=cond):
        return [sp.draw_trip_conditions(cond, seed, phase, rep, j) for j in range(40)]

    assert run() == run()
    for other in (
        run(seed=2),
        run(phase=0),
        run(rep=1),
        run(cond=cond.model_copy(update={"seed": 6})),
    ):
        assert other != run()
    # independent of how the spec orders its tables (the draw walks the vocabularies)
    shuffled = dict(CONDITIONS)
    shuffled["profiles"] = dict(reversed(list(CONDITIONS["profiles"].items())))
    shuffled["loads"] = dict(reversed(list(CONDITIONS["loads"].items())))
    other = _spec(conditions=shuffled).conditions
    assert run(cond=other) == run()
    assert sp.case_key(sp.expand_cases(_spec(conditions=shuffled))[0]) == sp.case_key(
        sp.expand_cases(_spec())[0]
    )


def test_fault_runs_and_their_nominal_replicate_drive_the_same_conditions():
    """Common random numbers: every fault case of a vehicle and its nominal replicate 0 draw
    the same conditions trip by trip; replicate 1 draws others."""
    cases = sp.expand_cases(_spec())
    n_trips = 2

    def trips(c):
        return [
            sp.draw_trip_conditions(c.conditions, c.seed, 1, c.replicate, j) for j in range(n_trips)
        ]

    for seed in (1, 2):
        mine = [c for c in cases if c.seed == seed]
        faulty = [c for c in mine if not c.nominal]
        rep0 = next(c for c in mine if c.nominal and c.replicate == 0)
        rep1 = next(c for c in mine if c.nominal and c.replicate == 1)
        assert faulty and all(trips(c) == trips(rep0) for c in faulty)
        assert trips(rep1) != trips(rep0)
        assert sp.commissioning_of(faulty[0]) == sp.commissioning_of(rep1)  # one vehicle


def test_drawn_onsets_are_whole_seconds_uniform_in_the_range_and_reproducible():
    s = _spec(conditions__onsets_s=[10, 12])
    counts = {10.0: 0, 11.0: 0, 12.0: 0}
    for seed in range(3000):
        counts[sp.draw_onset_s(s.conditions, seed, (2, 0, 0, 0, 0))] += 1
    assert stats.chisquare(list(counts.values())).pvalue > 1e-3
    a = [c.fault_object().onset_s for c in sp.expand_cases(_spec()) if not c.nominal]
    b = [c.fault_object().onset_s for c in sp.expand_cases(_spec()) if not c.nominal]
    assert a == b and all(30 <= t <= 90 and t.is_integer() for t in a)
    assert len(set(a)) > 1  # spread over the cases, not one onset for all
    other = [
        c.fault_object().onset_s
        for c in sp.expand_cases(_spec(conditions__seed=6))
        if not c.nominal
    ]
    assert other != a


def test_cases_with_conditions_say_drawn_and_keep_their_conditions():
    cases = sp.expand_cases(_spec(nominal__duration_s=240))
    assert {(c.scenario, c.load) for c in cases} == {("drawn", "drawn")}
    assert all(c.conditions == _spec().conditions for c in cases)
    assert {c.duration_s for c in cases if c.nominal} == {240.0}
    assert {c.duration_s for c in cases if not c.nominal} == {120.0}
    for c in cases:
        assert sp.case_from_dict(c.to_dict()) == c
        assert sp.case_from_dict(sp.commissioning_of(c).to_dict()) == sp.commissioning_of(c)
    # without [conditions] a case's canonical form has no such key: its key is what it was
    plain = sp.expand_cases(sp.load_spec("smoke"))[0]
    assert "conditions" not in plain.to_dict()
    assert "conditions" not in sp.commissioning_of(plain).to_dict()


def test_case_keys_without_conditions_are_the_golden_ones():
    """The golden spec expands to exactly the cases pinned in tests/golden (the keys hash the
    canonical form, which a case without [conditions] keeps; tools/golden.py checks the
    smoke campaign's, which its spec's own changes move)."""
    golden = json.loads((GOLDEN / "golden.json").read_text())["campaigns"]["golden"]
    keys = {sp.case_key(c) for c in sp.expand_cases(sp.load_spec(GOLDEN / "golden.toml"))}
    assert keys == set(golden["cases"])


@pytest.mark.parametrize(
    "change, expected",
    [
        ({"drive__scenario": "city"}, "drive.scenario: each trip draws it from [conditions]"),
        ({"drive__road_class": "C"}, "drive.road_class: each trip draws it from [conditions]"),
        ({"campaign__loads": ["empty"]}, "campaign.loads: each trip draws it from [conditions]"),
        (
            {"conditions__onsets_s": None},
            "conditions.onsets_s: needed by the 'drawn' onsets",
        ),
        (
            {"conditions": None},
            "faults[0].onsets_s[0]: needs [conditions]",
        ),
        (
            {"conditions__onsets_s": [30, 120]},
            "conditions.onsets_s: the last onset must lie before the end of the case",
        ),
        (
            {"conditions__onsets_s": [30.5, 60]},
            "conditions.onsets_s[0]: Input should be a multiple",
        ),
        (
            {"conditions__profiles": {"moon": {"weight": 1, "speed_bands_kmh": [[10, 20]]}}},
            "conditions.profiles.moon",
        ),
        (
            {"conditions__loads": {"empty": 0}},
            "conditions.loads: needs a positive weight",
        ),
        (
            {"conditions__road_classes": {"E": 1}},
            "conditions.profiles.city.speed_bands_kmh[1]: no road class of positive weight may "
            "be drawn at 60.0 km/h",
        ),
        (
            {"conditions__profiles": {"city": {"weight": 1, "speed_bands_kmh": [[30, 10]]}}},
            "conditions.profiles.city.speed_bands_kmh[0]: need low <= high",
        ),
        ({"faults": [{"kind": "bearing_play", "onsets_s": ["soon"]}]}, "'soon'; expected 'drawn'"),
        ({"campaign__kind": "paper"}, "conditions: is for monitor campaigns only"),
    ],
)
def test_bad_conditions_name_the_key(change, expected):
    assert expected in _message(**change)


def test_a_trip_routes_by_its_drawn_profile():
    """The campaign's route of a trip with conditions is the profile's route at the drawn
    band (the same generator state gives the same route)."""
    model = BusModel.for_load("part")
    cond = sp.TripConditions("depot", (3.0, 8.0), "C", "part")
    steer, speed = oc._route(None, model, None, 120.0, np.random.default_rng(4), cond)
    want = DRIVE_PROFILES["depot"](120.0, np.random.default_rng(4), model, speed_band_kmh=(3, 8))
    t = np.linspace(0.0, 120.0, 241)
    np.testing.assert_array_equal(speed(t), want.speed(t))
    np.testing.assert_array_equal(steer(t), want.steer(t))
    assert float(np.max(speed(t))) <= 8.0 / 3.6 + 1e-9
