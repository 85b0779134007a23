"""The joint geometry of a stream set's layout: taken from a simulation result's meta, and
written to and read back from a stream set's meta (older mount key names included)."""

from __future__ import annotations

from collections.abc import Mapping

from articulation.layout import JointGeometry
from articulation.plant import DAMPER_MOUNTS, DamperMounts
from articulation.simulator.results import SimulationResult


def _geometry_from_meta(result: SimulationResult) -> JointGeometry:
    model = result.meta.get("model", {}) if isinstance(result.meta, dict) else {}
    v = model.get("vehicle")
    if not v:
        return JointGeometry()
    if "mounts" in model:
        mounts = DamperMounts(**model["mounts"])
    elif "S1" in v:  # a result saved before the mounts had their own entry
        mounts = DamperMounts(
            front_mount_spacing_m=v["S1"],
            rear_mount_spacing_m=v["S2"],
            rear_mount_offset_m=v["S2D"],
        )
    else:
        mounts = DAMPER_MOUNTS
    return JointGeometry(c1_m=v["c1"], c2_m=v["c2"], mounts=mounts)


#: Keys of the layout geometry in a stream set's meta written before the mounts were named
#: after the plant's facts (``articulation.plant.DamperMounts``).
_OLD_MOUNT_KEYS = {
    "s1_m": "front_mount_spacing_m",
    "s2_m": "rear_mount_spacing_m",
    "s2d_m": "rear_mount_offset_m",
}


def _geometry_meta(geometry: JointGeometry) -> dict:
    """The layout geometry as a flat JSON object (meta of a stream set)."""
    m = geometry.mounts
    return {
        "c1_m": geometry.c1_m,
        "c2_m": geometry.c2_m,
        "front_mount_spacing_m": m.front_mount_spacing_m,
        "rear_mount_spacing_m": m.rear_mount_spacing_m,
        "rear_mount_offset_m": m.rear_mount_offset_m,
    }


def _geometry_from_dict(d: Mapping) -> JointGeometry:
    """Inverse of :func:`_geometry_meta`; also reads the older keys s1_m, s2_m, s2d_m."""
    flat = {_OLD_MOUNT_KEYS.get(k, k): v for k, v in d.items()}
    return JointGeometry(c1_m=flat.pop("c1_m"), c2_m=flat.pop("c2_m"), mounts=DamperMounts(**flat))
