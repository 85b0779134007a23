"""The data directory and its files: created private, locked by one service process, and
problems with them reported in one line naming the path."""

from __future__ import annotations

import os
from pathlib import Path

from articulation.errors import ConfigError, StateError

__all__ = ["DataDirLock", "path_problem", "private_dir"]


def path_problem(path: Path, exc: BaseException) -> str:
    """One line naming ``path`` and why it cannot be used (data directory unwritable, file
    read-only, or the system's own reason)."""
    d = path.parent
    if d.is_dir() and not os.access(d, os.W_OK | os.X_OK):
        return f"data directory {str(d)!r} is not writable"
    if path.is_dir():
        return f"{str(path)!r} is a directory, not a file"
    if path.exists() and not os.access(path, os.R_OK | os.W_OK):
        return f"{str(path)!r} is read-only"
    reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
    return f"cannot open {str(path)!r}: {reason}"


def private_dir(d: Path) -> None:
    """Create the data directory with mode 0700: the store holds monitor checkpoints and token
    hashes. An existing directory is used as it is (the operator chose it; the command line
    warns when others can enter it)."""
    try:
        if d.exists() and not d.is_dir():
            raise ConfigError(f"data directory {str(d)!r} is a file, not a directory")
        d.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(
            f"cannot create data directory {str(d)!r}: {exc.strerror or exc}"
        ) from None


def _private_opener(path, flags: int) -> int:
    """``open(..., opener=)`` creating a missing file 0600 (an existing one keeps its mode)."""
    return os.open(path, flags, 0o600)


class DataDirLock:
    """Exclusive advisory lock on a data directory, held by the one service process using it.

    Monitors live in the process's memory, so two service processes on one store would each
    advance their own copy of a vehicle's monitor: refuse the second one at start. The kernel
    drops the lock when the process dies (SIGKILL included), so a crash never leaves it stale.
    The admin command line (tokens, vehicles) does not take it.
    """

    def __init__(self, data_dir: str | Path) -> None:
        import fcntl

        self.path = Path(data_dir) / "service.lock"
        private_dir(self.path.parent)
        try:
            # held open for the process's life
            self._f = open(self.path, "a+", opener=_private_opener)  # noqa: SIM115
        except OSError as exc:
            raise ConfigError(path_problem(self.path, exc)) from None
        try:
            fcntl.flock(self._f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._f.close()
            raise StateError(
                f"data directory {str(self.path.parent)!r} is in use by another "
                f"service process (one process per store)"
            ) from None

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if not self._f.closed:
            self._f.close()
