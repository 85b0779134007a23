"""Service settings: defaults < TOML config file < environment (``ARTICULATION_*``) < explicit.

The settings are one frozen pydantic-settings model, built by :func:`load_settings` and handed
to :func:`articulation.service.app.create_app`; nothing reads the environment at import time
(style anchors, item 14 and "patterns not to copy"). pydantic-settings layers the sources; the
file and the environment are those of one :func:`load_settings` call (``env`` is injectable),
so ``Settings(...)`` on its own is defaults < arguments and reads neither. The TOML file holds
a ``[service]`` table whose keys are the field names below; an unknown key is a
:class:`ConfigError` naming it, so a typo never silently falls back to a default. Every bad
value is a :class:`ConfigError` naming the key (or the variable) and the value.

This module imports pydantic-settings (about 0.5 s): only the commands that build settings and
the app import it, never ``articulation --help``.

Example ``articulation.toml``::

    [service]
    host = "127.0.0.1"
    port = 8000
    data_dir = "/var/lib/articulation"
    vehicles = ["bus-0042", "bus-0043"]
    max_body_bytes = 16777216
"""

from __future__ import annotations

import contextvars
import json
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_settings import (
    BaseSettings,
    EnvSettingsSource,
    InitSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    SettingsError,
)

from articulation.batches import MAX_SEQ, VEHICLE_ID_PATTERN, is_vehicle_id
from articulation.errors import ConfigError
from articulation.service.store.url import check_store_url, redact

__all__ = ["ENV_PREFIX", "WEBHOOK_EVENTS", "Settings", "WebhookTarget", "load_settings"]

#: Prefix of the environment variables read by :func:`load_settings`.
ENV_PREFIX = "ARTICULATION_"
_SYNCHRONOUS = ("OFF", "NORMAL", "FULL", "EXTRA")


# -- value checks (before pydantic's own, so that each message names the key and the value) --


def _integer(lo: int, hi: int) -> BeforeValidator:
    def check(value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            raise ValueError(f"{info.field_name} must be an integer in [{lo}, {hi}], was {value!r}")
        return value

    return BeforeValidator(check)


def _seconds(hi: float) -> BeforeValidator:
    def check(value: Any, info: ValidationInfo) -> Any:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= hi:
            raise ValueError(
                f"{info.field_name} must be a number of seconds in (0, {hi:g}], was {value!r}"
            )
        return value

    return BeforeValidator(check)


def _positive_seconds(value: Any, info: ValidationInfo) -> Any:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not (math.isfinite(value) and value > 0)
    ):
        raise ValueError(f"{info.field_name} must be a positive number of seconds, was {value!r}")
    return value


def _host(value: Any) -> Any:
    if not isinstance(value, str) or not value:
        raise ValueError(f"host must be a non-empty string, was {value!r}")
    return value


def _file_name(value: Any) -> Any:
    if not isinstance(value, str) or not value or "/" in value:
        raise ValueError(f"db_filename must be a plain file name, was {value!r}")
    return value


def _store(value: Any) -> Any:
    if value is None or value == "":
        return None  # the embedded SQLite file in data_dir
    if not isinstance(value, str):
        raise ValueError(f"store must be a postgresql:// URL, was {value!r}")
    try:
        return check_store_url(value)
    except ConfigError as exc:  # names the URL without its password
        raise ValueError(str(exc)) from None


def _synchronous(value: Any) -> str:
    text = str(value).upper()
    if text not in _SYNCHRONOUS:
        raise ValueError(f"sqlite_synchronous must be one of {_SYNCHRONOUS}, was {text!r}")
    return text


def _vehicle_ids(value: Any) -> tuple:
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ValueError(f"vehicles must be a list of vehicle ids, was {value!r}")
    for vid in value:
        if not is_vehicle_id(vid):
            raise ValueError(f"vehicles: id {vid!r} does not match {VEHICLE_ID_PATTERN}")
    return tuple(value)


_Seconds = Annotated[float, _seconds(3600.0)]

#: Alarm events a webhook can be sent for (:mod:`articulation.service.notifications`).
WEBHOOK_EVENTS = ("annunciated", "escalated", "returned")


class WebhookTarget(BaseModel):
    """Where alarm notifications go: a URL, the alarm priorities and the events it takes.

    Attributes
    ----------
    url : str
        ``http://`` or ``https://`` URL the notification is POSTed to.
    priorities : tuple of int
        Alarm priorities sent there (1 low, 2 medium, 3 high, 4 critical); default all.
    events : tuple of str
        Of :data:`WEBHOOK_EVENTS`; default all.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    url: str
    priorities: tuple[int, ...] = (1, 2, 3, 4)
    events: tuple[str, ...] = WEBHOOK_EVENTS

    @field_validator("url")
    @classmethod
    def _url(cls, value: str) -> str:
        if not (value.startswith("http://") or value.startswith("https://")) or len(value) > 2000:
            raise ValueError(f"webhooks: url must be an http:// or https:// URL, was {value!r}")
        return value

    @field_validator("priorities")
    @classmethod
    def _priorities(cls, value: tuple[int, ...]) -> tuple[int, ...]:
        if not value or any(p not in (1, 2, 3, 4) for p in value):
            raise ValueError(f"webhooks: priorities must be some of 1, 2, 3, 4, was {value!r}")
        return value

    @field_validator("events")
    @classmethod
    def _events(cls, value: tuple[str, ...]) -> tuple[str, ...]:
        if not value or any(e not in WEBHOOK_EVENTS for e in value):
            raise ValueError(f"webhooks: events must be some of {WEBHOOK_EVENTS}, was {value!r}")
        return value


def _webhooks(value: Any) -> Any:
    # the environment gives text: a JSON list of targets
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            raise ValueError(f"webhooks must be a JSON list of targets, was {value!r}") from None
    if not isinstance(value, (list, tuple)):
        raise ValueError(
            f"webhooks must be a list of targets ({{url, priorities, events}}), was {value!r}"
        )
    return tuple(value)


class Settings(BaseSettings):
    """Everything the service needs to start.

    Parameters
    ----------
    host : str
        Interface uvicorn binds to; loopback unless told otherwise.
    port : int
        TCP port (0 lets the OS choose, for tests).
    data_dir : Path
        Directory of the embedded SQLite store (created if missing), and of the web app's
        session key with either store.
    db_filename : str
        File name of the store inside ``data_dir``.
    store : str, optional
        A ``postgresql://user@host:port/database`` URL: the store is that PostgreSQL database
        (the first schema of its ``search_path``) instead of the SQLite file in ``data_dir``.
        A password is better in ``~/.pgpass`` or ``PGPASSWORD`` than in the URL; it is never
        shown (``repr``, messages and logs show the URL without it).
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
    webhooks : tuple of WebhookTarget
        Where alarm notifications are POSTed (docs/webapp.md, "Notifications"); none by
        default. In the environment, a JSON list.
    webhook_secret : str, optional
        Key of the bodies' HMAC-SHA256 signature (at least 16 characters); needed when there
        are webhooks.
    """

    model_config = SettingsConfigDict(env_prefix=ENV_PREFIX, frozen=True, extra="forbid")

    host: Annotated[str, BeforeValidator(_host)] = "127.0.0.1"
    port: Annotated[int, _integer(0, 65535)] = 8000
    data_dir: Path = Path("articulation-data")
    db_filename: Annotated[str, BeforeValidator(_file_name)] = "articulation.sqlite3"
    store: Annotated[str | None, BeforeValidator(_store), Field(repr=False)] = None
    vehicles: Annotated[tuple[str, ...], BeforeValidator(_vehicle_ids)] = ()
    max_body_bytes: Annotated[int, _integer(1024, 2**31)] = 16 * 2**20
    max_decoded_bytes: Annotated[int, _integer(2**20, 2**34)] = 64 * 2**20
    max_concurrent_decodes: Annotated[int, _integer(1, 256)] = 2
    decode_wait_s: _Seconds = 10.0
    max_seq_jump: Annotated[int, _integer(1, MAX_SEQ)] = 100_000
    sqlite_synchronous: Annotated[str, BeforeValidator(_synchronous)] = "FULL"
    health_snapshot_interval_s: Annotated[float, BeforeValidator(_positive_seconds)] = 60.0
    max_history_points: Annotated[int, _integer(1, 10_000_000)] = 100_000
    bridge_queue_size: Annotated[int, _integer(1, 1_000_000)] = 64
    log_level: str = "warning"
    header_timeout_s: _Seconds = 10.0
    body_timeout_s: _Seconds = 60.0
    keep_alive_timeout_s: _Seconds = 5.0
    max_connections: Annotated[int, _integer(1, 1_000_000)] = 500
    webhooks: Annotated[tuple[WebhookTarget, ...], BeforeValidator(_webhooks)] = ()
    webhook_secret: str | None = Field(default=None, repr=False)

    @model_validator(mode="after")
    def _webhook_secret(self) -> Settings:
        if self.webhooks and (self.webhook_secret is None or len(self.webhook_secret) < 16):
            raise ValueError(
                "webhook_secret of at least 16 characters is needed when webhooks are set "
                "(the receivers check the bodies' signature with it)"
            )
        return self

    def __init__(self, **values: Any) -> None:
        try:
            super().__init__(**values)
        except ValidationError as exc:
            raise _config_error(exc) from None
        except SettingsError as exc:  # a source could not read a value; its cause names it
            cause = exc.__cause__
            raise (cause if isinstance(cause, ConfigError) else ConfigError(str(exc))) from None

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """The layers, highest first: explicit values, the environment, the config file (the
        defaults lie under them all). pydantic-settings' own environment, ``.env`` and secrets
        sources are never used: outside :func:`load_settings` only the arguments count."""
        layers = _LAYERS.get()
        if layers is None:
            return (init_settings,)
        file_values, environ = layers
        return (
            init_settings,
            _Environment(settings_cls, environ),
            InitSettingsSource(settings_cls, file_values),
        )

    @property
    def db_path(self) -> Path:
        """Path of the SQLite file."""
        return self.data_dir / self.db_filename

    @property
    def store_target(self) -> str | Path:
        """What :class:`~articulation.service.store.Store` opens: the PostgreSQL URL, else the
        SQLite file."""
        return self.store if self.store else self.db_path

    @property
    def store_label(self) -> str:
        """Where the store is, as it may be shown (a URL without its password)."""
        return redact(self.store) if self.store else str(self.db_path)


#: (values of the config file, environment) of the :func:`load_settings` call under way.
_LAYERS: contextvars.ContextVar[tuple[dict, Mapping[str, str]] | None] = contextvars.ContextVar(
    "articulation_settings_layers", default=None
)


class _Environment(EnvSettingsSource):
    """``ARTICULATION_<FIELD>`` variables of a given mapping, read as before: exact upper-case
    names, an empty value is unset, text converted by the field's type (``VEHICLES=a,b`` is a
    comma list, not JSON), a bad text a :class:`ConfigError` naming the variable."""

    def __init__(self, settings_cls: type[BaseSettings], environ: Mapping[str, str]) -> None:
        self._environ = environ
        super().__init__(settings_cls)

    def _load_env_vars(self) -> Mapping[str, str | None]:
        # instead of os.environ (pydantic-settings matches names in lower case)
        return {
            k.lower(): v
            for k, v in self._environ.items()
            if k.startswith(ENV_PREFIX) and k.isupper() and v != ""
        }

    def prepare_field_value(
        self, field_name: str, field: Any, value: Any, value_is_complex: bool
    ) -> Any:
        if value is None:
            return None
        kind = field.annotation
        if kind == tuple[str, ...]:
            return tuple(s.strip() for s in value.split(",") if s.strip())
        try:
            return Path(value) if kind is Path else kind(value) if kind in (int, float) else value
        except ValueError:
            raise ConfigError(
                f"{ENV_PREFIX}{field_name.upper()} must be of type {kind.__name__}, was {value!r}"
            ) from None


def _config_error(exc: ValidationError) -> ConfigError:
    """One ConfigError naming each refused key and its value."""
    parts = []
    for e in exc.errors(include_url=False):
        key = ".".join(str(p) for p in e["loc"])
        if e["type"] == "value_error":  # raised by the checks above, already in our words
            parts.append(str(e["ctx"]["error"]))
        elif e["type"] == "extra_forbidden":
            parts.append(
                f"unknown setting {key!r} (was {e['input']!r}); known settings are "
                f"{sorted(Settings.model_fields)}"
            )
        else:
            parts.append(f"{key}: {e['msg']}, was {e['input']!r}")
    return ConfigError("; ".join(parts))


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
    known = sorted(Settings.model_fields)
    unknown = sorted(set(table) - set(known))
    if unknown:
        raise ConfigError(
            f"config file {str(path)!r}: unknown [service] keys {unknown}; known keys are {known}"
        )
    out = dict(table)
    if "data_dir" in out:
        if not isinstance(out["data_dir"], str):
            raise ConfigError(
                f"config file {str(path)!r}: data_dir must be a string, was {out['data_dir']!r}"
            )
        # A relative data_dir in a file is relative to that file, not to the working directory.
        out["data_dir"] = (Path(path).parent / Path(out["data_dir"])).resolve()
    if "vehicles" in out and not isinstance(out["vehicles"], list):
        raise ConfigError(f"config file {str(path)!r}: vehicles must be a list of strings")
    return out


def load_settings(
    config_file: str | os.PathLike | None = None,
    env: Mapping[str, str] | None = None,
    **overrides: Any,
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
    unknown = sorted(set(overrides) - set(Settings.model_fields))
    if unknown:
        raise ConfigError(
            f"unknown settings {unknown}; known settings are {sorted(Settings.model_fields)}"
        )
    path = config_file if config_file is not None else env.get(f"{ENV_PREFIX}CONFIG")
    file_values = _read_toml(Path(path)) if path else {}
    token = _LAYERS.set((file_values, env))
    try:
        return Settings(**{k: v for k, v in overrides.items() if v is not None})
    finally:
        _LAYERS.reset(token)
