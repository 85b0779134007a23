"""Rerun logging throughput of the live view: bus-seconds logged per wall second.

A 60 s synthetic bus (every channel of ``default_layout()``, tests/signal/synthetic_streams.py)
is run through a ``VehicleMonitor`` first; only the logging is timed. In the same run:

* ``send_columns``: :func:`articulation.dashboards.live.log_update`, one ``send_columns`` per
  entity path and batch (what :class:`~articulation.dashboards.live.RerunLive` does);
* per-row: the same scalar columns (:func:`~articulation.dashboards.live.update_columns`),
  alarm rows and top view, logged one row at a time with ``set_time`` + ``log`` (the
  baseline; run on the first ``PER_ROW_S`` seconds and scaled, it is slow);
* the whole bridge: ``RerunLive(RrdDirectory)`` submit loop to ``close()``, and the cost of
  one ``submit`` call on the ingest side.

Sinks: an in-memory recording and an ``.rrd`` file. Wall time, best of 3.
Run: ``.venv/bin/python bench/bench_rerun.py``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import os
import pathlib
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
os.environ.setdefault("CI", "1")  # Rerun analytics off

import rerun as rr  # noqa: E402

from articulation.dashboards import entities as ent  # noqa: E402
from articulation.dashboards import live  # noqa: E402
from articulation.signal import health as hl  # noqa: E402
from articulation.signal.monitor import MonitorConfig, VehicleMonitor  # noqa: E402
from tests.signal.synthetic_streams import synthetic_batches  # noqa: E402

DURATION_S = 60.0
PER_ROW_S = 8
VID = "bench-1"


def monitored(duration_s: float):
    batches = synthetic_batches(
        duration_s, [float(x) for x in range(1, int(duration_s))], vehicle=VID, grow_after=20.0
    )
    mon = VehicleMonitor(
        VID,
        config=MonitorConfig(
            baseline=hl.BaselinePolicy(n_samples=5, duration_s=10.0, min_samples=3)
        ),
    )
    out = []
    for b in batches:
        u = mon.process(b)
        out.append((u, mon.health()))
    return out


def _recording(sink: str, tmp: pathlib.Path, tag: str):
    rec = rr.RecordingStream(ent.application_id(VID), recording_id=f"{VID}-{tag}")
    if sink == "memory":
        return rec, rec.memory_recording()
    rec.save(str(tmp / f"{tag}.rrd"))
    return rec, None


def columns_run(items, sink: str, tmp: pathlib.Path, tag: str) -> tuple[float, int]:
    rec, mem = _recording(sink, tmp, tag)
    live.log_static(rec, VID)
    t0 = time.perf_counter()
    n = sum(live.log_update(rec, u, h) for u, h in items)
    rec.flush()
    wall = time.perf_counter() - t0
    if mem is not None:
        mem.drain_as_bytes()
    rec.disconnect()
    return wall, n


def per_row_run(items, sink: str, tmp: pathlib.Path, tag: str) -> tuple[float, int]:
    rec, mem = _recording(sink, tmp, tag)
    live.log_static(rec, VID)
    layout = live.default_layout()
    t0 = time.perf_counter()
    n = 0
    for u, h in items:
        for path, (t_ns, values) in live.update_columns(u, h).items():
            for t, v in zip(t_ns.tolist(), values.tolist(), strict=True):
                rec.set_time(ent.TIMELINE, duration=np.timedelta64(t, "ns"))
                rec.log(path, rr.Scalars(v))
                n += len(v) if isinstance(v, list) else 1
        t_ns, texts, levels = live.journal_rows(u.journal)
        for t, text, level in zip(t_ns.tolist(), texts, levels, strict=True):
            rec.set_time(ent.TIMELINE, duration=np.timedelta64(t, "ns"))
            rec.log(ent.alarms_path(VID), rr.TextLog(text, level=level))
        frame = live.top_view_frame(0.0 if u.fused is None else u.fused.angle_rad, h, layout)
        rec.set_time(ent.TIMELINE, duration=np.timedelta64(round(u.t_end_s * 1e9), "ns"))
        rec.log(
            ent.top_view_path(VID, "front_unit"), rr.LineStrips2D(frame["front_unit"]["strips"])
        )
        rec.log(
            ent.top_view_path(VID, "members"),
            rr.Points2D(frame["members"]["points"], colors=frame["members"]["colours"]),
        )
        rec.log(
            ent.health_summary_path(VID),
            rr.TextDocument(live.health_markdown(h, u.fused), media_type="text/markdown"),
        )
    rec.flush()
    wall = time.perf_counter() - t0
    if mem is not None:
        mem.drain_as_bytes()
    rec.disconnect()
    return wall, n


def bridge_run(items, tmp: pathlib.Path, tag: str) -> tuple[float, float, dict]:
    bridge = live.RerunLive(live.RrdDirectory(tmp / tag), maxsize=len(items) + 1)
    submit_s = []
    t0 = time.perf_counter()
    for u, h in items:
        s0 = time.perf_counter()
        bridge.submit(u, h)
        submit_s.append(time.perf_counter() - s0)
    bridge.close(timeout_s=120.0)
    return time.perf_counter() - t0, float(np.median(submit_s)), bridge.counters()


def best_of(fn, *args, repeat: int = 3):
    runs = [fn(*args, f"{fn.__name__}{k}") for k in range(repeat)]
    return min(runs, key=lambda r: r[0])


def main() -> None:
    items = monitored(DURATION_S)
    few = items[:PER_ROW_S]
    with tempfile.TemporaryDirectory() as d:
        tmp = pathlib.Path(d)
        columns_run(items[:3], "memory", tmp, "warm")
        print(f"live view logging, {DURATION_S:g} s synthetic bus, wall time best of 3")
        for sink in ("memory", "file"):
            wall_c, n_c = best_of(columns_run, items, sink, tmp)
            wall_r, n_r = best_of(per_row_run, few, sink, tmp, repeat=1 if sink == "file" else 2)
            bus_c = DURATION_S / wall_c
            bus_r = len(few) / wall_r
            print(
                f"  {sink:6s} send_columns: {n_c / DURATION_S:7.0f} scalars per bus-s, "
                f"{bus_c:8.1f} bus-s per wall-s ({n_c / wall_c / 1e6:.2f} M scalars/s)"
            )
            print(
                f"  {sink:6s} per-row log : {n_r / len(few):7.0f} scalars per bus-s, "
                f"{bus_r:8.2f} bus-s per wall-s ({n_r / wall_r / 1e3:.1f} k rows/s)   "
                f"ratio {bus_c / bus_r:.0f}x"
            )
        wall_b, submit_med, counters = bridge_run(items, tmp, "bridge")
        print(
            f"  RerunLive(RrdDirectory), submit loop to close(): {DURATION_S / wall_b:.1f} "
            f"bus-s per wall-s; median submit() {submit_med * 1e6:.1f} us; {counters}"
        )


if __name__ == "__main__":
    main()
