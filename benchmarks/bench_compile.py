"""Issue 13: cold compile of the kernel, and one compiled signature per entry.

A fresh interpreter with ``NUMBA_CACHE_DIR`` set to an empty temporary folder runs, in
this order, what the tests run: ``simulate`` with the defaults (full model, STE method:
the specialised driver), ``sweep`` of two systems (the block driver over it), then
``simulate`` and ``sweep`` with the DYTE model (the general driver) and a shooting point;
it reports the process CPU seconds of each first call (CPU, not wall: the machine may be
shared) and the number of compiled signatures of every kernel dispatcher. A second
interpreter on the filled cache shows that ``cache=True`` hits (it compiles nothing).

Before issue 13 each process compiled the driver four times (both specialisations, once
for the read-only mesh tables that simulate passes and once for the writable tables of
the block driver); now at most twice, and once where only one model/method is run.
Quick mode (CI, after the tests filled the package's cache): only the signature count of
a cached process, which must be one per entry and per driver specialisation.
"""

from __future__ import annotations

import tempfile

import _common as C

CHILD = r"""
import json, time
cpu = time.process_time
t0 = cpu()
import dytem_fast as D
from dytem_fast import presets
from dytem_fast.kernel import blocks, driver, events, output, rhs, step
out = {"import": cpu() - t0}
A, C = presets.ozguven1991("A"), presets.ozguven1991("C")
short = dict(settle_cycles=2, record_cycles=2)
steps = [("simulate dytem/ste", lambda: D.simulate(A, 8000, **short)),
         ("sweep dytem/ste", lambda: D.sweep({"A": A, "C": C}, [7000.0, 8000.0], threads=1, **short))]
if BOTH:
    steps += [("simulate dyte", lambda: D.simulate(A, 8000, model="dyte", **short)),
              ("sweep dyte", lambda: D.sweep({"A": A}, [7000.0, 8000.0], model="dyte", threads=1, **short)),
              ("simulate shooting", lambda: D.simulate(A, 8000, start="shooting", **short))]
for name, fn in steps:
    t = cpu()
    fn()
    out[name] = cpu() - t
out["total"] = cpu() - t0
out["signatures"] = {n: len(f.signatures) for m in (rhs, step, output, events, driver, blocks)
                     for n, f in vars(m).items()
                     if getattr(f, "signatures", None) and f.py_func.__module__ == m.__name__}
out["specialisations"] = len({str(s[0]) for s in driver.run_point_as.signatures})
print(json.dumps(out))
"""

STEPS = ("import", "simulate dytem/ste", "sweep dytem/ste", "simulate dyte", "sweep dyte",
         "simulate shooting", "total")


def main(quick: bool = False) -> C.Report:
    rep = C.Report("compile", "Cold compile of the kernel, signatures per entry", quick)
    rows = []
    res = {}

    def measure(label: str, env=None, both: bool = True) -> dict:
        _, proc = C.run_python(f"BOTH = {both}\n" + CHILD, env=env, timeout=1800)
        out = C.last_json_line(proc)
        res[label] = out
        rows.append({"process": label, **{f"{k} CPU s": out.get(k) for k in STEPS},
                     "driver specialisations": out["specialisations"]})
        return out

    if quick:
        out = measure("cached (package cache)", both=False)
    else:
        with tempfile.TemporaryDirectory(prefix="dytem-numba-cache-") as cache:
            env = C.subprocess_env(NUMBA_CACHE_DIR=cache)
            measure("cold: full model, STE only", env, both=False)
        with tempfile.TemporaryDirectory(prefix="dytem-numba-cache-") as cache:
            env = C.subprocess_env(NUMBA_CACHE_DIR=cache)
            cold = measure("cold: both drivers", env)
            warm = measure("cached: both drivers", env)
        rep.target("cache hit: cold / cached total CPU", cold["total"] / warm["total"], 5.0,
                   unit="x", gross=2.0)
        out = cold
    rep.table("Fresh interpreters (process CPU seconds of each first call)", rows)
    rep.data.update(res)
    # the entries compile once each; the driver and its loop once per specialisation
    # (the helpers below them may have a few: ``record`` is reached with three sets of
    # argument types, as before issue 13)
    entries = {k: v for k, v in out["signatures"].items()
               if k.startswith(("run_point_", "run_block_"))}
    entries.update({k: out["signatures"][k] - out["specialisations"]
                    + 1 for k in ("run_point_as", "march") if k in out["signatures"]})
    worst = max(entries.values())
    rep.target("compiled signatures per kernel entry (per specialisation; most)", worst, 1,
               higher=False, gross=2,
               detail=", ".join(f"{k} {v}" for k, v in out["signatures"].items() if v > 1))
    return rep


if __name__ == "__main__":
    C.standalone(main)
