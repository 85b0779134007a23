"""API tokens: creation, hashed storage, verification, roles (no FastAPI import here).

A token is ``art_`` followed by 32 random bytes in URL-safe base64 (``secrets``). Only its
SHA-256 is stored; the plain token is shown once, when it is created. A fast hash is the right
tool here, unlike for passwords: the token already carries 256 bits of entropy, so there is
nothing to brute-force. Verification hashes the presented token, looks the hash up and compares
it with ``hmac.compare_digest`` (constant time).

Roles (issue 5, "Access control"):

* ``ingest``: may send batches for the vehicles it lists, and read those vehicles' ingest
  status (to resume after a restart);
* ``read``: may query everything;
* ``maintain``: may query everything, register vehicles, and acknowledge, shelve, unshelve
  and reset alarms (its name goes into the alarm journal as ``who``).

Command line (tokens are created offline, in the store the server uses)::

    articulation token create --data-dir DIR --role ingest --name NAME --vehicle bus-1
    articulation token list --data-dir DIR
    articulation token revoke --data-dir DIR --name NAME
"""

from __future__ import annotations

import hashlib
import hmac
import re
import secrets
from collections.abc import Sequence
from dataclasses import dataclass

from articulation.batches import VEHICLE_ID_PATTERN, is_vehicle_id
from articulation.errors import ParameterError
from articulation.service.problems import AuthenticationError, PermissionDeniedError
from articulation.service.store import Store

__all__ = [
    "ROLES",
    "TOKEN_PREFIX",
    "Principal",
    "authenticate",
    "create_token",
    "hash_token",
    "require_ingest",
    "require_role",
]

ROLES = ("ingest", "read", "maintain")
TOKEN_PREFIX = "art_"
_NAME = re.compile(r"^[A-Za-z0-9_.@-]{1,64}$")
# What a presented token may look like at all; anything else is refused before hashing.
_TOKEN_SHAPE = re.compile(r"^[A-Za-z0-9_-]{16,128}$")


@dataclass(frozen=True, slots=True)
class Principal:
    """Who is calling: the token's name, its role and (for ``ingest``) its vehicles."""

    name: str
    role: str
    vehicles: tuple[str, ...] = ()


def hash_token(token: str) -> str:
    """Hex SHA-256 of a token's UTF-8 bytes."""
    return hashlib.sha256(token.encode()).hexdigest()


def create_token(store: Store, role: str, name: str, vehicles: Sequence[str] = ()) -> str:
    """Create a token, store its hash, and return the plain token (shown only this once).

    Parameters
    ----------
    store : Store
    role : str
        One of :data:`ROLES`.
    name : str
        Unique, human-readable name (journaled as ``who`` for maintainers).
    vehicles : sequence of str
        For ``ingest``: the vehicle ids it may send for (at least one). Empty otherwise.

    Raises
    ------
    ParameterError
        Unknown role, bad name, or a vehicle list that does not fit the role.
    DataError
        If a token of that name exists.
    """
    if role not in ROLES:
        raise ParameterError(f"role must be one of {ROLES}, was {role!r}")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ParameterError(f"token name must match {_NAME.pattern}, was {name!r}")
    vehicles = tuple(vehicles)
    if role == "ingest" and not vehicles:
        raise ParameterError("an ingest token must list the vehicles it may send for")
    if role != "ingest" and vehicles:
        raise ParameterError(f"only ingest tokens carry a vehicle list, not {role!r}")
    for vid in vehicles:
        if not is_vehicle_id(vid):
            raise ParameterError(f"vehicle id {vid!r} does not match {VEHICLE_ID_PATTERN}")
    token = TOKEN_PREFIX + secrets.token_urlsafe(32)
    store.add_token(hash_token(token), name, role, vehicles)
    return token


def authenticate(store: Store, token: str | None) -> Principal:
    """The principal a bearer token stands for.

    Raises
    ------
    AuthenticationError
        Token missing, malformed, unknown or revoked (one message for all, so a caller learns
        nothing about which).
    """
    if not token or not _TOKEN_SHAPE.match(token):
        raise AuthenticationError("missing or invalid bearer token")
    digest = hash_token(token)
    rec = store.token(digest)
    if rec is None or not hmac.compare_digest(rec.token_sha256, digest) or rec.revoked:
        raise AuthenticationError("missing or invalid bearer token")
    return Principal(rec.name, rec.role, rec.vehicles)


def require_role(principal: Principal, *roles: str) -> Principal:
    """The principal if its role is one of ``roles``; PermissionDeniedError otherwise."""
    if principal.role not in roles:
        raise PermissionDeniedError(
            f"token {principal.name!r} has role {principal.role!r}; this needs one of {list(roles)}"
        )
    return principal


def require_ingest(principal: Principal, vehicle_id: str) -> Principal:
    """The principal if it is an ingest token listing ``vehicle_id``."""
    require_role(principal, "ingest")
    if vehicle_id not in principal.vehicles:
        raise PermissionDeniedError(
            f"token {principal.name!r} may not send for vehicle {vehicle_id!r}"
        )
    return principal
