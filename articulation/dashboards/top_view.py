"""Top-down drawing of the two units at the articulation angle, coloured by component health.

Pure geometry (numpy only, no Rerun): :mod:`articulation.dashboards.live` logs what these
functions return. The drawing frame is the **rear unit's frame F2 moved to the pivot**: x forward,
y left, origin at the joint (vehicle-model spec 2.1). The rear unit is fixed in it; the front unit
is turned by the articulation angle about the pivot, because a front-unit vector has the rear-frame
components ``v_F2 = R(gamma) v_F1`` (spec 2.1, gamma = psi1 - psi2 > 0 in a left turn).

Where things are:

* axles, from the load-independent distances of spec 3.1 (front unit: axle 2 is 1.591 m and
  axle 1 is 1.591 + 5.130 m ahead of the pivot; rear unit: axle 3 is 4.914 m behind it);
* damper mounts, spec 7.1: front ``A_L,P = (0, +-S1/2)`` in F1, rear ``B_L,P = (-S2D, +-S2/2)``
  in F2 (paper eqs P1-P5, Table 1);
* the joint members at their :mod:`articulation.layout` points (all on the rear body).

Body outlines (width, overhangs, the gap the bellows spans) are not in the paper; the defaults of
:class:`TopViewGeometry` are typical of an 18 m city bus and only serve the drawing [E].

Rerun's 2-D views put +y downwards (image convention), so :func:`to_screen` flips y: in the view
the bus drives to the right and its left side is up, as seen from above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from articulation.errors import DimensionError, ParameterError
from articulation.layout import MONITORED_KINDS, Layout
from articulation.plant import DAMPER_MOUNTS, DamperMounts

__all__ = [
    "STATE_COLOURS",
    "STATE_LEVELS",
    "TopViewGeometry",
    "damper_segments_m",
    "front_unit_strips_m",
    "legend_positions_m",
    "member_points_m",
    "rear_unit_strips_m",
    "rotation",
    "state_colour",
    "state_level",
    "to_screen",
    "turntable_ring_m",
]

#: Health state label -> level (the order of ``articulation.signal.health.HealthState``).
STATE_LEVELS = {"unknown": 0, "ok": 1, "warning": 2, "action": 3, "stop": 4}
#: Health state label -> RGB colour of the drawing and the state plot.
STATE_COLOURS = {
    "unknown": (150, 150, 150),
    "ok": (40, 180, 70),
    "warning": (240, 200, 0),
    "action": (255, 120, 0),
    "stop": (220, 30, 30),
}


def state_level(state: str | None) -> int:
    """Level 0..4 of a health state label; anything unrecognised (or None) is 0, unknown."""
    return STATE_LEVELS.get(state or "unknown", 0)


def state_colour(state: str | None) -> tuple[int, int, int]:
    """RGB colour of a health state label; unrecognised labels get the ``unknown`` grey."""
    return STATE_COLOURS.get(state or "unknown", STATE_COLOURS["unknown"])


@dataclass(frozen=True, slots=True)
class TopViewGeometry:
    """Dimensions of the drawing, m (distances from the pivot along each unit's centre line).

    Parameters
    ----------
    width_m : float
        Body width, m [E: 2.55 m, the usual width of a city bus].
    front_end_m : float
        Pivot -> front face of the front unit, m [E: axle 1 at 6.721 m plus 2.7 m overhang].
    rear_end_m : float
        Pivot -> rear face of the rear unit, m [E: axle 3 at 4.914 m plus 3.2 m overhang].
    gap_m : float
        Pivot -> end face of each body at the joint (half the bellows length), m [E].
    axle_front_m : tuple of float
        Axles 1 and 2 ahead of the pivot in F1, m (spec 3.1: 1.591 + 5.130 and 1.591).
    axle_rear_m : tuple of float
        Axle 3 behind the pivot in F2, m (spec 3.1: c2 + d3 = 4.914).
    track_m : float
        Drawn length of an axle line, m [E].
    turntable_radius_m : float
        Radius of the drawn turntable ring around the pivot, m [E].
    """

    width_m: float = 2.55
    front_end_m: float = 9.42
    rear_end_m: float = 8.11
    gap_m: float = 0.35
    axle_front_m: tuple[float, ...] = (6.721, 1.591)
    axle_rear_m: tuple[float, ...] = (4.914,)
    track_m: float = 2.3
    turntable_radius_m: float = 0.8

    def __post_init__(self) -> None:
        for name in (
            "width_m",
            "front_end_m",
            "rear_end_m",
            "gap_m",
            "track_m",
            "turntable_radius_m",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(
                    f"TopViewGeometry.{name} must be positive and finite, was {value}"
                )
        if self.gap_m >= min(self.front_end_m, self.rear_end_m):
            raise ParameterError(
                f"TopViewGeometry.gap_m ({self.gap_m} m) must be shorter than both bodies"
            )
        for name, ends in (("axle_front_m", self.front_end_m), ("axle_rear_m", self.rear_end_m)):
            for x in getattr(self, name):
                if not (math.isfinite(x) and 0.0 < x < ends):
                    raise ParameterError(
                        f"TopViewGeometry.{name} entries must lie inside the "
                        f"body (0, {ends}) m, got {x}"
                    )


def rotation(gamma_rad: npt.ArrayLike) -> np.ndarray:
    """R(gamma) of spec 2.1, front-unit components -> rear-unit components.

    Parameters
    ----------
    gamma_rad : float or array_like, shape (n,)
        Articulation angle, rad.

    Returns
    -------
    ndarray, shape (2, 2) or (n, 2, 2)
    """
    g = np.asarray(gamma_rad, dtype=float)
    c, s = np.cos(g), np.sin(g)
    return np.stack([np.stack([c, -s], axis=-1), np.stack([s, c], axis=-1)], axis=-2)


def _rotate(points_m: np.ndarray, gamma_rad) -> np.ndarray:
    """Points (..., k, 2) in F1 about the pivot -> F2; gamma scalar or (n,) (then (n, k, 2))."""
    r = rotation(gamma_rad)
    return np.einsum("...ij,kj->...ki", r, points_m)


def _rectangle(x0_m: float, x1_m: float, half_width_m: float) -> np.ndarray:
    """Closed outline (5, 2) of the rectangle x0..x1, -w..+w."""
    return np.array(
        [
            [x0_m, -half_width_m],
            [x1_m, -half_width_m],
            [x1_m, half_width_m],
            [x0_m, half_width_m],
            [x0_m, -half_width_m],
        ]
    )


def _axle(x_m: float, track_m: float) -> np.ndarray:
    return np.array([[x_m, -track_m / 2.0], [x_m, track_m / 2.0]])


def front_unit_strips_m(
    gamma_rad: float, geometry: TopViewGeometry | None = None
) -> list[np.ndarray]:
    """Outline and axle lines of the front unit, turned by gamma about the pivot.

    Parameters
    ----------
    gamma_rad : float
        Articulation angle, rad (finite).
    geometry : TopViewGeometry, optional

    Returns
    -------
    list of ndarray
        First the closed outline, shape (5, 2), then one (2, 2) segment per axle; points in the
        pivot-centred rear-unit frame, m.
    """
    g = geometry or TopViewGeometry()
    gamma = float(gamma_rad)
    if not math.isfinite(gamma):
        raise ParameterError(f"gamma_rad must be finite, was {gamma_rad}")
    shapes = [_rectangle(g.gap_m, g.front_end_m, g.width_m / 2.0)]
    shapes += [_axle(x, g.track_m) for x in g.axle_front_m]
    return [_rotate(s, gamma) for s in shapes]


def rear_unit_strips_m(geometry: TopViewGeometry | None = None) -> list[np.ndarray]:
    """Outline (5, 2) and axle segments (2, 2) of the rear unit, which is fixed in the frame, m."""
    g = geometry or TopViewGeometry()
    shapes = [_rectangle(-g.rear_end_m, -g.gap_m, g.width_m / 2.0)]
    shapes += [_axle(-x, g.track_m) for x in g.axle_rear_m]
    return shapes


def turntable_ring_m(geometry: TopViewGeometry | None = None, n_points: int = 49) -> np.ndarray:
    """Closed circle of the turntable around the pivot, shape (n_points, 2), m."""
    g = geometry or TopViewGeometry()
    if n_points < 4:
        raise ParameterError(f"n_points must be >= 4, was {n_points}")
    phi = np.linspace(0.0, 2.0 * np.pi, n_points)
    return g.turntable_radius_m * np.column_stack([np.cos(phi), np.sin(phi)])


def damper_segments_m(gamma_rad: float, mounts: DamperMounts = DAMPER_MOUNTS) -> np.ndarray:
    """The two dampers as segments from the front mount A_i to the rear mount B_i (spec 7.1).

    Parameters
    ----------
    gamma_rad : float
        Articulation angle, rad.
    mounts : articulation.plant.DamperMounts
        S1, S2 and S2D of Table 1 (the same for every load).

    Returns
    -------
    ndarray, shape (2, 2, 2)
        ``[side, end, xy]``: side 0 left (L, +y), 1 right (P, -y); end 0 the front mount
        ``R(gamma) A_i``, end 1 the rear mount ``B_i``; pivot-centred rear-unit frame, m.
        The segment length is the damper length S_i(gamma) of spec [E7.1].
    """
    gamma = float(gamma_rad)
    if not math.isfinite(gamma):
        raise ParameterError(f"gamma_rad must be finite, was {gamma_rad}")
    s1, s2, s2d = (
        mounts.front_mount_spacing_m,
        mounts.rear_mount_spacing_m,
        mounts.rear_mount_offset_m,
    )
    a = np.array([[0.0, s1 / 2.0], [0.0, -s1 / 2.0]])
    b = np.array([[-s2d, s2 / 2.0], [-s2d, -s2 / 2.0]])
    return np.stack([_rotate(a, gamma), b], axis=1)


def member_points_m(layout: Layout) -> tuple[tuple[str, ...], np.ndarray]:
    """Monitored members (bearing, metalastiks, bumpers, mounts) at their layout points.

    Parameters
    ----------
    layout : Layout
        The catalogue; member points are in the rear body frame (origin C2), so the pivot
        ``(c2, 0)`` is subtracted.

    Returns
    -------
    ids : tuple of str
    points_m : ndarray, shape (n_members, 2)
        Pivot-centred rear-unit frame, m.
    """
    ids, pts = [], []
    px, py = layout.geometry.pivot_m("rear")
    for c in layout.components:
        if c.kind not in MONITORED_KINDS or c.point_m is None:
            continue
        if c.body != "rear":
            raise ParameterError(
                f"member {c.id!r} is placed on the {c.body} body; the drawing "
                "expects every member on the rear body"
            )
        ids.append(c.id)
        pts.append((c.point_m[0] - px, c.point_m[1] - py))
    return tuple(ids), np.asarray(pts, dtype=float).reshape(-1, 2)


def legend_positions_m(
    points_m: npt.ArrayLike, x_m: float = 1.5, spacing_m: float = 0.42
) -> np.ndarray:
    """Where the labelled legend entries of the members go, one column beside the joint.

    The members sit within about 1 m of the pivot, too close together for readable labels, so
    each gets a legend entry in a column at ``x = x_m`` with a leader line to it. Rows are in
    the members' order of decreasing y (left side first), centred on y = 0, so that leader lines
    from members sorted that way never cross.

    Parameters
    ----------
    points_m : array_like, shape (n, 2)
        Member points in the drawing frame, m.
    x_m : float
        Abscissa of the legend column, m.
    spacing_m : float
        Distance between legend rows, m (> 0).

    Returns
    -------
    ndarray, shape (n, 2)
        Legend position of each member (same row order as ``points_m``), m.
    """
    p = np.asarray(points_m, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise DimensionError(f"points_m must have shape (n, 2), was {p.shape}")
    if not (math.isfinite(spacing_m) and spacing_m > 0.0):
        raise ParameterError(f"spacing_m must be positive, was {spacing_m}")
    n = p.shape[0]
    rank = np.empty(n, dtype=int)
    rank[np.lexsort((p[:, 0], -p[:, 1]))] = np.arange(n)  # 0 = largest y
    y = (0.5 * (n - 1) - rank) * spacing_m
    return np.column_stack([np.full(n, float(x_m)), y])


def to_screen(points_m: npt.ArrayLike) -> np.ndarray:
    """Drawing frame (x forward, y left) -> Rerun 2-D view coordinates (y down): flip y.

    Parameters
    ----------
    points_m : array_like, shape (..., 2)
        Points, m.

    Returns
    -------
    ndarray, same shape
        A new array; the input is not modified.
    """
    p = np.array(points_m, dtype=float)
    if p.shape[-1:] != (2,):
        raise DimensionError(f"points_m must have a last axis of length 2, shape was {p.shape}")
    p[..., 1] *= -1.0
    return p
