"""Settings of the pair-displacement estimator, :class:`DisplacementParams`, and their checks."""

from dataclasses import dataclass

import numpy as np

from articulation.errors import ParameterError
from articulation.signal import bands


@dataclass(frozen=True, slots=True)
class DisplacementParams:
    """Settings of the pair-displacement estimator.

    Attributes
    ----------
    window_s : float
        Analysis window length T, s. Frequency resolution is ``1/T``; the amplitude noise falls as
        ``1/√T`` (research note section 2.3). Default 2 s: 0.5 Hz bins, so a ±25 % search band at
        12 Hz holds 12 bins, and a window is short against load changes during a manoeuvre.
    overlap : float
        Fraction of a window shared with the next, in ``[0, 1)``, such that the window is a whole
        number of hops (0, 1/2, 2/3, 3/4, ...); default 0.5 (one result per second with the
        default window).
    search_halfwidth : float
        Half-width of the peak-tracking band as a fraction of the nominal frequency (default 0.25).
    bandpass_halfwidth : float
        Half-width of the Butterworth band-pass as a fraction of the nominal frequency; wider than
        the search band so the filter gain stays near 1 where peaks are searched (default 0.35).
    bandpass_order : int
        Order of the band-pass low-pass prototype (default 2: 4 poles, 12 dB/octave skirts).
    floor_exclusion_bins : int
        Bins on each side of the peak excluded from the noise-floor estimate (default 3).
    common_mode_lo_hz, common_mode_hi_hz : float
        Band of the gain regression, Hz (default 0.1–3 Hz, the vehicle-body band of research note
        section 4.1). Must lie below the member band.
    common_mode_order_lo, common_mode_order_hi : int
        Orders of the high-pass and low-pass edges of the common-mode band (defaults 1 and 4: the
        high-pass only removes offsets, the low-pass must reject the member band by about 50 dB
        at 4× its corner).
    calibrate_gain : bool
        Estimate and remove the pair gain ratio (default True). False fixes ``k = 1`` and reports
        ``gain_prior_sigma`` as its uncertainty.
    gain_memory_s : float
        Time constant of the exponential forgetting of the gain regression, s (default 300 s: the
        ratio drifts with temperature over minutes, not seconds).
    gain_prior_sigma : float
        1-σ of the prior ``k ~ N(1, σ²)``, dimensionless (default 0.05: a few per cent sensitivity
        tolerance, research note section 1.1); it dominates until common-mode data arrive.
    fullband_highpass_hz : float
        High-pass corner of the full-band double integration, Hz (default 0.5 Hz, research note
        sections 2.3–2.4).
    fullband_order : int
        Order of that high-pass, ``>= 3`` (default 4: rejects offsets and linear drift).
    min_snr : float
        Minimum tone-to-floor power ratio for a valid window, linear (default 50, 17 dB, where
        the noise part of ``sigma_m`` is 10 % of the amplitude). For noise alone the ratio has a
        median near 4; in 54 000 simulated noise windows at 12–25 Hz it exceeded 20 in 0.16 %,
        30 in 0.01 % and never 50.
    max_relative_sigma : float
        Maximum ``sigma_m / amplitude_m`` for a valid window (default 0.2).
    settle_time_constants : float
        Windows starting earlier than this many slowest band-pass time constants after the stream
        start are invalid (default 8; about 0.5 s at 15 Hz). The gain regression likewise
        starts this many common-mode time constants in (about 13 s at 0.1 Hz).
    decimation : int
        Block-mean factor of the band analysis, 0 for automatic (:func:`choose_decimation`).
    """

    window_s: float = 2.0
    overlap: float = 0.5
    search_halfwidth: float = 0.25
    bandpass_halfwidth: float = 0.35
    bandpass_order: int = 2
    floor_exclusion_bins: int = bands.HANN_FLOOR_EXCLUSION_BINS
    common_mode_lo_hz: float = 0.1
    common_mode_hi_hz: float = 3.0
    common_mode_order_lo: int = 1
    common_mode_order_hi: int = 4
    calibrate_gain: bool = True
    gain_memory_s: float = 300.0
    gain_prior_sigma: float = 0.05
    fullband_highpass_hz: float = 0.5
    fullband_order: int = 4
    min_snr: float = 50.0
    max_relative_sigma: float = 0.2
    settle_time_constants: float = 8.0
    decimation: int = 0

    def __post_init__(self):
        positive = {
            "window_s": self.window_s,
            "search_halfwidth": self.search_halfwidth,
            "bandpass_halfwidth": self.bandpass_halfwidth,
            "common_mode_lo_hz": self.common_mode_lo_hz,
            "gain_memory_s": self.gain_memory_s,
            "gain_prior_sigma": self.gain_prior_sigma,
            "fullband_highpass_hz": self.fullband_highpass_hz,
            "max_relative_sigma": self.max_relative_sigma,
        }
        for name, value in positive.items():
            if not (np.isfinite(value) and value > 0.0):
                raise ParameterError(f"{name} must be positive and finite, was {value!r}")
        if not 0.0 <= self.overlap < 1.0:
            raise ParameterError(f"overlap must lie in [0, 1), was {self.overlap!r}")
        if not self.search_halfwidth < self.bandpass_halfwidth < 1.0:
            raise ParameterError(
                "need search_halfwidth < bandpass_halfwidth < 1, were "
                f"{self.search_halfwidth!r} and {self.bandpass_halfwidth!r}"
            )
        if not self.common_mode_lo_hz < self.common_mode_hi_hz:
            raise ParameterError(
                "common_mode_lo_hz must be below common_mode_hi_hz, were "
                f"{self.common_mode_lo_hz!r} and {self.common_mode_hi_hz!r}"
            )
        for name in (
            "bandpass_order",
            "common_mode_order_lo",
            "common_mode_order_hi",
            "floor_exclusion_bins",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise ParameterError(f"{name} must be a positive integer, was {value!r}")
        if int(self.fullband_order) != self.fullband_order or self.fullband_order < 3:
            raise ParameterError(
                f"fullband_order must be an integer >= 3, was {self.fullband_order!r}"
            )
        for name in ("min_snr", "settle_time_constants"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise ParameterError(f"{name} must be finite and >= 0, was {value!r}")
        if (
            isinstance(self.decimation, bool)
            or int(self.decimation) != self.decimation
            or (self.decimation < 0)
        ):
            raise ParameterError(f"decimation must be an integer >= 0, was {self.decimation!r}")
        if not isinstance(self.calibrate_gain, bool):
            raise ParameterError(f"calibrate_gain must be a bool, was {self.calibrate_gain!r}")
