"""Tests of articulation.signal.displacement and articulation.signal.bands.

Reference cases are analytic (x = X sin ωt gives a = -Xω² sin ωt, paper eq 29), independent
re-derivations (direct sums, SciPy filters), Monte-Carlo statistics with stated tolerances, and
hypothesis properties for the streaming contract (chunk invariance, checkpoint/restore).
"""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from articulation.errors import DataError, DimensionError, ParameterError, StateError
from articulation.signal import bands
from articulation.signal.displacement import (
    DisplacementEstimator,
    DisplacementParams,
    DisplacementWindows,
    choose_decimation,
    double_integrate,
    estimate_displacement,
    gain_ratio_from_sums,
    pair_gain_ratio,
    tone_displacement_m,
)
from articulation.signal.displacement.kernel import _pair_block_kernel
from articulation.units import g_to_mps2

FS_HZ = 1000.0
#: ADXL355-class noise density (research note section 1.8), per sensor.
NOISE_DENSITY_MPS2_RTHZ = g_to_mps2(25e-6)


def omega(f_hz):
    return 2.0 * np.pi * f_hz


def pair_record(
    duration_s,
    x_m,
    f_hz,
    *,
    gain_b=1.0,
    common_mps2=0.5,
    common_at_member_mps2=0.0,
    noise_density=NOISE_DENSITY_MPS2_RTHZ,
    rng=None,
    phase_rad=0.3,
):
    """Accelerations of sensors A and B for a relative motion x = X·sin(ωt + φ) per axis.

    ``x_m`` and ``f_hz`` are per-axis arrays (or scalars). The common mode is a large body-band
    motion (0.7 and 2.3 Hz) plus optional vibration at the member frequency, the same on both
    sides; each sensor has its own offset and white noise of the given density (m/s²/√Hz).
    Returns (t_s, acc_a, acc_b) with shapes (n,), (n, n_axes), (n, n_axes).
    """
    x = np.atleast_1d(np.asarray(x_m, dtype=float))
    f = np.broadcast_to(np.atleast_1d(np.asarray(f_hz, dtype=float)), x.shape)
    n = int(round(duration_s * FS_HZ))
    t = np.arange(n) / FS_HZ
    body = common_mps2 * (np.sin(omega(0.7) * t + 0.4) + 0.4 * np.sin(omega(2.3) * t + 1.1))
    common = body[:, None] + common_at_member_mps2 * np.sin(omega(f) * t[:, None] + phase_rad)
    relative = -x * omega(f) ** 2 * np.sin(omega(f) * t[:, None] + phase_rad)
    acc_a = common + 0.02
    acc_b = gain_b * (common + relative) - 0.03
    if noise_density > 0.0:
        rng = np.random.default_rng(0) if rng is None else rng
        sigma = noise_density * math.sqrt(FS_HZ / 2.0)  # white up to Nyquist
        acc_a = acc_a + sigma * rng.standard_normal(acc_a.shape)
        acc_b = acc_b + sigma * rng.standard_normal(acc_b.shape)
    return t, acc_a, acc_b


def assert_windows_equal(expected, actual, rtol=0.0):
    assert expected.n_windows == actual.n_windows
    for field in dataclasses.fields(DisplacementWindows):
        x, y = getattr(expected, field.name), getattr(actual, field.name)
        if rtol == 0.0 or x.dtype == bool:
            np.testing.assert_array_equal(x, y, err_msg=field.name)
        else:
            np.testing.assert_allclose(x, y, rtol=rtol, atol=0.0, err_msg=field.name)


# -- eq 29 and band helpers ----------------------------------------------------------------------


def test_tone_displacement_is_acceleration_over_omega_squared():
    # 1 m/s² at 1/(2π) Hz is 1 m; at 15 Hz a 0.1 mm motion needs 0.888 m/s².
    assert tone_displacement_m(1.0, 1.0 / (2.0 * np.pi)) == pytest.approx(1.0, rel=1e-15)
    assert tone_displacement_m(1e-4 * omega(15.0) ** 2, 15.0) == pytest.approx(1e-4, rel=1e-14)
    with pytest.raises(ParameterError, match="frequency_hz"):
        tone_displacement_m(1.0, 0.0)


def test_sos_response_matches_scipy_freqz():
    sos = bands.bandpass_sos(9.75, 20.25, FS_HZ, 2)
    f = np.linspace(0.0, 499.0, 97)
    _, h_ref = signal.sosfreqz(sos, worN=f, fs=FS_HZ)
    np.testing.assert_allclose(bands.sos_response(sos, f, FS_HZ), h_ref, rtol=1e-12, atol=1e-15)


def test_block_mean_gain_matches_boxcar_fir():
    f = np.linspace(0.0, 450.0, 61)
    _, h_ref = signal.freqz(np.full(8, 1.0 / 8), worN=f, fs=FS_HZ)
    np.testing.assert_allclose(bands.block_mean_gain(f, FS_HZ, 8), np.abs(h_ref), atol=1e-12)


def test_double_integrator_is_minus_one_over_omega_squared_above_corner():
    sos = bands.double_integrator_sos(0.5, FS_HZ, 4)
    f = np.array([3.0, 7.0, 15.0, 25.0, 40.0, 80.0])
    h = bands.sos_response(sos, f, FS_HZ)
    # Independent closed forms: digital (pre-warped) Butterworth high-pass of order 4, and the
    # Numerov integrator Δt²(10 + 2cos θ)/(48 sin²(θ/2)) at θ = ωΔt.
    theta = omega(f) / FS_HZ
    hp = 1.0 / np.sqrt(1.0 + (np.tan(np.pi * 0.5 / FS_HZ) / np.tan(theta / 2.0)) ** 8)
    numerov = theta**2 * (10.0 + 2.0 * np.cos(theta)) / (48.0 * np.sin(theta / 2.0) ** 2)
    np.testing.assert_allclose(np.abs(h) * omega(f) ** 2, hp * numerov, rtol=1e-9)
    # ... which is 1/ω² to (ωΔt)⁴/240: 3e-4 at 80 Hz, 2e-5 at 40 Hz (1 kHz sampling).
    np.testing.assert_allclose(numerov, 1.0 + theta**4 / 240.0, rtol=1e-5)
    assert np.all(np.abs(numerov - 1.0) < 3e-4)
    # Anti-phase with the acceleration (x = -a/ω²), up to the high-pass phase lead.
    assert np.all(h.real < 0.0)


def test_double_integration_rejects_offset_and_drift():
    n = int(60 * FS_HZ)
    t = np.arange(n) / FS_HZ
    acc = 0.2 + 0.003 * t  # a 20 mg offset drifting: ½·b·t² would be metres
    x, _ = double_integrate(acc[:, None], FS_HZ, highpass_hz=0.5, order=4)
    assert np.max(np.abs(x[-10_000:])) < 1e-9


def test_double_integration_chunked_equals_whole():
    rng = np.random.default_rng(1)
    acc = rng.standard_normal((5000, 2))
    whole, _ = double_integrate(acc, FS_HZ)
    first, zf = double_integrate(acc[:1234], FS_HZ)
    second, _ = double_integrate(acc[1234:], FS_HZ, zi=zf)
    np.testing.assert_array_equal(np.concatenate([first, second]), whole)


@settings(max_examples=25, deadline=None)
@given(k=st.integers(5, 40), delta=st.floats(0.0, 0.499))
def test_hann_ratio_interpolation_recovers_tone_offset(k, delta):
    n = 256
    x = np.cos(2.0 * np.pi * (k + delta) * np.arange(n) / n + 0.7)
    mag = np.abs(np.fft.rfft(x * bands.periodic_hann(n)))
    peak = int(np.argmax(mag))
    neighbour = max(mag[peak - 1], mag[peak + 1])
    offset = bands.hann_peak_offset_bins(mag[peak], neighbour)
    estimate = peak + (offset if mag[peak + 1] >= mag[peak - 1] else -offset)
    assert estimate == pytest.approx(k + delta, abs=2e-3)


def test_demodulate_equals_direct_sum_and_tone_amplitude():
    rng = np.random.default_rng(2)
    n, fs = 250, 125.0
    taper = bands.periodic_hann(n)
    windows = rng.standard_normal((2, 3, n))
    f = np.array([12.3, 15.0, 17.77])
    ref = np.sum(windows * taper * np.exp(-2j * np.pi * f[:, None] * np.arange(n) / fs), axis=-1)
    np.testing.assert_allclose(bands.demodulate(windows, f, fs, taper), ref, rtol=1e-12)
    tone = 0.37 * np.sin(2.0 * np.pi * 15.3 * np.arange(n) / fs + 1.0)
    y = bands.demodulate(tone, 15.3, fs, taper)
    assert 2.0 * abs(y) / taper.sum() == pytest.approx(0.37, rel=1e-4)


def test_band_helpers_reject_bad_arguments():
    with pytest.raises(ParameterError, match="f_lo_hz"):
        bands.bandpass_sos(20.0, 10.0, FS_HZ)
    with pytest.raises(ParameterError, match="order"):
        bands.double_integrator_sos(0.5, FS_HZ, order=2)
    with pytest.raises(ParameterError, match="fs_hz"):
        bands.band_sos(0.1, 3.0, -1.0)
    with pytest.raises(DimensionError, match="taper"):
        bands.demodulate(np.zeros((2, 10)), 1.0, 10.0, np.ones(9))


def test_fused_kernel_equals_scipy_reference():
    """The compiled per-sample stage against sosfilt and NumPy block and hop reductions."""
    est = DisplacementEstimator([15.0, 20.0], FS_HZ)
    d, hop = est.decimation, est._hop_blocks
    rng = np.random.default_rng(3)
    pair = rng.standard_normal((4, 3 * hop * d))
    zi_fast = rng.standard_normal(est._zi_fast.shape) * 1e-3
    zi_fast[:, :, est._plan.sos.shape[1] :] = 0.0  # identity padding sections carry no state
    zi_cm = np.zeros((est._sos_cm.shape[0], 4, 2))
    bp_out = np.empty((2, 2, pair.shape[1] // d))
    hop_out = np.empty((3, 6, 2))
    sos_fb = bands.double_integrator_sos(0.5, FS_HZ, 4)  # unpadded, built independently
    n_bp = est._plan.sos.shape[1]
    expected = []
    for i in range(2):
        x_a, x_b = pair[i], pair[2 + i]
        bp_a = signal.sosfilt(est._plan.sos[i], x_a, zi=zi_fast[i, 0, :n_bp])[0]
        bp_b = signal.sosfilt(est._plan.sos[i], x_b, zi=zi_fast[i, 1, :n_bp])[0]
        fb_a = signal.sosfilt(sos_fb, x_a, zi=zi_fast[i, 2, : sos_fb.shape[0]])[0]
        fb_b = signal.sosfilt(sos_fb, x_b, zi=zi_fast[i, 3, : sos_fb.shape[0]])[0]
        expected.append((bp_a, bp_b, fb_a, fb_b))
    _pair_block_kernel(
        pair,
        d,
        hop,
        0,
        est._sos_fast,
        zi_fast,
        est._sos_cm,
        zi_cm,
        np.zeros((6, 2)),
        bp_out,
        hop_out,
    )
    cm = signal.sosfilt(est._sos_cm, pair.reshape(4, -1, d).mean(axis=2), axis=-1)
    for i, (bp_a, bp_b, fb_a, fb_b) in enumerate(expected):
        np.testing.assert_allclose(
            bp_out[0, i], (bp_b - bp_a).reshape(-1, d).mean(1), rtol=1e-9, atol=1e-13
        )
        np.testing.assert_allclose(bp_out[1, i], bp_b.reshape(-1, d).mean(1), rtol=1e-9, atol=1e-13)
        fd = fb_b - fb_a
        ca, cb = cm[i].reshape(3, hop), cm[2 + i].reshape(3, hop)
        expected_hops = np.stack(
            [
                (ca * ca).sum(1),
                (ca * cb).sum(1),
                (cb * cb).sum(1),
                (fd * fd).reshape(3, -1).sum(1),
                (fd * fb_b).reshape(3, -1).sum(1),
                (fb_b * fb_b).reshape(3, -1).sum(1),
            ],
            axis=1,
        )
        np.testing.assert_allclose(hop_out[:, :, i], expected_hops, rtol=1e-9, atol=1e-20)


# -- gain calibration ----------------------------------------------------------------------------


def test_gain_ratio_from_sums_exact_fit_and_no_data():
    k, sigma = gain_ratio_from_sums(4.0, 4.04, 4.04 * 1.01, 1000.0, 2.9, 125.0, 0.05)
    assert k == pytest.approx(1.01, rel=1e-14) and sigma == 0.0
    k, sigma = gain_ratio_from_sums(0.0, 0.0, 0.0, 0.0, 2.9, 125.0, 0.05)
    assert k == 1.0 and sigma == 0.05


def test_pair_gain_ratio_batch_recovers_mismatch():
    _, acc_a, acc_b = pair_record(60.0, 0.0, 15.0, gain_b=1.01, rng=np.random.default_rng(4))
    k, sigma = pair_gain_ratio(acc_a, acc_b, FS_HZ)
    # σ_k ≈ 1.1e-4 here: the cm-band noise (2·N²·B) over Σa² of 60 s of body motion.
    assert 0.0 < sigma[0] < 3e-4
    assert abs(k[0] - 1.01) < 4.0 * sigma[0]


def test_gain_mismatch_is_estimated_and_removed():
    """1 % mismatch with member-band vibration on both sides (3 m/s² common at f_n)."""
    x_m, f_hz = 1e-4, 15.0
    _, acc_a, acc_b = pair_record(40.0, x_m, f_hz, gain_b=1.01, common_at_member_mps2=3.0)
    calibrated = estimate_displacement(acc_a, acc_b, f_hz, FS_HZ)
    raw = estimate_displacement(acc_a, acc_b, f_hz, FS_HZ, DisplacementParams(calibrate_gain=False))
    late = calibrated.t_s > 20.0  # after the regression has started (about 13 s) and converged
    k = calibrated.gain_ratio[late, 0]
    assert np.all(np.abs(k - 1.01) < 5e-4)
    assert np.all(np.abs(k - 1.01) < 3.0 * calibrated.gain_sigma[late, 0])
    assert np.all(calibrated.gain_sigma[late, 0] < 5e-4)
    error_calibrated = np.abs(calibrated.amplitude_m[late, 0] / x_m - 1.0)
    error_raw = np.abs(raw.amplitude_m[late, 0] / x_m - 1.0)
    # Uncorrected: 1 % of (3 - 0.89) m/s² against 0.89 m/s² of relative acceleration, ≈ 2.4 %.
    assert np.all(error_raw > 0.02)
    assert np.all(error_calibrated < 2e-3)
    # Full band: the 1 % leaks 1 % of the ~26 mm common-mode body displacement. Calibrated,
    # what remains is the integrated sensor noise (about 13 µm RMS for the pair at a 0.5 Hz
    # corner, research note section 2.3) added in power to the 71 µm RMS of the motion.
    rms_true = x_m / math.sqrt(2.0)
    assert np.all(raw.fullband_rms_m[late, 0] > 2.0 * rms_true)
    assert np.all(np.abs(calibrated.fullband_rms_m[late, 0] / rms_true - 1.0) < 0.1)
    # Before calibration starts the prior is used and reported.
    early = calibrated.t_s < 10.0
    np.testing.assert_array_equal(calibrated.gain_ratio[early, 0], 1.0)
    np.testing.assert_array_equal(calibrated.gain_sigma[early, 0], 0.05)


# -- tone estimate -------------------------------------------------------------------------------


def test_known_sinusoid_recovered_within_one_percent():
    x_m, f_hz = 1e-4, 15.0
    _, acc_a, acc_b = pair_record(30.0, x_m, f_hz)
    rows = estimate_displacement(acc_a, acc_b, f_hz, FS_HZ)
    assert rows.n_windows == 29
    np.testing.assert_allclose(rows.t_s, np.arange(2.0, 31.0))
    assert not rows.valid[0, 0] and rows.valid[1:, 0].all()  # first window holds the transient
    ok = rows.valid[:, 0]
    np.testing.assert_allclose(rows.amplitude_m[ok, 0], x_m, rtol=0.01)
    np.testing.assert_allclose(rows.band_amplitude_m[ok, 0], x_m, rtol=0.01)
    np.testing.assert_allclose(rows.frequency_hz[ok, 0], f_hz, atol=0.01)
    # The stated uncertainty covers the error. Until the gain regression starts (about 13 s)
    # it is dominated by the 5 % gain prior times the B-side amplitude (here all of it); once
    # calibrated, by noise and gain terms well under 1 %.
    err = np.abs(rows.amplitude_m[ok, 0] - x_m)
    assert np.all(err < 4.0 * rows.sigma_m[ok, 0])
    prior = rows.t_s < 13.0
    np.testing.assert_allclose(rows.sigma_m[prior & ok, 0], 0.05 * x_m, rtol=0.02)
    assert np.all(rows.sigma_m[rows.t_s > 16.0, 0] < 0.005 * x_m)


def test_frequency_offset_is_tracked_and_nominal_omega_would_be_21_percent_off():
    f_nominal, x_m = 15.0, 1e-4
    f_true = 1.1 * f_nominal
    _, acc_a, acc_b = pair_record(20.0, x_m, f_true)
    rows = estimate_displacement(acc_a, acc_b, f_nominal, FS_HZ)
    ok = rows.valid[:, 0]
    assert ok.sum() >= 15
    np.testing.assert_allclose(rows.frequency_hz[ok, 0], f_true, atol=0.02)
    np.testing.assert_allclose(rows.amplitude_m[ok, 0], x_m, rtol=0.01)
    # The same acceleration amplitude divided by the nominal ω² instead: (1.1)² = 1.21.
    acc_amplitude = rows.amplitude_m[ok, 0] * omega(rows.frequency_hz[ok, 0]) ** 2
    naive = acc_amplitude / omega(f_nominal) ** 2
    np.testing.assert_allclose(naive / x_m, 1.21, rtol=0.01)


@pytest.mark.slow
def test_uncertainty_is_calibrated_over_noise_seeds():
    """|error|/σ behaves like a unit normal: 400 independent records as 400 axes of one run.

    Tone at a random frequency within ±10 % of f_n (all in-bin offsets), noise set for a 5 %
    relative noise. Tolerances: 68.3 % ± 5 % within 1σ (binomial 1σ ≈ 1.6 % for ~900
    non-overlapping windows), 95.4 % − 3 % within 2σ, mean of z within ±0.1.
    """
    rng = np.random.default_rng(5)
    n_seeds, x_m, f_n = 400, 1e-4, 15.0
    f_true = f_n * (1.0 + rng.uniform(-0.1, 0.1, n_seeds))
    acc_amplitude = x_m * omega(f_true) ** 2
    window_s = 2.0
    # σ_A = √(1.5·S/T) for the Hann lock-in; S = 2·N² for the difference of two sensors.
    density = 0.05 * acc_amplitude * math.sqrt(window_s / 1.5) / math.sqrt(2.0)
    n = int(10.0 * FS_HZ)
    t = np.arange(n) / FS_HZ
    phase = rng.uniform(0.0, 2.0 * np.pi, n_seeds)
    sigma = density * math.sqrt(FS_HZ / 2.0)
    acc_a = 0.3 * np.sin(omega(0.9) * t)[:, None] + sigma * rng.standard_normal((n, n_seeds))
    acc_b = (
        acc_a
        - sigma * rng.standard_normal((n, n_seeds))
        + sigma * rng.standard_normal((n, n_seeds))
        - acc_amplitude * np.sin(omega(f_true) * t[:, None] + phase)
    )
    params = DisplacementParams(calibrate_gain=False, gain_prior_sigma=1e-12)
    rows = estimate_displacement(acc_a, acc_b, np.full(n_seeds, f_n), FS_HZ, params)
    take = slice(1, None, 2)  # non-overlapping windows after the first
    z = ((rows.amplitude_m[take] - x_m) / rows.sigma_m[take]).ravel()
    assert z.size >= 1500
    assert 0.633 < np.mean(np.abs(z) < 1.0) < 0.733
    assert np.mean(np.abs(z) < 2.0) > 0.924
    assert abs(np.mean(z)) < 0.1
    # The frequency error is a small part: relative spread of f about C·(σ_A/A)/(T·f).
    f_err = rows.frequency_hz[take] - f_true[None, :]
    assert np.std(f_err) < 0.05


def test_dual_axis_members_are_independent():
    x_m = np.array([1e-4, 4e-5])
    f_hz = np.array([12.0, 18.0])
    _, acc_a, acc_b = pair_record(20.0, x_m, f_hz)
    both = estimate_displacement(acc_a, acc_b, f_hz, FS_HZ)
    assert both.valid[1:].all()
    np.testing.assert_allclose(both.amplitude_m[1:], np.broadcast_to(x_m, (18, 2)), rtol=0.01)
    np.testing.assert_allclose(both.frequency_hz[1:], np.broadcast_to(f_hz, (18, 2)), atol=0.01)
    # Replace axis 1 by something else entirely: axis 0 must not change by a single bit.
    _, other_a, other_b = pair_record(20.0, [1e-4, 0.0], f_hz, rng=np.random.default_rng(9))
    acc_a2, acc_b2 = acc_a.copy(), acc_b.copy()
    acc_a2[:, 1], acc_b2[:, 1] = other_a[:, 1] * 3.0, other_b[:, 1]
    changed = estimate_displacement(acc_a2, acc_b2, f_hz, FS_HZ)
    for field in dataclasses.fields(DisplacementWindows):
        if field.name != "t_s":
            np.testing.assert_array_equal(
                getattr(changed, field.name)[:, 0],
                getattr(both, field.name)[:, 0],
                err_msg=field.name,
            )
    assert not np.array_equal(changed.amplitude_m[:, 1], both.amplitude_m[:, 1])


def test_zero_relative_motion_is_noise_floor_and_invalid():
    # 20 axes of pure noise (plus common mode) against one analytic noise floor.
    n_axes = 20
    _, acc_a, acc_b = pair_record(20.0, np.zeros(n_axes), 15.0, rng=np.random.default_rng(6))
    rows = estimate_displacement(acc_a, acc_b, np.full(n_axes, 15.0), FS_HZ)
    assert not rows.valid.any()
    assert np.all(rows.snr < DisplacementParams().min_snr)
    # Analytic noise-only amplitude: σ_A = √(1.5·S/T), S = 2·N² (two sensors), X = A/ω².
    sigma_a = math.sqrt(1.5 * 2.0 * NOISE_DENSITY_MPS2_RTHZ**2 / 2.0)
    ratio = rows.amplitude_m * omega(rows.frequency_hz) ** 2 / sigma_a
    # The peak is the largest of ~15 search bins of Rayleigh(σ_A) noise: mean about 2.5 σ_A.
    assert 1.5 < np.mean(ratio) < 3.5
    assert np.max(ratio) < 6.0
    # The estimated σ is the analytic noise floor (to the scatter of a ~14-bin floor estimate).
    sigma_acc = rows.sigma_m * omega(rows.frequency_hz) ** 2
    assert 0.85 < np.median(sigma_acc) / sigma_a < 1.15
    # Noise alone: the tone-to-floor ratio of the largest search bin has a median near 4.
    assert 2.0 < np.median(rows.snr) < 6.0


# -- full band -----------------------------------------------------------------------------------


def test_fullband_rms_of_multitone_matches_analytic_and_differs_from_tone():
    # Tones at whole Hz: every window of 2 s holds whole periods, so the window RMS of the
    # displacement is exactly sqrt(Σ X²/2) (no cross terms).
    f_tones = np.array([2.0, 6.0, 15.0, 25.0])
    x_tones = np.array([3e-4, 1e-4, 5e-5, 2e-5])
    n = int(30 * FS_HZ)
    t = np.arange(n) / FS_HZ
    phases = np.array([0.1, 1.2, 2.3, 0.4])
    relative = -np.sum(
        x_tones * omega(f_tones) ** 2 * np.sin(omega(f_tones) * t[:, None] + phases), axis=1
    )
    common = 0.5 * np.sin(omega(0.7) * t)
    acc_a = (common + 0.05)[:, None]
    acc_b = (common + relative - 0.02)[:, None]
    params = DisplacementParams(calibrate_gain=False)
    rows = estimate_displacement(acc_a, acc_b, 15.0, FS_HZ, params)
    settled = rows.t_s >= 12.0  # full-band high-pass (0.5 Hz) transient gone
    rms_true = math.sqrt(np.sum(x_tones**2) / 2.0)
    np.testing.assert_allclose(rows.fullband_rms_m[settled, 0], rms_true, rtol=5e-3)
    # The tone estimate sees only the 15 Hz component, the full band sees them all.
    np.testing.assert_allclose(rows.amplitude_m[settled, 0], x_tones[2], rtol=0.01)
    assert np.all(math.sqrt(2.0) * rows.fullband_rms_m[settled, 0] > 6.0 * x_tones[2])


# -- streaming contract --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def stream():
    x_m = np.array([1e-4, 5e-5])
    _, acc_a, acc_b = pair_record(
        24.0, x_m, [12.5, 18.3], gain_b=1.005, rng=np.random.default_rng(7)
    )
    whole = estimate_displacement(acc_a, acc_b, [12.0, 18.0], FS_HZ)
    return acc_a, acc_b, whole


@settings(max_examples=15, deadline=None)
@given(cuts=st.lists(st.integers(0, 24_000), min_size=1, max_size=8))
def test_chunk_invariance(stream, cuts):
    acc_a, acc_b, whole = stream
    edges = [0, *sorted(cuts), acc_a.shape[0]]
    est = DisplacementEstimator([12.0, 18.0], FS_HZ)
    parts = [est.process(s, acc_a[s:e], acc_b[s:e]) for s, e in itertools.pairwise(edges)]
    assert_windows_equal(whole, DisplacementWindows.concatenate(parts))


@settings(max_examples=15, deadline=None)
@given(split=st.integers(0, 24_000), first_cut=st.integers(0, 24_000))
def test_checkpoint_restore_continues_exactly(stream, split, first_cut):
    acc_a, acc_b, whole = stream
    first_cut = min(first_cut, split)
    est = DisplacementEstimator([12.0, 18.0], FS_HZ)
    parts = [
        est.process(0, acc_a[:first_cut], acc_b[:first_cut]),
        est.process(first_cut, acc_a[first_cut:split], acc_b[first_cut:split]),
    ]
    state = est.state_dict()
    _assert_plain(state)
    restored = DisplacementEstimator.from_state_dict(state)
    parts.append(restored.process(split, acc_a[split:], acc_b[split:]))
    assert_windows_equal(whole, DisplacementWindows.concatenate(parts))
    # restored with the configuration given, a checkpoint of before the k0 argument (it held
    # the estimator's t0_s), and the original carrying on, agree too.
    fresh = DisplacementEstimator.from_state_dict(state, [12.0, 18.0], FS_HZ, DisplacementParams())
    old = DisplacementEstimator.from_state_dict({**state, "t0_s": 0.0})
    tail = est.process(split, acc_a[split:], acc_b[split:])
    assert_windows_equal(fresh.process(split, acc_a[split:], acc_b[split:]), tail)
    assert_windows_equal(old.process(split, acc_a[split:], acc_b[split:]), tail)


def _assert_plain(value):
    if isinstance(value, dict):
        for key, item in value.items():
            assert isinstance(key, str)
            _assert_plain(item)
    elif isinstance(value, list):
        for item in value:
            _assert_plain(item)
    else:
        assert isinstance(value, (int, float, str, bool, np.ndarray)), type(value)
        if isinstance(value, np.ndarray):
            assert value.dtype.kind in "fib"


def test_checkpoint_of_other_configuration_is_refused():
    est = DisplacementEstimator(15.0, FS_HZ)
    est.process(0, np.zeros(3000), np.zeros(3000))
    state = est.state_dict()
    with pytest.raises(StateError, match="f_nominal_hz"):
        DisplacementEstimator.from_state_dict(state, 20.0, FS_HZ)
    with pytest.raises(StateError, match="fs_hz"):
        DisplacementEstimator.from_state_dict(state, fs_hz=2 * FS_HZ)
    with pytest.raises(StateError, match="params"):
        DisplacementEstimator.from_state_dict(state, params=DisplacementParams(window_s=4.0))
    broken = dict(state, n_total=state["n_total"] + 1)
    with pytest.raises(StateError, match="inconsistent"):
        DisplacementEstimator.from_state_dict(broken, 15.0, FS_HZ)
    with pytest.raises(StateError, match="format"):
        DisplacementEstimator.from_state_dict({"format": "something else"})


# -- configuration and input validation ----------------------------------------------------------


def test_decimation_choice_respects_alias_margin_and_hop():
    params = DisplacementParams()
    assert choose_decimation(np.array([15.0]), FS_HZ, params) == 8  # 125 Hz ≥ 6·20.25 Hz
    assert choose_decimation(np.array([15.0, 25.0]), FS_HZ, params) == 4  # 250 ≥ 6·33.75
    with pytest.raises(ParameterError, match="decimation"):
        choose_decimation(np.array([15.0]), FS_HZ, DisplacementParams(decimation=3))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"window_s": -1.0}, "window_s"),
        ({"overlap": 1.0}, "overlap"),
        ({"search_halfwidth": 0.4}, "bandpass_halfwidth"),
        ({"fullband_order": 2}, "fullband_order"),
        ({"common_mode_lo_hz": 5.0}, "common_mode"),
        ({"bandpass_order": 0}, "bandpass_order"),
        ({"decimation": -1}, "decimation"),
    ],
)
def test_bad_parameters_raise(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        DisplacementParams(**kwargs)


def test_bad_configurations_raise():
    with pytest.raises(ParameterError, match="whole number of hops"):
        DisplacementEstimator(15.0, FS_HZ, DisplacementParams(overlap=0.3))
    with pytest.raises(ParameterError, match="member band"):
        DisplacementEstimator(4.0, FS_HZ)
    with pytest.raises(ParameterError, match="f_nominal_hz"):
        DisplacementEstimator([15.0, -1.0], FS_HZ)
    with pytest.raises(ParameterError, match="search band"):
        DisplacementEstimator(15.0, FS_HZ, DisplacementParams(window_s=0.2))


def test_bad_batches_raise():
    est = DisplacementEstimator([12.0, 18.0], FS_HZ)
    with pytest.raises(DimensionError, match="acc_a_mps2"):
        est.process(0, np.zeros(100), np.zeros(100))
    with pytest.raises(DimensionError, match="same shape"):
        est.process(0, np.zeros((100, 2)), np.zeros((99, 2)))
    bad = np.zeros((100, 2))
    bad[5, 1] = np.nan
    with pytest.raises(DataError, match="non-finite"):
        est.process(0, bad, np.zeros((100, 2)))
    with pytest.raises(DataError, match="real"):
        est.process(0, np.zeros((10, 2), dtype=complex), np.zeros((10, 2)))
    assert est.process(0, np.zeros((0, 2)), np.zeros((0, 2))).n_windows == 0


def test_one_axis_accepts_vectors_and_k0_shifts_time():
    _, acc_a, acc_b = pair_record(6.0, 1e-4, 15.0)
    as_matrix = estimate_displacement(acc_a, acc_b, 15.0, FS_HZ)
    as_vector = estimate_displacement(acc_a[:, 0], acc_b[:, 0], 15.0, FS_HZ, k0=100_000)
    np.testing.assert_array_equal(as_vector.amplitude_m, as_matrix.amplitude_m)
    np.testing.assert_allclose(as_vector.t_s, as_matrix.t_s + 100_000 / FS_HZ)
    assert len(as_vector) == as_vector.n_windows == 5  # 2 s windows, 1 s hop, 6 s of data
    # windows lie on the grid of the batches' k0: a stream starting late, cut anywhere
    est = DisplacementEstimator(15.0, FS_HZ)
    parts = [est.process(100_000 + s, acc_a[s:e], acc_b[s:e]) for s, e in ((0, 2500), (2500, 6000))]
    np.testing.assert_array_equal(DisplacementWindows.concatenate(parts).t_s, as_vector.t_s)


def test_a_restarted_estimator_starts_afresh_with_the_same_configuration(stream):
    acc_a, acc_b, _ = stream
    params = DisplacementParams(overlap=0.0)
    est = DisplacementEstimator([12.0, 18.0], FS_HZ, params)
    est.process(0, acc_a[:7000], acc_b[:7000])
    fresh = est.restarted()
    assert (fresh.params, fresh.fs_hz, fresh.n_axes) == (params, FS_HZ, 2)
    assert fresh.state_dict()["n_total"] == 0
    # after a gap it is the estimator of a stream that begins there
    later = fresh.process(9000, acc_a[9000:], acc_b[9000:])
    assert_windows_equal(
        later,
        DisplacementEstimator([12.0, 18.0], FS_HZ, params).process(
            9000, acc_a[9000:], acc_b[9000:]
        ),
    )
    assert later.t_s[0] == pytest.approx(9.0 + params.window_s)
