"""The vehicles a service instance monitors: one monitor per vehicle, ingest and alarm commands.

This is the stateful core under the routes, free of FastAPI so it can be driven directly (tests,
benchmarks, a replay tool). Per vehicle it keeps the live ``VehicleMonitor``, the bytes of its
last committed checkpoint and a lock that serialises that vehicle's batches and commands;
different vehicles proceed in parallel.

Ingest of one validated batch (issue 5, "Ingest"):

1. a sequence number already accepted is acknowledged again and not processed (same interval
   and sample count; anything else under a used number is a conflict);
2. a number below the last accepted one that was never accepted is refused (it lies in a
   recorded gap, and the monitor cannot go back in time); a batch starting before the end of
   the last accepted one is refused as times running backwards;
3. a number above ``last + 1`` is accepted and the skipped numbers are recorded as a gap (the
   first batch of a vehicle sets the origin, so no gap is recorded before it), unless it lies
   more than ``max_seq_jump`` above ``last``: a far-future number would otherwise turn every
   later batch into one "in a recorded gap" (:meth:`Fleet.resync` repairs such a numbering);
4. the monitor processes the batch; its checkpoint, health, fused angle, new journal entries
   and indicator samples are committed in one transaction (:meth:`Store.commit_batch`);
5. if anything fails between 4's start and the commit, the monitor is restored from the last
   committed checkpoint, so a rejected batch leaves the vehicle's state untouched;
6. after the commit the update goes to the Rerun bridge, off the request path.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from articulation.batches import (
    TIME_TOLERANCE_S,
    VEHICLE_ID_PATTERN,
    Batch,
    Block,
    grid_range,
    is_vehicle_id,
    runs_backwards,
)
from articulation.checkpoint import dumps, loads
from articulation.errors import DataError, ParameterError, StateError
from articulation.jsondata import json_ready
from articulation.layout import VEHICLE_SPEED_ID, Layout
from articulation.service.bridge import NullBridge, RerunBridge
from articulation.service.config import WebhookTarget
from articulation.service.depot import judge_depot_check
from articulation.service.documents import (
    angle_document,
    depot_check_document,
    health_document,
    indicator_document,
)
from articulation.service.notifications import notification_rows
from articulation.service.overview import fleet_entry
from articulation.service.problems import ConflictError, NotFoundError, UnavailableError
from articulation.service.store import (
    BatchCommit,
    BatchUsage,
    ResyncRecord,
    Store,
    VehicleRecord,
    lock_store,
)
from articulation.service.store.fleet_view import DAY_S

__all__ = [
    "ALARM_COMMANDS",
    "alarm_status_records",
    "alarm_summary",
    "batch_usage",
    "DEFAULT_MAX_SEQ_JUMP",
    "Fleet",
    "IngestOutcome",
    "VehicleSlot",
    "default_monitor_class",
    "rebased_checkpoint",
    "resync_offline",
]

log = logging.getLogger("articulation.service")
#: Longest KPI window, s (366 days of vehicle clock).
MAX_KPI_WINDOW_S = 366 * 86400.0
#: Operator commands on alarms and the engine method each maps to.
ALARM_COMMANDS = ("acknowledge", "shelve", "unshelve", "reset")
#: Default largest forward jump of a sequence number, batches (``Settings.max_seq_jump``).
DEFAULT_MAX_SEQ_JUMP = 100_000


def default_monitor_class():
    """The library's ``VehicleMonitor`` (imported late: the service package must import
    without it, and tests may inject another class with the same interface)."""
    from articulation.signal.monitor import VehicleMonitor

    return VehicleMonitor


@dataclass(frozen=True, slots=True)
class IngestOutcome:
    """Result of :meth:`Fleet.ingest`.

    ``status`` is ``"accepted"`` or ``"duplicate"``; ``gap`` the gap recorded before this
    batch, if any: ``(first_seq, last_seq, after_t_end_s, before_t_start_s)`` (skipped numbers,
    inclusive, and the vehicle-clock interval they would have covered); times in s.
    """

    vehicle_id: str
    seq: int
    status: str
    samples: int
    samples_processed: int
    t_start_s: float
    t_end_s: float
    last_seq: int
    gap: tuple[int, int, float | None, float] | None = None
    journal_entries: int = 0


@dataclass(slots=True)
class VehicleSlot:
    """Live state of one vehicle (guarded by ``lock``)."""

    vehicle_id: str
    monitor: Any
    checkpoint: bytes
    last_seq: int | None
    t_end_s: float | None
    last_snapshot_t_s: float | None
    lock: threading.Lock = field(default_factory=threading.Lock)


class Fleet:
    """Monitors, store and bridge of one service instance.

    Parameters
    ----------
    store : Store
    layout : Layout
        The channel catalogue batches are validated against and monitors are built for.
    monitor_class : class, optional
        ``VehicleMonitor`` or a class with the same interface (constructor
        ``(vehicle_id, layout)``, ``process``, ``state_dict``, ``from_state_dict``,
        ``health``, ``fused_angle``, ``alarms``, ``record_depot_check``; results as
        :mod:`articulation.signal.reports`,
        whose documents :mod:`.documents` builds); default :func:`default_monitor_class`.
    bridge : RerunBridge, optional
        Receives every committed ``MonitorUpdate`` with the ``HealthReport`` after it; default
        :class:`NullBridge`.
    health_snapshot_interval_s : float
        Vehicle-clock spacing of stored health snapshots, s.
    webhooks : sequence of WebhookTarget
        Where the alarm events of each commit are notified (put in the store's outbox with the
        commit, :mod:`articulation.service.notifications`).
    on_notify : callable, optional
        Called (no arguments) after a commit that put notifications in the outbox: the
        sender's ``wake``.
    """

    def __init__(
        self,
        store: Store,
        layout: Layout,
        monitor_class=None,
        bridge: RerunBridge | None = None,
        health_snapshot_interval_s: float = 60.0,
        clock: Callable[[], float] = time.time,
        webhooks: Sequence[WebhookTarget] = (),
        on_notify: Callable[[], None] | None = None,
    ) -> None:
        self.webhooks = tuple(webhooks)
        self.on_notify = on_notify
        self.store = store
        self.layout = layout
        self.monitor_class = monitor_class or default_monitor_class()
        self.bridge = bridge or NullBridge()
        self.snapshot_interval_s = float(health_snapshot_interval_s)
        self._slots: dict[str, VehicleSlot] = {}
        self._slots_lock = threading.Lock()
        self._clock = clock
        self.started_monotonic = time.monotonic()

    # -- vehicles ---------------------------------------------------------------------------

    def register(self, vehicle_id: str) -> bool:
        """Register a vehicle with a fresh monitor; False if it was registered already.

        Raises
        ------
        ParameterError
            ``vehicle_id`` is not a vehicle id (:data:`~articulation.batches.VEHICLE_ID_PATTERN`).
        """
        # The route's path parameter checks it too; the CLI and library callers come here.
        if not is_vehicle_id(vehicle_id):
            raise ParameterError(f"vehicle id {vehicle_id!r} does not match {VEHICLE_ID_PATTERN}")
        if self.store.vehicle(vehicle_id) is not None:
            return False
        mon = self.monitor_class(vehicle_id, self.layout)
        return self.store.add_vehicle(
            vehicle_id,
            dumps(mon.state_dict()),
            json_ready(health_document(mon.health()), nonfinite="null"),
            json_ready(angle_document(mon.fused_angle()), nonfinite="null"),
        )

    def slot(self, vehicle_id: str) -> VehicleSlot:
        """The live slot of a vehicle, restoring its monitor from the store on first use.

        Raises
        ------
        NotFoundError
            If the vehicle is not registered.
        UnavailableError
            If its checkpoint cannot be restored.
        """
        s = self._slots.get(vehicle_id)
        if s is not None:
            return s
        with self._slots_lock:
            s = self._slots.get(vehicle_id)
            if s is not None:
                return s
            rec = self.store.vehicle(vehicle_id)
            if rec is None:
                raise NotFoundError(f"unknown vehicle {vehicle_id!r}: register it first")
            ckpt = self.store.checkpoint(vehicle_id)
            s = VehicleSlot(
                vehicle_id,
                self._restore(vehicle_id, ckpt),
                ckpt,
                rec.last_seq,
                rec.last_t_end_s,
                rec.last_snapshot_t_s,
            )
            self._slots[vehicle_id] = s
            return s

    def _restore(self, vehicle_id: str, checkpoint: bytes):
        try:
            return self.monitor_class.from_state_dict(loads(checkpoint), self.layout)
        except Exception as exc:
            raise UnavailableError(
                f"vehicle {vehicle_id!r}: its monitor checkpoint cannot be "
                f"restored ({type(exc).__name__}: {exc})"
            ) from exc

    # -- ingest -----------------------------------------------------------------------------

    def ingest(
        self, vehicle_id: str, batch: Batch, *, max_seq_jump: int = DEFAULT_MAX_SEQ_JUMP
    ) -> IngestOutcome:
        """Process and persist one validated batch (steps in the module docstring).

        Raises
        ------
        NotFoundError
            Unknown vehicle.
        DataError
            Body and path name different vehicles, times run backwards, or the monitor refuses
            the batch; nothing is stored and the monitor is as before.
        ConflictError
            A used sequence number with different content, one inside a recorded gap, or one
            more than ``max_seq_jump`` above the last accepted one.
        """
        if batch.vehicle_id != vehicle_id:
            raise DataError(
                f"batch vehicle_id {batch.vehicle_id!r} differs from the vehicle "
                f"{vehicle_id!r} in the path"
            )
        slot = self.slot(vehicle_id)
        with slot.lock:
            prev = self.store.accepted_batch(vehicle_id, batch.seq)
            if prev is not None:
                same = (
                    prev.samples == batch.n_samples
                    and math.isclose(prev.t_start_s, batch.t_start_s, abs_tol=TIME_TOLERANCE_S)
                    and math.isclose(prev.t_end_s, batch.t_end_s, abs_tol=TIME_TOLERANCE_S)
                )
                if not same:
                    raise ConflictError(
                        f"seq {batch.seq} was already accepted with interval [{prev.t_start_s}, "
                        f"{prev.t_end_s}) s and {prev.samples} samples; this batch differs"
                    )
                return IngestOutcome(
                    vehicle_id,
                    batch.seq,
                    "duplicate",
                    prev.samples,
                    prev.samples_processed,
                    prev.t_start_s,
                    prev.t_end_s,
                    cast(int, slot.last_seq),
                )
            if slot.last_seq is not None and batch.seq < slot.last_seq:
                raise ConflictError(
                    f"seq {batch.seq} precedes the last accepted seq "
                    f"{slot.last_seq} and was never accepted: it lies in a "
                    f"recorded gap and can no longer be processed"
                )
            # The monitor refuses this too; the service answers from its record first, before
            # the monitor (any monitor_class) is touched and before the jump rule.
            if slot.t_end_s is not None and runs_backwards(slot.t_end_s, batch.t_start_s):
                raise DataError(
                    f"times run backwards: t_start_s {batch.t_start_s} is before "
                    f"the end of the last accepted batch ({slot.t_end_s} s)"
                )
            if slot.last_seq is not None and batch.seq - slot.last_seq > max_seq_jump:
                raise ConflictError(
                    f"seq {batch.seq} lies {batch.seq - slot.last_seq} past the last accepted "
                    f"seq {slot.last_seq}, more than max_seq_jump ({max_seq_jump}); nothing was "
                    f"stored. Resume from seq {slot.last_seq + 1}, or have a maintainer resync "
                    f"the vehicle's numbering"
                )
            gap = None
            if slot.last_seq is not None and batch.seq > slot.last_seq + 1:
                gap = (slot.last_seq + 1, batch.seq - 1)
            snapshot = (
                slot.last_snapshot_t_s is None
                or batch.t_end_s - slot.last_snapshot_t_s >= self.snapshot_interval_s
            )
            try:
                update = slot.monitor.process(batch)
                journal = [_record(e) for e in update.journal]
                ckpt = dumps(slot.monitor.state_dict())
                report = slot.monitor.health()
                # null as stored: a NaN in the health or the angle is an unknown value
                health = json_ready(health_document(report), nonfinite="null")
                angle = json_ready(angle_document(slot.monitor.fused_angle()), nonfinite="null")
                alarms = alarm_summary(slot.monitor.alarms)
                self.store.commit_batch(
                    BatchCommit(
                        vehicle_id,
                        batch.seq,
                        batch.t_start_s,
                        batch.t_end_s,
                        batch.n_samples,
                        int(update.samples),
                        ckpt,
                        health,
                        angle,
                        journal,
                        [indicator_document(i) for i in update.indicators],
                        gap,
                        snapshot,
                        self._clock(),
                        alarms,
                        batch_usage(batch, self.layout),
                        fleet_entry(health, alarms),
                        notifications := notification_rows(vehicle_id, journal, self.webhooks),
                    )
                )
            except BaseException:
                slot.monitor = self._restore(vehicle_id, slot.checkpoint)
                raise
            prev_end_s = slot.t_end_s
            self._notified(notifications)
            slot.checkpoint = ckpt
            slot.last_seq = batch.seq
            slot.t_end_s = batch.t_end_s
            if snapshot:
                slot.last_snapshot_t_s = batch.t_end_s
        try:
            self.bridge.submit(update, report)
        except Exception:  # noqa: BLE001 - a live view must never fail an accepted batch
            log.exception("bridge.submit failed for %s seq %s", vehicle_id, batch.seq)
        gap_out = None if gap is None else (*gap, prev_end_s, batch.t_start_s)
        return IngestOutcome(
            vehicle_id,
            batch.seq,
            "accepted",
            batch.n_samples,
            int(update.samples),
            batch.t_start_s,
            batch.t_end_s,
            batch.seq,
            gap_out,
            len(journal),
        )

    def resync(
        self,
        vehicle_id: str,
        next_seq: int,
        *,
        who: str,
        reason: str,
        max_seq_jump: int = DEFAULT_MAX_SEQ_JUMP,
    ) -> ResyncRecord:
        """Let a vehicle's numbering continue at ``next_seq`` (maintainer action, recorded).

        See :meth:`Store.resync_seq`: batches numbered ``next_seq`` or above leave the
        numbering, gaps above it close, and the next batch may carry ``next_seq``. The
        monitor is not touched: the next batch must still start at or after the end of the
        last one processed (its clock cannot go back).

        Raises
        ------
        NotFoundError
            Unknown vehicle.
        DataError
            ``next_seq`` out of range, or an empty ``reason`` (the rule of
            :meth:`Store.resync_seq`).
        ConflictError
            The move would take too many batches out, or jump more than ``max_seq_jump``.
        """
        slot = self.slot(vehicle_id)
        with slot.lock:
            rec = _resync_store(
                self.store, vehicle_id, next_seq, who=who, reason=reason, max_seq_jump=max_seq_jump
            )
            # The committed checkpoint is the live monitor's, with the new last seq.
            slot.checkpoint = self.store.checkpoint(vehicle_id)
            slot.monitor = self._restore(vehicle_id, slot.checkpoint)
            slot.last_seq = rec.last_seq
        log.warning(
            "vehicle %s: sequence numbering resynced by %s from last_seq %s to %s "
            "(%d batches and %d gaps moved): %s",
            vehicle_id,
            who,
            rec.previous_last_seq,
            rec.last_seq,
            len(rec.moved_batches),
            len(rec.closed_gaps),
            reason,
        )
        return rec

    # -- alarms -----------------------------------------------------------------------------

    def alarm_statuses(self, vehicle_id: str) -> list[dict]:
        """Every known alarm of a vehicle with its status, priority and whether it is shown."""
        slot = self.slot(vehicle_id)
        with slot.lock:
            return alarm_status_records(slot.monitor.alarms)

    def alarm_kpis(self, vehicle_id: str, t0_s: float | None, t1_s: float | None) -> dict:
        """Alarm KPIs over ``[t0_s, t1_s)`` (s; default the vehicle's accepted span, at most the
        last :data:`MAX_KPI_WINDOW_S`)."""
        slot = self.slot(vehicle_id)
        rec = cast(VehicleRecord, self.store.vehicle(vehicle_id))  # slot() found it
        t1 = rec.last_t_end_s if t1_s is None else t1_s
        t0 = t0_s
        if t0 is None and t1 is not None and rec.first_t_start_s is not None:
            t0 = max(rec.first_t_start_s, t1 - MAX_KPI_WINDOW_S)
        if t0 is None or t1 is None:
            raise ConflictError(
                f"vehicle {vehicle_id!r} has no accepted data yet: give t0_s and t1_s"
            )
        if not t1 > t0:
            raise DataError(f"t1_s ({t1}) must be after t0_s ({t0})")
        if t1 - t0 > MAX_KPI_WINDOW_S:
            # The KPIs bin the window in 10-min intervals: bound the work a query can ask for.
            raise DataError(
                f"a KPI window may span at most {MAX_KPI_WINDOW_S:g} s (366 days), "
                f"spans {t1 - t0:g} s"
            )
        with slot.lock:
            k = slot.monitor.alarms.kpis(t0, t1)
        d = {f.name: getattr(k, f.name) for f in dataclasses.fields(k)}
        d["top"] = [{"alarm_id": a, "count": n} for a, n in d["top"]]
        return json_ready(d, nonfinite="null")  # NaN: no activation to take a share or mean of

    def alarm_command(
        self, vehicle_id: str, alarm_id: str, command: str, who: str, **kwargs
    ) -> list[dict]:
        """Apply an operator command to an alarm and persist its journal entries atomically.

        Parameters
        ----------
        vehicle_id, alarm_id : str
        command : str
            One of :data:`ALARM_COMMANDS`.
        who : str
            The authenticated maintainer (journaled).
        **kwargs
            ``comment`` (acknowledge); ``until_s`` or ``duration_s`` and ``reason`` (shelve,
            s on the vehicle clock / s from now); ``reason`` (unshelve); ``action`` and
            ``work_order_id`` (reset).

        Returns
        -------
        list of dict
            The journal records appended.

        Raises
        ------
        NotFoundError
            Unknown vehicle or alarm.
        ConflictError / StateError
            The alarm's state does not allow the command (nothing changes).

        Notes
        -----
        Commands are stamped with the vehicle clock's *now*: the later of the alarm engine's
        clock and the end of the last accepted batch, so a command never precedes data the
        engine has seen and the next batch never precedes the command.
        """
        if command not in ALARM_COMMANDS:
            raise NotFoundError(f"unknown alarm command {command!r}; known: {ALARM_COMMANDS}")
        slot = self.slot(vehicle_id)
        with slot.lock:
            eng = slot.monitor.alarms
            if alarm_id not in eng.alarm_ids:
                raise NotFoundError(f"vehicle {vehicle_id!r} has no alarm {alarm_id!r}")
            t = max(eng.now_s, slot.t_end_s if slot.t_end_s is not None else -math.inf)
            if not math.isfinite(t):
                raise ConflictError(f"vehicle {vehicle_id!r} has no accepted data yet")
            try:
                if command == "acknowledge":
                    entries = eng.acknowledge(alarm_id, who, kwargs.get("comment", ""), t_s=t)
                elif command == "shelve":
                    until = kwargs.get("until_s")
                    if until is None:
                        until = t + float(kwargs["duration_s"])
                    entries = eng.shelve(alarm_id, until, kwargs["reason"], who, t_s=t)
                elif command == "unshelve":
                    entries = eng.unshelve(alarm_id, who, kwargs.get("reason", ""), t_s=t)
                else:
                    entries = eng.reset(
                        alarm_id, who, kwargs["action"], kwargs["work_order_id"], t_s=t
                    )
                records = [_record(e) for e in entries]
                ckpt = dumps(slot.monitor.state_dict())
                health = json_ready(health_document(slot.monitor.health()), nonfinite="null")
                alarms = alarm_summary(eng)
                notifications = notification_rows(vehicle_id, records, self.webhooks)
                self.store.commit_command(
                    vehicle_id,
                    records,
                    ckpt,
                    health,
                    alarms,
                    fleet_entry(health, alarms),
                    notifications,
                )
            except BaseException:
                slot.monitor = self._restore(vehicle_id, slot.checkpoint)
                raise
            self._notified(notifications)
            slot.checkpoint = ckpt
        return json_ready(records, nonfinite="null")  # as the journal stores them

    # -- depot checks -----------------------------------------------------------------------

    def depot_check(
        self,
        vehicle_id: str,
        batch: Batch,
        *,
        who: str,
        new_reference: frozenset[str] = frozenset(),
    ) -> tuple[int, dict, list[dict]]:
        """Judge a recorded depot check against the blocks' references, give its verdict to
        the vehicle's monitor (the blocks' ``lost_thickness`` alarms and health,
        :meth:`VehicleMonitor.record_depot_check`) and record it, with the journal entries and
        the checkpoint, in one transaction (:meth:`Store.commit_depot_check`).

        Returns (check id, the check's document, the journal records it appended).

        Raises
        ------
        NotFoundError
            Unknown vehicle.
        DataError
            The batch names another vehicle, or ``new_reference`` an unknown block.
        ConflictError
            A check over the same interval is recorded already; nothing changes.
        """
        if batch.vehicle_id != vehicle_id:
            raise DataError(
                f"batch vehicle_id {batch.vehicle_id!r} differs from the vehicle "
                f"{vehicle_id!r} in the path"
            )
        slot = self.slot(vehicle_id)
        with slot.lock:
            prev = self.store.depot_check_over(vehicle_id, batch.t_start_s, batch.t_end_s)
            if prev is not None:
                raise ConflictError(
                    f"a depot check over [{batch.t_start_s}, {batch.t_end_s}) s is recorded "
                    f"already (check {prev.check_id}, verdict {prev.verdict})"
                )
            result, references = judge_depot_check(
                batch, self.layout, self.store.depot_references(vehicle_id), new_reference
            )
            document = depot_check_document(result, references)
            try:
                records = [_record(e) for e in slot.monitor.record_depot_check(result)]
                ckpt = dumps(slot.monitor.state_dict())
                health = json_ready(health_document(slot.monitor.health()), nonfinite="null")
                alarms = alarm_summary(slot.monitor.alarms)
                check_id = self.store.commit_depot_check(
                    vehicle_id,
                    who=who,
                    t_start_s=batch.t_start_s,
                    t_end_s=batch.t_end_s,
                    verdict=result.verdict.value,
                    document=document,
                    journal=records,
                    checkpoint=ckpt,
                    health=health,
                    recorded_unix_s=self._clock(),
                    alarms=alarms,
                    fleet_entry=fleet_entry(health, alarms),
                    notifications=(
                        notifications := notification_rows(vehicle_id, records, self.webhooks)
                    ),
                )
            except BaseException:
                slot.monitor = self._restore(vehicle_id, slot.checkpoint)
                raise
            self._notified(notifications)
            slot.checkpoint = ckpt
        return check_id, document, json_ready(records, nonfinite="null")

    def _notified(self, notifications: Sequence) -> None:
        if notifications and self.on_notify is not None:
            self.on_notify()

    # -- housekeeping -----------------------------------------------------------------------

    def warm_up(self) -> None:
        """Restore every registered vehicle's monitor and run one all-zero batch through a
        throwaway monitor, so the first real batches do not pay for restoring checkpoints and
        loading compiled kernels (measured: about 0.4 s for the first batch of a process).
        A vehicle whose checkpoint cannot be restored is logged and left out (it answers 503)."""
        for rec in self.store.vehicles():
            try:
                self.slot(rec.vehicle_id)
            except UnavailableError:
                # One unrestorable vehicle must not keep the fleet down: it answers 503.
                log.error("vehicle %s: monitor not restorable", rec.vehicle_id, exc_info=True)
        blocks = {}
        for ch in self.layout.channels:
            if ch.is_event:
                blocks[ch.id] = Block(np.zeros(0))
            else:
                k0, k1 = grid_range(0.0, 1.0, cast(float, ch.rate_hz))
                blocks[ch.id] = Block(np.zeros(k1 - k0), None, k0)
        try:
            self.monitor_class("warm-up", self.layout).process(
                Batch("warm-up", 0, 0.0, 1.0, blocks)
            )
        except Exception:  # noqa: BLE001 - warming is an optimisation, never a reason to fail
            log.warning("monitor warm-up batch failed", exc_info=True)

    def loaded(self) -> list[str]:
        """Vehicles whose monitors are in memory."""
        return sorted(self._slots)


def _status_record(aid: str, st) -> dict:
    """One alarm's status, priority and whether it is shown, as plain data (NaN as None)."""
    return json_ready(
        {
            "alarm_id": aid,
            "lifecycle": str(st.lifecycle),
            "condition_active": st.condition_active,
            "latched": st.latched,
            "annunciated": st.annunciated,
            "priority": int(st.priority),
            "value": st.value,
            "active_since_s": st.active_since_s,
            "shelved": st.shelved,
            "shelved_until_s": st.shelved_until_s if st.shelved else None,
            "shelve_reason": st.shelve_reason,
            "suppressed": st.suppressed,
            "out_of_service": st.out_of_service,
        },
        nonfinite="null",
    )  # NaN: no value


def alarm_status_records(engine) -> list[dict]:
    """Every alarm of an alarm engine with its status, priority and whether it is shown, as
    plain data (NaN values as None)."""
    return [_status_record(aid, engine.state(aid)) for aid in engine.alarm_ids]


def alarm_summary(engine) -> list[dict]:
    """The alarms the fleet page counts: those not ``NORMAL``, and the shelved ones (the
    records of :func:`alarm_status_records`). Runs with every commit: only those records are
    built (a healthy vehicle's 72 alarms cost 0.7 ms as records, against 67 ms of monitor work
    per 10 s batch)."""
    out = []
    for aid in engine.alarm_ids:
        st = engine.state(aid)
        if str(st.lifecycle) != "NORMAL" or st.shelved:
            out.append(_status_record(aid, st))
    return out


def batch_usage(batch: Batch, layout: Layout) -> BatchUsage:
    """Operating time and distance of a batch (:class:`~articulation.service.store.BatchUsage`):
    the batch's interval is in service; the distance integrates the valid samples of the speed
    channel (m/s) over it, their mean times the duration (NaN without a valid sample)."""
    duration_s = max(batch.t_end_s - batch.t_start_s, 0.0)
    block = batch.blocks.get(VEHICLE_SPEED_ID)
    distance_m = math.nan
    if block is not None and block.values.size:
        values = np.asarray(block.values, dtype=float)
        ok = np.isfinite(values) if block.valid is None else (block.valid & np.isfinite(values))
        if ok.any():
            distance_m = float(np.abs(values[ok]).mean()) * duration_s
    return BatchUsage(int(math.floor(batch.t_start_s / DAY_S)), duration_s, distance_m)


def _record(entry) -> dict:
    """Plain-data form of an alarm-journal entry (``Transition.to_record`` or ``to_dict``)."""
    to_record = getattr(entry, "to_record", None) or getattr(entry, "to_dict", None)
    if to_record is not None:
        return to_record()
    if isinstance(entry, dict):
        return entry
    raise DataError(f"cannot persist a journal entry of type {type(entry).__name__}")


def rebased_checkpoint(checkpoint: bytes, last_seq: int | None) -> bytes:
    """A monitor checkpoint whose last processed sequence number is ``last_seq`` (-1: none).

    The monitor refuses a batch numbered at or below the last one it processed, so a resync
    that moves the numbering back must move the monitor's too; nothing else changes.
    """
    state = loads(checkpoint)
    if "seq" in state:
        state["seq"] = -1 if last_seq is None else int(last_seq)
    return dumps(state)


def _resync_store(
    store: Store, vehicle_id: str, next_seq: int, *, who: str, reason: str, max_seq_jump: int
) -> ResyncRecord:
    """The store's resync (:meth:`Store.resync_seq` states its rule) with the monitor's own
    last seq moved along, for :meth:`Fleet.resync` and :func:`resync_offline` alike; a refused
    move is the service's ConflictError (409 over REST)."""
    try:
        return store.resync_seq(
            vehicle_id,
            next_seq,
            who=who,
            reason=reason,
            max_seq_jump=max_seq_jump,
            rebase=rebased_checkpoint,
        )
    except StateError as exc:
        raise ConflictError(str(exc)) from None


def resync_offline(
    data_dir,
    vehicle_id: str,
    next_seq: int,
    *,
    who: str,
    reason: str,
    db_filename: str = "articulation.sqlite3",
    max_seq_jump: int = DEFAULT_MAX_SEQ_JUMP,
    store: str | None = None,
) -> ResyncRecord:
    """:meth:`Fleet.resync` for the command line, on a store no service is running on: the
    SQLite file ``db_filename`` in ``data_dir``, or the PostgreSQL URL ``store``.

    Takes the store's one-process lock first (:func:`~articulation.service.store.lock_store`):
    a running service keeps each vehicle's position in memory, so changing the store under it
    would be undone or contradicted; use ``POST /v1/vehicles/{id}/resync`` then.

    Raises
    ------
    StateError
        A service holds the data directory.
    NotFoundError
        Unknown vehicle.
    DataError / ConflictError
        As :meth:`Fleet.resync`; nothing changes.
    """
    try:
        lock = lock_store(store or Path(data_dir) / db_filename, data_dir)
    except StateError as exc:
        raise StateError(
            f"{exc}: while the service runs, resync through its REST route "
            f"POST /v1/vehicles/{vehicle_id}/resync"
        ) from None
    try:
        opened = Store(store or Path(data_dir) / db_filename)
        try:
            if opened.vehicle(vehicle_id) is None:
                raise NotFoundError(f"unknown vehicle {vehicle_id!r}")
            return _resync_store(
                opened, vehicle_id, next_seq, who=who, reason=reason, max_seq_jump=max_seq_jump
            )
        finally:
            opened.close()
    finally:
        lock.release()
