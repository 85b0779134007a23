"""The fault-campaign report: one self-contained HTML file with embedded plots (issue 6).

Input is plain data -- the campaign's ``summary.json`` content, its manifest, and a few
pre-selected example cases -- so this module depends on nothing above ``dashboards`` (the
architecture's dependency direction: campaigns import dashboards, not the reverse). Plots are
drawn with matplotlib (Agg) and embedded as base64 PNG ``<img>`` tags; the page has no external
resource, so it can be mailed or archived as one file.

Sections: headline figures; detection heatmap (fault type x severity, rate and Wilson interval);
time-to-detect distributions (s and km); false alarms per 1000 operating hours with the hours
simulated; ROC curves of the threshold sweep (the failure modes in each score named, with the
AUC of each failure mode alone); isolation confusion matrix; estimation errors (displacement vs
truth, fused angle vs truth); alarm KPIs; remaining-useful-life alpha-lambda (per fault type
and per failure mode); example traces of detections with the truth overlaid; the Fig. 7-style
slip-angle bars for the paper's matrix (paper section 3); the manifest. Nothing in the page
depends on wall-clock time, so
the same stored results always give the same file.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["figure_base64", "render_report"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,sans-serif;margin:2em auto;max-width:1150px;
color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:0.6em 0;font-size:0.8em}
td,th{border:1px solid #ccc;padding:3px 7px;text-align:right}th{background:#f2f2f2}
td.l,th.l{text-align:left}.note{color:#555;font-size:0.9em}
img{max-width:100%;height:auto;display:block;margin:0.6em 0}
.kpi{display:inline-block;margin:0 1.6em 0.8em 0}.kpi b{font-size:1.4em;display:block}
code{background:#f4f4f4;padding:0 3px}
"""


def figure_base64(fig) -> str:
    """A matplotlib figure as a base64 PNG (no metadata, so the bytes are reproducible)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})
    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(b64: str, alt: str) -> str:
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _fmt(x, spec: str = ".3g", none: str = "–") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int | float):
        return format(x, spec)
    return html.escape(str(x))


def _table(headers: list[str], rows: list[list], left: int = 1) -> str:
    h = "".join(f'<th class="{"l" if i < left else ""}">{html.escape(c)}</th>'
                for i, c in enumerate(headers))
    body = "".join("<tr>" + "".join(f'<td class="{"l" if i < left else ""}">{c}</td>'
                                    for i, c in enumerate(r)) + "</tr>" for r in rows)
    return f"<table><tr>{h}</tr>{body}</table>"


# ------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------

def _kinds_and_columns(det: list[dict]):
    kinds: list[str] = []
    for g in det:
        if g["row"] not in kinds:
            kinds.append(g["row"])
    per_kind = {k: [g for g in det if g["row"] == k] for k in kinds}
    return kinds, per_kind, max((len(v) for v in per_kind.values()), default=0)


def detection_heatmap(det: list[dict]):
    """Detection rate per fault type (rows) and severity (columns, in the spec's order)."""
    kinds, per_kind, n_col = _kinds_and_columns(det)
    grid = np.full((len(kinds), max(n_col, 1)), np.nan)
    fig, ax = plt.subplots(figsize=(min(5 + 2.1 * n_col, 15), 0.55 * len(kinds) + 1.8))
    for i, k in enumerate(kinds):
        for j, g in enumerate(per_kind[k]):
            grid[i, j] = g["class_rate"]
    im = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
    for i, k in enumerate(kinds):
        for j, g in enumerate(per_kind[k]):
            lo, hi = g["class_ci"]
            ax.text(j, i, f"{g['severity_label']}\n{100 * g['class_rate']:.0f}% "
                          f"[{100 * lo:.0f}-{100 * hi:.0f}] n={g['n']}",
                    ha="center", va="center", fontsize=6.5)
    ax.set_yticks(range(len(kinds)))
    ax.set_yticklabels(kinds, fontsize=8)
    ax.set_xticks(range(grid.shape[1]))
    ax.set_xticklabels([f"severity {j + 1}" for j in range(grid.shape[1])], fontsize=8)
    ax.set_title("Detection rate: an alarm of the fault's own class after onset (95 % Wilson "
                 "interval, n cases)", fontsize=10)
    fig.colorbar(im, ax=ax, fraction=0.03, label="detection rate")
    fig.tight_layout()
    return fig


def ttd_figure(det: list[dict]):
    """Time-to-detect distributions (alarm of the fault's own class) of every group with
    detections, in s; the median distance in km on the label."""
    groups = [g for g in det if g["ttd_class_s"]]
    fig, ax = plt.subplots(figsize=(11, 0.32 * max(len(groups), 3) + 1.5))
    if not groups:
        ax.text(0.5, 0.5, "no detections", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
        return fig
    for i, g in enumerate(groups):
        t = np.asarray(g["ttd_class_s"], dtype=float)
        # deterministic spread of the points around the row (no random jitter)
        y = i + 0.25 * (np.arange(t.size) % 5 - 2) / 2
        ax.plot(t, y, "o", ms=3.5, alpha=0.7, color="#1f77b4")
        ax.plot([g["ttd_class_median_s"]] * 2, [i - 0.35, i + 0.35], color="k", lw=2)
        if g["ttd_class_p95_s"] is not None:
            ax.plot([g["ttd_class_p95_s"]] * 2, [i - 0.3, i + 0.3], color="#d62728", lw=1.5)
    ax.set_yticks(range(len(groups)))
    ax.set_yticklabels([f"{g['row']} {g['severity_label']} "
                        f"(median {_fmt(g['ttd_class_median_km'], '.2f')} km)" for g in groups],
                       fontsize=7)
    ax.set_xscale("symlog", linthresh=10)
    ax.set_xlabel("time to detect after onset [s] (alarm of the fault's class; black: median, "
                  "red: p95)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    return fig


def _modes_label(c: dict) -> str:
    """The failure modes a ROC curve's score is taken over (``wear + play``); empty for a
    summary of the single-indicator scoring."""
    return " + ".join(c.get("failure_modes") or [])


def roc_figure(roc: dict):
    """ROC curves of the threshold sweep, one per member fault type, labelled with the
    failure modes its score is the largest margin of."""
    fig, ax = plt.subplots(figsize=(6.5, 5))
    ax.plot([0, 1], [0, 1], ":", color="grey")
    for kind, c in roc.get("curves", {}).items():
        if c["fpr"][0] is None:
            continue
        modes = _modes_label(c)
        ax.plot([1.0, *c["fpr"], 0.0], [1.0, *c["tpr"], 0.0], "-o", ms=2.5,
                label=f"{kind}{f' [{modes}]' if modes else ''} (AUC {_fmt(c['auc'], '.2f')}, "
                      f"{c['n_pos']}+/{c['n_neg']}-)")
    ax.set_xlabel("false positive rate (nominal runs)")
    ax.set_ylabel("true positive rate")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_title("ROC: threshold sweep on the sustained indicator margin")
    if ax.get_legend_handles_labels()[1]:
        ax.legend(fontsize=7, loc="lower right")
    else:
        ax.text(0.5, 0.5, "no member fault reached the warning limit\nor no nominal runs",
                ha="center", va="center", transform=ax.transAxes)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def confusion_figure(conf: dict):
    """Isolation confusion matrix (row-normalised colours, counts written)."""
    m = np.asarray(conf["matrix"], dtype=float)
    classes = conf["classes"]
    norm = m / np.maximum(m.sum(axis=1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    for i in range(m.shape[0]):
        for j in range(m.shape[1]):
            if m[i, j]:
                ax.text(j, i, f"{int(m[i, j])}", ha="center", va="center",
                        color="white" if norm[i, j] > 0.6 else "black", fontsize=9)
    ax.set_xticks(range(len(classes)))
    ax.set_xticklabels(classes, rotation=30, fontsize=8)
    ax.set_yticks(range(len(classes)))
    ax.set_yticklabels(classes, fontsize=8)
    ax.set_xlabel("isolated as (first alarm after onset)")
    ax.set_ylabel("true fault class")
    ax.set_title("Isolation confusion matrix")
    fig.tight_layout()
    return fig


def example_figure(ex: dict):
    """An example case: indicator (valid windows and 10-s medians) with the true band
    amplitude, the monitor's thresholds, the onset and the alarms; severity on a second axis."""
    tr = ex["trace"]
    fig, ax = plt.subplots(figsize=(10, 3.6))
    t = np.asarray(tr["t_s"], dtype=float)
    ind = np.array([np.nan if v is None else v for v in tr["indicator_m"]], dtype=float)
    tru = np.array([np.nan if v is None else v for v in tr["truth_m"]], dtype=float)
    ax.plot(tr["valid_t_s"], np.asarray(tr["valid_m"]) * 1e6, ".", ms=3, color="#9ecae1",
            label="indicator, valid windows")
    ax.plot(t, ind * 1e6, "-", color="#1f77b4", lw=1.5, label="indicator, 10-s median")
    ax.plot(t, tru * 1e6, "-", color="k", lw=1.0, label="truth: band amplitude")
    for name, colour in (("warning", "#e6ab02"), ("action", "#d95f02"), ("stop", "#a50f15")):
        v = (ex.get("limits") or {}).get(name)
        if v is not None:
            ax.axhline(v * 1e6, color=colour, ls="--", lw=1, label=f"{name} threshold")
    if ex.get("onset_s") is not None:
        ax.axvline(ex["onset_s"], color="grey", ls=":", label="fault onset")
    for i, a in enumerate(ex.get("other_alarms", [])[:40]):
        ax.axvline(a["t_s"], color="#bbbbbb", lw=0.6, label="other alarms" if i == 0 else None)
    for i, a in enumerate(ex.get("alarms", [])[:12]):
        ax.axvline(a["t_s"], color="#d62728", lw=1.0, alpha=0.9,
                   label=f"{a['alarm_id']}" if i == 0 else None)
    ax.set_xlabel("case time [s]")
    ax.set_ylabel(f"{ex['member']} displacement [µm]")
    if tr.get("severity") is not None:
        ax2 = ax.twinx()
        ax2.plot(t, np.asarray(tr["severity"], dtype=float) * ex.get("severity_scale", 1.0),
                 color="#7570b3", lw=1, alpha=0.8)
        ax2.set_ylabel(f"true severity [{ex.get('severity_unit', '')}]", color="#7570b3")
    ax.set_title(ex["title"], fontsize=9)
    ax.legend(fontsize=6.5, loc="upper left", ncol=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def angle_figure(ex: dict):
    """Fused angle against the true angle and the primary sensor around a sensor-fault onset."""
    tr = ex["onset_trace"]
    fig, ax = plt.subplots(figsize=(10, 3.2))
    deg = 180.0 / math.pi
    t = np.asarray(tr["t_s"], dtype=float)
    prim = np.array([np.nan if v is None else v for v in tr["primary_rad"]], dtype=float)
    ax.plot(t, np.asarray(tr["truth_rad"]) * deg, "k-", lw=1.2, label="truth")
    ax.plot(t, prim * deg, "-", color="#e6550d", lw=1, alpha=0.8, label="primary sensor")
    ax.plot(t, np.asarray(tr["fused_rad"]) * deg, "-", color="#3182bd", lw=1.5, label="fused")
    if ex.get("onset_s") is not None:
        ax.axvline(ex["onset_s"], color="grey", ls=":", label="fault onset")
    for i, a in enumerate(ex.get("alarms", [])[:12]):
        if t.size and t[0] <= a["t_s"] <= t[-1]:
            ax.axvline(a["t_s"], color="#d62728", lw=0.8, label="alarm" if i == 0 else None)
    ax.set_xlabel("case time [s]")
    ax.set_ylabel("articulation angle [deg]")
    ax.set_title(ex["title"], fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def slip_bars_base64(rows: list[dict]) -> str:
    """The Fig. 7-style bars of :func:`articulation.dashboards.figures.fig7_bars`, as base64."""
    from articulation.dashboards.figures import fig7_bars

    with tempfile.TemporaryDirectory() as d:
        png = [p for p in fig7_bars(rows, Path(d) / "fig7") if p.suffix == ".png"][0]
        return base64.b64encode(png.read_bytes()).decode("ascii")


# ------------------------------------------------------------------------------------------
# The page
# ------------------------------------------------------------------------------------------

def _roc_table(roc: dict) -> str:
    """Per fault type: the failure modes in its score, the AUC of the combined score and of
    each failure mode alone, and which mode gave the positives their score."""
    rows = []
    for kind, c in roc.get("curves", {}).items():
        per = c.get("by_failure_mode") or {}
        led = c.get("positives_scored_by") or {}
        rows.append([html.escape(kind), html.escape(c.get("member_kind", "")),
                     html.escape(_modes_label(c)), _fmt(c["auc"], ".3f"),
                     html.escape("; ".join(f"{m}: {_fmt(d['auc'], '.3f')}"
                                           for m, d in per.items())),
                     html.escape(", ".join(f"{m}: {n}" for m, n in led.items())),
                     f"{c['n_pos']}/{c['n_neg']}"])
    if not rows:
        return ""
    return _table(["fault", "member kind", "failure modes in the score", "AUC",
                   "AUC of each failure mode alone", "positives scored by",
                   "positives/negatives"], rows, left=3)


def _monitor_sections(summary: dict, examples: list[dict]) -> list[str]:
    out = []
    fa = summary["false_alarms"]
    det = summary["detection"]
    n_det = sum(g["detected_as_class"] for g in det)
    n_fault = sum(g["n"] for g in det)
    ci = fa["ci"] or [None, None]
    out.append(
        f'<div class="kpi"><b>{summary["n_cases"]}</b>cases ({summary["n_errors"]} failed)</div>'
        f'<div class="kpi"><b>{_fmt(summary["simulated_hours"], ".1f")} h</b>simulated driving'
        f'</div><div class="kpi"><b>{n_det}/{n_fault}</b>fault runs detected by an alarm of '
        f'their own class</div>'
        f'<div class="kpi"><b>{_fmt(fa["per_1000h"], ".3g")}</b>false alarms / 1000 h '
        f'(95 % CI {_fmt(ci[0], ".3g")}–{_fmt(ci[1], ".3g")};'
        f' {_fmt(fa["nominal_hours"], ".2f")} nominal hours)</div>'
        f'<div class="kpi"><b>{len(summary.get("seeds", []))}</b>vehicle seeds</div>')
    out.append("<h2>Detection per fault type and severity</h2>")
    out.append(_img(figure_base64(detection_heatmap(det)), "detection heatmap"))
    rows = [[html.escape(g["row"]), html.escape(g["severity_label"]),
             _fmt(g["true_level"]), html.escape(", ".join(g["targets"])), str(g["n"]),
             f"{g['detected_as_class']} ({100 * g['class_rate']:.0f} %)",
             f"{100 * g['class_ci'][0]:.0f}–{100 * g['class_ci'][1]:.0f} %",
             _fmt(g["ttd_class_median_s"], ".0f"), _fmt(g["ttd_class_p95_s"], ".0f"),
             _fmt(g["ttd_class_median_km"], ".2f"), _fmt(g["ttd_class_p95_km"], ".2f"),
             f"{g['detected']} ({100 * g['rate']:.0f} %)", _fmt(g["ttd_median_s"], ".0f"),
             _fmt(g["isolation_rate"], ".0%")] for g in det]
    out.append(_table(["fault", "severity", "true level", "targets", "n",
                       "detected (own class)", "Wilson 95 %", "ttd median s", "ttd p95 s",
                       "ttd median km", "ttd p95 km", "any alarm after onset",
                       "its ttd median s", "first alarm of the own class"], rows, left=4))
    out.append('<p class="note">Detected (own class): an alarm of the fault\'s isolation class '
               '(bearing, metalastik, mount, bumper, valve, sensor) annunciated after the onset. '
               '"Any alarm after onset" also counts alarms of other classes, false ones '
               'included; the last column is the share of those whose first alarm had the '
               'right class (the confusion matrix below).</p>')
    out.append("<h2>Time to detect</h2>")
    out.append(_img(figure_base64(ttd_figure(det)), "time to detect distributions"))
    out.append("<h2>False alarms (nominal runs)</h2>")
    bc = fa["by_class"]
    pre = fa.get("pre_onset") or {}
    out.append(_table(["quantity", "value"], [
        ["nominal runs", str(fa["nominal_runs"])],
        ["nominal operating hours", _fmt(fa["nominal_hours"], ".2f")],
        ["false alarms (annunciated activations)", str(fa["false_alarms"])],
        ["per 1000 operating hours", _fmt(fa["per_1000h"], ".4g")],
        ["95 % interval (exact Poisson)",
         " – ".join(_fmt(x, ".4g") for x in (fa["ci"] or []))],
        ["by class", html.escape(", ".join(f"{k}: {v}" for k, v in bc.items()))],
        ["before onset in fault runs: hours / alarms / per 1000 h",
         f"{_fmt(fa['pre_onset_hours'], '.2f')} / {_fmt(pre.get('false_alarms'))} / "
         f"{_fmt(pre.get('per_1000h'), '.4g')}"]]))
    out.append("<h2>ROC (threshold sweep)</h2>")
    out.append(f'<p class="note">{html.escape(summary["roc"]["note"])}; running median over '
               f'{summary["roc"]["window"]} windows.</p>')
    out.append(_img(figure_base64(roc_figure(summary["roc"])), "ROC curves"))
    out.append(_roc_table(summary["roc"]))
    out.append("<h2>Isolation</h2>")
    out.append(f'<p class="note">{html.escape(summary["confusion"]["note"])}.</p>')
    out.append(_img(figure_base64(confusion_figure(summary["confusion"])), "confusion matrix"))
    out.append("<h2>Estimation errors against the truth</h2>")
    de = summary["displacement_error"]
    out.append(_table(["member", "cases", "valid windows compared", "median relative error",
                       "median |relative error|", "max p95 |relative error|"],
                      [[m, str(d["cases"]), str(d["windows"]),
                        _fmt(d["median_of_case_median_rel"], "+.1%"),
                        _fmt(d["median_of_case_median_abs_rel"], ".1%"),
                        _fmt(d["max_of_case_p95_abs_rel"], ".1%")] for m, d in de.items()]))
    out.append('<p class="note">Displacement indicator (x = a/ω², paper eq 29) against the band '
               'amplitude of the true relative displacement over the same 2-s windows; per-case '
               'medians, then their median over cases.</p>')
    ae = summary["angle_error"]
    out.append(_table(["runs", "cases", "median RMS deg", "p95 RMS deg", "max |error| deg",
                       "median p95 |error| deg", "median share within 2σ"],
                      [[k.replace("_", " "), str(v.get("cases", 0)),
                        _fmt(v.get("median_rms_deg"), ".3f"), _fmt(v.get("p95_rms_deg"), ".3f"),
                        _fmt(v.get("max_abs_deg"), ".2f"),
                        _fmt(v.get("median_p95_abs_deg"), ".3f"),
                        _fmt(v.get("median_coverage_2sigma"), ".1%")] for k, v in ae.items()]))
    out.append("<h2>Alarm KPIs</h2>")
    kp = summary["alarm_kpis"]
    keys = ["runs", "runs_with_chattering", "chattering_alarms", "flood_intervals",
            "flood_fraction", "peak_per_10min", "mean_rate_per_hour", "stale_alarms"]
    out.append(_table(["runs", *keys], [[k, *[_fmt(v.get(q)) for q in keys]]
                                        for k, v in kp.items() if v]))
    out.append('<p class="note">Chattering: ≥ 3 activations of one alarm within 60 s; flood: '
               'more than 10 annunciated alarms in a 10-min interval (EEMUA 191 / ISA-18.2).</p>')
    out.append("<h2>Remaining useful life (α-λ)</h2>")
    rul = summary["rul"]
    rrows = []

    def lam_text(d):
        return html.escape("; ".join(f"λ={k}: {v['passed']}/{v['evaluated']}"
                                     for k, v in d["lambda"].items()))

    for kind, d in rul["by_kind"].items():
        first = ", ".join(f"{m}: {n}" for m, n in (d.get("first_mode") or {}).items())
        rrows.append([html.escape(kind), "first to predict" + (f" ({first})" if first else ""),
                      str(d["cases"]), str(d["with_prediction"]), lam_text(d)])
        for mode, dm in (d.get("by_failure_mode") or {}).items():
            rrows.append([html.escape(kind), html.escape(mode), str(dm["cases"]),
                          str(dm["with_prediction"]), lam_text(dm)])
    out.append(_table(["fault", "failure mode", "growing-wear cases", "with an RUL prediction",
                       f"passed α={rul['alpha']}, β={rul['beta']}"], rrows, left=2) if rrows
               else "<p>No growing-wear cases.</p>")
    out.append(f'<p class="note">{html.escape(rul["note"])}.</p>')
    out.append("<h2>Baselines taught in</h2>")
    out.append(_table(["member", "share of cases with a learnt baseline"],
                      [[m, _fmt(v, ".0%")] for m, v in summary["teach_in"].items()]))
    if examples:
        out.append("<h2>Example traces</h2>")
        for ex in examples:
            if ex.get("kind") == "angle":
                out.append(_img(figure_base64(angle_figure(ex)), ex["title"]))
            else:
                out.append(_img(figure_base64(example_figure(ex)), ex["title"]))
    return out


def _paper_sections(summary: dict, rows: list[dict]) -> list[str]:
    out = ["<h2>Mean absolute slip angle per strategy (paper section 3, Fig. 7)</h2>"]
    if rows:
        out.append(_img(slip_bars_base64(rows), "Fig. 7-style slip angle bars"))
    trs = []
    for load, d in summary["masa_per_strategy"].items():
        for s, v in d.items():
            trs.append([load, s, str(v["cases"]), _fmt(v["mean_abs_slip_angle_deg"], ".4f"),
                        f"{v['accomplished']}/{v['cases']}"])
    out.append(_table(["load", "strategy", "cases", "mean |slip angle| deg", "accomplished"],
                      trs, left=2))
    if summary.get("findings"):
        out.append("<h3>Findings</h3><ul>" + "".join(
            f"<li><b>{html.escape(k)}</b>: <code>{html.escape(json.dumps(v))}</code></li>"
            for k, v in summary["findings"].items()) + "</ul>")
    return out


def render_report(path: str | Path, *, title: str, description: str, summary: dict,
                  manifest: dict, examples: list[dict] | None = None,
                  paper_rows: list[dict] | None = None) -> Path:
    """Write the campaign report.

    Parameters
    ----------
    path : str or Path
        Output HTML file.
    title, description : str
        Campaign name and description.
    summary : dict
        The campaign summary (``summary.json``).
    manifest : dict
        The manifest; its versions and git commit are shown, its timings are not (the page
        stays identical for identical results).
    examples : list of dict, optional
        Example cases for the trace plots (keys ``kind`` = "member" | "angle", ``title``,
        ``member``, ``trace``/``onset_trace``, ``limits``, ``onset_s``, ``alarms``,
        ``severity_scale``, ``severity_unit``).
    paper_rows : list of dict, optional
        Rows of a Table 2 campaign for the slip-angle bars.

    Returns
    -------
    Path
    """
    parts = [f"<h1>Fault campaign <code>{html.escape(title)}</code></h1>",
             f"<p>{html.escape(description)}</p>"]
    if summary["kind"] == "paper":
        parts += _paper_sections(summary, paper_rows or [])
    else:
        parts += _monitor_sections(summary, examples or [])
    parts.append("<h2>Reproduce</h2>")
    git = manifest.get("git") or {}
    vers = manifest.get("versions", {})
    parts.append(_table(["item", "value"], [
        ["git commit", html.escape(f"{git.get('commit', 'n/a')}"
                                   f"{' (local changes)' if git.get('dirty') else ''}")],
        ["python", html.escape(str(manifest.get("python")))],
        *[[html.escape(k), html.escape(str(v))] for k, v in vers.items()],
        ["cases", str(len(manifest.get("cases", [])))],
        ["seeds", html.escape(", ".join(str(s) for s in manifest.get("seeds", [])))]]))
    parts.append('<p class="note">The spec, every case key and the versions are in '
                 '<code>manifest.json</code>; per-case results in <code>cases/</code>, '
                 'a row per case in <code>cases.csv</code>.</p>')
    page = ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<title>Fault campaign {html.escape(title)}</title><style>{_CSS}</style></head>"
            "<body>\n" + "\n".join(parts) + "\n</body></html>\n")
    p = Path(path)
    p.write_text(page, encoding="utf-8")
    return p
