"""Tests of articulation.signal.valves: relief-valve diagnostics and the emergency state.

Streams come from the project's vehicle model (split integrator, 1 ms) and sensor layer
(``articulation.simulator.sensors``: transmitter zero/span/bow errors, noise and 12-bit codes;
gyro bias, scale error, skew and noise; primary-angle errors), so the detector sees what a bus
would send. Fault targets follow the brief: stuck open flagged within 0.5 s of the first joint
motion faster than 2 deg/s at a command >= D1; no false detection on the fault-free Table 2
manoeuvres and straight running with every strategy; stuck closed, sluggish (tau = 0.3 s) and
drift (+-20 bar) classified where the valve regulates; chunk invariance and checkpoints.
"""

import functools
import math
from dataclasses import asdict, fields

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from articulation import checkpoint
from articulation.batches import Batch, Block, grid_range, validate
from articulation.errors import DataError, DimensionError, ParameterError
from articulation.layout import default_layout
from articulation.plant import HYDRAULICS, DamperGeometry, orifice_area_m2
from articulation.signal import valves as vd
from articulation.signal.alarms import AlarmEngine, Lifecycle, Priority
from articulation.signal.valves import (
    ValveDiagnostics,
    ValveDiagnosticsParams,
    ValveMonitor,
    ValveState,
    kernel,
    slots,
)
from articulation.simulator import manoeuvres as mv
from articulation.simulator import parameters as sp
from articulation.simulator import sensors as se
from articulation.simulator.dynamics import orifice_area
from articulation.simulator.faults import Fault
from articulation.simulator.parameters import LEVEL_SET_POINT_PA, BusModel
from articulation.simulator.simulation import Simulator, simulate
from articulation.units import bar_to_pa, deg_to_rad, kmh_to_mps, rad_to_deg

LAYOUT = default_layout()
DEG = math.pi / 180.0
#: The parameters of a version-1 checkpoint (before the isolation rules of issue 11, item 4).
V1_PARAMS = frozenset(
    f.name
    for f in fields(ValveDiagnosticsParams)
    if not f.name.startswith(("chamber_", "fused_"))
    and f.name not in ("angle_source", "rate_sigma_factor")
)
FAULT_STATES = (
    ValveState.STUCK_OPEN,
    ValveState.STUCK_CLOSED,
    ValveState.SLUGGISH,
    ValveState.DRIFT,
)
CHANNELS = (
    "pressure.left.chamber1",
    "pressure.left.chamber2",
    "pressure.right.chamber1",
    "pressure.right.chamber2",
    "valve.left.setpoint",
    "valve.right.setpoint",
    "imu.front.gyro_z",
    "imu.rear.gyro_z",
    "angle.primary",
)
SETPOINTS = np.asarray(LEVEL_SET_POINT_PA)


# ---------------------------------------------------------------------------------------------
# Streams from the simulator and the sensor layer
# ---------------------------------------------------------------------------------------------


@functools.cache
def _manoeuvre(name, speed_kmh, load="empty", mirrored=False):
    man = mv.by_name(name, BusModel.for_load(load), kmh_to_mps(speed_kmh))
    return mv.mirrored(man) if mirrored else man


@functools.cache
def _run(name, speed_kmh, strategy="alg", load="empty", faults=(), mirrored=False):
    """Simulation (1 ms output); ``faults`` is a tuple of (kind, target, severity), onset 0."""
    man = _manoeuvre(name, speed_kmh, load, mirrored)
    fl = [Fault(kind, target, 0.0, sev) for kind, target, sev in faults]
    return simulate(
        BusModel.for_load(load),
        man.steer,
        man.speed,
        man.duration_s,
        strategy,
        faults=fl,
        integrator="split",
        dt_s=1e-3,
        output_dt_s=1e-3,
    )


def _readings(res, t0_s, t1_s, sensors, rng):
    """Every channel's readings on its grid inside [t0_s, t1_s): channel id -> Block."""
    fs = 1.0 / res.dt_s
    out = {}
    for cid in CHANNELS:
        ch = LAYOUT.channel(cid)
        k0, k1 = grid_range(t0_s, t1_s, ch.rate_hz)
        t = np.arange(k0, k1) / ch.rate_hz
        par = se.default_sensor_params(ch.noise_model)
        if ch.kind == "pressure":
            side = "L" if ".left." in cid else "P"
            truth = se.sample_at_channel_times(res[f"p_{side}{cid[-1]}"], res.t_s[0], fs, t)
            y = se.measure_pressure(
                truth, t, par, sensors.by_sensor[ch.sensor], rng, fs_hz=ch.rate_hz
            )
        elif ch.kind == "setpoint":  # the command: the level's set point, not the faulty valve's
            level = se.sample_at_channel_times(res["damping_level"], res.t_s[0], fs, t)
            y = se.measure_setpoint(SETPOINTS[np.rint(level).astype(int)], t, par)
        elif cid.startswith("imu."):
            inst = sensors.by_sensor[ch.sensor].gyro
            truth = se.sample_at_channel_times(
                res["omega1" if ".front." in cid else "omega2"],
                res.t_s[0],
                fs,
                t,
                skew_s=inst.skew_s,
            )
            y = se.measure_gyro(truth, t, par, inst, rng, fs_hz=ch.rate_hz)
        else:
            truth = se.sample_at_channel_times(
                res["gamma"], res.t_s[0], fs, t, latency_s=par.latency_s
            )
            y = se.measure_angle(truth, t, par, sensors.by_sensor[ch.sensor], rng)
        out[cid] = Block(y, None, k0)
    return out


def _streams(res, seed=0):
    """Realistic whole streams of a run; vehicle ``seed`` fixes the sensors' constants."""
    sensors = se.draw_vehicle_sensors(LAYOUT, seed)
    return _readings(res, 0.0, float(res.t_s[-1]), sensors, np.random.default_rng(1000 + seed))


def _cut(blocks, cuts_s):
    """Time-aligned chunks of whole-stream blocks (k0 = 0) at the cut times (s)."""
    t_end = max(b.values.size / LAYOUT.channel(c).rate_hz for c, b in blocks.items())
    edges = [0.0, *sorted(cuts_s), t_end]
    chunks = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        part = {}
        for cid, blk in blocks.items():
            k0, k1 = grid_range(a, b, LAYOUT.channel(cid).rate_hz)
            part[cid] = Block(
                blk.values[k0:k1], None if blk.valid is None else blk.valid[k0:k1], k0
            )
        chunks.append(part)
    return chunks


def _diagnose(res, seed=0, params=None):
    return ValveMonitor(params).process(_streams(res, seed))


def _first(mask, t_s):
    idx = np.flatnonzero(mask)
    return float(t_s[idx[0]]) if idx.size else math.inf


def _first_motion_s(res, min_level=1):
    """First time the true joint rate exceeds 2 deg/s with the command at >= D1, s."""
    moving = (np.abs(res["gamma_rate"]) > 2.0 * DEG) & (res["damping_level"] >= min_level)
    return _first(moving, res.t_s)


def _assert_outputs_equal(a: ValveDiagnostics, b: ValveDiagnostics):
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.array_equal(x, y, equal_nan=True), name


# ---------------------------------------------------------------------------------------------
# Physics: geometry, locked-oil stiffness, the healthy plateau
# ---------------------------------------------------------------------------------------------


def test_arms_are_the_derivative_of_the_mount_geometry():
    # Independent re-derivation: damper lengths from the mount coordinates of spec 7.1 with the
    # rear mounts rotated into the front frame, differentiated numerically.
    m = BusModel.for_load("empty").mounts
    s1, s2, s2d = m.front_mount_spacing_m, m.rear_mount_spacing_m, m.rear_mount_offset_m
    a_l, a_p = np.array([0.0, s1 / 2]), np.array([0.0, -s1 / 2])
    b_l, b_p = np.array([-s2d, s2 / 2]), np.array([-s2d, -s2 / 2])

    def lengths(g):
        rot = np.array([[math.cos(-g), -math.sin(-g)], [math.sin(-g), math.cos(-g)]])
        return np.array([np.linalg.norm(rot @ b_l - a_l), np.linalg.norm(rot @ b_p - a_p)])

    gammas = np.deg2rad([-40.0, -20.0, -5.0, 0.0, 3.0, 17.0, 34.0, 45.0])
    h = 1e-6
    numeric = np.array([(lengths(g + h) - lengths(g - h)) / (2 * h) for g in gammas])
    np.testing.assert_allclose(vd.damper_arms_m(gammas), numeric, rtol=1e-7, atol=1e-9)
    # spec 3.3: dS_L/dgamma(0) = -0.30045 m, dS_P/dgamma(0) = +0.30045 m
    np.testing.assert_allclose(vd.damper_arms_m(0.0)[0], [-0.30045, 0.30045], atol=5e-6)
    # dead centre of the inner damper at beta0 = 34.911 deg (spec 7.1)
    assert abs(vd.damper_arms_m(deg_to_rad(34.911))[0, 0]) < 1e-4


def test_stroke_rates_match_the_simulator():
    res = _run("turn-15m", 25)
    rates = vd.stroke_rates_mps(res["gamma"], res["gamma_rate"])
    np.testing.assert_allclose(rates[:, 0], res["stroke_rate_L"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rates[:, 1], res["stroke_rate_P"], rtol=1e-9, atol=1e-12)
    # the left damper is compressed (positive stroke rate) while gamma_dot > 0 (spec 7.4)
    fast = np.abs(res["gamma_rate"]) > 1 * DEG
    assert np.all(np.sign(rates[fast, 0]) == np.sign(res["gamma_rate"][fast]))
    assert np.all(np.sign(rates[fast, 1]) == -np.sign(res["gamma_rate"][fast]))


def test_locked_stiffness_gives_the_spec_k_gamma():
    h = BusModel.for_load("empty").hydraulics
    kx = vd.locked_stiffness_pa_per_m()
    area = h.piston_area_1_m2
    assert kx == pytest.approx(h.bulk_modulus_pa * area * 2 / h.chamber_volume_m3, rel=1e-12)
    # spec 3.3: k_gamma = 2 K_bm A^2 (1/V1 + 1/V2) (dS/dgamma)^2 = 4.63e6 N m/rad
    arm = abs(vd.damper_arms_m(0.0)[0, 0])
    assert 2 * kx * area * arm**2 == pytest.approx(4.63e6, rel=2e-3)
    # about 394 bar of dp per degree of joint motion while the valve is shut
    assert kx * arm * DEG == pytest.approx(bar_to_pa(394.0), rel=2e-3)


def test_default_parameters_are_the_vehicle_models():
    # Both sides take the plant's facts from articulation.plant: the same numbers, bit for bit.
    model = BusModel.for_load("empty")
    h, m, o = model.hydraulics, model.mounts, model.options
    p = ValveDiagnosticsParams()
    pairs = [
        (p.piston_area_m2, h.piston_area_1_m2),
        (p.piston_area_m2, h.piston_area_2_m2),
        (p.chamber_volume_m3, h.chamber_volume_m3),
        (p.bulk_modulus_pa, h.bulk_modulus_pa),
        (p.discharge_coefficient, h.discharge_coefficient),
        (p.oil_density_kgpm3, h.oil_density_kgpm3),
        (p.orifice_area_max_m2, h.orifice_area_max_m2),
        (p.orifice_area_min_m2, h.orifice_area_min_m2),
        (p.regulation_range_pa, h.regulation_range_pa),
        (p.secondary_relief_pa, h.secondary_relief_pa),
        (p.regulation_range_pa, bar_to_pa(30.0)),
        (p.secondary_relief_pa, bar_to_pa(230.0)),
        (p.front_mount_spacing_m, m.front_mount_spacing_m),
        (p.rear_mount_spacing_m, m.rear_mount_spacing_m),
        (p.rear_mount_offset_m, m.rear_mount_offset_m),
        (p.output_period_s, o.controller_period_s),
    ]
    for mine, theirs in pairs:
        assert mine == theirs
    geo = DamperGeometry.from_mounts(m)
    vec = p.as_vector()
    assert (vec[slots._P_A], vec[slots._P_B], vec[slots._P_BETA0]) == (
        geo.front_radius_m,
        geo.rear_radius_m,
        geo.beta0_rad,
    )
    # the simulator's kernel vector carries the same derived geometry
    kv = sp.kernel_vector(model)
    assert (kv[sp.P_GA], kv[sp.P_GB], kv[sp.P_BETA0], kv[sp.P_S0]) == (
        geo.front_radius_m,
        geo.rear_radius_m,
        geo.beta0_rad,
        geo.neutral_length_m,
    )
    for cid, rate in (
        ("pressure.left.chamber1", p.pressure_rate_hz),
        ("valve.left.setpoint", p.setpoint_rate_hz),
        ("imu.front.gyro_z", p.gyro_rate_hz),
        ("angle.primary", p.angle_rate_hz),
    ):
        assert LAYOUT.channel(cid).rate_hz == rate
    assert LAYOUT.channel("pressure.left.chamber1").unit == "Pa"


def _valve_flow(dp, p_set, p):
    """Forward valve law (eqs P25, P27, P28): flow through the valve at |dp|, m^3/s."""
    area = float(orifice_area_m2(dp, p_set, HYDRAULICS))
    return area * p.discharge_coefficient * math.sqrt(2 * dp / p.oil_density_kgpm3)


@settings(max_examples=200, deadline=None)
@given(
    dp_bar=st.floats(0.0, 300.0),
    p_set_bar=st.floats(0.0, 230.0),
    floor=st.sampled_from([0.0, 1e-6, 5e-5, 2e-4]),
)
def test_the_compiled_valve_law_is_the_plants(dp_bar, p_set_bar, floor):
    # simulator.dynamics.orifice_area is the compiled copy of plant.orifice_area_m2
    h = HYDRAULICS
    dp, p_set = bar_to_pa(dp_bar), bar_to_pa(p_set_bar)
    compiled = orifice_area(
        dp, p_set, h.regulation_range_pa, h.orifice_area_min_m2, h.orifice_area_max_m2, floor
    )
    assert compiled == float(orifice_area_m2(dp, p_set, h, floor))
    # and the diagnosis inverts it: the override of a regulating valve gives back its opening
    if p_set < dp < p_set + h.regulation_range_pa and floor == 0.0:
        flow = compiled * h.discharge_coefficient * math.sqrt(2 * dp / h.oil_density_kgpm3)
        u = kernel._override(
            dp,
            flow,
            h.discharge_coefficient,
            h.oil_density_kgpm3,
            h.orifice_area_min_m2,
            h.orifice_area_max_m2,
            h.regulation_range_pa,
        )
        assert u == pytest.approx(dp - p_set, rel=1e-9, abs=1e-3)


@settings(max_examples=60, deadline=None)
@given(p_set_bar=st.floats(1.0, 230.0), flow=st.floats(1e-6, 4e-3))
def test_plateau_inverts_the_valve_law(p_set_bar, flow):
    p = ValveDiagnosticsParams()
    dp = vd.plateau_pressure_pa(bar_to_pa(p_set_bar), flow)[0]
    assert dp >= bar_to_pa(p_set_bar)
    assert _valve_flow(dp, bar_to_pa(p_set_bar), p) == pytest.approx(flow, rel=1e-6)
    # more flow never needs less pressure
    assert vd.plateau_pressure_pa(bar_to_pa(p_set_bar), 1.1 * flow)[0] >= dp


def test_plateau_without_flow_is_the_set_point():
    ps = bar_to_pa(np.array([5.0, 60.0, 120.0, 220.0]))
    np.testing.assert_array_equal(vd.plateau_pressure_pa(ps, 0.0), ps)


def test_plateau_matches_the_simulated_regulation():
    # Where the simulated valve regulates steadily, its |dp| is the static plateau of the flow.
    res = _run("turn-30m", 45, "D1")
    area = res["orifice_area_L"]
    steady = (area > 1e-7) & (np.abs(np.gradient(res["flow_L"], res.t_s)) < 1e-3)
    assert steady.sum() > 500
    pred = vd.plateau_pressure_pa(res["p_set_L"][steady], res["flow_L"][steady])
    err = np.abs(np.abs(res["dp_L"][steady]) - pred)
    assert np.max(err) < bar_to_pa(0.3)  # the split integrator's regulation error


# ---------------------------------------------------------------------------------------------
# Detection on realistic streams
# ---------------------------------------------------------------------------------------------

TABLE2 = (
    ("turn-15m", 10),
    ("turn-15m", 25),
    ("turn-30m", 25),
    ("turn-30m", 45),
    ("lane-change", 60),
    ("lane-change", 80),
)


@pytest.mark.parametrize(
    ("name", "speed"), TABLE2 + (("straight", 15), ("straight", 50), ("straight", 80))
)
def test_no_false_detection_fault_free(name, speed):
    for i, strategy in enumerate(("alg", "D0", "D1", "D2", "Dmax")):
        res = _run(name, speed, strategy)
        out = _diagnose(res, seed=7 * i + speed)
        assert not np.isin(out.state, FAULT_STATES).any(), (name, speed, strategy)
        assert not out.emergency.any()
        # no transmitter verdict: the chambers change consistently (the D0 lane change at
        # 80 km/h swings to 58 deg, past the consistency test's 35 deg)
        assert not out.transmitter_suspect.any(), (name, speed, strategy)
        if strategy == "D0":  # at 5 bar stuck open cannot be told from healthy
            assert np.all(out.state[-1] == ValveState.NOT_OBSERVABLE)
        if name.startswith("turn") and strategy in ("D1", "D2"):  # the valves regulated
            assert np.all(out.state[-1] == ValveState.OK)
            np.testing.assert_allclose(out.gain[-1], 1.0, atol=0.05)
            assert np.all(np.abs(out.offset_pa[-1]) < bar_to_pa(3.0))


def test_no_false_detection_loaded_bus():
    for name, speed in TABLE2:
        out = _diagnose(_run(name, speed, "alg", load="loaded"), seed=speed)
        assert not np.isin(out.state, FAULT_STATES).any(), (name, speed)
        assert not out.transmitter_suspect.any(), (name, speed)


@pytest.mark.parametrize(
    ("name", "speed", "side", "mirrored"),
    [
        ("turn-30m", 45, "left", False),
        ("turn-30m", 45, "right", False),
        ("turn-30m", 45, "left", True),
        ("lane-change", 60, "left", False),
        ("lane-change", 60, "right", True),
    ],
)
def test_stuck_open_flagged_within_half_a_second_of_motion(name, speed, side, mirrored):
    res = _run(
        name, speed, "alg", faults=(("valve_stuck_open", f"valve_{side}", 1.0),), mirrored=mirrored
    )
    col = 0 if side == "left" else 1
    t_motion = _first_motion_s(res)
    assert math.isfinite(t_motion)
    for seed in (0, 5):
        out = _diagnose(res, seed)
        t_flag = _first(out.state[:, col] == ValveState.STUCK_OPEN, out.t_s)
        assert t_flag <= t_motion + 0.5, (seed, t_flag, t_motion)
        assert _first(out.emergency, out.t_s) == t_flag
        assert out.state[-1, col] == ValveState.STUCK_OPEN
        assert not np.isin(out.state[:, 1 - col], FAULT_STATES).any()
        assert out.state[-1, 1 - col] == ValveState.OK
        assert out.gain[-1, col] < 0.1  # the pressure gain collapses


def test_stuck_open_found_by_the_motion_path_alone():
    # Without the angle the left/right symmetry test is off: the build-up model and the rate
    # gate alone must find the valve, within 0.5 s of clear joint motion.
    res = _run("turn-30m", 45, "alg", faults=(("valve_stuck_open", "valve_left", 1.0),))
    out = _diagnose(res, 3, ValveDiagnosticsParams(use_angle=False))
    t_flag = _first(out.state[:, 0] == ValveState.STUCK_OPEN, out.t_s)
    assert t_flag <= _first_motion_s(res) + 0.5
    assert not np.isin(out.state[:, 1], FAULT_STATES).any()


def test_stuck_open_at_d0_is_not_observable():
    res = _run("turn-15m", 10, "alg", faults=(("valve_stuck_open", "valve_left", 1.0),))
    assert np.all(res["damping_level"] == 0)
    out = _diagnose(res, 2)
    assert not np.isin(out.state, FAULT_STATES).any()
    assert not out.emergency.any()
    assert np.all(out.state[1:] == ValveState.NOT_OBSERVABLE)


def test_stuck_closed_classified():
    res = _run("turn-30m", 45, "alg", faults=(("valve_stuck_closed", "valve_left", 1.0),))
    assert np.max(np.abs(res["dp_L"])) > bar_to_pa(225)  # the secondary relief holds it
    out = _diagnose(res, 4)
    assert out.state[-1, 0] == ValveState.STUCK_CLOSED
    assert not np.isin(out.state[:, 1], FAULT_STATES).any()
    assert not out.emergency.any()  # over-damped, not a loss of damping (default)
    assert out.gain[-1, 0] > 3.0  # plateau ~230 bar against a 60 bar command
    out = _diagnose(res, 4, ValveDiagnosticsParams(emergency_on_stuck_closed=True))
    assert out.emergency[-1]


@pytest.mark.parametrize("drift_bar", [20.0, -20.0])
def test_drift_classified_and_estimated(drift_bar):
    res = _run(
        "turn-30m",
        45,
        "alg",
        faults=(("valve_setpoint_drift", "valve_right", bar_to_pa(drift_bar)),),
    )
    out = _diagnose(res, 6)
    assert out.state[-1, 1] == ValveState.DRIFT
    assert not np.isin(out.state[:, 0], FAULT_STATES).any()
    assert out.state[-1, 0] == ValveState.OK
    # offset estimate: the transmitters' error band (about +-3 bar on dp) is the tolerance
    assert abs(out.offset_pa[-1, 1] - bar_to_pa(drift_bar)) < bar_to_pa(3.0)
    assert not out.emergency.any()


@pytest.mark.parametrize("name", ["turn-15m", "turn-30m"])
def test_sluggish_classified_and_time_constant_fitted(name):
    res = _run(name, 25, "alg", faults=(("valve_sluggish", "valve_left", 0.3),))
    assert len(np.unique(res["damping_level"])) > 1  # the algorithm steps D1 -> D0
    taus = []
    for seed in range(6):  # six vehicles: the transmitters' offsets differ
        out = _diagnose(res, seed)
        assert out.state[-1, 0] == ValveState.SLUGGISH
        assert out.time_constant_s[-1, 1] < 0.05  # the healthy valve follows its steps
        assert not np.isin(out.state[:, 1], FAULT_STATES).any()
        taus.append(out.time_constant_s[-1, 0])
    # offsets of about +-2 bar on a 55 bar step scatter the fit by about +-10 %; on average the
    # estimate is unbiased to within a few per cent
    assert np.all(np.abs(np.array(taus) - 0.3) < 0.05)
    assert np.mean(taus) == pytest.approx(0.3, abs=0.02)


def test_gyro_bias_is_learnt_from_the_locked_joint():
    # A 1.8 deg/s offset on the front gyro (3.6 sigma of the difference) in straight running at
    # D1: a fixed 2 deg/s gate would be close to firing; the zero-rate test learns it.
    res = _run("straight", 50, "D1")
    blocks = _streams(res, seed=11)
    offset = 1.8 * DEG
    g = blocks["imu.front.gyro_z"]
    blocks["imu.front.gyro_z"] = Block(g.values + offset, None, g.k0)
    out = ValveMonitor().process(blocks)
    sensors = se.draw_vehicle_sensors(LAYOUT, 11)
    b_true = (
        offset
        + sensors.by_sensor["imu_front"].gyro.bias_radps
        - sensors.by_sensor["imu_rear"].gyro.bias_radps
    )
    assert out.bias_blocks[-1] > 100
    assert abs(out.rate_bias_radps[-1] - b_true) < 0.03 * DEG
    assert np.nanmax(np.abs(out.rate_radps[out.t_s > 1.0])) < 0.3 * DEG
    assert not np.isin(out.state, FAULT_STATES).any()


def test_external_rate_source():
    # A fused rate (here the truth plus white noise at 100 Hz) instead of the gyro pair, with
    # its 1-sigma.
    res = _run("turn-30m", 45, "alg", faults=(("valve_stuck_open", "valve_right", 1.0),))
    blocks = {c: b for c, b in _streams(res, seed=9).items() if not c.startswith("imu.")}
    t = np.arange(int(res.t_s[-1] * 100)) / 100
    rate = np.interp(t, res.t_s, res["gamma_rate"]) + np.random.default_rng(9).normal(
        0, 0.05 * DEG, t.size
    )
    blocks[vd.EXTERNAL_RATE_KEY] = Block(rate, None, 0)
    blocks[vd.EXTERNAL_RATE_SIGMA_KEY] = Block(np.full(t.size, 0.05 * DEG), None, 0)
    params = ValveDiagnosticsParams(rate_source="external", use_angle=False)
    out = ValveMonitor(params).process(blocks)
    assert _first(out.state[:, 1] == ValveState.STUCK_OPEN, out.t_s) <= _first_motion_s(res) + 0.5
    assert out.state[-1, 0] == ValveState.OK
    assert np.all(out.rate_bias_radps == 0.0)  # no bias learning on a fused rate
    # an uncertain rate (a fused rate from the primary alone) raises the motion threshold:
    # 3 sigma of 3 deg/s put it above the turn's peak rate, so no motion is judged
    blocks[vd.EXTERNAL_RATE_SIGMA_KEY] = Block(np.full(t.size, 3.0 * DEG), None, 0)
    vague = ValveMonitor(params).process(blocks)
    assert np.max(np.abs(res["gamma_rate"])) < 11.0 * DEG
    assert not np.any(vague.state == ValveState.STUCK_OPEN)
    assert np.all(vague.regulating_fraction == 0.0)


def test_state_codes_match_the_kernel():
    assert [int(s) for s in ValveState] == list(range(7))
    assert (slots._OPEN, slots._CLOSED, slots._SLUGGISH, slots._DRIFT) == tuple(FAULT_STATES)
    assert (slots._UNKNOWN, slots._OK, slots._NOT_OBS) == (
        ValveState.UNKNOWN,
        ValveState.OK,
        ValveState.NOT_OBSERVABLE,
    )


def test_swapped_chamber_channels_are_not_a_valve_fault():
    res = _run("turn-30m", 45, "D1")
    blocks = _streams(res, seed=1)
    blocks["pressure.left.chamber1"], blocks["pressure.left.chamber2"] = (
        blocks["pressure.left.chamber2"],
        blocks["pressure.left.chamber1"],
    )
    out = ValveMonitor().process(blocks)
    assert out.wrong_sign_s[-1, 0] > 0.5
    assert out.wrong_sign_s[-1, 1] == 0.0
    assert out.state[-1, 0] == ValveState.UNKNOWN
    assert not np.isin(out.state, FAULT_STATES).any()


# ---------------------------------------------------------------------------------------------
# Streaming contract
# ---------------------------------------------------------------------------------------------


@functools.cache
def _excerpt():
    """5 s of a sluggish-valve run (a set-point step while regulating, lag fit, bias learning,
    symmetry blocks), with a dropout and a NaN in it, as whole-stream blocks."""
    res = _run("turn-15m", 25, "alg", faults=(("valve_sluggish", "valve_left", 0.3),))
    full = _streams(res, seed=2)
    out = {}
    for cid, b in full.items():
        n = int(round(5.0 * LAYOUT.channel(cid).rate_hz))
        values = b.values[:n].copy()
        valid = np.ones(n, dtype=bool)
        if cid == "pressure.right.chamber2":
            valid[2400:2460] = False
        if cid == "imu.rear.gyro_z":
            values[700] = np.nan
        out[cid] = Block(values, valid, 0)
    return out


@functools.cache
def _whole():
    return ValveMonitor().process(_excerpt())


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cuts=st.lists(st.floats(0.0005, 4.9995), min_size=1, max_size=8))
def test_chunk_invariance_over_batch_splits(cuts):
    mon = ValveMonitor()
    parts = [mon.process(chunk) for chunk in _cut(_excerpt(), cuts)]
    _assert_outputs_equal(ValveDiagnostics.concatenate(parts), _whole())


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_chunk_invariance_with_independent_channel_cuts(data):
    # Each channel cut at its own points, the pieces of different channels interleaved at
    # random: the monitor buffers until every stream has covered a sample's time.
    queues = {}
    for cid, b in _excerpt().items():
        n = b.values.size
        cuts = sorted(set(data.draw(st.lists(st.integers(1, n - 1), max_size=4), label=cid)))
        edges = [0, *cuts, n]
        queues[cid] = [
            Block(b.values[a:c], b.valid[a:c], a)
            for a, c in zip(edges[:-1], edges[1:], strict=True)
        ]
    rnd = data.draw(st.randoms(use_true_random=False), label="interleaving")
    mon = ValveMonitor()
    outs = []
    while queues:
        cid = rnd.choice(sorted(queues))
        outs.append(mon.process({cid: queues[cid].pop(0)}))
        if not queues[cid]:
            del queues[cid]
    _assert_outputs_equal(ValveDiagnostics.concatenate(outs), _whole())


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(cut=st.floats(0.01, 4.99), more=st.floats(0.01, 4.99))
def test_checkpoint_restore_continues_exactly(cut, more):
    chunks = _cut(_excerpt(), sorted({cut, more}))
    first = ValveMonitor()
    head = first.process(chunks[0])
    blob = checkpoint.dumps(first.state_dict())  # plain data: no pickle
    restored = ValveMonitor.from_state_dict(checkpoint.loads(blob))
    tail = [restored.process(c) for c in chunks[1:]]
    _assert_outputs_equal(ValveDiagnostics.concatenate([head, *tail]), _whole())
    # restored with the parameters given (equal to the checkpoint's)
    again = ValveMonitor.from_state_dict(checkpoint.loads(blob), ValveDiagnosticsParams())
    _assert_outputs_equal(
        ValveDiagnostics.concatenate([again.process(c) for c in chunks[1:]]),
        ValveDiagnostics.concatenate(tail),
    )
    assert again.emergency == restored.emergency


def _stepped(blocks, cid="pressure.left.chamber1", at_s=1.0, step_pa=10e5):
    """The blocks with a reading step of ``step_pa`` (Pa) of one chamber's transmitter from
    ``at_s`` (s)."""
    out = dict(blocks)
    b = blocks[cid]
    values = b.values.copy()
    values[int(round(at_s * LAYOUT.channel(cid).rate_hz)) :] += step_pa
    out[cid] = Block(values, b.valid, b.k0)
    return out


def test_an_offset_step_is_the_transmitters_and_outlives_a_restart():
    # A 10 bar step of one chamber that its partner does not mirror (V1 dp1 + V2 dp2 = 0):
    # that transmitter's OFFSET, estimated to 0.3 bar, never a valve fault (the excerpt's
    # valve is sluggish, which the corrected reading still shows); a restart after a gap keeps
    # the verdict and the estimate (the step is not seen again), a fresh monitor does not.
    wrong = (ValveState.STUCK_OPEN, ValveState.STUCK_CLOSED, ValveState.DRIFT)
    chunks = _cut(_stepped(_excerpt()), [2.0])
    mon = ValveMonitor()
    head = mon.process(chunks[0])
    first = _first(head.transmitter[:, 0, 0] == vd.TransmitterState.OFFSET, head.t_s)
    assert 1.0 < first <= 1.2
    assert np.all(head.transmitter[:, 1] == vd.TransmitterState.OK)  # the right damper's
    assert head.transmitter_offset_pa[-1, 0, 0] == pytest.approx(10e5, abs=3e4)
    assert not np.isin(head.state, wrong).any()
    tail = mon.restarted().process(chunks[1])
    assert np.all(tail.transmitter[:, 0, 0] == vd.TransmitterState.OFFSET)
    assert np.all(tail.transmitter_offset_pa[:, 0, 0] == head.transmitter_offset_pa[-1, 0, 0])
    assert np.all(tail.transmitter_suspect[:, 0]) and not np.isin(tail.state, wrong).any()
    unstepped = ValveMonitor().process(_cut(_excerpt(), [2.0])[1])
    assert tail.state[-1, 0] == unstepped.state[-1, 0] == ValveState.SLUGGISH
    fresh = ValveMonitor().process(chunks[1])
    assert not np.any(fresh.transmitter[:, 0, 0] == vd.TransmitterState.OFFSET)


def test_a_version_1_checkpoint_still_loads():
    # A checkpoint of before the chamber consistency: its state without the new slots, its
    # parameters without the new fields. It continues like the uninterrupted run (the
    # consistency test judges again from the second full block, and this stream has no fault
    # it would see).
    chunks = _cut(_excerpt(), [1.5])  # before the excerpt's dropout, whose flags are new in 2
    mon = ValveMonitor()
    head = mon.process(chunks[0])
    d = mon.state_dict()
    new = set(asdict(ValveDiagnosticsParams())) - V1_PARAMS
    v1 = {
        **d,
        "version": 1,
        "params": {k: v for k, v in d["params"].items() if k not in new},
        "state": np.concatenate(
            [
                d["state"][: slots._G_BLK_ANG_SUM],
                *(
                    d["state"][o : o + slots._V_N_V1]
                    for o in (slots._G_END, slots._G_END + slots._V_N)
                ),
            ]
        ),
    }
    assert v1["state"].shape == (slots.N_STATE_V1,)
    restored = ValveMonitor.from_state_dict(checkpoint.loads(checkpoint.dumps(v1)))
    _assert_outputs_equal(
        ValveDiagnostics.concatenate([head, restored.process(chunks[1])]), _whole()
    )


def test_read_only_streams_run_the_one_compiled_kernel():
    # Decoded Arrow batches hand over read-only arrays, the monitor's fused streams writable
    # ones: both must reach the kernel as the same types (one compiled specialisation; a mixed
    # tuple compiled a second one, 45-60 s inside the service's first request), with the same
    # output.
    def frozen(b):
        values = b.values.copy()
        values.flags.writeable = False
        valid = None if b.valid is None else b.valid.copy()
        if valid is not None:
            valid.flags.writeable = False
        return Block(values, valid, b.k0)

    blocks = {c: frozen(b) for c, b in _excerpt().items()}
    _assert_outputs_equal(ValveMonitor().process(blocks), _whole())
    assert len(kernel._run.signatures) == 1, kernel._run.signatures


def test_a_restarted_monitor_starts_afresh_with_the_same_parameters():
    chunks = _cut(_excerpt(), [2.0])
    params = ValveDiagnosticsParams(rate_threshold_radps=0.05)
    mon = ValveMonitor(params)
    assert len(mon.process(chunks[0])) > 0
    fresh = mon.restarted()
    assert fresh.params == params and fresh.processed_until_s == -math.inf
    # the restarted monitor is that of a stream beginning after the gap
    _assert_outputs_equal(fresh.process(chunks[1]), ValveMonitor(params).process(chunks[1]))


def test_batches_with_missing_channels_do_not_stall():
    blocks = _excerpt()
    cuts = [1.0, 2.0, 3.0, 4.0]
    mon = ValveMonitor()
    outs = []
    for i, chunk in enumerate(_cut(blocks, cuts)):
        if i == 2:  # the IMUs are silent in this batch
            chunk = {c: b for c, b in chunk.items() if not c.startswith("imu.")}
        edges = [0.0, *cuts, 5.0]
        wire = {
            c: Block(np.nan_to_num(b.values), b.valid & np.isfinite(b.values))
            for c, b in chunk.items()
        }  # a batch carries finite fillers, not NaN
        batch = validate(Batch("bus-1", i, edges[i], edges[i + 1], wire), LAYOUT)
        outs.append(mon.process(batch.blocks, t_start_s=batch.t_start_s, t_end_s=batch.t_end_s))
    out = ValveDiagnostics.concatenate(outs)
    assert out.t_s.size == 500 and out.t_s[-1] == pytest.approx(5.0)
    silent = (out.t_s > 2.02) & (out.t_s <= 3.0)
    assert np.all(np.isnan(out.rate_radps[silent]))
    assert np.all(np.isfinite(out.rate_radps[out.t_s > 3.1]))


# ---------------------------------------------------------------------------------------------
# Alarm-engine inputs and the closed loop with the damping control
# ---------------------------------------------------------------------------------------------


def test_conditions_raise_a_critical_stuck_open_alarm():
    res = _run("lane-change", 60, "alg", faults=(("valve_stuck_open", "valve_left", 1.0),))
    out = _diagnose(res, 0)
    conds = vd.valve_conditions(out)
    assert {c.alarm_id for c in conds} == {
        f"valve_{s}.{k}" for s in vd.SIDES for k in vd.FAULT_KINDS
    }
    times = np.array(sorted({c.t_s for c in conds}))
    np.testing.assert_allclose(np.diff(times), 0.1, atol=1e-9)
    engine = AlarmEngine(vd.valve_alarm_policies())
    engine.process(conds)
    status = engine.status("valve_left.stuck_open")
    assert status.lifecycle == Lifecycle.ACTIVE_UNACKED
    assert engine.state("valve_left.stuck_open").priority == Priority.CRITICAL
    assert engine.annunciated() == ["valve_left.stuck_open"]
    raised = [c.t_s for c in conds if c.alarm_id == "valve_left.stuck_open" and c.active]
    assert raised[0] <= _first_motion_s(res) + 0.5


def test_conditions_are_suppressed_where_stuck_open_is_not_observable():
    out = _diagnose(_run("turn-15m", 10, "D0"), 0)
    conds = [c for c in vd.valve_conditions(out) if c.alarm_id.endswith("stuck_open")]
    assert conds and not any(c.valid for c in conds)
    engine = AlarmEngine(vd.valve_alarm_policies())
    engine.process(vd.valve_conditions(out))
    assert engine.annunciated() == []


def _co_simulate(name, speed_kmh, react, chunk_s=0.1, seed=3):
    """Simulator and monitor in chunks; the emergency flag goes back as ``joint_fault``."""
    man = _manoeuvre(name, speed_kmh)
    sim = Simulator(
        BusModel.for_load("empty"),
        man.steer,
        man.speed,
        "alg",
        faults=[Fault("valve_stuck_open", "valve_left", 0.0, 1.0)],
        integrator="split",
        dt_s=1e-3,
        output_dt_s=1e-3,
    )
    sensors = se.draw_vehicle_sensors(LAYOUT, seed)
    rng = np.random.default_rng(seed)
    mon = ValveMonitor()
    flag_s = None
    t = 0.0
    while t < man.duration_s - 1e-9:
        t_next = min(round(t + chunk_s, 9), man.duration_s)
        sim.run_until(t_next)
        mon.process(_readings(sim.result(), t, t_next, sensors, rng))
        if react and flag_s is None and mon.emergency:
            sim.set_emergency("joint_fault", True)
            flag_s = sim.t_s
        t = t_next
    return flag_s, sim.result()


@pytest.mark.parametrize("speed", [80, 60])
def test_closed_loop_emergency_sends_the_damping_to_dmax(speed):
    flag_s, res = _co_simulate("lane-change", speed, react=True)
    free = _run("lane-change", speed, "alg", faults=(("valve_stuck_open", "valve_left", 1.0),))
    # flagged as the lane change (t = 2 s) starts loading the joint, before any fast motion
    assert flag_s is not None and flag_s <= min(_first_motion_s(free) + 0.5, 2.5)
    after = res.t_s >= flag_s - 1e-9
    level, emergency = res["damping_level"][after], res["emergency"][after]
    # the controller runs every 10 ms: Dmax from the first tick at or after the flag
    first_tick = np.flatnonzero(level == 3)[0]
    assert res.t_s[after][first_tick] - flag_s <= 0.01 + 1e-9
    assert np.all(level[first_tick:] == 3)
    joint_fault_bit = 4  # the control's record of the active emergency causes
    assert np.all(emergency[first_tick:].astype(int) & joint_fault_bit)
    assert np.all(res["p_set_P"][after][first_tick:] == pytest.approx(bar_to_pa(220.0)))
    assert np.all(res["damping_level"][res.t_s < flag_s - 0.011] < 3)
    # effect on the articulation after the flag, against the same fault without the reaction
    healthy = _run("lane-change", speed, "alg")
    late = free.t_s >= flag_s

    def peak(r, mask):
        return rad_to_deg(np.max(np.abs(r["gamma"][mask])))

    p_react, p_free, p_ok = peak(res, after), peak(free, late), peak(healthy, late)
    assert p_react <= p_free + 1e-3
    if speed == 60:  # D1: one valve alone lets the joint swing; Dmax on the other stops it
        assert p_free > 5 * p_ok and p_react < 0.2 * p_free
    else:  # D2: the remaining damper never yields, the joint stays locked either way
        assert p_free < 0.3 and p_react < 0.3


# ---------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "change",
    [
        {"rate_threshold_radps": -1.0},
        {"pressure_rate_hz": 999.5},
        {"rate_source": "compass"},
        {"output_period_s": 0.0105},
        {"condition_period_s": 0.015},
        {"lag_fraction_low": 0.95},
        {"build_margin": 0.0},
        {"settle_s": math.nan},
    ],
)
def test_bad_parameters_are_refused(change):
    with pytest.raises(ParameterError):
        ValveDiagnosticsParams(**change)


def test_bad_streams_are_refused():
    blocks = _excerpt()
    mon = ValveMonitor()
    mon.process(_cut(blocks, [1.0])[0])
    gap = {"pressure.left.chamber1": Block(np.zeros(10), None, 1005)}
    with pytest.raises(DataError, match="pressure.left.chamber1"):
        mon.process(gap)
    with pytest.raises(DimensionError):
        mon.process({"pressure.left.chamber2": Block(np.zeros(4), np.ones(3, bool), 1000)})
    with pytest.raises(DataError, match="k0"):
        ValveMonitor().process({"valve.left.setpoint": Block(np.zeros(3))})
    with pytest.raises(DataError, match="parameters"):
        ValveMonitor.from_state_dict(
            mon.state_dict(), ValveDiagnosticsParams(rate_threshold_radps=0.05)
        )
    with pytest.raises(ParameterError, match="t_end_s"):
        ValveMonitor().process({}, t_start_s=0.0)
    with pytest.raises(ParameterError):
        vd.plateau_pressure_pa(-1.0, 1e-4)
    with pytest.raises(DimensionError):
        vd.stroke_rates_mps(np.zeros(3), np.zeros(4))


# ---------------------------------------------------------------------------------------------
# A valve that sticks open while its damper holds pressure (the demo's bus-1 at 240 s)
# ---------------------------------------------------------------------------------------------


def _held_pressure_release(rng, t_end_s=4.0, t_fail_s=2.0, t_swing_s=3.0):
    """Synthetic streams on a straight at D1 (60 bar), joint at rest with mirrored held
    pressures (left -8 bar, right +8 bar). At ``t_fail_s`` the left valve sticks open and its
    held pressure vanishes at once; the right one keeps its oil. From ``t_swing_s`` a slow swing
    builds the right damper's pressure by 80 bar/s for 0.2 s while the open left stays at 0."""
    p_pre = bar_to_pa(120.0)
    out = {}
    for cid in CHANNELS:
        ch = LAYOUT.channel(cid)
        k0, k1 = grid_range(0.0, t_end_s, ch.rate_hz)
        t = np.arange(k0, k1) / ch.rate_hz
        if ch.kind == "pressure":
            if ".left." in cid:
                dp = np.where(t < t_fail_s, bar_to_pa(-8.0), 0.0)
            else:
                dp = bar_to_pa(8.0) + bar_to_pa(80.0) * np.clip(t - t_swing_s, 0.0, 0.2)
            sign = 1.0 if cid.endswith("2") else -1.0  # dp = p2 - p1
            y = p_pre + sign * dp / 2 + rng.normal(0.0, bar_to_pa(0.1), t.size)
        elif ch.kind == "setpoint":
            y = np.full(t.size, bar_to_pa(60.0))
        elif cid.startswith("imu."):
            y = rng.normal(0.0, deg_to_rad(0.05), t.size)
        else:
            y = np.zeros(t.size)
        out[cid] = Block(y, None, k0)
    return out


def test_release_of_held_pressure_does_not_convict_the_healthy_valve():
    # Before the fix the symmetry test read the left damper's release (8 bar in one 0.1 s
    # block, the right one unchanged and below 0.25 x 60 bar) as "the other damper moved and
    # this one did not": the healthy right valve was stuck open from 2.1 s on.
    out = ValveMonitor().process(_held_pressure_release(np.random.default_rng(7)))
    right = out.state[:, 1]
    assert not np.any(right == ValveState.STUCK_OPEN)
    assert np.all(out.open_cusum_s[:, 1] == 0.0)
    # the genuinely open left valve is still found once the right damper builds pressure
    # alone: within two 0.1 s blocks of the swing's start
    t_left = _first(out.state[:, 0] == ValveState.STUCK_OPEN, out.t_s)
    assert 3.0 < t_left <= 3.2 + 1e-9
    assert out.emergency[out.t_s > t_left].all()


def _frozen(blocks, cid="pressure.left.chamber1", at_s=1.0):
    """The blocks with one chamber's reading frozen at its value at ``at_s`` (s) from then on."""
    out = dict(blocks)
    b = blocks[cid]
    values = b.values.copy()
    k = int(round(at_s * LAYOUT.channel(cid).rate_hz))
    values[k:] = values[k]
    out[cid] = Block(values, b.valid, b.k0)
    return out


def test_no_lag_is_fitted_on_a_chamber_rebuilt_from_its_partner():
    # After the stuck verdict the left chamber 1 is rebuilt from chamber 2 (V1 dp1 + V2 dp2 =
    # 0): the plateau's shape holds, its level only to a few bar, and the lag fit reads the
    # level's way between two plateaus, so it takes none of those samples (in the pilot
    # campaigns a stuck transmitter alone raised valve_left.sluggish in 4 of 6 drives). The
    # healthy drive fits the left valve's lag over the same set-point steps.
    res = _run("turn-15m", 25, "alg")
    blocks = _streams(res, seed=2)
    healthy = ValveMonitor().process(blocks)
    stuck = ValveMonitor().process(_frozen(blocks))
    verdict = _first(stuck.transmitter[:, 0, 0] == vd.TransmitterState.STUCK, stuck.t_s)
    assert verdict < stuck.t_s[-1] - 5.0
    after = stuck.t_s > verdict
    assert np.isfinite(healthy.time_constant_s[after, 0]).any()
    assert not np.isfinite(stuck.time_constant_s[after, 0]).any()
    assert not np.isin(stuck.state[:, 0], FAULT_STATES).any()
