"""The articulation's components and sensor channels: one catalogue for every layer.

The simulator, the monitor, the service and the dashboards all name things through this
module, so an id written here is a contract: ``acc.bearing.front.x`` means the same sensor axis
everywhere. Nothing here imports the simulator or the signal package (dependency direction of
``docs/architecture.md``).

What is catalogued (paper section 4, "Sensor layer"):

* the wearing **members** of the joint: the rolling bearing (slewing ring), the two metalastik
  (rubber-metal) bushings, the two rubber bumping blocks (end stops) and the two damper mountings,
  plus the two proportional valves of the hydraulic damping (paper section 2.4);
* the **sensors**, as components too, so that sensor health can be reported per component:
  one accelerometer package on each structural side of every member ("a pair of accelerometers
  is necessary", paper eq (29) and the text after it), dual-axis at the bearing and the
  metalastiks, uni-axial at the bumpers and the mounts; an IMU per vehicle unit; the primary
  articulation-angle sensor; the alignment detector (redundant path, paper section 4); four
  damper chamber pressure transmitters; steering-wheel angle and vehicle speed;
* the **channels**: one per sensor axis, with unit (SI, as sent on the wire), sample rate, member,
  side, axis, body and body point, and the key of its sensor error model.

Geometry: body points are in the body frames of ``docs/vehicle-model.md`` section 2.1 (origin at the
unit's centre of gravity, x forward, y left) and use the standard points of its section 14.2. The
centre-of-gravity positions depend on the load case (Table 1 of the paper), so
:func:`default_layout` takes a :class:`JointGeometry`; the ids never depend on it. The Table 1
values themselves live in :mod:`articulation.plant`.

Channel ids are spelled here only: the constants ``*_ID`` and the functions ``*_channel_id``
build them, for the catalogue below and for every module that looks a channel up.
"""

from __future__ import annotations

import difflib
import functools
import math
from dataclasses import dataclass, field
from typing import Literal

from articulation.errors import ParameterError
from articulation.plant import CONTROLLER_PERIOD_S, DAMPER_MOUNTS, EMPTY, LOAD_CASES, DamperMounts
from articulation.units import RAD_PER_DEG

__all__ = [
    "ACC_RATE_HZ",
    "ANGLE_ALIGNMENT_ID",
    "ANGLE_ALIGNMENT_ON_ID",
    "ANGLE_FUSED_SERIES",
    "ANGLE_FUSED_SIGMA_SERIES",
    "ANGLE_PRIMARY_ID",
    "ANGLE_PRIMARY_SERIES",
    "ANGLE_RATE_HZ",
    "ANGLE_RATE_SERIES",
    "ANGLE_REDUNDANT_SERIES",
    "BEARING_FREQUENCY_HZ",
    "BUMPER_ACC_RATE_HZ",
    "BUMPER_FREQUENCY_HZ",
    "BUMPER_LATERAL_OFFSET_M",
    "DAMPER_SERIES_QUANTITIES",
    "DAMPER_SIDES",
    "IMU_GYRO_NOISE_DENSITY_RADPS_RTHZ",
    "IMU_PIVOT_DISTANCE_M",
    "IMU_RATE_HZ",
    "IMU_UNITS",
    "METALASTIK_LATERAL_FREQUENCY_HZ",
    "METALASTIK_LATERAL_OFFSET_M",
    "METALASTIK_LONGITUDINAL_FREQUENCY_HZ",
    "MOUNT_FREQUENCY_HZ",
    "NOISE_MODELS",
    "PRESSURE_RATE_HZ",
    "SETPOINT_RATE_HZ",
    "SPEED_RATE_HZ",
    "STEERING_ANGLE_ID",
    "STEERING_RATE_HZ",
    "TEMPERATURE_RATE_HZ",
    "VEHICLE_SPEED_ID",
    "Channel",
    "ChannelPair",
    "Component",
    "JointGeometry",
    "Layout",
    "accelerometer_channel_id",
    "damper_series",
    "default_layout",
    "displacement_series",
    "displacement_series_member",
    "imu_channel_id",
    "nominal_frequency_hz",
    "pressure_channel_id",
    "setpoint_channel_id",
    "temperature_channel_id",
    "valve_state_series",
    "wear_failure_mode",
    "wear_indicator",
    "wear_indicator_member",
]

# --- nominal local natural frequencies (single source; joint_mechanics imports these) ---------
# Research note sections 4.1 and 2.5: the joint's local bushing modes lie around 10-20 Hz, the band
# in which x = a/omega^2 (paper eq 29) is accurate. Values are engineering defaults [E].
#: Bearing (slewing ring) local mode, both x and y, Hz.
BEARING_FREQUENCY_HZ = 15.0
#: Metalastik bushing local mode, lateral (body y), Hz.
METALASTIK_LATERAL_FREQUENCY_HZ = 12.0
#: Metalastik bushing local mode, longitudinal (body x), Hz.
METALASTIK_LONGITUDINAL_FREQUENCY_HZ = 18.0
#: Damper mounting (rubber eye) local mode along its monitored axis, Hz.
MOUNT_FREQUENCY_HZ = 20.0
#: Bumping block (end stop) local mode along its monitored axis, Hz.
BUMPER_FREQUENCY_HZ = 25.0

# --- placement choices not given by the paper [E] ------------------------------------------
#: Lateral offset of each metalastik from the pivot, on the rear side, m.
METALASTIK_LATERAL_OFFSET_M = 0.45
#: Lateral offset of each bumping block from the pivot, m.
BUMPER_LATERAL_OFFSET_M = 0.60
#: Distance of each IMU from the pivot along its unit's centre line, m.
IMU_PIVOT_DISTANCE_M = 1.0

#: Keys of the sensor error models (``articulation.simulator.sensors.default_sensor_params``).
NOISE_MODELS = (
    "accel_bearing",
    "accel_metalastik",
    "accel_mount",
    "accel_bumper",
    "imu_gyro",
    "imu_accel",
    "angle_primary",
    "alignment_detector",
    "damper_pressure",
    "steering_wheel_angle",
    "vehicle_speed",
    "package_temperature",
    "valve_setpoint",
)

ComponentKind = Literal["bearing", "metalastik", "bumper", "mount", "valve", "sensor"]
SensorKind = Literal[
    "accelerometer",
    "imu",
    "angle_encoder",
    "alignment_switch",
    "pressure_transmitter",
    "steering_angle_sensor",
    "speed_sensor",
]
ChannelKind = Literal[
    "acceleration",
    "angular_rate",
    "angle",
    "event",
    "pressure",
    "speed",
    "temperature",
    "setpoint",
]
Body = Literal["front", "rear"]

#: Member kinds that carry an accelerometer pair.
MONITORED_KINDS = ("bearing", "metalastik", "bumper", "mount")

# --- channel ids -----------------------------------------------------------------------------
#: The two dampers (and their valves and pressure transmitters): L = left (+y), P = right.
DAMPER_SIDES = ("left", "right")
#: The two vehicle units, each with an IMU.
IMU_UNITS: tuple[Body, Body] = ("front", "rear")
#: Primary articulation-angle sensor, rad.
ANGLE_PRIMARY_ID = "angle.primary"
#: Alignment switch edges (event timestamps, s).
ANGLE_ALIGNMENT_ID = "angle.alignment"
#: Alignment switch "still ON" level reports (event timestamps, s).
ANGLE_ALIGNMENT_ON_ID = "angle.alignment_on"
#: Steering-wheel angle, rad.
STEERING_ANGLE_ID = "steer.wheel_angle"
#: Vehicle speed, m/s.
VEHICLE_SPEED_ID = "vehicle.speed"


def _check(what: str, value: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise ParameterError(f"{what} must be one of {allowed}, was {value!r}")
    return value


def imu_channel_id(unit: str, quantity: str) -> str:
    """``imu.<unit>.<quantity>``: ``unit`` front or rear, ``quantity`` ``gyro_z`` (yaw rate,
    rad/s), ``acc_x`` or ``acc_y`` (m/s^2)."""
    _check("unit", unit, IMU_UNITS)
    return f"imu.{unit}.{_check('IMU quantity', quantity, ('gyro_z', 'acc_x', 'acc_y'))}"


def pressure_channel_id(side: str, chamber: int) -> str:
    """``pressure.<side>.chamber<1|2>``: absolute chamber pressure of one damper, Pa."""
    if chamber not in (1, 2):
        raise ParameterError(f"chamber must be 1 or 2, was {chamber!r}")
    return f"pressure.{_check('damper side', side, DAMPER_SIDES)}.chamber{chamber}"


def setpoint_channel_id(side: str) -> str:
    """``valve.<side>.setpoint``: commanded set point of one valve, Pa."""
    return f"valve.{_check('valve side', side, DAMPER_SIDES)}.setpoint"


def accelerometer_channel_id(member: str, side: str, axis: str) -> str:
    """``acc.<member>.<side>.<axis>``: one axis of the accelerometer on one side of a member,
    m/s^2."""
    return f"acc.{member}.{side}.{axis}"


def temperature_channel_id(package: str) -> str:
    """``temp.<package>``: temperature of a MEMS package (a sensor component id), degC."""
    return f"temp.{package}"


# --- the monitor's series names, wear indicators and wear failure modes ------------------------
# ``MonitorUpdate.series`` maps these names to ``(t_s, values)`` in SI units, and the wear
# indicators and failure modes carry these names; the live view turns each series into its
# Rerun entity path (``dashboards/entities.py``, the presentation side: degrees, bar, mm) and
# the campaigns read the fused angle and the wear failure modes by them. A contract between
# layers like a channel id, so spelled here only.
#: Articulation angle of the primary sensor (its valid samples), rad.
ANGLE_PRIMARY_SERIES = "angle/primary"
#: Articulation angle of the redundant path, rad (the live view has a path for it).
ANGLE_REDUNDANT_SERIES = "angle/redundant"
#: Fused articulation angle, rad.
ANGLE_FUSED_SERIES = "angle/fused"
#: Standard deviation of the fused angle, rad (same times as :data:`ANGLE_FUSED_SERIES`).
ANGLE_FUSED_SIGMA_SERIES = "angle/fused_sigma"
#: Fused articulation rate (paper eq 6: gamma_dot = omega1 - omega2), rad/s.
ANGLE_RATE_SERIES = "angle/rate"
#: Damper series: chamber pressure difference (chamber 2 - chamber 1) and the valve set point.
DAMPER_SERIES_QUANTITIES = ("dp", "setpoint")
_DISPLACEMENT_SERIES = "displacement/"
_WEAR_INDICATOR = ".displacement_m"


def damper_series(side: str, quantity: str) -> str:
    """``pressure/<side>/<dp|setpoint>``: one damper's pressure difference or its valve's set
    point (:data:`DAMPER_SERIES_QUANTITIES`), Pa."""
    _check("damper side", side, DAMPER_SIDES)
    return f"pressure/{side}/{_check('damper quantity', quantity, DAMPER_SERIES_QUANTITIES)}"


def valve_state_series(side: str) -> str:
    """``valve/<side>/state``: the diagnosed state of one proportional valve (a level)."""
    return f"valve/{_check('valve side', side, DAMPER_SIDES)}/state"


def displacement_series(member: str) -> str:
    """``displacement/<member>``: a member's relative-displacement amplitude per window (paper
    eq 29), m."""
    return f"{_DISPLACEMENT_SERIES}{member}"


def displacement_series_member(name: str) -> str | None:
    """The member of a :func:`displacement_series` name, or None for any other name."""
    member = name[len(_DISPLACEMENT_SERIES) :] if name.startswith(_DISPLACEMENT_SERIES) else ""
    return member if member and "/" not in member else None


def wear_indicator(member: str) -> str:
    """``<member>.displacement_m``: a member's wear indicator (its smoothed displacement
    amplitude, m), which the health assessment holds against the member's limits."""
    return f"{member}{_WEAR_INDICATOR}"


def wear_indicator_member(name: str) -> str | None:
    """The member of a :func:`wear_indicator` name, or None for any other name."""
    member, dot, rest = name.partition(".")
    return member if member and dot + rest == _WEAR_INDICATOR else None


def wear_failure_mode(member: str) -> str:
    """``<member>.wear``: the failure mode every member has, which watches its
    :func:`wear_indicator` (its alarms are ``<member>.wear.<level>``)."""
    return f"{member}.wear"


@dataclass(frozen=True, slots=True)
class JointGeometry:
    """Distances that place the standard body points (vehicle-model spec sections 3.1 and 14.2).

    Parameters
    ----------
    c1_m : float
        Front unit CG -> pivot, rearward distance (Table 1, LC1: the spec's c1), m.
    c2_m : float
        Pivot -> rear unit CG, rearward distance (Table 1, LC2: the spec's c2), m.
    mounts : articulation.plant.DamperMounts
        The damper mounts S1, S2, S2D (Table 1).

    Notes
    -----
    Defaults are the *empty* bus of Table 1 (:data:`articulation.plant.EMPTY`);
    :meth:`for_load_case` gives the loaded one. Only the CG distances change with load, so only
    the points change; ids and rates do not.
    """

    c1_m: float = EMPTY.c1
    c2_m: float = EMPTY.c2
    mounts: DamperMounts = DAMPER_MOUNTS

    def __post_init__(self) -> None:
        for name in ("c1_m", "c2_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(
                    f"JointGeometry.{name} must be positive and finite, was {value}"
                )

    @classmethod
    def for_load_case(cls, load_case: Literal["empty", "loaded"]) -> JointGeometry:
        """Geometry of Table 1 for ``"empty"`` or ``"loaded"`` (c1, c2 differ; mounts do not)."""
        if load_case not in LOAD_CASES:
            raise ParameterError(f"load_case must be 'empty' or 'loaded', was {load_case!r}")
        v = LOAD_CASES[load_case]
        return cls(c1_m=v.c1, c2_m=v.c2)

    def pivot_m(self, body: Body) -> tuple[float, float]:
        """Pivot in the given body frame (spec 14.2: front (-c1, 0), rear (c2, 0)), m."""
        return (-self.c1_m, 0.0) if body == "front" else (self.c2_m, 0.0)

    def near_pivot_m(self, body: Body, dx_m: float, dy_m: float) -> tuple[float, float]:
        """Point at (dx, dy) from the pivot, axes of the given body frame, m.

        At gamma = 0 both frames are parallel, so the same (dx, dy) on both bodies is one
        physical location; for gamma != 0 the two points separate by rotation about the pivot.
        """
        px, py = self.pivot_m(body)
        return (px + dx_m, py + dy_m)


@dataclass(frozen=True, slots=True)
class Component:
    """One physical part of the articulation or its sensor layer.

    Parameters
    ----------
    id : str
        Stable identifier (lower case, ``_`` separated), e.g. ``"metalastik_left"``.
    kind : str
        ``"bearing"``, ``"metalastik"``, ``"bumper"``, ``"mount"``, ``"valve"`` or ``"sensor"``.
    description : str
        One line for people.
    body : str or None
        ``"front"`` or ``"rear"``: the body frame of :attr:`point_m`; None if not spatial.
    point_m : tuple of float or None
        (x, y) of the part in that body frame, m; None if not spatial.
    axes : tuple of str
        Monitored axes of a member (``("x", "y")`` dual-axis, ``("x",)`` uni-axial); sensing axes
        of a sensor package; empty otherwise.
    sides : tuple of str
        The member's two structural sides, side A first (the pair convention of
        :meth:`Layout.pairs`); empty for valves and sensors.
    nominal_frequency_hz : tuple of float
        Nominal local natural frequency per entry of :attr:`axes`, Hz (members only).
    sensor_kind : str or None
        For ``kind == "sensor"``: what sort of sensor it is.
    monitors : str or None
        For sensors: id of the member this sensor watches, if any.
    """

    id: str
    kind: ComponentKind
    description: str
    body: Body | None = None
    point_m: tuple[float, float] | None = None
    axes: tuple[str, ...] = ()
    sides: tuple[str, ...] = ()
    nominal_frequency_hz: tuple[float, ...] = ()
    sensor_kind: SensorKind | None = None
    monitors: str | None = None

    def frequency_hz(self, axis: str) -> float:
        """Nominal local natural frequency of this member along ``axis``, Hz."""
        if axis not in self.axes or len(self.nominal_frequency_hz) != len(self.axes):
            raise ParameterError(
                f"component {self.id!r} has no nominal frequency for axis {axis!r}; "
                f"monitored axes are {self.axes}"
            )
        return self.nominal_frequency_hz[self.axes.index(axis)]


@dataclass(frozen=True, slots=True)
class Channel:
    """One stream of samples (or of event timestamps) as it travels on the wire.

    Parameters
    ----------
    id : str
        Stable dot-separated identifier, e.g. ``"acc.metalastik_left.rear.y"``.
    kind : str
        Physical quantity: ``"acceleration"``, ``"angular_rate"``, ``"angle"``, ``"event"``,
        ``"pressure"``, ``"speed"``, ``"temperature"`` or ``"setpoint"``.
    unit : str
        Unit of the values on the wire: ``"m/s^2"``, ``"rad/s"``, ``"rad"``, ``"Pa"``, ``"m/s"``,
        ``"degC"``; ``"s"`` for an event channel (its payload is timestamps on the vehicle clock).
    rate_hz : float or None
        Sample rate, Hz; None for event channels.
    member : str or None
        Id of the monitored component this channel informs, or None.
    side : str or None
        Structural side of ``member`` the sensor sits on (one of ``member``'s sides), or None.
    axis : str or None
        Sensing axis in the frame of ``body`` (``"x"``, ``"y"``, ``"z"``), or None.
    body : str or None
        Body whose frame holds ``point_m`` and the sensing axis, or None.
    point_m : tuple of float or None
        (x, y) of the sensing point in the body frame, m, or None.
    noise_model : str
        Key of the sensor error model (one of :data:`NOISE_MODELS`).
    is_event : bool
        True if the channel carries explicit event timestamps instead of regular samples.
    sensor : str or None
        Id of the sensor component producing the channel; None for commanded values.
    """

    id: str
    kind: ChannelKind
    unit: str
    rate_hz: float | None
    member: str | None
    side: str | None
    axis: str | None
    body: Body | None
    point_m: tuple[float, float] | None
    noise_model: str
    is_event: bool = False
    sensor: str | None = None


@dataclass(frozen=True, slots=True)
class ChannelPair:
    """The two channels across one member along one axis (side A, side B).

    The member's relative motion is side B relative to side A: ``channel_b - channel_a`` (paper
    section 4 after eq 29; the sign convention of ``articulation.simulator.joint_mechanics``).
    The bearing's two sides sit on different bodies, so their axes are parallel only at
    gamma = 0; rotate side A (front frame) by R(gamma) into the rear frame first (vehicle-model
    spec 2.1).
    """

    member: str
    axis: str
    side_a: str
    side_b: str
    channel_a: Channel
    channel_b: Channel


def _unknown(what: str, value: str, known) -> ParameterError:
    close = difflib.get_close_matches(value, list(known), n=3)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return ParameterError(f"unknown {what} {value!r}{hint}")


@dataclass(frozen=True, slots=True)
class Layout:
    """The catalogue: components and channels, with lookups.

    Parameters
    ----------
    components : tuple of Component
    channels : tuple of Channel
    geometry : JointGeometry
        The geometry the body points were computed from.

    Raises
    ------
    ParameterError
        If ids are duplicated, a channel refers to an unknown member or sensor, or a pair is
        incomplete.
    """

    components: tuple[Component, ...]
    channels: tuple[Channel, ...]
    geometry: JointGeometry
    _components_by_id: dict[str, Component] = field(init=False, repr=False, compare=False)
    _channels_by_id: dict[str, Channel] = field(init=False, repr=False, compare=False)
    _pairs: tuple[ChannelPair, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        comps: dict[str, Component] = {}
        for c in self.components:
            if c.id in comps:
                raise ParameterError(f"duplicate component id {c.id!r}")
            comps[c.id] = c
        chans: dict[str, Channel] = {}
        for ch in self.channels:
            if ch.id in chans or ch.id in comps:
                raise ParameterError(f"duplicate channel id {ch.id!r}")
            chans[ch.id] = ch
            if ch.member is not None and ch.member not in comps:
                raise ParameterError(f"channel {ch.id!r} names unknown member {ch.member!r}")
            if ch.sensor is not None and ch.sensor not in comps:
                raise ParameterError(f"channel {ch.id!r} names unknown sensor {ch.sensor!r}")
            if ch.side is not None and (ch.member is None or ch.side not in comps[ch.member].sides):
                raise ParameterError(
                    f"channel {ch.id!r}: side {ch.side!r} is not a side of its member"
                )
            if ch.is_event != (ch.rate_hz is None):
                raise ParameterError(
                    f"channel {ch.id!r}: event channels, and only they, have no rate"
                )
        object.__setattr__(self, "_components_by_id", comps)
        object.__setattr__(self, "_channels_by_id", chans)
        object.__setattr__(self, "_pairs", self._build_pairs(comps))

    def _build_pairs(self, comps: dict[str, Component]) -> tuple[ChannelPair, ...]:
        pairs = []
        for comp in self.components:
            if comp.kind not in MONITORED_KINDS:
                continue
            if len(comp.sides) != 2:
                raise ParameterError(f"member {comp.id!r} must have two sides, has {comp.sides}")
            for axis in comp.axes:
                found: dict[str | None, Channel] = {}
                for ch in self.channels:
                    if ch.member == comp.id and ch.axis == axis and ch.kind == "acceleration":
                        found[ch.side] = ch
                if set(found) != set(comp.sides):
                    raise ParameterError(
                        f"member {comp.id!r} axis {axis!r} needs one acceleration channel per side "
                        f"{comp.sides}, found sides {sorted(found, key=str)}"
                    )
                a, b = comp.sides
                pairs.append(ChannelPair(comp.id, axis, a, b, found[a], found[b]))
        return tuple(pairs)

    @property
    def channel_ids(self) -> tuple[str, ...]:
        """All channel ids, in catalogue order."""
        return tuple(ch.id for ch in self.channels)

    @property
    def component_ids(self) -> tuple[str, ...]:
        """All component ids, in catalogue order."""
        return tuple(c.id for c in self.components)

    def channel(self, channel_id: str) -> Channel:
        """The channel with this id; ParameterError naming it if unknown."""
        try:
            return self._channels_by_id[channel_id]
        except KeyError:
            raise _unknown("channel id", channel_id, self._channels_by_id) from None

    def component(self, component_id: str) -> Component:
        """The component with this id; ParameterError naming it if unknown."""
        try:
            return self._components_by_id[component_id]
        except KeyError:
            raise _unknown("component id", component_id, self._components_by_id) from None

    def has_channel(self, channel_id: str) -> bool:
        """True if ``channel_id`` is a channel of this layout."""
        return channel_id in self._channels_by_id

    def has_component(self, component_id: str) -> bool:
        """True if ``component_id`` is a component of this layout."""
        return component_id in self._components_by_id

    def channels_for(self, component_id: str) -> tuple[Channel, ...]:
        """Channels that inform a member, or that a sensor component produces.

        For a member (``"bearing"``, ``"valve_left"``, ...) these are the channels whose
        :attr:`Channel.member` is it; for a sensor (``"imu_front"``, ``"acc_bearing_front"``)
        the channels whose :attr:`Channel.sensor` is it.
        """
        self.component(component_id)  # validates the id
        return tuple(ch for ch in self.channels if component_id in (ch.member, ch.sensor))

    def pairs(self) -> tuple[ChannelPair, ...]:
        """For every monitored member and axis, its (side A, side B) acceleration channels."""
        return self._pairs

    def articulation_rate_pair(self) -> tuple[Channel, Channel]:
        """The two yaw-rate channels whose difference is the articulation rate (paper eq 6)."""
        return (
            self.channel(imu_channel_id("front", "gyro_z")),
            self.channel(imu_channel_id("rear", "gyro_z")),
        )

    def resolve_target(self, target: str) -> Component | Channel:
        """A component or a channel by id (component ids and channel ids never collide)."""
        if target in self._components_by_id:
            return self._components_by_id[target]
        if target in self._channels_by_id:
            return self._channels_by_id[target]
        raise _unknown(
            "component or channel id", target, [*self._components_by_id, *self._channels_by_id]
        )


# ------------------------------------------------------------------------------------------
# The default catalogue
# ------------------------------------------------------------------------------------------

#: Channel rates, Hz (research note section 1.8 defaults). Bumper accelerometers run at 4 kHz
#: because end-stop impacts are short and broadband (research note 4.4).
ACC_RATE_HZ = 1000.0
BUMPER_ACC_RATE_HZ = 4000.0
IMU_RATE_HZ = 200.0
ANGLE_RATE_HZ = 100.0
PRESSURE_RATE_HZ = 1000.0
STEERING_RATE_HZ = 100.0
SPEED_RATE_HZ = 50.0
TEMPERATURE_RATE_HZ = 1.0
#: Valve set points are the damping controller's output, held for one controller period
#: (0.01 s, :data:`articulation.plant.CONTROLLER_PERIOD_S`), so they are sent as a regular
#: stream at its rate (100 Hz), not as events.
SETPOINT_RATE_HZ = 1.0 / CONTROLLER_PERIOD_S

#: Rate noise of the IMUs' yaw-rate gyros as a one-sided amplitude spectral density,
#: rad/s/sqrt(Hz): 0.014 deg/s/sqrt(Hz) (BMG160 datasheet, research note sections 1.2, 1.8). The
#: simulator's gyro model draws its noise with it, and the fusion's gyro-difference noise
#: follows from it and :data:`IMU_RATE_HZ`.
IMU_GYRO_NOISE_DENSITY_RADPS_RTHZ = 0.014 * RAD_PER_DEG

_SIDE_WORDS = {
    "front": "front-unit side",
    "rear": "rear-unit side",
    "joint": "joint-frame side",
    "bracket": "body bracket",
    "eye": "damper eye",
}


def _members(g: JointGeometry) -> list[Component]:
    rear_mount_x = g.c2_m - g.mounts.rear_mount_offset_m
    members = [
        Component(
            "bearing",
            "bearing",
            "main rolling bearing (slewing ring) at the pivot",
            body="rear",
            point_m=g.pivot_m("rear"),
            axes=("x", "y"),
            sides=("front", "rear"),
            nominal_frequency_hz=(BEARING_FREQUENCY_HZ, BEARING_FREQUENCY_HZ),
        ),
    ]
    for name, sign in (("left", 1.0), ("right", -1.0)):
        members.append(
            Component(
                f"metalastik_{name}",
                "metalastik",
                f"{name} rubber-metal bushing between the joint's rear frame and the rear unit",
                body="rear",
                point_m=g.near_pivot_m("rear", 0.0, sign * METALASTIK_LATERAL_OFFSET_M),
                axes=("x", "y"),
                sides=("joint", "rear"),
                nominal_frequency_hz=(
                    METALASTIK_LONGITUDINAL_FREQUENCY_HZ,
                    METALASTIK_LATERAL_FREQUENCY_HZ,
                ),
            )
        )
    for name, sign in (("left", 1.0), ("right", -1.0)):
        members.append(
            Component(
                f"bumper_{name}",
                "bumper",
                f"{name} rubber bumping block (end stop)",
                body="rear",
                point_m=g.near_pivot_m("rear", 0.0, sign * BUMPER_LATERAL_OFFSET_M),
                axes=("x",),
                sides=("front", "rear"),
                nominal_frequency_hz=(BUMPER_FREQUENCY_HZ,),
            )
        )
    for name, sign in (("left", 1.0), ("right", -1.0)):
        members.append(
            Component(
                f"mount_{name}",
                "mount",
                f"{name} damper mounting (rubber eye) on the rear unit",
                body="rear",
                point_m=(rear_mount_x, sign * g.mounts.rear_mount_spacing_m / 2.0),
                axes=("x",),
                sides=("bracket", "eye"),
                nominal_frequency_hz=(MOUNT_FREQUENCY_HZ,),
            )
        )
    for name in ("left", "right"):
        members.append(
            Component(
                f"valve_{name}",
                "valve",
                f"{name} proportional pressure-relief valve of the damper",
            )
        )
    return members


def _side_point(g: JointGeometry, member: Component, side: str) -> tuple[Body, tuple[float, float]]:
    """Body and point of the accelerometer package on one side of a member."""
    if member.kind in ("bearing", "bumper") and side == "front":
        # The front side is fixed to the front unit: same location at gamma = 0, front frame.
        x_m, y_m = member.point_m or g.pivot_m("rear")
        return "front", g.near_pivot_m("front", x_m - g.c2_m, y_m)
    return "rear", member.point_m or g.pivot_m("rear")


def _accelerometer_channels(g: JointGeometry, members: list[Component]):
    packages: list[Component] = []
    channels: list[Channel] = []
    for m in members:
        if m.kind not in MONITORED_KINDS:
            continue
        model = f"accel_{m.kind}"
        rate = BUMPER_ACC_RATE_HZ if m.kind == "bumper" else ACC_RATE_HZ
        for side in m.sides:
            body, point = _side_point(g, m, side)
            pkg = f"acc_{m.id}_{side}"
            axes_word = "dual-axis" if len(m.axes) == 2 else "uni-axial"
            packages.append(
                Component(
                    pkg,
                    "sensor",
                    f"{axes_word} MEMS accelerometer on the {_SIDE_WORDS[side]} of {m.id}",
                    body=body,
                    point_m=point,
                    axes=m.axes,
                    sensor_kind="accelerometer",
                    monitors=m.id,
                )
            )
            for axis in m.axes:
                channels.append(
                    Channel(
                        accelerometer_channel_id(m.id, side, axis),
                        "acceleration",
                        "m/s^2",
                        rate,
                        m.id,
                        side,
                        axis,
                        body,
                        point,
                        model,
                        sensor=pkg,
                    )
                )
    return packages, channels


def _switch_channel(cid: str, g: JointGeometry) -> Channel:
    """An event channel of the alignment switch at the rear pivot (its edge events, its
    level reports): the payload is the event timestamps, s."""
    return Channel(
        cid,
        "event",
        "s",
        None,
        None,
        None,
        None,
        "rear",
        g.pivot_m("rear"),
        "alignment_detector",
        is_event=True,
        sensor="alignment_detector",
    )


def _build_layout(geometry: JointGeometry) -> Layout:
    g = geometry
    members = _members(g)
    acc_packages, acc_channels = _accelerometer_channels(g, members)

    imu_points: dict[Body, tuple[float, float]] = {
        "front": g.near_pivot_m("front", IMU_PIVOT_DISTANCE_M, 0.0),
        "rear": g.near_pivot_m("rear", -IMU_PIVOT_DISTANCE_M, 0.0),
    }
    sensors = [
        *acc_packages,
        *(
            Component(
                f"imu_{u}",
                "sensor",
                f"IMU of the {u} unit (yaw-rate gyro + horizontal accelerations)",
                body=u,
                point_m=imu_points[u],
                axes=("z", "x", "y"),
                sensor_kind="imu",
            )
            for u in IMU_UNITS
        ),
        Component(
            "angle_primary",
            "sensor",
            "primary articulation-angle sensor (magnetic encoder)",
            body="rear",
            point_m=g.pivot_m("rear"),
            sensor_kind="angle_encoder",
        ),
        Component(
            "alignment_detector",
            "sensor",
            "switch that fires when the units are aligned",
            body="rear",
            point_m=g.pivot_m("rear"),
            sensor_kind="alignment_switch",
        ),
        *(
            Component(
                f"pressure_{side}_chamber{k}",
                "sensor",
                f"pressure transmitter, {side} damper, chamber {k}",
                body="rear",
                point_m=(
                    g.c2_m - g.mounts.rear_mount_offset_m,
                    (1.0 if side == "left" else -1.0) * g.mounts.rear_mount_spacing_m / 2,
                ),
                sensor_kind="pressure_transmitter",
                monitors=f"valve_{side}",
            )
            for side in DAMPER_SIDES
            for k in (1, 2)
        ),
        Component(
            "steering_sensor",
            "sensor",
            "steering-wheel angle sensor in the steering column",
            sensor_kind="steering_angle_sensor",
        ),
        Component(
            "speed_sensor",
            "sensor",
            "vehicle speed from the wheel-speed signal (CAN)",
            sensor_kind="speed_sensor",
        ),
    ]

    channels = list(acc_channels)
    for u in IMU_UNITS:
        s = f"imu_{u}"
        p = imu_points[u]
        channels += [
            Channel(
                imu_channel_id(u, "gyro_z"),
                "angular_rate",
                "rad/s",
                IMU_RATE_HZ,
                None,
                None,
                "z",
                u,
                p,
                "imu_gyro",
                sensor=s,
            ),
            Channel(
                imu_channel_id(u, "acc_x"),
                "acceleration",
                "m/s^2",
                IMU_RATE_HZ,
                None,
                None,
                "x",
                u,
                p,
                "imu_accel",
                sensor=s,
            ),
            Channel(
                imu_channel_id(u, "acc_y"),
                "acceleration",
                "m/s^2",
                IMU_RATE_HZ,
                None,
                None,
                "y",
                u,
                p,
                "imu_accel",
                sensor=s,
            ),
        ]
    channels += [
        Channel(
            ANGLE_PRIMARY_ID,
            "angle",
            "rad",
            ANGLE_RATE_HZ,
            None,
            None,
            None,
            "rear",
            g.pivot_m("rear"),
            "angle_primary",
            sensor="angle_primary",
        ),
        _switch_channel(ANGLE_ALIGNMENT_ID, g),
    ]
    for side in DAMPER_SIDES:
        for k in (1, 2):
            s = f"pressure_{side}_chamber{k}"
            comp = next(c for c in sensors if c.id == s)
            channels.append(
                Channel(
                    pressure_channel_id(side, k),
                    "pressure",
                    "Pa",
                    PRESSURE_RATE_HZ,
                    f"valve_{side}",
                    None,
                    None,
                    "rear",
                    comp.point_m,
                    "damper_pressure",
                    sensor=s,
                )
            )
    channels += [
        Channel(
            STEERING_ANGLE_ID,
            "angle",
            "rad",
            STEERING_RATE_HZ,
            None,
            None,
            None,
            None,
            None,
            "steering_wheel_angle",
            sensor="steering_sensor",
        ),
        Channel(
            VEHICLE_SPEED_ID,
            "speed",
            "m/s",
            SPEED_RATE_HZ,
            None,
            None,
            None,
            None,
            None,
            "vehicle_speed",
            sensor="speed_sensor",
        ),
    ]
    # One temperature channel per MEMS package (accelerometer packages and IMUs).
    for comp in sensors:
        if comp.sensor_kind in ("accelerometer", "imu"):
            channels.append(
                Channel(
                    temperature_channel_id(comp.id),
                    "temperature",
                    "degC",
                    TEMPERATURE_RATE_HZ,
                    comp.monitors,
                    None,
                    None,
                    comp.body,
                    comp.point_m,
                    "package_temperature",
                    sensor=comp.id,
                )
            )
    for side in DAMPER_SIDES:
        channels.append(
            Channel(
                setpoint_channel_id(side),
                "setpoint",
                "Pa",
                SETPOINT_RATE_HZ,
                f"valve_{side}",
                None,
                None,
                None,
                None,
                "valve_setpoint",
                sensor=None,
            )
        )
    # The alignment switch's level, reported every 2 s while it is ON (joint still aligned):
    # without it a long straight inside the re-arm band gives the fusion no absolute reference.
    # Appended last so that the per-channel random streams of the simulator (spawned in
    # channel order) stay those of the layout without it.
    channels.append(_switch_channel(ANGLE_ALIGNMENT_ON_ID, g))
    return Layout(tuple(members) + tuple(sensors), tuple(channels), g)


@functools.lru_cache(maxsize=8)
def default_layout(geometry: JointGeometry | None = None) -> Layout:
    """The default sensor layout of the articulation (paper section 4; research note 1.8).

    Parameters
    ----------
    geometry : JointGeometry, optional
        Distances placing the body points; default the empty bus of Table 1. Ids, units and
        rates do not depend on it.

    Returns
    -------
    Layout
        Frozen catalogue; the same object is returned for the same geometry.

    Notes
    -----
    Placement choices (documented in ``docs/sensor-layer.md``):

    * bearing: pivot, pair across the front-unit and rear-unit sides, dual-axis;
    * metalastiks: rear side, pivot +/-:data:`METALASTIK_LATERAL_OFFSET_M` laterally, pair across
      the joint frame and the rear-unit chassis (both on the rear body), dual-axis;
    * bumpers: pivot +/-:data:`BUMPER_LATERAL_OFFSET_M`, pair across striker (front unit) and
      block (rear unit), uni-axial along body x (tangential at the contact), 4 kHz;
    * mounts: the rear damper mount points (c2 - S2D, +/-S2/2), pair across body bracket and
      damper eye, uni-axial along body x;
    * IMUs on each unit's centre line, :data:`IMU_PIVOT_DISTANCE_M` from the pivot.
    """
    return _build_layout(JointGeometry() if geometry is None else geometry)


def nominal_frequency_hz(member_id: str, axis: str) -> float:
    """Nominal local natural frequency of a member along an axis, Hz (default layout)."""
    return default_layout().component(member_id).frequency_hz(axis)
