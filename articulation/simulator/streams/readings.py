"""What each sensor reads: the true signal of every channel of the layout from the run and the
members' response, sampled at the channel's rate and passed through its sensor model
(:mod:`articulation.simulator.sensors`, paper section 4).

What each accelerometer reads (vehicle-model spec [E14.1], joint-mechanics convention): the
rigid-body acceleration of its own body point in its own body frame, plus the road base
acceleration of its member (side A and side B alike), plus the member's relative acceleration
``ẍ`` on side B only. The member quantities are along the member's axes in the rear-unit frame
F2; a package on the front body (the bearing's and the bumpers' side A) sees them rotated by
``R(γ)ᵀ`` into F1 (spec 2.1). So for the metalastiks and the mounts (both sides on the rear body at
one point) ``B − A = ẍ`` exactly, and for the bearing ``B − R(γ)·A = ẍ``; the sensors add only
their errors. The IMUs read the rigid-body motion of their points; with the option
``mounting_vibration`` also the road vibration of their mounting points
(``sensors.mounting_vibration``: the same road tracks under the three axles; the planar model
has no vertical dynamics of its own) and their coupling to it. With the option ``thermal_day``
every sensor with a temperature coefficient (also the angle sensor and the pressure
transmitters) drifts with its package temperature over the day; without it only the MEMS
packages do (their own warm-up).
"""

from __future__ import annotations

from collections.abc import Collection
from concurrent.futures import ThreadPoolExecutor
from typing import Any, cast

import numpy as np

from articulation.errors import ParameterError
from articulation.layout import (
    ANGLE_ALIGNMENT_ID,
    ANGLE_ALIGNMENT_ON_ID,
    ANGLE_PRIMARY_ID,
    imu_channel_id,
)
from articulation.simulator import sensors as sn
from articulation.simulator.road import QuarterCarParameters, RoadTracks
from articulation.simulator.streams.run import _Run


def _temperature(pkg: str, true_temp, t_temp) -> sn.TemperatureTrace | None:
    return sn.TemperatureTrace(t_temp, true_temp[pkg]) if pkg in true_temp else None


def _sample(
    run: _Run, truth: np.ndarray, t: np.ndarray, latency_s: float = 0.0, skew_s: float = 0.0
) -> np.ndarray:
    if latency_s == 0.0 and skew_s == 0.0 and t is run.channel_times(run.fs_hz):
        # the channel's stamps are the run's own grid: its samples are the truth itself
        return truth[: t.shape[0]]
    return sn.sample_at_channel_times(truth, 0.0, run.fs_hz, t, latency_s=latency_s, skew_s=skew_s)


def _accelerometers(
    run,
    layout,
    response,
    base,
    vehicle,
    model,
    true_temp,
    t_temp,
    t_end,
    channel_rng,
    self_test,
    readings,
    clock,
    threads: int,
    wanted: Collection[str] | None = None,
) -> None:
    """Every MEMS accelerometer package on a member: its truth terms, then sampling and the
    error model in one compiled pass (:func:`sensors.measure_accelerometer_from_series`).

    The packages are independent (each has its own generator and output), so with
    ``threads`` > 1 their compiled passes run side by side; the readings are the same. With
    ``wanted`` only the packages with a wanted channel run (all their channels are read)."""
    jobs = []  # (channels, values to produce, positional and keyword arguments) per package
    for member in layout.components:
        if member.id not in response:
            continue
        rel = response[member.id].acceleration_mps2
        member_base = None if base is None else base[member.id]
        for side in member.sides:
            chans = [
                c
                for c in layout.channels
                if c.member == member.id and c.side == side and c.kind == "acceleration"
            ]
            if wanted is not None and not any(c.id in wanted for c in chans):
                continue
            pkg = chans[0].sensor
            comp = layout.component(pkg)
            axes = [member.axes.index(c.axis) for c in chans]
            series, weights, products = _package_terms(
                run, comp, member_base, None if side == member.sides[0] else rel, axes
            )
            t = run.channel_times(chans[0].rate_hz)
            args = (
                series,
                weights,
                0.0,
                run.fs_hz,
                t,
                model(chans[0].noise_model),
                vehicle.by_sensor[pkg],
                channel_rng[chans[0].id],
            )
            kwargs = {
                "temperature_degc": _temperature(pkg, true_temp, t_temp),
                "self_test": self_test,
                "fs_hz": chans[0].rate_hz,
                "products": products,
            }
            jobs.append((chans, t.shape[0] * len(chans), args, kwargs))
    clock.lap("accelerometer_truth")

    def measure(i):
        _, _, args, kwargs = jobs[i]
        return sn.measure_accelerometer_from_series(*args, **kwargs)

    if threads > 1:
        # the largest packages first, so that the threads end together
        order = sorted(range(len(jobs)), key=lambda i: -jobs[i][1])
        with ThreadPoolExecutor(max_workers=threads) as pool:
            done = dict(zip(order, pool.map(measure, order), strict=True))
    else:
        done = {i: measure(i) for i in range(len(jobs))}
    for i, (chans, _, _, _) in enumerate(jobs):
        for j, c in enumerate(chans):
            readings[c.id] = done[i][:, j]  # a column view: no copy
    clock.lap("accelerometer_model")


def _package_terms(
    run: _Run, comp, base_f2: np.ndarray | None, rel_f2: np.ndarray | None, axes: list[int]
):
    """True specific force of a package along its sensing axes, as weighted truth series.

    The rigid-body acceleration of the package's point in its body frame ([E14.1]), plus the
    member's road base acceleration, plus (side B: ``rel_f2`` given) the member's ẍ. The
    member terms are along the member axes of F2; a front-body package reads the base rotated
    by R(γ)ᵀ (spec 2.1): F2 (e_x, e_y) reads (c·e_x + s·e_y, c·e_y − s·e_x) in F1. The terms
    are in the order the sum is formed: rigid body, base (rear body), ẍ, then the rotated
    base's products (front body). Returns ``(series, weights, products)`` for
    :func:`sensors.measure_accelerometer_from_series` (at most 8 series).
    """
    x_m, y_m = cast(tuple[float, float], comp.point_m)  # a member: a spatial component
    series, w = run.rigid_body_terms(comp.body, x_m, y_m, axes)
    blocks = [w]
    products: list[tuple[int, int]] = []
    product_weights: list[list[float]] = []
    k = len(axes)
    if base_f2 is not None:
        if comp.body == "rear":
            used = sorted(set(axes))
            series += [base_f2[:, a] for a in used]
            blocks.append(np.array([[1.0 if a == b else 0.0 for b in used] for a in axes]))
        else:
            # per sensing axis: x reads c·e_x (+ s·e_y), y reads −s·e_x (+ c·e_y); the
            # products are formed inside the sensor kernel (cos γ or sin γ first)
            trig = {"cos": len(series), "sin": len(series) + 1}
            series += [run.cos_g, run.sin_g]
            comps = {"ex": len(series)}
            series.append(base_f2[:, 0])
            if base_f2.shape[1] == 2:
                comps["ey"] = len(series)
                series.append(base_f2[:, 1])
            blocks.append(np.zeros((k, 2 + len(comps))))  # factors only, no terms of their own
            for r, a in enumerate(axes):
                pairs = [("cos" if a == 0 else "sin", "ex", 1.0 if a == 0 else -1.0)]
                if "ey" in comps:
                    pairs.append(("sin" if a == 0 else "cos", "ey", 1.0))
                for fn, e, sign in pairs:
                    products.append((trig[fn], comps[e]))
                    product_weights.append([sign if q == r else 0.0 for q in range(k)])
    if rel_f2 is not None:
        used = sorted(set(axes))
        series += [rel_f2[:, a] for a in used]
        blocks.append(np.array([[1.0 if a == b else 0.0 for b in used] for a in axes]))
    weights = np.hstack(blocks)
    if products:
        weights = np.hstack((weights, np.array(product_weights).T))
    return series, weights, products


def _imus(
    run,
    layout,
    vehicle,
    model,
    true_temp,
    t_temp,
    t_end,
    channel_rng,
    readings,
    wanted=None,
    *,
    mounting: bool = False,
    tracks: RoadTracks | None = None,
    quarter_car: QuarterCarParameters | None = None,
) -> None:
    """Yaw-rate gyro and horizontal accelerometer of each unit's IMU (with ``wanted``: the
    gyros and accelerometers with a wanted channel): the rigid-body motion of its point
    ([E14.1]); with ``mounting`` also the IMU's coupling to it and, on a road (``tracks`` and
    ``quarter_car`` given), its mounting point's vibration (``sensors.mounting_vibration``)."""
    gyro_p, acc_p = model("imu_gyro"), model("imu_accel")
    vibration: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    if mounting and tracks is not None and quarter_car is not None:
        quantities = ("gyro_z", "acc_x", "acc_y")
        imu_ids = [imu_channel_id(b, q) for b in ("front", "rear") for q in quantities]
        if wanted is None or any(cid in wanted for cid in imu_ids):
            vibration = sn.imu_vibration_by_package(
                tracks, run.fs_hz, layout, vehicle, quarter_car, model("imu_mounting")
            )
    for body, omega in (("front", "omega1"), ("rear", "omega2")):
        pkg = f"imu_{body}"
        if not layout.has_component(pkg):
            continue
        comp = layout.component(pkg)
        inst = vehicle.by_sensor[pkg]
        temp = _temperature(pkg, true_temp, t_temp)
        series, weights = run.rigid_body_terms(body, *comp.point_m, [0, 1])
        vib = vibration.get(pkg)
        gyro = layout.channel(imu_channel_id(body, "gyro_z"))
        if wanted is None or gyro.id in wanted:
            t = run.channel_times(gyro.rate_hz)
            rate = run[omega]
            if mounting:
                rate = rate + sn.gyro_rigid_body_radps(inst.mounting, series, weights)  # a copy
                if vib is not None:
                    rate += vib[2]
            w = _sample(run, rate, t, gyro_p.latency_s, inst.gyro.skew_s)
            readings[gyro.id] = sn.measure_gyro(
                w,
                t,
                gyro_p,
                inst.gyro,
                channel_rng[gyro.id],
                temperature_degc=temp,
                fs_hz=gyro.rate_hz,
            )
        cx = layout.channel(imu_channel_id(body, "acc_x"))
        cy = layout.channel(imu_channel_id(body, "acc_y"))
        if wanted is not None and cx.id not in wanted and cy.id not in wanted:
            continue
        t = run.channel_times(cx.rate_hz)
        if vib is not None:  # the mounting point's vibration as read along x and y
            series = [*series, vib[0], vib[1]]
            weights = np.hstack((weights, np.eye(2)))
        y = sn.measure_accelerometer_from_series(
            series,
            weights,
            0.0,
            run.fs_hz,
            t,
            acc_p,
            inst.accel,
            channel_rng[cx.id],
            temperature_degc=temp,
            fs_hz=cx.rate_hz,
        )
        readings[cx.id] = y[:, 0]
        readings[cy.id] = y[:, 1]


_PRESSURE_STATE = {"left": ("p_L1", "p_L2"), "right": ("p_P1", "p_P2")}


def _other_channels(
    run, layout, vehicle, model, true_temp, t_temp, t_end, channel_rng, readings, wanted=None
) -> dict[str, np.ndarray]:
    """Angle, alignment events, pressures, steering, speed, temperatures, set points (with
    ``wanted``: those wanted).

    Returns the event timestamps (s) of each event channel: the alignment switch's entry events
    (``angle.alignment``) and its level reports (``angle.alignment_on``), from one pass of the
    switch over the truth."""
    events: dict[str, np.ndarray] = {}
    command = run.setpoint_command_pa
    for ch in layout.channels:
        if ch.kind in ("acceleration", "angular_rate"):
            continue
        if wanted is not None and ch.id not in wanted:
            continue
        rng = channel_rng[ch.id]
        p = model(ch.noise_model)
        inst: Any = vehicle.by_sensor.get(ch.sensor) if ch.sensor is not None else None
        # None for a sensor without a package temperature (no thermal day: angle, pressure)
        temp = None if ch.sensor is None else _temperature(ch.sensor, true_temp, t_temp)
        if ch.is_event:
            if ch.id not in events:
                edges, on = sn.measure_alignment_with_level(run["gamma"], run.t_s, p, inst)
                events[ANGLE_ALIGNMENT_ID] = edges[edges < t_end]
                events[ANGLE_ALIGNMENT_ON_ID] = on[on < t_end]
            continue
        t = run.channel_times(ch.rate_hz)
        if ch.kind == "angle" and ch.id == ANGLE_PRIMARY_ID:
            g = _sample(run, run["gamma"], t, p.latency_s)
            readings[ch.id] = sn.measure_angle(g, t, p, inst, rng, temperature_degc=temp)
        elif ch.kind == "pressure":
            side, k = ch.id.split(".")[1], int(ch.id[-1])
            state = _PRESSURE_STATE[side][k - 1]
            readings[ch.id] = sn.measure_pressure(
                _sample(run, run[state], t),
                t,
                p,
                inst,
                rng,
                temperature_degc=temp,
                fs_hz=ch.rate_hz,
            )
        elif ch.kind == "angle":  # steering-wheel angle
            d = _sample(run, run["steering_wheel_angle"], t, p.latency_s)
            readings[ch.id] = sn.measure_steering_angle(d, t, p, inst, rng)
        elif ch.kind == "speed":
            readings[ch.id] = sn.measure_speed(
                _sample(run, run["u"], t, p.latency_s), t, p, inst, rng
            )
        elif ch.kind == "temperature":
            temp = np.interp(t, t_temp, true_temp[ch.sensor])
            readings[ch.id] = sn.measure_temperature(temp, t, p, rng)
        elif ch.kind == "setpoint":
            # the command is held between controller updates: zero-order hold, no interpolation
            idx = np.minimum(np.floor(t * run.fs_hz + 1e-6).astype(np.intp), run.n - 1)
            readings[ch.id] = sn.measure_setpoint(command[idx], t, p)
        else:
            raise ParameterError(f"no stream model for channel {ch.id!r} of kind {ch.kind!r}")
    return events
