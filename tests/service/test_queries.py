"""Queries and the maintainer's alarm flow through the in-process client.

Expected values are re-derived independently: a ``VehicleMonitor`` with the same configuration
is fed the same batches directly, and the service's answers must equal what it says.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from articulation.batches import batch_to_arrow
from articulation.checkpoint import loads
from articulation.jsondata import json_ready
from articulation.service import create_app
from articulation.service.documents import angle_document, health_document
from articulation.service.schemas import ARROW_MEDIA_TYPE
from articulation.signal.monitor import VehicleMonitor
from tests.service.conftest import (
    Tokens,
    fingerprint,
    make_settings,
    quick_config,
    quick_monitor_class,
)
from tests.service.factories import make_batch

WEAR_PROFILE_T = [0.0, 30.0, 35.0, 55.0, 60.0]
WEAR_PROFILE_F = [1.0, 1.0, 3.5, 3.5, 1.0]
N_WEAR = 9  # 10-s batches: 90 s, so the latched alarms' conditions have cleared
T_END_S = 10.0 * N_WEAR


def wear(t):
    """Relative displacement amplitude: nominal, then 3.5x for 20 s, then nominal again."""
    return np.interp(t, WEAR_PROFILE_T, WEAR_PROFILE_F)


def wear_batches(n=N_WEAR):
    return [make_batch("bus-1", s, duration_s=10.0, amplitude_factor=wear) for s in range(n)]


def ingest(client, tok, batches, vehicle="bus-1", role="ingest"):
    for b in batches:
        r = client.post(
            f"/v1/vehicles/{vehicle}/batches",
            content=batch_to_arrow(b),
            headers={**tok.h(role), "content-type": ARROW_MEDIA_TYPE},
        )
        assert r.status_code == 200, r.text


def _worn(client, app, tok):
    batches = wear_batches()
    ingest(client, tok, batches)
    twin = VehicleMonitor("bus-1", config=quick_config())
    for b in batches:
        twin.process(b)
    return client, app, tok, twin


class _ServiceEngine:
    """The service's own alarm engine, for :func:`pick` (no twin needed where only the
    current statuses matter)."""

    def __init__(self, app):
        self.alarms = app.state.fleet.slot("bus-1").monitor.alarms


@pytest.fixture
def worn(quick_service):
    """90 s of the wear profile ingested for bus-1; the fourth item exposes the live alarm
    engine (read only)."""
    client, app, tok = quick_service
    ingest(client, tok, wear_batches())
    return client, app, tok, _ServiceEngine(app)


@pytest.fixture(scope="module")
def worn_ro(tmp_path_factory):
    """Like ``worn``, shared by the tests that only read (none may change it)."""
    app = create_app(
        make_settings(tmp_path_factory.mktemp("worn")), monitor_class=quick_monitor_class()
    )
    with TestClient(app) as client:
        yield _worn(client, app, Tokens.create(app.state.store))


def test_health_angle_and_fleet_views_match_the_monitor(worn_ro):
    client, app, tok, twin = worn_ro
    h = client.get("/v1/vehicles/bus-1/health", headers=tok.h("read"))
    assert h.status_code == 200
    assert h.json() == json_ready(health_document(twin.health()), nonfinite="null")
    bearing = h.json()["components"]["bearing"]
    ind = bearing["indicators"][0]
    # the wear failure mode watches the transmissibility: a ratio, no absolute cap
    assert ind["name"] == "bearing.transmissibility" and ind["unit"] == "1"
    assert ind["limits"]["warning"] < ind["limits"]["action"] < ind["limits"]["stop"]
    assert ind["limits"]["cap"] is None
    assert "angle_primary" in h.json()["components"]  # sensor health is reported too
    a = client.get("/v1/vehicles/bus-1/angle", headers=tok.h("read")).json()
    assert a == json_ready(angle_document(twin.fused_angle()), nonfinite="null")
    assert a["sigma_rad"] > 0 and "primary" in a["trusted_sources"]
    worst = max(
        ("unknown", "ok", "warning", "action", "stop").index(c.state.label)
        for c in twin.health().components.values()
    )
    fleet = client.get("/v1/vehicles", headers=tok.h("maintain")).json()
    bus1 = next(v for v in fleet["vehicles"] if v["vehicle_id"] == "bus-1")
    assert bus1["state"] == ("unknown", "ok", "warning", "action", "stop")[worst]
    assert fleet["count"] == 2
    summary = client.get("/v1/fleet/summary", headers=tok.h("read")).json()
    assert summary["vehicles"] == 2 and sum(summary["by_state"].values()) == 2
    assert (
        summary["samples_accepted"]
        == summary["samples_processed"]
        == sum(b.n_samples for b in wear_batches())
    )


@pytest.mark.usefixtures("store_backend")
def test_indicator_history_is_the_monitor_output_in_the_half_open_range(quick_service):
    client, app, tok = quick_service
    batches = wear_batches(4)
    twin = VehicleMonitor("bus-1", config=quick_config())
    expect_t, expect_v, expect_ok = [], [], []
    for b in batches:
        for ind in twin.process(b).indicators:
            if ind.name == "mount_left.displacement_m":
                expect_t += ind.t_s.tolist()
                expect_v += ind.values.tolist()
                expect_ok += ind.valid.tolist()
    ingest(client, tok, batches)
    names = client.get("/v1/vehicles/bus-1/indicators", headers=tok.h("read")).json()
    info = {i["name"]: i for i in names["indicators"]}
    assert info["mount_left.displacement_m"]["n_samples"] == len(expect_t)
    assert info["mount_left.displacement_m"]["unit"] == "m"
    t0, t1 = 10.0, 25.0
    r = client.get(
        "/v1/vehicles/bus-1/indicators/mount_left.displacement_m",
        params={"t0_s": t0, "t1_s": t1},
        headers=tok.h("read"),
    ).json()
    mask = (np.array(expect_t) >= t0) & (np.array(expect_t) < t1)
    assert r["t_s"] == np.array(expect_t)[mask].tolist()
    assert r["values"] == np.array(expect_v)[mask].tolist()
    assert r["valid"] == np.array(expect_ok)[mask].tolist()
    assert r["truncated"] is False and r["unit"] == "m"
    r = client.get(
        "/v1/vehicles/bus-1/indicators/mount_left.displacement_m",
        params={"limit": 3},
        headers=tok.h("read"),
    ).json()
    assert r["t_s"] == expect_t[:3] and r["truncated"] is True
    r = client.get("/v1/vehicles/bus-1/indicators/no.such", headers=tok.h("read"))
    assert r.status_code == 404 and "no.such" in r.json()["detail"]


def test_journal_pages_reassemble_the_whole_journal(worn_ro):
    client, app, tok, twin = worn_ro
    expected = json_ready(twin.alarms.journal.to_records(), nonfinite="null")
    assert len(expected) > 20
    got, since = [], 0
    while True:
        page = client.get(
            "/v1/vehicles/bus-1/alarms/journal",
            params={"since_seq": since, "limit": 7},
            headers=tok.h("read"),
        ).json()
        got += page["entries"]
        if page["count"] < 7:
            break
        since = page["next_seq"]
    assert got == expected
    one = client.get(
        "/v1/vehicles/bus-1/alarms/journal",
        params={"alarm_id": "bearing.wear.stop"},
        headers=tok.h("read"),
    ).json()["entries"]
    assert one == [e for e in expected if e["alarm_id"] == "bearing.wear.stop"]


def test_alarm_statuses_and_kpis_match_the_engine(worn_ro):
    client, app, tok, twin = worn_ro
    r = client.get("/v1/vehicles/bus-1/alarms", headers=tok.h("read")).json()
    active = {a for a, s in twin.alarms.statuses().items() if s.lifecycle != "NORMAL"}
    assert {a["alarm_id"] for a in r["alarms"]} == active and r["count"] == len(active)
    latched = {
        a
        for a, st in twin.alarms.statuses().items()
        if st.lifecycle in ("ACTIVE_UNACKED", "ACTIVE_ACKED") and not st.condition_active
    }
    assert latched, "the wear profile should leave latched alarms"
    assert {a["alarm_id"] for a in r["alarms"] if a["latched"]} == latched
    allr = client.get(
        "/v1/vehicles/bus-1/alarms", params={"which": "all"}, headers=tok.h("read")
    ).json()
    assert allr["count"] == len(twin.alarms.alarm_ids)
    k = client.get("/v1/vehicles/bus-1/alarms/kpis", headers=tok.h("read")).json()
    ref = twin.alarms.kpis(0.0, T_END_S)
    assert (k["t_start_s"], k["t_end_s"]) == (0.0, T_END_S)
    assert k["n_annunciated"] == ref.n_annunciated and k["n_activations"] == ref.n_activations
    assert k["rate_per_hour"] == pytest.approx(ref.rate_per_hour)
    assert k["top"] == [{"alarm_id": a, "count": n} for a, n in ref.top]
    k2 = client.get(
        "/v1/vehicles/bus-1/alarms/kpis", params={"t0_s": 50.0, "t1_s": 80.0}, headers=tok.h("read")
    ).json()
    assert k2["n_activations"] == twin.alarms.kpis(50.0, 80.0).n_activations


def post(client, tok, path, body, role="maintain"):
    return client.post(f"/v1/vehicles/bus-1/alarms/{path}", json=body, headers=tok.h(role))


def pick(twin, want, exclude=()):
    """An alarm id of the twin engine in the wanted situation (the monitor's numbers decide
    which alarms fire; the flow must not depend on them)."""
    for aid, st in twin.alarms.statuses().items():
        if aid in exclude:
            continue
        latching = twin.alarms.policy(aid).latching
        if want == "unacked" and st.lifecycle == "ACTIVE_UNACKED":
            return aid
        if (
            want == "latched"
            and latching
            and st.lifecycle in ("ACTIVE_UNACKED", "ACTIVE_ACKED")
            and not st.condition_active
        ):
            return aid
        if want == "not_latching" and not latching and aid != "angle_primary.fault":
            return aid
    raise AssertionError(f"no alarm is {want}")


@pytest.mark.usefixtures("store_backend")
def test_alarm_commands_are_journaled_refused_when_repeated_and_checkpointed(worn):
    client, app, tok, twin = worn
    t_now = T_END_S  # end of the last accepted batch: the command time on the vehicle clock
    latched, plain = pick(twin, "latched"), pick(twin, "not_latching")
    unacked = pick(twin, "unacked", exclude=(latched,))
    # acknowledge: ACTIVE_UNACKED -> ACTIVE_ACKED, journaled with the maintainer's token name
    r = post(client, tok, f"{unacked}/acknowledge", {"comment": "seen on the tablet"})
    assert r.status_code == 200, r.text
    (e,) = r.json()["entries"]
    assert (e["from_state"], e["to_state"], e["cause"]) == ("ACTIVE_UNACKED", "ACTIVE_ACKED", "ack")
    assert (e["who"], e["why"], e["t_s"]) == ("alice", "seen on the tablet", t_now)
    r = post(client, tok, f"{unacked}/acknowledge", {})
    assert r.status_code == 409 and "nothing to ack" in r.json()["detail"]
    # shelve for 30 s: until_s = now + 30 s; shelving twice is refused
    r = post(
        client,
        tok,
        f"{plain}/shelve",
        {"duration_s": 30.0, "reason": "sensor bracket being refitted"},
    )
    (e,) = r.json()["entries"]
    assert (e["aspect"], e["to_state"], e["until_s"]) == ("shelving", "SHELVED", t_now + 30.0)
    assert (
        post(
            client, tok, f"{plain}/shelve", {"until_s": t_now + 100.0, "reason": "again"}
        ).status_code
        == 409
    )
    status = {
        a["alarm_id"]: a
        for a in client.get(
            "/v1/vehicles/bus-1/alarms", params={"which": "all"}, headers=tok.h("read")
        ).json()["alarms"]
    }
    assert status[plain]["shelved"] is True and status[plain]["annunciated"] is False
    assert status[plain]["shelved_until_s"] == t_now + 30.0
    r = post(client, tok, f"{plain}/unshelve", {"reason": "done"})
    assert r.json()["entries"][0]["to_state"] == "UNSHELVED"
    assert post(client, tok, f"{plain}/unshelve", {}).status_code == 409
    # reset a latched alarm with its maintenance record
    r = post(
        client,
        tok,
        f"{latched}/reset",
        {"action": "slewing ring replaced", "work_order_id": "WO-1234"},
    )
    assert r.status_code == 200, r.text
    (e,) = r.json()["entries"]
    assert (e["to_state"], e["cause"], e["why"], e["work_order_id"]) == (
        "NORMAL",
        "reset",
        "slewing ring replaced",
        "WO-1234",
    )
    # a reset of an alarm that does not latch is refused
    r = post(client, tok, f"{plain}/reset", {"action": "x", "work_order_id": "WO-1"})
    assert r.status_code == 409 and "not latching" in r.json()["detail"]
    # the journal in the store holds every command, in order, after the monitor's entries
    j = app.state.store.journal("bus-1", 0, 10**6)
    mine = [(x["alarm_id"], x["cause"]) for x in j if x["who"] == "alice"]
    assert mine == [(unacked, "ack"), (plain, "shelve"), (plain, "unshelve"), (latched, "reset")]
    assert [x["seq"] for x in j] == list(range(len(j)))
    # the command state is in the checkpoint: a monitor restored from it agrees
    restored = app.state.fleet.monitor_class.from_state_dict(
        loads(app.state.store.checkpoint("bus-1"))
    )
    assert restored.alarms.status(latched).lifecycle == "NORMAL"
    assert restored.alarms.status(unacked).lifecycle == "ACTIVE_ACKED"


@pytest.mark.usefixtures("store_backend")
def test_refused_commands_change_nothing(worn):
    client, app, tok, twin = worn
    plain, latched = pick(twin, "not_latching"), pick(twin, "latched")
    before = fingerprint(app, "bus-1")
    cases = [
        (f"{plain}/reset", {"action": "x", "work_order_id": "W"}, 409, "maintain"),
        ("no.such.alarm/acknowledge", {}, 404, "maintain"),
        (f"{plain}/acknowledge", {}, 403, "read"),
        (f"{plain}/acknowledge", {}, 403, "ingest"),
        (f"{plain}/shelve", {"reason": "r"}, 422, "maintain"),  # neither until nor duration
        (f"{plain}/shelve", {"reason": "r", "until_s": 1.0}, 422, "maintain"),  # in the past
        (f"{plain}/shelve", {"reason": " ", "duration_s": 5}, 422, "maintain"),
        (f"{latched}/reset", {"action": "", "work_order_id": "W"}, 422, "maintain"),
        (f"{plain}/acknowledge", {"comment": 5}, 422, "maintain"),
    ]
    for path, body, status, role in cases:
        r = post(client, tok, path, body, role)
        assert r.status_code == status, (path, body, r.text)
        assert r.json()["error"] and r.json()["detail"]
    assert fingerprint(app, "bus-1") == before


@pytest.mark.usefixtures("store_backend")
def test_health_history_holds_periodic_snapshots(quick_service):
    client, app, tok = quick_service
    ingest(client, tok, [make_batch("bus-1", s, duration_s=20.0) for s in range(5)])
    snaps = client.get("/v1/vehicles/bus-1/health/history", headers=tok.h("read")).json()
    # interval 60 s: after the batches ending at 20 and 80 s (not 40, 60 or 100)
    assert [s["t_s"] for s in snaps["snapshots"]] == [20.0, 80.0]
    assert snaps["snapshots"][-1]["health"]["t_s"] == 80.0
    r = client.get(
        "/v1/vehicles/bus-1/health/history", params={"t0_s": 50, "t1_s": 80}, headers=tok.h("read")
    ).json()
    assert r["snapshots"] == []  # half-open: 80 is outside [50, 80)
    r = client.get(
        "/v1/vehicles/bus-1/health/history", params={"t0_s": 50, "t1_s": 81}, headers=tok.h("read")
    ).json()
    assert [s["batch_seq"] for s in r["snapshots"]] == [3]


@pytest.mark.parametrize(
    "path",
    [
        "/v1/vehicles/bus-7",
        "/v1/vehicles/bus-7/health",
        "/v1/vehicles/bus-7/angle",
        "/v1/vehicles/bus-7/alarms",
        "/v1/vehicles/bus-7/alarms/journal",
        "/v1/vehicles/bus-7/indicators",
    ],
)
def test_unknown_vehicle_is_404(service, path):
    client, app, tok = service
    r = client.get(path, headers=tok.h("read"))
    assert r.status_code == 404 and "bus-7" in r.json()["detail"]


def test_kpis_need_data_or_a_window(service):
    client, app, tok = service
    r = client.get("/v1/vehicles/bus-1/alarms/kpis", headers=tok.h("read"))
    assert r.status_code == 409 and "no accepted data" in r.json()["detail"]
    r = client.get(
        "/v1/vehicles/bus-1/alarms/kpis", params={"t0_s": 0, "t1_s": 600}, headers=tok.h("read")
    ).json()
    assert r["n_annunciated"] == 0 and math.isclose(r["rate_per_hour"], 0.0)
