"""The tone estimator's plan: decimation, band-passes, window and DFT bin sets per axis.

Computed once per estimator from the nominal member frequencies (research note
``sensors-and-estimation.md`` section 4.1) and the settings; :func:`interpolate_gain` reads the
filter gain at a tracked frequency from the plan's table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from articulation.errors import ParameterError
from articulation.signal import bands

if TYPE_CHECKING:
    from articulation.signal.displacement.params import DisplacementParams

#: Down-sampled rate of the band analysis must exceed this multiple of the upper band-pass edge
#: (automatic ``decimation``). At 6x, content that folds onto the member band is attenuated by
#: the band-pass skirt times the block-mean null, e.g. by about 60 dB for 15 Hz at 1 kHz.
ALIAS_MARGIN = 6.0


def choose_decimation(f_nominal_hz: npt.ArrayLike, fs_hz: float, params: DisplacementParams) -> int:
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


def filter_gain(
    sos: np.ndarray, fs_hz: float, decimation: int, frequency_hz: npt.ArrayLike
) -> np.ndarray:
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


def tone_plan(
    f_nominal_hz: npt.ArrayLike, fs_hz: float, params: DisplacementParams, decimation: int = 1
) -> TonePlan:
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
        raise ParameterError(f"window_s·fs_hz/decimation must give at least 16 samples, gave {n}")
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


def interpolate_gain(plan: TonePlan, frequency_hz: np.ndarray) -> np.ndarray:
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
