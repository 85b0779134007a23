"""A simulation result as the stream generation reads it (:class:`_Run`): the series it needs,
gathered once into contiguous columns on the run's uniform grid, and the derived series several
sensors share (cos γ, sin γ, ω², the valve command of the damping level, channel time grids).

The gather is compiled (:func:`_gather_rows`); it reads no module constant, so its numba cache is
complete without this file's globals.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from articulation.errors import DataError, DimensionError
from articulation.plant import LEVEL_SET_POINT_PA
from articulation.simulator import sensors as sn
from articulation.simulator.dynamics import OUTPUT_NAMES, STATE_NAMES
from articulation.simulator.results import SimulationResult

_STATE = {n: i for i, n in enumerate(STATE_NAMES)}
_OUTPUT = {n: i for i, n in enumerate(OUTPUT_NAMES)}
# series of the run the generation reads, gathered once into contiguous columns
_STATE_COLS = ("gamma", "u", "omega1", "omega2", "p_L1", "p_L2", "p_P1", "p_P2")
_OUTPUT_COLS = (
    "gamma_rate",
    "pin_force_x",
    "pin_force_y",
    "force_L",
    "force_P",
    "omega1_dot",
    "omega2_dot",
    "a1x",
    "a1y",
    "a2x",
    "a2y",
    "steering_wheel_angle",
    "damping_level",
    "emergency",
    "turning",
    "p_set_L",
    "p_set_P",
    "orifice_area_L",
    "orifice_area_P",
    "dp_L",
    "dp_P",
)


class _Run:
    """Contiguous columns of a simulation result on its uniform grid (the last off-grid row of
    ``Simulator.result()`` dropped)."""

    def __init__(self, result: SimulationResult) -> None:
        t = np.asarray(result.t_s, dtype=float)
        if t.ndim != 1 or t.shape[0] < 16:
            raise DimensionError(f"the simulation result needs >= 16 samples, has {t.shape}")
        dt = result.dt_s
        n = t.shape[0]
        if abs(t[0]) > 1e-9:
            raise DataError(f"the simulation result must start at t = 0 s, starts at {t[0]} s")
        if abs(t[-1] - (n - 1) * dt) > 1e-6 * dt:  # an off-grid final state
            n -= 1
        if np.max(np.abs(t[:n] - np.arange(n) * dt)) > 1e-6 * dt:
            raise DataError("the simulation result is not on a uniform grid")
        self.n = n
        self.fs_hz = 1.0 / dt
        self.t_s = np.arange(n) * dt
        s, s_finite = _gather_columns(result.states, [_STATE[c] for c in _STATE_COLS], n)
        o, o_finite = _gather_columns(result.outputs, [_OUTPUT[c] for c in _OUTPUT_COLS], n)
        if not (s_finite and o_finite):
            raise DataError("the simulation result contains non-finite values")
        self.col = dict(zip(_STATE_COLS, s, strict=True)) | dict(zip(_OUTPUT_COLS, o, strict=True))
        self.cos_g = np.cos(self.col["gamma"])
        self.sin_g = np.sin(self.col["gamma"])
        self.result = result
        self._times: dict[float, np.ndarray] = {}
        # the valve command of the damping level in effect (section 2.4), same for both valves
        level = np.clip(np.rint(self.col["damping_level"]), 0, len(LEVEL_SET_POINT_PA) - 1)
        self.setpoint_command_pa = np.asarray(LEVEL_SET_POINT_PA, dtype=float)[
            level.astype(np.intp)
        ]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.col[name]

    def yaw_rate_squared(self, body: str) -> np.ndarray:
        """ω² of a unit (``"front"``: ω1, ``"rear"``: ω2), rad²/s², shape (n,); cached."""
        key = "w2_" + ("1" if body == "front" else "2")
        if key not in self.col:
            w = self.col["omega1" if body == "front" else "omega2"]
            self.col[key] = w * w
        return self.col[key]

    def rigid_body_terms(self, body: str, x_m: float, y_m: float, axes: list[int]):
        """Series and weights of the rigid-body acceleration of a body point ([E14.1]).

        ``a_x = a_cx − ω²·x − ω̇·y`` (axis 0), ``a_y = a_cy − ω²·y + ω̇·x`` (axis 1) in the
        unit's body frame, with the unit's centre-of-gravity acceleration, yaw rate and yaw
        acceleration, for each of ``axes``. Returns ``(series, weights)`` as
        :func:`sensors.measure_accelerometer_from_series` takes them (weights (len(axes),
        4) over [a_cx, a_cy, ω², ω̇]); a lever of zero gives a zero weight (skipped).
        """
        u = "1" if body == "front" else "2"
        series = [
            self.col[f"a{u}x"],
            self.col[f"a{u}y"],
            self.yaw_rate_squared(body),
            self.col[f"omega{u}_dot"],
        ]
        weights = np.zeros((len(axes), 4))
        for r, a in enumerate(axes):
            weights[r, a] = 1.0
            along, across = (x_m, y_m) if a == 0 else (y_m, x_m)
            weights[r, 2] = -along
            weights[r, 3] = -across if a == 0 else across
        return series, weights

    def channel_times(self, rate_hz: float) -> np.ndarray:
        """Grid times k / rate_hz in [0, t_end) of a channel, s (cached per rate, read-only)."""
        if rate_hz not in self._times:
            t = sn.channel_times(0.0, float(self.t_s[-1]), rate_hz)
            t.flags.writeable = False
            self._times[rate_hz] = t
        return self._times[rate_hz]


def _gather_columns(matrix: np.ndarray, columns: list[int], n: int) -> tuple[np.ndarray, bool]:
    """``matrix[:n, columns].T`` as a C-contiguous (len(columns), n) array, and whether every
    gathered value is finite.

    A result row holds every series, so reading one strided column walks the whole result;
    the compiled gather reads each row once and writes all wanted columns from it."""
    out = np.empty((len(columns), n))
    m = np.asarray(matrix, dtype=np.float64)
    if m.strides[1] != m.itemsize:
        m = np.ascontiguousarray(m)
    finite = _gather_rows(m, np.asarray(columns, dtype=np.intp), n, out)
    return out, finite


@njit(cache=True)
def _gather_rows(matrix, columns, n, out):
    # a sum is non-finite iff a term is: the check rides along with the copy
    total = 0.0
    k = columns.shape[0]
    for i in range(n):
        for j in range(k):
            v = matrix[i, columns[j]]
            out[j, i] = v
            total += v
    return math.isfinite(total)
