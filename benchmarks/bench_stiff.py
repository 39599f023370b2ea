"""Issue 14: quasi-static bearings (model "dytem-qs") on the stiff-bearing systems A and B.

Systems A and B have bearings of 3.5e12 N/m: a bearing mode near 1.9e6 rad/s, 46x the
mesh frequency at 16000 rpm, that carries no dynamics of interest but sets the step size
of an explicit method (its stability limit). Model "dytem-qs" replaces the bearing
equations by their static deflection under the mesh force (in series with the mesh spring,
:func:`dytem_fast.kernel.rhs.mesh_force`), which removes that mode.

1. Per point (A, B at 8000, 10000, 12500, 15000 rpm; 100 settle + 20 record cycles):
   kernel time of both models (``driver.run_point``, interleaved, best of several), RHS
   evaluations, and the error of "dytem-qs" against the full 12-state model: dynamic
   factors (target within 0.1 %), max mesh force, DTE peak-to-peak, and the bearing force
   (reported: the full model's bearing force carries the bearing mode's ringing at the
   mesh table's jumps, which the quasi-static model has not).
2. (full mode) The main job (``sweeps/ozguven1991.toml``, 726 points, 2 threads) both ways:
   as it is, and with A and B on "dytem-qs" (``sweeps/ozguven1991_qs.toml``); wall and CPU
   seconds, and the largest dynamic-factor difference over the grid. Moonshot target: <= 2 s.
"""

from __future__ import annotations

import math
import time

import numpy as np

import _common as C
from bench_native import KernelPoint, interleaved
from dytem_fast import sweep
from dytem_fast.kernel import pack
from dytem_fast.kernel import layout as L
from dytem_fast.presets import ozguven1991

DF_TARGET = 1e-3
SPEEDUP_TARGET = 5.0
MAIN_JOB_TARGET_S = 2.0
DF_KEYS = ("df_pinion", "df_gear", "df_force")


def _metrics(system, kp: KernelPoint, red) -> dict:
    static = np.array([pack.static_maxima(system.mesh, kp.st.points_per_cycle)])
    m = pack.metrics_from_reductions(red[None, :], np.array([L.OK]),
                                     np.array([system.static_load]), static)
    return {k: float(v[0]) for k, v in m.items()}


def per_point(systems, speeds, settle, record, repeat, min_time) -> list[dict]:
    rows = []
    for name in systems:
        system = ozguven1991(name)
        for rpm in speeds:
            full = KernelPoint(system, rpm, settle, record)
            qs = KernelPoint(system, rpm, settle, record, model="dytem-qs")
            best, last = interleaved({"full": full.run, "qs": qs.run}, repeat, min_time)
            mf = _metrics(system, full, last["full"]["red"])
            mq = _metrics(system, qs, last["qs"]["red"])
            w_b = math.sqrt(system.bearing_stiffness_pinion / system.mass_pinion)
            rows.append({
                "point": f"{name} {rpm:g}",
                "w_bearing / w_mesh": w_b / (2 * math.pi * system.mesh_frequency(rpm)),
                "full ms": 1e3 * best["full"], "qs ms": 1e3 * best["qs"],
                "speed-up": best["full"] / best["qs"],
                "full evals": last["full"]["nfev"], "qs evals": last["qs"]["nfev"],
                "max |dDF| / DF": max(abs(mq[k] / mf[k] - 1) for k in DF_KEYS),
                "dW_max / W_max": abs(mq["max_mesh_force"] / mf["max_mesh_force"] - 1),
                "d dte_pp / dte_pp": abs(mq["dte_pp"] / mf["dte_pp"] - 1),
                "d bearing force / bearing force": abs(mq["max_bearing_force_pinion"]
                                                       / mf["max_bearing_force_pinion"] - 1),
                "ok": last["full"]["status"] == L.OK and last["qs"]["status"] == L.OK,
            })
    return rows


def main_job(threads: int = 2) -> dict:
    """The main job's grid both ways (the sweep-file cases, called through sweep())."""
    rpm = np.arange(4000, 16000 + 1, 100, dtype=float)
    systems = {"A": ozguven1991("A"), "A (DYTE)": ozguven1991("A"), "B": ozguven1991("B"),
               "C": ozguven1991("C"), "D": ozguven1991("D"), "E": ozguven1991("E")}
    models = {"full": {"A (DYTE)": "dyte"},
              "qs": {"A (DYTE)": "dyte", "A": "dytem-qs", "B": "dytem-qs"}}
    sweep(systems, rpm[:2], model=models["qs"], settle_cycles=1, record_cycles=1,
          threads=threads)  # load the JIT cache
    out, tables = {}, {}
    for label, model in models.items():
        c0, t0 = time.process_time(), time.perf_counter()
        tables[label] = sweep(systems, rpm, model=model, threads=threads)
        out[f"{label} wall s"] = time.perf_counter() - t0
        out[f"{label} cpu s"] = time.process_time() - c0
        out[f"{label} failed"] = int((tables[label]["status"] != "ok").sum())
    a, b = tables["full"], tables["qs"]
    ab = a["system"].isin(["A", "B"]).to_numpy()
    out["points"] = len(a)
    out["max |dDF| / DF (A, B)"] = float(max(np.max(np.abs(b[k].to_numpy()[ab] / a[k].to_numpy()[ab] - 1))
                                             for k in DF_KEYS))
    out["other rows identical"] = bool(all(
        np.array_equal(a[k].to_numpy()[~ab], b[k].to_numpy()[~ab], equal_nan=True)
        for k in DF_KEYS + ("rhs_evals",)))
    out["speed-up (wall)"] = out["full wall s"] / out["qs wall s"]
    return out


def main(quick: bool = False) -> C.Report:
    rep = C.Report("stiff", "Quasi-static bearings (model dytem-qs) on the stiff systems A and B",
                   quick)
    KernelPoint(ozguven1991("A"), 8000, 1, 1, model="dytem-qs").run()  # load the JIT cache
    if quick:
        systems, speeds, settle, record, repeat, min_time = "A", [10000.0], 20, 5, 2, 0.02
    else:
        systems, speeds, settle, record, repeat, min_time = "AB", [8000.0, 10000.0, 12500.0,
                                                                   15000.0], 100, 20, 3, 0.05
    rows = per_point(systems, speeds, settle, record, repeat, min_time)
    rep.table(f"Per point ({settle} settle + {record} record cycles, rtol 1e-6): dytem-qs against "
              "the full model (kernel time, best of interleaved repeats)", rows)
    worst_df = max(r["max |dDF| / DF"] for r in rows)
    min_sp = min(r["speed-up"] for r in rows)
    rep.target("dynamic factors dytem-qs vs full model (worst relative difference)", worst_df,
               DF_TARGET, higher=False, gross=1e-2)
    rep.target("speed-up per point, dytem-qs over full (A, B; min)", min_sp, SPEEDUP_TARGET,
               unit="x", gross=2.0,
               detail=f"geometric mean {math.exp(np.mean(np.log([r['speed-up'] for r in rows]))):.1f}x")
    rep.require("every run ok", all(r["ok"] for r in rows))
    if not quick:
        job = main_job()
        rep.table("Main job (726 points, 2 threads) as it is and with A, B on dytem-qs", [job])
        rep.target("main job with A, B on dytem-qs (wall, 2 threads; moonshot)",
                   job["qs wall s"], MAIN_JOB_TARGET_S, higher=False, unit=" s",
                   detail=f"full model {job['full wall s']:.1f} s")
        rep.target("main job: dynamic factors of A, B, dytem-qs vs full (worst)",
                   job["max |dDF| / DF (A, B)"], DF_TARGET, higher=False)
        rep.require("main job: rows of C, D, E, DYTE unchanged", job["other rows identical"])
        rep.require("main job: no failed point", job["full failed"] + job["qs failed"] == 0)
        rep.data["main_job"] = job
    rep.note("The bearing force differs by several per cent: in the full model the bearing "
             "mode (1.9e6 rad/s) rings after the fast changes of the mesh force, so k1 y1 "
             "overshoots W (at A 10000 rpm sampled 400 times a cycle, k1 y1 reaches 1.2x the "
             "largest W); a quasi-static bearing force is W itself. Use the full model where "
             "bearing force peaks matter.")
    rep.data["per_point"] = rows
    return rep


if __name__ == "__main__":
    C.standalone(main)
