"""Entity paths: one scheme, no collisions, every monitor series mapped, ids escaped."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from articulation.dashboards import entities as ent
from articulation.dashboards.blueprints import default_members
from articulation.errors import ParameterError
from articulation.units import DEG_PER_RAD, PA_PER_BAR


def all_leaf_paths(vid: str) -> list[str]:
    paths = [ent.angle_path(vid, s) for s in ent.ANGLE_SOURCES]
    paths.append(ent.angle_rate_path(vid))
    paths += [ent.damper_path(vid, s, q) for s in ent.DAMPER_SIDES for q in ent.DAMPER_QUANTITIES]
    paths += [
        ent.displacement_path(vid, m, q)
        for m in default_members()
        for q in ent.DISPLACEMENT_QUANTITIES
    ]
    paths += [ent.health_states_path(vid), ent.health_summary_path(vid), ent.alarms_path(vid)]
    paths += [ent.top_view_path(vid, p) for p in ent.TOP_VIEW_PARTS]
    return paths


def test_leaf_paths_are_distinct_and_under_the_vehicle_root():
    paths = all_leaf_paths("bus-1")
    assert len(paths) == len(set(paths))
    root = ent.vehicle_root("bus-1")
    assert root == "/vehicle/bus-1"
    assert all(p.startswith(root + "/") for p in paths)
    # no leaf is the parent of another leaf: a series never sits on a view's subtree root
    for p in paths:
        assert not any(q.startswith(p + "/") for q in paths)


def test_two_vehicles_never_share_a_path():
    a, b = set(all_leaf_paths("bus-1")), set(all_leaf_paths("bus-10"))
    assert not a & b


def test_series_leaves_carry_a_unit_suffix_with_its_scale():
    for p in all_leaf_paths("v"):
        if "/health/" in p or p.endswith(("/alarms",)) or "/top_view/" in p:
            assert ent.unit_suffix(p) is None
        else:
            assert ent.unit_suffix(p) in ent.SERIES_SCALE
    assert ent.SERIES_SCALE["deg"] == pytest.approx(DEG_PER_RAD)
    assert ent.SERIES_SCALE["bar"] * PA_PER_BAR == pytest.approx(1.0)
    assert ent.SERIES_SCALE["mm"] == 1e3


def test_every_monitor_series_name_is_mapped(run30):
    updates, _ = run30
    names = set().union(*(u.series for u in updates))
    assert {
        "angle/fused",
        "angle/primary",
        "angle/rate",
        "pressure/left/dp",
        "pressure/right/setpoint",
        "displacement/bearing",
    } <= names
    for name in names:
        path = ent.series_path("bus-1", name)
        if name == "angle/fused_sigma" or name.startswith("valve/"):
            assert path is None  # the sigma band; the valve diagnosis goes through health
        else:
            assert path is not None, f"monitor series {name!r} has no entity path"
    assert ent.series_path("bus-1", "angle/redundant") == ent.angle_path("bus-1", "redundant")
    assert ent.series_path("bus-1", "displacement/mount_left") == ent.displacement_path(
        "bus-1", "mount_left", "estimate"
    )
    assert ent.series_path("bus-1", "pressure/middle/dp") is None
    assert ent.series_path("bus-1", "speed") is None


def test_application_and_recording_ids_are_per_vehicle():
    assert ent.application_id("bus-7") == "articulation-bus-7"
    assert ent.recording_id("bus-7") == "bus-7"
    assert ent.application_id("bus-7") != ent.application_id("bus-8")


@given(st.text(min_size=1, max_size=12))
def test_any_vehicle_id_stays_one_path_segment(vid):
    root = ent.vehicle_root(vid)
    assert root.startswith("/vehicle/")
    seg = root[len("/vehicle/") :]
    # unescaped slashes would split the id into several path parts
    unescaped = [i for i, ch in enumerate(seg) if ch == "/" and (i == 0 or seg[i - 1] != "\\")]
    assert not unescaped
    assert ent.angle_path(vid, "fused").startswith(root + "/")


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: ent.angle_path("v", "secondary"), "angle source"),
        (lambda: ent.damper_path("v", "middle", "dp"), "damper side"),
        (lambda: ent.damper_path("v", "left", "flow"), "damper quantity"),
        (lambda: ent.displacement_path("v", "bearing", "limit"), "displacement quantity"),
        (lambda: ent.top_view_path("v", "wheels"), "top-view part"),
        (lambda: ent.vehicle_root(""), "vehicle_id"),
        (lambda: ent.displacement_member_root("v", ""), "member"),
    ],
)
def test_bad_names_are_refused_with_what_was_wrong(call, match):
    with pytest.raises(ParameterError, match=match):
        call()
