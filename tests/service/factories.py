"""Synthetic, deterministic ingest batches over every channel of ``default_layout()``.

A stand-in for the simulator's streams: physically loose but self-consistent enough for the
monitor to run all its paths (fusion sees an angle, its rate in the gyro difference and
alignment events at the zero crossings; every accelerometer pair carries a relative
acceleration at its member's nominal frequency). Batch ``seq`` covers
``[t0_s + seq * duration_s, t0_s + (seq + 1) * duration_s)`` and its noise comes from
``default_rng([seed, seq])``, so a batch can be rebuilt identically at any time.
"""

from __future__ import annotations

import math

import numpy as np

from articulation.batches import Batch, Block, grid_range, validate
from articulation.layout import Layout, default_layout

ANGLE_AMPLITUDE_RAD = 0.1
ANGLE_FREQUENCY_HZ = 0.1
DISPLACEMENT_AMPLITUDE_M = 2e-5
SPEED_MPS = 10.0


def bus_samples_per_s(layout: Layout | None = None) -> float:
    """Samples per second of one bus: every regular channel at its rate."""
    layout = layout or default_layout()
    return sum(ch.rate_hz for ch in layout.channels if not ch.is_event)


def _angle(t):
    return ANGLE_AMPLITUDE_RAD * np.sin(2 * math.pi * ANGLE_FREQUENCY_HZ * t)


def _angle_rate(t):
    w = 2 * math.pi * ANGLE_FREQUENCY_HZ
    return ANGLE_AMPLITUDE_RAD * w * np.cos(w * t)


def make_batch(
    vehicle_id: str,
    seq: int,
    *,
    duration_s: float = 1.0,
    t0_s: float = 0.0,
    seed: int = 0,
    layout: Layout | None = None,
    amplitude_factor=None,
    channels: list[str] | None = None,
    dropout: tuple[str, ...] = (),
) -> Batch:
    """Batch ``seq`` of a synthetic stream (see the module docstring).

    ``amplitude_factor`` (callable of t_s, vectorised) scales the members' relative
    displacement amplitude, to drive the wear indicators; ``channels`` restricts the batch to
    some channel ids; the channels in ``dropout`` are sent with every sample marked invalid
    (a sensor dropout).
    """
    layout = layout or default_layout()
    rng = np.random.default_rng([seed, seq])
    t_start = t0_s + seq * duration_s
    t_end = t_start + duration_s
    blocks = {}
    for ch in layout.channels:
        if channels is not None and ch.id not in channels:
            continue
        if ch.is_event:
            period = 0.5 / ANGLE_FREQUENCY_HZ
            k0 = math.ceil(t_start / period - 1e-9)
            k1 = math.ceil(t_end / period - 1e-9)
            blocks[ch.id] = Block(np.arange(k0, k1) * period + 1e-3)
            blocks[ch.id] = Block(blocks[ch.id].values[blocks[ch.id].values < t_end - 1e-6])
            continue
        k0, k1 = grid_range(t_start, t_end, ch.rate_hz)
        t = np.arange(k0, k1) / ch.rate_hz
        n = t.size
        if ch.kind == "acceleration" and ch.member is not None:
            comp = layout.component(ch.member)
            f = comp.frequency_hz(ch.axis)
            w = 2 * math.pi * f
            amp = DISPLACEMENT_AMPLITUDE_M * (
                1.0 if amplitude_factor is None else amplitude_factor(t)
            )
            rel = amp * w**2 * np.sin(w * t)
            base = 0.05 * rng.standard_normal(n)
            v = base + (rel if ch.side == comp.sides[1] else 0.0)
        elif ch.kind == "acceleration":
            v = 0.2 * np.sin(2 * math.pi * 0.3 * t) + 0.01 * rng.standard_normal(n)
        elif ch.kind == "angular_rate":
            # omega1 - omega2 = gamma_dot (paper eq 6): the rear unit lags the front one.
            yaw = 0.05 + 0.002 * rng.standard_normal(n)
            v = yaw + (_angle_rate(t) if ch.body == "front" else 0.0)
        elif ch.id == "angle.primary":
            v = _angle(t) + 1e-4 * rng.standard_normal(n)
        elif ch.kind == "angle":
            v = 2.0 * _angle(t)
        elif ch.kind == "speed":
            v = SPEED_MPS + 0.05 * rng.standard_normal(n)
        elif ch.kind == "pressure":
            v = 20e5 + 1e3 * rng.standard_normal(n)
        elif ch.kind == "setpoint":
            v = np.full(n, 20e5)
        elif ch.kind == "temperature":
            v = 25.0 + 0.01 * rng.standard_normal(n)
        else:
            v = np.zeros(n)
        valid = np.zeros(n, bool) if ch.id in dropout else None
        blocks[ch.id] = Block(np.asarray(v, dtype=float), valid)
    return validate(Batch(vehicle_id, seq, t_start, t_end, blocks), layout)


def stream(vehicle_id: str, n: int, **kw) -> list[Batch]:
    """Batches 0..n-1 of :func:`make_batch`."""
    return [make_batch(vehicle_id, s, **kw) for s in range(n)]
