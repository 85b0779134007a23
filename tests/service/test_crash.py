"""Crash safety: SIGKILL ``articulation serve`` in the middle of a stream, restart it, resend from
the last acknowledged batch; the final alarm journal, health, fused angle, indicator history and
accepted batches equal those of an uninterrupted run; on both store backends (SQLite, and
PostgreSQL, where the kill ends the server's connection in the middle of its transaction)."""

from __future__ import annotations

import sqlite3
import threading
import time

import httpx
import pytest
from fastapi.testclient import TestClient

from articulation.batches import batch_to_arrow
from articulation.service import create_app
from articulation.service.schemas import ARROW_MEDIA_TYPE
from articulation.service.store import Store
from tests.service.conftest import Tokens, make_settings, tokens_for
from tests.service.factories import make_batch

# a served process killed and restarted: make test only
pytestmark = pytest.mark.slow

SEQS = list(range(9))
DROPOUT = {3: ("angle.primary",)}  # the primary sensor drops out: its alarm fires in both runs


def batch(seq):
    return make_batch("bus-1", seq, dropout=DROPOUT.get(seq, ()))


KILL_AFTER = 4  # acknowledged batches before the kill


def final_state(get) -> dict:
    """Everything the comparison covers, read through the API."""
    out = {
        p: get(f"/v1/vehicles/bus-1{p}")
        for p in (
            "/health",
            "/angle",
            "/alarms?which=all",
            "/indicators",
            "/indicators/bearing.displacement_m",
            "/alarms/journal?limit=100000",
        )
    }
    batches = get("/v1/vehicles/bus-1/batches")
    out["batches"] = [
        (b["seq"], b["t_start_s"], b["t_end_s"], b["samples"], b["samples_processed"])
        for b in batches["batches"]
    ]
    out["gaps"] = batches["gaps"]
    v = get("/v1/vehicles/bus-1")
    out["counters"] = {
        k: v[k]
        for k in (
            "last_seq",
            "n_batches",
            "n_samples",
            "n_samples_processed",
            "n_gaps",
            "journal_entries",
        )
    }
    return out


def reference_run(tmp_path) -> dict:
    app = create_app(make_settings(tmp_path / "reference"))
    with TestClient(app) as c:
        tok = Tokens.create(app.state.store)
        for s in SEQS:
            r = c.post(
                "/v1/vehicles/bus-1/batches",
                content=batch_to_arrow(batch(s)),
                headers={**tok.h("ingest"), "content-type": ARROW_MEDIA_TYPE},
            )
            assert r.json()["status"] == "accepted"
        return final_state(lambda p: c.get(p, headers=tok.h("read")).json())


def test_sigkill_mid_stream_then_resend_equals_an_uninterrupted_run(
    tmp_path, server_process, store_setting
):
    expected = reference_run(tmp_path)
    assert len(expected["/alarms/journal?limit=100000"]["entries"]) > 0

    data_dir = tmp_path / "data"
    tok = tokens_for(data_dir, store_setting)
    bodies = {s: batch_to_arrow(batch(s)) for s in SEQS}
    ingest_h = {**tok.h("ingest"), "content-type": ARROW_MEDIA_TYPE}

    first = server_process(store=store_setting).start()
    last_acked = None
    with httpx.Client(base_url=first.url, timeout=30) as c:
        for s in SEQS[:KILL_AFTER]:
            r = c.post("/v1/vehicles/bus-1/batches", content=bodies[s], headers=ingest_h)
            assert r.status_code == 200
            last_acked = s
    # The next batch is in flight when the process dies.
    in_flight = SEQS[KILL_AFTER]
    outcome = {}

    def send():
        try:
            with httpx.Client(base_url=first.url, timeout=30) as c:
                outcome["r"] = c.post(
                    "/v1/vehicles/bus-1/batches", content=bodies[in_flight], headers=ingest_h
                )
        except httpx.TransportError as exc:
            outcome["error"] = exc

    th = threading.Thread(target=send)
    th.start()
    time.sleep(0.005)
    first.kill()
    th.join(30)
    assert not th.is_alive()

    # The store survived the kill intact and holds a consistent prefix of the stream.
    if store_setting is None:
        con = sqlite3.connect(data_dir / "articulation.sqlite3")
        try:
            assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        finally:
            con.close()
    store = Store(store_setting or data_dir / "articulation.sqlite3")
    try:
        stored = [b.seq for b in store.batches("bus-1")]
    finally:
        store.close()
    assert stored in (SEQS[:KILL_AFTER], SEQS[: KILL_AFTER + 1])

    second = server_process(store=store_setting).start()
    with httpx.Client(base_url=second.url, timeout=30) as c:
        # Resend from the last acknowledged batch, as a client that lost the in-flight answer.
        statuses = []
        for s in SEQS[SEQS.index(last_acked) :]:
            r = c.post("/v1/vehicles/bus-1/batches", content=bodies[s], headers=ingest_h)
            assert r.status_code == 200, r.text
            statuses.append(r.json()["status"])
        assert statuses[0] == "duplicate"
        assert statuses.count("duplicate") == len(stored) - KILL_AFTER + 1
        got = final_state(lambda p: c.get(p, headers=tok.h("read")).json())
    assert got == expected
