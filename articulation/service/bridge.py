"""The seam between ingest and the live Rerun view: hand monitor updates off the request path.

Ingest calls :meth:`RerunBridge.submit` once per committed batch, after the commit, with the
``MonitorUpdate`` and the health document committed with it. A bridge must never block, raise
or slow ingest (issue 5, "Rerun live view": a viewer that is slow or absent never fails or
slows ingest). :class:`QueuedBridge` meets that with a bounded queue and one worker thread that
feeds a *sink* (any callable ``sink(update, health)``): when the queue is full the newest
update is dropped and counted, and a sink exception is counted, never propagated.
:class:`NullBridge` does nothing. The Rerun bridge proper is
``articulation.dashboards.live.RerunLive``, which offers the same three methods.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

from articulation.workers import stop_worker

__all__ = ["bridge_stats", "NullBridge", "QueuedBridge", "RerunBridge"]


def bridge_stats(submitted: int = 0, delivered: int = 0, dropped: int = 0,
                failed: int = 0, queued: int = 0) -> dict[str, int]:
    """Counters every bridge reports: updates submitted, delivered to the sink, dropped on a
    full queue, failed in the sink, and waiting now."""
    return {"submitted": submitted, "delivered": delivered, "dropped": dropped,
            "failed": failed, "queued": queued}


@runtime_checkable
class RerunBridge(Protocol):
    """What the service needs from a live-view bridge."""

    def submit(self, update: Any, health: Mapping | None = None) -> bool:
        """Take one ``MonitorUpdate`` (and its health dict); return at once, never raise.
        True if the update was queued, False if it was dropped."""

    def stats(self) -> dict[str, int]:
        """Counters (see :func:`bridge_stats`)."""

    def close(self, timeout_s: float = 5.0) -> None:
        """Deliver what is queued within ``timeout_s`` (s), then stop."""


class NullBridge:
    """A bridge that discards every update (no live view configured)."""

    def __init__(self) -> None:
        self._n = 0

    def submit(self, update: Any, health: Mapping | None = None) -> bool:
        self._n += 1
        return True

    def stats(self) -> dict[str, int]:
        return bridge_stats(submitted=self._n, delivered=self._n)

    def close(self, timeout_s: float = 5.0) -> None:
        return None


_STOP = object()


class QueuedBridge:
    """A bounded queue and one daemon thread that calls ``sink(update)`` for each update.

    Parameters
    ----------
    sink : callable
        ``sink(update, health)``, called on the worker thread in submission order.
    maxsize : int
        Queue capacity, updates (>= 1). When full, :meth:`submit` drops the update.
    """

    def __init__(self, sink: Callable[[Any, Mapping | None], None], maxsize: int = 64) -> None:
        if maxsize < 1:
            raise ValueError(f"maxsize must be >= 1, was {maxsize}")
        self._sink = sink
        self._q: queue.Queue = queue.Queue(maxsize=maxsize)
        self._lock = threading.Lock()
        self._counts = {"submitted": 0, "delivered": 0, "dropped": 0, "failed": 0}
        self.last_error: str | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="rerun-bridge", daemon=True)
        self._thread.start()

    def _count(self, key: str) -> None:
        with self._lock:
            self._counts[key] += 1

    def submit(self, update: Any, health: Mapping | None = None) -> bool:
        """Queue an update without blocking; dropped (and counted) if full or closed."""
        self._count("submitted")
        if self._closed:
            self._count("dropped")
            return False
        try:
            self._q.put_nowait((update, health))
        except queue.Full:
            self._count("dropped")
            return False
        return True

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is _STOP:
                return
            try:
                self._sink(*item)
                self._count("delivered")
            except Exception as exc:  # noqa: BLE001 - a live view must never break ingest
                self.last_error = f"{type(exc).__name__}: {exc}"
                self._count("failed")

    def stats(self) -> dict[str, int]:
        with self._lock:
            return bridge_stats(**self._counts, queued=self._q.qsize())

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop accepting, let the worker drain the queue for up to ``timeout_s`` s, stop it."""
        if self._closed:
            return
        self._closed = True
        stop_worker(self._q, self._thread, _STOP, timeout_s)
