"""The store on both backends (SQLite, PostgreSQL): one transaction per batch, an append-only
journal, resyncs, the one-process rule; SQLite's WAL mode and data-directory lock."""

from __future__ import annotations

import math
import sqlite3

import numpy as np
import pytest

from articulation.errors import DataError
from articulation.service.store import BatchCommit, Store


@pytest.fixture
def store(store_target):
    s = Store(store_target, synchronous="NORMAL")
    s.add_vehicle("v1", b"ckpt-0", {"t_s": None}, {"t_s": None})
    yield s
    s.close()


def commit(seq, **kw):
    base = {
        "vehicle_id": "v1",
        "seq": seq,
        "t_start_s": float(seq),
        "t_end_s": seq + 1.0,
        "samples": 10,
        "samples_processed": 10,
        "checkpoint": f"ckpt-{seq + 1}".encode(),
        "health": {"t_s": seq + 1.0},
        "angle": {"t_s": seq + 0.99},
    }
    base.update(kw)
    return BatchCommit(**base)


def rec(seq, t_s=0.5, alarm="a.warning"):
    return {"seq": seq, "t_s": t_s, "alarm_id": alarm, "value": math.nan, "until_s": math.nan}


def raw_execute(store_target, sql: str) -> None:
    """Run ``sql`` on a connection of the store's backend of its own (not the store's)."""
    if isinstance(store_target, str):
        import psycopg

        with psycopg.connect(store_target, autocommit=True) as con:
            con.execute(sql)
    else:
        con = sqlite3.connect(store_target)
        try:
            con.execute(sql)
        finally:
            con.close()


def test_sqlite_runs_in_wal_mode(tmp_path):
    store = Store(tmp_path / "s.sqlite3")
    store.close()
    con = sqlite3.connect(store.path)
    try:
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    finally:
        con.close()


def test_the_store_keeps_its_data_across_a_reopen(store_target, store):
    store.commit_batch(commit(0, journal=[rec(0)]))
    store.close()
    again = Store(store_target)
    try:
        assert again.vehicle("v1").last_seq == 0 and again.checkpoint("v1") == b"ckpt-1"
        assert again.journal("v1") == [
            {"seq": 0, "t_s": 0.5, "alarm_id": "a.warning", "value": None, "until_s": None}
        ]
    finally:
        again.close()


def test_a_failing_commit_writes_nothing(store):
    store.commit_batch(commit(0))
    before = (
        store.vehicle("v1"),
        store.checkpoint("v1"),
        store.batches("v1"),
        store.gaps("v1"),
        store.indicator_names("v1"),
        store.totals(),
    )
    bad_indicator = {
        "name": "x.displacement_m",
        "unit": "m",
        "t_s": np.array([1.0, 2.0]),
        "values": np.array([1.0]),
        "valid": np.array([True, True]),
    }
    # Fails after the batch row, the gap row and the journal rows were written: all roll back.
    with pytest.raises(DataError, match="differ in length"):
        store.commit_batch(commit(5, gap=(1, 4), journal=[rec(0)], indicators=[bad_indicator]))
    with pytest.raises(DataError, match="does not continue the stored journal"):
        store.commit_batch(commit(1, journal=[rec(3)]))
    with pytest.raises(DataError, match="not after the last accepted seq"):
        store.commit_batch(commit(0))
    after = (
        store.vehicle("v1"),
        store.checkpoint("v1"),
        store.batches("v1"),
        store.gaps("v1"),
        store.indicator_names("v1"),
        store.totals(),
    )
    assert after == before


def test_the_journal_is_append_only(store_target, store):
    store.commit_batch(commit(0, journal=[rec(0), rec(1)]))
    sqls = ["UPDATE journal SET t_s = 9", "DELETE FROM journal"]
    if isinstance(store_target, str):
        sqls.append("TRUNCATE journal")  # PostgreSQL's TRUNCATE fires no row trigger
    for sql in sqls:
        with pytest.raises(Exception, match="append-only"):
            raw_execute(store_target, sql)
    assert [r["seq"] for r in store.journal("v1")] == [0, 1]


def test_indicators_keep_nan_as_missing_and_filter_half_open(store):
    ind = {
        "name": "m.displacement_m",
        "unit": "m",
        "t_s": np.array([1.0, 2.0, 3.0]),
        "values": np.array([1e-5, np.nan, 3e-5]),
        "valid": np.array([True, False, True]),
    }
    store.commit_batch(commit(0, indicators=[ind]))
    s = store.indicator_history("v1", "m.displacement_m", 1.0, 3.0, 100)
    assert s.unit == "m" and s.t_s.tolist() == [1.0, 2.0] and not s.truncated
    assert s.values[0] == 1e-5 and math.isnan(s.values[1])
    assert s.valid.tolist() == [True, False]
    assert store.indicator_names("v1") == [("m.displacement_m", "m", 3)]
    assert store.indicator_history("v1", "nope", 0, 9, 10) is None


def test_a_gap_is_recorded_with_its_bounds_and_counted_with_samples_and_snapshots(store):
    store.commit_batch(commit(0, snapshot=True))
    store.commit_batch(commit(3, gap=(1, 2), samples=7, samples_processed=7))
    v = store.vehicle("v1")
    assert (v.last_seq, v.n_batches, v.n_samples, v.n_gaps, v.n_missing_batches) == (3, 2, 17, 1, 2)
    (g,) = store.gaps("v1")
    assert (g.first_seq, g.last_seq, g.after_t_end_s, g.before_t_start_s) == (1, 2, 1.0, 3.0)
    assert [t for t, _, _ in store.health_snapshots("v1", -math.inf, math.inf, 10)] == [1.0]
    assert store.latest_health("v1") == {"t_s": 4.0}
    assert store.totals()["samples_accepted"] == store.totals()["samples_processed"] == 17


def test_a_resync_keeps_its_rule_and_changes_nothing_when_refused(store):
    """Reason and target seq (DataError), too many batches moved or too far a jump (StateError):
    refused before anything is written; an accepted move is recorded with what it took out."""
    from articulation.batches import MAX_SEQ
    from articulation.errors import StateError

    for seq in (0, 1, 2):
        store.commit_batch(commit(seq))

    def state():
        return store.vehicle("v1"), store.batches("v1"), store.gaps("v1"), store.resyncs("v1")

    before = state()
    for reason in ("", "  \t", None):
        with pytest.raises(DataError, match="needs a reason"):
            store.resync_seq("v1", 1, who="alice", reason=reason, max_seq_jump=10)
    for bad in (-1, MAX_SEQ + 1, 1.5, True, "1"):
        with pytest.raises(DataError, match="next_seq must be an integer"):
            store.resync_seq("v1", bad, who="alice", reason="x", max_seq_jump=10)
    with pytest.raises(DataError, match="no vehicle 'v9'"):
        store.resync_seq("v9", 1, who="alice", reason="x", max_seq_jump=10)
    with pytest.raises(StateError, match="take 2 accepted batches out .* more than 1"):
        store.resync_seq("v1", 1, who="alice", reason="x", max_seq_jump=10, max_moved=1)
    with pytest.raises(StateError, match=r"lies 11 past .* max_seq_jump \(10\)"):
        store.resync_seq("v1", 13, who="alice", reason="x", max_seq_jump=10)
    assert state() == before

    rec = store.resync_seq("v1", 1, who="alice", reason="restarted", max_seq_jump=10)
    assert (rec.previous_last_seq, rec.last_seq, rec.next_seq) == (2, 0, 1)
    assert [b.seq for b in rec.moved_batches] == [1, 2] and rec.gap is None
    assert store.resyncs("v1") == [rec]
    assert store.vehicle("v1").last_seq == 0 and [b.seq for b in store.batches("v1")] == [0]


def test_a_data_dir_lock_refuses_a_second_holder_until_released(tmp_path):
    from articulation.errors import StateError
    from articulation.service.store import DataDirLock

    first = DataDirLock(tmp_path)
    with pytest.raises(StateError, match="in use by another service process"):
        DataDirLock(tmp_path)
    first.release()
    DataDirLock(tmp_path).release()  # free again once released


@pytest.mark.usefixtures("store_backend")
def test_a_second_app_on_the_same_store_refuses_to_start(settings):
    from fastapi.testclient import TestClient

    from articulation.errors import StateError
    from articulation.service import create_app

    with TestClient(create_app(settings)):
        with pytest.raises(StateError, match="in use"):
            with TestClient(create_app(settings)):
                pass
    with TestClient(create_app(settings)) as c:  # and starts again once the first stopped
        assert c.get("/readyz").json()["status"] == "ready"
