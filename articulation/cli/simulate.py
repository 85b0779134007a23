"""``articulation simulate``: one manoeuvre of the paper, or a random city route; its report,
optionally the full result (.npz) and the sensor streams with their ground truth (Parquet)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from articulation.errors import ParameterError
from articulation.jsondata import json_ready
from articulation.simulator import manoeuvres as mv
from articulation.simulator.control import LEVEL_NAMES
from articulation.simulator.evaluation import evaluate
from articulation.simulator.parameters import BusModel
from articulation.simulator.routes import city_route
from articulation.simulator.simulation import simulate
from articulation.units import DEG_PER_RAD, PA_PER_BAR, kmh_to_mps


def execute(args: argparse.Namespace) -> int:
    """Run ``simulate``; print the report (a table, or one JSON object with ``--json``)."""
    faults = _parse_faults(args.fault)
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


def _parse_faults(specs: list[str]) -> list:
    """The ``--fault`` specs as fault objects (see ``simulator.faults``)."""
    if not specs:
        return []
    # faults.py brings the sensor models and the layout (0.1-0.2 s): only when a fault is given
    from articulation.simulator.faults import parse_fault

    return [parse_fault(spec) for spec in specs]


def _simulate_route(args, model, faults, route_seed, stream_seed) -> int:
    """``simulate --route city``: a random mixed city route, its summary and streams."""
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
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)  # checked writable at start
        report["out"] = str(res.save(args.out))
    if faults:
        from articulation.simulator.faults import format_fault  # imported with the faults

        report["faults"] = [format_fault(f) for f in faults]
    if args.streams_out:
        report |= _write_streams(args, res, faults, stream_seed)
    _emit(args, report)
    return 0


def _write_streams(args, res, faults, stream_seed) -> dict:
    """Generate the streams and truth of ``res`` and save them as Parquet."""
    # the sensor models and the road (scipy.signal): only for --streams-out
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
