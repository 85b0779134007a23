"""Service benchmark: samples per second ingested and processed end to end by one worker.

Three parts (issue 5, "A benchmark" and "A load test"):

1. **breakdown** (in process, no HTTP): the cost of one batch through decode (JSON, Arrow),
   ``VehicleMonitor.process``, checkpoint encoding and the SQLite commit, per bus-second;
2. **throughput**: ``articulation serve`` (one uvicorn worker, its own process) fed back to
   back by client threads in this process over loopback, JSON and Arrow, 1-s and 10-s
   batches; reported in samples/s and in bus-equivalents (all channels of ``default_layout()``
   at their rates, 37 666 samples/s), the target being >= 50 with Arrow;
3. **load** (``--load``): 20 vehicles in real time for a minute, nothing lost, p50/p99 of
   ingest and health queries.

Bodies are built once and relabelled per vehicle and sequence number (the values repeat from
batch to batch; the alignment events, absolute timestamps, are left out), so the client spends
its CPU on HTTP, not on encoding.
Run from the repository root: ``.venv/bin/python bench/bench_service.py [--load]``.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the repository root (for tests.service.*), never the package

import httpx  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402

from articulation.batches import Batch, Block, batch_to_arrow  # noqa: E402
from articulation.checkpoint import dumps  # noqa: E402
from articulation.layout import default_layout  # noqa: E402
from articulation.service.auth import create_token  # noqa: E402
from articulation.service.codec import decode_arrow, decode_json  # noqa: E402
from articulation.service.fleet import Fleet  # noqa: E402
from articulation.service.schemas import ARROW_MEDIA_TYPE  # noqa: E402
from articulation.service.store import Store  # noqa: E402
from tests.service.conftest import ServerProcess  # noqa: E402
from tests.service.factories import bus_samples_per_s, make_batch  # noqa: E402
from tests.service.loadgen import ARROW, encoded_batches, run_load  # noqa: E402

BUS = bus_samples_per_s()


class Relabeller:
    """Pre-encoded body of one batch, re-stamped with a vehicle, seq and interval per call."""

    def __init__(self, template: Batch, encoding: str) -> None:
        # Event timestamps are absolute, so they cannot be relabelled: send those blocks empty.
        layout = default_layout()
        template = Batch(
            template.vehicle_id,
            template.seq,
            template.t_start_s,
            template.t_end_s,
            {
                c: (Block(np.zeros(0)) if layout.channel(c).is_event else b)
                for c, b in template.blocks.items()
            },
        )
        self.d = template.duration_s
        self.n = template.n_samples
        self.encoding = encoding
        if encoding == "json":
            chans = json.dumps(template.to_dict()["channels"], separators=(",", ":"))
            self._tail = ',"channels":' + chans + "}"
        else:
            self._table = pa.ipc.open_stream(batch_to_arrow(template)).read_all()

    def body(self, vehicle_id: str, seq: int) -> bytes:
        t0, t1 = seq * self.d, (seq + 1) * self.d
        if self.encoding == "json":
            head = f'{{"vehicle_id":"{vehicle_id}","seq":{seq},"t_start_s":{t0!r},"t_end_s":{t1!r}'
            return (head + self._tail).encode()
        t = self._table.replace_schema_metadata(
            {"vehicle_id": vehicle_id, "seq": str(seq), "t_start_s": repr(t0), "t_end_s": repr(t1)}
        )
        sink = io.BytesIO()
        with pa.ipc.new_stream(sink, t.schema) as w:
            w.write_table(t)
        return sink.getvalue()


def breakdown(batch_s: float, n: int = 20) -> dict:
    """Per-batch cost of each step, in process, ms; and bus-equivalents per core."""
    layout = default_layout()
    with tempfile.TemporaryDirectory() as d:
        store = Store(Path(d) / "b.sqlite3", synchronous="NORMAL")
        fleet = Fleet(store, layout)
        fleet.register("b")
        fleet.warm_up()
        tmpl = make_batch("b", 0, duration_s=batch_s)
        arrow, js = Relabeller(tmpl, "arrow"), Relabeller(tmpl, "json")
        t = {
            "decode_arrow": 0.0,
            "decode_json": 0.0,
            "ingest": 0.0,
            "process": 0.0,
            "checkpoint": 0.0,
        }
        for seq in range(n):
            a, j = arrow.body("b", seq), js.body("b", seq)
            t0 = time.perf_counter()
            decode_json(j, layout)
            t1 = time.perf_counter()
            b = decode_arrow(a, layout)
            t2 = time.perf_counter()
            fleet.ingest("b", b)
            t3 = time.perf_counter()
            t["decode_json"] += t1 - t0
            t["decode_arrow"] += t2 - t1
            t["ingest"] += t3 - t2
        mon = fleet.slot("b").monitor
        for seq in range(n, 2 * n):  # the monitor alone, and its checkpoint, on the same data
            b = decode_arrow(arrow.body("b", seq), layout)
            t0 = time.perf_counter()
            mon.process(b)
            t1 = time.perf_counter()
            dumps(mon.state_dict())
            t["process"] += t1 - t0
            t["checkpoint"] += time.perf_counter() - t1
        store.close()
    per = {k: 1e3 * v / n for k, v in t.items()}
    per["bus_equivalents_per_core_arrow"] = batch_s / ((per["decode_arrow"] + per["ingest"]) / 1e3)
    per["bus_equivalents_per_core_json"] = batch_s / ((per["decode_json"] + per["ingest"]) / 1e3)
    return {"batch_s": batch_s, **{k: round(v, 2) for k, v in per.items()}}


def throughput(
    encoding: str,
    batch_s: float,
    vehicles: int,
    seconds: float,
    synchronous: str,
    bridge: bool = False,
) -> dict:
    """End to end through one ``articulation serve`` worker, back to back, ``seconds`` long;
    with ``bridge`` the server also logs every update to the Rerun live view (.rrd files)."""
    with tempfile.TemporaryDirectory() as d:
        vids = [f"bench-{i:02d}" for i in range(vehicles)]
        store = Store(Path(d) / "data" / "articulation.sqlite3", synchronous=synchronous)
        hdr = {
            "Authorization": f"Bearer {create_token(store, 'ingest', 'bench', vids)}",
            "content-type": ARROW_MEDIA_TYPE if encoding == "arrow" else "application/json",
        }
        read = {"Authorization": f"Bearer {create_token(store, 'read', 'r')}"}
        store.close()
        server = ServerProcess(
            Path(d) / "data",
            vehicles=vids,
            extra_env={
                "ARTICULATION_SQLITE_SYNCHRONOUS": synchronous,
                "ARTICULATION_MAX_BODY_BYTES": str(64 * 2**20),
                "CI": "1",
            },
            extra_args=("--rerun-save", str(Path(d) / "rrd")) if bridge else (),
        )
        server.start()
        rel = Relabeller(make_batch("t", 0, duration_s=batch_s), encoding)
        counts = {"samples": 0, "batches": 0, "errors": 0}
        lock = threading.Lock()
        stop_at = time.monotonic() + seconds

        def client(vid):
            seq = 0
            with httpx.Client(base_url=server.url, timeout=120) as c:
                while time.monotonic() < stop_at:
                    r = c.post(
                        f"/v1/vehicles/{vid}/batches", content=rel.body(vid, seq), headers=hdr
                    )
                    with lock:
                        if r.status_code == 200 and r.json()["status"] == "accepted":
                            counts["samples"] += rel.n
                            counts["batches"] += 1
                        else:
                            counts["errors"] += 1
                    seq += 1

        try:
            t0 = time.monotonic()
            threads = [threading.Thread(target=client, args=(v,)) for v in vids]
            for th in threads:
                th.start()
            for th in threads:
                th.join()
            wall = time.monotonic() - t0
            totals = httpx.get(server.url + "/v1/service/stats", headers=read, timeout=30).json()[
                "totals"
            ]
        finally:
            server.stop()
    sps = counts["samples"] / wall
    return {
        "encoding": encoding,
        "batch_s": batch_s,
        "vehicles": vehicles,
        "bridge": bridge,
        "synchronous": synchronous,
        "wall_s": round(wall, 2),
        "batches": counts["batches"],
        "errors": counts["errors"],
        "samples_per_s": round(sps),
        "bus_equivalents": round(sps / BUS, 1),
        "nothing_lost": totals["samples_accepted"]
        == totals["samples_processed"]
        == counts["samples"],
    }


def load(seconds: int, vehicles: int = 20) -> dict:
    """``vehicles`` in real time (1-s batches) for ``seconds``, health queried at 10 Hz."""
    with tempfile.TemporaryDirectory() as d:
        vids = [f"veh-{i:02d}" for i in range(vehicles)]
        store = Store(Path(d) / "data" / "articulation.sqlite3", synchronous="NORMAL")
        ingest = {"Authorization": f"Bearer {create_token(store, 'ingest', 'gw', vids)}"}
        read = {"Authorization": f"Bearer {create_token(store, 'read', 'r')}"}
        store.close()
        template = [make_batch("t", s) for s in range(seconds)]
        bodies = {v: encoded_batches(v, seconds, 1.0, "arrow", template) for v in vids}
        server = ServerProcess(Path(d) / "data", vehicles=vids).start()
        try:
            res = run_load(
                server.url,
                ingest,
                read,
                bodies,
                content_type=ARROW,
                batch_period_s=1.0,
                health_rate_hz=10.0,
                deadline_s=seconds + 300,
            )
            totals = httpx.get(server.url + "/v1/service/stats", headers=read, timeout=30).json()[
                "totals"
            ]
        finally:
            server.stop()
    s = res.summary()
    s["nothing_lost"] = (
        not res.errors
        and totals["samples_accepted"] == totals["samples_processed"] == res.sent_samples
    )
    s["vehicles"] = vehicles
    return {k: (round(v, 2) if isinstance(v, float) else v) for k, v in s.items()}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=15.0, help="length of each throughput run")
    p.add_argument("--vehicles", type=int, default=4, help="concurrent senders (throughput)")
    p.add_argument("--batch-s", type=float, nargs="+", default=[1.0, 10.0])
    p.add_argument("--encodings", nargs="+", default=["arrow", "json"])
    p.add_argument("--synchronous", default="NORMAL", choices=["NORMAL", "FULL"])
    p.add_argument("--load", action="store_true", help="also run the 20-vehicle load test")
    p.add_argument("--load-seconds", type=int, default=60)
    p.add_argument("--skip-throughput", action="store_true")
    p.add_argument(
        "--bridge",
        action="store_true",
        help="also run Arrow throughput with the Rerun bridge (.rrd sink)",
    )
    p.add_argument("--out", help="write all results as JSON here")
    args = p.parse_args(argv)
    os.environ.setdefault("CI", "1")
    results: dict = {
        "bus_samples_per_s": BUS,
        "cpu_count": os.cpu_count(),
        "loadavg_start": os.getloadavg(),
    }
    print(
        f"bus-equivalent = {BUS:.0f} samples/s; load average at start "
        f"{results['loadavg_start'][0]:.2f} on {os.cpu_count()} cores"
    )
    results["breakdown"] = [breakdown(b) for b in args.batch_s]
    print("\nper batch, in process (ms):")
    for r in results["breakdown"]:
        print("  " + json.dumps(r))
    if not args.skip_throughput:
        results["throughput"] = []
        print("\nend to end, one uvicorn worker, loopback:")
        print("| encoding | batch | senders | samples/s | bus-equivalents | batches | lost |")
        print("|---|---|---|---|---|---|---|")
        for enc in args.encodings:
            for b in args.batch_s:
                r = throughput(enc, b, args.vehicles, args.seconds, args.synchronous)
                results["throughput"].append(r)
                print(
                    f"| {enc} | {b:g} s | {r['vehicles']} | {r['samples_per_s']:,} | "
                    f"{r['bus_equivalents']} | {r['batches']} | "
                    f"{'none' if r['nothing_lost'] and not r['errors'] else 'SOME'} |",
                    flush=True,
                )
        if args.bridge:
            for b in args.batch_s:
                r = throughput(
                    "arrow", b, args.vehicles, args.seconds, args.synchronous, bridge=True
                )
                results["throughput"].append(r)
                print(
                    f"| arrow + Rerun bridge | {b:g} s | {r['vehicles']} | "
                    f"{r['samples_per_s']:,} | {r['bus_equivalents']} | {r['batches']} | "
                    f"{'none' if r['nothing_lost'] and not r['errors'] else 'SOME'} |",
                    flush=True,
                )
    if args.load:
        r = load(args.load_seconds)
        results["load"] = r
        print("\nload:", json.dumps(r))
    results["loadavg_end"] = os.getloadavg()
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
