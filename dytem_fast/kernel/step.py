"""One Dormand-Prince 5(4) step and its step-size control: the stages with FSAL, the
embedded error norm, Shampine's dense output, Hairer's initial step, the controller and
the clipping of a step to the next breakpoint or the end of the run.

Step control as Hairer's DOPRI5 (E. Hairer, S. P. Norsett, G. Wanner, Solving Ordinary
Differential Equations I, 2nd ed., Springer 1993, section II.4 and its code DOPRI5):
safety 0.9, factor limits 0.2 and 10, PI term beta = 0.04, no growth right after a
rejection, RMS error norm over the active states, initial step by HINIT. ``ks`` is the
stage matrix float64[7, 12] (ks[s] = f at stage s; ks[6] the FSAL stage).
"""

from __future__ import annotations

import math

from numba import njit

from .jit import JIT
from .rhs import mesh_coeffs, rhs, stage_of
from .tableau import A, C, E, P

SAFE = 0.9
FAC_MIN = 0.2
FAC_MAX = 10.0
BETA = 0.04
EXPO1 = 0.2 - 0.75 * BETA

# tableau as module constants (frozen by Numba)
A21 = A[1][0]
A31, A32 = A[2]
A41, A42, A43 = A[3]
A51, A52, A53, A54 = A[4]
A61, A62, A63, A64, A65 = A[5]
A71, A72, A73, A74, A75, A76 = A[6]
C2, C3, C4, C5 = C[1], C[2], C[3], C[4]
E1, E3, E4, E5, E6, E7 = E[0], E[2], E[3], E[4], E[5], E[6]


# ============================================================= one step
# inlined at Numba IR level into the driver (one call site there): measured 5-9 % faster
# whole runs than a call, bit-identical (issue 14, what-if timing against bench_native)
@njit(inline="always", **JIT)
def dp_step(t, y, h, ks, ynew, ytmp, p, mesh, lock, rtol, atol, n_active):
    """One DP5(4) step from (t, y) with ks[0] = f(t, y) given. Writes the 5th-order
    solution to ``ynew`` and f(t+h, ynew) to ks[6] (FSAL); returns the RMS error norm
    sqrt(sum((err_i / sk_i)^2) / n_active), sk_i = atol + rtol max(|y_i|, |ynew_i|)."""
    err, _, _, _, _ = dp_step_fsal(t, y, h, ks, ynew, ytmp, p, mesh, lock, rtol, atol,
                             n_active)
    return err


@njit(inline="always", **JIT)
def dp_step_fsal(t, y, h, ks, ynew, ytmp, p, mesh, lock, rtol, atol, n_active):
    """:func:`dp_step`, returning (err, W_drive, W_back, k, x_s): also the branches of the
    mesh force at (t + h, ynew) from the FSAL stage (the switch test at the step end
    reuses them) and the mesh table there (k, x_s; k = KBAR with the approximate
    method), which the free-flight enclosure reuses (events.free_flight_clear_at)."""
    n = 12  # a compile-time constant: the stage loops unroll and vectorise
    # the mesh coefficients of the stages first: they depend on time alone, and read here
    # (independent chains) their latency overlaps instead of adding to each stage's.
    # Frozen in free flight (lock 2) the rates take the mesh force 0.0 whatever k, x_s,
    # c_m are (rhs.branch), so stages 2-6 need no table: only the FSAL stage, whose
    # branches decide the regime at the step end. Bit-identical (the unused branches
    # of stages 2-6 are dead code); issue 14: 4 of 5 look-ups and square roots saved
    # in every free-flight step (bench_native)
    if lock == 2:
        k2, x2, c2 = 0.0, 0.0, 0.0
        k3, x3, c3 = 0.0, 0.0, 0.0
        k4, x4, c4 = 0.0, 0.0, 0.0
        k5, x5, c5 = 0.0, 0.0, 0.0
        k6, x6, c6 = mesh_coeffs(t + h, p, mesh)  # FSAL's
    else:
        k2, x2, c2 = mesh_coeffs(t + C2 * h, p, mesh)
        k3, x3, c3 = mesh_coeffs(t + C3 * h, p, mesh)
        k4, x4, c4 = mesh_coeffs(t + C4 * h, p, mesh)
        k5, x5, c5 = mesh_coeffs(t + C5 * h, p, mesh)
        k6, x6, c6 = mesh_coeffs(t + h, p, mesh)  # also FSAL's
    for i in range(n):
        ytmp[i] = y[i] + h * A21 * ks[0, i]
    stage_of(k2, x2, c2, ytmp, ks, 1, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A31 * ks[0, i] + A32 * ks[1, i])
    stage_of(k3, x3, c3, ytmp, ks, 2, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A41 * ks[0, i] + A42 * ks[1, i] + A43 * ks[2, i])
    stage_of(k4, x4, c4, ytmp, ks, 3, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A51 * ks[0, i] + A52 * ks[1, i] + A53 * ks[2, i] + A54 * ks[3, i])
    stage_of(k5, x5, c5, ytmp, ks, 4, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A61 * ks[0, i] + A62 * ks[1, i] + A63 * ks[2, i] + A64 * ks[3, i]
                              + A65 * ks[4, i])
    stage_of(k6, x6, c6, ytmp, ks, 5, p, lock)
    for i in range(n):
        ynew[i] = y[i] + h * (A71 * ks[0, i] + A73 * ks[2, i] + A74 * ks[3, i] + A75 * ks[4, i]
                              + A76 * ks[5, i])
    wd7, wb7 = stage_of(k6, x6, c6, ynew, ks, 6, p, lock)
    acc = 0.0
    for i in range(n):
        err = h * (E1 * ks[0, i] + E3 * ks[2, i] + E4 * ks[3, i] + E5 * ks[4, i] + E6 * ks[5, i]
                   + E7 * ks[6, i])
        sk = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        acc += (err / sk) ** 2
    return math.sqrt(acc / n_active), wd7, wb7, k6, x6


@njit(inline="always", **JIT)
def dense_weights(theta, h):
    """The stage weights h b_s(theta), b_s(theta) = sum_q P[s][q] theta^(q+1), of
    Shampine's continuous extension (:func:`dense`)."""
    t1 = theta
    t2 = t1 * theta
    t3 = t2 * theta
    t4 = t3 * theta
    b0 = h * (P[0][0] * t1 + P[0][1] * t2 + P[0][2] * t3 + P[0][3] * t4)
    b1 = h * (P[1][0] * t1 + P[1][1] * t2 + P[1][2] * t3 + P[1][3] * t4)
    b2 = h * (P[2][0] * t1 + P[2][1] * t2 + P[2][2] * t3 + P[2][3] * t4)
    b3 = h * (P[3][0] * t1 + P[3][1] * t2 + P[3][2] * t3 + P[3][3] * t4)
    b4 = h * (P[4][0] * t1 + P[4][1] * t2 + P[4][2] * t3 + P[4][3] * t4)
    b5 = h * (P[5][0] * t1 + P[5][1] * t2 + P[5][2] * t3 + P[5][3] * t4)
    b6 = h * (P[6][0] * t1 + P[6][1] * t2 + P[6][2] * t3 + P[6][3] * t4)
    return b0, b1, b2, b3, b4, b5, b6


@njit(**JIT)
def dense(theta, h, y, ks, out):
    """Shampine's 4th-order continuous extension: out = y(t + theta h). The stage weights
    b_s(theta) are formed once (:func:`dense_weights`), then out = y + h sum_s b_s K_s."""
    b0, b1, b2, b3, b4, b5, b6 = dense_weights(theta, h)
    for i in range(12):
        out[i] = y[i] + (b0 * ks[0, i] + b1 * ks[1, i] + b2 * ks[2, i] + b3 * ks[3, i]
                         + b4 * ks[4, i] + b5 * ks[5, i] + b6 * ks[6, i])


@njit(inline="always", **JIT)
def dense_mesh_state(theta, h, y, ks, out):
    """:func:`dense` for the eight components the mesh force reads (the angles and rates
    of pinion and gear, the bearing deflections and rates: out[2:6], out[8:12]), each to
    the bit as :func:`dense` forms it; out[0:2] and out[6:8] are left as they were. For
    the probes and the location of a switch, which evaluate only the mesh force there
    (issue 14: a third of dense's work saved, and inlined with a constant theta the
    weights fold to constants)."""
    b0, b1, b2, b3, b4, b5, b6 = dense_weights(theta, h)
    for i in (2, 3, 4, 5, 8, 9, 10, 11):
        out[i] = y[i] + (b0 * ks[0, i] + b1 * ks[1, i] + b2 * ks[2, i] + b3 * ks[3, i]
                         + b4 * ks[4, i] + b5 * ks[5, i] + b6 * ks[6, i])


@njit(**JIT)
def initial_step(t, y, f0, ytmp, f1, p, mesh, lock, rtol, atol, n_active, hmax):
    """Hairer's HINIT (DOPRI5): h0 = 0.01 |y|/|f|, one explicit Euler step to estimate the
    second derivative, h = min(100 h0, (0.01 / max(|f'|, |f|))^(1/5), hmax)."""
    dnf = 0.0
    dny = 0.0
    for i in range(y.size):
        sk = atol + rtol * abs(y[i])
        dnf += (f0[i] / sk) ** 2
        dny += (y[i] / sk) ** 2
    dnf /= n_active
    dny /= n_active
    if dnf <= 1e-10 or dny <= 1e-10:
        h = 1e-6
    else:
        h = 0.01 * math.sqrt(dny / dnf)
    h = min(h, hmax)
    for i in range(y.size):
        ytmp[i] = y[i] + h * f0[i]
    rhs(t + h, ytmp, f1, p, mesh, lock)
    der2 = 0.0
    for i in range(y.size):
        sk = atol + rtol * abs(y[i])
        der2 += ((f1[i] - f0[i]) / sk) ** 2
    der2 = math.sqrt(der2 / n_active) / h
    der12 = max(abs(der2), math.sqrt(dnf))
    if der12 <= 1e-15:
        h1 = max(1e-6, h * 1e-3)
    else:
        h1 = (0.01 / der12) ** 0.2
    return min(100.0 * h, h1, hmax)


@njit(inline="always", **JIT)
def choose_step(t, h, hmax, fixed, h_nom, t_out, t_bp, t_end):
    """(h_try, h_unclipped, hit_bp, hit_end): the step to try from t. Adaptive: the
    controller's h (at most hmax); fixed: h_nom, landing exactly on the next output
    point t_out (a substep never crosses it). Then clipped to end exactly on the next
    breakpoint t_bp (hit_bp) or the end of the run t_end (hit_end); h_unclipped is the
    step before that clipping (the controller grows from it again)."""
    if fixed == 1:
        h_try = h_nom
        if t + h_try > t_out - 1e-9 * h_nom:
            h_try = t_out - t
    else:
        h_try = min(h, hmax)
    h_unclipped = h_try
    hit_bp = False
    if t + h_try >= t_bp - 1e-9 * h_try:
        h_try = t_bp - t
        hit_bp = True
    hit_end = False
    if not hit_bp and t + h_try >= t_end - 1e-9 * h_try:
        h_try = t_end - t
        hit_end = True
    return h_try, h_unclipped, hit_bp, hit_end


@njit(inline="always", **JIT)
def shrunk_step(err, h_try):
    """The step to retry after a rejected one of error norm err > 1 (DOPRI5: no PI term,
    at most a factor 1 / FAC_MIN smaller)."""
    fac11 = err ** EXPO1
    return h_try / min(1.0 / FAC_MIN, fac11 / SAFE)


@njit(inline="always", **JIT)
def grown_step(err, errold, h_try, h_unclipped, last_rejected, clipped, hmax):
    """(h, errold): the next step after an accepted one of error norm err (DOPRI5's PI
    controller, Hairer et al. section IV.2) and the error norm the next one remembers.
    No growth right after a rejection; a step cut short (``clipped``: by a breakpoint,
    the end or a located switch) does not shrink the next one below h_unclipped."""
    fac11 = err ** EXPO1
    fac = fac11 / errold ** BETA
    fac = max(1.0 / FAC_MAX, min(1.0 / FAC_MIN, fac / SAFE))
    h_new = h_try / fac
    if last_rejected:
        h_new = min(h_new, h_try)
    if clipped and not last_rejected:
        h_new = max(h_new, h_unclipped)
    return min(h_new, hmax), max(err, 1e-4)


# ============================================================ breakpoint segments
@njit(inline="always", **JIT)
def first_segment(bps, nbp, period, margin, fm):
    """(ib, cyc, next_abs, phi_lo, phi_hi, t_bp): the table segment the run starts in.
    ``bps`` (nbp of them; nbp = 0: none, one endless segment) are the positions of the
    table's jumps within one period (mesh cycles); the segment [phi_lo, phi_hi] ends
    ``margin`` short of them; the next jump is breakpoint ib of table period cyc, at
    position next_abs and time t_bp (``fm`` the mesh frequency)."""
    ib = 0
    cyc = 0
    if nbp == 0:
        return ib, cyc, math.inf, -math.inf, math.inf, math.inf
    while ib < nbp and bps[ib] <= 0.0:
        ib += 1
    if ib == nbp:
        ib = 0
        cyc = 1
    prev_abs = bps[nbp - 1] - period if bps[0] > 0.0 else 0.0
    next_abs = cyc * period + bps[ib]
    return ib, cyc, next_abs, prev_abs + margin, next_abs - margin, next_abs / fm


@njit(inline="always", **JIT)
def next_segment(ib, cyc, next_abs, bps, nbp, period, margin, fm):
    """:func:`first_segment`'s tuple for the segment after the jump at next_abs (a step
    ended exactly on it)."""
    cyc_prev = next_abs
    ib += 1
    if ib == nbp:
        ib = 0
        cyc += 1
    next_abs = cyc * period + bps[ib]
    return ib, cyc, next_abs, cyc_prev + margin, next_abs - margin, next_abs / fm
