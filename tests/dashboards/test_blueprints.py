"""Blueprints: every view points at a subtree of entities.py, and the saved .rbl loads."""

from __future__ import annotations

import subprocess

import pytest
from rerun.chunk import RrdReader

from articulation.dashboards import entities as ent
from articulation.dashboards.blueprints import default_members, live_blueprint, save_blueprint
from articulation.dashboards.live import rerun_binary
from articulation.errors import ParameterError


def saved_views(path):
    """(display name, origin) of every view in a blueprint file, read back from the file."""
    reader = RrdReader(path)
    (bp,) = reader.blueprints()
    views = {}
    for ch in reader.store(store=bp).stream():
        if not ch.entity_path.startswith("/view/") or ch.entity_path.count("/") != 2:
            continue
        rb = ch.to_record_batch()
        names = rb.schema.names
        if "ViewBlueprint:space_origin" in names:
            origin = rb.column("ViewBlueprint:space_origin").to_pylist()[0][0]
            name = rb.column("ViewBlueprint:display_name").to_pylist()[0][0]
            views[name] = origin
    return bp, views


def test_saved_blueprint_loads_with_every_view(tmp_path):
    path = save_blueprint(tmp_path / "sub" / "live.rbl", "bus-9", window_s=30.0)
    assert path.is_file()
    assert (
        subprocess.run(
            [rerun_binary(), "rrd", "verify", path], capture_output=True, timeout=60
        ).returncode
        == 0
    )
    bp, views = saved_views(path)
    assert bp.application_id == ent.application_id("bus-9")
    vid = "bus-9"
    expected = {
        "Articulation angle [deg]": ent.angle_root(vid),
        "Articulation rate [deg/s]": ent.angle_rate_path(vid),
        "Damper pressure difference vs set point [bar]": ent.damper_root(vid),
        "Top view (health colours)": ent.top_view_root(vid),
        "Joint close-up": ent.top_view_root(vid),
        "Health": ent.health_summary_path(vid),
        "Health state 0 unknown..4 stop": ent.health_states_path(vid),
        "Alarm log": ent.alarms_path(vid),
    }
    member_views = {k: o for k, o in views.items() if k not in expected}
    assert {k: views[k] for k in expected if k in views} == expected
    # one displacement plot per member, titled in mm, on that member's subtree
    assert sorted(member_views.values()) == sorted(
        ent.displacement_member_root(vid, m) for m in default_members()
    )
    assert all(k.endswith("[mm]") for k in member_views)
    # every origin lies in the vehicle's own tree: a blueprint never shows another bus
    assert all(o.startswith(ent.vehicle_root(vid) + "/") for o in views.values())


def test_blueprint_follows_the_member_list():
    bp = live_blueprint("bus-1", members=["bearing", "mount_left"])
    assert bp is not None
    with pytest.raises(ParameterError, match="members"):
        live_blueprint("bus-1", members=[])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"window_s": 0.0}, "window_s"),
        ({"window_s": float("nan")}, "window_s"),
    ],
)
def test_bad_blueprint_arguments_are_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        live_blueprint("bus-1", **kwargs)


def test_blueprint_file_needs_the_rbl_suffix(tmp_path):
    with pytest.raises(ParameterError, match=r"\.rbl"):
        save_blueprint(tmp_path / "live.rrd")
