"""Extraction at the member frequency: eq 29 and the tone estimate of a batch of windows.

Paper section 4, eq 29, ``X = A/ω²`` (:func:`tone_displacement_m`), and the frequency-tracking
lock-in of research note ``sensors-and-estimation.md`` section 2.2 with its uncertainty
(:func:`tone_windows`), on windows prepared by the estimator with a :class:`~.plan.TonePlan`.
"""

import numpy as np
import numpy.typing as npt

from articulation.errors import DimensionError, ParameterError
from articulation.signal import bands
from articulation.signal.displacement.plan import TonePlan, interpolate_gain

#: Empirical factor of the frequency-tracking error: ``σ_f = C·(σ_A/A)/T`` for the periodic Hann
#: window with ratio interpolation (Monte-Carlo over tone offsets in the bin, documented in
#: ``docs/estimators-displacement.md``). The Cramér–Rao bound for a rectangular window gives
#: ``0.45`` in the same normalisation (``√3/π`` divided by the Hann noise factor ``√1.5``).
FREQUENCY_SIGMA_FACTOR = 0.9


def tone_displacement_m(
    acc_amplitude_mps2: npt.ArrayLike, frequency_hz: npt.ArrayLike
) -> np.ndarray:
    """Displacement amplitude of a sinusoidal motion from its acceleration amplitude (eq 29).

    ``X = A/ω²`` with ``ω = 2πf``: paper section 4, eq 29; research note section 2.1. Exact only
    for a stationary sinusoid at ``f``.

    Parameters
    ----------
    acc_amplitude_mps2 : array_like
        Acceleration amplitude, m/s², any shape.
    frequency_hz : array_like
        Frequency of the motion, Hz, positive, broadcastable with ``acc_amplitude_mps2``.

    Returns
    -------
    numpy.ndarray
        Displacement amplitude, m, broadcast shape.

    Raises
    ------
    ParameterError
        If a frequency is not positive and finite.
    """
    f = np.asarray(frequency_hz, dtype=float)
    if not np.all(np.isfinite(f) & (f > 0.0)):
        raise ParameterError(f"frequency_hz must be positive and finite, was {frequency_hz!r}")
    return np.asarray(acc_amplitude_mps2, dtype=float) / (2.0 * np.pi * f) ** 2


def _take(values, index):
    """``values[a, w, index[a, w]]`` for ``(n_axes, m, ...)`` index arrays; ``values`` may have
    a leading axis of length 1 in the window dimension (broadcast)."""
    axes = np.arange(index.shape[0])[:, None]
    windows = np.arange(index.shape[1])[None, :] if values.shape[1] > 1 else 0
    return values[axes, windows, index]


def tone_windows(
    rel_windows_mps2: np.ndarray,
    b_windows_mps2: np.ndarray,
    plan: TonePlan,
    gain_ratio: np.ndarray,
    gain_sigma: np.ndarray,
) -> dict[str, np.ndarray]:
    """Tone amplitude, frequency and uncertainty from band-passed windows, all axes at once.

    Steps (research note section 2.2, frequency-tracking lock-in): Hann spectrum of each window
    over the used bins; peak bin in the search band (on the spectrum divided by the filter gain
    ``G``); ratio interpolation of the peak (:func:`bands.hann_peak_offset_bins`); demodulation at
    the tracked frequency (:func:`bands.demodulate`); correction by ``G`` there; and ``X = A/ω²``
    (eq 29). Uncertainty, as a 1-σ acceleration combined in quadrature and divided by ``ω²``:

    * noise: ``σ_A = √(2P)/Σw`` with ``P`` the mean gain-corrected bin power of the floor bins
      (band-pass band, more than ``floor_exclusion_bins`` from the peak): the in-phase noise of
      the demodulated coefficient;
    * frequency: ``2·A·σ_f/f`` with ``σ_f = C·(σ_A/A)/T`` (:data:`FREQUENCY_SIGMA_FACTOR`);
    * gain: ``(A_B/k)·σ_k/k``, the B-side band amplitude times the relative gain error.

    Parameters
    ----------
    rel_windows_mps2 : numpy.ndarray
        Band-passed, block-averaged, gain-corrected relative acceleration ``a_B/k - a_A``, m/s²,
        ``(n_axes, m, L/D)``.
    b_windows_mps2 : numpy.ndarray
        Band-passed, block-averaged acceleration of sensor B (uncorrected), m/s², same shape.
    plan : TonePlan
        From :func:`tone_plan`.
    gain_ratio, gain_sigma : numpy.ndarray
        Gain ratio ``k`` used in ``rel_windows_mps2`` and its 1-σ, ``(n_axes, m)``.

    Returns
    -------
    dict of numpy.ndarray
        ``amplitude_m``, ``sigma_m``, ``frequency_hz``, ``snr``, ``band_amplitude_m`` and
        ``peak_inside`` (bool: the peak is not on a search-band edge bin), each ``(n_axes, m)``.
    """
    rel = np.asarray(rel_windows_mps2, dtype=float)
    bb = np.asarray(b_windows_mps2, dtype=float)
    n_axes, n = plan.f_nominal_hz.shape[0], plan.taper.shape[0]
    if rel.ndim != 3 or rel.shape[0] != n_axes or rel.shape[2] != n or bb.shape != rel.shape:
        raise DimensionError(
            f"windows must have shape ({n_axes}, m, {n}) each, had {rel.shape} and {bb.shape}"
        )
    tapered = np.stack([rel, bb]) * plan.taper
    spectrum = np.fft.rfft(tapered[0], axis=-1)
    axes = np.arange(n_axes)[:, None, None]
    magnitude = np.abs(
        spectrum[axes, np.arange(rel.shape[1])[None, :, None], plan.columns[:, None, :]]
    )  # (n_axes, m, K)
    corrected = magnitude * plan.inverse_gain[:, None, :]
    peak = np.argmax(np.where(plan.search_mask[:, None, :], corrected, -1.0), axis=-1)
    left, right = _take(magnitude, peak - 1), _take(magnitude, peak + 1)
    offset = bands.hann_peak_offset_bins(_take(magnitude, peak), np.maximum(left, right))
    offset = np.where(right >= left, offset, -offset)
    frequency_hz = (plan.first_bin[:, None] + peak + offset) * plan.bin_hz
    omega2 = (2.0 * np.pi * frequency_hz) ** 2

    gain_at_f = interpolate_gain(plan, frequency_hz)
    fs_d = plan.fs_hz / plan.decimation
    y_rel, y_b = bands.demodulate(tapered, frequency_hz, fs_d, None)
    amplitude = 2.0 * np.abs(y_rel) / (plan.taper_sum * gain_at_f)
    amplitude_b = 2.0 * np.abs(y_b) / (plan.taper_sum * gain_at_f)

    # Floor: all floor bins minus those within the exclusion zone of the peak.
    e, width = plan.floor_exclusion_bins, corrected.shape[-1]
    floor_sq = corrected**2 * plan.floor_weight[:, None, :]
    zone = np.clip(peak[..., None] + np.arange(-e, e + 1), 0, width - 1)  # (n_axes, m, 2e+1)
    zone_valid = np.abs(zone - peak[..., None]) <= e  # clipped duplicates do not count twice
    zone_valid[..., 1:] &= zone[..., 1:] != zone[..., :-1]
    ax = np.arange(n_axes)[:, None, None]
    excluded = np.sum(
        floor_sq[ax, np.arange(peak.shape[1])[None, :, None], zone] * zone_valid, axis=-1
    )
    count = plan.floor_count[:, None] - np.sum(plan.floor_weight[ax, zone] * zone_valid, axis=-1)
    floor_power = np.maximum(np.sum(floor_sq, axis=-1) - excluded, 0.0) / count

    sigma_noise = np.sqrt(2.0 * floor_power) / plan.taper_sum
    tone_power = (np.abs(y_rel) / gain_at_f) ** 2
    snr = np.divide(
        tone_power, floor_power, out=np.full(peak.shape, np.inf), where=floor_power > 0.0
    )
    relative_noise = np.divide(
        sigma_noise, amplitude, out=np.ones(peak.shape), where=amplitude > sigma_noise
    )
    sigma_f_hz = FREQUENCY_SIGMA_FACTOR * relative_noise * plan.bin_hz
    sigma_acc = np.sqrt(
        sigma_noise**2
        + (2.0 * amplitude * sigma_f_hz / frequency_hz) ** 2
        + (amplitude_b * np.asarray(gain_sigma, dtype=float) / np.asarray(gain_ratio) ** 2) ** 2
    )

    # √2·RMS route: total band power minus the white-noise power the filters let through.
    mean_square = np.einsum("...n,...n->...", rel, rel) / n
    noise_variance = floor_power / plan.taper_sq_sum * plan.noise_gain[:, None]
    band_amplitude = np.sqrt(2.0 * np.maximum(mean_square - noise_variance, 0.0)) / gain_at_f

    return {
        "amplitude_m": amplitude / omega2,
        "sigma_m": sigma_acc / omega2,
        "frequency_hz": frequency_hz,
        "snr": snr,
        "band_amplitude_m": band_amplitude / omega2,
        "peak_inside": (peak > plan.search_lo[:, None]) & (peak < plan.search_hi[:, None]),
    }
