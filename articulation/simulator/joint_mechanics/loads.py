"""The members' loads from the vehicle-model result (pure, vectorised).

The pin force rotated into the rear-unit frame F2 loads the bearing and, shared, the
metalastiks; the damper forces load their rear mounts; the bumpers take their end-stop
contact force (:mod:`.bumpers`). :func:`member_loads` evaluates these expressions in one
compiled pass, ``_loads_kernel``, which reads no module-level constant (numba's on-disk cache
sees only edits of this file).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
from numba import njit

from articulation.errors import DimensionError, ParameterError
from articulation.plant import DAMPER_MOUNTS, DamperMounts
from articulation.simulator.joint_mechanics.bumpers import BumperGeometry, default_bumper_geometry
from articulation.simulator.joint_mechanics.inputs import _series
from articulation.simulator.joint_mechanics.members import (
    MemberParameters,
    default_joint_parameters,
)
from articulation.simulator.joint_mechanics.wear import _severity_series, lost_thickness_m


def rotate_front_to_rear(vector_f1: npt.ArrayLike, gamma_rad: npt.ArrayLike) -> np.ndarray:
    """Components in the rear-unit frame F2 of vectors given in F1: ``R(γ)·v`` (spec 2.1).

    Parameters
    ----------
    vector_f1 : array_like, shape (n_samples, 2)
    gamma_rad : array_like, shape (n_samples,)

    Returns
    -------
    numpy.ndarray, shape (n_samples, 2)
    """
    g = _series("gamma_rad", gamma_rad)
    v = _series("vector_f1", vector_f1, g.size, 2)
    c, s = np.cos(g), np.sin(g)
    return np.column_stack((c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]))


def mount_load_x(
    damper_force_n: npt.ArrayLike,
    gamma_rad: npt.ArrayLike,
    side: int,
    mounts: DamperMounts = DAMPER_MOUNTS,
) -> np.ndarray:
    """Body-x (F2) component of the damper force on its rear-unit mounting, N.

    The damper pushes its rear mount B away from the front mount A when in compression
    (spec 2.2, (P24)): the force on the eye is ``F·(B − A)/|B − A|`` with B = (−S2D, ±S2/2)
    and A = R(γ)·(0, ±S1/2) relative to the pivot in F2 (spec 7.1). The layout monitors the
    mounts along body x, so that component is the member load (the eye's radial play gives the
    same lost motion in every radial direction).

    Parameters
    ----------
    damper_force_n : array_like, shape (n_samples,)
        Damper force, compression positive, N (vehicle-model ``force_L`` or ``force_P``).
    gamma_rad : array_like, shape (n_samples,)
        Articulation angle, rad.
    side : int
        +1 left damper (L), −1 right damper (P).
    mounts : articulation.plant.DamperMounts
        S1, S2, S2D (Table 1); default :data:`articulation.plant.DAMPER_MOUNTS`.

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
    """
    if side not in (1, -1):
        raise ParameterError(f"side must be +1 or -1, was {side}")
    g = _series("gamma_rad", gamma_rad)
    f = _series("damper_force_n", damper_force_n, g.size)
    s1, s2, s2d = (
        mounts.front_mount_spacing_m,
        mounts.rear_mount_spacing_m,
        mounts.rear_mount_offset_m,
    )
    ax, ay = -np.sin(g) * side * s1 / 2, np.cos(g) * side * s1 / 2
    bx, by = -s2d, side * s2 / 2
    return f * (bx - ax) / np.hypot(bx - ax, by - ay)


def member_loads(
    pin_force_n: npt.ArrayLike,
    damper_force_n: npt.ArrayLike,
    gamma_rad: npt.ArrayLike,
    gamma_rate_rad_s: npt.ArrayLike,
    *,
    severity: Mapping | None = None,
    parameters: Mapping[str, MemberParameters] | None = None,
    metalastik_share: float = 0.5,
    bumper_geometry: Mapping[str, BumperGeometry] | None = None,
    mounts: DamperMounts = DAMPER_MOUNTS,
    cos_gamma: npt.ArrayLike | None = None,
    sin_gamma: npt.ArrayLike | None = None,
) -> dict[str, np.ndarray]:
    """Force on side B of every member along its layout axes (rear-unit frame F2), N.

    * **bearing**: the pin force (spec 8.4) rotated into F2: the rear ring is pushed by the rear
      unit with the force it passes to the front unit.
    * **metalastiks**: the turntable's rear frame is carried by the left and right bushings in
      parallel (layout: between the joint's rear frame and the rear unit), in series with the
      bearing; each takes ``metalastik_share`` (default ½) of the same force. The yaw moment
      goes through the dampers and end stops, not through the bushings.
    * **mounts**: :func:`mount_load_x` of ``force_L`` / ``force_P``.
    * **bumpers**: the contact force of :func:`bumper_contact_force` (with the member's lost
      thickness from ``severity``) pushes the block rearward, i.e. along −x of F2.

    The numbers are those of :func:`rotate_front_to_rear`, :func:`mount_load_x` and
    :func:`bumper_contact_force` (the same expressions, evaluated in one compiled pass).

    Parameters
    ----------
    pin_force_n : array_like, shape (n_samples, 2)
        Pin force on the front unit in F1, N (vehicle-model ``pin_force_x``, ``pin_force_y``).
    damper_force_n : array_like, shape (n_samples, 2)
        Damper forces (left L, right P), compression positive, N.
    gamma_rad, gamma_rate_rad_s : array_like, shape (n_samples,)
        Articulation angle, rad, and rate, rad/s.
    severity : mapping, optional
        Member id → severity (scalar or (n_samples,)); only the bumpers' (lost thickness, m)
        is used here.
    parameters : mapping, optional
        Member parameters (for the bumpers' lost thickness); default
        :func:`default_joint_parameters`.
    metalastik_share : float
        Share of the pin force per metalastik, in (0, 1].
    bumper_geometry : mapping, optional
        ``bumper_left`` / ``bumper_right`` → :class:`BumperGeometry`.
    mounts : articulation.plant.DamperMounts
        Damper mounts for :func:`mount_load_x` (default Table 1's).
    cos_gamma, sin_gamma : array_like, shape (n_samples,), optional
        ``numpy.cos(gamma_rad)`` and ``numpy.sin(gamma_rad)`` if the caller has them already
        (dimensionless); computed here otherwise.

    Returns
    -------
    dict of str to numpy.ndarray
        Member id → load, shape (n_samples, n_axes), N; Fortran-ordered (each axis contiguous).
    """
    pin = np.asarray(pin_force_n, dtype=float)
    damper = np.asarray(damper_force_n, dtype=float)
    if pin.ndim != 2 or pin.shape[1] != 2:
        raise DimensionError(f"pin_force_n must have shape (n_samples, 2), was {pin.shape}")
    if damper.ndim != 2 or damper.shape[1] != 2:
        raise DimensionError(f"damper_force_n must have shape (n_samples, 2), was {damper.shape}")
    return _member_loads_from_columns(
        pin[:, 0],
        pin[:, 1],
        damper[:, 0],
        damper[:, 1],
        gamma_rad,
        gamma_rate_rad_s,
        severity,
        parameters,
        metalastik_share,
        bumper_geometry,
        mounts,
        cos_gamma,
        sin_gamma,
    )


def member_loads_from_result(result, **kwargs) -> dict[str, np.ndarray]:
    """:func:`member_loads` from a vehicle-model result (anything indexable by output name).

    Reads ``pin_force_x``, ``pin_force_y``, ``force_L``, ``force_P``, ``gamma`` and
    ``gamma_rate`` (vehicle-model spec section 14.3); keyword arguments pass through.
    """
    return _member_loads_from_columns(
        result["pin_force_x"],
        result["pin_force_y"],
        result["force_L"],
        result["force_P"],
        result["gamma"],
        result["gamma_rate"],
        kwargs.pop("severity", None),
        kwargs.pop("parameters", None),
        kwargs.pop("metalastik_share", 0.5),
        kwargs.pop("bumper_geometry", None),
        kwargs.pop("mounts", DAMPER_MOUNTS),
        kwargs.pop("cos_gamma", None),
        kwargs.pop("sin_gamma", None),
        **kwargs,
    )


_LOAD_INPUTS = (
    "pin_force_n (x)",
    "pin_force_n (y)",
    "damper_force_n (left)",
    "damper_force_n (right)",
    "gamma_rad",
    "gamma_rate_rad_s",
)


def _member_loads_from_columns(
    pin_x,
    pin_y,
    force_l,
    force_p,
    gamma_rad,
    gamma_rate_rad_s,
    severity,
    parameters,
    metalastik_share,
    bumper_geometry,
    mounts,
    cos_gamma,
    sin_gamma,
    **unknown,
):
    if unknown:
        raise ParameterError(f"unknown member_loads arguments {sorted(unknown)}")
    if not 0 < metalastik_share <= 1:
        raise ParameterError(f"metalastik_share must be in (0, 1], was {metalastik_share}")
    params = default_joint_parameters() if parameters is None else parameters
    cols = [
        np.asarray(c, dtype=float)
        for c in (pin_x, pin_y, force_l, force_p, gamma_rad, gamma_rate_rad_s)
    ]
    n = cols[4].shape[0] if cols[4].ndim == 1 else -1
    for name, c in zip(_LOAD_INPUTS, cols, strict=True):
        if c.ndim != 1 or c.shape[0] != n:
            raise DimensionError(
                f"{name} must have shape (n_samples,) with n_samples={n}, was {c.shape}"
            )
    g = cols[4]
    cos_g = np.cos(g) if cos_gamma is None else np.asarray(cos_gamma, dtype=float)
    sin_g = np.sin(g) if sin_gamma is None else np.asarray(sin_gamma, dtype=float)
    if cos_g.shape != (n,) or sin_g.shape != (n,):
        raise DimensionError(f"cos_gamma and sin_gamma must have shape ({n},)")
    severity = {} if severity is None else severity
    bumpers = []
    for member in ("bumper_left", "bumper_right"):
        bg = default_bumper_geometry(member) if bumper_geometry is None else bumper_geometry[member]
        if severity.get(member) is None:
            h = np.zeros(n)
        else:
            h = lost_thickness_m(
                params[member], _severity_series(severity[member], n, member, "lost_thickness")
            )
        if not (np.all(h >= 0) and np.all(h < bg.block_thickness_m)):
            raise ParameterError(
                f"lost_thickness_m must lie in [0, block thickness {bg.block_thickness_m} m)"
            )
        bumpers.append((bg, np.ascontiguousarray(h)))
    out = np.empty((n, 10), order="F")  # one block: each member's axes are a view
    sums = np.zeros(6)
    (bl, hl), (br, hr) = bumpers
    px, py, fl, fp, gc, gdc = (np.ascontiguousarray(c) for c in cols)
    _loads_kernel(
        px,
        py,
        fl,
        fp,
        gc,
        gdc,
        np.ascontiguousarray(cos_g),
        np.ascontiguousarray(sin_g),
        float(metalastik_share),
        mounts.front_mount_spacing_m,
        mounts.rear_mount_spacing_m,
        mounts.rear_mount_offset_m,
        np.array([bl.side, br.side], dtype=np.float64),
        np.array([b.lever_arm_m for b, _ in bumpers]),
        np.array([b.block_thickness_m for b, _ in bumpers]),
        np.array([b.gamma_stop_rad for b, _ in bumpers]),
        np.array([b.k_stop_nm_per_rad for b, _ in bumpers]),
        np.array([b.c_stop_nms_per_rad for b, _ in bumpers]),
        hl,
        hr,
        out,
        sums,
    )
    for name, total in zip(_LOAD_INPUTS, sums, strict=True):
        if not math.isfinite(total):
            raise ParameterError(f"{name} must be finite")
    return {
        "bearing": out[:, 0:2],
        "metalastik_left": out[:, 2:4],
        "metalastik_right": out[:, 4:6],
        "mount_left": out[:, 6:7],
        "mount_right": out[:, 7:8],
        "bumper_left": out[:, 8:9],
        "bumper_right": out[:, 9:10],
    }


@njit(cache=True)
def _loads_kernel(
    pin_x,
    pin_y,
    f_l,
    f_p,
    g,
    gd,
    cos_g,
    sin_g,
    share,
    s1,
    s2,
    s2d,
    side,
    lever,
    t0,
    gamma_stop,
    k_stop,
    c_stop,
    h_left,
    h_right,
    out,
    sums,
):
    # the expressions of rotate_front_to_rear, mount_load_x and bumper_contact_force, term by
    # term in numpy's order, so the loads are the same numbers; input sums check finiteness
    bx = -s2d
    c_side = np.empty(2)
    k_t0 = np.empty(2)
    for b in range(2):
        c_side[b] = c_stop[b] * side[b]
        k_t0[b] = k_stop[b] * t0[b]
    by = np.empty(2)
    by[0] = 1 * s2 / 2
    by[1] = -1 * s2 / 2
    for i in range(g.shape[0]):
        c, s = cos_g[i], sin_g[i]
        px, py = pin_x[i], pin_y[i]
        rx = c * px - s * py
        ry = s * px + c * py
        out[i, 0] = rx
        out[i, 1] = ry
        out[i, 2] = share * rx
        out[i, 3] = share * ry
        out[i, 4] = share * rx
        out[i, 5] = share * ry
        for m in range(2):
            sd = 1.0 if m == 0 else -1.0
            f = f_l[i] if m == 0 else f_p[i]
            ax = -s * sd * s1 / 2
            ay = c * sd * s1 / 2
            out[i, 6 + m] = f * (bx - ax) / math.hypot(bx - ax, by[m] - ay)
        for b in range(2):
            h = h_left[i] if b == 0 else h_right[i]
            penetration = side[b] * g[i] - (gamma_stop[b] + h / lever[b])
            moment = k_t0[b] / (t0[b] - h) * penetration + c_side[b] * gd[i]
            force = max(moment, 0.0) if penetration > 0 else 0.0
            out[i, 8 + b] = -(force / lever[b])
        sums[0] += px
        sums[1] += py
        sums[2] += f_l[i]
        sums[3] += f_p[i]
        sums[4] += g[i]
        sums[5] += gd[i]
