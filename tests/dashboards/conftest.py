"""Fixtures of the dashboard tests: a short monitored run, file recordings, free loopback ports.

``CI`` is set before Rerun is used: it turns the viewer's analytics off (research notes 1.9).
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

os.environ.setdefault("CI", "1")

from articulation.signal import health as hl  # noqa: E402
from articulation.signal.monitor import MonitorConfig, VehicleMonitor  # noqa: E402
from tests.signal.synthetic_streams import synthetic_batches  # noqa: E402

#: A monitor that learns its baselines within a few seconds, so that limits, states and alarms
#: all appear in a 30 s run (the default teach-in is 10 min of driving).
QUICK = MonitorConfig(
    baseline=hl.BaselinePolicy(n_samples=5, duration_s=10.0, min_samples=3),
    smoothing_windows=5,
    smoothing_min=3,
    wear_on_delay_s=1.0,
    wear_off_delay_s=2.0,
)


def monitored_run(duration_s: float = 30.0, vehicle_id: str = "bus-1", seed: int = 0):
    """(updates, healths): every batch of a synthetic stream with wear growing after 10 s and
    a 3 deg primary-sensor offset after 20 s, through a quick monitor."""
    batches = synthetic_batches(
        duration_s,
        [float(x) for x in range(1, int(duration_s))],
        seed=seed,
        vehicle=vehicle_id,
        grow_after=10.0,
        primary_offset_after=20.0,
    )
    mon = VehicleMonitor(vehicle_id, config=QUICK)
    updates, healths = [], []
    for b in batches:
        updates.append(mon.process(b))
        healths.append(mon.health())
    return updates, healths


@pytest.fixture(scope="session")
def run30():
    """The 30 s monitored run (computed once per session)."""
    return monitored_run(30.0)


def free_port() -> int:
    """A TCP port that was free on 127.0.0.1 a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_chunks(path: Path, entity: str):
    """Temporal and static record batches of one entity in an .rrd file, in file order."""
    from rerun.chunk import RrdReader

    temporal, static = [], []
    for ch in RrdReader(path).store().stream():
        if ch.entity_path != entity:
            continue
        (static if ch.is_static else temporal).append(ch.to_record_batch())
    return temporal, static
