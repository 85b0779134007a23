"""``python -m articulation.service``: an alias of ``articulation token ...`` and ``articulation
vehicle ...`` (the same code, :mod:`articulation.service.admin`)."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from articulation.cli import Parser
    from articulation.service.admin import add_commands

    p = Parser(
        prog="python -m articulation.service",
        description="Administer a service store: tokens and vehicles (the same as "
        "'articulation token' and 'articulation vehicle').",
    )
    add_commands(p.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    return p


def main(argv: list[str] | None = None) -> int:
    from articulation.cli import run

    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
