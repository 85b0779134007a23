"""The campaign report's templates: shipped with the package, text escaped, no silent blanks."""

from importlib.resources import files

import jinja2
import pytest

from articulation.dashboards.report import render_report

MANIFEST = {
    "git": {"commit": "abc", "dirty": True},
    "python": "3.11.0",
    "versions": {"numpy": "2.0"},
    "cases": ["k1", "k2"],
    "seeds": [11, 12],
}


def _paper_summary() -> dict:
    return {
        "kind": "paper",
        "findings": {"<b>claim</b>": {"D0 < D1": True}},
        "masa_per_strategy": {
            "empty": {"alg": {"cases": 2, "accomplished": 1, "mean_abs_slip_angle_deg": 0.31142}}
        },
    }


def test_templates_are_package_resources():
    templates = files("articulation.dashboards") / "templates"
    names = {p.name for p in templates.iterdir()}
    assert {
        "report.html.j2",
        "_monitor.html.j2",
        "_paper.html.j2",
        "_reproduce.html.j2",
        "_macros.html.j2",
        "report.css",
    } <= names


def test_text_from_the_campaign_is_escaped(tmp_path):
    page = render_report(
        tmp_path / "r.html",
        title="<script>x</script>",
        description="a & b <i>",
        summary=_paper_summary(),
        manifest=MANIFEST,
    ).read_text()
    assert "<script>" not in page and "&lt;script&gt;x&lt;/script&gt;" in page
    assert "a &amp; b &lt;i&gt;" in page
    assert "<b>&lt;b&gt;claim&lt;/b&gt;</b>" in page  # the finding's name, inside the bold tag
    # the finding's value as JSON, in the spec's key order
    assert "<code>{&#34;D0 &lt; D1&#34;: true}</code>" in page


def test_the_page_shows_the_numbers_and_the_manifest(tmp_path):
    page = render_report(
        tmp_path / "r.html",
        title="t2",
        description="d",
        summary=_paper_summary(),
        manifest=MANIFEST,
    ).read_text()
    assert (
        '<td class="l">empty</td><td class="l">alg</td><td class="">2</td>'
        '<td class="">0.3114</td><td class="">1/2</td>' in page
    )
    assert '<td class="">abc (local changes)</td>' in page
    assert '<td class="">11, 12</td>' in page and '<td class="">2</td></tr>' in page
    assert "<h3>Findings</h3>" in page and page.endswith("</body></html>\n")


def test_a_missing_summary_entry_fails_instead_of_leaving_a_blank(tmp_path):
    summary = _paper_summary()
    del summary["masa_per_strategy"]["empty"]["alg"]["accomplished"]
    with pytest.raises(jinja2.UndefinedError, match="accomplished"):
        render_report(
            tmp_path / "r.html", title="t", description="d", summary=summary, manifest=MANIFEST
        )
