"""The damping control algorithm of paper section 2.4 / Fig. 6, as reconstructed in spec section 11.

Inputs: articulation angle, speed, steering-wheel angle, the tyre slip angles, the longitudinal
acceleration and the emergency flags (collision, wheel slip, joint malfunction: external inputs,
so the diagnostic monitor can drive the joint-malfunction one). Output: a damping level
D0..Dmax, held between the 10 ms updates (zero-order hold).

The compiled :func:`controller_update` runs inside the integration loop; its state lives in a
small float vector (``C_*`` indices) so a run can be stopped and continued exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from articulation.simulator.dynamics import (
    O_A1X,
    O_ALPHA1,
    O_ALPHA2,
    O_ALPHA3,
    O_DSW,
    S_GAMMA,
    S_U,
)
from articulation.simulator.parameters import (
    P_BAND0,
    P_BAND1,
    P_BAND2,
    P_BAND_HYST,
    P_DECEL,
    P_EM_LATCH,
    P_GAL_HI,
    P_GAL_LO,
    P_GAL_VHI,
    P_GAL_VLO,
    P_LS0,
    P_LT0,
    P_MIN_HOLD,
    P_SLIP_LIM,
    P_TE_G,
    P_TE_SW,
    P_TL_G,
    P_TL_SW,
)

#: Strategy codes: fixed levels 0..3 (D0, D1, D2, Dmax) or the algorithm.
STRATEGY_ALG = -1
STRATEGIES = {"alg": STRATEGY_ALG, "D0": 0, "D1": 1, "D2": 2, "Dmax": 3}
LEVEL_NAMES = ("D0", "D1", "D2", "Dmax")

#: Emergency input bits (spec 11.1). External inputs; the others are detected here.
EMERGENCY_COLLISION = 1
EMERGENCY_WHEEL_SLIP = 2
EMERGENCY_JOINT_FAULT = 4
#: Bits of the detected causes, reported in the ``emergency`` output (bitmask).
CAUSE_SLIP_ANGLE = 8
CAUSE_ARTICULATION = 16
CAUSE_DECELERATION = 32

N_CTRL = 6
C_LEVEL, C_TURNING, C_BAND, C_T_LEVEL, C_EM_UNTIL, C_CAUSES = range(N_CTRL)


@njit(cache=True)
def _speed_band(v, band, P):
    """Speed band 0..3 with +-hysteresis around the edges (spec 11.2); band < 0: initialise."""
    e0 = P[P_BAND0]
    e1 = P[P_BAND1]
    e2 = P[P_BAND2]
    if band < 0:
        if v < e0:
            return 0
        if v < e1:
            return 1
        if v < e2:
            return 2
        return 3
    h = P[P_BAND_HYST]
    edges = (e0, e1, e2)
    b = band
    while b < 3 and v >= edges[b] + h:
        b += 1
    while b > 0 and v < edges[b - 1] - h:
        b -= 1
    return b


@njit(cache=True)
def gamma_allowed(v, P):
    """Allowed |articulation| at speed v (m/s): 45 deg at <= 20 km/h, 15 deg at >= 70, linear."""
    vlo = P[P_GAL_VLO]
    vhi = P[P_GAL_VHI]
    if v <= vlo:
        return P[P_GAL_LO]
    if v >= vhi:
        return P[P_GAL_HI]
    return P[P_GAL_LO] + (P[P_GAL_HI] - P[P_GAL_LO]) * (v - vlo) / (vhi - vlo)


@njit(cache=True)
def controller_update(ctrl, t, x, out, P, strategy, ext_bits):
    """One 10 ms update of the damping algorithm; returns the level in effect (0..3).

    Parameters
    ----------
    ctrl : ndarray, shape (N_CTRL,)
        Controller state, updated in place (thin-wrapper state, not physics).
    t : float
        Time, s. ``x``: state (13,); ``out``: section-14 outputs at t (for a1x, slip angles,
        steering-wheel angle); ``P``: kernel parameters; ``strategy``: -1 algorithm or a fixed
        level 0..3; ``ext_bits``: external emergency bits (collision, wheel slip, joint fault).
    """
    if strategy >= 0:
        ctrl[C_LEVEL] = strategy
        ctrl[C_CAUSES] = 0.0
        return strategy
    gamma = abs(x[S_GAMMA])
    v = x[S_U]
    sw = abs(out[O_DSW])
    # emergency override (spec 11.1), latched for emergency_latch_s after the last condition
    causes = ext_bits
    alpha_max = max(abs(out[O_ALPHA1]), abs(out[O_ALPHA2]), abs(out[O_ALPHA3]))
    if alpha_max > P[P_SLIP_LIM]:
        causes |= CAUSE_SLIP_ANGLE
    if gamma > gamma_allowed(v, P):
        causes |= CAUSE_ARTICULATION
    if out[O_A1X] < P[P_DECEL]:
        causes |= CAUSE_DECELERATION
    if causes != 0:
        ctrl[C_EM_UNTIL] = t + P[P_EM_LATCH]
    ctrl[C_CAUSES] = causes
    # manoeuvre detection with hysteresis (spec 11.2)
    if ctrl[C_TURNING] > 0.5:
        if sw < P[P_TL_SW] and gamma < P[P_TL_G]:
            ctrl[C_TURNING] = 0.0
    elif sw > P[P_TE_SW] or gamma > P[P_TE_G]:
        ctrl[C_TURNING] = 1.0
    band = _speed_band(v, int(ctrl[C_BAND]), P)
    ctrl[C_BAND] = band
    level = int(ctrl[C_LEVEL])
    if t <= ctrl[C_EM_UNTIL]:
        target = 3
        if level != 3:
            ctrl[C_LEVEL] = 3
            ctrl[C_T_LEVEL] = t
        return 3
    if ctrl[C_TURNING] > 0.5:
        target = int(P[P_LT0 + band])
    else:
        target = int(P[P_LS0 + band])
    if target != level and (level == 3 or t - ctrl[C_T_LEVEL] >= P[P_MIN_HOLD] - 1e-9):
        ctrl[C_LEVEL] = target
        ctrl[C_T_LEVEL] = t
        return target
    return level


def initial_controller_state(strategy: int) -> np.ndarray:
    """Controller state before the first update: level chosen freely at t = 0, shape (N_CTRL,)."""
    c = np.zeros(N_CTRL)
    c[C_LEVEL] = strategy if strategy >= 0 else 0
    c[C_BAND] = -1.0
    c[C_T_LEVEL] = -math.inf
    c[C_EM_UNTIL] = -math.inf
    return c
