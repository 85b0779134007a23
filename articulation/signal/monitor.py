"""The per-vehicle monitor: streams in, fused angle, indicators, health and alarms out.

:class:`VehicleMonitor` ties the estimators together (ISO 13374 blocks, architecture doc):

* data manipulation: redundant-angle fusion (:mod:`~articulation.signal.fusion`), the
  accelerometer-pair displacement estimate x = a/omega^2 (paper eq 29,
  :mod:`~articulation.signal.displacement`) for every monitored member, the impact statistics
  of the damper mounts at load reversals (:mod:`~articulation.signal.impacts`: lost motion
  knocks), valve diagnostics (:mod:`~articulation.signal.valves`, when present);
* state detection and health assessment: indicators gated by the operating window, baselines
  taught in, limits, event states (:mod:`~articulation.signal.health`);
* prognostics: trend and remaining useful life (:mod:`~articulation.signal.prognostics`);
* advisory generation: the alarm engine (:mod:`~articulation.signal.alarms`).

It consumes validated :class:`~articulation.batches.Batch` objects in sequence order.
**Chunk-invariant**: every part is, and conditions reach the alarm engine in the order
(time, alarm id) once every source has completed that time (a watermark), so the journal does
not depend on where batches were cut. **Checkpointable**: :meth:`state_dict` /
:meth:`from_state_dict`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import statistics
from dataclasses import dataclass, field

import numpy as np

from articulation.batches import TIME_TOLERANCE_S, Batch, leaves_gap, runs_backwards
from articulation.errors import DataError
from articulation.layout import (
    ANGLE_ALIGNMENT_ID,
    ANGLE_ALIGNMENT_ON_ID,
    ANGLE_PRIMARY_ID,
    DAMPER_SIDES,
    VEHICLE_SPEED_ID,
    Layout,
    default_layout,
    imu_channel_id,
    pressure_channel_id,
    setpoint_channel_id,
)
from articulation.signal import alarms as al
from articulation.signal import health as hl
from articulation.signal.angle_faults import (
    GyroFault,
    GyroStatus,
    GyroUnit,
    PrimaryFault,
    PrimaryStatus,
    Source,
)
from articulation.signal.band_displacement import BandDisplacement
from articulation.signal.displacement import DisplacementEstimator, DisplacementParams
from articulation.signal.fusion import AngleFusion, AngleFusionParams
from articulation.signal.impacts import ImpactIndicator, ImpactParams
from articulation.signal.prognostics import (
    TrendParams,
    TrendTracker,
    remaining_useful_life,
)
from articulation.signal.sensor_health import NO_STUCK_TEST, ChannelCheck, SensorHealthParams
from articulation.signal.valves import (
    SIDES,
    ValveDiagnosticsParams,
    ValveMonitor,
    ValveState,
    valve_alarm_policies,
    valve_conditions,
)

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
CONDITION_PERIOD_S = 0.5  # sensor-status conditions on a fixed grid (plus every change)
HISTORY_LEN = 1024  # indicator samples kept in memory per indicator for quick queries
_S_PER_H = 3600.0


def _default_impact_limits() -> dict[str, hl.FailureModeLimits]:
    """Limits of the impact indicator (median jerk kurtosis of load-reversal windows,
    :mod:`~articulation.signal.impacts`): warning 2x, action 4x, stop 6x the taught-in baseline
    (about 3, the Gaussian value), capped at 18. Measured on simulated city routes
    (docs/monitor.md): new 3.0-3.2, lost motion 0.5 mm 11-14, 1 mm 15-18, 2 mm 16-21; the
    indicator sees lost motion clearly from 0.5 mm on but grades its size only weakly."""
    return {
        m: hl.FailureModeLimits(
            direction=hl.Direction.RISING,
            stop=hl.LevelLimit(factor=6.0),
            action=hl.LevelLimit(factor=4.0),
            warning=hl.LevelLimit(factor=2.0),
            cap=18.0,
        )
        for m in IMPACT_MEMBERS
    }


def _default_play_limits() -> hl.FailureModeLimits:
    """Limits of the bearing's play indicator (median pooled kurtosis of the second
    difference of its x and y relative accelerations in 0.5 s load-reversal windows,
    :mod:`~articulation.signal.impacts`): warning 3x, action 8x, stop 24x the taught-in
    baseline, capped at 90. Measured on simulated 600 s city routes, seeds 2-4
    (docs/monitor.md): new 3.2-4.4 (a 25-window median of a healthy route up to 1.9x its
    route median); worn/new 5.0-9.2 at the warning play (0.5 mm), 9.2-14.4 at the action
    play (1 mm), 29 at the stop play (2 mm). The indicator sees play from 0.5 mm on; it
    grades 1 mm from 2 mm only weakly (a 25-window median of 1 mm of play reaches 60)."""
    return hl.FailureModeLimits(
        direction=hl.Direction.RISING,
        stop=hl.LevelLimit(factor=24.0),
        action=hl.LevelLimit(factor=8.0),
        warning=hl.LevelLimit(factor=3.0),
        cap=90.0,
    )


def _default_limits() -> dict[str, hl.FailureModeLimits]:
    """Wear limits of the displacement indicators, relative to the taught-in baseline with an
    absolute cap (anchors note, design point 4): warning 1.5x, action 2x, stop 3x baseline for
    the metalastiks, whose wear the band displacement does show (+32-58 % at 30 % stiffness
    loss); caps from the research note's wear limits (bearing play 1.0 mm, mount lost motion
    2 mm, metalastik deflection 3 mm, bumper 5 mm).

    The bearing and the mounts get the bumpers' wide factors 2.5x / 3.5x / 5x: their wear
    barely moves the band displacement (0.85-1.2x with bearing play, +4 % at 1 mm of mount lost
    motion; docs/monitor.md), so at 1.5x it raised only false warnings (three of the five false
    alarms of the detection campaign's nominal runs), while their impact indicators carry the
    wear decision. The wide limits still flag a gross change of the member's motion."""
    caps_m = {"bearing": 1.0e-3, "metalastik": 3.0e-3, "mount": 2.0e-3, "bumper": 5.0e-3}
    # The bumpers' band displacement is small (about 6 um) and follows speed most (0.3 to 1.4
    # times its median between 3 and 17 m/s): wider factors keep an hour of healthy city
    # driving free of warnings. Bumper wear itself barely shows in it (docs/monitor.md), nor
    # do bearing play and mount lost motion, which have impact indicators of their own.
    wide = (2.5, 3.5, 5.0)
    factors = {"bumper": wide, "bearing": wide, "mount": wide}
    out = {}
    for m in MEMBERS:
        kind = m.split("_")[0]
        cap = caps_m[kind]
        warning, action, stop = factors.get(kind, (1.5, 2.0, 3.0))
        out[m] = hl.FailureModeLimits(
            direction=hl.Direction.RISING,
            stop=hl.LevelLimit(factor=stop, absolute=cap),
            action=hl.LevelLimit(factor=action),
            warning=hl.LevelLimit(factor=warning),
            cap=cap,
        )
    return out


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of the monitor; every field has a documented default."""

    fusion: AngleFusionParams = field(default_factory=AngleFusionParams)
    valves: ValveDiagnosticsParams = field(default_factory=ValveDiagnosticsParams)
    sensors: SensorHealthParams = field(default_factory=SensorHealthParams)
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
    #: Teach-in: 600 valid windows (10 min of driving at one per second) or 2 h.
    baseline: hl.BaselinePolicy = field(
        default_factory=lambda: hl.BaselinePolicy(n_samples=600, duration_s=7200.0, min_samples=120)
    )
    limits: dict = field(default_factory=_default_limits)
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
    #: Teach-in of the impact indicator: 20 updates (one per load-reversal window) or 1 h.
    impact_baseline: hl.BaselinePolicy = field(
        default_factory=lambda: hl.BaselinePolicy(n_samples=20, duration_s=3600.0, min_samples=10)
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


def _wear_indicator(member: str) -> str:
    return f"{member}.displacement_m"


def _failure_mode(member: str) -> str:
    return f"{member}.wear"


def _impact_indicator(member: str) -> str:
    return f"{member}.impact_kurtosis"


def _impact_failure_mode(member: str) -> str:
    return f"{member}.lost_motion"


def _play_failure_mode(member: str) -> str:
    return f"{member}.play"


class VehicleMonitor:
    """Monitoring of one vehicle (see the module docstring).

    Parameters
    ----------
    vehicle_id : str
        The vehicle this monitor belongs to (batches of other vehicles are refused).
    layout : Layout, optional
        The channel catalogue (default :func:`articulation.layout.default_layout`).
    config : MonitorConfig, optional
    """

    def __init__(
        self, vehicle_id: str, layout: Layout | None = None, config: MonitorConfig | None = None
    ):
        self.vehicle_id = vehicle_id
        self.layout = layout or default_layout()
        self.config = config or MonitorConfig()
        self._pairs = {
            fs: [
                p for p in self.layout.pairs() if p.member in MEMBERS and p.channel_a.rate_hz == fs
            ]
            for fs in sorted({p.channel_a.rate_hz for p in self.layout.pairs()})
        }
        self._disp = {
            fs: DisplacementEstimator(
                [self.layout.component(p.member).frequency_hz(p.axis) for p in pairs],
                fs,
                self.config.displacement,
            )
            for fs, pairs in self._pairs.items()
            if pairs
        }
        self._band = {
            fs: BandDisplacement(
                [self.layout.component(p.member).frequency_hz(p.axis) for p in pairs],
                fs,
                self.config.band_window_s,
            )
            for fs, pairs in self._pairs.items()
            if pairs
        }
        self._impact_members = {
            fs: [p.member for p in pairs if p.member in IMPACT_MEMBERS]
            for fs, pairs in self._pairs.items()
        }
        self._impact_members = {fs: ms for fs, ms in self._impact_members.items() if ms}
        self._impacts = self._new_impact_estimators()
        # the bearing's two axes on one clock: the play indicator's columns (x, y)
        self._play_fs, self._play_cols = None, []
        for fs, pairs in self._pairs.items():
            cols = [j for j, p in enumerate(pairs) if p.member == PLAY_MEMBER]
            if len(cols) == 2:
                self._play_fs, self._play_cols = fs, cols
        self._play = self._new_play_estimator()
        play = [PLAY_MEMBER] if self._play is not None else []
        self._fusion = AngleFusion(self.config.fusion)
        self._valves = ValveMonitor(self.config.valves)
        # every sensor but the primary angle sensor (the fusion diagnoses it in depth)
        self._checks = {
            c.id: ChannelCheck(c.rate_hz, c.kind not in NO_STUCK_TEST, self.config.sensors)
            for c in self.layout.channels
            if c.sensor and c.sensor != "angle_primary" and not c.is_event
        }
        self._sensor_of = {cid: self.layout.channel(cid).sensor for cid in self._checks}
        self._channels_of: dict[str, list[str]] = {}
        for cid, sensor in self._sensor_of.items():
            self._channels_of.setdefault(sensor, []).append(cid)
        self._sensor_fault: dict[str, str] = {}  # sensor component -> cause, while faulty
        self._valve_last: dict[str, dict] = {}
        impact_members = [m for ms in self._impact_members.values() for m in ms]
        specs = [hl.IndicatorSpec(_wear_indicator(m), m, "m") for m in MEMBERS]
        specs += [hl.IndicatorSpec(_impact_indicator(m), m, "1") for m in impact_members]
        specs += [hl.IndicatorSpec(_impact_indicator(m), m, "1") for m in play]
        modes = [
            hl.FailureMode(_failure_mode(m), m, _wear_indicator(m), self.config.limits[m])
            for m in MEMBERS
        ]
        modes += [
            hl.FailureMode(
                _impact_failure_mode(m), m, _impact_indicator(m), self.config.impact_limits[m]
            )
            for m in impact_members
        ]
        modes += [
            hl.FailureMode(_play_failure_mode(m), m, _impact_indicator(m), self.config.play_limits)
            for m in play
        ]
        #: failure mode -> the indicator it watches (trends restore with its baseline)
        self._indicator_of = {f.name: f.indicator for f in modes}
        self._health = hl.HealthMonitor(
            specs,
            modes,
            self.config.baseline,
            {_impact_indicator(m): self.config.impact_baseline for m in [*impact_members, *play]},
        )
        self._alarms = al.AlarmEngine(self._alarm_policies())
        self._trends: dict[str, TrendTracker] = {}
        self._last_trend: dict[str, dict] = {}
        self._pending: list[al.Condition] = []
        self._gaps: list[tuple[float, float]] = []
        self._last_key: dict[str, tuple[bool, bool]] = {}
        self._history: dict[str, list] = {s.name: [] for s in specs}
        self._smooth: dict[str, list[float]] = {m: [] for m in MEMBERS}
        self._smooth.update({_impact_indicator(m): [] for m in impact_members})
        self._smooth.update({_impact_indicator(m): [] for m in play})
        self._last_angle_rad = 0.0  # hold value for rotating the bearing's front side
        self._last_speed_mps = math.nan
        self._last_status = (int(PrimaryStatus.OK), int(PrimaryFault.NONE))
        self._next_condition_t = 0.0
        self._fused_last: dict = {}
        self._seq = -1
        self._t_end_s = -math.inf
        self._samples = 0
        self._invalid_until = dict.fromkeys(self._disp, -math.inf)

    # -- configuration ------------------------------------------------------------------------

    def _new_impact_estimators(self) -> dict[float, ImpactIndicator]:
        return {
            fs: ImpactIndicator(len(ms), fs, self.config.impacts)
            for fs, ms in self._impact_members.items()
        }

    def _new_play_estimator(self) -> ImpactIndicator | None:
        if self._play_fs is None:
            return None
        return ImpactIndicator(
            2,
            self._play_fs,
            self.config.play_impacts,
            pooled=True,
            pooled_order=self.config.play_difference_order,
            per_channel=False,
        )

    def _alarm_policies(self) -> dict[str, al.AlarmPolicy]:
        c = self.config
        pol = {}
        fms = [_failure_mode(m) for m in MEMBERS]
        fms += [_impact_failure_mode(m) for ms in self._impact_members.values() for m in ms]
        if self._play is not None:
            fms.append(_play_failure_mode(PLAY_MEMBER))
        for fm in fms:
            for level in hl.LEVELS:
                pol[f"{fm}.{level}"] = al.AlarmPolicy(
                    direction=hl.Direction.RISING,
                    deadband_fraction=c.wear_deadband_fraction,
                    on_delay_s=c.wear_on_delay_s,
                    off_delay_s=c.wear_off_delay_s,
                    latching=level in ("action", "stop"),
                )
        # the fusion's status already has its own confirmation logic; the delays only keep a
        # primary that flips between FAILED and RECOVERING from chattering the alarm
        pol.update(valve_alarm_policies())
        for sensor in sorted(
            {
                c.sensor
                for c in self.layout.channels
                if c.sensor and c.sensor != "angle_primary" and not c.is_event
            }
        ):
            # conditions come only at flag changes (sample-exact), so no delay timer could
            # run out between them; the run lengths are the confirmation
            pol[f"{sensor}.signal_fault"] = al.AlarmPolicy(direction=hl.Direction.RISING)
        pol["angle_primary.fault"] = al.AlarmPolicy(
            direction=hl.Direction.RISING, on_delay_s=0.2, off_delay_s=10.0
        )
        # the fusion's verdict on the gyro-difference path (either IMU's yaw-rate gyro;
        # GyroFault code as the value), with the primary's delays
        pol["imu.fault"] = al.AlarmPolicy(
            direction=hl.Direction.RISING, on_delay_s=0.2, off_delay_s=10.0
        )
        return pol

    @staticmethod
    def _priority(level: str) -> al.Priority:
        return {
            "warning": al.Priority.LOW,
            "action": al.Priority.HIGH,
            "stop": al.Priority.CRITICAL,
        }[level]

    # -- processing ---------------------------------------------------------------------------

    def process(self, batch: Batch) -> MonitorUpdate:
        """Consume one validated batch (next in sequence; gaps are allowed)."""
        if batch.vehicle_id != self.vehicle_id:
            raise DataError(
                f"batch of vehicle {batch.vehicle_id!r} sent to the monitor of {self.vehicle_id!r}"
            )
        if batch.seq <= self._seq:
            raise DataError(f"batch seq {batch.seq} is not after the last processed ({self._seq})")
        if runs_backwards(self._t_end_s, batch.t_start_s):
            raise DataError(
                f"batch starts at {batch.t_start_s} s, before the end of the last "
                f"one ({self._t_end_s} s): times run backwards"
            )
        gap = None
        if math.isfinite(self._t_end_s) and leaves_gap(self._t_end_s, batch.t_start_s):
            gap = (self._t_end_s, batch.t_start_s)
            self._restart_streams()
        series: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        fused = self._run_fusion(batch, series)
        indicators = self._run_displacement(batch, series)
        indicators += self._run_valves(batch, series)
        self._run_sensor_checks(batch)
        _, ya, va = self._block(batch, ANGLE_PRIMARY_ID)
        if va.any():
            self._last_angle_rad = float(ya[va][-1])
        self._record_raw_series(batch, series)
        new_journal = self._run_alarms(batch.t_end_s)
        self._seq = batch.seq
        self._t_end_s = batch.t_end_s
        self._samples += batch.n_samples
        if gap is not None:
            self._gaps.append(gap)
            del self._gaps[:-100]
        return MonitorUpdate(
            self.vehicle_id,
            batch.seq,
            batch.t_end_s,
            batch.n_samples,
            indicators,
            new_journal,
            series,
            fused,
            gap,
        )

    def _restart_streams(self) -> None:
        """A gap in the data (lost batches, a parked bus): the sample-level estimators start
        afresh at the next batch; baselines, health, trends and alarms carry on. Conditions
        already reported are delivered first (every source has reported up to the last
        batch's end, and the restarted ones report only later times)."""
        self._pending.sort(key=lambda c: (c.t_s, c.alarm_id))
        ready, self._pending = self._pending, []
        self._deliver(ready)
        # the gyro calibration outlives the gap (a cold start would otherwise learn the bias
        # from scratch, with nothing but the switch if the primary is out or frozen)
        self._fusion = self._fusion.restarted()
        self._valves = ValveMonitor(self.config.valves)
        for chk in self._checks.values():  # a gap is not a dropout of the sensors
            chk.invalid_run = chk.equal_run = 0
            chk.last_value = np.nan
        self._disp = {
            fs: DisplacementEstimator(
                [self.layout.component(p.member).frequency_hz(p.axis) for p in self._pairs[fs]],
                fs,
                self.config.displacement,
            )
            for fs in self._disp
        }
        self._band = {
            fs: BandDisplacement(est.f_nominal_hz, fs, self.config.band_window_s)
            for fs, est in self._band.items()
        }
        self._impacts = self._new_impact_estimators()
        self._play = self._new_play_estimator()
        self._fused_last = {}
        self._last_status = (int(PrimaryStatus.OK), int(PrimaryFault.NONE))

    def _block(self, batch: Batch, cid: str):
        """(times, values, valid) of a channel in the batch; empty arrays when absent."""
        b = batch.blocks.get(cid)
        if b is None:
            z = np.zeros(0)
            return z, z, np.zeros(0, bool)
        ch = self.layout.channel(cid)
        valid = b.valid if b.valid is not None else np.ones(b.values.size, bool)
        return b.times_s(ch.rate_hz), b.values, valid

    def _run_fusion(self, batch: Batch, series: dict) -> dict:
        ta, ya, va = self._block(batch, ANGLE_PRIMARY_ID)
        g1 = self._block(batch, imu_channel_id("front", "gyro_z"))
        g2 = self._block(batch, imu_channel_id("rear", "gyro_z"))
        n = min(g1[1].size, g2[1].size)
        ok = g1[2][:n] & g2[2][:n]
        tal, _, val = self._block(batch, ANGLE_ALIGNMENT_ID)
        ton, _, von = self._block(batch, ANGLE_ALIGNMENT_ON_ID)  # "still ON" level reports
        out = self._fusion.process(
            {
                "angle_t_s": ta,
                "angle_rad": np.where(va, ya, np.nan),
                "gyro_t_s": g1[0][:n][ok],
                "omega1_radps": g1[1][:n][ok],
                "omega2_radps": g2[1][:n][ok],
                "alignment_t_s": tal[val],
                "alignment_on_t_s": ton[von],
                "t_end_s": batch.t_end_s - TIME_TOLERANCE_S,
            }
        )  # [t_start_s, t_end_s): excluded
        if len(out):
            series["angle/fused"] = (out.t_s, out.angle_rad)
            series["angle/fused_sigma"] = (out.t_s, out.angle_sigma_rad)
            series["angle/rate"] = (out.t_s, out.rate_radps)
            self._fused_last = {
                "t_s": float(out.t_s[-1]),
                "angle_rad": float(out.angle_rad[-1]),
                "sigma_rad": float(out.angle_sigma_rad[-1]),
                "rate_radps": float(out.rate_radps[-1]),
                "trusted_sources": [
                    s.name.lower() for s in Source if int(out.sources[-1]) & int(s)
                ],
                "primary_status": PrimaryStatus(int(out.status[-1])).name.lower(),
                "primary_fault": PrimaryFault(int(out.fault[-1])).name.lower(),
                "gyro_status": GyroStatus(int(out.gyro_status[-1])).name.lower(),
                "gyro_fault": GyroFault(int(out.gyro_fault[-1])).name.lower(),
                "gyro_units": [u.name.lower() for u in GyroUnit if int(out.gyro_unit[-1]) & int(u)],
            }
            self._status_conditions(out)
        if ta.size:
            series["angle/primary"] = (ta[va], ya[va])
        return self._fused_last

    def _status_conditions(self, out) -> None:
        """Primary-sensor and gyro-path fault alarms (``angle_primary.fault``, ``imu.fault``):
        a condition of each at every change of either status and on a fixed grid."""
        status = out.status.astype(int)
        fault = out.fault.astype(int)
        g_status = out.gyro_status.astype(int)
        g_fault = out.gyro_fault.astype(int)
        prev = tuple(self._last_status)
        if len(prev) == 2:  # (primary status, fault) before the gyro path had a status
            prev = (*prev, int(GyroStatus.OK), int(GyroFault.NONE))
        for i in range(out.t_s.size):
            cur = (int(status[i]), int(fault[i]), int(g_status[i]), int(g_fault[i]))
            t = float(out.t_s[i])
            if cur != prev or t >= self._next_condition_t - TIME_TOLERANCE_S:
                active = cur[0] == PrimaryStatus.FAILED
                self._pending.append(
                    al.Condition("angle_primary.fault", t, active, float(cur[1]), al.Priority.HIGH)
                )
                self._pending.append(
                    al.Condition(
                        "imu.fault", t, cur[2] == GyroStatus.FAILED, float(cur[3]), al.Priority.HIGH
                    )
                )
                while self._next_condition_t <= t + TIME_TOLERANCE_S:
                    self._next_condition_t += CONDITION_PERIOD_S
            prev = cur
        self._last_status = prev

    def _angle_at(self, batch: Batch, t_s: np.ndarray) -> np.ndarray:
        """Primary angle (rad) held from the latest valid sample at or before each time; the
        bearing's front-side sensor is rotated with it into the rear frame. (A stuck primary
        thus skews the bearing pair a little, docs/monitor.md; the fused angle would not, but
        it is not yet known for a batch's last samples, so using it would make the results
        depend on where batches are cut.)"""
        ta, ya, va = self._block(batch, ANGLE_PRIMARY_ID)
        ta = np.concatenate(([-math.inf], ta[va]))
        ya = np.concatenate(([self._last_angle_rad], ya[va]))
        return ya[np.searchsorted(ta, t_s, side="right") - 1]

    def _pair_arrays(self, batch: Batch, fs: float):
        pairs = self._pairs[fs]
        k0 = k1 = None
        cols_a, cols_b, bad = [], [], False
        gamma = None
        for p in pairs:
            ba, bb = batch.blocks.get(p.channel_a.id), batch.blocks.get(p.channel_b.id)
            if ba is None or bb is None:
                return None
            k0, k1 = ba.k0, ba.k0 + ba.values.size
            a, b = ba.values, bb.values
            if p.member == "bearing":  # side A on the front body: rotate into the rear frame
                other = next(q for q in pairs if q.member == "bearing" and q.axis != p.axis)
                o = batch.blocks.get(other.channel_a.id)
                if o is None:
                    return None
                if gamma is None:
                    gamma = self._angle_at(batch, (k0 + np.arange(a.size)) / fs)
                c, s = np.cos(gamma), np.sin(gamma)
                a = c * a - s * o.values if p.axis == "x" else s * o.values + c * a
            for blk in (ba, bb):
                if blk.valid is not None and not blk.valid.all():
                    bad = True
            cols_a.append(a)
            cols_b.append(b)
        return np.column_stack(cols_a), np.column_stack(cols_b), k0, k1, bad

    def _run_displacement(self, batch: Batch, series: dict) -> list[dict]:
        """Per member: the band displacement (eq 29 bin by bin, :mod:`band_displacement`) is
        the wear indicator; the tone estimate at the tracked frequency (eq 29 at one frequency,
        :mod:`displacement`) and that frequency are reported beside it when their window is
        valid (a stiffness loss shows as a frequency drop)."""
        indicators = []
        speed = self._block(batch, VEHICLE_SPEED_ID)
        for fs, est in self._disp.items():
            arrays = self._pair_arrays(batch, fs)
            if arrays is None:
                continue  # a pair channel missing for this batch: nothing to analyse
            a, b, k0, k1, bad = arrays
            if bad:
                self._invalid_until[fs] = k1 / fs + max(
                    est.params.window_s, self._band[fs].window_s
                )
            pairs = self._pairs[fs]
            per_member: dict[str, list[int]] = {}
            for j, p in enumerate(pairs):
                per_member.setdefault(p.member, []).append(j)
            t_band, amp_band = self._band[fs].process(k0, b - a)
            if t_band.size:
                v_at = self._speed_at(t_band, speed, advance=False)
                clean = t_band > self._invalid_until[fs] + TIME_TOLERANCE_S
                for member, cols in per_member.items():
                    amp = np.sqrt(np.sum(amp_band[:, cols] ** 2, axis=1))
                    excitation = amp / BAND_NOISE_FLOOR_M
                    ok = clean & self.config.window.mask(v_at, excitation)
                    smooth, smooth_ok = self._rolling_median(member, amp, ok)
                    name = _wear_indicator(member)
                    indicators.append(
                        {
                            "name": name,
                            "unit": "m",
                            "t_s": t_band,
                            "values": smooth,
                            "valid": smooth_ok,
                        }
                    )
                    indicators.append(
                        {
                            "name": f"{member}.window_displacement_m",
                            "unit": "m",
                            "t_s": t_band,
                            "values": amp,
                            "valid": ok,
                        }
                    )
                    series[f"displacement/{member}"] = (t_band, amp)
                    self._assess(member, t_band, smooth, smooth_ok)
            if fs in self._impacts:
                indicators += self._run_impacts(batch, fs, k0, b - a, speed)
            if fs == self._play_fs:
                indicators += self._run_play(batch, fs, k0, b - a, speed)
            win = est.process(a, b)
            if win.n_windows:
                for member, cols in per_member.items():
                    ok = np.all(win.valid[:, cols], axis=1)
                    if not ok.any():
                        continue
                    tone = np.sqrt(np.sum(win.amplitude_m[:, cols] ** 2, axis=1))
                    indicators.append(
                        {
                            "name": f"{member}.tone_displacement_m",
                            "unit": "m",
                            "t_s": win.t_s,
                            "values": tone,
                            "valid": ok,
                        }
                    )
                    for j in cols:
                        indicators.append(
                            {
                                "name": f"{member}.{pairs[j].axis}.frequency_hz",
                                "unit": "Hz",
                                "t_s": win.t_s,
                                "values": win.frequency_hz[:, j],
                                "valid": win.valid[:, j],
                            }
                        )
            self._speed_at(np.zeros(0), speed)  # remember the last speed sample
        return indicators

    def _run_impacts(
        self, batch: Batch, fs: float, k0: int, rel_acc: np.ndarray, speed
    ) -> list[dict]:
        """Impact indicator of the damper mounts (:mod:`impacts`): per window the jerk
        kurtosis and impact count of a_B - a_A, valid in load-reversal windows (the damper's
        pressure difference through +-reversal_pa) inside the operating window's speed band
        with no sample missing; the health indicator is the median of the last
        ``impact_smoothing_windows`` valid windows, fed to the health only when it changes
        (between reversals there is nothing new to say about lost motion)."""
        members = self._impact_members[fs]
        cols = [next(j for j, p in enumerate(self._pairs[fs]) if p.member == m) for m in members]
        n = rel_acc.shape[0]
        acc = rel_acc[:, cols]
        load = np.zeros((n, len(members)))
        ok = np.ones((n, len(members)), bool)
        for j, m in enumerate(members):
            pair = self._pairs[fs][cols[j]]
            for blk in (batch.blocks[pair.channel_a.id], batch.blocks[pair.channel_b.id]):
                if blk.valid is not None:
                    ok[:, j] &= blk.valid
            side = IMPACT_MEMBERS[m]
            p1 = batch.blocks.get(pressure_channel_id(side, 1))
            p2 = batch.blocks.get(pressure_channel_id(side, 2))
            same_grid = (
                p1 is not None
                and p2 is not None
                and self.layout.channel(pressure_channel_id(side, 1)).rate_hz == fs
                and p1.k0 == p2.k0 == k0
                and p1.values.size == p2.values.size == n
            )
            if not same_grid:
                ok[:, j] = False  # no load on this clock: no window can be judged
                continue
            load[:, j] = p2.values - p1.values
            for blk in (p1, p2):
                if blk.valid is not None:
                    ok[:, j] &= blk.valid
        out = self._impacts[fs].process(k0, acc, load, ok)
        t = out["t_s"]
        if not t.size:
            return []
        v_at = self._speed_at(t, speed, advance=False)
        in_speed = self.config.window.mask(v_at, np.full(t.size, np.inf))
        indicators = []
        for j, m in enumerate(members):
            valid = out["complete"][:, j] & out["reversal"][:, j] & in_speed
            kurt = out["kurtosis"][:, j]
            valid &= np.isfinite(kurt)
            name = _impact_indicator(m)
            smooth, smooth_ok = self._rolling_median(
                name,
                kurt,
                valid,
                self.config.impact_smoothing_windows,
                self.config.impact_smoothing_min,
            )
            indicators.append(
                {"name": name, "unit": "1", "t_s": t, "values": smooth, "valid": smooth_ok}
            )
            indicators.append(
                {
                    "name": f"{m}.window_impact_kurtosis",
                    "unit": "1",
                    "t_s": t,
                    "values": kurt,
                    "valid": valid,
                }
            )
            indicators.append(
                {
                    "name": f"{m}.window_impacts",
                    "unit": "1",
                    "t_s": t,
                    "values": out["impacts"][:, j].astype(float),
                    "valid": valid,
                }
            )
            if smooth_ok.any():
                self._assess(
                    m,
                    t[smooth_ok],
                    smooth[smooth_ok],
                    smooth_ok[smooth_ok],
                    name,
                    _impact_failure_mode(m),
                )
        return indicators

    def _run_play(self, batch: Batch, fs: float, k0: int, rel_acc: np.ndarray, speed) -> list[dict]:
        """Play indicator of the bearing (:func:`impacts.pooled_jerk_kurtosis`): per window
        the kurtosis of the second difference of its x and y relative accelerations (rear
        frame) pooled, valid in
        windows where either damper's pressure difference passes through +-reversal_pa (the
        lateral pin force reverses with the damper forces, and only a reversal makes the ring
        cross its clearance and knock), inside the speed band with no sample missing; smoothed
        and assessed like the mounts' impact indicator."""
        pairs = self._pairs[fs]
        n = rel_acc.shape[0]
        acc = rel_acc[:, self._play_cols]
        load = np.zeros((n, 2))
        ok = np.ones(n, bool)
        for j in self._play_cols:
            for blk in (batch.blocks[pairs[j].channel_a.id], batch.blocks[pairs[j].channel_b.id]):
                if blk.valid is not None:
                    ok &= blk.valid
        have_load = np.zeros(2, bool)
        for j, side in enumerate(PLAY_DAMPERS):
            p1 = batch.blocks.get(pressure_channel_id(side, 1))
            p2 = batch.blocks.get(pressure_channel_id(side, 2))
            if (
                p1 is None
                or p2 is None
                or self.layout.channel(pressure_channel_id(side, 1)).rate_hz != fs
                or not (p1.k0 == p2.k0 == k0 and p1.values.size == p2.values.size == n)
            ):
                continue
            good = np.ones(n, bool)
            for blk in (p1, p2):
                if blk.valid is not None:
                    good &= blk.valid
            # a lost pressure sample cannot fake a reversal: it reads as zero load
            load[:, j] = np.where(good, p2.values - p1.values, 0.0)
            have_load[j] = True
        if not have_load.any():
            ok[:] = False  # no load on this clock: no window can be judged
        both = np.column_stack([ok, ok])
        out = self._play.process(k0, acc, load, both)
        t = out["t_s"]
        if not t.size:
            return []
        v_at = self._speed_at(t, speed, advance=False)
        in_speed = self.config.window.mask(v_at, np.full(t.size, np.inf))
        kurt = out["pooled_kurtosis"]
        valid = out["complete"][:, 0] & out["reversal"].any(axis=1) & in_speed & np.isfinite(kurt)
        m = PLAY_MEMBER
        name = _impact_indicator(m)
        smooth, smooth_ok = self._rolling_median(
            name, kurt, valid, self.config.play_smoothing_windows, self.config.play_smoothing_min
        )
        indicators = [
            {"name": name, "unit": "1", "t_s": t, "values": smooth, "valid": smooth_ok},
            # no impact count: the first difference that counts them is dominated by the
            # bearing's modal response, and the count does not separate play (0.4 against 0.4
            # per window at 0.5 mm)
            {
                "name": f"{m}.window_impact_kurtosis",
                "unit": "1",
                "t_s": t,
                "values": kurt,
                "valid": valid,
            },
        ]
        if smooth_ok.any():
            self._assess(
                m,
                t[smooth_ok],
                smooth[smooth_ok],
                smooth_ok[smooth_ok],
                name,
                _play_failure_mode(m),
            )
        return indicators

    def _run_valves(self, batch: Batch, series: dict) -> list[dict]:
        """Valve diagnostics (:mod:`valves`): states, indicators, conditions, emergency."""
        diag = self._valves.process_batch(batch)
        if not len(diag):
            return []
        self._pending += valve_conditions(diag, self.config.valves)
        out = []
        for v, side in enumerate(SIDES):
            series[f"valve/{side}/state"] = (diag.t_s, diag.state[:, v].astype(float))
            for name, unit, values in (
                ("gain", "-", diag.gain[:, v]),
                ("offset_pa", "Pa", diag.offset_pa[:, v]),
                ("time_constant_s", "s", diag.time_constant_s[:, v]),
            ):
                ok = np.isfinite(values)
                if ok.any():
                    out.append(
                        {
                            "name": f"valve_{side}.{name}",
                            "unit": unit,
                            "t_s": diag.t_s,
                            "values": values,
                            "valid": ok,
                        }
                    )
            self._valve_last[side] = {
                "t_s": float(diag.t_s[-1]),
                "state": ValveState(int(diag.state[-1, v])),
                "gain": _num(diag.gain[-1, v]),
                "offset_pa": _num(diag.offset_pa[-1, v]),
                "time_constant_s": _num(diag.time_constant_s[-1, v]),
                "setpoint_pa": _num(diag.setpoint_pa[-1, v]),
                "verified": bool(diag.verified[-1, v]),
            }
        return out

    def _run_sensor_checks(self, batch: Batch) -> None:
        """Dropout and stuck output of every sensor channel (:mod:`sensor_health`); a channel
        absent from the batch counts as missing over the batch. A sensor is faulty while any
        of its channels is; the changes become conditions at the samples that caused them."""
        from articulation.batches import grid_range

        flags = {c: chk.faulty for c, chk in self._checks.items()}
        events = []
        for cid, check in self._checks.items():
            ch = self.layout.channel(cid)
            b = batch.blocks.get(cid)
            if b is None:
                k0, k1 = grid_range(batch.t_start_s, batch.t_end_s, ch.rate_hz)
                values, valid = np.zeros(k1 - k0), np.zeros(k1 - k0, bool)
            else:
                k0, values = b.k0, b.values
                valid = b.valid if b.valid is not None else np.ones(values.size, bool)
            if ch.rate_hz is None:  # event channel: the values are the timestamps
                time_of = values.__getitem__
            else:
                time_of = functools.partial(_grid_time, k0, ch.rate_hz)
            events += [
                (ti, cid, faulty, cause) for ti, faulty, cause in check.feed(values, valid, time_of)
            ]
        events.sort()
        for t, cid, faulty, cause in events:
            flags[cid] = faulty
            sensor = self._sensor_of[cid]
            active = any(flags[c] for c in self._channels_of[sensor])
            was = sensor in self._sensor_fault
            if active == was:
                continue
            if active:
                self._sensor_fault[sensor] = cause
            else:
                del self._sensor_fault[sensor]
            self._pending.append(
                al.Condition(
                    f"{sensor}.signal_fault",
                    float(t),
                    active,
                    1.0 if active else 0.0,
                    al.Priority.MEDIUM,
                )
            )

    def _rolling_median(
        self,
        member: str,
        amp: np.ndarray,
        ok: np.ndarray,
        n_max: int | None = None,
        n_min: int | None = None,
    ):
        """Median of the last ``n_max`` (default ``config.smoothing_windows``) valid windows
        after each window, valid once ``n_min`` (default ``config.smoothing_min``) are in.

        The band displacement of a healthy member varies with speed and road (0.3 to 1.4 times
        its median between 3 and 17 m/s on the simulated city routes) and has heavy tails in
        manoeuvres (99th percentile 2.4 to 3 times the median); the median of the last half
        minute of valid windows is the wear indicator, so that a limit means a sustained
        change, not a pothole. Valid once ``config.smoothing_min`` windows are in."""
        buf = self._smooth[member]
        out = np.full(amp.size, np.nan)
        valid = np.zeros(amp.size, bool)
        n_max = self.config.smoothing_windows if n_max is None else n_max
        n_min = self.config.smoothing_min if n_min is None else n_min
        for i in np.flatnonzero(ok):
            buf.append(float(amp[i]))
            del buf[:-n_max]
            if len(buf) >= n_min:
                out[i] = statistics.median(buf)  # as np.median, without its per-call cost
                valid[i] = True
        return out, valid

    def _speed_at(self, t_s: np.ndarray, speed, advance: bool = True) -> np.ndarray:
        """Speed (m/s) held from the latest valid sample at or before each time; with
        ``advance`` the batch's last sample becomes the held value for later batches."""
        ts, vs, ok = speed
        ts, vs = ts[ok], vs[ok]
        out = np.full(t_s.size, self._last_speed_mps)
        if ts.size:
            idx = np.searchsorted(ts, t_s, side="right") - 1
            out = np.where(idx >= 0, vs[np.clip(idx, 0, None)], self._last_speed_mps)
            if advance:
                self._last_speed_mps = float(vs[-1])
        return out

    def _assess(
        self, member: str, t_s, values, valid, name: str | None = None, fm: str | None = None
    ) -> None:
        """Health, alarm conditions, history and trend of one indicator (default the
        member's displacement indicator and wear failure mode)."""
        name = _wear_indicator(member) if name is None else name
        fm = _failure_mode(member) if fm is None else fm
        assessed = self._health.update(name, t_s, values, valid)[fm]
        for level in hl.LEVELS:
            self._pending += al.conditions_from_assessment(
                assessed, level, f"{fm}.{level}", self._priority(level)
            )
        hist = self._history[name]
        hist.extend(zip(t_s.tolist(), values.tolist(), valid.tolist(), strict=True))
        del hist[:-HISTORY_LEN]
        base = self._health.baseline(name)
        if base is None:
            return
        if fm not in self._trends:
            self._trends[fm] = TrendTracker(self._trend_params(base))
        assessed_ok = valid & (assessed.state != hl.HealthState.UNKNOWN)
        tr = self._trends[fm].update(t_s, values, assessed_ok)
        if tr.level.size:
            self._last_trend[fm] = {
                k: np.asarray(getattr(tr, k))[-1:].copy()
                for k in ("usage_s", "level", "slope", "covariance", "n_updates", "span_s")
            }

    def _trend_params(self, base) -> TrendParams:
        std = max(base.scale, 1e-7)
        return TrendParams(
            measurement_std=std,
            slope_noise_density=self.config.trend_slope_density * std**2,
            initial_slope_std=std,
        )

    def _record_raw_series(self, batch: Batch, series: dict) -> None:
        for side in DAMPER_SIDES:
            t1, p1, ok1 = self._block(batch, pressure_channel_id(side, 1))
            t2, p2, ok2 = self._block(batch, pressure_channel_id(side, 2))
            n = min(p1.size, p2.size)
            if n:
                series[f"pressure/{side}/dp"] = (t1[:n], p2[:n] - p1[:n])
            ts, sp, _ = self._block(batch, setpoint_channel_id(side))
            if sp.size:
                series[f"pressure/{side}/setpoint"] = (ts, sp)

    def _watermark(self, t_end_s: float) -> float:
        """Time up to which every condition source has reported: no condition still to come
        can be earlier. Fusion rows come in grid order, so later ones follow its last row; the
        band-displacement windows lie on the clock grid and each is emitted as soon as its
        last sample has arrived, so later ones end after t_end."""
        return min(self._fused_last.get("t_s", -math.inf), t_end_s, self._valves.processed_until_s)

    def _run_alarms(self, t_end_s: float) -> list:
        mark = self._watermark(t_end_s)
        ready = [c for c in self._pending if c.t_s <= mark]
        if not ready:
            return []
        self._pending = [c for c in self._pending if c.t_s > mark]
        ready.sort(key=lambda c: (c.t_s, c.alarm_id))
        return self._deliver(ready)

    def _deliver(self, ready: list) -> list:
        """Feed conditions (in time order) to the alarm engine; returns the new journal."""
        before = len(self._alarms.journal)
        for c in ready:
            # A quiet alarm (no active condition, no delay running) whose condition repeats
            # what it last said changes nothing but the remembered value: skip it. Alarms with
            # a timer or an active condition get every input, so delays and deadbands act
            # exactly as without the filter. ~100 conditions/s otherwise cost more than all
            # the estimators together.
            key = (c.active, c.valid)
            st = self._alarms.state(c.alarm_id) if c.alarm_id in self._last_key else None
            if (
                st is not None
                and self._last_key[c.alarm_id] == key
                and not st.condition_active
                and math.isnan(st.raise_pending_since_s)
                and math.isnan(st.clear_pending_since_s)
            ):
                continue
            self._last_key[c.alarm_id] = key
            self._alarms.process([c])
        return list(self._alarms.journal.entries[before:])

    # -- queries -----------------------------------------------------------------------------

    @property
    def alarms(self) -> al.AlarmEngine:
        """The vehicle's alarm engine (acknowledge, shelve, reset, journal, KPIs)."""
        return self._alarms

    @property
    def emergency(self) -> bool:
        """Joint-malfunction emergency state for the damping control: a confirmed
        safety-critical valve fault (paper section 2.4; the simulator's ``joint_fault``)."""
        return self._valves.emergency

    def fused_angle(self) -> dict:
        """Latest fused articulation angle with its 1-sigma and trusted sources."""
        if not self._fused_last:
            return {
                "t_s": None,
                "angle_rad": None,
                "sigma_rad": None,
                "rate_radps": None,
                "trusted_sources": [],
                "primary_status": "unknown",
                "primary_fault": None,
                "gyro_status": "unknown",
                "gyro_fault": None,
                "gyro_units": [],
            }
        return dict(self._fused_last)

    def indicator_history(self, name: str, t0_s: float, t1_s: float) -> dict:
        """Recent samples (in memory, at most HISTORY_LEN) of indicator ``name`` in [t0, t1]."""
        if name not in self._history:
            raise DataError(f"unknown indicator {name!r}; known: {sorted(self._history)}")
        rows = [r for r in self._history[name] if t0_s <= r[0] <= t1_s]
        unit = self._health.indicators[name].unit
        return {
            "name": name,
            "unit": unit,
            "t_s": [r[0] for r in rows],
            "values": [r[1] for r in rows],
            "valid": [r[2] for r in rows],
        }

    def health(self) -> dict:
        """JSON-ready health of every component (NaN and infinities become None)."""
        comps = {}
        impact_members = {m for ms in self._impact_members.values() for m in ms}
        for m in MEMBERS:
            entries = [(_failure_mode(m), _wear_indicator(m), "m", self.config.limits[m])]
            if m in impact_members:
                entries.append(
                    (
                        _impact_failure_mode(m),
                        _impact_indicator(m),
                        "1",
                        self.config.impact_limits[m],
                    )
                )
            if m == PLAY_MEMBER and self._play is not None:
                entries.append(
                    (_play_failure_mode(m), _impact_indicator(m), "1", self.config.play_limits)
                )
            fmodes, inds, states = {}, [], []
            for fm, name, unit, limits in entries:
                st, ind = self._failure_mode_health(fm, name, unit, limits)
                fmodes[fm] = {
                    "state": st.state.label,
                    "event_state": _num(st.event_state),
                    "threshold_met": dict(st.threshold_met),
                }
                inds.append(ind)
                states.append(st)
            # the worst assessed failure mode; one not assessed yet (no baseline, no valid
            # window) does not hide the others
            known = [st for st in states if st.state != hl.HealthState.UNKNOWN]
            worst = max(known, key=lambda st: int(st.state)) if known else states[0]
            comps[m] = {
                "kind": self.layout.component(m).kind,
                "state": worst.state.label,
                "event_state": _num(
                    min(
                        (st.event_state for st in known if math.isfinite(st.event_state)),
                        default=states[0].event_state,
                    )
                ),
                "failure_modes": fmodes,
                "indicators": inds,
            }
        state_label = {
            ValveState.UNKNOWN: "unknown",
            ValveState.OK: "ok",
            ValveState.NOT_OBSERVABLE: "unknown",
            ValveState.STUCK_OPEN: "stop",
            ValveState.STUCK_CLOSED: "action",
            ValveState.SLUGGISH: "warning",
            ValveState.DRIFT: "warning",
        }
        for side in SIDES:
            last = self._valve_last.get(side)
            st_ = last["state"] if last else ValveState.UNKNOWN
            comps[f"valve_{side}"] = {
                "kind": "valve",
                "state": state_label[st_],
                "event_state": None,
                "failure_modes": {
                    f"valve_{side}.{k}": {
                        "state": "stop"
                        if st_ == ValveState.STUCK_OPEN and k == "stuck_open"
                        else (
                            state_label[st_]
                            if st_.name.lower() == k
                            else "ok"
                            if last
                            else "unknown"
                        ),
                        "event_state": None,
                        "threshold_met": {},
                    }
                    for k in ("stuck_open", "stuck_closed", "sluggish", "drift")
                },
                "diagnosis": st_.name.lower(),
                "indicators": []
                if not last
                else [
                    {
                        "name": f"valve_{side}.{n}",
                        "unit": u,
                        "value": last[n],
                        "t_s": last["t_s"],
                        "valid": last[n] is not None,
                        "limits": {},
                        "trend_per_h": None,
                        "rul_h": None,
                    }
                    for n, u in (("gain", "-"), ("offset_pa", "Pa"), ("time_constant_s", "s"))
                ],
            }
        for sensor in sorted(set(self._sensor_of.values())):
            cause = self._sensor_fault.get(sensor)
            comps[sensor] = {
                "kind": "sensor",
                "state": "action" if cause else "ok",
                "event_state": None,
                "failure_modes": {},
                "indicators": [],
                "fault": cause,
            }
        fused = self.fused_angle()
        comps["angle_primary"] = {
            "kind": "sensor",
            "state": {
                "ok": "ok",
                "suspect": "warning",
                "recovering": "warning",
                "failed": "action",
            }.get(fused["primary_status"], "unknown"),
            "event_state": None,
            "failure_modes": {},
            "indicators": [],
            "fault": fused.get("primary_fault"),
        }
        # the fusion's verdict on the yaw-rate gyros (isolated to a unit where it can tell,
        # else both units are suspect) joins each IMU's own dropout/stuck checks
        gyro_state = {"recovering": "warning", "failed": "action"}.get(fused["gyro_status"])
        if gyro_state is not None:
            for unit in fused["gyro_units"] or ["front", "rear"]:
                comp = comps.get(f"imu_{unit}")
                if comp is not None and comp["state"] == "ok":
                    comp["state"], comp["fault"] = gyro_state, fused["gyro_fault"]
        return {
            "vehicle_id": self.vehicle_id,
            "t_s": _num(self._t_end_s),
            "components": comps,
            "emergency": self.emergency,
        }

    def _failure_mode_health(self, fm: str, name: str, unit: str, limits):
        """(latest status, JSON-ready indicator entry with limits, trend and RUL) of one
        failure mode."""
        st = self._health.latest(fm)
        th = self._health.thresholds(fm)
        rul = None
        if fm in self._last_trend and np.isfinite(th[2]):
            from articulation.signal.prognostics import TrendEstimate

            est = TrendEstimate(**self._last_trend[fm])
            r = remaining_useful_life(est, th[2], hl.Direction.RISING)
            if bool(r.reported[-1]):
                rul = {
                    "p5": _num(r.p05_s[-1] / _S_PER_H),
                    "p50": _num(r.p50_s[-1] / _S_PER_H),
                    "p95": _num(r.p95_s[-1] / _S_PER_H),
                }
        trend = self._last_trend.get(fm)
        ind = {
            "name": name,
            "unit": unit,
            "value": _num(st.value),
            "t_s": _num(st.t_s),
            "valid": st.state != hl.HealthState.UNKNOWN,
            "limits": {
                "warning": _num(th[0]),
                "action": _num(th[1]),
                "stop": _num(th[2]),
                "cap": _num(limits.cap),
            },
            "trend_per_h": _num(float(trend["slope"][-1]) * _S_PER_H) if trend else None,
            "rul_h": rul,
        }
        return st, ind

    # -- checkpoint ---------------------------------------------------------------------------

    def state_dict(self) -> dict:
        """The whole state as plain data (serialise with :func:`articulation.checkpoint.dumps`)."""
        return {
            "vehicle_id": self.vehicle_id,
            "seq": self._seq,
            "t_end_s": self._t_end_s,
            "samples": self._samples,
            "config": None,  # the configuration is code; a checkpoint restores with defaults
            "fusion": self._fusion.state_dict(),
            "valves": self._valves.state_dict(),
            "checks": {c: chk.state_dict() for c, chk in self._checks.items()},
            "sensor_fault": dict(self._sensor_fault),
            "valve_last": {k: {**v, "state": int(v["state"])} for k, v in self._valve_last.items()},
            "displacement": {repr(fs): est.state_dict() for fs, est in self._disp.items()},
            "band": {repr(fs): est.state_dict() for fs, est in self._band.items()},
            "impacts": {repr(fs): est.state_dict() for fs, est in self._impacts.items()},
            "play": None if self._play is None else self._play.state_dict(),
            "health": self._health.state_dict(),
            "alarms": self._alarms.state_dict(),
            "trends": {k: v.state_dict() for k, v in self._trends.items()},
            "trend_params": {
                k: dataclasses.asdict(v.params) if hasattr(v, "params") else None
                for k, v in self._trends.items()
            },
            "last_trend": self._last_trend,
            "pending": [dataclasses.asdict(c) for c in self._pending],
            "last_key": {k: list(v) for k, v in self._last_key.items()},
            "gaps": [list(g) for g in self._gaps],
            "history": {
                k: np.array(v, dtype=float).reshape(-1, 3) for k, v in self._history.items()
            },
            "smooth": {k: list(v) for k, v in self._smooth.items()},
            "last_angle_rad": self._last_angle_rad,
            "last_speed_mps": self._last_speed_mps,
            "last_status": list(self._last_status),
            "next_condition_t": self._next_condition_t,
            "fused_last": self._fused_last,
            "invalid_until": {repr(k): v for k, v in self._invalid_until.items()},
        }

    @classmethod
    def from_state_dict(
        cls, state: dict, layout: Layout | None = None, config: MonitorConfig | None = None
    ) -> VehicleMonitor:
        """Restore a monitor saved by :meth:`state_dict`."""
        m = cls(state["vehicle_id"], layout, config)
        m._seq = int(state["seq"])
        m._t_end_s = float(state["t_end_s"])
        m._samples = int(state["samples"])
        m._fusion.load_state_dict(state["fusion"])
        m._valves.load_state_dict(state["valves"])
        for c, d in state["checks"].items():
            m._checks[c].load_state_dict(d)
        m._sensor_fault = dict(state["sensor_fault"])
        m._valve_last = {
            k: {**v, "state": ValveState(int(v["state"]))} for k, v in state["valve_last"].items()
        }
        for fs, est in m._disp.items():
            est.load_state_dict(state["displacement"][repr(fs)])
        for fs, est in m._band.items():
            est.load_state_dict(state["band"][repr(fs)])
        for fs, est in m._impacts.items():
            est.load_state_dict(state["impacts"][repr(fs)])
        if m._play is not None and state.get("play") is not None:
            m._play.load_state_dict(state["play"])
        m._health.load_state_dict(state["health"])
        m._alarms.load_state_dict(state["alarms"])
        for k, d in state["trends"].items():
            base = m._health.baseline(m._indicator_of[k])
            m._trends[k] = TrendTracker.from_state_dict(d, m._trend_params(base))
        m._last_trend = {
            k: {f: np.asarray(a) for f, a in v.items()} for k, v in state["last_trend"].items()
        }
        m._pending = [
            al.Condition(**{**c, "priority": al.Priority(c["priority"])}) for c in state["pending"]
        ]
        m._last_key = {k: (bool(v[0]), bool(v[1])) for k, v in state["last_key"].items()}
        m._gaps = [(float(a), float(b)) for a, b in state["gaps"]]
        m._history = {
            k: [(float(t), float(x), bool(ok)) for t, x, ok in np.asarray(v)]
            for k, v in state["history"].items()
        }
        m._smooth = {k: [float(x) for x in v] for k, v in state["smooth"].items()}
        m._last_angle_rad = float(state["last_angle_rad"])
        m._last_speed_mps = float(state["last_speed_mps"])
        m._last_status = tuple(int(x) for x in state["last_status"])
        m._next_condition_t = float(state["next_condition_t"])
        m._fused_last = dict(state["fused_last"])
        m._invalid_until = {float(k): float(v) for k, v in state["invalid_until"].items()}
        return m


def _grid_time(k0: int, rate_hz: float, index: np.ndarray) -> np.ndarray:
    """Times, s, of samples ``index`` of a block starting at grid index ``k0``."""
    return (k0 + index) / rate_hz


def _num(x):
    """A float for JSON: None when not finite."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


@dataclass
class MonitorUpdate:
    """What one batch produced."""

    vehicle_id: str
    seq: int
    t_end_s: float
    samples: int
    indicators: list[dict]
    journal: list
    series: dict[str, tuple[np.ndarray, np.ndarray]]
    fused: dict
    gap: tuple[float, float] | None = None  # (from, to) of missing data before this batch, s
