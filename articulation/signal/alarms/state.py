"""The state of one alarm: its observable status and the full state with the delay timers.

:class:`AlarmState` is what :func:`~.step.next_alarm_state` maps to a new state;
:class:`AlarmStatus` is the part the journal must be able to reproduce
(:func:`~.journal.replay_journal`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

from articulation.signal.alarms.vocabulary import ACTIVE_STATES, Lifecycle, Priority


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
        return self.lifecycle is not Lifecycle.NORMAL and not (
            self.shelved or self.suppressed or self.out_of_service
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
