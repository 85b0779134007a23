"""The compiled per-sample stage of the estimator: filters, differences, block and hop sums.

Both compiled functions live in this one file: numba's on-disk cache notices only edits of the
file of a compiled function, not of the files its callees come from. They read no module
constants (the hop rows ``_HOP_*`` below are used by the estimator, not by compiled code), so no
guard of other files is needed. :func:`_pad_sections` shapes the kernel's SOS input.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def _sos_step(sos, zi, x):
    """One sample through an SOS cascade, transposed direct form II (as ``scipy.signal.sosfilt``).

    ``sos`` is ``(n_sections, 6)``, ``zi`` the ``(n_sections, 2)`` state, updated in place.
    """
    for s in range(sos.shape[0]):
        y = sos[s, 0] * x + zi[s, 0]
        zi[s, 0] = sos[s, 1] * x - sos[s, 4] * y + zi[s, 1]
        zi[s, 1] = sos[s, 2] * x - sos[s, 5] * y
        x = y
    return x


@njit(cache=True)
def _pair_block_kernel(
    pair,
    decimation,
    hop_blocks,
    block_phase,
    sos_fast,
    zi_fast,
    sos_cm,
    zi_cm,
    hop_acc,
    bp_out,
    hop_out,
):
    """Per-sample stage of the estimator, fused: filters, differences, block and hop sums.

    The IIR recursions are sequential by nature; one compiled pass replaces about a dozen
    NumPy/SciPy passes and their per-call overhead, and accumulating sample by sample makes the
    sums independent of how the stream is cut into batches. The four full-rate filters of an
    axis run interleaved from one state array, which lets the processor overlap them.

    Parameters
    ----------
    pair : numpy.ndarray
        ``(2·n_axes, n)``: sensor A axes, then sensor B axes, m/s²; ``n`` a multiple of
        ``decimation``.
    decimation : int
        Block length D, samples.
    hop_blocks : int
        Blocks per hop.
    block_phase : int
        Index of the first block of ``pair`` within its hop, ``0 <= block_phase < hop_blocks``.
    sos_fast, zi_fast : numpy.ndarray
        Per axis: band-pass of A, band-pass of B, full-band of A, full-band of B, as SOS
        ``(n_axes, 4, n_sec, 6)`` (shorter cascades padded with identity sections) and states
        ``(n_axes, 4, n_sec, 2)``; the states are updated in place.
    sos_cm, zi_cm : numpy.ndarray
        Common-mode filter at the block rate ``(n_sec, 6)`` and state ``(n_sec, 2·n_axes, 2)``.
    hop_acc : numpy.ndarray
        ``(6, n_axes)`` sums of the hop in progress (see ``_HOP_*``); updated in place.
    bp_out : numpy.ndarray
        ``(2, n_axes, n/D)`` output: block means of band-passed ``B - A`` and of band-passed B.
    hop_out : numpy.ndarray
        ``(n_hops, 6, n_axes)`` output: sums of every hop completed in this call.
    """
    n_axes = pair.shape[0] // 2
    n_blocks = pair.shape[1] // decimation
    n_sec = sos_fast.shape[2]
    inv_d = 1.0 / decimation
    out4 = np.empty(4)
    for i in range(n_axes):
        ib = n_axes + i
        # Contiguous copies of coefficients and states: no views are built per sample, and
        # the compiler sees one state array (no aliasing between the four filters).
        sos4 = sos_fast[i].copy()
        z = zi_fast[i].copy()
        z_cm_a = zi_cm[:, i, :].copy()
        z_cm_b = zi_cm[:, ib, :].copy()
        # Hop sums as local scalars: array elements would chain every sample through memory.
        s_aa, s_ab, s_bb = hop_acc[0, i], hop_acc[1, i], hop_acc[2, i]
        s_dd, s_db, s_fbb = hop_acc[3, i], hop_acc[4, i], hop_acc[5, i]
        hop = 0
        for j in range(n_blocks):
            sum_a = 0.0
            sum_b = 0.0
            sum_bp_d = 0.0
            sum_bp_b = 0.0
            for r in range(decimation):
                t = j * decimation + r
                xa = pair[i, t]
                xb = pair[ib, t]
                for c in range(4):  # transposed direct form II, as scipy.signal.sosfilt
                    v = xa if c % 2 == 0 else xb
                    for k in range(n_sec):
                        y = sos4[c, k, 0] * v + z[c, k, 0]
                        z[c, k, 0] = sos4[c, k, 1] * v - sos4[c, k, 4] * y + z[c, k, 1]
                        z[c, k, 1] = sos4[c, k, 2] * v - sos4[c, k, 5] * y
                        v = y
                    out4[c] = v
                fb_d = out4[3] - out4[2]
                sum_a += xa
                sum_b += xb
                sum_bp_d += out4[1] - out4[0]
                sum_bp_b += out4[1]
                s_dd += fb_d * fb_d
                s_db += fb_d * out4[3]
                s_fbb += out4[3] * out4[3]
            cm_a = _sos_step(sos_cm, z_cm_a, sum_a * inv_d)
            cm_b = _sos_step(sos_cm, z_cm_b, sum_b * inv_d)
            s_aa += cm_a * cm_a
            s_ab += cm_a * cm_b
            s_bb += cm_b * cm_b
            bp_out[0, i, j] = sum_bp_d * inv_d
            bp_out[1, i, j] = sum_bp_b * inv_d
            if (block_phase + j) % hop_blocks == hop_blocks - 1:
                hop_out[hop, 0, i], hop_out[hop, 1, i], hop_out[hop, 2, i] = s_aa, s_ab, s_bb
                hop_out[hop, 3, i], hop_out[hop, 4, i], hop_out[hop, 5, i] = s_dd, s_db, s_fbb
                s_aa = s_ab = s_bb = s_dd = s_db = s_fbb = 0.0
                hop += 1
        hop_acc[0, i], hop_acc[1, i], hop_acc[2, i] = s_aa, s_ab, s_bb
        hop_acc[3, i], hop_acc[4, i], hop_acc[5, i] = s_dd, s_db, s_fbb
        zi_fast[i] = z
        zi_cm[:, i, :] = z_cm_a
        zi_cm[:, ib, :] = z_cm_b


def _pad_sections(sos, n_sections):
    """Append identity sections (y = x, state stays 0) up to ``n_sections``: same output."""
    identity = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
    return np.concatenate([sos, np.repeat(identity, n_sections - sos.shape[0], axis=0)])


# Rows of a hop's sums: common-mode a², a·b, b² (gain regression, block rate) and full-band d²,
# d·b, b² with d = x_B - x_A (full rate).
_HOP_CM_AA, _HOP_CM_AB, _HOP_CM_BB, _HOP_FB_DD, _HOP_FB_DB, _HOP_FB_BB = range(6)
