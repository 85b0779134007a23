"""Yaw-rate gyroscope of the IMUs (research note 1.2 and 1.8): the difference of the two
units' readings is the measured articulation rate (paper eq 6)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from articulation.layout import IMU_GYRO_NOISE_DENSITY_RADPS_RTHZ
from articulation.simulator.sensors.chain import (
    _output_constants,
    _run_chain,
    lowpass_coefficient,
)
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
from articulation.units import RAD_PER_DEG


@dataclass(frozen=True, slots=True)
class GyroParams:
    """Error model of a MEMS yaw-rate gyro (z axis of an IMU).

    Parameters
    ----------
    range_radps : float
        Full scale +/-range, rad/s (125 deg/s [V]).
    noise_density_radps_rthz : float
        Rate noise as one-sided amplitude spectral density N, rad/s/sqrt(Hz) (default
        :data:`articulation.layout.IMU_GYRO_NOISE_DENSITY_RADPS_RTHZ`, 0.014 deg/s/sqrt(Hz),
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
    noise_density_radps_rthz: float = IMU_GYRO_NOISE_DENSITY_RADPS_RTHZ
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
    n: int = t.shape[0]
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
        # Imported here: scipy.signal costs about a second at start-up and only this path
        # needs it (issue 15, item 7).
        import scipy.signal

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
        rng,
        _output_constants(
            params.noise_density_radps_rthz * math.sqrt(fs / 2.0),
            lowpass_coefficient(params.bandwidth_hz, fs),
            params.lsb_radps,
            -params.range_radps,
            params.range_radps,
        ),
    )
    return out[:, 0]
