"""What every stream set of one vehicle run shares: :class:`RunProducts` and
:func:`run_products`.

The vehicle run's columns, the road's base vibration (and, with the option
``mounting_vibration``, its wheel tracks), the joint members' loads and local mechanics, the
vehicle's sensor constants and package temperatures (with ``thermal_day``: of every sensor with
a tempco over the day), and one seed per channel for the run's noise. A campaign's cases on
one route differ only in their faults; valve faults act in the vehicle run, member faults in
their member's mechanics, sensor faults on their channels' readings. So the cases of a
vehicle can share these products and regenerate only what their faults touch
(:func:`~articulation.simulator.streams.faulted.faulted_streams`), bit for bit the streams of a
run generated from scratch.

Randomness: ``rng`` is split with ``Generator.spawn`` into one child for the road and one per
channel of the layout, in layout order (the accelerometer package's noise comes from its first
channel's child; a channel's sensor faults from a child spawned from its own). The products keep
each channel child's :class:`numpy.random.SeedSequence` unused, so every generation of a channel
starts from the same state: a subset of channels, or one channel regenerated under a fault,
draws what the full generation draws.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import cast

import numpy as np

from articulation.errors import ParameterError
from articulation.layout import Layout, default_layout
from articulation.simulator import sensors as sn
from articulation.simulator.faults import Fault
from articulation.simulator.inputs import Profile
from articulation.simulator.joint_mechanics import (
    MEMBER_IDS,
    JointMechanics,
    MemberParameters,
    MemberResponse,
    default_bumper_geometry,
    member_loads_from_result,
    member_parameters_from_layout,
)
from articulation.simulator.parameters import BusModel
from articulation.simulator.results import SimulationResult
from articulation.simulator.road import (
    RoadTracks,
    joint_road_vibration,
    member_base_accelerations,
)
from articulation.simulator.streams.geometry import _geometry_from_meta
from articulation.simulator.streams.options import StreamOptions
from articulation.simulator.streams.run import _Run

# the fault kinds that act on the joint members' mechanics
_MECHANICAL_KINDS = frozenset({"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear"})
# the sensor kinds with a package warm-up of their own when the streams have no thermal day
_MEMS_KINDS = frozenset({"accelerometer", "imu"})


@dataclass(frozen=True, slots=True)
class VehicleDrive:
    """How the bus is driven (everything but the faults): a drive's vehicle run.

    The arguments of :func:`~.generation.simulate_streams` that reach the
    :class:`~articulation.simulator.simulation.Simulator`."""

    model: BusModel
    steer: Profile
    speed: Profile
    duration_s: float
    strategy: str
    integrator: str
    meta: dict | None
    simulator_kwargs: dict

    def _simulator(self, faults: tuple[Fault, ...]):
        from articulation.simulator.simulation import REFERENCE_DT_S, Simulator

        return Simulator(
            self.model,
            self.steer,
            self.speed,
            self.strategy,
            faults=faults,
            dt_s=REFERENCE_DT_S if self.integrator == "rk4" else 1e-3,
            output_dt_s=1e-3,
            integrator=self.integrator,
            meta=self.meta,
            **self.simulator_kwargs,
        )

    def run(self, faults: tuple[Fault, ...], timings: dict | None = None) -> SimulationResult:
        """The vehicle run under ``faults`` (the valve faults act in it); ``timings`` gets
        ``"simulation"`` (CPU s)."""
        t0 = time.process_time()
        sim = self._simulator(faults)
        sim.run_until(self.duration_s)
        result = sim.result()
        if timings is not None:
            timings["simulation"] = time.process_time() - t0
        return result

    def run_meta(self, faults: tuple[Fault, ...]) -> dict:
        """The meta of the vehicle run under ``faults`` (the simulator records every fault,
        also those that do not act in the run), without running it."""
        return dict(self._simulator(faults).meta)


@dataclass(frozen=True, slots=True, eq=False)
class RunProducts:
    """The products every stream set of one vehicle run shares.

    Attributes
    ----------
    run : _Run
        The run's columns on its uniform grid (private type of :mod:`.run`).
    layout : Layout
    options : StreamOptions
    params : dict of str to MemberParameters
        The joint members' parameters.
    severity : dict of str to numpy.ndarray
        Summed severity per member of the mechanical faults the response was computed with
        (each shape (n,) on the run's grid, the member's wear-mode unit); members without a
        non-zero fault are absent (empty for a nominal run).
    response : dict of str to MemberResponse
        Every member's local mechanics under ``severity``.
    base : dict of str to numpy.ndarray, or None
        Road base acceleration per member, shape (n, n_axes), m/s²; None on a smooth road.
    tracks : RoadTracks or None
        The road's wheel tracks the IMUs' mounting points ride (``options.mounting_vibration``
        on a road); None otherwise.
    vehicle : sensors.VehicleSensors
        The vehicle's drawn sensor constants.
    t_temp_s : numpy.ndarray
        Grid of the true package temperatures, s (1 Hz).
    true_temp_degc : dict of str to numpy.ndarray
        True temperature on ``t_temp_s``, °C: of each MEMS package (its warm-up), or with
        ``options.thermal_day`` of every sensor with a tempco (its location over the day).
    day : sensors.ThermalDay or None
        The drawn day (``options.thermal_day``); None without one.
    channel_seeds : dict of str to numpy.random.SeedSequence
        The unused seed of each channel's child generator, in layout order.
    bit_generator : type
        The bit generator of ``rng`` (its children are of the same type).
    drive : VehicleDrive or None
        How the vehicle was driven, and ``root_seed`` the seed of the ``rng`` as it was passed
        (both set by :func:`~.generation.simulate_products`, so that a valve fault can be
        driven afresh); None for products of a given result.
    root_seed : numpy.random.SeedSequence or None

    Notes
    -----
    A 10-minute run's products hold about 330 MB (run columns, the members' x, v, a and the
    road); the stream sets derived from them share their arrays, so no consumer may write into
    them.
    """

    run: _Run
    layout: Layout
    options: StreamOptions
    params: dict[str, MemberParameters]
    severity: dict[str, np.ndarray]
    response: dict[str, MemberResponse]
    base: dict[str, np.ndarray] | None
    tracks: RoadTracks | None
    vehicle: sn.VehicleSensors
    t_temp_s: np.ndarray
    true_temp_degc: dict[str, np.ndarray]
    day: sn.ThermalDay | None
    channel_seeds: dict[str, np.random.SeedSequence]
    bit_generator: type
    drive: VehicleDrive | None = None
    root_seed: np.random.SeedSequence | None = None

    @property
    def t_end_s(self) -> float:
        """End of the record, s (the last sample of the run's grid)."""
        return float(self.run.t_s[-1])

    def channel_generators(self) -> dict[str, np.random.Generator]:
        """A fresh generator per channel, in the state the run's ``rng`` spawned it."""
        return {cid: self._fresh(ss) for cid, ss in self.channel_seeds.items()}

    def fault_generator(self, channel_id: str) -> np.random.Generator:
        """The generator of a channel's sensor faults (the first child of its own seed)."""
        return self._fresh(self.channel_seeds[channel_id]).spawn(1)[0]

    def model(self, key: str):
        """The sensor model of a noise-model key (``options.sensor_params`` over defaults)."""
        overrides = self.options.sensor_params or {}
        return overrides[key] if key in overrides else sn.default_sensor_params(key)

    def root_generator(self) -> np.random.Generator:
        """A generator in the state the run's ``rng`` was passed in (for a drive from scratch)."""
        if self.root_seed is None:
            raise ParameterError("products of a given result do not know the run's generator")
        return self._fresh(self.root_seed)

    def _fresh(self, ss: np.random.SeedSequence) -> np.random.Generator:
        copy = np.random.SeedSequence(
            ss.entropy,
            spawn_key=ss.spawn_key,
            pool_size=ss.pool_size,
            n_children_spawned=ss.n_children_spawned,
        )
        return np.random.Generator(self.bit_generator(copy))


def member_severities(
    faults: Iterable[Fault], t_s: np.ndarray, params: Mapping[str, MemberParameters]
) -> dict[str, np.ndarray]:
    """Summed severity per member from its mechanical faults, on the run's grid.

    Members whose faults are zero everywhere are left out, so that a zero-severity fault leaves
    the mechanics bit-identical to no fault."""
    out: dict[str, np.ndarray] = {}
    for f in faults:
        kind = f.kind.value
        if kind not in _MECHANICAL_KINDS:
            continue
        sev = f.severity_at(t_s)
        if not np.any(sev != 0.0):
            continue
        member = cast(str, f.target)  # Fault has filled it in
        out[member] = out[member] + sev if member in out else sev
    for member, sev in out.items():
        p = params[member]
        if p.wear_mode == "stiffness_loss":
            np.clip(sev, 0.0, 1.0, out=sev)
        elif p.wear_mode == "lost_thickness":  # summed faults cannot wear through the block
            limit = default_bumper_geometry(member).block_thickness_m
            np.clip(sev, 0.0, limit * (1.0 - 1e-6), out=sev)
    return out


def member_mechanics(
    run: _Run,
    layout: Layout,
    params: Mapping[str, MemberParameters],
    severity: Mapping[str, np.ndarray],
    base: Mapping[str, np.ndarray] | None,
    members: Iterable[str] = MEMBER_IDS,
    clock: _Clock | None = None,
) -> dict[str, MemberResponse]:
    """The local mechanics of ``members`` under ``severity`` (a static start at t = 0).

    Each member's response depends only on its own load, severity and base: the loads are one
    elementwise pass over the run, and the members whose block is linear run side by side in
    one kernel with the arithmetic of their own (``joint_mechanics``). So a subset of members
    gets the numbers the whole joint gets.
    """
    wanted = [m for m in MEMBER_IDS if m in set(members)]
    loads = member_loads_from_result(
        run,
        severity=severity,
        parameters=params,
        mounts=layout.geometry.mounts,
        cos_gamma=run.cos_g,
        sin_gamma=run.sin_g,
    )
    if clock is not None:
        clock.lap("member_loads")
    return JointMechanics(run.fs_hz, params).step(
        {m: loads[m] for m in wanted},
        {m: severity[m] for m in wanted if m in severity},
        None if base is None else {m: base[m] for m in wanted},
    )


def run_products(
    result: SimulationResult,
    rng: np.random.Generator,
    *,
    faults: Iterable[Fault] = (),
    layout: Layout | None = None,
    options: StreamOptions | None = None,
    timings: dict | None = None,
) -> RunProducts:
    """The shared products of one vehicle run (road, joint mechanics, sensor constants, seeds).

    Parameters
    ----------
    result : SimulationResult
        The vehicle run (as :func:`~.generation.generate_streams` takes it).
    rng : numpy.random.Generator
        The run's randomness: spawned once here (its draws are not touched).
    faults : iterable of Fault
        Only the mechanical faults are used here (they act on the members' mechanics).
    layout, options, timings
        As in :func:`~.generation.generate_streams`.

    Returns
    -------
    RunProducts
    """
    options = StreamOptions() if options is None else options
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"rng must be a numpy.random.Generator, was {type(rng).__name__}")
    faults = _checked_faults(faults)
    clock = _Clock(timings)
    run = _Run(result)
    clock.lap("gather_run")
    layout = default_layout(_geometry_from_meta(result)) if layout is None else layout
    params = (
        member_parameters_from_layout(layout)
        if options.joint_parameters is None
        else dict(options.joint_parameters)
    )
    missing = set(MEMBER_IDS) - set(params)
    if missing:
        raise ParameterError(f"joint_parameters lack members {sorted(missing)}")
    channel_ids = [ch.id for ch in layout.channels]
    # one child generator for the road and one per channel, in a fixed order
    children = rng.spawn(1 + len(channel_ids))
    road_rng = children[0]
    seeds = {
        cid: cast(np.random.SeedSequence, g.bit_generator.seed_seq)
        for cid, g in zip(channel_ids, children[1:], strict=True)
    }
    clock.lap("prepare")

    severity = member_severities(faults, run.t_s, params)
    base, tracks = None, None  # a smooth road: no base vibration at all
    if options.road_class is not None:
        vibration = joint_road_vibration(
            run.t_s, np.maximum(run["u"], 0.0), options.road_class, road_rng, options.road_params
        )
        base = member_base_accelerations(vibration, MEMBER_IDS)
        if options.mounting_vibration:
            tracks = vibration.tracks
        del vibration
    clock.lap("road")
    response = member_mechanics(run, layout, params, severity, base, clock=clock)
    clock.lap("joint_mechanics")

    vehicle = sn.draw_vehicle_sensors(layout, int(options.vehicle_seed), options.sensor_params)
    t_temp = sn.channel_times(0.0, float(run.t_s[-1]), 1.0)
    day = None
    if options.thermal_day is None:
        # the MEMS packages' own warm-up; the other sensors stay at their reference temperature
        overrides = options.sensor_params or {}
        key = "package_temperature"
        temp_params = overrides[key] if key in overrides else sn.default_sensor_params(key)
        true_temp = {
            pkg: sn.package_temperature_degc(t_temp, temp_params, inst)
            for pkg, inst in vehicle.package_temperature.items()
            if layout.component(pkg).sensor_kind in _MEMS_KINDS
        }
    else:
        day = sn.draw_thermal_day(
            options.thermal_day, sn.instance_rng(int(options.day_seed), "thermal_day")
        )
        true_temp = sn.package_temperatures_degc(day, t_temp, layout, vehicle, options.day_offset_s)
    clock.lap("sensor_constants")
    return RunProducts(
        run,
        layout,
        options,
        params,
        severity,
        response,
        base,
        tracks,
        vehicle,
        t_temp,
        true_temp,
        day,
        seeds,
        type(rng.bit_generator),
    )


def _checked_faults(faults: Iterable[Fault]) -> tuple[Fault, ...]:
    faults = tuple(faults)
    for f in faults:
        if not isinstance(f, Fault):
            raise ParameterError(f"faults must be Fault objects, got {f!r}")
    return faults


def _same_severity(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray], member: str) -> bool:
    if (member in a) != (member in b):
        return False
    return member not in a or bool(np.array_equal(a[member], b[member]))


def changed_members(products: RunProducts, severity: Mapping[str, np.ndarray]) -> list[str]:
    """Members whose severity differs from the one the products' mechanics were run with."""
    return [m for m in MEMBER_IDS if not _same_severity(products.severity, severity, m)]


class _Clock:
    """Stage timer (CPU time of this process) writing into an optional dict."""

    def __init__(self, sink: dict | None) -> None:
        self.sink = sink
        self.t = time.process_time()

    def lap(self, stage: str) -> None:
        if self.sink is None:
            return
        now = time.process_time()
        self.sink[stage] = self.sink.get(stage, 0.0) + now - self.t
        self.t = now
