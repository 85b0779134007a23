"""The one :class:`Store` the service uses, whatever its backend: the tables of this package
on one connection set; and :func:`lock_store`, the one-process rule of a store."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Protocol

from articulation.service.store.batches import BatchTable
from articulation.service.store.commits import CommitTable
from articulation.service.store.depot_checks import DepotCheckTable
from articulation.service.store.files import DataDirLock
from articulation.service.store.fleet_view import FleetViewTable
from articulation.service.store.history import HistoryTable
from articulation.service.store.journal import JournalTable
from articulation.service.store.notifications import NotificationTable
from articulation.service.store.resyncs import ResyncTable
from articulation.service.store.tokens import TokenTable
from articulation.service.store.url import is_postgres_url
from articulation.service.store.vehicles import VehicleTable

__all__ = ["Store", "StoreLock", "lock_store"]


class Store(
    VehicleTable,
    BatchTable,
    CommitTable,
    JournalTable,
    HistoryTable,
    TokenTable,
    ResyncTable,
    DepotCheckTable,
    FleetViewTable,
    NotificationTable,
):
    """The store of the service (see :mod:`articulation.service.store`), on SQLite or on
    PostgreSQL.

    Each base holds the methods of one concept; they share the connections of
    :class:`~articulation.service.store.connection.Connections`.

    Parameters
    ----------
    target : path or str
        The SQLite database file; its directory is created if missing (mode 0700), the file
        too (0600; SQLite gives the -wal and -shm files the database file's mode). Or a
        ``postgresql://user@host:port/database`` URL (libpq's form): the store's tables are
        created in the first schema of the connection's ``search_path`` if missing.
    synchronous : str
        SQLite's ``PRAGMA synchronous`` (``FULL`` or ``NORMAL`` are the sensible choices in WAL
        mode); PostgreSQL's durability is the server's (``synchronous_commit``).

    Raises
    ------
    ConfigError
        The directory or the file cannot be created, written or opened as a database (the
        message names the path and the problem); the PostgreSQL server cannot be reached, or
        refuses the connection or the tables (the message names the URL without its password,
        host and port, and the server's reason).
    StateError
        SQLite refuses WAL mode, or the store has another schema version (a later one: newer
        code).
    """


class StoreLock(Protocol):
    """The one service process of a store, held until :meth:`release` or the process ends."""

    def release(self) -> None: ...


def lock_store(target: str | os.PathLike, data_dir: str | os.PathLike) -> StoreLock:
    """Take the one-process rule of the store ``target`` names (as :class:`Store` takes it):
    the data directory's file lock for SQLite, an advisory lock on the server for PostgreSQL
    (:class:`~articulation.service.store.postgres.PostgresLock`).

    Raises
    ------
    StateError
        Another service process holds the store.
    ConfigError
        The data directory cannot be used, or the server cannot be reached.
    """
    if isinstance(target, str) and is_postgres_url(target):
        from articulation.service.store.postgres import PostgresLock

        return PostgresLock(target)
    return DataDirLock(Path(data_dir))
