"""What a campaign's results were computed with: the manifest and the code version.

The manifest records what is needed to reproduce any number of a campaign: the spec as read,
its seeds, the key of every case, the package and dependency versions, the Python version and
platform, and the git commit of the source tree (with a flag when it had local changes), plus
the run's timings (the only part that changes between identical runs).
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from articulation.campaigns.spec import CampaignSpec

__all__ = ["DEPENDENCIES", "git_commit", "manifest", "versions"]

#: Distributions whose versions go into the manifest.
DEPENDENCIES = (
    "articulation",
    "numpy",
    "scipy",
    "numba",
    "filterpy",
    "matplotlib",
    "pyarrow",
    "dask",
    "distributed",
    "rerun-sdk",
    "jinja2",
    "tqdm",
    "tomli-w",
)


def versions() -> dict[str, str | None]:
    """Installed versions of :data:`DEPENDENCIES` (None when not installed)."""
    out: dict[str, str | None] = {}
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
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        ).stdout.strip()
        dirty = (
            subprocess.run(
                ["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                cwd=where,
                capture_output=True,
                text=True,
                timeout=10,
                check=True,
            ).stdout.strip()
            != ""
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": dirty}


def manifest(spec: CampaignSpec, records: list[dict], timing: dict | None) -> dict:
    """The manifest of a rendered campaign (see the module docstring)."""
    return {
        "campaign": spec.name,
        "kind": spec.kind,
        "spec": spec.to_dict(),
        "seeds": list(spec.seeds) if spec.kind == "monitor" else [],
        "cases": [r["key"] for r in records],
        "n_errors": sum(1 for r in records if r["status"] != "ok"),
        "versions": versions(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "git": git_commit(),
        "run": timing,
        "code_of_records": sorted({json.dumps(r.get("code"), sort_keys=True) for r in records}),
        "case_cpu_s_stored": sum((r.get("timing") or {}).get("cpu_s", 0.0) for r in records),
    }
