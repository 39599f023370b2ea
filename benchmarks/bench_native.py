"""Issue 14: the kernel against a native build of the same method and equations.

``benchmarks/native/dopri5.c`` is a plain C Dormand-Prince 5(4) of the 12 equations
(Hairer's step control, HINIT, dense output at the output points, max/min mesh force over
the recording window; no breakpoints, no switch location). It is written from MODEL.md
and shares no code with the kernel: its constants come from ``bench_scipy.constants`` (the
user-side model) and it reads only the mesh table's samples. It is built here, at
benchmark time, with the system C compiler (``cc`` or ``$CC``), twice: ``-O3`` and
``-O3 -march=native`` (the C code uses no ``fmax``: on some Intel hosts ``-march=native``
makes glibc's ``fmax`` slow through AVX-SSE transitions). Without a compiler the
benchmark reports that it was skipped. It is called through ctypes, so only the
integration is timed, as for the kernel (``kernel.driver.run_point`` called directly, with the
same arrays ``simulate`` would pass; no Python set-up, no history).

1. Cost per right-hand-side evaluation: the kernel with ``breakpoints=False,
   locate_switches=False`` (the C code's treatment) against the C build, on systems A and C.
   Target: kernel ns/eval within 1.25x of native.
2. Whole points: the kernel with its defaults (breakpoints and switch location on) against
   the C build, systems A-E at 8000, 10000, 12500 and 15000 rpm. Target: no slower
   (kernel ms / C ms <= 1).
3. (full mode) The main job's grid (systems A-E, 4000-16000 rpm by 100, 100 settle + 20
   record cycles; the DYTE case is left out: the C code has only the 12-state model):
   CPU seconds of the kernel on one thread against the C build on one core. Target <= 1.
4. (full mode) A profile of the whole points slower than native or separated (free flight
   in at least 20 % of the window): their free-flight share and the kernel's time without
   the free-flight enclosure (a what-if build), which is what the enclosure costs there
   (the C code evaluates the switch at every stage instead).

Correctness of the baseline: its max mesh force against the kernel's run with the same
treatment (no breakpoints, no switch location), relative to W0; a disagreement above
1e-3 W0 is a gross failure (the two would not be doing the same work).

Timings are interleaved (C, kernel, C, kernel, ...) and the best of several repetitions
is kept: the machine is shared. They are CPU seconds of the calling thread
(``time.thread_time``: both codes run single-threaded in that thread), not wall time, so
the time the thread waits for a core on a loaded machine is not counted; on a quiet
machine the two agree.
"""

from __future__ import annotations

import ctypes
import math
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

import _common as C
from bench_scipy import PARAM_ORDER, constants, steady_state
from dytem_fast.kernel import driver, layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.presets import ozguven1991

SOURCE = Path(__file__).resolve().parent / "native" / "dopri5.c"
BUILDS = {"O3": ["-O3"], "O3 march=native": ["-O3", "-march=native"]}
NS_EVAL_TARGET = 1.25
POINT_TARGET = 1.0
GRID_TARGET = 1.0
AGREE_GROSS = 1e-3  # of W0


# ------------------------------------------------------------------ the native build
def compiler() -> str | None:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    return cc if cc and shutil.which(cc) else None


def build(cc: str, flags: list[str], outdir: Path) -> ctypes.CDLL:
    """Compile the baseline into a shared library and load it."""
    name = "dopri5_" + "_".join(f.strip("-").replace("=", "_") for f in flags) + ".so"
    lib = outdir / name
    cmd = [cc, *flags, "-shared", "-fPIC", "-o", str(lib), str(SOURCE), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=120)
    dll = ctypes.CDLL(str(lib))
    f = dll.dp_run
    dp = ctypes.POINTER(ctypes.c_double)
    f.argtypes = [dp, dp, dp, ctypes.c_int, ctypes.c_double, ctypes.c_int, dp, ctypes.c_int,
                  ctypes.c_int, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                  ctypes.c_long, dp]
    f.restype = ctypes.c_int
    return dll


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class NativePoint:
    """One operating point prepared for the C code (user-side constants, steady start)."""

    def __init__(self, system, rpm, settle, record, ppc=50, rtol=1e-6, atol=1e-12,
                 max_step=0.25):
        mesh = system.mesh
        c = constants(system, rpm)
        self.c = np.array([c[k] for k in PARAM_ORDER], dtype=float)
        self.km = np.ascontiguousarray(mesh.mesh_stiffness, dtype=float)
        self.xs = np.ascontiguousarray(mesh.static_te, dtype=float)
        self.period = float(mesh.period)
        self.linear = int(mesh.interpolation == "linear")
        self.y0 = steady_state(c, mesh)
        self.w0 = c["W0"]
        self.args = (settle, record, ppc, rtol, atol, max_step / c["fm"],
                     20000 * (settle + record))
        self.out = np.zeros(19)

    def run(self, dll) -> dict:
        settle, record, ppc, rtol, atol, hmax, budget = self.args
        status = dll.dp_run(_ptr(self.c), _ptr(self.km), _ptr(self.xs), self.km.size,
                            self.period, self.linear, _ptr(self.y0), settle, record, ppc,
                            rtol, atol, hmax, budget, _ptr(self.out))
        o = self.out
        return dict(status=status, nfev=int(o[0]), steps=int(o[1]), rejected=int(o[2]),
                    max_w=o[3], min_w=o[4])


class KernelPoint:
    """The same point for the kernel: ``kernel.driver.run_point`` with simulate()'s arrays."""

    def __init__(self, system, rpm, settle, record, ppc=50, *, breakpoints=True,
                 locate=True, model="dytem"):
        st = Settings(settle_cycles=settle, record_cycles=record, points_per_cycle=ppc,
                      breakpoints=breakpoints, locate_switches=locate, model=model)
        self.p = params_vector(system, rpm, st)
        self.y0 = initial_state(system, st)
        self.tab = table_arrays(system.mesh)
        self.st = st
        self.w0 = system.static_load
        self.red = np.zeros(L.N_RED)
        self.hist = np.zeros((0, L.N_HIST))

    def run(self, entry=None) -> dict:
        """The run by ``kernel.driver.run_point``, or by ``entry`` (a what-if build's)."""
        st = self.st
        km, xs, period, interp, bps, share, s1, s2, eps = self.tab
        status = (entry or driver.run_point)(self.p, km, xs, period, interp, bps, share, s1, s2, eps, self.y0,
                             st.settle_cycles, st.record_cycles, st.points_per_cycle, 0,
                             st.substeps, st.rtol, st.atol, st.max_step / self.p[L.P_FMESH],
                             st.step_budget, int(st.locate_switches), int(st.breakpoints),
                             self.red, self.hist, L.NO_STOP)
        r = self.red
        return dict(status=status, nfev=int(r[L.R_NFEV]), steps=int(r[L.R_STEPS]),
                    rejected=int(r[L.R_REJECTED]), max_w=r[L.R_MAX_W], min_w=r[L.R_MIN_W],
                    red=r.copy())


def cpu_per_call(fn, min_time: float) -> tuple[float, object]:
    """(thread CPU seconds per call, last result): calls repeated until ``min_time``."""
    return C.best_of(fn, 1, min_time, clock=time.thread_time)


def interleaved(fns: dict, repeat: int, min_time: float) -> dict:
    """Best CPU seconds per call of each callable, timed in turn ``repeat`` times."""
    best = {k: math.inf for k in fns}
    last = {}
    for _ in range(repeat):
        for k, fn in fns.items():
            dt, last[k] = cpu_per_call(fn, min_time)
            best[k] = min(best[k], dt)
    return best, last


# ------------------------------------------------------------------ parts
def per_eval(dlls: dict, points, settle, record, repeat, min_time) -> list[dict]:
    rows = []
    for name, rpm in points:
        system = ozguven1991(name)
        nat = NativePoint(system, rpm, settle, record)
        ker_plain = KernelPoint(system, rpm, settle, record, breakpoints=False, locate=False)
        ker = KernelPoint(system, rpm, settle, record)
        fns = {b: (lambda d=d: nat.run(d)) for b, d in dlls.items()}
        fns["kernel"] = ker_plain.run
        fns["kernel (defaults)"] = ker.run
        best, last = interleaved(fns, repeat, min_time)
        kp, kd = last["kernel"], last["kernel (defaults)"]
        row = dict(point=f"{name} {rpm:g}")
        for b in dlls:
            n = last[b]
            row[f"C {b} ms"] = 1e3 * best[b]
            row[f"C {b} ns/eval"] = 1e9 * best[b] / n["nfev"]
        n0 = last[next(iter(dlls))]
        row["C evals"] = n0["nfev"]
        row["kernel ms"] = 1e3 * best["kernel"]
        row["kernel evals"] = kp["nfev"]
        row["kernel ns/eval"] = 1e9 * best["kernel"] / kp["nfev"]
        c_best = min(1e9 * best[b] / last[b]["nfev"] for b in dlls)
        row["ns/eval kernel / C"] = row["kernel ns/eval"] / c_best
        row["defaults ms"] = 1e3 * best["kernel (defaults)"]
        row["defaults evals"] = kd["nfev"]
        row["defaults / C (whole point)"] = best["kernel (defaults)"] / min(best[b] for b in dlls)
        row["max W agree / W0"] = abs(kp["max_w"] - n0["max_w"]) / ker.w0
        row["ok"] = all(v["status"] == 0 for v in last.values())
        rows.append(row)
    return rows


def whole_points(dlls: dict, systems, speeds, settle, record, repeat, min_time) -> list[dict]:
    rows = []
    for name in systems:
        system = ozguven1991(name)
        for rpm in speeds:
            nat = NativePoint(system, rpm, settle, record)
            ker = KernelPoint(system, rpm, settle, record)
            fns = {b: (lambda d=d: nat.run(d)) for b, d in dlls.items()}
            fns["kernel"] = ker.run
            best, last = interleaved(fns, repeat, min_time)
            c_best = min(best[b] for b in dlls)
            n0 = last[next(iter(dlls))]
            red = last["kernel"]["red"]
            rows.append({"point": f"{name} {rpm:g}", "C ms": 1e3 * c_best,
                         "C evals": n0["nfev"], "kernel ms": 1e3 * best["kernel"],
                         "kernel evals": last["kernel"]["nfev"],
                         "kernel / C": best["kernel"] / c_best,
                         "evals kernel / C": last["kernel"]["nfev"] / n0["nfev"],
                         "free flight %": 100 * red[L.R_N_SEP] / red[L.R_N],
                         "ok": all(v["status"] == 0 for v in last.values())})
    return rows


#: the what-if build of the profile: a step that starts and ends in free flight is taken
#: without the enclosure and without probes (as if the enclosure had proved it); a step
#: that ends outside is probed as before. Unlike bench_kernel's "free-flight enclosure
#: off" (no probes at all in free flight), results equal the kernel's wherever the
#: enclosure proves every such step, so the difference is the enclosure's own cost.
ENCLOSURE_OFF = ("events.py", r'^(\s+)if reg1 == 2 and free_flight_clear_at\([^:]*\):$',
                 r'\1if reg1 == 2:')


#: the whole points the profile times: those slower than native and those in free flight
#: for at least this share of the recording window (where the enclosure runs)
PROFILE_FREE_FLIGHT = 20.0


def enclosure_profile(dll, rows: list[dict], settle, record, repeat, min_time) -> list[dict]:
    """What the free-flight enclosure costs at the separated points (``rows`` of
    :func:`whole_points`: those slower than native and those in free flight for at least
    :data:`PROFILE_FREE_FLIGHT` % of the recording window; issue 14 had the three slower
    than native among them): their free-flight share (output points of the recording window
    in separation), and the kernel timed against a what-if build of it without the
    free-flight enclosure (:data:`ENCLOSURE_OFF`, a copy of the kernel; the package is
    untouched), interleaved with the C build. Where the what-if's results equal the
    kernel's to the bit, the enclosure proved every free-flight step (its probes never
    ran) and the difference is the enclosure's own cost."""
    import _kernel_copy

    out = []
    with _kernel_copy.what_if([ENCLOSURE_OFF], "native_whatif_kernel") as alt:
        if alt is None:
            return [{"point": f"n/a: the enclosure's call not found in {ENCLOSURE_OFF[0]}"}]
        for row in rows:
            name, rpm = row["point"].split()
            system = ozguven1991(name)
            nat = NativePoint(system, float(rpm), settle, record)
            ker = KernelPoint(system, float(rpm), settle, record)
            off = KernelPoint(system, float(rpm), settle, record)
            fns = {"C": lambda: nat.run(dll), "kernel": ker.run,
                   "off": lambda: off.run(alt.run_point)}
            best, last = interleaved(fns, repeat, min_time)
            red = last["kernel"]["red"]
            out.append({
                "point": row["point"], "C ms": 1e3 * best["C"],
                "kernel ms": 1e3 * best["kernel"], "kernel / C": best["kernel"] / best["C"],
                "free flight %": 100 * red[L.R_N_SEP] / red[L.R_N],
                "enclosure off ms": 1e3 * best["off"],
                "enclosure share %": 100 * (1 - best["off"] / best["kernel"]),
                "enclosure off / C": best["off"] / best["C"],
                "bitwise same": bool(np.array_equal(red, last["off"]["red"])),
            })
    return out


def grid_cpu(dll, settle, record) -> dict:
    """CPU seconds of the main job's A-E grid: the kernel on one thread, the C build on
    one core (each point prepared beforehand; only the integrations are timed)."""
    speeds = np.arange(4000, 16000 + 1, 100, dtype=float)
    nat, ker = [], []
    for name in "ABCDE":
        system = ozguven1991(name)
        for rpm in speeds:
            nat.append(NativePoint(system, rpm, settle, record))
            ker.append(KernelPoint(system, rpm, settle, record))
    out = {}
    for label, fn in (("C", lambda: [q.run(dll) for q in nat]),
                      ("kernel", lambda: [q.run() for q in ker])):
        t0 = time.process_time()
        res = fn()
        out[f"{label} cpu s"] = time.process_time() - t0
        out[f"{label} failed"] = sum(r["status"] != 0 for r in res)
        out[f"{label} evals"] = sum(r["nfev"] for r in res)
    out["points"] = len(nat)
    out["kernel / C"] = out["kernel cpu s"] / out["C cpu s"]
    return out


# ------------------------------------------------------------------ main
def main(quick: bool = False) -> C.Report:
    rep = C.Report("native", "Kernel against a native C build of the same method and equations",
                   quick)
    cc = compiler()
    if cc is None:
        rep.note("Skipped: no C compiler found (cc, gcc or $CC); the native baseline is built "
                 "at benchmark time.")
        return rep
    version = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout
    rep.data["compiler"] = version.splitlines()[0] if version else cc
    KernelPoint(ozguven1991("C"), 8000, 1, 1).run()  # load the JIT cache
    with tempfile.TemporaryDirectory(prefix="dytem_native_") as tmp:
        dlls = {}
        for label, flags in BUILDS.items():
            try:
                dlls[label] = build(cc, flags, Path(tmp))
            except (subprocess.SubprocessError, OSError) as exc:
                rep.note(f"Build {label} failed ({exc}); left out.")
        if not dlls:
            rep.note("Skipped: the native baseline did not build.")
            return rep
        if quick:
            settle, record, repeat, min_time = 8, 2, 3, 0.02
            ev_points = [("C", 10000.0)]
            systems, speeds = "AC", [10000.0]
        else:
            settle, record, repeat, min_time = 80, 20, 5, 0.05
            ev_points = [("A", 10000.0), ("A", 12500.0), ("C", 10000.0), ("C", 12500.0)]
            systems, speeds = "ABCDE", [8000.0, 10000.0, 12500.0, 15000.0]
        ev = per_eval(dlls, ev_points, settle, record, repeat, min_time)
        rep.table(f"Cost per RHS evaluation ({settle} settle + {record} record cycles, rtol 1e-6, "
                  "50 outputs per cycle; kernel with breakpoints=False, locate_switches=False, "
                  "the C code's treatment; 'defaults' is the kernel with both on; best of "
                  f"{repeat}, interleaved)", ev)
        wp = whole_points(dlls, systems, speeds, settle, record, repeat, min_time)
        rep.table(f"Whole points: kernel defaults against the faster C build ({settle} + {record} "
                  "cycles)", wp)
        grid = None
        if not quick:
            fastest = min(dlls, key=lambda b: min(r[f"C {b} ms"] for r in ev))
            grid = grid_cpu(dlls[fastest], 100, 20)
            grid["C build"] = fastest
            rep.table("Main job grid (A-E, 4000-16000 rpm by 100, 100 + 20 cycles): CPU time on "
                      "one thread", [grid])
            slow = [r for r in wp if r["kernel / C"] > POINT_TARGET
                    or r["free flight %"] >= PROFILE_FREE_FLIGHT]
            if slow:
                prof = enclosure_profile(dlls[fastest], slow, settle, record, repeat, min_time)
                rep.table("Profile of the points slower than native or in free flight for at "
                          f"least {PROFILE_FREE_FLIGHT:g} % of the window: their free-flight "
                          "share and the kernel without the free-flight enclosure (what-if "
                          "build: steps that start and end in free flight unprobed, the others "
                          f"as now; best of {repeat}, interleaved with the C build)", prof)
                rep.data["enclosure_profile"] = prof
    worst_ev = max(r["ns/eval kernel / C"] for r in ev)
    rep.target("kernel ns/eval / native ns/eval (worst point)", worst_ev, NS_EVAL_TARGET,
               higher=False, unit="x", gross=4.0,
               detail="kernel " + ", ".join(f"{r['kernel ns/eval']:.0f}" for r in ev) + " ns")
    worst_pt = max(r["kernel / C"] for r in wp)
    slower = [r["point"] for r in wp if r["kernel / C"] > POINT_TARGET]
    rep.target("whole point kernel / native (worst of A-E x speeds)", worst_pt, POINT_TARGET,
               higher=False, unit="x", gross=4.0,
               detail=f"slower at {len(slower)} of {len(wp)}: {', '.join(slower) or 'none'}")
    if grid is not None:
        rep.target("main job grid CPU time kernel / native", grid["kernel / C"], GRID_TARGET,
                   higher=False, unit="x")
    agree = max(r["max W agree / W0"] for r in ev)
    rep.require("native baseline agrees with the kernel (max mesh force, same treatment)",
                agree <= AGREE_GROSS, detail=f"worst |dW| / W0 = {agree:.1e}")
    rep.require("every run ok", all(r["ok"] for r in ev + wp)
                and (grid is None or grid["C failed"] + grid["kernel failed"] == 0))
    rep.note(f"Compiler: {rep.data['compiler']}. The C code is built at benchmark time; "
             "ns/eval is the whole run's time over its RHS evaluations (stage arithmetic, "
             "error norm, step control and output points included), for both.")
    rep.data.update(per_eval=ev, whole_points=wp, grid=grid)
    return rep


if __name__ == "__main__":
    C.standalone(main)
