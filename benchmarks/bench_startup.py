"""Issue 5, part 3: compile and start-up.

* Cold JIT compile: a fresh interpreter with ``NUMBA_CACHE_DIR`` set to an empty temporary
  folder: time to import, first ``simulate`` (compiles ``run_point`` and the functions it
  calls) and first ``sweep`` (compiles the sweep driver).
* Cached start-up: the same again with the cache folder now filled.
* ``dytem --version``: must not import numba. A fresh interpreter runs the CLI's ``main``
  with ``--version`` (and the ``dytem`` script when it is on PATH), reports whether
  ``numba`` ended up in ``sys.modules`` and its wall time, beside ``python -c pass``;
  ``-X importtime`` gives the heaviest imports on that path.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import time

import _common as C

CHILD = r"""
import json, time
t0 = time.perf_counter()
import dytem_fast
from dytem_fast import simulate, presets
t_import = time.perf_counter() - t0
t1 = time.perf_counter()
simulate(presets.ozguven1991("C"), 8000, settle_cycles=1, record_cycles=1)
t_sim = time.perf_counter() - t1
t_sweep = None
try:
    from dytem_fast import sweep
except Exception:
    sweep = None
if sweep is not None:
    t2 = time.perf_counter()
    sweep(presets.ozguven1991("C"), [8000.0], settle_cycles=1, record_cycles=1, threads=1)
    t_sweep = time.perf_counter() - t2
print(json.dumps({"import": t_import, "first_simulate": t_sim, "first_sweep": t_sweep,
                  "total": time.perf_counter() - t0}))
"""

VERSION_CHILD = r"""
import sys, json, time, io, contextlib
t0 = time.perf_counter()
sys.argv = ["dytem", "--version"]
out = io.StringIO()
code = 0
try:
    from dytem_fast.cli import main
    with contextlib.redirect_stdout(out):
        main()
except SystemExit as e:
    code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
print(json.dumps({"seconds": time.perf_counter() - t0, "numba": "numba" in sys.modules,
                  "numpy": "numpy" in sys.modules, "pandas": "pandas" in sys.modules,
                  "exit": code, "output": out.getvalue().strip()}))
"""


def _heaviest_imports(stderr: str, k: int = 6) -> str:
    rows = []
    for line in stderr.splitlines():
        m = re.match(r"import time:\s+(\d+)\s+\|\s+(\d+)\s+\|\s+(\S.*)$", line)
        if m:
            rows.append((int(m.group(2)), m.group(3).strip()))
    top = sorted((r for r in rows if not r[1].startswith(" ")), reverse=True)[:k]
    return ", ".join(f"{name} {us / 1e3:.0f} ms" for us, name in top)


def main(quick: bool = False) -> C.Report:
    rep = C.Report("startup", "Compile and start-up", quick)
    rows = []
    res = {}

    def measure(label: str, env=None) -> None:
        wall, proc = C.run_python(CHILD, env=env)
        out = C.last_json_line(proc)
        res[label] = out
        rows.append({"run": label, "process wall s": wall, "import s": out["import"],
                     "first simulate s": out["first_simulate"],
                     "first sweep s": out["first_sweep"]})

    if quick:  # CI: the tests have just filled the package's own cache; no cold compile
        measure("cached (package cache)")
        rep.table("Fresh interpreter, default Numba cache (cold compile: full mode only)", rows)
        rep.data.update(cached=res["cached (package cache)"])
    else:
        with tempfile.TemporaryDirectory(prefix="dytem-numba-cache-") as cache:
            env = C.subprocess_env(NUMBA_CACHE_DIR=cache)
            for label in ("cold (empty cache)", "cached"):
                measure(label, env)
        rep.table("Fresh interpreters, NUMBA_CACHE_DIR in a temporary folder", rows)
        cold, cached = res["cold (empty cache)"], res["cached"]
        rep.data.update(cold=cold, cached=cached)
        cold_total = cold["first_simulate"] + (cold["first_sweep"] or 0.0)
        cached_total = cached["first_simulate"] + (cached["first_sweep"] or 0.0)
        rep.note(f"cold JIT compile (first simulate + first sweep): {cold_total:.1f} s; cached: "
                 f"{cached_total:.2f} s ({cold_total / cached_total:.0f}x less).")
        rep.target("cache benefit: cold / cached first-call time", cold_total / cached_total, 5.0,
                   unit="x", gross=2.0)

    # ---- dytem --version
    base = min(C.run_python("pass")[0] for _ in range(3))
    vrows = []
    runs = [C.run_python(VERSION_CHILD) for _ in range(3)]
    wall = min(w for w, _ in runs)
    out = C.last_json_line(runs[0][1])
    _, imp = C.run_python(VERSION_CHILD, args=("-X", "importtime"))
    vrows.append({"command": "python: cli.main() with --version", "wall s": wall,
                  "vs python -c pass": wall / base, "numba imported": out["numba"],
                  "numpy imported": out["numpy"], "pandas imported": out["pandas"],
                  "exit": out["exit"], "output": out["output"][:40]})
    exe = shutil.which("dytem")
    if exe:
        walls = []
        for _ in range(3):
            t0 = time.perf_counter()
            p = subprocess.run([exe, "--version"], capture_output=True, text=True, env=C.subprocess_env())
            walls.append(time.perf_counter() - t0)
        vrows.append({"command": f"{exe} --version", "wall s": min(walls),
                      "vs python -c pass": min(walls) / base, "exit": p.returncode,
                      "output": p.stdout.strip()[:40]})
    vrows.append({"command": "python -c pass", "wall s": base, "vs python -c pass": 1.0})
    rep.table("`dytem --version`", vrows)
    rep.note("heaviest imports on the --version path (-X importtime, cumulative): "
             + _heaviest_imports(imp.stderr))
    rep.require("`dytem --version` does not import numba", not out["numba"])
    rep.require("`dytem --version` exits 0", out["exit"] == 0, out["output"][:60])
    from dytem_fast import __version__  # (the package, not numba: imported after the child runs)

    rep.require("`dytem --version` prints the version", __version__ in out["output"],
                out["output"][:60])
    if exe:
        rep.require("the `dytem` script exits 0 and prints the version",
                    p.returncode == 0 and __version__ in p.stdout, p.stdout.strip()[:60])
    rep.target("`dytem --version` wall / `python -c pass`", wall / base, 5.0, higher=False,
               unit="x")
    return rep


if __name__ == "__main__":
    C.standalone(main)
