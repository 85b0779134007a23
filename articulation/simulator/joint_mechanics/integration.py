"""One member's block on its way through the kernels.

The RK4 sub-step rule (:func:`substeps`); the block's validated inputs, wear maps and start
state (:func:`_prepare_member`: static equilibrium, given start values or the state carried
from the previous block); the member's own kernel (:func:`_integrate_prepared`) or, for
members whose block is linear, the shared one (:func:`_integrate_linear_group`, their columns
gathered by :func:`_column_block`); the response and end state (:func:`_finish_member`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from articulation.errors import DimensionError, ParameterError, SimulationError
from articulation.simulator.joint_mechanics.inputs import _series
from articulation.simulator.joint_mechanics.kernels import (
    _accel_1d,
    _accel_2d,
    _integrate_1d,
    _integrate_2d,
    _integrate_linear,
)
from articulation.simulator.joint_mechanics.members import MemberParameters
from articulation.simulator.joint_mechanics.spring import initial_state
from articulation.simulator.joint_mechanics.state import MemberResponse, MemberState
from articulation.simulator.joint_mechanics.wear import (
    _severity_series,
    clearance_m,
    stiffness_scale,
)

#: RK4 sub-step rule: ω_max·h stays at or below this (see the package docstring).
MAX_OMEGA_STEP = 0.3


def _column_block(columns: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A 2-D array holding ``columns`` (each shape (n,)) and the column index of each.

    Columns that are already contiguous columns of one Fortran-ordered block (as
    :func:`member_loads` and :func:`~articulation.simulator.road.road_base_accelerations`
    return them) are used in place; others are copied into a fresh block."""
    owner = columns[0].base
    if (
        isinstance(owner, np.ndarray)
        and owner.ndim == 2
        and owner.flags.f_contiguous
        and owner.dtype == np.float64
        and owner.shape[0] == columns[0].shape[0]
    ):
        start = owner.ctypes.data
        size = owner.shape[0] * owner.itemsize
        idx = []
        for col in columns:
            offset = col.ctypes.data - start
            if not (
                col.base is owner
                and col.strides == (owner.itemsize,)
                and col.shape == (owner.shape[0],)
                and offset % size == 0
                and 0 <= offset // size < owner.shape[1]
            ):
                break
            idx.append(offset // size)
        else:
            return owner, np.asarray(idx, dtype=np.int64)
    block = np.empty((columns[0].shape[0], len(columns)), order="F")
    for i, col in enumerate(columns):
        block[:, i] = col
    return block, np.arange(len(columns), dtype=np.int64)


def substeps(params: MemberParameters, fs_hz: float) -> int:
    """RK4 sub-steps per sample so that ω_max·h ≤ :data:`MAX_OMEGA_STEP`."""
    omega_max = math.sqrt(params.contact_stiffness_factor) * float(
        np.max(params.angular_frequency_rad_s)
    )
    return max(1, math.ceil(omega_max / fs_hz / MAX_OMEGA_STEP))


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
    # the outputs, set by the kernel's driver (unset before)
    x: np.ndarray = field(init=False)
    v: np.ndarray = field(init=False)
    a: np.ndarray = field(init=False)
    eng: np.ndarray = field(init=False)
    imp: np.ndarray = field(init=False)

    @property
    def n(self) -> int:
        return self.load.shape[0]

    @property
    def linear(self) -> bool:
        """True when every step of the block sees a gap of zero width and one stiffness: then
        the dead-zone spring is the linear spring k·x and the RK4 step needs no branch."""
        ks0 = self.start.stiffness_scale
        return (
            self.start.clearance_m == 0.0 and _all_equal(self.cl, 0.0) and _all_equal(self.ks, ks0)
        )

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


def _prepare_member(
    params: MemberParameters,
    load_n,
    fs_hz: float,
    severity,
    base_acceleration_mps2,
    state: MemberState | None,
    initial_displacement_m,
    initial_velocity_mps,
) -> _Prepared:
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
        base = _series(
            f"base_acceleration_mps2 of {params.member}", base_acceleration_mps2, n, n_axes
        )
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
        f0 = (
            load[0]
            if base_acceleration_mps2 is None
            else (load[0] - params.effective_mass_kg * base[0])
        )
        if initial_displacement_m is None and initial_velocity_mps is None:
            start = initial_state(params, f0, cl[0], ks[0])
        else:
            x0 = (
                np.zeros(n_axes)
                if initial_displacement_m is None
                else np.asarray(initial_displacement_m, dtype=float).reshape(n_axes)
            )
            v0 = (
                np.zeros(n_axes)
                if initial_velocity_mps is None
                else np.asarray(initial_velocity_mps, dtype=float).reshape(n_axes)
            )
            rho = float(np.hypot(*x0)) if n_axes == 2 else abs(float(x0[0]))
            start = MemberState(
                x0, v0, np.array(f0, dtype=float), float(cl[0]), float(ks[0]), rho >= 0.5 * cl[0]
            )
        first = 1  # sample 0 is the start state itself
    else:
        if state.displacement_m.shape != (n_axes,):
            raise DimensionError(
                f"state of {params.member} has {state.displacement_m.shape} "
                f"axes, member has {n_axes}"
            )
        start = state
        first = 0
    return _Prepared(
        params,
        load,
        base,
        base_acceleration_mps2 is not None,
        cl,
        ks,
        start,
        first,
        substeps(params, fs_hz),
    )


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
        prep.a[0, 0], eng = _accel_1d(
            x0[0], v0[0], f0[0], k0[0] * ks0, c[0], half0, p.gap_damping_fraction, inv_m
        )
    else:
        prep.a[0, 0], prep.a[0, 1], eng = _accel_2d(
            x0[0],
            x0[1],
            v0[0],
            v0[1],
            f0[0],
            f0[1],
            k0[0] * ks0,
            k0[1] * ks0,
            c[0],
            c[1],
            half0,
            p.gap_damping_fraction,
            inv_m,
        )
    return bool(eng)


def _integrate_prepared(prep: _Prepared, dt: float) -> None:
    """The member's own RK4 kernel (dead-zone spring, contact state, impacts)."""
    p, start = prep.params, prep.start
    n = prep.n
    prep.fill_total()
    total = cast(np.ndarray, prep.total)  # fill_total has set it
    prep.x, prep.v, prep.a = (np.empty((n, p.n_axes), order="F") for _ in range(3))
    k0 = p.stiffness_n_per_m * p.contact_stiffness_factor
    c = p.damping_n_s_per_m
    inv_m = 1.0 / p.effective_mass_kg
    # constant wear stays a stride-0 view: no series is formed for it
    half = np.broadcast_to(0.5 * prep.cl[0], (n,)) if prep.cl.strides == (0,) else 0.5 * prep.cl
    ks_c = prep.ks
    prep.eng = np.empty(n, dtype=bool)
    prep.imp = np.zeros(n, dtype=bool)
    if prep.first == 1:
        prep.eng[0] = _first_sample(prep)
    x0, v0 = start.displacement_m, start.velocity_mps
    try:
        if p.n_axes == 1:
            _integrate_1d(
                np.ascontiguousarray(total[:, 0]),
                half,
                ks_c,
                k0[0],
                c[0],
                p.gap_damping_fraction,
                inv_m,
                prep.n_sub,
                dt,
                prep.first,
                x0[0],
                v0[0],
                start.force_n[0],
                0.5 * start.clearance_m,
                start.stiffness_scale,
                prep.x[:, 0],
                prep.v[:, 0],
                prep.a[:, 0],
                prep.eng,
                prep.imp,
            )
        else:
            _integrate_2d(
                total,
                half,
                ks_c,
                k0[0],
                k0[1],
                c[0],
                c[1],
                p.gap_damping_fraction,
                inv_m,
                prep.n_sub,
                dt,
                prep.first,
                x0[0],
                x0[1],
                v0[0],
                v0[1],
                start.force_n[0],
                start.force_n[1],
                0.5 * start.clearance_m,
                start.stiffness_scale,
                prep.x,
                prep.v,
                prep.a,
                prep.eng,
                prep.imp,
            )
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
        prep.x, prep.v, prep.a = out_x[:, i : i + m], out_v[:, i : i + m], out_a[:, i : i + m]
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
        loads,
        load_col,
        bases,
        base_col.astype(np.int64),
        np.array([p.effective_mass_kg for p in params]),
        np.array(
            [
                (p.stiffness_n_per_m * p.contact_stiffness_factor)[j] * prep.start.stiffness_scale
                for p, (prep, j) in zip(params, axes, strict=True)
            ]
        ),
        np.array([p.damping_n_s_per_m[j] for p, (_, j) in zip(params, axes, strict=True)]),
        np.array([1.0 / p.effective_mass_kg for p in params]),
        n_sub,
        dt,
        first,
        np.array([prep.start.displacement_m[j] for prep, j in axes]),
        np.array([prep.start.velocity_mps[j] for prep, j in axes]),
        np.array([prep.start.force_n[j] for prep, j in axes]),
        out_x,
        out_v,
        out_a,
    )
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
    end = MemberState(
        prep.x[-1].copy(),
        prep.v[-1].copy(),
        prep.total_at(prep.n - 1),
        float(prep.cl[-1]),
        float(prep.ks[-1]),
        bool(prep.eng[-1]),
    )
    response = MemberResponse(
        p.member, p.axes, prep.x, prep.v, prep.a, prep.base, prep.eng, prep.imp, prep.cl, prep.ks
    )
    return response, end
