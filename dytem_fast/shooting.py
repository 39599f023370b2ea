"""Periodic steady states by shooting: Newton's method on the period map, Floquet
multipliers, and the time-marching fallback.

A steady response of period T = N / f_mesh (N = the mesh table's period in mesh cycles,
1 for perfect gears) is a fixed point of the period map z(0) -> z(T). The map is
evaluated with the same Numba Dormand-Prince kernel as every other run
(:func:`dytem_fast.kernel.driver.run_point` with ``n_settle = 0`` and
``n_record = N``), so a shooting solution and a time-marching solution are solutions of
the same discrete model.

**Rigid-body rotation (the semi-definite system).** The equations depend on the angles
only through the shaft twists and the mesh deflection, so a common rotation of all four
inertias is free, and the momentum ``P = ID thD' + I1 th1' + (R1/R2)(I2 th2' + IL thL')``
is conserved exactly (dP/dt = TD - TL R1/R2 = 0 by the torque balance that
:class:`~dytem_fast.system.GearSystem` enforces). The full 12 x 12 monodromy matrix
therefore always has a double multiplier 1 (rigid rotation angle and rigid rotation
speed, a Jordan block), whatever the stability of the gear dynamics. Shooting works in
the reduced space that removes both: the state is written as

    z = z_s + E u,     u in R^n  (n = 10 for DYTEM, 2 for DYTE)

with ``z_s`` the static deflection of the steady start (MODEL.md section 5, theta_gear
= 0, zero speeds) and the columns of ``E`` the elastic mode shapes of the linearised
system (:mod:`dytem_fast.modes`, at the mean-compliance mesh stiffness k = 1/mean(1/k_m))
in position and in velocity. Mode shapes are mass-orthogonal to the rigid mode, so every
such state has P = 0 and the same mass-weighted mean angle as z_s; both are conserved,
so z(T) - z_s lies in the range of E again (to integration accuracy) and its modal
projection ``u' = G(u)`` is the symmetry-reduced period map. Its Jacobian ``D G`` is the
reduced monodromy matrix; its eigenvalues are the 12 Floquet multipliers less the two
rigid-body ones, so ``floquet_max`` never sees them.

**Scaling and the residual.** ``E`` is scaled so that ``|u|^2`` is the energy of the
state's deviation from z_s (linearised strain + kinetic energy) in units of the static
mesh strain energy E_st = W0^2 / (2 k). The shooting residual is therefore a physical,
dimensionless closure error:

    shooting_residual = |G(u) - u|_2 = sqrt(E(z(T) - z(0)) / E_st)

i.e. the RMS-equivalent mesh deflection of the closure error divided by the static mesh
deflection W0/k (for the presets W0/k = 8.9 um, so 1e-6 is 9 pm). Newton stops when it is
<= ``tol`` (default 1e-6).

**Newton.** The Jacobian ``D G - I`` comes from forward finite differences of the
period map (one run per reduced coordinate, step ``fd_step`` in the same energy units,
default 1e-3 so a perturbation carries 1e-6 of the static mesh energy); steps are
limited to a trust radius and damped by backtracking on the residual; between fresh
Jacobians the matrix is updated by Broyden's rank-one formula when the residual falls
fast enough. In continuation the first step uses the neighbouring orbit's monodromy
(a chord step; a fresh Jacobian is taken only if it fails to reduce the residual), so a
continued point costs about n + 3 runs of one period: the guess, one or two Newton
steps, and the n runs of the Jacobian at the orbit. The kernel's step sequence is
deterministic and restarts at every table jump and contact switch, so the period map is
smooth up to the integration error and Newton converges fast down to that noise floor
(System A at 9000 rpm from the static state: residual 0.94 -> 0.34 (a step cut to the
trust radius) -> 1.2e-6 -> 2e-8, then noise at ~1e-8 with rtol 1e-6). ``tol`` must stay
above that floor, about 1e-2 rtol: loosen ``tol`` with ``rtol``.

**Floquet multipliers** are the eigenvalues of the reduced monodromy matrix: the
finite-difference Jacobian of the period map at the converged orbit (Newton's last one
when it was taken within ``floquet_refresh`` energy units of the orbit, else a fresh
one, never a Broyden-updated matrix). ``stable`` means ``floquet_max < 1``. (The
lightly damped shaft modes of the presets have multipliers near exp(-zeta_t omega T),
about 0.999: they are why time marching settles so slowly, and why ``floquet_max`` of
a stable orbit of the presets is close to, but below, 1.)

**Recording.** The response of a converged orbit repeats every period, so its metrics
over one period equal those over any window up to the closure residual: by default the
one-period run that closed Newton is the recording (free). When a time history is kept
(``simulate(..., history=True)``) or ``record_window = True``, ``record_cycles`` are
run from the orbit instead. An unstable orbit is recorded over one period only (a
longer run drifts off it). Run counters (steps, rhs_evals, ...) are totals over every
kernel run of the point.

**Fallback and period-k orbits.** Where Newton does not converge (no attracting
period-T orbit nearby: amplitude modulation, a subharmonic, chaos), :func:`solve`
time-marches ``settle_cycles`` from the starting state and records ``record_cycles``,
then tries Newton again from the end state with period T and, if ``subharmonic``, on
the k-period map u -> G^k(u) (a kernel run of k T: the kernel integrates any number of
cycles, so the k-period map needs no kernel change) for the periods k <= ``max_period``
that the marched response suggests: the Poincare points z_j, sampled once per period T
after the march (``max_period`` runs of one period), that return to z_0 after k periods
(:func:`candidate_periods`). A fixed point of the k-period map whose least period is
shorter (the unstable period-1 orbit inside a period-2 one) is refused
(:func:`least_period`), and the march is extended once by ``settle_cycles`` where Newton
fell onto it. Where the period-1 orbit found on the way lost stability by period
doubling (a real multiplier below -1), the march is repeated from that orbit kicked
along the flip eigenvector (:func:`flip_kick`): a march from the branch's last orbit
leaves it too slowly. Continuation along a period-k branch solves on the k-period map;
where the branch has merged into a shorter orbit, that orbit is reported with its own
period. The Floquet multipliers of a period-k orbit are the
eigenvalues of the Jacobian of the k-period map (the monodromy over k T). The message
says which period was found; ``orbit_cycles`` is k T in mesh cycles and ``response``
is ``period-k``. Where no stable orbit is found, the row is the time-marched response
(``converged`` False); its ``response`` is the march's, by the classifier of
time-marched sweeps (:func:`march_response`; ``failed`` only where the march's kernel
run failed), from Poincare samples of its recording window, or of a continuation of the
march by MARCH_POINCARE periods where the window is shorter (:func:`classify_continued`:
not counted, nothing else of the row comes from it).

**Where it lives.** The numerics (reduced space, period map, Newton, Floquet multipliers,
the period-k helpers) are in :mod:`dytem_fast.periodmap`; this module solves one operating
point (:func:`solve`, whose :class:`Outcome` continuation also reads) and turns it into the
one result type of an operating point, :class:`dytem_fast.simulation.Response`
(:func:`simulate_shooting`).

Everything here is plain Python around the kernel; the kernel itself never raises
(status codes), and a failing run makes Newton back off or fall back, never raise.
"""

from __future__ import annotations

import math
import dataclasses
from dataclasses import dataclass

import numpy as np

from .kernel import layout as L
from .kernel.pack import check_rpm, initial_state, params_vector, table_arrays
from .options import Settings, ShootingOptions
from .periodmap import (PeriodMap, Reduction, candidate_periods, flip_kick,
                        floquet, least_period, newton, reduction)
from .schema import STATUS_MESSAGES, STATUS_NAMES
from .simulation import Response, point_metrics

# ====================================================================== one point
@dataclass
class Orbit:
    """The periodic orbit found by :func:`solve` (``Response.orbit``).

    state: z(0) (12, SI) on the orbit, time origin at mesh position 0. u: its reduced
    coordinates. cycles: the orbit period in mesh cycles (table period or twice it).
    multipliers: the non-trivial Floquet multipliers (complex, by decreasing modulus).
    monodromy: the reduced monodromy matrix (n x n, energy-scaled modal coordinates),
    a finite-difference Jacobian of the period map taken at the orbit."""

    state: np.ndarray
    u: np.ndarray
    cycles: int
    multipliers: np.ndarray
    monodromy: np.ndarray


@dataclass
class Outcome:
    """Everything one operating point produces (a sweep row or a simulate() call)."""

    red: np.ndarray  # (Settings.reduction_size,) reductions of the recording run, counters = totals
    status: int  # kernel status of the recording run
    converged: bool
    iterations: int  # Newton iterations, all attempts together
    residual: float
    floquet_max: float
    stable: bool | None  # None where no orbit was found
    orbit: Orbit | None
    end_state: np.ndarray  # state to continue from (orbit state, or marched end state)
    marched: bool  # a time march was run (fallback)
    message: str
    history: np.ndarray | None = None
    runs: int = 0
    #: orbits found from the guesses but refused by ``accept``: (u, multipliers, cycles)
    refused: list = dataclasses.field(default_factory=list)
    #: the response type of the fallback march's recording window (:func:`march_response`),
    #: None where no march was recorded
    march_response: str | None = None

    @property
    def cycles(self) -> int:
        return self.orbit.cycles if self.orbit is not None else 0


def table_period_cycles(period: float) -> int | None:
    """The table period as a whole number of mesh cycles, or None."""
    n = round(period)
    if n >= 1 and abs(period - n) <= 1e-9 * max(1.0, period):
        return int(n)
    return None


def solve(p, table, settings: Settings, base: np.ndarray, opts: ShootingOptions, *,
          guesses=(), march_from: np.ndarray | None = None, jac0=None, history: bool = False,
          accept=None, pool=None, space: Reduction | None = None, period: int = 1) -> Outcome:
    """Shoot for the periodic steady state of one operating point and record it.

    p: kernel parameter vector; table: ``pack.table_arrays`` tuple; base: the static
    state (steady start). guesses: states z(0) to start Newton from, tried in order
    (default: the static state). march_from: state the fallback time march starts from
    (default: the first guess). jac0: a reduced monodromy to start Newton with (used for
    the first guess only). accept: optional predicate ``accept(NewtonResult, floquet_max)
    -> bool`` (continuation refuses a solution that left the branch); a refused or failed
    attempt moves on to the next guess, then to the fallback. pool: executor for the
    finite-difference runs (:class:`PeriodMap`). space: the point's :func:`reduction`, when
    the caller has it already. period: the period of the guesses' orbit in table periods
    (continuation along a period-k branch starts Newton on the k-period map).

    Recording (module docstring): a converged orbit is recorded over one orbit period
    (the run that closed Newton) unless a history is kept or ``opts.record_window``, when
    ``settings.record_cycles`` are run from the orbit (``settle_cycles`` are not needed:
    the orbit is already steady); an unstable orbit is always recorded over one period
    (time marching would leave it), and the message says so. After a fallback march only
    a stable orbit is accepted.
    """
    shot = _Shot(p, table, settings, reduction(p, base) if space is None else space, opts,
                 history, pool)
    guesses = [np.asarray(g, float) for g in guesses] or [shot.space.base.copy()]
    march_from = guesses[0] if march_from is None else np.asarray(march_from, float)
    if not shot.space.ok or shot.ncyc is None:
        shot.notes.append("shooting not possible: " + (shot.space.reason or (
            f"the mesh table period {table[2]:g} is not a whole number of mesh cycles")))
    else:
        found = shot.from_guesses(guesses, jac0, accept, period)
        if found is not None:
            return found
    shot.notes = [x for x in dict.fromkeys(shot.notes) if x]  # unique, in order
    if not opts.fallback:
        return shot.failed(march_from)
    return shot.fallback(march_from)


class _Shot:
    """The state of one :func:`solve`: the period map, the Newton iterations and notes of
    every attempt, the orbits found on the way, the history buffer."""

    def __init__(self, p, table, settings: Settings, space: Reduction, opts: ShootingOptions,
                 history: bool, pool):
        self.p, self.table, self.settings, self.space, self.opts = p, table, settings, space, opts
        self.ncyc = table_period_cycles(table[2])
        self.hist = (np.zeros((settings.record_cycles * settings.points_per_cycle, L.N_HIST))
                     if history else None)
        self.pm = PeriodMap(p, table, settings, space, self.ncyc or 1, opts.fd_step, pool)
        self.iterations = 0
        self.notes = []
        self.best = math.inf
        self.flipped = []  # unstable period-1 orbits found on the way: (u, (mu, mmax, mono))
        self.refused = []  # orbits from the guesses refused by ``accept`` (Outcome.refused)

    def attempt(self, u0, cycles, jac_start):
        """Newton, then the Floquet multipliers from a Jacobian at the orbit."""
        pm, opts = self.pm, self.opts
        pm.cycles = cycles
        res = newton(pm, u0, opts, jac_start)
        self.iterations += res.iterations
        self.best = min(self.best, res.residual)
        if not res.converged:
            self.notes.append(res.reason)
            return res, None
        mono = res.fd_jac
        if mono is None or np.linalg.norm(res.u - res.fd_at) > opts.floquet_refresh:
            mono = pm.jacobian(res.u, res.g)
        if mono is None:
            self.notes.append("a period-map run near the orbit failed (no Floquet multipliers)")
            return res, None
        mu, mmax = floquet(mono)
        return res, (mu, mmax, mono)

    def finish(self, res, fl, cycles, marched, message) -> Outcome:
        """The Outcome of a converged orbit, recorded (solve's docstring, "Recording")."""
        pm, settings, hist = self.pm, self.settings, self.hist
        mu, mmax, mono = fl
        state = self.space.state(res.u)
        orbit = Orbit(state, res.u.copy(), cycles, mu, mono)
        unstable = not mmax < 1.0
        if hist is not None:
            hist[:] = 0.0
            st, rec = pm.run(state, 0, cycles if unstable else settings.record_cycles, hist)
        elif unstable or not self.opts.record_window or settings.record_cycles == cycles:
            st, rec = L.OK, res.red_last.copy()  # the orbit period that closed Newton
        else:
            st, rec = pm.run(state, 0, settings.record_cycles)
        if unstable:
            message = "; ".join(x for x in (message, f"unstable orbit (floquet_max {mmax:.4g}): "
                                            f"recorded over its period of {cycles} cycles") if x)
        _totals(rec, pm)
        return Outcome(rec, st, True, self.iterations, res.residual, mmax, bool(mmax < 1.0),
                       orbit, state, marched, message, hist, pm.runs, self.refused)

    def from_guesses(self, guesses, jac0, accept, period: int) -> Outcome | None:
        """Newton from each guess in turn; the Outcome of the first accepted orbit, or None."""
        ncyc = self.ncyc
        for z0 in guesses:
            cycles = ncyc * period
            res, fl = self.attempt(self.space.coords(z0), cycles, jac0)
            jac0 = None
            if fl is not None and period > 1:
                j = least_period(self.pm, res.u, period, ncyc, self.opts.tol)
                if j < period:  # a period-k branch that has merged into a shorter orbit
                    cycles = j * ncyc
                    res, fl = self.attempt(res.u, cycles, None)
            if fl is not None and (accept is None or accept(res, fl[1])):
                return self.finish(res, fl, cycles, False, "")
            if fl is not None:
                self.refused.append((res.u.copy(), fl[0], cycles))
            if fl is not None and cycles == ncyc and not fl[1] < 1.0:
                self.flipped.append((res.u.copy(), fl))
            if fl is not None:  # refused by ``accept``
                self.notes.append(f"an unstable orbit (floquet_max {fl[1]:.4g}) was refused"
                                  if not fl[1] < 1.0 else "an orbit off the continued branch was refused")
        return None

    def failed(self, march_from) -> Outcome:
        """No orbit and no fallback: NaN reductions, the notes as the message."""
        rec = np.full(self.settings.reduction_size, np.nan)
        _totals(rec, self.pm)
        return Outcome(rec, L.NON_FINITE, False, self.iterations, self.best, math.nan, None,
                       None, march_from, False, "shooting failed: " + "; ".join(self.notes),
                       self.hist, self.pm.runs, self.refused)

    def fallback(self, march_from) -> Outcome:
        """Time march from ``march_from``, then polish its end state by Newton (period 1,
        then the candidate subharmonics); else the marched row."""
        pm, settings, ncyc = self.pm, self.settings, self.ncyc
        if self.hist is not None:
            self.hist[:] = 0.0
        sampled = march_settings(settings, ncyc)
        st, rec = pm.run(march_from, settings.settle_cycles, settings.record_cycles, self.hist,
                         sampled.reduction_size)
        marched_type = march_response(rec, sampled, st, self.p[L.P_FMESH])
        rec = rec[:settings.reduction_size].copy()  # the Poincare block only classifies
        end = rec[L.R_Y_END:L.R_Y_END + 12].copy()
        marched_note = f"time-marched {settings.settle_cycles} + {settings.record_cycles} cycles"
        why = "; ".join(self.notes) or "no orbit"
        tried = [1]
        if st == L.OK and self.space.ok and ncyc is not None:
            res, fl = self.attempt(self.space.coords(end), ncyc, None)
            # after a march the attractor is near: only a stable orbit is the steady state
            if fl is not None and fl[1] < 1.0:
                return self.finish(res, fl, ncyc, True, f"Newton from the first guess failed "
                                   f"({why}); converged after {marched_note}")
            if fl is not None:
                self.flipped.append((res.u.copy(), fl))
            if self.opts.subharmonic and self.opts.max_period > 1:
                found = self.subharmonic(end, tried, f"Newton from the first guess failed "
                                         f"({why}); converged after {marched_note}")
                if found is not None:
                    return found
        _totals(rec, pm)
        msg = f"shooting did not converge ({why}); {marched_note} from the starting state"
        if ncyc is not None:
            msg += (" (no stable orbit of period " + " or ".join(str(k * ncyc) for k in tried)
                    + " cycles found)")
        if st == L.OK and sampled.poincare < MARCH_POINCARE:  # too short a window to classify
            marched_type = classify_continued(pm, end, ncyc)
        return Outcome(rec, st, False, self.iterations, self.best, math.nan, None, None, end,
                       True, msg, self.hist, pm.runs, self.refused, marched_type)

    def subharmonic(self, end, tried: list, converged_note: str) -> Outcome | None:
        """Period-k orbits after the march (module docstring, "Fallback"): from the marched
        end state, or from the unstable period-1 orbit kicked along its flip eigenvector;
        appends each k tried to ``tried``."""
        pm, settings, ncyc = self.pm, self.settings, self.ncyc
        origin, kicked = end, ""
        kick = flip_kick(self.flipped)
        if kick is not None:  # march again, from the flipped orbit kicked off it
            stm, outm = pm.run(self.space.state(kick), 0, settings.settle_cycles)
            if stm == L.OK:
                origin = outm[L.R_Y_END:L.R_Y_END + 12].copy()
                kicked = (f" and {settings.settle_cycles} from the unstable period-1 "
                          "orbit kicked along its flip eigenvector")
        for k in candidate_periods(pm, origin, ncyc, self.opts.max_period):
            tried.append(k)
            start, more = origin, kicked
            for again in (False, True):
                res, fl = self.attempt(self.space.coords(start), k * ncyc, None)
                # on the k-period map only an orbit of least period k
                short = fl is not None and least_period(pm, res.u, k, ncyc, self.opts.tol) < k
                if fl is not None and fl[1] < 1.0 and not short:
                    return self.finish(res, fl, k * ncyc, True, f"{converged_note}{more}; "
                                       f"period-{k} (subharmonic) orbit")
                if again or not short:
                    break
                # Newton on the k-period map from a subharmonic that has not settled
                # yet can fall onto the unstable shorter orbit inside it (its k-period
                # map is nearly singular there): march on, then try once more
                stm, outm = pm.run(start, 0, settings.settle_cycles)
                if stm != L.OK:
                    break
                start = outm[L.R_Y_END:L.R_Y_END + 12].copy()
                more += f" and {settings.settle_cycles} more"
        return None


#: Poincare samples (excitation periods) the response type of a fallback march's row is
#: decided from (period-k up to k = 16 by the classifier's m >= 4 k). 64 give System A's
#: marched rows after its Neimark-Sacker end (sweeps/jump_hysteresis.toml) the same
#: types as 256, at a quarter of the extra marching; bifurcation studies should still
#: use ``poincare = 256`` (dytem_fast.response: a torus rich in combination lines)
MARCH_POINCARE = 64


def march_settings(settings: Settings, ncyc: int | None) -> Settings:
    """The settings of the fallback march with Poincare sampling: ``poincare`` = the
    excitation periods of its recording window (``record_cycles`` // the table period
    in mesh cycles), at most MARCH_POINCARE; 0 (none) where that is under 4, the fewest
    the classifier names a period from. Only the reduction array's length changes, so
    every other reduction of the march is the same as without sampling."""
    n = min(MARCH_POINCARE, settings.record_cycles // (ncyc or 1))
    return dataclasses.replace(settings, poincare=n if n >= 4 else 0)


def classify_continued(pm: PeriodMap, z_end: np.ndarray, ncyc: int | None) -> str:
    """The response type of a fallback march whose recording window holds fewer than
    MARCH_POINCARE excitation periods: the march continued from its end state
    ``z_end`` for MARCH_POINCARE periods, sampled once a period and classified
    (:func:`march_response`). The run is not counted (``pm.runs``, the step counters)
    and nothing of the row but ``response`` comes from it: the row's metrics, counters
    and end state stay those of the march."""
    n = MARCH_POINCARE * (ncyc or 1)
    sampled = dataclasses.replace(pm.s, record_cycles=max(pm.s.record_cycles, n),
                                  poincare=MARCH_POINCARE)
    status, red = pm._kernel(np.asarray(z_end, float), 0, n, None, sampled.reduction_size)
    return march_response(red, sampled, status, pm.p[L.P_FMESH])


def march_response(red: np.ndarray, sampled: Settings, status: int, fmesh: float) -> str:
    """The response type of a fallback march's recording window (reductions ``red`` of
    the length ``sampled.reduction_size``), by the classifier of time-marched sweeps
    (:func:`dytem_fast.response.classify`: the same criteria and tolerances):
    ``failed`` where the run failed, ``unsettled`` where the window holds fewer than
    four excitation periods (nothing shows the response stationary)."""
    from .response import classify, poincare_samples

    if status != L.OK:
        return "failed"
    if sampled.poincare == 0:
        return "unsettled"
    samples = poincare_samples(red[None, :], sampled)[0]
    label, _ = classify(samples, float(red[L.R_MAX_X] - red[L.R_MIN_X]), float(fmesh), True,
                        sampled.max_period)
    return label


def response_type(out: "Outcome", table_cycles: int | None) -> str:
    """The ``response`` value of a shooting row: ``period-k`` for an orbit of k table
    periods (issue 12: the Poincare section is sampled once per table period, so a
    period-k orbit has k distinct Poincare points); where no orbit was found and the row
    is the fallback march, the classified response of its recording window
    (:func:`march_response`: e.g. ``quasi-periodic`` on a torus, ``failed`` only where
    the march's kernel run failed); ``failed`` where nothing was recorded."""
    if out.converged and out.orbit is not None:
        return f"period-{out.orbit.cycles // (table_cycles or 1)}"
    return out.march_response if out.march_response is not None else "failed"


def _totals(rec: np.ndarray, pm: PeriodMap) -> None:
    """Counters of the recording row = totals over every kernel run of the point."""
    rec[L.R_STEPS] = pm.steps
    rec[L.R_REJECTED] = pm.rejected
    rec[L.R_NFEV] = pm.nfev
    rec[L.R_EVENTS] = pm.events
    rec[L.R_MAX_ERR] = pm.max_err


# ====================================================================== simulate()
def outcome_metrics(out: Outcome, table_cycles: int | None = 1) -> dict:
    """The shooting metrics of one outcome (scalars; ``stable`` None where unknown)."""
    return {"converged": bool(out.converged), "newton_iterations": int(out.iterations),
            "shooting_residual": float(out.residual), "floquet_max": float(out.floquet_max),
            "stable": out.stable, "orbit_cycles": int(out.cycles),
            "response": response_type(out, table_cycles)}


def simulate_shooting(system, rpm: float, settings: Settings, *, history: bool = True,
                      options=None, guess=None):
    """:func:`dytem_fast.simulate` with ``start="shooting"`` (see the module docstring).

    guess: optional state z(0) (12, SI) to start Newton from instead of the static state
    (e.g. ``Response.orbit.state`` of a neighbouring speed). Returns a Response whose
    metrics add ``converged``, ``newton_iterations``, ``shooting_residual``,
    ``floquet_max``, ``stable`` and ``orbit_cycles``, and whose ``orbit`` holds the
    periodic orbit (state, multipliers, monodromy) when one was found."""
    opts = ShootingOptions.from_any(options)
    rpm = check_rpm(rpm)
    p = params_vector(system, rpm, settings)
    base = initial_state(system, settings)
    table = table_arrays(system.mesh)
    guesses = [base] if guess is None else [np.asarray(guess, float)]
    out = solve(p, table, settings, base, opts, guesses=guesses, history=history)
    metrics = point_metrics(system, settings, out.red, out.status)
    metrics["settled"] = bool(metrics["settled"] or out.converged)
    metrics.update(outcome_metrics(out, table_period_cycles(table[2])))
    metrics["status"] = STATUS_NAMES[out.status]
    ran = out.converged or out.marched  # else no recording run: the status is a placeholder
    metrics["message"] = "; ".join(x for x in (out.message, STATUS_MESSAGES[out.status] if ran
                                               else "") if x)
    kept = None
    if history:
        n_rec = settings.record_cycles * settings.points_per_cycle
        rows = int(min(n_rec, out.red[L.R_N])) if np.isfinite(out.red[L.R_N]) else 0
        kept = out.history[:rows]  # Response.history builds the table on first access
    resp = Response(system, rpm, settings, metrics, kept)
    resp.orbit = out.orbit
    return resp
