"""Input batches of the fusion: validation and flattening into (time, kind, value) events.

The channels of one batch (primary angle, the two yaw rates whose difference is the
articulation rate, eq 6, the alignment switch's edge events and level reports; research note
section 1.8, ``docs/sensor-layer.md``), checked for shape and for finite, non-decreasing
timestamps, and turned into events of the ``EV_*`` kinds of :mod:`.slots`. The merge into
time order is the stream's (``docs/estimators-fusion.md`` "Streaming contract").
"""

import numpy as np

from articulation.errors import DataError, DimensionError
from articulation.signal.fusion.slots import EV_ALIGNMENT, EV_ALIGNMENT_ON, EV_GYRO, EV_PRIMARY

_BATCH_KEYS = frozenset(
    {
        "angle_t_s",
        "angle_rad",
        "gyro_t_s",
        "omega1_radps",
        "omega2_radps",
        "alignment_t_s",
        "alignment_on_t_s",
    }
)


def _as_1d(batch, key, dtype=float) -> np.ndarray:
    value = np.asarray(batch[key], dtype=dtype)
    if value.ndim != 1:
        raise DimensionError(f"batch[{key!r}] must be 1-D, had shape {value.shape}")
    return value


def _check_times(t_s: np.ndarray, key: str) -> None:
    if not np.all(np.isfinite(t_s)):
        raise DataError(f"batch[{key!r}] must be finite timestamps")
    if t_s.size > 1 and np.any(np.diff(t_s) < 0.0):
        raise DataError(f"batch[{key!r}] must be non-decreasing")


def batch_events(batch: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Validate one input batch and flatten it into (time, kind, value) events.

    Parameters
    ----------
    batch : dict
        Any of: ``angle_t_s`` (n_a,) s and ``angle_rad`` (n_a,) rad, the primary sensor (NaN =
        invalid frame); ``gyro_t_s`` (n_g,) s with ``omega1_radps`` and ``omega2_radps``
        (n_g,) rad/s, the two units' yaw rates; ``alignment_t_s`` (n_e,) s, alignment-event
        times; ``alignment_on_t_s`` (n_on,) s, optional, times of the switch's level reports
        "ON" (channel ``angle.alignment_on``; without them a long straight inside the re-arm
        band gives no absolute reference). Each channel's timestamps must be finite and
        non-decreasing (the keys are :meth:`.stream.AngleFusion.process`'s arguments).

    Returns
    -------
    t_s : ndarray, shape (n,)
        Event times, s, channel by channel (not merged).
    kind : ndarray of int64, shape (n,)
        Event kinds (``EV_*``).
    z, z2 : ndarray, shape (n,)
        Primary: the reading (rad) and 0; gyro: omega1 and omega2 (rad/s; their difference is
        the articulation rate, eq 6); alignment events and level reports: 0 and 0.
    """
    if not isinstance(batch, dict):
        raise DataError(f"batch must be a dict of arrays, was {type(batch).__name__}")
    unknown = set(batch) - _BATCH_KEYS
    if unknown:
        raise DataError(f"batch has unknown keys {sorted(unknown)}; known: {sorted(_BATCH_KEYS)}")
    parts_t, parts_kind, parts_z, parts_z2 = [], [], [], []
    if "angle_t_s" in batch or "angle_rad" in batch:
        if not ("angle_t_s" in batch and "angle_rad" in batch):
            raise DataError("batch needs both 'angle_t_s' and 'angle_rad'")
        t_a, z_a = _as_1d(batch, "angle_t_s"), _as_1d(batch, "angle_rad")
        if t_a.shape != z_a.shape:
            raise DimensionError(
                f"angle_t_s and angle_rad must have one length, were {t_a.size} and {z_a.size}"
            )
        _check_times(t_a, "angle_t_s")
        parts_t.append(t_a)
        parts_kind.append(np.full(t_a.size, EV_PRIMARY, dtype=np.int64))
        parts_z.append(z_a)
        parts_z2.append(np.zeros(t_a.size))
    gyro_keys = ("gyro_t_s", "omega1_radps", "omega2_radps")
    if any(k in batch for k in gyro_keys):
        missing = [k for k in gyro_keys if k not in batch]
        if missing:
            raise DataError(f"batch has gyro data but lacks {missing}")
        t_g = _as_1d(batch, "gyro_t_s")
        w1, w2 = _as_1d(batch, "omega1_radps"), _as_1d(batch, "omega2_radps")
        if not (t_g.shape == w1.shape == w2.shape):
            raise DimensionError(
                "gyro_t_s, omega1_radps and omega2_radps must have one length, were "
                f"{t_g.size}, {w1.size}, {w2.size}"
            )
        _check_times(t_g, "gyro_t_s")
        parts_t.append(t_g)
        parts_kind.append(np.full(t_g.size, EV_GYRO, dtype=np.int64))
        parts_z.append(w1)
        parts_z2.append(w2)
    # the switch's edge events and level reports carry a time only
    for key, kind in (("alignment_t_s", EV_ALIGNMENT), ("alignment_on_t_s", EV_ALIGNMENT_ON)):
        if key in batch:
            t_e = _as_1d(batch, key)
            _check_times(t_e, key)
            parts_t.append(t_e)
            parts_kind.append(np.full(t_e.size, kind, dtype=np.int64))
            parts_z.append(np.zeros(t_e.size))
            parts_z2.append(np.zeros(t_e.size))
    if not parts_t:
        return np.empty(0), np.empty(0, dtype=np.int64), np.empty(0), np.empty(0)
    return (
        np.concatenate(parts_t),
        np.concatenate(parts_kind),
        np.concatenate(parts_z),
        np.concatenate(parts_z2),
    )
