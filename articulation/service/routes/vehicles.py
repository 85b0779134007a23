"""The fleet: list, summary, registration, one vehicle's ingest status and accepted batches,
and the maintainer's repair of a vehicle's sequence numbering (resync)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from articulation.batches import MAX_SEQ
from articulation.service.deps import (
    FleetDep,
    MaintainerPrincipal,
    ReaderPrincipal,
    SettingsDep,
    StatusReaderPrincipal,
    StoreDep,
    VehicleIdPath,
)
from articulation.service.problems import NotFoundError
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.schemas import (
    BatchesOut,
    BatchOut,
    FleetOut,
    FleetSummaryOut,
    GapOut,
    ResyncIn,
    ResyncOut,
    ResyncsOut,
    VehicleOut,
)
from articulation.service.store import BatchRecord, GapRecord, ResyncRecord, Store, VehicleRecord

router = APIRouter(prefix="/v1", tags=["vehicles"])
_STATE_ORDER = ("unknown", "ok", "warning", "action", "stop")


def worst_state(health: dict | None) -> str:
    """Most severe component state of a health document (``unknown`` if none is known)."""
    states = [c.get("state", "unknown") for c in (health or {}).get("components", {}).values()]
    ranks = [_STATE_ORDER.index(s) for s in states if s in _STATE_ORDER]
    return _STATE_ORDER[max(ranks)] if ranks else "unknown"


def vehicle_out(rec: VehicleRecord, health: dict | None) -> VehicleOut:
    return VehicleOut(
        vehicle_id=rec.vehicle_id,
        registered_unix_s=rec.created_unix_s,
        last_seq=rec.last_seq,
        first_t_start_s=rec.first_t_start_s,
        last_t_end_s=rec.last_t_end_s,
        n_batches=rec.n_batches,
        n_samples=rec.n_samples,
        n_samples_processed=rec.n_samples_processed,
        n_gaps=rec.n_gaps,
        n_missing_batches=rec.n_missing_batches,
        journal_entries=rec.journal_len,
        state=worst_state(health),
        emergency=bool((health or {}).get("emergency", False)),
    )


def known_vehicle(store: Store, vehicle_id: str) -> VehicleRecord:
    """The stored record, or NotFoundError naming the vehicle."""
    rec = store.vehicle(vehicle_id)
    if rec is None:
        raise NotFoundError(f"unknown vehicle {vehicle_id!r}")
    return rec


@router.get(
    "/vehicles", summary="Every registered vehicle", responses=error_responses(*AUTH_ERRORS)
)
def list_vehicles(_: ReaderPrincipal, store: StoreDep) -> FleetOut:
    health = store.latest_health_all()
    items = [vehicle_out(r, health.get(r.vehicle_id)) for r in store.vehicles()]
    return FleetOut(count=len(items), vehicles=items)


@router.get(
    "/fleet/summary",
    summary="Fleet totals and vehicles by worst state",
    responses=error_responses(*AUTH_ERRORS),
)
def fleet_summary(_: ReaderPrincipal, store: StoreDep) -> FleetSummaryOut:
    health = store.latest_health_all()
    by_state = dict.fromkeys(_STATE_ORDER, 0)
    for h in health.values():
        by_state[worst_state(h)] += 1
    emergency = sorted(v for v, h in health.items() if h.get("emergency"))
    return FleetSummaryOut(
        vehicles=len(health),
        by_state=by_state,
        emergency=emergency,
        **{k: v for k, v in store.totals().items() if k != "vehicles"},
    )


@router.put(
    "/vehicles/{vehicle_id}",
    summary="Register a vehicle (idempotent)",
    status_code=200,
    responses={
        201: {"model": VehicleOut, "description": "Registered now"},
        **error_responses(*AUTH_ERRORS),
    },
)
def register_vehicle(
    vehicle_id: VehicleIdPath,
    _: MaintainerPrincipal,
    fleet: FleetDep,
    store: StoreDep,
    response: Response,
) -> VehicleOut:
    if fleet.register(vehicle_id):
        response.status_code = 201
    return vehicle_out(known_vehicle(store, vehicle_id), store.latest_health(vehicle_id))


@router.get(
    "/vehicles/{vehicle_id}",
    summary="One vehicle: ingest counters and overall state",
    responses=error_responses(*AUTH_ERRORS, 404),
)
def get_vehicle(vehicle_id: VehicleIdPath, _: StatusReaderPrincipal, store: StoreDep) -> VehicleOut:
    return vehicle_out(known_vehicle(store, vehicle_id), store.latest_health(vehicle_id))


@router.get(
    "/vehicles/{vehicle_id}/batches",
    summary="Accepted batches from a sequence number on, and recorded gaps",
    responses=error_responses(*AUTH_ERRORS, 404),
)
def get_batches(
    vehicle_id: VehicleIdPath,
    _: StatusReaderPrincipal,
    store: StoreDep,
    from_seq: Annotated[int, Query(ge=0, le=MAX_SEQ)] = 0,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> BatchesOut:
    rec = known_vehicle(store, vehicle_id)
    return BatchesOut(
        vehicle_id=vehicle_id,
        last_seq=rec.last_seq,
        batches=[batch_out(b) for b in store.batches(vehicle_id, from_seq, limit)],
        gaps=[gap_out(g) for g in store.gaps(vehicle_id)],
    )


def batch_out(b: BatchRecord) -> BatchOut:
    return BatchOut(
        seq=b.seq,
        t_start_s=b.t_start_s,
        t_end_s=b.t_end_s,
        samples=b.samples,
        samples_processed=b.samples_processed,
        received_unix_s=b.received_unix_s,
    )


def gap_out(g: GapRecord) -> GapOut:
    return GapOut(
        first_seq=g.first_seq,
        last_seq=g.last_seq,
        after_t_end_s=g.after_t_end_s,
        before_t_start_s=g.before_t_start_s,
    )


# -- resync ------------------------------------------------------------------------------------


def resync_out(r: ResyncRecord) -> ResyncOut:
    return ResyncOut(
        resync_id=r.resync_id,
        vehicle_id=r.vehicle_id,
        resynced_unix_s=r.resynced_unix_s,
        who=r.who,
        reason=r.reason,
        previous_last_seq=r.previous_last_seq,
        last_seq=r.last_seq,
        next_seq=r.next_seq,
        moved_batches=[batch_out(b) for b in r.moved_batches],
        closed_gaps=[gap_out(g) for g in r.closed_gaps],
        gap=None if r.gap is None else gap_out(r.gap),
    )


@router.post(
    "/vehicles/{vehicle_id}/resync",
    summary="Let a vehicle's sequence numbering continue at next_seq (maintainer)",
    responses=error_responses(*AUTH_ERRORS, 404, 409),
)
def resync_vehicle(
    vehicle_id: VehicleIdPath,
    body: ResyncIn,
    principal: MaintainerPrincipal,
    fleet: FleetDep,
    settings: SettingsDep,
) -> ResyncOut:
    """For a sender that restarted its numbering, or a far-future ``seq`` that was accepted
    and now puts every later batch "in a recorded gap": accepted batches numbered
    ``next_seq`` or above leave the numbering (their data stays processed; they are kept in
    the resync record), gaps above it close, the numbers between the last batch kept and
    ``next_seq`` become a gap, and the next batch may carry ``next_seq``. Its time must still
    follow the last batch processed. Recorded with the maintainer's token name."""
    rec = fleet.resync(
        vehicle_id,
        body.next_seq,
        who=principal.name,
        reason=body.reason,
        max_seq_jump=settings.max_seq_jump,
    )
    return resync_out(rec)


@router.get(
    "/vehicles/{vehicle_id}/resyncs",
    summary="Every resync of a vehicle's numbering",
    responses=error_responses(*AUTH_ERRORS, 404),
)
def get_resyncs(vehicle_id: VehicleIdPath, _: ReaderPrincipal, store: StoreDep) -> ResyncsOut:
    known_vehicle(store, vehicle_id)
    return ResyncsOut(
        vehicle_id=vehicle_id, resyncs=[resync_out(r) for r in store.resyncs(vehicle_id)]
    )
