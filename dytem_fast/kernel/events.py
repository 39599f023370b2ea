"""Contact switches inside a step: the event function, the probes of the dense output
for an excursion that begins and ends within one step, the free-flight enclosure that
proves a step needs no probes, and the location of the crossing (Illinois iteration).

With ``locate=1`` each step is taken with the regime of its start frozen (the smooth
extension of that branch); when the regime at the end differs, the crossing is located
on the dense output and the integration restarts there in the new regime (L. F.
Shampine, S. Thompson, Event location for ordinary differential equations, Comput.
Math. Appl. 39 (2000) 43-54). The mesh force is continuous across the switch (both
branches vanish on the switching surface) but has a kink there.
"""

from __future__ import annotations

import math

from numba import njit

from .jit import JIT
from .layout import (METHOD_APPROX, P_B, P_CBAR, P_CM_COEF, P_CM_CONST, P_FMESH, P_KBAR,
                     P_METHOD, P_R1, P_R2, P_W0)
from .rhs import deflection, deflection_rate, lookup, mesh_force, regime_of
from .step import dense_mesh_state
from .tableau import B, P


@njit(**JIT)
def exit_margin(reg, wd, wb):
    """Signed distance inside regime ``reg`` (>= 0 inside): the event function."""
    if reg == 1:
        return wd
    if reg == 3:
        return -wb
    return min(-wd, wb)


@njit(inline="always", **JIT)
def _bernstein(c0, k0, k1, k2, k3, k4, k5, k6, h):
    """The degree-4 Bernstein coefficients (b0 .. b4) of the dense output of one linear
    functional of the state over theta in [0, 1], c0 + h sum_s b_s(theta) k_s (k_s: the
    functional of stage s; :func:`dense`): the quartic's power coefficients a_i, then
    b_j = sum_{i<=j} C(j, i) / C(4, i) a_i (Farouki and Rajan, Comput. Aided Geom. Des. 4
    (1987) 191-216). The reference form: :func:`_bernstein_fsal` is the kernel's."""
    a1 = h * (P[0][0] * k0 + P[1][0] * k1 + P[2][0] * k2 + P[3][0] * k3 + P[4][0] * k4
              + P[5][0] * k5 + P[6][0] * k6)
    a2 = h * (P[0][1] * k0 + P[1][1] * k1 + P[2][1] * k2 + P[3][1] * k3 + P[4][1] * k4
              + P[5][1] * k5 + P[6][1] * k6)
    a3 = h * (P[0][2] * k0 + P[1][2] * k1 + P[2][2] * k2 + P[3][2] * k3 + P[4][2] * k4
              + P[5][2] * k5 + P[6][2] * k6)
    a4 = h * (P[0][3] * k0 + P[1][3] * k1 + P[2][3] * k2 + P[3][3] * k3 + P[4][3] * k4
              + P[5][3] * k5 + P[6][3] * k6)
    b1 = c0 + 0.25 * a1
    b2 = c0 + 0.5 * a1 + a2 / 6.0
    b3 = c0 + 0.75 * a1 + 0.5 * a2 + 0.25 * a3
    b4 = c0 + a1 + a2 + a3 + a4
    return c0, b1, b2, b3, b4


@njit(inline="always", **JIT)
def _bernstein_fsal(c0, c1, k0, k2, k3, k4, k5, k6, h):
    """:func:`_bernstein` from what the step has: c0 and c1 the functional at the step's
    start and end (y, ynew), k_s at stage s (stage 2 has P[1] = 0: not needed).

    Shampine's extension interpolates the step's ends and their slopes: p(0) = c0,
    p'(0) = h k0 (P[s][0] = 1 for s = 0, else 0), p(1) = c1 (the rows of P sum to B,
    so p(1) is the 5th-order solution) and p'(1) = h k6 (sum_q (q+1) P[s][q] = 1 for
    the FSAL stage s = 6, else 0: Hairer et al., section II.6, DOPRI5's CONTD5).
    A quartic's end coefficients are b0 = p(0), b1 = p(0) + p'(0) / 4, b3 = p(1) -
    p'(1) / 4, b4 = p(1) (Farouki and Rajan 1987), so only b2 needs a stage sum
    (b2 as in :func:`_bernstein`, the same terms and order but the zero ones).

    Round-off: c1 is the step's own ynew, not the probes' p(1), and the float rows of
    P give p'(1) = h (k6 + sum_s e_s k_s) with |e_s| < 4e-15 (tests/test_kernel_tables);
    both differ from :func:`_bernstein`'s b3, b4 by a few ulps of the state's terms
    and of h |k_s|, inside the enclosure's tolerance (free_flight_clear_at: 1e-9 W0
    plus 1e-14 of the terms' magnitude, 45 ulps). tests/test_kernel_tables checks it
    against :func:`_bernstein` and against dense sampling."""
    a1 = h * k0
    a2 = h * (P[0][1] * k0 + P[2][1] * k2 + P[3][1] * k3 + P[4][1] * k4 + P[5][1] * k5
              + P[6][1] * k6)
    return c0, c0 + 0.25 * a1, c0 + 0.5 * a1 + a2 / 6.0, c1 - 0.25 * (h * k6), c1


@njit(inline="always", **JIT)
def _poly_range(c0, k0, k1, k2, k3, k4, k5, k6, h):
    """Enclosure [lo, hi] of that dense output over the step: the range of its Bernstein
    coefficients (the polynomial lies in their convex hull)."""
    b0, b1, b2, b3, b4 = _bernstein(c0, k0, k1, k2, k3, k4, k5, k6, h)
    return min(b0, b1, b2, b3, b4), max(b0, b1, b2, b3, b4)


@njit(inline="always", **JIT)
def _poly_range_fsal(c0, c1, k0, k2, k3, k4, k5, k6, h):
    """:func:`_poly_range` from :func:`_bernstein_fsal`'s coefficients."""
    b0, b1, b2, b3, b4 = _bernstein_fsal(c0, c1, k0, k2, k3, k4, k5, k6, h)
    return min(b0, b1, b2, b3, b4), max(b0, b1, b2, b3, b4)


@njit(inline="always", **JIT)
def _table_range(phi_a, phi_b, mesh):
    """(k_lo, k_hi, x_lo, x_hi): the range of the mesh table over mesh positions
    [phi_a, phi_b] (the end values and every sample in between); its segment unused."""
    ka, xa = lookup(phi_a, mesh)
    kb, xb = lookup(phi_b, mesh)
    return _table_range_to(phi_a, phi_b, ka, xa, kb, xb, mesh)


@njit(inline="always", **JIT)
def _table_range_to(phi_a, phi_b, ka, xa, kb, xb, mesh):
    """:func:`_table_range` with the values (ka, xa) at phi_a and (kb, xb) at phi_b given
    (the FSAL stages of this step and of the one before looked them up)."""
    km, xs, period = mesh[0], mesh[1], mesh[2]
    k_lo = min(ka, kb)
    k_hi = max(ka, kb)
    x_lo = min(xa, xb)
    x_hi = max(xa, xb)
    n = km.size
    ua = phi_a / period * n
    ub = phi_b / period * n
    # from the sample at or below phi_a: lookup reduces phi by the period first, and far
    # out in time the two roundings may disagree on a sample boundary
    i0 = int(math.floor(ua))
    i1 = int(math.floor(ub))
    if i1 - i0 + 1 >= n:
        i0 = 0
        i1 = n - 1
    # the samples i0 .. i1 wrapped into the table, j = i mod n: one modulo, not one per
    # sample (an integer division each; a free-flight step spans several samples)
    j = i0 % n
    for _ in range(i1 - i0 + 1):
        k_lo = min(k_lo, km[j])
        k_hi = max(k_hi, km[j])
        x_lo = min(x_lo, xs[j])
        x_hi = max(x_hi, xs[j])
        j += 1
        if j == n:
            j = 0
    return k_lo, k_hi, x_lo, x_hi


@njit(inline="always", **JIT)
def free_flight_clear(t, h, y, ks, p, mesh):
    """True when the step from (t, y) of length h provably stays in free flight
    (:func:`free_flight_clear_at`), for a caller without the step's end: the 5th-order
    solution's deflection and rate from the stages, the table at t + h looked up."""
    r1 = p[P_R1]
    r2 = p[P_R2]
    d1 = deflection(y, p)
    v1 = deflection_rate(y, p)
    for s in range(7):
        d1 += h * B[s] * (r1 * ks[s, 2] - r2 * ks[s, 4] + ks[s, 10] - ks[s, 8])
        v1 += h * B[s] * (r1 * ks[s, 3] - r2 * ks[s, 5] + ks[s, 11] - ks[s, 9])
    phi_b = min(max(p[P_FMESH] * (t + h), mesh[4]), mesh[5])
    k_b, x_b = lookup(phi_b, mesh)
    return free_flight_clear_at(t, h, y, d1, v1, ks, p, mesh, math.nan, 0.0, k_b, x_b)


@njit(inline="always", **JIT)
def free_flight_clear_at(t, h, y, d1, v1, ks, p, mesh, k_a, x_a, k_b, x_b):
    """True when the step from (t, y) of length h provably stays in free flight: an
    interval enclosure of W_drive (< 0) and W_back (> 0) over the whole step, from the
    Bernstein range of the dense output of the mesh deflection and its rate and the
    table's range over the step (W = W0 + k (delta - x_s) + c delta', MODEL.md section
    3). Where it holds, in-step probes could find no contact, so they are skipped (the
    results are the same to the bit). d1, v1: the deflection and its rate at the step's
    end (its ynew); k_b, x_b: the table at phi = f (t + h) clamped to the segment, as
    the FSAL stage read it; k_a, x_a: the table at phi = f t, as the step before ended
    on it (k_a NaN: looked up here). With the approximate method k_a, k_b are unused."""
    r1 = p[P_R1]
    r2 = p[P_R2]
    # the deflection delta = r1 y2 - r2 y4 + y10 - y8 and its rate (y3, y5, y11, y9), at
    # the step start and for each stage but the second (unrolled: a loop over the stages
    # with the dense coefficients as an array made separated runs 5-8 % slower)
    d0 = deflection(y, p)
    v0 = deflection_rate(y, p)
    dk0 = r1 * ks[0, 2] - r2 * ks[0, 4] + ks[0, 10] - ks[0, 8]
    dk2 = r1 * ks[2, 2] - r2 * ks[2, 4] + ks[2, 10] - ks[2, 8]
    dk3 = r1 * ks[3, 2] - r2 * ks[3, 4] + ks[3, 10] - ks[3, 8]
    dk4 = r1 * ks[4, 2] - r2 * ks[4, 4] + ks[4, 10] - ks[4, 8]
    dk5 = r1 * ks[5, 2] - r2 * ks[5, 4] + ks[5, 10] - ks[5, 8]
    dk6 = r1 * ks[6, 2] - r2 * ks[6, 4] + ks[6, 10] - ks[6, 8]
    d_lo, d_hi = _poly_range_fsal(d0, d1, dk0, dk2, dk3, dk4, dk5, dk6, h)
    vk0 = r1 * ks[0, 3] - r2 * ks[0, 5] + ks[0, 11] - ks[0, 9]
    vk2 = r1 * ks[2, 3] - r2 * ks[2, 5] + ks[2, 11] - ks[2, 9]
    vk3 = r1 * ks[3, 3] - r2 * ks[3, 5] + ks[3, 11] - ks[3, 9]
    vk4 = r1 * ks[4, 3] - r2 * ks[4, 5] + ks[4, 11] - ks[4, 9]
    vk5 = r1 * ks[5, 3] - r2 * ks[5, 5] + ks[5, 11] - ks[5, 9]
    vk6 = r1 * ks[6, 3] - r2 * ks[6, 5] + ks[6, 11] - ks[6, 9]
    v_lo, v_hi = _poly_range_fsal(v0, v1, vk0, vk2, vk3, vk4, vk5, vk6, h)
    fm = p[P_FMESH]
    phi_lo, phi_hi = mesh[4], mesh[5]
    phi_a = min(max(fm * t, phi_lo), phi_hi)
    phi_b = min(max(fm * (t + h), phi_lo), phi_hi)
    if not k_a == k_a:  # NaN: the step before did not end here in this segment
        k_a, x_a = lookup(phi_a, mesh)
    k_lo, k_hi, x_lo, x_hi = _table_range_to(phi_a, phi_b, k_a, x_a, k_b, x_b, mesh)
    if p[P_METHOD] == METHOD_APPROX:
        k_lo = p[P_KBAR]
        k_hi = k_lo
        c_lo = p[P_CBAR]
        c_hi = c_lo
    elif p[P_CM_CONST] >= 0.0:
        c_lo = p[P_CM_CONST]
        c_hi = c_lo
    else:
        c_lo = p[P_CM_COEF] * math.sqrt(k_lo)
        c_hi = p[P_CM_COEF] * math.sqrt(k_hi)
    if k_lo <= 0.0 or c_lo < 0.0:
        return False
    w0 = p[P_W0]
    # a step this close to a surface is probed: 1e-9 W0, plus the round-off of the probes'
    # own evaluation of delta and delta' from large states (the angles grow with time)
    mag_d = abs(r1 * y[2]) + abs(r2 * y[4]) + abs(y[8]) + abs(y[10]) + (d_hi - d_lo)
    mag_v = abs(r1 * y[3]) + abs(r2 * y[5]) + abs(y[9]) + abs(y[11]) + (v_hi - v_lo)
    tol = 1e-9 * w0 + 1e-14 * (k_hi * mag_d + c_hi * mag_v)
    # W_drive < 0 everywhere: its upper bound (k, c > 0 multiply the upper ends)
    g_hi = d_hi - x_lo
    wd_hi = w0 + g_hi * (k_hi if g_hi > 0.0 else k_lo) + v_hi * (c_hi if v_hi > 0.0 else c_lo)
    if not wd_hi < -tol:
        return False
    # W_back = W_drive + k b > 0 everywhere: its lower bound
    g_lo = d_lo - x_hi + p[P_B]
    wb_lo = w0 + g_lo * (k_lo if g_lo > 0.0 else k_hi) + v_lo * (c_lo if v_lo > 0.0 else c_hi)
    return wb_lo > tol


#: Probes of the dense output inside each step for a regime change that begins and ends
#: within the step: many in free flight (where steps grow long: the motion is smooth and
#: the error estimate small), one in contact (steps are bounded by the mesh oscillation).
#: None in free flight where :func:`free_flight_clear` proves the step stays there.
N_PROBE_FREE = 7
N_PROBE_CONTACT = 1
#: ... and none in contact when the step starts and ends deeper inside the regime than
#: this fraction of W0 (a swing of the mesh force out and back within one accepted step
#: would be far beyond what the error control lets through).
PROBE_SKIP = 0.25


@njit(inline="always", **JIT)
def step_end_force(t, h_try, t_new, ynew, p, mesh, wd7, wb7):
    """(W_drive, W_back) at the end (t_new, ynew) of the step of length h_try from t: the
    FSAL stage's (wd7, wb7) where the step ends at its own time t + h_try, else (a step
    ended on a breakpoint or at the end: t_new may differ by round-off) evaluated."""
    if t_new == t + h_try:
        return wd7, wb7
    wd1, wb1, _, _ = mesh_force(t_new, ynew, p, mesh)
    return wd1, wb1


@njit(inline="always", **JIT)
def probe_count(lock, reg1, g_start, gb, g_skip, t, h, y, ynew, ks, p, mesh, k_a, x_a, k_b,
                x_b):
    """How many probes of the dense output the step from (t, y) to ynew of length h
    needs, in frozen regime ``lock`` (its end in regime reg1 at exit margin gb; g_start
    the margin at the start, < 0 unknown): none in free flight where
    :func:`free_flight_clear_at` proves it (k_b, x_b: the table at t + h, the FSAL
    stage's), none in contact deep inside the regime at both ends (margin >= g_skip)."""
    if lock == 2:
        if reg1 == 2 and free_flight_clear_at(t, h, y, deflection(ynew, p),
                                              deflection_rate(ynew, p), ks, p, mesh, k_a,
                                              x_a, k_b, x_b):
            return 0  # provably no contact within the step
        return N_PROBE_FREE
    if g_start < g_skip or gb < g_skip:
        return N_PROBE_CONTACT
    return 0  # deep inside contact at both ends: no excursion out and back within a step


@njit(inline="always", **JIT)
def first_exit(lock, wd1, wb1, g_start, g_skip, t, h, y, ynew, ks, ytmp, p, mesh, k_a, x_a,
               k_b, x_b):
    """(ta, ga, tb, gb, reg1): the first point of the step (fraction tb of h, exit margin
    gb < 0 there, regime reg1) outside the frozen regime ``lock``: the first probe of the
    dense output inside the step that is (an excursion may begin and end within one
    step: a back-side impact inside a long free-flight step), else the step end (tb =
    1, the branches wd1, wb1 there); ta, ga the last probe inside (ta = 0: none).
    ynew: the step's end; k_b, x_b: the table at t + h (:func:`probe_count`)."""
    reg1 = regime_of(wd1, wb1)
    gb = exit_margin(lock, wd1, wb1)
    tb = 1.0
    ta = 0.0
    ga = 0.0  # exit margin at ta when ta > 0 (the last probe inside)
    n_probe = probe_count(lock, reg1, g_start, gb, g_skip, t, h, y, ynew, ks, p, mesh, k_a,
                          x_a, k_b, x_b)
    if n_probe == 1:  # (contact) the loop below, theta = 1/2 a constant: the dense
        # output's weights fold (issue 14: 0.5-1 % of system B's whole points)
        dense_mesh_state(0.5, h, y, ks, ytmp)
        wdm, wbm, _, _ = mesh_force(t + 0.5 * h, ytmp, p, mesh)
        gm = exit_margin(lock, wdm, wbm)
        if gm < 0.0:
            return ta, ga, 0.5, gm, regime_of(wdm, wbm)
        return 0.5, gm, tb, gb, reg1
    for q in range(1, n_probe + 1):
        th = q / (n_probe + 1.0)
        dense_mesh_state(th, h, y, ks, ytmp)
        wdm, wbm, _, _ = mesh_force(t + th * h, ytmp, p, mesh)
        gm = exit_margin(lock, wdm, wbm)
        if gm < 0.0:
            tb = th
            gb = gm
            reg1 = regime_of(wdm, wbm)
            break
        ta = th
        ga = gm
    return ta, ga, tb, gb, reg1


@njit(inline="always", **JIT)
def locate_crossing(lock, ta, ga, tb, gb, reg_b, t, h, y, ks, ytmp, p, mesh):
    """(theta, regime): the crossing out of the frozen regime ``lock`` on the dense output
    of the step, bracketed by ta (inside, exit margin ga >= 0) and tb (outside, gb < 0,
    regime reg_b), by the Illinois variant of regula falsi (M. Dowell, P. Jarratt, BIT
    11 (1971) 168-174): theta the first point known to lie outside, and its regime."""
    side = 0
    for _ in range(60):
        if tb - ta <= 1e-13:
            break
        if ga == gb:
            tm = 0.5 * (ta + tb)
        else:
            tm = (ta * gb - tb * ga) / (gb - ga)
        if tm <= ta or tm >= tb:
            tm = 0.5 * (ta + tb)
        dense_mesh_state(tm, h, y, ks, ytmp)
        wdm, wbm, _, _ = mesh_force(t + tm * h, ytmp, p, mesh)
        gm = exit_margin(lock, wdm, wbm)
        if gm >= 0.0:
            ta = tm
            ga = gm
            if side == 1:
                gb *= 0.5
            side = 1
        else:
            tb = tm
            gb = gm
            reg_b = regime_of(wdm, wbm)
            if side == -1:
                ga *= 0.5
            side = -1
        if abs(gm) <= 1e-12 * p[P_W0]:
            break
    return tb, reg_b
