"""Health queries: component health, stored snapshots, fused angle, indicator histories.

Health and angle are the documents committed with the latest batch (or alarm command), read
from the store, so a query never waits behind a batch being processed; they are the documents
(:mod:`articulation.service.documents`) of the live monitor's ``health()`` and
``fused_angle()`` because both are written in the batch's transaction.
"""

from __future__ import annotations

import math
from typing import Annotated

from fastapi import APIRouter, Path, Query

from articulation.service.deps import ReaderPrincipal, SettingsDep, StoreDep, VehicleIdPath
from articulation.service.problems import NotFoundError
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.routes.vehicles import known_vehicle
from articulation.service.schemas import (
    AngleOut,
    HealthOut,
    HealthSnapshot,
    HealthSnapshotsOut,
    IndicatorHistoryOut,
    IndicatorInfo,
    IndicatorListOut,
)

router = APIRouter(prefix="/v1/vehicles/{vehicle_id}", tags=["health"])
_ERR = error_responses(*AUTH_ERRORS, 404)
IndicatorName = Annotated[
    str, Path(pattern=r"^[A-Za-z0-9_.:/-]{1,128}$", description="indicator name")
]
_T = Annotated[float | None, Query(ge=-1e12, le=1e12, description="vehicle clock, s")]


# exclude_unset: the document goes out as it was stored; no defaults are invented.
@router.get(
    "/health",
    summary="Health of every component, with indicators, limits, trend, RUL and sensor health",
    responses=_ERR,
    response_model_exclude_unset=True,
)
def get_health(vehicle_id: VehicleIdPath, _: ReaderPrincipal, store: StoreDep) -> HealthOut:
    known_vehicle(store, vehicle_id)
    return HealthOut.model_validate(store.latest_health(vehicle_id))


@router.get(
    "/health/history",
    summary="Stored health snapshots in [t0_s, t1_s)",
    responses=_ERR,
    response_model_exclude_unset=True,
)
def get_health_history(
    vehicle_id: VehicleIdPath,
    _: ReaderPrincipal,
    store: StoreDep,
    t0_s: _T = None,
    t1_s: _T = None,
    limit: Annotated[int, Query(ge=1, le=10_000)] = 100,
) -> HealthSnapshotsOut:
    known_vehicle(store, vehicle_id)
    rows = store.health_snapshots(
        vehicle_id, -math.inf if t0_s is None else t0_s, math.inf if t1_s is None else t1_s, limit
    )
    return HealthSnapshotsOut(
        vehicle_id=vehicle_id,
        snapshots=[
            HealthSnapshot(t_s=t, batch_seq=s, health=HealthOut.model_validate(h))
            for t, s, h in rows
        ],
    )


@router.get(
    "/angle",
    summary="Fused articulation angle now, with its standard deviation and trusted sources",
    responses=_ERR,
    response_model_exclude_unset=True,
)
def get_angle(vehicle_id: VehicleIdPath, _: ReaderPrincipal, store: StoreDep) -> AngleOut:
    known_vehicle(store, vehicle_id)
    return AngleOut.model_validate(store.latest_angle(vehicle_id))


@router.get("/indicators", summary="Indicators with stored history", responses=_ERR)
def list_indicators(
    vehicle_id: VehicleIdPath, _: ReaderPrincipal, store: StoreDep
) -> IndicatorListOut:
    known_vehicle(store, vehicle_id)
    names = store.indicator_names(vehicle_id)
    return IndicatorListOut(
        vehicle_id=vehicle_id,
        indicators=[IndicatorInfo(name=n, unit=u, n_samples=k) for n, u, k in names],
    )


@router.get(
    "/indicators/{name}", summary="History of one indicator in [t0_s, t1_s)", responses=_ERR
)
def get_indicator(
    vehicle_id: VehicleIdPath,
    name: IndicatorName,
    _: ReaderPrincipal,
    store: StoreDep,
    settings: SettingsDep,
    t0_s: _T = None,
    t1_s: _T = None,
    limit: Annotated[int | None, Query(ge=1)] = None,
) -> IndicatorHistoryOut:
    known_vehicle(store, vehicle_id)
    t0 = -math.inf if t0_s is None else t0_s
    t1 = math.inf if t1_s is None else t1_s
    n = min(limit or settings.max_history_points, settings.max_history_points)
    series = store.indicator_history(vehicle_id, name, t0, t1, n)
    if series is None:
        raise NotFoundError(f"vehicle {vehicle_id!r} has no indicator {name!r}")
    values = [None if not math.isfinite(v) else v for v in series.values.tolist()]
    return IndicatorHistoryOut(
        vehicle_id=vehicle_id,
        name=name,
        unit=series.unit,
        t0_s=t0 if math.isfinite(t0) else -1e12,
        t1_s=t1 if math.isfinite(t1) else 1e12,
        t_s=series.t_s.tolist(),
        values=values,
        valid=series.valid.tolist(),
        truncated=series.truncated,
    )
