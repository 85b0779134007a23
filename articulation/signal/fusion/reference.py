"""The filterpy twin of the compiled pass: the reference the tests compare the kernel against.

The same equations (package docstring) driven through ``filterpy.kalman.KalmanFilter`` 2.0.0:
explicit F (:func:`_transition`) and Q (:func:`_process_noise`, from filterpy's
``Q_continuous_white_noise`` blocks), a column-vector z and explicit H and R per call, no
``log_likelihood`` (research note section 3.8; ``docs/estimators-fusion.md`` "filterpy 2.0.0").
The detector is not duplicated: the compiled functions of :mod:`.kernel` are called on the
same float and integer state.
"""

import math

import numpy as np
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import KalmanFilter

from articulation.signal.fusion.kernel import (
    _alignment_measurement,
    _alignment_on_terms,
    _begin_event,
    _emit,
    _event_dt,
    _gyro_regressors,
    _on_alignment,
    _on_gyro,
    _on_primary,
    _scale_held,
    _scale_unobservable,
)
from articulation.signal.fusion.slots import (
    _I_N_GYRO_INVALID,
    _I_N_PRIMARY_INVALID,
    _P_OFFSET_LENGTH,
    _P_OFFSET_VAR,
    _P_Q_B,
    _P_Q_BDOT,
    _P_Q_JERK,
    _P_Q_SCALE,
    _P_R_GYRO,
    _P_R_PRIMARY,
    _P_TAU_ALIGN,
    _P_TAU_PRIMARY,
    _S_P,
    _S_X,
    EV_ALIGNMENT,
    EV_ALIGNMENT_ON,
    EV_GYRO,
    EV_PRIMARY,
    N_X,
    X_ACCEL,
    X_ANGLE,
    X_BIAS,
    X_BIAS_RATE,
    X_OFFSET,
    X_RATE,
    X_SCALE_FRONT,
    X_SCALE_REAR,
)


def _transition(dt_s: float, phi: float) -> np.ndarray:
    """F of the process model (package docstring), shape (N_X, N_X)."""
    f_mat = np.eye(N_X)
    f_mat[X_ANGLE, X_RATE] = dt_s
    f_mat[X_ANGLE, X_ACCEL] = 0.5 * dt_s * dt_s
    f_mat[X_RATE, X_ACCEL] = dt_s
    f_mat[X_BIAS, X_BIAS_RATE] = dt_s
    f_mat[X_OFFSET, X_OFFSET] = phi
    return f_mat


def _process_noise(dt_s: float, phi: float, p: np.ndarray) -> np.ndarray:
    """Q of the process model from filterpy's continuous white-noise blocks, shape (N_X, N_X)."""
    q_mat = np.zeros((N_X, N_X))
    kin = slice(X_ANGLE, X_ACCEL + 1)
    bias = slice(X_BIAS, X_BIAS_RATE + 1)
    q_mat[kin, kin] = Q_continuous_white_noise(3, dt_s, p[_P_Q_JERK])
    q_mat[bias, bias] = Q_continuous_white_noise(2, dt_s, p[_P_Q_BDOT])
    q_mat[X_BIAS, X_BIAS] += p[_P_Q_B] * dt_s
    q_mat[X_SCALE_FRONT, X_SCALE_FRONT] = p[_P_Q_SCALE] * dt_s
    q_mat[X_SCALE_REAR, X_SCALE_REAR] = p[_P_Q_SCALE] * dt_s
    q_mat[X_OFFSET, X_OFFSET] = p[_P_OFFSET_VAR] * (1.0 - phi * phi)
    return q_mat


def _run_events_filterpy(
    ev_t, ev_kind, ev_z, ev_z2, p, sf, si, ring_y, ring_rej, out_f, out_i, log_f, log_i, cursor
):
    """The same pass as :func:`.kernel._run_events_compiled`, with filterpy 2.0.0 filtering.

    This is the reference implementation: predict with an explicit F and Q (filterpy's
    ``Q_continuous_white_noise`` blocks), innovation and S computed before the update for the
    gate (filterpy has none, section 3.4), ``update`` with a (1, 1) column-vector z and explicit
    (1, N_X) H and scalar R (section 3.8). ``log_likelihood`` / ``mahalanobis`` are never
    touched.
    """
    kf = KalmanFilter(dim_x=N_X, dim_z=1)
    kf.x = sf[_S_X : _S_X + N_X].reshape(N_X, 1).copy()
    kf.P = sf[_S_P : _S_P + N_X * N_X].reshape(N_X, N_X).copy()
    tau_p, tau_a = p[_P_TAU_PRIMARY], p[_P_TAU_ALIGN]
    h_primary = np.zeros((1, N_X))
    h_primary[0, [X_ANGLE, X_RATE, X_ACCEL, X_OFFSET]] = [1.0, -tau_p, 0.5 * tau_p * tau_p, 1.0]
    h_align = np.zeros((1, N_X))
    h_align[0, [X_ANGLE, X_RATE, X_ACCEL]] = [1.0, -tau_a, 0.5 * tau_a * tau_a]
    r_p, r_g = p[_P_R_PRIMARY], p[_P_R_GYRO]

    def sync():
        sf[_S_X : _S_X + N_X] = kf.x[:, 0]
        sf[_S_P : _S_P + N_X * N_X] = kf.P.ravel()

    def pull():
        # A fault declaration or a relock may re-open variances in P (and a STUCK verdict
        # restores states in x).
        kf.x = sf[_S_X : _S_X + N_X].reshape(N_X, 1).copy()
        kf.P = sf[_S_P : _S_P + N_X * N_X].reshape(N_X, N_X).copy()

    def update(z, r, h, consider=None):
        if consider is None:
            consider = _scale_unobservable(si)
        if not consider:
            kf.update(np.array([[z]]), R=r, H=h)
        else:
            # filterpy's update with the scale errors' gain set to zero (consider states);
            # KalmanFilter has no such option, so its steps are written out here.
            y = z - (h @ kf.x).item()
            pht = kf.P @ h.T
            gain = pht / ((h @ pht).item() + r)
            half = 0.5 * (gain[X_SCALE_FRONT, 0] - gain[X_SCALE_REAR, 0])
            gain[X_SCALE_FRONT, 0] = half
            gain[X_SCALE_REAR, 0] = -half
            kf.x = kf.x + gain * y
            i_kh = np.eye(N_X) - gain @ h
            kf.P = i_kh @ kf.P @ i_kh.T + (gain * r) @ gain.T
        sync()

    def innovation(h, r, z):
        y = z - (h @ kf.x).item()
        s = (h @ kf.P @ h.T).item() + r
        return y, s

    for i in range(ev_t.size):
        t_s = float(ev_t[i])
        kind = int(ev_kind[i])
        z = float(ev_z[i])
        dt_s = float(_event_dt(t_s, sf))
        # c's correlation over the step follows the travel predicted by the current estimate.
        phi = math.exp(-(abs(float(kf.x[X_RATE, 0])) * dt_s) / p[_P_OFFSET_LENGTH])
        kf.predict(F=_transition(dt_s, phi), Q=_process_noise(dt_s, phi, p))
        sync()
        _begin_event(t_s, p, sf, si, ring_rej, log_f, log_i, cursor)
        pull()
        if kind == EV_GYRO:
            z2 = float(ev_z2[i])
            if math.isfinite(z) and math.isfinite(z2):
                w1f, w2f = _gyro_regressors(t_s, z, z2, p, sf)
                h_gyro = np.zeros((1, N_X))
                h_gyro[0, [X_RATE, X_BIAS, X_SCALE_FRONT, X_SCALE_REAR]] = [1.0, 1.0, w1f, -w2f]
                d = z - z2
                y, s = innovation(h_gyro, r_g, d)
                corrected = (
                    d - float(kf.x[X_SCALE_FRONT, 0]) * w1f + float(kf.x[X_SCALE_REAR, 0]) * w2f
                )
                mode = _on_gyro(
                    t_s, z, z2, corrected, y, s, p, sf, si, ring_rej, log_f, log_i, cursor
                )
                pull()
                if mode > 0:
                    update(d, r_g, h_gyro, _scale_held(float(kf.x[X_RATE, 0]), p, si))
            else:
                si[_I_N_GYRO_INVALID] += 1
        elif kind == EV_PRIMARY:
            if math.isfinite(z):
                y, s = innovation(h_primary, r_p, z)
                use = _on_primary(t_s, z, y, s, p, sf, si, ring_y, ring_rej, log_f, log_i, cursor)
                pull()
                if use:
                    update(z, r_p, h_primary, _scale_held(float(kf.x[X_RATE, 0]), p, si))
            else:
                si[_I_N_PRIMARY_INVALID] += 1
        elif kind == EV_ALIGNMENT:
            z_a, r_a = _alignment_measurement(p, sf)
            y, s = innovation(h_align, r_a, z_a)
            mode = _on_alignment(t_s, z_a, r_a, y, s, p, sf, si, ring_rej, log_f, log_i, cursor)
            pull()
            if mode > 0:
                update(z_a, r_a, h_align)
        elif kind == EV_ALIGNMENT_ON:
            mode, z_on, r_on = _alignment_on_terms(t_s, p, sf, si, ring_rej, log_f, log_i, cursor)
            pull()
            if mode == 1:
                update(z_on, r_on, h_align)
        else:
            _emit(t_s, p, sf, si, out_f, out_i, cursor)
