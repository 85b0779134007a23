"""A channel's samples in a batch, and values held from them at other times.

Every estimator wiring reads the batch through :func:`channel_samples`; the angle and the
speed are held from their latest valid sample (zero-order hold on the vehicle clock), with the
value of an earlier batch before the first one.
"""

from __future__ import annotations

import math

import numpy as np

from articulation.batches import Batch
from articulation.layout import Layout

#: (times s, values in the channel's unit, valid), each of shape (n,).
Samples = tuple[np.ndarray, np.ndarray, np.ndarray]


def channel_samples(batch: Batch, layout: Layout, cid: str) -> Samples:
    """(times s, values, valid) of a regular channel in the batch; empty arrays when absent."""
    b = batch.blocks.get(cid)
    if b is None:
        z = np.zeros(0)
        return z, z, np.zeros(0, bool)
    ch = layout.channel(cid)
    valid = b.valid if b.valid is not None else np.ones(b.values.size, bool)
    return b.times_s(ch.rate_hz), b.values, valid


def held_angle(angle: Samples, t_s: np.ndarray, last_angle_rad: float) -> np.ndarray:
    """Primary angle (rad) held from the latest valid sample at or before each time ``t_s``
    (s, shape (n,)), ``last_angle_rad`` before the batch's first."""
    ta, ya, va = angle
    ta = np.concatenate(([-math.inf], ta[va]))
    ya = np.concatenate(([last_angle_rad], ya[va]))
    return ya[np.searchsorted(ta, t_s, side="right") - 1]


def held_speed(speed: Samples, t_s: np.ndarray, last_speed_mps: float) -> np.ndarray:
    """Speed (m/s) held from the latest valid sample at or before each time ``t_s`` (s, shape
    (n,)), ``last_speed_mps`` before the batch's first."""
    ts, vs, ok = speed
    ts, vs = ts[ok], vs[ok]
    out = np.full(t_s.size, last_speed_mps)
    if ts.size:
        idx = np.searchsorted(ts, t_s, side="right") - 1
        out = np.where(idx >= 0, vs[np.clip(idx, 0, None)], last_speed_mps)
    return out


def last_valid(samples: Samples, before: float) -> float:
    """The last valid value of the batch, ``before`` (the held value) if it has none."""
    _, values, ok = samples
    values = values[ok]
    return float(values[-1]) if values.size else before
