"""Issue 11: the cost of the order amplitudes (dte_order_*, force_order_* columns).

The kernel folds every recorded output point into DFT sums at the half orders 0.5 ... N
(``kernel.output.accumulate_orders``: one cos/sin pair per point, the harmonics by rotation).
Measured: the CPU time of the same sweep with ``orders = 5`` (the default, 10 half
orders) and ``orders = 0`` (the accumulator off), run alternately in one process, best
of the repetitions. Systems A and C, 4000-16000 rpm, 100 + 20 mesh cycles.
"""

from __future__ import annotations

import time

import numpy as np

import _common as C


def main(quick: bool = False) -> C.Report:
    import dytem_fast as dy
    from dytem_fast.presets import ozguven1991

    rep = C.Report("orders", "Cost of the order amplitudes (issue 11)", quick)
    systems = {k: ozguven1991(k) for k in "AC"}
    rpm = np.linspace(4000.0, 16000.0, 4 if quick else 13)
    settle, record, reps = (20, 4, 2) if quick else (100, 20, 3)
    dy.sweep(systems, [8000.0], threads=1, settle_cycles=1, record_cycles=2)  # JIT cache
    cpu = {0: [], 5: []}
    same = True
    for _ in range(reps):
        frames = {}
        for n in (0, 5):
            t0 = time.process_time()
            frames[n] = dy.sweep(systems, rpm, threads=1, settle_cycles=settle,
                                 record_cycles=record, orders=n)
            cpu[n].append(time.process_time() - t0)
        cols = [c for c in frames[0].columns if c != "message"]
        same &= all(frames[0][c].equals(frames[5][c]) for c in cols)
    ratio = min(cpu[5]) / min(cpu[0])
    rep.table("CPU time of the sweep (s, best of the repetitions)",
              [{"orders": n, "points": rpm.size * len(systems), "cpu_s": min(v),
                "all_s": ", ".join(f"{x:.3f}" for x in v)} for n, v in cpu.items()])
    rep.target("CPU time orders=5 / orders=0", ratio, 1.05, higher=False, gross=1.3)
    rep.require("existing columns bit-identical with and without the order sums", same)
    rep.data.update(cpu=cpu, ratio=ratio)
    return rep


if __name__ == "__main__":
    print(main().write(C.machine()))
