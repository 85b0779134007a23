"""Time bases of the channels and sampling of the truth at a channel's timestamps.

:func:`channel_times` gives a channel's nominal stamps; :func:`sample_at_channel_times`
interpolates a uniformly sampled truth at them (latency and clock skew applied). The
periodic phase pattern of uniform stamps (:func:`_uniform_phases`, :func:`_phase_table`) is
also what the fused accelerometer kernels of :mod:`.chain` sample with.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from articulation.batches import grid_range
from articulation.errors import DimensionError
from articulation.simulator.sensors.validation import _check, _time_vector


def channel_times(t0_s: float, duration_s: float, rate_hz: float) -> np.ndarray:
    """Nominal sample times of a channel: ``t0_s + k / rate_hz`` for ``k*T < duration_s``.

    Parameters
    ----------
    t0_s : float
        Time of the first sample on the vehicle clock, s.
    duration_s : float
        Length of the record, s (the sample at ``t0_s + duration_s`` is excluded).
    rate_hz : float
        Channel sample rate, Hz.

    Returns
    -------
    ndarray, shape (n_samples,)
        Times, s.
    """
    _check(math.isfinite(rate_hz) and rate_hz > 0.0, f"rate_hz must be positive, was {rate_hz}")
    _check(
        math.isfinite(duration_s) and duration_s >= 0.0,
        f"duration_s must be >= 0, was {duration_s}",
    )
    _, n = grid_range(0.0, duration_s, rate_hz)  # the batches' grid: cut_batches slices it
    return t0_s + np.arange(n, dtype=np.float64) / rate_hz


def sample_at_channel_times(
    truth: np.ndarray,
    truth_t0_s: float,
    truth_fs_hz: float,
    t_s: np.ndarray,
    *,
    latency_s: float = 0.0,
    skew_s: float | np.ndarray = 0.0,
) -> np.ndarray:
    """Sample a uniformly sampled truth series at a channel's timestamps.

    A sample stamped ``t`` holds the truth at ``t - latency_s + skew_s``, linearly interpolated.
    ``latency_s`` is the sensor's delay (the stamp comes late); ``skew_s`` is the sensor's clock
    offset (a pair with different skews samples at different instants, research note 2.5).

    Parameters
    ----------
    truth : ndarray, shape (m,) or (m, k)
        Truth series, time-major, any unit.
    truth_t0_s : float
        Time of ``truth[0]``, s.
    truth_fs_hz : float
        Rate of the truth series, Hz.
    t_s : ndarray, shape (n,)
        Channel timestamps, s.
    latency_s : float, optional
        Sensor latency, s (>= 0).
    skew_s : float or ndarray of shape (n,), optional
        Sampling-instant offset, s; an array gives per-sample jitter.

    Returns
    -------
    ndarray, shape (n,) or (n, k)
        Truth at the sampling instants. Instants outside the truth record hold the first or last
        truth value.

    Notes
    -----
    When the channel's timestamps are uniform and the rate ratio is a fraction p/q with a small
    q (e.g. 5 kHz truth -> 1 kHz, 4 kHz or 200 Hz channels), the interpolation weights repeat with
    period q, so each of the q phases is two strided slices; this is several times faster than
    a gather (``numpy.interp`` or fancy indexing), which is used otherwise (same result to
    rounding).
    """
    y = np.asarray(truth, dtype=np.float64)
    t = _time_vector(t_s)
    if y.ndim not in (1, 2) or y.shape[0] < 1:
        raise DimensionError(f"truth must have shape (m,) or (m, k), has shape {y.shape}")
    _check(
        math.isfinite(truth_fs_hz) and truth_fs_hz > 0.0,
        f"truth_fs_hz must be positive, was {truth_fs_hz}",
    )
    _check(
        math.isfinite(latency_s) and latency_s >= 0.0, f"latency_s must be >= 0, was {latency_s}"
    )
    m = y.shape[0]
    n = t.shape[0]
    out = np.empty((n,) + y.shape[1:])
    if n == 0:
        return out
    skew = np.asarray(skew_s, dtype=np.float64)
    if skew.ndim > 0 and skew.shape != (n,):
        raise DimensionError(f"skew_s must be a scalar or have shape ({n},), has {skew.shape}")
    if skew.ndim == 0 and n >= 3 and m >= 2:
        shift = float(skew) - latency_s
        if _sample_uniform(y, t, shift, truth_t0_s, truth_fs_hz, out):
            return out
    out[...] = _interpolate_at(y, (t + (skew - latency_s) - truth_t0_s) * truth_fs_hz)
    return out


#: Outputs per block in the fast sampling path (fits the truth of a block in L2 cache).
_SAMPLE_BLOCK = 8192


def _interpolate_at(y: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``y`` at fractional sample positions, held at the ends."""
    m = y.shape[0]
    if m == 1:
        return np.broadcast_to(y[0], pos.shape + y.shape[1:]).copy()
    p = np.clip(pos, 0.0, m - 1.0)
    i = np.minimum(p.astype(np.intp), m - 2)
    f = p - i
    if y.ndim == 2:
        f = f[:, None]
    lo = y[i]
    return lo + f * (y[i + 1] - lo)


def _uniform_phases(t, shift, truth_t0_s, truth_fs_hz, m):
    """The periodic sampling pattern of uniform stamps on a uniform truth, or None.

    Applies when the stamps are uniform and the rate ratio is p/q with q <= 64. Returns
    ``(p0, step, p, q, k_lo, k_hi)``: output k sits at truth position ``p0 + k·step`` (step =
    p/q); the outputs ``k_lo <= k < k_hi`` have both neighbours inside the record (1e-6-sample
    margin), so their interpolation weights repeat with period q.
    """
    n = t.shape[0]
    if n < 3 or m < 2:
        return None
    dt = (float(t[-1]) - float(t[0])) / (n - 1)
    if not dt > 0.0:
        return None
    p0 = (float(t[0]) + shift - truth_t0_s) * truth_fs_hz
    step = dt * truth_fs_hz
    ratio = Fraction(step).limit_denominator(64)
    q, p = ratio.denominator, ratio.numerator
    # The rational step must reproduce every position to 1e-6 of a truth sample.
    if p <= 0 or abs(step - p / q) * n > 1e-6:
        return None
    # Uniformity of the actual stamps, checked on a sparse subset plus the ends (cheap).
    probe = np.unique(np.linspace(0, n - 1, num=min(n, 257)).astype(np.intp))
    if np.max(np.abs((t[probe] - t[0]) * truth_fs_hz - probe * (p / q))) > 1e-6:
        return None
    step = p / q
    k_lo = min(n, max(0, math.ceil((1e-6 - p0) / step)))
    k_hi = min(n, max(k_lo, math.ceil((m - 1.0 - 1e-6 - p0) / step)))
    return p0, step, p, q, k_lo, k_hi


def _phase_table(p0: float, p: int, q: int, k_lo: int, k_hi: int):
    """(first truth index, weight of the upper neighbour) of each of the q phases after k_lo.

    Output ``k_lo + r·q + j`` interpolates between truth samples ``base[j] + r·p`` and the
    next one with weight ``frac[j]`` (the same numbers :func:`_fill_phases` uses).
    """
    n_phases = max(0, min(q, k_hi - k_lo))
    base = np.empty(n_phases, dtype=np.int64)
    frac = np.empty(n_phases)
    for j in range(n_phases):
        pj = p0 + j * p / q
        base[j] = math.floor(pj)
        frac[j] = pj - base[j]
    return base, frac


def _sample_uniform(y, t, shift, truth_t0_s, truth_fs_hz, out) -> bool:
    """Fast path of :func:`sample_at_channel_times`; False (nothing written) if it does not apply.

    Interior samples (:func:`_uniform_phases`) are taken as strided slices; the few at the ends
    through :func:`_interpolate_at`.
    """
    pattern = _uniform_phases(t, shift, truth_t0_s, truth_fs_hz, y.shape[0])
    if pattern is None:
        return False
    p0, step, p, q, k_lo, k_hi = pattern
    n = t.shape[0]
    if k_hi > k_lo:
        _fill_phases(y, p0 + k_lo * step, p, q, k_lo, k_hi, out)
    if k_lo > 0 or k_hi < n:
        rest = np.r_[0:k_lo, k_hi:n]
        out[rest] = _interpolate_at(y, p0 + rest * step)
    return True


def _fill_phases(y, p0, p, q, k_lo, k_hi, out) -> None:
    """Write ``out[k_lo:k_hi]`` from truth positions ``p0 + (k - k_lo) p / q`` (all interior)."""
    count = k_hi - k_lo
    # Column by column (1-D strided loops are much faster than (n, 2) ones with a short inner
    # axis), in blocks of outputs so that the two neighbours and all columns of a block are read
    # from cache: decimating a long truth record is otherwise bound by memory traffic.
    cols = (
        [(y, out[k_lo:k_hi])]
        if y.ndim == 1
        else [(y[:, c], out[k_lo:k_hi, c]) for c in range(y.shape[1])]
    )
    phases = []
    for j in range(min(q, count)):
        pj = p0 + j * p / q
        base = math.floor(pj)
        phases.append((j, base, pj - base))
    block = max(1, _SAMPLE_BLOCK // q) * q
    for s0 in range(0, count, block):
        s1 = min(count, s0 + block)
        for j, base, frac in phases:
            first = s0 + j
            if first >= s1:
                break
            n_j = (s1 - 1 - first) // q + 1
            b0 = base + (s0 // q) * p
            for src, dst in cols:
                lo = src[b0 : b0 + p * (n_j - 1) + 1 : p]
                seg = dst[first:s1:q]
                if frac == 0.0:
                    seg[...] = lo
                else:
                    np.subtract(src[b0 + 1 : b0 + 2 + p * (n_j - 1) : p], lo, out=seg)
                    seg *= frac
                    seg += lo
