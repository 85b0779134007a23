"""Tests of the ISA-18.2 alarm lifecycle, the engine, its journal and the alarm KPIs."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ConfigError, DataError, ParameterError, StateError
from articulation.signal.alarms import (
    ACTIVE_STATES,
    Acknowledge,
    AlarmEngine,
    AlarmJournal,
    AlarmPolicy,
    AlarmState,
    Aspect,
    Cause,
    Condition,
    Lifecycle,
    Priority,
    RemoveFromService,
    Reset,
    ReturnToService,
    Shelve,
    Tick,
    Transition,
    Unshelve,
    alarm_kpis,
    conditions_from_assessment,
    next_alarm_state,
    replay_journal,
)
from articulation.signal.health import (
    BaselinePolicy,
    Direction,
    FailureMode,
    FailureModeLimits,
    HealthMonitor,
    IndicatorSpec,
    LevelLimit,
)

N, UNACK, ACKED, RTNUN = (
    Lifecycle.NORMAL,
    Lifecycle.ACTIVE_UNACKED,
    Lifecycle.ACTIVE_ACKED,
    Lifecycle.RETURNED_UNACKED,
)
PLAIN = AlarmPolicy(deadband_fraction=0.0)
LATCH = AlarmPolicy(deadband_fraction=0.0, latching=True)


def c(t, active, value=math.nan, valid=True, limit=math.nan, aid="a"):
    return Condition(aid, float(t), active, value, Priority.MEDIUM, valid, limit)


def run(steps, policy=PLAIN, state=None):
    """Apply (t_s, event) steps to one alarm with the pure transition function."""
    st_ = state or AlarmState("a")
    trs = []
    for t, ev in steps:
        st_, tr = next_alarm_state(st_, ev, policy, t)
        trs.append(tr)
    return st_, trs


ACK = Acknowledge("operator", "seen")
RESET = Reset("fitter", "bearing replaced", "WO-4711")

# id, policy, steps, expected (lifecycle, condition_active, shelved, suppressed, out_of_service),
# expected (aspect, from, to, cause) of the last step's transitions.
LIFECYCLE_TABLE = [
    (
        "normal->unack",
        PLAIN,
        [(0, c(0, True))],
        (UNACK, True, False, False, False),
        [("lifecycle", "NORMAL", "ACTIVE_UNACKED", "condition")],
    ),
    (
        "unack->acked",
        PLAIN,
        [(0, c(0, True)), (1, ACK)],
        (ACKED, True, False, False, False),
        [("lifecycle", "ACTIVE_UNACKED", "ACTIVE_ACKED", "ack")],
    ),
    (
        "acked->normal",
        PLAIN,
        [(0, c(0, True)), (1, ACK), (2, c(2, False))],
        (N, False, False, False, False),
        [("lifecycle", "ACTIVE_ACKED", "NORMAL", "condition")],
    ),
    (
        "unack->rtnun",
        PLAIN,
        [(0, c(0, True)), (1, c(1, False))],
        (RTNUN, False, False, False, False),
        [("lifecycle", "ACTIVE_UNACKED", "RETURNED_UNACKED", "condition")],
    ),
    (
        "rtnun->normal by ack",
        PLAIN,
        [(0, c(0, True)), (1, c(1, False)), (2, ACK)],
        (N, False, False, False, False),
        [("lifecycle", "RETURNED_UNACKED", "NORMAL", "ack")],
    ),
    (
        "rtnun->unack re-alarm",
        PLAIN,
        [(0, c(0, True)), (1, c(1, False)), (2, c(2, True))],
        (UNACK, True, False, False, False),
        [("lifecycle", "RETURNED_UNACKED", "ACTIVE_UNACKED", "condition")],
    ),
    ("inactive stays normal", PLAIN, [(0, c(0, False))], (N, False, False, False, False), []),
    (
        "shelve",
        PLAIN,
        [(0, Shelve(100.0, "parts ordered", "planner"))],
        (N, False, True, False, False),
        [("shelving", "UNSHELVED", "SHELVED", "shelve")],
    ),
    (
        "unshelve",
        PLAIN,
        [(0, Shelve(100.0, "parts ordered", "planner")), (5, Unshelve("planner"))],
        (N, False, False, False, False),
        [("shelving", "SHELVED", "UNSHELVED", "unshelve")],
    ),
    (
        "shelve expires",
        PLAIN,
        [(0, Shelve(10.0, "parts ordered", "planner")), (20, Tick())],
        (N, False, False, False, False),
        [("shelving", "SHELVED", "UNSHELVED", "unshelve")],
    ),
    (
        "activates while shelved",
        PLAIN,
        [(0, Shelve(100.0, "known", "planner")), (1, c(1, True))],
        (UNACK, True, True, False, False),
        [("lifecycle", "NORMAL", "ACTIVE_UNACKED", "condition")],
    ),
    (
        "expiry then condition",
        PLAIN,
        [(0, Shelve(10.0, "known", "planner")), (10, c(10, True))],
        (UNACK, True, False, False, False),
        [
            ("shelving", "SHELVED", "UNSHELVED", "unshelve"),
            ("lifecycle", "NORMAL", "ACTIVE_UNACKED", "condition"),
        ],
    ),
    (
        "suppressed while invalid",
        PLAIN,
        [(0, c(0, True)), (1, c(1, False, valid=False))],
        (UNACK, True, False, True, False),
        [("suppression", "UNSUPPRESSED", "SUPPRESSED_BY_DESIGN", "suppress")],
    ),
    (
        "invalid never activates",
        PLAIN,
        [(0, c(0, True, valid=False))],
        (N, False, False, True, False),
        [("suppression", "UNSUPPRESSED", "SUPPRESSED_BY_DESIGN", "suppress")],
    ),
    (
        "suppression released",
        PLAIN,
        [(0, c(0, True, valid=False)), (1, c(1, False))],
        (N, False, False, False, False),
        [("suppression", "SUPPRESSED_BY_DESIGN", "UNSUPPRESSED", "suppress")],
    ),
    (
        "release and activate",
        PLAIN,
        [(0, c(0, False, valid=False)), (1, c(1, True))],
        (UNACK, True, False, False, False),
        [
            ("suppression", "SUPPRESSED_BY_DESIGN", "UNSUPPRESSED", "suppress"),
            ("lifecycle", "NORMAL", "ACTIVE_UNACKED", "condition"),
        ],
    ),
    (
        "out of service",
        PLAIN,
        [(0, RemoveFromService("fitter", "joint removed"))],
        (N, False, False, False, True),
        [("service", "IN_SERVICE", "OUT_OF_SERVICE", "out_of_service")],
    ),
    (
        "out of service ignores conditions",
        PLAIN,
        [(0, RemoveFromService("fitter", "joint removed")), (1, c(1, True))],
        (N, False, False, False, True),
        [],
    ),
    (
        "return to service",
        PLAIN,
        [
            (0, RemoveFromService("fitter", "workshop")),
            (1, ReturnToService("fitter")),
            (2, c(2, True)),
        ],
        (UNACK, True, False, False, False),
        [("lifecycle", "NORMAL", "ACTIVE_UNACKED", "condition")],
    ),
    (
        "latch holds after clear",
        LATCH,
        [(0, c(0, True)), (1, c(1, False))],
        (UNACK, False, False, False, False),
        [("condition", "ACTIVE", "INACTIVE", "condition")],
    ),
    (
        "latched acked holds",
        LATCH,
        [(0, c(0, True)), (1, ACK), (2, c(2, False))],
        (ACKED, False, False, False, False),
        [("condition", "ACTIVE", "INACTIVE", "condition")],
    ),
    (
        "latched reset",
        LATCH,
        [(0, c(0, True)), (1, c(1, False)), (2, RESET)],
        (N, False, False, False, False),
        [("lifecycle", "ACTIVE_UNACKED", "NORMAL", "reset")],
    ),
    (
        "latched acked reset",
        LATCH,
        [(0, c(0, True)), (1, ACK), (2, c(2, False)), (3, RESET)],
        (N, False, False, False, False),
        [("lifecycle", "ACTIVE_ACKED", "NORMAL", "reset")],
    ),
    (
        "condition back while latched",
        LATCH,
        [(0, c(0, True)), (1, c(1, False)), (2, c(2, True))],
        (UNACK, True, False, False, False),
        [("condition", "INACTIVE", "ACTIVE", "condition")],
    ),
]


@pytest.mark.parametrize(
    ("policy", "steps", "expected", "last"),
    [row[1:] for row in LIFECYCLE_TABLE],
    ids=[row[0] for row in LIFECYCLE_TABLE],
)
def test_lifecycle_table(policy, steps, expected, last):
    final, trs = run(steps, policy)
    got = (
        final.lifecycle,
        final.condition_active,
        final.shelved,
        final.suppressed,
        final.out_of_service,
    )
    assert got == expected
    assert [(t.aspect, t.from_state, t.to_state, t.cause) for t in trs[-1]] == last
    _check_invariants(final, policy)
    # The journal of the whole run replays to the same observable state.
    flat = [t for tr in trs for t in tr]
    assert replay_journal(flat, ["a"])["a"] == final.status()


def test_expiry_entry_carries_expiry_time_and_audit_fields():
    final, trs = run([(0, Shelve(10.0, "parts ordered", "planner")), (25, Tick())])
    (shelve,), (expiry,) = trs
    assert shelve.who == "planner" and shelve.why == "parts ordered" and shelve.until_s == 10.0
    assert expiry.t_s == 10.0 and expiry.who == "system" and expiry.why == "shelve expired"
    assert final.last_t_s == 25.0


def test_shelved_and_suppressed_alarms_are_not_annunciated():
    st_, _ = run([(0, c(0, True))])
    assert st_.annunciated
    assert not run([(1, Shelve(9.0, "known", "p"))], state=st_)[0].annunciated
    assert not run([(1, c(1, True, valid=False))], state=st_)[0].annunciated
    assert not run([(1, RemoveFromService("f", "workshop"))], state=st_)[0].annunciated
    rtn, _ = run([(1, c(1, False))], state=st_)
    assert rtn.lifecycle is RTNUN and rtn.annunciated  # still needs an acknowledgement


def test_reset_carries_the_maintenance_record():
    _, trs = run([(0, c(0, True, 5.0)), (1, c(1, False, 1.0)), (2, RESET)], LATCH)
    (entry,) = trs[-1]
    assert (entry.who, entry.why, entry.work_order_id, entry.t_s) == (
        "fitter",
        "bearing replaced",
        "WO-4711",
        2.0,
    )
    assert entry.value == 1.0


# -- refused commands ------------------------------------------------------------------------

ILLEGAL = [
    ("ack NORMAL", PLAIN, [], ACK, "NORMAL"),
    ("ack ACKED", PLAIN, [(0, c(0, True)), (1, ACK)], ACK, "ACTIVE_ACKED"),
    ("reset non-latching", PLAIN, [(0, c(0, True)), (1, c(1, False))], RESET, "RETURNED_UNACKED"),
    ("reset while active", LATCH, [(0, c(0, True))], RESET, "ACTIVE_UNACKED"),
    ("reset NORMAL latching", LATCH, [], RESET, "NORMAL"),
    ("unshelve unshelved", PLAIN, [], Unshelve("p"), "NORMAL"),
    (
        "shelve twice",
        PLAIN,
        [(0, Shelve(50.0, "known", "p"))],
        Shelve(60.0, "again", "p"),
        "NORMAL",
    ),
    ("return in service", PLAIN, [], ReturnToService("f"), "NORMAL"),
    (
        "out of service twice",
        PLAIN,
        [(0, RemoveFromService("f", "x"))],
        RemoveFromService("f", "y"),
        "NORMAL",
    ),
]


@pytest.mark.parametrize(
    ("policy", "setup", "command", "state_name"),
    [row[1:] for row in ILLEGAL],
    ids=[row[0] for row in ILLEGAL],
)
def test_refused_commands_raise_and_change_nothing(policy, setup, command, state_name):
    engine = AlarmEngine({"a": policy})
    for t, ev in setup:
        engine.apply("a", ev, t) if not isinstance(ev, Condition) else engine.process([ev])
    before = repr(engine.state_dict())
    with pytest.raises(StateError, match=rf"'a'.*{state_name}"):
        engine.apply("a", command, 5.0)
    assert repr(engine.state_dict()) == before


@pytest.mark.parametrize(
    ("event", "error", "match"),
    [
        (Acknowledge(""), ParameterError, "who"),
        (Shelve(-1.0, "x", "p"), ParameterError, "until_s"),
        (Shelve(50.0, "", "p"), ParameterError, "reason"),
        (Reset("f", "done", ""), ParameterError, "work_order_id"),
        (c(3, True, aid="b"), ParameterError, "condition for 'b'"),
        (c(4, True), DataError, "differs"),
    ],
)
def test_bad_commands_raise(event, error, match):
    st_, _ = run([(0, c(0, True))])
    with pytest.raises(error, match=match):
        next_alarm_state(st_, event, PLAIN, 3.0)


def test_time_cannot_go_backwards():
    st_, _ = run([(10, c(10, True))])
    with pytest.raises(DataError, match="precedes"):
        next_alarm_state(st_, c(5, False), PLAIN, 5.0)
    engine = AlarmEngine({"a": PLAIN, "b": PLAIN})
    engine.process([c(10, True)])
    with pytest.raises(DataError, match="time-ordered"):
        engine.process([c(11, True, aid="b"), c(9, False)])
    assert engine.status("b").lifecycle is N  # the bad batch changed nothing


# -- deadband and delays ---------------------------------------------------------------------


def test_deadband_on_value():
    pol = AlarmPolicy(deadband_fraction=0.02)  # 0.2 on a limit of 10
    steps = [
        (0, c(0, True, 10.0, limit=10.0)),
        (1, c(1, False, 9.9, limit=10.0)),
        (2, c(2, False, 9.81, limit=10.0)),
        (3, c(3, False, 9.79, limit=10.0)),
    ]
    final, trs = run(steps, pol)
    assert [len(x) for x in trs] == [1, 0, 0, 1] and final.lifecycle is RTNUN
    falling = AlarmPolicy(direction=Direction.FALLING, deadband=0.5, deadband_fraction=0.0)
    steps = [
        (0, c(0, True, 4.0, limit=5.0)),
        (1, c(1, False, 5.4, limit=5.0)),
        (2, c(2, False, 5.5, limit=5.0)),
    ]
    assert [len(x) for x in run(steps, falling)[1]] == [1, 0, 1]


def test_on_delay_and_off_delay_timing():
    pol = AlarmPolicy(deadband_fraction=0.0, on_delay_s=5.0, off_delay_s=5.0)
    steps = [(0, c(0, True)), (4, c(4, True)), (5, c(5, True))]
    assert [len(x) for x in run(steps, pol)[1]] == [0, 0, 1]
    # An interruption restarts the on-delay: active again from 4 s, so 9 s is the earliest.
    steps = [(0, c(0, True)), (3, c(3, False)), (4, c(4, True)), (8, c(8, True)), (9, c(9, True))]
    assert [len(x) for x in run(steps, pol)[1]] == [0, 0, 0, 0, 1]
    # Off-delay: the clear condition must hold for 5 s.
    steps = [
        (0, c(0, True)),
        (10, c(10, False)),
        (12, c(12, True)),
        (13, c(13, False)),
        (17, c(17, False)),
        (18, c(18, False)),
    ]
    final, trs = run(steps, AlarmPolicy(deadband_fraction=0.0, off_delay_s=5.0))
    assert [len(x) for x in trs] == [1, 0, 0, 0, 0, 1] and final.lifecycle is RTNUN
    # Invalid data restart the timers too.
    steps = [
        (0, c(0, True)),
        (3, c(3, True, valid=False)),
        (6, c(6, True)),
        (10, c(10, True)),
        (11, c(11, True)),
    ]
    trs = run(steps, pol)[1]
    assert [x.aspect for tr in trs for x in tr] == ["suppression", "suppression", "lifecycle"]
    assert trs[-1][0].t_s == 11.0


def _noisy_conditions(rng, n=3600):
    limit = 10.0
    value = limit + 0.1 * rng.standard_normal(n)  # sits on the limit, 1 % noise
    return [
        Condition("vib", float(t), bool(v >= limit), float(v), Priority.LOW, True, limit)
        for t, v in enumerate(value)
    ]


def test_deadband_and_delays_suppress_chattering(rng):
    conds = _noisy_conditions(rng)
    raw = AlarmEngine({"vib": AlarmPolicy(deadband_fraction=0.0)})
    raw.process(conds)
    tuned = AlarmEngine(
        {"vib": AlarmPolicy(deadband_fraction=0.05, on_delay_s=10.0, off_delay_s=30.0)}
    )
    tuned.process(conds)
    k_raw, k_tuned = raw.kpis(0.0, 3600.0), tuned.kpis(0.0, 3600.0)
    assert k_raw.n_activations > 300 and k_raw.chattering == ("vib",)
    assert k_tuned.n_activations <= 1 and k_tuned.chattering == ()


@pytest.fixture
def rng():
    return np.random.default_rng(99)


# -- engine ----------------------------------------------------------------------------------


def test_engine_releases_expired_shelves_of_other_alarms_in_time_order():
    e = AlarmEngine({"a": PLAIN, "b": PLAIN, "z": PLAIN})
    e.shelve("z", 8.0, "known", "p", t_s=0.0)
    e.shelve("a", 10.0, "known", "p", t_s=1.0)
    out = e.process([c(20, True, aid="b")])
    assert [(x.alarm_id, x.aspect, x.t_s) for x in out] == [
        ("z", "shelving", 8.0),
        ("a", "shelving", 10.0),
        ("b", "lifecycle", 20.0),
    ]
    assert [x.seq for x in e.journal] == list(range(len(e.journal)))
    assert e.advance_to(30.0) == [] and e.now_s == 30.0


def test_engine_unknown_and_default_alarms():
    e = AlarmEngine({"a": PLAIN})
    with pytest.raises(ParameterError, match="unknown alarm id 'x'"):
        e.process([c(0, True, aid="x")])
    d = AlarmEngine({}, default_policy=PLAIN)
    assert d.status("x").lifecycle is N and d.alarm_ids == ()
    with pytest.raises(StateError):
        d.acknowledge("x", "op", t_s=0.0)
    assert d.alarm_ids == ()  # the refused command did not create the alarm
    d.process([c(1, True, aid="x")])
    assert d.alarm_ids == ("x",) and d.annunciated() == ["x"]


def test_journal_is_append_only():
    e = AlarmEngine({"a": LATCH})
    e.process([c(0, True, 3.0)])
    first = e.journal[0]
    snapshot = first.to_record()
    e.acknowledge("a", "op", "on it", t_s=1.0)
    e.process([c(2, False, 0.5)])
    e.reset("a", "fitter", "replaced", "WO-1", t_s=3.0)
    assert e.journal[0] is first and first.to_record() == snapshot
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.why = "edited"
    entries = e.journal.entries
    assert isinstance(entries, tuple)
    for name in ("__setitem__", "__delitem__", "pop", "remove", "clear", "insert", "extend"):
        assert not hasattr(e.journal, name)
    assert [x.to_state for x in e.journal] == [
        "ACTIVE_UNACKED",
        "ACTIVE_ACKED",
        "INACTIVE",
        "NORMAL",
    ]
    assert e.journal.since(2) == entries[2:]
    j = AlarmJournal()
    j.append(Transition(5.0, "a", Aspect.LIFECYCLE, "NORMAL", "ACTIVE_UNACKED", Cause.CONDITION))
    with pytest.raises(DataError, match="precedes"):
        j.append(Transition(4.0, "a", Aspect.LIFECYCLE, "ACTIVE_UNACKED", "NORMAL", Cause.ACK))


def test_engine_checkpoint_round_trip():
    e = AlarmEngine({"a": LATCH, "b": AlarmPolicy(on_delay_s=5.0)})
    e.process([c(0, True, 2.0), c(1, True, 2.0, aid="b")])  # b's on-delay is running
    e.shelve("a", 100.0, "parts ordered", "planner", t_s=2.0)
    d = e.state_dict()
    restored = AlarmEngine.from_state_dict(d, {"a": LATCH, "b": AlarmPolicy(on_delay_s=5.0)})
    tail = [c(6, True, 2.0, aid="b"), c(7, False, 0.0)]
    e.process(tail)
    restored.process(tail)
    assert repr(restored.state_dict()) == repr(e.state_dict())
    assert restored.status("b").lifecycle is UNACK  # the timer survived the restart
    with pytest.raises(ConfigError, match="lacks declared alarms"):
        AlarmEngine.from_state_dict(d, {"a": LATCH, "b": PLAIN, "c": PLAIN})


# -- KPIs ------------------------------------------------------------------------------------


def _activation(t, aid, prio=Priority.LOW):
    return [
        Transition(
            t, aid, Aspect.LIFECYCLE, "NORMAL", "ACTIVE_UNACKED", Cause.CONDITION, priority=prio
        ),
        Transition(
            t + 1.0,
            aid,
            Aspect.LIFECYCLE,
            "ACTIVE_UNACKED",
            "RETURNED_UNACKED",
            Cause.CONDITION,
            priority=prio,
        ),
    ]


def _crafted_journal():
    j = [
        Transition(-90000.0, "s", Aspect.LIFECYCLE, "NORMAL", "ACTIVE_UNACKED", Cause.CONDITION)
    ]  # standing since 25 h before the window's end
    for k in range(12):  # 12 activations in 2 minutes: a flood interval and chattering
        j += _activation(10.0 * k, "x")
    j += [
        Transition(
            1000.0,
            "y",
            Aspect.LIFECYCLE,
            "NORMAL",
            "ACTIVE_UNACKED",
            Cause.CONDITION,
            priority=Priority.HIGH,
        ),
        Transition(
            1060.0, "y", Aspect.LIFECYCLE, "ACTIVE_UNACKED", "ACTIVE_ACKED", Cause.ACK, who="op"
        ),
        Transition(1500.0, "y", Aspect.LIFECYCLE, "ACTIVE_ACKED", "NORMAL", Cause.CONDITION),
    ]
    j += [
        Transition(
            2000.0,
            "y",
            Aspect.LIFECYCLE,
            "NORMAL",
            "ACTIVE_UNACKED",
            Cause.CONDITION,
            priority=Priority.HIGH,
        )
    ]
    j += [
        Transition(
            2500.0,
            "z",
            Aspect.SHELVING,
            "UNSHELVED",
            "SHELVED",
            Cause.SHELVE,
            who="p",
            until_s=5000.0,
        )
    ]
    j += _activation(2600.0, "z")  # shelved: counted as an activation, not annunciated
    j += [
        Transition(
            3000.0, "w", Aspect.SUPPRESSION, "UNSUPPRESSED", "SUPPRESSED_BY_DESIGN", Cause.SUPPRESS
        )
    ]
    j += _activation(3100.0, "w")
    j += _activation(4000.0, "y")  # after the window
    return j


def test_kpis_on_a_crafted_journal():
    k = alarm_kpis(_crafted_journal(), 0.0, 3600.0, top_n=1)
    assert k.n_annunciated == 14 and k.n_activations == 16
    assert k.rate_per_hour == pytest.approx(14.0)
    assert k.rate_per_10min == pytest.approx(14.0 / 6.0)
    assert k.peak_per_10min == 12 and k.n_flood_intervals == 1
    assert k.flood_fraction == pytest.approx(1.0 / 6.0)
    assert k.chattering == ("x",)
    assert k.stale == ("s",)
    assert k.top == (("x", 12),) and k.top_share == pytest.approx(12.0 / 14.0)
    assert k.n_shelved == 1
    assert k.priority_counts == {"low": 12, "medium": 0, "high": 2, "critical": 0}
    assert k.mean_time_to_ack_s == pytest.approx(60.0)
    # A looser chattering definition and a shorter window change the figures as they must.
    k2 = alarm_kpis(_crafted_journal(), 0.0, 600.0, chatter_activations=13, stale_after_s=1e5)
    assert k2.chattering == () and k2.n_annunciated == 12 and k2.stale == ()
    assert alarm_kpis(_crafted_journal(), 0.0, 3600.0, flood_threshold=12).n_flood_intervals == 0


def test_kpi_arguments_are_validated():
    with pytest.raises(ParameterError, match="t_start_s < t_end_s"):
        alarm_kpis([], 10.0, 10.0)
    with pytest.raises(ParameterError, match="interval_s"):
        alarm_kpis([], 0.0, 10.0, interval_s=0.0)
    k = alarm_kpis([], 0.0, 10.0)
    assert k.n_annunciated == 0 and math.isnan(k.top_share) and math.isnan(k.mean_time_to_ack_s)


# -- health -> alarms ------------------------------------------------------------------------


def test_wear_at_action_level_latches_until_maintenance(rng):
    """End to end: the bearing-play indicator crosses the action level, the latching alarm
    holds while a warm joint reads lower, and only a maintenance reset clears it."""
    mm = 1e-3
    limits = FailureModeLimits(
        Direction.RISING,
        stop=LevelLimit(absolute=2.0 * mm),
        action=LevelLimit(absolute=1.0 * mm),
        warning=LevelLimit(absolute=0.5 * mm),
    )
    monitor = HealthMonitor(
        [IndicatorSpec("bearing.radial_displacement_m", "bearing", "m")],
        [FailureMode("bearing.radial_play", "bearing", "bearing.radial_displacement_m", limits)],
        BaselinePolicy(n_samples=20, min_samples=5),
    )
    t = np.arange(200.0) * 60.0
    play = np.concatenate([np.full(100, 0.2), np.full(50, 1.2), np.full(50, 0.9)]) * mm
    play = play + 0.005 * mm * rng.standard_normal(t.size)
    a = monitor.update("bearing.radial_displacement_m", t, play, np.ones(t.size, bool))
    engine = AlarmEngine(
        {
            "bearing.radial_play.action": AlarmPolicy(latching=True, on_delay_s=120.0),
            "bearing.radial_play.warning": AlarmPolicy(off_delay_s=300.0),
        }
    )
    conds = sorted(
        conditions_from_assessment(
            a["bearing.radial_play"], "action", "bearing.radial_play.action", Priority.MEDIUM
        )
        + conditions_from_assessment(
            a["bearing.radial_play"], "warning", "bearing.radial_play.warning", Priority.LOW
        ),
        key=lambda x: x.t_s,
    )
    engine.process(conds)
    act = engine.state("bearing.radial_play.action")
    assert act.lifecycle is UNACK and act.latched  # 0.9 mm < 1.0 mm but latched
    assert engine.status("bearing.radial_play.warning").lifecycle is UNACK
    first = next(
        x
        for x in engine.journal
        if x.alarm_id == "bearing.radial_play.action" and x.aspect is Aspect.LIFECYCLE
    )
    assert first.t_s == t[102]  # teach-in suppressed the start; on-delay of 2 samples
    assert first.priority is Priority.MEDIUM
    assert [x.aspect for x in engine.journal if x.alarm_id.endswith("action")][:2] == [
        "suppression",
        "suppression",
    ]
    engine.reset(
        "bearing.radial_play.action", "fitter", "bearing replaced", "WO-9", t_s=float(t[-1]) + 60.0
    )
    assert engine.status("bearing.radial_play.action").lifecycle is N


def test_valve_stuck_open_is_critical():
    e = AlarmEngine({"valve_left.stuck_open": PLAIN})
    e.process([Condition("valve_left.stuck_open", 0.0, True, 0.0, Priority.CRITICAL)])
    (entry,) = e.journal.entries
    assert entry.priority is Priority.CRITICAL
    assert e.kpis(0.0, 600.0).priority_counts["critical"] == 1


# -- properties over random command sequences ------------------------------------------------

POLICIES = {
    "plain": AlarmPolicy(deadband_fraction=0.03, on_delay_s=2.0, off_delay_s=3.0),
    "latch": AlarmPolicy(latching=True, deadband=0.2, deadband_fraction=0.0, on_delay_s=1.0),
    "low": AlarmPolicy(direction=Direction.FALLING, deadband_fraction=0.02),
}
IDS = tuple(POLICIES)
KINDS = ("cond", "cond", "cond", "cond", "ack", "shelve", "unshelve", "oos", "rts", "reset", "tick")

op_strategy = st.tuples(
    st.sampled_from(KINDS),
    st.sampled_from(IDS),
    st.floats(0.0, 20.0),
    st.floats(-1.5, 1.5),
    st.booleans(),
)


def _event(kind, aid, x, flag, now):
    limit = 10.0
    if kind == "cond":
        value = limit + x if aid != "low" else limit - x
        return Condition(
            aid, now, x >= 0.0, value, Priority.LOW, valid=flag or x > -1.2, limit=limit
        )
    return {
        "ack": Acknowledge("op", "c"),
        "shelve": Shelve(now + 5.0 + 10.0 * abs(x), "known", "planner"),
        "unshelve": Unshelve("planner"),
        "oos": RemoveFromService("fitter", "workshop"),
        "rts": ReturnToService("fitter"),
        "reset": Reset("fitter", "fixed", "WO-1"),
        "tick": Tick(),
    }[kind]


def _apply(engine, op, now):
    kind, aid, _, x, flag = op
    ev = _event(kind, aid, x, flag, now)
    if isinstance(ev, Condition):
        return engine.process([ev])
    return engine.apply(aid, ev, now)


def _check_invariants(s: AlarmState, policy: AlarmPolicy, now=-math.inf):
    if s.condition_active:
        assert s.lifecycle in ACTIVE_STATES
        assert math.isnan(s.raise_pending_since_s)
    else:
        assert math.isnan(s.clear_pending_since_s)
    if s.lifecycle in ACTIVE_STATES and not s.condition_active:
        assert policy.latching
    assert (s.lifecycle in ACTIVE_STATES) == (not math.isnan(s.active_since_s))
    assert s.shelved == (not math.isnan(s.shelved_until_s))
    if s.shelved:
        assert s.shelved_until_s > now and s.shelve_reason and s.shelved_by
    else:
        assert s.shelve_reason == "" and s.shelved_by == ""


@settings(max_examples=60, deadline=None)
@given(ops=st.lists(op_strategy, max_size=60), restart_at=st.integers(0, 60))
def test_random_command_sequences(ops, restart_at):
    """The engine never reaches an illegal state; refused commands change nothing; the
    journal replays to the final state; a save/restore anywhere continues identically."""
    engine = AlarmEngine(POLICIES)
    twin = AlarmEngine(POLICIES)
    now = 0.0
    for i, op in enumerate(ops):
        now += op[2]
        before = repr(engine.state_dict())
        try:
            _apply(engine, op, now)
            _apply(twin, op, now)
        except StateError as err:
            assert repr(engine.state_dict()) == before
            assert op[1] in str(err)
            with pytest.raises(StateError):
                _apply(twin, op, now)
        for aid in IDS:
            _check_invariants(engine.state(aid), POLICIES[aid], engine.now_s)
        if i == restart_at:
            twin = AlarmEngine.from_state_dict(twin.state_dict(), POLICIES)
    entries = engine.journal.entries
    assert [e.seq for e in entries] == list(range(len(entries)))
    assert all(a.t_s <= b.t_s for a, b in zip(entries[:-1], entries[1:], strict=True))
    assert replay_journal(entries, IDS) == engine.statuses()
    assert repr(twin.state_dict()) == repr(engine.state_dict())


@settings(max_examples=40, deadline=None)
@given(
    xs=st.lists(
        st.tuples(st.sampled_from(IDS), st.floats(0.0, 5.0), st.floats(-1.5, 1.5), st.booleans()),
        max_size=80,
    ),
    cuts=st.lists(st.integers(0, 80), max_size=5),
)
def test_process_is_chunk_invariant(xs, cuts):
    now, conds = 0.0, []
    for aid, dt, x, flag in xs:
        now += dt
        conds.append(_event("cond", aid, x, flag, now))
    whole = AlarmEngine(POLICIES)
    whole.process(conds)
    chunked = AlarmEngine(POLICIES)
    bounds = [0, *sorted(min(k, len(conds)) for k in cuts), len(conds)]
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        chunked.process(conds[a:b])
        chunked = AlarmEngine.from_state_dict(chunked.state_dict(), POLICIES)
    assert repr(chunked.state_dict()) == repr(whole.state_dict())


def test_state_dict_is_plain_data():
    e = AlarmEngine(POLICIES)
    e.process([Condition("plain", 0.0, True, 11.0, Priority.HIGH, True, 10.0)])
    e.shelve("latch", 50.0, "known", "planner", t_s=1.0)

    def check(x):
        if isinstance(x, dict):
            for v in x.values():
                check(v)
        elif isinstance(x, list):
            for v in x:
                check(v)
        else:
            assert type(x) in (bool, int, float, str), type(x)

    check(e.state_dict())
