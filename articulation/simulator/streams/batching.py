"""A stream set cut into ingest batches as the service receives them (``StreamSet.cut_batches``):
half-open intervals of the batch grid, each channel's grid samples inside them
(:func:`articulation.batches.grid_range`), blocks that are views into the streams."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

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
from articulation.errors import ParameterError
from articulation.layout import Layout
from articulation.simulator.streams.channel import ChannelStream


def _cut_batches(
    channels: Mapping[str, ChannelStream],
    t_end_s: float,
    layout: Layout,
    vehicle_id: str,
    batch_s: float,
    seq0: int,
) -> list[Batch]:
    """:meth:`StreamSet.cut_batches` (its docstring: the arguments and the result) on the set's
    channels, its end of record ``t_end_s`` (s) and its layout."""
    if not (math.isfinite(batch_s) and 0 < batch_s <= MAX_BATCH_DURATION_S):
        raise ParameterError(f"batch_s must lie in (0, {MAX_BATCH_DURATION_S}] s, was {batch_s}")
    if not is_seq(seq0):
        raise ParameterError(f"seq0 must be an integer in [0, {MAX_SEQ}], was {seq0!r}")
    # the batch grid j * batch_s, with the channel grids' tolerance (a fraction of a step)
    n_batches = max(1, math.ceil(t_end_s / batch_s - GRID_TOLERANCE))
    edges = [j * batch_s for j in range(n_batches)] + [t_end_s]
    events = {}
    for cid, s in channels.items():
        if s.rate_hz is None:
            keep = s.values if s.valid is None else s.values[s.valid]
            events[cid] = (keep, np.searchsorted(keep, edges, side="left"))
    out = []
    for j in range(n_batches):
        t0, t1 = edges[j], edges[j + 1]
        blocks = {}
        for cid, s in channels.items():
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
        out.append(validate(Batch(vehicle_id, int(seq0) + j, float(t0), float(t1), blocks), layout))
    return out
