"""Glue for ``articulation campaign run|report`` and the campaign manifest (issue 6).

The manifest records what is needed to reproduce any number of a campaign: the spec as read,
its seeds, the key of every case, the package and dependency versions, the Python version and
platform, and the git commit of the source tree (with a flag when it had local changes), plus
the run's timings (the only part that changes between identical runs).
"""

from __future__ import annotations

import json
import platform
import signal
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["DEPENDENCIES", "cmd_report", "cmd_run", "git_commit", "manifest", "versions"]

#: Distributions whose versions go into the manifest.
DEPENDENCIES = ("articulation", "numpy", "scipy", "numba", "filterpy", "matplotlib", "pyarrow",
                "dask", "distributed", "rerun-sdk")


def versions() -> dict[str, str | None]:
    """Installed versions of :data:`DEPENDENCIES` (None when not installed)."""
    out = {}
    for name in DEPENDENCIES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(path: str | Path | None = None) -> dict | None:
    """``{"commit": sha, "dirty": bool}`` of the git tree holding ``path`` (default: this
    package's source), or None outside a git checkout or without git."""
    # the package directory: its files are the code that computed the results
    where = Path(path) if path is not None else Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                "."], cwd=where, capture_output=True, text=True, timeout=10,
                               check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": dirty}


def manifest(spec, records: list[dict], timing: dict | None) -> dict:
    """The manifest of a rendered campaign (see the module docstring)."""
    return {"campaign": spec.name, "kind": spec.kind, "spec": spec.to_dict(),
            "seeds": list(spec.seeds) if spec.kind == "monitor" else [],
            "cases": [r["key"] for r in records],
            "n_errors": sum(1 for r in records if r["status"] != "ok"),
            "versions": versions(), "python": sys.version.split()[0],
            "platform": platform.platform(), "git": git_commit(),
            "run": timing,
            "code_of_records": sorted({json.dumps(r.get("code"), sort_keys=True)
                                       for r in records}),
            "case_cpu_s_stored": sum((r.get("timing") or {}).get("cpu_s", 0.0)
                                     for r in records)}


def cmd_run(args) -> int:
    """``articulation campaign run SPEC --out DIR [--workers N] [--scheduler ADDRESS]``."""
    from articulation.campaigns.runner import run_campaign
    from articulation.errors import ParameterError

    if args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, was {args.workers}")
    # a terminated campaign unwinds (stopping its workers); every stored case stays valid
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    out = run_campaign(args.spec, args.out, workers=args.workers, scheduler=args.scheduler,
                       progress_stream=sys.stderr, max_cases=args.max_cases)
    print(f"campaign: {len(out['ran'])} cases run, {len(out['skipped'])} already done, "
          f"{len(out['errors'])} failed; wall {out['timing']['wall_s']:.1f} s")
    if out["summary"] is not None:
        print(f"wrote {args.out}/report.html, summary.json, cases.csv, manifest.json")
    elif args.max_cases is not None:
        print("stopped after --max-cases; run again to finish")
    return 1 if out["errors"] else 0


def cmd_report(args) -> int:
    """``articulation campaign report DIR``: re-render the outputs from the stored records."""
    from articulation.campaigns.runner import render_outputs

    render_outputs(args.dir)
    print(f"wrote {args.dir}/report.html, summary.json, cases.csv, manifest.json")
    return 0
