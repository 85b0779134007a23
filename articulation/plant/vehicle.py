"""Table 1 of the paper: masses, inertias, distances, axle loads and tyres of the two units,
any load between its two rows, and the steering lock.

Source: vehicle-model spec (``docs/vehicle-model.md``) section 3.1, which gives Table 1 in SI
units for the empty and the loaded bus, and its consistency checks. The hydraulic rows of
Table 1 are in :mod:`articulation.plant.hydraulics`, the damper mounts (S1, S2, S2D) in
:mod:`articulation.plant.geometry`; neither changes with the load.

A part-loaded bus (:func:`vehicle_for_load` with a load fraction) is the empty bus plus that
fraction of the passenger load that Table 1's two rows imply, by statics (see
:func:`vehicle_for_load`).

The field names are the spec's symbols (its section 2.3 maps them to the paper's names): the
equations of motion are written in them, and each has only this one name in the code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from articulation.errors import ParameterError
from articulation.units import GRAVITY_MPS2, deg_to_rad

__all__ = [
    "EMPTY",
    "LOADED",
    "LOAD_CASES",
    "LOAD_FRACTIONS",
    "STEER_LOCK_RAD",
    "VehicleParameters",
    "load_fraction",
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

#: Named loads as fractions of Table 1's passenger load (read-only): ``"part"`` is half of it.
LOAD_FRACTIONS = MappingProxyType({"empty": 0.0, "part": 0.5, "loaded": 1.0})

#: Road-wheel steer angle of axle 1 at full steering lock, rad, as the single-track model reads
#: it (the angle at the axle's centre) [E: 40 deg]. Not in the paper. A city bus turns its
#: inner front wheel to about 50-55 deg and its outer one to about 40 deg; with Ackermann
#: geometry, a 2.1 m track and the model's 5.13 m front wheelbase that is about 45 deg at the
#: axle's centre, and the EU turning circle (12.5 m outer radius) needs at least about 30 deg.
#: 40 deg lies between. It matters for the end stops: with the damping algorithm the bus
#: held at 40 deg of lock reaches the 50 deg stop (about 50.2 deg at walking pace); held at
#: 35 deg it stays at 45.6 deg, where the algorithm's articulation emergency (Dmax above
#: 45 deg at low speed) holds it (tests/simulator/test_depot_check.py, docs/simulator.md).
STEER_LOCK_RAD = deg_to_rad(40.0)


def load_fraction(load: str | float) -> float:
    """The fraction of Table 1's passenger load that ``load`` names, in [0, 1].

    Parameters
    ----------
    load : str or float
        ``"empty"`` (0), ``"part"`` (0.5), ``"loaded"`` (1), or a fraction in [0, 1].

    Returns
    -------
    float

    Raises
    ------
    ParameterError
        For any other name, a non-finite number or one outside [0, 1].
    """
    if isinstance(load, str):
        if load not in LOAD_FRACTIONS:
            raise ParameterError(
                f"load must be 'empty', 'part', 'loaded' or a fraction in [0, 1], was {load!r}"
            )
        return LOAD_FRACTIONS[load]
    if isinstance(load, bool) or not isinstance(load, int | float):
        raise ParameterError(
            f"load must be 'empty', 'part', 'loaded' or a fraction in [0, 1], was {load!r}"
        )
    f = float(load)
    if not (math.isfinite(f) and 0.0 <= f <= 1.0):
        raise ParameterError(f"load fraction must be in [0, 1], was {load!r}")
    return f


def vehicle_for_load(load: str | float) -> VehicleParameters:
    """Table 1 for a load case or any fraction of the passenger load between its two rows.

    ``"empty"`` and ``0`` are :data:`EMPTY`, ``"loaded"`` and ``1`` are :data:`LOADED` (the
    objects themselves); ``"part"`` is the fraction 0.5 (:func:`load_fraction`).

    A fraction f is the empty bus plus f times the passenger load that Table 1 implies: per
    unit i, ``P_i = m_i(loaded) - m_i(empty)`` spread as in the loaded bus (the passengers fill
    every seat and standing area to the same fraction, so the load's mass, own inertia and axle
    shares all scale with f and its centroid stays put). Then, by statics:

    * mass ``m_i = (1 - f)·m_E + f·m_L``;
    * centre of gravity, the composite body's: the passengers' centroid follows from
      Table 1 (``m_L·x_L = m_E·x_E + P·x_P``: 1.98 m behind axle 1 in the front unit, 4.24 m
      behind the pivot in the rear one, ahead of its engine), and for the fraction
      ``x = x_E + w·(x_L - x_E)`` with ``w = f·m_L/m(f)``. It is measured along the unit from
      a point that does not move (axle 1 for the front unit, the pivot for the rear), so
      ``a1``, ``c2`` follow it and ``b2``, ``c1``, ``d3`` keep the load-free wheelbase,
      axle 2 -> pivot and pivot -> axle 3 distances (spec 3.1);
    * yaw inertia about the new CG, the parallel-axis theorem on the two parts (empty unit and
      passengers): ``J = (1 - f)·J_E + f·J_L + f·(1 - f)·m_E·m_L·(x_L - x_E)^2/m(f)``; the
      last term (0.4 % of J1 and 3.3 % of J2 at f = 0.5) is the two parts' centroids lying
      apart. Table 1's rows leave the passengers an own inertia of 41 100 and 23 400 kg·m^2,
      radii of gyration 2.5 and 2.1 m: a load spread over about 8.7 and 7.2 m of floor;
    * axle loads ``Fz_n = (1 - f)·Fz_n(empty) + f·Fz_n(loaded)``: statics is linear in the
      applied load, so f of the passengers adds f of their axle loads, which are Table 1's
      differences. Those are taken as given, not recomputed from the centroids (spec 3.1: use
      the loads as given; recomputed they differ by up to 4 %), so that f = 1 is Table 1 and
      :func:`static_load_check` stays between its two rows' values;
    * cornering stiffness per tyre, a function of the tyre's vertical load of which Table 1
      gives two points: the chord between them, linear in Fz_n and so in f.

    The rows without a load case (C_rr, V_thr, ε, μ) are the same in both rows and stay.

    Parameters
    ----------
    load : str or float
        See :func:`load_fraction`.

    Returns
    -------
    VehicleParameters

    Raises
    ------
    ParameterError
        For a load :func:`load_fraction` refuses.
    """
    f = load_fraction(load)
    if f == 0.0:
        return EMPTY
    if f == 1.0:
        return LOADED
    e, ld = EMPTY, LOADED

    def lerp(a: float, b: float) -> float:
        return (1.0 - f) * a + f * b

    m1, m2 = lerp(e.m1, ld.m1), lerp(e.m2, ld.m2)
    w1, w2 = f * ld.m1 / m1, f * ld.m2 / m2  # the loaded CG's weight in the composite CG
    a1 = e.a1 + w1 * (ld.a1 - e.a1)  # axle 1 -> C1
    c2 = e.c2 + w2 * (ld.c2 - e.c2)  # pivot -> C2
    j1 = lerp(e.J1, ld.J1) + f * (1.0 - f) * e.m1 * ld.m1 * (ld.a1 - e.a1) ** 2 / m1
    j2 = lerp(e.J2, ld.J2) + f * (1.0 - f) * e.m2 * ld.m2 * (ld.c2 - e.c2) ** 2 / m2
    return VehicleParameters(
        m1=m1,
        J1=j1,
        a1=a1,
        b2=(e.a1 + e.b2) - a1,
        c1=(e.a1 + e.c1) - a1,
        Fz1=lerp(e.Fz1, ld.Fz1),
        Fz2=lerp(e.Fz2, ld.Fz2),
        K1=lerp(e.K1, ld.K1),
        K2=lerp(e.K2, ld.K2),
        m2=m2,
        J2=j2,
        d3=e.L3 - c2,
        c2=c2,
        Fz3=lerp(e.Fz3, ld.Fz3),
        K3=lerp(e.K3, ld.K3),
    )


def static_load_check(v: VehicleParameters) -> float:
    """Relative mismatch of sum(Fz) against (m1 + m2) g (spec 3.1 consistency check), -."""
    return (v.Fz1 + v.Fz2 + v.Fz3) / (v.m * GRAVITY_MPS2) - 1.0
