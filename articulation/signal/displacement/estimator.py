"""The streaming pair-displacement estimator and its batch form :func:`estimate_displacement`.

The estimator carries filter states, partial blocks, hops and windows, and the regression sums;
it runs the per-sample filtering in one compiled pass (:mod:`.kernel`), updates the gain ratio
per hop (:mod:`.gain`) and estimates every completed window (:mod:`.tone`). Chunk-invariant and
checkpointable (``state_dict`` / ``from_state_dict``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt
from scipy import signal

from articulation.errors import DataError, DimensionError, ParameterError, StateError
from articulation.signal import bands
from articulation.signal.displacement.gain import gain_ratio_from_sums
from articulation.signal.displacement.kernel import _HOP_FB_DD, _pad_sections, _pair_block_kernel
from articulation.signal.displacement.params import DisplacementParams
from articulation.signal.displacement.plan import choose_decimation, tone_plan
from articulation.signal.displacement.steady_state import _steady_state_zi_last
from articulation.signal.displacement.tone import tone_windows
from articulation.signal.displacement.windows import DisplacementWindows

# The format tag keeps the module path of before the split: older checkpoints still load.
_STATE_FORMAT = "articulation.signal.displacement.DisplacementEstimator/1"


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

    Examples
    --------
    >>> est = DisplacementEstimator(15.0, 1000.0)
    >>> rows = est.process(0, acc_a, acc_b)       # doctest: +SKIP
    >>> rows.amplitude_m[rows.valid[:, 0], 0]     # doctest: +SKIP
    """

    def __init__(
        self,
        f_nominal_hz: npt.ArrayLike,
        fs_hz: float,
        params: DisplacementParams | None = None,
    ):
        params = DisplacementParams() if params is None else params
        if not isinstance(params, DisplacementParams):
            raise ParameterError(f"params must be a DisplacementParams, was {type(params)}")
        if not (np.isfinite(fs_hz) and fs_hz > 0.0):
            raise ParameterError(f"fs_hz must be positive and finite, was {fs_hz!r}")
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
            params.common_mode_lo_hz,
            params.common_mode_hi_hz,
            fs_d,
            params.common_mode_order_lo,
            params.common_mode_order_hi,
        )
        sos_fb = bands.double_integrator_sos(
            params.fullband_highpass_hz, self._fs_hz, params.fullband_order
        )
        n_sec = max(sos_fb.shape[0], self._plan.sos.shape[1])
        self._sos_fast = np.stack(
            [
                np.stack([_pad_sections(bp, n_sec)] * 2 + [_pad_sections(sos_fb, n_sec)] * 2)
                for bp in self._plan.sos
            ]
        )  # (n_axes, 4, n_sec, 6): band-pass A, B; full band A, B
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
    def n_axes(self) -> int:
        """Number of pair axes."""
        return self._f_nominal_hz.shape[0]

    @property
    def fs_hz(self) -> float:
        """Sample rate, Hz."""
        return self._fs_hz

    @property
    def params(self) -> DisplacementParams:
        """Settings (:class:`DisplacementParams`)."""
        return self._params

    @property
    def window_samples(self) -> int:
        """Window length L, samples."""
        return self._window

    @property
    def hop_samples(self) -> int:
        """Hop between window ends, samples."""
        return self._hop

    @property
    def decimation(self) -> int:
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

    def process(
        self, k0: int, acc_a_mps2: npt.ArrayLike, acc_b_mps2: npt.ArrayLike
    ) -> DisplacementWindows:
        """Consume a batch of both sensors and return the windows it completes.

        Parameters
        ----------
        k0 : int
            Grid index of the batch's first sample (time k0 / fs_hz); it stamps the windows.
            The filters run on through the batches as if they were contiguous: after a gap in
            the data, continue with :meth:`restarted`.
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
        k_origin = k0 - self._n_total  # grid index of the stream's first sample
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
            np.ascontiguousarray(pair[:, :n_use]),
            d,
            self._hop_blocks,
            phase,
            self._sos_fast,
            self._zi_fast,
            self._sos_cm,
            self._zi_cm,
            self._hop_acc,
            bp,
            hop_sums,
        )
        self._buffer = np.concatenate([self._buffer, bp], axis=2)
        if n_new_hops == 0:
            return self._empty()
        return self._complete_hops(hop_sums, k_origin)

    def _start_filters(self, a0, b0):
        pair0 = np.concatenate([a0, b0])
        self._zi_cm = _steady_state_zi_last(self._sos_cm, pair0)
        for i in range(self.n_axes):
            for c, x0 in enumerate((a0[i], b0[i], a0[i], b0[i])):
                self._zi_fast[i, c] = signal.sosfilt_zi(self._sos_fast[i, c]) * x0

    def _complete_hops(self, hop_sums, k_origin):
        """Gain update for every completed hop, then the windows that end on them (stamped on
        the grid that puts the stream's first sample at ``k_origin``)."""
        first_hop = self._n_hops
        n_new = hop_sums.shape[0]
        self._n_hops += n_new
        gain_ratio, gain_sigma = self._update_gain(hop_sums, first_hop)

        # Full-band sums over the last hops_per_window hops, for every hop that ends a window.
        history = np.concatenate([self._fb_history, hop_sums[:, _HOP_FB_DD:]], axis=0)
        self._fb_history = history[max(0, history.shape[0] - self._hops_per_window + 1) :].copy()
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
        fields = {
            name: out[name].T
            for name in ("amplitude_m", "sigma_m", "frequency_hz", "snr", "band_amplitude_m")
        }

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
            t_s=(k_origin + end_samples) / self._fs_hz,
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
            return (
                np.ones((n_new, self.n_axes)),
                np.full((n_new, self.n_axes), self._params.gain_prior_sigma),
            )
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
                self._gain_sums,
                self._gain_weight,
                self._gain_weight_sq,
            )
        effective = weight**2 / np.maximum(weight_sq, 1.0)
        return gain_ratio_from_sums(
            sums[:, 0],
            sums[:, 1],
            sums[:, 2],
            effective[:, None],
            self._params.common_mode_hi_hz - self._params.common_mode_lo_hz,
            self._fs_hz / self._decimation,
            self._params.gain_prior_sigma,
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
        # Checkpoints of before the k0 argument also hold the "t0_s" the estimator was built
        # with; the batches' k0 stamp the windows now, and it is ignored.
        return {
            "f_nominal_hz": [float(f) for f in self._f_nominal_hz],
            "fs_hz": self._fs_hz,
            "params": dataclasses.asdict(self._params),
        }

    def restarted(self) -> DisplacementEstimator:
        """A fresh estimator with the same axes, rate and settings (after a gap in the data:
        filters, windows and the gain regression start again)."""
        return DisplacementEstimator(self._f_nominal_hz, self._fs_hz, self._params)

    _ARRAYS = ("pending", "buffer", "hop_acc", "fb_history", "zi_cm", "zi_fast", "gain_sums")

    def state_dict(self) -> dict:
        """Complete state as plain Python scalars, lists, dicts and numpy arrays (copies).

        Returns
        -------
        dict
            Restores exactly with :meth:`from_state_dict`.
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

    @classmethod
    def from_state_dict(
        cls,
        state: dict,
        f_nominal_hz: npt.ArrayLike | None = None,
        fs_hz: float | None = None,
        params: DisplacementParams | None = None,
    ) -> DisplacementEstimator:
        """Build an estimator from a :meth:`state_dict` (configuration included).

        Parameters
        ----------
        state : dict
            From :meth:`state_dict`.
        f_nominal_hz, fs_hz, params : optional
            As for :class:`DisplacementEstimator`; each given one must equal the checkpoint's
            (default: the checkpoint's).

        Returns
        -------
        DisplacementEstimator

        Raises
        ------
        StateError
            If the format or the configuration differs, or the arrays are inconsistent.
        """
        if not isinstance(state, dict) or state.get("format") != _STATE_FORMAT:
            raise StateError(f"not a DisplacementEstimator state (format {_STATE_FORMAT!r})")
        estimator = cls(
            state["f_nominal_hz"] if f_nominal_hz is None else f_nominal_hz,
            state["fs_hz"] if fs_hz is None else fs_hz,
            DisplacementParams(**state["params"]) if params is None else params,
        )
        for key, value in estimator._config().items():
            if state.get(key) != value:
                raise StateError(
                    f"checkpoint {key} = {state.get(key)!r} differs from this estimator's {value!r}"
                )
        n_axes = estimator.n_axes
        arrays = {}
        for key in estimator._ARRAYS:
            if key not in state:
                raise StateError(f"checkpoint lacks {key!r}")
            arrays[key] = np.array(state[key], dtype=float)
        fixed = ("hop_acc", "zi_cm", "zi_fast", "gain_sums")
        for key in fixed:
            expected = getattr(estimator, "_" + key).shape
            if arrays[key].shape != expected:
                raise StateError(
                    f"checkpoint {key} has shape {arrays[key].shape}, expected {expected}"
                )
        pending, buffer = arrays["pending"], arrays["buffer"]
        history = arrays["fb_history"]
        if (
            pending.ndim != 2
            or pending.shape[0] != 2 * n_axes
            or pending.shape[1] >= estimator._decimation
            or buffer.ndim != 3
            or buffer.shape[:2] != (2, n_axes)
            or history.ndim != 3
            or history.shape[1:] != (3, n_axes)
        ):
            raise StateError("checkpoint pending/buffer/fb_history arrays have wrong shapes")
        n_total, n_hops = int(state["n_total"]), int(state["n_hops"])
        buffer_start = int(state["buffer_start"])
        blocks = buffer_start + buffer.shape[2]
        if blocks * estimator._decimation + pending.shape[1] != n_total or (
            blocks // estimator._hop_blocks != n_hops
        ):
            raise StateError(
                f"checkpoint counters (n_total={n_total}, n_hops={n_hops}, {blocks} blocks, "
                f"{pending.shape[1]} pending samples) are inconsistent"
            )
        estimator._n_total, estimator._n_hops, estimator._buffer_start = (
            n_total,
            n_hops,
            buffer_start,
        )
        for key, value in arrays.items():
            setattr(estimator, "_" + key, value)
        estimator._gain_weight = float(state["gain_weight"])
        estimator._gain_weight_sq = float(state["gain_weight_sq"])
        return estimator


def estimate_displacement(
    acc_a_mps2: npt.ArrayLike,
    acc_b_mps2: npt.ArrayLike,
    f_nominal_hz: npt.ArrayLike,
    fs_hz: float,
    params: DisplacementParams | None = None,
    k0: int = 0,
) -> DisplacementWindows:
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
    k0 : int, optional
        Grid index of the first sample (time k0 / fs_hz).

    Returns
    -------
    DisplacementWindows
    """
    return DisplacementEstimator(f_nominal_hz, fs_hz, params).process(k0, acc_a_mps2, acc_b_mps2)
