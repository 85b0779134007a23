"""Store URLs: which backend a store target names, and a URL as it may be shown.

A target is a path (the embedded SQLite file) or a ``postgresql://`` (or ``postgres://``) URL
in libpq's form, ``postgresql://user[:password]@host[:port]/database[?param=value...]``. A
password may be in the URL but is never printed: every message and log line shows
:func:`redact`'s form, and :func:`scrub` takes it out of a driver's own message. Better than a
password in the URL (it shows in ``ps`` and in shell history) is libpq's ``~/.pgpass`` file or
``PGPASSWORD``, which the driver reads by itself.
"""

from __future__ import annotations

import os
from urllib.parse import parse_qsl, unquote, urlencode, urlsplit, urlunsplit

from articulation.errors import ConfigError

__all__ = ["POSTGRES_SCHEMES", "check_store_url", "is_postgres_url", "redact", "scrub"]

#: The URL schemes libpq takes for PostgreSQL.
POSTGRES_SCHEMES = ("postgresql", "postgres")
_HIDDEN = "***"


def is_postgres_url(target: str | os.PathLike) -> bool:
    """True if ``target`` is a PostgreSQL URL rather than the path of an SQLite file."""
    return isinstance(target, str) and target.split("://", 1)[0].lower() in POSTGRES_SCHEMES


def _password(url: str) -> str | None:
    parts = urlsplit(url)
    if parts.password:
        return parts.password
    for key, value in parse_qsl(parts.query, keep_blank_values=True):
        if key == "password" and value:
            return value
    return None


def redact(url: str) -> str:
    """``url`` with its password (in the user part or as a ``password`` parameter) shown as
    ``***``."""
    parts = urlsplit(url)
    netloc = parts.netloc
    if "@" in netloc:
        user, host = netloc.rsplit("@", 1)
        if ":" in user:
            netloc = f"{user.split(':', 1)[0]}:{_HIDDEN}@{host}"
    query = parts.query
    if query:
        pairs = parse_qsl(query, keep_blank_values=True)
        if any(k == "password" for k, _ in pairs):
            query = urlencode([(k, _HIDDEN if k == "password" else v) for k, v in pairs])
    return urlunsplit((parts.scheme, netloc, parts.path, query, parts.fragment))


def scrub(text: str, url: str) -> str:
    """``text`` (a driver's message) without the password of ``url``, as given or decoded."""
    password = _password(url)
    if password:
        for form in {password, unquote(password)}:
            text = text.replace(form, _HIDDEN)
    return text


def check_store_url(url: str) -> str:
    """``url`` if it is a PostgreSQL URL that can be read (the server is not asked).

    Raises
    ------
    ConfigError
        Another scheme, or a port that is not a number in [1, 65535]; the message shows the
        URL without its password.
    """
    if not is_postgres_url(url):
        raise ConfigError(
            f"store must be a postgresql://user@host:port/database URL (leave it unset for the "
            f"SQLite file in data_dir), was {redact(url)!r}"
        )
    parts = urlsplit(url)
    hosts = parts.netloc.rsplit("@", 1)[-1]
    for host in hosts.split(","):  # libpq takes several hosts, host1:port1,host2:port2
        port = host.rsplit("]", 1)[-1].rpartition(":")[2] if ":" in host else ""
        if port and not (port.isdigit() and 1 <= int(port) <= 65535):
            raise ConfigError(
                f"store URL {redact(url)!r}: port must be a number in [1, 65535], was {port!r}"
            )
    return url
