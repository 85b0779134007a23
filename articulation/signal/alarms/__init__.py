"""Alarm engine after ISA-18.2 / IEC 62682 and OPC UA Part 9 (ISO 13374 advisory generation).

Detectors (e.g. :mod:`articulation.signal.health`) emit *conditions*; this package owns what an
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

Where each concept lives (``docs/health-and-alarms.md`` section 3 describes the design):

================ ==========================================================================
module           holds
================ ==========================================================================
``vocabulary``   :class:`Lifecycle`, :data:`ACTIVE_STATES`, :class:`Priority`,
                 :class:`Aspect`, :class:`Cause`: the enumerations journals store
``inputs``       :class:`Condition` and the commands (:class:`Acknowledge`, :class:`Shelve`,
                 :class:`Unshelve`, :class:`RemoveFromService`, :class:`ReturnToService`,
                 :class:`Reset`, :class:`Tick`)
``policy``       :class:`AlarmPolicy`: direction, deadband, delays, latching
``state``        :class:`AlarmState` (with the delay timers) and :class:`AlarmStatus`
``journal``      :class:`Transition` (one entry), :class:`AlarmJournal`,
                 :func:`replay_journal`
``step``         the pure transition function :func:`next_alarm_state`
``kpis``         :class:`AlarmKpis` and :func:`alarm_kpis`
``engine``       :class:`AlarmEngine`: the thin stateful shell around the step function
``from_health``  :func:`conditions_from_assessment`: health assessment -> conditions
================ ==========================================================================

Imports run one way (``a <- b``: b imports a): vocabulary <- inputs, state, journal;
state <- journal <- step, kpis; inputs, policy <- step <- engine; kpis <- engine;
inputs <- from_health; :mod:`articulation.signal.health` <- policy, from_health; everything <-
this package.
"""

from articulation.signal.alarms.engine import AlarmEngine
from articulation.signal.alarms.from_health import conditions_from_assessment
from articulation.signal.alarms.inputs import (
    Acknowledge,
    Condition,
    RemoveFromService,
    Reset,
    ReturnToService,
    Shelve,
    Tick,
    Unshelve,
)
from articulation.signal.alarms.journal import AlarmJournal, Transition, replay_journal
from articulation.signal.alarms.kpis import AlarmKpis, alarm_kpis
from articulation.signal.alarms.policy import AlarmPolicy
from articulation.signal.alarms.state import AlarmState, AlarmStatus
from articulation.signal.alarms.step import next_alarm_state
from articulation.signal.alarms.vocabulary import (
    ACTIVE_STATES,
    Aspect,
    Cause,
    Lifecycle,
    Priority,
)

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
