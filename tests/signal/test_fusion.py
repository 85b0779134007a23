"""Tests of articulation.signal.fusion: redundant articulation-angle fusion and primary faults.

The module carries its own small truth and sensor generator (the project's sensor models are
written elsewhere and must not be depended on here):

* a city articulation trajectory: straights with a small wander that crosses zero, turns of
  8-30 deg and lane changes, joined by cosine blends (rate <= 10 deg/s, continuous);
* the primary angle sensor (100 Hz, 0.05 deg noise, 0.022 deg quantisation, 2 ms latency);
* two yaw-rate gyros (200 Hz, 0.014 deg/s/sqrt(Hz), 0.5 deg/s initial bias each, thermal random
  walk);
* an alignment detector that fires (5 ms late, at most every 2 s) when the angle crosses a trip
  level drawn uniformly in +-0.35 deg per event, which is exactly the uniform-window assumption
  behind sigma_a = 0.7 deg / sqrt(12);
* primary faults: dropout (missing frames or NaN), stuck, jump, drift, noise burst.
"""

import math
from dataclasses import dataclass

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
    PrimaryFault,
    PrimaryFaultParams,
    PrimaryStatus,
    Source,
    fault_events_as_records,
)
from articulation.signal.fusion import AngleFusion, AngleFusionParams, FusionOutput
from articulation.units import rad_to_deg

DEG = math.pi / 180.0
FS_TRUTH_HZ = 1000.0

# ---------------------------------------------------------------------------------------------
# Synthetic truth and sensors


@dataclass(frozen=True)
class Truth:
    """Truth on a 1 kHz grid: t (s), gamma (rad), gamma_dot (rad/s), bias of w1 - w2 (rad/s)."""

    t_s: np.ndarray
    angle_rad: np.ndarray
    rate_radps: np.ndarray
    bias_radps: np.ndarray
    bias1_radps: np.ndarray
    bias2_radps: np.ndarray

    def at(self, t_s):
        """Truth state [gamma, gamma_dot, b] at times t_s (s), shape (n, 3)."""
        return np.column_stack(
            [
                np.interp(t_s, self.t_s, self.angle_rad),
                np.interp(t_s, self.t_s, self.rate_radps),
                np.interp(t_s, self.t_s, self.bias_radps),
            ]
        )


def _cosine_move(tau_s, duration_s, start_rad, end_rad):
    phase = np.pi * tau_s / duration_s
    angle = start_rad + (end_rad - start_rad) * 0.5 * (1.0 - np.cos(phase))
    rate = (end_rad - start_rad) * np.pi / (2.0 * duration_s) * np.sin(phase)
    return angle, rate


def articulation_trajectory(duration_s, rng, *, fs_hz=FS_TRUTH_HZ):
    """A city drive: straights, turns up to +-30 deg and lane changes; rate <= ~10 deg/s.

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
        ang, rt = _cosine_move(t[sel] - t0, dur, a, b)
        angle[sel] = ang
        rate[sel] = rt
    # Slow wander (critically damped 2nd-order low-pass of white noise, ~0.25 Hz, 0.3 deg rms):
    # it keeps the straights crossing zero at random levels so the alignment detector fires.
    omega_n = 2.0 * np.pi * 0.25
    b_lp, a_lp = sps.bilinear([omega_n**2], [1.0, 2.0 * omega_n, omega_n**2], fs=fs_hz)
    raw = sps.lfilter(b_lp, a_lp, rng.standard_normal(n + 20000), axis=0)[20000:]
    wander = raw / np.std(raw) * 0.3 * DEG
    angle += wander
    rate += np.gradient(wander, 1.0 / fs_hz)
    return t, angle, rate


def make_truth(duration_s, rng, *, bias_sigma_radps=0.5 * DEG, bias_psd=(2.5e-4 * DEG) ** 2):
    """Trajectory plus the two gyros' biases (initial N(0, 0.5 deg/s), random walk)."""
    t, angle, rate = articulation_trajectory(duration_s, rng)
    dt = 1.0 / FS_TRUTH_HZ
    # Each gyro gets half the difference's PSD, so b1 - b2 has PSD bias_psd.
    steps = rng.standard_normal((t.size, 2)) * math.sqrt(bias_psd / 2.0 * dt)
    steps[0] = rng.standard_normal(2) * bias_sigma_radps
    biases = np.cumsum(steps, axis=0)
    return Truth(t, angle, rate, biases[:, 0] - biases[:, 1], biases[:, 0], biases[:, 1])


@dataclass(frozen=True)
class Streams:
    angle_t_s: np.ndarray
    angle_rad: np.ndarray
    gyro_t_s: np.ndarray
    omega1_radps: np.ndarray
    omega2_radps: np.ndarray
    alignment_t_s: np.ndarray

    def batch(self):
        return {
            "angle_t_s": self.angle_t_s,
            "angle_rad": self.angle_rad,
            "gyro_t_s": self.gyro_t_s,
            "omega1_radps": self.omega1_radps,
            "omega2_radps": self.omega2_radps,
            "alignment_t_s": self.alignment_t_s,
        }

    def replace_angle(self, t_s, angle_rad):
        return Streams(
            t_s, angle_rad, self.gyro_t_s, self.omega1_radps, self.omega2_radps, self.alignment_t_s
        )


def alignment_events(truth, rng, *, half_window_rad=0.35 * DEG, latency_s=0.005, min_gap_s=2.0):
    """Times at which the alignment detector reports (trip level uniform in the window)."""
    g = truth.angle_rad
    crossings = np.flatnonzero(np.signbit(g[1:]) != np.signbit(g[:-1]))
    events = []
    half = int(0.5 * FS_TRUTH_HZ)
    for i_c in crossings:
        level = rng.uniform(-half_window_rad, half_window_rad)
        lo, hi = max(i_c - half, 0), min(i_c + half, g.size - 1)
        d = g[lo : hi + 1] - level
        idx = np.flatnonzero(np.signbit(d[1:]) != np.signbit(d[:-1]))
        if idx.size == 0:
            continue
        j = lo + idx[np.argmin(np.abs(lo + idx - i_c))]
        frac = (level - g[j]) / (g[j + 1] - g[j])
        events.append(truth.t_s[j] + frac / FS_TRUTH_HZ + latency_s)
    kept = []
    for t_e in sorted(events):
        if not kept or t_e - kept[-1] >= min_gap_s:
            kept.append(t_e)
    return np.array(kept)


def make_streams(truth, rng, *, primary_noise_rad=0.05 * DEG, lsb_rad=0.022 * DEG):
    """Primary (100 Hz), gyros (200 Hz) and alignment events from the truth."""
    duration = truth.t_s[-1]
    t_a = np.arange(int(duration * 100.0) - 1) / 100.0
    reading = np.interp(t_a - 0.002, truth.t_s, truth.angle_rad)
    reading = reading + rng.standard_normal(t_a.size) * primary_noise_rad
    reading = np.round(reading / lsb_rad) * lsb_rad
    t_g = np.arange(int(duration * 200.0) - 1) / 200.0
    omega2 = 0.4 * np.interp(t_g, truth.t_s, truth.angle_rad)  # rear-unit yaw rate; cancels
    omega1 = omega2 + np.interp(t_g, truth.t_s, truth.rate_radps)
    sigma_gyro = 0.014 * DEG * math.sqrt(100.0)
    w1 = omega1 + np.interp(t_g, truth.t_s, truth.bias1_radps)
    w2 = omega2 + np.interp(t_g, truth.t_s, truth.bias2_radps)
    w1 = w1 + rng.standard_normal(t_g.size) * sigma_gyro
    w2 = w2 + rng.standard_normal(t_g.size) * sigma_gyro
    return Streams(t_a, reading, t_g, w1, w2, alignment_events(truth, rng))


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


def scenario(seed, duration_s):
    rng = np.random.default_rng(seed)
    truth = make_truth(duration_s, rng)
    return truth, make_streams(truth, rng), rng


def run(streams, params=None, backend="compiled"):
    fus = AngleFusion(params, backend=backend)
    out = FusionOutput.concatenate([fus.process(streams.batch()), fus.flush()])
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
        fusion._OK,
        fusion._SUSPECT,
        fusion._FAILED,
        fusion._RECOVERING,
    ]
    assert [int(f) for f in PrimaryFault] == [
        fusion._F_NONE,
        fusion._F_DROPOUT,
        fusion._F_STUCK,
        fusion._F_JUMP,
        fusion._F_DRIFT,
        fusion._F_NOISE,
    ]
    assert (int(FaultEventKind.DETECTED), int(FaultEventKind.RECOVERED)) == (
        fusion._LOG_DETECTED,
        fusion._LOG_RECOVERED,
    )
    assert (int(Source.PRIMARY), int(Source.GYRO), int(Source.ALIGNMENT)) == (
        fusion._SRC_PRIMARY,
        fusion._SRC_GYRO,
        fusion._SRC_ALIGNMENT,
    )


def test_default_noise_model_is_the_datasheet_arithmetic():
    prm = AngleFusionParams()
    # Section 3.1: sigma_p^2 = noise^2 + q^2/12; sigma_g = sqrt(2) N sqrt(B); sigma_a = w/sqrt(12).
    assert rad_to_deg(prm.primary_sigma_rad) == pytest.approx(math.sqrt(0.05**2 + 0.022**2 / 12))
    assert rad_to_deg(prm.gyro_diff_sigma_radps) == pytest.approx(0.198, abs=5e-4)
    assert rad_to_deg(prm.alignment_sigma_rad) == pytest.approx(0.202, abs=5e-4)
    # Gates of section 3.4 / 3.5.
    assert prm.faults.gate_nis == pytest.approx(10.83, abs=5e-3)
    assert prm.as_vector().shape == (fusion._P_SIZE,)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"primary_sigma_rad": 0.0},
        {"output_period_s": -0.01},
        {"primary_latency_s": -0.001},
        {"accel_psd_rad2_s3": float("nan")},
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
    ],
)
def test_bad_fault_params_raise(kwargs):
    with pytest.raises(ParameterError):
        PrimaryFaultParams(**kwargs)


def test_bad_batches_raise_clear_errors():
    fus = AngleFusion()
    with pytest.raises(DataError, match="unknown keys"):
        fus.process({"angle_deg": [1.0]})
    with pytest.raises(DataError, match="angle_rad"):
        fus.process({"angle_t_s": [0.0]})
    with pytest.raises(DimensionError, match="one length"):
        fus.process({"angle_t_s": [0.0, 0.01], "angle_rad": [0.0]})
    with pytest.raises(DataError, match="non-decreasing"):
        fus.process({"angle_t_s": [0.01, 0.0], "angle_rad": [0.0, 0.0]})
    with pytest.raises(DataError, match="lacks"):
        fus.process({"gyro_t_s": [0.0], "omega1_radps": [0.0]})
    with pytest.raises(DimensionError, match="1-D"):
        fus.process({"alignment_t_s": [[0.0]]})
    with pytest.raises(DataError, match="finite"):
        fus.process({"t_end_s": float("inf")})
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
    out = FusionOutput.concatenate([fus.process(_ramp_streams(60.0, rate, bias)), fus.flush()])
    last = -1
    assert out.angle_rad[last] == pytest.approx(rate * out.t_s[last], abs=1e-6)
    assert out.rate_radps[last] == pytest.approx(rate, abs=1e-6)
    assert out.bias_radps[last] == pytest.approx(bias, abs=1e-5)
    # Ignoring the latency leaves the angle late by r * tau (10 mdeg here).
    fus0 = AngleFusion(AngleFusionParams(primary_latency_s=0.0))
    out0 = FusionOutput.concatenate([fus0.process(_ramp_streams(60.0, rate, bias)), fus0.flush()])
    assert out0.angle_rad[last] - rate * out0.t_s[last] == pytest.approx(-rate * 0.002, rel=1e-3)


def test_observability_ranks_of_section_3_2():
    rate, bias = 2.0 * DEG, 0.5 * DEG
    prior_b = AngleFusionParams().initial_bias_sigma_radps
    # Primary + gyro difference: rank 3, the bias converges (note: ~0.02 deg/s after 10 s).
    fus = AngleFusion()
    out = FusionOutput.concatenate([fus.process(_ramp_streams(10.0, rate, bias)), fus.flush()])
    assert out.bias_sigma_radps[-1] < 0.03 * DEG
    # Gyro difference alone: rank 1. The angle is not observable (its sigma only grows) and the
    # sum gamma_dot + b is all that is seen: b only loses the share sigma_b^2 / (sigma_r^2 +
    # sigma_b^2) of its prior variance that the first sample splits off, then never converges.
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    fus = AngleFusion(params)
    batch = _ramp_streams(100.0, rate, bias, primary=False)
    out = FusionOutput.concatenate([fus.process(batch), fus.process({"t_end_s": 100.0})])
    assert np.all(np.diff(out.angle_sigma_rad) >= 0.0)
    prior_r = params.initial_rate_sigma_radps
    floor = prior_b * math.sqrt(1.0 - prior_b**2 / (prior_r**2 + prior_b**2))
    assert out.bias_sigma_radps[-1] == pytest.approx(floor, rel=2e-3)
    assert out.bias_sigma_radps[-1] == pytest.approx(out.bias_sigma_radps[1000], rel=1e-3)
    # Primary alone: rank 2; b has no effect on the outputs and keeps its prior.
    fus = AngleFusion()
    t_a = np.arange(1000) / 100.0
    out = FusionOutput.concatenate(
        [fus.process({"angle_t_s": t_a, "angle_rad": rate * t_a}), fus.flush()]
    )
    assert out.bias_sigma_radps[-1] == pytest.approx(prior_b, rel=1e-3)
    assert out.angle_sigma_rad[-1] < 0.05 * DEG


@settings(max_examples=30, deadline=None)
@given(
    dts=st.lists(st.floats(0.0, 0.2), min_size=1, max_size=30),
    kinds=st.lists(st.integers(0, 2), min_size=30, max_size=30),
    zs=st.lists(st.floats(-1.0, 1.0), min_size=30, max_size=30),
)
def test_covariance_stays_symmetric_positive_definite(dts, kinds, zs):
    p = AngleFusionParams().as_vector()
    x = np.zeros(3)
    P = np.diag([0.3, 0.1, 0.02]) ** 2
    h = {
        0: (0.0, 1.0, 1.0, p[fusion._P_R_GYRO]),
        1: (1.0, -0.005, 0.0, p[fusion._P_R_ALIGN]),
        2: (1.0, -0.002, 0.0, p[fusion._P_R_PRIMARY]),
    }
    for dt, kind, z in zip(dts, kinds, zs, strict=False):
        fusion._kf_predict(x, P, dt, p[fusion._P_Q_ACC], p[fusion._P_Q_B])
        h0, h1, h2, r = h[kind]
        y, s = fusion._kf_innovation(x, P, h0, h1, h2, r, z)
        assert s >= r
        trace_before = np.trace(P)
        fusion._kf_update(x, P, h0, h1, h2, r, z)
        assert np.trace(P) <= trace_before * (1 + 1e-12)  # a measurement never adds uncertainty
        np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-15)
        assert np.all(np.linalg.eigvalsh(P) > 0.0)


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


def test_alignment_event_reanchors_the_gyro_only_estimate():
    # Joint held straight, no primary: sigma grows from gyro integration; an event resets it.
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    fus = AngleFusion(params)
    t_g = np.arange(6000) / 200.0
    batch = {
        "gyro_t_s": t_g,
        "omega1_radps": np.zeros(t_g.size),
        "omega2_radps": np.zeros(t_g.size),
        "alignment_t_s": np.array([20.0]),
    }
    out = FusionOutput.concatenate([fus.process(batch), fus.process({"t_end_s": 30.0})])
    before = out.angle_sigma_rad[np.searchsorted(out.t_s, 19.99)]
    k = np.searchsorted(out.t_s, 20.0)  # the tick at 20.0 s follows the event: a posterior
    sigma_a = params.alignment_sigma_rad
    assert before > 3 * sigma_a
    # Scalar update: the posterior variance of H x is (H P- H^T) R / (H P- H^T + R), below R
    # and above 0.9 R when H P- H^T > 9 R.
    h = np.array([1.0, -params.alignment_latency_s, 0.0])
    var_post = h @ out.covariance[k] @ h
    assert 0.9 * sigma_a**2 < var_post < sigma_a**2
    assert out.angle_sigma_rad[k + 1] < before / 3
    assert out.sources[np.searchsorted(out.t_s, 20.0)] & Source.ALIGNMENT
    assert out.time_since_alignment_s[-1] == pytest.approx(10.0, abs=0.011)


def test_alignment_events_closer_than_the_minimum_interval_are_ignored():
    params = AngleFusionParams(faults=PrimaryFaultParams(dropout_timeout_s=1e6))
    t_g = np.arange(2000) / 200.0
    events = np.array([2.0, 2.5, 3.2, 6.0])  # 2.5 s is < 1 s after the event at 2.0 s
    fus = AngleFusion(params)
    fus.process(
        {
            "gyro_t_s": t_g,
            "omega1_radps": np.zeros(t_g.size),
            "omega2_radps": np.zeros(t_g.size),
            "alignment_t_s": events,
            "t_end_s": 10.0,
        }
    )
    assert fus.counters["alignment_events"] == 3
    assert fus.counters["alignment_ignored"] == 1


def test_spurious_alignment_event_is_rejected_without_blaming_the_primary():
    truth, streams, rng = scenario(4, 40.0)
    t_turn = streams.angle_t_s[np.argmax(np.abs(streams.angle_rad))]
    assert abs(np.interp(t_turn, truth.t_s, truth.angle_rad)) > 5 * DEG
    bad = Streams(
        streams.angle_t_s,
        streams.angle_rad,
        streams.gyro_t_s,
        streams.omega1_radps,
        streams.omega2_radps,
        np.sort(np.append(streams.alignment_t_s, t_turn)),
    )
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
    assert np.sqrt(np.mean(err**2)) < 0.02 * DEG  # what it actually achieves (~0.008 deg)
    # Gate: 1e-3 of healthy samples fall outside chi2_1(0.999); binomial 5-sigma band.
    n = fus.counters["primary_samples"]
    rejected = fus.counters["primary_rejected"]
    assert abs(rejected - 1e-3 * n) < 5 * math.sqrt(1e-3 * n) + 0.5e-3 * n
    assert np.all(out.sources[out.t_s > 1.0] & (Source.PRIMARY | Source.GYRO))


def _nees_runs(params, n_runs=20, duration_s=100.0, burn_in_s=20.0):
    nees, nis = [], []
    for seed in range(n_runs):
        truth, streams, rng = scenario(500 + seed, duration_s)
        out, fus = run(streams, params)
        assert fus.counters["faults_detected"] == 0
        sel = out.t_s >= burn_in_s
        e = np.column_stack([out.angle_rad, out.rate_radps, out.bias_radps])[sel]
        e = e - truth.at(out.t_s[sel])
        nees.append(np.einsum("ni,nij,nj->n", e, np.linalg.inv(out.covariance[sel]), e))
        nis.append(out.nis[sel][np.isfinite(out.nis[sel])])
    return np.array(nees), np.concatenate(nis)


def test_nees_and_nis_consistency_with_the_tuned_q():
    # Section 3.6: with N runs, N * ANEES ~ chi2(3 N) at each epoch; N = 20 gives [2.02, 4.16].
    n_runs = 20
    nees, nis = _nees_runs(AngleFusionParams(), n_runs)
    lo, hi = stats.chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    anees = nees.mean(axis=0)
    assert lo < anees.mean() < hi  # measured 2.39
    # The manoeuvres are smooth, not white acceleration, so the filter is mildly conservative
    # (about a quarter of the epochs below the band); it must practically never be optimistic.
    assert np.mean(anees > hi) < 0.01
    assert np.mean((anees >= lo) & (anees <= hi)) > 0.6  # measured 0.76
    # NIS of the primary: innovations of a consistent filter are white, mean 1 +- chi2 band.
    lo_nis, hi_nis = stats.chi2.ppf([0.0005, 0.9995], nis.size) / nis.size
    assert lo_nis < nis.mean() < hi_nis  # measured 1.0003 over 1.6e5 samples


def test_nees_exposes_an_overconservative_q_that_nis_does_not():
    # The note's lesson (section 3.6): q_acc 100x too large keeps mean NIS near 1 but drops
    # the ANEES well below its band.
    n_runs = 20
    nees, nis = _nees_runs(AngleFusionParams(accel_psd_rad2_s3=(20.0 * DEG) ** 2), n_runs)
    lo, _ = stats.chi2.ppf([0.025, 0.975], 3 * n_runs) / n_runs
    assert nees.mean() < lo  # measured 1.76
    assert abs(nis.mean() - 1.0) < 0.05  # measured 0.975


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
        assert delay < 1.0  # measured 0.08-0.66 s; the note reports 0.2-4.7 s
        err = angle_error(out, truth)
        assert np.max(np.abs(err[(out.t_s > t0) & (out.t_s < t0 + 20.0)])) < 0.5 * DEG


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_fallback_after_permanent_loss_stays_within_half_a_degree(seed):
    # Primary lost for good at 60 s; 120 s on gyro difference + alignment events.
    truth, streams, rng = scenario(300 + seed, 180.0)
    t0 = 60.0
    out, fus = run(inject(streams, "dropout", t0))
    after = out.t_s > t0
    err = angle_error(out, truth)[after]
    assert np.max(np.abs(err)) < 0.5 * DEG  # measured 0.10-0.19 deg over 60 s
    assert np.mean(np.abs(err) < 3.0 * out.angle_sigma_rad[after]) > 0.99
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


def test_compiled_path_equals_filterpy_reference():
    truth, streams, rng = scenario(7, 120.0)
    s = inject(streams, "noise", 15.0, rng, sigma_rad=1.0 * DEG, duration_s=2.0)
    s = inject(s, "dropout", 30.0, duration_s=0.5)
    s = inject(s, "stuck", 45.0, duration_s=5.0)
    s = inject(s, "jump", 70.0, offset_rad=1.0 * DEG, duration_s=8.0)
    s = inject(s, "drift", 100.0, rate_radps=0.1 * DEG)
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


# ---------------------------------------------------------------------------------------------
# Streaming contract


_WITH_FIXTURE = {"deadline": None, "suppress_health_check": [HealthCheck.function_scoped_fixture]}


def _stream_30s():
    truth, streams, rng = scenario(31, 30.0)
    s = inject(streams, "noise", 8.0, rng, sigma_rad=2.0 * DEG, duration_s=1.0)
    s = inject(s, "dropout", 20.0, duration_s=0.3)
    whole, _ = run(s)
    assert whole.event_t_s.size >= 3  # the state machine is exercised across cuts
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
        batches.append(
            {
                "angle_t_s": s.angle_t_s[sa],
                "angle_rad": s.angle_rad[sa],
                "gyro_t_s": s.gyro_t_s[sg],
                "omega1_radps": s.omega1_radps[sg],
                "omega2_radps": s.omega2_radps[sg],
                "alignment_t_s": s.alignment_t_s[se],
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
    parts = [fus.process(b) for b in _cut_batches(s, cuts, jit)]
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
        parts.append(fus.process(b))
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
    head = fus.process(first)
    state = _roundtrip_through_npz(fus.state_dict(), tmp_path)
    restored = AngleFusion.from_state_dict(state)
    tail = FusionOutput.concatenate([restored.process(second), restored.flush()])
    assert_outputs_equal(FusionOutput.concatenate([head, tail]), whole)  # bit-exact


def test_checkpoint_of_the_compiled_path_continues_in_the_filterpy_reference(tmp_path):
    s, whole = _stream_30s()
    first, second = _cut_batches(s, [24.0], [(0.005, 0.0)])
    fus = AngleFusion()
    head = fus.process(first)
    state = _roundtrip_through_npz(fus.state_dict(), tmp_path)
    restored = AngleFusion.from_state_dict(state, backend="filterpy")
    tail = FusionOutput.concatenate([restored.process(second), restored.flush()])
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
    fus.process(b)
    out = fus.process({"angle_t_s": [1.0], "angle_rad": [0.0]})  # long processed
    assert len(out) == 0
    assert fus.counters["late_samples"] == 1
