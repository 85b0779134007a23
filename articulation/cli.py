"""The ``articulation`` command: one subcommand per job, each with ``--help``.

A user's mistake (a bad value, an unusable path, a port in use, an unusable data directory)
ends in one line ``articulation: error: ...`` on stderr and exit status 2, never a traceback:
the argument types below refuse bad values while parsing, before any work starts, in the
user's units; :func:`run` turns the package's :class:`ArticulationError` and ``OSError`` into
that line. Imports of the heavy packages stay inside the commands (``--help`` must be fast).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from pathlib import Path

from articulation.errors import ArticulationError, ConfigError

PROG = "articulation"


def _error_line(message: str) -> str:
    return f"{PROG}: error: {message}"


class _Parser(argparse.ArgumentParser):
    """argparse with usage errors in one line (usage + message is several)."""

    def error(self, message: str):
        self.exit(2, _error_line(f"{message} (see '{self.prog} --help')") + "\n")


class _Version(argparse.Action):
    """``--version``, read from the installed distribution only when asked."""

    def __init__(
        self,
        option_strings,
        dest=argparse.SUPPRESS,
        default=argparse.SUPPRESS,
        help="print the version and exit",
    ):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        try:
            version = metadata.version("articulation")
        except metadata.PackageNotFoundError:  # run from a source tree that is not installed
            from articulation import __version__ as version
        print(f"{PROG} {version}")
        parser.exit()


# -- argument types: each refuses a bad value with a message in the user's units ------------


def _number(unit: str, *, minimum: float = 0.0, strict: bool = True):
    """Type of a finite number above ``minimum`` (or at least it, ``strict=False``) in ``unit``."""
    bound = f"> {minimum:g}" if strict else f">= {minimum:g}"

    def convert(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a number ({unit}), was {text!r}") from None
        if not math.isfinite(value) or value < minimum or (strict and value == minimum):
            raise argparse.ArgumentTypeError(f"must be {bound} {unit}, was {text}")
        return value

    convert.__name__ = f"number ({unit})"
    return convert


def _integer(minimum: int, maximum: int | None = None, what: str = "an integer"):
    def convert(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, was {text!r}") from None
        if value < minimum or (maximum is not None and value > maximum):
            span = f">= {minimum}" if maximum is None else f"in {minimum}..{maximum}"
            raise argparse.ArgumentTypeError(f"must be {what} {span}, was {value}")
        return value

    convert.__name__ = what
    return convert


_positive_int = _integer(1)
_seed = _integer(0)
_port = _integer(0, 65535, "a TCP port")  # 0: the system picks a free one
_fixed_port = _integer(1, 65535, "a TCP port")
_speed_kmh = _number("km/h")
_seconds = _number("s")


def _port_pair(text: str) -> tuple[int, int]:
    """``GRPC,WEB``: two distinct ports. A single port is refused rather than guessed: Rerun's
    own default gRPC port is 9876, so ``9876`` alone could mean either."""
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"takes two ports GRPC,WEB (e.g. 9876,9090), was {text!r}")
    grpc, web = (_fixed_port(p.strip()) for p in parts)
    if grpc == web:
        raise argparse.ArgumentTypeError(f"the gRPC and web ports must differ, both were {grpc}")
    return grpc, web


def _output(text: str, *, directory: bool) -> str:
    """Check, before any work, that ``text`` can be written: missing directories on the way are
    created when the output is written (as ``mkdir -p``), so the nearest existing ancestor must
    be a writable directory."""
    p = Path(text)
    try:
        if directory and p.exists() and not p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
        if not directory and p.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a directory; give a file name")
        if p.exists() and not os.access(p, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r} exists and is not writable")
        base = p if directory else p.parent
        while not base.exists():
            base = base.parent
        if not base.is_dir():
            raise argparse.ArgumentTypeError(
                f"cannot create {text!r}: {str(base)!r} is a file, not a directory"
            )
        if not os.access(base, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: directory {str(base)!r} is not writable"
            )
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot use {text!r}: {exc.strerror}") from None
    return text


def _out_file(text: str) -> str:
    return _output(text, directory=False)


def _out_dir(text: str) -> str:
    return _output(text, directory=True)


def _listen(host: str, port: int, what: str = "port"):
    """A listening TCP socket on ``host:port``, or a ConfigError saying in one line why not."""
    import errno
    import socket

    family = socket.AF_INET6 if ":" in host else socket.AF_INET  # uvicorn's own rule
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        # as uvicorn: a restart need not wait out the old connections' TIME_WAIT
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen()
    except OSError as exc:
        sock.close()
        if isinstance(exc, socket.gaierror):
            why = f"unknown host ({exc.strerror})"
        elif exc.errno == errno.EADDRINUSE:
            raise ConfigError(f"{what} {port} on {host} is in use") from None
        elif exc.errno == errno.EACCES:
            why = "permission denied (ports below 1024 need privileges)"
        elif exc.errno == errno.EADDRNOTAVAIL:
            why = f"{host} is not an address of this machine"
        else:
            why = exc.strerror or str(exc)
        raise ConfigError(f"cannot bind {what} {port} on {host}: {why}") from None
    return sock


def _check_free(host: str, port: int, what: str) -> None:
    """Refuse, before anything starts, a port another program holds (0: picked later)."""
    if port:
        _listen(host, port, what).close()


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
    low, high = args.speed_band_kmh
    if low > high:
        raise ParameterError(
            f"--speed-band-kmh: LOW must not exceed HIGH, were {low:g} and {high:g} km/h"
        )
    # one seed: the route (if drawn) and the run's randomness get independent children
    route_seed, stream_seed = np.random.SeedSequence(args.seed).spawn(2)
    model = BusModel.for_load(args.load, paper_literal_tyres=args.paper_literal_tyres)
    if args.route is not None:
        return _simulate_route(args, model, faults, route_seed, stream_seed)
    if args.speed_kmh is None:
        raise ParameterError("--speed-kmh is required with --manoeuvre")
    man = mv.by_name(args.manoeuvre, model, kmh_to_mps(args.speed_kmh), args.duration_s)
    duration = args.duration_s if args.duration_s else man.duration_s
    res = simulate(
        model,
        man.steer,
        man.speed,
        duration,
        args.damping,
        faults=faults,
        meta={"manoeuvre": man.name, "speed_kmh": args.speed_kmh, "load": args.load},
    )
    ev = evaluate(res, man, model.options.gamma_stop_rad)
    report = {
        "manoeuvre": man.name,
        "speed_kmh": args.speed_kmh,
        "load": args.load,
        "damping": args.damping,
        "duration_s": duration,
    } | ev.as_dict()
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
    route = city_route(
        args.duration_s, np.random.default_rng(route_seed), tuple(args.speed_band_kmh), model
    )
    res = simulate(
        model,
        route.steer,
        route.speed,
        route.duration_s,
        args.damping,
        faults=faults,
        meta={
            "route": "city",
            "seed": args.seed,
            "load": args.load,
            "legs": [s.as_dict() for s in route.spans],
        },
    )
    pressures = np.column_stack([res[n] for n in ("p_L1", "p_L2", "p_P1", "p_P2")])
    levels = res["damping_level"]
    x, y = res["X1"], res["Y1"]
    report = {
        "route": "city",
        "seed": args.seed,
        "load": args.load,
        "damping": args.damping,
        "duration_s": route.duration_s,
        "speed_band_kmh": list(args.speed_band_kmh),
        "legs": len(route.spans),
        "leg_shares": route.shares(),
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
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)  # checked writable at start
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

    streams = generate_streams(
        res,
        np.random.default_rng(stream_seed),
        faults=faults,
        options=StreamOptions(road_class=args.road_class, vehicle_seed=args.seed),
        threads=args.threads,
    )
    path = save_parquet(streams, args.streams_out)
    return {
        "streams_out": str(path),
        "road_class": args.road_class,
        "seed": args.seed,
        "stream_samples": streams.n_samples,
        "channels": len(streams.channels),
    }


def _emit(args, report: dict) -> None:
    if args.json:
        from articulation.jsondata import json_ready

        # null, the documented contract: an amplitude ratio inf (the end stop was reached) and
        # an unknown figure both read null; "oscillation" tells the two apart
        print(json.dumps(json_ready(report, nonfinite="null"), allow_nan=False, default=str))
    else:
        _print_table(report)


def _print_table(report: dict) -> None:
    width = max(len(k) for k in report)
    for k, v in report.items():
        if isinstance(v, float):
            v = f"{v:.4g}"
        elif isinstance(v, dict):
            v = ", ".join(
                f"{a}={b:.4g}" if isinstance(b, float) else f"{a}={b}" for a, b in v.items()
            )
        elif isinstance(v, (list, tuple)):
            v = " ".join(f"{x:.3g}" if isinstance(x, float) else str(x) for x in v)
        print(f"{k:<{width}}  {v}")


def _cmd_demo(args: argparse.Namespace) -> int:
    from articulation.service.demo import run_demo

    _check_free("127.0.0.1", args.port, "--port")
    _check_free("127.0.0.1", args.web_port, "--web-port")
    summary = run_demo(
        n_buses=args.buses,
        duration_s=args.duration_s,
        speed=args.speed,
        batch_s=args.batch_s,
        data_dir=args.data_dir,
        port=args.port,
        rerun=not args.no_rerun,
        web_port=args.web_port,
    )
    errors = sum(len(v["errors"]) for v in summary["vehicles"].values())
    return 1 if errors else 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from articulation.campaigns.paper import reproduce

    summary = reproduce(
        args.out,
        workers=args.workers,
        paper_literal_tyres=args.paper_literal_tyres,
        progress_stream=sys.stderr,
    )
    print((Path(args.out) / "table2.md").read_text())
    print(
        f"wrote {args.out}/table2.json, table2.md, fig7_mean_abs_slip.png/.svg "
        f"({len(summary['cases'])} cases)"
    )
    return 0


def _cmd_serve(args: argparse.Namespace) -> int:
    from articulation.service.admin import preflight
    from articulation.service.config import load_settings

    settings = load_settings(
        config_file=args.config, host=args.host, port=args.port, data_dir=args.data_dir
    )
    # Bound before anything starts or prints, and handed to uvicorn: a port in use is one
    # line, and no other process can take the port in between.
    sock = _listen(settings.host, settings.port)
    bridge = None
    try:
        preflight(settings)  # an unusable data directory: one line, before the viewer starts
        bridge = _serve_bridge(args, settings)
        from articulation.service.app import create_app

        port = sock.getsockname()[1]
        # The store path is printed so an operator knows where tokens must be created.
        banner = f"articulation serve: http://{settings.host}:{port}  store {settings.db_path}"
        serve_app(create_app(settings, bridge=bridge), settings, sock, banner=banner)
    finally:
        sock.close()
        if bridge is not None:
            bridge.close()  # idempotent; the app's shutdown closes it too, a failed start not
    return 0


def _serve_bridge(args: argparse.Namespace, settings):
    """The Rerun live-view bridge of ``serve`` (None without a ``--rerun-*`` flag)."""
    if not (args.rerun_save or args.rerun_connect or args.rerun_serve):
        return None
    os.environ.setdefault("CI", "1")  # Rerun's analytics off (research notes 1.9)
    from articulation.dashboards.live import (
        GrpcViewer,
        RerunLive,
        RrdDirectory,
        ServeWebViewer,
        SinkSpec,
    )

    sinks: list[SinkSpec] = []
    if args.rerun_save:
        sinks.append(RrdDirectory(args.rerun_save))
    if args.rerun_connect:
        sinks.append(GrpcViewer(args.rerun_connect))
    if args.rerun_serve:
        grpc_port, web_port = args.rerun_serve
        _check_free("127.0.0.1", grpc_port, "--rerun-serve gRPC port")
        _check_free("127.0.0.1", web_port, "--rerun-serve web port")
        sinks.append(ServeWebViewer(grpc_port=grpc_port, web_port=web_port))
    bridge = RerunLive(sinks if len(sinks) > 1 else sinks[0], maxsize=settings.bridge_queue_size)
    if bridge.viewer_url:
        if not bridge.wait_ready(15.0):
            bridge.close()
            raise ConfigError(
                f"the Rerun web viewer did not start on 127.0.0.1 ports "
                f"{args.rerun_serve[0]},{args.rerun_serve[1]} within 15 s"
            )
        print(f"articulation serve: Rerun viewer {bridge.viewer_url}", file=sys.stderr, flush=True)
    return bridge


class _StartupGuard:
    """ASGI wrapper of the served app: prints the banner once the app has started, and keeps a
    start-up failure of its lifespan (a data directory that became unusable, say) so that
    :func:`serve_app` raises it after uvicorn stopped, instead of uvicorn logging its
    traceback."""

    def __init__(self, app, banner: str) -> None:
        self.app = app
        self.banner = banner
        self.error: BaseException | None = None

    async def __call__(self, scope, receive, send):
        if scope["type"] != "lifespan":
            return await self.app(scope, receive, send)

        async def guarded_send(message):
            if message["type"] == "lifespan.startup.failed":
                message = {**message, "message": ""}  # the traceback text; raised by serve_app
            elif message["type"] == "lifespan.startup.complete":
                print(self.banner, file=sys.stderr, flush=True)
            await send(message)

        try:
            await self.app(scope, receive, guarded_send)
        except BaseException as exc:
            self.error = exc
            raise

    def filter(self, record) -> bool:
        """Logging filter: drop uvicorn's own start-up failure line when the error is kept."""
        return not (
            self.error is not None and record.getMessage().startswith("Application startup failed")
        )


def serve_app(app, settings, sock, *, banner: str) -> None:
    """Run ``app`` under uvicorn on the listening socket ``sock`` until Ctrl-C or SIGTERM.

    Server options (timeouts, connection limits) come from ``service.server.uvicorn_config``,
    shared with the demo and the tests. ``banner`` goes to stderr once the app has started; an
    exception of the app's start-up is raised here, after uvicorn stopped.
    """
    import logging

    import uvicorn

    from articulation.service.server import uvicorn_config

    guard = _StartupGuard(app, banner)
    config = uvicorn_config(guard, settings, port=sock.getsockname()[1])
    server = uvicorn.Server(config)
    log = logging.getLogger("uvicorn.error")
    log.addFilter(guard)
    try:
        server.run(sockets=[sock])
    except SystemExit:  # uvicorn exits on a failed start-up: report the cause instead
        if guard.error is None:
            raise
    finally:
        log.removeFilter(guard)
    if guard.error is not None:
        raise guard.error


def _cmd_view(args: argparse.Namespace) -> int:
    """Replay batches (saved, or of a simulated run) through a monitor into the Rerun live view."""
    import time

    os.environ.setdefault("CI", "1")  # Rerun's analytics stay off (research notes 1.9)
    from articulation.dashboards import live as dl
    from articulation.dashboards.blueprints import save_blueprint
    from articulation.signal import health as hl
    from articulation.signal.monitor import MonitorConfig, VehicleMonitor

    if args.teach_in_windows is not None and args.teach_in_windows < 2:
        raise ConfigError(f"--teach-in-windows must be >= 2, was {args.teach_in_windows}")
    sinks: list[dl.SinkSpec] = []
    if args.save:
        sinks.append(dl.RrdDirectory(args.save))
    if args.connect:
        sinks.append(dl.GrpcViewer(args.connect))
    if args.serve:
        if args.grpc_port == args.web_port:
            raise ConfigError(f"--grpc-port and --web-port must differ, both were {args.grpc_port}")
        _check_free("127.0.0.1", args.grpc_port, "--grpc-port")
        _check_free("127.0.0.1", args.web_port, "--web-port")
        sinks.append(dl.ServeWebViewer(args.grpc_port, args.web_port))
    if not sinks and not args.blueprint:
        raise ConfigError("nothing to show: give --save DIR, --connect URL or --serve")
    if args.blueprint:
        print(f"blueprint: {save_blueprint(args.blueprint, args.vehicle_id)}")
    if not sinks:
        return 0
    config = MonitorConfig()
    if args.teach_in_windows is not None:
        n = args.teach_in_windows
        config = MonitorConfig(
            baseline=hl.BaselinePolicy(n_samples=n, duration_s=math.inf, min_samples=min(20, n))
        )
    batches = _view_batches(args)
    speed = args.speed if args.speed is not None else (1.0 if args.serve or args.connect else 0.0)
    live = dl.RerunLive(sinks, maxsize=len(batches) + 1, window_s=args.window_s)
    try:
        if live.viewer_url:
            if not live.wait_ready(10.0):
                raise ConfigError(
                    f"the Rerun web viewer did not start on 127.0.0.1 ports "
                    f"{args.grpc_port},{args.web_port} within 10 s"
                )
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
    print(
        f"batches {len(batches)}  logged {c['logged']}  dropped {c['dropped']}  errors "
        f"{c['errors']}  samples {c['samples']}" + (f"  ({live.last_error})" if c["errors"] else "")
    )
    if args.save:
        print(f"recordings: {args.save}/<vehicle id>.rrd")
    return 0 if c["errors"] == 0 else 1


def _view_batches(args: argparse.Namespace) -> list:
    """The batches of ``articulation view``: saved files, a Parquet stream set, or a simulation."""
    import json as _json

    import numpy as np

    from articulation.batches import batch_from_arrow, batch_from_dict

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
    _, streams = simulate_streams(
        model,
        route.steer,
        route.speed,
        route.duration_s,
        rng,
        faults=[parse_fault(f) for f in args.fault],
        integrator="split",
    )
    return streams.cut_batches(args.vehicle_id, args.batch_s)


# What the choices mean, from the code's own definitions: manoeuvres.py (sizing, spec 10),
# campaigns/paper.py (TABLE2 speeds), parameters.py (LEVEL_SET_POINT_PA, EMPTY, LOADED) and
# control.py (the algorithm). Written out here because importing them (numba) would make
# every --help slow; tests/test_cli_user_errors.py checks the figures against the code.
MANOEUVRES = {
    "turn-15m": "90-degree left turn, front-axle path radius 15 m (Table 2: 10 and 25 km/h)",
    "turn-30m": "90-degree left turn, front-axle path radius 30 m (Table 2: 25 and 45 km/h)",
    "lane-change": "2.5 m lane change to the left in 4 s, one sine period of steer "
    "(Table 2: 60 and 80 km/h)",
    "straight": "straight running at constant speed, 20 s unless --duration-s",
}
DAMPING = {
    "alg": "the paper's damping algorithm (section 2.4): every 10 ms it picks D0..Dmax from "
    "the speed band and whether the bus is turning, and Dmax in an emergency",
    "D0": "fixed level, damper valve set point 5 bar: a practically free joint",
    "D1": "fixed level, valve set point 60 bar",
    "D2": "fixed level, valve set point 120 bar",
    "Dmax": "fixed level, valve set point 220 bar: the stiffest joint",
}
LOADS = {
    "empty": "the empty bus of Table 1, 16 860 kg",
    "loaded": "the loaded bus of Table 1, 28 860 kg",
}


def _glossary(title: str, table: dict[str, str]) -> str:
    import textwrap

    width = max(map(len, table)) + 2
    lines = [f"{title}:"]
    for key, text in table.items():
        lines += textwrap.wrap(
            text, 78, initial_indent=f"  {key:<{width}}", subsequent_indent=" " * (width + 2)
        )
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Diagnostics and condition monitoring for the articulation of "
        "articulated buses.",
        epilog="Each command has its own --help. User errors exit with status 2.",
    )
    p.add_argument("--version", action=_Version)
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser(
        "simulate",
        help="simulate one manoeuvre and print its evaluation",
        description="Simulate one manoeuvre of the paper (RK4, 0.2 ms) and print "
        "the section-13 evaluation, or a random city route; "
        "optionally with faults, writing the sensor streams and the "
        "ground truth as Parquet.",
        epilog="\n\n".join(
            [
                _glossary("manoeuvres (--manoeuvre)", MANOEUVRES),
                _glossary("damping strategies (--damping)", DAMPING),
                _glossary("loads (--load)", LOADS),
            ]
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = s.add_mutually_exclusive_group(required=True)
    what.add_argument(
        "--manoeuvre", choices=list(MANOEUVRES), help="one of the paper's manoeuvres (listed below)"
    )
    what.add_argument(
        "--route",
        choices=["city"],
        help="a random mixed city route (needs --duration-s; drawn from --seed)",
    )
    s.add_argument("--speed-kmh", type=_speed_kmh, help="initial speed, km/h (with --manoeuvre)")
    s.add_argument(
        "--speed-band-kmh",
        type=_speed_kmh,
        nargs=2,
        default=(20.0, 60.0),
        metavar=("LOW", "HIGH"),
        help="cruising speeds of --route, km/h",
    )
    s.add_argument(
        "--load", choices=list(LOADS), default="empty", help="load case (below; default empty)"
    )
    s.add_argument(
        "--damping",
        choices=list(DAMPING),
        default="alg",
        help="damping strategy (below; default alg)",
    )
    s.add_argument(
        "--duration-s",
        type=_seconds,
        default=None,
        help="run length, s (default: the manoeuvre's own)",
    )
    s.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="a fault, e.g. bearing_play=0.8mm@30s or "
        "valve_stuck_open:valve_left@20s (repeatable; see docs/sensor-layer.md)",
    )
    s.add_argument(
        "--seed",
        type=_seed,
        default=0,
        help="seed of the route, the sensor constants and the run's noise",
    )
    s.add_argument(
        "--road-class",
        choices=list("ABCDEFGH"),
        default="C",
        help="ISO 8608 road class of the road excitation (streams)",
    )
    s.add_argument(
        "--streams-out",
        metavar="DIR",
        type=_out_dir,
        help="write the sensor streams and the ground truth (Parquet directory)",
    )
    s.add_argument(
        "--threads",
        type=_positive_int,
        default=min(4, os.cpu_count() or 1),
        help="threads for the accelerometer streams (default: the cores, at most "
        "4); the streams are the same for any number",
    )
    s.add_argument(
        "--out",
        metavar="FILE.npz",
        type=_out_file,
        help="save the full result (.npz; missing directories are created)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument(
        "--paper-literal-tyres",
        action="store_true",
        help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)",
    )
    s.set_defaults(func=_cmd_simulate)

    r = sub.add_parser(
        "reproduce",
        help="run the paper's Table 2 matrix and Fig. 7",
        description="Run every Table 2 case, empty and loaded, with every "
        "strategy (alg, D0, D1, D2, Dmax; see 'simulate --help'); "
        "write table2.json/.md and the Fig. 7 bars.",
    )
    r.add_argument(
        "--out",
        default="out/reproduction",
        type=_out_dir,
        help="output directory (created; default out/reproduction)",
    )
    r.add_argument("--workers", type=_positive_int, default=2, help="worker processes (default 2)")
    r.add_argument(
        "--paper-literal-tyres",
        action="store_true",
        help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)",
    )
    r.set_defaults(func=_cmd_reproduce)

    d = sub.add_parser(
        "demo",
        help="the service, simulated buses streaming to it, a Rerun view",
        description="Start the service with an embedded store, drive simulated "
        "buses on city routes (a valve sticks open on bus-1, then its "
        "bearing play grows), stream their batches, serve the Rerun "
        "web viewer, print tokens and a health query. Ctrl-C stops.",
    )
    d.add_argument("--buses", type=_positive_int, default=2, help="number of simulated buses")
    d.add_argument(
        "--duration-s", type=_seconds, default=600.0, help="vehicle time to drive, s (default 600)"
    )
    d.add_argument(
        "--speed",
        type=_number("times real time"),
        default=1.0,
        help="streaming speed, multiples of real time (default 1)",
    )
    d.add_argument("--batch-s", type=_seconds, default=1.0, help="batch length, s")
    d.add_argument("--data-dir", default=None, help="store directory (default: a temporary one)")
    d.add_argument("--port", type=_port, default=0, help="service port on 127.0.0.1 (0: free)")
    d.add_argument("--web-port", type=_port, default=0, help="Rerun web viewer port (0: free)")
    d.add_argument("--no-rerun", action="store_true", help="do not serve the Rerun view")
    d.set_defaults(func=_cmd_demo)

    v = sub.add_parser(
        "serve",
        help="run the HTTP service (ingest, health queries, alarms)",
        description="Run the service under uvicorn with its embedded SQLite "
        "store. Settings: defaults < --config TOML < ARTICULATION_* "
        "environment < these flags. Tokens and vehicles: "
        "'articulation token', 'articulation vehicle'.",
    )
    v.add_argument("--host", default=None, help="interface to bind (default 127.0.0.1)")
    v.add_argument("--port", type=_port, default=None, help="TCP port (default 8000)")
    v.add_argument(
        "--data-dir",
        default=None,
        help="store directory (default ./articulation-data; created 0700)",
    )
    v.add_argument("--config", default=None, help="TOML file with a [service] table")
    v.add_argument(
        "--rerun-save",
        metavar="DIR",
        default=None,
        type=_out_dir,
        help="live view: save one .rrd recording per vehicle into DIR",
    )
    v.add_argument(
        "--rerun-connect",
        metavar="URL",
        default=None,
        help="live view: stream to a Rerun viewer's gRPC address "
        "(e.g. rerun+http://127.0.0.1:9876/proxy)",
    )
    v.add_argument(
        "--rerun-serve",
        metavar="GRPC,WEB",
        default=None,
        type=_port_pair,
        help="live view: serve a web viewer on 127.0.0.1, its gRPC proxy on port "
        "GRPC and the web page on port WEB (e.g. 9876,9090)",
    )
    v.set_defaults(func=_cmd_serve)

    from articulation.service.admin import add_commands

    add_commands(sub)

    w = sub.add_parser(
        "view",
        help="replay batches or a simulated run into the Rerun live view",
        description="Run batches through a vehicle monitor and log every update "
        "to Rerun: save .rrd recordings, stream to a viewer, or serve "
        "a web viewer on 127.0.0.1. Batches come from saved files "
        "(JSON or Arrow IPC), a Parquet stream set, or a simulated "
        "city route.",
    )
    src = w.add_mutually_exclusive_group(required=True)
    src.add_argument(
        "--batches",
        nargs="+",
        metavar="FILE",
        help="saved batches: .json (one batch or a list) or Arrow IPC files",
    )
    src.add_argument(
        "--parquet", metavar="DIR", help="a stream set written by 'simulate --streams-out'"
    )
    src.add_argument(
        "--simulate",
        type=_seconds,
        metavar="DURATION_S",
        help="simulate a random city route of this many seconds",
    )
    w.add_argument(
        "--vehicle-id",
        default="bus-1",
        help="vehicle id of --parquet/--simulate batches and of --blueprint",
    )
    w.add_argument(
        "--batch-s", type=_seconds, default=1.0, help="batch length for --parquet/--simulate, s"
    )
    w.add_argument("--seed", type=_seed, default=0, help="seed of the simulated route and noise")
    w.add_argument(
        "--load",
        choices=list(LOADS),
        default="empty",
        help="load case: " + "; ".join(f"{k}: {t}" for k, t in LOADS.items()),
    )
    w.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="SPEC",
        help="a fault of the simulated run, e.g. bearing_play=0.2mm@30s (repeatable)",
    )
    w.add_argument(
        "--teach-in-windows",
        type=int,
        default=None,
        metavar="N",
        help="learn the health baselines from N >= 2 indicator windows (default: "
        "the monitor's 600, i.e. about 10 min of driving)",
    )
    w.add_argument("--save", metavar="DIR", type=_out_dir, help="write <DIR>/<vehicle id>.rrd")
    w.add_argument(
        "--connect",
        metavar="URL",
        help="stream to a viewer, e.g. rerun+http://127.0.0.1:9876/proxy",
    )
    w.add_argument(
        "--serve",
        action="store_true",
        help="serve a web viewer on 127.0.0.1 (see --grpc-port, --web-port)",
    )
    w.add_argument("--grpc-port", type=_fixed_port, default=9876, help="gRPC proxy port of --serve")
    w.add_argument("--web-port", type=_fixed_port, default=9090, help="web viewer port of --serve")
    w.add_argument(
        "--hold",
        action="store_true",
        help="with --serve: keep serving after the replay until Ctrl-C",
    )
    w.add_argument(
        "--speed",
        type=_number("bus s per wall s", strict=False),
        default=None,
        help="replay speed, bus seconds per wall second (0 = as fast as possible; "
        "default 1 with --serve/--connect, else 0)",
    )
    w.add_argument(
        "--window-s",
        type=_seconds,
        default=60.0,
        help="rolling window of the angle and pressure plots, s",
    )
    w.add_argument(
        "--blueprint", metavar="FILE.rbl", type=_out_file, help="also save the blueprint (.rbl)"
    )
    w.set_defaults(func=_cmd_view)

    c = sub.add_parser(
        "campaign",
        help="run or re-render a fault campaign",
        description="Fault campaigns: many simulated cases through the monitor, "
        "scored against the simulator's truth.",
    )
    csub = c.add_subparsers(dest="campaign_command", required=True, metavar="ACTION")
    cr = csub.add_parser(
        "run",
        help="run (or resume) a campaign",
        description="Run every case of SPEC not yet stored in DIR (resumes an "
        "interrupted campaign), then write report.html, "
        "summary.json, cases.csv and manifest.json.",
    )
    cr.add_argument(
        "spec",
        metavar="SPEC",
        help="campaign spec: a shipped name (table2, detection, smoke), or a TOML "
        "file (a path ending in .toml or holding a '/', or an existing file); "
        "a directory is never a spec",
    )
    cr.add_argument("--out", required=True, metavar="DIR", type=_out_dir, help="campaign directory")
    cr.add_argument(
        "--workers",
        type=_positive_int,
        default=2,
        help="local worker processes (1: in this process); default 2",
    )
    cr.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run on an existing Dask distributed cluster, e.g. tcp://host:8786",
    )
    cr.add_argument(
        "--max-cases",
        type=_positive_int,
        default=None,
        metavar="N",
        help="stop after N new cases (resume later)",
    )
    cr.set_defaults(func=_cmd_campaign)
    cp = csub.add_parser(
        "report",
        help="re-render the outputs of a campaign directory",
        description="Score the stored case results of DIR again and rewrite "
        "report.html, summary.json, cases.csv, manifest.json.",
    )
    cp.add_argument("dir", metavar="DIR", help="campaign directory")
    cp.set_defaults(func=_cmd_campaign)
    return p


def _cmd_campaign(args: argparse.Namespace) -> int:
    from articulation.campaigns import cli_support

    if args.campaign_command == "run":
        return cli_support.cmd_run(args)
    return cli_support.cmd_report(args)


def _os_error(exc: OSError) -> str:
    names = " -> ".join(repr(str(f)) for f in (exc.filename, exc.filename2) if f is not None)
    reason = exc.strerror or str(exc)
    return f"{names}: {reason}" if names else reason


def run(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and run the chosen command; a user error is one line on
    stderr and status 2 (a bug still shows its traceback)."""
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ArticulationError as exc:
        message = str(exc)
    except OSError as exc:  # a path of the user's that cannot be read or written
        message = _os_error(exc)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    print(_error_line(" ".join(message.split())), file=sys.stderr)  # one line, always
    return 2


def main(argv: list[str] | None = None) -> int:
    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
