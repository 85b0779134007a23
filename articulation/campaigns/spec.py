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
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from articulation.errors import ConfigError, ParameterError
from articulation.simulator.faults import Fault, FaultKind, format_fault, parse_fault
from articulation.simulator.joint_mechanics import (
    MEMBER_IDS,
    MemberParameters,
    default_member_parameters,
    wear_quantity,
)

__all__ = [
    "SCENARIOS",
    "CampaignSpec",
    "CommissioningCase",
    "CommissioningSpec",
    "DriveSpec",
    "MonitorCase",
    "PaperCase",
    "ScoringOptions",
    "case_from_dict",
    "case_key",
    "commissioning_of",
    "dump_toml",
    "expand_cases",
    "load_spec",
    "monitor_config",
    "resolve_severity",
    "shipped_spec_path",
    "spec_from_dict",
]

#: Drive scenarios of a monitor campaign: a random mixed city route
#: (:func:`articulation.simulator.routes.city_route`) or one of the paper's manoeuvres
#: (spec section 10) repeated with straight running in between.
SCENARIOS = ("city", "lane-change", "turn-15m", "turn-30m", "straight")
LOADS = ("empty", "loaded")
_STRATEGIES = ("alg", "D0", "D1", "D2", "Dmax")
_LIMITS = ("warning", "action", "stop")
_SPEC_DIR = "specs"


def _err(where: str, message: str) -> ConfigError:
    return ConfigError(f"campaign spec: {where}: {message}")


# ------------------------------------------------------------------------------------------
# Spec sections
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class DriveSpec:
    """How every case of a monitor campaign drives (everything but the axes).

    Attributes
    ----------
    scenario : str
        One of :data:`SCENARIOS`.
    speed_band_kmh : (float, float)
        Cruising speed band of a city route, km/h.
    strategy : str
        Damping strategy of section 2.4 (``"alg"``) or a fixed level.
    road_class : str or None
        ISO 8608 road class of the base excitation (None: smooth road).
    trip_s : float
        Length of one trip, s: a case is driven as consecutive trips (separate vehicle runs, each
        with its own route) so that a long case never holds more than one trip in memory.
    gap_s : float
        Parked time between trips on the vehicle clock, s (integer, so every channel grid stays
        whole when the trips are placed one after another). Default 3600: every trip's streams
        start cold (package temperatures at ambient, gyro biases at their cold values, fresh
        drift states), which is what a bus parked for an hour delivers; the monitor sees the
        gap and restarts its sample-level estimators. With 0 the trips abut and the sensor
        errors jump at every trip boundary, which no real bus does (the fusion then reads the
        gyro-bias step as a primary-sensor fault).
    batch_s : float
        Length of the ingest batches fed to the monitor, s.
    """

    scenario: str = "city"
    speed_band_kmh: tuple[float, float] = (20.0, 60.0)
    strategy: str = "alg"
    road_class: str | None = "C"
    trip_s: float = 600.0
    gap_s: float = 3600.0
    batch_s: float = 10.0

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise _err("drive.scenario", f"must be one of {SCENARIOS}, was {self.scenario!r}")
        lo, hi = (float(v) for v in self.speed_band_kmh)
        if not (0 < lo <= hi <= 120):
            raise _err("drive.speed_band_kmh", f"need 0 < low <= high <= 120 km/h, was "
                                                f"{self.speed_band_kmh}")
        object.__setattr__(self, "speed_band_kmh", (lo, hi))
        if self.strategy not in _STRATEGIES:
            raise _err("drive.strategy", f"must be one of {_STRATEGIES}, was {self.strategy!r}")
        if not (self.trip_s >= 60 and float(self.trip_s).is_integer()):
            raise _err("drive.trip_s", f"must be a whole number of seconds >= 60, was "
                                       f"{self.trip_s}")
        if not (self.gap_s >= 0 and float(self.gap_s).is_integer()):
            raise _err("drive.gap_s", f"must be a whole number of seconds >= 0, was {self.gap_s}")
        if not (0 < self.batch_s <= 600 and (self.trip_s / self.batch_s).is_integer()):
            raise _err("drive.batch_s", f"must lie in (0, 600] s and divide trip_s, was "
                                        f"{self.batch_s}")
        for name in ("trip_s", "gap_s", "batch_s"):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True, slots=True)
class CommissioningSpec:
    """Teach-in drive of each vehicle before its cases (the monitor's baselines, section (d)4
    of the condition-monitoring note).

    Attributes
    ----------
    max_duration_s : float
        Longest commissioning drive, s; it stops at the end of the first trip after which every
        member's baseline is learnt, or here (members still unknown stay unknown in the cases).
    """

    max_duration_s: float = 7200.0

    def __post_init__(self) -> None:
        if not (self.max_duration_s >= 60 and math.isfinite(self.max_duration_s)):
            raise _err("commissioning.max_duration_s", f"must be >= 60 s, was "
                                                        f"{self.max_duration_s}")
        object.__setattr__(self, "max_duration_s", float(self.max_duration_s))


@dataclass(frozen=True, slots=True)
class ScoringOptions:
    """Scoring options (condition-monitoring note section (b), detection conventions).

    Attributes
    ----------
    confidence : float
        Two-sided confidence level of the Wilson and Poisson intervals.
    detect_levels : tuple of str
        Wear-alarm levels that count as a detection (other alarms always count).
    alpha, beta : float
        alpha-lambda accuracy cone (relative) and required probability mass (ProgPy semantics).
    lambdas : tuple of float
        Fractions of the time from the first prediction to the true end of life at which
        alpha-lambda is evaluated.
    roc_window : int
        Consecutive valid indicator windows whose median forms the sustained margin of the ROC.
    roc_thresholds : tuple of float
        Decision thresholds of the ROC sweep, as multiples of the monitor's warning threshold.
    """

    confidence: float = 0.95
    detect_levels: tuple[str, ...] = _LIMITS
    alpha: float = 0.2
    beta: float = 0.5
    lambdas: tuple[float, ...] = (0.25, 0.5, 0.75)
    roc_window: int = 5
    roc_thresholds: tuple[float, ...] = tuple(round(0.25 * k, 2) for k in range(1, 25))

    def __post_init__(self) -> None:
        if not 0.5 < self.confidence < 1:
            raise _err("scoring.confidence", f"must lie in (0.5, 1), was {self.confidence}")
        bad = [lv for lv in self.detect_levels if lv not in _LIMITS]
        if bad or not self.detect_levels:
            raise _err("scoring.detect_levels", f"must be a non-empty subset of {_LIMITS}, was "
                                                f"{self.detect_levels}")
        if not (0 < self.alpha < 1 and 0 < self.beta <= 1):
            raise _err("scoring.alpha/beta", f"need 0 < alpha < 1 and 0 < beta <= 1, were "
                                             f"{self.alpha}, {self.beta}")
        if not self.lambdas or any(not 0 <= lam < 1 for lam in self.lambdas):
            raise _err("scoring.lambdas", f"need values in [0, 1), was {self.lambdas}")
        if self.roc_window < 1:
            raise _err("scoring.roc_window", f"must be >= 1, was {self.roc_window}")
        th = tuple(float(x) for x in self.roc_thresholds)
        if len(th) < 2 or any(b <= a for a, b in itertools.pairwise(th)) or th[0] <= 0:
            raise _err("scoring.roc_thresholds", "need >= 2 positive, increasing values")
        object.__setattr__(self, "roc_thresholds", th)
        object.__setattr__(self, "detect_levels", tuple(self.detect_levels))
        object.__setattr__(self, "lambdas", tuple(float(x) for x in self.lambdas))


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


def _asdict(obj) -> dict:
    d = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            v = _asdict(v)
        elif isinstance(v, tuple):
            v = [list(x) if isinstance(x, tuple) else x for x in v]
        d[f.name] = v
    return d


def case_from_dict(d: dict):
    """Inverse of ``case.to_dict()`` for the three case types."""
    kind = d.get("kind")
    try:
        if kind == "paper":
            return PaperCase(**d)
        drive = DriveSpec(**{**d["drive"], "speed_band_kmh": tuple(d["drive"]["speed_band_kmh"])})
        comm = CommissioningSpec(**d["commissioning"])
        mon = tuple((k, v) for k, v in d.get("monitor", ()))
        rest = {k: v for k, v in d.items() if k not in ("drive", "commissioning", "monitor")}
        cls = {"monitor": MonitorCase, "commissioning": CommissioningCase}[kind]
        return cls(**rest, drive=drive, commissioning=comm, monitor=mon)
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"not a stored campaign case ({exc}): {d!r}"[:300]) from None


def case_key(case) -> str:
    """Stable name of a case: the first 16 hex digits of the SHA-256 of its canonical JSON."""
    text = json.dumps(case.to_dict(), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def commissioning_of(case: MonitorCase) -> CommissioningCase:
    """The commissioning drive a monitor case starts from (same vehicle, drive and monitor)."""
    return CommissioningCase(case.scenario, case.load, case.speed_kmh, case.seed, case.drive,
                             case.commissioning, case.monitor)


# ------------------------------------------------------------------------------------------
# Severities against the wear limits
# ------------------------------------------------------------------------------------------

_MECHANICAL = {"bearing_play", "metalastik_wear", "mount_wear", "bumper_wear"}
_LIMIT_EXPR = re.compile(
    r"^\s*(?:(?P<factor>[0-9.eE+-]+)\s*\*\s*)?(?P<limit>warning|action|stop)\s*$"
    r"|^\s*mid\(\s*(?P<a>warning|action|stop)\s*,\s*(?P<b>warning|action|stop)\s*\)\s*$")


def _severity_at_wear(params: MemberParameters, quantity: float) -> float:
    """Severity (fault unit) at which the member's wear quantity equals ``quantity`` (SI)."""
    q = params.wear_limits.quantity
    sev = quantity - params.clearance_new_m if q in ("radial_play_m", "lost_motion_m") \
        else quantity
    if sev < 0 or not math.isclose(float(wear_quantity(params, sev)), quantity, rel_tol=1e-9,
                                   abs_tol=1e-12):
        raise ParameterError(f"{params.member}: no severity gives wear {quantity!r} ({q})")
    return float(sev)


def resolve_severity(kind: str, target: str, text) -> float:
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
            raise ParameterError(f"severity {text!r}: wear-limit expressions apply to the "
                                 f"member faults only, not {kind} on {target!r}")
        params = default_member_parameters(target)
        lim = params.wear_limits
        if m.group("limit"):
            factor = float(m.group("factor")) if m.group("factor") else 1.0
            quantity = factor * getattr(lim, m.group("limit"))
        else:
            quantity = 0.5 * (getattr(lim, m.group("a")) + getattr(lim, m.group("b")))
        return _severity_at_wear(params, quantity)
    return parse_fault(f"{kind}:{target}={text}").severity


def _wear_rate(kind: str, target: str, severity: float, onset_s: float, duration_s: float,
               text) -> float:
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
            raise ParameterError(f"wear rate {text!r}: need 0 < fraction <= 1, onset before the "
                                 f"end and a limit above the starting severity")
        return (goal - severity) / span
    base = format_fault(Fault(kind, target, 0.0, severity))
    return parse_fault(f"{base},rate={text}").wear_rate_per_s


# ------------------------------------------------------------------------------------------
# The campaign spec
# ------------------------------------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class FaultAxis:
    """One ``[[faults]]`` block: a kind with its targets, severities, onsets and wear rates."""

    kind: str
    targets: tuple[str, ...]
    severities: tuple
    onsets_s: tuple[float, ...]
    wear_rates: tuple


@dataclass(frozen=True, slots=True)
class CampaignSpec:
    """A parsed campaign spec (see the module docstring and ``docs/campaigns.md``)."""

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
    explicit: tuple[dict, ...] = ()
    monitor: tuple = ()
    scoring: ScoringOptions = field(default_factory=ScoringOptions)
    report: dict = field(default_factory=dict)
    paper: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The spec as read (the TOML document), for the manifest."""
        return self.source


def _tuple(v, where: str) -> tuple:
    if isinstance(v, list | tuple):
        if not v:
            raise _err(where, "must not be empty")
        return tuple(v)
    return (v,)


def _known(table: dict, keys: set, where: str) -> None:
    extra = set(table) - keys
    if extra:
        raise _err(where, f"unknown key(s) {sorted(extra)}; known: {sorted(keys)}")


def _seeds(c: dict) -> tuple[int, ...]:
    if "seeds" in c:
        seeds = _tuple(c["seeds"], "campaign.seeds")
    elif "n_seeds" in c:
        n, first = c["n_seeds"], c.get("first_seed", 0)
        if not (isinstance(n, int) and n >= 1 and isinstance(first, int) and first >= 0):
            raise _err("campaign.n_seeds", "need an int n_seeds >= 1 and first_seed >= 0")
        seeds = tuple(range(first, first + n))
    else:
        seeds = (0,)
    if any(not isinstance(s, int) or isinstance(s, bool) or s < 0 for s in seeds):
        raise _err("campaign.seeds", f"must be non-negative integers, were {seeds}")
    if len(set(seeds)) != len(seeds):
        raise _err("campaign.seeds", "must be distinct")
    return seeds


def spec_from_dict(doc: dict) -> CampaignSpec:
    """Validate a TOML document (as a dict) into a :class:`CampaignSpec`; ConfigError names the
    offending key."""
    _known(doc, {"campaign", "drive", "commissioning", "nominal", "faults", "cases", "monitor",
                 "scoring", "report", "paper"}, "top level")
    c = doc.get("campaign")
    if not isinstance(c, dict) or "name" not in c or "kind" not in c:
        raise _err("[campaign]", "needs a table with 'name' and 'kind'")
    _known(c, {"name", "kind", "description", "seeds", "n_seeds", "first_seed", "loads",
               "speeds_kmh", "duration_s"}, "[campaign]")
    name, kind = str(c["name"]), c["kind"]
    if not re.fullmatch(r"[A-Za-z0-9_-]{1,64}", name):
        raise _err("campaign.name", f"use letters, digits, '-' and '_', was {name!r}")
    if kind not in ("monitor", "paper"):
        raise _err("campaign.kind", f"must be 'monitor' or 'paper', was {kind!r}")
    try:
        scoring = ScoringOptions(**{k: tuple(v) if isinstance(v, list) else v
                                    for k, v in doc.get("scoring", {}).items()})
    except TypeError as exc:
        raise _err("[scoring]", str(exc)) from None
    report = dict(doc.get("report", {}))
    _known(report, {"example_traces", "recordings"}, "[report]")
    if kind == "paper":
        paper = dict(doc.get("paper", {}))
        _known(paper, {"loads", "strategies", "paper_literal_tyres", "cases"}, "[paper]")
        return CampaignSpec(name=name, kind=kind, description=str(c.get("description", "")),
                            scoring=scoring, report=report, paper=paper, source=doc)
    loads = _tuple(c.get("loads", "empty"), "campaign.loads")
    if any(x not in LOADS for x in loads):
        raise _err("campaign.loads", f"must be among {LOADS}, was {loads}")
    speeds = tuple(None if v in (None, "route") else float(v)
                   for v in _tuple(c.get("speeds_kmh", ["route"]), "campaign.speeds_kmh"))
    try:
        drive = DriveSpec(**{k: tuple(v) if isinstance(v, list) else v
                             for k, v in doc.get("drive", {}).items()})
        comm = CommissioningSpec(**doc.get("commissioning", {}))
    except TypeError as exc:
        raise _err("[drive]/[commissioning]", str(exc)) from None
    if drive.scenario == "city" and speeds != (None,):
        raise _err("campaign.speeds_kmh", "a city route draws its speeds from "
                                          "drive.speed_band_kmh; leave speeds_kmh out")
    if drive.scenario != "city" and None in speeds:
        raise _err("campaign.speeds_kmh", f"scenario {drive.scenario!r} needs speeds in km/h")
    duration = float(c.get("duration_s", 1200.0))
    if not (duration >= drive.trip_s and (duration / drive.trip_s).is_integer()):
        raise _err("campaign.duration_s", f"must be a whole number of trips of {drive.trip_s} s,"
                                          f" was {duration}")
    nominal = dict(doc.get("nominal", {}))
    _known(nominal, {"replicates"}, "[nominal]")
    reps = nominal.get("replicates", 1)
    if not (isinstance(reps, int) and reps >= 0):
        raise _err("nominal.replicates", f"must be an int >= 0, was {reps!r}")
    axes = []
    for i, fb in enumerate(doc.get("faults", [])):
        where = f"[[faults]] #{i + 1}"
        _known(fb, {"kind", "targets", "severities", "onsets_s", "wear_rates"}, where)
        try:
            fkind = FaultKind(fb.get("kind")).value
        except ValueError:
            raise _err(where, f"unknown fault kind {fb.get('kind')!r}") from None
        targets = _tuple(fb["targets"] if "targets" in fb else [_default_target(fkind, where)],
                         where + ".targets")
        axes.append(FaultAxis(fkind, tuple(str(t) for t in targets),
                              _tuple(fb.get("severities", [None]), where + ".severities"),
                              tuple(float(x) for x in _tuple(fb.get("onsets_s", [0.0]),
                                                             where + ".onsets_s")),
                              _tuple(fb.get("wear_rates", [0.0]), where + ".wear_rates")))
    explicit = tuple(dict(x) for x in doc.get("cases", []))
    overrides = tuple(sorted(dict(doc.get("monitor", {})).items()))
    spec = CampaignSpec(name=name, kind=kind, description=str(c.get("description", "")),
                        seeds=_seeds(c), loads=loads, speeds_kmh=speeds, duration_s=duration,
                        drive=drive, commissioning=comm, nominal_replicates=reps,
                        faults=tuple(axes), explicit=explicit, monitor=overrides,
                        scoring=scoring, report=report, source=doc)
    monitor_config(overrides)  # validate the overrides now
    expand_cases(spec)  # and every case
    return spec


def _default_target(kind: str, where: str) -> str:
    if kind == "bearing_play":
        return "bearing"
    raise _err(where, f"{kind} needs 'targets'")


def load_spec(path_or_name: str | Path) -> CampaignSpec:
    """Read a spec from a TOML file, or a shipped one by name (``table2``, ``detection``,
    ``smoke``)."""
    p = Path(path_or_name)
    if not p.exists() and not p.suffix:
        p = shipped_spec_path(str(path_or_name))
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
    base = {"drive": spec.drive, "commissioning": spec.commissioning, "monitor": spec.monitor,
            "duration_s": spec.duration_s}
    for ax in spec.faults:
        for scen_speed, load, target, sev, onset, rate, seed in itertools.product(
                spec.speeds_kmh, spec.loads, ax.targets, ax.severities, ax.onsets_s,
                ax.wear_rates, spec.seeds):
            out.append(_fault_case(spec, base, ax.kind, target, sev, onset, rate, load,
                                   scen_speed, seed, 0))
    for i, ex in enumerate(spec.explicit):
        where = f"[[cases]] #{i + 1}"
        _known(ex, {"fault", "load", "speed_kmh", "seed", "replicate", "label"}, where)
        text = ex.get("fault", "none")
        seed = ex.get("seed", spec.seeds[0])
        speed = ex.get("speed_kmh", spec.speeds_kmh[0])
        load = ex.get("load", spec.loads[0])
        if load not in LOADS:
            raise _err(where, f"load must be one of {LOADS}, was {load!r}")
        if text == "none":
            out.append(MonitorCase(spec.drive.scenario, load, speed, "none", "", "none", "",
                                   int(seed), int(ex.get("replicate", 0)), **base))
            continue
        try:
            f = parse_fault(text)
        except ParameterError as exc:
            raise _err(where, str(exc)) from None
        _check_onset(f.onset_s, spec.duration_s, where)
        out.append(MonitorCase(spec.drive.scenario, load, speed, f.kind.value, f.target,
                               str(ex.get("label", text)), format_fault(f), int(seed),
                               int(ex.get("replicate", 0)), **base))
    for speed, load, seed, rep in itertools.product(spec.speeds_kmh, spec.loads, spec.seeds,
                                                    range(spec.nominal_replicates)):
        out.append(MonitorCase(spec.drive.scenario, load, speed, "none", "", "none", "", seed,
                               rep, **base))
    seen, unique = set(), []
    for c in out:
        k = case_key(c)
        if k not in seen:
            seen.add(k)
            unique.append(c)
    if not unique:
        raise _err("[[faults]]/[nominal]", "the spec has no cases")
    return unique


def _check_onset(onset_s: float, duration_s: float, where: str) -> None:
    if not 0 <= onset_s < duration_s:
        raise _err(where, f"onset {onset_s} s must lie in [0, duration_s = {duration_s} s)")


def _fault_case(spec, base, kind, target, sev, onset, rate, load, speed, seed, rep):
    where = f"fault {kind} on {target}"
    _check_onset(onset, spec.duration_s, where)
    try:
        value = resolve_severity(kind, target, sev) if sev is not None else None
        f = Fault(kind, target, onset, value)
        w = _wear_rate(kind, target, f.severity, onset, spec.duration_s, rate)
        f = Fault(kind, target, onset, f.severity, wear_rate_per_s=w)
    except ParameterError as exc:
        raise _err(where, str(exc)) from None
    label = "default" if sev is None else str(sev)
    if w:
        label += f" +{rate}"
    return MonitorCase(spec.drive.scenario, load, speed, f.kind.value, f.target, label,
                       format_fault(f), int(seed), rep, **base)


def _paper_cases(spec: CampaignSpec) -> list[PaperCase]:
    from articulation.campaigns.paper import LOADS as PAPER_LOADS
    from articulation.campaigns.paper import STRATEGIES, TABLE2

    p = spec.paper
    loads = _tuple(p.get("loads", list(PAPER_LOADS)), "paper.loads")
    strategies = _tuple(p.get("strategies", list(STRATEGIES)), "paper.strategies")
    if any(x not in PAPER_LOADS for x in loads) or any(s not in STRATEGIES for s in strategies):
        raise _err("[paper]", f"loads among {PAPER_LOADS}, strategies among {STRATEGIES}")
    matrix = [(m, float(v)) for (m, v) in TABLE2]
    if "cases" in p:
        matrix = [(str(m), float(v)) for m, v in p["cases"]]
        unknown = [c for c in matrix if (c[0], int(c[1])) not in TABLE2]
        if unknown:
            raise _err("paper.cases", f"not in Table 2: {unknown}")
    lit = bool(p.get("paper_literal_tyres", False))
    return [PaperCase(load, m, v, s, lit) for load in loads for (m, v) in matrix
            for s in strategies]


# ------------------------------------------------------------------------------------------
# Monitor configuration overrides
# ------------------------------------------------------------------------------------------

def monitor_config(overrides=()):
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

def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"a spec value must be finite, was {v!r}")
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise ConfigError(f"cannot write {type(v).__name__} {v!r} to TOML")


def _toml_string(text: str) -> str:
    """A TOML basic string: quote, backslash and the control characters escaped (TOML 1.0
    forbids them raw; JSON's surrogate-pair escapes are not valid TOML, so no json.dumps)."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def dump_toml(doc: dict) -> str:
    """A spec document (tables of scalars and lists; arrays of tables) as TOML text that
    :func:`tomllib.loads` reads back equal."""
    lines: list[str] = []
    scalars = {k: v for k, v in doc.items() if not isinstance(v, dict) and not (
        isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
    for k, v in scalars.items():
        lines.append(f"{_toml_string(k)} = {_toml_value(v)}")
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{_toml_string(k)}]"]
            lines += [f"{_toml_string(a)} = {_toml_value(b)}" for a, b in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines += ["", f"[[{_toml_string(k)}]]"]
                lines += [f"{_toml_string(a)} = {_toml_value(b)}" for a, b in item.items()]
    return "\n".join(lines).lstrip("\n") + "\n"
