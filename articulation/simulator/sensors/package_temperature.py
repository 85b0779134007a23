"""Sensor package temperature: the true temperature of a sensor package and the readings of
the MEMS packages' built-in temperature sensors.

Two models of the true temperature: the warm-up of a MEMS package alone
(:func:`package_temperature_degc`, what the streams use by default), and that of every
sensor with a temperature coefficient over a day (:func:`package_temperatures_degc`: its
thermal location's, :mod:`.thermal_day`, plus a package offset; the streams' option
``thermal_day``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from articulation.simulator.sensors.chain import _quantise_clip
from articulation.simulator.sensors.temperature import REFERENCE_TEMPERATURE_DEGC
from articulation.simulator.sensors.thermal_day import (
    SENSOR_KIND_LOCATION,
    ThermalDay,
    location_temperature_degc,
)
from articulation.simulator.sensors.validation import (
    _check,
    _nonneg,
    _positive,
    _time_vector,
    _truth_vector,
)


@dataclass(frozen=True, slots=True)
class PackageTemperatureParams:
    """Temperature of a MEMS package and of its built-in temperature sensor.

    True temperature without a thermal day (all [E]; no vehicle data)::

        T(t) = ambient + offset + rise (1 - exp(-t / tau)) + amplitude sin(2 pi t / period + phase)

    a warm-up after a cold start (drivetrain and hydraulics heat the joint area) plus a slow
    wander (sun, airflow). ``offset`` and ``phase`` differ per package (instance constants).
    With a thermal day (:func:`package_temperatures_degc`) only ``offset_sigma_k`` of the true
    temperature is used: the spread of places and self-heating within one thermal location.

    Parameters
    ----------
    ambient_degc : float
        Ambient at t = 0, degC. [E]
    warmup_rise_k : float
        Warm-up rise, K. [E] (15 K over 20 min is the ~1 K/min of research note 1.7.)
    warmup_time_constant_s : float
        Warm-up time constant, s. [E]
    wander_amplitude_k : float
        Amplitude of the slow wander, K. [E]
    wander_period_s : float
        Period of the slow wander, s. [E]
    offset_sigma_k : float
        Package-to-package spread of the true temperature, 1 sigma, K. [E]
    noise_sigma_k : float
        White noise of the built-in temperature sensor, 1 sigma, K. [E]
    resolution_k : float
        Reading resolution, K (ADXL355-class 12-bit, about 0.11 K/LSB [R]).
    range_degc : tuple of float
        Reading range (min, max), degC (AEC grade 1: -40..125 [V]).
    """

    ambient_degc: float = 20.0
    warmup_rise_k: float = 15.0
    warmup_time_constant_s: float = 1200.0
    wander_amplitude_k: float = 1.0
    wander_period_s: float = 1800.0
    offset_sigma_k: float = 1.0
    noise_sigma_k: float = 0.1
    resolution_k: float = 0.1
    range_degc: tuple[float, float] = (-40.0, 125.0)

    def __post_init__(self) -> None:
        _positive(self, "warmup_time_constant_s", "wander_period_s")
        _nonneg(self, "wander_amplitude_k", "offset_sigma_k", "noise_sigma_k", "resolution_k")
        _check(self.range_degc[0] < self.range_degc[1], "range_degc must be (min, max), min < max")


@dataclass(frozen=True, slots=True)
class PackageTemperatureInstance:
    """Constants of one package: true-temperature offset (K; from its thermal location, with a
    day) and wander phase (rad; the warm-up model only)."""

    offset_k: float = 0.0
    phase_rad: float = 0.0


def package_temperature_degc(
    t_s: np.ndarray, params: PackageTemperatureParams, instance: PackageTemperatureInstance
) -> np.ndarray:
    """True package temperature at times ``t_s`` (s, shape (n,)); degC, shape (n,).

    Cheap to call at 1 Hz and interpolate (``numpy.interp``) to a sensor's rate for its bias drift.
    """
    t = _time_vector(t_s)
    p = params
    return (
        p.ambient_degc
        + instance.offset_k
        + p.warmup_rise_k * -np.expm1(-t / p.warmup_time_constant_s)
        + p.wander_amplitude_k * np.sin(2.0 * np.pi * t / p.wander_period_s + instance.phase_rad)
    )


def package_temperatures_degc(
    day: ThermalDay | None, t_s: np.ndarray, layout, vehicle, offset_s: float = 0.0
) -> dict[str, np.ndarray]:
    """True temperature of every sensor package of a vehicle after a cold start, degC.

    Parameters
    ----------
    day : ThermalDay or None
        The day (:func:`~articulation.simulator.sensors.thermal_day.draw_thermal_day`); None:
        every package at the datasheets' reference temperature (no thermal drift at all).
    t_s : numpy.ndarray, shape (n,)
        Increasing times since the cold start, s (>= 0).
    layout : articulation.layout.Layout
        For each package's sensor kind, hence its thermal location
        (:data:`~articulation.simulator.sensors.thermal_day.SENSOR_KIND_LOCATION`).
    vehicle : VehicleSensors
        ``vehicle.package_temperature``: package id -> :class:`PackageTemperatureInstance`.
    offset_s : float
        Time of the cold start after the day's first one, s.

    Returns
    -------
    dict of str to numpy.ndarray, each shape (n,)
        Package id -> true temperature, degC.
    """
    t = _time_vector(t_s)
    packages = vehicle.package_temperature
    if day is None:
        return {pkg: np.full(t.shape, REFERENCE_TEMPERATURE_DEGC) for pkg in packages}
    locations = {pkg: SENSOR_KIND_LOCATION[layout.component(pkg).sensor_kind] for pkg in packages}
    trace = {
        loc: location_temperature_degc(day, loc, t, offset_s) for loc in set(locations.values())
    }
    return {pkg: trace[locations[pkg]] + inst.offset_k for pkg, inst in packages.items()}


def measure_temperature(
    true_degc: np.ndarray,
    t_s: np.ndarray,
    params: PackageTemperatureParams,
    rng: np.random.Generator,
) -> np.ndarray:
    """Readings of a package's temperature sensor: truth + white noise, quantised, clipped.

    Parameters
    ----------
    true_degc : ndarray, shape (n,)
        True package temperature at ``t_s``, degC.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : PackageTemperatureParams
    rng : numpy.random.Generator
        Source of the noise.

    Returns
    -------
    ndarray, shape (n,)
        Readings, degC.
    """
    t = _time_vector(t_s)
    y = _truth_vector(true_degc, t.shape[0], "true_degc").copy()
    if params.noise_sigma_k > 0.0:
        y += params.noise_sigma_k * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_k, *params.range_degc)
