"""The time loop of one realization in numba (SPEC 3 and 5), independent of the engine.

Implicit Newmark, average acceleration (``gamma = 1/2``, ``beta = 1/4``). Per step, with
``q~ = q + dt v + dt^2/4 a`` and ``v~ = v + dt/2 a``, the linear part gives
``a_lin = H (F - C v~ - K q~) (+ h c(t))`` and the two bit velocities ``y = P v_{n+1}`` solve
``y = y_lin + dt/2 W f(y)``, ``W = P H P^T``, by Newton (from a cubic extrapolation of the
last four solutions, with a backtracking line search); then ``a = a_lin + H P^T f(y)``.

The linear part is either the plain dense ``2 n^2`` product of a reduced model
(``a_lin = a_f + a_t Omega t - A [q~ | v~]``, ``A`` stored by columns so that the inner loop is
a contiguous axpy) or, for the full-order model, one tridiagonal solve (the two fields stacked
in one tridiagonal system, uncoupled) with the projection on the top constraint.

Metrics are accumulated at every step of the window ``[i0, i1]`` (both ends included, the
samples at ``t = i dt``), exactly the quantities of SPEC 5.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# status codes of `integrate`
OK, NO_CONVERGENCE, NON_FINITE = 0, 1, 2

# law parameters: [a1, a2, a3, a4, a5, e^2, random (0/1), g11, g12, g22]
# floors of the random law's A_b (SPEC 4)
MIN_PENETRATION_RATE = 1e-4
MIN_BIT_SPEED = 1e-2
# velocity scales of the convergence test (m/s, rad/s)
SCALE_U, SCALE_W = 1e-3, 1.0

# metric slots of the `out` array of `integrate`
M_KEYS = (
    "rate_of_penetration",
    "stick_slip_factor",
    "von_mises_max",
    "stress_amplitude",
    "stress_mean",
    "fatigue_cycles",
    "fatigue_damage",
    "bit_speed_min",
    "bit_speed_max",
    "weight_on_bit_mean",
    "bounce_fraction",
    "stick_fraction",
    "drilled_length",
    "displacement_norm_integral",
    "newton_iterations_max",
)
N_OUT = len(M_KEYS) + 2  # + (failed step, newton iterations total)


@njit(cache=True)
def bit_law(ud, w, law):
    """Eq. 18 with ``Z = w / sqrt(w^2 + e^2)`` and, when ``law[6]`` is set, the random law
    ``F1 = G11 f - G12 s1 s2 w``, ``F2 = G22 t - G12 s1 s2 ud`` (SPEC 4, floors on ``A_b``).
    Returns ``(F1, F2, dF1/dud, dF1/dw, dF2/dud, dF2/dw)``."""
    a1, a2, a3, a4, a5, e2 = law[0], law[1], law[2], law[3], law[4], law[5]
    w2 = w * w
    r2 = w2 + e2
    r = math.sqrt(r2)
    inv_z2 = 1.0 + e2 / w2  # 1 / Z^2
    # f = -ud / (a2 Z^2) + a3 w / (a2 Z) - a1 / a2, with w / Z = sqrt(w^2 + e^2)
    f = -ud * inv_z2 / a2 + a3 * r / a2 - a1 / a2
    f_u = -inv_z2 / a2
    f_w = 2.0 * ud * e2 / (a2 * w2 * w) + a3 * w / (a2 * r)
    # t = -ud a4 Z^2 / w - a5 Z, with Z^2 / w = w / (w^2 + e^2)
    t = -a4 * ud * w / r2 - a5 * w / r
    t_u = -a4 * w / r2
    t_w = -a4 * ud * (e2 - w2) / (r2 * r2) - a5 * e2 / (r2 * r)
    if law[6] == 0.0:
        return f, t, f_u, f_w, t_u, t_w
    g11, g12, g22 = law[7], law[8], law[9]
    # A_11 = max(-f, 0) / max(ud, eps_u), A_22 = max(-t, 0) / max(w, eps_w)
    if -f > 0.0:
        n1, n1_u, n1_w = -f, -f_u, -f_w
    else:
        n1, n1_u, n1_w = 0.0, 0.0, 0.0
    if ud > MIN_PENETRATION_RATE:
        d1, d1_u = ud, 1.0
    else:
        d1, d1_u = MIN_PENETRATION_RATE, 0.0
    if -t > 0.0:
        n2, n2_u, n2_w = -t, -t_u, -t_w
    else:
        n2, n2_u, n2_w = 0.0, 0.0, 0.0
    if w > MIN_BIT_SPEED:
        d2, d2_w = w, 1.0
    else:
        d2, d2_w = MIN_BIT_SPEED, 0.0
    p1 = n1 / d1
    p2 = n2 / d2
    s = math.sqrt(p1 * p2)
    if s > 0.0:
        p1_u = (n1_u - p1 * d1_u) / d1
        p1_w = n1_w / d1
        p2_u = n2_u / d2
        p2_w = (n2_w - p2 * d2_w) / d2
        s_u = 0.5 * (p1_u * p2 + p1 * p2_u) / s
        s_w = 0.5 * (p1_w * p2 + p1 * p2_w) / s
    else:
        s_u, s_w = 0.0, 0.0
    big_f = g11 * f - g12 * s * w
    big_t = g22 * t - g12 * s * ud
    return (
        big_f,
        big_t,
        g11 * f_u - g12 * w * s_u,
        g11 * f_w - g12 * (s + w * s_w),
        g22 * t_u - g12 * (s + ud * s_u),
        g22 * t_w - g12 * ud * s_w,
    )


@njit(cache=True)
def solve_bit(yl0, yl1, x0, x1, hw, law, tol, max_iter):
    """Newton on ``r(y) = y - y_lin - hw f(y) = 0`` from ``(x0, x1)``, converged when
    ``|r_k| <= tol (scale_k + |y_lin,k|)`` or when the step is that small; a backtracking line
    search halves the step until the scaled residual decreases. Returns
    ``(y0, y1, F, T, iterations, ok)``."""
    s0 = SCALE_U + abs(yl0)
    s1 = SCALE_W + abs(yl1)
    f, t, fu, fw, tu, tw = bit_law(x0, x1, law)
    if not (math.isfinite(f) and math.isfinite(t)):
        x0, x1 = yl0, yl1
        f, t, fu, fw, tu, tw = bit_law(x0, x1, law)
    r0 = x0 - yl0 - (hw[0, 0] * f + hw[0, 1] * t)
    r1 = x1 - yl1 - (hw[1, 0] * f + hw[1, 1] * t)
    for it in range(max_iter + 1):
        if abs(r0) <= tol * s0 and abs(r1) <= tol * s1:
            return x0, x1, f, t, it, True
        if it == max_iter:
            break
        # J = I - hw df/dy
        j00 = 1.0 - (hw[0, 0] * fu + hw[0, 1] * tu)
        j01 = -(hw[0, 0] * fw + hw[0, 1] * tw)
        j10 = -(hw[1, 0] * fu + hw[1, 1] * tu)
        j11 = 1.0 - (hw[1, 0] * fw + hw[1, 1] * tw)
        det = j00 * j11 - j01 * j10
        if not (math.isfinite(det) and det != 0.0):
            break
        d0 = -(j11 * r0 - j01 * r1) / det
        d1 = -(-j10 * r0 + j00 * r1) / det
        rn = max(abs(r0) / s0, abs(r1) / s1)
        lam = 1.0
        accepted = False
        while lam >= 1e-6:
            y0 = x0 + lam * d0
            y1 = x1 + lam * d1
            ft, tt, fut, fwt, tut, twt = bit_law(y0, y1, law)
            if math.isfinite(ft) and math.isfinite(tt):
                q0 = y0 - yl0 - (hw[0, 0] * ft + hw[0, 1] * tt)
                q1 = y1 - yl1 - (hw[1, 0] * ft + hw[1, 1] * tt)
                if max(abs(q0) / s0, abs(q1) / s1) < rn:
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            break
        small_step = abs(lam * d0) <= tol * (SCALE_U + abs(y0)) and abs(lam * d1) <= tol * (
            SCALE_W + abs(y1)
        )
        x0, x1, f, t, fu, fw, tu, tw = y0, y1, ft, tt, fut, fwt, tut, twt
        r0, r1 = q0, q1
        if small_step:
            return x0, x1, f, t, it + 1, True
    return x0, x1, f, t, max_iter, False


@njit(cache=True)
def von_mises(strain, twist, stress):
    """Appendix B at radius ``r0``: ``k_f sqrt(sxx^2 + 3 tau^2)`` (Pa); ``stress`` holds
    ``[r0, E, G, k_f]``."""
    r0, e, g, kf = stress[0], stress[1], stress[2], stress[3]
    sxx = e * (strain + 0.5 * strain * strain + 0.5 * r0 * r0 * twist * twist)
    tau = g * r0 * twist
    return kf * math.sqrt(sxx * sxx + 3.0 * tau * tau)


@njit(cache=True)
def sparse_dot(idx, val, k, x):
    s = 0.0
    for m in range(k):
        s += val[m] * x[idx[m]]
    return s


@njit(cache=True)
def integrate(
    full,  # bool: tridiagonal full-order step (else the dense reduced step)
    dt,
    steps,
    i0,
    i1,
    every,
    at_matrix,  # dense: A^T (2n x n)
    af,
    at,
    tri,  # full: rows [C diag, C off, K diag, K off, S l, S 1/D, F, z], each of length n
    top,  # index of the constrained DOF (full order, free-free), -1 if none
    ztop,
    g,  # 2 x n, H P^T
    hw,  # 2 x 2, dt/2 P H P^T
    rows_idx,  # 4 x k: bit_u, bit_theta, strain, twist (sparse)
    rows_val,
    rows_len,
    speed_offset,
    omega_top,
    q,  # state, updated in place
    v,
    a,
    law,
    tol,
    max_iter,
    static_strain,
    stress,
    gram,  # n x n (reduced) or 1 x n diagonal (full order)
    theta_sum,
    theta_count,
    sigma,  # out: von Mises stress over the window, length i1 - i0 + 1
    out,  # out: metrics, see M_KEYS
):
    n = q.shape[0]
    hdt = 0.5 * dt
    bq = 0.25 * dt * dt
    qp = np.empty(n)
    vp = np.empty(n)
    al = np.empty(n)
    iu, vu, ku = rows_idx[0], rows_val[0], rows_len[0]
    it_, vt_, kt_ = rows_idx[1], rows_val[1], rows_len[1]
    ie, ve, ke = rows_idx[2], rows_val[2], rows_len[2]
    ix, vx, kx = rows_idx[3], rows_val[3], rows_len[3]
    if full:
        cd, co, kd, ko = tri[0], tri[1], tri[2], tri[3]
        sl, sdi, load, z = tri[4], tri[5], tri[6], tri[7]
    # the bit velocities and forces of the start, and the past solutions for the guess
    y0 = sparse_dot(iu, vu, ku, v)
    y1 = sparse_dot(it_, vt_, kt_, v) + speed_offset
    ff, ft, _, _, _, _ = bit_law(y0, y1, law)
    p0 = np.array([y0, y0, y0, y0])
    p1 = np.array([y1, y1, y1, y1])
    wmin, wmax = np.inf, -np.inf
    sum_f = 0.0
    bounce = 0
    stick = 0
    u_t0 = 0.0
    u_t1 = 0.0
    norm_prev = 0.0
    have_prev = False
    norm_int = 0.0
    it_max = 0
    it_total = 0
    diag_gram = gram.shape[0] == 1
    status = OK
    failed = -1
    for step in range(0, steps + 1):
        t = step * dt
        if step > 0:
            for i in range(n):
                qp[i] = q[i] + dt * v[i] + bq * a[i]
                vp[i] = v[i] + hdt * a[i]
            if full:
                # r = F - C v~ - K q~ (tridiagonal), then S a = r by the LDL^T factors
                for i in range(n):
                    s_ = cd[i] * vp[i] + kd[i] * qp[i]
                    if i > 0:
                        s_ += co[i - 1] * vp[i - 1] + ko[i - 1] * qp[i - 1]
                    if i + 1 < n:
                        s_ += co[i] * vp[i + 1] + ko[i] * qp[i + 1]
                    al[i] = load[i] - s_
                for i in range(1, n):
                    al[i] -= sl[i - 1] * al[i - 1]
                al[n - 1] *= sdi[n - 1]
                for i in range(n - 2, -1, -1):
                    al[i] = al[i] * sdi[i] - sl[i] * al[i + 1]
                if top >= 0:
                    c_ = (omega_top * t - qp[top]) / bq
                    lam = (al[top] - c_) / ztop
                    for i in range(n):
                        al[i] -= z[i] * lam
            else:
                ot = omega_top * t
                for i in range(n):
                    al[i] = af[i] + at[i] * ot
                for j in range(2 * n):
                    xj = qp[j] if j < n else vp[j - n]
                    col = at_matrix[j]
                    for i in range(n):
                        al[i] -= col[i] * xj
            yl0 = sparse_dot(iu, vu, ku, vp) + hdt * sparse_dot(iu, vu, ku, al)
            yl1 = sparse_dot(it_, vt_, kt_, vp) + hdt * sparse_dot(it_, vt_, kt_, al)
            yl1 += speed_offset
            # cubic through the last four solutions, one step ahead
            x0 = 4.0 * p0[0] - 6.0 * p0[1] + 4.0 * p0[2] - p0[3]
            x1 = 4.0 * p1[0] - 6.0 * p1[1] + 4.0 * p1[2] - p1[3]
            y0, y1, ff, ft, its, ok = solve_bit(yl0, yl1, x0, x1, hw, law, tol, max_iter)
            if not ok:
                status = NO_CONVERGENCE
                failed = step
                break
            it_max = max(it_max, its)
            it_total += its
            p0[3], p0[2], p0[1], p0[0] = p0[2], p0[1], p0[0], y0
            p1[3], p1[2], p1[1], p1[0] = p1[2], p1[1], p1[0], y1
            g0, g1 = g[0], g[1]
            for i in range(n):
                ai = al[i] + g0[i] * ff + g1[i] * ft
                a[i] = ai
                q[i] = qp[i] + bq * ai
                v[i] = vp[i] + hdt * ai
        in_window = step >= i0 and step <= i1
        if in_window:
            ub = sparse_dot(iu, vu, ku, q)
            s = von_mises(
                static_strain + sparse_dot(ie, ve, ke, q), sparse_dot(ix, vx, kx, q), stress
            )
            sigma[step - i0] = s
            wmin = min(wmin, y1)
            wmax = max(wmax, y1)
            sum_f += ff
            if y0 < 0.0 or ff > 0.0:
                bounce += 1
            if abs(y1) < 0.1:
                stick += 1
            if step == i0:
                u_t0 = ub
            if step == i1:
                u_t1 = ub
        if step > 0 and step % every == 0:
            finite = math.isfinite(y0) and math.isfinite(y1)
            for i in range(n):
                finite = finite and math.isfinite(q[i]) and math.isfinite(v[i])
            if not finite:
                status = NON_FINITE
                failed = step
                break
            if in_window:
                # |u - Omega t 1_theta|^2 = q^T Phi^T Phi q - 2 rot theta_sum.q + rot^2 n_theta
                rot = omega_top * t
                nrm = 0.0
                if diag_gram:
                    for i in range(n):
                        nrm += gram[0, i] * q[i] * q[i]
                else:
                    for i in range(n):
                        row = 0.0
                        for j in range(n):
                            row += gram[i, j] * q[j]
                        nrm += q[i] * row
                ts = 0.0
                for i in range(n):
                    ts += theta_sum[i] * q[i]
                nrm += -2.0 * rot * ts + rot * rot * theta_count
                if have_prev:
                    norm_int += 0.5 * (norm_prev + nrm) * every * dt
                norm_prev = nrm
                have_prev = True
    span = (i1 - i0) * dt
    count = i1 - i0 + 1
    drilled = u_t1 - u_t0
    out[0] = drilled / span
    out[1] = (wmax - wmin) / (wmax + wmin)
    smax = -np.inf
    for k in range(count):
        smax = max(smax, sigma[k])
    out[2] = smax
    out[7] = wmin
    out[8] = wmax
    out[9] = -sum_f / count
    out[10] = bounce / count
    out[11] = stick / count
    out[12] = drilled
    out[13] = norm_int
    out[14] = it_max
    out[15] = failed
    out[16] = it_total
    return status


@njit(cache=True)
def fatigue(sigma, ultimate_mpa, b, c, hysteresis, revolutions, use_revolutions):
    """Appendix C on the window's stress (Pa): ``(sigma_a, sigma_m, n, damage of the window)``
    with ``n`` the up-crossings of ``sigma_m`` with the band ``+- h sigma_a`` (SPEC 5), or the
    revolutions. Stress in MPa in Goodman and Woehler."""
    lo, hi = np.inf, -np.inf
    for s in sigma:
        lo = min(lo, s)
        hi = max(hi, s)
    amp = 0.5 * (hi - lo)
    mean = 0.5 * (hi + lo)
    if use_revolutions:
        n = revolutions
    else:
        band_lo = mean - hysteresis * amp
        band_hi = mean + hysteresis * amp
        armed = False
        count = 0
        for s in sigma:
            if s < band_lo:
                armed = True
            elif armed and s > band_hi:
                count += 1
                armed = False
        n = float(count)
    if n == 0.0 or amp == 0.0:
        return amp, mean, n, 0.0
    d = 1.0 - (mean * 1e-6) / ultimate_mpa
    if d <= 0.0:
        return amp, mean, n, np.inf
    seq = amp * 1e-6 / d
    return amp, mean, n, n * seq**b / c
