"""A command's start-up: its module imported when it runs, and the garbage collector kept off
the heap that the imports build (issue 15, item 7).

Most of a short ``simulate`` is numpy's and numba's own start-up (importing them, and numba's
type registries at the first cache load), which nothing here shortens; ``bench/bench_startup.py``
measures the command against that floor. What the collector spent on that heap (about 110 000
long-lived objects: modules, numba's types and dispatchers) is saved: its collections went over
them during the imports (0.15 s on a quiet machine), and Python's exit went over all of them
once more (0.3-0.4 s), for objects the end of the process frees anyway.
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import functools
import gc
import importlib
from collections.abc import Callable, Iterator
from types import ModuleType


@contextlib.contextmanager
def imported(name: str) -> Iterator[ModuleType]:
    """The module ``articulation.cli.<name>`` of a command, for the block that runs it.

    The import runs with the collector paused, and the objects it leaves are frozen out of the
    collections until the block ends (``gc.freeze``: they live as long as the process anyway,
    and the import leaves a few hundred objects of garbage). They are unfrozen then, for a
    caller that goes on (the tests call :func:`~articulation.cli.main` in their own process).
    """
    enabled = gc.isenabled()
    gc.disable()
    try:
        module = importlib.import_module(f"articulation.cli.{name}")
        gc.freeze()
    finally:
        if enabled:
            gc.enable()
    try:
        yield module
    finally:
        gc.unfreeze()


def command(name: str) -> Callable[[argparse.Namespace], int]:
    """The command ``articulation.cli.<name>.execute``, its module :func:`imported` when it
    runs."""

    def execute(args: argparse.Namespace) -> int:
        with imported(name) as module:
            return module.execute(args)

    execute.__qualname__ = f"{name}.execute"
    return execute


@functools.cache
def quick_exit() -> None:
    """Have the interpreter's exit leave the heap out of its garbage collections.

    Frozen objects are left out of them; the end of the process frees them anyway, and Python
    does not promise finalizers at exit (the commands close their files and sockets
    themselves). The other exit handlers (logging, weakref finalizers) still run. Registered
    once per process.
    """
    atexit.register(gc.freeze)
