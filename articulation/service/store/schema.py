"""The store's schema: its tables, the schema version and how JSON documents are stored.

One SQL script creates every table of a new store (and is a no-op on an existing one); the
``meta`` table records :data:`SCHEMA_VERSION`, which :class:`~.connection.Connections` checks
when it opens a store: a store written by other code is refused, never migrated in place.
"""

from __future__ import annotations

import json

from articulation.jsondata import json_ready

__all__ = ["SCHEMA", "SCHEMA_VERSION", "stored_json"]

SCHEMA_VERSION = 1

SCHEMA = """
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
    angle_json          TEXT NOT NULL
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
CREATE TRIGGER IF NOT EXISTS journal_no_update BEFORE UPDATE ON journal
BEGIN SELECT RAISE(ABORT, 'the alarm journal is append-only'); END;
CREATE TRIGGER IF NOT EXISTS journal_no_delete BEFORE DELETE ON journal
BEGIN SELECT RAISE(ABORT, 'the alarm journal is append-only'); END;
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


def stored_json(obj) -> str:
    """The compact JSON text a document is stored as (health, angle, journal records)."""
    # a stored NaN is an unknown value (a limit not yet known, an open until_s): null
    return json.dumps(json_ready(obj, nonfinite="null"), allow_nan=False, separators=(",", ":"))
