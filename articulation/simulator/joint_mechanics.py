"""Local mechanics of the articulation's wearing members: compliant DOFs with play.

The vehicle model treats the joint as a perfect pin (vehicle-model spec section 17.7); the paper's
section 4 names the members that wear: the rolling bearing, two metalastiks, two bumping blocks
and two damper mountings. Here each monitored member gets a *relative* degree of freedom between
its two structural sides (side A, side B of ``articulation.layout``), per monitored axis:

    m·ẍ + c(x)·ẋ + F_s(x; k, clearance) = F_load(t) − m·a_base(t)

* ``x = r_B − r_A`` is the displacement of side B relative to side A along the member's layout
  axes (all members are on the rear body in the layout, so axes are those of the rear-unit frame
  F2, vehicle-model spec 2.1). The modal mass ``m`` and the nominal natural frequency ``f`` of
  :mod:`articulation.layout` give the stiffness ``k = m·(2πf)²``; damping ``c = 2ζ·m·2πf``.
* ``F_s`` is a dead-zone (backlash) spring: zero inside the clearance, linear outside. For the
  dual-axis members the clearance is a circle in the x–y plane of diameter ``clearance``
  (a radial gap) and the spring is the gradient of ``V = ½·eᵀKe`` with the penetration
  ``e = r − (clearance/2)·r̂``, so it is conservative even when ``kx ≠ ky``. For one-axis members
  it is ``k·(|x| − clearance/2)·sgn x``. The damper acts only while in contact ("contact
  damping"); inside the gap only ``gap_damping_fraction·c`` remains (lubricant film, rubbing).
* Wear keeps ``c`` (the rubber's viscous part), so a softer member has a higher ζ.
* ``F_load`` is the force the vehicle model transmits through the member (spec section 8.4 pin
  force; damper force (P24); end-stop moment [E7.5]) acting on side B; ``a_base`` is the
  road-induced vibration of side A (:mod:`articulation.simulator.road`), which the rigid planar
  model does not contain.

Sensor convention (paper eq 29 and the text after it: a pair of accelerometers per member):
side A reads the rigid-body acceleration of its body point (vehicle-model spec [E14.1]) plus
the road vibration ``a_base``; side B reads the same plus ``ẍ``. Hence
**sensor_B − sensor_A = ẍ_rel** whatever the sensor layer does with ``a_base`` (adding it to
both channels, or to neither, keeps the difference). The outputs give ``x``, ``ẋ``, ``ẍ``
(all m, m/s, m/s², shape (n_samples, n_axes)), the base acceleration, and contact / impact flags.

Wear enters through ``severity(t)`` per member, in the physical unit of the member's wear mode
(the same convention as ``articulation.simulator.faults``, so ``Fault.severity_at(t_s)`` plugs in
directly): bearing play and mount wear add clearance (m; the mount's is the lost motion of its
rubber eye); metalastik wear is the fraction of stiffness lost, ``k·(1 − severity)``, and past a
crack onset opens a radial play (cracking, debonding: sensors note 4.3); bumper wear is the
block thickness lost (m), which moves the contact to a larger articulation angle and makes the
thinner block stiffer (harder, shorter pulse: sensors note 4.4). A zero severity leaves every
output bit-for-bit unchanged.

Integration: fixed-step classical RK4 at the input sample rate, with ``n_sub`` sub-steps chosen
so that ``ω_max·h ≤ 0.3`` (RK4 is stable to ω·h ≈ 2.8; at 0.3 its per-step amplitude error is
≈ (ωh)⁶/144 ≈ 5e-6). With the default frequencies (≤ 25 Hz) and 1 kHz, ``n_sub = 1``. Loads are
interpolated linearly inside a step; clearance and stiffness are held at the step's start value.
The loop is compiled with numba (``@njit(cache=True)``) because the recursion is sequential.
Members whose block is linear (no clearance, constant stiffness) run in one shared kernel with
their axes side by side (:func:`_integrate_linear`), which the processor overlaps; it executes
each member's own statements, so the results are those of :func:`simulate_member` bit for bit.

Magnitudes and their sources are collected in ``docs/joint-mechanics.md``; [E] marks an
engineering estimate, "note" refers to the project's research note on sensors and estimation
(``sensors-and-estimation.md``), "CM note" to the one on condition-monitoring anchors.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numba import njit

from articulation.errors import DimensionError, ParameterError, SimulationError
from articulation.layout import BUMPER_LATERAL_OFFSET_M, Layout, default_layout
from articulation.plant import DAMPER_MOUNTS, DamperMounts
from articulation.simulator.parameters import ModelOptions

#: Monitored members (ids shared with :mod:`articulation.layout`).
MEMBER_IDS = ("bearing", "metalastik_left", "metalastik_right", "bumper_left", "bumper_right",
              "mount_left", "mount_right")

#: Meanings of a member's ``severity`` (unit): added clearance (m), fraction of stiffness lost
#: (-), bumper block thickness lost (m). Same as ``articulation.simulator.faults``.
WEAR_MODES = ("play", "stiffness_loss", "lost_thickness")

#: RK4 sub-step rule: ω_max·h stays at or below this (see module docstring).
MAX_OMEGA_STEP = 0.3

_VEHICLE_OPTIONS = ModelOptions()


# ------------------------------------------------------------------------------------------
# Parameters
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class WearLimits:
    """Warning / action / stop limits of one wear quantity (condition-monitoring note 2.3 ladder).

    Attributes
    ----------
    quantity : str
        Name of the physical wear quantity, with its unit suffix, e.g. ``"radial_play_m"``.
    warning, action, stop : float
        Limits in the quantity's unit, strictly increasing.
    """

    quantity: str
    warning: float
    action: float
    stop: float

    def __post_init__(self) -> None:
        if not (0 <= self.warning < self.action < self.stop and math.isfinite(self.stop)):
            raise ParameterError(
                f"wear limits of {self.quantity!r} must satisfy 0 <= warning < action < stop, "
                f"were {self.warning}, {self.action}, {self.stop}")


@dataclass(frozen=True, slots=True)
class MemberParameters:
    """One member's local DOF: modal mass, nominal frequency per axis, damping, play, wear.

    The stiffness is *derived*: ``k = m·(2πf)²`` per axis, with ``f`` the layout's nominal local
    natural frequency (the monitor uses the same number for x = a/ω², paper eq 29), so the two
    can never disagree.

    Attributes
    ----------
    member : str
        Member id (one of :data:`MEMBER_IDS`).
    axes : tuple of str
        Layout axes, ``("x", "y")`` (dual-axis, radial clearance) or ``("x",)``.
    frequency_hz : tuple of float
        Nominal (undamped, no-play, unworn) natural frequency per axis, Hz, shape (n_axes,).
    effective_mass_kg : float
        Modal mass of the relative mode, kg (> 0).
    damping_ratio : float
        Contact damping ratio ζ of every axis, dimensionless, in [0, 1).
    clearance_new_m : float
        Clearance (play, full width: ±clearance/2 of free travel) of a new member, m, ≥ 0.
    contact_stiffness_factor : float
        Engaged stiffness beyond the clearance as a multiple of ``k``, dimensionless (> 0).
        1 (all defaults): once the gap closes the member's own elastic element carries the
        load, so the layout frequency holds. Values > 1 model a hard (metal-to-metal) contact
        for sensitivity studies; the sub-step rule follows the stiffer value.
    gap_damping_fraction : float
        Damping left inside the gap as a fraction of ``c``, dimensionless, in [0, 1].
    wear_mode : str
        What ``severity`` means (see :data:`WEAR_MODES`): ``"play"`` (added clearance, m),
        ``"stiffness_loss"`` (fraction of stiffness lost, in [0, 1]) or ``"lost_thickness"``
        (bumper block thickness lost, m; acts on the load, :func:`bumper_contact_force`).
    crack_onset_loss : float
        ``stiffness_loss`` mode: loss at which play starts to open, in [0, 1) [E: 0.3].
    play_at_full_loss_m : float
        ``stiffness_loss`` mode: clearance at total loss, m, growing linearly from the onset
        [E: 2 mm, the research note's working deflection of a bushing that no longer holds].
    min_stiffness_fraction : float
        ``stiffness_loss`` mode: floor of the remaining stiffness, in (0, 1] [E: 0.05, the metal
        sleeves still meet across the gap]; keeps a destroyed bushing bounded.
    wear_limits : WearLimits or None
        The member's wear ladder in the unit of :func:`wear_quantity`.
    """

    member: str
    axes: tuple[str, ...]
    frequency_hz: tuple[float, ...]
    effective_mass_kg: float
    damping_ratio: float
    clearance_new_m: float = 0.0
    contact_stiffness_factor: float = 1.0
    gap_damping_fraction: float = 0.02
    wear_mode: str = "play"
    crack_onset_loss: float = 0.3
    play_at_full_loss_m: float = 2.0e-3
    min_stiffness_fraction: float = 0.05
    wear_limits: WearLimits | None = None

    def __post_init__(self) -> None:
        if len(self.axes) not in (1, 2) or len(self.frequency_hz) != len(self.axes):
            raise DimensionError(
                f"{self.member}: axes must have 1 or 2 entries and frequency_hz one per axis, "
                f"were {self.axes} and {self.frequency_hz}")
        if not all(math.isfinite(f) and f > 0 for f in self.frequency_hz):
            raise ParameterError(f"{self.member}: frequency_hz must be positive, was "
                                 f"{self.frequency_hz}")
        checks = (
            ("effective_mass_kg", self.effective_mass_kg > 0),
            ("damping_ratio", 0 <= self.damping_ratio < 1),
            ("clearance_new_m", self.clearance_new_m >= 0),
            ("contact_stiffness_factor", self.contact_stiffness_factor > 0),
            ("gap_damping_fraction", 0 <= self.gap_damping_fraction <= 1),
            ("crack_onset_loss", 0 <= self.crack_onset_loss < 1),
            ("play_at_full_loss_m", self.play_at_full_loss_m >= 0),
            ("min_stiffness_fraction", 0 < self.min_stiffness_fraction <= 1),
        )
        if self.wear_mode not in WEAR_MODES:
            raise ParameterError(f"{self.member}: wear_mode must be one of {WEAR_MODES}, was "
                                 f"{self.wear_mode!r}")
        for name, ok in checks:
            value = getattr(self, name)
            if not (ok and math.isfinite(value)):
                raise ParameterError(f"{self.member}: {name} out of range, was {value}")

    @property
    def n_axes(self) -> int:
        """Number of monitored axes (1 or 2)."""
        return len(self.axes)

    @property
    def angular_frequency_rad_s(self) -> np.ndarray:
        """Nominal ω = 2πf per axis, rad/s, shape (n_axes,)."""
        return 2.0 * np.pi * np.asarray(self.frequency_hz, dtype=float)

    @property
    def stiffness_n_per_m(self) -> np.ndarray:
        """Derived stiffness k = m·ω² per axis, N/m, shape (n_axes,)."""
        return self.effective_mass_kg * self.angular_frequency_rad_s ** 2

    @property
    def damping_n_s_per_m(self) -> np.ndarray:
        """Contact damping c = 2ζ·m·ω per axis, N·s/m, shape (n_axes,)."""
        return 2.0 * self.damping_ratio * self.effective_mass_kg * self.angular_frequency_rad_s

    def nominal_frequency_hz(self, axis: str) -> float:
        """Nominal local natural frequency along ``axis``, Hz (the layout's value)."""
        if axis not in self.axes:
            raise ParameterError(f"{self.member} has no axis {axis!r}; axes are {self.axes}")
        return float(self.frequency_hz[self.axes.index(axis)])


# Member magnitudes (docs/joint-mechanics.md explains each): modal mass, ζ, play, wear.
# Masses put k = m(2πf)² inside the note's 10–100 kN/mm bushing class (note 4.1, 4.3) and keep the
# elastic deflection under the largest vehicle-model loads within a few mm.
_MM = 1e-3
_MEMBER_DEFAULTS: dict[str, dict] = {
    # note 4.2: play new 0.05 mm, advisory 0.5 mm, limit 1.0 mm; CM note 2.3 ladder: stop 2.0 mm
    "bearing": {"effective_mass_kg": 3000.0, "damping_ratio": 0.05,
                "clearance_new_m": 0.05 * _MM, "wear_mode": "play",
                "wear_limits": WearLimits("radial_play_m", 0.5 * _MM, 1.0 * _MM, 2.0 * _MM)},
    # note 4.3: stiffness loss 10–30 % first, then cracking / debonding brings play
    "metalastik": {"effective_mass_kg": 2000.0, "damping_ratio": 0.08,
                   "wear_mode": "stiffness_loss",
                   "wear_limits": WearLimits("stiffness_loss_fraction", 0.10, 0.20, 0.30)},
    # note 4.4: lost motion of the rubber eye 0 -> 1–2 mm at the limit
    "mount": {"effective_mass_kg": 1500.0, "damping_ratio": 0.08, "wear_mode": "play",
              "wear_limits": WearLimits("lost_motion_m", 0.5 * _MM, 1.0 * _MM, 2.0 * _MM)},
    # note 4.4: thinner block, later and harder contact [E: 60 mm block, stop at half of it]
    "bumper": {"effective_mass_kg": 2000.0, "damping_ratio": 0.05,
               "wear_mode": "lost_thickness",
               "wear_limits": WearLimits("lost_thickness_m", 10.0 * _MM, 20.0 * _MM, 30.0 * _MM)},
}


def _member_kind(member: str) -> str:
    if member not in MEMBER_IDS:
        raise ParameterError(f"member must be one of {MEMBER_IDS}, was {member!r}")
    return member.split("_")[0]


def default_member_parameters(member: str, axes: tuple[str, ...] | None = None,
                              frequency_hz: tuple[float, ...] | None = None) -> MemberParameters:
    """Default parameters of one member, frequencies and axes from the default layout.

    Parameters
    ----------
    member : str
        One of :data:`MEMBER_IDS`.
    axes, frequency_hz : tuple, optional
        Override the layout's axes and nominal frequencies (Hz, one per axis).

    Returns
    -------
    MemberParameters
    """
    kind = _member_kind(member)
    if axes is None or frequency_hz is None:
        comp = default_layout().component(member)
        axes = comp.axes if axes is None else axes
        frequency_hz = comp.nominal_frequency_hz if frequency_hz is None else frequency_hz
    return MemberParameters(member=member, axes=tuple(axes), frequency_hz=tuple(frequency_hz),
                            **_MEMBER_DEFAULTS[kind])


def member_parameters_from_layout(layout: Layout) -> dict[str, MemberParameters]:
    """Parameters of every monitored member, axes and nominal frequencies taken from ``layout``.

    Parameters
    ----------
    layout : articulation.layout.Layout

    Returns
    -------
    dict of str to MemberParameters
        Keyed by member id, in :data:`MEMBER_IDS` order.
    """
    out = {}
    for member in MEMBER_IDS:
        comp = layout.component(member)
        out[member] = default_member_parameters(member, comp.axes, comp.nominal_frequency_hz)
    return out


def default_joint_parameters() -> dict[str, MemberParameters]:
    """:func:`member_parameters_from_layout` of the default layout."""
    return member_parameters_from_layout(default_layout())


def nominal_frequency_hz(member: str, axis: str,
                         parameters: Mapping[str, MemberParameters] | None = None) -> float:
    """Nominal local natural frequency of a member along an axis, Hz.

    Parameters
    ----------
    member : str
        Member id.
    axis : str
        Layout axis (``"x"`` or ``"y"``).
    parameters : mapping, optional
        Member parameters; default :func:`default_joint_parameters` (i.e. the layout's value).
    """
    params = default_joint_parameters() if parameters is None else parameters
    if member not in params:
        raise ParameterError(f"unknown member {member!r}; known: {sorted(params)}")
    return params[member].nominal_frequency_hz(axis)


# ------------------------------------------------------------------------------------------
# Wear: severity -> physical change (pure, vectorised)
# ------------------------------------------------------------------------------------------

def _severity_series(severity, n_samples: int, what: str, wear_mode: str = "play"
                     ) -> np.ndarray:
    s = np.asarray(0.0 if severity is None else severity, dtype=float)
    if s.ndim == 0:
        s = np.full(n_samples, float(s))
    if s.shape != (n_samples,):
        raise DimensionError(f"severity of {what} must be a scalar or shape ({n_samples},), "
                             f"was {s.shape}")
    if not (np.all(np.isfinite(s)) and np.all(s >= 0)):
        raise ParameterError(f"severity of {what} must be finite and >= 0")
    if wear_mode == "stiffness_loss" and np.any(s > 1):
        raise ParameterError(f"severity of {what} is a stiffness-loss fraction: must be <= 1")
    return s


def clearance_m(params: MemberParameters, severity) -> np.ndarray:
    """Clearance (full play width) at a severity, m.

    ``play`` mode: ``clearance_new + severity``. ``stiffness_loss`` mode:
    ``clearance_new + play_at_full_loss·clip((loss − onset)/(1 − onset), 0, 1)``.
    ``lost_thickness`` mode: ``clearance_new`` (the wear acts on the contact load).

    Parameters
    ----------
    params : MemberParameters
    severity : array_like
        Severity in the unit of ``params.wear_mode``, any shape.

    Returns
    -------
    numpy.ndarray
        Clearance, m, same shape as ``severity``.
    """
    s = np.asarray(severity, dtype=float)
    if params.wear_mode == "play":
        return params.clearance_new_m + s
    if params.wear_mode == "stiffness_loss":
        onset = params.crack_onset_loss
        growth = np.clip((s - onset) / (1.0 - onset), 0.0, 1.0)
        return params.clearance_new_m + params.play_at_full_loss_m * growth
    return np.full_like(s, params.clearance_new_m)


def stiffness_scale(params: MemberParameters, severity) -> np.ndarray:
    """Stiffness multiplier, dimensionless, same shape as ``severity``.

    ``max(1 − loss, min_stiffness_fraction)`` in ``stiffness_loss`` mode, 1 otherwise.
    """
    s = np.asarray(severity, dtype=float)
    if params.wear_mode == "stiffness_loss":
        return np.maximum(1.0 - s, params.min_stiffness_fraction)
    return np.ones_like(s)


def lost_thickness_m(params: MemberParameters, severity) -> np.ndarray:
    """Bumper block thickness lost, m: the severity in ``lost_thickness`` mode, else 0."""
    s = np.asarray(severity, dtype=float)
    return s if params.wear_mode == "lost_thickness" else np.zeros_like(s)


def wear_quantity(params: MemberParameters, severity) -> np.ndarray:
    """The member's wear quantity (``params.wear_limits.quantity``) at a severity, SI.

    Radial play and lost motion are the total clearance (m); stiffness loss is the fraction;
    lost thickness is m. Compare it with ``params.wear_limits``.
    """
    if params.wear_limits is None:
        raise ParameterError(f"{params.member} has no wear limits")
    q = params.wear_limits.quantity
    if q in ("radial_play_m", "lost_motion_m"):
        return clearance_m(params, severity)
    if q == "stiffness_loss_fraction":
        return 1.0 - stiffness_scale(params, severity)
    if q == "lost_thickness_m":
        return lost_thickness_m(params, severity)
    raise ParameterError(f"{params.member}: unknown wear quantity {q!r}")


# ------------------------------------------------------------------------------------------
# Loads from the vehicle model (pure, vectorised)
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class BumperGeometry:
    """End-stop contact of one bumping block (vehicle-model spec 3.2 and [E7.5]).

    Attributes
    ----------
    side : int
        +1 for the left block (closed by γ > 0, a left turn: the inner side), −1 for the right.
    lever_arm_m : float
        Distance of the contact from the pivot, m (layout's bumper lateral offset, 0.60 m).
    block_thickness_m : float
        Elastomer thickness when new, m [E: 60 mm; the fault catalogue allows 50 mm lost].
    gamma_stop_rad : float
        Articulation angle at which a new block is touched, rad (spec 3.2: 50°).
    k_stop_nm_per_rad : float
        Rotational stiffness of a new block about the pivot, N·m/rad (spec 3.2: 5e6).
    c_stop_nms_per_rad : float
        Rotational contact damping, N·m·s/rad (spec 3.2: 2e5).
    """

    side: int
    lever_arm_m: float = BUMPER_LATERAL_OFFSET_M
    block_thickness_m: float = 0.060
    gamma_stop_rad: float = _VEHICLE_OPTIONS.gamma_stop_rad
    k_stop_nm_per_rad: float = _VEHICLE_OPTIONS.k_stop_nm_per_rad
    c_stop_nms_per_rad: float = _VEHICLE_OPTIONS.c_stop_nms_per_rad

    def __post_init__(self) -> None:
        if self.side not in (1, -1):
            raise ParameterError(f"BumperGeometry.side must be +1 or -1, was {self.side}")
        for name in ("lever_arm_m", "block_thickness_m", "gamma_stop_rad", "k_stop_nm_per_rad"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"BumperGeometry.{name} must be positive, was "
                                     f"{getattr(self, name)}")
        if self.c_stop_nms_per_rad < 0:
            raise ParameterError(f"BumperGeometry.c_stop_nms_per_rad must be >= 0, was "
                                 f"{self.c_stop_nms_per_rad}")


def default_bumper_geometry(member: str) -> BumperGeometry:
    """The geometry of ``"bumper_left"`` (side +1) or ``"bumper_right"`` (side −1)."""
    if member not in ("bumper_left", "bumper_right"):
        raise ParameterError(f"member must be 'bumper_left' or 'bumper_right', was {member!r}")
    return BumperGeometry(side=1 if member == "bumper_left" else -1)


def _series(name: str, value, n_samples: int | None = None, n_cols: int | None = None):
    a = np.asarray(value, dtype=float)
    want_ndim = 1 if n_cols is None else 2
    if a.ndim != want_ndim or (n_cols is not None and a.shape[1] != n_cols) or (
            n_samples is not None and a.shape[0] != n_samples):
        shape = "(n_samples,)" if n_cols is None else f"(n_samples, {n_cols})"
        raise DimensionError(f"{name} must have shape {shape} with n_samples="
                             f"{n_samples if n_samples is not None else 'any'}, was {a.shape}")
    # the sum of finite values is finite unless it overflows: one reduction, no boolean
    # temporary; the exact test only when the sum says "maybe"
    if not math.isfinite(float(np.add.reduce(a, axis=None))) and not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be finite")
    return a


def bumper_contact_force(gamma_rad, gamma_rate_rad_s, geometry: BumperGeometry,
                         lost_thickness_m=0.0) -> np.ndarray:
    """Contact force on a bumping block from the articulation motion, N (compression ≥ 0).

    A new block reproduces the vehicle model's end stop ([E7.5]):
    ``F·r = k_stop·(|γ| − γ_stop) + c_stop·sgn(γ)·γ̇`` on the block of the side of γ, i.e.
    ``F = −side·M_stop/r``. A block that has lost thickness ``h`` is touched later, at
    ``γ_free = γ_stop + h/r``, and, being thinner with the same area, is stiffer:
    ``k = k_stop·t0/(t0 − h)`` (a compressed pad's rate is E·A/t). Tension is impossible,
    so the force is clipped at zero (the vehicle model's unclipped M_stop can pull briefly on
    a fast rebound; this is the only difference at h = 0).

    Parameters
    ----------
    gamma_rad : array_like, shape (n_samples,)
        Articulation angle γ, rad (vehicle-model state 3).
    gamma_rate_rad_s : array_like, shape (n_samples,)
        Articulation rate γ̇, rad/s.
    geometry : BumperGeometry
    lost_thickness_m : float or array_like, shape (n_samples,)
        Block thickness lost, m, in [0, block_thickness).

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
        Contact force pressing the block, N.
    """
    g = _series("gamma_rad", gamma_rad)
    gd = _series("gamma_rate_rad_s", gamma_rate_rad_s, g.size)
    h = np.broadcast_to(np.asarray(lost_thickness_m, dtype=float), g.shape)
    t0 = geometry.block_thickness_m
    if not (np.all(h >= 0) and np.all(h < t0)):
        raise ParameterError(f"lost_thickness_m must lie in [0, block thickness {t0} m)")
    r = geometry.lever_arm_m
    closing = geometry.side * g  # > 0 when γ turns towards this block
    penetration = closing - (geometry.gamma_stop_rad + h / r)
    k = geometry.k_stop_nm_per_rad * t0 / (t0 - h)
    moment = k * penetration + geometry.c_stop_nms_per_rad * geometry.side * gd
    return np.where(penetration > 0, np.maximum(moment, 0.0), 0.0) / r


def bumper_contact_force_from_moment(moment_stop_nm, gamma_rad,
                                     geometry: BumperGeometry) -> np.ndarray:
    """Contact force on a new block from the vehicle model's end-stop moment, N.

    ``F = max(0, −side·M_stop)/r`` on the samples where γ is on this block's side
    (``side·γ > 0``), zero elsewhere. M_stop is the moment on the front unit ([E7.5]); it is
    not clipped in the vehicle model, so on a fast rebound it can change sign while the other
    block is still the one in contact: the side test keeps that from reaching this block.

    Parameters
    ----------
    moment_stop_nm : array_like, shape (n_samples,)
        End-stop moment on the front unit, N·m (vehicle-model output ``moment_stop``).
    gamma_rad : array_like, shape (n_samples,)
        Articulation angle, rad.
    geometry : BumperGeometry

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
    """
    m = _series("moment_stop_nm", moment_stop_nm)
    g = _series("gamma_rad", gamma_rad, m.size)
    pressing = np.maximum(-geometry.side * m, 0.0)
    return np.where(geometry.side * g > 0, pressing, 0.0) / geometry.lever_arm_m


def rotate_front_to_rear(vector_f1, gamma_rad) -> np.ndarray:
    """Components in the rear-unit frame F2 of vectors given in F1: ``R(γ)·v`` (spec 2.1).

    Parameters
    ----------
    vector_f1 : array_like, shape (n_samples, 2)
    gamma_rad : array_like, shape (n_samples,)

    Returns
    -------
    numpy.ndarray, shape (n_samples, 2)
    """
    g = _series("gamma_rad", gamma_rad)
    v = _series("vector_f1", vector_f1, g.size, 2)
    c, s = np.cos(g), np.sin(g)
    return np.column_stack((c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1]))


def mount_load_x(damper_force_n, gamma_rad, side: int,
                 mounts: DamperMounts = DAMPER_MOUNTS) -> np.ndarray:
    """Body-x (F2) component of the damper force on its rear-unit mounting, N.

    The damper pushes its rear mount B away from the front mount A when in compression
    (spec 2.2, (P24)): the force on the eye is ``F·(B − A)/|B − A|`` with B = (−S2D, ±S2/2)
    and A = R(γ)·(0, ±S1/2) relative to the pivot in F2 (spec 7.1). The layout monitors the
    mounts along body x, so that component is the member load (the eye's radial play gives the
    same lost motion in every radial direction).

    Parameters
    ----------
    damper_force_n : array_like, shape (n_samples,)
        Damper force, compression positive, N (vehicle-model ``force_L`` or ``force_P``).
    gamma_rad : array_like, shape (n_samples,)
        Articulation angle, rad.
    side : int
        +1 left damper (L), −1 right damper (P).
    mounts : articulation.plant.DamperMounts
        S1, S2, S2D (Table 1); default :data:`articulation.plant.DAMPER_MOUNTS`.

    Returns
    -------
    numpy.ndarray, shape (n_samples,)
    """
    if side not in (1, -1):
        raise ParameterError(f"side must be +1 or -1, was {side}")
    g = _series("gamma_rad", gamma_rad)
    f = _series("damper_force_n", damper_force_n, g.size)
    s1, s2, s2d = (mounts.front_mount_spacing_m, mounts.rear_mount_spacing_m,
                   mounts.rear_mount_offset_m)
    ax, ay = -np.sin(g) * side * s1 / 2, np.cos(g) * side * s1 / 2
    bx, by = -s2d, side * s2 / 2
    return f * (bx - ax) / np.hypot(bx - ax, by - ay)


def member_loads(pin_force_n, damper_force_n, gamma_rad, gamma_rate_rad_s, *,
                 severity: Mapping | None = None,
                 parameters: Mapping[str, MemberParameters] | None = None,
                 metalastik_share: float = 0.5,
                 bumper_geometry: Mapping[str, BumperGeometry] | None = None,
                 mounts: DamperMounts = DAMPER_MOUNTS,
                 cos_gamma=None, sin_gamma=None) -> dict[str, np.ndarray]:
    """Force on side B of every member along its layout axes (rear-unit frame F2), N.

    * **bearing**: the pin force (spec 8.4) rotated into F2: the rear ring is pushed by the rear
      unit with the force it passes to the front unit.
    * **metalastiks**: the turntable's rear frame is carried by the left and right bushings in
      parallel (layout: between the joint's rear frame and the rear unit), in series with the
      bearing; each takes ``metalastik_share`` (default ½) of the same force. The yaw moment
      goes through the dampers and end stops, not through the bushings.
    * **mounts**: :func:`mount_load_x` of ``force_L`` / ``force_P``.
    * **bumpers**: the contact force of :func:`bumper_contact_force` (with the member's lost
      thickness from ``severity``) pushes the block rearward, i.e. along −x of F2.

    The numbers are those of :func:`rotate_front_to_rear`, :func:`mount_load_x` and
    :func:`bumper_contact_force` (the same expressions, evaluated in one compiled pass).

    Parameters
    ----------
    pin_force_n : array_like, shape (n_samples, 2)
        Pin force on the front unit in F1, N (vehicle-model ``pin_force_x``, ``pin_force_y``).
    damper_force_n : array_like, shape (n_samples, 2)
        Damper forces (left L, right P), compression positive, N.
    gamma_rad, gamma_rate_rad_s : array_like, shape (n_samples,)
        Articulation angle, rad, and rate, rad/s.
    severity : mapping, optional
        Member id → severity (scalar or (n_samples,)); only the bumpers' (lost thickness, m)
        is used here.
    parameters : mapping, optional
        Member parameters (for the bumpers' lost thickness); default
        :func:`default_joint_parameters`.
    metalastik_share : float
        Share of the pin force per metalastik, in (0, 1].
    bumper_geometry : mapping, optional
        ``bumper_left`` / ``bumper_right`` → :class:`BumperGeometry`.
    mounts : articulation.plant.DamperMounts
        Damper mounts for :func:`mount_load_x` (default Table 1's).
    cos_gamma, sin_gamma : array_like, shape (n_samples,), optional
        ``numpy.cos(gamma_rad)`` and ``numpy.sin(gamma_rad)`` if the caller has them already
        (dimensionless); computed here otherwise.

    Returns
    -------
    dict of str to numpy.ndarray
        Member id → load, shape (n_samples, n_axes), N; Fortran-ordered (each axis contiguous).
    """
    pin = np.asarray(pin_force_n, dtype=float)
    damper = np.asarray(damper_force_n, dtype=float)
    if pin.ndim != 2 or pin.shape[1] != 2:
        raise DimensionError(f"pin_force_n must have shape (n_samples, 2), was {pin.shape}")
    if damper.ndim != 2 or damper.shape[1] != 2:
        raise DimensionError(f"damper_force_n must have shape (n_samples, 2), was "
                             f"{damper.shape}")
    return _member_loads_from_columns(pin[:, 0], pin[:, 1], damper[:, 0], damper[:, 1],
                                      gamma_rad, gamma_rate_rad_s, severity, parameters,
                                      metalastik_share, bumper_geometry, mounts, cos_gamma,
                                      sin_gamma)


def member_loads_from_result(result, **kwargs) -> dict[str, np.ndarray]:
    """:func:`member_loads` from a vehicle-model result (anything indexable by output name).

    Reads ``pin_force_x``, ``pin_force_y``, ``force_L``, ``force_P``, ``gamma`` and
    ``gamma_rate`` (vehicle-model spec section 14.3); keyword arguments pass through.
    """
    return _member_loads_from_columns(
        result["pin_force_x"], result["pin_force_y"], result["force_L"], result["force_P"],
        result["gamma"], result["gamma_rate"], kwargs.pop("severity", None),
        kwargs.pop("parameters", None), kwargs.pop("metalastik_share", 0.5),
        kwargs.pop("bumper_geometry", None), kwargs.pop("mounts", DAMPER_MOUNTS),
        kwargs.pop("cos_gamma", None), kwargs.pop("sin_gamma", None), **kwargs)


_LOAD_INPUTS = ("pin_force_n (x)", "pin_force_n (y)", "damper_force_n (left)",
                "damper_force_n (right)", "gamma_rad", "gamma_rate_rad_s")


def _member_loads_from_columns(pin_x, pin_y, force_l, force_p, gamma_rad, gamma_rate_rad_s,
                               severity, parameters, metalastik_share, bumper_geometry,
                               mounts, cos_gamma, sin_gamma, **unknown):
    if unknown:
        raise ParameterError(f"unknown member_loads arguments {sorted(unknown)}")
    if not 0 < metalastik_share <= 1:
        raise ParameterError(f"metalastik_share must be in (0, 1], was {metalastik_share}")
    params = default_joint_parameters() if parameters is None else parameters
    cols = [np.asarray(c, dtype=float) for c in (pin_x, pin_y, force_l, force_p, gamma_rad,
                                                 gamma_rate_rad_s)]
    n = cols[4].shape[0] if cols[4].ndim == 1 else -1
    for name, c in zip(_LOAD_INPUTS, cols, strict=True):
        if c.ndim != 1 or c.shape[0] != n:
            raise DimensionError(f"{name} must have shape (n_samples,) with n_samples={n}, "
                                 f"was {c.shape}")
    g = cols[4]
    cos_g = np.cos(g) if cos_gamma is None else np.asarray(cos_gamma, dtype=float)
    sin_g = np.sin(g) if sin_gamma is None else np.asarray(sin_gamma, dtype=float)
    if cos_g.shape != (n,) or sin_g.shape != (n,):
        raise DimensionError(f"cos_gamma and sin_gamma must have shape ({n},)")
    severity = {} if severity is None else severity
    bumpers = []
    for member in ("bumper_left", "bumper_right"):
        bg = (default_bumper_geometry(member) if bumper_geometry is None
              else bumper_geometry[member])
        if severity.get(member) is None:
            h = np.zeros(n)
        else:
            h = lost_thickness_m(params[member], _severity_series(
                severity[member], n, member, "lost_thickness"))
        if not (np.all(h >= 0) and np.all(h < bg.block_thickness_m)):
            raise ParameterError(f"lost_thickness_m must lie in [0, block thickness "
                                 f"{bg.block_thickness_m} m)")
        bumpers.append((bg, np.ascontiguousarray(h)))
    out = np.empty((n, 10), order="F")  # one block: each member's axes are a view
    sums = np.zeros(6)
    (bl, hl), (br, hr) = bumpers
    _loads_kernel(*(np.ascontiguousarray(c) for c in cols), np.ascontiguousarray(cos_g),
                  np.ascontiguousarray(sin_g), float(metalastik_share),
                  mounts.front_mount_spacing_m, mounts.rear_mount_spacing_m,
                  mounts.rear_mount_offset_m, np.array([bl.side, br.side], dtype=np.float64),
                  np.array([b.lever_arm_m for b, _ in bumpers]),
                  np.array([b.block_thickness_m for b, _ in bumpers]),
                  np.array([b.gamma_stop_rad for b, _ in bumpers]),
                  np.array([b.k_stop_nm_per_rad for b, _ in bumpers]),
                  np.array([b.c_stop_nms_per_rad for b, _ in bumpers]), hl, hr, out, sums)
    for name, total in zip(_LOAD_INPUTS, sums, strict=True):
        if not math.isfinite(total):
            raise ParameterError(f"{name} must be finite")
    return {"bearing": out[:, 0:2], "metalastik_left": out[:, 2:4],
            "metalastik_right": out[:, 4:6], "mount_left": out[:, 6:7],
            "mount_right": out[:, 7:8], "bumper_left": out[:, 8:9], "bumper_right": out[:, 9:10]}


@njit(cache=True)
def _loads_kernel(pin_x, pin_y, f_l, f_p, g, gd, cos_g, sin_g, share, s1, s2, s2d, side,
                  lever, t0, gamma_stop, k_stop, c_stop, h_left, h_right, out, sums):
    # the expressions of rotate_front_to_rear, mount_load_x and bumper_contact_force, term by
    # term in numpy's order, so the loads are the same numbers; input sums check finiteness
    bx = -s2d
    c_side = np.empty(2)
    k_t0 = np.empty(2)
    for b in range(2):
        c_side[b] = c_stop[b] * side[b]
        k_t0[b] = k_stop[b] * t0[b]
    by = np.empty(2)
    by[0] = 1 * s2 / 2
    by[1] = -1 * s2 / 2
    for i in range(g.shape[0]):
        c, s = cos_g[i], sin_g[i]
        px, py = pin_x[i], pin_y[i]
        rx = c * px - s * py
        ry = s * px + c * py
        out[i, 0] = rx
        out[i, 1] = ry
        out[i, 2] = share * rx
        out[i, 3] = share * ry
        out[i, 4] = share * rx
        out[i, 5] = share * ry
        for m in range(2):
            sd = 1.0 if m == 0 else -1.0
            f = f_l[i] if m == 0 else f_p[i]
            ax = -s * sd * s1 / 2
            ay = c * sd * s1 / 2
            out[i, 6 + m] = f * (bx - ax) / math.hypot(bx - ax, by[m] - ay)
        for b in range(2):
            h = h_left[i] if b == 0 else h_right[i]
            penetration = side[b] * g[i] - (gamma_stop[b] + h / lever[b])
            moment = k_t0[b] / (t0[b] - h) * penetration + c_side[b] * gd[i]
            force = max(moment, 0.0) if penetration > 0 else 0.0
            out[i, 8 + b] = -(force / lever[b])
        sums[0] += px
        sums[1] += py
        sums[2] += f_l[i]
        sums[3] += f_p[i]
        sums[4] += g[i]
        sums[5] += gd[i]


# ------------------------------------------------------------------------------------------
# Spring law (vectorised numpy; the compiled kernels below implement the same law)
# ------------------------------------------------------------------------------------------

def spring_force_n(params: MemberParameters, displacement_m, clearance, scale=1.0) -> np.ndarray:
    """Dead-zone spring force ``F_s(x)`` of a member (the restoring force is −F_s), N.

    Parameters
    ----------
    params : MemberParameters
    displacement_m : array_like, shape (n_samples, n_axes)
        Relative displacement x, m.
    clearance : float or array_like, shape (n_samples,)
        Full clearance, m.
    scale : float or array_like, shape (n_samples,)
        Stiffness multiplier (wear), dimensionless.

    Returns
    -------
    numpy.ndarray, shape (n_samples, n_axes)
    """
    x = _series("displacement_m", displacement_m, None, params.n_axes)
    half = 0.5 * np.broadcast_to(np.asarray(clearance, dtype=float), x.shape[:1])
    k = (params.stiffness_n_per_m * params.contact_stiffness_factor)[None, :] * np.broadcast_to(
        np.asarray(scale, dtype=float), x.shape[:1])[:, None]
    if params.n_axes == 1:
        e = np.sign(x[:, 0]) * np.maximum(np.abs(x[:, 0]) - half, 0.0)
        return (k[:, 0] * e)[:, None]
    rho = np.hypot(x[:, 0], x[:, 1])
    # s = half/ρ where engaged (1 inside the gap, so e = 0); guarded divisions, no warnings
    s = np.divide(half, rho, out=np.ones_like(rho), where=rho > half)
    e = (1.0 - s)[:, None] * x
    ke = k * e
    u = np.divide(x, rho[:, None], out=np.zeros_like(x), where=rho[:, None] > 0)
    proj = np.sum(u * ke, axis=1)
    return (1.0 - s)[:, None] * ke + (s * proj)[:, None] * u


def potential_energy_j(params: MemberParameters, displacement_m, clearance, scale=1.0):
    """Elastic energy ``V = ½·eᵀKe`` of the dead-zone spring, J, shape (n_samples,)."""
    x = _series("displacement_m", displacement_m, None, params.n_axes)
    half = 0.5 * np.broadcast_to(np.asarray(clearance, dtype=float), x.shape[:1])
    k = (params.stiffness_n_per_m * params.contact_stiffness_factor)[None, :] * np.broadcast_to(
        np.asarray(scale, dtype=float), x.shape[:1])[:, None]
    rho = np.hypot(x[:, 0], x[:, 1]) if params.n_axes == 2 else np.abs(x[:, 0])
    factor = np.maximum(rho - half, 0.0) / np.where(rho > 0, rho, 1.0)
    e = factor[:, None] * x
    return 0.5 * np.sum(k * e * e, axis=1)


# ------------------------------------------------------------------------------------------
# Compiled integration (sequential recursion)
# ------------------------------------------------------------------------------------------

# Scalar kernels: small per-axis arrays would cost reference counting on every call, so the
# one-axis and the two-axis members get their own loops with the state in scalars.

@njit(cache=True)
def _accel_1d(x, v, f, k, c, half, gap_frac, inv_m):
    """Acceleration and contact state of a one-axis member (dead-zone spring, contact damping)."""
    if x >= half:
        return (f - c * v - k * (x - half)) * inv_m, True
    if x <= -half:
        return (f - c * v - k * (x + half)) * inv_m, True
    return (f - gap_frac * c * v) * inv_m, False


@njit(cache=True)
def _accel_2d(x, y, vx, vy, fx, fy, kx, ky, cx, cy, half, gap_frac, inv_m):
    """Acceleration and contact state of a two-axis member with a radial gap.

    The spring force is the gradient of V = ½ eᵀKe, e = (1 − s)·r, s = half/|r|:
    F_s = (1 − s)·K e + s·r̂·(r̂ · K e).
    """
    rho2 = x * x + y * y
    if rho2 >= half * half:
        if rho2 > 0.0:
            # with q = 1 − s and t = (kx x² + ky y²)/ρ²: F_s = q·(q·K + s·t)·r
            inv_rho = 1.0 / math.sqrt(rho2)
            s = half * inv_rho
            q = 1.0 - s
            st = s * (kx * x * x + ky * y * y) * inv_rho * inv_rho
            fsx = q * (q * kx + st) * x
            fsy = q * (q * ky + st) * y
        else:
            fsx = 0.0
            fsy = 0.0
        return (fx - cx * vx - fsx) * inv_m, (fy - cy * vy - fsy) * inv_m, True
    return (fx - gap_frac * cx * vx) * inv_m, (fy - gap_frac * cy * vy) * inv_m, False


@njit(cache=True)
def _integrate_1d(force, half_gap, kscale, k0, c, gap_frac, inv_m, n_sub, dt, first,
                  x, v, f_prev, half_prev, kscale_prev, out_x, out_v, out_a, out_eng, out_imp):
    """RK4 for a one-axis member over samples ``first .. n-1`` (arrays of shape (n,)).

    Step j runs from the previous sample to sample j: the load is interpolated linearly, the
    clearance and stiffness are the previous sample's. Outputs at sample j use sample j's own
    load, clearance and stiffness. ``out_imp[j]`` is set when the gap closed during step j.
    """
    k = k0 * kscale_prev
    fa = f_prev
    half = half_prev
    a1, was = _accel_1d(x, v, fa, k, c, half, gap_frac, inv_m)
    h = dt / n_sub
    for j in range(first, force.shape[0]):
        df = force[j] - fa
        for i in range(n_sub):
            if i > 0:
                a1, _ = _accel_1d(x, v, fa + df * (i / n_sub), k, c, half, gap_frac, inv_m)
            fm = fa + df * ((i + 0.5) / n_sub)
            x2 = x + 0.5 * h * v
            v2 = v + 0.5 * h * a1
            a2, _ = _accel_1d(x2, v2, fm, k, c, half, gap_frac, inv_m)
            x3 = x + 0.5 * h * v2
            v3 = v + 0.5 * h * a2
            a3, _ = _accel_1d(x3, v3, fm, k, c, half, gap_frac, inv_m)
            x4 = x + h * v3
            v4 = v + h * a3
            a4, _ = _accel_1d(x4, v4, fa + df * ((i + 1.0) / n_sub), k, c, half, gap_frac,
                              inv_m)
            x += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            now = abs(x) >= half
            if now and not was:
                out_imp[j] = True
            was = now
        if not (math.isfinite(x) and math.isfinite(v)):
            raise ValueError("non-finite member state")
        fa = force[j]
        half = half_gap[j]
        k = k0 * kscale[j]
        a1, was = _accel_1d(x, v, fa, k, c, half, gap_frac, inv_m)
        out_x[j] = x
        out_v[j] = v
        out_a[j] = a1
        out_eng[j] = was


@njit(cache=True)
def _integrate_2d(force, half_gap, kscale, kx0, ky0, cx, cy, gap_frac, inv_m, n_sub, dt, first,
                  x, y, vx, vy, fx_prev, fy_prev, half_prev, kscale_prev,
                  out_x, out_v, out_a, out_eng, out_imp):
    """RK4 for a two-axis member with a radial gap; as :func:`_integrate_1d`, arrays (n, 2)."""
    kx = kx0 * kscale_prev
    ky = ky0 * kscale_prev
    fax = fx_prev
    fay = fy_prev
    half = half_prev
    a1x, a1y, was = _accel_2d(x, y, vx, vy, fax, fay, kx, ky, cx, cy, half, gap_frac, inv_m)
    h = dt / n_sub
    for j in range(first, force.shape[0]):
        dfx = force[j, 0] - fax
        dfy = force[j, 1] - fay
        for i in range(n_sub):
            if i > 0:
                w = i / n_sub
                a1x, a1y, _ = _accel_2d(x, y, vx, vy, fax + w * dfx, fay + w * dfy, kx, ky,
                                        cx, cy, half, gap_frac, inv_m)
            wm = (i + 0.5) / n_sub
            fmx = fax + wm * dfx
            fmy = fay + wm * dfy
            x2 = x + 0.5 * h * vx
            y2 = y + 0.5 * h * vy
            v2x = vx + 0.5 * h * a1x
            v2y = vy + 0.5 * h * a1y
            a2x, a2y, _ = _accel_2d(x2, y2, v2x, v2y, fmx, fmy, kx, ky, cx, cy, half, gap_frac,
                                    inv_m)
            x3 = x + 0.5 * h * v2x
            y3 = y + 0.5 * h * v2y
            v3x = vx + 0.5 * h * a2x
            v3y = vy + 0.5 * h * a2y
            a3x, a3y, _ = _accel_2d(x3, y3, v3x, v3y, fmx, fmy, kx, ky, cx, cy, half, gap_frac,
                                    inv_m)
            x4 = x + h * v3x
            y4 = y + h * v3y
            v4x = vx + h * a3x
            v4y = vy + h * a3y
            w1 = (i + 1.0) / n_sub
            a4x, a4y, _ = _accel_2d(x4, y4, v4x, v4y, fax + w1 * dfx, fay + w1 * dfy, kx, ky,
                                    cx, cy, half, gap_frac, inv_m)
            x += h / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
            y += h / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
            vx += h / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
            vy += h / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
            now = x * x + y * y >= half * half
            if now and not was:
                out_imp[j] = True
            was = now
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx)
                and math.isfinite(vy)):
            raise ValueError("non-finite member state")
        fax = force[j, 0]
        fay = force[j, 1]
        half = half_gap[j]
        kx = kx0 * kscale[j]
        ky = ky0 * kscale[j]
        a1x, a1y, was = _accel_2d(x, y, vx, vy, fax, fay, kx, ky, cx, cy, half, gap_frac, inv_m)
        out_x[j, 0] = x
        out_x[j, 1] = y
        out_v[j, 0] = vx
        out_v[j, 1] = vy
        out_a[j, 0] = a1x
        out_a[j, 1] = a1y
        out_eng[j] = was


@njit(cache=True)
def _integrate_linear(loads, load_col, bases, base_col, mass, k, c, inv_m, n_sub, dt, first, x0,
                      v0, f_prev, out_x, out_v, out_a):
    """RK4 of several linear axes (zero gap, constant stiffness) side by side.

    Axis ``ax`` reads its load (N) from column ``load_col[ax]`` of ``loads`` and its road base
    acceleration (m/s²) from column ``base_col[ax]`` of ``bases`` (−1: none); the total force
    ``load − m·a_base`` is formed as it is used. Per axis these are the statements of
    :func:`_integrate_1d` with ``half = 0`` (``k·(x − 0) = k·x``; the two-axis spring of
    :func:`_accel_2d` is ``k_x·x, k_y·y`` then), so every number is the same. The contact state
    is always closed and no step can close a gap, so neither is tracked. Returns False if a
    state became non-finite (then it stays so to the end).
    """
    n_ax = k.shape[0]
    n = out_x.shape[0]
    h = dt / n_sub
    x = x0.copy()
    v = v0.copy()
    fa = f_prev.copy()
    df = np.empty(n_ax)
    a1 = np.empty(n_ax)
    for ax in range(n_ax):
        a1[ax] = (fa[ax] - c[ax] * v[ax] - k[ax] * x[ax]) * inv_m[ax]
    if n_sub == 1:
        _linear_single_steps(loads, load_col, bases, base_col, mass, k, c, inv_m, h, first,
                             x, v, fa, a1, out_x, out_v, out_a)
    else:
        for j in range(first, n):
            for ax in range(n_ax):
                f = loads[j, load_col[ax]]
                if base_col[ax] >= 0:
                    f = f - bases[j, base_col[ax]] * mass[ax]
                df[ax] = f - fa[ax]
            for i in range(n_sub):
                for ax in range(n_ax):
                    xa = x[ax]
                    va = v[ax]
                    ka = k[ax]
                    ca = c[ax]
                    ma = inv_m[ax]
                    if i > 0:
                        a1[ax] = (fa[ax] + df[ax] * (i / n_sub) - ca * va - ka * xa) * ma
                    fm = fa[ax] + df[ax] * ((i + 0.5) / n_sub)
                    x2 = xa + 0.5 * h * va
                    v2 = va + 0.5 * h * a1[ax]
                    a2 = (fm - ca * v2 - ka * x2) * ma
                    x3 = xa + 0.5 * h * v2
                    v3 = va + 0.5 * h * a2
                    a3 = (fm - ca * v3 - ka * x3) * ma
                    x4 = xa + h * v3
                    v4 = va + h * a3
                    a4 = (fa[ax] + df[ax] * ((i + 1.0) / n_sub) - ca * v4 - ka * x4) * ma
                    x[ax] = xa + h / 6.0 * (va + 2.0 * v2 + 2.0 * v3 + v4)
                    v[ax] = va + h / 6.0 * (a1[ax] + 2.0 * a2 + 2.0 * a3 + a4)
            for ax in range(n_ax):
                f = loads[j, load_col[ax]]
                if base_col[ax] >= 0:
                    f = f - bases[j, base_col[ax]] * mass[ax]
                fa[ax] = f
                a1[ax] = (f - c[ax] * v[ax] - k[ax] * x[ax]) * inv_m[ax]
                out_x[j, ax] = x[ax]
                out_v[j, ax] = v[ax]
                out_a[j, ax] = a1[ax]
    ok = True
    for ax in range(n_ax):
        ok = ok and math.isfinite(x[ax]) and math.isfinite(v[ax])
    return ok


@njit(cache=True)
def _linear_single_steps(loads, load_col, bases, base_col, mass, k, c, inv_m, h, first, x, v,
                         fa, a1, out_x, out_v, out_a):
    # _integrate_linear for one sub-step per sample (the usual case): the same statements with
    # i = 0 folded in, no branch inside the axis loop, so the axes' steps overlap
    n_ax = k.shape[0]
    fb = np.empty(n_ax)
    hh = 0.5 * h
    h6 = h / 6.0
    for j in range(first, out_x.shape[0]):
        for ax in range(n_ax):
            f = loads[j, load_col[ax]]
            if base_col[ax] >= 0:
                f = f - bases[j, base_col[ax]] * mass[ax]
            fb[ax] = f
        for ax in range(n_ax):
            xa = x[ax]
            va = v[ax]
            ka = k[ax]
            ca = c[ax]
            ma = inv_m[ax]
            f0 = fa[ax]
            df = fb[ax] - f0
            fm = f0 + df * 0.5
            x2 = xa + hh * va
            v2 = va + hh * a1[ax]
            a2 = (fm - ca * v2 - ka * x2) * ma
            x3 = xa + hh * v2
            v3 = va + hh * a2
            a3 = (fm - ca * v3 - ka * x3) * ma
            x4 = xa + h * v3
            v4 = va + h * a3
            a4 = (f0 + df * 1.0 - ca * v4 - ka * x4) * ma
            xn = xa + h6 * (va + 2.0 * v2 + 2.0 * v3 + v4)
            vn = va + h6 * (a1[ax] + 2.0 * a2 + 2.0 * a3 + a4)
            x[ax] = xn
            v[ax] = vn
            fa[ax] = fb[ax]
            a1[ax] = (fb[ax] - ca * vn - ka * xn) * ma
        for ax in range(n_ax):
            out_x[j, ax] = x[ax]
            out_v[j, ax] = v[ax]
            out_a[j, ax] = a1[ax]


def _column_block(columns: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A 2-D array holding ``columns`` (each shape (n,)) and the column index of each.

    Columns that are already contiguous columns of one Fortran-ordered block (as
    :func:`member_loads` and :func:`~articulation.simulator.road.road_base_accelerations`
    return them) are used in place; others are copied into a fresh block."""
    owner = columns[0].base
    if isinstance(owner, np.ndarray) and owner.ndim == 2 and owner.flags.f_contiguous \
            and owner.dtype == np.float64 and owner.shape[0] == columns[0].shape[0]:
        start = owner.ctypes.data
        size = owner.shape[0] * owner.itemsize
        idx = []
        for col in columns:
            offset = col.ctypes.data - start
            if not (col.base is owner and col.strides == (owner.itemsize,)
                    and col.shape == (owner.shape[0],) and offset % size == 0
                    and 0 <= offset // size < owner.shape[1]):
                break
            idx.append(offset // size)
        else:
            return owner, np.asarray(idx, dtype=np.int64)
    block = np.empty((columns[0].shape[0], len(columns)), order="F")
    for i, col in enumerate(columns):
        block[:, i] = col
    return block, np.arange(len(columns), dtype=np.int64)


# ------------------------------------------------------------------------------------------
# Pure simulation functions and the thin stateful wrapper
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class MemberState:
    """Where a member's integration stands after a chunk (carried to the next one).

    Attributes
    ----------
    displacement_m, velocity_mps : numpy.ndarray, shape (n_axes,)
        Relative displacement, m, and velocity, m/s, at the last sample.
    force_n : numpy.ndarray, shape (n_axes,)
        Total force (load − m·a_base) at the last sample, N.
    clearance_m : float
        Clearance at the last sample, m.
    stiffness_scale : float
        Stiffness multiplier at the last sample.
    engaged : bool
        Contact state at the last sample.
    """

    displacement_m: np.ndarray
    velocity_mps: np.ndarray
    force_n: np.ndarray
    clearance_m: float
    stiffness_scale: float
    engaged: bool


@dataclass(frozen=True, slots=True)
class MemberResponse:
    """Ground truth of one member at the integration (output) rate.

    Attributes
    ----------
    member : str
    axes : tuple of str
    displacement_m : numpy.ndarray, shape (n_samples, n_axes)
        True relative displacement x = r_B − r_A, m.
    velocity_mps : numpy.ndarray, shape (n_samples, n_axes)
        Relative velocity, m/s.
    acceleration_mps2 : numpy.ndarray, shape (n_samples, n_axes)
        Relative acceleration ẍ = sensor_B − sensor_A, m/s².
    base_acceleration_mps2 : numpy.ndarray, shape (n_samples, n_axes)
        Road vibration of side A, m/s² (zeros without road input).
    in_contact : numpy.ndarray of bool, shape (n_samples,)
        True while the clearance is closed (always True for a member without play).
    impact : numpy.ndarray of bool, shape (n_samples,)
        True at the samples whose step closed the gap (a rattle impact).
    clearance_m : numpy.ndarray, shape (n_samples,)
        Clearance in effect, m.
    stiffness_scale : numpy.ndarray, shape (n_samples,)
        Stiffness multiplier in effect.

    Notes
    -----
    Constant series (clearance and stiffness under a scalar severity, the base acceleration
    when none was given) are read-only broadcast views, to keep long runs small in memory.
    """

    member: str
    axes: tuple[str, ...]
    displacement_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    base_acceleration_mps2: np.ndarray
    in_contact: np.ndarray
    impact: np.ndarray
    clearance_m: np.ndarray
    stiffness_scale: np.ndarray


def substeps(params: MemberParameters, fs_hz: float) -> int:
    """RK4 sub-steps per sample so that ω_max·h ≤ :data:`MAX_OMEGA_STEP`."""
    omega_max = math.sqrt(params.contact_stiffness_factor) * float(
        np.max(params.angular_frequency_rad_s))
    return max(1, math.ceil(omega_max / fs_hz / MAX_OMEGA_STEP))


def _static_state(params: MemberParameters, force, clearance: float, scale: float):
    """Displacement at rest under a constant force (exact for one axis and isotropic k)."""
    k = params.stiffness_n_per_m * params.contact_stiffness_factor * scale
    half = 0.5 * clearance
    f = np.asarray(force, dtype=float)
    mag = float(np.hypot(*f)) if f.size == 2 else abs(float(f[0]))
    if mag == 0.0:
        return np.zeros(params.n_axes)
    e = f / k
    x = e + half * e / np.linalg.norm(e)
    # fixed-point refinement for anisotropic k with a radial gap: x <- x + K^-1 (F − F_s(x))
    for _ in range(200):
        resid = f - spring_force_n(params, x[None, :], clearance, scale)[0]
        if np.linalg.norm(resid) <= 1e-12 * mag:
            break
        x = x + resid / k
    return x


def initial_state(params: MemberParameters, force_n, clearance: float | None = None,
                  scale: float = 1.0) -> MemberState:
    """Static equilibrium under ``force_n`` (no start-up ringing), at rest.

    Parameters
    ----------
    params : MemberParameters
    force_n : array_like, shape (n_axes,)
        Total force at the first sample, N.
    clearance : float, optional
        Clearance, m; default ``params.clearance_new_m``.
    scale : float
        Stiffness multiplier.
    """
    f = np.asarray(force_n, dtype=float).reshape(params.n_axes)
    cl = params.clearance_new_m if clearance is None else float(clearance)
    x = _static_state(params, f, cl, scale)
    rho = float(np.hypot(*x)) if params.n_axes == 2 else abs(float(x[0]))
    return MemberState(x, np.zeros(params.n_axes), f.copy(), cl, float(scale), rho >= 0.5 * cl)


@dataclass(slots=True)
class _Prepared:
    """One member's block on its way through a kernel (validated inputs, start, outputs)."""

    params: MemberParameters
    load: np.ndarray  # (n, n_axes), N
    base: np.ndarray  # (n, n_axes), m/s² (a broadcast zero without road input)
    has_base: bool
    cl: np.ndarray
    ks: np.ndarray
    start: MemberState
    first: int
    n_sub: int
    total: np.ndarray | None = None  # (n, n_axes) load − m·a_base, N
    x: np.ndarray | None = None
    v: np.ndarray | None = None
    a: np.ndarray | None = None
    eng: np.ndarray | None = None
    imp: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.load.shape[0]

    @property
    def linear(self) -> bool:
        """True when every step of the block sees a gap of zero width and one stiffness: then
        the dead-zone spring is the linear spring k·x and the RK4 step needs no branch."""
        ks0 = self.start.stiffness_scale
        return (self.start.clearance_m == 0.0 and _all_equal(self.cl, 0.0)
                and _all_equal(self.ks, ks0))

    def fill_total(self) -> None:
        """``total = load − m·a_base`` as an (n, n_axes) array (the load itself without base)."""
        if not self.has_base:
            self.total = self.load
            return
        out = np.empty(self.load.shape, order="F")
        for j in range(self.params.n_axes):
            col = out[:, j]  # the same numbers as load − m·base, without a temporary
            np.multiply(self.base[:, j], self.params.effective_mass_kg, out=col)
            np.subtract(self.load[:, j], col, out=col)
        self.total = out

    def total_at(self, i: int) -> np.ndarray:
        """The total force at sample i, N, shape (n_axes,) (without forming the series)."""
        if self.total is not None:
            return np.array(self.total[i], dtype=float)
        if not self.has_base:
            return np.array(self.load[i], dtype=float)
        return self.load[i] - self.params.effective_mass_kg * self.base[i]


def _all_equal(a: np.ndarray, value: float) -> bool:
    if a.shape[0] == 0 or not (a[0] == value and a[-1] == value):
        return False
    if a.strides == (0,):  # a broadcast constant: its one element says it all
        return True
    return bool(np.all(a == value))


def _prepare_member(params: MemberParameters, load_n, fs_hz: float, severity,
                    base_acceleration_mps2, state: MemberState | None, initial_displacement_m,
                    initial_velocity_mps) -> _Prepared:
    """Validation, wear maps and start state of :func:`simulate_member` (no force yet)."""
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise ParameterError(f"fs_hz must be positive, was {fs_hz}")
    n_axes = params.n_axes
    load = _series(f"load_n of {params.member}", load_n, None, n_axes)
    n = load.shape[0]
    if n == 0:
        raise DimensionError(f"load_n of {params.member} has no samples")
    # constant series are read-only broadcast views in the response: a 10-minute run keeps only
    # x, v, a and the flags in memory (fresh pages dominate the wrapper's cost otherwise)
    if base_acceleration_mps2 is None:
        base = np.broadcast_to(0.0, (n, n_axes))
    else:
        base = _series(f"base_acceleration_mps2 of {params.member}", base_acceleration_mps2,
                       n, n_axes)
    if np.ndim(0.0 if severity is None else severity) == 0:  # constant wear: no per-sample maps
        sev0 = _severity_series(severity, 1, params.member, params.wear_mode)
        cl = np.broadcast_to(clearance_m(params, sev0)[0], (n,))
        ks = np.broadcast_to(stiffness_scale(params, sev0)[0], (n,))
    else:
        sev = _severity_series(severity, n, params.member, params.wear_mode)
        cl = clearance_m(params, sev)
        ks = stiffness_scale(params, sev)
    if state is None:
        # the total force at sample 0, as the full series will hold it
        f0 = load[0] if base_acceleration_mps2 is None else (
            load[0] - params.effective_mass_kg * base[0])
        if initial_displacement_m is None and initial_velocity_mps is None:
            start = initial_state(params, f0, cl[0], ks[0])
        else:
            x0 = np.zeros(n_axes) if initial_displacement_m is None else np.asarray(
                initial_displacement_m, dtype=float).reshape(n_axes)
            v0 = np.zeros(n_axes) if initial_velocity_mps is None else np.asarray(
                initial_velocity_mps, dtype=float).reshape(n_axes)
            rho = float(np.hypot(*x0)) if n_axes == 2 else abs(float(x0[0]))
            start = MemberState(x0, v0, np.array(f0, dtype=float), float(cl[0]), float(ks[0]),
                                rho >= 0.5 * cl[0])
        first = 1  # sample 0 is the start state itself
    else:
        if state.displacement_m.shape != (n_axes,):
            raise DimensionError(f"state of {params.member} has {state.displacement_m.shape} "
                                 f"axes, member has {n_axes}")
        start = state
        first = 0
    return _Prepared(params, load, base, base_acceleration_mps2 is not None, cl, ks, start,
                     first, substeps(params, fs_hz))


def _first_sample(prep: _Prepared) -> bool:
    """Sample 0 of a static or given start: the start state and its force-balance acceleration.

    Writes row 0 of x, v, a and returns the contact state there (nothing for a block that
    continues a state: its row 0 is the first step)."""
    p, start = prep.params, prep.start
    k0 = p.stiffness_n_per_m * p.contact_stiffness_factor
    c = p.damping_n_s_per_m
    inv_m = 1.0 / p.effective_mass_kg
    x0, v0, f0 = start.displacement_m, start.velocity_mps, prep.total_at(0)
    half0, ks0 = 0.5 * prep.cl[0], prep.ks[0]
    prep.x[0], prep.v[0] = x0, v0
    if p.n_axes == 1:
        prep.a[0, 0], eng = _accel_1d(x0[0], v0[0], f0[0], k0[0] * ks0, c[0], half0,
                                      p.gap_damping_fraction, inv_m)
    else:
        prep.a[0, 0], prep.a[0, 1], eng = _accel_2d(
            x0[0], x0[1], v0[0], v0[1], f0[0], f0[1], k0[0] * ks0, k0[1] * ks0, c[0], c[1],
            half0, p.gap_damping_fraction, inv_m)
    return bool(eng)


def _integrate_prepared(prep: _Prepared, dt: float) -> None:
    """The member's own RK4 kernel (dead-zone spring, contact state, impacts)."""
    p, start = prep.params, prep.start
    n = prep.n
    prep.fill_total()
    prep.x, prep.v, prep.a = (np.empty((n, p.n_axes), order="F") for _ in range(3))
    k0 = p.stiffness_n_per_m * p.contact_stiffness_factor
    c = p.damping_n_s_per_m
    inv_m = 1.0 / p.effective_mass_kg
    # constant wear stays a stride-0 view: no series is formed for it
    half = (np.broadcast_to(0.5 * prep.cl[0], (n,)) if prep.cl.strides == (0,)
            else 0.5 * prep.cl)
    ks_c = prep.ks
    prep.eng = np.empty(n, dtype=bool)
    prep.imp = np.zeros(n, dtype=bool)
    if prep.first == 1:
        prep.eng[0] = _first_sample(prep)
    x0, v0 = start.displacement_m, start.velocity_mps
    try:
        if p.n_axes == 1:
            _integrate_1d(np.ascontiguousarray(prep.total[:, 0]), half, ks_c, k0[0], c[0],
                          p.gap_damping_fraction, inv_m, prep.n_sub, dt, prep.first, x0[0],
                          v0[0], start.force_n[0], 0.5 * start.clearance_m,
                          start.stiffness_scale, prep.x[:, 0], prep.v[:, 0], prep.a[:, 0],
                          prep.eng, prep.imp)
        else:
            _integrate_2d(prep.total, half, ks_c, k0[0], k0[1], c[0],
                          c[1], p.gap_damping_fraction, inv_m, prep.n_sub, dt, prep.first,
                          x0[0], x0[1], v0[0], v0[1], start.force_n[0], start.force_n[1],
                          0.5 * start.clearance_m, start.stiffness_scale, prep.x, prep.v,
                          prep.a, prep.eng, prep.imp)
    except ValueError as exc:
        raise SimulationError(f"{p.member}: integration diverged ({exc})") from None


def _integrate_linear_group(group: list[_Prepared], dt: float) -> None:
    """RK4 of every linear member of a block in one kernel, their axes side by side.

    The members' steps are independent, so running them in one loop lets the processor overlap
    them (one member's step is a chain of dependent multiply-adds). The arithmetic is the
    members' own kernels' with the gap at zero, so the result is theirs bit for bit. The
    responses live in shared (n, n_axes_total) Fortran arrays; each member gets views of its
    columns."""
    n, first, n_sub = group[0].n, group[0].first, group[0].n_sub
    axes = [(prep, j) for prep in group for j in range(prep.params.n_axes)]
    out_x, out_v, out_a = (np.empty((n, len(axes)), order="F") for _ in range(3))
    i = 0
    for prep in group:
        m = prep.params.n_axes
        prep.x, prep.v, prep.a = out_x[:, i:i + m], out_v[:, i:i + m], out_a[:, i:i + m]
        i += m
    loads, load_col = _column_block([prep.load[:, j] for prep, j in axes])
    with_base = [(prep, j) for prep, j in axes if prep.has_base]
    if with_base:
        bases, cols = _column_block([prep.base[:, j] for prep, j in with_base])
        it = iter(cols)
        base_col = np.array([next(it) if prep.has_base else -1 for prep, _ in axes])
    else:
        bases, base_col = np.zeros((1, 1), order="F"), np.full(len(axes), -1)
    params = [prep.params for prep, _ in axes]
    finite = _integrate_linear(
        loads, load_col, bases, base_col.astype(np.int64),
        np.array([p.effective_mass_kg for p in params]),
        np.array([(p.stiffness_n_per_m * p.contact_stiffness_factor)[j]
                  * prep.start.stiffness_scale for p, (prep, j) in zip(params, axes, strict=True)]),
        np.array([p.damping_n_s_per_m[j] for p, (_, j) in zip(params, axes, strict=True)]),
        np.array([1.0 / p.effective_mass_kg for p in params]), n_sub, dt, first,
        np.array([prep.start.displacement_m[j] for prep, j in axes]),
        np.array([prep.start.velocity_mps[j] for prep, j in axes]),
        np.array([prep.start.force_n[j] for prep, j in axes]), out_x, out_v, out_a)
    if not finite:
        names = ", ".join(prep.params.member for prep in group)
        raise SimulationError(f"{names}: integration diverged (non-finite member state)")
    for prep in group:
        # no gap to open or close: always in contact, never an impact
        prep.eng = np.ones(n, dtype=bool)
        if first == 1:
            prep.eng[0] = _first_sample(prep)
        prep.imp = np.zeros(n, dtype=bool)


def _finish_member(prep: _Prepared) -> tuple[MemberResponse, MemberState]:
    p = prep.params
    end = MemberState(prep.x[-1].copy(), prep.v[-1].copy(), prep.total_at(prep.n - 1),
                      float(prep.cl[-1]), float(prep.ks[-1]), bool(prep.eng[-1]))
    response = MemberResponse(p.member, p.axes, prep.x, prep.v, prep.a, prep.base, prep.eng,
                              prep.imp, prep.cl, prep.ks)
    return response, end


def simulate_member(params: MemberParameters, load_n, fs_hz: float, *, severity=None,
                    base_acceleration_mps2=None, state: MemberState | None = None,
                    initial_displacement_m=None, initial_velocity_mps=None
                    ) -> tuple[MemberResponse, MemberState]:
    """Integrate one member over a block of samples (pure: the state is passed in and out).

    Parameters
    ----------
    params : MemberParameters
    load_n : array_like, shape (n_samples, n_axes)
        Force on side B along the member axes at the integration rate, N.
    fs_hz : float
        Sample (integration and output) rate, Hz.
    severity : float or array_like, shape (n_samples,), optional
        Wear severity in the unit of ``params.wear_mode`` (m or fraction); default 0.
    base_acceleration_mps2 : array_like, shape (n_samples, n_axes), optional
        Road vibration of side A, m/s²; enters as the force −m·a_base.
    state : MemberState, optional
        State after the previous block; then sample 0 of this block is one step after it.
        Without it the block starts at sample 0 in static equilibrium (or at the given
        initial displacement / velocity).
    initial_displacement_m, initial_velocity_mps : array_like, shape (n_axes,), optional
        Start values instead of the static equilibrium (only without ``state``), m and m/s.

    Returns
    -------
    (MemberResponse, MemberState)
        The response arrays are Fortran-ordered (each axis contiguous).
    """
    prep = _prepare_member(params, load_n, fs_hz, severity, base_acceleration_mps2, state,
                           initial_displacement_m, initial_velocity_mps)
    _integrate_prepared(prep, 1.0 / fs_hz)
    return _finish_member(prep)


def simulate_joint(loads: Mapping[str, np.ndarray], fs_hz: float, *,
                   parameters: Mapping[str, MemberParameters] | None = None,
                   severity: Mapping | None = None,
                   base_acceleration: Mapping[str, np.ndarray] | None = None
                   ) -> dict[str, MemberResponse]:
    """Integrate every member that has a load (one block, static start).

    Parameters
    ----------
    loads : mapping
        Member id → load, shape (n_samples, n_axes), N (e.g. from :func:`member_loads`).
    fs_hz : float
        Sample rate, Hz.
    parameters : mapping, optional
        Member id → MemberParameters; default :func:`default_joint_parameters`.
    severity : mapping, optional
        Member id → severity, scalar or (n_samples,), in the member's wear-mode unit.
    base_acceleration : mapping, optional
        Member id → road base acceleration, (n_samples, n_axes), m/s².

    Returns
    -------
    dict of str to MemberResponse
    """
    return JointMechanics(fs_hz, parameters).step(loads, severity, base_acceleration)


class JointMechanics:
    """Thin stateful wrapper: integrates all members chunk by chunk.

    Feeding a run in one block or in consecutive blocks of any sizes gives identical results,
    because the state (displacement, velocity, last load, clearance, contact) is carried
    exactly between calls. The first block starts in static equilibrium.

    Parameters
    ----------
    fs_hz : float
        Sample (integration) rate, Hz.
    parameters : mapping, optional
        Member id → MemberParameters; default :func:`default_joint_parameters`.
    """

    def __init__(self, fs_hz: float = 1000.0,
                 parameters: Mapping[str, MemberParameters] | None = None) -> None:
        if not (math.isfinite(fs_hz) and fs_hz > 0):
            raise ParameterError(f"fs_hz must be positive, was {fs_hz}")
        self.fs_hz = float(fs_hz)
        self.parameters = dict(default_joint_parameters() if parameters is None else parameters)
        self._states: dict[str, MemberState] = {}

    def reset(self) -> None:
        """Forget the carried state (the next block starts in static equilibrium again)."""
        self._states.clear()

    @property
    def states(self) -> dict[str, MemberState]:
        """The carried state per member (a copy of the mapping)."""
        return dict(self._states)

    def nominal_frequency_hz(self, member: str, axis: str) -> float:
        """Nominal local natural frequency of ``member`` along ``axis``, Hz."""
        try:
            return self.parameters[member].nominal_frequency_hz(axis)
        except KeyError:
            raise ParameterError(f"unknown member {member!r}") from None

    def step(self, loads: Mapping[str, np.ndarray], severity: Mapping | None = None,
             base_acceleration: Mapping[str, np.ndarray] | None = None
             ) -> dict[str, MemberResponse]:
        """Integrate the next block of every member in ``loads``.

        Parameters are as in :func:`simulate_joint`. Returns member id → MemberResponse.
        """
        severity = {} if severity is None else severity
        base_acceleration = {} if base_acceleration is None else base_acceleration
        unknown = (set(loads) | set(severity) | set(base_acceleration)) - set(self.parameters)
        if unknown:
            raise ParameterError(f"unknown member ids {sorted(unknown)}; known: "
                                 f"{sorted(self.parameters)}")
        dt = 1.0 / self.fs_hz
        prepared = {m: _prepare_member(self.parameters[m], load, self.fs_hz, severity.get(m),
                                       base_acceleration.get(m), self._states.get(m), None,
                                       None)
                    for m, load in loads.items()}
        # members whose block is linear throughout share one kernel (same arithmetic, bit for
        # bit; grouped by block layout and sub-steps); the others run their own
        groups: dict[tuple[int, int, int], list[_Prepared]] = {}
        for prep in prepared.values():
            if prep.linear:
                key = (prep.n, prep.first, prep.n_sub)
                groups.setdefault(key, []).append(prep)
            else:
                _integrate_prepared(prep, dt)
        for group in groups.values():
            _integrate_linear_group(group, dt)
        out = {}
        for member, prep in prepared.items():
            out[member], self._states[member] = _finish_member(prep)
        return out


__all__ = [
    "MAX_OMEGA_STEP", "MEMBER_IDS", "WEAR_MODES", "BumperGeometry", "JointMechanics",
    "MemberParameters", "MemberResponse", "MemberState", "WearLimits", "bumper_contact_force",
    "bumper_contact_force_from_moment", "clearance_m", "default_bumper_geometry",
    "default_joint_parameters", "default_member_parameters", "initial_state", "lost_thickness_m",
    "member_loads", "member_loads_from_result", "member_parameters_from_layout", "mount_load_x",
    "nominal_frequency_hz", "potential_energy_j", "rotate_front_to_rear", "simulate_joint",
    "simulate_member", "spring_force_n", "stiffness_scale", "substeps", "wear_quantity",
]
