"""Alarm engine after ISA-18.2 / IEC 62682 and OPC UA Part 9 (ISO 13374 advisory generation).

Detectors (e.g. :mod:`articulation.signal.health`) emit *conditions*; this module owns what an
alarm does with them. The design follows ``docs/research/condition-monitoring-anchors.md``
section 2 and design points 2, 3 and 7; ``docs/health-and-alarms.md`` has the full tables.

Lifecycle (main axis, ISA-18.2 state diagram)::

    NORMAL --condition--> ACTIVE_UNACKED --ack--> ACTIVE_ACKED --clear--> NORMAL
                          ACTIVE_UNACKED --clear--> RETURNED_UNACKED --ack--> NORMAL
                          RETURNED_UNACKED --condition--> ACTIVE_UNACKED

Orthogonal states: *shelved* (until a time, with reason and who; released automatically at
expiry), *suppressed by design* (while the condition's inputs are invalid; the lifecycle is
frozen and nothing is annunciated), *out of service* (by a maintainer; conditions are ignored).
A *latching* alarm (OPC UA LatchedState; wear at action level and above, design point 3) stays
active after its condition clears until a reset that carries a maintenance record; the reset is
refused while the condition is active. Nuisance-alarm handling (anchors note section 2.2):
a deadband on the value (the alarm clears only once the value is back past the limit by the
deadband), an on-delay and an off-delay in seconds of condition time.

:func:`next_alarm_state` is the pure transition function; :class:`AlarmEngine` holds every alarm
of a vehicle and an append-only :class:`AlarmJournal` of every transition; :func:`alarm_kpis`
computes the EEMUA 191 / ISA-18.2 performance figures from a journal.
"""

from __future__ import annotations

import enum
import math
from collections import Counter
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from articulation.errors import ConfigError, DataError, ParameterError, StateError
from articulation.signal.health import LEVELS, Direction, HealthAssessment, HealthState

__all__ = [
    "ACTIVE_STATES",
    "Acknowledge",
    "AlarmEngine",
    "AlarmJournal",
    "AlarmKpis",
    "AlarmPolicy",
    "AlarmState",
    "AlarmStatus",
    "Aspect",
    "Cause",
    "Condition",
    "Lifecycle",
    "Priority",
    "RemoveFromService",
    "Reset",
    "ReturnToService",
    "Shelve",
    "Tick",
    "Transition",
    "Unshelve",
    "alarm_kpis",
    "conditions_from_assessment",
    "next_alarm_state",
    "replay_journal",
]


class Lifecycle(enum.StrEnum):
    """Main-axis alarm state (ISA-18.2)."""

    NORMAL = "NORMAL"
    ACTIVE_UNACKED = "ACTIVE_UNACKED"  # UNACK
    ACTIVE_ACKED = "ACTIVE_ACKED"  # ACKED
    RETURNED_UNACKED = "RETURNED_UNACKED"  # RTNUN


#: Lifecycle states in which the alarm is active.
ACTIVE_STATES = frozenset({Lifecycle.ACTIVE_UNACKED, Lifecycle.ACTIVE_ACKED})


class Priority(enum.IntEnum):
    """Alarm priority. Target mix about 80 % low / 15 % medium / 5 % high (EEMUA 191, anchors
    note section (b)); ``CRITICAL`` is for conditions that need an immediate driver or control
    response, such as a proportional valve stuck open (loss of damping, paper section 3)."""

    LOW = 1
    MEDIUM = 2
    HIGH = 3
    CRITICAL = 4


class Aspect(enum.StrEnum):
    """Which part of an alarm's state a journal entry changes."""

    LIFECYCLE = "lifecycle"  # NORMAL / ACTIVE_UNACKED / ACTIVE_ACKED / RETURNED_UNACKED
    CONDITION = "condition"  # ACTIVE / INACTIVE while the lifecycle is held by a latch
    SHELVING = "shelving"  # UNSHELVED / SHELVED
    SUPPRESSION = "suppression"  # UNSUPPRESSED / SUPPRESSED_BY_DESIGN
    SERVICE = "service"  # IN_SERVICE / OUT_OF_SERVICE


class Cause(enum.StrEnum):
    """What caused a transition."""

    CONDITION = "condition"
    ACK = "ack"
    SHELVE = "shelve"
    UNSHELVE = "unshelve"
    SUPPRESS = "suppress"
    RESET = "reset"
    OUT_OF_SERVICE = "out_of_service"


_SYSTEM = "system"


# --------------------------------------------------------------------------------------------
# Inputs: conditions and commands
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Condition:
    """One detector report for one alarm.

    Parameters
    ----------
    alarm_id : str
        Alarm identifier, e.g. ``bearing.radial_play.action``.
    t_s : float
        Condition time, s (vehicle clock).
    active : bool
        The detector's decision that the alarm condition holds (e.g. value beyond the limit).
    value : float
        The monitored value, in its unit (journaled; used by the deadband).
    priority : Priority
        Priority the alarm takes when it activates.
    valid : bool
        False when the inputs are invalid (faulty sensor, outside the operating window,
        baseline not learnt): the alarm is then suppressed by design.
    limit : float
        The limit the detector compared against, value unit; NaN disables the deadband.
    """

    alarm_id: str
    t_s: float
    active: bool
    value: float = math.nan
    priority: Priority = Priority.LOW
    valid: bool = True
    limit: float = math.nan


@dataclass(frozen=True, slots=True)
class Acknowledge:
    """Operator acknowledgement: ``who`` (non-empty) and an optional comment."""

    who: str
    comment: str = ""


@dataclass(frozen=True, slots=True)
class Shelve:
    """Timed shelving: hidden from annunciation until ``until_s`` (s, vehicle clock)."""

    until_s: float
    reason: str
    who: str


@dataclass(frozen=True, slots=True)
class Unshelve:
    """Manual release of a shelved alarm before its expiry."""

    who: str
    reason: str = ""


@dataclass(frozen=True, slots=True)
class RemoveFromService:
    """Take an alarm out of service (maintainer; e.g. joint removed, bus in the workshop)."""

    who: str
    reason: str


@dataclass(frozen=True, slots=True)
class ReturnToService:
    """Put an out-of-service alarm back in service."""

    who: str
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Reset:
    """Reset of a latched alarm with its maintenance record: who, what was done, work order."""

    who: str
    action: str
    work_order_id: str


@dataclass(frozen=True, slots=True)
class Tick:
    """Advance time only (releases expired shelves)."""


_Event = (
    Condition | Acknowledge | Shelve | Unshelve | RemoveFromService | ReturnToService | Reset | Tick
)


@dataclass(frozen=True, slots=True)
class AlarmPolicy:
    """Per-alarm configuration.

    Parameters
    ----------
    direction : Direction
        Whether the alarm is on a high (rising) or a low (falling) value; sets the deadband side.
    deadband : float
        Absolute deadband, value unit (>= 0).
    deadband_fraction : float
        Deadband as a fraction of ``|limit|`` (>= 0); the larger of the two applies. Default 2 %
        (anchors note section (b)); size it up to the measurement uncertainty where larger.
    on_delay_s : float
        The condition must hold continuously this long before the alarm activates, s (>= 0).
    off_delay_s : float
        The clear condition (inactive and past the deadband) must hold this long before the
        alarm clears, s (>= 0).
    latching : bool
        Keep the alarm active after the condition clears until a :class:`Reset`.
    """

    direction: Direction = Direction.RISING
    deadband: float = 0.0
    deadband_fraction: float = 0.02
    on_delay_s: float = 0.0
    off_delay_s: float = 0.0
    latching: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", Direction(self.direction))
        for name in ("deadband", "deadband_fraction", "on_delay_s", "off_delay_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"AlarmPolicy.{name} must be finite and >= 0, was {v!r}")


# --------------------------------------------------------------------------------------------
# State and transitions
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AlarmStatus:
    """Observable state of an alarm (what the journal must be able to reproduce)."""

    alarm_id: str
    lifecycle: Lifecycle
    condition_active: bool
    shelved: bool
    shelved_until_s: float | None  # None while not shelved
    suppressed: bool
    out_of_service: bool


@dataclass(frozen=True, slots=True)
class AlarmState:
    """Full state of one alarm: observable state plus the delay timers.

    Invariants (checked by the tests): ``condition_active`` implies an active lifecycle; an
    active lifecycle without an active condition only exists under a latching policy; shelving
    fields are set exactly when shelved.

    Attributes
    ----------
    alarm_id : str
    lifecycle : Lifecycle
    condition_active : bool
        Condition after deadband and delays.
    priority : Priority
        Priority of the last valid condition.
    value : float
        Last valid condition value, value unit.
    last_t_s : float
        Time of the last input processed, s (-inf before any).
    raise_pending_since_s, clear_pending_since_s : float
        Start of a running on-delay / off-delay, s (NaN if none).
    active_since_s : float
        When the lifecycle last became active, s (NaN while not active).
    shelved : bool
    shelved_until_s : float
        Shelve expiry, s (NaN while not shelved).
    shelve_reason, shelved_by : str
    suppressed : bool
    out_of_service : bool
    service_reason, service_by : str
    """

    alarm_id: str
    lifecycle: Lifecycle = Lifecycle.NORMAL
    condition_active: bool = False
    priority: Priority = Priority.LOW
    value: float = math.nan
    last_t_s: float = -math.inf
    raise_pending_since_s: float = math.nan
    clear_pending_since_s: float = math.nan
    active_since_s: float = math.nan
    shelved: bool = False
    shelved_until_s: float = math.nan
    shelve_reason: str = ""
    shelved_by: str = ""
    suppressed: bool = False
    out_of_service: bool = False
    service_reason: str = ""
    service_by: str = ""

    @property
    def annunciated(self) -> bool:
        """Shown to people: not NORMAL, and neither shelved, suppressed nor out of service."""
        return (
            self.lifecycle is not Lifecycle.NORMAL
            and not (self.shelved or self.suppressed or self.out_of_service)
        )

    @property
    def latched(self) -> bool:
        """Held active by the latch although the condition has cleared (reset needed)."""
        return self.lifecycle in ACTIVE_STATES and not self.condition_active

    def status(self) -> AlarmStatus:
        """Observable part of the state."""
        return AlarmStatus(
            self.alarm_id,
            self.lifecycle,
            self.condition_active,
            self.shelved,
            self.shelved_until_s if self.shelved else None,
            self.suppressed,
            self.out_of_service,
        )

    def to_dict(self) -> dict:
        """Plain-data form (strings, bools, floats, ints)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["lifecycle"] = str(self.lifecycle)
        d["priority"] = int(self.priority)
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> AlarmState:
        """Inverse of :meth:`to_dict`."""
        kw = dict(d)
        kw["lifecycle"] = Lifecycle(kw["lifecycle"])
        kw["priority"] = Priority(int(kw["priority"]))
        return cls(**kw)


@dataclass(frozen=True, slots=True)
class Transition:
    """One journal entry: a change of one aspect of one alarm.

    Attributes
    ----------
    t_s : float
        When, s (vehicle clock). Shelve expiries carry the expiry time.
    alarm_id : str
    aspect : Aspect
    from_state, to_state : str
        Values of the aspect before and after.
    cause : Cause
    who : str
        ``system`` for automatic transitions.
    why : str
        Comment, reason or maintenance action.
    value : float
        Alarm value at the time, value unit (NaN if none yet).
    priority : Priority
    until_s : float
        Shelve expiry for a shelve entry, s (NaN otherwise).
    work_order_id : str
        Work order of a reset.
    seq : int
        Position in the journal (assigned on append; -1 before).
    """

    t_s: float
    alarm_id: str
    aspect: Aspect
    from_state: str
    to_state: str
    cause: Cause
    who: str = _SYSTEM
    why: str = ""
    value: float = math.nan
    priority: Priority = Priority.LOW
    until_s: float = math.nan
    work_order_id: str = ""
    seq: int = -1

    def to_record(self) -> dict:
        """Plain-data form."""
        d = asdict(self)
        d["aspect"], d["cause"] = str(self.aspect), str(self.cause)
        d["priority"] = int(self.priority)
        return d

    @classmethod
    def from_record(cls, d: Mapping) -> Transition:
        """Inverse of :meth:`to_record`."""
        kw = dict(d)
        kw["aspect"], kw["cause"] = Aspect(kw["aspect"]), Cause(kw["cause"])
        kw["priority"] = Priority(int(kw["priority"]))
        return cls(**kw)


def _tr(st: AlarmState, t_s, aspect, frm, to, cause, who=_SYSTEM, why="", **kw) -> Transition:
    return Transition(float(t_s), st.alarm_id, aspect, str(frm), str(to), cause, who, why,
                      st.value, st.priority, **kw)


def _require_text(**kw) -> None:
    for name, v in kw.items():
        if not isinstance(v, str) or not v.strip():
            raise ParameterError(f"{name} must be a non-empty string, was {v!r}")


def _deadband_passed(value: float, limit: float, policy: AlarmPolicy) -> bool:
    """True once the value is back inside the limit by the deadband (or no limit is known)."""
    if math.isnan(limit):
        return True
    band = max(policy.deadband, policy.deadband_fraction * abs(limit))
    # A NaN value never passes: an active alarm stays active until a real value says otherwise.
    return bool(policy.direction.sign * (limit - value) >= band)


def _activate(st: AlarmState, c: Condition, t: float, trs: list) -> AlarmState:
    st = replace(st, condition_active=True, raise_pending_since_s=math.nan,
                 clear_pending_since_s=math.nan)
    if st.lifecycle in ACTIVE_STATES:  # latch held: only the condition comes back
        trs.append(_tr(st, t, Aspect.CONDITION, "INACTIVE", "ACTIVE", Cause.CONDITION,
                       why="condition active again while latched"))
        return st
    trs.append(_tr(st, t, Aspect.LIFECYCLE, st.lifecycle, Lifecycle.ACTIVE_UNACKED,
                   Cause.CONDITION, why="condition active"))
    return replace(st, lifecycle=Lifecycle.ACTIVE_UNACKED, active_since_s=t)


def _clear(st: AlarmState, policy: AlarmPolicy, t: float, trs: list) -> AlarmState:
    st = replace(st, condition_active=False, raise_pending_since_s=math.nan,
                 clear_pending_since_s=math.nan)
    if policy.latching:
        trs.append(_tr(st, t, Aspect.CONDITION, "ACTIVE", "INACTIVE", Cause.CONDITION,
                       why="condition returned; latched until reset"))
        return st
    to = (Lifecycle.RETURNED_UNACKED if st.lifecycle is Lifecycle.ACTIVE_UNACKED
          else Lifecycle.NORMAL)
    trs.append(_tr(st, t, Aspect.LIFECYCLE, st.lifecycle, to, Cause.CONDITION,
                   why="condition returned to normal"))
    return replace(st, lifecycle=to, active_since_s=math.nan)


def _on_condition(st: AlarmState, c: Condition, policy: AlarmPolicy, t: float, trs: list):
    no_timers = {"raise_pending_since_s": math.nan, "clear_pending_since_s": math.nan}
    if st.out_of_service:
        return replace(st, **no_timers)
    if not c.valid:
        if not st.suppressed:
            trs.append(_tr(st, t, Aspect.SUPPRESSION, "UNSUPPRESSED", "SUPPRESSED_BY_DESIGN",
                           Cause.SUPPRESS, why="condition inputs invalid"))
        # Invalid data break the continuity that the delays require: timers restart.
        return replace(st, suppressed=True, **no_timers)
    st = replace(st, value=float(c.value), priority=Priority(c.priority))
    if st.suppressed:
        trs.append(_tr(st, t, Aspect.SUPPRESSION, "SUPPRESSED_BY_DESIGN", "UNSUPPRESSED",
                       Cause.SUPPRESS, why="condition inputs valid again"))
        st = replace(st, suppressed=False)
    if not st.condition_active:
        if not c.active:
            return replace(st, raise_pending_since_s=math.nan)
        since = t if math.isnan(st.raise_pending_since_s) else st.raise_pending_since_s
        if t - since >= policy.on_delay_s:
            return _activate(st, c, t, trs)
        return replace(st, raise_pending_since_s=since)
    if c.active or not _deadband_passed(float(c.value), float(c.limit), policy):
        return replace(st, clear_pending_since_s=math.nan)
    since = t if math.isnan(st.clear_pending_since_s) else st.clear_pending_since_s
    if t - since >= policy.off_delay_s:
        return _clear(st, policy, t, trs)
    return replace(st, clear_pending_since_s=since)


def next_alarm_state(
    prev: AlarmState, event: _Event, policy: AlarmPolicy, t_s: float
) -> tuple[AlarmState, tuple[Transition, ...]]:
    """Pure transition function of one alarm.

    Parameters
    ----------
    prev : AlarmState
        State before the event (never modified).
    event : Condition or command
        A :class:`Condition` (its ``t_s`` must equal ``t_s``) or one of :class:`Acknowledge`,
        :class:`Shelve`, :class:`Unshelve`, :class:`RemoveFromService`,
        :class:`ReturnToService`, :class:`Reset`, :class:`Tick`.
    policy : AlarmPolicy
        The alarm's configuration.
    t_s : float
        Time of the event, s; not before ``prev.last_t_s``.

    Returns
    -------
    new_state : AlarmState
    transitions : tuple of Transition
        In order; unsequenced (``seq = -1``). An expired shelve is released first, stamped
        with its expiry time.

    Raises
    ------
    StateError
        For a command the state does not allow (ack of an alarm that needs none, reset of a
        non-latched or still-active alarm, shelve of a shelved alarm, ...). Nothing changes.
    """
    t = float(t_s)
    if not math.isfinite(t):
        raise ParameterError(f"t_s must be finite, was {t_s!r}")
    if t < prev.last_t_s:
        raise DataError(
            f"alarm {prev.alarm_id!r}: t_s {t!r} precedes the last input at {prev.last_t_s!r}"
        )
    trs: list[Transition] = []
    st = prev
    if st.shelved and st.shelved_until_s <= t:
        trs.append(_tr(st, st.shelved_until_s, Aspect.SHELVING, "SHELVED", "UNSHELVED",
                       Cause.UNSHELVE, why="shelve expired"))
        st = replace(st, shelved=False, shelved_until_s=math.nan, shelve_reason="", shelved_by="")
    aid, lc = st.alarm_id, st.lifecycle
    if isinstance(event, Condition):
        if event.alarm_id != aid:
            raise ParameterError(f"condition for {event.alarm_id!r} given to alarm {aid!r}")
        if float(event.t_s) != t:
            raise DataError(f"condition time {event.t_s!r} differs from t_s {t!r}")
        st = _on_condition(st, event, policy, t, trs)
    elif isinstance(event, Acknowledge):
        _require_text(who=event.who)
        if lc is Lifecycle.ACTIVE_UNACKED:
            to = Lifecycle.ACTIVE_ACKED
        elif lc is Lifecycle.RETURNED_UNACKED:
            to = Lifecycle.NORMAL
        else:
            raise StateError(f"cannot acknowledge alarm {aid!r} in state {lc}: nothing to ack")
        trs.append(_tr(st, t, Aspect.LIFECYCLE, lc, to, Cause.ACK, event.who, event.comment))
        st = replace(st, lifecycle=to,
                     active_since_s=st.active_since_s if to in ACTIVE_STATES else math.nan)
    elif isinstance(event, Shelve):
        _require_text(who=event.who, reason=event.reason)
        if st.shelved:
            raise StateError(
                f"cannot shelve alarm {aid!r} in state {lc}: already shelved until "
                f"{st.shelved_until_s!r} s"
            )
        if not (math.isfinite(event.until_s) and event.until_s > t):
            raise ParameterError(
                f"until_s must be finite and after t_s={t!r}, was {event.until_s!r}"
            )
        trs.append(_tr(st, t, Aspect.SHELVING, "UNSHELVED", "SHELVED", Cause.SHELVE, event.who,
                       event.reason, until_s=float(event.until_s)))
        st = replace(st, shelved=True, shelved_until_s=float(event.until_s),
                     shelve_reason=event.reason, shelved_by=event.who)
    elif isinstance(event, Unshelve):
        _require_text(who=event.who)
        if not st.shelved:
            raise StateError(f"cannot unshelve alarm {aid!r} in state {lc}: not shelved")
        trs.append(_tr(st, t, Aspect.SHELVING, "SHELVED", "UNSHELVED", Cause.UNSHELVE, event.who,
                       event.reason))
        st = replace(st, shelved=False, shelved_until_s=math.nan, shelve_reason="", shelved_by="")
    elif isinstance(event, RemoveFromService):
        _require_text(who=event.who, reason=event.reason)
        if st.out_of_service:
            raise StateError(f"alarm {aid!r} in state {lc} is already out of service")
        trs.append(_tr(st, t, Aspect.SERVICE, "IN_SERVICE", "OUT_OF_SERVICE", Cause.OUT_OF_SERVICE,
                       event.who, event.reason))
        st = replace(st, out_of_service=True, service_reason=event.reason, service_by=event.who,
                     raise_pending_since_s=math.nan, clear_pending_since_s=math.nan)
    elif isinstance(event, ReturnToService):
        _require_text(who=event.who)
        if not st.out_of_service:
            raise StateError(f"alarm {aid!r} in state {lc} is not out of service")
        trs.append(_tr(st, t, Aspect.SERVICE, "OUT_OF_SERVICE", "IN_SERVICE", Cause.OUT_OF_SERVICE,
                       event.who, event.reason))
        st = replace(st, out_of_service=False, service_reason="", service_by="")
    elif isinstance(event, Reset):
        _require_text(who=event.who, action=event.action, work_order_id=event.work_order_id)
        if not policy.latching:
            raise StateError(f"cannot reset alarm {aid!r} in state {lc}: it is not latching")
        if st.condition_active:
            raise StateError(
                f"cannot reset alarm {aid!r} in state {lc}: its condition is still active"
            )
        if lc not in ACTIVE_STATES:
            raise StateError(f"cannot reset alarm {aid!r} in state {lc}: it is not latched")
        # The maintenance record is the response to the alarm, so the reset also acknowledges.
        trs.append(_tr(st, t, Aspect.LIFECYCLE, lc, Lifecycle.NORMAL, Cause.RESET, event.who,
                       event.action, work_order_id=event.work_order_id))
        st = replace(st, lifecycle=Lifecycle.NORMAL, active_since_s=math.nan)
    elif not isinstance(event, Tick):
        raise ParameterError(f"unknown alarm event type {type(event).__name__}")
    return replace(st, last_t_s=t), tuple(trs)


# --------------------------------------------------------------------------------------------
# Journal and replay
# --------------------------------------------------------------------------------------------


class AlarmJournal:
    """Append-only record of every alarm transition.

    Entries are frozen :class:`Transition` objects numbered by ``seq``; the journal offers no way
    to modify or remove one, and :attr:`entries` is a tuple. Times never decrease.
    """

    def __init__(self) -> None:
        self._entries: list[Transition] = []

    def append(self, transition: Transition) -> Transition:
        """Number and store a transition; returns the stored entry."""
        if self._entries and transition.t_s < self._entries[-1].t_s:
            raise DataError(
                f"journal entry at {transition.t_s!r} s precedes the last one at "
                f"{self._entries[-1].t_s!r} s"
            )
        entry = replace(transition, seq=len(self._entries))
        self._entries.append(entry)
        return entry

    @property
    def entries(self) -> tuple[Transition, ...]:
        """All entries, oldest first."""
        return tuple(self._entries)

    def since(self, seq: int) -> tuple[Transition, ...]:
        """Entries with ``seq >= seq`` (for incremental persistence)."""
        return tuple(self._entries[max(int(seq), 0):])

    def __len__(self) -> int:
        return len(self._entries)

    def __iter__(self) -> Iterator[Transition]:
        return iter(tuple(self._entries))

    def __getitem__(self, i: int) -> Transition:
        return self._entries[i]

    def to_records(self) -> list[dict]:
        """Plain-data form, one dict per entry."""
        return [e.to_record() for e in self._entries]

    @classmethod
    def from_records(cls, records: Iterable[Mapping]) -> AlarmJournal:
        """Rebuild a journal from :meth:`to_records` output (sequence numbers are checked)."""
        j = cls()
        for i, r in enumerate(records):
            tr = Transition.from_record(r)
            if tr.seq != i:
                raise DataError(f"journal record {i} carries seq {tr.seq}")
            j.append(tr)
        return j


def replay_journal(
    entries: Iterable[Transition], alarm_ids: Iterable[str] = ()
) -> dict[str, AlarmStatus]:
    """Rebuild every alarm's observable status from its journal alone.

    Replay rules: a lifecycle entry sets the lifecycle, and if caused by the condition it also
    sets the condition (active iff the new lifecycle is active); a condition entry sets the
    condition; shelving, suppression and service entries set their flags (a shelve entry
    carries its expiry). Expired shelves are released by their own journal entries.

    Parameters
    ----------
    entries : iterable of Transition
        Journal entries in order.
    alarm_ids : iterable of str
        Alarms to include even if they have no entry (they are NORMAL).

    Returns
    -------
    dict of str to AlarmStatus
    """
    st: dict[str, dict] = {}

    def blank(aid):
        return {"alarm_id": aid, "lifecycle": Lifecycle.NORMAL, "condition_active": False,
                "shelved": False, "shelved_until_s": None, "suppressed": False,
                "out_of_service": False}

    for aid in alarm_ids:
        st[aid] = blank(aid)
    for e in entries:
        s = st.setdefault(e.alarm_id, blank(e.alarm_id))
        if e.aspect is Aspect.LIFECYCLE:
            s["lifecycle"] = Lifecycle(e.to_state)
            if e.cause is Cause.CONDITION:
                s["condition_active"] = s["lifecycle"] in ACTIVE_STATES
        elif e.aspect is Aspect.CONDITION:
            s["condition_active"] = e.to_state == "ACTIVE"
        elif e.aspect is Aspect.SHELVING:
            s["shelved"] = e.to_state == "SHELVED"
            s["shelved_until_s"] = e.until_s if s["shelved"] else None
        elif e.aspect is Aspect.SUPPRESSION:
            s["suppressed"] = e.to_state == "SUPPRESSED_BY_DESIGN"
        elif e.aspect is Aspect.SERVICE:
            s["out_of_service"] = e.to_state == "OUT_OF_SERVICE"
    return {aid: AlarmStatus(**s) for aid, s in st.items()}


# --------------------------------------------------------------------------------------------
# Engine
# --------------------------------------------------------------------------------------------


class AlarmEngine:
    """All alarms of one vehicle, their policies and the append-only journal.

    Inputs (conditions and commands) must arrive in non-decreasing time across all alarms;
    the engine's clock is the latest input time. Before each input, shelves that expired by its
    time are released (stamped with their expiry, oldest first). Chunk-invariant by
    construction (inputs are processed one by one) and checkpointable.

    Parameters
    ----------
    policies : mapping of str to AlarmPolicy
        Declared alarms.
    default_policy : AlarmPolicy, optional
        If given, alarms that are not declared are created on first use with this policy;
        otherwise an undeclared alarm id is an error.
    """

    def __init__(
        self, policies: Mapping[str, AlarmPolicy], default_policy: AlarmPolicy | None = None
    ) -> None:
        self._policies = dict(policies)
        self._default = default_policy
        self._states = {aid: AlarmState(aid) for aid in self._policies}
        self._journal = AlarmJournal()
        self._now_s = -math.inf
        self._shelved: dict[str, float] = {}  # index of shelved alarms -> expiry, s

    # -- internals --------------------------------------------------------------------------

    def _policy(self, aid: str) -> AlarmPolicy:
        p = self._policies.get(aid, self._default)
        if p is None:
            raise ParameterError(f"unknown alarm id {aid!r}")
        return p

    def _check_time(self, t_s: float) -> float:
        t = float(t_s)
        if not math.isfinite(t):
            raise ParameterError(f"t_s must be finite, was {t_s!r}")
        if t < self._now_s:
            raise DataError(f"t_s {t!r} precedes the engine clock {self._now_s!r}")
        return t

    def _step(self, aid: str, event: _Event, t: float) -> list[Transition]:
        policy = self._policy(aid)
        new: dict[str, AlarmState] = {}
        trs: list[Transition] = []
        expired = sorted((u, a) for a, u in self._shelved.items() if u <= t and a != aid)
        for _, a in expired:
            new[a], tr = next_alarm_state(self._states[a], Tick(), self._policy(a), t)
            trs.extend(tr)
        prev = self._states.get(aid) or AlarmState(aid)
        new[aid], tr = next_alarm_state(prev, event, policy, t)  # may raise: nothing committed
        trs.extend(tr)
        trs.sort(key=lambda x: x.t_s)  # stable: the event's own expiry sorts among the others
        self._commit(new)
        self._now_s = t
        return [self._journal.append(x) for x in trs]

    def _commit(self, new: Mapping[str, AlarmState]) -> None:
        self._states.update(new)
        for a, s in new.items():
            if s.shelved:
                self._shelved[a] = s.shelved_until_s
            else:
                self._shelved.pop(a, None)

    # -- inputs -----------------------------------------------------------------------------

    def process(self, conditions: Iterable[Condition]) -> list[Transition]:
        """Apply a batch of conditions in order; returns the journal entries they produced.

        The batch is validated first (time order, known alarm ids), so a bad batch changes
        nothing.
        """
        batch = list(conditions)
        last = self._now_s
        for c in batch:
            if not isinstance(c, Condition):
                raise ParameterError(f"process() takes Condition objects, got {type(c).__name__}")
            t = float(c.t_s)
            if not math.isfinite(t) or t < last:
                raise DataError(
                    f"conditions must be finite and time-ordered; {c.alarm_id!r} at {c.t_s!r} s "
                    f"follows {last!r} s"
                )
            self._policy(c.alarm_id)
            last = t
        out: list[Transition] = []
        for c in batch:
            out.extend(self._step(c.alarm_id, c, float(c.t_s)))
        return out

    def apply(self, alarm_id: str, command: _Event, t_s: float) -> list[Transition]:
        """Apply one command (or condition) to one alarm.

        Parameters
        ----------
        alarm_id : str
            The alarm.
        command : command or Condition
            See :func:`next_alarm_state`.
        t_s : float
            Time of the command, s (vehicle clock); not before :attr:`now_s`.

        Returns
        -------
        list of Transition
            The journal entries appended (expired shelves first).

        Raises
        ------
        StateError
            If the alarm's state does not allow the command; nothing changes.
        """
        return self._step(alarm_id, command, self._check_time(t_s))

    def acknowledge(self, alarm_id: str, who: str, comment: str = "", *, t_s: float):
        """Acknowledge (ACTIVE_UNACKED -> ACTIVE_ACKED, RETURNED_UNACKED -> NORMAL); t_s in s."""
        return self.apply(alarm_id, Acknowledge(who, comment), t_s)

    def shelve(self, alarm_id: str, until_s: float, reason: str, who: str, *, t_s: float):
        """Shelve until ``until_s`` (s, > ``t_s``); released automatically at expiry."""
        return self.apply(alarm_id, Shelve(until_s, reason, who), t_s)

    def unshelve(self, alarm_id: str, who: str, reason: str = "", *, t_s: float):
        """Release a shelved alarm before its expiry; ``t_s`` in s."""
        return self.apply(alarm_id, Unshelve(who, reason), t_s)

    def remove_from_service(self, alarm_id: str, who: str, reason: str, *, t_s: float):
        """Take an alarm out of service (conditions are ignored); ``t_s`` in s."""
        return self.apply(alarm_id, RemoveFromService(who, reason), t_s)

    def return_to_service(self, alarm_id: str, who: str, reason: str = "", *, t_s: float):
        """Put an alarm back in service; ``t_s`` in s."""
        return self.apply(alarm_id, ReturnToService(who, reason), t_s)

    def reset(self, alarm_id: str, who: str, action: str, work_order_id: str, *, t_s: float):
        """Reset a latched alarm with a maintenance record (who, what was done, work order) at
        ``t_s`` (s); refused with StateError while the condition is active or if not latched."""
        return self.apply(alarm_id, Reset(who, action, work_order_id), t_s)

    def advance_to(self, t_s: float) -> list[Transition]:
        """Move the clock forward to ``t_s`` (s), releasing shelves that expired by then."""
        t = self._check_time(t_s)
        out: list[Transition] = []
        for _, aid in sorted((u, a) for a, u in self._shelved.items() if u <= t):
            st, trs = next_alarm_state(self._states[aid], Tick(), self._policy(aid), t)
            self._commit({aid: st})
            out.extend(self._journal.append(x) for x in trs)
        self._now_s = t
        return out

    # -- queries ----------------------------------------------------------------------------

    @property
    def now_s(self) -> float:
        """Engine clock: time of the latest input, s (-inf before any)."""
        return self._now_s

    @property
    def journal(self) -> AlarmJournal:
        """The append-only journal."""
        return self._journal

    @property
    def alarm_ids(self) -> tuple[str, ...]:
        """Known alarms (declared and created), sorted."""
        return tuple(sorted(self._states))

    def state(self, alarm_id: str) -> AlarmState:
        """Full state of an alarm (a NORMAL state for a not-yet-seen default-policy alarm)."""
        if alarm_id not in self._states:
            self._policy(alarm_id)
            return AlarmState(alarm_id)
        return self._states[alarm_id]

    def status(self, alarm_id: str) -> AlarmStatus:
        """Observable status of an alarm."""
        return self.state(alarm_id).status()

    def statuses(self) -> dict[str, AlarmStatus]:
        """Observable status of every known alarm."""
        return {a: s.status() for a, s in sorted(self._states.items())}

    def annunciated(self) -> list[str]:
        """Alarms currently shown (not NORMAL; not shelved, suppressed or out of service)."""
        return [a for a, s in sorted(self._states.items()) if s.annunciated]

    def kpis(self, t_start_s: float, t_end_s: float, **kwargs) -> AlarmKpis:
        """:func:`alarm_kpis` over this engine's journal."""
        return alarm_kpis(self._journal.entries, t_start_s, t_end_s, **kwargs)

    # -- checkpoint -------------------------------------------------------------------------

    def state_dict(self) -> dict:
        """Plain-data snapshot: clock, every alarm state and the journal records."""
        return {
            "now_s": self._now_s,
            "states": {a: s.to_dict() for a, s in self._states.items()},
            "journal": self._journal.to_records(),
        }

    def load_state_dict(self, d: Mapping) -> None:
        """Restore a snapshot taken by :meth:`state_dict`."""
        states = {a: AlarmState.from_dict(s) for a, s in d["states"].items()}
        for a in states:
            self._policy(a)
        missing = set(self._policies) - set(states)
        if missing:
            raise ConfigError(f"state_dict lacks declared alarms {sorted(missing)}")
        self._states = states
        self._shelved = {a: s.shelved_until_s for a, s in states.items() if s.shelved}
        self._journal = AlarmJournal.from_records(d["journal"])
        self._now_s = float(d["now_s"])

    @classmethod
    def from_state_dict(
        cls, d: Mapping, policies: Mapping[str, AlarmPolicy],
        default_policy: AlarmPolicy | None = None,
    ) -> AlarmEngine:
        """Build an engine from its configuration and restore a snapshot into it."""
        e = cls(policies, default_policy)
        e.load_state_dict(d)
        return e


# --------------------------------------------------------------------------------------------
# Health -> conditions
# --------------------------------------------------------------------------------------------


def conditions_from_assessment(
    assessment: HealthAssessment, level: str, alarm_id: str, priority: Priority
) -> list[Condition]:
    """Conditions of one level of a failure mode, one per assessed sample.

    Parameters
    ----------
    assessment : HealthAssessment
        Output of :func:`articulation.signal.health.assess_failure_mode` or the monitor.
    level : str
        One of :data:`articulation.signal.health.LEVELS`.
    alarm_id : str
        Alarm to report to, e.g. ``f"{failure_mode}.{level}"``.
    priority : Priority
        The alarm's priority.

    Returns
    -------
    list of Condition
        Active where the level is reached; invalid where the health state is unknown (no
        valid data or no baseline), which suppresses the alarm by design. ``limit`` is the
        level's threshold so the alarm's deadband can act.
    """
    if level not in LEVELS:
        raise ParameterError(f"level must be one of {LEVELS}, was {level!r}")
    col = LEVELS.index(level)
    valid = assessment.state != HealthState.UNKNOWN
    # Plain Python scalars: conditions are journaled and checkpointed as plain data.
    return [
        Condition(alarm_id, t, bool(a), v, priority, bool(ok), lim)
        for t, a, v, ok, lim in zip(
            assessment.t_s.tolist(),
            assessment.threshold_met[:, col].tolist(),
            assessment.value.tolist(),
            valid.tolist(),
            assessment.thresholds[:, col].tolist(),
            strict=True,
        )
    ]


# --------------------------------------------------------------------------------------------
# KPIs
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class AlarmKpis:
    """Alarm-system performance over a time window (EEMUA 191 / ISA-18.2; anchors note (b)).

    Attributes
    ----------
    t_start_s, t_end_s : float
        Window, s.
    n_annunciated : int
        Activations (a lifecycle entry into ACTIVE_UNACKED caused by the condition) that were
        shown: the alarm was not shelved, suppressed or out of service.
    n_activations : int
        All activations, shown or not.
    rate_per_10min, rate_per_hour : float
        Annunciated activations per 10 min and per hour.
    peak_per_10min : int
        Most annunciated activations in one 10-min interval (intervals aligned at t_start_s).
    n_flood_intervals : int
        Intervals with more than ``flood_threshold`` annunciated activations.
    flood_fraction : float
        ``n_flood_intervals`` / number of intervals.
    chattering : tuple of str
        Alarms with at least ``chatter_activations`` activations (shown or not) within
        ``chatter_window_s``.
    stale : tuple of str
        In-service alarms active for longer than ``stale_after_s`` at ``t_end_s``.
    top : tuple of (str, int)
        Most frequent annunciated alarms, most frequent first (ties by id).
    top_share : float
        Share of annunciated activations carried by ``top`` (NaN if there were none).
    n_shelved : int
        Alarms shelved at ``t_end_s``.
    priority_counts : dict of str to int
        Annunciated activations per priority name (``low`` ... ``critical``).
    mean_time_to_ack_s : float
        Mean delay from an annunciated activation to its acknowledgement, s (NaN if none).
    """

    t_start_s: float
    t_end_s: float
    n_annunciated: int
    n_activations: int
    rate_per_10min: float
    rate_per_hour: float
    peak_per_10min: int
    n_flood_intervals: int
    flood_fraction: float
    chattering: tuple[str, ...]
    stale: tuple[str, ...]
    top: tuple[tuple[str, int], ...]
    top_share: float
    n_shelved: int
    priority_counts: dict
    mean_time_to_ack_s: float


def alarm_kpis(
    entries: Sequence[Transition],
    t_start_s: float,
    t_end_s: float,
    *,
    interval_s: float = 600.0,
    flood_threshold: int = 10,
    chatter_activations: int = 3,
    chatter_window_s: float = 60.0,
    stale_after_s: float = 86400.0,
    top_n: int = 10,
) -> AlarmKpis:
    """Alarm KPIs of a journal over ``[t_start_s, t_end_s)``.

    Defaults: 10-min intervals, flood = more than 10 alarms in 10 min, chattering = 3 or more
    activations within 60 s, stale = active for more than 24 h, top 10 bad actors
    (anchors note section (b), design point 7). Entries before the window are replayed for
    the shelving / suppression / service flags but not counted.

    Parameters
    ----------
    entries : sequence of Transition
        Journal entries in order.
    t_start_s, t_end_s : float
        Window, s; ``t_end_s > t_start_s``.
    interval_s : float
        Interval for rates, peaks and floods, s (> 0).
    flood_threshold : int
        An interval with more annunciated activations than this is a flood interval.
    chatter_activations : int
        Activations within ``chatter_window_s`` that make an alarm chattering (>= 2).
    chatter_window_s : float
        Chattering window, s (> 0).
    stale_after_s : float
        Standing time after which an active alarm is stale, s (> 0).
    top_n : int
        Length of the bad-actor list (>= 1).

    Returns
    -------
    AlarmKpis
    """
    if not (math.isfinite(t_start_s) and math.isfinite(t_end_s) and t_end_s > t_start_s):
        raise ParameterError(
            f"need finite t_start_s < t_end_s, were {t_start_s!r} and {t_end_s!r}"
        )
    for name, v in (("interval_s", interval_s), ("chatter_window_s", chatter_window_s),
                    ("stale_after_s", stale_after_s)):
        if not v > 0.0:
            raise ParameterError(f"{name} must be > 0, was {v!r}")
    if chatter_activations < 2 or top_n < 1 or flood_threshold < 0:
        raise ParameterError(
            "need chatter_activations >= 2, top_n >= 1 and flood_threshold >= 0, were "
            f"{chatter_activations!r}, {top_n!r}, {flood_threshold!r}"
        )
    flags: dict[str, dict] = {}
    shown: list[tuple[str, float, Priority]] = []
    every: dict[str, list[float]] = {}
    pending_ack: dict[str, float] = {}
    ack_delays: list[float] = []
    for e in entries:
        if e.t_s >= t_end_s:
            break
        f = flags.setdefault(e.alarm_id, {"until": -math.inf, "supp": False, "oos": False,
                                          "lc": Lifecycle.NORMAL, "since": math.nan})
        in_window = e.t_s >= t_start_s
        if e.aspect is Aspect.SHELVING:
            f["until"] = e.until_s if e.to_state == "SHELVED" else -math.inf
        elif e.aspect is Aspect.SUPPRESSION:
            f["supp"] = e.to_state == "SUPPRESSED_BY_DESIGN"
        elif e.aspect is Aspect.SERVICE:
            f["oos"] = e.to_state == "OUT_OF_SERVICE"
        elif e.aspect is Aspect.LIFECYCLE:
            to = Lifecycle(e.to_state)
            if to in ACTIVE_STATES and f["lc"] not in ACTIVE_STATES:
                f["since"] = e.t_s
            elif to not in ACTIVE_STATES:
                f["since"] = math.nan
            f["lc"] = to
            if e.cause is Cause.CONDITION and to is Lifecycle.ACTIVE_UNACKED and in_window:
                every.setdefault(e.alarm_id, []).append(e.t_s)
                hidden = f["until"] > e.t_s or f["supp"] or f["oos"]
                if not hidden:
                    shown.append((e.alarm_id, e.t_s, e.priority))
                    pending_ack[e.alarm_id] = e.t_s
            elif e.cause is Cause.ACK and e.alarm_id in pending_ack:
                ack_delays.append(e.t_s - pending_ack.pop(e.alarm_id))
    duration = t_end_s - t_start_s
    n_int = max(1, math.ceil(duration / interval_s))
    times = np.array([t for _, t, _ in shown], dtype=float)
    bins = np.minimum(((times - t_start_s) // interval_s).astype(int), n_int - 1)
    counts = np.bincount(bins, minlength=n_int)
    n_flood = int(np.sum(counts > flood_threshold))
    k = chatter_activations - 1
    chattering = tuple(sorted(
        a for a, ts in every.items()
        if len(ts) >= chatter_activations
        and np.any(np.asarray(ts[k:]) - np.asarray(ts[:-k]) <= chatter_window_s)
    ))
    stale = tuple(sorted(
        a for a, f in flags.items()
        if f["lc"] in ACTIVE_STATES and not f["oos"] and t_end_s - f["since"] > stale_after_s
    ))
    per_alarm = Counter(a for a, _, _ in shown)
    top = tuple(sorted(per_alarm.items(), key=lambda kv: (-kv[1], kv[0]))[:top_n])
    n_shown = len(shown)
    return AlarmKpis(
        t_start_s=float(t_start_s),
        t_end_s=float(t_end_s),
        n_annunciated=n_shown,
        n_activations=sum(len(v) for v in every.values()),
        rate_per_10min=n_shown / duration * 600.0,
        rate_per_hour=n_shown / duration * 3600.0,
        peak_per_10min=int(counts.max()),
        n_flood_intervals=n_flood,
        flood_fraction=n_flood / n_int,
        chattering=chattering,
        stale=stale,
        top=top,
        top_share=sum(c for _, c in top) / n_shown if n_shown else math.nan,
        n_shelved=sum(1 for f in flags.values() if f["until"] > t_end_s),
        priority_counts={p.name.lower(): sum(1 for *_, q in shown if q == p) for p in Priority},
        mean_time_to_ack_s=float(np.mean(ack_delays)) if ack_delays else math.nan,
    )
