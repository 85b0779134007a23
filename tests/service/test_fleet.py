"""Property: for any order of sequence numbers a client may send (retries, skips, late ones),
the fleet accepts, acknowledges again or refuses each exactly as a simple model says, records
exactly the skipped numbers as gaps, and ends in the state of a monitor fed only the accepted
batches in order."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from articulation.checkpoint import dumps, loads
from articulation.errors import DataError, ParameterError
from articulation.jsondata import json_ready
from articulation.layout import default_layout
from articulation.service.documents import health_document
from articulation.service.fleet import Fleet
from articulation.service.problems import ConflictError
from articulation.service.store import Store
from articulation.signal.monitor import VehicleMonitor
from tests.service.factories import make_batch

DURATION_S = 0.25


def batch(seq):
    return make_batch("v", seq, duration_s=DURATION_S)


@settings(
    max_examples=10,
    deadline=None,
    derandomize=True,
    database=None,
    # new_store_target gives a fresh store at each call, so sharing it among examples is fine
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(st.lists(st.integers(0, 7), min_size=1, max_size=7))
def test_any_seq_order_is_taken_refused_and_gap_recorded_as_the_twin_monitor_says(
    new_store_target, seqs
):
    store = Store(new_store_target(), synchronous="OFF")  # a fresh store for each example
    try:
        fleet = Fleet(store, default_layout())
        fleet.register("v")
        twin = VehicleMonitor("v")
        accepted: list[int] = []
        gaps: list[tuple[int, int]] = []
        for s in seqs:
            if s in accepted:
                assert fleet.ingest("v", batch(s)).status == "duplicate"
                continue
            if accepted and s < accepted[-1]:
                try:
                    fleet.ingest("v", batch(s))
                    raise AssertionError("a late seq was accepted")
                except ConflictError:
                    continue
            # The twin decides whether the monitor takes the batch; the fleet must agree,
            # and on refusal keep the state it had (the twin restarts from its checkpoint).
            saved = dumps(twin.state_dict())
            try:
                twin.process(batch(s))
                twin_ok = True
            except DataError:
                twin = VehicleMonitor.from_state_dict(loads(saved))
                twin_ok = False
            try:
                out = fleet.ingest("v", batch(s))
            except DataError:
                assert not twin_ok
                continue
            assert twin_ok and out.status == "accepted"
            if accepted and s > accepted[-1] + 1:
                gaps.append((accepted[-1] + 1, s - 1))
                assert out.gap[:2] == gaps[-1]
            else:
                assert out.gap is None
            accepted.append(s)
        assert [b.seq for b in store.batches("v")] == accepted
        assert [(g.first_seq, g.last_seq) for g in store.gaps("v")] == gaps
        rec = store.vehicle("v")
        assert rec.n_samples == rec.n_samples_processed == sum(batch(s).n_samples for s in accepted)
        assert rec.n_missing_batches == sum(b - a + 1 for a, b in gaps)
        assert store.journal("v", 0, 10**6) == json_ready(
            twin.alarms.journal.to_records(), nonfinite="null"
        )
        assert store.latest_health("v") == json_ready(
            health_document(twin.health()), nonfinite="null"
        )
        assert store.checkpoint("v") == dumps(twin.state_dict())
        if accepted:
            assert math.isclose(rec.last_t_end_s, (accepted[-1] + 1) * DURATION_S)
    finally:
        store.close()


def test_register_refuses_an_id_the_path_parameter_refuses(tmp_path):
    store = Store(tmp_path / "f.sqlite3", synchronous="OFF")
    try:
        fleet = Fleet(store, default_layout())
        for bad in ("bad id!", "bus-1\n", "x" * 33, ""):
            with pytest.raises(ParameterError, match="does not match"):
                fleet.register(bad)
        assert store.vehicles() == []
    finally:
        store.close()


def test_the_stored_journal_keeps_the_transitions_delivered_at_a_restart_after_a_gap(tmp_path):
    # Batch 3 (30-40 s) is lost: the wear alarms' first assessed conditions (at 30 s, the end
    # of batch 2) reach the alarm engine only when the monitor restarts its estimators at
    # batch 4. The service stores the journal of each update, so they must be in batch 4's.
    from articulation.signal import health as hl
    from articulation.signal.monitor import MonitorConfig
    from tests.signal.synthetic_streams import synthetic_batches

    config = MonitorConfig(
        baseline=hl.BaselinePolicy(n_samples=20, duration_s=1e9, min_samples=10),
        wear_on_delay_s=2.0,
        wear_off_delay_s=2.0,
    )

    class TeachFast(VehicleMonitor):
        def __init__(self, vehicle_id, layout=None, config_=None):
            super().__init__(vehicle_id, layout, config_ or config)

    store = Store(tmp_path / "f.sqlite3", synchronous="OFF")
    try:
        fleet = Fleet(store, default_layout(), monitor_class=TeachFast)
        fleet.register("bus-1")
        batches = synthetic_batches(60.0, [10.0, 20.0, 30.0, 40.0, 50.0])
        for b in batches[:3] + batches[4:]:
            fleet.ingest("bus-1", b)
        engine = fleet.slot("bus-1").monitor.alarms.journal
        assert any(e.t_s == 30.0 for e in engine.entries)
        assert store.journal("bus-1", 0, 10**6) == json_ready(engine.to_records(), nonfinite="null")
    finally:
        store.close()
