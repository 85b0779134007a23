"""Tests of articulation.signal.fusion: redundant articulation-angle fusion and primary faults.

The module carries its own small truth and sensor generator, written from the filter's model
assumptions (the tests on the project's simulated streams are in ``test_fusion_simulated.py``):

* a city articulation trajectory: straights with a small wander that crosses zero, turns of
  8-30 deg and lane changes, joined by blends whose rate and acceleration start and end at zero
  (rate <= 10 deg/s; a variant with cosine blends has acceleration steps); the rear
  unit yaws at 0.4 rad/s per rad of articulation and the front at that plus the articulation
  rate (omega1 - omega2 = gamma_dot, paper eq 6);
* the primary angle sensor (100 Hz, 0.05 deg noise, 0.022 deg quantisation, 2 ms latency) with a
  residual offset (0.05 deg, 1 sigma) and a 0.1 deg second harmonic of random phase;
* two yaw-rate gyros (200 Hz, 0.014 deg/s/sqrt(Hz), 1 % scale error and 0.5 deg/s initial bias
  each, a bias drift rate of 1.9e-4 deg/s^2 each (warm-up) and a random walk);
* an edge-triggered alignment detector as in the sensor layer: armed outside +-0.45 deg, it fires
  (5 ms late, at most every 2 s) when |gamma| enters +-0.35 deg;
* primary faults: dropout (missing frames or NaN), stuck, jump, drift, noise burst.
"""

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import signal as sps
from scipy import stats

from articulation.errors import ConfigError, DataError, DimensionError, ParameterError
from articulation.signal import fusion
from articulation.signal.angle_faults import (
    FaultEventKind,
    GyroFault,
    GyroFaultParams,
    GyroStatus,
    GyroUnit,
    PrimaryFault,
    PrimaryFaultParams,
    PrimaryStatus,
    Source,
    fault_events_as_records,
)
from articulation.signal.fusion import (
    AngleFusion,
    AngleFusionParams,
    FusionOutput,
    batch_events,
    kernel,
    reference,
    slots,
)
from articulation.simulator.sensors import AlignmentDetectorParams, measure_alignment_with_level
from articulation.units import rad_to_deg

DEG = math.pi / 180.0
FS_TRUTH_HZ = 1000.0
YAW_PER_ARTICULATION = 0.4  # rear-unit yaw rate per articulation angle, rad/s per rad
HALF_WINDOW_RAD = 0.35 * DEG

# ---------------------------------------------------------------------------------------------
# Synthetic truth and sensors


@dataclass(frozen=True)
class Truth:
    """Truth on a 1 kHz grid and the sensors' constants.

    Series: t (s), gamma (rad), gamma_dot (rad/s), bias of w1 - w2 (rad/s) and of each gyro;
    constants: scale errors k1, k2, primary offset (rad), harmonic amplitude (rad) and phase.
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    rate_radps: np.ndarray
    bias_radps: np.ndarray
    bias1_radps: np.ndarray
    bias2_radps: np.ndarray
    scale1: float = 0.0
    scale2: float = 0.0
    offset_rad: float = 0.0
    harmonic_rad: float = 0.0
    harmonic_phase_rad: float = 0.0

    def at(self, t_s):
        """Truth state [gamma, gamma_dot, b] at times t_s (s), shape (n, 3).

        b is the filter's bias: the gyros' scale regressors are their readings, which carry the
        biases, so the filter's b is b1 - b2 - (k1 b1 - k2 b2) to first order.
        """
        b1 = np.interp(t_s, self.t_s, self.bias1_radps)
        b2 = np.interp(t_s, self.t_s, self.bias2_radps)
        return np.column_stack(
            [
                np.interp(t_s, self.t_s, self.angle_rad),
                np.interp(t_s, self.t_s, self.rate_radps),
                b1 - b2 - (self.scale1 * b1 - self.scale2 * b2),
            ]
        )

    def primary_error(self, angle_rad):
        """Slowly varying error of the primary at the angle(s) angle_rad (rad), rad."""
        return self.offset_rad + self.harmonic_rad * np.sin(
            2.0 * angle_rad + self.harmonic_phase_rad
        )


def _cosine_move(tau_s, duration_s, start_rad, end_rad):
    """Cosine blend: rate ~ sin, so the acceleration steps at both ends (an impact-like input)."""
    phase = np.pi * tau_s / duration_s
    angle = start_rad + (end_rad - start_rad) * 0.5 * (1.0 - np.cos(phase))
    rate = (end_rad - start_rad) * np.pi / (2.0 * duration_s) * np.sin(phase)
    return angle, rate


def _smooth_move(tau_s, duration_s, start_rad, end_rad):
    """Rate ~ 1 - cos: rate and acceleration both start and end at zero (peak rate 2 d / T)."""
    phase = 2.0 * np.pi * tau_s / duration_s
    delta = end_rad - start_rad
    angle = start_rad + delta * (tau_s / duration_s - np.sin(phase) / (2.0 * np.pi))
    rate = delta / duration_s * (1.0 - np.cos(phase))
    return angle, rate


def articulation_trajectory(duration_s, rng, *, fs_hz=FS_TRUTH_HZ, blend=_smooth_move):
    """A city drive: straights, turns up to +-30 deg and lane changes; rate <= ~10 deg/s.

    Moves are joined by ``blend`` (smooth by default, as the articulation of a bus: its
    acceleration spectrum falls off fast; ``_cosine_move`` gives acceleration steps).
    Returns t (s), gamma (rad), gamma_dot (rad/s) on a grid of fs_hz.
    """
    n = int(round(duration_s * fs_hz)) + 1
    t = np.arange(n) / fs_hz
    angle = np.zeros(n)
    rate = np.zeros(n)
    # Piecewise cosine moves between levels (each move starts and ends at rest).
    moves = []  # (t_start, duration, from, to)
    t_cursor = 2.0
    while t_cursor < duration_s:
        kind = rng.choice(3, p=[0.35, 0.4, 0.25])
        if kind == 0:  # straight
            t_cursor += rng.uniform(4.0, 12.0)
        elif kind == 1:  # turn: in, hold, out
            amp = rng.uniform(8.0, 30.0) * DEG * rng.choice([-1.0, 1.0])
            peak_rate = rng.uniform(4.0, 10.0) * DEG
            t_move = np.pi / 2.0 * abs(amp) / peak_rate
            if blend is _smooth_move:
                t_move = 2.0 * abs(amp) / peak_rate
            hold = rng.uniform(1.0, 5.0)
            moves.append((t_cursor, t_move, 0.0, amp))
            moves.append((t_cursor + t_move, hold, amp, amp))
            t_cursor += t_move + hold
            moves.append((t_cursor, t_move, amp, 0.0))
            t_cursor += t_move
        else:  # lane change: 0 -> +A -> -A -> 0
            amp = rng.uniform(2.0, 5.0) * DEG * rng.choice([-1.0, 1.0])
            period = rng.uniform(3.0, 6.0)
            for frac, a, b in ((0.25, 0.0, amp), (0.5, amp, -amp), (0.25, -amp, 0.0)):
                moves.append((t_cursor, frac * period, a, b))
                t_cursor += frac * period
    for t0, dur, a, b in moves:
        sel = (t >= t0) & (t < t0 + dur)
        ang, rt = blend(t[sel] - t0, dur, a, b)
        angle[sel] = ang
        rate[sel] = rt
    # Slow wander (critically damped 2nd-order low-pass of white noise, ~0.25 Hz, 0.3 deg rms):
    # it keeps the straights crossing zero so the alignment detector fires.
    omega_n = 2.0 * np.pi * 0.25
    b_lp, a_lp = sps.bilinear([omega_n**2], [1.0, 2.0 * omega_n, omega_n**2], fs=fs_hz)
    raw = sps.lfilter(b_lp, a_lp, rng.standard_normal(n + 20000), axis=0)[20000:]
    wander = raw / np.std(raw) * 0.3 * DEG
    angle += wander
    rate += np.gradient(wander, 1.0 / fs_hz)
    return t, angle, rate


def make_truth(
    duration_s,
    rng,
    *,
    bias_sigma_radps=0.5 * DEG,
    bias_rate_sigma_radps2=1.9e-4 * DEG,
    bias_psd=(1.7e-4 * DEG) ** 2,
    scale_sigma=0.01,
    offset_sigma_rad=0.05 * DEG,
    harmonic_rad=0.1 * DEG,
    blend=_smooth_move,
):
    """Trajectory, the two gyros' biases (initial, drift rate, random walk), scale errors and
    the primary's offset and harmonic."""
    t, angle, rate = articulation_trajectory(duration_s, rng, blend=blend)
    dt = 1.0 / FS_TRUTH_HZ
    # Each gyro gets half the difference's PSD, so b1 - b2 has PSD bias_psd.
    steps = rng.standard_normal((t.size, 2)) * math.sqrt(bias_psd / 2.0 * dt)
    steps[0] = rng.standard_normal(2) * bias_sigma_radps
    biases = np.cumsum(steps, axis=0) + np.outer(t, rng.standard_normal(2) * bias_rate_sigma_radps2)
    k1, k2 = rng.standard_normal(2) * scale_sigma
    return Truth(
        t,
        angle,
        rate,
        biases[:, 0] - biases[:, 1],
        biases[:, 0],
        biases[:, 1],
        float(k1),
        float(k2),
        float(rng.standard_normal() * offset_sigma_rad),
        harmonic_rad,
        float(rng.uniform(0.0, 2.0 * np.pi)),
    )


@dataclass(frozen=True)
class Streams:
    angle_t_s: np.ndarray
    angle_rad: np.ndarray
    gyro_t_s: np.ndarray
    omega1_radps: np.ndarray
    omega2_radps: np.ndarray
    alignment_t_s: np.ndarray
    alignment_on_t_s: np.ndarray  # level reports of the switch (sensor layer, every 2 s)

    def batch(self):
        return {
            "angle_t_s": self.angle_t_s,
            "angle_rad": self.angle_rad,
            "gyro_t_s": self.gyro_t_s,
            "omega1_radps": self.omega1_radps,
            "omega2_radps": self.omega2_radps,
            "alignment_t_s": self.alignment_t_s,
            "alignment_on_t_s": self.alignment_on_t_s,
        }

    def replace_angle(self, t_s, angle_rad):
        return replace(self, angle_t_s=t_s, angle_rad=angle_rad)


def alignment_events(
    truth, *, half_rad=HALF_WINDOW_RAD, rearm_rad=0.45 * DEG, latency_s=0.005, min_gap_s=2.0
):
    """Edge-triggered detector: armed while |gamma| > rearm, fires when |gamma| drops below half
    (stamped at the interpolated crossing plus the latency), then waits for the re-arm."""
    g = np.abs(truth.angle_rad)
    events = []
    last = -np.inf
    above = np.flatnonzero(g > rearm_rad)
    i = above[0] if above.size else g.size
    while i < g.size:
        # armed at i; the next entry into the window
        inside = np.flatnonzero(g[i:] < half_rad)
        if inside.size == 0:
            break
        j = i + inside[0]
        frac = (g[j - 1] - half_rad) / (g[j - 1] - g[j])
        t_e = truth.t_s[j - 1] + frac / FS_TRUTH_HZ
        if t_e - last >= min_gap_s:
            events.append(t_e + latency_s)
            last = t_e
        again = np.flatnonzero(g[j:] > rearm_rad)
        if again.size == 0:
            break
        i = j + again[0]
    return np.array(events)


def make_streams(truth, rng, *, primary_noise_rad=0.05 * DEG, lsb_rad=0.022 * DEG):
    """Primary (100 Hz), gyros (200 Hz) and alignment events from the truth."""
    duration = truth.t_s[-1]
    t_a = np.arange(int(duration * 100.0) - 1) / 100.0
    gamma = np.interp(t_a - 0.002, truth.t_s, truth.angle_rad)
    reading = gamma + truth.primary_error(gamma)
    reading = reading + rng.standard_normal(t_a.size) * primary_noise_rad
    reading = np.round(reading / lsb_rad) * lsb_rad
    t_g = np.arange(int(duration * 200.0) - 1) / 200.0
    omega2 = YAW_PER_ARTICULATION * np.interp(t_g, truth.t_s, truth.angle_rad)
    omega1 = omega2 + np.interp(t_g, truth.t_s, truth.rate_radps)
    sigma_gyro = 0.014 * DEG * math.sqrt(100.0)
    w1 = (1.0 + truth.scale1) * omega1 + np.interp(t_g, truth.t_s, truth.bias1_radps)
    w2 = (1.0 + truth.scale2) * omega2 + np.interp(t_g, truth.t_s, truth.bias2_radps)
    w1 = w1 + rng.standard_normal(t_g.size) * sigma_gyro
    w2 = w2 + rng.standard_normal(t_g.size) * sigma_gyro
    _, on = measure_alignment_with_level(truth.angle_rad, truth.t_s, AlignmentDetectorParams())
    return Streams(t_a, reading, t_g, w1, w2, alignment_events(truth), on[on < duration])


def inject(streams, fault, t0_s, rng=None, **kw):
    """Primary-sensor fault from t0_s: dropout (missing|nan), stuck, jump, drift, noise."""
    t, z = streams.angle_t_s.copy(), streams.angle_rad.copy()
    end = t0_s + kw.get("duration_s", np.inf)
    sel = (t >= t0_s) & (t < end)
    if fault == "dropout":
        if kw.get("mode", "missing") == "missing":
            return streams.replace_angle(t[~sel], z[~sel])
        z[sel] = np.nan
    elif fault == "stuck":
        z[sel] = z[np.flatnonzero(t < t0_s)[-1]]
    elif fault == "jump":
        z[sel] += kw["offset_rad"]
    elif fault == "drift":
        z[sel] += kw["rate_radps"] * (t[sel] - t0_s)
        z[t >= end] += kw["rate_radps"] * (end - t0_s)
    elif fault == "noise":
        z[sel] += rng.standard_normal(np.count_nonzero(sel)) * kw["sigma_rad"]
    else:
        raise ValueError(fault)
    return streams.replace_angle(t, z)


def inject_gyro(streams, fault, unit, t0_s, rng=None, **kw):
    """Gyro fault on one unit ("front" = omega1, "rear" = omega2) from t0_s: stuck, noise,
    offset (rad/s) or dropout (NaN, as the monitor's invalid samples)."""
    name = "omega1_radps" if unit == "front" else "omega2_radps"
    w = getattr(streams, name).copy()
    t = streams.gyro_t_s
    sel = (t >= t0_s) & (t < t0_s + kw.get("duration_s", np.inf))
    if fault == "stuck":
        w[sel] = w[np.flatnonzero(t < t0_s)[-1]]
    elif fault == "noise":
        w[sel] += rng.standard_normal(np.count_nonzero(sel)) * kw["sigma_radps"]
    elif fault == "offset":
        w[sel] += kw["offset_radps"]
    elif fault == "dropout":
        w[sel] = np.nan
    else:
        raise ValueError(fault)
    return replace(streams, **{name: w})


def scenario(seed, duration_s):
    rng = np.random.default_rng(seed)
    truth = make_truth(duration_s, rng)
    return truth, make_streams(truth, rng), rng


def run(streams, params=None, backend="compiled"):
    fus = AngleFusion(params, backend=backend)
    out = FusionOutput.concatenate([fus.process(**streams.batch()), fus.flush()])
    return out, fus


def first_detection(out, t0_s):
    """(delay s, fault class) of the first DETECTED event at or after t0_s, or (None, None)."""
    sel = np.flatnonzero((out.event_kind == FaultEventKind.DETECTED) & (out.event_t_s >= t0_s))
    if sel.size == 0:
        return None, None
    return out.event_t_s[sel[0]] - t0_s, PrimaryFault(int(out.event_fault[sel[0]]))


def angle_error(out, truth):
    return out.angle_rad - truth.at(out.t_s)[:, 0]


def rows(out, mask):
    """The output rows selected by a boolean mask (fault events kept as they are)."""
    return FusionOutput(
        **{
            f: getattr(out, f)[mask] if not f.startswith("event_") else getattr(out, f)
            for f in out.__dataclass_fields__
        }
    )


def assert_outputs_equal(a, b, *, atol=0.0):
    """Field-by-field equality; floats to ``atol`` absolute (relative for large values)."""
    for f in a.__dataclass_fields__:
        va, vb = getattr(a, f), getattr(b, f)
        assert va.shape == vb.shape, f
        if va.dtype.kind == "f":
            np.testing.assert_array_equal(np.isnan(va), np.isnan(vb), err_msg=f)
            ok = ~np.isnan(va)
            scale = np.maximum(1.0, np.abs(va[ok]))
            assert np.all(np.abs(va[ok] - vb[ok]) <= atol * scale), f
        else:
            np.testing.assert_array_equal(va, vb, err_msg=f)


# ---------------------------------------------------------------------------------------------
# Vocabulary, parameters, validation


def test_enum_codes_match_the_compiled_constants():
    assert [int(s) for s in PrimaryStatus] == [
        slots._OK,
        slots._SUSPECT,
        slots._FAILED,
        slots._RECOVERING,
    ]
    assert [int(f) for f in PrimaryFault] == [
        slots._F_NONE,
        slots._F_DROPOUT,
        slots._F_STUCK,
        slots._F_JUMP,
        slots._F_DRIFT,
        slots._F_NOISE,
    ]
    assert (int(FaultEventKind.DETECTED), int(FaultEventKind.RECOVERED)) == (
        slots._LOG_DETECTED,
        slots._LOG_RECOVERED,
    )
    assert (int(Source.PRIMARY), int(Source.GYRO), int(Source.ALIGNMENT)) == (
        slots._SRC_PRIMARY,
        slots._SRC_GYRO,
        slots._SRC_ALIGNMENT,
    )
    assert [int(k) for k in FaultEventKind] == [
        slots._LOG_DETECTED,
        slots._LOG_RECOVERED,
        slots._LOG_REVOKED,
        slots._LOG_GYRO_DETECTED,
        slots._LOG_GYRO_RECOVERED,
    ]
    assert [int(g) for g in GyroStatus] == [slots._G_OK, slots._G_FAILED, slots._G_RECOVERING]
    assert [int(g) for g in GyroFault] == [
        slots._GF_NONE,
        slots._GF_DROPOUT,
        slots._GF_STUCK,
        slots._GF_BIAS,
        slots._GF_NOISE,
    ]
    assert (int(GyroUnit.FRONT), int(GyroUnit.REAR)) == (slots._GU_FRONT, slots._GU_REAR)


def test_gyro_fault_params_are_validated():
    with pytest.raises(ParameterError, match="stuck_samples"):
        GyroFaultParams(stuck_samples=1)
    with pytest.raises(ParameterError, match="noise_ratio"):
        GyroFaultParams(noise_ratio=1.0)
    with pytest.raises(ParameterError, match="noise_recovery_ratio"):
        GyroFaultParams(noise_ratio=3.0, noise_recovery_ratio=4.0)
    with pytest.raises(ParameterError, match="gyro_faults"):
        AngleFusionParams(gyro_faults=PrimaryFaultParams())


def test_synthetic_gyro_faults_are_isolated_and_the_primary_stays_trusted():
    # Model-matched synthetic drive (harder manoeuvres than the bus's): a gyro that freezes or
    # gets noisy is excluded at once and isolated to its unit; the primary is never failed and
    # carries the angle alone (primary-only accuracy).
    for seed, (fault, unit, kw, cls, delay_max_s) in enumerate(
        [
            ("stuck", "front", {}, GyroFault.STUCK, 0.21),  # 40 samples at 200 Hz
            ("stuck", "rear", {}, GyroFault.STUCK, 0.21),
            ("noise", "rear", {"sigma_radps": 1.0 * DEG}, GyroFault.NOISE, 0.2),
            ("dropout", "front", {}, GyroFault.DROPOUT, 0.055),  # gyro_timeout_s
        ]
    ):
        truth, streams, rng = scenario(400 + seed, 90.0)
        t0 = 50.0
        out, fus = run(inject_gyro(streams, fault, unit, t0, rng, duration_s=20.0, **kw))
        assert not np.any(out.event_kind == FaultEventKind.DETECTED), fault
        sel = np.flatnonzero(out.event_kind == FaultEventKind.GYRO_DETECTED)
        assert sel.size and out.event_fault[sel[0]] == cls, fault
        assert 0.0 < out.event_t_s[sel[0]] - t0 <= delay_max_s, fault
        failed = out.gyro_status == GyroStatus.FAILED
        assert np.all(out.sources[failed] & Source.GYRO == 0)
        if fault != "dropout":
            expected = GyroUnit.FRONT if unit == "front" else GyroUnit.REAR
            assert np.all(out.gyro_unit[failed] == expected), fault
        err = angle_error(out, truth)[(out.t_s > t0) & (out.t_s < t0 + 20.0)]
        assert np.sqrt(np.mean(err**2)) < 0.2 * DEG, fault
        # back to OK after the fault ends plus the dwell
        assert out.gyro_status[-1] == GyroStatus.OK, fault


def test_default_noise_model_is_the_datasheet_arithmetic():
    prm = AngleFusionParams()
    # Section 3.1: sigma_p^2 = noise^2 + q^2/12; sigma_g = sqrt(2) N sqrt(B).
    assert rad_to_deg(prm.primary_sigma_rad) == pytest.approx(math.sqrt(0.05**2 + 0.022**2 / 12))
    assert rad_to_deg(prm.gyro_diff_sigma_radps) == pytest.approx(0.198, abs=5e-4)
    # Primary's slow error: 0.05 deg offset (+) a 0.1 deg harmonic (rms 0.1/sqrt(2)).
    assert rad_to_deg(prm.primary_offset_sigma_rad) == pytest.approx(math.hypot(0.05, 0.0707), 1e-3)
    # Edge-triggered switch of a 0.7 deg window: the angle at an event is +-0.35 deg.
    assert rad_to_deg(prm.alignment_half_window_rad) == pytest.approx(0.35)
    # In-run bias of two gyros (3 deg/h, 100 s Gauss-Markov): sqrt(2 * 2 sigma^2 / tau).
    gm = math.sqrt(2.0 * 2.0 * (3.0 / 3600.0) ** 2 / 100.0)
    assert rad_to_deg(math.sqrt(prm.bias_psd_rad2_s3)) == pytest.approx(gm, rel=0.03)
    assert prm.initial_covariance().shape == (fusion.N_X, fusion.N_X)
    # Gates of section 3.4 / 3.5.
    assert prm.faults.gate_nis == pytest.approx(10.83, abs=5e-3)
    assert prm.as_vector().shape == (slots._P_SIZE,)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"primary_sigma_rad": 0.0},
        {"output_period_s": -0.01},
        {"primary_latency_s": -0.001},
        {"jerk_psd_rad2_s5": float("nan")},
        {"primary_offset_length_rad": 0.0},
        {"scale_psd_per_s": -1.0},
        {"faults": "strict"},
    ],
)
def test_bad_fusion_params_raise(kwargs):
    with pytest.raises(ParameterError):
        AngleFusionParams(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gate_probability": 1.0},
        {"reject_count": 11},
        {"reject_window": 0},
        {"dropout_timeout_s": 0.0},
        {"cusum_drift": -0.1},
        {"nis_window": 2.5},
        {"alignment_relock_count": 0},
    ],
)
def test_bad_fault_params_raise(kwargs):
    with pytest.raises(ParameterError):
        PrimaryFaultParams(**kwargs)


def test_bad_batches_raise_clear_errors():
    fus = AngleFusion()
    with pytest.raises(DataError, match="unknown keys"):
        batch_events({"angle_deg": [1.0]})
    with pytest.raises(DataError, match="angle_rad"):
        fus.process(angle_t_s=[0.0])
    with pytest.raises(DimensionError, match="one length"):
        fus.process(angle_t_s=[0.0, 0.01], angle_rad=[0.0])
    with pytest.raises(DataError, match="non-decreasing"):
        fus.process(angle_t_s=[0.01, 0.0], angle_rad=[0.0, 0.0])
    with pytest.raises(DataError, match="lacks"):
        fus.process(gyro_t_s=[0.0], omega1_radps=[0.0])
    with pytest.raises(DimensionError, match="1-D"):
        fus.process(alignment_t_s=[[0.0]])
    with pytest.raises(DataError, match="finite"):
        fus.process(t_end_s=float("inf"))
    with pytest.raises(ParameterError, match="backend"):
        AngleFusion(backend="scalar")


def test_fault_event_records():
    recs = fault_events_as_records([1.5, 9.0], [1, 2], [3, 3])
    assert recs == [
        {"t_s": 1.5, "kind": FaultEventKind.DETECTED, "fault": PrimaryFault.JUMP},
        {"t_s": 9.0, "kind": FaultEventKind.RECOVERED, "fault": PrimaryFault.JUMP},
    ]
    with pytest.raises(DimensionError):
        fault_events_as_records([1.0], [1, 2], [3])


# ---------------------------------------------------------------------------------------------
# Analytic and structural checks of the filter


def _ramp_streams(duration_s, rate_radps, bias_radps, *, latency_s=0.002, primary=True):
    t_a = np.arange(int(duration_s * 100)) / 100.0
    t_g = np.arange(int(duration_s * 200)) / 200.0
    batch = {
        "gyro_t_s": t_g,
        "omega1_radps": np.full(t_g.size, rate_radps + bias_radps),
        "omega2_radps": np.zeros(t_g.size),
    }
    if primary:
        batch.update(angle_t_s=t_a, angle_rad=rate_radps * (t_a - latency_s))
    return batch


def test_noise_free_ramp_is_tracked_exactly_with_latency_in_h():
    # gamma = r t, readings 2 ms late, gyro difference = r + b: the state converges to truth.
    rate, bias = 5.0 * DEG, 0.4 * DEG
    fus = AngleFusion()
    out = FusionOutput.concatenate([fus.process(**_ramp_streams(60.0, rate, bias)), fus.flush()])
    last = -1
    assert out.angle_rad[last] == pytest.approx(rate * out.t_s[last], abs=1e-6)
    assert out.rate_radps[last] == pytest.approx(rate, abs=1e-6)
    # At a constant yaw rate b and k1 * omega1 are one constant: only their sum is determined.
    x = out.state[last]
    gyro_error = x[fusion.X_BIAS] + x[fusion.X_SCALE_FRONT] * (rate + bias)
    assert gyro_error == pytest.approx(bias, abs=1e-6)
    # Ignoring the latency leaves the angle late by r * tau (10 mdeg here).
    fus0 = AngleFusion(AngleFusionParams(primary_latency_s=0.0))
    out0 = FusionOutput.concatenate([fus0.process(**_ramp_streams(60.0, rate, bias)), fus0.flush()])
    assert out0.angle_rad[last] - rate * out0.t_s[last] == pytest.approx(-rate * 0.002, rel=1e-3)


def _observability_rank(rows, dt_s, n_steps):
    """Rank of the stacked H_k F^k (rows: callables k -> list of H rows), numerically."""
    f_mat = reference._transition(dt_s, 1.0)
    blocks, phi = [], np.eye(fusion.N_X)
    for k in range(n_steps):
        for row in rows(k):
            blocks.append(np.asarray(row) @ phi)
        phi = f_mat @ phi
    o = np.array(blocks)
    sv = np.linalg.svd(o / np.linalg.norm(o, axis=1, keepdims=True), compute_uv=False)
    return int(np.sum(sv > 1e-9 * sv[0]))


def test_observability_ranks_of_section_3_2():
    # The note's rank of [H; HF; HF^2...] for the eight states, with the measurement rows of the
    # module docstring and yaw rates that vary (a turn), at the 5 ms gyro step. The joint is at
    # rest for c's correlation (phi = 1), the case where c is least observable.
    n, dt = 400, 0.005
    tau_p, tau_a = 0.002, 0.005

    def w(k):  # front and rear yaw rates, rad/s (they differ: the joint moves)
        return 0.1 * math.sin(0.02 * k) + 0.03, 0.1 * math.sin(0.02 * k - 0.3) - 0.02

    def gyro(k):
        w1, w2 = w(k)
        return [[0, 1, 0, 1, 0, w1, -w2, 0]]

    def primary(k):
        return [[1, -tau_p, tau_p**2 / 2, 0, 0, 0, 0, 1]] if k % 2 == 0 else []

    def alignment(k):
        return [[1, -tau_a, tau_a**2 / 2, 0, 0, 0, 0, 0]] if k in (50, 200, 350) else []

    def combine(*parts):
        return lambda k: [r for part in parts for r in part(k)]

    # Primary + gyro: everything but the split of gamma and c (the primary sees gamma + c).
    assert _observability_rank(combine(primary, gyro), dt, n) == 7
    # ... the alignment events separate them: full rank.
    assert _observability_rank(combine(primary, gyro, alignment), dt, n) == 8
    # Gyro alone (rank 1 in the note's three-state model): gamma_dot + b, gamma_ddot + b_dot
    # and, because the yaw rates vary, the two scale errors.
    assert _observability_rank(gyro, dt, n) == 4
    # Primary alone: gamma + c, its rate and acceleration; nothing of the gyro errors.
    assert _observability_rank(primary, dt, n) == 3
    # Gyro + three alignment events: gamma and its derivatives come back, so does the split of
    # the rate from the bias; c stays unseen without the primary.
    assert _observability_rank(combine(gyro, alignment), dt, n) == 7


def test_filter_covariances_follow_the_observability():
    # The filter's sigmas on a turn with noise-free sensors: what rank 7/8 means in practice.
    t_g = np.arange(12000) / 200.0
    t_a = t_g[::2]
    gamma = 10.0 * DEG * np.sin(2.0 * np.pi * t_g / 20.0)
    rate = 10.0 * DEG * 2.0 * np.pi / 20.0 * np.cos(2.0 * np.pi * t_g / 20.0)
    omega2 = 0.4 * gamma + 3.0 * DEG * np.sin(2.0 * np.pi * t_g / 37.0)
    batch = {
        "gyro_t_s": t_g,
        "omega1_radps": omega2 + rate + 0.3 * DEG,
        "omega2_radps": omega2,
        "angle_t_s": t_a,
        "angle_rad": 10.0 * DEG * np.sin(2.0 * np.pi * (t_a - 0.002) / 20.0),
    }
    prm = AngleFusionParams()
    prior = np.sqrt(np.diag(prm.initial_covariance()))
    fus = AngleFusion()
    out = FusionOutput.concatenate([fus.process(**batch), fus.flush()])
    sd = np.sqrt(np.diag(out.covariance[-1]))
    # Without alignment events the angle cannot be told from the primary's error c: sigma_gamma
    # stays at c's prior, while gamma + c (what the primary sees) is known to a few mdeg.
    h = np.zeros(fusion.N_X)
    h[[fusion.X_ANGLE, fusion.X_OFFSET]] = 1.0
    assert sd[fusion.X_ANGLE] > 0.7 * prior[fusion.X_OFFSET]
    assert math.sqrt(h @ out.covariance[-1] @ h) < 0.02 * DEG
    for i in (fusion.X_BIAS, fusion.X_SCALE_FRONT, fusion.X_SCALE_REAR):
        assert sd[i] < 0.3 * prior[i], fusion.STATE_NAMES[i]
    # The zero crossings of the angle fire the detector: then gamma and c separate.
    events = np.arange(10.0, 60.0, 10.0) + 0.005
    t_edge = events - 0.005
    assert np.allclose(np.abs(np.sin(2.0 * np.pi * t_edge / 20.0)), 0.0)
    fus = AngleFusion(AngleFusionParams(alignment_half_window_rad=0.0))  # trips at gamma = 0
    batch2 = {**batch, "alignment_t_s": events}
    out2 = FusionOutput.concatenate([fus.process(**batch2), fus.flush()])
    k = np.searchsorted(out2.t_s, events[-1])  # just after the last event
    sd2 = np.sqrt(np.diag(out2.covariance[k]))
    sd1 = np.sqrt(np.diag(out.covariance[k]))
    assert sd2[fusion.X_ANGLE] < 0.5 * sd1[fusion.X_ANGLE]
    assert sd2[fusion.X_OFFSET] < 0.5 * sd1[fusion.X_OFFSET]


@settings(max_examples=30, deadline=None)
@given(
    dts=st.lists(st.floats(0.0, 0.2), min_size=1, max_size=30),
    kinds=st.lists(st.integers(0, 2), min_size=30, max_size=30),
    zs=st.lists(st.floats(-1.0, 1.0), min_size=30, max_size=30),
)
def test_covariance_stays_symmetric_positive_definite(dts, kinds, zs):
    p = AngleFusionParams().as_vector()
    x = np.zeros(fusion.N_X)
    x[fusion.X_RATE] = 0.1  # travel for c's Gauss-Markov step
    P = AngleFusionParams().initial_covariance() * 0.01
    for dt, kind, z in zip(dts, kinds, zs, strict=False):
        kernel._kf_predict(x, P, dt, p)
        h = np.zeros(fusion.N_X)
        if kind == 0:
            h[[fusion.X_RATE, fusion.X_BIAS, fusion.X_SCALE_FRONT, fusion.X_SCALE_REAR]] = [
                1.0,
                1.0,
                z,
                -0.5 * z,
            ]
            r = p[slots._P_R_GYRO]
        elif kind == 1:
            h[[fusion.X_ANGLE, fusion.X_RATE]] = [1.0, -0.005]
            r = p[slots._P_R_ALIGN]
        else:
            h[[fusion.X_ANGLE, fusion.X_RATE, fusion.X_OFFSET]] = [1.0, -0.002, 1.0]
            r = p[slots._P_R_PRIMARY]
        y, s = kernel._kf_innovation(x, P, h, r, z)
        assert s >= r
        assert s == pytest.approx(h @ P @ h + r, rel=1e-12)
        trace_before = np.trace(P)
        kernel._kf_update(x, P, h, r, z)
        assert np.trace(P) <= trace_before * (1 + 1e-12)  # a measurement never adds uncertainty
        np.testing.assert_array_equal(P, P.T)  # kept exactly symmetric
        assert np.all(np.linalg.eigvalsh(P) > 0.0)


def test_predict_equals_filterpy_matrices():
    # The in-place row/column form of F P F^T + Q against the explicit matrices of the
    # filterpy reference (F, and Q from filterpy's continuous white-noise blocks).
    rng = np.random.default_rng(0)
    p = AngleFusionParams().as_vector()
    a = rng.standard_normal((fusion.N_X, fusion.N_X)) * 1e-2
    P = a @ a.T + 1e-6 * np.eye(fusion.N_X)
    x = rng.standard_normal(fusion.N_X) * 0.1
    for dt in (0.0, 0.005, 0.37):
        phi = math.exp(-(abs(x[fusion.X_RATE]) * dt) / p[slots._P_OFFSET_LENGTH])
        f_mat, q_mat = reference._transition(dt, phi), reference._process_noise(dt, phi, p)
        x1, P1 = x.copy(), P.copy()
        kernel._kf_predict(x1, P1, dt, p)
        np.testing.assert_allclose(x1, f_mat @ x, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(P1, f_mat @ P @ f_mat.T + q_mat, rtol=1e-12, atol=1e-18)


def test_single_outlier_never_enters_and_is_counted():
    truth, streams, rng = scenario(3, 40.0)
    z = streams.angle_rad.copy()
    i = np.searchsorted(streams.angle_t_s, 20.0)
    z[i] += 10.0 * DEG
    out, fus = run(streams.replace_angle(streams.angle_t_s, z))
    clean, clean_fus = run(streams)
    assert out.event_t_s.size == 0  # one sample is not a fault
    assert fus.counters["primary_rejected"] == clean_fus.counters["primary_rejected"] + 1
    # Identical to the clean run before the outlier; afterwards only the one missing update
    # of a healthy sample differs (a few millidegrees), never the 10 deg.
    before = out.t_s < streams.angle_t_s[i]
    assert_outputs_equal(rows(out, before), rows(clean, before))
    assert np.max(np.abs(out.angle_rad - clean.angle_rad)) < 0.01 * DEG


def _gyro_only(t_g, rate_radps, **events):
    return {
        "gyro_t_s": t_g,
        "omega1_radps": np.full(t_g.size, rate_radps),
        "omega2_radps": np.zeros(t_g.size),
        **events,
    }


def test_alignment_event_reanchors_the_gyro_only_estimate():
    # Joint held straight, no primary: the side the detector was entered from is unknown (rate
    # and angle within 3 sigma of zero), so the event is the two-point ambiguity +-w/2.
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    fus = AngleFusion(params)
    t_g = np.arange(6000) / 200.0
    batch = _gyro_only(t_g, 0.0, alignment_t_s=np.array([20.0]))
    out = FusionOutput.concatenate([fus.process(**batch), fus.process(t_end_s=30.0)])
    before = out.angle_sigma_rad[np.searchsorted(out.t_s, 19.99)]
    k = np.searchsorted(out.t_s, 20.0)  # the tick at 20.0 s follows the event: a posterior
    r = params.alignment_sigma_rad**2 + params.alignment_half_window_rad**2
    assert before > 3 * math.sqrt(r)
    # Scalar update: the posterior variance of H x is (H P- H^T) R / (H P- H^T + R), below R
    # and above 0.9 R when H P- H^T > 9 R.
    h = np.zeros(fusion.N_X)
    h[[fusion.X_ANGLE, fusion.X_RATE, fusion.X_ACCEL]] = [1.0, -0.005, 0.005**2 / 2]
    var_post = h @ out.covariance[k] @ h
    assert 0.9 * r < var_post < r
    assert abs(out.angle_rad[k]) < 3 * math.sqrt(r)
    assert out.angle_sigma_rad[k + 1] < before / 3
    assert out.sources[np.searchsorted(out.t_s, 20.0)] & Source.ALIGNMENT
    assert out.time_since_alignment_s[-1] == pytest.approx(10.0, abs=0.011)


def test_alignment_event_uses_the_window_edge_the_joint_comes_from():
    # The joint swings through zero at -5 deg/s; the edge-triggered switch fires at +0.35 deg
    # (coming from the positive side). With the rate's sign known from the gyros (beyond the
    # 1 deg/s bias prior they cannot separate from it) the filter takes the event as
    # gamma = +w/2 with the small trip-angle sigma, not as 0 +- w/sqrt(12).
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    rate = -5.0 * DEG
    t_g = np.arange(4000) / 200.0
    half = params.alignment_half_window_rad
    t_edge = 10.0 + half / -rate  # the truth below crosses +w/2 at t_edge

    def gamma_at(t):
        return rate * (t - 10.0) + 2 * half

    event = t_edge + params.alignment_latency_s
    fus = AngleFusion(params)
    out = FusionOutput.concatenate(
        [
            fus.process(**_gyro_only(t_g, rate, alignment_t_s=np.array([event]))),
            fus.process(t_end_s=20.0),
        ]
    )
    k = np.searchsorted(out.t_s, event)  # first tick after the event
    err = out.angle_rad[k] - gamma_at(out.t_s[k])
    assert abs(err) < 3 * params.alignment_sigma_rad
    assert out.angle_sigma_rad[k] < 1.5 * params.alignment_sigma_rad
    # The same event read as "aligned" (window 0) is off by the half window.
    fus0 = AngleFusion(
        AngleFusionParams(
            alignment_half_window_rad=0.0, faults=PrimaryFaultParams(dropout_timeout_s=1e6)
        )
    )
    out0 = FusionOutput.concatenate(
        [
            fus0.process(**_gyro_only(t_g, rate, alignment_t_s=np.array([event]))),
            fus0.process(t_end_s=20.0),
        ]
    )
    err0 = out0.angle_rad[k] - gamma_at(out0.t_s[k])
    assert err0 == pytest.approx(-half, abs=3 * params.alignment_sigma_rad)


def _level_report_posterior(m_rad, sd_rad, params):
    """(mode, posterior mean, posterior sd, counters) of one level report on a prior whose
    angle is N(m, sd^2), with the rate and acceleration known exactly and a coupled bias."""
    fus = AngleFusion(params)
    sf, si = fus._sf, fus._si
    cov = np.diag([sd_rad**2, 0.0, 0.0, (0.01 * DEG) ** 2, 1e-12, 1e-4, 1e-4, 1e-6])
    cov[fusion.X_ANGLE, fusion.X_BIAS] = cov[fusion.X_BIAS, fusion.X_ANGLE] = (
        0.5 * sd_rad * 0.01 * DEG
    )
    sf[slots._S_X : slots._S_X + fusion.N_X] = 0.0
    sf[slots._S_X + fusion.X_ANGLE] = m_rad
    sf[slots._S_P : slots._S_P + fusion.N_X**2] = cov.ravel()
    log_f, log_i, cursor = np.empty(4), np.empty((4, 2), dtype=np.int64), np.zeros(2, np.int64)
    mode, z_eq, r_eq = kernel._alignment_on_terms(
        0.0, fus._p, sf, si, fus._ring_rej, log_f, log_i, cursor
    )
    assert cursor[1] == 0  # no primary reading: no arbitration, no event
    if mode != 1:
        return mode, m_rad, sd_rad, cov, None
    x = sf[slots._S_X : slots._S_X + fusion.N_X].copy()
    P = cov.copy()
    h = np.zeros(fusion.N_X)
    tau = params.alignment_latency_s
    h[[fusion.X_ANGLE, fusion.X_RATE, fusion.X_ACCEL]] = [1.0, -tau, 0.5 * tau * tau]
    kernel._kf_update(x, P, h, r_eq, z_eq)
    return mode, x[fusion.X_ANGLE], math.sqrt(P[0, 0]), cov, (x, P)


@settings(max_examples=40, deadline=None)
@given(m_deg=st.floats(-0.8, 0.8), sd_deg=st.floats(0.05, 1.0), bound_deg=st.floats(0.2, 0.6))
def test_level_report_is_the_truncated_normal_update(m_deg, sd_deg, bound_deg):
    # Independent derivation: scipy's truncated normal on [-a, a]. Without the floor the
    # posterior angle has exactly its mean and variance (density truncation); the update of
    # the other states is the Gaussian regression on the angle (the coupled bias moves by
    # P_ab / P_aa times the angle's shift).
    params = AngleFusionParams(
        alignment_on_bound_rad=bound_deg * DEG,
        alignment_on_sigma_floor_rad=0.0,
        alignment_latency_s=0.0,
    )
    m, sd, a = m_deg * DEG, sd_deg * DEG, bound_deg * DEG
    ref = stats.truncnorm((-a - m) / sd, (a - m) / sd, loc=m, scale=sd)
    mode, mean, sd_post, cov, xp = _level_report_posterior(m, sd, params)
    mass = stats.norm.cdf((a - m) / sd) - stats.norm.cdf((-a - m) / sd)
    if mass < params.alignment_on_min_mass:
        assert mode == 0
        return
    if mode == 2:  # no effect: the truncation changes the variance by < 1e-9 relative
        assert ref.var() >= sd**2 * (1 - 1e-8)
        return
    assert mean == pytest.approx(ref.mean(), abs=1e-9 * DEG + 1e-7 * abs(ref.mean()))
    assert sd_post**2 == pytest.approx(ref.var(), rel=1e-6)
    x, P = xp
    gain = cov[fusion.X_BIAS, fusion.X_ANGLE] / cov[0, 0]
    assert x[fusion.X_BIAS] == pytest.approx(gain * (mean - m), rel=1e-6, abs=1e-15)
    np.testing.assert_allclose(P, P.T, rtol=0, atol=0)


def test_level_report_variance_floor_and_gate():
    params = AngleFusionParams()  # a = 0.5 deg, floor 0.15 deg, min mass 1e-3
    floor = params.alignment_on_sigma_floor_rad
    # A wide prior near the edge is pulled inside and narrowed, but not below the floor.
    mode, mean, sd, _, _ = _level_report_posterior(-0.45 * DEG, 0.4 * DEG, params)
    assert mode == 1 and -0.2 * DEG < mean < 0.0 and sd == pytest.approx(max(floor, sd))
    mode, mean, sd, _, _ = _level_report_posterior(-0.6 * DEG, 0.2 * DEG, params)
    assert mode == 1 and sd == pytest.approx(floor, rel=1e-9)  # truncation would go below
    # A prior already narrower than the floor is left alone, wherever it is.
    assert _level_report_posterior(0.45 * DEG, 0.14 * DEG, params)[0] == 2
    # A report the estimate cannot explain (mass inside +-a below 1e-3) is rejected.
    mode = _level_report_posterior(2.0 * DEG, 0.3 * DEG, params)[0]
    assert mode == 0
    # Repeating the report on the posterior of a still joint cannot shrink sigma below the
    # floor (the Gaussian re-approximation alone would, report after report).
    fus = AngleFusion(params)
    t_g = np.arange(0, 40_000) / 200.0
    batch = _gyro_only(t_g, 0.0, alignment_on_t_s=np.arange(1, 100) * 2.0)
    out = fus.process(**batch, t_end_s=float(t_g[-1]))
    assert fus.counters["alignment_on_applied"] > 0
    assert np.all(out.angle_sigma_rad[out.t_s > 10.0] >= floor * (1 - 1e-9))
    assert np.max(np.abs(out.angle_rad[out.t_s > 10.0])) < params.alignment_on_bound_rad
    without = AngleFusion(params).process(
        **{**batch, "alignment_on_t_s": np.empty(0)}, t_end_s=float(t_g[-1])
    )
    assert without.angle_sigma_rad[-1] > 10.0 * out.angle_sigma_rad[-1]


def test_alignment_events_closer_than_the_minimum_interval_are_ignored():
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    t_g = np.arange(2000) / 200.0
    events = np.array([2.0, 2.5, 3.2, 6.0])  # 2.5 s is < 1 s after the event at 2.0 s
    fus = AngleFusion(params)
    fus.process(
        gyro_t_s=t_g,
        omega1_radps=np.zeros(t_g.size),
        omega2_radps=np.zeros(t_g.size),
        alignment_t_s=events,
        t_end_s=10.0,
    )
    assert fus.counters["alignment_events"] == 3
    assert fus.counters["alignment_ignored"] == 1


def test_spurious_alignment_event_is_rejected_without_blaming_the_primary():
    truth, streams, rng = scenario(4, 40.0)
    t_turn = streams.angle_t_s[np.argmax(np.abs(streams.angle_rad))]
    assert abs(np.interp(t_turn, truth.t_s, truth.angle_rad)) > 5 * DEG
    bad = replace(streams, alignment_t_s=np.sort(np.append(streams.alignment_t_s, t_turn)))
    out, fus = run(bad)
    assert out.event_t_s.size == 0
    assert fus.counters["alignment_rejected"] == 1


def test_constant_primary_offset_is_caught_by_the_alignment_check():
    # An offset present from the start is invisible to innovation tests; the first alignment
    # event convicts the primary (section 3.3 arbitration), not the gyro.
    truth, streams, rng = scenario(5, 60.0)
    offset = 1.5 * DEG
    out, fus = run(streams.replace_angle(streams.angle_t_s, streams.angle_rad + offset))
    delay, fault = first_detection(out, 0.0)
    assert fault is PrimaryFault.DRIFT
    assert out.event_t_s[0] == pytest.approx(streams.alignment_t_s[0])
    diag = fus.diagnostics
    assert diag["status"] == PrimaryStatus.FAILED and diag["fault"] == PrimaryFault.DRIFT
    assert diag["last_fault_t_s"] == pytest.approx(streams.alignment_t_s[0])
    # Later checks still see the offset (reading minus zero), within the +-0.35 deg window.
    assert abs(diag["last_alignment_residual_rad"] - offset) < 0.4 * DEG
    # After it the fused angle follows gyro + alignment events and comes back to the truth.
    err = angle_error(out, truth)
    later = out.t_s > streams.alignment_t_s[0] + 5.0
    assert np.max(np.abs(err[later])) < 0.5 * DEG


# ---------------------------------------------------------------------------------------------
# Accuracy and consistency on simulated truth


@pytest.mark.slow  # statistics over long simulated runs
def test_healthy_primary_accuracy_and_no_false_alarm_over_1000_s():
    truth, streams, rng = scenario(11, 1000.0)
    out, fus = run(streams)
    assert out.t_s[-1] > 995.0
    assert out.event_t_s.size == 0, fault_events_as_records(
        out.event_t_s, out.event_kind, out.event_fault
    )
    assert np.all(out.status != PrimaryStatus.FAILED)
    err = angle_error(out, truth)[out.t_s > 1.0]
    assert np.sqrt(np.mean(err**2)) < 0.2 * DEG
    # What it actually achieves (0.036 deg, against the primary's 0.09 deg rms of offset and
    # harmonic): the alignment events calibrate the primary's slowly varying error.
    assert np.sqrt(np.mean(err**2)) < 0.06 * DEG
    # Gate: 1e-3 of healthy samples fall outside chi2_1(0.999); binomial 5-sigma band.
    n = fus.counters["primary_samples"]
    rejected = fus.counters["primary_rejected"]
    assert abs(rejected - 1e-3 * n) < 5 * math.sqrt(1e-3 * n) + 0.5e-3 * n
    assert np.all(out.sources[out.t_s > 1.0] & (Source.PRIMARY | Source.GYRO))


_NEES_STATES = [fusion.X_ANGLE, fusion.X_RATE, fusion.X_BIAS]


def _nees_runs(params, n_runs=20, duration_s=100.0, burn_in_s=20.0):
    """NEES of [gamma, gamma_dot, b] per run and epoch, the rate's normalised squared error
    per run and epoch, and the primary's NIS samples."""
    nees, rate_nees, nis = [], [], []
    for seed in range(n_runs):
        truth, streams, rng = scenario(500 + seed, duration_s)
        out, fus = run(streams, params)
        assert fus.counters["faults_detected"] == 0
        sel = out.t_s >= burn_in_s
        e = np.column_stack([out.angle_rad, out.rate_radps, out.bias_radps])[sel]
        e = e - truth.at(out.t_s[sel])
        cov = out.covariance[sel][:, _NEES_STATES][:, :, _NEES_STATES]
        nees.append(np.einsum("ni,nij,nj->n", e, np.linalg.inv(cov), e))
        rate_nees.append(e[:, 1] ** 2 / cov[:, 1, 1])
        nis.append(out.nis[sel][np.isfinite(out.nis[sel])])
    return np.array(nees), np.array(rate_nees), np.concatenate(nis)


@pytest.mark.slow  # statistics over long simulated runs
def test_nees_and_nis_consistency_with_the_tuned_q():
    # Section 3.6: with N runs, N * ANEES ~ chi2(3 N) at each epoch; N = 20 gives [2.02, 4.16].
    n_runs = 20
    nees, rate_nees, nis = _nees_runs(AngleFusionParams(), n_runs)
    lo, hi = stats.chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    anees = nees.mean(axis=0)
    assert lo < anees.mean() < hi  # measured 3.18
    # The synthetic manoeuvres are harder than the simulated bus's: some epochs in the turns
    # are above the band, few below; the rate alone is about 2x optimistic here (0.8 on the
    # simulated streams, test_fusion_simulated.py), the angle and bias conservative.
    assert np.mean(anees > hi) < 0.15  # measured 0.09
    assert np.mean((anees >= lo) & (anees <= hi)) > 0.8  # measured 0.89
    assert 0.5 < rate_nees.mean() < 3.0  # measured 1.98
    # NIS of the primary: innovations of a consistent filter have mean 1. The primary's slowly
    # varying error c is modelled a little conservatively (a Gauss-Markov process in travel for
    # what is a smooth harmonic), which lowers the mean by about 1 %.
    assert abs(nis.mean() - 1.0) < 0.02  # measured 0.990 over 1.6e5 samples


@pytest.mark.slow  # statistics over long simulated runs
def test_nees_exposes_a_too_small_q_that_nis_does_not():
    # The note's lesson (section 3.6), here on the optimistic side: a jerk PSD 11x too small
    # for these manoeuvres leaves the primary's mean NIS at 1 (S is dominated by R) while the
    # ANEES is far above its band.
    n_runs = 20
    nees, rate_nees, nis = _nees_runs(AngleFusionParams(jerk_psd_rad2_s5=(6.0 * DEG) ** 2), n_runs)
    _, hi = stats.chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    assert nees.mean() > 1.5 * hi  # measured 7.6
    assert rate_nees.mean() > 4.0  # measured 5.4
    assert abs(nis.mean() - 1.0) < 0.02  # measured 0.994


# ---------------------------------------------------------------------------------------------
# Fault detection, classification, fallback and recovery


FAULT_CASES = [
    # (fault, kwargs, expected class, delay target s)
    ("dropout", {"mode": "missing"}, PrimaryFault.DROPOUT, 0.05),
    ("dropout", {"mode": "nan"}, PrimaryFault.DROPOUT, 0.05),
    ("jump", {"offset_rad": 2.0 * DEG}, PrimaryFault.JUMP, 0.1),
    ("jump", {"offset_rad": -0.5 * DEG}, PrimaryFault.JUMP, 0.1),
    ("noise", {"sigma_rad": 3.0 * DEG, "duration_s": 3.0}, PrimaryFault.NOISE, 0.15),
    ("noise", {"sigma_rad": 1.0 * DEG, "duration_s": 3.0}, PrimaryFault.NOISE, 0.15),
    ("drift", {"rate_radps": 0.1 * DEG}, PrimaryFault.DRIFT, 5.0),
    ("drift", {"rate_radps": -0.1 * DEG}, PrimaryFault.DRIFT, 5.0),
]


@pytest.mark.parametrize(("fault", "kwargs", "expected", "target_s"), FAULT_CASES)
def test_fault_detected_classified_within_target(fault, kwargs, expected, target_s):
    for seed in range(3):
        truth, streams, rng = scenario(200 + seed, 100.0)
        t0 = 60.0 + 3.7 * seed  # different phases of the drive
        out, fus = run(inject(streams, fault, t0, rng, **kwargs))
        assert np.all(out.event_t_s >= t0)  # nothing before the fault
        delay, cls = first_detection(out, t0)
        assert cls is expected, (seed, cls)
        assert 0.0 <= delay <= target_s, (seed, delay)
        failed = out.t_s > t0 + delay
        assert np.all(out.sources[failed & (out.t_s < t0 + 8.0)] & Source.PRIMARY == 0)


def test_stuck_sensor_while_the_joint_moves_is_classified_stuck():
    for seed in range(3):
        truth, streams, rng = scenario(200 + seed, 100.0)
        # Start the freeze while the joint moves at > 2 deg/s.
        moving = (truth.t_s > 50.0) & (np.abs(truth.rate_radps) > 2.0 * DEG)
        t0 = truth.t_s[np.flatnonzero(moving)[0]]
        out, fus = run(inject(streams, "stuck", t0, duration_s=20.0))
        delay, cls = first_detection(out, t0)
        assert cls is PrimaryFault.STUCK, seed
        assert delay < 1.0  # measured 0.10-0.13 s; the note reports 0.2-4.7 s
        err = angle_error(out, truth)
        assert np.max(np.abs(err[(out.t_s > t0) & (out.t_s < t0 + 20.0)])) < 0.5 * DEG


def _from(streams, t_start_s):
    """The streams from t_start_s on (a filter that starts cold there)."""
    ka, kg = streams.angle_t_s >= t_start_s, streams.gyro_t_s >= t_start_s
    return replace(
        streams,
        angle_t_s=streams.angle_t_s[ka],
        angle_rad=streams.angle_rad[ka],
        gyro_t_s=streams.gyro_t_s[kg],
        omega1_radps=streams.omega1_radps[kg],
        omega2_radps=streams.omega2_radps[kg],
        alignment_t_s=streams.alignment_t_s[streams.alignment_t_s >= t_start_s],
        alignment_on_t_s=streams.alignment_on_t_s[streams.alignment_on_t_s >= t_start_s],
    )


@pytest.mark.parametrize("seed", range(6))
def test_stuck_from_a_cold_start_in_a_manoeuvre_does_not_corrupt_the_bias(seed):
    # Regression (campaign vehicle 102, trip 2): the filter starts while the joint moves at
    # > 3 deg/s and the primary is frozen from its first reading. Until the STUCK verdict
    # (0.3-0.6 s) the frozen readings taught the wide-open bias the gyro motion; it was left
    # there with a small variance, the switch events were gated out and the angle ran away
    # (before the fix: 117-900 deg, bias off by 0.9-6.5 deg/s at 3-7 sigma of itself). The
    # verdict now restores the calibration states of the run's first reading.
    rng = np.random.default_rng(700 + seed)
    truth = make_truth(160.0, rng, bias_sigma_radps=0.7 * DEG)
    moving = (truth.t_s > 20.0) & (np.abs(truth.rate_radps) > 3.0 * DEG)
    t_start = truth.t_s[np.flatnonzero(moving)[0]]
    streams = _from(make_streams(truth, rng), t_start)
    frozen = np.full(streams.angle_rad.size, streams.angle_rad[0])
    out, fus = run(streams.replace_angle(streams.angle_t_s, frozen))
    delay, cls = first_detection(out, t_start)
    assert cls is PrimaryFault.STUCK and delay < 1.0
    b_err = out.bias_radps[-1] - truth.at(out.t_s[-1:])[0, 2]
    assert abs(b_err) <= 3.0 * out.bias_sigma_radps[-1]  # measured 0.0-1.0 sigma
    assert abs(b_err) < 0.02 * DEG  # measured <= 0.010 deg/s
    err = angle_error(out, truth)
    # The first seconds dead-reckon with the bias prior (1 deg/s): measured 1.5-7.4 deg.
    assert np.max(np.abs(err)) < 10.0 * DEG
    assert np.max(np.abs(err[out.t_s > t_start + 30.0])) < 3.5 * DEG  # measured 0.26-3.1 deg


def test_without_the_primary_the_common_scale_error_is_held_and_the_difference_learnt():
    # Regression (campaign vehicle 100, trip 2 without a primary): with the gyros alone the
    # common scale error (k1 + k2) / 2 is not observable, yet the process-model mismatch moved
    # it steadily (before the fix: here to 0.8-3.4 %, on the campaign vehicle to -12 %). It
    # is now a consider state while the primary is out; k1 - k2, which the switch does pin
    # through the heading, is still estimated.
    for seed in range(4):
        truth, streams, rng = scenario(720 + seed, 300.0)
        out, fus = run(inject(streams, "dropout", 0.0))
        k_mean = 0.5 * (out.state[:, fusion.X_SCALE_FRONT] + out.state[:, fusion.X_SCALE_REAR])
        k_diff = out.state[-1, fusion.X_SCALE_FRONT] - out.state[-1, fusion.X_SCALE_REAR]
        cov = out.covariance[-1][np.ix_([5, 6], [5, 6])]
        sd_mean = 0.5 * math.sqrt(cov[0, 0] + cov[1, 1] + 2.0 * cov[0, 1])
        true_mean = 0.5 * (truth.scale1 + truth.scale2)
        assert np.max(np.abs(k_mean)) < 5e-5, seed  # moved only in the first 50 ms
        assert abs(k_mean[-1] - true_mean) <= 3.0 * sd_mean, seed
        assert abs(k_diff - (truth.scale1 - truth.scale2)) < 0.002, seed  # measured <= 0.0012
        err = angle_error(out, truth)[out.t_s > 60.0]
        assert np.max(np.abs(err)) < 0.6 * DEG, seed  # measured 0.13-0.55 deg


def _straight_truth(seed, duration_s):
    """A straight: the joint wanders by a few hundredths of a degree (rate RMS 0.07-0.1 deg/s),
    the front gyro warms up (bias 0.8 deg/s falling at 2e-4 deg/s^2), k1 = 0.5 %, k2 = -0.3 %."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * FS_TRUTH_HZ) + 1) / FS_TRUTH_HZ
    f_hz = rng.uniform(0.1, 0.6, 4)
    phase = rng.uniform(0.0, 2.0 * np.pi, 4)
    arg = 2.0 * np.pi * f_hz[None] * t[:, None] + phase[None]
    amp = 0.025 * DEG
    angle = amp * np.sum(np.sin(arg), axis=1)
    rate = amp * np.sum(2.0 * np.pi * f_hz[None] * np.cos(arg), axis=1)
    b1 = 0.8 * DEG - 2e-4 * DEG * t
    b2 = np.zeros_like(t)
    truth = Truth(t, angle, rate, b1 - b2, b1, b2, 0.005, -0.003, 0.0, 0.1 * DEG, 1.0)
    return truth, make_streams(truth, rng)


@pytest.mark.parametrize("seed", [900, 901])
def test_common_scale_error_does_not_drift_on_a_straight_with_a_healthy_primary(seed):
    # Regression (campaign vehicle 101, fault-free, trip 2): with a healthy primary and the
    # joint barely moving, (k1 + k2) / 2 ran off steadily (-4.9 % after 240 s there; here
    # -4.7 to -5.6 % before the fix, 7-8 sigma of its own covariance), and the next brisk turn
    # made primary and gyro path diverge enough for a false gyro BIAS verdict. It is now a
    # consider state below scale_min_rate_radps: measured 0.00 % here.
    truth, streams = _straight_truth(seed, 240.0)
    out, fus = run(streams)
    k_mean = 0.5 * (out.state[:, fusion.X_SCALE_FRONT] + out.state[:, fusion.X_SCALE_REAR])
    cov = out.covariance[-1]
    sd_mean = 0.5 * math.sqrt(cov[5, 5] + cov[6, 6] + 2.0 * cov[5, 6])
    true_mean = 0.5 * (truth.scale1 + truth.scale2)
    assert abs(k_mean[-1] - true_mean) <= 2.0 * sd_mean
    assert np.max(np.abs(k_mean)) < 0.005
    assert fus.counters["gyro_faults_detected"] == 0
    # Disabling the rule brings the drift back: the test sees the mechanism, not luck.
    out_off, _ = run(streams, AngleFusionParams(scale_min_rate_radps=0.0))
    k_off = 0.5 * (out_off.state[-1, fusion.X_SCALE_FRONT] + out_off.state[-1, fusion.X_SCALE_REAR])
    assert k_off < -0.03


def _still_off_centre(seed, duration_s, angle_rad=-0.6 * DEG):
    """The straight of :func:`_straight_truth` with the joint sitting off-centre, outside the
    switch's re-arm band (0.45 deg): no edge event and no level report at all."""
    truth, _ = _straight_truth(seed, duration_s)
    truth = replace(truth, angle_rad=truth.angle_rad + angle_rad)
    return truth, make_streams(truth, np.random.default_rng(seed + 1))


@pytest.mark.parametrize("seed", [900, 901, 903])
def test_gyro_offset_without_switch_evidence_is_taken_from_the_primary_quickly(seed):
    # Regression (campaign vehicle 102, front-gyro offset 0.5 deg/s from 300 s): the joint sat
    # still at -0.47 deg, just outside the switch band, so for 60 s there was neither an edge
    # event nor a level report. The divergence rate read at the CUSUM alarm was 0.18 deg/s
    # (biased low: the fused angle had partly followed the gyro), below the 0.2 deg/s fast
    # prior, so the healthy primary was declared DRIFT and the fallback followed the gyro to
    # 30 deg. Here (seeds where the alarm reads below 0.2 deg/s too) the verdict was never
    # revoked before the fix. After it the rate re-read since the verdict revokes it in
    # 1.2-1.6 s (measured), max error 0.84-0.96 deg.
    truth, streams = _still_off_centre(seed, 160.0)
    assert streams.alignment_t_s.size == 0 and streams.alignment_on_t_s.size == 0
    t0 = 100.0
    out, fus = run(inject_gyro(streams, "offset", "front", t0, offset_radps=0.5 * DEG))
    kinds = list(out.event_kind)
    assert kinds[:3] == [
        FaultEventKind.DETECTED,
        FaultEventKind.REVOKED,
        FaultEventKind.GYRO_DETECTED,
    ]
    assert out.event_fault[0] == PrimaryFault.DRIFT
    assert out.event_fault[2] == GyroFault.BIAS
    assert out.event_t_s[1] - out.event_t_s[0] < 3.0
    assert fus.counters["faults_revoked"] == 1
    after = out.t_s > t0
    assert np.all(out.status[out.t_s > out.event_t_s[1] + 0.1] != PrimaryStatus.FAILED)
    err = angle_error(out, truth)[after]
    assert np.max(np.abs(err)) < 1.2 * DEG
    assert np.sqrt(np.mean(err**2)) < 0.2 * DEG


@pytest.mark.parametrize("seed", [900, 902])
def test_slow_primary_drift_without_switch_evidence_stays_drift(seed):
    # The counterpart of the test above: a primary creeping at 0.1 deg/s (below the fast
    # prior) in the same still, off-centre straight stays DRIFT and the gyros are not blamed.
    truth, streams = _still_off_centre(seed, 160.0)
    t0 = 100.0
    out, fus = run(inject(streams, "drift", t0, rate_radps=0.1 * DEG))
    assert list(out.event_kind) == [FaultEventKind.DETECTED]
    assert out.event_fault[0] == PrimaryFault.DRIFT
    assert out.status[-1] == PrimaryStatus.FAILED
    assert fus.counters["gyro_faults_detected"] == 0


def test_restart_carries_the_bias_and_the_scale_difference_only():
    truth, streams, rng = scenario(11, 120.0)
    prm = AngleFusionParams()
    out, fus = run(streams, prm)
    new = fus.restarted()
    assert new.counters["gyro_samples"] == 0 and new.counters["pending_events"] == 0

    def x_and_p(f):
        sf = f.state_dict()["filter_state"]
        x = sf[slots._S_X : slots._S_X + fusion.N_X]
        return x, sf[slots._S_P : slots._S_P + fusion.N_X**2].reshape(fusion.N_X, fusion.N_X)

    x0, p0 = x_and_p(fus)
    x1, p1 = x_and_p(new)
    fresh = AngleFusionParams().initial_covariance()
    i_b, i1, i2 = fusion.X_BIAS, fusion.X_SCALE_FRONT, fusion.X_SCALE_REAR
    # Independent re-derivation in the (b, k1 - k2, (k1 + k2) / 2) coordinates.
    assert x1[i_b] == pytest.approx(x0[i_b], abs=1e-15)
    assert x1[i1] - x1[i2] == pytest.approx(x0[i1] - x0[i2], abs=1e-15)
    assert x1[i1] + x1[i2] == pytest.approx(0.0, abs=1e-15)
    assert p1[i_b, i_b] == pytest.approx(p0[i_b, i_b] + prm.restart_bias_sigma_radps**2)
    d = np.array([0.0, 1.0, -1.0])
    m = np.array([0.0, 0.5, 0.5])
    blk0, blk1 = p0[np.ix_([i_b, i1, i2], [i_b, i1, i2])], p1[np.ix_([i_b, i1, i2], [i_b, i1, i2])]
    assert d @ blk1 @ d == pytest.approx(d @ blk0 @ d, rel=1e-12)
    assert m @ blk1 @ m == pytest.approx(0.5 * prm.initial_scale_sigma**2, rel=1e-12)
    assert m @ blk1 @ d == pytest.approx(0.0, abs=1e-18)
    assert blk1[0, 1] - blk1[0, 2] == pytest.approx(blk0[0, 1] - blk0[0, 2], rel=1e-12)
    assert np.all(np.linalg.eigvalsh(p1) > 0.0)
    others = [i for i in range(fusion.N_X) if i not in (i_b, i1, i2)]
    np.testing.assert_array_equal(x1[others], 0.0)
    np.testing.assert_array_equal(p1[np.ix_(others, others)], fresh[np.ix_(others, others)])
    # What it buys: the same drive again without a primary from the start. The fresh filter
    # dead-reckons with the 1 deg/s bias prior until the switch pins it; the restarted one
    # starts from the learnt bias.
    s2 = inject(streams, "dropout", 0.0)
    t_first = s2.alignment_t_s[0]
    errs = {}
    for name, f in (("fresh", AngleFusion(prm)), ("restarted", fus.restarted())):
        o = FusionOutput.concatenate([f.process(**s2.batch()), f.flush()])
        errs[name] = np.max(np.abs(angle_error(o, truth)[o.t_s < t_first]))
    assert errs["restarted"] < 0.5 * DEG < errs["fresh"]
    assert AngleFusion(prm).restarted().state_dict()["filter_state"].tobytes() == (
        AngleFusion(prm).state_dict()["filter_state"].tobytes()
    )


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_fallback_after_permanent_loss_stays_within_half_a_degree(seed):
    # Primary lost for good at 60 s; 120 s on gyro difference + alignment events.
    truth, streams, rng = scenario(300 + seed, 180.0)
    t0 = 60.0
    out, fus = run(inject(streams, "dropout", t0))
    after = out.t_s > t0
    err = angle_error(out, truth)[after]
    assert np.max(np.abs(err)) < 0.5 * DEG  # measured 0.12-0.29 deg over 120 s
    # The synthetic manoeuvres are harder than the filter's jerk model expects (see the NEES
    # test), so the bound is a little optimistic in the turns.
    assert np.mean(np.abs(err) < 3.0 * out.angle_sigma_rad[after]) > 0.95
    assert np.all(out.status[out.t_s > t0 + 0.05] == PrimaryStatus.FAILED)
    assert np.all(out.sources[out.t_s > t0 + 0.05] & Source.PRIMARY == 0)
    assert np.any(out.sources[after] & Source.ALIGNMENT)
    assert np.count_nonzero(np.diff(out.time_since_alignment_s[after]) < 0) >= 3


def test_fallback_after_drift_and_jump_stays_within_half_a_degree():
    for fault, kwargs in (("drift", {"rate_radps": 0.1 * DEG}), ("jump", {"offset_rad": 2 * DEG})):
        truth, streams, rng = scenario(210, 130.0)
        t0 = 60.0
        out, fus = run(inject(streams, fault, t0, **kwargs))
        err = angle_error(out, truth)[(out.t_s > t0) & (out.t_s < t0 + 60.0)]
        assert np.max(np.abs(err)) < 0.5 * DEG, fault
        assert not np.any(out.event_kind == FaultEventKind.RECOVERED), fault


def test_scale_errors_are_estimated_when_the_primary_has_no_harmonic():
    # Without the primary's harmonic (whose slope a common gyro scale error can mimic) the two
    # scale errors are identifiable from turns: they converge to the truth within 3 sigma.
    z = []
    for seed in range(6):
        rng = np.random.default_rng(600 + seed)
        truth = make_truth(200.0, rng, harmonic_rad=0.0, scale_sigma=0.02)
        out, fus = run(make_streams(truth, rng))
        k_hat = out.state[-1, [fusion.X_SCALE_FRONT, fusion.X_SCALE_REAR]]
        cov = out.covariance[-1][np.ix_([5, 6], [5, 6])]
        e = k_hat - [truth.scale1, truth.scale2]
        z.append(e @ np.linalg.solve(cov, e))
        assert np.max(np.abs(e)) < 0.002, seed  # measured <= 0.0012; priors 1 %, truths 2 %
    # NEES of the pair (2 dof) over 6 runs: measured 3.1, a little optimistic (the manoeuvres
    # are harder than the jerk model, see the NEES test); far from a biased estimate's.
    assert np.mean(z) < 5.0


def test_acceleration_steps_do_not_lock_the_gyro_out():
    # Cosine blends step the articulation acceleration (up to ~40 deg/s^2 in the lane changes):
    # the jerk model cannot follow at once, and gyro samples fail the gate. The relock keeps
    # the rate sensor in use: no false primary faults and the fallback holds. Without it, one
    # of these drives (seed 704) loses the gyros in a lane change and the fallback with them.
    worst_locked = 0.0
    for seed in (702, 703, 704, 705):
        rng = np.random.default_rng(seed)
        truth = make_truth(150.0, rng, blend=_cosine_move)
        s = inject(make_streams(truth, rng), "dropout", 50.0)
        out, fus = run(s)
        assert np.all(out.event_t_s >= 50.0), seed
        err = angle_error(out, truth)[(out.t_s > 50.0) & (out.t_s < 110.0)]
        assert np.max(np.abs(err)) < 0.5 * DEG, seed  # measured 0.09-0.30 deg
        out0, fus0 = run(s, AngleFusionParams(gyro_relock_count=10**6))
        err0 = angle_error(out0, truth)[(out0.t_s > 50.0) & (out0.t_s < 110.0)]
        worst_locked = max(worst_locked, np.max(np.abs(err0)))
    assert fus.counters["gyro_relocks"] > 0
    assert worst_locked > 1.0 * DEG  # measured 3.2 deg


def test_alignment_relock_recovers_an_overconfident_fallback():
    # A filter told that the gyro bias cannot drift (q_b, b_dot prior and PSD ~0) is
    # overconfident once the bias drifts; in a long fallback the alignment events then fail
    # the gate. After two in a row the relock re-anchors the angle.
    rng = np.random.default_rng(800)
    truth = make_truth(300.0, rng, bias_rate_sigma_radps2=0.0)
    drift = 4e-4 * DEG  # 4e-4 deg/s^2 on the front gyro: 0.1 deg/s after 250 s
    t = truth.t_s
    truth = Truth(
        t,
        truth.angle_rad,
        truth.rate_radps,
        truth.bias_radps + drift * t,
        truth.bias1_radps + drift * t,
        truth.bias2_radps,
        truth.scale1,
        truth.scale2,
        truth.offset_rad,
        truth.harmonic_rad,
        truth.harmonic_phase_rad,
    )
    s = inject(make_streams(truth, rng), "dropout", 40.0)
    stiff = {
        "bias_psd_rad2_s3": 1e-16,
        "bias_rate_psd_rad2_s5": 0.0,
        "initial_bias_rate_sigma_radps2": 0.0,
    }
    out, fus = run(s, AngleFusionParams(**stiff))
    locked = AngleFusionParams(**stiff, faults=PrimaryFaultParams(alignment_relock_count=10**6))
    out0, fus0 = run(s, locked)
    assert fus0.counters["alignment_rejected"] >= 3  # the gate locks the events out ...
    assert fus.counters["alignment_relocks"] >= 1  # ... unless two in a row re-anchor
    late = out.t_s > 200.0
    err, err0 = angle_error(out, truth)[late], angle_error(out0, truth)[late]
    assert np.max(np.abs(err0)) > 2.0 * DEG
    assert np.max(np.abs(err)) < 0.5 * np.max(np.abs(err0))


def test_switch_back_after_a_noise_burst_and_after_a_dropout():
    truth, streams, rng = scenario(220, 120.0)
    s = inject(streams, "noise", 30.0, rng, sigma_rad=2.0 * DEG, duration_s=2.0)
    s = inject(s, "dropout", 70.0, duration_s=1.0)
    out, fus = run(s)
    records = fault_events_as_records(out.event_t_s, out.event_kind, out.event_fault)
    kinds = [(r["kind"], r["fault"]) for r in records]
    assert kinds == [
        (FaultEventKind.DETECTED, PrimaryFault.NOISE),
        (FaultEventKind.RECOVERED, PrimaryFault.NOISE),
        (FaultEventKind.DETECTED, PrimaryFault.DROPOUT),
        (FaultEventKind.RECOVERED, PrimaryFault.DROPOUT),
    ]
    dwell = AngleFusionParams().faults.recovery_dwell_s
    # Re-admitted only after the fault ended plus the dwell, and not much later.
    assert 32.0 + dwell <= records[1]["t_s"] < 32.0 + 3 * dwell
    assert 71.0 + dwell <= records[3]["t_s"] < 71.0 + 3 * dwell
    for r in (records[1], records[3]):
        k = np.searchsorted(out.t_s, r["t_s"] + 0.05)
        assert out.status[k] == PrimaryStatus.OK and out.sources[k] & Source.PRIMARY
    recovering = out.status == PrimaryStatus.RECOVERING
    assert np.any(recovering) and np.all(out.sources[recovering] & Source.PRIMARY == 0)
    err = angle_error(out, truth)[out.t_s > 1.0]
    assert np.max(np.abs(err)) < 0.5 * DEG


# ---------------------------------------------------------------------------------------------
# filterpy reference vs compiled fast path


@pytest.mark.slow
def test_compiled_path_equals_filterpy_reference():
    truth, streams, rng = scenario(7, 130.0)
    s = inject(streams, "noise", 15.0, rng, sigma_rad=1.0 * DEG, duration_s=2.0)
    s = inject(s, "dropout", 30.0, duration_s=0.5)
    moving = (truth.t_s > 58.0) & (np.abs(truth.rate_radps) > 2.0 * DEG)
    s = inject(s, "stuck", truth.t_s[np.flatnonzero(moving)[0]], duration_s=3.0)
    s = inject(s, "jump", 85.0, offset_rad=1.0 * DEG, duration_s=8.0)
    s = inject(s, "drift", 112.0, rate_radps=0.1 * DEG)
    z = s.angle_rad.copy()
    z[np.searchsorted(s.angle_t_s, 10.0)] += 5.0 * DEG  # a lone outlier for the gate
    s = s.replace_angle(s.angle_t_s, z)
    ref, fus_ref = run(s, backend="filterpy")
    fast, fus_fast = run(s, backend="compiled")
    # The stream exercises the gate, several fault classes and recoveries.
    assert fus_ref.counters["primary_rejected"] > 10
    detected = ref.event_fault[ref.event_kind == FaultEventKind.DETECTED]
    assert set(detected.tolist()) == {1, 2, 3, 4, 5}  # every class
    assert np.count_nonzero(ref.event_kind == FaultEventKind.RECOVERED) >= 3
    assert fus_ref.counters == fus_fast.counters
    assert_outputs_equal(ref, fast, atol=1e-9)


@pytest.mark.slow
def test_compiled_path_equals_filterpy_reference_with_gyro_faults():
    # Stuck front gyro, noisy rear gyro, a front gyro offset step and a gyro dropout: the gyro
    # supervision, the revocation and the re-opened variances take the same path in both.
    truth, streams, rng = scenario(8, 70.0)
    s = inject_gyro(streams, "stuck", "front", 10.0, duration_s=2.0)
    s = inject_gyro(s, "noise", "rear", 20.0, rng, sigma_radps=1.0 * DEG, duration_s=1.0)
    s = inject_gyro(s, "dropout", "front", 30.0, duration_s=0.3)
    s = inject_gyro(s, "offset", "front", 40.0, offset_radps=0.5 * DEG)
    ref, fus_ref = run(s, backend="filterpy")
    fast, fus_fast = run(s, backend="compiled")
    gyro_faults = ref.event_fault[ref.event_kind == FaultEventKind.GYRO_DETECTED]
    assert {GyroFault.STUCK, GyroFault.NOISE, GyroFault.DROPOUT, GyroFault.BIAS} <= set(
        gyro_faults.tolist()
    )
    assert fus_ref.counters == fus_fast.counters
    assert_outputs_equal(ref, fast, atol=1e-9)
    np.testing.assert_array_equal(ref.gyro_status, fast.gyro_status)
    np.testing.assert_array_equal(ref.gyro_unit, fast.gyro_unit)


@pytest.mark.slow
def test_compiled_path_equals_filterpy_reference_with_level_reports():
    # Gyro difference without a primary, level reports every 2 s, and a rate step at 59 s:
    # the truncation updates take the same path in both backends.
    t_g = np.arange(0, 12_000) / 200.0
    batch = _gyro_only(t_g, 0.002, alignment_on_t_s=np.r_[np.arange(1, 30) * 2.0, 59.5])
    batch["omega1_radps"] = batch["omega1_radps"] + np.where(t_g > 59.0, 1.0, 0.0)
    outs, counters = [], []
    for backend in ("filterpy", "compiled"):
        fus = AngleFusion(backend=backend)
        outs.append(fus.process(**batch, t_end_s=float(t_g[-1])))
        counters.append(fus.counters)
    assert counters[0]["alignment_on_applied"] > 10
    assert counters[0] == counters[1]
    assert_outputs_equal(outs[0], outs[1], atol=1e-9)


# ---------------------------------------------------------------------------------------------
# Streaming contract


_WITH_FIXTURE = {"deadline": None, "suppress_health_check": [HealthCheck.function_scoped_fixture]}


def _stream_30s():
    truth, streams, rng = scenario(31, 30.0)
    s = inject(streams, "noise", 8.0, rng, sigma_rad=2.0 * DEG, duration_s=1.0)
    s = inject(s, "dropout", 20.0, duration_s=0.3)
    s = inject_gyro(s, "stuck", "front", 12.0, duration_s=1.0)
    s = inject_gyro(s, "noise", "rear", 24.0, rng, sigma_radps=2.0 * DEG, duration_s=0.5)
    whole, _ = run(s)
    assert whole.event_t_s.size >= 3  # the state machine is exercised across cuts
    kinds = set(whole.event_kind.tolist())
    assert {FaultEventKind.GYRO_DETECTED, FaultEventKind.GYRO_RECOVERED} <= kinds
    return s, whole


@pytest.fixture(scope="module")
def stream_30s():
    return _stream_30s()


def _cut_batches(s, cuts_s, jitters_s):
    """Batches cut at cuts_s; each continuous channel's cut is moved by its own jitter (the
    channels of one batch need not end together), alignment events go with the later cut."""
    batches = []
    bounds = [(-np.inf, -np.inf, -np.inf)]
    for c, (ja, jg) in zip(cuts_s, jitters_s, strict=True):
        bounds.append((c + ja, c + jg, c + max(ja, jg)))
    bounds.append((np.inf, np.inf, np.inf))
    bounds = np.maximum.accumulate(np.array(bounds), axis=0)  # each channel's cuts in order
    for (a0, g0, e0), (a1, g1, e1) in zip(bounds[:-1], bounds[1:], strict=True):
        sa = (s.angle_t_s >= a0) & (s.angle_t_s < a1)
        sg = (s.gyro_t_s >= g0) & (s.gyro_t_s < g1)
        se = (s.alignment_t_s >= e0) & (s.alignment_t_s < e1)
        so = (s.alignment_on_t_s >= e0) & (s.alignment_on_t_s < e1)
        batches.append(
            {
                "angle_t_s": s.angle_t_s[sa],
                "angle_rad": s.angle_rad[sa],
                "gyro_t_s": s.gyro_t_s[sg],
                "omega1_radps": s.omega1_radps[sg],
                "omega2_radps": s.omega2_radps[sg],
                "alignment_t_s": s.alignment_t_s[se],
                "alignment_on_t_s": s.alignment_on_t_s[so],
            }
        )
    return batches


@settings(max_examples=25, **_WITH_FIXTURE)
@given(
    cuts=st.lists(st.floats(0.0, 30.0), min_size=1, max_size=12),
    jitter=st.lists(
        st.sampled_from([-0.02, -0.005, 0.0, 0.005, 0.0025, 0.03]), min_size=24, max_size=24
    ),
)
def test_chunk_invariance_over_random_cuts(stream_30s, cuts, jitter):
    s, whole = stream_30s
    cuts = sorted(cuts)
    # Cuts on exact sample times split the angle/gyro ties at one timestamp between batches.
    cuts = [round(c * 200.0) / 200.0 for c in cuts]
    jit = [(jitter[2 * i], jitter[2 * i + 1]) for i in range(len(cuts))]
    fus = AngleFusion()
    parts = [fus.process(**b) for b in _cut_batches(s, cuts, jit)]
    parts.append(fus.flush())
    assert fus.counters["late_samples"] == 0
    assert_outputs_equal(FusionOutput.concatenate(parts), whole)  # bit-exact


@settings(max_examples=15, **_WITH_FIXTURE)
@given(cuts=st.lists(st.floats(0.0, 29.0), min_size=1, max_size=8))
def test_chunk_invariance_with_explicit_batch_end(stream_30s, cuts):
    # (Cuts stop before the last samples: a t_end_s past the data legitimately adds ticks.)
    s, whole = stream_30s
    fus = AngleFusion()
    parts = []
    for b, c in zip(
        _cut_batches(s, sorted(cuts), [(0.0, 0.0)] * len(cuts)), [*sorted(cuts), None], strict=True
    ):
        if c is not None:
            b["t_end_s"] = float(np.nextafter(c, -np.inf))  # complete up to just before the cut
        parts.append(fus.process(**b))
    parts.append(fus.flush())
    assert_outputs_equal(FusionOutput.concatenate(parts), whole)


def _roundtrip_through_npz(state, tmp_path):
    # Only plain scalars and arrays: the state survives a pickle-free file round trip.
    for key, value in state.items():
        assert isinstance(value, int | float | np.ndarray), key
    path = tmp_path / "state.npz"
    np.savez(path, **state)
    with np.load(path, allow_pickle=False) as data:
        return {k: (data[k].item() if data[k].ndim == 0 else data[k]) for k in data.files}


@settings(max_examples=20, **_WITH_FIXTURE)
@given(cut=st.floats(0.0, 30.0), jitter=st.sampled_from([-0.01, 0.0, 0.01]))
def test_checkpoint_restore_continues_exactly(stream_30s, tmp_path, cut, jitter):
    s, whole = stream_30s
    first, second = _cut_batches(s, [cut], [(jitter, -jitter)])
    fus = AngleFusion()
    head = fus.process(**first)
    state = _roundtrip_through_npz(fus.state_dict(), tmp_path)
    restored = AngleFusion.from_state_dict(state)
    tail = FusionOutput.concatenate([restored.process(**second), restored.flush()])
    assert_outputs_equal(FusionOutput.concatenate([head, tail]), whole)  # bit-exact


def test_checkpoint_of_the_compiled_path_continues_in_the_filterpy_reference(tmp_path):
    s, whole = _stream_30s()
    first, second = _cut_batches(s, [24.0], [(0.005, 0.0)])
    fus = AngleFusion()
    head = fus.process(**first)
    state = _roundtrip_through_npz(fus.state_dict(), tmp_path)
    restored = AngleFusion.from_state_dict(state, backend="filterpy")
    tail = FusionOutput.concatenate([restored.process(**second), restored.flush()])
    assert_outputs_equal(FusionOutput.concatenate([head, tail]), whole, atol=1e-9)


def test_state_dict_rejects_other_params_and_missing_entries():
    fus = AngleFusion()
    state = fus.state_dict()
    with pytest.raises(ConfigError, match="different"):
        AngleFusion.from_state_dict(state, AngleFusionParams(primary_latency_s=0.0))
    del state["pending_t_s"]
    with pytest.raises(ConfigError, match="pending_t_s"):
        AngleFusion.from_state_dict(state)


def test_late_samples_are_dropped_and_counted():
    truth, streams, rng = scenario(40, 5.0)
    fus = AngleFusion()
    b = streams.batch()
    fus.process(**b)
    out = fus.process(angle_t_s=[1.0], angle_rad=[0.0])  # long processed
    assert len(out) == 0
    assert fus.counters["late_samples"] == 1
