"""The `articulation` command: every subcommand has --help; simulate keeps its JSON contract."""

import gc
import json
import subprocess
import sys

import pytest

from articulation.cli import build_parser, main, subcommands

SUBCOMMANDS = sorted(subcommands(build_parser()))


@pytest.mark.parametrize("sub", SUBCOMMANDS)
def test_every_subcommand_has_help(sub, capsys):
    with pytest.raises(SystemExit) as exc:
        main([sub, "--help"])
    assert exc.value.code == 0
    assert "usage: articulation " + sub in capsys.readouterr().out


@pytest.mark.slow
def test_simulate_json_has_the_documented_keys_and_values(tmp_path):
    out = tmp_path / "run.npz"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "articulation.cli",
            "simulate",
            "--manoeuvre",
            "lane-change",
            "--speed-kmh",
            "80",
            "--load",
            "empty",
            "--damping",
            "alg",
            "--out",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    report = json.loads(proc.stdout)
    for key in (
        "accomplished",
        "mean_abs_slip_angle_deg",
        "peak_articulation_angle_deg",
        "max_damper_pressure_bar",
        "oscillation",
        "peak_amplitudes_deg",
        "damping_level_shares",
    ):
        assert key in report
    assert report["accomplished"] is True
    assert report["oscillation"] in ("none", "decays", "grows", "sustained")  # evaluation.py
    assert report["damping_level_shares"]["D2"] == pytest.approx(1.0)  # Alg = D2 at 80 km/h
    assert out.exists()


def test_simulate_prints_a_table_and_refuses_a_negative_speed_while_parsing(capsys):
    assert (
        main(["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--duration-s", "2"]) == 0
    )
    text = capsys.readouterr().out
    assert "mean_abs_slip_angle_deg" in text and "accomplished" in text
    with pytest.raises(SystemExit) as exc:  # refused while parsing, in the user's units
        main(["simulate", "--manoeuvre", "straight", "--speed-kmh", "-5", "--duration-s", "2"])
    assert exc.value.code == 2
    assert "--speed-kmh: must be > 0 km/h, was -5" in capsys.readouterr().err


def test_a_command_leaves_the_garbage_collector_as_it_was(capsys):
    """A command's imports are frozen out of the collections while it runs (cli/startup.py);
    a caller that goes on, as this test process, gets its collector back, after an error too."""
    argv = ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--duration-s", "0.01"]
    assert main(argv) == 0
    assert gc.isenabled() and gc.get_freeze_count() == 0
    assert main(["simulate", "--route", "city"]) == 2  # refused inside the command
    assert "--route city needs --duration-s" in capsys.readouterr().err
    assert gc.isenabled() and gc.get_freeze_count() == 0


@pytest.mark.parametrize("module", ["articulation", "articulation.cli"])
def test_python_m_runs_the_command(module):
    proc = subprocess.run(
        [sys.executable, "-m", module, "--version"],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert proc.stdout.startswith("articulation ")
