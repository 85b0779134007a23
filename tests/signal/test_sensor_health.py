"""Dropout and stuck checks of every sensor channel (articulation/signal/sensor_health.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ParameterError
from articulation.signal.sensor_health import ChannelCheck, SensorHealthParams, run_lengths

RATE_HZ = 100.0


def _events(changes):
    """(t_s, faulty, cause) of each flag change, as plain values."""
    return list(zip(changes.t_s.tolist(), changes.faulty.tolist(), changes.cause, strict=True))


def _feed(check, values, valid, k0=0):
    return _events(check.process(k0, values, valid))


def _feed_in_pieces(check, values, valid, cuts):
    events, start = [], 0
    for stop in [*cuts, values.size]:
        events += _feed(check, values[start:stop], valid[start:stop], start)
        start = stop
    return events


def test_run_lengths_count_runs_and_continue_a_carried_run():
    flags = np.array([True, True, False, True, True, True, False])
    np.testing.assert_array_equal(run_lengths(flags, 0), [1, 2, 0, 1, 2, 3, 0])
    np.testing.assert_array_equal(run_lengths(flags, 5), [6, 7, 0, 1, 2, 3, 0])
    np.testing.assert_array_equal(run_lengths(np.zeros(3, bool), 4), [0, 0, 0])


def test_a_dropout_is_flagged_at_the_sample_that_completes_its_duration():
    params = SensorHealthParams(dropout_s=0.05, stuck_s=2.0)  # 5 samples at 100 Hz
    values = np.random.default_rng(1).standard_normal(100)
    valid = np.ones(100, bool)
    valid[30:60] = False
    events = _feed(ChannelCheck(RATE_HZ, True, params), values, valid)
    assert events == [(0.34, True, "dropout"), (0.60, False, "recovered")]
    # the grid index of the first sample puts the changes on the vehicle clock
    later = _feed(ChannelCheck(RATE_HZ, True, params), values, valid, k0=1000)
    assert later == [(10.34, True, "dropout"), (10.60, False, "recovered")]


def test_a_short_gap_is_not_a_dropout():
    values = np.random.default_rng(2).standard_normal(100)
    valid = np.ones(100, bool)
    valid[30:34] = False  # 4 samples < 5
    assert len(ChannelCheck(RATE_HZ, True, SensorHealthParams()).process(0, values, valid)) == 0


def test_a_stuck_output_is_flagged_after_its_duration_only_where_tested():
    values = np.random.default_rng(3).standard_normal(500)
    values[100:400] = values[100]  # 300 identical samples = 3 s
    valid = np.ones(500, bool)
    events = _feed(ChannelCheck(RATE_HZ, True, SensorHealthParams()), values, valid)
    # 200 identical samples (2 s) are complete at sample 299
    assert events == [(2.99, True, "stuck"), (4.00, False, "recovered")]
    assert _feed(ChannelCheck(RATE_HZ, False, SensorHealthParams()), values, valid) == []


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(1, 599), max_size=8, unique=True))
def test_the_flags_do_not_depend_on_how_the_stream_is_cut(cuts):
    rng = np.random.default_rng(4)
    values = rng.standard_normal(600)
    values[200:450] = 0.25
    valid = np.ones(600, bool)
    valid[50:58] = False
    valid[470:520] = False
    whole = _feed_in_pieces(ChannelCheck(RATE_HZ, True, SensorHealthParams()), values, valid, [])
    assert [e[2] for e in whole] == [
        "dropout",
        "recovered",
        "stuck",
        "recovered",
        "dropout",
        "recovered",
    ]
    pieces = _feed_in_pieces(
        ChannelCheck(RATE_HZ, True, SensorHealthParams()), values, valid, sorted(cuts)
    )
    assert pieces == whole


def test_the_state_round_trips():
    params = SensorHealthParams(stuck_s=0.3)  # 30 identical samples
    values = np.full(50, 1.0)
    valid = np.ones(50, bool)
    a = ChannelCheck(RATE_HZ, True, params)
    assert _feed(a, values[:20], valid[:20]) == []
    b = ChannelCheck.from_state_dict(a.state_dict(), RATE_HZ, True, params)
    rest = _feed(a, values[20:], valid[20:], 20)
    assert rest == [(0.29, True, "stuck")]  # the run carried over the cut
    assert _feed(b, values[20:], valid[20:], 20) == rest


def test_a_restart_forgets_the_runs_and_keeps_the_flag():
    params = SensorHealthParams(dropout_s=0.05)
    values = np.random.default_rng(5).standard_normal(40)
    valid = np.ones(40, bool)
    valid[10:] = False  # a dropout from sample 10 on
    check = ChannelCheck(RATE_HZ, True, params)
    assert _feed(check, values[:12], valid[:12]) == []  # two missing: a run, no flag yet
    fresh = check.restarted()
    assert not fresh.faulty and fresh.state_dict()["invalid_run"] == 0
    # three more missing samples after the gap are no dropout of five
    assert _feed(fresh, values[12:15], valid[12:15], 112) == []
    assert _feed(check, values[12:15], valid[12:15], 12) == [(0.14, True, "dropout")]
    flagged = check.restarted()
    assert flagged.faulty and flagged.state_dict()["invalid_run"] == 0
    # the flag clears at the first valid sample after the gap, as without it
    assert _feed(flagged, values[:3], np.ones(3, bool), 200) == [(2.0, False, "recovered")]


def test_thresholds_must_be_positive():
    with pytest.raises(ParameterError, match="dropout_s"):
        SensorHealthParams(dropout_s=0.0)


def _reference_flags(values, valid, n_dropout, n_stuck):
    """The checks' definition in whole-array form (run_lengths), for one uncut stream from a
    fresh state: (sample index, faulty, cause) of every flag change."""
    dropout = run_lengths(~valid, 0) >= n_dropout
    stuck = np.zeros(values.size, bool)
    if n_stuck:
        prev = np.concatenate(([np.nan], values[:-1]))
        stuck = run_lengths((values == prev) & valid, 0) + 1 >= n_stuck
    faulty = dropout | stuck
    flips = np.flatnonzero(faulty != np.concatenate(([False], faulty[:-1])))
    return [
        (int(i), bool(faulty[i]), "dropout" if dropout[i] else "stuck" if stuck[i] else "recovered")
        for i in flips
    ]


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), stuck_test=st.booleans())
def test_the_compiled_run_count_is_the_whole_array_definition(seed, stuck_test):
    # quantised noise with injected equal runs, losses and a NaN, cut at random points
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 2000))
    values = np.round(rng.standard_normal(n) * rng.choice([0.5, 3.0, 50.0]))
    valid = np.ones(n, bool)
    for _ in range(int(rng.integers(0, 5))):
        a = int(rng.integers(0, n))
        values[a : a + int(rng.integers(1, 600))] = values[a]
    for _ in range(int(rng.integers(0, 4))):
        a = int(rng.integers(0, n))
        valid[a : a + int(rng.integers(1, 100))] = False
    if rng.random() < 0.2:
        values[rng.integers(0, n)] = np.nan
    check = ChannelCheck(RATE_HZ, stuck_test, SensorHealthParams(dropout_s=0.05, stuck_s=0.5))
    cuts = sorted(set(rng.integers(0, n, size=int(rng.integers(0, 6))).tolist()))
    got = [(round(t * RATE_HZ), f, c) for t, f, c in _feed_in_pieces(check, values, valid, cuts)]
    assert got == _reference_flags(values, valid, check.n_dropout, check.n_stuck)
    assert check.faulty == (got[-1][1] if got else False)
