"""The store's schema: its tables, the schema version, the migrations from earlier versions,
the PostgreSQL form of the same statements, and how JSON documents are stored.

The tables are written once, in SQLite's dialect; :func:`pg_statement` gives each statement's
PostgreSQL form (``DOUBLE PRECISION`` for ``REAL``, which is 4 bytes there; ``BIGINT`` for
``INTEGER``, since a sequence number takes 53 bits; ``BYTEA`` for ``BLOB``; an identity column
for SQLite's ``INTEGER PRIMARY KEY``), so that a table or a migration is never written twice.
What the dialects cannot share is here beside it: the append-only triggers of the journal, and
the insertion order of ``indicator_samples`` (SQLite's implicit ``rowid``, an identity column of
that name on PostgreSQL, so one query serves both).

The ``meta`` table records :data:`SCHEMA_VERSION`, which the backends check when they open a
store. A store of an earlier version is migrated in place by :data:`MIGRATIONS`, one version
per transaction (:func:`pending_migrations`): version 1 -> 2 adds the ``depot_checks`` table,
2 -> 3 the vehicles' alarm summary and fleet entry and the ``usage_days`` table (the depot web
app's fleet page) and the notification outbox. A PostgreSQL store starts at version 3 (the first
with a PostgreSQL backend); later migrations serve both, through :func:`pg_statement`. A store
of a later version (other code) is refused.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator

from articulation.jsondata import json_ready

__all__ = [
    "MIGRATIONS",
    "PG_FIRST_VERSION",
    "PG_SCHEMA",
    "SCHEMA",
    "SCHEMA_VERSION",
    "pending_migrations",
    "pg_statement",
    "stored_json",
]

SCHEMA_VERSION = 3

# version 2: the recorded depot checks (the check's analysis as a JSON document; one check per
# vehicle-clock interval)
_DEPOT_CHECKS = """
CREATE TABLE IF NOT EXISTS depot_checks (
    check_id            INTEGER PRIMARY KEY,
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    recorded_unix_s     REAL NOT NULL,
    who                 TEXT NOT NULL,
    t_start_s           REAL NOT NULL,
    t_end_s             REAL NOT NULL,
    verdict             TEXT NOT NULL,
    document            TEXT NOT NULL,
    UNIQUE (vehicle_id, t_start_s, t_end_s)
)"""

_TABLES = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS vehicles (
    vehicle_id          TEXT PRIMARY KEY,
    created_unix_s      REAL NOT NULL,
    last_seq            INTEGER,
    first_t_start_s     REAL,
    last_t_end_s        REAL,
    n_batches           INTEGER NOT NULL DEFAULT 0,
    n_samples           INTEGER NOT NULL DEFAULT 0,
    n_samples_processed INTEGER NOT NULL DEFAULT 0,
    n_gaps              INTEGER NOT NULL DEFAULT 0,
    n_missing_batches   INTEGER NOT NULL DEFAULT 0,
    journal_len         INTEGER NOT NULL DEFAULT 0,
    last_snapshot_t_s   REAL,
    checkpoint          BLOB NOT NULL,
    health_json         TEXT NOT NULL,
    angle_json          TEXT NOT NULL,
    alarms_json         TEXT,
    fleet_json          TEXT
);
CREATE TABLE IF NOT EXISTS batches (
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    seq                 INTEGER NOT NULL,
    t_start_s           REAL NOT NULL,
    t_end_s             REAL NOT NULL,
    samples             INTEGER NOT NULL,
    samples_processed   INTEGER NOT NULL,
    received_unix_s     REAL NOT NULL,
    PRIMARY KEY (vehicle_id, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS gaps (
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    first_seq           INTEGER NOT NULL,
    last_seq            INTEGER NOT NULL,
    after_t_end_s       REAL NOT NULL,
    before_t_start_s    REAL NOT NULL,
    recorded_unix_s     REAL NOT NULL,
    PRIMARY KEY (vehicle_id, first_seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS journal (
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    seq                 INTEGER NOT NULL,
    t_s                 REAL NOT NULL,
    alarm_id            TEXT NOT NULL,
    record              TEXT NOT NULL,
    PRIMARY KEY (vehicle_id, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS health_snapshots (
    id                  INTEGER PRIMARY KEY,
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    t_s                 REAL,
    batch_seq           INTEGER,
    health_json         TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS health_snapshots_by_time ON health_snapshots (vehicle_id, t_s);
CREATE TABLE IF NOT EXISTS indicator_series (
    series_id           INTEGER PRIMARY KEY,
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    name                TEXT NOT NULL,
    unit                TEXT NOT NULL,
    UNIQUE (vehicle_id, name)
);
CREATE TABLE IF NOT EXISTS indicator_samples (
    series_id           INTEGER NOT NULL REFERENCES indicator_series(series_id),
    t_s                 REAL NOT NULL,
    value               REAL,
    valid               INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS indicator_samples_by_time ON indicator_samples (series_id, t_s);
CREATE TABLE IF NOT EXISTS tokens (
    token_sha256        TEXT PRIMARY KEY,
    name                TEXT NOT NULL UNIQUE,
    role                TEXT NOT NULL,
    vehicles_json       TEXT NOT NULL,
    created_unix_s      REAL NOT NULL,
    revoked             INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE IF NOT EXISTS seq_resyncs (
    resync_id           INTEGER PRIMARY KEY,
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    resynced_unix_s     REAL NOT NULL,
    who                 TEXT NOT NULL,
    reason              TEXT NOT NULL,
    previous_last_seq   INTEGER,
    last_seq            INTEGER,
    next_seq            INTEGER NOT NULL,
    moved_json          TEXT NOT NULL
);
"""
_TABLES += _DEPOT_CHECKS + ";\n"

# version 3: what the fleet page reads for every vehicle without loading its monitor or
# parsing its health: the alarms that are not normal (or shelved) as of the last commit, the
# vehicle's fleet-table entry computed from them and the health at that commit, and the usage
# per day of the vehicle clock (operating time and distance, for a remaining life in days and
# km)
_ALARMS_COLUMN = "ALTER TABLE vehicles ADD COLUMN alarms_json TEXT"
_FLEET_COLUMN = "ALTER TABLE vehicles ADD COLUMN fleet_json TEXT"
_USAGE_DAYS = """
CREATE TABLE IF NOT EXISTS usage_days (
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    day                 INTEGER NOT NULL,
    operating_s         REAL NOT NULL,
    distance_m          REAL NOT NULL,
    PRIMARY KEY (vehicle_id, day)
) WITHOUT ROWID"""

# and the alarm notifications (webhooks): an outbox written by the transaction of the journal
# entries it announces, so that none is lost across a crash or a restart, with each delivery
# attempt
_NOTIFICATIONS = """
CREATE TABLE IF NOT EXISTS notifications (
    notification_id     INTEGER PRIMARY KEY,
    vehicle_id          TEXT NOT NULL REFERENCES vehicles(vehicle_id),
    journal_seq         INTEGER NOT NULL,
    alarm_id            TEXT NOT NULL,
    event               TEXT NOT NULL,
    priority            INTEGER NOT NULL,
    url                 TEXT NOT NULL,
    body                TEXT NOT NULL,
    created_unix_s      REAL NOT NULL,
    status              TEXT NOT NULL DEFAULT 'pending',
    attempts            INTEGER NOT NULL DEFAULT 0,
    next_attempt_unix_s REAL NOT NULL,
    delivered_unix_s    REAL,
    last_error          TEXT
)"""
_NOTIFICATIONS_DUE = (
    "CREATE INDEX IF NOT EXISTS notifications_due ON notifications (status, next_attempt_unix_s)"
)
_NOTIFICATION_ATTEMPTS = """
CREATE TABLE IF NOT EXISTS notification_attempts (
    notification_id     INTEGER NOT NULL REFERENCES notifications(notification_id),
    attempt             INTEGER NOT NULL,
    t_unix_s            REAL NOT NULL,
    http_status         INTEGER,
    error               TEXT,
    PRIMARY KEY (notification_id, attempt)
) WITHOUT ROWID"""

_TABLES += _USAGE_DAYS + ";\n"
_TABLES += ";\n".join((_NOTIFICATIONS, _NOTIFICATIONS_DUE, _NOTIFICATION_ATTEMPTS)) + ";\n"

# The journal is append-only. SQLite: triggers aborting UPDATE and DELETE. PostgreSQL: one
# function raising for each row updated or deleted, and for TRUNCATE, which fires no row trigger.
_SQLITE_TRIGGERS = """
CREATE TRIGGER IF NOT EXISTS journal_no_update BEFORE UPDATE ON journal
BEGIN SELECT RAISE(ABORT, 'the alarm journal is append-only'); END;
CREATE TRIGGER IF NOT EXISTS journal_no_delete BEFORE DELETE ON journal
BEGIN SELECT RAISE(ABORT, 'the alarm journal is append-only'); END;
"""
_PG_TRIGGERS = (
    "CREATE OR REPLACE FUNCTION journal_append_only() RETURNS trigger LANGUAGE plpgsql AS "
    "$$ BEGIN RAISE EXCEPTION 'the alarm journal is append-only'; END $$",
    "CREATE OR REPLACE TRIGGER journal_no_update BEFORE UPDATE OR DELETE ON journal "
    "FOR EACH ROW EXECUTE FUNCTION journal_append_only()",
    "CREATE OR REPLACE TRIGGER journal_no_truncate BEFORE TRUNCATE ON journal "
    "FOR EACH STATEMENT EXECUTE FUNCTION journal_append_only()",
)
# SQLite orders the indicator samples of one instant by their implicit rowid; PostgreSQL has
# none, so its table gets an identity column of that name (after the shared columns, so that an
# INSERT of the shared columns fills it).
_PG_SAMPLE_ORDER = (
    "ALTER TABLE indicator_samples ADD COLUMN IF NOT EXISTS rowid BIGINT "
    "GENERATED ALWAYS AS IDENTITY"
)

#: The SQLite script creating every table of a new store (a no-op on an existing one).
SCHEMA = _TABLES + _SQLITE_TRIGGERS

_PG_TYPES = (
    (re.compile(r"\bINTEGER PRIMARY KEY\b"), "BIGINT GENERATED BY DEFAULT AS IDENTITY PRIMARY KEY"),
    (re.compile(r"\bINTEGER\b"), "BIGINT"),
    (re.compile(r"\bREAL\b"), "DOUBLE PRECISION"),
    (re.compile(r"\bBLOB\b"), "BYTEA"),
    (re.compile(r"\)\s*WITHOUT ROWID\s*$"), ")"),
)


def pg_statement(statement: str) -> str:
    """The PostgreSQL form of a table statement written for SQLite (CREATE TABLE, CREATE INDEX,
    ALTER TABLE ... ADD COLUMN): the column types and SQLite's rowid clauses translated."""
    out = statement.strip()
    for pattern, replacement in _PG_TYPES:
        out = pattern.sub(replacement, out)
    return out


#: The first schema version a PostgreSQL store can have: it is created at this version.
PG_FIRST_VERSION = 3
#: The statements creating every table of a new PostgreSQL store, in order.
PG_SCHEMA: tuple[str, ...] = (
    *(pg_statement(s) for s in _TABLES.split(";") if s.strip()),
    *_PG_TRIGGERS,
    _PG_SAMPLE_ORDER,
)

#: The statements that move a store from a version (the key) to the next, written for SQLite
#: (:func:`pg_statement` translates them for PostgreSQL).
MIGRATIONS: dict[int, tuple[str, ...]] = {
    1: (_DEPOT_CHECKS,),
    2: (
        _ALARMS_COLUMN,
        _FLEET_COLUMN,
        _USAGE_DAYS,
        _NOTIFICATIONS,
        _NOTIFICATIONS_DUE,
        _NOTIFICATION_ATTEMPTS,
    ),
}


def pending_migrations(version: int) -> Iterator[tuple[int, tuple[str, ...]]]:
    """``(from_version, statements)`` of each migration from ``version`` up to
    :data:`SCHEMA_VERSION`, in order. A backend runs each one's statements and the new version
    number (``from_version + 1``) in one transaction, so a crash leaves the store at one version
    or the next. Nothing for a version without a migration (a later one: other code)."""
    while version < SCHEMA_VERSION and version in MIGRATIONS:
        yield version, MIGRATIONS[version]
        version += 1


def stored_json(obj) -> str:
    """The compact JSON text a document is stored as (health, angle, journal records)."""
    # a stored NaN is an unknown value (a limit not yet known, an open until_s): null
    return json.dumps(json_ready(obj, nonfinite="null"), allow_nan=False, separators=(",", ":"))
