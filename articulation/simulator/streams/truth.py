"""The ground truth beside the streams: :class:`Truth` (articulation angle and rate, speed, the
members' true relative displacement and its band amplitude, fault severities, valve states,
damping level and emergency flags) and how it is taken from a run."""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import numpy as np

from articulation.errors import ParameterError
from articulation.simulator.joint_mechanics import MEMBER_IDS, MemberParameters
from articulation.simulator.streams.band import band_amplitude_m
from articulation.simulator.streams.options import StreamOptions
from articulation.simulator.streams.run import _Run


@dataclass(frozen=True, slots=True, eq=False)
class Truth:
    """Ground truth of a run on a uniform grid (plus the band amplitudes on their window grid).

    Attributes
    ----------
    t_s : numpy.ndarray, shape (n,)
        Uniform truth grid on the vehicle clock, s.
    series : dict of str to numpy.ndarray, each shape (n,)
        Named series, SI, the unit in the name's suffix:

        * ``gamma_rad``, ``gamma_rate_rad_s``: articulation angle and rate (spec 2.1, P6);
        * ``speed_mps``: forward speed u;
        * ``x.<member>.<axis>_m``: relative displacement side B - side A (joint mechanics);
        * ``fault<i>.<kind>.<target>``: severity of fault i (:meth:`Fault.severity_at`, the
          kind's SI unit);
        * ``valve.<left|right>.setpoint_cmd_pa``: commanded set point (level of section 2.4);
          ``.setpoint_eff_pa`` the set point in effect (drift, lag), ``.orifice_area_m2`` the
          valve opening (P27), ``.dp_pa`` the true chamber pressure difference (P26);
        * ``damping_level`` (0 = D0 ... 3 = Dmax), ``emergency`` (cause bits), ``turning``.
    band_t_s : numpy.ndarray, shape (m,)
        Centres of the band-amplitude windows, s.
    band : dict of str to numpy.ndarray, each shape (m,)
        ``xband.<member>.<axis>_m``: :func:`band_amplitude_m` of the true displacement.
    """

    t_s: np.ndarray
    series: dict[str, np.ndarray]
    band_t_s: np.ndarray
    band: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        if name in self.series:
            return self.series[name]
        if name in self.band:
            return self.band[name]
        raise ParameterError(
            f"unknown truth series {name!r}; known: {', '.join([*self.series, *self.band])}"
        )

    def displacement_m(self, member: str, axis: str) -> np.ndarray:
        """True relative displacement of ``member`` along ``axis``, m, shape (n,)."""
        return self[f"x.{member}.{axis}_m"]

    def band_amplitude_m(self, member: str, axis: str) -> np.ndarray:
        """Band amplitude of the true displacement, m, shape (m,) on :attr:`band_t_s`."""
        return self[f"xband.{member}.{axis}_m"]


def _truth(
    run: _Run,
    response,
    faults,
    params,
    options: StreamOptions,
    reuse: Truth | None = None,
    members: Collection[str] = MEMBER_IDS,
) -> Truth:
    """The truth of a run; with ``reuse`` (the truth of the same run and options), the
    displacement and band amplitude of the members not in ``members`` are taken from it."""
    step = int(options.truth_decimation)

    def take(a: np.ndarray) -> np.ndarray:
        # full rate: the run's own contiguous columns (no copy); decimated: every step-th
        return a if step == 1 else a[::step].copy()

    t = take(run.t_s)
    series: dict[str, np.ndarray] = {
        "gamma_rad": take(run["gamma"]),
        "gamma_rate_rad_s": take(run["gamma_rate"]),
        "speed_mps": take(run["u"]),
    }
    band: dict[str, np.ndarray] = {}
    band_t = np.empty(0)
    for member in MEMBER_IDS:
        r = response[member]
        if reuse is not None and member not in members:
            for axis in r.axes:
                series[f"x.{member}.{axis}_m"] = reuse.series[f"x.{member}.{axis}_m"]
                band[f"xband.{member}.{axis}_m"] = reuse.band[f"xband.{member}.{axis}_m"]
            band_t = reuse.band_t_s
            continue
        for j, axis in enumerate(r.axes):
            series[f"x.{member}.{axis}_m"] = np.ascontiguousarray(r.displacement_m[::step, j])
        band_t, amp = _member_band(r, params[member], run.fs_hz, options.band_window_s)
        for j, axis in enumerate(r.axes):
            band[f"xband.{member}.{axis}_m"] = np.ascontiguousarray(amp[:, j])
    for i, f in enumerate(faults):
        series[f"fault{i}.{f.kind.value}.{f.target}"] = f.severity_at(t)
    command = take(run.setpoint_command_pa)
    for side, suffix in (("left", "L"), ("right", "P")):
        series[f"valve.{side}.setpoint_cmd_pa"] = command
        series[f"valve.{side}.setpoint_eff_pa"] = take(run[f"p_set_{suffix}"])
        series[f"valve.{side}.orifice_area_m2"] = take(run[f"orifice_area_{suffix}"])
        series[f"valve.{side}.dp_pa"] = take(run[f"dp_{suffix}"])
    for name in ("damping_level", "emergency", "turning"):
        series[name] = take(run[name])
    return Truth(t, series, band_t, band)


def _member_band(response, params: MemberParameters, fs_hz: float, window_s: float):
    """Band amplitude per axis of one member, each axis around its own nominal frequency."""
    amps = []
    t = np.empty(0)
    for j, f_hz in enumerate(params.frequency_hz):
        t, a = band_amplitude_m(response.displacement_m[:, j], fs_hz, f_hz, window_s)
        amps.append(a)
    return t, np.column_stack(amps) if amps else np.empty((0, 0))
