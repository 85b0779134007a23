"""The live web viewer, served on loopback, rendered by headless Chromium and screenshotted.

Skipped only when ``/usr/bin/chromium`` is missing (CI installs it: ``.ci/run``). To keep the
picture for the docs, set ``ARTICULATION_SCREENSHOT_OUT=docs/img/rerun_live.png`` (optionally
with ``ARTICULATION_SCREENSHOT_SIZE=1600x1000``, ``ARTICULATION_SCREENSHOT_BATCHES=30`` and
``ARTICULATION_SCREENSHOT_TIMEOUT_S=180`` for a loaded machine).

The browser is polled until the viewer shows the data (never a fixed wait: on a loaded machine
the software-rendered viewer takes many times longer to catch up than on an idle one).
"""

from __future__ import annotations

import io
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from articulation.dashboards import live
from tests.dashboards import cdp
from tests.dashboards.conftest import free_port

pytestmark = pytest.mark.skipif(
    not cdp.CHROMIUM.exists(),
    reason="headless screenshot needs /usr/bin/chromium (apt-get install -y chromium)",
)

WIDTH, HEIGHT = (
    int(x) for x in os.environ.get("ARTICULATION_SCREENSHOT_SIZE", "1280x800").split("x")
)
N_BATCHES = int(os.environ.get("ARTICULATION_SCREENSHOT_BATCHES", "15"))
TIMEOUT_S = float(os.environ.get("ARTICULATION_SCREENSHOT_TIMEOUT_S", "150"))
ESTIMATE_CYAN = (80, 210, 255)  # displacement estimate colour of live._DISPLACEMENT_STYLE
OK_GREEN = (40, 180, 70)  # top_view.STATE_COLOURS["ok"]


def near(img: np.ndarray, rgb, tol: int = 14) -> np.ndarray:
    return np.all(np.abs(img[..., :3].astype(int) - np.array(rgb)) <= tol, axis=-1)


def _image(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def _estimate_bands(img: np.ndarray) -> list[int]:
    """Cyan estimate pixels in each of the 4 column bands of the bottom 40 % of the page (the
    blueprint's bottom row is a 4-column grid of member displacement plots)."""
    bottom = img[int(0.55 * HEIGHT) : int(0.97 * HEIGHT)]
    return [int(b.sum()) for b in np.array_split(near(bottom, ESTIMATE_CYAN), 4, axis=1)]


def _shows_data(png: bytes) -> bool:
    img = _image(png)
    return (
        len(np.unique(img.reshape(-1, 3), axis=0)) > 200
        and sum(n > 30 for n in _estimate_bands(img)) >= 1
    )


def _wait_for(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} within {timeout_s} s")
        time.sleep(0.05)


@pytest.mark.slow
def test_live_web_viewer_shows_the_blueprint_with_data(run30):
    updates, healths = (x[:N_BATCHES] for x in run30)
    bridge = live.RerunLive(live.ServeWebViewer(free_port(), free_port()), window_s=30.0)
    feeder = None
    try:
        assert bridge.wait_ready(20.0), "the served viewer did not come up on 127.0.0.1"

        def feed():  # a bus arriving in real time, a batch every 0.1 s
            for u, h in zip(updates, healths, strict=True):
                bridge.submit(u, h)
                time.sleep(0.1)

        feeder = threading.Thread(target=feed, daemon=True)
        feeder.start()
        # The stream is under way before the browser connects (notes 1.10).
        _wait_for(lambda: bridge.counters()["logged"] >= 3, 60.0, "no batch was logged")
        png = cdp.screenshot(
            bridge.viewer_url, width=WIDTH, height=HEIGHT, until=_shows_data, timeout_s=TIMEOUT_S
        )
    finally:
        if feeder is not None:
            feeder.join(30)
        bridge.close()
    out = os.environ.get("ARTICULATION_SCREENSHOT_OUT")
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_bytes(png)
    c = bridge.counters()
    assert (c["logged"], c["dropped"], c["errors"]) == (len(updates), 0, 0)

    img = _image(png)
    assert img.shape == (HEIGHT, WIDTH, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200, "blank or unrendered page"
    # How far the viewer has caught up when the data first shows varies with the machine's
    # load: the estimate's cyan line must be drawn in at least one column band of the grid.
    bands = _estimate_bands(img)
    assert sum(n > 30 for n in bands) >= 1, bands
    # The health colours (top view, joint close-up) come with the health entities, logged once
    # per batch; whether the viewer has drawn them when the shot is taken depends on how far it
    # has caught up on a loaded machine, so they are checked in the .rrd read-back tests
    # (test_live.py), not here.
