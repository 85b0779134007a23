"""Dropout and stuck checks of every sensor channel (articulation/signal/sensor_health.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ParameterError
from articulation.signal.sensor_health import ChannelCheck, SensorHealthParams, run_lengths

RATE_HZ = 100.0


def _grid_time(k0):
    return lambda index: (k0 + np.asarray(index)) / RATE_HZ


def _feed_in_pieces(check, values, valid, cuts):
    events, start = [], 0
    for stop in [*cuts, values.size]:
        events += check.feed(values[start:stop], valid[start:stop], _grid_time(start))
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
    events = ChannelCheck(RATE_HZ, True, params).feed(values, valid, _grid_time(0))
    assert events == [(0.34, True, "dropout"), (0.60, False, "recovered")]


def test_a_short_gap_is_not_a_dropout():
    values = np.random.default_rng(2).standard_normal(100)
    valid = np.ones(100, bool)
    valid[30:34] = False  # 4 samples < 5
    assert (
        ChannelCheck(RATE_HZ, True, SensorHealthParams()).feed(values, valid, _grid_time(0)) == []
    )


def test_a_stuck_output_is_flagged_after_its_duration_only_where_tested():
    values = np.random.default_rng(3).standard_normal(500)
    values[100:400] = values[100]  # 300 identical samples = 3 s
    valid = np.ones(500, bool)
    events = ChannelCheck(RATE_HZ, True, SensorHealthParams()).feed(values, valid, _grid_time(0))
    # 200 identical samples (2 s) are complete at sample 299
    assert events == [(2.99, True, "stuck"), (4.00, False, "recovered")]
    assert (
        ChannelCheck(RATE_HZ, False, SensorHealthParams()).feed(values, valid, _grid_time(0)) == []
    )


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
    values = np.full(50, 1.0)
    valid = np.ones(50, bool)
    a = ChannelCheck(RATE_HZ, True, SensorHealthParams())
    a.feed(values[:30], valid[:30], _grid_time(0))
    b = ChannelCheck(RATE_HZ, True, SensorHealthParams())
    b.load_state_dict(a.state_dict())
    assert a.feed(values[30:], valid[30:], _grid_time(30)) == b.feed(
        values[30:], valid[30:], _grid_time(30)
    )


def test_thresholds_must_be_positive():
    with pytest.raises(ParameterError, match="dropout_s"):
        SensorHealthParams(dropout_s=0.0)
