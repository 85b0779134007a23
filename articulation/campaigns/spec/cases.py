"""The cases a spec expands into: frozen dataclasses whose JSON form is canonical, so that
:func:`case_key` (a hash of it) names the file a case's result is stored in and an interrupted
campaign can resume.

* :class:`MonitorCase`: one drive of a vehicle through the monitor, nominal, with one fault or
  with two at once (a combined case: the faults joined by :data:`COMBINED_SEP`);
* :class:`CommissioningCase`: the teach-in drive of a vehicle, whose monitor checkpoint starts
  every case of it (:func:`commissioning_of`);
* :class:`PaperCase`: one case of the paper's Table 2 matrix.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from articulation.campaigns.spec.document import CommissioningSpec, ConditionsSpec, DriveSpec
from articulation.campaigns.spec.messages import _error_text
from articulation.errors import ConfigError
from articulation.simulator.faults import Fault, parse_fault

#: How the fields of a combined case (``fault_kind``, ``target``, ``fault``, the default
#: ``severity_label``) join the values of its two faults: ``"valve_stuck_open + sensor_dropout"``.
#: The fault grammar never holds it (format_fault writes no spaces).
COMBINED_SEP = " + "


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
    conditions : ConditionsSpec or None
        The distribution every trip draws its drive conditions from (scenario and load are
        then ``"drawn"``); None: every trip drives ``drive`` with ``load``.
    """

    scenario: str
    load: str
    speed_kmh: float | None
    seed: int
    drive: DriveSpec
    commissioning: CommissioningSpec
    monitor: tuple = ()
    conditions: ConditionsSpec | None = None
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
        A :class:`~articulation.simulator.faults.FaultKind` value, or ``"none"`` (nominal run);
        for a combined case both kinds joined by :data:`COMBINED_SEP`.
    target : str
        Fault target id ("" for a nominal run; both, joined, for a combined case).
    severity_label : str
        How the severity was written in the spec (``"warning"``, ``"2deg"``, ...), for grouping.
    fault : str
        Canonical fault text (:func:`~articulation.simulator.faults.format_fault`, SI; onset and
        wear rate included), "" for a nominal run; both faults' texts, joined, for a combined
        case. Onset is in case time: s after the end of the commissioning drive.
    seed : int
        Vehicle seed (shared with the commissioning drive: the same bus).
    replicate : int
        Index of the drive of this vehicle: the fault runs and nominal replicate 0 of a seed drive
        the same routes with the same noise (paired comparison); other replicates drive others.
    duration_s : float
        Driving time of the case, s (whole trips).
    drive, commissioning, monitor, conditions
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
    conditions: ConditionsSpec | None = None
    kind: str = "monitor"

    def to_dict(self) -> dict:
        return _asdict(self)

    @property
    def nominal(self) -> bool:
        return self.fault_kind == "none"

    @property
    def combined(self) -> bool:
        """Whether the case carries two faults at once."""
        return COMBINED_SEP in self.fault

    def fault_objects(self) -> tuple[Fault, ...]:
        """The case's faults (none for a nominal run, two for a combined case)."""
        return tuple(parse_fault(f) for f in self.fault.split(COMBINED_SEP)) if self.fault else ()

    def fault_object(self) -> Fault | None:
        """The fault as a :class:`~articulation.simulator.faults.Fault` (None if nominal); a
        combined case has two (:meth:`fault_objects`)."""
        if self.combined:
            raise ConfigError(f"case {self.fault!r} has two faults; use fault_objects()")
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
    if isinstance(value, ConditionsSpec):  # computed once, the same for every case
        return copy.deepcopy(value.plain)
    if dataclasses.is_dataclass(value):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, BaseModel):
        return {name: _plain(getattr(value, name)) for name in type(value).model_fields}
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):  # [conditions] tables; a [monitor] value stays as read
        return {k: _plain(v) for k, v in value.items()}
    return value


def _asdict(obj) -> dict:
    d = _plain(obj)
    # a case without conditions has the canonical form (and key) it had before they existed
    if d.get("conditions", ...) is None:
        del d["conditions"]
    return d


def case_from_dict(d: dict):
    """Inverse of ``case.to_dict()`` for the three case types."""
    kind: Any = d.get("kind")  # whatever the stored record holds
    try:
        if kind == "paper":
            return PaperCase(**d)
        drive = _stored_section(DriveSpec, d["drive"])
        comm = _stored_section(CommissioningSpec, d["commissioning"])
        mon = tuple((k, v) for k, v in d.get("monitor", ()))
        cond = d.get("conditions")
        cond = None if cond is None else _stored_section(ConditionsSpec, cond)
        sections = ("drive", "commissioning", "monitor", "conditions")
        rest = {k: v for k, v in d.items() if k not in sections}
        cls = {"monitor": MonitorCase, "commissioning": CommissioningCase}[kind]
        return cls(**rest, drive=drive, commissioning=comm, monitor=mon, conditions=cond)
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
        case.conditions,
    )
