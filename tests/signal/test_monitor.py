"""The per-vehicle monitor: chunk invariance, checkpoints, quiet when healthy, alarms on wear."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from articulation import checkpoint
from articulation.errors import DataError, StateError
from articulation.signal import health as hl
from articulation.signal.angle_faults import (
    GyroFault,
    GyroStatus,
    GyroUnit,
    PrimaryFault,
    PrimaryStatus,
    Source,
)
from articulation.signal.monitor import MonitorConfig, VehicleMonitor
from tests.signal.synthetic_streams import synthetic_batches

CFG = MonitorConfig(
    baseline=hl.BaselinePolicy(n_samples=20, duration_s=1e9, min_samples=10),
    wear_on_delay_s=2.0,
    wear_off_delay_s=2.0,
)


HS = hl.HealthState


def _journal(m):
    return json.dumps([e.to_record() for e in m.alarms.journal], default=str)


def _assert_same_health(a, b):
    """Two health reports field by field, exactly (NaN, an unknown value, equals NaN)."""
    assert type(a) is type(b)
    np.testing.assert_equal(dataclasses.asdict(a), dataclasses.asdict(b))


def _run(batches, restore_at=None):
    m = VehicleMonitor("bus-1", config=CFG)
    for i, b in enumerate(batches):
        m.process(b)
        if restore_at is not None and i == restore_at:
            m = VehicleMonitor.from_state_dict(
                checkpoint.loads(checkpoint.dumps(m.state_dict())), config=CFG
            )
    return m


@pytest.fixture(scope="module")
def whole():
    return _run(synthetic_batches(90.0, [], grow_after=20.0))


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(0.05, 89.95), min_size=1, max_size=12, unique=True), st.integers(0, 11))
def test_chunk_invariance_and_checkpoint(whole, cuts, restore):
    cuts = sorted(cuts)
    m = _run(synthetic_batches(90.0, cuts, grow_after=20.0), restore_at=min(restore, len(cuts)))
    assert _journal(m) == _journal(whole)
    _assert_same_health(m.health(), whole.health())
    assert m.fused_angle() == whole.fused_angle()


def _earlier_spelling(state, **fused):
    """A checkpoint as the monitor wrote it before its records were typed: the fused reading's
    enums by lower-case name, None for a valve parameter not identified."""
    kinds = {
        "primary_status": PrimaryStatus,
        "primary_fault": PrimaryFault,
        "gyro_status": GyroStatus,
        "gyro_fault": GyroFault,
    }
    row = dict(state["fused_last"])
    row.update({k: kind(row[k]).name.lower() for k, kind in kinds.items()})
    row["trusted_sources"] = [Source(s).name.lower() for s in row["trusted_sources"]]
    row["gyro_units"] = [GyroUnit(u).name.lower() for u in row["gyro_units"]]
    row.update(fused)
    valves = {
        side: {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in rec.items()}
        for side, rec in state["valve_last"].items()
    }
    return {**state, "fused_last": row, "valve_last": valves}


def test_a_checkpoint_of_the_earlier_spelling_restores(whole):
    state = checkpoint.loads(checkpoint.dumps(whole.state_dict()))
    old = _earlier_spelling(state)
    assert any(v is None for rec in old["valve_last"].values() for v in rec.values())
    assert isinstance(old["fused_last"]["primary_status"], str)
    m = VehicleMonitor.from_state_dict(old, config=CFG)
    assert m.fused_angle() == whole.fused_angle()
    _assert_same_health(m.health(), whole.health())
    assert m.state_dict()["fused_last"] == state["fused_last"]  # written in the new spelling
    # a gyro fault isolated to the front unit, by name
    m = VehicleMonitor.from_state_dict(
        _earlier_spelling(state, gyro_status="failed", gyro_fault="stuck", gyro_units=["front"]),
        config=CFG,
    )
    fused = m.fused_angle()
    assert (fused.gyro_status, fused.gyro_fault) == (GyroStatus.FAILED, GyroFault.STUCK)
    assert fused.gyro_units == (GyroUnit.FRONT,)
    comps = m.health().components
    assert comps["imu_front"].state == HS.ACTION and comps["imu_front"].fault == GyroFault.STUCK
    assert comps["imu_rear"].state == HS.OK


def test_wear_growth_raises_latched_alarms_and_reset_needs_a_record(whole):
    # every member's tone grows to 3.1x its taught-in level: action and beyond at the
    # metalastiks' limits (1.5x / 2x / 3x), only a warning at the bearing's wide band limits
    # (2.5x / 3.5x / 5x: its wear decision is the play indicator's)
    h = whole.health()
    assert h.components["metalastik_left"].state in (HS.ACTION, HS.STOP)
    assert h.components["bearing"].failure_modes["bearing.wear"].state == HS.WARNING
    st_ = whole.alarms.status("metalastik_left.wear.action")
    assert st_.condition_active and st_.lifecycle != "NORMAL"
    assert "metalastik_left.wear.action" in whole.alarms.annunciated()
    assert "bearing.wear.action" not in whole.alarms.annunciated()
    with pytest.raises(StateError, match="metalastik_left.wear.action"):  # active: refused
        whole.alarms.reset(
            "metalastik_left.wear.action",
            "tech",
            "replaced bushing",
            "WO-1",
            t_s=whole.alarms.now_s,
        )


def _series(updates, name):
    """(values, valid) of indicator ``name`` over the updates."""
    rows = [i for u in updates for i in u.indicators if i.name == name]
    return np.concatenate([i.values for i in rows]), np.concatenate([i.valid for i in rows])


def test_quiet_when_nothing_changes():
    m = VehicleMonitor("bus-1", config=CFG)
    updates = [m.process(b) for b in synthetic_batches(60.0, [10.0, 20.0, 45.0])]
    annunciating = [e for e in m.alarms.journal if e.to_state in ("ACTIVE_UNACKED",)]
    assert annunciating == []
    comps = m.health().components
    assert all(comps[c].state == HS.OK for c in ("bearing", "metalastik_left", "mount_right"))
    ind = comps["bearing"].indicators[0]
    assert ind.name == "bearing.transmissibility" and ind.unit == "1"
    # the band displacement is reported beside it (both axes) ...
    x, ok = _series(updates, "bearing.displacement_m")
    assert x[ok][-1] == pytest.approx(np.hypot(20e-6, 20e-6), rel=0.05)
    # ... and the transmissibility is it over the side-A band excitation of the same window
    xw, okw = _series(updates, "bearing.window_displacement_m")
    exc, ok_exc = _series(updates, "bearing.window_excitation_m")
    tw, ok_t = _series(updates, "bearing.window_transmissibility")
    assert ok_t.sum() > 30 and np.array_equal(ok_t, okw)  # 10 m/s: above the 5 m/s gate
    np.testing.assert_allclose(tw[ok_t], xw[ok_t] / exc[ok_t], rtol=1e-12)
    assert ind.value == pytest.approx(np.median(tw[ok_t][-30:]), rel=1e-12)


def test_primary_sensor_jump_raises_the_sensor_alarm():
    m = _run(synthetic_batches(30.0, [10.0, 20.0], primary_offset_after=15.0))
    assert m.fused_angle().primary_status in (PrimaryStatus.FAILED, PrimaryStatus.RECOVERING)
    assert any(
        e.alarm_id == "angle_primary.fault" and e.to_state == "ACTIVE_UNACKED"
        for e in m.alarms.journal
    )
    assert abs(np.degrees(m.fused_angle().angle_rad - np.radians(5) * np.sin(0.2 * 29.99))) < 0.5


def test_refuses_wrong_vehicle_and_replayed_sequence():
    batches = synthetic_batches(4.0, [2.0])
    m = VehicleMonitor("bus-2", config=CFG)
    with pytest.raises(DataError, match="bus-1"):
        m.process(batches[0])
    m = VehicleMonitor("bus-1", config=CFG)
    m.process(batches[0])
    with pytest.raises(DataError, match="seq"):
        m.process(batches[0])


def test_a_gap_in_the_stream_restarts_the_estimators_and_keeps_the_health():
    batches = synthetic_batches(70.0, [10.0, 20.0, 30.0, 40.0, 45.0, 50.0, 60.0])
    m = VehicleMonitor("bus-1", config=CFG)
    for b in batches[:4]:
        m.process(b)
    base = m._health.baseline("bearing.transmissibility")
    assert base is not None
    upd = [m.process(b) for b in batches[6:]]  # batches 4 and 5 (40-50 s) lost
    assert upd[0].gap == (40.0, 50.0)
    assert all(u.gap is None for u in upd[1:])
    assert m._health.baseline("bearing.transmissibility") == base
    assert m.fused_angle().t_s == pytest.approx(69.99)
    assert m.health().components["bearing"].state == HS.OK
    times = [e.t_s for e in m.alarms.journal]
    assert times == sorted(times)


def test_transitions_delivered_at_the_restart_after_a_gap_are_in_that_batchs_journal():
    # The window ending at 30 s is the first the wear baselines assess (10 windows to fill the
    # smoothing, 20 to teach in): the alarms leave suppression there. Its conditions wait for
    # the fusion's row at 30 s, so with 30-40 s lost they are delivered when the estimators
    # restart, and they belong to the journal of the batch that restarts them.
    batches = synthetic_batches(60.0, [10.0, 20.0, 30.0, 40.0, 50.0])
    m = VehicleMonitor("bus-1", config=CFG)
    updates = [m.process(b) for b in batches[:3] + batches[4:]]
    assert updates[3].gap == (30.0, 40.0)
    at_restart = [e for e in updates[3].journal if e.t_s <= 30.0]
    assert len(at_restart) == 21 and {str(e.aspect) for e in at_restart} == {"suppression"}
    assert [e for u in updates for e in u.journal] == list(m.alarms.journal.entries)


def test_sensor_dropout_and_stuck_output_are_diagnosed_per_sensor():
    from articulation.batches import Batch, Block, validate
    from articulation.layout import default_layout as m_layout

    batches = synthetic_batches(12.0, [4.0, 8.0])
    b = batches[1]  # 4-8 s: the rear IMU drops out for 1 s, an accelerometer freezes
    blocks = dict(b.blocks)
    g = blocks["imu.rear.gyro_z"]
    valid = np.ones(g.values.size, bool)
    valid[200:400] = False
    blocks["imu.rear.gyro_z"] = Block(g.values, valid, g.k0)
    p = blocks["acc.mount_left.eye.x"]
    frozen = p.values.copy()
    frozen[500:] = frozen[500]
    blocks["acc.mount_left.eye.x"] = Block(frozen, None, p.k0)
    batches[1] = validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), m_layout())
    m = VehicleMonitor("bus-1", config=CFG)
    for x in batches:
        m.process(x)
    raised = {e.alarm_id: e.t_s for e in m.alarms.journal if e.to_state == "ACTIVE_UNACKED"}
    # 50 ms of missing samples (the 10th at 200 Hz) after the first one at 5.0 s
    assert raised["imu_rear.signal_fault"] == pytest.approx(5.045)
    # 2 s of identical samples after it froze at 4.5 s
    assert raised["acc_mount_left_eye.signal_fault"] == pytest.approx(6.499)
    # the fusion loses the gyro difference too (its own dropout test, 50 ms + 0.2 s on-delay)
    assert 5.05 <= raised["imu.fault"] <= 5.05 + 0.2 + 0.5
    assert set(raised) == {"imu_rear.signal_fault", "acc_mount_left_eye.signal_fault", "imu.fault"}
    comps = m.health().components
    # both recovered in the last batch (the accelerometer moves again from 8 s on) as far as
    # their own checks go; the fusion still re-admits the gyro path (a 10 s dwell), and a
    # dropout of the pair is not isolated to a unit, so both IMUs read "warning" until then
    assert comps["acc_mount_left_eye"].state == HS.OK
    assert m.fused_angle().gyro_status == GyroStatus.RECOVERING
    assert comps["imu_rear"].state == comps["imu_front"].state == HS.WARNING
    returned = {e.alarm_id for e in m.alarms.journal if e.to_state == "RETURNED_UNACKED"}
    assert {"imu_rear.signal_fault", "acc_mount_left_eye.signal_fault"} <= returned
    assert comps["acc_bearing_front"].state == HS.OK


# -- impact indicator of the damper mounts ---------------------------------------------------

IMPACT_CFG = MonitorConfig(
    baseline=hl.BaselinePolicy(n_samples=20, duration_s=1e9, min_samples=10),
    impact_baseline=hl.BaselinePolicy(n_samples=10, duration_s=1e9, min_samples=5),
    impact_smoothing_min=3,
    wear_on_delay_s=2.0,
    wear_off_delay_s=2.0,
)


def _knocking(batches, knock_after_s):
    """The left damper's pressure difference reverses through +-10 bar every second; after
    ``knock_after_s`` the left mount's eye knocks 6 times a second (1 m/s^2 steps)."""
    from articulation.batches import Batch, Block, validate
    from articulation.layout import default_layout as m_layout

    out = []
    for b in batches:
        blocks = dict(b.blocks)
        p = blocks["pressure.left.chamber2"]
        t = (p.k0 + np.arange(p.values.size)) / 1000.0
        blocks["pressure.left.chamber2"] = Block(
            blocks["pressure.left.chamber1"].values + 10e5 * np.sin(2 * np.pi * t), None, p.k0
        )
        e = blocks["acc.mount_left.eye.x"]
        t = (e.k0 + np.arange(e.values.size)) / 1000.0
        knock = np.where(t >= knock_after_s, 0.5 * np.sign(np.sin(2 * np.pi * 3.0 * t)), 0.0)
        blocks["acc.mount_left.eye.x"] = Block(e.values + knock, None, e.k0)
        out.append(validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), m_layout()))
    return out


def _run_impacts(cuts, restore_at=None):
    m = VehicleMonitor("bus-1", config=IMPACT_CFG)
    for i, b in enumerate(_knocking(synthetic_batches(60.0, cuts), 30.0)):
        m.process(b)
        if restore_at is not None and i == restore_at:
            m = VehicleMonitor.from_state_dict(
                checkpoint.loads(checkpoint.dumps(m.state_dict())), config=IMPACT_CFG
            )
    return m


@pytest.fixture(scope="module")
def knocking():
    return _run_impacts([])


def test_mount_knocks_raise_the_lost_motion_alarms_not_the_other_mount(knocking):
    comps = knocking.health().components
    left, right = comps["mount_left"], comps["mount_right"]
    assert left.failure_modes["mount_left.lost_motion"].state == HS.STOP
    assert left.state == HS.STOP
    ind = left.indicators[1]
    assert ind.name == "mount_left.impact_kurtosis" and ind.unit == "1"
    assert ind.value > ind.limits.stop
    assert left.indicators[0].name == "mount_left.transmissibility"  # first, as before
    # the right damper's pressures never reverse: its impact indicator is never valid
    assert right.failure_modes["mount_right.lost_motion"].state == HS.UNKNOWN
    assert right.state == HS.OK
    raised = {e.alarm_id: e.t_s for e in knocking.alarms.journal if e.to_state == "ACTIVE_UNACKED"}
    assert {
        "mount_left.lost_motion.warning",
        "mount_left.lost_motion.action",
        "mount_left.lost_motion.stop",
    } <= set(raised)
    # the median of the last 15 windows passes the stop level once 8 of them knock, and the
    # on-delay of 2 s follows
    assert 30.0 + 8 < raised["mount_left.lost_motion.stop"] <= 30.0 + 8 + 3
    assert not any(a.startswith("mount_right") for a in raised)
    hist = knocking.indicator_history("mount_left.impact_kurtosis", 0.0, 60.0)
    assert hist.unit == "1" and hist.t_s.size
    assert hist.t_s.shape == hist.values.shape == hist.valid.shape and hist.valid.dtype == bool
    with pytest.raises(StateError, match="mount_left.lost_motion.action"):  # latched, active
        knocking.alarms.reset(
            "mount_left.lost_motion.action", "tech", "new eye", "WO-2", t_s=knocking.alarms.now_s
        )


@settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(0.05, 59.95), min_size=1, max_size=8, unique=True), st.integers(0, 8))
def test_impact_indicator_is_chunk_invariant_and_checkpointable(knocking, cuts, restore):
    cuts = sorted(cuts)
    m = _run_impacts(cuts, restore_at=min(restore, len(cuts)))
    assert _journal(m) == _journal(knocking)
    _assert_same_health(m.health(), knocking.health())


def _simulated_monitor(spec, duration_s=80.0):
    """Monitor of a simulated city drive (split integrator, road C) with one sensor fault."""
    from articulation.simulator.faults import parse_fault
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.routes import city_route
    from articulation.simulator.streams import StreamOptions, simulate_streams

    model = BusModel.for_load("empty")
    route = city_route(duration_s, np.random.default_rng(3), (20.0, 60.0), model)
    _, st_ = simulate_streams(
        model,
        route.steer,
        route.speed,
        duration_s,
        np.random.default_rng(5),
        faults=[parse_fault(spec)],
        integrator="split",
        options=StreamOptions(road_class="C", vehicle_seed=9),
    )
    m = VehicleMonitor("bus")
    for b in st_.cut_batches("bus", 10.0):
        m.process(b)
    return m


def test_stuck_gyro_raises_the_imu_alarm_and_not_the_primary_alarm():
    # The front gyro freezes at 50 s: the fusion isolates it (the rear one keeps moving), keeps
    # trusting the primary, and the monitor raises imu.fault (class "sensor" in campaigns).
    from articulation.campaigns.outcome import alarm_class

    m = _simulated_monitor("sensor_stuck:imu.front.gyro_z@50s")
    active = [e for e in m.alarms.journal if e.to_state == "ACTIVE_UNACKED"]
    imu = [e for e in active if e.alarm_id == "imu.fault"]
    # 0.2 s stuck run + 0.2 s on-delay, checked on the 0.5 s condition grid (measured 50.5 s)
    assert imu and 50.0 < imu[0].t_s <= 50.0 + 0.2 + 0.2 + 0.5
    assert imu[0].value == 2.0  # GyroFault.STUCK
    assert not any(e.alarm_id == "angle_primary.fault" for e in active)
    fused = m.fused_angle()
    assert fused.primary_status == PrimaryStatus.OK
    assert fused.gyro_status == GyroStatus.FAILED and fused.gyro_fault == GyroFault.STUCK
    assert fused.gyro_units == (GyroUnit.FRONT,)
    assert Source.GYRO not in fused.trusted_sources
    assert alarm_class("imu.fault") == "sensor"
    # the health view names the isolated unit; the other IMU stays ok
    comps = m.health().components
    assert comps["imu_front"].state == HS.ACTION and comps["imu_front"].fault == "stuck"
    assert comps["imu_rear"].state == HS.OK


# -- commissioning: teach-in until every baseline is complete (issue 11, item 3) ------------

COMM_CFG = MonitorConfig(
    baseline=hl.BaselinePolicy(n_samples=20, duration_s=1e9, min_samples=10),
    impact_baseline=hl.BaselinePolicy(n_samples=10, duration_s=1e9, min_samples=5),
    impact_smoothing_min=3,
    play_smoothing_min=3,
    wear_on_delay_s=2.0,
    wear_off_delay_s=2.0,
)


def _reversing(batches):
    """Both dampers' pressure differences reverse through +-10 bar at 1.5 Hz, so every 1 s
    window of the mounts and every 0.5 s window of the bearing holds a load reversal."""
    from articulation.batches import Batch, Block, validate
    from articulation.layout import default_layout as m_layout

    out = []
    for b in batches:
        blocks = dict(b.blocks)
        for side in ("left", "right"):
            p = blocks[f"pressure.{side}.chamber2"]
            t = (p.k0 + np.arange(p.values.size)) / 1000.0
            blocks[f"pressure.{side}.chamber2"] = Block(
                blocks[f"pressure.{side}.chamber1"].values + 10e5 * np.sin(2 * np.pi * 1.5 * t),
                None,
                p.k0,
            )
        out.append(validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), m_layout()))
    return out


def test_teach_in_until_every_baseline_is_complete_and_a_part_change_returns_to_it():
    from articulation.signal.reports import CommissioningState, TeachInEnd

    m = VehicleMonitor("bus-1", config=COMM_CFG)
    c = m.health().commissioning
    assert c.state == CommissioningState.TEACH_IN and math.isnan(c.since_s)
    names = list(m._health.indicators)
    # 7 transmissibilities, 2 mounts, the bearing
    assert list(c.indicators) == names and len(names) == 10
    assert all(
        p.samples == 0 and p.ends_by is None and not p.complete for p in c.indicators.values()
    )
    assert c.indicators["bearing.impact_kurtosis"].component == "bearing"
    assert c.indicators["bearing.transmissibility"].samples_needed == 20
    assert c.indicators["mount_left.impact_kurtosis"].samples_needed == 10
    states = []
    for b in _reversing(synthetic_batches(100.0, [float(t) for t in range(5, 100, 5)])):
        if b.t_start_s == 60.0:  # a new slewing ring: the bearing's teach-in starts again
            assert m.reset_baseline("bearing", "WO-7 new slewing ring", "tech") == [
                "bearing.transmissibility",
                "bearing.impact_kurtosis",
            ]
            c = m.health().commissioning
            assert (c.state, c.since_s) == (CommissioningState.TEACH_IN, 60.0)
            assert not c.indicators["bearing.transmissibility"].complete
            assert c.indicators["bearing.transmissibility"].samples == 0
            assert c.indicators["metalastik_left.transmissibility"].complete
            assert m.health().components["bearing"].state == HS.UNKNOWN
        m.process(b)
        c = m.health().commissioning
        states.append((b.t_end_s, c.state))
        if b.t_end_s == 15.0:  # under way: samples against those needed, from the first batch
            assert c.state == CommissioningState.TEACH_IN and c.since_s == 0.0
            p = c.indicators["metalastik_left.transmissibility"]
            assert 0 < p.samples < p.samples_needed and p.elapsed_s > 0
            assert p.ends_by == TeachInEnd.SAMPLES and math.isnan(p.t_learnt_s)
    learnt = [t for t, s in states if s == CommissioningState.COMMISSIONED]
    assert learnt and learnt[0] < 60.0  # commissioned before the part change ...
    assert states[-1][1] == CommissioningState.COMMISSIONED  # ... and again after it
    assert (60.0, CommissioningState.TEACH_IN) not in states[:11]
    assert any(s == CommissioningState.TEACH_IN for t, s in states if t > 60.0)
    c = m.health().commissioning
    assert c.since_s == max(p.t_learnt_s for p in c.indicators.values()) > 60.0
    for p in c.indicators.values():
        assert p.complete and p.samples == p.samples_needed and p.ends_by == TeachInEnd.SAMPLES
    assert c.indicators["bearing.transmissibility"].t_learnt_s > 60.0
    assert c.indicators["metalastik_left.transmissibility"].t_learnt_s < 60.0
    restored = VehicleMonitor.from_state_dict(
        checkpoint.loads(checkpoint.dumps(m.state_dict())), config=COMM_CFG
    )
    _assert_same_health(restored.health(), m.health())
    with pytest.raises(hl.ParameterError, match="not a member"):
        m.reset_baseline("valve_left", "WO-8", "tech")


def test_no_member_alarm_comes_from_an_incomplete_baseline():
    # Every member's relative motion grows from 20 s on (3x per 100 s) while the road input
    # (side A) stays: the transmissibility grows with it. No alarm of a member may come before
    # its indicator's baseline is complete, nor during the teach-in after a part change (the
    # left metalastik's at 60 s, whose action alarm is latched by then); once complete, the
    # factor limits raise them.
    m = VehicleMonitor("bus-1", config=COMM_CFG)
    watched = {f.name: f.indicator for f in m._health.failure_modes.values()}
    raised = []
    hidden_in_teach_in = []
    for b in _reversing(synthetic_batches(100.0, [10.0, 30.0, 60.0, 80.0], grow_after=20.0)):
        if b.t_start_s == 60.0:
            assert "metalastik_left.wear.action" in m.alarms.annunciated()
            m.reset_baseline("metalastik_left", "WO-9 new bushing", "tech")
        u = m.process(b)
        progress = m.health().commissioning.indicators
        for e in u.journal:
            fm = e.alarm_id.rsplit(".", 1)[0]
            if e.to_state == "ACTIVE_UNACKED" and fm in watched:
                raised.append(e.alarm_id)
                # the baseline in force when it was raised was complete before it
                assert progress[watched[fm]].complete, e
                assert progress[watched[fm]].t_learnt_s < e.t_s, e
        if not progress["metalastik_left.transmissibility"].complete:
            hidden_in_teach_in += [
                a for a in m.alarms.annunciated() if a.startswith("metalastik_left.wear")
            ]
        if b.t_end_s == 10.0:  # not assessed: no baseline yet
            bearing = m.health().components["bearing"]
            assert bearing.failure_modes["bearing.wear"].state == HS.UNKNOWN
            assert not progress["bearing.transmissibility"].complete
    assert {"metalastik_left.wear.action", "metalastik_right.wear.stop"} <= set(raised)
    p = m.health().commissioning.indicators["metalastik_left.transmissibility"]
    assert p.t_learnt_s > 60.0
    assert hidden_in_teach_in == []  # the latched alarms are suppressed meanwhile


# -- designed limits: transmissibility and the gates of the impact windows (section 6) -------


def test_transmissibility_is_the_ratio_above_the_speed_gate_only():
    from articulation.signal.monitor.displacement import transmissibility

    amp = np.array([2e-6, 4e-6, 4e-6, 1e-6, 3e-6])
    exc = np.array([1e-6, 2e-6, 2e-6, 0.0, np.nan])
    ok = np.array([True, True, False, True, True])
    speed = np.array([9.0, 7.0, 9.0, 9.0, 9.0])
    t, valid = transmissibility(amp, exc, ok, speed, 8.0)
    # below 8 m/s, an invalid window, no excitation and an unknown one are not valid
    assert valid.tolist() == [True, False, False, False, False]
    assert t[0] == pytest.approx(2.0) and np.isnan(t[1:]).all()


def test_setpoint_changes_carry_across_batches_and_mark_the_windows_they_fall_in():
    from articulation.signal.monitor.impacts import changed_in_windows

    # a change at 1.25 s marks the 1 s window (1, 2] s ends at 2 s, not the ones ending at 1 or
    # 3 s; the change at the first sample of a window (2.0 s) belongs to the window [2, 3)
    changes = {"left": np.array([1.25]), "right": np.array([2.0])}
    got = changed_in_windows(np.array([1.0, 2.0, 3.0, 4.0]), 1.0, changes)
    assert got.tolist() == [False, True, True, False]
    half = changed_in_windows(np.array([1.5, 2.0, 2.5]), 0.5, changes)
    assert half.tolist() == [True, False, True]


def _with_setpoints(batches, step_every_s):
    """Both valves' set points step between 5 and 60 bar every ``step_every_s``."""
    from articulation.batches import Batch, Block, validate
    from articulation.layout import default_layout as m_layout

    out = []
    for b in batches:
        blocks = dict(b.blocks)
        for side in ("left", "right"):
            blk = blocks[f"valve.{side}.setpoint"]
            t = (blk.k0 + np.arange(blk.values.size)) / 100.0
            high = (np.floor(t / step_every_s).astype(int) % 2) == 0
            blocks[f"valve.{side}.setpoint"] = Block(np.where(high, 60e5, 5e5), None, blk.k0)
        out.append(validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), m_layout()))
    return out


@pytest.mark.parametrize("cuts", [[], [12.3, 12.35, 31.0, 44.45]])
def test_windows_with_a_setpoint_change_are_left_out_of_the_lost_motion(cuts):
    # The set points change every 0.7 s: every 1 s window of the mounts holds a change, so the
    # knocking mount's indicator is never read and no lost-motion alarm is raised; the count
    # does not depend on where the batches are cut (the last set point carries over)
    batches = _with_setpoints(_knocking(synthetic_batches(60.0, cuts), 30.0), 0.7)
    m = VehicleMonitor("bus-1", config=IMPACT_CFG)
    updates = [m.process(b) for b in batches]
    _, ok = _series(updates, "mount_left.window_impact_kurtosis")
    assert ok.size > 50 and not ok.any()
    left = m.health().components["mount_left"]
    assert left.failure_modes["mount_left.lost_motion"].state == HS.UNKNOWN
    assert not [e for e in m.alarms.journal if e.alarm_id.startswith("mount_left.lost_motion")]
    # every 2.5 s: the windows without a change are read again, and the knocks found
    batches = _with_setpoints(_knocking(synthetic_batches(60.0, cuts), 30.0), 2.5)
    m = VehicleMonitor("bus-1", config=IMPACT_CFG)
    _, ok = _series([m.process(b) for b in batches], "mount_left.window_impact_kurtosis")
    assert 0.4 * ok.size < ok.sum() < 0.8 * ok.size
    assert m.health().components["mount_left"].state == HS.STOP


def _shaken_bearing(batches, amp_m):
    """Both sides of the bearing's pair shake at its x frequency with ``amp_m`` of motion: the
    relative motion stays, the side-A band excitation is ``amp_m``."""
    from articulation.batches import Batch, Block, validate
    from articulation.layout import default_layout as m_layout

    layout = m_layout()
    f = layout.component("bearing").frequency_hz("x")
    out = []
    for b in batches:
        blocks = dict(b.blocks)
        for ch in layout.channels:
            if ch.id.startswith("acc.") and ch.member == "bearing" and ch.axis == "x":
                blk = blocks[ch.id]
                t = (blk.k0 + np.arange(blk.values.size)) / ch.rate_hz
                shake = -amp_m * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t)
                blocks[ch.id] = Block(blk.values + shake, None, blk.k0)
        out.append(validate(Batch(b.vehicle_id, b.seq, b.t_start_s, b.t_end_s, blocks), layout))
    return out


def test_play_windows_are_read_only_on_a_quiet_road():
    quiet = VehicleMonitor("bus-1", config=COMM_CFG)
    rough = VehicleMonitor("bus-1", config=COMM_CFG)
    q_up = [quiet.process(b) for b in _reversing(synthetic_batches(40.0, [10.0, 25.5]))]
    r_up = [
        rough.process(b)
        for b in _shaken_bearing(_reversing(synthetic_batches(40.0, [10.0, 25.5])), 40e-6)
    ]
    exc_q, ok_q = _series(q_up, "bearing.window_excitation_m")
    exc_r, ok_r = _series(r_up, "bearing.window_excitation_m")
    assert np.median(exc_q[ok_q]) < 1e-6 and np.median(exc_r[ok_r]) == pytest.approx(40e-6, 0.1)
    _, play_q = _series(q_up, "bearing.window_impact_kurtosis")
    _, play_r = _series(r_up, "bearing.window_impact_kurtosis")
    assert play_q.sum() > 40 and not play_r.any()  # above 30 um: the healthy play rattles
    assert quiet._health.baseline("bearing.impact_kurtosis") is not None
    assert rough._health.baseline("bearing.impact_kurtosis") is None
    # the transmissibility reads the road input: the shaken bearing's is far lower
    t_q = quiet.health().components["bearing"].indicators[0].value
    t_r = rough.health().components["bearing"].indicators[0].value
    assert t_r < 0.1 * t_q


def test_wear_trend_cusum_of_minute_means_carries_its_partial_batch():
    from articulation.signal.limit_design import cusum
    from articulation.signal.monitor.trend_alarm import (
        WearTrendParams,
        WearTrendState,
        wear_trend_step,
    )

    p = WearTrendParams(spread=0.05, h=4.0, k=1.0, batch=60)
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(0.0, 0.3, 600), rng.normal(0.2, 0.3, 600)])
    t = np.arange(x.size) + 1.0
    # fed whole, or cut anywhere: the same means at the same times, the same statistic
    whole_state, t_w, s_w = wear_trend_step(WearTrendState(), t, x, p)
    state, ts, ss = WearTrendState(), [], []
    for a, b in [(0, 7), (7, 61), (61, 599), (599, 1130), (1130, 1200)]:
        state, t_i, s_i = wear_trend_step(state, t[a:b], x[a:b], p)
        ts.append(t_i)
        ss.append(s_i)
    np.testing.assert_array_equal(np.concatenate(ts), t_w)
    np.testing.assert_allclose(np.concatenate(ss), s_w, rtol=1e-12, atol=1e-12)
    assert state == whole_state and t_w.tolist() == list(np.arange(60.0, 1201.0, 60.0))
    expected, _ = cusum(x.reshape(20, 60).mean(axis=1) / 0.05, 1.0, math.inf)
    np.testing.assert_allclose(s_w, expected, rtol=1e-12)
    # a shift of 4 spreads after 10 minutes: the statistic stays at 0-ish, then climbs by
    # about 3 a minute
    assert s_w[9] < 4.0 < s_w[-1]


def test_a_sustained_transmissibility_rise_raises_the_wear_trend_alarm():
    # every member's relative motion grows 3x per 100 s from 60 s on, its road input stays: the
    # metalastik's CUSUM (k = 2, h = 7 spreads of 0.066) passes its threshold at the second
    # minute mean after its teach-in (ln T / c: about 0, then 0.85); the bearing and the
    # bumpers have no CUSUM; with it off, no trend alarm at all
    cuts = [50.0, 100.0, 150.0, 200.0]
    m = VehicleMonitor("bus-1", config=CFG)
    for b in synthetic_batches(260.0, cuts, grow_after=60.0):
        m.process(b)
    raised = {e.alarm_id for e in m.alarms.journal if e.to_state == "ACTIVE_UNACKED"}
    assert "metalastik_left.wear.trend" in raised
    t_learnt = m._health.baseline("metalastik_left.transmissibility").t_learnt_s
    first = min(
        e.t_s
        for e in m.alarms.journal
        if e.alarm_id == "metalastik_left.wear.trend" and e.to_state == "ACTIVE_UNACKED"
    )
    assert t_learnt + 60.0 < first <= t_learnt + 120.0
    assert not {a for a in raised if a.endswith(".wear.trend")} & {
        "bearing.wear.trend",
        "bumper_left.wear.trend",
    }
    off = VehicleMonitor("bus-1", config=dataclasses.replace(CFG, trend=None))
    for b in synthetic_batches(260.0, cuts, grow_after=60.0):
        off.process(b)
    assert not [e for e in off.alarms.journal if e.alarm_id.endswith(".wear.trend")]


def test_a_checkpoint_from_before_the_transmissibility_restores_with_its_teach_in_afresh(whole):
    # as an earlier version wrote it: the wear failure modes' learners on the band
    # displacement, no CUSUM alarms or state, no carried set point or excitation
    state = checkpoint.loads(checkpoint.dumps(whole.state_dict()))
    health = dict(state["health"])
    health["learners"] = {
        n.replace(".transmissibility", ".displacement_m"): v for n, v in health["learners"].items()
    }
    old = {
        **state,
        "health": health,
        "alarms": {
            **state["alarms"],
            "states": {
                k: v for k, v in state["alarms"]["states"].items() if not k.endswith(".trend")
            },
        },
        "trends": {k: v for k, v in state["trends"].items() if not k.endswith(".wear")},
        "history": {
            k.replace(".transmissibility", ".displacement_m"): v
            for k, v in state["history"].items()
        },
    }
    for key in ("setpoint", "wear_trend", "play_excitation_m"):
        old.pop(key)
    m = VehicleMonitor.from_state_dict(old, config=CFG)
    progress = m.health().commissioning.indicators
    assert progress["metalastik_left.transmissibility"].samples == 0  # taught in again
    assert not progress["metalastik_left.transmissibility"].complete
    kept = whole.health().commissioning.indicators["mount_left.impact_kurtosis"]
    assert progress["mount_left.impact_kurtosis"] == kept  # the other baselines are kept
    assert m.health().components["metalastik_left"].state == HS.UNKNOWN
    m.process(synthetic_batches(92.0, [90.0])[1])  # and it runs on


def test_a_teach_in_over_periods_reports_them_and_waits_for_the_last():
    """With baselines that must span two 40 s periods (the default: three of 30 minutes), 20
    windows of the first period alone leave every indicator in teach-in, reporting 1 of 2
    periods; the bus is commissioned only once the second period has its samples."""
    from dataclasses import replace

    from articulation.signal.reports import CommissioningState

    cfg = replace(
        COMM_CFG,
        baseline=replace(COMM_CFG.baseline, min_periods=2, period_s=40.0, min_period_samples=5),
        impact_baseline=replace(
            COMM_CFG.impact_baseline, min_periods=2, period_s=40.0, min_period_samples=2
        ),
    )
    m = VehicleMonitor("bus-1", config=cfg)
    seen = {}
    for b in _reversing(synthetic_batches(100.0, [float(t) for t in range(5, 100, 5)])):
        m.process(b)
        seen[b.t_end_s] = m.health().commissioning
    first = seen[40.0].indicators["metalastik_left.transmissibility"]
    assert seen[40.0].state == CommissioningState.TEACH_IN
    assert first.samples >= 20 and not first.complete
    assert (first.periods, first.periods_needed) == (1, 2)
    assert seen[100.0].state == CommissioningState.COMMISSIONED
    done = seen[100.0].indicators["metalastik_left.transmissibility"]
    assert done.complete and done.periods == 2 and 40.0 <= done.t_learnt_s < 100.0
