"""Band-extraction helpers: filter design, filter gain, tone tracking and demodulation.

Pure functions shared by the displacement estimators (:mod:`articulation.signal.displacement`).
The design follows ``docs/research/sensors-and-estimation.md``:

* section 2.2: a band-pass around the member frequency, then a frequency-tracking lock-in
  (find the spectral peak, demodulate at the *measured* frequency);
* section 2.4: full-band double integration with a high-pass below the band of interest.

All frequencies are in Hz, sample rates in Hz, signals in SI units. Arrays are time-major
``(n_samples, ...)`` for streams; windowed data carry the window samples on the *last* axis.
"""

import math

import numpy as np
import numpy.typing as npt
from scipy import signal

from articulation.errors import DimensionError, ParameterError

#: Half-width of the periodic Hann window's main lobe in DFT bins. A tone's energy sits within
#: +-2 bins of its nearest bin; one more bin of margin keeps the first side lobe (-31.5 dB) out
#: of a noise-floor estimate.
HANN_FLOOR_EXCLUSION_BINS = 3

# Numerov (fourth-order) double integrator: y[n] - 2y[n-1] + y[n-2] = dt²/12 (a[n] + 10a[n-1] +
# a[n-2]). Its magnitude error against 1/ω² is about (ωΔt)⁴/240, against -(ωΔt)²/6 for the
# bilinear (trapezoidal) pair, i.e. 1e-5 instead of 1 % at 40 Hz and 1 kHz.
_NUMEROV_ZEROS = (-5.0 + math.sqrt(24.0), -5.0 - math.sqrt(24.0))


def _check_fs(fs_hz):
    if not (np.isfinite(fs_hz) and fs_hz > 0.0):
        raise ParameterError(f"fs_hz must be positive and finite, was {fs_hz!r}")


def bandpass_sos(f_lo_hz: float, f_hi_hz: float, fs_hz: float, order: int = 2) -> np.ndarray:
    """Butterworth band-pass as second-order sections (causal, for streaming with ``zi``).

    Parameters
    ----------
    f_lo_hz, f_hi_hz : float
        Lower and upper -3 dB edges, Hz; ``0 < f_lo_hz < f_hi_hz < fs_hz / 2``.
    fs_hz : float
        Sample rate, Hz.
    order : int
        Order of the low-pass prototype; the band-pass has ``2 * order`` poles and ``order``
        sections (the skirts fall by ``order * 6`` dB per octave).

    Returns
    -------
    numpy.ndarray
        SOS array, shape ``(order, 6)``.

    Raises
    ------
    ParameterError
        If the edges are not strictly ordered inside ``(0, fs_hz / 2)`` or ``order < 1``.
    """
    _check_fs(fs_hz)
    if not (0.0 < f_lo_hz < f_hi_hz < 0.5 * fs_hz):
        raise ParameterError(
            "band edges must satisfy 0 < f_lo_hz < f_hi_hz < fs_hz/2, "
            f"were f_lo_hz={f_lo_hz!r}, f_hi_hz={f_hi_hz!r}, fs_hz={fs_hz!r}"
        )
    if int(order) != order or order < 1:
        raise ParameterError(f"order must be a positive integer, was {order!r}")
    return signal.butter(int(order), [f_lo_hz, f_hi_hz], btype="bandpass", fs=fs_hz, output="sos")


def band_sos(
    f_lo_hz: float, f_hi_hz: float, fs_hz: float, order_lo: int = 1, order_hi: int = 4
) -> np.ndarray:
    """Band-pass built from a Butterworth high-pass and a Butterworth low-pass of separate orders.

    Used for the common-mode (vehicle-body) band of the gain regression: a gentle high-pass only
    has to remove sensor offsets, while the low-pass edge must reject the member band steeply
    (``order_hi·6`` dB per octave), because relative motion leaking into this band biases the
    regression (docs/estimators-displacement.md).

    Parameters
    ----------
    f_lo_hz, f_hi_hz : float
        High-pass and low-pass -3 dB corners, Hz; ``0 < f_lo_hz < f_hi_hz < fs_hz / 2``.
    fs_hz : float
        Sample rate, Hz.
    order_lo, order_hi : int
        Orders of the high-pass and the low-pass, ``>= 1``.

    Returns
    -------
    numpy.ndarray
        SOS array, shape ``(ceil((order_lo + order_hi) / 2), 6)``.
    """
    _check_fs(fs_hz)
    if not (0.0 < f_lo_hz < f_hi_hz < 0.5 * fs_hz):
        raise ParameterError(
            "band edges must satisfy 0 < f_lo_hz < f_hi_hz < fs_hz/2, "
            f"were f_lo_hz={f_lo_hz!r}, f_hi_hz={f_hi_hz!r}, fs_hz={fs_hz!r}"
        )
    for name, value in (("order_lo", order_lo), ("order_hi", order_hi)):
        if int(value) != value or value < 1:
            raise ParameterError(f"{name} must be a positive integer, was {value!r}")
    z_hp, p_hp, k_hp = signal.butter(int(order_lo), f_lo_hz, "highpass", fs=fs_hz, output="zpk")
    z_lp, p_lp, k_lp = signal.butter(int(order_hi), f_hi_hz, "lowpass", fs=fs_hz, output="zpk")
    return signal.zpk2sos(np.r_[z_hp, z_lp], np.r_[p_hp, p_lp], k_hp * k_lp)


def double_integrator_sos(highpass_hz: float, fs_hz: float, order: int = 4) -> np.ndarray:
    """Acceleration-to-displacement filter: Butterworth high-pass times a double integrator.

    The transfer function is ``HP_n(z) · N(z)`` with ``HP_n`` the digital Butterworth high-pass of
    order ``n`` (bilinear, pre-warped) and ``N(z) = Δt²/12 · (z² + 10z + 1)/(z - 1)²`` the Numerov
    double integrator. Two of the high-pass zeros at ``z = 1`` cancel the integrator's double pole
    exactly (the cancelled form is built directly), so the filter is stable, and for ``n >= 4`` a
    constant acceleration offset *and* a linear drift give zero displacement in steady state; ``n
    = 3`` rejects the offset only. Above the corner it is ``-1/ω²`` to about ``(ωΔt)⁴/240``.
    This is the frequency-domain rule ``X(f) = -A(f)/(2πf)²`` of research note section 2.4 in a
    causal, streamable form (paper eq 29 applied per spectral component).

    Parameters
    ----------
    highpass_hz : float
        High-pass corner, Hz; ``0 < highpass_hz < fs_hz / 2``.
    fs_hz : float
        Sample rate, Hz.
    order : int
        High-pass order, ``>= 3``.

    Returns
    -------
    numpy.ndarray
        SOS array, shape ``(ceil(order / 2), 6)``; input m/s², output m.

    Raises
    ------
    ParameterError
        If the corner is outside ``(0, fs_hz / 2)`` or ``order < 3``.
    """
    _check_fs(fs_hz)
    if not (0.0 < highpass_hz < 0.5 * fs_hz):
        raise ParameterError(
            f"highpass_hz must lie in (0, fs_hz/2) = (0, {0.5 * fs_hz}), was {highpass_hz!r}"
        )
    if int(order) != order or order < 3:
        raise ParameterError(f"order must be an integer >= 3, was {order!r}")
    order = int(order)
    _, p_hp, k_hp = signal.butter(order, highpass_hz, btype="highpass", fs=fs_hz, output="zpk")
    dt_s = 1.0 / fs_hz
    zeros = np.concatenate([np.ones(order - 2), np.asarray(_NUMEROV_ZEROS)])
    gain = k_hp * dt_s**2 / 12.0
    return signal.zpk2sos(zeros, p_hp, gain)  # type: ignore[arg-type]  # stubs: real poles only


def sos_response(sos: npt.ArrayLike, frequency_hz: npt.ArrayLike, fs_hz: float) -> np.ndarray:
    """Complex frequency response of an SOS filter at arbitrary frequencies.

    Parameters
    ----------
    sos : numpy.ndarray
        SOS array, shape ``(n_sections, 6)``.
    frequency_hz : array_like
        Frequencies, Hz, any shape.
    fs_hz : float
        Sample rate, Hz.

    Returns
    -------
    numpy.ndarray
        Complex response, same shape as ``frequency_hz``.
    """
    sos = np.asarray(sos, dtype=float)
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise DimensionError(f"sos must have shape (n_sections, 6), had {sos.shape}")
    _check_fs(fs_hz)
    f = np.asarray(frequency_hz, dtype=float)
    z1 = np.exp(-2j * np.pi * f / fs_hz)  # z^-1
    z2 = z1 * z1
    h = np.ones(f.shape, dtype=complex)
    for b0, b1, b2, _, a1, a2 in sos:  # loop over a handful of sections, not samples
        h *= (b0 + b1 * z1 + b2 * z2) / (1.0 + a1 * z1 + a2 * z2)
    return h


def block_mean_gain(frequency_hz: npt.ArrayLike, fs_hz: float, factor: int) -> np.ndarray:
    """Magnitude response of a ``factor``-sample block mean (boxcar), evaluated at full rate.

    Averaging blocks of ``D`` samples and keeping one value per block is a boxcar FIR
    ``h = 1/D`` (D taps) followed by down-sampling; its gain is
    ``|sin(πfD/fs) / (D·sin(πf/fs))|``, with nulls on the multiples of ``fs/D``, exactly where
    the down-sampled spectrum folds.

    Parameters
    ----------
    frequency_hz : array_like
        Frequencies, Hz, any shape, ``0 <= f < fs_hz``.
    fs_hz : float
        Full sample rate, Hz.
    factor : int
        Block length D, samples, ``>= 1``.

    Returns
    -------
    numpy.ndarray
        Gain, dimensionless, same shape as ``frequency_hz``.
    """
    _check_fs(fs_hz)
    if int(factor) != factor or factor < 1:
        raise ParameterError(f"factor must be a positive integer, was {factor!r}")
    x = np.pi * np.asarray(frequency_hz, dtype=float) / fs_hz
    den = factor * np.sin(x)
    safe = np.abs(den) > 1e-300
    return np.abs(np.divide(np.sin(factor * x), den, out=np.ones(x.shape), where=safe))


def slowest_time_constant_s(sos: npt.ArrayLike, fs_hz: float) -> float:
    """Time constant of the slowest pole of an SOS filter, s (how long a transient lasts).

    Parameters
    ----------
    sos : numpy.ndarray
        SOS array, shape ``(n_sections, 6)``, stable.
    fs_hz : float
        Sample rate, Hz.

    Returns
    -------
    float
        ``-1 / (fs_hz · ln max|p|)``, s.
    """
    poles = np.concatenate([np.roots(np.r_[1.0, s[4], s[5]]) for s in np.asarray(sos)])
    radius = float(np.max(np.abs(poles)))
    if radius >= 1.0:
        raise ParameterError(f"sos has a pole on or outside the unit circle (|p| = {radius})")
    return -1.0 / (fs_hz * math.log(radius))


def periodic_hann(n_samples: int) -> np.ndarray:
    """Periodic (DFT-even) Hann window, the one the ratio interpolation below is exact for.

    Parameters
    ----------
    n_samples : int
        Window length, samples, ``>= 4``.

    Returns
    -------
    numpy.ndarray
        Shape ``(n_samples,)``, dimensionless.
    """
    if int(n_samples) != n_samples or n_samples < 4:
        raise ParameterError(f"n_samples must be an integer >= 4, was {n_samples!r}")
    return signal.get_window("hann", int(n_samples), fftbins=True)


def hann_peak_offset_bins(
    peak_magnitude: npt.ArrayLike, neighbour_magnitude: npt.ArrayLike
) -> np.ndarray:
    """Fractional offset of a tone from its largest DFT bin, periodic Hann window (ratio method).

    For a tone at ``k + δ`` bins the periodic Hann DFT magnitudes satisfy
    ``|X[k+1]| / |X[k]| = (1 + δ) / (2 - δ)``, so ``δ = (2α - 1)/(1 + α)`` with ``α`` the ratio of
    the larger neighbour to the peak (Grandke's interpolation). Exact for a noiseless stationary
    tone up to O(1/L²) kernel and negative-frequency-image terms.

    Parameters
    ----------
    peak_magnitude, neighbour_magnitude : array_like
        ``|X[k]|`` and the larger of ``|X[k-1]|``, ``|X[k+1]|`` (any common shape, any unit).

    Returns
    -------
    numpy.ndarray
        ``δ`` in bins, towards the neighbour, clipped to ``[-0.5, 0.5]``. Noise can push it
        slightly negative (tone close to the bin centre).
    """
    peak = np.asarray(peak_magnitude, dtype=float)
    alpha = np.divide(neighbour_magnitude, peak, out=np.zeros(peak.shape), where=peak > 0.0)
    return np.clip((2.0 * alpha - 1.0) / (1.0 + alpha), -0.5, 0.5)


def _grid_split(n):
    """Factor ``n = q·b`` with ``b`` the divisor of ``n`` nearest ``√n`` (``b = n`` if prime)."""
    root = math.isqrt(n)
    for offset in range(root):
        for b in (root - offset, root + offset + 1):
            if 1 < b < n and n % b == 0:
                return n // b, b
    return 1, n


def demodulate(
    windows: npt.ArrayLike, frequency_hz: npt.ArrayLike, fs_hz: float, taper: npt.ArrayLike | None
) -> np.ndarray:
    """Windowed synchronous demodulation (one DFT coefficient) at per-window frequencies.

    Computes ``Y = Σ_n w[n]·x[n]·exp(-j 2π f n / fs)`` for every window: the lock-in of research
    note section 2.2 with a taper, at a frequency that need not fall on a DFT bin. The phase is
    referred to the first sample of each window. With ``n = q·b + r`` the reference factorises
    as ``exp(-jωqb)·exp(-jωr)``, so a window needs ``q + b ≈ 2√L`` complex exponentials and one
    small matrix product instead of ``L`` exponentials.

    Parameters
    ----------
    windows : numpy.ndarray
        Real samples, shape ``(..., L)``, any unit.
    frequency_hz : array_like
        Demodulation frequency, Hz, shape broadcastable against ``windows.shape[:-1]`` from the
        right (e.g. ``(m,)`` for windows of shape ``(c, m, L)``).
    fs_hz : float
        Sample rate, Hz.
    taper : numpy.ndarray or None
        Window function, shape ``(L,)``, dimensionless; None if ``windows`` are already tapered.

    Returns
    -------
    numpy.ndarray
        Complex ``Y``, shape ``windows.shape[:-1]``, unit of ``windows``. For a tone of amplitude
        ``A`` at ``f``, ``|Y| = A·Σw/2`` (up to the negative-frequency image, negligible when
        ``f·T`` spans several cycles).
    """
    x = np.asarray(windows, dtype=float)
    n = x.shape[-1]
    if taper is not None:
        taper = np.asarray(taper, dtype=float)
        if taper.shape != (n,):
            raise DimensionError(f"taper must have shape ({n},), had {taper.shape}")
        x = x * taper
    _check_fs(fs_hz)
    q, b = _grid_split(n)
    omega = (2.0 * np.pi / fs_hz) * np.asarray(frequency_hz, dtype=float)[..., None]
    fine = np.exp(-1j * omega * np.arange(b))  # (..., b)
    coarse = np.exp(-1j * omega * (b * np.arange(q)))  # (..., q)
    grid = x.reshape(*x.shape[:-1], q, b)
    rows = (grid @ fine[..., None])[..., 0]  # (..., q)
    return np.sum(rows * coarse, axis=-1)
