"""Full-band displacement: high-passed, causal double integration of acceleration.

Research note ``sensors-and-estimation.md`` section 2.4: for motion that is not one tone. The
estimator runs the same filter per sample in its kernel (:mod:`.kernel`) and reports the RMS
over each window; :func:`double_integrate` is the stand-alone, chunk-invariant form.
"""

import numpy as np
import numpy.typing as npt
from scipy import signal

from articulation.errors import DimensionError
from articulation.signal import bands
from articulation.signal.displacement.steady_state import _steady_state_zi


def double_integrate(
    acc_mps2: npt.ArrayLike,
    fs_hz: float,
    highpass_hz: float = 0.5,
    order: int = 4,
    zi: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Full-band displacement from acceleration: high-pass and double integration, causal.

    Applies :func:`articulation.signal.bands.double_integrator_sos` along axis 0 (research note
    section 2.4). With ``zi=None`` the filter starts in the steady state of a constant input equal
    to the first sample, so a sensor offset does not ring in. Chunk-invariant: feeding the
    returned ``zf`` back as ``zi`` continues the stream exactly.

    Parameters
    ----------
    acc_mps2 : array_like
        Acceleration, m/s², shape ``(n_samples, ...)``.
    fs_hz : float
        Sample rate, Hz.
    highpass_hz : float
        High-pass corner, Hz (below the band of interest).
    order : int
        High-pass order, ``>= 3``.
    zi : numpy.ndarray, optional
        Filter state from a previous call, shape ``(n_sections, 2, ...)``.

    Returns
    -------
    x_m : numpy.ndarray
        Displacement, m, same shape as ``acc_mps2``.
    zf : numpy.ndarray
        Final filter state, shape ``(n_sections, 2, ...)``.
    """
    acc = np.asarray(acc_mps2, dtype=float)
    if acc.ndim < 1 or acc.shape[0] == 0:
        raise DimensionError(f"acc_mps2 must have shape (n_samples, ...), had {acc.shape}")
    sos = bands.double_integrator_sos(highpass_hz, fs_hz, order)
    if zi is None:
        zi = _steady_state_zi(sos, acc[0])
    else:
        zi = np.asarray(zi, dtype=float)
        expected = (sos.shape[0], 2, *acc.shape[1:])
        if zi.shape != expected:
            raise DimensionError(f"zi must have shape {expected}, had {zi.shape}")
    return signal.sosfilt(sos, acc, axis=0, zi=zi)
