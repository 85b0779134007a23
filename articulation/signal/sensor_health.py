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

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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


class ChannelCheck:
    """Run-length state of one channel (dropout and stuck)."""

    def __init__(self, rate_hz: float, stuck_test: bool, params: SensorHealthParams):
        self.n_dropout = max(1, int(round(params.dropout_s * rate_hz)))
        self.n_stuck = max(2, int(round(params.stuck_s * rate_hz))) if stuck_test else 0
        self.invalid_run = 0
        self.equal_run = 0
        self.last_value = np.nan
        self.faulty = False

    def feed(
        self, values: np.ndarray, valid: np.ndarray, time_of: Callable[[np.ndarray], np.ndarray]
    ) -> list:
        """Consume samples; returns [(t_s, faulty, cause)] at every change of the flag.

        ``values`` and ``valid`` have shape (n,); ``time_of`` maps an int array of sample
        indices to their times, s (called only when a flag changes: the healthy case builds
        no time vector)."""
        if values.size == 0:
            return []
        if (
            not self.faulty
            and self.invalid_run == 0
            and self.equal_run == 0
            and valid.all()
            and (
                not self.n_stuck
                or (values[0] != self.last_value and not np.any(values[1:] == values[:-1]))
            )
        ):
            # the common case, a healthy stream: no run can start, nothing changes
            self.last_value = float(values[-1])
            return []
        inv = run_lengths(~valid, self.invalid_run)
        dropout = inv >= self.n_dropout
        stuck = np.zeros(values.size, bool)
        if self.n_stuck:
            prev = np.concatenate(([self.last_value], values[:-1]))
            same = (values == prev) & valid
            eq = run_lengths(same, self.equal_run)
            stuck = eq + 1 >= self.n_stuck  # a run of k equal steps is k + 1 equal samples
            self.equal_run = int(eq[-1])
        faulty = dropout | stuck
        changes = []
        before = self.faulty
        flips = np.flatnonzero(faulty != np.concatenate(([before], faulty[:-1])))
        times = time_of(flips) if flips.size else flips
        for i, t in zip(flips.tolist(), np.asarray(times, dtype=float).tolist(), strict=True):
            cause = "dropout" if dropout[i] else "stuck" if stuck[i] else "recovered"
            changes.append((t, bool(faulty[i]), cause))
        self.faulty = bool(faulty[-1])
        self.invalid_run = int(inv[-1])
        last_valid = np.flatnonzero(valid)
        if last_valid.size:
            self.last_value = float(values[last_valid[-1]])
        return changes

    def state_dict(self) -> dict:
        return {
            "invalid_run": self.invalid_run,
            "equal_run": self.equal_run,
            "last_value": self.last_value,
            "faulty": self.faulty,
        }

    def load_state_dict(self, d: dict) -> None:
        self.invalid_run = int(d["invalid_run"])
        self.equal_run = int(d["equal_run"])
        self.last_value = float(d["last_value"])
        self.faulty = bool(d["faulty"])
