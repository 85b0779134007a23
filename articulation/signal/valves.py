"""Diagnostics of the two proportional relief valves of the joint damping, and the emergency state.

The paper (section 2.4) damps the articulation with one hydraulic damper on each side of the
joint. A proportional pressure-relief valve per damper sets the pressure drop, i.e. the damping
level D0/D1/D2/Dmax (5/60/120/220 bar, vehicle-model spec 7.3), and a malfunction of the joint
is one of the emergency conditions that send the damping control to Dmax (spec 11.1). The
valve law acts on |dp| (spec 7.2, eqs P25-P28): below the set point the valve is shut and the
damper is a stiff oil spring; above it the valve opens and holds ``|dp| ~ p_set`` plus a small
flow-dependent override. This module watches, for each valve, whether the damper pressure
behaves that way, following the detection recipe of the research note
``sensors-and-estimation.md`` section 4.5 (residual against the commanded set point, CUSUM,
left/right symmetry):

========================  =====================================================================
state                     pressure signature (per damper, dp = p2 - p1)
========================  =====================================================================
``ok``                    regulates at the healthy plateau p_hat(p_set, flow) with the sign
                          that opposes the stroke, or holds pressure mirrored with the other
                          damper
``stuck_open``            |dp| stays near zero while the joint strokes the damper at a command
                          >= D1 (loss of damping, safety-critical); or it stays near zero while
                          the other damper, stroked by the same motion, builds pressure
``stuck_closed``          |dp| goes well above the command (up to the ~230 bar secondary
                          relief) with the command settled
``sluggish``              after a set-point step the plateau follows with a first-order lag;
                          the time constant is fitted
``drift``                 the plateau sits off the command while regulating; offset estimated
``not_observable``        no fault evidence and a command below D1: at D0 (5 bar) a stuck-open
                          valve differs from a healthy one by a few bar, inside the transmitters'
                          error band, so it cannot be told
``unknown``               command >= D1 but no regulation or loaded holding seen yet
========================  =====================================================================

Processing, per pressure sample (1 kHz, the master grid; every other stream is zero-order held
onto it from its own grid k / rate_hz):

1. dp_i = p2 - p1 from the absolute readings (the 120 bar precharge p_pre cancels, spec 14.4).
2. Articulation rate: the gyro difference omega1 - omega2 (paper eq 6) with its bias removed,
   low-pass filtered; or an externally supplied, already fused rate. The bias is learnt at
   moments when both valves are shut and their pressures are steady: the locked oil spring
   (k_gamma ~ 4.6e6 N m/rad, spec 3.3; about 394 bar of dp per degree) then proves that the
   joint is still far more precisely than any gyro.
3. Damper stroke rates ``xdot_i = -dS_i/dgamma * gamma_dot`` (spec [E7.2]-[E7.3]; left damper
   compressed for gamma_dot > 0), using the primary angle for the arms.
4. Pressure build-up: a healthy valve can only regulate after the stroke has compressed the oil
   to the set point. A play (backlash) operator integrates the stroke while the joint moves
   faster than the threshold, bounded by ``build_margin * p_set / k_x`` with the locked-oil
   stiffness ``k_x = 2 K_bm A / V0`` (its smallest value, at mid stroke). Regulation is
   *expected* while the stroke rate exceeds the threshold and the operator sits at its bound in
   the stroke direction (a reversal needs twice the bound).
5. Evidence counters (CUSUM-type, in seconds or Pa*s) per fault, with hysteresis; states and
   indicators every ``output_period_s``.

The emergency state (paper section 2.4, "joint malfunction"; spec 11.1) is true while a
safety-critical valve fault (stuck open by default) is confirmed. The damping control takes it
as its external ``joint_fault`` input.

Streaming: :class:`ValveMonitor` is chunk-invariant (bit-exact: every recursion runs sample by
sample in one compiled loop whose state is carried between calls) and checkpointable
(:meth:`ValveMonitor.state_dict`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields

import numpy as np
from numba import njit

from articulation.batches import Batch, Block, grid_range
from articulation.errors import DataError, DimensionError, ParameterError
from articulation.layout import (
    ANGLE_PRIMARY_ID,
    ANGLE_RATE_HZ,
    DAMPER_SIDES,
    IMU_RATE_HZ,
    IMU_UNITS,
    PRESSURE_RATE_HZ,
    SETPOINT_RATE_HZ,
    imu_channel_id,
    pressure_channel_id,
    setpoint_channel_id,
)
from articulation.plant import (
    CONTROLLER_PERIOD_S,
    DAMPER_MOUNTS,
    HYDRAULICS,
    DamperGeometry,
    DamperMounts,
)
from articulation.signal.alarms import AlarmPolicy, Condition, Priority
from articulation.signal.health import Direction
from articulation.units import bar_to_pa, deg_to_rad

__all__ = [
    "EXTERNAL_RATE_KEY",
    "FAULT_KINDS",
    "SIDES",
    "ValveDiagnostics",
    "ValveDiagnosticsParams",
    "ValveMonitor",
    "ValveState",
    "damper_arms_m",
    "diagnose_valves",
    "locked_stiffness_pa_per_m",
    "plateau_pressure_pa",
    "stroke_rates_mps",
    "valve_alarm_policies",
    "valve_conditions",
]

SIDES = DAMPER_SIDES
#: Fault kinds with an alarm each (``valve_<side>.<kind>``).
FAULT_KINDS = ("stuck_open", "stuck_closed", "sluggish", "drift")
#: Block key of an externally supplied articulation rate (rad/s) in :meth:`ValveMonitor.process`.
EXTERNAL_RATE_KEY = "rate.external"


class ValveState(enum.IntEnum):
    """Diagnosed state of one valve (see the module docstring)."""

    UNKNOWN = 0
    OK = 1
    NOT_OBSERVABLE = 2
    STUCK_OPEN = 3
    STUCK_CLOSED = 4
    SLUGGISH = 5
    DRIFT = 6


# Codes repeated as plain ints for the compiled kernel.
_UNKNOWN, _OK, _NOT_OBS, _OPEN, _CLOSED, _SLUGGISH, _DRIFT = range(7)


@dataclass(frozen=True, slots=True)
class ValveDiagnosticsParams:
    """Parameters of the valve diagnostics. SI units throughout.

    The hydraulic and geometric defaults are the plant's facts (:mod:`articulation.plant`:
    paper Table 1, vehicle-model spec 3.2, 3.3, 7.1, 7.2), the grid rates those of the layout's
    channels (:mod:`articulation.layout`); they are fields so that the diagnosis can be set up
    for another bus.

    Parameters
    ----------
    piston_area_m2 : float
        Piston area A1 = A2, m^2 (0.00341).
    chamber_volume_m3 : float
        Chamber volume V0 at mid stroke, m^3 (0.00136).
    bulk_modulus_pa : float
        Oil bulk modulus K_bm, Pa (1.5e9).
    discharge_coefficient : float
        Valve discharge coefficient C_d, - (0.611).
    oil_density_kgpm3 : float
        Oil density rho, kg/m^3 (844).
    orifice_area_max_m2 : float
        Fully open valve area A_orif_max, m^2 (1e-4); closed area ``orifice_area_min_m2`` (1e-12).
    regulation_range_pa : float
        Valve regulation range p_reg, Pa (30 bar, spec 3.2).
    secondary_relief_pa : float
        Safety relief capping a stuck-closed valve, Pa (230 bar).
    front_mount_spacing_m, rear_mount_spacing_m, rear_mount_offset_m : float
        S1 (0.781 m), S2 (1.857 m), S2D (0.648 m).

    pressure_rate_hz, setpoint_rate_hz, gyro_rate_hz, angle_rate_hz, external_rate_hz : int
        Grid rates of the chamber pressures (1000), valve set points (100), IMU gyros (200),
        primary angle (100): the layout's channel rates; and of the external rate (100), Hz;
        whole numbers.
    pressure_valid_min_pa, pressure_valid_max_pa : float
        Absolute readings outside this range are taken as saturated and not used, Pa (1 bar and
        249 bar for the 0-250 bar transmitters, research note 1.6). The model has no cavitation
        (spec 14.4): at Dmax a chamber can fall to the transmitter's zero.
    rate_source : {"gyro", "external"}
        Articulation rate from the IMU gyro difference (paper eq 6) or from the
        ``rate.external`` block (e.g. the fused rate of :mod:`articulation.signal.fusion`,
        already bias-corrected).
    use_angle : bool
        Use ``angle.primary`` for the damper arms (spec [E7.2]); without it gamma = 0 is
        assumed, which overstates the inner damper's stroke in tight turns.
    output_period_s : float
        Output row period, s (10 ms: the damping controller's period, spec 3.2,
        :data:`articulation.plant.CONTROLLER_PERIOD_S`).
    condition_period_s : float
        Period of the alarm conditions, s (multiple of ``output_period_s``).

    rate_threshold_radps : float
        Joint motion threshold, rad/s (2 deg/s), applied to the stroke rate through the arm
        at gamma = 0.
    rate_lowpass_hz : float
        Corner of the first-order low-pass on the rate, Hz (10).
    build_margin : float
        Factor on the stroke the locked oil needs to reach the set point (1.5; covers a set point
        higher than commanded by up to half the command).

    bias_block_s : float
        Block length of the zero-rate test, s (0.1).
    bias_prior_sigma_radps : float
        Prior 1-sigma of the difference bias, rad/s (sqrt(2) x 0.5 deg/s, research note 1.8).
    bias_block_sigma_radps : float
        Scatter of one quiet block's mean rate about the bias (noise, in-run wander), 1 sigma,
        rad/s (0.1 deg/s; the white part alone is 0.2 deg/s / sqrt(20) = 0.045 deg/s).
    bias_gate_radps : float
        A quiet block's mean rate must lie within this of the estimate (+3 sigma), rad/s (1 deg/s).
    bias_memory_blocks : int
        Memory of the running bias mean, blocks (100 = 10 s of quiet).
    quiet_band_pa : float
        Max - min of dp in a block for "quiet", Pa (3 bar: about 0.008 deg of joint motion).
    quiet_min_setpoint_pa : float
        Both commands at least this for a zero-rate test, Pa (30 bar).
    closed_fraction : float
        |dp| below this fraction of the command counts as "valve shut", - (0.8).
    bias_sigma_factor : float
        The motion threshold is raised by this many bias sigmas, - (3).

    min_setpoint_open_pa : float
        Smallest command at which stuck open is observable, Pa (30 bar, between D0 and D1).
    open_fraction : float
        |dp| below this fraction of the command is stuck-open evidence, - (0.25).
    symmetry_max_angle_rad : float
        The left/right symmetry test runs for |gamma| below this, rad (10 deg).
    symmetry_min_change_pa : float
        The symmetry test runs on consecutive ``bias_block_s`` block means of dp: the other
        damper's mean must change by at least this, Pa (5 bar per block).
    symmetry_ratio : float
        This damper's change below this fraction of the other's is evidence, - (0.1); a
        mirrored change of at least half the other's is counter-evidence.
    slow_valve_tau_s : float
        After a set-point rise the expected pressure floor follows the command with this time
        constant, s (0.5), so that a slow but working valve is not taken for a stuck-open one.
    open_confirm_s : float
        Evidence needed to confirm, s (0.1).
    clear_s : float
        Counter-evidence needed to clear a confirmed stuck-open or stuck-closed fault, s (1.0).

    closed_margin_pa : float
        |dp| above the healthy plateau by this is evidence, Pa (40 bar).
    settle_s : float
        Time after a set-point change before excess pressure or offsets are judged, s (1.0;
        after it a valve with tau = 0.3 s has followed a step to within 4 %).
    closed_confirm_s : float
        Evidence needed to confirm, s (0.1).

    drift_k_pa, drift_h_pa_s : float
        CUSUM reference (6 bar) and decision interval (1.5 bar*s) on the plateau residual.
    drift_memory_s : float
        Memory of the offset estimate in regulating time, s (0.3).
    max_override_pa, max_override_fraction : float
        Offsets are estimated only where the predicted flow override is below
        max(2 bar, 0.1 x command), where the static valve model is most trustworthy.

    step_min_pa : float
        Smallest set-point step that starts a lag fit, Pa (10 bar).
    fit_window_s : float
        Fit window after a step, s (1.5).
    lag_fraction_low, lag_fraction_high : float
        Remaining-step fractions used by the fit, - (0.1, 0.9).
    tau_threshold_s : float
        Fitted time constant above which the valve is sluggish, s (0.1).
    tau_min_samples : int
        Samples needed for a fit (40).

    verify_s : float
        Regulation (or loaded holding) at a command >= D1 needed to call a valve ok, s (0.1).
    emergency_on_stuck_closed : bool
        Also raise the emergency for a stuck-closed valve (default False: the joint is then
        over-damped, not under-damped).
    """

    piston_area_m2: float = HYDRAULICS.piston_area_1_m2  # A1 = A2 (Table 1)
    chamber_volume_m3: float = HYDRAULICS.chamber_volume_m3
    bulk_modulus_pa: float = HYDRAULICS.bulk_modulus_pa
    discharge_coefficient: float = HYDRAULICS.discharge_coefficient
    oil_density_kgpm3: float = HYDRAULICS.oil_density_kgpm3
    orifice_area_max_m2: float = HYDRAULICS.orifice_area_max_m2
    orifice_area_min_m2: float = HYDRAULICS.orifice_area_min_m2
    regulation_range_pa: float = HYDRAULICS.regulation_range_pa
    secondary_relief_pa: float = HYDRAULICS.secondary_relief_pa
    front_mount_spacing_m: float = DAMPER_MOUNTS.front_mount_spacing_m
    rear_mount_spacing_m: float = DAMPER_MOUNTS.rear_mount_spacing_m
    rear_mount_offset_m: float = DAMPER_MOUNTS.rear_mount_offset_m
    pressure_rate_hz: int = int(PRESSURE_RATE_HZ)
    setpoint_rate_hz: int = int(SETPOINT_RATE_HZ)
    gyro_rate_hz: int = int(IMU_RATE_HZ)
    angle_rate_hz: int = int(ANGLE_RATE_HZ)
    external_rate_hz: int = 100  # not a layout channel: whatever grid the caller supplies
    pressure_valid_min_pa: float = bar_to_pa(1.0)
    pressure_valid_max_pa: float = bar_to_pa(249.0)
    rate_source: str = "gyro"
    use_angle: bool = True
    output_period_s: float = CONTROLLER_PERIOD_S
    condition_period_s: float = 0.1
    rate_threshold_radps: float = deg_to_rad(2.0)
    rate_lowpass_hz: float = 10.0
    build_margin: float = 1.5
    bias_block_s: float = 0.1
    bias_prior_sigma_radps: float = math.sqrt(2.0) * deg_to_rad(0.5)
    bias_block_sigma_radps: float = deg_to_rad(0.1)
    bias_gate_radps: float = deg_to_rad(1.0)
    bias_memory_blocks: int = 100
    quiet_band_pa: float = bar_to_pa(3.0)
    quiet_min_setpoint_pa: float = bar_to_pa(30.0)
    closed_fraction: float = 0.8
    bias_sigma_factor: float = 3.0
    min_setpoint_open_pa: float = bar_to_pa(30.0)
    open_fraction: float = 0.25
    symmetry_max_angle_rad: float = deg_to_rad(10.0)
    symmetry_min_change_pa: float = bar_to_pa(5.0)
    symmetry_ratio: float = 0.1
    slow_valve_tau_s: float = 0.5
    open_confirm_s: float = 0.1
    clear_s: float = 1.0
    closed_margin_pa: float = bar_to_pa(40.0)
    settle_s: float = 1.0
    closed_confirm_s: float = 0.1
    drift_k_pa: float = bar_to_pa(6.0)
    drift_h_pa_s: float = bar_to_pa(1.5)
    drift_memory_s: float = 0.3
    max_override_pa: float = bar_to_pa(2.0)
    max_override_fraction: float = 0.1
    step_min_pa: float = bar_to_pa(10.0)
    fit_window_s: float = 1.5
    lag_fraction_low: float = 0.1
    lag_fraction_high: float = 0.9
    tau_threshold_s: float = 0.1
    tau_min_samples: int = 40
    verify_s: float = 0.1
    emergency_on_stuck_closed: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name in ("rate_source", "use_angle", "emergency_on_stuck_closed"):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(f"ValveDiagnosticsParams.{f.name} must be a finite number, "
                                     f"was {v!r}")
            if v < 0:
                raise ParameterError(f"ValveDiagnosticsParams.{f.name} must be >= 0, was {v}")
        for name in ("piston_area_m2", "chamber_volume_m3", "bulk_modulus_pa", "oil_density_kgpm3",
                     "discharge_coefficient", "orifice_area_max_m2", "regulation_range_pa",
                     "front_mount_spacing_m", "rear_mount_spacing_m", "output_period_s",
                     "rate_lowpass_hz", "build_margin", "bias_block_s", "bias_memory_blocks",
                     "bias_prior_sigma_radps", "bias_block_sigma_radps", "slow_valve_tau_s",
                     "drift_memory_s", "fit_window_s", "tau_min_samples"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"ValveDiagnosticsParams.{name} must be positive, was "
                                     f"{getattr(self, name)}")
        for name in ("pressure_rate_hz", "setpoint_rate_hz", "gyro_rate_hz", "angle_rate_hz",
                     "external_rate_hz", "bias_memory_blocks", "tau_min_samples"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v > 0):
                raise ParameterError(f"ValveDiagnosticsParams.{name} must be a positive whole "
                                     f"number, was {v!r}")
        if self.rate_source not in ("gyro", "external"):
            raise ParameterError(f"rate_source must be 'gyro' or 'external', was "
                                 f"{self.rate_source!r}")
        if not 0 < self.lag_fraction_low < self.lag_fraction_high < 1:
            raise ParameterError("need 0 < lag_fraction_low < lag_fraction_high < 1, were "
                                 f"{self.lag_fraction_low}, {self.lag_fraction_high}")
        if not self.pressure_valid_min_pa < self.pressure_valid_max_pa:
            raise ParameterError("pressure_valid_min_pa must be below pressure_valid_max_pa")
        if not self.orifice_area_min_m2 < self.orifice_area_max_m2:
            raise ParameterError("orifice_area_min_m2 must be below orifice_area_max_m2")
        for name, period in (("output_period_s", self.output_period_s),
                             ("bias_block_s", self.bias_block_s)):
            n = period * self.pressure_rate_hz
            if abs(n - round(n)) > 1e-9 or round(n) < 1:
                raise ParameterError(f"{name} ({period} s) must be a whole number of pressure "
                                     f"samples at {self.pressure_rate_hz} Hz")
        ratio = self.condition_period_s / self.output_period_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(f"condition_period_s ({self.condition_period_s} s) must be a "
                                 f"multiple of output_period_s ({self.output_period_s} s)")

    @property
    def mounts(self) -> DamperMounts:
        """The damper mounts these parameters describe (S1, S2, S2D)."""
        return DamperMounts(front_mount_spacing_m=self.front_mount_spacing_m,
                            rear_mount_spacing_m=self.rear_mount_spacing_m,
                            rear_mount_offset_m=self.rear_mount_offset_m)

    @property
    def output_every(self) -> int:
        """Pressure samples per output row."""
        return int(round(self.output_period_s * self.pressure_rate_hz))

    def as_vector(self) -> np.ndarray:
        """The numeric parameters in the kernel's layout (``_P_*``), shape (N_PARAMS,)."""
        geo = DamperGeometry.from_mounts(self.mounts)
        a, b, beta0 = geo.front_radius_m, geo.rear_radius_m, geo.beta0_rad
        v = np.zeros(_N_PARAMS)
        v[_P_A] = a
        v[_P_B] = b
        v[_P_BETA0] = beta0
        v[_P_ARM0] = arm_at(0.0, a, b, beta0)
        v[_P_AREA] = self.piston_area_m2
        v[_P_KX] = locked_stiffness_pa_per_m(self)
        v[_P_CD] = self.discharge_coefficient
        v[_P_RHO] = self.oil_density_kgpm3
        v[_P_AMIN] = self.orifice_area_min_m2
        v[_P_AMAX] = self.orifice_area_max_m2
        v[_P_PREG] = self.regulation_range_pa
        v[_P_RELIEF] = self.secondary_relief_pa
        v[_P_FP] = self.pressure_rate_hz
        v[_P_LP_ALPHA] = 1.0 - math.exp(-2.0 * math.pi * self.rate_lowpass_hz /
                                        self.pressure_rate_hz)
        v[_P_RATE_TH] = self.rate_threshold_radps
        v[_P_MARGIN] = self.build_margin
        v[_P_BLOCK] = round(self.bias_block_s * self.pressure_rate_hz)
        v[_P_SIG0] = self.bias_prior_sigma_radps
        v[_P_SIG_BLK] = self.bias_block_sigma_radps
        v[_P_P_LO] = self.pressure_valid_min_pa
        v[_P_P_HI] = self.pressure_valid_max_pa
        v[_P_GATE] = self.bias_gate_radps
        v[_P_MEM] = self.bias_memory_blocks
        v[_P_QUIET] = self.quiet_band_pa
        v[_P_QUIET_MIN] = self.quiet_min_setpoint_pa
        v[_P_CLOSED_FRAC] = self.closed_fraction
        v[_P_KSIG] = self.bias_sigma_factor if self.rate_source == "gyro" else 0.0
        v[_P_USE_BIAS] = 1.0 if self.rate_source == "gyro" else 0.0
        v[_P_MIN_OPEN] = self.min_setpoint_open_pa
        v[_P_OPEN_FRAC] = self.open_fraction
        v[_P_SYM_ANGLE] = self.symmetry_max_angle_rad
        v[_P_SYM_MIN] = self.symmetry_min_change_pa
        v[_P_SLOW_TAU] = self.slow_valve_tau_s
        v[_P_SYM_RATIO] = self.symmetry_ratio
        v[_P_OPEN_CONF] = self.open_confirm_s
        v[_P_CLEAR] = self.clear_s
        v[_P_CLOSED_MARGIN] = self.closed_margin_pa
        v[_P_SETTLE] = self.settle_s
        v[_P_CLOSED_CONF] = self.closed_confirm_s
        v[_P_DRIFT_K] = self.drift_k_pa
        v[_P_DRIFT_H] = self.drift_h_pa_s
        v[_P_DRIFT_MEM] = self.drift_memory_s
        v[_P_OVR_ABS] = self.max_override_pa
        v[_P_OVR_FRAC] = self.max_override_fraction
        v[_P_STEP_MIN] = self.step_min_pa
        v[_P_FIT_WIN] = self.fit_window_s
        v[_P_F_LO] = self.lag_fraction_low
        v[_P_F_HI] = self.lag_fraction_high
        v[_P_TAU_TH] = self.tau_threshold_s
        v[_P_TAU_N] = self.tau_min_samples
        v[_P_VERIFY] = self.verify_s
        v[_P_EMERG_CLOSED] = 1.0 if self.emergency_on_stuck_closed else 0.0
        v[_P_EVERY] = self.output_every
        return v


(_P_A, _P_B, _P_BETA0, _P_ARM0, _P_AREA, _P_KX, _P_CD, _P_RHO, _P_AMIN, _P_AMAX, _P_PREG,
 _P_RELIEF, _P_FP, _P_LP_ALPHA, _P_RATE_TH, _P_MARGIN, _P_BLOCK, _P_SIG0, _P_GATE, _P_MEM,
 _P_QUIET, _P_QUIET_MIN, _P_CLOSED_FRAC, _P_KSIG, _P_USE_BIAS, _P_MIN_OPEN, _P_OPEN_FRAC,
 _P_SYM_ANGLE, _P_SYM_MIN, _P_SYM_RATIO, _P_OPEN_CONF, _P_CLEAR, _P_CLOSED_MARGIN, _P_SETTLE,
 _P_CLOSED_CONF, _P_DRIFT_K, _P_DRIFT_H, _P_DRIFT_MEM, _P_OVR_ABS, _P_OVR_FRAC, _P_STEP_MIN,
 _P_FIT_WIN, _P_F_LO, _P_F_HI, _P_TAU_TH, _P_TAU_N, _P_VERIFY, _P_EMERG_CLOSED, _P_EVERY,
 _P_SLOW_TAU, _P_SIG_BLK, _P_P_LO, _P_P_HI, _N_PARAMS) = range(54)


# =============================================================================================
# Pure physics: geometry, locked-oil stiffness, the healthy plateau
# =============================================================================================
# The compiled functions below restate the damper arm ([E7.2]) and invert the valve law
# (P25, P27, P28) because numba's cache does not follow calls into other files; their
# references are articulation.plant.DamperGeometry and articulation.plant.orifice_area_m2
# (tests/signal/test_valves.py compares them).


@njit(cache=True)
def arm_at(gamma, a, b, beta0):
    """Left damper's -dS_L/dgamma at articulation gamma (rad), m (spec [E7.1]-[E7.2]).

    ``a b sin(beta) / S`` with ``beta = beta0 - gamma`` and ``S^2 = a^2 + b^2 - 2ab cos(beta)``;
    the right damper's dS_P/dgamma is ``arm_at(-gamma, ...)`` (mirror symmetry).
    """
    beta = beta0 - gamma
    s = math.sqrt(a * a + b * b - 2.0 * a * b * math.cos(beta))
    return a * b * math.sin(beta) / s


def damper_arms_m(gamma_rad, params: ValveDiagnosticsParams | None = None) -> np.ndarray:
    """Moment arms dS_L/dgamma and dS_P/dgamma of the two dampers (spec [E7.1]-[E7.2]).

    Parameters
    ----------
    gamma_rad : float or ndarray, shape (n,)
        Articulation angle, rad (gamma > 0: front unit yawed left, spec 2.1).
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n, 2)
        dS/dgamma of the left and the right damper, m (left negative and right positive at
        gamma = 0, where both are 0.30045 m in magnitude: spec 3.3).
    """
    geo = DamperGeometry.from_mounts((params or ValveDiagnosticsParams()).mounts)
    g = np.atleast_1d(np.asarray(gamma_rad, dtype=float))
    if g.ndim != 1:
        raise DimensionError(f"gamma_rad must be a scalar or 1-D, had shape {g.shape}")
    out = np.empty((g.size, 2))
    _, _, out[:, 0], out[:, 1] = geo.lengths_and_arms(g)
    return out


def stroke_rates_mps(gamma_rad, rate_radps, params: ValveDiagnosticsParams | None = None
                     ) -> np.ndarray:
    """Piston velocities of the two dampers, compression positive (spec [E7.3]).

    ``xdot_i = -(dS_i/dgamma) gamma_dot``; a compressed damper (xdot > 0) builds dp = p2 - p1 > 0
    (chamber 2 is the compressed one, spec 7.2), so the healthy dp has the sign of xdot.

    Parameters
    ----------
    gamma_rad : ndarray, shape (n,)
        Articulation angle, rad.
    rate_radps : ndarray, shape (n,)
        Articulation rate gamma_dot = omega1 - omega2 (paper eq 6), rad/s.
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n, 2)
        Stroke rates of the left and the right damper, m/s.
    """
    rate = np.atleast_1d(np.asarray(rate_radps, dtype=float))
    arms = damper_arms_m(gamma_rad, params)
    if rate.shape != (arms.shape[0],):
        raise DimensionError(f"rate_radps must have shape ({arms.shape[0]},), was {rate.shape}")
    return -arms * rate[:, None]


def locked_stiffness_pa_per_m(params: ValveDiagnosticsParams | None = None) -> float:
    """dp per metre of stroke of a shut damper at mid stroke, Pa/m (eq P23 with Q = 0).

    ``k_x = K_bm A (1/V1 + 1/V2)`` at V1 = V2 = V0: 7.52e9 Pa/m with Table 1 (with the arm
    0.30045 m: 2.26e9 Pa/rad, about 394 bar per degree; both dampers together give the spec's
    k_gamma = 4.63e6 N m/rad, section 3.3). Away from mid stroke k_x is larger, so this is the
    conservative value for the stroke needed to build a pressure.
    """
    p = params or ValveDiagnosticsParams()
    return p.bulk_modulus_pa * p.piston_area_m2 * 2.0 / p.chamber_volume_m3


@njit(cache=True)
def _plateau(p_set, flow, cd, rho, a_min, a_max, p_reg):
    """Healthy |dp| at flow |Q| through a valve set to p_set: inverse of eqs P25, P27, P28."""
    if flow <= 0.0:
        return p_set
    full = 0.5 * rho * (flow / (cd * a_max)) ** 2  # dp with the valve fully open
    if full >= p_set + p_reg:
        return full
    # Solve g(u) = (a_min + k u) cd sqrt(2 (p_set + u) / rho) - Q = 0 for the override u in
    # [0, p_reg]: g is increasing and concave, so Newton from the left converges monotonically.
    k = (a_max - a_min) / p_reg
    u = 0.0
    for _ in range(30):
        p = p_set + u
        if p < 1.0:
            p = 1.0
        root = math.sqrt(2.0 * p / rho)
        area = a_min + k * u
        g = area * cd * root - flow
        if g >= 0.0 and u == 0.0:
            return p_set  # the leakage area alone passes the flow
        dg = k * cd * root + area * cd / (rho * root)
        step = -g / dg
        u += step
        if u > p_reg:
            u = p_reg
        if abs(step) <= 1e-12 * (p_set + u + 1.0):
            break
    return p_set + u


@njit(cache=True)
def _override(dp, flow, cd, rho, a_min, a_max, p_reg):
    """Override dp - p_set of a valve regulating at |dp| with flow |Q| (eqs P25, P27), Pa."""
    if dp <= 0.0 or flow <= 0.0:
        return 0.0
    area = flow / (cd * math.sqrt(2.0 * dp / rho))
    u = (area - a_min) * p_reg / (a_max - a_min)
    return min(max(u, 0.0), p_reg)


@njit(cache=True)
def _plateau_array(p_set, flow, cd, rho, a_min, a_max, p_reg, out):
    for i in range(p_set.shape[0]):
        out[i] = _plateau(p_set[i], flow[i], cd, rho, a_min, a_max, p_reg)


def plateau_pressure_pa(p_set_pa, flow_m3ps, params: ValveDiagnosticsParams | None = None
                        ) -> np.ndarray:
    """Healthy regulated |dp| of a relief valve at a given flow (spec 7.2, eqs P25, P27, P28).

    Solves ``|Q| = C_d A(|dp|) sqrt(2 |dp| / rho)`` with the opening ``A`` rising linearly from
    A_min at p_set to A_max at p_set + p_reg: the quasi-steady plateau of a regulating valve,
    p_set plus the flow-dependent override.

    Parameters
    ----------
    p_set_pa : float or ndarray, shape (n,)
        Valve set point, Pa.
    flow_m3ps : float or ndarray, shape (n,)
        Volume flow through the valve (piston area x stroke rate), m^3/s; sign ignored.
    params : ValveDiagnosticsParams, optional

    Returns
    -------
    ndarray, shape (n,)
        Plateau pressure difference, Pa.
    """
    p = params or ValveDiagnosticsParams()
    ps, q = np.broadcast_arrays(np.atleast_1d(np.asarray(p_set_pa, dtype=float)),
                                np.atleast_1d(np.abs(np.asarray(flow_m3ps, dtype=float))))
    if ps.ndim != 1:
        raise DimensionError(f"p_set_pa and flow_m3ps must be 1-D, had shape {ps.shape}")
    if np.any(ps < 0) or not np.all(np.isfinite(ps)) or not np.all(np.isfinite(q)):
        raise ParameterError("p_set_pa must be finite and >= 0 and flow_m3ps finite")
    out = np.empty(ps.size)
    _plateau_array(np.ascontiguousarray(ps), np.ascontiguousarray(q), p.discharge_coefficient,
                   p.oil_density_kgpm3, p.orifice_area_min_m2, p.orifice_area_max_m2,
                   p.regulation_range_pa, out)
    return out


# =============================================================================================
# The compiled kernel: one pass over the pressure samples of a chunk
# =============================================================================================

# Global state slots.
(_G_LP, _G_LP_INIT, _G_BIAS, _G_NB, _G_BLK_SUM, _G_BLK_CNT, _G_BLK_BAD, _G_BLK_POS,
 _G_CMD_L, _G_CMD_L_OK, _G_CMD_L_NEXT, _G_CMD_P, _G_CMD_P_OK, _G_CMD_P_NEXT,
 _G_RATE, _G_RATE_OK, _G_RATE_NEXT, _G_ANG, _G_ANG_OK, _G_ANG_NEXT, _G_ROW_POS,
 _G_EMERG, _G_BLK_ANG, _G_END) = range(24)
# Per-valve state slots (offset _G_END + valve * _V_N).
(_V_PLAY, _V_S_OPEN, _V_OPEN, _V_S_CLOSED, _V_CLOSED, _V_S_HI, _V_S_LO, _V_DRIFT, _V_OFF,
 _V_N_OFF, _V_GAIN, _V_N_GAIN, _V_STL, _V_STT, _V_N_LAG, _V_N_FAST, _V_STEP, _V_T_STEP,
 _V_P_OLD, _V_P_NEW, _V_LAST_CMD, _V_HAS_CMD, _V_T_CHANGE, _V_T_DOWN, _V_VERIFY, _V_WRONG,
 _V_BLK_MIN, _V_BLK_MAX, _V_BLK_ABS, _V_BLK_CMD, _V_ROW_DP, _V_ROW_N, _V_ROW_REG,
 _V_T_UP, _V_P_BASE, _V_BLK_SUM, _V_BLK_N, _V_BLK_FLOOR, _V_PREV_MEAN, _V_PREV_OK,
 _V_N) = range(41)
N_STATE = _G_END + 2 * _V_N
# Per-valve output columns.
(_O_STATE, _O_CMD, _O_DP, _O_GAIN, _O_OFFSET, _O_TAU, _O_S_OPEN, _O_S_CLOSED, _O_S_HI, _O_S_LO,
 _O_REG, _O_WRONG, _O_VERIFIED, _N_OUT_V) = range(14)
# Global output columns.
_OG_EMERG, _OG_RATE, _OG_BIAS, _OG_BIAS_N, _N_OUT_G = range(5)


def _initial_state() -> np.ndarray:
    """The kernel state of a fresh monitor, shape (N_STATE,)."""
    s = np.zeros(N_STATE)
    for v in range(2):
        o = _G_END + v * _V_N
        s[o + _V_BLK_MIN] = np.inf
        s[o + _V_BLK_MAX] = -np.inf
        s[o + _V_BLK_CMD] = np.inf
        s[o + _V_T_CHANGE] = -np.inf
        s[o + _V_T_DOWN] = -np.inf
        s[o + _V_T_UP] = -np.inf
        s[o + _V_BLK_FLOOR] = np.inf
    s[[_G_CMD_L_NEXT, _G_CMD_P_NEXT, _G_RATE_NEXT, _G_ANG_NEXT]] = -1.0  # set by the first block
    return s


@njit(cache=True)
def _hold(st, slot, vals, valid, k0, j_needed):
    """Zero-order hold: apply the samples of one stream up to grid index j_needed."""
    nxt = int(st[slot + 2])
    while nxt <= j_needed:
        i = nxt - k0
        st[slot] = vals[i]
        st[slot + 1] = 1.0 if valid[i] else 0.0
        nxt += 1
    st[slot + 2] = nxt


@njit(cache=True)
def _hit(st, o, evidence, counter, confirm, clear, dt):
    """Evidence counter with hysteresis: on at ``confirm`` s, off when back at 0."""
    s = st[o]
    if evidence:
        s += dt
    elif counter:
        s -= dt
    cap = confirm + clear
    if s > cap:
        s = cap
    if s < 0.0:
        s = 0.0
    st[o] = s
    if s >= confirm - 1e-12:
        st[o + 1] = 1.0
    elif s <= 0.0:
        st[o + 1] = 0.0


@njit(cache=True)
def _bias_sigma(n_blocks, P):
    """1-sigma of the bias estimate after n zero-rate blocks: prior combined with n means."""
    return 1.0 / math.sqrt(1.0 / P[_P_SIG0] ** 2 + n_blocks / P[_P_SIG_BLK] ** 2)


@njit(cache=True)
def _floor(st, o, cmd, t, tau):
    """Lowest pressure a working valve reaches by t after the last set-point rise, Pa."""
    t_up = st[o + _V_T_UP]
    if t - t_up > 40.0 * tau:  # no rise yet (t_up = -inf), or long settled (e^-40)
        return cmd
    base = st[o + _V_P_BASE]
    return cmd - (cmd - base) * math.exp(-(t - t_up) / tau)


@njit(cache=True)
def _block_symmetry(st, P, block, use_angle):
    """Left/right symmetry at a block end (stuck-open path without joint motion).

    With both valves shut, the joint's motion strokes both dampers by nearly equal amounts
    (arms within about 25 % for |gamma| < 10 deg, spec [E7.2]), so the block means of dp change
    by mirrored amounts. A damper whose mean does not move while the other's does, and which
    holds no pressure, has a valve that lets the oil through.

    The other damper's change counts only while it *builds* pressure (its mean moves away from
    zero). A valve that sticks open while its damper holds pressure lets that pressure go at
    once: then the faulty damper's own mean falls by several bar while the healthy one's barely
    moves, which would otherwise convict the healthy valve (the demo's bus-1 at 240 s, a held
    4.4 bar released).
    """
    dt_blk = block / P[_P_FP]
    full = st[_G_END + _V_BLK_N] == block and st[_G_END + _V_N + _V_BLK_N] == block
    means = np.empty(2)
    for v in range(2):
        o = _G_END + v * _V_N
        means[v] = st[o + _V_BLK_SUM] / block if full else 0.0
    usable = (full and use_angle and st[_G_BLK_ANG] <= P[_P_SYM_ANGLE]
              and st[_G_END + _V_PREV_OK] > 0.0 and st[_G_END + _V_N + _V_PREV_OK] > 0.0)
    for v in range(2):
        o = _G_END + v * _V_N
        ow = _G_END + (1 - v) * _V_N
        ev = False
        ctr = False
        if (usable and st[o + _V_BLK_CMD] >= P[_P_MIN_OPEN]
                and st[ow + _V_BLK_CMD] >= P[_P_MIN_OPEN]):
            c_self = means[v] - st[o + _V_PREV_MEAN]
            c_other = means[1 - v] - st[ow + _V_PREV_MEAN]
            builds = abs(means[1 - v]) > abs(st[ow + _V_PREV_MEAN])
            if abs(c_other) >= P[_P_SYM_MIN] and builds:
                if (abs(c_self) <= P[_P_SYM_RATIO] * abs(c_other)
                        and st[o + _V_BLK_ABS] < P[_P_OPEN_FRAC] * st[o + _V_BLK_FLOOR]):
                    ev = True
                elif c_self * c_other < 0.0 and abs(c_self) >= 0.5 * abs(c_other):
                    ctr = True
        _hit(st, o + _V_S_OPEN, ev, ctr, P[_P_OPEN_CONF], P[_P_CLEAR], dt_blk)
        if ctr and st[o + _V_S_OPEN] <= 0.0:
            st[o + _V_VERIFY] += dt_blk  # mirrored elastic pressure: the valve holds oil
    for v in range(2):
        o = _G_END + v * _V_N
        st[o + _V_PREV_MEAN] = means[v]
        st[o + _V_PREV_OK] = 1.0 if full else 0.0


@njit(cache=True)
def _run(st, P, n0, p1L, p2L, p1P, p2P, ok1L, ok2L, ok1P, ok2P,
         cmdL, cmdL_ok, cmdL_k0, fcmd, cmdP, cmdP_ok, cmdP_k0,
         rate, rate_ok, rate_k0, frate, ang, ang_ok, ang_k0, fang, use_angle,
         out_t, out_v, out_g):
    """Process pressure samples n0 .. n0 + len - 1; returns the number of output rows written.

    Every aux stream must hold every sample with grid index <= floor(n f_aux / f_p) for the
    last n (the wrapper checks); its array starts at the stream's next unapplied index.
    """
    fp = int(P[_P_FP])
    dt = 1.0 / fp
    every = int(P[_P_EVERY])
    block = int(P[_P_BLOCK])
    a = P[_P_A]
    b = P[_P_B]
    beta0 = P[_P_BETA0]
    arm0 = P[_P_ARM0]
    area = P[_P_AREA]
    kx = P[_P_KX]
    lo = P[_P_P_LO]
    hi = P[_P_P_HI]
    rows = 0
    dps = np.empty(2)
    oks = np.empty(2)
    cmds = np.empty(2)
    cmd_oks = np.empty(2)
    xd = np.empty(2)
    for i in range(p1L.shape[0]):
        n = n0 + i
        t = n * dt
        # -- zero-order hold of the slower streams onto the pressure grid
        _hold(st, _G_CMD_L, cmdL, cmdL_ok, cmdL_k0, (n * fcmd) // fp)
        _hold(st, _G_CMD_P, cmdP, cmdP_ok, cmdP_k0, (n * fcmd) // fp)
        _hold(st, _G_RATE, rate, rate_ok, rate_k0, (n * frate) // fp)
        if use_angle:
            _hold(st, _G_ANG, ang, ang_ok, ang_k0, (n * fang) // fp)
        raw_ok = st[_G_RATE_OK] > 0.0
        if raw_ok:
            r = st[_G_RATE] - st[_G_BIAS]
            if st[_G_LP_INIT] == 0.0:
                st[_G_LP] = r
                st[_G_LP_INIT] = 1.0
            else:
                st[_G_LP] += P[_P_LP_ALPHA] * (r - st[_G_LP])
        rate_ok_now = raw_ok and st[_G_LP_INIT] > 0.0
        gd = st[_G_LP]
        gam = st[_G_ANG] if (use_angle and st[_G_ANG_OK] > 0.0) else 0.0
        angle_known = (not use_angle) or st[_G_ANG_OK] > 0.0
        dps[0] = p2L[i] - p1L[i]
        dps[1] = p2P[i] - p1P[i]
        # both chambers valid and unsaturated (no cavitation in the model, spec 14.4)
        oks[0] = 1.0 if (ok1L[i] and ok2L[i] and lo < p1L[i] < hi and lo < p2L[i] < hi) else 0.0
        oks[1] = 1.0 if (ok1P[i] and ok2P[i] and lo < p1P[i] < hi and lo < p2P[i] < hi) else 0.0
        cmds[0] = st[_G_CMD_L]
        cmds[1] = st[_G_CMD_P]
        cmd_oks[0] = st[_G_CMD_L_OK]
        cmd_oks[1] = st[_G_CMD_P_OK]
        sig_b = _bias_sigma(st[_G_NB], P)
        th = (P[_P_RATE_TH] + P[_P_KSIG] * sig_b) * arm0  # stroke-rate threshold, m/s
        # stroke rates, compression positive (spec [E7.3]); arms from [E7.2]. Every arm is
        # below a (the front mount's distance from the pivot), so below th / a neither damper
        # moves and the small-angle arm is good enough for the (tiny) flow.
        if abs(gd) * a > th:
            xd[0] = arm_at(gam, a, b, beta0) * gd
            xd[1] = -arm_at(-gam, a, b, beta0) * gd
        else:
            xd[0] = arm0 * gd
            xd[1] = -arm0 * gd
        for v in range(2):
            o = _G_END + v * _V_N
            dp = dps[v]
            cmd = cmds[v]
            good = oks[v] > 0.0 and cmd_oks[v] > 0.0
            # block statistics for the zero-rate test
            if good:
                if dp < st[o + _V_BLK_MIN]:
                    st[o + _V_BLK_MIN] = dp
                if dp > st[o + _V_BLK_MAX]:
                    st[o + _V_BLK_MAX] = dp
                if abs(dp) > st[o + _V_BLK_ABS]:
                    st[o + _V_BLK_ABS] = abs(dp)
                if cmd < st[o + _V_BLK_CMD]:
                    st[o + _V_BLK_CMD] = cmd
                st[o + _V_BLK_SUM] += dp
                st[o + _V_BLK_N] += 1.0
            else:
                st[_G_BLK_BAD] = 1.0
            if not good:
                continue
            st[o + _V_ROW_DP] += dp
            st[o + _V_ROW_N] += 1.0
            # set-point changes: start a lag fit on a large step, restart the settle clocks
            if st[o + _V_HAS_CMD] == 0.0:
                st[o + _V_HAS_CMD] = 1.0
                st[o + _V_LAST_CMD] = cmd
            elif cmd != st[o + _V_LAST_CMD]:
                old = st[o + _V_LAST_CMD]
                if abs(cmd - old) >= P[_P_STEP_MIN]:
                    st[o + _V_STEP] = 1.0
                    st[o + _V_T_STEP] = t
                    st[o + _V_P_OLD] = old
                    st[o + _V_P_NEW] = cmd
                else:
                    st[o + _V_STEP] = 0.0
                st[o + _V_T_CHANGE] = t
                if cmd < old:
                    st[o + _V_T_DOWN] = t
                else:
                    # the floor restarts from where it was, so rises in quick succession stay slow
                    st[o + _V_P_BASE] = _floor(st, o, old, t, P[_P_SLOW_TAU])
                    st[o + _V_T_UP] = t
                st[o + _V_LAST_CMD] = cmd
            settled = t - st[o + _V_T_CHANGE] >= P[_P_SETTLE] - 1e-12
            settled_down = t - st[o + _V_T_DOWN] >= P[_P_SETTLE] - 1e-12
            # build-up (play operator on the stroke in excess of the threshold)
            x = xd[v]
            sgn = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
            bound = P[_P_MARGIN] * cmd / kx
            moving = rate_ok_now and angle_known and abs(x) > th
            if moving:
                st[o + _V_PLAY] += x * dt
            if st[o + _V_PLAY] > bound:
                st[o + _V_PLAY] = bound
            elif st[o + _V_PLAY] < -bound:
                st[o + _V_PLAY] = -bound
            reg = moving and cmd > 0.0 and st[o + _V_PLAY] * sgn >= bound * (1.0 - 1e-9)
            dpe = dp * sgn
            # the healthy plateau (never below cmd) matters only while regulating or above cmd
            phat = cmd
            if reg or abs(dp) > cmd + P[_P_CLOSED_MARGIN]:
                phat = _plateau(cmd, area * abs(x), P[_P_CD], P[_P_RHO], P[_P_AMIN], P[_P_AMAX],
                                P[_P_PREG])
            # -- stuck open (motion path): regulation expected but no pressure. After a
            #    set-point rise the expectation follows a slow valve's response (floor).
            floor = _floor(st, o, cmd, t, P[_P_SLOW_TAU])
            if floor < st[o + _V_BLK_FLOOR]:
                st[o + _V_BLK_FLOOR] = floor
            ev_open = False
            ctr_open = False
            if cmd >= P[_P_MIN_OPEN] and reg:
                if abs(dp) < P[_P_OPEN_FRAC] * floor:
                    ev_open = True
                elif dpe >= 0.5 * floor:
                    ctr_open = True
            _hit(st, o + _V_S_OPEN, ev_open, ctr_open, P[_P_OPEN_CONF], P[_P_CLEAR], dt)
            # -- stuck closed: well above the healthy plateau with the command settled
            observable_closed = cmd + P[_P_CLOSED_MARGIN] < P[_P_RELIEF]
            ev_closed = observable_closed and settled_down and abs(dp) > phat + P[_P_CLOSED_MARGIN]
            ctr_closed = reg and abs(dpe - phat) < 0.5 * P[_P_CLOSED_MARGIN]
            _hit(st, o + _V_S_CLOSED, ev_closed, ctr_closed and not ev_closed,
                 P[_P_CLOSED_CONF], P[_P_CLEAR], dt)
            # -- plateau statistics while regulating
            if reg:
                st[o + _V_ROW_REG] += 1.0
                if dpe < -0.5 * cmd:
                    st[o + _V_WRONG] += dt  # wrong-sign plateau: chamber channels swapped?
                else:
                    st[o + _V_N_GAIN] += 1.0
                    wg = max(1.0 / st[o + _V_N_GAIN], dt / P[_P_DRIFT_MEM])
                    st[o + _V_GAIN] += wg * (dpe / cmd - st[o + _V_GAIN])
                    small_override = phat - cmd <= max(P[_P_OVR_ABS], P[_P_OVR_FRAC] * cmd)
                    if settled and small_override:
                        res = dpe - phat
                        st[o + _V_N_OFF] += 1.0
                        wo = max(1.0 / st[o + _V_N_OFF], dt / P[_P_DRIFT_MEM])
                        st[o + _V_OFF] += wo * (res - st[o + _V_OFF])
                        h = P[_P_DRIFT_H]
                        k = P[_P_DRIFT_K]
                        st[o + _V_S_HI] = min(max(0.0, st[o + _V_S_HI] + (res - k) * dt), 2.0 * h)
                        st[o + _V_S_LO] = min(max(0.0, st[o + _V_S_LO] + (-res - k) * dt), 2.0 * h)
                        if st[o + _V_S_HI] >= h or st[o + _V_S_LO] >= h:
                            st[o + _V_DRIFT] = 1.0
                        elif st[o + _V_S_HI] <= 0.0 and st[o + _V_S_LO] <= 0.0:
                            st[o + _V_DRIFT] = 0.0
                        if cmd >= P[_P_MIN_OPEN] and abs(res) < k:
                            st[o + _V_VERIFY] += dt
                    # -- first-order lag after a set-point step
                    if st[o + _V_STEP] > 0.0:
                        ts = t - st[o + _V_T_STEP]
                        if ts > P[_P_FIT_WIN]:
                            st[o + _V_STEP] = 0.0
                        elif ts > 0.0:
                            # the set point in effect behind the measured plateau: dp minus the
                            # override the measured dp and flow imply (eqs P25, P27 solved for
                            # p_set), so that the lag is not biased by the override's dependence
                            # on the pressure level
                            p_eff = dpe - _override(dpe, area * abs(x), P[_P_CD], P[_P_RHO],
                                                    P[_P_AMIN], P[_P_AMAX], P[_P_PREG])
                            f = (p_eff - st[o + _V_P_NEW]) / (st[o + _V_P_OLD] - st[o + _V_P_NEW])
                            if P[_P_F_LO] <= f <= P[_P_F_HI]:
                                st[o + _V_STL] += ts * math.log(f)
                                st[o + _V_STT] += ts * ts
                                st[o + _V_N_LAG] += 1.0
                            elif f < P[_P_F_LO]:
                                st[o + _V_N_FAST] += 1.0
            elif st[o + _V_STEP] > 0.0 and t - st[o + _V_T_STEP] > P[_P_FIT_WIN]:
                st[o + _V_STEP] = 0.0
        # -- zero-rate test at block ends: both valves shut, pressures steady
        st[_G_BLK_POS] += 1.0
        if raw_ok:
            st[_G_BLK_SUM] += st[_G_RATE]
            st[_G_BLK_CNT] += 1.0
        if use_angle:
            if angle_known:
                if abs(gam) > st[_G_BLK_ANG]:
                    st[_G_BLK_ANG] = abs(gam)
            else:
                st[_G_BLK_ANG] = np.inf
        if st[_G_BLK_POS] >= block:
            _block_symmetry(st, P, block, use_angle)
            quiet = st[_G_BLK_BAD] == 0.0 and st[_G_BLK_CNT] == block and P[_P_USE_BIAS] > 0.0
            for v in range(2):
                o = _G_END + v * _V_N
                c = st[o + _V_BLK_CMD]
                if not (c >= P[_P_QUIET_MIN] and st[o + _V_BLK_ABS] <= P[_P_CLOSED_FRAC] * c
                        and st[o + _V_BLK_MAX] - st[o + _V_BLK_MIN] <= P[_P_QUIET]):
                    quiet = False
                st[o + _V_BLK_MIN] = np.inf
                st[o + _V_BLK_MAX] = -np.inf
                st[o + _V_BLK_ABS] = 0.0
                st[o + _V_BLK_CMD] = np.inf
                st[o + _V_BLK_SUM] = 0.0
                st[o + _V_BLK_N] = 0.0
                st[o + _V_BLK_FLOOR] = np.inf
            st[_G_BLK_ANG] = 0.0
            if quiet:
                m = st[_G_BLK_SUM] / st[_G_BLK_CNT]
                if abs(m - st[_G_BIAS]) <= P[_P_GATE] + 3.0 * sig_b:
                    st[_G_NB] += 1.0
                    wb = max(1.0 / st[_G_NB], 1.0 / P[_P_MEM])
                    st[_G_BIAS] += wb * (m - st[_G_BIAS])
            st[_G_BLK_POS] = 0.0
            st[_G_BLK_SUM] = 0.0
            st[_G_BLK_CNT] = 0.0
            st[_G_BLK_BAD] = 0.0
        # -- output row at the end of every output period
        st[_G_ROW_POS] += 1.0
        if st[_G_ROW_POS] >= every:
            emerg = False
            for v in range(2):
                o = _G_END + v * _V_N
                cmd = cmds[v]
                n_lag = st[o + _V_N_LAG]
                tau = math.nan
                if n_lag >= P[_P_TAU_N] and st[o + _V_STL] < 0.0:
                    tau = -st[o + _V_STT] / st[o + _V_STL]
                elif st[o + _V_N_FAST] >= P[_P_TAU_N]:
                    tau = 0.0
                sluggish = n_lag >= P[_P_TAU_N] and tau >= P[_P_TAU_TH]
                verified = st[o + _V_VERIFY] >= P[_P_VERIFY] - 1e-12
                if st[o + _V_OPEN] > 0.0:
                    code = _OPEN
                    emerg = True
                elif st[o + _V_CLOSED] > 0.0:
                    code = _CLOSED
                    if P[_P_EMERG_CLOSED] > 0.0:
                        emerg = True
                elif sluggish:
                    code = _SLUGGISH
                elif st[o + _V_DRIFT] > 0.0:
                    code = _DRIFT
                elif cmd_oks[v] > 0.0 and cmd < P[_P_MIN_OPEN]:
                    code = _NOT_OBS
                elif verified:
                    code = _OK
                else:
                    code = _UNKNOWN
                nrow = st[o + _V_ROW_N]
                out_v[rows, v, _O_STATE] = code
                out_v[rows, v, _O_CMD] = cmd if cmd_oks[v] > 0.0 else math.nan
                out_v[rows, v, _O_DP] = st[o + _V_ROW_DP] / nrow if nrow > 0 else math.nan
                out_v[rows, v, _O_GAIN] = st[o + _V_GAIN] if st[o + _V_N_GAIN] > 0 else math.nan
                out_v[rows, v, _O_OFFSET] = st[o + _V_OFF] if st[o + _V_N_OFF] > 0 else math.nan
                out_v[rows, v, _O_TAU] = tau
                out_v[rows, v, _O_S_OPEN] = st[o + _V_S_OPEN]
                out_v[rows, v, _O_S_CLOSED] = st[o + _V_S_CLOSED]
                out_v[rows, v, _O_S_HI] = st[o + _V_S_HI]
                out_v[rows, v, _O_S_LO] = st[o + _V_S_LO]
                out_v[rows, v, _O_REG] = st[o + _V_ROW_REG] / every
                out_v[rows, v, _O_WRONG] = st[o + _V_WRONG]
                out_v[rows, v, _O_VERIFIED] = 1.0 if verified else 0.0
                st[o + _V_ROW_DP] = 0.0
                st[o + _V_ROW_N] = 0.0
                st[o + _V_ROW_REG] = 0.0
            st[_G_EMERG] = 1.0 if emerg else 0.0
            out_t[rows] = (n + 1) * dt
            out_g[rows, _OG_EMERG] = st[_G_EMERG]
            out_g[rows, _OG_RATE] = gd if rate_ok_now else math.nan
            out_g[rows, _OG_BIAS] = st[_G_BIAS]
            out_g[rows, _OG_BIAS_N] = st[_G_NB]
            rows += 1
            st[_G_ROW_POS] = 0.0
    return rows


# =============================================================================================
# Output
# =============================================================================================


@dataclass(frozen=True)
class ValveDiagnostics:
    """Rows of the valve diagnostics on the grid t_k = k * output_period_s.

    Each row summarises the pressure samples stamped in [t_k - output_period_s, t_k). Per-valve
    arrays have shape (n, 2), column 0 the left valve, column 1 the right.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Row times, s (vehicle clock).
    state : ndarray of int8, shape (n, 2)
        :class:`ValveState` codes.
    setpoint_pa : ndarray, shape (n, 2)
        Commanded set point at the row end, Pa (NaN when unknown).
    dp_pa : ndarray, shape (n, 2)
        Mean dp = p2 - p1 over the row, Pa.
    gain : ndarray, shape (n, 2)
        Pressure gain: regulated plateau (dp with the sign of the stroke) over the command,
        running mean over regulating samples (about 1 when healthy, 0 stuck open), - .
    offset_pa : ndarray, shape (n, 2)
        Plateau minus the healthy plateau with the command settled (set-point drift), Pa.
    time_constant_s : ndarray, shape (n, 2)
        First-order lag fitted after set-point steps, s (0: follows faster than resolved;
        NaN: not enough data).
    open_cusum_s, closed_cusum_s : ndarray, shape (n, 2)
        Stuck-open / stuck-closed evidence counters, s (confirmed at the confirm time).
    drift_cusum_high_pa_s, drift_cusum_low_pa_s : ndarray, shape (n, 2)
        One-sided CUSUMs of the plateau residual, Pa*s.
    regulating_fraction : ndarray, shape (n, 2)
        Fraction of the row's samples with regulation expected, - .
    wrong_sign_s : ndarray, shape (n, 2)
        Time spent regulating with the wrong sign of dp (swapped chamber channels), s.
    verified : ndarray of bool, shape (n, 2)
        The valve has been seen regulating (or holding load) correctly at a command >= D1.
    emergency : ndarray of bool, shape (n,)
        Joint-malfunction emergency state (paper section 2.4; spec 11.1).
    rate_radps : ndarray, shape (n,)
        Low-pass filtered, bias-corrected articulation rate at the row end, rad/s.
    rate_bias_radps : ndarray, shape (n,)
        Estimated bias of the gyro difference, rad/s.
    bias_blocks : ndarray, shape (n,)
        Zero-rate blocks the bias estimate rests on.
    """

    t_s: np.ndarray
    state: np.ndarray
    setpoint_pa: np.ndarray
    dp_pa: np.ndarray
    gain: np.ndarray
    offset_pa: np.ndarray
    time_constant_s: np.ndarray
    open_cusum_s: np.ndarray
    closed_cusum_s: np.ndarray
    drift_cusum_high_pa_s: np.ndarray
    drift_cusum_low_pa_s: np.ndarray
    regulating_fraction: np.ndarray
    wrong_sign_s: np.ndarray
    verified: np.ndarray
    emergency: np.ndarray
    rate_radps: np.ndarray
    rate_bias_radps: np.ndarray
    bias_blocks: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @classmethod
    def from_kernel(cls, t: np.ndarray, ov: np.ndarray, og: np.ndarray) -> ValveDiagnostics:
        return cls(
            t_s=t, state=ov[:, :, _O_STATE].astype(np.int8), setpoint_pa=ov[:, :, _O_CMD],
            dp_pa=ov[:, :, _O_DP], gain=ov[:, :, _O_GAIN], offset_pa=ov[:, :, _O_OFFSET],
            time_constant_s=ov[:, :, _O_TAU], open_cusum_s=ov[:, :, _O_S_OPEN],
            closed_cusum_s=ov[:, :, _O_S_CLOSED], drift_cusum_high_pa_s=ov[:, :, _O_S_HI],
            drift_cusum_low_pa_s=ov[:, :, _O_S_LO], regulating_fraction=ov[:, :, _O_REG],
            wrong_sign_s=ov[:, :, _O_WRONG], verified=ov[:, :, _O_VERIFIED] > 0.0,
            emergency=og[:, _OG_EMERG] > 0.0, rate_radps=og[:, _OG_RATE],
            rate_bias_radps=og[:, _OG_BIAS], bias_blocks=og[:, _OG_BIAS_N])

    @classmethod
    def concatenate(cls, parts) -> ValveDiagnostics:
        """Rows of consecutive outputs joined in order."""
        parts = list(parts)
        if not parts:
            return _empty_output()
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                      for f in fields(cls)})


def _empty_output() -> ValveDiagnostics:
    return ValveDiagnostics.from_kernel(np.zeros(0), np.zeros((0, 2, _N_OUT_V)),
                                        np.zeros((0, _N_OUT_G)))


# =============================================================================================
# Streaming wrapper
# =============================================================================================


_PRESSURES = tuple(pressure_channel_id(side, k) for side in SIDES for k in (1, 2))
_SETPOINTS = tuple(setpoint_channel_id(side) for side in SIDES)
_GYROS = tuple(imu_channel_id(unit, "gyro_z") for unit in IMU_UNITS)
_ANGLE = ANGLE_PRIMARY_ID


class _Pending:
    """Unprocessed samples of one regular stream: values, validity, grid index of the first."""

    __slots__ = ("k0", "values", "valid")

    def __init__(self) -> None:
        self.k0 = -1  # unknown until the first block
        self.values = np.zeros(0)
        self.valid = np.zeros(0, dtype=bool)

    @property
    def end(self) -> int:
        """One past the last received grid index (-1 before the first block)."""
        return self.k0 + self.values.size if self.k0 >= 0 else -1

    def append(self, name: str, block: Block) -> None:
        values = np.asarray(block.values, dtype=float)
        if values.ndim != 1:
            raise DimensionError(f"{name}: values must be 1-D, had shape {values.shape}")
        k0 = int(block.k0)
        if k0 < 0:
            raise DataError(f"{name}: block needs its grid index k0 (>= 0), was {k0}")
        if self.k0 >= 0 and k0 != self.end:
            raise DataError(f"{name}: block starts at grid index {k0}, expected {self.end} "
                            f"(a gap or an overlap in the stream)")
        valid = np.isfinite(values)  # non-finite samples count as missing
        if block.valid is not None:
            mask = np.asarray(block.valid, dtype=bool)
            if mask.shape != values.shape:
                raise DimensionError(f"{name}: valid must have shape {values.shape}, was "
                                     f"{mask.shape}")
            valid &= mask
        if not valid.all():
            values = np.where(valid, values, 0.0)
        if self.k0 < 0:
            self.k0 = k0
        if self.values.size == 0:  # the usual case: the buffer was consumed, no copy needed
            self.values, self.valid = values, valid
        else:
            self.values = np.concatenate((self.values, values))
            self.valid = np.concatenate((self.valid, valid))

    def drop_before(self, k: int) -> None:
        """Forget samples with grid index < k."""
        if self.k0 < 0 or k <= self.k0:
            return
        cut = min(k - self.k0, self.values.size)
        self.values = self.values[cut:]
        self.valid = self.valid[cut:]
        self.k0 += cut

    def own(self) -> None:
        """Copy buffered samples that are views of someone else's memory."""
        if self.values.size and not self.values.flags.owndata:
            self.values = self.values.copy()
        if self.valid.size and not self.valid.flags.owndata:
            self.valid = self.valid.copy()

    def to_dict(self) -> dict:
        return {"k0": int(self.k0), "values": self.values.copy(), "valid": self.valid.copy()}

    @classmethod
    def from_dict(cls, d: Mapping) -> _Pending:
        p = cls()
        p.k0 = int(d["k0"])
        p.values = np.asarray(d["values"], dtype=float).copy()
        p.valid = np.asarray(d["valid"], dtype=bool).copy()
        if p.values.shape != p.valid.shape or p.values.ndim != 1:
            raise DataError("valve monitor checkpoint: pending values and valid differ in shape")
        return p


class ValveMonitor:
    """Streaming valve diagnostics for one vehicle (see the module docstring).

    Feed regular channel blocks (``articulation.batches.Block`` with ``k0`` set, as in a
    validated :class:`~articulation.batches.Batch`) with :meth:`process`, or whole batches with
    :meth:`process_batch`. Channels used: ``pressure.<side>.chamber<1|2>`` (Pa, absolute),
    ``valve.<side>.setpoint`` (Pa), ``imu.front.gyro_z`` and ``imu.rear.gyro_z`` (rad/s;
    or ``rate.external`` with ``rate_source="external"``) and ``angle.primary`` (rad, with
    ``use_angle``). Samples are processed once every stream has covered their time; the rest is
    buffered, so outputs do not depend on how the streams were cut.

    Parameters
    ----------
    params : ValveDiagnosticsParams, optional
    """

    def __init__(self, params: ValveDiagnosticsParams | None = None):
        self.params = params or ValveDiagnosticsParams()
        self._P = self.params.as_vector()
        self._reset()

    def _reset(self) -> None:
        self._state = _initial_state()
        self._next_n = -1  # next pressure grid index to process
        self._pending = {name: _Pending() for name in self._required()}
        self._gyro_diff = _Pending()

    def _required(self) -> tuple[str, ...]:
        p = self.params
        names = _PRESSURES + _SETPOINTS
        names += _GYROS if p.rate_source == "gyro" else (EXTERNAL_RATE_KEY,)
        if p.use_angle:
            names += (_ANGLE,)
        return names

    def _rate_of(self, name: str) -> int:
        p = self.params
        if name in _PRESSURES:
            return p.pressure_rate_hz
        if name in _SETPOINTS:
            return p.setpoint_rate_hz
        if name in _GYROS:
            return p.gyro_rate_hz
        if name == EXTERNAL_RATE_KEY:
            return p.external_rate_hz
        return p.angle_rate_hz

    # -- input --------------------------------------------------------------------------------

    def process_batch(self, batch: Batch, external_rate: Block | None = None) -> ValveDiagnostics:
        """Process a validated batch (:func:`articulation.batches.validate`).

        A channel the diagnostics need but the batch lacks is taken as missing (invalid) over
        the batch's interval, so a silent sensor never stalls the monitor.

        Parameters
        ----------
        batch : Batch
        external_rate : Block, optional
            The external articulation rate (rad/s) on its grid at ``external_rate_hz``, when
            ``rate_source="external"``; missing means invalid over the batch.
        """
        blocks = {}
        for name in self._required():
            src = external_rate if name == EXTERNAL_RATE_KEY else batch.blocks.get(name)
            if src is None or src.k0 < 0:
                k0, k1 = grid_range(batch.t_start_s, batch.t_end_s, self._rate_of(name))
                src = Block(np.zeros(k1 - k0), np.zeros(k1 - k0, dtype=bool), k0)
            blocks[name] = src
        return self.process(blocks)

    def process(self, blocks: Mapping[str, Block]) -> ValveDiagnostics:
        """Append blocks (channel id -> Block with ``k0``) and process every ready sample.

        Raises
        ------
        DataError
            For a gap or an overlap in a stream, or a block without its grid index.
        """
        for name, block in blocks.items():
            if name not in self._pending:
                continue  # channels the diagnostics do not use
            self._pending[name].append(name, block)
        if self.params.rate_source == "gyro":
            self._pair_gyros()
        return self._advance()

    def _pair_gyros(self) -> None:
        front, rear = (self._pending[g] for g in _GYROS)
        if front.k0 < 0 or rear.k0 < 0:
            return
        start = max(front.k0, rear.k0)
        front.drop_before(start)
        rear.drop_before(start)
        n = min(front.values.size, rear.values.size)
        if n == 0:
            return
        diff = Block(front.values[:n] - rear.values[:n], front.valid[:n] & rear.valid[:n],
                     start if self._gyro_diff.k0 < 0 else self._gyro_diff.end)
        if self._gyro_diff.k0 >= 0 and start != self._gyro_diff.end:
            raise DataError("gyro streams lost their alignment")
        self._gyro_diff.append("gyro difference", diff)
        front.drop_before(start + n)
        rear.drop_before(start + n)

    def _aux(self) -> list[tuple[_Pending, int]]:
        p = self.params
        rate = (self._gyro_diff, p.gyro_rate_hz) if p.rate_source == "gyro" else (
            self._pending[EXTERNAL_RATE_KEY], p.external_rate_hz)
        aux = [(self._pending[_SETPOINTS[0]], p.setpoint_rate_hz),
               (self._pending[_SETPOINTS[1]], p.setpoint_rate_hz), rate]
        if p.use_angle:
            aux.append((self._pending[_ANGLE], p.angle_rate_hz))
        return aux

    def _advance(self) -> ValveDiagnostics:
        p = self.params
        fp = p.pressure_rate_hz
        pres = [self._pending[c] for c in _PRESSURES]
        if any(x.k0 < 0 for x in pres):
            return _empty_output()
        start = max(x.k0 for x in pres) if self._next_n < 0 else self._next_n
        for x in pres:
            x.drop_before(start)
        if any(x.k0 != start for x in pres):  # a chamber channel starts later: wait for it
            return _empty_output()
        end = min(x.end for x in pres)
        aux = self._aux()
        for stream, fa in aux:
            if stream.k0 < 0:
                return _empty_output()
            end = min(end, (stream.end * fp - 1) // fa + 1)  # last n with floor(n fa/fp) < end
        if end <= start:
            return _empty_output()
        st = self._state
        for (stream, _), slot in zip(aux, (_G_CMD_L, _G_CMD_P, _G_RATE, _G_ANG), strict=False):
            if st[slot + 2] < 0:
                st[slot + 2] = stream.k0  # first block of that stream: nothing held before it
            stream.drop_before(int(st[slot + 2]))
        count = end - start
        sl = slice(0, count)
        max_rows = count // p.output_every + 2
        out_t = np.empty(max_rows)
        out_v = np.empty((max_rows, 2, _N_OUT_V))
        out_g = np.empty((max_rows, _N_OUT_G))
        cmd_l, cmd_p, rate = aux[0][0], aux[1][0], aux[2][0]
        ang = aux[3][0] if p.use_angle else _Pending()
        empty = np.zeros(0)
        rows = _run(
            st, self._P, start,
            pres[0].values[sl], pres[1].values[sl], pres[2].values[sl], pres[3].values[sl],
            pres[0].valid[sl], pres[1].valid[sl], pres[2].valid[sl], pres[3].valid[sl],
            cmd_l.values, cmd_l.valid, cmd_l.k0, p.setpoint_rate_hz,
            cmd_p.values, cmd_p.valid, cmd_p.k0,
            rate.values, rate.valid, rate.k0, aux[2][1],
            ang.values if p.use_angle else empty,
            ang.valid if p.use_angle else np.zeros(0, dtype=bool),
            ang.k0 if p.use_angle else 0, p.angle_rate_hz, p.use_angle,
            out_t, out_v, out_g)
        for x in pres:
            x.drop_before(end)
        for (stream, _), slot in zip(aux, (_G_CMD_L, _G_CMD_P, _G_RATE, _G_ANG), strict=False):
            stream.drop_before(int(st[slot + 2]))
        self._next_n = end
        for x in (*pres, *(stream for stream, _ in aux)):
            x.own()  # leftovers must not alias the caller's arrays
        return ValveDiagnostics.from_kernel(out_t[:rows], out_v[:rows], out_g[:rows])

    # -- queries ------------------------------------------------------------------------------

    @property
    def emergency(self) -> bool:
        """Joint-malfunction emergency state at the last output row (spec 11.1)."""
        return bool(self._state[_G_EMERG] > 0.0)

    @property
    def processed_until_s(self) -> float:
        """Time up to which pressure samples have been processed, s (-inf before any)."""
        return -math.inf if self._next_n < 0 else self._next_n / self.params.pressure_rate_hz

    # -- checkpoint ---------------------------------------------------------------------------

    def state_dict(self) -> dict:
        """Plain data (numbers, lists, numpy arrays) restoring this monitor exactly."""
        return {"version": 1, "params": asdict(self.params), "state": self._state.copy(),
                "next_n": int(self._next_n),
                "pending": {k: v.to_dict() for k, v in self._pending.items()},
                "gyro_diff": self._gyro_diff.to_dict()}

    def load_state_dict(self, d: Mapping) -> None:
        """Restore a :meth:`state_dict`; its parameters must equal this monitor's."""
        if d.get("version") != 1:
            raise DataError(f"valve monitor checkpoint version must be 1, was {d.get('version')!r}")
        if dict(d["params"]) != asdict(self.params):
            raise DataError("valve monitor checkpoint was made with other parameters")
        state = np.asarray(d["state"], dtype=float)
        if state.shape != (N_STATE,):
            raise DataError(f"valve monitor checkpoint state must have shape ({N_STATE},), "
                            f"was {state.shape}")
        if set(d["pending"]) != set(self._required()):
            raise DataError("valve monitor checkpoint streams differ from this configuration")
        self._state = state.copy()
        self._next_n = int(d["next_n"])
        self._pending = {k: _Pending.from_dict(v) for k, v in d["pending"].items()}
        self._gyro_diff = _Pending.from_dict(d["gyro_diff"])

    @classmethod
    def from_state_dict(cls, d: Mapping) -> ValveMonitor:
        """A monitor restored from :meth:`state_dict` (parameters taken from the checkpoint)."""
        params = dict(d["params"])
        mon = cls(ValveDiagnosticsParams(**params))
        mon.load_state_dict(d)
        return mon


def diagnose_valves(blocks: Mapping[str, Block], params: ValveDiagnosticsParams | None = None
                    ) -> ValveDiagnostics:
    """Valve diagnostics of whole streams in one call (a fresh :class:`ValveMonitor`)."""
    return ValveMonitor(params).process(blocks)


# =============================================================================================
# Alarm-engine inputs
# =============================================================================================

_PRIORITY = {"stuck_open": Priority.CRITICAL, "stuck_closed": Priority.HIGH,
             "sluggish": Priority.MEDIUM, "drift": Priority.MEDIUM}
_STATE_OF = {"stuck_open": ValveState.STUCK_OPEN, "stuck_closed": ValveState.STUCK_CLOSED,
             "sluggish": ValveState.SLUGGISH, "drift": ValveState.DRIFT}


def valve_alarm_policies() -> dict[str, AlarmPolicy]:
    """Alarm policies for :func:`valve_conditions`' ids ``valve_<side>.<kind>``.

    The detector's evidence counters already confirm and clear with hysteresis, so no delays
    and no deadband are added; ``stuck_open`` watches a falling value (the pressure gain).
    """
    pol = {}
    for side in SIDES:
        for kind in FAULT_KINDS:
            direction = Direction.FALLING if kind == "stuck_open" else Direction.RISING
            pol[f"valve_{side}.{kind}"] = AlarmPolicy(direction=direction, deadband_fraction=0.0)
    return pol


def valve_conditions(diag: ValveDiagnostics, params: ValveDiagnosticsParams | None = None
                     ) -> list[Condition]:
    """Conditions for the alarm engine, one per valve and fault kind every condition period.

    Alarm ids ``valve_<side>.<kind>`` with kind in :data:`FAULT_KINDS`; priorities: stuck open
    CRITICAL (loss of damping), stuck closed HIGH, sluggish and drift MEDIUM. ``value`` is the
    indicator of the kind (pressure gain, -; evidence counter, s; time constant, s; offset,
    Pa). A stuck-open or stuck-closed condition is ``valid`` only where that fault is
    observable (command >= ``min_setpoint_open_pa``, resp. command + margin below the secondary
    relief) or already active, so the alarm is suppressed by design elsewhere.

    Parameters
    ----------
    diag : ValveDiagnostics
    params : ValveDiagnosticsParams, optional
        The parameters the diagnostics ran with (for the condition grid and observability).

    Returns
    -------
    list of Condition
        Sorted by (time, alarm id).
    """
    p = params or ValveDiagnosticsParams()
    k = np.rint(diag.t_s / p.output_period_s).astype(np.int64)
    every = int(round(p.condition_period_s / p.output_period_s))
    rows = np.flatnonzero(k % every == 0)
    out = []
    for r in rows.tolist():
        t = float(diag.t_s[r])
        for v, side in enumerate(SIDES):
            code = int(diag.state[r, v])
            cmd = float(diag.setpoint_pa[r, v])
            known = math.isfinite(cmd)
            values = {"stuck_open": float(diag.gain[r, v]),
                      "stuck_closed": float(diag.closed_cusum_s[r, v]),
                      "sluggish": float(diag.time_constant_s[r, v]),
                      "drift": float(diag.offset_pa[r, v])}
            observable = {"stuck_open": known and cmd >= p.min_setpoint_open_pa,
                          "stuck_closed": known and cmd + p.closed_margin_pa
                          < p.secondary_relief_pa,
                          "sluggish": True, "drift": True}
            for kind in FAULT_KINDS:
                active = code == _STATE_OF[kind]
                out.append(Condition(f"valve_{side}.{kind}", t, active, values[kind],
                                     _PRIORITY[kind], bool(active or observable[kind])))
    out.sort(key=lambda c: (c.t_s, c.alarm_id))
    return out
