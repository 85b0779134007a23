"""Webhook notifications: which journal entries are events, the outbox committed with them,
signed deliveries with retries to a real local receiver, nothing lost across a restart."""

from __future__ import annotations

import hashlib
import hmac
import json
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from fastapi.testclient import TestClient

from articulation.service import create_app
from articulation.service.config import WebhookTarget
from articulation.service.notifications import (
    alarm_event,
    notification_rows,
    retry_delay_s,
    signature,
)
from tests.service.conftest import Tokens, make_settings, quick_monitor_class
from tests.service.test_queries import ingest, wear_batches

SECRET = "a-webhook-secret-of-some-length"
WAIT_S = 60.0


def _rec(alarm_id, before, after, priority=1, aspect="lifecycle", cause="condition", seq=0):
    return {
        "alarm_id": alarm_id,
        "aspect": aspect,
        "from_state": before,
        "to_state": after,
        "priority": priority,
        "cause": cause,
        "seq": seq,
        "t_s": 1.0,
        "value": 2.0,
    }


def test_which_journal_entries_are_events():
    assert alarm_event(_rec("bearing.wear.warning", "NORMAL", "ACTIVE_UNACKED")) == "annunciated"
    assert alarm_event(_rec("bearing.wear.stop", "NORMAL", "ACTIVE_UNACKED")) == "escalated"
    assert alarm_event(_rec("valve_left.stuck_open", "RETURNED_UNACKED", "ACTIVE_UNACKED")) == (
        "annunciated"
    )
    assert alarm_event(_rec("x.wear.action", "ACTIVE_UNACKED", "RETURNED_UNACKED")) == "returned"
    assert alarm_event(_rec("x", "ACTIVE_ACKED", "NORMAL")) == "returned"
    assert alarm_event(_rec("x", "ACTIVE_UNACKED", "ACTIVE_ACKED", cause="ack")) is None
    assert alarm_event(_rec("x", "RETURNED_UNACKED", "NORMAL", cause="ack")) is None
    assert alarm_event(_rec("x", "UNSHELVED", "SHELVED", aspect="shelving")) is None


def test_targets_take_their_priorities_and_events():
    records = [
        _rec("a.wear.warning", "NORMAL", "ACTIVE_UNACKED", priority=1, seq=0),
        _rec("valve_left.stuck_open", "NORMAL", "ACTIVE_UNACKED", priority=4, seq=1),
        _rec("valve_left.stuck_open", "ACTIVE_UNACKED", "RETURNED_UNACKED", priority=4, seq=2),
    ]
    everything = WebhookTarget(url="http://a/all")
    critical = WebhookTarget(url="http://b/critical", priorities=(4,), events=("annunciated",))
    rows = notification_rows("bus-1", records, [everything, critical])
    assert [(r["url"], r["journal_seq"], r["event"]) for r in rows] == [
        ("http://a/all", 0, "annunciated"),
        ("http://a/all", 1, "annunciated"),
        ("http://b/critical", 1, "annunciated"),
        ("http://a/all", 2, "returned"),
    ]
    body = json.loads(rows[1]["body"])
    assert body == {
        "event": "annunciated",
        "vehicle_id": "bus-1",
        "alarm_id": "valve_left.stuck_open",
        "priority": 4,
        "t_s": 1.0,
        "journal_seq": 1,
        "from_state": "NORMAL",
        "to_state": "ACTIVE_UNACKED",
        "value": 2.0,
    }
    assert notification_rows("bus-1", records, []) == []


def test_signature_and_backoff():
    body = b'{"a":1}'
    expected = hmac.new(SECRET.encode(), b"123.5." + body, hashlib.sha256).hexdigest()
    assert signature(SECRET, "123.5", body) == "sha256=" + expected
    assert [retry_delay_s(n) for n in (1, 2, 3, 4)] == [1.0, 2.0, 4.0, 8.0]
    assert retry_delay_s(40) == 3600.0


class Receiver:
    """A webhook receiver on a free loopback port: answers 500 to the first ``fail`` posts of
    each notification, then 200; keeps every post (headers and body)."""

    def __init__(self, fail: int = 0, port: int = 0) -> None:
        self.posts: list[tuple[dict, bytes]] = []
        self.fail = fail
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_POST(self):  # noqa: N802 - http.server's name
                body = self.rfile.read(int(self.headers["Content-Length"]))
                outer.posts.append((dict(self.headers), body))
                nid = self.headers["X-Articulation-Notification"]
                tries = sum(1 for h, _ in outer.posts if h["X-Articulation-Notification"] == nid)
                ok = tries > outer.fail
                self.send_response(200 if ok else 500)
                self.send_header("Content-Length", "0")
                self.end_headers()

            def log_message(self, *args):
                pass

        self.server = ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.port = self.server.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/hook"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


def _wait(condition, what: str):
    deadline = time.monotonic() + WAIT_S
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


def _settings(data_dir, url, store=None):
    return make_settings(
        data_dir,
        webhooks=[{"url": url, "priorities": [1, 2, 3, 4]}],
        webhook_secret=SECRET,
        store=store,
    )


def test_alarm_events_are_delivered_signed_and_retried(tmp_path):
    receiver = Receiver(fail=2)
    try:
        app = create_app(
            _settings(tmp_path / "data", receiver.url), monitor_class=quick_monitor_class()
        )
        with TestClient(app) as client:
            tok = Tokens.create(app.state.store)
            ingest(client, tok, wear_batches())
            store = app.state.store
            n_events = len(store.notifications(0, 10**6))
            assert n_events > 0
            _wait(lambda: all(n["status"] == "delivered" for n in store.notifications(0, 10**6)),
                  "every notification delivered")  # fmt: skip
            journal = store.journal("bus-1", 0, 10**6)
            # one notification per event of the journal, in the journal's order
            events = [(r["seq"], alarm_event(r)) for r in journal if alarm_event(r)]
            stored = store.notifications(0, 10**6)
            assert [(n["journal_seq"], n["event"]) for n in stored] == events
            first = stored[0]
            assert first["attempts"] == 3  # two 500s, then 200
            assert [a["http_status"] for a in first["attempt_log"]] == [500, 500, 200]
            gaps = [
                b["t_unix_s"] - a["t_unix_s"]
                for a, b in zip(first["attempt_log"], first["attempt_log"][1:], strict=False)
            ]
            assert gaps[0] >= 0.9 and gaps[1] >= 1.9  # backoff 1 s, then 2 s
            # every post is signed over its timestamp and body with the secret
            for headers, body in receiver.posts:
                ts = headers["X-Articulation-Timestamp"]
                assert headers["X-Articulation-Signature"] == signature(SECRET, ts, body)
                assert json.loads(body)["vehicle_id"] == "bus-1"
            delivered_ids = {h["X-Articulation-Notification"] for h, _ in receiver.posts}
            assert len(delivered_ids) == n_events and len(receiver.posts) == 3 * n_events
            r = client.get(
                "/v1/notifications", params={"status": "delivered"}, headers=tok.h("read")
            )
            assert r.status_code == 200 and r.json()["count"] == n_events
            assert client.get("/v1/notifications").status_code == 401
    finally:
        receiver.close()


def test_nothing_is_lost_across_a_restart(tmp_path, store_setting):
    dead = Receiver()
    url, port = dead.url, dead.port
    dead.close()  # nobody listens: every attempt is refused
    settings = _settings(tmp_path / "data", url, store_setting)
    app = create_app(settings, monitor_class=quick_monitor_class())
    with TestClient(app) as client:
        tok = Tokens.create(app.state.store)
        ingest(client, tok, wear_batches())
        store = app.state.store
        # each one refused once before the stop (else the last ones may not have been tried)
        _wait(
            lambda: all(n["attempts"] for n in store.notifications(0, 10**6)),
            "a first attempt of every notification",
        )
        pending = store.notifications(0, 10**6, "pending")
        assert pending and all(n["status"] == "pending" for n in pending)
    receiver = Receiver(port=port)  # the receiver comes back, so does the service
    try:
        app = create_app(settings, monitor_class=quick_monitor_class())
        with TestClient(app):
            store = app.state.store
            _wait(lambda: not store.notifications(0, 10**6, "pending"), "the backlog delivered")
            delivered = store.notifications(0, 10**6, "delivered")
            assert [n["notification_id"] for n in delivered] == [
                n["notification_id"] for n in pending
            ]
            assert {int(h["X-Articulation-Notification"]) for h, _ in receiver.posts} == {
                n["notification_id"] for n in pending
            }
            assert all(n["attempt_log"][0]["http_status"] is None for n in delivered)  # refused
    finally:
        receiver.close()


@pytest.mark.parametrize(
    "bad",
    [
        {"webhooks": [{"url": "ftp://x"}], "webhook_secret": SECRET},
        {"webhooks": [{"url": "http://x", "priorities": [5]}], "webhook_secret": SECRET},
        {"webhooks": [{"url": "http://x", "events": ["sometimes"]}], "webhook_secret": SECRET},
        {"webhooks": [{"url": "http://x"}]},
        {"webhooks": [{"url": "http://x"}], "webhook_secret": "short"},
    ],
)
def test_bad_webhook_settings_are_refused_by_name(tmp_path, bad):
    from articulation.errors import ConfigError

    with pytest.raises(ConfigError, match="webhook"):
        make_settings(tmp_path, **bad)
