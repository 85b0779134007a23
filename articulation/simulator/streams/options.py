"""How a run's streams and truth are produced: :class:`StreamOptions` (road class, vehicle seed,
sensor parameters, joint and road parameters, truth grid, band window, self-test, the harder
sensor models), everything but the run, its faults and its generator."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from articulation.errors import ParameterError
from articulation.simulator import sensors as sn
from articulation.simulator.joint_mechanics import MemberParameters
from articulation.simulator.road import ROAD_CLASS_GD_N0_M3, RoadTransferParameters


@dataclass(frozen=True, slots=True)
class StreamOptions:
    """How streams and truth are produced (everything except the run, faults and rng).

    Attributes
    ----------
    road_class : str or None
        ISO 8608 road class "A" ... "H" of the road excitation (:mod:`..road`); None: a
        perfectly smooth road (no base vibration).
    vehicle_seed : int
        Seed of the vehicle's sensor constants (``sensors.draw_vehicle_sensors``), >= 0.
    sensor_params : mapping or None
        Noise-model key -> params overriding ``sensors.default_sensor_params`` per key.
    joint_parameters : mapping or None
        Member id -> ``MemberParameters``; default from the layout's nominal frequencies.
    road_params : RoadTransferParameters or None
        Axles, quarter-car and profile grid of the road model; default its defaults.
    truth_decimation : int
        The truth grid keeps every n-th sample of the simulation's output grid (>= 1; 1 keeps
        the full rate, e.g. 1 kHz). The streams always use the full rate.
    band_window_s : float
        Window of the band amplitude, s (> 0); its length in samples must be a whole number.
    self_test : SelfTest or None
        Commanded self-test of every MEMS accelerometer package (paper section 4); None: none.
    mounting_vibration : bool
        The IMUs also read the road vibration of their mounting points and couple to it and to
        the body's roll and pitch (``sensors.mounting_vibration``: cross-axis, g-sensitivity;
        on a road class only). Off by default: the fusion's gyro-path check does not yet hold
        on these streams (``docs/sensor-layer.md``, section 2).
    thermal_day : ThermalDayParams or None
        Climate and thermal locations of the sensors' day (``sensors.thermal_day``): every
        sensor with a temperature coefficient (MEMS packages, gyros, the primary angle sensor,
        the pressure transmitters) drifts with its package temperature after a cold start at
        the stream's t = 0. None (the default, for the same reason): the MEMS packages' own
        warm-up (``sensors.package_temperature_degc``), the other sensors at their reference
        temperature.
    day_seed : int
        Seed of the day (first pull-out hour, mean ambient, clouds), >= 0; with
        ``thermal_day`` only.
    day_offset_s : float
        The stream's t = 0 is a cold start this long after the day's first one, s (>= 0; a
        later trip of the day, after a parking long enough to cool down); with
        ``thermal_day`` only.
    """

    road_class: str | None = "C"
    vehicle_seed: int = 0
    sensor_params: Mapping | None = None
    joint_parameters: Mapping[str, MemberParameters] | None = None
    road_params: RoadTransferParameters | None = None
    truth_decimation: int = 1
    band_window_s: float = 1.0
    self_test: sn.SelfTest | None = None
    mounting_vibration: bool = False
    thermal_day: sn.ThermalDayParams | None = None
    day_seed: int = 0
    day_offset_s: float = 0.0

    def __post_init__(self) -> None:
        if self.road_class is not None and self.road_class not in ROAD_CLASS_GD_N0_M3:
            raise ParameterError(
                f"road_class must be one of {sorted(ROAD_CLASS_GD_N0_M3)} or "
                f"None, was {self.road_class!r}"
            )
        if not (isinstance(self.vehicle_seed, int | np.integer) and self.vehicle_seed >= 0):
            raise ParameterError(
                f"vehicle_seed must be a non-negative int, was {self.vehicle_seed!r}"
            )
        if not (isinstance(self.truth_decimation, int | np.integer) and self.truth_decimation >= 1):
            raise ParameterError(
                f"truth_decimation must be an int >= 1, was {self.truth_decimation!r}"
            )
        if not (math.isfinite(self.band_window_s) and self.band_window_s > 0):
            raise ParameterError(f"band_window_s must be positive, was {self.band_window_s}")
        if not isinstance(self.mounting_vibration, bool):
            raise ParameterError(
                f"mounting_vibration must be a bool, was {self.mounting_vibration!r}"
            )
        if self.thermal_day is not None and not isinstance(self.thermal_day, sn.ThermalDayParams):
            raise ParameterError(
                f"thermal_day must be ThermalDayParams or None, was {self.thermal_day!r}"
            )
        if not (isinstance(self.day_seed, int | np.integer) and self.day_seed >= 0):
            raise ParameterError(f"day_seed must be a non-negative int, was {self.day_seed!r}")
        if not (math.isfinite(self.day_offset_s) and self.day_offset_s >= 0):
            raise ParameterError(f"day_offset_s must be >= 0 s, was {self.day_offset_s}")
