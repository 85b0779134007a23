"""The ingest batch: the data contract between vehicle (or simulator), service and monitor.

A batch covers the half-open interval ``[t_start_s, t_end_s)`` of the vehicle clock. A regular
channel's samples sit on its own grid ``k / rate_hz`` (k integer); its block in a batch holds
exactly the grid samples inside the interval, so consecutive batches tile a stream without
overlap and any split point is allowed (the monitor's chunk invariance rests on this). An event
channel carries explicit timestamps inside the interval. A block may mark samples as missing
(sensor dropout) with a boolean ``valid`` mask; the values there are finite fillers.

Encodings: a JSON-ready dict (:meth:`Batch.to_dict` / :func:`batch_from_dict`) and Apache Arrow
IPC (:func:`batch_to_arrow` / :func:`batch_from_arrow`), the binary form for throughput.

This module owns the contract's rules, and the other layers call them instead of restating
them: the vehicle id (:func:`is_vehicle_id`), the sequence number's range (:func:`is_seq`),
the grid (:func:`grid_range`) and when one batch continues another (:func:`runs_backwards`,
:func:`leaves_gap`, with :data:`TIME_TOLERANCE_S`).
"""

from __future__ import annotations

import io
import math
import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from articulation.errors import DataError, SizeLimitError
from articulation.layout import Layout, default_layout

#: A vehicle id, as JSON Schema states it (the service publishes it in its OpenAPI document).
#: Check a value with :func:`is_vehicle_id`: Python's ``re.match`` lets ``$`` match before a
#: final newline, which JSON Schema's regex (and pydantic's) does not.
VEHICLE_ID_PATTERN = r"^[A-Za-z0-9_-]{1,32}$"
_VEHICLE_ID = re.compile(VEHICLE_ID_PATTERN)
MAX_BATCH_DURATION_S = 600.0
MAX_BATCH_SAMPLES = 25_000_000  # 10 min of a full layout; the service sets its own body limit
#: Most channels (blocks, Arrow rows) one batch may carry.
MAX_BATCH_CHANNELS = 1000
#: Largest sequence number, 2**53 - 1: exact in a double (a JavaScript number, most JSON
#: parsers) and in SQLite's INTEGER. Every encoding is held to it by :func:`validate`.
MAX_SEQ = 2**53 - 1
#: Default bound on what an Arrow body may decode to, bytes (buffers after decompression).
MAX_DECODED_BYTES = 64 * 2**20
_SEQ_TEXT = re.compile(r"0|[1-9][0-9]{0,15}")  # used with fullmatch
#: Two vehicle-clock times closer than this, s, are one instant: a batch starting within it of
#: the last one's end continues it (no gap, not backwards), an event stamped within it before
#: a batch's end belongs to the next batch. It absorbs the rounding of times computed as
#: ``k / rate_hz`` or as sums of batch lengths (a few ulps of a clock up to 10**6 s, where one
#: ulp is 1.2e-10 s) and is far below the shortest sample period (4 kHz: 2.5e-4 s). Changing
#: it moves samples between batches and alarms between windows: golden outputs change.
TIME_TOLERANCE_S = 1e-9
#: A time this fraction of a grid step (a sample period, a batch length) short of a grid point
#: counts as on it (:func:`grid_range`): it absorbs the rounding of ``t * rate_hz`` for an edge
#: meant to sit on the grid. A fraction of a step, not seconds; the same value as
#: :data:`TIME_TOLERANCE_S` by history, and as pinned by the golden outputs.
GRID_TOLERANCE = 1e-9


def is_vehicle_id(value: object) -> bool:
    """Whether ``value`` is a vehicle id: a str matching :data:`VEHICLE_ID_PATTERN` whole."""
    return isinstance(value, str) and _VEHICLE_ID.fullmatch(value) is not None


def is_seq(value: object) -> bool:
    """Whether ``value`` is a sequence number: an integer (not a bool) in ``[0, MAX_SEQ]``."""
    return (
        not isinstance(value, bool)
        and isinstance(value, (int, np.integer))
        and 0 <= int(value) <= MAX_SEQ
    )


def runs_backwards(t_end_s: float, t_start_s: float) -> bool:
    """Whether a batch starting at ``t_start_s`` begins before ``t_end_s`` (s, the end of the
    one before it) by more than :data:`TIME_TOLERANCE_S`: times would run backwards."""
    return t_start_s < t_end_s - TIME_TOLERANCE_S


def leaves_gap(t_end_s: float, t_start_s: float) -> bool:
    """Whether a batch starting at ``t_start_s`` begins after ``t_end_s`` (s, the end of the
    one before it) by more than :data:`TIME_TOLERANCE_S`: data are missing between them."""
    return t_start_s > t_end_s + TIME_TOLERANCE_S


def grid_range(t_start_s: float, t_end_s: float, rate_hz: float) -> tuple[int, int]:
    """Grid indices [k0, k1) of a channel at ``rate_hz`` (Hz) inside [t_start_s, t_end_s)."""
    k0 = math.ceil(t_start_s * rate_hz - GRID_TOLERANCE)
    k1 = math.ceil(t_end_s * rate_hz - GRID_TOLERANCE)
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
        return {
            "vehicle_id": self.vehicle_id,
            "seq": self.seq,
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "channels": channels,
        }


def validate(batch: Batch, layout: Layout) -> Batch:
    """Check a batch whole against the layout; returns it with grid indices filled in.

    Raises :class:`DataError` naming what is wrong: vehicle id, sequence number (an integer in
    ``[0, MAX_SEQ]``), number of channels, interval,
    unknown channel, wrong length, non-finite value, timestamps outside the interval or not
    increasing, mask length, total size.
    """
    if not is_vehicle_id(batch.vehicle_id):
        raise DataError(f"vehicle_id must match {VEHICLE_ID_PATTERN}, was {batch.vehicle_id!r}")
    seq = batch.seq
    if not is_seq(seq):
        raise DataError(f"seq must be an integer in [0, {MAX_SEQ}] (2**53 - 1), was {seq!r}")
    if len(batch.blocks) > MAX_BATCH_CHANNELS:
        raise DataError(
            f"a batch may carry at most {MAX_BATCH_CHANNELS} channels, carries {len(batch.blocks)}"
        )
    t0, t1 = batch.t_start_s, batch.t_end_s
    if not (math.isfinite(t0) and math.isfinite(t1)):
        raise DataError(f"t_start_s and t_end_s must be finite, were {t0}, {t1}")
    if not t1 > t0:
        raise DataError(f"t_end_s ({t1}) must be after t_start_s ({t0}): times run backwards")
    if t1 - t0 > MAX_BATCH_DURATION_S:
        raise DataError(f"a batch may span at most {MAX_BATCH_DURATION_S} s, spans {t1 - t0} s")
    if batch.n_samples > MAX_BATCH_SAMPLES:
        raise DataError(
            f"a batch may hold at most {MAX_BATCH_SAMPLES} samples, holds {batch.n_samples}"
        )
    out = {}
    for cid, b in batch.blocks.items():
        if not layout.has_channel(cid):
            raise DataError(f"unknown channel {cid!r}")
        ch = layout.channel(cid)
        values = np.asarray(b.values, dtype=float)
        if values.ndim != 1:
            raise DataError(
                f"channel {cid!r}: values must be a flat list, had shape {values.shape}"
            )
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values))[0])
            raise DataError(f"channel {cid!r}: value {bad} is not finite ({values[bad]})")
        valid = None
        if b.valid is not None:
            valid = np.asarray(b.valid)
            if valid.dtype != bool or valid.shape != values.shape:
                raise DataError(
                    f"channel {cid!r}: valid must be {values.size} booleans, was "
                    f"{valid.dtype} of shape {valid.shape}"
                )
        if ch.is_event:
            if values.size and (
                values[0] < t0 - TIME_TOLERANCE_S or values[-1] >= t1 - TIME_TOLERANCE_S
            ):
                raise DataError(f"channel {cid!r}: event times must lie in [{t0}, {t1})")
            if np.any(np.diff(values) <= 0):
                raise DataError(f"channel {cid!r}: event times must be increasing")
            out[cid] = Block(values, valid, -1)
            continue
        k0, k1 = grid_range(t0, t1, cast(float, ch.rate_hz))  # a sampled channel
        if values.size != k1 - k0:
            raise DataError(
                f"channel {cid!r}: expected {k1 - k0} samples at {ch.rate_hz:g} Hz "
                f"in [{t0}, {t1}), got {values.size}"
            )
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
    valid = pa.array(
        [None if batch.blocks[c].valid is None else batch.blocks[c].valid for c in ids],
        type=pa.list_(pa.bool_()),
    )
    meta = {
        "vehicle_id": batch.vehicle_id,
        "seq": str(batch.seq),
        "t_start_s": repr(batch.t_start_s),
        "t_end_s": repr(batch.t_end_s),
    }
    table = pa.table(
        {"channel": pa.array(ids, type=pa.string()), "values": values, "valid": valid}
    ).replace_schema_metadata(meta)
    sink = io.BytesIO()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue()


def batch_from_arrow(
    data: bytes, layout: Layout | None = None, *, max_decoded_bytes: int = MAX_DECODED_BYTES
) -> Batch:
    """Decode and validate the Arrow IPC form of :func:`batch_to_arrow`.

    The body comes from a client, so it is inspected before anything is decoded: exactly one
    schema and one record batch (no dictionary batches), the columns' types, at most
    :data:`MAX_BATCH_CHANNELS` rows, every buffer inside the body, and the size the buffers
    take once decompressed (their lengths are stated up front: the record batch's metadata and
    each compressed buffer's length prefix) at most ``max_decoded_bytes``. A few kilobytes of
    zstd cannot unpack to gigabytes.

    Raises
    ------
    SizeLimitError
        The record batch would decode to more than ``max_decoded_bytes`` bytes.
    DataError
        Anything else malformed: not an Arrow stream, other messages, wrong column types,
        metadata missing or not numbers, or batch-level problems (:func:`validate`).
    """
    import pyarrow as pa

    try:
        schema, rb = _read_arrow_batch(data, max_decoded_bytes)
        meta = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items()}
        for key in ("vehicle_id", "seq", "t_start_s", "t_end_s"):
            if key not in meta:
                raise DataError(f"Arrow batch metadata {key!r} is missing")
        if not _SEQ_TEXT.fullmatch(meta["seq"]):
            raise DataError(
                f"Arrow batch metadata 'seq' must be a decimal integer in [0, "
                f"{MAX_SEQ}], was {meta['seq'][:40]!r}"
            )
        seq = int(meta["seq"])
        times = []
        for key in ("t_start_s", "t_end_s"):
            try:
                times.append(float(meta[key]))
            except ValueError:
                raise DataError(
                    f"Arrow batch metadata {key!r} must be a number, was {meta[key][:40]!r}"
                ) from None
        ids = rb.column("channel").to_pylist()
        values = rb.column("values")
        valid = rb.column("valid") if "valid" in schema.names else None
        blocks = {}
        for i, cid in enumerate(ids):
            if cid in blocks:
                raise DataError(f"Arrow batch: channel {cid!r} appears more than once")
            v = (
                values[i].values.to_numpy(zero_copy_only=False)
                if values[i].is_valid
                else np.zeros(0)
            )
            m = None
            if valid is not None and valid[i].is_valid:
                mask = valid[i].values
                if mask.null_count:
                    raise DataError(f"channel {cid!r}: valid holds nulls; it must be booleans")
                m = np.asarray(mask.to_numpy(zero_copy_only=False), dtype=bool)
            blocks[cid] = Block(np.asarray(v, dtype=float), m)
    except DataError:
        raise
    except (
        pa.ArrowException,
        OSError,
        ValueError,
        TypeError,
        KeyError,
        IndexError,
        OverflowError,
    ) as exc:
        raise DataError(f"malformed Arrow IPC batch: {exc}") from None
    return validate(
        Batch(meta["vehicle_id"], seq, times[0], times[1], blocks), layout or default_layout()
    )


_ARROW_COLUMNS = {"channel": "string", "values": "list<double>", "valid": "list<bool>"}
_IPC_RECORD_BATCH = 3  # MessageHeader union tag of a RecordBatch (Arrow format, Message.fbs)
_IPC_MAX_NODES = 64
_IPC_MAX_BUFFERS = 256


def _read_arrow_batch(data: bytes, max_decoded_bytes: int):
    """(schema, record batch) of a one-batch IPC stream, checked before decompressing."""
    import pyarrow as pa

    reader = pa.ipc.MessageReader.open_stream(pa.py_buffer(data))
    messages = []
    for _ in range(3):  # a third message is one too many; no need to read further
        try:
            messages.append(reader.read_next_message())
        except StopIteration:
            break
    kinds = [m.type for m in messages]
    if kinds != ["schema", "record batch"]:
        raise DataError(
            f"an Arrow batch must be one schema and one record batch, found "
            f"{kinds[:3] if kinds else 'no messages'}"
        )
    schema = pa.ipc.read_schema(messages[0])
    for name, check in (
        ("channel", pa.types.is_string),
        ("values", pa.types.is_list),
        ("valid", pa.types.is_list),
    ):
        if name not in schema.names:
            if name == "valid":
                continue
            raise DataError(f"Arrow batch column {name!r} is missing")
        if schema.names.count(name) > 1:
            raise DataError(f"Arrow batch column {name!r} appears more than once")
        kind = schema.field(name).type
        if not check(kind):
            raise DataError(
                f"Arrow batch column {name!r} must be {_ARROW_COLUMNS[name]}, is {kind}"
            )
    if not pa.types.is_floating(schema.field("values").type.value_type):
        raise DataError(
            f"Arrow batch column 'values' must hold floats, holds "
            f"{schema.field('values').type.value_type}"
        )
    if "valid" in schema.names and not pa.types.is_boolean(schema.field("valid").type.value_type):
        raise DataError(
            f"Arrow batch column 'valid' must hold booleans, holds "
            f"{schema.field('valid').type.value_type}"
        )
    rows, decoded = _record_batch_extent(messages[1], max_decoded_bytes)
    if rows > MAX_BATCH_CHANNELS:
        raise DataError(
            f"an Arrow batch may have at most {MAX_BATCH_CHANNELS} rows (channels), has {rows}"
        )
    if decoded > max_decoded_bytes:
        raise SizeLimitError(
            f"the Arrow batch would decode to {decoded} bytes, more than the "
            f"limit of {max_decoded_bytes} bytes (max_decoded_bytes)"
        )
    rb = pa.ipc.read_record_batch(messages[1], schema)
    rb.validate(full=True)  # offsets and lengths inside their buffers before any read
    return schema, rb


def _record_batch_extent(message, max_decoded_bytes: int) -> tuple[int, int]:
    """(rows, bytes once decompressed) of an IPC record-batch message, from its FlatBuffers
    metadata and the compressed buffers' length prefixes, without decompressing anything."""
    meta = message.metadata.to_pybytes()
    body = memoryview(message.body) if message.body is not None else memoryview(b"")
    root = _Flat(meta, _fb_read("<I", meta, 0))
    if root.scalar(1, "<B", 0) != _IPC_RECORD_BATCH:
        raise DataError("malformed Arrow IPC batch: the record batch message has another header")
    rb = root.table(2)
    if rb is None:
        raise DataError("malformed Arrow IPC batch: the record batch message has no header")
    rows = rb.scalar(0, "<q", 0)
    nodes = rb.structs(1, "<qq", _IPC_MAX_NODES)
    buffers = rb.structs(2, "<qq", _IPC_MAX_BUFFERS)
    compressed = rb.table(3) is not None
    # No column of ours can hold more elements than its decoded data has bits.
    max_elements = 8 * max_decoded_bytes + 8
    if not 0 <= rows <= max_elements or any(
        not 0 <= n <= max_elements or not 0 <= z <= n for n, z in nodes
    ):
        raise DataError("malformed Arrow IPC batch: implausible row or element counts")
    total = 0
    for offset, length in buffers:
        if offset < 0 or length < 0 or offset + length > len(body):
            raise DataError(
                f"malformed Arrow IPC batch: a buffer ({offset}, {length}) lies "
                f"outside the {len(body)}-byte message body"
            )
        if compressed and length:
            if length < 8:
                raise DataError("malformed Arrow IPC batch: a compressed buffer has no length")
            n = int.from_bytes(body[offset : offset + 8], "little", signed=True)
            if n < -1:
                raise DataError(
                    f"malformed Arrow IPC batch: a compressed buffer states a length of {n} bytes"
                )
            total += length - 8 if n == -1 else n  # -1: stored uncompressed
        else:
            total += length
    return rows, total


def _fb_read(fmt: str, buf: bytes, pos: int):
    size = struct.calcsize(fmt)
    if not 0 <= pos <= len(buf) - size:
        raise DataError("malformed Arrow IPC batch: message metadata points outside itself")
    return struct.unpack_from(fmt, buf, pos)[0]


class _Flat:
    """One FlatBuffers table of an Arrow message's metadata, read with bounds checks (the
    metadata comes from the client; pyarrow exposes it only as bytes)."""

    __slots__ = ("buf", "nfields", "pos", "vtable")

    def __init__(self, buf: bytes, pos: int) -> None:
        self.buf, self.pos = buf, pos
        self.vtable = pos - _fb_read("<i", buf, pos)
        size = _fb_read("<H", buf, self.vtable)
        if size < 4 or size % 2:
            raise DataError("malformed Arrow IPC batch: bad metadata table")
        self.nfields = (size - 4) // 2

    def _field(self, i: int) -> int:
        return _fb_read("<H", self.buf, self.vtable + 4 + 2 * i) if i < self.nfields else 0

    def scalar(self, i: int, fmt: str, default):
        off = self._field(i)
        return default if off == 0 else _fb_read(fmt, self.buf, self.pos + off)

    def table(self, i: int) -> _Flat | None:
        off = self._field(i)
        if off == 0:
            return None
        at = self.pos + off
        return _Flat(self.buf, at + _fb_read("<I", self.buf, at))

    def structs(self, i: int, fmt: str, limit: int) -> list[tuple]:
        off = self._field(i)
        if off == 0:
            return []
        at = self.pos + off
        vec = at + _fb_read("<I", self.buf, at)
        n = _fb_read("<I", self.buf, vec)
        size = struct.calcsize(fmt)
        if n > limit or vec + 4 + n * size > len(self.buf):
            raise DataError(
                f"malformed Arrow IPC batch: {n} metadata entries where at most {limit} fit"
            )
        return list(struct.iter_unpack(fmt, self.buf[vec + 4 : vec + 4 + n * size]))


def concatenate(batches: Iterable[Batch], layout: Layout | None = None) -> Batch:
    """Join consecutive batches of one vehicle into one (for tests and replays)."""
    batches = list(batches)
    if not batches:
        raise DataError("nothing to concatenate")
    layout = layout or default_layout()
    for a, b in zip(batches, batches[1:], strict=False):
        if runs_backwards(a.t_end_s, b.t_start_s) or leaves_gap(a.t_end_s, b.t_start_s):
            raise DataError(
                f"batches {a.seq} and {b.seq} do not tile: {a.t_end_s} != {b.t_start_s}"
            )
    ids = []
    for b in batches:
        ids += [c for c in b.blocks if c not in ids]
    blocks = {}
    for cid in ids:
        parts = [b.blocks[cid] for b in batches if cid in b.blocks]
        values = np.concatenate([p.values for p in parts])
        if any(p.valid is not None for p in parts):
            valid = np.concatenate(
                [p.valid if p.valid is not None else np.ones(p.values.size, bool) for p in parts]
            )
        else:
            valid = None
        blocks[cid] = Block(values, valid)
    return validate(
        Batch(
            batches[0].vehicle_id, batches[0].seq, batches[0].t_start_s, batches[-1].t_end_s, blocks
        ),
        layout,
    )
