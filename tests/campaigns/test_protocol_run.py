"""A spec with [conditions] and a combined case, run end to end (two cases), then compared and
redrawn."""

import argparse
import json

import pytest

from articulation.campaigns import cli_support
from articulation.campaigns import spec as sp
from articulation.campaigns.runner import run_campaign

# two one-minute cases after a one-minute teach-in, in this process: about 20 s
pytestmark = pytest.mark.slow

DOC = {
    "campaign": {"name": "cond", "kind": "monitor", "seeds": [31], "duration_s": 60},
    "drive": {"trip_s": 60, "batch_s": 10},
    "commissioning": {"max_duration_s": 60},
    "conditions": {
        "seed": 9,
        "onsets_s": [20, 40],
        "profiles": {
            "city": {"weight": 1, "speed_bands_kmh": [[10, 30]]},
            "depot": {"weight": 1, "speed_bands_kmh": [[3, 8]]},
        },
        "road_classes": {"B": 1, "D": 1},
        "loads": {"empty": 1, "part": 1, "loaded": 1},
    },
    "combined": [
        {
            "faults": [
                {"kind": "valve_stuck_open", "target": "valve_left", "severity": 1.0},
                {"kind": "sensor_dropout", "target": "angle.primary"},
            ],
            "onsets_s": ["drawn"],
        }
    ],
    "nominal": {"replicates": 1},
    "monitor": {"baseline.n_samples": 6, "baseline.min_samples": 3, "baseline.duration_s": 30.0},
    "report": {"example_traces": 1, "recordings": 0},
}


def test_a_spec_with_conditions_and_a_combined_case_runs_end_to_end(tmp_path, capsys):
    spec = sp.spec_from_dict(DOC)
    out = run_campaign(spec, tmp_path / "run", workers=1)
    assert not out["errors"] and len(out["ran"]) == 2
    records = {
        r["case"]["fault_kind"]: r
        for r in (json.loads(p.read_text()) for p in (tmp_path / "run/cases").glob("*.json"))
    }
    pair, nominal = records["valve_stuck_open + sensor_dropout"], records["none"]
    # each trip's conditions as drawn for the vehicle, the same in the fault run and its
    # nominal replicate (common random numbers)
    want = [sp.draw_trip_conditions(spec.conditions, 31, 1, 0, 0).to_dict()]
    assert pair["result"]["trips"] == nominal["result"]["trips"] == want
    assert pair["result"]["true_classes"] == ["valve", "sensor"]
    assert pair["result"]["true_class"] == "valve + sensor"
    assert "true_classes" not in nominal["result"]
    assert 20 <= pair["result"]["onset_s"] <= 40
    # the summary: the pair is scored in the protocol section, not in the one-fault tables
    s = out["summary"]
    assert s["detection"] == [] and sum(map(sum, s["confusion"]["matrix"])) == 1
    pr = s["protocol"]
    assert pr["conditions_seed"] == 9 and pr["role"] == "development"
    assert [g["n"] for g in pr["combined"]] == [1]
    assert pr["attribution"]["fault_cases"] == 1
    assert pr["conditions"]["trips"] == 2
    assert sum(d["trips"] for d in pr["conditions"]["profile"].values()) == 2
    assert pr["headline"]["false_alarms"]["vehicles"] == 1
    assert "Evaluation protocol" in (tmp_path / "run/report.html").read_text()
    manifest = json.loads((tmp_path / "run/manifest.json").read_text())
    assert manifest["spec"]["conditions"]["seed"] == 9
    # compared side by side (the CLI's table)
    other = tmp_path / "other"
    other.mkdir()
    (other / "summary.json").write_text(json.dumps(s | {"campaign": "other"}))
    capsys.readouterr()
    cli_support.cmd_compare(argparse.Namespace(dirs=[str(tmp_path / "run"), str(other)]))
    table = capsys.readouterr().out
    assert table.startswith("| figure | cond (development) | other (development) |")
    assert "| own class: valve_stuck_open |" in table


def test_a_redraw_runs_apart_with_fresh_seeds(tmp_path):
    out = run_campaign(sp.spec_from_dict(DOC), tmp_path, workers=1, redraw=3, max_cases=0)
    assert out["out_dir"] == tmp_path / "redraw-3" and out["ran"] == []
    stored = sp.load_spec(tmp_path / "redraw-3" / "spec.toml")
    assert stored.redraw.seed == 3 and stored.redraw.seeds == (31,)
    assert all(sp.FRESH_SEEDS[0] <= x < sp.FRESH_SEEDS[1] for x in stored.seeds)
    assert stored.conditions.seed != 9 and stored.name == "cond-fresh3"
    assert not (tmp_path / "spec.toml").exists()  # the original's directory is untouched
