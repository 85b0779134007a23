"""Geometry of the articulation's two hydraulic dampers (Table 1 rows S1, S2, S2D).

Source: vehicle-model spec (``docs/vehicle-model.md``) section 3.1 for the mounts, 3.3 for the
derived constants and 7.1 for the lengths and moment arms (paper eqs P1-P5 made explicit,
[E7.1]-[E7.3]). ISO axes (spec 2.1): x forward, y left; gamma = psi1 - psi2, positive when the
front unit is yawed left of the rear unit; damper L is the left (+y) one, P the right one.

Mount coordinates relative to the pivot (spec 7.1)::

    front unit (F1):  A_L = (0, +S1/2),       A_P = (0, -S1/2)
    rear unit  (F2):  B_L = (-S2D, +S2/2),    B_P = (-S2D, -S2/2)

Compiled kernels do not call into this module (numba's cache would not see a change here);
they read the derived constants from their parameter vectors, which are filled from
:class:`DamperGeometry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from articulation.errors import ParameterError

__all__ = ["DAMPER_MOUNTS", "DamperGeometry", "DamperMounts"]


@dataclass(frozen=True, slots=True)
class DamperMounts:
    """Where the two dampers are attached, relative to the pivot (Table 1; spec 3.1, 7.1).

    The same on the empty and the loaded bus.

    Parameters
    ----------
    front_mount_spacing_m : float
        Distance between the two front damper mounts A_L, A_P, m (Table 1, S1: 0.781).
    rear_mount_spacing_m : float
        Distance between the two rear damper mounts B_L, B_P, m (Table 1, S2: 1.857).
    rear_mount_offset_m : float
        Longitudinal offset of the rear mounts behind the pivot, m (Table 1, S2D: 0.648).
    """

    front_mount_spacing_m: float
    rear_mount_spacing_m: float
    rear_mount_offset_m: float

    def __post_init__(self) -> None:
        for name in ("front_mount_spacing_m", "rear_mount_spacing_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ParameterError(
                    f"DamperMounts.{name} must be positive and finite, was {value}"
                )
        # zero is a valid (degenerate: no moment arm at gamma = 0) geometry
        if not (math.isfinite(self.rear_mount_offset_m) and self.rear_mount_offset_m >= 0.0):
            raise ParameterError(
                f"DamperMounts.rear_mount_offset_m must be finite and >= 0, "
                f"was {self.rear_mount_offset_m}"
            )


#: Table 1: S1 = 0.781 m, S2 = 1.857 m, S2D = 0.648 m (spec 3.1).
DAMPER_MOUNTS = DamperMounts(
    front_mount_spacing_m=0.781, rear_mount_spacing_m=1.857, rear_mount_offset_m=0.648
)


@dataclass(frozen=True, slots=True)
class DamperGeometry:
    """Derived damper geometry (spec 3.3) and the damper lengths and arms ([E7.1]-[E7.2]).

    Build it with :meth:`from_mounts`; the fields are then the spec's derived constants.

    Parameters
    ----------
    front_radius_m : float
        Pivot -> front mount distance a = S1/2, m (0.39050 with Table 1).
    rear_radius_m : float
        Pivot -> rear mount distance b = sqrt((S2/2)^2 + S2D^2), m (1.13226).
    beta0_rad : float
        Angle beta0 = arctan(S2D / (S2/2)) between the two radii at gamma = 0, rad (34.911 deg;
        the corrected eq P2, spec 7.1).
    neutral_length_m : float
        Damper length S0 = S_i(gamma = 0), m (0.84223); the piston stroke is x_i = S0 - S_i.
    """

    front_radius_m: float
    rear_radius_m: float
    beta0_rad: float
    neutral_length_m: float

    @classmethod
    def from_mounts(cls, mounts: DamperMounts = DAMPER_MOUNTS) -> DamperGeometry:
        """The derived constants of spec 3.3 from the mount positions."""
        a = mounts.front_mount_spacing_m / 2.0
        b = math.hypot(mounts.rear_mount_spacing_m / 2.0, mounts.rear_mount_offset_m)
        beta0 = math.atan2(mounts.rear_mount_offset_m, mounts.rear_mount_spacing_m / 2.0)
        s0 = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(beta0))
        return cls(front_radius_m=a, rear_radius_m=b, beta0_rad=beta0, neutral_length_m=s0)

    @property
    def radius_product_m2(self) -> float:
        """a*b, m^2: the factor of the cosine in [E7.1] and of the sine in [E7.2]."""
        return self.front_radius_m * self.rear_radius_m

    @property
    def radius_square_sum_m2(self) -> float:
        """a^2 + b^2, m^2: the constant term of S_i^2 in [E7.1]."""
        return self.front_radius_m * self.front_radius_m + self.rear_radius_m * self.rear_radius_m

    def lengths_and_arms(
        self, gamma_rad: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Damper lengths and moment arms at articulation angle(s) ([E7.1]-[E7.2]).

        ``S_i^2 = a^2 + b^2 - 2ab cos(beta_i)`` with ``beta_L = beta0 - gamma`` and
        ``beta_P = beta0 + gamma``; ``dS_L/dgamma = -ab sin(beta_L)/S_L`` and
        ``dS_P/dgamma = +ab sin(beta_P)/S_P``. The inner damper's arm vanishes at
        ``|gamma| = beta0`` (dead centre, spec 7.1).

        Parameters
        ----------
        gamma_rad : float or ndarray, any shape
            Articulation angle, rad.

        Returns
        -------
        (S_L, S_P, dS_L/dgamma, dS_P/dgamma) : tuple of ndarray, each the shape of
        ``gamma_rad``
            Lengths, m, and moment arms (length per radian of articulation), m.
        """
        gamma = np.asarray(gamma_rad, dtype=float)
        beta_l = self.beta0_rad - gamma
        beta_p = self.beta0_rad + gamma
        ab = self.radius_product_m2
        r2 = self.radius_square_sum_m2
        s_l = np.sqrt(r2 - 2.0 * ab * np.cos(beta_l))
        s_p = np.sqrt(r2 - 2.0 * ab * np.cos(beta_p))
        return s_l, s_p, -ab * np.sin(beta_l) / s_l, ab * np.sin(beta_p) / s_p
