"""What only the PostgreSQL backend has to show: the same tables as SQLite's, a schema created
once by processes starting together, migrations in order and a later version refused, errors
that name the server but never the password, a connection killed mid-commit leaving nothing,
writers of one vehicle taking turns, and the one-process lock.

The tests that hold on both backends are in ``test_store.py`` and the service's suites (the
``store_backend`` fixture)."""

from __future__ import annotations

import ast
import socket
import sqlite3
import threading
from pathlib import Path

import numpy as np
import psycopg
import pytest

from articulation.errors import ConfigError, DataError, StateError
from articulation.service.store import Store, lock_store, schema
from articulation.service.store import postgres as pg_backend
from tests.service.test_store import commit, rec

pytestmark = pytest.mark.postgresql

STORE_DIR = Path(__file__).resolve().parents[2] / "articulation" / "service" / "store"


def with_password(url: str, password: str = "s3cret") -> str:
    """``url`` with a password (trust authentication takes any)."""
    return url.replace("articulation@", f"articulation:{password}@", 1)


def pg_columns(url: str) -> dict[str, list[tuple[str, str]]]:
    with psycopg.connect(url, autocommit=True) as con:
        rows = con.execute(
            "SELECT table_name, column_name, data_type FROM information_schema.columns "
            "WHERE table_schema = current_schema() ORDER BY table_name, ordinal_position"
        ).fetchall()
    out: dict[str, list[tuple[str, str]]] = {}
    for table, column, kind in rows:
        out.setdefault(table, []).append((column, kind))
    return out


def test_both_backends_have_the_same_tables_and_columns(postgres, tmp_path):
    lite = Store(tmp_path / "s.sqlite3")
    lite.close()
    con = sqlite3.connect(lite.path)
    try:
        tables = [
            r[0]
            for r in con.execute("SELECT name FROM sqlite_master WHERE type='table' ORDER BY name")
        ]
        sqlite_cols = {
            t: [r[1] for r in con.execute(f"PRAGMA table_info({t})")] for t in tables
        }  # fmt: skip
    finally:
        con.close()
    url = postgres.new_store_url()
    Store(url).close()
    pg = pg_columns(url)
    # SQLite's implicit rowid is an identity column of that name, after the shared ones
    assert pg["indicator_samples"][-1] == ("rowid", "bigint")
    pg["indicator_samples"].pop()
    assert {t: [c for c, _ in cols] for t, cols in pg.items()} == sqlite_cols
    kinds = {k for cols in pg.values() for _, k in cols}
    # no 4-byte REAL or INTEGER: times are doubles, sequence numbers take 53 bits
    assert kinds == {"text", "bigint", "double precision", "bytea"}


def test_processes_opening_a_new_store_together_create_it_once(postgres):
    url = postgres.new_store_url()
    opened, errors = [], []

    def open_store():
        try:
            opened.append(Store(url))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=open_store) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join(30)
    for s in opened:
        s.close()
    assert errors == [] and len(opened) == 4
    with psycopg.connect(url) as con:
        assert con.execute("SELECT key, value FROM meta").fetchall() == [
            ("schema_version", str(schema.SCHEMA_VERSION))
        ]


def test_migrations_run_in_order_and_a_later_version_is_refused(postgres, monkeypatch):
    url = postgres.new_store_url()
    store = Store(url)
    store.add_vehicle("v1", b"c", {}, {})
    store.close()
    # the code of a next version: one migration, written once in SQLite's dialect
    nxt = schema.SCHEMA_VERSION + 1
    monkeypatch.setattr(schema, "SCHEMA_VERSION", nxt)
    monkeypatch.setattr(pg_backend, "SCHEMA_VERSION", nxt)
    monkeypatch.setitem(
        schema.MIGRATIONS, nxt - 1, ("ALTER TABLE vehicles ADD COLUMN odometer_m REAL",)
    )
    Store(url).close()
    assert ("odometer_m", "double precision") in pg_columns(url)["vehicles"]
    monkeypatch.undo()  # this code again, on the store of the next version
    with pytest.raises(StateError, match=f"has schema version {nxt}, this code needs {nxt - 1}"):
        Store(with_password(url))
    try:
        Store(with_password(url))
    except StateError as exc:
        assert "s3cret" not in str(exc) and "articulation:***@" in str(exc)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_or_wrong_server_is_a_config_error_without_the_password(postgres):
    port = _closed_port()
    url = f"postgresql://bus:s3cret@127.0.0.1:{port}/fleet"
    for opening in (Store, lambda u: lock_store(u, "unused")):
        with pytest.raises(ConfigError) as caught:
            opening(url)
        text = str(caught.value)
        assert f"host 127.0.0.1, port {port}" in text and "refused" in text.lower(), text
        assert "s3cret" not in text and "bus:***@" in text
    missing = with_password(postgres.url("no_such_db"))
    with pytest.raises(ConfigError, match='database "no_such_db" does not exist') as caught:
        Store(missing)
    assert "s3cret" not in str(caught.value)
    with pytest.raises(ConfigError, match="port must be a number"):
        Store("postgresql://bus:s3cret@127.0.0.1:none/fleet")


class _Pausing(list):
    """Indicators whose iteration, inside the commit's transaction, runs ``action`` first."""

    def __init__(self, items, action):
        super().__init__(items)
        self.action = action

    def __iter__(self):
        self.action()
        return super().__iter__()


IND = {
    "name": "m.displacement_m",
    "unit": "m",
    "t_s": np.array([1.0, 2.0]),
    "values": np.array([1e-5, 2e-5]),
    "valid": np.array([True, True]),
}


def _state(store):
    return (
        store.vehicle("v1"),
        store.checkpoint("v1"),
        store.batches("v1"),
        store.journal("v1"),
        store.indicator_names("v1"),
        store.totals(),
    )


def test_a_connection_killed_mid_commit_leaves_nothing_and_a_resend_goes_on(postgres):
    """The server ends the store's connection in the middle of a batch's transaction (its
    batch, gap and journal rows written): nothing of the batch is stored, the store opens a
    new connection, and resending the batch stores exactly what an uninterrupted run does."""
    url = postgres.new_store_url()
    store = Store(url)
    store.add_vehicle("v1", b"ckpt-0", {"t_s": None}, {"t_s": None})
    store.commit_batch(commit(0, journal=[rec(0)], indicators=[IND]))
    before = _state(store)

    def kill_the_transaction():
        with psycopg.connect(postgres.url(), autocommit=True) as con:
            (n,) = con.execute(
                "SELECT count(pg_terminate_backend(pid, 10000)) FROM pg_stat_activity "
                "WHERE state = 'idle in transaction' AND pid <> pg_backend_pid()"
            ).fetchone()
        assert n == 1

    with pytest.raises(psycopg.OperationalError):
        store.commit_batch(
            commit(
                2, gap=(1, 1), journal=[rec(1)], indicators=_Pausing([IND], kill_the_transaction)
            )
        )
    assert _state(store) == before
    store.commit_batch(commit(2, gap=(1, 1), journal=[rec(1)], indicators=[IND]))
    got = _state(store)
    store.close()

    reference = Store(postgres.new_store_url())
    reference.add_vehicle("v1", b"ckpt-0", {"t_s": None}, {"t_s": None})
    reference.commit_batch(commit(0, journal=[rec(0)], indicators=[IND]))
    reference.commit_batch(commit(2, gap=(1, 1), journal=[rec(1)], indicators=[IND]))
    expected = _state(reference)
    reference.close()
    # equal but for the times of day (registration, arrival)
    assert [b.seq for b in got[2]] == [b.seq for b in expected[2]] == [0, 2]
    assert got[1] == expected[1] and got[3:] == expected[3:]


def test_writers_of_one_vehicle_take_turns_and_others_do_not_wait(postgres):
    """Two stores on one database (two processes): while one commits a batch of v1, the
    other's commit of v1 waits for the row lock and then reads the journal the first wrote (a
    DataError, not a duplicate key); a commit of v2 does not wait."""
    url = postgres.new_store_url()
    a, b = Store(url), Store(url)
    try:
        a.add_vehicle("v1", b"c", {}, {})
        a.add_vehicle("v2", b"c", {}, {})
        inside, release = threading.Event(), threading.Event()

        def pause():
            inside.set()
            assert release.wait(30)

        outcome: dict[str, object] = {}

        def run(name, fn):
            try:
                fn()
                outcome[name] = "ok"
            except Exception as exc:  # noqa: BLE001 - compared below
                outcome[name] = exc

        def commit_a():
            a.commit_batch(commit(1, journal=[rec(0)], indicators=_Pausing([], pause)))

        first = threading.Thread(target=run, args=("a", commit_a))
        first.start()
        assert inside.wait(30)
        second = threading.Thread(
            target=run, args=("b", lambda: b.commit_batch(commit(2, journal=[rec(0)])))
        )
        second.start()
        b.commit_batch(commit(0, vehicle_id="v2"))  # another vehicle: no wait
        second.join(0.5)
        assert second.is_alive()  # waits for v1's row
        release.set()
        first.join(30)
        second.join(30)
        assert outcome["a"] == "ok"
        assert isinstance(outcome["b"], DataError) and "does not continue" in str(outcome["b"])
        assert [r["seq"] for r in b.journal("v1")] == [0] and b.vehicle("v1").last_seq == 1
        assert b.vehicle("v2").last_seq == 0
    finally:
        a.close()
        b.close()


def test_one_service_process_per_store(postgres):
    url, other = postgres.new_store_url(), postgres.new_store_url()
    first = lock_store(url, "unused")
    try:
        with pytest.raises(StateError, match="in use by another service process") as caught:
            lock_store(with_password(url), "unused")
        assert "s3cret" not in str(caught.value)
        lock_store(other, "unused").release()  # another schema is another store
    finally:
        first.release()
    lock_store(url, "unused").release()  # free once released


def test_a_text_postgresql_cannot_hold_is_a_data_error_and_changes_nothing(postgres):
    store = Store(postgres.new_store_url())
    try:
        store.add_vehicle("v1", b"c", {}, {})
        for seq in (0, 1):
            store.commit_batch(commit(seq))
        with pytest.raises(DataError, match="U\\+0000"):
            store.resync_seq("v1", 1, who="alice", reason="re\x00start", max_seq_jump=10)
        assert store.resyncs("v1") == [] and store.vehicle("v1").last_seq == 1
    finally:
        store.close()


def test_the_table_modules_sql_has_no_percent_sign():
    """The PostgreSQL wrapper turns ``?`` into psycopg's ``%s`` and leaves the rest, so a ``%``
    in the shared SQL would be read as a placeholder: there is none."""
    found = []
    for path in sorted(STORE_DIR.glob("*.py")):
        if path.name in ("postgres.py", "url.py"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                if "%" in node.value and any(
                    w in node.value for w in ("SELECT", "INSERT", "UPDATE")
                ):
                    found.append((path.name, node.value))
    assert found == []
