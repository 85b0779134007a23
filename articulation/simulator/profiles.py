"""Drive profiles: the kinds of drive an evaluation spans, each a seeded route of exact length.

A drive profile is a pure function ``(duration_s, rng, model, **parameters) -> Route``: the same
generator state gives the same :class:`~articulation.simulator.routes.Route`, exactly
``duration_s`` long, its legs drawn from a documented mix inside a speed band. The profiles are
what a city bus drives on its working day:

* ``city`` - :func:`articulation.simulator.routes.city_route`: cruising, bends, intersection
  turns, lane changes and stops at 20-60 km/h (bands from 10 km/h work alike);
* ``suburban`` - :func:`suburban_route`: fast suburban and ring roads at 50-80 km/h, long
  gentle bends, lane changes at speed, few stops;
* ``lane_changes`` - :func:`lane_change_route`: repeated lane changes at one speed (default
  80 km/h) spaced by straight running;
* ``depot`` - :func:`depot_route`: manoeuvring in a depot at walking pace (3-8 km/h): creeping,
  stops and tight turns near full steering lock into bays.

:data:`DRIVE_PROFILES` names them, with each one's default speed band, so that a campaign spec
can name a profile; :class:`DriveProfile` calls them all alike. The scripted depot check (both
end stops pressed) is a manoeuvre, :func:`articulation.simulator.manoeuvres.depot_check`.

Speeds are set points (the speed profile the PI follows); accelerations are the limits of the
linear ramps. Every random choice comes from the ``rng`` passed in, in a fixed order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from articulation.errors import ParameterError
from articulation.plant import STEER_LOCK_RAD
from articulation.simulator.manoeuvres import LANE_PERIOD_S, LANE_WIDTH_M
from articulation.simulator.parameters import BusModel
from articulation.simulator.routes import (
    MIN_MANOEUVRE_SPEED_MPS,
    MIN_STEER_TURN_SPEED_MPS,
    LaneChange,
    Route,
    RouteDraft,
    SteerTurn,
    Stop,
    Straight,
    Turn,
    city_route,
    draw_speed_kmh,
    lane_change_period_s,
    validated_generator,
    validated_range,
)
from articulation.units import kmh_to_mps, mps_to_kmh

__all__ = [
    "DEPOT_LEG_MIX",
    "DRIVE_PROFILES",
    "SUBURBAN_LEG_MIX",
    "DriveProfile",
    "depot_route",
    "lane_change_route",
    "suburban_route",
]

#: Leg mix of :func:`suburban_route` (probabilities of the next event) [E]: ring roads are
#: mostly cruising and long bends, with overtaking and merging; stops are rare.
SUBURBAN_LEG_MIX = {"cruise": 0.40, "bend": 0.30, "lane_change": 0.22, "stop": 0.08}
#: Lateral acceleration of a suburban bend, m/s^2 [E]: gentle, 0.5-1.2 (radii of 160-400 m at
#: 50 km/h, 400-1000 m at 80 km/h: ring-road and trunk-road bends).
SUBURBAN_BEND_LATERAL_ACCEL_MPS2 = (0.5, 1.2)
#: Leg mix of :func:`depot_route` [E]: a depot drive is turning into and out of bays and
#: waiting (doors, wash, fuel) as much as moving.
DEPOT_LEG_MIX = {"creep": 0.35, "bay_turn": 0.40, "stop": 0.25}
#: Highest band a depot drive accepts, km/h: above walking and crawling pace a turn near full
#: lock (front-axle path radius about 8 m) would exceed 2 m/s^2 of lateral acceleration.
DEPOT_MAX_SPEED_KMH = 15.0


def _model(model: BusModel | None) -> BusModel:
    return BusModel.for_load("empty") if model is None else model


def suburban_route(
    duration_s: float,
    rng: np.random.Generator,
    model: BusModel | None = None,
    *,
    speed_band_kmh: tuple[float, float] = (50.0, 80.0),
    stops: bool = True,
    accel_mps2: tuple[float, float] = (0.5, 1.0),
) -> Route:
    """A random drive on fast suburban and ring roads, exactly ``duration_s`` seconds long.

    Events are drawn from :data:`SUBURBAN_LEG_MIX`:

    * cruising at a new speed of the band for 20-60 s (a suburban bus holds its speed longer
      than in town; speed changes at 0.5-1.0 m/s^2, ``accel_mps2``);
    * long gentle bends at the current speed: 15-60 degrees at a lateral acceleration of
      0.5-1.2 m/s^2 (:data:`SUBURBAN_BEND_LATERAL_ACCEL_MPS2`), then 5-15 s straight;
    * lane changes at speed, out and back (overtaking, merging: 2.5 m in 4 s each, spec 10.2),
      each followed by 5-15 s straight;
    * a stop at a lay-by (dwell 10-30 s, braking at 0.8-1.2 m/s^2), rare.

    There are no intersection turns (the junctions are grade-separated). The bus starts at a
    speed of the band; speeds are drawn on a 5 km/h grid inside it. The bends are sized by the
    free-joint steady turn; below the valve set point the damper stiffens the joint, so they are
    driven at a larger radius than sized (docs/sensor-layer.md section 10): the timeline is
    right, the map approximate.

    Parameters
    ----------
    duration_s : float
        Length of the route, s (> 0).
    rng : numpy.random.Generator
        Source of every random choice; the same generator state gives the same route.
    model : BusModel, optional
        Vehicle for sizing bends and lane changes (default the empty bus).
    speed_band_kmh : (float, float)
        Lowest and highest cruising speed, km/h (0 < low <= high).
    stops : bool
        Include the lay-by stops.
    accel_mps2 : (float, float)
        Range of the acceleration limits of the speed changes, m/s^2.

    Returns
    -------
    Route
    """
    duration_s = float(duration_s)
    validated_generator(rng)
    lo, hi = validated_range("speed_band_kmh", speed_band_kmh)
    a_lo, a_hi = validated_range("accel_mps2", accel_mps2)
    model = _model(model)
    kinds = [k for k in SUBURBAN_LEG_MIX if stops or k != "stop"]
    p = np.array([SUBURBAN_LEG_MIX[k] for k in kinds])
    p /= p.sum()
    draft = RouteDraft(duration_s, kmh_to_mps(draw_speed_kmh(rng, lo, hi, 5.0)), model)

    def settle() -> Straight:
        return Straight(draft.speed_mps, duration_s=float(rng.uniform(5.0, 15.0)))

    failures = 0
    while draft.remaining_s > 1.0 and failures < 20:
        v = draft.speed_mps
        kind = kinds[int(rng.choice(len(kinds), p=p))]
        direction = "left" if rng.random() < 0.5 else "right"
        if kind == "cruise" or v < MIN_MANOEUVRE_SPEED_MPS:
            v_new = kmh_to_mps(draw_speed_kmh(rng, lo, hi, 5.0))
            a = float(rng.uniform(a_lo, a_hi))
            hold = float(rng.uniform(20.0, 60.0))
            ok = draft.take([Straight(v_new, duration_s=abs(v_new - v) / a + hold, accel_mps2=a)])
        elif kind == "bend":
            a_lat = float(rng.uniform(*SUBURBAN_BEND_LATERAL_ACCEL_MPS2))
            angle = math.radians(float(rng.uniform(15.0, 60.0)))
            ok = draft.take([Turn(max(15.0, v * v / a_lat), direction, angle), settle()])
        elif kind == "lane_change":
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
        else:  # a lay-by stop
            decel = float(rng.uniform(0.8, 1.2))
            ok = draft.take([Stop(float(rng.uniform(10.0, 30.0)), decel)])
        failures = 0 if ok else failures + 1
    return draft.finish()


def lane_change_route(
    duration_s: float,
    rng: np.random.Generator,
    model: BusModel | None = None,
    *,
    speed_band_kmh: tuple[float, float] = (80.0, 80.0),
    spacing_s: tuple[float, float] = (6.0, 12.0),
    width_m: float = LANE_WIDTH_M,
    period_s: float = LANE_PERIOD_S,
) -> Route:
    """Repeated lane changes at one speed, spaced by straight running, exactly ``duration_s``
    seconds long.

    The speed is drawn once from the band (5 km/h grid; the default band is 80 km/h only, the
    speed at which the free joint snakes and the damping must hold it: paper Table 2). The route
    is straight running for a spacing drawn from ``spacing_s`` (6-12 s by default, time for the
    articulation's swing after a lane change to die out), a lane change of ``width_m`` in
    ``period_s`` (the calibrated single sine of spec 10.2), another spacing, a lane change back,
    and so on, alternating left and right (the first direction drawn) so that the bus stays on a
    two-lane road; straight running at the end fills the time. So there are about
    ``duration_s / (period_s + mean spacing)`` lane changes, all of the same calibrated steer
    amplitude.

    Parameters
    ----------
    duration_s : float
        Length of the route, s (> 0).
    rng : numpy.random.Generator
        Source of every random choice.
    model : BusModel, optional
        Vehicle for the lane-change calibration (default the empty bus).
    speed_band_kmh : (float, float)
        Band the route's one speed is drawn from, km/h (at least 3.6 km/h).
    spacing_s : (float, float)
        Range of the straight running before each lane change, s.
    width_m, period_s : float
        Lateral offset (m) and duration (s) of each lane change.

    Returns
    -------
    Route
    """
    duration_s = float(duration_s)
    validated_generator(rng)
    lo, hi = validated_range("speed_band_kmh", speed_band_kmh)
    s_lo, s_hi = validated_range("spacing_s", spacing_s)
    if lo < mps_to_kmh(MIN_MANOEUVRE_SPEED_MPS):
        raise ParameterError(
            f"lane changes need at least {mps_to_kmh(MIN_MANOEUVRE_SPEED_MPS):g} km/h, "
            f"speed_band_kmh was {speed_band_kmh}"
        )
    model = _model(model)
    v = kmh_to_mps(draw_speed_kmh(rng, lo, hi, 5.0))
    draft = RouteDraft(duration_s, v, model)
    direction = "left" if rng.random() < 0.5 else "right"
    while draft.remaining_s > 1.0:
        spacing = Straight(v, duration_s=float(rng.uniform(s_lo, s_hi)))
        if not draft.take([spacing, LaneChange(direction, width_m, period_s)]):
            break
        direction = "right" if direction == "left" else "left"
    return draft.finish()


def depot_route(
    duration_s: float,
    rng: np.random.Generator,
    model: BusModel | None = None,
    *,
    speed_band_kmh: tuple[float, float] = (3.0, 8.0),
    lock_fraction: tuple[float, float] = (0.6, 1.0),
    accel_mps2: tuple[float, float] = (0.3, 0.6),
) -> Route:
    """A random drive round a depot at walking pace, exactly ``duration_s`` seconds long.

    The bus starts parked. Events are drawn from :data:`DEPOT_LEG_MIX`:

    * creeping straight along an aisle at a new speed of the band for 5-20 s (1 km/h grid;
      gentle speed changes at 0.3-0.6 m/s^2, ``accel_mps2``: a depot is full of people);
    * a tight turn into or out of a bay (90 degrees, 70 %) or round the end of an aisle (180
      degrees): slow to the lowest 2 km/h of the band, wind the steer to 60-100 % of the
      steering lock (:data:`articulation.plant.STEER_LOCK_RAD`, ``lock_fraction``) in 3 s,
      hold it for the heading change (kinematic sizing, :class:`~articulation.simulator.routes.
      SteerTurn`), unwind, and creep 2-5 s straight. Near full lock the articulation reaches
      its 50 deg end stop (held long enough, from about 38 deg of the 40 deg lock with the
      damping algorithm, which holds Dmax above 45 deg), so a depot drive presses the blocks
      now and then;
    * a stop (doors, a bay, the wash; dwell 5-30 s, braking at the ``accel_mps2`` range).

    **No reversing.** The tyre model holds the forward velocity of its slip angle at
    0.1 m/s or more (``dynamics.dugoff_lateral``), so in reverse the slip would be that of a
    bus creeping forward: the model is not faithful there, and the route never asks for a
    negative speed. Bays are entered forwards (drive-through bays); the turns run at least at
    0.5 m/s, five times the clamp.

    Parameters
    ----------
    duration_s : float
        Length of the route, s (> 0).
    rng : numpy.random.Generator
        Source of every random choice.
    model : BusModel, optional
        Vehicle (its wheelbase sizes the turns; default the empty bus).
    speed_band_kmh : (float, float)
        Lowest and highest creeping speed, km/h (1.8 <= low <= high <= 15).
    lock_fraction : (float, float)
        Range of the steer of a tight turn as a fraction of the steering lock (<= 1).
    accel_mps2 : (float, float)
        Range of the acceleration and deceleration limits, m/s^2.

    Returns
    -------
    Route
    """
    duration_s = float(duration_s)
    validated_generator(rng)
    lo, hi = validated_range("speed_band_kmh", speed_band_kmh)
    f_lo, f_hi = validated_range("lock_fraction", lock_fraction)
    a_lo, a_hi = validated_range("accel_mps2", accel_mps2)
    least_kmh = mps_to_kmh(MIN_STEER_TURN_SPEED_MPS)
    if not (least_kmh - 1e-9 <= lo and hi <= DEPOT_MAX_SPEED_KMH):
        raise ParameterError(
            f"a depot drive's speed_band_kmh must lie in [{least_kmh:g}, "
            f"{DEPOT_MAX_SPEED_KMH:g}] km/h, was {speed_band_kmh}"
        )
    if f_hi > 1.0:
        raise ParameterError(f"lock_fraction must not exceed 1 (full lock), was {lock_fraction}")
    model = _model(model)
    kinds = list(DEPOT_LEG_MIX)
    p = np.array([DEPOT_LEG_MIX[k] for k in kinds])
    p /= p.sum()
    draft = RouteDraft(duration_s, 0.0, model)

    failures = 0
    while draft.remaining_s > 1.0 and failures < 20:
        v = draft.speed_mps
        kind = kinds[int(rng.choice(len(kinds), p=p))]
        direction = "left" if rng.random() < 0.5 else "right"
        a = float(rng.uniform(a_lo, a_hi))
        if kind == "creep" or v < MIN_STEER_TURN_SPEED_MPS:
            v_new = kmh_to_mps(draw_speed_kmh(rng, lo, hi, 1.0))
            hold = float(rng.uniform(5.0, 20.0))
            ok = draft.take([Straight(v_new, duration_s=abs(v_new - v) / a + hold, accel_mps2=a)])
        elif kind == "bay_turn":
            v_turn = kmh_to_mps(draw_speed_kmh(rng, lo, min(hi, lo + 2.0), 1.0))
            steer = STEER_LOCK_RAD * float(rng.uniform(f_lo, f_hi))
            angle = math.pi / 2 if rng.random() < 0.7 else math.pi
            ok = draft.take(
                [
                    Straight(v_turn, duration_s=abs(v_turn - v) / a + 1.0, accel_mps2=a),
                    SteerTurn(steer, direction, angle),
                    Straight(v_turn, duration_s=float(rng.uniform(2.0, 5.0))),
                ]
            )
        else:
            ok = draft.take([Stop(float(rng.uniform(5.0, 30.0)), a)])
        failures = 0 if ok else failures + 1
    return draft.finish()


@dataclass(frozen=True, slots=True)
class DriveProfile:
    """A drive profile by name: its function and its default speed band.

    Attributes
    ----------
    name : str
        The key in :data:`DRIVE_PROFILES`.
    draw : callable
        ``draw(duration_s, rng, model=..., speed_band_kmh=..., **parameters) -> Route``.
    speed_band_kmh : (float, float)
        The band used when none is given, km/h.
    """

    name: str
    draw: Callable[..., Route]
    speed_band_kmh: tuple[float, float]

    def __call__(
        self,
        duration_s: float,
        rng: np.random.Generator,
        model: BusModel | None = None,
        speed_band_kmh: tuple[float, float] | None = None,
        **parameters,
    ) -> Route:
        """A route of this profile, exactly ``duration_s`` (s) long; ``speed_band_kmh``
        default :attr:`speed_band_kmh`, further keyword parameters as the function documents."""
        band = self.speed_band_kmh if speed_band_kmh is None else speed_band_kmh
        return self.draw(duration_s, rng, model=model, speed_band_kmh=band, **parameters)


#: The drive profiles by name, each with its default speed band (read-only).
DRIVE_PROFILES = MappingProxyType(
    {
        "city": DriveProfile("city", city_route, (20.0, 60.0)),
        "suburban": DriveProfile("suburban", suburban_route, (50.0, 80.0)),
        "lane_changes": DriveProfile("lane_changes", lane_change_route, (80.0, 80.0)),
        "depot": DriveProfile("depot", depot_route, (3.0, 8.0)),
    }
)
