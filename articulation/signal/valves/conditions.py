"""Alarm-engine inputs of the valve diagnostics: policies and conditions per valve and fault.

Alarm ids ``valve_<side>.<kind>`` for the sides of :data:`.output.SIDES` and the kinds of
:data:`FAULT_KINDS`, for :mod:`articulation.signal.alarms`.
"""

from __future__ import annotations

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
    if rows.size == 0:
        return []
    # per (valve, kind), as Python lists: the value, whether the fault is the state, whether
    # it is observable (each row's numbers as the row-by-row reading gives them)
    columns = []
    for v, side in enumerate(SIDES):
        code = diag.state[rows, v]
        cmd = diag.setpoint_pa[rows, v]
        known = np.isfinite(cmd)
        values = {
            "stuck_open": diag.gain[rows, v],
            "stuck_closed": diag.closed_cusum_s[rows, v],
            "sluggish": diag.time_constant_s[rows, v],
            "drift": diag.offset_pa[rows, v],
        }
        observable = {
            "stuck_open": known & (cmd >= p.min_setpoint_open_pa),
            "stuck_closed": known & (cmd + p.closed_margin_pa < p.secondary_relief_pa),
        }
        for kind in FAULT_KINDS:
            active = code == int(_STATE_OF[kind])
            valid = active | observable[kind] if kind in observable else np.ones(rows.size, bool)
            columns.append(
                (
                    f"valve_{side}.{kind}",
                    _PRIORITY[kind],
                    np.asarray(values[kind], dtype=float).tolist(),
                    active.tolist(),
                    valid.tolist(),
                )
            )
    # one row's conditions in alarm-id order: with rows in time order that is the order of the
    # sort by (time, alarm id)
    columns.sort(key=lambda c: c[0])
    t = diag.t_s[rows]
    out = [
        Condition(aid, ti, act[i], val[i], prio, ok[i])
        for i, ti in enumerate(np.asarray(t, dtype=float).tolist())
        for aid, prio, val, act, ok in columns
    ]
    if not np.all(t[1:] > t[:-1]):
        out.sort(key=lambda c: (c.t_s, c.alarm_id))
    return out
