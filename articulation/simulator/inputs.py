"""Time-varying inputs of a run, compiled for the integration kernel.

A :class:`Profile` is a piecewise function of time built from linear ramps and single sine
periods (the trapezoidal and sinusoidal steer inputs of spec section 10, speed set-point
profiles of city routes). Emergency flags (spec 11.1) and valve faults become small row tables.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from articulation.errors import ParameterError
from articulation.simulator.integrators import (
    VF_DRIFT,
    VF_SLUGGISH,
    VF_STUCK_CLOSED,
    VF_STUCK_OPEN,
)

_LINEAR, _SINE = 0.0, 1.0


@dataclass(frozen=True, slots=True)
class Profile:
    """A piecewise profile: rows ``[t0_s, t1_s, kind, a, b]`` (see ``integrators.profile_eval``)."""

    rows: tuple[tuple[float, float, float, float, float], ...]

    def __post_init__(self) -> None:
        if not self.rows:
            raise ParameterError("a profile needs at least one segment")
        for i, (t0, t1, _kind, a, b) in enumerate(self.rows):
            if not (math.isfinite(t0) and math.isfinite(a) and math.isfinite(b)):
                raise ParameterError(f"profile segment {i} has a non-finite value: {self.rows[i]}")
            if not t1 > t0:
                raise ParameterError(f"profile segment {i} must have t1 > t0, was {t0}..{t1}")
            if i and t0 < self.rows[i - 1][1] - 1e-12:
                raise ParameterError(
                    f"profile segment {i} starts at {t0} s, before the "
                    f"previous one ends ({self.rows[i - 1][1]} s)"
                )

    def array(self) -> np.ndarray:
        """The kernel's row table, shape (n_segments, 5)."""
        return np.array(self.rows, dtype=float)

    def __call__(self, t_s):
        """Profile value at time(s) ``t_s`` (s), vectorised; same shape as ``t_s``."""
        from articulation.simulator.integrators import profile_eval

        seg = self.array()
        t = np.asarray(t_s, dtype=float)
        return np.vectorize(lambda tt: profile_eval(seg, tt)[0])(t)

    def then(self, other: Profile) -> Profile:
        """This profile followed by ``other`` (whose times are absolute)."""
        return Profile(self.rows + other.rows)


def constant(value: float, t0_s: float = 0.0, t1_s: float = 1e9) -> Profile:
    """A constant profile (any unit)."""
    return Profile(((t0_s, t1_s, _LINEAR, value, value),))


def trapezoid(amplitude: float, t_start_s: float, ramp_s: float, hold_s: float) -> Profile:
    """Trapezoidal steer of spec 10.1: ramp up, hold, ramp down; 0 before and after."""
    if ramp_s <= 0 or hold_s < 0:
        raise ParameterError(f"ramp_s must be > 0 and hold_s >= 0, were {ramp_s}, {hold_s}")
    t1 = t_start_s + ramp_s
    t2 = t1 + hold_s
    t3 = t2 + ramp_s
    rows = [(t_start_s, t1, _LINEAR, 0.0, amplitude)]
    if hold_s > 0:
        rows.append((t1, t2, _LINEAR, amplitude, amplitude))
    rows.append((t2, t3, _LINEAR, amplitude, 0.0))
    return Profile(tuple(rows))


def sine_period(amplitude: float, t_start_s: float, period_s: float) -> Profile:
    """One sine period ``A sin(2 pi (t - t0)/T)`` of spec 10.2; 0 before and after."""
    if period_s <= 0:
        raise ParameterError(f"period_s must be positive, was {period_s}")
    return Profile(((t_start_s, t_start_s + period_s, _SINE, amplitude, 0.0),))


@dataclass(frozen=True, slots=True)
class EmergencyInput:
    """An external emergency flag over [t_start_s, t_end_s): collision, wheel slip, joint fault."""

    cause: str  # "collision" | "wheel_slip" | "joint_fault"
    t_start_s: float
    t_end_s: float = math.inf

    _BITS = {"collision": 1, "wheel_slip": 2, "joint_fault": 4}

    def __post_init__(self) -> None:
        if self.cause not in self._BITS:
            raise ParameterError(
                f"emergency cause must be one of {sorted(self._BITS)}, was {self.cause!r}"
            )
        if not self.t_end_s > self.t_start_s:
            raise ParameterError("emergency t_end_s must be after t_start_s")


def emergency_table(inputs: Iterable[EmergencyInput]) -> np.ndarray:
    """Kernel table of external emergency flags, shape (n, 3): [t0_s, t1_s, bits]."""
    rows = [(e.t_start_s, e.t_end_s, float(EmergencyInput._BITS[e.cause])) for e in inputs]
    return np.array(rows, dtype=float).reshape(-1, 3)


_VALVE_KINDS = {
    "valve_stuck_open": VF_STUCK_OPEN,
    "valve_stuck_closed": VF_STUCK_CLOSED,
    "valve_sluggish": VF_SLUGGISH,
    "valve_setpoint_drift": VF_DRIFT,
}
_VALVES = {"valve_left": 0, "valve_right": 1}


def valve_fault_table(faults: Iterable) -> np.ndarray:
    """Kernel table of the valve faults among ``faults``, shape (n, 7).

    Accepts fault objects with ``kind``, ``target``, ``onset_s``, ``severity``,
    ``wear_rate_per_s``, ``duration_s`` and ``max_severity`` (see
    :class:`articulation.simulator.faults.Fault`); other kinds are ignored here (they act on
    the joint mechanics or the sensors). Severity units: stuck-open opening fraction (-),
    sluggish time constant (s), set-point drift (Pa); stuck-closed: any non-zero value.
    """
    rows = []
    for f in faults:
        kind = str(getattr(f.kind, "value", f.kind))
        if kind not in _VALVE_KINDS:
            continue
        if f.target not in _VALVES:
            raise ParameterError(
                f"valve fault target must be one of {sorted(_VALVES)}, was {f.target!r}"
            )
        end = math.inf if f.duration_s is None else f.onset_s + f.duration_s
        cap = math.inf if f.max_severity is None else f.max_severity
        rows.append(
            (
                _VALVES[f.target],
                _VALVE_KINDS[kind],
                f.onset_s,
                f.severity,
                f.wear_rate_per_s,
                cap,
                end,
            )
        )
    return np.array(rows, dtype=float).reshape(-1, 7)
