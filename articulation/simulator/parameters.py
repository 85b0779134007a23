"""Parameters of the articulated-bus model: Table 1 of the paper plus the spec's additions.

Everything is SI. Table 1 values carry their row in a comment; the parameters the paper does not
give come from the vehicle-model spec, section 3.2, each with its reason there.

The numerical kernels take a flat ``float64`` vector (see :func:`kernel_vector`); the index
constants ``P_*`` below name its entries and are the only place that layout is defined.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from articulation.errors import ParameterError
from articulation.units import GRAVITY_MPS2, bar_to_pa, deg_to_rad, kmh_to_mps


class DampingLevel(IntEnum):
    """Damping levels of paper section 2.4 (spec section 7.3)."""

    D0 = 0
    D1 = 1
    D2 = 2
    DMAX = 3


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
    K_bm: float = 1.5e9  # Pa, oil bulk modulus (K_bm)
    V0: float = 0.00136  # m^3, chamber volume at x = 0 (V0/1 = V0/2)
    A1: float = 0.00341  # m^2, piston area chamber 1 (A1)
    A2: float = 0.00341  # m^2, piston area chamber 2 (A2)
    C_d: float = 0.611  # -, discharge coefficient (C_d)
    rho: float = 844.0  # kg/m^3, oil density, Shell Tellus DO10 (rho)
    A_orif_min: float = 1e-12  # m^2, closed valve leakage area (A_orif_min)
    A_orif_max: float = 1e-4  # m^2, fully open valve (A_orif_max)
    S1: float = 0.781  # m, distance between the front damper mounts (S1)
    S2: float = 1.857  # m, distance between the rear damper mounts (S2)
    S2D: float = 0.648  # m, rear mounts' longitudinal offset behind the pivot (S2D)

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
    m1=10170.0, J1=82761.0, a1=2.875, b2=2.255, c1=3.846, Fz1=48.2e3, Fz2=33.2e3,
    K1=143e3, K2=126e3, m2=6690.0, J2=40335.0, d3=-1.488, c2=6.402, Fz3=84.0e3, K3=132e3,
)

#: Table 1, loaded bus.
LOADED = VehicleParameters(
    m1=16740.0, J1=127017.0, a1=2.525, b2=2.605, c1=4.196, Fz1=86.1e3, Fz2=66.5e3,
    K1=189e3, K2=115e3, m2=12120.0, J2=77742.0, d3=-0.519, c2=5.433, Fz3=130.5e3, K3=172e3,
)

#: Damping level -> valve set point p_set, Pa (spec section 7.3, reconciliation row 26).
LEVEL_SET_POINT_PA = (bar_to_pa(5.0), bar_to_pa(60.0), bar_to_pa(120.0), bar_to_pa(220.0))


@dataclass(frozen=True, slots=True)
class ModelOptions:
    """Parameters the paper does not give (spec section 3.2), with the tyre-count switch."""

    n_tyres: tuple[float, float, float] = (2.0, 4.0, 4.0)  # tyres per axle (spec 6.3)
    p_reg_pa: float = 30e5  # valve regulation range, Pa (spec 3.2, 12.2)
    gamma_stop_rad: float = deg_to_rad(50.0)  # bump-block angle, rad
    k_stop_nm_per_rad: float = 5e6  # bump-block stiffness, N m/rad
    c_stop_nms_per_rad: float = 2e5  # bump-block damping while in contact, N m s/rad
    k_p_per_s: float = 10.0  # speed PI proportional gain (x total mass), 1/s
    k_i_per_s2: float = 25.0  # speed PI integral gain (x total mass), 1/s^2
    steering_ratio: float = 20.0  # road wheel -> steering wheel, -
    controller_period_s: float = 0.01  # damping algorithm update (zero-order hold), s
    p_relief_secondary_pa: float = 230e5  # safety relief that caps a stuck-closed valve, Pa
    min_volume_fraction: float = 0.05  # chamber volume guard V >= fraction * V0 (spec 7.2)

    @classmethod
    def paper_literal(cls) -> ModelOptions:
        """The literal reading of Table 1: K per axle, n = (1, 1, 1) (spec 6.3, 17.1)."""
        return cls(n_tyres=(1.0, 1.0, 1.0))


@dataclass(frozen=True, slots=True)
class ControlThresholds:
    """Thresholds of the reconstructed damping algorithm (spec section 11). SI units."""

    emergency_latch_s: float = 1.0  # Dmax held after the last active condition, s
    slip_angle_limit_rad: float = deg_to_rad(12.0)  # max |alpha_n| -> slip emergency
    gamma_allow_low_rad: float = deg_to_rad(45.0)  # allowed |gamma| at or below v_low
    gamma_allow_high_rad: float = deg_to_rad(15.0)  # allowed |gamma| at or above v_high
    gamma_allow_v_low_mps: float = kmh_to_mps(20.0)
    gamma_allow_v_high_mps: float = kmh_to_mps(70.0)
    decel_limit_mps2: float = -4.0  # a1X below this -> rapid deceleration
    turn_enter_sw_rad: float = deg_to_rad(45.0)  # |delta_SW| entering "turning"
    turn_enter_gamma_rad: float = deg_to_rad(5.0)  # |gamma| entering "turning"
    turn_leave_sw_rad: float = deg_to_rad(30.0)  # |delta_SW| below this ...
    turn_leave_gamma_rad: float = deg_to_rad(0.5)  # ... and |gamma| below this to leave
    band_edges_mps: tuple[float, float, float] = (
        kmh_to_mps(20.0), kmh_to_mps(40.0), kmh_to_mps(70.0))
    band_hysteresis_mps: float = kmh_to_mps(2.0)
    min_hold_s: float = 0.5  # a new non-emergency level only after this hold time
    # speed band -> level, (turning, straight or lane change); spec 11.2 table
    level_turning: tuple[int, int, int, int] = (0, 0, 1, 1)
    level_straight: tuple[int, int, int, int] = (0, 1, 1, 2)


@dataclass(frozen=True, slots=True)
class BusModel:
    """Everything the vehicle kernel needs: Table 1 values, options and control thresholds."""

    vehicle: VehicleParameters = EMPTY
    options: ModelOptions = ModelOptions()
    control: ControlThresholds = ControlThresholds()

    def __post_init__(self) -> None:
        v, o = self.vehicle, self.options
        for name in ("m1", "J1", "m2", "J2", "c1", "c2", "Fz1", "Fz2", "Fz3", "K1", "K2", "K3",
                     "K_bm", "V0", "A1", "A2", "rho", "A_orif_max", "S1", "S2", "S2D"):
            if not getattr(v, name) > 0:
                raise ParameterError(f"vehicle.{name} must be positive, was {getattr(v, name)}")
        if len(o.n_tyres) != 3 or min(o.n_tyres) <= 0:
            raise ParameterError(f"options.n_tyres must be three positive counts, was {o.n_tyres}")
        if not o.p_reg_pa > 0:
            raise ParameterError(f"options.p_reg_pa must be positive, was {o.p_reg_pa}")
        if not 0 < o.gamma_stop_rad < deg_to_rad(60.0):
            raise ParameterError(
                f"options.gamma_stop_rad must be in (0, 60 deg) to keep chamber volumes positive, "
                f"was {o.gamma_stop_rad}")
        steps = o.controller_period_s / 0.0002
        if abs(steps - round(steps)) > 1e-9:
            raise ParameterError(
                f"options.controller_period_s must be a multiple of 0.2 ms, was "
                f"{o.controller_period_s}")

    @classmethod
    def for_load(cls, load: str, *, paper_literal_tyres: bool = False) -> BusModel:
        """The model for load case ``"empty"`` or ``"loaded"``."""
        table = {"empty": EMPTY, "loaded": LOADED}
        if load not in table:
            raise ParameterError(f"load must be 'empty' or 'loaded', was {load!r}")
        opts = ModelOptions.paper_literal() if paper_literal_tyres else ModelOptions()
        return cls(vehicle=table[load], options=opts)

    def replace(self, **changes) -> BusModel:
        """A copy with fields of ``vehicle``, ``options`` or ``control`` replaced by name."""
        groups = {"vehicle": {}, "options": {}, "control": {}}
        for key, value in changes.items():
            for group in groups:
                if key in {f.name for f in dataclasses.fields(getattr(self, group))}:
                    groups[group][key] = value
                    break
            else:
                raise ParameterError(f"unknown model parameter {key!r}")
        return BusModel(
            vehicle=dataclasses.replace(self.vehicle, **groups["vehicle"]),
            options=dataclasses.replace(self.options, **groups["options"]),
            control=dataclasses.replace(self.control, **groups["control"]),
        )


@dataclass(frozen=True, slots=True)
class JointGeometry:
    """Derived articulation geometry (spec section 3.3, eqs [E7.1]-[E7.2])."""

    a_m: float  # pivot -> front mount, m (S1/2)
    b_m: float  # pivot -> rear mount, m
    beta0_rad: float  # rad, corrected (P2): arctan(S2D / (S2/2))
    S0_m: float  # damper length at gamma = 0, m

    @classmethod
    def from_vehicle(cls, v: VehicleParameters) -> JointGeometry:
        a = v.S1 / 2.0
        b = math.hypot(v.S2 / 2.0, v.S2D)
        beta0 = math.atan2(v.S2D, v.S2 / 2.0)
        S0 = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(beta0))
        return cls(a_m=a, b_m=b, beta0_rad=beta0, S0_m=S0)


# ---- flat parameter vector for the compiled kernels -------------------------------------------
(P_M1, P_J1, P_A1, P_B2, P_C1, P_FZ1, P_FZ2, P_K1, P_K2, P_M2, P_J2, P_D3, P_C2, P_FZ3, P_K3,
 P_CRR, P_VTHR, P_EPS, P_MU, P_KBM, P_V0, P_AP1, P_AP2, P_CD, P_RHO, P_AMIN, P_AMAX,
 P_S1, P_S2, P_S2D, P_PREG, P_GSTOP, P_KSTOP, P_CSTOP, P_KP, P_KI, P_IS, P_PRELIEF, P_VMINF,
 P_GA, P_GB, P_BETA0, P_S0, P_L3, P_M, P_SUMFZ,
 P_EM_LATCH, P_SLIP_LIM, P_GAL_LO, P_GAL_HI, P_GAL_VLO, P_GAL_VHI, P_DECEL, P_TE_SW, P_TE_G,
 P_TL_SW, P_TL_G, P_BAND0, P_BAND1, P_BAND2, P_BAND_HYST, P_MIN_HOLD,
 P_LT0, P_LT1, P_LT2, P_LT3, P_LS0, P_LS1, P_LS2, P_LS3,
 P_PSET0, P_PSET1, P_PSET2, P_PSET3,
 P_CB0, P_SB0, P_GAB, P_GR2, P_CQ, P_CTRL_DT, N_PARAMS) = range(81)


def kernel_vector(model: BusModel) -> np.ndarray:
    """The flat parameter vector of the compiled kernels, shape (N_PARAMS,), SI units."""
    v, o, c = model.vehicle, model.options, model.control
    g = JointGeometry.from_vehicle(v)
    p = np.zeros(N_PARAMS)
    n1, n2, n3 = o.n_tyres
    p[[P_M1, P_J1, P_A1, P_B2, P_C1, P_FZ1, P_FZ2, P_K1, P_K2, P_M2, P_J2, P_D3, P_C2, P_FZ3,
       P_K3]] = [v.m1, v.J1, v.a1, v.b2, v.c1, v.Fz1, v.Fz2, n1 * v.K1, n2 * v.K2, v.m2, v.J2,
                 v.d3, v.c2, v.Fz3, n3 * v.K3]
    p[[P_CRR, P_VTHR, P_EPS, P_MU, P_KBM, P_V0, P_AP1, P_AP2, P_CD, P_RHO, P_AMIN, P_AMAX,
       P_S1, P_S2, P_S2D]] = [v.C_rr, v.V_thr, v.eps, v.mu, v.K_bm, v.V0, v.A1, v.A2, v.C_d,
                              v.rho, v.A_orif_min, v.A_orif_max, v.S1, v.S2, v.S2D]
    p[[P_PREG, P_GSTOP, P_KSTOP, P_CSTOP, P_KP, P_KI, P_IS, P_PRELIEF, P_VMINF]] = [
        o.p_reg_pa, o.gamma_stop_rad, o.k_stop_nm_per_rad, o.c_stop_nms_per_rad, o.k_p_per_s,
        o.k_i_per_s2, o.steering_ratio, o.p_relief_secondary_pa, o.min_volume_fraction]
    p[[P_GA, P_GB, P_BETA0, P_S0, P_L3, P_M, P_SUMFZ]] = [
        g.a_m, g.b_m, g.beta0_rad, g.S0_m, v.L3, v.m, v.Fz1 + v.Fz2 + v.Fz3]
    p[[P_EM_LATCH, P_SLIP_LIM, P_GAL_LO, P_GAL_HI, P_GAL_VLO, P_GAL_VHI, P_DECEL, P_TE_SW,
       P_TE_G, P_TL_SW, P_TL_G]] = [
        c.emergency_latch_s, c.slip_angle_limit_rad, c.gamma_allow_low_rad,
        c.gamma_allow_high_rad, c.gamma_allow_v_low_mps, c.gamma_allow_v_high_mps,
        c.decel_limit_mps2, c.turn_enter_sw_rad, c.turn_enter_gamma_rad, c.turn_leave_sw_rad,
        c.turn_leave_gamma_rad]
    p[[P_BAND0, P_BAND1, P_BAND2]] = c.band_edges_mps
    p[P_BAND_HYST] = c.band_hysteresis_mps
    p[P_MIN_HOLD] = c.min_hold_s
    p[P_LT0:P_LT3 + 1] = c.level_turning
    p[P_LS0:P_LS3 + 1] = c.level_straight
    p[P_PSET0:P_PSET3 + 1] = LEVEL_SET_POINT_PA
    # precomputed products of the hot loop
    p[[P_CB0, P_SB0, P_GAB, P_GR2, P_CQ]] = [
        math.cos(g.beta0_rad), math.sin(g.beta0_rad), g.a_m * g.b_m, g.a_m**2 + g.b_m**2,
        v.C_d * math.sqrt(2.0 / v.rho)]
    p[P_CTRL_DT] = o.controller_period_s
    return p


def static_load_check(v: VehicleParameters) -> float:
    """Relative mismatch of sum(Fz) against (m1 + m2) g (spec 3.1 consistency check), -."""
    return (v.Fz1 + v.Fz2 + v.Fz3) / (v.m * GRAVITY_MPS2) - 1.0
