"""Default parameters per noise-model key, and the drawn sensor constants of a vehicle.

Randomness: the *constants* of a sensor (bias, gain error, misalignment, clock skew, ...) are
drawn once per sensor instance by :func:`draw_sensor_instance` from a generator of their own
(:func:`instance_rng` derives it from a vehicle seed and the sensor's id, so a vehicle keeps
its sensors across runs); the per-run *noise* comes from the ``rng`` passed to ``measure_*``.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from articulation.errors import ParameterError
from articulation.simulator.sensors.accelerometer import (
    AccelerometerInstance,
    AccelerometerParams,
    draw_accelerometer_instance,
    draw_accelerometer_pair,
)
from articulation.simulator.sensors.angle import (
    AlignmentDetectorInstance,
    AlignmentDetectorParams,
    AngleSensorInstance,
    AngleSensorParams,
)
from articulation.simulator.sensors.gyro import GyroInstance, GyroParams
from articulation.simulator.sensors.mounting_vibration import (
    MountingInstance,
    MountingVibrationParams,
    draw_mounting_instance,
)
from articulation.simulator.sensors.package_temperature import (
    PackageTemperatureInstance,
    PackageTemperatureParams,
)
from articulation.simulator.sensors.pressure import (
    PressureTransmitterInstance,
    PressureTransmitterParams,
)
from articulation.simulator.sensors.thermal_day import SENSOR_KIND_LOCATION
from articulation.simulator.sensors.validation import _check
from articulation.simulator.sensors.vehicle_signals import (
    SpeedSensorInstance,
    SpeedSensorParams,
    SteeringAngleInstance,
    SteeringAngleParams,
    ValveSetpointParams,
)
from articulation.units import RAD_PER_DEG, g_to_mps2

# =============================================================================================
# Defaults per noise model key, instance drawing
# =============================================================================================


def _accel_mount() -> AccelerometerParams:
    # ADXL357-class, impact-tolerant range (research note 1.8 accel_uniaxial_damper_mount).
    return AccelerometerParams(
        range_mps2=g_to_mps2(20.0),
        noise_density_mps2_rthz=g_to_mps2(80e-6),  # DS Rev0 80 ug/rtHz [V]
        bandwidth_hz=250.0,  # internal LPF = ODR/4 [V]
        adc_bits=20,
        offset_sigma_mps2=g_to_mps2(20e-3),  # [E]
        offset_tempco_sigma_mps2_per_k=g_to_mps2(0.25e-3),  # sigma; DS max 0.75 mg/degC [V]
        sensitivity_error_sigma=0.03,  # raw DS up to +-8 % [V]
        sensitivity_tempco_sigma_per_k=1e-4,  # 0.01 %/degC
        time_skew_sigma_s=50e-6 / math.sqrt(2.0),  # pair relative skew 50 us [E]
        self_test_shift_mps2=g_to_mps2(0.25),  # [E]
    )


def _accel_bumper() -> AccelerometerParams:
    # Same part at 40 g and 4 kHz ODR, filter at ODR/4 (research note 1.8,
    # accel_uniaxial_bumper_block).
    return replace(_accel_mount(), range_mps2=g_to_mps2(40.0), bandwidth_hz=1000.0)


def _accel_metalastik() -> AccelerometerParams:
    # ADXL355-class, low-g, lowest noise (research note 1.8 accel_dualaxis_metalastik).
    return AccelerometerParams(
        range_mps2=g_to_mps2(4.0),
        noise_density_mps2_rthz=g_to_mps2(25e-6),
        bandwidth_hz=250.0,
        adc_bits=20,
        offset_sigma_mps2=g_to_mps2(10e-3),
        offset_tempco_sigma_mps2_per_k=g_to_mps2(0.05e-3),  # DS max 0.15 mg/degC [R]
        sensitivity_error_sigma=0.01,
        sensitivity_tempco_sigma_per_k=1e-4,
        cross_axis_sigma=0.01,
        misalignment_sigma_rad=0.5 * RAD_PER_DEG,
        time_skew_sigma_s=50e-6 / math.sqrt(2.0),
        self_test_shift_mps2=g_to_mps2(0.25),
    )


def _accel_bearing() -> AccelerometerParams:
    # Two ADXL355 at +-2 g, pair calibrated (research note 1.8 accel_pair_main_bearing).
    return replace(_accel_metalastik(), range_mps2=g_to_mps2(2.0), pair_gain_mismatch_sigma=0.005)


def _imu_accel() -> AccelerometerParams:
    # BMA2x2 inside SMI130-class IMU (research note 1.2 / 1.8 imu_per_unit).
    return AccelerometerParams(
        range_mps2=g_to_mps2(4.0),
        noise_density_mps2_rthz=g_to_mps2(150e-6),  # [V]
        bandwidth_hz=None,
        adc_bits=12,  # [V]
        offset_sigma_mps2=g_to_mps2(20e-3),  # [E]; lifetime +-50 mg class [V]
        offset_tempco_sigma_mps2_per_k=g_to_mps2(1e-3),  # TCO +-1 mg/K [V]
        sensitivity_error_sigma=0.01,  # [E]
        cross_axis_sigma=0.01,  # [E]
        misalignment_sigma_rad=0.5 * RAD_PER_DEG,  # [E]
        time_skew_sigma_s=1e-3,  # time-sync 1 ms [E]
    )


_DEFAULTS: dict[str, Callable[[], object]] = {
    "accel_bearing": _accel_bearing,
    "accel_metalastik": _accel_metalastik,
    "accel_mount": _accel_mount,
    "accel_bumper": _accel_bumper,
    "imu_gyro": GyroParams,
    "imu_accel": _imu_accel,
    "angle_primary": AngleSensorParams,
    "alignment_detector": AlignmentDetectorParams,
    "damper_pressure": PressureTransmitterParams,
    "steering_wheel_angle": SteeringAngleParams,
    "vehicle_speed": SpeedSensorParams,
    "package_temperature": PackageTemperatureParams,
    "valve_setpoint": ValveSetpointParams,
    # no channel of its own: how the IMUs take up the body's road vibration
    "imu_mounting": MountingVibrationParams,
}


def default_sensor_params(noise_model: str):
    """Default parameters for a channel's ``noise_model`` key (``layout.NOISE_MODELS``), or
    for ``"imu_mounting"`` (the IMUs' coupling to the road vibration of their mounting point,
    :mod:`.mounting_vibration`).

    Raises
    ------
    ParameterError
        For an unknown key.
    """
    try:
        return _DEFAULTS[noise_model]()
    except KeyError:
        raise ParameterError(
            f"unknown noise model {noise_model!r}; known: {', '.join(sorted(_DEFAULTS))}"
        ) from None


def instance_rng(vehicle_seed: int, sensor_id: str) -> np.random.Generator:
    """The generator for one sensor's constants, derived from the vehicle seed and the sensor id.

    Uses ``SeedSequence(vehicle_seed, spawn_key=(crc32(sensor_id),))``: stable across Python
    runs (no ``hash()``), independent of the order in which sensors are drawn, and separate from
    the noise generator of a run, so a vehicle keeps its sensors' biases and gains from run to run.
    """
    _check(
        isinstance(vehicle_seed, int | np.integer) and vehicle_seed >= 0,
        f"vehicle_seed must be a non-negative int, was {vehicle_seed!r}",
    )
    key = zlib.crc32(sensor_id.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence(int(vehicle_seed), spawn_key=(key,)))


def draw_sensor_instance(params, rng: np.random.Generator, n_axes: int = 1):
    """Draw the constants of one sensor instance for any params type of this module.

    Parameters
    ----------
    params : one of the ``*Params`` classes
    rng : numpy.random.Generator
        Instance generator (see :func:`instance_rng`).
    n_axes : int, optional
        Sensing axes, accelerometers only.

    Returns
    -------
    the matching ``*Instance`` (None for :class:`ValveSetpointParams`, which has no constants).
    """
    if isinstance(params, AccelerometerParams):
        return draw_accelerometer_instance(params, rng, n_axes)
    if isinstance(params, GyroParams):
        return GyroInstance(
            scale=1.0 + params.scale_error_sigma * float(rng.standard_normal()),
            bias_radps=params.bias_sigma_radps * float(rng.standard_normal()),
            bias_tempco_radps_per_k=params.bias_tempco_sigma_radps_per_k
            * float(rng.standard_normal()),
            skew_s=params.time_skew_sigma_s * float(rng.standard_normal()),
        )
    if isinstance(params, AngleSensorParams):
        return AngleSensorInstance(
            offset_rad=params.offset_sigma_rad * float(rng.standard_normal()),
            nonlinearity_phase_rad=float(rng.uniform(-math.pi, math.pi)),
        )
    if isinstance(params, AlignmentDetectorParams):
        return AlignmentDetectorInstance(
            params.position_offset_sigma_rad * float(rng.standard_normal())
        )
    if isinstance(params, PressureTransmitterParams):
        z, s, tz, ts = rng.standard_normal(4).tolist()
        return PressureTransmitterInstance(
            zero_fs=params.zero_error_sigma_fs * z,
            span=params.span_error_sigma * s,
            nonlinearity_sign=1.0 if rng.random() < 0.5 else -1.0,
            tc_zero_fs_per_k=params.tc_zero_sigma_fs_per_k * tz,
            tc_span_per_k=params.tc_span_sigma_per_k * ts,
        )
    if isinstance(params, SteeringAngleParams):
        return SteeringAngleInstance(params.offset_sigma_rad * float(rng.standard_normal()))
    if isinstance(params, SpeedSensorParams):
        return SpeedSensorInstance(1.0 + params.scale_error_sigma * float(rng.standard_normal()))
    if isinstance(params, PackageTemperatureParams):
        return PackageTemperatureInstance(
            offset_k=params.offset_sigma_k * float(rng.standard_normal()),
            phase_rad=float(rng.uniform(-math.pi, math.pi)),
        )
    if isinstance(params, MountingVibrationParams):
        return draw_mounting_instance(params, rng)
    if isinstance(params, ValveSetpointParams):
        return None
    raise ParameterError(f"no sensor instance model for params of type {type(params).__name__}")


# =============================================================================================
# All sensor instances of a vehicle
# =============================================================================================


@dataclass(frozen=True, slots=True)
class ImuInstance:
    """Constants of one IMU: its yaw-rate gyro, its (x, y) accelerometer and their coupling to
    the vibration of the mounting point."""

    gyro: GyroInstance
    accel: AccelerometerInstance
    mounting: MountingInstance = MountingInstance()


@dataclass(frozen=True, slots=True)
class VehicleSensors:
    """The drawn constants of every sensor of a layout on one vehicle.

    Attributes
    ----------
    by_sensor : dict
        Sensor component id -> instance (``AccelerometerInstance``, ``ImuInstance``,
        ``AngleSensorInstance``, ...), for every sensor component of the layout.
    package_temperature : dict
        Sensor id -> ``PackageTemperatureInstance`` (true-temperature constants) for every
        sensor with a temperature coefficient (the MEMS packages, the angle sensor, the
        pressure transmitters: ``thermal_day.SENSOR_KIND_LOCATION``).
    vehicle_seed : int
        The seed they were drawn from.
    """

    by_sensor: dict
    package_temperature: dict
    vehicle_seed: int


_SENSOR_KIND_MODEL = {
    "angle_encoder": "angle_primary",
    "alignment_switch": "alignment_detector",
    "pressure_transmitter": "damper_pressure",
    "steering_angle_sensor": "steering_wheel_angle",
    "speed_sensor": "vehicle_speed",
}


def draw_vehicle_sensors(layout, vehicle_seed: int, params=None) -> VehicleSensors:
    """Draw the constants of every sensor of ``layout`` for the vehicle ``vehicle_seed``.

    Each accelerometer *pair* is drawn together (:func:`draw_accelerometer_pair`, so the pair
    calibration of the bearing holds) from ``instance_rng(vehicle_seed, member_id)``; every other
    sensor from ``instance_rng(vehicle_seed, sensor_id)``; package temperatures from
    ``instance_rng(vehicle_seed, "temp." + sensor_id)``; an IMU's coupling to its mounting
    point's vibration from ``instance_rng(vehicle_seed, "mounting." + imu_id)`` (so adding it
    left the gyro and accelerometer constants as they were). The result depends only on the
    seed and the ids, not on the order of the catalogue.

    Parameters
    ----------
    layout : articulation.layout.Layout
    vehicle_seed : int
        Non-negative seed identifying the vehicle.
    params : mapping, optional
        Noise-model key -> params, overriding :func:`default_sensor_params` per key.

    Returns
    -------
    VehicleSensors
    """
    overrides = dict(params or {})

    def model(key):
        return overrides[key] if key in overrides else default_sensor_params(key)

    by_sensor: dict = {}
    for pair_member in sorted({p.member for p in layout.pairs()}):
        pairs = [p for p in layout.pairs() if p.member == pair_member]
        first = pairs[0]
        n_axes = len(layout.component(pair_member).axes)
        a, b = draw_accelerometer_pair(
            model(first.channel_a.noise_model), instance_rng(vehicle_seed, pair_member), n_axes
        )
        by_sensor[first.channel_a.sensor] = a
        by_sensor[first.channel_b.sensor] = b
    temperature_params = model("package_temperature")
    package_temperature = {}
    for comp in layout.components:
        if comp.kind != "sensor":
            continue
        if comp.sensor_kind == "imu":
            rng = instance_rng(vehicle_seed, comp.id)
            by_sensor[comp.id] = ImuInstance(
                draw_sensor_instance(model("imu_gyro"), rng),
                draw_sensor_instance(model("imu_accel"), rng, n_axes=2),
                draw_sensor_instance(
                    model("imu_mounting"), instance_rng(vehicle_seed, "mounting." + comp.id)
                ),
            )
        elif comp.sensor_kind in _SENSOR_KIND_MODEL:
            by_sensor[comp.id] = draw_sensor_instance(
                model(_SENSOR_KIND_MODEL[comp.sensor_kind]), instance_rng(vehicle_seed, comp.id)
            )
        elif comp.id not in by_sensor:
            raise ParameterError(f"sensor {comp.id!r} ({comp.sensor_kind}) has no instance model")
        if comp.sensor_kind in SENSOR_KIND_LOCATION:
            package_temperature[comp.id] = draw_sensor_instance(
                temperature_params, instance_rng(vehicle_seed, "temp." + comp.id)
            )
    return VehicleSensors(by_sensor, package_temperature, int(vehicle_seed))
