"""Sensor error models of the sensor layer: pure functions from truth arrays to readings.

Paper section 4 names the sensors (MEMS accelerometer pairs across the wearing members, an IMU per
unit, primary and redundant articulation-angle sensing, steering-wheel angle and damper
pressures); the numbers come from the research note ``docs/research/sensors-and-estimation.md``
section 1.8 ("Recommended simulator defaults"), converted to SI. Every field says its unit and
where its default comes from ([V] seen in a datasheet, [R] recalled, [E] engineering estimate, as
in the note).

One concept per module (each imports only the ones above it in this list)::

    validation.py           checks of parameter fields, time vectors and truth arrays
    temperature.py          the temperature argument (TemperatureTrace, T - T_ref), T_ref
    sampling.py             channel time bases, sampling the truth at a channel's stamps
    chain.py                the shared sensor chain: noise arithmetic, quantise/clip, temperature
                            segments, and every compiled chain kernel (linear, fused sampler,
                            pressure transmitter)
    selftest.py             commanded self-test windows and shift of the MEMS sensors
    thermal_day.py          the day a bus drives through: ambient, sun, clouds, the warm-up of
                            each thermal location after a cold start
    package_temperature.py  true temperature of a MEMS package's warm-up, or of every sensor
                            with a tempco over a day (its location's plus a package offset);
                            the MEMS packages' built-in sensor
    mounting_vibration.py   road vibration of an IMU's mounting point (the road's tracks under
                            the three axles, rigid bodies on quarter-cars) and the IMU's
                            coupling to it (cross-axis, g-sensitivity)
    accelerometer.py        MEMS accelerometers (params, instance, pair draw, readings)
    gyro.py                 yaw-rate gyros of the IMUs (in-run bias)
    angle.py                primary articulation-angle sensor and the alignment detector
    pressure.py             damper chamber pressure transmitters
    vehicle_signals.py      steering-wheel angle, vehicle speed, valve set point
    defaults.py             default params per noise-model key, instance_rng,
                            draw_sensor_instance, VehicleSensors, draw_vehicle_sensors

Everything public is re-exported here: ``from articulation.simulator import sensors as sn;
sn.measure_gyro(...)``.

How a stream is made (one channel, whole arrays at the channel's own rate)::

    sensors = draw_vehicle_sensors(layout, vehicle_seed)          # constants, once per vehicle
    day   = draw_thermal_day(ThermalDayParams(), instance_rng(day_seed, "thermal_day"))
    temps = package_temperatures_degc(day, t_1hz_s, layout, sensors)   # truth per package
    # (the streams' default, without a day: package_temperature_degc per MEMS package)
    t_s   = channel_times(0.0, duration_s, channel.rate_hz)
    truth = sample_at_channel_times(truth_sim, t0_sim_s, fs_sim_hz, t_s,
                                    latency_s=params.latency_s, skew_s=instance.skew_s)
    y     = measure_accelerometer(truth, t_s, params, instance, rng,
                                  temperature_degc=TemperatureTrace(t_1hz_s, temps[pkg]))
    y, valid = faults.apply_sensor_faults(y[:, j], t_s, channel, fault_list, rng)

Randomness: the *constants* of a sensor (bias, gain error, misalignment, clock skew, ...) are
drawn once per sensor instance by :func:`draw_sensor_instance` from a generator of their own
(:func:`instance_rng` derives it from a vehicle seed and the sensor's id, so a vehicle keeps its
sensors across runs); the per-run *noise* comes from the ``rng`` passed to ``measure_*``. No
function touches NumPy's global generator.

Performance: noise is drawn in bulk or inside the compiled kernels (numba's
``Generator.standard_normal`` consumes the generator exactly as NumPy does, about 3x faster), and
the compiled loops exist because each contains a recursion that is inherently sequential:
the accelerometer/gyro output low-pass (:func:`chain._linear_sensor_chain`), the pressure
transmitter's lag (:func:`chain._pressure_chain`) and the alignment switch's hysteresis
(:func:`angle._alignment_switch`). The memoryless stages around a recursion are fused into its
loop so memory is touched once. :func:`measure_accelerometer_from_series` goes one step further
for the stream generator: the truth (a weighted sum of truth-rate series) and the sampler are
fused into the accelerometer loop, so neither the truth nor the sampled array exists (same
numbers and draws as the two-step path; ``docs/sensor-layer.md`` section 11).
"""

from articulation.simulator.sensors.accelerometer import (
    MAX_SERIES_TERMS,
    AccelerometerInstance,
    AccelerometerParams,
    draw_accelerometer_instance,
    draw_accelerometer_pair,
    measure_accelerometer,
    measure_accelerometer_from_series,
)
from articulation.simulator.sensors.angle import (
    AlignmentDetectorInstance,
    AlignmentDetectorParams,
    AngleSensorInstance,
    AngleSensorParams,
    measure_alignment,
    measure_alignment_with_level,
    measure_angle,
)
from articulation.simulator.sensors.chain import (
    equivalent_noise_bandwidth_hz,
    lowpass_coefficient,
    white_noise_sigma,
)
from articulation.simulator.sensors.defaults import (
    ImuInstance,
    VehicleSensors,
    default_sensor_params,
    draw_sensor_instance,
    draw_vehicle_sensors,
    instance_rng,
)
from articulation.simulator.sensors.gyro import GyroInstance, GyroParams, measure_gyro
from articulation.simulator.sensors.mounting_vibration import (
    VIBRATION_SERIES,
    MountingInstance,
    MountingPointVibration,
    MountingVibrationParams,
    draw_mounting_instance,
    gyro_rigid_body_radps,
    gyro_vibration_radps,
    imu_vibration_by_package,
    imu_vibration_series,
    mounting_point_vibration,
    quarter_car_state_space,
    station_weights,
)
from articulation.simulator.sensors.package_temperature import (
    PackageTemperatureInstance,
    PackageTemperatureParams,
    measure_temperature,
    package_temperature_degc,
    package_temperatures_degc,
)
from articulation.simulator.sensors.pressure import (
    PressureTransmitterInstance,
    PressureTransmitterParams,
    measure_pressure,
)
from articulation.simulator.sensors.sampling import channel_times, sample_at_channel_times
from articulation.simulator.sensors.selftest import SelfTest, self_test_mask
from articulation.simulator.sensors.temperature import (
    REFERENCE_TEMPERATURE_DEGC,
    TemperatureLike,
    TemperatureTrace,
)
from articulation.simulator.sensors.thermal_day import (
    SENSOR_KIND_LOCATION,
    THERMAL_STEP_S,
    ThermalDay,
    ThermalDayParams,
    ThermalLocation,
    ambient_temperature_degc,
    draw_thermal_day,
    irradiance_w_m2,
    location_temperature_degc,
)
from articulation.simulator.sensors.vehicle_signals import (
    SpeedSensorInstance,
    SpeedSensorParams,
    SteeringAngleInstance,
    SteeringAngleParams,
    ValveSetpointParams,
    measure_setpoint,
    measure_speed,
    measure_steering_angle,
)

__all__ = [
    "MAX_SERIES_TERMS",
    "REFERENCE_TEMPERATURE_DEGC",
    "SENSOR_KIND_LOCATION",
    "THERMAL_STEP_S",
    "VIBRATION_SERIES",
    "AccelerometerInstance",
    "AccelerometerParams",
    "AlignmentDetectorInstance",
    "AlignmentDetectorParams",
    "AngleSensorInstance",
    "AngleSensorParams",
    "GyroInstance",
    "GyroParams",
    "ImuInstance",
    "MountingInstance",
    "MountingPointVibration",
    "MountingVibrationParams",
    "PackageTemperatureInstance",
    "PackageTemperatureParams",
    "PressureTransmitterInstance",
    "PressureTransmitterParams",
    "SelfTest",
    "TemperatureLike",
    "TemperatureTrace",
    "ThermalDay",
    "ThermalDayParams",
    "ThermalLocation",
    "SpeedSensorInstance",
    "SpeedSensorParams",
    "SteeringAngleInstance",
    "SteeringAngleParams",
    "ValveSetpointParams",
    "VehicleSensors",
    "ambient_temperature_degc",
    "channel_times",
    "default_sensor_params",
    "draw_accelerometer_instance",
    "draw_accelerometer_pair",
    "draw_mounting_instance",
    "draw_sensor_instance",
    "draw_thermal_day",
    "draw_vehicle_sensors",
    "equivalent_noise_bandwidth_hz",
    "gyro_rigid_body_radps",
    "gyro_vibration_radps",
    "imu_vibration_by_package",
    "imu_vibration_series",
    "instance_rng",
    "irradiance_w_m2",
    "location_temperature_degc",
    "lowpass_coefficient",
    "measure_accelerometer",
    "measure_accelerometer_from_series",
    "measure_alignment",
    "measure_alignment_with_level",
    "measure_angle",
    "measure_gyro",
    "measure_pressure",
    "measure_setpoint",
    "measure_speed",
    "measure_steering_angle",
    "measure_temperature",
    "mounting_point_vibration",
    "package_temperature_degc",
    "package_temperatures_degc",
    "quarter_car_state_space",
    "sample_at_channel_times",
    "self_test_mask",
    "station_weights",
    "white_noise_sigma",
]
