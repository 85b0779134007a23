"""Ingest: ``POST /v1/vehicles/{vehicle_id}/batches`` (JSON or Arrow IPC) and a WebSocket stream.

Both take the batch contract of :mod:`articulation.batches` and end in
:meth:`articulation.service.fleet.Fleet.ingest`, run in the thread pool. Re-sending an accepted
sequence number is answered with ``status: "duplicate"`` and changes nothing, so a client can
retry blindly; the WebSocket answers every message with the same acknowledgement body (or an
error body) and stays open after a rejected batch.
"""

from __future__ import annotations

import pydantic
from fastapi import APIRouter, Request, WebSocket, WebSocketException, status
from starlette.concurrency import run_in_threadpool

from articulation.errors import ArticulationError
from articulation.service.auth import authenticate, require_ingest
from articulation.service.codec import JSON_MEDIA_TYPE, decode_arrow, decode_batch, decode_json
from articulation.service.deps import (
    CountersDep,
    FleetDep,
    IngestPrincipal,
    SettingsDep,
    StoreDep,
    VehicleIdPath,
)
from articulation.service.fleet import Fleet, IngestOutcome
from articulation.service.problems import PayloadTooLargeError, ServiceError, http_status_of
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.schemas import ARROW_MEDIA_TYPE, GapOut, IngestAck

router = APIRouter(prefix="/v1", tags=["ingest"])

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
    gap = None if o.gap is None else GapOut(first_seq=o.gap[0], last_seq=o.gap[1],
                                            after_t_end_s=o.gap[2], before_t_start_s=o.gap[3])
    return IngestAck(vehicle_id=o.vehicle_id, seq=o.seq, status=o.status, samples=o.samples,
                     samples_processed=o.samples_processed, t_start_s=o.t_start_s,
                     t_end_s=o.t_end_s, last_seq=o.last_seq, gap=gap,
                     journal_entries=o.journal_entries)


def _decode_and_ingest(fleet: Fleet, vehicle_id: str, body: bytes,
                       content_type: str | None) -> IngestOutcome:
    fleet.slot(vehicle_id)  # unknown vehicle: 404 before spending time on the body
    return fleet.ingest(vehicle_id, decode_batch(body, content_type, fleet.layout))


@router.post(
    "/vehicles/{vehicle_id}/batches",
    summary="Ingest one batch (JSON or Arrow IPC); idempotent per sequence number",
    responses=error_responses(*AUTH_ERRORS, 400, 404, 409, 413, 415),
    openapi_extra=_BODY_DOC,
)
async def post_batch(vehicle_id: VehicleIdPath, _: IngestPrincipal, request: Request,
                     fleet: FleetDep, counters: CountersDep) -> IngestAck:
    body = await request.body()
    outcome = await run_in_threadpool(_decode_and_ingest, fleet, vehicle_id, body,
                                      request.headers.get("content-type"))
    counters.count(f"batches_{outcome.status}")
    return ack(outcome)


@router.websocket("/vehicles/{vehicle_id}/stream")
async def stream(websocket: WebSocket, vehicle_id: VehicleIdPath, store: StoreDep,
                 fleet: FleetDep, settings: SettingsDep, counters: CountersDep) -> None:
    """Continuous feed: each binary message is an Arrow IPC batch, each text message a JSON
    batch; each is answered with an :class:`IngestAck` or an ``ErrorBody`` plus ``status``.

    Authentication is the ``Authorization: Bearer`` header of the upgrade request; a missing or
    wrong token, a wrong role or vehicle, or an unknown vehicle close the socket with 1008
    before it is accepted.
    """
    auth = websocket.headers.get("authorization", "")
    token = auth[7:].strip() if auth[:7].lower() == "bearer " else None
    try:
        require_ingest(authenticate(store, token), vehicle_id)
        await run_in_threadpool(fleet.slot, vehicle_id)
    except ServiceError as exc:
        counters.reject(exc.code)
        raise WebSocketException(code=status.WS_1008_POLICY_VIOLATION,
                                 reason=str(exc)[:120]) from None
    await websocket.accept()
    limit = settings.max_body_bytes
    while True:
        msg = await websocket.receive()
        if msg["type"] == "websocket.disconnect":
            return
        data, text = msg.get("bytes"), msg.get("text")
        try:
            size = len(data) if data is not None else len((text or "").encode())
            if size > limit:
                raise PayloadTooLargeError(f"message of {size} bytes exceeds the limit of "
                                           f"{limit} bytes")
            if data is not None:
                outcome = await run_in_threadpool(
                    lambda d=data: fleet.ingest(vehicle_id, decode_arrow(d, fleet.layout)))
            else:
                outcome = await run_in_threadpool(
                    lambda t=text: fleet.ingest(vehicle_id, decode_json(t or "", fleet.layout)))
        except pydantic.ValidationError as exc:
            counters.reject("validation_error")
            first = exc.errors(include_input=False)[0]
            where = ".".join(str(x) for x in first["loc"])
            await websocket.send_json({"status": 422, "error": "validation_error",
                                       "detail": f"{where}: {first['msg']}"})
            continue
        except ArticulationError as exc:
            code_status, code = http_status_of(exc)
            counters.reject(code)
            await websocket.send_json({"status": code_status, "error": code, "detail": str(exc)})
            continue
        counters.count(f"batches_{outcome.status}")
        await websocket.send_text(ack(outcome).model_dump_json())
