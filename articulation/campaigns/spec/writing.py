"""A spec document written back as TOML (stdlib tomllib only reads; tomli-w writes)."""

from __future__ import annotations

import math

import tomli_w

from articulation.errors import ConfigError


def _check_finite(doc) -> None:
    """TOML has inf and nan, but a spec never needs them: a non-finite value is a mistake."""
    if isinstance(doc, dict):
        for v in doc.values():
            _check_finite(v)
    elif isinstance(doc, list | tuple):
        for v in doc:
            _check_finite(v)
    elif isinstance(doc, float) and not math.isfinite(doc):
        raise ConfigError(f"a spec value must be finite, was {doc!r}")


def dump_toml(doc: dict) -> str:
    """A spec document (tables of scalars and lists; arrays of tables) as TOML text that
    :func:`tomllib.loads` reads back equal (tomli-w: TOML 1.0 string escaping and quoting of
    keys done right)."""
    _check_finite(doc)
    try:
        return tomli_w.dumps(doc)
    except TypeError as exc:
        raise ConfigError(f"cannot write the spec to TOML: {exc}") from None
