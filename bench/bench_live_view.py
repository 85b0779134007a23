"""The live view's lag: how far behind the buses the Rerun web viewer in a browser is.

Two buses stream at real time (one 1 s batch per bus and second, every channel of
``default_layout()``, tests/signal/synthetic_streams.py, through a quick-teach-in
``VehicleMonitor``, precomputed) into ``RerunLive(ServeWebViewer)`` on 127.0.0.1, while headless
Chromium shows the served web viewer. Every second the page is asked what the viewer holds
(``window._handle.viewer_state()``, the viewer-control ``GetStateResponse``, decoded here): the
end of each bus's ``vehicle_time`` timeline. The lag of a bus is the vehicle time of the newest
batch handed to the bridge minus that end, s; it is sampled once a second after a warm-up and
reported as median, p95 and maximum over the run, with the chunks per recording (``rerun rrd
stats`` of the ``.rrd`` teed beside the viewer) and the load average.

The baseline is the same worker run on another tree: ``--baseline-tree DIR`` (e.g. a ``git
archive`` of the baseline commit unpacked in /tmp); the two run alternately. Run:
``.venv/bin/python bench/bench_live_view.py [--duration-s 120] [--rounds 1]
[--baseline-tree /tmp/live-view-baseline]``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import re
import subprocess
import sys
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    x = shift = 0
    while True:
        if i >= len(buf):
            raise ValueError("truncated varint")
        b = buf[i]
        i += 1
        x |= (b & 0x7F) << shift
        if not b & 0x80:
            return x, i
        shift += 7
        if shift > 70:
            raise ValueError("varint too long")


def decode_message(buf: bytes) -> list[tuple[int, object]]:
    """A protobuf message as (field, value) pairs without its schema: varints as int,
    length-delimited fields as a nested list when they parse as a message, else as bytes."""
    out, i = [], 0
    while i < len(buf):
        key, i = _varint(buf, i)
        field, wire = key >> 3, key & 7
        if field == 0:
            raise ValueError("field 0")
        if wire == 0:
            v, i = _varint(buf, i)
            out.append((field, v))
        elif wire == 2:
            n, i = _varint(buf, i)
            if i + n > len(buf):
                raise ValueError("truncated field")
            raw = buf[i : i + n]
            i += n
            try:
                out.append((field, decode_message(raw) if raw else raw))
            except ValueError:
                out.append((field, raw))
        elif wire == 1:
            out.append((field, int.from_bytes(buf[i : i + 8], "little", signed=True)))
            i += 8
        elif wire == 5:
            out.append((field, int.from_bytes(buf[i : i + 4], "little")))
            i += 4
        else:
            raise ValueError(f"wire type {wire}")
    return out


def _strings(msg) -> list[str]:
    out = []
    for _, v in msg:
        if isinstance(v, bytes):
            out.append(v.decode("utf-8", "replace"))
        elif isinstance(v, list):
            out += _strings(v)
    return out


def _ints(msg) -> list[int]:
    out = []
    for _, v in msg:
        if isinstance(v, int):
            out.append(v)
        elif isinstance(v, list):
            out += _ints(v)
    return out


def timeline_ends(state: bytes, timeline: str = "vehicle_time") -> dict[str, int]:
    """Recording store id -> end of ``timeline`` (ns) in a viewer-control ``GetStateResponse``:
    for each top-level message naming a ``Recording:`` store, the largest integer inside its
    sub-message that names the timeline."""
    ends: dict[str, int] = {}
    for _, rec in decode_message(state):
        if not isinstance(rec, list):
            continue
        store = next((s for s in _strings(rec) if s.startswith("Recording:")), None)
        if store is None:
            continue
        for _, sub in rec:
            if isinstance(sub, list) and timeline in _strings(sub):
                ints = _ints(sub)
                if ints:
                    ends[store] = max(ends.get(store, 0), max(ints))
    return ends


# ------------------------------------------------------------------------------------------
# worker: one run on one tree
# ------------------------------------------------------------------------------------------


def _updates(n_buses: int, duration_s: float) -> list[list]:
    from tests.dashboards.conftest import monitored_run

    return [monitored_run(duration_s, f"bus-{i + 1}", seed=i)[0:2] for i in range(n_buses)]


#: Installed in the page once the viewer runs (``--trace``): the page's long tasks (> 50 ms of
#: its main thread, the wasm viewer's frames among them) and the gaps between animation frames.
_PAGE_TRACE_JS = """
(() => {
  window.__lt = []; window.__fr = {n: 0, max: 0, sum: 0};
  new PerformanceObserver(l => { for (const e of l.getEntries())
      window.__lt.push([e.startTime, e.duration]); }).observe({type: 'longtask'});
  let last = performance.now();
  const f = t => { const d = t - last; last = t; const s = window.__fr;
      s.n += 1; s.sum += d; if (d > s.max) s.max = d; requestAnimationFrame(f); };
  requestAnimationFrame(f);
  return true;
})()
"""

#: One probe with ``--trace``: the viewer's state, then the page's trace since the last probe.
_PROBE_TRACE_JS = """
(() => {
  const s = window._handle ? Array.from(window._handle.viewer_state()) : [];
  const lt = window.__lt || []; window.__lt = [];
  const fr = window.__fr || {n: 0, max: 0, sum: 0}; window.__fr = {n: 0, max: 0, sum: 0};
  return {s: s, lt: lt, fr: fr, now: performance.now()};
})()
"""


def _descendant_cpu_s() -> dict[str, float]:
    """CPU seconds (user + system) used so far by this process's descendants, by kind:
    Chromium's ``gpu-process``, ``renderer``, other Chromium processes, the ``rerun`` server;
    plus this process itself (``bridge``)."""
    procs = {}
    tick = os.sysconf("SC_CLK_TCK")
    for d in pathlib.Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode("utf-8", "replace")
        except OSError:
            continue
        f = stat[stat.rindex(")") + 2 :].split()
        procs[int(d.name)] = (int(f[1]), (int(f[11]) + int(f[12])) / tick, cmd)
    me = os.getpid()
    out: dict[str, float] = {}
    for pid, (_, cpu, cmd) in procs.items():
        x, n = pid, 0
        while x in procs and x != me and n < 20:
            x, n = procs[x][0], n + 1
        if x != me:
            continue
        if pid == me:
            kind = "bridge"
        elif "--type=gpu-process" in cmd:
            kind = "gpu"
        elif "--type=renderer" in cmd:
            kind = "renderer"
        elif "chromium" in cmd or "chrome" in cmd:
            kind = "chromium_other"
        elif "rerun" in cmd:
            kind = "rerun_server"
        else:
            kind = "other"
        out[kind] = out.get(kind, 0.0) + cpu
    return out


def _trace_send_columns(log: list) -> None:
    """Record every ``send_columns`` call of this process: (monotonic s, stream id, entity
    path, rows)."""
    import rerun as rr

    orig = rr.RecordingStream.send_columns

    def traced(self, entity_path, indexes, columns, *args, **kwargs):
        t = time.monotonic()
        out = orig(self, entity_path, indexes, columns, *args, **kwargs)
        try:
            rows = len(indexes[0].as_arrow_array())
        except Exception:  # noqa: BLE001 - a trace, not a check
            rows = -1
        log.append((t, id(self), str(entity_path), rows, time.monotonic() - t))
        return out

    rr.RecordingStream.send_columns = traced


def worker(args) -> dict:
    os.environ.setdefault("CI", "1")
    from articulation.dashboards import live
    from tests.dashboards import cdp
    from tests.dashboards.conftest import free_port

    runs = _updates(args.buses, args.duration_s)
    sends: list = []
    if args.trace:
        _trace_send_columns(sends)
    trace: list[dict] = []
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="bench-live-view-"))
    serve = live.ServeWebViewer(free_port(), free_port())
    bridge = live.RerunLive([serve, live.RrdDirectory(tmp)])
    sent_t = [0.0] * args.buses
    samples: list[list[float]] = [[] for _ in range(args.buses)]
    stop = threading.Event()
    load0 = os.getloadavg()
    try:
        if not bridge.wait_ready(30.0):
            return {"error": "the served viewer did not come up"}
        with cdp.browser_page(1280, 800) as (devtools, session):
            devtools.call("Page.navigate", session=session, url=bridge.viewer_url)

            def state() -> dict[str, int]:
                t_ask = time.monotonic()
                r = devtools.call(
                    "Runtime.evaluate",
                    session=session,
                    expression=_PROBE_TRACE_JS
                    if args.trace
                    else "window._handle ? Array.from(window._handle.viewer_state()) : []",
                    returnByValue=True,
                )
                value = r.get("result", {}).get("value") or []
                if args.trace:
                    page, value = value, value.get("s") or []
                data = bytes(value)
                ends = timeline_ends(data) if data else {}
                if args.trace:
                    trace.append(
                        {
                            "t_ask": t_ask,
                            "t_answer": time.monotonic(),
                            "ends_s": {k: v / 1e9 for k, v in ends.items()},
                            "sent_s": list(sent_t),
                            "longtasks_ms": page.get("lt", []),
                            "frames": page.get("fr", {}),
                            "page_now_ms": page.get("now"),
                            "cpu_s": _descendant_cpu_s(),
                        }
                    )
                return ends

            # a busy page answers late: wait for it rather than give up
            devtools._ws._sock.settimeout(900.0)

            def started() -> bool:
                r = devtools.call(
                    "Runtime.evaluate",
                    session=session,
                    expression="!!window._handle",
                    returnByValue=True,
                )
                return bool(r.get("result", {}).get("value"))

            deadline = time.monotonic() + 300.0
            while not started() and time.monotonic() < deadline:  # the wasm viewer starts
                time.sleep(0.5)
            if args.trace:
                devtools.call(
                    "Runtime.evaluate",
                    session=session,
                    expression=_PAGE_TRACE_JS,
                    returnByValue=True,
                )
            profiling = False

            def feed() -> None:
                t0 = time.monotonic()
                n = len(runs[0][0])
                for k in range(n):
                    due = t0 + k + 1.0
                    while not stop.is_set() and time.monotonic() < due:
                        time.sleep(min(0.05, max(0.0, due - time.monotonic())))
                    if stop.is_set():
                        return
                    for b, (updates, healths) in enumerate(runs):
                        bridge.submit(updates[k], healths[k])
                        sent_t[b] = float(updates[k].t_end_s)

            feeder = threading.Thread(target=feed, daemon=True)
            feeder.start()
            t_start = time.monotonic()
            while feeder.is_alive():
                time.sleep(1.0)
                if args.profile and not profiling and time.monotonic() - t_start > args.warmup_s:
                    devtools.call("Profiler.enable", session=session)
                    devtools.call("Profiler.setSamplingInterval", session=session, interval=1000)
                    devtools.call("Profiler.start", session=session)
                    profiling = True
                ends = state()  # answered when the page's thread gets to it
                sent_now = list(sent_t)  # what had been handed over by the answer
                if time.monotonic() - t_start < args.warmup_s:
                    continue
                for b in range(args.buses):
                    vid = f"bus-{b + 1}"
                    end = next((v for k, v in ends.items() if k.endswith(f":{vid}")), None)
                    lag = sent_now[b] - (end / 1e9 if end is not None else 0.0)
                    samples[b].append(max(0.0, lag))
            stop.set()
            feeder.join(10)
            if profiling:
                prof = devtools.call("Profiler.stop", session=session)["profile"]
                pathlib.Path(args.profile).write_text(json.dumps(prof))
            # after the last batch: how long until the viewer holds it (it may never)
            t_end = time.monotonic()
            catch_up = None
            while time.monotonic() - t_end < args.catch_up_s:
                ends = state()
                got = [
                    next((v for k, v in ends.items() if k.endswith(f":bus-{b + 1}")), 0) / 1e9
                    for b in range(args.buses)
                ]
                if all(g >= t - 1e-6 for g, t in zip(got, sent_t, strict=True)):
                    catch_up = time.monotonic() - t_end
                    break
                time.sleep(1.0)
    finally:
        stop.set()
        bridge.close()
    load1 = os.getloadavg()
    chunks = {}
    for f in sorted(tmp.glob("*.rrd")):
        out = subprocess.run(
            [str(live.rerun_binary()), "rrd", "stats", str(f)],
            capture_output=True,
            text=True,
            env={**os.environ, "CI": "1"},
            timeout=120,
        ).stdout
        m = re.search(r"num_chunks = ([\d\s\u202f]+)\n", out)
        chunks[f.stem] = int(re.sub(r"\D", "", m.group(1))) if m else None
    all_lags = sorted(x for s in samples for x in s)
    # after the viewer first held every bus within 2 s: the lag once the start-up backlog
    # (the first data's frames, seconds long in a software-rendered viewer) is gone
    first = next(
        (i for i in range(min(map(len, samples), default=0)) if all(s[i] <= 2.0 for s in samples)),
        None,
    )
    steady = sorted(x for s in samples for x in s[first:]) if first is not None else []
    if args.trace:
        pathlib.Path(args.trace).write_text(
            json.dumps({"t_feed0": t_start, "probes": trace, "sends": sends})
        )

    def q(p: float) -> float | None:
        return None if not all_lags else all_lags[min(len(all_lags) - 1, int(p * len(all_lags)))]

    return {
        "lag_p50_s": q(0.5),
        "lag_p95_s": q(0.95),
        "lag_max_s": all_lags[-1] if all_lags else None,
        "first_within_2s_at_sample": first,
        "steady_lag_p95_s": steady[min(len(steady) - 1, int(0.95 * len(steady)))]
        if steady
        else None,
        "steady_lag_max_s": steady[-1] if steady else None,
        "lag_last_s": [s[-1] if s else None for s in samples],
        "n_samples": len(all_lags),
        "caught_up_after_last_batch_s": catch_up,
        "chunks_per_recording": chunks,
        "counters": bridge.counters(),
        "load_average": [round(load0[0], 2), round(load1[0], 2)],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", action="store_true")
    ap.add_argument("--tree", default=str(ROOT))
    ap.add_argument("--buses", type=int, default=2)
    ap.add_argument("--duration-s", type=float, default=120.0)
    ap.add_argument("--warmup-s", type=float, default=10.0)
    ap.add_argument("--catch-up-s", type=float, default=60.0)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--baseline-tree", default=None)
    ap.add_argument("--only", choices=("baseline", "current"), default=None)
    ap.add_argument(
        "--trace",
        default=None,
        help="write a JSON trace per side to TRACE.<side>.json: each probe's answer time, the "
        "page's long tasks and frame gaps, and every send_columns call",
    )
    ap.add_argument(
        "--profile",
        default=None,
        help="write the page's CPU profile (after the warm-up, to the last batch) per side to "
        "PROFILE.<side>.cpuprofile",
    )
    args = ap.parse_args()
    if args.worker:
        sys.path.insert(0, args.tree)
        print(json.dumps(worker(args)), flush=True)
        return
    trees = ([("baseline", args.baseline_tree)] if args.baseline_tree else []) + [
        ("current", str(ROOT))
    ]
    if args.only:
        trees = [t for t in trees if t[0] == args.only]
    for r in range(args.rounds):
        for name, tree in trees:
            cmd = [
                sys.executable,
                str(pathlib.Path(__file__).resolve()),
                "--worker",
                "--tree",
                tree,
                "--buses",
                str(args.buses),
                "--duration-s",
                str(args.duration_s),
                "--warmup-s",
                str(args.warmup_s),
                "--catch-up-s",
                str(args.catch_up_s),
            ]
            for opt, ext in (("trace", "json"), ("profile", "cpuprofile")):
                if getattr(args, opt):
                    cmd += [f"--{opt}", f"{getattr(args, opt)}.{name}.r{r + 1}.{ext}"]
            proc = subprocess.run(
                cmd,
                env={**os.environ, "PYTHONPATH": tree},
                cwd=tree,
                capture_output=True,
                text=True,
            )
            lines = proc.stdout.strip().splitlines()
            res = lines[-1] if lines else json.dumps({"error": proc.stderr[-500:]})
            print(f"round {r + 1} {name}: {res}", flush=True)


if __name__ == "__main__":
    main()
