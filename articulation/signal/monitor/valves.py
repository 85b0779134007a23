"""Wiring of the valve diagnostics (:mod:`~articulation.signal.valves`).

Of each batch's diagnosis rows the monitor keeps the valves' identified parameters as
indicators, their states as series for the live view and each valve's last row
(:class:`ValveRecord`), from which the health reports it. The live view also gets each
damper's pressure difference and its valve's set point as they came.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from articulation.batches import Batch
from articulation.layout import (
    DAMPER_SIDES,
    Layout,
    damper_series,
    pressure_channel_id,
    setpoint_channel_id,
    valve_state_series,
)
from articulation.signal.monitor.blocks import channel_samples
from articulation.signal.reports import IndicatorSeries
from articulation.signal.valves import SIDES, ValveDiagnostics, ValveState

#: The identified parameters of a valve (:class:`~articulation.signal.valves.ValveDiagnostics`
#: attributes) and their units.
VALVE_PARAMETERS = (("gain", "-"), ("offset_pa", "Pa"), ("time_constant_s", "s"))


def _finite(x: float | None) -> float:
    """The float; NaN when absent (a checkpoint of before the typed record) or not finite."""
    if x is None:
        return math.nan
    x = float(x)
    return x if math.isfinite(x) else math.nan


@dataclass(frozen=True)
class ValveRecord:
    """The last diagnosis row of one valve.

    Attributes
    ----------
    t_s : float
        Time of the row, s.
    state : ValveState
    gain : float
        Pressure gain, - (NaN while not identified).
    offset_pa : float
        Set-point drift, Pa (NaN while not identified).
    time_constant_s : float
        First-order lag, s (NaN while not identified).
    setpoint_pa : float
        Commanded set point, Pa (NaN when unknown).
    verified : bool
        Seen regulating correctly at a command >= D1.
    """

    t_s: float
    state: ValveState
    gain: float
    offset_pa: float
    time_constant_s: float
    setpoint_pa: float
    verified: bool

    def state_dict(self) -> dict:
        """Plain data (the state by value, unknown numbers NaN)."""
        return {
            "t_s": self.t_s,
            "state": int(self.state),
            "gain": self.gain,
            "offset_pa": self.offset_pa,
            "time_constant_s": self.time_constant_s,
            "setpoint_pa": self.setpoint_pa,
            "verified": self.verified,
        }

    @classmethod
    def from_state_dict(cls, d: Mapping) -> ValveRecord:
        """The record of :meth:`state_dict`, or of an older checkpoint (which kept None for a
        parameter not identified)."""
        return cls(
            float(d["t_s"]),
            ValveState(int(d["state"])),
            _finite(d["gain"]),
            _finite(d["offset_pa"]),
            _finite(d["time_constant_s"]),
            _finite(d["setpoint_pa"]),
            bool(d["verified"]),
        )


def valve_records(diag: ValveDiagnostics) -> dict[str, ValveRecord]:
    """Each valve's last row of ``diag`` (``len(diag) > 0``), by side."""
    return {
        side: ValveRecord(
            float(diag.t_s[-1]),
            ValveState(int(diag.state[-1, v])),
            _finite(diag.gain[-1, v]),
            _finite(diag.offset_pa[-1, v]),
            _finite(diag.time_constant_s[-1, v]),
            _finite(diag.setpoint_pa[-1, v]),
            bool(diag.verified[-1, v]),
        )
        for v, side in enumerate(SIDES)
    }


def valve_indicators(diag: ValveDiagnostics) -> list[IndicatorSeries]:
    """The identified parameters (``valve_<side>.gain``, ``.offset_pa``, ``.time_constant_s``)
    of each valve that has any, valid where identified."""
    out = []
    for v, side in enumerate(SIDES):
        for name, unit in VALVE_PARAMETERS:
            values = getattr(diag, name)[:, v]
            ok = np.isfinite(values)
            if ok.any():
                out.append(IndicatorSeries(f"valve_{side}.{name}", unit, diag.t_s, values, ok))
    return out


def valve_series(diag: ValveDiagnostics) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The valves' diagnosed states as levels for the live view (``valve/<side>/state``)."""
    return {
        valve_state_series(side): (diag.t_s, diag.state[:, v].astype(float))
        for v, side in enumerate(SIDES)
    }


def damper_raw_series(batch: Batch, layout: Layout) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each damper's pressure difference (chamber 2 - chamber 1) and its valve's set point,
    Pa, as the batch holds them (``pressure/<side>/dp``, ``pressure/<side>/setpoint``)."""
    series = {}
    for side in DAMPER_SIDES:
        t1, p1, _ = channel_samples(batch, layout, pressure_channel_id(side, 1))
        _, p2, _ = channel_samples(batch, layout, pressure_channel_id(side, 2))
        n = min(p1.size, p2.size)
        if n:
            series[damper_series(side, "dp")] = (t1[:n], p2[:n] - p1[:n])
        ts, sp, _ = channel_samples(batch, layout, setpoint_channel_id(side))
        if sp.size:
            series[damper_series(side, "setpoint")] = (ts, sp)
    return series
