"""Codes and layouts of the valve diagnostics: what each number in the kernel's arrays means.

The integer state codes (equal to :class:`.output.ValveState`, checked by the tests), the
parameter vector (``_P_*``, packed by :meth:`.params.ValveDiagnosticsParams.as_vector`), the
slots of the state array carried between calls (``_G_*`` global, ``_V_*`` per valve, the block
of valve v starting at ``_G_END + v * _V_N``; :func:`_initial_state` is a fresh monitor's), the
rows of the pressure chunk (``_PR_*``) and the output columns (``_O_*`` per valve, ``_OG_*``
global).

The state array is what a checkpoint stores (``ValveMonitor.state_dict``, version 1): its
layout is part of the checkpoint format. The parameter vector is rebuilt from the parameters
and not stored.

The compiled kernel (:mod:`.kernel`) reads these as globals, and numba's cache freezes their
values while it is invalidated only by edits of kernel.py: :func:`fingerprint` is what the
kernel checks at import so that a change here cannot run with code compiled for the old values.
"""

import hashlib

import numpy as np

# Codes of ValveState repeated as plain ints for the compiled kernel.
_UNKNOWN, _OK, _NOT_OBS, _OPEN, _CLOSED, _SLUGGISH, _DRIFT = range(7)

# Parameter vector (ValveDiagnosticsParams.as_vector).
(
    _P_A,
    _P_B,
    _P_BETA0,
    _P_ARM0,
    _P_AREA,
    _P_KX,
    _P_CD,
    _P_RHO,
    _P_AMIN,
    _P_AMAX,
    _P_PREG,
    _P_RELIEF,
    _P_FP,
    _P_LP_ALPHA,
    _P_RATE_TH,
    _P_MARGIN,
    _P_BLOCK,
    _P_SIG0,
    _P_GATE,
    _P_MEM,
    _P_QUIET,
    _P_QUIET_MIN,
    _P_CLOSED_FRAC,
    _P_KSIG,
    _P_USE_BIAS,
    _P_MIN_OPEN,
    _P_OPEN_FRAC,
    _P_SYM_ANGLE,
    _P_SYM_MIN,
    _P_SYM_RATIO,
    _P_OPEN_CONF,
    _P_CLEAR,
    _P_CLOSED_MARGIN,
    _P_SETTLE,
    _P_CLOSED_CONF,
    _P_DRIFT_K,
    _P_DRIFT_H,
    _P_DRIFT_MEM,
    _P_OVR_ABS,
    _P_OVR_FRAC,
    _P_STEP_MIN,
    _P_FIT_WIN,
    _P_F_LO,
    _P_F_HI,
    _P_TAU_TH,
    _P_TAU_N,
    _P_VERIFY,
    _P_EMERG_CLOSED,
    _P_EVERY,
    _P_SLOW_TAU,
    _P_SIG_BLK,
    _P_P_LO,
    _P_P_HI,
    # grid rates of the held streams (set points, rate, angle), Hz, and use_angle (0 or 1)
    _P_F_CMD,
    _P_F_RATE,
    _P_F_ANG,
    _P_USE_ANGLE,
    _N_PARAMS,
) = range(58)

# Global state slots. A held stream has three consecutive slots: value, valid (0/1), next grid
# index to apply (-1 before its first block). L and P are the left and the right damper
# (articulation.layout).
(
    _G_LP,
    _G_LP_INIT,
    _G_BIAS,
    _G_NB,
    _G_BLK_SUM,
    _G_BLK_CNT,
    _G_BLK_BAD,
    _G_BLK_POS,
    _G_CMD_L,
    _G_CMD_L_OK,
    _G_CMD_L_NEXT,
    _G_CMD_P,
    _G_CMD_P_OK,
    _G_CMD_P_NEXT,
    _G_RATE,
    _G_RATE_OK,
    _G_RATE_NEXT,
    _G_ANG,
    _G_ANG_OK,
    _G_ANG_NEXT,
    _G_ROW_POS,
    _G_EMERG,
    _G_BLK_ANG,
    _G_END,
) = range(24)
#: State slots of the held streams, in the order of the kernel's ``held`` tuple.
_G_HELD = (_G_CMD_L, _G_CMD_P, _G_RATE, _G_ANG)
# Per-valve state slots (offset _G_END + valve * _V_N).
(
    _V_PLAY,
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
    _V_T_STEP,
    _V_P_OLD,
    _V_P_NEW,
    _V_LAST_CMD,
    _V_HAS_CMD,
    _V_T_CHANGE,
    _V_T_DOWN,
    _V_VERIFY,
    _V_WRONG,
    _V_BLK_MIN,
    _V_BLK_MAX,
    _V_BLK_ABS,
    _V_BLK_CMD,
    _V_ROW_DP,
    _V_ROW_N,
    _V_ROW_REG,
    _V_T_UP,
    _V_P_BASE,
    _V_BLK_SUM,
    _V_BLK_N,
    _V_BLK_FLOOR,
    _V_PREV_MEAN,
    _V_PREV_OK,
    _V_N,
) = range(41)
N_STATE = _G_END + 2 * _V_N

# Rows of the pressure chunk: chamber 1 and 2 of the left damper, then of the right; the row of
# chamber k of valve v is _PR_PER_VALVE * v + _PR_CHAMBER1 (k = 1) or _PR_CHAMBER2 (k = 2).
_PR_CHAMBER1, _PR_CHAMBER2, _PR_PER_VALVE = 0, 1, 2
_N_PR = 2 * _PR_PER_VALVE

# Per-valve output columns.
(
    _O_STATE,
    _O_CMD,
    _O_DP,
    _O_GAIN,
    _O_OFFSET,
    _O_TAU,
    _O_S_OPEN,
    _O_S_CLOSED,
    _O_S_HI,
    _O_S_LO,
    _O_REG,
    _O_WRONG,
    _O_VERIFIED,
    _N_OUT_V,
) = range(14)
# Global output columns.
_OG_EMERG, _OG_RATE, _OG_BIAS, _OG_BIAS_N, _N_OUT_G = range(5)


def _initial_state() -> np.ndarray:
    """The kernel state of a fresh monitor, shape (N_STATE,)."""
    s = np.zeros(N_STATE)
    for v in range(2):
        o = _G_END + v * _V_N
        s[o + _V_BLK_MIN] = np.inf
        s[o + _V_BLK_MAX] = -np.inf
        s[o + _V_BLK_CMD] = np.inf
        s[o + _V_T_CHANGE] = -np.inf
        s[o + _V_T_DOWN] = -np.inf
        s[o + _V_T_UP] = -np.inf
        s[o + _V_BLK_FLOOR] = np.inf
    s[[_G_CMD_L_NEXT, _G_CMD_P_NEXT, _G_RATE_NEXT, _G_ANG_NEXT]] = -1.0  # set by the first block
    return s


def fingerprint() -> str:
    """Digest of every constant of this module (name and value), 16 hex digits.

    :mod:`.kernel` compares it at import with the digest it was written for.
    """
    constants = sorted(
        (name, value)
        for name, value in globals().items()
        if name.lstrip("_")[:1].isupper() and isinstance(value, int | float | str | tuple)
    )
    return hashlib.sha256(repr(constants).encode()).hexdigest()[:16]
