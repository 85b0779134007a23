"""Progress of campaigns and of reproduce: plain lines off a terminal, a redrawn bar on one."""

import io

from articulation.campaigns import paper
from articulation.campaigns.progress import progress_bar


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


class _Clock:
    """A stand-in for tqdm's clock, set by the test."""

    t = 0.0

    def __call__(self) -> float:
        return self.t


def test_off_a_terminal_each_line_is_whole_and_lines_are_throttled(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr("tqdm.std.time", clock)
    log = io.StringIO()
    bar = progress_bar(40, log, desc="[c]", every_s=10.0)
    for i in range(40):
        clock.t = i + 1.0  # a case a second
        bar.set_postfix_str(f"{i} sim h/h", refresh=False)
        bar.update()
    bar.close()
    text = log.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert lines[0].startswith("[c] 0/40 cases (0 %)")
    assert lines[-1].startswith("[c] 40/40 cases (100 %)") and lines[-1].endswith("39 sim h/h")
    # the start, one line per 10 s, the end (tqdm's redraw on close is not repeated)
    assert [line.split(",")[0] for line in lines] == [
        "[c] 0/40 cases (0 %)",
        "[c] 10/40 cases (25 %)",
        "[c] 20/40 cases (50 %)",
        "[c] 30/40 cases (75 %)",
        "[c] 40/40 cases (100 %)",
    ], lines


def test_a_resumed_campaign_prints_its_count_once():
    log = io.StringIO()
    with progress_bar(6, log, desc="[smoke]", initial=6):
        pass
    assert log.getvalue().count("\n") == 1 and "6/6 cases (100 %)" in log.getvalue()


def test_on_a_terminal_the_bar_is_redrawn_in_place():
    tty = _Tty()
    with progress_bar(3, tty, desc="[c]") as bar:
        for _ in range(3):
            bar.update()
    text = tty.getvalue()
    assert text.count("\r") >= 2 and text.count("\n") == 1 and "3/3" in text


def test_no_stream_writes_nothing():
    bar = progress_bar(3, None, desc="[c]")
    bar.update(3)
    bar.close()
    assert bar.disable


def test_reproduce_reports_every_case_on_its_stream(monkeypatch, tmp_path):
    keys = paper.all_cases()[:3]
    monkeypatch.setattr(paper, "all_cases", lambda: keys)
    monkeypatch.setattr(paper, "run_case", lambda k, literal=False: {"strategy": k.strategy})
    monkeypatch.setattr(paper, "findings", lambda rows: {})
    monkeypatch.setattr(paper, "markdown_table", lambda rows, found: "")
    monkeypatch.setattr("articulation.dashboards.figures.fig7_bars", lambda rows, stem: [])
    log = io.StringIO()
    out = paper.reproduce(tmp_path, workers=1, progress_stream=log)
    assert [r["strategy"] for r in out["cases"]] == [k.strategy for k in keys]  # in order
    lines = log.getvalue().splitlines()
    assert lines[0].startswith("[reproduce] 0/3 cases")
    assert lines[-1].startswith("[reproduce] 3/3 cases (100 %)")
    # silent by default
    assert paper.reproduce(tmp_path, workers=1)["cases"]
