"""Tests of baselines, limits, event state and the health monitor."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ConfigError, DataError, DimensionError, ParameterError
from articulation.signal.health import (
    LEVELS,
    Baseline,
    BaselinePolicy,
    Direction,
    FailureMode,
    FailureModeLimits,
    HealthMonitor,
    HealthState,
    IndicatorSpec,
    LevelLimit,
    OperatingWindow,
    assess_failure_mode,
    concatenate_assessments,
    event_state,
    learn_baseline,
    operating_window_mask,
    resolve_thresholds,
    robust_centre_scale,
)
from articulation.units import kmh_to_mps

MM = 1e-3
# Bearing radial-play ladder of the anchors note, section (b): warning 0.5, action 1, stop 2 mm.
PLAY_LIMITS = FailureModeLimits(
    Direction.RISING,
    stop=LevelLimit(absolute=2.0 * MM),
    action=LevelLimit(absolute=1.0 * MM),
    warning=LevelLimit(absolute=0.5 * MM),
)
# A stiffness ratio that falls with metalastik wear: warning at 0.9 x baseline, stop at 0.6.
STIFFNESS_LIMITS = FailureModeLimits(
    Direction.FALLING,
    stop=LevelLimit(absolute=0.6),
    action=LevelLimit(factor=0.75),
    warning=LevelLimit(factor=0.9),
)


@pytest.fixture
def rng():
    return np.random.default_rng(2024)


# -- operating window ------------------------------------------------------------------------


def test_operating_window_mask():
    w = OperatingWindow(kmh_to_mps(10.0), kmh_to_mps(60.0), excitation_min=0.05)
    speed = kmh_to_mps(np.array([5.0, 10.0, 30.0, 60.0, 70.0, 30.0, -20.0, np.nan]))
    exc = np.array([1.0, 1.0, 1.0, 1.0, 1.0, 0.01, 1.0, 1.0])
    np.testing.assert_array_equal(
        w.mask(speed, exc), [False, True, True, True, False, False, False, False]
    )
    np.testing.assert_array_equal(operating_window_mask(speed, exc, w), w.mask(speed, exc))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        ((5.0, 5.0), "speed_max_mps"),
        ((0.0, 10.0, -1.0), "excitation_min"),
        ((math.nan, 10.0), "speed_min_mps"),
    ],
)
def test_operating_window_rejects_bad_params(args, match):
    with pytest.raises(ParameterError, match=match):
        OperatingWindow(*args)


def test_operating_window_shape_mismatch():
    with pytest.raises(DimensionError, match="speed_mps and excitation"):
        OperatingWindow(0.0, 10.0).mask(np.zeros(3), np.zeros(4))


# -- baselines -------------------------------------------------------------------------------


def test_robust_centre_scale_statistics(rng):
    """Normal sample (n = 20 000): median within 4 sd of the mean's sampling error and MAD-sigma
    within 4 % of sigma (sd of the MAD estimator is about 1.17 sigma / sqrt(n) = 0.8 %)."""
    x = 3.0 + 0.5 * rng.standard_normal(20_000)
    c, s = robust_centre_scale(x)
    assert abs(c - 3.0) < 4 * 1.25 * 0.5 / math.sqrt(x.size)
    assert abs(s / 0.5 - 1.0) < 0.04
    # 10 % gross outliers barely move it (breakdown point 50 %).
    x[:2000] = 100.0
    c2, s2 = robust_centre_scale(x)
    assert abs(c2 - 3.0) < 0.1 and abs(s2 / 0.5 - 1.0) < 0.2


def test_baseline_completes_after_n_valid_samples():
    t = np.arange(10.0)
    x = np.array([1.0, 9.0, 2.0, 3.0, np.nan, 4.0, 5.0, 6.0, 7.0, 8.0])
    valid = np.array([True, False, True, True, True, True, True, True, True, True])
    b, first = learn_baseline(t, x, valid, BaselinePolicy(n_samples=5, min_samples=2))
    # Valid finite samples are 1, 2, 3, 4, 5 (indices 0, 2, 3, 5, 6); the 5th completes it.
    assert first == 7
    assert b.centre == 3.0 and b.n_samples == 5 and b.t_learnt_s == 6.0
    assert b.scale == pytest.approx(1.482602218505602 * 1.0)


def test_baseline_completes_after_duration_with_min_samples():
    t = np.array([0.0, 100.0, 200.0, 3700.0, 3800.0, 3900.0])
    valid = np.array([True, True, False, True, True, True])
    x = np.array([1.0, 2.0, 50.0, 3.0, 4.0, 5.0])
    pol = BaselinePolicy(n_samples=1000, duration_s=3600.0, min_samples=4)
    b, first = learn_baseline(t, x, valid, pol)
    # At 3700 s the duration is over but only 3 valid samples are in: wait for the 4th.
    assert first == 5 and b.n_samples == 4 and b.centre == 2.5
    b2, first2 = learn_baseline(t, x, valid, BaselinePolicy(1000, 3600.0, min_samples=3))
    assert first2 == 4 and b2.n_samples == 3


def test_baseline_not_learnt_returns_none():
    pol = BaselinePolicy(n_samples=5, min_samples=2)
    b, first = learn_baseline(np.arange(3.0), np.ones(3), np.ones(3, bool), pol)
    assert b is None and first == 3


def test_a_teach_in_over_periods_waits_for_them_and_weighs_each_alike():
    """Three drives of 10 minutes an hour apart (the campaigns' trips), each at its own level:
    600 samples of the first alone do not end the teach-in; the third drive's 60th valid
    sample does, and the centre is the median of the three drives' medians, not the pooled one
    (which the longest drive would set)."""
    pol = BaselinePolicy(
        n_samples=600, min_samples=120, min_periods=3, period_s=1800.0, min_period_samples=60
    )
    drive = np.arange(600.0)
    t = np.concatenate([drive, 4200.0 + drive[:100], 8400.0 + drive[:100]])
    x = np.concatenate([np.full(600, 1.0), np.full(100, 1.2), np.full(100, 3.0)])
    b, first = learn_baseline(t[:600], x[:600], np.ones(600, bool), pol)
    assert b is None and first == 600
    b, first = learn_baseline(t, x, np.ones(t.size, bool), pol)
    assert first == 600 + 100 + 60 and b.t_learnt_s == 8400.0 + 59.0
    assert b.centre == 1.2 and b.n_samples == 760
    assert learn_baseline(t, x, np.ones(t.size, bool), BaselinePolicy(600))[0].centre == 1.0


def test_a_period_with_too_few_samples_neither_counts_nor_sets_the_centre():
    pol = BaselinePolicy(
        n_samples=10, min_samples=2, min_periods=2, period_s=100.0, min_period_samples=5
    )
    t = np.array([0, 1, 2, 3, 4, 150, 151, 250, 251, 252, 253, 254], float)
    x = np.array([1, 1, 1, 1, 1, 50, 50, 2, 2, 2, 2, 2], float)
    b, first = learn_baseline(t, x, np.ones(t.size, bool), pol)
    # period 1 (t 150-151) holds 2 samples: not counted; period 2's 5th sample completes it
    assert first == t.size and b.n_samples == 12 and b.centre == 1.5


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(0, 1200), min_size=0, max_size=6),
)
def test_a_teach_in_over_periods_is_chunk_invariant_and_checkpointable(seed, cuts):
    from articulation.signal.health import BaselineLearner

    rng = np.random.default_rng(seed)
    pol = BaselinePolicy(
        n_samples=300,
        duration_s=5000.0,
        min_samples=50,
        min_periods=3,
        period_s=1800.0,
        min_period_samples=40,
    )
    t = np.sort(rng.uniform(0.0, 20_000.0, 1200))
    x = rng.lognormal(0.0, 0.2, t.size)
    valid = rng.random(t.size) < 0.7
    whole = BaselineLearner(pol)
    first = whole.feed(t, x, valid)
    part = BaselineLearner(pol)
    bounds = [0, *sorted(cuts), t.size]
    firsts = []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        firsts.append(a + part.feed(t[a:b], x[a:b], valid[a:b]))
        restored = BaselineLearner(pol)
        restored.load_state_dict(part.state_dict())
        assert restored.n_periods == part.n_periods
        part = restored
    assert part.baseline == whole.baseline
    ends = bounds[1:]
    completed = [f for f, end in zip(firsts, ends, strict=True) if f < end]
    assert (completed[0] if completed else t.size) == first


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_samples": 1}, "n_samples"),
        ({"n_samples": 5, "min_samples": 6}, "min_samples"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"scale_floor": -1.0}, "scale_floor"),
        ({"min_periods": 0}, "min_periods"),
        ({"min_period_samples": 1.5}, "min_period_samples"),
        ({"period_s": math.inf}, "period_s"),
    ],
)
def test_baseline_policy_validation(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        BaselinePolicy(**kwargs)


# -- limits ----------------------------------------------------------------------------------


def test_absolute_ladder_and_cap():
    b = Baseline(centre=0.2 * MM, scale=0.02 * MM, n_samples=100, t_learnt_s=0.0)
    np.testing.assert_allclose(resolve_thresholds(b, PLAY_LIMITS), [0.5 * MM, 1.0 * MM, 2.0 * MM])
    capped = FailureModeLimits(
        Direction.RISING,
        stop=LevelLimit(factor=10.0),
        action=LevelLimit(factor=5.0),
        warning=LevelLimit(factor=2.0),
        cap=1.5 * MM,
    )
    # 10 x 0.2 = 2 mm is held at the 1.5 mm cap; 5 x 0.2 = 1 mm and 2 x 0.2 = 0.4 mm are below it.
    np.testing.assert_allclose(resolve_thresholds(b, capped), [0.4 * MM, 1.0 * MM, 1.5 * MM])
    # A larger baseline (worn part fitted) cannot push any level past the cap.
    big = Baseline(centre=0.5 * MM, scale=0.02 * MM, n_samples=100, t_learnt_s=0.0)
    np.testing.assert_allclose(resolve_thresholds(big, capped), [1.0 * MM, 1.5 * MM, 1.5 * MM])


def test_relative_candidates_take_the_earliest():
    b = Baseline(centre=10.0, scale=2.0, n_samples=50, t_learnt_s=0.0)
    lim = FailureModeLimits(
        Direction.RISING,
        stop=LevelLimit(absolute=30.0, factor=2.5),  # min(30, 25)
        action=LevelLimit(sigmas=4.0),  # 10 + 4 x 2 = 18
        warning=LevelLimit(span_fraction=0.25),  # 10 + 0.25 x (18 - 10) = 12 (ISO 10816-3)
    )
    np.testing.assert_allclose(resolve_thresholds(b, lim), [12.0, 18.0, 25.0])


def test_levels_are_nested():
    b = Baseline(centre=10.0, scale=1.0, n_samples=50, t_learnt_s=0.0)
    lim = FailureModeLimits(
        Direction.RISING,
        stop=LevelLimit(absolute=12.0),
        action=LevelLimit(absolute=15.0),
        warning=LevelLimit(sigmas=6.0),
    )
    np.testing.assert_allclose(resolve_thresholds(b, lim), [12.0, 12.0, 12.0])


def test_falling_limits_mirror_rising():
    b = Baseline(centre=1.0, scale=0.02, n_samples=50, t_learnt_s=0.0)
    np.testing.assert_allclose(resolve_thresholds(b, STIFFNESS_LIMITS), [0.9, 0.75, 0.6])
    mirrored = FailureModeLimits(
        Direction.RISING,
        stop=LevelLimit(absolute=-0.6),
        action=LevelLimit(factor=0.75),
        warning=LevelLimit(factor=0.9),
    )
    bm = Baseline(centre=-1.0, scale=0.02, n_samples=50, t_learnt_s=0.0)
    np.testing.assert_allclose(
        resolve_thresholds(bm, mirrored), -resolve_thresholds(b, STIFFNESS_LIMITS)
    )


def test_missing_levels_are_nan():
    b = Baseline(centre=1.0, scale=0.1, n_samples=50, t_learnt_s=0.0)
    th = resolve_thresholds(b, FailureModeLimits(Direction.RISING, stop=LevelLimit(absolute=3.0)))
    assert np.isnan(th[:2]).all() and th[2] == 3.0


@pytest.mark.parametrize(
    "make",
    [
        lambda: LevelLimit(),
        lambda: LevelLimit(sigmas=-1.0),
        lambda: LevelLimit(span_fraction=1.5),
        lambda: LevelLimit(absolute=math.inf),
        lambda: FailureModeLimits(Direction.RISING, stop=LevelLimit(span_fraction=0.5)),
        lambda: FailureModeLimits(Direction.RISING, stop=LevelLimit(absolute=1.0), cap=math.inf),
    ],
)
def test_bad_limits_raise_config_error(make):
    with pytest.raises(ConfigError):
        make()


# -- event state and assessment --------------------------------------------------------------


def test_event_state_analytic():
    es = event_state(
        np.array([0.0, 1.0, 2.0, 3.0, -1.0, np.nan]),
        centre=1.0,
        stop=3.0,
        direction=Direction.RISING,
    )
    np.testing.assert_allclose(es, [1.0, 1.0, 0.5, 0.0, 1.0, np.nan])
    es_f = event_state(np.array([1.0, 0.8, 0.6, 0.5]), 1.0, 0.6, Direction.FALLING)
    np.testing.assert_allclose(es_f, [1.0, 0.5, 0.0, 0.0])
    # Baseline already beyond the stop threshold: a step at the threshold.
    np.testing.assert_array_equal(
        event_state(np.array([1.0, 3.0, 4.0]), 5.0, 3.0, "rising"), [1.0, 0.0, 0.0]
    )


@settings(max_examples=60, deadline=None)
@given(
    values=st.lists(st.floats(-1e3, 1e3), min_size=2, max_size=40),
    centre=st.floats(-100.0, 100.0),
    span=st.floats(1e-3, 100.0),
    falling=st.booleans(),
)
def test_event_state_is_bounded_and_non_increasing_with_wear(values, centre, span, falling):
    direction = Direction.FALLING if falling else Direction.RISING
    stop = centre + direction.sign * span
    x = np.sort(np.asarray(values)) * direction.sign  # ordered by growing wear
    es = event_state(x, centre, stop, direction)
    assert np.all((es >= 0.0) & (es <= 1.0))
    assert np.all(np.diff(es) <= 0.0)


def test_assessment_states_per_sample():
    b = Baseline(0.2 * MM, 0.02 * MM, 100, 0.0)
    x = np.array([0.2, 0.5, 0.7, 1.0, 1.9, 2.0, 2.5, 0.3, np.nan]) * MM
    valid = np.array([True] * 7 + [False, True])
    a = assess_failure_mode("bearing.radial_play", np.arange(9.0), x, valid, b, PLAY_LIMITS)
    assert a.state_labels() == [
        "ok",
        "warning",
        "warning",
        "action",
        "action",
        "stop",
        "stop",
        "unknown",
        "unknown",
    ]
    np.testing.assert_array_equal(a.threshold_met[3], [True, True, False])  # exactly at action
    np.testing.assert_allclose(
        a.event_state[:7], [1.0, 1.5 / 1.8, 1.3 / 1.8, 1.0 / 1.8, 0.1 / 1.8, 0.0, 0.0]
    )
    assert np.isnan(a.event_state[7:]).all() and not a.threshold_met[7:].any()
    assert np.isnan(a.thresholds[7:]).all()


def test_zone_with_undefined_lower_levels():
    b = Baseline(1.0, 0.1, 50, 0.0)
    lim = FailureModeLimits(
        Direction.RISING, stop=LevelLimit(absolute=3.0), action=LevelLimit(absolute=2.0)
    )  # no warning level
    a = assess_failure_mode(
        "m", np.arange(4.0), np.array([1.0, 2.0, 2.5, 3.0]), np.ones(4, bool), b, lim
    )
    assert a.state_labels() == ["ok", "action", "action", "stop"]
    assert not a.threshold_met[:, 0].any()


def test_no_baseline_means_unknown():
    a = assess_failure_mode("m", np.arange(3.0), np.ones(3), np.ones(3, bool), None, PLAY_LIMITS)
    assert (a.state == HealthState.UNKNOWN).all() and np.isnan(a.event_state).all()


@settings(max_examples=60, deadline=None)
@given(values=st.lists(st.floats(0.0, 5e-3), min_size=1, max_size=30))
def test_state_never_improves_with_wear(values):
    """Property: sorting samples by wear makes the zone non-decreasing and the event state
    non-increasing; each reached level implies the lower ones."""
    b = Baseline(0.2 * MM, 0.02 * MM, 100, 0.0)
    x = np.sort(np.asarray(values))
    a = assess_failure_mode(
        "m", np.arange(x.size, dtype=float), x, np.ones(x.size, bool), b, PLAY_LIMITS
    )
    assert np.all(np.diff(a.state.astype(int)) >= 0)
    assert np.all(np.diff(a.event_state) <= 0.0)
    met = a.threshold_met
    assert np.all(met[:, 2] <= met[:, 1]) and np.all(met[:, 1] <= met[:, 0])


# -- the monitor ----------------------------------------------------------------------------

INDICATORS = [
    IndicatorSpec("bearing.radial_displacement_m", "bearing", "m"),
    IndicatorSpec("metalastik_left.stiffness_ratio", "metalastik_left", "1"),
]
FAILURE_MODES = [
    FailureMode("bearing.radial_play", "bearing", "bearing.radial_displacement_m", PLAY_LIMITS),
    FailureMode(
        "bearing.play_growth",
        "bearing",
        "bearing.radial_displacement_m",
        FailureModeLimits(
            Direction.RISING, stop=LevelLimit(factor=3.0), warning=LevelLimit(sigmas=5.0)
        ),
    ),
    FailureMode(
        "metalastik_left.wear",
        "metalastik_left",
        "metalastik_left.stiffness_ratio",
        STIFFNESS_LIMITS,
    ),
]
POLICY = BaselinePolicy(n_samples=40, duration_s=3600.0, min_samples=10)


def _stream(rng, n=400):
    t = np.cumsum(rng.uniform(30.0, 90.0, n))
    play = (0.2 + 2.0 * np.linspace(0.0, 1.0, n) ** 2) * MM + 0.02 * MM * rng.standard_normal(n)
    ratio = 1.0 - 0.5 * np.linspace(0.0, 1.0, n) + 0.01 * rng.standard_normal(n)
    valid = rng.random(n) > 0.15
    play[rng.random(n) < 0.02] = np.nan
    return t, play, ratio, valid


def test_monitor_teaches_in_then_assesses(rng):
    t, play, ratio, valid = _stream(rng)
    m = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY)
    out = m.update("bearing.radial_displacement_m", t, play, valid)
    assert set(out) == {"bearing.radial_play", "bearing.play_growth"}
    b = m.baseline("bearing.radial_displacement_m")
    ok = valid & np.isfinite(play)
    ref, first = learn_baseline(t, play, valid, POLICY)
    assert b == ref
    a = out["bearing.radial_play"]
    assert (a.state[:first] == HealthState.UNKNOWN).all()
    np.testing.assert_array_equal(a.state[first:] != HealthState.UNKNOWN, ok[first:])
    assert a.state[-1] == HealthState.STOP  # play grew from 0.2 mm to 2.2 mm
    last = m.latest("bearing.radial_play")
    i = np.flatnonzero(a.state != HealthState.UNKNOWN)[-1]
    assert last.t_s == t[i] and last.state == HealthState(int(a.state[i]))
    assert last.threshold_met == dict(zip(LEVELS, a.threshold_met[i].tolist(), strict=True))
    np.testing.assert_allclose(
        m.thresholds("bearing.play_growth")[[0, 2]], [b.centre + 5.0 * b.scale, 3.0 * b.centre]
    )


def test_reset_baseline_after_part_change(rng):
    t, play, ratio, valid = _stream(rng)
    m = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY)
    m.update("bearing.radial_displacement_m", t[:300], play[:300], valid[:300])
    m.update("metalastik_left.stiffness_ratio", t[:300], ratio[:300], valid[:300])
    old = m.baseline("bearing.radial_displacement_m")
    reset = m.reset_baseline("bearing", "bearing replaced, WO-17", float(t[300]), who="depot")
    assert reset == ["bearing.radial_displacement_m"]
    assert m.baseline("bearing.radial_displacement_m") is None
    assert m.baseline("metalastik_left.stiffness_ratio") is not None  # other component kept
    assert m.latest("bearing.radial_play").state == HealthState.UNKNOWN
    new_play = 0.15 * MM + 0.01 * MM * rng.standard_normal(100)
    out = m.update("bearing.radial_displacement_m", t[300:], new_play, np.ones(100, bool))
    assert m.baseline("bearing.radial_displacement_m").centre == pytest.approx(
        0.15 * MM, abs=0.01 * MM
    )
    assert m.baseline("bearing.radial_displacement_m") != old
    assert (out["bearing.radial_play"].state[:40] == HealthState.UNKNOWN).all()
    assert (out["bearing.radial_play"].state[40:] == HealthState.OK).all()
    assert m.reset_log[0]["component"] == "bearing" and m.reset_log[0]["who"] == "depot"


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    cuts=st.lists(st.integers(0, 400), min_size=0, max_size=6),
    checkpoint=st.booleans(),
)
def test_monitor_is_chunk_invariant_and_checkpointable(seed, cuts, checkpoint):
    rng = np.random.default_rng(seed)
    t, play, ratio, valid = _stream(rng)
    name = "bearing.radial_displacement_m"
    whole = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY).update(name, t, play, valid)
    m = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY)
    bounds = [0, *sorted(cuts), t.size]
    parts = {k: [] for k in whole}
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        for k, v in m.update(name, t[a:b], play[a:b], valid[a:b]).items():
            parts[k].append(v)
        if checkpoint:
            m = HealthMonitor.from_state_dict(m.state_dict(), INDICATORS, FAILURE_MODES, POLICY)
    for k, ref in whole.items():
        got = concatenate_assessments(parts[k])
        for f in ("t_s", "value", "event_state", "threshold_met", "state", "thresholds"):
            np.testing.assert_array_equal(getattr(got, f), getattr(ref, f))


def test_state_dict_is_plain_data(rng):
    t, play, _, valid = _stream(rng)
    m = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY)
    m.update("bearing.radial_displacement_m", t[:20], play[:20], valid[:20])
    m.reset_baseline("metalastik_left", "new part", float(t[20]))

    def check(x):
        if isinstance(x, dict):
            for v in x.values():
                check(v)
        elif isinstance(x, list):
            for v in x:
                check(v)
        else:
            assert isinstance(x, (bool, int, float, str, np.ndarray)), type(x)

    check(m.state_dict())


def test_monitor_errors(rng):
    t, play, _, valid = _stream(rng)
    m = HealthMonitor(INDICATORS, FAILURE_MODES, POLICY)
    with pytest.raises(ParameterError, match="unknown indicator"):
        m.update("nope", t, play, valid)
    m.update("bearing.radial_displacement_m", t[10:20], play[10:20], valid[10:20])
    with pytest.raises(DataError, match="non-decreasing"):
        m.update("bearing.radial_displacement_m", t[:5], play[:5], valid[:5])
    with pytest.raises(DataError, match="precedes"):
        m.reset_baseline("bearing", "x", float(t[0]))
    with pytest.raises(ParameterError, match="no indicators"):
        m.reset_baseline("bumper_left", "x", float(t[30]))
    with pytest.raises(DataError, match="boolean"):
        m.update("bearing.radial_displacement_m", t[30:32], play[30:32], np.ones(2))
    with pytest.raises(ConfigError, match="unknown indicator"):
        HealthMonitor(INDICATORS[:1], FAILURE_MODES, POLICY)
