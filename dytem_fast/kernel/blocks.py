"""The block drivers that sweep threads call: the grid points of one block run one
after the other with the GIL released (:func:`run_block`), each by the point driver
(driver.py) its model and method need."""

from __future__ import annotations

import numpy as np
from numba import njit

from .driver import readonly, run_point_any, run_point_dytem_ste, run_point_jit
from .jit import JIT_ALLOC
from .layout import METHOD_STE, MODEL_DYTEM, N_HIST, N_PARAMS, P_FMESH, P_METHOD, P_MODEL


# ============================================================ sweep drivers
@njit(inline="always", **JIT_ALLOC)
def block_point(i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                hmax_cycles):
    """Grid point i's inputs for :func:`run_point_as`: writes its parameter row into ``p``
    (variant row with P_FMESH = fmesh[i]); returns (km, xs, period, interp, bps, share,
    s1, s2, eps, y0, hmax) as views of the concatenated tables."""
    v = variant[i]
    for r in range(N_PARAMS):
        p[r] = vparams[v, r]
    p[P_FMESH] = fmesh[i]
    tb = vtable_id[v]
    o = tab_off[tb]
    nt = tab_n[tb]
    bo = bp_off[tb]
    eo = eng_off[tb]
    ne = eng_n[tb]
    return (km_all[o:o + nt], xs_all[o:o + nt], periods[tb], interps[tb],
            bp_all[bo:bo + bp_n[tb]], eng_all[0, eo:eo + ne], eng_all[1, eo:eo + ne],
            eng_all[2, eo:eo + ne], eps_all[tb], vy0s[v], hmax_cycles / fmesh[i])


@njit(inline="always", **JIT_ALLOC)
def store_row(red, red_out, i):
    for r in range(red.size):
        red_out[i, r] = red[r]


@njit(**JIT_ALLOC)
def run_block_dytem_ste(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                        periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                        n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                        locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where every point has the full model and the STE method."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_dytem_ste(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


@njit(**JIT_ALLOC)
def run_block_any(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                  periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                  n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                  locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where no point has both the full model and the STE method."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_any(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


@njit(**JIT_ALLOC)
def run_block_mixed(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                    periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                    n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                    locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where the points need both drivers."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_jit(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


_BLOCK_DRIVERS = {"dytem_ste": run_block_dytem_ste, "any": run_block_any,
                  "mixed": run_block_mixed}


def run_block(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
              periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
              locate, use_bp, red_out, status_out, stop):
    """Run the grid points listed in ``points`` one after the other (GIL released).

    Point i is system variant ``v = variant[i]`` at mesh frequency ``fmesh[i]``: parameter
    row ``vparams[v]`` with P_FMESH = fmesh[i], initial state ``vy0s[v]``, mesh table
    ``vtable_id[v]`` (tables concatenated in ``*_all`` with offsets and sizes). Each point
    writes only its own rows of ``red_out`` and ``status_out``: threads running disjoint
    blocks never share an output element, so results do not depend on the thread count
    or on the blocking.

    Picks the block driver that compiles only the point drivers its points need, and
    passes the tables read-only (the types :func:`run_point` passes; see the comment
    there).
    """
    used = np.asarray(vparams)[np.unique(np.asarray(variant)[np.asarray(points)])]
    special = (used[:, P_MODEL] == MODEL_DYTEM) & (used[:, P_METHOD] == METHOD_STE)
    kind = "dytem_ste" if special.all() else ("any" if not special.any() else "mixed")
    _BLOCK_DRIVERS[kind](
        points, variant, fmesh, vparams, vy0s, vtable_id, readonly(km_all), readonly(xs_all),
        tab_off, tab_n, periods, interps, readonly(bp_all), bp_off, bp_n, readonly(eng_all),
        eng_off, eng_n, eps_all, int(n_settle), int(n_record), int(ppc), int(fixed),
        int(substeps), float(rtol), float(atol), float(hmax_cycles), int(max_steps),
        int(locate), int(use_bp), red_out, status_out, stop)
