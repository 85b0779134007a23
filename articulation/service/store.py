"""The service's embedded store: SQLite (stdlib ``sqlite3``) in WAL mode, one file.

What it holds (architecture sketch, "Persistence and scale"): the registered vehicles with
their latest monitor checkpoint, health and fused angle; every accepted batch (sequence number,
interval, sample counts); the gaps in sequence numbers; the alarm journal (append-only, enforced
by triggers); periodic health snapshots; the indicator history; the API tokens (hashed).

Crash safety rests on one rule: **everything a batch produced is committed in one transaction
together with the checkpoint of the monitor that produced it** (:meth:`Store.commit_batch`).
After a crash the store therefore holds either all of a batch or none of it, and the checkpoint
always matches the accepted sequence numbers, so a client that resends from its last
acknowledged batch reproduces an uninterrupted run exactly.

Concurrency: one writer connection behind a lock (SQLite has one writer anyway) and one reader
connection per thread; WAL lets readers run while a batch commits. No FastAPI import here.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from articulation.errors import ConfigError, DataError, StateError
from articulation.jsondata import json_ready

__all__ = [
    "SCHEMA_VERSION",
    "DataDirLock",
    "BatchCommit",
    "BatchRecord",
    "GapRecord",
    "ResyncRecord",
    "IndicatorSeries",
    "Store",
    "TokenRecord",
    "VehicleRecord",
    "json_ready",
]

SCHEMA_VERSION = 1

_SCHEMA = """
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


def _problem(path: Path, exc: BaseException) -> str:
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


def _private_dir(d: Path) -> None:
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
        _private_dir(self.path.parent)
        try:
            # held open for the process's life
            self._f = open(self.path, "a+", opener=_private_opener)  # noqa: SIM115
        except OSError as exc:
            raise ConfigError(_problem(self.path, exc)) from None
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


def _dumps(obj) -> str:
    # a stored NaN is an unknown value (a limit not yet known, an open until_s): null
    return json.dumps(json_ready(obj, nonfinite="null"), allow_nan=False, separators=(",", ":"))


@dataclass(frozen=True, slots=True)
class VehicleRecord:
    """One registered vehicle as stored (times in s on the vehicle clock)."""

    vehicle_id: str
    created_unix_s: float
    last_seq: int | None
    first_t_start_s: float | None
    last_t_end_s: float | None
    n_batches: int
    n_samples: int
    n_samples_processed: int
    n_gaps: int
    n_missing_batches: int
    journal_len: int
    last_snapshot_t_s: float | None


@dataclass(frozen=True, slots=True)
class BatchRecord:
    """An accepted batch: sequence number, interval [t_start_s, t_end_s) in s, sample counts."""

    seq: int
    t_start_s: float
    t_end_s: float
    samples: int
    samples_processed: int
    received_unix_s: float


@dataclass(frozen=True, slots=True)
class GapRecord:
    """Sequence numbers ``first_seq..last_seq`` (inclusive) never received; the vehicle-clock
    interval between the batches around the gap, s."""

    first_seq: int
    last_seq: int
    after_t_end_s: float
    before_t_start_s: float
    recorded_unix_s: float


@dataclass(frozen=True, slots=True)
class ResyncRecord:
    """A maintainer's move of a vehicle's sequence numbering (:meth:`Store.resync_seq`).

    ``moved_batches`` and ``closed_gaps`` are the batch and gap records taken out of the
    numbering (as they were); ``gap`` is the gap recorded or shortened by the move, if any.
    """

    resync_id: int
    vehicle_id: str
    resynced_unix_s: float
    who: str
    reason: str
    previous_last_seq: int | None
    last_seq: int | None
    next_seq: int
    moved_batches: tuple[BatchRecord, ...]
    closed_gaps: tuple[GapRecord, ...]
    gap: GapRecord | None


@dataclass(frozen=True, slots=True)
class IndicatorSeries:
    """Samples of one indicator: ``t_s`` (n,) s, ``values`` (n,) in ``unit`` (NaN where none),
    ``valid`` (n,) bool; ``truncated`` when the query limit cut the series."""

    name: str
    unit: str
    t_s: np.ndarray
    values: np.ndarray
    valid: np.ndarray
    truncated: bool = False


@dataclass(frozen=True, slots=True)
class TokenRecord:
    """A stored API token (only its SHA-256 is kept)."""

    token_sha256: str
    name: str
    role: str
    vehicles: tuple[str, ...]
    created_unix_s: float
    revoked: bool


@dataclass(frozen=True, slots=True)
class BatchCommit:
    """Everything one processed batch writes, committed in one transaction.

    Parameters
    ----------
    vehicle_id : str
    seq : int
        The batch's sequence number.
    t_start_s, t_end_s : float
        Batch interval, s (vehicle clock).
    samples : int
        Samples in the batch as accepted.
    samples_processed : int
        Samples the monitor reports having processed (``MonitorUpdate.samples``).
    checkpoint : bytes
        Monitor checkpoint after the batch (:func:`articulation.checkpoint.dumps`).
    health : dict
        ``VehicleMonitor.health()`` after the batch.
    angle : dict
        ``VehicleMonitor.fused_angle()`` after the batch.
    journal : sequence of dict
        New alarm-journal records (``Transition.to_record()``), consecutive ``seq`` numbers.
    indicators : sequence of dict
        ``MonitorUpdate.indicators``: ``{"name", "unit", "t_s", "values", "valid"}``.
    gap : tuple of int, optional
        ``(first_seq, last_seq)`` of sequence numbers skipped before this batch.
    snapshot : bool
        Also append ``health`` to the snapshot history.
    """

    vehicle_id: str
    seq: int
    t_start_s: float
    t_end_s: float
    samples: int
    samples_processed: int
    checkpoint: bytes
    health: Mapping
    angle: Mapping
    journal: Sequence[Mapping] = ()
    indicators: Sequence[Mapping] = ()
    gap: tuple[int, int] | None = None
    snapshot: bool = False
    received_unix_s: float = field(default_factory=time.time)


_VEHICLE_COLS = (
    "vehicle_id, created_unix_s, last_seq, first_t_start_s, last_t_end_s, n_batches, "
    "n_samples, n_samples_processed, n_gaps, n_missing_batches, journal_len, "
    "last_snapshot_t_s"
)


class Store:
    """SQLite store of the service (see the module docstring).

    Parameters
    ----------
    path : path
        Database file; its directory is created if missing (mode 0700), the file too (0600;
        SQLite gives the -wal and -shm files the database file's mode).
    synchronous : str
        ``PRAGMA synchronous`` (``FULL`` or ``NORMAL`` are the sensible choices in WAL mode).

    Raises
    ------
    ConfigError
        The directory or the file cannot be created, written or opened as a database (the
        message names the path and the problem).
    """

    def __init__(self, path: str | Path, *, synchronous: str = "FULL") -> None:
        self.path = Path(path)
        _private_dir(self.path.parent)
        try:
            os.close(os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        except FileExistsError:
            pass  # an existing store keeps its mode (the command line warns if it is open)
        except OSError as exc:
            raise ConfigError(_problem(self.path, exc)) from None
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
                self._w.executescript(_SCHEMA)
                self._w.execute(
                    "INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                    (str(SCHEMA_VERSION),),
                )
            found = self._w.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()
        except sqlite3.Error as exc:  # read-only file or directory, not a database, ...
            if hasattr(self, "_w"):
                self._w.close()
            raise ConfigError(_problem(self.path, exc)) from None
        if int(found[0]) != SCHEMA_VERSION:
            raise StateError(
                f"store {str(self.path)!r} has schema version {found[0]}, this code "
                f"needs {SCHEMA_VERSION}"
            )

    # -- connections ------------------------------------------------------------------------

    def _connect(self) -> sqlite3.Connection:
        # isolation_level=None: autocommit; transactions are explicit (BEGIN IMMEDIATE).
        con = sqlite3.connect(
            self.path, isolation_level=None, check_same_thread=False, timeout=30.0
        )
        con.execute(f"PRAGMA synchronous={self._synchronous}")
        con.execute("PRAGMA foreign_keys=ON")
        return con

    def _r(self) -> sqlite3.Connection:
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

    def _transaction(self):
        store = self

        class _Tx:
            def __enter__(self):
                if store._closed:
                    raise StateError("the store is closed")
                store._write_lock.acquire()
                try:
                    store._w.execute("BEGIN IMMEDIATE")
                except BaseException:
                    store._write_lock.release()
                    raise
                return store._w

            def __exit__(self, exc_type, exc, tb):
                try:
                    store._w.execute("ROLLBACK" if exc_type else "COMMIT")
                finally:
                    store._write_lock.release()
                return False

        return _Tx()

    def ping(self) -> bool:
        """True if the database answers a trivial query."""
        try:
            return self._r().execute("SELECT 1").fetchone()[0] == 1
        except (sqlite3.Error, StateError):
            return False

    # -- vehicles ---------------------------------------------------------------------------

    def add_vehicle(
        self, vehicle_id: str, checkpoint: bytes, health: Mapping, angle: Mapping
    ) -> bool:
        """Register a vehicle with its initial monitor checkpoint; False if it already exists."""
        with self._transaction() as con:
            cur = con.execute(
                "INSERT OR IGNORE INTO vehicles (vehicle_id, created_unix_s, checkpoint, "
                "health_json, angle_json) VALUES (?, ?, ?, ?, ?)",
                (vehicle_id, time.time(), checkpoint, _dumps(health), _dumps(angle)),
            )
            return cur.rowcount == 1

    def vehicle(self, vehicle_id: str) -> VehicleRecord | None:
        """The stored record of a vehicle, or None."""
        row = (
            self._r()
            .execute(f"SELECT {_VEHICLE_COLS} FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return VehicleRecord(*row) if row else None

    def vehicles(self) -> list[VehicleRecord]:
        """Every registered vehicle, sorted by id."""
        rows = self._r().execute(f"SELECT {_VEHICLE_COLS} FROM vehicles ORDER BY vehicle_id")
        return [VehicleRecord(*r) for r in rows]

    def checkpoint(self, vehicle_id: str) -> bytes:
        """The latest committed monitor checkpoint of a vehicle."""
        row = (
            self._r()
            .execute("SELECT checkpoint FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        if row is None:
            raise DataError(f"no vehicle {vehicle_id!r} in the store")
        return bytes(row[0])

    def latest_health(self, vehicle_id: str) -> dict | None:
        """The health committed with the latest batch or command."""
        row = (
            self._r()
            .execute("SELECT health_json FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return json.loads(row[0]) if row else None

    def latest_angle(self, vehicle_id: str) -> dict | None:
        """The fused articulation angle committed with the latest batch."""
        row = (
            self._r()
            .execute("SELECT angle_json FROM vehicles WHERE vehicle_id=?", (vehicle_id,))
            .fetchone()
        )
        return json.loads(row[0]) if row else None

    def latest_health_all(self) -> dict[str, dict]:
        """Latest health of every vehicle, by id."""
        rows = self._r().execute("SELECT vehicle_id, health_json FROM vehicles")
        return {vid: json.loads(h) for vid, h in rows}

    # -- batches ----------------------------------------------------------------------------

    def accepted_batch(self, vehicle_id: str, seq: int) -> BatchRecord | None:
        """The accepted batch with this sequence number, or None."""
        row = (
            self._r()
            .execute(
                "SELECT seq, t_start_s, t_end_s, samples, samples_processed, received_unix_s "
                "FROM batches WHERE vehicle_id=? AND seq=?",
                (vehicle_id, int(seq)),
            )
            .fetchone()
        )
        return BatchRecord(*row) if row else None

    def batches(self, vehicle_id: str, from_seq: int = 0, limit: int = 1000) -> list[BatchRecord]:
        """Accepted batches with ``seq >= from_seq``, in order, at most ``limit``."""
        rows = self._r().execute(
            "SELECT seq, t_start_s, t_end_s, samples, samples_processed, received_unix_s "
            "FROM batches WHERE vehicle_id=? AND seq>=? ORDER BY seq LIMIT ?",
            (vehicle_id, int(from_seq), int(limit)),
        )
        return [BatchRecord(*r) for r in rows]

    def gaps(self, vehicle_id: str) -> list[GapRecord]:
        """Recorded gaps of a vehicle, in order."""
        rows = self._r().execute(
            "SELECT first_seq, last_seq, after_t_end_s, before_t_start_s, recorded_unix_s "
            "FROM gaps WHERE vehicle_id=? ORDER BY first_seq",
            (vehicle_id,),
        )
        return [GapRecord(*r) for r in rows]

    def resync_seq(
        self,
        vehicle_id: str,
        next_seq: int,
        *,
        who: str,
        reason: str,
        max_seq_jump: int,
        max_moved: int = 1000,
        rebase: Callable[[bytes, int | None], bytes] | None = None,
        now_unix_s: float | None = None,
    ) -> ResyncRecord:
        """Let a vehicle's numbering continue at ``next_seq``, in one transaction.

        For a sender that restarted its numbering, or whose wrongly accepted far-future
        ``seq`` left every later batch "in a recorded gap": accepted batches numbered
        ``next_seq`` or above are taken out of the numbering (their data went through the
        monitor, so the sample counters and the monitor's clock stay as they are), gaps at or
        above ``next_seq`` are closed (one straddling it is shortened), the numbers between
        the last batch kept and ``next_seq`` become a recorded gap, and ``last_seq`` becomes
        ``next_seq - 1`` (None when nothing is kept and ``next_seq`` is 0: the next batch sets
        the origin). ``rebase(checkpoint, last_seq)``, if given, returns the monitor
        checkpoint to store with it (the monitor keeps its own last sequence number). The move
        and everything it took out are recorded in ``seq_resyncs``.

        Raises
        ------
        DataError
            Unknown vehicle, or ``next_seq`` not an integer in ``[0, MAX_SEQ]``.
        StateError
            More than ``max_moved`` batches would move, or ``next_seq`` lies more than
            ``max_seq_jump`` past the last batch kept; nothing changes.
        """
        from articulation.batches import MAX_SEQ, is_seq

        if not is_seq(next_seq):
            raise DataError(f"next_seq must be an integer in [0, {MAX_SEQ}], was {next_seq!r}")
        next_seq = int(next_seq)  # a numpy integer is a sequence number too; SQLite binds int
        now = time.time() if now_unix_s is None else float(now_unix_s)
        cols = "seq, t_start_s, t_end_s, samples, samples_processed, received_unix_s"
        gap_cols = "first_seq, last_seq, after_t_end_s, before_t_start_s, recorded_unix_s"
        with self._transaction() as con:
            row = con.execute(
                "SELECT last_seq, last_t_end_s FROM vehicles WHERE vehicle_id=?", (vehicle_id,)
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {vehicle_id!r} in the store")
            previous, t_end_s = row
            n_moved = con.execute(
                "SELECT COUNT(*) FROM batches WHERE vehicle_id=? AND seq>=?", (vehicle_id, next_seq)
            ).fetchone()[0]
            if n_moved > max_moved:
                raise StateError(
                    f"vehicle {vehicle_id!r}: a resync to seq {next_seq} would "
                    f"take {n_moved} accepted batches out of the numbering, more "
                    f"than {max_moved}; choose a later next_seq"
                )
            kept = con.execute(
                f"SELECT {cols} FROM batches WHERE vehicle_id=? AND seq<? "
                f"ORDER BY seq DESC LIMIT 1",
                (vehicle_id, next_seq),
            ).fetchone()
            kept = BatchRecord(*kept) if kept else None
            if kept is not None and next_seq - kept.seq > max_seq_jump:
                raise StateError(
                    f"vehicle {vehicle_id!r}: next_seq {next_seq} lies "
                    f"{next_seq - kept.seq} past the last batch kept (seq "
                    f"{kept.seq}), more than max_seq_jump ({max_seq_jump})"
                )
            moved = [
                BatchRecord(*r)
                for r in con.execute(
                    f"SELECT {cols} FROM batches WHERE vehicle_id=? AND seq>=? ORDER BY seq",
                    (vehicle_id, next_seq),
                )
            ]
            touched = [
                GapRecord(*r)
                for r in con.execute(
                    f"SELECT {gap_cols} FROM gaps WHERE vehicle_id=? AND last_seq>=? "
                    f"ORDER BY first_seq",
                    (vehicle_id, next_seq),
                )
            ]
            con.execute("DELETE FROM batches WHERE vehicle_id=? AND seq>=?", (vehicle_id, next_seq))
            con.execute(
                "DELETE FROM gaps WHERE vehicle_id=? AND first_seq>=?", (vehicle_id, next_seq)
            )
            gap = None
            straddling = [g for g in touched if g.first_seq < next_seq]
            if straddling:
                g = straddling[0]
                con.execute(
                    "UPDATE gaps SET last_seq=? WHERE vehicle_id=? AND first_seq=?",
                    (next_seq - 1, vehicle_id, g.first_seq),
                )
                gap = GapRecord(
                    g.first_seq,
                    next_seq - 1,
                    g.after_t_end_s,
                    g.before_t_start_s,
                    g.recorded_unix_s,
                )
            elif kept is not None and next_seq > kept.seq + 1:
                # The numbers the move skips: no batch will ever carry them.
                gap = GapRecord(
                    kept.seq + 1,
                    next_seq - 1,
                    kept.t_end_s,
                    t_end_s if t_end_s is not None else kept.t_end_s,
                    now,
                )
                con.execute(
                    "INSERT INTO gaps VALUES (?, ?, ?, ?, ?, ?)",
                    (
                        vehicle_id,
                        gap.first_seq,
                        gap.last_seq,
                        gap.after_t_end_s,
                        gap.before_t_start_s,
                        gap.recorded_unix_s,
                    ),
                )
            last = next_seq - 1 if (kept is not None or next_seq > 0) else None
            n_gaps, n_missing = con.execute(
                "SELECT COUNT(*), COALESCE(SUM(last_seq - first_seq + 1), 0) FROM gaps "
                "WHERE vehicle_id=?",
                (vehicle_id,),
            ).fetchone()
            con.execute(
                "UPDATE vehicles SET last_seq=?, n_gaps=?, n_missing_batches=? WHERE vehicle_id=?",
                (last, n_gaps, n_missing, vehicle_id),
            )
            if rebase is not None:
                ckpt = con.execute(
                    "SELECT checkpoint FROM vehicles WHERE vehicle_id=?", (vehicle_id,)
                ).fetchone()[0]
                con.execute(
                    "UPDATE vehicles SET checkpoint=? WHERE vehicle_id=?",
                    (rebase(bytes(ckpt), last), vehicle_id),
                )
            moved_json = json.dumps(
                {
                    "batches": [dataclasses.asdict(b) for b in moved],
                    "gaps": [dataclasses.asdict(g) for g in touched],
                    "gap": None if gap is None else dataclasses.asdict(gap),
                },
                separators=(",", ":"),
            )
            cur = con.execute(
                "INSERT INTO seq_resyncs (vehicle_id, resynced_unix_s, who, reason, "
                "previous_last_seq, last_seq, next_seq, moved_json) VALUES (?, ?, ?, ?, ?, ?, "
                "?, ?)",
                (vehicle_id, now, who, reason, previous, last, next_seq, moved_json),
            )
            return ResyncRecord(
                cur.lastrowid,
                vehicle_id,
                now,
                who,
                reason,
                previous,
                last,
                next_seq,
                tuple(moved),
                tuple(touched),
                gap,
            )

    def resyncs(self, vehicle_id: str) -> list[ResyncRecord]:
        """Every resync of a vehicle's numbering, oldest first."""
        rows = self._r().execute(
            "SELECT resync_id, vehicle_id, resynced_unix_s, who, reason, previous_last_seq, "
            "last_seq, next_seq, moved_json FROM seq_resyncs WHERE vehicle_id=? "
            "ORDER BY resync_id",
            (vehicle_id,),
        )
        out = []
        for *head, moved_json in rows:
            moved = json.loads(moved_json)
            gap = moved["gap"]
            out.append(
                ResyncRecord(
                    *head,
                    tuple(BatchRecord(**b) for b in moved["batches"]),  # type: ignore[call-arg]
                    tuple(GapRecord(**g) for g in moved["gaps"]),
                    None if gap is None else GapRecord(**gap),
                )
            )
        return out

    def commit_batch(self, c: BatchCommit) -> None:
        """Write everything a batch produced, and its checkpoint, in one transaction.

        Raises
        ------
        DataError
            If the vehicle is unknown, the sequence number was already accepted, or the
            journal records do not continue the stored journal; nothing is written then.
        """
        with self._transaction() as con:
            row = con.execute(
                "SELECT journal_len, last_seq FROM vehicles WHERE vehicle_id=?", (c.vehicle_id,)
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {c.vehicle_id!r} in the store")
            journal_len, last_seq = row
            if last_seq is not None and c.seq <= last_seq:
                raise DataError(
                    f"vehicle {c.vehicle_id!r}: seq {c.seq} is not after the last "
                    f"accepted seq {last_seq}"
                )
            try:
                con.execute(
                    "INSERT INTO batches VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (
                        c.vehicle_id,
                        c.seq,
                        c.t_start_s,
                        c.t_end_s,
                        c.samples,
                        c.samples_processed,
                        c.received_unix_s,
                    ),
                )
            except sqlite3.IntegrityError:
                raise DataError(f"vehicle {c.vehicle_id!r}: seq {c.seq} already stored") from None
            n_missing = 0
            if c.gap is not None:
                first, last = c.gap
                n_missing = last - first + 1
                prev_end = con.execute(
                    "SELECT last_t_end_s FROM vehicles WHERE vehicle_id=?", (c.vehicle_id,)
                ).fetchone()[0]
                con.execute(
                    "INSERT INTO gaps VALUES (?, ?, ?, ?, ?, ?)",
                    (c.vehicle_id, first, last, prev_end, c.t_start_s, c.received_unix_s),
                )
            new_len = self._append_journal(con, c.vehicle_id, journal_len, c.journal)
            self._append_indicators(con, c.vehicle_id, c.indicators)
            health = _dumps(c.health)
            if c.snapshot:
                con.execute(
                    "INSERT INTO health_snapshots (vehicle_id, t_s, batch_seq, "
                    "health_json) VALUES (?, ?, ?, ?)",
                    (c.vehicle_id, c.t_end_s, c.seq, health),
                )
            con.execute(
                "UPDATE vehicles SET last_seq=?, first_t_start_s=COALESCE(first_t_start_s, ?), "
                "last_t_end_s=?, n_batches=n_batches+1, n_samples=n_samples+?, "
                "n_samples_processed=n_samples_processed+?, n_gaps=n_gaps+?, "
                "n_missing_batches=n_missing_batches+?, journal_len=?, "
                "last_snapshot_t_s=CASE WHEN ? THEN ? ELSE last_snapshot_t_s END, "
                "checkpoint=?, health_json=?, angle_json=? WHERE vehicle_id=?",
                (
                    c.seq,
                    c.t_start_s,
                    c.t_end_s,
                    c.samples,
                    c.samples_processed,
                    int(c.gap is not None),
                    n_missing,
                    new_len,
                    int(c.snapshot),
                    c.t_end_s,
                    c.checkpoint,
                    health,
                    _dumps(c.angle),
                    c.vehicle_id,
                ),
            )

    def commit_command(
        self, vehicle_id: str, journal: Sequence[Mapping], checkpoint: bytes, health: Mapping
    ) -> None:
        """Write the journal entries of an operator command and the new checkpoint atomically."""
        with self._transaction() as con:
            row = con.execute(
                "SELECT journal_len FROM vehicles WHERE vehicle_id=?", (vehicle_id,)
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {vehicle_id!r} in the store")
            new_len = self._append_journal(con, vehicle_id, row[0], journal)
            con.execute(
                "UPDATE vehicles SET journal_len=?, checkpoint=?, health_json=? WHERE vehicle_id=?",
                (new_len, checkpoint, _dumps(health), vehicle_id),
            )

    @staticmethod
    def _append_journal(con, vehicle_id: str, journal_len: int, records: Iterable[Mapping]) -> int:
        rows = []
        expected = journal_len
        for r in records:
            if int(r["seq"]) != expected:
                raise DataError(
                    f"vehicle {vehicle_id!r}: journal record seq {r['seq']} does not "
                    f"continue the stored journal (expected {expected})"
                )
            rows.append((vehicle_id, expected, float(r["t_s"]), str(r["alarm_id"]), _dumps(r)))
            expected += 1
        con.executemany("INSERT INTO journal VALUES (?, ?, ?, ?, ?)", rows)
        return expected

    def _append_indicators(self, con, vehicle_id: str, indicators: Iterable[Mapping]) -> None:
        for ind in indicators:
            t = np.asarray(ind["t_s"], dtype=float).ravel()
            if t.size == 0:
                continue
            v = np.asarray(ind["values"], dtype=float).ravel()
            ok = np.asarray(ind.get("valid", np.ones(t.size, bool)), dtype=bool).ravel()
            if not (v.size == t.size == ok.size):
                raise DataError(
                    f"indicator {ind['name']!r}: t_s, values and valid differ in "
                    f"length ({t.size}, {v.size}, {ok.size})"
                )
            con.execute(
                "INSERT OR IGNORE INTO indicator_series (vehicle_id, name, unit) VALUES (?, ?, ?)",
                (vehicle_id, str(ind["name"]), str(ind["unit"])),
            )
            sid = con.execute(
                "SELECT series_id FROM indicator_series WHERE vehicle_id=? AND name=?",
                (vehicle_id, str(ind["name"])),
            ).fetchone()[0]
            # SQLite has no NaN: a missing value is stored as NULL.
            vals = (
                np.where(np.isfinite(v), v, None).tolist()  # type: ignore[call-overload]
                if not np.all(np.isfinite(v))
                else v.tolist()
            )
            con.executemany(
                "INSERT INTO indicator_samples VALUES (?, ?, ?, ?)",
                zip([sid] * t.size, t.tolist(), vals, ok.astype(int).tolist(), strict=True),
            )

    # -- journal, indicators, snapshots -----------------------------------------------------

    def journal(
        self, vehicle_id: str, since_seq: int = 0, limit: int = 1000, alarm_id: str | None = None
    ) -> list[dict]:
        """Journal records with ``seq >= since_seq`` (optionally of one alarm), oldest first."""
        q = "SELECT record FROM journal WHERE vehicle_id=? AND seq>=?"
        args: list = [vehicle_id, int(since_seq)]
        if alarm_id is not None:
            q += " AND alarm_id=?"
            args.append(alarm_id)
        rows = self._r().execute(q + " ORDER BY seq LIMIT ?", (*args, int(limit)))
        return [json.loads(r[0]) for r in rows]

    def indicator_names(self, vehicle_id: str) -> list[tuple[str, str, int]]:
        """(name, unit, number of stored samples) of every indicator of a vehicle."""
        rows = self._r().execute(
            "SELECT s.name, s.unit, (SELECT COUNT(*) FROM indicator_samples i WHERE "
            "i.series_id=s.series_id) FROM indicator_series s WHERE vehicle_id=? ORDER BY name",
            (vehicle_id,),
        )
        return [tuple(r) for r in rows]

    def indicator_history(
        self, vehicle_id: str, name: str, t0_s: float, t1_s: float, limit: int
    ) -> IndicatorSeries | None:
        """Stored samples of one indicator with ``t0_s <= t < t1_s`` (s), oldest first."""
        con = self._r()
        row = con.execute(
            "SELECT series_id, unit FROM indicator_series WHERE vehicle_id=? AND name=?",
            (vehicle_id, name),
        ).fetchone()
        if row is None:
            return None
        sid, unit = row
        rows = con.execute(
            "SELECT t_s, value, valid FROM indicator_samples WHERE series_id=? "
            "AND t_s>=? AND t_s<? ORDER BY t_s, rowid LIMIT ?",
            (sid, float(t0_s), float(t1_s), int(limit) + 1),
        ).fetchall()
        truncated = len(rows) > limit
        rows = rows[:limit]
        t = np.array([r[0] for r in rows], dtype=float)
        v = np.array([np.nan if r[1] is None else r[1] for r in rows], dtype=float)
        ok = np.array([bool(r[2]) for r in rows], dtype=bool)
        return IndicatorSeries(name, unit, t, v, ok, truncated)

    def health_snapshots(
        self, vehicle_id: str, t0_s: float, t1_s: float, limit: int
    ) -> list[tuple[float, int, dict]]:
        """(t_s, batch_seq, health) snapshots with ``t0_s <= t_s < t1_s``, oldest first."""
        rows = self._r().execute(
            "SELECT t_s, batch_seq, health_json FROM health_snapshots WHERE vehicle_id=? AND "
            "t_s>=? AND t_s<? ORDER BY id LIMIT ?",
            (vehicle_id, float(t0_s), float(t1_s), int(limit)),
        )
        return [(t, s, json.loads(h)) for t, s, h in rows]

    def totals(self) -> dict[str, int]:
        """Fleet-wide counters: vehicles, batches, samples accepted and processed, journal."""
        row = (
            self._r()
            .execute(
                "SELECT COUNT(*), COALESCE(SUM(n_batches), 0), COALESCE(SUM(n_samples), 0), "
                "COALESCE(SUM(n_samples_processed), 0), COALESCE(SUM(n_gaps), 0), "
                "COALESCE(SUM(journal_len), 0) FROM vehicles"
            )
            .fetchone()
        )
        keys = (
            "vehicles",
            "batches",
            "samples_accepted",
            "samples_processed",
            "gaps",
            "journal_entries",
        )
        return dict(zip(keys, (int(x) for x in row), strict=True))

    # -- tokens -----------------------------------------------------------------------------

    def add_token(self, token_sha256: str, name: str, role: str, vehicles: Sequence[str]) -> None:
        """Store a token hash; DataError if the name or the hash is taken."""
        try:
            with self._transaction() as con:
                con.execute(
                    "INSERT INTO tokens VALUES (?, ?, ?, ?, ?, 0)",
                    (token_sha256, name, role, json.dumps(list(vehicles)), time.time()),
                )
        except sqlite3.IntegrityError:
            raise DataError(f"a token named {name!r} already exists") from None

    def token(self, token_sha256: str) -> TokenRecord | None:
        """The token with this hash (revoked ones included), or None."""
        row = (
            self._r()
            .execute(
                "SELECT token_sha256, name, role, vehicles_json, created_unix_s, "
                "revoked FROM tokens WHERE token_sha256=?",
                (token_sha256,),
            )
            .fetchone()
        )
        return self._token(row) if row else None

    def tokens(self) -> list[TokenRecord]:
        """Every token, by name."""
        rows = self._r().execute(
            "SELECT token_sha256, name, role, vehicles_json, "
            "created_unix_s, revoked FROM tokens ORDER BY name"
        )
        return [self._token(r) for r in rows]

    def revoke_token(self, name: str) -> bool:
        """Revoke a token by name; False if there is none of that name."""
        with self._transaction() as con:
            return con.execute("UPDATE tokens SET revoked=1 WHERE name=?", (name,)).rowcount == 1

    @staticmethod
    def _token(row) -> TokenRecord:
        h, name, role, vehicles, created, revoked = row
        return TokenRecord(h, name, role, tuple(json.loads(vehicles)), created, bool(revoked))
