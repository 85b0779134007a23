"""Impact statistics of a member pair: analytic cases, chunk invariance, checkpoints."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from articulation.errors import DimensionError, ParameterError
from articulation.signal.impacts import (
    ImpactIndicator,
    ImpactParams,
    impact_count,
    impact_train_kurtosis,
    jerk_kurtosis,
    load_reversal,
    pooled_jerk_kurtosis,
)

FS = 1000.0


def _integrate(d, a0=0.0):
    """Acceleration whose first differences are exactly ``d`` (along axis 1)."""
    z = np.zeros(d.shape[:1] + (1,) + d.shape[2:])
    return a0 + np.concatenate([z, np.cumsum(d, axis=1)], axis=1)


def test_gaussian_differences_have_kurtosis_three_whatever_their_level():
    rng = np.random.default_rng(1)
    d = rng.normal(0.0, 1.0, (300, 999, 1))
    k_small = jerk_kurtosis(_integrate(1e-3 * d))
    k_large = jerk_kurtosis(_integrate(50.0 * d))
    # sample kurtosis of n = 999 Gaussian values: sd sqrt(24/n) = 0.155; mean of 300 windows
    # within 4 standard errors (0.036)
    assert abs(k_small.mean() - 3.0) < 0.036
    np.testing.assert_allclose(k_small, k_large, rtol=1e-9)  # scale-free


def test_kurtosis_is_the_central_fourth_moment_ratio_of_the_jerk():
    rng = np.random.default_rng(2)
    a = np.cumsum(rng.standard_t(4, (5, 400, 2)), axis=1)
    ref = stats.kurtosis(np.diff(a, axis=1), axis=1, fisher=False)
    np.testing.assert_allclose(jerk_kurtosis(a), ref, rtol=1e-10)


def test_impact_train_raises_the_kurtosis_as_the_closed_form_says():
    rng = np.random.default_rng(3)
    m, n, sigma, h = 400, 1000, 0.02, 0.5
    for n_steps in (1, 4, 16):
        d = rng.normal(0.0, sigma, (m, n - 1, 1))
        pos = np.argsort(rng.random((m, n - 1)), axis=1)[:, :n_steps]
        np.put_along_axis(d[..., 0], pos, h, axis=1)
        k = np.median(jerk_kurtosis(_integrate(d)))
        expect = impact_train_kurtosis(sigma, h, n_steps, n - 1)
        # centring removes the spikes' mean; with p = n_steps / n <= 1.6 % that is < 5 %
        assert k == pytest.approx(expect, rel=0.05), (n_steps, k, expect)


def test_a_known_impact_train_is_counted():
    rng = np.random.default_rng(4)
    n, rate = 1000, 7
    t = np.arange(n) / FS
    windows = []
    for w in range(20):
        times = np.sort(rng.choice(np.arange(20, n - 20, 25), rate, replace=False))
        sign = rng.choice([-1.0, 1.0], rate)
        # a 20 Hz modal response plus a step of 1 m/s^2 at every impact (the contact force
        # switches on); each step is one difference spike
        a = 0.05 * np.sin(2 * np.pi * 20 * t + w) + rng.normal(0, 0.002, n)
        for k, s in zip(times, sign, strict=True):
            a[k:] += s
        windows.append(a)
    counts = impact_count(np.array(windows)[..., None], FS)
    assert counts.shape == (20, 1)
    np.testing.assert_array_equal(counts[:, 0], rate)


def test_refractory_time_merges_a_rattle_into_one_impact():
    n = 1000
    a = np.random.default_rng(5).normal(0, 0.002, n)
    a[300:] += 1.0
    a[304:] -= 0.8  # rebound 4 ms later: the same impact
    a[700:] += 1.0  # 400 ms later: a second one
    params = ImpactParams(refractory_s=0.01)
    assert impact_count(a[None, :, None], FS, params)[0, 0] == 2
    assert impact_count(a[None, :, None], FS, ImpactParams(refractory_s=0.0))[0, 0] == 3


def test_a_smooth_modal_response_has_no_impact():
    t = np.arange(1000) / FS
    a = 5.0 * np.sin(2 * np.pi * 20 * t) + np.random.default_rng(6).normal(0, 0.002, t.size)
    assert impact_count(a[None, :, None], FS)[0, 0] == 0
    assert jerk_kurtosis(a[None, :, None])[0, 0] < 3.0  # a sine is platykurtic (1.5)


def test_frozen_signal_has_no_kurtosis_and_no_impact():
    a = np.full((2, 100, 1), 0.3)
    assert np.isnan(jerk_kurtosis(a)).all()
    assert (impact_count(a, FS) == 0).all()


def test_load_reversal_needs_both_signs_beyond_the_level():
    lo = 2e5
    up = np.linspace(-3e5, 3e5, 50)
    one_sided = np.linspace(0.0, 9e5, 50)
    shallow = np.linspace(-1.9e5, 3e5, 50)
    x = np.stack([up, one_sided, shallow])[..., None]
    np.testing.assert_array_equal(load_reversal(x, lo)[:, 0], [True, False, False])


def _stream(n, seed=7):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    acc = np.column_stack([0.1 * np.sin(2 * np.pi * 20 * t), 0.1 * np.cos(2 * np.pi * 20 * t)])
    acc += rng.normal(0, 0.002, acc.shape)
    acc[::337, 0] += 1.0
    load = np.column_stack([5e5 * np.sin(2 * np.pi * 0.7 * t), 1e5 * np.sin(2 * np.pi * t)])
    valid = np.ones(acc.shape, bool)
    valid[2500:2510, 1] = False
    return acc, load, valid


def _feed(cuts, k0=3, restore_at=None, **kw):
    acc, load, valid = _stream(4200)
    edges = [0, *sorted(cuts), acc.shape[0]]
    ind = ImpactIndicator(2, FS, **kw)
    parts = []
    for i, (a, b) in enumerate(zip(edges, edges[1:], strict=False)):
        parts.append(ind.process(k0 + a, acc[a:b], load[a:b], valid[a:b]))
        if restore_at == i:
            saved = {
                k: (v.copy() if isinstance(v, np.ndarray) else v)
                for k, v in ind.state_dict().items()
            }
            ind = ImpactIndicator.from_state_dict(saved, 2, FS, **kw)
    # the statistics computed (those not computed are None in every part)
    names = [f.name for f in dataclasses.fields(parts[0]) if getattr(parts[0], f.name) is not None]
    return {k: np.concatenate([getattr(p, k) for p in parts]) for k in names}


WHOLE = _feed([])


def test_windows_lie_on_the_clock_grid_and_flag_reversals_and_gaps():
    # samples on grid 3 ... 4202: the partial windows at both ends give nothing
    assert WHOLE["t_s"].tolist() == [2.0, 3.0, 4.0]
    assert WHOLE["reversal"][:, 0].all() and not WHOLE["reversal"][:, 1].any()
    np.testing.assert_array_equal(WHOLE["complete"][:, 1], [True, False, True])
    assert (WHOLE["impacts"][:, 0] >= 2).all() and (WHOLE["impacts"][:, 1] == 0).all()


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(1, 4199), max_size=8, unique=True), st.integers(0, 8))
def test_chunk_invariance_and_checkpoint_round_trip(cuts, restore_at):
    out = _feed(cuts, restore_at=restore_at)
    for k, v in WHOLE.items():
        np.testing.assert_array_equal(out[k], v, err_msg=k)


def test_a_gap_restarts_on_the_next_window_boundary():
    acc, load, _ = _stream(4000)
    ind = ImpactIndicator(2, FS)
    first = ind.process(0, acc[:1500], load[:1500])
    after = ind.process(2200, acc[2200:], load[2200:])  # samples 1500-2200 lost
    assert first.t_s.tolist() == [1.0]
    assert after.t_s.tolist() == [4.0]  # [1, 2) interrupted, [2, 3) incomplete: skipped
    np.testing.assert_array_equal(after.kurtosis, jerk_kurtosis(acc[None, 3000:4000]))


def test_a_restarted_indicator_keeps_its_settings_and_forgets_the_partial_window():
    acc, load, _ = _stream(3000)
    params = ImpactParams(window_s=0.5)
    ind = ImpactIndicator(2, FS, params, pooled=True, pooled_order=2)
    assert len(ind.process(0, acc[:700], load[:700])) == 1  # [0, 0.5) done, 200 samples held
    fresh = ind.restarted()
    assert (fresh.params, fresh.pooled, fresh.pooled_order, fresh.n_channels) == (
        params,
        True,
        2,
        2,
    )
    assert ind.process(700, acc[700:1000], load[700:1000]).t_s.tolist() == [1.0]
    assert len(fresh.process(700, acc[700:1000], load[700:1000])) == 0  # waits for 1.0 s
    a, b = (x.process(1000, acc[1000:1500], load[1000:1500]) for x in (ind, fresh))
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


# -- pooled kurtosis of a member's axes (the bearing's play) ---------------------------------


def test_pooled_kurtosis_is_the_fourth_moment_ratio_of_all_axes_differences_together():
    rng = np.random.default_rng(11)
    a = np.cumsum(rng.standard_t(5, (6, 500, 2)), axis=1) * [1.0, 3.0]
    for order in (1, 2):
        d = np.diff(a, n=order, axis=1)
        d = d - d.mean(axis=1, keepdims=True)  # each axis about its own mean
        ref = stats.kurtosis(d.reshape(6, -1), axis=1, fisher=False, bias=True)
        # pooled about zero = about the common mean, which is zero after per-axis centring
        np.testing.assert_allclose(pooled_jerk_kurtosis(a, order), ref, rtol=1e-10)


@pytest.mark.parametrize("order", [1, 2])
def test_pooled_gaussian_axes_read_three_or_the_scale_mixture_value(order):
    rng = np.random.default_rng(12)
    m, n = 300, 1000
    d = rng.normal(0.0, 1.0, (m, n, 2))
    a = np.cumsum(d, axis=1)
    if order == 2:
        a = np.cumsum(a, axis=1)  # second differences exactly Gaussian
    k = pooled_jerk_kurtosis(a, order)
    # 2 (n - order) pooled Gaussian values: sd sqrt(24 / 2n) = 0.11; mean of 300 windows
    # within 4 standard errors (0.025)
    assert abs(k.mean() - 3.0) < 0.025
    np.testing.assert_allclose(pooled_jerk_kurtosis(7.0 * a, order), k, rtol=1e-9)
    # axes of different level: the kurtosis of an equal mixture of two Gaussians,
    # 3 (s1^4 + s2^4) / 2 / ((s1^2 + s2^2) / 2)^2 = 3 * 41 / 25 for s = 1, 3
    k13 = pooled_jerk_kurtosis(a * [1.0, 3.0], order)
    assert abs(k13.mean() - 3.0 * 41.0 / 25.0) < 0.06


def test_second_difference_sees_knocks_under_a_strong_mode_that_the_first_does_not():
    """The bearing's case: a 15 Hz modal response of 0.5 m/s^2 dominates the first
    difference (x and y in quadrature: their pooled squares are constant, kurtosis 1), while
    single-sample knocks of 0.05 m/s^2 stand out of the second difference, whose floor is the
    2 mm/s^2 sensor noise."""
    rng = np.random.default_rng(13)
    m, n = 40, 500
    t = np.arange(n) / FS
    phase = rng.uniform(0, 2 * np.pi, (m, 1))
    w = 2 * np.pi * 15.0 * t + phase
    a = np.stack([0.5 * np.sin(w), 0.5 * np.cos(w)], axis=-1) + rng.normal(0, 0.002, (m, n, 2))
    a[:, 60::110, 0] += 0.05  # 4 knocks per 0.5 s window
    k1, k2 = pooled_jerk_kurtosis(a, 1), pooled_jerk_kurtosis(a, 2)
    assert np.median(k1) < 3.0, np.median(k1)
    assert np.median(k2) > 10.0, np.median(k2)
    # without the knocks the second difference is near Gaussian (the mode's residue is small)
    a[:, 60::110, 0] -= 0.05
    assert np.median(pooled_jerk_kurtosis(a, 2)) < 3.6


WHOLE_POOLED = _feed([], pooled=True, pooled_order=2)


def test_pooled_output_adds_to_the_per_channel_outputs_without_changing_them():
    for k, v in WHOLE.items():
        np.testing.assert_array_equal(WHOLE_POOLED[k], v, err_msg=k)
    acc, _, valid = _stream(4200)
    # windows [1, 2), [2, 3), [3, 4) of samples on grid 3 ...; samples invalid are zeroed
    acc = np.where(valid, acc, 0.0)
    wins = np.stack([acc[1000 * j - 3 : 1000 * (j + 1) - 3] for j in (1, 2, 3)])
    np.testing.assert_allclose(
        WHOLE_POOLED["pooled_kurtosis"], pooled_jerk_kurtosis(wins, 2), rtol=1e-12
    )
    only = _feed([1234], pooled=True, pooled_order=2, per_channel=False)
    assert "kurtosis" not in only and "impacts" not in only  # left out: None
    assert set(only) == {"t_s", "reversal", "complete", "pooled_kurtosis"}
    for k, v in only.items():
        np.testing.assert_array_equal(v, WHOLE_POOLED[k], err_msg=k)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(1, 4199), max_size=6, unique=True), st.integers(0, 6))
def test_pooled_chunk_invariance_and_checkpoint(cuts, restore_at):
    out = _feed(cuts, restore_at=restore_at, pooled=True, pooled_order=2)
    for k, v in WHOLE_POOLED.items():
        np.testing.assert_array_equal(out[k], v, err_msg=k)


def test_bad_input_is_refused():
    for order in (0, 1.5, True):
        with pytest.raises(ParameterError, match="order"):
            pooled_jerk_kurtosis(np.zeros((1, 10, 2)), order)
        with pytest.raises(ParameterError, match="order"):
            ImpactIndicator(2, FS, pooled=True, pooled_order=order)
    with pytest.raises(ParameterError, match="per_channel or pooled"):
        ImpactIndicator(2, FS, per_channel=False)
    with pytest.raises(DimensionError, match="too short"):
        pooled_jerk_kurtosis(np.zeros((1, 3, 2)), 2)
    with pytest.raises(ParameterError, match="window_s"):
        ImpactIndicator(1, 10.0)
    with pytest.raises(ParameterError, match="reversal_pa"):
        ImpactParams(reversal_pa=0.0)
    with pytest.raises(ParameterError, match="n_channels"):
        ImpactIndicator(0, FS)
    ind = ImpactIndicator(2, FS)
    with pytest.raises(DimensionError, match="load_pa"):
        ind.process(0, np.zeros((10, 2)), np.zeros((9, 2)))
    with pytest.raises(DimensionError, match="rel_acc_mps2"):
        jerk_kurtosis(np.zeros((10, 2)))
