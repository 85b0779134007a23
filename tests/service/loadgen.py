"""Loopback load: simulated vehicles posting batches to a running service, with latencies.

Used by ``test_load.py`` (a few seconds) and ``bench/bench_service.py`` (the full minute and the
throughput runs). Batch bodies are encoded before the clock starts, so the client spends its
CPU on HTTP only; one thread per vehicle keeps its own keep-alive connection, and a separate
thread queries health at a fixed rate.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field

import httpx
import numpy as np

from articulation.batches import Batch, batch_to_arrow
from articulation.service.schemas import ARROW_MEDIA_TYPE
from tests.service.factories import make_batch


def encoded_batches(
    vehicle_id: str, n: int, duration_s: float, encoding: str, template: list[Batch] | None = None
) -> list[tuple[int, bytes, int]]:
    """``(seq, body, samples)`` for batches 0..n-1 of a vehicle, JSON or Arrow encoded.

    ``template`` (batches of another vehicle) is relabelled instead of synthesising anew,
    which saves the client's CPU when many vehicles send the same signal.
    """
    out = []
    for seq in range(n):
        b = (
            template[seq]
            if template is not None
            else make_batch(vehicle_id, seq, duration_s=duration_s)
        )
        b = Batch(vehicle_id, b.seq, b.t_start_s, b.t_end_s, b.blocks)
        body = batch_to_arrow(b) if encoding == "arrow" else json.dumps(b.to_dict()).encode()
        out.append((seq, body, b.n_samples))
    return out


@dataclass
class LoadResult:
    """What a load run measured (latencies in s, wall time in s)."""

    wall_s: float
    sent_samples: int
    sent_batches: int
    ingest_latency_s: list[float] = field(default_factory=list)
    health_latency_s: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    statuses: dict[str, int] = field(default_factory=dict)

    @staticmethod
    def _q(x, p):
        return float(np.percentile(x, p)) if len(x) else float("nan")

    def summary(self) -> dict:
        return {
            "wall_s": self.wall_s,
            "batches": self.sent_batches,
            "samples": self.sent_samples,
            "samples_per_s": self.sent_samples / self.wall_s if self.wall_s else 0.0,
            "ingest_p50_ms": 1e3 * self._q(self.ingest_latency_s, 50),
            "ingest_p99_ms": 1e3 * self._q(self.ingest_latency_s, 99),
            "ingest_max_ms": 1e3 * max(self.ingest_latency_s, default=float("nan")),
            "health_queries": len(self.health_latency_s),
            "health_p50_ms": 1e3 * self._q(self.health_latency_s, 50),
            "health_p99_ms": 1e3 * self._q(self.health_latency_s, 99),
            "errors": len(self.errors),
            "statuses": dict(self.statuses),
        }


def run_load(
    base_url: str,
    ingest_headers: dict,
    read_headers: dict,
    bodies: dict[str, list[tuple[int, bytes, int]]],
    *,
    content_type: str,
    batch_period_s: float | None,
    health_rate_hz: float = 0.0,
    deadline_s: float = 600.0,
) -> LoadResult:
    """Send every vehicle's batches concurrently, one thread per vehicle.

    Parameters
    ----------
    bodies : dict
        Vehicle id -> ``(seq, body, samples)`` in order (:func:`encoded_batches`).
    batch_period_s : float or None
        Pace of each vehicle, s between batch starts (real time: the batch duration); None
        sends back to back.
    health_rate_hz : float
        Health queries per second over all vehicles (round robin), 0 for none.
    deadline_s : float
        Hard stop for the whole run, s.
    """
    lock = threading.Lock()
    res = LoadResult(0.0, 0, 0)
    stop = threading.Event()
    t_start = time.monotonic()
    hard = t_start + deadline_s

    def vehicle(k: int, vid: str, items):
        phase = k / len(bodies)  # vehicles are not synchronised: spread them over the period
        with httpx.Client(base_url=base_url, timeout=60.0) as c:
            for i, (seq, body, n) in enumerate(items):
                if batch_period_s is not None:
                    wait = t_start + (i + phase) * batch_period_s - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                if time.monotonic() > hard:
                    break
                t0 = time.perf_counter()
                try:
                    r = c.post(
                        f"/v1/vehicles/{vid}/batches",
                        content=body,
                        headers={**ingest_headers, "content-type": content_type},
                    )
                    dt = time.perf_counter() - t0
                    status = (
                        r.json().get("status", str(r.status_code))
                        if r.status_code == 200
                        else str(r.status_code)
                    )
                except httpx.HTTPError as exc:
                    dt, status = time.perf_counter() - t0, f"error:{type(exc).__name__}"
                with lock:
                    res.ingest_latency_s.append(dt)
                    res.statuses[status] = res.statuses.get(status, 0) + 1
                    if status == "accepted":
                        res.sent_samples += n
                        res.sent_batches += 1
                    else:
                        res.errors.append(f"{vid} seq {seq}: {status}")

    def health():
        vids = list(bodies)
        k = 0
        with httpx.Client(base_url=base_url, timeout=60.0) as c:
            while not stop.is_set() and time.monotonic() < hard:
                t0 = time.perf_counter()
                r = c.get(f"/v1/vehicles/{vids[k % len(vids)]}/health", headers=read_headers)
                dt = time.perf_counter() - t0
                with lock:
                    res.health_latency_s.append(dt)
                    if r.status_code != 200:
                        res.errors.append(f"health {r.status_code}")
                k += 1
                stop.wait(1.0 / health_rate_hz)

    threads = [
        threading.Thread(target=vehicle, args=(k, v, items))
        for k, (v, items) in enumerate(bodies.items())
    ]
    hq = threading.Thread(target=health) if health_rate_hz > 0 else None
    for th in threads:
        th.start()
    if hq:
        hq.start()
    for th in threads:
        th.join(max(1.0, hard - time.monotonic()))
    res.wall_s = time.monotonic() - t_start
    stop.set()
    if hq:
        hq.join(10)
    return res


ARROW = ARROW_MEDIA_TYPE
JSON = "application/json"
