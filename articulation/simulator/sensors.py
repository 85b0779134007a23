"""Sensor error models of the sensor layer: pure functions from truth arrays to readings.

Paper section 4 names the sensors (MEMS accelerometer pairs across the wearing members, an IMU per
unit, primary and redundant articulation-angle sensing, steering-wheel angle and damper
pressures); the numbers come from the research note ``docs/research/sensors-and-estimation.md``
section 1.8 ("Recommended simulator defaults"), converted to SI. Every field says its unit and
where its default comes from ([V] seen in a datasheet, [R] recalled, [E] engineering estimate, as
in the note).

How a stream is made (one channel, whole arrays at the channel's own rate)::

    sensors = draw_vehicle_sensors(layout, vehicle_seed)          # constants, once per vehicle
    t_s   = channel_times(0.0, duration_s, channel.rate_hz)
    truth = sample_at_channel_times(truth_sim, t0_sim_s, fs_sim_hz, t_s,
                                    latency_s=params.latency_s, skew_s=instance.skew_s)
    y     = measure_accelerometer(truth, t_s, params, instance, rng,
                                  temperature_degc=TemperatureTrace(t_1hz_s, package_degc))
    y, valid = faults.apply_sensor_faults(y[:, j], t_s, channel, fault_list, rng)

Randomness: the *constants* of a sensor (bias, gain error, misalignment, clock skew, ...) are
drawn once per sensor instance by :func:`draw_sensor_instance` from a generator of their own
(:func:`instance_rng` derives it from a vehicle seed and the sensor's id, so a vehicle keeps its
sensors across runs); the per-run *noise* comes from the ``rng`` passed to ``measure_*``. No
function touches NumPy's global generator.

Performance: noise is drawn in bulk or inside the compiled kernels (numba's
``Generator.standard_normal`` consumes the generator exactly as NumPy does, about 3x faster), and
the compiled loops exist because each contains a recursion that is inherently sequential:
the accelerometer/gyro output low-pass (:func:`_linear_sensor_chain`), the pressure transmitter's
lag (:func:`_pressure_chain`) and the alignment switch's hysteresis (:func:`_alignment_switch`).
The memoryless stages around a recursion are fused into its loop so memory is touched once.
:func:`measure_accelerometer_from_series` goes one step further for the stream generator: the
truth (a weighted sum of truth-rate series) and the sampler are fused into the accelerometer
loop, so neither the truth nor the sampled array exists (same numbers and draws as the
two-step path; ``docs/sensor-layer.md`` section 11).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass, replace
from fractions import Fraction
from typing import Literal

import numba
import numpy as np
import scipy.signal

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.units import RAD_PER_DEG, bar_to_pa, g_to_mps2, kmh_to_mps

__all__ = [
    "AccelerometerInstance",
    "AccelerometerParams",
    "AlignmentDetectorInstance",
    "AlignmentDetectorParams",
    "AngleSensorInstance",
    "AngleSensorParams",
    "GyroInstance",
    "GyroParams",
    "ImuInstance",
    "PackageTemperatureInstance",
    "PackageTemperatureParams",
    "PressureTransmitterInstance",
    "PressureTransmitterParams",
    "SelfTest",
    "TemperatureTrace",
    "SpeedSensorInstance",
    "SpeedSensorParams",
    "SteeringAngleInstance",
    "SteeringAngleParams",
    "ValveSetpointParams",
    "VehicleSensors",
    "channel_times",
    "default_sensor_params",
    "draw_accelerometer_instance",
    "draw_accelerometer_pair",
    "draw_sensor_instance",
    "draw_vehicle_sensors",
    "equivalent_noise_bandwidth_hz",
    "instance_rng",
    "lowpass_coefficient",
    "measure_accelerometer",
    "measure_accelerometer_from_series",
    "measure_alignment",
    "measure_alignment_with_level",
    "measure_angle",
    "measure_gyro",
    "measure_pressure",
    "measure_setpoint",
    "measure_speed",
    "measure_steering_angle",
    "measure_temperature",
    "package_temperature_degc",
    "sample_at_channel_times",
    "self_test_mask",
    "white_noise_sigma",
]

#: Datasheet reference temperature for offsets and sensitivities, degC.
REFERENCE_TEMPERATURE_DEGC = 25.0


# =============================================================================================
# Validation helpers
# =============================================================================================


def _check(ok: bool, message: str) -> None:
    if not ok:
        raise ParameterError(message)


def _nonneg(owner: object, *names: str) -> None:
    for name in names:
        v = getattr(owner, name)
        _check(
            math.isfinite(v) and v >= 0.0,
            f"{type(owner).__name__}.{name} must be finite and >= 0, was {v}",
        )


def _positive(owner: object, *names: str) -> None:
    for name in names:
        v = getattr(owner, name)
        _check(
            math.isfinite(v) and v > 0.0,
            f"{type(owner).__name__}.{name} must be finite and > 0, was {v}",
        )


def _time_vector(t_s: np.ndarray, name: str = "t_s") -> np.ndarray:
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1:
        raise DimensionError(f"{name} must have shape (n_samples,), has shape {t.shape}")
    return t


def _rate_hz(t: np.ndarray, fs_hz: float | None) -> float:
    """Sample rate of a uniform time vector (or the given one, checked)."""
    if fs_hz is not None:
        _check(math.isfinite(fs_hz) and fs_hz > 0.0, f"fs_hz must be positive, was {fs_hz}")
        return float(fs_hz)
    if t.shape[0] < 2:
        raise DimensionError("t_s needs at least 2 samples to infer the rate; pass fs_hz")
    span = float(t[-1] - t[0])
    if not span > 0.0:
        raise DataError(f"t_s must increase, runs from {t[0]} to {t[-1]}")
    fs = (t.shape[0] - 1) / span
    if abs((t[1] - t[0]) * fs - 1.0) > 1e-6:
        raise DataError("t_s is not uniformly spaced; pass fs_hz for the nominal rate")
    return fs


def _truth_matrix(truth: np.ndarray, n: int, n_axes: int, name: str) -> np.ndarray:
    x = np.asarray(truth, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.shape != (n, n_axes):
        raise DimensionError(
            f"{name} must have shape ({n},) or ({n}, {n_axes}) to match t_s and the instance, "
            f"has shape {np.shape(truth)}"
        )
    if not math.isfinite(float(np.add.reduce(x, axis=None))):
        raise DataError(f"{name} contains non-finite values")
    return x


def _truth_vector(truth: np.ndarray, n: int, name: str) -> np.ndarray:
    x = np.asarray(truth, dtype=np.float64)
    if x.shape != (n,):
        raise DimensionError(f"{name} must have shape ({n},) to match t_s, has shape {x.shape}")
    if not math.isfinite(float(np.add.reduce(x))):
        raise DataError(f"{name} contains non-finite values")
    return x


@dataclass(frozen=True, slots=True, eq=False)
class TemperatureTrace:
    """A coarse temperature record (e.g. the 1 Hz package temperature), interpolated linearly.

    Parameters
    ----------
    t_s : ndarray, shape (m,)
        Increasing times, s.
    temperature_degc : ndarray, shape (m,)
        Temperature at ``t_s``, degC. Held constant outside the record.
    """

    t_s: np.ndarray
    temperature_degc: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=np.float64)
        v = np.asarray(self.temperature_degc, dtype=np.float64)
        if t.ndim != 1 or t.shape != v.shape or t.shape[0] < 1:
            raise DimensionError(
                f"TemperatureTrace needs t_s and temperature_degc of equal shape (m,), m >= 1; "
                f"got {t.shape} and {v.shape}"
            )
        if t.shape[0] > 1 and not bool(np.all(np.diff(t) > 0.0)):
            raise DataError("TemperatureTrace.t_s must be strictly increasing")
        if not bool(np.all(np.isfinite(v))):
            raise DataError("TemperatureTrace.temperature_degc contains non-finite values")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "temperature_degc", v)


#: Accepted forms of a temperature argument: None (reference temperature), a constant in degC,
#: an array (n,) at the channel's samples in degC, or a TemperatureTrace.
TemperatureLike = TemperatureTrace | np.ndarray | float | None


def _temperature_knots(temperature_degc: TemperatureLike, t: np.ndarray, reference_degc: float):
    """(knot times, T - T_ref at the knots) for the compiled chain; empty arrays: no temperature."""
    if temperature_degc is None:
        return np.empty(0), np.empty(0)
    if isinstance(temperature_degc, TemperatureTrace):
        return temperature_degc.t_s, temperature_degc.temperature_degc - reference_degc
    if np.ndim(temperature_degc) == 0:
        value = float(temperature_degc)
        _check(math.isfinite(value), f"temperature_degc must be finite, was {value}")
        return np.zeros(1), np.array([value - reference_degc])
    temp = _truth_vector(temperature_degc, t.shape[0], "temperature_degc")
    return t, temp - reference_degc


def _temperature_delta(temperature_degc: TemperatureLike, t: np.ndarray, reference_degc: float):
    """T - T_ref at the samples ``t``, shape (n,); an empty array when no temperature is given."""
    knots_t, knots_dt = _temperature_knots(temperature_degc, t, reference_degc)
    if knots_t.shape[0] == 0:
        return knots_dt
    if knots_t is t:
        return knots_dt
    return np.interp(t, knots_t, knots_dt)


def _quantise_clip(y: np.ndarray, lsb: float, lo: float, hi: float) -> np.ndarray:
    """In place: round to the LSB grid (lsb > 0), then clip to [lo, hi] (saturation)."""
    if lsb > 0.0:
        y *= 1.0 / lsb
        np.rint(y, out=y)
        y *= lsb
    np.clip(y, lo, hi, out=y)
    return y


# =============================================================================================
# Time bases and sampling the truth
# =============================================================================================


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
    n = int(math.ceil(duration_s * rate_hz - 1e-9))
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


# =============================================================================================
# Noise arithmetic (research note 1.7)
# =============================================================================================


def lowpass_coefficient(bandwidth_hz: float | None, fs_hz: float) -> float:
    """Pole ``a`` of the one-pole output filter ``y[k] = a y[k-1] + (1-a) u[k]``.

    Chosen so that the *discrete* filter is exactly -3 dB at ``bandwidth_hz`` (solving
    ``|H(e^{j w_c})|^2 = 1/2``); None or a bandwidth at or above Nyquist means no filter (0).
    """
    if bandwidth_hz is None or bandwidth_hz >= fs_hz / 2.0:
        return 0.0
    c = 2.0 - math.cos(2.0 * math.pi * bandwidth_hz / fs_hz)
    return c - math.sqrt(c * c - 1.0)


def equivalent_noise_bandwidth_hz(bandwidth_hz: float | None, fs_hz: float) -> float:
    """Equivalent noise bandwidth of the sensor's output filter at rate ``fs_hz``, Hz.

    Brick-wall at Nyquist without a filter (``fs/2``); with the one-pole filter of
    :func:`lowpass_coefficient` the exact discrete value ``fs/2 * (1-a)/(1+a)``, which tends to the
    analogue ``pi/2 * f_c`` (the ``1.6 x BW`` rule of research note 1.7) for ``f_c << fs``.
    """
    a = lowpass_coefficient(bandwidth_hz, fs_hz)
    return fs_hz / 2.0 * (1.0 - a) / (1.0 + a)


def white_noise_sigma(noise_density: float, bandwidth_hz: float | None, fs_hz: float) -> float:
    """Per-sample standard deviation of the *output* white noise, sigma = N * sqrt(ENBW).

    Parameters
    ----------
    noise_density : float
        One-sided amplitude spectral density N, channel unit per sqrt(Hz).
    bandwidth_hz : float or None
        Output filter corner, Hz (None: none).
    fs_hz : float
        Sample rate, Hz.
    """
    return noise_density * math.sqrt(equivalent_noise_bandwidth_hz(bandwidth_hz, fs_hz))


# =============================================================================================
# The compiled linear sensor chain (gain/misalignment, bias, tempco, additive noise, one-pole
# low-pass, quantisation, saturation)
# =============================================================================================


def _temperature_segments(temperature, t: np.ndarray, reference_degc: float):
    """Piecewise-linear T - T_ref as segments for the compiled kernels.

    Returns ``(start, base_t, base_v, slope)``: segment j covers ``[start[j], start[j+1])`` and
    has the value ``base_v[j] + (t - base_t[j]) * slope[j]``; the first and last segments hold
    the end values, ``start`` is bounded by -inf and +inf. No temperature gives one zero segment.
    """
    knots_t, knots_dt = _temperature_knots(temperature, t, reference_degc)
    if knots_t.shape[0] == 0:
        knots_t, knots_dt = np.zeros(1), np.zeros(1)
    m = knots_t.shape[0]
    start = np.concatenate(([-np.inf], knots_t, [np.inf]))
    base_t = np.concatenate((knots_t[:1], knots_t))
    base_v = np.concatenate((knots_dt[:1], knots_dt))
    slope = np.zeros(m + 1)
    slope[1:m] = np.diff(knots_dt) / np.diff(knots_t)
    return start, base_t, base_v, slope


@numba.njit(cache=True, inline="always")
def _segment_value(start, base_t, base_v, slope, ti, j):
    # Walk j forward (sample times increase) to the segment holding ti, then evaluate it:
    # one comparison and one multiply-add per sample in the usual case.
    while ti >= start[j + 1]:
        j += 1
    return base_v[j] + (ti - base_t[j]) * slope[j], j


@numba.njit(cache=True)
def _linear_sensor_chain(
    x, t, mat, offset, offset_tc, gain_tc, seg, extra, sigma, rng, a, lsb, lo, hi, out
):
    # The one-pole low-pass is a recursion (inherently sequential); the memoryless stages around
    # it, the white noise and the walk along the temperature knots are fused into the same loop
    # so the arrays are touched once. numba's Generator.standard_normal consumes the generator
    # exactly like NumPy's, in the order of rng.standard_normal((n, k)), only faster.
    n, k = x.shape
    has_extra = extra.shape[0] == n
    state = np.zeros(k)
    inv_lsb = 1.0 / lsb if lsb > 0.0 else 0.0
    b = 1.0 - a
    start, base_t, base_v, slope = seg
    j = 0
    for i in range(n):
        dtk, j = _segment_value(start, base_t, base_v, slope, t[i], j)
        for r in range(k):
            v = 0.0
            for c in range(k):
                v += mat[r, c] * x[i, c]
            v = v * (1.0 + gain_tc[r] * dtk) + offset[r] + offset_tc[r] * dtk
            v += sigma * rng.standard_normal()
            if has_extra:
                v += extra[i, r]
            if i == 0:
                state[r] = v  # start in steady state: no artificial start-up transient
            else:
                state[r] = a * state[r] + b * v
            y = state[r]
            if lsb > 0.0:
                y = np.rint(y * inv_lsb) * lsb
            out[i, r] = min(max(y, lo), hi)
    return out


def _run_chain(
    x,
    t,
    mat,
    offset,
    offset_tc,
    gain_tc,
    temperature,
    reference_degc,
    extra,
    sigma,
    rng,
    a,
    lsb,
    lo,
    hi,
):
    """Run :func:`_linear_sensor_chain`; ``extra`` is an (n, k) additive array or None."""
    n, k = x.shape
    out = np.empty((n, k))
    seg = _temperature_segments(temperature, t, reference_degc)
    extra_arr = np.empty((0, k)) if extra is None else np.ascontiguousarray(extra, dtype=np.float64)
    _linear_sensor_chain(
        np.ascontiguousarray(x),
        t,
        np.ascontiguousarray(mat, dtype=np.float64),
        np.asarray(offset, dtype=np.float64),
        np.asarray(offset_tc, dtype=np.float64),
        np.asarray(gain_tc, dtype=np.float64),
        seg,
        extra_arr,
        float(sigma),
        rng,
        float(a),
        float(lsb),
        float(lo),
        float(hi),
        out,
    )
    return out


# =============================================================================================
# Self-test (paper section 4: MEMS sensors "have their own self-test functionality")
# =============================================================================================


@dataclass(frozen=True, slots=True)
class SelfTest:
    """A commanded self-test schedule and the output shift it produces.

    Parameters
    ----------
    windows_s : tuple of (float, float)
        Intervals ``[start, stop)`` during which the self-test is commanded, s.
    shift : float
        Output shift of a healthy sensor while commanded, channel unit (m/s^2 for
        accelerometers), added on every axis. A sensor with a failed self-test shows no shift
        (fault ``sensor_selftest_fail`` in :mod:`articulation.simulator.faults`).
    """

    windows_s: tuple[tuple[float, float], ...]
    shift: float

    def __post_init__(self) -> None:
        for w in self.windows_s:
            _check(
                len(w) == 2 and math.isfinite(w[0]) and math.isfinite(w[1]) and w[1] > w[0],
                f"SelfTest.windows_s entries must be (start_s, stop_s) with stop > start, got {w}",
            )
        _check(math.isfinite(self.shift), f"SelfTest.shift must be finite, was {self.shift}")


def self_test_mask(t_s: np.ndarray, windows_s) -> np.ndarray:
    """Boolean mask, shape (n,), True where ``t_s`` lies in one of the windows ``[start, stop)``."""
    t = _time_vector(t_s)
    mask = np.zeros(t.shape[0], dtype=bool)
    for start, stop in windows_s:
        i0, i1 = np.searchsorted(t, (start, stop), side="left")
        mask[i0:i1] = True
    return mask


def _self_test_extra(t: np.ndarray, k: int, self_test: SelfTest | None) -> np.ndarray | None:
    """Additive (n, k) self-test shift, or None when no self-test is commanded."""
    if self_test is None or not self_test.windows_s:
        return None
    extra = np.zeros((t.shape[0], k))
    extra[self_test_mask(t, self_test.windows_s)] = self_test.shift
    return extra


# =============================================================================================
# Package temperature (one channel per MEMS package)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class PackageTemperatureParams:
    """Temperature of a MEMS package and of its built-in temperature sensor.

    True temperature (all [E]; no vehicle data)::

        T(t) = ambient + offset + rise (1 - exp(-t / tau)) + amplitude sin(2 pi t / period + phase)

    a warm-up after a cold start (drivetrain and hydraulics heat the joint area) plus a slow
    wander (sun, airflow). ``offset`` and ``phase`` differ per package (instance constants).

    Parameters
    ----------
    ambient_degc : float
        Ambient at t = 0, degC. [E]
    warmup_rise_k : float
        Warm-up rise, K. [E] (15 K over 20 min is the ~1 K/min of research note 1.7.)
    warmup_time_constant_s : float
        Warm-up time constant, s. [E]
    wander_amplitude_k : float
        Amplitude of the slow wander, K. [E]
    wander_period_s : float
        Period of the slow wander, s. [E]
    offset_sigma_k : float
        Package-to-package spread of the true temperature, 1 sigma, K. [E]
    noise_sigma_k : float
        White noise of the built-in temperature sensor, 1 sigma, K. [E]
    resolution_k : float
        Reading resolution, K (ADXL355-class 12-bit, about 0.11 K/LSB [R]).
    range_degc : tuple of float
        Reading range (min, max), degC (AEC grade 1: -40..125 [V]).
    """

    ambient_degc: float = 20.0
    warmup_rise_k: float = 15.0
    warmup_time_constant_s: float = 1200.0
    wander_amplitude_k: float = 1.0
    wander_period_s: float = 1800.0
    offset_sigma_k: float = 1.0
    noise_sigma_k: float = 0.1
    resolution_k: float = 0.1
    range_degc: tuple[float, float] = (-40.0, 125.0)

    def __post_init__(self) -> None:
        _positive(self, "warmup_time_constant_s", "wander_period_s")
        _nonneg(self, "wander_amplitude_k", "offset_sigma_k", "noise_sigma_k", "resolution_k")
        _check(self.range_degc[0] < self.range_degc[1], "range_degc must be (min, max), min < max")


@dataclass(frozen=True, slots=True)
class PackageTemperatureInstance:
    """Constants of one package: true-temperature offset (K) and wander phase (rad)."""

    offset_k: float = 0.0
    phase_rad: float = 0.0


def package_temperature_degc(
    t_s: np.ndarray, params: PackageTemperatureParams, instance: PackageTemperatureInstance
) -> np.ndarray:
    """True package temperature at times ``t_s`` (s, shape (n,)); degC, shape (n,).

    Cheap to call at 1 Hz and interpolate (``numpy.interp``) to a sensor's rate for its bias drift.
    """
    t = _time_vector(t_s)
    p = params
    return (
        p.ambient_degc
        + instance.offset_k
        + p.warmup_rise_k * -np.expm1(-t / p.warmup_time_constant_s)
        + p.wander_amplitude_k * np.sin(2.0 * np.pi * t / p.wander_period_s + instance.phase_rad)
    )


def measure_temperature(
    true_degc: np.ndarray,
    t_s: np.ndarray,
    params: PackageTemperatureParams,
    rng: np.random.Generator,
) -> np.ndarray:
    """Readings of a package's temperature sensor: truth + white noise, quantised, clipped.

    Parameters
    ----------
    true_degc : ndarray, shape (n,)
        True package temperature at ``t_s``, degC.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : PackageTemperatureParams
    rng : numpy.random.Generator
        Source of the noise.

    Returns
    -------
    ndarray, shape (n,)
        Readings, degC.
    """
    t = _time_vector(t_s)
    y = _truth_vector(true_degc, t.shape[0], "true_degc").copy()
    if params.noise_sigma_k > 0.0:
        y += params.noise_sigma_k * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_k, *params.range_degc)


# =============================================================================================
# MEMS accelerometers (research note 1.1 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class AccelerometerParams:
    """Error model of a MEMS accelerometer package (one to three sensing axes).

    Parameters
    ----------
    range_mps2 : float
        Full scale +/-range, m/s^2 (saturation).
    noise_density_mps2_rthz : float
        White-noise amplitude spectral density N, m/s^2/sqrt(Hz).
    bandwidth_hz : float or None
        Corner of the one-pole output filter, Hz (ODR/4 on ADXL35x [V]); None: brick-wall at
        Nyquist (no filter).
    adc_bits : int
        Output word length; LSB = 2 * range / 2**bits.
    offset_sigma_mps2 : float
        Initial zero-g offset, 1 sigma, m/s^2.
    offset_tempco_sigma_mps2_per_k : float
        Zero-g offset temperature coefficient, 1 sigma, m/s^2/K.
    sensitivity_error_sigma : float
        Gain (scale-factor) error, 1 sigma, fraction.
    sensitivity_tempco_sigma_per_k : float
        Gain temperature coefficient, 1 sigma, 1/K.
    cross_axis_sigma : float
        Cross-axis sensitivity, 1 sigma per off-diagonal term, fraction (dual-axis only).
    misalignment_sigma_rad : float
        Rotation of the sensing axes against the body axes, 1 sigma, rad (dual-axis only).
    pair_gain_mismatch_sigma : float or None
        Relative gain error between the two sensors of a pair after pair calibration, 1 sigma,
        fraction; None: the two gains are drawn independently.
    time_skew_sigma_s : float
        Sampling-clock offset of one sensor, 1 sigma, s (a pair's relative skew is sqrt(2) x).
    latency_s : float
        Output latency, s.
    self_test_shift_mps2 : float
        Output shift of a healthy sensor during a commanded self-test, m/s^2 [E].
    reference_temperature_degc : float
        Temperature at which offset and gain are specified, degC.
    """

    range_mps2: float
    noise_density_mps2_rthz: float
    bandwidth_hz: float | None
    adc_bits: int
    offset_sigma_mps2: float
    offset_tempco_sigma_mps2_per_k: float
    sensitivity_error_sigma: float
    sensitivity_tempco_sigma_per_k: float = 0.0
    cross_axis_sigma: float = 0.0
    misalignment_sigma_rad: float = 0.0
    pair_gain_mismatch_sigma: float | None = None
    time_skew_sigma_s: float = 0.0
    latency_s: float = 0.0
    self_test_shift_mps2: float = 0.0
    reference_temperature_degc: float = REFERENCE_TEMPERATURE_DEGC

    def __post_init__(self) -> None:
        _positive(self, "range_mps2")
        _nonneg(
            self,
            "noise_density_mps2_rthz",
            "offset_sigma_mps2",
            "offset_tempco_sigma_mps2_per_k",
            "sensitivity_error_sigma",
            "sensitivity_tempco_sigma_per_k",
            "cross_axis_sigma",
            "misalignment_sigma_rad",
            "time_skew_sigma_s",
            "latency_s",
        )
        _check(
            isinstance(self.adc_bits, int) and 2 <= self.adc_bits <= 32,
            f"adc_bits must be an int in [2, 32], was {self.adc_bits}",
        )
        _check(
            self.bandwidth_hz is None
            or (math.isfinite(self.bandwidth_hz) and self.bandwidth_hz > 0),
            f"bandwidth_hz must be positive or None, was {self.bandwidth_hz}",
        )
        _check(
            self.pair_gain_mismatch_sigma is None or self.pair_gain_mismatch_sigma >= 0.0,
            f"pair_gain_mismatch_sigma must be >= 0 or None, was {self.pair_gain_mismatch_sigma}",
        )
        _check(math.isfinite(self.self_test_shift_mps2), "self_test_shift_mps2 must be finite")

    @property
    def lsb_mps2(self) -> float:
        """Quantisation step, m/s^2: ``2 range / 2**adc_bits`` (the range is a whole code count)."""
        return 2.0 * self.range_mps2 / 2.0**self.adc_bits


@dataclass(frozen=True, slots=True)
class AccelerometerInstance:
    """Constants of one accelerometer package, drawn once (:func:`draw_accelerometer_instance`).

    Parameters
    ----------
    gain : tuple of float, length k
        Sensitivity per axis (1 = ideal), dimensionless.
    cross_axis : tuple of tuple of float, shape (k, k)
        Cross-axis coupling, zero diagonal, fraction.
    misalignment_rad : float
        Rotation of the sensing axes about z, rad (dual-axis).
    offset_mps2 : tuple of float, length k
        Zero-g offset at the reference temperature, m/s^2.
    offset_tempco_mps2_per_k : tuple of float, length k
        Offset temperature coefficient, m/s^2/K.
    gain_tempco_per_k : tuple of float, length k
        Gain temperature coefficient, 1/K.
    skew_s : float
        Sampling-clock offset, s (pass to :func:`sample_at_channel_times`).
    """

    gain: tuple[float, ...]
    cross_axis: tuple[tuple[float, ...], ...]
    misalignment_rad: float
    offset_mps2: tuple[float, ...]
    offset_tempco_mps2_per_k: tuple[float, ...]
    gain_tempco_per_k: tuple[float, ...]
    skew_s: float = 0.0

    @property
    def n_axes(self) -> int:
        """Number of sensing axes k."""
        return len(self.gain)

    @property
    def matrix(self) -> np.ndarray:
        """Sensing matrix M, shape (k, k): reading = M @ truth (+ bias, noise).

        ``M = diag(gain) @ (R(misalignment) + cross_axis)``: the axes are rotated together by the
        misalignment and each picks up the other through the cross-axis terms.
        """
        k = self.n_axes
        rot = np.eye(k)
        if k == 2:
            c, s = math.cos(self.misalignment_rad), math.sin(self.misalignment_rad)
            rot = np.array([[c, s], [-s, c]])
        return np.diag(self.gain) @ (rot + np.array(self.cross_axis, dtype=np.float64))

    @classmethod
    def ideal(cls, n_axes: int = 1) -> AccelerometerInstance:
        """A perfect sensor: unit gain, no offset, coupling, skew."""
        z = (0.0,) * n_axes
        return cls((1.0,) * n_axes, (z,) * n_axes, 0.0, z, z, z, 0.0)


def draw_accelerometer_instance(
    params: AccelerometerParams, rng: np.random.Generator, n_axes: int = 1
) -> AccelerometerInstance:
    """Draw the constants of one accelerometer package (Gaussian, sigmas from ``params``).

    Parameters
    ----------
    params : AccelerometerParams
    rng : numpy.random.Generator
        The instance generator (e.g. :func:`instance_rng`), not the run's noise generator.
    n_axes : int
        Sensing axes k (1 uni-axial, 2 dual-axis).
    """
    _check(n_axes in (1, 2, 3), f"n_axes must be 1, 2 or 3, was {n_axes}")
    p = params
    k = n_axes
    gain = 1.0 + p.sensitivity_error_sigma * rng.standard_normal(k)
    cross = p.cross_axis_sigma * rng.standard_normal((k, k)) if k > 1 else np.zeros((k, k))
    np.fill_diagonal(cross, 0.0)
    mis = p.misalignment_sigma_rad * float(rng.standard_normal()) if k == 2 else 0.0
    offset = p.offset_sigma_mps2 * rng.standard_normal(k)
    offset_tc = p.offset_tempco_sigma_mps2_per_k * rng.standard_normal(k)
    gain_tc = p.sensitivity_tempco_sigma_per_k * rng.standard_normal(k)
    skew = p.time_skew_sigma_s * float(rng.standard_normal())
    return AccelerometerInstance(
        tuple(gain.tolist()),
        tuple(tuple(r) for r in cross.tolist()),
        mis,
        tuple(offset.tolist()),
        tuple(offset_tc.tolist()),
        tuple(gain_tc.tolist()),
        skew,
    )


def draw_accelerometer_pair(
    params: AccelerometerParams, rng: np.random.Generator, n_axes: int = 1
) -> tuple[AccelerometerInstance, AccelerometerInstance]:
    """Draw the two packages of a pair across a member (side A, side B).

    With ``params.pair_gain_mismatch_sigma`` set, the pair is calibrated against each other: side
    B's gain is side A's times ``(1 + delta)``, ``delta ~ N(0, pair_gain_mismatch_sigma)`` per
    axis, so the ratio of the gains has exactly that spread while the common gain error keeps
    ``sensitivity_error_sigma`` (research note 1.8, ``accel_pair_main_bearing``). Without it the
    two are independent (relative spread sqrt(2) * sensitivity_error_sigma).
    """
    a = draw_accelerometer_instance(params, rng, n_axes)
    b = draw_accelerometer_instance(params, rng, n_axes)
    if params.pair_gain_mismatch_sigma is not None:
        delta = params.pair_gain_mismatch_sigma * rng.standard_normal(n_axes)
        b = replace(b, gain=tuple((np.asarray(a.gain) * (1.0 + delta)).tolist()))
    return a, b


def measure_accelerometer(
    truth_mps2: np.ndarray,
    t_s: np.ndarray,
    params: AccelerometerParams,
    instance: AccelerometerInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
    self_test: SelfTest | None = None,
    fs_hz: float | None = None,
) -> np.ndarray:
    """Readings of a MEMS accelerometer package from the true acceleration at its point.

    Model, per sample i and axis r (research note 1.1, 1.7, 1.8)::

        u = (M @ a_true)[r] * (1 + gtc[r] dT) + b0[r] + btc[r] dT + sigma_w w[i, r] + ST[i]
        y = LPF(u)            one pole, -3 dB at bandwidth_hz, steady-state start
        reading = clip(LSB * rint(y / LSB), -range, +range)

    with ``dT = T - T_ref``, M the sensing matrix of the instance (gain, cross-axis,
    misalignment), ``sigma_w = N sqrt(fs/2)`` so that the output noise density is N in the pass
    band and the per-sample output sigma is ``N sqrt(ENBW)`` (:func:`white_noise_sigma`), and
    ``ST`` the self-test shift while commanded. The LSB divides the range exactly, so saturation
    lands exactly on +/-range.

    Parameters
    ----------
    truth_mps2 : ndarray, shape (n,) or (n, k)
        True specific force along the body axes at the sensor point, sampled at ``t_s``
        (vehicle-model spec eq E14.1), m/s^2.
    t_s : ndarray, shape (n,)
        Sample times (uniform), s.
    params : AccelerometerParams
    instance : AccelerometerInstance
        Constants of this package; its ``n_axes`` must be k.
    rng : numpy.random.Generator
        Source of the white noise.
    temperature_degc : float, ndarray of shape (n,) or TemperatureTrace, optional
        True package temperature, degC; None: the reference temperature (no drift).
    self_test : SelfTest, optional
        Commanded self-test windows and shift.
    fs_hz : float, optional
        Sample rate, Hz; inferred from ``t_s`` when omitted.

    Returns
    -------
    ndarray, shape (n, k)
        Readings, m/s^2.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    k = instance.n_axes
    x = _truth_matrix(truth_mps2, n, k, "truth_mps2")
    if n == 0:
        return np.empty((0, k))
    fs = _rate_hz(t, fs_hz)
    return _run_chain(
        x,
        t,
        instance.matrix,
        instance.offset_mps2,
        instance.offset_tempco_mps2_per_k,
        instance.gain_tempco_per_k,
        temperature_degc,
        params.reference_temperature_degc,
        _self_test_extra(t, k, self_test),
        params.noise_density_mps2_rthz * math.sqrt(fs / 2.0),
        rng,
        lowpass_coefficient(params.bandwidth_hz, fs),
        params.lsb_mps2,
        -params.range_mps2,
        params.range_mps2,
    )


#: Most truth series one call of :func:`measure_accelerometer_from_series` combines (the
#: compiled kernel takes a fixed-size tuple, so that one compiled version serves every package).
MAX_SERIES_TERMS = 8


def measure_accelerometer_from_series(
    series,
    weights: np.ndarray,
    truth_t0_s: float,
    truth_fs_hz: float,
    t_s: np.ndarray,
    params: AccelerometerParams,
    instance: AccelerometerInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
    self_test: SelfTest | None = None,
    fs_hz: float | None = None,
    products=(),
) -> np.ndarray:
    """Sampling and :func:`measure_accelerometer` in one compiled pass, from truth-rate series.

    The true specific force along sensing axis r is a weighted sum of uniformly sampled truth
    series, ``a_r[i] = sum_s weights[r, s] * term_s[i]`` (e.g. a body point's rigid-body
    terms of vehicle-model spec [E14.1], a member's road base acceleration and its relative
    acceleration). The terms are the series, then the products ``series[a] * series[b]`` of
    ``products`` (e.g. cos γ times a base acceleration, for a package on the other body). It
    is sampled at each stamp ``t - params.latency_s + instance.skew_s`` by linear
    interpolation, exactly as :func:`sample_at_channel_times` does, and goes through the error
    chain of :func:`measure_accelerometer`. The result equals::

        terms = list(series) + [series[a] * series[b] for a, b in products]
        truth = sum_s weights[:, s] * terms[s][:, None]           # (m, k), summed in order s
        x = sample_at_channel_times(truth, truth_t0_s, truth_fs_hz, t_s,
                                    latency_s=params.latency_s, skew_s=instance.skew_s)
        measure_accelerometer(x, t_s, params, instance, rng, ...)

    bit for bit and with the same draws from ``rng``, but neither the terms, the (m, k) truth
    nor the sampled (n, k) array is ever stored: the weighted sums are formed at the truth
    samples the stamps need, inside the loop of the output filter.

    Parameters
    ----------
    series : sequence of ndarray, each shape (m,)
        Truth series at ``truth_fs_hz`` (m/s^2, or any unit the weights turn into m/s^2), at
        most :data:`MAX_SERIES_TERMS`, all of one length m >= 2.
    weights : ndarray, shape (k, len(series) + len(products))
        Weight of each term on each sensing axis, dimensionless; zero weights are skipped.
    truth_t0_s : float
        Time of sample 0 of the series, s.
    truth_fs_hz : float
        Rate of the series, Hz.
    t_s : ndarray, shape (n,)
        Channel timestamps (uniform), s.
    params, instance, rng, temperature_degc, self_test, fs_hz
        As in :func:`measure_accelerometer`; ``instance.n_axes`` must be k.
    products : sequence of (int, int), optional
        Index pairs into ``series``: each adds the term ``series[a] * series[b]``.

    Returns
    -------
    ndarray, shape (n, k)
        Readings, m/s^2.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    k = instance.n_axes
    cols = tuple(np.ascontiguousarray(c, dtype=np.float64) for c in series)
    w = np.asarray(weights, dtype=np.float64)
    if not 1 <= len(cols) <= MAX_SERIES_TERMS:
        raise DimensionError(
            f"series must hold 1 to {MAX_SERIES_TERMS} arrays, held {len(cols)}")
    m = cols[0].shape[0]
    if any(c.shape != (m,) for c in cols) or m < 2:
        raise DimensionError(
            f"series must be 1-D arrays of one length >= 2, had shapes {[c.shape for c in cols]}")
    pairs = np.asarray(products, dtype=np.int64).reshape(-1, 2)
    if np.any((pairs < 0) | (pairs >= len(cols))):
        raise ParameterError(f"products must index the {len(cols)} series, were {products}")
    n_all = len(cols) + pairs.shape[0]
    if w.shape != (k, n_all):
        raise DimensionError(
            f"weights must have shape ({k}, {n_all}) (axes of the instance, series and "
            f"products), had {w.shape}")
    _check(bool(np.all(np.isfinite(w))), "weights must be finite")
    _check(
        math.isfinite(truth_fs_hz) and truth_fs_hz > 0.0,
        f"truth_fs_hz must be positive, was {truth_fs_hz}",
    )
    if n == 0:
        return np.empty((0, k))
    fs = _rate_hz(t, fs_hz)
    # the terms of each axis, in order, without the zero weights: (series, second factor or
    # -1, weight)
    first_factor = np.concatenate((np.arange(len(cols)), pairs[:, 0]))
    second_factor = np.concatenate((np.full(len(cols), -1), pairs[:, 1]))
    n_terms = np.count_nonzero(w, axis=1).astype(np.int64)
    term_idx = np.zeros((k, 2, n_all), dtype=np.int64)
    term_w = np.zeros((k, n_all))
    for r in range(k):
        nz = np.flatnonzero(w[r])
        term_idx[r, 0, : nz.size] = first_factor[nz]
        term_idx[r, 1, : nz.size] = second_factor[nz]
        term_w[r, : nz.size] = w[r, nz]
    padded = cols + (cols[0],) * (MAX_SERIES_TERMS - len(cols))
    shift = instance.skew_s - params.latency_s
    pattern = _uniform_phases(t, shift, truth_t0_s, truth_fs_hz, m)
    if pattern is None:  # irregular stamps: every position from its own stamp
        positions = (t + shift - truth_t0_s) * truth_fs_hz
        p0, step, p, q, k_lo, k_hi = 0.0, 0.0, 1, 1, 0, 0
    else:
        p0, step, p, q, k_lo, k_hi = pattern
        positions = np.empty(0)
    base, frac = _phase_table(p0 + k_lo * step, p, q, k_lo, k_hi)
    extra = _self_test_extra(t, k, self_test)
    extra = np.empty((0, k)) if extra is None else extra
    seg = _temperature_segments(temperature_degc, t, params.reference_temperature_degc)
    chain = (
        np.ascontiguousarray(instance.matrix, dtype=np.float64),
        np.asarray(instance.offset_mps2, dtype=np.float64),
        np.asarray(instance.offset_tempco_mps2_per_k, dtype=np.float64),
        np.asarray(instance.gain_tempco_per_k, dtype=np.float64),
    )
    noise = (
        params.noise_density_mps2_rthz * math.sqrt(fs / 2.0),
        rng,
        lowpass_coefficient(params.bandwidth_hz, fs),
        params.lsb_mps2,
        -params.range_mps2,
        params.range_mps2,
    )
    out = np.empty((n, k))
    if pattern is not None and k <= 2:
        # uniform stamps (so increasing): the temperature segments as sample ranges
        bounds = np.searchsorted(t, seg[0][1:-1], side="left")
        bounds = np.concatenate(([0], bounds, [n])).astype(np.int64)
        kernel = _uniform_sampled_chain_2 if k == 2 else _uniform_sampled_chain_1
        finite = kernel(
            padded, term_idx, term_w, n_terms, base, frac, p, q, k_lo, k_hi, p0, step, t,
            *chain, bounds, seg[1], seg[2], seg[3], extra, *noise, out)
    else:
        finite = _sampled_sensor_chain(
            padded, term_idx, term_w, n_terms, base, frac, p, q, k_lo, k_hi, p0, step,
            positions, t, *chain, seg, extra, *noise, out)
    if not finite:
        raise DataError("the truth series contain non-finite values at the sampled instants")
    return out


@numba.njit(cache=True, inline="always")
def _truth_node(series, term_idx, term_w, n_terms, b, node):
    # the weighted sum of every axis at truth sample b, summed in term order
    for r in range(node.shape[0]):
        v = 0.0
        for s in range(n_terms[r]):
            term = series[term_idx[r, 0, s]][b]  # a series, or the product of two
            if term_idx[r, 1, s] >= 0:
                term = term * series[term_idx[r, 1, s]][b]
            v += term_w[r, s] * term
        node[r] = v


@numba.njit(cache=True, nogil=True)
def _uniform_sampled_chain(
    series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0, step,
    t, mat, offset, offset_tc, gain_tc, seg_bounds, seg_base_t, seg_base_v, seg_slope, extra,
    sigma, rng, a, lsb, lo, hi, out, two
):
    # _sampled_sensor_chain for uniform stamps and one or two axes: the same statements in the
    # same order (so the same numbers and draws), with the state in scalars and the
    # temperature walked segment by segment instead of sample by sample. `two` (two axes) is a
    # compile-time constant: one compiled loop per case, without the other's branches.
    # nogil: streams.generate_streams may run packages on threads, each with its own rng.
    numba.literally(two)
    n = out.shape[0]
    m = series[0].shape[0]
    has_extra = extra.shape[0] == n
    inv_lsb = 1.0 / lsb if lsb > 0.0 else 0.0
    b_filter = 1.0 - a
    m00 = mat[0, 0]
    m01 = mat[0, 1] if two else 0.0
    m10 = mat[1, 0] if two else 0.0
    m11 = mat[1, 1] if two else 0.0
    g0 = gain_tc[0]
    g1 = gain_tc[1] if two else 0.0
    o0 = offset[0]
    o1 = offset[1] if two else 0.0
    c0 = offset_tc[0]
    c1 = offset_tc[1] if two else 0.0
    nt0 = n_terms[0]
    nt1 = n_terms[1] if two else 0
    y0 = 0.0
    y1 = 0.0
    lo0 = 0.0
    lo1 = 0.0
    hi0 = 0.0
    hi1 = 0.0
    held = -2
    phase = 0
    block = 0
    check = 0.0
    for sg in range(seg_bounds.shape[0] - 1):
        bt = seg_base_t[sg]
        bv = seg_base_v[sg]
        sl = seg_slope[sg]
        for i in range(seg_bounds[sg], seg_bounds[sg + 1]):
            if k_lo <= i < k_hi:
                b = phase_base[phase] + block
                f = phase_frac[phase]
                phase += 1
                if phase == q:
                    phase = 0
                    block += p
            else:
                pos = min(max(p0 + i * step, 0.0), m - 1.0)
                b = min(int(pos), m - 2)
                f = pos - b
            if b != held:
                # the weighted sums at the two neighbouring truth samples, in series order
                if b == held + 1:
                    lo0 = hi0
                    lo1 = hi1
                else:
                    v = 0.0
                    for s in range(nt0):
                        term = series[term_idx[0, 0, s]][b]
                        if term_idx[0, 1, s] >= 0:
                            term = term * series[term_idx[0, 1, s]][b]
                        v += term_w[0, s] * term
                    lo0 = v
                    v = 0.0
                    for s in range(nt1):
                        term = series[term_idx[1, 0, s]][b]
                        if term_idx[1, 1, s] >= 0:
                            term = term * series[term_idx[1, 1, s]][b]
                        v += term_w[1, s] * term
                    lo1 = v
                v = 0.0
                for s in range(nt0):
                    term = series[term_idx[0, 0, s]][b + 1]
                    if term_idx[0, 1, s] >= 0:
                        term = term * series[term_idx[0, 1, s]][b + 1]
                    v += term_w[0, s] * term
                hi0 = v
                v = 0.0
                for s in range(nt1):
                    term = series[term_idx[1, 0, s]][b + 1]
                    if term_idx[1, 1, s] >= 0:
                        term = term * series[term_idx[1, 1, s]][b + 1]
                    v += term_w[1, s] * term
                hi1 = v
                held = b
            x0 = lo0 if f == 0.0 else (hi0 - lo0) * f + lo0
            x1 = lo1 if f == 0.0 else (hi1 - lo1) * f + lo1
            check += x0
            dtk = bv + (t[i] - bt) * sl
            v = 0.0
            v += m00 * x0
            if two:
                check += x1
                v += m01 * x1
            v = v * (1.0 + g0 * dtk) + o0 + c0 * dtk
            v += sigma * rng.standard_normal()
            if has_extra:
                v += extra[i, 0]
            y0 = v if i == 0 else a * y0 + b_filter * v
            y = y0
            if lsb > 0.0:
                y = np.rint(y * inv_lsb) * lsb
            out[i, 0] = min(max(y, lo), hi)
            if two:
                v = 0.0
                v += m10 * x0
                v += m11 * x1
                v = v * (1.0 + g1 * dtk) + o1 + c1 * dtk
                v += sigma * rng.standard_normal()
                if has_extra:
                    v += extra[i, 1]
                y1 = v if i == 0 else a * y1 + b_filter * v
                y = y1
                if lsb > 0.0:
                    y = np.rint(y * inv_lsb) * lsb
                out[i, 1] = min(max(y, lo), hi)
    return math.isfinite(check)


@numba.njit(cache=True, nogil=True)
def _uniform_sampled_chain_1(
    series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0, step,
    t, mat, offset, offset_tc, gain_tc, seg_bounds, seg_base_t, seg_base_v, seg_slope, extra,
    sigma, rng, a, lsb, lo, hi, out
):
    return _uniform_sampled_chain(
        series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0,
        step, t, mat, offset, offset_tc, gain_tc, seg_bounds, seg_base_t, seg_base_v,
        seg_slope, extra, sigma, rng, a, lsb, lo, hi, out, False)


@numba.njit(cache=True, nogil=True)
def _uniform_sampled_chain_2(
    series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0, step,
    t, mat, offset, offset_tc, gain_tc, seg_bounds, seg_base_t, seg_base_v, seg_slope, extra,
    sigma, rng, a, lsb, lo, hi, out
):
    return _uniform_sampled_chain(
        series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0,
        step, t, mat, offset, offset_tc, gain_tc, seg_bounds, seg_base_t, seg_base_v,
        seg_slope, extra, sigma, rng, a, lsb, lo, hi, out, True)


@numba.njit(cache=True, nogil=True)
def _sampled_sensor_chain(
    series, term_idx, term_w, n_terms, phase_base, phase_frac, p, q, k_lo, k_hi, p0, step,
    positions, t, mat, offset, offset_tc, gain_tc, seg, extra, sigma, rng, a, lsb, lo, hi, out
):
    # _linear_sensor_chain with the sampler in front of it: the truth at the two neighbouring
    # truth samples is formed when the sampling position reaches them (each truth sample once
    # when the channel is at least as fast as the truth) and interpolated with the weights of
    # sample_at_channel_times (periodic phases inside, clamped ends outside). The noise is drawn
    # in the same order as in _linear_sensor_chain. Returns False if an input was not finite.
    n, k = out.shape
    m = series[0].shape[0]
    has_extra = extra.shape[0] == n
    has_positions = positions.shape[0] == n
    state = np.zeros(k)
    x = np.zeros(k)
    node_lo = np.zeros(k)
    node_hi = np.zeros(k)
    held = -2  # node_lo holds the truth at sample `held`, node_hi at `held + 1`
    inv_lsb = 1.0 / lsb if lsb > 0.0 else 0.0
    b_filter = 1.0 - a
    start, base_t, base_v, slope = seg
    j = 0
    phase = 0
    block = 0
    check = 0.0
    for i in range(n):
        if k_lo <= i < k_hi:
            b = phase_base[phase] + block
            f = phase_frac[phase]
            phase += 1
            if phase == q:
                phase = 0
                block += p
        else:
            pos = positions[i] if has_positions else p0 + i * step
            pos = min(max(pos, 0.0), m - 1.0)
            b = min(int(pos), m - 2)
            f = pos - b
        if b != held:
            if b == held + 1:
                for r in range(k):
                    node_lo[r] = node_hi[r]
            else:
                _truth_node(series, term_idx, term_w, n_terms, b, node_lo)
            _truth_node(series, term_idx, term_w, n_terms, b + 1, node_hi)
            held = b
        for c in range(k):
            x[c] = node_lo[c] if f == 0.0 else (node_hi[c] - node_lo[c]) * f + node_lo[c]
            check += x[c]
        dtk, j = _segment_value(start, base_t, base_v, slope, t[i], j)
        for r in range(k):
            v = 0.0
            for c in range(k):
                v += mat[r, c] * x[c]
            v = v * (1.0 + gain_tc[r] * dtk) + offset[r] + offset_tc[r] * dtk
            v += sigma * rng.standard_normal()
            if has_extra:
                v += extra[i, r]
            if i == 0:
                state[r] = v
            else:
                state[r] = a * state[r] + b_filter * v
            y = state[r]
            if lsb > 0.0:
                y = np.rint(y * inv_lsb) * lsb
            out[i, r] = min(max(y, lo), hi)
    return math.isfinite(check)


# =============================================================================================
# Yaw-rate gyroscope of the IMUs (research note 1.2 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class GyroParams:
    """Error model of a MEMS yaw-rate gyro (z axis of an IMU).

    Parameters
    ----------
    range_radps : float
        Full scale +/-range, rad/s (125 deg/s [V]).
    noise_density_radps_rthz : float
        Rate noise as one-sided amplitude spectral density N, rad/s/sqrt(Hz) (0.014 deg/s/sqrt(Hz),
        BMG160 [V]). Per-sample sigma is ``N sqrt(fs/2)``; the Allan deviation of the white part
        is ``N / sqrt(2 tau)`` (a datasheet "ARW = N x 60 deg/sqrt(h)" reads N as two-sided).
    bandwidth_hz : float or None
        Output filter corner, Hz; None: brick-wall at Nyquist.
    adc_bits : int
        Output word length (16 [V]).
    bias_sigma_radps : float
        Initial zero-rate offset, 1 sigma, rad/s (0.5 deg/s; DS +/-1 typ [V]).
    bias_tempco_sigma_radps_per_k : float
        Zero-rate offset temperature coefficient, 1 sigma, rad/s/K (0.015 deg/s/K [V]).
    bias_model : {"gauss_markov", "random_walk"}
        In-run bias: first-order Gauss-Markov (stationary sigma ``bias_instability_radps``,
        correlation time ``bias_correlation_time_s``) or a random walk (rate random walk
        ``bias_random_walk_radps_rts``).
    bias_instability_radps : float
        Gauss-Markov stationary sigma, rad/s (3 deg/h [R]; the Allan bias-instability floor of a
        GM process is about 0.6 of this).
    bias_correlation_time_s : float
        Gauss-Markov correlation time, s [E].
    bias_random_walk_radps_rts : float
        Rate random walk K, rad/s/sqrt(s) (random_walk model; Allan deviation K sqrt(tau/3)).
    scale_error_sigma : float
        Scale-factor error, 1 sigma, fraction (1 % [E]).
    time_skew_sigma_s : float
        Clock offset of the IMU, 1 sigma, s (1 ms time-sync error [E]).
    latency_s : float
        Output latency, s.
    reference_temperature_degc : float
        Temperature of the specified bias, degC.
    """

    range_radps: float = 125.0 * RAD_PER_DEG
    noise_density_radps_rthz: float = 0.014 * RAD_PER_DEG
    bandwidth_hz: float | None = None
    adc_bits: int = 16
    bias_sigma_radps: float = 0.5 * RAD_PER_DEG
    bias_tempco_sigma_radps_per_k: float = 0.015 * RAD_PER_DEG
    bias_model: Literal["gauss_markov", "random_walk"] = "gauss_markov"
    bias_instability_radps: float = 3.0 * RAD_PER_DEG / 3600.0
    bias_correlation_time_s: float = 100.0
    bias_random_walk_radps_rts: float = 0.0
    scale_error_sigma: float = 0.01
    time_skew_sigma_s: float = 1.0e-3
    latency_s: float = 0.0
    reference_temperature_degc: float = REFERENCE_TEMPERATURE_DEGC

    def __post_init__(self) -> None:
        _positive(self, "range_radps", "bias_correlation_time_s")
        _nonneg(
            self,
            "noise_density_radps_rthz",
            "bias_sigma_radps",
            "bias_tempco_sigma_radps_per_k",
            "bias_instability_radps",
            "bias_random_walk_radps_rts",
            "scale_error_sigma",
            "time_skew_sigma_s",
            "latency_s",
        )
        _check(
            self.bias_model in ("gauss_markov", "random_walk"),
            f"bias_model must be 'gauss_markov' or 'random_walk', was {self.bias_model!r}",
        )
        _check(
            isinstance(self.adc_bits, int) and 2 <= self.adc_bits <= 32,
            f"adc_bits must be an int in [2, 32], was {self.adc_bits}",
        )

    @property
    def lsb_radps(self) -> float:
        """Quantisation step, rad/s."""
        return 2.0 * self.range_radps / 2.0**self.adc_bits


@dataclass(frozen=True, slots=True)
class GyroInstance:
    """Constants of one gyro: scale (1 = ideal), bias (rad/s), bias tempco (rad/s/K), skew (s)."""

    scale: float = 1.0
    bias_radps: float = 0.0
    bias_tempco_radps_per_k: float = 0.0
    skew_s: float = 0.0


def measure_gyro(
    truth_radps: np.ndarray,
    t_s: np.ndarray,
    params: GyroParams,
    instance: GyroInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
    fs_hz: float | None = None,
) -> np.ndarray:
    """Readings of a yaw-rate gyro.

    ``reading = Q(scale * omega + b0 + btc dT + b_run(t) + sigma_w w)``, saturated at +/-range;
    ``b_run`` is the in-run bias (Gauss-Markov or random walk, starting from its stationary
    distribution resp. 0) and ``sigma_w = N sqrt(fs/2)`` before the optional output filter.
    The difference of the two units' readings is the measured articulation rate (paper eq 6).

    Parameters
    ----------
    truth_radps : ndarray, shape (n,)
        True yaw rate of the unit, rad/s.
    t_s : ndarray, shape (n,)
        Sample times (uniform), s.
    params : GyroParams
    instance : GyroInstance
    rng : numpy.random.Generator
        Source of the white noise and of the in-run bias.
    temperature_degc : float, ndarray of shape (n,) or TemperatureTrace, optional
        True package temperature, degC; None: reference temperature.
    fs_hz : float, optional
        Sample rate, Hz; inferred from ``t_s`` when omitted.

    Returns
    -------
    ndarray, shape (n,)
        Readings, rad/s.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    x = _truth_matrix(truth_radps, n, 1, "truth_radps")
    if n == 0:
        return np.empty(0)
    fs = _rate_hz(t, fs_hz)
    dt = 1.0 / fs
    run = None
    if params.bias_model == "gauss_markov" and params.bias_instability_radps > 0.0:
        w = rng.standard_normal(n)
        phi = math.exp(-dt / params.bias_correlation_time_s)
        sig = params.bias_instability_radps
        b_start = sig * float(rng.standard_normal())  # stationary start
        run, _ = scipy.signal.lfilter(
            [sig * math.sqrt(1.0 - phi * phi)], [1.0, -phi], w, zi=[phi * b_start]
        )
    elif params.bias_model == "random_walk" and params.bias_random_walk_radps_rts > 0.0:
        w = rng.standard_normal(n)
        w *= params.bias_random_walk_radps_rts * math.sqrt(dt)
        run = np.cumsum(w)
    out = _run_chain(
        x,
        t,
        np.array([[instance.scale]]),
        (instance.bias_radps,),
        (instance.bias_tempco_radps_per_k,),
        (0.0,),
        temperature_degc,
        params.reference_temperature_degc,
        None if run is None else run[:, None],
        params.noise_density_radps_rthz * math.sqrt(fs / 2.0),
        rng,
        lowpass_coefficient(params.bandwidth_hz, fs),
        params.lsb_radps,
        -params.range_radps,
        params.range_radps,
    )
    return out[:, 0]


# =============================================================================================
# Primary articulation-angle sensor (research note 1.4 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class AngleSensorParams:
    """Error model of the primary articulation-angle sensor (TLE5012B / AS5048-class encoder).

    Parameters
    ----------
    range_rad : float
        Measuring range +/-range, rad (60 deg); readings saturate there.
    noise_sigma_rad : float
        White noise, 1 sigma per sample, rad (0.05 deg; AS5048 0.06 max RMS [V]).
    resolution_rad : float
        LSB, rad (14-bit over a turn: 360/16384 deg [V]).
    offset_sigma_rad : float
        Residual zeroing offset after commissioning, 1 sigma, rad (0.05 deg [E]: the sensor is
        zeroed against the alignment detector when fitted; an uncalibrated mounting offset is
        about 0.3 deg [E] and is a fault, ``sensor_offset``, not a default).
    nonlinearity_amplitude_rad : float
        Residual amplitude of the second-harmonic error ``A sin(2 gamma + phase)`` after the
        end-of-line calibration table, rad (0.1 deg [E]; raw DS +/-0.8..1.0 deg [V]). The
        phase is an instance constant. Without calibration the raw error alone exceeds the
        fused angle's 0.2 deg RMS accuracy target, which no fusion with a gyro difference can
        remove (the gyros do not observe an angle-dependent offset).
    thermal_drift_rad_per_k : float
        Offset drift with temperature, rad/K (0.005 deg/K [V-derived]), deterministic.
    latency_s : float
        Output latency, s (2 ms).
    reference_temperature_degc : float
        Temperature of zero drift, degC.
    """

    range_rad: float = 60.0 * RAD_PER_DEG
    noise_sigma_rad: float = 0.05 * RAD_PER_DEG
    resolution_rad: float = 2.0 * math.pi / 16384.0
    offset_sigma_rad: float = 0.05 * RAD_PER_DEG
    nonlinearity_amplitude_rad: float = 0.1 * RAD_PER_DEG
    thermal_drift_rad_per_k: float = 0.005 * RAD_PER_DEG
    latency_s: float = 2.0e-3
    reference_temperature_degc: float = REFERENCE_TEMPERATURE_DEGC

    def __post_init__(self) -> None:
        _positive(self, "range_rad")
        _nonneg(
            self,
            "noise_sigma_rad",
            "resolution_rad",
            "offset_sigma_rad",
            "nonlinearity_amplitude_rad",
            "latency_s",
        )
        _check(
            math.isfinite(self.thermal_drift_rad_per_k), "thermal_drift_rad_per_k must be finite"
        )

    def accuracy_bound_rad(
        self, offset_rad: float, temperature_delta_k: float = 0.0, n_sigma: float = 5.0
    ) -> float:
        """Worst-case |reading - truth| inside the range, rad: offset + nonlinearity + drift +
        ``n_sigma`` noise + half an LSB."""
        return (
            abs(offset_rad)
            + self.nonlinearity_amplitude_rad
            + abs(self.thermal_drift_rad_per_k * temperature_delta_k)
            + n_sigma * self.noise_sigma_rad
            + 0.5 * self.resolution_rad
        )


@dataclass(frozen=True, slots=True)
class AngleSensorInstance:
    """Constants of one angle sensor: offset (rad) and second-harmonic phase (rad)."""

    offset_rad: float = 0.0
    nonlinearity_phase_rad: float = 0.0


def measure_angle(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AngleSensorParams,
    instance: AngleSensorInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
) -> np.ndarray:
    """Readings of the primary articulation-angle sensor.

    ``reading = clip(Q(gamma + c + A sin(2 gamma + phase) + k_T dT + sigma w), +/-range)``.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle gamma (vehicle-model spec 2.1), rad, at ``t_s`` (apply the
        latency when sampling it).
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : AngleSensorParams
    instance : AngleSensorInstance
    rng : numpy.random.Generator
        Source of the noise.
    temperature_degc : float, ndarray of shape (n,) or TemperatureTrace, optional
        Sensor temperature, degC; None: reference temperature.

    Returns
    -------
    ndarray, shape (n,)
        Readings, rad.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    gamma = _truth_vector(truth_rad, n, "truth_rad")
    y = np.sin(2.0 * gamma + instance.nonlinearity_phase_rad)
    y *= params.nonlinearity_amplitude_rad
    y += gamma
    y += instance.offset_rad
    dtemp = _temperature_delta(temperature_degc, t, params.reference_temperature_degc)
    if dtemp.size:
        y += params.thermal_drift_rad_per_k * dtemp
    if params.noise_sigma_rad > 0.0:
        y += params.noise_sigma_rad * rng.standard_normal(n)
    return _quantise_clip(y, params.resolution_rad, -params.range_rad, params.range_rad)


# =============================================================================================
# Alignment detector (paper section 4: a detector "indicating only occasionally a selected
# position of the units (e.g. while aligned)"; research note 3.3 and 1.8)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class AlignmentDetectorParams:
    """Inductive / Hall switch that fires when the units are aligned (gamma ~ 0).

    Parameters
    ----------
    window_rad : float
        Full width of the detection window, rad (0.7 deg: fires inside +/-0.35 deg [E]).
    hysteresis_rad : float
        The switch re-arms only after |gamma| exceeds window/2 + hysteresis, rad (0.1 deg [E]).
    min_interval_s : float
        Minimum time between two events, s (2 s [E]).
    latency_s : float
        Delay of the event timestamp after the true entry, s (5 ms [E]).
    position_offset_sigma_rad : float
        Offset of the switch's centre from gamma = 0, 1 sigma, rad (0: ideal) [E].
    level_report_period_s : float
        Period of the ECU's level reports, s (2 s [E]; 0: none). The switch output is a level
        (ON from the entry into the window until |gamma| exceeds window/2 + hysteresis); the ECU
        samples it on the grid k * period and reports every sample at which it is ON (channel
        ``angle.alignment_on``), so a joint that stays aligned keeps telling so.
    """

    window_rad: float = 0.7 * RAD_PER_DEG
    hysteresis_rad: float = 0.1 * RAD_PER_DEG
    min_interval_s: float = 2.0
    latency_s: float = 5.0e-3
    position_offset_sigma_rad: float = 0.0
    level_report_period_s: float = 2.0

    def __post_init__(self) -> None:
        _positive(self, "window_rad")
        _nonneg(self, "hysteresis_rad", "min_interval_s", "latency_s", "position_offset_sigma_rad",
                "level_report_period_s")


@dataclass(frozen=True, slots=True)
class AlignmentDetectorInstance:
    """Constant of one alignment switch: centre offset from gamma = 0, rad."""

    position_offset_rad: float = 0.0


def measure_alignment(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AlignmentDetectorParams,
    instance: AlignmentDetectorInstance = AlignmentDetectorInstance(),
) -> np.ndarray:
    """Event timestamps of the alignment detector from the true articulation angle.

    The switch is *armed* while |gamma - c| > window/2 + hysteresis and *inside* while
    |gamma - c| < window/2 (c: the instance's position offset); between the two it keeps its
    state. An event is the transition armed -> inside; its time is the linearly interpolated
    instant at which |gamma - c| crosses window/2, plus the latency. An event within
    ``min_interval_s`` of the previous *emitted* event is suppressed. A record that starts
    inside the window produces no event until the switch has been armed.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle, rad, sampled finely (the simulation's output rate; the angle
        must not cross the whole window between two samples).
    t_s : ndarray, shape (n,)
        Times of ``truth_rad``, s, increasing.
    params : AlignmentDetectorParams
    instance : AlignmentDetectorInstance, optional

    Returns
    -------
    ndarray, shape (n_events,)
        Event timestamps on the vehicle clock, s (the payload of channel ``angle.alignment``).
    """
    return measure_alignment_with_level(truth_rad, t_s, params, instance)[0]


def measure_alignment_with_level(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: AlignmentDetectorParams,
    instance: AlignmentDetectorInstance = AlignmentDetectorInstance(),
) -> tuple[np.ndarray, np.ndarray]:
    """Entry events and level reports of the alignment detector (one pass of the switch).

    The entry events are those of :func:`measure_alignment`. The level reports are the times
    k * ``level_report_period_s`` (k integer, vehicle clock) at which the switch output, as it
    was ``latency_s`` earlier, is ON: from an entry into |gamma - c| < window/2 (emitted or
    suppressed by the minimum interval) until |gamma - c| exceeds window/2 + hysteresis; a record
    that starts inside the window starts ON, one that starts in the hysteresis band starts OFF.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True articulation angle, rad, sampled finely.
    t_s : ndarray, shape (n,)
        Times of ``truth_rad``, s, increasing.
    params : AlignmentDetectorParams
    instance : AlignmentDetectorInstance, optional

    Returns
    -------
    events_t_s : ndarray, shape (n_events,)
        Entry-event timestamps, s (channel ``angle.alignment``).
    on_t_s : ndarray, shape (n_reports,)
        Level-report timestamps, s (channel ``angle.alignment_on``; empty if the period is 0).
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    gamma = _truth_vector(truth_rad, n, "truth_rad")
    if n < 2:
        return np.empty(0), np.empty(0)
    half = params.window_rad / 2.0
    period = params.level_report_period_s
    events = np.empty(n // 2 + 1)
    n_reports = int((t[-1] - t[0]) / period) + 2 if period > 0.0 else 0
    reports = np.empty(n_reports)
    count, n_on = _alignment_switch(
        gamma,
        t,
        instance.position_offset_rad,
        half,
        half + params.hysteresis_rad,
        params.min_interval_s,
        period,
        params.latency_s,
        events,
        reports,
    )
    return events[:count] + params.latency_s, reports[:n_on]


@numba.njit(cache=True)
def _alignment_switch(gamma, t, centre, half, rearm, min_interval, period, latency, events,
                      reports):
    # The switch is a state machine (hysteresis, minimum interval): inherently sequential.
    # state: -1 not yet armed (start in the hysteresis band), 0 armed (OFF), 1 inside (ON).
    # Level reports: the grid instant k * period samples the output as it was at
    # k * period - latency; for sample instants in [t[i-1], t[i]) that is the state after
    # sample i - 1.
    state = -1
    last = -np.inf
    count = 0
    n_on = 0
    g_prev = 0.0
    k_next = 0
    if period > 0.0:
        k_next = int(np.ceil((t[0] + latency) / period))
    for i in range(gamma.shape[0]):
        if period > 0.0 and i > 0:
            while k_next * period - latency < t[i]:
                if state == 1:
                    reports[n_on] = k_next * period
                    n_on += 1
                k_next += 1
        g = abs(gamma[i] - centre)
        new = 1 if g < half else (0 if g > rearm else state)
        if new == 1 and state == 0:
            # entry between samples i-1 and i: g_prev >= half > g, interpolate the crossing
            te = t[i - 1] + (g_prev - half) / (g_prev - g) * (t[i] - t[i - 1])
            if te - last >= min_interval:
                events[count] = te
                count += 1
                last = te
        state = new
        g_prev = g
    return count, n_on


# =============================================================================================
# Damper pressure transmitters (research note 1.6 and 1.8; vehicle-model spec 14.4)
# =============================================================================================


@dataclass(frozen=True, slots=True)
class PressureTransmitterParams:
    """Error model of a thin-film-on-steel chamber pressure transmitter, 0-250 bar.

    Parameters
    ----------
    range_pa : float
        Full scale FS, Pa (250 bar); readings saturate at FS and never go below 0 (the lowest
        code sits within half a code above 0, as the 10 % zero is not on the ADC grid).
    precharge_pa : float
        Precharge p_pre added to the model pressure (vehicle-model spec 14.4: 120 bar), Pa.
    zero_error_sigma_fs : float
        Zero error at the reference temperature, 1 sigma, fraction of FS [E; chosen so that the
        3-sigma RSS of zero and span errors (0.64 % FS) plus the 0.25 % bow stays inside the 1 % FS
        total error band].
    span_error_sigma : float
        Span (gain) error, 1 sigma, fraction [E, as above].
    nonlinearity_fs : float
        Peak of the parabolic (bow) nonlinearity, fraction of FS (0.25 % FS), sign drawn per
        instance.
    tc_zero_sigma_fs_per_k : float
        Zero temperature coefficient, 1 sigma, fraction of FS per K (0.15 % FS / 10 K [V]).
    tc_span_sigma_per_k : float
        Span temperature coefficient, 1 sigma, fraction per K (0.15 % / 10 K).
    noise_sigma_fs : float
        White noise, 1 sigma per sample, fraction of FS (0.05 % FS at 1 kHz [E]).
    response_10_90_s : float
        10-90 % step-response time, s (2 ms, Bosch PSS [V]); modelled as a first-order lag with
        ``tau = t_10_90 / ln 9``.
    ratio_low, ratio_high : float
        Ratiometric output at 0 and at FS, fraction of the supply (10-90 % [V]).
    adc_bits : int
        Resolution of the ADC reading the ratiometric output against the same supply (12).
    total_error_band_fs : float
        Stated total error band over temperature, fraction of FS (1 % FS); for checks.
    reference_temperature_degc : float
        Temperature of zero and span errors, degC.
    """

    range_pa: float = bar_to_pa(250.0)
    precharge_pa: float = bar_to_pa(120.0)
    zero_error_sigma_fs: float = 0.0015
    span_error_sigma: float = 0.0015
    nonlinearity_fs: float = 0.0025
    tc_zero_sigma_fs_per_k: float = 0.0015 / 10.0
    tc_span_sigma_per_k: float = 0.0015 / 10.0
    noise_sigma_fs: float = 0.0005
    response_10_90_s: float = 2.0e-3
    ratio_low: float = 0.1
    ratio_high: float = 0.9
    adc_bits: int = 12
    total_error_band_fs: float = 0.01
    reference_temperature_degc: float = REFERENCE_TEMPERATURE_DEGC

    def __post_init__(self) -> None:
        _positive(self, "range_pa", "total_error_band_fs")
        _nonneg(
            self,
            "precharge_pa",
            "zero_error_sigma_fs",
            "span_error_sigma",
            "nonlinearity_fs",
            "tc_zero_sigma_fs_per_k",
            "tc_span_sigma_per_k",
            "noise_sigma_fs",
            "response_10_90_s",
        )
        _check(
            0.0 <= self.ratio_low < self.ratio_high <= 1.0,
            f"need 0 <= ratio_low < ratio_high <= 1, got {self.ratio_low}, {self.ratio_high}",
        )
        _check(
            isinstance(self.adc_bits, int) and 2 <= self.adc_bits <= 32,
            f"adc_bits must be an int in [2, 32], was {self.adc_bits}",
        )

    @property
    def time_constant_s(self) -> float:
        """First-order time constant, s: t_10_90 / ln 9."""
        return self.response_10_90_s / math.log(9.0)

    @property
    def lsb_pa(self) -> float:
        """Pressure step of one ADC code, Pa: FS / ((ratio_high - ratio_low) (2**bits - 1))."""
        return self.range_pa / ((self.ratio_high - self.ratio_low) * (2**self.adc_bits - 1))


@dataclass(frozen=True, slots=True)
class PressureTransmitterInstance:
    """Constants of one transmitter (fractions of FS or of reading; see the params)."""

    zero_fs: float = 0.0
    span: float = 0.0
    nonlinearity_sign: float = 1.0
    tc_zero_fs_per_k: float = 0.0
    tc_span_per_k: float = 0.0


def measure_pressure(
    pressure_pa: np.ndarray,
    t_s: np.ndarray,
    params: PressureTransmitterParams,
    instance: PressureTransmitterInstance,
    rng: np.random.Generator,
    *,
    temperature_degc: TemperatureLike = None,
    fs_hz: float | None = None,
) -> np.ndarray:
    """Readings of a damper chamber pressure transmitter.

    Model::

        p  = lag(p_model + p_pre)                     first order, tau = t_10_90 / ln 9
        e  = FS (z + tz dT) + p (s + ts dT) + sign NL FS 4 (p/FS)(1 - p/FS) + sigma FS w
        ratio = r_lo + (r_hi - r_lo) clip(p + e, 0, FS) / FS     ratiometric output
        reading = (rint(ratio C) / C - r_lo) FS / (r_hi - r_lo), C = 2**bits - 1, clip to [0, FS]

    The ADC reads the ratiometric output against the same supply, so supply variations cancel
    and only the code grid remains.

    Parameters
    ----------
    pressure_pa : ndarray, shape (n,)
        Model chamber pressure relative to the precharge (vehicle-model spec 14.4), Pa.
    t_s : ndarray, shape (n,)
        Sample times (uniform), s.
    params : PressureTransmitterParams
    instance : PressureTransmitterInstance
    rng : numpy.random.Generator
        Source of the noise.
    temperature_degc : float, ndarray of shape (n,) or TemperatureTrace, optional
        Oil / sensor temperature, degC; None: reference temperature.
    fs_hz : float, optional
        Sample rate, Hz; inferred from ``t_s`` when omitted.

    Returns
    -------
    ndarray, shape (n,)
        Readings (absolute, including the precharge), Pa.
    """
    t = _time_vector(t_s)
    n = t.shape[0]
    p_model = _truth_vector(pressure_pa, n, "pressure_pa")
    if n == 0:
        return np.empty(0)
    fs = _rate_hz(t, fs_hz)
    a = math.exp(-1.0 / (fs * params.time_constant_s)) if params.response_10_90_s > 0.0 else 0.0
    seg = _temperature_segments(temperature_degc, t, params.reference_temperature_degc)
    out = np.empty(n)
    _pressure_chain(
        p_model,
        t,
        params.precharge_pa,
        a,
        params.range_pa,
        instance.zero_fs,
        instance.span,
        4.0 * params.nonlinearity_fs * instance.nonlinearity_sign,
        instance.tc_zero_fs_per_k,
        instance.tc_span_per_k,
        seg,
        params.noise_sigma_fs * params.range_pa,
        rng,
        params.ratio_low,
        params.ratio_high - params.ratio_low,
        float(2**params.adc_bits - 1),
        out,
    )
    return out


@numba.njit(cache=True)
def _pressure_chain(
    p_model,
    t,
    precharge,
    a,
    fsc,
    zero,
    span,
    bow,
    tcz,
    tcs,
    seg,
    sigma,
    rng,
    ratio_low,
    span_ratio,
    codes,
    out,
):
    # The transmitter lag is a recursion; errors, noise and the ratiometric ADC are fused into it.
    b = 1.0 - a
    p = p_model[0] + precharge  # steady-state start
    j = 0
    to_code = span_ratio * codes / fsc
    low_code = ratio_low * codes
    start, base_t, base_v, slope = seg
    for i in range(p_model.shape[0]):
        p = a * p + b * (p_model[i] + precharge)
        dtk, j = _segment_value(start, base_t, base_v, slope, t[i], j)
        u = p / fsc
        y = (
            p * (1.0 + span + tcs * dtk)
            + bow * fsc * u * (1.0 - u)
            + fsc * (zero + tcz * dtk)
            + sigma * rng.standard_normal()
        )
        y = min(max(y, 0.0), fsc)
        y = (np.rint(y * to_code + low_code) - low_code) / to_code
        out[i] = min(max(y, 0.0), fsc)


# =============================================================================================
# Steering-wheel angle, vehicle speed, valve set points, simple scalar channels
# =============================================================================================


@dataclass(frozen=True, slots=True)
class SteeringAngleParams:
    """Steering-wheel angle sensor (research note 1.5, all [E]).

    Parameters
    ----------
    range_rad : float
        +/-range, rad (780 deg).
    resolution_rad : float
        LSB, rad (0.1 deg).
    noise_sigma_rad : float
        White noise, 1 sigma per sample, rad (0.2 deg).
    offset_sigma_rad : float
        Zero offset, 1 sigma, rad (1.5 deg).
    latency_s : float
        CAN latency, s (10 ms) [E].
    """

    range_rad: float = 780.0 * RAD_PER_DEG
    resolution_rad: float = 0.1 * RAD_PER_DEG
    noise_sigma_rad: float = 0.2 * RAD_PER_DEG
    offset_sigma_rad: float = 1.5 * RAD_PER_DEG
    latency_s: float = 10.0e-3

    def __post_init__(self) -> None:
        _positive(self, "range_rad")
        _nonneg(self, "resolution_rad", "noise_sigma_rad", "offset_sigma_rad", "latency_s")


@dataclass(frozen=True, slots=True)
class SteeringAngleInstance:
    """Constant of one steering-angle sensor: zero offset, rad."""

    offset_rad: float = 0.0


def measure_steering_angle(
    truth_rad: np.ndarray,
    t_s: np.ndarray,
    params: SteeringAngleParams,
    instance: SteeringAngleInstance,
    rng: np.random.Generator,
) -> np.ndarray:
    """Steering-wheel angle readings: ``clip(Q(delta_SW + c + sigma w), +/-range)``.

    Parameters
    ----------
    truth_rad : ndarray, shape (n,)
        True steering-wheel angle delta_SW = i_s phi (vehicle-model spec 2.1), rad.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : SteeringAngleParams
    instance : SteeringAngleInstance
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n,)
        Readings, rad.
    """
    t = _time_vector(t_s)
    y = _truth_vector(truth_rad, t.shape[0], "truth_rad") + instance.offset_rad
    if params.noise_sigma_rad > 0.0:
        y += params.noise_sigma_rad * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_rad, -params.range_rad, params.range_rad)


@dataclass(frozen=True, slots=True)
class SpeedSensorParams:
    """Vehicle speed from the wheel-speed signal on CAN (all [E]).

    Parameters
    ----------
    range_mps : float
        Maximum reading, m/s (250 km/h, the J1939 wheel-based speed range [R]).
    resolution_mps : float
        LSB, m/s (1/256 km/h [R]).
    noise_sigma_mps : float
        White noise, 1 sigma per sample, m/s.
    scale_error_sigma : float
        Scale error from the tyre rolling radius, 1 sigma, fraction.
    latency_s : float
        Latency, s.
    """

    range_mps: float = kmh_to_mps(250.0)
    resolution_mps: float = kmh_to_mps(1.0 / 256.0)
    noise_sigma_mps: float = 0.02
    scale_error_sigma: float = 0.01
    latency_s: float = 20.0e-3

    def __post_init__(self) -> None:
        _positive(self, "range_mps")
        _nonneg(self, "resolution_mps", "noise_sigma_mps", "scale_error_sigma", "latency_s")


@dataclass(frozen=True, slots=True)
class SpeedSensorInstance:
    """Constant of one speed signal: scale (1 = ideal)."""

    scale: float = 1.0


def measure_speed(
    truth_mps: np.ndarray,
    t_s: np.ndarray,
    params: SpeedSensorParams,
    instance: SpeedSensorInstance,
    rng: np.random.Generator,
) -> np.ndarray:
    """Speed readings: ``clip(Q(scale u + sigma w), 0, range)``.

    Parameters
    ----------
    truth_mps : ndarray, shape (n,)
        True longitudinal speed u (vehicle-model spec 14.1), m/s.
    t_s : ndarray, shape (n,)
        Sample times, s.
    params : SpeedSensorParams
    instance : SpeedSensorInstance
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n,)
        Readings, m/s.
    """
    t = _time_vector(t_s)
    y = _truth_vector(truth_mps, t.shape[0], "truth_mps") * instance.scale
    if params.noise_sigma_mps > 0.0:
        y += params.noise_sigma_mps * rng.standard_normal(t.shape[0])
    return _quantise_clip(y, params.resolution_mps, 0.0, params.range_mps)


@dataclass(frozen=True, slots=True)
class ValveSetpointParams:
    """The valve set point as sent by the damping controller (a command, not a measurement).

    Parameters
    ----------
    resolution_pa : float
        Command resolution, Pa (0.01 bar) [E].
    range_pa : float
        Largest command, Pa (400 bar; Dmax is 220 bar, vehicle-model spec 7.3).
    """

    resolution_pa: float = 1.0e3
    range_pa: float = bar_to_pa(400.0)

    def __post_init__(self) -> None:
        _positive(self, "range_pa")
        _nonneg(self, "resolution_pa")


def measure_setpoint(
    setpoint_pa: np.ndarray, t_s: np.ndarray, params: ValveSetpointParams
) -> np.ndarray:
    """The commanded set point on the wire: quantised to the command resolution, no noise.

    Parameters
    ----------
    setpoint_pa : ndarray, shape (n,)
        Commanded valve set point p_set (vehicle-model spec 7.3), Pa, zero-order held at ``t_s``.
    t_s : ndarray, shape (n,)
        Sample times (the controller period, 100 Hz), s.
    params : ValveSetpointParams

    Returns
    -------
    ndarray, shape (n,)
        Set point, Pa.
    """
    t = _time_vector(t_s)
    y = _truth_vector(setpoint_pa, t.shape[0], "setpoint_pa").copy()
    return _quantise_clip(y, params.resolution_pa, 0.0, params.range_pa)


# =============================================================================================
# Defaults per noise model key, instance drawing
# =============================================================================================


def _accel_mount() -> AccelerometerParams:
    # ADXL357-class, impact-tolerant range (research note 1.8 accel_uniaxial_damper_mount).
    return AccelerometerParams(
        range_mps2=g_to_mps2(20.0),
        noise_density_mps2_rthz=g_to_mps2(80e-6),  # DS Rev0 80 ug/rtHz [V]
        bandwidth_hz=250.0,  # internal LPF = ODR/4 [V]
        adc_bits=20,
        offset_sigma_mps2=g_to_mps2(20e-3),  # [E]
        offset_tempco_sigma_mps2_per_k=g_to_mps2(0.25e-3),  # sigma; DS max 0.75 mg/degC [V]
        sensitivity_error_sigma=0.03,  # raw DS up to +-8 % [V]
        sensitivity_tempco_sigma_per_k=1e-4,  # 0.01 %/degC
        time_skew_sigma_s=50e-6 / math.sqrt(2.0),  # pair relative skew 50 us [E]
        self_test_shift_mps2=g_to_mps2(0.25),  # [E]
    )


def _accel_bumper() -> AccelerometerParams:
    # Same part at 40 g and 4 kHz ODR, filter at ODR/4 (research note 1.8,
    # accel_uniaxial_bumper_block).
    return replace(_accel_mount(), range_mps2=g_to_mps2(40.0), bandwidth_hz=1000.0)


def _accel_metalastik() -> AccelerometerParams:
    # ADXL355-class, low-g, lowest noise (research note 1.8 accel_dualaxis_metalastik).
    return AccelerometerParams(
        range_mps2=g_to_mps2(4.0),
        noise_density_mps2_rthz=g_to_mps2(25e-6),
        bandwidth_hz=250.0,
        adc_bits=20,
        offset_sigma_mps2=g_to_mps2(10e-3),
        offset_tempco_sigma_mps2_per_k=g_to_mps2(0.05e-3),  # DS max 0.15 mg/degC [R]
        sensitivity_error_sigma=0.01,
        sensitivity_tempco_sigma_per_k=1e-4,
        cross_axis_sigma=0.01,
        misalignment_sigma_rad=0.5 * RAD_PER_DEG,
        time_skew_sigma_s=50e-6 / math.sqrt(2.0),
        self_test_shift_mps2=g_to_mps2(0.25),
    )


def _accel_bearing() -> AccelerometerParams:
    # Two ADXL355 at +-2 g, pair calibrated (research note 1.8 accel_pair_main_bearing).
    return replace(_accel_metalastik(), range_mps2=g_to_mps2(2.0), pair_gain_mismatch_sigma=0.005)


def _imu_accel() -> AccelerometerParams:
    # BMA2x2 inside SMI130-class IMU (research note 1.2 / 1.8 imu_per_unit).
    return AccelerometerParams(
        range_mps2=g_to_mps2(4.0),
        noise_density_mps2_rthz=g_to_mps2(150e-6),  # [V]
        bandwidth_hz=None,
        adc_bits=12,  # [V]
        offset_sigma_mps2=g_to_mps2(20e-3),  # [E]; lifetime +-50 mg class [V]
        offset_tempco_sigma_mps2_per_k=g_to_mps2(1e-3),  # TCO +-1 mg/K [V]
        sensitivity_error_sigma=0.01,  # [E]
        cross_axis_sigma=0.01,  # [E]
        misalignment_sigma_rad=0.5 * RAD_PER_DEG,  # [E]
        time_skew_sigma_s=1e-3,  # time-sync 1 ms [E]
    )


_DEFAULTS = {
    "accel_bearing": _accel_bearing,
    "accel_metalastik": _accel_metalastik,
    "accel_mount": _accel_mount,
    "accel_bumper": _accel_bumper,
    "imu_gyro": GyroParams,
    "imu_accel": _imu_accel,
    "angle_primary": AngleSensorParams,
    "alignment_detector": AlignmentDetectorParams,
    "damper_pressure": PressureTransmitterParams,
    "steering_wheel_angle": SteeringAngleParams,
    "vehicle_speed": SpeedSensorParams,
    "package_temperature": PackageTemperatureParams,
    "valve_setpoint": ValveSetpointParams,
}


def default_sensor_params(noise_model: str):
    """Default parameters for a channel's ``noise_model`` key (``layout.NOISE_MODELS``).

    Raises
    ------
    ParameterError
        For an unknown key.
    """
    try:
        return _DEFAULTS[noise_model]()
    except KeyError:
        raise ParameterError(
            f"unknown noise model {noise_model!r}; known: {', '.join(sorted(_DEFAULTS))}"
        ) from None


def instance_rng(vehicle_seed: int, sensor_id: str) -> np.random.Generator:
    """The generator for one sensor's constants, derived from the vehicle seed and the sensor id.

    Uses ``SeedSequence(vehicle_seed, spawn_key=(crc32(sensor_id),))``: stable across Python
    runs (no ``hash()``), independent of the order in which sensors are drawn, and separate from
    the noise generator of a run, so a vehicle keeps its sensors' biases and gains from run to run.
    """
    _check(
        isinstance(vehicle_seed, int | np.integer) and vehicle_seed >= 0,
        f"vehicle_seed must be a non-negative int, was {vehicle_seed!r}",
    )
    key = zlib.crc32(sensor_id.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(int(vehicle_seed), spawn_key=(key,)))


def draw_sensor_instance(params, rng: np.random.Generator, n_axes: int = 1):
    """Draw the constants of one sensor instance for any params type of this module.

    Parameters
    ----------
    params : one of the ``*Params`` classes
    rng : numpy.random.Generator
        Instance generator (see :func:`instance_rng`).
    n_axes : int, optional
        Sensing axes, accelerometers only.

    Returns
    -------
    the matching ``*Instance`` (None for :class:`ValveSetpointParams`, which has no constants).
    """
    if isinstance(params, AccelerometerParams):
        return draw_accelerometer_instance(params, rng, n_axes)
    if isinstance(params, GyroParams):
        return GyroInstance(
            scale=1.0 + params.scale_error_sigma * float(rng.standard_normal()),
            bias_radps=params.bias_sigma_radps * float(rng.standard_normal()),
            bias_tempco_radps_per_k=params.bias_tempco_sigma_radps_per_k
            * float(rng.standard_normal()),
            skew_s=params.time_skew_sigma_s * float(rng.standard_normal()),
        )
    if isinstance(params, AngleSensorParams):
        return AngleSensorInstance(
            offset_rad=params.offset_sigma_rad * float(rng.standard_normal()),
            nonlinearity_phase_rad=float(rng.uniform(-math.pi, math.pi)),
        )
    if isinstance(params, AlignmentDetectorParams):
        return AlignmentDetectorInstance(
            params.position_offset_sigma_rad * float(rng.standard_normal())
        )
    if isinstance(params, PressureTransmitterParams):
        z, s, tz, ts = rng.standard_normal(4).tolist()
        return PressureTransmitterInstance(
            zero_fs=params.zero_error_sigma_fs * z,
            span=params.span_error_sigma * s,
            nonlinearity_sign=1.0 if rng.random() < 0.5 else -1.0,
            tc_zero_fs_per_k=params.tc_zero_sigma_fs_per_k * tz,
            tc_span_per_k=params.tc_span_sigma_per_k * ts,
        )
    if isinstance(params, SteeringAngleParams):
        return SteeringAngleInstance(params.offset_sigma_rad * float(rng.standard_normal()))
    if isinstance(params, SpeedSensorParams):
        return SpeedSensorInstance(1.0 + params.scale_error_sigma * float(rng.standard_normal()))
    if isinstance(params, PackageTemperatureParams):
        return PackageTemperatureInstance(
            offset_k=params.offset_sigma_k * float(rng.standard_normal()),
            phase_rad=float(rng.uniform(-math.pi, math.pi)),
        )
    if isinstance(params, ValveSetpointParams):
        return None
    raise ParameterError(f"no sensor instance model for params of type {type(params).__name__}")


# =============================================================================================
# All sensor instances of a vehicle
# =============================================================================================


@dataclass(frozen=True, slots=True)
class ImuInstance:
    """Constants of one IMU: its yaw-rate gyro and its (x, y) accelerometer."""

    gyro: GyroInstance
    accel: AccelerometerInstance


@dataclass(frozen=True, slots=True)
class VehicleSensors:
    """The drawn constants of every sensor of a layout on one vehicle.

    Attributes
    ----------
    by_sensor : dict
        Sensor component id -> instance (``AccelerometerInstance``, ``ImuInstance``,
        ``AngleSensorInstance``, ...), for every sensor component of the layout.
    package_temperature : dict
        MEMS package id -> ``PackageTemperatureInstance`` (true-temperature constants).
    vehicle_seed : int
        The seed they were drawn from.
    """

    by_sensor: dict
    package_temperature: dict
    vehicle_seed: int


_SENSOR_KIND_MODEL = {
    "angle_encoder": "angle_primary",
    "alignment_switch": "alignment_detector",
    "pressure_transmitter": "damper_pressure",
    "steering_angle_sensor": "steering_wheel_angle",
    "speed_sensor": "vehicle_speed",
}


def draw_vehicle_sensors(layout, vehicle_seed: int, params=None) -> VehicleSensors:
    """Draw the constants of every sensor of ``layout`` for the vehicle ``vehicle_seed``.

    Each accelerometer *pair* is drawn together (:func:`draw_accelerometer_pair`, so the pair
    calibration of the bearing holds) from ``instance_rng(vehicle_seed, member_id)``; every other
    sensor from ``instance_rng(vehicle_seed, sensor_id)``; package temperatures from
    ``instance_rng(vehicle_seed, "temp." + package_id)``. The result depends only on the seed and
    the ids, not on the order of the catalogue.

    Parameters
    ----------
    layout : articulation.layout.Layout
    vehicle_seed : int
        Non-negative seed identifying the vehicle.
    params : mapping, optional
        Noise-model key -> params, overriding :func:`default_sensor_params` per key.

    Returns
    -------
    VehicleSensors
    """
    overrides = dict(params or {})

    def model(key):
        return overrides[key] if key in overrides else default_sensor_params(key)

    by_sensor: dict = {}
    for pair_member in sorted({p.member for p in layout.pairs()}):
        pairs = [p for p in layout.pairs() if p.member == pair_member]
        first = pairs[0]
        n_axes = len(layout.component(pair_member).axes)
        a, b = draw_accelerometer_pair(
            model(first.channel_a.noise_model), instance_rng(vehicle_seed, pair_member), n_axes
        )
        by_sensor[first.channel_a.sensor] = a
        by_sensor[first.channel_b.sensor] = b
    temperature_params = model("package_temperature")
    package_temperature = {}
    for comp in layout.components:
        if comp.kind != "sensor":
            continue
        if comp.sensor_kind == "imu":
            rng = instance_rng(vehicle_seed, comp.id)
            by_sensor[comp.id] = ImuInstance(
                draw_sensor_instance(model("imu_gyro"), rng),
                draw_sensor_instance(model("imu_accel"), rng, n_axes=2),
            )
        elif comp.sensor_kind in _SENSOR_KIND_MODEL:
            by_sensor[comp.id] = draw_sensor_instance(
                model(_SENSOR_KIND_MODEL[comp.sensor_kind]), instance_rng(vehicle_seed, comp.id)
            )
        elif comp.id not in by_sensor:
            raise ParameterError(f"sensor {comp.id!r} ({comp.sensor_kind}) has no instance model")
        if comp.sensor_kind in ("accelerometer", "imu"):
            package_temperature[comp.id] = draw_sensor_instance(
                temperature_params, instance_rng(vehicle_seed, "temp." + comp.id)
            )
    return VehicleSensors(by_sensor, package_temperature, int(vehicle_seed))
