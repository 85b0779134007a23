"""The single source of Rerun entity paths, application ids and the timeline name.

Everything the live view logs, and everything the blueprints show, is named here (issue 5,
"Rerun live view": one module owns the entity paths). Paths are functions of the vehicle id and,
where it applies, of a member, component or damper side of :mod:`articulation.layout`; no other
module spells a path. The names of the monitor's series that the paths show are the layout's
(``ANGLE_FUSED_SERIES``, ``damper_series``, ...): they are a contract of the monitor, while
paths, display units and the sigma band are presentation, and live here.

Tree of one vehicle (``<vid>`` escaped with :func:`rerun.escape_entity_path_part`)::

    /vehicle/<vid>/angle/{primary,redundant,fused,fused_upper,fused_lower}_deg
    /vehicle/<vid>/angle_rate/fused_degps
    /vehicle/<vid>/damper/{left,right}/{dp,setpoint}_bar
    /vehicle/<vid>/displacement/<member>/{estimate,indicator}_mm
    /vehicle/<vid>/displacement/<member>/limits_mm  warning, action, stop: 3 values per row
    /vehicle/<vid>/health/state_levels              0..4 (unknown..stop), one value per component
    /vehicle/<vid>/health/summary                   markdown table of the latest health
    /vehicle/<vid>/alarms                           the alarm journal as a text log
    /vehicle/<vid>/top_view/{rear_unit,front_unit,joint,dampers,members,legend,leaders}

Series that change together share one entity with several values per row (the three limits of
a member; the state levels of all components): every ``send_columns`` call has a fixed cost of
about 0.4 ms (measured, ``bench/bench_rerun.py``), so fewer, wider calls keep the live view cheap.

Angles are shown in degrees, pressures in bar and displacements in mm, because those are the
units people read on a dashboard; the suffix of every leaf says which (house rule: names at a
boundary carry their unit). The conversion factors live next to the paths
(:data:`SERIES_SCALE`) so the name and the unit can never disagree.

Recordings: one per vehicle, and one *application id* per vehicle too. The Rerun viewer shares
one blueprint between all recordings of an application id (Rerun docs, "Recordings"), and the
blueprint's view origins contain the vehicle id, so per-vehicle application ids are what lets
every bus keep its own working layout in one viewer.
"""

from __future__ import annotations

from collections.abc import Iterable

import rerun as rr

from articulation.errors import ParameterError
from articulation.layout import (
    ANGLE_FUSED_SERIES,
    ANGLE_PRIMARY_SERIES,
    ANGLE_RATE_SERIES,
    ANGLE_REDUNDANT_SERIES,
    DAMPER_SERIES_QUANTITIES,
    DAMPER_SIDES,
    damper_series,
    displacement_series_member,
)
from articulation.units import DEG_PER_RAD, PA_PER_BAR

__all__ = [
    "ALARM_LOG",
    "ANGLE_SOURCES",
    "APPLICATION_PREFIX",
    "DAMPER_QUANTITIES",
    "DAMPER_SIDES",
    "DISPLACEMENT_QUANTITIES",
    "LIMIT_LEVELS",
    "SERIES_SCALE",
    "TIMELINE",
    "TOP_VIEW_PARTS",
    "alarms_path",
    "angle_path",
    "angle_rate_path",
    "angle_root",
    "application_id",
    "damper_path",
    "damper_root",
    "displacement_member_root",
    "displacement_path",
    "displacement_root",
    "health_root",
    "health_states_path",
    "health_summary_path",
    "recording_id",
    "series_path",
    "top_view_path",
    "top_view_root",
    "unit_suffix",
    "vehicle_root",
]

#: Prefix of every application id (``articulation-<vehicle id>``).
APPLICATION_PREFIX = "articulation"
#: The one timeline: vehicle clock as a Rerun *duration*, sent in integer nanoseconds
#: (architecture doc, data contract: integer ns wherever an exact time goes to Rerun).
TIMELINE = "vehicle_time"
#: Articulation-angle series: primary sensor, redundant path, fused estimate and its +-1 sigma.
ANGLE_SOURCES = ("primary", "redundant", "fused", "fused_upper", "fused_lower")
#: Leaves of a damper's paths, one per series quantity of the layout: chamber pressure
#: difference (chamber 2 - chamber 1) and the valve set point (``DAMPER_SIDES``: the layout's).
DAMPER_QUANTITIES = DAMPER_SERIES_QUANTITIES
#: Displacement series of a member: the per-window eq (29) estimate, the wear indicator the
#: health assessment compares with the limits, and the limits (:data:`LIMIT_LEVELS`, one row).
DISPLACEMENT_QUANTITIES = ("estimate", "indicator", "limits")
#: Order of the values in a ``limits_mm`` row.
LIMIT_LEVELS = ("warning", "action", "stop")
TOP_VIEW_PARTS = ("rear_unit", "front_unit", "joint", "dampers", "members", "legend", "leaders")
ALARM_LOG = "alarms"

#: SI value -> displayed value, keyed by the unit suffix of the leaf.
SERIES_SCALE = {"deg": DEG_PER_RAD, "degps": DEG_PER_RAD, "bar": 1.0 / PA_PER_BAR, "mm": 1.0e3}

#: Monitor series (names of :mod:`articulation.layout`) shown as an angle source.
_ANGLE_SOURCE_OF_SERIES = {
    ANGLE_PRIMARY_SERIES: "primary",
    ANGLE_REDUNDANT_SERIES: "redundant",
    ANGLE_FUSED_SERIES: "fused",
}
#: Monitor series of the dampers -> (side, quantity) of their paths.
_DAMPER_OF_SERIES = {
    damper_series(side, q): (side, q) for side in DAMPER_SIDES for q in DAMPER_QUANTITIES
}


def _part(value: str, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise ParameterError(f"{what} must be a non-empty string, was {value!r}")
    return rr.escape_entity_path_part(value)


def _choice(value: str, allowed: Iterable[str], what: str) -> str:
    allowed = tuple(allowed)
    if value not in allowed:
        raise ParameterError(f"{what} must be one of {allowed}, was {value!r}")
    return value


def application_id(vehicle_id: str) -> str:
    """Rerun application id of a vehicle's recording (``articulation-<vehicle id>``)."""
    _part(vehicle_id, "vehicle_id")
    return f"{APPLICATION_PREFIX}-{vehicle_id}"


def recording_id(vehicle_id: str) -> str:
    """Rerun recording id of a vehicle: the vehicle id itself, so that a restarted service
    keeps appending to the same logical recording in a running viewer."""
    _part(vehicle_id, "vehicle_id")
    return vehicle_id


def vehicle_root(vehicle_id: str) -> str:
    """``/vehicle/<vid>``: root of everything logged for one vehicle."""
    return f"/vehicle/{_part(vehicle_id, 'vehicle_id')}"


def angle_root(vehicle_id: str) -> str:
    """Subtree of the articulation-angle series (degrees)."""
    return f"{vehicle_root(vehicle_id)}/angle"


def angle_path(vehicle_id: str, source: str) -> str:
    """Articulation angle of one source (:data:`ANGLE_SOURCES`), degrees."""
    return f"{angle_root(vehicle_id)}/{_choice(source, ANGLE_SOURCES, 'angle source')}_deg"


def angle_rate_path(vehicle_id: str) -> str:
    """Fused articulation rate (paper eq 6: gamma_dot = omega1 - omega2), deg/s."""
    return f"{vehicle_root(vehicle_id)}/angle_rate/fused_degps"


def damper_root(vehicle_id: str) -> str:
    """Subtree of both dampers' pressure series (bar)."""
    return f"{vehicle_root(vehicle_id)}/damper"


def damper_path(vehicle_id: str, side: str, quantity: str) -> str:
    """Pressure series of one damper: ``dp`` (chamber 2 - chamber 1) or ``setpoint`` (the valve's
    commanded level, paper section 2.4), bar."""
    side = _choice(side, DAMPER_SIDES, "damper side")
    quantity = _choice(quantity, DAMPER_QUANTITIES, "damper quantity")
    return f"{damper_root(vehicle_id)}/{side}/{quantity}_bar"


def displacement_root(vehicle_id: str) -> str:
    """Subtree of every member's displacement estimate and limits (mm)."""
    return f"{vehicle_root(vehicle_id)}/displacement"


def displacement_member_root(vehicle_id: str, member: str) -> str:
    """Subtree of one member: its estimate and its limits, all in mm."""
    return f"{displacement_root(vehicle_id)}/{_part(member, 'member')}"


def displacement_path(vehicle_id: str, member: str, quantity: str) -> str:
    """One member's relative-displacement amplitude per window (paper eq 29, ``estimate``), its
    wear indicator (``indicator``, the monitor's ``<member>.displacement_m``) or the indicator's
    limits (``limits``: warning, action and stop in one row, :data:`LIMIT_LEVELS`), mm."""
    quantity = _choice(quantity, DISPLACEMENT_QUANTITIES, "displacement quantity")
    return f"{displacement_member_root(vehicle_id, member)}/{quantity}_mm"


def health_root(vehicle_id: str) -> str:
    """Subtree of the health states and the health summary."""
    return f"{vehicle_root(vehicle_id)}/health"


def health_states_path(vehicle_id: str) -> str:
    """State levels of all components, one value per component in a fixed order: 0 unknown,
    1 ok, 2 warning, 3 action, 4 stop (:class:`articulation.signal.health.HealthState`)."""
    return f"{health_root(vehicle_id)}/state_levels"


def health_summary_path(vehicle_id: str) -> str:
    """Markdown table of the latest health of every component."""
    return f"{health_root(vehicle_id)}/summary"


def alarms_path(vehicle_id: str) -> str:
    """The alarm journal of :mod:`articulation.signal.alarms`, one text-log row per entry."""
    return f"{vehicle_root(vehicle_id)}/{ALARM_LOG}"


def top_view_root(vehicle_id: str) -> str:
    """Subtree of the top-down drawing of the two units (:mod:`.top_view`)."""
    return f"{vehicle_root(vehicle_id)}/top_view"


def top_view_path(vehicle_id: str, part: str) -> str:
    """One part of the top-down drawing (:data:`TOP_VIEW_PARTS`)."""
    return f"{top_view_root(vehicle_id)}/{_choice(part, TOP_VIEW_PARTS, 'top-view part')}"


def series_path(vehicle_id: str, series_name: str) -> str | None:
    """Entity path of a :class:`articulation.signal.monitor.MonitorUpdate` series, or None.

    Known names (spelled by :mod:`articulation.layout`): ``angle/primary``,
    ``angle/redundant``, ``angle/fused``, ``angle/rate``, ``pressure/<side>/dp``,
    ``pressure/<side>/setpoint`` and ``displacement/<member>``. None for
    ``angle/fused_sigma`` (drawn as the band ``fused_upper``/``fused_lower``), for
    ``valve/<side>/state`` (the valve diagnosis reaches the view through the health: damper
    colours, state levels and the health table) and for any name not listed here, which the
    live view skips rather than invent a path for.
    """
    if series_name in _ANGLE_SOURCE_OF_SERIES:
        return angle_path(vehicle_id, _ANGLE_SOURCE_OF_SERIES[series_name])
    if series_name == ANGLE_RATE_SERIES:
        return angle_rate_path(vehicle_id)
    if series_name in _DAMPER_OF_SERIES:
        return damper_path(vehicle_id, *_DAMPER_OF_SERIES[series_name])
    member = displacement_series_member(series_name)
    return None if member is None else displacement_path(vehicle_id, member, "estimate")


def unit_suffix(path: str) -> str | None:
    """The unit suffix of a leaf (``deg``, ``degps``, ``bar``, ``mm``), or None."""
    leaf = path.rsplit("/", 1)[-1]
    if "_" not in leaf:
        return None
    suffix = leaf.rsplit("_", 1)[-1]
    return suffix if suffix in SERIES_SCALE else None
