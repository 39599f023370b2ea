"""Issue 7: the paper-reproduction sweep by shooting with continuation vs by time marching.

* Full mode: every case and speed of ``sweeps/ozguven1991.toml`` (systems A-E and DYTE,
  4000-16000 rpm). Quick mode (CI): System A over 8000-12000 rpm, a representative
  line through the jump.
* Time marching: :func:`dytem_fast.sweep` with the file's settings (steady start, 100
  settling + 20 recorded cycles). Shooting: :func:`dytem_fast.continuation.continuation_sweep`
  with ``direction="up"`` (one steady state per point, as time marching gives), same
  settings; the orbits are recorded over one period. The down sweep is run too, to
  know where the steady state is unique (up and down give the same orbit).
* Accuracy, where unique: dynamic factors (pinion and gear) against time marching. Where
  they differ by more than 1 %, a long time march (1600 settling cycles) of that point
  decides which one is the steady state.
* Profile (System A line, one thread): kernel time by kind of run (Newton and guess
  evaluations, finite-difference Jacobians, fallback marches) and Python overhead.
"""

from __future__ import annotations

import time

import numpy as np

import _common as C

TARGET_SPEEDUP = 5.0
GROSS_STEP_RATIO = 2.5  # below this the shooting path has regressed badly (quick: 2.63;
# 3.9 before issue 12 located the branch end: the quick line has one fold in 17 points)
DF_TOLERANCE = 0.01
UNIQUE_RTOL = 1e-4  # up and down orbits equal (Newton tol 1e-6 in the energy norm)
LONG_SETTLE = 1600


def _cases(quick: bool):
    from dytem_fast.config import load_sweep

    spec = load_sweep(C.ROOT / "sweeps" / "ozguven1991.toml")
    settings = dict(spec.settings)
    if quick:
        names = ["A"]
        rpm = np.arange(8000.0, 12001.0, 250.0)
    else:
        names = list(spec.systems)
        rpm = spec.rpm
    pick = lambda d: {n: d[n] for n in names}  # noqa: E731
    return pick(spec.systems), rpm, pick(spec.methods), pick(spec.models), settings


class _Profile:
    """Kernel time by kind of run, by wrapping kernel.driver.run_point (one thread only)."""

    def __init__(self):
        self.kinds: dict[str, list] = {}
        self.in_jacobian = False

    def __enter__(self):
        from dytem_fast import periodmap
        from dytem_fast.kernel import driver, layout

        self._mods = (driver, periodmap.PeriodMap)
        self._run, self._jac = driver.run_point, periodmap.PeriodMap.jacobian
        run, jac, prof = self._run, self._jac, self

        def timed(*args):
            t0 = time.perf_counter()
            out = run(*args)
            dt = time.perf_counter() - t0
            kind = ("finite-difference Jacobian runs" if prof.in_jacobian else
                    "time marches (fallback where a branch ends)" if args[11] > 0 else
                    "Newton, guess and recording runs (one period)")
            k = prof.kinds.setdefault(kind, [0, 0.0, 0])
            k[0] += 1
            k[1] += dt
            k[2] += int(args[22][layout.R_STEPS])  # run_point's reductions array: its steps
            return out

        def jacobian(pm, u, g0):
            prof.in_jacobian = True
            try:
                return jac(pm, u, g0)
            finally:
                prof.in_jacobian = False

        driver.run_point = timed
        periodmap.PeriodMap.jacobian = jacobian
        return self

    def __exit__(self, *exc):
        self._mods[0].run_point = self._run
        self._mods[1].jacobian = self._jac
        return False


def main(quick: bool = False) -> C.Report:
    rep = C.Report("shooting", "Shooting + continuation vs time marching (paper sweep)", quick)
    from dytem_fast import simulate, sweep
    from dytem_fast.continuation import continuation_sweep
    systems, rpm, methods, models, settings = _cases(quick)
    shoot_set = {k: v for k, v in settings.items() if k != "start"}
    threads = C.available_cores()
    first = next(iter(systems))
    # warm-up: load the JIT caches of both paths
    sweep({first: systems[first]}, [9000.0], **settings)
    continuation_sweep({first: systems[first]}, [9000.0], direction="up", **shoot_set)

    # time marching and the up sweep on all threads, and (full mode) on one thread: on a
    # shared machine the parallel ceiling varies, and one thread compares the work alone
    walls = {}
    for th in ([threads] if quick or threads == 1 else [threads, 1]):
        t0 = time.perf_counter()
        tm = sweep(systems, rpm, method=methods, model=models, threads=th, **settings)
        walls["tm", th] = time.perf_counter() - t0
        t0 = time.perf_counter()
        up = continuation_sweep(systems, rpm, direction="up", method=methods, model=models,
                                threads=th, **shoot_set)
        walls["up", th] = time.perf_counter() - t0
    t0 = time.perf_counter()
    down = continuation_sweep(systems, rpm, direction="down", method=methods, model=models,
                              threads=threads, **shoot_set)
    walls["down", threads] = time.perf_counter() - t0
    t_tm = walls["tm", threads]
    speedup = t_tm / walls["up", threads]
    table = []
    for (kind, th), wall in walls.items():
        df = {"tm": tm, "up": up, "down": down}[kind]
        table.append({"method": {"tm": "time marching (100 + 20 cycles)",
                                 "up": "shooting, continuation up",
                                 "down": "shooting, continuation down"}[kind],
                      "threads": th, "wall s": wall, "kernel steps": int(df["steps"].sum()),
                      "speed-up over TM (same threads)": walls["tm", th] / wall})
    table.sort(key=lambda r: (-r["threads"], r["method"] != "time marching (100 + 20 cycles)"))
    rep.table(f"Wall time, {len(tm)} points ({len(systems)} curves x {rpm.size} speeds)", table)
    per = []
    for name in systems:
        a, b, c = (x[x["system"] == name] for x in (tm, up, down))
        per.append({"curve": name, "steps TM": int(a["steps"].sum()),
                    "steps up": int(b["steps"].sum()),
                    "steps ratio": a["steps"].sum() / b["steps"].sum(),
                    "not converged (up)": int((~b["converged"]).sum()),
                    "jumps up / down": f"{int(b['jump'].sum())} / {int(c['jump'].sum())}"})
    rep.table("Kernel work per curve", per)

    # --- accuracy where the steady state is unique
    u = up["df_pinion"].to_numpy()
    unique = (up["converged"].to_numpy() & down["converged"].to_numpy()
              & (np.abs(u - down["df_pinion"].to_numpy()) <= UNIQUE_RTOL * u))
    dev = np.maximum(np.abs(up["df_pinion"].to_numpy() / tm["df_pinion"].to_numpy() - 1),
                     np.abs(up["df_gear"].to_numpy() / tm["df_gear"].to_numpy() - 1))
    off = np.flatnonzero(unique & ~(dev <= DF_TOLERANCE))
    checked = off[np.argsort(-dev[off])][: (4 if quick else 40)]
    rows, resolved = [], 0
    for sysname in dict.fromkeys(up["system"].iloc[checked]):
        idx = [i for i in checked if up["system"].iloc[i] == sysname]
        speeds = up["rpm"].iloc[idx].to_numpy()
        long = sweep({sysname: systems[sysname]}, speeds, method=methods[sysname],
                     model=models[sysname], threads=threads,
                     **{**settings, "settle_cycles": LONG_SETTLE})
        for k, i in enumerate(idx):
            d_long = max(abs(up["df_pinion"].iloc[i] / long["df_pinion"].iloc[k] - 1),
                         abs(up["df_gear"].iloc[i] / long["df_gear"].iloc[k] - 1))
            resolved += d_long <= DF_TOLERANCE
            rows.append({"curve": sysname, "rpm": float(up["rpm"].iloc[i]),
                         "df_pinion shooting": float(up["df_pinion"].iloc[i]),
                         "TM 100 cycles": float(tm["df_pinion"].iloc[i]),
                         f"TM {LONG_SETTLE} cycles": float(long["df_pinion"].iloc[k]),
                         "TM settled flag": bool(tm["settled"].iloc[i]),
                         "|shooting / long TM - 1|": d_long})
    n_u = int(unique.sum())
    within = int((unique & (dev <= DF_TOLERANCE)).sum())
    rep.table("Dynamic factors where the steady state is unique (up = down)", [{
        "unique points": n_u, "of": len(up),
        "within 1 % of TM (100 cycles)": within,
        "max deviation within those": float(dev[unique & (dev <= DF_TOLERANCE)].max())
        if within else None,
        "beyond 1 %": len(off), "long-TM checked": len(checked),
        "of those, shooting = long TM within 1 %": resolved}])
    if rows:
        rows.sort(key=lambda r: (r["curve"], r["rpm"]))
        rep.table(f"Points beyond 1 %: a {LONG_SETTLE}-cycle march decides", rows)
    # points beyond 1 % that were not long-marched (more than the cap) count as misses
    rep.target("share of unique points where shooting = the (long) time-marched steady "
               "state within 1 %", (within + resolved) / max(n_u, 1), 1.0,
               detail=f"{within} of {n_u} within 1 % of the 100-cycle march, {resolved} of "
                      f"{len(checked)} others within 1 % of a {LONG_SETTLE}-cycle march, "
                      f"{len(off) - len(checked)} not checked")
    rep.require("every long-marched point agrees with shooting within 1 %",
                resolved == len(checked))
    subset = " (quick: one 17-point line, its start and jump spread over few points)" if quick else ""
    rep.target(f"speed-up, shooting + continuation (up) over time marching ({threads} "
               f"threads, wall){subset}", speedup, TARGET_SPEEDUP, unit="x")
    if ("tm", 1) in walls and threads > 1:
        rep.target("speed-up, shooting + continuation (up) over time marching (1 thread, "
                   "wall)", walls["tm", 1] / walls["up", 1], TARGET_SPEEDUP, unit="x")
    # the gross-regression check is on the kernel work, which no machine load changes
    rep.target(f"kernel-step ratio, time marching / shooting (up){subset}",
               tm["steps"].sum() / up["steps"].sum(), TARGET_SPEEDUP, unit="x",
               gross=GROSS_STEP_RATIO)

    # --- profile: where the shooting time goes (System A line, one thread)
    line = {first: systems[first]}
    prpm = rpm if quick else np.arange(8000.0, 12001.0, 100.0)
    t0 = time.perf_counter()
    with _Profile() as prof:
        pf = continuation_sweep(line, prpm, direction="up", threads=1, **shoot_set)
    wall = time.perf_counter() - t0
    kernel = sum(k[1] for k in prof.kinds.values())
    prow = [{"part": kind, "kernel calls": k[0], "steps": k[2], "seconds": k[1],
             "share of wall": k[1] / wall} for kind, k in sorted(prof.kinds.items())]
    prow.append({"part": "Python (Newton algebra, set-up, table)", "kernel calls": None,
                 "steps": None, "seconds": wall - kernel, "share of wall": 1 - kernel / wall})
    rep.table(f"Profile: {first}, {prpm.size} speeds {prpm[0]:.0f}-{prpm[-1]:.0f} rpm, up, "
              f"1 thread, {wall:.2f} s ({wall / prpm.size * 1e3:.1f} ms per point; "
              f"time marching {t_tm / len(tm) * threads * 1e3:.1f} ms per point-thread)", prow)
    r = simulate(systems[first], 9000.0, start="shooting", history=False)
    rep.note(f"A continued point costs about n + 3 one-period runs (n = 10 reduced "
             f"coordinates for DYTEM, 2 for DYTE); the Jacobian at the orbit, needed for "
             f"the Floquet multipliers, is most of it. A point shot from the static state "
             f"(no neighbour, 9000 rpm) took {r.metrics['newton_iterations']} Newton iterations, "
             f"{r.metrics['steps']} steps here; a time-marched point "
             f"{int(tm['steps'].mean())} steps on average. Jumps and points without a "
             f"periodic orbit fall back to a {settings['settle_cycles']}-cycle march.")
    rep.data.update(walls={f"{k}@{t}": w for (k, t), w in walls.items()}, speedup=speedup,
                    jumps_up=up.attrs["jump_speeds"], jumps_down=down.attrs["jump_speeds"],
                    pf_rows=len(pf))
    return rep


if __name__ == "__main__":
    C.standalone(main)
