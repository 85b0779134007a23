"""Tests of fault specifications, their text form and the sensor faults' signatures."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from articulation.errors import DimensionError, ParameterError
from articulation.layout import default_layout
from articulation.simulator import faults as F
from articulation.simulator import sensors as S
from articulation.simulator.faults import Fault, FaultKind, apply_sensor_faults, parse_fault

LAYOUT = default_layout()
SENSOR_KINDS = [k for k in FaultKind if k.is_sensor]
FS = 1000.0
T = np.arange(4000) / FS


def readings(seed=0):
    return np.random.default_rng(seed).standard_normal(T.size) + np.sin(2 * np.pi * T)


def target_for(kind):
    if kind is FaultKind.SENSOR_SELFTEST_FAIL:
        return "acc.bearing.front.x"
    return "angle.primary"


# ------------------------------------------------------------------------------------------
# severity over time
# ------------------------------------------------------------------------------------------


def test_severity_is_zero_before_onset_and_grows_linearly_to_the_cap():
    f = Fault(
        "bearing_play", onset_s=10.0, severity=0.1e-3, wear_rate_per_s=1e-5, max_severity=0.5e-3
    )
    t = np.array([0.0, 9.999, 10.0, 20.0, 50.0, 1000.0])
    np.testing.assert_allclose(f.severity_at(t), [0, 0, 0.1e-3, 0.2e-3, 0.5e-3, 0.5e-3])
    assert f.target == "bearing"  # the only bearing is the default target
    g = Fault(
        "sensor_offset",
        "angle.primary",
        onset_s=1.0,
        severity=-0.02,
        duration_s=2.0,
        wear_rate_per_s=0.01,
    )
    np.testing.assert_allclose(
        g.severity_at([0.5, 1.0, 2.0, 2.999, 3.0]), [0, -0.02, -0.03, -0.03999, 0.0]
    )
    # without a given cap, fraction kinds stop at 1
    w = Fault("metalastik_wear", "metalastik_right", severity=0.9, wear_rate_per_s=0.1)
    assert w.severity_at(100.0) == 1.0


def test_integrated_severity_is_the_integral_of_severity():
    f = Fault(
        "sensor_drift",
        "imu.rear.gyro_z",
        onset_s=2.0,
        severity=0.01,
        wear_rate_per_s=0.002,
        max_severity=0.02,
    )
    t = np.linspace(0.0, 20.0, 200_001)
    numeric = np.concatenate(
        ([0.0], np.cumsum(0.5 * (f.severity_at(t)[1:] + f.severity_at(t)[:-1]) * np.diff(t)))
    )
    # the trapezoid rule is off by half a step across the onset jump: s0 dt / 2 = 5e-7
    np.testing.assert_allclose(f.integrated_severity(t), numeric, rtol=0, atol=6e-7)


def test_metalastik_play_opens_past_the_crack_onset_and_stiffness_falls_as_one_minus_loss():
    assert F.metalastik_play_m(0.0) == 0.0
    assert F.metalastik_play_m(F.METALASTIK_CRACK_ONSET_LOSS) == 0.0
    assert F.metalastik_play_m(1.0) == pytest.approx(F.METALASTIK_PLAY_AT_FULL_LOSS_M)
    x = np.linspace(0, 1, 101)
    assert np.all(np.diff(F.metalastik_play_m(x)) >= 0)
    np.testing.assert_allclose(F.metalastik_stiffness_factor(x), 1 - x)


# ------------------------------------------------------------------------------------------
# zero severity is the identity
# ------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(SENSOR_KINDS),
    onset_s=st.floats(0.0, 5.0),
    duration_s=st.one_of(st.none(), st.floats(0.01, 5.0)),
    via_sensor=st.booleans(),
    seed=st.integers(0, 2**31),
)
def test_zero_severity_sensor_fault_is_bit_identical_to_no_fault(
    kind, onset_s, duration_s, via_sensor, seed
):
    channel = LAYOUT.channel(target_for(kind))
    target = (
        channel.sensor if via_sensor and kind is not FaultKind.SENSOR_SELFTEST_FAIL else channel.id
    )
    fault = Fault(kind, target, onset_s=onset_s, severity=0.0, duration_s=duration_s)
    y = readings(seed % 7)
    st_sched = S.SelfTest(((1.0, 2.0),), 0.3)
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
    clean = apply_sensor_faults(y, T, channel, [], rng_a, self_test=st_sched)
    faulty = apply_sensor_faults(y, T, channel, [fault], rng_b, self_test=st_sched)
    assert faulty.values.tobytes() == clean.values.tobytes() == y.tobytes()
    assert faulty.valid.all()
    assert rng_a.standard_normal() == rng_b.standard_normal()  # nothing drawn
    assert not np.any(fault.severity_at(T))


@given(
    kind=st.sampled_from([k for k in FaultKind if not k.is_sensor]), onset_s=st.floats(0.0, 100.0)
)
def test_zero_severity_member_and_valve_faults_have_zero_severity(kind, onset_s):
    target = {
        "bearing": "bearing",
        "metalastik": "metalastik_left",
        "mount": "mount_right",
        "bumper": "bumper_left",
        "valve": "valve_left",
    }[kind.rule.target_kind]
    f = Fault(kind, target, onset_s=onset_s, severity=0.0)
    assert not np.any(f.severity_at(np.linspace(0.0, 200.0, 101)))


# ------------------------------------------------------------------------------------------
# sensor fault signatures
# ------------------------------------------------------------------------------------------


def apply(fault, y=None, channel="angle.primary", **kw):
    y = readings() if y is None else y
    return apply_sensor_faults(
        y, T, LAYOUT.channel(channel), [fault], np.random.default_rng(5), **kw
    )


def test_stuck_holds_the_last_value_exactly():
    y = readings()
    out = apply(Fault("sensor_stuck", "angle.primary", onset_s=1.5, duration_s=1.0), y)
    i0, i1 = 1500, 2500
    assert np.all(out.values[i0:i1] == y[i0 - 1])
    np.testing.assert_array_equal(out.values[:i0], y[:i0])
    np.testing.assert_array_equal(out.values[i1:], y[i1:])
    assert out.valid.all()
    # stuck from the first sample holds the first sample
    out = apply(Fault("sensor_stuck", "angle_primary", onset_s=0.0), y)
    assert np.all(out.values == y[0])


def test_offset_steps_in_at_onset_and_gain_scales_the_reading_from_onset():
    y = readings()
    out = apply(Fault("sensor_offset", "angle.primary", onset_s=2.0, severity=0.035), y)
    d = out.values - y
    np.testing.assert_array_equal(d[:2000], 0.0)
    np.testing.assert_allclose(d[2000:], 0.035, atol=1e-15)
    out = apply(Fault("sensor_gain", "angle.primary", onset_s=1.0, severity=-0.1), y)
    np.testing.assert_array_equal(out.values[:1000], y[:1000])
    np.testing.assert_allclose(out.values[1000:], 0.9 * y[1000:], rtol=1e-15)


def test_drift_grows_from_onset_at_its_rate():
    rate = math.radians(0.1)  # 0.1 deg/s
    y = readings()
    out = apply(Fault("sensor_drift", "angle.primary", onset_s=1.0, severity=rate), y)
    d = out.values - y
    np.testing.assert_array_equal(d[:1000], 0.0)
    slope = np.polyfit(T[1000:], d[1000:], 1)[0]
    assert slope == pytest.approx(rate, rel=1e-9)
    np.testing.assert_allclose(d[1000:], rate * (T[1000:] - 1.0), atol=1e-15)


def test_dropout_clears_valid_in_its_interval_and_keeps_the_values():
    y = readings()
    out = apply(
        Fault("sensor_dropout", "imu_front", onset_s=0.5, duration_s=0.25),
        y,
        channel="imu.front.gyro_z",
    )
    want = (T >= 0.5) & (T < 0.75)
    np.testing.assert_array_equal(out.valid, ~want)
    np.testing.assert_array_equal(out.values, y)  # samples are dropped, not corrupted
    # another channel of another sensor is untouched
    other = apply(Fault("sensor_dropout", "imu_front", onset_s=0.5), y, channel="imu.rear.gyro_z")
    assert other.valid.all() and other.values is not None


def test_noise_burst_adds_the_stated_sigma_only_inside_its_interval():
    y = np.zeros(T.size)
    out = apply(
        Fault("sensor_noise_burst", "angle.primary", onset_s=1.0, duration_s=2.0, severity=0.05), y
    )
    burst = out.values[1000:3000]
    np.testing.assert_array_equal(out.values[:1000], 0.0)
    np.testing.assert_array_equal(out.values[3000:], 0.0)
    # 2000 samples: std within 8 %, mean within 4 standard errors
    assert np.std(burst) == pytest.approx(0.05, rel=0.08)
    assert abs(np.mean(burst)) < 4 * 0.05 / math.sqrt(burst.size)


def test_self_test_shift_absent_on_a_failed_sensor():
    params = S.default_sensor_params("accel_bearing")
    inst = S.AccelerometerInstance.ideal(2)
    sched = S.SelfTest(((1.0, 2.0),), params.self_test_shift_mps2)
    truth = np.zeros((T.size, 2))
    healthy = S.measure_accelerometer(
        truth, T, params, inst, np.random.default_rng(1), self_test=sched
    )[:, 0]
    no_test = S.measure_accelerometer(truth, T, params, inst, np.random.default_rng(1))[:, 0]
    ch = LAYOUT.channel("acc.bearing.front.x")
    failed = apply_sensor_faults(
        healthy,
        T,
        ch,
        [Fault("sensor_selftest_fail", ch.sensor)],
        np.random.default_rng(0),
        self_test=sched,
    ).values
    on = S.self_test_mask(T, sched.windows_s)
    # healthy: the shift is there; failed: the reading is what it would be without a self-test
    assert np.mean(healthy[on][50:] - no_test[on][50:]) == pytest.approx(sched.shift, rel=1e-3)
    np.testing.assert_allclose(failed[on][50:], no_test[on][50:], atol=1e-12)
    np.testing.assert_array_equal(failed[~on], healthy[~on])


def test_event_channel_faults_remove_events():
    ev = np.array([3.0, 10.0, 20.0, 31.0])
    ch = LAYOUT.channel("angle.alignment")
    out = apply_sensor_faults(
        ev,
        ev,
        ch,
        [Fault("sensor_stuck", "alignment_detector", onset_s=9.0, duration_s=12.0)],
        np.random.default_rng(0),
    )
    np.testing.assert_array_equal(out.valid, [True, False, False, True])
    np.testing.assert_array_equal(out.values, ev)
    with pytest.raises(ParameterError, match="event channel"):
        Fault("sensor_offset", "angle.alignment", severity=1.0)


def test_faults_for_other_targets_and_member_faults_are_ignored():
    y = readings()
    faults = [
        Fault("bearing_play", severity=1e-3),
        Fault("sensor_offset", "imu.rear.gyro_z", severity=1.0),
    ]
    out = apply_sensor_faults(
        y, T, LAYOUT.channel("angle.primary"), faults, np.random.default_rng(0)
    )
    assert out.values is y or np.array_equal(out.values, y)
    assert F.faults_for(faults, "bearing") == (faults[0],)
    with pytest.raises(DimensionError):
        apply_sensor_faults(
            y[:10], T, LAYOUT.channel("angle.primary"), faults, np.random.default_rng(0)
        )


# ------------------------------------------------------------------------------------------
# validation
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "bearing_plya", "severity": 1e-3}, "unknown fault kind 'bearing_plya'"),
        ({"kind": "metalastik_wear", "severity": 0.1}, "needs a target"),
        (
            {"kind": "metalastik_wear", "target": "bearing", "severity": 0.1},
            "cannot target 'bearing'",
        ),
        ({"kind": "metalastik_wear", "target": "metalastik_left", "severity": 1.5}, "outside"),
        ({"kind": "bearing_play", "severity": 0.8}, r"outside \[0.0, 0.01\]"),
        ({"kind": "bearing_play"}, "needs a severity"),
        ({"kind": "sensor_offset", "target": "angle.primry", "severity": 0.1}, "did you mean"),
        ({"kind": "sensor_offset", "target": "bearing", "severity": 0.1}, "not member 'bearing'"),
        ({"kind": "sensor_offset", "target": "imu_front", "severity": 0.1}, "ambiguous"),
        ({"kind": "sensor_selftest_fail", "target": "angle.primary"}, "self-test"),
        ({"kind": "valve_stuck_open", "target": "valve_left", "onset_s": -1.0}, "onset_s"),
        ({"kind": "valve_stuck_open", "target": "valve_left", "duration_s": 0.0}, "duration_s"),
        (
            {
                "kind": "valve_sluggish",
                "target": "valve_left",
                "severity": 0.1,
                "wear_rate_per_s": -1.0,
            },
            "wear_rate_per_s",
        ),
        (
            {
                "kind": "sensor_offset",
                "target": "angle.primary",
                "severity": 0.2,
                "max_severity": 0.1,
            },
            "max_severity",
        ),
    ],
)
def test_bad_faults_are_rejected_with_a_clear_message(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Fault(**kwargs)


# ------------------------------------------------------------------------------------------
# text form
# ------------------------------------------------------------------------------------------


def test_the_documented_examples_parse_to_their_si_faults():
    f = parse_fault("bearing_play=0.8mm@30s")
    assert (f.kind, f.target, f.severity, f.onset_s) == ("bearing_play", "bearing", 0.8e-3, 30.0)
    assert parse_fault("bearing_play:0.8mm@30s") == f
    f = parse_fault("valve_stuck_open:valve_left@20s")
    assert (f.target, f.severity, f.onset_s) == ("valve_left", 1.0, 20.0)
    f = parse_fault("sensor_drift:angle.primary=0.1deg/s@60s")
    assert f.severity == pytest.approx(math.radians(0.1)) and f.onset_s == 60.0
    f = parse_fault("metalastik_wear:metalastik_left=10%@0s, rate=0.05%/min, max=60%")
    assert f.severity == pytest.approx(0.1)
    assert f.wear_rate_per_s == pytest.approx(0.0005 / 60)
    assert f.max_severity == pytest.approx(0.6)
    f = parse_fault("sensor_noise_burst:angle.primary=3deg@1min,for=500ms")
    assert (f.onset_s, f.duration_s) == (60.0, 0.5)
    f = parse_fault("sensor_offset:acc.bearing.front.x=20mg@5s")
    assert f.severity == pytest.approx(20e-3 * 9.80665)
    f = parse_fault("valve_setpoint_drift:valve_right=-5bar@0s")
    assert f.severity == -5e5
    f = parse_fault("sensor_drift:imu.front.gyro_z=0.01deg/s^2@1h")
    assert f.severity == pytest.approx(math.radians(0.01)) and f.onset_s == 3600.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("bearing_plai=0.8mm@30s", "unknown kind 'bearing_plai'"),
        ("bearing_play=0.8@30s", r"severity '0.8' needs a length"),
        ("bearing_play=0.8bar@30s", "wrong unit; expected a length"),
        ("bearing_play=0.8mm@30", r"onset '30' needs a time"),
        ("bearing_play=0.8furlong@30s", "unknown unit 'furlong'"),
        ("bearing_play=abc@30s", "'abc' is not a number"),
        ("bearing_play=0.8mm@30s,speed=3s", "cannot read option 'speed=3s'"),
        ("bearing_play=0.8mm@30s,for=1s,for=2s", "given twice"),
        ("sensor_drift:angle.primary=0.1deg@60s", "wrong unit"),
        ("sensor_drift:angle.primry=0.1deg/s@60s", "angle.primry"),
        ("metalastik_wear=10%@0s", "needs a target"),
        ("valve_stuck_open:valve_left=150%@1s", "outside"),
        ("", "non-empty"),
        ("=3", "cannot read"),
    ],
)
def test_parser_rejects_bad_strings_naming_the_bad_part(text, match):
    with pytest.raises(ParameterError, match=match):
        parse_fault(text)


_TARGETS = {
    "bearing": ["bearing"],
    "metalastik": ["metalastik_left", "metalastik_right"],
    "mount": ["mount_left", "mount_right"],
    "bumper": ["bumper_left", "bumper_right"],
    "valve": ["valve_left", "valve_right"],
}
_SENSOR_TARGETS = [
    "angle.primary",
    "imu.rear.gyro_z",
    "pressure.left.chamber2",
    "acc.metalastik_left.joint.y",
    "vehicle.speed",
    "temp.imu_rear",
]
# a sensor component takes only faults without a unit (its channels have several units)
_PACKAGE_TARGETS = ["acc_mount_left_eye", "imu_front", "angle_primary"]


@st.composite
def faults(draw):
    kind = draw(st.sampled_from(list(FaultKind)))
    rule = kind.rule
    if kind is FaultKind.SENSOR_SELFTEST_FAIL:
        pool = ["acc.bearing.rear.y", "acc_bumper_left_front"]
    elif rule.target_kind == "sensor":
        pool = _SENSOR_TARGETS + (_PACKAGE_TARGETS if rule.severity in ("flag", "gain") else [])
    else:
        pool = _TARGETS[rule.target_kind]
    target = draw(st.sampled_from(pool))
    lo = max(rule.low, -1e3)
    hi = min(rule.high, 1e3)
    severity = draw(st.floats(lo, hi, allow_nan=False, allow_infinity=False))
    rate = draw(st.one_of(st.just(0.0), st.floats(0.0, 10.0)))
    max_sev = draw(
        st.one_of(
            st.none(),
            st.floats(abs(severity), max(abs(rule.low), rule.high, abs(severity))).filter(
                math.isfinite
            ),
        )
    )
    return Fault(
        kind,
        target,
        onset_s=draw(st.floats(0.0, 1e5)),
        severity=severity,
        wear_rate_per_s=rate,
        duration_s=draw(st.one_of(st.none(), st.floats(1e-3, 1e4))),
        max_severity=max_sev,
    )


@settings(max_examples=150, deadline=None)
@given(fault=faults())
def test_parser_round_trips_the_canonical_form(fault):
    text = F.format_fault(fault)
    assert parse_fault(text) == fault
    assert str(fault) == text
