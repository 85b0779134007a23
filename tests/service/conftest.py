"""Fixtures of the service tests: an app with tokens, an in-process uvicorn server, and a
real ``articulation serve`` subprocess on a free loopback port; and the two store backends.

A test runs on both backends, SQLite and PostgreSQL, when it asks for ``store_backend``
(directly, through ``store_target``/``new_store_target``/``store_setting``, or by
``@pytest.mark.usefixtures("store_backend")``): then ``settings`` and everything built on it
use that backend. The PostgreSQL runs share one throwaway cluster (``postgres``, started once
per session by :mod:`tests.postgres`), each test with fresh schemas. Without PostgreSQL
installed those runs fail, naming what is missing, unless ``ARTICULATION_TEST_NO_POSTGRES=1``
skips them (CI installs PostgreSQL and never sets it)."""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

os.environ.setdefault("CI", "1")  # also keeps Rerun analytics off

from fastapi.testclient import TestClient  # noqa: E402

from articulation.service import Settings, create_app  # noqa: E402
from articulation.service.auth import create_token  # noqa: E402
from articulation.service.store import Store  # noqa: E402
from tests.postgres import NO_POSTGRES_ENV, Cluster, find_binaries  # noqa: E402

VEHICLES = ("bus-1", "bus-2")
REPO = Path(__file__).resolve().parents[2]


@dataclass
class Tokens:
    """Plain tokens of one store: an ingest token for bus-1 only, read, maintain."""

    ingest: str
    ingest_bus2: str
    read: str
    maintain: str

    @staticmethod
    def create(store: Store) -> Tokens:
        return Tokens(
            create_token(store, "ingest", "ingest-bus-1", ["bus-1"]),
            create_token(store, "ingest", "ingest-bus-2", ["bus-2"]),
            create_token(store, "read", "reader"),
            create_token(store, "maintain", "alice"),
        )

    def h(self, role: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {getattr(self, role)}"}


def make_settings(data_dir: Path, **kw) -> Settings:
    return Settings(data_dir=data_dir, vehicles=VEHICLES, sqlite_synchronous="NORMAL", **kw)


@pytest.fixture(scope="session")
def postgres():
    """The session's throwaway PostgreSQL cluster (:class:`tests.postgres.Cluster`)."""
    if os.environ.get(NO_POSTGRES_ENV) == "1":
        pytest.skip(f"{NO_POSTGRES_ENV}=1: the PostgreSQL backend is not tested")
    bin_dir = find_binaries()
    if bin_dir is None:
        pytest.fail(
            "PostgreSQL is not installed (no initdb on PATH or under /usr/lib/postgresql/*/bin): "
            f"apt-get install postgresql, or set {NO_POSTGRES_ENV}=1 to skip its tests"
        )
    cluster = Cluster(bin_dir)
    try:
        yield cluster.start()
    finally:
        cluster.stop()


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgresql)])
def store_backend(request) -> str:
    """The store backend a test runs on: each test asking for it runs on both."""
    return request.param


@pytest.fixture
def new_store_target(store_backend, tmp_path, request):
    """A function giving a fresh, empty store of the test's backend at each call: an SQLite
    file of its own, or a PostgreSQL URL of a schema of its own."""
    if store_backend == "postgresql":
        return request.getfixturevalue("postgres").new_store_url
    n = itertools.count()
    return lambda: tmp_path / f"store-{next(n)}" / "articulation.sqlite3"


@pytest.fixture
def store_target(new_store_target):
    """A fresh store of the test's backend (what :class:`Store` opens)."""
    return new_store_target()


@pytest.fixture
def store_setting(store_backend, request) -> str | None:
    """``Settings.store`` of the test's backend: None (the SQLite file in the data directory)
    or the URL of a fresh PostgreSQL schema."""
    if store_backend == "postgresql":
        return request.getfixturevalue("postgres").new_store_url()
    return None


@pytest.fixture
def settings(tmp_path, request) -> Settings:
    """Settings of a data directory of the test's own, on the test's backend if it asked for
    one (SQLite otherwise)."""
    store = None
    if "store_backend" in request.fixturenames:
        store = request.getfixturevalue("store_setting")
    return make_settings(tmp_path / "data", store=store)


@pytest.fixture
def service(settings):
    """(TestClient, app, Tokens) with the lifespan running."""
    app = create_app(settings)
    with TestClient(app) as client:
        yield client, app, Tokens.create(app.state.store)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run_uvicorn(app, settings: Settings):
    import uvicorn

    from articulation.service.server import uvicorn_config

    # The service's own server options (timeouts, limits), on a free loopback port.
    server = uvicorn.Server(uvicorn_config(app, settings, host="127.0.0.1", port=0))
    th = threading.Thread(target=server.run, daemon=True)
    th.start()
    deadline = time.monotonic() + 90  # start-up warms the monitor: slow on a loaded machine
    while not server.started:
        if not th.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("uvicorn did not start")
        time.sleep(0.01)
    return server, th, server.servers[0].sockets[0].getsockname()[1]


@contextlib.contextmanager
def running_server(settings, **app_kw):
    """An in-process uvicorn server on a free loopback port: (base_url, app, Tokens);
    ``app_kw`` go to :func:`create_app` (e.g. ``monitor_class``)."""
    app = create_app(settings, **app_kw)
    server, th, port = _run_uvicorn(app, settings)
    try:
        yield f"http://127.0.0.1:{port}", app, Tokens.create(app.state.store)
    finally:
        server.should_exit = True
        th.join(10)


@pytest.fixture
def live_server(settings):
    with running_server(settings) as s:
        yield s


class ServerProcess:
    """``python -m articulation.cli serve`` in its own process group, on a free port."""

    def __init__(
        self,
        data_dir: Path,
        vehicles=VEHICLES,
        extra_env: dict | None = None,
        extra_args: tuple[str, ...] = (),
        store: str | None = None,
    ):
        self.data_dir = Path(data_dir)
        self.extra_args = tuple(extra_args) + (("--store", store) if store else ())
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.env = {
            **os.environ,
            "ARTICULATION_VEHICLES": ",".join(vehicles),
            "ARTICULATION_SQLITE_SYNCHRONOUS": "NORMAL",
            **(extra_env or {}),
        }
        self.proc: subprocess.Popen | None = None
        self.log_path = self.data_dir.parent / f"server-{self.port}.log"
        self._log = None

    def start(self, timeout_s: float = 60.0) -> ServerProcess:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._log = open(self.log_path, "ab")  # noqa: SIM115 - closed in stop()/kill()
        self.proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "articulation.cli",
                "serve",
                "--host",
                "127.0.0.1",
                "--port",
                str(self.port),
                "--data-dir",
                str(self.data_dir),
                *self.extra_args,
            ],
            cwd=REPO,
            env=self.env,
            stdout=self._log,
            stderr=self._log,
            start_new_session=True,
        )
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self._close_pipes()
                raise RuntimeError(f"server exited: {self.log_path.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/readyz", timeout=1.0).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.05)
        self.kill()
        raise RuntimeError("server did not become ready")

    def kill(self) -> None:
        """SIGKILL the whole process group (a crash, no shutdown code runs)."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(10)
        self._close_pipes()

    def stop(self) -> None:
        """SIGTERM (graceful), then SIGKILL if it does not exit within 10 s."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.kill()
        self._close_pipes()

    def _close_pipes(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


@pytest.fixture
def server_process(tmp_path):
    """Factory of :class:`ServerProcess` objects sharing one data dir; all stopped at the end."""
    started: list[ServerProcess] = []

    def make(**kw) -> ServerProcess:
        sp = ServerProcess(tmp_path / "data", **kw)
        started.append(sp)
        return sp

    yield make
    for sp in started:
        sp.stop()


def tokens_for(data_dir: Path, store_url: str | None = None) -> Tokens:
    """Create the standard tokens in the store a server process will use (the SQLite file in
    ``data_dir``, or the PostgreSQL store ``store_url``)."""
    store = Store(store_url or Path(data_dir) / "articulation.sqlite3", synchronous="NORMAL")
    try:
        return Tokens.create(store)
    finally:
        store.close()


def quick_config():
    """The monitor's defaults with a short teach-in and short alarm delays, so wear alarms
    (warning, action, stop; the latter two latching) fire within a minute of synthetic data."""
    from articulation.signal import health as hl
    from articulation.signal.monitor import MonitorConfig

    return MonitorConfig(
        baseline=hl.BaselinePolicy(n_samples=20, min_samples=10),
        wear_on_delay_s=2.0,
        wear_off_delay_s=2.0,
    )


def quick_monitor_class():
    from articulation.signal.monitor import VehicleMonitor

    class QuickMonitor(VehicleMonitor):
        """The real VehicleMonitor, configured by :func:`quick_config`."""

        def __init__(self, vehicle_id, layout=None, config=None):
            super().__init__(vehicle_id, layout, config or quick_config())

    return QuickMonitor


@pytest.fixture
def quick_service(settings):
    """Like ``service`` but with :func:`quick_config` monitors."""
    app = create_app(settings, monitor_class=quick_monitor_class())
    with TestClient(app) as client:
        yield client, app, Tokens.create(app.state.store)


def fingerprint(app, vehicle_id: str) -> dict:
    """Everything stored or held for a vehicle, for 'nothing changed' comparisons."""
    import math

    from articulation.checkpoint import dumps

    store = app.state.store
    return {
        "totals": store.totals(),
        "vehicle": store.vehicle(vehicle_id),
        "checkpoint": store.checkpoint(vehicle_id),
        "health": store.latest_health(vehicle_id),
        "angle": store.latest_angle(vehicle_id),
        "journal": store.journal(vehicle_id, 0, 10**6),
        "batches": store.batches(vehicle_id, 0, 10**6),
        "gaps": store.gaps(vehicle_id),
        "indicators": store.indicator_names(vehicle_id),
        "snapshots": len(store.health_snapshots(vehicle_id, -math.inf, math.inf, 10**6)),
        "monitor": dumps(app.state.fleet.slot(vehicle_id).monitor.state_dict()),
    }
