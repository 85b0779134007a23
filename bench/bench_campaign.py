"""Campaign throughput: simulated hours of full-streams city driving per wall hour per core.

What is timed is exactly a campaign case (:func:`articulation.campaigns.outcome.run_case`): per
10-minute trip a random city route (20-60 km/h, ISO 8608 class C road), the vehicle run with
the split integrator (1 ms), every sensor stream of the default layout (52 channels, 37 666
samples/s) with its ground truth, cut into 10-s ingest batches and fed to the VehicleMonitor
(fusion, pair displacement for 7 members, valve diagnostics, health, trends, alarms), plus the
campaign's own reductions against the truth. One process, one core; CPU time of the process
(``time.process_time``) and wall time are both reported, since the machine is shared.

A second figure splits one trip into its stages (simulation, stream generation, monitor) with
the timings ``simulate_streams`` reports.

Target (issue 6): >= 100 simulated hours per wall hour per core.

Run: ``.venv/bin/python bench/bench_campaign.py [--trips N]``.
"""

from __future__ import annotations

import argparse
import sys
import time

from articulation.campaigns import outcome as oc
from articulation.campaigns.spec import (
    CommissioningCase,
    CommissioningSpec,
    DriveSpec,
    MonitorCase,
)

TARGET_SIM_H_PER_H = 100.0


def case_throughput(trips: int, seed: int = 7) -> dict:
    """Time one commissioning trip, then one case of ``trips`` 10-minute trips."""
    drive = DriveSpec(scenario="city", trip_s=600.0, batch_s=10.0)
    comm_spec = CommissioningSpec(max_duration_s=600.0)
    comm = CommissioningCase("city", "empty", None, seed, drive, comm_spec, ())
    c_wall, c_cpu = time.perf_counter(), time.process_time()
    commissioning = oc.run_commissioning(comm)
    c_wall, c_cpu = time.perf_counter() - c_wall, time.process_time() - c_cpu
    case = MonitorCase(
        "city",
        "empty",
        None,
        "bearing_play",
        "bearing",
        "action",
        "bearing_play:bearing=0.00095m@300.0s",
        seed,
        0,
        600.0 * trips,
        drive,
        comm_spec,
        (),
    )
    wall, cpu = time.perf_counter(), time.process_time()
    res = oc.run_case(case, commissioning)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    sim_h = res["operating_s"] / 3600.0
    return {
        "trips": trips,
        "sim_h": sim_h,
        "wall_s": wall,
        "cpu_s": cpu,
        "sim_h_per_cpu_h": sim_h / (cpu / 3600.0),
        "sim_h_per_wall_h": sim_h / (wall / 3600.0),
        "commissioning_cpu_s": c_cpu,
        "commissioning_wall_s": c_wall,
    }


def stage_split(seed: int = 8) -> dict:
    """CPU seconds of each stage of one 10-minute trip (simulation, streams, monitor)."""
    from articulation.layout import default_layout
    from articulation.signal.monitor import VehicleMonitor
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.streams import StreamOptions, simulate_streams

    model = BusModel.for_load("empty")
    route_rng, stream_rng = oc._seed_streams(seed, 1, 0, 0)
    t = time.process_time()
    steer, speed = oc._route(DriveSpec(), model, None, 600.0, route_rng)
    route_s = time.process_time() - t
    timings: dict = {}
    t = time.process_time()
    _, streams = simulate_streams(
        model,
        steer,
        speed,
        600.0,
        stream_rng,
        integrator="split",
        options=StreamOptions(
            vehicle_seed=oc.vehicle_seed(seed), truth_decimation=10, band_window_s=2.0
        ),
        timings=timings,
    )
    gen_s = time.process_time() - t
    mon = VehicleMonitor("bench", default_layout())
    t = time.process_time()
    for b in streams.cut_batches("bench", 10.0):
        mon.process(b)
    mon_s = time.process_time() - t
    return {
        "route_s": route_s,
        "simulation_s": timings["simulation"],
        "streams_s": gen_s - timings["simulation"],
        "monitor_s": mon_s,
        "samples": streams.n_samples,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trips", type=int, default=3, help="10-minute trips in the timed case")
    args = p.parse_args(argv)
    # warm-up: numba caches and lane-change calibrations are loaded in the first trip
    stage_split(seed=99)
    st = stage_split()
    total = st["route_s"] + st["simulation_s"] + st["streams_s"] + st["monitor_s"]
    print("one 10-minute city trip, CPU s (one core):")
    for k in ("route_s", "simulation_s", "streams_s", "monitor_s"):
        print(f"  {k[:-2]:<11} {st[k]:6.2f} s  ({100 * st[k] / total:4.1f} %)")
    print(
        f"  total       {total:6.2f} s = {600.0 / total:.0f}x real time "
        f"({st['samples'] / 600.0:.0f} samples/s of streams)"
    )
    r = case_throughput(args.trips)
    print(
        f"campaign case, {r['trips']} trips = {r['sim_h']:.2f} simulated h: "
        f"CPU {r['cpu_s']:.1f} s, wall {r['wall_s']:.1f} s"
    )
    print(
        f"  throughput: {r['sim_h_per_cpu_h']:.0f} simulated h per CPU hour (one core), "
        f"{r['sim_h_per_wall_h']:.0f} per wall hour on this shared machine "
        f"(target >= {TARGET_SIM_H_PER_H:.0f})"
    )
    print(f"  commissioning trip (10 min): CPU {r['commissioning_cpu_s']:.1f} s")
    ok = r["sim_h_per_cpu_h"] >= TARGET_SIM_H_PER_H
    print("  target met" if ok else "  TARGET MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
