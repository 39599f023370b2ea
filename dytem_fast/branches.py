"""One branch of a sweep by shooting and continuation (:mod:`dytem_fast.continuation`):
speed by speed from the previous orbits (the secant predictor, the continuation
distance), where and how the branch ends (:mod:`dytem_fast.arclength` locates the
bifurcation), where the amplitude jumps, the join of a branch's speed segments, and
the middle orbits between two coexisting branches."""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np

from .kernel import layout as L
from .options import Settings, ShootingOptions
from .periodmap import reduction
from .shooting import Outcome, solve, table_period_cycles


#: distance from the predicted orbit (energy units of the reduced coordinates, i.e. the
#: deviation's energy relative to the static mesh strain energy, square-rooted) beyond
#: which a converged orbit is taken as another branch, not the continuation.
JUMP_TOLERANCE = 0.05


#: two orbits at one speed are different steady states when their reduced coordinates
#: differ by more than this (energy units), or (where one was not found by shooting)
#: their max or min mesh force differ by more than this fraction of W0.
COEXIST_TOLERANCE = 1e-2


#: a step of a sweep off a branch of orbits (where a branch ended, or from a row without
#: a periodic orbit) is a jump when the maximum mesh force changes by more than this
#: fraction of W0 and by more than JUMP_CONTRAST times the step before it (System A's
#: branches change it by <= 0.07 W0 per 50 rpm, its jumps by 1.6 and 5.2 W0)
JUMP_AMPLITUDE = 0.25


JUMP_CONTRAST = 2.5


#: points of the arclength continuation that locates a branch end at most (between the
#: last orbit of the branch and the next speed, in steps of a quarter to a half of the
#: speed step; near a fold the steps shrink) and its regula-falsi refinements (each a corrector and a
#: Jacobian: one keeps the cost near that of a few continued points; the speed is then
#: good to a few rpm on 50 rpm steps)
END_POINTS = 40


END_REFINE = 1


@dataclasses.dataclass
class _Row:
    index: int  # grid row
    branch: str
    out: Outcome
    jump: bool = False
    u: np.ndarray | None = None
    #: the last orbit of a branch of periodic orbits: how the branch ends (a kind of
    #: dytem_fast.arclength.BRANCH_END_KINDS, or "ended"), the located speed and the
    #: crossing multiplier
    end: str | None = None
    end_rpm: float = math.nan
    end_mu: complex = complex(math.nan)
    #: the continuation state after this row: speeds and reduced coordinates of the
    #: (up to two) last stable orbits of the branch (what the next speed starts from)
    hist_r: tuple = ()
    hist_u: tuple = ()


@dataclasses.dataclass
class _Tail:
    """What continuation carries from one speed to the next: the last row and the
    reduced coordinates and speeds of the (up to two) last orbits of the current branch."""
    prev: _Row | None = None
    hist_u: list = dataclasses.field(default_factory=list)
    hist_r: list = dataclasses.field(default_factory=list)


def _same_orbit(a: _Row, b: _Row) -> bool:
    """Two rows of one grid point are the same stable periodic orbit."""
    return bool(a.out.converged and b.out.converged and a.out.stable and b.out.stable
                and a.u is not None and b.u is not None
                and float(np.linalg.norm(a.u - b.u)) <= COEXIST_TOLERANCE)


def _same_state(a: _Row, b: _Row) -> bool:
    """Two runs through one grid point carry on from there alike: the same stable orbit
    and the same continuation history (speeds and orbits), so that the rows one of them
    computed after it are those the other would compute (to the Newton tolerance). The
    same orbit alone is not enough: a fresh start's second speed is continued from one
    orbit only, with no distance test, and would hide a jump there."""
    return bool(_same_orbit(a, b) and a.hist_r == b.hist_r
                and all(float(np.linalg.norm(x - y)) <= COEXIST_TOLERANCE
                        for x, y in zip(a.hist_u, b.hist_u)))


def _branch(grid, rows: np.ndarray, branch: str, settings: Settings, opts: ShootingOptions,
            stop: threading.Event | None, tick, pool=None, tail: _Tail | None = None,
            rejoin: dict | None = None) -> tuple[list[_Row], list[dict], _Tail, int | None]:
    """Sweep grid rows ``rows`` (already in sweep order) as one branch, continuing from
    ``tail`` (a fresh start from the static state without one). Returns the rows, the
    jumps, the tail after the last row and, with ``rejoin`` (grid row -> the row another
    run computed there), the grid row where the branch met that run in the same
    continuation state (:func:`_same_state`; the run stops there, that row is not among
    those returned) or None."""
    out_rows: list[_Row] = []
    jumps: list[dict] = []
    tail = _Tail() if tail is None else tail
    prev0 = tail.prev
    hist_u: list[np.ndarray] = list(tail.hist_u)  # reduced coordinates of the branch's orbits
    hist_r: list[float] = list(tail.hist_r)
    if len(rows) == 0:
        return out_rows, jumps, tail, None
    # one line of the grid: one system variant, so the static state, the mesh table and
    # the reduced coordinates (which do not depend on the speed) are the same for all rows
    base = grid.y0(rows[0])
    table = grid.table(rows[0])
    ncyc = table_period_cycles(table[2])
    space = reduction(grid.point_params(rows[0]), base)
    speeds = grid.labels["rpm"].to_numpy()
    for i in rows:
        if stop is not None and stop.is_set():
            break
        p = grid.point_params(i)
        rpm = float(speeds[i])
        prev = out_rows[-1] if out_rows else prev0
        if branch == "none" or prev is None:
            res = solve(p, table, settings, base, opts, guesses=[base], march_from=base,
                        accept=lambda r, mmax: mmax < 1.0, pool=pool, space=space)
            row = _Row(int(i), branch, res, False, space.coords(res.end_state))
        else:
            guesses_u, pred, tol = _predict(hist_u, hist_r, rpm, prev)

            def accept(r, mmax, pred=pred, tol=tol):
                return mmax < 1.0 and float(np.linalg.norm(r.u - pred)) <= tol

            guesses = [space.state(g) for g in guesses_u] or [prev.out.end_state]
            orbit = prev.out.orbit
            # a period-k branch is continued on the k-period map
            period = orbit.cycles // ncyc if orbit is not None and ncyc else 1
            jac0 = orbit.monodromy if orbit is not None else None
            res = solve(p, table, settings, base, opts, guesses=guesses,
                        march_from=prev.out.end_state, jac0=jac0, accept=accept, pool=pool,
                        space=space, period=max(1, period))
            u_new = space.coords(res.end_state)
            # a branch of orbits ends where continuation had to fall back to marching and
            # did not come back to the predicted orbit
            ended = bool(res.marched and hist_u and not (
                res.converged and res.stable and float(np.linalg.norm(u_new - pred)) <= tol))
            row = _Row(int(i), branch, res, False, u_new)
            if ended:
                prev.end, prev.end_rpm, prev.end_mu = _branch_end(
                    grid, prev, rpm, res, pred, tol, settings, opts, pool, space, table)
                hist_u, hist_r = [], []
            before = out_rows[-2] if len(out_rows) >= 2 else None
            if (ended or not _on_branch(prev)) and _jumps(grid, before, prev, row):
                prev.jump = True
                jumps.append({"row": prev.index, "to_row": int(i), "branch": branch,
                              "rpm": float(speeds[prev.index]), "to_rpm": rpm})
        if row.out.converged and row.out.stable:
            hist_u.append(row.u)
            hist_r.append(rpm)
            hist_u, hist_r = hist_u[-2:], hist_r[-2:]
        else:
            hist_u, hist_r = [], []
        row.hist_r, row.hist_u = tuple(hist_r), tuple(hist_u)
        if rejoin is not None and int(i) in rejoin and _same_state(row, rejoin[int(i)]):
            return out_rows, jumps, _Tail(prev, hist_u, hist_r), int(i)
        out_rows.append(row)
        tick()
    return out_rows, jumps, _Tail(out_rows[-1] if out_rows else prev0, hist_u, hist_r), None


def _predict(hist_u: list, hist_r: list, rpm: float, prev: _Row) -> tuple[list, np.ndarray, float]:
    """(Newton's starts in reduced coordinates, the predicted orbit, the continuation
    distance) at speed ``rpm`` from the branch's last (up to two) orbits: the secant
    extrapolation of the two, then the last one; the distance is JUMP_TOLERANCE or
    twice the predicted step (infinite with one orbit: nothing to judge continuity by)."""
    guesses_u = []
    if len(hist_u) >= 2:
        f = (rpm - hist_r[-1]) / (hist_r[-1] - hist_r[-2])
        guesses_u.append(hist_u[-1] + f * (hist_u[-1] - hist_u[-2]))
    if hist_u:
        guesses_u.append(hist_u[-1])
    pred = guesses_u[0] if guesses_u else prev.u
    if len(hist_u) >= 2:
        step = float(np.linalg.norm(hist_u[-1] - hist_u[-2])) * abs(f)
        tol = max(JUMP_TOLERANCE, 2.0 * step)
    else:
        tol = math.inf
    return guesses_u, pred, tol


def _on_branch(row: _Row) -> bool:
    """The row is an orbit of a branch being continued (a converged stable orbit)."""
    return bool(row.out.converged and row.out.stable)


def _jumps(grid, before: _Row | None, prev: _Row, row: _Row) -> bool:
    """The amplitude jumps from ``prev`` to ``row`` (successive speeds of one sweep): the
    maximum mesh force changes by more than JUMP_AMPLITUDE W0 and by more than
    JUMP_CONTRAST times the change from ``before`` to ``prev`` (when known). Only asked
    where the sweep leaves a branch of orbits or moves on from a row without one, so a
    branch that ends without a change of amplitude (a torus bifurcation whose
    quasi-periodic response stays near the orbit) is not a jump; the jump is where the
    response lands on another attractor."""
    w0 = float(grid.vw0[grid.variant[row.index]])
    d = abs(float(row.out.red[L.R_MAX_W]) - float(prev.out.red[L.R_MAX_W]))
    if not np.isfinite(d) or d <= JUMP_AMPLITUDE * w0:
        return False
    if before is None:
        return True
    d_before = abs(float(prev.out.red[L.R_MAX_W]) - float(before.out.red[L.R_MAX_W]))
    return bool(not np.isfinite(d_before) or d > JUMP_CONTRAST * d_before)


def _branch_end(grid, prev: _Row, rpm_next: float, res: Outcome, pred, tol: float,
                settings: Settings, opts: ShootingOptions, pool, space,
                table) -> tuple[str, float, complex]:
    """How the branch of orbits whose last orbit is ``prev`` ends before ``rpm_next``
    (``res``: the solve there; ``pred``, ``tol``: the predicted orbit and the
    continuation distance). Returns (kind, speed, crossing multiplier):

    * where Newton at the next speed found the branch's orbit but refused it as
      unstable (``res.refused``, within ``tol`` of the prediction), the kind is the test
      function (:mod:`dytem_fast.arclength`) that changed sign between the two orbits'
      multipliers (a real +1 crossing with an orbit on both sides is a branch point,
      not a fold), located by linear interpolation of it between the two speeds: no
      extra runs;
    * else (no orbit of the branch beyond: a fold), pseudo-arclength continuation from
      the last orbit towards the next speed, in steps of a quarter of the speed step (up
      to a half, down to 1/256; END_POINTS at most, END_REFINE regula-falsi
      refinements), until a
      crossing is located; its runs are added to the counters of ``prev`` (System A's
      fold: 140 one-period runs on 50 rpm steps, 221 on 250 rpm steps, the cost of 11
      and 17 continued points);
    * ("ended", NaN, NaN) where neither finds one (e.g. the corrector stalls where the
      period map is not smooth: a contact that grazes)."""
    from .arclength import (RPM_UNIT, SpeedMaps, crossing_kinds, interpolate_crossing,
                            start_point, trace)

    nan = (math.nan, complex(math.nan))
    orbit = prev.out.orbit
    if orbit is None or prev.u is None:
        return ("ended", *nan)
    rpm0 = float(grid.labels["rpm"].to_numpy()[prev.index])
    for u, mu, cycles in res.refused:
        if cycles == orbit.cycles and float(np.linalg.norm(u - pred)) <= tol:
            kinds = crossing_kinds(orbit.multipliers, mu)
            if kinds:
                at, mult = interpolate_crossing(kinds[0], rpm0, orbit.multipliers, rpm_next, mu)
                return ("branch-point" if kinds[0] == "fold" else kinds[0], at, mult)
    delta = rpm_next - rpm0
    maps = SpeedMaps(grid.point_params(prev.index), table, settings, space, orbit.cycles, rpm0,
                     opts.fd_step, pool)
    a = start_point(maps, orbit.u, rpm0, delta, opts)
    if a is None:
        return ("ended", *nan)
    ds = abs(delta) / RPM_UNIT / 4.0
    lo, hi = min(rpm0, rpm_next) - 0.5 * abs(delta), max(rpm0, rpm_next) + 0.5 * abs(delta)
    arc = trace(maps, a, rpm_min=lo, rpm_max=hi, ds=ds, ds_max=2 * ds,
                max_points=END_POINTS,
                opts=opts, stop_at_end=True, refine=END_REFINE, step_over=False)
    _count_into(prev.out.red, maps.counter)
    if not arc.ends:
        return ("ended", *nan)
    e = arc.ends[0]
    return (e.kind, float(e.rpm), complex(e.multiplier))


def _count_into(red: np.ndarray, pm) -> None:
    """Add the run counters of ``pm`` (a PeriodMap) to a row's reductions."""
    red[L.R_STEPS] += pm.steps
    red[L.R_REJECTED] += pm.rejected
    red[L.R_NFEV] += pm.nfev
    red[L.R_EVENTS] += pm.events
    red[L.R_MAX_ERR] = max(float(red[L.R_MAX_ERR]), pm.max_err)


def _join(grid, parts: list, direction: str, settings: Settings, opts: ShootingOptions,
          stop: threading.Event | None, pool=None) -> tuple[list[_Row], list[dict], int]:
    """Join the speed segments of one branch, run in parallel each from its own fresh
    start, into the branch one sequential sweep gives: segment k is continued from the
    tail of the joined segments before it until it meets its own run in the same
    continuation state (:func:`_same_state`: usually at its second speed, two extra
    solves), and its rows from there on are kept; where it never meets them (the fresh
    start landed on the other branch of a hysteresis) the whole segment is recomputed
    by continuation. With ``stop`` set, the joined part so far is returned. Returns the
    rows, the jumps and the number of solves spent joining."""
    rows, jumps, tail, _ = parts[0][1]
    rows, jumps = list(rows), list(jumps)
    redone = 0
    for seg_rows, (old_rows, old_jumps, old_tail, _) in parts[1:]:
        if direction == "none":  # every speed on its own: nothing to join
            rows += old_rows
            jumps += old_jumps
            continue
        if stop is not None and stop.is_set():
            break
        by_index = {r.index: r for r in old_rows}
        new_rows, new_jumps, new_tail, met = _branch(grid, seg_rows, direction, settings, opts,
                                                     stop, lambda: None, pool, tail, by_index)
        redone += len(new_rows) + (met is not None)
        rows += new_rows
        jumps += new_jumps
        if met is None:
            tail = new_tail
            continue
        k = next(n for n, r in enumerate(old_rows) if r.index == met)
        rows += old_rows[k:]
        kept = {r.index for r in old_rows[k:]}
        jumps += [j for j in old_jumps if j["row"] in kept]
        tail = old_tail
    return rows, jumps, redone


def _distinct(a: _Row, b: _Row, w0: float) -> bool:
    oa, ob = a.out, b.out
    if oa.converged and ob.converged and a.u is not None and b.u is not None:
        return float(np.linalg.norm(a.u - b.u)) > COEXIST_TOLERANCE
    ra, rb = oa.red, ob.red
    d = max(abs(ra[L.R_MAX_W] - rb[L.R_MAX_W]), abs(ra[L.R_MIN_W] - rb[L.R_MIN_W]))
    return bool(np.isfinite(d) and d > COEXIST_TOLERANCE * w0)


def _middle(grid, ups: dict, downs: dict, idx: list[int], settings: Settings,
            opts: ShootingOptions, pool=None) -> list[_Row]:
    """Orbits between the coexisting up and down orbits (rows idx, by speed): Newton (no
    fallback) from the middle orbit of the neighbouring speed, else from the mean of the
    two stable orbits; an orbit equal to one of them is refused. Two passes, up then
    down in speed, so that the branch is followed from wherever it was first found."""
    mid_opts = dataclasses.replace(opts, fallback=False, subharmonic=False)
    # one line of the grid: static state, table and reduced coordinates as in _branch
    base, table = grid.y0(idx[0]), grid.table(idx[0])
    space = reduction(grid.point_params(idx[0]), base)
    found: dict[int, _Row] = {}
    tried: set[tuple[int, int | None]] = set()

    def seek(i, neighbour):
        up, dn = ups[i], downs[i]
        key = (i, None if neighbour is None else neighbour.index)
        if i in found or key in tried or not (up.out.converged and dn.out.converged):
            return
        tried.add(key)
        p = grid.point_params(i)
        guesses = [space.state(0.5 * (up.u + dn.u))]
        jac0 = None
        if neighbour is not None:
            guesses.insert(0, neighbour.out.end_state)
            jac0 = neighbour.out.orbit.monodromy

        def accept(r, mmax):
            return (float(np.linalg.norm(r.u - up.u)) > COEXIST_TOLERANCE
                    and float(np.linalg.norm(r.u - dn.u)) > COEXIST_TOLERANCE)

        res = solve(p, table, settings, base, mid_opts, guesses=guesses, jac0=jac0,
                    accept=accept, pool=pool, space=space)
        if res.converged:
            found[i] = _Row(int(i), "middle", res, False, space.coords(res.end_state))

    for order in (idx, idx[::-1]):
        prev = None
        for i in order:
            seek(i, prev)
            prev = found.get(i)
    return [found[i] for i in idx if i in found]
