"""Impact indicator of a member with lost motion: statistics of the jerk of a_B - a_A.

A damper mounting whose rubber eye has worn (lost motion, research note 4.4; the dead-zone
contact of ``articulation.simulator.joint_mechanics``, docs/joint-mechanics.md section 2) loses
contact while the damper force passes through zero and closes the gap with a knock: the
contact force, and so the relative acceleration a_B - a_A of the member's accelerometer pair
(the relative acceleration of paper section 4, the input of eq 29), changes abruptly. The
modal response of the member (paper section 4: the local mode at its nominal frequency) is
smooth and nearly Gaussian, and it carries the displacement indicator
(:mod:`~articulation.signal.band_displacement`); the knocks are sparse steps on top of it.

Per window of the vehicle-clock grid [j T, (j + 1) T) this module computes, from the first
difference d_i = a_{i+1} - a_i of the relative acceleration (a high-pass of +20 dB/decade
that removes the modal response relative to the steps and leaves the sensor noise, which is
white and Gaussian, as the floor):

* the **jerk kurtosis** K = m4 / m2^2 of d (centred moments over the window): 3 for Gaussian
  d whatever its level, so speed and road roughness do not move it; sparse steps of height h
  raise it (see :func:`impact_train_kurtosis` for the closed form used by the tests);
* the **impact count**: onsets of |d| above ``threshold_mads`` robust sigmas (1.4826 x the
  median of |d| in the window: the median absolute deviation about zero, the median of a
  difference being zero to within (a_end - a_start) / n), onsets closer than ``refractory_s``
  merged;
* whether the window contains a **load reversal** of the member: a load signal (for a damper
  mount, the damper's pressure difference p2 - p1, Pa) that reaches both +``reversal_pa`` and
  -``reversal_pa`` inside the window. Lost motion can only knock while the load changes sign,
  so only such windows say anything about it.

For a member with two axes whose play is radial (the slewing bearing: a clearance circle, not
a gap along one axis, docs/joint-mechanics.md section 2) the knock of a crossing shows in
whichever axis the load reverses along, so :func:`pooled_jerk_kurtosis` pools the differences
of all axes into one kurtosis per window (each axis centred on its own mean): 3 for Gaussian
axes of equal variance. The bearing's modal response is strong (its relative acceleration is
0.3-0.6 m/s^2 RMS at its 15 Hz mode, docs/joint-mechanics.md section 3), so the monitor takes
the *second* difference there (+40 dB/decade): it leaves the knocks' broadband content over a
floor of the sensor noise, where the first difference still carries the mode. Its load
reversal is that of the lateral pin force, which the damper pressure differences follow
(correlation 0.98 between the left damper's dp and the pin force F1 y, both low-passed at
2 Hz, on a simulated city route; docs/monitor.md).

Windows lie on the vehicle-clock grid, so a stream cut anywhere gives the same windows
(chunk invariance); :class:`ImpactIndicator` carries the partial window and is checkpointable
with plain arrays (:meth:`ImpactIndicator.state_dict`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from articulation.errors import DimensionError, ParameterError

MAD_TO_SIGMA = 1.4826  # sigma of a Gaussian per median absolute deviation


@dataclass(frozen=True, slots=True)
class ImpactParams:
    """Settings of the impact statistics.

    Parameters
    ----------
    window_s : float
        Window length T, s (``T * fs_hz`` must be whole and >= 16).
    reversal_pa : float
        Load level, in the load signal's unit (Pa for a damper pressure difference), that the
        load must reach with both signs inside a window for the window to count as a load
        reversal. 2 bar: a reversal through the damper's working range, not its noise.
    threshold_mads : float
        Impact threshold on |d - median(d)| in robust sigmas of the window (dimensionless).
    refractory_s : float
        Exceedances closer than this to a previous one belong to the same impact, s.
    """

    window_s: float = 1.0
    reversal_pa: float = 2.0e5
    threshold_mads: float = 8.0
    refractory_s: float = 0.01

    def __post_init__(self) -> None:
        for name in ("window_s", "reversal_pa", "threshold_mads"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ParameterError(f"ImpactParams.{name} must be finite and > 0, was {v!r}")
        if not (math.isfinite(self.refractory_s) and self.refractory_s >= 0.0):
            raise ParameterError(
                f"ImpactParams.refractory_s must be finite and >= 0, was {self.refractory_s!r}"
            )


def _windows(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 3 or a.shape[1] < 3:
        raise DimensionError(f"{name} must be (m, n_win >= 3, n_channels), was {a.shape}")
    return a


def _differences(a: np.ndarray) -> np.ndarray:
    """First differences along the window, laid out (m, n_channels, n_win - 1) contiguous so
    that the per-window reductions run along the last axis."""
    return np.ascontiguousarray(np.diff(a, axis=1).transpose(0, 2, 1))


def _kurtosis_of(d: np.ndarray) -> np.ndarray:
    d = d - d.mean(axis=-1, keepdims=True)
    d2 = d * d
    m2 = d2.mean(axis=-1)
    m4 = np.einsum("...i,...i->...", d2, d2) / d.shape[-1]
    out = np.full(m2.shape, np.nan)
    np.divide(m4, m2 * m2, out=out, where=m2 > 0.0)
    return out


def _count_of(d: np.ndarray, fs_hz: float, params: ImpactParams) -> np.ndarray:
    mag = np.abs(d)
    k = (mag.shape[-1] - 1) // 2  # the (lower) median, without np.median's overhead
    sigma = MAD_TO_SIGMA * np.partition(mag, k, axis=-1)[..., k : k + 1]
    over = (mag > params.threshold_mads * sigma) & (sigma > 0.0)
    rows, pos = np.nonzero(over.reshape(-1, over.shape[-1]))  # sparse: impacts are rare
    r = int(round(params.refractory_s * fs_hz))
    # an onset has no exceedance of its own row in the r samples before it
    first = np.ones(rows.size, bool)
    first[1:] = (rows[1:] != rows[:-1]) | (pos[1:] - pos[:-1] > r)
    counts = np.bincount(rows[first], minlength=over.shape[0] * over.shape[1])
    return counts.reshape(over.shape[:2])


def _pooled_kurtosis_of(a: np.ndarray, order: int = 1) -> np.ndarray:
    """Kurtosis of the ``order``-th differences of all channels pooled, ``a`` the windows
    (m, n_win, n_channels)."""
    if order == 2:  # the monitor's case, without np.diff's general path
        d = a[:, 2:] - 2.0 * a[:, 1:-1] + a[:, :-2]
    else:
        d = np.diff(a, n=order, axis=1)
    d = d - d.mean(axis=1, keepdims=True)
    d2 = (d * d).reshape(d.shape[0], -1)
    m2 = d2.mean(axis=1)
    m4 = np.einsum("ij,ij->i", d2, d2) / d2.shape[1]
    out = np.full(m2.shape, np.nan)
    np.divide(m4, m2 * m2, out=out, where=m2 > 0.0)
    return out


def _check_order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise ParameterError(f"difference order must be an int >= 1, was {order!r}")
    return int(order)


def pooled_jerk_kurtosis(rel_acc_mps2: npt.ArrayLike, order: int = 1) -> np.ndarray:
    """Kurtosis m4 / m2^2 of the differences of all channels pooled, per window.

    Each channel's differences (of ``order``: 1 the first difference, the jerk times the
    sample interval; 2 the second) are centred on their own window mean; m2 and m4 are then the
    means of d^2 and d^4 over every channel and sample of the window. For the two axes of a
    member with radial play (the bearing) this is one impact statistic whatever the direction
    of the knock; it is 3 for Gaussian channels of equal variance (more when their variances
    differ, the kurtosis of a Gaussian scale mixture).

    Parameters
    ----------
    rel_acc_mps2 : array_like, shape (m, n_win, n_channels)
        Relative acceleration a_B - a_A of m windows, m/s^2 (for the bearing: x and y in the
        rear unit's frame).
    order : int, optional
        Difference order, >= 1 (default 1); the window must hold more than ``order + 1``
        samples.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Dimensionless; NaN where every difference of the window is equal.
    """
    order = _check_order(order)
    a = _windows(rel_acc_mps2, "rel_acc_mps2")
    if a.shape[1] < order + 2:
        raise DimensionError(f"windows of {a.shape[1]} samples are too short for order {order}")
    return _pooled_kurtosis_of(a, order)


def jerk_kurtosis(rel_acc_mps2: npt.ArrayLike) -> np.ndarray:
    """Kurtosis m4 / m2^2 of the first difference of the relative acceleration, per window.

    Parameters
    ----------
    rel_acc_mps2 : array_like, shape (m, n_win, n_channels)
        Relative acceleration a_B - a_A of m windows, m/s^2.

    Returns
    -------
    numpy.ndarray, shape (m, n_channels)
        Dimensionless (3 for Gaussian differences); NaN where the differences are all equal
        (no variance: a frozen or constant signal).
    """
    return _kurtosis_of(_differences(_windows(rel_acc_mps2, "rel_acc_mps2")))


def impact_count(
    rel_acc_mps2: npt.ArrayLike, fs_hz: float, params: ImpactParams = ImpactParams()
) -> np.ndarray:
    """Number of impacts per window: onsets of |d| > threshold_mads robust sigmas.

    Parameters
    ----------
    rel_acc_mps2 : array_like, shape (m, n_win, n_channels)
        Relative acceleration of m windows, m/s^2.
    fs_hz : float
        Sample rate, Hz.
    params : ImpactParams

    Returns
    -------
    numpy.ndarray of int, shape (m, n_channels)
        Impacts per window (an exceedance within ``refractory_s`` after another is the same
        impact). A window whose robust sigma is 0 counts no impact.
    """
    a = _windows(rel_acc_mps2, "rel_acc_mps2")
    if not (math.isfinite(fs_hz) and fs_hz > 0.0):
        raise ParameterError(f"fs_hz must be finite and > 0, was {fs_hz!r}")
    return _count_of(_differences(a), float(fs_hz), params)


def load_reversal(load: npt.ArrayLike, reversal: float) -> np.ndarray:
    """Whether the load reaches both +reversal and -reversal inside each window.

    Parameters
    ----------
    load : array_like, shape (m, n_win, n_channels)
        Load signal per member (for a damper mount the damper pressure difference, Pa).
    reversal : float
        Level, in the load's unit (Pa), > 0.

    Returns
    -------
    numpy.ndarray of bool, shape (m, n_channels)
    """
    x = np.asarray(load, dtype=float)
    if x.ndim != 3:
        raise DimensionError(f"load must be (m, n_win, n_channels), was {x.shape}")
    if not (math.isfinite(reversal) and reversal > 0.0):
        raise ParameterError(f"reversal must be finite and > 0, was {reversal!r}")
    return (x.max(axis=1) >= reversal) & (x.min(axis=1) <= -reversal)


def impact_train_kurtosis(sigma_d: float, step: float, n_steps: int, n_diff: int) -> float:
    """Kurtosis of Gaussian differences of standard deviation ``sigma_d`` with ``n_steps``
    added spikes of height ``step`` among ``n_diff`` samples (moments about zero; the mean of
    the spikes, n_steps * step / n_diff, is neglected).

    m2 = s^2 + p h^2, m4 = 3 s^4 + 6 s^2 p h^2 + p h^4 with p = n_steps / n_diff: the closed
    form the tests check :func:`jerk_kurtosis` against. Units: ``sigma_d`` and ``step`` in
    m/s^2 per sample (their ratio is what matters); result dimensionless.
    """
    p = n_steps / n_diff
    s2, h2 = sigma_d**2, step**2
    return (3.0 * s2 * s2 + 6.0 * s2 * p * h2 + p * h2 * h2) / (s2 + p * h2) ** 2


@dataclass(frozen=True, slots=True)
class ImpactWindows:
    """The windows one :meth:`ImpactIndicator.process` call completed.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (m,)
        Window end times (j + 1) T, s (vehicle clock).
    reversal : numpy.ndarray of bool, shape (m, n_channels)
        The load reached both +reversal_pa and -reversal_pa inside the window.
    complete : numpy.ndarray of bool, shape (m, n_channels)
        Every sample of the window valid.
    kurtosis : numpy.ndarray or None, shape (m, n_channels)
        :func:`jerk_kurtosis`, dimensionless; None without ``per_channel``.
    impacts : numpy.ndarray of int or None, shape (m, n_channels)
        :func:`impact_count`; None without ``per_channel``.
    pooled_kurtosis : numpy.ndarray or None, shape (m,)
        :func:`pooled_jerk_kurtosis` of all channels, dimensionless; None without ``pooled``.
    """

    t_s: np.ndarray
    reversal: np.ndarray
    complete: np.ndarray
    kurtosis: np.ndarray | None = None
    impacts: np.ndarray | None = None
    pooled_kurtosis: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t_s.size)


class ImpactIndicator:
    """Streaming impact statistics of several members sharing one sample clock.

    Parameters
    ----------
    n_channels : int
        Number of members (columns).
    fs_hz : float
        Sample rate of the relative acceleration and of the load, Hz.
    params : ImpactParams, optional
    pooled : bool, optional
        Also report :func:`pooled_jerk_kurtosis` over all channels
        (:attr:`ImpactWindows.pooled_kurtosis`): the channels are the axes of one member (the
        bearing's x and y).
    pooled_order : int, optional
        Difference order of the pooled kurtosis (default 1).
    per_channel : bool, optional
        Compute the per-channel kurtosis and impact count (default True); False (only with
        ``pooled``) leaves them out (None) and saves their cost.
    """

    def __init__(
        self,
        n_channels: int,
        fs_hz: float,
        params: ImpactParams | None = None,
        pooled: bool = False,
        pooled_order: int = 1,
        per_channel: bool = True,
    ):
        self.params = params or ImpactParams()
        self.pooled = bool(pooled)
        self.pooled_order = _check_order(pooled_order)
        self.per_channel = bool(per_channel)
        if not (self.pooled or self.per_channel):
            raise ParameterError("ImpactIndicator needs per_channel or pooled statistics")
        self.n_channels = int(n_channels)
        if self.n_channels < 1:
            raise ParameterError(f"n_channels must be >= 1, was {n_channels!r}")
        if not (math.isfinite(fs_hz) and fs_hz > 0.0):
            raise ParameterError(f"fs_hz must be finite and > 0, was {fs_hz!r}")
        self.fs_hz = float(fs_hz)
        n = self.params.window_s * self.fs_hz
        if abs(n - round(n)) > 1e-9 or round(n) < 16:
            raise ParameterError(f"window_s * fs_hz must be a whole number >= 16, was {n}")
        self.n_win = int(round(n))
        self._buf = np.zeros((0, 3 * self.n_channels))
        self._k_next: int | None = None  # grid index of the first buffered sample

    def process(
        self,
        k0: int,
        rel_acc_mps2: npt.ArrayLike,
        load_pa: npt.ArrayLike,
        valid: npt.ArrayLike | None = None,
    ) -> ImpactWindows:
        """Feed samples starting at grid index ``k0`` (time k0 / fs_hz).

        Parameters
        ----------
        k0 : int
            Grid index of the first sample.
        rel_acc_mps2 : array_like, shape (n, n_channels)
            Relative acceleration a_B - a_A, m/s^2.
        load_pa : array_like, shape (n, n_channels)
            Load signal per member (the damper pressure difference p2 - p1, Pa; any load in the
            unit of ``ImpactParams.reversal_pa``).
        valid : array_like of bool, shape (n, n_channels), optional
            False where a sample of either input is missing (default all valid).

        Returns
        -------
        ImpactWindows
            The windows completed. A gap in k restarts the window (samples of the interrupted
            window are discarded).
        """
        c = self.n_channels
        a = np.asarray(rel_acc_mps2, dtype=float)
        f = np.asarray(load_pa, dtype=float)
        v = np.ones(a.shape, bool) if valid is None else np.asarray(valid, dtype=bool)
        for name, arr in (("rel_acc_mps2", a), ("load_pa", f), ("valid", v)):
            if arr.ndim != 2 or arr.shape[1] != c or arr.shape[0] != a.shape[0]:
                raise DimensionError(f"{name} must be ({a.shape[0]}, {c}), was {arr.shape}")
        x = np.concatenate([a, f, v], axis=1, dtype=float)
        if self._k_next is None or k0 != self._k_next + self._buf.shape[0]:
            start = -(-k0 // self.n_win) * self.n_win  # restart on the next window boundary
            skip = start - k0
            x = x[skip:] if skip < x.shape[0] else x[:0]
            self._buf = np.zeros((0, 3 * c))
            self._k_next = start
        data = np.concatenate([self._buf, x]) if self._buf.size else x
        m = data.shape[0] // self.n_win
        first = self._k_next
        t_end = (first + self.n_win * (np.arange(m) + 1)) / self.fs_hz
        self._buf = data[m * self.n_win :].copy()
        self._k_next = first + m * self.n_win
        done = data[: m * self.n_win].reshape(m, self.n_win, 3 * c)
        acc, ld, ok = done[..., :c], done[..., c : 2 * c], done[..., 2 * c :] > 0.5
        if m == 0:
            z = np.zeros((0, c))
            return ImpactWindows(
                t_end,
                reversal=z.astype(bool),
                complete=z.astype(bool),
                kurtosis=z if self.per_channel else None,
                impacts=z.astype(int) if self.per_channel else None,
                pooled_kurtosis=np.zeros(0) if self.pooled else None,
            )
        complete = np.asarray(ok.all(axis=1))
        if not complete.all():
            # invalid samples hold whatever the source sent: zero them so no NaN reaches the
            # statistics (their windows are marked incomplete anyway)
            acc = np.where(ok, acc, 0.0)
            ld = np.where(ok, ld, 0.0)
        rev = (ld.max(axis=1) >= self.params.reversal_pa) & (
            ld.min(axis=1) <= -self.params.reversal_pa
        )  # load_reversal, inputs checked
        kurtosis = impacts = None
        if self.per_channel:
            d = _differences(acc)
            kurtosis = _kurtosis_of(d)
            impacts = _count_of(d, self.fs_hz, self.params)
        return ImpactWindows(
            t_end,
            reversal=rev,
            complete=complete,
            kurtosis=kurtosis,
            impacts=impacts,
            pooled_kurtosis=_pooled_kurtosis_of(acc, self.pooled_order) if self.pooled else None,
        )

    def restarted(self) -> ImpactIndicator:
        """A fresh indicator with the same settings (after a gap in the data)."""
        return ImpactIndicator(
            self.n_channels,
            self.fs_hz,
            self.params,
            pooled=self.pooled,
            pooled_order=self.pooled_order,
            per_channel=self.per_channel,
        )

    def state_dict(self) -> dict:
        """The partial window and its grid position as plain data."""
        return {"buf": self._buf.copy(), "k_next": self._k_next}

    @classmethod
    def from_state_dict(
        cls,
        d: dict,
        n_channels: int,
        fs_hz: float,
        params: ImpactParams | None = None,
        pooled: bool = False,
        pooled_order: int = 1,
        per_channel: bool = True,
    ) -> ImpactIndicator:
        """An indicator built with these arguments (as :class:`ImpactIndicator`) and restored
        to ``d``, a :meth:`state_dict` of an indicator with the same settings."""
        ind = cls(n_channels, fs_hz, params, pooled, pooled_order, per_channel)
        ind._buf = np.asarray(d["buf"], dtype=float).reshape(-1, 3 * ind.n_channels)
        ind._k_next = None if d["k_next"] is None else int(d["k_next"])
        return ind
