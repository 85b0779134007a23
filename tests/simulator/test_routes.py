"""Route composition (articulation.simulator.routes): analytic profiles, sizing against the
manoeuvre module, the simulated vehicle following the composed inputs, random city routes."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ParameterError
from articulation.simulator import manoeuvres as mv
from articulation.simulator.parameters import BusModel
from articulation.simulator.routes import (
    LaneChange,
    Stop,
    Straight,
    Turn,
    city_route,
    compose_route,
)
from articulation.simulator.simulation import simulate
from articulation.units import kmh_to_mps

MODEL = BusModel.for_load("empty")


def drive(route, output_dt_s=1e-2):
    return simulate(
        MODEL,
        route.steer,
        route.speed,
        route.duration_s,
        "alg",
        integrator="split",
        dt_s=1e-3,
        output_dt_s=output_dt_s,
    )


def test_straight_legs_ramp_at_their_acceleration_limit():
    route = compose_route(
        [
            Straight(10.0, distance_m=100.0),
            Straight(20.0, duration_s=30.0, accel_mps2=1.0),
            Straight(5.0, distance_m=200.0, accel_mps2=1.5),
        ]
    )
    # 100 m at 10 m/s; then 10 s ramp + 20 s at 20 m/s; then 10 s ramp (125 m) + 75 m at 5 m/s
    assert [s.t_end_s for s in route.spans] == pytest.approx([10.0, 40.0, 65.0])
    assert route.duration_s == pytest.approx(65.0)
    t = np.array([0.0, 10.0, 15.0, 20.0, 39.0, 40.0, 45.0, 50.0, 64.0])
    np.testing.assert_allclose(route.speed(t), [10, 10, 15, 20, 20, 20, 12.5, 5, 5])
    distances = [s.info["distance_m"] for s in route.spans]
    assert distances == pytest.approx([100.0, 150.0 + 400.0, 200.0])
    np.testing.assert_array_equal(route.steer(np.linspace(0, 65, 50)), 0.0)
    assert route.leg_index_at([0.0, 9.99, 10.0, 64.9, 99.0]).tolist() == [0, 0, 1, 2, 2]


def test_stop_brakes_to_standstill_and_dwells():
    route = compose_route(
        [
            Straight(12.0, duration_s=5.0),
            Stop(8.0, decel_mps2=1.2),
            Straight(12.0, duration_s=15.0, accel_mps2=1.2),
        ]
    )
    stop = route.spans[1]
    assert stop.kind == "stop" and stop.t_end_s - stop.t_start_s == pytest.approx(10.0 + 8.0)
    assert stop.info["braking_distance_m"] == pytest.approx(60.0)  # v²/(2a)
    np.testing.assert_allclose(
        route.speed([5.0, 11.0, 15.0, 23.0, 28.0, 33.0]), [12.0, 4.8, 0.0, 0.0, 6.0, 12.0]
    )
    r = drive(route)
    dwell = r.window(16.0, 22.5)
    assert np.all(r["u"] >= -1e-6)
    assert np.max(r["u"][dwell]) < 0.05  # the bus stands still at the stop
    assert np.max(np.abs(r["u"] - r["speed_ref"])) < 0.5  # the PI follows the ramps


def test_turn_is_sized_by_the_steady_state_turn_and_drives_its_radius():
    v, radius = kmh_to_mps(20.0), 20.0
    route = compose_route(
        [Straight(v, duration_s=3.0), Turn(radius, "left"), Straight(v, duration_s=8.0)]
    )
    turn = route.spans[1]
    ss = mv.steady_turn(MODEL, v, radius)
    assert turn.info["steer_amplitude_rad"] == pytest.approx(ss["phi_rad"])
    plateau = 0.5 * (turn.t_start_s + turn.t_end_s)
    assert route.steer(plateau) == pytest.approx(ss["phi_rad"])
    r = drive(route)
    hold = r.window(
        turn.t_start_s + turn.info["ramp_s"],
        turn.t_start_s + turn.info["ramp_s"] + turn.info["hold_s"],
    )
    w = r["omega1"][hold]
    radius_driven = np.hypot(r["u"][hold], r["v"][hold] + MODEL.vehicle.a1 * w) / np.abs(w)
    assert np.mean(radius_driven) == pytest.approx(radius, rel=0.05)
    heading = float(np.interp(turn.t_end_s + 3.0, r.t_s, r["psi1"]))
    assert heading == pytest.approx(math.pi / 2, abs=math.radians(10.0))
    # the right-hand turn is the mirror image
    right = compose_route(
        [Straight(v, duration_s=3.0), Turn(radius, "right"), Straight(v, duration_s=8.0)]
    )
    t = np.linspace(0, route.duration_s, 300)
    np.testing.assert_allclose(right.steer(t), -route.steer(t), atol=1e-15)


def test_small_turns_ramp_over_half_the_turn_and_integrate_to_their_angle():
    # Sizing arithmetic: with the steady-state yaw gain ω/φ of spec 10.1, the heading change
    # is (ω/φ)·∫φ dt; the trapezoid must make that the requested angle (ramp = half the
    # turning time when the default ramp is too long, no plateau left beyond one ramp).
    v = kmh_to_mps(50.0)
    radius = v * v / 1.2
    angle = math.radians(20.0)
    route = compose_route(
        [Straight(v, duration_s=2.0), Turn(radius, "right", angle), Straight(v, duration_s=10.0)]
    )
    turn = route.spans[1]
    turning_s = angle / abs(turn.info["yaw_rate_radps"])
    assert turn.info["ramp_s"] == pytest.approx(0.5 * turning_s)
    t = np.linspace(turn.t_start_s, turn.t_end_s, 20_001)
    integral = np.trapezoid(route.steer(t), t)
    gain = turn.info["yaw_rate_radps"] / turn.info["steer_amplitude_rad"]
    assert gain * integral == pytest.approx(-angle, rel=1e-6)
    # Driven, a gentle bend turns less than sized: below its set point the damper keeps the
    # joint almost locked (spec 7.2), so the bus is stiffer than the free-joint steady turn
    # (documented limitation of the sizing); it still turns the right way.
    r = drive(route)
    heading = float(np.interp(route.duration_s - 1.0, r.t_s, r["psi1"]))
    assert -angle < heading < -0.4 * angle


def test_lane_change_leg_reuses_the_calibrated_manoeuvre():
    v = kmh_to_mps(40.0)
    route = compose_route(
        [Straight(v, duration_s=2.0), LaneChange("left"), Straight(v, duration_s=10.0)]
    )
    lc = route.spans[1]
    want = mv.lane_change(MODEL, v).steer_amplitude_rad
    assert lc.info["steer_amplitude_rad"] == pytest.approx(want)
    r = drive(route)
    y = r.positions()["axle1"][:, 1]
    offset = np.interp(lc.t_end_s, r.t_s, y) - np.interp(lc.t_start_s, r.t_s, y)
    assert offset == pytest.approx(mv.LANE_WIDTH_M, abs=0.05)  # calibrated to 1 cm with D1


def test_bad_legs_are_rejected_with_a_reason():
    with pytest.raises(ParameterError, match="exactly one"):
        Straight(10.0, distance_m=10.0, duration_s=1.0)
    with pytest.raises(ParameterError, match="shorter than its speed ramp"):
        compose_route([Straight(10.0, duration_s=5.0), Straight(20.0, duration_s=5.0)])
    with pytest.raises(ParameterError, match="forward speed"):
        compose_route([Straight(10.0, duration_s=5.0), Stop(2.0), Turn(20.0)])
    with pytest.raises(ParameterError, match="initial_speed_mps"):
        compose_route([Turn(20.0)])
    with pytest.raises(ParameterError, match="direction"):
        Turn(20.0, "up")
    with pytest.raises(ParameterError, match="at least one leg"):
        compose_route([])
    with pytest.raises(ParameterError, match="not a route leg"):
        compose_route([Straight(10.0, duration_s=5.0), "left"])


def test_city_route_mixes_the_manoeuvres_inside_the_speed_band():
    route = city_route(600.0, np.random.default_rng(7))
    assert route.duration_s == pytest.approx(600.0, abs=1e-9)
    kinds = {s.kind for s in route.spans}
    assert kinds == {"straight", "turn", "lane_change", "stop"}
    lo, hi = kmh_to_mps(20.0), kmh_to_mps(60.0)
    for a, b in zip(route.spans, route.spans[1:], strict=False):
        assert b.t_start_s == a.t_end_s and b.speed_start_mps == a.speed_end_mps
    for s in route.spans:
        if s.kind in ("turn", "lane_change"):
            assert lo - 1e-9 <= s.speed_start_mps <= hi + 1e-9
        if s.kind == "turn":
            a_lat = s.speed_start_mps**2 / s.info["radius_m"]
            assert a_lat <= 2.5 + 1e-9
        if s.kind == "straight" and s.speed_end_mps > 0:
            assert lo - 1e-9 <= s.speed_end_mps <= hi + 1e-9
    t = np.linspace(0.0, 600.0, 6001)
    assert np.all((route.speed(t) >= 0) & (route.speed(t) <= hi + 1e-9))
    shares = route.shares()
    assert sum(shares.values()) == pytest.approx(1.0)
    assert shares["turn"] + shares["lane_change"] > 0.05
    m = route.manoeuvre()
    assert m.kind == "route" and m.duration_s == route.duration_s
    assert len(m.info["legs"]) == len(route.spans)


def test_city_route_is_reproducible_from_its_generator():
    a = city_route(200.0, np.random.default_rng(3))
    b = city_route(200.0, np.random.default_rng(3))
    c = city_route(200.0, np.random.default_rng(4))
    assert a.steer.rows == b.steer.rows and a.speed.rows == b.speed.rows
    assert a.speed.rows != c.speed.rows
    with pytest.raises(ParameterError, match="Generator"):
        city_route(100.0, 3)
    with pytest.raises(ParameterError, match="speed_band_kmh"):
        city_route(100.0, np.random.default_rng(1), (60.0, 20.0))


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    duration_s=st.floats(20.0, 240.0),
    band=st.sampled_from([(20.0, 60.0), (30.0, 50.0), (25.0, 25.0)]),
)
def test_any_city_route_is_contiguous_and_exactly_as_long_as_asked(seed, duration_s, band):
    route = city_route(duration_s, np.random.default_rng(seed), band, stops=seed % 2 == 0)
    assert route.duration_s == pytest.approx(duration_s, abs=1e-9)
    assert route.spans[0].t_start_s == 0.0
    for a, b in zip(route.spans, route.spans[1:], strict=False):
        assert b.t_start_s == a.t_end_s
    rows = route.steer.rows
    for a, b in zip(rows, rows[1:], strict=False):
        assert b[0] == pytest.approx(a[1])  # steer segments contiguous
    assert rows[-1][1] == pytest.approx(duration_s)
    if seed % 2:
        assert "stop" not in {s.kind for s in route.spans}
    assert np.max(route.speed(np.linspace(0, duration_s, 500))) <= kmh_to_mps(band[1]) + 1e-9


def test_the_bus_follows_a_city_route():
    route = city_route(120.0, np.random.default_rng(12))
    r = drive(route)
    assert np.max(np.abs(r["gamma"])) < MODEL.options.gamma_stop_rad
    assert np.all(r["u"] >= -1e-6)
    assert np.percentile(np.abs(r["u"] - r["speed_ref"]), 99) < 0.3
