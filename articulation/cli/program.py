"""Running a command: parse, call it, and turn a user's mistake into one line and status 2."""

from __future__ import annotations

import argparse
import sys

from articulation.cli.argtypes import PROG, error_line
from articulation.cli.parser import build_parser
from articulation.cli.startup import quick_exit
from articulation.errors import ArticulationError


def _os_error(exc: OSError) -> str:
    names = " -> ".join(repr(str(f)) for f in (exc.filename, exc.filename2) if f is not None)
    reason = exc.strerror or str(exc)
    return f"{names}: {reason}" if names else reason


def run(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen command; a user error is one line on
    stderr and status 2 (a bug still shows its traceback)."""
    quick_exit()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ArticulationError as exc:
        message = str(exc)
    except OSError as exc:  # a path of the user's that cannot be read or written
        message = _os_error(exc)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    print(error_line(" ".join(message.split())), file=sys.stderr)  # one line, always
    return 2


def main(argv: list[str] | None = None) -> int:
    """The ``articulation`` command (``argv``: the arguments, default ``sys.argv[1:]``)."""
    return run(build_parser(), argv)
