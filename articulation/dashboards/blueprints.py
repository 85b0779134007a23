"""Blueprint builders for the Rerun viewer: plain functions returning ``rrb.Blueprint``.

The live view of one vehicle (issue 5, "Rerun live view") shows

* the articulation angle: primary sensor, redundant path, fused estimate with its +-1 sigma band
  (paper section 4; fusion of ``articulation.signal.fusion``), and in a second tab the fused
  articulation rate (paper eq 6);
* both dampers' chamber pressure difference against the commanded level, i.e. the valve set
  point of the damping algorithm (paper section 2.4);
* each monitored member's displacement estimate x = a/omega^2 (paper eq 29) against its warning,
  action and stop limits (``articulation.signal.health``);
* the health state of every component (latest table, and the state levels over time);
* the alarm journal (ISA-18.2 lifecycle of ``articulation.signal.alarms``);
* a top-down drawing of the two units at the current articulation angle, members and dampers
  coloured by health (:mod:`articulation.dashboards.top_view`), whole bus and joint close-up.

Every path comes from :mod:`articulation.dashboards.entities`. Styling (series names, colours,
widths) is not here: it is logged once per recording as static data next to the series, so a
recording opened without this blueprint still reads well.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import rerun as rr
import rerun.blueprint as rrb

from articulation.dashboards import entities as ent
from articulation.dashboards.top_view import STATE_LEVELS, TopViewGeometry
from articulation.errors import ParameterError
from articulation.layout import MONITORED_KINDS, default_layout

__all__ = ["default_members", "live_blueprint", "save_blueprint"]


#: Short plot titles (a grid cell's title bar has room for about 15 characters).
_SHORT = {
    "metalastik_left": "metalastik L",
    "metalastik_right": "metalastik R",
    "bumper_left": "bumper L",
    "bumper_right": "bumper R",
    "mount_left": "mount L",
    "mount_right": "mount R",
}


def default_members() -> tuple[str, ...]:
    """Monitored members of the default layout, in catalogue order."""
    return tuple(c.id for c in default_layout().components if c.kind in MONITORED_KINDS)


def _rolling(window_s: float) -> rrb.VisibleTimeRange:
    """Visible range: the last ``window_s`` seconds before the time cursor."""
    return rrb.VisibleTimeRange(
        ent.TIMELINE,
        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-window_s),
        end=rrb.TimeRangeBoundary.cursor_relative(),
    )


def live_blueprint(
    vehicle_id: str,
    *,
    members: Sequence[str] | None = None,
    window_s: float = 60.0,
    geometry: TopViewGeometry | None = None,
    collapse_panels: bool = True,
    alarm_levels: Sequence[str] = ("CRITICAL", "ERROR", "WARN", "INFO"),
) -> rrb.Blueprint:
    """The live dashboard of one vehicle.

    Parameters
    ----------
    vehicle_id : str
        Vehicle whose recording the blueprint shows (its paths carry the id).
    members : sequence of str, optional
        Members that get a displacement plot, in order (default: :func:`default_members`).
    window_s : float
        Length of the rolling window of the angle and pressure plots, s (> 0). The
        displacement and health plots show the whole recording (they move slowly).
    geometry : TopViewGeometry, optional
        Sets the visible bounds of the top view.
    collapse_panels : bool
        Start with the blueprint, selection and time panels collapsed (a wall display).
    alarm_levels : sequence of str
        Text-log levels the alarm log shows at first. The default hides ``DEBUG``, the level of
        shelving, suppression and service changes (:func:`articulation.dashboards.live.
        journal_rows`); the viewer's filter brings them back.

    Returns
    -------
    rerun.blueprint.Blueprint
    """
    if not (isinstance(window_s, int | float) and math.isfinite(window_s) and window_s > 0):
        raise ParameterError(f"window_s must be a positive number of seconds, was {window_s!r}")
    members = tuple(default_members() if members is None else members)
    if not members:
        raise ParameterError("members must name at least one member")
    g = geometry or TopViewGeometry()
    vid = vehicle_id
    rolling = _rolling(float(window_s))

    angle = rrb.Tabs(
        rrb.TimeSeriesView(
            origin=ent.angle_root(vid),
            name="Articulation angle [deg]",
            time_ranges=rolling,
            plot_legend=rrb.PlotLegend(corner="LeftTop"),
        ),
        rrb.TimeSeriesView(
            origin=ent.angle_rate_path(vid), name="Articulation rate [deg/s]", time_ranges=rolling
        ),
        active_tab=0,
    )
    damper = rrb.TimeSeriesView(
        origin=ent.damper_root(vid),
        name="Damper pressure difference vs set point [bar]",
        time_ranges=rolling,
        plot_legend=rrb.PlotLegend(corner="LeftTop"),
    )
    states = rrb.TimeSeriesView(
        origin=ent.health_states_path(vid),
        name="Health state 0 unknown..4 stop",
        axis_y=rrb.ScalarAxis(range=(-0.2, max(STATE_LEVELS.values()) + 0.2), zoom_lock=True),
        plot_legend=rrb.PlotLegend(corner="LeftTop"),
    )
    displacement = rrb.Grid(
        *(
            rrb.TimeSeriesView(
                origin=ent.displacement_member_root(vid, m),
                name=f"{_SHORT.get(m, m)} [mm]",
                plot_legend=rrb.PlotLegend(visible=False),
            )
            for m in members
        ),
        states,
        grid_columns=4,
        name="Member displacement vs limits [mm]",
    )

    top = ent.top_view_root(vid)
    no_labels = rr.LineStrips2D.from_fields(show_labels=False)
    reach = g.front_end_m + 0.6
    whole = rrb.Spatial2DView(
        origin=top,
        name="Top view (health colours)",
        contents=[
            "+ $origin/**",
            f"- {ent.top_view_path(vid, 'legend')}",
            f"- {ent.top_view_path(vid, 'leaders')}",
        ],
        overrides={ent.top_view_path(vid, "dampers"): no_labels},
        visual_bounds=rrb.VisualBounds2D(
            x_range=(-g.rear_end_m - 0.6, reach), y_range=(-0.3 * reach, 0.3 * reach)
        ),
    )
    close_up = rrb.Spatial2DView(
        origin=top,
        name="Joint close-up",
        overrides={
            ent.top_view_path(vid, "front_unit"): no_labels,
            ent.top_view_path(vid, "rear_unit"): no_labels,
        },
        visual_bounds=rrb.VisualBounds2D(x_range=(-1.4, 2.6), y_range=(-1.6, 1.6)),
    )
    health = rrb.TextDocumentView(origin=ent.health_summary_path(vid), name="Health")
    alarms = rrb.TextLogView(
        origin=ent.alarms_path(vid),
        name="Alarm log",
        columns=rrb.archetypes.TextLogColumns(
            text_log_columns=[
                rrb.components.TextLogColumn("LogLevel"),
                rrb.components.TextLogColumn("Body"),
            ]
        ),
        rows=rrb.archetypes.TextLogRows(filter_by_log_level=list(alarm_levels)),
    )

    layout = rrb.Vertical(
        rrb.Horizontal(
            rrb.Vertical(angle, damper, row_shares=[3, 2]),
            rrb.Vertical(
                rrb.Horizontal(whole, close_up, column_shares=[3, 2]),
                health,
                alarms,
                row_shares=[5, 5, 3],
            ),
            column_shares=[1, 1],
        ),
        displacement,
        row_shares=[3, 2],
    )
    state: Literal["collapsed", "expanded"] = "collapsed" if collapse_panels else "expanded"
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state=state),
        rrb.SelectionPanel(state=state),
        rrb.TimePanel(state=state),
    )


def save_blueprint(path: str | Path, vehicle_id: str = "bus-1", **kwargs) -> Path:
    """Write the live blueprint of one vehicle as a ``.rbl`` file.

    Parameters
    ----------
    path : str or Path
        Target file; must end in ``.rbl`` (the suffix Rerun recommends for blueprint files).
    vehicle_id : str
        Vehicle the blueprint is for; also fixes its application id
        (:func:`articulation.dashboards.entities.application_id`), so the viewer applies it to
        that vehicle's recordings.
    **kwargs
        Passed to :func:`live_blueprint`.

    Returns
    -------
    Path
        The written file.
    """
    p = Path(path)
    if p.suffix != ".rbl":
        raise ParameterError(f"a blueprint file must end in .rbl, got {str(p)!r}")
    p.parent.mkdir(parents=True, exist_ok=True)
    live_blueprint(vehicle_id, **kwargs).save(ent.application_id(vehicle_id), p)
    return p
