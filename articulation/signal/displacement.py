"""Relative displacement across a joint member from an accelerometer pair (paper section 4, eq 29).

The paper (section 4, eq 29) reads displacement from acceleration as ``x = a/ω²``, valid at one
fixed, known frequency, and notes that a displacement *between* two structural members needs a
pair of accelerometers and calibrated outputs. This module turns that into an estimator:

1. **Pair differencing with gain calibration** (research note ``sensors-and-estimation.md``
   sections 2.1 and 2.5). Both sensors of a pair see the same large, low-frequency rigid-body
   acceleration (the common mode). In a band where the member does not deflect (default 0.1–3 Hz,
   well below its local mode) sensor B is sensor A times the gain ratio ``k = g_B/g_A``; ``k`` is
   the least-squares slope of B on A there, accumulated with exponential forgetting, and each
   window is corrected with it: ``a_rel = a_B/k - a_A``.
2. **Extraction at the member frequency** (section 2.2). The relative acceleration is band-passed
   causally around the nominal member frequency ``f_n`` (section 4.1), the actual peak is tracked
   within ``±search_halfwidth·f_n`` on a Hann-windowed spectrum (ratio interpolation of the peak
   bin), the tone amplitude ``A`` is demodulated at the tracked frequency and corrected for the
   band-pass gain there, and ``X = A/ω_tracked²`` (eq 29). The tracked ``ω`` is used because a
   frequency error enters squared (section 2.5: 5 % in ``f`` is about 10 % in ``X``).
3. **Uncertainty** per window: the noise floor beside the peak, the frequency-tracking error
   (``2·δω/ω`` relative) and the gain-calibration error, combined as a 1-σ in metres.
4. **Full band** (section 2.4): high-passed double integration of the relative acceleration,
   summarised as an RMS displacement over the same windows, for motion that is not one tone.

:class:`DisplacementEstimator` is the streaming wrapper: chunk-invariant (any batching of the
stream gives bit-identical windows) and checkpointable (``state_dict``/``load_state_dict``).
The estimation is in pure functions (:func:`tone_windows`, :func:`gain_ratio_from_sums`,
:func:`double_integrate`, :mod:`articulation.signal.bands`); the class carries filter states,
partial blocks, hops and windows, and the regression sums, and runs the per-sample filtering in
one compiled pass (:func:`_pair_block_kernel`). Design notes and measured figures:
``docs/estimators-displacement.md``.

Sign convention: ``a_rel = a_B - a_A`` is the acceleration of the B side relative to the A side,
``x_rel`` likewise. Units are SI throughout: m/s², m, Hz, s.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy import signal

from articulation.errors import DataError, DimensionError, ParameterError, StateError
from articulation.signal import bands

#: Empirical factor of the frequency-tracking error: ``σ_f = C·(σ_A/A)/T`` for the periodic Hann
#: window with ratio interpolation (Monte-Carlo over tone offsets in the bin, documented in
#: ``docs/estimators-displacement.md``). The Cramér–Rao bound for a rectangular window gives
#: ``0.45`` in the same normalisation (``√3/π`` divided by the Hann noise factor ``√1.5``).
FREQUENCY_SIGMA_FACTOR = 0.9

_STATE_FORMAT = "articulation.signal.displacement.DisplacementEstimator/1"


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
            "bandpass_order", "common_mode_order_lo", "common_mode_order_hi",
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
        if isinstance(self.decimation, bool) or int(self.decimation) != self.decimation or (
            self.decimation < 0
        ):
            raise ParameterError(f"decimation must be an integer >= 0, was {self.decimation!r}")
        if not isinstance(self.calibrate_gain, bool):
            raise ParameterError(f"calibrate_gain must be a bool, was {self.calibrate_gain!r}")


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
    def n_windows(self):
        """Number of windows (rows)."""
        return self.t_s.shape[0]

    @staticmethod
    def concatenate(parts):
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


def tone_displacement_m(acc_amplitude_mps2, frequency_hz):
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


def double_integrate(acc_mps2, fs_hz, highpass_hz=0.5, order=4, zi=None):
    """Full-band displacement from acceleration: high-pass and double integration, causal.

    Applies :func:`articulation.signal.bands.double_integrator_sos` along axis 0 (research note
    section 2.4). With ``zi=None`` the filter starts in the steady state of a constant input equal
    to the first sample, so a sensor offset does not ring in. Chunk-invariant: feeding the
    returned ``zf`` back as ``zi`` continues the stream exactly.

    Parameters
    ----------
    acc_mps2 : array_like
        Acceleration, m/s², shape ``(n_samples, ...)``.
    fs_hz : float
        Sample rate, Hz.
    highpass_hz : float
        High-pass corner, Hz (below the band of interest).
    order : int
        High-pass order, ``>= 3``.
    zi : numpy.ndarray, optional
        Filter state from a previous call, shape ``(n_sections, 2, ...)``.

    Returns
    -------
    x_m : numpy.ndarray
        Displacement, m, same shape as ``acc_mps2``.
    zf : numpy.ndarray
        Final filter state, shape ``(n_sections, 2, ...)``.
    """
    acc = np.asarray(acc_mps2, dtype=float)
    if acc.ndim < 1 or acc.shape[0] == 0:
        raise DimensionError(f"acc_mps2 must have shape (n_samples, ...), had {acc.shape}")
    sos = bands.double_integrator_sos(highpass_hz, fs_hz, order)
    if zi is None:
        zi = _steady_state_zi(sos, acc[0])
    else:
        zi = np.asarray(zi, dtype=float)
        expected = (sos.shape[0], 2, *acc.shape[1:])
        if zi.shape != expected:
            raise DimensionError(f"zi must have shape {expected}, had {zi.shape}")
    return signal.sosfilt(sos, acc, axis=0, zi=zi)


def gain_ratio_from_sums(s_aa, s_ab, s_bb, effective_count, cm_bandwidth_hz, fs_hz, prior_sigma):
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
    acc_a_mps2, acc_b_mps2, fs_hz, band_hz=(0.1, 3.0), orders=(1, 4), prior_sigma=0.05
):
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


#: Down-sampled rate of the band analysis must exceed this multiple of the upper band-pass edge
#: (automatic ``decimation``). At 6x, content that folds onto the member band is attenuated by
#: the band-pass skirt times the block-mean null, e.g. by about 60 dB for 15 Hz at 1 kHz.
ALIAS_MARGIN = 6.0


def choose_decimation(f_nominal_hz, fs_hz, params):
    """Block-mean decimation factor of the band analysis (``params.decimation``, 0 = automatic).

    The band-passed signals, the common-mode pair and the full-band products are reduced to one
    value per block of ``D`` samples before windowing; spectra, demodulation and the gain
    regression then run on ``L/D`` instead of ``L`` samples. Automatic choice: the largest
    divisor of both the window and the hop (so windows start on block boundaries) with
    ``fs/D >= ALIAS_MARGIN·f_n·(1 + bandpass_halfwidth)`` for every axis.

    Parameters
    ----------
    f_nominal_hz : array_like
        Nominal member frequency per axis, Hz, ``(n_axes,)``.
    fs_hz : float
        Sample rate, Hz.
    params : DisplacementParams
        Settings.

    Returns
    -------
    int
        ``D >= 1``.

    Raises
    ------
    ParameterError
        If an explicit ``params.decimation`` does not divide window and hop.
    """
    window = int(round(params.window_s * fs_hz))
    hop = max(1, int(round(window * (1.0 - params.overlap))))
    common = math.gcd(window, hop)
    if params.decimation:
        if common % params.decimation:
            raise ParameterError(
                f"decimation={params.decimation} must divide the window ({window}) and the hop "
                f"({hop}) in samples"
            )
        return int(params.decimation)
    top_hz = float(np.max(f_nominal_hz)) * (1.0 + params.bandpass_halfwidth)
    bound = int(fs_hz // (ALIAS_MARGIN * top_hz))
    return max([d for d in range(1, max(bound, 1) + 1) if common % d == 0])


@dataclass(frozen=True, slots=True)
class TonePlan:
    """Precomputed quantities of the tone estimator for all axes (see :func:`tone_plan`).

    The spectrum is only needed from one bin below the search band to the band-pass edges: the
    plan names those ``K`` DFT bins per axis (padded to the widest axis), and all axes are
    transformed in one batched FFT.

    Attributes
    ----------
    f_nominal_hz : numpy.ndarray
        Nominal member frequency per axis, Hz, ``(n_axes,)``.
    fs_hz : float
        Full sample rate, Hz.
    decimation : int
        Block-mean factor D; the windows hold ``fs_hz/D`` samples per second.
    sos : numpy.ndarray
        Band-pass SOS per axis at ``fs_hz``, ``(n_axes, n_sections, 6)``.
    taper : numpy.ndarray
        Periodic Hann window, ``(L/D,)``.
    taper_sum, taper_sq_sum : float
        ``Σw`` and ``Σw²``.
    bin_hz : float
        DFT bin spacing ``1/T``, Hz.
    first_bin : numpy.ndarray
        DFT bin number of column 0, per axis, ``(n_axes,)`` int.
    columns : numpy.ndarray
        DFT bin number of every column, ``(n_axes, K)`` int (clipped to the last bin in padded
        columns, which carry zero gain and no floor weight).
    search_lo, search_hi : numpy.ndarray
        Columns of the first and last search bin (inclusive) per axis, ``(n_axes,)`` int;
        ``1 <= lo``, ``hi <= K - 2``.
    search_mask : numpy.ndarray
        bool ``(n_axes, K)``, True on the search columns.
    inverse_gain : numpy.ndarray
        ``1/G`` at the used bins, ``(n_axes, K)`` (0 in padded columns); ``G`` is band-pass times
        block-mean gain (:func:`filter_gain`).
    floor_weight : numpy.ndarray
        1.0 on floor bins (inside the band-pass band), 0.0 elsewhere, ``(n_axes, K)``.
    floor_count : numpy.ndarray
        Number of floor bins per axis, ``(n_axes,)``.
    gain_grid : numpy.ndarray
        ``G`` tabulated every ``bin_hz/100`` from column 0, ``(n_axes, 100·(K - 1) + 1)``.
    noise_gain : numpy.ndarray
        ``D·mean |G|²`` over ``[0, fs/2]`` per axis: converts the floor into the band signal's
        noise variance, ``(n_axes,)``.
    floor_exclusion_bins : int
        Bins each side of the peak left out of the floor.
    """

    f_nominal_hz: np.ndarray
    fs_hz: float
    decimation: int
    sos: np.ndarray
    taper: np.ndarray
    taper_sum: float
    taper_sq_sum: float
    bin_hz: float
    first_bin: np.ndarray
    columns: np.ndarray
    search_lo: np.ndarray
    search_hi: np.ndarray
    search_mask: np.ndarray
    inverse_gain: np.ndarray
    floor_weight: np.ndarray
    floor_count: np.ndarray
    gain_grid: np.ndarray
    noise_gain: np.ndarray
    floor_exclusion_bins: int


#: Interpolation steps per bin of :attr:`TonePlan.gain_grid`.
_GAIN_GRID_STEPS = 100


def filter_gain(sos, fs_hz, decimation, frequency_hz):
    """Band-pass times block-mean gain ``G(f)``, dimensionless, shape of ``frequency_hz``.

    Parameters
    ----------
    sos : numpy.ndarray
        Band-pass SOS at ``fs_hz``, ``(n_sections, 6)``.
    fs_hz : float
        Full sample rate, Hz.
    decimation : int
        Block length D.
    frequency_hz : array_like
        Frequencies, Hz.
    """
    return np.abs(bands.sos_response(sos, frequency_hz, fs_hz)) * bands.block_mean_gain(
        frequency_hz, fs_hz, decimation
    )


def tone_plan(f_nominal_hz, fs_hz, params, decimation=1):
    """Build the band-passes, window and bin sets of the tone estimator for every axis.

    Parameters
    ----------
    f_nominal_hz : array_like
        Nominal member frequency per axis, Hz, ``(n_axes,)`` (research note section 4.1; from
        the layout).
    fs_hz : float
        Sample rate, Hz.
    params : DisplacementParams
        Settings.
    decimation : int
        Block-mean factor D of the windows (:func:`choose_decimation`).

    Returns
    -------
    TonePlan

    Raises
    ------
    ParameterError
        If the bands do not fit below the (decimated) Nyquist frequency, a search band has fewer
        than 3 bins, a floor has fewer than 4 bins, or the common-mode band reaches into a
        member band.
    """
    f_nominal = np.atleast_1d(np.asarray(f_nominal_hz, dtype=float))
    window = int(round(params.window_s * fs_hz))
    if window % decimation:
        raise ParameterError(f"decimation={decimation} must divide the window ({window} samples)")
    n = window // decimation
    if n < 16:
        raise ParameterError(
            f"window_s·fs_hz/decimation must give at least 16 samples, gave {n}"
        )
    fs_d = fs_hz / decimation
    bin_hz = fs_d / n
    n_bins = n // 2 + 1
    axes = []
    for f in f_nominal:
        if not (np.isfinite(f) and f > 0.0):
            raise ParameterError(f"f_nominal_hz must be positive and finite, was {f!r}")
        bp_lo = f * (1.0 - params.bandpass_halfwidth)
        bp_hi = f * (1.0 + params.bandpass_halfwidth)
        if params.common_mode_hi_hz >= bp_lo:
            raise ParameterError(
                f"common_mode_hi_hz ({params.common_mode_hi_hz} Hz) must lie below the member "
                f"band, which starts at {bp_lo:.3g} Hz for f_nominal_hz={f}"
            )
        if bp_hi >= 0.5 * fs_d:
            raise ParameterError(
                f"band edge {bp_hi:.3g} Hz is above the Nyquist frequency {0.5 * fs_d:.3g} Hz "
                f"of fs_hz={fs_hz} / decimation={decimation}"
            )
        search_lo = math.ceil(f * (1.0 - params.search_halfwidth) / bin_hz)
        search_hi = math.floor(f * (1.0 + params.search_halfwidth) / bin_hz)
        if search_lo < 1 or search_hi > n_bins - 2 or search_hi - search_lo < 2:
            raise ParameterError(
                f"search band of f_nominal_hz={f} ±{params.search_halfwidth:.0%} holds bins "
                f"{search_lo}..{search_hi} of {n_bins}: need >= 3 interior bins "
                "(longer window_s or higher fs_hz)"
            )
        floor_lo = math.ceil(bp_lo / bin_hz)
        floor_hi = min(math.floor(bp_hi / bin_hz), n_bins - 1)
        if floor_hi - floor_lo + 1 - (2 * params.floor_exclusion_bins + 1) < 4:
            raise ParameterError(
                f"the band {bp_lo:.3g}-{bp_hi:.3g} Hz leaves fewer than 4 noise-floor bins at "
                f"window_s={params.window_s}; lengthen the window or widen bandpass_halfwidth"
            )
        first = min(search_lo - 1, floor_lo)
        last = max(search_hi + 1, floor_hi)  # inclusive
        sos = bands.bandpass_sos(bp_lo, bp_hi, fs_hz, params.bandpass_order)
        axes.append((sos, first, last, search_lo, search_hi, floor_lo, floor_hi))

    n_axes = f_nominal.shape[0]
    width = max(last - first + 1 for _, first, last, *_ in axes)
    taper = bands.periodic_hann(n)
    columns = np.zeros((n_axes, width), dtype=int)
    search_mask = np.zeros((n_axes, width), dtype=bool)
    inverse_gain = np.zeros((n_axes, width))
    floor_weight = np.zeros((n_axes, width))
    gain_grid = np.zeros((n_axes, _GAIN_GRID_STEPS * (width - 1) + 1))
    noise_gain = np.zeros(n_axes)
    dense = np.linspace(0.0, 0.5 * fs_hz, 16385)
    for i, (sos, first, last, search_lo, search_hi, floor_lo, floor_hi) in enumerate(axes):
        bins = np.arange(first, last + 1)
        used = bins.size
        columns[i] = np.minimum(first + np.arange(width), n_bins - 1)
        search_mask[i, search_lo - first : search_hi - first + 1] = True
        inverse_gain[i, :used] = 1.0 / filter_gain(sos, fs_hz, decimation, bins * bin_hz)
        floor_weight[i, :used] = (bins >= floor_lo) & (bins <= floor_hi)
        grid_hz = (first + np.arange(gain_grid.shape[1]) / _GAIN_GRID_STEPS) * bin_hz
        gain_grid[i] = filter_gain(sos, fs_hz, decimation, grid_hz)
        noise_gain[i] = decimation * float(np.mean(filter_gain(sos, fs_hz, decimation, dense) ** 2))
    return TonePlan(
        f_nominal_hz=f_nominal,
        fs_hz=float(fs_hz),
        decimation=int(decimation),
        sos=np.stack([a[0] for a in axes]),
        taper=taper,
        taper_sum=float(np.sum(taper)),
        taper_sq_sum=float(np.sum(taper**2)),
        bin_hz=float(bin_hz),
        first_bin=np.array([a[1] for a in axes]),
        columns=columns,
        search_lo=np.array([a[3] - a[1] for a in axes]),
        search_hi=np.array([a[4] - a[1] for a in axes]),
        search_mask=search_mask,
        inverse_gain=inverse_gain,
        floor_weight=floor_weight,
        floor_count=floor_weight.sum(axis=1),
        gain_grid=gain_grid,
        noise_gain=noise_gain,
        floor_exclusion_bins=int(params.floor_exclusion_bins),
    )


def _take(values, index):
    """``values[a, w, index[a, w]]`` for ``(n_axes, m, ...)`` index arrays; ``values`` may have
    a leading axis of length 1 in the window dimension (broadcast)."""
    axes = np.arange(index.shape[0])[:, None]
    windows = np.arange(index.shape[1])[None, :] if values.shape[1] > 1 else 0
    return values[axes, windows, index]


def interpolate_gain(plan, frequency_hz):
    """Filter gain ``G`` at arbitrary frequencies from the plan's table, per axis.

    Parameters
    ----------
    plan : TonePlan
        From :func:`tone_plan`.
    frequency_hz : numpy.ndarray
        Frequencies, Hz, ``(n_axes, m)``, inside each axis's used bins.

    Returns
    -------
    numpy.ndarray
        ``G``, dimensionless, ``(n_axes, m)`` (linear interpolation on a 1/100-bin grid: error
        far below 1e-6 for the smooth Butterworth response).
    """
    n_grid = plan.gain_grid.shape[1]
    position = frequency_hz / (plan.bin_hz / _GAIN_GRID_STEPS) - (
        _GAIN_GRID_STEPS * plan.first_bin[:, None]
    )
    cell = np.clip(np.floor(position).astype(int), 0, n_grid - 2)
    frac = position - cell
    flat = plan.gain_grid.ravel()
    index = cell + n_grid * np.arange(frequency_hz.shape[0])[:, None]
    return flat[index] * (1.0 - frac) + flat[index + 1] * frac


def tone_windows(rel_windows_mps2, b_windows_mps2, plan, gain_ratio, gain_sigma):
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
    magnitude = np.abs(spectrum[axes, np.arange(rel.shape[1])[None, :, None],
                                plan.columns[:, None, :]])  # (n_axes, m, K)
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
    excluded = np.sum(floor_sq[ax, np.arange(peak.shape[1])[None, :, None], zone] * zone_valid,
                      axis=-1)
    count = plan.floor_count[:, None] - np.sum(plan.floor_weight[ax, zone] * zone_valid, axis=-1)
    floor_power = np.maximum(np.sum(floor_sq, axis=-1) - excluded, 0.0) / count

    sigma_noise = np.sqrt(2.0 * floor_power) / plan.taper_sum
    tone_power = (np.abs(y_rel) / gain_at_f) ** 2
    snr = np.divide(tone_power, floor_power, out=np.full(peak.shape, np.inf),
                    where=floor_power > 0.0)
    relative_noise = np.divide(sigma_noise, amplitude, out=np.ones(peak.shape),
                               where=amplitude > sigma_noise)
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


def _steady_state_zi(sos, first_sample):
    """State of a constant input equal to ``first_sample`` for ``sosfilt(..., axis=0)``.

    Shape ``(n_sections, 2, *first_sample.shape)``.
    """
    zi_unit = signal.sosfilt_zi(sos)  # (n_sections, 2)
    x0 = np.asarray(first_sample, dtype=float)
    return zi_unit.reshape(zi_unit.shape + (1,) * x0.ndim) * x0


def _steady_state_zi_last(sos, first_sample):
    """As :func:`_steady_state_zi` for channel-major data, ``sosfilt(..., axis=-1)``.

    ``first_sample`` has shape ``(n_channels,)``; the state has shape ``(n_sections, n_channels,
    2)``.
    """
    zi_unit = signal.sosfilt_zi(sos)
    return zi_unit[:, None, :] * np.asarray(first_sample, dtype=float)[None, :, None]


@njit(cache=True)
def _sos_step(sos, zi, x):
    """One sample through an SOS cascade, transposed direct form II (as ``scipy.signal.sosfilt``).

    ``sos`` is ``(n_sections, 6)``, ``zi`` the ``(n_sections, 2)`` state, updated in place.
    """
    for s in range(sos.shape[0]):
        y = sos[s, 0] * x + zi[s, 0]
        zi[s, 0] = sos[s, 1] * x - sos[s, 4] * y + zi[s, 1]
        zi[s, 1] = sos[s, 2] * x - sos[s, 5] * y
        x = y
    return x


@njit(cache=True)
def _pair_block_kernel(
    pair, decimation, hop_blocks, block_phase, sos_fast, zi_fast, sos_cm, zi_cm, hop_acc,
    bp_out, hop_out,
):
    """Per-sample stage of the estimator, fused: filters, differences, block and hop sums.

    The IIR recursions are sequential by nature; one compiled pass replaces about a dozen
    NumPy/SciPy passes and their per-call overhead, and accumulating sample by sample makes the
    sums independent of how the stream is cut into batches. The four full-rate filters of an
    axis run interleaved from one state array, which lets the processor overlap them.

    Parameters
    ----------
    pair : numpy.ndarray
        ``(2·n_axes, n)``: sensor A axes, then sensor B axes, m/s²; ``n`` a multiple of
        ``decimation``.
    decimation : int
        Block length D, samples.
    hop_blocks : int
        Blocks per hop.
    block_phase : int
        Index of the first block of ``pair`` within its hop, ``0 <= block_phase < hop_blocks``.
    sos_fast, zi_fast : numpy.ndarray
        Per axis: band-pass of A, band-pass of B, full-band of A, full-band of B, as SOS
        ``(n_axes, 4, n_sec, 6)`` (shorter cascades padded with identity sections) and states
        ``(n_axes, 4, n_sec, 2)``; the states are updated in place.
    sos_cm, zi_cm : numpy.ndarray
        Common-mode filter at the block rate ``(n_sec, 6)`` and state ``(n_sec, 2·n_axes, 2)``.
    hop_acc : numpy.ndarray
        ``(6, n_axes)`` sums of the hop in progress (see ``_HOP_*``); updated in place.
    bp_out : numpy.ndarray
        ``(2, n_axes, n/D)`` output: block means of band-passed ``B - A`` and of band-passed B.
    hop_out : numpy.ndarray
        ``(n_hops, 6, n_axes)`` output: sums of every hop completed in this call.
    """
    n_axes = pair.shape[0] // 2
    n_blocks = pair.shape[1] // decimation
    n_sec = sos_fast.shape[2]
    inv_d = 1.0 / decimation
    out4 = np.empty(4)
    for i in range(n_axes):
        ib = n_axes + i
        # Contiguous copies of coefficients and states: no views are built per sample, and
        # the compiler sees one state array (no aliasing between the four filters).
        sos4 = sos_fast[i].copy()
        z = zi_fast[i].copy()
        z_cm_a = zi_cm[:, i, :].copy()
        z_cm_b = zi_cm[:, ib, :].copy()
        # Hop sums as local scalars: array elements would chain every sample through memory.
        s_aa, s_ab, s_bb = hop_acc[0, i], hop_acc[1, i], hop_acc[2, i]
        s_dd, s_db, s_fbb = hop_acc[3, i], hop_acc[4, i], hop_acc[5, i]
        hop = 0
        for j in range(n_blocks):
            sum_a = 0.0
            sum_b = 0.0
            sum_bp_d = 0.0
            sum_bp_b = 0.0
            for r in range(decimation):
                t = j * decimation + r
                xa = pair[i, t]
                xb = pair[ib, t]
                for c in range(4):  # transposed direct form II, as scipy.signal.sosfilt
                    v = xa if c % 2 == 0 else xb
                    for k in range(n_sec):
                        y = sos4[c, k, 0] * v + z[c, k, 0]
                        z[c, k, 0] = sos4[c, k, 1] * v - sos4[c, k, 4] * y + z[c, k, 1]
                        z[c, k, 1] = sos4[c, k, 2] * v - sos4[c, k, 5] * y
                        v = y
                    out4[c] = v
                fb_d = out4[3] - out4[2]
                sum_a += xa
                sum_b += xb
                sum_bp_d += out4[1] - out4[0]
                sum_bp_b += out4[1]
                s_dd += fb_d * fb_d
                s_db += fb_d * out4[3]
                s_fbb += out4[3] * out4[3]
            cm_a = _sos_step(sos_cm, z_cm_a, sum_a * inv_d)
            cm_b = _sos_step(sos_cm, z_cm_b, sum_b * inv_d)
            s_aa += cm_a * cm_a
            s_ab += cm_a * cm_b
            s_bb += cm_b * cm_b
            bp_out[0, i, j] = sum_bp_d * inv_d
            bp_out[1, i, j] = sum_bp_b * inv_d
            if (block_phase + j) % hop_blocks == hop_blocks - 1:
                hop_out[hop, 0, i], hop_out[hop, 1, i], hop_out[hop, 2, i] = s_aa, s_ab, s_bb
                hop_out[hop, 3, i], hop_out[hop, 4, i], hop_out[hop, 5, i] = s_dd, s_db, s_fbb
                s_aa = s_ab = s_bb = s_dd = s_db = s_fbb = 0.0
                hop += 1
        hop_acc[0, i], hop_acc[1, i], hop_acc[2, i] = s_aa, s_ab, s_bb
        hop_acc[3, i], hop_acc[4, i], hop_acc[5, i] = s_dd, s_db, s_fbb
        zi_fast[i] = z
        zi_cm[:, i, :] = z_cm_a
        zi_cm[:, ib, :] = z_cm_b


def _pad_sections(sos, n_sections):
    """Append identity sections (y = x, state stays 0) up to ``n_sections``: same output."""
    identity = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    return np.concatenate([sos, np.repeat(identity, n_sections - sos.shape[0], axis=0)])


# Rows of a hop's sums: common-mode a², a·b, b² (gain regression, block rate) and full-band d²,
# d·b, b² with d = x_B - x_A (full rate).
_HOP_CM_AA, _HOP_CM_AB, _HOP_CM_BB, _HOP_FB_DD, _HOP_FB_DB, _HOP_FB_BB = range(6)


class DisplacementEstimator:
    """Streaming relative-displacement estimator for one or more accelerometer-pair axes.

    Feed batches of both sensors' samples with :meth:`process`; every completed window (length
    ``params.window_s``, hop ``(1 - overlap)·window_s``, an integer number of hops per window)
    yields one row of :class:`DisplacementWindows`. Filters run causally with carried state;
    samples short of a block, blocks short of a hop and partial windows are carried over, so the
    result does not depend on how the stream is cut into batches; :meth:`state_dict` exports the
    whole state.

    Work per sample (compiled kernel): band-pass and full-band filters of both sensors, the
    differences, block means and hop sums. Per block of ``D`` samples (:func:`choose_decimation`):
    the common-mode filter. Per hop: one gain-regression step. Per window: spectrum,
    demodulation and uncertainty, all axes in one batch.

    "Axes" are independent pair channels sharing a sample clock: the two axes of a dual-axis
    member, or every pair-axis of a vehicle at once (e.g. ``f_nominal_hz`` of length 10 for the
    bearing, both metalastiks, the damper mounts and the bumpers), which shares the per-call
    overhead and is the fast way to run a whole vehicle.

    The gain ratio is applied per window as ``a_B/k - a_A = (a_B - a_A) + (1/k - 1)·a_B`` on the
    filtered signals (the filters are linear), so a window is corrected with the ratio known at
    its end and the small correction term is never a difference of large numbers.

    Parameters
    ----------
    f_nominal_hz : float or array_like
        Nominal member frequency per axis, Hz: a scalar for one axis, shape ``(n_axes,)``
        otherwise (e.g. ``[12.0, 18.0]`` for a metalastik's lateral and vertical modes, research
        note section 4.1).
    fs_hz : float
        Sample rate of both sensors, Hz (same clock).
    params : DisplacementParams, optional
        Settings.
    t0_s : float, optional
        Vehicle-clock time of the first sample, s.

    Examples
    --------
    >>> est = DisplacementEstimator(15.0, 1000.0)
    >>> rows = est.process(acc_a, acc_b)          # doctest: +SKIP
    >>> rows.amplitude_m[rows.valid[:, 0], 0]     # doctest: +SKIP
    """

    def __init__(self, f_nominal_hz, fs_hz, params=None, t0_s=0.0):
        params = DisplacementParams() if params is None else params
        if not isinstance(params, DisplacementParams):
            raise ParameterError(f"params must be a DisplacementParams, was {type(params)}")
        if not (np.isfinite(fs_hz) and fs_hz > 0.0):
            raise ParameterError(f"fs_hz must be positive and finite, was {fs_hz!r}")
        if not np.isfinite(t0_s):
            raise ParameterError(f"t0_s must be finite, was {t0_s!r}")
        f_nominal = np.atleast_1d(np.asarray(f_nominal_hz, dtype=float))
        if f_nominal.ndim != 1 or f_nominal.size == 0:
            raise DimensionError(
                f"f_nominal_hz must be a scalar or shape (n_axes,), had {f_nominal.shape}"
            )
        if not np.all(np.isfinite(f_nominal) & (f_nominal > 0.0)):
            raise ParameterError(f"f_nominal_hz must be positive and finite, was {f_nominal_hz!r}")
        self._f_nominal_hz = f_nominal
        self._fs_hz = float(fs_hz)
        self._params = params
        self._t0_s = float(t0_s)
        window = int(round(params.window_s * self._fs_hz))
        hop = max(1, int(round(window * (1.0 - params.overlap))))
        if window % hop:
            raise ParameterError(
                f"window_s and overlap give a window of {window} and a hop of {hop} samples: the "
                "window must be a whole number of hops (overlap 0, 1/2, 2/3, 3/4, ...)"
            )
        self._decimation = choose_decimation(f_nominal, self._fs_hz, params)
        self._plan = tone_plan(f_nominal, self._fs_hz, params, self._decimation)
        self._window, self._hop = window, hop
        self._window_blocks = window // self._decimation
        self._hop_blocks = hop // self._decimation
        self._hops_per_window = window // hop
        fs_d = self._fs_hz / self._decimation
        if params.common_mode_hi_hz >= 0.5 * fs_d:
            raise ParameterError(
                f"common_mode_hi_hz={params.common_mode_hi_hz} is above the decimated Nyquist "
                f"frequency {0.5 * fs_d} Hz"
            )
        self._sos_cm = bands.band_sos(
            params.common_mode_lo_hz, params.common_mode_hi_hz, fs_d,
            params.common_mode_order_lo, params.common_mode_order_hi,
        )
        sos_fb = bands.double_integrator_sos(
            params.fullband_highpass_hz, self._fs_hz, params.fullband_order
        )
        n_sec = max(sos_fb.shape[0], self._plan.sos.shape[1])
        self._sos_fast = np.stack([
            np.stack([_pad_sections(bp, n_sec)] * 2 + [_pad_sections(sos_fb, n_sec)] * 2)
            for bp in self._plan.sos
        ])  # (n_axes, 4, n_sec, 6): band-pass A, B; full band A, B
        settle_s = params.settle_time_constants * max(
            bands.slowest_time_constant_s(sos, self._fs_hz) for sos in self._plan.sos
        )
        self._settle_samples = int(math.ceil(settle_s * self._fs_hz))
        # The common-mode filter's start transient (about 1.6 s per time constant at 0.1 Hz)
        # differs between A and B whenever relative motion is present, and biases the slope:
        # the regression takes only hops that start after it has died out.
        cm_settle_s = params.settle_time_constants * bands.slowest_time_constant_s(
            self._sos_cm, fs_d
        )
        self._gain_settle_blocks = int(math.ceil(cm_settle_s * fs_d))
        self._gain_decay_per_hop = math.exp(-self._hop / (params.gain_memory_s * self._fs_hz))
        self._reset()

    def _reset(self):
        n_axes = self.n_axes
        self._n_total = 0
        self._n_hops = 0  # completed hops since the stream start
        self._pending = np.zeros((2 * n_axes, 0))
        self._buffer = np.zeros((2, n_axes, 0))  # band-pass block means, from _buffer_start
        self._buffer_start = 0
        self._hop_acc = np.zeros((6, n_axes))
        self._fb_history = np.zeros((0, 3, n_axes))  # full-band sums of the latest hops
        self._zi_cm = np.zeros((self._sos_cm.shape[0], 2 * n_axes, 2))
        self._zi_fast = np.zeros((*self._sos_fast.shape[:3], 2))
        self._gain_sums = np.zeros((3, n_axes))
        self._gain_weight = 0.0
        self._gain_weight_sq = 0.0

    @property
    def n_axes(self):
        """Number of pair axes."""
        return self._f_nominal_hz.shape[0]

    @property
    def fs_hz(self):
        """Sample rate, Hz."""
        return self._fs_hz

    @property
    def params(self):
        """Settings (:class:`DisplacementParams`)."""
        return self._params

    @property
    def window_samples(self):
        """Window length L, samples."""
        return self._window

    @property
    def hop_samples(self):
        """Hop between window ends, samples."""
        return self._hop

    @property
    def decimation(self):
        """Block-mean factor D of the band analysis."""
        return self._decimation

    def _as_channels(self, acc, name):
        """Validate a time-major batch and return it channel-major, shape (n_axes, n)."""
        if np.iscomplexobj(acc):
            raise DataError(f"{name} must be real, was complex")
        x = np.asarray(acc, dtype=float)
        if x.ndim == 1 and self.n_axes == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.n_axes:
            raise DimensionError(
                f"{name} must have shape (n_samples, {self.n_axes})"
                + (" or (n_samples,)" if self.n_axes == 1 else "")
                + f", had {np.shape(acc)}"
            )
        if not np.isfinite(x).all():
            raise DataError(f"{name} contains non-finite samples; fill or drop dropouts first")
        return x.T

    def process(self, acc_a_mps2, acc_b_mps2):
        """Consume a batch of both sensors and return the windows it completes.

        Parameters
        ----------
        acc_a_mps2, acc_b_mps2 : array_like
            Accelerations of sensors A and B along the member axes, m/s², shape
            ``(n_samples, n_axes)`` (or ``(n_samples,)`` for one axis); any ``n_samples >= 0``.

        Returns
        -------
        DisplacementWindows
            Zero or more windows, in time order.
        """
        a = self._as_channels(acc_a_mps2, "acc_a_mps2")
        b = self._as_channels(acc_b_mps2, "acc_b_mps2")
        if a.shape != b.shape:
            raise DimensionError(
                "acc_a_mps2 and acc_b_mps2 must have the same shape, had "
                f"{np.shape(acc_a_mps2)} and {np.shape(acc_b_mps2)}"
            )
        if a.shape[1] == 0:
            return self._empty()
        if self._n_total == 0:
            self._start_filters(a[:, 0], b[:, 0])
        self._n_total += a.shape[1]
        pair = np.concatenate([self._pending, np.concatenate([a, b])], axis=1)
        d = self._decimation
        n_use = pair.shape[1] // d * d
        self._pending = pair[:, n_use:].copy()
        if n_use == 0:
            return self._empty()
        blocks_before = self._buffer_start + self._buffer.shape[2]
        n_blocks = n_use // d
        phase = blocks_before % self._hop_blocks
        n_new_hops = (phase + n_blocks) // self._hop_blocks
        bp = np.empty((2, self.n_axes, n_blocks))
        hop_sums = np.empty((n_new_hops, 6, self.n_axes))
        _pair_block_kernel(
            np.ascontiguousarray(pair[:, :n_use]), d, self._hop_blocks, phase,
            self._sos_fast, self._zi_fast, self._sos_cm, self._zi_cm,
            self._hop_acc, bp, hop_sums,
        )
        self._buffer = np.concatenate([self._buffer, bp], axis=2)
        if n_new_hops == 0:
            return self._empty()
        return self._complete_hops(hop_sums)

    def _start_filters(self, a0, b0):
        pair0 = np.concatenate([a0, b0])
        self._zi_cm = _steady_state_zi_last(self._sos_cm, pair0)
        for i in range(self.n_axes):
            for c, x0 in enumerate((a0[i], b0[i], a0[i], b0[i])):
                self._zi_fast[i, c] = signal.sosfilt_zi(self._sos_fast[i, c]) * x0

    def _complete_hops(self, hop_sums):
        """Gain update for every completed hop, then the windows that end on them."""
        first_hop = self._n_hops
        n_new = hop_sums.shape[0]
        self._n_hops += n_new
        gain_ratio, gain_sigma = self._update_gain(hop_sums, first_hop)

        # Full-band sums over the last hops_per_window hops, for every hop that ends a window.
        history = np.concatenate([self._fb_history, hop_sums[:, _HOP_FB_DD:]], axis=0)
        self._fb_history = history[max(0, history.shape[0] - self._hops_per_window + 1):].copy()
        ends = np.arange(first_hop, first_hop + n_new)  # global hop index
        ends_window = ends >= self._hops_per_window - 1
        if not np.any(ends_window):
            return self._empty()
        ends = ends[ends_window]
        gain_ratio, gain_sigma = gain_ratio[ends_window], gain_sigma[ends_window]
        m = ends.shape[0]
        # Row r of the sliding view sums history rows r .. r + hops_per_window - 1; summing the
        # same few numbers in the same order keeps the result independent of the batching.
        per_window = np.lib.stride_tricks.sliding_window_view(
            history, self._hops_per_window, axis=0
        ).sum(axis=-1)
        fb_sums = per_window[per_window.shape[0] - m :]  # (m, 3, n_axes)

        # Band-passed windows ending on those hops, as strided views of the block buffer.
        length, hop = self._window_blocks, self._hop_blocks
        first_start = (int(ends[0]) + 1) * hop - length - self._buffer_start
        views = np.lib.stride_tricks.sliding_window_view(self._buffer, length, axis=2)
        views = views[:, :, first_start : first_start + (m - 1) * hop + 1 : hop]
        excess = (1.0 / gain_ratio - 1.0).T  # (n_axes, m): a_B/k - a_A = d + excess·a_B
        rel = views[0] + excess[:, :, None] * views[1]
        out = tone_windows(rel, views[1], self._plan, gain_ratio.T, gain_sigma.T)
        fields = {name: out[name].T for name in (
            "amplitude_m", "sigma_m", "frequency_hz", "snr", "band_amplitude_m")}

        mean_square = (
            fb_sums[:, 0] + 2.0 * excess.T * fb_sums[:, 1] + excess.T**2 * fb_sums[:, 2]
        ) / self._window
        end_samples = (ends + 1) * self._hop
        settled = (end_samples - self._window >= self._settle_samples)[:, None]
        valid = (
            settled
            & out["peak_inside"].T
            & (fields["snr"] >= self._params.min_snr)
            & (fields["sigma_m"] <= self._params.max_relative_sigma * fields["amplitude_m"])
        )
        keep_from = (self._n_hops + 1) * hop - length  # first block of the next window
        drop = max(0, keep_from - self._buffer_start)
        self._buffer = self._buffer[:, :, drop:].copy()
        self._buffer_start += drop
        return DisplacementWindows(
            t_s=self._t0_s + end_samples / self._fs_hz,
            gain_ratio=gain_ratio,
            gain_sigma=gain_sigma,
            fullband_rms_m=np.sqrt(np.maximum(mean_square, 0.0)),
            valid=valid,
            **fields,
        )

    def _update_gain(self, hop_sums, first_hop):
        """Exponentially weighted regression sums after each new hop; ratio and 1-σ per hop."""
        n_new = hop_sums.shape[0]
        if not self._params.calibrate_gain:
            return (np.ones((n_new, self.n_axes)),
                    np.full((n_new, self.n_axes), self._params.gain_prior_sigma))
        sums = np.empty((n_new, 3, self.n_axes))
        weight = np.empty(n_new)
        weight_sq = np.empty(n_new)
        decay = self._gain_decay_per_hop
        for j in range(n_new):  # one step per hop (about one per second), not per sample
            if (first_hop + j) * self._hop_blocks >= self._gain_settle_blocks:
                self._gain_sums = decay * self._gain_sums + hop_sums[j, :_HOP_FB_DD]
                self._gain_weight = decay * self._gain_weight + self._hop_blocks
                self._gain_weight_sq = decay**2 * self._gain_weight_sq + self._hop_blocks
            sums[j], weight[j], weight_sq[j] = (
                self._gain_sums, self._gain_weight, self._gain_weight_sq
            )
        effective = weight**2 / np.maximum(weight_sq, 1.0)
        return gain_ratio_from_sums(
            sums[:, 0], sums[:, 1], sums[:, 2], effective[:, None],
            self._params.common_mode_hi_hz - self._params.common_mode_lo_hz,
            self._fs_hz / self._decimation, self._params.gain_prior_sigma,
        )

    def _empty(self):
        shape = (0, self.n_axes)
        return DisplacementWindows(
            t_s=np.zeros(0),
            amplitude_m=np.zeros(shape),
            sigma_m=np.zeros(shape),
            frequency_hz=np.zeros(shape),
            snr=np.zeros(shape),
            gain_ratio=np.zeros(shape),
            gain_sigma=np.zeros(shape),
            band_amplitude_m=np.zeros(shape),
            fullband_rms_m=np.zeros(shape),
            valid=np.zeros(shape, dtype=bool),
        )

    # -- checkpointing -------------------------------------------------------------------------

    def _config(self):
        return {
            "f_nominal_hz": [float(f) for f in self._f_nominal_hz],
            "fs_hz": self._fs_hz,
            "t0_s": self._t0_s,
            "params": dataclasses.asdict(self._params),
        }

    _ARRAYS = ("pending", "buffer", "hop_acc", "fb_history", "zi_cm", "zi_fast", "gain_sums")

    def state_dict(self):
        """Complete state as plain Python scalars, lists, dicts and numpy arrays (copies).

        Returns
        -------
        dict
            Restores exactly with :meth:`load_state_dict` or :meth:`from_state_dict`.
        """
        return {
            "format": _STATE_FORMAT,
            **self._config(),
            "n_total": int(self._n_total),
            "n_hops": int(self._n_hops),
            "buffer_start": int(self._buffer_start),
            **{key: getattr(self, "_" + key).copy() for key in self._ARRAYS},
            "gain_weight": float(self._gain_weight),
            "gain_weight_sq": float(self._gain_weight_sq),
        }

    def load_state_dict(self, state):
        """Restore a state written by :meth:`state_dict` of an identically configured estimator.

        Parameters
        ----------
        state : dict
            From :meth:`state_dict`.

        Raises
        ------
        StateError
            If the format or the configuration differs, or the arrays are inconsistent.
        """
        if not isinstance(state, dict) or state.get("format") != _STATE_FORMAT:
            raise StateError(f"not a DisplacementEstimator state (format {_STATE_FORMAT!r})")
        for key, value in self._config().items():
            if state.get(key) != value:
                raise StateError(
                    f"checkpoint {key} = {state.get(key)!r} differs from this estimator's {value!r}"
                )
        n_axes = self.n_axes
        arrays = {}
        for key in self._ARRAYS:
            if key not in state:
                raise StateError(f"checkpoint lacks {key!r}")
            arrays[key] = np.array(state[key], dtype=float)
        fixed = ("hop_acc", "zi_cm", "zi_fast", "gain_sums")
        for key in fixed:
            expected = getattr(self, "_" + key).shape
            if arrays[key].shape != expected:
                raise StateError(
                    f"checkpoint {key} has shape {arrays[key].shape}, expected {expected}"
                )
        pending, buffer = arrays["pending"], arrays["buffer"]
        history = arrays["fb_history"]
        if (pending.ndim != 2 or pending.shape[0] != 2 * n_axes
                or pending.shape[1] >= self._decimation
                or buffer.ndim != 3 or buffer.shape[:2] != (2, n_axes)
                or history.ndim != 3 or history.shape[1:] != (3, n_axes)):
            raise StateError("checkpoint pending/buffer/fb_history arrays have wrong shapes")
        n_total, n_hops = int(state["n_total"]), int(state["n_hops"])
        buffer_start = int(state["buffer_start"])
        blocks = buffer_start + buffer.shape[2]
        if blocks * self._decimation + pending.shape[1] != n_total or (
            blocks // self._hop_blocks != n_hops
        ):
            raise StateError(
                f"checkpoint counters (n_total={n_total}, n_hops={n_hops}, {blocks} blocks, "
                f"{pending.shape[1]} pending samples) are inconsistent"
            )
        self._n_total, self._n_hops, self._buffer_start = n_total, n_hops, buffer_start
        for key, value in arrays.items():
            setattr(self, "_" + key, value)
        self._gain_weight = float(state["gain_weight"])
        self._gain_weight_sq = float(state["gain_weight_sq"])

    @classmethod
    def from_state_dict(cls, state):
        """Build an estimator from a :meth:`state_dict` alone (configuration included).

        Parameters
        ----------
        state : dict
            From :meth:`state_dict`.

        Returns
        -------
        DisplacementEstimator
        """
        if not isinstance(state, dict) or state.get("format") != _STATE_FORMAT:
            raise StateError(f"not a DisplacementEstimator state (format {_STATE_FORMAT!r})")
        estimator = cls(
            state["f_nominal_hz"],
            state["fs_hz"],
            DisplacementParams(**state["params"]),
            state["t0_s"],
        )
        estimator.load_state_dict(state)
        return estimator


def estimate_displacement(acc_a_mps2, acc_b_mps2, f_nominal_hz, fs_hz, params=None, t0_s=0.0):
    """Batch convenience: run a fresh :class:`DisplacementEstimator` over a whole record.

    Parameters
    ----------
    acc_a_mps2, acc_b_mps2 : array_like
        Accelerations of sensors A and B, m/s², ``(n_samples, n_axes)`` or ``(n_samples,)``.
    f_nominal_hz : float or array_like
        Nominal member frequency per axis, Hz.
    fs_hz : float
        Sample rate, Hz.
    params : DisplacementParams, optional
        Settings.
    t0_s : float, optional
        Time of the first sample, s.

    Returns
    -------
    DisplacementWindows
    """
    estimator = DisplacementEstimator(f_nominal_hz, fs_hz, params, t0_s)
    return estimator.process(acc_a_mps2, acc_b_mps2)
