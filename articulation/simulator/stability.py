"""Linearised straight-running stability of the bus (spec section 16, sixth item).

The Jacobian of the compiled right-hand side at straight running, by central differences, over
the lateral/yaw states (gamma, v, omega1, omega2) and, for the locked joint, the four chamber
pressures with the valves closed (the oil spring k_gamma of spec 3.3). The snaking onset is the
lowest speed at which an eigenvalue crosses into the right half-plane.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from articulation.errors import SimulationError
from articulation.simulator.dynamics import (
    N_OUTPUTS,
    N_STATES,
    S_GAMMA,
    S_PL1,
    S_PL2,
    S_PP1,
    S_PP2,
    S_U,
    S_V,
    S_W1,
    S_W2,
    rhs,
)
from articulation.simulator.parameters import BusModel, kernel_vector

_FREE = (S_GAMMA, S_V, S_W1, S_W2)
_STEP = (1e-6, 1e-5, 1e-6, 1e-6, 100.0, 100.0)  # per coordinate of the reduced state


def straight_running_jacobian(model: BusModel, speed_mps: float, joint: str = "free") -> np.ndarray:
    """Jacobian of the lateral dynamics at straight running, shape (4, 4) or (6, 6), SI.

    Parameters
    ----------
    speed_mps : float
        Forward speed, m/s.
    joint : {"free", "locked"}
        ``free``: M_J = 0 (pressures held at zero); ``locked``: valves closed, with the two
        damper pressure differences dp_L, dp_P as extra coordinates (oil-spring joint). The
        mean chamber pressures are left out: nothing depends on them (A1 = A2), so they only
        add two neutral eigenvalues.
    """
    if joint not in ("free", "locked"):
        raise ValueError(f"joint must be 'free' or 'locked', was {joint!r}")
    n = 4 if joint == "free" else 6
    P = kernel_vector(model)
    x0 = np.zeros(N_STATES)
    x0[S_U] = speed_mps
    dx = np.zeros(N_STATES)
    out = np.zeros(N_OUTPUTS)
    closed = 1e12  # set point never reached: valve closed
    jac = np.zeros((n, n))
    for j in range(n):
        cols = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            h = sign * _STEP[j]
            if j < 4:
                x[_FREE[j]] += h
            elif j == 4:  # dp_L = p_L2 - p_L1
                x[S_PL2] += h / 2
                x[S_PL1] -= h / 2
            else:
                x[S_PP2] += h / 2
                x[S_PP1] -= h / 2
            rhs(x, P, 0.0, speed_mps, 0.0, 0.0, closed, closed, 0.0, 0.0, dx, out, False)
            cols.append(
                np.array(
                    [
                        dx[S_GAMMA],
                        dx[S_V],
                        dx[S_W1],
                        dx[S_W2],
                        dx[S_PL2] - dx[S_PL1],
                        dx[S_PP2] - dx[S_PP1],
                    ]
                )[:n]
            )
        jac[:, j] = (cols[0] - cols[1]) / (2 * _STEP[j])
    return jac


def max_real_eigenvalue(
    model: BusModel, speed_mps: float, joint: str = "free"
) -> tuple[float, float]:
    """(largest real part, 1/s; its frequency, Hz) of the straight-running Jacobian."""
    ev = np.linalg.eigvals(straight_running_jacobian(model, speed_mps, joint))
    k = int(np.argmax(ev.real))
    return float(ev[k].real), float(abs(ev[k].imag) / (2 * np.pi))


def snaking_onset(
    model: BusModel, joint: str = "free", v_max_mps: float = 60.0
) -> tuple[float, float]:
    """(onset speed, m/s; frequency at onset, Hz) of straight-running instability.

    Raises SimulationError when stable up to ``v_max_mps``.
    """
    speeds = np.arange(2.0, v_max_mps + 1e-9, 0.5)
    growth = [max_real_eigenvalue(model, v, joint)[0] for v in speeds]
    for i in range(1, len(speeds)):
        if growth[i - 1] < 0 <= growth[i]:
            v = brentq(
                lambda s: max_real_eigenvalue(model, s, joint)[0],
                speeds[i - 1],
                speeds[i],
                xtol=1e-6,
            )
            return v, max_real_eigenvalue(model, v, joint)[1]
    raise SimulationError(f"{joint} joint is stable up to {v_max_mps} m/s")
