"""The demo: the service with its embedded store, simulated buses streaming to it, a Rerun view.

What it does, in order:

1. creates a data directory (a temporary one unless told) and tokens for every role;
2. starts the Rerun web viewer on 127.0.0.1 and the service (uvicorn, 127.0.0.1) with the
   live-view bridge;
3. simulates each bus on a random city route with the sensor layer and the faults (default for
   the first bus: the left valve sticking open partway, then bearing play growing) and streams
   the batches over HTTP as Arrow IPC in real time, or faster with ``--speed``; the monitors
   teach their baselines in over the first minute (a depot would take ten, the default);
4. prints the viewer URL, the tokens and a ready ``curl`` for the health query;
5. stops cleanly on Ctrl-C or after ``--duration-s`` (of vehicle time).
"""

from __future__ import annotations

import contextlib
import os
import socket
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from articulation.errors import ConfigError


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class DemoBus:
    """One simulated bus: id, faults (``parse_fault`` strings), seed."""

    vehicle_id: str
    faults: tuple[str, ...]
    seed: int


def _demo_monitor_class():
    """``VehicleMonitor`` with a one-minute baseline teach-in, so a short demo shows alarms."""
    from articulation.signal import health as hl
    from articulation.signal.monitor import MonitorConfig, VehicleMonitor

    config = MonitorConfig(
        baseline=hl.BaselinePolicy(n_samples=60, duration_s=600.0, min_samples=30)
    )

    class DemoMonitor(VehicleMonitor):
        def __init__(self, vehicle_id, layout=None, config_=None):
            super().__init__(vehicle_id, layout, config_ or config)

    return DemoMonitor


def default_buses(n: int, duration_s: float) -> list[DemoBus]:
    """Bus 1 gets the issue's story (valve sticks open at 40 % of the run, then bearing play
    grows from 55 %); the others run healthy."""
    t_valve = round(0.4 * duration_s, 1)
    t_play = round(0.55 * duration_s, 1)
    rate = 1.0e-3 / max(duration_s - t_play, 1.0)  # reaches 1 mm of play by the end
    story = (
        f"valve_stuck_open:valve_left=1@{t_valve}s",
        f"bearing_play:bearing=0.05mm@{t_play}s,rate={rate * 1e3:.6g}mm/s,max=1.2mm",
    )
    return [DemoBus(f"bus-{i + 1}", story if i == 0 else (), 100 + i) for i in range(n)]


def _simulate(bus: DemoBus, duration_s: float, batch_s: float):
    from articulation.simulator import routes, streams
    from articulation.simulator.faults import parse_fault
    from articulation.simulator.parameters import BusModel

    model = BusModel.for_load("empty")
    rng = np.random.default_rng(bus.seed)
    route = routes.city_route(duration_s, np.random.default_rng(bus.seed + 1), model=model)
    faults = [parse_fault(s) for s in bus.faults]
    _, st = streams.simulate_streams(
        model,
        route.steer,
        route.speed,
        duration_s,
        rng,
        faults=faults,
        integrator="split",
        options=streams.StreamOptions(vehicle_seed=bus.seed),
    )
    return st.cut_batches(bus.vehicle_id, batch_s)


class _Driver(threading.Thread):
    """Posts one bus's batches to the service, paced on the vehicle clock."""

    def __init__(self, base_url: str, token: str, batches, speed: float, stop: threading.Event):
        super().__init__(daemon=True, name=f"demo-{batches[0].vehicle_id}")
        self.base_url, self.token, self.batches = base_url, token, batches
        self.speed, self.stop = speed, stop
        self.sent = 0
        self.errors: list[str] = []

    def run(self) -> None:
        import httpx

        from articulation.batches import batch_to_arrow
        from articulation.service.schemas import ARROW_MEDIA_TYPE

        vid = self.batches[0].vehicle_id
        headers = {"Authorization": f"Bearer {self.token}", "Content-Type": ARROW_MEDIA_TYPE}
        t0_wall = time.monotonic()
        t0_vehicle = self.batches[0].t_start_s
        with httpx.Client(base_url=self.base_url, timeout=30.0) as client:
            for b in self.batches:
                due = t0_wall + (b.t_end_s - t0_vehicle) / self.speed
                while not self.stop.is_set() and time.monotonic() < due:
                    time.sleep(min(0.05, max(0.0, due - time.monotonic())))
                if self.stop.is_set():
                    return
                for attempt in range(3):  # the same seq may be re-sent safely (idempotent)
                    try:
                        r = client.post(
                            f"/v1/vehicles/{vid}/batches",
                            content=batch_to_arrow(b),
                            headers=headers,
                        )
                        if r.status_code < 300:
                            self.sent += 1
                            break
                        self.errors.append(f"seq {b.seq}: {r.status_code} {r.text[:200]}")
                        break
                    except httpx.HTTPError as exc:
                        if attempt == 2:
                            self.errors.append(f"seq {b.seq}: {exc}")
                        time.sleep(0.2)


def run_demo(
    n_buses: int = 2,
    duration_s: float = 600.0,
    speed: float = 1.0,
    batch_s: float = 1.0,
    data_dir: str | None = None,
    port: int = 0,
    rerun: bool = True,
    web_port: int = 0,
    grpc_port: int = 0,
    out: TextIO = sys.stdout,
) -> dict:
    """Run the demo (module docstring); returns a summary of what was sent and accepted."""
    import uvicorn

    from articulation.service.app import create_app
    from articulation.service.auth import create_token
    from articulation.service.config import Settings
    from articulation.service.server import uvicorn_config
    from articulation.service.store import Store

    if n_buses < 1 or not duration_s > 0 or not speed > 0:
        raise ConfigError(
            f"need buses >= 1, duration_s > 0 and speed > 0, were {n_buses}, {duration_s}, {speed}"
        )
    os.environ.setdefault("CI", "1")  # Rerun's analytics off (research notes 1.9)
    tmp = None
    if data_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="articulation-demo-")
        data_dir = tmp.name
    buses = default_buses(n_buses, duration_s)
    port = port or free_port()
    settings = Settings(
        host="127.0.0.1",
        port=port,
        data_dir=Path(data_dir),
        vehicles=tuple(b.vehicle_id for b in buses),
        sqlite_synchronous="NORMAL",
        log_level="warning",
    )
    store = Store(settings.db_path)
    tokens = {
        "ingest": create_token(store, "ingest", "demo-ingest", [b.vehicle_id for b in buses]),
        "read": create_token(store, "read", "demo-read"),
        "maintain": create_token(store, "maintain", "demo-maintain"),
    }
    store.close()

    print(
        f"simulating {n_buses} bus(es), {duration_s:g} s of city driving each ...",
        file=out,
        flush=True,
    )
    plans = [_simulate(b, duration_s, batch_s) for b in buses]

    bridge = None
    if rerun:
        from articulation.dashboards.live import RerunLive, ServeWebViewer

        bridge = RerunLive(
            ServeWebViewer(grpc_port=grpc_port or free_port(), web_port=web_port or free_port())
        )
        bridge.wait_ready(15.0)
    app = create_app(settings, bridge=bridge, monitor_class=_demo_monitor_class())
    server = uvicorn.Server(uvicorn_config(app, settings))
    server_thread = threading.Thread(target=server.run, daemon=True, name="demo-uvicorn")
    server_thread.start()
    deadline = time.monotonic() + 30.0
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    if not server.started:
        raise ConfigError("the service did not start within 30 s")
    base = f"http://127.0.0.1:{port}"
    print(_banner(base, tokens, buses, bridge, speed), file=out, flush=True)

    stop = threading.Event()
    drivers = [_Driver(base, tokens["ingest"], p, speed, stop) for p in plans]
    for d in drivers:
        d.start()
    try:
        while any(d.is_alive() for d in drivers):
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("\nstopping ...", file=out, flush=True)
        stop.set()
    for d in drivers:
        d.join(timeout=10.0)
    summary = _summary(base, tokens["read"], buses, drivers)
    server.should_exit = True
    server_thread.join(timeout=15.0)
    if tmp is not None:
        with contextlib.suppress(OSError):
            tmp.cleanup()
    print(_format_summary(summary), file=out, flush=True)
    return summary


def _banner(base: str, tokens: dict, buses, bridge, speed: float) -> str:
    lines = ["", "articulation demo", f"  service      {base}  (OpenAPI docs: {base}/docs)"]
    if bridge is not None and bridge.viewer_url:
        lines.append(f"  Rerun viewer {bridge.viewer_url}")
    lines += [
        f"  tokens       ingest   {tokens['ingest']}",
        f"               read     {tokens['read']}",
        f"               maintain {tokens['maintain']}",
        f"  buses        {', '.join(b.vehicle_id for b in buses)} "
        f"(streaming at {speed:g}x real time)",
    ]
    for b in buses:
        if b.faults:
            lines.append(f"  faults       {b.vehicle_id}: {'; '.join(b.faults)}")
    lines += [
        "  health query:",
        f"    curl -s -H 'Authorization: Bearer {tokens['read']}' "
        f"{base}/v1/vehicles/{buses[0].vehicle_id}/health",
        "  Ctrl-C stops.",
        "",
    ]
    return "\n".join(lines)


def _summary(base: str, read_token: str, buses, drivers) -> dict:
    import httpx

    out: dict[str, dict] = {"vehicles": {}}
    with httpx.Client(
        base_url=base, timeout=30.0, headers={"Authorization": f"Bearer {read_token}"}
    ) as c:
        for b, d in zip(buses, drivers, strict=True):
            entry = {"sent": d.sent, "errors": d.errors[:5]}
            with contextlib.suppress(httpx.HTTPError, ValueError):
                h = c.get(f"/v1/vehicles/{b.vehicle_id}/health").json()
                comps = h.get("components", {})
                entry["states"] = {k: v.get("state") for k, v in comps.items()}
                alarms = c.get(f"/v1/vehicles/{b.vehicle_id}/alarms").json()
                entry["active_alarms"] = sorted(
                    a.get("alarm_id")
                    for a in (alarms if isinstance(alarms, list) else alarms.get("alarms", []))
                )
            out["vehicles"][b.vehicle_id] = entry
    return out


def _format_summary(summary: dict) -> str:
    lines = ["demo summary:"]
    for vid, e in summary["vehicles"].items():
        lines.append(
            f"  {vid}: {e['sent']} batches accepted; states "
            f"{e.get('states', {})}; active alarms {e.get('active_alarms', [])}"
        )
        for err in e["errors"]:
            lines.append(f"    error: {err}")
    return "\n".join(lines)
