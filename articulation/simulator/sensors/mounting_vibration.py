"""Road vibration of an IMU's mounting point, and what the IMU's gyro and accelerometer make of it.

The vehicle model is planar (vehicle-model spec sections 1 and 17.6): it has no heave, pitch or
roll, so on its own an IMU would feel no road at all. The road does exist in the simulator
(:mod:`articulation.simulator.road`: two ISO 8608 wheel tracks and a quarter-car per wheel
station, which drive the joint members' base vibration); this module lets the IMUs roll over the
*same* tracks:

1. **Axles.** Each axle of the bus (axle 1 and 2 of the front unit, axle 3 of the rear unit, at
   their distances from the pivot: vehicle-model spec section 3.1) reads each track at
   ``distance + x_axle`` and drives the road model's quarter-car
   (:class:`~articulation.simulator.road.QuarterCarParameters`: body mode 1.2 Hz, wheel hop
   10.7 Hz, research note section 4.1). Its state-space form is discretised with the bilinear
   transform, as the road model's acceleration filter is, stepped at the IMUs' 200 Hz
   (``model_rate_hz``) and started in the static state of the first elevation; it gives the
   body's vertical displacement, velocity and acceleration above the axle.
2. **Rigid bodies on decoupled axles** (a half-car whose axles act as independent quarter-cars:
   a pitch dynamic index of about one, the usual assumption for long-wheelbase vehicles [R:
   Gillespie, Fundamentals of Vehicle Dynamics, section 5]). The front unit is a rigid beam on
   axles 1 and 2; the rear unit is a rigid beam on axle 3 and on the front unit's body at the
   pivot (it carries no other support there). Linear interpolation along each beam gives the
   vertical motion at a station, its slope the pitch θ (nose up positive), and the left-right
   difference over the track width the roll φ (left side up positive).
3. **What a horizontal sensing axis feels** at height ``h`` above the body's roll and pitch
   axes: gravity tilted into it and the rotation's lever, ``f_x = g·θ − h·θ̈`` and
   ``f_y = g·φ − h·φ̈``; the vertical acceleration ``a_z`` reaches x and y through the package's
   cross-axis sensitivity and its mounting tilt (instance constants); the gyro's z axis picks up
   the roll and pitch rates through its cross-axis sensitivity and mounting misalignment, and
   every specific force through its g-sensitivity (BMG160 class [R]: 0.1 °/s/g).

All quantities SI; times s, distances m, accelerations m/s², rates rad/s.

Limitation (said where it matters): the tracks are independent realisations, as in the road
model, so roll at wavelengths much longer than the track width is overstated (real tracks are
coherent there): the ``g·φ`` term (about a third of ``f_y``'s RMS at 30 km/h on class C) and
the roll rate the gyro's cross-axis term reads are probably high, by up to about 1.4 at the
1.2 Hz body mode. The joint members' own local modes (docs/joint-mechanics.md) are relative
motions inside the joint and are not fed back to the bodies, so the IMUs do not feel them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from articulation.errors import DimensionError, ParameterError
from articulation.simulator.sensors.validation import _check, _nonneg, _positive
from articulation.units import GRAVITY_MPS2, RAD_PER_DEG, g_to_mps2

if TYPE_CHECKING:  # the road module loads scipy (seconds at start-up); only its types here
    from articulation.simulator.road import QuarterCarParameters, RoadTracks

#: Series of :class:`MountingPointVibration`, in the order of the compiled kernel's rows.
VIBRATION_SERIES = (
    "specific_force_x_mps2",
    "specific_force_y_mps2",
    "vertical_acceleration_mps2",
    "roll_rate_radps",
    "pitch_rate_radps",
)


@dataclass(frozen=True, slots=True)
class MountingVibrationParams:
    """How the road reaches an IMU through the bodies, and how the IMU couples it in.

    The wheel station itself is the road model's quarter-car, passed to the functions (the
    members' base vibration uses the same one).

    Parameters
    ----------
    axle_positions_m : tuple of float
        Axles 1, 2 and 3 ahead of the pivot, m (negative: behind): c1 + a1 = 6.721 m,
        c1 − b2 = 1.591 m and −(c2 + d3) = −4.914 m, the same for both load cases of Table 1
        (vehicle-model spec section 3.1).
    track_width_m : float
        Distance between the left and the right wheel track, m [E: about 1.8 m on a twin-tyre
        axle and 2.1 m on a steered axle of a city bus].
    height_m : float
        Height of the IMU above the body's roll and pitch axes, m [E: the IMUs sit on the
        underframe near the joint, the axes of an air-sprung bus near axle height].
    accel_vertical_cross_axis_sigma : float
        Vertical specific force seen by each horizontal accelerometer axis, 1 sigma, fraction
        [E: the package's 1 % cross-axis class and a 0.5° mounting tilt, root-sum-square].
    gyro_cross_axis_sigma : float
        Roll and pitch rate seen by the yaw-rate axis, 1 sigma each, fraction [R: BMG160 cross-axis
        sensitivity ±1 %; E: 0.5° mounting misalignment; root-sum-square]. Research note 1.2:
        "roll and pitch rates cross-couple by sin(misalignment)".
    gyro_g_sensitivity_sigma_radps_per_mps2 : float
        Linear-acceleration (g-) sensitivity of the yaw rate to the specific force along each
        body axis, 1 sigma, rad/s per m/s² [R: BMG160 "g-sensitivity 0.1 °/s/g", the gyro of
        the SMI130 class of research note 1.2]. The datasheet gives no vibration-rectification
        (g²) term, so none is modelled.
    model_rate_hz : float
        Rate at which the quarter-cars step, Hz: the drive's rate divided by the nearest whole
        number; the samples between are interpolated linearly. 200 Hz, the IMUs' output rate:
        the body modes lie below 11 Hz (bilinear warping 1 % at the wheel hop) and the road's
        content below 60 Hz at city speeds.
    """

    axle_positions_m: tuple[float, float, float] = (6.721, 1.591, -4.914)
    track_width_m: float = 2.0
    height_m: float = 0.5
    accel_vertical_cross_axis_sigma: float = math.hypot(0.01, 0.5 * RAD_PER_DEG)
    gyro_cross_axis_sigma: float = math.hypot(0.01, 0.5 * RAD_PER_DEG)
    gyro_g_sensitivity_sigma_radps_per_mps2: float = 0.1 * RAD_PER_DEG / g_to_mps2(1.0)
    model_rate_hz: float = 200.0

    def __post_init__(self) -> None:
        _positive(self, "track_width_m", "model_rate_hz")
        _nonneg(
            self,
            "height_m",
            "accel_vertical_cross_axis_sigma",
            "gyro_cross_axis_sigma",
            "gyro_g_sensitivity_sigma_radps_per_mps2",
        )
        x1, x2, x3 = self.axle_positions_m
        _check(
            x1 > x2 > 0.0 > x3,
            f"axle_positions_m must be (axle 1, axle 2, axle 3) with axle 1 > axle 2 > 0 > "
            f"axle 3, was {self.axle_positions_m}",
        )


@dataclass(frozen=True, slots=True)
class MountingInstance:
    """Coupling constants of one IMU (drawn once per vehicle, :func:`draw_mounting_instance`).

    Parameters
    ----------
    accel_vertical_cross_axis : tuple of float, length 2
        Vertical specific force read by the x and the y accelerometer axis, fraction.
    gyro_cross_axis : tuple of float, length 2
        Roll rate and pitch rate read by the yaw-rate axis, fraction.
    gyro_g_sensitivity_radps_per_mps2 : tuple of float, length 3
        Yaw-rate error per m/s² of specific force along body x, y and z, rad/s per m/s² (the
        static 1 g on z is part of the datasheet's zero-rate offset, so z acts on ``a_z``).
    """

    accel_vertical_cross_axis: tuple[float, float] = (0.0, 0.0)
    gyro_cross_axis: tuple[float, float] = (0.0, 0.0)
    gyro_g_sensitivity_radps_per_mps2: tuple[float, float, float] = (0.0, 0.0, 0.0)


def draw_mounting_instance(
    params: MountingVibrationParams, rng: np.random.Generator
) -> MountingInstance:
    """Draw the coupling constants of one IMU (Gaussian, sigmas from ``params``)."""
    a0, a1, c0, c1, gx, gy, gz = rng.standard_normal(7).tolist()
    sa, sc = params.accel_vertical_cross_axis_sigma, params.gyro_cross_axis_sigma
    sg = params.gyro_g_sensitivity_sigma_radps_per_mps2
    return MountingInstance(
        accel_vertical_cross_axis=(sa * a0, sa * a1),
        gyro_cross_axis=(sc * c0, sc * c1),
        gyro_g_sensitivity_radps_per_mps2=(sg * gx, sg * gy, sg * gz),
    )


@dataclass(frozen=True, slots=True, eq=False)
class MountingPointVibration:
    """Road-induced motion of one body point, on the drive's time grid.

    Attributes
    ----------
    specific_force_x_mps2, specific_force_y_mps2 : numpy.ndarray, shape (n,)
        ``g·θ − h·θ̈`` and ``g·φ − h·φ̈``: what a level, perfectly aligned horizontal
        accelerometer axis reads of the vibration, m/s².
    vertical_acceleration_mps2 : numpy.ndarray, shape (n,)
        Vertical acceleration of the point, m/s².
    roll_rate_radps, pitch_rate_radps : numpy.ndarray, shape (n,)
        φ̇ (left side rising positive) and θ̇ (nose rising positive) of the point's body, rad/s.
    """

    specific_force_x_mps2: np.ndarray
    specific_force_y_mps2: np.ndarray
    vertical_acceleration_mps2: np.ndarray
    roll_rate_radps: np.ndarray
    pitch_rate_radps: np.ndarray


def station_weights(
    body: str, station_m: float, lateral_m: float, params: MountingVibrationParams
) -> np.ndarray:
    """Weights of the five series of a station on the axles' vertical motions.

    Parameters
    ----------
    body : {"front", "rear"}
        The unit the point belongs to.
    station_m : float
        Distance of the point ahead of the pivot, m (negative: behind).
    lateral_m : float
        Distance of the point left of the unit's centre line, m.
    params : MountingVibrationParams

    Returns
    -------
    numpy.ndarray, shape (5, 2, 3, 3)
        ``w[o, track, axle, k]``: series ``o`` (:data:`VIBRATION_SERIES`) is the sum over the
        left (0) and right (1) track, the three axles and ``k`` (0 displacement m, 1 velocity
        m/s, 2 acceleration m/s²) of the body's vertical motion above that axle times ``w``.
    """
    x1, x2, x3 = params.axle_positions_m
    e = np.eye(3)

    def front_at(x: float) -> np.ndarray:
        # the front unit's beam on axles 1 and 2, linear along its length
        return (x - x2) / (x1 - x2) * e[0] + (x1 - x) / (x1 - x2) * e[1]

    if body == "front":
        c = front_at(station_m)
        p = (e[0] - e[1]) / (x1 - x2)
    elif body == "rear":
        at_pivot = front_at(0.0)
        share = (station_m - x3) / (0.0 - x3)  # of the pivot's motion; the rest axle 3's
        c = share * at_pivot + (1.0 - share) * e[2]
        p = (at_pivot - e[2]) / (0.0 - x3)
    else:
        raise ParameterError(f"body must be 'front' or 'rear', was {body!r}")
    g, h, b = GRAVITY_MPS2, params.height_m, params.track_width_m
    w = np.zeros((5, 2, 3, 3))
    for r, side in enumerate((1.0, -1.0)):  # left track, right track
        w[0, r, :, 0] = 0.5 * g * p  # g·θ, θ the mean of the two tracks' slopes
        w[0, r, :, 2] = -0.5 * h * p  # −h·θ̈
        w[1, r, :, 0] = side * g * c / b  # g·φ, φ = (z_left − z_right)/b
        w[1, r, :, 2] = -side * h * c / b  # −h·φ̈
        w[2, r, :, 2] = 0.5 * c + lateral_m * side * c / b  # heave, and roll at the offset
        w[3, r, :, 1] = side * c / b  # φ̇
        w[4, r, :, 1] = 0.5 * p  # θ̇
    return w


def quarter_car_state_space(
    quarter_car: QuarterCarParameters, fs_hz: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bilinear discretisation of the quarter-car with body displacement, velocity and
    acceleration as outputs.

    State (continuous) ``[z_s, ż_s, z_u, ż_u]``, input the road elevation under the tyre.

    Returns
    -------
    (ad, bd, cd, dd, static) : tuple of numpy.ndarray
        ``x[k+1] = ad @ x[k] + bd·u[k]``, ``y[k] = cd @ x[k] + dd·u[k]`` with y = (z_s m,
        ż_s m/s, z̈_s m/s²); shapes (4, 4), (4,), (3, 4), (3,); ``static`` (4,) is the state per
        metre of a constant elevation (the filter's static start).
    """
    q = quarter_car
    ms, mu = q.sprung_mass_kg, q.unsprung_mass_kg
    ks, cs, kt = (
        q.suspension_stiffness_n_per_m,
        q.suspension_damping_n_s_per_m,
        q.tyre_stiffness_n_per_m,
    )
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-ks / ms, -cs / ms, ks / ms, cs / ms],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu],
        ]
    )
    b = np.array([[0.0], [0.0], [0.0], [kt / mu]])
    c = np.vstack((np.eye(4)[:2], a[1]))
    # the bilinear (Tustin) transform of the state-space form, as scipy.signal.cont2discrete
    # forms it (without its overhead): with M = I − A·dt/2, Ad = M⁻¹(I + A·dt/2), Bd = M⁻¹B·dt,
    # Cd = C·M⁻¹ and Dd = C·Bd/2 (D = 0)
    dt = 1.0 / fs_hz
    m = np.eye(4) - 0.5 * dt * a
    ad = np.linalg.solve(m, np.eye(4) + 0.5 * dt * a)
    bd = np.linalg.solve(m, dt * b)[:, 0]
    cd = np.linalg.solve(m.T, c.T).T
    dd = 0.5 * (c @ bd)
    static = np.linalg.solve(np.eye(4) - ad, bd)
    return (
        np.ascontiguousarray(ad),
        np.ascontiguousarray(bd),
        np.ascontiguousarray(cd),
        np.ascontiguousarray(dd),
        static,
    )


def mounting_point_vibration(
    tracks: RoadTracks,
    fs_hz: float,
    stations: list[tuple[str, float, float]],
    quarter_car: QuarterCarParameters,
    params: MountingVibrationParams | None = None,
) -> list[MountingPointVibration]:
    """Road-induced motion of body points from the tracks of one drive (module docstring).

    Parameters
    ----------
    tracks : RoadTracks
        The drive's tracks and distance (``road.joint_road_vibration(...).tracks``); the
        distance is sampled uniformly at ``fs_hz``.
    fs_hz : float
        Sample rate of the drive, Hz (> 0); the quarter-cars step at about
        ``params.model_rate_hz`` and the series come out at ``fs_hz``.
    stations : list of (body, station_m, lateral_m)
        The points: ``"front"`` or ``"rear"``, distance ahead of the pivot (m), distance left of
        the centre line (m).
    quarter_car : QuarterCarParameters
        The road model's wheel station (``RoadTransferParameters.quarter_car``).
    params : MountingVibrationParams, optional

    Returns
    -------
    list of MountingPointVibration
        One per station, each series of shape (n,) (rows of one C-ordered block).
    """
    params = MountingVibrationParams() if params is None else params
    weights = np.concatenate([station_weights(*s, params) for s in stations])
    out = _station_series(tracks, fs_hz, weights.reshape(weights.shape[0], -1), quarter_car, params)
    k = len(VIBRATION_SERIES)
    return [MountingPointVibration(*out[i * k : (i + 1) * k]) for i in range(len(stations))]


def imu_vibration_series(
    tracks: RoadTracks,
    fs_hz: float,
    stations: list[tuple[str, float, float]],
    instances: list[MountingInstance],
    quarter_car: QuarterCarParameters,
    params: MountingVibrationParams | None = None,
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """What each IMU's sensing axes read of its station's road vibration, in one pass.

    The physical series of :func:`mounting_point_vibration` combined with each IMU's coupling
    constants inside the compiled pass (only three series per IMU are stored):

    * accelerometer x: ``f_x + c_x·a_z``; accelerometer y: ``f_y + c_y·a_z`` (m/s²);
    * gyro: ``G_x f_x + G_y f_y + G_z a_z + c_p φ̇ + c_q θ̇`` (rad/s), the vibration's share of
      :func:`gyro_vibration_radps` (the g-sensitivity to the rigid-body acceleration is added
      by the caller, who has that acceleration).

    Parameters
    ----------
    tracks, fs_hz, stations, quarter_car, params
        As in :func:`mounting_point_vibration`.
    instances : list of MountingInstance
        One per station.

    Returns
    -------
    list of (acc_x, acc_y, gyro) numpy.ndarray, each shape (n,)
    """
    params = MountingVibrationParams() if params is None else params
    if len(instances) != len(stations):
        raise ParameterError(
            f"need one MountingInstance per station, got {len(instances)} for {len(stations)}"
        )
    blocks = []
    for station, inst in zip(stations, instances, strict=True):
        phys = station_weights(*station, params).reshape(len(VIBRATION_SERIES), -1)
        cx, cy = inst.accel_vertical_cross_axis
        gx, gy, gz = inst.gyro_g_sensitivity_radps_per_mps2
        cp, cq = inst.gyro_cross_axis
        # rows: accelerometer x, accelerometer y, gyro; columns: VIBRATION_SERIES
        couple = np.array(
            [[1.0, 0.0, cx, 0.0, 0.0], [0.0, 1.0, cy, 0.0, 0.0], [gx, gy, gz, cp, cq]]
        )
        blocks.append(couple @ phys)
    out = _station_series(tracks, fs_hz, np.concatenate(blocks), quarter_car, params)
    return [(out[3 * i], out[3 * i + 1], out[3 * i + 2]) for i in range(len(stations))]


def imu_vibration_by_package(
    tracks: RoadTracks,
    fs_hz: float,
    layout,
    vehicle,
    quarter_car: QuarterCarParameters,
    params: MountingVibrationParams | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """:func:`imu_vibration_series` of every IMU of a layout, at its own point.

    Parameters
    ----------
    tracks, fs_hz, quarter_car, params
        As in :func:`imu_vibration_series`.
    layout : articulation.layout.Layout
        The IMUs are its components of ``sensor_kind`` ``"imu"``; each one's station is its
        point's distance from the pivot in its body's frame.
    vehicle : VehicleSensors
        ``vehicle.by_sensor[imu_id].mounting``: the coupling constants.

    Returns
    -------
    dict of str to (acc_x, acc_y, gyro)
        IMU id -> its three series, each shape (n,).
    """
    imus = [c for c in layout.components if c.kind == "sensor" and c.sensor_kind == "imu"]
    if not imus:
        return {}
    stations = [
        (c.body, c.point_m[0] - layout.geometry.pivot_m(c.body)[0], c.point_m[1]) for c in imus
    ]
    mountings = [vehicle.by_sensor[c.id].mounting for c in imus]
    series = imu_vibration_series(tracks, fs_hz, stations, mountings, quarter_car, params)
    return {c.id: s for c, s in zip(imus, series, strict=True)}


def gyro_rigid_body_radps(
    instance: MountingInstance, series: list[np.ndarray], weights: np.ndarray
) -> np.ndarray | float:
    """The g-sensitivity's share of the yaw rate from the point's rigid-body specific force.

    Parameters
    ----------
    instance : MountingInstance
    series : list of numpy.ndarray, each shape (n,)
        Truth series of the point's rigid-body acceleration (vehicle-model spec [E14.1]).
    weights : numpy.ndarray, shape (2, len(series))
        Their weights on body x (row 0) and y (row 1), as
        :func:`~articulation.simulator.sensors.measure_accelerometer_from_series` takes them.

    Returns
    -------
    numpy.ndarray, shape (n,), or 0.0 when the instance has no g-sensitivity
        ``G_x·a_x + G_y·a_y``, rad/s.
    """
    gx, gy, _ = instance.gyro_g_sensitivity_radps_per_mps2
    # one coefficient per series (the two axes' weights combined): one pass each, in place
    coef = gx * np.asarray(weights[0], dtype=float) + gy * np.asarray(weights[1], dtype=float)
    out: np.ndarray | float = 0.0
    scratch = None
    for c, v in zip(coef.tolist(), series, strict=True):
        if c == 0.0:
            continue
        if isinstance(out, float):
            out = c * v
            scratch = np.empty_like(out)
        else:
            np.multiply(v, c, out=scratch)
            out += scratch
    return out


def _station_series(
    tracks: RoadTracks,
    fs_hz: float,
    weights: np.ndarray,
    quarter_car: QuarterCarParameters,
    params: MountingVibrationParams,
) -> np.ndarray:
    """``weights (n_out, 18) @ y`` per sample, y the (track, axle, kind) motions: (n_out, n)."""
    if not (math.isfinite(fs_hz) and fs_hz > 0.0):
        raise ParameterError(f"fs_hz must be positive, was {fs_hz}")
    distance = np.ascontiguousarray(tracks.distance_m, dtype=np.float64)
    elevation = np.ascontiguousarray(tracks.elevation_m, dtype=np.float64)
    grid = np.asarray(tracks.grid_m, dtype=np.float64)
    if distance.ndim != 1 or distance.size < 2 or elevation.shape != (2, grid.size):
        raise DimensionError(
            f"tracks need distance (n >= 2,) and elevation (2, m) on grid (m,); had "
            f"{distance.shape}, {elevation.shape}, {grid.shape}"
        )
    if grid.size < 2:
        raise DimensionError(f"the tracks' grid needs >= 2 points, had {grid.size}")
    step = max(1, int(round(fs_hz / params.model_rate_hz)))
    out = np.empty((weights.shape[0], distance.size))
    _axle_responses(
        distance,
        step,
        np.asarray(params.axle_positions_m, dtype=np.float64),
        float(grid[0]),
        (grid.size - 1) / float(grid[-1] - grid[0]),
        elevation,
        *quarter_car_state_space(quarter_car, fs_hz / step),
        np.ascontiguousarray(weights, dtype=np.float64),
        out,
    )
    return out


@njit(cache=True)
def _elevation(elevation, r, x, g0, inv_dx):
    # Linear interpolation on the uniform grid g0 + j / inv_dx of the periodic track (the
    # spectral synthesis repeats every m points): an axle beyond the grid's ends (axle 1 runs
    # ahead of the road model's axles) reads the track's periodic continuation.
    m = elevation.shape[1]
    q = (x - g0) * inv_dx
    j = math.floor(q)
    frac = q - j
    if 0 <= j < m - 1:  # inside the grid: no wrap (the modulo is slow)
        return elevation[r, j] + (elevation[r, j + 1] - elevation[r, j]) * frac
    j0 = j % m
    j1 = (j0 + 1) % m
    return elevation[r, j0] + (elevation[r, j1] - elevation[r, j0]) * frac


@njit(cache=True)
def _axle_responses(distance, step, offsets, g0, inv_dx, elevation, ad, bd, cd, dd, static, w, out):
    # One pass over the drive: every (track, axle) quarter-car steps at every `step`-th sample
    # (state in a row of `state`), its outputs (displacement, velocity, acceleration) go to
    # y[(r * n_axles + a) * 3 + k], each output series is a dense weighted sum of y (a handful
    # of rows), and the samples between two steps are interpolated linearly (after the last
    # step, held).
    n = distance.shape[0]
    n_axles = offsets.shape[0]
    n_out, ny = w.shape
    state = np.empty((2 * n_axles, 4))
    y = np.empty(ny)
    prev = np.empty(n_out)
    cur = np.empty(n_out)
    for r in range(2):
        for a in range(n_axles):
            u = _elevation(elevation, r, distance[0] + offsets[a], g0, inv_dx)
            for s in range(4):
                state[r * n_axles + a, s] = static[s] * u
    last = (n - 1) // step
    for k in range(last + 1):
        i = k * step
        d = distance[i]
        for r in range(2):
            for a in range(n_axles):
                u = _elevation(elevation, r, d + offsets[a], g0, inv_dx)
                ra = r * n_axles + a
                x0, x1, x2, x3 = state[ra, 0], state[ra, 1], state[ra, 2], state[ra, 3]
                b = ra * 3
                y[b] = cd[0, 0] * x0 + cd[0, 1] * x1 + cd[0, 2] * x2 + cd[0, 3] * x3 + dd[0] * u
                y[b + 1] = cd[1, 0] * x0 + cd[1, 1] * x1 + cd[1, 2] * x2 + cd[1, 3] * x3 + dd[1] * u
                y[b + 2] = cd[2, 0] * x0 + cd[2, 1] * x1 + cd[2, 2] * x2 + cd[2, 3] * x3 + dd[2] * u
                state[ra, 0] = (
                    ad[0, 0] * x0 + ad[0, 1] * x1 + ad[0, 2] * x2 + ad[0, 3] * x3 + bd[0] * u
                )
                state[ra, 1] = (
                    ad[1, 0] * x0 + ad[1, 1] * x1 + ad[1, 2] * x2 + ad[1, 3] * x3 + bd[1] * u
                )
                state[ra, 2] = (
                    ad[2, 0] * x0 + ad[2, 1] * x1 + ad[2, 2] * x2 + ad[2, 3] * x3 + bd[2] * u
                )
                state[ra, 3] = (
                    ad[3, 0] * x0 + ad[3, 1] * x1 + ad[3, 2] * x2 + ad[3, 3] * x3 + bd[3] * u
                )
        for o in range(n_out):
            acc = 0.0
            for q in range(ny):
                acc += w[o, q] * y[q]
            cur[o] = acc
        if k == 0:
            for o in range(n_out):
                out[o, 0] = cur[o]
        else:
            for j in range(1, step + 1):
                f = j / step
                for o in range(n_out):
                    out[o, i - step + j] = prev[o] + (cur[o] - prev[o]) * f
        for o in range(n_out):
            prev[o] = cur[o]
    for i in range(last * step + 1, n):
        for o in range(n_out):
            out[o, i] = prev[o]


def gyro_vibration_radps(
    vibration: MountingPointVibration | None,
    instance: MountingInstance,
    rigid_x_mps2: np.ndarray,
    rigid_y_mps2: np.ndarray,
) -> np.ndarray:
    """What the yaw-rate axis adds to the true yaw rate from accelerations and body rates.

    ``Δω = G_x (a_x + f_x) + G_y (a_y + f_y) + G_z a_z + c_p φ̇ + c_q θ̇``: the g-sensitivity
    acts on the whole specific force (the rigid-body acceleration of the point from the planar
    model, ``rigid_*``, plus the vibration), the cross-axis terms on the body's roll and pitch
    rates.

    Parameters
    ----------
    vibration : MountingPointVibration or None
        The point's road vibration; None: a smooth road.
    instance : MountingInstance
    rigid_x_mps2, rigid_y_mps2 : numpy.ndarray, shape (n,)
        Rigid-body specific force of the point along body x and y, m/s², on the same grid.

    Returns
    -------
    numpy.ndarray, shape (n,)
        rad/s.
    """
    gx, gy, gz = instance.gyro_g_sensitivity_radps_per_mps2
    out = gx * rigid_x_mps2 + gy * rigid_y_mps2
    if vibration is not None:
        cp, cq = instance.gyro_cross_axis
        out += gx * vibration.specific_force_x_mps2
        out += gy * vibration.specific_force_y_mps2
        out += gz * vibration.vertical_acceleration_mps2
        out += cp * vibration.roll_rate_radps
        out += cq * vibration.pitch_rate_radps
    return out
