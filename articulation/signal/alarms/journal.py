"""The append-only alarm journal: its entries (:class:`Transition`) and their replay.

Every change of one aspect of one alarm is one frozen :class:`Transition`; the
:class:`AlarmJournal` numbers and stores them, and :func:`replay_journal` rebuilds every alarm's
observable status from the entries alone (the tests check it against the engine).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, replace

from articulation.errors import DataError
from articulation.signal.alarms.state import AlarmStatus
from articulation.signal.alarms.vocabulary import (
    _SYSTEM,
    ACTIVE_STATES,
    Aspect,
    Cause,
    Lifecycle,
    Priority,
)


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
        return tuple(self._entries[max(int(seq), 0) :])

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
        return {
            "alarm_id": aid,
            "lifecycle": Lifecycle.NORMAL,
            "condition_active": False,
            "shelved": False,
            "shelved_until_s": None,
            "suppressed": False,
            "out_of_service": False,
        }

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
