"""Reproduction of the paper's Table 2 matrix and Fig. 7 (spec sections 10, 11 and 13).

Every case of Table 2 (manoeuvre x speed), empty and loaded, with every strategy (Alg, D0, D1,
D2, Dmax), evaluated by :func:`articulation.simulator.evaluation.evaluate`.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from articulation.campaigns.progress import progress_bar
from articulation.jsondata import json_ready
from articulation.simulator import manoeuvres as mv
from articulation.simulator.evaluation import evaluate
from articulation.simulator.parameters import BusModel
from articulation.simulator.simulation import simulate
from articulation.units import kmh_to_mps

#: Table 2: (manoeuvre, speed km/h) -> strategies the paper lists for that case.
TABLE2 = {
    ("turn-15m", 10): ("alg", "D0", "D1", "D2", "Dmax"),
    ("turn-15m", 25): ("alg", "D0", "D1", "D2", "Dmax"),
    ("turn-30m", 25): ("alg", "D0", "D1", "D2", "Dmax"),
    ("turn-30m", 45): ("alg", "D0", "D1", "D2"),
    ("lane-change", 60): ("alg", "D0", "D1", "D2", "Dmax"),
    ("lane-change", 80): ("alg", "D0", "D1", "D2", "Dmax"),
}
STRATEGIES = ("alg", "D0", "D1", "D2", "Dmax")
LOADS = ("empty", "loaded")


@dataclass(frozen=True)
class CaseKey:
    load: str
    manoeuvre: str
    speed_kmh: float
    strategy: str


def run_case(key: CaseKey, paper_literal_tyres: bool = False) -> dict:
    """Simulate and evaluate one case, open loop and with the closed-loop driver; a dict."""
    model = BusModel.for_load(key.load, paper_literal_tyres=paper_literal_tyres)
    man = mv.by_name(key.manoeuvre, model, kmh_to_mps(key.speed_kmh))
    res = simulate(model, man.steer, man.speed, man.duration_s, key.strategy, output_dt_s=2e-3)
    ev = evaluate(res, man, model.options.gamma_stop_rad).as_dict()
    road = mv.reference_path(man, model)
    closed = simulate(
        model,
        man.steer,
        man.speed,
        man.duration_s,
        key.strategy,
        output_dt_s=2e-3,
        driver_path_m=road,
    )
    cev = evaluate(closed, man, model.options.gamma_stop_rad, reference_path_m=road)
    ev["closed_loop"] = {
        "accomplished": cev.accomplished,
        "stable": cev.stable,
        "max_path_deviation_m": cev.max_path_deviation_m,
        "mean_abs_slip_angle_deg": cev.mean_abs_slip_angle_deg,
        "peak_articulation_angle_deg": cev.peak_articulation_angle_deg,
        "oscillation": cev.oscillation,
    }
    return {
        "load": key.load,
        "manoeuvre": key.manoeuvre,
        "speed_kmh": key.speed_kmh,
        "strategy": key.strategy,
        "in_paper": key.strategy in TABLE2[(key.manoeuvre, int(key.speed_kmh))],
        "steer_amplitude_deg": man.steer_amplitude_rad * 57.29577951308232,
    } | ev


def all_cases() -> list[CaseKey]:
    return [
        CaseKey(load, m, float(v), s) for load in LOADS for (m, v) in TABLE2 for s in STRATEGIES
    ]


def reproduce(
    out_dir: str | Path,
    workers: int = 2,
    paper_literal_tyres: bool = False,
    progress_stream: TextIO | None = None,
) -> dict:
    """Run the whole matrix, write ``table2.json``, ``table2.md`` and the Fig. 7 bars.

    ``progress_stream`` (e.g. ``sys.stderr``) gets the cases done, the rate and the time left
    (:func:`articulation.campaigns.progress.progress_bar`); None: silent.
    """
    from articulation.dashboards.figures import fig7_bars

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    keys = all_cases()
    rows = []
    with progress_bar(len(keys), progress_stream, desc="[reproduce]") as prog, ExitStack() as stack:
        # lane-change calibration is cached per process: warm it once per (load, speed) first
        if workers > 1:
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=workers))
            results = pool.map(run_case, keys, [paper_literal_tyres] * len(keys), chunksize=5)
        else:
            results = (run_case(k, paper_literal_tyres) for k in keys)
        for row in results:  # in the matrix's order (pool.map), whatever the workers
            rows.append(row)
            prog.update()
    summary: dict[str, Any] = {"cases": rows, "findings": findings(rows)}
    # null: the D0 lane changes at 80 km/h reach the end stop, amplitude ratio inf (oscillation
    # "grows"); a ratio of "none" is null too
    doc = json_ready(summary, nonfinite="null")
    (out / "table2.json").write_text(json.dumps(doc, indent=1, allow_nan=False))
    (out / "table2.md").write_text(markdown_table(rows, summary["findings"]))
    fig7_bars(rows, out / "fig7_mean_abs_slip")
    return summary


def findings(rows: list[dict]) -> dict:
    """The paper's claims, checked on the matrix."""

    def get(load, m, v, s):
        return next(
            r
            for r in rows
            if (r["load"], r["manoeuvre"], r["speed_kmh"], r["strategy"]) == (load, m, v, s)
        )

    out: dict[str, Any] = {}
    for load in LOADS:
        in_paper = [r for r in rows if r["load"] == load and r["in_paper"]]
        out[f"{load}: all paper cases accomplished"] = all(r["accomplished"] for r in in_paper)
        out[f"{load}: cases not accomplished"] = [
            f"{r['manoeuvre']} {r['speed_kmh']:g} km/h {r['strategy']}"
            for r in in_paper
            if not r["accomplished"]
        ]
        out[f"{load}: cases not accomplished with the closed-loop driver"] = [
            f"{r['manoeuvre']} {r['speed_kmh']:g} km/h {r['strategy']}"
            for r in in_paper
            if not r["closed_loop"]["accomplished"]
        ]
        ranks = []
        for (m, v), strategies in TABLE2.items():
            masa = {s: get(load, m, float(v), s)["mean_abs_slip_angle_deg"] for s in strategies}
            order = sorted(masa, key=masa.__getitem__)
            ranks.append(
                {
                    "case": f"{m} {v} km/h",
                    "alg_rank": order.index("alg") + 1,
                    "of": len(order),
                    "alg_excess_over_best_pct": 100.0 * (masa["alg"] / masa[order[0]] - 1.0),
                }
            )
        out[f"{load}: algorithm MASA rank per case"] = ranks
        for speed in (60.0, 80.0):
            r = get(load, "lane-change", speed, "D0")
            out[f"{load}: D0 lane change {speed:g} km/h oscillation"] = r["oscillation"]
    return out


def markdown_table(rows: list[dict], found: dict) -> str:
    """A readable table per load case plus the findings."""
    lines = ["# Table 2 reproduction", ""]
    for load in LOADS:
        lines += [
            f"## {load}",
            "",
            "| manoeuvre | km/h | strategy | in paper | accomplished | path | MASA deg | "
            "peak gamma deg | max p bar | oscillation | peaks deg | levels | "
            "closed loop: accomplished | deviation m | MASA deg |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if r["load"] != load:
                continue
            path = ", ".join(f"{k}={v:.2f}" for k, v in r["path"].items())
            peaks = " ".join(f"{p:.2f}" for p in r["peak_amplitudes_deg"][:6])
            levels = " ".join(f"{k}:{v:.2f}" for k, v in r["damping_level_shares"].items() if v > 0)
            lines.append(
                f"| {r['manoeuvre']} | {r['speed_kmh']:g} | {r['strategy']} | "
                f"{'yes' if r['in_paper'] else 'no'} | {'yes' if r['accomplished'] else 'NO'} | "
                f"{path} | {r['mean_abs_slip_angle_deg']:.3f} | "
                f"{r['peak_articulation_angle_deg']:.2f} | {r['max_damper_pressure_bar']:.1f} | "
                f"{r['oscillation']} | {peaks} | {levels} | "
                f"{'yes' if r['closed_loop']['accomplished'] else 'NO'}"
                f"{'' if r['closed_loop']['stable'] else ' (unstable)'} | "
                f"{r['closed_loop']['max_path_deviation_m']:.2f} | "
                f"{r['closed_loop']['mean_abs_slip_angle_deg']:.3f} |"
            )
        lines.append("")
    lines += ["## Findings", ""]
    for k, v in found.items():
        lines.append(f"- **{k}**: {json.dumps(v)}")
    return "\n".join(lines) + "\n"
