"""Physical constants and the few unit conversions of the package. SI inside, always.

Conversions happen here and at the boundaries (CLI, files, API); nowhere else.
"""

import math
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    import numpy as np

#: A quantity the conversions take: a float, or an ndarray of any shape (the same comes back).
Quantity = TypeVar("Quantity", float, "np.ndarray")

#: Gravitational acceleration used by the paper's static loads (vehicle-model spec section 3.2),
#: m/s².
GRAVITY_MPS2 = 9.81

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
PA_PER_BAR = 1.0e5
MPS_PER_KMH = 1.0 / 3.6
S_PER_H = 3600.0


def deg_to_rad(angle_deg: Quantity) -> Quantity:
    """Degrees to radians; scalar or ndarray of any shape."""
    return angle_deg * RAD_PER_DEG


def rad_to_deg(angle_rad: Quantity) -> Quantity:
    """Radians to degrees; scalar or ndarray of any shape."""
    return angle_rad * DEG_PER_RAD


def bar_to_pa(pressure_bar: Quantity) -> Quantity:
    """bar to Pa; scalar or ndarray of any shape."""
    return pressure_bar * PA_PER_BAR


def pa_to_bar(pressure_pa: Quantity) -> Quantity:
    """Pa to bar; scalar or ndarray of any shape."""
    return pressure_pa / PA_PER_BAR


def kmh_to_mps(speed_kmh: Quantity) -> Quantity:
    """km/h to m/s; scalar or ndarray of any shape."""
    return speed_kmh * MPS_PER_KMH


def mps_to_kmh(speed_mps: Quantity) -> Quantity:
    """m/s to km/h; scalar or ndarray of any shape."""
    return speed_mps / MPS_PER_KMH


def g_to_mps2(acc_g: Quantity) -> Quantity:
    """Standard-gravity multiples (datasheet g, 9.80665 m/s²) to m/s²."""
    return acc_g * 9.80665


def mps2_to_g(acc_mps2: Quantity) -> Quantity:
    """m/s² to datasheet g (9.80665 m/s²)."""
    return acc_mps2 / 9.80665
