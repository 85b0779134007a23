"""Alarm-engine inputs of the valve diagnostics: policies and conditions per valve and fault.

Alarm ids ``valve_<side>.<kind>`` for the sides of :data:`.output.SIDES` and the kinds of
:data:`FAULT_KINDS`, for :mod:`articulation.signal.alarms`.
"""

from __future__ import annotations

import math

import numpy as np

from articulation.signal.alarms import AlarmPolicy, Condition, Priority
from articulation.signal.health import Direction
from articulation.signal.valves.output import SIDES, ValveDiagnostics, ValveState
from articulation.signal.valves.params import ValveDiagnosticsParams

#: Fault kinds with an alarm each (``valve_<side>.<kind>``).
FAULT_KINDS = ("stuck_open", "stuck_closed", "sluggish", "drift")

_PRIORITY = {
    "stuck_open": Priority.CRITICAL,
    "stuck_closed": Priority.HIGH,
    "sluggish": Priority.MEDIUM,
    "drift": Priority.MEDIUM,
}
_STATE_OF = {
    "stuck_open": ValveState.STUCK_OPEN,
    "stuck_closed": ValveState.STUCK_CLOSED,
    "sluggish": ValveState.SLUGGISH,
    "drift": ValveState.DRIFT,
}


def valve_alarm_policies() -> dict[str, AlarmPolicy]:
    """Alarm policies for :func:`valve_conditions`' ids ``valve_<side>.<kind>``.

    The detector's evidence counters already confirm and clear with hysteresis, so no delays
    and no deadband are added; ``stuck_open`` watches a falling value (the pressure gain).
    """
    pol = {}
    for side in SIDES:
        for kind in FAULT_KINDS:
            direction = Direction.FALLING if kind == "stuck_open" else Direction.RISING
            pol[f"valve_{side}.{kind}"] = AlarmPolicy(direction=direction, deadband_fraction=0.0)
    return pol


def valve_conditions(
    diag: ValveDiagnostics, params: ValveDiagnosticsParams | None = None
) -> list[Condition]:
    """Conditions for the alarm engine, one per valve and fault kind every condition period.

    Alarm ids ``valve_<side>.<kind>`` with kind in :data:`FAULT_KINDS`; priorities: stuck open
    CRITICAL (loss of damping), stuck closed HIGH, sluggish and drift MEDIUM. ``value`` is the
    indicator of the kind (pressure gain, -; evidence counter, s; time constant, s; offset,
    Pa). A stuck-open or stuck-closed condition is ``valid`` only where that fault is
    observable (command >= ``min_setpoint_open_pa``, resp. command + margin below the secondary
    relief) or already active, so the alarm is suppressed by design elsewhere.

    Parameters
    ----------
    diag : ValveDiagnostics
    params : ValveDiagnosticsParams, optional
        The parameters the diagnostics ran with (for the condition grid and observability).

    Returns
    -------
    list of Condition
        Sorted by (time, alarm id).
    """
    p = params or ValveDiagnosticsParams()
    k = np.rint(diag.t_s / p.output_period_s).astype(np.int64)
    every = int(round(p.condition_period_s / p.output_period_s))
    rows = np.flatnonzero(k % every == 0)
    out = []
    for r in rows.tolist():
        t = float(diag.t_s[r])
        for v, side in enumerate(SIDES):
            code = int(diag.state[r, v])
            cmd = float(diag.setpoint_pa[r, v])
            known = math.isfinite(cmd)
            values = {
                "stuck_open": float(diag.gain[r, v]),
                "stuck_closed": float(diag.closed_cusum_s[r, v]),
                "sluggish": float(diag.time_constant_s[r, v]),
                "drift": float(diag.offset_pa[r, v]),
            }
            observable = {
                "stuck_open": known and cmd >= p.min_setpoint_open_pa,
                "stuck_closed": known and cmd + p.closed_margin_pa < p.secondary_relief_pa,
                "sluggish": True,
                "drift": True,
            }
            for kind in FAULT_KINDS:
                active = code == _STATE_OF[kind]
                out.append(
                    Condition(
                        f"valve_{side}.{kind}",
                        t,
                        active,
                        values[kind],
                        _PRIORITY[kind],
                        bool(active or observable[kind]),
                    )
                )
    out.sort(key=lambda c: (c.t_s, c.alarm_id))
    return out
