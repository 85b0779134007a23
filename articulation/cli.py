"""The ``articulation`` command: one subcommand per job, each with ``--help``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from articulation.errors import ArticulationError


def _cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from articulation.errors import ParameterError
    from articulation.simulator import manoeuvres as mv
    from articulation.simulator.evaluation import evaluate
    from articulation.simulator.faults import parse_fault
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.simulation import simulate
    from articulation.units import kmh_to_mps

    faults = [parse_fault(spec) for spec in args.fault]
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, was {args.seed}")
    # one seed: the route (if drawn) and the run's randomness get independent children
    route_seed, stream_seed = np.random.SeedSequence(args.seed).spawn(2)
    model = BusModel.for_load(args.load, paper_literal_tyres=args.paper_literal_tyres)
    if args.route is not None:
        return _simulate_route(args, model, faults, route_seed, stream_seed)
    if args.speed_kmh is None:
        raise ParameterError("--speed-kmh is required with --manoeuvre")
    man = mv.by_name(args.manoeuvre, model, kmh_to_mps(args.speed_kmh), args.duration_s)
    duration = args.duration_s if args.duration_s else man.duration_s
    res = simulate(model, man.steer, man.speed, duration, args.damping, faults=faults,
                   meta={"manoeuvre": man.name, "speed_kmh": args.speed_kmh, "load": args.load})
    ev = evaluate(res, man, model.options.gamma_stop_rad)
    report = {"manoeuvre": man.name, "speed_kmh": args.speed_kmh, "load": args.load,
              "damping": args.damping, "duration_s": duration} | ev.as_dict()
    return _finish(args, res, faults, stream_seed, report)


def _simulate_route(args, model, faults, route_seed, stream_seed) -> int:
    """``simulate --route city``: a random mixed city route, its summary and streams."""
    import numpy as np

    from articulation.errors import ParameterError
    from articulation.simulator.control import LEVEL_NAMES
    from articulation.simulator.routes import city_route
    from articulation.simulator.simulation import simulate
    from articulation.units import DEG_PER_RAD, PA_PER_BAR

    if not args.duration_s:
        raise ParameterError("--route city needs --duration-s")
    route = city_route(args.duration_s, np.random.default_rng(route_seed),
                       tuple(args.speed_band_kmh), model)
    res = simulate(model, route.steer, route.speed, route.duration_s, args.damping,
                   faults=faults, meta={"route": "city", "seed": args.seed, "load": args.load,
                                        "legs": [s.as_dict() for s in route.spans]})
    pressures = np.column_stack([res[n] for n in ("p_L1", "p_L2", "p_P1", "p_P2")])
    levels = res["damping_level"]
    x, y = res["X1"], res["Y1"]
    report = {
        "route": "city", "seed": args.seed, "load": args.load, "damping": args.damping,
        "duration_s": route.duration_s, "speed_band_kmh": list(args.speed_band_kmh),
        "legs": len(route.spans), "leg_shares": route.shares(),
        "distance_m": float(np.sum(np.hypot(np.diff(x), np.diff(y)))),
        "peak_articulation_angle_deg": float(np.max(np.abs(res["gamma"]))) * DEG_PER_RAD,
        "max_damper_pressure_bar": float(pressures.max()) / PA_PER_BAR,
        "damping_level_shares": {LEVEL_NAMES[i]: float(np.mean(levels == i)) for i in range(4)},
        "emergency_share": float(np.mean(res["emergency"] > 0)),
    }
    return _finish(args, res, faults, stream_seed, report)


def _finish(args, res, faults, stream_seed, report: dict) -> int:
    """Common tail of ``simulate``: save the run and its streams if asked, print the report."""
    from articulation.simulator.faults import format_fault

    if args.out:
        report["out"] = str(res.save(args.out))
    if faults:
        report["faults"] = [format_fault(f) for f in faults]
    if args.streams_out:
        report |= _write_streams(args, res, faults, stream_seed)
    _emit(args, report)
    return 0


def _write_streams(args, res, faults, stream_seed) -> dict:
    """Generate the streams and truth of ``res`` and save them as Parquet."""
    import numpy as np

    from articulation.simulator.streams import StreamOptions, generate_streams, save_parquet

    streams = generate_streams(res, np.random.default_rng(stream_seed), faults=faults,
                               options=StreamOptions(road_class=args.road_class,
                                                     vehicle_seed=args.seed),
                               threads=args.threads)
    path = save_parquet(streams, args.streams_out)
    return {"streams_out": str(path), "road_class": args.road_class, "seed": args.seed,
            "stream_samples": streams.n_samples, "channels": len(streams.channels)}


def _emit(args, report: dict) -> None:
    if args.json:
        from articulation.jsondata import json_ready

        print(json.dumps(json_ready(report), allow_nan=False, default=str))
    else:
        _print_table(report)


def _print_table(report: dict) -> None:
    width = max(len(k) for k in report)
    for k, v in report.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        elif isinstance(v, dict):
            v = ", ".join(f"{a}={b:.4g}" if isinstance(b, float) else f"{a}={b}"
                          for a, b in v.items())
        elif isinstance(v, (list, tuple)):
            v = " ".join(f"{x:.3g}" if isinstance(x, float) else str(x) for x in v)
        print(f"{k:<{width}}  {v}")


def _cmd_demo(args: argparse.Namespace) -> int:
    from articulation.service.demo import run_demo

    summary = run_demo(n_buses=args.buses, duration_s=args.duration_s, speed=args.speed,
                       batch_s=args.batch_s, data_dir=args.data_dir, port=args.port,
                       rerun=not args.no_rerun, web_port=args.web_port)
    errors = sum(len(v["errors"]) for v in summary["vehicles"].values())
    return 1 if errors else 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from articulation.campaigns.paper import reproduce

    summary = reproduce(args.out, workers=args.workers,
                        paper_literal_tyres=args.paper_literal_tyres)
    print((Path(args.out) / "table2.md").read_text())
    print(f"wrote {args.out}/table2.json, table2.md, fig7_mean_abs_slip.png/.svg "
          f"({len(summary['cases'])} cases)")
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from articulation.service.app import create_app
    from articulation.service.config import load_settings

    settings = load_settings(config_file=args.config, host=args.host, port=args.port,
                             data_dir=args.data_dir)
    # The store path is printed so an operator knows where tokens must be created.
    print(f"articulation serve: http://{settings.host}:{settings.port}  store "
          f"{settings.db_path}", file=sys.stderr, flush=True)
    bridge = None
    sinks = []
    if args.rerun_save or args.rerun_connect or args.rerun_serve:
        import os

        os.environ.setdefault("CI", "1")  # Rerun's analytics off (research notes 1.9)
        from articulation.dashboards.live import (
            GrpcViewer,
            RerunLive,
            RrdDirectory,
            ServeWebViewer,
        )

        if args.rerun_save:
            sinks.append(RrdDirectory(args.rerun_save))
        if args.rerun_connect:
            sinks.append(GrpcViewer(args.rerun_connect))
        if args.rerun_serve:
            grpc_port, web_port = (int(p) for p in args.rerun_serve.split(","))
            sinks.append(ServeWebViewer(grpc_port=grpc_port, web_port=web_port))
        bridge = RerunLive(sinks if len(sinks) > 1 else sinks[0],
                           maxsize=settings.bridge_queue_size)
        if bridge.viewer_url:
            bridge.wait_ready(15.0)
            print(f"articulation serve: Rerun viewer {bridge.viewer_url}", file=sys.stderr,
                  flush=True)
    uvicorn.run(create_app(settings, bridge=bridge), host=settings.host, port=settings.port,
                log_level=settings.log_level, lifespan="on",
                ws_max_size=settings.max_body_bytes + 1024)
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    """Replay batches (saved, or of a simulated run) through a monitor into the Rerun live view."""
    import os
    import time

    os.environ.setdefault("CI", "1")  # Rerun's analytics stay off (research notes 1.9)
    from articulation.dashboards import live as dl
    from articulation.dashboards.blueprints import save_blueprint
    from articulation.errors import ConfigError
    from articulation.signal import health as hl
    from articulation.signal.monitor import MonitorConfig, VehicleMonitor

    if args.blueprint:
        print(f"blueprint: {save_blueprint(args.blueprint, args.vehicle_id)}")
    sinks = []
    if args.save:
        sinks.append(dl.RrdDirectory(args.save))
    if args.connect:
        sinks.append(dl.GrpcViewer(args.connect))
    if args.serve:
        sinks.append(dl.ServeWebViewer(args.grpc_port, args.web_port))
    if not sinks:
        if args.blueprint:
            return 0
        raise ConfigError("nothing to show: give --save DIR, --connect URL or --serve")
    config = MonitorConfig()
    if args.teach_in_windows is not None:
        n = args.teach_in_windows
        if n < 2:
            raise ConfigError(f"--teach-in-windows must be >= 2, was {n}")
        config = MonitorConfig(baseline=hl.BaselinePolicy(n_samples=n, duration_s=math.inf,
                                                          min_samples=min(20, n)))
    batches = _view_batches(args)
    speed = args.speed if args.speed is not None else (1.0 if args.serve or args.connect else 0.0)
    if speed < 0:
        raise ConfigError(f"--speed must be >= 0, was {speed}")
    live = dl.RerunLive(sinks, maxsize=len(batches) + 1, window_s=args.window_s)
    try:
        if live.viewer_url:
            live.wait_ready(10.0)
            print(f"web viewer: {live.viewer_url}", flush=True)
        monitors: dict[str, VehicleMonitor] = {}
        t_wall0 = time.monotonic()
        t_bus0 = batches[0].t_start_s if batches else 0.0
        for b in batches:
            if speed > 0:  # pace the replay: bus time runs `speed` times faster than wall time
                time.sleep(max(0.0, (b.t_end_s - t_bus0) / speed - (time.monotonic() - t_wall0)))
            mon = monitors.setdefault(b.vehicle_id, VehicleMonitor(b.vehicle_id, config=config))
            update = mon.process(b)
            live.submit(update, mon.health())
        if args.serve and args.hold:
            print("serving; Ctrl-C to stop", flush=True)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:
                pass
    finally:
        live.close()
    c = live.counters()
    print(f"batches {len(batches)}  logged {c['logged']}  dropped {c['dropped']}  errors "
          f"{c['errors']}  samples {c['samples']}" + (f"  ({live.last_error})" if c["errors"]
                                                       else ""))
    if args.save:
        print(f"recordings: {args.save}/<vehicle id>.rrd")
    return 0 if c["errors"] == 0 else 1


def _view_batches(args: argparse.Namespace) -> list:
    """The batches of ``articulation view``: saved files, a Parquet stream set, or a simulation."""
    import json as _json

    import numpy as np

    from articulation.batches import batch_from_arrow, batch_from_dict
    from articulation.errors import ConfigError

    if args.batches:
        out = []
        for name in args.batches:
            path = Path(name)
            if not path.is_file():
                raise ConfigError(f"--batches: no such file {name!r}")
            if path.suffix == ".json":
                doc = _json.loads(path.read_text())
                out += [batch_from_dict(d) for d in (doc if isinstance(doc, list) else [doc])]
            else:  # Arrow IPC stream (batches.batch_to_arrow)
                out.append(batch_from_arrow(path.read_bytes()))
        return sorted(out, key=lambda b: (b.vehicle_id, b.seq))
    if args.parquet:
        from articulation.simulator.streams import load_parquet

        return load_parquet(args.parquet).cut_batches(args.vehicle_id, args.batch_s)
    from articulation.simulator.faults import parse_fault
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.routes import city_route
    from articulation.simulator.streams import simulate_streams

    model = BusModel.for_load(args.load)
    rng = np.random.default_rng(args.seed)
    route = city_route(args.simulate, rng, model=model)
    _, streams = simulate_streams(model, route.steer, route.speed, route.duration_s, rng,
                                  faults=[parse_fault(f) for f in args.fault],
                                  integrator="split")
    return streams.cut_batches(args.vehicle_id, args.batch_s)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="articulation",
        description="Diagnostics and condition monitoring for the articulation of "
                    "articulated buses.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("simulate", help="simulate one manoeuvre and print its evaluation",
                       description="Simulate one manoeuvre of the paper (RK4, 0.2 ms) and print "
                                   "the section-13 evaluation, or a random city route; "
                                   "optionally with faults, writing the sensor streams and the "
                                   "ground truth as Parquet.")
    what = s.add_mutually_exclusive_group(required=True)
    what.add_argument("--manoeuvre", choices=["turn-15m", "turn-30m", "lane-change", "straight"])
    what.add_argument("--route", choices=["city"],
                      help="a random mixed city route (needs --duration-s; drawn from --seed)")
    s.add_argument("--speed-kmh", type=float, help="initial speed, km/h (with --manoeuvre)")
    s.add_argument("--speed-band-kmh", type=float, nargs=2, default=(20.0, 60.0),
                   metavar=("LOW", "HIGH"), help="cruising speeds of --route, km/h")
    s.add_argument("--load", choices=["empty", "loaded"], default="empty")
    s.add_argument("--damping", choices=["alg", "D0", "D1", "D2", "Dmax"], default="alg")
    s.add_argument("--duration-s", type=float, default=None,
                   help="run length, s (default: the manoeuvre's own)")
    s.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="a fault, e.g. bearing_play=0.8mm@30s or "
                        "valve_stuck_open:valve_left@20s (repeatable; see docs/sensor-layer.md)")
    s.add_argument("--seed", type=int, default=0,
                   help="seed of the route, the sensor constants and the run's noise")
    s.add_argument("--road-class", choices=list("ABCDEFGH"), default="C",
                   help="ISO 8608 road class of the road excitation (streams)")
    s.add_argument("--streams-out", metavar="PATH",
                   help="write the sensor streams and the ground truth (Parquet directory)")
    s.add_argument("--threads", type=int, default=min(4, os.cpu_count() or 1),
                   help="threads for the accelerometer streams (default: the cores, at most "
                        "4); the streams are the same for any number")
    s.add_argument("--out", help="save the full result (.npz)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument("--paper-literal-tyres", action="store_true",
                   help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)")
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser("reproduce", help="run the paper's Table 2 matrix and Fig. 7",
                       description="Run every Table 2 case, empty and loaded, with every "
                                   "strategy; write table2.json/.md and the Fig. 7 bars.")
    r.add_argument("--out", default="out/reproduction", help="output directory")
    r.add_argument("--workers", type=int, default=2, help="worker processes")
    r.add_argument("--paper-literal-tyres", action="store_true",
                   help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)")
    r.set_defaults(func=_cmd_reproduce)

    d = sub.add_parser("demo", help="the service, simulated buses streaming to it, a Rerun view",
                       description="Start the service with an embedded store, drive simulated "
                                   "buses on city routes (a valve sticks open on bus-1, then its "
                                   "bearing play grows), stream their batches, serve the Rerun "
                                   "web viewer, print tokens and a health query. Ctrl-C stops.")
    d.add_argument("--buses", type=int, default=2, help="number of simulated buses")
    d.add_argument("--duration-s", type=float, default=600.0,
                   help="vehicle time to drive, s (default 600)")
    d.add_argument("--speed", type=float, default=1.0,
                   help="streaming speed, multiples of real time (default 1)")
    d.add_argument("--batch-s", type=float, default=1.0, help="batch length, s")
    d.add_argument("--data-dir", default=None, help="store directory (default: a temporary one)")
    d.add_argument("--port", type=int, default=0, help="service port on 127.0.0.1 (0: free)")
    d.add_argument("--web-port", type=int, default=0, help="Rerun web viewer port (0: free)")
    d.add_argument("--no-rerun", action="store_true", help="do not serve the Rerun view")
    d.set_defaults(func=_cmd_demo)

    v = sub.add_parser("serve", help="run the HTTP service (ingest, health queries, alarms)",
                       description="Run the service under uvicorn with its embedded SQLite "
                                   "store. Settings: defaults < --config TOML < ARTICULATION_* "
                                   "environment < these flags.")
    v.add_argument("--host", default=None, help="interface to bind (default 127.0.0.1)")
    v.add_argument("--port", type=int, default=None, help="TCP port (default 8000)")
    v.add_argument("--data-dir", default=None, help="store directory (default ./articulation-data)")
    v.add_argument("--config", default=None, help="TOML file with a [service] table")
    v.add_argument("--rerun-save", metavar="DIR", default=None,
                   help="live view: save one .rrd recording per vehicle into DIR")
    v.add_argument("--rerun-connect", metavar="URL", default=None,
                   help="live view: stream to a Rerun viewer's gRPC address "
                        "(e.g. rerun+http://127.0.0.1:9876/proxy)")
    v.add_argument("--rerun-serve", metavar="GRPC,WEB", default=None,
                   help="live view: serve a web viewer on 127.0.0.1 at these two ports")
    v.set_defaults(func=_cmd_serve)

    w = sub.add_parser("view", help="replay batches or a simulated run into the Rerun live view",
                       description="Run batches through a vehicle monitor and log every update "
                                   "to Rerun: save .rrd recordings, stream to a viewer, or serve "
                                   "a web viewer on 127.0.0.1. Batches come from saved files "
                                   "(JSON or Arrow IPC), a Parquet stream set, or a simulated "
                                   "city route.")
    src = w.add_mutually_exclusive_group(required=True)
    src.add_argument("--batches", nargs="+", metavar="FILE",
                     help="saved batches: .json (one batch or a list) or Arrow IPC files")
    src.add_argument("--parquet", metavar="DIR",
                     help="a stream set written by 'simulate --streams-out'")
    src.add_argument("--simulate", type=float, metavar="DURATION_S",
                     help="simulate a random city route of this many seconds")
    w.add_argument("--vehicle-id", default="bus-1",
                   help="vehicle id of --parquet/--simulate batches and of --blueprint")
    w.add_argument("--batch-s", type=float, default=1.0,
                   help="batch length for --parquet/--simulate, s")
    w.add_argument("--seed", type=int, default=0, help="seed of the simulated route and noise")
    w.add_argument("--load", choices=["empty", "loaded"], default="empty")
    w.add_argument("--fault", action="append", default=[], metavar="SPEC",
                   help="a fault of the simulated run, e.g. bearing_play=0.2mm@30s (repeatable)")
    w.add_argument("--teach-in-windows", type=int, default=None, metavar="N",
                   help="learn the health baselines from N indicator windows (default: the "
                        "monitor's 600, i.e. about 10 min of driving)")
    w.add_argument("--save", metavar="DIR", help="write <DIR>/<vehicle id>.rrd")
    w.add_argument("--connect", metavar="URL",
                   help="stream to a viewer, e.g. rerun+http://127.0.0.1:9876/proxy")
    w.add_argument("--serve", action="store_true",
                   help="serve a web viewer on 127.0.0.1 (see --grpc-port, --web-port)")
    w.add_argument("--grpc-port", type=int, default=9876, help="gRPC proxy port of --serve")
    w.add_argument("--web-port", type=int, default=9090, help="web viewer port of --serve")
    w.add_argument("--hold", action="store_true",
                   help="with --serve: keep serving after the replay until Ctrl-C")
    w.add_argument("--speed", type=float, default=None,
                   help="replay speed, bus seconds per wall second (0 = as fast as possible; "
                        "default 1 with --serve/--connect, else 0)")
    w.add_argument("--window-s", type=float, default=60.0,
                   help="rolling window of the angle and pressure plots, s")
    w.add_argument("--blueprint", metavar="FILE.rbl", help="also save the blueprint (.rbl)")
    w.set_defaults(func=_cmd_view)

    c = sub.add_parser("campaign", help="run or re-render a fault campaign",
                       description="Fault campaigns (issue 6): many simulated cases through the "
                                   "monitor, scored against the simulator's truth.")
    csub = c.add_subparsers(dest="campaign_command", required=True, metavar="ACTION")
    cr = csub.add_parser("run", help="run (or resume) a campaign",
                         description="Run every case of SPEC not yet stored in DIR (resumes an "
                                     "interrupted campaign), then write report.html, "
                                     "summary.json, cases.csv and manifest.json.")
    cr.add_argument("spec", metavar="SPEC",
                    help="campaign spec: a TOML file, or a shipped name (table2, detection, "
                         "smoke)")
    cr.add_argument("--out", required=True, metavar="DIR", help="campaign directory")
    cr.add_argument("--workers", type=int, default=2,
                    help="local worker processes (1: in this process); default 2")
    cr.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="run on an existing Dask distributed cluster, e.g. tcp://host:8786")
    cr.add_argument("--max-cases", type=int, default=None, metavar="N",
                    help="stop after N new cases (resume later)")
    cr.set_defaults(func=_cmd_campaign)
    cp = csub.add_parser("report", help="re-render the outputs of a campaign directory",
                         description="Score the stored case results of DIR again and rewrite "
                                     "report.html, summary.json, cases.csv, manifest.json.")
    cp.add_argument("dir", metavar="DIR", help="campaign directory")
    cp.set_defaults(func=_cmd_campaign)
    return p


def _cmd_campaign(args: argparse.Namespace) -> int:
    from articulation.campaigns import cli_support

    if args.campaign_command == "run":
        return cli_support.cmd_run(args)
    return cli_support.cmd_report(args)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ArticulationError as exc:
        print(f"articulation {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
