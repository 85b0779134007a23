"""The ``articulation`` command: one subcommand per job, each with ``--help``.

A user's mistake (a bad value, an unusable path, a port in use, an unusable data directory)
ends in one line ``articulation: error: ...`` on stderr and exit status 2, never a traceback:
the argument types refuse bad values while parsing, before any work starts, in the user's
units; :func:`run` turns the package's :class:`ArticulationError` and ``OSError`` into that
line.

Where each part lives:

* ``program.py``: :func:`main` and :func:`run`, parse, run the command, the one-line error
  handling and its exit status.
* ``parser.py``: :func:`build_parser` (and :func:`subcommands` to walk it), every
  subcommand's arguments and help, with the glossaries of the choices (``MANOEUVRES``,
  ``DAMPING``, ``LOADS``); ``token`` and ``vehicle`` are wired in from
  ``service.admin.add_commands``.
* ``argtypes.py``: :class:`Parser` (usage errors in one line), ``--version`` and the argument
  types (numbers in their units, ports, writable outputs).
* ``ports.py``: binding a listening port, or one line saying why not.
* ``startup.py``: a command's module imported when it runs, the garbage collector kept off
  the heap of imports, and an exit that does not collect it (start-up time).
* one module per command: ``simulate.py``, ``reproduce.py``, ``campaign.py`` (run, report),
  ``demo.py``, ``serve.py`` (uvicorn on the bound socket, the live-view bridge), ``view.py``.

A command's module is imported only when that command runs, so it imports what it needs at its
top; ``--help`` imports none of them (no numpy, numba or FastAPI: it must stay fast).
"""

from articulation.cli.argtypes import PROG, Parser
from articulation.cli.parser import DAMPING, LOADS, MANOEUVRES, build_parser, subcommands
from articulation.cli.program import main, run

__all__ = [
    "DAMPING",
    "LOADS",
    "MANOEUVRES",
    "PROG",
    "Parser",
    "build_parser",
    "main",
    "run",
    "subcommands",
]
