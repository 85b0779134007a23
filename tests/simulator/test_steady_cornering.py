"""Steady cornering at walking pace against the closed-form kinematic articulated bus.

With no tyre slip, the front unit turns about a point on the line of its rigid axle 2, at the
yaw rate u·tan(phi)/(a1 + b2); the rear unit's axle 3 (L3 behind the hitch, which is c1 - b2
behind axle 2) rolls without side slip, which fixes the articulation angle:
sin(gamma) - (c1 - b2)·k·cos(gamma) = L3·k, with k = tan(phi)/(a1 + b2). The model departs from
this only through the slip its tyres need for the centripetal force, which grows as u².
Rolling resistance and the drive force are set to zero (with a steered axle 1 they ask for
side forces at any speed), and so is the damper's stiffness (a nearly incompressible oil would
hold the valves' residual moment), so that the kinematic limit exists.
"""

import math

import pytest

from articulation.simulator.inputs import constant
from articulation.simulator.parameters import BusModel
from articulation.simulator.simulation import simulate


def _kinematic(v, phi_rad: float) -> tuple[float, float]:
    """(articulation angle, rad; front yaw rate per unit speed, rad/m) of the no-slip bus."""
    k = math.tan(phi_rad) / (v.a1 + v.b2)
    d = v.c1 - v.b2
    return math.atan(d * k) + math.asin(v.L3 * k / math.hypot(1.0, d * k)), k


def _steady(model, phi_rad: float, speed_mps: float) -> tuple[float, float]:
    res = simulate(model, constant(phi_rad), constant(speed_mps), 150.0, "D0", output_dt_s=0.01)
    return float(res["gamma"][-1]), float(res["omega1"][-1])


@pytest.fixture(scope="module")
def frictionless_joint_bus():
    model = BusModel.for_load("empty")
    return model.replace(C_rr=0.0, bulk_modulus_pa=1.0)  # K_bm in Pa


@pytest.mark.parametrize("phi_deg", [3.0, 17.0])
def test_steady_cornering_tends_to_the_kinematic_bus_as_speed_squared(
    frictionless_joint_bus, phi_deg
):
    model = frictionless_joint_bus
    phi = math.radians(phi_deg)
    gamma_kin, k = _kinematic(model.vehicle, phi)
    errors = []
    for speed in (0.5, 1.0):
        gamma, omega1 = _steady(model, phi, speed)
        errors.append((gamma / gamma_kin - 1.0, omega1 / (speed * k) - 1.0))
    (g_slow, w_slow), (g_fast, w_fast) = errors
    # at 0.5 m/s the tyres' slip changes gamma and the yaw rate by about 0.1 %
    assert abs(g_slow) < 2e-3 and abs(w_slow) < 1.5e-3
    # understeer (the bus turns less than the kinematic one), growing as u²: doubling the
    # speed multiplies both departures by 4
    assert g_slow < 0 and w_slow < 0
    assert g_fast / g_slow == pytest.approx(4.0, rel=0.1)
    assert w_fast / w_slow == pytest.approx(4.0, rel=0.1)
