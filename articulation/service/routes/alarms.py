"""Alarms: statuses, journal, KPIs, and the maintainer's commands.

Commands (acknowledge, shelve, unshelve, reset with a maintenance record) are journaled with
the maintainer's token name as ``who`` and committed with the monitor checkpoint; a command the
alarm's state does not allow is a 409 and changes nothing (ISA-18.2 lifecycle,
:mod:`articulation.signal.alarms`).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from fastapi import APIRouter, Query
from starlette.concurrency import run_in_threadpool

from articulation.errors import DataError
from articulation.service.deps import (
    AlarmIdPath,
    FleetDep,
    MaintainerPrincipal,
    ReaderPrincipal,
    SettingsDep,
    StoreDep,
    VehicleIdPath,
)
from articulation.service.fleet import MAX_KPI_WINDOW_S
from articulation.service.routes import AUTH_ERRORS, error_responses
from articulation.service.routes.vehicles import known_vehicle
from articulation.service.schemas import (
    MAX_SHELVE_S,
    MAX_TIME_S,
    AcknowledgeIn,
    AlarmListOut,
    AlarmStatusOut,
    CommandOut,
    JournalEntryOut,
    JournalOut,
    KpisOut,
    ResetIn,
    ShelveIn,
    UnshelveIn,
)

router = APIRouter(prefix="/v1/vehicles/{vehicle_id}/alarms", tags=["alarms"])
_ERR = error_responses(*AUTH_ERRORS, 404)
_CMD_ERR = error_responses(*AUTH_ERRORS, 400, 404, 409)
_T0 = Annotated[
    float | None,
    Query(
        ge=-MAX_TIME_S,
        le=MAX_TIME_S,
        description=(
            "window start, vehicle clock, s (default: the later of the first accepted batch's "
            f"start and t1_s - {MAX_KPI_WINDOW_S:.0f} s); t1_s - t0_s must be in "
            f"(0, {MAX_KPI_WINDOW_S:.0f}] (366 days)"
        ),
    ),
]
_T1 = Annotated[
    float | None,
    Query(
        ge=-MAX_TIME_S,
        le=MAX_TIME_S,
        description=("window end, vehicle clock, s (default: the end of the last accepted batch)"),
    ),
]
# OpenAPI links: a client (or a stateful test) can take an alarm id from the list to the
# commands; RFC 6901 pointers to the command operations.
_COMMAND_LINKS = {
    f"{cmd.capitalize()}FirstAlarm": {
        "operationRef": f"#/paths/~1v1~1vehicles~1{{vehicle_id}}~1alarms~1{{alarm_id}}~1{cmd}/post",
        "parameters": {
            "vehicle_id": "$request.path.vehicle_id",
            "alarm_id": "$response.body#/alarms/0/alarm_id",
        },
        "description": f"{cmd} the first alarm of the list",
    }
    for cmd in ("acknowledge", "shelve", "unshelve", "reset")
}


@router.get(
    "",
    summary="Alarm statuses (active by default)",
    responses={200: {"description": "Alarm statuses", "links": _COMMAND_LINKS}, **_ERR},
)
def list_alarms(
    vehicle_id: VehicleIdPath,
    _: ReaderPrincipal,
    fleet: FleetDep,
    which: Literal["active", "annunciated", "all"] = "active",
) -> AlarmListOut:
    rows = fleet.alarm_statuses(vehicle_id)
    if which == "active":
        rows = [r for r in rows if r["lifecycle"] != "NORMAL"]
    elif which == "annunciated":
        rows = [r for r in rows if r["annunciated"]]
    return AlarmListOut(
        vehicle_id=vehicle_id,
        which=which,
        count=len(rows),
        alarms=[AlarmStatusOut(**r) for r in rows],
    )


@router.get("/journal", summary="The append-only alarm journal from since_seq on", responses=_ERR)
def get_journal(
    vehicle_id: VehicleIdPath,
    _: ReaderPrincipal,
    store: StoreDep,
    settings: SettingsDep,
    since_seq: Annotated[int, Query(ge=0, le=2**53)] = 0,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 1000,
    alarm_id: Annotated[str | None, Query(max_length=128)] = None,
) -> JournalOut:
    known_vehicle(store, vehicle_id)
    rows = store.journal(vehicle_id, since_seq, min(limit, settings.max_history_points), alarm_id)
    nxt = rows[-1]["seq"] + 1 if rows else since_seq
    return JournalOut(
        vehicle_id=vehicle_id,
        count=len(rows),
        next_seq=nxt,
        entries=[JournalEntryOut(**r) for r in rows],
    )


@router.get(
    "/kpis",
    summary="Alarm KPIs over [t0_s, t1_s) (default: all accepted data)",
    responses=error_responses(*AUTH_ERRORS, 404, 409),
)
def get_kpis(
    vehicle_id: VehicleIdPath,
    _: ReaderPrincipal,
    fleet: FleetDep,
    store: StoreDep,
    t0_s: _T0 = None,
    t1_s: _T1 = None,
) -> KpisOut:
    known_vehicle(store, vehicle_id)
    return KpisOut(**fleet.alarm_kpis(vehicle_id, t0_s, t1_s))


async def _command(fleet, vehicle_id, alarm_id, command, who, **kw) -> CommandOut:
    records = await run_in_threadpool(
        lambda: fleet.alarm_command(vehicle_id, alarm_id, command, who, **kw)
    )
    return CommandOut(
        vehicle_id=vehicle_id,
        alarm_id=alarm_id,
        command=command,
        entries=[JournalEntryOut(**r) for r in records],
    )


@router.post("/{alarm_id}/acknowledge", summary="Acknowledge an alarm", responses=_CMD_ERR)
async def acknowledge(
    vehicle_id: VehicleIdPath,
    alarm_id: AlarmIdPath,
    body: AcknowledgeIn,
    who: MaintainerPrincipal,
    fleet: FleetDep,
) -> CommandOut:
    return await _command(
        fleet, vehicle_id, alarm_id, "acknowledge", who.name, comment=body.comment
    )


def _check_shelve_until(fleet, vehicle_id: str, until_s: float) -> None:
    """Refuse an ``until_s`` more than :data:`MAX_SHELVE_S` after the vehicle clock's now.

    *now* is what :meth:`Fleet.alarm_command` stamps the command with (the later of the alarm
    engine's clock and the end of the last accepted batch). It only moves forward, so a check
    against the value read here, before the command takes the lock again, is never looser
    than one at the command's own time.
    """
    slot = fleet.slot(vehicle_id)
    with slot.lock:
        now = max(
            slot.monitor.alarms.now_s, slot.t_end_s if slot.t_end_s is not None else -math.inf
        )
    if math.isfinite(now) and until_s - now > MAX_SHELVE_S:
        raise DataError(
            f"until_s ({until_s:g} s) is {until_s - now:g} s after the vehicle "
            f"clock's now ({now:g} s); a shelve may last at most {MAX_SHELVE_S:g} s "
            f"(366 days)"
        )


@router.post(
    "/{alarm_id}/shelve", summary="Shelve an alarm until a time, with a reason", responses=_CMD_ERR
)
async def shelve(
    vehicle_id: VehicleIdPath,
    alarm_id: AlarmIdPath,
    body: ShelveIn,
    who: MaintainerPrincipal,
    fleet: FleetDep,
) -> CommandOut:
    if body.until_s is not None:
        await run_in_threadpool(_check_shelve_until, fleet, vehicle_id, body.until_s)
    return await _command(
        fleet,
        vehicle_id,
        alarm_id,
        "shelve",
        who.name,
        reason=body.reason,
        until_s=body.until_s,
        duration_s=body.duration_s,
    )


@router.post("/{alarm_id}/unshelve", summary="Release a shelved alarm", responses=_CMD_ERR)
async def unshelve(
    vehicle_id: VehicleIdPath,
    alarm_id: AlarmIdPath,
    body: UnshelveIn,
    who: MaintainerPrincipal,
    fleet: FleetDep,
) -> CommandOut:
    return await _command(fleet, vehicle_id, alarm_id, "unshelve", who.name, reason=body.reason)


@router.post(
    "/{alarm_id}/reset",
    summary="Reset a latched alarm with a maintenance record",
    responses=_CMD_ERR,
)
async def reset(
    vehicle_id: VehicleIdPath,
    alarm_id: AlarmIdPath,
    body: ResetIn,
    who: MaintainerPrincipal,
    fleet: FleetDep,
) -> CommandOut:
    return await _command(
        fleet,
        vehicle_id,
        alarm_id,
        "reset",
        who.name,
        action=body.action,
        work_order_id=body.work_order_id,
    )
