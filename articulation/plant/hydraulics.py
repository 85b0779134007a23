"""Hydraulic damper with a proportional relief valve: Table 1 hydraulics, set points, valve law.

Sources: paper Table 1 (vehicle-model spec ``docs/vehicle-model.md`` section 3.1) for the oil,
cylinder and orifice values; spec 3.2 for the regulation range p_reg; spec 7.2 for the valve law
(paper eqs P25, P27, P28 on |dp|); spec 7.3 for the damping level -> set point table (paper
section 2.4); spec 3.2 for the controller period that holds the set points.

The compiled kernels keep their own copies of the valve law (``simulator.dynamics``,
``signal.valves``; numba's cache does not see other files) and read the values below through
their parameter vectors; :func:`orifice_area_m2` is the reference they are tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import numpy.typing as npt

from articulation.errors import ParameterError
from articulation.units import bar_to_pa

__all__ = [
    "CONTROLLER_PERIOD_S",
    "HYDRAULICS",
    "LEVEL_SET_POINT_PA",
    "DamperHydraulics",
    "orifice_area_m2",
]


@dataclass(frozen=True, slots=True)
class DamperHydraulics:
    """Oil, cylinder and valve of one damper (both dampers are alike). SI units.

    Chamber 2 is the one compressed when the piston stroke x (compression positive) grows
    (spec 7.2): ``V1 = V0 + A1 x``, ``V2 = V0 - A2 x`` (eq P23).

    Parameters
    ----------
    bulk_modulus_pa : float
        Oil bulk modulus K_bm, Pa (Table 1: 1.5e9).
    chamber_volume_m3 : float
        Volume of each chamber at x = 0, V0 (= V0/1 = V0/2), m^3 (Table 1: 0.00136).
    piston_area_1_m2, piston_area_2_m2 : float
        Piston areas A1 (chamber 1) and A2 (chamber 2), m^2 (Table 1: A1 = A2 = 0.00341).
    discharge_coefficient : float
        Valve discharge coefficient C_d, - (Table 1: 0.611).
    oil_density_kgpm3 : float
        Oil density rho, kg/m^3 (Table 1: 844, Shell Tellus DO10).
    orifice_area_min_m2 : float
        Opening of the closed valve (leakage), A_orif_min, m^2 (Table 1: 1e-12).
    orifice_area_max_m2 : float
        Opening of the fully open valve, A_orif_max, m^2 (Table 1: 1e-4).
    regulation_range_pa : float
        Pressure rise over the set point that opens the valve fully, p_reg, Pa (not in the
        paper; spec 3.2: 30 bar, the smallest round value that keeps RK4 at 0.2 ms stable at
        Dmax, spec 12).
    secondary_relief_pa : float
        Safety relief that caps the pressure drop of a stuck-closed valve, Pa (not in the
        paper; project choice 230 bar, above the Dmax set point of 220 bar).
    """

    bulk_modulus_pa: float
    chamber_volume_m3: float
    piston_area_1_m2: float
    piston_area_2_m2: float
    discharge_coefficient: float
    oil_density_kgpm3: float
    orifice_area_min_m2: float
    orifice_area_max_m2: float
    regulation_range_pa: float
    secondary_relief_pa: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or value < 0:
                raise ParameterError(
                    f"DamperHydraulics.{f.name} must be finite and >= 0, was {value}"
                )
        for name in (
            "bulk_modulus_pa",
            "chamber_volume_m3",
            "piston_area_1_m2",
            "piston_area_2_m2",
            "oil_density_kgpm3",
            "orifice_area_max_m2",
            "regulation_range_pa",
        ):
            if not getattr(self, name) > 0:
                raise ParameterError(
                    f"DamperHydraulics.{name} must be positive, was {getattr(self, name)}"
                )


#: Table 1 hydraulics with the spec's p_reg (3.2) and the project's 230 bar secondary relief.
HYDRAULICS = DamperHydraulics(
    bulk_modulus_pa=1.5e9,
    chamber_volume_m3=0.00136,
    piston_area_1_m2=0.00341,
    piston_area_2_m2=0.00341,
    discharge_coefficient=0.611,
    oil_density_kgpm3=844.0,
    orifice_area_min_m2=1e-12,
    orifice_area_max_m2=1e-4,
    regulation_range_pa=30e5,
    secondary_relief_pa=230e5,
)

#: Damping level D0, D1, D2, Dmax -> valve set point p_set of both valves, Pa: 5, 60, 120 and
#: 220 bar (paper section 2.4; spec 7.3 and reconciliation row 26). Indexed by the level code
#: 0..3 of ``simulator.control.LEVEL_NAMES``.
LEVEL_SET_POINT_PA = (bar_to_pa(5.0), bar_to_pa(60.0), bar_to_pa(120.0), bar_to_pa(220.0))

#: Update period of the damping algorithm, s: the valve set points are held (zero-order hold)
#: between updates (spec 3.2, "controller period").
CONTROLLER_PERIOD_S = 0.01


def orifice_area_m2(
    dp_abs_pa: npt.ArrayLike,
    set_point_pa: npt.ArrayLike,
    hydraulics: DamperHydraulics = HYDRAULICS,
    floor_m2: npt.ArrayLike = 0.0,
) -> np.ndarray:
    """Valve opening at a pressure drop |dp|: the valve law of eqs P27-P28 on |dp| (spec 7.2).

    ``A_min`` while ``|dp| <= p_set``; rising linearly with slope ``(A_max - A_min)/p_reg`` up to
    ``A_max`` at ``p_set + p_reg``; ``A_max`` beyond. A stuck-open spool never closes below
    ``floor_m2``. The flow from chamber 2 to 1 is then ``A C_d sqrt(2|dp|/rho) sgn(dp)`` (P25).

    Parameters
    ----------
    dp_abs_pa : float or ndarray, any shape
        Magnitude of the pressure drop p2 - p1, Pa (>= 0).
    set_point_pa : float or ndarray, broadcastable to ``dp_abs_pa``
        Valve set point p_set, Pa.
    hydraulics : DamperHydraulics
        A_min, A_max and p_reg.
    floor_m2 : float or ndarray, broadcastable
        Smallest opening (stuck-open fault), m^2; 0 for a healthy valve.

    Returns
    -------
    ndarray, the broadcast shape
        Opening, m^2.
    """
    dp = np.asarray(dp_abs_pa, dtype=float)
    p_set = np.asarray(set_point_pa, dtype=float)
    a_min, a_max = hydraulics.orifice_area_min_m2, hydraulics.orifice_area_max_m2
    p_reg = hydraulics.regulation_range_pa
    # the kernels' order of operations: a_min + (a_max - a_min) / p_reg * (|dp| - p_set)
    area = np.where(
        dp <= p_set,
        a_min,
        np.where(dp <= p_set + p_reg, a_min + (a_max - a_min) / p_reg * (dp - p_set), a_max),
    )
    return np.maximum(area, floor_m2)
