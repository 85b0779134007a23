"""The damper physics the diagnosis rests on, as functions of arrays: arms, stroke rates, the
healthy plateau (vehicle-model spec [E7.1]-[E7.3], 7.2, eqs P25, P27, P28).

The arms come from :class:`articulation.plant.DamperGeometry`; the plateau runs the kernel's
compiled inverse of the valve law (:func:`.kernel._plateau`), so these are what the detector
computes sample by sample. The locked-oil stiffness is :func:`.params.locked_stiffness_pa_per_m`.
"""

from __future__ import annotations

import numpy as np

from articulation.errors import DimensionError, ParameterError
from articulation.plant import DamperGeometry
from articulation.signal.valves.kernel import _plateau_array
from articulation.signal.valves.params import ValveDiagnosticsParams


def damper_arms_m(gamma_rad, params: ValveDiagnosticsParams | None = None) -> np.ndarray:
    """Moment arms dS_L/dgamma and dS_P/dgamma of the two dampers (spec [E7.1]-[E7.2]).

    Parameters
    ----------
    gamma_rad : float or ndarray, shape (n,)
        Articulation angle, rad (gamma > 0: front unit yawed left, spec 2.1).
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n, 2)
        dS/dgamma of the left and the right damper, m (left negative and right positive at
        gamma = 0, where both are 0.30045 m in magnitude: spec 3.3).
    """
    geo = DamperGeometry.from_mounts((params or ValveDiagnosticsParams()).mounts)
    g = np.atleast_1d(np.asarray(gamma_rad, dtype=float))
    if g.ndim != 1:
        raise DimensionError(f"gamma_rad must be a scalar or 1-D, had shape {g.shape}")
    out = np.empty((g.size, 2))
    _, _, out[:, 0], out[:, 1] = geo.lengths_and_arms(g)
    return out


def stroke_rates_mps(
    gamma_rad, rate_radps, params: ValveDiagnosticsParams | None = None
) -> np.ndarray:
    """Piston velocities of the two dampers, compression positive (spec [E7.3]).

    ``xdot_i = -(dS_i/dgamma) gamma_dot``; a compressed damper (xdot > 0) builds dp = p2 - p1 > 0
    (chamber 2 is the compressed one, spec 7.2), so the healthy dp has the sign of xdot.

    Parameters
    ----------
    gamma_rad : ndarray, shape (n,)
        Articulation angle, rad.
    rate_radps : ndarray, shape (n,)
        Articulation rate gamma_dot = omega1 - omega2 (paper eq 6), rad/s.
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n, 2)
        Stroke rates of the left and the right damper, m/s.
    """
    rate = np.atleast_1d(np.asarray(rate_radps, dtype=float))
    arms = damper_arms_m(gamma_rad, params)
    if rate.shape != (arms.shape[0],):
        raise DimensionError(f"rate_radps must have shape ({arms.shape[0]},), was {rate.shape}")
    return -arms * rate[:, None]


def plateau_pressure_pa(
    p_set_pa, flow_m3ps, params: ValveDiagnosticsParams | None = None
) -> np.ndarray:
    """Healthy regulated |dp| of a relief valve at a given flow (spec 7.2, eqs P25, P27, P28).

    Solves ``|Q| = C_d A(|dp|) sqrt(2 |dp| / rho)`` with the opening ``A`` rising linearly from
    A_min at p_set to A_max at p_set + p_reg: the quasi-steady plateau of a regulating valve,
    p_set plus the flow-dependent override.

    Parameters
    ----------
    p_set_pa : float or ndarray, shape (n,)
        Valve set point, Pa.
    flow_m3ps : float or ndarray, shape (n,)
        Volume flow through the valve (piston area x stroke rate), m^3/s; sign ignored.
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n,)
        Plateau pressure difference, Pa.
    """
    p = params or ValveDiagnosticsParams()
    ps, q = np.broadcast_arrays(
        np.atleast_1d(np.asarray(p_set_pa, dtype=float)),
        np.atleast_1d(np.abs(np.asarray(flow_m3ps, dtype=float))),
    )
    if ps.ndim != 1:
        raise DimensionError(f"p_set_pa and flow_m3ps must be 1-D, had shape {ps.shape}")
    if np.any(ps < 0) or not np.all(np.isfinite(ps)) or not np.all(np.isfinite(q)):
        raise ParameterError("p_set_pa must be finite and >= 0 and flow_m3ps finite")
    out = np.empty(ps.size)
    _plateau_array(
        np.ascontiguousarray(ps),
        np.ascontiguousarray(q),
        p.discharge_coefficient,
        p.oil_density_kgpm3,
        p.orifice_area_min_m2,
        p.orifice_area_max_m2,
        p.regulation_range_pa,
        out,
    )
    return out
