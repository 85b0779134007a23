"""The alarm-notification outbox (webhooks, issue 14, item 4): one row per notification and
target, written inside the transaction of the journal entries it announces; and the delivery
journal, one row per attempt.

A notification is ``pending`` until a delivery succeeds (``delivered``) or its attempts run out
(``failed``). The sender (:mod:`articulation.service.notifications`) takes the due ones, and
records each attempt here with its outcome and the time of the next one.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from articulation.service.store.connection import Connections

__all__ = ["NotificationRecord", "NotificationTable", "enqueue_notifications"]

_COLUMNS = (
    "notification_id, vehicle_id, journal_seq, alarm_id, event, priority, url, body, "
    "created_unix_s, status, attempts, next_attempt_unix_s, delivered_unix_s, last_error"
)


@dataclass(frozen=True, slots=True)
class NotificationRecord:
    """One notification to one target, as stored (times in s since the Unix epoch)."""

    notification_id: int
    vehicle_id: str
    journal_seq: int
    alarm_id: str
    event: str
    priority: int
    url: str
    body: str
    created_unix_s: float
    status: str
    attempts: int
    next_attempt_unix_s: float
    delivered_unix_s: float | None
    last_error: str | None


def enqueue_notifications(con, rows: Iterable[Mapping], now_unix_s: float) -> int:
    """Insert notifications (``vehicle_id``, ``journal_seq``, ``alarm_id``, ``event``,
    ``priority``, ``url``, ``body``) inside the caller's transaction, due at once; how many."""
    values = [
        (
            r["vehicle_id"],
            int(r["journal_seq"]),
            r["alarm_id"],
            r["event"],
            int(r["priority"]),
            r["url"],
            r["body"],
            now_unix_s,
            now_unix_s,
        )
        for r in rows
    ]
    con.executemany(
        "INSERT INTO notifications (vehicle_id, journal_seq, alarm_id, event, priority, url, "
        "body, created_unix_s, next_attempt_unix_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
        values,
    )
    return len(values)


class NotificationTable(Connections):
    """The outbox and its delivery journal (methods of
    :class:`~articulation.service.store.Store`)."""

    def due_notifications(self, now_unix_s: float, limit: int = 50) -> list[NotificationRecord]:
        """Pending notifications whose next attempt is due, oldest first."""
        rows = self._r().execute(
            f"SELECT {_COLUMNS} FROM notifications WHERE status='pending' AND "
            "next_attempt_unix_s<=? ORDER BY notification_id LIMIT ?",
            (now_unix_s, int(limit)),
        )
        return [NotificationRecord(*r) for r in rows]

    def record_attempt(
        self,
        notification_id: int,
        t_unix_s: float,
        *,
        delivered: bool,
        http_status: int | None,
        error: str | None,
        next_attempt_unix_s: float | None,
    ) -> None:
        """Journal one delivery attempt and move the notification on: delivered, pending until
        ``next_attempt_unix_s``, or failed (``next_attempt_unix_s`` None and not delivered)."""
        status = "delivered" if delivered else "pending" if next_attempt_unix_s else "failed"
        with self._transaction() as con:
            (attempts,) = con.execute(
                f"SELECT attempts FROM notifications WHERE notification_id=?{self._for_update}",
                (notification_id,),
            ).fetchone()
            con.execute(
                "INSERT INTO notification_attempts VALUES (?, ?, ?, ?, ?)",
                (notification_id, attempts + 1, t_unix_s, http_status, error),
            )
            con.execute(
                "UPDATE notifications SET attempts=attempts+1, status=?, next_attempt_unix_s="
                "COALESCE(?, next_attempt_unix_s), delivered_unix_s=?, last_error=? "
                "WHERE notification_id=?",
                (
                    status,
                    next_attempt_unix_s,
                    t_unix_s if delivered else None,
                    error,
                    notification_id,
                ),
            )

    def notifications(
        self, since_id: int = 0, limit: int = 1000, status: str | None = None
    ) -> list[dict]:
        """Notifications with ``notification_id >= since_id`` (optionally of one status),
        oldest first, each with its attempts."""
        q = f"SELECT {_COLUMNS} FROM notifications WHERE notification_id>=?"
        args: list = [int(since_id)]
        if status is not None:
            q += " AND status=?"
            args.append(status)
        r = self._r()
        out = []
        for row in r.execute(q + " ORDER BY notification_id LIMIT ?", (*args, int(limit))):
            rec = NotificationRecord(*row)
            attempts = [
                {"attempt": a, "t_unix_s": t, "http_status": h, "error": e}
                for a, t, h, e in r.execute(
                    "SELECT attempt, t_unix_s, http_status, error FROM notification_attempts "
                    "WHERE notification_id=? ORDER BY attempt",
                    (rec.notification_id,),
                )
            ]
            d = {k: getattr(rec, k) for k in NotificationRecord.__dataclass_fields__}
            d["body"] = json.loads(rec.body)
            d["attempt_log"] = attempts
            out.append(d)
        return out
