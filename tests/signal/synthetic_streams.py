"""Synthetic full-layout batches for monitor tests: known tones across every member pair."""

import numpy as np

from articulation.batches import Batch, Block, grid_range, validate
from articulation.layout import default_layout


def synthetic_batches(
    duration_s,
    cuts,
    seed=0,
    vehicle="bus-1",
    amp_m=20e-6,
    grow_after=None,
    primary_offset_after=None,
):
    """Batches of every channel of the default layout over [0, duration_s), cut at ``cuts``.

    Each member pair carries a relative displacement tone of amplitude ``amp_m`` (m) at the
    member's nominal frequency on top of a common 0.7 Hz body motion; after ``grow_after`` (s)
    the amplitude grows by 3x per 100 s. The articulation swings 5 deg at 0.2 rad/s; the
    primary angle sensor jumps by 3 deg after ``primary_offset_after`` (s), if given.
    """
    L = default_layout()
    rng = np.random.default_rng(seed)
    edges = [0.0, *cuts, duration_s]
    # full streams first
    full = {}
    for ch in L.channels:
        if ch.is_event:
            continue
        k0, k1 = grid_range(0, duration_s, ch.rate_hz)
        t = np.arange(k0, k1) / ch.rate_hz
        if ch.id.startswith("acc."):
            f = L.component(ch.member).frequency_hz(ch.axis)
            common = 0.5 * np.sin(2 * np.pi * 0.7 * t)
            a = amp_m * (
                1 + (0 if grow_after is None else np.clip((t - grow_after) / 100, 0, None) * 3)
            )
            rel = -a * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t)
            side_b = ch.side == L.component(ch.member).sides[1]
            v = common + (rel if side_b else 0) + rng.normal(0, 0.002, t.size)
        elif ch.id == "angle.primary":
            v = np.radians(5) * np.sin(0.2 * t) + rng.normal(0, 0.0008, t.size)
            if primary_offset_after is not None:
                v = v + np.where(t >= primary_offset_after, np.radians(3.0), 0.0)
        elif ch.id == "imu.front.gyro_z":
            v = np.radians(5) * 0.2 * np.cos(0.2 * t) + rng.normal(0, 0.002, t.size)
        elif ch.id == "imu.rear.gyro_z":
            v = rng.normal(0, 0.002, t.size)
        elif ch.id == "vehicle.speed":
            v = np.full(t.size, 10.0)
        elif ch.kind == "pressure":
            v = np.full(t.size, 120e5) + rng.normal(0, 1e4, t.size)
        elif ch.kind == "setpoint":
            v = np.full(t.size, 60e5)
        else:  # steering, temperatures, IMU accelerations: sensor noise only
            v = rng.normal(0, 1e-3, t.size)
        full[ch.id] = (k0, v)
    align = np.array([k * np.pi / 0.2 for k in range(1, 100) if k * np.pi / 0.2 < duration_s])
    out = []
    for i, (a, b) in enumerate(zip(edges, edges[1:], strict=False)):
        blocks = {}
        for cid, (k0, v) in full.items():
            ch = L.channel(cid)
            ka, kb = grid_range(a, b, ch.rate_hz)
            blocks[cid] = Block(v[ka - k0 : kb - k0])
        blocks["angle.alignment"] = Block(align[(align >= a) & (align < b)])
        out.append(validate(Batch(vehicle, i, a, b, blocks), L))
    return out
