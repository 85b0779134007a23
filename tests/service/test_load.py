"""Loopback load: 20 simulated vehicles ingesting in real time against ``articulation serve``.

Nothing may be lost: every batch accepted, and the samples the service accepted equal the samples
its monitors processed (both counted in the store, in each batch's own transaction). The
p50/p99 latencies of ingest and of health queries are reported (``record_property`` and stdout).
The default duration is short for the suite; ``ARTICULATION_LOAD_TEST_S`` sets it, and
``bench/bench_service.py --load`` runs the full minute.
"""

from __future__ import annotations

import json
import os

import httpx
import pytest

from articulation.service.auth import create_token
from articulation.service.store import Store
from tests.service.factories import make_batch
from tests.service.loadgen import ARROW, encoded_batches, run_load

N_VEHICLES = 20


@pytest.mark.slow
def test_twenty_vehicles_in_real_time_lose_nothing(tmp_path, server_process, record_property):
    duration_s = int(float(os.environ.get("ARTICULATION_LOAD_TEST_S", "3")))
    vids = [f"veh-{i:02d}" for i in range(N_VEHICLES)]
    data_dir = tmp_path / "data"
    store = Store(data_dir / "articulation.sqlite3", synchronous="NORMAL")
    ingest = {"Authorization": f"Bearer {create_token(store, 'ingest', 'gateway', vids)}"}
    read = {"Authorization": f"Bearer {create_token(store, 'read', 'depot')}"}
    store.close()
    template = [make_batch("t", s) for s in range(duration_s)]  # 1-s batches
    bodies = {v: encoded_batches(v, duration_s, 1.0, "arrow", template) for v in vids}
    server = server_process(vehicles=vids).start()

    res = run_load(
        server.url,
        ingest,
        read,
        bodies,
        content_type=ARROW,
        batch_period_s=1.0,
        health_rate_hz=10.0,
        deadline_s=duration_s + 120.0,
    )

    summary = res.summary()
    print("\nload:", json.dumps(summary))
    for k in ("ingest_p50_ms", "ingest_p99_ms", "health_p50_ms", "health_p99_ms"):
        record_property(k, round(summary[k], 2))
    assert res.errors == []
    assert res.statuses == {"accepted": N_VEHICLES * duration_s}
    assert summary["health_queries"] > 0
    with httpx.Client(base_url=server.url, timeout=30) as c:
        totals = c.get("/v1/service/stats", headers=read).json()["totals"]
        expected = N_VEHICLES * sum(b.n_samples for b in template)
        assert totals["samples_accepted"] == totals["samples_processed"] == expected
        assert totals["batches"] == N_VEHICLES * duration_s and totals["gaps"] == 0
        for v in c.get("/v1/vehicles", headers=read).json()["vehicles"]:
            assert (v["last_seq"], v["n_batches"]) == (duration_s - 1, duration_s)
