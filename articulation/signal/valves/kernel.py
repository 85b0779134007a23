"""The compiled valve diagnostics: one pass over the pressure samples of a chunk.

:func:`_run` is the sample loop of the package docstring's five steps (research note
``sensors-and-estimation.md`` section 4.5; ``docs/estimators-valves.md``). Per pressure sample
it holds the slower streams onto the pressure grid, filters the articulation rate, forms the
stroke rates, updates each valve's evidence (block statistics, set-point changes, build-up,
stuck open, stuck closed, plateau statistics and lag fit), closes a zero-rate block when one
is full (left/right symmetry, bias) and writes an output row at the end of every output period.
Each phase is a compiled function of its own below, in the order the loop calls them. What
runs every sample is inlined into the loop by numba (``inline="always"``): as calls, their
reference counting of ``st`` and ``P`` made the loop 1.5 times slower than the single function
this file was split from.

The compiled functions also restate the damper arm ([E7.2]) and invert the valve law (P25,
P27, P28): their references are :class:`articulation.plant.DamperGeometry` and
:func:`articulation.plant.orifice_area_m2` (tests/signal/test_valves.py compares them).

Every compiled function lives in this one file: numba's on-disk cache notices only edits of the
file of a compiled function, not of the files its callees or its globals come from. The
constants come from :mod:`.slots`; the guard below makes their values part of this file.
"""

import math

import numpy as np
from numba import njit

from articulation.signal.valves.slots import (
    _CLOSED,
    _DRIFT,
    _G_ANG,
    _G_ANG_OK,
    _G_ANG_PREV,
    _G_ANG_PREV_OK,
    _G_BIAS,
    _G_BLK_ANG,
    _G_BLK_ANG_SUM,
    _G_BLK_BAD,
    _G_BLK_CNT,
    _G_BLK_POS,
    _G_BLK_SUM,
    _G_CMD_L,
    _G_CMD_L_OK,
    _G_CMD_P,
    _G_CMD_P_OK,
    _G_EMERG,
    _G_END,
    _G_LP,
    _G_LP_INIT,
    _G_NB,
    _G_RATE,
    _G_RATE_OK,
    _G_RATE_SIG,
    _G_RATE_SIG_OK,
    _G_ROW_POS,
    _NOT_OBS,
    _O_CMD,
    _O_DP,
    _O_GAIN,
    _O_OFFSET,
    _O_REG,
    _O_S_CLOSED,
    _O_S_HI,
    _O_S_LO,
    _O_S_OPEN,
    _O_STATE,
    _O_TAU,
    _O_TX,
    _O_TX_OFF,
    _O_VERIFIED,
    _O_WRONG,
    _OG_BIAS,
    _OG_BIAS_N,
    _OG_EMERG,
    _OG_RATE,
    _OK,
    _OPEN,
    _P_A,
    _P_AMAX,
    _P_AMIN,
    _P_AREA,
    _P_ARM0,
    _P_B,
    _P_BETA0,
    _P_BLOCK,
    _P_CD,
    _P_CH_ANGLE,
    _P_CH_CLEAR,
    _P_CH_MIN,
    _P_CH_OFFSET,
    _P_CH_RATIO,
    _P_CH_TOL,
    _P_CH_TRAVEL,
    _P_CLEAR,
    _P_CLOSED_CONF,
    _P_CLOSED_FRAC,
    _P_CLOSED_MARGIN,
    _P_DRIFT_H,
    _P_DRIFT_K,
    _P_DRIFT_MEM,
    _P_EMERG_CLOSED,
    _P_EVERY,
    _P_F_ANG,
    _P_F_CMD,
    _P_F_HI,
    _P_F_LO,
    _P_F_RATE,
    _P_FIT_WIN,
    _P_FP,
    _P_GATE,
    _P_KSIG,
    _P_KSIG_RATE,
    _P_KX,
    _P_LP_ALPHA,
    _P_MARGIN,
    _P_MEM,
    _P_MIN_OPEN,
    _P_OPEN_CONF,
    _P_OPEN_FRAC,
    _P_OVR_ABS,
    _P_OVR_FRAC,
    _P_P_HI,
    _P_P_LO,
    _P_PREG,
    _P_QUIET,
    _P_QUIET_MIN,
    _P_RATE_TH,
    _P_RELIEF,
    _P_RHO,
    _P_S0,
    _P_SETTLE,
    _P_SIG0,
    _P_SIG_BLK,
    _P_SLOW_TAU,
    _P_STEP_MIN,
    _P_SYM_ANGLE,
    _P_SYM_MIN,
    _P_SYM_RATIO,
    _P_TAU_N,
    _P_TAU_TH,
    _P_USE_ANGLE,
    _P_USE_BIAS,
    _P_V0,
    _P_VERIFY,
    _PR_CHAMBER1,
    _PR_CHAMBER2,
    _PR_PER_VALVE,
    _SLUGGISH,
    _TX_MISSING,
    _TX_OFFSET,
    _TX_OK,
    _TX_STUCK,
    _UNKNOWN,
    _V_BLK_ABS,
    _V_BLK_CMD,
    _V_BLK_FLOOR,
    _V_BLK_MAX,
    _V_BLK_MIN,
    _V_BLK_N,
    _V_BLK_SUM,
    _V_CH_MAX,
    _V_CH_MIN,
    _V_CH_MISS,
    _V_CH_MISSP,
    _V_CH_N,
    _V_CH_PREV,
    _V_CH_PREV_OK,
    _V_CH_SUM,
    _V_CLOSED,
    _V_DRIFT,
    _V_GAIN,
    _V_HAS_CMD,
    _V_LAST_CMD,
    _V_N,
    _V_N_FAST,
    _V_N_GAIN,
    _V_N_LAG,
    _V_N_OFF,
    _V_OFF,
    _V_OPEN,
    _V_P_BASE,
    _V_P_NEW,
    _V_P_OLD,
    _V_PLAY,
    _V_PREV_MEAN,
    _V_PREV_OK,
    _V_REC,
    _V_REC_OK,
    _V_ROW_DP,
    _V_ROW_N,
    _V_ROW_REG,
    _V_S_CLOSED,
    _V_S_HI,
    _V_S_LO,
    _V_S_OPEN,
    _V_STEP,
    _V_STL,
    _V_STT,
    _V_T_CHANGE,
    _V_T_DOWN,
    _V_T_STEP,
    _V_T_UP,
    _V_TX,
    _V_TX_CLEAR,
    _V_TX_OFF,
    _V_VERIFY,
    _V_WRONG,
)
from articulation.signal.valves.slots import fingerprint as slots_fingerprint

# numba's cache freezes the values of the globals a compiled function reads and is keyed on this
# file only (timestamp, bytecode): an edit of slots.py alone would keep running code compiled
# for the old slots. This is the digest of the layout the code below was cached with; updating
# it, as the error says, edits this file and so renews the cache.
_LAYOUT_FINGERPRINT = "8a22000cbf88aed0"
if slots_fingerprint() != _LAYOUT_FINGERPRINT:
    raise RuntimeError(
        f"{__name__}: valves/slots.py changed; set _LAYOUT_FINGERPRINT in {__file__} to "
        f"{slots_fingerprint()!r} (this also renews numba's cache of the kernel)"
    )


# =============================================================================================
# Physics: the damper arm and the inverted valve law
# =============================================================================================


@njit(cache=True, inline="always")
def arm_at(gamma, a, b, beta0):
    """Left damper's -dS_L/dgamma at articulation gamma (rad), m (spec [E7.1]-[E7.2]).

    ``a b sin(beta) / S`` with ``beta = beta0 - gamma`` and ``S^2 = a^2 + b^2 - 2ab cos(beta)``;
    the right damper's dS_P/dgamma is ``arm_at(-gamma, ...)`` (mirror symmetry).
    """
    beta = beta0 - gamma
    s = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(beta))
    return a * b * math.sin(beta) / s


@njit(cache=True, inline="always")
def _plateau(p_set, flow, cd, rho, a_min, a_max, p_reg):
    """Healthy |dp| at flow |Q| through a valve set to p_set: inverse of eqs P25, P27, P28."""
    if flow <= 0.0:
        return p_set
    full = 0.5 * rho * (flow / (cd * a_max)) ** 2  # dp with the valve fully open
    if full >= p_set + p_reg:
        return full
    # Solve g(u) = (a_min + k u) cd sqrt(2 (p_set + u) / rho) - Q = 0 for the override u in
    # [0, p_reg]: g is increasing and concave, so Newton from the left converges monotonically.
    k = (a_max - a_min) / p_reg
    u = 0.0
    for _ in range(30):
        p = p_set + u
        if p < 1.0:
            p = 1.0
        root = math.sqrt(2.0 * p / rho)
        area = a_min + k * u
        g = area * cd * root - flow
        if g >= 0.0 and u == 0.0:
            return p_set  # the leakage area alone passes the flow
        dg = k * cd * root + area * cd / (rho * root)
        step = -g / dg
        u += step
        if u > p_reg:
            u = p_reg
        if abs(step) <= 1e-12 * (p_set + u + 1.0):
            break
    return p_set + u


@njit(cache=True, inline="always")
def _override(dp, flow, cd, rho, a_min, a_max, p_reg):
    """Override dp - p_set of a valve regulating at |dp| with flow |Q| (eqs P25, P27), Pa."""
    if dp <= 0.0 or flow <= 0.0:
        return 0.0
    area = flow / (cd * math.sqrt(2.0 * dp / rho))
    u = (area - a_min) * p_reg / (a_max - a_min)
    return min(max(u, 0.0), p_reg)


@njit(cache=True)
def _plateau_array(p_set, flow, cd, rho, a_min, a_max, p_reg, out):
    for i in range(p_set.shape[0]):
        out[i] = _plateau(p_set[i], flow[i], cd, rho, a_min, a_max, p_reg)


# =============================================================================================
# Building blocks: hold, evidence counter, bias sigma, pressure floor
# =============================================================================================


@njit(cache=True, inline="always")
def _hold(st, slot, vals, valid, k0, j_needed):
    """Zero-order hold: apply the samples of one stream up to grid index j_needed."""
    nxt = int(st[slot + 2])
    while nxt <= j_needed:
        i = nxt - k0
        st[slot] = vals[i]
        st[slot + 1] = 1.0 if valid[i] else 0.0
        nxt += 1
    st[slot + 2] = nxt


@njit(cache=True, inline="always")
def _hit(st, o, evidence, counter, confirm, clear, dt):
    """Evidence counter with hysteresis: on at ``confirm`` s, off when back at 0."""
    s = st[o]
    if evidence:
        s += dt
    elif counter:
        s -= dt
    cap = confirm + clear
    if s > cap:
        s = cap
    if s < 0.0:
        s = 0.0
    st[o] = s
    if s >= confirm - 1e-12:
        st[o + 1] = 1.0
    elif s <= 0.0:
        st[o + 1] = 0.0


@njit(cache=True, inline="always")
def _bias_sigma(n_blocks, P):
    """1-sigma of the bias estimate after n zero-rate blocks: prior combined with n means."""
    return 1.0 / math.sqrt(1.0 / P[_P_SIG0] ** 2 + n_blocks / P[_P_SIG_BLK] ** 2)


@njit(cache=True, inline="always")
def _floor(st, o, cmd, t, tau):
    """Lowest pressure a working valve reaches by t after the last set-point rise, Pa."""
    t_up = st[o + _V_T_UP]
    if t - t_up > 40.0 * tau:  # no rise yet (t_up = -inf), or long settled (e^-40)
        return cmd
    base = st[o + _V_P_BASE]
    return cmd - (cmd - base) * math.exp(-(t - t_up) / tau)


# =============================================================================================
# Per-sample phases, in the order _run calls them
# =============================================================================================


@njit(cache=True, inline="always")
def _filter_rate(st, P):
    """Low-pass of the bias-corrected rate; returns (raw sample valid, filtered rate usable)."""
    raw_ok = st[_G_RATE_OK] > 0.0
    if raw_ok:
        r = st[_G_RATE] - st[_G_BIAS]
        if st[_G_LP_INIT] == 0.0:
            st[_G_LP] = r
            st[_G_LP_INIT] = 1.0
        else:
            st[_G_LP] += P[_P_LP_ALPHA] * (r - st[_G_LP])
    return raw_ok, raw_ok and st[_G_LP_INIT] > 0.0


@njit(cache=True, inline="always")
def _volumes(P, v, gam):
    """Chamber volumes (V1, V2) of damper v at articulation gam (rad), m^3 ([E7.1]: the stroke
    S(0) - S(gamma) moves the piston of area A; the left damper's angle is beta0 - gamma, the
    right one's beta0 + gamma), as the vehicle model's chamber equations use them."""
    a = P[_P_A]
    b = P[_P_B]
    beta = P[_P_BETA0] - gam if v == 0 else P[_P_BETA0] + gam
    xs = P[_P_S0] - math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(beta))
    return P[_P_V0] + P[_P_AREA] * xs, P[_P_V0] - P[_P_AREA] * xs


@njit(cache=True, inline="always")
def _chamber_stats(st, o, x1, x2, both_in, ok1, ok2):
    """Block statistics of the raw chamber readings for the consistency test; missing samples."""
    if both_in:
        st[o + _V_CH_SUM] += x1
        st[o + _V_CH_SUM + 1] += x2
        if x1 < st[o + _V_CH_MIN]:
            st[o + _V_CH_MIN] = x1
        if x1 > st[o + _V_CH_MAX]:
            st[o + _V_CH_MAX] = x1
        if x2 < st[o + _V_CH_MIN + 1]:
            st[o + _V_CH_MIN + 1] = x2
        if x2 > st[o + _V_CH_MAX + 1]:
            st[o + _V_CH_MAX + 1] = x2
        st[o + _V_CH_N] += 1.0
    if not ok1:
        st[o + _V_CH_MISS] = 1.0
    if not ok2:
        st[o + _V_CH_MISS + 1] = 1.0


@njit(cache=True, inline="always")
def _damper_dp(st, P, v, o, x1, x2, ok1, ok2, in1, in2, gam):
    """dp = p2 - p1 of damper v from its chambers as used, and whether it is usable (0/1).

    ``x1``, ``x2`` are the readings corrected by an offset verdict's estimate, ``in1``, ``in2``
    whether they are valid and unsaturated. A chamber whose reading is missing (dropout) or
    stuck is reconstructed from its partner: the oil moved by the piston and through the valve
    leaves V1 dp1 + V2 dp2 = 0 (A1 = A2, eqs P23-P26), so the partner's change gives it
    (``REC`` holds each chamber's pressure as used at the last sample). A saturated reading
    (1-249 bar) is a physical state, not a sensor's (the model has no cavitation, spec 14.4):
    then, as before, the damper is not judged, and a reconstruction through it is lost: a stuck
    chamber's for the rest of the trip (``REC_OK`` -1; a restart starts again from its held
    reading, the pressure of the stuck onset in the fault model), a missing one's until the
    reading is back.
    """
    stuck1 = st[o + _V_TX] == _TX_STUCK
    stuck2 = st[o + _V_TX + 1] == _TX_STUCK
    u1 = in1 and not stuck1
    u2 = in2 and not stuck2
    if u1 and u2:
        st[o + _V_REC] = x1
        st[o + _V_REC + 1] = x2
        st[o + _V_REC_OK] = 1.0
        st[o + _V_REC_OK + 1] = 1.0
        return x2 - x1, 1.0
    # one chamber usable, its partner reconstructable (missing or stuck)
    if u1 and (not ok2 or stuck2):
        c, xc, raw_u, ok_u = 0, x1, x2, ok2
    elif u2 and (not ok1 or stuck1):
        c, xc, raw_u, ok_u = 1, x2, x1, ok1
    else:
        st[o + _V_REC_OK] = -1.0 if stuck1 and st[o + _V_REC_OK] != 0.0 else 0.0
        st[o + _V_REC_OK + 1] = -1.0 if stuck2 and st[o + _V_REC_OK + 1] != 0.0 else 0.0
        return 0.0, 0.0
    u = 1 - c
    if st[o + _V_REC_OK + u] < 0.0:  # lost: not judged
        st[o + _V_REC + c] = xc
        st[o + _V_REC_OK + c] = 1.0
        return 0.0, 0.0
    if st[o + _V_REC_OK + u] == 0.0:
        if not ok_u:  # nothing to start from (a dropout since the start or a restart)
            st[o + _V_REC + c] = xc
            st[o + _V_REC_OK + c] = 1.0
            return 0.0, 0.0
        st[o + _V_REC + u] = raw_u  # a stuck reading holds the pressure at its onset
        st[o + _V_REC_OK + u] = 1.0
    elif st[o + _V_REC_OK + c] > 0.0:
        vol1, vol2 = _volumes(P, v, gam)
        ratio = vol1 / vol2 if c == 0 else vol2 / vol1  # V_c / V_u
        st[o + _V_REC + u] -= ratio * (xc - st[o + _V_REC + c])
    st[o + _V_REC + c] = xc
    st[o + _V_REC_OK + c] = 1.0
    p1 = st[o + _V_REC]
    p2 = st[o + _V_REC + 1]
    return p2 - p1, 1.0


@njit(cache=True, inline="always")
def _read_pressures(st, P, pres, pres_ok, i, gam, dps, oks):
    """dp = p2 - p1 of both dampers at sample i, and whether each is usable (0/1); the
    chambers' block statistics. A reading with an offset verdict is corrected by its estimate
    before the range check: its zero and full scale moved with it."""
    lo = P[_P_P_LO]
    hi = P[_P_P_HI]
    for v in range(2):
        o = _G_END + v * _V_N
        r = _PR_PER_VALVE * v
        x1 = pres[r + _PR_CHAMBER1, i]
        x2 = pres[r + _PR_CHAMBER2, i]
        ok1 = pres_ok[r + _PR_CHAMBER1, i]
        ok2 = pres_ok[r + _PR_CHAMBER2, i]
        c1 = x1 - st[o + _V_TX_OFF] if st[o + _V_TX] == _TX_OFFSET else x1
        c2 = x2 - st[o + _V_TX_OFF + 1] if st[o + _V_TX + 1] == _TX_OFFSET else x2
        in1 = ok1 and lo < c1 < hi
        in2 = ok2 and lo < c2 < hi
        _chamber_stats(st, o, x1, x2, in1 and in2, ok1, ok2)
        dps[v], oks[v] = _damper_dp(st, P, v, o, c1, c2, ok1, ok2, in1, in2, gam)


@njit(cache=True, inline="always")
def _reconstructed(st, o):
    """Whether a chamber of the valve at offset o is (partly) reconstructed from its partner:
    a stuck verdict, or samples missing in the current or the last block."""
    return (
        st[o + _V_TX] == _TX_STUCK
        or st[o + _V_TX + 1] == _TX_STUCK
        or st[o + _V_CH_MISS] > 0.0
        or st[o + _V_CH_MISS + 1] > 0.0
        or st[o + _V_CH_MISSP] > 0.0
        or st[o + _V_CH_MISSP + 1] > 0.0
    )


@njit(cache=True, inline="always")
def _suspect(st, o):
    """Whether a transmitter of the valve at offset o is suspect: a stuck or offset verdict, or
    samples missing in the current or the last block (its dp is then partly reconstructed)."""
    return st[o + _V_TX] != _TX_OK or st[o + _V_TX + 1] != _TX_OK or _reconstructed(st, o)


@njit(cache=True, inline="always")
def _stroke_rates(P, gd, gam, th, xd):
    """Stroke rates of both dampers, compression positive, m/s (spec [E7.3]); into xd."""
    a = P[_P_A]
    arm0 = P[_P_ARM0]
    # arms from [E7.2]. Every arm is below a (the front mount's distance from the pivot), so
    # below th / a neither damper moves and the small-angle arm is good enough for the (tiny)
    # flow.
    if abs(gd) * a > th:
        xd[0] = arm_at(gam, a, P[_P_B], P[_P_BETA0]) * gd
        xd[1] = -arm_at(-gam, a, P[_P_B], P[_P_BETA0]) * gd
    else:
        xd[0] = arm0 * gd
        xd[1] = -arm0 * gd


@njit(cache=True, inline="always")
def _block_stats(st, o, dp, cmd, good):
    """Block statistics of one valve for the zero-rate and symmetry tests."""
    if good:
        if dp < st[o + _V_BLK_MIN]:
            st[o + _V_BLK_MIN] = dp
        if dp > st[o + _V_BLK_MAX]:
            st[o + _V_BLK_MAX] = dp
        if abs(dp) > st[o + _V_BLK_ABS]:
            st[o + _V_BLK_ABS] = abs(dp)
        if cmd < st[o + _V_BLK_CMD]:
            st[o + _V_BLK_CMD] = cmd
        st[o + _V_BLK_SUM] += dp
        st[o + _V_BLK_N] += 1.0
    else:
        st[_G_BLK_BAD] = 1.0


@njit(cache=True, inline="always")
def _setpoint_change(st, P, o, cmd, t):
    """Set-point changes: start a lag fit on a large step, restart the settle clocks."""
    if st[o + _V_HAS_CMD] == 0.0:
        st[o + _V_HAS_CMD] = 1.0
        st[o + _V_LAST_CMD] = cmd
    elif cmd != st[o + _V_LAST_CMD]:
        old = st[o + _V_LAST_CMD]
        if abs(cmd - old) >= P[_P_STEP_MIN]:
            st[o + _V_STEP] = 1.0
            st[o + _V_T_STEP] = t
            st[o + _V_P_OLD] = old
            st[o + _V_P_NEW] = cmd
        else:
            st[o + _V_STEP] = 0.0
        st[o + _V_T_CHANGE] = t
        if cmd < old:
            st[o + _V_T_DOWN] = t
        else:
            # the floor restarts from where it was, so rises in quick succession stay slow
            st[o + _V_P_BASE] = _floor(st, o, old, t, P[_P_SLOW_TAU])
            st[o + _V_T_UP] = t
        st[o + _V_LAST_CMD] = cmd


@njit(cache=True, inline="always")
def _build_up(st, P, o, cmd, x, th, motion_known, dt):
    """Build-up: play operator on the stroke in excess of the threshold (step 4).

    Returns (regulation expected, sign of the stroke rate x).
    """
    sgn = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
    bound = P[_P_MARGIN] * cmd / P[_P_KX]
    moving = motion_known and abs(x) > th
    if moving:
        st[o + _V_PLAY] += x * dt
    if st[o + _V_PLAY] > bound:
        st[o + _V_PLAY] = bound
    elif st[o + _V_PLAY] < -bound:
        st[o + _V_PLAY] = -bound
    reg = moving and cmd > 0.0 and st[o + _V_PLAY] * sgn >= bound * (1.0 - 1e-9)
    return reg, sgn


@njit(cache=True, inline="always")
def _stuck_open_motion(st, P, o, dp, dpe, cmd, reg, t, dt):
    """Stuck open (motion path): regulation expected but no pressure.

    After a set-point rise the expectation follows a slow valve's response (floor); the floor's
    block minimum is kept for the symmetry test.
    """
    floor = _floor(st, o, cmd, t, P[_P_SLOW_TAU])
    if floor < st[o + _V_BLK_FLOOR]:
        st[o + _V_BLK_FLOOR] = floor
    ev_open = False
    ctr_open = False
    if cmd >= P[_P_MIN_OPEN] and reg:
        if abs(dp) < P[_P_OPEN_FRAC] * floor:
            ev_open = True
        elif dpe >= 0.5 * floor:
            ctr_open = True
    _hit(st, o + _V_S_OPEN, ev_open, ctr_open, P[_P_OPEN_CONF], P[_P_CLEAR], dt)


@njit(cache=True, inline="always")
def _stuck_closed(st, P, o, dp, dpe, cmd, phat, reg, settled_down, dt):
    """Stuck closed: well above the healthy plateau with the command settled."""
    observable_closed = cmd + P[_P_CLOSED_MARGIN] < P[_P_RELIEF]
    ev_closed = observable_closed and settled_down and abs(dp) > phat + P[_P_CLOSED_MARGIN]
    ctr_closed = reg and abs(dpe - phat) < 0.5 * P[_P_CLOSED_MARGIN]
    _hit(
        st,
        o + _V_S_CLOSED,
        ev_closed,
        ctr_closed and not ev_closed,
        P[_P_CLOSED_CONF],
        P[_P_CLEAR],
        dt,
    )


@njit(cache=True, inline="always")
def _drift(st, P, o, res, cmd, dt):
    """Offset estimate and two-sided CUSUM of the plateau residual res (drift), Pa."""
    st[o + _V_N_OFF] += 1.0
    wo = max(1.0 / st[o + _V_N_OFF], dt / P[_P_DRIFT_MEM])
    st[o + _V_OFF] += wo * (res - st[o + _V_OFF])
    h = P[_P_DRIFT_H]
    k = P[_P_DRIFT_K]
    st[o + _V_S_HI] = min(max(0.0, st[o + _V_S_HI] + (res - k) * dt), 2.0 * h)
    st[o + _V_S_LO] = min(max(0.0, st[o + _V_S_LO] + (-res - k) * dt), 2.0 * h)
    if st[o + _V_S_HI] >= h or st[o + _V_S_LO] >= h:
        st[o + _V_DRIFT] = 1.0
    elif st[o + _V_S_HI] <= 0.0 and st[o + _V_S_LO] <= 0.0:
        st[o + _V_DRIFT] = 0.0
    if cmd >= P[_P_MIN_OPEN] and abs(res) < k:
        st[o + _V_VERIFY] += dt


@njit(cache=True, inline="always")
def _lag_fit(st, P, o, dpe, x, t):
    """First-order lag after a set-point step: sums of the log-linear fit of the plateau."""
    ts = t - st[o + _V_T_STEP]
    if ts > P[_P_FIT_WIN]:
        st[o + _V_STEP] = 0.0
    elif ts > 0.0:
        # the set point in effect behind the measured plateau: dp minus the override the
        # measured dp and flow imply (eqs P25, P27 solved for p_set), so that the lag is not
        # biased by the override's dependence on the pressure level
        p_eff = dpe - _override(
            dpe, P[_P_AREA] * abs(x), P[_P_CD], P[_P_RHO], P[_P_AMIN], P[_P_AMAX], P[_P_PREG]
        )
        f = (p_eff - st[o + _V_P_NEW]) / (st[o + _V_P_OLD] - st[o + _V_P_NEW])
        if P[_P_F_LO] <= f <= P[_P_F_HI]:
            st[o + _V_STL] += ts * math.log(f)
            st[o + _V_STT] += ts * ts
            st[o + _V_N_LAG] += 1.0
        elif f < P[_P_F_LO]:
            st[o + _V_N_FAST] += 1.0


@njit(cache=True, inline="always")
def _regulating(st, P, o, dpe, cmd, phat, x, t, settled, dt):
    """Plateau statistics while regulating: gain, offset and drift, lag fit."""
    st[o + _V_ROW_REG] += 1.0
    if dpe < -0.5 * cmd:
        st[o + _V_WRONG] += dt  # wrong-sign plateau: chamber channels swapped?
        return
    st[o + _V_N_GAIN] += 1.0
    wg = max(1.0 / st[o + _V_N_GAIN], dt / P[_P_DRIFT_MEM])
    st[o + _V_GAIN] += wg * (dpe / cmd - st[o + _V_GAIN])
    small_override = phat - cmd <= max(P[_P_OVR_ABS], P[_P_OVR_FRAC] * cmd)
    # a chamber reconstructed from its partner is good for the plateau's shape, not its level:
    # the invariant behind it holds to a few bar per large excursion (35-45 deg), so no drift,
    # and no lag fit either: the fit reads the level's fraction of the way between the old and
    # the new plateau, which a few bar on a 20-60 bar step bias by 5-15 % and more near its
    # end (a stuck transmitter alone raised valve_left.sluggish in 4 of 6 pilot hours; the
    # valve's lag is then not observable until the transmitter is replaced)
    reconstructed = _reconstructed(st, o)
    if settled and small_override and not reconstructed:
        _drift(st, P, o, dpe - phat, cmd, dt)
    if st[o + _V_STEP] > 0.0 and not reconstructed:
        _lag_fit(st, P, o, dpe, x, t)


@njit(cache=True, inline="always")
def _valve_sample(st, P, v, t, dt, dp, cmd, good, x, th, motion_known):
    """One pressure sample of valve v: every fault's evidence (step 5).

    ``dp`` is the damper's p2 - p1 and ``cmd`` its held set point, Pa; ``good`` says both are
    usable; ``x`` is its stroke rate, m/s, ``th`` the stroke-rate threshold, m/s, and
    ``motion_known`` whether rate and angle are known.
    """
    o = _G_END + v * _V_N
    _block_stats(st, o, dp, cmd, good)
    if not good:
        return
    st[o + _V_ROW_DP] += dp
    st[o + _V_ROW_N] += 1.0
    _setpoint_change(st, P, o, cmd, t)
    settled = t - st[o + _V_T_CHANGE] >= P[_P_SETTLE] - 1e-12
    settled_down = t - st[o + _V_T_DOWN] >= P[_P_SETTLE] - 1e-12
    reg, sgn = _build_up(st, P, o, cmd, x, th, motion_known, dt)
    dpe = dp * sgn
    # the healthy plateau (never below cmd) matters only while regulating or above cmd
    phat = cmd
    if reg or abs(dp) > cmd + P[_P_CLOSED_MARGIN]:
        phat = _plateau(
            cmd, P[_P_AREA] * abs(x), P[_P_CD], P[_P_RHO], P[_P_AMIN], P[_P_AMAX], P[_P_PREG]
        )
    _stuck_open_motion(st, P, o, dp, dpe, cmd, reg, t, dt)
    _stuck_closed(st, P, o, dp, dpe, cmd, phat, reg, settled_down, dt)
    if reg:
        _regulating(st, P, o, dpe, cmd, phat, x, t, settled, dt)
    elif st[o + _V_STEP] > 0.0 and t - st[o + _V_T_STEP] > P[_P_FIT_WIN]:
        st[o + _V_STEP] = 0.0


@njit(cache=True, inline="always")
def _block_accumulate(st, raw_ok, use_angle, angle_known, gam):
    """Zero-rate block: count the sample, sum the raw rate, track the largest |gamma|."""
    st[_G_BLK_POS] += 1.0
    if raw_ok:
        st[_G_BLK_SUM] += st[_G_RATE]
        st[_G_BLK_CNT] += 1.0
    if use_angle:
        if angle_known:
            if abs(gam) > st[_G_BLK_ANG]:
                st[_G_BLK_ANG] = abs(gam)
            st[_G_BLK_ANG_SUM] += gam
        else:
            st[_G_BLK_ANG] = np.inf


@njit(cache=True, inline="always")
def _reset_evidence(st, o):
    """Forget a valve's fault evidence (a transmitter verdict: what was gathered from the
    faulty reading before it may be wrong); its set-point history and verification stay."""
    for slot in (
        _V_S_OPEN,
        _V_OPEN,
        _V_S_CLOSED,
        _V_CLOSED,
        _V_S_HI,
        _V_S_LO,
        _V_DRIFT,
        _V_OFF,
        _V_N_OFF,
        _V_GAIN,
        _V_N_GAIN,
        _V_STL,
        _V_STT,
        _V_N_LAG,
        _V_N_FAST,
        _V_STEP,
        _V_WRONG,
    ):
        st[o + slot] = 0.0


@njit(cache=True)
def _chamber_consistency(st, P, v, block, gam, travel):
    """Chamber consistency of damper v at a block end; returns (block inconsistent, new
    transmitter verdict).

    Between blocks the chamber means must change as V1 dp1 + V2 dp2 = 0 (the oil the piston
    or the valve moves leaves one chamber and enters the other; eqs P23-P26 with A1 = A2; the
    volumes at the block's mean angle ``gam``, rad; the mismatch allowed grows with the angle's
    change ``travel`` since the last block, rad). A change the partner does not mirror is a
    sensor's: a chamber whose 0.1 s of samples are bit-identical while its partner moved is
    **stuck** (a working transmitter's noise is 1.6 codes); otherwise the chamber that moved has
    **stepped**, and the steps it made against its partner add up to its **offset** estimate.
    """
    o = _G_END + v * _V_N
    full = st[o + _V_CH_N] == block
    m1 = st[o + _V_CH_SUM] / block
    m2 = st[o + _V_CH_SUM + 1] / block
    inconsistent = False
    new_verdict = False
    if full and st[o + _V_CH_PREV_OK] > 0.0:
        d1 = m1 - st[o + _V_CH_PREV]
        d2 = m2 - st[o + _V_CH_PREV + 1]
        change = max(abs(d1), abs(d2))
        if change >= P[_P_CH_MIN]:
            vol1, vol2 = _volumes(P, v, gam)
            mismatch = (vol1 * d1 + vol2 * d2) / (vol1 + vol2)
            flat1 = st[o + _V_CH_MAX] == st[o + _V_CH_MIN]
            flat2 = st[o + _V_CH_MAX + 1] == st[o + _V_CH_MIN + 1]
            allowed = P[_P_CH_RATIO] * change + P[_P_CH_TOL] + P[_P_CH_TRAVEL] * travel
            if abs(mismatch) > allowed:
                inconsistent = True
                if flat1 != flat2:
                    c = 0 if flat1 else 1
                    st[o + _V_TX_CLEAR + c] = 0.0
                    if st[o + _V_TX + c] != _TX_STUCK:
                        st[o + _V_TX + c] = _TX_STUCK
                        new_verdict = True
                        # from the pressure before this block (which the frozen reading still
                        # holds) plus the mirror of the partner's change since
                        vc = vol1 if c == 0 else vol2
                        vp = vol2 if c == 0 else vol1
                        prev_p = st[o + _V_CH_PREV + 1 - c]
                        if st[o + _V_TX + 1 - c] == _TX_OFFSET:
                            prev_p -= st[o + _V_TX_OFF + 1 - c]
                        st[o + _V_REC + c] = st[o + _V_CH_PREV + c] - vp / vc * (
                            st[o + _V_REC + 1 - c] - prev_p
                        )
                        st[o + _V_REC_OK + c] = 1.0
                elif not flat1 and not flat2:
                    j = 0 if abs(d1) >= abs(d2) else 1
                    dj = d1 if j == 0 else d2
                    dk = d2 if j == 0 else d1
                    vj = vol1 if j == 0 else vol2
                    vk = vol2 if j == 0 else vol1
                    st[o + _V_TX_OFF + j] += dj + vk / vj * dk  # the step beyond the mirror
                    big = abs(st[o + _V_TX_OFF + j]) >= P[_P_CH_OFFSET]
                    if big and st[o + _V_TX + j] == _TX_OK:
                        st[o + _V_TX + j] = _TX_OFFSET
                        new_verdict = True
                    elif not big and st[o + _V_TX + j] == _TX_OFFSET:
                        st[o + _V_TX + j] = _TX_OK  # stepped back
            else:
                for c in range(2):
                    moved = st[o + _V_CH_MAX + c] > st[o + _V_CH_MIN + c]
                    if st[o + _V_TX + c] == _TX_STUCK and moved:
                        st[o + _V_TX_CLEAR + c] += 1.0
                        if st[o + _V_TX_CLEAR + c] >= P[_P_CH_CLEAR]:
                            st[o + _V_TX + c] = _TX_OK  # it follows its partner again
                            st[o + _V_TX_CLEAR + c] = 0.0
    st[o + _V_CH_PREV] = m1
    st[o + _V_CH_PREV + 1] = m2
    st[o + _V_CH_PREV_OK] = 1.0 if full else 0.0
    return inconsistent, new_verdict


@njit(cache=True)
def _block_symmetry(st, P, block, use_angle, excluded):
    """Left/right symmetry at a block end (stuck-open path without joint motion).

    With both valves shut, the joint's motion strokes both dampers by nearly equal amounts
    (arms within about 25 % for |gamma| < 10 deg, spec [E7.2]), so the block means of dp change
    by mirrored amounts. A damper whose mean does not move while the other's does, and which
    holds no pressure, has a valve that lets the oil through.

    The other damper's change counts only while it *builds* pressure (its mean moves away from
    zero). A valve that sticks open while its damper holds pressure lets that pressure go at
    once: then the faulty damper's own mean falls by several bar while the healthy one's barely
    moves, which would otherwise convict the healthy valve (the demo's bus-1 at 240 s, a held
    4.4 bar released).

    A damper marked in ``excluded`` (a suspect transmitter, or chambers that did not change
    consistently in this block) is neither judged nor a witness: a transmitter's step of 10 bar
    looked like the other damper not following (the pressure-offset case of issue 11).
    """
    dt_blk = block / P[_P_FP]
    full = st[_G_END + _V_BLK_N] == block and st[_G_END + _V_N + _V_BLK_N] == block
    means = np.empty(2)
    for v in range(2):
        o = _G_END + v * _V_N
        means[v] = st[o + _V_BLK_SUM] / block if full else 0.0
    usable = (
        full
        and use_angle
        and st[_G_BLK_ANG] <= P[_P_SYM_ANGLE]
        and st[_G_END + _V_PREV_OK] > 0.0
        and st[_G_END + _V_N + _V_PREV_OK] > 0.0
        and not excluded[0]
        and not excluded[1]
    )
    for v in range(2):
        o = _G_END + v * _V_N
        ow = _G_END + (1 - v) * _V_N
        ev = False
        ctr = False
        if (
            usable
            and st[o + _V_BLK_CMD] >= P[_P_MIN_OPEN]
            and st[ow + _V_BLK_CMD] >= P[_P_MIN_OPEN]
        ):
            c_self = means[v] - st[o + _V_PREV_MEAN]
            c_other = means[1 - v] - st[ow + _V_PREV_MEAN]
            builds = abs(means[1 - v]) > abs(st[ow + _V_PREV_MEAN])
            if abs(c_other) >= P[_P_SYM_MIN] and builds:
                if (
                    abs(c_self) <= P[_P_SYM_RATIO] * abs(c_other)
                    and st[o + _V_BLK_ABS] < P[_P_OPEN_FRAC] * st[o + _V_BLK_FLOOR]
                ):
                    ev = True
                elif c_self * c_other < 0.0 and abs(c_self) >= 0.5 * abs(c_other):
                    ctr = True
        _hit(st, o + _V_S_OPEN, ev, ctr, P[_P_OPEN_CONF], P[_P_CLEAR], dt_blk)
        if ctr and st[o + _V_S_OPEN] <= 0.0:
            st[o + _V_VERIFY] += dt_blk  # mirrored elastic pressure: the valve holds oil
    for v in range(2):
        o = _G_END + v * _V_N
        st[o + _V_PREV_MEAN] = means[v]
        st[o + _V_PREV_OK] = 1.0 if full and not excluded[v] else 0.0


@njit(cache=True, inline="always")
def _block_quiet(st, P, block):
    """Whether the block just completed is a zero-rate block: both valves shut, pressures
    steady, every rate sample valid (and bias learning on)."""
    quiet = st[_G_BLK_BAD] == 0.0 and st[_G_BLK_CNT] == block and P[_P_USE_BIAS] > 0.0
    for v in range(2):
        o = _G_END + v * _V_N
        c = st[o + _V_BLK_CMD]
        if not (
            c >= P[_P_QUIET_MIN]
            and st[o + _V_BLK_ABS] <= P[_P_CLOSED_FRAC] * c
            and st[o + _V_BLK_MAX] - st[o + _V_BLK_MIN] <= P[_P_QUIET]
        ):
            quiet = False
    return quiet


@njit(cache=True, inline="always")
def _block_reset(st):
    """Start the next block's statistics."""
    for v in range(2):
        o = _G_END + v * _V_N
        st[o + _V_BLK_MIN] = np.inf
        st[o + _V_BLK_MAX] = -np.inf
        st[o + _V_BLK_ABS] = 0.0
        st[o + _V_BLK_CMD] = np.inf
        st[o + _V_BLK_SUM] = 0.0
        st[o + _V_BLK_N] = 0.0
        st[o + _V_BLK_FLOOR] = np.inf
        for c in range(2):
            st[o + _V_CH_SUM + c] = 0.0
            st[o + _V_CH_MIN + c] = np.inf
            st[o + _V_CH_MAX + c] = -np.inf
            st[o + _V_CH_MISSP + c] = st[o + _V_CH_MISS + c]
            st[o + _V_CH_MISS + c] = 0.0
        st[o + _V_CH_N] = 0.0
    st[_G_BLK_ANG] = 0.0
    st[_G_BLK_ANG_SUM] = 0.0


@njit(cache=True, inline="always")
def _learn_bias(st, P, sig_b):
    """Take a quiet block's mean rate into the bias estimate, if it passes the gate."""
    m = st[_G_BLK_SUM] / st[_G_BLK_CNT]
    if abs(m - st[_G_BIAS]) <= P[_P_GATE] + 3.0 * sig_b:
        st[_G_NB] += 1.0
        wb = max(1.0 / st[_G_NB], 1.0 / P[_P_MEM])
        st[_G_BIAS] += wb * (m - st[_G_BIAS])


@njit(cache=True, inline="always")
def _block_end(st, P, block, use_angle, sig_b, excluded):
    """At a block end: each damper's chamber consistency (with the angle known), left/right
    symmetry without the dampers it excludes, then the zero-rate test (both valves shut,
    pressures steady) that teaches the rate bias (step 2)."""
    angle_ok = use_angle and st[_G_BLK_ANG] <= P[_P_CH_ANGLE]
    gam = st[_G_BLK_ANG_SUM] / block if angle_ok else 0.0
    judged = angle_ok and st[_G_ANG_PREV_OK] > 0.0
    travel = abs(gam - st[_G_ANG_PREV])
    st[_G_ANG_PREV] = gam
    st[_G_ANG_PREV_OK] = 1.0 if angle_ok else 0.0
    for v in range(2):
        o = _G_END + v * _V_N
        inconsistent = False
        if judged:
            inconsistent, new_verdict = _chamber_consistency(st, P, v, block, gam, travel)
            if new_verdict:
                _reset_evidence(st, o)
        else:  # the volumes need the angle, the change a previous block with it
            st[o + _V_CH_PREV] = st[o + _V_CH_SUM] / block
            st[o + _V_CH_PREV + 1] = st[o + _V_CH_SUM + 1] / block
            st[o + _V_CH_PREV_OK] = 1.0 if angle_ok and st[o + _V_CH_N] == block else 0.0
        excluded[v] = inconsistent or _suspect(st, o)
    _block_symmetry(st, P, block, use_angle, excluded)
    quiet = _block_quiet(st, P, block)
    _block_reset(st)
    if quiet:
        _learn_bias(st, P, sig_b)
    st[_G_BLK_POS] = 0.0
    st[_G_BLK_SUM] = 0.0
    st[_G_BLK_CNT] = 0.0
    st[_G_BLK_BAD] = 0.0


@njit(cache=True, inline="always")
def _verdict(st, P, o, cmd, cmd_ok):
    """State code of one valve from its evidence; returns (code, time constant s, verified)."""
    n_lag = st[o + _V_N_LAG]
    tau = math.nan
    if n_lag >= P[_P_TAU_N] and st[o + _V_STL] < 0.0:
        tau = -st[o + _V_STT] / st[o + _V_STL]
    elif st[o + _V_N_FAST] >= P[_P_TAU_N]:
        tau = 0.0
    sluggish = n_lag >= P[_P_TAU_N] and tau >= P[_P_TAU_TH]
    verified = st[o + _V_VERIFY] >= P[_P_VERIFY] - 1e-12
    # no withholding on a suspect transmitter: its evidence was dropped at the verdict
    # (_reset_evidence), and what has been gathered since comes from the corrected or the
    # reconstructed chamber, which shows a stuck-open valve as well as a healthy one (a valve
    # stuck open together with a transmitter fault must still be flagged: loss of damping)
    if st[o + _V_OPEN] > 0.0:
        code = _OPEN
    elif st[o + _V_CLOSED] > 0.0:
        code = _CLOSED
    elif sluggish:
        code = _SLUGGISH
    elif st[o + _V_DRIFT] > 0.0:
        code = _DRIFT
    elif cmd_ok and cmd < P[_P_MIN_OPEN]:
        code = _NOT_OBS
    elif verified:
        code = _OK
    else:
        code = _UNKNOWN
    return code, tau, verified


@njit(cache=True, inline="always")
def _valve_row(st, P, o, cmd, cmd_ok, every, out):
    """Write one valve's output columns (``out``: shape (_N_OUT_V,)) and restart its row sums.

    Returns the state code.
    """
    code, tau, verified = _verdict(st, P, o, cmd, cmd_ok)
    nrow = st[o + _V_ROW_N]
    out[_O_STATE] = code
    out[_O_CMD] = cmd if cmd_ok else math.nan
    out[_O_DP] = st[o + _V_ROW_DP] / nrow if nrow > 0 else math.nan
    out[_O_GAIN] = st[o + _V_GAIN] if st[o + _V_N_GAIN] > 0 else math.nan
    out[_O_OFFSET] = st[o + _V_OFF] if st[o + _V_N_OFF] > 0 else math.nan
    out[_O_TAU] = tau
    out[_O_S_OPEN] = st[o + _V_S_OPEN]
    out[_O_S_CLOSED] = st[o + _V_S_CLOSED]
    out[_O_S_HI] = st[o + _V_S_HI]
    out[_O_S_LO] = st[o + _V_S_LO]
    out[_O_REG] = st[o + _V_ROW_REG] / every
    out[_O_WRONG] = st[o + _V_WRONG]
    out[_O_VERIFIED] = 1.0 if verified else 0.0
    for c in range(2):
        tx = st[o + _V_TX + c]
        if tx == _TX_OK and (st[o + _V_CH_MISS + c] > 0.0 or st[o + _V_CH_MISSP + c] > 0.0):
            tx = _TX_MISSING
        out[_O_TX + c] = tx
        out[_O_TX_OFF + c] = st[o + _V_TX_OFF + c]
    st[o + _V_ROW_DP] = 0.0
    st[o + _V_ROW_N] = 0.0
    st[o + _V_ROW_REG] = 0.0
    return code


@njit(cache=True, inline="always")
def _output_row(st, P, row, t_row, every, cmds, cmd_oks, gd, rate_ok, out_t, out_v, out_g):
    """Output row ``row`` at the end of an output period (time t_row), with the emergency."""
    emerg = False
    for v in range(2):
        code = _valve_row(st, P, _G_END + v * _V_N, cmds[v], cmd_oks[v] > 0.0, every, out_v[row, v])
        if code == _OPEN or (code == _CLOSED and P[_P_EMERG_CLOSED] > 0.0):
            emerg = True
    st[_G_EMERG] = 1.0 if emerg else 0.0
    out_t[row] = t_row
    out_g[row, _OG_EMERG] = st[_G_EMERG]
    out_g[row, _OG_RATE] = gd if rate_ok else math.nan
    out_g[row, _OG_BIAS] = st[_G_BIAS]
    out_g[row, _OG_BIAS_N] = st[_G_NB]


# =============================================================================================
# The sample loop
# =============================================================================================


@njit(cache=True)
def _run(st, P, n0, pres, pres_ok, held, out_t, out_v, out_g):
    """Process pressure samples n0 .. n0 + len - 1; returns the number of output rows written.

    Arguments, by group:

    * ``st`` (N_STATE,): the state carried between calls (slots ``_G_*``, ``_V_*``), updated in
      place; ``P`` (_N_PARAMS,): the parameter vector (``_P_*``);
    * the chunk: ``n0``, the pressure grid index of its first sample; ``pres`` (_N_PR, len),
      the absolute chamber pressures, Pa (rows ``_PR_*``), and ``pres_ok`` their validity;
    * ``held``: the slower streams as (values, valid, k0) tuples, in the order of their state
      slots :data:`.slots._G_HELD` (left set point, right set point, rate, angle, rate sigma;
      the angle may be empty without ``use_angle``, the rate sigma with the gyro rate). Every
      held stream must hold every sample with grid index <= floor(n f_aux / f_p) for the last
      n (the wrapper checks); its array starts at the stream's next unapplied index k0;
    * the output rows: ``out_t`` (rows,), ``out_v`` (rows, 2, _N_OUT_V), ``out_g``
      (rows, _N_OUT_G), with room for len // every + 2 rows.
    """
    fp = int(P[_P_FP])
    dt = 1.0 / fp
    every = int(P[_P_EVERY])
    block = int(P[_P_BLOCK])
    use_angle = P[_P_USE_ANGLE] > 0.0
    rows = 0
    dps = np.empty(2)
    oks = np.empty(2)
    cmds = np.empty(2)
    cmd_oks = np.empty(2)
    xd = np.empty(2)
    excluded = np.zeros(2, dtype=np.bool_)
    external = P[_P_USE_BIAS] == 0.0  # an external rate, with its sigma
    cmd_l, cmd_p, rate, ang, rate_sig = held
    fcmd = int(P[_P_F_CMD])
    frate = int(P[_P_F_RATE])
    fang = int(P[_P_F_ANG])
    for i in range(pres.shape[1]):
        n = n0 + i
        t = n * dt
        # -- zero-order hold of the slower streams onto the pressure grid
        _hold(st, _G_CMD_L, cmd_l[0], cmd_l[1], cmd_l[2], (n * fcmd) // fp)
        _hold(st, _G_CMD_P, cmd_p[0], cmd_p[1], cmd_p[2], (n * fcmd) // fp)
        _hold(st, _G_RATE, rate[0], rate[1], rate[2], (n * frate) // fp)
        if use_angle:
            _hold(st, _G_ANG, ang[0], ang[1], ang[2], (n * fang) // fp)
        if external:
            _hold(st, _G_RATE_SIG, rate_sig[0], rate_sig[1], rate_sig[2], (n * frate) // fp)
        # -- inputs at this sample: filtered rate, angle, pressures, commands
        raw_ok, rate_ok_now = _filter_rate(st, P)
        gd = st[_G_LP]
        gam = st[_G_ANG] if (use_angle and st[_G_ANG_OK] > 0.0) else 0.0
        angle_known = (not use_angle) or st[_G_ANG_OK] > 0.0
        _read_pressures(st, P, pres, pres_ok, i, gam, dps, oks)
        cmds[0] = st[_G_CMD_L]
        cmds[1] = st[_G_CMD_P]
        cmd_oks[0] = st[_G_CMD_L_OK]
        cmd_oks[1] = st[_G_CMD_P_OK]
        # -- motion: threshold raised by the bias uncertainty, stroke rates
        sig_b = _bias_sigma(st[_G_NB], P)
        sig_r = st[_G_RATE_SIG] if st[_G_RATE_SIG_OK] > 0.0 else 0.0
        # stroke-rate threshold, m/s: raised by the uncertainty of the bias, or of an external
        # rate (a fused rate from the primary alone is noisy)
        th = (P[_P_RATE_TH] + P[_P_KSIG] * sig_b + P[_P_KSIG_RATE] * sig_r) * P[_P_ARM0]
        _stroke_rates(P, gd, gam, th, xd)
        # -- each valve's evidence
        for v in range(2):
            _valve_sample(
                st,
                P,
                v,
                t,
                dt,
                dps[v],
                cmds[v],
                oks[v] > 0.0 and cmd_oks[v] > 0.0,
                xd[v],
                th,
                rate_ok_now and angle_known,
            )
        # -- zero-rate test and symmetry at block ends
        _block_accumulate(st, raw_ok, use_angle, angle_known, gam)
        if st[_G_BLK_POS] >= block:
            _block_end(st, P, block, use_angle, sig_b, excluded)
        # -- output row at the end of every output period
        st[_G_ROW_POS] += 1.0
        if st[_G_ROW_POS] >= every:
            _output_row(
                st,
                P,
                rows,
                (n + 1) * dt,
                every,
                cmds,
                cmd_oks,
                gd,
                rate_ok_now,
                out_t,
                out_v,
                out_g,
            )
            rows += 1
            st[_G_ROW_POS] = 0.0
    return rows
