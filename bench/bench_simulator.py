"""Simulator throughput: simulated seconds per wall second, against plain Python in-process.

1. One reference-fidelity run (RK4, dt = 0.2 ms, closed-loop algorithm) of a 60 km/h lane
   change, compiled kernel, against the *same* right-hand side and RK4 loop run as plain
   Python (``rhs.py_func`` and ``integrate_rk4.py_func``, i.e. numba switched off).
2. A campaign batch of 100 runs (Table 2 manoeuvres, both loads, all strategies, their mirror
   images, straight running at 20-90 km/h), sequential on one core, with the RK4 reference and
   with the split integrator (1 ms).

Run: ``.venv/bin/python bench/bench_simulator.py``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import contextlib
import itertools
import time

import numpy as np

from articulation.simulator import manoeuvres as mv
from articulation.simulator.control import STRATEGIES, initial_controller_state
from articulation.simulator.dynamics import N_OUTPUTS, N_STATES, S_U
from articulation.simulator.inputs import constant
from articulation.simulator.integrators import N_VALVE_STATE
from articulation.simulator.parameters import BusModel, kernel_vector
from articulation.simulator.simulation import simulate


@contextlib.contextmanager
def plain_python():
    """Swap every compiled function of the simulator modules for its Python body."""
    import articulation.simulator.control as control
    import articulation.simulator.dynamics as dynamics
    import articulation.simulator.integrators as integrators

    saved = []
    for mod in (dynamics, control, integrators):
        for name, obj in list(vars(mod).items()):
            if hasattr(obj, "py_func"):
                saved.append((mod, name, obj))
                setattr(mod, name, obj.py_func)
    try:
        yield integrators.integrate_rk4
    finally:
        for mod, name, obj in saved:
            setattr(mod, name, obj)


def _plain_python_run(model, man, duration_s):
    """The same RK4 loop and right-hand side, executed by the interpreter (no numba)."""
    P = kernel_vector(model)
    x = np.zeros(N_STATES)
    x[S_U] = man.speed_mps
    ctrl = initial_controller_state(STRATEGIES["alg"])
    vst = np.zeros(N_VALVE_STATE)
    vst[0] = -1.0
    n = int(round(duration_s / 2e-4))
    xs = np.empty((n // 5 + 1, N_STATES))
    outs = np.empty((n // 5 + 1, N_OUTPUTS))
    with plain_python() as loop:
        t0 = time.perf_counter()
        loop(
            x,
            ctrl,
            vst,
            P,
            -1,
            man.steer.array(),
            man.speed.array(),
            constant(0.0).array(),
            np.zeros((0, 3)),
            np.zeros((0, 7)),
            np.zeros((0, 2)),
            np.zeros(4),
            0,
            n,
            2e-4,
            50,
            5,
            False,
            xs,
            outs,
            0,
        )
        return time.perf_counter() - t0, x


def bench_reference() -> dict:
    model = BusModel.for_load("empty")
    man = mv.lane_change(model, 60 / 3.6)
    simulate(model, man.steer, man.speed, 1.0, "alg")  # compile / load cache
    reps = []
    for _ in range(5):
        t0 = time.perf_counter()
        simulate(model, man.steer, man.speed, man.duration_s, "alg")
        reps.append(time.perf_counter() - t0)
    wall = min(reps)
    py_dur = 0.5
    py_wall, _ = _plain_python_run(model, man, py_dur)
    return {
        "compiled_ms_per_sim_s": 1e3 * wall / man.duration_s,
        "compiled_x_realtime": man.duration_s / wall,
        "python_ms_per_sim_s": 1e3 * py_wall / py_dur,
        "python_x_realtime": py_dur / py_wall,
        "speedup": (py_wall / py_dur) / (wall / man.duration_s),
    }


def batch_cases() -> list:
    cases = []
    for load in ("empty", "loaded"):
        model = BusModel.for_load(load)
        mans = [
            mv.turn(model, 10 / 3.6, 15.0),
            mv.turn(model, 25 / 3.6, 15.0),
            mv.turn(model, 25 / 3.6, 30.0),
            mv.turn(model, 45 / 3.6, 30.0),
            mv.lane_change(model, 60 / 3.6),
            mv.lane_change(model, 80 / 3.6),
        ]
        for man, s in itertools.product(mans, ("alg", "D0", "D1", "D2", "Dmax")):
            cases.append((model, man, s))
        for man, s in itertools.product(mans, ("alg", "D1")):
            cases.append((model, mv.mirrored(man), s))
        for v in (20, 30, 40, 50, 60, 70, 80, 90):
            cases.append((model, mv.straight(v / 3.6, 20.0), "alg"))
    return cases


def bench_batch(integrator: str, dt_s: float) -> dict:
    cases = batch_cases()
    simulate(
        cases[0][0],
        cases[0][1].steer,
        cases[0][1].speed,
        0.1,
        "alg",
        dt_s=dt_s,
        integrator=integrator,
    )
    sim_s = 0.0
    t0 = time.perf_counter()
    for model, man, s in cases:
        simulate(
            model,
            man.steer,
            man.speed,
            man.duration_s,
            s,
            dt_s=dt_s,
            integrator=integrator,
            output_dt_s=1e-2,
        )
        sim_s += man.duration_s
    wall = time.perf_counter() - t0
    return {
        "runs": len(cases),
        "simulated_s": sim_s,
        "wall_s": wall,
        "x_realtime_per_core": sim_s / wall,
    }


def main() -> None:
    ref = bench_reference()
    print("reference fidelity (RK4 0.2 ms, algorithm, 60 km/h lane change, 16 s):")
    print(
        f"  compiled     {ref['compiled_ms_per_sim_s']:7.2f} ms per simulated s  "
        f"({ref['compiled_x_realtime']:6.0f}x real time)"
    )
    print(
        f"  plain Python {ref['python_ms_per_sim_s']:7.1f} ms per simulated s  "
        f"({ref['python_x_realtime']:6.2f}x real time)"
    )
    print(f"  ratio compiled / plain Python: {ref['speedup']:.0f}x")
    ref_batch = bench_batch("rk4", 2e-4)
    split = bench_batch("split", 1e-3)
    print("campaign batch, one core, sequential:")
    print(
        f"  RK4 0.2 ms  : {ref_batch['runs']} runs, {ref_batch['simulated_s']:.0f} s simulated "
        f"in {ref_batch['wall_s']:.2f} s -> {ref_batch['x_realtime_per_core']:.0f}x real time"
    )
    print(
        f"  split 1 ms  : {split['runs']} runs, {split['simulated_s']:.0f} s simulated "
        f"in {split['wall_s']:.2f} s -> {split['x_realtime_per_core']:.0f}x real time "
        f"(ratio to RK4 batch "
        f"{split['x_realtime_per_core'] / ref_batch['x_realtime_per_core']:.1f}x, "
        f"to plain Python {split['x_realtime_per_core'] / ref['python_x_realtime']:.0f}x)"
    )


if __name__ == "__main__":
    main()
