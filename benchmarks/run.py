"""Run the benchmark suite: ``python benchmarks/run.py [--quick] [--only NAME ...]``.

Each benchmark writes ``benchmarks/results/<name>.json`` and ``.md``; this script prints
their Markdown tables, writes ``benchmarks/results/summary.md``/``.json`` (every check,
met or MISSED), and exits non-zero only when a gross regression is measured (ratios in
this run, or a functional fact such as ``dytem --version`` importing numba), never on an
absolute time. ``--quick`` (for CI) takes seconds.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common as C  # noqa: E402

BENCHMARKS = ["bench_scipy", "bench_kernel", "bench_native", "bench_stiff", "bench_cost",
              "bench_scaling", "bench_startup", "bench_memory", "bench_paper", "bench_shooting",
              "bench_orders", "bench_poincare", "bench_scale"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="seconds, not minutes (CI)")
    ap.add_argument("--only", nargs="*", default=None,
                    help="benchmark names (scipy, kernel, native, stiff, cost, scaling, startup, memory, "
                         "paper, shooting, orders, poincare, scale)")
    args = ap.parse_args(argv)
    names = BENCHMARKS
    if args.only:
        names = [n for n in BENCHMARKS if n.removeprefix("bench_") in args.only]
    info = C.machine()
    print(f"# dytem_fast benchmarks ({'quick' if args.quick else 'full'})\n\n{C.machine_line(info)}\n")
    t_all = time.perf_counter()
    reports, errors = [], []
    for name in names:
        t0 = time.perf_counter()
        try:
            mod = importlib.import_module(name)
            rep = mod.main(args.quick)
        except Exception:  # a broken benchmark is a failure of the suite, shown plainly
            errors.append((name, traceback.format_exc()))
            print(f"## {name}: ERROR\n\n```\n{errors[-1][1]}```\n", flush=True)
            continue
        rep.seconds = time.perf_counter() - t0
        print(rep.write(info), flush=True)
        reports.append(rep)
    total = time.perf_counter() - t_all

    checks = [(r.name, c) for r in reports for c in r.checks]
    lines = [f"{name:8s} {c.line()}" for name, c in checks]
    summary = ["# Summary", "", C.machine_line(info), "",
               f"Mode: {'quick' if args.quick else 'full'}; total {total:.1f} s "
               f"({', '.join(f'{r.name} {r.seconds:.1f} s' for r in reports)}).", "",
               "```", *lines, *[f"{n:8s} ERROR (see output)" for n, _ in errors], "```", ""]
    text = "\n".join(summary)
    print(text)
    C.RESULTS.mkdir(parents=True, exist_ok=True)
    (C.RESULTS / "summary.md").write_text(text)
    (C.RESULTS / "summary.json").write_text(json.dumps(C._jsonable({
        "quick": args.quick, "seconds": total, "machine": info,
        "benchmarks": {r.name: r.seconds for r in reports},
        "checks": [dict(benchmark=n, **c.__dict__) for n, c in checks],
        "errors": {n: tb for n, tb in errors}}), indent=1))
    regressions = [(n, c) for n, c in checks if c.gross]
    missed = [(n, c) for n, c in checks if not c.met and not c.gross]
    for n, c in missed:
        print(f"MISSED {n}: {c.name}: {C.fmt(c.value)} (goal {c.goal})")
    if regressions or errors:
        for n, c in regressions:
            print(f"GROSS REGRESSION {n}: {c.name}: {C.fmt(c.value)} (limit {c.goal})")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
