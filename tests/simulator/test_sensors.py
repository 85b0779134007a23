"""Tests of the sensor error models (articulation.simulator.sensors).

Statistical checks state their tolerance next to the assertion; the seeds are fixed, so a pass is
reproducible, and the tolerances are several standard errors wide so that a correct model passes
for any seed while a wrong factor (sqrt(2), a percent read as a fraction, a missing term) fails.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.layout import NOISE_MODELS
from articulation.simulator import sensors as S
from articulation.units import RAD_PER_DEG, bar_to_pa, g_to_mps2


def ideal_accel(params, k):
    return S.AccelerometerInstance.ideal(k)


def allan_deviation(rate, fs_hz, m_list):
    """Overlapping Allan deviation of a rate series at tau = m / fs (independent re-derivation)."""
    theta = np.concatenate(([0.0], np.cumsum(rate) / fs_hz))
    out = []
    for m in m_list:
        tau = m / fs_hz
        d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
        out.append(math.sqrt(np.mean(d * d) / (2.0 * tau * tau)))
    return np.array(out)


# ------------------------------------------------------------------------------------------
# sampling the truth at channel timestamps
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("rate_hz", [1000.0, 4000.0, 200.0, 50.0, 1.0, 5000.0 / 3.0, 5000.0])
def test_sampling_matches_numpy_interp(rate_hz):
    fs = 5000.0
    rng = np.random.default_rng(3)
    truth = rng.standard_normal((20_000, 2))
    t = S.channel_times(0.0, 20_000 / fs, rate_hz)
    for latency, skew in [(0.0, 0.0), (2e-3, 3.3e-5), (0.0, -1.7e-4), (1e-2, 1e-2)]:
        got = S.sample_at_channel_times(truth, 0.0, fs, t, latency_s=latency, skew_s=skew)
        grid = np.arange(truth.shape[0]) / fs
        want = np.column_stack([np.interp(t - latency + skew, grid, truth[:, j]) for j in (0, 1)])
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
    one = S.sample_at_channel_times(truth[:, 0], 0.0, fs, t, latency_s=1e-3)
    np.testing.assert_allclose(one, np.interp(t - 1e-3, grid, truth[:, 0]), atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(
    ratio=st.sampled_from([1, 2, 5, 25, 100]),
    latency_s=st.floats(0.0, 0.05),
    skew_s=st.floats(-1e-3, 1e-3),
    t0_s=st.floats(-0.1, 0.1),
)
def test_sampling_of_a_ramp_is_exact(ratio, latency_s, skew_s, t0_s):
    # Linear interpolation reproduces a linear truth exactly, wherever the fast path cuts phases.
    fs = 1000.0
    t_truth = t0_s + np.arange(3000) / fs
    truth = 2.0 * t_truth - 1.0
    t = S.channel_times(0.2, 2.0, fs / ratio)
    got = S.sample_at_channel_times(truth, t0_s, fs, t, latency_s=latency_s, skew_s=skew_s)
    query = np.clip(t - latency_s + skew_s, t_truth[0], t_truth[-1])
    np.testing.assert_allclose(got, 2.0 * query - 1.0, atol=1e-9)


def test_per_sample_skew_jitter_is_interpolated():
    fs = 1000.0
    truth = np.arange(1000.0)  # value = index
    t = S.channel_times(0.1, 0.5, 100.0)
    jitter = np.linspace(-1e-3, 1e-3, t.size)
    got = S.sample_at_channel_times(truth, 0.0, fs, t, skew_s=jitter)
    np.testing.assert_allclose(got, (t + jitter) * fs, atol=1e-9)


# ------------------------------------------------------------------------------------------
# noise arithmetic and accelerometers
# ------------------------------------------------------------------------------------------


def test_lowpass_is_minus_3db_at_the_bandwidth():
    for bw, fs in [(250.0, 1000.0), (1000.0, 4000.0), (10.0, 1000.0)]:
        a = S.lowpass_coefficient(bw, fs)
        _, h = scipy.signal.freqz([1 - a], [1, -a], worN=[bw], fs=fs)
        assert abs(abs(h[0]) ** 2 - 0.5) < 1e-12
        # ENBW: numerical integral of |H|^2 over [0, fs/2]
        f, h = scipy.signal.freqz([1 - a], [1, -a], worN=200_001, fs=fs)
        enbw = np.trapezoid(np.abs(h) ** 2, f)
        assert S.equivalent_noise_bandwidth_hz(bw, fs) == pytest.approx(enbw, rel=1e-4)
    assert S.equivalent_noise_bandwidth_hz(None, 200.0) == 100.0


@pytest.mark.parametrize("model", ["accel_metalastik", "accel_bumper", "imu_accel"])
def test_accelerometer_noise_psd_and_sigma_match_the_density(model):
    params = S.default_sensor_params(model)
    fs = {"accel_metalastik": 1000.0, "accel_bumper": 4000.0, "imu_accel": 200.0}[model]
    if model == "imu_accel":  # 12-bit LSB would dominate; test the noise, not the ADC
        params = replace(params, adc_bits=24)
    n = 400_000
    t = np.arange(n) / fs
    y = S.measure_accelerometer(
        np.zeros((n, 2)), t, params, ideal_accel(params, 2), np.random.default_rng(11)
    )
    nd = params.noise_density_mps2_rthz
    # per-sample sigma = N sqrt(ENBW); standard error of a std over 4e5 samples ~ 0.1-0.5 %
    want_sigma = S.white_noise_sigma(nd, params.bandwidth_hz, fs)
    assert np.std(y, axis=0) == pytest.approx([want_sigma] * 2, rel=0.02)
    # one-sided PSD in the pass band equals N^2 (welch, 1024-sample segments: ~0.6 % scatter
    # per bin over ~780 averages; the mean over the band is tighter still)
    f, pxx = scipy.signal.welch(y, fs=fs, nperseg=1024, axis=0)
    band = (f > 2.0) & (f < (params.bandwidth_hz or fs / 2) / 5.0)
    assert np.mean(pxx[band], axis=0) == pytest.approx([nd**2] * 2, rel=0.03)
    if params.bandwidth_hz is not None:
        i = np.argmin(np.abs(f - params.bandwidth_hz))
        assert np.mean(pxx[i - 2 : i + 3], axis=0) / nd**2 == pytest.approx([0.5, 0.5], rel=0.06)


def test_accelerometer_chain_equals_an_independent_rederivation():
    # gain/misalignment matrix, offsets, tempco, numpy noise in (n, k) order, lfilter, rint, clip
    params = S.default_sensor_params("accel_metalastik")
    inst = S.draw_accelerometer_instance(params, np.random.default_rng(5), n_axes=2)
    fs, n = 1000.0, 5000
    t = np.arange(n) / fs
    rng = np.random.default_rng(1)
    truth = np.column_stack([3.0 * np.sin(2 * np.pi * 15 * t), 1.0 + np.cos(2 * np.pi * 3 * t)])
    temp = 25.0 + 20.0 * t / t[-1]
    got = S.measure_accelerometer(
        truth, t, params, inst, np.random.default_rng(1), temperature_degc=temp
    )
    d_t = (temp - params.reference_temperature_degc)[:, None]
    u = (truth @ inst.matrix.T) * (1.0 + np.array(inst.gain_tempco_per_k) * d_t)
    u += np.array(inst.offset_mps2) + np.array(inst.offset_tempco_mps2_per_k) * d_t
    u += params.noise_density_mps2_rthz * math.sqrt(fs / 2) * rng.standard_normal((n, 2))
    a = S.lowpass_coefficient(params.bandwidth_hz, fs)
    yf = scipy.signal.lfilter([1 - a], [1, -a], u, axis=0, zi=a * u[:1])[0]
    lsb = params.lsb_mps2
    want = np.clip(np.rint(yf / lsb) * lsb, -params.range_mps2, params.range_mps2)
    np.testing.assert_allclose(got, want, rtol=0, atol=1.001 * lsb)
    assert np.mean(got == want) > 0.99


def _two_step_from_series(series, weights, products, fs_truth, t, params, inst, seed, **kw):
    """The composition measure_accelerometer_from_series stands for: the terms summed in
    order in numpy, sampled with sample_at_channel_times, then measure_accelerometer."""
    terms = list(series) + [series[a] * series[b] for a, b in products]
    truth = np.zeros((series[0].size, weights.shape[0]))
    for r in range(weights.shape[0]):
        for s, term in enumerate(terms):
            if weights[r, s] != 0.0:
                truth[:, r] += weights[r, s] * term
    x = S.sample_at_channel_times(
        truth, 0.0, fs_truth, t, latency_s=params.latency_s, skew_s=inst.skew_s
    )
    return S.measure_accelerometer(x, t, params, inst, np.random.default_rng(seed), **kw)


@pytest.mark.parametrize(
    ("model", "rate_hz", "n_axes"),
    [
        ("accel_metalastik", 1000.0, 2),
        ("accel_bumper", 4000.0, 1),
        ("imu_accel", 200.0, 2),
        ("accel_mount", 1000.0, 1),
        ("accel_metalastik", 1000.0, 3),
    ],
)
def test_fused_accelerometer_equals_sampling_then_the_chain(model, rate_hz, n_axes):
    # Bit for bit, with the same generator state afterwards: one compiled pass stands for the
    # weighted sum, the sampler (latency, skew, clamped ends) and the error chain (three axes
    # take the general kernel). Products are the front-body packages' cos·base terms.
    fs = 1000.0
    rng = np.random.default_rng(4)
    m = 3001
    series = [np.cumsum(rng.standard_normal(m)) * 0.05 for _ in range(6)]
    products = [(4, 5), (0, 5)]
    weights = rng.standard_normal((n_axes, 8))
    weights[:, 2] = 0.0  # a series with no term of its own (a factor only)
    params = replace(S.default_sensor_params(model), latency_s=1.5e-3)
    inst = replace(
        S.draw_accelerometer_instance(params, np.random.default_rng(2), n_axes), skew_s=-4.2e-4
    )
    t = S.channel_times(0.0, (m - 1) / fs, rate_hz)
    temp = S.TemperatureTrace(np.arange(4.0), np.array([20.0, 21.0, 23.5, 24.0]))
    test = S.SelfTest(((0.5, 0.9),), 2.0)
    kw = {"temperature_degc": temp, "self_test": test, "fs_hz": rate_hz}
    r_fused = np.random.default_rng(11)
    got = S.measure_accelerometer_from_series(
        series, weights, 0.0, fs, t, params, inst, r_fused, products=products, **kw
    )
    want = _two_step_from_series(series, weights, products, fs, t, params, inst, 11, **kw)
    np.testing.assert_array_equal(got, want)
    r_ref = np.random.default_rng(11)
    r_ref.standard_normal((t.size, n_axes))
    assert r_fused.standard_normal() == r_ref.standard_normal()
    # the check can fail: another weight changes the readings
    other = weights.copy()
    other[0, 0] += 0.1
    assert not np.array_equal(
        got,
        S.measure_accelerometer_from_series(
            series,
            other,
            0.0,
            fs,
            t,
            params,
            inst,
            np.random.default_rng(11),
            products=products,
            **kw,
        ),
    )


@settings(max_examples=25, deadline=None)
@given(
    rate_hz=st.sampled_from([50.0, 200.0, 1000.0, 4000.0, 1000.0 / 3.0]),
    skew_s=st.floats(-2e-3, 2e-3),
    latency_s=st.floats(0.0, 5e-3),
    n_axes=st.sampled_from([1, 2]),
    jitter=st.booleans(),
)
def test_fused_accelerometer_equals_the_composition_for_any_grid(
    rate_hz, skew_s, latency_s, n_axes, jitter
):
    # irregular stamps (jitter) take the general kernel's positions; uniform ones the phases
    fs = 1000.0
    rng = np.random.default_rng(8)
    series = [rng.standard_normal(701) for _ in range(3)]
    weights = rng.standard_normal((n_axes, 3))
    params = replace(S.default_sensor_params("accel_metalastik"), latency_s=latency_s)
    inst = replace(S.AccelerometerInstance.ideal(n_axes), skew_s=skew_s)
    t = S.channel_times(0.0, 0.7, rate_hz)
    if jitter:
        t = t + 1e-7 * np.sin(np.arange(t.size))
    got = S.measure_accelerometer_from_series(
        series, weights, 0.0, fs, t, params, inst, np.random.default_rng(1), fs_hz=rate_hz
    )
    want = _two_step_from_series(series, weights, [], fs, t, params, inst, 1, fs_hz=rate_hz)
    np.testing.assert_array_equal(got, want)


def test_fused_accelerometer_rejects_bad_terms():
    params = S.default_sensor_params("accel_mount")
    inst = S.AccelerometerInstance.ideal(1)
    t = S.channel_times(0.0, 0.1, 1000.0)
    ok = [np.zeros(101)]
    rng = np.random.default_rng(0)
    with pytest.raises(DimensionError, match="series must hold"):
        S.measure_accelerometer_from_series(
            [np.zeros(101)] * 9, np.ones((1, 9)), 0.0, 1e3, t, params, inst, rng
        )
    with pytest.raises(DimensionError, match="weights must have shape"):
        S.measure_accelerometer_from_series(ok, np.ones((2, 1)), 0.0, 1e3, t, params, inst, rng)
    with pytest.raises(ParameterError, match="products"):
        S.measure_accelerometer_from_series(
            ok, np.ones((1, 2)), 0.0, 1e3, t, params, inst, rng, products=[(0, 3)]
        )
    with pytest.raises(DimensionError, match="one length"):
        S.measure_accelerometer_from_series(
            [np.zeros(101), np.zeros(100)], np.ones((1, 2)), 0.0, 1e3, t, params, inst, rng
        )
    bad = np.zeros(101)
    bad[50] = np.nan
    with pytest.raises(DataError, match="non-finite"):
        S.measure_accelerometer_from_series([bad], np.ones((1, 1)), 0.0, 1e3, t, params, inst, rng)


def test_quantisation_step_and_saturation_exactly_at_range():
    params = replace(S.default_sensor_params("accel_metalastik"), noise_density_mps2_rthz=0.0)
    lsb, rng_lim = params.lsb_mps2, params.range_mps2
    assert lsb == pytest.approx(2 * g_to_mps2(4.0) / 2**20)
    n = 20_001
    truth = np.linspace(-1.5 * rng_lim, 1.5 * rng_lim, n)
    y = S.measure_accelerometer(
        truth,
        np.arange(n) / 1000.0,
        replace(params, bandwidth_hz=None),
        ideal_accel(params, 1),
        np.random.default_rng(0),
    )[:, 0]
    codes = y / lsb
    np.testing.assert_allclose(codes, np.rint(codes), rtol=0, atol=1e-6)  # on the LSB grid
    assert y.max() == rng_lim and y.min() == -rng_lim
    inside = np.abs(truth) < rng_lim - lsb
    np.testing.assert_array_equal(y[truth >= rng_lim], rng_lim)
    np.testing.assert_array_equal(y[truth <= -rng_lim], -rng_lim)
    assert np.max(np.abs(y[inside] - truth[inside])) <= lsb / 2 * (1 + 1e-9)
    # a slow ramp steps by exactly one LSB
    small = np.linspace(0.0, 20 * lsb, 2001)
    ys = S.measure_accelerometer(
        small,
        np.arange(small.size) / 1000.0,
        replace(params, bandwidth_hz=None),
        ideal_accel(params, 1),
        np.random.default_rng(0),
    )[:, 0]
    np.testing.assert_allclose(np.unique(np.round(np.diff(np.unique(ys)) / lsb, 9)), [1.0])


def test_same_seed_same_streams_different_seed_different():
    params = S.default_sensor_params("accel_bearing")
    inst_a = S.draw_sensor_instance(params, S.instance_rng(7, "acc_bearing_front"), n_axes=2)
    inst_b = S.draw_sensor_instance(params, S.instance_rng(7, "acc_bearing_front"), n_axes=2)
    inst_c = S.draw_sensor_instance(params, S.instance_rng(7, "acc_bearing_rear"), n_axes=2)
    inst_d = S.draw_sensor_instance(params, S.instance_rng(8, "acc_bearing_front"), n_axes=2)
    assert inst_a == inst_b and inst_a != inst_c and inst_a != inst_d
    t = np.arange(2000) / 1000.0
    truth = np.zeros((2000, 2))

    def stream(seed):
        return S.measure_accelerometer(truth, t, params, inst_a, np.random.default_rng(seed))

    np.testing.assert_array_equal(stream(3), stream(3))
    assert not np.array_equal(stream(3), stream(4))
    gp = S.GyroParams()
    gi = S.draw_sensor_instance(gp, S.instance_rng(7, "imu_front"))
    g1 = S.measure_gyro(np.zeros(500), t[:500], gp, gi, np.random.default_rng(9))
    g2 = S.measure_gyro(np.zeros(500), t[:500], gp, gi, np.random.default_rng(9))
    np.testing.assert_array_equal(g1, g2)


def test_noise_draws_follow_the_generator_like_numpy():
    # The compiled chain consumes rng exactly like rng.standard_normal((n, k)): the generator is
    # left in the same state, so later draws of a run do not depend on how a sensor is coded.
    params = replace(S.default_sensor_params("accel_metalastik"), bandwidth_hz=None)
    r1, r2 = np.random.default_rng(21), np.random.default_rng(21)
    S.measure_accelerometer(
        np.zeros((300, 2)), np.arange(300) / 1e3, params, ideal_accel(params, 2), r1
    )
    r2.standard_normal((300, 2))
    assert r1.standard_normal() == r2.standard_normal()


def test_pair_gains_differ_by_the_mismatch_sigma_and_uncalibrated_pairs_by_root_two_gain_sigmas():
    params = S.default_sensor_params("accel_bearing")  # 0.5 % pair mismatch, 1 % common error
    rng = np.random.default_rng(123)
    pairs = [S.draw_accelerometer_pair(params, rng, n_axes=2) for _ in range(3000)]
    ga = np.array([a.gain for a, _ in pairs])
    gb = np.array([b.gain for _, b in pairs])
    rel = gb / ga - 1.0
    # sample std of 6000 draws: standard error ~0.9 %; allow 6 %
    assert np.std(rel) == pytest.approx(0.005, rel=0.06)
    assert abs(np.mean(rel)) < 4 * 0.005 / math.sqrt(rel.size)
    assert np.std(ga - 1.0) == pytest.approx(0.01, rel=0.06)
    # without pair calibration the two gains are independent: sqrt(2) x the gain sigma
    indep = replace(params, pair_gain_mismatch_sigma=None)
    pairs = [S.draw_accelerometer_pair(indep, rng, n_axes=1) for _ in range(3000)]
    rel = np.array([b.gain[0] / a.gain[0] - 1.0 for a, b in pairs])
    assert np.std(rel) == pytest.approx(math.sqrt(2) * 0.01, rel=0.06)


def test_misalignment_and_cross_axis_enter_through_the_sensing_matrix():
    params = replace(
        S.default_sensor_params("accel_metalastik"), noise_density_mps2_rthz=0.0, bandwidth_hz=None
    )
    mis = 0.01
    inst = S.AccelerometerInstance(
        (1.0, 1.0), ((0.0, 0.02), (0.0, 0.0)), mis, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)
    )
    y = S.measure_accelerometer(
        np.tile([1.0, 0.0], (10, 1)), np.arange(10) / 1e3, params, inst, np.random.default_rng(0)
    )
    # x axis sees cos(mis); y axis sees -sin(mis) of a pure x acceleration
    np.testing.assert_allclose(y[0], [math.cos(mis), -math.sin(mis)], atol=params.lsb_mps2)
    y = S.measure_accelerometer(
        np.tile([0.0, 1.0], (10, 1)), np.arange(10) / 1e3, params, inst, np.random.default_rng(0)
    )
    np.testing.assert_allclose(y[0], [math.sin(mis) + 0.02, math.cos(mis)], atol=params.lsb_mps2)


def test_offset_drifts_with_temperature():
    params = replace(S.default_sensor_params("accel_mount"), noise_density_mps2_rthz=0.0)
    inst = replace(
        S.AccelerometerInstance.ideal(1),
        offset_mps2=(0.05,),
        offset_tempco_mps2_per_k=(0.002,),
        gain_tempco_per_k=(1e-3,),
    )
    t = np.arange(1000) / 1000.0
    trace = S.TemperatureTrace(np.array([0.0, 1.0]), np.array([25.0, 45.0]))
    y = S.measure_accelerometer(
        np.full(1000, 2.0), t, params, inst, np.random.default_rng(0), temperature_degc=trace
    )[:, 0]
    d_t = 20.0 * t
    want = 2.0 * (1 + 1e-3 * d_t) + 0.05 + 0.002 * d_t
    # the one-pole filter lags a ramp by about a/(1-a) samples
    a = S.lowpass_coefficient(params.bandwidth_hz, 1000.0)
    lag = a / (1 - a) / 1000.0
    want_lagged = np.interp(t - lag, t, want)
    np.testing.assert_allclose(y[10:], want_lagged[10:], atol=2 * params.lsb_mps2 + 1e-9)


def test_self_test_shift_present_on_a_healthy_sensor():
    params = S.default_sensor_params("accel_metalastik")
    st_sched = S.SelfTest(((1.0, 2.0),), params.self_test_shift_mps2)
    t = np.arange(3000) / 1000.0
    y = S.measure_accelerometer(
        np.zeros((3000, 2)),
        t,
        params,
        ideal_accel(params, 2),
        np.random.default_rng(2),
        self_test=st_sched,
    )
    on = S.self_test_mask(t, st_sched.windows_s)
    assert on.sum() == 1000
    shift = y[on][20:].mean(axis=0) - y[~on][:900].mean(axis=0)  # skip the filter transient
    sigma = S.white_noise_sigma(params.noise_density_mps2_rthz, params.bandwidth_hz, 1000.0)
    np.testing.assert_allclose(shift, params.self_test_shift_mps2, atol=6 * sigma / math.sqrt(900))
    assert params.self_test_shift_mps2 == pytest.approx(g_to_mps2(0.25))


# ------------------------------------------------------------------------------------------
# gyro
# ------------------------------------------------------------------------------------------


def test_gyro_white_noise_allan_deviation_is_density_over_root_two_tau():
    params = replace(S.GyroParams(), bias_instability_radps=0.0, adc_bits=24)
    fs, n = 200.0, 200_000
    t = np.arange(n) / fs
    y = S.measure_gyro(np.zeros(n), t, params, S.GyroInstance(), np.random.default_rng(4))
    m = np.array([20, 50, 200])
    adev = allan_deviation(y, fs, m)
    # white rate noise of one-sided density N: sigma_A(tau) = N / sqrt(2 tau); clusters >= 500
    want = params.noise_density_radps_rthz / np.sqrt(2.0 * m / fs)
    np.testing.assert_allclose(adev, want, rtol=0.08)


def test_gyro_random_walk_bias_allan_deviation_grows_as_root_tau_over_three():
    k_rrw = 2e-4  # rad/s/sqrt(s)
    params = replace(
        S.GyroParams(),
        bias_model="random_walk",
        bias_random_walk_radps_rts=k_rrw,
        noise_density_radps_rthz=1e-7,
        adc_bits=32,
    )
    fs, n = 10.0, 200_000
    t = np.arange(n) / fs
    y = S.measure_gyro(np.zeros(n), t, params, S.GyroInstance(), np.random.default_rng(8))
    m = np.array([100, 300, 1000])  # tau = 10, 30, 100 s over 20000 s
    adev = allan_deviation(y, fs, m)
    want = k_rrw * np.sqrt(m / fs / 3.0)
    np.testing.assert_allclose(adev, want, rtol=0.2)


def test_gyro_gauss_markov_bias_has_its_sigma_and_correlation_one_over_e_at_its_time_constant():
    sig, tau_c = 1e-3, 2.0
    params = replace(
        S.GyroParams(),
        bias_instability_radps=sig,
        bias_correlation_time_s=tau_c,
        noise_density_radps_rthz=0.0,
        adc_bits=32,
    )
    fs, n = 20.0, 100_000
    y = S.measure_gyro(
        np.zeros(n), np.arange(n) / fs, params, S.GyroInstance(), np.random.default_rng(5)
    )
    # ~2500 correlation times: std within 6 %, lag-tau autocorrelation e^-1 within 0.06
    assert np.std(y) == pytest.approx(sig, rel=0.06)
    lag = int(tau_c * fs)
    rho = np.corrcoef(y[:-lag], y[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.06)


def test_gyro_reads_its_scale_bias_and_tempco_and_saturates_at_its_range():
    params = replace(S.GyroParams(), noise_density_radps_rthz=0.0, bias_instability_radps=0.0)
    inst = S.GyroInstance(scale=1.02, bias_radps=0.01, bias_tempco_radps_per_k=1e-3)
    t = np.arange(400) / 200.0
    y = S.measure_gyro(
        np.full(400, 0.3), t, params, inst, np.random.default_rng(0), temperature_degc=35.0
    )
    np.testing.assert_allclose(y, 1.02 * 0.3 + 0.01 + 1e-3 * 10.0, atol=params.lsb_radps / 2)
    big = S.measure_gyro(np.full(400, 10.0), t, params, S.GyroInstance(), np.random.default_rng(0))
    np.testing.assert_array_equal(big, params.range_radps)
    assert params.range_radps == pytest.approx(125.0 * RAD_PER_DEG)


# ------------------------------------------------------------------------------------------
# primary angle sensor and alignment detector
# ------------------------------------------------------------------------------------------


def test_angle_sensor_reads_within_its_accuracy_and_shows_its_errors():
    params = S.AngleSensorParams()
    inst = S.draw_sensor_instance(params, np.random.default_rng(17))
    n = 20_000
    t = np.arange(n) / 100.0
    gamma = np.deg2rad(55.0) * np.sin(2 * np.pi * t / 50.0)
    y = S.measure_angle(gamma, t, params, inst, np.random.default_rng(3), temperature_degc=45.0)
    err = y - gamma
    bound = params.accuracy_bound_rad(inst.offset_rad, temperature_delta_k=20.0)
    assert np.max(np.abs(err)) <= bound
    # remove the deterministic parts: what is left is noise + quantisation
    det = (
        inst.offset_rad
        + params.thermal_drift_rad_per_k * 20.0
        + params.nonlinearity_amplitude_rad * np.sin(2 * gamma + inst.nonlinearity_phase_rad)
    )
    resid = err - det
    want = math.sqrt(params.noise_sigma_rad**2 + params.resolution_rad**2 / 12)
    assert np.std(resid) == pytest.approx(want, rel=0.03)
    assert abs(np.mean(resid)) < 5 * want / math.sqrt(n)
    # the second harmonic is really there (least-squares amplitude within 2 %)
    design = np.column_stack([np.sin(2 * gamma), np.cos(2 * gamma), np.ones(n)])
    coef, *_ = np.linalg.lstsq(design, err, rcond=None)
    assert math.hypot(coef[0], coef[1]) == pytest.approx(
        params.nonlinearity_amplitude_rad, rel=0.02
    )
    # saturation exactly at the range
    sat = S.measure_angle(np.full(10, 1.5), t[:10], params, inst, np.random.default_rng(0))
    np.testing.assert_array_equal(sat, params.range_rad)


def _ramp_gamma(t, pieces):
    """Piecewise-linear gamma(t) through (time, angle_deg) knots."""
    kt, kg = zip(*pieces, strict=True)
    return np.deg2rad(np.interp(t, kt, kg))


def test_alignment_detector_fires_at_window_entries_with_latency():
    params = S.AlignmentDetectorParams()  # window 0.7 deg, hysteresis 0.1 deg, 2 s, 5 ms
    t = np.arange(0, 30_000) / 1000.0
    gamma = _ramp_gamma(t, [(0, 5), (10, -5), (20, 5), (30, 5)])
    ev = S.measure_alignment(gamma, t, params)
    # |gamma| = 0.35 deg at t = 4.65 s and 14.65 s (1 deg/s ramps)
    np.testing.assert_allclose(ev, [4.65 + 0.005, 14.65 + 0.005], atol=1e-9)


def test_alignment_detector_fires_once_per_entry_past_its_hysteresis_and_minimum_interval():
    params = S.AlignmentDetectorParams(latency_s=0.0)
    t = np.arange(0, 40_000) / 1000.0
    # enter at 1.0 s, wiggle between 0.30 and 0.42 deg (never above 0.45: no re-arm), leave,
    # re-enter 1 s after the first event (suppressed by the 2 s minimum interval), leave,
    # re-enter at 10.0 s (fires).
    knots = [
        (0.0, 1.0),
        (0.935, 1.0),
        (1.0, 0.35),
        (1.2, 0.30),
        (1.4, 0.42),
        (1.6, 0.30),
        (1.8, 0.42),
        (1.9, 1.0),
        (1.935, 1.0),
        (2.0, 0.35),
        (2.1, 0.2),
        (2.2, 1.0),
        (9.935, 1.0),
        (10.0, 0.35),
        (10.1, 0.2),
        (10.2, 1.0),
        (40.0, 1.0),
    ]
    gamma = _ramp_gamma(t, knots)
    ev = S.measure_alignment(gamma, t, params)
    np.testing.assert_allclose(ev, [1.0, 10.0], atol=1e-9)
    # hysteresis alone (no minimum interval): the wiggle stays one event, the re-entry at 2.0 s
    # after leaving beyond 0.45 deg is a new one
    no_gap = S.measure_alignment(gamma, t, replace(params, min_interval_s=0.0))
    np.testing.assert_allclose(no_gap, [1.0, 2.0, 10.0], atol=1e-9)
    # without hysteresis the dip of the wiggle from 0.42 to 0.30 deg (crossing 0.35 at 1.5167 s)
    # is a new entry
    loose = S.measure_alignment(gamma, t, replace(params, hysteresis_rad=0.0, min_interval_s=0.0))
    np.testing.assert_allclose(loose, [1.0, 1.4 + 0.2 * 0.07 / 0.12, 2.0, 10.0], atol=1e-9)


def test_alignment_detector_does_not_fire_when_starting_aligned():
    params = S.AlignmentDetectorParams(latency_s=0.0)
    t = np.arange(0, 5000) / 1000.0
    gamma = _ramp_gamma(t, [(0, 0.1), (1.0, 0.1), (1.5, 1.0), (2.5, 1.0), (2.865, 0.35), (5, -1)])
    np.testing.assert_allclose(S.measure_alignment(gamma, t, params), [2.865], atol=1e-9)


def test_alignment_level_reports_on_the_grid_while_the_switch_is_on():
    # Enter at 1.0 s (ON), wiggle up to 0.42 deg (below the 0.45 deg release: still ON), leave
    # beyond 0.45 deg at 9.0 s (OFF), re-enter at 12.0 s, stay until the end. Reports every
    # 2 s on the grid k * 2 s: the level as it was 5 ms before each grid instant.
    params = S.AlignmentDetectorParams()
    t = np.arange(0, 20_000) / 1000.0
    knots = [
        (0.0, 1.0),
        (0.935, 1.0),
        (1.0, 0.35),
        (3.0, 0.0),
        (5.0, 0.42),
        (7.0, 0.0),
        (8.5, 0.3),
        (9.0, 0.46),
        (9.5, 1.0),
        (12.235, 1.0),
        (12.3, 0.35),
        (20.0, 0.1),
    ]
    gamma = _ramp_gamma(t, knots)
    edges, on = S.measure_alignment_with_level(gamma, t, params)
    np.testing.assert_allclose(edges, [1.005, 12.305], atol=1e-9)
    np.testing.assert_array_equal(edges, S.measure_alignment(gamma, t, params))
    # 20.0 s samples the level at 19.995 s, inside the record (t ends at 19.999 s)
    np.testing.assert_allclose(on, [2.0, 4.0, 6.0, 8.0, 14.0, 16.0, 18.0, 20.0], atol=1e-12)
    _, on0 = S.measure_alignment_with_level(gamma, t, replace(params, latency_s=0.0))
    np.testing.assert_allclose(on0, on[:-1], atol=1e-12)
    _, fast = S.measure_alignment_with_level(gamma, t, replace(params, level_report_period_s=0.5))
    # ON over (1.0, 8.969) (0.45 deg is crossed at 8.5 + 0.5 * 0.15 / 0.16 s) and (12.3, end]
    np.testing.assert_allclose(fast, np.r_[np.arange(3, 18) * 0.5, np.arange(25, 41) * 0.5])
    _, none = S.measure_alignment_with_level(gamma, t, replace(params, level_report_period_s=0.0))
    assert none.size == 0


def test_alignment_level_starts_on_inside_the_window_and_off_in_the_band():
    params = S.AlignmentDetectorParams(latency_s=0.0, level_report_period_s=1.0)
    t = np.arange(0, 5000) / 1000.0
    inside = np.deg2rad(np.full(t.size, 0.2))
    edges, on = S.measure_alignment_with_level(inside, t, params)
    assert edges.size == 0  # never armed: no event ...
    np.testing.assert_allclose(on, [0.0, 1.0, 2.0, 3.0, 4.0])  # ... but the level is ON
    band = np.deg2rad(np.full(t.size, 0.4))  # between 0.35 and 0.45 deg: undefined, OFF
    assert S.measure_alignment_with_level(band, t, params)[1].size == 0


@settings(max_examples=25, deadline=None)
@given(
    amps=st.lists(st.floats(0.05, 3.0), min_size=1, max_size=3),
    freqs=st.lists(st.floats(0.02, 1.0), min_size=3, max_size=3),
    offset_deg=st.floats(-0.5, 0.5),
)
def test_alignment_level_reports_only_inside_the_release_angle(amps, freqs, offset_deg):
    # Invariant behind the fusion's bounded pseudo-measurement: at every report the angle (as
    # it was one latency earlier) lies inside the release angle w/2 + hysteresis, and the
    # switch entered w/2 since it was last beyond that release angle.
    params = S.AlignmentDetectorParams(level_report_period_s=0.5)
    t = np.arange(0, 60_000) / 1000.0
    gamma = np.deg2rad(
        offset_deg
        + sum(a * np.sin(2 * np.pi * f * t + f) for a, f in zip(amps, freqs, strict=False))
    )
    _, on = S.measure_alignment_with_level(gamma, t, params)
    half = params.window_rad / 2
    release = half + params.hysteresis_rad
    g = np.abs(gamma)
    for t_r in on:
        i = np.searchsorted(t, t_r - params.latency_s, side="right") - 1
        assert g[i] <= release
        last_out = np.flatnonzero(g[: i + 1] > release)
        since = last_out[-1] + 1 if last_out.size else 0
        assert np.any(g[since : i + 1] < half)
    np.testing.assert_allclose(on / 0.5, np.round(on / 0.5), atol=1e-9)  # on the grid


@settings(max_examples=25, deadline=None)
@given(
    amps=st.lists(st.floats(0.05, 3.0), min_size=1, max_size=3),
    freqs=st.lists(st.floats(0.02, 1.0), min_size=3, max_size=3),
    offset_deg=st.floats(-0.5, 0.5),
)
def test_alignment_events_lie_on_the_window_edge_and_respect_the_interval(amps, freqs, offset_deg):
    params = S.AlignmentDetectorParams()
    t = np.arange(0, 60_000) / 1000.0
    gamma = np.deg2rad(
        offset_deg
        + sum(a * np.sin(2 * np.pi * f * t + f) for a, f in zip(amps, freqs, strict=False))
    )
    ev = S.measure_alignment(gamma, t, params)
    assert np.all(np.diff(ev) >= params.min_interval_s - 1e-12)
    g_at = np.interp(ev - params.latency_s, t, np.abs(gamma))
    np.testing.assert_allclose(g_at, params.window_rad / 2, atol=1e-12)


# ------------------------------------------------------------------------------------------
# pressure, steering, speed, set point, temperature
# ------------------------------------------------------------------------------------------


def test_pressure_reads_absolute_within_the_error_band():
    params = S.PressureTransmitterParams()
    fsc = params.range_pa
    p_model = np.linspace(-100e5, 110e5, 50)  # model pressure relative to the 120 bar precharge
    quiet = replace(params, noise_sigma_fs=0.0)
    t = np.arange(p_model.size) / 1000.0
    rng = np.random.default_rng(99)
    worst = []
    for _ in range(300):
        inst = S.draw_sensor_instance(params, rng)
        y = S.measure_pressure(
            p_model, t, replace(quiet, response_10_90_s=0.0), inst, np.random.default_rng(0)
        )
        worst.append(np.max(np.abs(y - (p_model + bar_to_pa(120.0)))) / fsc)
    worst = np.array(worst)
    # 3-sigma RSS of zero and span plus the bow stays inside the 1 % FS band (+ half a code)
    assert np.mean(worst <= params.total_error_band_fs + params.lsb_pa / fsc) >= 0.99
    assert np.median(worst) > 0.0015  # the errors are really drawn (not all zero)


def test_pressure_is_quantised_saturates_at_full_scale_and_rises_in_its_10_90_time():
    params = replace(S.PressureTransmitterParams(), noise_sigma_fs=0.0)
    inst = S.PressureTransmitterInstance()
    fsc, pre = params.range_pa, params.precharge_pa
    t = np.arange(100) / 1000.0
    y = S.measure_pressure(
        np.linspace(-pre - 10e5, fsc, 100),
        t,
        replace(params, response_10_90_s=0.0),
        inst,
        np.random.default_rng(0),
    )
    # saturation exactly at FS; the low end holds the code nearest to 0 bar (the 10 % zero of the
    # ratiometric output is not on the 12-bit grid), never below 0
    assert y.max() == fsc
    np.testing.assert_array_equal(y[:3], y[0])
    assert 0.0 <= y.min() <= params.lsb_pa / 2 * (1 + 1e-9)
    codes = (y / fsc * (params.ratio_high - params.ratio_low) + params.ratio_low) * 4095
    inner = (y > 0) & (y < fsc)
    np.testing.assert_allclose(codes[inner], np.rint(codes[inner]), atol=1e-6)
    assert params.lsb_pa == pytest.approx(fsc / (0.8 * 4095))
    # 10-90 % rise of a 100 bar step, sampled at 100 kHz: 2 ms (first order, tau = t/ln 9)
    fs = 100_000.0
    tt = np.arange(2000) / fs
    step = np.where(tt >= 0.002, 100e5, 0.0) - pre / 2
    r = S.measure_pressure(step, tt, params, inst, np.random.default_rng(0), fs_hz=fs)
    lo, hi = r[0], r[-1]
    t10 = tt[np.argmax(r >= lo + 0.1 * (hi - lo))]
    t90 = tt[np.argmax(r >= lo + 0.9 * (hi - lo))]
    assert t90 - t10 == pytest.approx(params.response_10_90_s, abs=0.05e-3)


def test_pressure_noise_is_the_stated_sigma_with_quantisation():
    params = S.PressureTransmitterParams()
    n = 100_000
    y = S.measure_pressure(
        np.zeros(n),
        np.arange(n) / 1000.0,
        params,
        S.PressureTransmitterInstance(),
        np.random.default_rng(6),
    )
    want = math.hypot(params.noise_sigma_fs * params.range_pa, params.lsb_pa / math.sqrt(12))
    assert np.std(y) == pytest.approx(want, rel=0.05)


def test_steering_speed_setpoint_and_temperature_read_their_truth_with_their_stated_errors():
    t = np.arange(50_000) / 100.0
    sp = S.SteeringAngleParams()
    y = S.measure_steering_angle(
        np.zeros(t.size), t, sp, S.SteeringAngleInstance(0.02), np.random.default_rng(1)
    )
    assert np.mean(y) == pytest.approx(0.02, abs=4 * sp.noise_sigma_rad / math.sqrt(t.size))
    assert np.std(y) == pytest.approx(
        math.hypot(sp.noise_sigma_rad, sp.resolution_rad / math.sqrt(12)), rel=0.03
    )
    vp = S.SpeedSensorParams()
    v = S.measure_speed(
        np.full(t.size, 10.0), t, vp, S.SpeedSensorInstance(1.01), np.random.default_rng(2)
    )
    assert np.mean(v) == pytest.approx(10.1, abs=1e-3)
    assert (
        S.measure_speed(
            np.full(5, -1.0), t[:5], vp, S.SpeedSensorInstance(), np.random.default_rng(0)
        ).max()
        == 0.0
    )
    setp = S.measure_setpoint(
        np.array([60e5 + 123.4, 220e5, 500e5]), t[:3], S.ValveSetpointParams()
    )
    np.testing.assert_array_equal(setp, [60e5, 220e5, 400e5])
    tp = S.PackageTemperatureParams()
    inst = S.PackageTemperatureInstance(offset_k=0.5, phase_rad=0.0)
    tt = np.arange(0.0, 20_000.0)
    true = S.package_temperature_degc(tt, tp, inst)
    assert true[0] == pytest.approx(tp.ambient_degc + 0.5)
    late = tt > 10 * tp.warmup_time_constant_s
    wander = tp.wander_amplitude_k * np.sin(2 * np.pi * tt / tp.wander_period_s)
    np.testing.assert_allclose(
        (true - wander)[late], tp.ambient_degc + 0.5 + tp.warmup_rise_k, atol=1e-3
    )
    meas = S.measure_temperature(true, tt, tp, np.random.default_rng(3))
    np.testing.assert_allclose(meas / tp.resolution_k, np.rint(meas / tp.resolution_k), atol=1e-6)
    assert np.std(meas - true) == pytest.approx(
        math.hypot(tp.noise_sigma_k, tp.resolution_k / math.sqrt(12)), rel=0.05
    )


# ------------------------------------------------------------------------------------------
# defaults, registry, validation
# ------------------------------------------------------------------------------------------


def test_every_layout_noise_model_has_defaults_and_instances():
    for key in NOISE_MODELS:
        params = S.default_sensor_params(key)
        inst = S.draw_sensor_instance(params, np.random.default_rng(0), n_axes=2)
        if key != "valve_setpoint":
            assert inst is not None
    with pytest.raises(ParameterError, match="accel_nonsense"):
        S.default_sensor_params("accel_nonsense")
    # research note 1.8 defaults, converted to SI
    assert S.default_sensor_params("accel_bearing").range_mps2 == pytest.approx(2 * 9.80665)
    assert S.default_sensor_params("accel_bumper").range_mps2 == pytest.approx(40 * 9.80665)
    assert S.default_sensor_params("accel_mount").noise_density_mps2_rthz == pytest.approx(
        80e-6 * 9.80665
    )
    assert S.GyroParams().noise_density_radps_rthz == pytest.approx(0.014 * math.pi / 180)
    assert S.PressureTransmitterParams().precharge_pa == 120e5


def test_bad_input_raises_named_errors():
    params = S.default_sensor_params("accel_mount")
    inst = S.AccelerometerInstance.ideal(1)
    t = np.arange(10) / 1000.0
    with pytest.raises(DimensionError, match="truth_mps2"):
        S.measure_accelerometer(np.zeros((10, 2)), t, params, inst, np.random.default_rng(0))
    with pytest.raises(DataError, match="non-finite"):
        S.measure_accelerometer(np.full(10, np.nan), t, params, inst, np.random.default_rng(0))
    with pytest.raises(DataError, match="uniformly"):
        S.measure_accelerometer(np.zeros(10), t**2, params, inst, np.random.default_rng(0))
    with pytest.raises(ParameterError, match="range_mps2"):
        replace(params, range_mps2=-1.0)
    with pytest.raises(ParameterError, match="adc_bits"):
        replace(params, adc_bits=0)
    with pytest.raises(ParameterError, match="bias_model"):
        S.GyroParams(bias_model="pink")
    with pytest.raises(ParameterError, match="latency_s"):
        S.sample_at_channel_times(np.zeros(5), 0.0, 1000.0, t, latency_s=-1.0)
    with pytest.raises(DimensionError, match="skew_s"):
        S.sample_at_channel_times(np.zeros(5), 0.0, 1000.0, t, skew_s=np.zeros(3))
    with pytest.raises(ParameterError, match="windows_s"):
        S.SelfTest(((2.0, 1.0),), 1.0)
    with pytest.raises(ParameterError, match="vehicle_seed"):
        S.instance_rng(-1, "x")


def test_vehicle_sensors_depend_only_on_seed_and_ids():
    from articulation.layout import Layout, default_layout

    layout = default_layout()
    v1 = S.draw_vehicle_sensors(layout, 42)
    v2 = S.draw_vehicle_sensors(layout, 42)
    shuffled = Layout(layout.components[::-1], layout.channels[::-1], layout.geometry)
    v3 = S.draw_vehicle_sensors(shuffled, 42)
    v4 = S.draw_vehicle_sensors(layout, 43)
    assert v1.by_sensor == v2.by_sensor == v3.by_sensor
    assert v1.package_temperature == v3.package_temperature
    assert v1.by_sensor["acc_bearing_front"] != v4.by_sensor["acc_bearing_front"]
    sensors = {c.id for c in layout.components if c.kind == "sensor"}
    assert set(v1.by_sensor) == sensors
    assert isinstance(v1.by_sensor["imu_rear"], S.ImuInstance)
    assert v1.by_sensor["acc_metalastik_left_joint"].n_axes == 2
    assert v1.by_sensor["acc_mount_right_eye"].n_axes == 1
    # the bearing pair is pair-calibrated: gain ratio within 5 sigma of the 0.5 % mismatch
    ratio = np.array(v1.by_sensor["acc_bearing_rear"].gain) / np.array(
        v1.by_sensor["acc_bearing_front"].gain
    )
    assert np.all(np.abs(ratio - 1.0) < 5 * 0.005)


def test_the_steering_sensor_spans_the_buses_steering_lock_with_room_for_its_offset():
    """A sensor narrower than the lock clips at full lock, and the monitor's stuck test then
    flags the healthy sensor (half the depot drives did, with a car's 780 deg sensor)."""
    from articulation.plant.vehicle import STEER_LOCK_RAD
    from articulation.simulator.parameters import ModelOptions

    sp = S.SteeringAngleParams()
    lock_at_wheel_rad = STEER_LOCK_RAD * ModelOptions().steering_ratio
    margin_rad = 5 * (sp.offset_sigma_rad + sp.noise_sigma_rad)
    assert sp.range_rad >= lock_at_wheel_rad + margin_rad
    t = np.arange(1000) / 100.0
    y = S.measure_steering_angle(
        np.full(t.size, lock_at_wheel_rad),
        t,
        sp,
        S.SteeringAngleInstance(),
        np.random.default_rng(4),
    )
    assert y.max() < sp.range_rad  # held at full lock the reading still varies
    assert np.unique(y).size > 10
