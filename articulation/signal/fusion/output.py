"""What :meth:`.stream.AngleFusion.process` returns: :class:`FusionOutput`, built from the rows.

Rows on the output grid t_k = k * ``output_period_s`` (package docstring) with the state and
covariance in the order of :data:`.slots.STATE_NAMES`, plus the fault events of the detector
(research note section 3.5; ``docs/estimators-fusion.md`` "Public API"). The column layout
the kernel writes is ``_OUT_*`` of :mod:`.slots`.
"""

from collections.abc import Iterable
from dataclasses import dataclass, fields

import numpy as np

from articulation.signal.fusion.slots import (
    _N_OUT_FLOAT,
    _OUT_COV,
    _OUT_FLOAT_COLUMNS,
    _OUT_INT_COLUMNS,
    _OUT_STATE,
    N_X,
)


@dataclass(frozen=True, slots=True)
class FusionOutput:
    """Output of :meth:`AngleFusion.process`: rows on the output grid plus fault events.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Grid times k * output_period_s, s.
    angle_rad, angle_sigma_rad : ndarray, shape (n,)
        Fused articulation angle and its standard deviation, rad.
    rate_radps, rate_sigma_radps : ndarray, shape (n,)
        Articulation rate and its standard deviation, rad/s.
    bias_radps, bias_sigma_radps : ndarray, shape (n,)
        Bias of omega1 - omega2 (at zero yaw rate) and its standard deviation, rad/s.
    nis : ndarray, shape (n,)
        NIS of the last primary sample in the interval (t_{k-1}, t_k] (NaN if none),
        dimensionless; computed for rejected samples and while FAILED as well.
    time_since_alignment_s : ndarray, shape (n,)
        Time since the last applied alignment event, s (NaN before the first).
    sources : ndarray of int, shape (n,)
        Bitmask of :class:`~articulation.signal.angle_faults.Source`.
    status : ndarray of int, shape (n,)
        :class:`~articulation.signal.angle_faults.PrimaryStatus`.
    fault : ndarray of int, shape (n,)
        :class:`~articulation.signal.angle_faults.PrimaryFault` while FAILED / RECOVERING.
    gyro_status, gyro_fault, gyro_unit : ndarray of int, shape (n,)
        :class:`~articulation.signal.angle_faults.GyroStatus`, ``GyroFault`` and ``GyroUnit``
        bits of the gyro-difference path (the GYRO source bit is set only while it is OK).
    state : ndarray, shape (n, 8)
        The whole state x in the order of :data:`STATE_NAMES` (SI units of those names).
    covariance : ndarray, shape (n, 8, 8)
        State covariance P in the same order (products of those units), e.g. for NEES or for
        bounds on combinations of the states.
    event_t_s : ndarray, shape (m,)
        Times at which a fault was detected or a recovery decided, s.
    event_kind : ndarray of int, shape (m,)
        :class:`~articulation.signal.angle_faults.FaultEventKind`.
    event_fault : ndarray of int, shape (m,)
        :class:`~articulation.signal.angle_faults.PrimaryFault` of each event (``GyroFault`` for
        the GYRO_* kinds).
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    angle_sigma_rad: np.ndarray
    rate_radps: np.ndarray
    rate_sigma_radps: np.ndarray
    bias_radps: np.ndarray
    bias_sigma_radps: np.ndarray
    nis: np.ndarray
    time_since_alignment_s: np.ndarray
    sources: np.ndarray
    status: np.ndarray
    fault: np.ndarray
    gyro_status: np.ndarray
    gyro_fault: np.ndarray
    gyro_unit: np.ndarray
    state: np.ndarray
    covariance: np.ndarray
    event_t_s: np.ndarray
    event_kind: np.ndarray
    event_fault: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)

    @classmethod
    def concatenate(cls, outputs: Iterable["FusionOutput"]) -> "FusionOutput":
        """Join consecutive outputs (e.g. of many ``process`` calls) into one.

        Parameters
        ----------
        outputs : iterable of FusionOutput
            In processing order.
        """
        outputs = list(outputs)
        if not outputs:
            return _empty_output()
        return cls(
            **{f.name: np.concatenate([getattr(o, f.name) for o in outputs]) for f in fields(cls)}
        )


def _empty_output() -> FusionOutput:
    return _make_output(
        np.empty((0, _N_OUT_FLOAT)),
        np.empty((0, len(_OUT_INT_COLUMNS)), dtype=np.int64),
        np.empty(0),
        np.empty((0, 2), dtype=np.int64),
    )


def _make_output(out_f, out_i, log_f, log_i) -> FusionOutput:
    columns = {name: out_f[:, j].copy() for j, name in enumerate(_OUT_FLOAT_COLUMNS)}
    columns.update({name: out_i[:, j].copy() for j, name in enumerate(_OUT_INT_COLUMNS)})
    return FusionOutput(
        **columns,
        state=out_f[:, _OUT_STATE:_OUT_COV].copy(),
        covariance=out_f[:, _OUT_COV:].reshape(-1, N_X, N_X).copy(),
        event_t_s=log_f.copy(),
        event_kind=log_i[:, 0].copy(),
        event_fault=log_i[:, 1].copy(),
    )
