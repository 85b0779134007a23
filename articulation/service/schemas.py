"""Request and response models of the HTTP API (pydantic 2), unit-suffixed field names.

Inputs are strict (``strict=True``: no ``false`` or ``"1.5"`` taken as numbers, notes 2.2) and
closed (``extra="forbid"``); floats are finite. Outputs mirror the monitor's JSON-ready dicts
and allow extra keys, so a field the monitor adds later passes through instead of failing.
Time is the vehicle clock in s unless a name says ``unix_s`` (wall clock, s since the epoch).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, FiniteFloat, model_validator

from articulation.batches import (
    MAX_BATCH_CHANNELS,
    MAX_BATCH_DURATION_S,
    MAX_BATCH_SAMPLES,
    MAX_SEQ,
    VEHICLE_ID_PATTERN,
)

__all__ = [
    "ARROW_MEDIA_TYPE",
    "AcknowledgeIn",
    "AlarmListOut",
    "AlarmStatusOut",
    "AngleOut",
    "BaselineProgressOut",
    "BatchIn",
    "BatchesOut",
    "BlockIn",
    "CommandOut",
    "CommissioningOut",
    "DepotCheckListOut",
    "DepotCheckOut",
    "ErrorBody",
    "FleetOut",
    "FleetSummaryOut",
    "HealthOut",
    "HealthSnapshotsOut",
    "IndicatorHistoryOut",
    "IndicatorListOut",
    "IngestAck",
    "JournalOut",
    "KpisOut",
    "ReadyOut",
    "ResetIn",
    "ResyncIn",
    "ResyncOut",
    "ResyncsOut",
    "ServiceStatsOut",
    "ShelveIn",
    "StatusOut",
    "UnshelveIn",
    "VehicleOut",
    "WHOLE_NUMBER",
    "NotificationAttemptOut",
    "NotificationOut",
    "NotificationsOut",
    "WorkOrderOut",
    "WorkOrdersOut",
]

#: IANA media type of the Arrow IPC stream format (the binary batch encoding).
ARROW_MEDIA_TYPE = "application/vnd.apache.arrow.stream"
#: Largest magnitude of a vehicle-clock time a query or command takes, s (~31 700 years).
MAX_TIME_S = 1e12
#: Shortest shelving by ``duration_s``, s: a shorter one is a typing slip, and one so short that
#: now + duration rounds back to now (1e-158 s, found by schemathesis) would be refused as not
#: after now.
MIN_SHELVE_S = 1.0
#: Longest shelving, s (366 days): ``duration_s`` and ``until_s`` minus the vehicle clock's now.
MAX_SHELVE_S = 366 * 86400.0
HealthStateName = Literal["ok", "warning", "action", "stop", "unknown"]
#: A reason, action or work order must hold a character that is not blank. Python's
#: ``str.isspace`` (the alarm engine's test) also counts the separators U+001C-U+001F as blank,
#: which Unicode's White_Space (pydantic's ``\s``) does not: a text of only those passed the
#: schema and was refused by the engine (found by schemathesis). JSON Schema's (ECMAScript's)
#: ``\s`` also counts U+FEFF, so that is excluded too, and all three agree.
TEXT_PATTERN = r"[^\s\x1c-\x1f\ufeff]"
_Text = Annotated[str, Field(max_length=1000)]


def _whole_number(value):
    # JSON Schema's "integer" is any number with a zero fractional part, 1.0 included, and a
    # client generated from the published schema may send one; strict mode refuses it, so a
    # schema-valid request was a 422 (issue 12, item 13). true, "1" and 1.5 stay refused.
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


#: Marker for an integer field of a strict input model that also takes a whole-valued JSON
#: number (1.0); put it after the ``Field``: ``Annotated[int, Field(ge=0), WHOLE_NUMBER]``
#: (before it, pydantic publishes ``ge``/``le`` instead of ``minimum``/``maximum``).
WHOLE_NUMBER = BeforeValidator(_whole_number)
_IN = ConfigDict(extra="forbid", strict=True)
_OUT = ConfigDict(extra="allow")


class ErrorItem(BaseModel):
    """One validation problem: where (``loc``), what (``msg``) and its pydantic type."""

    loc: list[str | int]
    msg: str
    type: str


class ErrorBody(BaseModel):
    """Every error response: a stable ``error`` code and a ``detail`` naming what was wrong."""

    error: str = Field(
        description="stable code: unauthorized, forbidden, not_found, conflict, "
        "too_large, unsupported_media_type, invalid_input, "
        "validation_error, bad_request, method_not_allowed, "
        "request_timeout, unavailable, internal_error"
    )
    detail: str
    errors: list[ErrorItem] | None = None


# -- ingest -------------------------------------------------------------------------------------


class BlockIn(BaseModel):
    """One channel's samples: ``values`` in the channel's unit (layout catalogue), or event
    timestamps in s; ``valid`` marks dropouts (optional, all valid if absent)."""

    model_config = _IN
    values: Annotated[list[FiniteFloat], Field(max_length=MAX_BATCH_SAMPLES)]
    valid: Annotated[list[bool], Field(max_length=MAX_BATCH_SAMPLES)] | None = None


class BatchIn(BaseModel):
    """The JSON form of an ingest batch (``articulation.batches``, architecture "Data contract").

    The batch covers ``[t_start_s, t_end_s)`` on the vehicle clock; a regular channel's block
    holds exactly its grid samples ``k / rate_hz`` inside that interval.
    """

    model_config = _IN
    vehicle_id: Annotated[
        str, Field(pattern=VEHICLE_ID_PATTERN, description="the vehicle of the request path")
    ]
    seq: Annotated[int, Field(ge=0, le=MAX_SEQ), WHOLE_NUMBER]
    t_start_s: Annotated[
        FiniteFloat, Field(description="start of the interval, vehicle clock, s (included)")
    ]
    # t_end_s > t_start_s and the span limit are cross-field rules JSON Schema cannot state:
    # published in the description (issue 12, item 13).
    t_end_s: Annotated[
        FiniteFloat,
        Field(
            description=(
                f"end of the interval, vehicle clock, s (excluded): after t_start_s, by at most "
                f"{MAX_BATCH_DURATION_S:g} s"
            )
        ),
    ]
    channels: Annotated[
        dict[str, BlockIn],
        Field(
            max_length=MAX_BATCH_CHANNELS,
            description=(
                "channel id (the layout catalogue) -> block. A regular channel's block holds "
                "exactly its grid samples k / rate_hz in [t_start_s, t_end_s); an event channel's "
                "block holds increasing timestamps in that interval; valid, if given, is as long "
                "as values"
            ),
        ),
    ]


class GapOut(BaseModel):
    """Skipped sequence numbers ``first_seq..last_seq`` (inclusive)."""

    first_seq: int
    last_seq: int
    after_t_end_s: float | None = None
    before_t_start_s: float | None = None


class IngestAck(BaseModel):
    """Acknowledgement of a batch: ``accepted`` (processed now) or ``duplicate`` (accepted
    before, not processed again)."""

    vehicle_id: str
    seq: int
    status: Literal["accepted", "duplicate"]
    samples: int
    samples_processed: int
    t_start_s: float
    t_end_s: float
    last_seq: int | None
    gap: GapOut | None = None
    journal_entries: int = 0


class BatchOut(BaseModel):
    """An accepted batch as stored."""

    seq: int
    t_start_s: float
    t_end_s: float
    samples: int
    samples_processed: int
    received_unix_s: float


class BatchesOut(BaseModel):
    """Accepted batches from a sequence number on, and every recorded gap."""

    vehicle_id: str
    last_seq: int | None
    batches: list[BatchOut]
    gaps: list[GapOut]


# -- vehicles -----------------------------------------------------------------------------------


class VehicleOut(BaseModel):
    """A registered vehicle with its ingest counters and overall state."""

    vehicle_id: str
    registered_unix_s: float
    last_seq: int | None
    first_t_start_s: float | None
    last_t_end_s: float | None
    n_batches: int
    n_samples: int
    n_samples_processed: int
    n_gaps: int
    n_missing_batches: int
    journal_entries: int
    state: HealthStateName = Field(description="worst component state")
    emergency: bool


class FleetOut(BaseModel):
    """Every registered vehicle."""

    count: int
    vehicles: list[VehicleOut]


class WorkOrderOut(BaseModel):
    """One recommended action: a component at warning or worse and what to do about it."""

    vehicle_id: str
    component: str
    kind: str
    state: HealthStateName
    failure_mode: str
    urgency: str = Field(description="what the state asks for (plan, next visit, stop)")
    title: str
    inspect: str
    adjust: str
    replace: str
    safety: bool = Field(description="the joint's damping or end stops are affected")
    alarms: str = Field(description="the alarms raised on the component, space-separated")
    since_s: float | None = Field(description="earliest active alarm, s (vehicle clock)")
    rul_h: float | None = Field(description="shortest remaining life (median), h of operation")
    rul_days: float | None = Field(description="the same at the bus's recent usage, days")
    rul_km: float | None = Field(description="the same at the bus's recent usage, km")


class NotificationAttemptOut(BaseModel):
    """One delivery attempt."""

    attempt: int
    t_unix_s: float
    http_status: int | None = Field(description="the receiver's answer; None: no answer")
    error: str | None


class NotificationOut(BaseModel):
    """One alarm event notified to one webhook target."""

    notification_id: int
    vehicle_id: str
    journal_seq: int
    alarm_id: str
    event: Literal["annunciated", "escalated", "returned"]
    priority: int
    url: str
    body: dict
    created_unix_s: float
    status: Literal["pending", "delivered", "failed"]
    attempts: int
    next_attempt_unix_s: float
    delivered_unix_s: float | None
    last_error: str | None
    attempt_log: list[NotificationAttemptOut]


class NotificationsOut(BaseModel):
    """Notifications, oldest first."""

    count: int
    notifications: list[NotificationOut]


class WorkOrdersOut(BaseModel):
    """Recommended actions, the most severe first."""

    count: int
    work_orders: list[WorkOrderOut]


class FleetSummaryOut(BaseModel):
    """Fleet totals: vehicles by worst state, emergencies, ingest counters."""

    vehicles: int
    by_state: dict[str, int]
    emergency: list[str]
    batches: int
    samples_accepted: int
    samples_processed: int
    gaps: int
    journal_entries: int


# -- health -------------------------------------------------------------------------------------


class LimitsOut(BaseModel):
    """An indicator's limits, indicator unit (None where not set or not yet learnt)."""

    model_config = _OUT
    warning: float | None = None
    action: float | None = None
    stop: float | None = None
    cap: float | None = None


class RulOut(BaseModel):
    """Remaining-useful-life quantiles, h."""

    model_config = _OUT
    p5: float | None = None
    p50: float | None = None
    p95: float | None = None


class IndicatorOut(BaseModel):
    """Latest value of one health indicator in ``unit``, with limits, trend and RUL."""

    model_config = _OUT
    name: str
    unit: str
    value: float | None = None
    t_s: float | None = None
    valid: bool = False
    limits: LimitsOut = Field(default_factory=LimitsOut)
    trend_per_h: float | None = Field(None, description="indicator unit per hour")
    rul_h: RulOut | None = None


class ThresholdMetOut(BaseModel):
    """Which levels a failure mode has reached."""

    model_config = _OUT
    warning: bool = False
    action: bool = False
    stop: bool = False


class FailureModeOut(BaseModel):
    """One failure mode: event state in [0, 1] (1 healthy) and its zone."""

    model_config = _OUT
    event_state: float | None = None
    state: HealthStateName = "unknown"
    threshold_met: ThresholdMetOut = Field(default_factory=ThresholdMetOut)


class ComponentHealthOut(BaseModel):
    """Health of one component (a joint member, a valve or a sensor)."""

    model_config = _OUT
    kind: str
    state: HealthStateName
    event_state: float | None = None
    failure_modes: dict[str, FailureModeOut] = Field(default_factory=dict)
    indicators: list[IndicatorOut] = Field(default_factory=list)


class BaselineProgressOut(BaseModel):
    """Teach-in of one health indicator: samples collected against those needed, time."""

    model_config = _OUT
    component: str
    complete: bool
    samples: int = Field(
        description="valid samples collected (1 s windows of a band displacement, "
        "load-reversal updates of an impact or play indicator); the baseline's count once "
        "complete"
    )
    samples_needed: int = Field(description="samples that end the teach-in")
    min_samples: int = Field(description="fewest samples a teach-in ended by its duration takes")
    elapsed_s: float | None = Field(
        None, description="since the first collected sample, s (null before it)"
    )
    duration_s: float | None = Field(
        None, description="time that ends the teach-in once min_samples are in, s (null: none)"
    )
    ends_by: Literal["samples", "duration"] | None = Field(
        None,
        description="the condition that ended it (complete) or, at the rate so far, ends it "
        "first (running); null before the first sample",
    )
    t_learnt_s: float | None = Field(None, description="when it completed, s")
    periods: int = Field(
        1,
        description="half-hour periods of driving the collected samples span (each with "
        "enough of them); periods_needed once complete",
    )
    periods_needed: int = Field(
        1,
        description="periods the teach-in must span: a healthy level depends on the drive's "
        "road, speed and load, so the centre is taken over several drives",
    )


class CommissioningOut(BaseModel):
    """Commissioning of a vehicle: in teach-in until every indicator's baseline is complete
    (no alarm of a failure mode whose indicator lacks its baseline), then commissioned."""

    model_config = _OUT
    state: Literal["teach_in", "commissioned"]
    since_s: float | None = Field(
        None,
        description="vehicle time the state began, s: the first batch or the part change "
        "that began the teach-in; the last baseline's completion",
    )
    indicators: dict[str, BaselineProgressOut] = Field(default_factory=dict)


class HealthOut(BaseModel):
    """Health of a vehicle's articulation (ISO 13374 health assessment) after the latest
    accepted batch or command."""

    model_config = _OUT
    vehicle_id: str
    t_s: float | None = None
    commissioning: CommissioningOut | None = Field(
        None, description="null in a health stored before commissioning was reported"
    )
    components: dict[str, ComponentHealthOut] = Field(default_factory=dict)
    emergency: bool = False
    overall: HealthStateName | None = Field(
        None,
        description="the vehicle's overall state: the worst known state of its components "
        "(unknown only when none is known), stop whenever the emergency is raised; null in a "
        "health stored before the overall state was reported",
    )


class HealthSnapshot(BaseModel):
    """One stored health snapshot, taken after batch ``batch_seq`` ending at ``t_s``."""

    t_s: float | None
    batch_seq: int | None
    health: HealthOut


class HealthSnapshotsOut(BaseModel):
    """Stored health snapshots in a time range."""

    vehicle_id: str
    snapshots: list[HealthSnapshot]


class AngleOut(BaseModel):
    """The fused articulation angle now: estimate, 1-sigma, rate and trusted sources."""

    model_config = _OUT
    t_s: float | None = None
    angle_rad: float | None = None
    sigma_rad: float | None = None
    rate_radps: float | None = None
    trusted_sources: list[str] = Field(default_factory=list)
    primary_status: str = "unknown"


class IndicatorInfo(BaseModel):
    """An indicator with stored history."""

    name: str
    unit: str
    n_samples: int


class IndicatorListOut(BaseModel):
    """Indicators of a vehicle with stored history."""

    vehicle_id: str
    indicators: list[IndicatorInfo]


class IndicatorHistoryOut(BaseModel):
    """Stored samples of one indicator in ``[t0_s, t1_s)``; ``truncated`` if more exist."""

    vehicle_id: str
    name: str
    unit: str
    t0_s: float
    t1_s: float
    t_s: list[float]
    values: list[float | None]
    valid: list[bool]
    truncated: bool


# -- alarms -------------------------------------------------------------------------------------


class AlarmStatusOut(BaseModel):
    """One alarm's state (ISA-18.2 lifecycle plus shelving, suppression, service)."""

    alarm_id: str
    lifecycle: Literal["NORMAL", "ACTIVE_UNACKED", "ACTIVE_ACKED", "RETURNED_UNACKED"]
    condition_active: bool
    latched: bool
    annunciated: bool
    priority: int
    value: float | None
    active_since_s: float | None
    shelved: bool
    shelved_until_s: float | None
    shelve_reason: str
    suppressed: bool
    out_of_service: bool


class AlarmListOut(BaseModel):
    """Alarms of a vehicle, filtered by ``which``."""

    vehicle_id: str
    which: Literal["active", "annunciated", "all"]
    count: int
    alarms: list[AlarmStatusOut]


class JournalEntryOut(BaseModel):
    """One alarm-journal entry (append-only record of an alarm transition)."""

    model_config = _OUT
    seq: int
    t_s: float
    alarm_id: str
    aspect: str
    from_state: str
    to_state: str
    cause: str
    who: str
    why: str
    value: float | None = None
    priority: int
    until_s: float | None = None
    work_order_id: str = ""


class JournalOut(BaseModel):
    """Journal entries from ``since_seq`` on; ask again from ``next_seq`` for more."""

    vehicle_id: str
    count: int
    next_seq: int
    entries: list[JournalEntryOut]


class CommandOut(BaseModel):
    """Journal entries an operator command appended."""

    vehicle_id: str
    alarm_id: str
    command: str
    entries: list[JournalEntryOut]


class AcknowledgeIn(BaseModel):
    """Acknowledge an alarm; the maintainer is the token's name."""

    model_config = _IN
    comment: _Text = ""


class ShelveIn(BaseModel):
    """Shelve an alarm until ``until_s`` (vehicle clock, s) or for ``duration_s`` (s): exactly
    one of the two, at most :data:`MAX_SHELVE_S` (366 days) past the vehicle clock's now."""

    model_config = _IN
    reason: Annotated[str, Field(min_length=1, max_length=1000, pattern=TEXT_PATTERN)]
    until_s: (
        Annotated[
            float,
            Field(
                ge=-MAX_TIME_S,
                le=MAX_TIME_S,
                allow_inf_nan=False,
                description="vehicle clock, s: after now and at most "
                "366 days (31622400 s) after it",
            ),
        ]
        | None
    ) = None
    duration_s: (
        Annotated[
            float,
            Field(
                ge=MIN_SHELVE_S,
                le=MAX_SHELVE_S,
                allow_inf_nan=False,
                description="s from now, at least 1 s",
            ),
        ]
        | None
    ) = None

    @model_validator(mode="before")
    @classmethod
    def _no_null(cls, data):
        # The published schema has no null branch (oneOf of two shapes); refuse it here too.
        if isinstance(data, dict):
            for k in ("until_s", "duration_s"):
                if k in data and data[k] is None:
                    raise ValueError(f"{k} must be a number, not null (leave it out instead)")
        return data

    @model_validator(mode="after")
    def _one_of(self) -> ShelveIn:
        if (self.until_s is None) == (self.duration_s is None):
            raise ValueError("give exactly one of until_s and duration_s")
        return self

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema, handler):
        # Published as oneOf of the two closed shapes, so a generated client cannot send both,
        # neither, or a null (issue 12, item 13); validation stays one model for clear errors.
        schema = handler.resolve_ref_schema(handler(core_schema))
        props = schema.pop("properties")
        number = {
            k: next(b for b in props[k]["anyOf"] if b.get("type") == "number")
            for k in ("until_s", "duration_s")
        }
        schema.pop("required", None)
        schema.pop("additionalProperties", None)
        schema["oneOf"] = [
            {
                "type": "object",
                "title": f"Shelve{title}",
                "properties": {"reason": props["reason"], key: number[key]},
                "required": ["reason", key],
                "additionalProperties": False,
            }
            for key, title in (("until_s", "Until"), ("duration_s", "For"))
        ]
        return schema


class UnshelveIn(BaseModel):
    """Release a shelved alarm before its expiry."""

    model_config = _IN
    reason: _Text = ""


class ResetIn(BaseModel):
    """Reset a latched alarm with its maintenance record."""

    model_config = _IN
    action: Annotated[str, Field(min_length=1, max_length=1000, pattern=TEXT_PATTERN)]
    work_order_id: Annotated[str, Field(min_length=1, max_length=64, pattern=TEXT_PATTERN)]


class KpisOut(BaseModel):
    """Alarm-system KPIs over ``[t_start_s, t_end_s)`` (EEMUA 191 / ISA-18.2)."""

    model_config = _OUT
    t_start_s: float
    t_end_s: float
    n_annunciated: int
    n_activations: int
    rate_per_10min: float
    rate_per_hour: float
    peak_per_10min: int
    n_flood_intervals: int
    flood_fraction: float
    chattering: list[str]
    stale: list[str]
    top: list[dict]
    top_share: float | None
    n_shelved: int
    priority_counts: dict[str, int]
    mean_time_to_ack_s: float | None


# -- service ------------------------------------------------------------------------------------


class StatusOut(BaseModel):
    """Liveness."""

    status: Literal["ok"]


class ReadyOut(BaseModel):
    """Readiness: the store answers."""

    status: Literal["ready", "not_ready"]
    store: bool
    vehicles: int


class ServiceStatsOut(BaseModel):
    """Counters since start (requests) and totals from the store (data)."""

    uptime_s: float
    totals: dict[str, int]
    requests: dict[str, int]
    rejections: dict[str, int]
    bridge: dict[str, int]
    loaded_vehicles: int


class ResyncIn(BaseModel):
    """Let the vehicle's numbering continue at ``next_seq`` (why, for the record)."""

    model_config = _IN
    next_seq: Annotated[
        int,
        Field(ge=0, le=MAX_SEQ, description="the seq the sender's next batch carries"),
        WHOLE_NUMBER,
    ]
    reason: Annotated[str, Field(min_length=1, max_length=1000, pattern=TEXT_PATTERN)]


class ResyncOut(BaseModel):
    """A recorded resync: who, why, the numbering before and after, and the batch and gap
    records it took out of the numbering (``gap``: the gap it recorded or shortened)."""

    resync_id: int
    vehicle_id: str
    resynced_unix_s: float
    who: str
    reason: str
    previous_last_seq: int | None
    last_seq: int | None
    next_seq: int
    moved_batches: list[BatchOut]
    closed_gaps: list[GapOut]
    gap: GapOut | None = None


class ResyncsOut(BaseModel):
    """Every resync of a vehicle, oldest first."""

    vehicle_id: str
    resyncs: list[ResyncOut]


# -- depot checks -------------------------------------------------------------------------------

DepotVerdictName = Literal["reference", "ok", "warning", "action", "stop", "invalid"]
BlockName = Literal["bumper_left", "bumper_right"]


class DepotStopOut(BaseModel):
    """What the check measured at one end stop (``bumper_left`` closes on a positive angle)."""

    model_config = _OUT
    member: BlockName
    hold_start_s: float | None = Field(description="start of the hold at lock, vehicle clock, s")
    hold_end_s: float | None = Field(description="end of the hold at lock, vehicle clock, s")
    steer_rad: float | None = Field(description="median steering-wheel angle of the hold, rad")
    speed_mps: float | None = Field(description="median speed of the hold, m/s")
    angle_rad: float | None = Field(description="settled articulation angle, rad (signed)")
    angle_sigma_rad: float | None = Field(description="standard error of that mean, rad")
    rate_radps: float | None = Field(description="slope of the angle while settled, rad/s")
    touch_t_s: float | None = Field(description="first touch on the bumper pair, s (or null)")
    touch_angle_rad: float | None = Field(description="angle at the first touch, rad (or null)")


class DepotBlockOut(BaseModel):
    """One block's wear from the check against its reference (``reference``: this check is
    the block's reference); lengths in m, the angle change in rad."""

    model_config = _OUT
    member: BlockName
    verdict: DepotVerdictName
    angle_change_rad: float | None
    wear_m: float | None = Field(description="lost thickness estimate, m")
    sigma_m: float | None = Field(description="its 1-sigma uncertainty, m")
    upper_m: float | None = Field(
        description="wear_m + 2 sigma_m, m: the verdict is the highest limit it reaches"
    )
    touch_wear_m: float | None = Field(
        description="the estimate from the first-touch angles, m (null without them)"
    )
    reference_check_id: int | None = Field(
        description="the check this one was compared with (null: this check is the reference)"
    )


class DepotCheckOut(BaseModel):
    """A recorded depot check: who recorded it and when, the check's interval, its verdict
    (``invalid`` with the ``reason``), each stop's reading and each block's wear against the
    ladder ``wear_limits_m`` (warning, action, stop), and the alarm-journal entries it raised
    when it was recorded."""

    model_config = _OUT
    check_id: int
    vehicle_id: str
    recorded_unix_s: float
    who: str
    t_start_s: float = Field(description="start of the check's batch, vehicle clock, s")
    t_end_s: float = Field(description="end of the check's batch, vehicle clock, s")
    verdict: DepotVerdictName
    reason: str
    wear_limits_m: list[float]
    stops: list[DepotStopOut]
    blocks: list[DepotBlockOut]
    journal_entries: list[JournalEntryOut] = []


class DepotCheckListOut(BaseModel):
    """A vehicle's recorded depot checks from ``since_id`` on, oldest first."""

    vehicle_id: str
    count: int
    checks: list[DepotCheckOut]
