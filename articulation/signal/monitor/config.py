"""What the monitor watches and with which settings.

The monitored members and the names of the monitor's own indicators and failure modes (the
wear indicator and the wear failure mode, which the campaigns read, are the layout's:
:func:`~articulation.layout.wear_indicator`, :func:`~articulation.layout.wear_failure_mode`),
and :class:`MonitorConfig` with its default limits, each with the measurements it rests on
(``docs/monitor.md``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from articulation.layout import DAMPER_SIDES
from articulation.signal import health as hl
from articulation.signal.displacement import DisplacementParams
from articulation.signal.fusion import AngleFusionParams
from articulation.signal.impacts import ImpactParams
from articulation.signal.sensor_health import SensorHealthParams
from articulation.signal.valves import ValveDiagnosticsParams

#: Members whose displacement is estimated, with the layout axes combined into one indicator.
MEMBERS = (
    "bearing",
    "metalastik_left",
    "metalastik_right",
    "mount_left",
    "mount_right",
    "bumper_left",
    "bumper_right",
)
#: Members with the impact indicator (lost motion knocks at load reversals,
#: :mod:`~articulation.signal.impacts`), with the damper whose pressure difference is their load.
IMPACT_MEMBERS = {"mount_left": "left", "mount_right": "right"}
#: Member whose radial play is watched by the pooled impact indicator of its two axes, and the
#: dampers whose pressure differences mark its load reversals (the lateral pin force follows
#: the damper forces; a reversal of either counts).
PLAY_MEMBER = "bearing"
PLAY_DAMPERS = DAMPER_SIDES
BAND_NOISE_FLOOR_M = 1e-7  # band displacement of the sensor noise alone, about 0.1 um


def impact_indicator(member: str) -> str:
    """``<member>.impact_kurtosis``: a member's smoothed impact (or play) indicator, 1."""
    return f"{member}.impact_kurtosis"


def impact_failure_mode(member: str) -> str:
    """``<member>.lost_motion``: the failure mode a mount's impact indicator watches."""
    return f"{member}.lost_motion"


def play_failure_mode(member: str) -> str:
    """``<member>.play``: the failure mode the bearing's play indicator watches."""
    return f"{member}.play"


def transmissibility_indicator(member: str) -> str:
    """``<member>.transmissibility``: a member's smoothed band transmissibility, 1 (its band
    displacement B - A over the band displacement of side A alone; the indicator its wear
    failure mode watches, docs/health-and-alarms.md section 6.3)."""
    return f"{member}.transmissibility"


def member_kind(member: str) -> str:
    """``bearing``, ``metalastik``, ``mount`` or ``bumper``: the kind of a member id."""
    return member.split("_")[0]


#: Lowest speed (m/s) at which the simulated road excites each member kind's whole band: below
#: it the transmissibility leaves its value (docs/health-and-alarms.md section 6.3, "Speed
#: gate"; measured on the tuning drives of ``tools/healthy_indicators.py``).
#: The teach-in of every member indicator spans this many periods of driving of this length
#: (BaselinePolicy, docs/health-and-alarms.md 6.5: 3 drives of different conditions put the
#: centre of the metalastiks, mounts and bumpers within 5 %, the bearing's within 10 %).
TEACH_IN_PERIODS = 3
TEACH_IN_PERIOD_S = 1800.0
TRANSMISSIBILITY_MIN_SPEED_MPS = {"bearing": 5.0, "metalastik": 5.0, "mount": 8.0, "bumper": 10.0}


def _default_impact_limits() -> dict[str, hl.FailureModeLimits]:
    """Limits of the mounts' lost-motion indicator (median jerk kurtosis of the steady-damping
    load-reversal windows, :mod:`~articulation.signal.impacts`), relative to the taught-in
    baseline (about 3, the Gaussian value), capped at 18.

    Warning 1.6x: designed for 1 false warning in 10 000 h of driving from the healthy tuning
    drives (docs/health-and-alarms.md section 6.4: Gumbel maxima of 10-min blocks, 1.56 for
    the left mount, 1.45 for the right; rounded up to one decimal, the larger for both).
    Action 2.5x and stop 4x from the wear they must catch (section 6.3, worn over healthy twin
    on four conditions): 1 mm of lost motion (the action limit) reads 3.9-5.3x, 0.5 mm
    3.5-4.6x; earlier city routes (docs/monitor.md) gave 2 mm 16-21, about 5-7x the baseline.
    The indicator sees lost motion clearly from 0.5 mm on but grades its size only weakly."""
    return {
        m: hl.FailureModeLimits(
            direction=hl.Direction.RISING,
            stop=hl.LevelLimit(factor=4.0),
            action=hl.LevelLimit(factor=2.5),
            warning=hl.LevelLimit(factor=1.6),
            cap=18.0,
        )
        for m in IMPACT_MEMBERS
    }


def _default_play_limits() -> hl.FailureModeLimits:
    """Limits of the bearing's play indicator (median pooled kurtosis of the second
    difference of its x and y relative accelerations in 0.5 s steady-damping load-reversal
    windows whose side-A band excitation is at most ``play_max_excitation_m``,
    :mod:`~articulation.signal.impacts`), relative to the taught-in baseline, capped at 90.

    Warning 3.3x: designed for 1 false warning in 10 000 h of driving (docs/health-and-alarms.md
    section 6.4: Gumbel maxima of 10-min blocks, 3.28). Action 8x and stop 24x as before,
    from the play they must catch on the quiet roads where the gated indicator is read
    (section 6.3: 1 mm of play 1.7-11x its healthy twin, 0.5 mm 3.3-6.3x; docs/monitor.md:
    2 mm about 29x). The indicator sees play from 0.5 mm on; it grades 1 mm from 2 mm only
    weakly, and it is not read on class D-E roads (no quiet windows)."""
    return hl.FailureModeLimits(
        direction=hl.Direction.RISING,
        stop=hl.LevelLimit(factor=24.0),
        action=hl.LevelLimit(factor=8.0),
        warning=hl.LevelLimit(factor=3.3),
        cap=90.0,
    )


#: Warning, action and stop factors of the transmissibility per member kind (relative to the
#: vehicle's taught-in centre). The warnings are designed for 1 false warning in 10 000 h of
#: driving per indicator (docs/health-and-alarms.md section 6.4, Rice's level crossings of the
#: smoothed indicator with the alarm's persistence: metalastiks 1.37 / 1.40, mounts 1.30 /
#: 1.27, bumpers 1.30 / 1.30, bearing 2.18; rounded up to one decimal per kind). Action and
#: stop from the wear they must catch (section 6.3): metalastik 20 % stiffness loss (the
#: action limit) reads 1.24-1.45x its healthy twin, 10 % 1.12-1.20x, so the levels can only
#: sit above the warning: action 1.5x, stop 1.7x (30 % loss, extrapolated); the bearing's
#: and the mounts' wear barely move it (play and lost motion carry their decision), the
#: bumpers' wear does not show in driving: their action and stop flag a gross change only.
TRANSMISSIBILITY_FACTORS = {
    "metalastik": (1.4, 1.5, 1.7),
    "mount": (1.3, 1.8, 2.5),
    "bumper": (1.3, 1.8, 2.5),
    "bearing": (2.2, 3.0, 4.0),
}


#: CUSUM of minute means of ln(T / c_v) per member kind with a wear it must catch: (spread of
#: the healthy minute means, ln; threshold h in spreads), k = 2 spreads (tuned to a shift of 4
#: spreads, 26-31 %: a metalastik's action wear reads +24-45 %), h from the Gumbel tail of the
#: statistic on the tuning drives for 1e-4 false alarms per driving hour (docs/health-and-
#: alarms.md sections 6.4 and 6.7: spreads 0.065 / 0.066 metalastiks, 0.077 / 0.078 mounts;
#: h 6.7 / 6.8 and 10.2 / 9.6, the larger of each pair, rounded up). k = 1 (h 25) raised a
#: false trend alarm in 3.3 healthy hours of a tuning vehicle whose teach-in centre was off
#: by a few per cent; k = 2 tolerates a centre up to 13 % off. The bearing and the bumpers
#: have none: play and bumper wear do not move their transmissibility (6.3, monitor.md).
TREND_CUSUM = {
    "metalastik": (0.066, 7.0),
    "mount": (0.078, 10.5),
}
TREND_K = 2.0


def _default_trend() -> dict:
    """Per member with a wear CUSUM its
    :class:`~articulation.signal.monitor.trend_alarm.WearTrendParams` (:data:`TREND_CUSUM`,
    k = :data:`TREND_K`, a minute of valid windows per mean)."""
    from articulation.signal.monitor.trend_alarm import WearTrendParams

    return {
        m: WearTrendParams(*TREND_CUSUM[member_kind(m)], k=TREND_K)
        for m in MEMBERS
        if member_kind(m) in TREND_CUSUM
    }


def _default_limits() -> dict[str, hl.FailureModeLimits]:
    """Wear limits of the transmissibility indicators (:data:`TRANSMISSIBILITY_FACTORS`),
    relative to the vehicle's taught-in centre; no absolute cap (a ratio has none: the
    research note's wear limits in mm apply to the wear, not to the transmissibility)."""
    out = {}
    for m in MEMBERS:
        warning, action, stop = TRANSMISSIBILITY_FACTORS[member_kind(m)]
        out[m] = hl.FailureModeLimits(
            direction=hl.Direction.RISING,
            stop=hl.LevelLimit(factor=stop),
            action=hl.LevelLimit(factor=action),
            warning=hl.LevelLimit(factor=warning),
        )
    return out


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of the monitor; every field has a documented default."""

    fusion: AngleFusionParams = field(default_factory=AngleFusionParams)
    #: Valve diagnostics on the fused angle and rate (docs/estimators-valves.md, "Isolation"):
    #: a primary dropout or stuck primary must not blind them, a faulty gyro (which the fusion
    #: excludes) must not fake joint motion.
    valves: ValveDiagnosticsParams = field(
        default_factory=lambda: ValveDiagnosticsParams(rate_source="external", angle_source="fused")
    )
    sensors: SensorHealthParams = field(default_factory=SensorHealthParams)
    #: A primary DRIFT verdict is annunciated (``angle_primary.fault``) once it has stood this
    #: long (FAILED or RECOVERING), s: until then it may be a gyro offset's, which the fusion's
    #: re-check revokes 1.2-6.4 s after the verdict (docs/estimators-fusion.md). A real drift
    #: is caught 1-4 s after its onset, so its alarm comes 8-11 s after; a gain error's DRIFT
    #: lasts from a turn to the next switch event plus the 5 s recovery dwell.
    primary_drift_confirm_s: float = 7.0
    #: Tone estimate (eq 29 at the tracked frequency, a secondary indicator beside the band
    #: displacement): 2 s windows without overlap, which halves its cost against the
    #: estimator's default half overlap; a wear trend needs no finer time resolution.
    displacement: DisplacementParams = field(
        default_factory=lambda: DisplacementParams(overlap=0.0)
    )
    #: Operating window of the wear indicators: speed band (m/s) and minimum excitation, the
    #: band displacement in multiples of the sensor-noise floor (BAND_NOISE_FLOOR_M).
    window: hl.OperatingWindow = field(
        default_factory=lambda: hl.OperatingWindow(
            speed_min_mps=3.0, speed_max_mps=25.0, excitation_min=10.0
        )
    )
    #: Window of the band displacement, s (the simulator's truth uses the same).
    band_window_s: float = 1.0
    #: Wear indicator: median of the last this many valid windows, valid from the minimum on.
    smoothing_windows: int = 30
    smoothing_min: int = 10
    #: Teach-in: 600 valid windows (10 min of driving at one per second) or 2 h, spread over
    #: at least 3 half-hour periods of driving with 30 valid windows each (one smoothing
    #: length, so each period gives a value of its own): the trip medians of a healthy
    #: indicator spread by 0.03-0.08 in ln, so a centre from one or two drives is 5-10 % off
    #: and a CUSUM or a 1.3x limit drifts into it (docs/health-and-alarms.md 6.5).
    baseline: hl.BaselinePolicy = field(
        default_factory=lambda: hl.BaselinePolicy(
            n_samples=600,
            duration_s=7200.0,
            min_samples=120,
            min_periods=TEACH_IN_PERIODS,
            period_s=TEACH_IN_PERIOD_S,
            min_period_samples=30,
        )
    )
    #: Wear limits of the transmissibility, per member (docs/health-and-alarms.md section 6).
    limits: dict = field(default_factory=_default_limits)
    #: The sequential wear test ``<member>.wear.trend`` per member (None: none), section 6.4.
    trend: dict | None = field(default_factory=_default_trend)
    #: Transmissibility valid only above this speed per member kind, m/s (section 6.3).
    transmissibility_min_speed_mps: dict = field(
        default_factory=lambda: dict(TRANSMISSIBILITY_MIN_SPEED_MPS)
    )
    #: Alarm delays on the wear alarms (s of condition time) and their deadband.
    wear_on_delay_s: float = 30.0
    wear_off_delay_s: float = 60.0
    wear_deadband_fraction: float = 0.05
    #: Trend: slope random-walk density relative to the baseline scale, per s of usage.
    trend_slope_density: float = 1e-14
    #: Impact indicator of the damper mounts (:mod:`~articulation.signal.impacts`): 1 s windows
    #: on the vehicle-clock grid, load reversal of the damper pressure difference through
    #: +-2 bar.
    impacts: ImpactParams = field(default_factory=ImpactParams)
    #: Impact indicator: median of the last this many load-reversal windows (valid from the
    #: minimum on); reversals are rare (25-60 in 10 min of city driving).
    impact_smoothing_windows: int = 15
    impact_smoothing_min: int = 5
    #: Teach-in of the impact indicator: 20 updates (one per load-reversal window) or 1 h,
    #: over the same periods as the wear indicators' with 3 updates each.
    impact_baseline: hl.BaselinePolicy = field(
        default_factory=lambda: hl.BaselinePolicy(
            n_samples=20,
            duration_s=3600.0,
            min_samples=10,
            min_periods=TEACH_IN_PERIODS,
            period_s=TEACH_IN_PERIOD_S,
            min_period_samples=3,
        )
    )
    impact_limits: dict = field(default_factory=_default_impact_limits)
    #: Play indicator of the bearing (:func:`~articulation.signal.impacts.pooled_jerk_kurtosis`
    #: of the second difference, x and y pooled): 0.5 s windows (the knock of a crossing is
    #: brief; a shorter window dilutes it less), reversal of either damper's pressure
    #: difference through +-2 bar; median of the last 25 valid windows (from 10 on); the
    #: impact indicator's teach-in; its own limits.
    play_impacts: ImpactParams = field(default_factory=lambda: ImpactParams(window_s=0.5))
    play_difference_order: int = 2
    play_smoothing_windows: int = 25
    play_smoothing_min: int = 10
    play_limits: hl.FailureModeLimits = field(default_factory=_default_play_limits)
    #: Play windows are read only where the bearing's side-A band displacement (the latest
    #: 1 s band window ending by the play window's end) is at most this, m: above it the
    #: healthy bearing's 0.05 mm of play already rattles (docs/health-and-alarms.md 6.3).
    play_max_excitation_m: float = 30e-6
