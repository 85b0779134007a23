"""Fusion of the redundant articulation-angle measurements with a three-state Kalman filter.

The paper (section 4) proposes a redundant articulation-angle path next to the primary angle
sensor: one yaw-rate sensor per vehicle unit, whose difference is the articulation rate
(gamma_dot = omega1 - omega2, eq 6 / vehicle-model spec P6), and an alignment detector that
reports when the units are straight. This module fuses them (research note
``sensors-and-estimation.md`` section 3):

* state x = [gamma, gamma_dot, b]: articulation angle (rad), its rate (rad/s) and the bias of
  omega1 - omega2 (rad/s);
* process model (section 3.1): gamma_dot is integrated white angular acceleration of
  two-sided PSD ``accel_psd_rad2_s3``, b a random walk of PSD ``bias_psd_rad2_s3``::

      F = [[1, dt, 0], [0, 1, 0], [0, 0, 1]]
      Q = [[q_a dt^3/3, q_a dt^2/2, 0], [q_a dt^2/2, q_a dt, 0], [0, 0, q_b dt]]

* scalar measurements, processed one at a time in time order with their own H and R:

  ============== ============================= ========================= ==================
  measurement    model                         H                         R
  ============== ============================= ========================= ==================
  primary angle  z = gamma(t - tau_p) + v      [1, -tau_p, 0]            sigma_p^2
  gyro diff.     z = omega1 - omega2           [0, 1, 1]                 sigma_g^2
  alignment      0 = gamma(t - tau_a) + v      [1, -tau_a, 0]            sigma_a^2
  ============== ============================= ========================= ==================

  The latencies enter H as the first-order term of gamma(t - tau) = gamma(t) - tau gamma_dot(t),
  exact for the constant-rate model; tau = 0 gives the note's H = [1, 0, 0].
  The gyro difference is a *measurement*, not a control input: it keeps gamma_dot a state with
  its own dynamics, lets the filter ride through gyro gaps, gives the gyro channel an NIS of its
  own for gating, and is the form whose observability the note analyses (section 3.2).
* NIS gating (section 3.4): each sample's innovation y and variance S are computed first and
  the sample is used only if y^2/S is below the chi-square (1 dof) quantile; rejections are
  counted per channel.
* primary-sensor fault detection, classification, fallback and recovery (section 3.5), with the
  rules listed in :mod:`articulation.signal.angle_faults`.

Two implementations of the same equations exist. The *compiled* one (numba, one pass over a
merged, time-ordered event batch) is what the monitor uses. The *filterpy* one drives
``filterpy.kalman.KalmanFilter`` 2.0.0 (column-vector z, explicit H and R per call, no
``log_likelihood``: section 3.8) and calls the same compiled detector functions; it is the
reference the tests compare the compiled path against.

All inputs and outputs are SI: rad, rad/s, s on the vehicle clock. Output rows are produced on
a fixed grid t_k = k * ``output_period_s`` (k integer), so the output keeps coming while the
primary sensor is silent; each row is the filter's prior at t_k after every measurement with a
timestamp <= t_k.
"""

import math
from dataclasses import dataclass, field, fields

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter
from numba import njit

from articulation.errors import ConfigError, DataError, DimensionError, ParameterError
from articulation.signal.angle_faults import PrimaryFaultParams
from articulation.units import deg_to_rad

# ---------------------------------------------------------------------------------------------
# Integer codes used inside the compiled code. They equal the IntEnums of angle_faults.py
# (checked by the tests); they are repeated here because numba's cache only tracks this file.
_OK, _SUSPECT, _FAILED, _RECOVERING = 0, 1, 2, 3
_F_NONE, _F_DROPOUT, _F_STUCK, _F_JUMP, _F_DRIFT, _F_NOISE = 0, 1, 2, 3, 4, 5
_LOG_DETECTED, _LOG_RECOVERED = 1, 2
_SRC_PRIMARY, _SRC_GYRO, _SRC_ALIGNMENT = 1, 2, 4

# Event kinds. At equal timestamps events run in this order: measurements of the fast rate
# channel first, the output tick last, so a tick at t_k sees every sample stamped <= t_k.
EV_GYRO, EV_ALIGNMENT, EV_PRIMARY, EV_OUTPUT = 0, 1, 2, 3

# Parameter vector layout (AngleFusionParams.as_vector).
_P_Q_ACC = 0
_P_Q_B = 1
_P_R_PRIMARY = 2
_P_TAU_PRIMARY = 3
_P_R_GYRO = 4
_P_R_ALIGN = 5
_P_TAU_ALIGN = 6
_P_GATE = 7
_P_ALIGN_MIN_INTERVAL = 8
_P_GYRO_TIMEOUT = 9
_P_GYRO_MAX_GAP = 10
_P_DROPOUT_TIMEOUT = 11
_P_REJECT_COUNT = 12
_P_JUMP_RATIO = 13
_P_CUSUM_K = 14
_P_CUSUM_H = 15
_P_STUCK_TOL = 16
_P_STUCK_MIN_S = 17
_P_STUCK_MOTION = 18
_P_NISWIN_N = 19
_P_NISWIN_THRESHOLD = 20
_P_ALIGN_CHECK_K = 21
_P_ALIGN_TOL = 22
_P_ALIGN_MAX_OFFSET = 23
_P_ALIGN_PAIR_S = 24
_P_RECOVERY_DWELL = 25
_P_RECOVERY_Z = 26
_P_REANCHOR_VAR = 27
_P_RECOVERY_INCREMENT_K = 28
_P_SIZE = 29

# Float state layout.
_S_X = 0  # x[0:3]
_S_P = 3  # P, row-major, [3:12]
_S_T_FILTER = 12  # time of the filter's current prior / posterior
_S_T_LAST_VALID = 13  # last finite primary sample (stream start until there is one)
_S_Z_LAST = 14  # last finite primary reading
_S_T_Z_LAST = 15  # its time
_S_CUSUM_POS = 16
_S_CUSUM_NEG = 17
_S_RUN_ANCHOR = 18  # first reading of the current constant run
_S_RUN_T0 = 19  # its time
_S_GYRO_INT = 20  # running integral of omega1 - omega2, rad
_S_RUN_GYRO_INT0 = 21  # that integral at the start of the run
_S_RUN_BIAS0 = 22  # bias estimate at the start of the run
_S_T_PREV_GYRO = 23
_S_NISWIN_SUM = 24
_S_DWELL_T0 = 25  # start of the current consistent stretch during recovery
_S_T_ALIGN_ACCEPTED = 26
_S_T_ALIGN_EVENT = 27  # last alignment event considered (minimum-interval rule)
_S_T_FAULT = 28
_S_T_GYRO_ACCEPTED = 29
_S_LAST_NIS = 30  # NIS of the last primary sample since the previous output tick
_S_ALIGN_RESIDUAL = 31  # primary reading minus zero at the last alignment check, rad
_S_REC_SUM = 32  # capped NIS summed over the current recovery dwell
_S_Z_PREV_GYRO = 33  # previous omega1 - omega2 sample (trapezoidal integral)
_S_GYRO_INT_VAR = 34  # running noise variance of _S_GYRO_INT, rad^2
_S_T_GYRO_INT = 35  # time up to which _S_GYRO_INT integrates
# Recovery increment test: reading, gyro integral, its variance, bias, bias variance and the
# integral's end time at the start of the dwell.
_S_REC_Z0 = 36
_S_REC_G0 = 37
_S_REC_GVAR0 = 38
_S_REC_B0 = 39
_S_REC_PBB0 = 40
_S_REC_TG0 = 41
_S_REC_T0_LAG = 42  # (integral end time - sample time) at the start of the dwell
_SF_SIZE = 43

# Integer state layout.
_I_STATUS = 0
_I_FAULT = 1
_I_RING_POS = 2
_I_RING_FILLED = 3
_I_NISWIN_N = 4
_I_ALIGN_OK = 5  # an alignment check passed during the current recovery dwell
_I_RUN_COUNT = 6  # samples in the current constant run
_I_ALIGN_IN_INTERVAL = 7
_I_N_PRIMARY = 8
_I_N_PRIMARY_INVALID = 9
_I_N_PRIMARY_REJECTED = 10
_I_N_GYRO = 11
_I_N_GYRO_INVALID = 12
_I_N_GYRO_REJECTED = 13
_I_N_ALIGN = 14
_I_N_ALIGN_REJECTED = 15
_I_N_ALIGN_IGNORED = 16
_I_N_FAULTS = 17
_I_REC_N = 18  # samples in the current recovery dwell
_SI_SIZE = 19

_COUNTER_NAMES = {
    "primary_samples": _I_N_PRIMARY,
    "primary_invalid": _I_N_PRIMARY_INVALID,
    "primary_rejected": _I_N_PRIMARY_REJECTED,
    "gyro_samples": _I_N_GYRO,
    "gyro_invalid": _I_N_GYRO_INVALID,
    "gyro_rejected": _I_N_GYRO_REJECTED,
    "alignment_events": _I_N_ALIGN,
    "alignment_rejected": _I_N_ALIGN_REJECTED,
    "alignment_ignored": _I_N_ALIGN_IGNORED,
    "faults_detected": _I_N_FAULTS,
}

# Output columns.
_OUT_FLOAT_COLUMNS = (
    "t_s",
    "angle_rad",
    "angle_sigma_rad",
    "rate_radps",
    "rate_sigma_radps",
    "bias_radps",
    "bias_sigma_radps",
    "nis",
    "time_since_alignment_s",
)
_OUT_COV = len(_OUT_FLOAT_COLUMNS)  # P, row-major, in the 9 columns after the named ones
_N_OUT_FLOAT = _OUT_COV + 9
_OUT_INT_COLUMNS = ("sources", "status", "fault")


def _deg(value_deg: float) -> float:
    return float(deg_to_rad(value_deg))


# Datasheet-derived defaults (research note sections 1.2, 1.4, 1.8 and 3.1).
_PRIMARY_SIGMA_RAD = _deg(math.hypot(0.05, 0.022 / math.sqrt(12.0)))  # noise (+) quantisation
# Two gyros of 0.014 deg/s/sqrt(Hz), 200 Hz ODR (B = 100 Hz): sqrt(2) * N * sqrt(B).
_GYRO_DIFF_SIGMA_RADPS = _deg(math.sqrt(2.0) * 0.014 * math.sqrt(100.0))
_ALIGNMENT_SIGMA_RAD = _deg(0.7 / math.sqrt(12.0))  # +-0.35 deg window, uniform
_ACCEL_PSD_RAD2_S3 = _deg(2.0) ** 2  # (2 deg/s^2)^2 s, NEES-tuned (docs/estimators-fusion.md)
_BIAS_PSD_RAD2_S3 = _deg(2.5e-4) ** 2  # 0.015 deg/s/K x 1 K/min (section 1.7)


@dataclass(frozen=True, slots=True)
class AngleFusionParams:
    """Noise model, timing and detector settings of :class:`AngleFusion`.

    Parameters
    ----------
    primary_sigma_rad : float
        Standard deviation of the primary angle sensor, rad. Default: 0.05 deg noise combined
        with 0.022 deg quantisation (q / sqrt(12)), research note sections 1.4, 1.8, 3.1.
    primary_latency_s : float
        Age of a primary reading at its timestamp, s (default 2 ms, section 1.8).
    gyro_diff_sigma_radps : float
        Standard deviation of one omega1 - omega2 sample, rad/s. Default
        sqrt(2) * 0.014 deg/s/sqrt(Hz) * sqrt(100 Hz) = 0.198 deg/s (sections 1.2, 1.7, 3.1).
    alignment_sigma_rad : float
        Standard deviation of the angle at an alignment event, rad; a +-0.35 deg window taken as
        uniform gives 0.2 deg (section 3.3).
    alignment_latency_s : float
        Age of an alignment event at its timestamp, s (default 5 ms, section 1.8).
    accel_psd_rad2_s3 : float
        PSD q_a of the white angular acceleration driving gamma_dot, rad^2/s^3. Default
        (2 deg/s^2)^2 s, chosen with NEES on simulated truth (section 3.6 and
        ``docs/estimators-fusion.md``).
    bias_psd_rad2_s3 : float
        PSD q_b of the random walk of the gyro-difference bias, rad^2/s^3. Default
        (2.5e-4 deg/s/sqrt(s))^2 from the gyro tempco and 1 K/min (section 1.7).
    initial_angle_sigma_rad, initial_rate_sigma_radps, initial_bias_sigma_radps : float
        Prior standard deviations of gamma (rad), gamma_dot (rad/s) and b (rad/s); the prior
        mean is zero.
    output_period_s : float
        Spacing of the output grid t_k = k * output_period_s, s (default 0.01 s = 100 Hz).
    gyro_timeout_s : float
        The GYRO source bit is cleared when no gyro sample was accepted for this long, s.
    gyro_max_gap_s : float
        Gyro samples further apart than this are not integrated by the stuck test, s.
    alignment_min_interval_s : float
        Alignment events closer than this to the previous one are ignored (the detector
        triggers on edges, at most every 2 s; section 3.3), s.
    max_stream_skew_s : float
        When a batch carries no ``t_end_s``, events are processed only up to
        max(min(last gyro t, last angle t), max(last gyro t, last angle t) - max_stream_skew_s),
        so the continuous streams may lag one another by up to this much between batches, s.
    faults : PrimaryFaultParams
        Thresholds of the primary-sensor fault detector.
    """

    primary_sigma_rad: float = _PRIMARY_SIGMA_RAD
    primary_latency_s: float = 0.002
    gyro_diff_sigma_radps: float = _GYRO_DIFF_SIGMA_RADPS
    alignment_sigma_rad: float = _ALIGNMENT_SIGMA_RAD
    alignment_latency_s: float = 0.005
    accel_psd_rad2_s3: float = _ACCEL_PSD_RAD2_S3
    bias_psd_rad2_s3: float = _BIAS_PSD_RAD2_S3
    initial_angle_sigma_rad: float = _deg(30.0)
    initial_rate_sigma_radps: float = _deg(10.0)
    initial_bias_sigma_radps: float = _deg(1.0)
    output_period_s: float = 0.01
    gyro_timeout_s: float = 0.05
    gyro_max_gap_s: float = 0.05
    alignment_min_interval_s: float = 1.0
    max_stream_skew_s: float = 0.1
    faults: PrimaryFaultParams = field(default_factory=PrimaryFaultParams)

    def __post_init__(self):
        for f in fields(self):
            if f.name == "faults":
                continue
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value)):
                raise ParameterError(f"{f.name} must be a finite number, was {value!r}")
            strictly_positive = not f.name.endswith("latency_s") and f.name != "bias_psd_rad2_s3"
            if strictly_positive and value <= 0.0:
                raise ParameterError(f"{f.name} must be > 0, was {value!r}")
            if value < 0.0:
                raise ParameterError(f"{f.name} must be >= 0, was {value!r}")
        if not isinstance(self.faults, PrimaryFaultParams):
            raise ParameterError(
                f"faults must be a PrimaryFaultParams, was {type(self.faults).__name__}"
            )

    def as_vector(self) -> np.ndarray:
        """Pack the parameters for the compiled code.

        Returns
        -------
        numpy.ndarray, shape (29,)
            Variances (rad^2, rad^2/s^2), PSDs, latencies and thresholds in the layout of the
            ``_P_*`` indices of this module; SI units throughout.
        """
        f = self.faults
        p = np.empty(_P_SIZE)
        p[_P_Q_ACC] = self.accel_psd_rad2_s3
        p[_P_Q_B] = self.bias_psd_rad2_s3
        p[_P_R_PRIMARY] = self.primary_sigma_rad**2
        p[_P_TAU_PRIMARY] = self.primary_latency_s
        p[_P_R_GYRO] = self.gyro_diff_sigma_radps**2
        p[_P_R_ALIGN] = self.alignment_sigma_rad**2
        p[_P_TAU_ALIGN] = self.alignment_latency_s
        p[_P_GATE] = f.gate_nis
        p[_P_ALIGN_MIN_INTERVAL] = self.alignment_min_interval_s
        p[_P_GYRO_TIMEOUT] = self.gyro_timeout_s
        p[_P_GYRO_MAX_GAP] = self.gyro_max_gap_s
        p[_P_DROPOUT_TIMEOUT] = f.dropout_timeout_s
        p[_P_REJECT_COUNT] = f.reject_count
        p[_P_JUMP_RATIO] = f.jump_spread_ratio
        p[_P_CUSUM_K] = f.cusum_drift
        p[_P_CUSUM_H] = f.cusum_threshold
        p[_P_STUCK_TOL] = f.stuck_tolerance_rad
        p[_P_STUCK_MIN_S] = f.stuck_min_s
        p[_P_STUCK_MOTION] = f.stuck_motion_rad
        p[_P_NISWIN_N] = f.nis_window
        p[_P_NISWIN_THRESHOLD] = f.nis_window_threshold
        p[_P_ALIGN_CHECK_K] = f.alignment_check_sigmas
        p[_P_ALIGN_TOL] = f.alignment_tolerance_rad
        p[_P_ALIGN_MAX_OFFSET] = f.alignment_max_offset_rad
        p[_P_ALIGN_PAIR_S] = f.alignment_pairing_s
        p[_P_RECOVERY_DWELL] = f.recovery_dwell_s
        p[_P_RECOVERY_Z] = f.recovery_z
        p[_P_REANCHOR_VAR] = f.reanchor_sigma_rad**2
        p[_P_RECOVERY_INCREMENT_K] = f.recovery_increment_sigmas
        return p


# ---------------------------------------------------------------------------------------------
# Kalman-filter primitives (compiled path). P is a (3, 3) view into the float state.


@njit(cache=True)
def _kf_predict(x, P, dt_s, q_acc, q_b):
    """x <- F x, P <- F P F^T + Q for the model of section 3.1 (in place)."""
    x[0] = x[0] + dt_s * x[1]
    p00, p01, p02 = P[0, 0], P[0, 1], P[0, 2]
    p10, p11, p12 = P[1, 0], P[1, 1], P[1, 2]
    p20, p21 = P[2, 0], P[2, 1]
    dt2 = dt_s * dt_s
    P[0, 0] = p00 + dt_s * (p01 + p10) + dt2 * p11 + q_acc * dt2 * dt_s / 3.0
    P[0, 1] = p01 + dt_s * p11 + q_acc * dt2 / 2.0
    P[0, 2] = p02 + dt_s * p12
    P[1, 0] = p10 + dt_s * p11 + q_acc * dt2 / 2.0
    P[1, 1] = p11 + q_acc * dt_s
    P[2, 0] = p20 + dt_s * p21
    P[2, 2] = P[2, 2] + q_b * dt_s


@njit(cache=True)
def _kf_innovation(x, P, h0, h1, h2, r, z):
    """Innovation y = z - H x and its variance S = H P H^T + r for H = [h0, h1, h2]."""
    y = z - (h0 * x[0] + h1 * x[1] + h2 * x[2])
    s = r
    for i in range(3):
        hi = h0 if i == 0 else (h1 if i == 1 else h2)
        s += hi * (h0 * P[i, 0] + h1 * P[i, 1] + h2 * P[i, 2])
    return y, s


@njit(cache=True)
def _kf_update(x, P, h0, h1, h2, r, z):
    """Scalar Kalman update with the Joseph form, as filterpy 2.0.0 ``update`` (in place).

    Written out with loops: numba's ``np.dot`` warns on non-contiguous views.
    """
    h = (h0, h1, h2)
    ph = np.empty(3)
    for i in range(3):
        ph[i] = P[i, 0] * h0 + P[i, 1] * h1 + P[i, 2] * h2
    s = h0 * ph[0] + h1 * ph[1] + h2 * ph[2] + r
    y = z - (h0 * x[0] + h1 * x[1] + h2 * x[2])
    k = ph / s
    for i in range(3):
        x[i] += k[i] * y
    a = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            a[i, j] = (1.0 if i == j else 0.0) - k[i] * h[j]
    ap = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            for m in range(3):
                ap[i, j] += a[i, m] * P[m, j]
    for i in range(3):
        for j in range(3):
            acc = r * k[i] * k[j]
            for m in range(3):
                acc += ap[i, m] * a[j, m]
            P[i, j] = acc


# ---------------------------------------------------------------------------------------------
# Detector (shared by both backends). Each function reads the filter's x and P from the float
# state ``sf``; the backend has written its current prior there before the call.


@njit(cache=True)
def _reset_tests(sf, si, ring_rej):
    sf[_S_CUSUM_POS] = 0.0
    sf[_S_CUSUM_NEG] = 0.0
    sf[_S_NISWIN_SUM] = 0.0
    si[_I_NISWIN_N] = 0
    si[_I_RING_POS] = 0
    si[_I_RING_FILLED] = 0
    ring_rej[:] = 0


@njit(cache=True)
def _log_event(t_s, kind, fault, log_f, log_i, cursor):
    n = cursor[1]
    log_f[n] = t_s
    log_i[n, 0] = kind
    log_i[n, 1] = fault
    cursor[1] = n + 1


@njit(cache=True)
def _declare_fault(t_s, fault, p, sf, si, ring_rej, log_f, log_i, cursor):
    """Mark the primary FAILED with class ``fault`` (no-op if it already is)."""
    if si[_I_STATUS] == _FAILED:
        return
    _log_event(t_s, _LOG_DETECTED, fault, log_f, log_i, cursor)
    si[_I_STATUS] = _FAILED
    si[_I_FAULT] = fault
    si[_I_ALIGN_OK] = 0
    si[_I_N_FAULTS] += 1
    sf[_S_T_FAULT] = t_s
    sf[_S_DWELL_T0] = np.nan
    _reset_tests(sf, si, ring_rej)
    if fault == _F_DRIFT or fault == _F_STUCK:
        # Faulty samples may have passed the gate before the test fired (a slow drift, a
        # slowly moving joint under a frozen reading) and P does not know it: re-open the angle
        # variance so that the next alignment event, or the recovered primary, re-anchors the
        # estimate instead of being gated out. Not after a JUMP (its samples fail the gate at
        # once), a NOISE burst (the few samples that pass are small, zero-mean errors) or a
        # DROPOUT (no samples).
        sf[_S_P] = max(sf[_S_P], p[_P_REANCHOR_VAR])


@njit(cache=True)
def _recover(t_s, sf, si, ring_rej, log_f, log_i, cursor):
    _log_event(t_s, _LOG_RECOVERED, si[_I_FAULT], log_f, log_i, cursor)
    si[_I_STATUS] = _OK
    si[_I_FAULT] = _F_NONE
    sf[_S_DWELL_T0] = np.nan
    _reset_tests(sf, si, ring_rej)


@njit(cache=True)
def _event_dt(t_s, sf):
    """Prediction interval to the next event, s (0 for the very first event)."""
    if np.isnan(sf[_S_T_FILTER]):
        return 0.0
    return t_s - sf[_S_T_FILTER]


@njit(cache=True)
def _begin_event(t_s, p, sf, si, ring_rej, log_f, log_i, cursor):
    """Bookkeeping after the prediction to t_s: the filter clock and the dropout timeout."""
    sf[_S_T_FILTER] = t_s
    if np.isnan(sf[_S_T_LAST_VALID]):
        sf[_S_T_LAST_VALID] = t_s  # the primary is expected from the start of the stream
    if si[_I_STATUS] != _FAILED and t_s - sf[_S_T_LAST_VALID] > p[_P_DROPOUT_TIMEOUT]:
        _declare_fault(t_s, _F_DROPOUT, p, sf, si, ring_rej, log_f, log_i, cursor)


@njit(cache=True)
def _on_gyro(t_s, z, y, s, p, sf, si):
    """Gate one omega1 - omega2 sample and feed the stuck test's integral; True = use it."""
    si[_I_N_GYRO] += 1
    t_prev = sf[_S_T_PREV_GYRO]
    if not np.isnan(t_prev) and t_s - t_prev <= p[_P_GYRO_MAX_GAP]:
        dt_s = t_s - t_prev
        sf[_S_GYRO_INT] += 0.5 * (z + sf[_S_Z_PREV_GYRO]) * dt_s
        sf[_S_GYRO_INT_VAR] += p[_P_R_GYRO] * dt_s * dt_s
        sf[_S_T_GYRO_INT] = t_s
    sf[_S_T_PREV_GYRO] = t_s
    sf[_S_Z_PREV_GYRO] = z
    if y * y / s <= p[_P_GATE]:
        sf[_S_T_GYRO_ACCEPTED] = t_s
        return True
    si[_I_N_GYRO_REJECTED] += 1
    return False


@njit(cache=True)
def _on_alignment(t_s, y, s, p, sf, si, ring_rej, log_f, log_i, cursor):
    """Alignment event: arbitration against the primary (section 3.3) and gating.

    Returns 0 (ignore), 1 (update if gated in) or 2 (update without gate, because this event
    has just convicted the primary, whose error the fused estimate may have absorbed).
    """
    t_last = sf[_S_T_ALIGN_EVENT]
    if not np.isnan(t_last) and t_s - t_last < p[_P_ALIGN_MIN_INTERVAL]:
        si[_I_N_ALIGN_IGNORED] += 1
        return 0
    sf[_S_T_ALIGN_EVENT] = t_s
    si[_I_N_ALIGN] += 1
    status = si[_I_STATUS]
    trusted = status == _OK or status == _SUSPECT
    forced = False
    t_z = sf[_S_T_Z_LAST]
    if not np.isnan(t_z) and t_s - t_z <= p[_P_ALIGN_PAIR_S]:
        # Primary reading carried to the instant the detector saw gamma = 0.
        lag = (t_s - p[_P_TAU_ALIGN]) - (t_z - p[_P_TAU_PRIMARY])
        residual = sf[_S_Z_LAST] + sf[_S_X + 1] * lag
        sf[_S_ALIGN_RESIDUAL] = residual
        limit = p[_P_ALIGN_CHECK_K] * np.sqrt(p[_P_R_PRIMARY] + p[_P_R_ALIGN]) + p[_P_ALIGN_TOL]
        if trusted:
            if abs(residual) > p[_P_ALIGN_MAX_OFFSET]:
                si[_I_N_ALIGN_REJECTED] += 1  # far too large for an offset: a spurious event
                return 0
            if abs(residual) > limit:
                _declare_fault(t_s, _F_DRIFT, p, sf, si, ring_rej, log_f, log_i, cursor)
                # The fused angle followed the primary, so it is off by about the residual.
                sf[_S_P] = max(sf[_S_P], residual * residual)
                forced = True
        elif abs(residual) <= limit:
            si[_I_ALIGN_OK] = 1
    if forced:
        mode = 2
    elif y * y / s <= p[_P_GATE]:
        mode = 1
    else:
        si[_I_N_ALIGN_REJECTED] += 1
        return 0
    sf[_S_T_ALIGN_ACCEPTED] = t_s
    si[_I_ALIGN_IN_INTERVAL] = 1
    return mode


@njit(cache=True)
def _classify_burst(ring_y, ring_rej, filled, jump_ratio):
    """Class of a confirmed rejection burst of a changing reading: JUMP or NOISE."""
    n = 0
    total = 0.0
    n_pos = 0
    for i in range(filled):
        if ring_rej[i] != 0:
            n += 1
            total += ring_y[i]
            if ring_y[i] > 0.0:
                n_pos += 1
    mean = total / n
    var = 0.0
    for i in range(filled):
        if ring_rej[i] != 0:
            var += (ring_y[i] - mean) ** 2
    spread = np.sqrt(var / n)
    if (n_pos == 0 or n_pos == n) and spread < jump_ratio * abs(mean):
        return _F_JUMP
    return _F_NOISE


@njit(cache=True)
def _on_primary(t_s, z, y, s, p, sf, si, ring_y, ring_rej, log_f, log_i, cursor):
    """One finite primary sample: fault tests, recovery, gate. True = update the filter."""
    si[_I_N_PRIMARY] += 1
    nis = y * y / s
    sf[_S_LAST_NIS] = nis
    sf[_S_T_LAST_VALID] = t_s
    sf[_S_Z_LAST] = z
    sf[_S_T_Z_LAST] = t_s

    # Constant-run bookkeeping for the stuck test (raw readings against the gyro integral).
    if np.isnan(sf[_S_RUN_ANCHOR]) or abs(z - sf[_S_RUN_ANCHOR]) > p[_P_STUCK_TOL]:
        sf[_S_RUN_ANCHOR] = z
        sf[_S_RUN_T0] = t_s
        sf[_S_RUN_GYRO_INT0] = sf[_S_GYRO_INT]
        sf[_S_RUN_BIAS0] = sf[_S_X + 2]
        si[_I_RUN_COUNT] = 1
    else:
        si[_I_RUN_COUNT] += 1
    run_s = t_s - sf[_S_RUN_T0]
    motion = 0.0
    t_gyro = sf[_S_T_GYRO_INT]
    if not np.isnan(t_gyro) and t_gyro > sf[_S_RUN_T0]:
        motion = (sf[_S_GYRO_INT] - sf[_S_RUN_GYRO_INT0]) - sf[_S_RUN_BIAS0] * (
            t_gyro - sf[_S_RUN_T0]
        )
    stuck = run_s >= p[_P_STUCK_MIN_S] and abs(motion) >= p[_P_STUCK_MOTION]

    status = si[_I_STATUS]
    trusted = status == _OK or status == _SUSPECT
    gated_in = nis <= p[_P_GATE]
    if trusted and not gated_in:
        si[_I_N_PRIMARY_REJECTED] += 1
    n_ring = ring_y.size
    pos = si[_I_RING_POS]
    ring_y[pos] = y
    ring_rej[pos] = 0 if gated_in else 1
    si[_I_RING_POS] = (pos + 1) % n_ring
    filled = min(si[_I_RING_FILLED] + 1, n_ring)
    si[_I_RING_FILLED] = filled
    n_rejected = 0
    for i in range(filled):
        n_rejected += ring_rej[i]
    burst = n_rejected >= p[_P_REJECT_COUNT]
    # Several identical readings in a row are rare with 0.05 deg noise on a 0.022 deg LSB;
    # if one of the innovation tests fires during such a run, the sensor is called STUCK.
    constant = si[_I_RUN_COUNT] >= p[_P_REJECT_COUNT]

    if not trusted:
        _primary_recovery(t_s, z, nis, stuck or burst, p, sf, si, ring_rej, log_f, log_i, cursor)
        return False

    if stuck:
        _declare_fault(t_s, _F_STUCK, p, sf, si, ring_rej, log_f, log_i, cursor)
        return False
    if burst:
        fault = _classify_burst(ring_y, ring_rej, filled, p[_P_JUMP_RATIO])
        if constant:
            fault = _F_STUCK
        _declare_fault(t_s, fault, p, sf, si, ring_rej, log_f, log_i, cursor)
        return False

    # Two-sided CUSUM of the normalised innovation, clipped at the gate so that one outlier
    # moves it by a bounded amount (drift test, section 3.5).
    limit = np.sqrt(p[_P_GATE])
    nu = min(max(y / np.sqrt(s), -limit), limit)
    g_pos = max(0.0, sf[_S_CUSUM_POS] + nu - p[_P_CUSUM_K])
    g_neg = max(0.0, sf[_S_CUSUM_NEG] - nu - p[_P_CUSUM_K])
    sf[_S_CUSUM_POS] = g_pos
    sf[_S_CUSUM_NEG] = g_neg
    if g_pos > p[_P_CUSUM_H] or g_neg > p[_P_CUSUM_H]:
        fault = _F_STUCK if constant else _F_DRIFT
        _declare_fault(t_s, fault, p, sf, si, ring_rej, log_f, log_i, cursor)
        return False

    # Capped NIS over non-overlapping windows (raised-noise test).
    sf[_S_NISWIN_SUM] += min(nis, p[_P_GATE])
    si[_I_NISWIN_N] += 1
    if si[_I_NISWIN_N] >= p[_P_NISWIN_N]:
        exceeded = sf[_S_NISWIN_SUM] > p[_P_NISWIN_THRESHOLD]
        sf[_S_NISWIN_SUM] = 0.0
        si[_I_NISWIN_N] = 0
        if exceeded:
            fault = _F_STUCK if constant else _F_NOISE
            _declare_fault(t_s, fault, p, sf, si, ring_rej, log_f, log_i, cursor)
            return False

    si[_I_STATUS] = _SUSPECT if n_rejected > 0 else _OK
    return gated_in


@njit(cache=True)
def _chi2_upper(dof, z):
    """Wilson-Hilferty approximation of the chi-square quantile at normal quantile z."""
    c = 2.0 / (9.0 * dof)
    return dof * (1.0 - c + z * np.sqrt(c)) ** 3


@njit(cache=True)
def _start_dwell(t_s, z, sf, si):
    sf[_S_DWELL_T0] = t_s
    si[_I_ALIGN_OK] = 0  # the alignment check must pass within the consistent stretch
    sf[_S_REC_SUM] = 0.0
    si[_I_REC_N] = 0
    sf[_S_REC_Z0] = z
    sf[_S_REC_G0] = sf[_S_GYRO_INT]
    sf[_S_REC_GVAR0] = sf[_S_GYRO_INT_VAR]
    sf[_S_REC_B0] = sf[_S_X + 2]
    sf[_S_REC_PBB0] = sf[_S_P + 8]
    sf[_S_REC_TG0] = sf[_S_T_GYRO_INT]
    sf[_S_REC_T0_LAG] = sf[_S_T_GYRO_INT] - t_s


@njit(cache=True)
def _increment_consistent(t_s, z, p, sf):
    """Primary increment over the dwell against the bias-corrected gyro-difference integral.

    Unlike the NIS against the fused estimate, this does not lose sensitivity while the fused
    angle is uncertain in fallback: a primary still drifting at 0.1 deg/s is 0.5 deg off after
    5 s, against a few hundredths of a degree of gyro-integration noise.
    """
    t_g = sf[_S_T_GYRO_INT]
    if np.isnan(t_g) or np.isnan(sf[_S_REC_TG0]):
        return True
    span = t_g - sf[_S_REC_TG0]
    gyro_increment = (sf[_S_GYRO_INT] - sf[_S_REC_G0]) - sf[_S_REC_B0] * span
    # The integral and the readings end at slightly different instants: bridge with the rate.
    bridge = sf[_S_X + 1] * ((t_g - t_s) - sf[_S_REC_T0_LAG])
    mismatch = (z - sf[_S_REC_Z0]) - gyro_increment + bridge
    var = (
        2.0 * p[_P_R_PRIMARY]
        + (sf[_S_GYRO_INT_VAR] - sf[_S_REC_GVAR0])
        + sf[_S_REC_PBB0] * span * span
    )
    return abs(mismatch) <= p[_P_RECOVERY_INCREMENT_K] * np.sqrt(var)


@njit(cache=True)
def _primary_recovery(t_s, z, nis, inconsistent, p, sf, si, ring_rej, log_f, log_i, cursor):
    """While FAILED / RECOVERING: re-admit the primary after a consistent dwell (section 3.5).

    A dwell is broken by a rejection burst, a stuck run, a reading that has not changed since
    the fault, or a primary increment that disagrees with the gyro-difference integral; at its
    end the capped NIS sum over the dwell must lie below the chi-square quantile, and after a
    JUMP or DRIFT an alignment check must have passed during the dwell.
    """
    changed = sf[_S_RUN_T0] > sf[_S_T_FAULT]
    if inconsistent or not changed:
        sf[_S_DWELL_T0] = np.nan
        si[_I_STATUS] = _FAILED
        return
    if np.isnan(sf[_S_DWELL_T0]):
        _start_dwell(t_s, z, sf, si)
        si[_I_STATUS] = _RECOVERING
    if not _increment_consistent(t_s, z, p, sf):
        _start_dwell(t_s, z, sf, si)
        return
    sf[_S_REC_SUM] += min(nis, p[_P_GATE])
    si[_I_REC_N] += 1
    if t_s - sf[_S_DWELL_T0] < p[_P_RECOVERY_DWELL]:
        return
    if sf[_S_REC_SUM] > _chi2_upper(si[_I_REC_N], p[_P_RECOVERY_Z]):
        _start_dwell(t_s, z, sf, si)  # noisy dwell: start a new one
        return
    fault = si[_I_FAULT]
    needs_alignment = fault == _F_JUMP or fault == _F_DRIFT
    if si[_I_ALIGN_OK] != 0 or not needs_alignment:
        _recover(t_s, sf, si, ring_rej, log_f, log_i, cursor)


@njit(cache=True)
def _emit(t_s, p, sf, si, out_f, out_i, cursor):
    """Write one output row at the grid time t_s from the filter's current state."""
    n = cursor[0]
    out_f[n, 0] = t_s
    out_f[n, 1] = sf[_S_X]
    out_f[n, 2] = np.sqrt(sf[_S_P])
    out_f[n, 3] = sf[_S_X + 1]
    out_f[n, 4] = np.sqrt(sf[_S_P + 4])
    out_f[n, 5] = sf[_S_X + 2]
    out_f[n, 6] = np.sqrt(sf[_S_P + 8])
    out_f[n, 7] = sf[_S_LAST_NIS]
    out_f[n, 8] = t_s - sf[_S_T_ALIGN_ACCEPTED]  # NaN until the first alignment event
    for j in range(9):
        out_f[n, _OUT_COV + j] = sf[_S_P + j]
    status = si[_I_STATUS]
    sources = 0
    primary_fresh = t_s - sf[_S_T_LAST_VALID] <= p[_P_DROPOUT_TIMEOUT]
    if (status == _OK or status == _SUSPECT) and primary_fresh:
        sources |= _SRC_PRIMARY
    if not np.isnan(sf[_S_T_GYRO_ACCEPTED]) and t_s - sf[_S_T_GYRO_ACCEPTED] <= p[_P_GYRO_TIMEOUT]:
        sources |= _SRC_GYRO
    if si[_I_ALIGN_IN_INTERVAL] != 0:
        sources |= _SRC_ALIGNMENT
    out_i[n, 0] = sources
    out_i[n, 1] = status
    out_i[n, 2] = si[_I_FAULT]
    sf[_S_LAST_NIS] = np.nan
    si[_I_ALIGN_IN_INTERVAL] = 0
    cursor[0] = n + 1


@njit(cache=True)
def _run_events_compiled(
    ev_t, ev_kind, ev_z, p, sf, si, ring_y, ring_rej, out_f, out_i, log_f, log_i, cursor
):
    """Process a merged, time-ordered batch of events (the compiled fast path).

    Parameters
    ----------
    ev_t : ndarray, shape (n,)
        Event times, s, non-decreasing.
    ev_kind : ndarray of int64, shape (n,)
        ``EV_GYRO``, ``EV_ALIGNMENT``, ``EV_PRIMARY`` or ``EV_OUTPUT``.
    ev_z : ndarray, shape (n,)
        omega1 - omega2 (rad/s) for gyro events, the reading (rad) for primary events,
        ignored otherwise.
    p, sf, si, ring_y, ring_rej : ndarray
        Parameters and state (modified in place).
    out_f, out_i, log_f, log_i, cursor : ndarray
        Output rows, fault-event log and their fill counters (modified in place).
    """
    x = sf[_S_X : _S_X + 3]
    P = sf[_S_P : _S_P + 9].reshape((3, 3))
    q_acc = p[_P_Q_ACC]
    q_b = p[_P_Q_B]
    r_p, tau_p = p[_P_R_PRIMARY], p[_P_TAU_PRIMARY]
    r_g = p[_P_R_GYRO]
    r_a, tau_a = p[_P_R_ALIGN], p[_P_TAU_ALIGN]
    for i in range(ev_t.size):
        t_s = ev_t[i]
        kind = ev_kind[i]
        z = ev_z[i]
        _kf_predict(x, P, _event_dt(t_s, sf), q_acc, q_b)
        _begin_event(t_s, p, sf, si, ring_rej, log_f, log_i, cursor)
        if kind == EV_GYRO:
            if np.isfinite(z):
                y, s = _kf_innovation(x, P, 0.0, 1.0, 1.0, r_g, z)
                if _on_gyro(t_s, z, y, s, p, sf, si):
                    _kf_update(x, P, 0.0, 1.0, 1.0, r_g, z)
            else:
                si[_I_N_GYRO_INVALID] += 1
        elif kind == EV_PRIMARY:
            if np.isfinite(z):
                y, s = _kf_innovation(x, P, 1.0, -tau_p, 0.0, r_p, z)
                if _on_primary(t_s, z, y, s, p, sf, si, ring_y, ring_rej, log_f, log_i, cursor):
                    _kf_update(x, P, 1.0, -tau_p, 0.0, r_p, z)
            else:
                si[_I_N_PRIMARY_INVALID] += 1
        elif kind == EV_ALIGNMENT:
            y, s = _kf_innovation(x, P, 1.0, -tau_a, 0.0, r_a, 0.0)
            if _on_alignment(t_s, y, s, p, sf, si, ring_rej, log_f, log_i, cursor) > 0:
                _kf_update(x, P, 1.0, -tau_a, 0.0, r_a, 0.0)
        else:
            _emit(t_s, p, sf, si, out_f, out_i, cursor)


def _run_events_filterpy(
    ev_t, ev_kind, ev_z, p, sf, si, ring_y, ring_rej, out_f, out_i, log_f, log_i, cursor
):
    """The same pass as :func:`_run_events_compiled` with filterpy 2.0.0 doing the filtering.

    This is the reference implementation (about 40 us per event): predict with explicit F and
    Q (``Q_continuous_white_noise``), innovation and S computed before the update for the gate
    (filterpy has none, section 3.4), ``update`` with a (1, 1) column-vector z and explicit H, R
    (section 3.8). ``log_likelihood`` / ``mahalanobis`` are never touched.
    """
    kf = KalmanFilter(dim_x=3, dim_z=1)
    kf.x = sf[_S_X : _S_X + 3].reshape(3, 1).copy()
    kf.P = sf[_S_P : _S_P + 9].reshape(3, 3).copy()
    q_acc, q_b = p[_P_Q_ACC], p[_P_Q_B]
    h_primary = np.array([[1.0, -p[_P_TAU_PRIMARY], 0.0]])
    h_gyro = np.array([[0.0, 1.0, 1.0]])
    h_align = np.array([[1.0, -p[_P_TAU_ALIGN], 0.0]])
    r_p, r_g, r_a = p[_P_R_PRIMARY], p[_P_R_GYRO], p[_P_R_ALIGN]

    def sync():
        sf[_S_X : _S_X + 3] = kf.x[:, 0]
        sf[_S_P : _S_P + 9] = kf.P.ravel()

    def pull():
        # A fault declaration may re-open P's angle variance (``_declare_fault``).
        kf.P = sf[_S_P : _S_P + 9].reshape(3, 3).copy()

    def innovation(h, r, z):
        y = z - (h @ kf.x).item()
        s = (h @ kf.P @ h.T).item() + r
        return y, s

    for i in range(ev_t.size):
        t_s = float(ev_t[i])
        kind = int(ev_kind[i])
        z = float(ev_z[i])
        dt_s = float(_event_dt(t_s, sf))
        f_mat = np.array([[1.0, dt_s, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        q_mat = np.zeros((3, 3))
        q_mat[:2, :2] = Q_continuous_white_noise(2, dt_s, q_acc)
        q_mat[2, 2] = q_b * dt_s
        kf.predict(F=f_mat, Q=q_mat)
        sync()
        _begin_event(t_s, p, sf, si, ring_rej, log_f, log_i, cursor)
        pull()
        if kind == EV_GYRO:
            if math.isfinite(z):
                y, s = innovation(h_gyro, r_g, z)
                if _on_gyro(t_s, z, y, s, p, sf, si):
                    kf.update(np.array([[z]]), R=r_g, H=h_gyro)
                    sync()
            else:
                si[_I_N_GYRO_INVALID] += 1
        elif kind == EV_PRIMARY:
            if math.isfinite(z):
                y, s = innovation(h_primary, r_p, z)
                use = _on_primary(t_s, z, y, s, p, sf, si, ring_y, ring_rej, log_f, log_i, cursor)
                pull()
                if use:
                    kf.update(np.array([[z]]), R=r_p, H=h_primary)
                    sync()
            else:
                si[_I_N_PRIMARY_INVALID] += 1
        elif kind == EV_ALIGNMENT:
            y, s = innovation(h_align, r_a, 0.0)
            mode = _on_alignment(t_s, y, s, p, sf, si, ring_rej, log_f, log_i, cursor)
            pull()
            if mode > 0:
                kf.update(np.array([[0.0]]), R=r_a, H=h_align)
                sync()
        else:
            _emit(t_s, p, sf, si, out_f, out_i, cursor)


_BACKENDS = {"compiled": _run_events_compiled, "filterpy": _run_events_filterpy}


# ---------------------------------------------------------------------------------------------
# Streaming wrapper.


@dataclass(frozen=True, slots=True)
class FusionOutput:
    """Output of :meth:`AngleFusion.process`: rows on the output grid plus fault events.

    Attributes
    ----------
    t_s : ndarray, shape (n,)
        Grid times k * output_period_s, s.
    angle_rad, angle_sigma_rad : ndarray, shape (n,)
        Fused articulation angle and its standard deviation, rad.
    rate_radps, rate_sigma_radps : ndarray, shape (n,)
        Articulation rate and its standard deviation, rad/s.
    bias_radps, bias_sigma_radps : ndarray, shape (n,)
        Bias of omega1 - omega2 and its standard deviation, rad/s.
    nis : ndarray, shape (n,)
        NIS of the last primary sample in the interval (t_{k-1}, t_k] (NaN if none),
        dimensionless; computed for rejected samples and while FAILED as well.
    time_since_alignment_s : ndarray, shape (n,)
        Time since the last applied alignment event, s (NaN before the first).
    sources : ndarray of int, shape (n,)
        Bitmask of :class:`~articulation.signal.angle_faults.Source`.
    status : ndarray of int, shape (n,)
        :class:`~articulation.signal.angle_faults.PrimaryStatus`.
    fault : ndarray of int, shape (n,)
        :class:`~articulation.signal.angle_faults.PrimaryFault` while FAILED / RECOVERING.
    covariance : ndarray, shape (n, 3, 3)
        State covariance P of [gamma, gamma_dot, b] (rad^2, rad^2/s, rad^2/s^2 blocks), e.g.
        for NEES or for bounds on combinations of the states.
    event_t_s : ndarray, shape (m,)
        Times at which a fault was detected or a recovery decided, s.
    event_kind : ndarray of int, shape (m,)
        :class:`~articulation.signal.angle_faults.FaultEventKind`.
    event_fault : ndarray of int, shape (m,)
        :class:`~articulation.signal.angle_faults.PrimaryFault` of each event.
    """

    t_s: np.ndarray
    angle_rad: np.ndarray
    angle_sigma_rad: np.ndarray
    rate_radps: np.ndarray
    rate_sigma_radps: np.ndarray
    bias_radps: np.ndarray
    bias_sigma_radps: np.ndarray
    nis: np.ndarray
    time_since_alignment_s: np.ndarray
    sources: np.ndarray
    status: np.ndarray
    fault: np.ndarray
    covariance: np.ndarray
    event_t_s: np.ndarray
    event_kind: np.ndarray
    event_fault: np.ndarray

    def __len__(self) -> int:
        return int(self.t_s.size)

    @classmethod
    def concatenate(cls, outputs) -> "FusionOutput":
        """Join consecutive outputs (e.g. of many ``process`` calls) into one.

        Parameters
        ----------
        outputs : iterable of FusionOutput
            In processing order.
        """
        outputs = list(outputs)
        if not outputs:
            return _empty_output()
        return cls(
            **{f.name: np.concatenate([getattr(o, f.name) for o in outputs]) for f in fields(cls)}
        )


def _empty_output() -> FusionOutput:
    return _make_output(
        np.empty((0, _N_OUT_FLOAT)),
        np.empty((0, len(_OUT_INT_COLUMNS)), dtype=np.int64),
        np.empty(0),
        np.empty((0, 2), dtype=np.int64),
    )


def _make_output(out_f, out_i, log_f, log_i) -> FusionOutput:
    columns = {name: out_f[:, j].copy() for j, name in enumerate(_OUT_FLOAT_COLUMNS)}
    columns.update({name: out_i[:, j].copy() for j, name in enumerate(_OUT_INT_COLUMNS)})
    return FusionOutput(
        **columns,
        covariance=out_f[:, _OUT_COV:].reshape(-1, 3, 3).copy(),
        event_t_s=log_f.copy(),
        event_kind=log_i[:, 0].copy(),
        event_fault=log_i[:, 1].copy(),
    )


_BATCH_KEYS = frozenset(
    {"angle_t_s", "angle_rad", "gyro_t_s", "omega1_radps", "omega2_radps", "alignment_t_s"}
)


def _as_1d(batch, key, dtype=float) -> np.ndarray:
    value = np.asarray(batch[key], dtype=dtype)
    if value.ndim != 1:
        raise DimensionError(f"batch[{key!r}] must be 1-D, had shape {value.shape}")
    return value


def _check_times(t_s: np.ndarray, key: str) -> None:
    if not np.all(np.isfinite(t_s)):
        raise DataError(f"batch[{key!r}] must be finite timestamps")
    if t_s.size > 1 and np.any(np.diff(t_s) < 0.0):
        raise DataError(f"batch[{key!r}] must be non-decreasing")


def batch_events(batch: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate one input batch and flatten it into (time, kind, value) events.

    Parameters
    ----------
    batch : dict
        Any of: ``angle_t_s`` (n_a,) s and ``angle_rad`` (n_a,) rad, the primary sensor (NaN =
        invalid frame); ``gyro_t_s`` (n_g,) s with ``omega1_radps`` and ``omega2_radps``
        (n_g,) rad/s, the two units' yaw rates; ``alignment_t_s`` (n_e,) s, alignment-event
        times; ``t_end_s`` (scalar, s), optional promise that every channel is complete up to
        and including this time. Each channel's timestamps must be finite and non-decreasing.

    Returns
    -------
    t_s : ndarray, shape (n,)
        Event times, s, channel by channel (not merged).
    kind : ndarray of int64, shape (n,)
        Event kinds (``EV_*``).
    z : ndarray, shape (n,)
        The reading (rad), omega1 - omega2 (rad/s, eq 6) or 0 for alignment events.
    """
    if not isinstance(batch, dict):
        raise DataError(f"batch must be a dict of arrays, was {type(batch).__name__}")
    unknown = set(batch) - _BATCH_KEYS - {"t_end_s"}
    if unknown:
        raise DataError(f"batch has unknown keys {sorted(unknown)}; known: {sorted(_BATCH_KEYS)}")
    parts_t, parts_kind, parts_z = [], [], []
    if "angle_t_s" in batch or "angle_rad" in batch:
        if not ("angle_t_s" in batch and "angle_rad" in batch):
            raise DataError("batch needs both 'angle_t_s' and 'angle_rad'")
        t_a, z_a = _as_1d(batch, "angle_t_s"), _as_1d(batch, "angle_rad")
        if t_a.shape != z_a.shape:
            raise DimensionError(
                f"angle_t_s and angle_rad must have one length, were {t_a.size} and {z_a.size}"
            )
        _check_times(t_a, "angle_t_s")
        parts_t.append(t_a)
        parts_kind.append(np.full(t_a.size, EV_PRIMARY, dtype=np.int64))
        parts_z.append(z_a)
    gyro_keys = ("gyro_t_s", "omega1_radps", "omega2_radps")
    if any(k in batch for k in gyro_keys):
        missing = [k for k in gyro_keys if k not in batch]
        if missing:
            raise DataError(f"batch has gyro data but lacks {missing}")
        t_g = _as_1d(batch, "gyro_t_s")
        w1, w2 = _as_1d(batch, "omega1_radps"), _as_1d(batch, "omega2_radps")
        if not (t_g.shape == w1.shape == w2.shape):
            raise DimensionError(
                "gyro_t_s, omega1_radps and omega2_radps must have one length, were "
                f"{t_g.size}, {w1.size}, {w2.size}"
            )
        _check_times(t_g, "gyro_t_s")
        parts_t.append(t_g)
        parts_kind.append(np.full(t_g.size, EV_GYRO, dtype=np.int64))
        parts_z.append(w1 - w2)  # articulation rate (paper eq 6), plus the bias difference
    if "alignment_t_s" in batch:
        t_e = _as_1d(batch, "alignment_t_s")
        _check_times(t_e, "alignment_t_s")
        parts_t.append(t_e)
        parts_kind.append(np.full(t_e.size, EV_ALIGNMENT, dtype=np.int64))
        parts_z.append(np.zeros(t_e.size))
    if not parts_t:
        return np.empty(0), np.empty(0, dtype=np.int64), np.empty(0)
    return np.concatenate(parts_t), np.concatenate(parts_kind), np.concatenate(parts_z)


class AngleFusion:
    """Streaming articulation-angle fusion for one vehicle (thin wrapper of the compiled pass).

    Feed batches of any length with :meth:`process`; inputs of the different channels are
    merged in time order (ties: gyro, alignment, primary, output tick) and processed only once
    they can no longer be preceded by a later-arriving sample, so the result does not depend on
    how the stream was cut into batches. Events become processable when they are at or before a
    batch's ``t_end_s``, or, without it, strictly before
    ``max(min(g, a), max(g, a) - max_stream_skew_s)`` with g, a the latest gyro and angle
    timestamps received. Samples that arrive after their time has been processed are dropped and
    counted (``counters["late_samples"]``).

    Parameters
    ----------
    params : AngleFusionParams, optional
        Noise model and detector settings (defaults: research note section 1.8 / 3).
    backend : {"compiled", "filterpy"}
        ``"compiled"`` (numba, the monitor's path) or ``"filterpy"`` (reference, ~40 us/event).
    """

    def __init__(self, params: AngleFusionParams | None = None, *, backend: str = "compiled"):
        self.params = AngleFusionParams() if params is None else params
        if not isinstance(self.params, AngleFusionParams):
            raise ParameterError(
                f"params must be an AngleFusionParams, was {type(self.params).__name__}"
            )
        if backend not in _BACKENDS:
            raise ParameterError(f"backend must be one of {sorted(_BACKENDS)}, was {backend!r}")
        self.backend = backend
        self._p = self.params.as_vector()
        self._reset()

    def _reset(self) -> None:
        prm = self.params
        self._sf = np.full(_SF_SIZE, np.nan)
        self._sf[_S_X : _S_X + 3] = 0.0
        self._sf[_S_P : _S_P + 9] = np.diag(
            [
                prm.initial_angle_sigma_rad**2,
                prm.initial_rate_sigma_radps**2,
                prm.initial_bias_sigma_radps**2,
            ]
        ).ravel()
        self._sf[_S_GYRO_INT] = 0.0
        self._sf[_S_GYRO_INT_VAR] = 0.0
        self._sf[_S_CUSUM_POS] = 0.0
        self._sf[_S_CUSUM_NEG] = 0.0
        self._sf[_S_NISWIN_SUM] = 0.0
        self._si = np.zeros(_SI_SIZE, dtype=np.int64)
        n_ring = prm.faults.reject_window
        self._ring_y = np.zeros(n_ring)
        self._ring_rej = np.zeros(n_ring, dtype=np.int64)
        self._pending_t = np.empty(0)
        self._pending_kind = np.empty(0, dtype=np.int64)
        self._pending_z = np.empty(0)
        self._last_gyro_t = math.nan
        self._last_angle_t = math.nan
        self._explicit_end_s = -math.inf
        self._done_below_s = -math.inf  # every event with t < this has been processed
        self._done_through_s = -math.inf  # every event with t <= this has been processed
        self._next_tick = -1  # index k of the next output tick; -1 until the first event
        self._late = 0

    # -- public API --------------------------------------------------------------------------

    def process(self, batch: dict) -> FusionOutput:
        """Ingest one batch and return every output row and fault event it made computable.

        Parameters
        ----------
        batch : dict
            See :func:`batch_events` for the keys, shapes and units.

        Returns
        -------
        FusionOutput
            Rows for the grid times that became processable with this batch (possibly none).
        """
        t_new, kind_new, z_new = batch_events(batch)
        if "t_end_s" in batch:
            t_end = float(batch["t_end_s"])
            if not math.isfinite(t_end):
                raise DataError(f"batch['t_end_s'] must be finite, was {t_end!r}")
            self._explicit_end_s = max(self._explicit_end_s, t_end)
        late = (t_new < self._done_below_s) | (t_new <= self._done_through_s)
        if np.any(late):
            self._late += int(np.count_nonzero(late))
            t_new, kind_new, z_new = t_new[~late], kind_new[~late], z_new[~late]
        for kind, attr in ((EV_GYRO, "_last_gyro_t"), (EV_PRIMARY, "_last_angle_t")):
            sel = t_new[kind_new == kind]
            if sel.size:
                prev = getattr(self, attr)
                setattr(self, attr, float(sel.max()) if math.isnan(prev) else max(prev, sel.max()))
        return self._advance(
            np.concatenate([self._pending_t, t_new]),
            np.concatenate([self._pending_kind, kind_new]),
            np.concatenate([self._pending_z, z_new]),
            self._implicit_horizon(),
            self._explicit_end_s,
        )

    def flush(self) -> FusionOutput:
        """Process everything buffered, as if all channels were complete up to the last sample.

        Returns
        -------
        FusionOutput
            Rows up to the latest buffered event time.
        """
        if self._pending_t.size == 0:
            return _empty_output()
        return self.process({"t_end_s": float(self._pending_t.max())})

    @property
    def counters(self) -> dict:
        """Sample, rejection and fault counts since the start (plain ints)."""
        out = {name: int(self._si[i]) for name, i in _COUNTER_NAMES.items()}
        out["late_samples"] = self._late
        out["pending_events"] = int(self._pending_t.size)
        return out

    @property
    def diagnostics(self) -> dict:
        """Per-sensor diagnostics for the service (research note section 3.5, last list).

        Returns
        -------
        dict
            ``status`` and ``fault`` (int codes of the primary), ``last_alignment_residual_rad``
            (primary reading minus zero at the last alignment check, rad; NaN if none),
            ``last_fault_t_s`` (s; NaN if none), ``cusum_pos`` / ``cusum_neg`` (drift-test
            statistics, dimensionless).
        """
        return {
            "status": int(self._si[_I_STATUS]),
            "fault": int(self._si[_I_FAULT]),
            "last_alignment_residual_rad": float(self._sf[_S_ALIGN_RESIDUAL]),
            "last_fault_t_s": float(self._sf[_S_T_FAULT]),
            "cusum_pos": float(self._sf[_S_CUSUM_POS]),
            "cusum_neg": float(self._sf[_S_CUSUM_NEG]),
        }

    def state_dict(self) -> dict:
        """Whole state as plain Python scalars and numpy arrays (no pickled objects).

        Returns
        -------
        dict
            Restorable with :meth:`load_state_dict` or :meth:`from_state_dict`.
        """
        return {
            "version": 1,
            "params_vector": self._p.copy(),
            "filter_state": self._sf.copy(),
            "int_state": self._si.copy(),
            "ring_innovation": self._ring_y.copy(),
            "ring_rejected": self._ring_rej.copy(),
            "pending_t_s": self._pending_t.copy(),
            "pending_kind": self._pending_kind.copy(),
            "pending_value": self._pending_z.copy(),
            "last_gyro_t_s": float(self._last_gyro_t),
            "last_angle_t_s": float(self._last_angle_t),
            "explicit_end_s": float(self._explicit_end_s),
            "done_below_s": float(self._done_below_s),
            "done_through_s": float(self._done_through_s),
            "next_tick": int(self._next_tick),
            "late_samples": int(self._late),
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore a state produced by :meth:`state_dict` (with the same parameters).

        Parameters
        ----------
        state : dict
            As returned by :meth:`state_dict`.
        """
        try:
            if state["version"] != 1:
                raise ConfigError(f"unsupported state version {state['version']!r}")
            params_vector = np.asarray(state["params_vector"], dtype=float)
            if params_vector.shape != self._p.shape or not np.array_equal(params_vector, self._p):
                raise ConfigError("state was saved with different AngleFusionParams")
            arrays = {
                "filter_state": (_SF_SIZE, float),
                "int_state": (_SI_SIZE, np.int64),
                "ring_innovation": (self._ring_y.size, float),
                "ring_rejected": (self._ring_rej.size, np.int64),
            }
            loaded = {}
            for key, (size, dtype) in arrays.items():
                value = np.array(state[key], dtype=dtype)
                if value.shape != (size,):
                    raise DimensionError(f"state[{key!r}] must have shape ({size},)")
                loaded[key] = value
            pending = [
                np.array(state["pending_t_s"], dtype=float),
                np.array(state["pending_kind"], dtype=np.int64),
                np.array(state["pending_value"], dtype=float),
            ]
            same_shape = pending[0].shape == pending[1].shape == pending[2].shape
            if not (pending[0].ndim == 1 and same_shape):
                raise DimensionError("state's pending arrays must be 1-D of one length")
            scalars = {
                key: float(state[key])
                for key in (
                    "last_gyro_t_s",
                    "last_angle_t_s",
                    "explicit_end_s",
                    "done_below_s",
                    "done_through_s",
                )
            }
            next_tick, late = int(state["next_tick"]), int(state["late_samples"])
        except KeyError as err:
            raise ConfigError(f"state lacks the entry {err.args[0]!r}") from None
        self._sf = loaded["filter_state"]
        self._si = loaded["int_state"]
        self._ring_y = loaded["ring_innovation"]
        self._ring_rej = loaded["ring_rejected"]
        self._pending_t, self._pending_kind, self._pending_z = pending
        self._last_gyro_t = scalars["last_gyro_t_s"]
        self._last_angle_t = scalars["last_angle_t_s"]
        self._explicit_end_s = scalars["explicit_end_s"]
        self._done_below_s = scalars["done_below_s"]
        self._done_through_s = scalars["done_through_s"]
        self._next_tick = next_tick
        self._late = late

    @classmethod
    def from_state_dict(
        cls, state: dict, params: AngleFusionParams | None = None, *, backend: str = "compiled"
    ) -> "AngleFusion":
        """Build a fusion object and restore ``state`` into it.

        Parameters
        ----------
        state : dict
            As returned by :meth:`state_dict`.
        params : AngleFusionParams, optional
            Must equal the parameters the state was saved with (checked).
        backend : {"compiled", "filterpy"}
        """
        obj = cls(params, backend=backend)
        obj.load_state_dict(state)
        return obj

    # -- internals ---------------------------------------------------------------------------

    def _implicit_horizon(self) -> float:
        g, a = self._last_gyro_t, self._last_angle_t
        skew = self.params.max_stream_skew_s
        if math.isnan(g) and math.isnan(a):
            return -math.inf
        if math.isnan(g) or math.isnan(a):
            return (a if math.isnan(g) else g) - skew
        return max(min(g, a), max(g, a) - skew)

    def _advance(self, t_all, kind_all, z_all, below_s, through_s) -> FusionOutput:
        ready = (t_all < below_s) | (t_all <= through_s)
        t_ev, kind_ev, z_ev = t_all[ready], kind_all[ready], z_all[ready]
        self._pending_t, self._pending_kind, self._pending_z = (
            t_all[~ready],
            kind_all[~ready],
            z_all[~ready],
        )
        period = self.params.output_period_s
        if self._next_tick < 0 and t_ev.size:
            self._next_tick = math.ceil(float(t_ev.min()) / period)
        ticks = np.empty(0)
        limit = max(below_s, through_s)
        if self._next_tick >= 0 and math.isfinite(limit):
            k_stop = max(self._next_tick, math.ceil(limit / period) + 1)
            k = np.arange(self._next_tick, k_stop, dtype=np.int64)
            tick_t = k * period
            keep = (tick_t < below_s) | (tick_t <= through_s)
            ticks = tick_t[keep]
            if ticks.size:
                self._next_tick = int(k[keep][-1]) + 1
        self._done_below_s = max(self._done_below_s, below_s)
        self._done_through_s = max(self._done_through_s, through_s)
        if t_ev.size == 0 and ticks.size == 0:
            return _empty_output()
        t_ev = np.concatenate([t_ev, ticks])
        kind_ev = np.concatenate([kind_ev, np.full(ticks.size, EV_OUTPUT, dtype=np.int64)])
        z_ev = np.concatenate([z_ev, np.zeros(ticks.size)])
        order = np.lexsort((np.arange(t_ev.size), kind_ev, t_ev))
        t_ev, kind_ev, z_ev = t_ev[order], kind_ev[order], z_ev[order]

        out_f = np.empty((ticks.size, _N_OUT_FLOAT))
        out_i = np.empty((ticks.size, len(_OUT_INT_COLUMNS)), dtype=np.int64)
        n_log_max = 2 * t_ev.size + 2
        log_f = np.empty(n_log_max)
        log_i = np.empty((n_log_max, 2), dtype=np.int64)
        cursor = np.zeros(2, dtype=np.int64)
        _BACKENDS[self.backend](
            np.ascontiguousarray(t_ev),
            np.ascontiguousarray(kind_ev),
            np.ascontiguousarray(z_ev),
            self._p,
            self._sf,
            self._si,
            self._ring_y,
            self._ring_rej,
            out_f,
            out_i,
            log_f,
            log_i,
            cursor,
        )
        n_out, n_log = int(cursor[0]), int(cursor[1])
        return _make_output(out_f[:n_out], out_i[:n_out], log_f[:n_log], log_i[:n_log])
