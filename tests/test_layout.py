"""Tests of the channel and component catalogue (articulation.layout)."""

import math
import re

import pytest

from articulation import layout as lay
from articulation.errors import ParameterError
from articulation.layout import JointGeometry, default_layout
from articulation.plant import DAMPER_MOUNTS, EMPTY, LOADED

# The paper's section 4 members, and what kind of accelerometer each one gets.
DUAL_AXIS = {"bearing", "metalastik_left", "metalastik_right"}
UNI_AXIAL = {"bumper_left", "bumper_right", "mount_left", "mount_right"}
ID_RE = re.compile(r"^[a-z][a-z0-9_]*(\.[a-z0-9_]+)*$")


@pytest.fixture(scope="module")
def layout():
    return default_layout()


def test_ids_are_unique_across_components_and_channels(layout):
    ids = [c.id for c in layout.components] + [ch.id for ch in layout.channels]
    assert len(ids) == len(set(ids))
    assert all(ID_RE.match(i) for i in ids), [i for i in ids if not ID_RE.match(i)]
    assert all("." not in c.id for c in layout.components)


def test_every_reference_of_a_channel_exists(layout):
    comps = {c.id: c for c in layout.components}
    for ch in layout.channels:
        if ch.member is not None:
            assert ch.member in comps, ch.id
            assert comps[ch.member].kind != "sensor", ch.id
        if ch.sensor is not None:
            assert comps[ch.sensor].kind == "sensor", ch.id
        if ch.side is not None:
            assert ch.side in comps[ch.member].sides
        assert ch.noise_model in lay.NOISE_MODELS, ch.id
        assert ch.is_event == (ch.rate_hz is None)


def test_pairs_cover_each_member_axis_with_two_sides(layout):
    pairs = layout.pairs()
    got = {(p.member, p.axis) for p in pairs}
    expected = {(m, a) for m in DUAL_AXIS for a in "xy"} | {(m, "x") for m in UNI_AXIAL}
    assert got == expected
    for p in pairs:
        comp = layout.component(p.member)
        assert (p.side_a, p.side_b) == comp.sides and p.side_a != p.side_b
        assert p.channel_a.side == p.side_a and p.channel_b.side == p.side_b
        assert p.channel_a.axis == p.channel_b.axis == p.axis
        assert p.channel_a.kind == p.channel_b.kind == "acceleration"
        assert p.channel_a.sensor != p.channel_b.sensor  # two physical packages
        assert p.channel_a.rate_hz == p.channel_b.rate_hz  # same clock rate for differencing


def test_dual_axis_at_bearing_and_metalastiks_uniaxial_elsewhere(layout):
    for m in DUAL_AXIS:
        assert layout.component(m).axes == ("x", "y")
    for m in UNI_AXIAL:
        assert len(layout.component(m).axes) == 1
    for m in DUAL_AXIS | UNI_AXIAL:
        accel = [c for c in layout.channels_for(m) if c.kind == "acceleration"]
        assert len(accel) == 2 * len(layout.component(m).axes)


def test_required_channels_exist_with_wire_units(layout):
    expected = {
        "acc.bearing.front.x": ("m/s^2", 1000.0),
        "acc.metalastik_left.rear.y": ("m/s^2", 1000.0),
        "acc.bumper_right.rear.x": ("m/s^2", 4000.0),
        "imu.front.gyro_z": ("rad/s", 200.0),
        "imu.rear.acc_x": ("m/s^2", 200.0),
        "angle.primary": ("rad", 100.0),
        "angle.alignment": ("s", None),
        "pressure.left.chamber1": ("Pa", 1000.0),
        "pressure.right.chamber2": ("Pa", 1000.0),
        "steer.wheel_angle": ("rad", 100.0),
        "vehicle.speed": ("m/s", 50.0),
        "valve.left.setpoint": ("Pa", 100.0),
        "valve.right.setpoint": ("Pa", 100.0),
    }
    for cid, (unit, rate) in expected.items():
        ch = layout.channel(cid)
        assert (ch.unit, ch.rate_hz) == (unit, rate), cid
    assert layout.channel("angle.alignment").is_event
    # one 1 Hz temperature channel per MEMS package, and no other temperature channel
    mems = {c.id for c in layout.components if c.sensor_kind in ("accelerometer", "imu")}
    temps = {ch.sensor for ch in layout.channels if ch.kind == "temperature"}
    assert temps == mems and len(mems) == 16
    assert all(
        ch.rate_hz == 1.0 and ch.unit == "degC"
        for ch in layout.channels
        if ch.kind == "temperature"
    )


def test_gyro_pair_is_the_redundant_articulation_rate_path(layout):
    front, rear = layout.articulation_rate_pair()
    assert (front.body, rear.body) == ("front", "rear")
    assert front.kind == rear.kind == "angular_rate" and front.axis == rear.axis == "z"


def test_body_points_follow_vehicle_model_standard_points():
    g = JointGeometry.for_load_case("loaded")
    layout = default_layout(g)
    # bearing pair: the pivot on both bodies (vehicle-model spec 14.2)
    assert layout.channel("acc.bearing.front.x").point_m == (-g.c1_m, 0.0)
    assert layout.channel("acc.bearing.rear.x").point_m == (g.c2_m, 0.0)
    # mounts: the rear damper mount points (c2 - S2D, +-S2/2)
    left = layout.component("mount_left").point_m
    assert left == pytest.approx(
        (g.c2_m - g.mounts.rear_mount_offset_m, g.mounts.rear_mount_spacing_m / 2)
    )
    assert layout.component("mount_right").point_m == pytest.approx((left[0], -left[1]))
    # metalastiks at +-0.45 m lateral on the rear side, bumpers at +-0.6 m
    assert layout.component("metalastik_left").point_m == pytest.approx((g.c2_m, 0.45))
    assert layout.component("bumper_right").point_m == pytest.approx((g.c2_m, -0.60))
    # the front side of a bumper is the same physical spot at gamma = 0: equal offset from the pivot
    fx, fy = layout.channel("acc.bumper_left.front.x").point_m
    rx, ry = layout.channel("acc.bumper_left.rear.x").point_m
    assert (fx + g.c1_m, fy) == pytest.approx((rx - g.c2_m, ry))
    # ids never depend on geometry
    assert layout.channel_ids == default_layout().channel_ids


def test_nominal_frequencies_are_the_documented_defaults(layout):
    assert layout.component("bearing").frequency_hz("x") == 15.0
    assert layout.component("bearing").frequency_hz("y") == 15.0
    assert lay.nominal_frequency_hz("metalastik_left", "y") == 12.0
    assert lay.nominal_frequency_hz("metalastik_right", "x") == 18.0
    assert lay.nominal_frequency_hz("mount_left", "x") == 20.0
    assert lay.nominal_frequency_hz("bumper_right", "x") == 25.0
    with pytest.raises(ParameterError, match="axis 'y'"):
        layout.component("mount_left").frequency_hz("y")


def test_unknown_ids_raise_parameter_error_naming_them(layout):
    with pytest.raises(ParameterError, match=r"acc\.bearing\.front\.q"):
        layout.channel("acc.bearing.front.q")
    with pytest.raises(ParameterError, match="did you mean 'metalastik_left'"):
        layout.component("metalastik_lef")
    with pytest.raises(ParameterError, match="nonsense"):
        layout.channels_for("nonsense")


def test_channels_for_a_component_are_exactly_its_channels(layout):
    valve = {ch.id for ch in layout.channels_for("valve_left")}
    assert valve == {"pressure.left.chamber1", "pressure.left.chamber2", "valve.left.setpoint"}
    imu = {ch.id for ch in layout.channels_for("imu_front")}
    assert imu == {"imu.front.gyro_z", "imu.front.acc_x", "imu.front.acc_y", "temp.imu_front"}


def test_the_layout_streams_20_to_30_million_samples_per_10_minutes():
    # ~20-30 M samples per 10 minutes (performance target of the sensor layer)
    rate = sum(ch.rate_hz for ch in default_layout().channels if ch.rate_hz)
    assert 20e6 <= rate * 600.0 <= 30e6


def test_broken_catalogues_are_rejected():
    base = default_layout()
    ch = base.channel("acc.bearing.front.x")
    from dataclasses import replace

    with pytest.raises(ParameterError, match="duplicate channel id"):
        lay.Layout(base.components, base.channels + (ch,), base.geometry)
    with pytest.raises(ParameterError, match="unknown member"):
        lay.Layout(base.components, (replace(ch, member="ghost"),), base.geometry)
    with pytest.raises(ParameterError, match="needs one acceleration channel per side"):
        lay.Layout(base.components, tuple(c for c in base.channels if c is not ch), base.geometry)
    # a member's acceleration channel without a side: named, not a TypeError while sorting
    sideless = tuple(replace(c, side=None) if c is ch else c for c in base.channels)
    with pytest.raises(ParameterError, match=r"found sides \[None, 'rear'\]"):
        lay.Layout(base.components, sideless, base.geometry)
    with pytest.raises(ParameterError, match="c1_m"):
        JointGeometry(c1_m=-1.0)
    assert math.isclose(JointGeometry().mounts.rear_mount_spacing_m, 1.857)


def test_channel_id_constants_and_builders_name_layout_channels(layout):
    fixed = (
        lay.ANGLE_PRIMARY_ID,
        lay.ANGLE_ALIGNMENT_ID,
        lay.ANGLE_ALIGNMENT_ON_ID,
        lay.STEERING_ANGLE_ID,
        lay.VEHICLE_SPEED_ID,
    )
    built = [lay.imu_channel_id(u, q) for u in lay.IMU_UNITS for q in ("gyro_z", "acc_x", "acc_y")]
    built += [lay.pressure_channel_id(s, k) for s in lay.DAMPER_SIDES for k in (1, 2)]
    built += [lay.setpoint_channel_id(s) for s in lay.DAMPER_SIDES]
    built += [
        lay.accelerometer_channel_id("bearing", "front", "x"),
        lay.temperature_channel_id("imu_front"),
    ]
    for cid in (*fixed, *built):
        assert layout.has_channel(cid), cid
    assert layout.channel(lay.pressure_channel_id("left", 1)).rate_hz == lay.PRESSURE_RATE_HZ
    assert layout.channel(lay.setpoint_channel_id("right")).rate_hz == lay.SETPOINT_RATE_HZ
    assert layout.channel(lay.ANGLE_PRIMARY_ID).rate_hz == lay.ANGLE_RATE_HZ
    with pytest.raises(ParameterError, match="damper side"):
        lay.pressure_channel_id("middle", 1)
    with pytest.raises(ParameterError, match="chamber"):
        lay.pressure_channel_id("left", 3)
    with pytest.raises(ParameterError, match="unit"):
        lay.imu_channel_id("middle", "gyro_z")


def test_geometry_defaults_are_table_1():
    assert (JointGeometry().c1_m, JointGeometry().c2_m) == (EMPTY.c1, EMPTY.c2)
    loaded = JointGeometry.for_load_case("loaded")
    assert (loaded.c1_m, loaded.c2_m, loaded.mounts) == (LOADED.c1, LOADED.c2, DAMPER_MOUNTS)
