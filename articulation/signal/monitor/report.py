"""The health report's parts (:class:`~articulation.signal.reports.HealthReport`), from what
the monitor keeps: a member's failure modes with their indicators, limits, trend and remaining
life; a valve's diagnosis; a sensor's fault; the fusion's verdicts on the primary angle sensor
and the yaw-rate gyros; the vehicle's commissioning (teach-in or commissioned, from the
baselines).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from articulation.signal import health as hl
from articulation.signal.angle_faults import GyroStatus, GyroUnit, PrimaryStatus
from articulation.signal.monitor.valves import VALVE_PARAMETERS, ValveRecord
from articulation.signal.prognostics import TrendEstimate, remaining_useful_life
from articulation.signal.reports import (
    BaselineProgress,
    Commissioning,
    CommissioningState,
    ComponentHealth,
    FailureModeHealth,
    FusedAngleReading,
    IndicatorHealth,
    IndicatorLimits,
    RemainingLife,
    SensorHealth,
    TeachInEnd,
    ValveHealth,
)
from articulation.signal.valves import ValveState

#: Health zone of a valve diagnosis.
_VALVE_HEALTH = {
    ValveState.UNKNOWN: hl.HealthState.UNKNOWN,
    ValveState.OK: hl.HealthState.OK,
    ValveState.NOT_OBSERVABLE: hl.HealthState.UNKNOWN,
    ValveState.STUCK_OPEN: hl.HealthState.STOP,
    ValveState.STUCK_CLOSED: hl.HealthState.ACTION,
    ValveState.SLUGGISH: hl.HealthState.WARNING,
    ValveState.DRIFT: hl.HealthState.WARNING,
}
#: The valve diagnoses that are faults, one failure mode each.
_VALVE_FAULTS = (
    ValveState.STUCK_OPEN,
    ValveState.STUCK_CLOSED,
    ValveState.SLUGGISH,
    ValveState.DRIFT,
)
#: Health zone of the primary angle sensor by the fusion's trust state.
_PRIMARY_HEALTH = {
    PrimaryStatus.OK: hl.HealthState.OK,
    PrimaryStatus.SUSPECT: hl.HealthState.WARNING,
    PrimaryStatus.RECOVERING: hl.HealthState.WARNING,
    PrimaryStatus.FAILED: hl.HealthState.ACTION,
}
#: Health zone an IMU takes from the fusion's distrust of its yaw-rate gyro.
_GYRO_HEALTH = {
    GyroStatus.RECOVERING: hl.HealthState.WARNING,
    GyroStatus.FAILED: hl.HealthState.ACTION,
}


def indicator_health(
    name: str,
    unit: str,
    status: hl.FailureModeStatus,
    thresholds: np.ndarray,
    cap: float,
    trend: TrendEstimate | None,
) -> IndicatorHealth:
    """The entry of the indicator a failure mode watches.

    Parameters
    ----------
    name, unit : str
        The indicator.
    status : FailureModeStatus
        The failure mode's latest assessment.
    thresholds : numpy.ndarray, shape (3,)
        Warning, action and stop thresholds in force, ``unit`` (NaN while no baseline).
    cap : float
        The limits' cap, ``unit``.
    trend : TrendEstimate or None
        The last row of the failure mode's trend; None before one is tracked. The remaining
        life to the stop threshold is reported where the trend reports one.
    """
    rul = None
    if trend is not None and np.isfinite(thresholds[2]):
        r = remaining_useful_life(trend, thresholds[2], hl.Direction.RISING)
        if bool(r.reported[-1]):
            rul = RemainingLife(float(r.p05_s[-1]), float(r.p50_s[-1]), float(r.p95_s[-1]))
    return IndicatorHealth(
        name,
        unit,
        float(status.value),
        float(status.t_s),
        status.state != hl.HealthState.UNKNOWN,
        IndicatorLimits(
            float(thresholds[0]), float(thresholds[1]), float(thresholds[2]), float(cap)
        ),
        None if trend is None else float(trend.slope[-1]),
        rul,
    )


def member_health(
    kind: str, modes: Sequence[tuple[str, hl.FailureModeStatus, IndicatorHealth]]
) -> ComponentHealth:
    """A joint member's health from its failure modes ((name, latest status, indicator entry),
    at least one, in the monitor's order): the worst assessed one (one not assessed yet, with
    no baseline or no valid window, does not hide the others) and the lowest known event
    state."""
    fmodes = {
        fm: FailureModeHealth(st.state, float(st.event_state), dict(st.threshold_met))
        for fm, st, _ in modes
    }
    states = [st for _, st, _ in modes]
    known = [st for st in states if st.state != hl.HealthState.UNKNOWN]
    worst = max(known, key=lambda st: int(st.state)) if known else states[0]
    event_state = min(
        (st.event_state for st in known if math.isfinite(st.event_state)),
        default=states[0].event_state,
    )
    return ComponentHealth(
        kind, worst.state, float(event_state), fmodes, tuple(ind for _, _, ind in modes)
    )


def valve_health(side: str, record: ValveRecord | None) -> ValveHealth:
    """A valve's health: its diagnosis (unknown before the first), one failure mode per fault
    kind (the diagnosed one in its zone, the others ok once the valve has been diagnosed) and
    its identified parameters (NaN and not valid while not identified; none before the first
    diagnosis)."""
    diagnosis = ValveState.UNKNOWN if record is None else record.state
    modes = {
        f"valve_{side}.{kind.name.lower()}": FailureModeHealth(
            _VALVE_HEALTH[diagnosis]
            if diagnosis == kind
            else hl.HealthState.OK
            if record is not None
            else hl.HealthState.UNKNOWN,
            None,
            {},
        )
        for kind in _VALVE_FAULTS
    }
    params: tuple[IndicatorHealth, ...] = ()
    if record is not None:
        params = tuple(
            IndicatorHealth(
                f"valve_{side}.{n}",
                u,
                getattr(record, n),
                record.t_s,
                math.isfinite(getattr(record, n)),
            )
            for n, u in VALVE_PARAMETERS
        )
    return ValveHealth("valve", _VALVE_HEALTH[diagnosis], None, modes, params, diagnosis=diagnosis)


def sensor_health(cause: str | None) -> SensorHealth:
    """A sensor with its own checks: ``action`` while faulty (``cause`` ``dropout`` or
    ``stuck``), else ``ok``."""
    return SensorHealth(
        "sensor",
        hl.HealthState.ACTION if cause else hl.HealthState.OK,
        None,
        {},
        (),
        fault=cause,
    )


def primary_health(fused: FusedAngleReading | None) -> SensorHealth:
    """The primary angle sensor by the fusion's trust state and fault class; unknown before
    the fusion's first row."""
    return SensorHealth(
        "sensor",
        hl.HealthState.UNKNOWN if fused is None else _PRIMARY_HEALTH[fused.primary_status],
        None,
        {},
        (),
        fault=None if fused is None else fused.primary_fault,
    )


def gyro_verdicts(
    components: Mapping[str, ComponentHealth], fused: FusedAngleReading | None
) -> dict[str, SensorHealth]:
    """The IMUs whose health the fusion's verdict on the yaw-rate gyros changes: the units a
    fault was isolated to (else both are suspect) that their own dropout/stuck checks find
    ok, with the verdict's zone and fault."""
    gyro_state = None if fused is None else _GYRO_HEALTH.get(fused.gyro_status)
    if fused is None or gyro_state is None:
        return {}
    out = {}
    for gyro in fused.gyro_units or tuple(GyroUnit):
        imu = f"imu_{gyro.name.lower()}"
        comp = components.get(imu)
        if isinstance(comp, SensorHealth) and comp.state == hl.HealthState.OK:
            out[imu] = dataclasses.replace(comp, state=gyro_state, fault=fused.gyro_fault)
    return out


def baseline_progress(
    component: str, learner: hl.BaselineLearner, now_s: float
) -> BaselineProgress:
    """Where one indicator's teach-in stands (:class:`~articulation.signal.reports.
    BaselineProgress`); ``now_s`` is the end of the last processed batch, s (NaN before it)."""
    policy, base = learner.policy, learner.baseline
    t_first = learner.t_first_s
    if base is not None:
        ended = TeachInEnd.SAMPLES if base.n_samples >= policy.n_samples else TeachInEnd.DURATION
        return BaselineProgress(
            component,
            True,
            base.n_samples,
            policy.n_samples,
            policy.min_samples,
            base.t_learnt_s - t_first,
            policy.duration_s,
            ended,
            base.t_learnt_s,
            policy.min_periods,
            policy.min_periods,
        )
    n = learner.n_collected
    elapsed = now_s - t_first if n else math.nan
    return BaselineProgress(
        component,
        False,
        n,
        policy.n_samples,
        policy.min_samples,
        elapsed,
        policy.duration_s,
        _expected_end(n, elapsed, policy) if n else None,
        math.nan,
        learner.n_periods,
        policy.min_periods,
    )


def _expected_end(n: int, elapsed_s: float, policy: hl.BaselinePolicy) -> TeachInEnd:
    """The condition that ends a running teach-in first if samples keep coming at the rate of
    the ``n`` collected in ``elapsed_s`` so far."""
    if not math.isfinite(policy.duration_s):
        return TeachInEnd.SAMPLES
    if not elapsed_s > 0.0:  # one instant so far: no rate to project
        return TeachInEnd.SAMPLES
    rate = n / elapsed_s
    to_duration_s = max(policy.duration_s - elapsed_s, 0.0)
    to_samples_s = (policy.n_samples - n) / rate
    by_duration = n + rate * to_duration_s >= policy.min_samples
    if by_duration and to_duration_s < to_samples_s:
        return TeachInEnd.DURATION
    return TeachInEnd.SAMPLES


def commissioning(health: hl.HealthMonitor, started_s: float, now_s: float) -> Commissioning:
    """The vehicle's commissioning from its baselines: teach-in while any health indicator's
    baseline is incomplete, else commissioned.

    Parameters
    ----------
    health : HealthMonitor
        The monitor's baselines (and its reset log: part changes restart a teach-in).
    started_s : float
        Start of the monitor's first batch, s (NaN: not known).
    now_s : float
        End of the last processed batch, s (NaN before the first).
    """
    progress = {
        name: baseline_progress(spec.component, health.learner(name), now_s)
        for name, spec in health.indicators.items()
    }
    running = [name for name, p in progress.items() if not p.complete]
    if not running:
        since = max(p.t_learnt_s for p in progress.values())
        return Commissioning(CommissioningState.COMMISSIONED, since, progress)
    # a running teach-in began at its indicator's last reset (a part change), else at the start
    began = dict.fromkeys(running, started_s)
    for entry in health.reset_log:
        for name in entry["indicators"]:
            if name in began:
                began[name] = float(entry["t_s"])
    starts = list(began.values())
    since = math.nan if any(math.isnan(t) for t in starts) else min(starts)
    return Commissioning(CommissioningState.TEACH_IN, since, progress)
