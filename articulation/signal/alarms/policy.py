"""Per-alarm configuration: direction, deadband, on- and off-delay, latching.

The nuisance-alarm handling of the anchors note section 2.2 and the latch of design point 3
(``docs/research/condition-monitoring-anchors.md``); :func:`~.step.next_alarm_state` applies it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from articulation.errors import ConfigError
from articulation.signal.health import Direction


@dataclass(frozen=True, slots=True)
class AlarmPolicy:
    """Per-alarm configuration.

    Parameters
    ----------
    direction : Direction
        Whether the alarm is on a high (rising) or a low (falling) value; sets the deadband side.
    deadband : float
        Absolute deadband, value unit (>= 0).
    deadband_fraction : float
        Deadband as a fraction of ``|limit|`` (>= 0); the larger of the two applies. Default 2 %
        (anchors note section (b)); size it up to the measurement uncertainty where larger.
    on_delay_s : float
        The condition must hold continuously this long before the alarm activates, s (>= 0).
    off_delay_s : float
        The clear condition (inactive and past the deadband) must hold this long before the
        alarm clears, s (>= 0).
    latching : bool
        Keep the alarm active after the condition clears until a :class:`Reset`.
    """

    direction: Direction = Direction.RISING
    deadband: float = 0.0
    deadband_fraction: float = 0.02
    on_delay_s: float = 0.0
    off_delay_s: float = 0.0
    latching: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", Direction(self.direction))
        for name in ("deadband", "deadband_fraction", "on_delay_s", "off_delay_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ConfigError(f"AlarmPolicy.{name} must be finite and >= 0, was {v!r}")
