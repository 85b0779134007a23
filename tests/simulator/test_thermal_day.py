"""Checks of the sensors' day (simulator.sensors.thermal_day) and of each temperature
coefficient acting as its datasheet says.

The day: bounds of ambient, sun and every location over whole days and many seeds; the cold
start at the ambient; the warm-up against the closed-form two-pole response; seeds. The
tempcos: a 60 K step (−15 to +45 °C) through every sensor model with its default (datasheet)
constants drawn for many instances; the spread of the offset change over the step equals the
datasheet figure.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from articulation.errors import ParameterError
from articulation.layout import default_layout
from articulation.simulator import sensors as sn
from articulation.units import RAD_PER_DEG, g_to_mps2

PARAMS = sn.ThermalDayParams()
LOCATIONS = ("joint", "damper", "body")


def day(seed: int, params: sn.ThermalDayParams = PARAMS) -> sn.ThermalDay:
    return sn.draw_thermal_day(params, sn.instance_rng(seed, "thermal_day"))


def test_every_location_warms_up_as_a_two_pole_lag_of_the_vehicle_heat():
    # constant ambient, no sun: T - T_amb = rise [1 - (a e^(-t/a) - b e^(-t/b)) / (a - b)]
    # with a the heat source's and b the package's time constant (bilinear 1 s steps: exact to
    # far better than the 1 mK asked here)
    still = replace(PARAMS, diurnal_range_k=0.0, clear_sky_irradiance_w_m2=0.0)
    d = day(3, still)
    t = np.linspace(0.0, 4 * 3600.0, 2000)
    ambient = sn.ambient_temperature_degc(d, t)
    np.testing.assert_allclose(ambient, d.ambient_mean_degc, atol=1e-12)
    for name in LOCATIONS:
        loc = still.location(name)
        a, b = loc.heat_time_constant_s, loc.package_time_constant_s
        want = loc.rise_k * (1 - (a * np.exp(-t / a) - b * np.exp(-t / b)) / (a - b))
        got = sn.location_temperature_degc(d, name, t) - ambient
        np.testing.assert_allclose(got, want, atol=1e-3, err_msg=name)
        # a cold start: the location begins at the ambient and is still below 5 % of its rise
        # after a tenth of the slower time constant (the lag of the two poles)
        assert got[0] == pytest.approx(0.0, abs=1e-12)
        assert np.interp(0.1 * min(a, b), t, got) < 0.05 * loc.rise_k


def test_ambient_sun_and_locations_stay_within_the_day_s_bounds():
    t = np.arange(0.0, 2 * 86400.0, 60.0)  # two whole days from the cold start
    for seed in range(40):
        d = day(seed)
        lo, hi = PARAMS.start_hour_range
        assert lo <= d.start_hour <= hi
        amb = sn.ambient_temperature_degc(d, t)
        t_min = d.ambient_mean_degc - PARAMS.diurnal_range_k / 2
        t_max = d.ambient_mean_degc + PARAMS.diurnal_range_k / 2
        assert np.all(amb >= t_min - 1e-9) and np.all(amb <= t_max + 1e-9)
        assert np.ptp(amb) == pytest.approx(PARAMS.diurnal_range_k, abs=0.01)
        hour = np.mod(d.start_hour + t / 3600.0, 24.0)
        # the minimum at hour_of_min, the maximum at hour_of_max (to the 1-minute grid)
        assert hour[np.argmin(amb)] == pytest.approx(PARAMS.hour_of_min, abs=0.02)
        assert hour[np.argmax(amb)] == pytest.approx(PARAMS.hour_of_max, abs=0.02)
        sun = sn.irradiance_w_m2(d, t)
        night = (hour <= PARAMS.sunrise_hour) | (hour >= PARAMS.sunset_hour)
        assert np.all(sun[night] == 0.0)
        assert np.all(sun >= 0.0) and np.all(sun <= PARAMS.clear_sky_irradiance_w_m2)
        for name in LOCATIONS:
            loc = PARAMS.location(name)
            temp = sn.location_temperature_degc(d, name, t)
            assert temp[0] == pytest.approx(amb[0], abs=1e-9)  # cold-soaked at the ambient
            top = t_max + loc.rise_k + loc.sun_gain_k_per_w_m2 * PARAMS.clear_sky_irradiance_w_m2
            assert np.all(temp >= t_min - 1e-9) and np.all(temp <= top + 1e-9), name
    # the days differ: their means spread as ambient_mean_sigma_k (40 days: within 35 %)
    means = [day(s).ambient_mean_degc for s in range(40)]
    assert np.std(means) == pytest.approx(PARAMS.ambient_mean_sigma_k, rel=0.35)


def test_clouds_cover_the_day_s_fraction_and_dim_the_sun():
    # a long horizon of 30-minute spells: the overcast share is the drawn fraction (about 100
    # spells over two days: within 0.15), and under a spell the sun is the transmittance's share
    shares = []
    for seed in range(10):
        d = day(seed)
        t = np.arange(0.0, 2 * 86400.0, 10.0)
        spell = np.searchsorted(d.overcast_from_s, t, side="right") - 1
        over = (spell >= 0) & (t < d.overcast_to_s[np.maximum(spell, 0)])
        shares.append((np.mean(over), d.cloud_fraction))
        clear = replace(d, overcast_from_s=np.empty(0), overcast_to_s=np.empty(0))
        np.testing.assert_allclose(
            sn.irradiance_w_m2(d, t),
            sn.irradiance_w_m2(clear, t) * np.where(over, PARAMS.overcast_transmittance, 1.0),
        )
    for got, want in shares:
        assert got == pytest.approx(want, abs=0.15)


def test_a_seed_is_one_day_and_a_later_cold_start_follows_the_clock():
    a, b = day(7), day(7)
    assert (a.start_hour, a.ambient_mean_degc, a.cloud_fraction) == (
        b.start_hour,
        b.ambient_mean_degc,
        b.cloud_fraction,
    )
    np.testing.assert_array_equal(a.overcast_from_s, b.overcast_from_s)
    assert day(8).ambient_mean_degc != a.ambient_mean_degc
    # a cold start 8 h later starts at that hour's ambient (warmer: the afternoon)
    t = np.arange(0.0, 600.0)
    later = sn.location_temperature_degc(a, "joint", t, offset_s=8 * 3600.0)
    assert later[0] == pytest.approx(sn.ambient_temperature_degc(a, np.array([8 * 3600.0]))[0])
    assert later[0] > sn.location_temperature_degc(a, "joint", t)[0]
    with pytest.raises(ParameterError, match="offset_s"):
        sn.location_temperature_degc(a, "joint", t, offset_s=-1.0)
    with pytest.raises(ParameterError, match="thermal location"):
        sn.location_temperature_degc(a, "roof", t)
    with pytest.raises(ParameterError, match="hour_of_min"):
        sn.ThermalDayParams(hour_of_min=16.0)


def test_every_sensor_with_a_tempco_has_a_located_package_temperature():
    layout = default_layout()
    vehicle = sn.draw_vehicle_sensors(layout, 5)
    kinds = {layout.component(pkg).sensor_kind for pkg in vehicle.package_temperature}
    assert kinds == set(sn.SENSOR_KIND_LOCATION)
    assert "angle_primary" in vehicle.package_temperature
    assert "pressure_left_chamber1" in vehicle.package_temperature
    t = np.arange(0.0, 1200.0)
    temps = sn.package_temperatures_degc(day(5), t, layout, vehicle)
    # the damper oil warms more than the joint's air over 20 minutes, each package near its
    # location's curve (1 K spread)
    warm = {pkg: v[-1] - v[0] for pkg, v in temps.items()}
    assert warm["pressure_left_chamber1"] > warm["acc_bearing_front"]
    ref = sn.package_temperatures_degc(None, t, layout, vehicle)
    assert all(np.all(v == sn.REFERENCE_TEMPERATURE_DEGC) for v in ref.values())


# ------------------------------------------------------------------------------------------
# tempcos over a temperature step: the datasheet figures
# ------------------------------------------------------------------------------------------

COLD_DEGC, WARM_DEGC = -15.0, 45.0
N_INSTANCES = 3000  # the spread of N draws: ±1.3 % standard error, so 6 % is > 4σ


def _step_drift(measure, params, n_instances=N_INSTANCES):
    """Reading at WARM minus reading at COLD per drawn instance, on a constant zero truth."""
    rng = np.random.default_rng(11)
    t = np.arange(8) / 100.0
    out = []
    for _ in range(n_instances):
        inst = sn.draw_sensor_instance(params, rng)
        warm = measure(t, params, inst, WARM_DEGC)
        cold = measure(t, params, inst, COLD_DEGC)
        out.append(float(np.mean(warm - cold)))
    return np.array(out) / (WARM_DEGC - COLD_DEGC)


@pytest.mark.parametrize(
    ("key", "datasheet_per_k"),
    [
        ("accel_metalastik", g_to_mps2(0.05e-3)),  # ADXL355 class, research note 1.8
        ("accel_mount", g_to_mps2(0.25e-3)),  # ADXL357 class, sigma of the 0.75 mg/K max
        ("imu_accel", g_to_mps2(1e-3)),  # BMA2x2 TCO 1 mg/K
    ],
)
def test_accelerometer_offset_drift_over_a_step_is_the_datasheet_tempco(key, datasheet_per_k):
    params = replace(
        sn.default_sensor_params(key),
        noise_density_mps2_rthz=0.0,
        adc_bits=32,
        sensitivity_tempco_sigma_per_k=0.0,
    )

    def measure(t, p, inst, temp):
        return sn.measure_accelerometer(
            np.zeros(t.size), t, p, inst, np.random.default_rng(0), temperature_degc=temp
        )[:, 0]

    drift = _step_drift(measure, replace(params, offset_sigma_mps2=0.0))
    assert np.std(drift) == pytest.approx(datasheet_per_k, rel=0.06)
    assert abs(np.mean(drift)) < 5 * datasheet_per_k / math.sqrt(N_INSTANCES)


def test_gyro_bias_drift_over_a_step_is_the_datasheet_tempco():
    params = replace(
        sn.GyroParams(), noise_density_radps_rthz=0.0, bias_instability_radps=0.0, adc_bits=32
    )

    def measure(t, p, inst, temp):
        return sn.measure_gyro(
            np.zeros(t.size), t, p, inst, np.random.default_rng(0), temperature_degc=temp
        )

    drift = _step_drift(measure, params)
    assert np.std(drift) == pytest.approx(0.015 * RAD_PER_DEG, rel=0.06)  # SMI130 0.015 °/s/K


def test_pressure_zero_drift_over_a_step_is_the_datasheet_tc():
    # at the precharge alone (model pressure 0): FS·TC_zero + p·TC_span, each 0.15 % / 10 K
    params = replace(
        sn.PressureTransmitterParams(), noise_sigma_fs=0.0, adc_bits=24, response_10_90_s=0.0
    )

    def measure(t, p, inst, temp):
        return sn.measure_pressure(
            np.zeros(t.size), t, p, inst, np.random.default_rng(0), temperature_degc=temp
        )

    drift = _step_drift(measure, params)
    per_k = 0.0015 / 10.0
    want = math.hypot(params.range_pa * per_k, params.precharge_pa * per_k)
    assert np.std(drift) == pytest.approx(want, rel=0.06)


def test_angle_sensor_drift_over_a_step_is_its_thermal_coefficient():
    # deterministic: 0.005 °/K (TLI5012B (1.9 − 1.0)° over 165 K), for every instance
    params = replace(sn.AngleSensorParams(), noise_sigma_rad=0.0, resolution_rad=1e-9)

    def measure(t, p, inst, temp):
        return sn.measure_angle(
            np.zeros(t.size), t, p, inst, np.random.default_rng(0), temperature_degc=temp
        )

    drift = _step_drift(measure, params, n_instances=50)
    np.testing.assert_allclose(drift, 0.005 * RAD_PER_DEG, rtol=1e-6)
