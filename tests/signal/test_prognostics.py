"""Tests of the wear trend filter and the remaining-useful-life estimate."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import ndtri

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.signal.health import Direction
from articulation.signal.prognostics import (
    TrendParams,
    TrendTracker,
    alpha_lambda,
    remaining_useful_life,
    rul_cdf,
    track_trend,
)
from articulation.units import S_PER_H

# Synthetic bearing radial play (anchors note ladder): 0.2 mm as new, stop at 2.0 mm,
# reached after 2000 h of operation; one indicator sample every 2 h of operation.
Y0_M, STOP_M, EOL_S = 0.2e-3, 2.0e-3, 2000.0 * S_PER_H
RATE_MPS = (STOP_M - Y0_M) / EOL_S
USAGE_S = np.arange(0.0, 2000.0, 2.0) * S_PER_H
ALL = np.ones(USAGE_S.size, dtype=bool)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def linear_wear(rng, noise_m):
    return Y0_M + RATE_MPS * USAGE_S + noise_m * rng.standard_normal(USAGE_S.size)


def params(noise_m, q=0.0, clip=3.0):
    return TrendParams(noise_m, q, initial_slope_std=1e-9, innovation_clip=clip)


def test_noise_free_line_is_recovered():
    y = Y0_M + RATE_MPS * USAGE_S
    est, _ = track_trend(USAGE_S, y, ALL, params(1e-6))
    np.testing.assert_allclose(est.level[-1], y[-1], rtol=1e-6)
    np.testing.assert_allclose(est.slope[-1], RATE_MPS, rtol=1e-5)


def test_q_zero_equals_bayesian_linear_regression(rng):
    """Independent re-derivation: with q = 0 and no clipping the filter is the posterior of a
    straight-line regression with a flat intercept prior and an N(0, s0^2) slope prior."""
    n, r, s0 = 300, (0.05e-3) ** 2, 1e-9
    u, y = USAGE_S[:n], linear_wear(rng, 0.05e-3)[:n]
    est, _ = track_trend(u, y, ALL[:n], TrendParams(math.sqrt(r), 0.0, s0, math.inf))
    x = np.column_stack([np.ones(n), u - u[0]])
    precision = x.T @ x / r + np.diag([0.0, 1.0 / s0**2])
    cov = np.linalg.inv(precision)
    mean = cov @ (x.T @ y / r)
    j = np.array([[1.0, u[-1] - u[0]], [0.0, 1.0]])  # intercept at u0 -> level at u_n
    np.testing.assert_allclose(est.level[-1], (j @ mean)[0], rtol=1e-9)
    np.testing.assert_allclose(est.slope[-1], mean[1], rtol=1e-7)
    np.testing.assert_allclose(est.covariance[-1], j @ cov @ j.T, rtol=1e-6)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1), rel_noise=st.floats(0.002, 0.03), rel_rate=st.floats(0.5, 2.0)
)
def test_rul_converges_alpha_lambda(seed, rel_noise, rel_rate):
    """alpha-lambda (alpha = 0.2, beta = 0.5, ProgPy semantics) at lambda = 0.5 ... 0.9 of life:
    the median lies within +/- 20 % of the true RUL and at least half of the RUL distribution
    does too. Noise is at most 3 % of the wear span, which leaves > 5 sigma of margin at 0.9."""
    rng = np.random.default_rng(seed)
    eol_s = EOL_S / rel_rate
    u = np.arange(0.0, eol_s, 2.0 * S_PER_H)
    noise = rel_noise * (STOP_M - Y0_M)
    y = Y0_M + (STOP_M - Y0_M) / eol_s * u + noise * rng.standard_normal(u.size)
    est, _ = track_trend(u, y, np.ones(u.size, bool), params(noise))
    rul = remaining_useful_life(est, STOP_M, Direction.RISING)
    idx = np.searchsorted(u, np.array([0.5, 0.6, 0.7, 0.8, 0.9]) * eol_s)
    assert rul.reported[idx].all()
    assert alpha_lambda(u[idx], rul.p50_s[idx], eol_s, alpha=0.2).all()
    truth = eol_s - u[idx]
    sub = _take(est, idx)
    beta = rul_cdf(sub, STOP_M, Direction.RISING, 1.2 * truth) - rul_cdf(
        sub, STOP_M, Direction.RISING, 0.8 * truth
    )
    assert np.all(beta >= 0.5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), rel_noise=st.floats(0.002, 0.03))
def test_no_rul_for_flat_indicator(seed, rel_noise):
    rng = np.random.default_rng(seed)
    noise = rel_noise * (STOP_M - Y0_M)
    y = Y0_M + noise * rng.standard_normal(USAGE_S.size)
    est, _ = track_trend(USAGE_S, y, ALL, params(noise))
    rul = remaining_useful_life(est, STOP_M, Direction.RISING)
    assert not rul.reported.any()
    assert np.isnan(rul.p50_s).all()


def test_interval_coverage_is_calibrated():
    """Statistics check: the 5-95 % interval contains the true RUL in about 90 % of 300
    independent runs at lambda = 0.3 (binomial sd 1.7 %; tolerance +/- 5 %, about 3 sd)."""
    rng = np.random.default_rng(20240601)
    noise = 0.1e-3
    i = int(0.3 * USAGE_S.size)
    hits, below_median = 0, 0
    for _ in range(300):
        est, _ = track_trend(USAGE_S, linear_wear(rng, noise), ALL, params(noise))
        rul = remaining_useful_life(est, STOP_M, Direction.RISING)
        truth = EOL_S - USAGE_S[i]
        hits += rul.p05_s[i] <= truth <= rul.p95_s[i]
        below_median += rul.p50_s[i] <= truth
    assert 0.85 <= hits / 300 <= 0.95
    assert 0.42 <= below_median / 300 <= 0.58


def test_quantiles_invert_the_cdf(rng):
    est, _ = track_trend(USAGE_S, linear_wear(rng, 0.2e-3), ALL, params(0.2e-3))
    rul = remaining_useful_life(est, STOP_M, Direction.RISING)
    ok = rul.reported & ~rul.reached & (rul.p05_s > 0.0)
    assert ok.sum() > 100
    sub = _take(est, np.flatnonzero(ok))
    for q, tau in ((0.05, rul.p05_s), (0.5, rul.p50_s), (0.95, rul.p95_s)):
        np.testing.assert_allclose(rul_cdf(sub, STOP_M, Direction.RISING, tau[ok]), q, atol=1e-9)
    assert np.all(rul.p05_s[ok] < rul.p50_s[ok]) and np.all(rul.p50_s[ok] < rul.p95_s[ok])
    np.testing.assert_allclose(rul.p50_h, rul.p50_s / 3600.0)


def test_falling_indicator_mirrors_rising(rng):
    """Symmetry: negating the indicator and its limit and flipping the direction gives the
    same RUL to the last bit."""
    y = linear_wear(rng, 0.1e-3)
    up, _ = track_trend(USAGE_S, y, ALL, params(0.1e-3))
    down, _ = track_trend(USAGE_S, -y, ALL, params(0.1e-3))
    a = remaining_useful_life(up, STOP_M, Direction.RISING)
    b = remaining_useful_life(down, -STOP_M, Direction.FALLING)
    np.testing.assert_array_equal(a.reported, b.reported)
    np.testing.assert_array_equal(a.p50_s, b.p50_s)
    np.testing.assert_array_equal(a.p95_s, b.p95_s)


def test_reached_limit_gives_zero_rul(rng):
    y = linear_wear(rng, 0.05e-3) + 2.0e-3  # starts beyond the limit
    est, _ = track_trend(USAGE_S, y, ALL, params(0.05e-3))
    rul = remaining_useful_life(est, STOP_M, Direction.RISING)
    assert rul.reached.all() and rul.reported.all()
    assert np.all(rul.p05_s == 0.0) and np.all(rul.p95_s == 0.0)


def test_horizon_caps_reporting(rng):
    est, _ = track_trend(USAGE_S, linear_wear(rng, 0.05e-3), ALL, params(0.05e-3))
    rul = remaining_useful_life(est, STOP_M, Direction.RISING, horizon_s=500.0 * S_PER_H)
    assert not rul.reported[USAGE_S < 1400.0 * S_PER_H].any()  # true RUL > 600 h there
    assert rul.reported[USAGE_S > 1600.0 * S_PER_H].all()


def test_outlier_is_bounded_by_innovation_clip(rng):
    noise = 0.05e-3
    y = linear_wear(rng, noise)
    y_bad = y.copy()
    y_bad[600] += 1000.0 * noise  # a 1000-sigma glitch
    clean, _ = track_trend(USAGE_S, y, ALL, params(noise))
    robust, _ = track_trend(USAGE_S, y_bad, ALL, params(noise))
    naive, _ = track_trend(USAGE_S, y_bad, ALL, params(noise, clip=math.inf))
    d_robust = abs(robust.level[601] - clean.level[601])
    d_naive = abs(naive.level[601] - clean.level[601])
    assert d_robust < 3.5 * noise  # at most clip sigmas of innovation times a gain < 1
    assert d_naive > 30 * d_robust


def test_invalid_samples_do_not_change_the_filter(rng):
    y = linear_wear(rng, 0.1e-3)
    keep = rng.random(USAGE_S.size) > 0.3
    ref, _ = track_trend(USAGE_S[keep], y[keep], ALL[keep], params(0.1e-3))
    y_holes = np.where(keep, y, np.nan)  # NaN and invalid flags are both skipped
    valid = keep | (rng.random(USAGE_S.size) > 0.5)
    est, _ = track_trend(USAGE_S, y_holes, valid, params(0.1e-3))
    np.testing.assert_array_equal(est.level[keep], ref.level)
    np.testing.assert_array_equal(est.covariance[keep], ref.covariance)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), q_rel=st.sampled_from([0.0, 1e-3, 1.0]))
def test_covariance_stays_symmetric_positive_definite(seed, q_rel):
    rng = np.random.default_rng(seed)
    noise = 0.1e-3
    y = linear_wear(rng, noise) + (rng.random(USAGE_S.size) < 0.02) * 50 * noise
    q = q_rel * RATE_MPS**2 / EOL_S
    est, _ = track_trend(USAGE_S, y, rng.random(USAGE_S.size) > 0.1, params(noise, q))
    c = est.covariance[est.n_updates > 0]  # undefined (NaN) before the first valid sample
    assert np.isnan(est.covariance[est.n_updates == 0]).all()
    np.testing.assert_array_equal(c[:, 0, 1], c[:, 1, 0])
    assert np.all(c[:, 0, 0] > 0.0) and np.all(c[:, 1, 1] > 0.0)
    assert np.all(c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] ** 2 > 0.0)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(0, USAGE_S.size), min_size=0, max_size=6),
)
def test_tracker_is_chunk_invariant_and_checkpointable(seed, cuts):
    rng = np.random.default_rng(seed)
    y = linear_wear(rng, 0.1e-3)
    valid = rng.random(USAGE_S.size) > 0.2
    p = params(0.1e-3, q=1e-3 * RATE_MPS**2 / EOL_S)
    whole = TrendTracker(p).process(USAGE_S, y, valid)
    assert len(whole) == USAGE_S.size
    bounds = [0, *sorted(cuts), USAGE_S.size]
    tracker, parts = TrendTracker(p), []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        parts.append(tracker.process(USAGE_S[a:b], y[a:b], valid[a:b]))
        # save -> restore after every chunk: a restarted service continues exactly
        tracker = TrendTracker.from_state_dict(tracker.state_dict(), p)
    for name in ("level", "slope", "covariance", "n_updates", "span_s"):
        np.testing.assert_array_equal(
            np.concatenate([getattr(x, name) for x in parts]), getattr(whole, name)
        )


def test_state_dict_is_plain_data():
    tr = TrendTracker(params(1e-4))
    tr.process(USAGE_S[:10], np.linspace(0, 1e-4, 10), ALL[:10])
    d = tr.state_dict()
    assert set(d) == {"state"} and isinstance(d["state"], np.ndarray)
    assert tr.n_updates == 10
    fresh = tr.restarted()
    assert fresh.n_updates == 0 and fresh.params == tr.params
    # a restarted tracker may start again from any usage, before the old one's last update
    assert fresh.process(USAGE_S[:3], np.zeros(3), ALL[:3]).n_updates.tolist() == [1, 2, 3]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"measurement_std": 0.0},
        {"measurement_std": math.nan},
        {"slope_noise_density": -1.0},
        {"initial_slope_std": 0.0},
        {"innovation_clip": 0.0},
    ],
)
def test_bad_params_raise(kwargs):
    base = {"measurement_std": 1e-4, "slope_noise_density": 0.0, "initial_slope_std": 1e-9}
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        TrendParams(**{**base, **kwargs})


def test_bad_inputs_raise(rng):
    p = params(1e-4)
    tr = TrendTracker(p)
    tr.process(USAGE_S[:5], np.zeros(5), ALL[:5])
    with pytest.raises(DataError, match="non-decreasing"):
        tr.process(USAGE_S[:3], np.zeros(3), ALL[:3])
    with pytest.raises(DimensionError, match="usage_s, values and valid"):
        track_trend(USAGE_S[:3], np.zeros(4), ALL[:3], p)
    with pytest.raises(DataError, match="boolean"):
        track_trend(USAGE_S[:3], np.zeros(3), np.ones(3), p)
    est, _ = track_trend(USAGE_S[:20], np.zeros(20), ALL[:20], p)
    z95 = float(ndtri(0.95))
    with pytest.raises(ParameterError, match="min_slope_z"):
        remaining_useful_life(est, 1.0, Direction.RISING, min_slope_z=z95 - 0.1)
    with pytest.raises(ParameterError, match="horizon_s"):
        remaining_useful_life(est, 1.0, Direction.RISING, horizon_s=0.0)
    with pytest.raises(ParameterError, match="alpha"):
        alpha_lambda([0.0], [1.0], 2.0, alpha=1.5)


def _take(est, idx):
    """Sub-select samples of a TrendEstimate."""
    return type(est)(*(getattr(est, f)[idx] for f in est.__dataclass_fields__))
