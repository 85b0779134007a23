"""The fleet: list, summary, registration, one vehicle's ingest status and accepted batches."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from articulation.service.deps import (
    FleetDep,
    MaintainerPrincipal,
    ReaderPrincipal,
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
    VehicleOut,
)
from articulation.service.store import Store, VehicleRecord

router = APIRouter(prefix="/v1", tags=["vehicles"])
_STATE_ORDER = ("unknown", "ok", "warning", "action", "stop")


def worst_state(health: dict | None) -> str:
    """Most severe component state of a health document (``unknown`` if none is known)."""
    states = [c.get("state", "unknown") for c in (health or {}).get("components", {}).values()]
    ranks = [_STATE_ORDER.index(s) for s in states if s in _STATE_ORDER]
    return _STATE_ORDER[max(ranks)] if ranks else "unknown"


def vehicle_out(rec: VehicleRecord, health: dict | None) -> VehicleOut:
    return VehicleOut(
        vehicle_id=rec.vehicle_id, registered_unix_s=rec.created_unix_s, last_seq=rec.last_seq,
        first_t_start_s=rec.first_t_start_s, last_t_end_s=rec.last_t_end_s,
        n_batches=rec.n_batches, n_samples=rec.n_samples,
        n_samples_processed=rec.n_samples_processed, n_gaps=rec.n_gaps,
        n_missing_batches=rec.n_missing_batches, journal_entries=rec.journal_len,
        state=worst_state(health), emergency=bool((health or {}).get("emergency", False)))


def known_vehicle(store: Store, vehicle_id: str) -> VehicleRecord:
    """The stored record, or NotFoundError naming the vehicle."""
    rec = store.vehicle(vehicle_id)
    if rec is None:
        raise NotFoundError(f"unknown vehicle {vehicle_id!r}")
    return rec


@router.get("/vehicles", summary="Every registered vehicle",
            responses=error_responses(*AUTH_ERRORS))
def list_vehicles(_: ReaderPrincipal, store: StoreDep) -> FleetOut:
    health = store.latest_health_all()
    items = [vehicle_out(r, health.get(r.vehicle_id)) for r in store.vehicles()]
    return FleetOut(count=len(items), vehicles=items)


@router.get("/fleet/summary", summary="Fleet totals and vehicles by worst state",
            responses=error_responses(*AUTH_ERRORS))
def fleet_summary(_: ReaderPrincipal, store: StoreDep) -> FleetSummaryOut:
    health = store.latest_health_all()
    by_state = dict.fromkeys(_STATE_ORDER, 0)
    for h in health.values():
        by_state[worst_state(h)] += 1
    emergency = sorted(v for v, h in health.items() if h.get("emergency"))
    return FleetSummaryOut(vehicles=len(health), by_state=by_state, emergency=emergency,
                           **{k: v for k, v in store.totals().items() if k != "vehicles"})


@router.put("/vehicles/{vehicle_id}", summary="Register a vehicle (idempotent)",
            status_code=200,
            responses={201: {"model": VehicleOut, "description": "Registered now"},
                       **error_responses(*AUTH_ERRORS)})
def register_vehicle(vehicle_id: VehicleIdPath, _: MaintainerPrincipal, fleet: FleetDep,
                     store: StoreDep, response: Response) -> VehicleOut:
    if fleet.register(vehicle_id):
        response.status_code = 201
    return vehicle_out(known_vehicle(store, vehicle_id), store.latest_health(vehicle_id))


@router.get("/vehicles/{vehicle_id}", summary="One vehicle: ingest counters and overall state",
            responses=error_responses(*AUTH_ERRORS, 404))
def get_vehicle(vehicle_id: VehicleIdPath, _: StatusReaderPrincipal,
                store: StoreDep) -> VehicleOut:
    return vehicle_out(known_vehicle(store, vehicle_id), store.latest_health(vehicle_id))


@router.get("/vehicles/{vehicle_id}/batches",
            summary="Accepted batches from a sequence number on, and recorded gaps",
            responses=error_responses(*AUTH_ERRORS, 404))
def get_batches(
    vehicle_id: VehicleIdPath, _: StatusReaderPrincipal, store: StoreDep,
    from_seq: Annotated[int, Query(ge=0, le=2**53)] = 0,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 1000,
) -> BatchesOut:
    rec = known_vehicle(store, vehicle_id)
    return BatchesOut(
        vehicle_id=vehicle_id, last_seq=rec.last_seq,
        batches=[BatchOut(seq=b.seq, t_start_s=b.t_start_s, t_end_s=b.t_end_s,
                          samples=b.samples, samples_processed=b.samples_processed,
                          received_unix_s=b.received_unix_s)
                 for b in store.batches(vehicle_id, from_seq, limit)],
        gaps=[GapOut(first_seq=g.first_seq, last_seq=g.last_seq, after_t_end_s=g.after_t_end_s,
                     before_t_start_s=g.before_t_start_s) for g in store.gaps(vehicle_id)])
