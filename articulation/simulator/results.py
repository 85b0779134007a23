"""The result of a vehicle run: every state and the spec's section-14 outputs, named, with units."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from articulation.errors import DataError, DimensionError, ParameterError
from articulation.simulator.dynamics import OUTPUT_NAMES, OUTPUTS, STATE_NAMES, STATE_UNITS

_STATE_INDEX = {n: i for i, n in enumerate(STATE_NAMES)}
_OUTPUT_INDEX = {n: i for i, n in enumerate(OUTPUT_NAMES)}
_UNITS = dict(zip(STATE_NAMES, STATE_UNITS, strict=True)) | {o[0]: o[1] for o in OUTPUTS}
FORMAT_VERSION = 1


@dataclass(frozen=True)
class SimulationResult:
    """States and outputs on a uniform time grid (time-major).

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Time on the vehicle clock, s.
    states : ndarray, shape (n, 13)
        State vector of spec 4.1 (names :data:`STATE_NAMES`), SI.
    outputs : ndarray, shape (n, N_OUTPUTS)
        Diagnostic outputs of spec 14 (names :data:`OUTPUT_NAMES`), SI.
    meta : dict
        JSON-serialisable description of the run (model, manoeuvre, strategy, dt, status).
    """

    t_s: np.ndarray
    states: np.ndarray
    outputs: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = self.t_s.shape[0]
        if self.states.shape != (n, len(STATE_NAMES)):
            raise DimensionError(
                f"states must have shape ({n}, {len(STATE_NAMES)}), was {self.states.shape}"
            )
        if self.outputs.shape != (n, len(OUTPUT_NAMES)):
            raise DimensionError(
                f"outputs must have shape ({n}, {len(OUTPUT_NAMES)}), was {self.outputs.shape}"
            )

    @property
    def names(self) -> tuple[str, ...]:
        """Every series name: states then outputs."""
        return STATE_NAMES + OUTPUT_NAMES

    def __getitem__(self, name: str) -> np.ndarray:
        """The series ``name`` (a state or an output), shape (n,), SI."""
        if name in _STATE_INDEX:
            return self.states[:, _STATE_INDEX[name]]
        if name in _OUTPUT_INDEX:
            return self.outputs[:, _OUTPUT_INDEX[name]]
        raise ParameterError(f"unknown series {name!r}; known: {', '.join(self.names)}")

    @staticmethod
    def unit(name: str) -> str:
        """SI unit of series ``name``."""
        if name not in _UNITS:
            raise ParameterError(f"unknown series {name!r}")
        return _UNITS[name]

    @property
    def dt_s(self) -> float:
        """Output interval, s."""
        return float(self.meta.get("output_dt_s", self.t_s[1] - self.t_s[0]))

    def point_acceleration(self, body: str, x_m: float, y_m: float) -> np.ndarray:
        """Inertial acceleration of a body point in body axes ([E14.1]), shape (n, 2), m/s^2.

        Parameters
        ----------
        body : {"front", "rear"}
        x_m, y_m : float
            Point coordinates relative to the body's CG in its frame (x forward, y left), m.
        """
        if body == "front":
            ax, ay, w, wd = self["a1x"], self["a1y"], self["omega1"], self["omega1_dot"]
        elif body == "rear":
            ax, ay, w, wd = self["a2x"], self["a2y"], self["omega2"], self["omega2_dot"]
        else:
            raise ParameterError(f"body must be 'front' or 'rear', was {body!r}")
        return np.column_stack((ax - wd * y_m - w * w * x_m, ay + wd * x_m - w * w * y_m))

    def point_velocity(self, body: str, x_m: float, y_m: float) -> np.ndarray:
        """Velocity of a body point in body axes ([E14.1]), shape (n, 2), m/s."""
        if body == "front":
            vx, vy, w = self["u"], self["v"], self["omega1"]
        elif body == "rear":
            vx, vy, w = self["u2"], self["v2"], self["omega2"]
        else:
            raise ParameterError(f"body must be 'front' or 'rear', was {body!r}")
        return np.column_stack((vx - w * y_m, vy + w * x_m))

    def positions(self) -> dict[str, np.ndarray]:
        """Inertial positions (spec 14.1) of C1, axle 1, joint, axle 3 and C2, each (n, 2), m."""
        m = self.meta["model"]["vehicle"]
        x1, y1, psi1, psi2 = self["X1"], self["Y1"], self["psi1"], self["psi2"]
        e1 = np.column_stack((np.cos(psi1), np.sin(psi1)))
        e2 = np.column_stack((np.cos(psi2), np.sin(psi2)))
        c1 = np.column_stack((x1, y1))
        joint = c1 - m["c1"] * e1
        return {
            "C1": c1,
            "axle1": c1 + m["a1"] * e1,
            "axle2": c1 - m["b2"] * e1,
            "joint": joint,
            "axle3": joint - (m["c2"] + m["d3"]) * e2,
            "C2": joint - m["c2"] * e2,
        }

    def window(self, t0_s: float, t1_s: float) -> np.ndarray:
        """Boolean mask of samples with t0_s <= t <= t1_s (+ half a sample), shape (n,)."""
        tol = 0.5 * self.dt_s
        return (self.t_s >= t0_s - tol) & (self.t_s <= t1_s + tol)

    def save(self, path: str | Path) -> Path:
        """Write to a compressed ``.npz`` (arrays plus names, units and meta as JSON)."""
        path = Path(path)
        np.savez_compressed(
            path,
            t_s=self.t_s,
            states=self.states,
            outputs=self.outputs,
            header=np.array(
                json.dumps(
                    {
                        "format_version": FORMAT_VERSION,
                        "state_names": STATE_NAMES,
                        "output_names": OUTPUT_NAMES,
                        "units": _UNITS,
                        "meta": self.meta,
                    }
                )
            ),
        )
        return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")

    @classmethod
    def load(cls, path: str | Path) -> SimulationResult:
        """Read a file written by :meth:`save`; checks names against this version's layout."""
        with np.load(Path(path), allow_pickle=False) as f:
            header = json.loads(str(f["header"]))
            if (
                tuple(header["state_names"]) != STATE_NAMES
                or tuple(header["output_names"]) != OUTPUT_NAMES
            ):
                raise DataError(
                    f"{path}: series layout differs from this version's "
                    f"(format {header.get('format_version')})"
                )
            return cls(t_s=f["t_s"], states=f["states"], outputs=f["outputs"], meta=header["meta"])
