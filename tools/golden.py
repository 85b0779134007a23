"""Golden outputs: pin the system's behaviour bit for bit before a structural change.

``write`` computes the outputs below and stores them in ``tests/golden/golden.json``; ``check``
computes them again and lists every difference (exit status 1 if there is any). Run it before
and after a refactoring that must keep behaviour (issue 15); a difference is either a defect of
the change or a deliberate correction, to be explained in the change's note.

What is pinned:

* ``table2``: the section-13 evaluation of every Table 2 case (both loads, five strategies,
  open and closed loop): the rows of ``articulation reproduce``;
* ``streams``: SHA-256 of every channel's values and validity mask and of every truth series of
  three simulated drives (city routes on roads of class B, C and D, healthy and with faults);
* ``monitor``: each monitor update of those three drives fed to a fresh monitor in 10 s
  batches (indicators, journal, series, fused angle: a digest per update) and the final health
  and fused angle;
* ``campaigns``: every case record of the smoke campaign and of ``tests/golden/golden.toml``
  (commissioning, drives, alarm journals, health snapshots, margins) and both summaries, with
  timing and code version removed.

Floats are compared exactly: JSON keeps the shortest repr that round-trips, arrays are hashed
as bytes.

Usage::

    .venv/bin/python tools/golden.py write [--only table2,streams,monitor,campaigns]
    .venv/bin/python tools/golden.py check [--only ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "golden" / "golden.json"
GOLDEN_SPEC = ROOT / "tests" / "golden" / "golden.toml"
PARTS = ("table2", "streams", "monitor", "campaigns")
WORKERS = 2

# Three drives: (seed, load, road class, duration s, faults as parse_fault specs).
DRIVES = (
    (1, "empty", "B", 60.0, ()),
    (
        2,
        "loaded",
        "C",
        60.0,
        ("bearing_play:bearing=0.001m@20s", "valve_sluggish:valve_left=0.5s@30s"),
    ),
    (
        3,
        "empty",
        "D",
        60.0,
        ("sensor_offset:angle.primary=3deg@20s", "sensor_dropout:pressure.left.chamber1@40s"),
    ),
)


# ------------------------------------------------------------------------------------------
# Canonical forms
# ------------------------------------------------------------------------------------------


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def canonical(obj):
    """A JSON-ready form of ``obj`` in which every array is replaced by its dtype, shape and
    SHA-256 (exact), dataclasses and mappings by sorted dicts, tuples by lists."""
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        return {"dtype": str(a.dtype), "shape": list(a.shape), "sha256": _digest(a.tobytes())}
    if isinstance(obj, np.generic):
        return canonical(obj.item())
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, float):
        if obj != obj or obj in (float("inf"), float("-inf")):
            return {"float": repr(obj)}  # JSON has no NaN/inf; keep them distinguishable
        return obj
    if isinstance(obj, (str, int, bool)) or obj is None:
        return obj
    if hasattr(obj, "value") and hasattr(obj, "name"):  # enums
        return canonical(obj.value)
    return repr(obj)


def digest_of(obj) -> str:
    """SHA-256 of the canonical JSON of ``obj``."""
    return _digest(json.dumps(canonical(obj), sort_keys=True, allow_nan=False).encode())


# ------------------------------------------------------------------------------------------
# The parts
# ------------------------------------------------------------------------------------------


def _table2_row(key):
    from articulation.campaigns import paper

    return paper.run_case(key)


def part_table2() -> dict:
    from articulation.campaigns import paper

    keys = paper.all_cases()
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        rows = list(pool.map(_table2_row, keys, chunksize=5))
    return {
        f"{k.load}/{k.manoeuvre}/{k.speed_kmh:g}/{k.strategy}": canonical(r)
        for k, r in zip(keys, rows, strict=True)
    }


def _drive(seed: int, load: str, road: str, duration_s: float, fault_specs):
    from articulation.simulator.faults import parse_fault
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.routes import city_route
    from articulation.simulator.streams import StreamOptions, simulate_streams

    model = BusModel.for_load(load)
    route_seed, stream_seed = np.random.SeedSequence(seed).spawn(2)
    route = city_route(duration_s, np.random.default_rng(route_seed), (20.0, 50.0), model)
    faults = [parse_fault(s) for s in fault_specs]
    _, streams = simulate_streams(
        model,
        route.steer,
        route.speed,
        duration_s,
        np.random.default_rng(stream_seed),
        faults=faults,
        options=StreamOptions(road_class=road, vehicle_seed=seed),
    )
    return streams


def _stream_hashes(streams) -> dict:
    out = {}
    for cid, s in sorted(streams.channels.items()):
        out[cid] = {
            "rate_hz": s.rate_hz,
            "k0": s.k0,
            "values": canonical(s.values),
            "valid": None if s.valid is None else canonical(s.valid),
        }
    truth = streams.truth
    out["truth"] = {
        "t_s": canonical(truth.t_s),
        "band_t_s": canonical(truth.band_t_s),
        "series": canonical(truth.series),
        "band": canonical(truth.band),
    }
    return out


def _monitor_digests(streams) -> dict:
    from articulation.layout import default_layout
    from articulation.service.documents import angle_document, health_document, indicator_document
    from articulation.signal.monitor import VehicleMonitor

    layout = default_layout()
    mon = VehicleMonitor("golden", layout)
    updates = []
    for b in streams.cut_batches("golden", 10.0):
        u = mon.process(b)
        updates.append(
            {
                "seq": u.seq,
                "t_end_s": u.t_end_s,
                "samples": u.samples,
                # the typed results as the dicts the monitor handed out before (issue 15,
                # item 3): the service's documents, and an update without a fused angle {}
                "indicators": digest_of([indicator_document(i) for i in u.indicators]),
                "journal": digest_of(u.journal),
                "series": digest_of(u.series),
                "fused": digest_of({} if u.fused is None else angle_document(u.fused)),
                "gap": canonical(u.gap),
                "n_journal": len(u.journal),
            }
        )
    return {
        "updates": updates,
        "health": canonical(health_document(mon.health())),
        "fused_angle": canonical(angle_document(mon.fused_angle())),
        "journal": canonical(mon.alarms.journal.entries),
    }


def _drive_parts(args) -> tuple[dict, dict]:
    streams = _drive(*args)
    return _stream_hashes(streams), _monitor_digests(streams)


def part_streams_and_monitor() -> tuple[dict, dict]:
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        results = list(pool.map(_drive_parts, DRIVES))
    names = [f"seed{d[0]}-{d[1]}-{d[2]}" for d in DRIVES]
    return (
        {n: r[0] for n, r in zip(names, results, strict=True)},
        {n: r[1] for n, r in zip(names, results, strict=True)},
    )


_VOLATILE = {
    "timing",
    "code",
    "wall_s",
    "cpu_s",
    "driver_cpu_s",
    "case_cpu_s",
    "versions",
    "generated_unix_s",
    "created_unix_s",
}


def _strip(obj):
    """Drop timing and code-version keys (they differ between any two runs)."""
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in _VOLATILE}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def part_campaigns() -> dict:
    from articulation.campaigns.runner import load_records, run_campaign

    out = {}
    for name, spec in (("smoke", "smoke"), ("golden", GOLDEN_SPEC)):
        with tempfile.TemporaryDirectory() as tmp:
            res = run_campaign(spec, Path(tmp) / name, workers=WORKERS)
            _, records = load_records(Path(tmp) / name)
        cases = {}
        for r in records:
            key = r.get("key") or r.get("case", {}).get("key") or str(len(cases))
            cases[str(key)] = canonical(_strip(r))
        out[name] = {"cases": cases, "summary": canonical(_strip(res["summary"]))}
    return out


def compute(parts) -> dict:
    out = {}
    if "table2" in parts:
        out["table2"] = part_table2()
    if "streams" in parts or "monitor" in parts:
        streams, monitor = part_streams_and_monitor()
        if "streams" in parts:
            out["streams"] = streams
        if "monitor" in parts:
            out["monitor"] = monitor
    if "campaigns" in parts:
        out["campaigns"] = part_campaigns()
    return out


# ------------------------------------------------------------------------------------------
# Comparison
# ------------------------------------------------------------------------------------------


def differences(old, new, path: str = "") -> list[str]:
    """Every place where ``new`` differs from ``old`` (paths in dotted form)."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            p = f"{path}.{k}" if path else k
            if k not in new:
                out.append(f"{p}: missing now")
            elif k not in old:
                out.append(f"{p}: new")
            else:
                out += differences(old[k], new[k], p)
        return out
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return [f"{path}: length {len(old)} -> {len(new)}"]
        out = []
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            out += differences(a, b, f"{path}[{i}]")
        return out
    if old != new or type(old) is not type(new):
        return [f"{path}: {str(old)[:80]} -> {str(new)[:80]}"]
    return []


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("action", choices=("write", "check"))
    p.add_argument(
        "--only",
        default=",".join(PARTS),
        help=f"comma-separated parts ({', '.join(PARTS)}); default all",
    )
    args = p.parse_args(argv)
    parts = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(parts) - set(PARTS))
    if unknown:
        p.error(f"unknown parts {unknown}; known: {', '.join(PARTS)}")
    t0 = time.perf_counter()
    new = compute(parts)
    took = time.perf_counter() - t0
    if args.action == "write":
        old = json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}
        old.update(new)
        GOLDEN.write_text(json.dumps(old, indent=1, sort_keys=True, allow_nan=False) + "\n")
        print(f"wrote {', '.join(parts)} to {GOLDEN.relative_to(ROOT)} ({took:.0f} s)")
        return 0
    if not GOLDEN.exists():
        print(f"no golden outputs at {GOLDEN}; run 'write' first", file=sys.stderr)
        return 2
    old = json.loads(GOLDEN.read_text())
    diffs = []
    for part in parts:
        if part not in old:
            diffs.append(f"{part}: not in the golden file")
            continue
        diffs += differences(old[part], json.loads(json.dumps(new[part], allow_nan=False)), part)
    for d in diffs[:200]:
        print(d)
    if len(diffs) > 200:
        print(f"... and {len(diffs) - 200} more")
    print(f"{len(diffs)} differences in {', '.join(parts)} ({took:.0f} s)")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
