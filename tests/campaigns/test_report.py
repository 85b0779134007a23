"""The campaign report in headless Chromium: every embedded plot decodes to a real image."""

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")

_CHECK = """<script>
window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const ok = imgs.filter(i => i.complete && i.naturalWidth > 0 && i.naturalHeight > 0);
  const pre = document.createElement('pre');
  pre.id = 'img-check';
  pre.textContent = JSON.stringify({total: imgs.length, ok: ok.length,
    sizes: imgs.map(i => [i.alt, i.naturalWidth, i.naturalHeight])});
  document.body.appendChild(pre);
});
</script>"""
# a negative control: an image whose data is not a PNG must be reported as not rendered
_BROKEN = '<img alt="broken on purpose" src="data:image/png;base64,bm90IGEgcG5n">'


def _rendered(html_path: Path, tmp: Path) -> dict:
    page = tmp / "checked.html"
    page.write_text(html_path.read_text().replace("</body>", _BROKEN + _CHECK + "</body>"))
    r = subprocess.run(
        [
            str(CHROMIUM),
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--no-first-run",
            f"--user-data-dir={tmp / 'profile'}",
            "--virtual-time-budget=15000",
            "--dump-dom",
            page.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    m = re.search(r'<pre id="img-check">(.*?)</pre>', r.stdout, re.S)
    assert m, f"no check result in the DOM; stderr: {r.stderr[-1500:]}"
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


@pytest.mark.slow
@pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason="Debian's chromium is not installed at /usr/bin/chromium (.ci/run installs it)",
)
def test_report_plots_render_in_chromium(smoke_reference, tmp_path):
    d, _ = smoke_reference
    shutil.copy(d / "report.html", tmp_path / "report.html")
    res = _rendered(tmp_path / "report.html", tmp_path)
    real = [s for s in res["sizes"] if s[0] != "broken on purpose"]
    # heatmap, time to detect, ROC, confusion matrix, and at least one example trace
    assert len(real) >= 5, res
    assert all(w > 100 and h > 100 for _, w, h in real), res
    # the control image failed and only it: the check can tell a broken plot
    assert res["total"] == len(real) + 1 and res["ok"] == len(real), res
