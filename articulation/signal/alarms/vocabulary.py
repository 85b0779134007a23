"""The words of the alarm system: lifecycle states, priorities, journal aspects and causes.

Every other module of :mod:`articulation.signal.alarms` speaks these enumerations; they are
stored as their string or integer values in journals and checkpoints.
"""

from __future__ import annotations

import enum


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
