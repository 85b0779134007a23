"""The evaluation protocol: the seed rule (nobody reuses a held-out seed in a tuning spec), the
shipped tuning and held-out specs, and freshly drawn sets."""

import copy
import tomllib
from pathlib import Path
from typing import get_args

import pytest

from articulation.campaigns import spec as sp
from articulation.campaigns.spec.document import _Role
from articulation.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted(p.stem for p in (ROOT / "articulation/campaigns/specs").glob("*.toml"))
#: Every spec in the tree: the shipped ones, the golden one, and the docs' copies.
ALL_SPECS = [ROOT / "articulation/campaigns/specs" / f"{n}.toml" for n in SHIPPED] + sorted(
    p for p in (ROOT / "tests").rglob("*.toml")
)


def _in(seed, rng):
    return rng[0] <= seed < rng[1]


def test_roles_are_the_protocols():
    assert get_args(_Role) == sp.ROLES


def test_the_ranges_are_disjoint():
    ranges = [sp.TUNING_SEEDS, sp.HELD_OUT_SEEDS, sp.FRESH_SEEDS]
    for a, b in zip(ranges, ranges[1:], strict=False):
        assert a[1] <= b[0]


@pytest.mark.parametrize("path", ALL_SPECS, ids=lambda p: p.name)
def test_every_spec_in_the_tree_follows_the_seed_rule(path):
    """No held-out (or fresh) seed in a tuning or development spec, no tuning seed outside a
    tuning spec's range: loading the spec checks it, and this test reads every spec."""
    s = sp.load_spec(path)
    if s.kind != "monitor":
        return
    held = [x for x in s.seeds if _in(x, sp.HELD_OUT_SEEDS) or _in(x, sp.FRESH_SEEDS)]
    if s.role != "held_out":
        assert not held, f"{path.name} ({s.role}) uses held-out seeds {held}"
    if s.role == "tuning":
        assert all(_in(x, sp.TUNING_SEEDS) for x in s.seeds)
    if s.role == "held_out":
        assert all(_in(x, sp.HELD_OUT_SEEDS) for x in s.seeds)
    assert sp.seed_rule_violation(s.role, s.seeds, s.redraw is not None) is None


def test_the_shipped_tuning_and_held_out_specs_are_twins():
    """Same faults, combined pairs, drive and distribution; disjoint vehicles; own conditions
    seeds; enough nominal time for the issue's target (0 false alarms in >= 200 nominal hours on
    >= 16 vehicles) and every fault kind of the detection spec on its severity ladder."""
    t, g = sp.load_spec("tuning"), sp.load_spec("generalisation")
    assert (t.role, g.role) == ("tuning", "held_out")
    assert not set(t.seeds) & set(g.seeds)
    assert t.conditions.seed != g.conditions.seed
    assert t.conditions.model_copy(update={"seed": 0}) == g.conditions.model_copy(
        update={"seed": 0}
    )
    assert (t.faults, t.combined, t.drive, t.duration_s) == (
        g.faults,
        g.combined,
        g.drive,
        g.duration_s,
    )
    for s in (t, g):
        cases = sp.expand_cases(s)
        nominal = [c for c in cases if c.nominal]
        assert len({c.seed for c in nominal}) >= 16
        assert sum(c.duration_s for c in nominal) / 3600 >= 200
        detection = sp.expand_cases(sp.load_spec("detection"))
        want = {(c.fault_kind, c.target, c.severity_label) for c in detection if not c.nominal}
        mine = {(c.fault_kind, c.target, c.severity_label) for c in cases if not c.nominal}
        assert want <= mine, want - mine
        combined = [c for c in cases if c.combined]
        families = {
            tuple(k.split("_")[0] for k in c.fault_kind.split(sp.COMBINED_SEP)) for c in combined
        }
        # a valve fault together with an angle-sensor fault, and wear with a sensor fault
        assert any(
            c.fault_kind.startswith("valve_") and "angle.primary" in c.target for c in combined
        )
        assert any(
            f[0] in ("bearing", "mount", "metalastik", "bumper") and f[1] == "sensor"
            for f in families
        )
        # onsets spread over the trips: drawn, not one for all
        onsets = {c.fault_objects()[0].onset_s for c in cases if not c.nominal}
        trips = {int(o // s.drive.trip_s) for o in onsets}
        assert len(onsets) > 100 and len(trips) >= 3


def test_the_size_stated_in_the_specs_comments():
    """The comment at the top of tuning.toml and generalisation.toml states the hours."""
    for name in ("tuning", "generalisation"):
        s = sp.load_spec(name)
        cases = sp.expand_cases(s)
        fault_h = sum(c.duration_s for c in cases if not c.nominal) / 3600
        nominal_h = sum(c.duration_s for c in cases if c.nominal) / 3600
        text = (ROOT / f"articulation/campaigns/specs/{name}.toml").read_text()
        assert f"{fault_h:.0f} fault hours" in text and f"{nominal_h:.0f} nominal hours" in text


def _doc(role, seeds, **extra):
    return {
        "campaign": {
            "name": "t",
            "kind": "monitor",
            "role": role,
            "seeds": seeds,
            "duration_s": 60,
        },
        "drive": {"trip_s": 60},
        **extra,
    }


@pytest.mark.parametrize(
    "role, seeds, expected",
    [
        (
            "tuning",
            [1000, 2005],
            "role 'tuning': a tuning spec takes its seeds from [1000, 2000); had [2005]",
        ),
        ("development", [5, 1500], "role 'development': seeds [1500] are reserved"),
        ("development", [2100], "seeds [2100] are reserved"),
        ("development", [1_000_001], "are reserved"),
        ("held_out", [1999], "a held_out spec takes its seeds from [2000, 3000); had [1999]"),
        ("held_out", [1_000_001], "a held_out spec takes its seeds from [2000, 3000)"),
    ],
)
def test_a_seed_outside_the_roles_range_is_refused(role, seeds, expected):
    with pytest.raises(ConfigError) as info:
        sp.spec_from_dict(_doc(role, seeds))
    assert "campaign.seeds: " in str(info.value) and expected in str(info.value)


def test_ranges_are_accepted_at_their_edges():
    sp.spec_from_dict(_doc("tuning", [1000, 1999]))
    sp.spec_from_dict(_doc("held_out", [2000, 2999]))
    sp.spec_from_dict(_doc("development", [999, 3000]))


def test_a_fresh_draw_is_reproducible_new_and_held_out():
    g = sp.load_spec("generalisation")
    a, b, c = sp.redrawn(g, 7), sp.redrawn(g, 7), sp.redrawn(g, 8)
    assert a.to_dict() == b.to_dict() and a.seeds != c.seeds
    assert a.name == "generalisation-fresh7" and a.role == "held_out"
    assert len(a.seeds) == len(g.seeds) and list(a.seeds) == sorted(a.seeds)
    assert all(_in(x, sp.FRESH_SEEDS) for x in a.seeds)
    assert a.conditions.seed != g.conditions.seed
    assert a.redraw.seed == 7 and a.redraw.spec == "generalisation"
    assert tuple(a.redraw.seeds) == g.seeds and a.redraw.conditions_seed == g.conditions.seed
    # the same faults and distribution, other vehicles, other conditions and onsets
    assert (a.faults, a.combined) == (g.faults, g.combined)
    assert a.conditions.model_copy(update={"seed": 0}) == g.conditions.model_copy(
        update={"seed": 0}
    )
    ka = {sp.case_key(x) for x in sp.expand_cases(a)}
    assert not ka & {sp.case_key(x) for x in sp.expand_cases(g)}
    # written out and read back, a fresh draw is the same spec (a resumed run reads it back)
    again = sp.spec_from_dict(tomllib.loads(sp.dump_toml(a.to_dict())))
    assert {sp.case_key(x) for x in sp.expand_cases(again)} == ka


def test_what_cannot_be_redrawn():
    g = sp.load_spec("generalisation")
    with pytest.raises(ConfigError, match="already a fresh draw"):
        sp.redrawn(sp.redrawn(g, 1), 2)
    with pytest.raises(ConfigError, match="paper campaign"):
        sp.redrawn(sp.load_spec("table2"), 1)
    with pytest.raises(ConfigError, match="seed >= 0"):
        sp.redrawn(g, -1)
    # a hand-written spec cannot pass for a fresh draw with hand-picked seeds
    doc = copy.deepcopy(sp.redrawn(g, 1).to_dict())
    doc["campaign"]["seeds"] = [2001]
    with pytest.raises(ConfigError, match=r"a fresh draw takes its seeds from \[1000000"):
        sp.spec_from_dict(doc)
