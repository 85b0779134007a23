"""Alarm-system performance figures (EEMUA 191 / ISA-18.2) computed from a journal.

Rates, peaks and floods of annunciated activations, chattering and stale alarms, bad actors,
shelved alarms and the time to acknowledge (anchors note section (b), design point 7).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from articulation.errors import ParameterError
from articulation.signal.alarms.journal import Transition
from articulation.signal.alarms.vocabulary import ACTIVE_STATES, Aspect, Cause, Lifecycle, Priority


@dataclass(frozen=True, slots=True)
class AlarmKpis:
    """Alarm-system performance over a time window (EEMUA 191 / ISA-18.2; anchors note (b)).

    Attributes
    ----------
    t_start_s, t_end_s : float
        Window, s.
    n_annunciated : int
        Activations (a lifecycle entry into ACTIVE_UNACKED caused by the condition) that were
        shown: the alarm was not shelved, suppressed or out of service.
    n_activations : int
        All activations, shown or not.
    rate_per_10min, rate_per_hour : float
        Annunciated activations per 10 min and per hour.
    peak_per_10min : int
        Most annunciated activations in one 10-min interval (intervals aligned at t_start_s).
    n_flood_intervals : int
        Intervals with more than ``flood_threshold`` annunciated activations.
    flood_fraction : float
        ``n_flood_intervals`` / number of intervals.
    chattering : tuple of str
        Alarms with at least ``chatter_activations`` activations (shown or not) within
        ``chatter_window_s``.
    stale : tuple of str
        In-service alarms active for longer than ``stale_after_s`` at ``t_end_s``.
    top : tuple of (str, int)
        Most frequent annunciated alarms, most frequent first (ties by id).
    top_share : float
        Share of annunciated activations carried by ``top`` (NaN if there were none).
    n_shelved : int
        Alarms shelved at ``t_end_s``.
    priority_counts : dict of str to int
        Annunciated activations per priority name (``low`` ... ``critical``).
    mean_time_to_ack_s : float
        Mean delay from an annunciated activation to its acknowledgement, s (NaN if none).
    """

    t_start_s: float
    t_end_s: float
    n_annunciated: int
    n_activations: int
    rate_per_10min: float
    rate_per_hour: float
    peak_per_10min: int
    n_flood_intervals: int
    flood_fraction: float
    chattering: tuple[str, ...]
    stale: tuple[str, ...]
    top: tuple[tuple[str, int], ...]
    top_share: float
    n_shelved: int
    priority_counts: dict
    mean_time_to_ack_s: float


def alarm_kpis(
    entries: Sequence[Transition],
    t_start_s: float,
    t_end_s: float,
    *,
    interval_s: float = 600.0,
    flood_threshold: int = 10,
    chatter_activations: int = 3,
    chatter_window_s: float = 60.0,
    stale_after_s: float = 86400.0,
    top_n: int = 10,
) -> AlarmKpis:
    """Alarm KPIs of a journal over ``[t_start_s, t_end_s)``.

    Defaults: 10-min intervals, flood = more than 10 alarms in 10 min, chattering = 3 or more
    activations within 60 s, stale = active for more than 24 h, top 10 bad actors
    (anchors note section (b), design point 7). Entries before the window are replayed for
    the shelving / suppression / service flags but not counted.

    Parameters
    ----------
    entries : sequence of Transition
        Journal entries in order.
    t_start_s, t_end_s : float
        Window, s; ``t_end_s > t_start_s``.
    interval_s : float
        Interval for rates, peaks and floods, s (> 0).
    flood_threshold : int
        An interval with more annunciated activations than this is a flood interval.
    chatter_activations : int
        Activations within ``chatter_window_s`` that make an alarm chattering (>= 2).
    chatter_window_s : float
        Chattering window, s (> 0).
    stale_after_s : float
        Standing time after which an active alarm is stale, s (> 0).
    top_n : int
        Length of the bad-actor list (>= 1).

    Returns
    -------
    AlarmKpis
    """
    if not (math.isfinite(t_start_s) and math.isfinite(t_end_s) and t_end_s > t_start_s):
        raise ParameterError(f"need finite t_start_s < t_end_s, were {t_start_s!r} and {t_end_s!r}")
    for name, v in (
        ("interval_s", interval_s),
        ("chatter_window_s", chatter_window_s),
        ("stale_after_s", stale_after_s),
    ):
        if not v > 0.0:
            raise ParameterError(f"{name} must be > 0, was {v!r}")
    if chatter_activations < 2 or top_n < 1 or flood_threshold < 0:
        raise ParameterError(
            "need chatter_activations >= 2, top_n >= 1 and flood_threshold >= 0, were "
            f"{chatter_activations!r}, {top_n!r}, {flood_threshold!r}"
        )
    flags: dict[str, dict] = {}
    shown: list[tuple[str, float, Priority]] = []
    every: dict[str, list[float]] = {}
    pending_ack: dict[str, float] = {}
    ack_delays: list[float] = []
    for e in entries:
        if e.t_s >= t_end_s:
            break
        f = flags.setdefault(
            e.alarm_id,
            {
                "until": -math.inf,
                "supp": False,
                "oos": False,
                "lc": Lifecycle.NORMAL,
                "since": math.nan,
            },
        )
        in_window = e.t_s >= t_start_s
        if e.aspect is Aspect.SHELVING:
            f["until"] = e.until_s if e.to_state == "SHELVED" else -math.inf
        elif e.aspect is Aspect.SUPPRESSION:
            f["supp"] = e.to_state == "SUPPRESSED_BY_DESIGN"
        elif e.aspect is Aspect.SERVICE:
            f["oos"] = e.to_state == "OUT_OF_SERVICE"
        elif e.aspect is Aspect.LIFECYCLE:
            to = Lifecycle(e.to_state)
            if to in ACTIVE_STATES and f["lc"] not in ACTIVE_STATES:
                f["since"] = e.t_s
            elif to not in ACTIVE_STATES:
                f["since"] = math.nan
            f["lc"] = to
            if e.cause is Cause.CONDITION and to is Lifecycle.ACTIVE_UNACKED and in_window:
                every.setdefault(e.alarm_id, []).append(e.t_s)
                hidden = f["until"] > e.t_s or f["supp"] or f["oos"]
                if not hidden:
                    shown.append((e.alarm_id, e.t_s, e.priority))
                    pending_ack[e.alarm_id] = e.t_s
            elif e.cause is Cause.ACK and e.alarm_id in pending_ack:
                ack_delays.append(e.t_s - pending_ack.pop(e.alarm_id))
    duration = t_end_s - t_start_s
    n_int = max(1, math.ceil(duration / interval_s))
    times = np.array([t for _, t, _ in shown], dtype=float)
    bins = np.minimum(((times - t_start_s) // interval_s).astype(int), n_int - 1)
    counts = np.bincount(bins, minlength=n_int)
    n_flood = int(np.sum(counts > flood_threshold))
    k = chatter_activations - 1
    chattering = tuple(
        sorted(
            a
            for a, ts in every.items()
            if len(ts) >= chatter_activations
            and np.any(np.asarray(ts[k:]) - np.asarray(ts[:-k]) <= chatter_window_s)
        )
    )
    stale = tuple(
        sorted(
            a
            for a, f in flags.items()
            if f["lc"] in ACTIVE_STATES and not f["oos"] and t_end_s - f["since"] > stale_after_s
        )
    )
    per_alarm = Counter(a for a, _, _ in shown)
    top = tuple(sorted(per_alarm.items(), key=lambda kv: (-kv[1], kv[0]))[:top_n])
    n_shown = len(shown)
    return AlarmKpis(
        t_start_s=float(t_start_s),
        t_end_s=float(t_end_s),
        n_annunciated=n_shown,
        n_activations=sum(len(v) for v in every.values()),
        rate_per_10min=n_shown / duration * 600.0,
        rate_per_hour=n_shown / duration * 3600.0,
        peak_per_10min=int(counts.max()),
        n_flood_intervals=n_flood,
        flood_fraction=n_flood / n_int,
        chattering=chattering,
        stale=stale,
        top=top,
        top_share=sum(c for _, c in top) / n_shown if n_shown else math.nan,
        n_shelved=sum(1 for f in flags.values() if f["until"] > t_end_s),
        priority_counts={p.name.lower(): sum(1 for *_, q in shown if q == p) for p in Priority},
        mean_time_to_ack_s=float(np.mean(ack_delays)) if ack_delays else math.nan,
    )
