"""Top-view geometry against the spec: rotation, damper lengths (eq E7.1), layout points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from articulation.dashboards import top_view as tv
from articulation.errors import DimensionError, ParameterError
from articulation.layout import default_layout
from articulation.plant import DAMPER_MOUNTS

angles = st.floats(min_value=-1.2, max_value=1.2, allow_nan=False)


@given(angles)
def test_rotation_is_proper_orthogonal(gamma):
    r = tv.rotation(gamma)
    np.testing.assert_allclose(r @ r.T, np.eye(2), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)
    # spec 2.1: R(gamma) rotates counter-clockwise, so F1's x axis points at angle gamma in F2
    np.testing.assert_allclose(r @ [1.0, 0.0], [math.cos(gamma), math.sin(gamma)], atol=1e-15)


def test_rotation_vectorises_over_angles():
    g = np.array([0.0, 0.3, -0.5])
    r = tv.rotation(g)
    assert r.shape == (3, 2, 2)
    for k in range(3):
        np.testing.assert_allclose(r[k], tv.rotation(g[k]), atol=0)


def test_units_at_zero_angle_are_aligned_boxes_either_side_of_the_pivot():
    g = tv.TopViewGeometry()
    front = tv.front_unit_strips_m(0.0, g)[0]
    rear = tv.rear_unit_strips_m(g)[0]
    for outline in (front, rear):
        assert outline.shape == (5, 2)
        np.testing.assert_array_equal(outline[0], outline[-1])  # closed
        np.testing.assert_allclose(np.abs(outline[:, 1]), g.width_m / 2)
    assert front[:, 0].min() == pytest.approx(g.gap_m)
    assert front[:, 0].max() == pytest.approx(g.front_end_m)
    assert rear[:, 0].max() == pytest.approx(-g.gap_m)
    assert rear[:, 0].min() == pytest.approx(-g.rear_end_m)
    axles = [s[0, 0] for s in tv.front_unit_strips_m(0.0, g)[1:]]
    # spec 3.1: axle 2 is c1 - b2 = 1.591 m ahead of the joint, axle 1 a wheelbase of 5.130 m
    # further; axle 3 is c2 + d3 = 4.914 m behind it
    assert axles == pytest.approx([1.591 + 5.130, 1.591])
    assert tv.rear_unit_strips_m(g)[1][0, 0] == pytest.approx(-4.914)


@given(angles)
def test_turning_the_front_unit_keeps_every_distance_to_the_pivot(gamma):
    at0 = tv.front_unit_strips_m(0.0)
    at_g = tv.front_unit_strips_m(gamma)
    for a, b in zip(at0, at_g, strict=True):
        np.testing.assert_allclose(np.hypot(*a.T), np.hypot(*b.T), rtol=1e-12)
        # and every point turns by exactly gamma
        turned = np.arctan2(b[:, 1], b[:, 0]) - np.arctan2(a[:, 1], a[:, 0])
        np.testing.assert_allclose(np.angle(np.exp(1j * turned)), gamma, atol=1e-12)


@given(angles)
def test_damper_segments_have_the_closed_form_length_of_eq_e7_1(gamma):
    j = DAMPER_MOUNTS
    seg = tv.damper_segments_m(gamma, j)
    length = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    # spec [E7.1]: S_i^2 = a^2 + b^2 - 2ab cos(beta_i),
    # beta_L = beta0 - gamma, beta_P = beta0 + gamma
    s1, s2, s2d = j.front_mount_spacing_m, j.rear_mount_spacing_m, j.rear_mount_offset_m
    a, b = s1 / 2, math.hypot(s2 / 2, s2d)
    beta0 = math.atan2(s2d, s2 / 2)
    expected = [
        math.sqrt(a * a + b * b - 2 * a * b * math.cos(beta0 + s * gamma)) for s in (-1.0, 1.0)
    ]
    np.testing.assert_allclose(length, expected, rtol=1e-12)


def test_left_damper_lengthens_in_a_right_turn():
    # gamma < 0: front unit yawed right of the rear unit, the left (+y) side opens up
    s0 = np.linalg.norm(np.diff(tv.damper_segments_m(0.0), axis=1), axis=-1).ravel()
    s = np.linalg.norm(np.diff(tv.damper_segments_m(-0.3), axis=1), axis=-1).ravel()
    assert s[0] > s0[0] and s[1] < s0[1]


def test_member_points_come_from_the_layout_relative_to_the_pivot():
    layout = default_layout()
    ids, pts = tv.member_points_m(layout)
    assert ids == (
        "bearing",
        "metalastik_left",
        "metalastik_right",
        "bumper_left",
        "bumper_right",
        "mount_left",
        "mount_right",
    )
    p = dict(zip(ids, pts, strict=True))
    np.testing.assert_allclose(p["bearing"], [0.0, 0.0], atol=1e-12)
    # the mounts are the rear damper mounts B_i of spec 7.1: a second, independent source
    seg = tv.damper_segments_m(0.0, layout.geometry.mounts)
    np.testing.assert_allclose(p["mount_left"], seg[0, 1], atol=1e-12)
    np.testing.assert_allclose(p["mount_right"], seg[1, 1], atol=1e-12)
    for side in ("left", "right"):
        sign = 1.0 if side == "left" else -1.0
        assert p[f"metalastik_{side}"][1] * sign > 0 and p[f"bumper_{side}"][1] * sign > 0


def test_legend_rows_follow_the_members_so_leader_lines_never_cross():
    ids, pts = tv.member_points_m(default_layout())
    legend = tv.legend_positions_m(pts, x_m=1.5, spacing_m=0.4)
    assert np.all(legend[:, 0] == 1.5)
    np.testing.assert_allclose(np.sort(np.diff(np.sort(legend[:, 1]))), 0.4, atol=1e-12)
    assert legend[:, 1].mean() == pytest.approx(0.0, abs=1e-12)
    # same vertical order as the members (members with equal y are ordered by x)
    order_members = np.lexsort((pts[:, 0], -pts[:, 1]))
    assert np.all(np.diff(legend[order_members, 1]) < 0)


def test_to_screen_flips_y_and_leaves_the_input_alone():
    p = np.array([[1.0, 2.0], [3.0, -4.0]])
    s = tv.to_screen(p)
    np.testing.assert_array_equal(s, [[1.0, -2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(p, [[1.0, 2.0], [3.0, -4.0]])
    with pytest.raises(DimensionError, match="last axis"):
        tv.to_screen(np.zeros((3, 3)))


def test_states_have_ordered_levels_distinct_colours_and_unknown_for_anything_else():
    assert [tv.state_level(s) for s in ("unknown", "ok", "warning", "action", "stop")] == [
        0,
        1,
        2,
        3,
        4,
    ]
    assert tv.state_level(None) == 0 and tv.state_level("bogus") == 0
    assert tv.state_colour("bogus") == tv.STATE_COLOURS["unknown"]
    assert len(set(tv.STATE_COLOURS.values())) == len(tv.STATE_COLOURS)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"width_m": 0.0}, "width_m"),
        ({"gap_m": 20.0}, "gap_m"),
        ({"axle_front_m": (12.0,)}, "axle_front_m"),
        ({"front_end_m": math.nan}, "front_end_m"),
    ],
)
def test_bad_geometry_is_refused(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        tv.TopViewGeometry(**kwargs)


def test_non_finite_angle_is_refused():
    with pytest.raises(ParameterError, match="gamma_rad"):
        tv.front_unit_strips_m(math.nan)
    with pytest.raises(ParameterError, match="gamma_rad"):
        tv.damper_segments_m(math.inf)
