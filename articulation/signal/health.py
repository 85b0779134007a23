"""Health assessment per failure mode: baselines, limits, event state and threshold flags.

This module covers the *state detection* and *health assessment* blocks of ISO 13374-2 / MIMOSA
OSA-CBM (``docs/research/condition-monitoring-anchors.md`` section 1.1) for the wear-prone
members named in section 4 of the paper (rolling bearing, metalastiks, bumping blocks, damper
mountings) and for the proportional valves whose failure the paper's conclusions single out.

Vocabulary
----------
indicator
    A named scalar time series with a unit, produced upstream once per evaluation window, e.g.
    ``bearing.radial_displacement_m``. Every sample comes with a validity flag: the upstream
    gating decision (speed band, enough excitation, healthy sensors). :class:`OperatingWindow`
    is a reusable gate that produces such a flag.
baseline
    The indicator's robust centre and spread, taught in over the first valid samples after
    commissioning or a part change (teach-in, anchors note design point 4).
failure mode
    One way a component degrades, watched through one indicator, with warning / action / stop
    limits relative to the baseline and/or absolute, a hard cap and a direction.
event state
    ProgPy semantics (anchors note section 3.1, design point 8): 1 means as new (the indicator
    sits at its baseline), 0 means the stop limit is reached. Here it is linear in the indicator
    between the two and clipped to [0, 1], the distance-to-limit form ProgPy's pneumatic-valve
    model uses.

Everything numeric is a pure function over time-major 1-D arrays; :class:`HealthMonitor` is the
thin stateful wrapper that owns the baseline learners, is chunk-invariant and checkpointable.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from articulation.errors import ConfigError, DataError, DimensionError, ParameterError

__all__ = [
    "LEVELS",
    "Baseline",
    "BaselineLearner",
    "BaselinePolicy",
    "Direction",
    "FailureMode",
    "FailureModeLimits",
    "FailureModeStatus",
    "HealthAssessment",
    "HealthMonitor",
    "HealthState",
    "IndicatorSpec",
    "LevelLimit",
    "OperatingWindow",
    "assess_failure_mode",
    "concatenate_assessments",
    "event_state",
    "learn_baseline",
    "operating_window_mask",
    "resolve_thresholds",
    "robust_centre_scale",
]

#: Limit levels in increasing severity; column order of every ``(n, 3)`` level array.
LEVELS: tuple[str, str, str] = ("warning", "action", "stop")

#: 1 / Phi^-1(3/4): makes the median absolute deviation a consistent estimator of a normal sigma.
_MAD_TO_SIGMA = 1.482602218505602


class Direction(enum.StrEnum):
    """Which way an indicator moves as the part wears."""

    RISING = "rising"
    FALLING = "falling"

    @property
    def sign(self) -> float:
        """+1 for a rising indicator, -1 for a falling one (multiplies values into 'rising')."""
        return 1.0 if self is Direction.RISING else -1.0


class HealthState(enum.IntEnum):
    """Zone of one failure mode at one sample, ordered by severity (ISO 10816 zone pattern)."""

    UNKNOWN = 0  # no valid sample, or baseline not yet learnt
    OK = 1
    WARNING = 2
    ACTION = 3
    STOP = 4

    @property
    def label(self) -> str:
        """Lower-case name used at the boundaries (``ok``, ``warning``, ...)."""
        return self.name.lower()


# --------------------------------------------------------------------------------------------
# Operating-window gate
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class OperatingWindow:
    """Valid-operating-window gate: a speed band and a minimum excitation level.

    Anchors note design point 4: indicators are only evaluated inside valid operating windows
    (SIPLUS per-operation-state limits, AMS machine-state inputs).

    Parameters
    ----------
    speed_min_mps : float
        Lowest admissible vehicle speed, m/s (signed: a non-negative value excludes reversing).
    speed_max_mps : float
        Highest admissible vehicle speed, m/s; must exceed ``speed_min_mps``.
    excitation_min : float
        Minimum excitation level, in the unit of the excitation signal that is gated (e.g. RMS
        articulation rate in rad/s, or RMS acceleration in m/s^2); must be >= 0.
    """

    speed_min_mps: float
    speed_max_mps: float
    excitation_min: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed_min_mps", "speed_max_mps", "excitation_min"):
            if not math.isfinite(getattr(self, name)):
                raise ParameterError(f"{name} must be finite, was {getattr(self, name)!r}")
        if not self.speed_max_mps > self.speed_min_mps:
            raise ParameterError(
                f"speed_max_mps must exceed speed_min_mps, was {self.speed_max_mps!r} "
                f"<= {self.speed_min_mps!r}"
            )
        if self.excitation_min < 0.0:
            raise ParameterError(f"excitation_min must be >= 0, was {self.excitation_min!r}")

    def mask(self, speed_mps: npt.ArrayLike, excitation: npt.ArrayLike) -> np.ndarray:
        """Validity mask of each sample; see :func:`operating_window_mask`."""
        return operating_window_mask(speed_mps, excitation, self)


def operating_window_mask(
    speed_mps: npt.ArrayLike, excitation: npt.ArrayLike, window: OperatingWindow
) -> np.ndarray:
    """Which samples lie inside the operating window.

    Parameters
    ----------
    speed_mps : array_like, shape (n,)
        Vehicle speed per evaluation window, m/s (signed, forward positive).
    excitation : array_like, shape (n,)
        Excitation level per evaluation window, in the unit of ``window.excitation_min``.
    window : OperatingWindow
        The gate.

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
        True where ``speed_min_mps <= speed <= speed_max_mps`` and
        ``excitation >= excitation_min``; NaN inputs are outside the window.
    """
    speed = _as_1d_float(speed_mps, "speed_mps")
    exc = _as_1d_float(excitation, "excitation")
    if speed.shape != exc.shape:
        raise DimensionError(
            f"speed_mps and excitation must have the same shape, were {speed.shape} and {exc.shape}"
        )
    # NaN compares False everywhere, so missing data falls outside the window by construction.
    return (
        (speed >= window.speed_min_mps)
        & (speed <= window.speed_max_mps)
        & (exc >= window.excitation_min)
    )


# --------------------------------------------------------------------------------------------
# Baselines
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class BaselinePolicy:
    """How a baseline is taught in.

    Learning ends at the first valid sample at which either ``n_samples`` valid samples have
    been collected, or ``duration_s`` has elapsed since the first valid sample and at least
    ``min_samples`` valid samples are in hand, **and** the samples span ``min_periods``
    periods of driving. The completing sample belongs to the baseline.

    Periods (docs/health-and-alarms.md 6.5): a healthy indicator's level depends on the
    conditions of the drive (road, speed, load), which hold for minutes (correlation times
    40-450 s), so samples of one drive say little about the next. Vehicle time is cut into
    ``period_s`` long periods (``floor(t / period_s)``); a period counts once it holds
    ``min_period_samples`` valid samples, and with ``min_periods`` > 1 the centre is the
    median of the counted periods' medians, each period's conditions weighing alike.

    Parameters
    ----------
    n_samples : int
        Target number of valid samples (N); >= 2.
    duration_s : float
        Teach-in duration T, s of indicator time (``math.inf`` to rely on ``n_samples`` only).
    min_samples : int
        Fewest valid samples that a duration-terminated baseline may use; 2 <= min <= N.
    scale_floor : float
        Lower bound on the learnt spread, indicator unit, >= 0; keeps sigma-relative limits
        away from the centre when the teach-in data happen to be constant.
    min_periods : int
        Periods of driving the teach-in must span, >= 1 (1: any samples, pooled centre).
    period_s : float
        Length of a period, s of vehicle time (> 0).
    min_period_samples : int
        Valid samples that make a period count, >= 1.
    """

    n_samples: int = 200
    duration_s: float = math.inf
    min_samples: int = 20
    scale_floor: float = 0.0
    min_periods: int = 1
    period_s: float = 1800.0
    min_period_samples: int = 1

    def __post_init__(self) -> None:
        if int(self.n_samples) != self.n_samples or self.n_samples < 2:
            raise ParameterError(f"n_samples must be an integer >= 2, was {self.n_samples!r}")
        if int(self.min_samples) != self.min_samples or not 2 <= self.min_samples <= self.n_samples:
            raise ParameterError(
                f"min_samples must be an integer in [2, n_samples={self.n_samples}], "
                f"was {self.min_samples!r}"
            )
        if not self.duration_s > 0.0:
            raise ParameterError(f"duration_s must be positive, was {self.duration_s!r}")
        if not (math.isfinite(self.scale_floor) and self.scale_floor >= 0.0):
            raise ParameterError(f"scale_floor must be finite and >= 0, was {self.scale_floor!r}")
        for name in ("min_periods", "min_period_samples"):
            v = getattr(self, name)
            if int(v) != v or v < 1:
                raise ParameterError(f"{name} must be an integer >= 1, was {v!r}")
        if not (math.isfinite(self.period_s) and self.period_s > 0.0):
            raise ParameterError(f"period_s must be finite and positive, was {self.period_s!r}")


@dataclass(frozen=True, slots=True)
class Baseline:
    """A learnt baseline.

    Attributes
    ----------
    centre : float
        Median of the teach-in samples, indicator unit.
    scale : float
        Normal-consistent spread, 1.4826 x median absolute deviation (floored), indicator unit.
    n_samples : int
        Number of valid samples used.
    t_learnt_s : float
        Time of the completing sample, s.
    """

    centre: float
    scale: float
    n_samples: int
    t_learnt_s: float


def robust_centre_scale(values: npt.ArrayLike) -> tuple[float, float]:
    """Median and MAD-based sigma of a sample.

    Parameters
    ----------
    values : array_like, shape (n,)
        Finite samples, any unit; n >= 1.

    Returns
    -------
    centre, scale : float
        Median and 1.4826 x median(|x - median|), both in the unit of ``values``. Robust to a
        minority of outliers (breakdown point 50 %), which a teach-in period always has.
    """
    x = _as_1d_float(values, "values")
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise DataError(f"values must be a non-empty finite sample, had {x.size} entries")
    centre = float(np.median(x))
    return centre, float(_MAD_TO_SIGMA * np.median(np.abs(x - centre)))


def period_ids(t_s: np.ndarray, policy: BaselinePolicy) -> np.ndarray:
    """Period of driving of each sample time (``floor(t / period_s)``, int64)."""
    return np.floor(t_s / policy.period_s).astype(np.int64)


def counted_periods(ids: np.ndarray, policy: BaselinePolicy) -> np.ndarray:
    """After each sample of a non-decreasing run of period ids: how many periods have reached
    ``min_period_samples`` samples so far (int64, shape of ``ids``)."""
    if ids.size == 0:
        return np.zeros(0, np.int64)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    run_len = np.diff(np.r_[starts, ids.size])
    position = np.arange(ids.size) - np.repeat(starts, run_len)  # 0-based within its period
    return np.cumsum(position + 1 == policy.min_period_samples)


def _baseline_completion(
    t_valid_s: np.ndarray,
    n_before: int,
    t_first_s: float,
    periods_before: np.ndarray,
    policy: BaselinePolicy,
) -> int:
    """Index into the new valid samples at which teach-in completes, or -1 if it does not.
    ``periods_before``: the period ids of the samples already collected."""
    if t_valid_s.size == 0:
        return -1
    count = n_before + np.arange(1, t_valid_s.size + 1)
    t0 = t_first_s if n_before > 0 else t_valid_s[0]
    done = (count >= policy.n_samples) | (
        (t_valid_s - t0 >= policy.duration_s) & (count >= policy.min_samples)
    )
    if policy.min_periods > 1:
        ids = np.concatenate([periods_before, period_ids(t_valid_s, policy)])
        done &= counted_periods(ids, policy)[n_before:] >= policy.min_periods
    return int(np.argmax(done)) if done.any() else -1


def periods_centre(values: np.ndarray, ids: np.ndarray, policy: BaselinePolicy) -> float:
    """Median of the medians of the periods holding ``min_period_samples`` samples or more
    (``values`` and their non-decreasing period ``ids``), indicator unit."""
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], ids.size]
    medians = [
        np.median(values[a:b])
        for a, b in zip(starts, ends, strict=True)
        if b - a >= policy.min_period_samples
    ]
    return float(np.median(medians))


def learn_baseline(
    t_s: npt.ArrayLike, values: npt.ArrayLike, valid: npt.ArrayLike, policy: BaselinePolicy
) -> tuple[Baseline | None, int]:
    """Teach a baseline in from the start of a stream (pure form of :class:`BaselineLearner`).

    Parameters
    ----------
    t_s : array_like, shape (n,)
        Sample times, s, non-decreasing.
    values : array_like, shape (n,)
        Indicator samples, indicator unit.
    valid : array_like of bool, shape (n,)
        Upstream validity flags; non-finite values count as invalid.
    policy : BaselinePolicy
        Teach-in rule.

    Returns
    -------
    baseline : Baseline or None
        None if the stream ends before teach-in completes.
    first_assessed : int
        Index of the first sample that is assessed against the baseline (``n`` if none).
    """
    learner = BaselineLearner(policy)
    first = learner.feed(t_s, values, valid)
    return learner.baseline, first


class BaselineLearner:
    """Stateful teach-in of one indicator's baseline; chunk-invariant and checkpointable.

    Parameters
    ----------
    policy : BaselinePolicy
        Teach-in rule.
    """

    def __init__(self, policy: BaselinePolicy) -> None:
        self.policy = policy
        self._buffer = np.empty(0)
        self._periods = np.empty(0, np.int64)  # the period id of each buffered sample
        self._t_first_s = math.nan
        self._last_t_s = -math.inf
        self._baseline: Baseline | None = None

    @property
    def baseline(self) -> Baseline | None:
        """The learnt baseline, or None while teach-in is running."""
        return self._baseline

    @property
    def n_collected(self) -> int:
        """Valid samples collected so far in the running teach-in."""
        return int(self._buffer.size)

    @property
    def n_periods(self) -> int:
        """Periods of driving counted so far in the running teach-in (those holding
        ``min_period_samples`` of the collected samples)."""
        return int(counted_periods(self._periods, self.policy)[-1]) if self._periods.size else 0

    @property
    def last_t_s(self) -> float:
        """Time of the last sample fed (or of the last reset), s; -inf before any."""
        return self._last_t_s

    @property
    def t_first_s(self) -> float:
        """Time of the first sample of the running (or the completed) teach-in, s; NaN before
        its first valid sample (and since a reset)."""
        return self._t_first_s

    def reset(self, t_s: float = -math.inf) -> None:
        """Forget the baseline and start a new teach-in (after a part change).

        Parameters
        ----------
        t_s : float
            Time of the reset, s; later samples must not be earlier.
        """
        if t_s < self._last_t_s:
            raise DataError(
                f"reset time {t_s!r} s precedes the last sample at {self._last_t_s!r} s"
            )
        self._buffer = np.empty(0)
        self._periods = np.empty(0, np.int64)
        self._t_first_s = math.nan
        self._baseline = None
        self._last_t_s = float(t_s)

    def feed(self, t_s: npt.ArrayLike, values: npt.ArrayLike, valid: npt.ArrayLike) -> int:
        """Consume a chunk; return the index of its first sample assessed against the baseline.

        Parameters
        ----------
        t_s : array_like, shape (n,)
            Sample times, s, non-decreasing and not before the previous chunk.
        values : array_like, shape (n,)
            Indicator samples, indicator unit.
        valid : array_like of bool, shape (n,)
            Validity flags.

        Returns
        -------
        int
            0 when the baseline was already known, ``n`` when teach-in is still running at the
            end of the chunk, otherwise the index just after the completing sample.
        """
        t, x, ok = _validate_stream(t_s, values, valid, self._last_t_s)
        if t.size:
            self._last_t_s = float(t[-1])
        if self._baseline is not None:
            return 0
        idx = np.flatnonzero(ok)
        k = _baseline_completion(
            t[idx], self._buffer.size, self._t_first_s, self._periods, self.policy
        )
        take = idx if k < 0 else idx[: k + 1]
        if take.size and self._buffer.size == 0:
            self._t_first_s = float(t[take[0]])
        self._buffer = np.concatenate([self._buffer, x[take]])
        self._periods = np.concatenate([self._periods, period_ids(t[take], self.policy)])
        if k < 0:
            return int(t.size)
        centre, scale = robust_centre_scale(self._buffer)
        if self.policy.min_periods > 1:
            centre = periods_centre(self._buffer, self._periods, self.policy)
        self._baseline = Baseline(
            centre=centre,
            scale=max(scale, self.policy.scale_floor),
            n_samples=int(self._buffer.size),
            t_learnt_s=float(t[idx[k]]),
        )
        self._buffer = np.empty(0)
        self._periods = np.empty(0, np.int64)
        return int(idx[k] + 1)

    def state_dict(self) -> dict:
        """Plain-data snapshot (scalars and arrays) that :meth:`load_state_dict` restores."""
        b = self._baseline
        return {
            "buffer": self._buffer.copy(),
            "periods": self._periods.copy(),
            "t_first_s": self._t_first_s,
            "last_t_s": self._last_t_s,
            "learnt": b is not None,
            "centre": b.centre if b else math.nan,
            "scale": b.scale if b else math.nan,
            "n_samples": b.n_samples if b else 0,
            "t_learnt_s": b.t_learnt_s if b else math.nan,
        }

    def load_state_dict(self, d: Mapping) -> None:
        """Restore a snapshot taken by :meth:`state_dict`."""
        self._buffer = np.asarray(d["buffer"], dtype=float).copy()
        # a checkpoint from before periods were counted: its samples' periods are unknown, so
        # they count as one period (the teach-in then waits for further periods)
        periods = d.get("periods")
        self._periods = (
            np.asarray(periods, dtype=np.int64).copy()
            if periods is not None
            else np.full(self._buffer.size, np.iinfo(np.int64).min // 2, np.int64)
        )
        self._t_first_s = float(d["t_first_s"])
        self._last_t_s = float(d["last_t_s"])
        self._baseline = (
            Baseline(
                float(d["centre"]), float(d["scale"]), int(d["n_samples"]), float(d["t_learnt_s"])
            )
            if d["learnt"]
            else None
        )


# --------------------------------------------------------------------------------------------
# Limits and their resolution against a baseline
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class LevelLimit:
    """One limit level. Each field that is not NaN yields a candidate threshold; the candidate
    reached first as the part wears (the lowest for a rising indicator) is the threshold.

    Parameters
    ----------
    absolute : float
        Absolute threshold, indicator unit.
    factor : float
        Threshold = factor x baseline centre, dimensionless (e.g. 1.25 for the ISO 20816 Annex C
        alert practice, 0.8 for a falling stiffness ratio).
    sigmas : float
        Threshold = centre + k x scale in the wear direction, k in baseline sigmas (>= 0).
    span_fraction : float
        Threshold = centre + f x (next higher level's threshold - centre), f in (0, 1]; the
        ISO 10816-3 pattern "warning = baseline + 0.25 x span to the action limit"
        (anchors note section (b) and design point 4). Not allowed on the stop level.
    """

    absolute: float = math.nan
    factor: float = math.nan
    sigmas: float = math.nan
    span_fraction: float = math.nan

    def __post_init__(self) -> None:
        given = [
            n
            for n in ("absolute", "factor", "sigmas", "span_fraction")
            if not math.isnan(getattr(self, n))
        ]
        if not given:
            raise ConfigError(
                "a LevelLimit needs at least one of absolute/factor/sigmas/span_fraction"
            )
        for n in given:
            if not math.isfinite(getattr(self, n)):
                raise ConfigError(f"LevelLimit.{n} must be finite or NaN, was {getattr(self, n)!r}")
        if not math.isnan(self.sigmas) and self.sigmas < 0.0:
            raise ConfigError(f"LevelLimit.sigmas must be >= 0, was {self.sigmas!r}")
        if not math.isnan(self.span_fraction) and not 0.0 < self.span_fraction <= 1.0:
            raise ConfigError(
                f"LevelLimit.span_fraction must be in (0, 1], was {self.span_fraction!r}"
            )


@dataclass(frozen=True, slots=True)
class FailureModeLimits:
    """Warning / action / stop limits of one failure mode.

    Parameters
    ----------
    direction : Direction
        Whether the indicator rises or falls with wear.
    stop : LevelLimit
        Stop level (event state 0); required, without ``span_fraction``.
    action : LevelLimit or None
        Action level (plan maintenance; latching in the alarm engine), optional.
    warning : LevelLimit or None
        Warning level, optional.
    cap : float
        Absolute cap, indicator unit (NaN: none): no level's threshold may lie beyond it in the
        wear direction, whatever the baseline. This is the hard ceiling of the ISO 10816-3
        limit-setting pattern (anchors note section 1.3).
    """

    direction: Direction
    stop: LevelLimit
    action: LevelLimit | None = None
    warning: LevelLimit | None = None
    cap: float = math.nan

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", Direction(self.direction))
        if not math.isnan(self.stop.span_fraction):
            raise ConfigError("the stop level cannot use span_fraction (no higher level)")
        if math.isinf(self.cap):
            raise ConfigError(f"cap must be finite or NaN, was {self.cap!r}")


def resolve_thresholds(baseline: Baseline, limits: FailureModeLimits) -> np.ndarray:
    """Thresholds of the three levels for a given baseline.

    Resolution order is stop, action, warning: each level takes its earliest-reached candidate
    (see :class:`LevelLimit`), is held at or before the cap, and is held at or before the next
    higher level so the levels stay nested (a warning can never lie beyond the action level).

    Parameters
    ----------
    baseline : Baseline
        Learnt baseline, indicator unit.
    limits : FailureModeLimits
        The failure mode's limits.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Thresholds in :data:`LEVELS` order, indicator unit; NaN for a level that is not defined.
    """
    s = limits.direction.sign
    c = baseline.centre
    out = np.full(3, np.nan)
    bound = s * limits.cap if not math.isnan(limits.cap) else math.inf  # in "rising" coordinates
    for col, level in ((2, limits.stop), (1, limits.action), (0, limits.warning)):
        if level is None:
            continue
        cands = []
        if not math.isnan(level.absolute):
            cands.append(s * level.absolute)
        if not math.isnan(level.factor):
            cands.append(s * level.factor * c)
        if not math.isnan(level.sigmas):
            cands.append(s * c + level.sigmas * baseline.scale)
        if not math.isnan(level.span_fraction):
            cands.append(s * c + level.span_fraction * (bound - s * c))
        th = min(min(cands), bound)
        out[col] = s * th
        bound = th
    return out


def event_state(
    values: npt.ArrayLike, centre: float, stop: float, direction: Direction
) -> np.ndarray:
    """ProgPy-style event state: 1 at the baseline centre, 0 at the stop threshold, linear
    between them and clipped to [0, 1] (anchors note section 3.1, ``(AbMax - Aeb)/(AbMax - Aeb0)``).

    Parameters
    ----------
    values : array_like, shape (n,)
        Indicator samples, indicator unit.
    centre : float
        Baseline centre (as-new value), indicator unit.
    stop : float
        Stop threshold, indicator unit.
    direction : Direction
        Wear direction.

    Returns
    -------
    numpy.ndarray, shape (n,)
        Event state in [0, 1], non-increasing as the indicator moves in the wear direction; NaN
        where the value is NaN. If the baseline already lies at or beyond the stop threshold the
        map degenerates to a step: 1 before the stop threshold, 0 at or beyond it.
    """
    s = Direction(direction).sign
    x = _as_1d_float(values, "values")
    margin = s * (stop - x)
    span = s * (stop - centre)
    with np.errstate(invalid="ignore"):
        es = np.clip(margin / span, 0.0, 1.0) if span > 0.0 else (margin > 0.0).astype(float)
    return np.where(np.isnan(x), np.nan, es)


@dataclass(frozen=True, slots=True)
class HealthAssessment:
    """Per-sample health of one failure mode (time-major arrays, one row per indicator sample).

    Attributes
    ----------
    failure_mode : str
        Failure-mode name.
    t_s : numpy.ndarray, shape (n,)
        Sample times, s.
    value : numpy.ndarray, shape (n,)
        Indicator samples, indicator unit.
    event_state : numpy.ndarray, shape (n,)
        Event state in [0, 1]; NaN where the state is unknown.
    threshold_met : numpy.ndarray of bool, shape (n, 3)
        Whether each level of :data:`LEVELS` is reached; all False where unknown.
    state : numpy.ndarray of int8, shape (n,)
        :class:`HealthState` codes.
    thresholds : numpy.ndarray, shape (n, 3)
        Thresholds in force at each sample, indicator unit; NaN where unknown or undefined.
    """

    failure_mode: str
    t_s: np.ndarray
    value: np.ndarray
    event_state: np.ndarray
    threshold_met: np.ndarray
    state: np.ndarray
    thresholds: np.ndarray

    def state_labels(self) -> list[str]:
        """The states as boundary strings (``unknown|ok|warning|action|stop``)."""
        return [HealthState(int(c)).label for c in self.state]


def assess_failure_mode(
    name: str,
    t_s: npt.ArrayLike,
    values: npt.ArrayLike,
    valid: npt.ArrayLike,
    baseline: Baseline | None,
    limits: FailureModeLimits,
) -> HealthAssessment:
    """Event state, threshold flags and zone of one failure mode at each sample.

    Parameters
    ----------
    name : str
        Failure-mode name, copied into the result.
    t_s : array_like, shape (n,)
        Sample times, s.
    values : array_like, shape (n,)
        Indicator samples, indicator unit.
    valid : array_like of bool, shape (n,)
        Validity flags (operating window, sensor health, baseline availability).
    baseline : Baseline or None
        Learnt baseline; None makes every sample unknown.
    limits : FailureModeLimits
        The failure mode's limits.

    Returns
    -------
    HealthAssessment
        State ``unknown`` where the sample is invalid, its value not finite, or no baseline is
        known; otherwise ``ok`` or the most severe level reached (a value exactly at a threshold
        counts as reached).
    """
    t = _as_1d_float(t_s, "t_s")
    x = _as_1d_float(values, "values")
    ok = _as_1d_bool(valid, "valid")
    if not (t.shape == x.shape == ok.shape):
        raise DimensionError(
            f"t_s, values and valid must have the same shape, were {t.shape}, {x.shape}, {ok.shape}"
        )
    n = t.size
    if baseline is None:
        ok = np.zeros(n, dtype=bool)
        th = np.full(3, np.nan)
    else:
        ok = ok & np.isfinite(x)
        th = resolve_thresholds(baseline, limits)
    s = limits.direction.sign
    with np.errstate(invalid="ignore"):
        met = (s * (x[:, None] - th[None, :]) >= 0.0) & ok[:, None]
    # Most severe level reached (a level may be undefined, so count from the top, not the sum).
    state = np.full(n, HealthState.OK, dtype=np.int8)
    for col, zone in ((0, HealthState.WARNING), (1, HealthState.ACTION), (2, HealthState.STOP)):
        state[met[:, col]] = zone
    state[~ok] = HealthState.UNKNOWN
    if baseline is None:
        es = np.full(n, np.nan)
    else:
        es = np.where(ok, event_state(x, baseline.centre, th[2], limits.direction), np.nan)
    thresholds = np.where(ok[:, None], th[None, :], np.nan)
    return HealthAssessment(name, t, x, es, met, state, thresholds)


def concatenate_assessments(parts: Sequence[HealthAssessment]) -> HealthAssessment:
    """Join assessments of consecutive chunks of one failure mode into one."""
    if not parts:
        raise ParameterError("parts must contain at least one assessment")
    names = {p.failure_mode for p in parts}
    if len(names) != 1:
        raise ParameterError(f"parts must all belong to one failure mode, got {sorted(names)}")
    return HealthAssessment(
        parts[0].failure_mode,
        *(
            np.concatenate([getattr(p, f) for p in parts], axis=0)
            for f in ("t_s", "value", "event_state", "threshold_met", "state", "thresholds")
        ),
    )


# --------------------------------------------------------------------------------------------
# Stateful wrapper
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class IndicatorSpec:
    """An indicator: unit-suffixed name (e.g. ``bearing.radial_displacement_m``), the component
    id it belongs to (shared with ``articulation/layout.py``) and its unit string."""

    name: str
    component: str
    unit: str


@dataclass(frozen=True, slots=True)
class FailureMode:
    """A failure mode: its name (e.g. ``bearing.radial_play``), component id, watched indicator
    name and limits."""

    name: str
    component: str
    indicator: str
    limits: FailureModeLimits


@dataclass(frozen=True, slots=True)
class FailureModeStatus:
    """Latest known health of a failure mode (the last assessed sample).

    Attributes
    ----------
    state : HealthState
        Zone; UNKNOWN before the first assessed sample (or since a baseline reset).
    t_s : float
        Time of that sample, s (NaN if unknown).
    value : float
        Indicator value, indicator unit (NaN if unknown).
    event_state : float
        Event state in [0, 1] (NaN if unknown).
    threshold_met : dict of str to bool
        Per level of :data:`LEVELS`.
    """

    state: HealthState = HealthState.UNKNOWN
    t_s: float = math.nan
    value: float = math.nan
    event_state: float = math.nan
    threshold_met: dict = field(default_factory=lambda: dict.fromkeys(LEVELS, False))


class HealthMonitor:
    """Baselines and health of every failure mode of one vehicle.

    Streaming contract: feeding an indicator's stream in one call or in chunks of any sizes
    gives identical outputs (bit-exact), and :meth:`state_dict` / :meth:`from_state_dict` let a
    restarted service continue exactly.

    Parameters
    ----------
    indicators : sequence of IndicatorSpec
        The indicators that will be fed.
    failure_modes : sequence of FailureMode
        The failure modes; each must watch a declared indicator.
    baseline_policy : BaselinePolicy
        Default teach-in rule.
    baseline_policies : mapping of str to BaselinePolicy, optional
        Per-indicator overrides.
    """

    def __init__(
        self,
        indicators: Sequence[IndicatorSpec],
        failure_modes: Sequence[FailureMode],
        baseline_policy: BaselinePolicy = BaselinePolicy(),
        baseline_policies: Mapping[str, BaselinePolicy] | None = None,
    ) -> None:
        self.indicators = {i.name: i for i in indicators}
        if len(self.indicators) != len(indicators):
            raise ConfigError("indicator names must be unique")
        self.failure_modes = {f.name: f for f in failure_modes}
        if len(self.failure_modes) != len(failure_modes):
            raise ConfigError("failure-mode names must be unique")
        for fm in failure_modes:
            if fm.indicator not in self.indicators:
                raise ConfigError(
                    f"failure mode {fm.name!r} watches unknown indicator {fm.indicator!r}"
                )
        overrides = dict(baseline_policies or {})
        unknown = set(overrides) - set(self.indicators)
        if unknown:
            raise ConfigError(f"baseline_policies name unknown indicators {sorted(unknown)}")
        self._learners = {
            name: BaselineLearner(overrides.get(name, baseline_policy)) for name in self.indicators
        }
        self._latest = {name: FailureModeStatus() for name in self.failure_modes}
        self._reset_log: list[dict] = []

    def update(
        self, indicator: str, t_s: npt.ArrayLike, values: npt.ArrayLike, valid: npt.ArrayLike
    ) -> dict[str, HealthAssessment]:
        """Feed a chunk of one indicator and assess every failure mode that watches it.

        Parameters
        ----------
        indicator : str
            Indicator name.
        t_s : array_like, shape (n,)
            Sample times, s, non-decreasing and not before the previous chunk of the indicator.
        values : array_like, shape (n,)
            Indicator samples, indicator unit.
        valid : array_like of bool, shape (n,)
            Upstream validity flags (e.g. an :class:`OperatingWindow` mask and sensor health).

        Returns
        -------
        dict of str to HealthAssessment
            One assessment per failure mode watching the indicator, aligned with the input.
            Samples used for teach-in are ``unknown``.
        """
        if indicator not in self._learners:
            raise ParameterError(f"unknown indicator {indicator!r}")
        t, x, ok = _validate_stream(t_s, values, valid, -math.inf)
        learner = self._learners[indicator]
        first = learner.feed(t, x, ok)
        assessed = ok & (np.arange(t.size) >= first)
        out = {}
        for fm in self.failure_modes.values():
            if fm.indicator != indicator:
                continue
            a = assess_failure_mode(fm.name, t, x, assessed, learner.baseline, fm.limits)
            known = np.flatnonzero(a.state != HealthState.UNKNOWN)
            if known.size:
                i = int(known[-1])
                self._latest[fm.name] = FailureModeStatus(
                    HealthState(int(a.state[i])),
                    float(a.t_s[i]),
                    float(a.value[i]),
                    float(a.event_state[i]),
                    dict(zip(LEVELS, (bool(v) for v in a.threshold_met[i]), strict=True)),
                )
            out[fm.name] = a
        return out

    def reset_baseline(self, component: str, reason: str, t_s: float, who: str = "") -> list[str]:
        """Start a new teach-in for every indicator of a component (after a part change).

        Parameters
        ----------
        component : str
            Component id, e.g. ``bearing`` or ``metalastik_left``.
        reason : str
            Why (non-empty), e.g. the work order; goes to :attr:`reset_log`.
        t_s : float
            Time of the reset, s; samples fed afterwards must not be earlier.
        who : str
            Who asked for it.

        Returns
        -------
        list of str
            Names of the indicators whose baseline was reset.
        """
        if not reason:
            raise ParameterError("reason must be a non-empty string")
        if not math.isfinite(t_s):
            raise ParameterError(f"t_s must be finite, was {t_s!r}")
        names = [n for n, spec in self.indicators.items() if spec.component == component]
        if not names:
            raise ParameterError(f"component {component!r} has no indicators")
        late = [n for n in names if t_s < self._learners[n].last_t_s]
        if late:
            raise DataError(f"reset time {t_s!r} s precedes the last sample of indicator(s) {late}")
        for n in names:
            self._learners[n].reset(t_s)
        for fm in self.failure_modes.values():
            if fm.indicator in names:
                self._latest[fm.name] = FailureModeStatus()
        self._reset_log.append(
            {
                "t_s": float(t_s),
                "component": component,
                "reason": reason,
                "who": who,
                "indicators": list(names),
            }
        )
        return names

    def baseline(self, indicator: str) -> Baseline | None:
        """The indicator's learnt baseline, or None while teach-in runs."""
        return self._learners[indicator].baseline

    def learner(self, indicator: str) -> BaselineLearner:
        """The indicator's teach-in (its policy, what it has collected, its baseline); for
        reading only: feed it through :meth:`update`."""
        return self._learners[indicator]

    def latest(self, failure_mode: str) -> FailureModeStatus:
        """Latest assessed health of a failure mode."""
        return self._latest[failure_mode]

    def thresholds(self, failure_mode: str) -> np.ndarray:
        """Thresholds in force, shape (3,), indicator unit (NaN while no baseline)."""
        fm = self.failure_modes[failure_mode]
        b = self._learners[fm.indicator].baseline
        return np.full(3, np.nan) if b is None else resolve_thresholds(b, fm.limits)

    @property
    def reset_log(self) -> tuple[dict, ...]:
        """Record of baseline resets (time, component, reason, who, indicators), oldest first."""
        return tuple(dict(e) for e in self._reset_log)

    def state_dict(self) -> dict:
        """Plain-data snapshot (scalars, lists, arrays): learners, latest statuses, reset log."""
        return {
            "learners": {n: lr.state_dict() for n, lr in self._learners.items()},
            "latest": {
                n: {
                    "state": int(s.state),
                    "t_s": s.t_s,
                    "value": s.value,
                    "event_state": s.event_state,
                    "threshold_met": [s.threshold_met[k] for k in LEVELS],
                }
                for n, s in self._latest.items()
            },
            "reset_log": [dict(e, indicators=list(e["indicators"])) for e in self._reset_log],
        }

    def load_state_dict(self, d: Mapping) -> None:
        """Restore a snapshot taken by :meth:`state_dict` into a monitor of the same config."""
        if set(d["learners"]) != set(self._learners) or set(d["latest"]) != set(self._latest):
            raise ConfigError("state_dict does not match this monitor's indicators/failure modes")
        for n, ld in d["learners"].items():
            self._learners[n].load_state_dict(ld)
        self._latest = {
            n: FailureModeStatus(
                HealthState(int(s["state"])),
                float(s["t_s"]),
                float(s["value"]),
                float(s["event_state"]),
                dict(zip(LEVELS, (bool(v) for v in s["threshold_met"]), strict=True)),
            )
            for n, s in d["latest"].items()
        }
        self._reset_log = [dict(e, indicators=list(e["indicators"])) for e in d["reset_log"]]

    @classmethod
    def from_state_dict(
        cls,
        d: Mapping,
        indicators: Sequence[IndicatorSpec],
        failure_modes: Sequence[FailureMode],
        baseline_policy: BaselinePolicy = BaselinePolicy(),
        baseline_policies: Mapping[str, BaselinePolicy] | None = None,
    ) -> HealthMonitor:
        """Build a monitor from its configuration and restore a snapshot into it."""
        m = cls(indicators, failure_modes, baseline_policy, baseline_policies)
        m.load_state_dict(d)
        return m


# --------------------------------------------------------------------------------------------
# Input validation helpers
# --------------------------------------------------------------------------------------------


def _as_1d_float(a, name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be 1-D (n_samples,), had shape {arr.shape}")
    return arr


def _as_1d_bool(a, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 1:
        raise DimensionError(f"{name} must be 1-D (n_samples,), had shape {arr.shape}")
    if arr.dtype != bool:
        raise DataError(f"{name} must be boolean, had dtype {arr.dtype}")
    return arr


def _validate_stream(t_s, values, valid, last_t_s: float):
    t = _as_1d_float(t_s, "t_s")
    x = _as_1d_float(values, "values")
    ok = _as_1d_bool(valid, "valid")
    if not (t.shape == x.shape == ok.shape):
        raise DimensionError(
            f"t_s, values and valid must have the same shape, were {t.shape}, {x.shape}, {ok.shape}"
        )
    if t.size:
        if not np.all(np.isfinite(t)):
            raise DataError("t_s must be finite")
        if np.any(np.diff(t) < 0.0) or t[0] < last_t_s:
            raise DataError(
                f"t_s must be non-decreasing across calls (previous last sample at {last_t_s!r} s)"
            )
    return t, x, ok & np.isfinite(x)
