"""Band displacement of a member from its accelerometer pair: eq 29 applied bin by bin.

The paper's rule x = a/omega^2 (eq 29) holds at one known frequency. Road and joint loads
excite a member's damped local mode with random, narrow-band motion, whose energy spreads over
the bins around the natural frequency; a single tone then under-reads it (tone estimate about
0.6 of the truth on the project's simulated streams). Here the rule is applied per frequency
bin: the Hann spectrum of the relative acceleration a_B - a_A over a window is divided by
(2 pi f_k)^2 bin by bin, and the displacement power in the member's one-octave band
[f_n/sqrt(2), f_n*sqrt(2)] gives the band amplitude sqrt(2) * RMS (Parseval). For a pure tone
inside the band it equals the tone's displacement amplitude; for random motion it is the
amplitude of the band-limited displacement. The simulator's truth defines the true amplitude
with the same band and window (``articulation.simulator.streams.band_amplitude_m``), so the two
are compared like for like.

Windows lie on the vehicle-clock grid [j T, (j + 1) T), so a stream cut into batches anywhere
gives the same windows (chunk invariance); :class:`BandDisplacement` carries the partial window.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from articulation.errors import DimensionError, ParameterError

BAND_EDGE_RATIO = math.sqrt(2.0)  # one octave around the nominal frequency


def band_plan(n_win: int, fs_hz: float, f_nominal_hz: np.ndarray) -> tuple[np.ndarray, float]:
    """Per-axis weights 1/omega_k^4 on the band bins (0 elsewhere), shape (n_axes, n_bins),
    and the Parseval factor turning weighted squared DFT magnitudes into amplitude^2."""
    f = np.fft.rfftfreq(n_win, 1.0 / fs_hz)
    fn = np.asarray(f_nominal_hz, dtype=float)[:, None]
    in_band = (f >= fn / BAND_EDGE_RATIO) & (f <= fn * BAND_EDGE_RATIO)
    with np.errstate(divide="ignore"):
        w = np.where(in_band, 1.0 / (2.0 * np.pi * np.maximum(f, 1e-12)) ** 4, 0.0)
    hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n_win) / n_win)
    # a tone A cos(w t) puts n * sum(hann^2) * A^2 / 4 in its bins (both neighbours included)
    return w, 4.0 / (n_win * float(np.sum(hann * hann)))


def band_amplitude_from_acceleration(
    rel_acc_mps2: np.ndarray, fs_hz: float, f_nominal_hz: npt.ArrayLike
) -> np.ndarray:
    """Band displacement amplitude of whole windows of relative acceleration, m.

    Parameters
    ----------
    rel_acc_mps2 : ndarray, shape (m, n_win, n_axes)
        Relative acceleration a_B - a_A of m windows, m/s^2.
    fs_hz : float
        Sample rate, Hz.
    f_nominal_hz : array_like, shape (n_axes,)
        Nominal local frequency per axis, Hz (band centre).

    Returns
    -------
    ndarray, shape (m, n_axes)
    """
    a = np.asarray(rel_acc_mps2, dtype=float)
    if a.ndim != 3:
        raise DimensionError(f"rel_acc_mps2 must be (m, n_win, n_axes), was {a.shape}")
    n_win = a.shape[1]
    fn = np.atleast_1d(np.asarray(f_nominal_hz, dtype=float))
    if fn.size != a.shape[2]:
        raise DimensionError(f"f_nominal_hz needs {a.shape[2]} entries, had {fn.size}")
    if np.any(fn * BAND_EDGE_RATIO >= fs_hz / 2):
        raise ParameterError(f"the band of {fn} Hz reaches Nyquist at {fs_hz} Hz")
    weights_t, lo, norm, hann = _cached_plan(n_win, float(fs_hz), tuple(fn.tolist()))
    spec = np.fft.rfft(a * hann[None, :, None], axis=1)[:, lo : lo + weights_t.shape[0]]
    power = (spec.real**2 + spec.imag**2) * weights_t[None]
    return np.sqrt(np.sum(power, axis=1) * norm)


@functools.lru_cache(maxsize=64)
def _cached_plan(n_win: int, fs_hz: float, f_nominal_hz: tuple) -> tuple:
    """:func:`band_plan` restricted to the bins inside some axis's band, transposed to
    (bins, axes), with the first such bin, the Parseval factor and the Hann taper; cached
    because a monitor asks for the same plan every window."""
    weights, norm = band_plan(n_win, fs_hz, np.asarray(f_nominal_hz))
    used = np.flatnonzero(np.any(weights > 0.0, axis=0))
    lo, hi = (int(used[0]), int(used[-1]) + 1) if used.size else (0, 0)
    hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n_win) / n_win)
    for arr in (weights, hann):
        arr.flags.writeable = False
    wt = np.ascontiguousarray(weights[:, lo:hi].T)
    wt.flags.writeable = False
    return wt, lo, norm, hann


@dataclass(frozen=True, slots=True)
class BandWindows:
    """The windows one :meth:`BandDisplacement.process` call completed.

    Attributes
    ----------
    t_s : numpy.ndarray, shape (m,)
        Window end times (j + 1) T, s (vehicle clock).
    amplitude_m : numpy.ndarray, shape (m, n_axes)
        Band displacement amplitude per window and axis, m.
    """

    t_s: np.ndarray
    amplitude_m: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)


class BandDisplacement:
    """Streaming band displacement of several pair axes sharing one sample clock.

    Parameters
    ----------
    f_nominal_hz : array_like, shape (n_axes,)
        Nominal local frequency per axis, Hz.
    fs_hz : float
        Sample rate of the pair channels, Hz.
    window_s : float
        Window length T, s (default 1 s); ``T * fs_hz`` must be whole.
    """

    def __init__(self, f_nominal_hz: npt.ArrayLike, fs_hz: float, window_s: float = 1.0):
        self.f_nominal_hz = np.atleast_1d(np.asarray(f_nominal_hz, dtype=float))
        self.fs_hz = float(fs_hz)
        n = window_s * fs_hz
        if abs(n - round(n)) > 1e-9 or round(n) < 16:
            raise ParameterError(f"window_s * fs_hz must be a whole number >= 16, was {n}")
        self.window_s = float(window_s)
        self.n_win = int(round(n))
        self._buf = np.zeros((0, self.f_nominal_hz.size))
        self._k_next: int | None = None  # grid index of the first buffered sample

    def process(self, k0: int, rel_acc_mps2: np.ndarray) -> BandWindows:
        """Feed samples starting at grid index ``k0`` (time k0 / fs_hz).

        Parameters
        ----------
        k0 : int
            Grid index of the first sample.
        rel_acc_mps2 : numpy.ndarray, shape (n, n_axes)
            Relative acceleration a_B - a_A, m/s^2.

        Returns
        -------
        BandWindows
            The windows completed. A gap in k restarts the window (samples of the interrupted
            window are discarded).
        """
        x = np.asarray(rel_acc_mps2, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.f_nominal_hz.size:
            raise DimensionError(
                f"rel_acc_mps2 must be (n, {self.f_nominal_hz.size}), was {x.shape}"
            )
        if self._k_next is None or k0 != self._k_next + self._buf.shape[0]:
            # start (or restart after a gap) on the next window boundary
            start = -(-k0 // self.n_win) * self.n_win
            skip = start - k0
            x = x[skip:] if skip < x.shape[0] else x[:0]
            self._buf = np.zeros((0, x.shape[1]))
            self._k_next = start
            k0 = start
        data = np.concatenate([self._buf, x]) if self._buf.size else x
        m = data.shape[0] // self.n_win
        first = self._k_next
        t_end = (first + self.n_win * (np.arange(m) + 1)) / self.fs_hz
        if m == 0:
            self._buf = data.copy()
            return BandWindows(t_end, np.zeros((0, self.f_nominal_hz.size)))
        done = data[: m * self.n_win].reshape(m, self.n_win, self.f_nominal_hz.size)
        self._buf = data[m * self.n_win :].copy()
        self._k_next = first + m * self.n_win
        return BandWindows(
            t_end, band_amplitude_from_acceleration(done, self.fs_hz, self.f_nominal_hz)
        )

    def restarted(self) -> BandDisplacement:
        """A fresh estimator of the same axes, rate and window (after a gap in the data)."""
        return BandDisplacement(self.f_nominal_hz, self.fs_hz, self.window_s)

    def state_dict(self) -> dict:
        """The partial window and its grid position as plain data."""
        return {"buf": self._buf.copy(), "k_next": self._k_next}

    @classmethod
    def from_state_dict(
        cls, d: dict, f_nominal_hz: npt.ArrayLike, fs_hz: float, window_s: float = 1.0
    ) -> BandDisplacement:
        """An estimator built with these arguments (as :class:`BandDisplacement`) and restored
        to ``d``, a :meth:`state_dict` of an estimator of the same axes."""
        est = cls(f_nominal_hz, fs_hz, window_s)
        est._buf = np.asarray(d["buf"], dtype=float).reshape(-1, est.f_nominal_hz.size)
        est._k_next = None if d["k_next"] is None else int(d["k_next"])
        return est
