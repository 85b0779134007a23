"""The sensor chain shared by the models: noise arithmetic, quantisation, the compiled kernels.

The linear chain of the accelerometers and gyros (research note 1.1, 1.2, 1.7)::

    u = (M @ x)[r] * (1 + gtc[r] dT) + b0[r] + btc[r] dT + sigma w + extra     per sample, axis
    y = LPF(u)                      one pole, -3 dB at the bandwidth, steady-state start
    reading = clip(LSB * rint(y / LSB), lo, hi)

Noise is drawn inside the compiled kernels (numba's ``Generator.standard_normal`` consumes the
generator exactly as NumPy does, about 3x faster), and the compiled loops exist because each
contains a recursion that is inherently sequential: the output low-pass of the linear chain
(:func:`_linear_sensor_chain`, and with the sampler fused in front of it
:func:`_uniform_sampled_chain` and :func:`_sampled_sensor_chain`) and the pressure
transmitter's lag (:func:`_pressure_chain`). The memoryless stages around a recursion are fused
into its loop so memory is touched once. The three linear kernels share the output stage
(:func:`_chain_output`: tempco, noise, extra, low-pass, quantisation, saturation), so the chain's
equation is written once; each keeps its own loop around it (see the kernels' comments).

Every compiled kernel of the sensor models except the alignment switch lives here: they call
the inlined stages above, and numba's cache does not see a change in another file.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from articulation.simulator.sensors.temperature import _temperature_knots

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
# Quantisation and saturation of the memoryless sensors (NumPy; the kernels do it per sample)
# =============================================================================================


def _quantise_clip(y: np.ndarray, lsb: float, lo: float, hi: float) -> np.ndarray:
    """In place: round to the LSB grid (lsb > 0), then clip to [lo, hi] (saturation)."""
    if lsb > 0.0:
        y *= 1.0 / lsb
        np.rint(y, out=y)
        y *= lsb
    np.clip(y, lo, hi, out=y)
    return y


# =============================================================================================
# The temperature as segments for the compiled kernels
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


# =============================================================================================
# The output stage of the linear chain, written once for its three kernels (inlined into each
# loop, so it costs what the hand-written statements cost)
# =============================================================================================


def _output_constants(sigma: float, a: float, lsb: float, lo: float, hi: float) -> tuple:
    """The constants of :func:`_chain_output` as one tuple of floats for the kernels.

    ``sigma``: white noise per sample before the filter; ``a``: the low-pass pole
    (:func:`lowpass_coefficient`); ``lsb``: quantisation step (0: none); ``lo``, ``hi``:
    saturation, all in the channel unit.
    """
    a = float(a)
    lsb = float(lsb)
    return (float(sigma), a, 1.0 - a, lsb, 1.0 / lsb if lsb > 0.0 else 0.0, float(lo), float(hi))


@numba.njit(cache=True, inline="always")
def _chain_output(v, dtk, gain_tc, offset, offset_tc, rng, extra, has_extra, i, r, state, const):
    # Axis r of sample i from its sensed truth v = (M @ x)[r]: temperature-dependent gain and
    # offset, white noise, the additive extra (self-test, gyro in-run bias), the one-pole
    # low-pass, quantisation and saturation. Returns (filter state, reading). The statements
    # and their order fix the numbers and the draws from rng (one per sample and axis, in the
    # order of rng.standard_normal((n, k))).
    sigma, a, b, lsb, inv_lsb, lo, hi = const
    v = v * (1.0 + gain_tc * dtk) + offset + offset_tc * dtk
    v += sigma * rng.standard_normal()
    if has_extra:
        v += extra[i, r]
    if i == 0:
        state = v  # start in steady state: no artificial start-up transient
    else:
        state = a * state + b * v
    y = state
    if lsb > 0.0:
        y = np.rint(y * inv_lsb) * lsb
    return state, min(max(y, lo), hi)


# =============================================================================================
# The compiled linear sensor chain (gain/misalignment, bias, tempco, additive noise, one-pole
# low-pass, quantisation, saturation)
# =============================================================================================


@numba.njit(cache=True)
def _linear_sensor_chain(x, t, mat, offset, offset_tc, gain_tc, seg, extra, rng, const, out):
    # The one-pole low-pass is a recursion (inherently sequential); the memoryless stages around
    # it, the white noise and the walk along the temperature knots are fused into the same loop
    # so the arrays are touched once. numba's Generator.standard_normal consumes the generator
    # exactly like NumPy's, in the order of rng.standard_normal((n, k)), only faster.
    n, k = x.shape
    has_extra = extra.shape[0] == n
    state = np.zeros(k)
    start, base_t, base_v, slope = seg
    j = 0
    for i in range(n):
        dtk, j = _segment_value(start, base_t, base_v, slope, t[i], j)
        for r in range(k):
            v = 0.0
            for c in range(k):
                v += mat[r, c] * x[i, c]
            state[r], out[i, r] = _chain_output(
                v,
                dtk,
                gain_tc[r],
                offset[r],
                offset_tc[r],
                rng,
                extra,
                has_extra,
                i,
                r,
                state[r],
                const,
            )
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
    rng,
    const,
):
    """Run :func:`_linear_sensor_chain`; ``extra`` is an (n, k) additive array or None, ``const``
    the tuple of :func:`_output_constants`."""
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
        rng,
        const,
        out,
    )
    return out


# =============================================================================================
# The accelerometer chain with the sampler fused in front of it
# (:func:`articulation.simulator.sensors.accelerometer.measure_accelerometer_from_series`)
# =============================================================================================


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
    series,
    term_idx,
    term_w,
    n_terms,
    phase_base,
    phase_frac,
    p,
    q,
    k_lo,
    k_hi,
    p0,
    step,
    t,
    mat,
    offset,
    offset_tc,
    gain_tc,
    seg_bounds,
    seg_base_t,
    seg_base_v,
    seg_slope,
    extra,
    rng,
    const,
    out,
    two,
):
    # _sampled_sensor_chain for uniform stamps and one or two axes: the same stages in the
    # same order (so the same numbers and draws), with the state in scalars and the
    # temperature walked segment by segment instead of sample by sample. `two` (two axes) is a
    # compile-time constant: one compiled loop per case, without the other's branches.
    # nogil: streams.generate_streams may run packages on threads, each with its own rng.
    numba.literally(two)
    n = out.shape[0]
    m = series[0].shape[0]
    has_extra = extra.shape[0] == n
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
                # the weighted sums at the two neighbouring truth samples, in series order;
                # written out per axis: through _truth_node (arrays) or an inlined per-axis
                # helper taking the series tuple this loop ran 2x slower (measured)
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
            y0, out[i, 0] = _chain_output(
                v, dtk, g0, o0, c0, rng, extra, has_extra, i, 0, y0, const
            )
            if two:
                v = 0.0
                v += m10 * x0
                v += m11 * x1
                y1, out[i, 1] = _chain_output(
                    v, dtk, g1, o1, c1, rng, extra, has_extra, i, 1, y1, const
                )
    return math.isfinite(check)


@numba.njit(cache=True, nogil=True)
def _uniform_sampled_chain_1(
    series,
    term_idx,
    term_w,
    n_terms,
    phase_base,
    phase_frac,
    p,
    q,
    k_lo,
    k_hi,
    p0,
    step,
    t,
    mat,
    offset,
    offset_tc,
    gain_tc,
    seg_bounds,
    seg_base_t,
    seg_base_v,
    seg_slope,
    extra,
    rng,
    const,
    out,
):
    return _uniform_sampled_chain(
        series,
        term_idx,
        term_w,
        n_terms,
        phase_base,
        phase_frac,
        p,
        q,
        k_lo,
        k_hi,
        p0,
        step,
        t,
        mat,
        offset,
        offset_tc,
        gain_tc,
        seg_bounds,
        seg_base_t,
        seg_base_v,
        seg_slope,
        extra,
        rng,
        const,
        out,
        False,
    )


@numba.njit(cache=True, nogil=True)
def _uniform_sampled_chain_2(
    series,
    term_idx,
    term_w,
    n_terms,
    phase_base,
    phase_frac,
    p,
    q,
    k_lo,
    k_hi,
    p0,
    step,
    t,
    mat,
    offset,
    offset_tc,
    gain_tc,
    seg_bounds,
    seg_base_t,
    seg_base_v,
    seg_slope,
    extra,
    rng,
    const,
    out,
):
    return _uniform_sampled_chain(
        series,
        term_idx,
        term_w,
        n_terms,
        phase_base,
        phase_frac,
        p,
        q,
        k_lo,
        k_hi,
        p0,
        step,
        t,
        mat,
        offset,
        offset_tc,
        gain_tc,
        seg_bounds,
        seg_base_t,
        seg_base_v,
        seg_slope,
        extra,
        rng,
        const,
        out,
        True,
    )


@numba.njit(cache=True, nogil=True)
def _sampled_sensor_chain(
    series,
    term_idx,
    term_w,
    n_terms,
    phase_base,
    phase_frac,
    p,
    q,
    k_lo,
    k_hi,
    p0,
    step,
    positions,
    t,
    mat,
    offset,
    offset_tc,
    gain_tc,
    seg,
    extra,
    rng,
    const,
    out,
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
            state[r], out[i, r] = _chain_output(
                v,
                dtk,
                gain_tc[r],
                offset[r],
                offset_tc[r],
                rng,
                extra,
                has_extra,
                i,
                r,
                state[r],
                const,
            )
    return math.isfinite(check)


# =============================================================================================
# The pressure transmitter's chain (lag, errors, ratiometric ADC)
# =============================================================================================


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
