"""Opening a store on its backend, and what the table modules use of it: a reader connection,
transactions, and the two places where the dialects' SQL differs.

The target chooses the backend: a path is the embedded SQLite file (:mod:`.sqlite`), a
``postgresql://`` URL the shared PostgreSQL database (:mod:`.postgres`, which imports psycopg:
only then). Both give the table modules the same connection interface (``execute`` and
``executemany`` with ``?`` placeholders, returning a cursor; ``rowcount``; ``RETURNING`` for a
new row's id), the same transactions (everything or nothing) and the same crash rule. What the
modules spell per backend is ``_for_update`` (the row lock a read-then-write transaction takes
on PostgreSQL; SQLite's write transaction excludes every other writer anyway) and
``_integrity_error`` (the driver's exception for a broken constraint). Every table module of
this package builds on :class:`Connections`.
"""

from __future__ import annotations

import os
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any, Protocol

from articulation.service.store.sqlite import SqliteBackend
from articulation.service.store.url import is_postgres_url

__all__ = ["Backend", "Connections"]


class Backend(Protocol):
    """What :class:`Connections` needs of a backend."""

    name: str
    location: str
    for_update: str
    integrity_error: tuple[type[Exception], ...]

    @property
    def path(self) -> Path | None: ...

    def reader(self) -> Any: ...
    def transaction(self) -> AbstractContextManager[Any]: ...
    def close(self) -> None: ...
    def ping(self) -> bool: ...


class Connections:
    """The store's backend, opened with its schema created, migrated and checked.

    Parameters and errors: :class:`~articulation.service.store.Store`.

    Attributes
    ----------
    backend : str
        ``"sqlite"`` or ``"postgresql"``.
    location : str
        Where the store is, as it may be shown: the SQLite file's path, or the PostgreSQL URL
        without its password.
    path : Path or None
        The SQLite file (None on PostgreSQL).
    """

    def __init__(self, target: str | os.PathLike, *, synchronous: str = "FULL") -> None:
        self._backend: Backend
        if isinstance(target, str) and is_postgres_url(target):
            from articulation.service.store.postgres import PostgresBackend

            self._backend = PostgresBackend(target)
        else:
            self._backend = SqliteBackend(Path(target), synchronous)
        self.backend = self._backend.name
        self.location = self._backend.location
        self.path = self._backend.path
        self._for_update = self._backend.for_update
        self._integrity_error = self._backend.integrity_error

    def _r(self) -> Any:
        return self._backend.reader()

    def _transaction(self) -> AbstractContextManager[Any]:
        return self._backend.transaction()

    def close(self) -> None:
        """Close every connection (idempotent)."""
        self._backend.close()

    def ping(self) -> bool:
        """True if the database answers a trivial query."""
        return self._backend.ping()
