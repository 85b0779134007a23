"""Fusion of the redundant articulation-angle measurements with an eight-state Kalman filter.

The paper (section 4) proposes a redundant articulation-angle path next to the primary angle
sensor: one yaw-rate sensor per vehicle unit, whose difference is the articulation rate
(gamma_dot = omega1 - omega2, eq 6 / vehicle-model spec P6), and an alignment detector that
reports when the units are straight. This module fuses them (research note
``sensors-and-estimation.md`` section 3, extended with the error terms its sections 1.2, 1.4
and 3.1 list as "optional states, if the data demand them"; the project's simulated streams
do, see ``docs/estimators-fusion.md``):

* state x = [gamma, gamma_dot, gamma_ddot, b, b_dot, k1, k2, c]: articulation angle (rad), its
  rate (rad/s) and acceleration (rad/s^2); the bias of omega1 - omega2 (rad/s) and its drift
  rate (rad/s^2, the temperature-driven part of the bias, note section 1.7); the scale-factor
  errors of the front and rear gyro (dimensionless, section 1.2); the slowly varying error of the
  primary sensor (rad: residual zeroing offset plus harmonic non-linearity, section 1.4);
* process model: gamma is integrated white *jerk* of two-sided PSD ``jerk_psd_rad2_s5`` (the
  articulation acceleration of a bus is smooth: its spectrum falls off like 1/f^2 above 0.3 Hz,
  which white jerk reproduces and white acceleration does not); b is a random walk (the gyros'
  in-run Gauss-Markov bias) plus an integrated random walk through b_dot (temperature); k1, k2
  are near-constant random walks; c is a first-order Gauss-Markov process *in joint travel*
  (correlation length ``primary_offset_length_rad`` of |d gamma|, stationary sigma
  ``primary_offset_sigma_rad``), because the harmonic error of an encoder is a function of the
  angle, not of time::

      F = blockdiag([[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]], [[1, dt], [0, 1]], 1, 1, phi)
      Q = blockdiag(q_j Qc3(dt), q_b dt e1 e1^T + q_bd Qc2(dt), q_k dt, q_k dt,
                    sigma_c^2 (1 - phi^2)),   phi = exp(-|gamma_dot_hat| dt / L)

  with Qc2, Qc3 the continuous white-noise blocks (filterpy ``Q_continuous_white_noise``);
* scalar measurements, processed one at a time in time order with their own H and R:

  ============== ============================================== =================== =========
  measurement    model                                          H (non-zero terms)  R
  ============== ============================================== =================== =========
  primary angle  z = gamma(t - tau_p) + c + v                   1, -tau_p,          sigma_p^2
                                                                tau_p^2/2; c: 1
  gyro diff.     z = omega1_m - omega2_m = gamma_dot + b        gamma_dot: 1, b: 1, sigma_g^2
                 + k1 omega1 - k2 omega2 + v                    k1: w1f, k2: -w2f
  alignment      z = gamma(t - tau_a) = -sign(gamma_dot) w/2    1, -tau_a, tau_a^2/2 sigma_a^2
  ============== ============================================== =================== =========

  The switch's *level reports* (channel ``angle.alignment_on``: "still ON", every 2 s while
  the joint stays inside the release angle) are a bound |gamma(t - tau_a)| < a, not a
  Gaussian measurement; they enter as a density truncation (``_alignment_on_terms``) whose
  variance is floored, because the reports of a joint that sits still are not independent.

  The latencies enter H through the Taylor series gamma(t - tau) = gamma - tau gamma_dot +
  tau^2/2 gamma_ddot, exact for the constant-acceleration segment between samples. The scale
  regressors w1f, w2f are the two yaw rates low-pass filtered over *earlier* samples only (time
  constant ``yaw_rate_filter_s``): using the current raw reading would put its noise in both z
  and H and bias k towards +1 while the bus drives straight (errors in variables). The
  alignment detector is edge-triggered (sensor layer, ``sensors.measure_alignment``): it fires
  when |gamma| enters the +-w/2 window from outside, so the angle at the event is the window
  edge on the side the joint comes from. When the filter cannot tell the side (rate and angle
  both within 3 sigma of zero) the event is used as z = 0 with R = sigma_a^2 + (w/2)^2, the
  variance of the two-point ambiguity.
* The gyro difference is a *measurement*, not a control input: it keeps gamma_dot a state with
  its own dynamics, lets the filter ride through gyro gaps, gives the gyro channel an NIS of its
  own for gating, and is the form whose observability the note analyses (section 3.2).
* NIS gating (section 3.4): each sample's innovation y and variance S are computed first and
  the sample is used only if y^2/S is below the chi-square (1 dof) quantile; rejections are
  counted per channel. The gate cannot lock a source out for good: ``gyro_relock_count``
  consecutive gated-out gyro samples are a model mismatch (an acceleration step), not outliers,
  and the last is applied with the kinematic variances re-opened; while the primary is not
  trusted, ``alignment_relock_count`` consecutive gated-out alignment events re-anchor the angle
  (the dead-reckoned estimate has diverged; a spurious event is rare, two in a row rarer).
* primary-sensor fault detection, classification, fallback and recovery (section 3.5), with the
  rules listed in :mod:`articulation.signal.angle_faults`.

Two implementations of the same equations exist. The *compiled* one (numba, one pass over a
merged, time-ordered event batch) is what the monitor uses. The *filterpy* one drives
``filterpy.kalman.KalmanFilter`` 2.0.0 (column-vector z, explicit F, Q, H and R per call, no
``log_likelihood``: section 3.8) and calls the same compiled detector functions; it is the
reference the tests compare the compiled path against.

All inputs and outputs are SI: rad, rad/s, s on the vehicle clock. Output rows are produced on
a fixed grid t_k = k * ``output_period_s`` (k integer), so the output keeps coming while the
primary sensor is silent; each row is the filter's state at t_k after every measurement with a
timestamp <= t_k.

Where each concept lives (``docs/estimators-fusion.md`` describes the design):

================ ==========================================================================
module           holds
================ ==========================================================================
``slots``        state indices, the parameter vector's and the work arrays' slots, output
                 columns, event kinds and the integer status / fault codes
``params``       :class:`AngleFusionParams` and the sensor-derived defaults
``kernel``       the compiled filter, primary-fault detector, gyro supervision, alignment
                 handling and the event loop ``_run_events_compiled`` (all numba code)
``reference``    the filterpy twin ``_run_events_filterpy`` with its F and Q
``inputs``       :func:`batch_events`: validation of a batch and its events
``output``       :class:`FusionOutput` and its construction from the kernel's rows
``stream``       :class:`AngleFusion`: time ordering, output grid, restart, checkpoint
================ ==========================================================================

Imports run one way: slots <- params, kernel, inputs, output; kernel <- reference;
everything <- stream <- this package.
"""

from articulation.signal.fusion.inputs import batch_events
from articulation.signal.fusion.output import FusionOutput
from articulation.signal.fusion.params import AngleFusionParams
from articulation.signal.fusion.slots import (
    N_X,
    STATE_NAMES,
    X_ACCEL,
    X_ANGLE,
    X_BIAS,
    X_BIAS_RATE,
    X_OFFSET,
    X_RATE,
    X_SCALE_FRONT,
    X_SCALE_REAR,
)
from articulation.signal.fusion.stream import AngleFusion

__all__ = [
    "N_X",
    "STATE_NAMES",
    "X_ACCEL",
    "X_ANGLE",
    "X_BIAS",
    "X_BIAS_RATE",
    "X_OFFSET",
    "X_RATE",
    "X_SCALE_FRONT",
    "X_SCALE_REAR",
    "AngleFusion",
    "AngleFusionParams",
    "FusionOutput",
    "batch_events",
]
