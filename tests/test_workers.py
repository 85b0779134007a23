"""stop_worker: the sentinel queues behind what is queued, and a stuck worker cannot hang."""

from __future__ import annotations

import queue
import threading
import time

from articulation.workers import stop_worker

STOP = object()


def test_a_full_queue_is_drained_before_the_worker_stops():
    q: queue.Queue = queue.Queue(maxsize=2)
    seen = []
    gate = threading.Event()

    def work():
        gate.wait()
        while (item := q.get()) is not STOP:
            seen.append(item)
            time.sleep(0.01)

    t = threading.Thread(target=work)
    t.start()
    q.put(1)
    q.put(2)  # full: the sentinel must wait for room
    gate.set()
    stop_worker(q, t, STOP, timeout_s=5.0)
    assert not t.is_alive()
    assert seen == [1, 2]


def test_a_stuck_worker_does_not_hang_the_caller():
    q: queue.Queue = queue.Queue(maxsize=1)
    release = threading.Event()
    t = threading.Thread(target=release.wait, daemon=True)
    t.start()
    q.put("blocking")  # nobody takes it: the sentinel never fits
    stop_worker(q, t, STOP, timeout_s=0.3)  # returns although the worker never ends
    assert t.is_alive() and q.get_nowait() == "blocking"
    release.set()
    t.join()
