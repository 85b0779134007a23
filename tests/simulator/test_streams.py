"""End-to-end checks of the generated sensor streams and their ground truth (issue #3).

Every test runs the chain vehicle -> road + joint mechanics -> sensors -> sensor faults on a
real simulated manoeuvre (split integrator, 1 ms, to stay fast) and checks a law, an analytic
value or an independent re-derivation on the streams themselves. Statistical tolerances are
stated where they are used; seeds are fixed, so a pass is reproducible.
"""

import dataclasses
import functools
import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.batches import (
    MAX_BATCH_DURATION_S,
    batch_from_arrow,
    batch_to_arrow,
    concatenate,
)
from articulation.errors import DataError, ParameterError
from articulation.layout import default_layout
from articulation.simulator import manoeuvres as mv
from articulation.simulator import road
from articulation.simulator import sensors as sn
from articulation.simulator.evaluation import articulation_peaks, classify_oscillation
from articulation.simulator.faults import Fault, parse_fault
from articulation.simulator.joint_mechanics import default_joint_parameters
from articulation.simulator.parameters import LEVEL_SET_POINT_PA, P_AMAX, BusModel, kernel_vector
from articulation.simulator.results import SimulationResult
from articulation.simulator.simulation import simulate
from articulation.simulator.streams import (
    StreamOptions,
    band_amplitude_m,
    generate_streams,
    load_parquet,
    save_parquet,
    simulate_streams,
)
from articulation.units import bar_to_pa, kmh_to_mps

MODEL = BusModel.for_load("empty")
LAYOUT = default_layout()
FS_HZ = 1000.0
#: The harder sensor models (off by default): the IMUs' mounting-point vibration, a thermal day.
MOUNTING = StreamOptions(mounting_vibration=True)
THERMAL_DAY = StreamOptions(thermal_day=sn.ThermalDayParams())


@functools.cache
def lane_change(speed_kmh: float) -> mv.Manoeuvre:
    return mv.lane_change(MODEL, kmh_to_mps(speed_kmh))


@functools.cache
def run(speed_kmh: float = 50.0, faults: tuple = ()) -> SimulationResult:
    """The lane change at ``speed_kmh`` (split integrator, outputs at 1 kHz)."""
    man = lane_change(speed_kmh)
    return simulate(
        MODEL,
        man.steer,
        man.speed,
        man.duration_s,
        "alg",
        faults=faults,
        integrator="split",
        dt_s=1e-3,
    )


@functools.cache
def straight_run(duration_s: float = 10.0) -> SimulationResult:
    man = mv.straight(kmh_to_mps(40.0), duration_s)
    return simulate(MODEL, man.steer, man.speed, duration_s, "alg", integrator="split", dt_s=1e-3)


def true_temperatures(t_s, options: StreamOptions | None = None, vehicle_seed: int = 0) -> dict:
    """Every sensor package's true temperature at ``t_s`` as generate_streams forms it with a
    thermal day (the day of the options' seed, a cold start at t = 0;
    sensors.package_temperatures_degc), degC: the streams interpolate the 1 Hz values, as here.
    ``options`` default: :data:`THERMAL_DAY`."""
    options = THERMAL_DAY if options is None else options
    day = sn.draw_thermal_day(options.thermal_day, sn.instance_rng(options.day_seed, "thermal_day"))
    vehicle = sn.draw_vehicle_sensors(LAYOUT, vehicle_seed)
    t_1hz = np.arange(math.ceil(t_s[-1]) + 1.0)
    temps = sn.package_temperatures_degc(day, t_1hz, LAYOUT, vehicle, options.day_offset_s)
    return {pkg: np.interp(t_s, t_1hz, v) for pkg, v in temps.items()}


def ideal_sensor_params() -> dict:
    """Every accelerometer model with all its errors switched off (no noise, bias, gain error,
    cross-axis, misalignment, skew, latency, filter; a 32-bit converter)."""
    out = {}
    for key in ("accel_bearing", "accel_metalastik", "accel_mount", "accel_bumper"):
        p = sn.default_sensor_params(key)
        out[key] = dataclasses.replace(
            p,
            noise_density_mps2_rthz=0.0,
            bandwidth_hz=None,
            adc_bits=32,
            offset_sigma_mps2=0.0,
            offset_tempco_sigma_mps2_per_k=0.0,
            sensitivity_error_sigma=0.0,
            sensitivity_tempco_sigma_per_k=0.0,
            cross_axis_sigma=0.0,
            misalignment_sigma_rad=0.0,
            pair_gain_mismatch_sigma=None,
            time_skew_sigma_s=0.0,
            latency_s=0.0,
        )
    return out


def all_arrays(streams):
    """Every array of a stream set, named (for identity checks)."""
    out = {}
    for cid, s in streams.channels.items():
        out[cid] = s.values
        out[cid + ":valid"] = np.ones(s.values.size, bool) if s.valid is None else s.valid
    for name, v in streams.truth.series.items():
        if not name.startswith("fault"):  # fault columns exist only when faults are given
            out["truth." + name] = v
    for name, v in streams.truth.band.items():
        out["truth." + name] = v
    return out


def rotate_front_to_rear(ax, ay, gamma):
    """R(γ)·a: a vector of the front frame F1 in the rear frame F2 (vehicle-model spec 2.1)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return c * ax - s * ay, s * ax + c * ay


# ------------------------------------------------------------------------------------------
# structure
# ------------------------------------------------------------------------------------------


def test_every_channel_is_streamed_on_its_own_grid():
    ss = generate_streams(run(), np.random.default_rng(1))
    assert list(ss.channels) == [c.id for c in LAYOUT.channels]
    t_end = ss.t_end_s
    assert t_end == pytest.approx(run().t_s[-1])
    for ch in LAYOUT.channels:
        s = ss[ch.id]
        assert np.all(np.isfinite(s.values)), ch.id
        if ch.is_event:
            assert s.rate_hz is None and np.all(np.diff(s.values) > 0)
            assert np.all((s.values >= 0) & (s.values < t_end))
            continue
        n = math.ceil(t_end * ch.rate_hz - 1e-9)
        assert s.values.shape == (n,), ch.id
        np.testing.assert_allclose(s.t_s, np.arange(n) / ch.rate_hz)
    # units on the wire: absolute pressure including the 120 bar precharge (spec 14.4)
    at_rest = ss["pressure.left.chamber1"].values[:100]
    assert np.all(np.abs(at_rest - bar_to_pa(120.0)) < 0.01 * bar_to_pa(250.0))
    assert 22.6e6 / 600.0 * t_end == pytest.approx(ss.n_samples, rel=0.01)  # 37.7 k/s


def test_the_valve_set_point_stream_is_the_commanded_level():
    ss = generate_streams(run(), np.random.default_rng(1))
    tr = ss.truth
    for side in ("left", "right"):
        s = ss[f"valve.{side}.setpoint"]
        rows = np.rint(s.t_s * FS_HZ).astype(int)  # the controller's update instants
        np.testing.assert_array_equal(s.values, tr[f"valve.{side}.setpoint_cmd_pa"][rows])
        level = tr["damping_level"][rows].astype(int)
        np.testing.assert_array_equal(s.values, np.asarray(LEVEL_SET_POINT_PA)[level])


# ------------------------------------------------------------------------------------------
# zero-severity faults, seeds
# ------------------------------------------------------------------------------------------

ZERO_FAULTS = (
    Fault("bearing_play", "bearing", 3.0, 0.0),
    Fault("metalastik_wear", "metalastik_left", 0.0, 0.0),
    Fault("mount_wear", "mount_right", 1.0, 0.0),
    Fault("bumper_wear", "bumper_left", 0.0, 0.0),
    Fault("valve_stuck_open", "valve_left", 2.0, 0.0),
    Fault("valve_setpoint_drift", "valve_right", 0.0, 0.0),
    Fault("sensor_offset", "angle.primary", 4.0, 0.0),
    Fault("sensor_noise_burst", "acc.bearing.front.x", 1.0, 0.0),
    Fault("sensor_dropout", "pressure.left.chamber1", 2.0, 0.0),
    Fault("sensor_stuck", "angle.alignment", 0.0, 0.0),
    Fault("sensor_gain", "imu_front", 0.0, 0.0),
)


def test_zero_severity_faults_give_streams_identical_to_no_fault():
    man = lane_change(50.0)
    _, healthy = simulate_streams(
        MODEL, man.steer, man.speed, man.duration_s, np.random.default_rng(11), integrator="split"
    )
    _, zero = simulate_streams(
        MODEL,
        man.steer,
        man.speed,
        man.duration_s,
        np.random.default_rng(11),
        faults=ZERO_FAULTS,
        integrator="split",
    )
    a, b = all_arrays(healthy), all_arrays(zero)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    for i, f in enumerate(ZERO_FAULTS):  # the truth still records them, at zero
        assert not np.any(zero.truth[f"fault{i}.{f.kind.value}.{f.target}"])
    # the same list with one severity made non-zero is not identical (the check can fail)
    live = ZERO_FAULTS[:6] + (Fault("sensor_offset", "angle.primary", 4.0, 0.01),)
    _, hurt = simulate_streams(
        MODEL,
        man.steer,
        man.speed,
        man.duration_s,
        np.random.default_rng(11),
        faults=live,
        integrator="split",
    )
    assert not np.array_equal(hurt["angle.primary"].values, healthy["angle.primary"].values)


def test_same_seed_same_streams_other_seeds_differ():
    r = run()
    a = all_arrays(generate_streams(r, np.random.default_rng(5)))
    b = all_arrays(generate_streams(r, np.random.default_rng(5)))
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    c = generate_streams(r, np.random.default_rng(6))
    noiseless = {
        "valve.left.setpoint",
        "valve.right.setpoint",
        "angle.alignment",
        "angle.alignment_on",
    }
    for cid, s in c.channels.items():
        same = np.array_equal(s.values, a[cid])
        assert same == (cid in noiseless), cid
    # the vehicle run is the same, so is the articulation truth; the road is redrawn
    np.testing.assert_array_equal(c.truth["gamma_rad"], a["truth.gamma_rad"])
    assert not np.array_equal(c.truth["x.bearing.x_m"], a["truth.x.bearing.x_m"])
    # another vehicle (sensor constants) on the same run noise: other biases and gains
    d = generate_streams(r, np.random.default_rng(5), options=StreamOptions(vehicle_seed=1))
    delta = d["angle.primary"].values - a["angle.primary"]
    p = sn.default_sensor_params("angle_primary")
    i0, i1 = (sn.draw_vehicle_sensors(LAYOUT, seed).by_sensor["angle_primary"] for seed in (0, 1))
    g = np.interp(d["angle.primary"].t_s - p.latency_s, r.t_s, r["gamma"])
    want = (i1.offset_rad - i0.offset_rad) + p.nonlinearity_amplitude_rad * (
        np.sin(2 * g + i1.nonlinearity_phase_rad) - np.sin(2 * g + i0.nonlinearity_phase_rad)
    )
    assert abs(i1.offset_rad - i0.offset_rad) > 0
    # same noise draws, other constants: the difference is the constants' (to one LSB each)
    np.testing.assert_allclose(delta, want, rtol=0, atol=1.01 * p.resolution_rad)


def test_threads_change_nothing_but_the_wall_time():
    # the accelerometer packages run on threads with their own generators: every array and
    # the caller's generator state afterwards must be those of the sequential run
    r = run()
    faults = [
        parse_fault("bearing_play=0.8mm@1s"),
        parse_fault("mount_wear:mount_left=1mm@2s"),
        parse_fault("sensor_offset:acc.bearing.rear.x=0.5m/s^2@3s"),
    ]
    options = StreamOptions(road_class="D", self_test=sn.SelfTest(((1.0, 1.2),), 2.0))
    rng1, rng3 = np.random.default_rng(9), np.random.default_rng(9)
    one = all_arrays(generate_streams(r, rng1, faults=faults, options=options))
    three = all_arrays(generate_streams(r, rng3, faults=faults, options=options, threads=3))
    assert one.keys() == three.keys()
    for name in one:
        np.testing.assert_array_equal(one[name], three[name], err_msg=name)
    assert rng1.random() == rng3.random()


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_bad_thread_counts_are_refused(threads):
    with pytest.raises(ParameterError, match="threads"):
        generate_streams(run(), np.random.default_rng(0), threads=threads)


def test_a_sensor_fault_changes_its_channel_only():
    r = run()
    offset = 0.5 * math.pi / 180
    f = parse_fault("sensor_offset:angle.primary=0.5deg@5s")
    healthy = generate_streams(r, np.random.default_rng(2))
    faulty = generate_streams(r, np.random.default_rng(2), faults=[f])
    s_h, s_f = healthy["angle.primary"], faulty["angle.primary"]
    after = s_h.t_s >= 5.0
    np.testing.assert_array_equal(s_f.values[~after], s_h.values[~after])
    np.testing.assert_allclose(s_f.values[after] - s_h.values[after], offset, atol=1e-12)
    for cid in healthy.channels:
        if cid != "angle.primary":
            np.testing.assert_array_equal(faulty[cid].values, healthy[cid].values, err_msg=cid)


# ------------------------------------------------------------------------------------------
# accelerometer pairs: sensor_B - sensor_A is the member's relative acceleration
# ------------------------------------------------------------------------------------------

PAIRS_ON_ONE_POINT = [
    ("metalastik_left", "joint", "rear"),
    ("metalastik_right", "joint", "rear"),
    ("mount_left", "bracket", "eye"),
    ("mount_right", "bracket", "eye"),
]


def test_ideal_pairs_read_the_second_derivative_of_the_true_displacement():
    # No-play members with ideal sensors on a class-C road: B - A (the bearing's side A rotated
    # by R(γ)) must equal d²x/dt² of the independently stored truth x. The central second
    # difference at 1 kHz differs from x'' by about (ωh)²/12 <= 1 % for the <= 60 Hz content
    # here, so the tolerance is 2 % of the RMS.
    params = dict(default_joint_parameters())
    params["bearing"] = dataclasses.replace(params["bearing"], clearance_new_m=0.0)
    opts = StreamOptions(
        road_class="C", sensor_params=ideal_sensor_params(), joint_parameters=params
    )
    ss = generate_streams(run(), np.random.default_rng(3), options=opts)
    tr = ss.truth

    n = ss["acc.bearing.rear.x"].values.size  # the truth grid also holds t_end itself

    def second_difference(x):
        x = x[:n]
        return (x[2:] - 2 * x[1:-1] + x[:-2]) * FS_HZ**2

    checked = 0
    errors = {}
    for member, a, b in PAIRS_ON_ONE_POINT:
        for axis in LAYOUT.component(member).axes:
            diff = (ss[f"acc.{member}.{b}.{axis}"].values - ss[f"acc.{member}.{a}.{axis}"].values)[
                1:-1
            ]
            want = second_difference(tr.displacement_m(member, axis))
            err = np.sqrt(np.mean((diff - want) ** 2)) / np.sqrt(np.mean(want**2))
            assert err < 0.02, (member, axis, err)
            checked += 1
    ax_f, ay_f = (ss[f"acc.bearing.front.{k}"].values for k in "xy")
    gx, gy = rotate_front_to_rear(ax_f, ay_f, tr["gamma_rad"][: ax_f.size])
    for axis, front in (("x", gx), ("y", gy)):
        diff = (ss[f"acc.bearing.rear.{axis}"].values - front)[1:-1]
        want = second_difference(tr.displacement_m("bearing", axis))
        err = np.sqrt(np.mean((diff - want) ** 2)) / np.sqrt(np.mean(want**2))
        assert err < 0.02, ("bearing", axis, err)
        errors[axis] = err
        checked += 1
    assert checked == 8
    # without the rotation the bearing identity is much worse (the check can fail), although
    # γ stays near 1° in this lane change
    raw = (ss["acc.bearing.rear.x"].values - ax_f)[1:-1]
    want = second_difference(tr.displacement_m("bearing", "x"))
    raw_err = np.sqrt(np.mean((raw - want) ** 2)) / np.sqrt(np.mean(want**2))
    assert raw_err > 10 * errors["x"], (raw_err, errors)


def test_a_pair_across_a_member_at_rest_differs_only_by_its_sensor_errors():
    # Straight running at constant speed on a smooth road: the member does not move, so
    # B - A is the two packages' bias difference (offset + tempco x package temperature) plus
    # white noise of sigma sqrt(2)·N·sqrt(ENBW). Mean: within 5 standard errors of the
    # low-passed noise plus one LSB; sigma: within 10 % (about 20 standard errors).
    r = straight_run()
    ss = generate_streams(r, np.random.default_rng(4), options=StreamOptions(road_class=None))
    vehicle = sn.draw_vehicle_sensors(LAYOUT, 0)
    temp_p = sn.default_sensor_params("package_temperature")
    for member, side_a, side_b in PAIRS_ON_ONE_POINT:
        axes = LAYOUT.component(member).axes
        p = sn.default_sensor_params(LAYOUT.channel(f"acc.{member}.{side_a}.x").noise_model)
        sigma = sn.white_noise_sigma(p.noise_density_mps2_rthz, p.bandwidth_hz, FS_HZ)
        for j, axis in enumerate(axes):
            ca = ss[f"acc.{member}.{side_a}.{axis}"]
            cb = ss[f"acc.{member}.{side_b}.{axis}"]
            diff = cb.values - ca.values
            bias = []
            for side in (side_a, side_b):
                pkg = f"acc_{member}_{side}"
                inst = vehicle.by_sensor[pkg]
                temp = sn.package_temperature_degc(ca.t_s, temp_p, vehicle.package_temperature[pkg])
                bias.append(
                    inst.offset_mps2[j]
                    + inst.offset_tempco_mps2_per_k[j] * (temp - p.reference_temperature_degc)
                )
            want = np.mean(bias[1] - bias[0])
            n_eff = (
                diff.size * sn.equivalent_noise_bandwidth_hz(p.bandwidth_hz, FS_HZ) / (FS_HZ / 2)
            )
            stderr = math.sqrt(2) * sigma / math.sqrt(n_eff)
            assert abs(np.mean(diff) - want) < 5 * stderr + p.lsb_mps2, (member, axis)
            assert np.std(diff) == pytest.approx(math.sqrt(2) * sigma, rel=0.10), (member, axis)
    # and with ideal sensors the pair agrees exactly (to the 32-bit LSB)
    ideal = generate_streams(
        r,
        np.random.default_rng(4),
        options=StreamOptions(road_class=None, sensor_params=ideal_sensor_params()),
    )
    for member, side_a, side_b in PAIRS_ON_ONE_POINT:
        d = ideal[f"acc.{member}.{side_b}.x"].values - ideal[f"acc.{member}.{side_a}.x"].values
        assert np.max(np.abs(d)) < 1e-6


# ------------------------------------------------------------------------------------------
# faults end to end
# ------------------------------------------------------------------------------------------


def test_relative_displacement_rises_monotonically_with_bearing_play():
    # The lane change sweeps the bearing across its gap: the true peak-to-peak displacement
    # grows by the added play (quasi-static, docs/joint-mechanics.md section 5) within 10 %,
    # and the accelerometer pair sees more relative motion (rattle) on the streams.
    plays_m = (0.0, 0.25e-3, 0.5e-3, 1.0e-3, 2.0e-3)
    p2p, pair_rms = [], []
    for play in plays_m:
        ss = generate_streams(
            run(), np.random.default_rng(1), faults=[Fault("bearing_play", "bearing", 0.0, play)]
        )
        tr = ss.truth
        p2p.append([np.ptp(tr.displacement_m("bearing", a)) for a in "xy"])
        gx, gy = rotate_front_to_rear(
            ss["acc.bearing.front.x"].values,
            ss["acc.bearing.front.y"].values,
            tr["gamma_rad"][: ss["acc.bearing.front.x"].values.size],
        )
        dy = ss["acc.bearing.rear.y"].values - gy
        pair_rms.append(float(np.std(dy)))
    p2p = np.array(p2p)
    assert np.all(np.diff(p2p, axis=0) > 0)
    growth = p2p[:, 1] - p2p[0, 1]
    np.testing.assert_allclose(growth[1:], np.array(plays_m[1:]), rtol=0.10)
    assert np.all(np.diff(pair_rms) > 0), pair_rms


def test_the_mechanical_fault_is_in_the_truth_from_its_onset():
    f = parse_fault("bearing_play=0.8mm@5s")
    ss = generate_streams(run(), np.random.default_rng(1), faults=[f])
    tr = ss.truth
    sev = tr["fault0.bearing_play.bearing"]
    np.testing.assert_array_equal(sev, np.where(tr.t_s >= 5.0, 0.8e-3, 0.0))
    assert ss.meta["faults"] == ["bearing_play:bearing=0.0008m@5.0s"]
    healthy = generate_streams(run(), np.random.default_rng(1))
    before = tr.t_s < 5.0
    np.testing.assert_array_equal(
        tr["x.bearing.y_m"][before], healthy.truth["x.bearing.y_m"][before]
    )
    assert np.ptp(tr["x.bearing.y_m"][~before]) > np.ptp(healthy.truth["x.bearing.y_m"][~before])


def test_stuck_open_valves_no_pressure_difference_and_a_growing_oscillation():
    # 80 km/h lane change (paper Table 2 case where the algorithm uses D2): with both valves
    # stuck open the measured chamber pressure difference stays near zero while the joint
    # moves, and the articulation oscillation seen by the angle sensor grows into the stop.
    man = lane_change(80.0)
    stuck = (Fault("valve_stuck_open", "valve_left"), Fault("valve_stuck_open", "valve_right"))
    out = {}
    for name, faults in (("healthy", ()), ("stuck", stuck)):
        _, ss = simulate_streams(
            MODEL,
            man.steer,
            man.speed,
            man.duration_s,
            np.random.default_rng(9),
            faults=faults,
            integrator="split",
        )
        out[name] = ss
    steer = {}
    for name, ss in out.items():
        t = ss["pressure.left.chamber1"].t_s
        w = (t >= man.t_start_s) & (t <= man.t_end_steer_s)
        dp = [
            ss[f"pressure.{s}.chamber2"].values - ss[f"pressure.{s}.chamber1"].values
            for s in ("left", "right")
        ]
        steer[name] = max(float(np.max(np.abs(d[w]))) for d in dp)
    # sensor allowance: two transmitters' total error band, 1 % FS each = 2 x 2.5 bar
    assert steer["stuck"] < 5e5
    assert steer["healthy"] > 10 * steer["stuck"]
    # the truth shows the jammed spool: the opening never falls below the full area
    a_max = kernel_vector(MODEL)[P_AMAX]
    for side in ("left", "right"):
        assert np.min(out["stuck"].truth[f"valve.{side}.orifice_area_m2"]) >= a_max * (1 - 1e-9)
        assert np.min(out["healthy"].truth[f"valve.{side}.orifice_area_m2"]) < 0.5 * a_max
    gamma_stop = MODEL.options.gamma_stop_rad
    sos = scipy.signal.butter(4, 2.0, fs=100.0, output="sos")  # the angle channel's 100 Hz
    verdict = {}
    for name, ss in out.items():
        ang = ss["angle.primary"]
        smooth = scipy.signal.sosfiltfilt(sos, ang.values)  # 2 Hz: noise far below 0.1°
        peaks = articulation_peaks(ang.t_s, smooth, man.t_end_steer_s)
        verdict[name] = classify_oscillation(peaks, np.max(np.abs(smooth)) >= gamma_stop)[0]
        if name == "stuck":
            assert peaks.size >= 3 and np.max(peaks) > 1.5 * peaks[0]
    # the damped joint does not oscillate at all after the steer (no two amplitudes above the
    # 0.1 deg hysteresis); the free one snakes to the stop
    assert verdict == {"healthy": "none", "stuck": "grows"}
    assert np.max(np.abs(out["healthy"]["angle.primary"].values)) < math.radians(2.0)


def test_the_primary_angle_sensor_reads_the_true_angle_within_its_stated_accuracy():
    ss = generate_streams(run(), np.random.default_rng(8))
    p = sn.default_sensor_params("angle_primary")
    inst = sn.draw_vehicle_sensors(LAYOUT, 0).by_sensor["angle_primary"]
    s = ss["angle.primary"]
    tr = ss.truth
    truth = np.interp(s.t_s - p.latency_s, tr.t_s, tr["gamma_rad"])  # the stamp comes late
    err = s.values - truth
    bound = p.accuracy_bound_rad(inst.offset_rad)
    assert np.max(np.abs(err)) <= bound
    # the error is the stated one, not zero: offset plus the second harmonic and noise
    assert np.mean(err) == pytest.approx(
        inst.offset_rad
        + p.nonlinearity_amplitude_rad * np.mean(np.sin(2 * truth + inst.nonlinearity_phase_rad)),
        abs=3 * p.noise_sigma_rad,
    )


# ------------------------------------------------------------------------------------------
# what the sensors feel besides the planar truth: road vibration, temperature, bandwidth
# (the first two behind StreamOptions.mounting_vibration and .thermal_day, off by default)
# ------------------------------------------------------------------------------------------


def test_the_harder_sensor_models_are_off_by_default_and_each_touches_only_its_sensors():
    # Off by default: the monitor's gyro-path check does not yet hold on them (sensor-layer.md
    # section 2). The mounting vibration changes only the IMU channels, bit for bit; a
    # thermal day leaves the channels without a tempco (steering, speed, set points) alone.
    default = StreamOptions()
    assert default.mounting_vibration is False and default.thermal_day is None
    r = run()
    base = generate_streams(r, np.random.default_rng(6))
    assert "day" not in base.meta and "mounting_vibration" not in base.meta
    imu = {ch.id for ch in LAYOUT.channels if ch.id.startswith("imu.")}
    mounted = generate_streams(r, np.random.default_rng(6), options=MOUNTING)
    day = generate_streams(r, np.random.default_rng(6), options=THERMAL_DAY)
    assert mounted.meta["mounting_vibration"] is True
    assert day.meta["day"]["seed"] == 0
    no_tempco = {ch.id for ch in LAYOUT.channels if ch.kind in ("speed", "setpoint")}
    no_tempco.add("angle.steering")
    for ch in LAYOUT.channels:
        same = np.array_equal(mounted[ch.id].values, base[ch.id].values)
        assert same == (ch.id not in imu), ch.id
        if ch.id in no_tempco:
            np.testing.assert_array_equal(day[ch.id].values, base[ch.id].values)
    for cid in ("angle.primary", "pressure.left.chamber1", "imu.front.gyro_z"):
        assert not np.array_equal(day[cid].values, base[cid].values), cid
    with pytest.raises(ParameterError, match="mounting_vibration"):
        StreamOptions(mounting_vibration=1)
    with pytest.raises(ParameterError, match="thermal_day"):
        StreamOptions(thermal_day=20.0)
    with pytest.raises(ParameterError, match="day_seed"):
        StreamOptions(day_seed=-1)
    with pytest.raises(ParameterError, match="day_offset_s"):
        StreamOptions(day_offset_s=-1.0)


def test_on_a_thermal_day_the_primary_angle_sensor_reads_within_its_accuracy_and_drift():
    ss = generate_streams(run(), np.random.default_rng(8), options=THERMAL_DAY)
    p = sn.default_sensor_params("angle_primary")
    inst = sn.draw_vehicle_sensors(LAYOUT, 0).by_sensor["angle_primary"]
    s = ss["angle.primary"]
    tr = ss.truth
    truth = np.interp(s.t_s - p.latency_s, tr.t_s, tr["gamma_rad"])  # the stamp comes late
    err = s.values - truth
    # a cold morning: the sensor is far below its reference temperature and warming up
    d_temp = true_temperatures(s.t_s)["angle_primary"] - p.reference_temperature_degc
    assert np.all(d_temp < -5.0)
    bound = p.accuracy_bound_rad(inst.offset_rad, temperature_delta_k=float(np.max(-d_temp)))
    assert np.max(np.abs(err)) <= bound
    # the error is the stated one, not zero: offset, the second harmonic, the thermal drift
    # (which the noise alone would not hide: k_T dT is several noise sigmas) and noise
    drift = p.thermal_drift_rad_per_k * d_temp
    assert abs(np.mean(drift)) > 1.5 * p.noise_sigma_rad
    assert np.mean(err) == pytest.approx(
        inst.offset_rad
        + np.mean(drift)
        + p.nonlinearity_amplitude_rad * np.mean(np.sin(2 * truth + inst.nonlinearity_phase_rad)),
        abs=3 * p.noise_sigma_rad / math.sqrt(s.values.size) + 0.5 * p.resolution_rad / 10,
    )


def _ideal_imu_params(**gyro) -> dict:
    """Ideal IMU accelerometers, a 32-bit gyro with its other errors (``gyro`` overrides)."""
    params = {
        "imu_accel": dataclasses.replace(
            sn.default_sensor_params("imu_accel"),
            noise_density_mps2_rthz=0.0,
            adc_bits=32,
            offset_sigma_mps2=0.0,
            offset_tempco_sigma_mps2_per_k=0.0,
            sensitivity_error_sigma=0.0,
            cross_axis_sigma=0.0,
            misalignment_sigma_rad=0.0,
            time_skew_sigma_s=0.0,
            latency_s=0.0,
        ),
        "imu_gyro": dataclasses.replace(sn.GyroParams(), adc_bits=32, **gyro),
    }
    return params


def test_the_imus_feel_the_road_at_their_mounting_points():
    # The same run and generator on road C and on a smooth road: every IMU reading differs by
    # exactly its mounting point's vibration, recomputed here from the same road draw (the
    # generator's first child) with the public mounting_vibration functions. The accelerometer
    # reads g·θ − h·θ̈ (x), g·φ − h·φ̈ (y) plus its vertical cross-axis share of a_z; the gyro
    # its scale times the g-sensitivity and cross-axis terms (sampled at its skewed stamps).
    r = straight_run()
    params = _ideal_imu_params()
    rough, smooth = (
        generate_streams(
            r,
            np.random.default_rng(4),
            options=dataclasses.replace(MOUNTING, road_class=cls, sensor_params=params),
        )
        for cls in ("C", None)
    )
    road_rng = np.random.default_rng(4).spawn(1 + len(LAYOUT.channels))[0]
    n = r.t_s.size - 1  # the result's last, off-grid row is not streamed
    t_run = np.arange(n) / FS_HZ
    tracks = road.joint_road_vibration(
        t_run, np.maximum(r["u"][:n], 0.0), "C", road_rng, road.RoadTransferParameters()
    ).tracks
    vehicle = sn.draw_vehicle_sensors(LAYOUT, 0)
    gyro_p = params["imu_gyro"]
    for body, x in (("front", 1.0), ("rear", -1.0)):
        (vib,) = sn.mounting_point_vibration(
            tracks, FS_HZ, [(body, x, 0.0)], road.QuarterCarParameters()
        )
        inst = vehicle.by_sensor[f"imu_{body}"]
        cx, cy = inst.mounting.accel_vertical_cross_axis
        acc = {
            "acc_x": vib.specific_force_x_mps2 + cx * vib.vertical_acceleration_mps2,
            "acc_y": vib.specific_force_y_mps2 + cy * vib.vertical_acceleration_mps2,
        }
        for q, want in acc.items():
            cid = f"imu.{body}.{q}"
            got = rough[cid].values - smooth[cid].values
            rows = np.rint(rough[cid].t_s * FS_HZ).astype(int)
            np.testing.assert_allclose(got, want[rows], rtol=0, atol=1e-6, err_msg=cid)
            assert np.std(got) > 0.05, cid  # tenths of m/s², not noise
        zero = np.zeros(n)
        term = sn.gyro_vibration_radps(vib, inst.mounting, zero, zero)
        s = rough[f"imu.{body}.gyro_z"]
        want = inst.gyro.scale * sn.sample_at_channel_times(
            term, 0.0, FS_HZ, s.t_s, latency_s=gyro_p.latency_s, skew_s=inst.gyro.skew_s
        )
        got = s.values - smooth[f"imu.{body}.gyro_z"].values
        np.testing.assert_allclose(got, want, rtol=0, atol=2 * gyro_p.lsb_radps)
        assert np.std(got) > math.radians(0.005)  # hundredths of °/s: the coupling is there


def test_tempcos_act_on_the_gyros_angle_sensor_and_pressure_transmitters_in_the_streams():
    # A straight run on a smooth road with a fast-warming day (every location warms within
    # about a minute): each reading's error against its truth moves with the package's true
    # temperature by that instance's coefficient. Least-squares slope of the error on the
    # temperature, within 6 standard errors of the instance's coefficient.
    fast = sn.ThermalLocation(12.0, 20.0, 10.0, 0.0)
    options = StreamOptions(
        road_class=None,
        thermal_day=dataclasses.replace(sn.ThermalDayParams(), joint=fast, damper=fast, body=fast),
        sensor_params=_ideal_imu_params(bias_instability_radps=0.0),
    )
    r = straight_run(60.0)
    ss = generate_streams(r, np.random.default_rng(2), options=options)
    vehicle = sn.draw_vehicle_sensors(LAYOUT, 0)

    def slope(err, temp):
        design = np.column_stack([temp - temp.mean(), np.ones_like(temp)])
        coef, res, *_ = np.linalg.lstsq(design, err, rcond=None)
        sigma = math.sqrt(res[0] / (err.size - 2))
        return coef[0], sigma / math.sqrt(np.sum((temp - temp.mean()) ** 2))

    # gyros: the true yaw rate is zero on the straight
    for body in ("front", "rear"):
        s = ss[f"imu.{body}.gyro_z"]
        temp = true_temperatures(s.t_s, options)[f"imu_{body}"]
        assert np.ptp(temp) > 10.0
        k, se = slope(s.values, temp)
        want = vehicle.by_sensor[f"imu_{body}"].gyro.bias_tempco_radps_per_k
        assert abs(k - want) < 6 * se and abs(want) > 6 * se, body
    # the primary angle sensor: γ stays near zero, its error is offset + drift + noise
    p = sn.default_sensor_params("angle_primary")
    s = ss["angle.primary"]
    gamma = np.interp(s.t_s - p.latency_s, r.t_s, r["gamma"])
    k, se = slope(s.values - gamma, true_temperatures(s.t_s, options)["angle_primary"])
    assert abs(k - p.thermal_drift_rad_per_k) < 6 * se
    # a pressure transmitter at the precharge: FS·TC_zero + p·TC_span per kelvin
    pp = sn.default_sensor_params("damper_pressure")
    s = ss["pressure.left.chamber1"]
    inst = vehicle.by_sensor["pressure_left_chamber1"]
    p_abs = np.interp(s.t_s, r.t_s, r["p_L1"]) + pp.precharge_pa
    temp = true_temperatures(s.t_s, options)["pressure_left_chamber1"]
    k, se = slope(s.values - p_abs, temp)
    want = pp.range_pa * inst.tc_zero_fs_per_k + np.mean(p_abs) * inst.tc_span_per_k
    assert abs(k - want) < 6 * se + 0.01 * abs(want)
    # and without a day (the default) the angle sensor sits at its reference temperature (the
    # same noise: the readings differ by the drift alone, to a step of each quantisation) and
    # the MEMS packages follow their own warm-up
    still = generate_streams(
        r, np.random.default_rng(2), options=dataclasses.replace(options, thermal_day=None)
    )
    s = ss["angle.primary"]
    d_temp = true_temperatures(s.t_s, options)["angle_primary"] - p.reference_temperature_degc
    np.testing.assert_allclose(
        s.values - still["angle.primary"].values,
        p.thermal_drift_rad_per_k * d_temp,
        rtol=0,
        atol=2.01 * p.resolution_rad,
    )
    temp_p = sn.default_sensor_params("package_temperature")
    for cid in ("temp.imu_front", "temp.acc_bearing_rear"):
        pkg = LAYOUT.channel(cid).sensor
        want = sn.package_temperature_degc(still[cid].t_s, temp_p, vehicle.package_temperature[pkg])
        assert np.mean(still[cid].values - want) == pytest.approx(0.0, abs=0.05)
    assert np.ptp(true_temperatures(s.t_s, options)["imu_front"]) > 10.0


def test_the_fast_bumper_channels_carry_only_sensor_noise_above_500_hz():
    # Documented bandwidth (docs/sensor-layer.md section 2): the truth behind the 4 kHz
    # channels is sampled at the vehicle model's 1 kHz, so it ends at 500 Hz, and on a drive
    # that does not reach the end stop it ends far below (member mode 25 Hz, road < 60 Hz).
    # Above 500 Hz each channel is its sensor's own noise: density N through the one-pole
    # filter at 1 kHz, within 5 % (Welch over 10 s: about 2 % per band).
    ss = generate_streams(run(), np.random.default_rng(3))
    p = sn.default_sensor_params("accel_bumper")
    fs = 4000.0
    a = sn.lowpass_coefficient(p.bandwidth_hz, fs)
    for cid in ("acc.bumper_left.front.x", "acc.bumper_left.rear.x", "acc.bumper_right.rear.x"):
        x = ss[cid].values
        f, psd = scipy.signal.welch(x - x.mean(), fs=fs, nperseg=1024)
        floor = (
            p.noise_density_mps2_rthz**2
            * np.abs((1 - a) / (1 - a * np.exp(-2j * np.pi * f / fs))) ** 2
        )
        for lo, hi in ((550.0, 950.0), (1050.0, 1950.0)):
            band = (f >= lo) & (f <= hi)
            assert np.mean(psd[band]) == pytest.approx(np.mean(floor[band]), rel=0.05), (cid, lo)
        below = f < 100.0
        assert np.sum(psd[below]) > 100 * np.sum(floor[below])  # the truth is there, below
    # the truth's relative motion of the block has nothing above 100 Hz worth a micro-g
    xb = ss.truth["x.bumper_left.x_m"]
    f, psd = scipy.signal.welch(np.diff(xb, 2) * FS_HZ**2, fs=FS_HZ, nperseg=1024)
    assert np.sqrt(np.sum(psd[f > 100.0]) * (f[1] - f[0])) < 1e-4


# ------------------------------------------------------------------------------------------
# band amplitude
# ------------------------------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    amp=st.floats(1e-6, 1e-3),
    ratio=st.floats(0.8, 1.25),
    phase=st.floats(0, 2 * math.pi),
    f0=st.sampled_from([12.0, 15.0, 18.0, 20.0, 25.0]),
)
def test_band_amplitude_of_a_sinusoid_is_its_amplitude(amp, ratio, phase, f0):
    t = np.arange(20_000) / FS_HZ
    x = amp * np.cos(2 * np.pi * f0 * ratio * t + phase) + 3e-3  # a static offset is ignored
    tc, a = band_amplitude_m(x, FS_HZ, f0, 1.0)
    np.testing.assert_allclose(tc, np.arange(20) + 0.5)
    np.testing.assert_allclose(a, amp, rtol=0.01)


def test_band_amplitude_rejects_out_of_band_and_adds_powers():
    t = np.arange(10_000) / FS_HZ
    _, out = band_amplitude_m(1e-4 * np.sin(2 * np.pi * 5.0 * t), FS_HZ, 15.0)
    assert np.max(out) < 0.01 * 1e-4
    two = 3e-5 * np.sin(2 * np.pi * 13.0 * t) + 4e-5 * np.sin(2 * np.pi * 17.0 * t)
    _, both = band_amplitude_m(np.column_stack((two, 2 * two)), FS_HZ, 15.0)
    np.testing.assert_allclose(both[:, 0], 5e-5, rtol=0.01)  # sqrt(3² + 4²)
    np.testing.assert_allclose(both[:, 1], 2 * both[:, 0], rtol=1e-12)
    with pytest.raises(ParameterError, match="whole number"):
        band_amplitude_m(two, FS_HZ, 15.0, window_s=0.0015)
    with pytest.raises(ParameterError, match="Nyquist"):
        band_amplitude_m(two, FS_HZ, 400.0)


def test_band_amplitude_equals_the_windowed_fft_band_power():
    # independent re-derivation: per window, numpy's rfft of the Hann-weighted samples, the
    # bins inside [f/√2, f√2], Parseval with the window's power; amplitude = √2 × band RMS.
    # The compiled sum may be reassociated, so agreement is to rounding (1e-10 relative).
    rng = np.random.default_rng(12)
    x = np.cumsum(rng.standard_normal((7_300, 2)), axis=0) * 1e-6  # 7 whole windows + rest
    f0, n_win = 18.0, 1000
    _, got = band_amplitude_m(x, FS_HZ, f0, 1.0)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n_win) / n_win)
    freqs = np.fft.rfftfreq(n_win, 1.0 / FS_HZ)
    band = (freqs >= f0 / math.sqrt(2)) & (freqs <= f0 * math.sqrt(2))
    windows = x[: 7 * n_win].reshape(7, n_win, 2)
    spectrum = np.fft.rfft(windows * w[None, :, None], axis=1)
    power = np.sum(np.abs(spectrum[:, band, :]) ** 2, axis=1)
    # one-sided Parseval: band RMS² = 2·Σ|X_k|² / (n·Σw²); amplitude² = 2·RMS²
    want = np.sqrt(2.0 * (2.0 * power / (n_win * np.sum(w * w))))
    np.testing.assert_allclose(got, want, rtol=1e-10)
    assert got.shape == (7, 2) and np.all(got > 0)


def test_truth_band_amplitude_tracks_the_true_displacement():
    ss = generate_streams(run(), np.random.default_rng(1))
    tr = ss.truth
    for member in ("bearing", "mount_left", "metalastik_right"):
        for axis in LAYOUT.component(member).axes:
            f = LAYOUT.component(member).frequency_hz(axis)
            _, want = band_amplitude_m(tr.displacement_m(member, axis), FS_HZ, f)
            np.testing.assert_array_equal(tr.band_amplitude_m(member, axis), want)
            assert np.all(want > 0)
    assert tr.band_t_s.size == int(ss.t_end_s)


# ------------------------------------------------------------------------------------------
# Parquet and batches
# ------------------------------------------------------------------------------------------

FAULTS_WITH_LOSSES = (
    parse_fault("sensor_dropout:acc.mount_left.eye.x@5s,for=1s"),
    parse_fault("sensor_stuck:angle.alignment@0s"),
    parse_fault("sensor_drift:imu.front.gyro_z=0.01deg/s/s@2s"),
    parse_fault("bearing_play=0.5mm@3s"),
)


@functools.cache
def lossy_streams():
    return generate_streams(run(), np.random.default_rng(21), faults=FAULTS_WITH_LOSSES)


def test_parquet_round_trip_is_exact(tmp_path):
    ss = lossy_streams()
    path = save_parquet(ss, tmp_path / "run")
    assert sorted(p.name for p in path.iterdir()) == sorted(
        ["meta.json", "events.parquet", "truth.parquet", "truth_band.parquet"]
        + [f"streams_{r:g}hz.parquet" for r in (4000, 1000, 200, 100, 50, 1)]
    )
    back = load_parquet(path)
    assert back.t_end_s == ss.t_end_s
    assert back.faults == ss.faults
    assert list(back.channels) == list(ss.channels)
    a, b = all_arrays(ss), all_arrays(back)
    assert a.keys() == b.keys()
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    for cid, s in ss.channels.items():
        assert (back[cid].rate_hz, back[cid].k0) == (s.rate_hz, s.k0)
        assert (back[cid].valid is None) == (s.valid is None), cid
    np.testing.assert_array_equal(back.truth.t_s, ss.truth.t_s)
    np.testing.assert_array_equal(
        back.truth["fault3.bearing_play.bearing"], ss.truth["fault3.bearing_play.bearing"]
    )
    assert back.meta["road_class"] == "C" and back.meta["vehicle_seed"] == 0
    with pytest.raises(DataError, match="meta.json"):
        load_parquet(tmp_path / "nothing-here")


def test_batches_tile_the_streams_and_carry_the_losses():
    ss = lossy_streams()
    batches = ss.cut_batches("bus-7", 2.5, seq0=40)
    assert [b.seq for b in batches] == list(range(40, 40 + len(batches)))
    assert len(batches) == math.ceil(ss.t_end_s / 2.5)
    assert batches[0].t_start_s == 0.0 and batches[-1].t_end_s == ss.t_end_s
    for a, b in zip(batches, batches[1:], strict=False):
        assert a.t_end_s == b.t_start_s
    # dropout 5..6 s of one channel: the batch [5, 7.5) says exactly which 1000 are missing
    drop = batches[2].blocks["acc.mount_left.eye.x"]
    assert drop.valid is not None and np.count_nonzero(~drop.valid) == 1000
    assert all(
        b.blocks["acc.mount_left.eye.x"].valid is None for i, b in enumerate(batches) if i != 2
    )
    # the stuck alignment switch sends no events at all
    assert all(b.blocks["angle.alignment"].values.size == 0 for b in batches)
    joined = concatenate(batches)
    for cid, s in ss.channels.items():
        if s.rate_hz is None:
            keep = s.values if s.valid is None else s.values[s.valid]
            np.testing.assert_array_equal(joined.blocks[cid].values, keep)
        else:
            np.testing.assert_array_equal(joined.blocks[cid].values, s.values, err_msg=cid)
    back = batch_from_arrow(batch_to_arrow(batches[2]))
    for cid, blk in batches[2].blocks.items():
        np.testing.assert_array_equal(back.blocks[cid].values, blk.values)
        assert back.blocks[cid].k0 == blk.k0
    with pytest.raises(ParameterError, match="batch_s"):
        ss.cut_batches("bus-7", MAX_BATCH_DURATION_S + 1.0)
    with pytest.raises(ParameterError, match="seq0"):
        ss.cut_batches("bus-7", 1.0, seq0=-1)


@settings(max_examples=15, deadline=None)
@given(batch_s=st.floats(0.37, 9.0))
def test_any_batch_length_tiles_every_channel_exactly(batch_s):
    ss = lossy_streams()
    batches = ss.cut_batches("bus-7", batch_s)
    for cid in ("acc.bumper_left.front.x", "temp.imu_rear", "vehicle.speed"):
        s = ss[cid]
        values = np.concatenate([b.blocks[cid].values for b in batches])
        np.testing.assert_array_equal(values, s.values)
        k0 = [b.blocks[cid].k0 for b in batches]
        sizes = [b.blocks[cid].values.size for b in batches]
        assert k0 == list(np.cumsum([0] + sizes[:-1]))


# ------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------


def test_bad_input_is_named():
    r = run()
    with pytest.raises(ParameterError, match="Generator"):
        generate_streams(r, 5)
    with pytest.raises(ParameterError, match="Fault"):
        generate_streams(r, np.random.default_rng(1), faults=["bearing_play=1mm"])
    with pytest.raises(ParameterError, match="road_class"):
        StreamOptions(road_class="Z")
    with pytest.raises(ParameterError, match="truth_decimation"):
        StreamOptions(truth_decimation=0)
    bad = SimulationResult(r.t_s.copy(), r.states.copy(), r.outputs.copy(), r.meta)
    bad.states[100, 3] = np.nan
    with pytest.raises(DataError, match="non-finite"):
        generate_streams(bad, np.random.default_rng(1))
    skewed = SimulationResult(r.t_s + 0.5, r.states, r.outputs, r.meta)
    with pytest.raises(DataError, match="t = 0"):
        generate_streams(skewed, np.random.default_rng(1))


def test_truth_decimation_keeps_every_nth_sample():
    full = generate_streams(run(), np.random.default_rng(1))
    tenth = generate_streams(
        run(), np.random.default_rng(1), options=StreamOptions(truth_decimation=10)
    )
    np.testing.assert_array_equal(tenth.truth.t_s, full.truth.t_s[::10])
    for name, v in tenth.truth.series.items():
        np.testing.assert_array_equal(v, full.truth[name][::10], err_msg=name)
    np.testing.assert_array_equal(
        tenth["acc.bearing.rear.y"].values, full["acc.bearing.rear.y"].values
    )  # streams untouched


# ------------------------------------------------------------------------------------------
# the command line
# ------------------------------------------------------------------------------------------


def test_cli_simulate_writes_streams_and_truth_with_the_faults(tmp_path, capsys):
    import json

    from articulation.cli import main

    out = tmp_path / "streams"
    assert (
        main(
            [
                "simulate",
                "--route",
                "city",
                "--duration-s",
                "12",
                "--seed",
                "3",
                "--road-class",
                "B",
                "--fault",
                "bearing_play=0.8mm@5s",
                "--fault",
                "valve_stuck_open:valve_left@2s",
                "--streams-out",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    report = json.loads(capsys.readouterr().out)
    assert report["route"] == "city" and report["duration_s"] == pytest.approx(12.0)
    assert report["faults"] == [
        "bearing_play:bearing=0.0008m@5.0s",
        "valve_stuck_open:valve_left=1.0@2.0s",
    ]
    ss = load_parquet(out)
    assert ss.meta["road_class"] == "B" and ss.meta["vehicle_seed"] == 3
    tr = ss.truth
    np.testing.assert_array_equal(tr["fault0.bearing_play.bearing"] > 0, tr.t_s >= 5.0)
    # the stuck valve acted on the vehicle run: its opening is full from 2 s on
    a_max = kernel_vector(MODEL)[P_AMAX]
    late = tr.t_s >= 2.02
    assert np.all(tr["valve.left.orifice_area_m2"][late] >= a_max * (1 - 1e-9))
    assert report["stream_samples"] == ss.n_samples
    # the manoeuvre form keeps working with the new options, and bad specs are named
    assert (
        main(
            [
                "simulate",
                "--manoeuvre",
                "straight",
                "--speed-kmh",
                "30",
                "--duration-s",
                "2",
                "--fault",
                "sensor_offset:angle.primary=1deg@1s",
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["faults"][0].startswith("sensor_offset")
    assert (
        main(
            ["simulate", "--route", "city", "--duration-s", "5", "--fault", "bearing_play=0.8@30s"]
        )
        == 2
    )
    assert "needs a length" in capsys.readouterr().err
    assert main(["simulate", "--route", "city"]) == 2
    assert "--duration-s" in capsys.readouterr().err


def test_rigid_body_readings_match_the_result_s_point_accelerations():
    # Road off, ideal sensors: a side-A package and an IMU read exactly the rigid-body
    # acceleration of their point, recomputed here with SimulationResult.point_acceleration
    # (an independent implementation of [E14.1]); off-centre points check the ω̇·y lever.
    ideal = ideal_sensor_params()
    ideal["imu_accel"] = dataclasses.replace(
        sn.default_sensor_params("imu_accel"),
        noise_density_mps2_rthz=0.0,
        adc_bits=32,
        offset_sigma_mps2=0.0,
        offset_tempco_sigma_mps2_per_k=0.0,
        sensitivity_error_sigma=0.0,
        cross_axis_sigma=0.0,
        misalignment_sigma_rad=0.0,
        time_skew_sigma_s=0.0,
        latency_s=0.0,
    )
    r = run()
    ss = generate_streams(
        r, np.random.default_rng(1), options=StreamOptions(road_class=None, sensor_params=ideal)
    )
    n = ss["acc.mount_left.bracket.x"].values.size
    checked = 0
    for pkg, channels in (
        ("acc_mount_left_bracket", ["acc.mount_left.bracket.x"]),
        ("acc_bumper_right_front", ["acc.bumper_right.front.x"]),
        (
            "acc_metalastik_left_joint",
            ["acc.metalastik_left.joint.x", "acc.metalastik_left.joint.y"],
        ),
        ("imu_front", ["imu.front.acc_x", "imu.front.acc_y"]),
    ):
        comp = LAYOUT.component(pkg)
        want = r.point_acceleration(comp.body, *comp.point_m)
        assert comp.point_m[1] != 0.0 or pkg.startswith("imu")
        for j, cid in enumerate(channels):
            s = ss[cid]
            rows = np.rint(s.t_s * FS_HZ).astype(int)
            got = s.values
            if cid.startswith("acc.bumper"):  # 4 kHz: every 4th sample is on a truth row
                got, rows = got[::4], rows[::4]
            np.testing.assert_allclose(got, want[rows, j], rtol=0, atol=1e-6, err_msg=cid)
            checked += 1
    assert n == 16_000 and checked == 6
