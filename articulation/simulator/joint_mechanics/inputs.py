"""Validation of the float series the joint's functions take: shape and finiteness."""

from __future__ import annotations

import math

import numpy as np

from articulation.errors import DimensionError, ParameterError


def _series(name: str, value, n_samples: int | None = None, n_cols: int | None = None):
    a = np.asarray(value, dtype=float)
    want_ndim = 1 if n_cols is None else 2
    if (
        a.ndim != want_ndim
        or (n_cols is not None and a.shape[1] != n_cols)
        or (n_samples is not None and a.shape[0] != n_samples)
    ):
        shape = "(n_samples,)" if n_cols is None else f"(n_samples, {n_cols})"
        raise DimensionError(
            f"{name} must have shape {shape} with n_samples="
            f"{n_samples if n_samples is not None else 'any'}, was {a.shape}"
        )
    # the sum of finite values is finite unless it overflows: one reduction, no boolean
    # temporary; the exact test only when the sum says "maybe"
    if not math.isfinite(float(np.add.reduce(a, axis=None))) and not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite")
    return a
