"""Output recording: the mesh force, DTE, bearing forces, shaft torques and root
stresses at each output point, folded into the reduction vector (maxima, sums, counts,
order sums, Poincare samples; layout ``layout.R_*``, ``layout.PC_*``) and, where one is
kept, a history row (``layout.H_*``).

``eng`` is the engagement data that travels together: (share, s1, s2, eps, ext) = the
load share and the root stresses per unit load of one tooth pair over its engagement
[0, eps) (mesh cycles), and the extremes over the pairs in contact at each output phase
(:func:`engagement_extremes`). ``window`` = (n_pre0, n_rec0, track0): the first output
point of the comparison window and of the recording window, and the engagement
position of the tracked tooth pair at the start of the recording.
"""

from __future__ import annotations

import math

from numba import njit

from .jit import JIT
from .layout import (H_DTE, H_FB1, H_FB2, H_KM, H_POS, H_REGIME, H_S1, H_S2, H_T1, H_T2,
                     H_TIME, H_TOOTH, H_W, H_XS, H_Y1, H_Y2, MODEL_DYTE, MODEL_QSB, P_C1,
                     P_C2, P_CT1, P_CT2, P_FMESH, P_K1, P_K2, P_KT1, P_KT2, P_MODEL, P_R1,
                     P_R2, P_W0, PC_HEAD, PC_UNIT, PC_VALUES, R_EVENTS, R_MAX_ERR, R_MAX_FB1,
                     R_MAX_FB2, R_MAX_PAIR, R_MAX_S1, R_MAX_S2, R_MAX_T1, R_MAX_T2, R_MAX_W,
                     R_MAX_X, R_MIN_W, R_MIN_X, R_N, R_N_BACK, R_N_SEP, R_NFEV, R_ORD0,
                     R_PRE_MAX_W, R_PRE_MIN_W, R_PRE_N, R_REJECTED, R_STEPS, R_SUM_W,
                     R_SUM_X, R_SUM_X2, R_SWITCHES, R_T_END, R_X_REF, R_Y_END)
from .rhs import branch, engagement, mesh_force, regime_of
from .step import dense


@njit(**JIT)
def engagement_extremes(share, s1, s2, eps, ppc, ext):
    """ext[0..2, m]: max over the pairs in contact at output phase m / ppc (mesh cycles) of
    the load share s, s sigma1 and s sigma2; ext[3..5, m]: their minima. The output points
    sit at these phases in every cycle, so ``record`` needs no engagement look-ups (the
    same phases as :func:`dytem_fast.kernel.pack.static_maxima`)."""
    npair = int(math.ceil(eps)) + 1
    for m in range(ppc):
        frac = m / ppc
        for r in range(3):
            ext[r, m] = -math.inf
            ext[r + 3, m] = math.inf
        for q in range(npair):
            xi = frac + q
            sq = engagement(xi, share, eps)
            if sq > 0.0:
                a1 = sq * engagement(xi, s1, eps)
                a2 = sq * engagement(xi, s2, eps)
                ext[0, m] = max(ext[0, m], sq)
                ext[1, m] = max(ext[1, m], a1)
                ext[2, m] = max(ext[2, m], a2)
                ext[3, m] = min(ext[3, m], sq)
                ext[4, m] = min(ext[4, m], a1)
                ext[5, m] = min(ext[5, m], a2)


@njit(**JIT)
def accumulate_orders(red, r, ppc, dx, dw):
    """Fold output point ``r`` of the recording window (``ppc`` points per mesh cycle,
    uniform in time) into the discrete Fourier sums at the half orders h/2 of the mesh
    frequency, h = 1 .. (red.size - R_ORD0) // 4: phase theta_h = pi h r / ppc. The DTE
    ``dx`` and mesh force ``dw`` come relative to a constant (which a whole number of
    periods cancels) to keep the sums' round-off small. The harmonics' cos/sin are built by
    rotation from one cos/sin pair (no trig per order); r is reduced modulo the 2-cycle
    period of the half order so the angle stays small."""
    n_h = ((red.size - R_ORD0) % PC_UNIT) // 4
    if n_h <= 0:
        return
    th = math.pi * (r % (2 * ppc)) / ppc
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = c1
    s = s1
    for h in range(n_h):
        o = R_ORD0 + 4 * h
        red[o] += dx * c
        red[o + 1] += dx * s
        red[o + 2] += dw * c
        red[o + 3] += dw * s
        c, s = c * c1 - s * s1, s * c1 + c * s1


@njit(**JIT)
def sample_poincare(red, r, ppc, period, y, p, w):
    """Keep the Poincare sample of output point ``r`` of the recording window when it
    starts an excitation period: r a multiple of ppc x n, n = the table period in whole
    mesh cycles (the hunting period; 1 where the table period is not a whole number of
    cycles). The output points there sit exactly at t0 + q n T_mesh and come from the
    dense output (or a step end), so the samples are the state at those instants.
    Samples go into the ring of the Poincare block (layout.PC_UNIT: absent, nothing is
    done), so the block ends with the last ones of the window; its slot 0 counts them."""
    if red.size < R_ORD0 + PC_UNIT:  # no Poincare block: one comparison per output point
        return
    start = R_ORD0 + (red.size - R_ORD0) % PC_UNIT
    cap = (red.size - start - PC_HEAD) // PC_VALUES
    n_per = int(period + 0.5)
    if n_per < 1 or abs(period - n_per) > 1e-9 * period:
        n_per = 1
    stride = ppc * n_per
    if r % stride != 0:
        return
    q = r // stride
    o = start + PC_HEAD + PC_VALUES * (q % cap)
    red[o] = p[P_R1] * y[2] - p[P_R2] * y[4]
    red[o + 1] = p[P_R1] * y[3] - p[P_R2] * y[5]
    red[o + 2] = w
    tq = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
    red[o + 3] = math.nan if p[P_MODEL] == MODEL_DYTE else tq  # DYTE has no shafts
    red[start] = q + 1.0


@njit(inline="always", **JIT)
def support_loads(y, p, w):
    """The bearing displacements, bearing forces and shaft torques at state ``y`` under the
    mesh force ``w``: (y1, y2, fb1, fb2, tq1, tq2). DYTE has no bearings or shafts (the
    bearing forces are the mesh force, the torques NaN); quasi-static bearings deflect
    statically under W (mesh_force)."""
    y1 = y[8]
    y2 = y[10]
    if p[P_MODEL] == MODEL_DYTE:
        return y1, y2, w, -w, math.nan, math.nan
    if p[P_MODEL] == MODEL_QSB:
        y1 = w / p[P_K1]
        y2 = -w / p[P_K2]
        fb1 = w
        fb2 = -w
    else:
        fb1 = p[P_K1] * y[8] + p[P_C1] * y[9]
        fb2 = p[P_K2] * y[10] + p[P_C2] * y[11]
    tq1 = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
    tq2 = p[P_KT2] * (y[4] - y[6]) + p[P_CT2] * (y[5] - y[7])
    return y1, y2, fb1, fb2, tq1, tq2


@njit(**JIT)
def record(j, t, y, p, mesh, eng, window, red, hist, prev_reg):
    """Evaluate the outputs at output point ``j`` (time t, state y) and fold them into the
    reductions ``red``; write history row ``j - n_rec0`` when a history is kept. Returns the regime.
    ``ext`` holds the extremes of the pairs' load shares at each output phase
    (:func:`engagement_extremes`); ``eng`` and ``window`` as in the module docstring."""
    share, s1, s2, eps, ext = eng
    n_pre0, n_rec0, track0 = window
    period = mesh[2]
    wd, wb, k, x = mesh_force(t, y, p, mesh)
    reg = regime_of(wd, wb)
    w = branch(reg, wd, wb)
    if j < n_rec0:
        if j >= n_pre0:
            red[R_PRE_MAX_W] = max(red[R_PRE_MAX_W], w)
            red[R_PRE_MIN_W] = min(red[R_PRE_MIN_W], w)
            red[R_PRE_N] += 1.0
        return reg
    dyte = p[P_MODEL] == MODEL_DYTE
    dte = p[P_R1] * y[2] - p[P_R2] * y[4]
    y1, y2, fb1, fb2, tq1, tq2 = support_loads(y, p, w)
    phi = p[P_FMESH] * t
    # the largest pair force and root stresses: w times the largest (w >= 0) or the
    # smallest (w < 0) share (and share x stress per unit load) of the pairs in contact
    m = j % ext.shape[1]
    o = 0 if w >= 0.0 else 3
    red[R_MAX_PAIR] = max(red[R_MAX_PAIR], w * ext[o, m])
    red[R_MAX_S1] = max(red[R_MAX_S1], w * ext[o + 1, m])
    red[R_MAX_S2] = max(red[R_MAX_S2], w * ext[o + 2, m])
    if red[R_N] == 0.0:
        red[R_X_REF] = dte
    dx = dte - red[R_X_REF]
    red[R_MAX_W] = max(red[R_MAX_W], w)
    red[R_MIN_W] = min(red[R_MIN_W], w)
    red[R_SUM_W] += w
    red[R_SUM_X] += dx
    red[R_SUM_X2] += dx * dx
    red[R_MAX_X] = max(red[R_MAX_X], dte)
    red[R_MIN_X] = min(red[R_MIN_X], dte)
    if not dyte:
        red[R_MAX_T1] = max(red[R_MAX_T1], abs(tq1))
        red[R_MAX_T2] = max(red[R_MAX_T2], abs(tq2))
    red[R_MAX_FB1] = max(red[R_MAX_FB1], abs(fb1))
    red[R_MAX_FB2] = max(red[R_MAX_FB2], abs(fb2))
    if reg == 2:
        red[R_N_SEP] += 1.0
    elif reg == 3:
        red[R_N_BACK] += 1.0
    if red[R_N] > 0.0 and reg != prev_reg:
        red[R_SWITCHES] += 1.0
    r = j - n_rec0
    accumulate_orders(red, r, ext.shape[1], dx, w - p[P_W0])
    sample_poincare(red, r, ext.shape[1], period, y, p, w)
    red[R_N] += 1.0
    if r < hist.shape[0]:
        xi_t = phi - track0
        st = engagement(xi_t, share, eps)
        hist[r, H_TIME] = t
        hist[r, H_POS] = phi
        hist[r, H_W] = w
        hist[r, H_TOOTH] = w * st
        hist[r, H_S1] = w * st * engagement(xi_t, s1, eps)
        hist[r, H_S2] = w * st * engagement(xi_t, s2, eps)
        hist[r, H_DTE] = dte
        hist[r, H_Y1] = y1
        hist[r, H_Y2] = y2
        hist[r, H_FB1] = fb1
        hist[r, H_FB2] = fb2
        hist[r, H_T1] = tq1
        hist[r, H_T2] = tq2
        hist[r, H_REGIME] = reg
        hist[r, H_KM] = k
        hist[r, H_XS] = x
    return reg


@njit(**JIT)
def reset_reductions(red):
    for i in range(red.size):
        red[i] = 0.0
    red[R_MAX_W] = -math.inf
    red[R_MIN_W] = math.inf
    red[R_MAX_X] = -math.inf
    red[R_MIN_X] = math.inf
    red[R_PRE_MAX_W] = -math.inf
    red[R_PRE_MIN_W] = math.inf
    red[R_MAX_PAIR] = -math.inf
    red[R_MAX_S1] = -math.inf
    red[R_MAX_S2] = -math.inf


@njit(inline="always", **JIT)
def store_counters(red, steps, rejected, nfev, max_err, events, t, y):
    """The run's counters, its end time and its end state into the reductions."""
    red[R_STEPS] = steps
    red[R_REJECTED] = rejected
    red[R_NFEV] = nfev
    red[R_MAX_ERR] = max_err
    red[R_EVENTS] = events
    red[R_T_END] = t
    for i in range(12):
        red[R_Y_END + i] = y[i]


@njit(inline="always", **JIT)
def record_inside(j_next, n_out, spacing, t, t_stop, h, fixed, y, ks, ytmp, p, mesh, eng,
                  window, red, hist, prev_reg):
    """(j_next, prev_reg): the output points strictly inside the step from (t, y) of
    length h that ends at t_stop, recorded from the dense output (:func:`record`);
    points before the comparison window are skipped (nothing is recorded there)."""
    n_pre0 = window[0]
    tol_out = 1e-9 * spacing
    while j_next < n_out and j_next * spacing < t_stop - tol_out:
        if j_next < n_pre0:  # before the comparison window nothing is recorded
            j_next += 1
            continue
        tj = j_next * spacing
        th = (tj - t) / h
        if fixed == 1:
            th = min(th, 1.0)
        dense(th, h, y, ks, ytmp)
        prev_reg = record(j_next, tj, ytmp, p, mesh, eng, window, red, hist, prev_reg)
        j_next += 1
    return j_next, prev_reg
