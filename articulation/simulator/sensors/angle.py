"""Articulation-angle sensing: the primary angle sensor (research note 1.4 and 1.8) and the
alignment detector (paper section 4: a detector "indicating only occasionally a selected
position of the units (e.g. while aligned)"; research note 3.3 and 1.8)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from articulation.simulator.sensors.chain import _quantise_clip
from articulation.simulator.sensors.temperature import (
    REFERENCE_TEMPERATURE_DEGC,
    TemperatureLike,
    _temperature_delta,
)
from articulation.simulator.sensors.validation import (
    _check,
    _nonneg,
    _positive,
    _time_vector,
    _truth_vector,
)
from articulation.units import RAD_PER_DEG

# =============================================================================================
# Primary articulation-angle sensor (research note 1.4 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class AngleSensorParams:
    """Error model of the primary articulation-angle sensor (TLE5012B / AS5048-class encoder).

    Parameters
    ----------
    range_rad : float
        Measuring range +/-range, rad (60 deg); readings saturate there.
    noise_sigma_rad : float
        White noise, 1 sigma per sample, rad (0.05 deg; AS5048 0.06 max RMS [V]).
    resolution_rad : float
        LSB, rad (14-bit over a turn: 360/16384 deg [V]).
    offset_sigma_rad : float
        Residual zeroing offset after commissioning, 1 sigma, rad (0.05 deg [E]: the sensor is
        zeroed against the alignment detector when fitted; an uncalibrated mounting offset is
        about 0.3 deg [E] and is a fault, ``sensor_offset``, not a default).
    nonlinearity_amplitude_rad : float
        Residual amplitude of the second-harmonic error ``A sin(2 gamma + phase)`` after the
        end-of-line calibration table, rad (0.1 deg [E]; raw DS +/-0.8..1.0 deg [V]). The
        phase is an instance constant. Without calibration the raw error alone exceeds the
        fused angle's 0.2 deg RMS accuracy target, which no fusion with a gyro difference can
        remove (the gyros do not observe an angle-dependent offset).
    thermal_drift_rad_per_k : float
        Offset drift with temperature, rad/K (0.005 deg/K [V-derived]), deterministic.
    latency_s : float
        Output latency, s (2 ms).
    reference_temperature_degc : float
        Temperature of zero drift, degC.
    """

    range_rad: float = 60.0 * RAD_PER_DEG
    noise_sigma_rad: float = 0.05 * RAD_PER_DEG
    resolution_rad: float = 2.0 * math.pi / 16384.0
    offset_sigma_rad: float = 0.05 * RAD_PER_DEG
    nonlinearity_amplitude_rad: float = 0.1 * RAD_PER_DEG
    thermal_drift_rad_per_k: float = 0.005 * RAD_PER_DEG
    latency_s: float = 2.0e-3
    reference_temperature_degc: float = REFERENCE_TEMPERATURE_DEGC

    def __post_init__(self) -> None:
        _positive(self, "range_rad")
        _nonneg(
            self,
            "noise_sigma_rad",
            "resolution_rad",
            "offset_sigma_rad",
            "nonlinearity_amplitude_rad",
            "latency_s",
        )
        _check(
            math.isfinite(self.thermal_drift_rad_per_k), "thermal_drift_rad_per_k must be finite"
        )

    def accuracy_bound_rad(
        self, offset_rad: float, temperature_delta_k: float = 0.0, n_sigma: float = 5.0
    ) -> float:
        """Worst-case |reading - truth| inside the range, rad: offset + nonlinearity + drift +
        ``n_sigma`` noise + half an LSB."""
        return (
            abs(offset_rad)
            + self.nonlinearity_amplitude_rad
            + abs(self.thermal_drift_rad_per_k * temperature_delta_k)
            + n_sigma * self.noise_sigma_rad
            + 0.5 * self.resolution_rad
        )


@dataclass(frozen=True, slots=True)
class AngleSensorInstance:
    """Constants of one angle sensor: offset (rad) and second-harmonic phase (rad)."""

    offset_rad: float = 0.0
    nonlinearity_phase_rad: float = 0.0


def measure_angle(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AngleSensorParams,
    instance: AngleSensorInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
) -> np.ndarray:
    """Readings of the primary articulation-angle sensor.

    ``reading = clip(Q(gamma + c + A sin(2 gamma + phase) + k_T dT + sigma w), +/-range)``.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle gamma (vehicle-model spec 2.1), rad, at ``t_s`` (apply the
        latency when sampling it).
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : AngleSensorParams
    instance : AngleSensorInstance
    rng : numpy.random.Generator
        Source of the noise.
    temperature_degc : float, ndarray of shape (n,) or TemperatureTrace, optional
        Sensor temperature, degC; None: reference temperature.

    Returns
    -------
    ndarray, shape (n,)
        Readings, rad.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    gamma = _truth_vector(truth_rad, n, "truth_rad")
    y = np.sin(2.0 * gamma + instance.nonlinearity_phase_rad)
    y *= params.nonlinearity_amplitude_rad
    y += gamma
    y += instance.offset_rad
    dtemp = _temperature_delta(temperature_degc, t, params.reference_temperature_degc)
    if dtemp.size:
        y += params.thermal_drift_rad_per_k * dtemp
    if params.noise_sigma_rad > 0.0:
        y += params.noise_sigma_rad * rng.standard_normal(n)
    return _quantise_clip(y, params.resolution_rad, -params.range_rad, params.range_rad)


# =============================================================================================
# Alignment detector (paper section 4: a detector "indicating only occasionally a selected
# position of the units (e.g. while aligned)"; research note 3.3 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class AlignmentDetectorParams:
    """Inductive / Hall switch that fires when the units are aligned (gamma ~ 0).

    Parameters
    ----------
    window_rad : float
        Full width of the detection window, rad (0.7 deg: fires inside +/-0.35 deg [E]).
    hysteresis_rad : float
        The switch re-arms only after |gamma| exceeds window/2 + hysteresis, rad (0.1 deg [E]).
    min_interval_s : float
        Minimum time between two events, s (2 s [E]).
    latency_s : float
        Delay of the event timestamp after the true entry, s (5 ms [E]).
    position_offset_sigma_rad : float
        Offset of the switch's centre from gamma = 0, 1 sigma, rad (0: ideal) [E].
    level_report_period_s : float
        Period of the ECU's level reports, s (2 s [E]; 0: none). The switch output is a level
        (ON from the entry into the window until |gamma| exceeds window/2 + hysteresis); the ECU
        samples it on the grid k * period and reports every sample at which it is ON (channel
        ``angle.alignment_on``), so a joint that stays aligned keeps telling so.
    """

    window_rad: float = 0.7 * RAD_PER_DEG
    hysteresis_rad: float = 0.1 * RAD_PER_DEG
    min_interval_s: float = 2.0
    latency_s: float = 5.0e-3
    position_offset_sigma_rad: float = 0.0
    level_report_period_s: float = 2.0

    def __post_init__(self) -> None:
        _positive(self, "window_rad")
        _nonneg(
            self,
            "hysteresis_rad",
            "min_interval_s",
            "latency_s",
            "position_offset_sigma_rad",
            "level_report_period_s",
        )


@dataclass(frozen=True, slots=True)
class AlignmentDetectorInstance:
    """Constant of one alignment switch: centre offset from gamma = 0, rad."""

    position_offset_rad: float = 0.0


def measure_alignment(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AlignmentDetectorParams,
    instance: AlignmentDetectorInstance = AlignmentDetectorInstance(),
) -> np.ndarray:
    """Event timestamps of the alignment detector from the true articulation angle.

    The switch is *armed* while |gamma - c| > window/2 + hysteresis and *inside* while
    |gamma - c| < window/2 (c: the instance's position offset); between the two it keeps its
    state. An event is the transition armed -> inside; its time is the linearly interpolated
    instant at which |gamma - c| crosses window/2, plus the latency. An event within
    ``min_interval_s`` of the previous *emitted* event is suppressed. A record that starts
    inside the window produces no event until the switch has been armed.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle, rad, sampled finely (the simulation's output rate; the angle
        must not cross the whole window between two samples).
    t_s : ndarray, shape (n,)
        Times of ``truth_rad``, s, increasing.
    params : AlignmentDetectorParams
    instance : AlignmentDetectorInstance, optional

    Returns
    -------
    ndarray, shape (n_events,)
        Event timestamps on the vehicle clock, s (the payload of channel ``angle.alignment``).
    """
    return measure_alignment_with_level(truth_rad, t_s, params, instance)[0]


def measure_alignment_with_level(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AlignmentDetectorParams,
    instance: AlignmentDetectorInstance = AlignmentDetectorInstance(),
) -> tuple[np.ndarray, np.ndarray]:
    """Entry events and level reports of the alignment detector (one pass of the switch).

    The entry events are those of :func:`measure_alignment`. The level reports are the times
    k * ``level_report_period_s`` (k integer, vehicle clock) at which the switch output, as it
    was ``latency_s`` earlier, is ON: from an entry into |gamma - c| < window/2 (emitted or
    suppressed by the minimum interval) until |gamma - c| exceeds window/2 + hysteresis; a record
    that starts inside the window starts ON, one that starts in the hysteresis band starts OFF.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle, rad, sampled finely.
    t_s : ndarray, shape (n,)
        Times of ``truth_rad``, s, increasing.
    params : AlignmentDetectorParams
    instance : AlignmentDetectorInstance, optional

    Returns
    -------
    events_t_s : ndarray, shape (n_events,)
        Entry-event timestamps, s (channel ``angle.alignment``).
    on_t_s : ndarray, shape (n_reports,)
        Level-report timestamps, s (channel ``angle.alignment_on``; empty if the period is 0).
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    gamma = _truth_vector(truth_rad, n, "truth_rad")
    if n < 2:
        return np.empty(0), np.empty(0)
    half = params.window_rad / 2.0
    period = params.level_report_period_s
    events = np.empty(n // 2 + 1)
    n_reports = int((t[-1] - t[0]) / period) + 2 if period > 0.0 else 0
    reports = np.empty(n_reports)
    count, n_on = _alignment_switch(
        gamma,
        t,
        instance.position_offset_rad,
        half,
        half + params.hysteresis_rad,
        params.min_interval_s,
        period,
        params.latency_s,
        events,
        reports,
    )
    return events[:count] + params.latency_s, reports[:n_on]


@numba.njit(cache=True)
def _alignment_switch(
    gamma, t, centre, half, rearm, min_interval, period, latency, events, reports
):
    # The switch is a state machine (hysteresis, minimum interval): inherently sequential.
    # state: -1 not yet armed (start in the hysteresis band), 0 armed (OFF), 1 inside (ON).
    # Level reports: the grid instant k * period samples the output as it was at
    # k * period - latency; for sample instants in [t[i-1], t[i]) that is the state after
    # sample i - 1.
    state = -1
    last = -np.inf
    count = 0
    n_on = 0
    g_prev = 0.0
    k_next = 0
    if period > 0.0:
        k_next = int(np.ceil((t[0] + latency) / period))
    for i in range(gamma.shape[0]):
        if period > 0.0 and i > 0:
            while k_next * period - latency < t[i]:
                if state == 1:
                    reports[n_on] = k_next * period
                    n_on += 1
                k_next += 1
        g = abs(gamma[i] - centre)
        new = 1 if g < half else (0 if g > rearm else state)
        if new == 1 and state == 0:
            # entry between samples i-1 and i: g_prev >= half > g, interpolate the crossing
            te = t[i - 1] + (g_prev - half) / (g_prev - g) * (t[i] - t[i - 1])
            if te - last >= min_interval:
                events[count] = te
                count += 1
                last = te
        state = new
        g_prev = g
    return count, n_on
