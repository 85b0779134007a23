"""Relative displacement across a joint member from an accelerometer pair (paper section 4, eq 29).

The paper (section 4, eq 29) reads displacement from acceleration as ``x = a/ω²``, valid at one
fixed, known frequency, and notes that a displacement *between* two structural members needs a
pair of accelerometers and calibrated outputs. This package turns that into an estimator:

1. **Pair differencing with gain calibration** (research note ``sensors-and-estimation.md``
   sections 2.1 and 2.5). Both sensors of a pair see the same large, low-frequency rigid-body
   acceleration (the common mode). In a band where the member does not deflect (default 0.1–3 Hz,
   well below its local mode) sensor B is sensor A times the gain ratio ``k = g_B/g_A``; ``k`` is
   the least-squares slope of B on A there, accumulated with exponential forgetting, and each
   window is corrected with it: ``a_rel = a_B/k - a_A``.
2. **Extraction at the member frequency** (section 2.2). The relative acceleration is band-passed
   causally around the nominal member frequency ``f_n`` (section 4.1), the actual peak is tracked
   within ``±search_halfwidth·f_n`` on a Hann-windowed spectrum (ratio interpolation of the peak
   bin), the tone amplitude ``A`` is demodulated at the tracked frequency and corrected for the
   band-pass gain there, and ``X = A/ω_tracked²`` (eq 29). The tracked ``ω`` is used because a
   frequency error enters squared (section 2.5: 5 % in ``f`` is about 10 % in ``X``).
3. **Uncertainty** per window: the noise floor beside the peak, the frequency-tracking error
   (``2·δω/ω`` relative) and the gain-calibration error, combined as a 1-σ in metres.
4. **Full band** (section 2.4): high-passed double integration of the relative acceleration,
   summarised as an RMS displacement over the same windows, for motion that is not one tone.

:class:`DisplacementEstimator` is the streaming wrapper: chunk-invariant (any batching of the
stream gives bit-identical windows) and checkpointable (``state_dict``/``from_state_dict``).
The estimation is in pure functions (:func:`tone_windows`, :func:`gain_ratio_from_sums`,
:func:`double_integrate`, :mod:`articulation.signal.bands`); the class carries filter states,
partial blocks, hops and windows, and the regression sums, and runs the per-sample filtering in
one compiled pass (:func:`_pair_block_kernel`). Design notes and measured figures:
``docs/estimators-displacement.md``.

Sign convention: ``a_rel = a_B - a_A`` is the acceleration of the B side relative to the A side,
``x_rel`` likewise. Units are SI throughout: m/s², m, Hz, s.

Where each concept lives (``docs/estimators-displacement.md`` describes the design):

================ ==========================================================================
module           holds
================ ==========================================================================
``params``       :class:`DisplacementParams` and their checks
``windows``      :class:`DisplacementWindows`, the per-window result
``steady_state`` the steady-state start of the causal filters (``_steady_state_zi*``)
``fullband``     :func:`double_integrate`: high-passed double integration (step 4)
``gain``         :func:`gain_ratio_from_sums`, :func:`pair_gain_ratio`: pair gain
                 calibration (step 1)
``plan``         :func:`choose_decimation`, :class:`TonePlan`, :func:`tone_plan`,
                 :func:`filter_gain`, :func:`interpolate_gain`: band-passes and bin sets
``tone``         :func:`tone_displacement_m` (eq 29) and :func:`tone_windows`: the tone
                 estimate and its uncertainty (steps 2 and 3)
``kernel``       the compiled per-sample stage ``_pair_block_kernel`` with its callee
                 ``_sos_step`` (all numba code) and the hop-sum rows ``_HOP_*``
``estimator``    :class:`DisplacementEstimator` (stream, checkpoint) and
                 :func:`estimate_displacement`
================ ==========================================================================

Imports run one way (``a <- b``: b imports a): steady_state <- fullband, gain; plan <- tone;
params, windows, gain, plan, tone, kernel, steady_state <- estimator <- this package.
:mod:`articulation.signal.bands` is below all of them.
"""

from articulation.signal.displacement.estimator import DisplacementEstimator, estimate_displacement
from articulation.signal.displacement.fullband import double_integrate
from articulation.signal.displacement.gain import gain_ratio_from_sums, pair_gain_ratio
from articulation.signal.displacement.params import DisplacementParams
from articulation.signal.displacement.plan import (
    ALIAS_MARGIN,
    TonePlan,
    choose_decimation,
    filter_gain,
    interpolate_gain,
    tone_plan,
)
from articulation.signal.displacement.tone import (
    FREQUENCY_SIGMA_FACTOR,
    tone_displacement_m,
    tone_windows,
)
from articulation.signal.displacement.windows import DisplacementWindows

__all__ = [
    "ALIAS_MARGIN",
    "FREQUENCY_SIGMA_FACTOR",
    "DisplacementEstimator",
    "DisplacementParams",
    "DisplacementWindows",
    "TonePlan",
    "choose_decimation",
    "double_integrate",
    "estimate_displacement",
    "filter_gain",
    "gain_ratio_from_sums",
    "interpolate_gain",
    "pair_gain_ratio",
    "tone_displacement_m",
    "tone_plan",
    "tone_windows",
]
