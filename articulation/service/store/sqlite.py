"""The embedded backend: one SQLite file in WAL mode, one writer behind a lock, one reader per
thread.

SQLite has one writer anyway, so writes go through one connection behind a lock, each in an
explicit ``BEGIN IMMEDIATE`` transaction (:meth:`SqliteBackend.transaction`) that commits
everything or nothing; WAL lets each thread's reader connection run while a batch commits.
The file's directory is the data directory, locked by the one service process using it
(:class:`~.files.DataDirLock`).
"""

from __future__ import annotations

import os
import sqlite3
import threading
from pathlib import Path

from articulation.errors import ConfigError, StateError
from articulation.service.store.files import path_problem, private_dir
from articulation.service.store.schema import SCHEMA, SCHEMA_VERSION, pending_migrations

__all__ = ["SqliteBackend"]


class SqliteBackend:
    """The database file, opened in WAL mode with its schema created, migrated and checked.

    Parameters and errors: :class:`~articulation.service.store.Store`.
    """

    name = "sqlite"
    #: SQLite locks the whole database for a write transaction (``BEGIN IMMEDIATE``): a
    #: transaction's first read of a row already excludes every other writer.
    for_update = ""
    integrity_error: tuple[type[Exception], ...] = (sqlite3.IntegrityError,)

    def __init__(self, path: Path, synchronous: str = "FULL") -> None:
        self.path = path
        self.location = str(path)
        private_dir(self.path.parent)
        try:
            os.close(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except FileExistsError:
            pass  # an existing store keeps its mode (the command line warns if it is open)
        except OSError as exc:
            raise ConfigError(path_problem(self.path, exc)) from None
        self._synchronous = synchronous
        self._write_lock = threading.Lock()
        self._local = threading.local()
        self._readers: list[sqlite3.Connection] = []
        self._readers_lock = threading.Lock()
        self._closed = False
        try:
            self._w = self._connect()
            mode = self._w.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if mode.lower() != "wal":
                raise StateError(f"SQLite refused WAL mode for {str(self.path)!r} (got {mode!r})")
            with self._write_lock:
                self._w.executescript(SCHEMA)
                self._w.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
                self._migrate()  # a store of an earlier version
            found = self._w.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        except sqlite3.Error as exc:  # read-only file or directory, not a database, ...
            if hasattr(self, "_w"):
                self._w.close()
            raise ConfigError(path_problem(self.path, exc)) from None
        if int(found[0]) != SCHEMA_VERSION:
            self._w.close()
            raise StateError(
                f"store {str(self.path)!r} has schema version {found[0]}, this code "
                f"needs {SCHEMA_VERSION}"
            )

    def _migrate(self) -> None:
        """Each pending migration and its new version number in one transaction (the writer's
        lock is held)."""
        con = self._w
        version = int(
            con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0]
        )
        for from_version, statements in pending_migrations(version):
            con.execute("BEGIN IMMEDIATE")
            try:
                for statement in statements:
                    con.execute(statement)
                con.execute(
                    "UPDATE meta SET value=? WHERE key='schema_version'", (str(from_version + 1),)
                )
                con.execute("COMMIT")
            except BaseException:
                con.execute("ROLLBACK")
                raise

    def _connect(self) -> sqlite3.Connection:
        # isolation_level=None: autocommit; transactions are explicit (BEGIN IMMEDIATE).
        con = sqlite3.connect(
            self.path, isolation_level=None, check_same_thread=False, timeout=30.0
        )
        con.execute(f"PRAGMA synchronous={self._synchronous}")
        con.execute("PRAGMA foreign_keys=ON")
        return con

    def reader(self) -> sqlite3.Connection:
        """This thread's reader connection (autocommit: each statement sees the last commit)."""
        if self._closed:
            raise StateError("the store is closed")
        con = getattr(self._local, "con", None)
        if con is None:
            con = self._connect()
            self._local.con = con
            with self._readers_lock:
                self._readers.append(con)
        return con

    def close(self) -> None:
        """Close every connection (idempotent)."""
        if self._closed:
            return
        self._closed = True
        with self._write_lock:
            self._w.close()
        with self._readers_lock:
            for con in self._readers:
                con.close()
            self._readers.clear()

    def transaction(self):
        """``with backend.transaction() as con``: the writer in a ``BEGIN IMMEDIATE``
        transaction, committed at the end of the block or rolled back by an exception."""
        backend = self

        class _Tx:
            def __enter__(self):
                if backend._closed:
                    raise StateError("the store is closed")
                backend._write_lock.acquire()
                try:
                    backend._w.execute("BEGIN IMMEDIATE")
                except BaseException:
                    backend._write_lock.release()
                    raise
                return backend._w

            def __exit__(self, exc_type, exc, tb):
                try:
                    backend._w.execute("ROLLBACK" if exc_type else "COMMIT")
                finally:
                    backend._write_lock.release()
                return False

        return _Tx()

    def ping(self) -> bool:
        """True if the database answers a trivial query."""
        try:
            return self.reader().execute("SELECT 1").fetchone()[0] == 1
        except (sqlite3.Error, StateError):
            return False
