"""The alarm journal: append-only (SQL triggers refuse updates and deletes), numbered without
holes per vehicle, one JSON record per transition."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping

from articulation.errors import DataError
from articulation.service.store.connection import Connections
from articulation.service.store.schema import stored_json

__all__ = ["JournalTable", "append_journal"]


def append_journal(con, vehicle_id: str, journal_len: int, records: Iterable[Mapping]) -> int:
    """Insert ``records`` (consecutive ``seq`` from ``journal_len``) inside the caller's
    transaction; the new journal length.

    Raises
    ------
    DataError
        A record's ``seq`` does not continue the stored journal (the caller's transaction
        then rolls back).
    """
    rows = []
    expected = journal_len
    for r in records:
        if int(r["seq"]) != expected:
            raise DataError(
                f"vehicle {vehicle_id!r}: journal record seq {r['seq']} does not "
                f"continue the stored journal (expected {expected})"
            )
        rows.append((vehicle_id, expected, float(r["t_s"]), str(r["alarm_id"]), stored_json(r)))
        expected += 1
    con.executemany("INSERT INTO journal VALUES (?, ?, ?, ?, ?)", rows)
    return expected


class JournalTable(Connections):
    """Reading the ``journal`` table (a method of :class:`~articulation.service.store.Store`)."""

    def journal(
        self, vehicle_id: str, since_seq: int = 0, limit: int = 1000, alarm_id: str | None = None
    ) -> list[dict]:
        """Journal records with ``seq >= since_seq`` (optionally of one alarm), oldest first."""
        q = "SELECT record FROM journal WHERE vehicle_id=? AND seq>=?"
        args: list = [vehicle_id, int(since_seq)]
        if alarm_id is not None:
            q += " AND alarm_id=?"
            args.append(alarm_id)
        rows = self._r().execute(q + " ORDER BY seq LIMIT ?", (*args, int(limit)))
        return [json.loads(r[0]) for r in rows]
