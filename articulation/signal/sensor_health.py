"""Health of every sensor from its own stream: dropout and stuck output, sample by sample.

Two signatures that need no model (research note section 1.8, fault primitives): a **dropout**
(samples missing, the batch's ``valid`` mask false) lasting at least ``dropout_s``, and a
**stuck** output (bit-identical consecutive samples) lasting at least ``stuck_s`` on a channel
whose noise makes identical samples practically impossible while it works. Run lengths are
counted sample by sample and carried across batches, so a stream gives the same flags however
it is cut; the flag changes are reported with the time of the sample that caused them.

The primary angle sensor gets a far richer diagnosis from the fusion (jump, drift, noise,
stuck against the gyros); the valve diagnostics see swapped pressure channels. This module is the
floor under every sensor of the layout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from articulation.errors import ParameterError

#: Channel kinds whose output may legitimately stay constant (a bus at a stop reads 0 m/s; a
#: package temperature at 1 Hz may repeat its quantised value; a 12-bit pressure transmitter
#: at steady pressure repeats codes for seconds on the simulated streams).
NO_STUCK_TEST = ("speed", "setpoint", "event", "temperature", "pressure")


@dataclass(frozen=True, slots=True)
class SensorHealthParams:
    """Thresholds of the sensor checks, s."""

    dropout_s: float = 0.05  # missing for 50 ms: the fusion's dropout target
    stuck_s: float = 2.0  # identical samples for 2 s

    def __post_init__(self) -> None:
        if not (self.dropout_s > 0 and self.stuck_s > 0):
            raise ParameterError(
                f"dropout_s and stuck_s must be positive, were {self.dropout_s}, {self.stuck_s}"
            )


def run_lengths(flags: np.ndarray, carry: int) -> np.ndarray:
    """Length of the current run of True up to and including each sample, continuing a run of
    ``carry`` samples from before; 0 where the flag is False. Shape as ``flags``."""
    n = flags.size
    idx = np.arange(n)
    last_false = np.maximum.accumulate(np.where(~flags, idx, -1))
    run = idx - last_false
    return np.where(last_false < 0, run + carry, run) * flags


_RECOVERED, _DROPOUT, _STUCK = 0, 1, 2
_CAUSES = ("recovered", "dropout", "stuck")


@njit(cache=True)
def _check_runs(
    values, valid, n_dropout, n_stuck, invalid_run, equal_run, last_value, faulty, flips, codes
):
    """The run lengths of :func:`run_lengths` sample by sample, continued from the carried
    state: a dropout is ``n_dropout`` invalid samples in a row, stuck ``n_stuck`` equal valid
    samples (``n_stuck`` 0: no stuck test); each change of the flag is written to ``flips``
    (sample index) and ``codes`` (0 recovered, 1 dropout, 2 stuck: dropout wins). Returns the
    number of changes and the state after the last sample (invalid run, equal run, last valid
    value, flag). Reads no module constant."""
    m = 0
    prev = last_value  # the sample before, valid or not (the last valid one before the batch)
    for i in range(values.shape[0]):
        v = values[i]
        ok = valid[i]
        invalid_run = 0 if ok else invalid_run + 1
        dropout = invalid_run >= n_dropout
        stuck = False
        if n_stuck > 0:
            equal_run = equal_run + 1 if (ok and v == prev) else 0
            stuck = equal_run + 1 >= n_stuck  # a run of k equal steps is k + 1 equal samples
        prev = v
        now = dropout or stuck
        if now != faulty:
            flips[m] = i
            codes[m] = 1 if dropout else (2 if stuck else 0)
            m += 1
            faulty = now
        if ok:
            last_value = v
    return m, invalid_run, equal_run, last_value, faulty


@dataclass(frozen=True, slots=True)
class FlagChanges:
    """The changes of a channel's fault flag that one :meth:`ChannelCheck.process` call found.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (m,)
        Time of the sample that changed the flag, s (vehicle clock).
    faulty : numpy.ndarray of bool, shape (m,)
        The flag from that sample on.
    cause : tuple of str, length m
        ``"dropout"``, ``"stuck"`` or ``"recovered"``.
    """

    t_s: np.ndarray
    faulty: np.ndarray
    cause: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.t_s.size)


_NO_CHANGES = FlagChanges(np.zeros(0), np.zeros(0, bool), ())


class ChannelCheck:
    """Run-length state of one regularly sampled channel (dropout and stuck).

    Parameters
    ----------
    rate_hz : float
        Sample rate of the channel, Hz (sample k is at time k / rate_hz).
    stuck_test : bool
        Whether identical samples are a fault on this channel (:data:`NO_STUCK_TEST`).
    params : SensorHealthParams
    """

    def __init__(self, rate_hz: float, stuck_test: bool, params: SensorHealthParams):
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ParameterError(f"rate_hz must be finite and > 0, was {rate_hz!r}")
        self.rate_hz = float(rate_hz)
        self.stuck_test = bool(stuck_test)
        self.params = params
        self.n_dropout = max(1, int(round(params.dropout_s * rate_hz)))
        self.n_stuck = max(2, int(round(params.stuck_s * rate_hz))) if stuck_test else 0
        self._invalid_run = 0
        self._equal_run = 0
        self._last_value = np.nan
        self._faulty = False

    @property
    def faulty(self) -> bool:
        """The channel's fault flag after the last sample processed."""
        return self._faulty

    def process(self, k0: int, values: np.ndarray, valid: np.ndarray) -> FlagChanges:
        """Consume samples k0, k0 + 1, ... of the channel and report every change of the flag.

        Parameters
        ----------
        k0 : int
            Grid index of the first sample (time k0 / rate_hz).
        values : numpy.ndarray, shape (n,)
            Samples, in the channel's unit.
        valid : numpy.ndarray of bool, shape (n,)
            False where a sample is missing.

        Returns
        -------
        FlagChanges
            Empty for a healthy stream (which builds no time vector).
        """
        if values.size == 0:
            return _NO_CHANGES
        if (
            not self._faulty
            and self._invalid_run == 0
            and self._equal_run == 0
            and valid.all()
            and (
                not self.n_stuck
                or (values[0] != self._last_value and not np.any(values[1:] == values[:-1]))
            )
        ):
            # the common case, a healthy stream: no run can start, nothing changes
            self._last_value = float(values[-1])
            return _NO_CHANGES
        # runs may start: count them sample by sample in one compiled pass (the quantised
        # streams of a vehicle repeat samples often enough that this is the usual path)
        flips = np.empty(values.size, np.int64)
        codes = np.empty(values.size, np.int8)
        m, self._invalid_run, self._equal_run, self._last_value, self._faulty = _check_runs(
            np.ascontiguousarray(values, dtype=np.float64),
            np.ascontiguousarray(valid, dtype=np.bool_),
            self.n_dropout,
            self.n_stuck,
            self._invalid_run,
            self._equal_run,
            self._last_value,
            self._faulty,
            flips,
            codes,
        )
        if m == 0:
            return _NO_CHANGES
        return FlagChanges(
            (k0 + flips[:m]) / self.rate_hz,
            codes[:m] != _RECOVERED,
            tuple(_CAUSES[c] for c in codes[:m].tolist()),
        )

    def restarted(self) -> ChannelCheck:
        """A check of the same channel after a gap in the data: the runs start afresh (a gap is
        not a dropout of the sensor), the fault flag is kept (the sensor is not known to have
        recovered)."""
        new = ChannelCheck(self.rate_hz, self.stuck_test, self.params)
        new._faulty = self._faulty
        return new

    def state_dict(self) -> dict:
        """The run lengths, the last valid sample and the flag as plain data."""
        return {
            "invalid_run": self._invalid_run,
            "equal_run": self._equal_run,
            "last_value": self._last_value,
            "faulty": self._faulty,
        }

    @classmethod
    def from_state_dict(
        cls, d: dict, rate_hz: float, stuck_test: bool, params: SensorHealthParams
    ) -> ChannelCheck:
        """A check built with these arguments (as :class:`ChannelCheck`) and restored to ``d``,
        a :meth:`state_dict` of a check of the same channel."""
        check = cls(rate_hz, stuck_test, params)
        check._invalid_run = int(d["invalid_run"])
        check._equal_run = int(d["equal_run"])
        check._last_value = float(d["last_value"])
        check._faulty = bool(d["faulty"])
        return check
