"""What an alarm is given: detector conditions and operator or maintainer commands.

A :class:`Condition` is one detector report for one alarm; the commands (:class:`Acknowledge`,
:class:`Shelve`, :class:`Unshelve`, :class:`RemoveFromService`, :class:`ReturnToService`,
:class:`Reset`, :class:`Tick`) are the operator and maintainer actions of ISA-18.2
(``docs/health-and-alarms.md`` section 3, "Inputs"). All are frozen plain data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from articulation.signal.alarms.vocabulary import Priority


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
