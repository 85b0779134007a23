"""Every channel's stream of one run and the ground truth beside them: :class:`StreamSet`."""

from __future__ import annotations

from dataclasses import dataclass, field

from articulation.batches import Batch
from articulation.errors import ParameterError
from articulation.layout import Layout
from articulation.simulator.faults import Fault
from articulation.simulator.streams.batching import _cut_batches
from articulation.simulator.streams.channel import ChannelStream
from articulation.simulator.streams.truth import Truth


@dataclass(frozen=True, slots=True, eq=False)
class StreamSet:
    """Every channel's stream of one run and the ground truth beside them.

    Attributes
    ----------
    channels : dict of str to ChannelStream
        Channel id -> stream, in layout order.
    truth : Truth
    faults : tuple of Fault
        The faults of the run (mechanical, valve and sensor).
    t_end_s : float
        End of the record, s: regular channels hold their grid samples in [0, t_end_s).
    layout : Layout
    meta : dict
        JSON-ready description (road class, seeds, rates, run meta of the simulation).
    """

    channels: dict[str, ChannelStream]
    truth: Truth
    faults: tuple[Fault, ...]
    t_end_s: float
    layout: Layout
    meta: dict = field(default_factory=dict)

    def __getitem__(self, channel_id: str) -> ChannelStream:
        try:
            return self.channels[channel_id]
        except KeyError:
            raise ParameterError(f"no stream for channel {channel_id!r}") from None

    @property
    def n_samples(self) -> int:
        """Total number of samples (events included) over all channels."""
        return sum(s.values.shape[0] for s in self.channels.values())

    def cut_batches(self, vehicle_id: str, batch_s: float, seq0: int = 0) -> list[Batch]:
        """The streams as the service receives them: consecutive validated ingest batches.

        Batch j covers ``[j·batch_s, (j+1)·batch_s)`` (the last one ends at :attr:`t_end_s`)
        and carries every channel's grid samples inside it (:func:`articulation.batches.
        grid_range`), with its ``valid`` mask where samples were lost; lost events are not
        sent. Sequence numbers run from ``seq0``. Blocks are views into the streams (no copy).

        Parameters
        ----------
        vehicle_id : str
            Vehicle id of the batches (``batches.VEHICLE_ID_PATTERN``).
        batch_s : float
            Batch length, s, in (0, ``batches.MAX_BATCH_DURATION_S``].
        seq0 : int
            Sequence number of the first batch, in ``[0, batches.MAX_SEQ]``.

        Returns
        -------
        list of Batch
            Each passed through :func:`articulation.batches.validate`.
        """
        return _cut_batches(self.channels, self.t_end_s, self.layout, vehicle_id, batch_s, seq0)
