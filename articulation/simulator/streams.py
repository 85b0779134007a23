"""A run's sensor streams and its ground truth, end to end (issue #3).

This module joins the pieces of the simulator into what the monitor, the service and the
campaigns consume:

1. the **vehicle run** (:class:`~articulation.simulator.simulation.Simulator`, paper eqs 1-28
   with the damping algorithm of section 2.4; valve faults act here);
2. the **road** (ISO 8608 class, :mod:`articulation.simulator.road`) and the **joint members'
   local dynamics** (:mod:`articulation.simulator.joint_mechanics`, driven by the vehicle's
   pin, damper and end-stop forces; mechanical faults act here through ``Fault.severity_at``);
3. the **sensor layer** of paper section 4 (:mod:`articulation.simulator.sensors`: each
   channel of :mod:`articulation.layout` sampled at its own rate on the vehicle clock, with the
   drawn constants of the vehicle's sensors and the run's noise), then the **sensor faults**
   (:func:`articulation.simulator.faults.apply_sensor_faults`, with a ``valid`` mask for
   dropout);
4. the **ground truth** beside the streams (:class:`Truth`: articulation angle and rate, the
   members' true relative displacement and its band amplitude, fault severities, valve states,
   damping level and emergency flags).

What each accelerometer reads (vehicle-model spec [E14.1], joint-mechanics convention): the
rigid-body acceleration of its own body point in its own body frame, plus the road base
acceleration of its member (side A and side B alike), plus the member's relative acceleration
``ẍ`` on side B only. The member quantities are along the member's axes in the rear-unit frame
F2; a package on the front body (the bearing's and the bumpers' side A) sees them rotated by
``R(γ)ᵀ`` into F1 (spec 2.1). So for the metalastiks and the mounts (both sides on the rear body at
one point) ``B − A = ẍ`` exactly, and for the bearing ``B − R(γ)·A = ẍ``; the sensors add only
their errors. The IMUs read the rigid-body motion of their points (no road term: the planar model
has no vertical dynamics and the IMU axes are horizontal).

Randomness: the sensor *constants* come from the vehicle seed (``draw_vehicle_sensors``: a
vehicle keeps its sensors across runs); everything drawn during a run (road profile, sensor
noise, in-run gyro bias, noise-burst faults) comes from the ``rng`` passed in, split with
``Generator.spawn`` into one child per road and per channel, so adding a fault to one channel
never changes another channel's noise. The global NumPy generator is never used.

The Parquet layout, the batch cutting and the measured cost are in ``docs/sensor-layer.md``
(sections 7-11; the measured cost also in ``BENCHMARKS.md``).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np
from numba import njit

from articulation.batches import (
    GRID_TOLERANCE,
    MAX_BATCH_DURATION_S,
    MAX_SEQ,
    Batch,
    Block,
    grid_range,
    is_seq,
    validate,
)
from articulation.errors import DataError, DimensionError, ParameterError
from articulation.layout import (
    ANGLE_ALIGNMENT_ID,
    ANGLE_ALIGNMENT_ON_ID,
    ANGLE_PRIMARY_ID,
    JointGeometry,
    Layout,
    default_layout,
    imu_channel_id,
)
from articulation.plant import DAMPER_MOUNTS, LEVEL_SET_POINT_PA, DamperMounts
from articulation.simulator import sensors as sn
from articulation.simulator.dynamics import OUTPUT_NAMES, STATE_NAMES
from articulation.simulator.faults import Fault, apply_sensor_faults, format_fault, parse_fault
from articulation.simulator.joint_mechanics import (
    MEMBER_IDS,
    MemberParameters,
    default_bumper_geometry,
    member_loads_from_result,
    member_parameters_from_layout,
    simulate_joint,
)
from articulation.simulator.results import SimulationResult
from articulation.simulator.road import (
    ROAD_CLASS_GD_N0_M3,
    RoadTransferParameters,
    road_base_accelerations,
)

__all__ = [
    "FORMAT_VERSION",
    "ChannelStream",
    "StreamOptions",
    "StreamSet",
    "Truth",
    "band_amplitude_m",
    "generate_streams",
    "load_parquet",
    "save_parquet",
    "simulate_streams",
]

#: Version of the Parquet layout written by :func:`save_parquet`.
FORMAT_VERSION = 1
#: Ratio of the band edges to the member's nominal frequency: the band is one octave
#: [f/√2, f·√2] centred (geometrically) on it.
BAND_EDGE_RATIO = math.sqrt(2.0)

_NS_PER_S = 1_000_000_000
# the fault kinds that act on the joint members' mechanics
_MECHANICAL_KINDS = frozenset({"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear"})


# ------------------------------------------------------------------------------------------
# Options and containers
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class StreamOptions:
    """How streams and truth are produced (everything except the run, faults and rng).

    Attributes
    ----------
    road_class : str or None
        ISO 8608 road class "A" ... "H" of the road excitation (:mod:`..road`); None: a
        perfectly smooth road (no base vibration).
    vehicle_seed : int
        Seed of the vehicle's sensor constants (``sensors.draw_vehicle_sensors``), >= 0.
    sensor_params : mapping or None
        Noise-model key -> params overriding ``sensors.default_sensor_params`` per key.
    joint_parameters : mapping or None
        Member id -> ``MemberParameters``; default from the layout's nominal frequencies.
    road_params : RoadTransferParameters or None
        Axles, quarter-car and profile grid of the road model; default its defaults.
    truth_decimation : int
        The truth grid keeps every n-th sample of the simulation's output grid (>= 1; 1 keeps
        the full rate, e.g. 1 kHz). The streams always use the full rate.
    band_window_s : float
        Window of the band amplitude, s (> 0); its length in samples must be a whole number.
    self_test : SelfTest or None
        Commanded self-test of every MEMS accelerometer package (paper section 4); None: none.
    """

    road_class: str | None = "C"
    vehicle_seed: int = 0
    sensor_params: Mapping | None = None
    joint_parameters: Mapping[str, MemberParameters] | None = None
    road_params: RoadTransferParameters | None = None
    truth_decimation: int = 1
    band_window_s: float = 1.0
    self_test: sn.SelfTest | None = None

    def __post_init__(self) -> None:
        if self.road_class is not None and self.road_class not in ROAD_CLASS_GD_N0_M3:
            raise ParameterError(
                f"road_class must be one of {sorted(ROAD_CLASS_GD_N0_M3)} or "
                f"None, was {self.road_class!r}"
            )
        if not (isinstance(self.vehicle_seed, int | np.integer) and self.vehicle_seed >= 0):
            raise ParameterError(
                f"vehicle_seed must be a non-negative int, was {self.vehicle_seed!r}"
            )
        if not (isinstance(self.truth_decimation, int | np.integer) and self.truth_decimation >= 1):
            raise ParameterError(
                f"truth_decimation must be an int >= 1, was {self.truth_decimation!r}"
            )
        if not (math.isfinite(self.band_window_s) and self.band_window_s > 0):
            raise ParameterError(f"band_window_s must be positive, was {self.band_window_s}")


@dataclass(frozen=True, slots=True, eq=False)
class ChannelStream:
    """One channel's samples as the vehicle sends them.

    Attributes
    ----------
    channel_id : str
        Id in :mod:`articulation.layout`.
    rate_hz : float or None
        Sample rate, Hz; None for an event channel.
    k0 : int
        Grid index of the first sample (sample i is at ``(k0 + i) / rate_hz`` on the vehicle
        clock); -1 for an event channel.
    values : numpy.ndarray, shape (n,)
        Readings in the channel's unit (event channel: event timestamps, s).
    valid : numpy.ndarray of bool, shape (n,), or None
        False where a sample was lost (dropout; an event lost while the switch was stuck);
        None when every sample is valid.
    """

    channel_id: str
    rate_hz: float | None
    k0: int
    values: np.ndarray
    valid: np.ndarray | None = None

    @property
    def t_s(self) -> np.ndarray:
        """Sample times on the vehicle clock, s, shape (n,)."""
        if self.rate_hz is None:
            return self.values
        return (self.k0 + np.arange(self.values.shape[0])) / self.rate_hz

    @property
    def n_valid(self) -> int:
        """Number of valid samples."""
        return self.values.shape[0] if self.valid is None else int(np.count_nonzero(self.valid))


@dataclass(frozen=True, slots=True, eq=False)
class Truth:
    """Ground truth of a run on a uniform grid (plus the band amplitudes on their window grid).

    Attributes
    ----------
    t_s : numpy.ndarray, shape (n,)
        Uniform truth grid on the vehicle clock, s.
    series : dict of str to numpy.ndarray, each shape (n,)
        Named series, SI, the unit in the name's suffix:

        * ``gamma_rad``, ``gamma_rate_rad_s``: articulation angle and rate (spec 2.1, P6);
        * ``speed_mps``: forward speed u;
        * ``x.<member>.<axis>_m``: relative displacement side B - side A (joint mechanics);
        * ``fault<i>.<kind>.<target>``: severity of fault i (:meth:`Fault.severity_at`, the
          kind's SI unit);
        * ``valve.<left|right>.setpoint_cmd_pa``: commanded set point (level of section 2.4);
          ``.setpoint_eff_pa`` the set point in effect (drift, lag), ``.orifice_area_m2`` the
          valve opening (P27), ``.dp_pa`` the true chamber pressure difference (P26);
        * ``damping_level`` (0 = D0 ... 3 = Dmax), ``emergency`` (cause bits), ``turning``.
    band_t_s : numpy.ndarray, shape (m,)
        Centres of the band-amplitude windows, s.
    band : dict of str to numpy.ndarray, each shape (m,)
        ``xband.<member>.<axis>_m``: :func:`band_amplitude_m` of the true displacement.
    """

    t_s: np.ndarray
    series: dict[str, np.ndarray]
    band_t_s: np.ndarray
    band: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.series:
            return self.series[name]
        if name in self.band:
            return self.band[name]
        raise ParameterError(
            f"unknown truth series {name!r}; known: {', '.join([*self.series, *self.band])}"
        )

    def displacement_m(self, member: str, axis: str) -> np.ndarray:
        """True relative displacement of ``member`` along ``axis``, m, shape (n,)."""
        return self[f"x.{member}.{axis}_m"]

    def band_amplitude_m(self, member: str, axis: str) -> np.ndarray:
        """Band amplitude of the true displacement, m, shape (m,) on :attr:`band_t_s`."""
        return self[f"xband.{member}.{axis}_m"]


@dataclass(frozen=True, slots=True, eq=False)
class StreamSet:
    """Every channel's stream of one run and the ground truth beside them.

    Attributes
    ----------
    channels : dict of str to ChannelStream
        Channel id -> stream, in layout order.
    truth : Truth
    faults : tuple of Fault
        The faults of the run (mechanical, valve and sensor).
    t_end_s : float
        End of the record, s: regular channels hold their grid samples in [0, t_end_s).
    layout : Layout
    meta : dict
        JSON-ready description (road class, seeds, rates, run meta of the simulation).
    """

    channels: dict[str, ChannelStream]
    truth: Truth
    faults: tuple[Fault, ...]
    t_end_s: float
    layout: Layout
    meta: dict = field(default_factory=dict)

    def __getitem__(self, channel_id: str) -> ChannelStream:
        try:
            return self.channels[channel_id]
        except KeyError:
            raise ParameterError(f"no stream for channel {channel_id!r}") from None

    @property
    def n_samples(self) -> int:
        """Total number of samples (events included) over all channels."""
        return sum(s.values.shape[0] for s in self.channels.values())

    def cut_batches(self, vehicle_id: str, batch_s: float, seq0: int = 0) -> list[Batch]:
        """The streams as the service receives them: consecutive validated ingest batches.

        Batch j covers ``[j·batch_s, (j+1)·batch_s)`` (the last one ends at :attr:`t_end_s`)
        and carries every channel's grid samples inside it (:func:`articulation.batches.
        grid_range`), with its ``valid`` mask where samples were lost; lost events are not
        sent. Sequence numbers run from ``seq0``. Blocks are views into the streams (no copy).

        Parameters
        ----------
        vehicle_id : str
            Vehicle id of the batches (``batches.VEHICLE_ID_PATTERN``).
        batch_s : float
            Batch length, s, in (0, ``batches.MAX_BATCH_DURATION_S``].
        seq0 : int
            Sequence number of the first batch, in ``[0, batches.MAX_SEQ]``.

        Returns
        -------
        list of Batch
            Each passed through :func:`articulation.batches.validate`.
        """
        if not (math.isfinite(batch_s) and 0 < batch_s <= MAX_BATCH_DURATION_S):
            raise ParameterError(
                f"batch_s must lie in (0, {MAX_BATCH_DURATION_S}] s, was {batch_s}"
            )
        if not is_seq(seq0):
            raise ParameterError(f"seq0 must be an integer in [0, {MAX_SEQ}], was {seq0!r}")
        # the batch grid j * batch_s, with the channel grids' tolerance (a fraction of a step)
        n_batches = max(1, math.ceil(self.t_end_s / batch_s - GRID_TOLERANCE))
        edges = [j * batch_s for j in range(n_batches)] + [self.t_end_s]
        events = {}
        for cid, s in self.channels.items():
            if s.rate_hz is None:
                keep = s.values if s.valid is None else s.values[s.valid]
                events[cid] = (keep, np.searchsorted(keep, edges, side="left"))
        out = []
        for j in range(n_batches):
            t0, t1 = edges[j], edges[j + 1]
            blocks = {}
            for cid, s in self.channels.items():
                if s.rate_hz is None:
                    keep, idx = events[cid]
                    blocks[cid] = Block(keep[idx[j] : idx[j + 1]])
                    continue
                k0, k1 = grid_range(t0, t1, s.rate_hz)
                i0, i1 = k0 - s.k0, k1 - s.k0
                valid = None
                if s.valid is not None:
                    piece = s.valid[i0:i1]
                    valid = None if piece.all() else piece
                blocks[cid] = Block(s.values[i0:i1], valid, k0)
            out.append(
                validate(
                    Batch(vehicle_id, int(seq0) + j, float(t0), float(t1), blocks), self.layout
                )
            )
        return out


# ------------------------------------------------------------------------------------------
# Band amplitude
# ------------------------------------------------------------------------------------------


def band_amplitude_m(
    x_m: np.ndarray, fs_hz: float, frequency_hz: float, window_s: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """Band amplitude of a displacement around a member's nominal frequency (paper eq 29 band).

    The record is cut into consecutive windows of ``window_s``; each is Hann-weighted and
    transformed, and the power in the one-octave band ``[f/√2, f·√2]`` gives the band RMS
    (Parseval, normalised by the window's power). The amplitude is ``√2 × RMS``: for a sinusoid
    inside the band it is the sinusoid's amplitude (to the window's leakage at the band edges).
    This is the quantity the monitor estimates from an accelerometer pair with x = a/ω².

    Parameters
    ----------
    x_m : numpy.ndarray, shape (n_samples,) or (n_samples, k)
        Displacement, m, time-major, uniformly sampled.
    fs_hz : float
        Sample rate, Hz.
    frequency_hz : float
        Nominal frequency of the member axis, Hz (band centre).
    window_s : float
        Window length, s; ``window_s·fs_hz`` must be a whole number >= 8.

    Returns
    -------
    (t_s, amplitude_m)
        Window centres, s, shape (m,), relative to sample 0; amplitudes, m, shape (m,) or
        (m, k). Samples after the last whole window are not used.
    """
    x = np.asarray(x_m, dtype=float)
    if x.ndim not in (1, 2):
        raise DimensionError(f"x_m must be (n_samples,) or (n_samples, k), was {x.shape}")
    if not (
        math.isfinite(fs_hz)
        and fs_hz > 0
        and math.isfinite(frequency_hz)
        and 0 < frequency_hz * BAND_EDGE_RATIO < fs_hz / 2
    ):
        raise ParameterError(
            f"need fs_hz > 0 and the band [f/√2, f√2] below Nyquist, were "
            f"fs_hz={fs_hz}, frequency_hz={frequency_hz}"
        )
    n_win_f = window_s * fs_hz
    n_win = int(round(n_win_f))
    if abs(n_win_f - n_win) > 1e-6 or n_win < 8:
        raise ParameterError(f"window_s·fs_hz must be a whole number >= 8, was {n_win_f}")
    m = x.shape[0] // n_win
    k = 1 if x.ndim == 1 else x.shape[1]
    basis, norm = _band_basis(n_win, fs_hz, frequency_hz)
    rows = np.ascontiguousarray(basis.T)  # one contiguous row per basis vector
    amp = np.empty((m, k))
    power = np.empty(m)
    for j in range(k):
        col = x[: m * n_win] if x.ndim == 1 else x[: m * n_win, j]
        # the DFT bins of the band only (about a dozen of the window's hundreds), compiled and
        # single-threaded (no BLAS thread pool in campaign worker processes)
        _band_power(np.ascontiguousarray(col), rows, m, n_win, power)
        amp[:, j] = np.sqrt(power * norm)
    t = (np.arange(m) + 0.5) * window_s
    return t, amp[:, 0] if x.ndim == 1 else amp


@njit(cache=True, fastmath={"reassoc", "contract"})
def _band_power(x, rows, m, n_win, out):
    # Σ over the band's cosine and sine rows of (window · row)², per window. The dot products
    # may be reassociated (vectorised): the result moves in the last bits only.
    for i in range(m):
        off = i * n_win
        total = 0.0
        for c in range(rows.shape[0]):
            row = rows[c]
            acc = 0.0
            for j in range(n_win):
                acc += x[off + j] * row[j]
            total += acc * acc
        out[i] = total


def _band_basis(n_win: int, fs_hz: float, frequency_hz: float) -> tuple[np.ndarray, float]:
    """Hann-weighted cosine and sine rows of the band's DFT bins, (n_win, 2·n_bins), and the
    factor turning the summed squared projections into amplitude², 4/(n·Σw²)."""
    n = np.arange(n_win)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * n / n_win)  # periodic Hann
    bins = np.arange(n_win // 2 + 1)
    f = bins * fs_hz / n_win
    band = bins[(f >= frequency_hz / BAND_EDGE_RATIO) & (f <= frequency_hz * BAND_EDGE_RATIO)]
    phase = 2 * np.pi * np.outer(n, band) / n_win
    basis = np.hstack((w[:, None] * np.cos(phase), w[:, None] * np.sin(phase)))
    # |X_k|² = (Σ w x cos)² + (Σ w x sin)²; for A·cos the band holds n·Σw²·A²/4 (Parseval)
    return basis, 4.0 / (n_win * float(np.sum(w * w)))


# ------------------------------------------------------------------------------------------
# Generation
# ------------------------------------------------------------------------------------------

_STATE = {n: i for i, n in enumerate(STATE_NAMES)}
_OUTPUT = {n: i for i, n in enumerate(OUTPUT_NAMES)}
# series of the run the generation reads, gathered once into contiguous columns
_STATE_COLS = ("gamma", "u", "omega1", "omega2", "p_L1", "p_L2", "p_P1", "p_P2")
_OUTPUT_COLS = (
    "gamma_rate",
    "pin_force_x",
    "pin_force_y",
    "force_L",
    "force_P",
    "omega1_dot",
    "omega2_dot",
    "a1x",
    "a1y",
    "a2x",
    "a2y",
    "steering_wheel_angle",
    "damping_level",
    "emergency",
    "turning",
    "p_set_L",
    "p_set_P",
    "orifice_area_L",
    "orifice_area_P",
    "dp_L",
    "dp_P",
)


class _Run:
    """Contiguous columns of a simulation result on its uniform grid (the last off-grid row of
    ``Simulator.result()`` dropped)."""

    def __init__(self, result: SimulationResult) -> None:
        t = np.asarray(result.t_s, dtype=float)
        if t.ndim != 1 or t.shape[0] < 16:
            raise DimensionError(f"the simulation result needs >= 16 samples, has {t.shape}")
        dt = result.dt_s
        n = t.shape[0]
        if abs(t[0]) > 1e-9:
            raise DataError(f"the simulation result must start at t = 0 s, starts at {t[0]} s")
        if abs(t[-1] - (n - 1) * dt) > 1e-6 * dt:  # an off-grid final state
            n -= 1
        if np.max(np.abs(t[:n] - np.arange(n) * dt)) > 1e-6 * dt:
            raise DataError("the simulation result is not on a uniform grid")
        self.n = n
        self.fs_hz = 1.0 / dt
        self.t_s = np.arange(n) * dt
        s, s_finite = _gather_columns(result.states, [_STATE[c] for c in _STATE_COLS], n)
        o, o_finite = _gather_columns(result.outputs, [_OUTPUT[c] for c in _OUTPUT_COLS], n)
        if not (s_finite and o_finite):
            raise DataError("the simulation result contains non-finite values")
        self.col = dict(zip(_STATE_COLS, s, strict=True)) | dict(zip(_OUTPUT_COLS, o, strict=True))
        self.cos_g = np.cos(self.col["gamma"])
        self.sin_g = np.sin(self.col["gamma"])
        self.result = result
        self._times: dict[float, np.ndarray] = {}
        # the valve command of the damping level in effect (section 2.4), same for both valves
        level = np.clip(np.rint(self.col["damping_level"]), 0, len(LEVEL_SET_POINT_PA) - 1)
        self.setpoint_command_pa = np.asarray(LEVEL_SET_POINT_PA, dtype=float)[
            level.astype(np.intp)
        ]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.col[name]

    def yaw_rate_squared(self, body: str) -> np.ndarray:
        """ω² of a unit (``"front"``: ω1, ``"rear"``: ω2), rad²/s², shape (n,); cached."""
        key = "w2_" + ("1" if body == "front" else "2")
        if key not in self.col:
            w = self.col["omega1" if body == "front" else "omega2"]
            self.col[key] = w * w
        return self.col[key]

    def rigid_body_terms(self, body: str, x_m: float, y_m: float, axes: list[int]):
        """Series and weights of the rigid-body acceleration of a body point ([E14.1]).

        ``a_x = a_cx − ω²·x − ω̇·y`` (axis 0), ``a_y = a_cy − ω²·y + ω̇·x`` (axis 1) in the
        unit's body frame, with the unit's centre-of-gravity acceleration, yaw rate and yaw
        acceleration, for each of ``axes``. Returns ``(series, weights)`` as
        :func:`sensors.measure_accelerometer_from_series` takes them (weights (len(axes),
        4) over [a_cx, a_cy, ω², ω̇]); a lever of zero gives a zero weight (skipped).
        """
        u = "1" if body == "front" else "2"
        series = [
            self.col[f"a{u}x"],
            self.col[f"a{u}y"],
            self.yaw_rate_squared(body),
            self.col[f"omega{u}_dot"],
        ]
        weights = np.zeros((len(axes), 4))
        for r, a in enumerate(axes):
            weights[r, a] = 1.0
            along, across = (x_m, y_m) if a == 0 else (y_m, x_m)
            weights[r, 2] = -along
            weights[r, 3] = -across if a == 0 else across
        return series, weights

    def channel_times(self, rate_hz: float) -> np.ndarray:
        """Grid times k / rate_hz in [0, t_end) of a channel, s (cached per rate, read-only)."""
        if rate_hz not in self._times:
            t = sn.channel_times(0.0, float(self.t_s[-1]), rate_hz)
            t.flags.writeable = False
            self._times[rate_hz] = t
        return self._times[rate_hz]


def _gather_columns(matrix: np.ndarray, columns: list[int], n: int) -> tuple[np.ndarray, bool]:
    """``matrix[:n, columns].T`` as a C-contiguous (len(columns), n) array, and whether every
    gathered value is finite.

    A result row holds every series, so reading one strided column walks the whole result;
    the compiled gather reads each row once and writes all wanted columns from it."""
    out = np.empty((len(columns), n))
    m = np.asarray(matrix, dtype=np.float64)
    if m.strides[1] != m.itemsize:
        m = np.ascontiguousarray(m)
    finite = _gather_rows(m, np.asarray(columns, dtype=np.intp), n, out)
    return out, finite


@njit(cache=True)
def _gather_rows(matrix, columns, n, out):
    # a sum is non-finite iff a term is: the check rides along with the copy
    total = 0.0
    k = columns.shape[0]
    for i in range(n):
        for j in range(k):
            v = matrix[i, columns[j]]
            out[j, i] = v
            total += v
    return math.isfinite(total)


def _geometry_from_meta(result: SimulationResult) -> JointGeometry:
    model = result.meta.get("model", {}) if isinstance(result.meta, dict) else {}
    v = model.get("vehicle")
    if not v:
        return JointGeometry()
    if "mounts" in model:
        mounts = DamperMounts(**model["mounts"])
    elif "S1" in v:  # a result saved before the mounts had their own entry
        mounts = DamperMounts(
            front_mount_spacing_m=v["S1"],
            rear_mount_spacing_m=v["S2"],
            rear_mount_offset_m=v["S2D"],
        )
    else:
        mounts = DAMPER_MOUNTS
    return JointGeometry(c1_m=v["c1"], c2_m=v["c2"], mounts=mounts)


#: Keys of the layout geometry in a stream set's meta written before the mounts were named
#: after the plant's facts (``articulation.plant.DamperMounts``).
_OLD_MOUNT_KEYS = {
    "s1_m": "front_mount_spacing_m",
    "s2_m": "rear_mount_spacing_m",
    "s2d_m": "rear_mount_offset_m",
}


def _geometry_meta(geometry: JointGeometry) -> dict:
    """The layout geometry as a flat JSON object (meta of a stream set)."""
    m = geometry.mounts
    return {
        "c1_m": geometry.c1_m,
        "c2_m": geometry.c2_m,
        "front_mount_spacing_m": m.front_mount_spacing_m,
        "rear_mount_spacing_m": m.rear_mount_spacing_m,
        "rear_mount_offset_m": m.rear_mount_offset_m,
    }


def _geometry_from_dict(d: Mapping) -> JointGeometry:
    """Inverse of :func:`_geometry_meta`; also reads the older keys s1_m, s2_m, s2d_m."""
    flat = {_OLD_MOUNT_KEYS.get(k, k): v for k, v in d.items()}
    return JointGeometry(c1_m=flat.pop("c1_m"), c2_m=flat.pop("c2_m"), mounts=DamperMounts(**flat))


def _member_severities(
    faults: Iterable[Fault], t_s: np.ndarray, params: Mapping[str, MemberParameters]
) -> dict[str, np.ndarray]:
    """Summed severity per member from its mechanical faults, on the run's grid.

    Members whose faults are zero everywhere are left out, so that a zero-severity fault leaves
    the mechanics bit-identical to no fault."""
    out: dict[str, np.ndarray] = {}
    for f in faults:
        kind = f.kind.value
        if kind not in _MECHANICAL_KINDS:
            continue
        sev = f.severity_at(t_s)
        if not np.any(sev != 0.0):
            continue
        member = cast(str, f.target)  # Fault has filled it in
        out[member] = out[member] + sev if member in out else sev
    for member, sev in out.items():
        p = params[member]
        if p.wear_mode == "stiffness_loss":
            np.clip(sev, 0.0, 1.0, out=sev)
        elif p.wear_mode == "lost_thickness":  # summed faults cannot wear through the block
            limit = default_bumper_geometry(member).block_thickness_m
            np.clip(sev, 0.0, limit * (1.0 - 1e-6), out=sev)
    return out


def generate_streams(
    result: SimulationResult,
    rng: np.random.Generator,
    *,
    faults: Iterable[Fault] = (),
    layout: Layout | None = None,
    options: StreamOptions | None = None,
    timings: dict | None = None,
    threads: int = 1,
) -> StreamSet:
    """Streams and ground truth of one vehicle run (module docstring: what each sensor reads).

    Parameters
    ----------
    result : SimulationResult
        The vehicle run, uniform output grid from t = 0 (the simulator's ``result()``; its last
        off-grid row, if any, is dropped). Valve faults must already have acted in it (pass them
        to the :class:`Simulator`, or use :func:`simulate_streams`).
    rng : numpy.random.Generator
        The run's randomness (road, noise); the same state gives the same streams.
    faults : iterable of Fault
        Mechanical faults act on the joint mechanics, sensor faults on the readings; valve
        faults only appear in the truth (their effect is in ``result``).
    layout : Layout, optional
        Channel catalogue; default ``default_layout`` of the run's geometry (Table 1 load case).
    options : StreamOptions, optional
        Road class, seeds and the rest; default ``StreamOptions()`` (road class C).
    timings : dict, optional
        If given, filled with the CPU time of each stage, s (``time.process_time``: on a shared
        machine it is steadier than wall time; for the benchmark). It is the whole process's
        time, so with ``threads`` > 1 it is still the work done, not the time waited.
    threads : int
        Threads for the accelerometer packages, >= 1 (their compiled passes release the GIL).
        The streams do not depend on it, bit for bit; it changes only the wall time. Keep 1
        where the cores are already busy (a campaign's worker processes).

    Returns
    -------
    StreamSet
    """
    if isinstance(threads, bool) or not isinstance(threads, int | np.integer) or threads < 1:
        raise ParameterError(f"threads must be an int >= 1, was {threads!r}")
    options = StreamOptions() if options is None else options
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, was {type(rng).__name__}")
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, Fault):
            raise ParameterError(f"faults must be Fault objects, got {f!r}")
    clock = _Clock(timings)
    run = _Run(result)
    clock.lap("gather_run")
    layout = default_layout(_geometry_from_meta(result)) if layout is None else layout
    params = (
        member_parameters_from_layout(layout)
        if options.joint_parameters is None
        else dict(options.joint_parameters)
    )
    missing = set(MEMBER_IDS) - set(params)
    if missing:
        raise ParameterError(f"joint_parameters lack members {sorted(missing)}")
    sensor_ids = sorted({ch.sensor for ch in layout.channels if ch.sensor is not None})
    channel_ids = [ch.id for ch in layout.channels]
    # one child generator for the road and one per channel, in a fixed order
    children = rng.spawn(1 + len(channel_ids))
    road_rng = children[0]
    channel_rng = dict(zip(channel_ids, children[1:], strict=True))
    clock.lap("prepare")

    severity = _member_severities(faults, run.t_s, params)
    loads = member_loads_from_result(
        run,
        severity=severity,
        parameters=params,
        mounts=layout.geometry.mounts,
        cos_gamma=run.cos_g,
        sin_gamma=run.sin_g,
    )
    clock.lap("member_loads")
    if options.road_class is None:
        base = None  # a smooth road: no base vibration at all
    else:
        base = road_base_accelerations(
            run.t_s,
            np.maximum(run["u"], 0.0),
            options.road_class,
            road_rng,
            members=MEMBER_IDS,
            params=options.road_params,
        )
    clock.lap("road")
    response = simulate_joint(
        loads, run.fs_hz, parameters=params, severity=severity, base_acceleration=base
    )
    del loads
    clock.lap("joint_mechanics")

    vehicle = sn.draw_vehicle_sensors(layout, int(options.vehicle_seed), options.sensor_params)
    t_end = float(run.t_s[-1])
    overrides = dict(options.sensor_params or {})

    def model(key):
        return overrides[key] if key in overrides else sn.default_sensor_params(key)

    temp_params = model("package_temperature")
    t_temp = sn.channel_times(0.0, t_end, 1.0)
    true_temp = {
        pkg: sn.package_temperature_degc(t_temp, temp_params, inst)
        for pkg, inst in vehicle.package_temperature.items()
    }
    clock.lap("sensor_constants")

    readings: dict[str, np.ndarray] = {}
    _accelerometers(
        run,
        layout,
        response,
        base,
        vehicle,
        model,
        true_temp,
        t_temp,
        t_end,
        channel_rng,
        options.self_test,
        readings,
        clock,
        threads,
    )
    del base
    _imus(run, layout, vehicle, model, true_temp, t_temp, t_end, channel_rng, readings)
    clock.lap("imus")
    events = _other_channels(
        run, layout, vehicle, model, true_temp, t_temp, t_end, channel_rng, readings
    )
    clock.lap("other_sensors")

    streams: dict[str, ChannelStream] = {}
    fault_rng = {cid: channel_rng[cid].spawn(1)[0] for cid in channel_ids}
    sensor_faults = [f for f in faults if f.kind.is_sensor]
    for ch in layout.channels:
        values = events[ch.id] if ch.is_event else readings.pop(ch.id)
        t = values if ch.is_event else None
        valid = None
        mine = [f for f in sensor_faults if f.target in (ch.id, ch.sensor)]
        if mine:
            if t is None:
                t = run.channel_times(cast(float, ch.rate_hz))  # a sampled channel
            values, mask = apply_sensor_faults(
                values, t, ch, mine, fault_rng[ch.id], self_test=options.self_test
            )
            valid = None if mask.all() else mask
        streams[ch.id] = ChannelStream(ch.id, ch.rate_hz, -1 if ch.is_event else 0, values, valid)
    clock.lap("sensor_faults")

    truth = _truth(run, response, faults, params, options)
    clock.lap("truth")
    meta = {
        "format_version": FORMAT_VERSION,
        "road_class": options.road_class,
        "vehicle_seed": int(options.vehicle_seed),
        "truth_decimation": int(options.truth_decimation),
        "band_window_s": options.band_window_s,
        "simulation_fs_hz": run.fs_hz,
        "geometry": _geometry_meta(layout.geometry),
        "faults": [format_fault(f) for f in faults],
        "sensor_ids": sensor_ids,
        "run": result.meta,
    }
    return StreamSet(streams, truth, faults, t_end, layout, meta)


class _Clock:
    """Stage timer (CPU time of this process) writing into an optional dict."""

    def __init__(self, sink: dict | None) -> None:
        self.sink = sink
        self.t = time.process_time()

    def lap(self, stage: str) -> None:
        if self.sink is None:
            return
        now = time.process_time()
        self.sink[stage] = self.sink.get(stage, 0.0) + now - self.t
        self.t = now


def _temperature(pkg: str, true_temp, t_temp) -> sn.TemperatureTrace | None:
    return sn.TemperatureTrace(t_temp, true_temp[pkg]) if pkg in true_temp else None


def _sample(
    run: _Run, truth: np.ndarray, t: np.ndarray, latency_s: float = 0.0, skew_s: float = 0.0
) -> np.ndarray:
    if latency_s == 0.0 and skew_s == 0.0 and t is run.channel_times(run.fs_hz):
        # the channel's stamps are the run's own grid: its samples are the truth itself
        return truth[: t.shape[0]]
    return sn.sample_at_channel_times(truth, 0.0, run.fs_hz, t, latency_s=latency_s, skew_s=skew_s)


def _accelerometers(
    run,
    layout,
    response,
    base,
    vehicle,
    model,
    true_temp,
    t_temp,
    t_end,
    channel_rng,
    self_test,
    readings,
    clock,
    threads: int,
) -> None:
    """Every MEMS accelerometer package on a member: its truth terms, then sampling and the
    error model in one compiled pass (:func:`sensors.measure_accelerometer_from_series`).

    The packages are independent (each has its own generator and output), so with
    ``threads`` > 1 their compiled passes run side by side; the readings are the same."""
    jobs = []  # (channels, values to produce, positional and keyword arguments) per package
    for member in layout.components:
        if member.id not in response:
            continue
        rel = response[member.id].acceleration_mps2
        member_base = None if base is None else base[member.id]
        for side in member.sides:
            chans = [
                c
                for c in layout.channels
                if c.member == member.id and c.side == side and c.kind == "acceleration"
            ]
            pkg = chans[0].sensor
            comp = layout.component(pkg)
            axes = [member.axes.index(c.axis) for c in chans]
            series, weights, products = _package_terms(
                run, comp, member_base, None if side == member.sides[0] else rel, axes
            )
            t = run.channel_times(chans[0].rate_hz)
            args = (
                series,
                weights,
                0.0,
                run.fs_hz,
                t,
                model(chans[0].noise_model),
                vehicle.by_sensor[pkg],
                channel_rng[chans[0].id],
            )
            kwargs = {
                "temperature_degc": _temperature(pkg, true_temp, t_temp),
                "self_test": self_test,
                "fs_hz": chans[0].rate_hz,
                "products": products,
            }
            jobs.append((chans, t.shape[0] * len(chans), args, kwargs))
    clock.lap("accelerometer_truth")

    def measure(i):
        _, _, args, kwargs = jobs[i]
        return sn.measure_accelerometer_from_series(*args, **kwargs)

    if threads > 1:
        # the largest packages first, so that the threads end together
        order = sorted(range(len(jobs)), key=lambda i: -jobs[i][1])
        with ThreadPoolExecutor(max_workers=threads) as pool:
            done = dict(zip(order, pool.map(measure, order), strict=True))
    else:
        done = {i: measure(i) for i in range(len(jobs))}
    for i, (chans, _, _, _) in enumerate(jobs):
        for j, c in enumerate(chans):
            readings[c.id] = done[i][:, j]  # a column view: no copy
    clock.lap("accelerometer_model")


def _package_terms(
    run: _Run, comp, base_f2: np.ndarray | None, rel_f2: np.ndarray | None, axes: list[int]
):
    """True specific force of a package along its sensing axes, as weighted truth series.

    The rigid-body acceleration of the package's point in its body frame ([E14.1]), plus the
    member's road base acceleration, plus (side B: ``rel_f2`` given) the member's ẍ. The
    member terms are along the member axes of F2; a front-body package reads the base rotated
    by R(γ)ᵀ (spec 2.1): F2 (e_x, e_y) reads (c·e_x + s·e_y, c·e_y − s·e_x) in F1. The terms
    are in the order the sum is formed: rigid body, base (rear body), ẍ, then the rotated
    base's products (front body). Returns ``(series, weights, products)`` for
    :func:`sensors.measure_accelerometer_from_series` (at most 8 series).
    """
    x_m, y_m = cast(tuple[float, float], comp.point_m)  # a member: a spatial component
    series, w = run.rigid_body_terms(comp.body, x_m, y_m, axes)
    blocks = [w]
    products: list[tuple[int, int]] = []
    product_weights: list[list[float]] = []
    k = len(axes)
    if base_f2 is not None:
        if comp.body == "rear":
            used = sorted(set(axes))
            series += [base_f2[:, a] for a in used]
            blocks.append(np.array([[1.0 if a == b else 0.0 for b in used] for a in axes]))
        else:
            # per sensing axis: x reads c·e_x (+ s·e_y), y reads −s·e_x (+ c·e_y); the
            # products are formed inside the sensor kernel (cos γ or sin γ first)
            trig = {"cos": len(series), "sin": len(series) + 1}
            series += [run.cos_g, run.sin_g]
            comps = {"ex": len(series)}
            series.append(base_f2[:, 0])
            if base_f2.shape[1] == 2:
                comps["ey"] = len(series)
                series.append(base_f2[:, 1])
            blocks.append(np.zeros((k, 2 + len(comps))))  # factors only, no terms of their own
            for r, a in enumerate(axes):
                pairs = [("cos" if a == 0 else "sin", "ex", 1.0 if a == 0 else -1.0)]
                if "ey" in comps:
                    pairs.append(("sin" if a == 0 else "cos", "ey", 1.0))
                for fn, e, sign in pairs:
                    products.append((trig[fn], comps[e]))
                    product_weights.append([sign if q == r else 0.0 for q in range(k)])
    if rel_f2 is not None:
        used = sorted(set(axes))
        series += [rel_f2[:, a] for a in used]
        blocks.append(np.array([[1.0 if a == b else 0.0 for b in used] for a in axes]))
    weights = np.hstack(blocks)
    if products:
        weights = np.hstack((weights, np.array(product_weights).T))
    return series, weights, products


def _imus(run, layout, vehicle, model, true_temp, t_temp, t_end, channel_rng, readings) -> None:
    """Yaw-rate gyro and horizontal accelerometer of each unit's IMU."""
    gyro_p, acc_p = model("imu_gyro"), model("imu_accel")
    for body, omega in (("front", "omega1"), ("rear", "omega2")):
        pkg = f"imu_{body}"
        if not layout.has_component(pkg):
            continue
        comp = layout.component(pkg)
        inst = vehicle.by_sensor[pkg]
        temp = _temperature(pkg, true_temp, t_temp)
        gyro = layout.channel(imu_channel_id(body, "gyro_z"))
        t = run.channel_times(gyro.rate_hz)
        w = _sample(run, run[omega], t, gyro_p.latency_s, inst.gyro.skew_s)
        readings[gyro.id] = sn.measure_gyro(
            w, t, gyro_p, inst.gyro, channel_rng[gyro.id], temperature_degc=temp, fs_hz=gyro.rate_hz
        )
        cx = layout.channel(imu_channel_id(body, "acc_x"))
        cy = layout.channel(imu_channel_id(body, "acc_y"))
        t = run.channel_times(cx.rate_hz)
        series, weights = run.rigid_body_terms(body, *comp.point_m, [0, 1])
        y = sn.measure_accelerometer_from_series(
            series,
            weights,
            0.0,
            run.fs_hz,
            t,
            acc_p,
            inst.accel,
            channel_rng[cx.id],
            temperature_degc=temp,
            fs_hz=cx.rate_hz,
        )
        readings[cx.id] = y[:, 0]
        readings[cy.id] = y[:, 1]


_PRESSURE_STATE = {"left": ("p_L1", "p_L2"), "right": ("p_P1", "p_P2")}


def _other_channels(
    run, layout, vehicle, model, true_temp, t_temp, t_end, channel_rng, readings
) -> dict[str, np.ndarray]:
    """Angle, alignment events, pressures, steering, speed, temperatures, set points.

    Returns the event timestamps (s) of each event channel: the alignment switch's entry events
    (``angle.alignment``) and its level reports (``angle.alignment_on``), from one pass of the
    switch over the truth."""
    events: dict[str, np.ndarray] = {}
    command = run.setpoint_command_pa
    for ch in layout.channels:
        if ch.kind in ("acceleration", "angular_rate"):
            continue
        rng = channel_rng[ch.id]
        p = model(ch.noise_model)
        inst: Any = vehicle.by_sensor.get(ch.sensor) if ch.sensor is not None else None
        if ch.is_event:
            if ch.id not in events:
                edges, on = sn.measure_alignment_with_level(run["gamma"], run.t_s, p, inst)
                events[ANGLE_ALIGNMENT_ID] = edges[edges < t_end]
                events[ANGLE_ALIGNMENT_ON_ID] = on[on < t_end]
            continue
        t = run.channel_times(ch.rate_hz)
        if ch.kind == "angle" and ch.id == ANGLE_PRIMARY_ID:
            g = _sample(run, run["gamma"], t, p.latency_s)
            readings[ch.id] = sn.measure_angle(g, t, p, inst, rng)
        elif ch.kind == "pressure":
            side, k = ch.id.split(".")[1], int(ch.id[-1])
            state = _PRESSURE_STATE[side][k - 1]
            readings[ch.id] = sn.measure_pressure(
                _sample(run, run[state], t), t, p, inst, rng, fs_hz=ch.rate_hz
            )
        elif ch.kind == "angle":  # steering-wheel angle
            d = _sample(run, run["steering_wheel_angle"], t, p.latency_s)
            readings[ch.id] = sn.measure_steering_angle(d, t, p, inst, rng)
        elif ch.kind == "speed":
            readings[ch.id] = sn.measure_speed(
                _sample(run, run["u"], t, p.latency_s), t, p, inst, rng
            )
        elif ch.kind == "temperature":
            temp = np.interp(t, t_temp, true_temp[ch.sensor])
            readings[ch.id] = sn.measure_temperature(temp, t, p, rng)
        elif ch.kind == "setpoint":
            # the command is held between controller updates: zero-order hold, no interpolation
            idx = np.minimum(np.floor(t * run.fs_hz + 1e-6).astype(np.intp), run.n - 1)
            readings[ch.id] = sn.measure_setpoint(command[idx], t, p)
        else:
            raise ParameterError(f"no stream model for channel {ch.id!r} of kind {ch.kind!r}")
    return events


def _truth(run: _Run, response, faults, params, options: StreamOptions) -> Truth:
    step = int(options.truth_decimation)

    def take(a: np.ndarray) -> np.ndarray:
        # full rate: the run's own contiguous columns (no copy); decimated: every step-th
        return a if step == 1 else a[::step].copy()

    t = take(run.t_s)
    series: dict[str, np.ndarray] = {
        "gamma_rad": take(run["gamma"]),
        "gamma_rate_rad_s": take(run["gamma_rate"]),
        "speed_mps": take(run["u"]),
    }
    band: dict[str, np.ndarray] = {}
    band_t = np.empty(0)
    for member in MEMBER_IDS:
        r = response[member]
        for j, axis in enumerate(r.axes):
            series[f"x.{member}.{axis}_m"] = np.ascontiguousarray(r.displacement_m[::step, j])
        band_t, amp = _member_band(r, params[member], run.fs_hz, options.band_window_s)
        for j, axis in enumerate(r.axes):
            band[f"xband.{member}.{axis}_m"] = np.ascontiguousarray(amp[:, j])
    for i, f in enumerate(faults):
        series[f"fault{i}.{f.kind.value}.{f.target}"] = f.severity_at(t)
    command = take(run.setpoint_command_pa)
    for side, suffix in (("left", "L"), ("right", "P")):
        series[f"valve.{side}.setpoint_cmd_pa"] = command
        series[f"valve.{side}.setpoint_eff_pa"] = take(run[f"p_set_{suffix}"])
        series[f"valve.{side}.orifice_area_m2"] = take(run[f"orifice_area_{suffix}"])
        series[f"valve.{side}.dp_pa"] = take(run[f"dp_{suffix}"])
    for name in ("damping_level", "emergency", "turning"):
        series[name] = take(run[name])
    return Truth(t, series, band_t, band)


def _member_band(response, params: MemberParameters, fs_hz: float, window_s: float):
    """Band amplitude per axis of one member, each axis around its own nominal frequency."""
    amps = []
    t = np.empty(0)
    for j, f_hz in enumerate(params.frequency_hz):
        t, a = band_amplitude_m(response.displacement_m[:, j], fs_hz, f_hz, window_s)
        amps.append(a)
    return t, np.column_stack(amps) if amps else np.empty((0, 0))


# ------------------------------------------------------------------------------------------
# End to end
# ------------------------------------------------------------------------------------------


def simulate_streams(
    model,
    steer,
    speed,
    duration_s: float,
    rng: np.random.Generator,
    *,
    faults: Iterable[Fault] = (),
    strategy: str = "alg",
    integrator: str = "rk4",
    options: StreamOptions | None = None,
    layout: Layout | None = None,
    meta: dict | None = None,
    timings: dict | None = None,
    threads: int = 1,
    **simulator_kwargs,
) -> tuple[SimulationResult, StreamSet]:
    """Run the bus with the faults and produce its streams and truth.

    Parameters
    ----------
    model : BusModel
    steer, speed : Profile
        Road-wheel steer angle of axle 1 (rad) and speed set point (m/s), e.g. of a
        :class:`~articulation.simulator.routes.Route` or a manoeuvre.
    duration_s : float
        Run length, s (a multiple of 1 ms).
    rng : numpy.random.Generator
        The run's randomness (passed to :func:`generate_streams`).
    faults : iterable of Fault
        All faults; the valve faults act on the vehicle run.
    strategy : str
        Damping strategy (``"alg"``, ``"D0"`` ... ``"Dmax"``).
    integrator : {"rk4", "split"}
        RK4 at 0.2 ms (reference) or the split integrator at 1 ms (campaigns).
    options, layout, timings, threads
        As in :func:`generate_streams`; ``timings`` also gets ``"simulation"`` (CPU s).
    meta : dict, optional
        Extra run description stored in the result's meta.
    **simulator_kwargs
        Further :class:`~articulation.simulator.simulation.Simulator` arguments
        (``emergencies``, ``joint_moment``, ``driver_path_m``, ...).

    Returns
    -------
    (SimulationResult, StreamSet)
    """
    from articulation.simulator.simulation import REFERENCE_DT_S, Simulator

    faults = tuple(faults)
    dt = REFERENCE_DT_S if integrator == "rk4" else 1e-3
    t0 = time.process_time()
    sim = Simulator(
        model,
        steer,
        speed,
        strategy,
        faults=faults,
        dt_s=dt,
        output_dt_s=1e-3,
        integrator=integrator,
        meta=meta,
        **simulator_kwargs,
    )
    sim.run_until(duration_s)
    result = sim.result()
    if timings is not None:
        timings["simulation"] = time.process_time() - t0
    streams = generate_streams(
        result, rng, faults=faults, layout=layout, options=options, timings=timings, threads=threads
    )
    return result, streams


# ------------------------------------------------------------------------------------------
# Parquet
# ------------------------------------------------------------------------------------------


def _rate_file(rate_hz: float) -> str:
    return f"streams_{rate_hz:g}hz.parquet"


def save_parquet(streams: StreamSet, path: str | Path) -> Path:
    """Write streams and truth to a directory of Parquet files (layout: ``docs/sensor-layer.md``
    section 8).

    * ``streams_<rate>hz.parquet``: one per sample rate; column ``t_ns`` (int64, the grid time
      in integer nanoseconds on the vehicle clock), one float64 column per channel id, and a
      bool column ``<channel id>:valid`` for each channel that lost samples;
    * ``events.parquet``: columns ``channel`` (string), ``t_s`` (float64), ``valid`` (bool);
    * ``truth.parquet``: ``t_s`` and every :attr:`Truth.series`;
    * ``truth_band.parquet``: ``t_s`` (window centres) and every :attr:`Truth.band`;
    * ``meta.json``: :attr:`StreamSet.meta` plus ``t_end_s`` and the channel rates.

    Parameters
    ----------
    streams : StreamSet
    path : str or Path
        Directory; created if missing (existing files of these names are replaced).

    Returns
    -------
    Path
        The directory.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    by_rate: dict[float, list[ChannelStream]] = {}
    event_rows = []
    for s in streams.channels.values():
        if s.rate_hz is None:
            event_rows.append(s)
        else:
            by_rate.setdefault(s.rate_hz, []).append(s)
    rates: dict[str, float | None] = {}
    for rate, group in by_rate.items():
        n = group[0].values.shape[0]
        k0 = group[0].k0
        if any(s.values.shape[0] != n or s.k0 != k0 for s in group):
            raise DataError(f"streams at {rate:g} Hz do not share one grid")
        cols = {"t_ns": pa.array(_grid_ns(k0, n, rate))}
        for s in group:
            cols[s.channel_id] = pa.array(s.values)
            if s.valid is not None:
                cols[s.channel_id + ":valid"] = pa.array(s.valid)
            rates[s.channel_id] = rate
        pq.write_table(pa.table(cols), out / _rate_file(rate))
    names = [s.channel_id for s in event_rows for _ in range(s.values.shape[0])]
    ev_t = np.concatenate([s.values for s in event_rows]) if event_rows else np.empty(0)
    ev_valid = (
        np.concatenate(
            [np.ones(s.values.shape[0], bool) if s.valid is None else s.valid for s in event_rows]
        )
        if event_rows
        else np.empty(0, bool)
    )
    pq.write_table(
        pa.table(
            {
                "channel": pa.array(names, type=pa.string()),
                "t_s": pa.array(ev_t, type=pa.float64()),
                "valid": pa.array(ev_valid, type=pa.bool_()),
            }
        ),
        out / "events.parquet",
    )
    for s in event_rows:
        rates[s.channel_id] = None
    truth = streams.truth
    pq.write_table(pa.table({"t_s": truth.t_s, **truth.series}), out / "truth.parquet")
    pq.write_table(pa.table({"t_s": truth.band_t_s, **truth.band}), out / "truth_band.parquet")
    meta = dict(streams.meta) | {
        "t_end_s": streams.t_end_s,
        "channel_rates_hz": rates,
        "channel_order": list(streams.channels),
    }
    (out / "meta.json").write_text(
        json.dumps(meta, indent=1, default=_json_default, allow_nan=True)
    )
    return out


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _grid_ns(k0: int, n: int, rate_hz: float) -> np.ndarray:
    """Grid times k / rate in integer nanoseconds (exact when 1e9 / rate is an integer)."""
    k = np.arange(k0, k0 + n, dtype=np.int64)
    period_ns = _NS_PER_S / rate_hz
    if period_ns == int(period_ns):
        return k * int(period_ns)
    return np.rint(k * period_ns).astype(np.int64)


def load_parquet(path: str | Path) -> StreamSet:
    """Read a directory written by :func:`save_parquet` back into a :class:`StreamSet`.

    Raises
    ------
    DataError
        If a file is missing, the format version is unknown, or a stream is not on its grid.
    """
    import pyarrow.parquet as pq

    src = Path(path)
    try:
        meta = json.loads((src / "meta.json").read_text())
    except (OSError, ValueError) as exc:
        raise DataError(f"{src}: cannot read meta.json ({exc})") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise DataError(
            f"{src}: format version {meta.get('format_version')} is not {FORMAT_VERSION}"
        )
    layout = default_layout(_geometry_from_dict(meta["geometry"]))
    rates = meta["channel_rates_hz"]
    streams: dict[str, ChannelStream] = {}
    try:
        for rate in sorted({r for r in rates.values() if r is not None}):
            table = pq.read_table(src / _rate_file(rate))
            t_ns = table.column("t_ns").to_numpy()
            k = np.rint(t_ns * (rate / _NS_PER_S)).astype(np.int64)
            if k.size and np.any(k != np.arange(k[0], k[0] + k.size)):
                raise DataError(f"{src}: streams at {rate:g} Hz are not on their grid")
            k0 = int(k[0]) if k.size else 0
            for cid, r in rates.items():
                if r != rate:
                    continue
                values = table.column(cid).to_numpy()
                vname = cid + ":valid"
                valid = (
                    table.column(vname).to_numpy(zero_copy_only=False)
                    if vname in table.column_names
                    else None
                )
                streams[cid] = ChannelStream(cid, float(rate), k0, values, valid)
        ev = pq.read_table(src / "events.parquet")
        names = np.asarray(ev.column("channel").to_pylist(), dtype=object)
        ev_t = ev.column("t_s").to_numpy()
        ev_valid = ev.column("valid").to_numpy(zero_copy_only=False)
        for cid, r in rates.items():
            if r is None:
                mine = names == cid
                valid = ev_valid[mine]
                streams[cid] = ChannelStream(
                    cid, None, -1, ev_t[mine].copy(), None if valid.all() else valid.copy()
                )
        truth_t = pq.read_table(src / "truth.parquet")
        band_t = pq.read_table(src / "truth_band.parquet")
    except (OSError, KeyError) as exc:
        raise DataError(f"{src}: incomplete stream set ({exc})") from None
    series = {c: truth_t.column(c).to_numpy() for c in truth_t.column_names if c != "t_s"}
    band = {c: band_t.column(c).to_numpy() for c in band_t.column_names if c != "t_s"}
    truth = Truth(truth_t.column("t_s").to_numpy(), series, band_t.column("t_s").to_numpy(), band)
    faults = tuple(parse_fault(text) for text in meta.get("faults", []))
    order = meta.get("channel_order", list(streams))
    channels = {cid: streams[cid] for cid in order}
    t_end = float(meta.pop("t_end_s"))
    for key in ("channel_rates_hz", "channel_order"):
        meta.pop(key, None)
    return StreamSet(channels, truth, faults, t_end, layout, meta)
