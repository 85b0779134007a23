"""Drive profiles (articulation.simulator.profiles) and the route pieces they need
(routes.SteerTurn, RouteDraft, city routes down to 10 km/h): exact length, speeds inside the
band, reproducibility, each profile's own shape, and the bus following them."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import ParameterError
from articulation.plant import STEER_LOCK_RAD
from articulation.simulator import manoeuvres as mv
from articulation.simulator.parameters import BusModel
from articulation.simulator.profiles import (
    DRIVE_PROFILES,
    depot_route,
    lane_change_route,
    suburban_route,
)
from articulation.simulator.routes import (
    MIN_LANE_CHANGE_LENGTH_M,
    MIN_STEER_TURN_SPEED_MPS,
    RouteDraft,
    SteerTurn,
    Straight,
    city_route,
    compose_route,
    lane_change_period_s,
)
from articulation.simulator.simulation import simulate
from articulation.units import kmh_to_mps

MODEL = BusModel.for_load("empty")


def drive(route, model=MODEL):
    return simulate(
        model,
        route.steer,
        route.speed,
        route.duration_s,
        "alg",
        integrator="split",
        dt_s=1e-3,
        output_dt_s=1e-2,
    )


def commanded_kmh(route, n=4001):
    return route.speed(np.linspace(0.0, route.duration_s, n)) * 3.6


def assert_contiguous(route, duration_s):
    assert route.duration_s == pytest.approx(duration_s, abs=1e-9)
    assert route.spans[0].t_start_s == 0.0
    for a, b in zip(route.spans, route.spans[1:], strict=False):
        assert b.t_start_s == a.t_end_s and b.speed_start_mps == a.speed_end_mps
    rows = route.steer.rows
    for a, b in zip(rows, rows[1:], strict=False):
        assert b[0] == pytest.approx(a[1])
    assert rows[-1][1] == pytest.approx(duration_s)


def assert_cruising_in_band(route, band_kmh):
    lo, hi = kmh_to_mps(band_kmh[0]), kmh_to_mps(band_kmh[1])
    for s in route.spans:
        if s.kind in ("turn", "lane_change"):
            assert lo - 1e-9 <= s.speed_start_mps <= hi + 1e-9
        if s.kind == "straight" and s.speed_end_mps > 0:
            assert lo - 1e-9 <= s.speed_end_mps <= hi + 1e-9
    v = commanded_kmh(route)
    assert np.all(v >= 0.0) and np.all(v <= band_kmh[1] + 1e-9)


def test_the_registry_names_every_profile_with_its_band():
    assert set(DRIVE_PROFILES) == {"city", "suburban", "lane_changes", "depot"}
    bands = {name: p.speed_band_kmh for name, p in DRIVE_PROFILES.items()}
    assert bands == {
        "city": (20.0, 60.0),
        "suburban": (50.0, 80.0),
        "lane_changes": (80.0, 80.0),
        "depot": (3.0, 8.0),
    }
    for name, profile in DRIVE_PROFILES.items():
        assert profile.name == name
        route = profile(120.0, np.random.default_rng(5), MODEL)
        assert_contiguous(route, 120.0)
        assert_cruising_in_band(route, profile.speed_band_kmh)
    # a band and the profile's own parameters pass through
    r = DRIVE_PROFILES["suburban"](
        120.0, np.random.default_rng(5), MODEL, (60.0, 70.0), stops=False
    )
    assert_cruising_in_band(r, (60.0, 70.0))
    assert "stop" not in {s.kind for s in r.spans}
    with pytest.raises(TypeError):
        DRIVE_PROFILES["depot"](60.0, np.random.default_rng(1), MODEL, lock_fractoin=(0.5, 1.0))


@settings(max_examples=16, deadline=None)
@given(
    name=st.sampled_from(sorted(DRIVE_PROFILES)),
    seed=st.integers(0, 10_000),
    duration_s=st.floats(20.0, 400.0),
)
def test_every_profile_is_exactly_as_long_as_asked_inside_its_band_and_reproducible(
    name, seed, duration_s
):
    profile = DRIVE_PROFILES[name]
    a = profile(duration_s, np.random.default_rng(seed), MODEL)
    assert_contiguous(a, duration_s)
    assert_cruising_in_band(a, profile.speed_band_kmh)
    b = profile(duration_s, np.random.default_rng(seed), MODEL)
    assert a.steer.rows == b.steer.rows and a.speed.rows == b.speed.rows
    assert [s.as_dict() for s in a.spans] == [s.as_dict() for s in b.spans]


def test_another_seed_draws_another_route():
    for name, profile in DRIVE_PROFILES.items():
        a = profile(300.0, np.random.default_rng(1), MODEL)
        b = profile(300.0, np.random.default_rng(2), MODEL)
        assert (a.steer.rows, a.speed.rows) != (b.steer.rows, b.speed.rows), name


def test_suburban_drives_fast_with_gentle_bends_and_few_stops():
    route = suburban_route(3600.0, np.random.default_rng(0), MODEL)
    assert_cruising_in_band(route, (50.0, 80.0))
    kinds = [s.kind for s in route.spans]
    assert {"straight", "turn", "lane_change", "stop"} == set(kinds)
    for s in route.spans:
        if s.kind == "turn":  # long gentle bends, no junction turns
            v = s.speed_start_mps
            assert v >= kmh_to_mps(50.0) - 1e-9
            assert v * v / s.info["radius_m"] <= 1.2 + 1e-9
            assert s.info["angle_rad"] <= math.radians(60.0) + 1e-12
    city = city_route(3600.0, np.random.default_rng(0), model=MODEL)
    assert kinds.count("stop") < [s.kind for s in city.spans].count("stop") / 2
    assert 4 <= kinds.count("stop") <= 15  # a stop every 5-15 km
    v = commanded_kmh(route)
    assert np.mean(v >= 50.0) > 0.8  # cruising at speed most of the time


def test_lane_changes_repeat_at_one_speed_with_the_calibrated_amplitude():
    duration = 300.0
    route = lane_change_route(duration, np.random.default_rng(4), MODEL)
    np.testing.assert_allclose(commanded_kmh(route), 80.0, rtol=1e-12)
    changes = [s for s in route.spans if s.kind == "lane_change"]
    # one lane change of 4 s per 6-12 s of straight running before it
    assert math.floor((duration - 1.0) / (4.0 + 12.0)) <= len(changes)
    assert len(changes) <= math.ceil(duration / (4.0 + 6.0))
    # they fill the route: what is left after the last one is shorter than one more spacing
    # and lane change (plus the 1 s a drawn route keeps free at its end)
    assert duration - changes[-1].t_end_s < 12.0 + 4.0 + 1.0
    amplitude = mv.lane_change(MODEL, kmh_to_mps(80.0)).steer_amplitude_rad
    signs = [math.copysign(1.0, s.info["steer_amplitude_rad"]) for s in changes]
    for s in changes:
        assert abs(s.info["steer_amplitude_rad"]) == pytest.approx(amplitude, rel=1e-12)
        assert s.info["width_m"] == 2.5 and s.t_end_s - s.t_start_s == pytest.approx(4.0)
    assert all(a == -b for a, b in zip(signs, signs[1:], strict=False))  # left, right, left...
    for before in (
        route.spans[i - 1] for i, s in enumerate(route.spans) if s.kind == "lane_change"
    ):
        assert before.kind == "straight" and 6.0 <= before.t_end_s - before.t_start_s <= 12.0
    # the steer is one sine period per lane change and zero between
    t = np.linspace(0.0, duration, 30_001)
    steer = route.steer(t)
    inside = np.zeros_like(t, dtype=bool)
    for s in changes:
        inside |= (t > s.t_start_s) & (t < s.t_end_s)
    assert np.all(steer[~inside] == 0.0)
    assert np.max(np.abs(steer)) == pytest.approx(amplitude, rel=1e-3)
    slower = lane_change_route(120.0, np.random.default_rng(4), MODEL, speed_band_kmh=(60, 60))
    np.testing.assert_allclose(commanded_kmh(slower), 60.0, rtol=1e-12)
    with pytest.raises(ParameterError, match="lane changes need"):
        lane_change_route(60.0, np.random.default_rng(4), MODEL, speed_band_kmh=(2.0, 3.0))


def test_depot_creeps_below_8_kmh_with_tight_turns_from_a_standstill():
    route = depot_route(1800.0, np.random.default_rng(3), MODEL)
    v = commanded_kmh(route, 20_001)
    assert v[0] == 0.0 and np.max(v) <= 8.0 + 1e-9 and np.max(v) >= 7.0
    assert np.all(v >= 0.0)  # never reversing
    turns = [s for s in route.spans if s.kind == "turn"]
    assert len(turns) >= 20 and {s.info["angle_rad"] for s in turns} == {math.pi / 2, math.pi}
    for s in turns:
        assert 0.6 * STEER_LOCK_RAD <= abs(s.info["steer_amplitude_rad"]) <= STEER_LOCK_RAD
        assert kmh_to_mps(3.0) - 1e-9 <= s.speed_start_mps <= kmh_to_mps(5.0) + 1e-9
    assert route.shares()["stop"] > 0.1
    for bad in ((1.0, 8.0), (3.0, 20.0)):
        with pytest.raises(ParameterError, match="depot drive's speed_band_kmh"):
            depot_route(60.0, np.random.default_rng(1), MODEL, speed_band_kmh=bad)
    with pytest.raises(ParameterError, match="lock_fraction"):
        depot_route(60.0, np.random.default_rng(1), MODEL, lock_fraction=(0.8, 1.2))


def test_steer_turns_are_sized_kinematically_and_driven_close_to_it():
    v = kmh_to_mps(5.0)
    steer = math.radians(30.0)
    route = compose_route(
        [Straight(v, duration_s=3.0), SteerTurn(steer, "left"), Straight(v, duration_s=6.0)], MODEL
    )
    turn = route.spans[1]
    wheelbase = MODEL.vehicle.a1 + MODEL.vehicle.b2
    t = np.linspace(turn.t_start_s, turn.t_end_s, 40_001)
    heading = np.trapezoid(v * np.tan(route.steer(t)) / wheelbase, t)
    assert heading == pytest.approx(math.pi / 2, rel=1e-6)
    assert turn.info["radius_m"] == pytest.approx(wheelbase / math.sin(steer))
    r = drive(route)
    driven = float(np.interp(turn.t_end_s, r.t_s, r["psi1"]))
    assert driven == pytest.approx(math.pi / 2, rel=0.1)
    # a short turn has no hold: the ramps are shortened to the angle
    short = compose_route([Straight(v, duration_s=1.0), SteerTurn(steer, "right", 0.1)], MODEL)
    assert short.spans[1].info["hold_s"] == 0.0 and short.spans[1].info["ramp_s"] < 3.0
    t = np.linspace(short.spans[1].t_start_s, short.spans[1].t_end_s, 40_001)
    assert np.trapezoid(v * np.tan(short.steer(t)) / wheelbase, t) == pytest.approx(-0.1, rel=1e-6)
    with pytest.raises(ParameterError, match="steering lock"):
        SteerTurn(STEER_LOCK_RAD * 1.01)
    with pytest.raises(ParameterError, match="forward speed"):
        compose_route([Straight(0.3, duration_s=2.0), SteerTurn(steer)], MODEL)
    compose_route([Straight(MIN_STEER_TURN_SPEED_MPS, duration_s=2.0), SteerTurn(steer)], MODEL)


def test_city_routes_work_down_to_a_10_kmh_band_floor():
    for band in ((10.0, 10.0), (10.0, 30.0)):
        route = city_route(600.0, np.random.default_rng(2), band, MODEL)
        assert_contiguous(route, 600.0)
        assert_cruising_in_band(route, band)
        assert {"turn", "lane_change"} <= {s.kind for s in route.spans}
        for s in route.spans:
            if s.kind == "lane_change":  # at least 20 m long: 7.2 s at 10 km/h
                assert s.speed_start_mps * s.info["period_s"] >= MIN_LANE_CHANGE_LENGTH_M - 1e-9
                assert abs(s.info["steer_amplitude_rad"]) < math.radians(15.0)
    # from 18 km/h the 4 s sine of spec 10.2 is kept as it is (bit for bit)
    assert lane_change_period_s(kmh_to_mps(18.0)) == mv.LANE_PERIOD_S
    assert lane_change_period_s(kmh_to_mps(10.0)) == pytest.approx(7.2)


def test_the_bus_follows_every_profile():
    for name, duration in (("depot", 120.0), ("suburban", 60.0), ("lane_changes", 40.0)):
        route = DRIVE_PROFILES[name](duration, np.random.default_rng(12), MODEL)
        r = drive(route)
        assert np.all(r["u"] >= -1e-3), name
        assert np.percentile(np.abs(r["u"] - r["speed_ref"]), 99) < 0.3, name
        assert np.max(np.abs(r["gamma"])) < MODEL.options.gamma_stop_rad + math.radians(1.0), name
    route = city_route(120.0, np.random.default_rng(12), (10.0, 20.0), MODEL)
    r = drive(route)
    assert np.percentile(np.abs(r["u"] - r["speed_ref"]), 99) < 0.3
    assert np.max(np.abs(r["gamma"])) < MODEL.options.gamma_stop_rad


def test_a_route_draft_keeps_what_fits_and_fills_the_rest():
    draft = RouteDraft(30.0, 5.0, MODEL)
    assert draft.take([Straight(5.0, duration_s=10.0)]) and draft.t_s == 10.0
    assert not draft.take([Straight(5.0, duration_s=19.5)])  # would end 0.5 s before the end
    assert draft.take([Straight(0.0, duration_s=10.0)]) and draft.speed_mps == 0.0
    assert not draft.take([SteerTurn(0.5)])  # refused at standstill: not kept
    assert (draft.t_s, draft.remaining_s) == (20.0, 10.0)
    route = draft.finish()
    assert_contiguous(route, 30.0)
    assert [s.kind for s in route.spans] == ["straight"] * 3
    assert route.spans[-1].speed_end_mps == 0.0
    with pytest.raises(ParameterError, match="duration_s"):
        RouteDraft(0.0, 5.0)
    with pytest.raises(ParameterError, match="Generator"):
        suburban_route(60.0, 7)
