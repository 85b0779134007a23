"""Issue 12, HTTP layer: what slow, malformed or greedy clients get from a real uvicorn server
on a free loopback port (``running_server``, built by ``server.uvicorn_config`` as in
``articulation serve``).

- item 6: a shelve ``until_s`` is bounded (statically in the schema, and 366 days after the
  vehicle clock's now);
- item 7: every 405 lists, in ``Allow``, exactly the methods that path serves;
- item 8: slow request heads and bodies are cut off after their timeouts, silent connections
  too, a connection past ``max_connections`` gets a JSON 503, and normal requests go on.

Slow clients pace their bytes with ``select`` timeouts (that is the attack) and every loop has
a deadline; nothing waits a fixed time for the server.
"""

from __future__ import annotations

import json
import selectors
import socket
import time
from dataclasses import dataclass, field

import httpx
import pytest
import websockets.sync.client
from fastapi.testclient import TestClient
from websockets.exceptions import InvalidStatus

from articulation.batches import batch_to_arrow
from articulation.service import create_app
from articulation.service.schemas import ARROW_MEDIA_TYPE, MAX_SHELVE_S
from articulation.service.server import BODY_BACKSTOP_GRACE_S
from tests.service.conftest import (
    Tokens,
    fingerprint,
    make_settings,
    quick_monitor_class,
    running_server,
)
from tests.service.factories import make_batch

HEADER_TIMEOUT_S = 2.0
BODY_TIMEOUT_S = 3.0
MAX_CONNECTIONS = 12
#: Allowed lateness of the server's timers on a loaded 2-core machine, s.
MARGIN_S = 4.0


@pytest.fixture(scope="module")
def guarded(tmp_path_factory):
    """A server with short timeouts and a small connection limit; bus-1 has 5 batches (its
    primary angle sensor drops out in seq 2, so ``angle_primary.fault`` is active)."""
    settings = make_settings(
        tmp_path_factory.mktemp("attacks"),
        header_timeout_s=HEADER_TIMEOUT_S,
        body_timeout_s=BODY_TIMEOUT_S,
        keep_alive_timeout_s=60.0,
        max_connections=MAX_CONNECTIONS,
    )
    with running_server(settings) as (base, app, tok):
        with httpx.Client(base_url=base, timeout=30) as c:
            for seq in range(5):
                b = make_batch("bus-1", seq, dropout=("angle.primary",) if seq == 2 else ())
                r = c.post(
                    "/v1/vehicles/bus-1/batches",
                    content=batch_to_arrow(b),
                    headers={**tok.h("ingest"), "content-type": ARROW_MEDIA_TYPE},
                )
                assert r.status_code == 200, r.text
        yield base, app, tok


def _port(base: str) -> int:
    return int(base.rsplit(":", 1)[1])


# -- slow clients -------------------------------------------------------------------------------


@dataclass
class Slow:
    """One connection that sends ``head`` at once and then ``trickle`` one byte per period."""

    head: bytes
    trickle: bytes
    sock: socket.socket | None = None
    opened: float = 0.0
    sent: int = 0
    received: bytes = b""
    closed_after_s: float | None = None
    next_send: float = field(default=0.0)


def run_slow_clients(
    port: int, clients: list[Slow], period_s: float, limit_s: float, during=None
) -> list[Slow]:
    """Open every client's connection, trickle its bytes until the server closes it or
    ``limit_s`` passes, and record when (``closed_after_s``, None if still open) and what it
    received. ``during()`` runs once, with all connections open, after the first trickle."""
    sel = selectors.DefaultSelector()
    for c in clients:
        c.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        c.opened = time.monotonic()
        if c.head:
            c.sock.sendall(c.head)
        c.sock.setblocking(False)
        c.next_send = c.opened + period_s
        sel.register(c.sock, selectors.EVENT_READ, c)
    deadline = time.monotonic() + limit_s
    ran_during = during is None
    try:
        while any(c.closed_after_s is None for c in clients) and time.monotonic() < deadline:
            now = time.monotonic()
            for c in clients:
                if c.closed_after_s is None and now >= c.next_send and c.sent < len(c.trickle):
                    try:
                        c.sock.send(c.trickle[c.sent : c.sent + 1])
                        c.sent += 1
                    except OSError:  # reset by the server: closed
                        c.closed_after_s = now - c.opened
                        sel.unregister(c.sock)
                    c.next_send = now + period_s
            if not ran_during and all(c.sent for c in clients):
                ran_during = True
                during()
            open_ = [c for c in clients if c.closed_after_s is None]
            wake = min([c.next_send for c in open_] + [deadline]) - time.monotonic()
            for key, _ in sel.select(timeout=max(0.0, min(wake, period_s))):
                c = key.data
                try:
                    data = c.sock.recv(65536)
                except BlockingIOError:
                    continue
                except OSError:
                    data = b""
                if data:
                    c.received += data
                else:
                    c.closed_after_s = time.monotonic() - c.opened
                    sel.unregister(c.sock)
    finally:
        for c in clients:
            c.sock.close()
        sel.close()
    return clients


def _status_and_body(raw: bytes) -> tuple[int, dict, dict]:
    head, _, body = raw.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    headers = dict(line.lower().split(": ", 1) for line in lines[1:])
    return int(lines[0].split()[1]), headers, json.loads(body)


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_slow_request_heads_are_cut_off_at_the_header_timeout(guarded):
    """8 slowloris connections (a byte a second) are answered with a JSON 408 and closed
    within the header timeout, and a normal request meanwhile is served."""
    base, app, tok = guarded
    head = b"GET /v1/vehicles/bus-1 HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: " + b"a" * 200
    seen = []

    def normal_request():
        with httpx.Client(base_url=base, timeout=10) as c:
            seen.append(c.get("/healthz").status_code)

    clients = run_slow_clients(
        _port(base),
        [Slow(b"", head) for _ in range(8)],
        period_s=1.0,
        limit_s=HEADER_TIMEOUT_S + MARGIN_S + 5,
        during=normal_request,
    )
    assert seen == [200]
    for c in clients:
        assert c.closed_after_s is not None, "a slowloris connection was still open"
        assert HEADER_TIMEOUT_S - 0.5 <= c.closed_after_s <= HEADER_TIMEOUT_S + MARGIN_S, (
            c.closed_after_s
        )
        status, headers, body = _status_and_body(c.received)
        assert (status, headers["connection"], body["error"]) == (408, "close", "request_timeout")
        assert "header_timeout_s" in body["detail"]


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_silent_connections_are_closed_at_the_header_timeout(guarded):
    base, app, tok = guarded
    (c,) = run_slow_clients(
        _port(base), [Slow(b"", b"")], period_s=1.0, limit_s=HEADER_TIMEOUT_S + MARGIN_S + 5
    )
    assert c.closed_after_s is not None
    assert HEADER_TIMEOUT_S - 0.5 <= c.closed_after_s <= HEADER_TIMEOUT_S + MARGIN_S
    assert c.received == b""  # nothing was asked, nothing is answered


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_a_slow_head_after_a_kept_alive_request_is_cut_off_too(guarded):
    base, app, tok = guarded
    first = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
    (c,) = run_slow_clients(
        _port(base),
        [Slow(first, b"GET /healthz HTTP/1.1\r\nX: " + b"a" * 99)],
        period_s=1.0,
        limit_s=1.0 + HEADER_TIMEOUT_S + MARGIN_S + 5,
    )
    assert c.received.startswith(b"HTTP/1.1 200")
    second = c.received[c.received.index(b'{"status":"ok"}') + 15 :]
    status, _, body = _status_and_body(second)
    assert (status, body["error"]) == (408, "request_timeout")
    # The deadline runs from the second head's first byte (sent after one period).
    assert c.closed_after_s <= 1.0 + HEADER_TIMEOUT_S + MARGIN_S


def _post_head(path: str, token: str, length: int = 1000) -> bytes:
    return (
        f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer {token}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {length}\r\n\r\n"
    ).encode()


@pytest.mark.slow  # a server with real timeouts / in a subprocess
@pytest.mark.parametrize(
    "path,role",
    [
        ("/v1/vehicles/bus-1/batches", "ingest"),  # the route reads the raw body
        ("/v1/vehicles/bus-1/alarms/angle_primary.fault/shelve", "maintain"),  # a JSON body model
    ],
)
def test_slow_bodies_get_a_json_408_at_the_body_timeout(guarded, path, role):
    base, app, tok = guarded
    before = fingerprint(app, "bus-1")
    (c,) = run_slow_clients(
        _port(base),
        [Slow(_post_head(path, getattr(tok, role)), b'{"reason": "' + b"x" * 900)],
        period_s=1.0,
        limit_s=BODY_TIMEOUT_S + MARGIN_S + 5,
    )
    assert c.closed_after_s is not None
    assert BODY_TIMEOUT_S - 0.5 <= c.closed_after_s <= BODY_TIMEOUT_S + MARGIN_S
    status, headers, body = _status_and_body(c.received)
    assert (status, headers["connection"], body["error"]) == (408, "close", "request_timeout")
    assert "body_timeout_s" in body["detail"]
    assert fingerprint(app, "bus-1") == before


@pytest.mark.slow  # a server with real timeouts / in a subprocess
def test_a_body_nobody_reads_cannot_hold_the_connection(guarded):
    """A bad token is answered at once (401, the body unread); the rest of the body trickling
    in afterwards is cut off by the protocol's backstop."""
    base, app, tok = guarded
    (c,) = run_slow_clients(
        _port(base),
        [Slow(_post_head("/v1/vehicles/bus-1/batches", "nope"), b"x" * 900)],
        period_s=1.0,
        limit_s=BODY_TIMEOUT_S + MARGIN_S + 5,
    )
    assert c.received.startswith(b"HTTP/1.1 401")
    limit = BODY_TIMEOUT_S + BODY_BACKSTOP_GRACE_S
    assert c.closed_after_s is not None and limit - 0.5 <= c.closed_after_s <= limit + MARGIN_S


def _healthz_keepalive(port: int) -> socket.socket:
    """A connection that has been served one request and is kept alive."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
    raw = b""
    while not raw.endswith(b'{"status":"ok"}'):
        chunk = s.recv(4096)
        assert chunk, f"closed while reading: {raw!r}"
        raw += chunk
    return s


def test_connections_beyond_the_limit_get_a_json_503(guarded):
    base, app, tok = guarded
    port = _port(base)
    held = [_healthz_keepalive(port) for _ in range(MAX_CONNECTIONS)]
    try:
        with httpx.Client(base_url=base, timeout=10) as c:
            r = c.get("/healthz")
        assert r.status_code == 503 and r.headers["connection"] == "close"
        assert r.json()["error"] == "unavailable" and "max_connections" in r.json()["detail"]
        assert r.headers["retry-after"] == "1"
        with pytest.raises(InvalidStatus) as exc:  # a WebSocket upgrade is refused too
            websockets.sync.client.connect(
                base.replace("http", "ws") + "/v1/vehicles/bus-1/stream",
                additional_headers=tok.h("ingest"),
                open_timeout=10,
            ).close()
        assert exc.value.response.status_code == 503
    finally:
        for s in held:
            s.close()
    deadline = time.monotonic() + 20
    while True:  # the server notices the closed connections; then it serves again
        with httpx.Client(base_url=base, timeout=10) as c:
            status = c.get("/healthz").status_code
        if status == 200 or time.monotonic() > deadline:
            break
    assert status == 200


def test_a_request_head_over_the_limit_gets_a_json_400(guarded):
    base, app, tok = guarded
    with socket.create_connection(("127.0.0.1", _port(base)), timeout=10) as s:
        # 20 kB of an unfinished head, then nothing more: the server has read all of it when
        # it refuses and closes, so the close is orderly and the answer arrives (no reset).
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX: " + b"a" * 20_000)
        raw = b""
        while chunk := s.recv(65536):
            raw += chunk
    status, headers, body = _status_and_body(raw)
    assert (status, body["error"]) == (400, "bad_request") and "16384 bytes" in body["detail"]


def test_a_chunked_body_over_the_limit_to_a_json_model_route_is_a_json_413(guarded):
    """Found on the way: FastAPI turned the body limit's error into a 400 "There was an error
    parsing the body" on routes with a body model (the raw ingest route was right)."""
    base, app, tok = guarded
    limit = app.state.settings.max_body_bytes

    def chunks():
        yield b'{"reason": "'
        for _ in range(limit // (1 << 20) + 1):
            yield b"x" * (1 << 20)

    with httpx.Client(base_url=base, timeout=30) as c:
        r = c.post(
            SHELVE,
            content=chunks(),
            headers={**tok.h("maintain"), "content-type": "application/json"},
        )
    assert r.status_code == 413, r.text
    assert r.json()["error"] == "too_large" and str(limit) in r.json()["detail"]


# -- item 7: Allow ------------------------------------------------------------------------------

METHODS = ("GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS")


@pytest.mark.parametrize(
    "method,path,allow",
    [
        ("DELETE", "/v1/vehicles/bus-1", "GET, PUT"),
        ("POST", "/healthz", "GET"),
        ("DELETE", "/v1/vehicles/bus-1/batches", "GET, POST"),
        ("GET", "/v1/vehicles/bus-1/alarms/angle_primary.fault/shelve", "POST"),
        ("PUT", "/v1/vehicles", "GET"),
        ("POST", "/docs", "GET"),
    ],
)
def test_405_lists_exactly_the_methods_of_the_path(guarded, method, path, allow):
    base, app, tok = guarded
    with httpx.Client(base_url=base, timeout=30) as c:
        r = c.request(method, path, headers=tok.h("maintain"))
        assert r.status_code == 405 and r.headers["allow"] == allow
        assert r.json()["error"] == "method_not_allowed" and allow in r.json()["detail"]
        listed = set(allow.split(", "))
        for m in METHODS:  # what Allow lists is served; what it omits is a 405
            if m in ("PUT", "POST"):
                continue  # would change state; their membership is checked by the 405 above
            served = c.request(m, path, headers=tok.h("maintain")).status_code != 405
            assert served == (m in listed), (m, path)


# -- item 6: shelve until_s ---------------------------------------------------------------------

SHELVE = "/v1/vehicles/bus-1/alarms/angle_primary.fault/shelve"


def test_shelve_until_far_beyond_now_is_refused_with_the_limit(guarded):
    base, app, tok = guarded
    now = app.state.fleet.slot("bus-1").t_end_s  # 5.0: the alarm engine is not ahead of it
    before = fingerprint(app, "bus-1")
    with httpx.Client(base_url=base, timeout=30) as c:
        for body, code, fragment in [
            ({"reason": "r", "until_s": 1e308}, "validation_error", "less than or equal to"),
            ({"reason": "r", "until_s": now + MAX_SHELVE_S + 1}, "invalid_input", "366 days"),
            (
                {"reason": "r", "duration_s": MAX_SHELVE_S + 1},
                "validation_error",
                "less than or equal to",
            ),
            # now + 1e-158 s rounds back to now: refused by the schema, not by the engine
            ({"reason": "r", "duration_s": 1e-158}, "validation_error", "greater than or equal"),
            ({"reason": "r"}, "validation_error", "exactly one of until_s and duration_s"),
            ({"reason": "r", "until_s": None, "duration_s": 60}, "validation_error", "null"),
        ]:
            r = c.post(SHELVE, json=body, headers=tok.h("maintain"))
            assert r.status_code == 422, (body, r.text)
            assert r.json()["error"] == code and fragment in r.json()["detail"], r.text
        assert fingerprint(app, "bus-1") == before
        r = c.post(
            SHELVE,
            json={"reason": "parts ordered", "until_s": now + MAX_SHELVE_S},
            headers=tok.h("maintain"),
        )
        assert r.status_code == 200, r.text
        assert r.json()["entries"][-1]["until_s"] == now + MAX_SHELVE_S
        r = c.post(
            "/v1/vehicles/bus-1/alarms/angle_primary.fault/unshelve",
            json={},
            headers=tok.h("maintain"),
        )
        assert r.status_code == 200, r.text


# -- a defect: one JSON 500, one traceback in the log --------------------------------------------


def test_a_defect_is_a_json_500_logged_once_and_not_re_raised(tmp_path, caplog):
    """The server answers a defect with the JSON 500 and logs its traceback once: nothing is
    re-raised past the app (the TestClient would raise it, and uvicorn would log it again)."""

    class BrokenMonitor(quick_monitor_class()):
        def process(self, batch):
            raise ZeroDivisionError("a defect in the monitor")

    app = create_app(make_settings(tmp_path / "data"), monitor_class=BrokenMonitor)
    with TestClient(app) as client, caplog.at_level("ERROR", logger="articulation.service"):
        tok = Tokens.create(app.state.store)
        r = client.post(
            "/v1/vehicles/bus-1/batches",
            content=batch_to_arrow(make_batch("bus-1", 0)),
            headers={**tok.h("ingest"), "content-type": ARROW_MEDIA_TYPE},
        )
        stats = client.get("/v1/service/stats", headers=tok.h("read")).json()
        assert app.state.store.vehicle("bus-1").last_seq is None  # nothing stored
    assert r.status_code == 500
    assert r.json() == {"error": "internal_error", "detail": "internal error (ZeroDivisionError)"}
    # (the start-up warm-up batch fails too, as a warning: not counted)
    tracebacks = [rec for rec in caplog.records if rec.exc_info and rec.levelname == "ERROR"]
    assert len(tracebacks) == 1 and "a defect in the monitor" in str(tracebacks[0].exc_info[1])
    assert "internal_error" in str(stats)


# -- unknown query parameters -------------------------------------------------------------------


def test_an_unknown_query_parameter_is_a_422_naming_it(guarded):
    """A misspelt ``?limt=`` must not silently mean the default (FastAPI ignores unknown query
    parameters; the service refuses them, as it refuses unknown body fields)."""
    base, _, tok = guarded
    with httpx.Client(base_url=base, timeout=30) as c:
        r = c.get("/v1/vehicles/bus-1/alarms/journal?limt=3", headers=tok.h("read"))
        assert r.status_code == 422, r.text
        assert "'limt'" in r.json()["detail"] and "limit" in r.json()["detail"], r.text
        r = c.get("/v1/vehicles/bus-1/alarms/journal?limit=3", headers=tok.h("read"))
        assert r.status_code == 200, r.text
        r = c.get("/healthz?x=1")
        assert r.status_code == 422 and "takes: none" in r.json()["detail"], r.text
