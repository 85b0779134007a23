"""Tests of articulation.plant: the plant's facts and the functions written on them."""

import math

import numpy as np
import pytest

from articulation.errors import ParameterError
from articulation.plant import (
    CONTROLLER_PERIOD_S,
    DAMPER_MOUNTS,
    EMPTY,
    HYDRAULICS,
    LEVEL_SET_POINT_PA,
    LOAD_CASES,
    LOADED,
    DamperGeometry,
    DamperMounts,
    orifice_area_m2,
    vehicle_for_load,
)
from articulation.units import bar_to_pa


def test_table1_rows_are_the_specs():
    # vehicle-model spec 3.1, spot checks of both load cases and of the load-free rows
    assert (EMPTY.m1, EMPTY.c1, EMPTY.d3, LOADED.m2, LOADED.c2) == (
        10170.0,
        3.846,
        -1.488,
        12120.0,
        5.433,
    )
    assert (
        DAMPER_MOUNTS.front_mount_spacing_m,
        DAMPER_MOUNTS.rear_mount_spacing_m,
        DAMPER_MOUNTS.rear_mount_offset_m,
    ) == (0.781, 1.857, 0.648)
    assert (
        HYDRAULICS.bulk_modulus_pa,
        HYDRAULICS.chamber_volume_m3,
        HYDRAULICS.piston_area_1_m2,
        HYDRAULICS.piston_area_2_m2,
    ) == (1.5e9, 0.00136, 0.00341, 0.00341)
    assert HYDRAULICS.regulation_range_pa == bar_to_pa(30.0)
    assert LEVEL_SET_POINT_PA == tuple(bar_to_pa(np.array([5.0, 60.0, 120.0, 220.0])))
    assert CONTROLLER_PERIOD_S == 0.01


def test_load_cases_by_name():
    assert vehicle_for_load("empty") is EMPTY and vehicle_for_load("loaded") is LOADED
    assert set(LOAD_CASES) == {"empty", "loaded"}
    with pytest.raises(ParameterError, match="load must be"):
        vehicle_for_load("half")
    with pytest.raises(TypeError):
        LOAD_CASES["half"] = EMPTY  # read-only


def test_derived_geometry_is_the_specs_section_3_3():
    g = DamperGeometry.from_mounts()
    assert g.front_radius_m == pytest.approx(0.39050, abs=1e-5)
    assert g.rear_radius_m == pytest.approx(1.13226, abs=1e-5)
    assert math.degrees(g.beta0_rad) == pytest.approx(34.911, abs=1e-3)
    assert g.neutral_length_m == pytest.approx(0.84223, abs=1e-5)
    s_l, s_p, ds_l, ds_p = g.lengths_and_arms(np.array([0.0]))
    assert s_l[0] == s_p[0] == pytest.approx(g.neutral_length_m, rel=1e-15)
    assert (ds_l[0], ds_p[0]) == pytest.approx((-0.30045, 0.30045), abs=5e-6)


def test_lengths_are_the_distance_between_the_mount_points():
    # spec 7.1 vector form: S_i = |R(-gamma) B_i - A_i| in the front frame
    m, g = DAMPER_MOUNTS, DamperGeometry.from_mounts(DAMPER_MOUNTS)
    gamma = np.linspace(-0.9, 0.9, 37)
    lengths = g.lengths_and_arms(gamma)[:2]
    for side, s in ((1.0, lengths[0]), (-1.0, lengths[1])):
        bx, by = -m.rear_mount_offset_m, side * m.rear_mount_spacing_m / 2
        rx = np.cos(gamma) * bx + np.sin(gamma) * by
        ry = -np.sin(gamma) * bx + np.cos(gamma) * by
        np.testing.assert_allclose(
            s, np.hypot(rx, ry - side * m.front_mount_spacing_m / 2), rtol=1e-13
        )


def test_mounts_are_checked():
    with pytest.raises(ParameterError, match="front_mount_spacing_m"):
        DamperMounts(front_mount_spacing_m=0.0, rear_mount_spacing_m=1.0, rear_mount_offset_m=0.1)
    with pytest.raises(ParameterError, match="rear_mount_offset_m"):
        DamperMounts(front_mount_spacing_m=1.0, rear_mount_spacing_m=1.0, rear_mount_offset_m=-0.1)


def test_valve_law_closed_regulating_open():
    h, p_set = HYDRAULICS, bar_to_pa(60.0)
    dp = p_set + np.array([-1.0, 0.0, 0.5, 1.0, 2.0]) * h.regulation_range_pa
    area = orifice_area_m2(dp, p_set)
    mid = h.orifice_area_min_m2 + 0.5 * (h.orifice_area_max_m2 - h.orifice_area_min_m2)
    np.testing.assert_allclose(
        area,
        [
            h.orifice_area_min_m2,
            h.orifice_area_min_m2,
            mid,
            h.orifice_area_max_m2,
            h.orifice_area_max_m2,
        ],
        rtol=1e-12,
    )
    # a stuck-open spool never closes below its floor
    assert orifice_area_m2(0.0, p_set, h, 3e-5) == 3e-5
