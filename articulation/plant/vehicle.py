"""Table 1 of the paper: masses, inertias, distances, axle loads and tyres of the two units.

Source: vehicle-model spec (``docs/vehicle-model.md``) section 3.1, which gives Table 1 in SI
units for the empty and the loaded bus, and its consistency checks. The hydraulic rows of
Table 1 are in :mod:`articulation.plant.hydraulics`, the damper mounts (S1, S2, S2D) in
:mod:`articulation.plant.geometry`; neither changes with the load.

The field names are the spec's symbols (its section 2.3 maps them to the paper's names): the
equations of motion are written in them, and each has only this one name in the code.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

from articulation.errors import ParameterError
from articulation.units import GRAVITY_MPS2

__all__ = [
    "EMPTY",
    "LOAD_CASES",
    "LOADED",
    "VehicleParameters",
    "static_load_check",
    "vehicle_for_load",
]


@dataclass(frozen=True, slots=True)
class VehicleParameters:
    """Table 1 of the paper, one load case (spec section 3.1). SI units.

    Cornering stiffnesses ``K1..K3`` are **per tyre** (spec section 6.3); the axle value is
    ``n_tyres[i] * K``.
    """

    m1: float  # kg, front unit mass (Table 1, m1)
    J1: float  # kg m^2, front unit yaw inertia about C1 (J1)
    a1: float  # m, C1 -> axle 1, forward (L1C1)
    b2: float  # m, C1 -> axle 2, rearward (L2C1)
    c1: float  # m, C1 -> joint, rearward (LC1)
    Fz1: float  # N, static load axle 1 (Fkz1)
    Fz2: float  # N, static load axle 2 (Fkz2)
    K1: float  # N/rad, cornering stiffness per tyre, axle 1 (K1)
    K2: float  # N/rad, per tyre, axle 2 (K2)
    m2: float  # kg, rear unit mass (m2)
    J2: float  # kg m^2, rear unit yaw inertia about C2 (J2)
    d3: float  # m, C2 -> axle 3 rearward, signed: negative = axle ahead of C2 (L3C2)
    c2: float  # m, joint -> C2, rearward (LC2)
    Fz3: float  # N, static load axle 3 (Fkz3)
    K3: float  # N/rad, per tyre, axle 3 (K3)
    C_rr: float = 0.008  # -, rolling resistance coefficient (C_rr)
    V_thr: float = 0.004  # m/s, tanh threshold velocity (V_thr)
    eps: float = 0.0115  # s/m, Dugoff friction reduction (epsilon; Table 1 prints m/s: typo)
    mu: float = 0.9  # -, nominal friction (mu)

    @property
    def L3(self) -> float:
        """Joint -> axle 3 distance c2 + d3, m (4.914 m in both load cases)."""
        return self.c2 + self.d3

    @property
    def m(self) -> float:
        """Total mass, kg."""
        return self.m1 + self.m2


#: Table 1, empty bus.
EMPTY = VehicleParameters(
    m1=10170.0,
    J1=82761.0,
    a1=2.875,
    b2=2.255,
    c1=3.846,
    Fz1=48.2e3,
    Fz2=33.2e3,
    K1=143e3,
    K2=126e3,
    m2=6690.0,
    J2=40335.0,
    d3=-1.488,
    c2=6.402,
    Fz3=84.0e3,
    K3=132e3,
)

#: Table 1, loaded bus.
LOADED = VehicleParameters(
    m1=16740.0,
    J1=127017.0,
    a1=2.525,
    b2=2.605,
    c1=4.196,
    Fz1=86.1e3,
    Fz2=66.5e3,
    K1=189e3,
    K2=115e3,
    m2=12120.0,
    J2=77742.0,
    d3=-0.519,
    c2=5.433,
    Fz3=130.5e3,
    K3=172e3,
)

#: The two load cases of Table 1 by name (read-only).
LOAD_CASES = MappingProxyType({"empty": EMPTY, "loaded": LOADED})


def vehicle_for_load(load: str) -> VehicleParameters:
    """Table 1 for load case ``"empty"`` or ``"loaded"``; ParameterError otherwise."""
    if load not in LOAD_CASES:
        raise ParameterError(f"load must be 'empty' or 'loaded', was {load!r}")
    return LOAD_CASES[load]


def static_load_check(v: VehicleParameters) -> float:
    """Relative mismatch of sum(Fz) against (m1 + m2) g (spec 3.1 consistency check), -."""
    return (v.Fz1 + v.Fz2 + v.Fz3) / (v.m * GRAVITY_MPS2) - 1.0
