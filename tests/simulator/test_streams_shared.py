"""Streams from a run's shared products: a subset of channels, and a drive's streams under
faults from its nominal streams, each bit for bit the streams generated from scratch.

The campaigns drive every case of a vehicle on the same route with the same noise, so a sensor
case differs from the nominal streams in its channels only and a member case in its member's
mechanics and channels; these tests pin that the shortcut changes no bit.
"""

import dataclasses
import functools

import numpy as np
import pytest

from articulation.errors import ParameterError
from articulation.simulator import manoeuvres as mv
from articulation.simulator import sensors as sn
from articulation.simulator.faults import parse_fault
from articulation.simulator.parameters import BusModel
from articulation.simulator.streams import (
    StreamOptions,
    faulted_streams,
    generate_channels,
    generate_streams,
    run_products,
    simulate_products,
    simulate_streams,
    streams_of,
)
from articulation.units import kmh_to_mps

MODEL = BusModel.for_load("empty")
SEED = 21
OPTIONS = StreamOptions(road_class="D", vehicle_seed=4, truth_decimation=5, band_window_s=2.0)


@functools.cache
def manoeuvre() -> mv.Manoeuvre:
    return mv.lane_change(MODEL, kmh_to_mps(50.0))


def drive_args():
    man = manoeuvre()
    return (MODEL, man.steer, man.speed, man.duration_s)


def from_scratch(faults):
    """The drive under ``faults`` as simulate_streams gives it (the reference)."""
    _, streams = simulate_streams(
        *drive_args(),
        np.random.default_rng(SEED),
        faults=faults,
        integrator="split",
        options=OPTIONS,
    )
    return streams


@functools.cache
def shared():
    """The nominal drive's products and streams, as a campaign would share them."""
    products = simulate_products(
        *drive_args(), np.random.default_rng(SEED), integrator="split", options=OPTIONS
    )
    return products, streams_of(products)


def assert_identical(got, want):
    """Every channel (values, validity, grid), every truth series and band, faults and meta."""
    assert list(got.channels) == list(want.channels)
    for cid, w in want.channels.items():
        g = got[cid]
        assert (g.rate_hz, g.k0) == (w.rate_hz, w.k0), cid
        np.testing.assert_array_equal(g.values, w.values, err_msg=cid)
        assert (g.valid is None) == (w.valid is None), cid
        if w.valid is not None:
            np.testing.assert_array_equal(g.valid, w.valid, err_msg=cid)
    assert list(got.truth.series) == list(want.truth.series)
    assert list(got.truth.band) == list(want.truth.band)
    np.testing.assert_array_equal(got.truth.t_s, want.truth.t_s)
    np.testing.assert_array_equal(got.truth.band_t_s, want.truth.band_t_s)
    for name, w in want.truth.series.items():
        np.testing.assert_array_equal(got.truth.series[name], w, err_msg=name)
    for name, w in want.truth.band.items():
        np.testing.assert_array_equal(got.truth.band[name], w, err_msg=name)
    assert got.faults == want.faults
    assert got.meta == want.meta
    assert got.t_end_s == want.t_end_s


def test_the_shared_nominal_streams_are_those_of_simulate_streams():
    _, nominal = shared()
    assert_identical(nominal, from_scratch(()))


def test_a_subset_of_channels_is_bit_for_bit_the_full_generation_s():
    # one axis of a two-axis package (its noise comes from the package's first channel), the
    # second IMU accelerometer axis, a gyro, the angle, an event channel, a temperature, under
    # a member fault and a sensor fault with random draws
    faults = [
        parse_fault("bearing_play=0.6mm@2s"),
        parse_fault("sensor_noise_burst:acc.bearing.rear.y=0.3m/s^2@4s,for=3s"),
    ]
    result = manoeuvre_result()
    full = generate_streams(result, np.random.default_rng(3), faults=faults, options=OPTIONS)
    products = run_products(result, np.random.default_rng(3), options=OPTIONS)
    ids = [
        "acc.bearing.rear.y",
        "imu.rear.acc_y",
        "imu.front.gyro_z",
        "angle.primary",
        "angle.alignment_on",
        "temp.acc_bumper_left_front",
        "pressure.right.chamber2",
    ]
    part = generate_channels(products, reversed(ids), faults=faults)
    assert list(part) == [cid for cid in full.channels if cid in ids]  # layout order
    for cid in ids:
        np.testing.assert_array_equal(part[cid].values, full[cid].values, err_msg=cid)
        assert (part[cid].valid is None) == (full[cid].valid is None)
    # the fault acted (the comparison can fail): its channel is not the nominal one
    nominal = generate_channels(products, ["acc.bearing.rear.y"])
    assert not np.array_equal(
        nominal["acc.bearing.rear.y"].values, part["acc.bearing.rear.y"].values
    )
    # generating again from the same products draws the same numbers
    again = generate_channels(products, ids, faults=faults)
    for cid in ids:
        np.testing.assert_array_equal(again[cid].values, part[cid].values, err_msg=cid)


def test_with_the_harder_sensor_models_subsets_and_faulted_drives_stay_bit_for_bit():
    # the IMUs' mounting vibration and a thermal day (a later cold start of the day) come from
    # the shared products too: a subset of channels and a faulted drive from the nominal one
    # are what the generation from scratch gives, and the models acted (the IMUs and the angle
    # sensor differ from the default options')
    options = dataclasses.replace(
        OPTIONS,
        mounting_vibration=True,
        thermal_day=sn.ThermalDayParams(),
        day_seed=9,
        day_offset_s=5 * 3600.0,
    )
    faults = [
        parse_fault("bearing_play=0.6mm@2s"),
        parse_fault("sensor_noise_burst:imu.front.gyro_z=0.01rad/s@3s,for=2s"),
    ]
    result = manoeuvre_result()
    full = generate_streams(result, np.random.default_rng(3), faults=faults, options=options)
    products = run_products(result, np.random.default_rng(3), options=options)
    ids = ["imu.front.gyro_z", "imu.rear.acc_y", "angle.primary", "pressure.left.chamber1"]
    part = generate_channels(products, ids, faults=faults)
    for cid in ids:
        np.testing.assert_array_equal(part[cid].values, full[cid].values, err_msg=cid)
    got = faulted_streams(streams_of(products), products, faults)
    assert_identical(got, full)
    plain = generate_channels(run_products(result, np.random.default_rng(3), options=OPTIONS), ids)
    for cid in ids:
        assert not np.array_equal(plain[cid].values, part[cid].values), cid


@functools.cache
def manoeuvre_result():
    products = simulate_products(*drive_args(), np.random.default_rng(0), integrator="split")
    return products.run.result


@pytest.mark.parametrize(
    "specs",
    [
        # a sensor fault with random draws; one on a package (all its channels, temperature
        # too); faults that make samples invalid, on a sampled and on an event channel
        (
            "sensor_noise_burst:acc.mount_left.eye.x=0.2m/s^2@3s,for=5s",
            "sensor_gain:acc_bumper_right_rear=10%@2s",
        ),
        ("sensor_dropout:angle.primary@5s,for=1s", "sensor_stuck:angle.alignment@2s"),
        # member faults: play (own kernel), a constant stiffness loss (a linear member alone),
        # bumper wear (it changes the member's load), and a sensor fault on the worn member
        ("bearing_play=0.8mm@1s",),
        ("metalastik_wear:metalastik_right=0.2@0s",),
        ("bumper_wear:bumper_left=8mm@0s", "sensor_offset:acc.bumper_left.rear.x=0.1m/s^2@1s"),
        # a valve fault: the vehicle is driven again
        ("valve_stuck_open:valve_left@4s",),
    ],
    ids=["sensor", "sensor-events", "bearing", "metalastik", "bumper+sensor", "valve"],
)
def test_a_faulted_drive_from_the_nominal_one_is_bit_for_bit_the_drive_from_scratch(specs):
    faults = [parse_fault(s) for s in specs]
    products, nominal = shared()
    got = faulted_streams(nominal, products, faults)
    want = from_scratch(faults)
    assert_identical(got, want)
    # the faults changed something (so the identity above is not the nominal's)
    assert any(
        not np.array_equal(got[cid].values, nominal[cid].values) or got[cid].valid is not None
        for cid in got.channels
    )
    kinds = {f.kind for f in faults}
    if not any(k.is_valve for k in kinds):
        # only what the faults touch is regenerated: every other channel is the nominal one
        members = {f.target for f in faults if f.kind.is_mechanical}
        targets = {f.target for f in faults if f.kind.is_sensor}
        layout = products.layout
        for ch in layout.channels:
            touched = ch.member in members or ch.id in targets or ch.sensor in targets
            assert (got[ch.id] is nominal[ch.id]) == (not touched), ch.id


def test_the_shared_products_are_not_changed_by_a_faulted_drive():
    products, nominal = shared()
    before = {cid: s.values.copy() for cid, s in nominal.channels.items()}
    faulted_streams(nominal, products, [parse_fault("sensor_gain:angle.primary=0.5@1s")])
    faulted_streams(nominal, products, [parse_fault("bearing_play=0.8mm@1s")])
    for cid, v in before.items():
        np.testing.assert_array_equal(nominal[cid].values, v, err_msg=cid)
    assert not products.severity


def test_a_faulted_drive_needs_nominal_streams_and_a_drive_for_valve_faults():
    products, nominal = shared()
    play = parse_fault("bearing_play=0.8mm@1s")
    faulty = faulted_streams(nominal, products, [play])
    with pytest.raises(ParameterError, match="without faults"):
        faulted_streams(faulty, products, [play])
    bare = run_products(products.run.result, np.random.default_rng(SEED), options=OPTIONS)
    with pytest.raises(ParameterError, match="valve fault"):
        faulted_streams(nominal, bare, [parse_fault("valve_stuck_open:valve_left@4s")])
    valve = simulate_products(
        *drive_args(),
        np.random.default_rng(SEED),
        integrator="split",
        faults=[parse_fault("valve_stuck_open:valve_left@4s")],
    )
    with pytest.raises(ParameterError, match="without faults"):
        faulted_streams(nominal, valve, [play])
    with pytest.raises(ParameterError, match="unknown channel"):
        generate_channels(products, ["acc.nowhere.x"])
