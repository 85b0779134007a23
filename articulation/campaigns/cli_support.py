"""Glue for ``articulation campaign run|report|compare``: run or re-render, print what was
written; or set the headline figures of several campaigns side by side.

The manifest and the code version of the records are in :mod:`articulation.campaigns.provenance`.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path

from articulation.campaigns.evaluation import compare_table
from articulation.campaigns.runner import render_outputs, run_campaign
from articulation.errors import DataError, ParameterError

__all__ = ["cmd_compare", "cmd_report", "cmd_run"]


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
        redraw=getattr(args, "redraw", None),
    )
    print(
        f"campaign: {len(out['ran'])} cases run, {len(out['skipped'])} already done, "
        f"{len(out['errors'])} failed; wall {out['timing']['wall_s']:.1f} s"
    )
    if out["summary"] is not None:
        print(f"wrote {out['out_dir']}/report.html, summary.json, cases.csv, manifest.json")
    elif args.max_cases is not None:
        print("stopped after --max-cases; run again to finish")
    return 1 if out["errors"] else 0


def cmd_report(args: argparse.Namespace) -> int:
    """``articulation campaign report DIR``: re-render the outputs from the stored records."""
    render_outputs(args.dir)
    print(f"wrote {args.dir}/report.html, summary.json, cases.csv, manifest.json")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """``articulation campaign compare DIR [DIR ...]``: the headline figures side by side."""
    summaries = {}
    for d in args.dirs:
        p = Path(d) / "summary.json"
        try:
            summaries[d] = json.loads(p.read_text())
        except OSError as exc:
            raise DataError(
                f"{d}: no summary.json ({exc.strerror}); run or render it first"
            ) from None
        except ValueError as exc:
            raise DataError(f"{p}: not JSON ({exc})") from None
    print(compare_table(summaries), end="")
    return 0
