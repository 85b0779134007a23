"""The monitor on the project's simulated streams, scored against the simulator's truth."""

import functools
from dataclasses import replace

import numpy as np
import pytest

from articulation.signal.health import HealthState
from articulation.signal.monitor import MonitorConfig, VehicleMonitor
from articulation.signal.valves import ValveState
from articulation.simulator import manoeuvres as mv
from articulation.simulator import routes, streams
from articulation.simulator.faults import parse_fault
from articulation.simulator.parameters import BusModel

# simulated drives of minutes to an hour: make test only (test_monitor.py is the inner loop's)
pytestmark = pytest.mark.slow

MODEL = BusModel.for_load("empty")

#: The default teach-in over one period of driving: these tests teach in and judge within one
#: continuous drive of 20-60 minutes, which the default's three half-hour periods outlast.
_DEFAULT = MonitorConfig()
ONE_DRIVE = replace(
    _DEFAULT,
    baseline=replace(_DEFAULT.baseline, min_periods=1),
    impact_baseline=replace(_DEFAULT.impact_baseline, min_periods=1),
)


def _run(route_s=240.0, seed=2, faults=(), manoeuvre=None, batch_s=1.0, config=None):
    rng = np.random.default_rng(seed)
    if manoeuvre is None:
        r = routes.city_route(route_s, np.random.default_rng(100 + seed))
        steer, speed, dur = r.steer, r.speed, route_s
    else:
        steer, speed, dur = manoeuvre.steer, manoeuvre.speed, manoeuvre.duration_s
    _, st = streams.simulate_streams(
        MODEL, steer, speed, dur, rng, faults=faults, integrator="split"
    )
    mon = VehicleMonitor("bus-1", config=config)
    updates = [mon.process(b) for b in st.cut_batches("bus-1", batch_s)]
    return st, mon, updates


@pytest.fixture(scope="module")
def city():
    return _run()


def test_displacement_estimate_of_every_member_matches_the_truth(city):
    st, mon, updates = city
    tr = st.truth
    fs_truth = 1.0 / (tr.t_s[1] - tr.t_s[0])
    checked = 0
    for member in (
        "bearing",
        "metalastik_left",
        "metalastik_right",
        "mount_left",
        "mount_right",
        "bumper_left",
        "bumper_right",
    ):
        name = f"{member}.window_displacement_m"
        rows = [i for u in updates for i in u.indicators if i.name == name]
        t = np.concatenate([i.t_s for i in rows])
        est = np.concatenate([i.values for i in rows])
        ok = np.concatenate([i.valid for i in rows])
        axes = [a for a in ("x", "y") if f"x.{member}.{a}_m" in tr.series]
        truth_t, _ = streams.band_amplitude_m(
            tr.displacement_m(member, axes[0]),
            fs_truth,
            mon.layout.component(member).frequency_hz(axes[0]),
        )
        truth = np.sqrt(
            sum(
                streams.band_amplitude_m(
                    tr.displacement_m(member, a),
                    fs_truth,
                    mon.layout.component(member).frequency_hz(a),
                )[1]
                ** 2
                for a in axes
            )
        )
        truth_at = np.interp(t - 0.5, truth_t, truth)  # window centre
        err = np.abs(est - truth_at)[ok]
        assert ok.mean() > 0.5, (member, ok.mean())
        bound = np.maximum(0.10 * truth_at[ok], 20e-6)
        assert np.percentile(err / bound, 95) < 1.0, member
        assert np.median(np.abs(est / truth_at - 1)[ok]) < 0.05, member  # honest: within 5 %
        checked += 1
    assert checked == 7


def test_healthy_city_route_raises_no_wear_or_valve_alarm(city):
    _, mon, _ = city
    raised = {e.alarm_id for e in mon.alarms.journal if e.to_state == "ACTIVE_UNACKED"}
    assert not {a for a in raised if ".wear." in a or a.startswith("valve_")}, raised
    assert not mon.emergency


@pytest.mark.parametrize("manoeuvre", ["turn-30m@45", "lane-change@80"])
def test_stuck_open_valve_is_flagged_fast_and_raises_the_emergency(manoeuvre):
    name, kmh = manoeuvre.split("@")
    man = mv.by_name(name, MODEL, float(kmh) / 3.6)
    fault = parse_fault("valve_stuck_open:valve_left=1@0s")
    st, mon, updates = _run(faults=[fault], manoeuvre=man, batch_s=0.5)
    alarms = [
        e
        for e in mon.alarms.journal
        if e.alarm_id == "valve_left.stuck_open" and e.to_state == "ACTIVE_UNACKED"
    ]
    assert alarms, [e.alarm_id for e in mon.alarms.journal]
    fast = np.flatnonzero(np.abs(np.degrees(st.truth["gamma_rate_rad_s"])) > 2.0)
    # flagged within 0.5 s of the first motion faster than 2 deg/s; in the 80 km/h lane change
    # the other valve still damps and the joint never moves that fast (0.55 deg/s), yet the
    # valve is caught during the manoeuvre
    if name == "turn-30m":
        assert fast.size
    if fast.size:
        assert alarms[0].t_s - st.truth.t_s[fast[0]] < 0.5
    assert alarms[0].t_s < man.t_end_steer_s  # during the lane change itself
    assert mon.health().components["valve_left"].diagnosis == ValveState.STUCK_OPEN
    assert mon.health().emergency is True


@pytest.mark.slow
def test_an_hour_of_fault_free_city_driving_raises_no_alarm_and_no_chattering():
    """One continuous simulated hour (split integrator, road class C, every sensor error):
    baselines are taught in during the first minutes, then nothing may annunciate."""
    rng = np.random.default_rng(7)
    route = routes.city_route(3600.0, np.random.default_rng(8))
    _, st = streams.simulate_streams(
        MODEL, route.steer, route.speed, 3600.0, rng, integrator="split"
    )
    mon = VehicleMonitor("bus-1", config=ONE_DRIVE)
    for b in st.cut_batches("bus-1", 10.0):
        mon.process(b)
    del st
    activations = [e for e in mon.alarms.journal if e.to_state == "ACTIVE_UNACKED"]
    assert activations == []
    kpis = mon.alarms.kpis(0.0, 3600.0)
    assert tuple(kpis.chattering) == ()
    comps = mon.health().components
    assert all(c.state == HealthState.OK for c in comps.values()), {
        k: c.state.label for k, c in comps.items()
    }
    assert mon._health.baseline("bearing.transmissibility") is not None  # it did assess


def _valid_windows(updates, name):
    rows = [i for u in updates for i in u.indicators if i.name == name]
    v = np.concatenate([i.values for i in rows])
    ok = np.concatenate([i.valid for i in rows])
    return v[ok]


@functools.cache
def _healthy_300(seed):
    """Indicator updates of a healthy 300 s city route (shared by the impact tests)."""
    return _run(route_s=300.0, seed=seed)[2]


def test_worn_mount_reads_above_the_healthy_spread():
    """Jerk kurtosis of the load-reversal windows (median over a 300 s route): healthy mounts
    of two routes against the left mount with 1 mm of lost motion on the first route."""
    healthy = [_healthy_300(3), _healthy_300(4)]
    _, _, worn = _run(route_s=300.0, seed=3, faults=[parse_fault("mount_wear:mount_left=1mm@0s")])
    spread = []
    for updates in healthy:
        for m in ("mount_left", "mount_right"):
            k = _valid_windows(updates, f"{m}.window_impact_kurtosis")
            assert k.size >= 8, (m, k.size)  # load reversals happen in city driving
            spread.append(np.median(k))
    # Gaussian jerk: 3 whatever the speed and road (measured 2.9-3.2)
    assert max(abs(np.array(spread) - 3.0)) < 0.4, spread
    k_worn = np.median(_valid_windows(worn, "mount_left.window_impact_kurtosis"))
    assert k_worn > 3.0 * max(spread), (k_worn, spread)  # measured 17.6 against <= 3.2
    k_other = np.median(_valid_windows(worn, "mount_right.window_impact_kurtosis"))
    assert k_other < 1.3 * max(spread)  # the other mount is not blamed
    n = _valid_windows(worn, "mount_left.window_impacts")
    n0 = _valid_windows(healthy[0], "mount_left.window_impacts")
    assert n.mean() > 5 * max(n0.mean(), 0.1), (n.mean(), n0.mean())


@pytest.mark.slow
def test_lost_motion_at_the_action_limit_is_flagged_after_a_healthy_teach_in():
    """20 min of city driving, 1 mm of lost motion in the left mount from 10 min on (the
    action limit of the layout): the baseline is taught in on the healthy part, the action
    alarm follows within the worn 10 minutes, nothing is raised before the onset."""
    onset = 600.0
    st, mon, _ = _run(
        route_s=1200.0,
        seed=3,
        faults=[parse_fault(f"mount_wear:mount_left=1mm@{onset:g}s")],
        config=ONE_DRIVE,
    )
    base = mon._health.baseline("mount_left.impact_kurtosis")
    assert base is not None and base.t_learnt_s < onset
    raised = {}
    for e in mon.alarms.journal:
        if e.to_state == "ACTIVE_UNACKED":
            raised.setdefault(e.alarm_id, e.t_s)
    assert all(t >= onset for t in raised.values()), raised
    assert onset < raised["mount_left.lost_motion.action"] < onset + 600.0
    assert not any(a.startswith("mount_right") for a in raised), raised
    lm = mon.health().components["mount_left"].failure_modes["mount_left.lost_motion"]
    assert lm.state in (HealthState.ACTION, HealthState.STOP)


def test_bearing_play_at_the_warning_limit_reads_above_the_healthy_spread():
    """Pooled kurtosis of the second difference of the bearing's x and y relative
    accelerations in 0.5 s windows where a damper's pressure difference reverses (the lateral
    pin force reverses with it): healthy bearings of two routes against 0.5 mm of play (the
    warning limit of the layout) on the first route."""
    healthy = [_healthy_300(3), _healthy_300(4)]
    _, _, worn = _run(route_s=300.0, seed=3, faults=[parse_fault("bearing_play:bearing=0.5mm@0s")])
    spread = []
    for updates in healthy:
        k = _valid_windows(updates, "bearing.window_impact_kurtosis")
        assert k.size >= 10, k.size  # load reversals happen in city driving
        spread.append(np.median(k))
    # near Gaussian, a little above 3: the new bearing's 0.05 mm play rattles (measured
    # 3.2-4.4 on 600 s routes)
    assert 2.8 < min(spread) and max(spread) < 5.5, spread
    k_worn = np.median(_valid_windows(worn, "bearing.window_impact_kurtosis"))
    assert k_worn > 3.0 * max(spread), (k_worn, spread)
    # the mounts are not blamed for the bearing's knocks
    for m in ("mount_left", "mount_right"):
        k_m = np.median(_valid_windows(worn, f"{m}.window_impact_kurtosis"))
        assert k_m < 4.0, (m, k_m)


@pytest.mark.slow
def test_bearing_play_at_the_action_limit_is_flagged_after_a_healthy_teach_in():
    """20 min of city driving, 1 mm of play in the bearing from 10 min on (the action limit of
    the layout): the play indicator's baseline is taught in on the healthy part, its action
    alarm follows within the worn 10 minutes, nothing is raised before the onset and no mount
    is blamed."""
    onset = 600.0
    st, mon, _ = _run(
        route_s=1200.0,
        seed=3,
        faults=[parse_fault(f"bearing_play:bearing=1mm@{onset:g}s")],
        config=ONE_DRIVE,
    )
    base = mon._health.baseline("bearing.impact_kurtosis")
    assert base is not None and base.t_learnt_s < onset
    assert 2.8 < base.centre < 5.5, base
    raised = {}
    for e in mon.alarms.journal:
        if e.to_state == "ACTIVE_UNACKED":
            raised.setdefault(e.alarm_id, e.t_s)
    assert all(t >= onset for t in raised.values()), raised
    assert onset < raised["bearing.play.action"] < onset + 600.0, raised
    assert not any(a.startswith("mount_") for a in raised), raised
    fm = mon.health().components["bearing"].failure_modes["bearing.play"]
    assert fm.state in (HealthState.ACTION, HealthState.STOP)


@functools.cache
def _drive(profile, band_kmh, road_class, vehicle=6, trip_s=300.0):
    """Window indicators of one healthy trip of one vehicle (its sensors: the vehicle seed) on
    a drive profile, speed band and ISO 8608 road class."""
    from articulation.simulator.profiles import DRIVE_PROFILES

    route = DRIVE_PROFILES[profile](
        trip_s, np.random.default_rng(40 + vehicle), MODEL, speed_band_kmh=band_kmh
    )
    _, st = streams.simulate_streams(
        MODEL,
        route.steer,
        route.speed,
        trip_s,
        np.random.default_rng(41 + vehicle),
        integrator="split",
        options=streams.StreamOptions(road_class=road_class, vehicle_seed=vehicle),
    )
    mon = VehicleMonitor("bus-1")
    return [mon.process(b) for b in st.cut_batches("bus-1", 10.0)]


def test_a_healthy_joint_reads_alike_on_a_fast_smooth_and_a_slow_rough_drive():
    """The same healthy vehicle on a suburban drive at 60-80 km/h on a class B road and a city
    drive at 30-60 km/h on a class D road (above every member's speed gate, so that each has
    windows on both): the band displacement of every member differs by more than 2x (the road
    input; measured 2.5-3.4x), its transmissibility (over the side-A excitation,
    docs/health-and-alarms.md section 6.3) by less than 12 % (measured 0-8 %), the bearing's by
    less than 30 % (0.75: its trip medians spread most, 0.88-1.33 on the tuning drives), each
    well inside its designed warning factor (1.3-1.4, the bearing's 2.2)."""
    fast = _drive("suburban", (60.0, 80.0), "B")
    slow = _drive("city", (30.0, 60.0), "D")
    ratios = {}
    for member in (
        "bearing",
        "metalastik_left",
        "metalastik_right",
        "mount_left",
        "mount_right",
        "bumper_left",
        "bumper_right",
    ):
        x_f = np.median(_valid_windows(fast, f"{member}.window_displacement_m"))
        x_s = np.median(_valid_windows(slow, f"{member}.window_displacement_m"))
        t_f = _valid_windows(fast, f"{member}.window_transmissibility")
        t_s = _valid_windows(slow, f"{member}.window_transmissibility")
        assert t_f.size > 60 and t_s.size > 60, (member, t_f.size, t_s.size)
        ratios[member] = (x_s / x_f, np.median(t_s) / np.median(t_f))
    for member, (raw, tr) in ratios.items():
        assert raw > 2.0, ratios  # the rough road shakes the joint harder, even slowly
        tol = 0.3 if member == "bearing" else 0.12
        assert abs(tr - 1.0) < tol, ratios
