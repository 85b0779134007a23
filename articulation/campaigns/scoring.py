"""Scoring a campaign against the simulator's truth (issue 6; condition-monitoring note
section (b) "detection and prognostics conventions" and design point 10).

Pure functions first (each checked against hand-computed cases in the tests):

* :func:`wilson_interval` -- the Wilson score interval of a detection rate;
* :func:`poisson_interval` -- the exact (Garwood) interval of an event count, for false alarms
  per 1000 operating hours;
* :func:`confusion_matrix` -- isolation over :data:`~articulation.campaigns.outcome.CLASSES`;
* :func:`roc_points` -- true/false positive rates of a threshold sweep, with the trapezoid AUC;
* :func:`quantile_mass` and :func:`alpha_lambda` -- the alpha-lambda accuracy of a remaining
  useful life given as quantiles (ProgPy ``alpha_lambda`` semantics: at the prediction time
  ``t_lambda`` at least ``beta`` of the RUL distribution lies within ``+-alpha`` of the true RUL);
* :func:`first_detection` -- the first counted alarm at or after the onset.

:func:`score_monitor_campaign` and :func:`score_paper_campaign` combine them into the campaign's
``summary.json``; :func:`case_rows` gives ``cases.csv``.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Collection, Iterable, Sequence
from typing import TYPE_CHECKING, cast

import numpy as np
from scipy import stats

from articulation.batches import TIME_TOLERANCE_S
from articulation.campaigns.outcome import (
    CLASSES,
    fault_class,
    member_kind,
    snapshot_failure_modes,
)
from articulation.campaigns.spec import COMBINED_SEP
from articulation.errors import DataError, ParameterError
from articulation.jsondata import json_ready
from articulation.layout import wear_failure_mode

if TYPE_CHECKING:
    from articulation.campaigns.spec import CampaignSpec

__all__ = [
    "alpha_lambda",
    "case_rows",
    "confusion_matrix",
    "case_margins",
    "counted_alarms",
    "first_detection",
    "kind_score",
    "mode_order",
    "mode_suffix",
    "poisson_interval",
    "quantile_mass",
    "roc_points",
    "score_monitor_campaign",
    "score_paper_campaign",
    "true_level",
    "wilson_interval",
]

_S_PER_H = 3600.0


# ------------------------------------------------------------------------------------------
# Pure statistics
# ------------------------------------------------------------------------------------------


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a proportion ``k / n``.

    ``(p + z²/2n ± z·sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)`` with ``z`` the two-sided normal
    quantile of ``confidence``. Unlike the Wald interval it stays inside [0, 1] and is not
    degenerate at k = 0 or k = n, which small campaigns hit all the time.

    Parameters
    ----------
    k, n : int
        Successes and trials, 0 <= k <= n, n >= 1.
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound, dimensionless.
    """
    if not (
        isinstance(k, int | np.integer)
        and isinstance(n, int | np.integer)
        and 0 <= k <= n
        and n >= 1
    ):
        raise ParameterError(f"need integers 0 <= k <= n and n >= 1, were k={k!r}, n={n!r}")
    if not 0 < confidence < 1:
        raise ParameterError(f"confidence must lie in (0, 1), was {confidence!r}")
    z = float(stats.norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the bounds at k = 0 and k = n are exactly 0 and 1 (rounding would leave a hair off)
    lo = 0.0 if k == 0 else min(p, max(0.0, centre - half))
    hi = 1.0 if k == n else max(p, min(1.0, centre + half))
    return lo, hi


def poisson_interval(k: int, exposure: float, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Garwood) interval of a Poisson rate ``k / exposure``.

    Bounds ``chi2(a/2, 2k)/2`` and ``chi2(1 - a/2, 2k + 2)/2`` divided by the exposure, with
    ``a = 1 - confidence``; the lower bound is 0 for k = 0.

    Parameters
    ----------
    k : int
        Events observed (>= 0).
    exposure : float
        Exposure in the rate's unit of time (> 0), e.g. thousands of operating hours.
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (float, float)
        Rate bounds, events per unit of exposure.
    """
    if not (isinstance(k, int | np.integer) and k >= 0):
        raise ParameterError(f"k must be an integer >= 0, was {k!r}")
    if not (math.isfinite(exposure) and exposure > 0):
        raise ParameterError(f"exposure must be positive, was {exposure!r}")
    a = 1 - confidence
    lo = 0.0 if k == 0 else float(stats.chi2.ppf(a / 2, 2 * k)) / 2
    hi = float(stats.chi2.ppf(1 - a / 2, 2 * k + 2)) / 2
    return lo / exposure, hi / exposure


def confusion_matrix(
    true_labels: Sequence[str], predicted_labels: Sequence[str], classes: Sequence[str] = CLASSES
) -> np.ndarray:
    """Counts ``M[i, j]`` of cases of true class ``classes[i]`` isolated as ``classes[j]``.

    Parameters
    ----------
    true_labels, predicted_labels : sequence of str, same length
    classes : sequence of str

    Returns
    -------
    numpy.ndarray of int, shape (len(classes), len(classes))
    """
    true_labels, predicted_labels = list(true_labels), list(predicted_labels)
    if len(true_labels) != len(predicted_labels):
        raise ParameterError(
            f"need as many predictions as truths, had {len(predicted_labels)} "
            f"and {len(true_labels)}"
        )
    index = {c: i for i, c in enumerate(classes)}
    m = np.zeros((len(classes), len(classes)), dtype=int)
    for t, p in zip(true_labels, predicted_labels, strict=True):
        if t not in index or p not in index:
            raise ParameterError(f"labels must be among {tuple(classes)}, had {t!r} -> {p!r}")
        m[index[t], index[p]] += 1
    return m


def roc_points(
    scores_pos: Iterable[float], scores_neg: Iterable[float], thresholds: Iterable[float]
) -> dict:
    """ROC of a threshold sweep: a case is flagged at threshold ``th`` when its score >= th.

    Parameters
    ----------
    scores_pos, scores_neg : sequence of float
        Scores of the faulty (positive) and nominal (negative) cases; ``-inf`` never flags.
    thresholds : sequence of float
        Increasing thresholds.

    Returns
    -------
    dict
        ``thresholds``, ``tpr`` and ``fpr`` (lists, one per threshold), ``auc`` (trapezoid over
        the points plus the corners (0, 0) and (1, 1); None without positives or negatives),
        ``n_pos`` and ``n_neg``.
    """
    pos = np.asarray(list(scores_pos), dtype=float)
    neg = np.asarray(list(scores_neg), dtype=float)
    th = np.asarray(list(thresholds), dtype=float)
    tpr = [float(np.mean(pos >= t)) if pos.size else None for t in th]
    fpr = [float(np.mean(neg >= t)) if neg.size else None for t in th]
    auc = None
    if pos.size and neg.size:
        # both lists hold numbers here (None only without positives or negatives)
        x = np.concatenate(([1.0], cast(list[float], fpr), [0.0]))[::-1]
        y = np.concatenate(([1.0], cast(list[float], tpr), [0.0]))[::-1]
        auc = float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2))
    return {
        "thresholds": th.tolist(),
        "tpr": tpr,
        "fpr": fpr,
        "auc": auc,
        "n_pos": int(pos.size),
        "n_neg": int(neg.size),
    }


def quantile_mass(quantiles: dict, lo: float, hi: float) -> float:
    """Probability mass in [lo, hi] of a distribution known by a few quantiles.

    The CDF is taken piecewise linear through the points (value, probability) and flat outside
    the outermost ones, so the tails beyond them never count as inside: a lower bound on the
    mass when [lo, hi] reaches past the outer quantiles.

    Parameters
    ----------
    quantiles : dict of float to float
        Probability (0..1) -> value, e.g. ``{0.05: p5, 0.5: p50, 0.95: p95}``; values must not
        decrease with the probability.
    lo, hi : float
        Interval, the values' unit, lo <= hi.

    Returns
    -------
    float
    """
    p = np.array(sorted(quantiles), dtype=float)
    v = np.array([quantiles[k] for k in sorted(quantiles)], dtype=float)
    if p.size < 2 or np.any(np.diff(v) < 0) or not np.all(np.isfinite(v)):
        raise ParameterError(f"need >= 2 finite, non-decreasing quantiles, had {quantiles!r}")
    if hi < lo:
        raise ParameterError(f"need lo <= hi, were {lo}, {hi}")
    f = np.interp([lo, hi], v, p)
    return float(f[1] - f[0])


def alpha_lambda(
    rul_true_s: float, quantiles_s: dict, alpha: float = 0.2, beta: float = 0.5
) -> tuple[bool, float]:
    """alpha-lambda test of one prediction (Saxena et al.; ProgPy ``alpha_lambda``).

    Parameters
    ----------
    rul_true_s : float
        True remaining useful life at the prediction time, s (> 0).
    quantiles_s : dict of float to float
        Predicted RUL quantiles, probability -> s.
    alpha : float
        Half-width of the accuracy cone relative to the true RUL.
    beta : float
        Required probability mass inside the cone.

    Returns
    -------
    (bool, float)
        Whether the prediction passes, and the mass inside ``[(1-alpha), (1+alpha)] x RUL``.
    """
    if not (math.isfinite(rul_true_s) and rul_true_s > 0):
        raise ParameterError(f"rul_true_s must be positive, was {rul_true_s!r}")
    mass = quantile_mass(quantiles_s, (1 - alpha) * rul_true_s, (1 + alpha) * rul_true_s)
    return mass >= beta, mass


def first_detection(alarms: list[dict], onset_s: float, levels: Collection[str]) -> dict | None:
    """The first counted alarm at or after ``onset_s`` (s, case time): any non-wear alarm, or a
    wear alarm of one of ``levels``."""
    for a in alarms:
        if a["t_s"] >= onset_s - TIME_TOLERANCE_S and (a["level"] is None or a["level"] in levels):
            return a
    return None


def counted_alarms(
    alarms: list[dict], levels: Collection[str], t0: float = -math.inf, t1: float = math.inf
) -> list[dict]:
    """The counted alarms (any non-wear alarm, or a wear alarm of ``levels``) annunciated in
    ``[t0, t1)``, s of case time."""
    return [
        a
        for a in alarms
        if t0 - TIME_TOLERANCE_S <= a["t_s"] < t1 and (a["level"] is None or a["level"] in levels)
    ]


def _pct(values, q):
    return float(np.percentile(values, q)) if len(values) else None


def _odometer_km(out: dict, t_s: float) -> float:
    o = out["odometer"]
    return float(np.interp(t_s, o["t_s"], o["km"]))


# ------------------------------------------------------------------------------------------
# True wear level of a case
# ------------------------------------------------------------------------------------------


def true_level(case) -> str | None:
    """Highest wear-limit level the case's true wear reaches by its end: ``below``,
    ``warning``, ``action`` or ``stop`` (None for non-member faults and nominal runs; a
    combined case: its member fault's)."""
    from articulation.simulator.joint_mechanics import (
        WearLimits,
        default_member_parameters,
        wear_quantity,
    )

    if getattr(case, "combined", False):  # the level of its member fault, if it has one
        f = next((g for g in case.fault_objects() if g.kind.is_mechanical), None)
    else:
        f = case.fault_object() if hasattr(case, "fault_object") else None
    if f is None or not f.kind.is_mechanical:
        return None
    params = default_member_parameters(f.target)
    q = float(wear_quantity(params, f.severity_at(case.duration_s - 1e-6)))
    lim = cast(WearLimits, params.wear_limits)  # wear_quantity has refused a member without
    tol = 1e-9 * max(1.0, lim.stop)
    for name in ("stop", "action", "warning"):
        if q >= getattr(lim, name) - tol:
            return name
    return "below"


# ------------------------------------------------------------------------------------------
# Monitor campaigns
# ------------------------------------------------------------------------------------------


def mode_suffix(failure_mode: str, member: str) -> str:
    """The failure mode's name without its member (``mount_left.lost_motion`` ->
    ``lost_motion``), which is what failure modes of one member kind share."""
    head = f"{member}."
    return failure_mode[len(head) :] if failure_mode.startswith(head) else failure_mode


def mode_order(suffix: str) -> tuple[bool, str]:
    """Sort key of failure-mode suffixes: the band displacement (``wear``) every member has
    first, the others by name. Records are stored with sorted keys, so dict order is not the
    monitor's; this fixed order makes ties and listings the same from memory and from disk."""
    return (suffix != "wear", suffix)


def case_margins(out: dict) -> dict[str, dict[str, dict]]:
    """``member -> failure mode -> margin entry`` of a case result.

    A result stores ``margins[member][failure_mode]`` (:meth:`outcome._CaseCollector.margins`).
    Records of the single-indicator collector stored ``margins[member]`` with ``pre`` / ``post``
    of the band displacement directly; they read as that one failure mode, ``<member>.wear``,
    so their scores are what they were. Anything else raises :class:`DataError`.
    """
    res: dict[str, dict[str, dict]] = {}
    for m, d in out["margins"].items():
        if isinstance(d, dict) and "pre" in d and "post" in d:
            res[m] = {wear_failure_mode(m): d}
        elif isinstance(d, dict) and all(
            isinstance(e, dict) and "pre" in e and "post" in e for e in d.values()
        ):
            res[m] = d
        else:
            raise DataError(
                f"margins of {m!r} are neither per failure mode nor a single "
                f"pre/post entry: {sorted(d) if isinstance(d, dict) else d!r}"
            )
    return res


def kind_score(
    margins: dict[str, dict[str, dict]],
    phase: str,
    window: int,
    kind: str,
    modes: Collection[str] | None = None,
) -> tuple[float, str | None]:
    """Score of a case for the ROC of one member kind, and the failure mode that gave it.

    The score is the largest sustained margin (running median of ``window`` valid windows over
    the failure mode's own warning threshold, dimensionless) over every member of ``kind`` and
    every failure mode of those members (only those whose :func:`mode_suffix` is in ``modes``,
    when given). The same function scores positives and negatives, so a fault on
    ``mount_left`` and a nominal run are both read over both mounts.

    Parameters
    ----------
    margins : dict
        :func:`case_margins` of a case.
    phase : {"pre", "post"}
        Before or after the onset.
    window : int
        Running-median length, windows (one of ``outcome.MARGIN_WINDOWS``).
    kind : str
        Member kind (``bearing``, ``metalastik``, ``mount``, ``bumper``).
    modes : collection of str, optional
        Failure-mode suffixes to consider (default all).

    Returns
    -------
    (float, str or None)
        The score (``-inf`` when no margin exists) and the suffix of its failure mode.
    """
    best, which = -math.inf, None
    for m in sorted(margins):
        if member_kind(m) != kind:
            continue
        fms = margins[m]
        for fm in sorted(fms, key=lambda f: mode_order(mode_suffix(f, m))):
            suffix = mode_suffix(fm, m)
            if modes is not None and suffix not in modes:
                continue
            v = fms[fm][phase].get(str(window))
            if v is not None and v > best:  # a tie keeps the earlier mode (mode_order)
                best, which = v, suffix
    return best, which


def _kind_modes(margin_sets, kind: str) -> list[str]:
    """Failure-mode suffixes of the members of ``kind`` over some cases (:func:`mode_order`)."""
    seen = {
        mode_suffix(fm, m)
        for mg in margin_sets
        for m, fms in mg.items()
        if member_kind(m) == kind
        for fm in fms
    }
    return sorted(seen, key=mode_order)


def _sweep_scores(pos_m, neg_m, window: int, kind: str, modes=None):
    """(score, failure mode) of each positive after its onset, and the score of each negative
    over its whole run (the larger of before and after the nominal 'onset')."""
    pos = [kind_score(mg, "post", window, kind, modes) for mg in pos_m]
    neg = [
        max(
            kind_score(mg, "pre", window, kind, modes)[0],
            kind_score(mg, "post", window, kind, modes)[0],
        )
        for mg in neg_m
    ]
    return pos, neg


def _roc_curves(faulty, nominal, opt) -> OrderedDict:
    """ROC per member fault kind (see :func:`score_monitor_campaign`)."""
    w = opt.roc_window
    neg_m = [case_margins(o) for _, o in nominal]
    roc = OrderedDict()
    for kind in OrderedDict.fromkeys(c.fault_kind for c, _ in faulty):
        pos_m = [
            case_margins(o)
            for c, o in faulty
            if c.fault_kind == kind and true_level(c) in ("warning", "action", "stop")
        ]
        if not pos_m:
            continue
        mk = fault_class(kind)
        modes = _kind_modes(pos_m + neg_m, mk)
        pos, neg = _sweep_scores(pos_m, neg_m, w, mk)
        curve = roc_points([p for p, _ in pos], neg, opt.roc_thresholds)
        led = OrderedDict((md, 0) for md in modes)
        for _, which in pos:
            if which is not None:
                led[which] += 1
        curve |= {
            "member_kind": mk,
            "failure_modes": modes,
            # which failure mode gave each positive its score
            "positives_scored_by": dict(led),
            "by_failure_mode": {},
        }
        for md in modes:
            p1, n1 = _sweep_scores(pos_m, neg_m, w, mk, {md})
            curve["by_failure_mode"][md] = roc_points([p for p, _ in p1], n1, opt.roc_thresholds)
        roc[kind] = curve
    return roc


def score_monitor_campaign(spec: CampaignSpec, records: list[dict]) -> dict:
    """``summary.json`` of a monitor campaign.

    Parameters
    ----------
    spec : CampaignSpec
    records : list of dict
        Stored records (``case``, ``result``, ``status``) of every case, in spec order; errored
        cases are counted and left out of the scores.

    Returns
    -------
    dict
        See ``docs/campaigns.md`` ("What the summary holds").
    """
    from articulation.campaigns.outcome import MARGIN_WINDOWS
    from articulation.campaigns.spec import case_from_dict

    opt = spec.scoring
    if opt.roc_window not in MARGIN_WINDOWS:
        raise ParameterError(
            f"scoring.roc_window must be one of {MARGIN_WINDOWS}, was {opt.roc_window}"
        )
    levels = set(opt.detect_levels)
    ok = [r for r in records if r["status"] == "ok"]
    cases = [case_from_dict(r["case"]) for r in ok]
    nominal = [(c, r["result"]) for c, r in zip(cases, ok, strict=True) if c.nominal]
    faulty = [(c, r["result"]) for c, r in zip(cases, ok, strict=True) if not c.nominal]
    # the detection table, the confusion matrix, the ROC and the RUL are of one fault per case;
    # combined cases (two at once) are scored by articulation.campaigns.evaluation
    single = [(c, o) for c, o in faulty if not getattr(c, "combined", False)]

    # false alarms
    nom_hours = sum(o["operating_s"] for _, o in nominal) / _S_PER_H
    nom_alarms = [a for _, o in nominal for a in counted_alarms(o["alarms"], levels)]
    by_class = OrderedDict((k, 0) for k in CLASSES[1:])
    for a in nom_alarms:
        by_class[a["class"]] += 1
    pre_hours = sum(o["onset_s"] for _, o in faulty) / _S_PER_H
    pre_alarms = [
        a for _, o in faulty for a in counted_alarms(o["alarms"], levels, t1=o["onset_s"])
    ]
    summary: dict = {
        "campaign": spec.name,
        "kind": spec.kind,
        "n_cases": len(records),
        "n_errors": len(records) - len(ok),
        "simulated_hours": sum(o["operating_s"] for _, o in nominal + faulty) / _S_PER_H,
        "seeds": list(spec.seeds),
        "false_alarms": {
            "nominal_runs": len(nominal),
            "nominal_hours": nom_hours,
            **_far(len(nom_alarms), nom_hours, opt.confidence),
            "by_class": dict(by_class),
            "pre_onset_hours": pre_hours,
            "pre_onset": _far(len(pre_alarms), pre_hours, opt.confidence) if pre_hours else None,
        },
    }

    # detection per fault kind and severity
    groups: OrderedDict = OrderedDict()
    true_lbl, pred_lbl = [], []
    for c, o in single:
        # sensor faults on different channels are different faults; members left / right alike
        row = f"{c.fault_kind}:{c.target}" if c.fault_kind.startswith("sensor_") else c.fault_kind
        g = groups.setdefault(
            (row, c.severity_label),
            {
                "row": row,
                "fault_kind": c.fault_kind,
                "class": fault_class(c.fault_kind),
                "severity_label": c.severity_label,
                "true_level": true_level(c),
                "targets": [],
                "n": 0,
                "detected": 0,
                "correct_class": 0,
                "ttd_s": [],
                "ttd_km": [],
                "detected_as_class": 0,
                "ttd_class_s": [],
                "ttd_class_km": [],
            },
        )
        if c.target not in g["targets"]:
            g["targets"].append(c.target)
        g["n"] += 1
        d = first_detection(o["alarms"], o["onset_s"], levels)
        pred = "none" if d is None else d["class"]
        true_lbl.append(o["true_class"])
        pred_lbl.append(pred)
        if d is not None:
            g["detected"] += 1
            g["correct_class"] += int(pred == o["true_class"])
            g["ttd_s"].append(d["t_s"] - o["onset_s"])
            g["ttd_km"].append(_odometer_km(o, d["t_s"]) - _odometer_km(o, o["onset_s"]))
        dc = next(
            (
                a
                for a in counted_alarms(o["alarms"], levels, t0=o["onset_s"])
                if a["class"] == o["true_class"]
            ),
            None,
        )
        if dc is not None:
            g["detected_as_class"] += 1
            g["ttd_class_s"].append(dc["t_s"] - o["onset_s"])
            g["ttd_class_km"].append(_odometer_km(o, dc["t_s"]) - _odometer_km(o, o["onset_s"]))
    for _, o in nominal:
        d = first_detection(o["alarms"], 0.0, levels)
        true_lbl.append("none")
        pred_lbl.append("none" if d is None else d["class"])
    det = []
    for g in groups.values():
        lo, hi = wilson_interval(g["detected"], g["n"], opt.confidence)
        clo, chi = wilson_interval(g["detected_as_class"], g["n"], opt.confidence)
        det.append(
            {k: v for k, v in g.items() if k not in ("ttd_km", "ttd_class_km")}
            | {
                # any counted alarm after onset (false alarms of other classes count too)
                "rate": g["detected"] / g["n"],
                "ci": [lo, hi],
                "isolation_rate": g["correct_class"] / g["detected"] if g["detected"] else None,
                "ttd_median_s": _pct(g["ttd_s"], 50),
                "ttd_p95_s": _pct(g["ttd_s"], 95),
                "ttd_median_km": _pct(g["ttd_km"], 50),
                "ttd_p95_km": _pct(g["ttd_km"], 95),
                # an alarm of the fault's own class after onset: the detection that matters when
                # other alarms fire falsely
                "class_rate": g["detected_as_class"] / g["n"],
                "class_ci": [clo, chi],
                "ttd_class_median_s": _pct(g["ttd_class_s"], 50),
                "ttd_class_p95_s": _pct(g["ttd_class_s"], 95),
                "ttd_class_median_km": _pct(g["ttd_class_km"], 50),
                "ttd_class_p95_km": _pct(g["ttd_class_km"], 95),
            }
        )
    summary["detection"] = det
    cm = confusion_matrix(true_lbl, pred_lbl)
    summary["confusion"] = {
        "classes": list(CLASSES),
        "matrix": cm.tolist(),
        "note": "rows: true class; columns: class of the first counted "
        "alarm after onset (none: no alarm)",
    }

    # ROC per member fault kind: positives reach at least the warning limit by the end
    summary["roc"] = {
        "window": opt.roc_window,
        "curves": _roc_curves(single, nominal, opt),
        "note": "score of a case: the largest sustained margin (running median "
        "of valid indicator windows over that failure mode's own warning "
        "threshold) over every failure mode of every member of the "
        "faulted member kind (e.g. wear and lost_motion of both mounts), "
        "after the onset for positives, before or after for negatives; "
        "positives: member faults at or beyond the warning limit; "
        "negatives: nominal runs, scored over the same failure modes; "
        "by_failure_mode: the same sweep on one failure mode alone",
    }

    summary["displacement_error"] = _displacement_errors([o for _, o in nominal + faulty])
    summary["angle_error"] = _angle_errors(nominal, faulty)
    summary["alarm_kpis"] = {
        "nominal": _kpi_totals([o for _, o in nominal]),
        "all": _kpi_totals([o for _, o in nominal + faulty]),
    }
    summary["rul"] = _rul_scores(single, opt)
    summary["teach_in"] = _teach_in([o for _, o in nominal + faulty])
    return summary


def _far(k: int, hours: float, confidence: float) -> dict:
    if hours <= 0:
        return {"false_alarms": k, "per_1000h": None, "ci": None}
    lo, hi = poisson_interval(k, hours / 1000.0, confidence)
    return {"false_alarms": k, "per_1000h": k / hours * 1000.0, "ci": [lo, hi]}


def _displacement_errors(outs: list[dict]) -> dict:
    res = {}
    members = outs[0]["displacement_error"].keys() if outs else ()
    for m in members:
        rows = [o["displacement_error"][m] for o in outs if o["displacement_error"][m]["n"]]
        n = sum(r["n"] for r in rows)
        res[m] = {
            "cases": len(rows),
            "windows": n,
            "median_of_case_median_rel": _pct([r["median_rel"] for r in rows], 50),
            "median_of_case_median_abs_rel": _pct([r["median_abs_rel"] for r in rows], 50),
            "max_of_case_p95_abs_rel": max((r["p95_abs_rel"] for r in rows), default=None),
        }
    return res


def _angle_errors(nominal, faulty) -> dict:
    def agg(outs):
        rows = [o["angle_error"] for o in outs if o["angle_error"]["n"]]
        deg = 180.0 / math.pi
        return {
            "cases": len(rows),
            "median_rms_deg": _pct([r["rms_rad"] * deg for r in rows], 50),
            "p95_rms_deg": _pct([r["rms_rad"] * deg for r in rows], 95),
            "max_abs_deg": max((r["max_abs_rad"] * deg for r in rows), default=None),
            "median_p95_abs_deg": _pct([r["p95_abs_rad"] * deg for r in rows], 50),
            "median_coverage_2sigma": _pct([r["coverage_2sigma"] for r in rows], 50),
        }

    def on_angle(c) -> bool:  # a combined case's target names both faults' targets
        return any(t.startswith(("angle.", "imu")) for t in c.target.split(COMBINED_SEP))

    angle = [o for c, o in faulty if on_angle(c)]
    other = [o for c, o in faulty if not on_angle(c)]
    return {
        "nominal": agg([o for _, o in nominal]),
        "faults_not_on_angle_sensors": agg(other),
        "faults_on_angle_or_imu_sensors": agg(angle),
    }


def _kpi_totals(outs: list[dict]) -> dict:
    if not outs:
        return {}
    ks = [o["kpis"] for o in outs]
    n_int = sum(k["n_intervals"] for k in ks)
    return {
        "runs": len(ks),
        "runs_with_chattering": sum(1 for k in ks if k["chattering"]),
        "chattering_alarms": sum(len(k["chattering"]) for k in ks),
        "flood_intervals": sum(k["n_flood_intervals"] for k in ks),
        "flood_fraction": sum(k["n_flood_intervals"] for k in ks) / n_int,
        "peak_per_10min": max(k["peak_per_10min"] for k in ks),
        "mean_rate_per_hour": float(np.mean([k["rate_per_hour"] for k in ks])),
        "stale_alarms": sum(len(k["stale"]) for k in ks),
    }


def _rul_predictions(out: dict, member: str) -> OrderedDict:
    """Per failure mode of ``member`` (suffix, :func:`mode_order`): the snapshots at or after
    the onset with a complete RUL (p5, p50, p95, h), as (case time s, rul_h)."""
    preds: dict[str, list] = {}
    for s in out["snapshots"]:
        for fm, d in snapshot_failure_modes(s["members"][member], member).items():
            lst = preds.setdefault(mode_suffix(fm, member), [])
            r = d.get("rul_h")
            if (
                s["t_s"] >= out["onset_s"]
                and r
                and all(r.get(q) is not None for q in ("p5", "p50", "p95"))
            ):
                lst.append((s["t_s"], r))
    return OrderedDict((md, preds[md]) for md in sorted(preds, key=mode_order))


def _alpha_lambda_at(preds: list, eol_s: float, opt) -> dict[str, bool | None]:
    """alpha-lambda of one failure mode's predictions (time-ordered (t s, rul_h)) at each
    lambda: t_lambda = t_p + lambda (EOL - t_p) from its first prediction t_p; the prediction
    scored is the first snapshot at or after t_lambda (None: none before the end of life)."""
    t_p = preds[0][0]
    res: dict[str, bool | None] = {}
    for lam in opt.lambdas:
        t_lam = t_p + lam * (eol_s - t_p)
        later = [(t, r) for t, r in preds if t >= t_lam - TIME_TOLERANCE_S]
        if not later or later[0][0] >= eol_s:
            res[str(lam)] = None
            continue
        t, r = later[0]
        q = {0.05: r["p5"] * _S_PER_H, 0.5: r["p50"] * _S_PER_H, 0.95: r["p95"] * _S_PER_H}
        res[str(lam)] = alpha_lambda(eol_s - t, q, opt.alpha, opt.beta)[0]
    return res


def _rul_tally(opt) -> dict:
    return {
        "cases": 0,
        "with_prediction": 0,
        "lambda": {str(lam): {"evaluated": 0, "passed": 0} for lam in opt.lambdas},
    }


def _rul_count(tally: dict, verdicts: dict[str, bool | None] | None) -> None:
    tally["cases"] += 1
    if verdicts is None:
        return
    tally["with_prediction"] += 1
    for lam, ok in verdicts.items():
        if ok is not None:
            tally["lambda"][lam]["evaluated"] += 1
            tally["lambda"][lam]["passed"] += int(ok)


def _rul_scores(faulty, opt) -> dict:
    """alpha-lambda of the faulted member's RUL for growing member faults.

    Every failure mode of the faulted member is scored on its own (``by_failure_mode``). The
    kind's headline (``cases``, ``with_prediction``, ``lambda``) follows, per case, the failure
    mode that gives the first prediction after the onset (the earliest snapshot with a complete
    RUL; a tie goes to the earlier mode of :func:`mode_order`), the RUL a maintainer would have
    seen first; ``first_mode`` counts which mode that was.
    """
    per_kind: OrderedDict = OrderedDict()
    for c, o in faulty:
        if o["eol_s"] is None:
            continue
        preds = _rul_predictions(o, c.target)
        k = per_kind.setdefault(
            c.fault_kind, _rul_tally(opt) | {"first_mode": {}, "by_failure_mode": {}}
        )
        verdicts = {
            md: _alpha_lambda_at(p, o["eol_s"], opt) if p else None for md, p in preds.items()
        }
        for md, v in verdicts.items():
            _rul_count(k["by_failure_mode"].setdefault(md, _rul_tally(opt)), v)
        with_pred = [md for md, p in preds.items() if p]
        if not with_pred:
            _rul_count(k, None)
            continue
        first = min(with_pred, key=lambda md: preds[md][0][0])  # min keeps the first of a tie
        k["first_mode"][first] = k["first_mode"].get(first, 0) + 1
        _rul_count(k, verdicts[first])
    return {
        "alpha": opt.alpha,
        "beta": opt.beta,
        "by_kind": per_kind,
        "note": "true end of life: the fault's wear reaching the member's stop limit "
        "(WearLimits.stop); prediction: the monitor's RUL quantiles (p5/p50/p95) of "
        "a failure mode of the faulted member at the first snapshot at or after "
        "t_lambda, t_lambda counted from that mode's first prediction after onset; "
        "per kind: the failure mode that predicted first in each case "
        "(first_mode), and every failure mode on its own (by_failure_mode)",
    }


def _teach_in(outs: list[dict]) -> dict:
    if not outs:
        return {}
    members = outs[0]["learnt"].keys()
    return {m: float(np.mean([bool(o["learnt"][m]) for o in outs])) for m in members}


def case_rows(spec: CampaignSpec, records: list[dict]) -> list[dict]:
    """One flat row per case for ``cases.csv`` (same order as ``records``)."""
    from articulation.campaigns.spec import case_from_dict

    levels = set(spec.scoring.detect_levels)
    rows = []
    for r in records:
        c = case_from_dict(r["case"])
        row = {"key": r["key"], "status": r["status"]}
        if c.kind == "paper":
            res = r.get("result") or {}
            row |= {
                "load": c.load,
                "manoeuvre": c.manoeuvre,
                "speed_kmh": c.speed_kmh,
                "strategy": c.strategy,
                "accomplished": res.get("accomplished"),
                "mean_abs_slip_angle_deg": res.get("mean_abs_slip_angle_deg"),
                "peak_articulation_angle_deg": res.get("peak_articulation_angle_deg"),
            }
            rows.append(row)
            continue
        row |= {
            "load": c.load,
            "scenario": c.scenario,
            "speed_kmh": c.speed_kmh,
            "seed": c.seed,
            "replicate": c.replicate,
            "fault_kind": c.fault_kind,
            "target": c.target,
            "severity_label": c.severity_label,
            "fault": c.fault,
            "true_level": true_level(c),
        }
        o = r.get("result")
        if r["status"] == "ok" and o is not None:
            onset = o["onset_s"] if o["onset_s"] is not None else 0.0
            d = first_detection(o["alarms"], onset, levels)
            row |= {
                "operating_h": o["operating_s"] / _S_PER_H,
                "distance_km": o["distance_km"],
                "detected": d is not None and not c.nominal,
                "first_alarm": d["alarm_id"] if d else "",
                "predicted_class": d["class"] if d else "none",
                "ttd_s": d["t_s"] - onset if d and not c.nominal else None,
                "alarms_total": len(counted_alarms(o["alarms"], levels)),
                "alarms_before_onset": len(counted_alarms(o["alarms"], levels, t1=onset))
                if not c.nominal
                else None,
                "chattering": len(o["kpis"]["chattering"]),
                "angle_rms_deg": o["angle_error"].get("rms_rad", math.nan) * 180 / math.pi
                if o["angle_error"]["n"]
                else None,
            }
        else:
            row["error"] = (r.get("error") or "")[:200]
        rows.append(row)
    return rows


# ------------------------------------------------------------------------------------------
# Paper campaign
# ------------------------------------------------------------------------------------------


def score_paper_campaign(spec: CampaignSpec, records: list[dict]) -> dict:
    """``summary.json`` of a Table 2 campaign: the paper's own metric, the mean absolute slip
    angle (section 3, Fig. 7), averaged per strategy and load over the cases; accomplished
    shares; and the findings of :func:`articulation.campaigns.paper.findings` when the whole
    matrix is present."""
    from articulation.campaigns import paper

    rows = [r["result"] for r in records if r["status"] == "ok"]
    masa: dict = {}
    for load in sorted({r["load"] for r in rows}):
        masa[load] = {}
        for s in paper.STRATEGIES:
            sel = [r for r in rows if r["load"] == load and r["strategy"] == s]
            if sel:
                masa[load][s] = {
                    "cases": len(sel),
                    "mean_abs_slip_angle_deg": float(
                        np.mean([r["mean_abs_slip_angle_deg"] for r in sel])
                    ),
                    "accomplished": sum(bool(r["accomplished"]) for r in sel),
                }
    try:
        found = paper.findings(rows)
    except (StopIteration, KeyError):
        found = None
    return {
        "campaign": spec.name,
        "kind": spec.kind,
        "n_cases": len(records),
        "n_errors": len(records) - len(rows),
        "masa_per_strategy": masa,
        "findings": json_ready(found, nonfinite="null") if found is not None else None,
    }
