"""``articulation reproduce``: the paper's Table 2 matrix and Fig. 7 (``campaigns.paper``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from articulation.campaigns.paper import reproduce


def execute(args: argparse.Namespace) -> int:
    """Run every Table 2 case; print the table and what was written."""
    summary = reproduce(
        args.out,
        workers=args.workers,
        paper_literal_tyres=args.paper_literal_tyres,
        progress_stream=sys.stderr,
    )
    print((Path(args.out) / "table2.md").read_text())
    print(
        f"wrote {args.out}/table2.json, table2.md, fig7_mean_abs_slip.png/.svg "
        f"({len(summary['cases'])} cases)"
    )
    return 0
