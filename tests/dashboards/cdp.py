"""A headless-Chromium screenshot through the DevTools protocol, standard library only.

The research notes (section 1.10) drive Chromium's DevTools WebSocket with the ``websockets``
package, which is not a project dependency; this helper speaks the few WebSocket frames it needs
itself (RFC 6455: client frames masked, server frames plain). As the notes found, the plain
``--screenshot`` mode captures before the wasm viewer has started (a blank page), so we
navigate, then capture until the caller's condition holds. Chromium picks a free loopback port
(``--remote-debugging-port=0``) and prints it on stderr.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import re
import socket
import struct
import subprocess
import tempfile
import threading
import time
import urllib.parse
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")

_FLAGS = [
    "--headless=new",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--hide-scrollbars",
    "--remote-debugging-address=127.0.0.1",
    "--remote-debugging-port=0",
]


class _WebSocket:
    """Just enough of a WebSocket client for DevTools on loopback."""

    def __init__(self, url: str, timeout_s: float) -> None:
        u = urllib.parse.urlsplit(url)
        self._sock = socket.create_connection((u.hostname, u.port), timeout=timeout_s)
        key = base64.b64encode(os.urandom(16)).decode()
        self._sock.sendall(
            f"GET {u.path} HTTP/1.1\r\nHost: {u.hostname}:{u.port}\r\nUpgrade: websocket\r\n"
            f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n".encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self._sock.recv(4096)
            if not chunk:
                raise ConnectionError("DevTools closed the connection during the handshake")
            head += chunk
        head, self._buf = head.split(b"\r\n\r\n", 1)
        if b" 101 " not in head.split(b"\r\n", 1)[0]:
            raise ConnectionError(f"DevTools refused the WebSocket: {head[:200]!r}")

    def _read(self, n: int) -> bytes:
        while len(self._buf) < n:
            chunk = self._sock.recv(1 << 20)
            if not chunk:
                raise ConnectionError("DevTools closed the connection")
            self._buf += chunk
        out, self._buf = self._buf[:n], self._buf[n:]
        return out

    def _send(self, opcode: int, payload: bytes) -> None:
        n = len(payload)
        if n < 126:
            head = struct.pack("!BB", 0x80 | opcode, 0x80 | n)
        elif n < 1 << 16:
            head = struct.pack("!BBH", 0x80 | opcode, 0x80 | 126, n)
        else:
            head = struct.pack("!BBQ", 0x80 | opcode, 0x80 | 127, n)
        mask = os.urandom(4)
        body = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
        self._sock.sendall(head + mask + body)

    def send_text(self, text: str) -> None:
        self._send(0x1, text.encode())

    def recv_text(self) -> str:
        parts = []
        while True:
            b0, b1 = self._read(2)
            n = b1 & 0x7F
            if n == 126:
                (n,) = struct.unpack("!H", self._read(2))
            elif n == 127:
                (n,) = struct.unpack("!Q", self._read(8))
            mask = self._read(4) if b1 & 0x80 else None
            data = self._read(n)
            if mask:
                data = bytes(b ^ mask[i % 4] for i, b in enumerate(data))
            opcode = b0 & 0x0F
            if opcode == 0x9:  # ping
                self._send(0xA, data)
                continue
            if opcode == 0x8:
                raise ConnectionError("DevTools sent a close frame")
            if opcode in (0x0, 0x1, 0x2):
                parts.append(data)
                if b0 & 0x80:
                    return b"".join(parts).decode()

    def close(self) -> None:
        try:
            self._sock.close()
        except OSError:
            pass


class _DevTools:
    """DevTools calls; ``events`` keeps what arrives between the replies (e.g. the network log
    once ``Network.enable`` is called)."""

    def __init__(self, ws: _WebSocket) -> None:
        self._ws = ws
        self._id = 0
        self.events: list[dict] = []

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session is not None:
            msg["sessionId"] = session
        self._ws.send_text(json.dumps(msg))
        while True:
            reply = json.loads(self._ws.recv_text())
            if reply.get("id") != self._id:
                if "method" in reply:
                    self.events.append(reply)
                continue
            if "error" in reply:
                raise RuntimeError(f"{method}: {reply['error']}")
            return reply.get("result", {})


def _devtools_url(proc: subprocess.Popen, timeout_s: float) -> tuple[str, threading.Thread]:
    """Read Chromium's stderr until it says where DevTools listens; the reader thread goes on
    draining stderr until Chromium exits (join it, then close the pipe)."""
    found: list[str] = []

    def scan() -> None:
        for raw in proc.stderr:
            m = re.search(rb"DevTools listening on (ws://\S+)", raw)
            if m and not found:
                found.append(m.group(1).decode())
        # keep draining until exit so Chromium never blocks on a full stderr pipe

    reader = threading.Thread(target=scan, daemon=True)
    reader.start()
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not found:
        if proc.poll() is not None:
            raise RuntimeError(
                f"Chromium exited with code {proc.returncode} before DevTools came up"
            )
        time.sleep(0.05)
    if not found:
        raise TimeoutError(f"Chromium did not open DevTools within {timeout_s} s")
    return found[0], reader


@contextlib.contextmanager
def browser_page(width: int = 1280, height: int = 800, extra_flags=(), chromium: Path = CHROMIUM):
    """Headless Chromium with one blank page of ``width`` x ``height`` px: yields (DevTools,
    session id); stops the browser and its stderr reader on exit."""
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.Popen(
            [
                str(chromium),
                *_FLAGS,
                *extra_flags,
                f"--window-size={width},{height}",
                f"--user-data-dir={profile}",
                "about:blank",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            start_new_session=True,
        )
        ws = reader = None
        try:
            ws_url, reader = _devtools_url(proc, 30.0)
            ws = _WebSocket(ws_url, timeout_s=60.0)
            devtools = _DevTools(ws)
            target = devtools.call("Target.createTarget", url="about:blank")["targetId"]
            session = devtools.call("Target.attachToTarget", targetId=target, flatten=True)[
                "sessionId"
            ]
            devtools.call(
                "Emulation.setDeviceMetricsOverride",
                session=session,
                width=width,
                height=height,
                deviceScaleFactor=1,
                mobile=False,
            )
            yield devtools, session
        finally:
            if ws is not None:
                ws.close()
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(10)
            if reader is not None:
                reader.join(10)
            proc.stderr.close()


def screenshot(
    url: str,
    wait_s: float = 0.0,
    width: int = 1280,
    height: int = 800,
    chromium: Path = CHROMIUM,
    *,
    until=None,
    timeout_s: float = 120.0,
    poll_s: float = 1.0,
) -> bytes:
    """Open ``url`` in headless Chromium and return a PNG.

    Without ``until``: the page after ``wait_s`` real seconds. With ``until`` (a predicate on
    the PNG bytes): the first capture, ``poll_s`` apart after ``wait_s``, for which it holds, or
    the last one after ``timeout_s`` s, for the caller's assertion to report. A loaded machine
    renders the wasm viewer many times slower than an idle one, so a fixed wait is no
    condition (issue 12, item 14).
    """
    with browser_page(width, height, chromium=chromium) as (cdp, session):
        cdp.call("Page.navigate", session=session, url=url)
        time.sleep(wait_s)
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                shot = cdp.call("Page.captureScreenshot", session=session, format="png")
            except RuntimeError:
                # Still navigating ("Not attached to an active page"): not yet a picture.
                if until is None or time.monotonic() > deadline:
                    raise
                time.sleep(poll_s)
                continue
            png = base64.b64decode(shot["data"])
            if until is None or until(png) or time.monotonic() > deadline:
                return png
            time.sleep(poll_s)
