"""The numerics of shooting: the symmetry-reduced coordinates of the state
(:func:`reduction`), the period map on the kernel (:class:`PeriodMap`), damped Newton on it
(:func:`newton`) and the Floquet multipliers (:func:`floquet`). The module docstring of
:mod:`dytem_fast.shooting` derives them; :func:`dytem_fast.shooting.solve` uses them for
one operating point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .interrupt import interruptible_run
from .kernel import driver, layout as L
from .modes import mesh_stiffness_matrix, pair_stiffness_matrix
from .options import Settings, ShootingOptions
from .schema import STATUS_NAMES


# ====================================================================== reduced space
@dataclass
class Reduction:
    """The symmetry-reduced coordinates z = base + embed @ u (module docstring).

    base: (12,) static state z_s. embed: (12, n). project: (n, 12), project @ embed = I,
    and project annihilates the rigid rotation angle and speed. omega: (n/2,) elastic
    natural frequencies (rad/s). e_ref: static mesh strain energy W0^2/(2k) (J).
    ok/reason: False with a reason where the reduction does not exist (more than one
    zero-frequency mode, e.g. a free shaft), so no periodic orbit can be isolated."""

    base: np.ndarray
    embed: np.ndarray
    project: np.ndarray
    omega: np.ndarray
    e_ref: float
    ok: bool = True
    reason: str = ""

    @property
    def n(self) -> int:
        return int(self.embed.shape[1])

    def state(self, u: np.ndarray) -> np.ndarray:
        return self.base + self.embed @ u

    def coords(self, z: np.ndarray) -> np.ndarray:
        return self.project @ (z - self.base)


def reduction(p: np.ndarray, base: np.ndarray) -> Reduction:
    """The reduced coordinates for the kernel parameter vector ``p`` (``pack.params_vector``)
    around the static state ``base`` (``pack.initial_state`` with the steady start)."""
    kbar = p[L.P_KBAR]
    if p[L.P_MODEL] == L.MODEL_DYTE:
        dofs = np.array([1, 2])  # th1, th2 in the 6-DOF order (thD, th1, th2, thL, y1, y2)
        mass = np.array([p[L.P_I1], p[L.P_I2]])
        stiff = pair_stiffness_matrix(kbar, p[L.P_R1], p[L.P_R2])
    else:
        dofs = np.arange(6)
        mass = np.array([p[L.P_ID], p[L.P_I1], p[L.P_I2], p[L.P_IL], p[L.P_M1], p[L.P_M2]])
        stiff = mesh_stiffness_matrix(p[L.P_KT1], p[L.P_KT2], p[L.P_K1], p[L.P_K2], kbar,
                                      p[L.P_R1], p[L.P_R2])
    mh = 1.0 / np.sqrt(mass)
    w2, v = np.linalg.eigh(mh[:, None] * stiff * mh[None, :])
    w = np.sqrt(np.clip(w2, 0.0, None))
    phi = mh[:, None] * v  # mass-normalised: phi^T M phi = I
    elastic = w > 1e-6 * w.max()
    n_rigid = int((~elastic).sum())
    e_ref = 0.5 * p[L.P_W0] ** 2 / kbar
    sq = math.sqrt(2.0 * e_ref)
    w = w[elastic]
    phi = phi[:, elastic]
    m = w.size
    embed = np.zeros((12, 2 * m))
    project = np.zeros((2 * m, 12))
    pos = 2 * dofs
    vel = 2 * dofs + 1
    for k in range(m):
        embed[pos, k] = phi[:, k] * sq / w[k]
        embed[vel, m + k] = phi[:, k] * sq
        mphi = mass * phi[:, k]
        project[k, pos] = w[k] * mphi / sq
        project[m + k, vel] = mphi / sq
    ok = n_rigid == 1
    reason = "" if ok else (f"the linearised system has {n_rigid} zero-frequency modes (one "
                            "expected, the rigid rotation): no isolated periodic orbit")
    return Reduction(np.array(base, float), embed, project, np.concatenate([w, w]), e_ref, ok,
                     reason)


# ====================================================================== the period map
class PeriodMap:
    """The reduced period map u -> G(u) over ``cycles`` mesh cycles, on the kernel.

    ``table`` is the 9-tuple of :func:`dytem_fast.kernel.pack.table_arrays`. Counts the
    kernel runs and their steps (``runs``, ``steps``, ``rejected``, ``nfev``, ``events``).
    ``pool``: an optional executor on which the n finite-difference runs of a Jacobian
    are run concurrently (the kernel releases the GIL; every run is a deterministic
    function of its input, so the Jacobian does not depend on the pool)."""

    def __init__(self, p, table, settings: Settings, space: Reduction, cycles: int,
                 fd_step: float = 1e-3, pool=None):
        self.p = p
        self.fd_step = float(fd_step)
        self.table = table
        self.s = settings
        self.space = space  # the reduced coordinates (Reduction)
        self.cycles = int(cycles)
        self.pool = pool
        self.hmax = settings.max_step / p[L.P_FMESH]
        self.runs = 0
        self.steps = 0
        self.rejected = 0
        self.nfev = 0
        self.events = 0
        self.max_err = 0.0

    def _kernel(self, z0, n_settle: int, n_record: int, hist=None, size: int | None = None):
        """One kernel run from state z0 (no counting): (status, reductions). size: the
        reduction array's length, default ``Settings.reduction_size``; a longer one (a
        Settings with ``poincare`` > 0) adds the Poincare block, and the kernel then
        samples the recording window into it (kernel.output.sample_poincare) and leaves every
        other reduction as it is."""
        s = self.s
        out = np.zeros(s.reduction_size if size is None else size)  # with the order sums
        h = np.zeros((0, L.N_HIST)) if hist is None else hist
        budget = s.max_steps if s.max_steps is not None else 20000 * (n_settle + n_record)
        status = interruptible_run(lambda stop: driver.run_point(
            self.p, *self.table, np.ascontiguousarray(z0, dtype=float),
            int(n_settle), int(n_record), s.points_per_cycle,
            int(s.solver == "fixed"), s.substeps, s.rtol, s.atol, self.hmax,
            int(budget), int(s.locate_switches), int(s.breakpoints), out, h, stop), int(budget))
        return int(status), out

    def _count(self, out):
        self.runs += 1
        self.steps += int(out[L.R_STEPS])
        self.rejected += int(out[L.R_REJECTED])
        self.nfev += int(out[L.R_NFEV])
        self.events += int(out[L.R_EVENTS])
        self.max_err = max(self.max_err, float(out[L.R_MAX_ERR]))

    def run(self, z0, n_settle: int, n_record: int, hist=None, size: int | None = None):
        """One counted kernel run from state z0; returns (status, reductions)."""
        status, out = self._kernel(z0, n_settle, n_record, hist, size)
        self._count(out)
        return status, out

    def _map(self, status, out):
        if status != L.OK:
            return np.full(self.space.n, np.nan), out, status
        g = self.space.coords(out[L.R_Y_END:L.R_Y_END + 12])
        if not np.all(np.isfinite(g)):
            return np.full(self.space.n, np.nan), out, L.NON_FINITE
        return g, out, status

    def __call__(self, u):
        """(G(u), reductions of the one-period run, status); G is NaN on a failed run."""
        return self._map(*self.run(self.space.state(u), 0, self.cycles))

    def jacobian(self, u, g0):
        """Forward-difference D G(u) (n x n), or None when a perturbed run fails."""
        n = self.space.n
        eta = self.fd_step
        states = [self.space.state(u + eta * np.eye(n)[k]) for k in range(n)]
        one = lambda z: self._kernel(z, 0, self.cycles)  # noqa: E731
        runs = list(self.pool.map(one, states)) if self.pool is not None else map(one, states)
        jac = np.empty((n, n))
        ok = True
        for k, (status, out) in enumerate(runs):  # counted in column order: deterministic
            self._count(out)
            gk, _, st = self._map(status, out)
            ok = ok and st == L.OK
            jac[:, k] = (gk - g0) / eta
        return jac if ok else None


@dataclass
class NewtonResult:
    """Outcome of one Newton attempt on the reduced period map.

    u, g: the last iterate and G(u); red_last: the reductions of the run u -> G(u) (one
    orbit period: the recording of a converged orbit). fd_jac, fd_at: the last
    finite-difference Jacobian and where it was taken (None if none was taken)."""

    converged: bool
    u: np.ndarray
    residual: float
    iterations: int
    g: np.ndarray | None
    red_last: np.ndarray | None
    fd_jac: np.ndarray | None = None
    fd_at: np.ndarray | None = None
    reason: str = ""


def newton(pmap: PeriodMap, u0: np.ndarray, opts: ShootingOptions,
           jac0: np.ndarray | None = None) -> NewtonResult:
    """Damped Newton on F(u) = G(u) - u (trust radius, backtracking, Broyden updates
    between fresh finite-difference Jacobians). ``jac0``: a reduced monodromy to start
    from (a neighbour's, in continuation: a chord step); a fresh one is taken when the
    one in hand does not reduce the residual."""
    n = pmap.space.n
    u = np.array(u0, float)
    g, red_last, st = pmap(u)
    if st != L.OK:
        return NewtonResult(False, u, math.inf, 0, None, None,
                            reason=f"the period map failed at the start ({STATUS_NAMES[st]})")
    F = g - u
    rho = float(np.linalg.norm(F))
    jac = None if jac0 is None else np.array(jac0, float)
    fresh = False  # is ``jac`` the finite-difference Jacobian at u?
    fd_jac = fd_at = None
    it = 0
    reason = ""
    while rho > opts.tol:
        if it >= opts.max_iterations:
            reason = f"no convergence in {opts.max_iterations} Newton iterations (residual {rho:.3g})"
            break
        if jac is None:
            jac = pmap.jacobian(u, g)
            if jac is None:
                reason = "a perturbed period-map run failed"
                break
            fd_jac, fd_at, fresh = jac, u.copy(), True
        it += 1
        A = jac - np.eye(n)
        du = np.linalg.lstsq(A, -F, rcond=None)[0]
        norm = float(np.linalg.norm(du))
        if norm > opts.trust_radius:
            du *= opts.trust_radius / norm
        lam = 1.0
        accepted = False
        for _ in range(6):  # backtracking: halve the step until the residual falls
            ut = u + lam * du
            gt, rt, stt = pmap(ut)
            if stt == L.OK:
                Ft = gt - ut
                rho_t = float(np.linalg.norm(Ft))
                if rho_t < (1.0 - 1e-4 * lam) * rho or rho_t <= opts.tol:
                    accepted = True
                    break
            lam *= 0.5
        if not accepted:
            if not fresh:
                jac = None  # the neighbour's or updated Jacobian misled: take a fresh one
                continue
            reason = f"the Newton direction does not reduce the residual ({rho:.3g})"
            break
        step = lam * du
        ratio = rho_t / rho
        dF = Ft - F
        u, g, F, rho, red_last = ut, gt, Ft, rho_t, rt
        if rho <= opts.tol:
            break
        if ratio < 0.3:
            # Broyden's rank-one update of A = DG - I keeps the fast convergence cheap
            jac = A + np.outer(dF - A @ step, step) / float(step @ step) + np.eye(n)
        else:
            jac = None
        fresh = False
    converged = rho <= opts.tol
    return NewtonResult(converged, u, rho, it, g, red_last, fd_jac, fd_at,
                        "" if converged else reason)


def floquet(monodromy: np.ndarray) -> tuple[np.ndarray, float]:
    """(multipliers sorted by decreasing modulus, largest modulus)."""
    mu = np.linalg.eigvals(monodromy)
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    return mu, float(np.abs(mu[0])) if mu.size else math.nan


# ====================================================================== period-k orbits
#: A period k is a candidate of the fallback when the Poincare points of the marched
#: response, one per table period, return within this fraction of their spread after k
#: periods (a settling period-k response: |z_k - z_0| small against max |z_j - z_0|).
PERIOD_RETURN = 0.2
#: ... and at most this many candidate periods are tried by Newton (each costs k-period
#: Jacobians: n runs of k periods).
PERIOD_CANDIDATES = 2


def poincare_points(pm: PeriodMap, z0: np.ndarray, ncyc: int, count: int) -> np.ndarray | None:
    """Reduced coordinates of the states z_0 .. z_count sampled once per table period
    (``ncyc`` mesh cycles) from z0: ``count`` counted runs of one table period each, or
    None where a run fails. (Sampling in Python, a run per period, keeps the kernel as it
    is; the cost is that of ``count`` table periods of marching.)"""
    pts = [pm.space.coords(z0)]
    z = np.asarray(z0, float)
    for _ in range(count):
        status, out = pm.run(z, 0, ncyc)
        if status != L.OK:
            return None
        z = out[L.R_Y_END:L.R_Y_END + 12].copy()
        pts.append(pm.space.coords(z))
    return np.array(pts)


def candidate_periods(pm: PeriodMap, z0: np.ndarray, ncyc: int, max_period: int) -> list[int]:
    """Periods k = 2 .. max_period (table periods) for Newton after a march that ended
    at z0: the Poincare points z_j (one per table period, :func:`poincare_points`) return
    to z_0 after k periods closer than PERIOD_RETURN of their spread max_j |z_j - z_0|;
    by increasing return distance, at most PERIOD_CANDIDATES of them. A period-k
    response returns after k, 2k, ...: only the smallest of a chain of multiples is
    kept. Where no period qualifies (a quasi-periodic or chaotic response, or one far
    from settled), period 2 is tried, as before issue 12 (a Newton attempt on a long
    map for a response with no period is costly: k-period Jacobians)."""
    pts = poincare_points(pm, z0, ncyc, max_period)
    if pts is None:
        return []
    d = np.linalg.norm(pts[1:] - pts[0], axis=1)  # d[k-1] = |z_k - z_0|
    spread = float(d.max())
    ks = list(range(2, max_period + 1))
    close = [k for k in ks if d[k - 1] <= PERIOD_RETURN * spread
             and not any(k % j == 0 and d[j - 1] <= PERIOD_RETURN * spread for j in range(2, k))]
    if not close:
        close = [2] if max_period >= 2 else []
    close.sort(key=lambda k: d[k - 1])
    return close[:PERIOD_CANDIDATES]


#: displacement (energy units) along the flip eigenvector of a period-1 orbit with a
#: real multiplier below -1, from which the fallback marches again
FLIP_KICK = 0.3


def flip_kick(flipped) -> np.ndarray | None:
    """The first unstable period-1 orbit in ``flipped`` that lost stability by period
    doubling (a real multiplier below -1), displaced by FLIP_KICK along the eigenvector
    of that multiplier, or None. A march from the branch's last orbit leaves such an
    orbit slowly (by 1.8 % per cycle for System B at 6350 rpm), so after
    ``settle_cycles`` it is still near it, and Newton on the 2-period map falls back
    onto it; marching from the kicked state reaches the subharmonic attractor (for B a
    period-2 orbit far from the period-1 one: the period doubling is subcritical, and
    Newton from small displacements along the eigenvector returns to the period-1
    orbit)."""
    for u, (mu, _, mono) in flipped:
        w, v = np.linalg.eig(mono)
        flips = [i for i in range(w.size) if abs(w[i].imag) <= 1e-9 and w[i].real < -1.0]
        if flips:
            i = min(flips, key=lambda i: w[i].real)
            e = np.real(v[:, i])
            return u + FLIP_KICK * e / np.linalg.norm(e)
    return None


def least_period(pm: PeriodMap, u: np.ndarray, k: int, ncyc: int, tol: float) -> int:
    """The least period (in table periods) of the fixed point u of the k-period map: the
    smallest divisor j of k with |G^j(u) - u| <= max(100 tol, 1e-4) (energy units), k
    where none is. One counted run per proper divisor."""
    cycles = pm.cycles
    try:
        for j in range(1, k):
            if k % j == 0:
                pm.cycles = j * ncyc
                g, _, st = pm(u)
                if st == L.OK and float(np.linalg.norm(g - u)) <= max(100.0 * tol, 1e-4):
                    return j
    finally:
        pm.cycles = cycles
    return k
