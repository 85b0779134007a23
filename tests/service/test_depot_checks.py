"""Depot checks through the service: ``POST /v1/vehicles/{id}/depot-checks`` judges a recorded
check against the blocks' references, raises a worn block's alarm through the vehicle's alarm
engine (journal, health answer) and records the check; ``GET`` lists the checks. A real server
on loopback; the checks are simulated (two depot checks of one bus, the left block worn to its
action limit between them), and the bus streams them through the ordinary ingest first."""

from __future__ import annotations

import functools
import sqlite3

import httpx
import numpy as np
import pytest

from articulation.batches import Batch, Block, batch_to_arrow, grid_range
from articulation.errors import DataError, StateError
from articulation.layout import default_layout
from articulation.plant import BUMPER_WEAR_LIMITS_M
from articulation.service.fleet import Fleet
from articulation.service.schemas import ARROW_MEDIA_TYPE
from articulation.service.store import SCHEMA_VERSION, Store
from articulation.simulator import manoeuvres as mv
from articulation.simulator.faults import Fault
from articulation.simulator.inputs import Profile
from articulation.simulator.parameters import BusModel
from articulation.simulator.streams import StreamOptions, simulate_streams
from tests.service.conftest import make_settings, running_server

CHECK_S = 77.0
BATCH_S = 11.0  # 7 batches a check; one more after the second check
CHECK_IDS = (
    "angle.primary",
    "steer.wheel_angle",
    "vehicle.speed",
    "acc.bumper_left.front.x",
    "acc.bumper_left.rear.x",
    "acc.bumper_right.front.x",
    "acc.bumper_right.rear.x",
)
ACTION_M = BUMPER_WEAR_LIMITS_M[1]
LEFT = "bumper_left.lost_thickness"
ARROW = {"content-type": ARROW_MEDIA_TYPE}


def _shifted(p: Profile, dt_s: float) -> Profile:
    return Profile(tuple((t0 + dt_s, t1 + dt_s, k, a, b) for t0, t1, k, a, b in p.rows))


@functools.cache
def two_checks():
    """bus-1's streams: a depot check on new blocks, the same check with the left block worn
    to its action limit (onset at the end of the first), then 11 s standing."""
    model = BusModel.for_load("empty")
    man = mv.depot_check(model)
    assert man.duration_s == CHECK_S
    end = Profile(((2 * CHECK_S, 2 * CHECK_S + BATCH_S, 0.0, 0.0, 0.0),))
    steer = man.steer.then(_shifted(man.steer, CHECK_S)).then(end)
    speed = man.speed.then(_shifted(man.speed, CHECK_S)).then(end)
    _, streams = simulate_streams(
        model,
        steer,
        speed,
        2 * CHECK_S + BATCH_S,
        np.random.default_rng(5),
        faults=[Fault("bumper_wear", "bumper_left", CHECK_S, ACTION_M)],
        integrator="split",
        options=StreamOptions(road_class="C", vehicle_seed=1),
    )
    stream = streams.cut_batches("bus-1", BATCH_S)
    checks = [
        Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, {c: b.blocks[c] for c in CHECK_IDS})
        for b in streams.cut_batches("bus-1", CHECK_S)[:2]
    ]
    return stream, checks


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """A server whose bus-1 has streamed both checks and recorded the first (reference)."""
    stream, checks = two_checks()
    with running_server(make_settings(tmp_path_factory.mktemp("depot"))) as (base, app, tok):
        with httpx.Client(base_url=base, timeout=120) as c:
            for b in stream:
                r = c.post(
                    "/v1/vehicles/bus-1/batches",
                    content=batch_to_arrow(b),
                    headers={**tok.h("ingest"), **ARROW},
                )
                assert r.status_code == 200, r.text
            yield c, app, tok, checks


def post_check(c, tok, batch, role="maintain", **params):
    return c.post(
        "/v1/vehicles/bus-1/depot-checks",
        content=batch_to_arrow(batch),
        headers={**tok.h(role), **ARROW},
        params=params,
    )


def test_a_worn_block_is_recorded_raises_its_alarm_and_shows_in_health_and_journal(served):
    c, app, tok, (first, second) = served
    r = post_check(c, tok, first)
    assert r.status_code == 201, r.text
    ref = r.json()
    assert ref["verdict"] == "reference" and ref["who"] == "alice" and ref["reason"] == ""
    assert ref["journal_entries"] == []
    assert [b["verdict"] for b in ref["blocks"]] == ["reference", "reference"]
    assert all(b["reference_check_id"] is None for b in ref["blocks"])
    assert ref["wear_limits_m"] == list(BUMPER_WEAR_LIMITS_M)
    assert {s["member"] for s in ref["stops"]} == {"bumper_left", "bumper_right"}

    r = post_check(c, tok, second)
    assert r.status_code == 201, r.text
    worn = r.json()
    assert worn["verdict"] == "action"
    left, right = worn["blocks"]
    assert (left["member"], left["verdict"], right["verdict"]) == ("bumper_left", "action", "ok")
    assert ACTION_M - 1e-3 < left["wear_m"] < ACTION_M + 0.5e-3
    assert left["reference_check_id"] == right["reference_check_id"] == ref["check_id"]
    raised = {e["alarm_id"] for e in worn["journal_entries"] if e["to_state"] == "ACTIVE_UNACKED"}
    assert raised == {f"{LEFT}.warning", f"{LEFT}.action"}

    # the journal, the alarm list and the health answer have it
    h = tok.h("read")
    journal = c.get("/v1/vehicles/bus-1/alarms/journal", params={"alarm_id": f"{LEFT}.action"})
    assert journal.status_code == 401  # no token
    journal = c.get(
        "/v1/vehicles/bus-1/alarms/journal", params={"alarm_id": f"{LEFT}.action"}, headers=h
    ).json()
    assert [e["to_state"] for e in journal["entries"]] == ["ACTIVE_UNACKED"]
    active = c.get("/v1/vehicles/bus-1/alarms", headers=h).json()["alarms"]
    assert {a["alarm_id"] for a in active} >= {f"{LEFT}.warning", f"{LEFT}.action"}
    health = c.get("/v1/vehicles/bus-1/health", headers=h).json()
    bumper = health["components"]["bumper_left"]
    assert bumper["state"] == "action" and bumper["failure_modes"][LEFT]["state"] == "action"
    ind = next(i for i in bumper["indicators"] if i["name"] == "bumper_left.lost_thickness_m")
    assert ind["value"] == pytest.approx(left["wear_m"])
    assert ind["limits"]["action"] == ACTION_M
    assert health["components"]["bumper_right"]["failure_modes"]["bumper_right.lost_thickness"][
        "state"
    ] == ("ok")

    # the list, for a reader, oldest first
    listed = c.get("/v1/vehicles/bus-1/depot-checks", headers=h).json()
    assert listed["count"] == 2
    assert [x["check_id"] for x in listed["checks"]] == [ref["check_id"], worn["check_id"]]
    assert [x["verdict"] for x in listed["checks"]] == ["reference", "action"]
    assert listed["checks"][1]["blocks"] == worn["blocks"]
    later = c.get("/v1/vehicles/bus-1/depot-checks", headers=h, params={"since_id": 2}).json()
    assert [x["check_id"] for x in later["checks"]] == [worn["check_id"]]

    # a check over the same interval again: 409, nothing changes
    again = post_check(c, tok, second)
    assert again.status_code == 409 and again.json()["error"] == "conflict", again.text
    assert c.get("/v1/vehicles/bus-1/depot-checks", headers=h).json()["count"] == 2


def test_only_a_maintainer_records_a_check(served):
    c, app, tok, (first, _) = served
    for role in ("read", "ingest"):
        r = post_check(c, tok, first, role=role)
        assert r.status_code == 403 and r.json()["error"] == "forbidden", r.text
    assert post_check(c, tok, first, role="read").status_code == 403
    r = c.post("/v1/vehicles/bus-1/depot-checks", content=batch_to_arrow(first), headers=ARROW)
    assert r.status_code == 401


def test_bad_requests_are_refused_as_the_other_routes_refuse_them(served):
    c, app, tok, (first, _) = served
    other = Batch("bus-2", 0, first.t_start_s, first.t_end_s, first.blocks)
    r = post_check(c, tok, other)
    assert r.status_code == 422 and "differs from the vehicle" in r.json()["detail"]
    r = c.post(
        "/v1/vehicles/bus-9/depot-checks",
        content=batch_to_arrow(first),
        headers={**tok.h("maintain"), **ARROW},
    )
    assert r.status_code == 404
    assert c.get("/v1/vehicles/bus-9/depot-checks", headers=tok.h("read")).status_code == 404
    r = post_check(c, tok, first, new_reference="bearing")
    assert r.status_code == 422
    r = c.post(
        "/v1/vehicles/bus-1/depot-checks",
        content=b"not a batch",
        headers={**tok.h("maintain"), **ARROW},
    )
    assert r.status_code in (400, 422), r.text


def test_a_check_that_is_not_valid_is_recorded_with_its_reason(served):
    c, app, tok, (first, _) = served
    # the speed alone, over [0, 76) s (JSON this time): no angle, no lock
    t_end = first.t_end_s - 1.0
    k0, k1 = grid_range(first.t_start_s, t_end, default_layout().channel("vehicle.speed").rate_hz)
    speed = first.blocks["vehicle.speed"]
    b = Batch(
        "bus-1", 0, first.t_start_s, t_end, {"vehicle.speed": Block(speed.values[:k1], None, k0)}
    )
    r = c.post(
        "/v1/vehicles/bus-1/depot-checks",
        json=b.to_dict(),
        headers=tok.h("maintain"),
        params={"new_reference": ["bumper_left"]},
    )
    assert r.status_code == 201, r.text
    doc = r.json()
    assert doc["verdict"] == "invalid" and "no articulation angle samples" in doc["reason"]
    assert doc["blocks"] == [] and doc["journal_entries"] == []


def test_a_failed_commit_leaves_the_vehicle_as_it_was(store_target, monkeypatch):
    _, (first, _) = two_checks()
    store = Store(store_target, synchronous="OFF")
    try:
        fleet = Fleet(store, default_layout())
        fleet.register("bus-1")
        before = store.checkpoint("bus-1")

        def fail(*args, **kwargs):
            raise DataError("disk full")

        monkeypatch.setattr(store, "commit_depot_check", fail)
        with pytest.raises(DataError, match="disk full"):
            fleet.depot_check("bus-1", first, who="alice")
        assert store.depot_checks("bus-1") == []
        assert fleet.slot("bus-1").monitor.state_dict()["depot"] == {}
        assert store.checkpoint("bus-1") == before
        monkeypatch.undo()
        check_id, doc, journal = fleet.depot_check("bus-1", first, who="alice")
        assert doc["verdict"] == "reference" and journal == []
        assert [r.check_id for r in store.depot_checks("bus-1")] == [check_id]
    finally:
        store.close()


def test_a_store_of_schema_version_1_is_migrated_in_place(tmp_path):
    path = tmp_path / "old.sqlite3"
    store = Store(path, synchronous="OFF")
    store.add_vehicle("bus-1", b"ckpt", {"vehicle_id": "bus-1"}, {})
    store.close()
    con = sqlite3.connect(path)  # make it a store as version 1 wrote it
    con.execute("DROP TABLE depot_checks")
    con.execute("DROP TABLE usage_days")  # and without what version 3 added
    con.execute("ALTER TABLE vehicles DROP COLUMN alarms_json")
    con.execute("ALTER TABLE vehicles DROP COLUMN fleet_json")
    con.execute("UPDATE meta SET value='1' WHERE key='schema_version'")
    con.commit()
    con.close()
    store = Store(path, synchronous="OFF")
    try:
        assert store.vehicle("bus-1") is not None and store.checkpoint("bus-1") == b"ckpt"
        assert store.depot_checks("bus-1") == []
        assert store.depot_references("bus-1") == {}
    finally:
        store.close()
    con = sqlite3.connect(path)
    version = con.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0]
    assert int(version) == SCHEMA_VERSION == 3
    con.execute("UPDATE meta SET value='4' WHERE key='schema_version'")  # a later version
    con.commit()
    con.close()
    with pytest.raises(StateError, match="schema version 4"):  # is refused, not migrated
        Store(path, synchronous="OFF")
