"""Liveness, readiness and service counters."""

from __future__ import annotations

import time

from fastapi import APIRouter, Response

from articulation.service.deps import CountersDep, FleetDep, ReaderPrincipal, StoreDep
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.schemas import ReadyOut, ServiceStatsOut, StatusOut

router = APIRouter(tags=["system"])


@router.get("/healthz", summary="Liveness: the process answers")
def healthz() -> StatusOut:
    return StatusOut(status="ok")


@router.get(
    "/readyz",
    summary="Readiness: the store answers",
    responses={503: {"model": ReadyOut, "description": "Store not reachable"}},
)
def readyz(store: StoreDep, response: Response) -> ReadyOut:
    ok = store.ping()
    if not ok:
        response.status_code = 503
        return ReadyOut(status="not_ready", store=False, vehicles=0)
    return ReadyOut(status="ready", store=True, vehicles=len(store.vehicles()))


@router.get(
    "/v1/service/stats",
    summary="Request counters and stored totals",
    responses=error_responses(*AUTH_ERRORS),
)
def stats(
    _: ReaderPrincipal, store: StoreDep, fleet: FleetDep, counters: CountersDep
) -> ServiceStatsOut:
    requests, rejections = counters.snapshot()
    return ServiceStatsOut(
        uptime_s=time.monotonic() - fleet.started_monotonic,
        totals=store.totals(),
        requests=requests,
        rejections=rejections,
        bridge=fleet.bridge.stats(),
        loaded_vehicles=len(fleet.loaded()),
    )
