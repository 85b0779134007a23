"""One channel's samples as the vehicle sends them: :class:`ChannelStream`."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True, eq=False)
class ChannelStream:
    """One channel's samples as the vehicle sends them.

    Attributes
    ----------
    channel_id : str
        Id in :mod:`articulation.layout`.
    rate_hz : float or None
        Sample rate, Hz; None for an event channel.
    k0 : int
        Grid index of the first sample (sample i is at ``(k0 + i) / rate_hz`` on the vehicle
        clock); -1 for an event channel.
    values : numpy.ndarray, shape (n,)
        Readings in the channel's unit (event channel: event timestamps, s).
    valid : numpy.ndarray of bool, shape (n,), or None
        False where a sample was lost (dropout; an event lost while the switch was stuck);
        None when every sample is valid.
    """

    channel_id: str
    rate_hz: float | None
    k0: int
    values: np.ndarray
    valid: np.ndarray | None = None

    @property
    def t_s(self) -> np.ndarray:
        """Sample times on the vehicle clock, s, shape (n,)."""
        if self.rate_hz is None:
            return self.values
        return (self.k0 + np.arange(self.values.shape[0])) / self.rate_hz

    @property
    def n_valid(self) -> int:
        """Number of valid samples."""
        return self.values.shape[0] if self.valid is None else int(np.count_nonzero(self.valid))
