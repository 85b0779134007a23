"""Ingest through the in-process client: both encodings, idempotency, gaps, every bad-input
class (with nothing stored and the vehicle's state untouched), and the WebSocket stream."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from articulation.batches import MAX_BATCH_DURATION_S, Batch, Block, batch_to_arrow
from articulation.checkpoint import dumps
from articulation.jsondata import json_ready
from articulation.service import Settings, create_app
from articulation.service.auth import create_token
from articulation.service.documents import angle_document, health_document
from articulation.service.schemas import ARROW_MEDIA_TYPE
from articulation.signal.monitor import VehicleMonitor
from tests.service.conftest import Tokens, fingerprint, make_settings
from tests.service.factories import make_batch

JSON = {"content-type": "application/json"}
ARROW = {"content-type": ARROW_MEDIA_TYPE}


def post_json(client, tokens, batch_or_body, vehicle="bus-1", role="ingest"):
    body = (
        batch_or_body
        if isinstance(batch_or_body, (bytes, str))
        else json.dumps(batch_or_body.to_dict())
    )
    return client.post(
        f"/v1/vehicles/{vehicle}/batches", content=body, headers={**tokens.h(role), **JSON}
    )


def post_arrow(client, tokens, batch_or_body, vehicle="bus-1", role="ingest"):
    body = batch_or_body if isinstance(batch_or_body, bytes) else batch_to_arrow(batch_or_body)
    return client.post(
        f"/v1/vehicles/{vehicle}/batches", content=body, headers={**tokens.h(role), **ARROW}
    )


def with_vehicle(batch: Batch, vehicle_id: str) -> Batch:
    return Batch(vehicle_id, batch.seq, batch.t_start_s, batch.t_end_s, batch.blocks)


@pytest.mark.usefixtures("store_backend")
def test_json_and_arrow_give_the_same_monitor_results(service):
    """The same stream as JSON (bus-1) and as Arrow (bus-2): identical journal and health,
    and both equal a VehicleMonitor driven directly (an independent path, no service)."""
    client, app, tok = service
    direct = VehicleMonitor("bus-1")
    for seq in range(5):  # the primary sensor drops out in seq 2: its alarm fires
        b = make_batch("bus-1", seq, dropout=("angle.primary",) if seq == 2 else ())
        assert post_json(client, tok, b).json()["status"] == "accepted"
        r = post_arrow(client, tok, with_vehicle(b, "bus-2"), "bus-2", "ingest_bus2")
        assert r.status_code == 200, r.json()
        direct.process(b)
    store = app.state.store
    j1, j2 = store.journal("bus-1", 0, 10**6), store.journal("bus-2", 0, 10**6)
    assert len(j1) > 0
    assert j1 == j2
    assert j1 == json_ready(direct.alarms.journal.to_records(), nonfinite="null")
    h1, h2 = store.latest_health("bus-1"), store.latest_health("bus-2")
    assert h1 == json_ready(health_document(direct.health()), nonfinite="null")
    assert {**h2, "vehicle_id": "bus-1"} == h1
    assert store.latest_angle("bus-1") == json_ready(
        angle_document(direct.fused_angle()), nonfinite="null"
    )
    rec = store.vehicle("bus-1")
    assert any(
        e["alarm_id"] == "angle_primary.fault" and e["to_state"] == "ACTIVE_UNACKED" for e in j1
    )
    assert (
        rec.n_samples
        == rec.n_samples_processed
        == sum(make_batch("bus-1", s).n_samples for s in range(5))
    )


@pytest.mark.usefixtures("store_backend")
def test_resent_seq_is_acknowledged_and_not_processed_twice(service):
    client, app, tok = service
    for seq in range(3):
        post_arrow(client, tok, make_batch("bus-1", seq))
    before = fingerprint(app, "bus-1")
    for enc in (post_arrow, post_json):
        r = enc(client, tok, make_batch("bus-1", 1))
        assert r.status_code == 200
        body = r.json()
        assert body["status"] == "duplicate" and body["seq"] == 1 and body["last_seq"] == 2
        assert body["samples"] == make_batch("bus-1", 1).n_samples
    assert fingerprint(app, "bus-1") == before
    # A used seq with other content is not a retry: 409, nothing changes.
    other = make_batch("bus-1", 5)
    r = post_arrow(client, tok, Batch("bus-1", 1, other.t_start_s, other.t_end_s, other.blocks))
    assert r.status_code == 409 and r.json()["error"] == "conflict"
    assert "already accepted" in r.json()["detail"]
    assert fingerprint(app, "bus-1") == before


@pytest.mark.usefixtures("store_backend")
def test_gap_is_accepted_and_recorded(service):
    client, app, tok = service
    for seq in (0, 1):
        post_arrow(client, tok, make_batch("bus-1", seq))
    r = post_arrow(client, tok, make_batch("bus-1", 5))
    body = r.json()
    assert r.status_code == 200 and body["status"] == "accepted"
    assert body["gap"] == {
        "first_seq": 2,
        "last_seq": 4,
        "after_t_end_s": 2.0,
        "before_t_start_s": 5.0,
    }
    listing = client.get("/v1/vehicles/bus-1/batches", headers=tok.h("read")).json()
    assert [b["seq"] for b in listing["batches"]] == [0, 1, 5]
    assert listing["gaps"] == [body["gap"]]
    rec = client.get("/v1/vehicles/bus-1", headers=tok.h("ingest")).json()
    assert (rec["n_gaps"], rec["n_missing_batches"], rec["last_seq"]) == (1, 3, 5)
    # A late batch from inside the gap cannot be processed any more: 409, nothing changes.
    before = fingerprint(app, "bus-1")
    r = post_arrow(client, tok, make_batch("bus-1", 3))
    assert r.status_code == 409 and "gap" in r.json()["detail"]
    assert fingerprint(app, "bus-1") == before


def test_a_refused_resync_is_a_409_and_changes_nothing(tmp_path, store_setting):
    """The store's StateError of a resync (a jump past max_seq_jump) answers 409 conflict."""
    app = create_app(make_settings(tmp_path / "d", max_seq_jump=10, store=store_setting))
    with TestClient(app) as client:
        tok = Tokens.create(app.state.store)
        for seq in (0, 1):
            assert post_arrow(client, tok, make_batch("bus-1", seq)).status_code == 200
        before = fingerprint(app, "bus-1")
        r = client.post(
            "/v1/vehicles/bus-1/resync",
            json={"next_seq": 50, "reason": "gateway restarted"},
            headers=tok.h("maintain"),
        )
        assert r.status_code == 409 and r.json()["error"] == "conflict", r.text
        assert "max_seq_jump (10)" in r.json()["detail"]
        assert fingerprint(app, "bus-1") == before
        assert app.state.store.resyncs("bus-1") == []


# -- bad input ---------------------------------------------------------------------------------


def _good(seq=2):
    return make_batch("bus-1", seq)


def _with_block(batch, cid, values, valid=None, t=None):
    blocks = dict(batch.blocks)
    blocks[cid] = Block(np.asarray(values, dtype=float), valid)
    t0, t1 = t if t is not None else (batch.t_start_s, batch.t_end_s)
    return Batch(batch.vehicle_id, batch.seq, t0, t1, blocks)


def _json_dict(**changes):
    d = _good().to_dict()
    d.update(changes)
    return json.dumps(d)


def _json_values(cid, text):
    """The good batch as JSON with one channel's value list replaced by raw JSON text."""
    d = _good().to_dict()
    d["channels"][cid]["values"] = "@@"
    return json.dumps(d).replace('"@@"', text)


def _arrow_strings():
    b = _good()
    table = pa.table(
        {
            "channel": pa.array(["angle.primary"]),
            "values": pa.array([[str(v) for v in b.blocks["angle.primary"].values]]),
        }
    )
    table = table.replace_schema_metadata(
        {"vehicle_id": "bus-1", "seq": "2", "t_start_s": "2.0", "t_end_s": "3.0"}
    )
    import io

    sink = io.BytesIO()
    with pa.ipc.new_stream(sink, table.schema) as w:
        w.write_table(table)
    return sink.getvalue()


def _short():
    b = _good()
    return _with_block(b, "angle.primary", b.blocks["angle.primary"].values[:-1])


def _nan_arrow():
    b = _good()
    v = b.blocks["pressure.left.chamber1"].values.copy()
    v[17] = np.nan
    return batch_to_arrow(_with_block(b, "pressure.left.chamber1", v))


def _inf_arrow():
    b = _good()
    v = b.blocks["imu.front.gyro_z"].values.copy()
    v[3] = -np.inf
    return batch_to_arrow(_with_block(b, "imu.front.gyro_z", v))


def _backwards_events():
    b = _good()
    return _with_block(b, "angle.alignment", [2.9, 2.5])


def _unknown_channel():
    b = _good()
    blocks = dict(b.blocks)
    blocks["acc.bearing.top.z"] = Block(np.zeros(1000))
    return Batch("bus-1", b.seq, b.t_start_s, b.t_end_s, blocks)


def _before_last():
    # seq 2 starting at 1.5 s, before the end (2.0 s) of the accepted seq 1.
    return make_batch("bus-1", 3, t0_s=-1.5)


def _bad_mask():
    b = _good()
    return _with_block(b, "angle.primary", b.blocks["angle.primary"].values, valid=np.ones(5, bool))


BAD_INPUTS = {
    # id: (encoding, body factory, status, error code, fragment of the detail)
    "malformed_json": (
        "json",
        lambda: b'{"vehicle_id": "bus-1", "seq": ',
        422,
        "validation_error",
        "Invalid JSON",
    ),
    "not_utf8": ("json", lambda: b"\xff\xfe{}", 422, "validation_error", "Invalid JSON"),
    "not_an_object": ("json", lambda: b"[1, 2, 3]", 422, "validation_error", "body"),
    "missing_field": (
        "json",
        lambda: json.dumps({k: v for k, v in _good().to_dict().items() if k != "t_end_s"}),
        422,
        "validation_error",
        "t_end_s",
    ),
    "extra_field": ("json", lambda: _json_dict(colour="red"), 422, "validation_error", "colour"),
    "negative_seq": ("json", lambda: _json_dict(seq=-1), 422, "validation_error", "seq"),
    "bool_as_number": (
        "json",
        lambda: _json_values("angle.primary", "[false]"),
        422,
        "validation_error",
        "angle.primary",
    ),
    "string_as_number": (
        "json",
        lambda: _json_values("angle.primary", '["1.5"]'),
        422,
        "validation_error",
        "angle.primary",
    ),
    "nan_json": (
        "json",
        lambda: _json_values("vehicle.speed", "[1.0, NaN]"),
        422,
        "validation_error",
        "vehicle.speed",
    ),
    "infinity_json": (
        "json",
        lambda: _json_values("vehicle.speed", "[Infinity]"),
        422,
        "validation_error",
        "vehicle.speed",
    ),
    "overflow_json": (
        "json",
        lambda: _json_values("vehicle.speed", "[1e400]"),
        422,
        "validation_error",
        "vehicle.speed",
    ),
    "nan_arrow": (
        "raw_arrow",
        _nan_arrow,
        422,
        "invalid_input",
        "'pressure.left.chamber1': value 17 is not finite",
    ),
    "inf_arrow": ("raw_arrow", _inf_arrow, 422, "invalid_input", "not finite"),
    "wrong_length": (
        "arrow",
        _short,
        422,
        "invalid_input",
        "'angle.primary': expected 100 samples",
    ),
    "unknown_channel": (
        "arrow",
        _unknown_channel,
        422,
        "invalid_input",
        "unknown channel 'acc.bearing.top.z'",
    ),
    "end_before_start": (
        "json",
        lambda: _json_dict(t_start_s=3.0, t_end_s=2.0),
        422,
        "invalid_input",
        "times run backwards",
    ),
    "start_before_last_end": ("arrow", _before_last, 422, "invalid_input", "times run backwards"),
    "event_times_backwards": ("arrow", _backwards_events, 422, "invalid_input", "increasing"),
    "mask_length": ("arrow", _bad_mask, 422, "invalid_input", "valid must be 100 booleans"),
    "too_long_a_batch": (
        "json",
        lambda: _json_dict(t_end_s=2.0 + MAX_BATCH_DURATION_S + 1, channels={}),
        422,
        "invalid_input",
        f"at most {MAX_BATCH_DURATION_S} s",
    ),
    "vehicle_mismatch": (
        "arrow",
        lambda: with_vehicle(_good(), "bus-2"),
        422,
        "invalid_input",
        "differs from the vehicle 'bus-1'",
    ),
    "malformed_arrow": (
        "raw_arrow",
        lambda: b"ARROW1 but not really",
        422,
        "invalid_input",
        "malformed Arrow",
    ),
    "arrow_strings": ("raw_arrow", _arrow_strings, 422, "invalid_input", "must hold floats"),
    "unsupported_type": (
        "raw",
        lambda: ("text/csv", b"1,2,3"),
        415,
        "unsupported_media_type",
        "text/csv",
    ),
    "no_content_type": (
        "raw",
        lambda: (None, b"{}"),
        415,
        "unsupported_media_type",
        "Content-Type",
    ),
}


@pytest.fixture(scope="module")
def primed(tmp_path_factory):
    """A service whose bus-1 has accepted seqs 0 and 1 (shared: no case may change it)."""
    app = create_app(make_settings(tmp_path_factory.mktemp("primed")))
    with TestClient(app) as client:
        tok = Tokens.create(app.state.store)
        for seq in (0, 1):
            assert post_arrow(client, tok, make_batch("bus-1", seq)).status_code == 200
        yield client, app, tok, fingerprint(app, "bus-1")


@pytest.mark.parametrize("case", sorted(BAD_INPUTS))
def test_bad_input_is_rejected_naming_the_problem_and_changes_nothing(primed, case):
    client, app, tok, before = primed
    assert fingerprint(app, "bus-1") == before
    enc, make, status, code, fragment = BAD_INPUTS[case]
    body = make()
    if enc == "json":
        r = post_json(client, tok, body)
    elif enc in ("arrow", "raw_arrow"):
        r = post_arrow(client, tok, body)
    else:
        ctype, raw = body
        headers = tok.h("ingest") | ({"content-type": ctype} if ctype else {})
        r = client.post("/v1/vehicles/bus-1/batches", content=raw, headers=headers)
    assert r.status_code == status, r.text
    err = r.json()
    assert err["error"] == code
    assert fragment in err["detail"], err["detail"]
    assert fingerprint(app, "bus-1") == before


@pytest.mark.usefixtures("store_backend")
def test_after_rejections_the_next_batch_is_taken_as_if_nothing_happened(service):
    """Rejected batches leave no trace: the stored state equals that of a service that never
    saw them."""
    client, app, tok = service
    post_arrow(client, tok, make_batch("bus-1", 0))
    for case in ("wrong_length", "nan_arrow", "unknown_channel", "event_times_backwards"):
        enc, make, status, *_ = BAD_INPUTS[case]
        body = make()
        body = (
            body
            if isinstance(body, bytes)
            else batch_to_arrow(
                Batch("bus-1", 1, body.t_start_s - 1, body.t_end_s - 1, body.blocks)
            )
        )
        assert post_arrow(client, tok, body).status_code == status
    post_arrow(client, tok, make_batch("bus-1", 1))
    clean = create_app(make_settings(app.state.settings.data_dir.parent / "clean"))
    with TestClient(clean) as c2:
        tok2 = Tokens.create(clean.state.store)
        for seq in (0, 1):
            post_arrow(c2, tok2, make_batch("bus-1", seq))
        a, b = fingerprint(app, "bus-1"), fingerprint(clean, "bus-1")
    for key in ("vehicle", "batches"):  # wall-clock stamps differ; compare the rest
        a.pop(key), b.pop(key)
    assert a == b


def test_unknown_vehicle_is_404_and_creates_nothing(service):
    client, app, tok = service
    token = create_token(app.state.store, "ingest", "ingest-bus-9", ["bus-9"])
    r = client.post(
        "/v1/vehicles/bus-9/batches",
        content=batch_to_arrow(make_batch("bus-9", 0)),
        headers={"Authorization": f"Bearer {token}", **ARROW},
    )
    assert r.status_code == 404 and r.json()["error"] == "not_found"
    assert "bus-9" in r.json()["detail"]
    assert app.state.store.vehicle("bus-9") is None
    assert app.state.store.totals()["batches"] == 0


@pytest.fixture
def small_limit_service(tmp_path):
    app = create_app(
        Settings(
            data_dir=tmp_path / "d",
            vehicles=("bus-1",),
            max_body_bytes=1_000_000,
            sqlite_synchronous="NORMAL",
        )
    )
    with TestClient(app) as client:
        store = app.state.store
        yield (
            client,
            app,
            Tokens(
                create_token(store, "ingest", "i", ["bus-1"]),
                "",
                create_token(store, "read", "r"),
                "",
            ),
        )


def test_oversized_bodies_get_a_json_413_and_change_nothing(small_limit_service):
    client, app, tok = small_limit_service
    post_arrow(client, tok, make_batch("bus-1", 0))
    before = fingerprint(app, "bus-1")
    big = json.dumps(make_batch("bus-1", 1, duration_s=2.0).to_dict()).encode()
    assert len(big) > 1_000_000
    r = client.post("/v1/vehicles/bus-1/batches", content=big, headers=tok.h("ingest") | JSON)
    assert r.status_code == 413 and r.headers["content-type"] == "application/json"
    assert r.json()["error"] == "too_large" and "1000000 bytes" in r.json()["detail"]

    def chunks():  # no Content-Length: the limit must act on the streamed body too
        for i in range(0, len(big), 65536):
            yield big[i : i + 65536]

    r = client.post("/v1/vehicles/bus-1/batches", content=chunks(), headers=tok.h("ingest") | JSON)
    assert r.status_code == 413 and r.json()["error"] == "too_large"
    assert fingerprint(app, "bus-1") == before


# -- WebSocket -----------------------------------------------------------------------------------


@pytest.mark.usefixtures("store_backend")
def test_websocket_stream_acks_each_batch_and_survives_a_bad_one(service):
    client, app, tok = service
    with client.websocket_connect("/v1/vehicles/bus-1/stream", headers=dict(tok.h("ingest"))) as ws:
        ws.send_bytes(batch_to_arrow(make_batch("bus-1", 0)))
        assert ws.receive_json()["status"] == "accepted"
        n0 = len(app.state.store.journal("bus-1", 0, 10**6))
        ws.send_text(json.dumps(make_batch("bus-1", 1).to_dict()))
        ack = ws.receive_json()
        assert ack.pop("journal_entries") == len(app.state.store.journal("bus-1", 0, 10**6)) - n0
        assert ack == ws_ack(1)
        before = fingerprint(app, "bus-1")
        ws.send_bytes(batch_to_arrow(_short()))
        err = ws.receive_json()
        assert (err["status"], err["error"]) == (422, "invalid_input")
        assert "expected 100 samples" in err["detail"]
        ws.send_text('{"seq": 2}')
        assert ws.receive_json()["error"] == "validation_error"
        assert fingerprint(app, "bus-1") == before
        ws.send_bytes(batch_to_arrow(make_batch("bus-1", 1)))
        assert ws.receive_json()["status"] == "duplicate"
        ws.send_bytes(batch_to_arrow(make_batch("bus-1", 2)))
        assert ws.receive_json()["status"] == "accepted"
    assert app.state.store.vehicle("bus-1").last_seq == 2


def ws_ack(seq):
    b = make_batch("bus-1", seq)
    return {
        "vehicle_id": "bus-1",
        "seq": seq,
        "status": "accepted",
        "samples": b.n_samples,
        "samples_processed": b.n_samples,
        "t_start_s": b.t_start_s,
        "t_end_s": b.t_end_s,
        "last_seq": seq,
        "gap": None,
    }


@pytest.mark.parametrize("who", ["none", "wrong", "read", "other_vehicle"])
def test_websocket_refuses_bad_credentials_with_1008(service, who):
    client, app, tok = service
    headers = {
        "none": {},
        "wrong": {"Authorization": "Bearer art_" + "x" * 43},
        "read": tok.h("read"),
        "other_vehicle": tok.h("ingest_bus2"),
    }[who]
    with pytest.raises(WebSocketDisconnect) as exc:
        with client.websocket_connect("/v1/vehicles/bus-1/stream", headers=dict(headers)) as ws:
            ws.receive_json()
    assert exc.value.code == 1008
    assert app.state.store.totals()["batches"] == 0


@pytest.mark.usefixtures("store_backend")
def test_checkpoint_after_each_batch_restores_the_live_monitor(service):
    """The committed checkpoint is the live monitor's state, bit for bit."""
    client, app, tok = service
    for seq in range(3):
        post_arrow(client, tok, make_batch("bus-1", seq))
        live = app.state.fleet.slot("bus-1").monitor
        assert app.state.store.checkpoint("bus-1") == dumps(live.state_dict())
