"""Start states of the causal filters: the steady state of a constant input.

Starting a filter in the state of a constant input equal to the first sample keeps a sensor
offset from ringing in (used by the full-band integration, the batch gain ratio and the
estimator's common-mode filter).
"""

import numpy as np
from scipy import signal


def _steady_state_zi(sos, first_sample):
    """State of a constant input equal to ``first_sample`` for ``sosfilt(..., axis=0)``.

    Shape ``(n_sections, 2, *first_sample.shape)``.
    """
    zi_unit = signal.sosfilt_zi(sos)  # (n_sections, 2)
    x0 = np.asarray(first_sample, dtype=float)
    return zi_unit.reshape(zi_unit.shape + (1,) * x0.ndim) * x0


def _steady_state_zi_last(sos, first_sample):
    """As :func:`_steady_state_zi` for channel-major data, ``sosfilt(..., axis=-1)``.

    ``first_sample`` has shape ``(n_channels,)``; the state has shape ``(n_sections, n_channels,
    2)``.
    """
    zi_unit = signal.sosfilt_zi(sos)
    return zi_unit[:, None, :] * np.asarray(first_sample, dtype=float)[None, :, None]
