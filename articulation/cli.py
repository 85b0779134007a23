"""The ``articulation`` command: one subcommand per job, each with ``--help``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from articulation.errors import ArticulationError


def _cmd_simulate(args: argparse.Namespace) -> int:
    from articulation.simulator import manoeuvres as mv
    from articulation.simulator.evaluation import evaluate
    from articulation.simulator.parameters import BusModel
    from articulation.simulator.simulation import simulate
    from articulation.units import kmh_to_mps

    model = BusModel.for_load(args.load, paper_literal_tyres=args.paper_literal_tyres)
    man = mv.by_name(args.manoeuvre, model, kmh_to_mps(args.speed_kmh), args.duration_s)
    duration = args.duration_s if args.duration_s else man.duration_s
    res = simulate(model, man.steer, man.speed, duration, args.damping,
                   meta={"manoeuvre": man.name, "speed_kmh": args.speed_kmh, "load": args.load})
    ev = evaluate(res, man, model.options.gamma_stop_rad)
    report = {"manoeuvre": man.name, "speed_kmh": args.speed_kmh, "load": args.load,
              "damping": args.damping, "duration_s": duration} | ev.as_dict()
    if args.out:
        report["out"] = str(res.save(args.out))
    if args.json:
        print(json.dumps(_finite(report), allow_nan=False, default=str))
    else:
        _print_table(report)
    return 0


def _finite(o):
    """JSON has no infinities: non-finite floats become null."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    return o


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


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from articulation.campaigns.paper import reproduce

    summary = reproduce(args.out, workers=args.workers,
                        paper_literal_tyres=args.paper_literal_tyres)
    print((Path(args.out) / "table2.md").read_text())
    print(f"wrote {args.out}/table2.json, table2.md, fig7_mean_abs_slip.png/.svg "
          f"({len(summary['cases'])} cases)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="articulation",
        description="Diagnostics and condition monitoring for the articulation of "
                    "articulated buses.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("simulate", help="simulate one manoeuvre and print its evaluation",
                       description="Simulate one manoeuvre of the paper (RK4, 0.2 ms) and print "
                                   "the section-13 evaluation.")
    s.add_argument("--manoeuvre", required=True,
                   choices=["turn-15m", "turn-30m", "lane-change", "straight"])
    s.add_argument("--speed-kmh", type=float, required=True, help="initial speed, km/h")
    s.add_argument("--load", choices=["empty", "loaded"], default="empty")
    s.add_argument("--damping", choices=["alg", "D0", "D1", "D2", "Dmax"], default="alg")
    s.add_argument("--duration-s", type=float, default=None,
                   help="run length, s (default: the manoeuvre's own)")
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
    return p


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
