"""Issue 5: where the kernel's time goes, and what its discontinuity handling buys.

1. Micro-benchmarks of the kernel's jitted pieces, each called N times from a jitted loop
   on a realistic state (the steady state of system C with a small velocity disturbance,
   time advancing so the table look-up moves): ``rhs`` (switch evaluated, and regime
   frozen), ``lookup``, ``mesh_force``, one ``dp_step`` (6 RHS + stage arithmetic + error
   norm), one ``dense`` output and one ``record`` reduction; plus two user-side jitted
   RHS of the same equations as lower bounds (in place, and allocating like scipy needs).
2. Whole runs (systems A and C, 4000-16000 rpm): kernel time / RHS evaluation, and a cost
   model: attempted steps x dp_step + output points x (dense + record) + restarts x rhs;
   what the model does not explain is driver-loop overhead (step control, breakpoint and
   event bookkeeping).
3. Rejected-step share and what stopping at the table's breakpoints and locating contact
   switches saves: ``simulate(..., breakpoints=False/True, locate_switches=False/True)``,
   steps, rejections, RHS evaluations, time and accuracy against a tight run.

The micro loops are compiled in-process without ``cache=True`` (Numba's cache would not
see edits of the kernel module they call).
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

import _common as C
from dytem_fast import simulate
from dytem_fast.kernel import driver, layout as L, output as kout, rhs as krhs, step as kstep
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.presets import ozguven1991

RHS_TARGET_NS = 60.0


# ------------------------------------------------------------------ micro loops
@njit
def _loop_rhs(n, t0, dt, y, dy, p, mesh, lock):
    acc = 0.0
    t = t0
    for _ in range(n):
        krhs.rhs(t, y, dy, p, mesh, lock)
        acc += dy[3]
        t += dt
    return acc


@njit
def _loop_lookup(n, phi0, dphi, mesh):
    acc = 0.0
    phi = phi0
    for _ in range(n):
        k, x = krhs.lookup(phi, mesh)
        acc += k + x
        phi += dphi
    return acc


@njit
def _loop_mesh_force(n, t0, dt, y, p, mesh):
    acc = 0.0
    t = t0
    for _ in range(n):
        wd, wb, k, x = krhs.mesh_force(t, y, p, mesh)
        acc += wd
        t += dt
    return acc


@njit
def _loop_dp_step(n, t0, h, y, Kst, ynew, ytmp, p, mesh, rtol, atol):
    acc = 0.0
    t = t0
    for _ in range(n):
        acc += kstep.dp_step(t, y, h, Kst, ynew, ytmp, p, mesh, 0, rtol, atol, 12)
        t += 1e-3 * h
    return acc


@njit
def _loop_dense(n, h, y, Kst, out):
    acc = 0.0
    th = 0.0
    for _ in range(n):
        kstep.dense(th, h, y, Kst, out)
        acc += out[3]
        th += 0.618
        if th > 1.0:
            th -= 1.0
    return acc


@njit
def _loop_record(n, spacing, y, p, mesh, share, s1, s2, eps, red, hist):
    ext = np.empty((6, 50))  # pair-share extremes at 50 output phases, once per run
    kout.engagement_extremes(share, s1, s2, eps, 50, ext)
    reg = 1
    eng = (share, s1, s2, eps, ext)
    for j in range(n):
        reg = kout.record(j, j * spacing, y, p, mesh, eng, (0, 0, 0.0), red, hist, reg)
    return reg


@njit
def _rhs_into(t, y, dy, p, km, n):
    """User-side lower bound: the same equations, rectangular (previous-sample) table,
    parameters in an array, no allocation, no run-time option branches."""
    phi = p[22] * t
    i = int((phi - math.floor(phi)) * n)
    if i >= n:
        i -= n
    k = km[i]
    x = p[18] / k
    cm = p[20] * math.sqrt(k)
    delta = p[6] * y[2] - p[7] * y[4] + y[10] - y[8]
    ddelta = p[6] * y[3] - p[7] * y[5] + y[11] - y[9]
    wd = p[18] + k * (delta - x) + cm * ddelta
    if wd >= 0:
        w = wd
    else:
        wb = wd + k * p[19]
        w = wb if wb < 0 else 0.0
    tq1 = p[8] * (y[0] - y[2]) + p[10] * (y[1] - y[3])
    tq2 = p[9] * (y[4] - y[6]) + p[11] * (y[5] - y[7])
    dy[0] = y[1]
    dy[1] = (p[16] - tq1) / p[0]
    dy[2] = y[3]
    dy[3] = (tq1 - w * p[6]) / p[1]
    dy[4] = y[5]
    dy[5] = (w * p[7] - tq2) / p[2]
    dy[6] = y[7]
    dy[7] = (tq2 - p[17]) / p[3]
    dy[8] = y[9]
    dy[9] = (w - p[14] * y[9] - p[12] * y[8]) / p[4]
    dy[10] = y[11]
    dy[11] = (-w - p[15] * y[11] - p[13] * y[10]) / p[5]


@njit
def _loop_user_into(n, t0, dt, y, dy, p, km):
    acc = 0.0
    t = t0
    nk = km.size
    for _ in range(n):
        _rhs_into(t, y, dy, p, km, nk)
        acc += dy[3]
        t += dt
    return acc


def _ns_per_call(fn, n, repeat=5) -> float:
    fn(1000)  # compile / warm
    best, _ = C.best_of(lambda: fn(n), repeat=repeat)
    return best / n * 1e9


def micro(quick: bool) -> tuple[list[dict], dict]:
    n = 200_000 if quick else 2_000_000
    sysC = ozguven1991("C")
    rpm = 8000.0
    st = Settings()
    p = params_vector(sysC, rpm, st)
    y = initial_state(sysC, st)
    y[3] += 0.5  # small velocity disturbance: a non-trivial state in contact
    y[9] += 1e-3
    km, xs, period, interp, bps, share, s1, s2, eps = table_arrays(sysC.mesh)
    fm = p[L.P_FMESH]
    dt = 0.37 / (fm * 997)  # look-ups walk over the table
    lo, hi = -math.inf, math.inf
    dy = np.empty(12)
    Kst = np.zeros((7, 12))
    mesh = (km, xs, period, interp, lo, hi)
    krhs.rhs(0.0, y, Kst[0], p, mesh, 0)
    for s in range(1, 7):
        Kst[s] = Kst[0]
    ynew, ytmp = np.empty(12), np.empty(12)
    h = 0.01 / fm
    red = np.zeros(L.N_RED)
    kout.reset_reductions(red)
    hist = np.empty((0, L.N_HIST))
    spacing = 1.0 / (50 * fm)

    from bench_scipy import PARAM_ORDER, _rhs_numba, constants

    cu = constants(sysC, rpm)
    pu = np.array([cu[k] for k in PARAM_ORDER])

    @njit
    def loop_user_alloc(n, t0, dt, y, p, km, xs):
        acc = 0.0
        t = t0
        for _ in range(n):
            d = _rhs_numba(t, y, p, km, xs, 1.0, False, -1e300, 1e300)
            acc += d[3]
            t += dt
        return acc

    cases = {
        "kernel rhs (switch evaluated)": lambda m: _loop_rhs(m, 0.0, dt, y, dy, p, mesh, 0),
        "kernel rhs (regime frozen, lock=1)": lambda m: _loop_rhs(m, 0.0, dt, y, dy, p, mesh, 1),
        "kernel lookup": lambda m: _loop_lookup(m, 0.0, 0.37 / 997, mesh),
        "kernel mesh_force": lambda m: _loop_mesh_force(m, 0.0, dt, y, p, mesh),
        "kernel dp_step (6 rhs + arithmetic + error norm)": lambda m: _loop_dp_step(
            m // 6, 0.0, h, y, Kst, ynew, ytmp, p, mesh, 1e-6, 1e-12) if m >= 6 else 0.0,
        "kernel dense (one output point)": lambda m: _loop_dense(m, h, y, Kst, ytmp),
        "kernel record (one output point)": lambda m: _loop_record(m, spacing, y, p, mesh, share, s1, s2, eps, red, hist),
        "user-side rhs, in place (lower bound)": lambda m: _loop_user_into(m, 0.0, dt, y, dy, pu, np.ascontiguousarray(km)),
        "user-side rhs, allocating (as for scipy)": lambda m: loop_user_alloc(m, 0.0, dt, y, pu, np.ascontiguousarray(km), np.ascontiguousarray(xs)),
    }
    if quick:  # CI: the three that the checks need (each loop is compiled in-process)
        keep = ("kernel rhs (switch evaluated)", "kernel dp_step (6 rhs + arithmetic + error norm)",
                "user-side rhs, in place (lower bound)")
        cases = {k: v for k, v in cases.items() if k in keep}
    rows, ns = [], {}
    for label, fn in cases.items():
        try:
            if label.startswith("kernel dp_step"):
                fn(6000)
                best, _ = C.best_of(lambda: fn(n), repeat=5)
                val = best / (n // 6) * 1e9
            else:
                val = _ns_per_call(fn, n)
        except Exception as exc:  # the kernel's signatures may change under us
            rows.append({"piece": label, "ns / call": math.nan, "note": f"n/a: {type(exc).__name__}"})
            ns[label] = math.nan
            continue
        ns[label] = val
        rows.append({"piece": label, "ns / call": val, "note": ""})
    rhs_ns = ns["kernel rhs (switch evaluated)"]
    step_ns = ns["kernel dp_step (6 rhs + arithmetic + error norm)"]
    for r in rows:
        if r["piece"].startswith("kernel dp_step") and math.isfinite(step_ns):
            r["note"] = (f"{step_ns / 6:.1f} ns per stage; stage arithmetic + norm = "
                         f"{step_ns - 6 * rhs_ns:.0f} ns/step ({100 * (1 - 6 * rhs_ns / step_ns):.0f} %)")
    return rows, ns


# ------------------------------------------------------------------ whole runs
def kernel_time(system, rpm, repeat=3, clock=time.perf_counter, **kw):
    best = math.inf
    for _ in range(repeat):
        with C.KernelTimer(clock) as kt:
            r = simulate(system, rpm, history=False, **kw)
        best = min(best, kt.seconds)
    return best, r.metrics


def runs(quick: bool, ns: dict) -> tuple[list[dict], list[dict], dict]:
    if quick:
        cases = [("A", 8000), ("C", 8000)]
        settle, record, repeat = 20, 5, 2
    else:
        cases = [(s, r) for s in "AC" for r in (4000, 8000, 12000, 16000)]
        settle, record, repeat = 100, 20, 3
    ppc = 50
    n_out = (settle + record) * ppc
    t_step = ns.get("kernel dp_step (6 rhs + arithmetic + error norm)", math.nan)
    t_out = ns.get("kernel dense (one output point)", math.nan) + ns.get("kernel record (one output point)", math.nan)
    t_rhs = ns.get("kernel rhs (switch evaluated)", math.nan)
    per_eval, switch_rows = [], []
    combos = [(False, False), (True, False), (False, True), (True, True)]
    summary = {"ns_per_eval": [], "unexplained": [], "bp_saving": [], "loc_saving": [],
               "rejected_share": []}
    for name, rpm in cases:
        system = ozguven1991(name)
        w0 = system.static_load
        _, ref = kernel_time(system, rpm, repeat=1, settle_cycles=settle, record_cycles=record,
                             rtol=1e-10, atol=1e-15)
        res = {}
        for bp, loc in combos:
            sec, m = kernel_time(system, rpm, repeat=repeat, settle_cycles=settle,
                                 record_cycles=record, breakpoints=bp, locate_switches=loc)
            res[(bp, loc)] = (sec, m)
            att = m["steps"] + m["rejected_steps"]
            switch_rows.append({
                "system": name, "rpm": rpm, "breakpoints": bp, "locate switches": loc,
                "steps": m["steps"], "rejected": m["rejected_steps"],
                "rejected %": 100 * m["rejected_steps"] / att, "rhs evals": m["rhs_evals"],
                "located switches": m["located_switches"], "kernel ms": sec * 1e3,
                "time vs off/off": sec / res[(False, False)][0],
                "err max W / W0": abs(m["max_mesh_force"] - ref["max_mesh_force"]) / w0,
                "err DF": abs(m["df_force"] - ref["df_force"]),
            })
        sec, m = res[(True, True)]
        att = m["steps"] + m["rejected_steps"]
        restarts = m["rhs_evals"] - 6 * att - 2
        model = (att * t_step + n_out * t_out + max(restarts, 0) * t_rhs) * 1e-9
        per_eval.append({
            "system": name, "rpm": rpm, "kernel ms": sec * 1e3, "steps": m["steps"],
            "rejected %": 100 * m["rejected_steps"] / att, "rhs evals": m["rhs_evals"],
            "ns / eval (total)": sec / m["rhs_evals"] * 1e9,
            "steps share %": 100 * att * t_step * 1e-9 / sec,
            "outputs share %": 100 * n_out * t_out * 1e-9 / sec,
            "restarts share %": 100 * max(restarts, 0) * t_rhs * 1e-9 / sec,
            "unexplained %": 100 * (1 - model / sec),
        })
        summary["ns_per_eval"].append(sec / m["rhs_evals"] * 1e9)
        summary["unexplained"].append(1 - model / sec)
        summary["bp_saving"].append(res[(False, True)][1]["rhs_evals"] / m["rhs_evals"])
        summary["loc_saving"].append(res[(True, False)][1]["rhs_evals"] / m["rhs_evals"])
        summary["rejected_share"].append(m["rejected_steps"] / att)
    summary.update(settle=settle, record=record)
    return per_eval, switch_rows, summary


#: What-if builds of the kernel: label -> (kernel file, regex on its source, replacement).
WHAT_IF = {
    # every float division gets a ZeroDivisionError path, so the helpers keep exception
    # call paths and are not inlined
    "error_model=python": ("jit.py", r'^(JIT_ALLOC = dict\([^)]*)error_model="numpy"',
                           r'\1error_model="python"'),
    # Numba's reference-counted runtime in every function, not only the allocating drivers
    "NRT everywhere": ("jit.py", r'^JIT = dict\(JIT_ALLOC, _nrt=False\)$', 'JIT = dict(JIT_ALLOC)'),
    # issue 14: the parameters read from the array at every use (no tuple, so no
    # specialisation either: the model and method are read at run time)
    "parameters from the array": ("driver.py", r'^(\s+)if spec == SPEC_DYTEM_STE:\n\s+p = params_tuple_dytem_ste\(params\)'
                                  r'\n\s+else:\n\s+p = params_tuple\(params\)$', r'\1p = params'),
    # issue 14, profile: the cost of the free-flight enclosure (a timing what-if only: with
    # it off every free-flight step skips its probes, so results may differ)
    "free-flight enclosure off": ("events.py", r'^(\s+)if reg1 == 2 and free_flight_clear_at\([^:]*\):$',
                                  r'\1if True:'),
}


def what_if(cases, label: str) -> list[dict]:
    """What one of the kernel's compile choices buys, measured: the kernel module's current
    source with the edit :data:`WHAT_IF` [label], loaded from a temporary copy (the
    package is untouched). Same inputs, results compared bit for bit. Timed in CPU seconds
    of the kernel's thread, interleaved (now, what-if, now, ...), best of 5 each."""
    import _kernel_copy

    fname, pattern, repl = WHAT_IF[label]
    rows = []
    with _kernel_copy.what_if([(fname, pattern, repl)], "whatif_kernel") as alt:
        if alt is None:
            return [{"case": f"n/a: the source line for {label!r} not found in {fname}"}]
        orig = driver.run_point
        cpu = time.thread_time
        for name, rpm in cases:
            system = ozguven1991(name)
            driver.run_point = alt.run_point
            try:
                kernel_time(system, rpm, repeat=1)  # compile
            finally:
                driver.run_point = orig
            t0 = t1 = math.inf
            for _ in range(5):
                s0, m0 = kernel_time(system, rpm, repeat=1, clock=cpu)
                driver.run_point = alt.run_point
                try:
                    s1, m1 = kernel_time(system, rpm, repeat=1, clock=cpu)
                finally:
                    driver.run_point = orig
                t0, t1 = min(t0, s0), min(t1, s1)
            same = all(m0[k] == m1[k] for k in ("steps", "rejected_steps", "max_mesh_force", "df_force"))
            rows.append({"system": name, "rpm": rpm, "kernel ms": t0 * 1e3,
                         f"{label} ms": t1 * 1e3, "speed-up of the kernel's choice": t1 / t0,
                         "ns / eval now": t0 / m0["rhs_evals"] * 1e9,
                         "ns / eval what-if": t1 / m1["rhs_evals"] * 1e9,
                         "bitwise same results": same})
    return rows


def main(quick: bool = False) -> C.Report:
    rep = C.Report("kernel", "Kernel cost per RHS evaluation, profile, and discontinuity handling", quick)
    simulate(ozguven1991("C"), 8000, settle_cycles=1, record_cycles=1)  # load the JIT cache
    t0 = time.perf_counter()
    micro_rows, ns = micro(quick)
    rep.data["micro_compile_and_run_s"] = time.perf_counter() - t0
    rep.table("Micro-benchmarks (jitted loop, N calls, best of 5; system C at 8000 rpm state)",
              micro_rows)
    per_eval, switch_rows, s = runs(quick, ns)
    rep.table(f"Whole runs ({s['settle']} settle + {s['record']} record cycles, rtol 1e-6, "
              "defaults: breakpoints and switch location on): kernel time per RHS evaluation "
              "and the cost model (shares of the measured kernel time)", per_eval)
    rep.table("Discontinuity handling: breakpoints (stop at the table's jumps) and switch location "
              "(errors against the same run at rtol 1e-10, atol 1e-15)", switch_rows)
    if not quick:
        cases = [("A", 8000), ("C", 8000), ("C", 16000)]
        for variant, title in (
                ("error_model=python",
                 "What error_model='numpy' buys (measured): the kernel compiled with Numba's "
                 "default error_model='python' instead (100 settle + 20 record cycles)"),
                ("NRT everywhere",
                 "What compiling the non-allocating kernel functions without Numba's "
                 "reference-counted runtime buys (measured): the kernel with NRT in every "
                 "function instead (100 settle + 20 record cycles)"),
                ("parameters from the array",
                 "What the parameter tuple and the DYTEM/STE specialisation buy (measured): the "
                 "kernel reading every parameter from the array instead (issue 14)"),
                ("free-flight enclosure off",
                 "Profile: the share of the free-flight enclosure (measured): the kernel "
                 "without it (every free-flight step unprobed; results may differ)")):
            rows = what_if(cases, variant)
            rep.table(title, rows)
            rep.data["what_if_" + variant.lower().replace("=", "_").replace(" ", "_").replace("-", "_")] = rows
    rhs_ns = ns["kernel rhs (switch evaluated)"]
    rep.target("kernel rhs alone (jitted loop)", rhs_ns, RHS_TARGET_NS, higher=False, unit=" ns")
    worst = max(s["ns_per_eval"])
    rep.target("kernel time / rhs_evals in whole runs (worst point)", worst, RHS_TARGET_NS,
               higher=False, unit=" ns", detail=f"median {C.median(s['ns_per_eval']):.0f} ns")
    # a ratio in the same run: driver overhead per evaluation relative to the bare rhs
    rep.target("whole-run ns per eval / bare rhs ns (overhead factor, worst)", worst / rhs_ns, 3.0,
               higher=False, unit="x", gross=30.0)
    rep.data.update(summary=s, micro_ns=ns)
    user = ns.get("user-side rhs, in place (lower bound)", math.nan)
    rep.note(f"The kernel's rhs costs {rhs_ns / user:.1f}x the user-side in-place RHS of the same "
             f"equations ({rhs_ns:.0f} vs {user:.0f} ns): it adds the table look-up with period "
             "wrap, c_m = coef sqrt(k_m) and the method/model switches. The kernel is compiled "
             "with error_model='numpy' (Numba's default 'python' gives every float division a "
             "ZeroDivisionError path and keeps the helpers from inlining; full mode measures "
             "the difference).")
    rep.note(f"Rejected share of attempted steps (defaults): median "
             f"{100 * C.median(s['rejected_share']):.1f} %, max {100 * max(s['rejected_share']):.1f} %.")
    rep.note(f"RHS evaluations without breakpoints / with (switch location on): median "
             f"{C.median(s['bp_saving']):.2f}x; without switch location / with (breakpoints on): "
             f"median {C.median(s['loc_saving']):.2f}x.")
    rep.note("Cost model: attempted steps x dp_step + outputs x (dense + record) + restarts x rhs, "
             "with the micro-benchmark costs; 'unexplained' is the driver loop (step control, "
             "breakpoint/event bookkeeping, event iterations, cache misses of the real run).")
    return rep


if __name__ == "__main__":
    C.standalone(main)
