"""Wear trend and remaining useful life (ISO 13374 prognostic-assessment block).

Method
------
The trend is a *local linear trend* Kalman filter over **usage** (operating time, s; not wall
clock): state ``[level, slope]`` with

    level_{k+1} = level_k + slope_k * du,   slope_{k+1} = slope_k + w,

where the slope follows a random walk of spectral density ``q`` (continuous white-noise
acceleration model, so ``Q = q [[du^3/3, du^2/2], [du^2/2, du]]``) and each indicator sample
measures the level with noise variance ``R``. With ``q = 0`` the filter is recursive least squares
on a straight line (a Bayesian linear regression); ``q > 0`` lets the trend bend and forgets old
data, which acts as a sliding horizon of length about ``(R / q)^(1/3)``. Robustness: innovations
are clipped at ``c`` innovation sigmas before the update (a Huber-type robust Kalman filter), so a
single outlier moves the trend by at most ``c`` sigmas while a genuine step is followed within a
few samples. The recursion is sequential by nature and runs in a numba kernel.

Remaining useful life. Extrapolating the posterior linear trend, the usage ``tau`` from now at
which it crosses a limit has the distribution (first-passage of the extrapolated line)

    P(T <= tau) = Phi( (r tau - g) / sqrt(P_LL + 2 tau P_Lb + tau^2 P_bb) ),

with ``g`` the gap from the level to the limit and ``r`` the slope, both taken in the wear
direction. Its quantiles follow in closed form from a quadratic in ``tau``. The probability of
*never* crossing is ``Phi(-r / sqrt(P_bb))``; the RUL is only reported when the slope is
significant, ``r / sqrt(P_bb) >= min_slope_z`` (with ``min_slope_z`` above the largest quantile's
z so every reported quantile is finite), after ``min_updates`` updates and when the median lies
within the prediction horizon (cap of ProgPy issue nasa/progpy#94, anchors note section 3.1) and
within ``max_extrapolation`` times the usage span the data cover.
Future wear-rate changes are not in the interval: it is the uncertainty of the current trend.

Evaluation follows ProgPy's alpha-lambda metric (anchors note sections 3.1 and (b): alpha = 0.2,
beta = 0.5). RUL is reported in hours of operation at the boundary (``*_h`` properties).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit
from scipy.special import ndtr, ndtri

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.signal.health import Direction
from articulation.units import S_PER_H

__all__ = [
    "RulEstimate",
    "TrendEstimate",
    "TrendParams",
    "TrendTracker",
    "alpha_lambda",
    "initial_trend_state",
    "remaining_useful_life",
    "rul_cdf",
    "track_trend",
]

# Layout of the trend filter's state vector (plain float64 array, also the checkpoint form).
_INIT, _LEVEL, _SLOPE, _P_LL, _P_LB, _P_BB, _LAST_U, _N_UPD, _FIRST_U = range(9)
_STATE_LEN = 9


@dataclass(frozen=True, slots=True)
class TrendParams:
    """Tuning of the level + slope trend filter.

    Parameters
    ----------
    measurement_std : float
        Standard deviation of one indicator sample about the true level, indicator unit (> 0).
        Take it from the baseline scale.
    slope_noise_density : float
        Spectral density q of the slope random walk, (indicator unit / s)^2 / s of usage (>= 0).
        0 fits one straight line to all data since the (re)start.
    initial_slope_std : float
        Prior standard deviation of the slope, indicator unit / s of usage (> 0); make it large
        compared with any credible wear rate (a nearly diffuse prior).
    innovation_clip : float
        Innovations are clipped at this many innovation sigmas (> 0; ``math.inf`` disables).
    """

    measurement_std: float
    slope_noise_density: float
    initial_slope_std: float
    innovation_clip: float = 3.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.measurement_std) and self.measurement_std > 0.0):
            raise ParameterError(
                f"measurement_std must be finite and > 0, was {self.measurement_std!r}"
            )
        if not (math.isfinite(self.slope_noise_density) and self.slope_noise_density >= 0.0):
            raise ParameterError(
                f"slope_noise_density must be finite and >= 0, was {self.slope_noise_density!r}"
            )
        if not (math.isfinite(self.initial_slope_std) and self.initial_slope_std > 0.0):
            raise ParameterError(
                f"initial_slope_std must be finite and > 0, was {self.initial_slope_std!r}"
            )
        if not self.innovation_clip > 0.0:
            raise ParameterError(f"innovation_clip must be > 0, was {self.innovation_clip!r}")


@dataclass(frozen=True, slots=True)
class TrendEstimate:
    """Posterior trend at each sample (time-major).

    Attributes
    ----------
    usage_s : numpy.ndarray, shape (n,)
        Usage (operating time) of each sample, s.
    level : numpy.ndarray, shape (n,)
        Filtered level, indicator unit (NaN before the first valid sample). At invalid samples
        it is the prediction to that usage (the filter state is not changed by them).
    slope : numpy.ndarray, shape (n,)
        Filtered slope, indicator unit / s of usage.
    covariance : numpy.ndarray, shape (n, 2, 2)
        Covariance of ``[level, slope]``.
    n_updates : numpy.ndarray of int, shape (n,)
        Number of measurement updates since the (re)start, up to and including the sample.
    span_s : numpy.ndarray, shape (n,)
        Usage covered by the data so far: sample usage minus the first update's usage, s
        (NaN before the first update).
    """

    usage_s: np.ndarray
    level: np.ndarray
    slope: np.ndarray
    covariance: np.ndarray
    n_updates: np.ndarray
    span_s: np.ndarray

    def __len__(self) -> int:
        return int(self.usage_s.shape[0])


@dataclass(frozen=True, slots=True)
class RulEstimate:
    """Remaining useful life to one limit at each sample (time-major).

    Attributes
    ----------
    reported : numpy.ndarray of bool, shape (n,)
        True where a RUL is given: the limit is already reached, or the trend is significant and
        its median crossing lies within the horizon.
    reached : numpy.ndarray of bool, shape (n,)
        True where the filtered level is at or beyond the limit (RUL 0).
    slope_z : numpy.ndarray, shape (n,)
        Slope in the wear direction divided by its standard deviation.
    p05_s, p50_s, p95_s : numpy.ndarray, shape (n,)
        5 %, 50 % and 95 % quantiles of the RUL, s of usage; NaN where not reported.
    """

    reported: np.ndarray
    reached: np.ndarray
    slope_z: np.ndarray
    p05_s: np.ndarray
    p50_s: np.ndarray
    p95_s: np.ndarray

    @property
    def p05_h(self) -> np.ndarray:
        """5 % quantile of the RUL, hours of operation."""
        return self.p05_s / S_PER_H

    @property
    def p50_h(self) -> np.ndarray:
        """Median RUL, hours of operation."""
        return self.p50_s / S_PER_H

    @property
    def p95_h(self) -> np.ndarray:
        """95 % quantile of the RUL, hours of operation."""
        return self.p95_s / S_PER_H


def initial_trend_state() -> np.ndarray:
    """State vector of a trend filter that has seen no data (shape (9,), float64)."""
    s = np.zeros(_STATE_LEN)
    s[_LAST_U] = -np.inf
    s[_FIRST_U] = np.nan
    return s


@njit(cache=True)
def _trend_kernel(u, y, valid, r, q, p_bb0, clip, state):  # pragma: no cover - compiled
    n = u.shape[0]
    level = np.empty(n)
    slope = np.empty(n)
    cov = np.empty((n, 2, 2))
    n_upd = np.empty(n, np.int64)
    span = np.empty(n)
    first_u = state[_FIRST_U]
    init = state[_INIT] > 0.5
    lv, sl = state[_LEVEL], state[_SLOPE]
    pll, plb, pbb = state[_P_LL], state[_P_LB], state[_P_BB]
    last_u, nu = state[_LAST_U], state[_N_UPD]
    for i in range(n):
        if init:
            # Predict to this sample's usage (constant-slope motion, white-noise acceleration).
            du = u[i] - last_u
            lv_p = lv + sl * du
            pll_p = pll + 2.0 * du * plb + du * du * pbb + q * du * du * du / 3.0
            plb_p = plb + du * pbb + q * du * du / 2.0
            pbb_p = pbb + q * du
        else:
            lv_p = sl_p = pll_p = plb_p = pbb_p = np.nan
        sl_p = sl
        if valid[i]:
            if not init:
                init = True
                first_u = u[i]
                lv, sl, pll, plb, pbb = y[i], 0.0, r, 0.0, p_bb0
            else:
                s_inn = pll_p + r
                lim = clip * np.sqrt(s_inn)
                inn = min(max(y[i] - lv_p, -lim), lim)
                k_l = pll_p / s_inn
                k_b = plb_p / s_inn
                lv = lv_p + k_l * inn
                sl = sl_p + k_b * inn
                # (I - K H) P_prior, written out so it stays symmetric by construction.
                pll, plb, pbb = pll_p * (1.0 - k_l), plb_p * (1.0 - k_l), pbb_p - k_b * plb_p
            last_u = u[i]
            nu += 1.0
            level[i], slope[i] = lv, sl
            cov[i, 0, 0], cov[i, 0, 1], cov[i, 1, 0], cov[i, 1, 1] = pll, plb, plb, pbb
        else:
            level[i], slope[i] = lv_p, sl_p if init else np.nan
            cov[i, 0, 0], cov[i, 0, 1], cov[i, 1, 0], cov[i, 1, 1] = pll_p, plb_p, plb_p, pbb_p
        n_upd[i] = int(nu)
        span[i] = u[i] - first_u
    out = state.copy()
    out[_FIRST_U] = first_u
    out[_INIT] = 1.0 if init else 0.0
    out[_LEVEL], out[_SLOPE] = lv, sl
    out[_P_LL], out[_P_LB], out[_P_BB] = pll, plb, pbb
    out[_LAST_U], out[_N_UPD] = last_u, nu
    return level, slope, cov, n_upd, span, out


def track_trend(
    usage_s: npt.ArrayLike,
    values: npt.ArrayLike,
    valid: npt.ArrayLike,
    params: TrendParams,
    state: np.ndarray | None = None,
) -> tuple[TrendEstimate, np.ndarray]:
    """Run the trend filter over a chunk (pure: returns a new state, never mutates inputs).

    Parameters
    ----------
    usage_s : array_like, shape (n,)
        Usage (cumulative operating time) of each sample, s, non-decreasing and not before the
        state's last update.
    values : array_like, shape (n,)
        Indicator samples, indicator unit.
    valid : array_like of bool, shape (n,)
        Validity flags; non-finite values are treated as invalid.
    params : TrendParams
        Filter tuning.
    state : numpy.ndarray, shape (9,), optional
        State from a previous call (default: :func:`initial_trend_state`).

    Returns
    -------
    estimate : TrendEstimate
        Trend at each sample.
    state : numpy.ndarray, shape (9,)
        State after the chunk.
    """
    u = np.asarray(usage_s, dtype=float)
    y = np.asarray(values, dtype=float)
    ok = np.asarray(valid)
    if u.ndim != 1 or u.shape != y.shape or u.shape != ok.shape:
        raise DimensionError(
            f"usage_s, values and valid must be 1-D of one length, were {u.shape}, {y.shape}, "
            f"{ok.shape}"
        )
    if ok.dtype != bool:
        raise DataError(f"valid must be boolean, had dtype {ok.dtype}")
    st = initial_trend_state() if state is None else np.asarray(state, dtype=float)
    if st.shape != (_STATE_LEN,):
        raise DimensionError(f"state must have shape ({_STATE_LEN},), had {st.shape}")
    if u.size:
        if not np.all(np.isfinite(u)):
            raise DataError("usage_s must be finite")
        if np.any(np.diff(u) < 0.0) or u[0] < st[_LAST_U]:
            raise DataError(
                f"usage_s must be non-decreasing across calls (last update at {st[_LAST_U]!r} s)"
            )
    ok = ok & np.isfinite(y)
    level, slope, cov, n_upd, span, new_state = _trend_kernel(
        u,
        y,
        ok,
        params.measurement_std**2,
        params.slope_noise_density,
        params.initial_slope_std**2,
        params.innovation_clip,
        st,
    )
    return TrendEstimate(u.copy(), level, slope, cov, n_upd, span), new_state


def _gap_rate(trend: TrendEstimate, limit, direction: Direction):
    s = Direction(direction).sign
    lim = np.broadcast_to(np.asarray(limit, dtype=float), trend.level.shape)
    gap = s * (lim - trend.level)
    rate = s * trend.slope
    # cov(s L, s b) = s^2 cov(L, b) = cov(L, b): the sign flip leaves the covariance unchanged.
    cov = trend.covariance
    return gap, rate, cov[:, 0, 0], cov[:, 0, 1], cov[:, 1, 1]


def rul_cdf(
    trend: TrendEstimate, limit: npt.ArrayLike, direction: Direction, tau_s: npt.ArrayLike
) -> np.ndarray:
    """P(RUL <= tau) of the extrapolated linear trend (module docstring).

    Parameters
    ----------
    trend : TrendEstimate
        Trend at n samples.
    limit : float or array_like, shape (n,)
        Limit, indicator unit.
    direction : Direction
        Wear direction.
    tau_s : float or array_like, shape (n,)
        Usage ahead of each sample, s (>= 0).

    Returns
    -------
    numpy.ndarray, shape (n,)
        Probability in [0, 1] (NaN where the trend is undefined).
    """
    gap, rate, pll, plb, pbb = _gap_rate(trend, limit, direction)
    tau = np.broadcast_to(np.asarray(tau_s, dtype=float), gap.shape)
    var = np.maximum(pll + 2.0 * tau * plb + tau * tau * pbb, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = (rate * tau - gap) / np.sqrt(var)
    return ndtr(z)


def remaining_useful_life(
    trend: TrendEstimate,
    limit: npt.ArrayLike,
    direction: Direction,
    *,
    min_slope_z: float = 3.0,
    min_updates: int = 10,
    horizon_s: float = math.inf,
    max_extrapolation: float = 10.0,
) -> RulEstimate:
    """RUL quantiles to a limit from the trend at each sample (module docstring).

    Parameters
    ----------
    trend : TrendEstimate
        Trend at n samples.
    limit : float or array_like, shape (n,)
        Limit (e.g. the action or stop threshold), indicator unit; NaN gives no RUL.
    direction : Direction
        Wear direction.
    min_slope_z : float
        Significance needed to report: slope / std(slope) in the wear direction; must exceed
        the 95 % z (1.645) so the 95 % quantile is finite.
    min_updates : int
        Fewest measurement updates before a RUL is reported (>= 2).
    horizon_s : float
        Prediction horizon, s of usage (> 0): a median beyond it is not reported.
    max_extrapolation : float
        A median beyond this multiple of the usage span covered by the data is not reported
        (> 0): a straight line fitted over S hours says little about the wear 10 S ahead, and
        this is what keeps chance slopes of a flat indicator from producing a RUL.

    Returns
    -------
    RulEstimate
    """
    z95 = float(ndtri(0.95))
    if not min_slope_z > z95:
        raise ParameterError(f"min_slope_z must exceed {z95:.4f}, was {min_slope_z!r}")
    if int(min_updates) != min_updates or min_updates < 2:
        raise ParameterError(f"min_updates must be an integer >= 2, was {min_updates!r}")
    if not horizon_s > 0.0:
        raise ParameterError(f"horizon_s must be > 0, was {horizon_s!r}")
    if not max_extrapolation > 0.0:
        raise ParameterError(f"max_extrapolation must be > 0, was {max_extrapolation!r}")
    gap, rate, pll, plb, pbb = _gap_rate(trend, limit, direction)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope_z = rate / np.sqrt(pbb)
        reached = gap <= 0.0
        significant = (slope_z >= min_slope_z) & (trend.n_updates >= min_updates) & ~reached
        q = {}
        for name, p in (("p05", 0.05), ("p50", 0.5), ("p95", 0.95)):
            zq = ndtri(p)
            # (r tau - g)^2 = z^2 (P_LL + 2 tau P_Lb + tau^2 P_bb), root on the side of sign(z).
            a = rate * rate - zq * zq * pbb
            b = -2.0 * (rate * gap + zq * zq * plb)
            c = gap * gap - zq * zq * pll
            disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
            root = (-b + np.sign(zq) * disc) / (2.0 * a) if zq != 0.0 else gap / rate
            q[name] = np.maximum(root, 0.0)
    with np.errstate(invalid="ignore"):
        in_reach = (q["p50"] <= horizon_s) & (q["p50"] <= max_extrapolation * trend.span_s)
    reported = reached | (significant & in_reach)
    out = {}
    for name, v in q.items():
        out[name] = np.where(reached, 0.0, np.where(reported, v, np.nan))
    return RulEstimate(
        reported, reached, slope_z, out["p05"] + 0.0, out["p50"] + 0.0, out["p95"] + 0.0
    )


def alpha_lambda(
    usage_s: npt.ArrayLike, rul_s: npt.ArrayLike, eol_usage_s: float, alpha: float = 0.2
) -> np.ndarray:
    """ProgPy alpha-lambda accuracy of point RUL predictions (median form).

    Parameters
    ----------
    usage_s : array_like, shape (n,)
        Usage at which each prediction was made, s.
    rul_s : array_like, shape (n,)
        Predicted RUL (e.g. the median), s of usage; NaN counts as a miss.
    eol_usage_s : float
        True usage at end of life (limit crossing), s.
    alpha : float
        Relative accuracy bound in (0, 1): the prediction must lie within
        ``(1 +/- alpha) x`` the true RUL.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
    """
    if not 0.0 < alpha < 1.0:
        raise ParameterError(f"alpha must be in (0, 1), was {alpha!r}")
    u = np.asarray(usage_s, dtype=float)
    rul = np.asarray(rul_s, dtype=float)
    truth = eol_usage_s - u
    with np.errstate(invalid="ignore"):
        return np.abs(rul - truth) <= alpha * truth


class TrendTracker:
    """Stateful wrapper of :func:`track_trend` for one indicator; chunk-invariant (bit-exact)
    and checkpointable (:meth:`state_dict` / :meth:`from_state_dict`).

    Parameters
    ----------
    params : TrendParams
        Filter tuning.
    """

    def __init__(self, params: TrendParams) -> None:
        self.params = params
        self._state = initial_trend_state()

    def process(
        self, usage_s: npt.ArrayLike, values: npt.ArrayLike, valid: npt.ArrayLike
    ) -> TrendEstimate:
        """Feed a chunk and return the trend at each of its samples.

        Parameters
        ----------
        usage_s : array_like, shape (n,)
            Usage of each sample, s (its own time axis: no origin needed), non-decreasing
            across calls.
        values : array_like, shape (n,)
            Indicator samples, indicator unit.
        valid : array_like of bool, shape (n,)

        Returns
        -------
        TrendEstimate
            See :func:`track_trend`.
        """
        est, self._state = track_trend(usage_s, values, valid, self.params, self._state)
        return est

    def restarted(self) -> TrendTracker:
        """A tracker with the same tuning that has forgotten the trend (after a part change);
        usage may restart from any value."""
        return TrendTracker(self.params)

    @property
    def n_updates(self) -> int:
        """Measurement updates since the start (or the restart)."""
        return int(self._state[_N_UPD])

    def state_dict(self) -> dict:
        """Plain-data snapshot: ``{"state": ndarray (9,)}``."""
        return {"state": self._state.copy()}

    @classmethod
    def from_state_dict(cls, d: Mapping, params: TrendParams) -> TrendTracker:
        """Build a tracker and restore a snapshot taken by :meth:`state_dict` into it."""
        st = np.asarray(d["state"], dtype=float)
        if st.shape != (_STATE_LEN,):
            raise DimensionError(f"state must have shape ({_STATE_LEN},), had {st.shape}")
        t = cls(params)
        t._state = st.copy()
        return t
