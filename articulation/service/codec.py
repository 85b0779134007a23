"""Request bodies to validated batches: strict JSON and Arrow IPC decoding (no FastAPI here).

Both encodings end in :func:`articulation.batches.validate`, which checks the batch whole
against the layout. The JSON path first goes through :class:`~articulation.service.schemas.
BatchIn` in strict mode with pydantic's own parser (``model_validate_json``, about twice as fast
as FastAPI's stdlib route, notes 2.5), because numpy alone would quietly turn ``false`` or
``"1.5"`` into numbers. The Arrow path checks the column types before decoding for the same
reason: a ``list<string>`` of digits must not pass as samples.
"""

from __future__ import annotations

import numpy as np

from articulation.batches import Batch, Block, batch_from_arrow, validate
from articulation.errors import DataError
from articulation.layout import Layout
from articulation.service.problems import UnsupportedMediaTypeError
from articulation.service.schemas import ARROW_MEDIA_TYPE, BatchIn

__all__ = ["JSON_MEDIA_TYPE", "decode_arrow", "decode_batch", "decode_json", "media_type"]

JSON_MEDIA_TYPE = "application/json"


def media_type(content_type: str | None) -> str:
    """The bare, lower-case media type of a ``Content-Type`` header ('' if absent)."""
    return (content_type or "").split(";", 1)[0].strip().lower()


def decode_json(body: bytes | str, layout: Layout) -> Batch:
    """Strict JSON body to a validated batch.

    Raises
    ------
    pydantic.ValidationError
        Malformed JSON, wrong types, non-finite numbers, missing or extra fields (each error
        has a location such as ``channels.angle.primary.values.3``).
    DataError
        Batch-level problems (:func:`articulation.batches.validate`).
    """
    m = BatchIn.model_validate_json(body)
    blocks = {cid: Block(np.asarray(b.values, dtype=float),
                         None if b.valid is None else np.asarray(b.valid, dtype=bool))
              for cid, b in m.channels.items()}
    return validate(Batch(m.vehicle_id, m.seq, m.t_start_s, m.t_end_s, blocks), layout)


def decode_arrow(body: bytes, layout: Layout) -> Batch:
    """Arrow IPC stream body (:func:`articulation.batches.batch_to_arrow`) to a validated batch.

    Raises
    ------
    DataError
        Not an Arrow stream, columns of the wrong type, or batch-level problems.
    """
    import pyarrow as pa

    try:
        schema = pa.ipc.open_stream(body).schema
    except (pa.ArrowException, ValueError, TypeError) as exc:
        raise DataError(f"malformed Arrow IPC batch: {exc}") from None
    expected = {"channel": pa.types.is_string, "values": pa.types.is_list,
                "valid": pa.types.is_list}
    for name, check in expected.items():
        if name in schema.names and not check(schema.field(name).type):
            raise DataError(f"Arrow batch column {name!r} has type {schema.field(name).type}")
    if "values" in schema.names and not pa.types.is_floating(schema.field("values").type
                                                             .value_type):
        raise DataError(f"Arrow batch column 'values' must hold floats, holds "
                        f"{schema.field('values').type.value_type}")
    if "valid" in schema.names and not pa.types.is_boolean(schema.field("valid").type
                                                           .value_type):
        raise DataError(f"Arrow batch column 'valid' must hold booleans, holds "
                        f"{schema.field('valid').type.value_type}")
    return batch_from_arrow(body, layout)


def decode_batch(body: bytes, content_type: str | None, layout: Layout) -> Batch:
    """Decode by ``Content-Type``: ``application/json`` or the Arrow IPC stream type.

    Raises
    ------
    UnsupportedMediaTypeError
        Any other (or no) content type.
    """
    kind = media_type(content_type)
    if kind == JSON_MEDIA_TYPE:
        return decode_json(body, layout)
    if kind == ARROW_MEDIA_TYPE:
        return decode_arrow(body, layout)
    raise UnsupportedMediaTypeError(
        f"Content-Type must be {JSON_MEDIA_TYPE!r} or {ARROW_MEDIA_TYPE!r}, was "
        f"{content_type!r}")
