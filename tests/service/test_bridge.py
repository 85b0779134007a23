"""The bridge seam: every bridge offers submit, stats and close under the same counter names.

The queue behind the Rerun bridge (drops counted exactly, order kept, sink errors counted) is
tested in tests/test_workers.py."""

from __future__ import annotations

from articulation.dashboards.live import RerunLive, RrdDirectory
from articulation.service.bridge import NullBridge, RerunBridge, bridge_stats


def test_null_bridge_satisfies_the_protocol_and_counts_submissions():
    n = NullBridge()
    assert isinstance(n, RerunBridge)
    assert n.submit("u") is True and n.stats() == bridge_stats(submitted=1, delivered=1)


def test_rerun_live_satisfies_the_protocol(tmp_path):
    live = RerunLive(RrdDirectory(tmp_path))
    try:
        assert isinstance(live, RerunBridge)
        assert live.stats() == bridge_stats()
    finally:
        live.close()
