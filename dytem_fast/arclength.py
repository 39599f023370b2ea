"""Pseudo-arclength continuation of periodic orbits in speed, and how branches end.

**What and why.** The quasi-static sweeps of :mod:`dytem_fast.continuation` step the
speed and solve for the orbit at each speed (natural-parameter continuation): they
cannot pass a fold, where the branch turns back in speed and the orbit at the next speed
does not exist. Here the speed is an unknown. A point of the branch is x = (u, r): the
reduced state u of the orbit (:mod:`dytem_fast.shooting`, energy units) and the scaled
speed r = rpm / RPM_UNIT, a root of

    F(u, r) = G^k(u; r) - u = 0          (n equations, n + 1 unknowns)

with G^k the k-period map. The branch is followed by Keller's pseudo-arclength method
(H. B. Keller, "Numerical solution of bifurcation and nonlinear eigenvalue problems",
in Applications of Bifurcation Theory, Academic Press 1977; R. Seydel, Practical
Bifurcation and Stability Analysis, 3rd ed., Springer 2010, sections 4.4-4.5): from a
point x_j with unit tangent t_j (the null vector of [DG - I, G_r], oriented as the last
one), the predictor is x_j + ds t_j, and Newton corrects it on the bordered system

    [ DG - I   G_r ] [du]   [ -F                      ]
    [   t_j^T      ] [dr] = [ -t_j . (x - x_j - ds t_j) ]

which stays regular at a fold (there G_r is outside the range of DG - I), so one pass
goes round the fold and on along the unstable branch. DG is the finite-difference
Jacobian of the period map (:meth:`PeriodMap.jacobian`, n runs of k periods), G_r a
forward difference in speed (one run); the Jacobian of the last point is the corrector's
first (chord) matrix and is renewed at an iterate where the residual does not halve.
The Jacobian at each converged point gives its Floquet multipliers (its eigenvalues) and
the next tangent (the bordered solve with the right-hand side (0, 1)); a corrector
that needs more than MAX_RENEWALS fresh Jacobians has failed. Step control:
ds grows by STEP_GROW after a corrector of at most two iterations, shrinks by
STEP_SHRINK after one of more than four, and is halved and retried where the corrector
fails (down to ``ds_min``; then the first step and twice it are tried, to step over a
kink of the period map where a contact grazes).

**Branch ends** (test functions on the multipliers of successive points; Seydel ch. 5,
Kuznetsov, Elements of Applied Bifurcation Theory, 3rd ed. 2004, ch. 4 and 7):

* ``fold``: a real multiplier crosses +1 and the speed turns back (the tangent's speed
  component changes sign); a real +1 crossing without the turn is a ``branch-point``;
* ``period-doubling``: a real multiplier crosses -1;
* ``neimark-sacker``: a complex pair crosses the unit circle (a torus is born; the
  response beside it is quasi-periodic, not periodic).

A crossing between two points is located by regula falsi on the crossing multiplier
(|mu| - 1, or mu -/+ 1 for the real ones) along the arc: each refinement is a corrector
at the interpolated arclength (REFINE of them), and the speed reported is that of the
refined point; for a fold, the turning point of the quadratic through the last three
points when it is closer.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .bifurcations import (BRANCH_END_KINDS, COMPLEX_TOL, TESTS, BranchEnd,  # noqa: F401
                           _crossing_multiplier, crossing_kinds, interpolate_crossing)
from .kernel import layout as L
from .options import ShootingOptions
from .periodmap import PeriodMap, Reduction, floquet

#: rpm per unit of the scaled speed r in the arclength metric |du|^2 + |dr|^2. A step of
#: System A's branches moves u by about 1e-3 to 1e-2 energy units per rpm, so with 100
#: rpm a unit both parts of the tangent count.
RPM_UNIT = 100.0
#: forward-difference step of G_r, in units of r (0.1 rpm)
SPEED_FD = 1e-3
#: step control of the arclength ds (see the module docstring)
STEP_GROW, STEP_SHRINK = 1.4, 0.6
#: corrector iterations at most per point
CORRECTOR_ITERATIONS = 10
#: Jacobian renewals at most per corrector (each costs n + 1 runs)
MAX_RENEWALS = 3
#: regula-falsi refinements of a located crossing
REFINE = 3


@dataclasses.dataclass
class ArcPoint:
    """One converged orbit of the branch: speed, reduced state, the one-period run's
    reductions, the Jacobian blocks (DG, G_r), unit tangent, arclength, multipliers."""

    rpm: float
    u: np.ndarray
    red: np.ndarray
    dg: np.ndarray
    gr: np.ndarray
    tangent: np.ndarray
    s: float
    iterations: int
    residual: float
    multipliers: np.ndarray
    floquet_max: float

    @property
    def stable(self) -> bool:
        return bool(self.floquet_max < 1.0)

    @property
    def x(self) -> np.ndarray:
        return np.append(self.u, self.rpm / RPM_UNIT)


class SpeedMaps:
    """The k-period map G(u; rpm) of one system at any speed: the kernel parameter
    vector ``p`` (taken at ``rpm_ref``) with the mesh frequency, the only speed-dependent
    entry (``pack.params_vector``: z1 n / 60), scaled to the speed. At ``rpm_ref`` the
    map is exactly the one :mod:`dytem_fast.continuation` uses. Counts every run."""

    def __init__(self, p, table, settings, space: Reduction, cycles: int, rpm_ref: float,
                 fd_step: float = 1e-3, pool=None):
        self.p, self.table, self.settings, self.space = p, table, settings, space
        self.cycles, self.rpm_ref = int(cycles), float(rpm_ref)
        self.fd_step, self.pool = fd_step, pool
        self.counter = PeriodMap(p, table, settings, space, cycles, fd_step, pool)  # totals

    def at(self, rpm: float) -> PeriodMap:
        p = self.p
        if rpm != self.rpm_ref:
            p = self.p.copy()
            p[L.P_FMESH] = self.p[L.P_FMESH] * (rpm / self.rpm_ref)
        return PeriodMap(p, self.table, self.settings, self.space, self.cycles, self.fd_step,
                         self.pool)

    def _add(self, pm: PeriodMap) -> None:
        c = self.counter
        c.runs += pm.runs
        c.steps += pm.steps
        c.rejected += pm.rejected
        c.nfev += pm.nfev
        c.events += pm.events
        c.max_err = max(c.max_err, pm.max_err)

    def value(self, u, rpm):
        """(G(u; rpm), reductions of the run, status)."""
        pm = self.at(rpm)
        out = pm(u)
        self._add(pm)
        return out

    def jacobian(self, u, rpm, g):
        """(DG, G_r) at (u, rpm) with g = G(u; rpm), or None where a run fails."""
        pm = self.at(rpm)
        dg = pm.jacobian(u, g)
        self._add(pm)
        if dg is None:
            return None
        g2, _, st = self.value(u, rpm + SPEED_FD * RPM_UNIT)
        if st != L.OK:
            return None
        return dg, (g2 - g) / SPEED_FD


def _bordered(dg, gr, t):
    n = dg.shape[0]
    a = np.zeros((n + 1, n + 1))
    a[:n, :n] = dg - np.eye(n)
    a[:n, n] = gr
    a[n] = t
    return a


def tangent(dg, gr, t_prev) -> np.ndarray:
    """Unit null vector of [DG - I, G_r], oriented along ``t_prev``."""
    n = dg.shape[0]
    rhs = np.zeros(n + 1)
    rhs[n] = 1.0
    t = np.linalg.lstsq(_bordered(dg, gr, t_prev), rhs, rcond=None)[0]
    t /= np.linalg.norm(t)
    return t if float(t @ t_prev) >= 0 else -t


def make_point(maps: SpeedMaps, u, rpm, g, red, t_prev, s, iterations, residual,
               jac=None) -> ArcPoint | None:
    """The ArcPoint of a converged orbit: the Jacobian there (``jac``, else fresh), its
    multipliers and the tangent (oriented along ``t_prev``)."""
    jac = jac if jac is not None else maps.jacobian(u, rpm, g)
    if jac is None:
        return None
    dg, gr = jac
    mu, mmax = floquet(dg)
    return ArcPoint(float(rpm), np.array(u, float), red.copy(), dg, gr,
                    tangent(dg, gr, t_prev), float(s), int(iterations), float(residual), mu,
                    mmax)


def correct(maps: SpeedMaps, a: ArcPoint, ds: float, opts: ShootingOptions) -> ArcPoint | None:
    """The point at arclength ``ds`` from ``a`` along its tangent (module docstring), or
    None where the corrector does not converge."""
    n = a.u.size
    xp = a.x + ds * a.tangent
    x = xp.copy()
    dg, gr = a.dg, a.gr
    last = math.inf
    renewals = 0
    for it in range(CORRECTOR_ITERATIONS + 1):
        u, rpm = x[:n], x[n] * RPM_UNIT
        if not rpm > 0:
            return None
        g, red, st = maps.value(u, rpm)
        if st != L.OK:
            return None
        f = g - u
        h = float(a.tangent @ (x - xp))
        res = float(np.linalg.norm(f))
        if res <= opts.tol and abs(h) <= opts.tol:
            return make_point(maps, u, rpm, g, red, a.tangent, a.s + ds, it, res)
        if it == CORRECTOR_ITERATIONS:
            return None
        if res > 0.5 * last:  # the chord matrix does not contract: renew it here
            renewals += 1
            if renewals > MAX_RENEWALS:  # Newton stalls (a kink of the map): give up
                return None
            jac = maps.jacobian(u, rpm, g)
            if jac is None:
                return None
            dg, gr = jac
        last = res
        dx = np.linalg.lstsq(_bordered(dg, gr, a.tangent), -np.append(f, h), rcond=None)[0]
        norm = float(np.linalg.norm(dx))
        if norm > opts.trust_radius:
            dx *= opts.trust_radius / norm
        x = x + dx
    return None


def crossings(a: ArcPoint, b: ArcPoint) -> list[str]:
    """Test functions that change sign between two successive points (their kinds)."""
    return crossing_kinds(a.multipliers, b.multipliers)


def locate(maps: SpeedMaps, a: ArcPoint, b: ArcPoint, kind: str, opts: ShootingOptions,
           prev: ArcPoint | None = None, after: int = 0, refine: int = REFINE) -> BranchEnd:
    """Locate the crossing of ``kind`` between points a and b (module docstring), with
    ``refine`` regula-falsi correctors."""
    fn = TESTS[kind]
    lo, hi = a, b
    flo, fhi = fn(lo.multipliers), fn(hi.multipliers)
    best = lo if abs(flo) <= abs(fhi) else hi
    for _ in range(refine):
        w = flo / (flo - fhi)
        if not 0.0 < w < 1.0:
            break
        c = correct(maps, lo, w * (hi.s - lo.s), opts)
        if c is None:
            break
        fc = fn(c.multipliers)
        if not np.isfinite(fc):
            break
        best = c
        if (fc < 0) == (flo < 0):
            lo, flo = c, fc
        else:
            hi, fhi = c, fc
    rpm = best.rpm
    if kind == "fold" and a.tangent[-1] * b.tangent[-1] < 0:
        kind_ = "fold"
        pts = [p for p in (prev, a, b) if p is not None]
        if len(pts) == 3:  # the turning point of rpm(s) through the last three points
            s = np.array([p.s for p in pts])
            r = np.array([p.rpm for p in pts])
            c2, c1, _ = np.polyfit(s - s[1], r, 2)
            if c2 != 0:
                s_turn = -c1 / (2 * c2)
                if s[0] - s[1] <= s_turn <= s[2] - s[1]:
                    rpm_turn = float(np.polyval([c2, c1, _], s_turn))
                    rpm = rpm_turn if abs(rpm_turn - rpm) < abs(b.rpm - a.rpm) else rpm
    elif kind == "fold":
        kind_ = "branch-point"
    else:
        kind_ = kind
    return BranchEnd(kind_, float(rpm), float(best.s),
                     _crossing_multiplier(kind, best.multipliers), after)


# ---------------------------------------------------------------- the arc
@dataclasses.dataclass
class Arc:
    """A traced branch: its points (in arc order), the located branch ends, and why the
    trace stopped."""

    points: list
    ends: list
    reason: str


def trace(maps: SpeedMaps, first: ArcPoint, *, rpm_min: float, rpm_max: float,
          ds: float, ds_min: float | None = None, ds_max: float | None = None,
          max_points: int = 400, opts: ShootingOptions | None = None,
          stop_at_end: bool = False, stop=None, refine: int = REFINE,
          step_over: bool = True) -> Arc:
    """Follow the branch from ``first`` (a converged ArcPoint whose tangent points the
    way to go) until the speed leaves [rpm_min, rpm_max], ``max_points`` are taken, the
    corrector fails at ``ds_min``, or (``stop_at_end``) the first branch end is located.
    ``stop``: an optional threading.Event read before each point. ``refine``:
    regula-falsi correctors per located crossing. ``step_over``: where the corrector
    fails at the smallest step, try the first step and twice it before giving up."""
    opts = opts or ShootingOptions()
    ds0 = ds
    ds_min = ds / 64 if ds_min is None else ds_min
    ds_max = 8 * ds if ds_max is None else ds_max
    pts = [first]
    ends: list[BranchEnd] = []
    reason = f"{max_points} points"
    while len(pts) < max_points:
        if stop is not None and stop.is_set():
            reason = "stopped"
            break
        a = pts[-1]
        b = correct(maps, a, ds, opts)
        if b is None and ds * 0.5 >= ds_min:
            ds *= 0.5
            continue
        if b is None and not step_over:
            reason = "the corrector failed at the smallest step"
            break
        if b is None:
            # the corrector fails at every small step: the period map is not smooth here
            # (e.g. a contact that grazes: a switch appears in the cycle), and Newton
            # stalls on its kink; step over it with the first step, then twice that
            for far in (ds0, 2 * ds0):
                b = correct(maps, a, far, opts)
                if b is not None:
                    ds = far
                    break
            if b is None:
                reason = "the corrector failed at the smallest step and at longer ones"
                break
        ds = min(ds_max, ds * STEP_GROW) if b.iterations <= 2 else (
            max(ds_min, ds * STEP_SHRINK) if b.iterations > 4 else ds)
        for kind in crossings(a, b):
            ends.append(locate(maps, a, b, kind, opts, pts[-2] if len(pts) > 1 else None,
                               len(pts) - 1, refine))
        pts.append(b)
        if not rpm_min <= b.rpm <= rpm_max:
            reason = "the speed left the range"
            break
        if stop_at_end and ends:
            reason = "branch end located"
            break
    return Arc(pts, ends, reason)


def start_point(maps: SpeedMaps, u, rpm: float, direction: float, opts: ShootingOptions,
                jac=None) -> ArcPoint | None:
    """The ArcPoint of a converged orbit u at ``rpm``, its tangent oriented so that the
    speed moves with the sign of ``direction`` (the tangent's null vector from the
    Jacobian there)."""
    g, red, st = maps.value(u, rpm)
    if st != L.OK:
        return None
    t0 = np.zeros(u.size + 1)
    t0[-1] = 1.0 if direction >= 0 else -1.0
    return make_point(maps, u, rpm, g, red, t0, 0.0, 0, float(np.linalg.norm(g - u)), jac)


def solutions_at(maps: SpeedMaps, arc: Arc, rpm: float, opts: ShootingOptions | None = None):
    """Every orbit of the traced branch at speed ``rpm``: the arc's crossings of that
    speed (linear interpolation between the two points either side), each polished by
    Newton on the period map at exactly ``rpm``. Returns a list of
    :class:`~dytem_fast.periodmap.NewtonResult` (converged ones), in arc order."""
    from .periodmap import newton

    opts = opts or ShootingOptions()
    pm = maps.at(rpm)
    found = []
    pts = arc.points
    for a, b in zip(pts[:-1], pts[1:]):
        if (a.rpm - rpm) * (b.rpm - rpm) > 0 or a.rpm == b.rpm:
            continue
        if b.rpm == rpm and b is not pts[-1]:
            continue  # counted once, as the start of the next interval
        w = (rpm - a.rpm) / (b.rpm - a.rpm)
        res = newton(pm, a.u + w * (b.u - a.u), opts, a.dg)
        if res.converged:
            found.append(res)
    maps._add(pm)
    return found


def arclength_continuation(system, rpm_start: float, *, rpm_min: float, rpm_max: float,
                           direction: str = "up", step: float = 50.0, max_points: int = 400,
                           guess=None, shooting=None, method: str = "ste",
                           model: str = "dytem", **settings):
    """Trace the branch of periodic orbits through ``rpm_start`` by pseudo-arclength
    continuation in speed (module docstring), in one pass through folds and along the
    unstable parts, until the speed leaves [rpm_min, rpm_max] or ``max_points`` points.

    The first orbit is found by :func:`dytem_fast.shooting.solve` at ``rpm_start`` from
    ``guess`` (a state z(0), 12 SI values; default the static state), with its fallback
    (a time march, period-k orbits): the branch is then that orbit's, on the k-period
    map. direction: ``"up"`` or ``"down"``, the way the speed moves from the start.
    step: the first speed step (rpm); the arclength steps adapt, up to 4 times the
    first. settings: the run settings of :func:`dytem_fast.simulate`.

    Returns a DataFrame, one row per point in arc order: ``arclength`` (in the scaled
    metric, RPM_UNIT rpm = 1 energy unit), ``rpm``, every metric of a shooting row over
    one orbit period (``df_pinion``, ``max_mesh_force``, ...), ``shooting_residual``,
    ``corrector_iterations``, ``floquet_max``, ``stable``, ``orbit_cycles``,
    ``response``. ``attrs["branch_ends"]``: the located bifurcations, dicts ``{"kind",
    "rpm", "s", "multiplier_real", "multiplier_imag"}`` (kinds ``fold``,
    ``branch-point``, ``period-doubling``, ``neimark-sacker``); ``attrs["orbit_states"]``
    (rows x 12, SI) the z(0) of each point; ``attrs["stop_reason"]``; ``attrs["arc"]``
    and ``attrs["maps"]`` (in memory, for :func:`solutions_at`).
    """
    import pandas as pd

    from .errors import ValidationError
    from .kernel.pack import check_rpm, initial_state, params_vector, table_arrays
    from .options import Settings
    from .periodmap import reduction
    from .shooting import solve, table_period_cycles
    from .simulation import point_metrics

    if direction not in ("up", "down"):
        raise ValidationError("direction", direction, "must be up or down")
    for key, v in (("step", step), ("rpm_min", rpm_min), ("rpm_max", rpm_max)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValidationError(key, v, "must be a finite number > 0")
    if not rpm_min <= rpm_start <= rpm_max:
        raise ValidationError("rpm_start", rpm_start, f"must lie in [rpm_min, rpm_max] = "
                              f"[{rpm_min:g}, {rpm_max:g}]")
    if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 2:
        raise ValidationError("max_points", max_points, "must be a whole number >= 2")
    opts = ShootingOptions.from_any(shooting)
    rpm_start = check_rpm(rpm_start)
    st = Settings(start="shooting", method=method, model=model, **settings)
    p = params_vector(system, rpm_start, st)
    base = initial_state(system, st)
    table = table_arrays(system.mesh)
    space = reduction(p, base)
    first = solve(p, table, st, base, opts, guesses=[base if guess is None else guess],
                  space=space)
    if not first.converged:
        raise ValidationError("rpm_start", rpm_start, "no periodic orbit found there to "
                              f"continue ({first.message})")
    maps = SpeedMaps(p, table, st, space, first.orbit.cycles, rpm_start, opts.fd_step)
    sign = 1.0 if direction == "up" else -1.0
    a = start_point(maps, first.orbit.u, rpm_start, sign, opts)
    if a is None:
        raise ValidationError("rpm_start", rpm_start, "the period map fails at the orbit")
    ds = step / RPM_UNIT
    arc = trace(maps, a, rpm_min=rpm_min, rpm_max=rpm_max, ds=ds, ds_max=4 * ds,
                max_points=max_points, opts=opts)
    tcyc = table_period_cycles(table[2]) or 1
    rows = []
    for q in arc.points:
        m = point_metrics(system, st, q.red, L.OK)
        m.pop("settled", None)
        m.pop("settle_change", None)
        rows.append({"arclength": q.s, "rpm": q.rpm, **m, "shooting_residual": q.residual,
                     "corrector_iterations": q.iterations, "floquet_max": q.floquet_max,
                     "stable": q.stable, "orbit_cycles": maps.cycles,
                     "response": f"period-{maps.cycles // tcyc}"})
    df = pd.DataFrame(rows)
    df.attrs["branch_ends"] = [e.as_dict() for e in arc.ends]
    df.attrs["orbit_states"] = np.array([space.state(q.u) for q in arc.points])
    df.attrs["stop_reason"] = arc.reason
    df.attrs["arc"] = arc
    df.attrs["maps"] = maps
    return df
