"""Today's code beside the current code: a baseline commit in a git worktree, run in a subprocess.

This machine's speed drifts by up to 2x between days and by 30 % within minutes, so a figure is
only comparable with one measured in the same minutes. A benchmark script with a ``--worker``
mode measures and prints one JSON line; :func:`alternate` runs that worker on the baseline
commit (checked out once with ``git worktree add --detach /tmp/bench-baseline-<commit>``, the
only change of git state a benchmark makes, and removed afterwards unless kept) and on the
current tree, alternately, and returns both sides' results per round.

The worker finds the code it measures through ``--tree``: it puts that tree first on
``sys.path`` (before the editable install of the current tree) and imports everything from it.
"""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
DEFAULT_BASELINE = "edc2a1d"


def use_tree(argv: list[str]) -> pathlib.Path:
    """In a worker: the ``--tree`` argument put first on ``sys.path`` (default this tree)."""
    tree = ROOT
    if "--tree" in argv:
        tree = pathlib.Path(argv[argv.index("--tree") + 1])
    sys.path.insert(0, str(tree))
    return tree


def worktree(commit: str) -> tuple[pathlib.Path, bool]:
    """The baseline checked out at ``/tmp/bench-baseline-<commit>``; (path, created now)."""
    path = pathlib.Path(f"/tmp/bench-baseline-{commit}")
    if path.exists():
        return path, False
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit],
        check=True,
        capture_output=True,
    )
    return path, True


def remove_worktree(path: pathlib.Path) -> None:
    """``git worktree remove --force`` (the numba caches of the run are untracked files)."""
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(path)],
        check=True,
        capture_output=True,
    )


def run_worker(script: pathlib.Path, tree: pathlib.Path, args: list[str]) -> dict:
    """One worker run of ``script`` measuring the code of ``tree``; its JSON result."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    proc = subprocess.run(
        [sys.executable, str(script), "--worker", "--tree", str(tree), *args],
        env=env,
        cwd=str(tree),
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr else "failed"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def alternate(
    script: pathlib.Path, args: list[str], commit: str, rounds: int, keep: bool
) -> list[tuple[dict, dict]]:
    """``rounds`` pairs (baseline, current) of worker results, run alternately."""
    tree, created = worktree(commit)
    out = []
    try:
        for i in range(rounds):
            base = run_worker(script, tree, args)
            print(f"  round {i + 1}: baseline done", file=sys.stderr, flush=True)
            cur = run_worker(script, ROOT, args)
            print(f"  round {i + 1}: current done", file=sys.stderr, flush=True)
            out.append((base, cur))
    finally:
        if created and not keep:
            remove_worktree(tree)
    return out


def ratio_line(name: str, base: float | None, cur: float | None, unit: str, better: str) -> str:
    """``name: baseline X, current Y, ratio``; ``better`` says which way is better ("lower" for
    a cost, "higher" for a throughput), so the ratio printed is the speed-up (> 1: faster)."""
    if base is None or cur is None:
        return f"  {name:<44} baseline {_fmt(base, unit)}, current {_fmt(cur, unit)}"
    speedup = base / cur if better == "lower" else cur / base
    return (
        f"  {name:<44} baseline {_fmt(base, unit)}, current {_fmt(cur, unit)}: "
        f"{speedup:.2f}x {'faster' if speedup >= 1 else 'slower'}"
    )


def _fmt(x: float | None, unit: str) -> str:
    return "n/a" if x is None else f"{x:.3f} {unit}".strip()


def dump(result: dict) -> None:
    """A worker's result as the last line of its output."""
    print(json.dumps(result), flush=True)
