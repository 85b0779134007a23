"""The accepted batches and the recorded gaps in a vehicle's sequence numbers."""

from __future__ import annotations

from dataclasses import dataclass

from articulation.service.store.connection import Connections

__all__ = ["BATCH_COLUMNS", "GAP_COLUMNS", "BatchRecord", "BatchTable", "GapRecord"]

#: Columns of ``batches`` in :class:`BatchRecord`'s field order.
BATCH_COLUMNS = "seq, t_start_s, t_end_s, samples, samples_processed, received_unix_s"
#: Columns of ``gaps`` in :class:`GapRecord`'s field order.
GAP_COLUMNS = "first_seq, last_seq, after_t_end_s, before_t_start_s, recorded_unix_s"


@dataclass(frozen=True, slots=True)
class BatchRecord:
    """An accepted batch: sequence number, interval [t_start_s, t_end_s) in s, sample counts."""

    seq: int
    t_start_s: float
    t_end_s: float
    samples: int
    samples_processed: int
    received_unix_s: float


@dataclass(frozen=True, slots=True)
class GapRecord:
    """Sequence numbers ``first_seq..last_seq`` (inclusive) never received; the vehicle-clock
    interval between the batches around the gap, s."""

    first_seq: int
    last_seq: int
    after_t_end_s: float
    before_t_start_s: float
    recorded_unix_s: float


class BatchTable(Connections):
    """Queries of ``batches`` and ``gaps`` (methods of :class:`~articulation.service.store.Store`;
    the rows are written by :meth:`~.commits.CommitTable.commit_batch` and moved by
    :meth:`~.resyncs.ResyncTable.resync_seq`)."""

    def accepted_batch(self, vehicle_id: str, seq: int) -> BatchRecord | None:
        """The accepted batch with this sequence number, or None."""
        row = (
            self._r()
            .execute(
                f"SELECT {BATCH_COLUMNS} FROM batches WHERE vehicle_id=? AND seq=?",
                (vehicle_id, int(seq)),
            )
            .fetchone()
        )
        return BatchRecord(*row) if row else None

    def batches(self, vehicle_id: str, from_seq: int = 0, limit: int = 1000) -> list[BatchRecord]:
        """Accepted batches with ``seq >= from_seq``, in order, at most ``limit``."""
        rows = self._r().execute(
            f"SELECT {BATCH_COLUMNS} FROM batches WHERE vehicle_id=? AND seq>=? "
            f"ORDER BY seq LIMIT ?",
            (vehicle_id, int(from_seq), int(limit)),
        )
        return [BatchRecord(*r) for r in rows]

    def gaps(self, vehicle_id: str) -> list[GapRecord]:
        """Recorded gaps of a vehicle, in order."""
        rows = self._r().execute(
            f"SELECT {GAP_COLUMNS} FROM gaps WHERE vehicle_id=? ORDER BY first_seq",
            (vehicle_id,),
        )
        return [GapRecord(*r) for r in rows]
