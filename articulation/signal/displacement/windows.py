"""The estimator's result: :class:`DisplacementWindows`, one row per analysis window."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from articulation.errors import DataError


@dataclass(frozen=True, slots=True)
class DisplacementWindows:
    """Per-window results of :class:`DisplacementEstimator` (arrays, one row per window).

    A window covers the samples ``[t_s - T, t_s)`` of the stream. Per-axis fields have shape
    ``(n_windows, n_axes)``.

    Attributes
    ----------
    t_s : numpy.ndarray
        Window end time (time of the last sample plus one sample period), s, ``(n_windows,)``.
    amplitude_m : numpy.ndarray
        Tone displacement amplitude ``X = A/ω_tracked²`` at the tracked frequency, m (eq 29).
    sigma_m : numpy.ndarray
        1-σ uncertainty of ``amplitude_m``, m.
    frequency_hz : numpy.ndarray
        Tracked peak frequency, Hz.
    snr : numpy.ndarray
        Tone-to-noise-floor power ratio at the peak, linear (about 1 for noise alone).
    gain_ratio : numpy.ndarray
        Estimated pair gain ratio ``k = g_B/g_A`` used for the window, dimensionless.
    gain_sigma : numpy.ndarray
        1-σ of ``gain_ratio``, dimensionless.
    band_amplitude_m : numpy.ndarray
        ``√2·RMS/ω²`` of the band-passed relative acceleration, noise power removed, m: equals
        ``amplitude_m`` for one tone, and also counts narrow-band random motion spread over bins.
    fullband_rms_m : numpy.ndarray
        RMS of the full-band (high-passed, double-integrated) relative displacement, m.
    valid : numpy.ndarray
        bool: settled, SNR at least ``min_snr``, peak inside the search band, and
        ``sigma_m <= max_relative_sigma·amplitude_m``.
    """

    t_s: np.ndarray
    amplitude_m: np.ndarray
    sigma_m: np.ndarray
    frequency_hz: np.ndarray
    snr: np.ndarray
    gain_ratio: np.ndarray
    gain_sigma: np.ndarray
    band_amplitude_m: np.ndarray
    fullband_rms_m: np.ndarray
    valid: np.ndarray

    @property
    def n_windows(self) -> int:
        """Number of windows (rows)."""
        return self.t_s.shape[0]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @staticmethod
    def concatenate(parts: Sequence[DisplacementWindows]) -> DisplacementWindows:
        """Join results of consecutive :meth:`DisplacementEstimator.process` calls.

        Parameters
        ----------
        parts : sequence of DisplacementWindows
            At least one element, all with the same number of axes.

        Returns
        -------
        DisplacementWindows
        """
        parts = list(parts)
        if not parts:
            raise DataError("concatenate needs at least one DisplacementWindows")
        return DisplacementWindows(
            **{
                f.name: np.concatenate([getattr(p, f.name) for p in parts], axis=0)
                for f in dataclasses.fields(DisplacementWindows)
            }
        )
