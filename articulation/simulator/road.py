"""Road-induced vibration at the articulation: ISO 8608 profiles, a quarter-car, member coupling.

The vehicle model of the project is planar and rigid (vehicle-model spec sections 1 and 17.6):
it has no road input at all. The joint's local members (``joint_mechanics``) nevertheless
vibrate on a real road, and that vibration is both the carrier the monitor demodulates for
x = a/ω² (paper eq 29; sensors note section 2) and a disturbance it has to reject. This module
produces it in three documented steps:

1. **Profile in space** (:func:`road_profile`). ISO 8608 displacement PSD
   ``Gd(n) = Gd(n0)·(n/n0)^-w`` with ``n0 = 0.1`` cycles/m, waviness ``w = 2`` and the class
   values ``Gd(n0)`` of the standard's Table (geometric means, each class four times the one
   before). A Gaussian random-phase realisation is synthesised by inverse real FFT on the
   requested grid; by default only the standard's band 0.011–2.83 cycles/m is filled.
2. **Profile in time, body response** (:func:`joint_road_vibration`). The distance travelled,
   ∫ v dt, maps the profile to each axle next to the joint (axle 2 of the front unit, 1.591 m
   ahead of the pivot; axle 3 of the rear unit, 4.914 m behind it: spec section 3.1 consistency
   checks). A linear quarter-car per wheel track turns the elevation into vertical body
   acceleration; its wheel hop near 11 Hz and body mode near 1.2 Hz follow the sensors note
   section 4.1. The two axles are averaged, the left and right wheel tracks are independent
   realisations, and the result is split into heave (mean of the tracks) and roll (half their
   difference). The drive's tracks are kept (:class:`RoadTracks`): the IMUs' mounting points
   ride the same road (``simulator.sensors.mounting_vibration``).
3. **Coupling to the members** (:func:`member_base_acceleration`). Each member axis lies in
   the horizontal plane, so vertical body vibration reaches it only through pitch/roll and the
   structure's cross-coupling. A dimensionless gain per axis on heave and on roll
   (:data:`MEMBER_ROAD_COUPLING`) models that; the gains are engineering estimates [E]
   chosen so that the base acceleration along a member axis is 0.1–1 m/s² RMS at 30–60 km/h
   on class B–C (see ``docs/joint-mechanics.md`` for the measured figures).

Speed scaling (documented law, tested): for w = 2 the temporal displacement PSD is
``Gz(f) = Gd(n0)·n0²·v/f²``, i.e. the road velocity input is white with a level proportional to
v. Any linear response whose pass band lies inside ``[n_min·v, n_max·v]`` therefore has a
variance proportional to v and an RMS proportional to √v. Road class scales the RMS by 2 per
class.

All quantities SI: distance m, spatial frequency cycles/m (``_cpm``), elevation m, time s,
acceleration m/s².
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import scipy.fft
import scipy.integrate
import scipy.signal
from numba import njit

from articulation.errors import DimensionError, ParameterError

#: ISO 8608 reference spatial frequency n0, cycles/m.
ISO8608_REFERENCE_SPATIAL_FREQUENCY_CPM = 0.1
#: ISO 8608 waviness exponent w of the fitted PSD (the standard's classification value).
ISO8608_WAVINESS = 2.0
#: Spatial-frequency band over which ISO 8608 classifies a profile, cycles/m.
ISO8608_BAND_CPM = (0.011, 2.83)

#: ISO 8608 classes: geometric-mean Gd(n0) at n0 = 0.1 cycles/m, m³ (the standard's
#: table gives 16, 64, ... × 10⁻⁶ m³; each class is 4× the previous one).
ROAD_CLASS_GD_N0_M3: dict[str, float] = {cls: 16e-6 * 4.0**i for i, cls in enumerate("ABCDEFGH")}


def _check_road_class(road_class: str) -> float:
    try:
        return ROAD_CLASS_GD_N0_M3[road_class]
    except (KeyError, TypeError):
        raise ParameterError(
            f"road_class must be one of {sorted(ROAD_CLASS_GD_N0_M3)}, was {road_class!r}"
        ) from None


def road_displacement_psd(n_cpm: npt.ArrayLike, road_class: str) -> np.ndarray:
    """ISO 8608 one-sided displacement PSD of a road class.

    Parameters
    ----------
    n_cpm : array_like
        Spatial frequency, cycles/m, any shape, all > 0.
    road_class : str
        ISO 8608 class "A" … "H".

    Returns
    -------
    numpy.ndarray
        ``Gd(n) = Gd(n0)·(n/n0)^-2``, m³ (m² per cycle/m), same shape as ``n_cpm``.
    """
    gd0 = _check_road_class(road_class)
    n = np.asarray(n_cpm, dtype=float)
    if not np.all(n > 0):
        raise ParameterError("n_cpm must be positive everywhere")
    return gd0 * (n / ISO8608_REFERENCE_SPATIAL_FREQUENCY_CPM) ** (-ISO8608_WAVINESS)


def road_profile(
    distance_m: npt.ArrayLike,
    road_class: str,
    rng: np.random.Generator,
    *,
    band_cpm: tuple[float, float] = ISO8608_BAND_CPM,
) -> np.ndarray:
    """One Gaussian realisation of an ISO 8608 road profile on a uniform distance grid.

    Spectral synthesis: the one-sided PSD is sampled at the FFT bins ``n_k = k/L`` of the
    grid (L = N·Δx), each bin gets a complex normal coefficient with ``E|A_k|² = 2·Gd(n_k)·Δn``
    (ISO 8608 Annex-style random-phase sum, with Rayleigh amplitudes so the profile is
    Gaussian), and the inverse real FFT gives the elevation. Bins outside ``band_cpm`` (and the
    DC and Nyquist bins) are empty, so the profile has zero mean and its variance is
    ``∫ Gd dn`` over the band. The realisation is periodic over L.

    Parameters
    ----------
    distance_m : array_like, shape (n_points,)
        Positions along the road, m; strictly increasing and uniformly spaced (relative
        spacing error ≤ 1e-6), at least 8 points.
    road_class : str
        ISO 8608 class "A" … "H".
    rng : numpy.random.Generator
        Source of the random coefficients; the same generator state gives the same profile.
    band_cpm : (float, float), optional
        Spatial-frequency band filled, cycles/m; default the ISO 8608 band 0.011–2.83.
        Frequencies above the grid's Nyquist 1/(2Δx) are necessarily absent.

    Returns
    -------
    numpy.ndarray, shape (n_points,)
        Road elevation, m.
    """
    gd0 = _check_road_class(road_class)
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, was {type(rng).__name__}")
    x = np.asarray(distance_m, dtype=float)
    if x.ndim != 1 or x.size < 8:
        raise DimensionError(f"distance_m must be 1-D with >= 8 points, had shape {x.shape}")
    dx = np.diff(x)
    step = (x[-1] - x[0]) / (x.size - 1)
    if not np.all(np.isfinite(x)) or step <= 0 or np.max(np.abs(dx - step)) > 1e-6 * step:
        raise ParameterError("distance_m must be finite, strictly increasing and uniformly spaced")
    n_lo, n_hi = band_cpm
    if not 0 < n_lo < n_hi:
        raise ParameterError(f"band_cpm must satisfy 0 < low < high, was {band_cpm}")
    return _profile_on_grid(x.size, step, gd0, rng, band_cpm)


def _profile_on_grid(
    n_points: int, step: float, gd0: float, rng: np.random.Generator, band_cpm: tuple[float, float]
) -> np.ndarray:
    """The synthesis of :func:`road_profile` on a grid of ``n_points`` spaced ``step`` m
    (validated by the caller); the profile depends on the grid only through these two."""
    n_lo, n_hi = band_cpm
    n_k = np.fft.rfftfreq(n_points, d=step)
    dn = 1.0 / (n_points * step)
    inside = (n_k >= n_lo) & (n_k <= n_hi) & (n_k > 0)
    inside[-1] &= n_points % 2 == 1  # the Nyquist bin of an even grid cannot carry a phase
    gd = np.zeros_like(n_k)
    gd[inside] = gd0 * (n_k[inside] / ISO8608_REFERENCE_SPATIAL_FREQUENCY_CPM) ** (
        -ISO8608_WAVINESS
    )
    normal = rng.standard_normal((2, n_k.size))
    coeff = 0.5 * n_points * np.sqrt(gd * dn) * (normal[0] + 1j * normal[1])
    return np.fft.irfft(coeff, n=n_points)


@dataclass(frozen=True, slots=True)
class QuarterCarParameters:
    """Linear quarter-car of one wheel station of a city-bus twin-tyre axle [E].

    Values are engineering estimates chosen to reproduce the mode frequencies of the sensors
    note section 4.1: body (air spring) mode ≈ 1.2 Hz, wheel hop ≈ 10.7 Hz (note: 10–15 Hz
    measured, 11 Hz suggested default), body damping ratio ≈ 0.25.

    Attributes
    ----------
    sprung_mass_kg : float
        Body mass carried by the wheel station, kg (≈ half of a loaded middle/drive axle's
        share, less unsprung mass).
    unsprung_mass_kg : float
        Half an axle with its twin wheels, kg.
    suspension_stiffness_n_per_m : float
        Air-spring vertical rate, N/m.
    suspension_damping_n_s_per_m : float
        Shock-absorber rate, N·s/m.
    tyre_stiffness_n_per_m : float
        Radial rate of the twin tyres together, N/m (≈ 0.9 MN/m per 22.5-inch tyre).
    """

    sprung_mass_kg: float = 3500.0
    unsprung_mass_kg: float = 450.0
    suspension_stiffness_n_per_m: float = 2.3e5
    suspension_damping_n_s_per_m: float = 1.42e4
    tyre_stiffness_n_per_m: float = 1.8e6

    def __post_init__(self) -> None:
        for name in (
            "sprung_mass_kg",
            "unsprung_mass_kg",
            "suspension_stiffness_n_per_m",
            "suspension_damping_n_s_per_m",
            "tyre_stiffness_n_per_m",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(f"{name} must be positive and finite, was {value}")

    def _polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator (descending powers of s) of body accel / road elevation."""
        ms, mu = self.sprung_mass_kg, self.unsprung_mass_kg
        ks, cs, kt = (
            self.suspension_stiffness_n_per_m,
            self.suspension_damping_n_s_per_m,
            self.tyre_stiffness_n_per_m,
        )
        # Zs/Zr = kt (cs s + ks) / [(ms s² + cs s + ks)(mu s² + cs s + ks + kt) − (cs s + ks)²];
        # the acceleration multiplies by s².
        num = np.polymul([kt * cs, kt * ks], [1.0, 0.0, 0.0])
        den = np.polysub(
            np.polymul([ms, cs, ks], [mu, cs, ks + kt]), np.polymul([cs, ks], [cs, ks])
        )
        return num, den


def quarter_car_body_acceleration_response(
    f_hz: npt.ArrayLike, params: QuarterCarParameters
) -> np.ndarray:
    """Complex frequency response of body acceleration to road elevation (continuous time).

    Parameters
    ----------
    f_hz : array_like
        Frequency, Hz, any shape.
    params : QuarterCarParameters

    Returns
    -------
    numpy.ndarray
        H(i·2πf), (m/s²)/m, complex, same shape as ``f_hz``.
    """
    num, den = params._polynomials()
    s = 2j * np.pi * np.asarray(f_hz, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s)


def quarter_car_body_acceleration(
    road_elevation_m: npt.ArrayLike, fs_hz: float, params: QuarterCarParameters
) -> np.ndarray:
    """Vertical body acceleration of a quarter-car driven by a road elevation time series.

    The continuous transfer function of :func:`quarter_car_body_acceleration_response` is
    discretised by the bilinear transform (frequency warping at the 10.7 Hz wheel hop is
    0.04 % at 1 kHz) and applied with second-order sections along axis 0. The filter starts
    in the static state of the first sample, so a constant elevation gives exactly no output
    transient.

    Parameters
    ----------
    road_elevation_m : array_like, shape (n_samples,) or (n_samples, k)
        Elevation under the tyre, m, time-major.
    fs_hz : float
        Sample rate, Hz (> 0; ≥ 200 Hz keeps the wheel-hop warping below 0.5 %).
    params : QuarterCarParameters

    Returns
    -------
    numpy.ndarray
        Body acceleration, m/s², same shape as ``road_elevation_m``.
    """
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ParameterError(f"fs_hz must be positive, was {fs_hz}")
    z = np.asarray(road_elevation_m, dtype=float)
    if z.ndim not in (1, 2) or z.shape[0] < 2:
        raise DimensionError(f"road_elevation_m must be (n_samples[, k]), had shape {z.shape}")
    num, den = params._polynomials()
    sos = _quarter_car_sos(params, fs_hz)
    zi = scipy.signal.sosfilt_zi(sos)
    zi = zi[:, :, None] * z[0] if z.ndim == 2 else zi * z[0]
    out, _ = scipy.signal.sosfilt(sos, z, axis=0, zi=zi)
    return out


def _quarter_car_sos(params: QuarterCarParameters, fs_hz: float) -> np.ndarray:
    """Second-order sections of the bilinear quarter-car (body acceleration / elevation)."""
    num, den = params._polynomials()
    zeros, poles, gain = scipy.signal.tf2zpk(num, den)
    return scipy.signal.zpk2sos(*scipy.signal.bilinear_zpk(zeros, poles, gain, fs_hz))


@njit(cache=True)
def _uniform_interp(x, grid, h, j):
    """``numpy.interp(x, grid, h)`` on a uniform ``grid`` without the binary search.

    ``j`` is a guess of the interval (the previous one: positions move slowly); it is walked
    to the interval numpy's search finds, ``grid[j] <= x < grid[j + 1]``, and the value is
    formed with numpy's own expression, so the result is the same bit for bit. Returns the
    value and the interval."""
    n = grid.shape[0]
    if x < grid[0]:
        return h[0], 0
    if x >= grid[n - 1]:
        return h[n - 1], n - 2
    while grid[j + 1] <= x:
        j += 1
    while grid[j] > x:
        j -= 1
    if grid[j] == x:
        return h[j], j
    slope = (h[j + 1] - h[j]) / (grid[j + 1] - grid[j])
    return slope * (x - grid[j]) + h[j], j


@njit(cache=True)
def _two_sections(distance, offset, w, grid, h, sos, zi_unit, out, r, first):
    # one axle of _tracks_body_acceleration for a filter of two sections (the same statements)
    z0, j = _uniform_interp(distance[0] + offset, grid, h, 0)
    a00, a01 = zi_unit[0, 0] * z0, zi_unit[0, 1] * z0
    a10, a11 = zi_unit[1, 0] * z0, zi_unit[1, 1] * z0
    b00, b01, b02, b04, b05 = sos[0, 0], sos[0, 1], sos[0, 2], sos[0, 4], sos[0, 5]
    b10, b11, b12, b14, b15 = sos[1, 0], sos[1, 1], sos[1, 2], sos[1, 4], sos[1, 5]
    for i in range(distance.shape[0]):
        z, j = _uniform_interp(distance[i] + offset, grid, h, j)
        x_new = b00 * z + a00
        a00 = b01 * z - b04 * x_new + a01
        a01 = b02 * z - b05 * x_new
        x_cur = x_new
        x_new = b10 * x_cur + a10
        a10 = b11 * x_cur - b14 * x_new + a11
        a11 = b12 * x_cur - b15 * x_new
        if first:
            out[i, r] = x_new * w
        else:
            out[i, r] += x_new * w


@njit(cache=True)
def _tracks_body_acceleration(
    distance, offsets, weights, grid, tracks, sos, zi_unit, out, heave, roll
):
    """Body acceleration of each track's axles, combined with the axle weights, in one pass.

    For track r and axle a the elevation under the tyre is the track read at
    ``distance + offsets[a]`` (:func:`_uniform_interp`); it goes through the quarter-car's
    second-order sections (the statements of ``scipy.signal.sosfilt``, transposed direct
    form II, started in the steady state of the first elevation: ``zi_unit · z[0]``), and the
    axles are summed with their weights into ``out[:, r]``. Heave and roll are the half sum and
    the half difference of tracks 0 (left) and 1 (right).
    """
    n = distance.shape[0]
    n_axles = offsets.shape[0]
    n_sec = sos.shape[0]
    for r in range(tracks.shape[0]):
        h = tracks[r]
        for a in range(n_axles):
            if n_sec == 2:  # the quarter-car's two sections, the state in registers
                _two_sections(
                    distance, offsets[a], weights[a], grid, h, sos, zi_unit, out, r, a == 0
                )
                continue
            zi = np.empty((n_sec, 2))
            z0, j = _uniform_interp(distance[0] + offsets[a], grid, h, 0)
            for s in range(n_sec):
                zi[s, 0] = zi_unit[s, 0] * z0
                zi[s, 1] = zi_unit[s, 1] * z0
            w = weights[a]
            for i in range(n):
                z, j = _uniform_interp(distance[i] + offsets[a], grid, h, j)
                x_cur = z
                for s in range(n_sec):
                    x_new = sos[s, 0] * x_cur + zi[s, 0]
                    zi[s, 0] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1]
                    zi[s, 1] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                    x_cur = x_new
                if a == 0:
                    out[i, r] = x_cur * w
                else:
                    out[i, r] += x_cur * w
    for i in range(n):
        heave[i] = 0.5 * (out[i, 0] + out[i, 1])
        roll[i] = 0.5 * (out[i, 0] - out[i, 1])


@dataclass(frozen=True, slots=True)
class RoadTransferParameters:
    """How the road reaches the joint: axles, averaging and the quarter-car.

    Attributes
    ----------
    quarter_car : QuarterCarParameters
        One wheel station (same for both axles) [E].
    axle_positions_m : tuple of float
        Axle positions along the road relative to the pivot, m, positive ahead: axle 2 of the
        front unit at +1.591 m (c1 − b2) and axle 3 of the rear unit at −4.914 m (c2 + d3),
        vehicle-model spec section 3.1.
    axle_weights : tuple of float
        Share of each axle's body response in the vibration at the pivot, dimensionless [E]:
        equal shares, since each unit's body near the joint is carried by its nearest axle.
    profile_spacing_m : float
        Grid spacing of the spatial profile, m; 0.02 m gives ≥ 17 points per shortest ISO
        wavelength (0.35 m), so the linear interpolation at the axle positions loses < 0.6 %
        of amplitude there.
    band_cpm : (float, float)
        Spatial band of the profile, cycles/m (ISO 8608 band by default).
    """

    quarter_car: QuarterCarParameters = field(default_factory=QuarterCarParameters)
    axle_positions_m: tuple[float, ...] = (1.591, -4.914)
    axle_weights: tuple[float, ...] = (0.5, 0.5)
    profile_spacing_m: float = 0.02
    band_cpm: tuple[float, float] = ISO8608_BAND_CPM

    def __post_init__(self) -> None:
        if len(self.axle_positions_m) != len(self.axle_weights) or not self.axle_weights:
            raise ParameterError("axle_positions_m and axle_weights must have the same length >= 1")
        if not (np.isfinite(self.profile_spacing_m) and self.profile_spacing_m > 0):
            raise ParameterError(
                f"profile_spacing_m must be positive, was {self.profile_spacing_m}"
            )


@dataclass(frozen=True, slots=True, eq=False)
class RoadTracks:
    """The two wheel tracks of one drive and where the vehicle was on them.

    Every body point of the bus rolls over these same tracks: the members' base vibration
    (:func:`joint_road_vibration`) and the IMUs' mounting-point vibration
    (``simulator.sensors.mounting_vibration``) read them, so both see one road.

    Attributes
    ----------
    grid_m : numpy.ndarray, shape (m,)
        Uniform positions along the road, m.
    elevation_m : numpy.ndarray, shape (2, m)
        Elevation of the left (row 0) and the right (row 1) wheel track at ``grid_m``, m. Each
        row is one period of a periodic realisation (:func:`road_profile`): beyond the grid
        the track continues with period ``m`` grid steps.
    distance_m : numpy.ndarray, shape (n_samples,)
        Distance travelled by the pivot at each sample time of the drive, m (the trapezoidal
        integral of the speed); an axle at ``x`` ahead of the pivot reads the tracks at
        ``distance_m + x``.
    """

    grid_m: np.ndarray
    elevation_m: np.ndarray
    distance_m: np.ndarray


@dataclass(frozen=True, slots=True)
class JointRoadVibration:
    """Vertical body vibration at the pivot, split into heave and roll.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (n_samples,)
        Sample times, s.
    heave_mps2 : numpy.ndarray, shape (n_samples,)
        Mean of the left and right wheel-track body accelerations, m/s².
    roll_mps2 : numpy.ndarray, shape (n_samples,)
        Half of (left − right) body acceleration, m/s² (positive: left side accelerating up).
    tracks : RoadTracks or None
        The road the drive ran over (None when built by hand).
    """

    t_s: np.ndarray
    heave_mps2: np.ndarray
    roll_mps2: np.ndarray
    tracks: RoadTracks | None = None


def joint_road_vibration(
    t_s: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    road_class: str,
    rng: np.random.Generator,
    params: RoadTransferParameters | None = None,
) -> JointRoadVibration:
    """Vertical body vibration at the pivot for a drive at a given speed history.

    Two independent ISO 8608 tracks (left, right) are drawn from ``rng`` (left first), each on
    a uniform grid covering every axle's travel. Distance is the trapezoidal integral of the
    speed; each axle reads its track at ``distance + axle_position``; each reading passes
    through the quarter-car; the axles are combined with ``axle_weights``.

    Parameters
    ----------
    t_s : array_like, shape (n_samples,)
        Uniformly spaced sample times, s (the integration rate of the joint mechanics).
    speed_mps : float or array_like, shape (n_samples,)
        Forward speed, m/s, ≥ 0 (the vehicle model's u).
    road_class : str
        ISO 8608 class "A" … "H".
    rng : numpy.random.Generator
    params : RoadTransferParameters, optional

    Returns
    -------
    JointRoadVibration
    """
    params = RoadTransferParameters() if params is None else params
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise DimensionError(f"t_s must be 1-D with >= 2 samples, had shape {t.shape}")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not (dt > 0 and _uniform(t, dt, 1e-6 * dt)):
        raise ParameterError("t_s must be finite, increasing and uniformly spaced")
    v = np.ascontiguousarray(np.broadcast_to(np.asarray(speed_mps, dtype=float), t.shape))
    if not _finite_nonnegative(v):
        raise ParameterError("speed_mps must be finite and >= 0 (no reversing on the road model)")
    # distance travelled: the trapezoidal rule of scipy.integrate.cumulative_trapezoid
    distance = _cumulative_trapezoid(v, t)
    offsets = np.asarray(params.axle_positions_m, dtype=float)
    weights = np.asarray(params.axle_weights, dtype=float)
    gd0 = _check_road_class(road_class)
    step = params.profile_spacing_m
    lo = distance[0] + offsets.min() - 2 * step
    hi = distance[-1] + offsets.max() + 2 * step
    # an FFT-friendly length: the profile synthesis is the costliest step of a long route
    n_grid = scipy.fft.next_fast_len(max(8, int(np.ceil((hi - lo) / step)) + 1), real=True)
    grid = lo + step * np.arange(n_grid)
    spacing = (grid[-1] - grid[0]) / (n_grid - 1)  # the spacing road_profile reads off the grid
    if not 0 < params.band_cpm[0] < params.band_cpm[1]:
        raise ParameterError(f"band_cpm must satisfy 0 < low < high, was {params.band_cpm}")
    tracks = np.stack(
        [_profile_on_grid(n_grid, spacing, gd0, rng, params.band_cpm) for _ in range(2)]
    )
    # Each axle reads its track by linear interpolation on the uniform profile grid and drives
    # the quarter-car of quarter_car_body_acceleration (bilinear sections, static start); the
    # compiled pass gives the numbers of numpy.interp + sosfilt without their intermediates,
    # and the heave and roll of the two tracks.
    sos = _quarter_car_sos(params.quarter_car, 1.0 / dt)
    body = np.empty((t.size, 2), order="F")
    heave, roll = np.empty(t.size), np.empty(t.size)
    _tracks_body_acceleration(
        distance,
        offsets,
        weights,
        grid,
        tracks,
        sos,
        np.ascontiguousarray(scipy.signal.sosfilt_zi(sos)),
        body,
        heave,
        roll,
    )
    return JointRoadVibration(
        t_s=t, heave_mps2=heave, roll_mps2=roll, tracks=RoadTracks(grid, tracks, distance)
    )


@njit(cache=True)
def _uniform(t, dt, tol):
    # every step within tol of dt (so finite and increasing)
    for i in range(t.shape[0] - 1):
        if not abs((t[i + 1] - t[i]) - dt) <= tol:
            return False
    return True


@njit(cache=True)
def _finite_nonnegative(v):
    for i in range(v.shape[0]):
        if not (v[i] >= 0.0 and v[i] < np.inf):
            return False
    return True


@njit(cache=True)
def _cumulative_trapezoid(y, x):
    # cumulative_trapezoid(y, x, initial=0): cumsum of d·(y[i+1] + y[i])/2 with d = x[i+1] − x[i]
    out = np.empty(y.shape[0])
    out[0] = 0.0
    total = 0.0
    for i in range(y.shape[0] - 1):
        total += (x[i + 1] - x[i]) * (y[i + 1] + y[i]) / 2.0
        out[i + 1] = total
    return out


#: Dimensionless coupling of heave and roll body acceleration into each member axis [E].
#: ``member -> ((heave gain per axis), (roll gain per axis))``; axes are the layout's (body x
#: longitudinal, y lateral of the rear unit; the bumpers and mounts are monitored along x).
#: Reasoning: longitudinal axes see heave through pitch of the joint structure (the pivot sits
#: below the bodies' pitch centres) and, for members off the centre line, their own side's track
#: (roll gain +left / −right, so a left member's x reads heave + roll ≈ its own track); lateral
#: axes see roll through the members' height above the roll centre. Gains 0.4–0.5 put the base
#: acceleration at 0.1–0.3 m/s² RMS at 30–60 km/h on class B–C, and the members' own response
#: brings the side-B reading to 0.15–0.7 m/s² RMS (measured: docs/joint-mechanics.md).
MEMBER_ROAD_COUPLING: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {
    "bearing": ((0.4, 0.0), (0.0, 0.5)),
    "metalastik_left": ((0.4, 0.0), (0.4, 0.5)),
    "metalastik_right": ((0.4, 0.0), (-0.4, 0.5)),
    "bumper_left": ((0.4,), (0.4,)),
    "bumper_right": ((0.4,), (-0.4,)),
    "mount_left": ((0.4,), (0.4,)),
    "mount_right": ((0.4,), (-0.4,)),
}


def member_base_acceleration(
    vibration: JointRoadVibration, member: str, coupling=None, out: np.ndarray | None = None
) -> np.ndarray:
    """Road-induced base acceleration of a member's side A along each of its axes.

    ``a_base[:, j] = heave_gain[j]·heave + roll_gain[j]·roll``.

    Parameters
    ----------
    vibration : JointRoadVibration
        Output of :func:`joint_road_vibration`.
    member : str
        Member id (a key of ``coupling``).
    coupling : mapping, optional
        Member id → (heave gains, roll gains); default :data:`MEMBER_ROAD_COUPLING`.
    out : numpy.ndarray, shape (n_samples, n_axes), optional
        Where to write the result (e.g. columns of a shared block); a fresh array otherwise.

    Returns
    -------
    numpy.ndarray, shape (n_samples, n_axes)
        Base acceleration along the member axes, m/s²; Fortran-ordered when fresh (each axis
        contiguous).
    """
    table = MEMBER_ROAD_COUPLING if coupling is None else coupling
    try:
        heave_gain, roll_gain = table[member]
    except KeyError:
        raise ParameterError(f"member must be one of {sorted(table)}, was {member!r}") from None
    heave_gain = np.asarray(heave_gain, dtype=float)
    roll_gain = np.asarray(roll_gain, dtype=float)
    if heave_gain.shape != roll_gain.shape or heave_gain.ndim != 1:
        raise DimensionError(f"coupling for {member!r} needs equal-length heave and roll gains")
    heave, roll = vibration.heave_mps2, vibration.roll_mps2
    shape = (heave.shape[0], heave_gain.size)
    if out is None:
        out = np.empty(shape, order="F")
    elif out.shape != shape:
        raise DimensionError(f"out must have shape {shape}, had {out.shape}")
    _couple(heave, roll, heave_gain, roll_gain, out)
    return out


@njit(cache=True)
def _couple(heave, roll, heave_gain, roll_gain, out):
    # heave·g_h + roll·g_r per axis (the numbers of the broadcast expression), one pass
    for j in range(heave_gain.shape[0]):
        gh, gr = heave_gain[j], roll_gain[j]
        for i in range(heave.shape[0]):
            out[i, j] = heave[i] * gh + roll[i] * gr


def road_base_accelerations(
    t_s: npt.ArrayLike,
    speed_mps: npt.ArrayLike,
    road_class: str,
    rng: np.random.Generator,
    members: Iterable[str] | None = None,
    params: RoadTransferParameters | None = None,
    coupling=None,
) -> dict[str, np.ndarray]:
    """Base acceleration of every member from one road drive (convenience composition).

    Parameters
    ----------
    t_s : array_like, shape (n_samples,)
        Uniform sample times, s.
    speed_mps : float or array_like, shape (n_samples,)
        Forward speed, m/s, ≥ 0.
    road_class : str
        ISO 8608 class "A" … "H".
    rng : numpy.random.Generator
    members : iterable of str, optional
        Member ids; default all keys of the coupling table.
    params : RoadTransferParameters, optional
    coupling : mapping, optional
        See :func:`member_base_acceleration`.

    Returns
    -------
    dict of str to numpy.ndarray
        Member id → base acceleration, shape (n_samples, n_axes), m/s².
    """
    vibration = joint_road_vibration(t_s, speed_mps, road_class, rng, params)
    return member_base_accelerations(vibration, members, coupling)


def member_base_accelerations(
    vibration: JointRoadVibration, members: Iterable[str] | None = None, coupling=None
) -> dict[str, np.ndarray]:
    """Base acceleration of every member from the vibration of one drive.

    Parameters
    ----------
    vibration : JointRoadVibration
        Output of :func:`joint_road_vibration`.
    members : iterable of str, optional
        Member ids; default all keys of the coupling table.
    coupling : mapping, optional
        See :func:`member_base_acceleration`.

    Returns
    -------
    dict of str to numpy.ndarray
        Member id → base acceleration, shape (n_samples, n_axes), m/s²: column views of one
        Fortran-ordered block (each axis contiguous).
    """
    table = MEMBER_ROAD_COUPLING if coupling is None else coupling
    chosen = list(table) if members is None else list(members)
    unknown = [m for m in chosen if m not in table]
    if unknown:
        raise ParameterError(f"member must be one of {sorted(table)}, was {unknown[0]!r}")
    # one Fortran block for all members (each axis a contiguous column; the joint mechanics
    # reads the block in place)
    widths = [len(table[m][0]) for m in chosen]
    block = np.empty((vibration.heave_mps2.shape[0], sum(widths)), order="F")
    out, i = {}, 0
    for m, w in zip(chosen, widths, strict=True):
        out[m] = member_base_acceleration(vibration, m, table, out=block[:, i : i + w])
        i += w
    return out
