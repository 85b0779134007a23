"""Evaluation metrics of Table 2 and Fig. 7 (spec section 13).

* mean absolute slip angle (MASA) over W_eval = [t0, t_end_steer + 2 s];
* peak articulation; max chamber pressure and max |dp| per damper;
* accomplished = path criterion and stable;
* the articulation oscillation after the steer input: successive peak amplitudes and their
  geometric-mean ratio, classified as decays / grows / sustained, or none when there is no
  oscillation to classify (fewer than two amplitudes: a joint held still, e.g. at a residual
  angle by a stiff level).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import cast

import numpy as np

from articulation.simulator.control import LEVEL_NAMES
from articulation.simulator.manoeuvres import Manoeuvre, front_axle_lateral_offset
from articulation.simulator.results import SimulationResult
from articulation.units import DEG_PER_RAD, PA_PER_BAR

PEAK_MIN_RAD = math.radians(0.05)  # extrema below this are not counted (spec 13)
MAX_RATIOS = 6


@dataclass(frozen=True)
class Evaluation:
    """The section-13 figures of one run (degrees and bar for people, as named)."""

    accomplished: bool
    path_ok: bool
    stable: bool
    returned_to_straight: bool
    mean_abs_slip_angle_deg: float
    mean_abs_slip_angle_per_axle_deg: tuple[float, float, float]
    peak_articulation_angle_deg: float
    max_damper_pressure_bar: float
    max_abs_dp_bar: tuple[float, float]
    oscillation: str  # "decays" | "grows" | "sustained" | "none"
    peak_amplitudes_deg: list[float]
    amplitude_ratio: float | None  # None with oscillation "none"
    damping_level_shares: dict[str, float]
    path: dict = field(default_factory=dict)
    max_speed_error_pct: float = 0.0
    emergency_share: float = 0.0
    max_path_deviation_m: float | None = None  # against the reference path, when given

    def as_dict(self) -> dict:
        return asdict(self)


def articulation_peaks(t_s: np.ndarray, gamma_rad: np.ndarray, t_from_s: float) -> np.ndarray:
    """Successive oscillation amplitudes of gamma after ``t_from_s``, rad.

    Extrema are found with a hysteresis of 2 * 0.05 deg (a turning point counts once gamma has
    come back from it by that much), and each amplitude is half the swing between successive
    extrema. Spec 13 takes |gamma| at the extrema; with the Coulomb-like joint a stuck residual
    articulation would then bias the ratios (tiny elastic ripples on a 0.2 deg offset read as
    "growing"), so the swing about the running centre is used instead. Plateaus give none.
    """
    g = gamma_rad[t_s > t_from_s]
    if g.size < 3:
        return np.zeros(0)
    hyst = 2.0 * PEAK_MIN_RAD
    extrema = []
    hi = lo = g[0]
    direction = 0  # +1 rising, -1 falling, 0 unknown
    for value in g[:: max(1, g.size // 20000)]:  # at most 20 k points: cheap, no loss of peaks
        if direction >= 0:
            if value > hi:
                hi = value
            elif hi - value > hyst:
                if direction == 1:
                    extrema.append(hi)
                direction, lo = -1, value
        if direction <= 0:
            if value < lo:
                lo = value
            elif value - lo > hyst:
                if direction == -1:
                    extrema.append(lo)
                direction, hi = 1, value
    e = np.asarray(extrema)
    if e.size < 2:
        return np.zeros(0)
    return 0.5 * np.abs(np.diff(e))


def classify_oscillation(peaks_rad: np.ndarray, hit_stop: bool) -> tuple[str, float | None]:
    """(class, geometric-mean ratio of up to 6 successive amplitude ratios) of spec 13.

    ``peaks_rad``: successive amplitudes, rad, shape (n,) (:func:`articulation_peaks`).
    Reaching the end stop is "grows" (ratio inf). Spec 13 classifies only oscillations that
    exist: with fewer than two amplitudes the class is "none" and the ratio None, and the
    stable verdict of :func:`evaluate` rests on its other criteria (the joint at rest over the
    last 3 s, or returning monotonically towards straight there).
    """
    if hit_stop:
        return "grows", math.inf
    if peaks_rad.size < 2:
        return "none", None
    p = peaks_rad[: MAX_RATIOS + 1]
    ratio = float(np.exp(np.mean(np.log(p[1:] / p[:-1]))))
    if ratio < 0.98:
        return "decays", ratio
    if ratio > 1.02:
        return "grows", ratio
    return "sustained", ratio


MAX_PATH_DEVIATION_M = 0.5  # lane margin of a 2.55 m bus in a 3.5 m lane


def path_deviation(result: SimulationResult, path_m: np.ndarray, mask: np.ndarray) -> float:
    """Largest distance of the front-axle centre from the polyline ``path_m`` (n, 2) over the
    samples of ``mask``, m. The polyline is resampled at 1 cm, so the figure is the distance to
    the path within 5 mm."""
    from scipy.spatial import cKDTree

    seg = np.linalg.norm(np.diff(path_m, axis=0), axis=1)
    s = np.concatenate(([0.0], np.cumsum(seg)))
    fine = np.arange(0.0, s[-1], 0.01)
    dense = np.column_stack((np.interp(fine, s, path_m[:, 0]), np.interp(fine, s, path_m[:, 1])))
    return float(np.max(cKDTree(dense).query(result.positions()["axle1"][mask])[0]))


def evaluate(
    result: SimulationResult,
    man: Manoeuvre,
    gamma_stop_rad: float,
    reference_path_m: np.ndarray | None = None,
) -> Evaluation:
    """The section-13 evaluation of ``result`` for manoeuvre ``man``.

    With ``reference_path_m`` (the closed-loop driver's road, shape (n, 2), m) the path
    criterion is instead: the front-axle centre stays within 0.5 m of it over W_eval.
    """
    t = result.t_s
    w_end = man.t_end_steer_s + 2.0 if man.kind in ("turn", "lane-change") else t[-1]
    w = result.window(man.t_start_s, w_end)
    alphas = np.abs(np.column_stack([result[f"alpha{i}"] for i in (1, 2, 3)]))[w] * DEG_PER_RAD
    per_axle = cast(
        tuple[float, float, float],  # three axles
        tuple(float(v) for v in alphas.mean(axis=0)),
    )
    masa = float(np.mean(per_axle))
    gamma = result["gamma"]
    peak = float(np.max(np.abs(gamma)))
    hit_stop = peak >= gamma_stop_rad
    pressures = np.column_stack([result[n] for n in ("p_L1", "p_L2", "p_P1", "p_P2")])
    max_p = float(pressures.max()) / PA_PER_BAR
    max_dp = (
        float(np.abs(result["dp_L"]).max()) / PA_PER_BAR,
        float(np.abs(result["dp_P"]).max()) / PA_PER_BAR,
    )
    peaks = articulation_peaks(t, gamma, man.t_end_steer_s)
    osc, ratio = classify_oscillation(peaks, hit_stop)
    last3 = t >= t[-1] - 3.0
    rate = result["gamma_rate"][last3]
    calm = float(np.max(np.abs(rate))) <= math.radians(0.5)
    # With no oscillation to classify, a joint still moving towards straight throughout the
    # last 3 s is settling, not diverging: a 90 deg turn at 10 km/h ends 10 s after the steer
    # with gamma relaxing monotonically (13 -> 0.3 deg, still 0.9 deg/s 3 s before the end).
    returning = osc == "none" and bool(np.all(gamma[last3] * rate <= 0.0))
    stable = (not hit_stop) and (calm or osc == "decays" or returning)
    path: dict = {}
    if man.kind == "turn":
        heading = float(np.interp(man.t_end_steer_s + 2.0, t, result["psi1"]))
        hold = result.window(man.hold_start_s, man.hold_end_s)
        if not hold.any():  # no plateau: judge the radius around the steer peak
            hold = result.window(man.hold_start_s - 0.25, man.hold_end_s + 0.25)
        a1 = result.meta["model"]["vehicle"]["a1"]
        w1 = result["omega1"][hold]
        radius = np.hypot(result["u"][hold], result["v"][hold] + a1 * w1) / np.abs(w1)
        mean_r = float(np.mean(radius))
        path = {
            "heading_change_deg": heading * DEG_PER_RAD,
            "mean_radius_m": mean_r,
            "radius_error_pct": 100.0 * (mean_r / man.radius_m - 1.0),
        }
        path_ok = (
            abs(heading * DEG_PER_RAD - 90.0) <= 10.0 and abs(mean_r / man.radius_m - 1.0) <= 0.15
        )
    elif man.kind == "lane-change":
        offset = front_axle_lateral_offset(result, man.t_end_steer_s)
        path = {"lateral_offset_m": offset}
        path_ok = abs(offset - man.lane_width_m) <= 0.5
    else:
        path_ok = True
    deviation = None
    if reference_path_m is not None:
        deviation = path_deviation(result, reference_path_m, w)
        path["max_path_deviation_m"] = deviation
        path_ok = deviation <= MAX_PATH_DEVIATION_M
    w1_end = abs(float(result["omega1"][-1]))
    returned = w1_end < 1e-12 or float(result["u"][-1]) / w1_end >= 500.0
    levels = result["damping_level"][w]
    shares = {LEVEL_NAMES[i]: float(np.mean(levels == i)) for i in range(4)}
    v_ref = result["speed_ref"]
    speed_err = float(np.max(np.abs(result["u"] / v_ref - 1.0))) * 100.0
    return Evaluation(
        accomplished=bool(path_ok and stable),
        path_ok=bool(path_ok),
        stable=bool(stable),
        returned_to_straight=bool(returned),
        mean_abs_slip_angle_deg=masa,
        mean_abs_slip_angle_per_axle_deg=per_axle,
        peak_articulation_angle_deg=peak * DEG_PER_RAD,
        max_damper_pressure_bar=max_p,
        max_abs_dp_bar=max_dp,
        oscillation=osc,
        peak_amplitudes_deg=[float(p) * DEG_PER_RAD for p in peaks[:12]],
        amplitude_ratio=ratio,
        damping_level_shares=shares,
        path=path,
        max_speed_error_pct=speed_err,
        emergency_share=float(np.mean(result["emergency"][w] > 0)),
        max_path_deviation_m=deviation,
    )
