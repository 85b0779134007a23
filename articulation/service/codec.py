"""Request bodies to validated batches: strict JSON and Arrow IPC decoding (no FastAPI here).

Both encodings end in :func:`articulation.batches.validate`, which checks the batch whole
against the layout (the sequence-number bound included: one set of checks for both codecs).

JSON is held to :class:`~articulation.service.schemas.BatchIn` in strict mode with pydantic's
own parser (no ``false`` or ``"1.5"`` as numbers, no NaN/Infinity/1e400), but not in one piece:
pydantic turns a body of 8 M numbers into a JSON tree and 8 M Python floats first (measured:
+640 MB for a 16 MB body). :func:`decode_json` instead

1. finds the top-level arrays (``bytes.find`` over each array, a short walk over the keys
   outside them; strings are skipped whole),
2. validates the body with every array emptied (a few KB) against ``BatchIn``,
3. parses each ``values`` / ``valid`` array in chunks of about 256 KiB (:data:`CHUNK_BYTES`)
   with a strict pydantic adapter of the same element type, into a preallocated numpy
   array; an element error keeps its pydantic location (``channels.<id>.values.<index>``),
   a syntax error its line and column in the body (the earliest one wins, as in pydantic's
   single parse).

Peak memory is the body, the decoded arrays and one chunk's Python list (+100 MB for 16 MB of
zeros, against +640 MB); the time is pydantic's. Duplicate keys, which pydantic resolves
silently (the last wins), are refused. An array holding strings, arrays or objects (no batch
has one) larger than a chunk is reported by its first such element only.

Arrow goes through :func:`articulation.batches.batch_from_arrow`, which checks the stream's
messages, column types and decoded size before decompressing anything.
"""

from __future__ import annotations

import bisect
import json
import re
from dataclasses import dataclass
from typing import cast

import numpy as np
from pydantic import ConfigDict, FiniteFloat, TypeAdapter, ValidationError
from pydantic_core import ErrorDetails, InitErrorDetails

from articulation.batches import (
    MAX_BATCH_SAMPLES,
    MAX_DECODED_BYTES,
    Batch,
    Block,
    batch_from_arrow,
    validate,
)
from articulation.errors import DataError, ParameterError, SizeLimitError
from articulation.layout import Layout
from articulation.service.problems import UnsupportedMediaTypeError
from articulation.service.schemas import ARROW_MEDIA_TYPE, BatchIn

__all__ = [
    "CHUNK_BYTES",
    "JSON_MEDIA_TYPE",
    "MAX_JSON_TOKENS",
    "decode_arrow",
    "decode_batch",
    "decode_json",
    "media_type",
]

JSON_MEDIA_TYPE = "application/json"
#: Most quotes, brackets, braces and backslashes a JSON batch may contain. A batch of the
#: largest allowed size (1000 channels) needs about 11 000; beyond this the body cannot be a
#: batch, and walking it in Python would cost time.
MAX_JSON_TOKENS = 65_536
#: Bytes of an array :func:`decode_json` parses at once by default (256 KiB: a list of at most
#: 128 k Python floats at a time). The decoded batch does not depend on it.
CHUNK_BYTES = 1 << 18
_STRUCTURAL = re.compile(rb'["\\[\]{]')
_STRING = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"', re.DOTALL)
_QUOTE, _OPEN, _CLOSE, _BRACE = b'"[]{'
_NON_WS = re.compile(rb"[^ \t\n\r]")
_POSITION = re.compile(r"line (\d+) column (\d+)")
# The element types of BlockIn.values and BlockIn.valid, strict as BatchIn is.
_STRICT = ConfigDict(strict=True)
_ELEMENTS: dict[str, tuple[TypeAdapter, type | None, int]] = {
    "values": (TypeAdapter(list[FiniteFloat], config=_STRICT), float, 8),
    "valid": (TypeAdapter(list[bool], config=_STRICT), bool, 1),
    "any": (TypeAdapter(list), None, 0),
}  # syntax only, for error reports
# What stands in for a string, array or object found inside an array: an element of the same
# kind, so the adapter reports pydantic's own error for it without parsing the rest.
_STAND_IN = {_QUOTE: b'""', _OPEN: b"[]", _BRACE: b"{}"}


def media_type(content_type: str | None) -> str:
    """The bare, lower-case media type of a ``Content-Type`` header ('' if absent)."""
    return (content_type or "").split(";", 1)[0].strip().lower()


@dataclass(frozen=True, slots=True)
class _Span:
    """A top-level JSON array: offsets of its ``[`` and matching ``]`` (the body's length if
    it is not closed) and of the first string, array or object inside it (-1 if none)."""

    start: int
    end: int
    nested: int


def _top_level_arrays(body: bytes) -> list[_Span]:
    """Every array not inside another one, found without parsing: a clean array (no string,
    array or object inside) costs a few ``bytes.find`` calls, whatever its length."""
    spans: list[_Span] = []
    pos, tokens = 0, 0
    while True:
        m = _STRUCTURAL.search(body, pos)
        if m is None:
            return spans
        tokens += 1
        if tokens > MAX_JSON_TOKENS:
            raise _too_many_tokens()
        p = m.start()
        c = body[p]
        if c == _QUOTE:
            end = _STRING.match(body, p)
            if end is None:
                return spans  # unterminated string: pydantic reports it
            pos = end.end()
        elif c == _OPEN:
            close = body.find(b"]", p + 1)
            if (
                close >= 0
                and body.find(b'"', p + 1, close) < 0
                and body.find(b"[", p + 1, close) < 0
                and body.find(b"{", p + 1, close) < 0
            ):
                spans.append(_Span(p, close, -1))
            else:
                span, tokens = _nested_array(body, p, tokens)
                spans.append(span)
            pos = spans[-1].end + 1
        elif c == _CLOSE:
            return spans  # a stray ']': pydantic reports it, and stops parsing there
        else:
            pos = p + 1  # a brace or a backslash outside strings and arrays


def _nested_array(body: bytes, start: int, tokens: int) -> tuple[_Span, int]:
    """The span of an array holding strings, arrays or objects (none of which a batch has),
    and the token count so far."""
    depth, nested, pos = 0, -1, start
    while True:
        m = _STRUCTURAL.search(body, pos)
        if m is None:
            return _Span(start, len(body), nested), tokens  # not closed: pydantic says EOF
        tokens += 1
        if tokens > MAX_JSON_TOKENS:
            raise _too_many_tokens()
        p = m.start()
        c = body[p]
        pos = p + 1
        if c == _QUOTE:
            end = _STRING.match(body, p)
            if end is None:
                return _Span(start, len(body), nested if nested >= 0 else p), tokens
            pos = end.end()
        if depth and nested < 0 and c in (_QUOTE, _OPEN, _BRACE):
            nested = p
        if c == _OPEN:
            depth += 1
        elif c == _CLOSE:
            depth -= 1
            if depth == 0:
                return _Span(start, p, nested), tokens


def _too_many_tokens() -> DataError:
    return DataError(
        f"a JSON batch may contain at most {MAX_JSON_TOKENS} strings and "
        f"brackets outside its value lists; this body has more, so it cannot be "
        f"a batch"
    )


def _no_duplicate_keys(pairs):
    out = {}
    for key, value in pairs:
        if key in out:
            raise DataError(f"duplicate key {key!r} in a JSON object of the batch")
        out[key] = value
    return out


def _array_fields(body: bytes, spans: list[_Span], m: BatchIn) -> list[tuple[_Span, tuple]]:
    """(span, pydantic location) of every values / valid array, in document order."""
    parts, prev = [], 0
    for i, s in enumerate(spans):
        parts += [body[prev : s.start], b"[%d]" % i]
        prev = s.end + 1
    parts.append(body[prev:])
    # The skeleton passed BatchIn, so this small document is plain JSON of the same shape.
    tree = json.loads(b"".join(parts), object_pairs_hook=_no_duplicate_keys)
    out = []
    for cid, block in m.channels.items():
        node = tree["channels"][cid]
        out.append((spans[node["values"][0]], ("channels", cid, "values")))
        if block.valid is not None:
            out.append((spans[node["valid"][0]], ("channels", cid, "valid")))
    if len(out) != len(spans):
        raise DataError("a JSON batch holds arrays only as channel values and valid lists")
    return sorted(out, key=lambda sl: sl[0].start)


def _elements(body: bytes, s: _Span) -> int:
    """Number of elements of an array without strings or sub-arrays (0 if blank)."""
    if _NON_WS.search(body, s.start + 1, s.end) is None:
        return 0
    return body.count(b",", s.start + 1, s.end) + 1


def _skeleton(body: bytes, spans: list[_Span]) -> tuple[bytes, list[tuple[int, int]]]:
    """The body with every array emptied (``[]``; an unclosed one stays unclosed), and the
    marks ``(skeleton offset, body offset)`` where each kept piece starts."""
    parts, marks, prev, at = [], [], 0, 0
    for s in spans:
        piece = body[prev : s.start + 1]
        marks.append((at, prev))
        parts.append(piece)
        at += len(piece)
        if s.end < len(body):
            marks.append((at, s.end))
            parts.append(b"]")
            at += 1
            prev = s.end + 1
        else:
            prev = len(body)
    marks.append((at, prev))
    parts.append(body[prev:])
    return b"".join(parts), marks


def _index(text: bytes, line: int, col: int) -> int:
    """Byte offset of pydantic's (jiter's) 1-based line and column: a newline belongs to the
    line it ends, at column 0 of the next one."""
    pos, remaining = -1, line - 1
    while remaining > 0:
        block = min(pos + 1 + 65536, len(text))  # count in blocks: a body may have 8 M lines
        n = text.count(b"\n", pos + 1, block)
        if n >= remaining or block == len(text):
            for _ in range(min(n, remaining)):
                pos = text.index(b"\n", pos + 1)
            break
        remaining -= n
        pos = block - 1
    return pos + col if line > 1 else col - 1


def _line_col(text: bytes, index: int) -> tuple[int, int]:
    """The inverse of :func:`_index`."""
    return text.count(b"\n", 0, index + 1) + 1, index - text.rfind(b"\n", 0, index + 1)


def _json_invalid(body: bytes, err: ErrorDetails, to_body) -> tuple[int, InitErrorDetails]:
    """(body offset, error) of a json_invalid error of a derived document, its position moved
    to the body by ``to_body`` (document offset -> body offset)."""
    text = err["ctx"]["error"]
    m = _POSITION.search(text)
    if m is None:
        return len(body), {"type": "json_invalid", "loc": (), "input": "", "ctx": {"error": text}}
    off = min(max(to_body(int(m.group(1)), int(m.group(2))), 0), len(body))
    line, col = _line_col(body, off)
    text = f"{text[: m.start()]}line {line} column {col}{text[m.end() :]}"
    return off, {"type": "json_invalid", "loc": (), "input": "", "ctx": {"error": text}}


def _syntax_error(
    body: bytes, base: int, doc: bytes, err: ErrorDetails
) -> tuple[int, InitErrorDetails]:
    """A json_invalid error of a chunk document; ``base`` is the body offset the chunk's
    leading ``[`` stands for."""
    return _json_invalid(body, err, lambda line, col: base + _index(doc, line, col))


def _parse_array(
    body: bytes,
    s: _Span,
    field: str,
    loc: tuple,
    errors: list[InitErrorDetails],
    chunk_bytes: int,
) -> tuple[np.ndarray | None, tuple[int, InitErrorDetails] | None]:
    """Decode one array in chunks of about ``chunk_bytes``: (values, None), or (None, first
    syntax error as ``(offset, error)``), or (None, None) with element errors appended to
    ``errors`` under their pydantic locations. ``field`` "any" only checks the syntax."""
    adapter, dtype, _ = _ELEMENTS[field]
    if s.nested < 0:
        end, tail = s.end, b""
        # Never split at the last comma: the last chunk then shows a trailing comma.
        last = body.rfind(b",", s.start + 1, end)
    elif s.end - s.start <= chunk_bytes:
        end, tail, last = s.end, b"", -1  # small: parsed whole, strings and all
    else:
        # Large, and holding strings (which may hold commas): only up to the first one.
        end, tail = s.nested, _STAND_IN[body[s.nested]]
        last = body.rfind(b",", s.start + 1, end)
    # Several chunks fill one preallocated array; a single chunk's list becomes it.
    many = end - s.start > chunk_bytes and s.nested < 0 and dtype is not None
    out = np.empty(_elements(body, s), dtype=dtype) if many else None
    view = memoryview(body)
    pos, k, failed = s.start + 1, 0, False
    while True:
        cut = body.find(b",", min(pos + chunk_bytes, end), end)
        final = cut < 0 or cut >= last
        if final:
            cut = end
        if final and pos == s.start + 1 and not tail and s.end < len(body):
            doc = body[s.start : s.end + 1]  # the whole array is the document
        else:
            # An array the body never closes is not closed here either: pydantic's EOF.
            close = b"]" if not final or s.end < len(body) else b""
            doc = b"".join((b"[", view[pos:cut], tail if final else b"", close))
        try:
            got = adapter.validate_json(doc)
            if many:
                cast(np.ndarray, out)[k : k + len(got)] = got
            elif dtype is not None and not failed and s.nested < 0:
                out = np.array(got, dtype=dtype)
            k += len(got)
        except ValidationError as exc:
            for e in exc.errors(include_input=False):
                if e["type"] == "json_invalid":
                    return None, _syntax_error(body, pos - 1, doc, e)
                if len(errors) < 100:
                    index = cast(int, e["loc"][0])  # the element's index in the chunk
                    err: InitErrorDetails = {
                        "type": e["type"],
                        "loc": (*loc, k + index, *e["loc"][1:]),
                        "input": "",
                    }
                    if "ctx" in e:
                        err["ctx"] = e["ctx"]
                    errors.append(err)
            k += body.count(b",", pos, cut) + 1
            out, failed = None, True
        if final:
            break
        pos = cut + 1
    if s.nested >= 0 and dtype is not None and not failed:
        # Cannot happen (the stand-in is never a number or a boolean); refuse all the same.
        raise DataError(f"{'.'.join(map(str, loc))}: holds a string, array or object")
    return (None if failed else out), None


def _first_syntax_error(
    body: bytes,
    spans: list[_Span],
    skeleton: bytes,
    marks,
    exc: ValidationError,
    chunk_bytes: int,
) -> ValidationError:
    """The error pydantic would have raised for the whole body: the earliest syntax error,
    inside an array or in the rest (``exc``, from the skeleton, moved to its place in the
    body), else ``exc`` itself."""
    first = exc.errors(include_input=False)[0]
    before, error = len(body) + 1, None
    if first["type"] == "json_invalid":

        def to_body(line: int, col: int) -> int:
            if first["ctx"]["error"].startswith("EOF"):
                return len(body) - 1  # where pydantic puts the end of the body
            at = _index(skeleton, line, col)
            k = bisect.bisect_right(marks, (at, len(body) + 1)) - 1
            return marks[k][1] + at - marks[k][0]

        before, error = _json_invalid(body, first, to_body)
    for s in spans:
        if s.start >= before:
            break
        _, syntax = _parse_array(body, s, "any", (), [], chunk_bytes)
        if syntax is not None and syntax[0] <= before:  # a tie: the emptied array's EOF
            return ValidationError.from_exception_data("BatchIn", [syntax[1]])
    if error is not None:
        return ValidationError.from_exception_data("BatchIn", [error])
    return exc


def decode_json(
    body: bytes | str,
    layout: Layout,
    *,
    max_decoded_bytes: int = MAX_DECODED_BYTES,
    chunk_bytes: int = CHUNK_BYTES,
) -> Batch:
    """Strict JSON body to a validated batch (method in the module docstring).

    Parameters
    ----------
    body : bytes or str
    layout : Layout
    max_decoded_bytes : int
        Most bytes the samples may decode to (8 per value, 1 per ``valid`` entry).
    chunk_bytes : int
        Bytes of an array parsed at once (>= 1): peak memory against per-chunk cost; the
        decoded batch does not depend on it.

    Raises
    ------
    ParameterError
        ``chunk_bytes`` is not an int >= 1.
    pydantic.ValidationError
        Malformed JSON, wrong types, non-finite numbers, missing or extra fields (each error
        has a location such as ``channels.angle.primary.values.3``; the first problem of an
        array holding a string, array or object is reported, not what follows it).
    SizeLimitError
        The samples would take more than ``max_decoded_bytes`` (8 bytes per value, 1 per
        ``valid`` entry).
    DataError
        Duplicate keys, a body with more than :data:`MAX_JSON_TOKENS` strings and brackets, or
        batch-level problems (:func:`articulation.batches.validate`).
    """
    if not (isinstance(chunk_bytes, int) and chunk_bytes >= 1):
        raise ParameterError(f"chunk_bytes must be an int >= 1, was {chunk_bytes!r}")
    if isinstance(body, str):
        body = body.encode("utf-8", "surrogatepass")  # invalid UTF-8 is pydantic's to refuse
    spans = _top_level_arrays(body)
    skeleton, marks = _skeleton(body, spans)
    try:
        m = BatchIn.model_validate_json(skeleton)
    except ValidationError as exc:
        raise _first_syntax_error(body, spans, skeleton, marks, exc, chunk_bytes) from None
    fields = _array_fields(body, spans, m)
    # Each element takes at least two bytes ("0,") and decodes to at most 8: count the
    # elements only when the bound allows more than the limit.
    if 4 * sum(s.end - s.start for s, _ in fields) > max_decoded_bytes:
        decoded = sum(
            _ELEMENTS[loc[-1]][2] * _elements(body, s) for s, loc in fields if s.nested < 0
        )
        if decoded > max_decoded_bytes:
            raise SizeLimitError(
                f"the JSON batch would decode to {decoded} bytes of samples, "
                f"more than the limit of {max_decoded_bytes} bytes "
                f"(max_decoded_bytes)"
            )
    errors: list[InitErrorDetails] = []
    arrays: dict[tuple, np.ndarray | None] = {}
    for s, loc in fields:
        n = _elements(body, s) if s.nested < 0 and s.end - s.start > 2 * MAX_BATCH_SAMPLES else 0
        if n > MAX_BATCH_SAMPLES:
            errors.append(
                {
                    "type": "too_long",
                    "loc": loc,
                    "input": "",
                    "ctx": {
                        "field_type": "List",
                        "max_length": MAX_BATCH_SAMPLES,
                        "actual_length": n,
                    },
                }
            )
            continue
        arrays[loc], syntax = _parse_array(body, s, loc[-1], loc, errors, chunk_bytes)
        if syntax is not None:  # like pydantic: a body that is not JSON gets only that error
            raise ValidationError.from_exception_data("BatchIn", [syntax[1]])
    if errors:
        raise ValidationError.from_exception_data("BatchIn", errors)
    blocks = {}
    for cid, b in m.channels.items():
        # no errors: every array was decoded
        blocks[cid] = Block(
            cast(np.ndarray, arrays[("channels", cid, "values")]),
            None if b.valid is None else arrays[("channels", cid, "valid")],
        )
    return validate(Batch(m.vehicle_id, m.seq, m.t_start_s, m.t_end_s, blocks), layout)


def decode_arrow(
    body: bytes, layout: Layout, *, max_decoded_bytes: int = MAX_DECODED_BYTES
) -> Batch:
    """Arrow IPC stream body (:func:`articulation.batches.batch_to_arrow`) to a validated batch.

    Raises
    ------
    SizeLimitError
        The record batch would decode to more than ``max_decoded_bytes``.
    DataError
        Not a one-batch Arrow stream, columns of the wrong type, or batch-level problems.
    """
    return batch_from_arrow(body, layout, max_decoded_bytes=max_decoded_bytes)


def decode_batch(
    body: bytes,
    content_type: str | None,
    layout: Layout,
    *,
    max_decoded_bytes: int = MAX_DECODED_BYTES,
) -> Batch:
    """Decode by ``Content-Type``: ``application/json`` or the Arrow IPC stream type.

    Raises
    ------
    UnsupportedMediaTypeError
        Any other (or no) content type.
    """
    kind = media_type(content_type)
    if kind == JSON_MEDIA_TYPE:
        return decode_json(body, layout, max_decoded_bytes=max_decoded_bytes)
    if kind == ARROW_MEDIA_TYPE:
        return decode_arrow(body, layout, max_decoded_bytes=max_decoded_bytes)
    raise UnsupportedMediaTypeError(
        f"Content-Type must be {JSON_MEDIA_TYPE!r} or {ARROW_MEDIA_TYPE!r}, was {content_type!r}"
    )
