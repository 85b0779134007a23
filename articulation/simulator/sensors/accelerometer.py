"""MEMS accelerometers (research note 1.1 and 1.8): parameters, drawn constants, readings.

:func:`measure_accelerometer` runs the error chain on a truth already sampled at the
channel's stamps; :func:`measure_accelerometer_from_series` fuses the truth (a weighted sum
of truth-rate series) and the sampler into the same compiled loop for the stream generator
(same numbers and draws; ``docs/sensor-layer.md`` section 11).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.simulator.sensors.chain import (
    _output_constants,
    _run_chain,
    _sampled_sensor_chain,
    _temperature_segments,
    _uniform_sampled_chain_1,
    _uniform_sampled_chain_2,
    lowpass_coefficient,
)
from articulation.simulator.sensors.sampling import _phase_table, _uniform_phases
from articulation.simulator.sensors.selftest import SelfTest, _self_test_extra
from articulation.simulator.sensors.temperature import (
    REFERENCE_TEMPERATURE_DEGC,
    TemperatureLike,
)
from articulation.simulator.sensors.validation import (
    _check,
    _nonneg,
    _positive,
    _rate_hz,
    _time_vector,
    _truth_matrix,
)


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


def _output_stage(params: AccelerometerParams, fs: float) -> tuple:
    """The chain's output-stage constants at rate ``fs`` (Hz): white noise ``N sqrt(fs/2)``
    before the filter, the filter pole, the LSB and the +/-range (:func:`_output_constants`)."""
    return _output_constants(
        params.noise_density_mps2_rthz * math.sqrt(fs / 2.0),
        lowpass_coefficient(params.bandwidth_hz, fs),
        params.lsb_mps2,
        -params.range_mps2,
        params.range_mps2,
    )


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
        rng,
        _output_stage(params, fs),
    )


#: Most truth series one call of :func:`measure_accelerometer_from_series` combines (the
#: compiled kernel takes a fixed-size tuple, so that one compiled version serves every package).
MAX_SERIES_TERMS = 8


def measure_accelerometer_from_series(
    series: Sequence[np.ndarray],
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
    products: Sequence[tuple[int, int]] | None = (),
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
        raise DimensionError(f"series must hold 1 to {MAX_SERIES_TERMS} arrays, held {len(cols)}")
    m = cols[0].shape[0]
    if any(c.shape != (m,) for c in cols) or m < 2:
        raise DimensionError(
            f"series must be 1-D arrays of one length >= 2, had shapes {[c.shape for c in cols]}"
        )
    pairs = np.asarray(products, dtype=np.int64).reshape(-1, 2)
    if np.any((pairs < 0) | (pairs >= len(cols))):
        raise ParameterError(f"products must index the {len(cols)} series, were {products}")
    n_all = len(cols) + pairs.shape[0]
    if w.shape != (k, n_all):
        raise DimensionError(
            f"weights must have shape ({k}, {n_all}) (axes of the instance, series and "
            f"products), had {w.shape}"
        )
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
    const = _output_stage(params, fs)
    out = np.empty((n, k))
    if pattern is not None and k <= 2:
        # uniform stamps (so increasing): the temperature segments as sample ranges
        bounds = np.searchsorted(t, seg[0][1:-1], side="left")
        bounds = np.concatenate(([0], bounds, [n])).astype(np.int64)
        kernel = _uniform_sampled_chain_2 if k == 2 else _uniform_sampled_chain_1
        finite = kernel(
            padded,
            term_idx,
            term_w,
            n_terms,
            base,
            frac,
            p,
            q,
            k_lo,
            k_hi,
            p0,
            step,
            t,
            *chain,
            bounds,
            seg[1],
            seg[2],
            seg[3],
            extra,
            rng,
            const,
            out,
        )
    else:
        finite = _sampled_sensor_chain(
            padded,
            term_idx,
            term_w,
            n_terms,
            base,
            frac,
            p,
            q,
            k_lo,
            k_hi,
            p0,
            step,
            positions,
            t,
            *chain,
            seg,
            extra,
            rng,
            const,
            out,
        )
    if not finite:
        raise DataError("the truth series contain non-finite values at the sampled instants")
    return out
