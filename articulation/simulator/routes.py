"""Routes: sequences of driving legs composed into steer and speed profiles for one long run.

The paper's manoeuvres (section 2.5, Table 2; spec section 10) are single events: a 90-degree
turn or a lane change at one speed. Condition monitoring and the fault campaigns need long drives
that mix them with straight running, speed changes and stops, as a city bus drives. A route is a
list of *legs*; :func:`compose_route` turns it into the two inputs of
:class:`articulation.simulator.simulation.Simulator` (the road-wheel steer angle of axle 1 and the
speed set point, both :class:`articulation.simulator.inputs.Profile`) plus a timeline saying which
leg is driven when.

Legs (all SI inside; speeds m/s, distances m, times s, angles rad):

* :class:`Straight` - drive straight at a target speed for a distance or a duration; a change
  from the current speed comes first, as a linear ramp at the leg's acceleration limit;
* :class:`Turn` - a turn of a given radius and heading change at the current speed, with the
  trapezoidal steer of spec 10.1 whose plateau is sized by the free-joint steady-state turn
  (:func:`articulation.simulator.manoeuvres.steady_turn`);
* :class:`SteerTurn` - a turn at a given road-wheel steer angle (up to the steering lock) at
  the current speed, walking pace included, its hold sized kinematically for a heading change:
  the tight turns of a depot, where the free-joint steady turn has no solution;
* :class:`LaneChange` - the single-sine lane change of spec 10.2 at the current speed, amplitude
  calibrated by :func:`articulation.simulator.manoeuvres.lane_change`;
* :class:`Stop` - brake to standstill at a deceleration limit and dwell (a bus stop).

A :class:`RouteDraft` draws a route of an exact length: candidate legs are kept if they fit,
and straight running at the last speed fills the rest. :func:`city_route` draws a mixed route
of a given length from a ``numpy.random.Generator``: straight running at speeds inside a band
(default 20-60 km/h), bends, intersection turns, lane changes and bus stops. Turn radii respect
a lateral-acceleration limit, so the route stays in the operating range of the planar model
(spec section 1, no roll-over). The other drive profiles (fast suburban roads, repeated lane
changes, depot manoeuvring) and the registry of all of them are in
:mod:`articulation.simulator.profiles`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt

from articulation.errors import ParameterError
from articulation.plant import STEER_LOCK_RAD
from articulation.simulator.inputs import Profile
from articulation.simulator.manoeuvres import (
    LANE_PERIOD_S,
    LANE_WIDTH_M,
    RAMP_S,
    Manoeuvre,
    lane_change,
    steady_turn,
)
from articulation.simulator.parameters import BusModel
from articulation.units import kmh_to_mps

__all__ = [
    "DEFAULT_ACCEL_MPS2",
    "MIN_LANE_CHANGE_LENGTH_M",
    "LaneChange",
    "Leg",
    "LegSpan",
    "Route",
    "RouteDraft",
    "SteerTurn",
    "Stop",
    "Straight",
    "Turn",
    "city_route",
    "compose_route",
    "draw_speed_kmh",
    "lane_change_period_s",
    "validated_generator",
    "validated_range",
]

#: Default acceleration / deceleration limit of a speed change, m/s^2 (a comfortable city-bus
#: value; passenger standing comfort is usually quoted at 1-1.5 m/s^2) [E].
DEFAULT_ACCEL_MPS2 = 1.0
#: Smallest speed at which a turn or a lane change is sized, m/s (the steady-turn solve needs
#: forward motion).
MIN_MANOEUVRE_SPEED_MPS = 1.0
#: Smallest speed of a :class:`SteerTurn`, m/s: five times the 0.1 m/s below which the tyre
#: model holds the forward velocity of its slip angle (``dynamics.dugoff_lateral``), so a
#: steered bus always rolls where the slip is that of its own speed.
MIN_STEER_TURN_SPEED_MPS = 0.5
#: Default time to wind the steer of a :class:`SteerTurn` on and off, s [E]: a driver turns a
#: bus's wheel from straight to lock (about 800 deg of steering wheel at ratio 20) in 2-4 s.
STEER_TURN_RAMP_S = 3.0
#: Shortest lane change of a drawn route, m [E]: at low speed a bus moves over 2.5 m in no
#: less than about 20 m (the 4 s sine of spec 10.2 at 10 km/h is 11 m long and needs 37 deg of
#: steer, near full lock). From 18 km/h the 4 s sine is longer than this and is used as it is.
MIN_LANE_CHANGE_LENGTH_M = 20.0

_LINEAR = 0.0


def _finite(name: str, value: float, *, positive: bool = False, nonneg: bool = False) -> float:
    value = float(value)
    if not math.isfinite(value) or (positive and value <= 0) or (nonneg and value < 0):
        need = "> 0" if positive else (">= 0" if nonneg else "finite")
        raise ParameterError(f"{name} must be finite and {need}, was {value}")
    return value


def validated_generator(rng: object) -> np.random.Generator:
    """``rng`` if it is a ``numpy.random.Generator``; ParameterError otherwise."""
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, was {type(rng).__name__}")
    return rng


def validated_range(name: str, pair: Sequence[float]) -> tuple[float, float]:
    """``(low, high)`` as floats if finite with 0 < low <= high; ParameterError naming
    ``name`` otherwise (speed bands, acceleration ranges, durations of drawn legs)."""
    lo, hi = (float(v) for v in pair)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ParameterError(f"{name} must satisfy 0 < low <= high, was {tuple(pair)}")
    return lo, hi


def lane_change_period_s(speed_mps: float) -> float:
    """Period of a drawn lane change at ``speed_mps`` (m/s), s: the 4 s of spec 10.2, longer
    below 18 km/h so that the lane change is at least :data:`MIN_LANE_CHANGE_LENGTH_M` long."""
    return max(LANE_PERIOD_S, MIN_LANE_CHANGE_LENGTH_M / speed_mps)


def _direction_sign(direction: str) -> float:
    if direction == "left":
        return 1.0
    if direction == "right":
        return -1.0
    raise ParameterError(f"direction must be 'left' or 'right', was {direction!r}")


@dataclass(frozen=True, slots=True)
class Straight:
    """Straight running at ``speed_mps`` (m/s, >= 0).

    Exactly one of ``distance_m`` (m, total distance of the leg, ramp included) or ``duration_s``
    (s, total time of the leg, ramp included) is given. If the current speed differs, the leg
    starts with a linear ramp at ``accel_mps2`` (m/s^2, > 0); a leg too short for its ramp is
    rejected when the route is composed.
    """

    speed_mps: float
    distance_m: float | None = None
    duration_s: float | None = None
    accel_mps2: float = DEFAULT_ACCEL_MPS2

    def __post_init__(self) -> None:
        _finite("Straight.speed_mps", self.speed_mps, nonneg=True)
        _finite("Straight.accel_mps2", self.accel_mps2, positive=True)
        if (self.distance_m is None) == (self.duration_s is None):
            raise ParameterError("Straight needs exactly one of distance_m or duration_s")
        if self.distance_m is not None:
            _finite("Straight.distance_m", self.distance_m, positive=True)
        if self.duration_s is not None:
            _finite("Straight.duration_s", self.duration_s, positive=True)


@dataclass(frozen=True, slots=True)
class Turn:
    """A turn at the current speed: radius of the front-axle path (m), heading change (rad).

    The steer is the trapezoid of spec 10.1: ramp up in ``ramp_s`` (s), hold the steady-turn
    steer angle, ramp down; the hold is chosen so that the heading changes by about
    ``angle_rad`` (the yaw rate of the steady turn times the time between the ramps' midpoints).
    For small angles the ramp is shortened to half the turning time.

    The sizing is the free-joint steady turn. Below its valve set point the damper keeps the
    joint nearly locked (spec 7.2), so gentle bends (radius above about 100 m at 40-50 km/h)
    are driven at a larger radius than sized: measured 277 m instead of 160 m at 50 km/h, while
    intersection turns (20 km/h, 20 m) come within 1 % (``tests/simulator/test_routes.py``).
    """

    radius_m: float
    direction: str = "left"
    angle_rad: float = math.pi / 2
    ramp_s: float = RAMP_S

    def __post_init__(self) -> None:
        _finite("Turn.radius_m", self.radius_m, positive=True)
        _direction_sign(self.direction)
        _finite("Turn.angle_rad", self.angle_rad, positive=True)
        if self.angle_rad > math.pi:
            raise ParameterError(f"Turn.angle_rad must be at most pi, was {self.angle_rad}")
        _finite("Turn.ramp_s", self.ramp_s, positive=True)


@dataclass(frozen=True, slots=True)
class SteerTurn:
    """A turn at road-wheel steer ``steer_rad`` (rad, in (0, steering lock]) at the current
    speed: ramp the steer on in ``ramp_s`` (s), hold it, ramp it off.

    The hold is sized for a heading change of ``angle_rad`` (rad, up to a full circle) by the
    kinematic single-track bus: the front unit yaws at ``u·tan(phi)/(a1 + b2)`` when axle 2
    does not slip, so the trapezoid turns it by
    ``(u/(a1 + b2))·(2·ramp·(-ln cos phi)/phi + hold·tan phi)``. If the two ramps alone turn it
    further, they are shortened and there is no hold. At walking pace the slip angles stay
    small (a few degrees, mostly where the joint is held at its end stop), so the bus drives
    close to that sizing; the steady turn of :class:`Turn` has no free-joint solution this
    tight (below a front-axle path radius of about 9 m, where the joint would pass its stop).
    The speed must be at least :data:`MIN_STEER_TURN_SPEED_MPS`.
    """

    steer_rad: float
    direction: str = "left"
    angle_rad: float = math.pi / 2
    ramp_s: float = STEER_TURN_RAMP_S

    def __post_init__(self) -> None:
        _finite("SteerTurn.steer_rad", self.steer_rad, positive=True)
        if self.steer_rad > STEER_LOCK_RAD:
            raise ParameterError(
                f"SteerTurn.steer_rad must be at most the steering lock "
                f"{math.degrees(STEER_LOCK_RAD):g} deg, was {math.degrees(self.steer_rad):.3g} deg"
            )
        _direction_sign(self.direction)
        _finite("SteerTurn.angle_rad", self.angle_rad, positive=True)
        if self.angle_rad > 2 * math.pi:
            raise ParameterError(f"SteerTurn.angle_rad must be at most 2 pi, was {self.angle_rad}")
        _finite("SteerTurn.ramp_s", self.ramp_s, positive=True)


@dataclass(frozen=True, slots=True)
class LaneChange:
    """Single-sine lane change of ``width_m`` (m) in ``period_s`` (s) at the current speed."""

    direction: str = "left"
    width_m: float = LANE_WIDTH_M
    period_s: float = LANE_PERIOD_S

    def __post_init__(self) -> None:
        _direction_sign(self.direction)
        _finite("LaneChange.width_m", self.width_m, positive=True)
        _finite("LaneChange.period_s", self.period_s, positive=True)


@dataclass(frozen=True, slots=True)
class Stop:
    """Brake from the current speed to standstill at ``decel_mps2`` (m/s^2), then wait
    ``dwell_s`` (s, >= 0). The next :class:`Straight` accelerates away."""

    dwell_s: float
    decel_mps2: float = DEFAULT_ACCEL_MPS2

    def __post_init__(self) -> None:
        _finite("Stop.dwell_s", self.dwell_s, nonneg=True)
        _finite("Stop.decel_mps2", self.decel_mps2, positive=True)


Leg = Straight | Turn | SteerTurn | LaneChange | Stop


@dataclass(frozen=True, slots=True)
class LegSpan:
    """Where one leg lies on the route's clock.

    Attributes
    ----------
    kind : str
        ``"straight"``, ``"turn"``, ``"lane_change"`` or ``"stop"``.
    t_start_s, t_end_s : float
        Start and end of the leg, s.
    speed_start_mps, speed_end_mps : float
        Speed set point at the start and at the end of the leg, m/s.
    info : dict
        Sizing facts (turn: radius, steer amplitude, yaw rate; lane change: amplitude).
    """

    kind: str
    t_start_s: float
    t_end_s: float
    speed_start_mps: float
    speed_end_mps: float
    info: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "kind": self.kind,
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "speed_start_mps": self.speed_start_mps,
            "speed_end_mps": self.speed_end_mps,
            **self.info,
        }


@dataclass(frozen=True, slots=True)
class Route:
    """A composed route: inputs for the simulator and the timeline of its legs.

    Attributes
    ----------
    legs : tuple of Leg
        The legs as given.
    spans : tuple of LegSpan
        One per leg, contiguous from t = 0 to ``duration_s``.
    steer : Profile
        Road-wheel steer angle of axle 1, rad.
    speed : Profile
        Speed set point, m/s.
    duration_s : float
        Length of the route, s.
    """

    legs: tuple
    spans: tuple[LegSpan, ...]
    steer: Profile
    speed: Profile
    duration_s: float

    @property
    def initial_speed_mps(self) -> float:
        """Speed set point at t = 0, m/s."""
        return self.spans[0].speed_start_mps

    def leg_index_at(self, t_s: npt.ArrayLike) -> np.ndarray:
        """Index into :attr:`spans` of the leg driven at ``t_s`` (s, any shape); int array."""
        starts = np.array([s.t_start_s for s in self.spans])
        t = np.asarray(t_s, dtype=float)
        return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(self.spans) - 1)

    def shares(self) -> dict[str, float]:
        """Fraction of the route's time spent in each leg kind."""
        out: dict[str, float] = {}
        for s in self.spans:
            out[s.kind] = out.get(s.kind, 0.0) + float(s.t_end_s - s.t_start_s) / self.duration_s
        return out

    def manoeuvre(self) -> Manoeuvre:
        """The route as a :class:`~articulation.simulator.manoeuvres.Manoeuvre` of kind
        ``"route"`` (steer input over the whole run), its timeline in ``info["legs"]``."""
        return Manoeuvre(
            kind="route",
            speed_mps=self.initial_speed_mps,
            steer=self.steer,
            speed=self.speed,
            duration_s=self.duration_s,
            t_start_s=0.0,
            t_end_steer_s=self.duration_s,
            info={"legs": [s.as_dict() for s in self.spans], "shares": self.shares()},
        )


class _Builder:
    """Accumulates contiguous steer rows and speed knots while legs are appended."""

    def __init__(self, speed_mps: float) -> None:
        self.t = 0.0
        self.v = speed_mps
        self.steer_rows: list[tuple[float, float, float, float, float]] = []
        self.speed_t = [0.0]
        self.speed_v = [speed_mps]
        self.spans: list[LegSpan] = []

    def straight_steer(self, t1: float) -> None:
        if t1 > self.t:
            self.steer_rows.append((self.t, t1, _LINEAR, 0.0, 0.0))

    def speed_knot(self, t: float, v: float) -> None:
        if t > self.speed_t[-1] + 1e-12:
            self.speed_t.append(t)
            self.speed_v.append(v)

    def span(self, kind: str, t1: float, v0: float, info: dict | None = None) -> None:
        self.spans.append(LegSpan(kind, self.t, t1, v0, self.v, info or {}))
        self.t = t1

    def copy(self) -> _Builder:
        other = _Builder.__new__(_Builder)
        other.t, other.v = self.t, self.v
        other.steer_rows = list(self.steer_rows)
        other.speed_t, other.speed_v = list(self.speed_t), list(self.speed_v)
        other.spans = list(self.spans)
        return other

    def add(self, leg, model: BusModel, index: int) -> None:
        if isinstance(leg, Straight):
            _add_straight(self, leg)
        elif isinstance(leg, Turn):
            _add_turn(self, leg, model)
        elif isinstance(leg, SteerTurn):
            _add_steer_turn(self, leg, model)
        elif isinstance(leg, LaneChange):
            _add_lane_change(self, leg, model)
        elif isinstance(leg, Stop):
            _add_stop(self, leg)
        else:
            raise ParameterError(f"leg {index} is not a route leg: {leg!r}")

    def route(self, legs: tuple) -> Route:
        speed_t, speed_v = list(self.speed_t), list(self.speed_v)
        if self.t > speed_t[-1] + 1e-12:
            speed_t.append(self.t)
            speed_v.append(self.v)
        if len(speed_t) == 1:  # a single instant: hold the speed over the route
            speed_t.append(max(self.t, 1.0))
            speed_v.append(self.v)
        speed_rows = tuple(
            (t0, t1, _LINEAR, v0, v1)
            for t0, t1, v0, v1 in zip(
                speed_t[:-1], speed_t[1:], speed_v[:-1], speed_v[1:], strict=True
            )
        )
        return Route(
            legs=legs,
            spans=tuple(self.spans),
            steer=Profile(tuple(self.steer_rows)),
            speed=Profile(speed_rows),
            duration_s=self.t,
        )


def _ramp(v0: float, v1: float, accel: float) -> tuple[float, float]:
    """Duration (s) and distance (m) of a linear speed change from v0 to v1 at ``accel``."""
    t = abs(v1 - v0) / accel
    return t, 0.5 * (v0 + v1) * t


def _add_straight(b: _Builder, leg: Straight) -> None:
    v0 = b.v
    t_ramp, d_ramp = _ramp(v0, leg.speed_mps, leg.accel_mps2)
    if leg.duration_s is not None:
        total = leg.duration_s
        if total < t_ramp - 1e-9:
            raise ParameterError(
                f"straight leg of {total} s is shorter than its speed ramp "
                f"{v0:.2f} -> {leg.speed_mps:.2f} m/s at {leg.accel_mps2} m/s^2 ({t_ramp:.2f} s)"
            )
    else:
        rest = cast(float, leg.distance_m) - d_ramp  # a Straight has one of the two
        if rest < -1e-9:
            raise ParameterError(
                f"straight leg of {leg.distance_m} m is shorter than its speed ramp "
                f"({d_ramp:.1f} m)"
            )
        if rest > 1e-9 and leg.speed_mps == 0.0:
            raise ParameterError("a straight leg at 0 m/s needs a duration, not a distance")
        total = t_ramp + (rest / leg.speed_mps if rest > 1e-9 else 0.0)
    t1 = b.t + total
    if t_ramp > 0:
        b.speed_knot(b.t, v0)
        b.speed_knot(b.t + t_ramp, leg.speed_mps)
    b.straight_steer(t1)
    b.v = leg.speed_mps
    b.span("straight", t1, v0, {"distance_m": d_ramp + leg.speed_mps * (total - t_ramp)})


def _need_speed(b: _Builder, what: str, least_mps: float = MIN_MANOEUVRE_SPEED_MPS) -> float:
    if b.v < least_mps:
        raise ParameterError(
            f"a {what} needs forward speed (>= {least_mps} m/s); "
            f"the route is at {b.v:.2f} m/s there: put a Straight before it"
        )
    return b.v


def _add_turn(b: _Builder, leg: Turn, model: BusModel) -> None:
    v = _need_speed(b, "turn")
    ss = {k: float(val) for k, val in steady_turn(model, v, leg.radius_m).items()}
    turning_s = leg.angle_rad / abs(ss["omega_radps"])
    ramp = min(leg.ramp_s, 0.5 * turning_s)
    hold = turning_s - ramp
    sign = _direction_sign(leg.direction)
    phi = sign * ss["phi_rad"]
    t0 = b.t
    rows = [(t0, t0 + ramp, _LINEAR, 0.0, phi)]
    if hold > 1e-9:
        rows.append((t0 + ramp, t0 + ramp + hold, _LINEAR, phi, phi))
    t_end = t0 + 2 * ramp + hold
    rows.append((rows[-1][1], t_end, _LINEAR, phi, 0.0))
    b.steer_rows.extend(rows)
    b.span(
        "turn",
        t_end,
        v,
        {
            "radius_m": leg.radius_m,
            "direction": leg.direction,
            "angle_rad": leg.angle_rad,
            "steer_amplitude_rad": phi,
            "yaw_rate_radps": sign * ss["omega_radps"],
            "gamma_steady_rad": sign * ss["gamma_rad"],
            "ramp_s": ramp,
            "hold_s": hold,
        },
    )


def _add_steer_turn(b: _Builder, leg: SteerTurn, model: BusModel) -> None:
    v = _need_speed(b, "steer turn", MIN_STEER_TURN_SPEED_MPS)
    phi = leg.steer_rad
    wheelbase = model.vehicle.a1 + model.vehicle.b2
    yaw_rate = v * math.tan(phi) / wheelbase  # kinematic, axle 2 without slip
    # heading turned by one linear ramp of the steer: (v/L) * ramp * (-ln cos phi) / phi
    ramp_per_s = v * -math.log(math.cos(phi)) / (phi * wheelbase)
    ramp = leg.ramp_s
    hold = (leg.angle_rad - 2 * ramp * ramp_per_s) / yaw_rate
    if hold < 0.0:
        ramp, hold = leg.angle_rad / (2 * ramp_per_s), 0.0
    sign = _direction_sign(leg.direction)
    t0 = b.t
    rows = [(t0, t0 + ramp, _LINEAR, 0.0, sign * phi)]
    if hold > 1e-9:
        rows.append((t0 + ramp, t0 + ramp + hold, _LINEAR, sign * phi, sign * phi))
    t_end = rows[-1][1] + ramp
    rows.append((rows[-1][1], t_end, _LINEAR, sign * phi, 0.0))
    b.steer_rows.extend(rows)
    b.span(
        "turn",
        t_end,
        v,
        {
            "direction": leg.direction,
            "angle_rad": leg.angle_rad,
            "steer_amplitude_rad": sign * phi,
            "yaw_rate_radps": sign * yaw_rate,
            "radius_m": wheelbase / math.sin(phi),  # front-axle path, kinematic
            "ramp_s": ramp,
            "hold_s": hold,
            "sizing": "kinematic",
        },
    )


def _add_lane_change(b: _Builder, leg: LaneChange, model: BusModel) -> None:
    v = _need_speed(b, "lane change")
    amp = float(lane_change(model, v, leg.width_m, leg.period_s).steer_amplitude_rad)
    amp *= _direction_sign(leg.direction)
    t_end = b.t + leg.period_s
    b.steer_rows.append((b.t, t_end, 1.0, amp, 0.0))
    b.span(
        "lane_change",
        t_end,
        v,
        {
            "direction": leg.direction,
            "width_m": leg.width_m,
            "period_s": leg.period_s,
            "steer_amplitude_rad": amp,
        },
    )


def _add_stop(b: _Builder, leg: Stop) -> None:
    v0 = b.v
    t_ramp, d_ramp = _ramp(v0, 0.0, leg.decel_mps2)
    t1 = b.t + t_ramp + leg.dwell_s
    if t1 <= b.t:
        raise ParameterError("a stop at standstill needs a positive dwell_s")
    b.speed_knot(b.t, v0)
    b.speed_knot(b.t + t_ramp, 0.0)
    b.straight_steer(t1)
    b.v = 0.0
    b.span("stop", t1, v0, {"braking_distance_m": d_ramp, "dwell_s": leg.dwell_s})


def compose_route(
    legs: Sequence[Leg], model: BusModel | None = None, initial_speed_mps: float | None = None
) -> Route:
    """Compose legs into a :class:`Route` (steer and speed profiles plus the timeline).

    Parameters
    ----------
    legs : sequence of Straight, Turn, SteerTurn, LaneChange, Stop
        Driven in order from t = 0.
    model : BusModel, optional
        Vehicle used to size turns (steady-state turn, spec 10.1) and lane changes (calibration,
        spec 10.2); default the empty bus of Table 1.
    initial_speed_mps : float, optional
        Speed at t = 0, m/s; default the first leg's target speed if it is a :class:`Straight`,
        else an error.

    Returns
    -------
    Route

    Raises
    ------
    ParameterError
        For an empty route, an unknown leg, a turn or lane change at standstill (a steer turn
        below :data:`MIN_STEER_TURN_SPEED_MPS`), or a straight leg too short for its speed
        ramp.
    """
    legs = tuple(legs)
    if not legs:
        raise ParameterError("a route needs at least one leg")
    model = BusModel.for_load("empty") if model is None else model
    if initial_speed_mps is None:
        if not isinstance(legs[0], Straight):
            raise ParameterError("give initial_speed_mps when the first leg is not a Straight")
        initial_speed_mps = legs[0].speed_mps
    b = _Builder(_finite("initial_speed_mps", initial_speed_mps, nonneg=True))
    for i, leg in enumerate(legs):
        b.add(leg, model, i)
    return b.route(legs)


class RouteDraft:
    """A route being drawn to an exact length: candidate legs are tried in turn and kept if
    they fit; :meth:`finish` fills the rest with straight running at the last speed.

    Parameters
    ----------
    duration_s : float
        Length of the finished route, s (> 0).
    speed_mps : float
        Speed at t = 0, m/s (>= 0).
    model : BusModel, optional
        Vehicle for sizing turns and lane changes (default the empty bus).
    """

    def __init__(self, duration_s: float, speed_mps: float, model: BusModel | None = None) -> None:
        self.duration_s = _finite("duration_s", duration_s, positive=True)
        self.model = BusModel.for_load("empty") if model is None else model
        self._builder = _Builder(_finite("speed_mps", speed_mps, nonneg=True))
        self._legs: list = []

    @property
    def t_s(self) -> float:
        """End of the legs kept so far, s."""
        return self._builder.t

    @property
    def speed_mps(self) -> float:
        """Speed set point at :attr:`t_s`, m/s."""
        return self._builder.v

    @property
    def remaining_s(self) -> float:
        """Time left to fill, s."""
        return self.duration_s - self._builder.t

    def take(self, legs: Sequence[Leg]) -> bool:
        """Keep ``legs`` if they compose after the legs kept so far (a leg the route refuses
        there, such as a turn at standstill, is not kept) and end at least 1 s before the
        route's end; True if kept."""
        trial = self._builder.copy()
        try:
            for leg in legs:
                trial.add(leg, self.model, len(self._legs))
        except ParameterError:
            return False
        if trial.t > self.duration_s - 1.0:
            return False
        self._legs.extend(legs)
        self._builder = trial
        return True

    def finish(self) -> Route:
        """The route: the legs kept, then straight running at the last speed to the end."""
        rest = self.duration_s - self._builder.t
        if rest > 1e-9:
            last = Straight(self._builder.v, duration_s=rest)
            self._builder.add(last, self.model, len(self._legs))
            self._legs.append(last)
        return self._builder.route(tuple(self._legs))


# ------------------------------------------------------------------------------------------
# Random city routes
# ------------------------------------------------------------------------------------------

#: Leg mix of :func:`city_route` (probabilities of the next event) [E].
CITY_LEG_MIX = {
    "cruise": 0.30,
    "bend": 0.15,
    "intersection": 0.15,
    "lane_change": 0.25,
    "stop": 0.15,
}
#: Lateral-acceleration limits used to size bends and intersection turns, m/s^2 [E]: bends are
#: driven at 0.8-1.5 m/s^2, an intersection turn at most at 2.5 m/s^2 (city-bus practice).
BEND_LATERAL_ACCEL_MPS2 = (0.8, 1.5)
TURN_MAX_LATERAL_ACCEL_MPS2 = 2.5
#: Speed grid of the drawn set points, km/h: lane-change calibrations are cached per speed, so
#: a coarse grid keeps a long route cheap to compose.
SPEED_GRID_KMH = 5.0


def draw_speed_kmh(
    rng: np.random.Generator, lo: float, hi: float, step_kmh: float = SPEED_GRID_KMH
) -> float:
    """A speed drawn uniformly from the grid of ``step_kmh`` inside [lo, hi], km/h; uniform in
    [lo, hi] if no grid point lies inside."""
    grid = np.arange(math.ceil(lo / step_kmh), math.floor(hi / step_kmh) + 1)
    if grid.size == 0:
        return float(rng.uniform(lo, hi))
    return float(step_kmh * rng.choice(grid))


def city_route(
    duration_s: float,
    rng: np.random.Generator,
    speed_band_kmh: tuple[float, float] = (20.0, 60.0),
    model: BusModel | None = None,
    *,
    stops: bool = True,
    accel_mps2: tuple[float, float] = (0.8, 1.2),
) -> Route:
    """A random mixed city route of exactly ``duration_s`` seconds.

    Events are drawn from :data:`CITY_LEG_MIX`: cruising at a new speed of the band (10-30 s,
    speed ramps at an acceleration drawn from ``accel_mps2``), bends (15-45 degrees at the
    current speed, radius from a lateral acceleration in :data:`BEND_LATERAL_ACCEL_MPS2`),
    intersection turns (90 degrees at the lowest 10 km/h of the band, radius 15-30 m
    and at most :data:`TURN_MAX_LATERAL_ACCEL_MPS2`), lane changes out and back (2.5 m in 4 s
    each, spec 10.2; at least :data:`MIN_LANE_CHANGE_LENGTH_M` long, so slower below 18 km/h)
    and bus stops (dwell 5-20 s). Every turn and lane change is followed by 3-8 s straight
    running so that the articulation settles. The last leg is straight running at the current
    speed that fills the remaining time. Speeds are drawn on a 5 km/h grid inside the band.
    Bands from 10 km/h up to 80 km/h are drawn alike: at 10 km/h bends and intersection turns
    have the 15 m floor of their radius, lane changes take 7.2 s.

    Parameters
    ----------
    duration_s : float
        Length of the route, s (> 0).
    rng : numpy.random.Generator
        Source of every random choice; the same generator state gives the same route.
    speed_band_kmh : (float, float)
        Lowest and highest cruising speed, km/h (0 < low <= high).
    model : BusModel, optional
        Vehicle for sizing turns and lane changes (default the empty bus).
    stops : bool
        Include bus stops (speed 0 during the dwell).
    accel_mps2 : (float, float)
        Range of the acceleration / deceleration limits drawn per speed change, m/s^2.

    Returns
    -------
    Route
    """
    duration_s = _finite("duration_s", duration_s, positive=True)
    validated_generator(rng)
    lo, hi = validated_range("speed_band_kmh", speed_band_kmh)
    a_lo, a_hi = validated_range("accel_mps2", accel_mps2)
    model = BusModel.for_load("empty") if model is None else model
    kinds = list(CITY_LEG_MIX)
    if not stops:
        kinds.remove("stop")
    p = np.array([CITY_LEG_MIX[k] for k in kinds])
    p /= p.sum()

    draft = RouteDraft(duration_s, kmh_to_mps(draw_speed_kmh(rng, lo, hi)), model)

    def accel() -> float:
        return float(rng.uniform(a_lo, a_hi))

    def settle() -> Straight:
        return Straight(draft.speed_mps, duration_s=float(rng.uniform(3.0, 8.0)))

    failures = 0
    while draft.remaining_s > 1.0 and failures < 20:
        v = draft.speed_mps
        kind = kinds[int(rng.choice(len(kinds), p=p))]
        direction = "left" if rng.random() < 0.5 else "right"
        ok = False
        if kind == "cruise" or v < MIN_MANOEUVRE_SPEED_MPS:
            v_new = kmh_to_mps(draw_speed_kmh(rng, lo, hi))
            a = accel()
            hold = float(rng.uniform(10.0, 30.0))
            ok = draft.take([Straight(v_new, duration_s=abs(v_new - v) / a + hold, accel_mps2=a)])
        elif kind == "bend":
            a_lat = float(rng.uniform(*BEND_LATERAL_ACCEL_MPS2))
            radius = max(15.0, v * v / a_lat)
            angle = math.radians(float(rng.uniform(15.0, 45.0)))
            ok = draft.take([Turn(radius, direction, angle), settle()])
        elif kind == "intersection":
            v_turn = kmh_to_mps(draw_speed_kmh(rng, lo, min(hi, lo + 10.0)))
            radius = max(float(rng.uniform(15.0, 30.0)), v_turn**2 / TURN_MAX_LATERAL_ACCEL_MPS2)
            a = accel()
            approach = Straight(v_turn, duration_s=abs(v_turn - v) / a + 2.0, accel_mps2=a)
            ok = draft.take(
                [
                    approach,
                    Turn(radius, direction),
                    Straight(v_turn, duration_s=float(rng.uniform(3.0, 8.0))),
                ]
            )
        elif kind == "lane_change":  # out and back, as round a stopped vehicle
            back = "right" if direction == "left" else "left"
            period = lane_change_period_s(v)
            ok = draft.take(
                [
                    LaneChange(direction, period_s=period),
                    settle(),
                    LaneChange(back, period_s=period),
                    settle(),
                ]
            )
        elif kind == "stop":
            ok = draft.take([Stop(float(rng.uniform(5.0, 20.0)), accel())])
        failures = 0 if ok else failures + 1
    return draft.finish()
