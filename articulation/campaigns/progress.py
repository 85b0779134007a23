"""Progress of a campaign or of ``reproduce`` on a stream, drawn by tqdm (issue 15, item 6).

On a terminal tqdm redraws one bar in place, as wide as the terminal. Anywhere else --
CI, a log file, a pipe -- redraws are carriage returns, one endless line in a log; there every
redraw is written as a plain line of its own instead, at most every ``every_s`` seconds and once
at the end.
"""

from __future__ import annotations

import os
from typing import TextIO

from tqdm import tqdm

__all__ = ["progress_bar"]

#: The line written off a terminal (a log reader finds "6/6 cases" as before tqdm).
_LOG_FORMAT = (
    "{desc} {n_fmt}/{total_fmt} {unit}s ({percentage:.0f} %), {rate_fmt}, "
    "elapsed {elapsed}, left {remaining}{postfix}"
)


class _Lines:
    """The file tqdm writes to off a terminal: each redraw (``\\r``, the status, padding
    spaces) becomes one line; a repeat of the last line is dropped (tqdm redraws on close)."""

    def __init__(self, stream):
        self.stream = stream
        self.last: str | None = None

    def write(self, s: str) -> None:
        line = s.replace("\r", "").strip()
        if line and line != self.last:
            self.stream.write(line + "\n")
            self.last = line

    def flush(self) -> None:
        self.stream.flush()


class _Bar(tqdm):
    """tqdm without its monitor thread: cases take seconds, so checking the clock at each
    update (``miniters=1``) is enough, and ``reproduce`` forks its workers after the bar is
    made (forking a process that runs threads is deprecated)."""

    monitor_interval = 0


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


def progress_bar(
    total: int,
    stream: TextIO | None,
    *,
    desc: str,
    initial: int = 0,
    unit: str = "case",
    every_s: float = 10.0,
) -> tqdm:
    """A tqdm bar of ``total`` items on ``stream`` (None: a disabled bar, nothing written).

    ``initial`` items are done already (a resumed campaign): the rate and the time left count
    only the items done from now on. The rate is the mean since the start (``smoothing=0``),
    not a recent one: cases differ in length, and the time left should not jump with each.
    Off a terminal a line is written at most every ``every_s`` seconds, and at ``close()``.
    """
    if stream is None:
        return _Bar(total=total, initial=initial, disable=True)
    if _isatty(stream):
        # nrows given: a terminal that reports 0 rows (a bare pty, `docker run -t` at start)
        # makes tqdm hide bar 0 as "beyond the screen"; only the one bar is ever drawn
        try:
            cols = os.get_terminal_size(stream.fileno()).columns
        except (AttributeError, OSError, ValueError):
            cols = 0
        return _Bar(
            total=total,
            initial=initial,
            desc=desc,
            unit=unit,
            file=stream,
            ncols=cols if cols > 0 else 100,
            nrows=20,
            mininterval=0.5,
            miniters=1,
            smoothing=0,
        )
    return _Bar(
        total=total,
        initial=initial,
        desc=desc,
        unit=unit,
        file=_Lines(stream),
        bar_format=_LOG_FORMAT,
        mininterval=every_s,
        miniters=1,
        smoothing=0,
    )
