"""What the fleet page reads for every vehicle at once, without loading a monitor or parsing
its health: the alarm summary and the fleet-table entry committed with each batch or command,
the usage per day of the vehicle clock, and one row per vehicle joining them (issue 14,
item 1).

Summary and entry are written by the same transaction as the journal entries and the health
they come from, so they never disagree with them. Usage is added per batch to the day
(86 400 s of the vehicle clock) its interval starts in.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from articulation.service.store.connection import Connections
from articulation.service.store.schema import stored_json

__all__ = [
    "DAY_S",
    "BatchUsage",
    "FleetRow",
    "FleetViewTable",
    "add_usage",
    "write_fleet_summary",
]

#: Length of a usage day, s of the vehicle clock.
DAY_S = 86_400.0


@dataclass(frozen=True, slots=True)
class BatchUsage:
    """Operating time and distance of one batch.

    Attributes
    ----------
    day : int
        Day of the vehicle clock the batch starts in (``floor(t_start_s / DAY_S)``).
    operating_s : float
        Time the vehicle was in service (sending data) in the batch, s.
    distance_m : float
        Distance driven in the batch, m (the speed channel integrated).
    """

    day: int
    operating_s: float
    distance_m: float


@dataclass(frozen=True, slots=True)
class FleetRow:
    """One vehicle as the fleet page needs it.

    Attributes
    ----------
    vehicle_id : str
    entry : dict or None
        The fleet-table entry of the last commit (None: none written yet, a store of an
        earlier version).
    health : dict or None
        The latest health document, when asked for (``documents``) or when there is no
        entry yet.
    alarms : list of dict or None
        The alarm summary of the last commit, when asked for or without an entry (None: none
        written yet).
    last_t_end_s : float or None
        End of the last accepted batch, s (vehicle clock).
    last_received_unix_s : float or None
        When the last accepted batch arrived, s since the Unix epoch.
    usage_operating_s, usage_distance_m : float
        Operating time (s) and distance (m) over the usage window.
    usage_days : int
        Days of the vehicle clock the usage window spans (0: no usage recorded).
    """

    vehicle_id: str
    entry: dict | None
    health: dict | None
    alarms: list[dict] | None
    last_t_end_s: float | None
    last_received_unix_s: float | None
    usage_operating_s: float
    usage_distance_m: float
    usage_days: int


def write_fleet_summary(
    con, vehicle_id: str, alarms: Sequence[Mapping] | None, entry: Mapping | None
) -> None:
    """Store the vehicle's alarm summary and fleet-table entry inside the caller's transaction
    (None: keep what is stored)."""
    if alarms is not None:
        con.execute(
            "UPDATE vehicles SET alarms_json=? WHERE vehicle_id=?",
            (stored_json(list(alarms)), vehicle_id),
        )
    if entry is not None:
        con.execute(
            "UPDATE vehicles SET fleet_json=? WHERE vehicle_id=?", (stored_json(entry), vehicle_id)
        )


def add_usage(con, vehicle_id: str, usage: BatchUsage) -> None:
    """Add a batch's usage to its day inside the caller's transaction."""
    if not (math.isfinite(usage.operating_s) and math.isfinite(usage.distance_m)):
        return  # a batch without a readable speed adds nothing rather than poisoning the sum
    con.execute(
        "INSERT INTO usage_days VALUES (?, ?, ?, ?) ON CONFLICT (vehicle_id, day) DO UPDATE "
        "SET operating_s = usage_days.operating_s + excluded.operating_s, "
        "distance_m = usage_days.distance_m + excluded.distance_m",
        (vehicle_id, int(usage.day), float(usage.operating_s), float(usage.distance_m)),
    )


class FleetViewTable(Connections):
    """The fleet page's reads (methods of :class:`~articulation.service.store.Store`)."""

    def fleet_versions(self) -> dict[str, tuple[int | None, int]]:
        """Per vehicle what changes whenever its fleet row may: (last accepted seq, journal
        length); a live page compares them to find the rows to send again."""
        rows = self._r().execute("SELECT vehicle_id, last_seq, journal_len FROM vehicles")
        return {vid: (seq, int(n)) for vid, seq, n in rows}

    def fleet_rows(
        self,
        vehicle_ids: Sequence[str] | None = None,
        *,
        documents: bool = False,
        window_days: int = 14,
    ) -> list[FleetRow]:
        """Vehicles (all, or those of ``vehicle_ids``), sorted by id: the fleet-table entry,
        the last data, and the usage over the last ``window_days`` days of the vehicle's own
        clock that hold data; the health and alarm summary too with ``documents`` (and where
        no entry is stored yet)."""
        r = self._r()
        where, usage_where, args = "", "", []
        if vehicle_ids is not None:
            ids = list(vehicle_ids)
            if not ids:
                return []
            marks = ",".join("?" * len(ids))
            where = f" WHERE v.vehicle_id IN ({marks})"
            # the usage of those vehicles only (a bus page, the live rows of a few buses)
            usage_where = f" WHERE vehicle_id IN ({marks})"
            args = ids
        usage: dict[str, tuple[float, float, int]] = {}
        for vid, op_s, dist_m, first, last in r.execute(
            "SELECT u.vehicle_id, SUM(u.operating_s), SUM(u.distance_m), MIN(u.day), "
            "MAX(u.day) FROM usage_days u JOIN (SELECT vehicle_id, MAX(day) AS last_day "
            f"FROM usage_days{usage_where} GROUP BY vehicle_id) m "
            "ON u.vehicle_id = m.vehicle_id WHERE u.day > m.last_day - ? GROUP BY u.vehicle_id",
            (*args, int(window_days)),
        ):
            usage[vid] = (float(op_s), float(dist_m), int(last) - int(first) + 1)
        rows = r.execute(
            "SELECT v.vehicle_id, v.fleet_json, "
            "CASE WHEN ? OR v.fleet_json IS NULL THEN v.health_json END, "
            "CASE WHEN ? OR v.fleet_json IS NULL THEN v.alarms_json END, "
            "v.last_t_end_s, b.received_unix_s FROM vehicles v LEFT JOIN batches b "
            "ON b.vehicle_id = v.vehicle_id AND b.seq = v.last_seq"
            f"{where} ORDER BY v.vehicle_id",
            (bool(documents), bool(documents), *args),  # booleans for PostgreSQL's CASE WHEN
        )
        out = []
        for vid, entry, health, alarms, t_end, received in rows:
            op_s, dist_m, days = usage.get(vid, (0.0, 0.0, 0))
            out.append(
                FleetRow(
                    vid,
                    json.loads(entry) if entry else None,
                    json.loads(health) if health else None,
                    json.loads(alarms) if alarms else None,
                    t_end,
                    received,
                    op_s,
                    dist_m,
                    days,
                )
            )
        return out
