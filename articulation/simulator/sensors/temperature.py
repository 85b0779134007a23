"""The temperature argument of the sensor models and its reference.

A model takes the temperature of its package as None (the reference temperature), a
constant, an array at its samples or a coarse :class:`TemperatureTrace`; offsets and
sensitivities drift with ``T - T_ref``. The conversions here turn any of these forms into
that difference (knots for the compiled kernels, or values at the samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from articulation.errors import DataError, DimensionError
from articulation.simulator.sensors.validation import _check, _truth_vector

#: Datasheet reference temperature for offsets and sensitivities, degC.
REFERENCE_TEMPERATURE_DEGC = 25.0


@dataclass(frozen=True, slots=True, eq=False)
class TemperatureTrace:
    """A coarse temperature record (e.g. the 1 Hz package temperature), interpolated linearly.

    Parameters
    ----------
    t_s : ndarray, shape (m,)
        Increasing times, s.
    temperature_degc : ndarray, shape (m,)
        Temperature at ``t_s``, degC. Held constant outside the record.
    """

    t_s: np.ndarray
    temperature_degc: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        v = np.asarray(self.temperature_degc, dtype=np.float64)
        if t.ndim != 1 or t.shape != v.shape or t.shape[0] < 1:
            raise DimensionError(
                f"TemperatureTrace needs t_s and temperature_degc of equal shape (m,), m >= 1; "
                f"got {t.shape} and {v.shape}"
            )
        if t.shape[0] > 1 and not bool(np.all(np.diff(t) > 0.0)):
            raise DataError("TemperatureTrace.t_s must be strictly increasing")
        if not bool(np.all(np.isfinite(v))):
            raise DataError("TemperatureTrace.temperature_degc contains non-finite values")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "temperature_degc", v)


#: Accepted forms of a temperature argument: None (reference temperature), a constant in degC,
#: an array (n,) at the channel's samples in degC, or a TemperatureTrace.
TemperatureLike = TemperatureTrace | np.ndarray | float | None


def _temperature_knots(temperature_degc: TemperatureLike, t: np.ndarray, reference_degc: float):
    """(knot times, T - T_ref at the knots) for the compiled chain; empty arrays: no temperature."""
    if temperature_degc is None:
        return np.empty(0), np.empty(0)
    if isinstance(temperature_degc, TemperatureTrace):
        return temperature_degc.t_s, temperature_degc.temperature_degc - reference_degc
    if np.ndim(temperature_degc) == 0:
        value = float(temperature_degc)
        _check(math.isfinite(value), f"temperature_degc must be finite, was {value}")
        return np.zeros(1), np.array([value - reference_degc])
    temp = _truth_vector(temperature_degc, t.shape[0], "temperature_degc")
    return t, temp - reference_degc


def _temperature_delta(temperature_degc: TemperatureLike, t: np.ndarray, reference_degc: float):
    """T - T_ref at the samples ``t``, shape (n,); an empty array when no temperature is given."""
    knots_t, knots_dt = _temperature_knots(temperature_degc, t, reference_degc)
    if knots_t.shape[0] == 0:
        return knots_dt
    if knots_t is t:
        return knots_dt
    return np.interp(t, knots_t, knots_dt)
