"""``articulation campaign run|report|compare``: the glue is ``campaigns.cli_support``."""

from __future__ import annotations

import argparse

from articulation.campaigns import cli_support


def execute(args: argparse.Namespace) -> int:
    """Run (or resume) a campaign, re-render a campaign directory, or compare several."""
    if args.campaign_command == "run":
        return cli_support.cmd_run(args)
    if args.campaign_command == "compare":
        return cli_support.cmd_compare(args)
    return cli_support.cmd_report(args)
