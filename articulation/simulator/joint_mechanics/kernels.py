"""Compiled integration (sequential recursion): the members' RK4 kernels.

Fixed-step classical RK4, the load interpolated linearly inside a step, clearance and
stiffness held at the step's start value (package docstring). :func:`_integrate_1d` and
:func:`_integrate_2d` run one member with play: dead-zone spring, contact damping, contact
state and impacts (a step that closes the gap). :func:`_integrate_linear` runs several
linear members (no gap, constant stiffness) side by side with their own statements, so their
numbers are the same bit for bit.

Every compiled function of the integration lives in this one file and none reads a
module-level constant: numba's on-disk cache notices only edits of the file of a compiled
function, not of the files its callees or its globals come from.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Scalar kernels: small per-axis arrays would cost reference counting on every call, so the
# one-axis and the two-axis members get their own loops with the state in scalars.


@njit(cache=True)
def _accel_1d(x, v, f, k, c, half, gap_frac, inv_m):
    """Acceleration and contact state of a one-axis member (dead-zone spring, contact damping)."""
    if x >= half:
        return (f - c * v - k * (x - half)) * inv_m, True
    if x <= -half:
        return (f - c * v - k * (x + half)) * inv_m, True
    return (f - gap_frac * c * v) * inv_m, False


@njit(cache=True)
def _accel_2d(x, y, vx, vy, fx, fy, kx, ky, cx, cy, half, gap_frac, inv_m):
    """Acceleration and contact state of a two-axis member with a radial gap.

    The spring force is the gradient of V = ½ eᵀKe, e = (1 − s)·r, s = half/|r|:
    F_s = (1 − s)·K e + s·r̂·(r̂ · K e).
    """
    rho2 = x * x + y * y
    if rho2 >= half * half:
        if rho2 > 0.0:
            # with q = 1 − s and t = (kx x² + ky y²)/ρ²: F_s = q·(q·K + s·t)·r
            inv_rho = 1.0 / math.sqrt(rho2)
            s = half * inv_rho
            q = 1.0 - s
            st = s * (kx * x * x + ky * y * y) * inv_rho * inv_rho
            fsx = q * (q * kx + st) * x
            fsy = q * (q * ky + st) * y
        else:
            fsx = 0.0
            fsy = 0.0
        return (fx - cx * vx - fsx) * inv_m, (fy - cy * vy - fsy) * inv_m, True
    return (fx - gap_frac * cx * vx) * inv_m, (fy - gap_frac * cy * vy) * inv_m, False


@njit(cache=True)
def _integrate_1d(
    force,
    half_gap,
    kscale,
    k0,
    c,
    gap_frac,
    inv_m,
    n_sub,
    dt,
    first,
    x,
    v,
    f_prev,
    half_prev,
    kscale_prev,
    out_x,
    out_v,
    out_a,
    out_eng,
    out_imp,
):
    """RK4 for a one-axis member over samples ``first .. n-1`` (arrays of shape (n,)).

    Step j runs from the previous sample to sample j: the load is interpolated linearly, the
    clearance and stiffness are the previous sample's. Outputs at sample j use sample j's own
    load, clearance and stiffness. ``out_imp[j]`` is set when the gap closed during step j.
    """
    k = k0 * kscale_prev
    fa = f_prev
    half = half_prev
    a1, was = _accel_1d(x, v, fa, k, c, half, gap_frac, inv_m)
    h = dt / n_sub
    for j in range(first, force.shape[0]):
        df = force[j] - fa
        for i in range(n_sub):
            if i > 0:
                a1, _ = _accel_1d(x, v, fa + df * (i / n_sub), k, c, half, gap_frac, inv_m)
            fm = fa + df * ((i + 0.5) / n_sub)
            x2 = x + 0.5 * h * v
            v2 = v + 0.5 * h * a1
            a2, _ = _accel_1d(x2, v2, fm, k, c, half, gap_frac, inv_m)
            x3 = x + 0.5 * h * v2
            v3 = v + 0.5 * h * a2
            a3, _ = _accel_1d(x3, v3, fm, k, c, half, gap_frac, inv_m)
            x4 = x + h * v3
            v4 = v + h * a3
            a4, _ = _accel_1d(x4, v4, fa + df * ((i + 1.0) / n_sub), k, c, half, gap_frac, inv_m)
            x += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            now = abs(x) >= half
            if now and not was:
                out_imp[j] = True
            was = now
        if not (math.isfinite(x) and math.isfinite(v)):
            raise ValueError("non-finite member state")
        fa = force[j]
        half = half_gap[j]
        k = k0 * kscale[j]
        a1, was = _accel_1d(x, v, fa, k, c, half, gap_frac, inv_m)
        out_x[j] = x
        out_v[j] = v
        out_a[j] = a1
        out_eng[j] = was


@njit(cache=True)
def _integrate_2d(
    force,
    half_gap,
    kscale,
    kx0,
    ky0,
    cx,
    cy,
    gap_frac,
    inv_m,
    n_sub,
    dt,
    first,
    x,
    y,
    vx,
    vy,
    fx_prev,
    fy_prev,
    half_prev,
    kscale_prev,
    out_x,
    out_v,
    out_a,
    out_eng,
    out_imp,
):
    """RK4 for a two-axis member with a radial gap; as :func:`_integrate_1d`, arrays (n, 2)."""
    kx = kx0 * kscale_prev
    ky = ky0 * kscale_prev
    fax = fx_prev
    fay = fy_prev
    half = half_prev
    a1x, a1y, was = _accel_2d(x, y, vx, vy, fax, fay, kx, ky, cx, cy, half, gap_frac, inv_m)
    h = dt / n_sub
    for j in range(first, force.shape[0]):
        dfx = force[j, 0] - fax
        dfy = force[j, 1] - fay
        for i in range(n_sub):
            if i > 0:
                w = i / n_sub
                a1x, a1y, _ = _accel_2d(
                    x,
                    y,
                    vx,
                    vy,
                    fax + w * dfx,
                    fay + w * dfy,
                    kx,
                    ky,
                    cx,
                    cy,
                    half,
                    gap_frac,
                    inv_m,
                )
            wm = (i + 0.5) / n_sub
            fmx = fax + wm * dfx
            fmy = fay + wm * dfy
            x2 = x + 0.5 * h * vx
            y2 = y + 0.5 * h * vy
            v2x = vx + 0.5 * h * a1x
            v2y = vy + 0.5 * h * a1y
            a2x, a2y, _ = _accel_2d(
                x2, y2, v2x, v2y, fmx, fmy, kx, ky, cx, cy, half, gap_frac, inv_m
            )
            x3 = x + 0.5 * h * v2x
            y3 = y + 0.5 * h * v2y
            v3x = vx + 0.5 * h * a2x
            v3y = vy + 0.5 * h * a2y
            a3x, a3y, _ = _accel_2d(
                x3, y3, v3x, v3y, fmx, fmy, kx, ky, cx, cy, half, gap_frac, inv_m
            )
            x4 = x + h * v3x
            y4 = y + h * v3y
            v4x = vx + h * a3x
            v4y = vy + h * a3y
            w1 = (i + 1.0) / n_sub
            a4x, a4y, _ = _accel_2d(
                x4,
                y4,
                v4x,
                v4y,
                fax + w1 * dfx,
                fay + w1 * dfy,
                kx,
                ky,
                cx,
                cy,
                half,
                gap_frac,
                inv_m,
            )
            x += h / 6.0 * (vx + 2.0 * v2x + 2.0 * v3x + v4x)
            y += h / 6.0 * (vy + 2.0 * v2y + 2.0 * v3y + v4y)
            vx += h / 6.0 * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
            vy += h / 6.0 * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
            now = x * x + y * y >= half * half
            if now and not was:
                out_imp[j] = True
            was = now
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(vx) and math.isfinite(vy)):
            raise ValueError("non-finite member state")
        fax = force[j, 0]
        fay = force[j, 1]
        half = half_gap[j]
        kx = kx0 * kscale[j]
        ky = ky0 * kscale[j]
        a1x, a1y, was = _accel_2d(x, y, vx, vy, fax, fay, kx, ky, cx, cy, half, gap_frac, inv_m)
        out_x[j, 0] = x
        out_x[j, 1] = y
        out_v[j, 0] = vx
        out_v[j, 1] = vy
        out_a[j, 0] = a1x
        out_a[j, 1] = a1y
        out_eng[j] = was


@njit(cache=True)
def _integrate_linear(
    loads,
    load_col,
    bases,
    base_col,
    mass,
    k,
    c,
    inv_m,
    n_sub,
    dt,
    first,
    x0,
    v0,
    f_prev,
    out_x,
    out_v,
    out_a,
):
    """RK4 of several linear axes (zero gap, constant stiffness) side by side.

    Axis ``ax`` reads its load (N) from column ``load_col[ax]`` of ``loads`` and its road base
    acceleration (m/s²) from column ``base_col[ax]`` of ``bases`` (−1: none); the total force
    ``load − m·a_base`` is formed as it is used. Per axis these are the statements of
    :func:`_integrate_1d` with ``half = 0`` (``k·(x − 0) = k·x``; the two-axis spring of
    :func:`_accel_2d` is ``k_x·x, k_y·y`` then), so every number is the same. The contact state
    is always closed and no step can close a gap, so neither is tracked. Returns False if a
    state became non-finite (then it stays so to the end).
    """
    n_ax = k.shape[0]
    n = out_x.shape[0]
    h = dt / n_sub
    x = x0.copy()
    v = v0.copy()
    fa = f_prev.copy()
    df = np.empty(n_ax)
    a1 = np.empty(n_ax)
    for ax in range(n_ax):
        a1[ax] = (fa[ax] - c[ax] * v[ax] - k[ax] * x[ax]) * inv_m[ax]
    if n_sub == 1:
        _linear_single_steps(
            loads,
            load_col,
            bases,
            base_col,
            mass,
            k,
            c,
            inv_m,
            h,
            first,
            x,
            v,
            fa,
            a1,
            out_x,
            out_v,
            out_a,
        )
    else:
        for j in range(first, n):
            for ax in range(n_ax):
                f = loads[j, load_col[ax]]
                if base_col[ax] >= 0:
                    f = f - bases[j, base_col[ax]] * mass[ax]
                df[ax] = f - fa[ax]
            for i in range(n_sub):
                for ax in range(n_ax):
                    xa = x[ax]
                    va = v[ax]
                    ka = k[ax]
                    ca = c[ax]
                    ma = inv_m[ax]
                    if i > 0:
                        a1[ax] = (fa[ax] + df[ax] * (i / n_sub) - ca * va - ka * xa) * ma
                    fm = fa[ax] + df[ax] * ((i + 0.5) / n_sub)
                    x2 = xa + 0.5 * h * va
                    v2 = va + 0.5 * h * a1[ax]
                    a2 = (fm - ca * v2 - ka * x2) * ma
                    x3 = xa + 0.5 * h * v2
                    v3 = va + 0.5 * h * a2
                    a3 = (fm - ca * v3 - ka * x3) * ma
                    x4 = xa + h * v3
                    v4 = va + h * a3
                    a4 = (fa[ax] + df[ax] * ((i + 1.0) / n_sub) - ca * v4 - ka * x4) * ma
                    x[ax] = xa + h / 6.0 * (va + 2.0 * v2 + 2.0 * v3 + v4)
                    v[ax] = va + h / 6.0 * (a1[ax] + 2.0 * a2 + 2.0 * a3 + a4)
            for ax in range(n_ax):
                f = loads[j, load_col[ax]]
                if base_col[ax] >= 0:
                    f = f - bases[j, base_col[ax]] * mass[ax]
                fa[ax] = f
                a1[ax] = (f - c[ax] * v[ax] - k[ax] * x[ax]) * inv_m[ax]
                out_x[j, ax] = x[ax]
                out_v[j, ax] = v[ax]
                out_a[j, ax] = a1[ax]
    ok = True
    for ax in range(n_ax):
        ok = ok and math.isfinite(x[ax]) and math.isfinite(v[ax])
    return ok


@njit(cache=True)
def _linear_single_steps(
    loads, load_col, bases, base_col, mass, k, c, inv_m, h, first, x, v, fa, a1, out_x, out_v, out_a
):
    # _integrate_linear for one sub-step per sample (the usual case): the same statements with
    # i = 0 folded in, no branch inside the axis loop, so the axes' steps overlap
    n_ax = k.shape[0]
    fb = np.empty(n_ax)
    hh = 0.5 * h
    h6 = h / 6.0
    for j in range(first, out_x.shape[0]):
        for ax in range(n_ax):
            f = loads[j, load_col[ax]]
            if base_col[ax] >= 0:
                f = f - bases[j, base_col[ax]] * mass[ax]
            fb[ax] = f
        for ax in range(n_ax):
            xa = x[ax]
            va = v[ax]
            ka = k[ax]
            ca = c[ax]
            ma = inv_m[ax]
            f0 = fa[ax]
            df = fb[ax] - f0
            fm = f0 + df * 0.5
            x2 = xa + hh * va
            v2 = va + hh * a1[ax]
            a2 = (fm - ca * v2 - ka * x2) * ma
            x3 = xa + hh * v2
            v3 = va + hh * a2
            a3 = (fm - ca * v3 - ka * x3) * ma
            x4 = xa + h * v3
            v4 = va + h * a3
            a4 = (f0 + df * 1.0 - ca * v4 - ka * x4) * ma
            xn = xa + h6 * (va + 2.0 * v2 + 2.0 * v3 + v4)
            vn = va + h6 * (a1[ax] + 2.0 * a2 + 2.0 * a3 + a4)
            x[ax] = xn
            v[ax] = vn
            fa[ax] = fb[ax]
            a1[ax] = (fb[ax] - ca * vn - ka * xn) * ma
        for ax in range(n_ax):
            out_x[j, ax] = x[ax]
            out_v[j, ax] = v[ax]
            out_a[j, ax] = a1[ax]
