"""The evaluation protocol's figures (issue 11, item 1; ``docs/campaigns.md``, "The evaluation
protocol").

A spec in the protocol (one with ``[conditions]``, ``[[combined]]`` faults, a tuning or
held-out role, or a fresh draw) gets a ``protocol`` section in its ``summary.json``
(:func:`protocol_summary`), beside the scores of :mod:`articulation.campaigns.scoring`, which
stay what they were for every other spec:

* ``combined``: the cases with two faults at once, each fault's detection by an alarm of its
  own class (:func:`combined_scores`);
* ``attribution``: over every fault case, the first counted alarm after the onset
  misattributed (its class is none of the case's faults'), and critical alarms caused by a
  sensor fault (:func:`attribution`);
* ``conditions``: driving and nominal hours and nominal false alarms per drawn drive profile,
  speed band, road class and load, with the share of trips the distribution expects
  (:func:`condition_scores`);
* ``headline``: the figures the issue asks of a held-out run, which
  :func:`compare_table` sets side by side for several campaigns (``articulation campaign
  compare DIR ...``): held-out beside tuning, and the fresh draw beside both.

Everything here is a pure function of the stored records, like the rest of the scoring.
"""

from __future__ import annotations

import functools
import math
from collections import OrderedDict
from typing import TYPE_CHECKING

import numpy as np

from articulation.campaigns.outcome import fault_class, fault_classes
from articulation.campaigns.scoring import (
    counted_alarms,
    first_detection,
    poisson_interval,
    true_level,
    wilson_interval,
)
from articulation.campaigns.spec import (
    COMBINED_SEP,
    PROFILES,
    ROAD_CLASSES,
    TRIP_LOADS,
    case_from_dict,
    trip_condition_probabilities,
)
from articulation.signal.alarms import Priority

if TYPE_CHECKING:
    from articulation.campaigns.spec import CampaignSpec, MonitorCase

__all__ = [
    "HEADLINE_ROWS",
    "attribution",
    "combined_scores",
    "compare_table",
    "condition_scores",
    "headline",
    "in_protocol",
    "own_class_trials",
    "protocol_summary",
]

_S_PER_H = 3600.0
#: The levels of the member faults the headline's detection counts ("at action severity and
#: above"); valve and sensor faults count at every severity.
_ACTION_AND_ABOVE = ("action", "stop")
#: Trip conditions a breakdown is given for, as recorded in a result's ``trips``.
_DIMENSIONS = ("profile", "speed_band_kmh", "road_class", "load")


def in_protocol(spec: CampaignSpec) -> bool:
    """Whether a spec's summary gets the ``protocol`` section."""
    return bool(
        spec.conditions is not None
        or spec.combined
        or spec.role != "development"
        or spec.redraw is not None
    )


def _row(kind: str, target: str) -> str:
    """A fault's row name: sensor faults per channel, member faults left and right alike (the
    convention of the detection table)."""
    return f"{kind}:{target}" if kind.startswith("sensor_") else kind


def _parts(case) -> list[tuple[str, str]]:
    """(kind, target) of each fault of a case (two for a combined case)."""
    return list(
        zip(case.fault_kind.split(COMBINED_SEP), case.target.split(COMBINED_SEP), strict=True)
    )


def _fault_cases(records: list[dict]) -> list[tuple[str, MonitorCase, dict]]:
    """(key, case, result) of every fault case stored ok, in record order."""
    out = []
    for r in records:
        if r["status"] != "ok":
            continue
        c = case_from_dict(r["case"])
        if not c.nominal:
            out.append((r["key"], c, r["result"]))
    return out


def _first_of_class(alarms: list[dict], onset_s: float, levels, cls: str) -> dict | None:
    return next((a for a in counted_alarms(alarms, levels, t0=onset_s) if a["class"] == cls), None)


def combined_scores(records: list[dict], levels, confidence: float) -> list[dict]:
    """Detection of the combined cases, per pair of faults and severity label.

    Parameters
    ----------
    records : list of dict
        Stored case records.
    levels : collection of str
        Wear-alarm levels that count (``scoring.detect_levels``).
    confidence : float
        Level of the Wilson intervals.

    Returns
    -------
    list of dict
        One entry per group: ``row`` (both faults' rows joined), ``severity_label``, ``n``,
        ``parts`` (per fault: ``fault_kind``, ``target``, ``class``, ``true_level``,
        ``detected_as_class``, ``class_rate``, ``class_ci``, ``ttd_class_median_s``,
        ``ttd_class_p95_s``), ``both_detected`` (each fault by an alarm of its own class) and
        ``first_alarm``: counts of the first counted alarm after the onset being of one of
        the pair's classes (``in_pair``), of another (``misattributed``) or absent (``none``).
    """
    groups: OrderedDict = OrderedDict()
    for _, c, o in _fault_cases(records):
        if not c.combined:
            continue
        parts = _parts(c)
        row = COMBINED_SEP.join(_row(k, t) for k, t in parts)
        g = groups.setdefault(
            (row, c.severity_label),
            {
                "row": row,
                "severity_label": c.severity_label,
                "n": 0,
                "parts": [
                    {
                        "fault_kind": k,
                        "target": t,
                        "class": fault_class(k),
                        # the member fault's level (a combined case has at most one)
                        "true_level": (
                            true_level(c) if fault_class(k) not in ("valve", "sensor") else None
                        ),
                        "detected_as_class": 0,
                        "ttd_class_s": [],
                    }
                    for k, t in parts
                ],
                "both_detected": 0,
                "first_alarm": {"in_pair": 0, "misattributed": 0, "none": 0},
            },
        )
        g["n"] += 1
        hits = 0
        for p in g["parts"]:
            d = _first_of_class(o["alarms"], o["onset_s"], levels, p["class"])
            if d is not None:
                hits += 1
                p["detected_as_class"] += 1
                p["ttd_class_s"].append(d["t_s"] - o["onset_s"])
        g["both_detected"] += int(hits == len(g["parts"]))
        first = first_detection(o["alarms"], o["onset_s"], levels)
        verdict = (
            "none"
            if first is None
            else "in_pair"
            if first["class"] in fault_classes(c.fault_kind)
            else "misattributed"
        )
        g["first_alarm"][verdict] += 1
    out = []
    for g in groups.values():
        for p in g["parts"]:
            lo, hi = wilson_interval(p["detected_as_class"], g["n"], confidence)
            p["class_rate"] = p["detected_as_class"] / g["n"]
            p["class_ci"] = [lo, hi]
            ttd = p.pop("ttd_class_s")
            p["ttd_class_median_s"] = float(np.percentile(ttd, 50)) if ttd else None
            p["ttd_class_p95_s"] = float(np.percentile(ttd, 95)) if ttd else None
        out.append(g)
    return out


def attribution(records: list[dict], levels, confidence: float) -> dict:
    """Misattributed first alarms and critical alarms caused by sensor faults.

    The first counted alarm after the onset of a fault case is *misattributed* when its class
    is none of the case's faults' classes (``none``: no alarm, a miss, not a misattribution).
    A *critical alarm caused by a sensor fault* is a counted alarm of priority CRITICAL after
    the onset of a case with a sensor fault whose class is neither ``sensor`` nor the class of
    the case's other (non-sensor) fault: a sensor fault judged as a failure of the plant, such
    as a stuck pressure transmitter raising stuck-open valve alarms.

    Returns
    -------
    dict
        ``fault_cases``, ``first_alarm`` (counts ``own``, ``misattributed``, ``none``),
        ``misattributed_share`` with its Wilson ``misattributed_ci``, ``misattributed`` (the
        cases: key, fault, first alarm), and ``critical_from_sensor_faults``: the cases with a
        sensor fault, how many raised such an alarm, the alarms, and a list of them.
    """
    crit = int(Priority.CRITICAL)
    n, counts = 0, {"own": 0, "misattributed": 0, "none": 0}
    wrong, sensor_cases, critical = [], 0, []
    for key, c, o in _fault_cases(records):
        n += 1
        classes = fault_classes(c.fault_kind)
        first = first_detection(o["alarms"], o["onset_s"], levels)
        if first is None:
            counts["none"] += 1
        elif first["class"] in classes:
            counts["own"] += 1
        else:
            counts["misattributed"] += 1
            wrong.append({"key": key, "fault": c.fault, "first_alarm": first["alarm_id"]})
        if "sensor" not in classes:
            continue
        sensor_cases += 1
        plant = {k for k in classes if k != "sensor"}
        for a in counted_alarms(o["alarms"], levels, t0=o["onset_s"]):
            if a["priority"] >= crit and a["class"] != "sensor" and a["class"] not in plant:
                critical.append(
                    {"key": key, "fault": c.fault, "alarm_id": a["alarm_id"], "t_s": a["t_s"]}
                )
    lo, hi = wilson_interval(counts["misattributed"], n, confidence) if n else (None, None)
    return {
        "fault_cases": n,
        "first_alarm": counts,
        "misattributed_share": counts["misattributed"] / n if n else None,
        "misattributed_ci": [lo, hi],
        "misattributed": wrong,
        "critical_from_sensor_faults": {
            "cases_with_sensor_faults": sensor_cases,
            "cases": len({a["key"] for a in critical}),
            "alarms": len(critical),
            "list": critical[:100],
        },
        "note": "first alarm: the first counted alarm after the onset, 'own' when its class "
        "is one of the case's faults' classes; critical from sensor faults: CRITICAL alarms "
        "after the onset of a case with a sensor fault, of a class neither 'sensor' nor its "
        "other fault's",
    }


def _order(dimension: str, value: str):
    """Sort key of a condition's values: the vocabulary's order, bands by their speeds."""
    if dimension == "speed_band_kmh":
        return tuple(float(x) for x in value.split("-"))
    vocabulary = {"profile": PROFILES, "road_class": ROAD_CLASSES, "load": TRIP_LOADS}[dimension]
    return (vocabulary.index(value),) if value in vocabulary else (len(vocabulary),)


def _value(dimension: str, v) -> str:
    if dimension == "speed_band_kmh":
        return f"{v[0]:g}-{v[1]:g}"
    return str(v)


def condition_scores(spec: CampaignSpec, records: list[dict], levels, confidence: float) -> dict:
    """Hours driven and false alarms per drawn trip condition.

    Every result of a spec with ``[conditions]`` lists the conditions of each trip
    (``trips``). A counted alarm of a nominal run falls in the trip of its case time. Per
    dimension (profile, speed band, road class, load) and value: ``trips`` and ``hours`` of
    all runs, ``share`` of the trips against ``expected_share`` (the distribution's marginal,
    :func:`~articulation.campaigns.spec.trip_condition_probabilities`), ``nominal_hours``,
    ``nominal_false_alarms`` and their rate per 1000 h with its exact interval.
    """
    cond = spec.conditions
    if cond is None:
        return {}
    trip_h = spec.drive.trip_s / _S_PER_H
    expected: dict[str, dict[str, float]] = {d: {} for d in _DIMENSIONS}
    for tc, p in trip_condition_probabilities(cond).items():
        for d in _DIMENSIONS:
            v = _value(d, tc.to_dict()[d])
            expected[d][v] = expected[d].get(v, 0.0) + p
    table: dict[str, dict[str, dict]] = {d: {} for d in _DIMENSIONS}

    def cell(d: str, v: str) -> dict:
        return table[d].setdefault(v, {"trips": 0, "nominal_trips": 0, "nominal_false_alarms": 0})

    n_trips = 0
    for r in records:
        if r["status"] != "ok" or "trips" not in (r["result"] or {}):
            continue
        c, o = case_from_dict(r["case"]), r["result"]
        trips = o["trips"]
        n_trips += len(trips)
        for t in trips:
            for d in _DIMENSIONS:
                e = cell(d, _value(d, t[d]))
                e["trips"] += 1
                e["nominal_trips"] += int(c.nominal)
        if not c.nominal:
            continue
        for a in counted_alarms(o["alarms"], levels):
            j = min(len(trips) - 1, max(0, int(a["t_s"] // spec.drive.trip_s)))
            for d in _DIMENSIONS:
                cell(d, _value(d, trips[j][d]))["nominal_false_alarms"] += 1
    out: dict = {"trips": n_trips, "trip_s": spec.drive.trip_s}
    for d in _DIMENSIONS:
        rows = OrderedDict()
        for v in sorted(set(expected[d]) | set(table[d]), key=functools.partial(_order, d)):
            e = cell(d, v)
            hours = e["nominal_trips"] * trip_h
            k = e["nominal_false_alarms"]
            ci = poisson_interval(k, hours / 1000.0, confidence) if hours > 0 else None
            rows[v] = {
                "trips": e["trips"],
                "hours": e["trips"] * trip_h,
                "share": e["trips"] / n_trips if n_trips else None,
                "expected_share": expected[d].get(v, 0.0),
                "nominal_hours": hours,
                "nominal_false_alarms": k,
                "per_1000h": k / hours * 1000.0 if hours > 0 else None,
                "ci": list(ci) if ci is not None else None,
            }
        out[d] = rows
    return out


def own_class_trials(records: list[dict], levels) -> list[tuple[str, str, bool]]:
    """Every fault the headline's detection counts, as (row, class, detected by an alarm of its
    own class after the onset): member faults whose true wear reaches the action limit or
    beyond, every valve and sensor fault; each fault of a combined case on its own."""
    out = []
    for _, c, o in _fault_cases(records):
        for kind, target in _parts(c):
            cls = fault_class(kind)
            if cls not in ("valve", "sensor") and true_level(c) not in _ACTION_AND_ABOVE:
                continue
            hit = _first_of_class(o["alarms"], o["onset_s"], levels, cls) is not None
            out.append((_row(kind, target), cls, hit))
    return out


def _rate(k: int, n: int, confidence: float) -> dict:
    ci = wilson_interval(k, n, confidence) if n else (None, None)
    return {"detected": k, "n": n, "rate": k / n if n else None, "ci": list(ci)}


def headline(summary: dict, records: list[dict], levels, confidence: float, attrib: dict) -> dict:
    """The figures a held-out run reports (issue 11, "What must show").

    Returns
    -------
    dict
        ``false_alarms`` (nominal runs: alarms, hours, vehicles, per 1000 h and its exact
        interval); ``own_class_detection`` (:func:`own_class_trials` pooled: ``all``,
        ``valves_and_angle_sensor`` and ``by_row``, each detected / n / rate / Wilson
        interval); ``misattributed_share`` and its interval; ``critical_from_sensor_faults``
        (alarms).
    """
    fa = summary["false_alarms"]
    vehicles = {
        case_from_dict(r["case"]).seed
        for r in records
        if r["status"] == "ok" and case_from_dict(r["case"]).nominal
    }
    trials = own_class_trials(records, levels)
    by_row: OrderedDict = OrderedDict()
    for row, _, hit in trials:
        k, n = by_row.get(row, (0, 0))
        by_row[row] = (k + int(hit), n + 1)
    vital = [hit for row, cls, hit in trials if cls == "valve" or row.endswith(":angle.primary")]
    return {
        "false_alarms": {
            "alarms": fa["false_alarms"],
            "nominal_hours": fa["nominal_hours"],
            "vehicles": len(vehicles),
            "per_1000h": fa["per_1000h"],
            "ci": fa["ci"],
        },
        "own_class_detection": {
            "all": _rate(sum(h for *_, h in trials), len(trials), confidence),
            "valves_and_angle_sensor": _rate(sum(vital), len(vital), confidence),
            "by_row": {row: _rate(k, n, confidence) for row, (k, n) in by_row.items()},
        },
        "misattributed_share": attrib["misattributed_share"],
        "misattributed_ci": attrib["misattributed_ci"],
        "critical_from_sensor_faults": attrib["critical_from_sensor_faults"]["alarms"],
    }


def protocol_summary(spec: CampaignSpec, records: list[dict], summary: dict) -> dict:
    """The ``protocol`` section of a summary (see the module docstring).

    Parameters
    ----------
    spec : CampaignSpec
    records : list of dict
        Stored records of every case, in spec order.
    summary : dict
        :func:`articulation.campaigns.scoring.score_monitor_campaign` of them.

    Returns
    -------
    dict
    """
    opt = spec.scoring
    levels = set(opt.detect_levels)
    attrib = attribution(records, levels, opt.confidence)
    return {
        "role": spec.role,
        "redraw": None if spec.redraw is None else spec.redraw.model_dump(),
        "conditions_seed": None if spec.conditions is None else spec.conditions.seed,
        "headline": headline(summary, records, levels, opt.confidence, attrib),
        "combined": combined_scores(records, levels, opt.confidence),
        "attribution": attrib,
        "conditions": condition_scores(spec, records, levels, opt.confidence),
    }


#: The headline's rows in :func:`compare_table`: (label, how to read it from ``headline``).
HEADLINE_ROWS = (
    "vehicles (nominal runs)",
    "nominal hours",
    "false alarms",
    "false alarms / 1000 h (95 % CI)",
    "own-class detection, action and above",
    "valves and angle sensor, own class",
    "first alarm misattributed",
    "critical alarms from sensor faults",
)


def _fmt(x, spec: str) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec)


def _rate_text(d: dict) -> str:
    if not d["n"]:
        return "–"
    lo, hi = d["ci"]
    return f"{d['detected']}/{d['n']} ({100 * d['rate']:.1f} %, {100 * lo:.0f}–{100 * hi:.0f} %)"


def _headline_cells(h: dict | None) -> list[str]:
    if h is None:
        return ["–"] * len(HEADLINE_ROWS)
    fa, det = h["false_alarms"], h["own_class_detection"]
    ci = fa["ci"] or [None, None]
    share, mci = h["misattributed_share"], h["misattributed_ci"]
    return [
        str(fa["vehicles"]),
        _fmt(fa["nominal_hours"], ".1f"),
        str(fa["alarms"]),
        f"{_fmt(fa['per_1000h'], '.3g')} ({_fmt(ci[0], '.3g')}–{_fmt(ci[1], '.3g')})",
        _rate_text(det["all"]),
        _rate_text(det["valves_and_angle_sensor"]),
        "–" if share is None else f"{100 * share:.1f} % ({100 * mci[0]:.1f}–{100 * mci[1]:.1f} %)",
        str(h["critical_from_sensor_faults"]),
    ]


def compare_table(summaries: dict[str, dict]) -> str:
    """The headline figures of several campaigns side by side, as a Markdown table.

    Parameters
    ----------
    summaries : dict
        Column title (e.g. the campaign directory) -> its ``summary.json``. A summary without
        a ``protocol`` section gives dashes.

    Returns
    -------
    str
        One row per :data:`HEADLINE_ROWS` entry, then one per fault row of the detection.
    """
    names = list(summaries)
    heads: dict[str, dict | None] = {
        n: (summaries[n].get("protocol") or {}).get("headline") for n in names
    }
    by_row: dict[str, dict] = {
        n: {} if h is None else h["own_class_detection"]["by_row"] for n, h in heads.items()
    }
    cols = {n: _headline_cells(heads[n]) for n in names}
    titles = []
    for n in names:
        role = (summaries[n].get("protocol") or {}).get("role")
        titles.append(str(summaries[n].get("campaign", n)) + (f" ({role})" if role else ""))
    lines = ["| figure | " + " | ".join(titles) + " |", "|---" * (len(names) + 1) + "|"]
    for i, label in enumerate(HEADLINE_ROWS):
        lines.append(f"| {label} | " + " | ".join(cols[n][i] for n in names) + " |")
    for row in OrderedDict.fromkeys(row for n in names for row in by_row[n]):
        cells = []
        for n in names:
            d = by_row[n].get(row)
            cells.append("–" if d is None else _rate_text(d))
        lines.append(f"| own class: {row} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
