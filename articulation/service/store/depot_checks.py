"""The recorded depot checks: each check's analysis and verdict, committed in one transaction
with the alarm-journal entries it raised and the monitor checkpoint and health after it.

A check is identified by its vehicle-clock interval (one check per interval and vehicle); its
document is the service's JSON of the analysis (:func:`~articulation.service.documents.
depot_check_document`), from which the blocks' references are read back.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from articulation.errors import DataError
from articulation.service.store.connection import Connections
from articulation.service.store.fleet_view import write_fleet_summary
from articulation.service.store.journal import append_journal
from articulation.service.store.notifications import enqueue_notifications
from articulation.service.store.schema import stored_json

__all__ = ["DepotCheckRecord", "DepotCheckTable"]

_COLUMNS = "check_id, vehicle_id, recorded_unix_s, who, t_start_s, t_end_s, verdict, document"


@dataclass(frozen=True, slots=True)
class DepotCheckRecord:
    """One recorded depot check: its id, who recorded it and when (Unix s), the check's
    vehicle-clock interval (s), its verdict and its document (the analysis)."""

    check_id: int
    vehicle_id: str
    recorded_unix_s: float
    who: str
    t_start_s: float
    t_end_s: float
    verdict: str
    document: dict


def _record(row) -> DepotCheckRecord:
    check_id, vehicle_id, recorded, who, t0, t1, verdict, document = row
    return DepotCheckRecord(
        check_id, vehicle_id, recorded, who, t0, t1, verdict, json.loads(document)
    )


class DepotCheckTable(Connections):
    """The ``depot_checks`` table (methods of :class:`~articulation.service.store.Store`)."""

    def commit_depot_check(
        self,
        vehicle_id: str,
        *,
        who: str,
        t_start_s: float,
        t_end_s: float,
        verdict: str,
        document: Mapping,
        journal: Sequence[Mapping],
        checkpoint: bytes,
        health: Mapping,
        recorded_unix_s: float | None = None,
        alarms: Sequence[Mapping] | None = None,
        fleet_entry: Mapping | None = None,
        notifications: Sequence[Mapping] = (),
    ) -> int:
        """Record a check, the journal entries it raised and the monitor checkpoint and health
        after it, in one transaction; the new check's id.

        Raises
        ------
        DataError
            The vehicle is unknown, a check over the same interval is recorded already, or the
            journal records do not continue the stored journal; nothing is written then.
        """
        now = time.time() if recorded_unix_s is None else float(recorded_unix_s)
        with self._transaction() as con:
            row = con.execute(
                f"SELECT journal_len FROM vehicles WHERE vehicle_id=?{self._for_update}",
                (vehicle_id,),
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {vehicle_id!r} in the store")
            try:
                (check_id,) = con.execute(
                    "INSERT INTO depot_checks (vehicle_id, recorded_unix_s, who, t_start_s, "
                    "t_end_s, verdict, document) VALUES (?, ?, ?, ?, ?, ?, ?) RETURNING check_id",
                    (vehicle_id, now, who, t_start_s, t_end_s, verdict, stored_json(document)),
                ).fetchone()
            except self._integrity_error:
                raise DataError(
                    f"vehicle {vehicle_id!r}: a depot check over [{t_start_s}, {t_end_s}) s is "
                    f"recorded already"
                ) from None
            new_len = append_journal(con, vehicle_id, row[0], journal)
            write_fleet_summary(con, vehicle_id, alarms, fleet_entry)
            enqueue_notifications(con, notifications, now)
            con.execute(
                "UPDATE vehicles SET journal_len=?, checkpoint=?, health_json=? WHERE vehicle_id=?",
                (new_len, checkpoint, stored_json(health), vehicle_id),
            )
            return int(check_id)

    def depot_checks(
        self, vehicle_id: str, since_id: int = 0, limit: int = 1000
    ) -> list[DepotCheckRecord]:
        """The vehicle's checks with ``check_id >= since_id``, oldest first, at most ``limit``."""
        rows = self._r().execute(
            f"SELECT {_COLUMNS} FROM depot_checks WHERE vehicle_id=? AND check_id>=? "
            f"ORDER BY check_id LIMIT ?",
            (vehicle_id, int(since_id), int(limit)),
        )
        return [_record(r) for r in rows]

    def depot_check_over(
        self, vehicle_id: str, t_start_s: float, t_end_s: float
    ) -> DepotCheckRecord | None:
        """The check recorded over exactly this interval (s), or None."""
        row = (
            self._r()
            .execute(
                f"SELECT {_COLUMNS} FROM depot_checks WHERE vehicle_id=? AND t_start_s=? "
                f"AND t_end_s=?",
                (vehicle_id, float(t_start_s), float(t_end_s)),
            )
            .fetchone()
        )
        return _record(row) if row else None

    def depot_references(self, vehicle_id: str) -> dict[str, tuple[int, dict]]:
        """Each block's reference: ``{member: (check_id, stop document)}`` of the latest valid
        check that took the block as its reference (documents of
        :func:`~articulation.service.documents.depot_check_document`)."""
        rows = self._r().execute(
            "SELECT check_id, document FROM depot_checks WHERE vehicle_id=? AND "
            "verdict != 'invalid' ORDER BY check_id",
            (vehicle_id,),
        )
        refs: dict[str, tuple[int, dict]] = {}
        for check_id, text in rows:
            doc = json.loads(text)
            stops = {s["member"]: s for s in doc.get("stops", [])}
            for b in doc.get("blocks", []):
                if b["verdict"] == "reference" and b["member"] in stops:
                    refs[b["member"]] = (int(check_id), stops[b["member"]])
        return refs
