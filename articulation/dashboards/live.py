"""The Rerun live view: monitor updates -> one recording per vehicle, off the request path.

Issue 5, "Rerun live view": every batch the monitor processes
(:class:`articulation.signal.monitor.MonitorUpdate`) is logged with ``send_columns`` on a
``vehicle_time`` timeline (integer nanoseconds of the vehicle clock), into one recording per
vehicle, with the blueprint of :mod:`articulation.dashboards.blueprints`. A viewer that is slow
or absent must never fail or slow ingest, so :class:`RerunLive` puts updates on a bounded queue
(``submit`` never blocks: a full queue drops and counts) and one worker thread does all the Rerun
work, catching and counting every exception.

Layers, pure first:

* :func:`update_columns`, :func:`journal_rows`, :func:`health_markdown`,
  :func:`top_view_frame` turn an update and a health report into arrays keyed by entity path
  (numpy only, so they are tested without Rerun);
* :func:`log_static` and :func:`log_update` send them to an explicit ``rr.RecordingStream``;
* :class:`RerunLive` owns the recordings, the sinks, the queue and the worker.

Sinks (:class:`RrdDirectory`, :class:`GrpcViewer`, :class:`ServeWebViewer`; several at once tee):
a ``.rrd`` file per vehicle, a viewer's gRPC address, or a web viewer plus gRPC proxy served by
the ``rerun`` binary bound to 127.0.0.1 (``rr.serve_web_viewer`` and ``rr.serve_grpc`` bind
0.0.0.0, research notes 1.7 and 4.1). The binary is started directly, not through the console
script, so that stopping it stops the viewer (notes 1.1), with ``CI`` set in its environment,
which turns the viewer's analytics off (notes 1.9).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import socket
import subprocess
import time
import urllib.parse
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from articulation.dashboards import entities as ent
from articulation.dashboards import top_view as tv
from articulation.errors import ConfigError
from articulation.layout import (
    ANGLE_FUSED_SERIES,
    ANGLE_FUSED_SIGMA_SERIES,
    Layout,
    default_layout,
    wear_indicator,
    wear_indicator_member,
)
from articulation.units import DEG_PER_RAD
from articulation.workers import QueueWorker

if TYPE_CHECKING:  # the live module stays cheap to import for the service
    from articulation.signal.reports import FusedAngleReading, HealthReport, MonitorUpdate

__all__ = [
    "GrpcViewer",
    "RerunLive",
    "RrdDirectory",
    "ServeWebViewer",
    "health_markdown",
    "journal_rows",
    "log_static",
    "log_update",
    "rerun_binary",
    "seconds_to_ns",
    "state_components",
    "top_view_frame",
    "update_columns",
]

_NS_PER_S = 1_000_000_000

# Series styling, logged once per recording: (display name, RGB, line width in UI points).
_ANGLE_STYLE = {
    "primary": ("primary sensor", (230, 120, 30), 1.5),
    "redundant": ("redundant (IMU + alignment)", (170, 90, 220), 1.5),
    "fused": ("fused", (40, 130, 240), 2.5),
    "fused_upper": ("fused + 1 sigma", (140, 185, 245), 1.0),
    "fused_lower": ("fused - 1 sigma", (140, 185, 245), 1.0),
}
_DAMPER_STYLE = {
    ("left", "dp"): ("left dp", (40, 130, 240), 1.5),
    ("left", "setpoint"): ("left set point", (120, 200, 255), 2.5),
    ("right", "dp"): ("right dp", (230, 60, 60), 1.5),
    ("right", "setpoint"): ("right set point", (255, 160, 150), 2.5),
}
_DISPLACEMENT_STYLE = {
    "estimate": ("window estimate", (80, 210, 255), 1.2),
    "indicator": ("wear indicator", (40, 70, 200), 2.5),
}
_LIMIT_STYLE = {
    level: (f"{level} limit", tv.STATE_COLOURS[level], 1.0) for level in ent.LIMIT_LEVELS
}
_COMPONENT_PALETTE = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (188, 189, 34),
    (23, 190, 207),
    (200, 200, 200),
]
_FRONT_UNIT_COLOUR = (210, 210, 210)
_REAR_UNIT_COLOUR = (160, 160, 160)

#: Components whose state is plotted besides the monitored members (in this order, after them).
EXTRA_COMPONENTS = ("valve_left", "valve_right", "angle_primary")


def state_components(layout: Layout | None = None) -> tuple[str, ...]:
    """Components of the ``health/state_levels`` row, in order: the layout's monitored members,
    then :data:`EXTRA_COMPONENTS`."""
    return (*tv.member_points_m(layout or default_layout())[0], *EXTRA_COMPONENTS)


# ------------------------------------------------------------------------------------------
# Pure part: update -> columns
# ------------------------------------------------------------------------------------------


def seconds_to_ns(t_s) -> np.ndarray:
    """Vehicle-clock seconds -> integer nanoseconds (rounded to the nearest ns).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Times, s.

    Returns
    -------
    ndarray of int64, shape (n,)
    """
    return np.rint(np.asarray(t_s, dtype=float) * _NS_PER_S).astype(np.int64)


def _finite_pair(t_s, values) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t_s, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    n = min(t.size, v.size)
    t, v = t[:n], v[:n]
    keep = np.isfinite(t) & np.isfinite(v)
    return t[keep], v[keep]


def _num(x) -> float:
    """A float, NaN for None or anything not numeric."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def _known(x: float) -> float:
    """``x``, or NaN when it is not finite (a limit not known yet)."""
    return x if math.isfinite(x) else math.nan


def _health_time_s(update: MonitorUpdate, health: HealthReport | None) -> float:
    t = _num(None if health is None else health.t_s)
    return t if math.isfinite(t) else float(update.t_end_s)


def update_columns(
    update: MonitorUpdate, health: HealthReport | None = None, layout: Layout | None = None
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Scalar columns of one monitor update, keyed by entity path, in display units.

    Parameters
    ----------
    update : MonitorUpdate
        ``series`` maps names (``angle/fused``, ``pressure/left/dp``, ``displacement/bearing``,
        ...) to ``(t_s, values)`` in SI (s; rad, rad/s, Pa, m); ``vehicle_id`` names the paths.
    health : HealthReport, optional
        ``VehicleMonitor.health()``: each member's indicator limits (m) become one row
        (warning, action, stop; NaN where not yet known) at the health time, and the components'
        states one row of levels 0..4 (NaN for a component the health does not report).
    layout : Layout, optional
        Fixes the order of the state levels (:func:`state_components`).

    The update's wear indicators (``indicators`` named ``<member>.displacement_m``, m) go to
    ``displacement/<member>/indicator_mm``, valid samples only.

    Returns
    -------
    dict of str to (ndarray of int64, ndarray of float)
        Entity path -> (time in ns, shape (n,); values in the unit of the path's suffix: deg,
        deg/s, bar, mm), shape (n,), or (n, k) for the entities with k values per row.
        Non-finite samples are left out. ``angle/fused_sigma`` becomes the band
        ``fused_upper``/``fused_lower`` = fused +- sigma (same times as the fused series).
        Series with no known path (:func:`entities.series_path`) are left out.
    """
    vid = update.vehicle_id
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    series = update.series or {}
    for name, (t_s, values) in series.items():
        path = ent.series_path(vid, name)
        if path is None:
            continue
        t, v = _finite_pair(t_s, values)
        out[path] = (seconds_to_ns(t), v * ent.SERIES_SCALE[cast(str, ent.unit_suffix(path))])
    for ind in update.indicators or ():
        member = wear_indicator_member(ind.name)
        if member is None:
            continue
        valid = np.asarray(ind.valid, dtype=bool)
        values = np.where(valid, np.asarray(ind.values, dtype=float), np.nan)
        t, v = _finite_pair(ind.t_s, values)
        out[ent.displacement_path(vid, member, "indicator")] = (
            seconds_to_ns(t),
            v * ent.SERIES_SCALE["mm"],
        )
    if ANGLE_FUSED_SERIES in series and ANGLE_FUSED_SIGMA_SERIES in series:
        t_f, g = (np.asarray(a, dtype=float).ravel() for a in series[ANGLE_FUSED_SERIES])
        t_sig, sig = (np.asarray(a, dtype=float).ravel() for a in series[ANGLE_FUSED_SIGMA_SERIES])
        if t_f.shape == t_sig.shape and np.array_equal(t_f, t_sig):
            for source, sign in (("fused_upper", 1.0), ("fused_lower", -1.0)):
                t, v = _finite_pair(t_f, g + sign * sig)
                out[ent.angle_path(vid, source)] = (seconds_to_ns(t), v * DEG_PER_RAD)
    if health is not None:
        t_ns = seconds_to_ns([_health_time_s(update, health)])
        mm = ent.SERIES_SCALE["mm"]
        comps = health.components
        order = state_components(layout)
        out[ent.health_states_path(vid)] = (
            t_ns,
            np.array(
                [
                    [
                        float(tv.state_level(comps[c].state.label)) if c in comps else math.nan
                        for c in order
                    ]
                ]
            ),
        )
        for comp_id, comp in comps.items():
            for hi in comp.indicators:
                lim = hi.limits
                if hi.name != wear_indicator(comp_id) or lim is None:
                    continue
                row = np.array([_known(getattr(lim, level)) for level in ent.LIMIT_LEVELS]) * mm
                if np.isfinite(row).any():
                    out[ent.displacement_path(vid, comp_id, "limits")] = (t_ns, row[None, :])
    return out


_LEVEL_BY_PRIORITY = {1: "WARN", 2: "WARN", 3: "ERROR", 4: "CRITICAL"}


def _entry_record(entry) -> dict:
    return entry.to_record() if hasattr(entry, "to_record") else dict(entry)


def _entry_level(rec: Mapping) -> str:
    """Text-log level: raising an alarm by its priority; other lifecycle steps INFO; changes of
    shelving, suppression and service DEBUG (they are many and rarely urgent)."""
    aspect, to_state = str(rec.get("aspect")), str(rec.get("to_state"))
    if aspect == "lifecycle":
        if to_state == "ACTIVE_UNACKED":
            p = _num(rec.get("priority"))
            return _LEVEL_BY_PRIORITY.get(int(p) if math.isfinite(p) else 1, "WARN")
        return "INFO"
    if aspect == "condition":
        return "INFO"
    return "DEBUG"


def journal_rows(entries: Iterable) -> tuple[np.ndarray, list[str], list[str]]:
    """Alarm-journal entries as text-log rows.

    Parameters
    ----------
    entries : iterable of Transition or dict
        ``articulation.signal.alarms.Transition`` objects (or their ``to_record()`` dicts).

    Returns
    -------
    t_ns : ndarray of int64, shape (n,)
        Entry times, ns (entries without a finite time are left out).
    texts : list of str
        One line per entry: alarm, aspect, from -> to, cause, who/why, value.
    levels : list of str
        Rerun text-log levels (``CRITICAL``, ``ERROR``, ``WARN``, ``INFO``, ``DEBUG``).
    """
    times, texts, levels = [], [], []
    for e in entries:
        r = _entry_record(e)
        t = _num(r.get("t_s"))
        if not math.isfinite(t):
            continue
        text = (
            f"[{r.get('seq', '?')}] {r.get('alarm_id')}: {r.get('aspect')} "
            f"{r.get('from_state')} -> {r.get('to_state')} ({r.get('cause')})"
        )
        if r.get("why"):
            text += f" - {r['why']}"
        if r.get("who") and r.get("who") != "system":
            text += f" by {r['who']}"
        value = _num(r.get("value"))
        if math.isfinite(value):
            text += f"; value {value:.4g}"
        times.append(t)
        texts.append(text)
        levels.append(_entry_level(r))
    return seconds_to_ns(times), texts, levels


def _fmt(x, scale: float = 1.0, spec: str = ".3g") -> str:
    v = _num(x)
    return "-" if not math.isfinite(v) else format(v * scale, spec)


def health_markdown(health: HealthReport, fused: FusedAngleReading | None = None) -> str:
    """The latest health of every component as a markdown table (values and limits in mm).

    Parameters
    ----------
    health : HealthReport
        ``VehicleMonitor.health()`` (components with state, event state, indicators, limits).
    fused : FusedAngleReading, optional
        ``MonitorUpdate.fused``: the latest fused angle (rad) and 1-sigma (rad), trusted sources
        and the primary sensor's status, shown above the table.
    """
    mm = ent.SERIES_SCALE["mm"]
    head = f"**{health.vehicle_id}** t = {_fmt(health.t_s, 1, '.1f')} s"
    if fused is not None:
        trusted = ", ".join(s.name.lower() for s in fused.trusted_sources)
        head += (
            f"; angle {_fmt(fused.angle_rad, DEG_PER_RAD, '+.2f')} +- "
            f"{_fmt(fused.sigma_rad, DEG_PER_RAD, '.3f')} deg; trusted "
            f"{trusted or 'none'}; primary sensor {fused.primary_status.name.lower()}"
        )
    lines = [head]
    if health.emergency:
        lines.append("**EMERGENCY: joint malfunction reported to the damping control**")
    lines += [
        "",
        "| component | state | event state | value mm | warning mm | action mm | stop mm |",
        "|---|---|---|---|---|---|---|",
    ]
    for comp_id, comp in health.components.items():
        ind = next((i for i in comp.indicators if wear_indicator_member(i.name) is not None), None)
        value, lim = (None, None) if ind is None else (ind.value, ind.limits)
        levels = (None, None, None) if lim is None else (lim.warning, lim.action, lim.stop)
        warning, action, stop = (_fmt(x, mm, ".4f") for x in levels)
        lines.append(
            f"| {comp_id} | {comp.state.label} | {_fmt(comp.event_state)} | "
            f"{_fmt(value, mm, '.4f')} | {warning} | {action} | {stop} |"
        )
    return "\n".join(lines)


def _state_of(health: HealthReport | None, comp_id: str) -> str:
    comp = None if health is None else health.components.get(comp_id)
    return "unknown" if comp is None else comp.state.label


def top_view_frame(
    gamma_rad: float,
    health: HealthReport | None,
    layout: Layout,
    geometry: tv.TopViewGeometry | None = None,
) -> dict[str, Any]:
    """Geometry and colours of the temporal part of the top view at one articulation angle.

    Parameters
    ----------
    gamma_rad : float
        Articulation angle, rad (NaN draws the units aligned).
    health : HealthReport or None
        ``VehicleMonitor.health()``; missing components are drawn as ``unknown``.
    layout : Layout
        Member positions (:func:`top_view.member_points_m`) and damper geometry.
    geometry : TopViewGeometry, optional

    Returns
    -------
    dict
        ``front_unit``: list of (k, 2) strips and a label; ``dampers``: (2, 2, 2) segments and
        (2, 3) colours by valve health; ``members``: ids, (n, 2) points, (n, 3) colours and state
        labels; ``legend``: (n, 2) label positions, colours, labels and the (2, 2) leader lines
        from each member to its label. Every point is in screen coordinates
        (:func:`top_view.to_screen`), m.
    """
    g = float(gamma_rad) if math.isfinite(_num(gamma_rad)) else 0.0
    strips = [tv.to_screen(s) for s in tv.front_unit_strips_m(g, geometry)]
    dampers = tv.to_screen(tv.damper_segments_m(g, layout.geometry.mounts))
    ids, pts = tv.member_points_m(layout)
    states = [_state_of(health, m) for m in ids]
    colours = np.array([tv.state_colour(s) for s in states], dtype=np.uint8).reshape(-1, 3)
    legend = tv.legend_positions_m(pts)
    return {
        "front_unit": {
            "strips": strips,
            "label": f"front unit, gamma = {g * DEG_PER_RAD:+.1f} deg",
        },
        "dampers": {
            "segments": dampers,
            "colours": np.array(
                [tv.state_colour(_state_of(health, f"valve_{s}")) for s in ent.DAMPER_SIDES],
                dtype=np.uint8,
            ),
        },
        "members": {"ids": ids, "points": tv.to_screen(pts), "colours": colours, "states": states},
        "legend": {
            "points": tv.to_screen(legend),
            "colours": colours,
            "labels": [f"{m}: {s}" for m, s in zip(ids, states, strict=True)],
            "leaders": [tv.to_screen(np.stack([a, b])) for a, b in zip(pts, legend, strict=True)],
        },
    }


# ------------------------------------------------------------------------------------------
# Rerun part: explicit recording stream
# ------------------------------------------------------------------------------------------


def _rr():
    import rerun as rr  # local: importing the live module stays cheap for the service

    return rr


def _time(rr, t_ns: np.ndarray):
    return rr.TimeColumn(
        ent.TIMELINE, duration=np.asarray(t_ns, dtype=np.int64).astype("timedelta64[ns]")
    )


def _style(rec, path: str, name: str, colour, width: float) -> None:
    rr = _rr()
    rec.log(path, rr.SeriesLines(names=name, colors=[colour], widths=width), static=True)


def log_static(
    rec,
    vehicle_id: str,
    layout: Layout | None = None,
    geometry: tv.TopViewGeometry | None = None,
    members: Sequence[str] | None = None,
) -> None:
    """Styling of every series and the fixed part of the top view, once per recording.

    Only style components (``SeriesLines``) and fixed geometry are static; no ``Scalars`` are
    ever logged static, since static data would hide the temporal rows of the same component
    (research notes 1.3).

    Parameters
    ----------
    rec : rerun.RecordingStream
    vehicle_id : str
    layout : Layout, optional
    geometry : TopViewGeometry, optional
    members : sequence of str, optional
        Members whose displacement series get styled (default: the layout's monitored members).
    """
    rr = _rr()
    layout = layout or default_layout()
    vid = vehicle_id
    for source, (name, colour, width) in _ANGLE_STYLE.items():
        _style(rec, ent.angle_path(vid, source), name, colour, width)
    _style(rec, ent.angle_rate_path(vid), "fused rate", _ANGLE_STYLE["fused"][1], 1.5)
    for (side, q), (name, colour, width) in _DAMPER_STYLE.items():
        _style(rec, ent.damper_path(vid, side, q), name, colour, width)
    ids, _ = tv.member_points_m(layout)
    for m in ids if members is None else members:
        for q, (name, colour, width) in _DISPLACEMENT_STYLE.items():
            _style(rec, ent.displacement_path(vid, m, q), f"{m} {name}", colour, width)
        rec.log(
            ent.displacement_path(vid, m, "limits"),
            rr.SeriesLines(
                names=[st[0] for st in _LIMIT_STYLE.values()],
                colors=[st[1] for st in _LIMIT_STYLE.values()],
                widths=[st[2] for st in _LIMIT_STYLE.values()],
            ),
            static=True,
        )
    comps = state_components(layout)
    rec.log(
        ent.health_states_path(vid),
        rr.SeriesLines(
            names=list(comps),
            colors=[_COMPONENT_PALETTE[i % len(_COMPONENT_PALETTE)] for i in range(len(comps))],
            widths=[1.5] * len(comps),
        ),
        static=True,
    )
    rear = [tv.to_screen(s) for s in tv.rear_unit_strips_m(geometry)]
    rec.log(
        ent.top_view_path(vid, "rear_unit"),
        rr.LineStrips2D(
            rear,
            colors=[_REAR_UNIT_COLOUR] * len(rear),
            radii=0.04,
            labels=["rear unit"] + [""] * (len(rear) - 1),
        ),
        static=True,
    )
    rec.log(
        ent.top_view_path(vid, "joint"),
        rr.LineStrips2D(
            [tv.to_screen(tv.turntable_ring_m(geometry))], colors=[(110, 110, 110)], radii=0.02
        ),
        static=True,
    )


def log_update(
    rec,
    update: MonitorUpdate,
    health: HealthReport | None = None,
    layout: Layout | None = None,
    geometry: tv.TopViewGeometry | None = None,
) -> int:
    """Log one monitor update with ``send_columns`` (one call per entity path).

    Parameters
    ----------
    rec : rerun.RecordingStream
        The vehicle's recording.
    update : MonitorUpdate
    health : HealthReport, optional
        ``VehicleMonitor.health()`` after the update: limits, state levels, the health table and
        the top view's colours. Without it those parts are not logged for this update.
    layout : Layout, optional
    geometry : TopViewGeometry, optional

    Returns
    -------
    int
        Number of scalar samples sent.
    """
    rr = _rr()
    layout = layout or default_layout()
    vid = update.vehicle_id
    n = 0
    for path, (t_ns, values) in update_columns(update, health, layout).items():
        if t_ns.size == 0:
            continue
        if values.ndim == 2:  # k values per row
            scalars = rr.Scalars.columns(scalars=values.ravel()).partition(
                [values.shape[1]] * values.shape[0]
            )
        else:
            scalars = rr.Scalars.columns(scalars=values)
        rec.send_columns(path, indexes=[_time(rr, t_ns)], columns=scalars)
        n += int(values.size)
    t_ns, texts, levels = journal_rows(update.journal or ())
    if texts:
        rec.send_columns(
            ent.alarms_path(vid),
            indexes=[_time(rr, t_ns)],
            columns=rr.TextLog.columns(text=texts, level=levels),
        )
    if health is None:
        return n
    fused = update.fused
    t_h = seconds_to_ns([_health_time_s(update, health)])
    rec.send_columns(
        ent.health_summary_path(vid),
        indexes=[_time(rr, t_h)],
        columns=rr.TextDocument.columns(
            text=[health_markdown(health, fused)], media_type=["text/markdown"]
        ),
    )
    gamma = math.nan if fused is None else fused.angle_rad
    t_g = math.nan if fused is None else fused.t_s
    t_top = seconds_to_ns([t_g if math.isfinite(t_g) else _health_time_s(update, health)])
    frame = top_view_frame(gamma, health, layout, geometry)
    fu = frame["front_unit"]
    k = len(fu["strips"])
    rec.send_columns(
        ent.top_view_path(vid, "front_unit"),
        indexes=[_time(rr, t_top)],
        columns=rr.LineStrips2D.columns(
            strips=fu["strips"],
            colors=[_FRONT_UNIT_COLOUR] * k,
            labels=[fu["label"]] + [""] * (k - 1),
            radii=[0.04] * k,
        ).partition([k]),
    )
    d = frame["dampers"]
    rec.send_columns(
        ent.top_view_path(vid, "dampers"),
        indexes=[_time(rr, t_top)],
        columns=rr.LineStrips2D.columns(
            strips=list(d["segments"]),
            colors=d["colours"],
            radii=[0.06] * 2,
            labels=["damper L", "damper R"],
        ).partition([2]),
    )
    m = frame["members"]
    n_m = len(m["ids"])
    if n_m:
        t_idx = [_time(rr, t_top)]
        rec.send_columns(
            ent.top_view_path(vid, "members"),
            indexes=t_idx,
            columns=rr.Points2D.columns(
                positions=m["points"], colors=m["colours"], radii=[0.11] * n_m
            ).partition([n_m]),
        )
        lg = frame["legend"]
        rec.send_columns(
            ent.top_view_path(vid, "legend"),
            indexes=t_idx,
            columns=rr.Points2D.columns(
                positions=lg["points"],
                colors=lg["colours"],
                radii=[0.07] * n_m,
                labels=lg["labels"],
            ).partition([n_m]),
        )
        rec.send_columns(
            ent.top_view_path(vid, "leaders"),
            indexes=t_idx,
            columns=rr.LineStrips2D.columns(
                strips=lg["leaders"], colors=lg["colours"], radii=[0.012] * n_m
            ).partition([n_m]),
        )
    return n


# ------------------------------------------------------------------------------------------
# Sinks
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class RrdDirectory:
    """Save each vehicle's recording as ``<path>/<vehicle id>.rrd`` (FileSink, with footer).

    Parameters
    ----------
    path : str or Path
        Directory (created if missing).
    """

    path: str | Path


@dataclass(frozen=True, slots=True)
class GrpcViewer:
    """Stream to a running viewer or gRPC proxy.

    Parameters
    ----------
    url : str
        ``rerun+http://<host>:<port>/proxy``; the default is the viewer's default address on
        loopback.
    """

    url: str = "rerun+http://127.0.0.1:9876/proxy"

    def __post_init__(self) -> None:
        if not (isinstance(self.url, str) and re.match(r"^rerun(\+https?)?://", self.url)):
            raise ConfigError(
                f"gRPC url must start with rerun+http:// (or rerun://, "
                f"rerun+https://), was {self.url!r}"
            )


@dataclass(frozen=True, slots=True)
class ServeWebViewer:
    """Serve a web viewer and a gRPC proxy on 127.0.0.1 (the ``rerun`` binary, started here).

    Parameters
    ----------
    grpc_port : int
        Port of the gRPC proxy the recordings stream to (1..65535).
    web_port : int
        Port of the web viewer's HTTP server (1..65535).
    server_memory_limit : str
        Buffer of the proxy for late-joining viewers, e.g. ``"512MiB"``; the oldest data go
        first when it is full.
    """

    grpc_port: int = 9876
    web_port: int = 9090
    server_memory_limit: str = "512MiB"

    def __post_init__(self) -> None:
        for name in ("grpc_port", "web_port"):
            p = getattr(self, name)
            if not (isinstance(p, int) and 0 < p < 65536):
                raise ConfigError(f"ServeWebViewer.{name} must be a port in 1..65535, was {p!r}")
        if self.grpc_port == self.web_port:
            raise ConfigError(f"grpc_port and web_port must differ, both were {self.grpc_port}")

    @property
    def grpc_url(self) -> str:
        """Address the recordings stream to."""
        return f"rerun+http://127.0.0.1:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        """Page to open in a browser: the web viewer, connected to the proxy."""
        return f"http://127.0.0.1:{self.web_port}/?url={urllib.parse.quote(self.grpc_url, safe='')}"


SinkSpec = RrdDirectory | GrpcViewer | ServeWebViewer


def rerun_binary() -> Path:
    """Path of the real ``rerun`` executable inside the ``rerun_cli`` package (notes 1.1)."""
    import rerun_cli

    return Path(rerun_cli.__file__).parent / "rerun"


def _safe_file_stem(vehicle_id: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", vehicle_id) or "_"


class RerunLive:
    """Bridge from monitor updates to Rerun, never blocking and never raising into the caller.

    Parameters
    ----------
    sink : sink spec or sequence of sink specs
        :class:`RrdDirectory`, :class:`GrpcViewer`, :class:`ServeWebViewer`, or several of them
        (every vehicle recording is teed to all of them).
    maxsize : int
        Capacity of the update queue (>= 1). When it is full, :meth:`submit` drops the update.
    window_s : float
        Rolling window of the blueprint's angle and pressure plots, s.
    layout : Layout, optional
        Member positions and damper geometry (default layout).
    geometry : TopViewGeometry, optional
        Dimensions of the top-view drawing.
    flush_timeout_s : float
        How long :meth:`close` lets each recording flush, s.

    Notes
    -----
    Everything that can block (connecting a gRPC sink takes up to about 5 s when no viewer
    listens, measured) happens on the worker thread: the first update of a vehicle creates its
    recording (application id and recording id of :mod:`.entities`), sends the blueprint and
    the static styling, then every update goes out through :func:`log_update`.
    """

    def __init__(
        self,
        sink: SinkSpec | Sequence[SinkSpec],
        *,
        maxsize: int = 256,
        window_s: float = 60.0,
        layout: Layout | None = None,
        geometry: tv.TopViewGeometry | None = None,
        flush_timeout_s: float = 5.0,
    ) -> None:
        specs = tuple(sink) if isinstance(sink, list | tuple) else (sink,)
        if not specs:
            raise ConfigError("RerunLive needs at least one sink")
        for s in specs:
            if not isinstance(s, RrdDirectory | GrpcViewer | ServeWebViewer):
                raise ConfigError(
                    f"unknown Rerun sink {s!r}; use RrdDirectory, GrpcViewer or ServeWebViewer"
                )
        if sum(isinstance(s, ServeWebViewer) for s in specs) > 1:
            raise ConfigError("at most one ServeWebViewer per RerunLive")
        if not (isinstance(maxsize, int) and maxsize >= 1):
            raise ConfigError(f"maxsize must be an int >= 1, was {maxsize!r}")
        if not (math.isfinite(flush_timeout_s) and flush_timeout_s > 0):
            raise ConfigError(f"flush_timeout_s must be positive, was {flush_timeout_s!r}")
        from articulation.dashboards.blueprints import live_blueprint

        live_blueprint("probe", window_s=window_s)  # validates window_s here, not in the worker
        self._specs = specs
        self._window_s = float(window_s)
        self._layout = layout or default_layout()
        self._geometry = geometry
        self._flush_timeout_s = float(flush_timeout_s)
        for s in specs:
            if isinstance(s, RrdDirectory):
                Path(s.path).mkdir(parents=True, exist_ok=True)
        self._serve = next((s for s in specs if isinstance(s, ServeWebViewer)), None)
        self._server: subprocess.Popen | None = None
        if self._serve is not None:
            self._server = self._start_server(self._serve)
        self._recordings: dict[str, Any] = {}
        # the shared bounded-queue worker: submit never blocks, drops and errors are counted
        self._worker = QueueWorker(
            self._log, maxsize, name="rerun-live", on_stop=self._finish, counters=("samples",)
        )

    # -- server ------------------------------------------------------------------------------

    @staticmethod
    def _start_server(spec: ServeWebViewer) -> subprocess.Popen:
        env = dict(os.environ)
        env.setdefault("CI", "1")  # the viewer's analytics are off whenever CI is set
        env.setdefault("TELEMETRY_ENABLED", "false")
        cmd = [
            str(rerun_binary()),
            "--serve-web",
            "--bind",
            "127.0.0.1",
            "--port",
            str(spec.grpc_port),
            "--web-viewer-port",
            str(spec.web_port),
            "--server-memory-limit",
            spec.server_memory_limit,
            "--hide-welcome-screen",
        ]
        try:
            return subprocess.Popen(
                cmd,
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                env=env,
                start_new_session=True,
            )
        except OSError as exc:
            raise ConfigError(f"cannot start the Rerun web viewer ({cmd[0]}): {exc}") from exc

    @property
    def viewer_url(self) -> str | None:
        """URL of the served web viewer, or None without a :class:`ServeWebViewer` sink."""
        return None if self._serve is None else self._serve.viewer_url

    def wait_ready(self, timeout_s: float = 10.0) -> bool:
        """Wait until the served web viewer and proxy accept connections on 127.0.0.1.

        Returns False on timeout, if the server exited, or when nothing is served.
        """
        if self._serve is None or self._server is None:
            return False
        deadline = time.monotonic() + timeout_s
        ports = [self._serve.grpc_port, self._serve.web_port]
        while time.monotonic() < deadline:
            if self._server.poll() is not None:
                return False
            try:
                for p in list(ports):
                    with socket.create_connection(("127.0.0.1", p), timeout=0.2):
                        ports.remove(p)
            except OSError:
                time.sleep(0.05)
                continue
            if not ports:
                return True
        return False

    # -- ingest side -------------------------------------------------------------------------

    @property
    def last_error(self) -> str | None:
        """``"Type: message"`` of the last error counted, or None."""
        return self._worker.last_error

    def submit(self, update: MonitorUpdate, health: HealthReport | None = None) -> bool:
        """Queue one update (and the vehicle's health after it) without blocking.

        Parameters
        ----------
        update : MonitorUpdate
        health : HealthReport, optional
            ``VehicleMonitor.health()`` taken right after the update (frozen: the worker reads
            it later as it was).

        Returns
        -------
        bool
            True if queued; False if dropped because the queue was full or the bridge closed.
        """
        return self._worker.submit((update, health))

    def counters(self) -> dict[str, int]:
        """``submitted``, ``logged`` (updates sent), ``dropped``, ``errors``, ``samples``
        (scalar samples sent) and ``queued`` (waiting now)."""
        c = self._worker.counters()
        return {
            "submitted": c["submitted"],
            "logged": c["delivered"],
            "dropped": c["dropped"],
            "errors": c["failed"],
            "samples": c["samples"],
            "queued": c["queued"],
        }

    def stats(self) -> dict[str, int]:
        """The counters under the names of ``articulation.service.bridge.bridge_stats``."""
        c = self._worker.counters()
        return {k: c[k] for k in ("submitted", "delivered", "dropped", "failed", "queued")}

    # -- worker ------------------------------------------------------------------------------

    def _recording(self, vehicle_id: str):
        rec = self._recordings.get(vehicle_id)
        if rec is not None:
            return rec
        rr = _rr()
        from articulation.dashboards.blueprints import live_blueprint

        bp = live_blueprint(vehicle_id, window_s=self._window_s, geometry=self._geometry)
        rec = rr.RecordingStream(
            ent.application_id(vehicle_id), recording_id=ent.recording_id(vehicle_id)
        )
        sinks = []
        for s in self._specs:
            if isinstance(s, RrdDirectory):
                sinks.append(rr.FileSink(str(Path(s.path) / f"{_safe_file_stem(vehicle_id)}.rrd")))
            elif isinstance(s, GrpcViewer):
                sinks.append(rr.GrpcSink(s.url))
            else:
                sinks.append(rr.GrpcSink(s.grpc_url))
        try:
            rec.set_sinks(*sinks, default_blueprint=bp)
            rec.send_blueprint(bp)
            log_static(rec, vehicle_id, self._layout, self._geometry)
        except Exception:
            # never keep a stream without working sinks: it would buffer in memory for good;
            # the vehicle's next update tries again
            with contextlib.suppress(Exception):
                rec.disconnect()
            raise
        self._recordings[vehicle_id] = rec
        return rec

    def _log(self, item: tuple[MonitorUpdate, HealthReport | None]) -> None:
        update, health = item
        rec = self._recording(update.vehicle_id)
        self._worker.count("samples", log_update(rec, update, health, self._layout, self._geometry))

    def _finish(self) -> None:
        """On the worker, once the queue is drained: flush and disconnect every recording."""
        for rec in list(self._recordings.values()):
            try:
                rec.flush(timeout_sec=self._flush_timeout_s)
            except Exception as exc:  # noqa: BLE001 - e.g. a viewer that never answered
                self._worker.fail(exc)
            with contextlib.suppress(Exception):
                rec.disconnect()

    def close(self, timeout_s: float = 15.0) -> None:
        """Stop accepting, log what is queued, flush every recording, stop the worker and the
        served viewer. Waits at most about ``timeout_s`` s; never raises."""
        self._worker.close(timeout_s)
        if self._server is not None:
            self._stop_server(self._server)
            self._server = None

    @staticmethod
    def _stop_server(proc: subprocess.Popen) -> None:
        with contextlib.suppress(OSError):
            proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                proc.kill()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(5.0)

    def __enter__(self) -> RerunLive:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
