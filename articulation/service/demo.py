"""The demo: the service with its embedded store, simulated buses streaming to it, a Rerun view.

What it does, in order:

1. creates a data directory (a temporary one unless told) and tokens for every role;
2. simulates each bus on a random city route on a smooth road (:data:`DRIVE_ROAD_CLASS`) with
   the sensor layer and the faults (default for the first bus: the left valve sticking open,
   then bearing play growing to the action limit);
3. starts the Rerun web viewer on 127.0.0.1 and the service (uvicorn, 127.0.0.1) with the
   live-view bridge and the service's default monitor, and prints the depot web app's and the
   viewer's URLs, the tokens and a ready ``curl`` for the health query;
4. commissions each bus as a depot would: a healthy teach-in drive (:data:`TEACH_IN_BAND_KMH`,
   no stops; simulated at start and sent over HTTP as fast as the service takes it) until the
   health answer says ``commissioned`` (every baseline complete: three trips of
   :data:`TEACH_IN_TRIP_S`, one per half-hour teach-in period), then parks it :data:`PARKED_S`;
5. streams the buses' drives over HTTP as Arrow IPC in real time, or faster with ``--speed``,
   with a live status line (vehicle time, batches, overall state, alarms, the live view's
   lag); the live view is also saved as one ``.rrd`` per bus (``--save``);
6. stops cleanly on Ctrl-C or after ``--duration-s`` (of vehicle time), and prints a summary
   of what each bus raised.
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


#: The teach-in drive's speed band, km/h: a city route without stops, so that every window
#: lies in the wear indicators' operating window (3-25 m/s) and passes their excitation gate
#: (the bumpers' band displacement falls below 10x the noise floor under about 22 km/h); its
#: bends, turns and lane changes give the load reversals of the impact and play indicators.
TEACH_IN_BAND_KMH = (30.0, 60.0)
#: One teach-in trip, s: the band-displacement baselines need 10 windows to fill their
#: smoothing and 600 to teach in (MonitorConfig.baseline), one per second of such driving.
TEACH_IN_TRIP_S = 630.0
#: Trips driven at most while a baseline is still incomplete.
TEACH_IN_MAX_TRIPS = 6
#: Parked after each teach-in trip, s (whole seconds; the monitor restarts its estimators):
#: a trip and its parking span the monitor's teach-in period (MonitorConfig's 30 minutes),
#: so each trip is one of the three periods of driving a baseline must span.
PARKED_S = 1200.0
#: Batch length of the teach-in drive, s (the monitor's results do not depend on it).
TEACH_IN_BATCH_S = 10.0
#: Road class of the demo drive (ISO 8608): a smooth class B city road, where the bearing's
#: play is assessed (the play gate leaves out windows whose side-A band excitation exceeds
#: 30 um: a quarter to a third of class C city driving, docs/monitor.md).
DRIVE_ROAD_CLASS = "B"


def default_buses(n: int, duration_s: float) -> list[DemoBus]:
    """Bus 1 gets the issue's story (the left valve sticks open at 7.5 % of the run; bearing
    play grows from 10 % and reaches the action limit, 1 mm, at 20 %, then 1.2 mm); the
    others run healthy.

    The gated play indicator hears the bearing only in steady-damping load-reversal windows on
    a quiet road (docs/health-and-alarms.md section 6.7; 27 windows on bus 1's 600 s route of
    :data:`DRIVE_ROAD_CLASS`, in bursts at its bends and turns), and its median of 25 windows
    must hold 13 worn ones to turn, so the play must be in place early: on bus 1's 600 s route
    the valve is flagged at 152 s and the play's warning and action at 578.5 s.
    """
    t_valve = round(0.075 * duration_s, 1)
    t_play = round(0.10 * duration_s, 1)
    rate = 0.95e-3 / max(0.10 * duration_s, 1.0)  # 0.05 -> 1 mm from 10 % to 20 %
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
        options=streams.StreamOptions(vehicle_seed=bus.seed, road_class=DRIVE_ROAD_CLASS),
    )
    return st.cut_batches(bus.vehicle_id, batch_s)


def _teach_in_trip(bus: DemoBus, trip: int):
    """Batches of one healthy teach-in trip of a bus (its own sensors: the bus's vehicle seed),
    from t = 0 and seq 0."""
    from articulation.simulator import routes, streams
    from articulation.simulator.parameters import BusModel

    model = BusModel.for_load("empty")
    route_rng, stream_rng = (
        np.random.default_rng(s) for s in np.random.SeedSequence([bus.seed, trip]).spawn(2)
    )
    route = routes.city_route(
        TEACH_IN_TRIP_S, route_rng, TEACH_IN_BAND_KMH, model=model, stops=False
    )
    _, st = streams.simulate_streams(
        model,
        route.steer,
        route.speed,
        TEACH_IN_TRIP_S,
        stream_rng,
        integrator="split",
        options=streams.StreamOptions(vehicle_seed=bus.seed, truth_decimation=10),
    )
    return st.cut_batches(bus.vehicle_id, TEACH_IN_BATCH_S)


def _shifted(batches, offset_s: float, seq0: int) -> list:
    """The batches ``offset_s`` (whole s) later on the vehicle clock, numbered from ``seq0``."""
    from articulation.campaigns.outcome import shift_batch
    from articulation.layout import default_layout

    layout = default_layout()
    return [shift_batch(b, offset_s, seq0 + i, layout) for i, b in enumerate(batches)]


@dataclass(frozen=True)
class Commissioned:
    """How a bus was commissioned: its state after the teach-in drive, the driving it took,
    where its vehicle clock and numbering continue."""

    vehicle_id: str
    state: str
    trips: int
    driven_s: float
    cpu_s: float
    t_next_s: float
    next_seq: int


def _post(client, vehicle_id: str, body: bytes, token: str) -> None:
    from articulation.service.schemas import ARROW_MEDIA_TYPE

    r = client.post(
        f"/v1/vehicles/{vehicle_id}/batches",
        content=body,
        headers={"Authorization": f"Bearer {token}", "Content-Type": ARROW_MEDIA_TYPE},
    )
    if r.status_code >= 300:
        raise ConfigError(f"teach-in of {vehicle_id}: {r.status_code} {r.text[:200]}")


def _teach_in_progress(health: dict) -> str:
    """``k/n baselines complete`` of a health answer's commissioning."""
    ind = (health.get("commissioning") or {}).get("indicators") or {}
    return f"{sum(bool(p.get('complete')) for p in ind.values())}/{len(ind)} baselines complete"


def commission(
    base_url: str, tokens: dict, bus: DemoBus, out: TextIO | None = None
) -> Commissioned:
    """Drive a bus's teach-in trips through the service (over HTTP, as fast as it takes them)
    until its health answer says ``commissioned`` or :data:`TEACH_IN_MAX_TRIPS` are driven;
    each trip is followed by :data:`PARKED_S` parked. With ``out``, one progress line per
    trip."""
    import httpx

    from articulation.batches import batch_to_arrow

    cpu0 = time.process_time()  # the service runs in this process: its monitor is counted
    t0, seq, state, trips = 0.0, 0, "teach_in", 0
    with httpx.Client(base_url=base_url, timeout=60.0) as client:
        while trips < TEACH_IN_MAX_TRIPS and state != "commissioned":
            wall0 = time.monotonic()
            batches = _shifted(_teach_in_trip(bus, trips), t0, seq)
            for b in batches:
                _post(client, bus.vehicle_id, batch_to_arrow(b), tokens["ingest"])
            trips += 1
            seq += len(batches)
            t0 += TEACH_IN_TRIP_S + PARKED_S
            health = client.get(
                f"/v1/vehicles/{bus.vehicle_id}/health",
                headers={"Authorization": f"Bearer {tokens['read']}"},
            ).json()
            state = health["commissioning"]["state"]
            if out is not None:
                print(
                    f"  {bus.vehicle_id}: teach-in trip {trips} ({TEACH_IN_TRIP_S:g} s driven "
                    f"in {time.monotonic() - wall0:.0f} s): {_teach_in_progress(health)}",
                    file=out,
                    flush=True,
                )
    return Commissioned(
        bus.vehicle_id,
        state,
        trips,
        trips * TEACH_IN_TRIP_S,
        time.process_time() - cpu0,
        t0,
        seq,
    )


class _Driver(threading.Thread):
    """Posts one bus's batches to the service, paced on the vehicle clock."""

    def __init__(self, base_url: str, token: str, batches, speed: float, stop: threading.Event):
        super().__init__(daemon=True, name=f"demo-{batches[0].vehicle_id}")
        self.base_url, self.token, self.batches = base_url, token, batches
        self.speed, self.stop = speed, stop
        self.sent = 0
        self.t_vehicle_s: float | None = None  # end of the last batch accepted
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
                            self.t_vehicle_s = b.t_end_s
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
    save_dir: str | Path | None = None,
    status_every_s: float = 2.0,
) -> dict:
    """Run the demo (module docstring); returns a summary of what was sent and accepted.

    ``save_dir``: also save the live view as ``<save_dir>/<bus>.rrd`` (with ``rerun``).
    ``status_every_s``: wall seconds between status lines while the buses drive (rewritten
    in place on a terminal; off a terminal one line at most every 10 s)."""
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
    drives = [_simulate(b, duration_s, batch_s) for b in buses]

    bridge = None
    if rerun:
        from articulation.dashboards.live import RerunLive, RrdDirectory, ServeWebViewer

        sinks: list = [
            ServeWebViewer(grpc_port=grpc_port or free_port(), web_port=web_port or free_port())
        ]
        if save_dir is not None:
            sinks.append(RrdDirectory(save_dir))
        bridge = RerunLive(sinks)
        if not bridge.wait_ready(30.0):
            bridge.close()
            raise ConfigError("the Rerun web viewer did not start on 127.0.0.1 within 30 s")
    app = create_app(settings, bridge=bridge)  # the service's own monitor and baselines
    server = uvicorn.Server(uvicorn_config(app, settings))
    server_thread = threading.Thread(target=server.run, daemon=True, name="demo-uvicorn")
    server_thread.start()
    deadline = time.monotonic() + 30.0
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.05)
    if not server.started:
        raise ConfigError("the service did not start within 30 s")
    base = f"http://127.0.0.1:{port}"
    print(_banner(base, tokens, buses, bridge, speed, save_dir), file=out, flush=True)

    commissioned = []
    for b in buses:
        print(
            f"commissioning {b.vehicle_id}: healthy teach-in drive, sent as fast as the service "
            "takes it ...",
            file=out,
            flush=True,
        )
        c = commission(base, tokens, b, out)
        commissioned.append(c)
        print(
            f"  {c.vehicle_id}: {c.state} after {c.trips} trip(s), {c.driven_s:g} s of "
            f"driving ({c.cpu_s:.1f} s CPU); in service from t = {c.t_next_s:g} s",
            file=out,
            flush=True,
        )
    plans = [_shifted(d, c.t_next_s, c.next_seq) for d, c in zip(drives, commissioned, strict=True)]

    stop = threading.Event()
    drivers = [_Driver(base, tokens["ingest"], p, speed, stop) for p in plans]
    print(
        f"driving: {len(drivers)} bus(es), {duration_s:g} s at {speed:g}x real time"
        + (f"; live view {bridge.viewer_url}" if bridge is not None and bridge.viewer_url else ""),
        file=out,
        flush=True,
    )
    status = _Status(base, tokens["read"], drivers, commissioned, bridge, out)
    for d in drivers:
        d.start()
    try:
        next_status = time.monotonic()
        every_s = status_every_s if status.tty else max(status_every_s, 10.0)  # a log: fewer
        while any(d.is_alive() for d in drivers):
            if time.monotonic() >= next_status:
                status.show()
                next_status = time.monotonic() + every_s
            time.sleep(0.2)
        status.show()
    except KeyboardInterrupt:
        print("\nstopping ...", file=out, flush=True)
        stop.set()
    status.end()
    for d in drivers:
        d.join(timeout=10.0)
    summary = _summary(base, tokens["read"], buses, drivers, commissioned)
    if bridge is not None:
        summary["live_view"] = {**bridge.counters(), "saved": _saved(save_dir, buses)}
    server.should_exit = True
    server_thread.join(timeout=15.0)
    if tmp is not None:
        with contextlib.suppress(OSError):
            tmp.cleanup()
    print(_format_summary(summary), file=out, flush=True)
    return summary


def _saved(save_dir, buses) -> list[str]:
    if save_dir is None:
        return []
    from articulation.dashboards.live import _safe_file_stem

    paths = [Path(save_dir) / f"{_safe_file_stem(b.vehicle_id)}.rrd" for b in buses]
    return [str(p) for p in paths if p.is_file()]


class _Status:
    """The demo's live status line: per bus the vehicle time driven, batches accepted, the
    overall health state and active alarms; the live view's lag behind ingest."""

    def __init__(self, base: str, read_token: str, drivers, commissioned, bridge, out) -> None:
        self.base, self.token = base, read_token
        self.drivers, self.commissioned, self.bridge, self.out = (
            drivers,
            commissioned,
            bridge,
            out,
        )
        self.tty = bool(getattr(out, "isatty", lambda: False)())
        self.shown = False

    def line(self) -> str:
        import httpx

        parts = []
        with httpx.Client(
            base_url=self.base, timeout=5.0, headers={"Authorization": f"Bearer {self.token}"}
        ) as c:
            for d, comm in zip(self.drivers, self.commissioned, strict=True):
                vid = comm.vehicle_id
                t = d.t_vehicle_s - comm.t_next_s if d.t_vehicle_s is not None else 0.0
                state, n_alarms = "?", "?"
                with contextlib.suppress(httpx.HTTPError, ValueError, KeyError, TypeError):
                    h = c.get(f"/v1/vehicles/{vid}/health").json()
                    state = h.get("overall") or "?"
                    a = c.get(f"/v1/vehicles/{vid}/alarms").json()
                    n_alarms = str(len(a["alarms"] if isinstance(a, dict) else a))
                parts.append(f"{vid} t={t:5.0f} s {d.sent} batches {state} {n_alarms} alarm(s)")
        line = " | ".join(parts)
        if self.bridge is not None:
            k = self.bridge.counters()
            line += f" | live view lag {k['lag_ms'] / 1000:.1f} s"
            if k["decimated"] or k["dropped"]:
                line += f" (thinned {k['decimated']}, dropped {k['dropped']})"
        return line

    def show(self) -> None:
        text = self.line()
        if self.tty:
            print("\r\x1b[2K" + text, end="", file=self.out, flush=True)
        else:
            print(text, file=self.out, flush=True)
        self.shown = True

    def end(self) -> None:
        if self.tty and self.shown:
            print(file=self.out, flush=True)


def _banner(base: str, tokens: dict, buses, bridge, speed: float, save_dir=None) -> str:
    lines = [
        "",
        "articulation demo",
        f"  depot app    {base}/app  (sign in with the maintain or read token below)",
        f"  service      {base}  (OpenAPI docs: {base}/docs)",
    ]
    if bridge is not None and bridge.viewer_url:
        lines.append(f"  Rerun viewer {bridge.viewer_url}")
        if save_dir is not None:
            lines.append(f"  recordings   {save_dir}/<bus>.rrd (written as the buses drive)")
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


def _raised(client, vehicle_id: str) -> list[dict]:
    """Every alarm activation by its condition in the stored journal (``t_s``, ``alarm_id``),
    oldest first; a suppressed or out-of-service alarm's lifecycle does not move, and the
    demo shelves nothing."""
    out, since = [], 0
    while True:
        page = client.get(
            f"/v1/vehicles/{vehicle_id}/alarms/journal", params={"since_seq": since}
        ).json()
        out += [
            {"t_s": e["t_s"], "alarm_id": e["alarm_id"]}
            for e in page["entries"]
            if e["aspect"] == "lifecycle"
            and e["cause"] == "condition"
            and e["to_state"] == "ACTIVE_UNACKED"
        ]
        if not page["entries"]:
            return out
        since = page["next_seq"]


def _summary(base: str, read_token: str, buses, drivers, commissioned) -> dict:
    import httpx

    out: dict[str, dict] = {"vehicles": {}}
    with httpx.Client(
        base_url=base, timeout=30.0, headers={"Authorization": f"Bearer {read_token}"}
    ) as c:
        for b, d, comm in zip(buses, drivers, commissioned, strict=True):
            entry = {
                "sent": d.sent,
                "errors": d.errors[:5],
                "commissioned": {
                    "state": comm.state,
                    "driven_s": comm.driven_s,
                    "cpu_s": comm.cpu_s,
                    "in_service_from_s": comm.t_next_s,
                },
            }
            with contextlib.suppress(httpx.HTTPError, ValueError, KeyError):
                h = c.get(f"/v1/vehicles/{b.vehicle_id}/health").json()
                comps = h.get("components", {})
                entry["states"] = {k: v.get("state") for k, v in comps.items()}
                entry["overall"] = h.get("overall")
                entry["commissioning"] = h["commissioning"]["state"]
                alarms = c.get(f"/v1/vehicles/{b.vehicle_id}/alarms").json()
                entry["active_alarms"] = sorted(
                    a.get("alarm_id")
                    for a in (alarms if isinstance(alarms, list) else alarms.get("alarms", []))
                )
                entry["raised"] = [
                    {**r, "t_s": r["t_s"] - comm.t_next_s} for r in _raised(c, b.vehicle_id)
                ]
            out["vehicles"][b.vehicle_id] = entry
    return out


def _format_summary(summary: dict) -> str:
    """The end-of-run summary for a person: per bus what was accepted, its commissioning,
    overall state, the components that are not ok, the alarms active and raised; the live
    view's counters and recordings."""
    lines = ["", "demo summary"]
    for vid, e in summary["vehicles"].items():
        comm = e.get("commissioned", {})
        lines.append(
            f"  {vid}: {e['sent']} batches accepted; {e.get('commissioning', '?')} "
            f"(teach-in {comm.get('driven_s', 0):g} s of driving, {comm.get('cpu_s', 0):.1f} s "
            f"CPU); overall {e.get('overall') or '?'}"
        )
        states = e.get("states", {})
        not_ok = [f"{k} {v}" for k, v in states.items() if v not in ("ok", "unknown")]
        unknown = sum(v == "unknown" for v in states.values())
        lines.append(
            "    components not ok: "
            + (", ".join(not_ok) or "none")
            + (f" ({unknown} without a verdict yet)" if unknown else "")
        )
        active = e.get("active_alarms", [])
        lines.append("    active alarms: " + (", ".join(active) or "none"))
        raised = e.get("raised", [])
        lines.append("    raised (s of the drive): " + ("" if raised else "nothing"))
        for r in raised:
            lines.append(f"      {r['t_s']:7.1f}  {r['alarm_id']}")
        for err in e["errors"]:
            lines.append(f"    error: {err}")
    lv = summary.get("live_view")
    if lv:
        lines.append(
            f"  live view: {lv['logged']} updates logged in {lv['sends']} sends, "
            f"{lv['samples']} samples; thinned {lv['decimated']}, dropped {lv['dropped']}, "
            f"errors {lv['errors']}; last lag {lv['lag_ms'] / 1000:.1f} s"
        )
        for path in lv.get("saved", []):
            lines.append(f"    saved {path}  (open with: rerun {path})")
    return "\n".join(lines)
