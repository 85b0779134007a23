"""The bounded-queue worker: submit never blocks and counts drops, handler errors are counted,
close drains and stops; stop_worker queues the sentinel behind what is queued and cannot hang."""

from __future__ import annotations

import queue
import threading
import time

import pytest

from articulation.workers import QueueWorker, stop_worker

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


def test_submit_never_blocks_and_counts_drops_exactly():
    gate, entered = threading.Event(), threading.Event()
    seen = []

    def handle(item):
        entered.set()
        gate.wait(10)
        seen.append(item)

    w = QueueWorker(handle, 3, name="test")
    assert w.submit(0) is True
    assert entered.wait(10)  # the worker now blocks in handle with item 0
    results = [w.submit(i) for i in range(1, 10)]
    c = w.counters()
    # While the handler is stuck: 3 more fit in the queue, the other 6 are dropped at once.
    assert results == [True] * 3 + [False] * 6
    assert (c["submitted"], c["queued"], c["dropped"], c["delivered"]) == (10, 3, 6, 0)
    gate.set()
    w.close(timeout_s=5)
    assert w.counters()["delivered"] == 4 == len(seen)
    assert seen == [0, 1, 2, 3]  # submission order kept
    assert w.submit(99) is False  # closed: dropped, not raised
    assert w.counters()["dropped"] == 7


def test_handler_errors_are_counted_never_raised():
    def handle(item):
        if item % 2:
            raise RuntimeError("viewer gone")

    w = QueueWorker(handle, 100, name="test")
    for i in range(6):
        assert w.submit(i) is True
    w.close(timeout_s=5)
    c = w.counters()
    assert (c["delivered"], c["failed"], c["dropped"], c["queued"]) == (3, 3, 0, 0)
    assert w.last_error == "RuntimeError: viewer gone"


def test_close_drains_then_runs_on_stop_on_the_worker_and_extra_counters_add_up():
    seen, stopped_on = [], []

    def on_stop():
        stopped_on.append((threading.current_thread().name, list(seen)))
        raise OSError("flush failed")

    w = QueueWorker(seen.append, 10, name="drain", on_stop=on_stop, counters=("samples",))
    for i in range(5):
        w.submit(i)
        w.count("samples", 2)
    w.close(timeout_s=5)
    w.close(timeout_s=5)  # a second close does nothing
    assert stopped_on == [("drain", [0, 1, 2, 3, 4])]
    c = w.counters()
    assert (c["delivered"], c["samples"], c["failed"]) == (5, 10, 1)
    assert w.last_error == "OSError: flush failed"


def test_close_returns_although_the_handler_is_stuck():
    release = threading.Event()
    w = QueueWorker(lambda item: release.wait(), 1, name="stuck")
    w.submit(1)  # taken by the worker, which then blocks
    w.submit(2)  # fills the queue: the stop sentinel cannot be queued
    t0 = time.monotonic()
    w.close(timeout_s=0.3)
    assert time.monotonic() - t0 < 2.0
    release.set()


@pytest.mark.parametrize("maxsize", [0, -1, True, 2.0])
def test_a_bad_queue_size_is_refused(maxsize):
    with pytest.raises(ValueError, match="maxsize"):
        QueueWorker(print, maxsize, name="bad")
