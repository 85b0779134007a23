"""Plain JSON data from Python/numpy values: the one converter the CLI, the campaigns and the
service share (JSON has no NaN or infinity, and no numpy types).

JSON cannot carry a non-finite float, so every caller says what one means where it converts:
``nonfinite="null"`` where NaN or inf is data (an unknown value in a stored health, a journal
entry's open ``until_s``; the amplitude ratio inf of a run that reached the end stop, whose
``oscillation`` "grows" then tells it from the ratio null of "none"), ``nonfinite="error"``
where it would be a bug (a :class:`ValueError` naming where it was).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

__all__ = ["json_ready"]

NonFinite = Literal["null", "error"]


class _NonFiniteFound(ValueError):
    """A non-finite float under ``nonfinite="error"``; ``path`` grows as it unwinds."""

    def __init__(self, value: float) -> None:
        super().__init__(value)
        self.value = value
        self.path: list[str] = []


def json_ready(obj, *, nonfinite: NonFinite):
    """Plain JSON data: numpy scalars and arrays to Python, tuples to lists, dict keys to str;
    anything else is returned as it is.

    Parameters
    ----------
    obj : object
    nonfinite : {"null", "error"}
        What a NaN or infinite float becomes: ``None`` (JSON null), or a :class:`ValueError`
        naming its place, e.g. ``/run/wall_s``.
    """
    if nonfinite not in ("null", "error"):
        raise ValueError(f"nonfinite must be 'null' or 'error', was {nonfinite!r}")
    try:
        return _convert(obj, nonfinite == "null")
    except _NonFiniteFound as exc:
        where = "/" + "/".join(reversed(exc.path))
        raise ValueError(
            f"non-finite float {exc.value!r} at {where} has no JSON form (nonfinite='error')"
        ) from None


def _convert(obj, null: bool):
    if isinstance(obj, dict):
        out = {}
        for k, v in obj.items():
            try:
                out[str(k)] = _convert(v, null)
            except _NonFiniteFound as exc:
                exc.path.append(str(k))
                raise
        return out
    if isinstance(obj, (list, tuple)):
        items = []
        for i, v in enumerate(obj):
            try:
                items.append(_convert(v, null))
            except _NonFiniteFound as exc:
                exc.path.append(str(i))
                raise
        return items
    if isinstance(obj, np.ndarray):
        return _convert(obj.tolist(), null)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        if math.isfinite(f):
            return f
        if null:
            return None
        raise _NonFiniteFound(f)
    return obj
