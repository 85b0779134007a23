"""Physics checks of the joint's local member mechanics (articulation.simulator.joint_mechanics).

Analytic SDOF results, conservation and symmetry laws, and independent re-derivations; every
tolerance is stated with its reason.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation import layout
from articulation.errors import DimensionError, ParameterError
from articulation.simulator import joint_mechanics as jm
from articulation.simulator.joint_mechanics import engine, integration
from articulation.simulator.parameters import ModelOptions

FS_HZ = 1000.0
PARAMS = jm.default_joint_parameters()


def _no_play(member: str) -> jm.MemberParameters:
    return dataclasses.replace(PARAMS[member], clearance_new_m=0.0)


def _zero_crossing_frequency_hz(x: np.ndarray, fs_hz: float) -> float:
    """Mean frequency from linearly interpolated zero crossings."""
    i = np.flatnonzero(np.signbit(x[:-1]) != np.signbit(x[1:]))
    t = (i + x[i] / (x[i] - x[i + 1])) / fs_hz
    return 1.0 / (2.0 * np.mean(np.diff(t)))


def _amplitude_at(x: np.ndarray, t_s: np.ndarray, omega: float) -> float:
    """Least-squares amplitude of the sinusoid at ``omega`` in x(t)."""
    basis = np.column_stack((np.sin(omega * t_s), np.cos(omega * t_s), np.ones_like(t_s)))
    coeff, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coeff[0], coeff[1]))


# ---------------------------------------------------------------------------------------
# parameters and layout
# ---------------------------------------------------------------------------------------


def test_parameters_agree_with_layout_and_stiffness_is_derived():
    lay = layout.default_layout()
    from_layout = jm.member_parameters_from_layout(lay)
    assert tuple(from_layout) == jm.MEMBER_IDS
    for member, p in from_layout.items():
        comp = lay.component(member)
        assert p.axes == comp.axes
        for axis in p.axes:
            f = layout.nominal_frequency_hz(member, axis)
            assert p.nominal_frequency_hz(axis) == f
            k = p.stiffness_n_per_m[p.axes.index(axis)]
            assert k == pytest.approx(p.effective_mass_kg * (2 * math.pi * f) ** 2, rel=1e-12)
    # the spec'd defaults of the brief, read through the layout constants
    assert from_layout["bearing"].frequency_hz == (layout.BEARING_FREQUENCY_HZ,) * 2
    assert from_layout["metalastik_left"].frequency_hz == (
        layout.METALASTIK_LONGITUDINAL_FREQUENCY_HZ,
        layout.METALASTIK_LATERAL_FREQUENCY_HZ,
    )
    # a layout with other frequencies flows through
    comp = dataclasses.replace(lay.component("mount_left"), nominal_frequency_hz=(31.0,))
    other = layout.Layout(
        tuple(comp if c.id == "mount_left" else c for c in lay.components),
        lay.channels,
        lay.geometry,
    )
    assert jm.member_parameters_from_layout(other)["mount_left"].frequency_hz == (31.0,)
    assert jm.JointMechanics().nominal_frequency_hz("bumper_right", "x") == 25.0


def test_every_member_stiffness_is_in_the_documented_10_to_100_kn_per_mm_class():
    # note 4.1/4.3: joint bushings 10–100 kN/mm; the metalastik lateral axis is the softest.
    for p in PARAMS.values():
        assert np.all(p.stiffness_n_per_m > 10e6) and np.all(p.stiffness_n_per_m < 100e6)


def test_severity_maps_to_clearance_stiffness_and_lost_thickness_in_physical_units():
    # severity is in the unit of the member's wear mode (the faults module's convention)
    bearing, mount = PARAMS["bearing"], PARAMS["mount_left"]
    assert jm.clearance_m(bearing, 0.0) == pytest.approx(0.05e-3)
    assert jm.wear_quantity(bearing, 1.95e-3) == pytest.approx(bearing.wear_limits.stop)
    assert jm.wear_quantity(mount, 2e-3) == pytest.approx(mount.wear_limits.stop)
    # metalastik: stiffness first, play only past the crack onset (note 4.3 progression)
    met = PARAMS["metalastik_left"]
    assert jm.stiffness_scale(met, 0.2) == pytest.approx(0.8)
    assert jm.wear_quantity(met, 0.3) == pytest.approx(met.wear_limits.stop)
    assert jm.clearance_m(met, 0.3) == 0.0
    assert jm.clearance_m(met, 0.65) == pytest.approx(1e-3)
    assert jm.stiffness_scale(met, 1.0) == pytest.approx(met.min_stiffness_fraction)
    bumper = PARAMS["bumper_left"]
    assert jm.lost_thickness_m(bumper, 0.02) == 0.02 and jm.clearance_m(bumper, 0.02) == 0.0
    assert jm.lost_thickness_m(met, 0.02) == 0.0


def test_metalastik_play_agrees_with_the_fault_catalogue():
    faults = pytest.importorskip("articulation.simulator.faults")
    met = PARAMS["metalastik_right"]
    loss = np.linspace(0.0, 1.0, 101)
    assert np.allclose(jm.clearance_m(met, loss), faults.metalastik_play_m(loss), atol=1e-15)
    assert np.allclose(
        jm.stiffness_scale(met, loss[:95]), faults.metalastik_stiffness_factor(loss[:95])
    )


def test_invalid_inputs_raise_named_errors():
    p = PARAMS["bearing"]
    with pytest.raises(ParameterError, match="fs_hz"):
        jm.simulate_member(p, np.zeros((10, 2)), -1.0)
    with pytest.raises(DimensionError, match="load_n"):
        jm.simulate_member(p, np.zeros((10, 1)), FS_HZ)
    with pytest.raises(ParameterError, match="severity"):
        jm.simulate_member(p, np.zeros((10, 2)), FS_HZ, severity=-1e-4)
    with pytest.raises(ParameterError, match="stiffness-loss"):
        jm.simulate_member(PARAMS["metalastik_left"], np.zeros((10, 2)), FS_HZ, severity=1.5)
    with pytest.raises(DimensionError, match="severity"):
        jm.simulate_member(p, np.zeros((10, 2)), FS_HZ, severity=np.zeros(9))
    with pytest.raises(ParameterError, match="finite"):
        jm.simulate_member(p, np.full((10, 2), np.nan), FS_HZ)
    with pytest.raises(ParameterError, match="unknown member"):
        jm.JointMechanics().step({"bearing_x": np.zeros((5, 2))})
    with pytest.raises(ParameterError, match="damping_ratio"):
        dataclasses.replace(p, damping_ratio=-0.1)
    with pytest.raises(ParameterError, match="wear limits"):
        jm.WearLimits("radial_play_m", 1.0, 0.5, 2.0)


# ---------------------------------------------------------------------------------------
# linear SDOF: frequency, damping, forced response
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("member", "axis"),
    [("bearing", 0), ("metalastik_left", 1), ("metalastik_right", 0), ("bumper_left", 0)],
)
def test_free_vibration_rings_at_the_damped_frequency_and_decays_at_the_damping_ratio(member, axis):
    p = _no_play(member)
    x0 = np.zeros(p.n_axes)
    x0[axis] = 1e-3
    resp, _ = jm.simulate_member(p, np.zeros((2000, p.n_axes)), FS_HZ, initial_displacement_m=x0)
    x = resp.displacement_m[:, axis]
    f_n = p.frequency_hz[axis]
    zeta = p.damping_ratio
    f_meas = _zero_crossing_frequency_hz(x, FS_HZ)
    # brief: nominal frequency within 0.5 %; the damped one (f_n·√(1−ζ²)) is reproduced to 0.05 %
    assert f_meas == pytest.approx(f_n, rel=5e-3)
    assert f_meas == pytest.approx(f_n * math.sqrt(1 - zeta**2), rel=5e-4)
    # log decrement over 5 periods: δ = ln(x_k/x_{k+5})/5, ζ = δ/√(4π² + δ²)
    peaks = np.flatnonzero((x[1:-1] > x[:-2]) & (x[1:-1] >= x[2:])) + 1
    # refine the sampled peaks with a parabola through the three samples around each
    y0, y1, y2 = x[peaks - 1], x[peaks], x[peaks + 1]
    amp = y1 - 0.25 * (y0 - y2) ** 2 / (y0 - 2 * y1 + y2)
    delta = np.log(amp[0] / amp[5]) / 5
    zeta_meas = delta / math.sqrt(4 * math.pi**2 + delta**2)
    assert zeta_meas == pytest.approx(zeta, rel=1e-2)
    # the other axis stays at rest (no cross-coupling without play)
    if p.n_axes == 2:
        assert np.max(np.abs(resp.displacement_m[:, 1 - axis])) < 1e-15


@pytest.mark.parametrize("ratio", [0.3, 0.9, 1.0, 1.5, 3.0])
def test_sinusoidal_forcing_matches_analytic_sdof_amplitude(ratio):
    p = _no_play("mount_left")
    omega_n = p.angular_frequency_rad_s[0]
    omega = ratio * omega_n
    t = np.arange(5000) / FS_HZ
    force_amp = 2e4
    resp, _ = jm.simulate_member(p, (force_amp * np.sin(omega * t))[:, None], FS_HZ)
    steady = t > 3.0  # transient decays as exp(−ζω_n t): < 1e-6 after 3 s
    measured = _amplitude_at(resp.displacement_m[steady, 0], t[steady], omega)
    k = p.stiffness_n_per_m[0]
    analytic = force_amp / k / math.hypot(1 - ratio**2, 2 * p.damping_ratio * ratio)
    # brief: within 1 %. The load is known at the samples only and interpolated linearly (a
    # first-order hold), whose gain at f is sinc²(f/fs): 0.988 at 60 Hz. With that factor the
    # integrator itself is exact to 0.1 %.
    hold_gain = np.sinc(omega / (2 * math.pi) / FS_HZ) ** 2
    assert measured == pytest.approx(analytic, rel=1e-2 if ratio <= 1.5 else 1.5e-2)
    assert measured == pytest.approx(analytic * hold_gain, rel=1e-3)


def test_static_deflection_balances_the_load_beyond_the_dead_zone_and_the_base_acceleration():
    # one axis: x = c/2 + F/k beyond the gap; a base acceleration a0 gives x = −m·a0/k
    p = PARAMS["mount_left"]
    k = p.stiffness_n_per_m[0]
    force = 3e4
    resp, _ = jm.simulate_member(p, np.full((200, 1), force), FS_HZ, severity=1e-3)
    assert resp.displacement_m[-1, 0] == pytest.approx(0.5e-3 + force / k, rel=1e-12)
    resp, _ = jm.simulate_member(
        p, np.zeros((200, 1)), FS_HZ, base_acceleration_mps2=np.full((200, 1), 2.0)
    )
    assert resp.displacement_m[-1, 0] == pytest.approx(-p.effective_mass_kg * 2.0 / k)
    # two axes, anisotropic k, radial gap: the static state balances the force exactly
    met = PARAMS["metalastik_left"]
    f = np.array([2e4, -1.5e4])
    resp, _ = jm.simulate_member(met, np.tile(f, (300, 1)), FS_HZ, severity=0.9)
    x = resp.displacement_m[-1]
    cl = float(jm.clearance_m(met, 0.9))
    assert jm.spring_force_n(met, x[None], cl, jm.stiffness_scale(met, 0.9))[0] == pytest.approx(
        f, rel=1e-9
    )
    assert np.max(np.abs(resp.velocity_mps)) < 1e-12  # started in equilibrium: no ringing


def test_metalastik_stiffness_loss_lowers_frequency_as_sqrt():
    p = PARAMS["metalastik_left"]
    severity = 0.2  # below the crack onset: pure stiffness loss of 20 %
    resp, _ = jm.simulate_member(
        p, np.zeros((2000, 2)), FS_HZ, severity=severity, initial_displacement_m=[0.0, 1e-3]
    )
    f_meas = _zero_crossing_frequency_hz(resp.displacement_m[:, 1], FS_HZ)
    # c stays (rubber's viscous part), so ζ grows as 1/√(k ratio)
    zeta = p.damping_ratio / math.sqrt(1 - severity)
    expected = 12.0 * math.sqrt(1 - severity) * math.sqrt(1 - zeta**2)
    assert f_meas == pytest.approx(expected, rel=5e-4)


def test_stiff_contact_uses_substeps_and_stays_accurate():
    p = dataclasses.replace(_no_play("bumper_left"), contact_stiffness_factor=400.0)
    assert jm.substeps(p, FS_HZ) == math.ceil(20 * 2 * math.pi * 25 / FS_HZ / jm.MAX_OMEGA_STEP)
    resp, _ = jm.simulate_member(p, np.zeros((300, 1)), FS_HZ, initial_displacement_m=[1e-4])
    f_meas = _zero_crossing_frequency_hz(resp.displacement_m[:, 0], FS_HZ)
    # 500 Hz at fs = 1 kHz: only the sub-stepping keeps this stable; sampled crossings of a
    # 2-samples-per-period signal are coarse, so 2 %
    assert f_meas == pytest.approx(500.0 * math.sqrt(1 - 0.05**2), rel=2e-2)


# ---------------------------------------------------------------------------------------
# play: dead zone, monotonicity, energy, isotropy
# ---------------------------------------------------------------------------------------


@settings(max_examples=20, deadline=None)
@given(
    member=st.sampled_from(["bearing", "mount_left"]),
    c1=st.floats(0.0, 1.9e-3),
    gap=st.floats(2e-5, 1e-3),
    direction=st.floats(0.0, 2 * math.pi),
)
def test_quasi_static_amplitude_rises_with_play(member, c1, gap, direction):
    # Quasi-static regime (0.5 Hz, 1/30 of the local mode): max |x| ≈ c/2 + F0/k + ringing.
    # Under dynamic rattling (forcing within a decade of the local mode) it is not monotone.
    t = np.arange(3000) / FS_HZ
    force = 1e4 * np.sin(2 * math.pi * 0.5 * t)
    p0 = PARAMS[member]
    load = (
        np.column_stack((math.cos(direction) * force, math.sin(direction) * force))
        if p0.n_axes == 2
        else force[:, None]
    )

    def amplitude(clearance):
        p = dataclasses.replace(p0, clearance_new_m=clearance)
        x = jm.simulate_member(p, load, FS_HZ)[0].displacement_m[1000:]
        return np.max(np.linalg.norm(x, axis=1))

    assert amplitude(c1 + gap) > amplitude(c1)


@settings(max_examples=25, deadline=None)
@given(
    member=st.sampled_from(jm.MEMBER_IDS),
    clearance=st.floats(0.0, 2e-3),
    x0=st.lists(st.floats(-3e-3, 3e-3), min_size=2, max_size=2),
    v0=st.lists(st.floats(-0.3, 0.3), min_size=2, max_size=2),
)
def test_energy_never_increases_without_forcing(member, clearance, x0, v0):
    p = dataclasses.replace(PARAMS[member], clearance_new_m=clearance)
    n = p.n_axes
    resp, _ = jm.simulate_member(
        p, np.zeros((1500, n)), FS_HZ, initial_displacement_m=x0[:n], initial_velocity_mps=v0[:n]
    )
    energy = 0.5 * p.effective_mass_kg * np.sum(
        resp.velocity_mps**2, axis=1
    ) + jm.potential_energy_j(p, resp.displacement_m, clearance)
    # dE/dt = −c·|v|² ≤ 0; 1e-12·E0 absorbs round-off only (a damping sign error is O(1))
    assert np.all(np.diff(energy) <= 1e-12 * max(energy[0], 1e-30))
    assert energy[-1] < energy[0] or energy[0] == 0.0


def test_undamped_free_flight_and_contact_conserve_energy():
    # ζ = 0 and no gap damping: the dead-zone spring is conservative (gradient form), so the
    # energy drift over 3 s with several impacts stays at RK4 kink-error level (< 0.5 %).
    p = dataclasses.replace(
        PARAMS["metalastik_left"], damping_ratio=0.0, gap_damping_fraction=0.0, clearance_new_m=1e-3
    )
    resp, _ = jm.simulate_member(
        p,
        np.zeros((3000, 2)),
        FS_HZ,
        initial_displacement_m=[2e-3, 1.5e-3],
        initial_velocity_mps=[0.05, -0.1],
    )
    energy = 0.5 * p.effective_mass_kg * np.sum(
        resp.velocity_mps**2, axis=1
    ) + jm.potential_energy_j(p, resp.displacement_m, 1e-3)
    assert resp.impact.sum() > 5
    assert np.max(np.abs(energy / energy[0] - 1)) < 5e-3


@settings(max_examples=30, deadline=None)
@given(
    x=st.lists(st.floats(-3e-3, 3e-3), min_size=2, max_size=2),
    clearance=st.floats(0.0, 2e-3),
    member=st.sampled_from(["bearing", "metalastik_left"]),
)
def test_spring_force_is_gradient_of_potential(x, clearance, member):
    p = PARAMS[member]
    x = np.asarray(x)
    eps = 1e-9
    grad = [
        (
            jm.potential_energy_j(p, (x + e)[None], clearance)[0]
            - jm.potential_energy_j(p, (x - e)[None], clearance)[0]
        )
        / (2 * eps)
        for e in np.eye(2) * eps
    ]
    force = jm.spring_force_n(p, x[None], clearance)[0]
    scale = np.max(p.stiffness_n_per_m) * 3e-3
    assert np.allclose(force, grad, rtol=1e-5, atol=1e-6 * scale)


def test_bearing_radial_dead_zone_is_isotropic():
    rng = np.random.default_rng(7)
    n = 2000
    load = np.cumsum(rng.standard_normal((n, 2)), axis=0) * 300.0  # wandering load with reversals
    p = dataclasses.replace(PARAMS["bearing"], clearance_new_m=1e-3)
    ref, _ = jm.simulate_member(p, load, FS_HZ)
    for theta in (0.3, 1.7, -2.4):
        rot = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
        out, _ = jm.simulate_member(p, load @ rot.T, FS_HZ)
        scale = np.max(np.abs(ref.displacement_m))
        assert np.allclose(
            np.linalg.norm(out.displacement_m, axis=1),
            np.linalg.norm(ref.displacement_m, axis=1),
            rtol=0,
            atol=1e-9 * scale,
        )
        assert np.allclose(out.displacement_m, ref.displacement_m @ rot.T, atol=1e-9 * scale)
        assert np.array_equal(out.in_contact, ref.in_contact)
    assert ref.impact.any() and not ref.in_contact.all()


def test_lost_motion_gives_one_impact_per_load_reversal():
    t = np.arange(4000) / FS_HZ
    load = (8e3 * np.sin(2 * math.pi * 1.0 * t))[:, None]  # 8 reversals in 4 s
    worn, _ = jm.simulate_member(PARAMS["mount_left"], load, FS_HZ, severity=1e-3)
    new, _ = jm.simulate_member(PARAMS["mount_left"], load, FS_HZ, severity=0.0)
    assert not new.impact.any() and new.in_contact.all()
    onsets = np.flatnonzero(worn.impact)
    bursts = onsets[np.concatenate(([True], np.diff(onsets) > 100))]  # group rebounds
    # one burst per zero crossing of the load (t = 0 included: the start at F = 0 is mid-gap),
    # each following it by less than the gap transit time
    assert len(bursts) == 8
    crossings = np.arange(8) * 500
    assert np.all((bursts - crossings >= 0) & (bursts - crossings < 100))


# ---------------------------------------------------------------------------------------
# outputs: consistency, identity, chunking
# ---------------------------------------------------------------------------------------


def test_acceleration_output_matches_force_balance_and_finite_differences():
    rng = np.random.default_rng(11)
    n = 3000
    t = np.arange(n) / FS_HZ
    load = np.column_stack(
        (1.5e4 * np.sin(2 * math.pi * 3.1 * t), 9e3 * np.cos(2 * math.pi * 7 * t))
    )
    base = 0.3 * rng.standard_normal((n, 2))
    met = PARAMS["metalastik_right"]
    severity = np.linspace(0.0, 0.8, n)  # play opens past 0.3: contact changes included
    resp, _ = jm.simulate_member(met, load, FS_HZ, severity=severity, base_acceleration_mps2=base)
    # independent force balance with the numpy spring law (ẍ = sensor_B − sensor_A)
    k_scale = jm.stiffness_scale(met, severity)
    damping = np.where(resp.in_contact, 1.0, met.gap_damping_fraction)[:, None]
    expected = (
        load
        - met.effective_mass_kg * base
        - damping * met.damping_n_s_per_m * resp.velocity_mps
        - jm.spring_force_n(met, resp.displacement_m, resp.clearance_m, k_scale)
    )
    assert np.allclose(
        resp.acceleration_mps2, expected / met.effective_mass_kg, rtol=1e-9, atol=1e-9
    )
    # smooth case (no play, smooth load): central differences agree to O((ω dt)²/12)
    p = _no_play("bearing")
    smooth, _ = jm.simulate_member(p, load, FS_HZ)
    x, v, a = smooth.displacement_m, smooth.velocity_mps, smooth.acceleration_mps2
    fd_a = (x[2:] - 2 * x[1:-1] + x[:-2]) * FS_HZ**2
    fd_v = (x[2:] - x[:-2]) * FS_HZ / 2
    assert np.max(np.abs(fd_a - a[1:-1])) < 5e-3 * np.max(np.abs(a))
    assert np.max(np.abs(fd_v - v[1:-1])) < 5e-3 * np.max(np.abs(v))


def _vehicle_like_inputs(n):
    t = np.arange(n) / FS_HZ
    pin = np.column_stack(
        (6e3 * np.sin(2 * math.pi * 0.4 * t), 2e4 * np.sin(2 * math.pi * 0.2 * t))
    )
    damper = np.column_stack(
        (1.5e4 * np.sin(2 * math.pi * 0.7 * t), -1.5e4 * np.sin(2 * math.pi * 0.7 * t))
    )
    gamma = math.radians(51.0) * np.sin(2 * math.pi * 0.25 * t)
    gamma_rate = math.radians(51.0) * 2 * math.pi * 0.25 * np.cos(2 * math.pi * 0.25 * t)
    return pin, damper, gamma, gamma_rate


def test_zero_severity_is_identical_to_no_fault_and_chunks_are_invisible():
    n = 3000
    pin, damper, gamma, gamma_rate = _vehicle_like_inputs(n)
    rng = np.random.default_rng(5)
    base = {m: 0.2 * rng.standard_normal((n, p.n_axes)) for m, p in PARAMS.items()}
    loads = jm.member_loads(pin, damper, gamma, gamma_rate)
    zero = {m: np.zeros(n) for m in PARAMS}
    loads_zero = jm.member_loads(pin, damper, gamma, gamma_rate, severity=zero)
    healthy = jm.simulate_joint(loads, FS_HZ, base_acceleration=base)
    faulted = jm.simulate_joint(loads_zero, FS_HZ, severity=zero, base_acceleration=base)
    worn = {
        "bearing": 0.5e-3,
        "metalastik_left": 0.5,
        "metalastik_right": 0.1,
        "mount_left": 1e-3,
        "mount_right": 0.0,
        "bumper_left": 0.01,
        "bumper_right": 0.0,
    }
    sim = jm.JointMechanics(FS_HZ)
    cuts = [0, 1, 2, 700, 701, 1999, n]
    chunks = [
        sim.step({m: v[a:b] for m, v in loads.items()}, worn, {m: v[a:b] for m, v in base.items()})
        for a, b in zip(cuts[:-1], cuts[1:], strict=True)
    ]
    one = jm.simulate_joint(loads, FS_HZ, severity=worn, base_acceleration=base)
    for m in PARAMS:
        for name in ("displacement_m", "velocity_mps", "acceleration_mps2", "in_contact", "impact"):
            assert np.array_equal(getattr(healthy[m], name), getattr(faulted[m], name)), m
            joined = np.concatenate([getattr(c[m], name) for c in chunks])
            assert np.array_equal(joined, getattr(one[m], name)), (m, name)
    assert any(one[m].impact.any() for m in PARAMS)  # the comparison covered impacts


# ---------------------------------------------------------------------------------------
# loads from the vehicle model
# ---------------------------------------------------------------------------------------


def _spec_end_stop_moment(gamma, gamma_rate):
    """[E7.5] as written in the vehicle-model spec (moment on the front unit), with the
    vehicle model's end-stop options."""
    opts = ModelOptions()
    m = np.zeros_like(gamma)
    hi, lo = gamma > opts.gamma_stop_rad, gamma < -opts.gamma_stop_rad
    m[hi] = (
        -opts.k_stop_nm_per_rad * (gamma[hi] - opts.gamma_stop_rad)
        - opts.c_stop_nms_per_rad * gamma_rate[hi]
    )
    m[lo] = (
        opts.k_stop_nm_per_rad * (-gamma[lo] - opts.gamma_stop_rad)
        - opts.c_stop_nms_per_rad * gamma_rate[lo]
    )
    return m


def test_new_bumper_reproduces_the_vehicle_end_stop():
    _, _, gamma, gamma_rate = _vehicle_like_inputs(4000)
    moment = _spec_end_stop_moment(gamma, gamma_rate)
    for member in ("bumper_left", "bumper_right"):
        geo = jm.default_bumper_geometry(member)
        force = jm.bumper_contact_force(gamma, gamma_rate, geo)
        assert np.allclose(
            force, jm.bumper_contact_force_from_moment(moment, gamma, geo), rtol=1e-12, atol=0
        )
        pressing = (-geo.side * moment > 0) & (geo.side * gamma > 0)
        assert np.allclose(force[pressing] * geo.lever_arm_m, np.abs(moment[pressing]))
        assert np.all(force >= 0) and force[pressing].size > 0
    # the two blocks are mirror images
    left = jm.bumper_contact_force(gamma, gamma_rate, jm.default_bumper_geometry("bumper_left"))
    right = jm.bumper_contact_force(-gamma, -gamma_rate, jm.default_bumper_geometry("bumper_right"))
    assert np.array_equal(left, right)


@pytest.mark.parametrize("lost_mm", [5.0, 10.0, 15.0])
def test_worn_bumper_contact_is_later_stiffer_and_shorter(lost_mm):
    geo = jm.default_bumper_geometry("bumper_left")
    t = np.linspace(0.0, 2.0, 20001)
    gamma = math.radians(52.0) * np.sin(math.pi * t / 2.0)  # one excursion to 52°, quasi-static
    rate = np.zeros_like(t)  # damping off: isolate the elastic contact
    new = jm.bumper_contact_force(gamma, rate, geo)
    worn = jm.bumper_contact_force(gamma, rate, geo, lost_mm * 1e-3)
    onset_new = gamma[np.argmax(new > 0)]
    onset_worn = gamma[np.argmax(worn > 0)]
    assert onset_new == pytest.approx(geo.gamma_stop_rad, abs=2e-5)
    assert onset_worn == pytest.approx(
        geo.gamma_stop_rad + lost_mm * 1e-3 / geo.lever_arm_m, abs=2e-5
    )
    assert np.count_nonzero(worn) < np.count_nonzero(new)  # shorter pulse
    in_contact = worn > 0
    slope = np.polyfit(gamma[in_contact], worn[in_contact] * geo.lever_arm_m, 1)[0]
    t0 = geo.block_thickness_m
    assert slope == pytest.approx(geo.k_stop_nm_per_rad * t0 / (t0 - lost_mm * 1e-3), rel=1e-9)


def test_member_loads_rotate_the_pin_force_into_the_rear_frame_and_follow_the_mount_geometry():
    n = 500
    rng = np.random.default_rng(2)
    pin = rng.normal(0, 1e4, (n, 2))
    damper = rng.normal(0, 1e4, (n, 2))
    gamma = rng.uniform(-0.6, 0.6, n)
    loads = jm.member_loads(pin, damper, gamma, np.zeros(n))
    # bearing: the pin force in F2 (rotation keeps the magnitude); metalastiks share it
    assert np.allclose(np.linalg.norm(loads["bearing"], axis=1), np.linalg.norm(pin, axis=1))
    c, s = np.cos(gamma), np.sin(gamma)
    assert np.allclose(loads["bearing"][:, 0], c * pin[:, 0] - s * pin[:, 1])
    assert np.allclose(loads["metalastik_left"] + loads["metalastik_right"], loads["bearing"])
    # mounts at γ = 0: x-component of the damper axis is −S2D/S0 (spec 3.3: S0 = 0.84223 m)
    geo = layout.JointGeometry().mounts
    at_zero = jm.mount_load_x(np.ones(3), np.zeros(3), 1, geo)
    assert at_zero == pytest.approx(np.full(3, -0.648 / 0.84223), rel=1e-4)
    # left/right mirror: the left mount at γ equals the right one at −γ
    assert np.allclose(
        jm.mount_load_x(damper[:, 0], gamma, 1, geo), jm.mount_load_x(damper[:, 0], -gamma, -1, geo)
    )
    # the result adapter reads the vehicle-model output names
    result = {
        "pin_force_x": pin[:, 0],
        "pin_force_y": pin[:, 1],
        "force_L": damper[:, 0],
        "force_P": damper[:, 1],
        "gamma": gamma,
        "gamma_rate": np.zeros(n),
    }
    via_result = jm.member_loads_from_result(result)
    assert all(np.array_equal(via_result[m], loads[m]) for m in loads)


# ---------------------------------------------------------------------------------------
# the shared kernels give each member's own numbers
# ---------------------------------------------------------------------------------------


def _own_kernel(params, loads, base, severity=None, cuts=None):
    """Each member through simulate_member alone (its own RK4 kernel), optionally in chunks."""
    out = {}
    for m, p in params.items():
        sev = None if severity is None else severity.get(m)
        if cuts is None:
            out[m] = [
                jm.simulate_member(p, loads[m], FS_HZ, severity=sev, base_acceleration_mps2=base[m])
            ]
            continue
        state, parts = None, []
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            s = sev if np.ndim(0.0 if sev is None else sev) == 0 else sev[a:b]
            r, state = jm.simulate_member(
                p,
                loads[m][a:b],
                FS_HZ,
                severity=s,
                base_acceleration_mps2=base[m][a:b],
                state=state,
            )
            parts.append((r, state))
        out[m] = parts
    return out


@pytest.mark.parametrize("stiff", [1.0, 4.0])
def test_members_run_side_by_side_give_their_own_kernels_numbers(stiff, monkeypatch):
    # simulate_joint runs the members without play in one kernel (their axes side by side, two
    # gap-free members and the bearing); it must reproduce each member's own kernel bit for
    # bit, in one block and in chunks, with one (stiff = 1) or two RK4 sub-steps (stiff = 4).
    n = 2500
    pin, damper, gamma, gamma_rate = _vehicle_like_inputs(n)
    params = {m: dataclasses.replace(p, contact_stiffness_factor=stiff) for m, p in PARAMS.items()}
    params["metalastik_left"] = dataclasses.replace(params["metalastik_left"], clearance_new_m=0.0)
    assert jm.substeps(params["bumper_left"], FS_HZ) == (1 if stiff == 1.0 else 2)
    loads = jm.member_loads(pin, damper, gamma, gamma_rate, parameters=params)
    rng = np.random.default_rng(3)
    base = {m: 0.3 * rng.standard_normal((n, p.n_axes)) for m, p in params.items()}
    worn = {"metalastik_right": np.linspace(0.0, 0.5, n), "mount_left": 0.4e-3}
    cuts = [0, 1, 900, 901, n]
    grouped = []
    shared_kernel = integration._integrate_linear_group
    # JointMechanics.step looks the shared kernel up in engine
    monkeypatch.setattr(
        engine,
        "_integrate_linear_group",
        lambda group, dt: (
            grouped.append({p.params.member for p in group}),
            shared_kernel(group, dt),
        ),
    )
    for severity, chunks in ((None, None), (worn, cuts)):
        own = _own_kernel(params, loads, base, severity, chunks)
        sim = jm.JointMechanics(FS_HZ, params)
        if chunks is None:
            shared = [
                jm.simulate_joint(
                    loads, FS_HZ, parameters=params, severity=severity, base_acceleration=base
                )
            ]
            grouped.append(None)  # end of the one-block step
        else:
            shared = []
            for a, b in zip(chunks[:-1], chunks[1:], strict=True):
                sev = {m: (v if np.ndim(v) == 0 else v[a:b]) for m, v in worn.items()}
                shared.append(
                    sim.step(
                        {m: v[a:b] for m, v in loads.items()},
                        sev,
                        {m: v[a:b] for m, v in base.items()},
                    )
                )
                grouped.append(None)
        for m in params:
            for i, (resp, _) in enumerate(own[m]):
                got = shared[i][m]
                for name in (
                    "displacement_m",
                    "velocity_mps",
                    "acceleration_mps2",
                    "in_contact",
                    "impact",
                ):
                    np.testing.assert_array_equal(
                        getattr(got, name), getattr(resp, name), err_msg=f"{m} {name} block {i}"
                    )
            if chunks is not None:
                np.testing.assert_array_equal(
                    sim.states[m].displacement_m, own[m][-1][1].displacement_m
                )
                np.testing.assert_array_equal(sim.states[m].force_n, own[m][-1][1].force_n)
    # the comparison covered the shared kernel: gap-free members (the bumpers, mounts and a
    # metalastik) went through it, members with play or changing wear did not
    gap_free = {
        "metalastik_left",
        "metalastik_right",
        "bumper_left",
        "bumper_right",
        "mount_left",
        "mount_right",
    }
    steps, current = [], set()
    for g in grouped:  # the members that shared a kernel, per step call
        if g is None:
            steps.append(current)
            current = set()
        else:
            current |= g
    assert steps[0] == gap_free
    # chunks: the constant-wear mount never, the metalastik while its stiffness changes not
    # (its first chunk is one sample long, so of one stiffness, and it may share that one)
    assert all("mount_left" not in g for g in steps[1:])
    assert steps[2] == gap_free - {"metalastik_right", "mount_left"}


def test_member_loads_are_the_documented_expressions_bit_for_bit():
    # member_loads evaluates rotate_front_to_rear, mount_load_x and bumper_contact_force in one
    # pass; the numbers must be theirs (worn bumper included), with or without a given cos/sin
    n = 4000
    pin, damper, gamma, gamma_rate = _vehicle_like_inputs(n)
    lost = {"bumper_left": np.linspace(0.0, 0.02, n), "bumper_right": 0.005}
    loads = jm.member_loads(pin, damper, gamma, gamma_rate, severity=lost)
    pin_rear = jm.rotate_front_to_rear(pin, gamma)
    np.testing.assert_array_equal(loads["bearing"], pin_rear)
    np.testing.assert_array_equal(loads["metalastik_left"], 0.5 * pin_rear)
    np.testing.assert_array_equal(
        loads["mount_left"][:, 0], jm.mount_load_x(damper[:, 0], gamma, 1)
    )
    np.testing.assert_array_equal(
        loads["mount_right"][:, 0], jm.mount_load_x(damper[:, 1], gamma, -1)
    )
    for member in ("bumper_left", "bumper_right"):
        want = -jm.bumper_contact_force(
            gamma,
            gamma_rate,
            jm.default_bumper_geometry(member),
            np.broadcast_to(lost[member], (n,)),
        )
        np.testing.assert_array_equal(loads[member][:, 0], want, err_msg=member)
        assert np.any(want != 0)  # the excursion to 51° reaches the (worn) blocks
    given = jm.member_loads(
        pin,
        damper,
        gamma,
        gamma_rate,
        severity=lost,
        cos_gamma=np.cos(gamma),
        sin_gamma=np.sin(gamma),
    )
    assert all(np.array_equal(given[m], loads[m]) for m in loads)
    assert all(v.flags.f_contiguous for v in loads.values())  # each axis a contiguous column
    bad = gamma_rate.copy()
    bad[7] = np.inf
    with pytest.raises(ParameterError, match="gamma_rate_rad_s"):
        jm.member_loads(pin, damper, gamma, bad)
    with pytest.raises(DimensionError, match="damper_force_n"):
        jm.member_loads(pin, damper[:, :1], gamma, gamma_rate)
