"""Band amplitude of a displacement around a member's nominal frequency (paper eq 29 band): the
true quantity the monitor estimates from an accelerometer pair with x = a/ω².

The band's DFT bins are projected in a compiled kernel (:func:`_band_power`), which reads no
module constant: its numba cache is complete without this file's globals.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from articulation.errors import DimensionError, ParameterError

#: Ratio of the band edges to the member's nominal frequency: the band is one octave
#: [f/√2, f·√2] centred (geometrically) on it.
BAND_EDGE_RATIO = math.sqrt(2.0)


def band_amplitude_m(
    x_m: np.ndarray, fs_hz: float, frequency_hz: float, window_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Band amplitude of a displacement around a member's nominal frequency (paper eq 29 band).

    The record is cut into consecutive windows of ``window_s``; each is Hann-weighted and
    transformed, and the power in the one-octave band ``[f/√2, f·√2]`` gives the band RMS
    (Parseval, normalised by the window's power). The amplitude is ``√2 × RMS``: for a sinusoid
    inside the band it is the sinusoid's amplitude (to the window's leakage at the band edges).
    This is the quantity the monitor estimates from an accelerometer pair with x = a/ω².

    Parameters
    ----------
    x_m : numpy.ndarray, shape (n_samples,) or (n_samples, k)
        Displacement, m, time-major, uniformly sampled.
    fs_hz : float
        Sample rate, Hz.
    frequency_hz : float
        Nominal frequency of the member axis, Hz (band centre).
    window_s : float
        Window length, s; ``window_s·fs_hz`` must be a whole number >= 8.

    Returns
    -------
    (t_s, amplitude_m)
        Window centres, s, shape (m,), relative to sample 0; amplitudes, m, shape (m,) or
        (m, k). Samples after the last whole window are not used.
    """
    x = np.asarray(x_m, dtype=float)
    if x.ndim not in (1, 2):
        raise DimensionError(f"x_m must be (n_samples,) or (n_samples, k), was {x.shape}")
    if not (
        math.isfinite(fs_hz)
        and fs_hz > 0
        and math.isfinite(frequency_hz)
        and 0 < frequency_hz * BAND_EDGE_RATIO < fs_hz / 2
    ):
        raise ParameterError(
            f"need fs_hz > 0 and the band [f/√2, f√2] below Nyquist, were "
            f"fs_hz={fs_hz}, frequency_hz={frequency_hz}"
        )
    n_win_f = window_s * fs_hz
    n_win = int(round(n_win_f))
    if abs(n_win_f - n_win) > 1e-6 or n_win < 8:
        raise ParameterError(f"window_s·fs_hz must be a whole number >= 8, was {n_win_f}")
    m = x.shape[0] // n_win
    k = 1 if x.ndim == 1 else x.shape[1]
    basis, norm = _band_basis(n_win, fs_hz, frequency_hz)
    rows = np.ascontiguousarray(basis.T)  # one contiguous row per basis vector
    amp = np.empty((m, k))
    power = np.empty(m)
    for j in range(k):
        col = x[: m * n_win] if x.ndim == 1 else x[: m * n_win, j]
        # the DFT bins of the band only (about a dozen of the window's hundreds), compiled and
        # single-threaded (no BLAS thread pool in campaign worker processes)
        _band_power(np.ascontiguousarray(col), rows, m, n_win, power)
        amp[:, j] = np.sqrt(power * norm)
    t = (np.arange(m) + 0.5) * window_s
    return t, amp[:, 0] if x.ndim == 1 else amp


@njit(cache=True, fastmath={"reassoc", "contract"})
def _band_power(x, rows, m, n_win, out):
    # Σ over the band's cosine and sine rows of (window · row)², per window. The dot products
    # may be reassociated (vectorised): the result moves in the last bits only.
    for i in range(m):
        off = i * n_win
        total = 0.0
        for c in range(rows.shape[0]):
            row = rows[c]
            acc = 0.0
            for j in range(n_win):
                acc += x[off + j] * row[j]
            total += acc * acc
        out[i] = total


def _band_basis(n_win: int, fs_hz: float, frequency_hz: float) -> tuple[np.ndarray, float]:
    """Hann-weighted cosine and sine rows of the band's DFT bins, (n_win, 2·n_bins), and the
    factor turning the summed squared projections into amplitude², 4/(n·Σw²)."""
    n = np.arange(n_win)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * n / n_win)  # periodic Hann
    bins = np.arange(n_win // 2 + 1)
    f = bins * fs_hz / n_win
    band = bins[(f >= frequency_hz / BAND_EDGE_RATIO) & (f <= frequency_hz * BAND_EDGE_RATIO)]
    phase = 2 * np.pi * np.outer(n, band) / n_win
    basis = np.hstack((w[:, None] * np.cos(phase), w[:, None] * np.sin(phase)))
    # |X_k|² = (Σ w x cos)² + (Σ w x sin)²; for A·cos the band holds n·Σw²·A²/4 (Parseval)
    return basis, 4.0 / (n_win * float(np.sum(w * w)))
