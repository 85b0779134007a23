"""Plain JSON data from Python/numpy values: the one converter the CLI, the campaigns and the
service share (JSON has no NaN or infinity, and no numpy types)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["json_ready"]


def json_ready(obj):
    """Plain JSON data: numpy scalars and arrays to Python, tuples to lists, dict keys to str,
    non-finite floats to None; anything else is returned as it is."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj
