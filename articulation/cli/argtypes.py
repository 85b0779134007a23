"""The parser's pieces: one-line usage errors, ``--version``, and the argument types.

Each type refuses a bad value while parsing, before any work starts, with a message in the
user's units (argparse turns its ``ArgumentTypeError`` into the one usage line of
:class:`Parser`).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path

PROG = "articulation"


def error_line(message: str) -> str:
    """``message`` as the command's one error line."""
    return f"{PROG}: error: {message}"


class Parser(argparse.ArgumentParser):
    """argparse with usage errors in one line (usage + message is several)."""

    def error(self, message: str):
        self.exit(2, error_line(f"{message} (see '{self.prog} --help')") + "\n")


class Version(argparse.Action):
    """``--version``, read from the installed distribution only when asked."""

    def __init__(
        self,
        option_strings,
        dest=argparse.SUPPRESS,
        default=argparse.SUPPRESS,
        help="print the version and exit",
    ):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        try:
            version = metadata.version("articulation")
        except metadata.PackageNotFoundError:  # run from a source tree that is not installed
            from articulation import __version__ as version
        print(f"{PROG} {version}")
        parser.exit()


def number(unit: str, *, minimum: float = 0.0, strict: bool = True) -> Callable[[str], float]:
    """Type of a finite number above ``minimum`` (or at least it, ``strict=False``) in ``unit``."""
    bound = f"> {minimum:g}" if strict else f">= {minimum:g}"

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number ({unit}), was {text!r}") from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"must be {bound} {unit}, was {text}")
        return value

    convert.__name__ = f"number ({unit})"
    return convert


def integer(
    minimum: int, maximum: int | None = None, what: str = "an integer"
) -> Callable[[str], int]:
    """Type of an integer in ``minimum..maximum`` (no upper bound when ``maximum`` is None)."""

    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, was {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            span = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise argparse.ArgumentTypeError(f"must be {what} {span}, was {value}")
        return value

    convert.__name__ = what
    return convert


positive_int = integer(1)
seed = integer(0)
port = integer(0, 65535, "a TCP port")  # 0: the system picks a free one
fixed_port = integer(1, 65535, "a TCP port")
speed_kmh = number("km/h")
seconds = number("s")


def port_pair(text: str) -> tuple[int, int]:
    """``GRPC,WEB``: two distinct ports. A single port is refused rather than guessed: Rerun's
    own default gRPC port is 9876, so ``9876`` alone could mean either."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"takes two ports GRPC,WEB (e.g. 9876,9090), was {text!r}")
    grpc, web = (fixed_port(p.strip()) for p in parts)
    if grpc == web:
        raise argparse.ArgumentTypeError(f"the gRPC and web ports must differ, both were {grpc}")
    return grpc, web


def _output(text: str, *, directory: bool) -> str:
    """Check, before any work, that ``text`` can be written: missing directories on the way are
    created when the output is written (as ``mkdir -p``), so the nearest existing ancestor must
    be a writable directory."""
    p = Path(text)
    try:
        if directory and p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
        if not directory and p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a directory; give a file name")
        if p.exists() and not os.access(p, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not writable")
        base = p if directory else p.parent
        while not base.exists():
            base = base.parent
        if not base.is_dir():
            raise argparse.ArgumentTypeError(
                f"cannot create {text!r}: {str(base)!r} is a file, not a directory"
            )
        if not os.access(base, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: directory {str(base)!r} is not writable"
            )
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot use {text!r}: {exc.strerror}") from None
    return text


def out_file(text: str) -> str:
    """Type of an output file that can be written (its directories are created on writing)."""
    return _output(text, directory=False)


def out_dir(text: str) -> str:
    """Type of an output directory that can be created or written."""
    return _output(text, directory=True)
