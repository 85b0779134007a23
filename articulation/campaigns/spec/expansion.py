"""A spec's axes expanded into its cases, in a deterministic order (fault blocks, then combined
blocks, then explicit cases, then the nominal runs; a paper spec: its part of the Table 2
matrix). An onset written ``"drawn"`` is drawn here, once per case
(:func:`~articulation.campaigns.spec.conditions.draw_onset_s`), so the case carries it in its
fault text and its key."""

from __future__ import annotations

import itertools
from typing import Any, cast

from articulation.campaigns.spec.campaign import CampaignSpec
from articulation.campaigns.spec.cases import COMBINED_SEP, MonitorCase, PaperCase, case_key
from articulation.campaigns.spec.conditions import ONSET_COMBINED, ONSET_FAULTS, draw_onset_s
from articulation.campaigns.spec.document import DRAWN, CombinedPart
from articulation.campaigns.spec.messages import _err
from articulation.campaigns.spec.severity import _wear_rate, resolve_severity
from articulation.errors import ParameterError
from articulation.simulator.faults import Fault, format_fault, parse_fault


def expand_cases(spec: CampaignSpec) -> list:
    """Every case of a spec, in a deterministic order (fault blocks, then combined blocks, then
    explicit cases, then the nominal runs); duplicates are dropped.

    Returns
    -------
    list of MonitorCase or PaperCase
    """
    if spec.kind == "paper":
        return _paper_cases(spec)
    out: list = []
    base: dict[str, Any] = {
        "drive": spec.drive,
        "commissioning": spec.commissioning,
        "monitor": spec.monitor,
        "duration_s": spec.duration_s,
    }
    if spec.conditions is not None:  # absent otherwise: the case keys stay what they were
        base["conditions"] = spec.conditions
    scenario = spec.drive.scenario if spec.conditions is None else DRAWN
    for i, ax in enumerate(spec.faults):
        for scen_speed, load, (ti, target), (si, sev), onset, (ri, rate), seed in itertools.product(
            spec.speeds_kmh,
            spec.loads,
            enumerate(ax.targets),
            enumerate(ax.severities),
            ax.onsets_s,
            enumerate(ax.wear_rates),
            spec.seeds,
        ):
            if onset == DRAWN:
                onset = _drawn_onset(spec, seed, (ONSET_FAULTS, i, ti, si, ri))
            f, label = _fault(spec, f"faults[{i}]", ax.kind, target, sev, onset, rate)
            out.append(
                MonitorCase(
                    scenario,
                    load,
                    scen_speed,
                    f.kind.value,
                    cast(str, f.target),
                    label,
                    format_fault(f),
                    int(seed),
                    0,
                    **base,
                )
            )
    for i, cx in enumerate(spec.combined):
        for scen_speed, load, onset, seed in itertools.product(
            spec.speeds_kmh, spec.loads, cx.onsets_s, spec.seeds
        ):
            if onset == DRAWN:
                onset = _drawn_onset(spec, seed, (ONSET_COMBINED, i))
            out.append(_combined_case(spec, base, scenario, i, cx, onset, load, scen_speed, seed))
    for i, ex in enumerate(spec.explicit):
        seed = spec.seeds[0] if ex.seed is None else ex.seed
        speed = spec.speeds_kmh[0] if ex.speed_kmh is None else ex.speed_kmh
        load = spec.loads[0] if ex.load is None else ex.load
        if ex.fault == "none":
            out.append(
                MonitorCase(
                    scenario,
                    load,
                    speed,
                    "none",
                    "",
                    "none",
                    "",
                    seed,
                    ex.replicate,
                    **base,
                )
            )
            continue
        try:
            f = parse_fault(ex.fault)
        except ParameterError as exc:
            raise _err(f"cases[{i}].fault", str(exc)) from None
        if not f.onset_s < spec.duration_s:  # parse_fault refuses a negative onset
            raise _err(
                f"cases[{i}].fault",
                f"onset {f.onset_s} s must lie before the end of "
                f"the case, campaign.duration_s = "
                f"{spec.duration_s} s",
            )
        label = ex.fault if ex.label is None else ex.label
        out.append(
            MonitorCase(
                scenario,
                load,
                speed,
                f.kind.value,
                cast(str, f.target),
                label,
                format_fault(f),
                seed,
                ex.replicate,
                **base,
            )
        )
    nominal = base
    if spec.nominal_duration_s is not None:
        nominal = base | {"duration_s": spec.nominal_duration_s}
    for speed, load, seed, rep in itertools.product(
        spec.speeds_kmh, spec.loads, spec.seeds, range(spec.nominal_replicates)
    ):
        out.append(MonitorCase(scenario, load, speed, "none", "", "none", "", seed, rep, **nominal))
    seen, unique = set(), []
    for c in out:
        k = case_key(c)
        if k not in seen:
            seen.add(k)
            unique.append(c)
    return unique


def _drawn_onset(spec: CampaignSpec, seed: int, spawn_key: tuple) -> float:
    # the document's validator has checked that a "drawn" onset comes with [conditions]
    return draw_onset_s(cast(Any, spec.conditions), int(seed), spawn_key)


def _fault(
    spec, where: str, kind, target, sev, onset, rate, rate_key: str = "wear_rates"
) -> tuple[Fault, str]:
    """A fault of a block and its severity label; a failure names the block (``where``) and its
    values (the fault module's message does not say whether the target or the severity is at
    fault)."""
    try:
        value = resolve_severity(kind, target, sev) if sev is not None else None
        f = Fault(kind, target, onset, value)
    except ParameterError as exc:
        raise _err(where, f"{kind} on {target!r}, severity {sev!r}: {exc}") from None
    try:
        w = _wear_rate(kind, target, cast(float, f.severity), onset, spec.duration_s, rate)
        f = Fault(kind, target, onset, f.severity, wear_rate_per_s=w)
    except ParameterError as exc:
        raise _err(f"{where}.{rate_key}", f"{rate!r} for {kind} on {target!r}: {exc}") from None
    label = "default" if sev is None else str(sev)
    if w:
        label += f" +{rate}"
    return f, label


def _combined_case(spec, base, scenario, i, cx, onset, load, speed, seed) -> MonitorCase:
    """One case of the ``i``-th combined block: both faults from ``onset``, each written as a
    fault block would write it, joined by :data:`COMBINED_SEP`."""
    parts: list[tuple[Fault, str]] = []
    for j, part in enumerate(cast(tuple[CombinedPart, ...], cx.faults)):
        parts.append(
            _fault(
                spec,
                f"combined[{i}].faults[{j}]",
                part.kind,
                part.target_id(),
                part.severity,
                onset,
                part.wear_rate,
                "wear_rate",
            )
        )
    label = COMBINED_SEP.join(lbl for _, lbl in parts) if cx.label is None else cx.label
    return MonitorCase(
        scenario,
        load,
        speed,
        COMBINED_SEP.join(f.kind.value for f, _ in parts),
        COMBINED_SEP.join(cast(str, f.target) for f, _ in parts),
        label,
        COMBINED_SEP.join(format_fault(f) for f, _ in parts),
        int(seed),
        0,
        **base,
    )


def _paper_cases(spec: CampaignSpec) -> list[PaperCase]:
    from articulation.campaigns.paper import TABLE2  # heavy (the simulator): paper specs only

    p = spec.paper
    matrix = [(m, float(v)) for (m, v) in (TABLE2 if p.cases is None else p.cases)]
    return [
        PaperCase(load, m, v, s, p.paper_literal_tyres)
        for load in p.loads
        for (m, v) in matrix
        for s in p.strategies
    ]
