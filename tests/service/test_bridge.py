"""The bridge seam: submit never blocks or raises, drops are counted exactly, order is kept."""

from __future__ import annotations

import threading

from articulation.service.bridge import NullBridge, QueuedBridge, RerunBridge


def test_submit_never_blocks_and_counts_drops_exactly():
    gate, entered = threading.Event(), threading.Event()
    seen = []

    def sink(update, health):
        entered.set()
        gate.wait(10)
        seen.append((update, health))

    b = QueuedBridge(sink, maxsize=3)
    assert b.submit(0, {"i": 0}) is True
    assert entered.wait(10)  # the worker now blocks in the sink with item 0
    results = [b.submit(i, {"i": i}) for i in range(1, 10)]
    st = b.stats()
    # While the sink is stuck: 3 more fit in the queue, the other 6 are dropped at once.
    assert results == [True] * 3 + [False] * 6
    assert (st["submitted"], st["queued"], st["dropped"], st["delivered"]) == (10, 3, 6, 0)
    gate.set()
    b.close(timeout_s=5)
    st = b.stats()
    assert st["delivered"] == 4 == len(seen)
    assert [u for u, _ in seen] == [0, 1, 2, 3]  # submission order kept
    assert all(h == {"i": u} for u, h in seen)
    assert b.submit(99) is False  # closed: dropped, not raised


def test_sink_errors_are_counted_never_raised():
    def sink(update, health):
        if update % 2:
            raise RuntimeError("viewer gone")

    b = QueuedBridge(sink, maxsize=100)
    for i in range(6):
        assert b.submit(i) is True
    b.close(timeout_s=5)
    st = b.stats()
    assert (st["delivered"], st["failed"], st["dropped"]) == (3, 3, 0)
    assert b.last_error == "RuntimeError: viewer gone"


def test_bridges_satisfy_the_protocol():
    assert isinstance(NullBridge(), RerunBridge)
    q = QueuedBridge(lambda u, h: None)
    assert isinstance(q, RerunBridge)
    q.close()
    n = NullBridge()
    assert n.submit("u") is True and n.stats()["submitted"] == 1
