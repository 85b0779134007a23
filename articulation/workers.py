"""Background worker threads fed through a bounded queue (the Rerun live view and the
service's bridge to it): the one way to stop them."""

from __future__ import annotations

import queue
import threading
import time

__all__ = ["stop_worker"]


def stop_worker(q: queue.Queue, thread: threading.Thread, sentinel: object,
                timeout_s: float) -> None:
    """Queue ``sentinel`` behind the items already queued and join ``thread``.

    The queue may be full while the worker drains it, so the sentinel is offered again until
    it fits; the whole call waits at most about ``timeout_s`` s (a worker that does not finish
    by then is left to end on its own) and never raises.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            q.put(sentinel, timeout=0.05)
            break
        except queue.Full:
            continue
    thread.join(max(0.0, deadline - time.monotonic()))
