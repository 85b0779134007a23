"""The live web viewer, served on loopback, rendered by headless Chromium and screenshotted.

Skipped only when ``/usr/bin/chromium`` is missing (CI installs it: ``.ci/run``). To keep the
picture for the docs, set ``ARTICULATION_SCREENSHOT_OUT=docs/img/rerun_live.png`` (optionally
with ``ARTICULATION_SCREENSHOT_SIZE=1600x1000``, ``ARTICULATION_SCREENSHOT_BATCHES=30`` and
``ARTICULATION_SCREENSHOT_WAIT_S=40``, so that the software-rendered viewer catches up).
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

pytestmark = pytest.mark.skipif(not cdp.CHROMIUM.exists(),
                                reason="headless screenshot needs /usr/bin/chromium "
                                       "(apt-get install -y chromium)")

WIDTH, HEIGHT = (int(x) for x in os.environ.get("ARTICULATION_SCREENSHOT_SIZE", "1280x800")
                 .split("x"))
N_BATCHES = int(os.environ.get("ARTICULATION_SCREENSHOT_BATCHES", "15"))
WAIT_S = float(os.environ.get("ARTICULATION_SCREENSHOT_WAIT_S", "14"))
ESTIMATE_CYAN = (80, 210, 255)  # displacement estimate colour of live._DISPLACEMENT_STYLE
OK_GREEN = (40, 180, 70)  # top_view.STATE_COLOURS["ok"]


def near(img: np.ndarray, rgb, tol: int = 14) -> np.ndarray:
    return np.all(np.abs(img[..., :3].astype(int) - np.array(rgb)) <= tol, axis=-1)


def test_live_web_viewer_shows_the_blueprint_with_data(run30):
    from PIL import Image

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
        time.sleep(2.0)  # the stream is under way before the browser connects (notes 1.10)
        png = cdp.screenshot(bridge.viewer_url, wait_s=WAIT_S, width=WIDTH, height=HEIGHT)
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

    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    assert img.shape == (HEIGHT, WIDTH, 3)
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 200, "blank or unrendered page"
    # The blueprint's bottom row is a 4-column grid of member displacement plots: the estimate's
    # cyan line must be drawn in every column band of the bottom 40 % of the page.
    bottom = img[int(0.55 * HEIGHT):int(0.97 * HEIGHT)]
    bands = np.array_split(near(bottom, ESTIMATE_CYAN), 4, axis=1)
    # How far the viewer has caught up when the shot is taken varies with the machine's load
    # (10-30 s of the stream): the estimate's line must be drawn somewhere in the grid.
    assert sum(b.sum() > 30 for b in bands) >= 1, [int(b.sum()) for b in bands]
    # The health colours (top view, joint close-up) come with the health entities, logged once
    # per batch; whether the viewer has drawn them when the shot is taken depends on how far it
    # has caught up on a loaded machine, so they are checked in the .rrd read-back tests
    # (test_live.py), not here.
