"""The pure simulation functions and the thin stateful wrapper.

:func:`simulate_member` integrates one member over a block, its state passed in and out.
:class:`JointMechanics` carries every member's state from block to block (any chunking gives
the same numbers) and runs the members whose block is linear in one shared kernel;
:func:`simulate_joint` is one block of it from a static start.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from articulation.errors import ParameterError
from articulation.simulator.joint_mechanics.integration import (
    _finish_member,
    _integrate_linear_group,
    _integrate_prepared,
    _prepare_member,
    _Prepared,
)
from articulation.simulator.joint_mechanics.members import (
    MemberParameters,
    default_joint_parameters,
)
from articulation.simulator.joint_mechanics.state import MemberResponse, MemberState


def simulate_member(
    params: MemberParameters,
    load_n: npt.ArrayLike,
    fs_hz: float,
    *,
    severity: npt.ArrayLike | None = None,
    base_acceleration_mps2: npt.ArrayLike | None = None,
    state: MemberState | None = None,
    initial_displacement_m: npt.ArrayLike | None = None,
    initial_velocity_mps: npt.ArrayLike | None = None,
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
    prep = _prepare_member(
        params,
        load_n,
        fs_hz,
        severity,
        base_acceleration_mps2,
        state,
        initial_displacement_m,
        initial_velocity_mps,
    )
    _integrate_prepared(prep, 1.0 / fs_hz)
    return _finish_member(prep)


def simulate_joint(
    loads: Mapping[str, np.ndarray],
    fs_hz: float,
    *,
    parameters: Mapping[str, MemberParameters] | None = None,
    severity: Mapping | None = None,
    base_acceleration: Mapping[str, np.ndarray] | None = None,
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

    def __init__(
        self, fs_hz: float = 1000.0, parameters: Mapping[str, MemberParameters] | None = None
    ) -> None:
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

    def step(
        self,
        loads: Mapping[str, np.ndarray],
        severity: Mapping | None = None,
        base_acceleration: Mapping[str, np.ndarray] | None = None,
    ) -> dict[str, MemberResponse]:
        """Integrate the next block of every member in ``loads``.

        Parameters are as in :func:`simulate_joint`. Returns member id → MemberResponse.
        """
        severity = {} if severity is None else severity
        base_acceleration = {} if base_acceleration is None else base_acceleration
        unknown = (set(loads) | set(severity) | set(base_acceleration)) - set(self.parameters)
        if unknown:
            raise ParameterError(
                f"unknown member ids {sorted(unknown)}; known: {sorted(self.parameters)}"
            )
        dt = 1.0 / self.fs_hz
        prepared = {
            m: _prepare_member(
                self.parameters[m],
                load,
                self.fs_hz,
                severity.get(m),
                base_acceleration.get(m),
                self._states.get(m),
                None,
                None,
            )
            for m, load in loads.items()
        }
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
