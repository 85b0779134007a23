"""Wear: a member's severity -> its physical change (pure, vectorised).

The severity is in the unit of the member's wear mode (:data:`~.members.WEAR_MODES`, the
convention of ``articulation.simulator.faults``): bearing play and mount wear add clearance
(m); metalastik wear is the fraction of stiffness lost and opens a radial play past a crack
onset; bumper wear is the block thickness lost (m), which acts on the contact load
(:mod:`.bumpers`). :func:`wear_quantity` is what a member's :class:`~.members.WearLimits`
are compared with.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from articulation.errors import DimensionError, ParameterError
from articulation.simulator.joint_mechanics.members import MemberParameters


def _severity_series(severity, n_samples: int, what: str, wear_mode: str = "play") -> np.ndarray:
    s = np.asarray(0.0 if severity is None else severity, dtype=float)
    if s.ndim == 0:
        s = np.full(n_samples, float(s))
    if s.shape != (n_samples,):
        raise DimensionError(
            f"severity of {what} must be a scalar or shape ({n_samples},), was {s.shape}"
        )
    if not (np.all(np.isfinite(s)) and np.all(s >= 0)):
        raise ParameterError(f"severity of {what} must be finite and >= 0")
    if wear_mode == "stiffness_loss" and np.any(s > 1):
        raise ParameterError(f"severity of {what} is a stiffness-loss fraction: must be <= 1")
    return s


def clearance_m(params: MemberParameters, severity: npt.ArrayLike) -> np.ndarray:
    """Clearance (full play width) at a severity, m.

    ``play`` mode: ``clearance_new + severity``. ``stiffness_loss`` mode:
    ``clearance_new + play_at_full_loss·clip((loss − onset)/(1 − onset), 0, 1)``.
    ``lost_thickness`` mode: ``clearance_new`` (the wear acts on the contact load).

    Parameters
    ----------
    params : MemberParameters
    severity : array_like
        Severity in the unit of ``params.wear_mode``, any shape.

    Returns
    -------
    numpy.ndarray
        Clearance, m, same shape as ``severity``.
    """
    s = np.asarray(severity, dtype=float)
    if params.wear_mode == "play":
        return params.clearance_new_m + s
    if params.wear_mode == "stiffness_loss":
        onset = params.crack_onset_loss
        growth = np.clip((s - onset) / (1.0 - onset), 0.0, 1.0)
        return params.clearance_new_m + params.play_at_full_loss_m * growth
    return np.full_like(s, params.clearance_new_m)


def stiffness_scale(params: MemberParameters, severity: npt.ArrayLike) -> np.ndarray:
    """Stiffness multiplier, dimensionless, same shape as ``severity``.

    ``max(1 − loss, min_stiffness_fraction)`` in ``stiffness_loss`` mode, 1 otherwise.
    """
    s = np.asarray(severity, dtype=float)
    if params.wear_mode == "stiffness_loss":
        return np.maximum(1.0 - s, params.min_stiffness_fraction)
    return np.ones_like(s)


def lost_thickness_m(params: MemberParameters, severity: npt.ArrayLike) -> np.ndarray:
    """Bumper block thickness lost, m: the severity in ``lost_thickness`` mode, else 0."""
    s = np.asarray(severity, dtype=float)
    return s if params.wear_mode == "lost_thickness" else np.zeros_like(s)


def wear_quantity(params: MemberParameters, severity: npt.ArrayLike) -> np.ndarray:
    """The member's wear quantity (``params.wear_limits.quantity``) at a severity, SI.

    Radial play and lost motion are the total clearance (m); stiffness loss is the fraction;
    lost thickness is m. Compare it with ``params.wear_limits``.
    """
    if params.wear_limits is None:
        raise ParameterError(f"{params.member} has no wear limits")
    q = params.wear_limits.quantity
    if q in ("radial_play_m", "lost_motion_m"):
        return clearance_m(params, severity)
    if q == "stiffness_loss_fraction":
        return 1.0 - stiffness_scale(params, severity)
    if q == "lost_thickness_m":
        return lost_thickness_m(params, severity)
    raise ParameterError(f"{params.member}: unknown wear quantity {q!r}")
