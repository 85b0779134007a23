"""Severities and wear rates as a spec writes them, in the fault kind's SI unit.

Severities of the mechanical faults can be written against the member's wear limits
(:class:`articulation.simulator.joint_mechanics.WearLimits`, the condition-monitoring note's
warning / action / stop ladder): ``"warning"``, ``"0.5*warning"``, ``"mid(action,stop)"``. Other
severities are numbers in SI units or text with a unit in the fault grammar of
:func:`articulation.simulator.faults.parse_fault` (``"2deg"``, ``"-20bar"``, ``"0.5s"``).

A wear rate is a number (SI), text with a unit per time (``"1mm/h"``), or ``"LIMIT@FRACTION"``.
"""

from __future__ import annotations

import math
import re
from typing import cast

from articulation.errors import ParameterError
from articulation.simulator.faults import Fault, FaultKind, format_fault, parse_fault
from articulation.simulator.joint_mechanics import (
    MEMBER_IDS,
    MemberParameters,
    default_member_parameters,
    wear_quantity,
)

_MECHANICAL = {"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear"}
_LIMIT_EXPR = re.compile(
    r"^\s*(?:(?P<factor>[0-9.eE+-]+)\s*\*\s*)?(?P<limit>warning|action|stop)\s*$"
    r"|^\s*mid\(\s*(?P<a>warning|action|stop)\s*,\s*(?P<b>warning|action|stop)\s*\)\s*$"
)


def _severity_at_wear(params: MemberParameters, quantity: float) -> float:
    """Severity (fault unit) at which the member's wear quantity equals ``quantity`` (SI)."""
    if params.wear_limits is None:
        raise ParameterError(f"{params.member} has no wear limits")
    q = params.wear_limits.quantity
    sev = quantity - params.clearance_new_m if q in ("radial_play_m", "lost_motion_m") else quantity
    if sev < 0 or not math.isclose(
        float(wear_quantity(params, sev)), quantity, rel_tol=1e-9, abs_tol=1e-12
    ):
        raise ParameterError(f"{params.member}: no severity gives wear {quantity!r} ({q})")
    return float(sev)


def resolve_severity(kind: str, target: str, text: float | str) -> float:
    """A severity from the spec, in the fault kind's SI unit.

    Parameters
    ----------
    kind : str
        Fault kind (:class:`~articulation.simulator.faults.FaultKind` value).
    target : str
        Component or channel id.
    text : float or str
        A number (SI), a quantity with a unit (``"0.8mm"``, parsed by
        :func:`~articulation.simulator.faults.parse_fault`), or -- for the mechanical kinds -- a
        limit expression ``[FACTOR*]LIMIT`` or ``mid(LIMIT,LIMIT)`` with LIMIT one of warning,
        action, stop of the member's :class:`~articulation.simulator.joint_mechanics.WearLimits`
        (the wear quantity there, converted back to the fault's severity).

    Returns
    -------
    float
    """
    if isinstance(text, bool):
        raise ParameterError(f"severity of {kind} must be a number or text, was {text!r}")
    if isinstance(text, int | float):
        return float(text)
    m = _LIMIT_EXPR.match(str(text))
    if m:
        if kind not in _MECHANICAL or target not in MEMBER_IDS:
            raise ParameterError(
                f"severity {text!r}: wear-limit expressions apply to the "
                f"member faults only, not {kind} on {target!r}"
            )
        params = default_member_parameters(target)
        lim = params.wear_limits
        if m.group("limit"):
            factor = float(m.group("factor")) if m.group("factor") else 1.0
            quantity = factor * getattr(lim, m.group("limit"))
        else:
            quantity = 0.5 * (getattr(lim, m.group("a")) + getattr(lim, m.group("b")))
        return _severity_at_wear(params, quantity)
    return cast(float, parse_fault(f"{kind}:{target}={text}").severity)


def _wear_rate(
    kind: FaultKind, target: str, severity: float, onset_s: float, duration_s: float, text
) -> float:
    """Wear rate, severity unit per s: a number (SI), text with a unit per time (``"1mm/h"``),
    or ``"LIMIT@FRACTION"``: reach that wear limit after FRACTION of the time after onset."""
    if isinstance(text, int | float) and not isinstance(text, bool):
        return float(text)
    text = str(text).strip()
    m = re.match(r"^(warning|action|stop)\s*@\s*([0-9.]+)$", text)
    if m:
        goal = resolve_severity(kind, target, m.group(1))
        frac = float(m.group(2))
        span = (duration_s - onset_s) * frac
        if not (0 < frac <= 1 and span > 0 and goal > severity):
            raise ParameterError(
                f"wear rate {text!r}: need 0 < fraction <= 1, onset before the "
                f"end and a limit above the starting severity"
            )
        return (goal - severity) / span
    base = format_fault(Fault(kind, target, 0.0, severity))
    return parse_fault(f"{base},rate={text}").wear_rate_per_s
