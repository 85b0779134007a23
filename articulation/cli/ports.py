"""Listening ports: a port in use, or one that cannot be bound, is one line before anything
starts (``serve``, ``demo`` and ``view`` check theirs while nothing runs yet)."""

from __future__ import annotations

import errno
import socket

from articulation.errors import ConfigError


def listen(host: str, port: int, what: str = "port") -> socket.socket:
    """A listening TCP socket on ``host:port``, or a ConfigError saying in one line why not."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET  # uvicorn's own rule
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        # as uvicorn: a restart need not wait out the old connections' TIME_WAIT
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen()
    except OSError as exc:
        sock.close()
        if isinstance(exc, socket.gaierror):
            why = f"unknown host ({exc.strerror})"
        elif exc.errno == errno.EADDRINUSE:
            raise ConfigError(f"{what} {port} on {host} is in use") from None
        elif exc.errno == errno.EACCES:
            why = "permission denied (ports below 1024 need privileges)"
        elif exc.errno == errno.EADDRNOTAVAIL:
            why = f"{host} is not an address of this machine"
        else:
            why = exc.strerror or str(exc)
        raise ConfigError(f"cannot bind {what} {port} on {host}: {why}") from None
    return sock


def check_free(host: str, port: int, what: str) -> None:
    """Refuse, before anything starts, a port another program holds (0: picked later)."""
    if port:
        listen(host, port, what).close()
