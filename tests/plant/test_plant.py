"""Tests of articulation.plant: the plant's facts and the functions written on them."""

import dataclasses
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
    LOAD_FRACTIONS,
    LOADED,
    DamperGeometry,
    DamperMounts,
    load_fraction,
    orifice_area_m2,
    static_load_check,
    vehicle_for_load,
)
from articulation.simulator.parameters import BusModel
from articulation.units import GRAVITY_MPS2, bar_to_pa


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


def test_load_cases_are_found_by_name_in_a_read_only_table():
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


def test_non_positive_mount_dimensions_are_refused_naming_them():
    with pytest.raises(ParameterError, match="front_mount_spacing_m"):
        DamperMounts(front_mount_spacing_m=0.0, rear_mount_spacing_m=1.0, rear_mount_offset_m=0.1)
    with pytest.raises(ParameterError, match="rear_mount_offset_m"):
        DamperMounts(front_mount_spacing_m=1.0, rear_mount_spacing_m=1.0, rear_mount_offset_m=-0.1)


def test_valve_area_is_closed_below_the_set_point_linear_across_the_range_and_open_above():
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


# ---- part load -------------------------------------------------------------------------------

FRACTIONS = np.linspace(0.0, 1.0, 41)


def test_load_fractions_0_and_1_are_table1_exactly():
    assert vehicle_for_load(0.0) is EMPTY and vehicle_for_load(0) is EMPTY
    assert vehicle_for_load(1.0) is LOADED and vehicle_for_load(1) is LOADED
    assert vehicle_for_load("part") == vehicle_for_load(0.5) != EMPTY
    assert dict(LOAD_FRACTIONS) == {"empty": 0.0, "part": 0.5, "loaded": 1.0}
    assert BusModel.for_load("empty").vehicle is EMPTY
    assert BusModel.for_load("loaded").vehicle is LOADED
    assert BusModel.for_load("part").vehicle == vehicle_for_load(0.5)
    assert BusModel.for_load(0.25).vehicle == vehicle_for_load(0.25)
    # the interpolation runs into the rows: no step at either end
    for f, row in ((1e-12, EMPTY), (1.0 - 1e-12, LOADED)):
        v = vehicle_for_load(f)
        for field in dataclasses.fields(v):
            assert getattr(v, field.name) == pytest.approx(getattr(row, field.name), rel=1e-9)


def test_bad_loads_are_refused_naming_the_choices():
    for bad in ("half", "Part", -0.01, 1.01, math.nan, math.inf, True, None):
        with pytest.raises(ParameterError, match="load"):
            vehicle_for_load(bad)
    with pytest.raises(ParameterError, match="'empty', 'part', 'loaded' or a fraction"):
        load_fraction("full")


def test_part_load_keeps_the_geometry_and_the_static_balance():
    g = GRAVITY_MPS2
    worst = max(abs(static_load_check(EMPTY)), abs(static_load_check(LOADED)))
    for f in FRACTIONS:
        v = vehicle_for_load(float(f))
        # spec 3.1: only the CG positions move with the load
        assert v.a1 + v.b2 == pytest.approx(5.130, abs=1e-12)
        assert v.c1 - v.b2 == pytest.approx(1.591, abs=1e-12)
        assert v.L3 == pytest.approx(4.914, abs=1e-12)
        # sum of the axle loads against the weight: no worse than Table 1's own rounding
        assert abs(static_load_check(v)) <= worst * (1 + 1e-9)
        # the rear unit's moment balance about the pivot gives the pivot -> axle 3 distance
        # within 2 % of the geometry's, as Table 1's rows do (spec 3.1: 5.00 and 4.95 m)
        assert v.m2 * g * v.c2 / v.Fz3 == pytest.approx(v.L3, rel=0.02)
        # the front unit's moment balance about C1 leaves at most Table 1's residual
        # (spec 3.1: -6.9 kN m empty, -4.5 kN m loaded)
        joint_up = v.m2 * g - v.Fz3  # force of the front unit on the rear at the pivot
        residual = v.Fz1 * v.a1 - v.Fz2 * v.b2 + joint_up * v.c1
        assert -7.0e3 < residual < -4.4e3


def test_part_load_is_the_empty_bus_plus_a_fraction_of_the_passengers():
    # independently of the closed form: the passengers as a second body per unit, placed and
    # spread as Table 1's rows imply, scaled by f, combined by the parallel-axis theorem
    e, ld = EMPTY, LOADED
    units = (
        ("m1", "J1", lambda v: v.a1),  # C1 behind axle 1
        ("m2", "J2", lambda v: v.c2),  # C2 behind the pivot
    )
    for m_name, j_name, x_of in units:
        me, ml = getattr(e, m_name), getattr(ld, m_name)
        je, jl = getattr(e, j_name), getattr(ld, j_name)
        xe, xl = x_of(e), x_of(ld)
        p = ml - me
        xp = (ml * xl - me * xe) / p
        jp = jl - je - me * (xl - xe) ** 2 - p * (xl - xp) ** 2  # passengers' own inertia
        assert jp > 0  # Table 1's rows are a consistent pair
        for f in (0.1, 0.5, 0.8):
            v = vehicle_for_load(f)
            m = me + f * p
            x = (me * xe + f * p * xp) / m
            j = je + me * (x - xe) ** 2 + f * jp + f * p * (x - xp) ** 2
            assert getattr(v, m_name) == pytest.approx(m, rel=1e-12)
            assert x_of(v) == pytest.approx(x, rel=1e-12)
            assert getattr(v, j_name) == pytest.approx(j, rel=1e-12)
    # axle loads: f of the passengers' shares, Table 1's differences
    v = vehicle_for_load(0.3)
    for name in ("Fz1", "Fz2", "Fz3", "K1", "K2", "K3"):
        want = getattr(e, name) + 0.3 * (getattr(ld, name) - getattr(e, name))
        assert getattr(v, name) == pytest.approx(want, rel=1e-12)


def test_part_load_grows_monotonically_with_the_fraction():
    rows = [vehicle_for_load(float(f)) for f in FRACTIONS]
    for name in ("m1", "m2", "J1", "J2", "Fz1", "Fz2", "Fz3"):
        values = np.array([getattr(v, name) for v in rows])
        assert np.all(np.diff(values) > 0), name
    # the CGs move towards the passengers' centroids: forward in the front unit (a1 shrinks),
    # towards the pivot in the rear unit (c2 shrinks, ahead of the rear engine)
    for name in ("a1", "c2"):
        values = np.array([getattr(v, name) for v in rows])
        assert np.all(np.diff(values) < 0), name
