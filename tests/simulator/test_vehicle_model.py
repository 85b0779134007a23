"""Physics checks of the vehicle model against the spec's section-16 sanity values and laws."""

import math

import numpy as np
import pytest

from articulation.plant import DamperGeometry
from articulation.simulator import manoeuvres as mv
from articulation.simulator.dynamics import (
    N_OUTPUTS,
    N_STATES,
    O_MD,
    S_GAMMA,
    S_PL1,
    S_PL2,
    S_PP1,
    S_PP2,
    S_PSI1,
    S_U,
    S_V,
    S_W1,
    S_W2,
    S_X1,
    S_Y1,
    S_Z,
    rhs,
)
from articulation.simulator.inputs import constant, sine_period
from articulation.simulator.integrators import rk4_step
from articulation.simulator.parameters import (
    EMPTY,
    LEVEL_SET_POINT_PA,
    LOADED,
    BusModel,
    kernel_vector,
    static_load_check,
)
from articulation.simulator.simulation import Simulator, simulate
from articulation.simulator.stability import max_real_eigenvalue, snaking_onset
from articulation.units import kmh_to_mps

EMPTY_MODEL = BusModel.for_load("empty")


def test_table1_rows_give_the_spec_lengths_and_balance_the_static_loads():
    for v in (EMPTY, LOADED):
        assert v.a1 + v.b2 == pytest.approx(5.130, abs=1e-9)
        assert v.c1 - v.b2 == pytest.approx(1.591, abs=1e-9)
        assert v.L3 == pytest.approx(4.914, abs=1e-9)
        assert abs(static_load_check(v)) < 2e-3


def test_damper_geometry_gives_the_spec_lengths_angle_and_arms():
    g = DamperGeometry.from_mounts(EMPTY_MODEL.mounts)
    assert g.neutral_length_m == pytest.approx(0.84223, rel=1e-4)
    assert math.degrees(g.beta0_rad) == pytest.approx(34.911, abs=1e-3)
    s_l, s_p, ds_l, ds_p = g.lengths_and_arms(0.0)
    assert (ds_l, ds_p) == pytest.approx((-0.30045, 0.30045), rel=1e-4)
    s_l, s_p, ds_l, ds_p = g.lengths_and_arms(math.radians(20.0))
    assert (s_l, s_p) == pytest.approx((0.7616, 0.9624), abs=1e-4)
    assert (ds_l, ds_p) == pytest.approx((-0.1494, 0.3759), abs=1e-4)
    assert g.lengths_and_arms(g.beta0_rad)[2] == pytest.approx(0.0, abs=1e-12)
    # the arms are the derivatives of the lengths (independent check by finite differences)
    gam = np.linspace(-0.8, 0.8, 33)
    h = 1e-6
    lp, lm = g.lengths_and_arms(gam + h), g.lengths_and_arms(gam - h)
    np.testing.assert_allclose((lp[0] - lm[0]) / (2 * h), g.lengths_and_arms(gam)[2], atol=1e-8)


@pytest.mark.parametrize("level, kNm", [(0, 1.02), (1, 12.3), (2, 24.6), (3, 45.1)])
def test_breakaway_moment_of_each_level_is_the_papers_value(level, kNm):
    arm = abs(DamperGeometry.from_mounts(EMPTY_MODEL.mounts).lengths_and_arms(0.0)[2])
    moment = 2 * LEVEL_SET_POINT_PA[level] * EMPTY_MODEL.hydraulics.piston_area_1_m2 * arm
    assert moment / 1e3 == pytest.approx(kNm, rel=5e-3)


def test_locked_joint_stiffness_from_the_kernel_is_4_63e6_nm_per_rad():
    """Drive the articulation slowly with closed valves and read M_d: k = 4.63e6 N m/rad."""
    P = kernel_vector(EMPTY_MODEL)
    x = np.zeros(N_STATES)
    x[S_U] = 5.0
    rate = 0.01  # rad/s, imposed as omega1 (omega2 = 0)
    dx = np.zeros(N_STATES)
    out = np.zeros(N_OUTPUTS)
    dt = 1e-3
    press = (S_GAMMA, S_PL1, S_PL2, S_PP1, S_PP2)
    for _ in range(100):  # 0.1 s -> gamma = 1e-3 rad; integrate gamma and pressures only

        def f(_t, y):
            x[list(press)] = y
            x[S_W1] = rate
            rhs(x, P, 0.0, 5.0, 0.0, 0.0, 1e12, 1e12, 0.0, 0.0, dx, out, False)
            return dx[list(press)].copy()

        x[list(press)] = rk4_step(f, 0.0, x[list(press)].copy(), dt)
    rhs(x, P, 0.0, 5.0, 0.0, 0.0, 1e12, 1e12, 0.0, 0.0, dx, out, True)
    assert -out[O_MD] / x[S_GAMMA] == pytest.approx(4.63e6, rel=3e-3)


@pytest.mark.parametrize("speed_kmh", [10.0, 45.0, 80.0])
def test_straight_running_is_an_equilibrium_against_rolling_resistance(speed_kmh):
    P = kernel_vector(EMPTY_MODEL)
    x = np.zeros(N_STATES)
    v = kmh_to_mps(speed_kmh)
    x[S_U] = v
    dx = np.zeros(N_STATES)
    out = np.zeros(N_OUTPUTS)
    rhs(x, P, 0.0, v, 0.0, 0.0, 5e5, 5e5, 0.0, 0.0, dx, out, True)
    assert np.max(np.abs(np.delete(dx, [0, S_Z]))) < 1e-12  # X1 grows at u, nothing else moves
    assert dx[0] == pytest.approx(v)
    assert out[43] == pytest.approx(EMPTY.C_rr * (EMPTY.Fz1 + EMPTY.Fz2 + EMPTY.Fz3))


def _free_bus_parameters():
    """The empty bus with every external force removed: no tyre grip (mu = 0), no rolling
    resistance, no drive force (speed controller gains 0), so only internal forces act."""
    from articulation.simulator.parameters import P_CRR, P_KI, P_KP, P_MU

    P = kernel_vector(EMPTY_MODEL).copy()
    P[[P_MU, P_CRR, P_KP, P_KI]] = 0.0
    return P


def _momenta(q, v):
    """Inertial linear momentum (2,), angular momentum about the origin and kinetic energy of
    the two units, from (X1, Y1, psi1, gamma) and (u, v, omega1, omega2); complex-safe, so
    that a complex step gives exact time derivatives. Written from the geometry alone (front
    CG at (X1, Y1), hitch c1 behind it, rear CG c2 behind the hitch, psi2 = psi1 - gamma),
    independently of the spec's equations of motion."""
    X, Y, psi1, gamma = q
    u, w, om1, om2 = v
    m1, m2, J1, J2, c1, c2 = EMPTY.m1, EMPTY.m2, EMPTY.J1, EMPTY.J2, EMPTY.c1, EMPTY.c2
    psi2 = psi1 - gamma
    e1 = np.array([np.cos(psi1), np.sin(psi1)])
    e2 = np.array([np.cos(psi2), np.sin(psi2)])
    n1 = np.array([-e1[1], e1[0]])
    n2 = np.array([-e2[1], e2[0]])
    r1 = np.array([X, Y])
    v1 = u * e1 + w * n1
    r2 = r1 - c1 * e1 - c2 * e2
    v2 = v1 - c1 * om1 * n1 - c2 * om2 * n2

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    p = m1 * v1 + m2 * v2
    h = m1 * cross(r1, v1) + m2 * cross(r2, v2) + J1 * om1 + J2 * om2
    t = 0.5 * (m1 * (v1 @ v1) + m2 * (v2 @ v2) + J1 * om1**2 + J2 * om2**2)
    return p, h, t


def _rates(x, dx):
    """Exact time derivatives (complex step) of the momenta along the state derivative dx."""
    step = 1e-20
    z = x[:8] + 1j * step * dx[:8]
    p, h, t = _momenta(z[[S_X1, S_Y1, S_PSI1, S_GAMMA]], z[[S_U, S_V, S_W1, S_W2]])
    return p.imag / step, h.imag / step, t.imag / step


@pytest.mark.parametrize("seed", range(6))
def test_free_bus_conserves_momentum_and_energy_balances_the_joint_moment(seed):
    """Newton's laws for the two units without external forces, against rhs's accelerations:
    linear and angular momentum are conserved and the kinetic energy changes by the power of
    the internal joint moment, M_ext * (omega1 - omega2). Four independent laws for the four
    accelerations: a scaled, swapped or mis-signed acceleration breaks at least one."""
    rng = np.random.default_rng(seed)
    P = _free_bus_parameters()
    x = np.zeros(N_STATES)
    x[[S_X1, S_Y1]] = rng.uniform(-50.0, 50.0, 2)
    x[S_PSI1] = rng.uniform(-math.pi, math.pi)
    x[S_GAMMA] = rng.uniform(-0.5, 0.5)  # inside the end stops: no stop moment
    x[S_U] = rng.uniform(2.0, 20.0)
    x[[S_V, S_W1, S_W2]] = rng.normal(0.0, [0.5, 0.3, 0.3])
    m_ext = float(rng.normal(0.0, 2e4))  # N*m; chamber pressures 0, so it is the whole M_J
    dx = np.zeros(N_STATES)
    out = np.zeros(N_OUTPUTS)
    rhs(x, P, float(rng.uniform(-0.3, 0.3)), x[S_U], 0.0, m_ext, 6e6, 6e6, 0.0, 0.0, dx, out, True)
    p_rate, h_rate, t_rate = _rates(x, dx)
    m = EMPTY.m1 + EMPTY.m2
    force_scale = m * (abs(x[S_U]) + 1.0) * (abs(x[S_W1]) + abs(x[S_W2]) + 0.1)
    power = m_ext * (x[S_W1] - x[S_W2])
    assert np.abs(p_rate).max() <= 1e-9 * force_scale
    assert abs(h_rate) <= 1e-9 * force_scale * (np.abs(x[[S_X1, S_Y1]]).max() + 10.0)
    assert t_rate == pytest.approx(power, rel=1e-9, abs=1e-9 * force_scale * abs(x[S_U]))
    # The laws are sharp: a small error in any one acceleration violates one of them.
    for k in (S_U, S_V, S_W1, S_W2):
        bad = dx.copy()
        bad[k] += 1e-3 * force_scale / m
        bp, bh, bt = _rates(x, bad)
        assert (
            np.abs(bp).max() > 1e-6 * force_scale
            or abs(bh) > 1e-6 * force_scale
            or abs(bt - power) > 1e-6 * force_scale * abs(x[S_U])
        )


def test_rk4_error_falls_sixteenfold_per_halved_step_on_an_analytic_case():
    lam = -1.3 + 2.0j

    def f(_t, y):
        return lam * y

    errors = []
    for n in (20, 40, 80):
        dt = 2.0 / n
        y = np.array([1.0 + 0j])
        for k in range(n):
            y = rk4_step(f, k * dt, y, dt)
        errors.append(abs(y[0] - np.exp(lam * 2.0)))
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    assert all(14.0 < r < 18.0 for r in ratios), ratios


@pytest.mark.parametrize("load, v_kmh, f_hz", [("empty", 63.5, 0.39), ("loaded", 65.9, 0.33)])
def test_free_joint_snaking_onset_is_at_the_stated_speed_and_frequency(load, v_kmh, f_hz):
    v, f = snaking_onset(BusModel.for_load(load))
    assert v * 3.6 == pytest.approx(v_kmh, abs=1.0)
    assert f == pytest.approx(f_hz, abs=0.02)


def test_snaking_onsets_with_literal_tyres_and_a_locked_joint_are_at_the_stated_speeds():
    for load, v_kmh in (("empty", 30.4), ("loaded", 32.3)):
        v, _ = snaking_onset(BusModel.for_load(load, paper_literal_tyres=True))
        assert v * 3.6 == pytest.approx(v_kmh, abs=1.0)
    for load in ("empty", "loaded"):  # locked oil-spring joint, per-tyre: stable to 150 km/h
        assert max_real_eigenvalue(BusModel.for_load(load), kmh_to_mps(150), "locked")[0] < 0
    v, _ = snaking_onset(BusModel.for_load("empty", paper_literal_tyres=True), "locked")
    assert v * 3.6 == pytest.approx(70.0, abs=2.0)


@pytest.fixture(scope="module")
def turn_result():
    man = mv.turn(EMPTY_MODEL, kmh_to_mps(25), 15.0)
    return man, simulate(EMPTY_MODEL, man.steer, man.speed, man.duration_s, "alg")


def test_the_joint_point_moves_alike_on_both_units(turn_result):
    _, r = turn_result
    v = EMPTY
    c, s = np.cos(r["gamma"]), np.sin(r["gamma"])
    for fn in (r.point_velocity, r.point_acceleration):
        front = fn("front", -v.c1, 0.0)
        rear = fn("rear", v.c2, 0.0)
        rotated = np.column_stack(
            (c * front[:, 0] - s * front[:, 1], s * front[:, 0] + c * front[:, 1])
        )
        np.testing.assert_allclose(rear, rotated, atol=1e-9)


def test_point_accelerations_match_finite_differences(turn_result):
    """[E14.1] against d/dt of the point velocity in the rotating body frame."""
    _, r = turn_result
    mounts = EMPTY_MODEL.mounts
    for body, pt, w in (
        ("front", (-EMPTY.c1, mounts.front_mount_spacing_m / 2), "omega1"),
        (
            "rear",
            (EMPTY.c2 - mounts.rear_mount_offset_m, -mounts.rear_mount_spacing_m / 2),
            "omega2",
        ),
    ):
        vel = r.point_velocity(body, *pt)
        acc = r.point_acceleration(body, *pt)
        dv = np.gradient(vel, r.t_s, axis=0)
        om = r[w]
        fd = np.column_stack((dv[:, 0] - om * vel[:, 1], dv[:, 1] + om * vel[:, 0]))
        inner = slice(5, -5)
        err = np.abs(fd[inner] - acc[inner])
        scale = np.abs(acc[inner]).max()
        # central differences on the 1 ms grid; level switches of the algorithm are kinks
        assert np.percentile(err, 99) < 1e-3 * scale + 1e-3


def test_a_mirrored_lane_change_gives_the_mirrored_response():
    man = mv.lane_change(EMPTY_MODEL, kmh_to_mps(60))
    left = simulate(EMPTY_MODEL, man.steer, man.speed, 10.0, "alg")
    rm = mv.mirrored(man)
    right = simulate(EMPTY_MODEL, rm.steer, rm.speed, 10.0, "alg")
    for name, sign in (
        ("gamma", -1),
        ("Y1", -1),
        ("psi1", -1),
        ("v", -1),
        ("X1", 1),
        ("u", 1),
        ("alpha1", -1),
        ("dp_L", None),
    ):
        if sign is None:  # left and right dampers swap roles
            np.testing.assert_allclose(right["dp_P"], left["dp_L"], atol=1e-6)
            continue
        np.testing.assert_allclose(right[name], sign * left[name], atol=1e-9, err_msg=name)


def test_pressure_traces_agree_at_dt_and_half_dt():
    """Spec 12.2: at 0.2 ms the Dmax valve loop is converged; at 0.4 ms it chatters."""
    man = mv.turn(EMPTY_MODEL, kmh_to_mps(25), 15.0)  # the Dmax valve regulates here
    runs = {
        dt: simulate(EMPTY_MODEL, man.steer, man.speed, 8.0, "Dmax", dt_s=dt, output_dt_s=2e-3)
        for dt in (4e-4, 2e-4, 1e-4)
    }
    ref = runs[1e-4]
    err02 = np.max(np.abs(runs[2e-4]["dp_L"] - ref["dp_L"])) / 1e5
    err04 = np.max(np.abs(runs[4e-4]["dp_L"] - ref["dp_L"])) / 1e5
    assert err02 < 0.05, err02  # bar
    assert err04 > 10 * err02, (err04, err02)
    assert np.max(np.abs(ref["dp_L"])) > 219e5  # it did regulate
    gerr = np.max(np.abs(runs[2e-4]["gamma"] - ref["gamma"]))
    assert math.degrees(gerr) < 1e-3


def test_damper_moment_opposes_articulation_rate():
    """phi = 0, a perturbed articulation rate, D1: M_d * gamma_rate <= 0 while loading."""
    sim = Simulator(EMPTY_MODEL, constant(0.0), constant(kmh_to_mps(40)), "D1")
    sim.x[S_W1] = 0.02  # rad/s
    sim.run_until(0.3)
    r = sim.result()
    md, gd = r["moment_damper"], r["gamma_rate"]
    loading = np.abs(md) > 10.0
    assert loading.sum() > 20
    assert np.all(md[loading][:20] * gd[loading][:20] < 0)


@pytest.mark.parametrize("load", ["empty", "loaded"])
def test_lane_change_without_damping_decays_at_60_grows_at_80(load):
    from articulation.simulator.evaluation import evaluate

    model = BusModel.for_load(load)
    found = {}
    for v in (60, 80):
        man = mv.lane_change(model, kmh_to_mps(v))
        r = simulate(model, man.steer, man.speed, man.duration_s, "D0", output_dt_s=2e-3)
        found[v] = evaluate(r, man, model.options.gamma_stop_rad)
    assert found[60].oscillation == "decays"
    assert found[60].stable
    assert found[80].oscillation == "grows"
    assert not found[80].stable
    amps = found[60].peak_amplitudes_deg
    assert len(amps) >= 3 and all(b < a for a, b in zip(amps, amps[1:], strict=False))


def test_chunked_run_equals_single_run():
    man = mv.lane_change(EMPTY_MODEL, kmh_to_mps(60))
    one = simulate(EMPTY_MODEL, man.steer, man.speed, 8.0, "alg")
    sim = Simulator(EMPTY_MODEL, man.steer, man.speed, "alg")
    for t in (0.37, 1.0, 3.3333, 5.0, 8.0):
        sim.run_until(t)
    many = sim.result()
    np.testing.assert_array_equal(one.t_s, many.t_s)
    np.testing.assert_array_equal(one.states, many.states)
    np.testing.assert_array_equal(one.outputs, many.outputs)


def test_a_saved_result_loads_back_exactly(tmp_path):
    r = simulate(EMPTY_MODEL, sine_period(0.02, 1.0, 2.0), constant(10.0), 3.0, "D1")
    path = r.save(tmp_path / "run.npz")
    back = type(r).load(path)
    np.testing.assert_array_equal(back.states, r.states)
    np.testing.assert_array_equal(back.outputs, r.outputs)
    assert back.meta["strategy"] == "D1"
    assert back.unit("dp_L") == "Pa"


def test_joint_fault_emergency_forces_dmax():
    sim = Simulator(EMPTY_MODEL, constant(0.0), constant(kmh_to_mps(30)), "alg")
    sim.run_until(2.0)
    sim.set_emergency("joint_fault", True)
    sim.run_until(3.0)
    sim.set_emergency("joint_fault", False)
    sim.run_until(5.0)
    r = sim.result()
    level = r["damping_level"]
    assert np.all(level[(r.t_s > 2.02) & (r.t_s < 3.0)] == 3)
    assert np.all(level[(r.t_s > 4.1)] == 1)  # 30 km/h straight: D1 after the 1 s latch


def test_stuck_open_valve_removes_damping():
    from articulation.simulator.evaluation import evaluate

    class F:  # a duck-typed valve fault (the faults module's Fault has these fields)
        def __init__(self, target):
            self.kind, self.target, self.onset_s, self.severity = (
                "valve_stuck_open",
                target,
                0.0,
                1.0,
            )
            self.wear_rate_per_s, self.duration_s, self.max_severity = 0.0, None, None

    man = mv.lane_change(EMPTY_MODEL, kmh_to_mps(80))
    r = simulate(
        EMPTY_MODEL,
        man.steer,
        man.speed,
        man.duration_s,
        "alg",
        faults=[F("valve_left"), F("valve_right")],
        output_dt_s=2e-3,
    )
    ev = evaluate(r, man, EMPTY_MODEL.options.gamma_stop_rad)
    assert ev.oscillation == "grows"
    steer = r.window(2.0, 6.0)
    assert np.max(np.abs(r["dp_L"][steer])) < 2e5  # < 2 bar although the joint moves


def test_closed_loop_driver_tracks_the_lane_better_than_open_loop():
    from scipy.spatial import cKDTree

    man = mv.lane_change(EMPTY_MODEL, kmh_to_mps(60))
    path = mv.reference_path(man, EMPTY_MODEL)
    tree = cKDTree(path)
    errors = {}
    for name, drv in (("open", None), ("driver", path)):
        r = simulate(
            EMPTY_MODEL, man.steer, man.speed, 9.0, "D1", driver_path_m=drv, output_dt_s=1e-2
        )
        errors[name] = tree.query(r.positions()["axle1"])[0].max()
    assert errors["driver"] < 0.5 * errors["open"], errors
    with pytest.raises(ValueError, match="driver_path_m"):
        Simulator(EMPTY_MODEL, man.steer, man.speed, driver_path_m=np.zeros((1, 3)))
