"""The API tokens' records: only each token's SHA-256 is stored, with its name, role, vehicles
and whether it is revoked (:mod:`articulation.service.auth` creates and checks tokens)."""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass

from articulation.errors import DataError
from articulation.service.store.connection import Connections

__all__ = ["TokenRecord", "TokenTable"]

_TOKEN_COLS = "token_sha256, name, role, vehicles_json, created_unix_s, revoked"


@dataclass(frozen=True, slots=True)
class TokenRecord:
    """A stored API token (only its SHA-256 is kept)."""

    token_sha256: str
    name: str
    role: str
    vehicles: tuple[str, ...]
    created_unix_s: float
    revoked: bool


def _token_record(row) -> TokenRecord:
    h, name, role, vehicles, created, revoked = row
    return TokenRecord(h, name, role, tuple(json.loads(vehicles)), created, bool(revoked))


class TokenTable(Connections):
    """The ``tokens`` table (methods of :class:`~articulation.service.store.Store`)."""

    def add_token(self, token_sha256: str, name: str, role: str, vehicles: Sequence[str]) -> None:
        """Store a token hash; DataError if the name or the hash is taken."""
        try:
            with self._transaction() as con:
                con.execute(
                    "INSERT INTO tokens VALUES (?, ?, ?, ?, ?, 0)",
                    (token_sha256, name, role, json.dumps(list(vehicles)), time.time()),
                )
        except self._integrity_error:
            raise DataError(f"a token named {name!r} already exists") from None

    def token(self, token_sha256: str) -> TokenRecord | None:
        """The token with this hash (revoked ones included), or None."""
        row = (
            self._r()
            .execute(f"SELECT {_TOKEN_COLS} FROM tokens WHERE token_sha256=?", (token_sha256,))
            .fetchone()
        )
        return _token_record(row) if row else None

    def tokens(self) -> list[TokenRecord]:
        """Every token, by name."""
        rows = self._r().execute(f"SELECT {_TOKEN_COLS} FROM tokens ORDER BY name")
        return [_token_record(r) for r in rows]

    def revoke_token(self, name: str) -> bool:
        """Revoke a token by name; False if there is none of that name."""
        with self._transaction() as con:
            return con.execute("UPDATE tokens SET revoked=1 WHERE name=?", (name,)).rowcount == 1
