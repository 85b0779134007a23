"""Health -> conditions: one level of a failure mode's assessment as alarm conditions.

The bridge from :mod:`articulation.signal.health` (state detection and health assessment) to
the alarms (advisory generation, ISO 13374).
"""

from __future__ import annotations

from articulation.errors import ParameterError
from articulation.signal.alarms.inputs import Condition
from articulation.signal.alarms.vocabulary import Priority
from articulation.signal.health import LEVELS, HealthAssessment, HealthState


def conditions_from_assessment(
    assessment: HealthAssessment, level: str, alarm_id: str, priority: Priority
) -> list[Condition]:
    """Conditions of one level of a failure mode, one per assessed sample.

    Parameters
    ----------
    assessment : HealthAssessment
        Output of :func:`articulation.signal.health.assess_failure_mode` or the monitor.
    level : str
        One of :data:`articulation.signal.health.LEVELS`.
    alarm_id : str
        Alarm to report to, e.g. ``f"{failure_mode}.{level}"``.
    priority : Priority
        The alarm's priority.

    Returns
    -------
    list of Condition
        Active where the level is reached; invalid where the health state is unknown (no
        valid data or no baseline), which suppresses the alarm by design. ``limit`` is the
        level's threshold so the alarm's deadband can act.
    """
    if level not in LEVELS:
        raise ParameterError(f"level must be one of {LEVELS}, was {level!r}")
    col = LEVELS.index(level)
    valid = assessment.state != HealthState.UNKNOWN
    # Plain Python scalars: conditions are journaled and checkpointed as plain data.
    return [
        Condition(alarm_id, t, bool(a), v, priority, bool(ok), lim)
        for t, a, v, ok, lim in zip(
            assessment.t_s.tolist(),
            assessment.threshold_met[:, col].tolist(),
            assessment.value.tolist(),
            valid.tolist(),
            assessment.thresholds[:, col].tolist(),
            strict=True,
        )
    ]
