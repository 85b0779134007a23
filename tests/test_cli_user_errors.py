"""The `articulation` command as a new user meets it: every user error is one line
``articulation: error: ...`` naming the problem in the user's units, exit status 2, no traceback
(issue 12, items 9 and 12). Most cases run the real console script."""

from __future__ import annotations

import contextlib
import json
import os
import re
import selectors
import shutil
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from articulation.cli import DAMPING, LOADS, MANOEUVRES, build_parser, main, subcommands

REPO = Path(__file__).resolve().parents[1]
_SCRIPT = Path(sys.executable).with_name("articulation")
# the console script of the environment running the tests (same main() as -m articulation.cli)
CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "articulation.cli"]
ENV = {**os.environ, "CI": "1"}
for _key in [k for k in ENV if k.startswith("ARTICULATION_")]:
    del ENV[_key]  # the settings under test come from the flags only


def run_cli(*args, cwd, prefix=(), timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*prefix, *CLI, *map(str, args)],
        cwd=cwd,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )


def assert_user_error(proc: subprocess.CompletedProcess, *fragments: str) -> str:
    """Exit status 2, exactly one stderr line starting ``articulation: error:`` holding every
    fragment, no traceback anywhere."""
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("articulation: error: "), lines[0]
    for f in fragments:
        assert f in lines[0], lines[0]
    assert proc.returncode == 2, proc.stderr
    return lines[0]


def unprivileged() -> list[str]:
    """Command prefix under which file permissions hold: as root, drop the capabilities that
    override them (CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: file permissions are not enforced")
    caps = "-dac_override,-dac_read_search"
    return [setpriv, f"--inh-caps={caps}", f"--bounding-set={caps}"]


@pytest.fixture
def afile(tmp_path) -> Path:
    f = tmp_path / "afile"
    f.write_text("not a directory\n")
    return f


# -- values: refused while parsing, in the user's units ---------------------------------------


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (
            ["simulate", "--manoeuvre", "lane-change", "--speed-kmh", "-80"],
            ["--speed-kmh", "must be > 0 km/h, was -80"],
        ),
        (
            ["simulate", "--manoeuvre", "lane-change", "--speed-kmh", "fast"],
            ["--speed-kmh", "km/h", "'fast'"],
        ),
        (
            ["simulate", "--route", "city", "--duration-s", "5", "--speed-band-kmh", "0", "40"],
            ["--speed-band-kmh", "km/h"],
        ),
        (["simulate", "--route", "city", "--duration-s", "-5"], ["--duration-s", "> 0 s"]),
        (
            ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--threads", "0"],
            ["--threads", ">= 1, was 0"],
        ),
        (
            ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--seed", "-1"],
            ["--seed", ">= 0, was -1"],
        ),
        (["reproduce", "--workers", "0"], ["--workers", ">= 1, was 0"]),
        (["reproduce", "--workers", "two"], ["--workers", "'two'"]),
        (
            ["campaign", "run", "smoke", "--out", "c", "--workers", "0"],
            ["--workers", ">= 1, was 0"],
        ),
        (["campaign", "run", "smoke", "--out", "c", "--workers", "-3"], ["--workers", "was -3"]),
        (["campaign", "run", "smoke", "--out", "c", "--max-cases", "0"], ["--max-cases", "was 0"]),
        (
            ["campaign", "run", "smoke", "--out", "c", "--redraw", "-1"],
            ["--redraw", ">= 0, was -1"],
        ),
        (["campaign", "compare", "nosuch"], ["nosuch: no summary.json", "run or render it first"]),
        (["demo", "--buses", "0"], ["--buses", "was 0"]),
        (["demo", "--speed", "-2"], ["--speed", "times real time"]),
        (["serve", "--rerun-serve", "9876"], ["--rerun-serve", "two ports GRPC,WEB", "'9876'"]),
        (["serve", "--rerun-serve", "9876,9876"], ["--rerun-serve", "must differ"]),
        (["serve", "--rerun-serve", "9876,http"], ["--rerun-serve", "TCP port", "'http'"]),
        (["serve", "--port", "70000"], ["--port", "0..65535, was 70000"]),
        (["view", "--simulate", "10", "--serve", "--web-port", "0"], ["--web-port", "was 0"]),
        (["simulate"], ["one of the arguments --manoeuvre --route is required"]),
        (["frobnicate"], ["invalid choice: 'frobnicate'"]),
    ],
)
def test_bad_values_are_one_line_in_the_users_units(tmp_path, args, fragments):
    line = assert_user_error(run_cli(*args, cwd=tmp_path), *fragments)
    assert "m/s" not in line
    assert list(tmp_path.iterdir()) == []  # refused before any work: nothing written


def test_speed_is_checked_in_kmh_after_parsing_too(capsys):
    """Checks that need two values also speak km/h (the simulator itself speaks m/s)."""
    assert (
        main(["simulate", "--route", "city", "--duration-s", "5", "--speed-band-kmh", "60", "20"])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "were 60 and 20 km/h" in err and "m/s" not in err
    assert main(["simulate", "--manoeuvre", "straight"]) == 2
    assert "--speed-kmh is required" in capsys.readouterr().err


# -- output paths: checked before the work starts ---------------------------------------------


def test_simulate_out_creates_missing_directories(tmp_path, capsys):
    out = tmp_path / "new" / "dirs" / "run.npz"
    assert (
        main(
            [
                "simulate",
                "--manoeuvre",
                "straight",
                "--speed-kmh",
                "30",
                "--duration-s",
                "1",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert out.is_file()
    capsys.readouterr()


@pytest.mark.parametrize(
    ("option", "where", "fragment"),
    [
        (
            ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--out"],
            "afile/run.npz",
            "is a file, not a directory",
        ),
        (
            ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--out"],
            ".",
            "is a directory; give a file name",
        ),
        (
            ["simulate", "--manoeuvre", "straight", "--speed-kmh", "30", "--streams-out"],
            "afile",
            "exists and is not a directory",
        ),
        (["reproduce", "--out"], "afile/x", "is a file, not a directory"),
        (["campaign", "run", "smoke", "--out"], "afile", "exists and is not a directory"),
        (["serve", "--rerun-save"], "afile/rrd", "is a file, not a directory"),
        (["view", "--simulate", "10", "--save"], "afile", "exists and is not a directory"),
        (["view", "--simulate", "10", "--blueprint"], "afile/x.rbl", "is a file, not a directory"),
    ],
)
def test_unwritable_outputs_are_refused_before_the_work(tmp_path, afile, option, where, fragment):
    # a run of 10^6 s would not end within the timeout: the refusal must come first
    extra = ["--duration-s", "1e6"] if option[0] == "simulate" else []
    proc = run_cli(*option, where, *extra, cwd=tmp_path, timeout=60)
    assert_user_error(proc, repr(where) if where != "." else "'.'", fragment)
    assert proc.stdout == ""


def test_an_unwritable_output_directory_is_refused(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    proc = run_cli(
        "simulate",
        "--manoeuvre",
        "straight",
        "--speed-kmh",
        "30",
        "--duration-s",
        "1e6",
        "--out",
        locked / "sub" / "run.npz",
        cwd=tmp_path,
        prefix=unprivileged(),
        timeout=60,
    )
    assert_user_error(proc, f"directory {str(locked)!r} is not writable")


# -- ports ------------------------------------------------------------------------------------


def test_a_port_in_use_is_one_line_before_anything_starts(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        proc = run_cli("serve", "--port", port, "--data-dir", tmp_path / "data", cwd=tmp_path)
        assert_user_error(proc, f"port {port} on 127.0.0.1 is in use")
        assert "serve: http" not in proc.stdout + proc.stderr
        assert not (tmp_path / "data").exists()  # refused before the store was touched
        proc = run_cli("demo", "--port", port, "--no-rerun", cwd=tmp_path)
        assert_user_error(proc, f"--port {port} on 127.0.0.1 is in use")


@pytest.mark.slow
def test_serve_prints_its_address_once_started_and_answers_at_once(tmp_path):
    """Port 0: the banner names the port the system picked; the service answers right after
    the banner; the store files are private."""
    proc = subprocess.Popen(
        [*CLI, "serve", "--port", "0", "--data-dir", str(tmp_path / "d")],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        sel = selectors.DefaultSelector()
        sel.register(proc.stderr, selectors.EVENT_READ)
        deadline = time.monotonic() + 60
        line = ""
        while "serve: http" not in line:
            assert time.monotonic() < deadline, "no banner within 60 s"
            if sel.select(timeout=1.0):
                line = proc.stderr.readline()
                assert line or proc.poll() is None, "articulation serve exited"
        m = re.search(r"http://127\.0\.0\.1:(\d+)\s", line)
        assert m and int(m.group(1)) > 0, line
        r = httpx.get(f"http://127.0.0.1:{m.group(1)}/readyz", timeout=10)
        assert r.status_code == 200
        data = tmp_path / "d"
        assert stat.S_IMODE(data.stat().st_mode) == 0o700
        for f in data.iterdir():  # database, -wal, -shm, service.lock
            assert stat.S_IMODE(f.stat().st_mode) == 0o600, f.name
        assert {"articulation.sqlite3", "service.lock"} <= {f.name for f in data.iterdir()}
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
        proc.stderr.close()


# -- start-up faults of the data directory ----------------------------------------------------

ADMIN = [
    ["token", "create", "--role", "read", "--name", "me"],
    ["token", "list"],
    ["token", "revoke", "--name", "me"],
    ["vehicle", "add", "bus-1"],
    ["vehicle", "list"],
]


@pytest.mark.slow  # one CLI process per case
@pytest.mark.parametrize(
    "command", [["serve", "--port", "0"], *ADMIN], ids=lambda c: " ".join(c[:2])
)
def test_a_data_dir_that_is_a_file_is_one_line_naming_it(tmp_path, afile, command):
    proc = run_cli(*command, "--data-dir", afile, cwd=tmp_path)
    assert_user_error(proc, f"data directory {str(afile)!r} is a file, not a directory")


def test_a_data_dir_below_a_file_is_one_line_naming_it(tmp_path, afile):
    proc = run_cli(
        "token", "create", "--role", "read", "--name", "me", "--data-dir", afile / "d", cwd=tmp_path
    )
    assert_user_error(proc, repr(str(afile / "d")), "Not a directory")


def _store(data: Path) -> None:
    from articulation.service.store import Store

    Store(data / "articulation.sqlite3").close()


@pytest.mark.slow  # one CLI process per case
@pytest.mark.parametrize(
    "command", [["serve", "--port", "0"], ADMIN[0], ADMIN[3]], ids=lambda c: " ".join(c[:2])
)
def test_a_read_only_data_dir_is_one_line_saying_it_is_not_writable(tmp_path, command):
    data = tmp_path / "data"
    _store(data)
    data.chmod(0o500)
    try:
        proc = run_cli(*command, "--data-dir", data, cwd=tmp_path, prefix=unprivileged())
    finally:
        data.chmod(0o700)
    assert_user_error(proc, f"data directory {str(data)!r} is not writable")


@pytest.mark.slow  # one CLI process per case
@pytest.mark.parametrize(
    "command", [["serve", "--port", "0"], ADMIN[0], ADMIN[1]], ids=lambda c: " ".join(c[:2])
)
def test_a_read_only_database_is_one_line_saying_it_is_read_only(tmp_path, command):
    data = tmp_path / "data"
    _store(data)
    db = data / "articulation.sqlite3"
    db.chmod(0o400)
    proc = run_cli(*command, "--data-dir", data, cwd=tmp_path, prefix=unprivileged())
    assert_user_error(proc, f"{str(db)!r} is read-only")


@pytest.mark.slow  # one CLI process per case
@pytest.mark.parametrize(
    "command", [["serve", "--port", "0"], ADMIN[1]], ids=lambda c: " ".join(c[:2])
)
def test_a_file_that_is_not_a_database_is_one_line_saying_so(tmp_path, command):
    data = tmp_path / "data"
    data.mkdir(mode=0o700)
    db = data / "articulation.sqlite3"
    db.write_bytes(b"this is not an SQLite database\n" * 200)
    proc = run_cli(*command, "--data-dir", data, cwd=tmp_path)
    assert_user_error(proc, repr(str(db)), "not a database")


def test_a_data_dir_held_by_another_service_is_one_line_saying_it_is_in_use(tmp_path):
    from articulation.service.store import DataDirLock

    lock = DataDirLock(tmp_path / "data")
    try:
        proc = run_cli("serve", "--port", "0", "--data-dir", tmp_path / "data", cwd=tmp_path)
    finally:
        lock.release()
    assert_user_error(proc, "is in use by another service process")


@pytest.mark.parametrize(
    "command", [("serve", "--port", "0"), ("token", "list"), ("vehicle", "add", "bus-1")]
)
def test_an_unreachable_postgresql_store_is_one_line_naming_it_without_the_password(
    tmp_path, command
):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # nobody listens there once closed
    url = f"postgresql://bus:s3cret@127.0.0.1:{port}/fleet"
    proc = run_cli(*command, "--store", url, "--data-dir", tmp_path / "data", cwd=tmp_path)
    line = assert_user_error(proc, f"host 127.0.0.1, port {port}", "bus:***@127.0.0.1")
    assert "s3cret" not in proc.stdout + proc.stderr, line
    proc = run_cli(*command, "--store", "mysql://bus:s3cret@db/fleet", cwd=tmp_path)
    assert_user_error(proc, "store must be a postgresql://")
    assert "s3cret" not in proc.stderr


def test_listing_a_missing_store_is_refused_and_creates_nothing(tmp_path):
    proc = run_cli("token", "list", "--data-dir", tmp_path / "typo", cwd=tmp_path)
    assert_user_error(proc, "no store at", "check --data-dir")
    assert not (tmp_path / "typo").exists()


def test_a_fault_at_app_start_up_is_one_line_too(tmp_path, afile, monkeypatch, capsys):
    """The data directory may become unusable between the checks and the app's own start-up
    (its lifespan): uvicorn would log that as a traceback; serve reports it in one line."""
    import articulation.service.admin as admin

    monkeypatch.setattr(admin, "preflight", lambda settings: None)
    assert main(["serve", "--port", "0", "--data-dir", str(afile)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "Application startup failed" not in err
    assert err.splitlines() == [
        f"articulation: error: data directory {str(afile)!r} is a file, not a directory"
    ]


def test_new_store_files_are_private_whatever_the_umask(tmp_path):
    from articulation.service.store import DataDirLock, Store

    data = tmp_path / "data"
    old = os.umask(0)  # the modes must be explicit, not a lucky umask
    try:
        lock = DataDirLock(data)
        store = Store(data / "articulation.sqlite3")
        store.tokens()  # a reader connection: WAL and SHM exist while the store is open
        names = {f.name for f in data.iterdir()}
        assert {
            "articulation.sqlite3",
            "articulation.sqlite3-wal",
            "articulation.sqlite3-shm",
            "service.lock",
        } <= names
        for f in data.iterdir():
            assert stat.S_IMODE(f.stat().st_mode) == 0o600, f.name
        assert stat.S_IMODE(data.stat().st_mode) == 0o700
        store.close()
        lock.release()
    finally:
        os.umask(old)


def test_an_open_data_dir_is_kept_and_warned_about(tmp_path):
    data = tmp_path / "shared"
    data.mkdir()
    data.chmod(0o755)
    proc = run_cli(
        "token", "create", "--role", "read", "--name", "me", "--data-dir", data, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("art_")
    (line,) = proc.stderr.splitlines()
    assert line.startswith("articulation: warning: data directory") and "mode 0755" in line
    assert "chmod 700" in line
    assert stat.S_IMODE(data.stat().st_mode) == 0o755  # the operator's choice stays
    assert stat.S_IMODE((data / "articulation.sqlite3").stat().st_mode) == 0o600


# -- campaign specs: a directory never shadows a shipped spec ---------------------------------


def test_a_directory_named_like_a_shipped_spec_does_not_shadow_it(tmp_path, monkeypatch):
    from articulation.campaigns.spec import shipped_spec_path, spec_path
    from articulation.errors import ConfigError

    monkeypatch.chdir(tmp_path)
    (tmp_path / "smoke").mkdir()  # e.g. left by an earlier --out smoke
    assert spec_path("smoke") == shipped_spec_path("smoke")
    with pytest.raises(ConfigError, match="is a directory, not a TOML file"):
        spec_path("smoke/")
    (tmp_path / "detection").write_text("[campaign]\n")
    with pytest.raises(ConfigError, match="ambiguous.*./detection"):
        spec_path("detection")
    assert spec_path("./detection") == Path("detection")
    (tmp_path / "mine").write_text("[campaign]\n")
    assert spec_path("mine") == Path("mine")  # not a shipped name: the file
    with pytest.raises(ConfigError, match="no such file and no shipped spec"):
        spec_path("nosuch")


@pytest.mark.slow  # one CLI process per case
@pytest.mark.parametrize(
    ("spec", "fragment"),
    [
        ("smoke/", "'smoke/' is a directory, not a TOML file"),
        ("detection", "'detection' is ambiguous: both a shipped spec and a file here"),
        ("nosuch.toml", "campaign spec file 'nosuch.toml' does not exist"),
    ],
)
def test_campaign_spec_errors_are_one_line(tmp_path, spec, fragment):
    (tmp_path / "smoke").mkdir()
    (tmp_path / "detection").write_text("[campaign]\n")
    proc = run_cli("campaign", "run", spec, "--out", "out", cwd=tmp_path)
    assert_user_error(proc, fragment)
    assert not (tmp_path / "out").exists()


# -- tokens and vehicles are `articulation` subcommands ---------------------------------------


@pytest.mark.slow
def test_token_and_vehicle_are_subcommands_and_the_old_module_is_an_alias(tmp_path, capsys):
    from articulation.service.__main__ import main as alias_main

    top = run_cli("--help", cwd=tmp_path)
    assert top.returncode == 0 and "token" in top.stdout and "vehicle" in top.stdout
    d = ["--data-dir", str(tmp_path / "d")]
    proc = run_cli(
        "token",
        "create",
        "--role",
        "ingest",
        "--name",
        "gw",
        "--vehicle",
        "bus-1",
        *d,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    token = proc.stdout.strip()
    assert token.startswith("art_")
    assert main(["vehicle", "add", "bus-1", *d]) == 0
    assert "bus-1: registered" in capsys.readouterr().out
    assert main(["token", "list", *d]) == 0
    listing = capsys.readouterr().out
    assert alias_main(["token", "list", *d]) == 0
    assert capsys.readouterr().out == listing and '"name": "gw"' in listing
    assert token not in listing
    assert alias_main(["vehicle", "list", *d]) == 0
    assert '"vehicle_id": "bus-1"' in capsys.readouterr().out
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "articulation.service",
            "token",
            "create",
            "--role",
            "read",
            "--name",
            "x",
            "--vehicle",
            "b",
            *d,
        ],
        cwd=REPO,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert_user_error(proc, "only ingest tokens")


def test_the_role_choices_are_the_services_roles():
    from articulation.service.admin import ROLE_CHOICES
    from articulation.service.auth import ROLES

    assert tuple(ROLE_CHOICES) == tuple(ROLES)


# -- --version, --help ------------------------------------------------------------------------


def test_version_prints_the_installed_package_version(tmp_path):
    from importlib import metadata

    proc = run_cli("--version", cwd=tmp_path)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"articulation {metadata.version('articulation')}"


def _all_parsers(parser):
    yield parser
    for sub in subcommands(parser).values():
        yield from _all_parsers(sub)


def test_help_explains_the_choices_from_the_codes_own_definitions(tmp_path):
    from articulation.campaigns.paper import TABLE2
    from articulation.simulator.control import STRATEGIES
    from articulation.simulator.manoeuvres import KINDS, LANE_PERIOD_S, LANE_WIDTH_M
    from articulation.simulator.parameters import EMPTY, LEVEL_SET_POINT_PA, LOADED
    from articulation.units import PA_PER_BAR

    assert tuple(MANOEUVRES) == KINDS
    assert set(DAMPING) == set(STRATEGIES)
    for name, pa in zip(("D0", "D1", "D2", "Dmax"), LEVEL_SET_POINT_PA, strict=True):
        assert f"set point {pa / PA_PER_BAR:g} bar" in DAMPING[name]
    for name, vehicle in (("empty", EMPTY), ("loaded", LOADED)):
        assert f"{vehicle.m1 + vehicle.m2:,.0f} kg".replace(",", " ") in LOADS[name]
    for (manoeuvre, speed), _ in TABLE2.items():
        assert f"{speed}" in MANOEUVRES[manoeuvre].split("Table 2:")[1]
    assert f"{LANE_WIDTH_M:g} m lane change" in MANOEUVRES["lane-change"]
    assert f"in {LANE_PERIOD_S:g} s" in MANOEUVRES["lane-change"]
    text = run_cli("simulate", "--help", cwd=tmp_path).stdout
    for table in (MANOEUVRES, DAMPING, LOADS):
        for key, meaning in table.items():
            assert re.search(
                rf"^  {re.escape(key)} +{re.escape(meaning.split()[0])}", text, re.M
            ), key


def test_no_help_text_names_an_issue_number():
    for parser in _all_parsers(build_parser()):
        assert not re.search(r"\bissue\s*\d", parser.format_help(), re.I), parser.prog


def test_help_imports_nothing_heavy():
    """`articulation --help` must stay fast (issue 15: <= 0.3 s): no numpy, numba, FastAPI,
    pydantic-settings (the service's settings, about 0.5 s)."""
    code = (
        "import sys\nfrom articulation.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('numpy', 'numba', 'fastapi', 'uvicorn', 'sqlite3', "
        "'pydantic', 'pydantic_settings') if m in sys.modules))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=60,
        check=True,
    ).stdout
    assert out.strip().splitlines()[-1] == "[]"


@pytest.mark.slow
def test_vehicle_resync_is_refused_while_a_service_runs_and_moves_the_seq_once_it_stopped(tmp_path):
    """``articulation vehicle resync``: refused in one line while a service holds the data
    directory, recorded with the user's name once it has stopped."""
    from articulation.batches import batch_to_arrow
    from articulation.service.schemas import ARROW_MEDIA_TYPE
    from tests.service.conftest import make_settings, running_server
    from tests.service.factories import make_batch

    s = make_settings(tmp_path / "d")
    with running_server(s) as (base, _, tok):
        for seq in (0, 1, 5):
            r = httpx.post(
                f"{base}/v1/vehicles/bus-1/batches",
                timeout=60,
                content=batch_to_arrow(make_batch("bus-1", seq)),
                headers={**tok.h("ingest"), "content-type": ARROW_MEDIA_TYPE},
            )
            assert r.is_success, r.text
        held = run_cli(
            "vehicle",
            "resync",
            "--data-dir",
            s.data_dir,
            "bus-1",
            "2",
            "--reason",
            "client restarted",
            cwd=tmp_path,
        )
        assert_user_error(held, "POST /v1/vehicles/bus-1/resync")
    assert_user_error(
        run_cli(
            "vehicle",
            "resync",
            "--data-dir",
            s.data_dir,
            "bus-1",
            "-1",
            "--reason",
            "x",
            cwd=tmp_path,
        ),
        "NEXT_SEQ",
        "-1",
    )
    assert_user_error(
        run_cli(
            "vehicle",
            "resync",
            "--data-dir",
            s.data_dir,
            "bus-9",
            "2",
            "--reason",
            "x",
            cwd=tmp_path,
        ),
        "bus-9",
    )
    done = run_cli(
        "vehicle",
        "resync",
        "--data-dir",
        s.data_dir,
        "bus-1",
        "3",
        "--reason",
        "client restarted",
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert (out["previous_last_seq"], out["last_seq"], out["next_seq"]) == (5, 2, 3)
