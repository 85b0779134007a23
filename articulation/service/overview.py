"""What the depot web app's pages show, computed from stored documents (pure functions; no
FastAPI here): one row per bus for the fleet page, the components of one bus for its page.

States are ordered ``unknown < ok < warning < action < stop``. A remaining life (RUL) is in
hours of operation (the monitor's trend runs over operating time); the pages convert it with
the bus's recent usage: days = RUL / (operating hours per day), km = RUL x (km per operating
hour), both over the usage window of :meth:`Store.fleet_rows` (days of the vehicle clock that
hold data, ending at the last one).
"""

from __future__ import annotations

import math
from typing import Any

from articulation.service.maintenance import URGENCY, recommendation_for
from articulation.service.store import FleetRow

__all__ = [
    "MEMBER_KINDS",
    "WORK_ORDER_FIELDS",
    "work_orders",
    "alarm_state",
    "component_states",
    "STATES",
    "bus_view",
    "commissioning_progress",
    "fleet_entry",
    "fleet_row",
    "remaining_life",
    "state_rank",
]

#: Component states, least to most severe.
STATES = ("unknown", "ok", "warning", "action", "stop")
#: Kinds of the joint's mechanical members and valves (the parts drawn on the bus page).
MEMBER_KINDS = ("bearing", "metalastik", "mount", "bumper", "valve")
_UNACKED = ("ACTIVE_UNACKED", "RETURNED_UNACKED")


def state_rank(state: str | None) -> int:
    """Position of a state in :data:`STATES` (an unrecognised one counts as ``unknown``)."""
    return STATES.index(state) if state in STATES else 0


def remaining_life(rul: dict | None, row: FleetRow) -> dict[str, float | None]:
    """A RUL in hours of operation, and in days and km at the bus's recent usage.

    Parameters
    ----------
    rul : dict or None
        The indicator document's ``rul_h``: quantiles ``p5``, ``p50``, ``p95`` of the
        remaining life, h of operation (None: no RUL predicted).
    row : FleetRow
        Its usage window (operating s, distance m, days).

    Returns
    -------
    dict
        ``rul_h`` (the median) and ``rul_h_p5`` (the earliest 5 %), and the same in days
        (``rul_days``, ``rul_days_p5``) and km (``rul_km``, ``rul_km_p5``); None where unknown
        (no RUL, or no usage recorded yet).
    """
    out: dict[str, float | None] = dict.fromkeys(
        ("rul_h", "rul_h_p5", "rul_days", "rul_days_p5", "rul_km", "rul_km_p5")
    )
    if not isinstance(rul, dict):
        return out
    op_h = row.usage_operating_s / 3600.0
    for key, q in (("", "p50"), ("_p5", "p5")):
        value = rul.get(q)
        if not isinstance(value, int | float) or not math.isfinite(value):
            continue
        out[f"rul_h{key}"] = float(value)
        if op_h > 0 and row.usage_days > 0:
            out[f"rul_days{key}"] = value / (op_h / row.usage_days)
            out[f"rul_km{key}"] = value * (row.usage_distance_m / 1000.0) / op_h
    return out


def commissioning_progress(health: dict | None) -> dict[str, Any]:
    """The teach-in's state and progress: indicators complete of all, and the mean fraction
    collected (each indicator's samples over those that end it, at most 1, times the same
    fraction of the periods of driving it must span)."""
    c = (health or {}).get("commissioning") or {}
    inds = list((c.get("indicators") or {}).values())
    done = sum(1 for p in inds if p.get("complete"))
    fractions = [
        1.0
        if p.get("complete")
        else min(1.0, p.get("samples", 0) / max(1, int(p.get("samples_needed") or 1)))
        * min(1.0, int(p.get("periods", 1)) / max(1, int(p.get("periods_needed", 1))))
        for p in inds
    ]
    return {
        "state": c.get("state", "unknown"),
        "complete": done,
        "total": len(inds),
        "fraction": sum(fractions) / len(fractions) if fractions else 0.0,
    }


_SUFFIX_STATE = {"warning": "warning", "action": "action", "stop": "stop"}
_PRIORITY_STATE = {1: "warning", 2: "warning", 3: "action", 4: "stop"}


def alarm_state(alarm: dict) -> str:
    """The state an alarm stands for while its condition is active: a wear alarm's level
    (``<mode>.warning|action|stop``), otherwise its priority (critical: stop, high: action,
    low and medium: warning); ``unknown`` once its condition has returned."""
    if not str(alarm.get("lifecycle", "")).startswith("ACTIVE"):
        return "unknown"
    level = str(alarm.get("alarm_id", "")).rsplit(".", 1)[-1]
    if level in _SUFFIX_STATE:
        return _SUFFIX_STATE[level]
    return _PRIORITY_STATE.get(int(alarm.get("priority", 1)), "warning")


def _alarm_component(alarm_id: str, components) -> str | None:
    """The component an alarm belongs to (its id's first part; ``imu.fault`` to none)."""
    head = alarm_id.split(".", 1)[0]
    return head if head in components else None


def component_states(health: dict | None, alarms: list[dict]) -> dict[str, str]:
    """Each component's state: the worse of its assessed health and its active alarms (a
    latched stop alarm keeps the component at stop after the indicator went back)."""
    comps = (health or {}).get("components") or {}
    out = {cid: c.get("state", "unknown") for cid, c in comps.items()}
    for a in alarms:
        cid = _alarm_component(str(a.get("alarm_id", "")), out)
        if cid is not None and state_rank(alarm_state(a)) > state_rank(out[cid]):
            out[cid] = alarm_state(a)
    return out


def _component_rul(comp: dict) -> dict | None:
    """The shortest RUL (by its median) of a component's indicators, or None."""
    ruls = [
        i["rul_h"]
        for i in comp.get("indicators", [])
        if isinstance(i.get("rul_h"), dict)
        and isinstance(i["rul_h"].get("p50"), int | float)
        and math.isfinite(i["rul_h"]["p50"])
    ]
    return min(ruls, key=lambda r: r["p50"]) if ruls else None


def _rul_key(comp: dict) -> float:
    rul = _component_rul(comp)
    return math.inf if rul is None else float(rul["p50"])


def _worst_failure_mode(comp: dict) -> str | None:
    modes = comp.get("failure_modes") or {}
    if not modes:
        return None
    return max(modes, key=lambda m: state_rank(modes[m].get("state")))


def fleet_entry(health: dict | None, alarms: list[dict] | None) -> dict[str, Any]:
    """What the fleet table shows of a bus that depends only on its health and alarms
    (computed at each commit and stored, so the fleet page parses no health document).

    Returns
    -------
    dict
        ``state`` (worst of the components, each the worse of its health and its active
        alarms (:func:`component_states`), and of the vehicle's active alarms; ``stop`` while
        the joint is in its emergency state); ``emergency``; ``unacked`` (alarms waiting for
        an acknowledgement, shelved ones left out) and ``unacked_priority`` (their highest
        priority, 0 if none); ``active`` (active alarms); ``urgent`` (the most severe
        component, ties to the shortest RUL, with its failure mode and its RUL quantiles in h
        as ``rul``; None while every component is ok without a RUL); ``commissioning``.
    """
    health = health or {}
    alarms = alarms or []
    states = component_states(health, alarms)
    comps: dict = {
        cid: {**c, "state": states[cid]} for cid, c in (health.get("components") or {}).items()
    }
    emergency = bool(health.get("emergency"))
    worst = max((state_rank(st) for st in states.values()), default=0)
    worst = max(worst, *(state_rank(alarm_state(a)) for a in alarms), 0)
    unacked = [a for a in alarms if a.get("lifecycle") in _UNACKED and not a.get("shelved")]
    urgent = None
    ranked = sorted(
        comps.items(), key=lambda kv: (-state_rank(kv[1].get("state")), _rul_key(kv[1]), kv[0])
    )
    if ranked:
        cid, comp = ranked[0]
        rul = _component_rul(comp)
        if state_rank(comp.get("state")) > state_rank("ok") or rul is not None:
            urgent = {
                "component": cid,
                "state": comp.get("state", "unknown"),
                "failure_mode": _worst_failure_mode(comp),
                "rul": rul,
            }
    return {
        "state": "stop" if emergency else STATES[worst],
        "emergency": emergency,
        "unacked": len(unacked),
        "unacked_priority": max((int(a.get("priority", 0)) for a in unacked), default=0),
        "active": sum(1 for a in alarms if str(a.get("lifecycle", "")).startswith("ACTIVE")),
        "urgent": urgent,
        "commissioning": commissioning_progress(health),
    }


def fleet_row(row: FleetRow) -> dict[str, Any]:
    """One bus as the fleet table shows it: ``vehicle_id``, its :func:`fleet_entry` (the
    stored one, or computed from the row's documents), the urgent component's remaining life
    in h, days and km at the bus's usage (:func:`remaining_life`, merged into ``urgent``),
    ``last_data_unix_s`` (when its last batch arrived) and ``last_t_end_s`` (its vehicle
    clock then)."""
    entry = row.entry if row.entry is not None else fleet_entry(row.health, row.alarms)
    urgent = entry.get("urgent")
    if urgent is not None:
        urgent = {
            **{k: v for k, v in urgent.items() if k != "rul"},
            **remaining_life(urgent.get("rul"), row),
        }
    return {
        "vehicle_id": row.vehicle_id,
        **entry,
        "urgent": urgent,
        "last_data_unix_s": row.last_received_unix_s,
        "last_t_end_s": row.last_t_end_s,
    }


def _evidence(cid: str, comp: dict, alarms: list[dict]) -> list[dict[str, Any]]:
    """Which alarms of the component are raised and since when, its indicators beyond which
    limit."""
    out = []
    for a in alarms:
        aid = str(a.get("alarm_id", ""))
        if _alarm_component(aid, (cid,)) == cid:
            out.append(
                {
                    "alarm_id": aid,
                    "lifecycle": a.get("lifecycle"),
                    "since_s": a.get("active_since_s"),
                    "value": a.get("value"),
                }
            )
    for ind in comp.get("indicators", []):
        value, limits = ind.get("value"), ind.get("limits") or {}
        if not isinstance(value, int | float):
            continue
        crossed = [k for k in ("stop", "action", "warning") if _beyond(value, limits.get(k))]
        if crossed:
            out.append({"indicator": ind.get("name"), "value": value, "beyond": crossed[0]})
    return out


def _beyond(value: float, limit: float | None) -> bool:
    return isinstance(limit, int | float) and math.isfinite(limit) and value >= limit


def bus_view(row: FleetRow) -> dict[str, Any]:
    """Everything the bus page shows of one bus.

    Returns
    -------
    dict
        ``summary`` (its :func:`fleet_row`); ``members`` and ``sensors``: per component id its
        ``kind``, ``state`` (:func:`component_states`), failure modes (``state`` each),
        indicators (as the health document gives them, with ``rul`` in h, days and km),
        ``evidence`` and, when its state is warning or worse, a ``recommendation`` (the
        worst failure mode's, with its ``urgency``).
    """
    health = row.health or {}
    alarms = row.alarms or []
    states = component_states(health, alarms)
    members: dict[str, dict] = {}
    sensors: dict[str, dict] = {}
    for cid, comp in sorted((health.get("components") or {}).items()):
        kind = comp.get("kind", "sensor")
        state = states[cid]
        modes = comp.get("failure_modes") or {}
        indicators = [
            {**ind, "rul": remaining_life(ind.get("rul_h"), row)}
            for ind in comp.get("indicators", [])
        ]
        rec = None
        if state_rank(state) >= state_rank("warning"):
            fm = _worst_failure_mode(comp) or cid
            r = recommendation_for(fm, kind)
            rec = {
                "failure_mode": fm,
                "urgency": URGENCY.get(state, ""),
                "title": r.title,
                "inspect": r.inspect,
                "adjust": r.adjust,
                "replace": r.replace,
                "safety": r.safety,
            }
        entry = {
            "kind": kind,
            "state": state,
            "failure_modes": {m: {"state": v.get("state", "unknown")} for m, v in modes.items()},
            "indicators": indicators,
            "evidence": _evidence(cid, comp, alarms),
            "recommendation": rec,
            "fault": comp.get("fault"),
            "diagnosis": comp.get("diagnosis"),
        }
        (members if kind in MEMBER_KINDS else sensors)[cid] = entry
    return {"summary": fleet_row(row), "members": members, "sensors": sensors}


#: The columns of a work-order line, in order (the CSV header).
WORK_ORDER_FIELDS = (
    "vehicle_id",
    "component",
    "kind",
    "state",
    "failure_mode",
    "urgency",
    "title",
    "inspect",
    "adjust",
    "replace",
    "safety",
    "alarms",
    "since_s",
    "rul_h",
    "rul_days",
    "rul_km",
)


def work_orders(row: FleetRow) -> list[dict[str, Any]]:
    """The recommended actions of one bus, a line per component at warning or worse (needs
    the row's documents), the most severe first, for a maintenance-management system.

    Returns
    -------
    list of dict
        Keys :data:`WORK_ORDER_FIELDS`: the component, its kind and state, the failure mode and
        the recommendation (:mod:`articulation.service.maintenance`), the alarms raised on it
        (space-separated ids) and since when (s, vehicle clock; the earliest active one, None if
        none is active), and its shortest remaining life (median) in h, days and km.
    """
    view = bus_view(row)
    out = []
    for cid, c in {**view["members"], **view["sensors"]}.items():
        rec = c["recommendation"]
        if rec is None:
            continue
        alarms = [e for e in c["evidence"] if "alarm_id" in e]
        since = [e["since_s"] for e in alarms if isinstance(e.get("since_s"), int | float)]
        ruls = [i["rul"] for i in c["indicators"] if i["rul"]["rul_h"] is not None]
        rul = min(ruls, key=lambda r: r["rul_h"]) if ruls else {}
        out.append(
            {
                "vehicle_id": row.vehicle_id,
                "component": cid,
                "kind": c["kind"],
                "state": c["state"],
                "failure_mode": rec["failure_mode"],
                "urgency": rec["urgency"],
                "title": rec["title"],
                "inspect": rec["inspect"],
                "adjust": rec["adjust"],
                "replace": rec["replace"],
                "safety": rec["safety"],
                "alarms": " ".join(e["alarm_id"] for e in alarms),
                "since_s": min(since) if since else None,
                "rul_h": rul.get("rul_h"),
                "rul_days": rul.get("rul_days"),
                "rul_km": rul.get("rul_km"),
            }
        )
    out.sort(key=lambda w: (-state_rank(w["state"]), not w["safety"], w["component"]))
    return out
