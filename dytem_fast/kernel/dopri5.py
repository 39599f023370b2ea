"""The Numba kernel, by its old name: every name it had, re-exported from the modules it
was split into (issue 13). New code imports from those:

* ``layout``: status codes, parameter, reduction and history layouts (no Numba);
* ``jit``: the compile options;
* ``rhs``: mesh table look-up, mesh force and regime, the rates f(t, y);
* ``step``: one Dormand-Prince 5(4) step, dense output, step-size control, breakpoint
  segments;
* ``output``: output recording into the reductions and the history;
* ``events``: contact switches inside a step (probes, free-flight enclosure, Illinois);
* ``driver``: the stepping loop, ``run_point`` / ``run_point_as``;
* ``blocks``: ``run_block`` (the block drivers of sweep threads).
"""

# moved to the modules above; kept for callers until issue 13 lands
from .blocks import (block_point, run_block, run_block_any, run_block_dytem_ste,  # noqa: F401
                     run_block_mixed, store_row)
from .driver import *  # noqa: F401,F403
from .driver import (SPEC_ANY, SPEC_DYTEM_STE, accept_state, first_stage, is_dytem_ste,  # noqa: F401
                     march, params_tuple, params_tuple_dytem_ste, readonly, regime_after,
                     run_point, run_point_any, run_point_as, run_point_dytem_ste,
                     run_point_jit)
from .events import (N_PROBE_CONTACT, N_PROBE_FREE, PROBE_SKIP, _bernstein,  # noqa: F401
                     _poly_range, _table_range, exit_margin, first_exit, free_flight_clear,
                     locate_crossing, probe_count, step_end_force)
from .jit import BOUNDSCHECK, JIT, JIT_ALLOC  # noqa: F401
from .layout import *  # noqa: F401,F403
from .output import (accumulate_orders, engagement_extremes, record, record_inside,  # noqa: F401
                     reset_reductions, sample_poincare, store_counters)
from .rhs import (branch, engagement, force_of, lookup, mesh_coeffs, mesh_force,  # noqa: F401
                  rates, rates_of, regime_of, rhs, rhs_stage, stage_of)
from .step import *  # noqa: F401,F403
from .step import (choose_step, dense, dp_step, dp_step_fsal, first_segment,  # noqa: F401
                   grown_step, initial_step, next_segment, shrunk_step)
