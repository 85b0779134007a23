"""Service settings: defaults < TOML config file < environment (``ARTICULATION_*``) < explicit.

The settings are one frozen dataclass, built once by :func:`load_settings` and handed to
:func:`articulation.service.app.create_app`; nothing reads the environment at import time
(style anchors, item 14 and "patterns not to copy"). The TOML file holds a ``[service]`` table
whose keys are the field names below; an unknown key is a :class:`ConfigError` naming it, so a
typo never silently falls back to a default.

Example ``articulation.toml``::

    [service]
    host = "127.0.0.1"
    port = 8000
    data_dir = "/var/lib/articulation"
    vehicles = ["bus-0042", "bus-0043"]
    max_body_bytes = 16777216
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from articulation.batches import MAX_SEQ, VEHICLE_ID_PATTERN
from articulation.errors import ConfigError

__all__ = ["ENV_PREFIX", "Settings", "load_settings"]

#: Prefix of the environment variables read by :func:`load_settings`.
ENV_PREFIX = "ARTICULATION_"
_SYNCHRONOUS = ("OFF", "NORMAL", "FULL", "EXTRA")


@dataclass(frozen=True, slots=True)
class Settings:
    """Everything the service needs to start.

    Parameters
    ----------
    host : str
        Interface uvicorn binds to; loopback unless told otherwise.
    port : int
        TCP port (0 lets the OS choose, for tests).
    data_dir : Path
        Directory of the embedded SQLite store (created if missing).
    db_filename : str
        File name of the store inside ``data_dir``.
    vehicles : tuple of str
        Vehicle ids registered at start-up (more can be registered later).
    max_body_bytes : int
        Largest accepted request body or WebSocket message, bytes; larger ones get a JSON 413.
    max_decoded_bytes : int
        Largest size a batch's samples may take once decoded, bytes (8 per value, 1 per
        ``valid`` entry; for Arrow, every buffer after decompression); larger ones get a JSON
        413 before anything is decompressed. The default, 4 x the default body limit, is more
        than any JSON body of that limit can hold, and bounds what a compressed Arrow body may
        unpack to.
    max_concurrent_decodes : int
        Batches decoded and processed at the same time, over all HTTP requests and WebSocket
        messages; each holds its body, its decoded samples and the monitor's work in memory,
        so this bounds the ingest memory (and two cores gain nothing from more).
    decode_wait_s : float
        How long a batch waits for one of those slots, s; then HTTP 503 with ``Retry-After``
        (a WebSocket gets the same error as a message and stays open).
    max_seq_jump : int
        Largest forward jump of a vehicle's sequence number, batches: a batch numbered more
        than this above the last accepted one is refused with 409 and nothing is stored (a
        maintainer can move the numbering with ``POST /v1/vehicles/{id}/resync``).
    sqlite_synchronous : str
        SQLite ``PRAGMA synchronous`` in WAL mode: ``FULL`` survives power loss, ``NORMAL``
        survives a process crash (SIGKILL) but may lose the last commits on power loss.
    health_snapshot_interval_s : float
        Vehicle-clock spacing of the stored health snapshots, s (> 0); the latest health is
        always stored.
    max_history_points : int
        Largest number of indicator samples or journal entries one query returns.
    bridge_queue_size : int
        Capacity of the Rerun bridge queue, monitor updates; a full queue drops, never blocks.
    log_level : str
        uvicorn log level.
    header_timeout_s : float
        A request's head (request line and headers) must arrive in full within this time, s,
        counted from the connection opening (first request) or from the head's first byte (a
        later request on a kept-alive connection); else a JSON 408 and the connection is
        closed (slow-header clients, "slowloris"; a silent new connection is just closed).
    body_timeout_s : float
        A request's body must arrive in full within this time of its head, s; else a JSON 408
        and the connection is closed. Bounds slow-body clients; a 16 MiB body needs about
        2.2 Mbit/s to make the default.
    keep_alive_timeout_s : float
        An idle keep-alive connection is closed after this time without a byte, s.
    max_connections : int
        Open HTTP and WebSocket connections above this get a JSON 503 with
        ``Connection: close`` (keep it below the process's file-descriptor limit).
    """

    host: str = "127.0.0.1"
    port: int = 8000
    data_dir: Path = Path("articulation-data")
    db_filename: str = "articulation.sqlite3"
    vehicles: tuple[str, ...] = ()
    max_body_bytes: int = 16 * 2**20
    max_decoded_bytes: int = 64 * 2**20
    max_concurrent_decodes: int = 2
    decode_wait_s: float = 10.0
    max_seq_jump: int = 100_000
    sqlite_synchronous: str = "FULL"
    health_snapshot_interval_s: float = 60.0
    max_history_points: int = 100_000
    bridge_queue_size: int = 64
    log_level: str = "warning"
    header_timeout_s: float = 10.0
    body_timeout_s: float = 60.0
    keep_alive_timeout_s: float = 5.0
    max_connections: int = 500

    def __post_init__(self) -> None:
        import re

        object.__setattr__(self, "data_dir", Path(self.data_dir))
        object.__setattr__(self, "vehicles", tuple(self.vehicles))
        object.__setattr__(self, "sqlite_synchronous", str(self.sqlite_synchronous).upper())
        if not isinstance(self.host, str) or not self.host:
            raise ConfigError(f"host must be a non-empty string, was {self.host!r}")
        _check_int("port", self.port, 0, 65535)
        _check_int("max_body_bytes", self.max_body_bytes, 1024, 2**31)
        _check_int("max_decoded_bytes", self.max_decoded_bytes, 2**20, 2**34)
        _check_int("max_concurrent_decodes", self.max_concurrent_decodes, 1, 256)
        _check_seconds("decode_wait_s", self.decode_wait_s, 3600.0)
        _check_int("max_seq_jump", self.max_seq_jump, 1, MAX_SEQ)
        _check_int("max_history_points", self.max_history_points, 1, 10_000_000)
        _check_int("bridge_queue_size", self.bridge_queue_size, 1, 1_000_000)
        _check_int("max_connections", self.max_connections, 1, 1_000_000)
        for name in ("header_timeout_s", "body_timeout_s", "keep_alive_timeout_s"):
            _check_seconds(name, getattr(self, name), 3600.0)
        if self.sqlite_synchronous not in _SYNCHRONOUS:
            raise ConfigError(f"sqlite_synchronous must be one of {_SYNCHRONOUS}, was "
                              f"{self.sqlite_synchronous!r}")
        v = self.health_snapshot_interval_s
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v)
                                                                           and v > 0):
            raise ConfigError(f"health_snapshot_interval_s must be a positive number of "
                              f"seconds, was {v!r}")
        if not self.db_filename or "/" in self.db_filename:
            raise ConfigError(f"db_filename must be a plain file name, was {self.db_filename!r}")
        for vid in self.vehicles:
            if not isinstance(vid, str) or not re.match(VEHICLE_ID_PATTERN, vid):
                raise ConfigError(f"vehicles: id {vid!r} does not match {VEHICLE_ID_PATTERN}")

    @property
    def db_path(self) -> Path:
        """Path of the SQLite file."""
        return self.data_dir / self.db_filename


def _check_int(name: str, value, lo: int, hi: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name} must be an integer in [{lo}, {hi}], was {value!r}")


def _check_seconds(name: str, value, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= hi:
        raise ConfigError(f"{name} must be a number of seconds in (0, {hi:g}], was {value!r}")


_FIELDS = {f.name: f for f in dataclasses.fields(Settings) if f.init}


def _from_text(name: str, text: str):
    """Convert one environment-variable string to the field's type."""
    kind = _FIELDS[name].type
    try:
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
        if kind == "Path":
            return Path(text)
        if kind == "tuple[str, ...]":
            return tuple(s.strip() for s in text.split(",") if s.strip())
    except ValueError:
        raise ConfigError(f"{ENV_PREFIX}{name.upper()} must be of type {kind}, was "
                          f"{text!r}") from None
    return text


def _read_toml(path: Path) -> dict:
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(path)!r}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    table = doc.get("service", {})
    if not isinstance(table, dict):
        raise ConfigError(f"config file {str(path)!r}: [service] must be a table")
    unknown = sorted(set(table) - set(_FIELDS))
    if unknown:
        raise ConfigError(f"config file {str(path)!r}: unknown [service] keys {unknown}; known "
                          f"keys are {sorted(_FIELDS)}")
    out = dict(table)
    if "data_dir" in out:
        # A relative data_dir in a file is relative to that file, not to the working directory.
        out["data_dir"] = (Path(path).parent / Path(out["data_dir"])).resolve()
    if "vehicles" in out:
        if not isinstance(out["vehicles"], list):
            raise ConfigError(f"config file {str(path)!r}: vehicles must be a list of strings")
        out["vehicles"] = tuple(out["vehicles"])
    return out


def load_settings(
    config_file: str | os.PathLike | None = None,
    env: Mapping[str, str] | None = None,
    **overrides,
) -> Settings:
    """Build :class:`Settings` from the config file, the environment and explicit overrides.

    Parameters
    ----------
    config_file : path, optional
        TOML file with a ``[service]`` table; default ``$ARTICULATION_CONFIG`` if set.
    env : mapping, optional
        Environment to read (default ``os.environ``); variables are ``ARTICULATION_<FIELD>``
        in upper case, e.g. ``ARTICULATION_PORT=8001``, ``ARTICULATION_VEHICLES=a,b``.
    **overrides
        Field values that win over everything (e.g. CLI flags); ``None`` values are ignored.

    Returns
    -------
    Settings

    Raises
    ------
    ConfigError
        Unknown key, unreadable file, or a value of the wrong type or range (the message names
        the key and the value).
    """
    env = os.environ if env is None else env
    values: dict = {}
    path = config_file if config_file is not None else env.get(f"{ENV_PREFIX}CONFIG")
    if path:
        values.update(_read_toml(Path(path)))
    for name in _FIELDS:
        key = f"{ENV_PREFIX}{name.upper()}"
        if key in env and env[key] != "":
            values[name] = _from_text(name, env[key])
    unknown = sorted(set(overrides) - set(_FIELDS))
    if unknown:
        raise ConfigError(f"unknown settings {unknown}; known settings are {sorted(_FIELDS)}")
    values.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return Settings(**values)
    except TypeError as exc:
        raise ConfigError(f"bad settings: {exc}") from None
