"""Issue 12: sweeps that do not ask for Poincaré samples are not slower, and what asking
costs; with ``--full`` also the classification of the System A and B grids when the
recording window doubles.

The baseline is the kernel as it was before the Poincaré sampling: the current
``kernel/output.py`` with the call of ``sample_poincare`` taken out of ``record`` and the order
sums' count back to ``(size - R_ORD0) // 4``, loaded from a copy under
benchmarks/results/_baseline/ (the package is untouched; as bench_kernel's what-if
builds, but cached, so that the quick mode compiles it once). Measured: the CPU time of the same
sweep (poincare = 0) through the current and the baseline block driver, alternately in
one process, best of the repetitions; the results are compared bit for bit.
"""

from __future__ import annotations

import sys
import time

import numpy as np

import _common as C

#: the edits that give the kernel before issue 12: (kernel file, old, new)
BASELINE_EDITS = (("output.py", "    sample_poincare(red, r, ext.shape[1], period, y, p, w)\n", ""),
                  ("output.py", "n_h = ((red.size - R_ORD0) % PC_UNIT) // 4",
                   "n_h = (red.size - R_ORD0) // 4"))


def baseline_kernel():
    """The kernel without the Poincaré sampling (None if the source moved), in a folder
    under benchmarks/results/ named by the hash of its source, compiled with Numba's
    cache: the first run compiles it (tens of seconds), later runs load it."""
    import _kernel_copy

    texts = _kernel_copy.edited_sources(BASELINE_EDITS)
    if texts is None:
        return None
    return _kernel_copy.load(texts, C.RESULTS / "_baseline",
                             f"baseline_kernel_12_{_kernel_copy.digest(texts)}")


def overhead(quick: bool) -> tuple[list[dict], dict]:
    import dytem_fast as dy
    from dytem_fast import sweeper
    from dytem_fast.presets import ozguven1991

    systems = {k: ozguven1991(k) for k in "AC"}
    rpm = np.linspace(4000.0, 16000.0, 4 if quick else 13)
    settle, record, reps = (20, 16, 5) if quick else (100, 64, 5)
    kw = dict(threads=1, settle_cycles=settle, record_cycles=record)
    dy.sweep(systems, [8000.0], threads=1, settle_cycles=1, record_cycles=8, poincare=8)  # JIT
    cpu = {"baseline kernel": [], "poincare = 0": [], f"poincare = {record}": []}
    same = True
    alt = baseline_kernel()
    if alt is None:
        return [{"case": "n/a: the lines BASELINE_EDITS remove were not found"}], {}
    now = sweeper.run_block
    try:
        sweeper.run_block = alt.run_block
        dy.sweep(systems, [8000.0], threads=1, settle_cycles=1, record_cycles=2)  # compile
        sweeper.run_block = now
        for rep_i in range(reps):
            frames = {}
            for label in (list(cpu) if rep_i % 2 == 0 else list(cpu)[::-1]):  # no order bias
                sweeper.run_block = alt.run_block if label == "baseline kernel" else now
                pc = record if label.startswith("poincare = ") and label != "poincare = 0" else 0
                t0 = time.process_time()
                frames[label] = dy.sweep(systems, rpm, poincare=pc, **kw)
                cpu[label].append(time.process_time() - t0)
            sweeper.run_block = now
            base, plain = frames["baseline kernel"], frames["poincare = 0"]
            same &= list(base.columns) == list(plain.columns) and all(
                base[c].equals(plain[c]) for c in base.columns if c != "message")
            with_pc = frames[f"poincare = {record}"]
            same &= all(base[c].equals(with_pc[c]) for c in base.columns if c != "message")
    finally:
        sweeper.run_block = now
        import _kernel_copy

        _kernel_copy.unload(C.RESULTS / "_baseline", alt.__name__.rsplit(".", 1)[0])
    rows = [{"kernel / setting": k, "points": rpm.size * len(systems), "cpu_s": min(v),
             "all_s": ", ".join(f"{x:.3f}" for x in v)} for k, v in cpu.items()]
    ratios = {"plain": min(cpu["poincare = 0"]) / min(cpu["baseline kernel"]),
              "asking": min(cpu[f"poincare = {record}"]) / min(cpu["poincare = 0"]),
              "same": same, "cpu": cpu}
    return rows, ratios


def window_doubling(quick: bool) -> list[dict]:
    """The response type of every speed of the bifurcation sweeps' grids (System A
    5500-11000 rpm, B 6000-9000 rpm, 250 rpm steps; single points from the static
    state, 400 settling cycles) with 128 and with 256 recorded cycles."""
    import dytem_fast as dy
    from dytem_fast.presets import ozguven1991

    rows = []
    for name, lo, hi in (("A", 5500.0, 11000.0), ("B", 6000.0, 9000.0)):
        rpm = np.arange(lo, hi + 1.0, 250.0)
        types = {}
        for n in (128, 256):
            df = dy.sweep(ozguven1991(name), rpm, settle_cycles=400, record_cycles=n, poincare=n)
            types[n] = df["response"].astype(str).to_numpy()
        for r, a, b in zip(rpm, types[128], types[256]):
            rows.append({"system": name, "rpm": r, "128 cycles": a, "256 cycles": b,
                         "same": a == b})
    return rows


def main(quick: bool = False) -> C.Report:
    rep = C.Report("poincare", "Poincaré sampling and response types (issue 12)", quick)
    rows, r = overhead(quick)
    rep.table("CPU time of the same sweep (A and C, s; best of the repetitions)", rows)
    if r:
        rep.target("CPU time, poincare = 0 / kernel before issue 12", r["plain"], 1.03,
                   higher=False, gross=1.25)
        rep.table("Cost of asking (reported)", [{"ratio": "poincare = record_cycles / poincare = 0",
                                                 "value": r["asking"]}])
        rep.require("results bit-identical: baseline kernel, poincare = 0, poincare > 0 "
                    "(every column of the baseline)", r["same"])
        rep.data.update(ratios={k: v for k, v in r.items() if k != "cpu"}, cpu=r["cpu"])
    if not quick and "--grids" in sys.argv:
        grid = window_doubling(quick)
        rep.table("Response type with 128 and 256 recorded cycles", grid)
        rep.data.update(grids=grid)
    return rep


if __name__ == "__main__":
    print(main(quick="--quick" in sys.argv).write(C.machine()))
