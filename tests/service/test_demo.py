"""`articulation demo`, shortened: buses stream to a live server, the stuck valve is found."""

import io

import pytest

from articulation.service.demo import default_buses, run_demo


@pytest.mark.slow  # a served fleet with simulated buses in real time
def test_demo_streams_every_batch_and_finds_the_stuck_valve(tmp_path):
    out = io.StringIO()
    summary = run_demo(
        n_buses=2, duration_s=90.0, speed=30.0, data_dir=str(tmp_path), rerun=False, out=out
    )
    text = out.getvalue()
    assert "curl -s -H 'Authorization: Bearer art_" in text
    assert "/v1/vehicles/bus-1/health" in text
    bus1, bus2 = summary["vehicles"]["bus-1"], summary["vehicles"]["bus-2"]
    assert bus1["sent"] == bus2["sent"] == 90 and not bus1["errors"] and not bus2["errors"]
    assert bus1["states"]["valve_left"] == "stop"
    assert "valve_left.stuck_open" in bus1["active_alarms"]
    assert not [a for a in bus2["active_alarms"] if a.startswith("valve_")]


def test_default_story_puts_the_faults_on_the_first_bus_only():
    buses = default_buses(3, 600.0)
    assert buses[0].faults[0].startswith("valve_stuck_open:valve_left=1@240")
    assert buses[0].faults[1].startswith("bearing_play:bearing=0.05mm@330")
    assert buses[1].faults == buses[2].faults == ()
