"""Cost of the sensor streams and ground truth against the simulation that feeds them.

A 10-minute mixed city route (``routes.city_route``, seed 7: straight running, bends,
intersection turns, lane changes and bus stops at 20-60 km/h) is simulated at reference
fidelity (RK4, 0.2 ms) and with the campaign integrator (split, 1 ms); then
``streams.generate_streams`` produces every channel of the default layout (52 channels,
about 22.6 M samples) and the truth on an ISO 8608 class D ("poor", rough) road. All in the
same process, repeated and interleaved; the best of the repetitions is reported, because the
machine is shared (a slower repetition is another job's, not ours). Wall time and CPU time
(``process_time``, all threads of this process) are both printed; the stages come from the
``timings`` argument of ``generate_streams`` (CPU time, best per stage over the repetitions).
Because the load of the machine changes between repetitions, the ratio of streams to RK4 is
also printed per repetition (each streams run against the RK4 run just before it): its range
shows how much of a ratio is the machine's. Each repetition's CPU time is also split into user
and system time (``os.times``), with the ratio on user time alone: the system part is mostly
the kernel providing fresh (huge) pages for the run's arrays and varies with the machine's
memory state, not with our code.

The streams are timed twice per repetition: on one thread (the work, CPU time, and the stage
split) and on ``THREADS`` threads (the accelerometer packages side by side, as ``articulation
simulate`` runs them: the time a user waits, wall time; the streams are the same bit for bit).
The RK4 simulation is one thread in both.

Run: ``.venv/bin/python bench/bench_streams.py [repetitions]``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import os
import resource
import sys
import time

import numpy as np

from articulation.simulator.parameters import BusModel
from articulation.simulator.routes import city_route
from articulation.simulator.simulation import simulate
from articulation.simulator.streams import StreamOptions, generate_streams

DURATION_S = 600.0
ROAD_CLASS = "D"
THREADS = min(4, os.cpu_count() or 1)


def _timed(fn, split: list | None = None):
    """Run ``fn``; returns (result, wall s, CPU s). With ``split`` given, appends the CPU time's
    (user s, system s): the system part is the kernel's page work (fresh zeroed pages,
    transparent-huge-page compaction), which varies with the machine's memory state."""
    t0, c0, o0 = time.perf_counter(), time.process_time(), os.times()
    out = fn()
    o1 = os.times()
    if split is not None:
        split.append((o1.user - o0.user, o1.system - o0.system))
    return out, time.perf_counter() - t0, time.process_time() - c0


def main(repetitions: int = 5) -> None:
    model = BusModel.for_load("empty")
    route, wall, _ = _timed(lambda: city_route(DURATION_S, np.random.default_rng(7)))
    print(
        f"route: {len(route.spans)} legs over {route.duration_s:.0f} s, composed in "
        f"{wall:.2f} s; time shares "
        + ", ".join(f"{k} {v:.0%}" for k, v in sorted(route.shares().items()))
    )
    options = StreamOptions(road_class=ROAD_CLASS)

    def run(integrator, dt):
        return simulate(
            model, route.steer, route.speed, route.duration_s, "alg", integrator=integrator, dt_s=dt
        )

    results = {"rk4": run("rk4", 2e-4), "split": run("split", 1e-3)}  # warm-up (compile/load)
    generate_streams(results["rk4"], np.random.default_rng(1), options=options)
    best: dict[str, list[float]] = {
        k: [np.inf, np.inf] for k in ("rk4", "split", "streams", "threaded")
    }
    stages: dict[str, float] = {}
    per_rep: list[float] = []  # CPU ratio streams / RK4 of each repetition
    per_rep_wall: list[float] = []  # wall ratio threaded streams / RK4 of each repetition
    split: dict[str, list] = {"rk4": [], "streams": []}  # (user, system) s per repetition
    n_samples = 0
    for rep in range(repetitions):
        cpu_rk4 = wall_rk4 = np.inf
        for name, dt in (("rk4", 2e-4), ("split", 1e-3)):
            results[name], wall, cpu = _timed(lambda n=name, d=dt: run(n, d), split.get(name))
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
            if name == "rk4":
                cpu_rk4, wall_rk4 = cpu, wall
        timings: dict[str, float] = {}
        streams, wall, cpu = _timed(
            lambda t=timings, r=rep: generate_streams(
                results["rk4"], np.random.default_rng(r), options=options, timings=t
            ),
            split["streams"],
        )
        best["streams"] = [min(best["streams"][0], wall), min(best["streams"][1], cpu)]
        per_rep.append(cpu / cpu_rk4)
        for k, v in timings.items():
            stages[k] = min(stages.get(k, np.inf), v)
        n_samples = streams.n_samples
        del streams
        _, wall, cpu = _timed(
            lambda r=rep: generate_streams(
                results["rk4"], np.random.default_rng(r), options=options, threads=THREADS
            )
        )
        best["threaded"] = [min(best["threaded"][0], wall), min(best["threaded"][1], cpu)]
        per_rep_wall.append(wall / wall_rk4)
    sim_s = route.duration_s
    print(f"best of {repetitions} (wall / CPU):")
    for name, label in (
        ("rk4", "simulation, RK4 0.2 ms"),
        ("split", "simulation, split 1 ms"),
        ("streams", "streams + truth"),
        ("threaded", f"streams, {THREADS} threads"),
    ):
        wall, cpu = best[name]
        print(
            f"  {label:<24} {wall:6.3f} s / {cpu:6.3f} s  ({1e3 * wall / sim_s:.2f} ms per "
            f"simulated s)"
        )
    print(
        f"  samples: {n_samples / 1e6:.1f} M ({n_samples / sim_s:.0f} per s), "
        f"{1e9 * best['streams'][0] / n_samples:.1f} ns per sample"
    )
    for ref in ("rk4", "split"):
        print(
            f"  streams / simulation ({ref}): wall {best['streams'][0] / best[ref][0]:.0%}, "
            f"CPU {best['streams'][1] / best[ref][1]:.0%}"
        )
    print(
        "  streams / RK4 per repetition (CPU): "
        + ", ".join(f"{r:.0%}" for r in per_rep)
        + f"  (median {float(np.median(per_rep)):.0%})"
    )
    print(
        f"  streams on {THREADS} threads / RK4 per repetition (wall): "
        + ", ".join(f"{r:.0%}" for r in per_rep_wall)
        + f"  (median {float(np.median(per_rep_wall)):.0%})"
    )
    for name in ("rk4", "streams"):
        print(
            f"  {name} user / system s per repetition: "
            + ", ".join(f"{u:.2f}/{k:.2f}" for u, k in split[name])
        )
    users = [u_s / u_r for (u_s, _), (u_r, _) in zip(split["streams"], split["rk4"], strict=True)]
    print(
        "  streams / RK4 per repetition (user time only): "
        + ", ".join(f"{r:.0%}" for r in users)
        + f"  (median {float(np.median(users)):.0%})"
    )
    print(
        "  stages (best per stage, CPU s): "
        + ", ".join(f"{k} {v:.3f}" for k, v in sorted(stages.items(), key=lambda kv: -kv[1]))
    )
    # floors for scale: one Gaussian draw and one float64 copy per sample
    rng = np.random.default_rng(0)
    draw = min(_timed(lambda: rng.standard_normal(n_samples))[1] for _ in range(3))
    buf = np.ones(n_samples)
    copy = min(_timed(lambda: buf.copy())[1] for _ in range(3))
    print(
        f"  floors: {n_samples / 1e6:.1f} M numpy standard normals {draw:.3f} s, "
        f"a float64 copy of them {copy:.3f} s"
    )
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak resident memory of the process: {peak_mb:.0f} MB")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 5)
