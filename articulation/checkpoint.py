"""Serialising a state dict (nested dicts/lists of scalars, strings and numpy arrays) to bytes.

Used for monitor checkpoints in the service store: no pickle (a checkpoint is data, never
code), NaN and infinities preserved, arrays bit-exact. Format: a ``.npz`` archive holding every
array under a generated key plus one JSON document with the structure.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np

from articulation.errors import DataError

_ARRAY = "__ndarray__"
_FLOAT = "__float__"


def _encode(obj, arrays: dict):
    if isinstance(obj, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = obj
        return {_ARRAY: key}
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else {_FLOAT: repr(f)}
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, dict):
        for k in obj:
            if not isinstance(k, str):
                raise DataError(f"checkpoint keys must be strings, found {k!r}")
        return {k: _encode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, arrays) for v in obj]
    if obj is None or isinstance(obj, (str, int, bool)):
        return obj
    raise DataError(f"cannot checkpoint a value of type {type(obj).__name__}")


def _decode(obj, arrays):
    if isinstance(obj, dict):
        if set(obj) == {_ARRAY}:
            return arrays[obj[_ARRAY]]
        if set(obj) == {_FLOAT}:
            return float(obj[_FLOAT])
        return {k: _decode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    return obj


def dumps(state: dict) -> bytes:
    """Encode ``state`` to bytes (tuples come back as lists)."""
    arrays: dict[str, np.ndarray] = {}
    doc = json.dumps(_encode(state, arrays), allow_nan=False)
    buf = io.BytesIO()
    np.savez(buf, __doc__=np.frombuffer(doc.encode(), dtype=np.uint8), **arrays)
    return buf.getvalue()


def loads(data: bytes) -> dict:
    """Decode bytes written by :func:`dumps`."""
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files if k != "__doc__"}
            doc = json.loads(f["__doc__"].tobytes().decode())
    except (OSError, ValueError, KeyError) as exc:
        raise DataError(f"not a checkpoint: {exc}") from None
    return _decode(doc, arrays)
