"""True temperatures of the sensors over a day: cold start, warm-up by the bus's own heat, sun.

Every sensor with a temperature coefficient (the MEMS accelerometer packages, the IMUs, the
primary angle sensor and the damper pressure transmitters) drifts with its own temperature,
``T − T_ref`` with the datasheets' ``T_ref`` = 25 °C (:mod:`.temperature`). Its temperature is
that of the place it sits in (a *thermal location*), plus a package offset of its own:

* **ambient** of the day: a two-piece cosine between the minimum at ``hour_of_min`` and the
  maximum at ``hour_of_max`` (rising, then falling back to the next minimum), the usual shape
  of a clear day's air temperature; the day's mean is drawn around ``ambient_mean_degc``
  (season and weather) [E];
* **sun**: the clear-sky irradiance on the vehicle ``G(t) = G_clear·sin(π·(h − h_rise)/
  (h_set − h_rise))`` between sunrise and sunset, times the transmittance of the clouds: a
  telegraph process of clear and overcast spells, exponentially distributed, whose mean
  overcast share is the day's cloud fraction [E];
* **vehicle heat** after a cold start: the drivetrain, hydraulics and cabin heating warm each
  location towards ``rise_k`` above ambient with their time constant ``tau_heat``.

Each location follows its equilibrium ``T_eq = T_amb + rise·(1 − e^(−t/tau_heat)) +
k_sun·G`` through a first-order lag of the package ``tau`` (bilinear recursion on a 1 s
grid), from the ambient at the cold start (the bus stood outside overnight): with a constant
ambient and no sun, the rise is the two-pole response
``rise·[1 − (tau_heat·e^(−t/tau_heat) − tau·e^(−t/tau))/(tau_heat − tau)]``.

A stream starts with a cold start at ``start_hour + offset_s / 3600`` of its day (a trip
after a parking long enough to cool down, as a campaign's trips are; ``docs/campaigns.md``).
The day's draws (its mean, cloud fraction and spells, the first pull-out hour) come from a
seeded generator, so one seed gives one day.

No datasheet or vehicle measurement sets these numbers; every one is an engineering estimate
[E] with its reasoning beside it. Times s, temperatures degC (differences K), irradiance W/m².
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from articulation.errors import ParameterError
from articulation.simulator.sensors.validation import _check, _nonneg, _positive, _time_vector

#: Seconds per hour and per day.
_S_PER_H = 3600.0
_S_PER_DAY = 86400.0
#: Step of the thermal recursion, s (every time constant is minutes: the bilinear error of a
#: 1 s step is below 1e-6 of a step response).
THERMAL_STEP_S = 1.0


@dataclass(frozen=True, slots=True)
class ThermalLocation:
    """Where a sensor sits, thermally [E].

    Parameters
    ----------
    rise_k : float
        Rise above ambient once the vehicle is warm, K.
    heat_time_constant_s : float
        Time constant of the heat source's warm-up after a cold start, s.
    package_time_constant_s : float
        Lag of the sensor package behind its surroundings, s.
    sun_gain_k_per_w_m2 : float
        Rise per W/m² of irradiance on the vehicle, K·m²/W (absorbed sun over the convective
        loss, reduced by shading).
    """

    rise_k: float
    heat_time_constant_s: float
    package_time_constant_s: float
    sun_gain_k_per_w_m2: float

    def __post_init__(self) -> None:
        _nonneg(self, "rise_k", "sun_gain_k_per_w_m2")
        _positive(self, "heat_time_constant_s", "package_time_constant_s")


def _joint() -> ThermalLocation:
    # Turntable under the bellows (accelerometer packages on the joint members, the angle
    # sensor): shaded by the floor and the bellows, ventilated by the airstream; the rear
    # unit's drivetrain (a pusher bus) and the hydraulics warm it a few kelvin over about
    # half an hour; steel brackets and potted housings lag by ~15 min. Sun: a shaded black
    # surface in the airstream, about 4 K at 800 W/m² (alpha ~0.5 of the diffuse share, h ~30).
    return ThermalLocation(6.0, 1800.0, 900.0, 0.005)


def _damper() -> ThermalLocation:
    # Damper cylinders (pressure transmitters in the chamber ports): the oil is heated by the
    # damping work and by the circuit, slower and higher than the air around the joint; the
    # transmitter's steel body follows the oil within minutes. Little sun under the floor.
    return ThermalLocation(15.0, 2400.0, 300.0, 0.003)


def _body() -> ThermalLocation:
    # IMU boxes on the underframe below the heated cabin, near the joint: the cabin heating
    # and electronics bring them up by ~12 K within about 20 min; the box lags ~10 min; the
    # sun heats the body shell (roof, windows) and so the box, about 6 K at 800 W/m².
    return ThermalLocation(12.0, 1200.0, 600.0, 0.0075)


@dataclass(frozen=True, slots=True)
class ThermalDayParams:
    """The climate of a day and the thermal behaviour of the sensor locations [E].

    Parameters
    ----------
    ambient_mean_degc : float
        Mean of a day's mean ambient temperature, degC (10 °C: a temperate city's annual
        mean of daily means).
    ambient_mean_sigma_k : float
        Spread of a day's mean around it, 1 sigma, K (season and weather: about −5 to 25 °C
        over a year at 2 sigma).
    diurnal_range_k : float
        Daily maximum minus minimum of the ambient, K (8 K: a mixed temperate day).
    hour_of_min, hour_of_max : float
        Local hours of the ambient's minimum (near sunrise) and maximum (mid-afternoon), h.
    start_hour_range : (float, float)
        Range of the day's first pull-out from the depot (the first cold start), local hours,
        drawn uniformly (early service: 05:00-07:00).
    sunrise_hour, sunset_hour : float
        Local hours of sunrise and sunset, h (equinox).
    clear_sky_irradiance_w_m2 : float
        Peak irradiance on the vehicle under a clear sky, W/m² (about 800 at a mid-latitude
        equinox noon on a horizontal surface).
    overcast_transmittance : float
        Share of the clear-sky irradiance that reaches the vehicle under an overcast spell.
    cloud_fraction_range : (float, float)
        Range of the day's mean overcast share, drawn uniformly.
    cloud_spell_s : float
        Mean length of a clear plus an overcast spell, s (half an hour of passing clouds).
    joint, damper, body : ThermalLocation
        The three locations (see :data:`SENSOR_KIND_LOCATION`).
    """

    ambient_mean_degc: float = 10.0
    ambient_mean_sigma_k: float = 7.0
    diurnal_range_k: float = 8.0
    hour_of_min: float = 5.0
    hour_of_max: float = 15.0
    start_hour_range: tuple[float, float] = (5.0, 7.0)
    sunrise_hour: float = 6.0
    sunset_hour: float = 18.0
    clear_sky_irradiance_w_m2: float = 800.0
    overcast_transmittance: float = 0.3
    cloud_fraction_range: tuple[float, float] = (0.0, 1.0)
    cloud_spell_s: float = 1800.0
    joint: ThermalLocation = field(default_factory=_joint)
    damper: ThermalLocation = field(default_factory=_damper)
    body: ThermalLocation = field(default_factory=_body)

    def __post_init__(self) -> None:
        _check(math.isfinite(self.ambient_mean_degc), "ambient_mean_degc must be finite")
        _nonneg(self, "ambient_mean_sigma_k", "diurnal_range_k", "clear_sky_irradiance_w_m2")
        _positive(self, "cloud_spell_s")
        _check(
            0.0 <= self.hour_of_min < self.hour_of_max < 24.0,
            f"need 0 <= hour_of_min < hour_of_max < 24, were {self.hour_of_min}, "
            f"{self.hour_of_max}",
        )
        _check(
            0.0 <= self.sunrise_hour < self.sunset_hour <= 24.0,
            f"need 0 <= sunrise_hour < sunset_hour <= 24, were {self.sunrise_hour}, "
            f"{self.sunset_hour}",
        )
        lo, hi = self.start_hour_range
        _check(0.0 <= lo <= hi < 24.0, f"start_hour_range must lie in [0, 24), was {lo, hi}")
        lo, hi = self.cloud_fraction_range
        _check(0.0 <= lo <= hi <= 1.0, f"cloud_fraction_range must lie in [0, 1], was {lo, hi}")
        _check(
            0.0 <= self.overcast_transmittance <= 1.0,
            f"overcast_transmittance must lie in [0, 1], was {self.overcast_transmittance}",
        )

    def location(self, name: str) -> ThermalLocation:
        """The location ``"joint"``, ``"damper"`` or ``"body"``."""
        if name not in ("joint", "damper", "body"):
            raise ParameterError(f"thermal location must be joint, damper or body, was {name!r}")
        return getattr(self, name)


#: Thermal location of each kind of sensor with a temperature coefficient (layout
#: ``Component.sensor_kind``).
SENSOR_KIND_LOCATION = {
    "accelerometer": "joint",
    "angle_encoder": "joint",
    "pressure_transmitter": "damper",
    "imu": "body",
}


@dataclass(frozen=True, slots=True, eq=False)
class ThermalDay:
    """One drawn day (:func:`draw_thermal_day`).

    Attributes
    ----------
    params : ThermalDayParams
    start_hour : float
        Local hour of the day's first cold start, h.
    ambient_mean_degc : float
        The day's mean ambient, degC.
    cloud_fraction : float
        The day's mean overcast share.
    overcast_from_s, overcast_to_s : numpy.ndarray, shape (k,)
        Overcast spells, s after the day's first cold start (sorted, disjoint).
    """

    params: ThermalDayParams
    start_hour: float
    ambient_mean_degc: float
    cloud_fraction: float
    overcast_from_s: np.ndarray
    overcast_to_s: np.ndarray


def draw_thermal_day(
    params: ThermalDayParams, rng: np.random.Generator, horizon_s: float = 2 * _S_PER_DAY
) -> ThermalDay:
    """Draw a day: first pull-out hour, mean ambient, cloud fraction and overcast spells.

    Parameters
    ----------
    params : ThermalDayParams
    rng : numpy.random.Generator
        The day's generator (e.g. ``instance_rng(day_seed, "thermal_day")``).
    horizon_s : float
        Spells are drawn over this long after the first cold start, s (later times stay clear).
    """
    lo, hi = params.start_hour_range
    start = float(rng.uniform(lo, hi))
    mean = params.ambient_mean_degc + params.ambient_mean_sigma_k * float(rng.standard_normal())
    lo, hi = params.cloud_fraction_range
    cloud = float(rng.uniform(lo, hi))
    # alternating renewal process: clear spells of mean (1 - c)·T, overcast of mean c·T; twice
    # the cycles the horizon needs on average, so that they cover it
    n = 2 * int(math.ceil(horizon_s / params.cloud_spell_s)) + 8
    clear = rng.exponential(max(1.0 - cloud, 1e-9) * params.cloud_spell_s, n)
    overcast = rng.exponential(max(cloud, 1e-9) * params.cloud_spell_s, n)
    first_overcast = bool(rng.random() < cloud)
    lengths = np.empty(2 * n)
    lengths[0::2], lengths[1::2] = (overcast, clear) if first_overcast else (clear, overcast)
    edges = np.concatenate(([0.0], np.cumsum(lengths)))
    k0 = 0 if first_overcast else 1
    return ThermalDay(
        params,
        start,
        mean,
        cloud,
        np.ascontiguousarray(edges[k0:-1:2]),
        np.ascontiguousarray(edges[k0 + 1 :: 2]),
    )


def ambient_temperature_degc(day: ThermalDay, t_s: np.ndarray) -> np.ndarray:
    """Ambient air temperature at ``t_s`` (s after the day's first cold start), degC."""
    p = day.params
    hour = np.mod(day.start_hour + _time_vector(t_s) / _S_PER_H, 24.0)
    lo = day.ambient_mean_degc - 0.5 * p.diurnal_range_k
    rising = p.hour_of_max - p.hour_of_min
    since_min = np.mod(hour - p.hour_of_min, 24.0)
    up = since_min <= rising
    phase = np.where(up, since_min / rising, 1.0 + (since_min - rising) / (24.0 - rising))
    # 0 -> 1 over the rising hours (min to max), 1 -> 2 over the falling ones (max to min)
    return lo + p.diurnal_range_k * 0.5 * (1.0 - np.cos(np.pi * phase))


def irradiance_w_m2(day: ThermalDay, t_s: np.ndarray) -> np.ndarray:
    """Irradiance on the vehicle at ``t_s`` (s after the day's first cold start), W/m²."""
    p = day.params
    t = _time_vector(t_s)
    hour = np.mod(day.start_hour + t / _S_PER_H, 24.0)
    elevation = np.sin(np.pi * (hour - p.sunrise_hour) / (p.sunset_hour - p.sunrise_hour))
    clear = p.clear_sky_irradiance_w_m2 * np.where(
        (hour > p.sunrise_hour) & (hour < p.sunset_hour), np.maximum(elevation, 0.0), 0.0
    )
    if day.overcast_from_s.size == 0:
        return clear
    spell = np.searchsorted(day.overcast_from_s, t, side="right") - 1
    overcast = (spell >= 0) & (t < day.overcast_to_s[np.maximum(spell, 0)])
    return clear * np.where(overcast, p.overcast_transmittance, 1.0)


def location_temperature_degc(
    day: ThermalDay, location: str, t_s: np.ndarray, offset_s: float = 0.0
) -> np.ndarray:
    """True temperature of a thermal location after a cold start, degC.

    Parameters
    ----------
    day : ThermalDay
    location : {"joint", "damper", "body"}
    t_s : numpy.ndarray, shape (n,)
        Increasing times since the cold start, s (>= 0).
    offset_s : float
        The cold start is ``offset_s`` after the day's first one, s (>= 0): the ambient and
        the sun are those of that time of day.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    t = _time_vector(t_s)
    _check(math.isfinite(offset_s) and offset_s >= 0.0, f"offset_s must be >= 0, was {offset_s}")
    if t.size == 0:
        return np.empty(0)
    _check(bool(t[0] >= 0.0 and np.all(np.diff(t) >= 0.0)), "t_s must be >= 0 and increasing")
    loc = day.params.location(location)
    # the recursion on a 1 s grid from the cold start, then read at the requested times
    n = int(math.ceil(float(t[-1]) / THERMAL_STEP_S)) + 2
    grid = np.arange(n) * THERMAL_STEP_S
    heat = -np.expm1(-grid / loc.heat_time_constant_s)
    ambient = ambient_temperature_degc(day, offset_s + grid)
    equilibrium = (
        ambient
        + loc.rise_k * heat
        + loc.sun_gain_k_per_w_m2 * irradiance_w_m2(day, offset_s + grid)
    )
    temp = _first_order_lag(equilibrium, loc.package_time_constant_s, THERMAL_STEP_S, ambient[0])
    return np.interp(t, grid, temp)


def _first_order_lag(u: np.ndarray, tau_s: float, dt_s: float, start: float) -> np.ndarray:
    """Bilinear discretisation of ``tau·dT/dt = u − T`` from ``T(0) = start``."""
    import scipy.signal  # costly at start-up; only the stream generator needs it

    c = (dt_s - 2.0 * tau_s) / (dt_s + 2.0 * tau_s)
    k = dt_s / (2.0 * tau_s + dt_s)
    # T[i] = k (u[i] + u[i-1]) - c T[i-1] from T[0] = start (lfilter's state before u[1]:
    # k u[0] - c T[0])
    out = np.empty_like(u)
    out[0] = start
    if u.size > 1:
        out[1:], _ = scipy.signal.lfilter([k, k], [1.0, c], u[1:], zi=[k * u[0] - c * start])
    return out
