"""Monitor throughput: how many buses' full sensor streams one core processes in real time,
today's code beside the current code.

The streams are every channel of ``default_layout()`` at its rate (about 38 k samples/s per
bus), fed to :class:`articulation.signal.monitor.VehicleMonitor` in 1 s batches as the service
receives them, and in 10 s batches as the campaigns feed them. The synthetic streams are those
of ``tests/signal/synthetic_streams.py`` of the tree measured. A third workload is a simulated
10-minute city trip (class C road, 10 s batches): a campaign's monitor.

Every figure is measured on a baseline commit (default ``edc2a1d``, checked out in a git
worktree, :mod:`bench.baseline`) and on the current tree, alternately, in subprocesses; the
best of each side is printed with the ratio. A naive per-sample implementation of the same hot
path (every accelerometer pair differenced and band-pass filtered sample by sample in Python, a
biquad cascade per axis, and the angle fusion with filterpy's ``KalmanFilter`` predict/update
per sample) is timed by the current side as the historical reference.

Run: ``.venv/bin/python bench/bench_monitor.py [--rounds N] [--baseline COMMIT]
[--no-baseline]``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

import baseline as bl
import numpy as np

TRIP_S = 600.0


def _time_monitor(batches, bus_s: float, reps: int = 3) -> dict:
    from articulation.layout import default_layout
    from articulation.signal.monitor import VehicleMonitor

    layout = default_layout()
    warm = VehicleMonitor("bus-1", layout)
    for b in batches[:3]:
        warm.process(b)
    best = np.inf
    for _ in range(reps):
        m = VehicleMonitor("bus-1", layout)
        t0 = time.process_time()
        for b in batches:
            m.process(b)
        best = min(best, time.process_time() - t0)
    samples = sum(b.n_samples for b in batches)
    return {
        "cpu_s": best,
        "bus_s": bus_s,
        "ms_per_bus_s": 1e3 * best / bus_s,
        "buses_per_core": bus_s / best,
        "samples_per_bus_s": samples / bus_s,
    }


def bench_monitor(duration_s: float = 120.0, batch_s: float = 1.0) -> dict:
    """The synthetic full-layout streams in ``batch_s`` batches, best of 3 (CPU)."""
    from tests.signal.synthetic_streams import synthetic_batches

    batches = synthetic_batches(duration_s, list(np.arange(batch_s, duration_s, batch_s)))
    return _time_monitor(batches, duration_s)


def bench_trip(seed: int = 8) -> dict:
    """A simulated 10-minute city trip as a campaign feeds it (10 s batches), best of 2."""
    from articulation.campaigns import outcome as oc
    from articulation.campaigns.spec import DriveSpec
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.streams import StreamOptions, simulate_streams

    model = BusModel.for_load("empty")
    route_rng, stream_rng = oc._seed_streams(seed, 1, 0, 0)
    steer, speed = oc._route(DriveSpec(), model, None, TRIP_S, route_rng)
    options = StreamOptions(
        vehicle_seed=oc.vehicle_seed(seed), truth_decimation=10, band_window_s=2.0
    )
    _, streams = simulate_streams(
        model, steer, speed, TRIP_S, stream_rng, integrator="split", options=options
    )
    return _time_monitor(streams.cut_batches("bus-1", 10.0), TRIP_S, reps=2)


def naive_per_sample(duration_s: float = 3.0) -> dict:
    """Per-sample Python: pair differencing + 4-pole band-pass per axis, and filterpy fusion."""
    from filterpy.kalman import KalmanFilter
    from scipy import signal as sps

    from articulation.layout import default_layout
    from tests.signal.synthetic_streams import synthetic_batches

    layout = default_layout()
    batch = synthetic_batches(duration_s, [])[0]
    pairs = list(layout.pairs())
    t0 = time.process_time()
    for p in pairs:
        a = batch.blocks[p.channel_a.id].values
        b = batch.blocks[p.channel_b.id].values
        f = layout.component(p.member).frequency_hz(p.axis)
        fs = p.channel_a.rate_hz
        sos = sps.butter(2, [0.65 * f, 1.35 * f], btype="bandpass", fs=fs, output="sos")
        z = np.zeros((sos.shape[0], 2))
        acc = 0.0
        for i in range(a.size):
            x = b[i] - a[i]
            for s in range(sos.shape[0]):
                b0, b1, b2, _, a1, a2 = sos[s]
                y = b0 * x + z[s, 0]
                z[s, 0] = b1 * x - a1 * y + z[s, 1]
                z[s, 1] = b2 * x - a2 * y
                x = y
            acc += x * x
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.x = np.zeros(3)
    kf.F = np.array([[1.0, 0.01, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    kf.H = np.array([[1.0, 0.0, 0.0]])
    kf.Q = np.eye(3) * 1e-6
    kf.R = np.array([[1e-6]])
    angle = batch.blocks["angle.primary"].values
    gyro = batch.blocks["imu.front.gyro_z"].values - batch.blocks["imu.rear.gyro_z"].values
    h_rate = np.array([[0.0, 1.0, 1.0]])
    for i in range(gyro.size):
        kf.predict()
        kf.update(np.array([[gyro[i]]]), H=h_rate, R=np.array([[1e-4]]))
        if i % 2 == 0 and i // 2 < angle.size:
            kf.update(np.array([[angle[i // 2]]]))
    cpu = time.process_time() - t0
    return {"cpu_s": cpu, "bus_s": duration_s, "ms_per_bus_s": 1e3 * cpu / duration_s}


WORKLOADS = {
    "1 s batches (service)": lambda: bench_monitor(batch_s=1.0),
    "10 s batches (campaigns)": lambda: bench_monitor(batch_s=10.0),
    "simulated city trip, 10 s batches": bench_trip,
}


def worker(argv: list[str]) -> int:
    tree = bl.use_tree(argv)
    out: dict = {"tree": str(tree)}
    if "--naive" in argv:
        out["naive"] = naive_per_sample()
        bl.dump(out)
        return 0
    for name, fn in WORKLOADS.items():
        try:
            out[name] = fn()
        except Exception as exc:  # report the other workloads of a broken tree
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    bl.dump(out)
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if "--worker" in argv:
        return worker(argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3, help="alternating runs of each side")
    p.add_argument("--baseline", default=bl.DEFAULT_BASELINE, help="baseline commit")
    p.add_argument("--no-baseline", action="store_true", help="measure the current tree only")
    p.add_argument("--keep-worktree", action="store_true", help="keep the baseline checkout")
    args = p.parse_args(argv)
    script = pathlib.Path(__file__).resolve()
    if args.no_baseline:
        pairs = [({}, bl.run_worker(script, bl.ROOT, [])) for _ in range(args.rounds)]
    else:
        pairs = bl.alternate(script, [], args.baseline, args.rounds, args.keep_worktree)
    naive = bl.run_worker(script, bl.ROOT, ["--naive"]).get("naive", {})
    base = [b for b, _ in pairs if b and "error" not in b]
    cur = [c for _, c in pairs if "error" not in c]
    print(
        f"monitor benchmark: baseline {args.baseline} beside the current tree, "
        f"{args.rounds} alternating rounds, CPU ms per bus-second (best of each)"
    )
    for name in WORKLOADS:
        for side, runs in (("baseline", base), ("current", cur)):
            for r in runs:
                if "error" in r.get(name, {}):
                    print(f"  {side} {name}: {r[name]['error']}")
        b = [r[name]["ms_per_bus_s"] for r in base if "ms_per_bus_s" in r.get(name, {})]
        c = [r[name]["ms_per_bus_s"] for r in cur if "ms_per_bus_s" in r.get(name, {})]
        print(bl.ratio_line(name, min(b) if b else None, min(c) if c else None, "ms", "lower"))
        if b and c:
            print(
                f"    per round: baseline {', '.join(f'{x:.2f}' for x in b)}; "
                f"current {', '.join(f'{x:.2f}' for x in c)}"
            )
    if naive:
        print(
            f"  naive per-sample (pairs + filterpy fusion only): {naive['ms_per_bus_s']:.0f} ms "
            "per bus-second"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
