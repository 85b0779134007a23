"""A member's compliance: the dead-zone spring's force and energy, and static equilibrium.

Vectorised numpy; the compiled kernels (:mod:`.kernels`) implement the same law. The
two-axis spring is the gradient of ``V = ½·eᵀKe`` around a radial gap (package docstring),
so it is conservative even when ``kx ≠ ky``. :func:`initial_state` is the rest state under a
constant force that a block without a carried state starts from.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from articulation.simulator.joint_mechanics.inputs import _series
from articulation.simulator.joint_mechanics.members import MemberParameters
from articulation.simulator.joint_mechanics.state import MemberState


def spring_force_n(
    params: MemberParameters,
    displacement_m: npt.ArrayLike,
    clearance: npt.ArrayLike,
    scale: npt.ArrayLike = 1.0,
) -> np.ndarray:
    """Dead-zone spring force ``F_s(x)`` of a member (the restoring force is −F_s), N.

    Parameters
    ----------
    params : MemberParameters
    displacement_m : array_like, shape (n_samples, n_axes)
        Relative displacement x, m.
    clearance : float or array_like, shape (n_samples,)
        Full clearance, m.
    scale : float or array_like, shape (n_samples,)
        Stiffness multiplier (wear), dimensionless.

    Returns
    -------
    numpy.ndarray, shape (n_samples, n_axes)
    """
    x = _series("displacement_m", displacement_m, None, params.n_axes)
    half = 0.5 * np.broadcast_to(np.asarray(clearance, dtype=float), x.shape[:1])
    k = (params.stiffness_n_per_m * params.contact_stiffness_factor)[None, :] * np.broadcast_to(
        np.asarray(scale, dtype=float), x.shape[:1]
    )[:, None]
    if params.n_axes == 1:
        e = np.sign(x[:, 0]) * np.maximum(np.abs(x[:, 0]) - half, 0.0)
        return (k[:, 0] * e)[:, None]
    rho = np.hypot(x[:, 0], x[:, 1])
    # s = half/ρ where engaged (1 inside the gap, so e = 0); guarded divisions, no warnings
    s = np.divide(half, rho, out=np.ones_like(rho), where=rho > half)
    e = (1.0 - s)[:, None] * x
    ke = k * e
    u = np.divide(x, rho[:, None], out=np.zeros_like(x), where=rho[:, None] > 0)
    proj = np.sum(u * ke, axis=1)
    return (1.0 - s)[:, None] * ke + (s * proj)[:, None] * u


def potential_energy_j(
    params: MemberParameters,
    displacement_m: npt.ArrayLike,
    clearance: npt.ArrayLike,
    scale: npt.ArrayLike = 1.0,
) -> np.ndarray:
    """Elastic energy ``V = ½·eᵀKe`` of the dead-zone spring, J, shape (n_samples,)."""
    x = _series("displacement_m", displacement_m, None, params.n_axes)
    half = 0.5 * np.broadcast_to(np.asarray(clearance, dtype=float), x.shape[:1])
    k = (params.stiffness_n_per_m * params.contact_stiffness_factor)[None, :] * np.broadcast_to(
        np.asarray(scale, dtype=float), x.shape[:1]
    )[:, None]
    rho = np.hypot(x[:, 0], x[:, 1]) if params.n_axes == 2 else np.abs(x[:, 0])
    factor = np.maximum(rho - half, 0.0) / np.where(rho > 0, rho, 1.0)
    e = factor[:, None] * x
    return 0.5 * np.sum(k * e * e, axis=1)


def _static_state(params: MemberParameters, force, clearance: float, scale: float):
    """Displacement at rest under a constant force (exact for one axis and isotropic k)."""
    k = params.stiffness_n_per_m * params.contact_stiffness_factor * scale
    half = 0.5 * clearance
    f = np.asarray(force, dtype=float)
    mag = float(np.hypot(*f)) if f.size == 2 else abs(float(f[0]))
    if mag == 0.0:
        return np.zeros(params.n_axes)
    e = f / k
    x = e + half * e / np.linalg.norm(e)
    # fixed-point refinement for anisotropic k with a radial gap: x <- x + K^-1 (F − F_s(x))
    for _ in range(200):
        resid = f - spring_force_n(params, x[None, :], clearance, scale)[0]
        if np.linalg.norm(resid) <= 1e-12 * mag:
            break
        x = x + resid / k
    return x


def initial_state(
    params: MemberParameters,
    force_n: npt.ArrayLike,
    clearance: float | None = None,
    scale: float = 1.0,
) -> MemberState:
    """Static equilibrium under ``force_n`` (no start-up ringing), at rest.

    Parameters
    ----------
    params : MemberParameters
    force_n : array_like, shape (n_axes,)
        Total force at the first sample, N.
    clearance : float, optional
        Clearance, m; default ``params.clearance_new_m``.
    scale : float
        Stiffness multiplier.
    """
    f = np.asarray(force_n, dtype=float).reshape(params.n_axes)
    cl = params.clearance_new_m if clearance is None else float(clearance)
    x = _static_state(params, f, cl, scale)
    rho = float(np.hypot(*x)) if params.n_axes == 2 else abs(float(x[0]))
    return MemberState(x, np.zeros(params.n_axes), f.copy(), cl, float(scale), rho >= 0.5 * cl)
