"""Checks shared by the sensor models: parameter fields, time vectors, truth arrays.

Each raises the project's errors (:mod:`articulation.errors`) with the offending name and
value: ``ParameterError`` for a parameter, ``DimensionError`` for a shape, ``DataError`` for
a value an array must not hold.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from articulation.errors import DataError, DimensionError, ParameterError


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ParameterError(message)


def _nonneg(owner: object, *names: str) -> None:
    for name in names:
        v = getattr(owner, name)
        _check(
            math.isfinite(v) and v >= 0.0,
            f"{type(owner).__name__}.{name} must be finite and >= 0, was {v}",
        )


def _positive(owner: object, *names: str) -> None:
    for name in names:
        v = getattr(owner, name)
        _check(
            math.isfinite(v) and v > 0.0,
            f"{type(owner).__name__}.{name} must be finite and > 0, was {v}",
        )


def _time_vector(t_s: np.ndarray, name: str = "t_s") -> np.ndarray:
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1:
        raise DimensionError(f"{name} must have shape (n_samples,), has shape {t.shape}")
    return t


def _rate_hz(t: np.ndarray, fs_hz: float | None) -> float:
    """Sample rate of a uniform time vector (or the given one, checked)."""
    if fs_hz is not None:
        _check(math.isfinite(fs_hz) and fs_hz > 0.0, f"fs_hz must be positive, was {fs_hz}")
        return float(fs_hz)
    if t.shape[0] < 2:
        raise DimensionError("t_s needs at least 2 samples to infer the rate; pass fs_hz")
    span = float(t[-1] - t[0])
    if not span > 0.0:
        raise DataError(f"t_s must increase, runs from {t[0]} to {t[-1]}")
    fs = (t.shape[0] - 1) / span
    if abs((t[1] - t[0]) * fs - 1.0) > 1e-6:
        raise DataError("t_s is not uniformly spaced; pass fs_hz for the nominal rate")
    return fs


def _truth_matrix(truth: np.ndarray, n: int, n_axes: int, name: str) -> np.ndarray:
    x = np.asarray(truth, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape != (n, n_axes):
        raise DimensionError(
            f"{name} must have shape ({n},) or ({n}, {n_axes}) to match t_s and the instance, "
            f"has shape {np.shape(truth)}"
        )
    if not math.isfinite(float(np.add.reduce(x, axis=None))):
        raise DataError(f"{name} contains non-finite values")
    return x


def _truth_vector(truth: npt.ArrayLike, n: int, name: str) -> np.ndarray:
    x = np.asarray(truth, dtype=np.float64)
    if x.shape != (n,):
        raise DimensionError(f"{name} must have shape ({n},) to match t_s, has shape {x.shape}")
    if not math.isfinite(float(np.add.reduce(x))):
        raise DataError(f"{name} contains non-finite values")
    return x
