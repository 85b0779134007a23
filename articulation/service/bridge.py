"""The seam between ingest and the live Rerun view: hand monitor updates off the request path.

Ingest calls :meth:`RerunBridge.submit` once per committed batch, after the commit, with the
``MonitorUpdate`` and the ``HealthReport`` whose document was committed with it
(:mod:`articulation.signal.reports`). A bridge must never block, raise or slow ingest (issue 5,
"Rerun live view": a viewer that is slow or absent never fails or slows ingest). The Rerun
bridge proper is ``articulation.dashboards.live.RerunLive`` (a bounded queue and one worker
thread, :class:`articulation.workers.QueueWorker`: a full queue drops the newest update and
counts it, a sink exception is counted, never propagated); :class:`NullBridge` does nothing.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    from articulation.signal.reports import HealthReport

__all__ = ["bridge_stats", "NullBridge", "RerunBridge"]


def bridge_stats(
    submitted: int = 0, delivered: int = 0, dropped: int = 0, failed: int = 0, queued: int = 0
) -> dict[str, int]:
    """Counters every bridge reports: updates submitted, delivered to the sink, dropped on a
    full queue, failed in the sink, and waiting now."""
    return {
        "submitted": submitted,
        "delivered": delivered,
        "dropped": dropped,
        "failed": failed,
        "queued": queued,
    }


@runtime_checkable
class RerunBridge(Protocol):
    """What the service needs from a live-view bridge."""

    def submit(self, update: Any, health: HealthReport | None = None) -> bool:
        """Take one ``MonitorUpdate`` (and the ``HealthReport`` after it); return at once,
        never raise.
        True if the update was queued, False if it was dropped."""

    def stats(self) -> dict[str, int]:
        """Counters (see :func:`bridge_stats`)."""

    def close(self, timeout_s: float = 5.0) -> None:
        """Deliver what is queued within ``timeout_s`` (s), then stop."""


class NullBridge:
    """A bridge that discards every update (no live view configured)."""

    def __init__(self) -> None:
        self._n = 0

    def submit(self, update: Any, health: HealthReport | None = None) -> bool:
        self._n += 1
        return True

    def stats(self) -> dict[str, int]:
        return bridge_stats(submitted=self._n, delivered=self._n)

    def close(self, timeout_s: float = 5.0) -> None:
        return None
