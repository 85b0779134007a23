"""What the monitor hands out: frozen, typed results (issue 15, item 3).

:class:`~articulation.signal.monitor.VehicleMonitor` returns these and nothing JSON-shaped:
states are :class:`~articulation.signal.health.HealthState` (valve diagnoses
:class:`~articulation.signal.valves.ValveState`, fusion verdicts the enums of
:mod:`~articulation.signal.angle_faults`), numbers are floats in SI units or the indicator's
unit (NaN where a value is not known yet), arrays are numpy arrays, and a part that does not
exist (no trend yet, no RUL reported, no limits for a valve's indicator, no fused estimate yet)
is None. The JSON documents of the REST answers and the store are built from them in
``articulation.service.documents``; the Rerun view reads them directly.

=====================  ==================================================================
result                 what
=====================  ==================================================================
:class:`MonitorUpdate` what one batch produced: indicator series, journal, raw series,
                       the fused angle
:class:`IndicatorSeries`  samples of one indicator (an update's, or a history query's)
:class:`FusedAngleReading`  the latest fused articulation angle and the fusion's verdicts
:class:`HealthReport`  health of every component: :class:`ComponentHealth` (members),
                       :class:`ValveHealth`, :class:`SensorHealth`, each with its
                       :class:`FailureModeHealth` and :class:`IndicatorHealth` entries
                       (:class:`IndicatorLimits`, :class:`RemainingLife`); the vehicle's
                       :class:`Commissioning` (teach-in or commissioned, with the
                       :class:`BaselineProgress` of every indicator)
=====================  ==================================================================

The containers are frozen dataclasses; the dicts and arrays inside them are not copied (a
reader must not modify them).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from articulation.signal.alarms import Transition
from articulation.signal.angle_faults import (
    GyroFault,
    GyroStatus,
    GyroUnit,
    PrimaryFault,
    PrimaryStatus,
    Source,
)
from articulation.signal.health import HealthState
from articulation.signal.valves import ValveState

__all__ = [
    "BaselineProgress",
    "Commissioning",
    "CommissioningState",
    "ComponentHealth",
    "FailureModeHealth",
    "FusedAngleReading",
    "HealthReport",
    "IndicatorHealth",
    "IndicatorLimits",
    "IndicatorSeries",
    "MonitorUpdate",
    "RemainingLife",
    "SensorHealth",
    "TeachInEnd",
    "ValveHealth",
]


@dataclass(frozen=True)
class IndicatorSeries:
    """Samples of one indicator.

    Attributes
    ----------
    name : str
        Indicator name, unit-suffixed (``bearing.displacement_m``, ``valve_left.gain``).
    unit : str
        Unit of ``values`` (``m``, ``Hz``, ``Pa``, ``s``, ``1`` or ``-`` for ratios).
    t_s : numpy.ndarray, shape (n,)
        Sample times (end of each window), s.
    values : numpy.ndarray, shape (n,)
        Values in ``unit``; NaN where none could be computed.
    valid : numpy.ndarray of bool, shape (n,)
        Whether each sample is valid (operating window, complete data, smoothing filled).
    """

    name: str
    unit: str
    t_s: np.ndarray
    values: np.ndarray
    valid: np.ndarray


@dataclass(frozen=True)
class FusedAngleReading:
    """The latest row of the redundant-angle fusion (research note section 3.5).

    Attributes
    ----------
    t_s : float
        Time of the row, s.
    angle_rad : float
        Fused articulation angle, rad.
    sigma_rad : float
        Its 1-sigma, rad.
    rate_radps : float
        Articulation rate, rad/s.
    trusted_sources : tuple of Source
        The inputs the estimate relies on, in :class:`Source` order.
    primary_status, primary_fault : PrimaryStatus, PrimaryFault
        Trust state of the primary angle sensor and the class of its fault.
    gyro_status, gyro_fault : GyroStatus, GyroFault
        Trust state of the gyro-difference path and the class of its fault.
    gyro_units : tuple of GyroUnit
        The IMUs a gyro fault was isolated to (empty: not isolated, or no fault).
    """

    t_s: float
    angle_rad: float
    sigma_rad: float
    rate_radps: float
    trusted_sources: tuple[Source, ...]
    primary_status: PrimaryStatus
    primary_fault: PrimaryFault
    gyro_status: GyroStatus
    gyro_fault: GyroFault
    gyro_units: tuple[GyroUnit, ...]


@dataclass(frozen=True)
class MonitorUpdate:
    """What one batch produced.

    Attributes
    ----------
    vehicle_id : str
    seq : int
        The batch's sequence number.
    t_end_s : float
        End of the batch, s (vehicle clock).
    samples : int
        Samples the batch held.
    indicators : tuple of IndicatorSeries
        Every indicator window that ended in the batch (wear, impact and play indicators, the
        per-window estimates beside them, tone and frequency, valve parameters).
    journal : tuple of Transition
        The alarm-journal entries this batch added.
    series : dict of str to (numpy.ndarray, numpy.ndarray)
        Raw and fused series for the live view: name (``angle/fused``, ``pressure/left/dp``,
        ``displacement/bearing``, ...) -> (times s, shape (n,); values in SI, shape (n,)).
    fused : FusedAngleReading or None
        The latest fused angle after the batch; None while the fusion has not given one
        (before its first row, and after a gap until its next).
    gap : (float, float) or None
        (from, to) of missing data before this batch, s.
    """

    vehicle_id: str
    seq: int
    t_end_s: float
    samples: int
    indicators: tuple[IndicatorSeries, ...]
    journal: tuple[Transition, ...]
    series: dict[str, tuple[np.ndarray, np.ndarray]]
    fused: FusedAngleReading | None
    gap: tuple[float, float] | None = None


@dataclass(frozen=True)
class IndicatorLimits:
    """Thresholds in force for one indicator, in its unit; NaN while unknown (no baseline
    yet) or where a level is not defined."""

    warning: float
    action: float
    stop: float
    cap: float


@dataclass(frozen=True)
class RemainingLife:
    """Remaining useful life to the stop threshold (5th, 50th and 95th percentiles), s of
    usage; NaN where a quantile is not known."""

    p05_s: float
    p50_s: float
    p95_s: float


@dataclass(frozen=True)
class IndicatorHealth:
    """Latest value of one health indicator, with its limits, trend and remaining life.

    Attributes
    ----------
    name, unit : str
        As in :class:`IndicatorSeries`.
    value : float
        Latest assessed value, ``unit``; NaN if unknown.
    t_s : float
        Its time, s; NaN if unknown.
    valid : bool
        Whether the value is known (assessed, or for a valve computed).
    limits : IndicatorLimits or None
        None for an indicator without limits (the valve parameters).
    trend_per_s : float or None
        Trend of the indicator, ``unit`` per s of usage; None before a trend is tracked.
    rul : RemainingLife or None
        None while no remaining life is reported.
    """

    name: str
    unit: str
    value: float
    t_s: float
    valid: bool
    limits: IndicatorLimits | None = None
    trend_per_s: float | None = None
    rul: RemainingLife | None = None


@dataclass(frozen=True)
class FailureModeHealth:
    """State of one failure mode.

    Attributes
    ----------
    state : HealthState
    event_state : float or None
        Event state in [0, 1] (1: as new, 0: at the stop threshold), NaN if unknown; None for
        a failure mode without one (the valves').
    threshold_met : dict of str to bool
        Per level of :data:`~articulation.signal.health.LEVELS`, whether it is reached; empty
        for a failure mode without levels (the valves').
    """

    state: HealthState
    event_state: float | None
    threshold_met: dict[str, bool]


@dataclass(frozen=True)
class ComponentHealth:
    """Health of one component; this class itself is a joint member's.

    Attributes
    ----------
    kind : str
        The layout's component kind (``bearing``, ``metalastik``, ...; ``valve``, ``sensor``).
    state : HealthState
        A member's worst assessed failure mode (unknown only if none is assessed).
    event_state : float or None
        A member's lowest known event state (NaN if none is known); None for valves and
        sensors.
    failure_modes : dict of str to FailureModeHealth
        By failure-mode name, in the monitor's order.
    indicators : tuple of IndicatorHealth
        A member's: one per failure mode, in the same order (the indicator it watches).
    """

    kind: str
    state: HealthState
    event_state: float | None
    failure_modes: dict[str, FailureModeHealth]
    indicators: tuple[IndicatorHealth, ...]


@dataclass(frozen=True)
class ValveHealth(ComponentHealth):
    """A proportional valve (:mod:`~articulation.signal.valves`): its diagnosis, one failure
    mode per fault kind and its identified parameters as indicators (gain, offset Pa, time
    constant s; none before the first diagnosis)."""

    diagnosis: ValveState = ValveState.UNKNOWN


@dataclass(frozen=True)
class SensorHealth(ComponentHealth):
    """A sensor: ``ok`` or faulty (no failure modes, no indicators).

    ``fault`` is the cause while faulty: ``dropout`` or ``stuck`` from the sensor's own checks
    (:mod:`~articulation.signal.sensor_health`), a :class:`PrimaryFault` for the primary angle
    sensor (also while it is trusted: ``PrimaryFault.NONE``; None before the fusion's first
    row), a :class:`GyroFault` for an IMU whose yaw-rate gyro the fusion distrusts; else None.
    """

    fault: PrimaryFault | GyroFault | str | None = None


class CommissioningState(enum.StrEnum):
    """Whether a vehicle's baselines are complete (issue 11, item 3)."""

    #: at least one health indicator's baseline is still being taught in (a new bus, or a
    #: member since its part change); the alarms of such an indicator's failure mode are
    #: suppressed by design until it is complete
    TEACH_IN = "teach_in"
    #: every health indicator has its baseline
    COMMISSIONED = "commissioned"


class TeachInEnd(enum.StrEnum):
    """The condition that ends a teach-in (:class:`~articulation.signal.health.BaselinePolicy`)."""

    #: ``n_samples`` valid samples collected
    SAMPLES = "samples"
    #: ``duration_s`` elapsed since the first valid sample, with at least ``min_samples``
    DURATION = "duration"


@dataclass(frozen=True)
class BaselineProgress:
    """Teach-in of one health indicator.

    Attributes
    ----------
    component : str
        The member the indicator belongs to.
    complete : bool
        Whether its baseline is learnt.
    samples : int
        Valid samples collected: 1 s windows of a band displacement, updates (load-reversal
        windows) of an impact or play indicator; once complete, the baseline's count.
    samples_needed : int
        Samples that end the teach-in (the policy's ``n_samples``).
    min_samples : int
        Fewest samples a teach-in ended by its duration takes.
    elapsed_s : float
        Vehicle time since the first collected sample, s: up to the last processed batch
        while running, up to the completing sample once complete; NaN before the first.
    duration_s : float
        Time that ends the teach-in once ``min_samples`` are in, s (inf: none).
    ends_by : TeachInEnd or None
        Complete: the condition that ended it. Running: the one that, at the rate collected
        so far, ends it first. None before the first sample.
    t_learnt_s : float
        Time of the completing sample, s; NaN while running.
    periods : int
        Periods of driving the collected samples span (those holding enough of them:
        :class:`~articulation.signal.health.BaselinePolicy`); once complete, ``periods_needed``.
    periods_needed : int
        Periods the teach-in must span (the policy's ``min_periods``).
    """

    component: str
    complete: bool
    samples: int
    samples_needed: int
    min_samples: int
    elapsed_s: float
    duration_s: float
    ends_by: TeachInEnd | None
    t_learnt_s: float
    periods: int = 1
    periods_needed: int = 1


@dataclass(frozen=True)
class Commissioning:
    """The vehicle's commissioning: teach-in until every baseline is complete.

    Attributes
    ----------
    state : CommissioningState
    since_s : float
        Vehicle time the state began, s: a teach-in at the start of the first batch, or at the
        part change (baseline reset) that began the oldest teach-in still running; the
        commissioned state when the last baseline was completed. NaN before the first batch
        (and for a teach-in restored from a checkpoint that did not record its start).
    indicators : dict of str to BaselineProgress
        By health-indicator name, in the monitor's order.
    """

    state: CommissioningState
    since_s: float
    indicators: dict[str, BaselineProgress]


@dataclass(frozen=True)
class HealthReport:
    """Health of every component of one vehicle (ISO 13374 health assessment).

    Attributes
    ----------
    vehicle_id : str
    t_s : float or None
        End of the last processed batch, s; None before the first.
    components : dict of str to ComponentHealth
        The joint members, then ``valve_left`` / ``valve_right``, the sensors by name and
        ``angle_primary``.
    emergency : bool
        Joint-malfunction emergency for the damping control.
    commissioning : Commissioning
        Teach-in or commissioned, with every indicator's progress.
    """

    vehicle_id: str
    t_s: float | None
    components: dict[str, ComponentHealth]
    emergency: bool
    commissioning: Commissioning

    @property
    def overall(self) -> HealthState:
        """The vehicle's overall state: the worst state among its components (``UNKNOWN``
        counts as no information, so it is the answer only when no component's state is
        known), and ``STOP`` whenever the joint-malfunction emergency is raised, whatever the
        components say."""
        if self.emergency:
            return HealthState.STOP
        known = [c.state for c in self.components.values() if c.state is not HealthState.UNKNOWN]
        return max(known, default=HealthState.UNKNOWN)
