"""What a monitor update becomes in the Rerun live view: columns, frames and chunks.

The pure layers of :mod:`articulation.dashboards.live`, first without Rerun and then with an
explicit ``rr.RecordingStream``:

* :func:`update_columns`, :func:`journal_rows`, :func:`health_markdown`,
  :func:`top_view_frame` turn an update and a health report into arrays keyed by entity path
  (numpy only, so they are tested without Rerun);
* :class:`LiveParts` holds them for one vehicle, merges several updates and sends everything
  with one ``send_columns`` per entity (thinning, the viewer's rate cap, the top view's member
  rows sent only on a change);
* :func:`log_static` and :func:`log_update` send to a recording.

:class:`~articulation.dashboards.live.RerunLive` (the queue, the worker, the sinks) builds on
these.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from articulation.dashboards import entities as ent
from articulation.dashboards import top_view as tv
from articulation.layout import (
    ANGLE_FUSED_SERIES,
    ANGLE_FUSED_SIGMA_SERIES,
    Layout,
    default_layout,
    wear_indicator,
    wear_indicator_member,
)
from articulation.units import DEG_PER_RAD

if TYPE_CHECKING:  # the live module stays cheap to import for the service
    from articulation.signal.reports import FusedAngleReading, HealthReport, MonitorUpdate

__all__ = [
    "LiveParts",
    "health_markdown",
    "journal_rows",
    "log_static",
    "log_update",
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
    """The latest health of every component as a markdown table: each component's first
    indicator (a member's wear indicator) with its value and limits, lengths in mm.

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
        "| component | state | event state | indicator | value | warning | action | stop |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for comp_id, comp in health.components.items():
        # a member's first indicator is its wear failure mode's (the transmissibility, 1;
        # docs/health-and-alarms.md section 6): values in its unit, a length in mm
        ind = next(iter(comp.indicators), None)
        value, lim = (None, None) if ind is None else (ind.value, ind.limits)
        levels = (None, None, None) if lim is None else (lim.warning, lim.action, lim.stop)
        scale, unit = (mm, "mm") if ind is not None and ind.unit == "m" else (1.0, "")
        if ind is not None and ind.unit not in ("m", "1"):
            unit = ind.unit
        warning, action, stop = (_fmt(x, scale, ".4g") for x in levels)
        name = "" if ind is None else f"`{ind.name}` {unit}".rstrip()
        lines.append(
            f"| {comp_id} | {comp.state.label} | {_fmt(comp.event_state)} | {name} | "
            f"{_fmt(value, scale, '.4g')} | {warning} | {action} | {stop} |"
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


class LiveParts:
    """What one or more monitor updates send to Rerun, held as arrays until sent in one piece.

    Every entity gets one ``send_columns`` call per :meth:`send`, however many updates were
    merged into the parts: the viewer ingests (and a saved recording holds) one chunk per
    entity and send instead of one per entity and batch (issue 14, item 5: a 60 s replay saved
    2,340 chunks before, then 211, 136 of them the blueprint's, which was sent twice; 136 now
    for 60 s of 2 buses streamed at real time, 69 of them the blueprint's).

    Attributes
    ----------
    scalars : dict of str to (list of ndarray, list of ndarray)
        Entity path -> time parts (int64 ns) and value parts ((n,) or (n, k)).
    alarms : (list of int, list of str, list of str)
        Alarm-journal rows: times (ns), texts, levels.
    frames : list of (int, int, HealthReport, FusedAngleReading or None, float)
        Per update with a health: the health time (ns), the top view's time (ns, the fused
        reading's), the health, the fused reading and the articulation angle of the top view
        (rad, NaN: aligned).
    """

    __slots__ = ("alarms", "frames", "scalars", "vehicle_id")

    def __init__(self, vehicle_id: str) -> None:
        self.vehicle_id = vehicle_id
        self.scalars: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
        self.alarms: tuple[list[int], list[str], list[str]] = ([], [], [])
        self.frames: list[tuple[int, int, Any, Any, float]] = []

    @classmethod
    def of_update(
        cls, update: MonitorUpdate, health: HealthReport | None = None, layout: Layout | None = None
    ) -> LiveParts:
        """The parts of one update (and the health after it)."""
        parts = cls(update.vehicle_id)
        for path, (t_ns, values) in update_columns(update, health, layout).items():
            if t_ns.size:
                parts.scalars[path] = ([t_ns], [values])
        t_ns, texts, levels = journal_rows(update.journal or ())
        parts.alarms = (t_ns.tolist(), texts, levels)
        if health is not None:
            fused = update.fused
            t_h = int(seconds_to_ns([_health_time_s(update, health)])[0])
            gamma = math.nan if fused is None else fused.angle_rad
            t_g = math.nan if fused is None else fused.t_s
            t_top = int(seconds_to_ns([t_g if math.isfinite(t_g) else t_h / _NS_PER_S])[0])
            parts.frames.append((t_h, t_top, health, fused, gamma))
        return parts

    def merge(self, other: LiveParts) -> None:
        """Append ``other`` (a later update of the same vehicle)."""
        for path, (ts, vs) in other.scalars.items():
            mine = self.scalars.setdefault(path, ([], []))
            mine[0].extend(ts)
            mine[1].extend(vs)
        self.alarms[0].extend(other.alarms[0])
        self.alarms[1].extend(other.alarms[1])
        self.alarms[2].extend(other.alarms[2])
        self.frames.extend(other.frames)

    def split(self, keep_back) -> LiveParts:
        """Move the scalar series whose path satisfies ``keep_back(path)`` into new parts
        (returned; no alarms, no frames)."""
        out = LiveParts(self.vehicle_id)
        for path in [p for p in self.scalars if keep_back(p)]:
            out.scalars[path] = self.scalars.pop(path)
        return out

    def n_samples(self) -> int:
        """Scalar samples held."""
        return sum(int(v.size) for _, vs in self.scalars.values() for v in vs)

    def __bool__(self) -> bool:
        return bool(self.scalars or self.alarms[0] or self.frames)

    def decimate(self, factor: int) -> int:
        """Thin every one-value series to its min-max envelope over bins of ``factor``
        samples (the sample of the least and of the greatest value of each bin, at their own
        times, so peaks survive); rows of several values (limits, states) are kept.

        Returns the number of samples left out.
        """
        if factor < 2:
            return 0
        left_out = 0
        for path, (_ts, vs) in list(self.scalars.items()):
            if any(v.ndim != 1 for v in vs):
                continue
            left_out += self._envelope(path, factor)
        return left_out

    def cap_rate(self, max_rate_hz: float) -> int:
        """Thin each one-value series sampled faster than ``max_rate_hz`` (samples per second
        of its own time span) to its min-max envelope (:meth:`decimate`) of about that many
        samples per second; slower series and rows of several values are kept.

        Returns the number of samples left out.
        """
        left_out = 0
        for path, (ts, vs) in list(self.scalars.items()):
            if any(v.ndim != 1 for v in vs):
                continue
            n = sum(int(t.size) for t in ts)
            if n < 4:
                continue
            span_s = (int(ts[-1][-1]) - int(ts[0][0])) / _NS_PER_S
            if span_s <= 0 or n / span_s <= max_rate_hz:
                continue
            # two samples (min, max) per bin of ``factor``: about max_rate_hz per second
            factor = math.ceil(2.0 * n / (span_s * max_rate_hz))
            if factor >= 2:
                left_out += self._envelope(path, factor)
        return left_out

    def _envelope(self, path: str, factor: int) -> int:
        ts, vs = self.scalars[path]
        t, v = np.concatenate(ts), np.concatenate(vs)
        n_bins = -(-t.size // factor)
        if t.size <= 2 * n_bins:
            return 0
        pad = n_bins * factor - t.size
        vv = np.concatenate([v, np.full(pad, np.nan)]).reshape(n_bins, factor)
        base = np.arange(n_bins) * factor
        lo = base + np.nanargmin(vv, axis=1)
        hi = base + np.nanargmax(vv, axis=1)
        keep = np.unique(np.concatenate([lo, hi]))
        self.scalars[path] = ([t[keep]], [v[keep]])
        return int(t.size - keep.size)

    def send(
        self,
        rec,
        layout: Layout | None = None,
        geometry: tv.TopViewGeometry | None = None,
        live_note: str | None = None,
        members_memo: dict | None = None,
        refresh_s: float = 5.0,
    ) -> int:
        """Send everything held with one ``send_columns`` call per entity; returns the number
        of scalar samples sent. ``live_note`` (e.g. the live view's lag) goes under the
        health table's first line.

        ``members_memo`` (a dict kept by the caller per recording stream) makes the top view's
        member points, legend and leader lines (fixed geometry: only their colours and labels
        change, with the members' states) go out only in the rows where the states changed,
        plus the latest row again when the last one sent is ``refresh_s`` or more seconds of
        wall time old (for a viewer whose gRPC proxy dropped the oldest data): three chunks
        fewer per send for the viewer to ingest. Without it every row is sent."""
        rr = _rr()
        layout = layout or default_layout()
        vid = self.vehicle_id
        n = 0
        for path, (ts, vs) in self.scalars.items():
            t_ns, values = np.concatenate(ts), np.concatenate(vs)
            if values.ndim == 2:  # k values per row
                scalars = rr.Scalars.columns(scalars=values.ravel()).partition(
                    [values.shape[1]] * values.shape[0]
                )
            else:
                scalars = rr.Scalars.columns(scalars=values)
            rec.send_columns(path, indexes=[_time(rr, t_ns)], columns=scalars)
            n += int(values.size)
        t_a, texts, levels = self.alarms
        if texts:
            rec.send_columns(
                ent.alarms_path(vid),
                indexes=[_time(rr, np.asarray(t_a, dtype=np.int64))],
                columns=rr.TextLog.columns(text=texts, level=levels),
            )
        if self.frames:
            self._send_frames(rec, rr, layout, geometry, live_note, members_memo, refresh_s)
        return n

    def _send_frames(self, rec, rr, layout, geometry, live_note, memo, refresh_s) -> None:
        vid = self.vehicle_id
        t_h = np.array([f[0] for f in self.frames], dtype=np.int64)
        t_top = [_time(rr, np.array([f[1] for f in self.frames], dtype=np.int64))]
        docs = [health_markdown(h, fused) for _, _, h, fused, _ in self.frames]
        if live_note:
            docs[-1] = _with_note(docs[-1], live_note)
        rec.send_columns(
            ent.health_summary_path(vid),
            indexes=[_time(rr, t_h)],
            columns=rr.TextDocument.columns(text=docs, media_type=["text/markdown"] * len(docs)),
        )
        frames = [top_view_frame(g, h, layout, geometry) for _, _, h, _, g in self.frames]
        rows = len(frames)
        fu = [f["front_unit"] for f in frames]
        k = len(fu[0]["strips"])
        rec.send_columns(
            ent.top_view_path(vid, "front_unit"),
            indexes=t_top,
            columns=rr.LineStrips2D.columns(
                strips=[s for f in fu for s in f["strips"]],
                colors=[_FRONT_UNIT_COLOUR] * (k * rows),
                labels=[lab for f in fu for lab in [f["label"]] + [""] * (k - 1)],
                radii=[0.04] * (k * rows),
            ).partition([k] * rows),
        )
        rec.send_columns(
            ent.top_view_path(vid, "dampers"),
            indexes=t_top,
            columns=rr.LineStrips2D.columns(
                strips=[s for f in frames for s in f["dampers"]["segments"]],
                colors=np.concatenate([f["dampers"]["colours"] for f in frames]),
                radii=[0.06] * (2 * rows),
                labels=["damper L", "damper R"] * rows,
            ).partition([2] * rows),
        )
        n_m = len(frames[0]["members"]["ids"])
        if not n_m:
            return
        t_rows = np.array([f[1] for f in self.frames], dtype=np.int64)
        if memo is not None:  # only the rows whose member states changed (or a refresh)
            keep, last = [], memo.get("states")
            for i, f in enumerate(frames):
                states = tuple(f["members"]["states"])
                if states != last:
                    keep.append(i)
                    last = states
            now = time.monotonic()
            if not keep and now - memo.get("sent_at", -math.inf) >= refresh_s:
                keep = [len(frames) - 1]
            if not keep:
                return
            memo["states"], memo["sent_at"] = last, now
            frames = [frames[i] for i in keep]
            t_rows = t_rows[keep]
            rows = len(frames)
            t_top = [_time(rr, t_rows)]
        colours = np.concatenate([f["members"]["colours"] for f in frames])
        rec.send_columns(
            ent.top_view_path(vid, "members"),
            indexes=t_top,
            columns=rr.Points2D.columns(
                positions=np.concatenate([f["members"]["points"] for f in frames]),
                colors=colours,
                radii=[0.11] * (n_m * rows),
            ).partition([n_m] * rows),
        )
        rec.send_columns(
            ent.top_view_path(vid, "legend"),
            indexes=t_top,
            columns=rr.Points2D.columns(
                positions=np.concatenate([f["legend"]["points"] for f in frames]),
                colors=colours,
                radii=[0.07] * (n_m * rows),
                labels=[lab for f in frames for lab in f["legend"]["labels"]],
            ).partition([n_m] * rows),
        )
        rec.send_columns(
            ent.top_view_path(vid, "leaders"),
            indexes=t_top,
            columns=rr.LineStrips2D.columns(
                strips=[s for f in frames for s in f["legend"]["leaders"]],
                colors=colours,
                radii=[0.012] * (n_m * rows),
            ).partition([n_m] * rows),
        )


def _with_note(markdown: str, note: str) -> str:
    head, _, rest = markdown.partition("\n")
    return f"{head}\n\n*{note}*\n{rest}"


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

    :class:`RerunLive` merges several updates' :class:`LiveParts` and sends them at once.
    """
    return LiveParts.of_update(update, health, layout).send(rec, layout, geometry)
