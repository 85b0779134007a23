"""The alarm engine: every alarm of one vehicle, their policies and the journal.

A thin stateful shell around :func:`~.step.next_alarm_state`: it holds the states, validates
time order across alarms, releases expired shelves, appends every transition to the
:class:`~.journal.AlarmJournal`, and checkpoints (``state_dict`` / ``load_state_dict``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from articulation.errors import ConfigError, DataError, ParameterError
from articulation.signal.alarms.inputs import (
    Acknowledge,
    Condition,
    RemoveFromService,
    Reset,
    ReturnToService,
    Shelve,
    Tick,
    Unshelve,
    _Event,
)
from articulation.signal.alarms.journal import AlarmJournal, Transition
from articulation.signal.alarms.kpis import AlarmKpis, alarm_kpis
from articulation.signal.alarms.policy import AlarmPolicy
from articulation.signal.alarms.state import AlarmState, AlarmStatus
from articulation.signal.alarms.step import next_alarm_state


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

    def _check_time(self, t_s: float) -> float:
        t = float(t_s)
        if not math.isfinite(t):
            raise ParameterError(f"t_s must be finite, was {t_s!r}")
        if t < self._now_s:
            raise DataError(f"t_s {t!r} precedes the engine clock {self._now_s!r}")
        return t

    def _step(self, aid: str, event: _Event, t: float) -> list[Transition]:
        policy = self.policy(aid)
        new: dict[str, AlarmState] = {}
        trs: list[Transition] = []
        expired = sorted((u, a) for a, u in self._shelved.items() if u <= t and a != aid)
        for _, a in expired:
            new[a], tr = next_alarm_state(self._states[a], Tick(), self.policy(a), t)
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
            self.policy(c.alarm_id)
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

    def acknowledge(
        self, alarm_id: str, who: str, comment: str = "", *, t_s: float
    ) -> list[Transition]:
        """Acknowledge (ACTIVE_UNACKED -> ACTIVE_ACKED, RETURNED_UNACKED -> NORMAL); t_s in s."""
        return self.apply(alarm_id, Acknowledge(who, comment), t_s)

    def shelve(
        self, alarm_id: str, until_s: float, reason: str, who: str, *, t_s: float
    ) -> list[Transition]:
        """Shelve until ``until_s`` (s, > ``t_s``); released automatically at expiry."""
        return self.apply(alarm_id, Shelve(until_s, reason, who), t_s)

    def unshelve(
        self, alarm_id: str, who: str, reason: str = "", *, t_s: float
    ) -> list[Transition]:
        """Release a shelved alarm before its expiry; ``t_s`` in s."""
        return self.apply(alarm_id, Unshelve(who, reason), t_s)

    def remove_from_service(
        self, alarm_id: str, who: str, reason: str, *, t_s: float
    ) -> list[Transition]:
        """Take an alarm out of service (conditions are ignored); ``t_s`` in s."""
        return self.apply(alarm_id, RemoveFromService(who, reason), t_s)

    def return_to_service(
        self, alarm_id: str, who: str, reason: str = "", *, t_s: float
    ) -> list[Transition]:
        """Put an alarm back in service; ``t_s`` in s."""
        return self.apply(alarm_id, ReturnToService(who, reason), t_s)

    def reset(
        self, alarm_id: str, who: str, action: str, work_order_id: str, *, t_s: float
    ) -> list[Transition]:
        """Reset a latched alarm with a maintenance record (who, what was done, work order) at
        ``t_s`` (s); refused with StateError while the condition is active or if not latched."""
        return self.apply(alarm_id, Reset(who, action, work_order_id), t_s)

    def advance_to(self, t_s: float) -> list[Transition]:
        """Move the clock forward to ``t_s`` (s), releasing shelves that expired by then."""
        t = self._check_time(t_s)
        out: list[Transition] = []
        for _, aid in sorted((u, a) for a, u in self._shelved.items() if u <= t):
            st, trs = next_alarm_state(self._states[aid], Tick(), self.policy(aid), t)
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

    def policy(self, alarm_id: str) -> AlarmPolicy:
        """The policy of an alarm: its declared one, else the default policy.

        Raises
        ------
        ParameterError
            An undeclared alarm id without a default policy.
        """
        p = self._policies.get(alarm_id, self._default)
        if p is None:
            raise ParameterError(f"unknown alarm id {alarm_id!r}")
        return p

    def state(self, alarm_id: str) -> AlarmState:
        """Full state of an alarm (a NORMAL state for a not-yet-seen default-policy alarm)."""
        if alarm_id not in self._states:
            self.policy(alarm_id)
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

    def kpis(self, t_start_s: float, t_end_s: float, **kwargs: Any) -> AlarmKpis:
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
            self.policy(a)
        missing = set(self._policies) - set(states)
        if missing:
            raise ConfigError(f"state_dict lacks declared alarms {sorted(missing)}")
        self._states = states
        self._shelved = {a: s.shelved_until_s for a, s in states.items() if s.shelved}
        self._journal = AlarmJournal.from_records(d["journal"])
        self._now_s = float(d["now_s"])

    @classmethod
    def from_state_dict(
        cls,
        d: Mapping,
        policies: Mapping[str, AlarmPolicy],
        default_policy: AlarmPolicy | None = None,
    ) -> AlarmEngine:
        """Build an engine from its configuration and restore a snapshot into it."""
        e = cls(policies, default_policy)
        e.load_state_dict(d)
        return e
