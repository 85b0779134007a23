"""Drawing a trip's drive conditions and a case's onset from a spec's ``[conditions]``.

The distribution is the one :class:`~articulation.campaigns.spec.ConditionsSpec` documents:
per trip the drive profile by its weight, one of the profile's speed bands uniformly, the ISO
8608 road class by its weight among the classes allowed at the band's top speed, and the load by
its weight, independently of the rest. :func:`trip_condition_probabilities` gives that
distribution exactly (the tests compare many draws with it); :func:`draw_trip_conditions` draws
from it.

Seeds: trip ``j`` of drive ``r`` in phase ``p`` (0: commissioning, 1: the case) of vehicle ``s``
draws from ``SeedSequence((conditions seed, s), spawn_key=(p, r, j))``: the fault runs of a
vehicle and its nominal replicate 0 drive the same conditions (common random numbers, like their
routes and noise), and a fresh conditions seed (``--redraw``) draws others. A drawn onset of the
case of fault block ``i`` at target, severity and wear-rate indices ``(t, k, w)`` comes from
``spawn_key=(2, i, t, k, w)``, of combined block ``i`` from ``(3, i)``: distinct streams, so an
onset never shares numbers with a trip.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from articulation.campaigns.spec.document import (
    PROFILES,
    ROAD_CLASSES,
    TRIP_LOADS,
    ConditionsSpec,
)
from articulation.errors import ConfigError

__all__ = [
    "TripConditions",
    "draw_onset_s",
    "draw_trip_conditions",
    "trip_condition_probabilities",
]

#: First entry of the spawn key of a drawn onset of a ``[[faults]]`` block and of a
#: ``[[combined]]`` block (trips use 0 and 1, their phases).
ONSET_FAULTS, ONSET_COMBINED = 2, 3


@dataclass(frozen=True, slots=True)
class TripConditions:
    """The conditions one trip drives.

    Attributes
    ----------
    profile : str
        A drive profile of :data:`~articulation.campaigns.spec.PROFILES`.
    speed_band_kmh : (float, float)
        The band the profile's speeds are drawn from, km/h.
    road_class : str
        ISO 8608 road class.
    load : str
        ``empty``, ``part`` or ``loaded``.
    """

    profile: str
    speed_band_kmh: tuple[float, float]
    road_class: str
    load: str

    def to_dict(self) -> dict:
        return {
            "profile": self.profile,
            "speed_band_kmh": list(self.speed_band_kmh),
            "road_class": self.road_class,
            "load": self.load,
        }


def _weights(table: Mapping[Any, float], order: tuple[str, ...]) -> tuple[list[str], np.ndarray]:
    names = [k for k in order if k in table]
    w = np.array([table[k] for k in names], dtype=float)
    return names, w / w.sum()


def _bands(cond: ConditionsSpec, profile: str) -> tuple[tuple[float, float], ...]:
    return {str(k): v for k, v in cond.profiles.items()}[profile].speed_bands_kmh


def _generator(cond: ConditionsSpec, vehicle_seed: int, spawn_key: tuple) -> np.random.Generator:
    return np.random.default_rng(
        np.random.SeedSequence((cond.seed, vehicle_seed), spawn_key=spawn_key)
    )


def draw_trip_conditions(
    cond: ConditionsSpec, vehicle_seed: int, phase: int, replicate: int, trip: int
) -> TripConditions:
    """The conditions of one trip, drawn from ``cond`` (see the module docstring).

    Parameters
    ----------
    cond : ConditionsSpec
    vehicle_seed : int
        The case's seed (the vehicle).
    phase : int
        0 for commissioning, 1 for the case.
    replicate : int
        Index of the drive of this vehicle (``MonitorCase.replicate``).
    trip : int
        Index of the trip in the drive.

    Returns
    -------
    TripConditions
    """
    rng = _generator(cond, vehicle_seed, (phase, replicate, trip))
    names, p = _weights({k: v.weight for k, v in cond.profiles.items()}, PROFILES)
    profile = names[int(rng.choice(len(names), p=p))]
    bands = _bands(cond, profile)
    band = bands[int(rng.integers(len(bands)))]
    classes, pc = _weights(cond.road_classes_at(band[1]), ROAD_CLASSES)
    road_class = classes[int(rng.choice(len(classes), p=pc))]
    loads, pl = _weights(cond.loads, TRIP_LOADS)
    load = loads[int(rng.choice(len(loads), p=pl))]
    return TripConditions(profile, (float(band[0]), float(band[1])), road_class, load)


def trip_condition_probabilities(cond: ConditionsSpec) -> dict[TripConditions, float]:
    """The exact probability of every trip condition ``cond`` can draw (they sum to 1).

    Returns
    -------
    dict
        :class:`TripConditions` -> probability, only those of positive probability.
    """
    out: dict[TripConditions, float] = {}
    names, p = _weights({k: v.weight for k, v in cond.profiles.items()}, PROFILES)
    loads, pl = _weights(cond.loads, TRIP_LOADS)
    for name, p_profile in zip(names, p, strict=True):
        bands = _bands(cond, name)
        for band in bands:
            classes, pc = _weights(cond.road_classes_at(band[1]), ROAD_CLASSES)
            for (c, p_class), (load, p_load) in itertools.product(
                zip(classes, pc, strict=True), zip(loads, pl, strict=True)
            ):
                prob = float(p_profile / len(bands) * p_class * p_load)
                if prob > 0:
                    key = TripConditions(name, (float(band[0]), float(band[1])), c, load)
                    out[key] = out.get(key, 0.0) + prob  # a band listed twice counts twice
    return out


def draw_onset_s(cond: ConditionsSpec, vehicle_seed: int, spawn_key: tuple) -> float:
    """A drawn onset, s of case time: uniform on the whole seconds of ``cond.onsets_s``.

    Parameters
    ----------
    cond : ConditionsSpec
        With ``onsets_s`` set.
    vehicle_seed : int
    spawn_key : tuple of int
        ``(ONSET_FAULTS, block, target index, severity index, wear-rate index)`` or
        ``(ONSET_COMBINED, block)``.

    Returns
    -------
    float
    """
    if cond.onsets_s is None:
        raise ConfigError("campaign spec: conditions.onsets_s: needed by the 'drawn' onsets")
    first, last = (int(v) for v in cond.onsets_s)
    return float(_generator(cond, vehicle_seed, spawn_key).integers(first, last + 1))
