"""A maintainer's move of a vehicle's sequence numbering, and the record of every move.

The rule of a resync is stated here once, for the REST route (``Fleet.resync``) and the
command line (``resync_offline``) alike: a non-empty reason (it is recorded with the
maintainer's name), a target ``next_seq`` in ``[0, MAX_SEQ]`` (:func:`articulation.batches.
is_seq`), at most ``max_moved`` accepted batches taken out of the numbering and at most
``max_seq_jump`` past the last batch kept (:class:`~articulation.errors.StateError`, which the
service answers with 409).
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass

from articulation.batches import MAX_SEQ, is_seq
from articulation.errors import DataError, StateError
from articulation.service.store.batches import BATCH_COLUMNS, GAP_COLUMNS, BatchRecord, GapRecord
from articulation.service.store.connection import Connections

__all__ = ["ResyncRecord", "ResyncTable"]


@dataclass(frozen=True, slots=True)
class ResyncRecord:
    """A maintainer's move of a vehicle's sequence numbering (:meth:`Store.resync_seq`).

    ``moved_batches`` and ``closed_gaps`` are the batch and gap records taken out of the
    numbering (as they were); ``gap`` is the gap recorded or shortened by the move, if any.
    """

    resync_id: int
    vehicle_id: str
    resynced_unix_s: float
    who: str
    reason: str
    previous_last_seq: int | None
    last_seq: int | None
    next_seq: int
    moved_batches: tuple[BatchRecord, ...]
    closed_gaps: tuple[GapRecord, ...]
    gap: GapRecord | None


class ResyncTable(Connections):
    """The ``seq_resyncs`` table and the move it records (methods of
    :class:`~articulation.service.store.Store`)."""

    def resync_seq(
        self,
        vehicle_id: str,
        next_seq: int,
        *,
        who: str,
        reason: str,
        max_seq_jump: int,
        max_moved: int = 1000,
        rebase: Callable[[bytes, int | None], bytes] | None = None,
        now_unix_s: float | None = None,
    ) -> ResyncRecord:
        """Let a vehicle's numbering continue at ``next_seq``, in one transaction.

        For a sender that restarted its numbering, or whose wrongly accepted far-future
        ``seq`` left every later batch "in a recorded gap": accepted batches numbered
        ``next_seq`` or above are taken out of the numbering (their data went through the
        monitor, so the sample counters and the monitor's clock stay as they are), gaps at or
        above ``next_seq`` are closed (one straddling it is shortened), the numbers between
        the last batch kept and ``next_seq`` become a recorded gap, and ``last_seq`` becomes
        ``next_seq - 1`` (None when nothing is kept and ``next_seq`` is 0: the next batch sets
        the origin). ``rebase(checkpoint, last_seq)``, if given, returns the monitor
        checkpoint to store with it (the monitor keeps its own last sequence number). The move
        and everything it took out are recorded in ``seq_resyncs``.

        Raises
        ------
        DataError
            An empty ``reason``, ``next_seq`` not an integer in ``[0, MAX_SEQ]``, or an
            unknown vehicle.
        StateError
            More than ``max_moved`` batches would move, or ``next_seq`` lies more than
            ``max_seq_jump`` past the last batch kept; nothing changes.
        """
        if not isinstance(reason, str) or not reason.strip():
            raise DataError("a resync needs a reason (it is recorded with the maintainer's name)")
        if not is_seq(next_seq):
            raise DataError(f"next_seq must be an integer in [0, {MAX_SEQ}], was {next_seq!r}")
        next_seq = int(next_seq)  # a numpy integer is a sequence number too; SQLite binds int
        now = time.time() if now_unix_s is None else float(now_unix_s)
        with self._transaction() as con:
            row = con.execute(
                f"SELECT last_seq, last_t_end_s FROM vehicles WHERE vehicle_id=?{self._for_update}",
                (vehicle_id,),
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {vehicle_id!r} in the store")
            previous, t_end_s = row
            n_moved = con.execute(
                "SELECT COUNT(*) FROM batches WHERE vehicle_id=? AND seq>=?", (vehicle_id, next_seq)
            ).fetchone()[0]
            if n_moved > max_moved:
                raise StateError(
                    f"vehicle {vehicle_id!r}: a resync to seq {next_seq} would "
                    f"take {n_moved} accepted batches out of the numbering, more "
                    f"than {max_moved}; choose a later next_seq"
                )
            kept = con.execute(
                f"SELECT {BATCH_COLUMNS} FROM batches WHERE vehicle_id=? AND seq<? "
                f"ORDER BY seq DESC LIMIT 1",
                (vehicle_id, next_seq),
            ).fetchone()
            kept = BatchRecord(*kept) if kept else None
            if kept is not None and next_seq - kept.seq > max_seq_jump:
                raise StateError(
                    f"vehicle {vehicle_id!r}: next_seq {next_seq} lies "
                    f"{next_seq - kept.seq} past the last batch kept (seq "
                    f"{kept.seq}), more than max_seq_jump ({max_seq_jump})"
                )
            moved = [
                BatchRecord(*r)
                for r in con.execute(
                    f"SELECT {BATCH_COLUMNS} FROM batches WHERE vehicle_id=? AND seq>=? "
                    f"ORDER BY seq",
                    (vehicle_id, next_seq),
                )
            ]
            touched = [
                GapRecord(*r)
                for r in con.execute(
                    f"SELECT {GAP_COLUMNS} FROM gaps WHERE vehicle_id=? AND last_seq>=? "
                    f"ORDER BY first_seq",
                    (vehicle_id, next_seq),
                )
            ]
            con.execute("DELETE FROM batches WHERE vehicle_id=? AND seq>=?", (vehicle_id, next_seq))
            con.execute(
                "DELETE FROM gaps WHERE vehicle_id=? AND first_seq>=?", (vehicle_id, next_seq)
            )
            gap = None
            straddling = [g for g in touched if g.first_seq < next_seq]
            if straddling:
                g = straddling[0]
                con.execute(
                    "UPDATE gaps SET last_seq=? WHERE vehicle_id=? AND first_seq=?",
                    (next_seq - 1, vehicle_id, g.first_seq),
                )
                gap = GapRecord(
                    g.first_seq,
                    next_seq - 1,
                    g.after_t_end_s,
                    g.before_t_start_s,
                    g.recorded_unix_s,
                )
            elif kept is not None and next_seq > kept.seq + 1:
                # The numbers the move skips: no batch will ever carry them.
                gap = GapRecord(
                    kept.seq + 1,
                    next_seq - 1,
                    kept.t_end_s,
                    t_end_s if t_end_s is not None else kept.t_end_s,
                    now,
                )
                con.execute(
                    "INSERT INTO gaps VALUES (?, ?, ?, ?, ?, ?)",
                    (
                        vehicle_id,
                        gap.first_seq,
                        gap.last_seq,
                        gap.after_t_end_s,
                        gap.before_t_start_s,
                        gap.recorded_unix_s,
                    ),
                )
            last = next_seq - 1 if (kept is not None or next_seq > 0) else None
            n_gaps, n_missing = con.execute(
                "SELECT COUNT(*), COALESCE(SUM(last_seq - first_seq + 1), 0) FROM gaps "
                "WHERE vehicle_id=?",
                (vehicle_id,),
            ).fetchone()
            con.execute(
                "UPDATE vehicles SET last_seq=?, n_gaps=?, n_missing_batches=? WHERE vehicle_id=?",
                (last, n_gaps, n_missing, vehicle_id),
            )
            if rebase is not None:
                ckpt = con.execute(
                    "SELECT checkpoint FROM vehicles WHERE vehicle_id=?", (vehicle_id,)
                ).fetchone()[0]
                con.execute(
                    "UPDATE vehicles SET checkpoint=? WHERE vehicle_id=?",
                    (rebase(bytes(ckpt), last), vehicle_id),
                )
            moved_json = json.dumps(
                {
                    "batches": [dataclasses.asdict(b) for b in moved],
                    "gaps": [dataclasses.asdict(g) for g in touched],
                    "gap": None if gap is None else dataclasses.asdict(gap),
                },
                separators=(",", ":"),
            )
            (resync_id,) = con.execute(
                "INSERT INTO seq_resyncs (vehicle_id, resynced_unix_s, who, reason, "
                "previous_last_seq, last_seq, next_seq, moved_json) VALUES (?, ?, ?, ?, ?, ?, "
                "?, ?) RETURNING resync_id",
                (vehicle_id, now, who, reason, previous, last, next_seq, moved_json),
            ).fetchone()
            return ResyncRecord(
                resync_id,
                vehicle_id,
                now,
                who,
                reason,
                previous,
                last,
                next_seq,
                tuple(moved),
                tuple(touched),
                gap,
            )

    def resyncs(self, vehicle_id: str) -> list[ResyncRecord]:
        """Every resync of a vehicle's numbering, oldest first."""
        rows = self._r().execute(
            "SELECT resync_id, vehicle_id, resynced_unix_s, who, reason, previous_last_seq, "
            "last_seq, next_seq, moved_json FROM seq_resyncs WHERE vehicle_id=? "
            "ORDER BY resync_id",
            (vehicle_id,),
        )
        out = []
        for *head, moved_json in rows:
            moved = json.loads(moved_json)
            gap = moved["gap"]
            out.append(
                ResyncRecord(
                    *head,
                    tuple(BatchRecord(**b) for b in moved["batches"]),  # type: ignore[call-arg]
                    tuple(GapRecord(**g) for g in moved["gaps"]),
                    None if gap is None else GapRecord(**gap),
                )
            )
        return out
