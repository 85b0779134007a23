"""The uvicorn server of the service: one configuration, and the guards uvicorn lacks.

:func:`uvicorn_config` is the single place the server options are set; ``articulation serve``,
the demo and the tests all build their server from it, so what the tests measure is what runs.

uvicorn bounds the idle time between requests (``timeout_keep_alive``) and the size of a
request head (h11's 16 KiB incomplete-event limit), but nothing bounds how long a request
takes to *arrive*: the keep-alive timer is cancelled by every received byte, so a client that
sends one byte a second holds a connection forever (issue 12, item 8; uvicorn's own issue 157
lists ``--timeout-request-start`` and ``--timeout-request-complete`` as not done). The
:class:`GuardedH11Protocol` adds, per connection:

- a **header deadline**: the request head must be complete ``header_timeout_s`` after the
  connection opened (first request) or after the head's first byte (later requests; between
  requests uvicorn's keep-alive timer rules); else a JSON 408 (if any byte came) and the
  connection is closed;
- a **body deadline backstop**: the body must be complete ``body_timeout_s`` (plus a second
  of grace) after the head; else the connection is closed. The JSON 408 for a slow body comes
  from :class:`~articulation.service.app.BodyDeadline` inside the app at ``body_timeout_s``;
  the backstop catches bodies nobody reads (a 401 answered before the body arrived);
- a **connection limit**: a connection opened while ``max_connections`` are open gets a JSON
  503 with ``Connection: close`` to its first request (HTTP or WebSocket upgrade). uvicorn's
  ``limit_concurrency`` would answer in plain text and also counts running tasks;
- JSON instead of uvicorn's plain-text 400 for an unparsable or oversized request head.
"""

from __future__ import annotations

import asyncio
import json
from typing import Any

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

from articulation.service.config import Settings

__all__ = ["GuardedH11Protocol", "guarded_protocol", "uvicorn_config"]

#: Extra time the protocol's body backstop gives the app's own 408, s.
BODY_BACKSTOP_GRACE_S = 1.0
#: h11's limit on a request head still incomplete after a read, bytes (its default, stated).
MAX_HEAD_BYTES = 16 * 1024


def _raw_response(
    status: int, reason: str, code: str, detail: str, extra: tuple[tuple[str, str], ...] = ()
) -> bytes:
    """A complete HTTP/1.1 response with a JSON error body, closing the connection."""
    body = json.dumps({"error": code, "detail": detail}, separators=(",", ":")).encode()
    head = [
        f"HTTP/1.1 {status} {reason}",
        "content-type: application/json",
        f"content-length: {len(body)}",
        "connection: close",
        *(f"{k}: {v}" for k, v in extra),
    ]
    return ("\r\n".join(head) + "\r\n\r\n").encode() + body


class GuardedH11Protocol(H11Protocol):
    """uvicorn's h11 protocol with header and body deadlines and a connection limit.

    The limits are class attributes; :func:`guarded_protocol` makes a subclass carrying a
    :class:`Settings`' values (uvicorn instantiates the class it is given per connection).
    """

    header_timeout_s: float = 10.0
    body_timeout_s: float = 60.0
    max_connections: int = 500

    def connection_made(self, transport) -> None:
        super().connection_made(transport)
        self._deadline: asyncio.TimerHandle | None = None
        self._phase = "head"
        self._head_bytes = False
        self._refused = len(self.connections) > self.max_connections
        if self._refused:
            n = len(self.connections)
            self.app = _refusal_app(
                f"{n} connections open, more than max_connections "
                f"({self.max_connections}); retry later"
            )
        self._arm(self.header_timeout_s, self._header_expired)

    def connection_lost(self, exc) -> None:
        self._cancel()
        super().connection_lost(exc)

    def data_received(self, data: bytes) -> None:
        if self._phase == "head" and data:
            self._head_bytes = True
            if self._deadline is None:
                # First byte of a later request on a kept-alive connection: its head is due
                # within header_timeout_s (uvicorn's keep-alive timer stops at this byte).
                self._arm(self.header_timeout_s, self._header_expired)
        super().data_received(data)
        self._follow()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        if self.transport.is_closing() or self._phase == "upgraded":
            return
        if self.conn.their_state is h11.IDLE:
            # Idle between requests: uvicorn's keep-alive timer runs; the header deadline
            # starts with the next request's first byte (data_received).
            self._phase, self._head_bytes = "head", False
            self._cancel()
        else:
            self._follow()

    def handle_websocket_upgrade(self, event) -> None:
        self._cancel()
        self._phase = "upgraded"
        if self._refused:
            # The upgrade is refused like any request over the limit (no 101).
            self.transport.write(
                _raw_response(
                    503,
                    "Service Unavailable",
                    "unavailable",
                    f"more than max_connections ({self.max_connections}) open; retry later",
                    (("retry-after", "1"),),
                )
            )
            self.transport.close()
            return
        super().handle_websocket_upgrade(event)

    def send_400_response(self, msg: str) -> None:
        # Same wire behaviour as uvicorn's (400, close), with the service's JSON error body.
        self._cancel()
        self.transport.write(
            _raw_response(
                400,
                "Bad Request",
                "bad_request",
                f"{msg.rstrip('.')}: malformed request line or headers, or a request head over "
                f"{MAX_HEAD_BYTES} bytes",
            )
        )
        self.transport.close()

    # -- deadlines ------------------------------------------------------------------------

    def _follow(self) -> None:
        """Move the deadline along with the request: head -> body -> served."""
        if self._phase == "upgraded" or self.transport.is_closing():
            return
        state = self.conn.their_state
        if state is h11.IDLE:
            return  # still reading a head: the header deadline runs on
        if state is h11.SEND_BODY:
            if self._phase != "body":
                self._phase = "body"
                self._arm(self.body_timeout_s + BODY_BACKSTOP_GRACE_S, self._body_expired)
            return
        self._phase = "served"
        self._cancel()

    def _arm(self, delay_s: float, callback) -> None:
        self._cancel()
        self._deadline = self.loop.call_later(delay_s, callback)

    def _cancel(self) -> None:
        deadline = getattr(self, "_deadline", None)
        if deadline is not None:
            deadline.cancel()
            self._deadline = None

    def _header_expired(self) -> None:
        self._deadline = None
        if self.transport.is_closing() or self.conn.their_state is not h11.IDLE:
            return
        if self._head_bytes:
            self.transport.write(
                _raw_response(
                    408,
                    "Request Timeout",
                    "request_timeout",
                    f"request head not complete within header_timeout_s ({self.header_timeout_s:g} "
                    f"s)",
                )
            )
        self.transport.close()

    def _body_expired(self) -> None:
        self._deadline = None
        if self.transport.is_closing() or self.conn.their_state is not h11.SEND_BODY:
            return
        self.logger.info(
            "closing a connection whose request body was not complete within %g s",
            self.body_timeout_s,
        )
        self.transport.close()


def _refusal_app(detail: str):
    """ASGI app answering every request with the JSON 503 of the connection limit."""
    body = json.dumps({"error": "unavailable", "detail": detail}, separators=(",", ":")).encode()

    async def refuse(scope, receive, send) -> None:
        await send(
            {
                "type": "http.response.start",
                "status": 503,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                    (b"retry-after", b"1"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body, "more_body": False})

    return refuse


def guarded_protocol(settings: Settings) -> type[GuardedH11Protocol]:
    """A :class:`GuardedH11Protocol` subclass with the limits of ``settings``."""
    return type(
        "GuardedH11Protocol",
        (GuardedH11Protocol,),
        {
            "header_timeout_s": settings.header_timeout_s,
            "body_timeout_s": settings.body_timeout_s,
            "max_connections": settings.max_connections,
        },
    )


def uvicorn_config(app: Any, settings: Settings, **overrides: Any) -> uvicorn.Config:
    """The uvicorn configuration of the service for ``app`` and ``settings``.

    Parameters
    ----------
    app : ASGI application
        Usually :func:`~articulation.service.app.create_app` ``(settings, ...)``.
    settings : Settings
        Host, port, log level, WebSocket message limit, timeouts, connection limit.
    **overrides
        uvicorn.Config keywords that win (e.g. ``port=0`` in tests).

    Returns
    -------
    uvicorn.Config
        Run it with ``uvicorn.Server(config).run()``.
    """
    options: dict[str, Any] = {
        "host": settings.host,
        "port": settings.port,
        "log_level": settings.log_level,
        "lifespan": "on",
        # The h11 protocol is pinned (never httptools): the guards above are written for it.
        "http": guarded_protocol(settings),
        "h11_max_incomplete_event_size": MAX_HEAD_BYTES,
        "ws_max_size": settings.max_body_bytes + 1024,
        "timeout_keep_alive": settings.keep_alive_timeout_s,
    }
    options.update(overrides)
    return uvicorn.Config(app, **options)
