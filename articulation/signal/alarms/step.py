"""The pure transition function of one alarm, :func:`next_alarm_state`, and its helpers.

Lifecycle (main axis, ISA-18.2 state diagram, ``docs/health-and-alarms.md`` section 3), the
orthogonal shelved / suppressed / out-of-service states, the latch, and the deadband and delays
of :class:`~.policy.AlarmPolicy`: one event in, the new state and its journal entries out,
nothing else touched. :class:`~.engine.AlarmEngine` is the thin stateful shell around it.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from articulation.errors import DataError, ParameterError, StateError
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
from articulation.signal.alarms.journal import Transition
from articulation.signal.alarms.policy import AlarmPolicy
from articulation.signal.alarms.state import AlarmState
from articulation.signal.alarms.vocabulary import (
    _SYSTEM,
    ACTIVE_STATES,
    Aspect,
    Cause,
    Lifecycle,
    Priority,
)


def _tr(st: AlarmState, t_s, aspect, frm, to, cause, who=_SYSTEM, why="", **kw) -> Transition:
    return Transition(
        float(t_s),
        st.alarm_id,
        aspect,
        str(frm),
        str(to),
        cause,
        who,
        why,
        st.value,
        st.priority,
        **kw,
    )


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
    st = replace(
        st, condition_active=True, raise_pending_since_s=math.nan, clear_pending_since_s=math.nan
    )
    if st.lifecycle in ACTIVE_STATES:  # latch held: only the condition comes back
        trs.append(
            _tr(
                st,
                t,
                Aspect.CONDITION,
                "INACTIVE",
                "ACTIVE",
                Cause.CONDITION,
                why="condition active again while latched",
            )
        )
        return st
    trs.append(
        _tr(
            st,
            t,
            Aspect.LIFECYCLE,
            st.lifecycle,
            Lifecycle.ACTIVE_UNACKED,
            Cause.CONDITION,
            why="condition active",
        )
    )
    return replace(st, lifecycle=Lifecycle.ACTIVE_UNACKED, active_since_s=t)


def _clear(st: AlarmState, policy: AlarmPolicy, t: float, trs: list) -> AlarmState:
    st = replace(
        st, condition_active=False, raise_pending_since_s=math.nan, clear_pending_since_s=math.nan
    )
    if policy.latching:
        trs.append(
            _tr(
                st,
                t,
                Aspect.CONDITION,
                "ACTIVE",
                "INACTIVE",
                Cause.CONDITION,
                why="condition returned; latched until reset",
            )
        )
        return st
    to = (
        Lifecycle.RETURNED_UNACKED if st.lifecycle is Lifecycle.ACTIVE_UNACKED else Lifecycle.NORMAL
    )
    trs.append(
        _tr(
            st,
            t,
            Aspect.LIFECYCLE,
            st.lifecycle,
            to,
            Cause.CONDITION,
            why="condition returned to normal",
        )
    )
    return replace(st, lifecycle=to, active_since_s=math.nan)


def _on_condition(
    st: AlarmState, c: Condition, policy: AlarmPolicy, t: float, trs: list
) -> AlarmState:
    no_timers: dict[str, Any] = {
        "raise_pending_since_s": math.nan,
        "clear_pending_since_s": math.nan,
    }
    if st.out_of_service:
        return replace(st, **no_timers)
    if not c.valid:
        if not st.suppressed:
            trs.append(
                _tr(
                    st,
                    t,
                    Aspect.SUPPRESSION,
                    "UNSUPPRESSED",
                    "SUPPRESSED_BY_DESIGN",
                    Cause.SUPPRESS,
                    why="condition inputs invalid",
                )
            )
        # Invalid data break the continuity that the delays require: timers restart.
        return replace(st, suppressed=True, **no_timers)
    st = replace(st, value=float(c.value), priority=Priority(c.priority))
    if st.suppressed:
        trs.append(
            _tr(
                st,
                t,
                Aspect.SUPPRESSION,
                "SUPPRESSED_BY_DESIGN",
                "UNSUPPRESSED",
                Cause.SUPPRESS,
                why="condition inputs valid again",
            )
        )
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
        trs.append(
            _tr(
                st,
                st.shelved_until_s,
                Aspect.SHELVING,
                "SHELVED",
                "UNSHELVED",
                Cause.UNSHELVE,
                why="shelve expired",
            )
        )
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
        st = replace(
            st, lifecycle=to, active_since_s=st.active_since_s if to in ACTIVE_STATES else math.nan
        )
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
        trs.append(
            _tr(
                st,
                t,
                Aspect.SHELVING,
                "UNSHELVED",
                "SHELVED",
                Cause.SHELVE,
                event.who,
                event.reason,
                until_s=float(event.until_s),
            )
        )
        st = replace(
            st,
            shelved=True,
            shelved_until_s=float(event.until_s),
            shelve_reason=event.reason,
            shelved_by=event.who,
        )
    elif isinstance(event, Unshelve):
        _require_text(who=event.who)
        if not st.shelved:
            raise StateError(f"cannot unshelve alarm {aid!r} in state {lc}: not shelved")
        trs.append(
            _tr(
                st,
                t,
                Aspect.SHELVING,
                "SHELVED",
                "UNSHELVED",
                Cause.UNSHELVE,
                event.who,
                event.reason,
            )
        )
        st = replace(st, shelved=False, shelved_until_s=math.nan, shelve_reason="", shelved_by="")
    elif isinstance(event, RemoveFromService):
        _require_text(who=event.who, reason=event.reason)
        if st.out_of_service:
            raise StateError(f"alarm {aid!r} in state {lc} is already out of service")
        trs.append(
            _tr(
                st,
                t,
                Aspect.SERVICE,
                "IN_SERVICE",
                "OUT_OF_SERVICE",
                Cause.OUT_OF_SERVICE,
                event.who,
                event.reason,
            )
        )
        st = replace(
            st,
            out_of_service=True,
            service_reason=event.reason,
            service_by=event.who,
            raise_pending_since_s=math.nan,
            clear_pending_since_s=math.nan,
        )
    elif isinstance(event, ReturnToService):
        _require_text(who=event.who)
        if not st.out_of_service:
            raise StateError(f"alarm {aid!r} in state {lc} is not out of service")
        trs.append(
            _tr(
                st,
                t,
                Aspect.SERVICE,
                "OUT_OF_SERVICE",
                "IN_SERVICE",
                Cause.OUT_OF_SERVICE,
                event.who,
                event.reason,
            )
        )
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
        trs.append(
            _tr(
                st,
                t,
                Aspect.LIFECYCLE,
                lc,
                Lifecycle.NORMAL,
                Cause.RESET,
                event.who,
                event.action,
                work_order_id=event.work_order_id,
            )
        )
        st = replace(st, lifecycle=Lifecycle.NORMAL, active_since_s=math.nan)
    elif not isinstance(event, Tick):
        raise ParameterError(f"unknown alarm event type {type(event).__name__}")
    return replace(st, last_t_s=t), tuple(trs)
