"""Issue 16: bounds on the step controller's cost (work counts, not times).

A wrong step-control constant can leave every metric within 2e-6 of the right answer
and still multiply the work: the controller exponent 0.2 - 0.75 beta replaced by
0.25 - 0.75 beta raises the rejected steps at these points by 2-210 % (system C at
10 650 rpm: 337 -> 1046) and the RHS evaluations by up to 6 %, and no test saw it
(tests/mutation, mutant ``controller-exponent``). The counters the kernel reports for a point (accepted steps,
rejected steps, right-hand-side evaluations, located switches) are deterministic (no
time in them), so they are compared with the values recorded here for fixed points,
within a stated band: above it is a gross regression (``run.py`` exits non-zero, in
``--quick`` too: these seven points take about a second); below it is reported
(``MISSED``: the work fell, so update :data:`BASELINE` deliberately, with the commit
that lowered it).

Bands: accepted steps and RHS evaluations +-5 %, rejected steps +-15 % (a small count,
the most sensitive to a change in the controller), located switches exact (physics:
the number of contact switches of the trajectory, checked against scipy in the tests).
"""

from __future__ import annotations

import _common as C
from dytem_fast import simulate
from dytem_fast.presets import preset

#: (preset, rpm, model) -> (steps, rejected_steps, rhs_evals, located_switches) with the
#: defaults (100 settle + 20 record cycles, rtol 1e-6, 50 points per cycle), recorded
#: with the kernel of git 9a72388 (issue 16's branch point).
BASELINE = {
    ("ozguven1991-C", 10650.0, "dytem"): (6729, 337, 43114, 236),
    ("ozguven1991-C", 4000.0, "dytem"): (16437, 1669, 109118, 0),
    ("ozguven1991-A", 12000.0, "dytem"): (90173, 13670, 623776, 236),
    ("ozguven1991-A", 9900.0, "dyte"): (4556, 708, 32302, 236),
    ("ozguven1991-A-rectangular", 9000.0, "dytem"): (89529, 14847, 626498, 0),
    ("ozguven1991-B", 7700.0, "dytem"): (109648, 16450, 757296, 226),
    ("ozguven1991-D", 14900.0, "dytem"): (3874, 165, 24716, 0),
}
COUNTERS = ("steps", "rejected_steps", "rhs_evals", "located_switches")
BAND = {"steps": 0.05, "rejected_steps": 0.15, "rhs_evals": 0.05, "located_switches": 0.0}


def measure() -> list[dict]:
    rows = []
    for (name, rpm, model), want in BASELINE.items():
        m = simulate(preset(name), rpm, model=model, history=False).metrics
        row = {"point": f"{name.removeprefix('ozguven1991-')} {rpm:.0f} rpm {model}",
               "status": m["status"]}
        for key, ref in zip(COUNTERS, want):
            row[key] = int(m[key])
            row[f"{key} / baseline"] = m[key] / ref if ref else (1.0 if m[key] == 0 else float("inf"))
        rows.append(row)
    return rows


def check(rep: C.Report, rows: list[dict]) -> None:
    """Per counter, the worst point above and below its band."""
    for key in COUNTERS[:3]:
        ratios = [r[f"{key} / baseline"] for r in rows]
        hi, lo = max(ratios), min(ratios)
        band = BAND[key]
        worst_hi = rows[ratios.index(hi)]["point"]
        worst_lo = rows[ratios.index(lo)]["point"]
        rep.target(f"{key} / baseline, highest of {len(rows)} points", hi, 1.0 + band,
                   higher=False, unit="x", gross=1.0 + band + 1e-12, detail=worst_hi)
        rep.target(f"{key} / baseline, lowest (below: update BASELINE)", lo, 1.0 - band,
                   higher=True, unit="x", detail=worst_lo)
    off = [r["point"] for r in rows if r["located_switches / baseline"] != 1.0]
    rep.require("located_switches equal to BASELINE at every point", not off,
                detail=", ".join(off))
    rep.require("every cost point ok", all(r["status"] == "ok" for r in rows))


def main(quick: bool = False) -> C.Report:
    rep = C.Report("cost", "Step-controller cost: kernel work counters against their baseline", quick)
    simulate(preset("ozguven1991-C"), 8000, settle_cycles=1, record_cycles=1)  # load the JIT cache
    rows = measure()
    rep.table("Work counters per point (whole run) and their ratio to BASELINE; bands: steps and "
              "rhs_evals +-5 %, rejected_steps +-15 %, located_switches exact",
              rows, ["point", "status", *[c for k in COUNTERS for c in (k, f"{k} / baseline")]])
    check(rep, rows)
    rep.note("The counters do not depend on the machine's speed or load; they change with the "
             "kernel's step control, its discontinuity handling and the tolerances. A kernel "
             "change that lowers them updates BASELINE in the same commit.")
    return rep


if __name__ == "__main__":
    print(main(False).write())
