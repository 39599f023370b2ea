"""Issue 5, part 4: peak resident memory of a sweep against the number of points.

Each size runs in a fresh interpreter: import, a one-point sweep (loads the JIT cache and
the threads), then the peak-RSS mark is reset (``/proc/self/clear_refs``, Linux) and the
sweep of N points runs (system C, speeds spread over 4000-16000 rpm, very short runs:
1 settle + 1 record cycle). Reported: RSS before, peak during the sweep, growth, and the
result table's own size (``DataFrame.memory_usage(deep=True)``). Between two sizes the
growth of the peak should be that of the result table (plus the grid's labels and one
chunk's reductions), nothing that scales with the work.
"""

from __future__ import annotations

import _common as C

CHILD = r"""
import json, os, sys, resource
import numpy as np
import dytem_fast
from dytem_fast.presets import ozguven1991

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
    return None

n = int(sys.argv[1])
sysC = ozguven1991("C")
dytem_fast.sweep(sysC, [8000.0], settle_cycles=1, record_cycles=1)
reset = True
try:
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
except OSError:
    reset = False
before = status("VmRSS")
rpm = np.linspace(4000.0, 16000.0, n)
df = dytem_fast.sweep(sysC, rpm, settle_cycles=SETTLE, record_cycles=1)
peak = status("VmHWM") if reset else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"n": n, "rss_before": before, "peak": peak, "reset": reset,
                  "table_bytes": int(df.memory_usage(deep=True).sum()),
                  "ok": bool((df["status"] == "ok").all()), "rows": len(df)}))
"""

MIB = 2 ** 20


def main(quick: bool = False) -> C.Report:
    rep = C.Report("memory", "Peak resident memory of a sweep", quick)
    # Sizes: the growth between 10^4 and 4 x 10^4 points is what scales with the points;
    # below ~10^4 the allocator's own retention (a few MiB, freed arrays kept as heap
    # pages once the mmap threshold has risen) is of the size of the table itself, so
    # the quick mode (CI) runs the same two sizes, only not the 20-cycle one (its 500 and
    # 2000 points read 3.8-4.4x, the allocator's noise, where the full mode read 1.75x).
    sizes = ((10000, 1), (40000, 1)) if quick else ((10000, 1), (40000, 1), (10000, 20))
    rows, res = [], []
    for n, settle in sizes:
        code = CHILD.replace("sys.argv[1]", repr(str(n))).replace("SETTLE", str(settle))
        wall, proc = C.run_python(code)
        out = C.last_json_line(proc)
        res.append(out)
        rows.append({"points": n, "cycles / point": settle + 1, "wall s": wall, "RSS before MiB": out["rss_before"] / MIB,
                     "peak MiB": out["peak"] / MIB,
                     "growth MiB": (out["peak"] - out["rss_before"]) / MIB,
                     "result table MiB": out["table_bytes"] / MIB,
                     "table bytes / point": out["table_bytes"] / n,
                     "growth bytes / point": (out["peak"] - out["rss_before"]) / n,
                     "peak reset": out["reset"], "all ok": out["ok"]})
    rep.table("Sweeps in fresh interpreters (system C)", rows)
    rep.require("memory sweeps: every point ok", all(bool(r["ok"]) for r in res))
    a, b = res[0], res[1]
    if len(res) > 2:
        c = res[2]
        rep.note(f"work x10.5 at {c['n']} points (20 + 1 cycles): peak growth "
                 f"{(c['peak'] - c['rss_before']) / MIB:.1f} MiB vs "
                 f"{(a['peak'] - a['rss_before']) / MIB:.1f} MiB with 1 + 1 cycles: memory does "
                 "not follow the work.")
        rep.target("peak growth, 21 cycles / 2 cycles per point (same points)",
                   (c["peak"] - c["rss_before"]) / max(a["peak"] - a["rss_before"], 1), 1.5,
                   higher=False, unit="x")
    d_peak = b["peak"] - a["peak"]
    d_table = b["table_bytes"] - a["table_bytes"]
    ratio = d_peak / d_table
    per_point = d_peak / (b["n"] - a["n"])
    rep.note(f"from {a['n']} to {b['n']} points the peak grows by {d_peak / MIB:.1f} MiB "
             f"({per_point:.0f} B per extra point) while the result table grows by "
             f"{d_table / MIB:.1f} MiB ({d_table / (b['n'] - a['n']):.0f} B per point): "
             f"{ratio:.1f}x the table.")
    rep.data.update(growth_ratio=ratio, bytes_per_point=per_point)
    rep.target("peak growth / result-table growth between the two sizes", ratio, 3.0,
               higher=False, unit="x", gross=20.0,
               detail="grid arrays, reductions and the table are per point; the kernel's "
                      "working memory is not")
    return rep


if __name__ == "__main__":
    C.standalone(main)
