"""Damper pressure transmitters (research note 1.6 and 1.8; vehicle-model spec 14.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from articulation.simulator.sensors.chain import _pressure_chain, _temperature_segments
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
    _truth_vector,
)
from articulation.units import bar_to_pa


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
