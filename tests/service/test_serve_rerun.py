"""`articulation serve --rerun-save`: a real server process writes the live view's recordings."""

import os
import signal
import subprocess
import sys
import time

import httpx
import pytest

from articulation.batches import batch_to_arrow
from articulation.service.auth import create_token
from articulation.service.schemas import ARROW_MEDIA_TYPE
from articulation.service.store import Store
from tests.service.conftest import REPO, free_port
from tests.service.factories import make_batch

# a served process with the Rerun bridge: make test only
pytestmark = pytest.mark.slow


def test_serve_with_the_rerun_bridge_saves_a_recording_per_vehicle(tmp_path):
    data, rrd = tmp_path / "data", tmp_path / "rrd"
    data.mkdir()
    store = Store(data / "articulation.sqlite3")
    token = create_token(store, "ingest", "t", ["bus-1"])
    store.close()
    port = free_port()
    env = {**os.environ, "ARTICULATION_VEHICLES": "bus-1", "CI": "1"}
    log = open(tmp_path / "server.log", "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "articulation.cli",
            "serve",
            "--port",
            str(port),
            "--data-dir",
            str(data),
            "--rerun-save",
            str(rrd),
        ],
        cwd=REPO,
        env=env,
        stdout=log,
        stderr=log,
        start_new_session=True,
    )
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            try:
                if httpx.get(url + "/readyz", timeout=1).status_code == 200:
                    break
            except httpx.TransportError:
                time.sleep(0.1)
        else:
            raise AssertionError(
                "articulation serve was not ready within 60 s: "
                f"{(tmp_path / 'server.log').read_text()[-2000:]}"
            )
        headers = {"Authorization": f"Bearer {token}", "Content-Type": ARROW_MEDIA_TYPE}
        for seq in range(3):
            r = httpx.post(
                f"{url}/v1/vehicles/bus-1/batches",
                headers=headers,
                timeout=30,
                content=batch_to_arrow(make_batch("bus-1", seq, t0_s=float(seq))),
            )
            assert r.status_code < 300, r.text
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(30)
        log.close()
    files = list(rrd.glob("*.rrd"))
    assert len(files) == 1 and "bus-1" in files[0].name
    assert files[0].stat().st_size > 10_000
