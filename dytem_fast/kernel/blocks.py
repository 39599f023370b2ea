"""The block drivers that sweep threads call: the grid points of one block run one
after the other with the GIL released (:func:`run_block`), each by the point driver
(driver.py) its model and method need.

Inputs by name: the grid's kernel tables as one :class:`~.layout.GridTables` and the run
settings as one :class:`~.layout.RunControls` (NamedTuples; Numba passes them as tuples).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .driver import readonly, run_point_any, run_point_dytem_ste, run_point_jit
from .jit import JIT_ALLOC
from .layout import (METHOD_STE, MODEL_DYTEM, N_HIST, N_PARAMS, P_FMESH, P_METHOD, P_MODEL,
                     GridTables, RunControls)


# ============================================================ sweep drivers
@njit(inline="always", **JIT_ALLOC)
def block_point(i, p, g):
    """Grid point i's inputs for the point driver, from the grid's tables ``g``
    (GridTables): writes its parameter row into ``p`` (variant row with P_FMESH =
    fmesh[i]); returns (km, xs, period, interp, bps, share, s1, s2, eps, y0) as views of
    the concatenated tables."""
    v = g.variant[i]
    for r in range(N_PARAMS):
        p[r] = g.vparams[v, r]
    p[P_FMESH] = g.fmesh[i]
    tb = g.vtable_id[v]
    o = g.tab_off[tb]
    nt = g.tab_n[tb]
    bo = g.bp_off[tb]
    eo = g.eng_off[tb]
    ne = g.eng_n[tb]
    return (g.km_all[o:o + nt], g.xs_all[o:o + nt], g.periods[tb], g.interps[tb],
            g.bp_all[bo:bo + g.bp_n[tb]], g.eng_all[0, eo:eo + ne], g.eng_all[1, eo:eo + ne],
            g.eng_all[2, eo:eo + ne], g.eps_all[tb], g.vy0s[v])


@njit(inline="always", **JIT_ALLOC)
def store_row(red, red_out, i):
    for r in range(red.size):
        red_out[i, r] = red[r]


@njit(inline="always", **JIT_ALLOC)
def block_loop(point_driver, points, g, c, red_out, status_out, stop):
    """The points of one block, each by ``point_driver`` (a jitted entry of driver.py,
    a compile-time constant: this loop is inlined into each block driver below, which
    calls only its own point driver)."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0 = block_point(i, p, g)
        status_out[i] = point_driver(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                                     c.n_settle, c.n_record, c.ppc, c.fixed, c.substeps,
                                     c.rtol, c.atol, c.hmax_cycles / g.fmesh[i], c.max_steps,
                                     c.locate, c.use_bp, red, nh, stop)
        store_row(red, red_out, i)


# Three entries around one loop: each compiles only the point drivers its name says (a
# minute of cold compile each), so that a process running only the full model with the
# STE method never compiles the general driver. One entry choosing its point driver at
# run time would compile both in every process.
@njit(**JIT_ALLOC)
def run_block_dytem_ste(points, g, c, red_out, status_out, stop):
    """:func:`run_block` where every point has the full model and the STE method."""
    block_loop(run_point_dytem_ste, points, g, c, red_out, status_out, stop)


@njit(**JIT_ALLOC)
def run_block_any(points, g, c, red_out, status_out, stop):
    """:func:`run_block` where no point has both the full model and the STE method."""
    block_loop(run_point_any, points, g, c, red_out, status_out, stop)


@njit(**JIT_ALLOC)
def run_block_mixed(points, g, c, red_out, status_out, stop):
    """:func:`run_block` where the points need both drivers."""
    block_loop(run_point_jit, points, g, c, red_out, status_out, stop)


_BLOCK_DRIVERS = {"dytem_ste": run_block_dytem_ste, "any": run_block_any,
                  "mixed": run_block_mixed}


def kernel_types(tables: GridTables, controls: RunControls) -> tuple[GridTables, RunControls]:
    """``tables`` with the tables the kernel only reads typed read-only, and ``controls``
    as int64 / float64 fields: the one set of argument types of the block drivers,
    whoever builds the inputs (Numba compiles again for each new combination of array
    types and scalar widths; see driver.py's entry points)."""
    tables = tables._replace(km_all=readonly(tables.km_all), xs_all=readonly(tables.xs_all),
                             bp_all=readonly(tables.bp_all), eng_all=readonly(tables.eng_all))
    kinds = (int, int, int, int, int, float, float, float, int, int, int)
    controls = RunControls(*(kind(value) for kind, value in zip(kinds, controls)))
    return tables, controls


def run_block(points, tables: GridTables, controls: RunControls, red_out, status_out, stop):
    """Run the grid points listed in ``points`` one after the other (GIL released).

    Point i is system variant ``v = tables.variant[i]`` at mesh frequency
    ``tables.fmesh[i]`` (:class:`~.layout.GridTables`), run with ``controls``
    (:class:`~.layout.RunControls`). Each point writes only its own rows of ``red_out``
    and ``status_out``: threads running disjoint blocks never share an output element,
    so results do not depend on the thread count or on the blocking. ``stop``: int64[1],
    non-zero ends the points running (status INTERRUPTED).

    Picks the block driver that compiles only the point drivers its points need.
    """
    used = np.asarray(tables.vparams)[np.unique(np.asarray(tables.variant)[np.asarray(points)])]
    special = (used[:, P_MODEL] == MODEL_DYTEM) & (used[:, P_METHOD] == METHOD_STE)
    kind = "dytem_ste" if special.all() else ("any" if not special.any() else "mixed")
    tables, controls = kernel_types(tables, controls)
    _BLOCK_DRIVERS[kind](points, tables, controls, red_out, status_out, stop)
