"""The store's fleet view: the alarm summary and the usage written with each commit, and the
migration of a version-2 store."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest

from articulation.batches import Batch, Block
from articulation.layout import VEHICLE_SPEED_ID, default_layout
from articulation.service.fleet import batch_usage
from articulation.service.store import SCHEMA_VERSION, BatchCommit, BatchUsage, Store


def _commit(store, seq, t0, usage, alarms):
    store.commit_batch(
        BatchCommit(
            "bus-1",
            seq,
            t0,
            t0 + 10.0,
            10,
            10,
            b"c",
            {"vehicle_id": "bus-1"},
            {},
            (),
            (),
            None,
            False,
            1.8e9 + seq,
            alarms,
            usage,
        )
    )


def test_usage_adds_up_per_day_and_the_window_ends_at_the_last_day(store_target):
    store = Store(store_target, synchronous="OFF")
    try:
        store.add_vehicle("bus-1", b"c", {"vehicle_id": "bus-1"}, {})
        store.add_vehicle("bus-2", b"c", {"vehicle_id": "bus-2"}, {})
        day = 86_400.0
        _commit(store, 0, 0.0, BatchUsage(0, 10.0, 100.0), None)
        _commit(store, 1, 10.0, BatchUsage(0, 10.0, 50.0), [{"alarm_id": "a"}])
        _commit(store, 2, 20 * day, BatchUsage(20, 3600.0, 36_000.0), None)
        _commit(store, 3, 22 * day, BatchUsage(22, 7200.0, float("nan")), None)  # no speed
        rows = {r.vehicle_id: r for r in store.fleet_rows(documents=True, window_days=14)}
        bus1 = rows["bus-1"]
        # days 0 lie outside the 14 days ending at day 22; the NaN batch added nothing
        assert (bus1.usage_operating_s, bus1.usage_distance_m, bus1.usage_days) == (
            3600.0,
            36_000.0,
            1,
        )
        assert bus1.alarms == [{"alarm_id": "a"}]  # kept by the commits that give none
        assert bus1.last_received_unix_s == 1.8e9 + 3 and bus1.last_t_end_s == 22 * day + 10
        assert rows["bus-2"].alarms == [] and rows["bus-2"].usage_days == 0
        assert rows["bus-2"].last_received_unix_s is None
        assert store.fleet_versions() == {"bus-1": (3, 0), "bus-2": (None, 0)}
    finally:
        store.close()


def test_batch_usage_integrates_the_valid_speed():
    layout = default_layout()
    speed = np.array([10.0, 10.0, 20.0, 99.0])
    b = Batch(
        "bus-1",
        0,
        86_400.0 * 3 + 5,
        86_400.0 * 3 + 15,
        {VEHICLE_SPEED_ID: Block(speed, np.array([True, True, True, False]), 0)},
    )
    u = batch_usage(b, layout)
    assert u.day == 3 and u.operating_s == 10.0
    assert u.distance_m == pytest.approx(10.0 * 40.0 / 3)  # mean of the valid speeds x 10 s
    assert np.isnan(batch_usage(Batch("bus-1", 0, 0.0, 10.0, {}), layout).distance_m)


def test_a_version_2_store_gains_the_fleet_view(tmp_path):
    path = tmp_path / "v2.sqlite3"
    store = Store(path, synchronous="OFF")
    store.add_vehicle("bus-1", b"ckpt", {"vehicle_id": "bus-1"}, {})
    store.close()
    con = sqlite3.connect(path)  # as version 2 wrote it
    con.execute("DROP TABLE usage_days")
    con.execute("ALTER TABLE vehicles DROP COLUMN alarms_json")
    con.execute("ALTER TABLE vehicles DROP COLUMN fleet_json")
    con.execute("UPDATE meta SET value='2' WHERE key='schema_version'")
    con.commit()
    con.close()
    store = Store(path, synchronous="OFF")
    try:
        (row,) = store.fleet_rows()
        assert row.vehicle_id == "bus-1" and row.alarms is None  # unknown until a commit
        assert store.checkpoint("bus-1") == b"ckpt"
        _commit(store, 0, 0.0, BatchUsage(0, 10.0, 100.0), [])
        (row,) = store.fleet_rows(["bus-1"], documents=True)
        assert row.alarms == [] and row.usage_days == 1 and row.entry is None
    finally:
        store.close()
    con = sqlite3.connect(path)
    assert int(con.execute("SELECT value FROM meta").fetchone()[0]) == SCHEMA_VERSION == 3
    con.close()
