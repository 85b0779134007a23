"""What a member's integration carries from block to block, and what a block returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class MemberState:
    """Where a member's integration stands after a chunk (carried to the next one).

    Attributes
    ----------
    displacement_m, velocity_mps : numpy.ndarray, shape (n_axes,)
        Relative displacement, m, and velocity, m/s, at the last sample.
    force_n : numpy.ndarray, shape (n_axes,)
        Total force (load − m·a_base) at the last sample, N.
    clearance_m : float
        Clearance at the last sample, m.
    stiffness_scale : float
        Stiffness multiplier at the last sample.
    engaged : bool
        Contact state at the last sample.
    """

    displacement_m: np.ndarray
    velocity_mps: np.ndarray
    force_n: np.ndarray
    clearance_m: float
    stiffness_scale: float
    engaged: bool


@dataclass(frozen=True, slots=True)
class MemberResponse:
    """Ground truth of one member at the integration (output) rate.

    Attributes
    ----------
    member : str
    axes : tuple of str
    displacement_m : numpy.ndarray, shape (n_samples, n_axes)
        True relative displacement x = r_B − r_A, m.
    velocity_mps : numpy.ndarray, shape (n_samples, n_axes)
        Relative velocity, m/s.
    acceleration_mps2 : numpy.ndarray, shape (n_samples, n_axes)
        Relative acceleration ẍ = sensor_B − sensor_A, m/s².
    base_acceleration_mps2 : numpy.ndarray, shape (n_samples, n_axes)
        Road vibration of side A, m/s² (zeros without road input).
    in_contact : numpy.ndarray of bool, shape (n_samples,)
        True while the clearance is closed (always True for a member without play).
    impact : numpy.ndarray of bool, shape (n_samples,)
        True at the samples whose step closed the gap (a rattle impact).
    clearance_m : numpy.ndarray, shape (n_samples,)
        Clearance in effect, m.
    stiffness_scale : numpy.ndarray, shape (n_samples,)
        Stiffness multiplier in effect.

    Notes
    -----
    Constant series (clearance and stiffness under a scalar severity, the base acceleration
    when none was given) are read-only broadcast views, to keep long runs small in memory.
    """

    member: str
    axes: tuple[str, ...]
    displacement_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    base_acceleration_mps2: np.ndarray
    in_contact: np.ndarray
    impact: np.ndarray
    clearance_m: np.ndarray
    stiffness_scale: np.ndarray
