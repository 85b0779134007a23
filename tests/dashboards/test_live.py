"""The live bridge: columns re-derived independently, a saved recording read back, and the
bridge never blocking or raising into the caller."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import threading
import time

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from articulation.dashboards import entities as ent
from articulation.dashboards import live
from articulation.dashboards import top_view as tv
from articulation.errors import ConfigError
from articulation.layout import default_layout
from articulation.signal.angle_faults import (
    GyroFault,
    GyroStatus,
    PrimaryFault,
    PrimaryStatus,
    Source,
)
from articulation.signal.health import HealthState
from articulation.signal.reports import FusedAngleReading, MonitorUpdate
from tests.dashboards.conftest import free_port, read_chunks

VID = "bus-1"


def concat(updates, name):
    """All samples of one monitor series over a run, SI units."""
    parts = [u.series[name] for u in updates if name in u.series]
    return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])


def scalar_rows(path, entity):
    """(t_ns, value) of every temporal Scalars row of an entity, sorted by time."""
    temporal, static = read_chunks(path, entity)
    assert not any("Scalars:scalars" in rb.schema.names for rb in static), (
        "static Scalars would hide the temporal rows (notes 1.3)"
    )
    t = np.concatenate([rb.column(ent.TIMELINE).cast(pa.int64()).to_numpy() for rb in temporal])
    v = np.concatenate(
        [np.asarray(rb.column("Scalars:scalars").to_pylist(), float).ravel() for rb in temporal]
    )
    order = np.argsort(t, kind="stable")
    return t[order], v[order]


@pytest.fixture(scope="module")
def saved(run30, tmp_path_factory):
    """The 30 s run logged through RerunLive into an .rrd directory."""
    updates, healths = run30
    out = tmp_path_factory.mktemp("rrd")
    bridge = live.RerunLive(live.RrdDirectory(out), maxsize=len(updates) + 1)
    accepted = [bridge.submit(u, h) for u, h in zip(updates, healths, strict=True)]
    bridge.close()
    return out / f"{VID}.rrd", bridge, accepted


# -- the pure part ------------------------------------------------------------------------------


def test_seconds_to_ns_is_exact_on_the_sample_grid():
    k = np.arange(0, 10**6, 997)
    np.testing.assert_array_equal(live.seconds_to_ns(k / 1000.0), k * 1_000_000)
    assert live.seconds_to_ns([0.01])[0] == 10_000_000  # not ...9999872 (notes 1.2)


def test_update_columns_match_an_independent_conversion(run30):
    updates, healths = run30
    u, h = updates[-1], healths[-1]
    cols = live.update_columns(u, h)
    t, g = u.series["angle/fused"]
    _, sig = u.series["angle/fused_sigma"]
    tn, v = cols[ent.angle_path(VID, "fused")]
    np.testing.assert_array_equal(tn, np.round(t * 1e9).astype(np.int64))
    np.testing.assert_allclose(v, np.degrees(g), rtol=1e-15)
    np.testing.assert_allclose(cols[ent.angle_path(VID, "fused_upper")][1], np.degrees(g + sig))
    np.testing.assert_allclose(cols[ent.angle_path(VID, "fused_lower")][1], np.degrees(g - sig))
    # band symmetric about the estimate, width 2 sigma
    up = cols[ent.angle_path(VID, "fused_upper")][1]
    lo = cols[ent.angle_path(VID, "fused_lower")][1]
    np.testing.assert_allclose((up + lo) / 2, np.degrees(g), rtol=1e-12)
    np.testing.assert_allclose(up - lo, 2 * np.degrees(sig), rtol=1e-9)
    _, dp = u.series["pressure/left/dp"]
    np.testing.assert_allclose(cols[ent.damper_path(VID, "left", "dp")][1], dp / 1e5)
    _, x = u.series["displacement/bearing"]
    np.testing.assert_allclose(cols[ent.displacement_path(VID, "bearing", "estimate")][1], x * 1e3)
    ind = next(i for i in u.indicators if i.name == "bearing.displacement_m")
    ti, vi = cols[ent.displacement_path(VID, "bearing", "indicator")]
    keep = np.asarray(ind.valid, bool) & np.isfinite(ind.values)
    assert keep.any()
    np.testing.assert_array_equal(ti, np.round(np.asarray(ind.t_s)[keep] * 1e9))
    np.testing.assert_allclose(vi, np.asarray(ind.values)[keep] * 1e3)
    # states at the health time, one row; no displacement limits in mm: the wear failure mode
    # watches the transmissibility, a ratio (docs/health-and-alarms.md section 6)
    t_h = [round(h.t_s * 1e9)]
    wear = h.components["bearing"].indicators[0]
    assert wear.name == "bearing.transmissibility" and wear.unit == "1"
    assert math.isfinite(wear.limits.warning)
    assert ent.displacement_path(VID, "bearing", "limits") not in cols
    ts, levels = cols[ent.health_states_path(VID)]
    order = live.state_components()
    assert ts.tolist() == t_h and levels.shape == (1, len(order))
    for comp, level in zip(order, levels[0], strict=True):
        if comp in h.components:
            assert level == tv.state_level(h.components[comp].state.label)
        else:
            assert math.isnan(level)


def test_limits_before_the_baseline_are_not_logged(run30):
    updates, healths = run30
    first = live.update_columns(updates[0], healths[0])
    assert math.isnan(healths[0].components["bearing"].indicators[0].limits.warning)
    assert ent.displacement_path(VID, "bearing", "limits") not in first
    assert ent.health_states_path(VID) in first


def test_update_columns_drop_non_finite_samples_and_unknown_series():
    t = np.array([0.0, 0.01, 0.02, 0.03])
    u = MonitorUpdate(
        VID,
        0,
        0.04,
        4,
        (),
        (),
        {
            "angle/primary": (t, np.array([0.1, np.nan, 0.2, np.inf])),
            "something/else": (t, np.ones(4)),
        },
        None,
    )
    cols = live.update_columns(u)
    assert list(cols) == [ent.angle_path(VID, "primary")]
    tn, v = cols[ent.angle_path(VID, "primary")]
    np.testing.assert_array_equal(tn, [0, 20_000_000])
    np.testing.assert_allclose(v, np.degrees([0.1, 0.2]))


def test_journal_rows_levels_follow_priority_and_aspect(run30):
    updates, _ = run30
    entries = [e for u in updates for e in u.journal]
    t_ns, texts, levels = live.journal_rows(entries)
    assert len(texts) == len(entries) == t_ns.size
    for e, text, level in zip(entries, texts, levels, strict=True):
        assert e.alarm_id in text and f"[{e.seq}]" in text
        if str(e.aspect) == "lifecycle" and e.to_state == "ACTIVE_UNACKED":
            assert level == {1: "WARN", 2: "WARN", 3: "ERROR", 4: "CRITICAL"}[int(e.priority)]
        elif str(e.aspect) in ("lifecycle", "condition"):
            assert level == "INFO"
        else:
            assert level == "DEBUG"
    assert {"DEBUG", "ERROR"} <= set(levels)  # suppression; the primary-sensor fault (HIGH)
    # dicts (the to_record form) give the same rows
    assert live.journal_rows([e.to_record() for e in entries])[1] == texts


@pytest.mark.parametrize(
    "aspect, to_state, priority, level",
    [
        ("lifecycle", "ACTIVE_UNACKED", 1, "WARN"),
        ("lifecycle", "ACTIVE_UNACKED", 2, "WARN"),
        ("lifecycle", "ACTIVE_UNACKED", 3, "ERROR"),
        ("lifecycle", "ACTIVE_UNACKED", 4, "CRITICAL"),
        ("lifecycle", "ACTIVE_ACKED", 4, "INFO"),
        ("lifecycle", "NORMAL", 4, "INFO"),
        ("condition", "INACTIVE", 3, "INFO"),
        ("shelving", "SHELVED", 4, "DEBUG"),
        ("suppression", "SUPPRESSED_BY_DESIGN", 1, "DEBUG"),
    ],
)
def test_journal_rows_give_each_transition_its_log_level_and_drop_nan_times(
    aspect, to_state, priority, level
):
    rec = {
        "t_s": 1.5,
        "alarm_id": "valve_left.stuck",
        "aspect": aspect,
        "from_state": "X",
        "to_state": to_state,
        "cause": "ack",
        "who": "anna",
        "why": "checked",
        "value": 2.5e-3,
        "priority": priority,
        "seq": 7,
    }
    t_ns, texts, levels = live.journal_rows([rec, {**rec, "t_s": math.nan}])
    assert t_ns.tolist() == [1_500_000_000] and levels == [level]
    assert texts == [
        f"[7] valve_left.stuck: {aspect} X -> {to_state} (ack) - checked by anna; value 0.0025"
    ]


def test_health_markdown_has_one_row_per_component(run30):
    _, healths = run30
    h = healths[-1]
    fused = FusedAngleReading(
        29.99,
        0.05,
        0.001,
        0.0,
        (Source.GYRO, Source.ALIGNMENT),
        PrimaryStatus.FAILED,
        PrimaryFault.JUMP,
        GyroStatus.OK,
        GyroFault.NONE,
        (),
    )
    md = live.health_markdown(h, fused)
    rows = [line for line in md.splitlines() if line.startswith("| ") and "component" not in line]
    assert len(rows) == len(h.components)
    for comp, c in h.components.items():
        assert any(r.startswith(f"| {comp} | {c.state.label} |") for r in rows)
    assert "+2.86" in md  # 0.05 rad
    assert "trusted gyro, alignment; primary sensor failed" in md
    assert "angle" not in live.health_markdown(h, None).splitlines()[0]


def test_top_view_frame_colours_follow_health(run30):
    _, healths = run30
    h = healths[-1]
    frame = live.top_view_frame(0.1, h, default_layout())
    m = frame["members"]
    for mid, colour, state in zip(m["ids"], m["colours"], m["states"], strict=True):
        assert state == h.components[mid].state.label
        assert tuple(colour) == tv.state_colour(state)
    # dampers take their valve's state ('unknown' while the monitor reports no valve)
    for side, colour in zip(ent.DAMPER_SIDES, frame["dampers"]["colours"], strict=True):
        valve = h.components.get(f"valve_{side}")
        state = "unknown" if valve is None else valve.state.label
        assert tuple(colour) == tv.state_colour(state)
    stopped = dataclasses.replace(h.components["valve_left"], state=HealthState.STOP)
    valves = dataclasses.replace(h, components={**h.components, "valve_left": stopped})
    coloured = live.top_view_frame(0.1, valves, default_layout())["dampers"]["colours"]
    assert tuple(coloured[0]) == tv.STATE_COLOURS["stop"]
    np.testing.assert_allclose(
        frame["front_unit"]["strips"][0], tv.to_screen(tv.front_unit_strips_m(0.1)[0])
    )
    assert "+5.7 deg" in frame["front_unit"]["label"]


# -- a saved recording, read back ---------------------------------------------------------------


def test_saved_recording_holds_every_update(saved, run30):
    path, bridge, accepted = saved
    updates, _ = run30
    assert all(accepted)
    c = bridge.counters()
    assert c == {
        "submitted": len(updates),
        "logged": len(updates),
        "dropped": 0,
        "errors": 0,
        "samples": c["samples"],
        "decimated": 0,
        "capped": 0,
        "sends": c["sends"],
        "queued": 0,
        "lag_ms": c["lag_ms"],
    }
    assert 1 <= c["sends"] <= len(updates)
    assert bridge.last_error is None
    rerun_cli = live.rerun_binary()
    assert (
        subprocess.run(
            [rerun_cli, "rrd", "verify", path], capture_output=True, timeout=60
        ).returncode
        == 0
    )


def test_saved_recording_has_the_expected_entities(saved):
    from rerun.chunk import RrdReader

    path, _, _ = saved
    reader = RrdReader(path)
    (store,) = reader.recordings()
    assert (store.application_id, store.recording_id) == (ent.application_id(VID), VID)
    assert reader.blueprints(), "the blueprint travels with the recording"
    entities = {ch.entity_path for ch in reader.store().stream()}
    expected = {ent.angle_path(VID, s) for s in ("primary", "fused", "fused_upper", "fused_lower")}
    expected |= {ent.angle_rate_path(VID), ent.alarms_path(VID), ent.health_summary_path(VID)}
    expected |= {
        ent.damper_path(VID, s, q) for s in ent.DAMPER_SIDES for q in ent.DAMPER_QUANTITIES
    }
    expected |= {
        ent.displacement_path(VID, m, q)
        for m in tv.member_points_m(default_layout())[0]
        for q in ent.DISPLACEMENT_QUANTITIES
    }
    expected |= {ent.top_view_path(VID, p) for p in ent.TOP_VIEW_PARTS}
    expected.add(ent.health_states_path(VID))
    assert expected <= entities, sorted(expected - entities)


def test_saved_values_and_times_equal_the_monitor_output(saved, run30):
    path, _, _ = saved
    updates, _ = run30
    for name, entity, scale in [
        ("angle/fused", ent.angle_path(VID, "fused"), 180 / math.pi),
        ("angle/primary", ent.angle_path(VID, "primary"), 180 / math.pi),
        ("pressure/right/dp", ent.damper_path(VID, "right", "dp"), 1e-5),
        ("displacement/mount_left", ent.displacement_path(VID, "mount_left", "estimate"), 1e3),
    ]:
        t_s, v = concat(updates, name)
        t_ns, got = scalar_rows(path, entity)
        np.testing.assert_array_equal(t_ns, np.round(t_s * 1e9).astype(np.int64))
        np.testing.assert_allclose(got, v * scale, rtol=1e-14, atol=0)


def test_saved_alarm_log_equals_the_journal(saved, run30):
    path, _, _ = saved
    updates, _ = run30
    entries = [e for u in updates for e in u.journal]
    temporal, _ = read_chunks(path, ent.alarms_path(VID))
    texts = [t[0] for rb in temporal for t in rb.column("TextLog:text").to_pylist()]
    times = np.concatenate([rb.column(ent.TIMELINE).cast(pa.int64()).to_numpy() for rb in temporal])
    assert len(texts) == len(entries)
    order = [int(t[1 : t.index("]")]) for t in texts]
    assert sorted(order) == [e.seq for e in entries]
    by_seq = {e.seq: e for e in entries}
    for seq, t in zip(order, times, strict=True):
        assert t == round(by_seq[seq].t_s * 1e9)


def test_saved_top_view_follows_the_angle_and_health(saved, run30):
    path, _, _ = saved
    updates, healths = run30
    temporal, static = read_chunks(path, ent.top_view_path(VID, "front_unit"))
    assert not static
    rows = [
        (t, s)
        for rb in temporal
        for t, s in zip(
            rb.column(ent.TIMELINE).cast(pa.int64()).to_numpy(),
            rb.column("LineStrips2D:strips").to_pylist(),
            strict=True,
        )
    ]
    t_last, strips_last = max(rows, key=lambda r: r[0])
    fused = updates[-1].fused
    assert t_last == round(fused.t_s * 1e9)
    outline = np.asarray(strips_last[0], float)
    np.testing.assert_allclose(
        outline, tv.to_screen(tv.front_unit_strips_m(fused.angle_rad)[0]), rtol=1e-6, atol=1e-6
    )  # strips are stored as float32
    # the rear unit is static: logged once, never as a temporal row
    temporal, static = read_chunks(path, ent.top_view_path(VID, "rear_unit"))
    assert len(static) == 1 and not temporal
    # member colours of the last row are the states of the last health
    temporal, _ = read_chunks(path, ent.top_view_path(VID, "members"))
    last = max(
        (
            (t, c)
            for rb in temporal
            for t, c in zip(
                rb.column(ent.TIMELINE).cast(pa.int64()).to_numpy(),
                rb.column("Points2D:colors").to_pylist(),
                strict=True,
            )
        ),
        key=lambda r: r[0],
    )[1]
    ids, _ = tv.member_points_m(default_layout())
    want = [tv.state_colour(healths[-1].components[m].state.label) for m in ids]
    got = [((c >> 24) & 255, (c >> 16) & 255, (c >> 8) & 255) for c in last]
    assert got == want


def test_series_styles_are_static_and_named(saved):
    path, _, _ = saved
    temporal, static = read_chunks(path, ent.angle_path(VID, "fused"))
    assert len(static) == 1
    assert static[0].column("SeriesLines:names").to_pylist() == [["fused"]]
    assert temporal


def test_a_memory_recording_reads_back_every_logged_sample(run30, tmp_path):
    """The notes' in-memory route: log into rr.memory_recording, drain, read back."""
    from rerun.chunk import RrdReader

    updates, healths = run30
    rec = rr.RecordingStream(ent.application_id(VID), recording_id=VID)
    mem = rec.memory_recording()
    live.log_static(rec, VID)
    n = sum(live.log_update(rec, u, h) for u, h in zip(updates[:5], healths[:5], strict=True))
    rec.flush()
    f = tmp_path / "mem.rrd"
    f.write_bytes(mem.drain_as_bytes())
    rec.disconnect()
    t_s, _ = concat(updates[:5], "angle/fused")
    t_ns, _ = scalar_rows(f, ent.angle_path(VID, "fused"))
    assert t_ns.size == t_s.size and n > t_s.size
    assert ent.damper_path(VID, "left", "setpoint") in {
        ch.entity_path for ch in RrdReader(f).store().stream()
    }


# -- never blocking, never raising --------------------------------------------------------------


def test_a_stuck_viewer_makes_submit_drop_not_wait(run30, tmp_path, monkeypatch):
    updates, healths = run30
    entered, release = threading.Event(), threading.Event()
    real = live.LiveParts.of_update.__func__

    def stuck(cls, *args, **kwargs):  # stands in for a viewer that stops reading
        entered.set()
        release.wait(30)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(live.LiveParts, "of_update", classmethod(stuck))
    bridge = live.RerunLive(live.RrdDirectory(tmp_path), maxsize=3)
    try:
        assert bridge.submit(updates[0], healths[0])
        assert entered.wait(30), "the worker never picked up the first update"
        results = [bridge.submit(u, h) for u, h in zip(updates[1:10], healths[1:10], strict=True)]
        # the worker holds one update, the queue three more; the other six are dropped
        assert results == [True] * 3 + [False] * 6
        c = bridge.counters()
        assert (c["submitted"], c["dropped"], c["queued"]) == (10, 6, 3)
    finally:
        release.set()
        bridge.close()
    c = bridge.counters()
    assert (c["logged"], c["dropped"], c["errors"], c["queued"]) == (4, 6, 0, 0)


@pytest.mark.slow
def test_an_absent_viewer_is_counted_not_raised(run30, tmp_path):
    """gRPC to a port where nobody listens, teed with a file: submit returns at once, the file
    still gets everything, the failed flush is counted and close() does not raise."""
    updates, healths = run30
    bridge = live.RerunLive(
        [
            live.GrpcViewer(f"rerun+http://127.0.0.1:{free_port()}/proxy"),
            live.RrdDirectory(tmp_path),
        ],
        maxsize=16,
        flush_timeout_s=0.5,
    )
    assert all(bridge.submit(u, h) for u, h in zip(updates[:5], healths[:5], strict=True))
    bridge.close(timeout_s=30.0)
    c = bridge.counters()
    assert c["logged"] == 5 and c["dropped"] == 0
    assert c["errors"] >= 1 and "RuntimeError" in (bridge.last_error or "")
    t_s, _ = concat(updates[:5], "angle/fused")
    assert scalar_rows(tmp_path / f"{VID}.rrd", ent.angle_path(VID, "fused"))[0].size == t_s.size


def test_bad_updates_are_counted_and_later_ones_still_logged(run30, tmp_path):
    updates, healths = run30
    bridge = live.RerunLive(live.RrdDirectory(tmp_path))
    assert bridge.submit(object(), None)  # not an update: fails in the worker, not here
    assert bridge.submit(updates[0], {"components": {"bearing": {"indicators": 5}}})
    assert bridge.submit(updates[1], healths[1])
    bridge.close()
    c = bridge.counters()
    assert (c["logged"], c["errors"]) == (1, 2)
    assert bridge.last_error
    assert not bridge.submit(updates[2], healths[2])  # closed: dropped, not raised
    assert bridge.counters()["dropped"] == 1


def test_stats_use_the_service_bridge_names():
    from articulation.service.bridge import bridge_stats

    bridge = live.RerunLive(live.GrpcViewer(f"rerun+http://127.0.0.1:{free_port()}/proxy"))
    bridge.close()
    assert set(bridge.stats()) == set(bridge_stats())


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"sink": "file.rrd"}, "unknown Rerun sink"),
        ({"sink": ()}, "at least one sink"),
        ({"sink": live.GrpcViewer(), "maxsize": 0}, "maxsize"),
        ({"sink": live.GrpcViewer(), "window_s": -1.0}, "window_s"),
        (
            {"sink": [live.ServeWebViewer(9001, 9002), live.ServeWebViewer(9003, 9004)]},
            "at most one",
        ),
    ],
)
def test_bad_configuration_is_refused(kwargs, match):
    with pytest.raises((ConfigError, ValueError), match=match):
        live.RerunLive(**kwargs)


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: live.GrpcViewer("http://127.0.0.1:9876"), "rerun\\+http"),
        (lambda: live.ServeWebViewer(0, 9090), "grpc_port"),
        (lambda: live.ServeWebViewer(9090, 9090), "must differ"),
    ],
)
def test_bad_sinks_are_refused(make, match):
    with pytest.raises(ConfigError, match=match):
        make()


def listening_addresses(port: int) -> set[str]:
    """IPv4/IPv6 addresses with a listening TCP socket on ``port`` (Linux /proc/net)."""
    found = set()
    for table, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        try:
            with open(table) as f:
                lines = f.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, hex_port = local.split(":")
            if state != "0A" or int(hex_port, 16) != port:
                continue
            if v6:
                found.add("::1" if addr == "0" * 24 + "01000000" else addr)
            else:
                found.add(".".join(str(b) for b in reversed(bytes.fromhex(addr))))
    return found


def test_served_viewer_binds_loopback_and_stops_with_close():
    spec = live.ServeWebViewer(free_port(), free_port())
    bridge = live.RerunLive(spec)
    try:
        assert bridge.wait_ready(20.0)
        assert bridge.viewer_url == spec.viewer_url
        assert "url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A" in bridge.viewer_url
        for port in (spec.grpc_port, spec.web_port):
            assert listening_addresses(port) == {"127.0.0.1"}
    finally:
        bridge.close()
    for port in (spec.grpc_port, spec.web_port):
        assert not listening_addresses(port), "close() must stop the viewer it started"


# -- fewer, larger chunks; thinning under back-pressure (issue 14, item 5) ----------------------


def _chunks_of(path, entity: str) -> int:
    temporal, _ = read_chunks(path, entity)
    return len(temporal)


def test_a_burst_of_updates_goes_out_as_one_chunk_per_entity(saved, run30):
    """The 30 updates of the fixture were submitted at once: the worker holds them and sends
    each entity once (the bridge used to send a chunk per entity and batch)."""
    path, bridge, _ = saved
    updates, _ = run30
    sends = bridge.counters()["sends"]
    assert sends < len(updates) / 3
    for entity in (
        ent.angle_path(VID, "fused"),
        ent.damper_path(VID, "left", "dp"),
        ent.health_summary_path(VID),
        ent.top_view_path(VID, "members"),
    ):
        assert 1 <= _chunks_of(path, entity) <= sends, entity


def test_held_updates_are_sent_without_waiting_for_more(run30, tmp_path):
    updates, healths = run30
    bridge = live.RerunLive(live.RrdDirectory(tmp_path), send_every_s=0.2)
    try:
        assert bridge.submit(updates[0], healths[0])
        deadline = time.monotonic() + 30.0
        while bridge.counters()["sends"] < 1:  # the idle worker sends what it holds
            assert time.monotonic() < deadline, "the held update was never sent"
            time.sleep(0.02)
        c = bridge.counters()
        assert c["samples"] > 0 and c["lag_ms"] >= 200 and set(bridge.lag_s()) == {VID}
    finally:
        bridge.close()


def test_decimation_keeps_each_bins_extremes_at_their_own_times():
    t = np.arange(1000, dtype=np.int64) * 1_000_000
    v = np.sin(np.arange(1000) / 37.0) + 0.01 * (np.arange(1000) % 7)
    v[613] = 5.0  # a spike must survive
    parts = live.LiveParts(VID)
    parts.scalars["a"] = ([t[:400], t[400:]], [v[:400], v[400:]])
    rows = np.ones((3, 2))
    parts.scalars["b"] = ([t[:3]], [rows])  # several values per row: kept as they are
    left_out = parts.decimate(10)
    (tk,), (vk,) = parts.scalars["a"]
    assert left_out == 1000 - tk.size and 100 <= tk.size <= 200
    assert np.all(np.diff(tk) > 0)
    np.testing.assert_array_equal(vk, v[tk // 1_000_000])  # kept samples are real samples
    for b in range(100):  # every bin keeps its min and its max
        sl = slice(10 * b, 10 * b + 10)
        inside = (tk >= t[sl][0]) & (tk <= t[sl][-1])
        assert vk[inside].max() == v[sl].max() and vk[inside].min() == v[sl].min()
    assert 5.0 in vk
    assert parts.scalars["b"][1][0] is rows
    assert parts.decimate(1) == 0


def test_a_viewer_behind_a_replay_gets_it_thinned_and_counted_the_file_gets_all(run30, tmp_path):
    """A viewer among the sinks and a replay far faster than its budget: what goes to the
    viewer is thinned to the min-max envelope and counted; the file beside it, a stream of its
    own, still gets every sample."""
    updates, healths = run30
    total = sum(
        live.LiveParts.of_update(u, h).n_samples() for u, h in zip(updates, healths, strict=True)
    )
    bridge = live.RerunLive(
        [
            live.GrpcViewer(f"rerun+http://127.0.0.1:{free_port()}/proxy"),
            live.RrdDirectory(tmp_path),
        ],
        maxsize=len(updates) + 1,
        max_samples_per_s=2_000.0,
        flush_timeout_s=0.5,
    )
    for u, h in zip(updates, healths, strict=True):
        bridge.submit(u, h)
    bridge.close(timeout_s=30.0)
    c = bridge.counters()
    assert c["logged"] == len(updates) and c["dropped"] == 0
    # the 1 kHz series were capped to the viewer's rate first, the rest thinned to the budget
    assert c["capped"] > 0 and c["decimated"] > 0 and c["samples"] == total
    assert total / 2 < c["capped"] + c["decimated"] < total
    t_ns, got = scalar_rows(tmp_path / f"{VID}.rrd", ent.angle_path(VID, "fused"))
    t_s, g = concat(updates, "angle/fused")
    np.testing.assert_array_equal(t_ns, np.round(t_s * 1e9).astype(np.int64))
    np.testing.assert_allclose(got, np.degrees(g), rtol=1e-14)


def test_a_file_alone_keeps_every_sample_however_fast(saved):
    _, bridge, _ = saved
    assert bridge.counters()["decimated"] == 0


def test_the_health_table_shows_the_live_views_lag(saved):
    path, _, _ = saved
    temporal, _ = read_chunks(path, ent.health_summary_path(VID))
    docs = [t for rb in temporal for t in rb.column("TextDocument:text").to_pylist()]
    last = docs[-1][0] if isinstance(docs[-1], list) else docs[-1]
    head, note = last.splitlines()[0], last.splitlines()[2]
    assert head.startswith(f"**{VID}** t = ")
    assert note.startswith("*live view: sent ") and "s after ingest" in note
    assert "0 samples thinned and 0 updates dropped" in note


# -- what the viewer is given to ingest (issue 14, item 5: the lag's tail) ----------------------


def test_the_rate_cap_thins_only_series_faster_than_it_and_keeps_their_peaks():
    t_fast = np.arange(2000, dtype=np.int64) * 1_000_000  # 1 kHz over 2 s
    v_fast = np.sin(np.arange(2000) / 13.0)
    v_fast[1234] = 9.0
    t_slow = np.arange(200, dtype=np.int64) * 10_000_000  # 100 Hz over 2 s
    v_slow = np.cos(np.arange(200) / 7.0)
    parts = live.LiveParts(VID)
    parts.scalars["fast"] = ([t_fast[:700], t_fast[700:]], [v_fast[:700], v_fast[700:]])
    parts.scalars["slow"] = ([t_slow], [v_slow])
    parts.scalars["rows"] = ([t_fast[:5]], [np.ones((5, 3))])
    left_out = parts.cap_rate(200.0)
    (tk,), (vk,) = parts.scalars["fast"]
    assert left_out == 2000 - tk.size
    assert 300 <= tk.size <= 2 * 200 * 2  # about 200 per second of the series' 2 s
    assert 9.0 in vk and vk.min() == v_fast.min()
    np.testing.assert_array_equal(vk, v_fast[tk // 1_000_000])  # kept samples are real ones
    assert parts.scalars["slow"][1][0] is v_slow  # 100 Hz is under the cap: untouched
    assert parts.scalars["rows"][1][0].shape == (5, 3)
    assert parts.cap_rate(math.inf) == 0


def test_slow_groups_take_turns_spread_over_the_interval(tmp_path):
    """Every group (a member's displacement series, the state levels) goes out once per
    interval, and the turns are spread: no send carries all the groups at once."""
    bridge = live.RerunLive(live.RrdDirectory(tmp_path), slow_every_s=5.0)
    try:
        groups = set(bridge._slow_order)
        sent_at: dict[str, list[float]] = {g: [] for g in groups}
        per_send = []
        for k in range(40):  # one send a second for 40 s
            due = bridge._due_slow_groups(VID, groups, float(k))
            per_send.append(len(due))
            for g in due:
                sent_at[g].append(float(k))
    finally:
        bridge.close()
    members, _ = tv.member_points_m(default_layout())
    assert groups == {"", *members}  # the monitored members and the state levels
    for g, times in sent_at.items():
        assert times[0] <= 5.0 and times[-1] >= 35.0, (g, times)
        assert np.all(np.diff(times) == 5.0), (g, times)  # once per interval, never skipped
    assert max(per_send) <= 2  # instead of all of them every fifth send


def test_the_top_views_member_rows_go_out_when_the_states_change(run30, tmp_path):
    """Member points, legend and leaders have fixed geometry: with a memo only the rows where
    the members' states changed are sent (the front unit follows the angle in every row)."""
    from rerun.chunk import RrdReader

    updates, healths = run30
    parts = live.LiveParts.of_update(updates[0], healths[0])
    for u, h in zip(updates[1:], healths[1:], strict=True):
        parts.merge(live.LiveParts.of_update(u, h))
    ids, _ = tv.member_points_m(default_layout())
    states = [tuple(h.components[m].state.label for m in ids) for h in healths]
    changes = [0] + [i for i in range(1, len(states)) if states[i] != states[i - 1]]
    assert 1 < len(changes) < len(states)  # the run's wear changes some states, not all rows

    rec = rr.RecordingStream(ent.application_id(VID), recording_id=VID)
    mem = rec.memory_recording()
    memo: dict = {}
    parts.send(rec, members_memo=memo, refresh_s=math.inf)
    again = live.LiveParts.of_update(updates[-1], healths[-1])
    again.send(rec, members_memo=memo, refresh_s=math.inf)  # nothing changed: no member rows
    rec.flush()
    f = tmp_path / "memo.rrd"
    f.write_bytes(mem.drain_as_bytes())
    rec.disconnect()

    def rows(part: str) -> int:
        return sum(
            ch.num_rows
            for ch in RrdReader(f).store().stream()
            if ch.entity_path == ent.top_view_path(VID, part)
        )

    assert rows("front_unit") == len(updates) + 1
    for part in ("members", "legend", "leaders"):
        assert rows(part) == len(changes), part


def test_slow_series_whose_turn_comes_after_the_last_update_still_go_out(run30, tmp_path):
    """A stream that pauses after one update: its held slow groups go out on their turns,
    not only at the next update or at close."""
    updates, healths = run30
    bridge = live.RerunLive(live.RrdDirectory(tmp_path), send_every_s=0.1, slow_every_s=1.0)
    try:
        assert bridge.submit(updates[0], healths[0])
        deadline = time.monotonic() + 60.0
        while bridge.counters()["sends"] < 1 or bridge._slow.get(VID):  # turns spread over 1 s
            assert time.monotonic() < deadline, "held slow series were never sent"
            time.sleep(0.02)
        c = bridge.counters()
        assert c["sends"] >= 2 and c["errors"] == 0  # the update's send, then the turns
    finally:
        bridge.close()
    members, _ = tv.member_points_m(default_layout())
    for m in members:
        t_ns, _ = scalar_rows(tmp_path / f"{VID}.rrd", ent.displacement_path(VID, m, "estimate"))
        assert t_ns.size == 1, m
