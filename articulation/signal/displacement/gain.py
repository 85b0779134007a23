"""Pair gain calibration: the gain ratio ``k = g_B/g_A`` from common-mode motion.

Research note ``sensors-and-estimation.md`` sections 2.1 and 2.5: in a band where the member
does not deflect, sensor B is sensor A times ``k``; ``k`` is the least-squares slope of B on A
there, combined with a prior. :func:`gain_ratio_from_sums` is the estimate from regression sums
(the estimator accumulates them with exponential forgetting); :func:`pair_gain_ratio` the batch
form over a whole record.
"""

import numpy as np
import numpy.typing as npt
from scipy import signal

from articulation.errors import DimensionError
from articulation.signal import bands
from articulation.signal.displacement.steady_state import _steady_state_zi


def gain_ratio_from_sums(
    s_aa: npt.ArrayLike,
    s_ab: npt.ArrayLike,
    s_bb: npt.ArrayLike,
    effective_count: npt.ArrayLike,
    cm_bandwidth_hz: float,
    fs_hz: float,
    prior_sigma: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Pair gain ratio ``k = g_B/g_A`` and its 1-σ from (weighted) regression sums.

    Least-squares slope of B on A through the origin, ``k̂ = Σab/Σaa`` (research note section 2.5:
    calibrate the pair gains in service on common-mode motion), combined with the prior
    ``k ~ N(1, prior_sigma²)``. The slope variance is ``Σr²/(Σa²·N_ind)``, with
    ``Σr² = Σb² - k̂·Σab`` the residual sum and ``N_ind = effective_count·min(1, 2·B/fs)`` the
    number of independent samples of a signal band-limited to ``B`` (the regression runs on
    band-passed data, so neighbouring samples are correlated).

    Parameters
    ----------
    s_aa, s_ab, s_bb : array_like
        Weighted sums of ``a²``, ``a·b``, ``b²`` of the band-passed pair, (m/s²)², broadcastable.
    effective_count : array_like
        ``(Σw)²/Σw²`` of the sample weights, samples, broadcastable (0 for no data).
    cm_bandwidth_hz : float
        Width of the regression band, Hz.
    fs_hz : float
        Sample rate of the regression data, Hz.
    prior_sigma : float
        1-σ of the prior on ``k``, dimensionless.

    Returns
    -------
    k : numpy.ndarray
        Posterior mean gain ratio, dimensionless, broadcast shape.
    sigma : numpy.ndarray
        Posterior 1-σ, dimensionless (0 for a noiseless fit).
    """
    s_aa, s_ab, s_bb, effective = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (s_aa, s_ab, s_bb, effective_count))
    )
    has_data = (s_aa > 0.0) & (effective > 0.0)
    k_hat = np.divide(s_ab, s_aa, out=np.ones(s_aa.shape), where=has_data)
    residual = np.maximum(s_bb - k_hat * s_ab, 0.0)
    independent = effective * min(1.0, 2.0 * cm_bandwidth_hz / fs_hz)
    # Fisher information of the slope, Σa²·N_ind/Σr² (infinite for a noiseless fit).
    info = np.divide(
        s_aa * independent, residual, out=np.full(s_aa.shape, np.inf), where=residual > 0.0
    )
    info = np.where(has_data, info, 0.0)
    exact = np.isinf(info)
    prior_precision = 1.0 / prior_sigma**2
    precision = prior_precision + np.where(exact, 0.0, info)
    k = np.where(exact, k_hat, (prior_precision + np.where(exact, 0.0, info) * k_hat) / precision)
    sigma = np.where(exact, 0.0, 1.0 / np.sqrt(precision))
    return k, sigma


def pair_gain_ratio(
    acc_a_mps2: npt.ArrayLike,
    acc_b_mps2: npt.ArrayLike,
    fs_hz: float,
    band_hz: tuple[float, float] = (0.1, 3.0),
    orders: tuple[int, int] = (1, 4),
    prior_sigma: float = 0.05,
) -> tuple[np.ndarray, np.ndarray]:
    """Batch estimate of the pair gain ratio ``g_B/g_A`` from common-mode motion.

    Band-passes both channels to ``band_hz`` (causal, steady-state start) and regresses B on A
    with uniform weights; see :func:`gain_ratio_from_sums`.

    Parameters
    ----------
    acc_a_mps2, acc_b_mps2 : array_like
        Accelerations of sensors A and B, m/s², shape ``(n_samples,)`` or ``(n_samples, n_axes)``.
    fs_hz : float
        Sample rate, Hz.
    band_hz : tuple of float
        Regression band ``(lo, hi)``, Hz, where the relative motion is negligible.
    orders : tuple of int
        Orders of the high-pass and low-pass edges (:func:`bands.band_sos`).
    prior_sigma : float
        1-σ of the prior on the ratio, dimensionless.

    Returns
    -------
    k : numpy.ndarray
        Gain ratio per axis, dimensionless, shape ``()`` or ``(n_axes,)``.
    sigma : numpy.ndarray
        1-σ of ``k``, same shape.
    """
    a = np.asarray(acc_a_mps2, dtype=float)
    b = np.asarray(acc_b_mps2, dtype=float)
    if a.shape != b.shape or a.ndim not in (1, 2) or a.shape[0] < 2:
        raise DimensionError(
            f"acc_a_mps2 and acc_b_mps2 must share shape (n_samples[, n_axes]), had "
            f"{a.shape} and {b.shape}"
        )
    sos = bands.band_sos(band_hz[0], band_hz[1], fs_hz, orders[0], orders[1])
    ac = signal.sosfilt(sos, a, axis=0, zi=_steady_state_zi(sos, a[0]))[0]
    bc = signal.sosfilt(sos, b, axis=0, zi=_steady_state_zi(sos, b[0]))[0]
    return gain_ratio_from_sums(
        np.sum(ac * ac, axis=0),
        np.sum(ac * bc, axis=0),
        np.sum(bc * bc, axis=0),
        float(a.shape[0]),
        band_hz[1] - band_hz[0],
        fs_hz,
        prior_sigma,
    )
