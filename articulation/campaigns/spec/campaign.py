"""A parsed campaign spec: :class:`CampaignSpec`, the validated tables in the form the
expansion, the runner and the scoring read."""

from __future__ import annotations

from dataclasses import dataclass, field

from articulation.campaigns.spec.document import (
    CombinedAxis,
    CommissioningSpec,
    ConditionsSpec,
    DriveSpec,
    ExplicitCase,
    FaultAxis,
    ScoringOptions,
    _PaperTable,
    _RedrawTable,
)


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A parsed campaign spec (see the module docstring and ``docs/campaigns.md``): the
    validated tables in the form the expansion, the runner and the scoring read."""

    name: str
    kind: str
    description: str = ""
    role: str = "development"
    seeds: tuple[int, ...] = (0,)
    loads: tuple[str, ...] = ("empty",)
    speeds_kmh: tuple[float | None, ...] = (None,)
    duration_s: float = 1200.0
    drive: DriveSpec = field(default_factory=DriveSpec)
    #: the distribution each trip draws its conditions from; None: every trip drives ``drive``
    conditions: ConditionsSpec | None = None
    commissioning: CommissioningSpec = field(default_factory=CommissioningSpec)
    nominal_replicates: int = 1
    #: driving time of a nominal run, s (None: ``duration_s``)
    nominal_duration_s: float | None = None
    faults: tuple[FaultAxis, ...] = ()
    combined: tuple[CombinedAxis, ...] = ()
    explicit: tuple[ExplicitCase, ...] = ()
    monitor: tuple = ()
    scoring: ScoringOptions = field(default_factory=ScoringOptions)
    report: dict = field(default_factory=dict)
    paper: _PaperTable = field(default_factory=_PaperTable)
    #: what a fresh draw was drawn from (``campaign run --redraw``); None for a spec as written
    redraw: _RedrawTable | None = None
    source: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The spec as read (the TOML document), for the manifest."""
        return self.source
