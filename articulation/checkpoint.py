"""Serialising a state dict (nested dicts/lists of scalars, strings and numpy arrays) to bytes.

Used for monitor checkpoints in the service store, once per ingested batch: no pickle (a
checkpoint is data, never code), NaN and infinities preserved, arrays bit-exact. Format: a magic
tag, the length of a JSON document describing the structure (arrays as dtype, shape and offset),
the document, then every array's raw bytes back to back. One buffer instead of an archive of
members keeps the cost per array to a memory copy (an ``.npz`` member costs about 0.1 ms).
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np

from articulation.errors import DataError

_ARRAY = "__ndarray__"
_FLOAT = "__float__"


_MAGIC = b"ARTCKPT1"


def _encode(obj, arrays: list):
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in "biufc":
            raise DataError(f"cannot checkpoint an array of dtype {obj.dtype}")
        arrays.append(np.ascontiguousarray(obj))
        return {_ARRAY: [len(arrays) - 1, obj.dtype.str, list(obj.shape)]}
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
            index, dtype, shape = obj[_ARRAY]
            return arrays[index](dtype, shape)
        if set(obj) == {_FLOAT}:
            return float(obj[_FLOAT])
        return {k: _decode(v, arrays) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, arrays) for v in obj]
    return obj


def dumps(state: dict) -> bytes:
    """Encode ``state`` to bytes (tuples come back as lists)."""
    arrays: list[np.ndarray] = []
    tree = _encode(state, arrays)
    offsets, pos = [], 0
    for arr in arrays:
        offsets.append(pos)
        pos += arr.nbytes
    doc = json.dumps({"tree": tree, "offsets": offsets}, allow_nan=False).encode()
    return b"".join([_MAGIC, struct.pack("<Q", len(doc)), doc, *(arr.tobytes() for arr in arrays)])


def loads(data: bytes) -> dict:
    """Decode bytes written by :func:`dumps`."""
    data = bytes(data)
    if not data.startswith(_MAGIC) or len(data) < len(_MAGIC) + 8:
        raise DataError("not a checkpoint: the magic tag is missing")
    (n,) = struct.unpack_from("<Q", data, len(_MAGIC))
    start = len(_MAGIC) + 8
    try:
        doc = json.loads(data[start : start + n].decode())
        offsets = doc["offsets"]
    except (ValueError, KeyError, UnicodeDecodeError) as exc:
        raise DataError(f"not a checkpoint: {exc}") from None
    base = start + n

    def reader(i):
        def make(dtype, shape):
            dt = np.dtype(dtype)
            count = int(np.prod(shape)) if shape else 1
            begin = base + offsets[i]
            if begin + count * dt.itemsize > len(data):
                raise DataError("not a checkpoint: an array runs past the end")
            return np.frombuffer(data, dtype=dt, count=count, offset=begin).reshape(shape).copy()

        return make

    return _decode(doc["tree"], [reader(i) for i in range(len(offsets))])
