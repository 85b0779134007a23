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

Where each concept lives:

================ ==========================================================================
module           holds
================ ==========================================================================
``members``      the member catalogue (:data:`MEMBER_IDS`, :data:`WEAR_MODES`),
                 :class:`WearLimits`, :class:`MemberParameters` and the default magnitudes
``wear``         severity -> clearance, stiffness multiplier, lost thickness, wear quantity
``bumpers``      the bumping blocks' end-stop contact (:class:`BumperGeometry`)
``loads``        the members' loads from the vehicle-model result (pin, dampers, end stops)
                 and their compiled one-pass kernel
``spring``       compliance: the dead-zone spring law, its energy, static equilibrium
``state``        :class:`MemberState` (carried between blocks), :class:`MemberResponse`
``kernels``      the compiled RK4 kernels (contact state and impacts; the linear group)
``integration``  a block on its way through the kernels: sub-step rule, validation, start
                 state, own kernel or the linear members' shared one, end state
``engine``       :func:`simulate_member`, :func:`simulate_joint`, :class:`JointMechanics`
``inputs``       validation of input series (shape, finiteness)
================ ==========================================================================

The package's own imports (none run back, none inside a function): ``inputs``, ``members``,
``state`` and ``kernels`` import none of its modules; ``wear`` imports members; ``bumpers``
inputs; ``loads`` inputs, members, wear, bumpers; ``spring`` inputs, members, state;
``integration`` inputs, members, wear, spring, state, kernels; ``engine`` members, state,
integration. The compiled functions (``kernels``, ``loads``) read no module-level constant and
call only compiled functions of their own file, so each file's numba cache is complete without
a fingerprint of another file (contrast :mod:`articulation.signal.fusion.kernel`).
"""

from articulation.simulator.joint_mechanics.bumpers import (
    BumperGeometry,
    bumper_contact_force,
    bumper_contact_force_from_moment,
    default_bumper_geometry,
)
from articulation.simulator.joint_mechanics.engine import (
    JointMechanics,
    simulate_joint,
    simulate_member,
)
from articulation.simulator.joint_mechanics.integration import MAX_OMEGA_STEP, substeps
from articulation.simulator.joint_mechanics.loads import (
    member_loads,
    member_loads_from_result,
    mount_load_x,
    rotate_front_to_rear,
)
from articulation.simulator.joint_mechanics.members import (
    MEMBER_IDS,
    WEAR_MODES,
    MemberParameters,
    WearLimits,
    default_joint_parameters,
    default_member_parameters,
    member_parameters_from_layout,
    nominal_frequency_hz,
)
from articulation.simulator.joint_mechanics.spring import (
    initial_state,
    potential_energy_j,
    spring_force_n,
)
from articulation.simulator.joint_mechanics.state import MemberResponse, MemberState
from articulation.simulator.joint_mechanics.wear import (
    clearance_m,
    lost_thickness_m,
    stiffness_scale,
    wear_quantity,
)

__all__ = [
    "MAX_OMEGA_STEP",
    "MEMBER_IDS",
    "WEAR_MODES",
    "BumperGeometry",
    "JointMechanics",
    "MemberParameters",
    "MemberResponse",
    "MemberState",
    "WearLimits",
    "bumper_contact_force",
    "bumper_contact_force_from_moment",
    "clearance_m",
    "default_bumper_geometry",
    "default_joint_parameters",
    "default_member_parameters",
    "initial_state",
    "lost_thickness_m",
    "member_loads",
    "member_loads_from_result",
    "member_parameters_from_layout",
    "mount_load_x",
    "nominal_frequency_hz",
    "potential_energy_j",
    "rotate_front_to_rear",
    "simulate_joint",
    "simulate_member",
    "spring_force_n",
    "stiffness_scale",
    "substeps",
    "wear_quantity",
]
