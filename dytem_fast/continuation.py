"""Sweeps by shooting with continuation in speed: both branches of the jump, their
stability, and the jump speeds.

Each *line* of the grid (one system and one combination of the varied parameters) is
swept along speed; the grid is built and reported exactly as :func:`dytem_fast.sweep`
does (:func:`dytem_fast.sweeper.build_grid`, :func:`dytem_fast.sweeper.results_frame`),
every point is solved by :func:`dytem_fast.shooting.solve`.

direction:

* ``"up"`` / ``"down"``: a quasi-static sweep, as on a test rig run up or down in speed.
  Each speed starts Newton from the secant extrapolation of the two previous orbits on
  the branch (then from the previous orbit itself), with the previous orbit's monodromy
  as the first Jacobian. The new orbit continues the branch when it converges, is
  stable (``floquet_max < 1``) and lies within the continuation distance of the
  prediction (``JUMP_TOLERANCE``, in the energy units of the reduced coordinates, or
  twice the previous step). A period-k branch is continued on the k-period map.
  Otherwise the branch has ended, and how is located by pseudo-arclength continuation
  from its last orbit towards the next speed (:func:`dytem_fast.branches._branch_end`,
  :mod:`dytem_fast.arclength`): a fold (a real multiplier +1: the branch turns back), a
  period doubling (-1) or a Neimark-Sacker bifurcation (a complex pair leaves the unit
  circle), with the speed where the multiplier crosses; the last orbit's row carries
  ``branch_end`` and ``branch_end_rpm``, ``attrs["branch_ends"]`` lists them. The system
  is then time-marched at the new speed from the last orbit for ``settle_cycles`` --
  what the rig does -- and Newton polishes the state it reaches (period T, then the
  periods k the marched response suggests, :mod:`dytem_fast.shooting`). Where the
  march reaches no periodic orbit (a torus: amplitude modulation), the row is the
  marched response (``converged`` False) and the next speed marches on from its end
  state. A *jump* is only where the amplitude jumps (:func:`_jumps`): a step off a
  branch or on from a marched row that changes the maximum mesh force by more than
  ``JUMP_AMPLITUDE`` W0 (and ``JUMP_CONTRAST`` times the step before); that row is
  flagged ``jump`` and ``attrs["jump_speeds"]`` lists it. At a fold the branch end and
  the jump coincide; after a Neimark-Sacker bifurcation the response can stay on the
  same level, unperiodic, for many speeds before it jumps (System A run down: torus at
  about 6430 rpm, drop near 5900 rpm).
* ``"both"``: the up and the down sweep; one row per speed and branch (``branch`` =
  ``"up"``/``"down"``), ``coexisting`` where the two steady states differ. With
  ``middle=True`` the orbit between them is sought at every coexisting speed by Newton
  (no fallback) from the middle orbit of the previous speed, then from the mean of the
  two, and, where found, added as a row with ``branch = "middle"``; its multipliers
  decide ``stable`` (for the saddle orbit between the two branches of a fold, a real
  multiplier > 1).
* ``"none"``: every speed independently from the static state (no continuation).

Cost: a continued point takes about n + 3 runs of one period (n = 10 reduced
coordinates for DYTEM, 2 for DYTE: the Jacobian at the orbit for its Floquet
multipliers, and one or two Newton steps); the one-period run that closes Newton is
the recording (:mod:`dytem_fast.shooting`, "Recording"). A time-marched point costs
``settle_cycles + record_cycles`` periods.

Parallelism: the lines and the directions are independent tasks on a pool of Python
threads calling the nogil kernel (as :func:`dytem_fast.sweeper.run_grid`); a task is
sequential along speed, and the n runs of each finite-difference Jacobian go to a
shared pool, so that a sweep of fewer lines than cores (or whose last line runs alone)
still uses every core. A sweep of few lines is also cut into *speed segments*
(``segments``; automatic, for fewer than ``SEGMENT_MAX_BRANCHES`` branches: until there
are ``SEGMENT_TASKS`` tasks, at least ``MIN_SEGMENT`` speeds each), every segment a task from its own fresh start. The
segments of a branch are then joined in sweep order: segment k is continued from the
end of the joined branch before it until it meets its own run in the same
continuation state (the same orbit, reached from the same history: two solves where the
fresh start found the branch's orbit), and is recomputed by continuation where it never
does (a fresh start inside a hysteresis band may land on
the other branch), so the joined branch is the one a single sequential sweep follows
(its rows equal to the Newton tolerance). The segmentation depends on the grid only,
each task writes only its own result slots and every solve is a deterministic function
of its inputs, so the table does not depend on the thread count.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np
import pandas as pd

from .errors import ValidationError
from .interrupt import clear_pool_stop, stop_pool_calls
from .options import DIRECTIONS, Settings, ShootingOptions, check_continuation
from .branches import (COEXIST_TOLERANCE, END_POINTS, END_REFINE, JUMP_AMPLITUDE,  # noqa: F401
                       JUMP_CONTRAST, JUMP_TOLERANCE, _branch, _distinct, _join, _middle, _Row)
from .shooting import response_type, table_period_cycles
from .sweeper import build_grid, default_threads, results_frame, column_units

BRANCH_ORDER = {"up": 0, "down": 1, "middle": 2, "none": 3}
#: speed segments: a branch is cut into segments, run in parallel, until the sweep has
#: at least this many tasks (so that 8 cores have work even for one line)...
SEGMENT_TASKS = 8
#: ... but only in sweeps of fewer branches than this (more already give a few cores
#: work, and where there are few cores segments only cost: their fresh starts, and the
#: joins that recompute a segment that landed on the other branch; the paper sweep's 6
#: branches in 2 segments each took 5 % (up) and 25 % (down) longer on 2 threads)...
SEGMENT_MAX_BRANCHES = 4
#: ... with at least this many speeds in a segment (a segment's fresh start costs a
#: time march from the static state; joining costs two solves or more)
MIN_SEGMENT = 32


def _segments(n_tasks: int, n_rpm: int, segments: int | None) -> int:
    """Speed segments per branch: ``segments``, or (None) for fewer than
    SEGMENT_MAX_BRANCHES branches enough for SEGMENT_TASKS tasks with at least
    MIN_SEGMENT speeds each. A function of the grid only, never of the
    thread count, so that the table does not depend on it."""
    if segments is not None:
        return max(1, min(int(segments), n_rpm))
    if n_tasks >= SEGMENT_MAX_BRANCHES:
        return 1
    return max(1, min(math.ceil(SEGMENT_TASKS / max(1, n_tasks)), n_rpm // MIN_SEGMENT))


def _parallel(fn, items: list, threads: int, stop: threading.Event | None = None) -> list:
    """[fn(item, fd_pool) for item in items] on ``threads`` threads. Items (branches) run
    concurrently, and the finite-difference runs of their Jacobians go to a shared pool
    of ``threads`` threads, so the cores do not idle when fewer branches than threads are
    left (the costliest line of a sweep would otherwise set its wall time). Every result
    is a deterministic function of its item: the thread count changes no number.

    Ctrl-C (KeyboardInterrupt in the waiting main thread) sets ``stop``, which the
    branches read before each point, so they end at their next point instead of running
    to the end of the sweep before the pool's shutdown returns, and the pool threads'
    kernel stop flag, so a long kernel run in one of them ends too (issue 15); the flag
    is cleared once the pools have ended."""
    if not items:
        return []
    fd_pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None
    pool = None
    try:
        if threads > 1 and len(items) > 1:
            pool = ThreadPoolExecutor(max_workers=min(threads, len(items)))
            return list(pool.map(lambda item: fn(item, fd_pool), items))
        return [fn(item, fd_pool) for item in items]
    except KeyboardInterrupt:  # runs before the shutdowns below wait for the threads
        if stop is not None:
            stop.set()
        stop_pool_calls()  # and a long kernel run in a pool thread ends within milliseconds
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if fd_pool is not None:
            fd_pool.shutdown()
        clear_pool_stop()


def continuation_sweep(systems, rpm, *, vary=None, direction: str = "both", method="ste",
                       model="dytem", middle: bool = True, shooting: dict | None = None,
                       threads: int | None = None, segments: int | None = None,
                       progress: Callable[[int, int], None] | None = None,
                       stop: threading.Event | None = None, **settings) -> pd.DataFrame:
    """Sweep ``systems`` x ``vary`` x ``rpm`` by shooting, continuing along speed.

    systems, rpm, vary, method, model: as :func:`dytem_fast.sweep` (rpm in rev/min, any
    order: each line is swept in increasing speed for ``"up"``, decreasing for
    ``"down"``). direction: ``"up"``, ``"down"``, ``"both"`` or ``"none"`` (module
    docstring). middle: with ``"both"``, also seek the unstable middle orbit where the
    branches coexist. shooting: :class:`dytem_fast.options.ShootingOptions` as a
    mapping. threads: worker threads (default all cores). segments: speed segments per
    branch, run in parallel and joined (module docstring, "Parallelism"); None: automatic
    (a function of the grid, not of ``threads``). settings: the run settings of
    :func:`dytem_fast.simulate` (``record_cycles``: the recording window from each
    orbit; ``settle_cycles``: the fallback time march; ``start`` must be "shooting" if
    given).

    Returns the columns of :func:`dytem_fast.sweep` plus ``branch`` (up, down, middle,
    none), ``converged``, ``newton_iterations``, ``shooting_residual``, ``floquet_max``,
    ``stable`` (nullable boolean: NA where no orbit was found), ``orbit_cycles``,
    ``response`` (``period-k``; where the row is time-marched, the march's classified
    response, :func:`dytem_fast.shooting.march_response`),
    ``coexisting``, ``jump`` (the amplitude jumps after this row: module docstring),
    ``branch_end`` (on the last orbit of a branch: ``fold``, ``branch-point``,
    ``period-doubling``, ``neimark-sacker`` or ``ended``; NA elsewhere) and
    ``branch_end_rpm`` (where the multiplier crosses; NaN elsewhere).
    Rows are in grid order, branches up, down, middle at each point. ``steps``,
    ``rejected_steps``, ``rhs_evals`` and ``located_switches`` count every kernel run of
    the point (Newton, Jacobians, fallback and recording). ``attrs["orbit_states"]``
    (rows x 12, SI; not written to files) holds each row's z(0) on its orbit (the end
    state of the march where none was found). ``attrs["jump_speeds"]`` is a list of dicts ``{"system", <varied parameters>, "branch", "rpm", "to_rpm",
    "df_pinion_from", "df_pinion_to", "to_converged"}``: the amplitude jumps between
    ``rpm`` and the next speed ``to_rpm`` of the branch's sweep, which lands on another
    solution (``to_converged`` False: on no periodic orbit). ``attrs["branch_ends"]``
    is a list of dicts ``{"system", <varied parameters>, "branch", "rpm" (the last
    orbit), "kind", "at_rpm", "multiplier_real", "multiplier_imag"}``. ``attrs["units"]`` maps
    every column to its unit. ``attrs["segments"]``: ``{"per_branch", "joining_solves"}``
    (solves spent joining the segments).
    """
    run = plan_continuation(systems, rpm, vary=vary, direction=direction, method=method,
                            model=model, middle=middle, shooting=shooting, segments=segments,
                            **settings)
    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValidationError("threads", threads, "must be >= 1")
    return sweep_lines(run, run.grid, threads=threads, progress=progress, stop=stop)


@dataclasses.dataclass(frozen=True)
class ContinuationRun:
    """A validated continuation sweep: its grid (lines of ``n_rpm`` consecutive rows,
    one per system variant) and what every line is swept with. ``segments`` (speed
    segments per branch) is fixed here, from the whole grid, so that a chunk of its
    lines run on its own (:func:`sweep_lines`, a task of :mod:`dytem_fast.store`) gives
    the rows the whole sweep gives."""

    grid: object  # dytem_fast.sweeper.Grid
    direction: str
    middle: bool
    opts: ShootingOptions
    settings: Settings
    n_rpm: int
    segments: int

    @property
    def directions(self) -> list[str]:
        return {"both": ["up", "down"]}.get(self.direction, [self.direction])


def plan_continuation(systems, rpm, *, vary=None, direction: str = "both", method="ste",
                      model="dytem", middle: bool = True, shooting: dict | None = None,
                      segments: int | None = None, **settings) -> ContinuationRun:
    """Check the arguments of :func:`continuation_sweep` (less ``threads``,
    ``progress``, ``stop``) and build its grid: everything but the run."""
    checked = check_continuation(direction, bool(middle) if isinstance(middle, np.bool_) else middle,
                                 int(segments) if isinstance(segments, np.integer) else segments,
                                 shooting)  # the one place continuation options are checked
    start = settings.pop("start", "shooting")
    if start != "shooting":
        raise ValidationError("start", start, "continuation sweeps use start = \"shooting\"")
    opts = ShootingOptions.from_any(checked["shooting"])
    unknown = set(settings) - set(Settings.__dataclass_fields__)
    if unknown:
        key = sorted(unknown)[0]
        raise ValidationError(key, settings[key], "unknown setting")
    run_set = Settings(start="shooting", **settings)
    grid = build_grid(systems, rpm, vary=vary, settings=run_set, method=method, model=model)
    n_rpm = int(np.atleast_1d(np.asarray(rpm, dtype=float)).size)
    n_dirs = 2 if direction == "both" else 1
    n_seg = _segments((grid.size // n_rpm) * n_dirs, n_rpm, segments)
    return ContinuationRun(grid, direction, bool(middle), opts, run_set, n_rpm, n_seg)


def _branch_tasks(run: ContinuationRun, grid) -> tuple[list, list]:
    """The branches of ``grid`` (direction, grid rows in sweep order: every line in
    each direction) and the tasks (direction, rows of one speed segment), segment by
    segment of each branch."""
    n_rpm = run.n_rpm
    speeds = grid.labels["rpm"].to_numpy()
    branches = []
    for line in range(grid.size // n_rpm):
        rows = np.arange(line * n_rpm, (line + 1) * n_rpm)
        asc = rows[np.argsort(speeds[rows], kind="stable")]
        for d in run.directions:
            branches.append((d, asc[::-1] if d == "down" else asc))
    tasks = []
    for d, rows in branches:
        tasks.extend((d, seg) for seg in np.array_split(rows, run.segments))
    return branches, tasks


def sweep_lines(run: ContinuationRun, grid, *, threads: int,
                progress: Callable[[int, int], None] | None = None,
                stop: threading.Event | None = None) -> pd.DataFrame:
    """The table of :func:`continuation_sweep` for ``grid``: ``run.grid`` or a chunk of
    whole lines of it (:meth:`~dytem_fast.sweeper.Grid.chunk`; every line is swept on
    its own, so a chunk's rows are the whole sweep's rows of its lines, bit for bit).
    With ``stop`` set the lines end at their next speed and the table is incomplete
    (the caller checks ``stop``)."""
    branches, tasks = _branch_tasks(run, grid)
    n_seg = run.segments
    # costliest first (the kernel's cost model), so no core idles at the end
    cost = grid.cost()
    order = sorted(range(len(tasks)), key=lambda t: -float(cost[tasks[t][1]].sum()))
    total = grid.size * len(run.directions)
    done = [0]
    lock = threading.Lock()

    def tick():
        with lock:
            done[0] += 1
            if progress:
                progress(done[0], total)

    if stop is None:  # Ctrl-C on several threads sets it (_parallel): the branches end
        stop = threading.Event()

    def work(t, pool):
        d, rows = tasks[t]
        return _branch(grid, rows, d, run.settings, run.opts, stop, tick, pool)

    if progress:
        progress(0, total)
    results = dict(zip(order, _parallel(work, order, threads, stop)))
    segs = [[(tasks[t][1], results[t]) for t in range(b * n_seg, (b + 1) * n_seg)]
            for b in range(len(branches))]

    def join(b, pool):
        return _join(grid, segs[b], branches[b][0], run.settings, run.opts, stop, pool)

    rows: list[_Row] = []
    jumps_raw: list[dict] = []
    redone = 0
    if n_seg > 1:
        joined = _parallel(join, list(range(len(branches))), threads, stop)
    else:
        joined = [(seg[0][1][0], seg[0][1][1], 0) for seg in segs]
    for res in joined:
        rows.extend(res[0])
        jumps_raw.extend(res[1])
        redone += res[2]
    coexist, middles = _coexisting(run, grid, rows, threads, stop)
    rows.extend(middles)
    rows.sort(key=lambda r: (r.index, BRANCH_ORDER[r.branch]))
    df = _frame(grid, rows, coexist, jumps_raw)
    df.attrs["segments"] = {"per_branch": n_seg, "joining_solves": redone}
    return df


def _coexisting(run: ContinuationRun, grid, rows: list[_Row], threads: int,
                stop: threading.Event | None = None):
    """(coexisting flag per grid row, the middle orbits found) of a sweep "both"."""
    coexist = np.zeros(grid.size, bool)
    middles: list[_Row] = []
    if run.direction != "both":
        return coexist, middles
    n_rpm = run.n_rpm
    speeds = grid.labels["rpm"].to_numpy()
    ups = {r.index: r for r in rows if r.branch == "up"}
    downs = {r.index: r for r in rows if r.branch == "down"}
    for i in ups.keys() & downs.keys():
        coexist[i] = _distinct(ups[i], downs[i], float(grid.vw0[grid.variant[i]]))
    if run.middle and not (stop is not None and stop.is_set()):  # interrupted: no middle
        per_line: dict[int, list[int]] = {}
        for i in np.flatnonzero(coexist):
            per_line.setdefault(int(i) // n_rpm, []).append(int(i))
        mtasks = [sorted(v, key=lambda i: speeds[i]) for _, v in sorted(per_line.items())]

        def mwork(idx, pool):
            return _middle(grid, ups, downs, idx, run.settings, run.opts, pool)

        for f in _parallel(mwork, mtasks, threads):
            middles.extend(f)
    return coexist, middles


def empty_frame(grid) -> pd.DataFrame:
    """The table of :func:`continuation_sweep` of no row, typed as every other (the
    schema of a sweep's parts, :mod:`dytem_fast.store`)."""
    return _frame(grid, [], np.zeros(grid.size, bool), [])


def _frame(grid, rows: list[_Row], coexist: np.ndarray, jumps_raw: list[dict]) -> pd.DataFrame:
    idx = np.array([r.index for r in rows], dtype=np.int64)
    expanded = grid.subset(idx)
    red = np.array([r.out.red for r in rows]).reshape(len(rows), grid.settings.reduction_size)
    status = np.array([r.out.status for r in rows], dtype=np.int64)
    df = results_frame(expanded, red, status)
    conv = np.array([r.out.converged for r in rows], bool)
    df["settled"] = df["settled"].to_numpy() | conv
    df.insert(df.columns.get_loc("rpm"), "branch",
              pd.Categorical([r.branch for r in rows], categories=list(BRANCH_ORDER)))
    df["converged"] = conv
    df["newton_iterations"] = np.array([r.out.iterations for r in rows], dtype=np.int64)
    df["shooting_residual"] = np.array([r.out.residual for r in rows], float)
    df["floquet_max"] = np.array([r.out.floquet_max for r in rows], float)
    df["stable"] = pd.array([r.out.stable for r in rows], dtype="boolean")
    df["orbit_cycles"] = np.array([r.out.cycles for r in rows], dtype=np.int64)
    tcyc = [table_period_cycles(grid.table(r.index)[2]) for r in rows]
    df["response"] = pd.array([response_type(r.out, c) for r, c in zip(rows, tcyc)],
                              dtype="string")
    df["coexisting"] = coexist[idx]
    df["jump"] = np.array([r.jump for r in rows], bool)
    df["branch_end"] = pd.array([r.end for r in rows], dtype="string")
    df["branch_end_rpm"] = np.array([r.end_rpm for r in rows], float)
    old = df["message"].astype(str).tolist()  # the kernel status message (empty: ok)
    df["message"] = pd.array(["; ".join(x for x in (r.out.message, o) if x)
                              for r, o in zip(rows, old)], dtype="string")
    df.attrs["units"] = column_units(df)
    # z(0) of every row's orbit (or the end state of its time march), SI, in memory only:
    # a start for further runs (e.g. a time march from one branch)
    df.attrs["orbit_states"] = np.array([r.out.end_state for r in rows]).reshape(len(rows), 12)
    df.attrs["grid_rows"] = idx  # the grid point of every row (dytem_fast.store: its parts)
    # jump speeds, labelled like the rows
    by_key = {(r.index, r.branch): r for r in rows}
    pos = {(r.index, r.branch): k for k, r in enumerate(rows)}  # the row of df
    label_cols = [c for c in grid.labels.columns if c not in ("model", "method", "rpm",
                                                              "mesh_frequency")]
    jumps = []
    df_pinion = df["df_pinion"].to_numpy()

    def df_of(i, b):
        return float(df_pinion[pos[(i, b)]])

    for j in sorted(jumps_raw, key=lambda j: (j["row"], BRANCH_ORDER[j["branch"]])):
        lab = grid.labels.iloc[j["row"]]
        entry = {c: (lab[c].item() if hasattr(lab[c], "item") else lab[c]) for c in label_cols}
        entry.update(branch=j["branch"], rpm=j["rpm"], to_rpm=j["to_rpm"],
                     df_pinion_from=df_of(j["row"], j["branch"]),
                     df_pinion_to=df_of(j["to_row"], j["branch"]),
                     to_converged=bool(by_key[(j["to_row"], j["branch"])].out.converged))
        jumps.append(entry)
    df.attrs["jump_speeds"] = jumps
    ends = []
    for r in sorted((r for r in rows if r.end is not None),
                    key=lambda r: (r.index, BRANCH_ORDER[r.branch])):
        lab = grid.labels.iloc[r.index]
        entry = {c: (lab[c].item() if hasattr(lab[c], "item") else lab[c]) for c in label_cols}
        entry.update(branch=r.branch, rpm=float(lab["rpm"]), kind=r.end, at_rpm=r.end_rpm,
                     multiplier_real=float(np.real(r.end_mu)),
                     multiplier_imag=float(np.imag(r.end_mu)))
        ends.append(entry)
    df.attrs["branch_ends"] = ends
    return df
