"""The right-hand side of the gear model: the mesh table look-up, the mesh force and its
regime (the contact switch), and the rates f(t, y) of MODEL.md eq. 1-6 (DYTEM), section
10 (DYTE) and the quasi-static-bearing variant.

State vector (MODEL.md section 1): y = (thD, thD', th1, th1', th2, th2', thL, thL',
y1, y1', y2, y2'), SI units (rad, rad/s, m, m/s). ``p`` is the parameter vector as a
tuple (:func:`dytem_fast.kernel.driver.params_tuple`, layout ``layout.P_*``).

``mesh`` is the mesh table as the stepper reads it, one tuple that travels together:
(km, xs, period, interp, phi_lo, phi_hi): stiffness and static transmission error
samples over one table period (mesh cycles), interpolation 0 linear, 1 previous-sample,
and the breakpoint segment [phi_lo, phi_hi] of the current step (look-ups are clamped
to it, so round-off never reads the far side of a table jump).
"""

from __future__ import annotations

import math

from numba import njit

from .jit import JIT
from .layout import (METHOD_APPROX, MODEL_DYTE, MODEL_QSB, P_B, P_C1, P_C2, P_CBAR,
                     P_CM_COEF, P_CM_CONST, P_CT1, P_CT2, P_FMESH, P_J1, P_J2, P_JD, P_JL,
                     P_K1, P_K2, P_KBAR, P_KT1, P_KT2, P_METHOD, P_MODEL, P_N1, P_N2, P_QB,
                     P_R1, P_R2, P_TD, P_TL, P_W0)


# ================================================================== mesh table
@njit(**JIT)
def lookup(phi, mesh):
    """k_m and x_s at mesh position phi (cycles) of the table ``mesh`` (its segment unused).

    A sample boundary hit to within 1e-9 of a sample spacing counts as the right-hand
    sample (the table is right-continuous), so round-off in phi = f t never reads the
    value before a jump that an output point sits on."""
    km, xs, period, interp = mesh[0], mesh[1], mesh[2], mesh[3]
    n = km.size
    u = phi / period
    u = (u - math.floor(u)) * n
    i = int(math.floor(u + 1e-9))
    f = u - i  # in [-1e-9, 1): computed before i wraps
    if f < 0.0:
        f = 0.0
    if i >= n:
        i -= n
    if interp == 1:
        return km[i], xs[i]
    j = i + 1
    if j == n:
        j = 0
    return km[i] + f * (km[j] - km[i]), xs[i] + f * (xs[j] - xs[i])


@njit(**JIT)
def engagement(xi, tab, eps):
    """Linear interpolation of an engagement curve sampled on [0, eps]; 0 outside [0, eps)."""
    if xi < 0.0 or xi >= eps:
        return 0.0
    m = tab.size
    u = xi / eps * (m - 1)
    i = int(u)
    if i >= m - 1:
        return tab[m - 1]
    f = u - i
    return tab[i] + f * (tab[i + 1] - tab[i])


# ============================================================ right-hand side
@njit(**JIT)
def mesh_force(t, y, p, mesh):
    """(W_drive, W_back, k, x_s) at (t, y): MODEL.md section 3, before the switch.

    Quasi-static bearings (model MODEL_QSB): the bearing states stay at zero and the
    bearings deflect statically under the mesh force, y1 = W / k1, y2 = -W / k2 (eq. 5-6
    without inertia and damping), so delta = delta_r - W q (q = 1/k1 + 1/k2, delta_r
    the rigid-bearing deflection R1 th1 - R2 th2) and, neglecting the bearings' rate in
    the mesh damping term (c W' q), W = W0 + k (delta_r - W q - x_s) + c delta_r' solves
    to W = (W0 + k (delta_r - x_s) + c delta_r') / (1 + k q): the mesh spring in series
    with the bearings. The division by 1 + k q > 0 keeps the sign of both branches, so
    the switch, the event functions and the free-flight enclosure are unchanged."""
    k, x, c = mesh_coeffs(t, p, mesh)
    return force_of(k, x, c, y, p)


@njit(**JIT)
def mesh_coeffs(t, p, mesh):
    """(k, x_s, c_m) at time t: the mesh table read at phi = f t, clamped to the current
    breakpoint segment [phi_lo, phi_hi]; the part of the mesh force that depends on
    time alone (:func:`mesh_force`)."""
    phi_lo, phi_hi = mesh[4], mesh[5]
    phi = p[P_FMESH] * t
    if phi < phi_lo:
        phi = phi_lo
    elif phi > phi_hi:
        phi = phi_hi
    k, x = lookup(phi, mesh)
    if p[P_METHOD] == METHOD_APPROX:
        k = p[P_KBAR]
        c = p[P_CBAR]
    elif p[P_CM_CONST] >= 0.0:
        c = p[P_CM_CONST]
    else:
        c = p[P_CM_COEF] * math.sqrt(k)
    return k, x, c


@njit(inline="always", **JIT)
def deflection(y, p):
    """The mesh deflection delta = R1 th1 - R2 th2 + y2 - y1 of state y (MODEL.md
    section 3)."""
    return p[P_R1] * y[2] - p[P_R2] * y[4] + y[10] - y[8]


@njit(inline="always", **JIT)
def deflection_rate(y, p):
    """Its rate delta' (:func:`deflection`)."""
    return p[P_R1] * y[3] - p[P_R2] * y[5] + y[11] - y[9]


@njit(**JIT)
def force_of(k, x, c, y, p):
    """(W_drive, W_back, k, x_s) from the mesh coefficients and the state
    (:func:`mesh_force`)."""
    delta = deflection(y, p)
    ddelta = deflection_rate(y, p)
    wd = p[P_W0] + k * (delta - x) + c * ddelta
    wb = wd + k * p[P_B]
    if p[P_MODEL] == MODEL_QSB:
        g = 1.0 + k * p[P_QB]
        wd = wd / g
        wb = wb / g
    return wd, wb, k, x


@njit(**JIT)
def regime_of(wd, wb):
    """The switch: 1 contact (W_drive >= 0), 3 back-side contact (W_back < 0), else 2."""
    if wd >= 0.0:
        return 1
    if wb < 0.0:
        return 3
    return 2


@njit(**JIT)
def branch(reg, wd, wb):
    """Mesh force of regime ``reg``."""
    if reg == 1:
        return wd
    if reg == 3:
        return wb
    return 0.0


@njit(inline="always", **JIT)
def rates(t, y, p, mesh, lock):
    """(w, dy0 .. dy11) at (t, y): :func:`rates_of` with the mesh coefficients at t."""
    k, x, c = mesh_coeffs(t, p, mesh)
    _, _, w, d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11 = rates_of(k, x, c, y, p, lock)
    return w, d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11


@njit(inline="always", **JIT)
def rates_of(k, x, c, y, p, lock):
    """(W_drive, W_back, w, dy0 .. dy11): the branches of the mesh force
    (:func:`force_of` of the mesh coefficients k, x_s, c_m at t), the mesh force w and
    f(t, y) for MODEL.md eq. 1-6 (DYTEM) or
    section 10 (DYTE), as values; with quasi-static bearings (MODEL_QSB) eq. 1-4, the
    bearing states held at zero (their deflection is in :func:`mesh_force`).

    ``lock`` 0 applies the switch; 1, 2, 3 force that regime's branch (event location).
    The two models differ only by value selects, not by a branch with array stores: a
    branch that stores made Numba keep reference-count operations on the output array
    and kept this function from inlining into the stepper (issue 14 measured 16-19 %)."""
    wd, wb, _, _ = force_of(k, x, c, y, p)
    reg = regime_of(wd, wb) if lock == 0 else lock
    w = branch(reg, wd, wb)
    dyte = p[P_MODEL] == MODEL_DYTE
    # DYTE and quasi-static bearings: the bearing states do not move
    still = dyte or p[P_MODEL] == MODEL_QSB
    tw1 = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
    tw2 = p[P_KT2] * (y[4] - y[6]) + p[P_CT2] * (y[5] - y[7])
    # DYTE: rigid shafts and bearings, the torques act on the pair directly
    q1 = p[P_TD] if dyte else tw1
    q2 = p[P_TL] if dyte else tw2
    d0 = 0.0 if dyte else y[1]
    d1 = 0.0 if dyte else (p[P_TD] - tw1) * p[P_JD]
    d3 = (q1 - w * p[P_R1]) * p[P_J1]
    d5 = (w * p[P_R2] - q2) * p[P_J2]
    d6 = 0.0 if dyte else y[7]
    d7 = 0.0 if dyte else (tw2 - p[P_TL]) * p[P_JL]
    d8 = 0.0 if still else y[9]
    d9 = 0.0 if still else (w - p[P_C1] * y[9] - p[P_K1] * y[8]) * p[P_N1]
    d10 = 0.0 if still else y[11]
    d11 = 0.0 if still else (-w - p[P_C2] * y[11] - p[P_K2] * y[10]) * p[P_N2]
    return wd, wb, w, d0, d1, y[3], d3, y[5], d5, d6, d7, d8, d9, d10, d11


@njit(inline="always", **JIT)
def rhs(t, y, dy, p, mesh, lock):
    """dy = f(t, y) (:func:`rates`); returns the mesh force."""
    (w, dy[0], dy[1], dy[2], dy[3], dy[4], dy[5], dy[6], dy[7], dy[8], dy[9], dy[10],
     dy[11]) = rates(t, y, p, mesh, lock)
    return w


@njit(inline="always", **JIT)
def stage_of(k, x, c, y, ks, s, p, lock):
    """ks[s] = f(t, y) from the mesh coefficients at t (:func:`rates_of`), by index;
    returns the branches (W_drive, W_back) of the mesh force there."""
    (wd, wb, _, ks[s, 0], ks[s, 1], ks[s, 2], ks[s, 3], ks[s, 4], ks[s, 5], ks[s, 6], ks[s, 7],
     ks[s, 8], ks[s, 9], ks[s, 10], ks[s, 11]) = rates_of(k, x, c, y, p, lock)
    return wd, wb


@njit(inline="always", **JIT)
def rhs_stage(t, y, ks, s, p, mesh, lock):
    """ks[s] = f(t, y) (:func:`rates`), by index: a row view ks[s] passed to :func:`rhs`
    costs an atomic reference-count increment and decrement per call."""
    (w, ks[s, 0], ks[s, 1], ks[s, 2], ks[s, 3], ks[s, 4], ks[s, 5], ks[s, 6], ks[s, 7], ks[s, 8],
     ks[s, 9], ks[s, 10], ks[s, 11]) = rates(t, y, p, mesh, lock)
    return w
