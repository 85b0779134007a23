"""Glue for ``articulation campaign run|report``: run or re-render, print what was written.

The manifest and the code version of the records are in :mod:`articulation.campaigns.provenance`.
"""

from __future__ import annotations

import argparse
import signal
import sys

from articulation.campaigns.runner import render_outputs, run_campaign
from articulation.errors import ParameterError

__all__ = ["cmd_report", "cmd_run"]


def cmd_run(args: argparse.Namespace) -> int:
    """``articulation campaign run SPEC --out DIR [--workers N] [--scheduler ADDRESS]``."""
    if args.workers < 1:
        raise ParameterError(f"--workers must be >= 1, was {args.workers}")
    # a terminated campaign unwinds (stopping its workers); every stored case stays valid
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    out = run_campaign(
        args.spec,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        progress_stream=sys.stderr,
        max_cases=args.max_cases,
    )
    print(
        f"campaign: {len(out['ran'])} cases run, {len(out['skipped'])} already done, "
        f"{len(out['errors'])} failed; wall {out['timing']['wall_s']:.1f} s"
    )
    if out["summary"] is not None:
        print(f"wrote {args.out}/report.html, summary.json, cases.csv, manifest.json")
    elif args.max_cases is not None:
        print("stopped after --max-cases; run again to finish")
    return 1 if out["errors"] else 0


def cmd_report(args: argparse.Namespace) -> int:
    """``articulation campaign report DIR``: re-render the outputs from the stored records."""
    render_outputs(args.dir)
    print(f"wrote {args.dir}/report.html, summary.json, cases.csv, manifest.json")
    return 0
