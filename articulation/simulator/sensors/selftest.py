"""Self-test of the MEMS sensors (paper section 4: they "have their own self-test
functionality"): the commanded windows and the output shift they produce."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from articulation.simulator.sensors.validation import _check, _time_vector


@dataclass(frozen=True, slots=True)
class SelfTest:
    """A commanded self-test schedule and the output shift it produces.

    Parameters
    ----------
    windows_s : tuple of (float, float)
        Intervals ``[start, stop)`` during which the self-test is commanded, s.
    shift : float
        Output shift of a healthy sensor while commanded, channel unit (m/s^2 for
        accelerometers), added on every axis. A sensor with a failed self-test shows no shift
        (fault ``sensor_selftest_fail`` in :mod:`articulation.simulator.faults`).
    """

    windows_s: tuple[tuple[float, float], ...]
    shift: float

    def __post_init__(self) -> None:
        for w in self.windows_s:
            _check(
                len(w) == 2 and math.isfinite(w[0]) and math.isfinite(w[1]) and w[1] > w[0],
                f"SelfTest.windows_s entries must be (start_s, stop_s) with stop > start, got {w}",
            )
        _check(math.isfinite(self.shift), f"SelfTest.shift must be finite, was {self.shift}")


def self_test_mask(t_s: np.ndarray, windows_s: Iterable[tuple[float, float]]) -> np.ndarray:
    """Boolean mask, shape (n,), True where ``t_s`` lies in one of the windows ``[start, stop)``."""
    t = _time_vector(t_s)
    mask = np.zeros(t.shape[0], dtype=bool)
    for start, stop in windows_s:
        i0, i1 = np.searchsorted(t, (start, stop), side="left")
        mask[i0:i1] = True
    return mask


def _self_test_extra(t: np.ndarray, k: int, self_test: SelfTest | None) -> np.ndarray | None:
    """Additive (n, k) self-test shift, or None when no self-test is commanded."""
    if self_test is None or not self_test.windows_s:
        return None
    extra = np.zeros((t.shape[0], k))
    extra[self_test_mask(t, self_test.windows_s)] = self_test.shift
    return extra
