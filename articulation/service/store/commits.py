"""The crash-safe writes: everything one batch produced, or one operator command, committed in
one transaction together with the checkpoint of the monitor that produced it.

After a crash the store therefore holds either all of a batch or none of it, and the checkpoint
always matches the accepted sequence numbers (the package docstring says why that suffices).
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from articulation.errors import DataError
from articulation.service.store.connection import Connections
from articulation.service.store.fleet_view import BatchUsage, add_usage, write_fleet_summary
from articulation.service.store.history import append_indicators
from articulation.service.store.journal import append_journal
from articulation.service.store.notifications import enqueue_notifications
from articulation.service.store.schema import stored_json

__all__ = ["BatchCommit", "CommitTable"]


@dataclass(frozen=True, slots=True)
class BatchCommit:
    """Everything one processed batch writes, committed in one transaction.

    Parameters
    ----------
    vehicle_id : str
    seq : int
        The batch's sequence number.
    t_start_s, t_end_s : float
        Batch interval, s (vehicle clock).
    samples : int
        Samples in the batch as accepted.
    samples_processed : int
        Samples the monitor reports having processed (``MonitorUpdate.samples``).
    checkpoint : bytes
        Monitor checkpoint after the batch (:func:`articulation.checkpoint.dumps`).
    health : dict
        The health document of ``VehicleMonitor.health()`` after the batch
        (:func:`articulation.service.documents.health_document`).
    angle : dict
        The angle document of ``VehicleMonitor.fused_angle()`` after the batch
        (:func:`articulation.service.documents.angle_document`).
    journal : sequence of dict
        New alarm-journal records (``Transition.to_record()``), consecutive ``seq`` numbers.
    indicators : sequence of dict
        ``MonitorUpdate.indicators`` as :func:`articulation.service.documents.indicator_document`
        gives them: ``{"name", "unit", "t_s", "values", "valid"}``.
    gap : tuple of int, optional
        ``(first_seq, last_seq)`` of sequence numbers skipped before this batch.
    snapshot : bool
        Also append ``health`` to the snapshot history.
    alarms : sequence of dict, optional
        The vehicle's alarms after the batch that are not normal or are shelved
        (:func:`articulation.service.alarm_summary.alarm_summary`); None leaves the stored
        summary as it is.
    usage : BatchUsage, optional
        Operating time and distance of the batch, added to its day of the vehicle clock.
    fleet_entry : dict, optional
        The vehicle's fleet-table entry after the batch
        (:func:`articulation.service.overview.fleet_entry`); None keeps the stored one.
    """

    vehicle_id: str
    seq: int
    t_start_s: float
    t_end_s: float
    samples: int
    samples_processed: int
    checkpoint: bytes
    health: Mapping
    angle: Mapping
    journal: Sequence[Mapping] = ()
    indicators: Sequence[Mapping] = ()
    gap: tuple[int, int] | None = None
    snapshot: bool = False
    received_unix_s: float = field(default_factory=time.time)
    alarms: Sequence[Mapping] | None = None
    usage: BatchUsage | None = None
    fleet_entry: Mapping | None = None
    notifications: Sequence[Mapping] = ()


class CommitTable(Connections):
    """The two atomic writes (methods of :class:`~articulation.service.store.Store`)."""

    def commit_batch(self, c: BatchCommit) -> None:
        """Write everything a batch produced, and its checkpoint, in one transaction.

        Raises
        ------
        DataError
            If the vehicle is unknown, the sequence number was already accepted, or the
            journal records do not continue the stored journal; nothing is written then.
        """
        with self._transaction() as con:
            row = con.execute(
                f"SELECT journal_len, last_seq FROM vehicles WHERE vehicle_id=?{self._for_update}",
                (c.vehicle_id,),
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {c.vehicle_id!r} in the store")
            journal_len, last_seq = row
            if last_seq is not None and c.seq <= last_seq:
                raise DataError(
                    f"vehicle {c.vehicle_id!r}: seq {c.seq} is not after the last "
                    f"accepted seq {last_seq}"
                )
            try:
                con.execute(
                    "INSERT INTO batches VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (
                        c.vehicle_id,
                        c.seq,
                        c.t_start_s,
                        c.t_end_s,
                        c.samples,
                        c.samples_processed,
                        c.received_unix_s,
                    ),
                )
            except self._integrity_error:
                raise DataError(f"vehicle {c.vehicle_id!r}: seq {c.seq} already stored") from None
            n_missing = 0
            if c.gap is not None:
                first, last = c.gap
                n_missing = last - first + 1
                prev_end = con.execute(
                    "SELECT last_t_end_s FROM vehicles WHERE vehicle_id=?", (c.vehicle_id,)
                ).fetchone()[0]
                con.execute(
                    "INSERT INTO gaps VALUES (?, ?, ?, ?, ?, ?)",
                    (c.vehicle_id, first, last, prev_end, c.t_start_s, c.received_unix_s),
                )
            new_len = append_journal(con, c.vehicle_id, journal_len, c.journal)
            append_indicators(con, c.vehicle_id, c.indicators)
            write_fleet_summary(con, c.vehicle_id, c.alarms, c.fleet_entry)
            enqueue_notifications(con, c.notifications, c.received_unix_s)
            if c.usage is not None:
                add_usage(con, c.vehicle_id, c.usage)
            health = stored_json(c.health)
            if c.snapshot:
                con.execute(
                    "INSERT INTO health_snapshots (vehicle_id, t_s, batch_seq, "
                    "health_json) VALUES (?, ?, ?, ?)",
                    (c.vehicle_id, c.t_end_s, c.seq, health),
                )
            con.execute(
                "UPDATE vehicles SET last_seq=?, first_t_start_s=COALESCE(first_t_start_s, ?), "
                "last_t_end_s=?, n_batches=n_batches+1, n_samples=n_samples+?, "
                "n_samples_processed=n_samples_processed+?, n_gaps=n_gaps+?, "
                "n_missing_batches=n_missing_batches+?, journal_len=?, "
                "last_snapshot_t_s=CASE WHEN ? THEN ? ELSE last_snapshot_t_s END, "
                "checkpoint=?, health_json=?, angle_json=? WHERE vehicle_id=?",
                (
                    c.seq,
                    c.t_start_s,
                    c.t_end_s,
                    c.samples,
                    c.samples_processed,
                    int(c.gap is not None),
                    n_missing,
                    new_len,
                    bool(c.snapshot),  # a boolean for PostgreSQL's CASE WHEN
                    c.t_end_s,
                    c.checkpoint,
                    health,
                    stored_json(c.angle),
                    c.vehicle_id,
                ),
            )

    def commit_command(
        self,
        vehicle_id: str,
        journal: Sequence[Mapping],
        checkpoint: bytes,
        health: Mapping,
        alarms: Sequence[Mapping] | None = None,
        fleet_entry: Mapping | None = None,
        notifications: Sequence[Mapping] = (),
    ) -> None:
        """Write the journal entries of an operator command, the new checkpoint and (if given)
        the alarm summary and fleet-table entry atomically."""
        with self._transaction() as con:
            row = con.execute(
                f"SELECT journal_len FROM vehicles WHERE vehicle_id=?{self._for_update}",
                (vehicle_id,),
            ).fetchone()
            if row is None:
                raise DataError(f"no vehicle {vehicle_id!r} in the store")
            new_len = append_journal(con, vehicle_id, row[0], journal)
            write_fleet_summary(con, vehicle_id, alarms, fleet_entry)
            enqueue_notifications(con, notifications, time.time())
            con.execute(
                "UPDATE vehicles SET journal_len=?, checkpoint=?, health_json=? WHERE vehicle_id=?",
                (new_len, checkpoint, stored_json(health), vehicle_id),
            )
