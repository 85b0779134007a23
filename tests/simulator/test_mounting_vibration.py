"""Checks of the IMUs' mounting-point vibration (simulator.sensors.mounting_vibration).

The road's tracks drive a quarter-car under each of the three axles; the two units are rigid
beams on them; a horizontal sensing axis at height h reads g·θ − h·θ̈ (x) and g·φ − h·φ̈ (y).
The checks: the compiled pass against an independent re-derivation (transfer functions with
scipy, numpy.interp, the kinematics written out), the RMS of every series against the
continuous transfer integrated over the ISO 8608 spectrum at two speeds, exact class scaling,
a standing bus, and the coupling constants folded into the IMU series.
"""

import math
from dataclasses import replace

import numpy as np
import pytest
import scipy.signal

from articulation.errors import ParameterError
from articulation.simulator import road
from articulation.simulator import sensors as sn
from articulation.units import GRAVITY_MPS2

QC = road.QuarterCarParameters()
PARAMS = sn.MountingVibrationParams()
STATIONS = [("front", 1.0, 0.0), ("rear", -1.0, 0.0)]


def drive(speed_mps, road_class="C", seed=3, duration_s=60.0, fs_hz=500.0):
    t = np.arange(int(duration_s * fs_hz)) / fs_hz
    return road.joint_road_vibration(t, speed_mps, road_class, np.random.default_rng(seed))


def _body_motion(tracks, fs_hz):
    """Body displacement, velocity, acceleration above each axle and track, rederived:
    numpy.interp of the periodic tracks, the quarter-car's transfer functions (z_s/z_r times
    1, s, s²) discretised by scipy.signal.bilinear and filtered from their static state."""
    ms, mu = QC.sprung_mass_kg, QC.unsprung_mass_kg
    ks, cs, kt = (
        QC.suspension_stiffness_n_per_m,
        QC.suspension_damping_n_s_per_m,
        QC.tyre_stiffness_n_per_m,
    )
    den = np.polysub(np.polymul([ms, cs, ks], [mu, cs, ks + kt]), np.polymul([cs, ks], [cs, ks]))
    grid, h = tracks.grid_m, tracks.elevation_m
    period = grid.size * (grid[1] - grid[0])
    out = np.empty((2, 3, 3, tracks.distance_m.size))
    for r in range(2):
        for a, x in enumerate(PARAMS.axle_positions_m):
            pos = tracks.distance_m + x
            z = np.interp(grid[0] + np.mod(pos - grid[0], period), grid, h[r], period=period)
            for k in range(3):
                num = np.polymul([kt * cs, kt * ks], [1.0] + [0.0] * k)
                b, a_ = scipy.signal.bilinear(num, den, fs_hz)
                zi = scipy.signal.lfilter_zi(b, a_) * z[0]
                out[r, a, k], _ = scipy.signal.lfilter(b, a_, z, zi=zi)
    return out


def test_compiled_pass_equals_an_independent_rederivation():
    # A 1 kHz drive, speeding up and slowing down so that the axles move unevenly on the grid,
    # its end taking axle 1 (6.7 m ahead) beyond the grid (the periodic continuation). The
    # quarter-cars step at 200 Hz: every 5th sample equals the rederivation on that grid, and
    # the samples between are the straight line between them.
    fs, step = 1000.0, 5
    t = np.arange(40_001) / fs
    speed = 8.0 + 6.0 * np.sin(2 * np.pi * t / 7.0) ** 2
    tracks = road.joint_road_vibration(t, speed, "C", np.random.default_rng(5)).tracks
    assert tracks.distance_m[-1] + PARAMS.axle_positions_m[0] > tracks.grid_m[-1]
    coarse = road.RoadTracks(tracks.grid_m, tracks.elevation_m, tracks.distance_m[::step])
    y = _body_motion(coarse, fs / step)  # (track, axle, kind, n / step)
    x1, x2, x3 = PARAMS.axle_positions_m
    g, h, b = GRAVITY_MPS2, PARAMS.height_m, PARAMS.track_width_m
    stations = STATIONS + [("rear", -2.5, 0.4)]
    got = sn.mounting_point_vibration(tracks, fs, stations, QC, PARAMS)

    def front(x, r, k):  # the front unit's beam on axles 1 and 2
        return (x - x2) / (x1 - x2) * y[r, 0, k] + (x1 - x) / (x1 - x2) * y[r, 1, k]

    def vertical_and_slope(body, x, r, k):
        if body == "front":
            return front(x, r, k), (y[r, 0, k] - y[r, 1, k]) / (x1 - x2)
        # the rear unit rests on the front unit at the pivot and on axle 3
        pivot = front(0.0, r, k)
        return pivot + (y[r, 2, k] - pivot) * x / x3, (pivot - y[r, 2, k]) / (0.0 - x3)

    for (body, x, lat), v in zip(stations, got, strict=True):
        vs = [[vertical_and_slope(body, x, r, k) for k in range(3)] for r in range(2)]
        theta = [0.5 * (vs[0][k][1] + vs[1][k][1]) for k in range(3)]
        phi = [(vs[0][k][0] - vs[1][k][0]) / b for k in range(3)]
        heave_acc = 0.5 * (vs[0][2][0] + vs[1][2][0])
        want = {
            "specific_force_x_mps2": g * theta[0] - h * theta[2],
            "specific_force_y_mps2": g * phi[0] - h * phi[2],
            "vertical_acceleration_mps2": heave_acc + lat * phi[2],
            "roll_rate_radps": phi[1],
            "pitch_rate_radps": theta[1],
        }
        for name, w in want.items():
            series = getattr(v, name)
            scale = np.max(np.abs(w))
            assert scale > 0
            np.testing.assert_allclose(
                series[::step], w, rtol=0, atol=1e-9 * scale, err_msg=f"{body} {x} {name}"
            )
            line = np.interp(np.arange(t.size), np.arange(0, t.size, step), series[::step])
            np.testing.assert_allclose(series, line, rtol=0, atol=1e-12 * scale, err_msg=name)


def test_stepping_at_200_hz_stays_within_a_few_percent_of_stepping_at_1_khz():
    # the IMUs sample at 200 Hz: the body's motion stepped there (bilinear warping of 1 % at
    # the wheel hop) differs from stepping at the drive's 1 kHz by about 2 % RMS (measured)
    fs = 1000.0
    tracks = drive(10.0, duration_s=120.0, fs_hz=fs).tracks
    coarse = sn.mounting_point_vibration(tracks, fs, STATIONS, QC, PARAMS)
    fine = sn.mounting_point_vibration(tracks, fs, STATIONS, QC, replace(PARAMS, model_rate_hz=fs))
    for c, f in zip(coarse, fine, strict=True):
        for name in sn.VIBRATION_SERIES:
            a, b = getattr(c, name), getattr(f, name)
            assert np.std(a - b) < 0.04 * np.std(b), name


def _predicted_rms(station, road_class, speed_mps):
    """√(Σ_tracks ∫ |Σ_a,k w·(i2πf)^k·H(f)·e^(i2πf·x_a/v)|²·Gz(f) df): the continuous transfer
    of each series over the ISO 8608 band mapped to time (Gz(f) = Gd(f/v)/v)."""
    w = sn.station_weights(*station, PARAMS)
    lo, hi = road.ISO8608_BAND_CPM
    f = np.geomspace(lo * speed_mps, hi * speed_mps, 40_000)
    gz = road.road_displacement_psd(f / speed_mps, road_class) / speed_mps
    s = 2j * np.pi * f
    hq = road.quarter_car_body_acceleration_response(f, QC) / s**2  # z_s / z_r
    delay = np.exp(s[:, None] * np.asarray(PARAMS.axle_positions_m)[None, :] / speed_mps)
    kinds = np.stack([np.ones_like(s), s, s * s], axis=1)
    out = []
    for o in range(len(sn.VIBRATION_SERIES)):
        var = sum(
            np.trapezoid(np.abs(np.einsum("ak,fa,fk->f", w[o, r], delay, kinds) * hq) ** 2 * gz, f)
            for r in range(2)
        )
        out.append(math.sqrt(var))
    return np.array(out)


def test_rms_follows_the_transfer_with_speed_and_doubles_per_road_class():
    # 600 s per drive: the long waves have hundreds of spectral bins, so the RMS of a
    # realisation scatters by about 1 % (measured over seeds 0-3: within 2.5 %); 6 % is > 4σ.
    fs = 500.0
    rms = {}
    for kmh in (30.0, 50.0):
        for cls in ("C", "D"):
            tracks = drive(kmh / 3.6, cls, seed=1, duration_s=600.0, fs_hz=fs).tracks
            got = sn.mounting_point_vibration(tracks, fs, STATIONS, QC, PARAMS)
            for station, v in zip(STATIONS, got, strict=True):
                rms[kmh, cls, station[0]] = np.array(
                    [np.std(getattr(v, n)) for n in sn.VIBRATION_SERIES]
                )
    for (kmh, cls, body), value in rms.items():
        station = next(s for s in STATIONS if s[0] == body)
        np.testing.assert_allclose(value, _predicted_rms(station, cls, kmh / 3.6), rtol=0.06)
        if cls == "D":  # the same profile, twice the amplitude: exactly twice class C
            np.testing.assert_allclose(value, 2.0 * rms[kmh, "C", body], rtol=1e-9)
    # magnitudes (class C, 30 km/h): vertical about 0.65 m/s², lateral 0.4 m/s², roll rate
    # about 3 °/s; and faster is rougher, by less than √v (the wheelbase combs)
    front = rms[30.0, "C", "front"]
    assert 0.4 < front[2] < 1.0 and 0.25 < front[1] < 0.6
    assert 2.0 < math.degrees(front[3]) < 5.0
    ratio = rms[50.0, "C", "front"] / front
    assert np.all(ratio > 1.05) and ratio[2] < math.sqrt(50 / 30) * 1.05


def test_a_standing_bus_feels_only_the_slope_it_stands_on():
    # no vibration at all, but the horizontal axes read gravity through the static tilt of
    # the road under the axles: g·θ from axles 1 and 2, g·φ from the tracks' difference
    t = np.arange(2000) / 500.0
    tracks = road.joint_road_vibration(t, 0.0, "D", np.random.default_rng(2)).tracks
    front, rear = sn.mounting_point_vibration(tracks, 500.0, STATIONS, QC, PARAMS)
    for v in (front, rear):
        for name in ("vertical_acceleration_mps2", "roll_rate_radps", "pitch_rate_radps"):
            assert np.max(np.abs(getattr(v, name))) < 1e-12, name
        for name in ("specific_force_x_mps2", "specific_force_y_mps2"):
            assert np.ptp(getattr(v, name)) < 1e-12, name
    x1, x2, _ = PARAMS.axle_positions_m
    grid = tracks.grid_m
    period = grid.size * (grid[1] - grid[0])  # axle 1 stands on the track's continuation
    z = [
        [np.interp(x, grid, track, period=period) for track in tracks.elevation_m] for x in (x1, x2)
    ]
    slope = np.mean((np.array(z[0]) - np.array(z[1])) / (x1 - x2))
    assert front.specific_force_x_mps2[0] == pytest.approx(GRAVITY_MPS2 * slope, rel=1e-9)
    assert abs(slope) > 1e-4


def test_the_imu_series_fold_in_the_coupling_constants():
    tracks = drive(12.0).tracks
    phys = sn.mounting_point_vibration(tracks, 500.0, STATIONS, QC, PARAMS)
    inst = [sn.draw_mounting_instance(PARAMS, np.random.default_rng(s)) for s in (1, 2)]
    series = sn.imu_vibration_series(tracks, 500.0, STATIONS, inst, QC, PARAMS)
    zero = np.zeros_like(phys[0].roll_rate_radps)
    for v, i, (ax, ay, gyro) in zip(phys, inst, series, strict=True):
        cx, cy = i.accel_vertical_cross_axis
        np.testing.assert_allclose(
            ax, v.specific_force_x_mps2 + cx * v.vertical_acceleration_mps2, atol=1e-12
        )
        np.testing.assert_allclose(
            ay, v.specific_force_y_mps2 + cy * v.vertical_acceleration_mps2, atol=1e-12
        )
        np.testing.assert_allclose(gyro, sn.gyro_vibration_radps(v, i, zero, zero), atol=1e-15)
        assert np.std(gyro) > 1e-5  # the gyro's vibration term is there: ~0.03 °/s RMS
    # the drawn constants have the stated spreads (4000 draws: ±5 % is > 4σ)
    draws = [sn.draw_mounting_instance(PARAMS, r) for r in np.random.default_rng(4).spawn(4000)]
    g_sens = np.array([d.gyro_g_sensitivity_radps_per_mps2 for d in draws])
    assert np.std(g_sens) == pytest.approx(
        math.radians(0.1) / 9.80665, rel=0.05
    )  # BMG160 0.1 °/s/g
    assert np.std([d.gyro_cross_axis for d in draws]) == pytest.approx(
        PARAMS.gyro_cross_axis_sigma, rel=0.05
    )
    with pytest.raises(ParameterError, match="one MountingInstance per station"):
        sn.imu_vibration_series(tracks, 500.0, STATIONS, inst[:1], QC, PARAMS)
    with pytest.raises(ParameterError, match="body"):
        sn.station_weights("middle", 0.0, 0.0, PARAMS)
    with pytest.raises(ParameterError, match="axle_positions_m"):
        sn.MountingVibrationParams(axle_positions_m=(1.0, 2.0, -4.0))
