"""The JSON documents of the monitor's results, as the REST answers and the store carry them.

The library hands out frozen, typed results (:mod:`articulation.signal.reports`, issue 15,
item 3); the service builds its documents from them here, one pure function per result:

* :func:`health_document` -- a :class:`~articulation.signal.reports.HealthReport`: the stored
  health (``GET /v1/vehicles/{id}/health``, its snapshots, the alarm commands' health);
* :func:`angle_document` -- a :class:`~articulation.signal.reports.FusedAngleReading` or its
  absence (``GET /v1/vehicles/{id}/angle``);
* :func:`indicator_document` -- an :class:`~articulation.signal.reports.IndicatorSeries`, as
  :class:`~articulation.service.store.BatchCommit` takes an update's indicators;
* :func:`depot_check_document` -- a :class:`~articulation.signal.depot_check.DepotCheckResult`
  (``POST /v1/vehicles/{id}/depot-checks``, the stored check), and :func:`stop_reading` the
  reference reading back from its stop entry.

States become their lower-case names, the trend and the remaining life hours. In the health an
unknown number (NaN) is already None; the angle and the indicator series keep their floats and
arrays as they are, and the caller's :func:`~articulation.jsondata.json_ready` says what a NaN
becomes there (``nonfinite="null"`` in the store).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from articulation.units import S_PER_H

if TYPE_CHECKING:
    from articulation.signal.depot_check import DepotCheckResult, StopReading
    from articulation.signal.reports import (
        BaselineProgress,
        Commissioning,
        ComponentHealth,
        FailureModeHealth,
        FusedAngleReading,
        HealthReport,
        IndicatorHealth,
        IndicatorSeries,
    )

__all__ = [
    "angle_document",
    "depot_check_document",
    "health_document",
    "indicator_document",
    "stop_reading",
]


def _num(x: float | None) -> float | None:
    """A float for JSON: None when absent or not finite."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def health_document(report: HealthReport) -> dict[str, Any]:
    """The health document of one vehicle (the schema's ``HealthOut``).

    Parameters
    ----------
    report : HealthReport
        ``VehicleMonitor.health()``.

    Returns
    -------
    dict
        ``vehicle_id``, ``t_s`` (s or None), ``commissioning`` (``state`` ``teach_in`` or
        ``commissioned``, ``since_s``, ``indicators``: by name the teach-in's ``component``,
        ``complete``, ``samples`` against ``samples_needed`` and ``min_samples``,
        ``elapsed_s`` against ``duration_s`` (None: no time limit), ``ends_by`` (``samples``
        or ``duration``), ``t_learnt_s``, and ``periods`` of driving spanned against
        ``periods_needed``), ``components`` (by id: ``kind``, ``state``,
        ``event_state``, ``failure_modes``, a valve's ``diagnosis``, ``indicators`` with
        ``limits``, ``trend_per_h`` (indicator unit per h) and ``rul_h`` (``p5``, ``p50``,
        ``p95``, h), a sensor's ``fault``), ``emergency`` and ``overall`` (the worst known
        component state, ``stop`` in an emergency: :attr:`HealthReport.overall`); plain JSON
        data, None where a number is not known.
    """
    return {
        "vehicle_id": report.vehicle_id,
        "t_s": _num(report.t_s),
        "commissioning": _commissioning(report.commissioning),
        "components": {cid: _component(c) for cid, c in report.components.items()},
        "emergency": bool(report.emergency),
        "overall": report.overall.label,
    }


def _commissioning(c: Commissioning) -> dict[str, Any]:
    return {
        "state": c.state.value,
        "since_s": _num(c.since_s),
        "indicators": {name: _progress(p) for name, p in c.indicators.items()},
    }


def _progress(p: BaselineProgress) -> dict[str, Any]:
    return {
        "component": p.component,
        "complete": bool(p.complete),
        "samples": int(p.samples),
        "samples_needed": int(p.samples_needed),
        "min_samples": int(p.min_samples),
        "elapsed_s": _num(p.elapsed_s),
        "duration_s": _num(p.duration_s),
        "ends_by": None if p.ends_by is None else p.ends_by.value,
        "t_learnt_s": _num(p.t_learnt_s),
        "periods": int(p.periods),
        "periods_needed": int(p.periods_needed),
    }


def _component(c: ComponentHealth) -> dict[str, Any]:
    # imported here: the reports pull in the signal package (scipy), which the service's
    # modules must not need at import (the monitor is imported on first use, fleet.py)
    from articulation.signal.reports import SensorHealth, ValveHealth

    doc: dict[str, Any] = {
        "kind": c.kind,
        "state": c.state.label,
        "event_state": _num(c.event_state),
        "failure_modes": {name: _failure_mode(fm) for name, fm in c.failure_modes.items()},
    }
    if isinstance(c, ValveHealth):
        doc["diagnosis"] = c.diagnosis.name.lower()
    doc["indicators"] = [_indicator(i) for i in c.indicators]
    if isinstance(c, SensorHealth):
        f = c.fault
        doc["fault"] = f if f is None or isinstance(f, str) else f.name.lower()
    return doc


def _failure_mode(fm: FailureModeHealth) -> dict[str, Any]:
    return {
        "state": fm.state.label,
        "event_state": _num(fm.event_state),
        "threshold_met": {level: bool(met) for level, met in fm.threshold_met.items()},
    }


def _indicator(i: IndicatorHealth) -> dict[str, Any]:
    lim, rul = i.limits, i.rul
    return {
        "name": i.name,
        "unit": i.unit,
        "value": _num(i.value),
        "t_s": _num(i.t_s),
        "valid": bool(i.valid),
        "limits": {}
        if lim is None
        else {
            "warning": _num(lim.warning),
            "action": _num(lim.action),
            "stop": _num(lim.stop),
            "cap": _num(lim.cap),
        },
        "trend_per_h": None if i.trend_per_s is None else _num(i.trend_per_s * S_PER_H),
        "rul_h": None
        if rul is None
        else {
            "p5": _num(rul.p05_s / S_PER_H),
            "p50": _num(rul.p50_s / S_PER_H),
            "p95": _num(rul.p95_s / S_PER_H),
        },
    }


def angle_document(reading: FusedAngleReading | None) -> dict[str, Any]:
    """The fused-angle document (the schema's ``AngleOut`` and the fusion's verdicts).

    Parameters
    ----------
    reading : FusedAngleReading or None
        ``VehicleMonitor.fused_angle()``; None (no fused estimate yet) gives nulls and the
        states ``unknown``.

    Returns
    -------
    dict
        ``t_s`` (s), ``angle_rad``, ``sigma_rad`` (rad), ``rate_radps`` (rad/s),
        ``trusted_sources``, ``primary_status``, ``primary_fault``, ``gyro_status``,
        ``gyro_fault``, ``gyro_units`` (lower-case names); floats as they are.
    """
    if reading is None:
        return {
            "t_s": None,
            "angle_rad": None,
            "sigma_rad": None,
            "rate_radps": None,
            "trusted_sources": [],
            "primary_status": "unknown",
            "primary_fault": None,
            "gyro_status": "unknown",
            "gyro_fault": None,
            "gyro_units": [],
        }
    return {
        "t_s": reading.t_s,
        "angle_rad": reading.angle_rad,
        "sigma_rad": reading.sigma_rad,
        "rate_radps": reading.rate_radps,
        "trusted_sources": [s.name.lower() for s in reading.trusted_sources],
        "primary_status": reading.primary_status.name.lower(),
        "primary_fault": reading.primary_fault.name.lower(),
        "gyro_status": reading.gyro_status.name.lower(),
        "gyro_fault": reading.gyro_fault.name.lower(),
        "gyro_units": [u.name.lower() for u in reading.gyro_units],
    }


def indicator_document(series: IndicatorSeries) -> dict[str, Any]:
    """One indicator series as a mapping: ``name``, ``unit``, ``t_s`` (s), ``values`` (in
    ``unit``) and ``valid``, the arrays as they are (shape (n,))."""
    return {
        "name": series.name,
        "unit": series.unit,
        "t_s": series.t_s,
        "values": series.values,
        "valid": series.valid,
    }


#: The fields of a stop reading, as its document spells them (units in the suffixes).
_STOP_FIELDS = (
    "member",
    "hold_start_s",
    "hold_end_s",
    "steer_rad",
    "speed_mps",
    "angle_rad",
    "angle_sigma_rad",
    "rate_radps",
    "touch_t_s",
    "touch_angle_rad",
)


def depot_check_document(
    result: DepotCheckResult, references: dict[str, int | None]
) -> dict[str, Any]:
    """The document of a depot check (the schema's ``DepotCheckOut`` without the record's own
    fields: id, who, when, the batch's interval): its verdict and reason, the ladder (m), each
    stop's reading and each block's wear (m; angles rad), and per block the id of the check it
    was compared with (None where this check is the block's reference); None where a number is
    not known."""
    reading = result.reading
    return {
        "verdict": result.verdict.value,
        "reason": result.reason,
        "wear_limits_m": [float(x) for x in result.wear_limits_m],
        "stops": [
            {f: (s.member if f == "member" else _num(getattr(s, f))) for f in _STOP_FIELDS}
            for s in reading.stops.values()
        ],
        "blocks": [
            {
                "member": b.member,
                "verdict": b.verdict.value,
                "angle_change_rad": _num(b.angle_change_rad),
                "wear_m": _num(b.wear_m),
                "sigma_m": _num(b.sigma_m),
                "upper_m": _num(b.upper_m),
                "touch_wear_m": _num(b.touch_wear_m),
                "reference_check_id": references.get(b.member),
            }
            for b in result.blocks
        ],
    }


def stop_reading(doc: dict[str, Any]) -> StopReading:
    """The stop reading of a stored check's stop entry (None back to NaN)."""
    from articulation.signal.depot_check import StopReading  # the signal package: on use

    values = {f: doc[f] for f in _STOP_FIELDS}
    return StopReading(
        **{k: (math.nan if v is None else v) for k, v in values.items()}  # type: ignore[arg-type]
    )
