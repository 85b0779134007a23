"""The argument parser of ``articulation``: every subcommand's arguments and help.

A command's module is imported only when it runs (``startup.command``): the modules of the
commands import numpy, numba or FastAPI at their top, and ``--help`` or a usage error imports
none of them. The glossaries below explain the choices of ``--manoeuvre``, ``--damping`` and
``--load`` in the help.
"""

from __future__ import annotations

import argparse
import os
import textwrap

from articulation.cli.argtypes import (
    PROG,
    Parser,
    Version,
    fixed_port,
    number,
    out_dir,
    out_file,
    port,
    port_pair,
    positive_int,
    seconds,
    seed,
    speed_kmh,
)
from articulation.cli.startup import command
from articulation.service.admin import add_commands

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
    width = max(map(len, table)) + 2
    lines = [f"{title}:"]
    for key, text in table.items():
        lines += textwrap.wrap(
            text, 78, initial_indent=f"  {key:<{width}}", subsequent_indent=" " * (width + 2)
        )
    return "\n".join(lines)


def subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The parsers of ``parser``'s subcommands by name (empty when it has none).

    argparse keeps them in its sub-parsers action and has no public accessor; this is the one
    place that reads it (the tests walk every command's help through it)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog=PROG,
        description="Diagnostics and condition monitoring for the articulation of "
        "articulated buses.",
        epilog="Each command has its own --help. User errors exit with status 2.",
    )
    p.add_argument("--version", action=Version)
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
    s.add_argument("--speed-kmh", type=speed_kmh, help="initial speed, km/h (with --manoeuvre)")
    s.add_argument(
        "--speed-band-kmh",
        type=speed_kmh,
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
        type=seconds,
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
        type=seed,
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
        type=out_dir,
        help="write the sensor streams and the ground truth (Parquet directory)",
    )
    s.add_argument(
        "--threads",
        type=positive_int,
        default=min(4, os.cpu_count() or 1),
        help="threads for the accelerometer streams (default: the cores, at most "
        "4); the streams are the same for any number",
    )
    s.add_argument(
        "--out",
        metavar="FILE.npz",
        type=out_file,
        help="save the full result (.npz; missing directories are created)",
    )
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.add_argument(
        "--paper-literal-tyres",
        action="store_true",
        help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)",
    )
    s.set_defaults(func=command("simulate"))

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
        type=out_dir,
        help="output directory (created; default out/reproduction)",
    )
    r.add_argument("--workers", type=positive_int, default=2, help="worker processes (default 2)")
    r.add_argument(
        "--paper-literal-tyres",
        action="store_true",
        help="use the literal Table 1 stiffness per axle, n = (1, 1, 1)",
    )
    r.set_defaults(func=command("reproduce"))

    d = sub.add_parser(
        "demo",
        help="the service, simulated buses streaming to it, a Rerun view",
        description="Start the service with an embedded store, commission simulated "
        "buses with a fast healthy teach-in drive, then drive them on city routes (a "
        "valve sticks open on bus-1, then its bearing play grows), stream their "
        "batches, serve the Rerun web viewer, print tokens and a health query and, "
        "at the end, what each bus raised. Ctrl-C stops.",
    )
    d.add_argument("--buses", type=positive_int, default=2, help="number of simulated buses")
    d.add_argument(
        "--duration-s", type=seconds, default=600.0, help="vehicle time to drive, s (default 600)"
    )
    d.add_argument(
        "--speed",
        type=number("times real time"),
        default=1.0,
        help="streaming speed, multiples of real time (default 1)",
    )
    d.add_argument("--batch-s", type=seconds, default=1.0, help="batch length, s")
    d.add_argument("--data-dir", default=None, help="store directory (default: a temporary one)")
    d.add_argument("--port", type=port, default=0, help="service port on 127.0.0.1 (0: free)")
    d.add_argument("--web-port", type=port, default=0, help="Rerun web viewer port (0: free)")
    d.add_argument("--no-rerun", action="store_true", help="do not serve the Rerun view")
    d.add_argument(
        "--save",
        metavar="DIR",
        type=out_dir,
        default="demo-recordings",
        help="also save the live view as DIR/<bus>.rrd (default demo-recordings; "
        "open with 'rerun DIR/bus-1.rrd')",
    )
    d.add_argument("--no-save", action="store_true", help="do not save the live view")
    d.set_defaults(func=command("demo"))

    v = sub.add_parser(
        "serve",
        help="run the HTTP service (ingest, health queries, alarms)",
        description="Run the service under uvicorn with its embedded SQLite "
        "store, or on a PostgreSQL store (--store). Settings: defaults < --config "
        "TOML < ARTICULATION_* environment < these flags. Tokens and vehicles: "
        "'articulation token', 'articulation vehicle'.",
    )
    v.add_argument("--host", default=None, help="interface to bind (default 127.0.0.1)")
    v.add_argument("--port", type=port, default=None, help="TCP port (default 8000)")
    v.add_argument(
        "--data-dir",
        default=None,
        help="store directory (default ./articulation-data; created 0700)",
    )
    v.add_argument(
        "--store",
        metavar="URL",
        default=None,
        help="a PostgreSQL store instead of the SQLite file in the data directory: "
        "postgresql://user@host:port/database (a password is better in ~/.pgpass)",
    )
    v.add_argument("--config", default=None, help="TOML file with a [service] table")
    v.add_argument(
        "--rerun-save",
        metavar="DIR",
        default=None,
        type=out_dir,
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
        type=port_pair,
        help="live view: serve a web viewer on 127.0.0.1, its gRPC proxy on port "
        "GRPC and the web page on port WEB (e.g. 9876,9090)",
    )
    v.set_defaults(func=command("serve"))

    add_commands(sub)  # token, vehicle: the service's admin commands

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
        type=seconds,
        metavar="DURATION_S",
        help="simulate a random city route of this many seconds",
    )
    w.add_argument(
        "--vehicle-id",
        default="bus-1",
        help="vehicle id of --parquet/--simulate batches and of --blueprint",
    )
    w.add_argument(
        "--batch-s", type=seconds, default=1.0, help="batch length for --parquet/--simulate, s"
    )
    w.add_argument("--seed", type=seed, default=0, help="seed of the simulated route and noise")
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
    w.add_argument("--save", metavar="DIR", type=out_dir, help="write <DIR>/<vehicle id>.rrd")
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
    w.add_argument("--grpc-port", type=fixed_port, default=9876, help="gRPC proxy port of --serve")
    w.add_argument("--web-port", type=fixed_port, default=9090, help="web viewer port of --serve")
    w.add_argument(
        "--hold",
        action="store_true",
        help="with --serve: keep serving after the replay until Ctrl-C",
    )
    w.add_argument(
        "--speed",
        type=number("bus s per wall s", strict=False),
        default=None,
        help="replay speed, bus seconds per wall second (0 = as fast as possible; "
        "default 1 with --serve/--connect, else 0)",
    )
    w.add_argument(
        "--window-s",
        type=seconds,
        default=60.0,
        help="rolling window of the angle and pressure plots, s",
    )
    w.add_argument(
        "--blueprint", metavar="FILE.rbl", type=out_file, help="also save the blueprint (.rbl)"
    )
    w.set_defaults(func=command("view"))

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
        help="campaign spec: a shipped name (table2, detection, smoke, tuning, "
        "generalisation), or a TOML file (a path ending in .toml or holding a '/', or an "
        "existing file); a directory is never a spec",
    )
    cr.add_argument("--out", required=True, metavar="DIR", type=out_dir, help="campaign directory")
    cr.add_argument(
        "--workers",
        type=positive_int,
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
        type=positive_int,
        default=None,
        metavar="N",
        help="stop after N new cases (resume later)",
    )
    cr.add_argument(
        "--redraw",
        type=seed,
        default=None,
        metavar="SEED",
        help="run a freshly drawn set of SPEC instead: new vehicle seeds and conditions "
        "seed derived from SEED, in DIR/redraw-SEED (docs/campaigns.md, the evaluation "
        "protocol)",
    )
    cr.set_defaults(func=command("campaign"))
    cp = csub.add_parser(
        "report",
        help="re-render the outputs of a campaign directory",
        description="Score the stored case results of DIR again and rewrite "
        "report.html, summary.json, cases.csv, manifest.json.",
    )
    cp.add_argument("dir", metavar="DIR", help="campaign directory")
    cp.set_defaults(func=command("campaign"))
    cc = csub.add_parser(
        "compare",
        help="the headline figures of campaigns side by side",
        description="Print a Markdown table of the evaluation protocol's headline figures "
        "(false alarms, own-class detection, misattribution) of each campaign directory, "
        "e.g. tuning, held-out and a fresh draw side by side.",
    )
    cc.add_argument("dirs", nargs="+", metavar="DIR", help="rendered campaign directories")
    cc.set_defaults(func=command("campaign"))
    return p
