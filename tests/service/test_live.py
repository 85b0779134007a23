"""The same contract against a real uvicorn server on a free loopback port (HTTP and WebSocket):
ingest, queries, the acknowledgement flow, the 401/403 matrix, every bad-input class with
nothing stored, and JSON 413s."""

from __future__ import annotations

import json

import httpx
import pytest
import websockets.sync.client

from articulation.batches import batch_to_arrow
from articulation.service.auth import create_token
from articulation.service.schemas import ARROW_MEDIA_TYPE
from tests.service.conftest import fingerprint, make_settings, running_server
from tests.service.factories import make_batch
from tests.service.test_ingest import BAD_INPUTS

# a real uvicorn server on a loopback port: make test only
pytestmark = pytest.mark.slow

ARROW = {"content-type": ARROW_MEDIA_TYPE}


def test_batches_ingested_over_http_are_queried_acknowledged_and_counted(live_server):
    base, app, tok = live_server
    with httpx.Client(base_url=base, timeout=30) as c:
        for seq in range(5):  # the primary sensor drops out in seq 2: its alarm fires
            b = make_batch("bus-1", seq, dropout=("angle.primary",) if seq == 2 else ())
            r = c.post(
                "/v1/vehicles/bus-1/batches",
                content=batch_to_arrow(b),
                headers={**tok.h("ingest"), **ARROW},
            )
            assert r.status_code == 200, r.text
        assert r.json()["last_seq"] == 4
        r = c.post(
            "/v1/vehicles/bus-1/batches",
            content=json.dumps(make_batch("bus-1", 4).to_dict()),
            headers={**tok.h("ingest"), "content-type": "application/json"},
        )
        assert r.json()["status"] == "duplicate"
        v = c.get("/v1/vehicles/bus-1", headers=tok.h("read")).json()
        assert (v["n_batches"], v["n_gaps"], v["last_seq"]) == (5, 0, 4)
        h = c.get("/v1/vehicles/bus-1/health", headers=tok.h("read")).json()
        assert h == app.state.store.latest_health("bus-1") and h["t_s"] == 5.0
        alarms = c.get("/v1/vehicles/bus-1/alarms", headers=tok.h("read")).json()["alarms"]
        fault = next(a for a in alarms if a["alarm_id"] == "angle_primary.fault")
        assert fault["lifecycle"] in ("ACTIVE_UNACKED", "RETURNED_UNACKED"), fault
        r = c.post(
            "/v1/vehicles/bus-1/alarms/angle_primary.fault/acknowledge",
            json={"comment": "checked the encoder connector"},
            headers=tok.h("maintain"),
        )
        assert r.status_code == 200, r.text
        assert r.json()["entries"][0]["who"] == "alice"
        j = c.get(
            "/v1/vehicles/bus-1/alarms/journal",
            headers=tok.h("read"),
            params={"alarm_id": "angle_primary.fault"},
        ).json()["entries"]
        assert j[-1]["cause"] == "ack" and j[-1]["why"] == "checked the encoder connector"
        assert c.post(
            "/v1/vehicles/bus-1/alarms/angle_primary.fault/acknowledge",
            json={},
            headers=tok.h("maintain"),
        ).status_code in (200, 409)
        assert c.get("/healthz").json() == {"status": "ok"}
        assert c.get("/readyz").json()["status"] == "ready"
        stats = c.get("/v1/service/stats", headers=tok.h("read")).json()
        assert stats["totals"]["samples_accepted"] == stats["totals"]["samples_processed"]
        assert stats["requests"]["batches_accepted"] == 5
        assert stats["requests"]["batches_duplicate"] == 1


ROUTES = [
    # method, path, body, roles allowed
    ("GET", "/v1/vehicles", None, {"read", "maintain"}),
    ("GET", "/v1/fleet/summary", None, {"read", "maintain"}),
    ("GET", "/v1/service/stats", None, {"read", "maintain"}),
    ("PUT", "/v1/vehicles/bus-3", None, {"maintain"}),
    ("GET", "/v1/vehicles/bus-1", None, {"read", "maintain", "ingest"}),
    ("GET", "/v1/vehicles/bus-1/batches", None, {"read", "maintain", "ingest"}),
    ("GET", "/v1/vehicles/bus-1/health", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/health/history", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/angle", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/indicators", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/indicators/bearing.displacement_m", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/alarms", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/alarms/journal", None, {"read", "maintain"}),
    ("GET", "/v1/vehicles/bus-1/alarms/kpis", None, {"read", "maintain"}),
    ("POST", "/v1/vehicles/bus-1/alarms/bearing.wear.warning/acknowledge", {}, {"maintain"}),
    (
        "POST",
        "/v1/vehicles/bus-1/alarms/bearing.wear.warning/shelve",
        {"reason": "r", "duration_s": 5.0},
        {"maintain"},
    ),
    ("POST", "/v1/vehicles/bus-1/alarms/bearing.wear.warning/unshelve", {}, {"maintain"}),
    (
        "POST",
        "/v1/vehicles/bus-1/alarms/bearing.wear.stop/reset",
        {"action": "a", "work_order_id": "w"},
        {"maintain"},
    ),
    ("POST", "/v1/vehicles/bus-1/batches", "batch", {"ingest"}),
]


def test_every_route_answers_401_403_or_lets_through_by_token_and_role(live_server):
    """Missing, malformed, unknown or revoked token: 401 with WWW-Authenticate; a valid token of
    the wrong role, or an ingest token for another vehicle: 403; the right one gets through."""
    base, app, tok = live_server
    revoked = create_token(app.state.store, "maintain", "bob")
    app.state.store.revoke_token("bob")
    principals = {
        "none": ({}, None),
        "not_bearer": ({"Authorization": f"Basic {tok.read}"}, None),
        "malformed": ({"Authorization": "Bearer has spaces and ;"}, None),
        "unknown": ({"Authorization": "Bearer art_" + "A" * 43}, None),
        "revoked": ({"Authorization": f"Bearer {revoked}"}, None),
        "ingest": (tok.h("ingest"), "ingest"),
        "ingest_other": (tok.h("ingest_bus2"), "other"),
        "read": (tok.h("read"), "read"),
        "maintain": (tok.h("maintain"), "maintain"),
    }
    body_batch = batch_to_arrow(make_batch("bus-1", 0))
    n = 0
    with httpx.Client(base_url=base, timeout=30) as c:
        for method, path, body, allowed in ROUTES:
            for who, (headers, role) in principals.items():
                kw = {"headers": dict(headers)}
                if body == "batch":
                    kw["content"] = body_batch
                    kw["headers"].update(ARROW)
                elif body is not None:
                    kw["json"] = body
                r = c.request(method, path, **kw)
                n += 1
                if role is None:
                    assert r.status_code == 401, (method, path, who, r.text)
                    assert r.headers["www-authenticate"] == "Bearer"
                    assert r.json()["error"] == "unauthorized"
                elif role in allowed:
                    assert r.status_code not in (401, 403), (method, path, who, r.text)
                else:
                    assert r.status_code == 403, (method, path, who, r.text)
                    assert r.json()["error"] == "forbidden"
        for path in ("/healthz", "/readyz"):
            assert c.get(path).status_code == 200
    assert n == len(ROUTES) * len(principals)
    # Only the one authorised batch went in.
    assert app.state.store.vehicle("bus-1").n_batches == 1


@pytest.fixture(scope="module")
def primed_live(tmp_path_factory):
    """A real server whose bus-1 has accepted seqs 0 and 1 (shared: no case may change it)."""
    with running_server(make_settings(tmp_path_factory.mktemp("live"))) as (base, app, tok):
        with httpx.Client(base_url=base, timeout=30) as c:
            for seq in (0, 1):
                r = c.post(
                    "/v1/vehicles/bus-1/batches",
                    headers={**tok.h("ingest"), **ARROW},
                    content=batch_to_arrow(make_batch("bus-1", seq)),
                )
                assert r.status_code == 200
        yield base, app, tok, fingerprint(app, "bus-1")


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_over_http_stores_nothing(primed_live, case):
    base, app, tok, before = primed_live
    enc, make, status, code, fragment = BAD_INPUTS[case]
    assert fingerprint(app, "bus-1") == before
    with httpx.Client(base_url=base, timeout=30) as c:
        body = make()
        headers = dict(tok.h("ingest"))
        if enc == "json":
            content = body if isinstance(body, (bytes, str)) else json.dumps(body.to_dict())
            headers["content-type"] = "application/json"
        elif enc in ("arrow", "raw_arrow"):
            content = body if isinstance(body, bytes) else batch_to_arrow(body)
            headers.update(ARROW)
        else:
            ctype, content = body
            if ctype:
                headers["content-type"] = ctype
        r = c.post("/v1/vehicles/bus-1/batches", content=content, headers=headers)
        assert r.status_code == status, r.text
        assert r.headers["content-type"] == "application/json"
        assert r.json()["error"] == code and fragment in r.json()["detail"]
    assert fingerprint(app, "bus-1") == before


def test_oversized_bodies_over_http_get_json_413(live_server):
    base, app, tok = live_server
    limit = app.state.settings.max_body_bytes
    blob = b"0" * (limit + 1)
    with httpx.Client(base_url=base, timeout=30) as c:
        r = c.post(
            "/v1/vehicles/bus-1/batches",
            content=blob,
            headers={**tok.h("ingest"), "content-type": "application/json"},
        )
        assert r.status_code == 413 and r.json()["error"] == "too_large"

        def chunks():
            for i in range(0, len(blob), 1 << 20):
                yield blob[i : i + (1 << 20)]

        r = c.post(
            "/v1/vehicles/bus-1/batches",
            content=chunks(),
            headers={**tok.h("ingest"), "content-type": "application/json"},
        )
        assert r.status_code == 413 and r.json()["error"] == "too_large"
    assert app.state.store.totals()["batches"] == 0


def test_a_real_websocket_acks_batches_answers_garbage_and_refuses_a_read_token_with_1008(
    live_server,
):
    base, app, tok = live_server
    url = base.replace("http://", "ws://") + "/v1/vehicles/bus-1/stream"
    with websockets.sync.client.connect(
        url, additional_headers=tok.h("ingest"), max_size=2**25
    ) as ws:
        for seq in range(3):
            ws.send(batch_to_arrow(make_batch("bus-1", seq)))
            ack = json.loads(ws.recv(timeout=30))
            assert (ack["status"], ack["seq"]) == ("accepted", seq)
        ws.send(json.dumps(make_batch("bus-1", 2).to_dict()))
        assert json.loads(ws.recv(timeout=30))["status"] == "duplicate"
        ws.send(b"not arrow")
        err = json.loads(ws.recv(timeout=30))
        assert err["status"] == 422 and "malformed Arrow" in err["detail"]
    assert app.state.store.vehicle("bus-1").last_seq == 2
    # Refused after the upgrade, with 1008 and a reason the client can read (not an HTTP 403).
    with websockets.sync.client.connect(url, additional_headers=tok.h("read")) as ws:
        with pytest.raises(websockets.exceptions.ConnectionClosedError) as exc:
            ws.recv(timeout=30)
    assert exc.value.rcvd.code == 1008 and "role 'read'" in exc.value.rcvd.reason
