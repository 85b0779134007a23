"""The buffer of one regular input stream: samples received but not yet processed.

The stream wrapper (:mod:`.stream`) keeps one :class:`_Pending` per channel and hands the
kernel what every stream has covered; a buffer checks that blocks follow each other on the
stream's grid and is part of the checkpoint (:meth:`_Pending.to_dict`).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from articulation.batches import Block
from articulation.errors import DataError, DimensionError


class _Pending:
    """Unprocessed samples of one regular stream: values, validity, grid index of the first."""

    __slots__ = ("k0", "values", "valid")

    def __init__(self) -> None:
        self.k0 = -1  # unknown until the first block
        self.values = np.zeros(0)
        self.valid = np.zeros(0, dtype=bool)

    @property
    def end(self) -> int:
        """One past the last received grid index (-1 before the first block)."""
        return self.k0 + self.values.size if self.k0 >= 0 else -1

    def append(self, name: str, block: Block) -> None:
        values = np.asarray(block.values, dtype=float)
        if values.ndim != 1:
            raise DimensionError(f"{name}: values must be 1-D, had shape {values.shape}")
        k0 = int(block.k0)
        if k0 < 0:
            raise DataError(f"{name}: block needs its grid index k0 (>= 0), was {k0}")
        if self.k0 >= 0 and k0 != self.end:
            raise DataError(
                f"{name}: block starts at grid index {k0}, expected {self.end} "
                f"(a gap or an overlap in the stream)"
            )
        valid = np.isfinite(values)  # non-finite samples count as missing
        if block.valid is not None:
            mask = np.asarray(block.valid, dtype=bool)
            if mask.shape != values.shape:
                raise DimensionError(
                    f"{name}: valid must have shape {values.shape}, was {mask.shape}"
                )
            valid &= mask
        if not valid.all():
            values = np.where(valid, values, 0.0)
        if self.k0 < 0:
            self.k0 = k0
        if self.values.size == 0:  # the usual case: the buffer was consumed, no copy needed
            self.values, self.valid = values, valid
        else:
            self.values = np.concatenate((self.values, values))
            self.valid = np.concatenate((self.valid, valid))

    def drop_before(self, k: int) -> None:
        """Forget samples with grid index < k."""
        if self.k0 < 0 or k <= self.k0:
            return
        cut = min(k - self.k0, self.values.size)
        self.values = self.values[cut:]
        self.valid = self.valid[cut:]
        self.k0 += cut

    def own(self) -> None:
        """Copy buffered samples that are views of someone else's memory."""
        if self.values.size and not self.values.flags.owndata:
            self.values = self.values.copy()
        if self.valid.size and not self.valid.flags.owndata:
            self.valid = self.valid.copy()

    def to_dict(self) -> dict:
        return {"k0": int(self.k0), "values": self.values.copy(), "valid": self.valid.copy()}

    @classmethod
    def from_dict(cls, d: Mapping) -> _Pending:
        p = cls()
        p.k0 = int(d["k0"])
        p.values = np.asarray(d["values"], dtype=float).copy()
        p.valid = np.asarray(d["valid"], dtype=bool).copy()
        if p.values.shape != p.valid.shape or p.values.ndim != 1:
            raise DataError("valve monitor checkpoint: pending values and valid differ in shape")
        return p
