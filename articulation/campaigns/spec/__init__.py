"""Campaign specifications: TOML axes expanded into deterministic, hashable cases (issue 6).

A campaign spec (TOML, see ``docs/campaigns.md`` and the shipped ``specs/*.toml``) names the axes
of a fault campaign -- the drive (a random city route or one of the paper's manoeuvres, section
2.5 / Table 2), load case (Table 1 empty or loaded), speed, fault kind and target, severity,
onset, wear rate and seeds -- plus the nominal (fault-free) runs for the false-alarm statistics
and the scoring options. Instead of one drive, a ``[conditions]`` table may give the
distribution every trip draws its drive profile, speed band, road class and load from; a
``[[combined]]`` block puts two faults on a vehicle at once; ``campaign.role`` places the spec
in the evaluation protocol (what may be tuned on, what is held out), whose seed rule its seeds
follow. :func:`expand_cases` turns it into a list of cases; each case is a frozen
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

Where each concept lives:

================ ==========================================================================
module           holds
================ ==========================================================================
``document``     the pydantic models of the TOML tables (:class:`SpecDocument`,
                 :class:`DriveSpec`, :class:`CommissioningSpec`, :class:`FaultAxis`,
                 :class:`CombinedAxis`, :class:`ConditionsSpec`, :class:`ExplicitCase`,
                 :class:`ScoringOptions`, ...) and the vocabulary of their choices
                 (:data:`SCENARIOS`, :data:`LOADS`, :data:`ROAD_CLASSES`,
                 :data:`PROFILES`, :data:`TRIP_LOADS`)
``protocol``     the evaluation protocol's seed rule: the seed ranges of the roles
                 (:data:`TUNING_SEEDS`, :data:`HELD_OUT_SEEDS`, :data:`FRESH_SEEDS`)
``conditions``   a trip's drive conditions drawn from ``[conditions]``
                 (:func:`draw_trip_conditions`, :class:`TripConditions`), their exact
                 distribution (:func:`trip_condition_probabilities`), drawn onsets
``messages``     a bad spec's one-line ConfigError: key paths and what was expected
``severity``     severities and wear rates as written (numbers, units, the wear-limit
                 ladder): :func:`resolve_severity`
``cases``        :class:`MonitorCase`, :class:`CommissioningCase`, :class:`PaperCase`,
                 their canonical form, :func:`case_key`, :func:`case_from_dict`,
                 :func:`commissioning_of`; a combined case's :data:`COMBINED_SEP`
``campaign``     :class:`CampaignSpec`: the validated tables as the runner reads them
``expansion``    :func:`expand_cases`: the axes' product, explicit cases, nominal runs
``overrides``    :func:`monitor_config`: the ``[monitor]`` table against MonitorConfig
``loading``      :func:`spec_from_dict`, :func:`load_spec`, :func:`spec_path`,
                 :func:`shipped_spec_path`
``redraw``       :func:`redrawn`: a freshly drawn set of a spec (``--redraw SEED``)
``writing``      :func:`dump_toml`
================ ==========================================================================

The package's own imports (none run back): ``protocol``, ``severity`` and ``writing`` import
none of its modules; ``document`` imports protocol; ``messages`` document; ``conditions``
document; ``cases`` document, messages; ``campaign`` document; ``expansion`` campaign, cases,
conditions, document, messages, severity; ``overrides`` messages; ``loading`` campaign,
document, expansion, messages, overrides; ``redraw`` campaign, loading, protocol.
"""

from articulation.campaigns.spec.campaign import CampaignSpec
from articulation.campaigns.spec.cases import (
    COMBINED_SEP,
    CommissioningCase,
    MonitorCase,
    PaperCase,
    case_from_dict,
    case_key,
    commissioning_of,
)
from articulation.campaigns.spec.conditions import (
    TripConditions,
    draw_onset_s,
    draw_trip_conditions,
    trip_condition_probabilities,
)
from articulation.campaigns.spec.document import (
    DRAWN,
    LOADS,
    PROFILES,
    ROAD_CLASSES,
    SCENARIOS,
    TRIP_LOADS,
    CombinedAxis,
    CombinedPart,
    CommissioningSpec,
    ConditionsSpec,
    DriveSpec,
    ExplicitCase,
    FaultAxis,
    ProfileConditions,
    ScoringOptions,
    SpecDocument,
)
from articulation.campaigns.spec.expansion import expand_cases
from articulation.campaigns.spec.loading import (
    load_spec,
    shipped_spec_path,
    spec_from_dict,
    spec_path,
)
from articulation.campaigns.spec.overrides import monitor_config
from articulation.campaigns.spec.protocol import (
    FRESH_SEEDS,
    HELD_OUT_SEEDS,
    ROLES,
    TUNING_SEEDS,
    seed_rule_violation,
)
from articulation.campaigns.spec.redraw import redrawn
from articulation.campaigns.spec.severity import resolve_severity
from articulation.campaigns.spec.writing import dump_toml

__all__ = [
    "COMBINED_SEP",
    "DRAWN",
    "FRESH_SEEDS",
    "HELD_OUT_SEEDS",
    "LOADS",
    "PROFILES",
    "ROAD_CLASSES",
    "ROLES",
    "SCENARIOS",
    "TRIP_LOADS",
    "TUNING_SEEDS",
    "CampaignSpec",
    "CombinedAxis",
    "CombinedPart",
    "CommissioningCase",
    "CommissioningSpec",
    "ConditionsSpec",
    "DriveSpec",
    "ExplicitCase",
    "FaultAxis",
    "MonitorCase",
    "PaperCase",
    "ProfileConditions",
    "ScoringOptions",
    "SpecDocument",
    "TripConditions",
    "case_from_dict",
    "case_key",
    "commissioning_of",
    "draw_onset_s",
    "draw_trip_conditions",
    "dump_toml",
    "expand_cases",
    "load_spec",
    "monitor_config",
    "redrawn",
    "resolve_severity",
    "seed_rule_violation",
    "shipped_spec_path",
    "spec_path",
    "spec_from_dict",
    "trip_condition_probabilities",
]
