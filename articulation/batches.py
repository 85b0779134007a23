"""The ingest batch: the data contract between vehicle (or simulator), service and monitor.

A batch covers the half-open interval ``[t_start_s, t_end_s)`` of the vehicle clock. A regular
channel's samples sit on its own grid ``k / rate_hz`` (k integer); its block in a batch holds
exactly the grid samples inside the interval, so consecutive batches tile a stream without
overlap and any split point is allowed (the monitor's chunk invariance rests on this). An event
channel carries explicit timestamps inside the interval. A block may mark samples as missing
(sensor dropout) with a boolean ``valid`` mask; the values there are finite fillers.

Encodings: a JSON-ready dict (:meth:`Batch.to_dict` / :func:`batch_from_dict`) and Apache Arrow
IPC (:func:`batch_to_arrow` / :func:`batch_from_arrow`), the binary form for throughput.
"""

from __future__ import annotations

import io
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from articulation.errors import DataError
from articulation.layout import Layout, default_layout

VEHICLE_ID_PATTERN = r"^[A-Za-z0-9_-]{1,32}$"
_VEHICLE_ID = re.compile(VEHICLE_ID_PATTERN)
MAX_BATCH_DURATION_S = 600.0
MAX_BATCH_SAMPLES = 25_000_000  # 10 min of a full layout; the service sets its own body limit
_EPS = 1e-9


def grid_range(t_start_s: float, t_end_s: float, rate_hz: float) -> tuple[int, int]:
    """Grid indices [k0, k1) of a channel at ``rate_hz`` (Hz) inside [t_start_s, t_end_s)."""
    k0 = math.ceil(t_start_s * rate_hz - _EPS)
    k1 = math.ceil(t_end_s * rate_hz - _EPS)
    return k0, k1


@dataclass(frozen=True)
class Block:
    """One channel's samples in a batch.

    ``values`` shape (n,), in the channel's unit (event channels: timestamps, s). ``valid``
    shape (n,) bool or None (all valid). ``k0``: grid index of the first sample (regular
    channels; -1 for event channels).
    """

    values: np.ndarray
    valid: np.ndarray | None = None
    k0: int = -1

    def times_s(self, rate_hz: float | None) -> np.ndarray:
        """Sample times on the vehicle clock, s: the grid times, or the event timestamps."""
        if rate_hz is None:
            return self.values
        return (self.k0 + np.arange(self.values.size)) / rate_hz


@dataclass(frozen=True)
class Batch:
    """An ingest batch of one vehicle (see the module docstring)."""

    vehicle_id: str
    seq: int
    t_start_s: float
    t_end_s: float
    blocks: Mapping[str, Block] = field(default_factory=dict)

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s

    @property
    def n_samples(self) -> int:
        return sum(b.values.size for b in self.blocks.values())

    def to_dict(self) -> dict:
        """JSON-ready form: ``{"vehicle_id", "seq", "t_start_s", "t_end_s", "channels":
        {id: {"values": [...], "valid": [...] (optional)}}}``."""
        channels = {}
        for cid, b in self.blocks.items():
            entry = {"values": b.values.tolist()}
            if b.valid is not None:
                entry["valid"] = b.valid.tolist()
            channels[cid] = entry
        return {"vehicle_id": self.vehicle_id, "seq": self.seq, "t_start_s": self.t_start_s,
                "t_end_s": self.t_end_s, "channels": channels}


def validate(batch: Batch, layout: Layout) -> Batch:
    """Check a batch whole against the layout; returns it with grid indices filled in.

    Raises :class:`DataError` naming what is wrong: vehicle id, sequence number, interval,
    unknown channel, wrong length, non-finite value, timestamps outside the interval or not
    increasing, mask length, total size.
    """
    if not isinstance(batch.vehicle_id, str) or not _VEHICLE_ID.match(batch.vehicle_id):
        raise DataError(f"vehicle_id must match {VEHICLE_ID_PATTERN}, was {batch.vehicle_id!r}")
    if not isinstance(batch.seq, (int, np.integer)) or isinstance(batch.seq, bool) or batch.seq < 0:
        raise DataError(f"seq must be a non-negative integer, was {batch.seq!r}")
    t0, t1 = batch.t_start_s, batch.t_end_s
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise DataError(f"t_start_s and t_end_s must be finite, were {t0}, {t1}")
    if not t1 > t0:
        raise DataError(f"t_end_s ({t1}) must be after t_start_s ({t0}): times run backwards")
    if t1 - t0 > MAX_BATCH_DURATION_S:
        raise DataError(f"a batch may span at most {MAX_BATCH_DURATION_S} s, spans {t1 - t0} s")
    if batch.n_samples > MAX_BATCH_SAMPLES:
        raise DataError(f"a batch may hold at most {MAX_BATCH_SAMPLES} samples, holds "
                        f"{batch.n_samples}")
    out = {}
    for cid, b in batch.blocks.items():
        if not layout.has_channel(cid):
            raise DataError(f"unknown channel {cid!r}")
        ch = layout.channel(cid)
        values = np.asarray(b.values, dtype=float)
        if values.ndim != 1:
            raise DataError(f"channel {cid!r}: values must be a flat list, had shape "
                            f"{values.shape}")
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise DataError(f"channel {cid!r}: value {bad} is not finite ({values[bad]})")
        valid = None
        if b.valid is not None:
            valid = np.asarray(b.valid)
            if valid.dtype != bool or valid.shape != values.shape:
                raise DataError(f"channel {cid!r}: valid must be {values.size} booleans, was "
                                f"{valid.dtype} of shape {valid.shape}")
        if ch.is_event:
            if values.size and (values[0] < t0 - _EPS or values[-1] >= t1 - _EPS):
                raise DataError(f"channel {cid!r}: event times must lie in [{t0}, {t1})")
            if np.any(np.diff(values) <= 0):
                raise DataError(f"channel {cid!r}: event times must be increasing")
            out[cid] = Block(values, valid, -1)
            continue
        k0, k1 = grid_range(t0, t1, ch.rate_hz)
        if values.size != k1 - k0:
            raise DataError(f"channel {cid!r}: expected {k1 - k0} samples at {ch.rate_hz:g} Hz "
                            f"in [{t0}, {t1}), got {values.size}")
        out[cid] = Block(values, valid, k0)
    return Batch(batch.vehicle_id, int(batch.seq), float(t0), float(t1), out)


def batch_from_dict(d: Mapping, layout: Layout | None = None) -> Batch:
    """Decode and validate the JSON form (see :meth:`Batch.to_dict`)."""
    if not isinstance(d, Mapping):
        raise DataError("a batch must be a JSON object")
    for key in ("vehicle_id", "seq", "t_start_s", "t_end_s", "channels"):
        if key not in d:
            raise DataError(f"batch field {key!r} is missing")
    if not isinstance(d["channels"], Mapping):
        raise DataError("batch field 'channels' must be an object of channel id -> block")
    blocks = {}
    for cid, entry in d["channels"].items():
        if not isinstance(entry, Mapping) or "values" not in entry:
            raise DataError(f"channel {cid!r}: a block must be an object with 'values'")
        try:
            values = np.asarray(entry["values"], dtype=float)
        except (TypeError, ValueError) as exc:
            raise DataError(f"channel {cid!r}: values must be numbers ({exc})") from None
        valid = entry.get("valid")
        if valid is not None:
            if not isinstance(valid, list) or not all(isinstance(v, bool) for v in valid):
                raise DataError(f"channel {cid!r}: valid must be a list of booleans")
            valid = np.asarray(valid, dtype=bool)
        blocks[cid] = Block(values, valid)
    try:
        t0 = float(d["t_start_s"])
        t1 = float(d["t_end_s"])
    except (TypeError, ValueError):
        raise DataError("t_start_s and t_end_s must be numbers") from None
    return validate(Batch(d["vehicle_id"], d["seq"], t0, t1, blocks), layout or default_layout())


def batch_to_arrow(batch: Batch) -> bytes:
    """Arrow IPC stream: one record batch, columns channel (str), values (list<double>),
    valid (list<bool>, null when all valid); vehicle id, seq and interval in the schema
    metadata."""
    import pyarrow as pa

    ids = list(batch.blocks)
    values = pa.array([batch.blocks[c].values for c in ids], type=pa.list_(pa.float64()))
    valid = pa.array([None if batch.blocks[c].valid is None else batch.blocks[c].valid
                      for c in ids], type=pa.list_(pa.bool_()))
    meta = {"vehicle_id": batch.vehicle_id, "seq": str(batch.seq),
            "t_start_s": repr(batch.t_start_s), "t_end_s": repr(batch.t_end_s)}
    table = pa.table({"channel": pa.array(ids, type=pa.string()), "values": values,
                      "valid": valid}).replace_schema_metadata(meta)
    sink = io.BytesIO()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue()


def batch_from_arrow(data: bytes, layout: Layout | None = None) -> Batch:
    """Decode and validate the Arrow IPC form of :func:`batch_to_arrow`."""
    import pyarrow as pa

    try:
        table = pa.ipc.open_stream(data).read_all()
        meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
        for key in ("vehicle_id", "seq", "t_start_s", "t_end_s"):
            if key not in meta:
                raise DataError(f"Arrow batch metadata {key!r} is missing")
        for col in ("channel", "values"):
            if col not in table.column_names:
                raise DataError(f"Arrow batch column {col!r} is missing")
        ids = table.column("channel").to_pylist()
        values = table.column("values").combine_chunks()
        valid = (table.column("valid").combine_chunks() if "valid" in table.column_names
                 else None)
        blocks = {}
        for i, cid in enumerate(ids):
            v = values[i].values.to_numpy(zero_copy_only=False) if values[i].is_valid else \
                np.zeros(0)
            m = None
            if valid is not None and valid[i].is_valid:
                m = np.asarray(valid[i].values.to_numpy(zero_copy_only=False), dtype=bool)
            blocks[cid] = Block(np.asarray(v, dtype=float), m)
        seq = int(meta["seq"])
        t0, t1 = float(meta["t_start_s"]), float(meta["t_end_s"])
    except DataError:
        raise
    except (pa.ArrowException, ValueError, TypeError, KeyError) as exc:
        raise DataError(f"malformed Arrow IPC batch: {exc}") from None
    return validate(Batch(meta["vehicle_id"], seq, t0, t1, blocks), layout or default_layout())


def concatenate(batches: Iterable[Batch], layout: Layout | None = None) -> Batch:
    """Join consecutive batches of one vehicle into one (for tests and replays)."""
    batches = list(batches)
    if not batches:
        raise DataError("nothing to concatenate")
    layout = layout or default_layout()
    for a, b in zip(batches, batches[1:], strict=False):
        if abs(b.t_start_s - a.t_end_s) > _EPS:
            raise DataError(f"batches {a.seq} and {b.seq} do not tile: {a.t_end_s} != "
                            f"{b.t_start_s}")
    ids = []
    for b in batches:
        ids += [c for c in b.blocks if c not in ids]
    blocks = {}
    for cid in ids:
        parts = [b.blocks[cid] for b in batches if cid in b.blocks]
        values = np.concatenate([p.values for p in parts])
        if any(p.valid is not None for p in parts):
            valid = np.concatenate([p.valid if p.valid is not None else
                                    np.ones(p.values.size, bool) for p in parts])
        else:
            valid = None
        blocks[cid] = Block(values, valid)
    return validate(Batch(batches[0].vehicle_id, batches[0].seq, batches[0].t_start_s,
                          batches[-1].t_end_s, blocks), layout)
