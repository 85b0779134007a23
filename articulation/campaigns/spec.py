"""Campaign specifications: TOML axes expanded into deterministic, hashable cases (issue 6).

A campaign spec (TOML, see ``docs/campaigns.md`` and the shipped ``specs/*.toml``) names the axes
of a fault campaign -- the drive (a random city route or one of the paper's manoeuvres, section
2.5 / Table 2), load case (Table 1 empty or loaded), speed, fault kind and target, severity,
onset, wear rate and seeds -- plus the nominal (fault-free) runs for the false-alarm statistics
and the scoring options. :func:`expand_cases` turns it into a list of cases; each case is a frozen
dataclass whose JSON form is canonical, so :func:`case_key` (a hash of it) names the file its
result is stored in and an interrupted campaign can resume.

Two campaign kinds:

* ``monitor``: every case drives the bus (split integrator, 1 ms), produces the full sensor
  streams with the ground truth (:mod:`articulation.simulator.streams`), and feeds them in
  ingest batches to :class:`articulation.signal.monitor.VehicleMonitor`, the code the service
  runs. A monitor is taught in once per vehicle (seed, load, drive) by a *commissioning* drive
  (:class:`CommissioningCase`) and every case of that vehicle continues from its checkpoint.
* ``paper``: the Table 2 matrix (manoeuvre x speed x strategy x load) through
  :func:`articulation.campaigns.paper.run_case`; its metric is the mean absolute slip angle per
  strategy (paper section 3, Fig. 7).

Severities of the mechanical faults can be written against the member's wear limits
(:class:`articulation.simulator.joint_mechanics.WearLimits`, the condition-monitoring note's
warning / action / stop ladder): ``"warning"``, ``"0.5*warning"``, ``"mid(action,stop)"``. Other
severities are numbers in SI units or text with a unit in the fault grammar of
:func:`articulation.simulator.faults.parse_fault` (``"2deg"``, ``"-20bar"``, ``"0.5s"``).

Validation. The document's format is the pydantic models below: :class:`SpecDocument` with its
tables ``[campaign]``, ``[drive]`` (:class:`DriveSpec`), ``[commissioning]``
(:class:`CommissioningSpec`), ``[nominal]``, ``[[faults]]`` (:class:`FaultAxis`), ``[[cases]]``
(:class:`ExplicitCase`), ``[monitor]``, ``[scoring]`` (:class:`ScoringOptions`), ``[report]`` and
``[paper]`` (``SpecDocument.model_json_schema()`` writes it out). Every table forbids unknown
keys and takes values without coercion (a string never passes as a number, a number never as a
string; an int passes as a float); bounds, units and choices are in the field definitions, rules
between fields in model validators. Rules owned elsewhere are checked when :func:`spec_from_dict`
expands every case: the fault grammar, targets and severity ranges
(:mod:`articulation.simulator.faults`), the wear-limit ladder (below) and the ``[monitor]``
overrides (:class:`articulation.signal.monitor.MonitorConfig`). A bad spec raises one
:class:`~articulation.errors.ConfigError` naming each offending key path (indices from 0) and
what was expected: ``campaign spec: faults[2].onsets_s[0]: Input should be greater than or equal
to 0, was -5 (onset, s of case time after the commissioning drive)``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
import tomllib
from collections.abc import Iterable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal, Self, TypeVar, cast, get_args

import tomli_w
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

from articulation.errors import ConfigError, ParameterError
from articulation.simulator.faults import Fault, FaultKind, format_fault, parse_fault
from articulation.simulator.joint_mechanics import (
    MEMBER_IDS,
    MemberParameters,
    default_member_parameters,
    wear_quantity,
)

if TYPE_CHECKING:  # imported where used: the monitor is heavy
    from articulation.signal.monitor import MonitorConfig

__all__ = [
    "SCENARIOS",
    "CampaignSpec",
    "CommissioningCase",
    "CommissioningSpec",
    "DriveSpec",
    "ExplicitCase",
    "FaultAxis",
    "MonitorCase",
    "PaperCase",
    "ScoringOptions",
    "SpecDocument",
    "case_from_dict",
    "case_key",
    "commissioning_of",
    "dump_toml",
    "expand_cases",
    "load_spec",
    "monitor_config",
    "resolve_severity",
    "shipped_spec_path",
    "spec_path",
    "spec_from_dict",
]

#: Drive scenarios of a monitor campaign: a random mixed city route
#: (:func:`articulation.simulator.routes.city_route`) or one of the paper's manoeuvres
#: (spec section 10) repeated with straight running in between.
_Scenario = Literal["city", "lane-change", "turn-15m", "turn-30m", "straight"]
_Load = Literal["empty", "loaded"]
_Strategy = Literal["alg", "D0", "D1", "D2", "Dmax"]
_Limit = Literal["warning", "action", "stop"]
# ISO 8608 classes, the keys of simulator.road.ROAD_CLASS_GD_N0_M3: written out because importing
# road.py costs seconds (scipy.signal); test_spec.py keeps the two equal.
_RoadClass = Literal["A", "B", "C", "D", "E", "F", "G", "H"]
SCENARIOS: tuple[str, ...] = get_args(_Scenario)
LOADS: tuple[_Load, ...] = get_args(_Load)
_STRATEGIES: tuple[_Strategy, ...] = get_args(_Strategy)
_LIMITS: tuple[_Limit, ...] = get_args(_Limit)
_SPEC_DIR = "specs"


def _err(where: str, message: str) -> ConfigError:
    return ConfigError(f"campaign spec: {where}: {message}")


# ------------------------------------------------------------------------------------------
# The spec document (pydantic models)
# ------------------------------------------------------------------------------------------


class _Table(BaseModel):
    """A table of the spec document. Frozen and hashable: the cases carry their drive and
    commissioning sections, and the case key hashes them."""

    # strict: "600" is not a number and 1 is not a bool (an int still passes as a float); TOML
    # has inf and nan, a spec never needs them
    model_config = ConfigDict(
        extra="forbid", strict=True, frozen=True, allow_inf_nan=False, use_enum_values=True
    )


class _RuleError(ValueError):
    """A rule between fields, raised by a model validator; ``loc`` (relative to the model)
    names the key it is about, so that the error's key path ends there."""

    def __init__(self, loc: tuple, message: str) -> None:
        super().__init__(message)
        self.loc = loc


def _one_or_more(value):
    """An axis written as one value stands for a one-item array (``loads = "empty"``)."""
    return value if isinstance(value, list | tuple) else [value]


def _distinct(values: tuple) -> tuple:
    if len(set(values)) != len(values):
        raise ValueError("must be distinct")
    return values


def _increasing(values: tuple) -> tuple:
    if any(b <= a for a, b in itertools.pairwise(values)):
        raise ValueError("must increase")
    return values


def _in_table2(cases: tuple) -> tuple:
    from articulation.campaigns.paper import TABLE2  # heavy (the simulator): paper specs only

    unknown = [list(c) for c in cases if (c[0], c[1]) not in {(m, float(v)) for m, v in TABLE2}]
    if unknown:
        raise ValueError(f"not in Table 2: {unknown}; Table 2 has {sorted(TABLE2)}")
    return cases


_T = TypeVar("_T")
# TOML arrays arrive as lists: the tuple itself is not strict, its items are
_Array = Annotated[tuple[_T, ...], Field(strict=False)]
_Axis = Annotated[tuple[_T, ...], BeforeValidator(_one_or_more), Field(strict=False, min_length=1)]
_Kmh = Annotated[float, Field(gt=0, le=120)]
_Seed = Annotated[int, Field(ge=0)]
# a number (SI) or text (a quantity with a unit, a wear-limit expression); an int stays an int,
# as the case's severity label and its key print it as written
_NumberOrText = int | float | str


class DriveSpec(_Table):
    """``[drive]``: how every case of a monitor campaign drives (everything but the axes).

    A case is driven as consecutive trips (separate vehicle runs, each with its own route) so
    that a long case never holds more than one trip in memory. Between trips the bus is parked
    ``gap_s``: the default hour makes every trip's streams start cold (package temperatures at
    ambient, gyro biases at their cold values, fresh drift states), which is what a bus parked
    for an hour delivers; the monitor sees the gap and restarts its sample-level estimators.
    With 0 the trips abut and the sensor errors jump at every trip boundary, which no real bus
    does (the fusion then reads the gyro-bias step as a primary-sensor fault).
    """

    scenario: _Scenario = Field(
        "city",
        title="scenario",
        description="a random city route or a paper manoeuvre repeated with straight running",
    )
    speed_band_kmh: tuple[_Kmh, _Kmh] = Field(
        (20.0, 60.0), strict=False, description="cruising speed band of a city route, km/h"
    )
    strategy: _Strategy = Field(
        "alg",
        title="strategy",
        description="damping strategy of section 2.4 ('alg') or a fixed level",
    )
    road_class: _RoadClass | None = Field(
        "C",
        title="road class",
        description="ISO 8608 road class of the base excitation; None: smooth road",
    )
    trip_s: float = Field(
        600.0, ge=60, multiple_of=1, description="length of one trip, whole seconds"
    )
    # whole seconds, so that every channel grid stays whole when the trips are placed one
    # after another
    gap_s: float = Field(
        3600.0,
        ge=0,
        multiple_of=1,
        description="parked time between trips on the vehicle clock, whole seconds",
    )
    batch_s: float = Field(
        10.0, gt=0, le=600, description="length of the ingest batches fed to the monitor, s"
    )

    @model_validator(mode="after")
    def _band_and_batches(self) -> Self:
        lo, hi = self.speed_band_kmh
        if lo > hi:
            raise _RuleError(("speed_band_kmh",), f"need low <= high, was {self.speed_band_kmh}")
        if not (self.trip_s / self.batch_s).is_integer():
            raise _RuleError(
                ("batch_s",), f"must divide trip_s = {self.trip_s} s, was {self.batch_s}"
            )
        return self


class CommissioningSpec(_Table):
    """``[commissioning]``: the teach-in drive of each vehicle before its cases (the monitor's
    baselines, section (d)4 of the condition-monitoring note). It stops at the end of the first
    trip after which every member's baseline is learnt, or at ``max_duration_s`` (members still
    unknown stay unknown in the cases)."""

    max_duration_s: float = Field(7200.0, ge=60, description="longest commissioning drive, s")


class ScoringOptions(_Table):
    """``[scoring]``: scoring options (condition-monitoring note section (b), detection
    conventions)."""

    confidence: float = Field(
        0.95,
        gt=0.5,
        lt=1,
        description="two-sided confidence level of the Wilson and Poisson intervals",
    )
    detect_levels: _Array[_Limit] = Field(
        _LIMITS,
        min_length=1,
        title="wear-alarm level",
        description="wear-alarm levels that count as a detection; other alarms always count",
    )
    alpha: float = Field(
        0.2, gt=0, lt=1, description="alpha-lambda accuracy cone, relative, ProgPy semantics"
    )
    beta: float = Field(0.5, gt=0, le=1, description="alpha-lambda required probability mass")
    lambdas: _Array[Annotated[float, Field(ge=0, lt=1)]] = Field(
        (0.25, 0.5, 0.75),
        min_length=1,
        description="fractions of the time from the first prediction to the true end of life at "
        "which alpha-lambda is evaluated",
    )
    roc_window: int = Field(
        5,
        ge=1,
        description="consecutive valid indicator windows whose median forms the "
        "sustained margin of the ROC",
    )
    roc_thresholds: Annotated[
        _Array[Annotated[float, Field(gt=0)]], AfterValidator(_increasing)
    ] = Field(
        tuple(round(0.25 * k, 2) for k in range(1, 25)),
        min_length=2,
        description="decision thresholds of the ROC sweep, multiples of the monitor's warning "
        "threshold",
    )


class FaultAxis(_Table):
    """``[[faults]]``: a fault kind with its targets, severities, onsets and wear rates (the
    product of the four is taken)."""

    # the enum's value string is kept (use_enum_values); not strict, so that text names it
    kind: FaultKind = Field(
        strict=False, title="fault kind", description="a FaultKind of articulation.simulator.faults"
    )
    targets: _Axis[str] = Field(description="component or channel ids")
    severities: _Axis[_NumberOrText | None] = Field(
        (None,),
        description="SI numbers, quantities with a unit ('2deg') or, for the member "
        "faults, wear-limit expressions ('0.5*warning'); default: the "
        "kind's own",
    )
    onsets_s: _Axis[Annotated[float, Field(ge=0)]] = Field(
        (0.0,), description="onset, s of case time after the commissioning drive"
    )
    wear_rates: _Axis[_NumberOrText] = Field(
        (0.0,),
        description="severity growth per s (SI), per time with a unit ('1mm/h') or "
        "'LIMIT@FRACTION': that limit reached at that fraction of the time "
        "after onset",
    )

    @model_validator(mode="before")
    @classmethod
    def _bearing_by_default(cls, data: Any) -> Any:
        # the joint has one bearing, so its play needs no target; every other kind names one
        if isinstance(data, dict) and "targets" not in data and data.get("kind") == "bearing_play":
            return {**data, "targets": ["bearing"]}
        return data


class ExplicitCase(_Table):
    """``[[cases]]``: one case added to the product of the axes."""

    fault: str = Field(
        "none",
        description="a fault in the text form of parse_fault ('bearing_play=0.8mm@30s'), or 'none'",
    )
    load: _Load | None = Field(
        None, title="load", description="load case; default: the first of campaign.loads"
    )
    # int or float as written: the case key hashes it
    speed_kmh: Annotated[int, Field(gt=0, le=120)] | _Kmh | None = Field(
        None, description="manoeuvre speed, km/h; default: the first of campaign.speeds_kmh"
    )
    seed: _Seed | None = Field(None, description="vehicle seed; default: the first seed")
    replicate: int = Field(0, ge=0, description="index of the drive of this vehicle")
    label: str | None = Field(
        None, description="severity label for grouping; default: the fault text"
    )


class _CampaignTable(_Table):
    """``[campaign]``: name, kind and the axes every case shares."""

    name: str = Field(
        pattern=r"^[A-Za-z0-9_-]{1,64}$", description="1 to 64 letters, digits, '-' and '_'"
    )
    kind: Literal["monitor", "paper"] = Field(
        title="campaign kind",
        description="monitor: cases through the VehicleMonitor; paper: the Table 2 matrix",
    )
    description: str = ""
    seeds: Annotated[_Axis[_Seed], AfterValidator(_distinct)] | None = Field(
        None, description="vehicle seeds; default: 0, or n_seeds from first_seed"
    )
    n_seeds: int | None = Field(None, ge=1, description="number of consecutive vehicle seeds")
    first_seed: int | None = Field(None, ge=0, description="first of n_seeds; default 0")
    loads: _Axis[_Load] = Field(("empty",), title="load", description="Table 1 load cases")
    speeds_kmh: _Axis[_Kmh | Literal["route"]] = Field(
        ("route",), description="manoeuvre speeds, km/h; 'route': a city route's own"
    )
    duration_s: float = Field(1200.0, gt=0, description="driving time per case, s, in whole trips")

    @model_validator(mode="after")
    def _one_way_to_seed(self) -> Self:
        if self.seeds is not None and (self.n_seeds, self.first_seed) != (None, None):
            raise _RuleError(("seeds",), "give seeds or n_seeds (and first_seed), not both")
        if self.first_seed is not None and self.n_seeds is None:
            raise _RuleError(("first_seed",), "needs n_seeds")
        return self

    def seed_values(self) -> tuple[int, ...]:
        if self.seeds is not None:
            return self.seeds
        if self.n_seeds is not None:
            first = self.first_seed or 0
            return tuple(range(first, first + self.n_seeds))
        return (0,)

    def speed_values(self) -> tuple[float | None, ...]:
        """The speeds with None for a city route's own."""
        return tuple(None if v == "route" else v for v in self.speeds_kmh)


class _NominalTable(_Table):
    """``[nominal]``: the fault-free runs, for the false-alarm statistics."""

    replicates: int = Field(1, ge=0, description="fault-free runs per vehicle")


class _ReportTable(_Table):
    """``[report]``; an absent key takes the runner's default."""

    example_traces: int | None = Field(None, ge=0, description="cases whose traces are plotted")
    recordings: int | None = Field(None, ge=0, description="cases re-run into .rrd recordings")


class _PaperTable(_Table):
    """``[paper]``: the part of the Table 2 matrix a paper campaign runs."""

    loads: _Axis[_Load] = Field(LOADS, title="load")
    strategies: _Axis[_Strategy] = Field(_STRATEGIES, title="strategy")
    paper_literal_tyres: bool = Field(
        False, description="the paper's tyre data as printed, see BusModel.for_load"
    )
    cases: (
        Annotated[
            _Array[Annotated[tuple[str, float], Field(strict=False)]], AfterValidator(_in_table2)
        ]
        | None
    ) = Field(
        None,
        min_length=1,
        description="[manoeuvre, speed km/h] pairs of Table 2; default: all of them",
    )


class SpecDocument(_Table):
    """A campaign spec as read from TOML, every table validated (see the module docstring)."""

    campaign: _CampaignTable
    drive: DriveSpec = DriveSpec()
    commissioning: CommissioningSpec = CommissioningSpec()
    nominal: _NominalTable = _NominalTable()
    faults: _Array[FaultAxis] = ()
    cases: _Array[ExplicitCase] = ()
    # checked against MonitorConfig by monitor_config, which owns those fields
    monitor: dict[str, Any] = Field(
        default_factory=dict,
        description="dotted overrides of MonitorConfig fields ('baseline.n_samples'), in their "
        "units",
    )
    scoring: ScoringOptions = ScoringOptions()
    report: _ReportTable = _ReportTable()
    paper: _PaperTable = _PaperTable()

    @model_validator(mode="after")
    def _monitor_campaign_rules(self) -> Self:
        c, drive = self.campaign, self.drive
        if c.kind != "monitor":
            return self
        speeds = c.speed_values()
        if drive.scenario == "city" and speeds != (None,):
            raise _RuleError(
                ("campaign", "speeds_kmh"),
                "a city route draws its speeds from drive.speed_band_kmh; leave speeds_kmh out",
            )
        if drive.scenario != "city" and None in speeds:
            raise _RuleError(
                ("campaign", "speeds_kmh"), f"scenario {drive.scenario!r} needs speeds in km/h"
            )
        if not (c.duration_s >= drive.trip_s and (c.duration_s / drive.trip_s).is_integer()):
            raise _RuleError(
                ("campaign", "duration_s"),
                f"must be a whole number of trips of {drive.trip_s} s, was {c.duration_s}",
            )
        for i, axis in enumerate(self.faults):
            for j, onset in enumerate(axis.onsets_s):
                if onset >= c.duration_s:
                    raise _RuleError(
                        ("faults", i, "onsets_s", j),
                        f"onset {onset} s must lie "
                        f"before the end of the case, campaign.duration_s = "
                        f"{c.duration_s} s",
                    )
        if not (self.faults or self.cases or self.nominal.replicates):
            raise _RuleError(
                ("nominal", "replicates"),
                "the spec has no cases: no [[faults]], no [[cases]] and no nominal runs",
            )
        return self


def _model_in(annotation) -> type[BaseModel] | None:
    """The model class a field's annotation holds (directly or as array items), if any."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _key_path(root: type[BaseModel], loc: tuple):
    """A pydantic error location as a TOML key path (``faults[2].severities[0]``), with the
    model it ends in and the last field on the way. The member tags of a union ('int', 'str')
    are not keys and are left out."""
    path, fld = "", None
    model: type[BaseModel] | None = root
    for part in loc:
        if isinstance(part, int):
            path += f"[{part}]"
        elif model is not None and part in model.model_fields:
            fld = model.model_fields[part]
            path = f"{path}.{part}" if path else part
            model = _model_in(fld.annotation)
    return path, model, fld


_TABLE_TYPES = {"model_type", "model_attributes_type", "dict_type"}
_ARRAY_TYPES = {"tuple_type", "list_type"}
_MAX_LISTED = 10


def _error_text(exc: ValidationError, root: type[BaseModel]) -> str:
    """All that pydantic found in one line: ``key.path: what was expected, was X`` each."""
    errors = exc.errors()
    locs = [tuple(e["loc"]) for e in errors]
    found: dict = {}
    for e in errors:
        loc, kind, raw = tuple(e["loc"]), e["type"], e["msg"]
        if kind == "too_short" and any(x[: len(loc)] == loc and x != loc for x in locs):
            continue  # the array's bad items do not count: the items' own errors say it all
        cause = e.get("ctx", {}).get("error")
        desc, key = None, None
        if isinstance(cause, _RuleError):
            path, text = _key_path(root, loc + cause.loc)[0], str(cause)
        elif kind == "extra_forbidden":
            parent, model, _ = _key_path(root, loc[:-1])
            path = f"{parent}.{loc[-1]}" if parent else str(loc[-1])
            text = f"unknown key; known: {', '.join(model.model_fields) if model else 'none'}"
        elif kind == "missing":
            path = _key_path(root, loc[:-1])[0] or "top level"
            text, key = f"needs {loc[-1]!r}", (path, loc[-1])
        else:
            path, _, fld = _key_path(root, loc)
            desc = fld.description if fld is not None else None
            if kind in ("literal_error", "enum"):
                what = fld.title if fld is not None and fld.title else "value"
                text = f"unknown {what} {e['input']!r}; expected {e['ctx']['expected']}"
                desc = None
            elif kind in _TABLE_TYPES:
                text, desc = f"must be a table, was {e['input']!r}", None
            elif kind in _ARRAY_TYPES:
                text = f"must be an array, was {e['input']!r}"
            else:
                text = f"{raw.removeprefix('Value error, ')}, was {e['input']!r}"
        # errors of one path are the members of a union (their tags are not in the path)
        entry = found.setdefault(
            key or path,
            {"path": path, "texts": [], "raws": [], "input": e.get("input"), "desc": desc},
        )
        entry["texts"].append(text)
        entry["raws"].append(raw)
    parts = []
    for entry in found.values():
        if len(entry["texts"]) == 1:
            text = entry["texts"][0]
        else:  # one message naming what each member accepts
            wants = dict.fromkeys(r.removeprefix("Input should be ") for r in entry["raws"])
            text = f"Input should be {' or '.join(wants)}, was {entry['input']!r}"
        desc = f" ({entry['desc']})" if entry["desc"] else ""
        parts.append(f"{entry['path']}: {text}{desc}")
    if len(parts) > _MAX_LISTED:
        parts[_MAX_LISTED:] = [f"and {len(parts) - _MAX_LISTED} more"]
    return "; ".join(parts)


# ------------------------------------------------------------------------------------------
# Cases
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CommissioningCase:
    """The teach-in drive of one vehicle: its monitor checkpoint starts every case of it.

    Attributes
    ----------
    scenario, load : str
    speed_kmh : float or None
        Manoeuvre speed, km/h (None for a city route).
    seed : int
        The vehicle's seed: its sensors' constants and its commissioning routes and noise.
    drive : DriveSpec
    commissioning : CommissioningSpec
    monitor : tuple of (str, value)
        Monitor configuration overrides (:func:`monitor_config`), sorted by key.
    """

    scenario: str
    load: str
    speed_kmh: float | None
    seed: int
    drive: DriveSpec
    commissioning: CommissioningSpec
    monitor: tuple = ()
    kind: str = "commissioning"

    def to_dict(self) -> dict:
        return _asdict(self)


@dataclass(frozen=True, slots=True)
class MonitorCase:
    """One case of a monitor campaign (deterministic given its fields; seeds derived from
    ``seed`` and ``replicate`` with :class:`numpy.random.SeedSequence`).

    Attributes
    ----------
    scenario, load : str
    speed_kmh : float or None
        Manoeuvre speed, km/h (None for a city route).
    fault_kind : str
        A :class:`~articulation.simulator.faults.FaultKind` value, or ``"none"`` (nominal run).
    target : str
        Fault target id ("" for a nominal run).
    severity_label : str
        How the severity was written in the spec (``"warning"``, ``"2deg"``, ...), for grouping.
    fault : str
        Canonical fault text (:func:`~articulation.simulator.faults.format_fault`, SI; onset and
        wear rate included), "" for a nominal run. Onset is in case time: s after the end of the
        commissioning drive.
    seed : int
        Vehicle seed (shared with the commissioning drive: the same bus).
    replicate : int
        Index of the drive of this vehicle: the fault runs and nominal replicate 0 of a seed drive
        the same routes with the same noise (paired comparison); other replicates drive others.
    duration_s : float
        Driving time of the case, s (whole trips).
    drive, commissioning, monitor
        As in :class:`CommissioningCase`.
    """

    scenario: str
    load: str
    speed_kmh: float | None
    fault_kind: str
    target: str
    severity_label: str
    fault: str
    seed: int
    replicate: int
    duration_s: float
    drive: DriveSpec
    commissioning: CommissioningSpec
    monitor: tuple = ()
    kind: str = "monitor"

    def to_dict(self) -> dict:
        return _asdict(self)

    @property
    def nominal(self) -> bool:
        return self.fault_kind == "none"

    def fault_object(self) -> Fault | None:
        """The fault as a :class:`~articulation.simulator.faults.Fault` (None if nominal)."""
        return parse_fault(self.fault) if self.fault else None


@dataclass(frozen=True, slots=True)
class PaperCase:
    """One case of the paper's Table 2 matrix (:class:`articulation.campaigns.paper.CaseKey`)."""

    load: str
    manoeuvre: str
    speed_kmh: float
    strategy: str
    paper_literal_tyres: bool = False
    kind: str = "paper"

    def to_dict(self) -> dict:
        return _asdict(self)


def _plain(value):
    """A case's canonical JSON-ready form: dataclasses and the spec sections' models as dicts of
    their fields, tuples as lists (dicts and lists inside [monitor] values stay as read)."""
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, BaseModel):
        return {name: _plain(getattr(value, name)) for name in type(value).model_fields}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


def _asdict(obj) -> dict:
    return _plain(obj)


def case_from_dict(d: dict):
    """Inverse of ``case.to_dict()`` for the three case types."""
    kind: Any = d.get("kind")  # whatever the stored record holds
    try:
        if kind == "paper":
            return PaperCase(**d)
        drive = _stored_section(DriveSpec, d["drive"])
        comm = _stored_section(CommissioningSpec, d["commissioning"])
        mon = tuple((k, v) for k, v in d.get("monitor", ()))
        rest = {k: v for k, v in d.items() if k not in ("drive", "commissioning", "monitor")}
        cls = {"monitor": MonitorCase, "commissioning": CommissioningCase}[kind]
        return cls(**rest, drive=drive, commissioning=comm, monitor=mon)
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"not a stored campaign case ({exc}): {d!r}"[:300]) from None


def _stored_section(model: type[BaseModel], data):
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise TypeError(_error_text(exc, model)) from None


def case_key(case) -> str:
    """Stable name of a case: the first 16 hex digits of the SHA-256 of its canonical JSON."""
    text = json.dumps(case.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def commissioning_of(case: MonitorCase) -> CommissioningCase:
    """The commissioning drive a monitor case starts from (same vehicle, drive and monitor)."""
    return CommissioningCase(
        case.scenario,
        case.load,
        case.speed_kmh,
        case.seed,
        case.drive,
        case.commissioning,
        case.monitor,
    )


# ------------------------------------------------------------------------------------------
# Severities against the wear limits
# ------------------------------------------------------------------------------------------

_MECHANICAL = {"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear"}
_LIMIT_EXPR = re.compile(
    r"^\s*(?:(?P<factor>[0-9.eE+-]+)\s*\*\s*)?(?P<limit>warning|action|stop)\s*$"
    r"|^\s*mid\(\s*(?P<a>warning|action|stop)\s*,\s*(?P<b>warning|action|stop)\s*\)\s*$"
)


def _severity_at_wear(params: MemberParameters, quantity: float) -> float:
    """Severity (fault unit) at which the member's wear quantity equals ``quantity`` (SI)."""
    if params.wear_limits is None:
        raise ParameterError(f"{params.member} has no wear limits")
    q = params.wear_limits.quantity
    sev = quantity - params.clearance_new_m if q in ("radial_play_m", "lost_motion_m") else quantity
    if sev < 0 or not math.isclose(
        float(wear_quantity(params, sev)), quantity, rel_tol=1e-9, abs_tol=1e-12
    ):
        raise ParameterError(f"{params.member}: no severity gives wear {quantity!r} ({q})")
    return float(sev)


def resolve_severity(kind: str, target: str, text: float | str) -> float:
    """A severity from the spec, in the fault kind's SI unit.

    Parameters
    ----------
    kind : str
        Fault kind (:class:`~articulation.simulator.faults.FaultKind` value).
    target : str
        Component or channel id.
    text : float or str
        A number (SI), a quantity with a unit (``"0.8mm"``, parsed by
        :func:`~articulation.simulator.faults.parse_fault`), or -- for the mechanical kinds -- a
        limit expression ``[FACTOR*]LIMIT`` or ``mid(LIMIT,LIMIT)`` with LIMIT one of warning,
        action, stop of the member's :class:`~articulation.simulator.joint_mechanics.WearLimits`
        (the wear quantity there, converted back to the fault's severity).

    Returns
    -------
    float
    """
    if isinstance(text, bool):
        raise ParameterError(f"severity of {kind} must be a number or text, was {text!r}")
    if isinstance(text, int | float):
        return float(text)
    m = _LIMIT_EXPR.match(str(text))
    if m:
        if kind not in _MECHANICAL or target not in MEMBER_IDS:
            raise ParameterError(
                f"severity {text!r}: wear-limit expressions apply to the "
                f"member faults only, not {kind} on {target!r}"
            )
        params = default_member_parameters(target)
        lim = params.wear_limits
        if m.group("limit"):
            factor = float(m.group("factor")) if m.group("factor") else 1.0
            quantity = factor * getattr(lim, m.group("limit"))
        else:
            quantity = 0.5 * (getattr(lim, m.group("a")) + getattr(lim, m.group("b")))
        return _severity_at_wear(params, quantity)
    return cast(float, parse_fault(f"{kind}:{target}={text}").severity)


def _wear_rate(
    kind: FaultKind, target: str, severity: float, onset_s: float, duration_s: float, text
) -> float:
    """Wear rate, severity unit per s: a number (SI), text with a unit per time (``"1mm/h"``),
    or ``"LIMIT@FRACTION"``: reach that wear limit after FRACTION of the time after onset."""
    if isinstance(text, int | float) and not isinstance(text, bool):
        return float(text)
    text = str(text).strip()
    m = re.match(r"^(warning|action|stop)\s*@\s*([0-9.]+)$", text)
    if m:
        goal = resolve_severity(kind, target, m.group(1))
        frac = float(m.group(2))
        span = (duration_s - onset_s) * frac
        if not (0 < frac <= 1 and span > 0 and goal > severity):
            raise ParameterError(
                f"wear rate {text!r}: need 0 < fraction <= 1, onset before the "
                f"end and a limit above the starting severity"
            )
        return (goal - severity) / span
    base = format_fault(Fault(kind, target, 0.0, severity))
    return parse_fault(f"{base},rate={text}").wear_rate_per_s


# ------------------------------------------------------------------------------------------
# The campaign spec
# ------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A parsed campaign spec (see the module docstring and ``docs/campaigns.md``): the
    validated tables in the form the expansion, the runner and the scoring read."""

    name: str
    kind: str
    description: str = ""
    seeds: tuple[int, ...] = (0,)
    loads: tuple[str, ...] = ("empty",)
    speeds_kmh: tuple[float | None, ...] = (None,)
    duration_s: float = 1200.0
    drive: DriveSpec = field(default_factory=DriveSpec)
    commissioning: CommissioningSpec = field(default_factory=CommissioningSpec)
    nominal_replicates: int = 1
    faults: tuple[FaultAxis, ...] = ()
    explicit: tuple[ExplicitCase, ...] = ()
    monitor: tuple = ()
    scoring: ScoringOptions = field(default_factory=ScoringOptions)
    report: dict = field(default_factory=dict)
    paper: _PaperTable = field(default_factory=_PaperTable)
    source: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The spec as read (the TOML document), for the manifest."""
        return self.source


def spec_from_dict(doc: dict) -> CampaignSpec:
    """Validate a TOML document (as a dict) into a :class:`CampaignSpec`, every case expanded;
    ConfigError names the offending keys."""
    try:
        d = SpecDocument.model_validate(doc)
    except ValidationError as exc:
        raise ConfigError(f"campaign spec: {_error_text(exc, SpecDocument)}") from None
    c = d.campaign
    common: dict[str, Any] = {
        "name": c.name,
        "kind": c.kind,
        "description": c.description,
        "scoring": d.scoring,
        "report": d.report.model_dump(exclude_unset=True),
        "source": doc,
    }
    if c.kind == "paper":
        return CampaignSpec(**common, paper=d.paper)
    spec = CampaignSpec(
        **common,
        seeds=c.seed_values(),
        loads=c.loads,
        speeds_kmh=c.speed_values(),
        duration_s=c.duration_s,
        drive=d.drive,
        commissioning=d.commissioning,
        nominal_replicates=d.nominal.replicates,
        faults=d.faults,
        explicit=d.cases,
        monitor=tuple(sorted(d.monitor.items())),
    )
    monitor_config(spec.monitor)  # the overrides, against MonitorConfig
    expand_cases(spec)  # every fault, against the fault grammar and the wear limits
    return spec


def spec_path(path_or_name: str | Path) -> Path:
    """The TOML file a spec argument names, one way only (see :func:`load_spec`).

    A ``Path``, or a string ending in ``.toml`` or holding a path separator, is a file path. A
    bare name is the shipped spec of that name if there is one, else a file of that name. A
    directory is never a spec, so a directory ``./smoke`` (an earlier ``--out smoke``) does not
    hide the shipped ``smoke``; a bare name that is both a shipped spec and a file here is
    refused as ambiguous (``./smoke`` names the file).
    """
    text = str(path_or_name)
    p = Path(text)
    seps = {sep for sep in ("/", os.sep, os.altsep) if sep is not None}
    if isinstance(path_or_name, Path) or text.endswith(".toml") or any(s in text for s in seps):
        if p.is_dir():
            raise ConfigError(f"campaign spec {text!r} is a directory, not a TOML file")
        if not p.is_file():
            raise ConfigError(f"campaign spec file {text!r} does not exist")
        return p
    shipped = Path(str(resources.files("articulation.campaigns") / _SPEC_DIR / f"{text}.toml"))
    if shipped.is_file():
        if p.is_file():
            raise ConfigError(
                f"campaign spec {text!r} is ambiguous: both a shipped spec and a "
                f"file here; write ./{text} for the file"
            )
        return shipped
    if p.is_file():
        return p
    known = sorted(q.stem for q in shipped.parent.glob("*.toml"))
    here = " (a directory of that name is not a spec)" if p.is_dir() else ""
    raise ConfigError(
        f"no campaign spec {text!r}: no such file and no shipped spec of that "
        f"name{here}; shipped: {known}"
    )


def load_spec(path_or_name: str | Path) -> CampaignSpec:
    """Read a spec from a TOML file, or a shipped one by name (``table2``, ``detection``,
    ``smoke``); :func:`spec_path` says which."""
    p = spec_path(path_or_name)
    try:
        doc = tomllib.loads(p.read_text())
    except OSError as exc:
        raise ConfigError(f"cannot read campaign spec {str(path_or_name)!r}: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"campaign spec {str(p)!r} is not valid TOML: {exc}") from None
    try:
        return spec_from_dict(doc)
    except ParameterError as exc:
        raise ConfigError(f"campaign spec {str(p)!r}: {exc}") from None


def shipped_spec_path(name: str) -> Path:
    """Path of a spec shipped in ``articulation/campaigns/specs``."""
    p = Path(str(resources.files("articulation.campaigns") / _SPEC_DIR / f"{name}.toml"))
    if not p.exists():
        known = sorted(q.stem for q in p.parent.glob("*.toml"))
        raise ConfigError(f"no shipped campaign spec {name!r}; shipped: {known}")
    return p


# ------------------------------------------------------------------------------------------
# Expansion
# ------------------------------------------------------------------------------------------


def expand_cases(spec: CampaignSpec) -> list:
    """Every case of a spec, in a deterministic order (fault blocks, then explicit cases, then
    the nominal runs); duplicates are dropped.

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
    for i, ax in enumerate(spec.faults):
        for scen_speed, load, target, sev, onset, rate, seed in itertools.product(
            spec.speeds_kmh,
            spec.loads,
            ax.targets,
            ax.severities,
            ax.onsets_s,
            ax.wear_rates,
            spec.seeds,
        ):
            out.append(
                _fault_case(
                    spec, base, i, ax.kind, target, sev, onset, rate, load, scen_speed, seed, 0
                )
            )
    for i, ex in enumerate(spec.explicit):
        seed = spec.seeds[0] if ex.seed is None else ex.seed
        speed = spec.speeds_kmh[0] if ex.speed_kmh is None else ex.speed_kmh
        load = spec.loads[0] if ex.load is None else ex.load
        if ex.fault == "none":
            out.append(
                MonitorCase(
                    spec.drive.scenario,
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
                spec.drive.scenario,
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
    for speed, load, seed, rep in itertools.product(
        spec.speeds_kmh, spec.loads, spec.seeds, range(spec.nominal_replicates)
    ):
        out.append(
            MonitorCase(spec.drive.scenario, load, speed, "none", "", "none", "", seed, rep, **base)
        )
    seen, unique = set(), []
    for c in out:
        k = case_key(c)
        if k not in seen:
            seen.add(k)
            unique.append(c)
    return unique


def _fault_case(spec, base, i, kind, target, sev, onset, rate, load, speed, seed, rep):
    """One case of the ``i``-th fault block; a failure names the block and its values (the
    fault module's message does not say whether the target or the severity is at fault)."""
    where = f"faults[{i}]"
    try:
        value = resolve_severity(kind, target, sev) if sev is not None else None
        f = Fault(kind, target, onset, value)
    except ParameterError as exc:
        raise _err(where, f"{kind} on {target!r}, severity {sev!r}: {exc}") from None
    try:
        w = _wear_rate(kind, target, cast(float, f.severity), onset, spec.duration_s, rate)
        f = Fault(kind, target, onset, f.severity, wear_rate_per_s=w)
    except ParameterError as exc:
        raise _err(f"{where}.wear_rates", f"{rate!r} for {kind} on {target!r}: {exc}") from None
    label = "default" if sev is None else str(sev)
    if w:
        label += f" +{rate}"
    return MonitorCase(
        spec.drive.scenario,
        load,
        speed,
        f.kind.value,
        cast(str, f.target),
        label,
        format_fault(f),
        int(seed),
        rep,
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


# ------------------------------------------------------------------------------------------
# Monitor configuration overrides
# ------------------------------------------------------------------------------------------


def monitor_config(overrides: Iterable[tuple[str, Any]] = ()) -> MonitorConfig:
    """A :class:`~articulation.signal.monitor.MonitorConfig` with dotted-key overrides.

    Parameters
    ----------
    overrides : iterable of (str, value)
        ``"wear_on_delay_s"``, or a nested field such as ``"baseline.n_samples"`` or
        ``"displacement.min_snr"``; values in the field's unit.

    Returns
    -------
    MonitorConfig
    """
    from articulation.signal.monitor import MonitorConfig

    tree: dict = {}
    for key, value in overrides:
        node = tree
        *head, leaf = str(key).split(".")
        for part in head:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise _err(f"monitor.{key}", "sets a field inside a value")
        node[leaf] = value
    try:
        return _replace_tree(MonitorConfig(), tree)
    except (TypeError, AttributeError, ParameterError) as exc:
        raise _err("[monitor]", f"cannot apply {dict(overrides)!r}: {exc}") from None


def _replace_tree(obj, tree: dict):
    """``dataclasses.replace`` of every field in ``tree`` at once (so cross-field checks see
    the new values together), recursing into nested dataclass sections."""
    names = {f.name for f in dataclasses.fields(obj)}
    changes = {}
    for name, value in tree.items():
        if name not in names or name == "limits":
            raise AttributeError(f"no settable field {name!r} in {type(obj).__name__}")
        old = getattr(obj, name)
        if isinstance(value, dict):
            if not dataclasses.is_dataclass(old):
                raise AttributeError(f"{name!r} is not a section")
            changes[name] = _replace_tree(old, value)
            continue
        if dataclasses.is_dataclass(old):
            raise AttributeError(f"{name!r} is a section; set one of its fields")
        if isinstance(old, float) and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if old is not None and type(old) is not type(value):
            raise TypeError(f"{name!r} expects {type(old).__name__}, got {value!r}")
        changes[name] = value
    return dataclasses.replace(obj, **changes)


# ------------------------------------------------------------------------------------------
# Writing a spec back (stdlib tomllib only reads)
# ------------------------------------------------------------------------------------------


def _check_finite(doc) -> None:
    """TOML has inf and nan, but a spec never needs them: a non-finite value is a mistake."""
    if isinstance(doc, dict):
        for v in doc.values():
            _check_finite(v)
    elif isinstance(doc, list | tuple):
        for v in doc:
            _check_finite(v)
    elif isinstance(doc, float) and not math.isfinite(doc):
        raise ConfigError(f"a spec value must be finite, was {doc!r}")


def dump_toml(doc: dict) -> str:
    """A spec document (tables of scalars and lists; arrays of tables) as TOML text that
    :func:`tomllib.loads` reads back equal (tomli-w: TOML 1.0 string escaping and quoting of
    keys done right)."""
    _check_finite(doc)
    try:
        return tomli_w.dumps(doc)
    except TypeError as exc:
        raise ConfigError(f"cannot write the spec to TOML: {exc}") from None
