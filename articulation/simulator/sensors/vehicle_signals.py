"""Simple scalar channels from the vehicle: steering-wheel angle, vehicle speed and the valve
set point (a command, not a measurement)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articulation.simulator.sensors.chain import _quantise_clip
from articulation.simulator.sensors.validation import (
    _nonneg,
    _positive,
    _time_vector,
    _truth_vector,
)
from articulation.units import RAD_PER_DEG, bar_to_pa, kmh_to_mps


@dataclass(frozen=True, slots=True)
class SteeringAngleParams:
    """Steering-wheel angle sensor (research note 1.5, all [E]).

    Parameters
    ----------
    range_rad : float
        +/-range, rad (900 deg). The research note's car sensor spans 780 deg, but this bus's
        steering lock is 40 deg x 20 = 800 deg at the wheel: a car sensor would clip at full
        lock and read as stuck, so the bus carries a multi-turn sensor that spans its lock with
        room for the zero offset (tests/simulator/test_vehicle_signals.py) [E].
    resolution_rad : float
        LSB, rad (0.1 deg).
    noise_sigma_rad : float
        White noise, 1 sigma per sample, rad (0.2 deg).
    offset_sigma_rad : float
        Zero offset, 1 sigma, rad (1.5 deg).
    latency_s : float
        CAN latency, s (10 ms) [E].
    """

    range_rad: float = 900.0 * RAD_PER_DEG
    resolution_rad: float = 0.1 * RAD_PER_DEG
    noise_sigma_rad: float = 0.2 * RAD_PER_DEG
    offset_sigma_rad: float = 1.5 * RAD_PER_DEG
    latency_s: float = 10.0e-3

    def __post_init__(self) -> None:
        _positive(self, "range_rad")
        _nonneg(self, "resolution_rad", "noise_sigma_rad", "offset_sigma_rad", "latency_s")


@dataclass(frozen=True, slots=True)
class SteeringAngleInstance:
    """Constant of one steering-angle sensor: zero offset, rad."""

    offset_rad: float = 0.0


def measure_steering_angle(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: SteeringAngleParams,
    instance: SteeringAngleInstance,
    rng: np.random.Generator,
) -> np.ndarray:
    """Steering-wheel angle readings: ``clip(Q(delta_SW + c + sigma w), +/-range)``.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True steering-wheel angle delta_SW = i_s phi (vehicle-model spec 2.1), rad.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : SteeringAngleParams
    instance : SteeringAngleInstance
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n,)
        Readings, rad.
    """
    t = _time_vector(t_s)
    y = _truth_vector(truth_rad, t.shape[0], "truth_rad") + instance.offset_rad
    if params.noise_sigma_rad > 0.0:
        y += params.noise_sigma_rad * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_rad, -params.range_rad, params.range_rad)


@dataclass(frozen=True, slots=True)
class SpeedSensorParams:
    """Vehicle speed from the wheel-speed signal on CAN (all [E]).

    Parameters
    ----------
    range_mps : float
        Maximum reading, m/s (250 km/h, the J1939 wheel-based speed range [R]).
    resolution_mps : float
        LSB, m/s (1/256 km/h [R]).
    noise_sigma_mps : float
        White noise, 1 sigma per sample, m/s.
    scale_error_sigma : float
        Scale error from the tyre rolling radius, 1 sigma, fraction.
    latency_s : float
        Latency, s.
    """

    range_mps: float = kmh_to_mps(250.0)
    resolution_mps: float = kmh_to_mps(1.0 / 256.0)
    noise_sigma_mps: float = 0.02
    scale_error_sigma: float = 0.01
    latency_s: float = 20.0e-3

    def __post_init__(self) -> None:
        _positive(self, "range_mps")
        _nonneg(self, "resolution_mps", "noise_sigma_mps", "scale_error_sigma", "latency_s")


@dataclass(frozen=True, slots=True)
class SpeedSensorInstance:
    """Constant of one speed signal: scale (1 = ideal)."""

    scale: float = 1.0


def measure_speed(
    truth_mps: np.ndarray,
    t_s: np.ndarray,
    params: SpeedSensorParams,
    instance: SpeedSensorInstance,
    rng: np.random.Generator,
) -> np.ndarray:
    """Speed readings: ``clip(Q(scale u + sigma w), 0, range)``.

    Parameters
    ----------
    truth_mps : ndarray, shape (n,)
        True longitudinal speed u (vehicle-model spec 14.1), m/s.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : SpeedSensorParams
    instance : SpeedSensorInstance
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n,)
        Readings, m/s.
    """
    t = _time_vector(t_s)
    y = _truth_vector(truth_mps, t.shape[0], "truth_mps") * instance.scale
    if params.noise_sigma_mps > 0.0:
        y += params.noise_sigma_mps * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_mps, 0.0, params.range_mps)


@dataclass(frozen=True, slots=True)
class ValveSetpointParams:
    """The valve set point as sent by the damping controller (a command, not a measurement).

    Parameters
    ----------
    resolution_pa : float
        Command resolution, Pa (0.01 bar) [E].
    range_pa : float
        Largest command, Pa (400 bar; Dmax is 220 bar, vehicle-model spec 7.3).
    """

    resolution_pa: float = 1.0e3
    range_pa: float = bar_to_pa(400.0)

    def __post_init__(self) -> None:
        _positive(self, "range_pa")
        _nonneg(self, "resolution_pa")


def measure_setpoint(
    setpoint_pa: np.ndarray, t_s: np.ndarray, params: ValveSetpointParams
) -> np.ndarray:
    """The commanded set point on the wire: quantised to the command resolution, no noise.

    Parameters
    ----------
    setpoint_pa : ndarray, shape (n,)
        Commanded valve set point p_set (vehicle-model spec 7.3), Pa, zero-order held at ``t_s``.
    t_s : ndarray, shape (n,)
        Sample times (the controller period, 100 Hz), s.
    params : ValveSetpointParams

    Returns
    -------
    ndarray, shape (n,)
        Set point, Pa.
    """
    t = _time_vector(t_s)
    y = _truth_vector(setpoint_pa, t.shape[0], "setpoint_pa").copy()
    return _quantise_clip(y, params.resolution_pa, 0.0, params.range_pa)
