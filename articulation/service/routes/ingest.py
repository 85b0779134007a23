"""Ingest: ``POST /v1/vehicles/{vehicle_id}/batches`` (JSON or Arrow IPC) and a WebSocket stream.

Both take the batch contract of :mod:`articulation.batches` and end in
:meth:`articulation.service.fleet.Fleet.ingest`, run in the thread pool. Re-sending an accepted
sequence number is answered with ``status: "duplicate"`` and changes nothing, so a client can
retry blindly; the WebSocket answers every message with the same acknowledgement body (or an
error body) and stays open after a rejected batch.

Decoding and processing hold one of ``Settings.max_concurrent_decodes`` slots
(:mod:`articulation.service.limits`): a batch that waits longer than ``decode_wait_s`` for one
gets a 503 with ``Retry-After``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from typing import Any

import pydantic
from fastapi import APIRouter, Request, WebSocket, status
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from articulation.errors import ArticulationError
from articulation.service.auth import authenticate, require_ingest
from articulation.service.codec import JSON_MEDIA_TYPE, decode_arrow, decode_batch, decode_json
from articulation.service.config import Settings
from articulation.service.deps import (
    CountersDep,
    FleetDep,
    IngestPrincipal,
    SettingsDep,
    StoreDep,
    VehicleIdPath,
)
from articulation.service.fleet import Fleet, IngestOutcome
from articulation.service.limits import DecodeBusyError, decode_slots
from articulation.service.problems import PayloadTooLargeError, ServiceError, http_status_of
from articulation.service.responses import error_response
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.schemas import ARROW_MEDIA_TYPE, GapOut, IngestAck

router = APIRouter(prefix="/v1", tags=["ingest"])
log = logging.getLogger("articulation.service")
#: Longest close reason a WebSocket close frame carries, bytes (RFC 6455: 125 minus the code).
MAX_CLOSE_REASON_BYTES = 123

_BODY_DOC = {
    "requestBody": {
        "required": True,
        "description": "One batch: JSON (schema BatchIn) or Arrow IPC stream "
        "(articulation.batches.batch_to_arrow).",
        "content": {
            JSON_MEDIA_TYPE: {"schema": {"$ref": "#/components/schemas/BatchIn"}},
            ARROW_MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}},
        },
    }
}


def ack(o: IngestOutcome) -> IngestAck:
    """Response body of an ingest outcome."""
    gap = (
        None
        if o.gap is None
        else GapOut(
            first_seq=o.gap[0], last_seq=o.gap[1], after_t_end_s=o.gap[2], before_t_start_s=o.gap[3]
        )
    )
    return IngestAck(
        vehicle_id=o.vehicle_id,
        seq=o.seq,
        status=o.status,
        samples=o.samples,
        samples_processed=o.samples_processed,
        t_start_s=o.t_start_s,
        t_end_s=o.t_end_s,
        last_seq=o.last_seq,
        gap=gap,
        journal_entries=o.journal_entries,
    )


def _decode_and_ingest(
    fleet: Fleet, settings: Settings, vehicle_id: str, body: bytes, content_type: str | None
) -> IngestOutcome:
    fleet.slot(vehicle_id)  # unknown vehicle: 404 before spending time on the body
    batch = decode_batch(
        body, content_type, fleet.layout, max_decoded_bytes=settings.max_decoded_bytes
    )
    return fleet.ingest(vehicle_id, batch, max_seq_jump=settings.max_seq_jump)


@router.post(
    "/vehicles/{vehicle_id}/batches",
    summary="Ingest one batch (JSON or Arrow IPC); idempotent per sequence number",
    responses=error_responses(*AUTH_ERRORS, 400, 404, 409, 413, 415, 503),
    openapi_extra=_BODY_DOC,
)
async def post_batch(
    vehicle_id: VehicleIdPath,
    _: IngestPrincipal,
    request: Request,
    fleet: FleetDep,
    counters: CountersDep,
    settings: SettingsDep,
) -> IngestAck:
    body = await request.body()
    try:
        async with decode_slots(request.app.state, settings).slot():
            outcome = await run_in_threadpool(
                _decode_and_ingest,
                fleet,
                settings,
                vehicle_id,
                body,
                request.headers.get("content-type"),
            )
    except DecodeBusyError as exc:
        counters.reject(exc.code)
        # a Response is sent as it is (the annotation is the documented body, IngestAck)
        return error_response(
            exc.status,
            exc.code,
            str(exc),  # type: ignore[return-value]
            headers={"Retry-After": str(exc.retry_after_s)},
        )
    counters.count(f"batches_{outcome.status}")
    return ack(outcome)


def close_reason(text: str) -> str:
    """``text`` cut to what a close frame carries (whole UTF-8 characters)."""
    return text.encode()[:MAX_CLOSE_REASON_BYTES].decode(errors="ignore")


def _ingest_message(
    fleet: Fleet, settings: Settings, vehicle_id: str, data: bytes | None, text: str | None
) -> IngestOutcome:
    if data is not None:
        batch = decode_arrow(data, fleet.layout, max_decoded_bytes=settings.max_decoded_bytes)
    else:
        batch = decode_json(text or "", fleet.layout, max_decoded_bytes=settings.max_decoded_bytes)
    return fleet.ingest(vehicle_id, batch, max_seq_jump=settings.max_seq_jump)


@router.websocket("/vehicles/{vehicle_id}/stream")
async def stream(
    websocket: WebSocket,
    vehicle_id: VehicleIdPath,
    store: StoreDep,
    fleet: FleetDep,
    settings: SettingsDep,
    counters: CountersDep,
) -> None:
    """Continuous feed: each binary message is an Arrow IPC batch, each text message a JSON
    batch; each is answered with an :class:`IngestAck` or an ``ErrorBody`` plus ``status``
    (the HTTP status the same problem gets on ``POST .../batches``), and the socket stays open.

    Authentication is the ``Authorization: Bearer`` header of the upgrade request. A missing or
    wrong token, a wrong role or vehicle, or an unknown vehicle: the upgrade is accepted and the
    socket closed at once with 1008 (policy violation) and the reason, which a client sees
    (browsers show nothing of an HTTP 403 refusal). The token is checked again before every
    message: once it is revoked (or no longer covers the vehicle) the socket is closed with
    1008 and nothing more is ingested.
    """
    auth = websocket.headers.get("authorization", "")
    token = auth[7:].strip() if auth[:7].lower() == "bearer " else None
    try:
        require_ingest(authenticate(store, token), vehicle_id)
        await run_in_threadpool(fleet.slot, vehicle_id)
    except ServiceError as exc:
        counters.reject(exc.code)
        await websocket.accept()
        await websocket.close(code=status.WS_1008_POLICY_VIOLATION, reason=close_reason(str(exc)))
        return
    await websocket.accept()
    limit = settings.max_body_bytes
    slots = decode_slots(websocket.app.state, settings)
    try:
        while True:
            msg = await websocket.receive()
            if msg["type"] == "websocket.disconnect":
                return
            try:
                # One indexed SQLite lookup (tens of microseconds): cheap next to a batch.
                require_ingest(authenticate(store, token), vehicle_id)
            except ServiceError as exc:
                counters.reject(exc.code)
                await websocket.close(
                    code=status.WS_1008_POLICY_VIOLATION,
                    reason=close_reason(f"token no longer valid: {exc}"),
                )
                return
            await websocket.send_text(
                await _answer(msg, fleet, settings, vehicle_id, limit, slots, counters)
            )
    except WebSocketDisconnect:
        return


async def _answer(
    msg: Mapping[str, Any],
    fleet: Fleet,
    settings: Settings,
    vehicle_id: str,
    limit: int,
    slots,
    counters,
) -> str:
    """The acknowledgement or error body (JSON text) for one WebSocket message."""
    data, text = msg.get("bytes"), msg.get("text")
    try:
        size = len(data) if data is not None else len((text or "").encode())
        if size > limit:
            raise PayloadTooLargeError(
                f"message of {size} bytes exceeds the limit of {limit} bytes"
            )
        async with slots.slot():
            outcome = await run_in_threadpool(
                _ingest_message, fleet, settings, vehicle_id, data, text
            )
    except pydantic.ValidationError as exc:
        counters.reject("validation_error")
        first = exc.errors(include_input=False)[0]
        where = ".".join(str(x) for x in first["loc"])
        return json.dumps(
            {
                "status": 422,
                "error": "validation_error",
                "detail": f"{where}: {first['msg']}" if where else first["msg"],
            }
        )
    except ArticulationError as exc:
        code_status, code = http_status_of(exc)
        counters.reject(code)
        if code_status >= 500:
            log.error("internal error on the %s stream: %s", vehicle_id, exc, exc_info=exc)
        body = {"status": code_status, "error": code, "detail": str(exc)}
        if isinstance(exc, DecodeBusyError):
            body["retry_after_s"] = exc.retry_after_s
        return json.dumps(body)
    except Exception as exc:  # noqa: BLE001 - a bug must not drop the socket without a word
        counters.reject("internal_error")
        log.error("unhandled error on the %s stream", vehicle_id, exc_info=exc)
        return json.dumps(
            {
                "status": 500,
                "error": "internal_error",
                "detail": f"internal error ({type(exc).__name__})",
            }
        )
    counters.count(f"batches_{outcome.status}")
    return ack(outcome).model_dump_json()
