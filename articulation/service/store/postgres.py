"""The shared backend: a PostgreSQL database (psycopg 3), which several processes may use.

Connections: one per thread that uses the store, in autocommit mode, for reads and for
transactions alike (:meth:`PostgresBackend.transaction`: ``BEGIN`` ... ``COMMIT``, or
``ROLLBACK`` on an exception). A connection the server dropped is replaced at its next use; the
statement that found it broken fails (the service answers 500, ``/readyz`` 503 while the server
is away).

Isolation: PostgreSQL's default, READ COMMITTED, with a row lock. Every transaction that reads a
vehicle's state before it writes (a batch, a command, a depot check, a resync) starts by
``SELECT ... FROM vehicles WHERE vehicle_id=... FOR UPDATE`` (the ``for_update`` suffix the table
modules add), so two writers of one vehicle, in one process or in several, take turns, and the
second one reads what the first committed: a journal always continues the stored one, a
sequence number is accepted once. Writers of different vehicles do not wait for each other. The
crash rule is the SQLite backend's: one transaction per batch with its checkpoint, so a
connection that dies mid-transaction (its process killed, the server restarted) leaves nothing
of it.

Schema: created in the first schema of the connection's ``search_path`` (``public`` unless the
URL says ``?options=-csearch_path%3Dname``), so one database can hold several stores. Creation
and each migration run under a transaction-level advisory lock, so that processes starting
together create and migrate the store once. The SQL of the table modules is SQLite's; the
connection wrapper :class:`PgSql` turns ``?`` placeholders into psycopg's ``%s`` (and a
many-row plain INSERT into a COPY).

One service process per store: :class:`PostgresLock`, a session-level advisory lock held for
the process's life, replaces the SQLite data directory's file lock (PostgreSQL releases it when
the connection ends, a killed process included).

psycopg is imported only here, and this module only when a PostgreSQL URL is opened.
"""

from __future__ import annotations

import contextlib
import re
import threading
import zlib
from collections.abc import Iterable, Iterator, Sequence
from functools import lru_cache
from typing import Any

import psycopg

from articulation.errors import ConfigError, DataError, StateError
from articulation.service.store.schema import (
    PG_FIRST_VERSION,
    PG_SCHEMA,
    SCHEMA_VERSION,
    pending_migrations,
    pg_statement,
)
from articulation.service.store.url import check_store_url, redact, scrub

__all__ = ["LOCK_NAMESPACE", "PgSql", "PostgresBackend", "PostgresLock", "connect"]

#: First key of the store's advisory locks (``pg_advisory_lock(int, int)``): "ARTI".
LOCK_NAMESPACE = 0x41525449
#: Second key of the lock held while the tables are created or migrated.
_SCHEMA_LOCK = 0
#: How long a connection attempt may take, s, unless the URL sets ``connect_timeout``.
CONNECT_TIMEOUT_S = 10


def _reason(exc: BaseException, url: str) -> str:
    """The driver's message in one line, without the password: libpq's last ``failed:``
    clause ("Connection refused", "password authentication failed for user ...")."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    text = text.rsplit("failed: ", 1)[-1]
    return scrub(text.replace("FATAL:  ", "").strip(), url)


def connect(url: str) -> psycopg.Connection:
    """An autocommit connection to ``url``.

    Raises
    ------
    ConfigError
        The URL cannot be read, or the server cannot be reached or refuses the connection;
        the message names the URL (without its password) and libpq's reason.
    """
    check_store_url(url)
    try:
        params = psycopg.conninfo.conninfo_to_dict(url)
    except psycopg.Error as exc:
        raise ConfigError(
            f"store URL {redact(url)!r} cannot be read: {_reason(exc, url)}"
        ) from None
    extra: dict[str, Any] = {}
    if "connect_timeout" not in params:
        extra["connect_timeout"] = CONNECT_TIMEOUT_S
    if "application_name" not in params:
        extra["application_name"] = "articulation"
    try:
        return psycopg.connect(url, autocommit=True, **extra)
    except psycopg.Error as exc:
        host = params.get("host", "the local socket")
        port = params.get("port", 5432)
        raise ConfigError(
            f"cannot connect to the PostgreSQL store {redact(url)!r} (host {host}, port "
            f"{port}): {_reason(exc, url)}"
        ) from None


def _one(cur: psycopg.Cursor) -> Any:
    """The first column of a query's one row."""
    row = cur.fetchone()
    return None if row is None else row[0]


@lru_cache(maxsize=1024)
def _pg_sql(sql: str) -> str:
    # The store's SQL has no '?' but its placeholders and no '%' (psycopg's placeholder mark;
    # test_store_postgres.py reads the table modules' SQL for one).
    return sql.replace("?", "%s")


# A plain INSERT of values, without ON CONFLICT or RETURNING: what COPY does as well.
_PLAIN_INSERT = re.compile(
    r"\s*INSERT INTO (\w+)\s*(\([\w\s,]*\))?\s*VALUES\s*\(\s*\?(\s*,\s*\?)*\s*\)\s*",
    re.IGNORECASE,
)


@lru_cache(maxsize=64)
def _copy_sql(sql: str) -> str | None:
    """The ``COPY ... FROM STDIN`` doing what a plain INSERT of ``sql`` does, or None."""
    m = _PLAIN_INSERT.fullmatch(sql)
    return None if m is None else f"COPY {m.group(1)} {m.group(2) or ''} FROM STDIN"


class PgSql:
    """A psycopg connection taking the table modules' SQL (``?`` placeholders): ``execute``
    and ``executemany`` return a cursor, as sqlite3's do.

    ``executemany`` of a plain INSERT (a batch's indicator samples, some 5 000 rows for 10 s)
    runs as one ``COPY``: the same rows, constraints and triggers, in one round trip instead
    of a statement per row.
    """

    __slots__ = ("raw",)

    def __init__(self, raw: psycopg.Connection) -> None:
        self.raw = raw

    def execute(self, sql: str, params: Sequence[Any] = ()) -> psycopg.Cursor:
        try:
            return self.raw.execute(_pg_sql(sql), params)
        except psycopg.DataError as exc:
            raise _nul_error(exc) from None

    def executemany(self, sql: str, rows: Iterable[Sequence[Any]]) -> psycopg.Cursor:
        cur = self.raw.cursor()
        copy_sql = _copy_sql(sql)
        try:
            if copy_sql is None:
                cur.executemany(_pg_sql(sql), rows)
            else:
                with cur.copy(copy_sql) as copy:
                    for row in rows:
                        copy.write_row(row)
        except psycopg.DataError as exc:
            raise _nul_error(exc) from None
        return cur


def _nul_error(exc: psycopg.DataError) -> Exception:
    # PostgreSQL text cannot hold U+0000, which SQLite stores (a resync's free-text reason)
    if "NUL" in str(exc):
        return DataError(
            "a text to store holds the character U+0000 (NUL), which PostgreSQL cannot store"
        )
    return exc


class PostgresBackend:
    """A PostgreSQL database with its schema created, migrated and checked.

    Parameters and errors: :class:`~articulation.service.store.Store`.
    """

    name = "postgresql"
    for_update = " FOR UPDATE"
    integrity_error: tuple[type[Exception], ...] = (psycopg.IntegrityError,)

    def __init__(self, url: str) -> None:
        self._url = url
        self.path = None
        self.location = redact(url)
        self._local = threading.local()
        self._connections: list[psycopg.Connection] = []
        self._connections_lock = threading.Lock()
        self._closed = False
        con = self._connection()
        try:
            version = self._prepare(con)
        except psycopg.Error as exc:
            self.close()
            raise ConfigError(
                f"cannot create or migrate the store's tables in {self.location!r}: "
                f"{_reason(exc, url)}"
            ) from None
        if version != SCHEMA_VERSION:
            self.close()
            raise StateError(
                f"store {self.location!r} has schema version {version}, this code needs "
                f"{SCHEMA_VERSION}"
            )

    def _prepare(self, con: psycopg.Connection) -> int:
        """Create the tables of a new store, run the pending migrations; the version then."""

        def locked_version() -> int | None:
            # processes opening the store at once wait here for the one creating or migrating it
            con.execute("SELECT pg_advisory_xact_lock(%s, %s)", (LOCK_NAMESPACE, _SCHEMA_LOCK))
            if _one(con.execute("SELECT to_regclass('meta')")) is None:
                return None
            row = con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
            return None if row is None else int(row[0])

        with con.transaction():
            if locked_version() is None:
                for statement in PG_SCHEMA:
                    con.execute(statement)
                con.execute(
                    "INSERT INTO meta VALUES ('schema_version', %s) ON CONFLICT DO NOTHING",
                    (str(SCHEMA_VERSION),),
                )
        while True:
            with con.transaction():
                version = locked_version()
                if version is None:  # dropped since: say so rather than fail on a missing row
                    raise StateError(f"store {self.location!r} has no schema version")
                # a store older than the first PostgreSQL version cannot exist: refused below
                step = None
                if version >= PG_FIRST_VERSION:
                    step = next(iter(pending_migrations(version)), None)
                if step is None:
                    return version
                for statement in step[1]:
                    con.execute(pg_statement(statement))
                con.execute(
                    "UPDATE meta SET value=%s WHERE key='schema_version'", (str(version + 1),)
                )

    def _connection(self) -> psycopg.Connection:
        """This thread's connection, a new one if it has none or the server dropped it."""
        if self._closed:
            raise StateError("the store is closed")
        con = getattr(self._local, "con", None)
        if con is None or con.broken or con.closed:
            if con is not None:
                with contextlib.suppress(psycopg.Error):
                    con.close()
            con = connect(self._url)
            self._local.con = con
            self._local.sql = PgSql(con)
            with self._connections_lock:
                self._connections = [c for c in self._connections if not c.closed] + [con]
        return con

    def reader(self) -> PgSql:
        """This thread's connection (autocommit: each statement sees the last commit)."""
        self._connection()
        return self._local.sql

    @contextlib.contextmanager
    def transaction(self) -> Iterator[PgSql]:
        """``with backend.transaction() as con``: this thread's connection in a transaction,
        committed at the end of the block or rolled back by an exception."""
        con = self._connection()
        with con.transaction():
            yield self._local.sql

    def close(self) -> None:
        """Close every connection (idempotent)."""
        if self._closed:
            return
        self._closed = True
        with self._connections_lock:
            for con in self._connections:
                with contextlib.suppress(psycopg.Error):
                    con.close()
            self._connections.clear()

    def ping(self) -> bool:
        """True if the database answers a trivial query."""
        try:
            return _one(self.reader().execute("SELECT 1")) == 1
        except (psycopg.Error, StateError, ConfigError):
            return False


def _schema_key(schema: str) -> int:
    """The second key of a store's process lock: its schema's name as a signed 32-bit int."""
    return zlib.crc32(schema.encode()) - 2**31


class PostgresLock:
    """The one service process of a PostgreSQL store: a session-level advisory lock on the
    store's schema, held on a connection of its own for the process's life.

    Monitors live in the process's memory, so two service processes on one store would each
    advance their own copy of a vehicle's monitor: the second one is refused at start.
    PostgreSQL drops the lock when the connection ends (a killed process included), so a crash
    never leaves it stale. Workers sharing one store need a lease per vehicle instead.

    Raises
    ------
    ConfigError
        The server cannot be reached (:func:`connect`).
    StateError
        Another process holds the store.
    """

    def __init__(self, url: str) -> None:
        self._con = connect(url)
        try:
            schema = _one(self._con.execute("SELECT current_schema()")) or ""
            held = _one(
                self._con.execute(
                    "SELECT pg_try_advisory_lock(%s, %s)", (LOCK_NAMESPACE, _schema_key(schema))
                )
            )
        except BaseException:
            self._con.close()
            raise
        if not held:
            self._con.close()
            raise StateError(
                f"PostgreSQL store {redact(url)!r} (schema {schema!r}) is in use by another "
                f"service process (one process per store)"
            )

    def release(self) -> None:
        """Drop the lock (idempotent)."""
        if not self._con.closed:
            self._con.close()
