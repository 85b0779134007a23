"""Issue 12, item 10: ``/docs`` and ``/redoc`` render with no internet (a depot is often offline).

Headless Chromium (the DevTools helper of ``tests/dashboards/cdp.py``) opens the pages of a real
server on loopback with every other host unresolvable, records every request the page makes,
and waits until the DOM shows the operation list. Skipped only when ``/usr/bin/chromium`` is
missing (``.ci/run`` installs it). To keep the Swagger UI picture for the docs, set
``ARTICULATION_DOCS_SCREENSHOT_OUT=docs/img/service-docs-offline.png``.
"""

from __future__ import annotations

import base64
import os
import time
from pathlib import Path

import pytest

from tests.dashboards import cdp
from tests.service.conftest import make_settings, running_server

pytestmark = [
    pytest.mark.slow,  # a browser: make test only
    pytest.mark.skipif(
        not cdp.CHROMIUM.exists(), reason="needs /usr/bin/chromium (apt-get install -y chromium)"
    ),
]

# Nothing but loopback resolves, and no QUIC, sync, component or background fetches.
OFFLINE_FLAGS = [
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
    "--disable-gpu",
    "--disable-quic",
    "--disable-sync",
    "--no-first-run",
]
REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
TIMEOUT_S = float(os.environ.get("ARTICULATION_SCREENSHOT_TIMEOUT_S", "120"))


def open_offline(url: str, js_ready: str, *, width: int = 1280, height: int = 900):
    """Open ``url``; poll ``js_ready`` (a JS expression) until it is truthy or TIMEOUT_S passes.
    Returns (value of js_ready, PNG, URLs the page requested)."""
    with cdp.browser_page(width, height, OFFLINE_FLAGS) as (dt, s):
        dt.call("Network.enable", session=s)
        dt.call("Page.navigate", session=s, url=url)
        deadline = time.monotonic() + TIMEOUT_S
        value = None
        while time.monotonic() < deadline:
            r = dt.call("Runtime.evaluate", session=s, expression=js_ready, returnByValue=True)
            value = r.get("result", {}).get("value")
            if value:
                break
            dt.call(
                "Runtime.evaluate",
                session=s,
                awaitPromise=True,
                returnByValue=True,
                expression="new Promise(r => setTimeout(r, 250))",
            )  # browser-side pace
        png = base64.b64decode(dt.call("Page.captureScreenshot", session=s, format="png")["data"])
        urls = [
            e["params"]["request"]["url"]
            for e in dt.events
            if e.get("method") == "Network.requestWillBeSent"
        ]
        return value, png, urls


@pytest.fixture(scope="module")
def docs_server(tmp_path_factory):
    with running_server(make_settings(tmp_path_factory.mktemp("docs"))) as s:
        yield s


def test_swagger_ui_renders_the_operations_offline(docs_server, tmp_path):
    base, app, tok = docs_server
    ready = (
        "(() => { const t = document.querySelector('.swagger-ui .info .title');"
        " const ops = [...document.querySelectorAll('.opblock-summary-path')]"
        "   .map(e => e.getAttribute('data-path'));"
        " return t && ops.length ? {title: t.innerText, ops} : null; })()"
    )
    value, png, urls = open_offline(f"{base}/docs", ready, height=1700)
    out = Path(os.environ.get("ARTICULATION_DOCS_SCREENSHOT_OUT", tmp_path / "docs.png"))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(png)
    assert value, f"Swagger UI did not render within {TIMEOUT_S} s; requests: {urls}"
    assert value["title"].startswith("articulation service")
    assert "/v1/vehicles/{vehicle_id}/health" in value["ops"]
    assert "/v1/vehicles/{vehicle_id}/alarms/{alarm_id}/shelve" in value["ops"]
    assert all(u.startswith(base) for u in urls), [u for u in urls if not u.startswith(base)]
    assert f"{base}/docs-assets/swagger-ui-bundle.js" in urls


def test_redoc_renders_offline(docs_server):
    base, app, tok = docs_server
    ready = (
        "document.querySelector('.menu-content') && "
        "document.body.innerText.includes('Health of every component')"
    )
    value, png, urls = open_offline(f"{base}/redoc", ready)
    assert value, f"ReDoc did not render within {TIMEOUT_S} s; requests: {urls}"
    # ReDoc's "API docs by Redocly" sidebar logo is always fetched from its CDN (no option
    # turns it off); offline it is a missing decoration, the page is whole. Nothing else may
    # leave the host.
    local = (base, "data:", f"blob:{base}")
    off_host = [u for u in urls if not u.startswith(local)]
    assert off_host in ([], [REDOC_LOGO]), off_host
