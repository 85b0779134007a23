"""The spec document: one pydantic model per TOML table, and the vocabulary of its choices.

:class:`SpecDocument` has the tables ``[campaign]``, ``[drive]`` (:class:`DriveSpec`),
``[conditions]`` (:class:`ConditionsSpec`, the distribution each trip draws its drive conditions
from), ``[commissioning]`` (:class:`CommissioningSpec`), ``[nominal]``, ``[[faults]]``
(:class:`FaultAxis`), ``[[combined]]`` (:class:`CombinedAxis`, two faults at once),
``[[cases]]`` (:class:`ExplicitCase`), ``[monitor]``, ``[scoring]`` (:class:`ScoringOptions`),
``[report]``, ``[paper]`` and ``[redraw]`` (what a fresh draw was drawn from);
``SpecDocument.model_json_schema()`` writes it out. Every table forbids unknown keys and takes
values without coercion (a string never passes as a number, a number never as a string; an int
passes as a float); bounds, units and choices are in the field definitions, rules between fields
in model validators. Rules owned elsewhere are checked when
:func:`~articulation.campaigns.spec.spec_from_dict` expands every case: the fault grammar,
targets and severity ranges (:mod:`articulation.simulator.faults`), the wear-limit ladder
(:mod:`articulation.campaigns.spec.severity`) and the ``[monitor]`` overrides
(:class:`articulation.signal.monitor.MonitorConfig`). A bad spec raises one
:class:`~articulation.errors.ConfigError` naming each offending key path (indices from 0) and
what was expected (:mod:`articulation.campaigns.spec.messages`): ``campaign spec:
faults[2].onsets_s[0]: Input should be greater than or equal to 0, was -5 (onset, s of case time
after the commissioning drive)``.
"""

from __future__ import annotations

import functools
import itertools
import json
from typing import Annotated, Any, Literal, Self, TypeVar, get_args

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    model_validator,
)

from articulation.campaigns.spec.protocol import seed_rule_violation
from articulation.simulator.faults import FaultKind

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
# Drive profiles a trip may draw, the keys of simulator.profiles.DRIVE_PROFILES (written out for
# the same reason; test_conditions.py keeps the two equal); loads of a trip: Table 1 empty, half
# the passengers (vehicle_for_load("part")) and Table 1 loaded
_Profile = Literal["city", "suburban", "lane_changes", "depot"]
_TripLoad = Literal["empty", "part", "loaded"]
# the roles of protocol.ROLES (test_protocol.py keeps the two equal)
_Role = Literal["development", "tuning", "held_out"]
SCENARIOS: tuple[str, ...] = get_args(_Scenario)
LOADS: tuple[_Load, ...] = get_args(_Load)
ROAD_CLASSES: tuple[str, ...] = get_args(_RoadClass)
PROFILES: tuple[str, ...] = get_args(_Profile)
TRIP_LOADS: tuple[str, ...] = get_args(_TripLoad)
#: How a fault block or a combined block asks for its onsets to be drawn (``[conditions]
#: onsets_s``) instead of listing them.
DRAWN = "drawn"
_STRATEGIES: tuple[_Strategy, ...] = get_args(_Strategy)
_LIMITS: tuple[_Limit, ...] = get_args(_Limit)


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
_Weight = Annotated[float, Field(ge=0)]
_Band = Annotated[tuple[_Kmh, _Kmh], Field(strict=False)]


def _number_or_word(value: Any) -> str:
    return "word" if isinstance(value, str) else "number"


# an onset: s of case time, or "drawn" from [conditions] onsets_s; the discriminator validates
# one member only, so a bad number is told its bound and a bad word the word expected
_Onset = Annotated[
    Annotated[Annotated[float, Field(ge=0)], Tag("number")]
    | Annotated[Literal["drawn"], Tag("word")],
    Discriminator(_number_or_word),
]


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
    onsets_s: _Axis[_Onset] = Field(
        (0.0,),
        description="onset, s of case time after the commissioning drive, or 'drawn' from "
        "[conditions] onsets_s",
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


class CombinedPart(_Table):
    """One fault of a ``[[combined]]`` pair: kind, target, severity and wear rate written as in
    a ``[[faults]]`` block (one value each; the onset is the pair's)."""

    kind: FaultKind = Field(
        strict=False, title="fault kind", description="a FaultKind of articulation.simulator.faults"
    )
    target: str | None = Field(
        None, description="component or channel id; default: the bearing (bearing_play only)"
    )
    severity: _NumberOrText | None = Field(
        None,
        description="SI number, quantity with a unit or wear-limit expression; default: the "
        "kind's own",
    )
    wear_rate: _NumberOrText = Field(
        0.0, description="severity growth per s (SI), per time with a unit, or 'LIMIT@FRACTION'"
    )

    @model_validator(mode="after")
    def _bearing_by_default(self) -> Self:
        if self.target is None and self.kind != "bearing_play":
            raise _RuleError(("target",), f"needs a target ({self.kind})")
        return self

    def target_id(self) -> str:
        return "bearing" if self.target is None else self.target


class CombinedAxis(_Table):
    """``[[combined]]``: two faults at once, from the same onset, on every vehicle of the spec
    (the product of the seeds, the loads and ``onsets_s`` is taken)."""

    faults: Annotated[tuple[CombinedPart, ...], Field(strict=False, min_length=2, max_length=2)] = (
        Field(description="the two faults of the pair")
    )
    onsets_s: _Axis[_Onset] = Field(
        (0.0,),
        description="onset of both faults, s of case time after the commissioning drive, or "
        "'drawn' from [conditions] onsets_s",
    )
    label: str | None = Field(
        None, description="severity label for grouping; default: both faults' severities"
    )

    @model_validator(mode="after")
    def _two_faults(self) -> Self:
        a, b = self.faults
        if (a.kind, a.target_id()) == (b.kind, b.target_id()):
            raise _RuleError(("faults",), f"two {a.kind} faults on {a.target_id()!r}: write one")
        return self


class ProfileConditions(_Table):
    """``[conditions.profiles.<name>]``: how often a trip drives this profile and at which
    speed bands."""

    weight: _Weight = Field(description="relative weight of the profile among the profiles")
    speed_bands_kmh: Annotated[tuple[_Band, ...], Field(strict=False, min_length=1)] = Field(
        description="speed bands of the profile, km/h [low, high]; a trip draws one uniformly"
    )

    @model_validator(mode="after")
    def _bands_increase(self) -> Self:
        for i, (lo, hi) in enumerate(self.speed_bands_kmh):
            if lo > hi:
                raise _RuleError(("speed_bands_kmh", i), f"need low <= high, was {[lo, hi]}")
        return self


class ConditionsSpec(_Table):
    """``[conditions]``: the distribution every trip of a case (and of commissioning) draws its
    drive conditions from (``docs/campaigns.md``, "The conditions distribution").

    Per trip, in this order: the profile by ``profiles.<name>.weight``; one of its
    ``speed_bands_kmh`` uniformly; the ISO 8608 road class by ``road_classes`` among the classes
    whose ``road_class_max_kmh`` (no limit if absent) is at least the band's top speed (weights
    renormalised over those); the load by ``loads``, independently. Weights are relative (need
    not sum to 1) and the draw walks the vocabularies in their fixed order (:data:`PROFILES`,
    :data:`ROAD_CLASSES`, :data:`TRIP_LOADS`), not the order written. The generator is
    ``SeedSequence((seed, vehicle seed), spawn_key=(phase, replicate, trip))``
    (:func:`~articulation.campaigns.spec.draw_trip_conditions`). An onset written ``"drawn"``
    is drawn once per case, uniform on the whole seconds of ``onsets_s``.
    """

    seed: _Seed = Field(description="seed of the conditions' draws, with the vehicle seed")
    profiles: Annotated[dict[_Profile, ProfileConditions], Field(min_length=1)] = Field(
        title="drive profile", description="drive profiles with their weights and speed bands"
    )
    road_classes: Annotated[dict[_RoadClass, _Weight], Field(min_length=1)] = Field(
        title="road class", description="ISO 8608 road classes with their relative weights"
    )
    loads: Annotated[dict[_TripLoad, _Weight], Field(min_length=1)] = Field(
        title="trip load", description="loads with their relative weights"
    )
    road_class_max_kmh: dict[_RoadClass, _Kmh] = Field(
        default_factory=dict,
        title="road class",
        description="highest band top speed a road class is drawn with, km/h",
    )
    onsets_s: tuple[Annotated[float, Field(ge=0, multiple_of=1)], ...] | None = Field(
        None,
        strict=False,
        min_length=2,
        max_length=2,
        description="[first, last] onset a 'drawn' onset takes, whole s of case time",
    )

    def __hash__(self) -> int:  # its dicts are not hashable; its JSON form is canonical
        return hash(json.dumps(self.plain, sort_keys=True))

    @functools.cached_property
    def plain(self) -> dict:
        """The table as plain JSON data (tuples as lists), computed once: every case of a spec
        carries it into its canonical form and key."""
        return self.model_dump(mode="json")

    @model_validator(mode="after")
    def _something_to_draw(self) -> Self:
        for name, table in (("road_classes", self.road_classes), ("loads", self.loads)):
            if not any(w > 0 for w in table.values()):
                raise _RuleError((name,), "needs a positive weight")
        if not any(p.weight > 0 for p in self.profiles.values()):
            raise _RuleError(("profiles",), "needs a profile of positive weight")
        for name, p in self.profiles.items():
            if p.weight <= 0:
                continue
            for i, band in enumerate(p.speed_bands_kmh):
                if not any(w > 0 for w in self.road_classes_at(band[1]).values()):
                    raise _RuleError(
                        ("profiles", name, "speed_bands_kmh", i),
                        f"no road class of positive weight may be drawn at {band[1]} km/h "
                        f"(road_class_max_kmh {self.road_class_max_kmh})",
                    )
        if self.onsets_s is not None and self.onsets_s[0] > self.onsets_s[1]:
            raise _RuleError(("onsets_s",), f"need first <= last, was {list(self.onsets_s)}")
        return self

    def road_classes_at(self, top_kmh: float) -> dict[str, float]:
        """The road classes (and weights) a trip of a band with top speed ``top_kmh`` (km/h)
        may draw, in the order of :data:`ROAD_CLASSES`."""
        return {
            c: self.road_classes[c]
            for c in ROAD_CLASSES
            if c in self.road_classes and top_kmh <= self.road_class_max_kmh.get(c, float("inf"))
        }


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
    role: _Role = Field(
        "development",
        title="role",
        description="what the spec is for in the evaluation protocol; its seeds follow the role",
    )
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
    duration_s: float | None = Field(
        None,
        gt=0,
        description="driving time per nominal run, s, in whole trips; default: campaign.duration_s",
    )


class _RedrawTable(_Table):
    """``[redraw]``: written by ``campaign run --redraw SEED`` into a freshly drawn spec: the
    seed it was drawn with and what the spec had before."""

    seed: _Seed = Field(description="the --redraw seed")
    spec: str = Field(description="name of the spec that was redrawn")
    seeds: _Array[_Seed] = Field(description="that spec's vehicle seeds")
    conditions_seed: _Seed | None = Field(None, description="that spec's conditions seed")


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
    conditions: ConditionsSpec | None = None
    nominal: _NominalTable = _NominalTable()
    faults: _Array[FaultAxis] = ()
    combined: _Array[CombinedAxis] = ()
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
    redraw: _RedrawTable | None = None

    @model_validator(mode="after")
    def _seeds_follow_the_role(self) -> Self:
        bad = seed_rule_violation(
            self.campaign.role, self.campaign.seed_values(), self.redraw is not None
        )
        if bad is not None:
            raise _RuleError(("campaign", "seeds"), f"role {self.campaign.role!r}: {bad}")
        return self

    @model_validator(mode="after")
    def _monitor_campaign_rules(self) -> Self:
        c, drive = self.campaign, self.drive
        if c.kind != "monitor":
            for name in ("conditions", "combined"):
                if getattr(self, name):
                    raise _RuleError((name,), "is for monitor campaigns only")
            return self
        self._conditions_rules()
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
        nominal_s = self.nominal.duration_s
        if nominal_s is not None and not (
            nominal_s >= drive.trip_s and (nominal_s / drive.trip_s).is_integer()
        ):
            raise _RuleError(
                ("nominal", "duration_s"),
                f"must be a whole number of trips of {drive.trip_s} s, was {nominal_s}",
            )
        for table, i, j, onset in self._onsets():
            if not isinstance(onset, str) and onset >= c.duration_s:  # "drawn" lies inside
                raise _RuleError(
                    (table, i, "onsets_s", j),
                    f"onset {onset} s must lie "
                    f"before the end of the case, campaign.duration_s = "
                    f"{c.duration_s} s",
                )
        if not (self.faults or self.combined or self.cases or self.nominal.replicates):
            raise _RuleError(
                ("nominal", "replicates"),
                "the spec has no cases: no [[faults]], no [[combined]], no [[cases]] and no "
                "nominal runs",
            )
        return self

    def _onsets(self) -> list[tuple[str, int, int, float | str]]:
        """(table, block index, onset index, onset) of every fault and combined block."""
        axes: list[tuple[str, tuple[FaultAxis | CombinedAxis, ...]]] = [
            ("faults", self.faults),
            ("combined", self.combined),
        ]
        return [
            (table, i, j, onset)
            for table, blocks in axes
            for i, axis in enumerate(blocks)
            for j, onset in enumerate(axis.onsets_s)
        ]

    def _conditions_rules(self) -> None:
        """With ``[conditions]`` every trip draws its profile, speed band, road class and load,
        so the keys that would fix them are left out; a ``"drawn"`` onset needs the range."""
        cond, c = self.conditions, self.campaign
        drawn = [(table, i, j) for table, i, j, onset in self._onsets() if onset == DRAWN]
        if cond is None:
            if drawn:
                raise _RuleError(drawn[0][:2] + ("onsets_s", drawn[0][2]), "needs [conditions]")
            return
        for table, keys in (
            ("drive", ("scenario", "speed_band_kmh", "road_class")),
            ("campaign", ("loads", "speeds_kmh")),
        ):
            for key in keys:
                if key in getattr(self, table).model_fields_set:
                    raise _RuleError(
                        (table, key),
                        "each trip draws it from [conditions]; leave it out",
                    )
        for i, ex in enumerate(self.cases):
            for key in ("load", "speed_kmh"):
                if key in ex.model_fields_set:
                    raise _RuleError(
                        ("cases", i, key), "each trip draws it from [conditions]; leave it out"
                    )
        if drawn and cond.onsets_s is None:
            raise _RuleError(("conditions", "onsets_s"), "needed by the 'drawn' onsets")
        if cond.onsets_s is not None and cond.onsets_s[1] >= c.duration_s:
            raise _RuleError(
                ("conditions", "onsets_s"),
                f"the last onset must lie before the end of the case, campaign.duration_s = "
                f"{c.duration_s} s, was {cond.onsets_s[1]}",
            )
