"""Start-up time of the ``articulation`` command: ``--help`` and a 0.1 s ``simulate``.

Each figure is the best of N fresh processes (wall time, and the child's CPU time), run
interleaved so that all of them see the same machine:

1. ``articulation --help`` (target <= 0.3 s).
2. ``articulation simulate --manoeuvre straight --speed-kmh 30 --duration-s 0.1`` on a warm
   numba cache, and its overhead: that wall time minus the pure simulation time, which is the
   same run's ``simulate`` + ``evaluate`` timed in this process once warm (target <= 1 s).
3. Floors in the same run: the interpreter alone (``python -c pass``), and any process that
   runs one cached compiled kernel (numpy, numba, numba's type registries, which import
   scipy.linalg for numba's BLAS check, one cache load); the overhead is shown against both.
4. Where the time of a ``simulate`` process goes, phase by phase (stamps in the child, the exit
   seen by this process), and against the same phases as before the start-up work (the fault
   models imported whatever the arguments, the interpreter's final garbage collections over the
   whole heap): the ratio is of one run, on one machine state.
5. With ``--cold``: the same ``simulate`` on an empty numba cache (``NUMBA_CACHE_DIR`` set to a
   new directory), every kernel it calls compiled; run once (it takes a minute or more).

Run: ``.venv/bin/python bench/bench_startup.py [N] [--cold]``. Prints figures; asserts nothing.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ARGV = ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--duration-s", "0.1"]

_SCRIPT = Path(sys.executable).with_name("articulation")
CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "articulation.cli"]

# A compiled kernel in a module of its own, loaded from numba's cache by the floor process (which
# leaves its heap out of the exit's garbage collections, as the command does).
FLOOR_KERNEL = """
from numba import njit


@njit(cache=True)
def one_more(x):
    return x + 1.0
"""

# The phases of one simulate process, stamped with the wall clock (the parent's clock too), the
# command's start-up as the CLI runs it (cli/startup.py). BEFORE=1 restores the start-up as it
# was: the command's imports under the collector, the fault models imported whatever the
# arguments, and the exit's collections over the whole heap (gc.unfreeze registered before
# quick_exit's gc.freeze runs after it: exit handlers run last-registered first).
PHASES = f"""
import time
t = [time.time()]
import atexit, contextlib, gc, io, json, os, sys
from articulation.cli import build_parser
from articulation.cli.startup import imported, quick_exit
args = build_parser().parse_args({ARGV!r})
t.append(time.time())
before = bool(os.environ.get("BEFORE"))
if before:
    atexit.register(gc.unfreeze)
quick_exit()
if before:
    import articulation.cli.simulate
    import articulation.simulator.faults
    block = contextlib.nullcontext(articulation.cli.simulate)
else:
    block = imported("simulate")
with block as command:
    t.append(time.time())
    from numba.core.registry import cpu_target
    cpu_target.target_context.refresh()  # numba's type registries; they import scipy.linalg
    t.append(time.time())
    with contextlib.redirect_stdout(io.StringIO()):
        code = command.execute(args)
t.append(time.time())
sys.stderr.write(json.dumps(t))
sys.exit(code)
"""
PHASE_NAMES = (
    "interpreter start",
    "cli import + parser",
    "command imports (numpy, numba, simulator)",
    "numba type registries (+ scipy.linalg)",
    "run (kernel cache loads, simulation, report)",
    "exit",
)


def _child(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float, str]:
    """Run ``cmd``; its wall time (s), CPU time (s, user + system) and stderr."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env
    )
    err = proc.stderr.read() if proc.stderr else ""
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode:
        raise SystemExit(f"{cmd} failed ({proc.returncode}): {err}")
    return wall, usage.ru_utime + usage.ru_stime, err


def _phases_child(env: dict[str, str]) -> list[float]:
    """One simulate process taken apart: seconds per phase of PHASE_NAMES."""
    spawn = time.time()
    _, _, err = _child([sys.executable, "-c", PHASES], env)
    end = time.time()
    edges = [spawn, *json.loads(err), end]
    return [b - a for a, b in zip(edges[:-1], edges[1:], strict=True)]


def pure_simulation_s(repeats: int = 30) -> float:
    """The 0.1 s run of ARGV (simulate + evaluate) in this process once warm, best of repeats."""
    from articulation.simulator import manoeuvres as mv
    from articulation.simulator.evaluation import evaluate
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.simulation import simulate
    from articulation.units import kmh_to_mps

    def once() -> float:
        t0 = time.perf_counter()
        model = BusModel.for_load("empty")
        man = mv.by_name("straight", model, kmh_to_mps(30.0), 0.1)
        res = simulate(model, man.steer, man.speed, 0.1, "alg", faults=[], meta={})
        evaluate(res, man, model.options.gamma_stop_rad)
        return time.perf_counter() - t0

    once()  # the kernels' cache loads
    return min(once() for _ in range(repeats))


def main(n: int, cold: bool) -> None:
    load0 = os.getloadavg()
    env = dict(os.environ)
    print(
        f"start-up of {Path(CLI[0]).name} (python {sys.version.split()[0]}, "
        f"bytecode {'not ' if sys.flags.dont_write_bytecode else ''}written, "
        f"load average {load0[0]:.1f})"
    )
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "floor_kernel.py").write_text(FLOOR_KERNEL)
        floor = [
            sys.executable,
            "-c",
            f"import atexit, gc, sys; atexit.register(gc.freeze); sys.path.insert(0, {tmp!r}); "
            "import floor_kernel; floor_kernel.one_more(1.0)",
        ]
        runs = {
            "help": CLI + ["--help"],
            "simulate": CLI + ARGV,
            "python": [sys.executable, "-c", "pass"],
            "floor": floor,
        }
        for cmd in runs.values():  # warm: numba's cache, the page cache, bytecode
            _child(cmd, env)
        wall: dict[str, list[float]] = {k: [] for k in runs}
        cpu: dict[str, list[float]] = {k: [] for k in runs}
        phases: dict[str, list[list[float]]] = {"now": [], "before": []}
        for _ in range(n):
            for key, cmd in runs.items():
                w, c, _ = _child(cmd, env)
                wall[key].append(w)
                cpu[key].append(c)
            phases["now"].append(_phases_child(env))
            phases["before"].append(_phases_child(env | {"BEFORE": "1"}))
    pure = pure_simulation_s()

    def fig(key: str) -> str:
        return (
            f"wall best {min(wall[key]):.3f} s (median {statistics.median(wall[key]):.3f}), "
            f"CPU best {min(cpu[key]):.3f} s"
        )

    overhead = min(wall["simulate"]) - pure
    print(f"  --help: {fig('help')}  (target <= 0.3 s)")
    print(f"  simulate 0.1 s: {fig('simulate')}")
    print(f"  pure simulation (simulate + evaluate, warm, in process): {pure * 1e3:.1f} ms")
    print(f"  overhead: {overhead:.3f} s  (target <= 1 s)")
    print(f"  floor, interpreter alone: {fig('python')}")
    print(f"  floor, one cached numba kernel in a fresh process: {fig('floor')}")
    print(
        f"  overhead / interpreter: {overhead / min(wall['python']):.1f}x; "
        f"overhead / numba floor: {overhead / min(wall['floor']):.2f}x"
    )
    print(f"  phases of one simulate process (s, best of {n}; before the start-up work):")
    best = {k: [min(col) for col in zip(*v, strict=True)] for k, v in phases.items()}
    for name, now, before in zip(PHASE_NAMES, best["now"], best["before"], strict=True):
        print(f"    {name:<46} {now:.3f}  ({before:.3f})")
    totals = {k: [sum(p) for p in v] for k, v in phases.items()}
    ratios = [a / b for a, b in zip(totals["now"], totals["before"], strict=True)]
    print(
        f"    {'total':<46} {min(totals['now']):.3f}  ({min(totals['before']):.3f}); "
        f"now / before per run: {min(ratios):.0%}-{max(ratios):.0%}, "
        f"median {statistics.median(ratios):.0%}"
    )
    if cold:
        with tempfile.TemporaryDirectory() as cache:
            w, c, _ = _child(CLI + ARGV, env | {"NUMBA_CACHE_DIR": cache})
        print(
            f"  simulate 0.1 s, cold numba cache (every kernel compiled): "
            f"wall {w:.1f} s, CPU {c:.1f} s"
        )
    load1 = os.getloadavg()
    print(f"  load average {load0[0]:.1f} -> {load1[0]:.1f}")


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--cold"]
    main(int(args[0]) if args else 7, "--cold" in sys.argv[1:])
