"""Shared helpers of the benchmark suite: machine description, timing, result files,
and target / gross-regression checks.

Every benchmark module exposes ``main(quick: bool) -> Report``. A :class:`Report` holds
tables (lists of row dicts), free-text notes and checks; :meth:`Report.write` stores
``benchmarks/results/<name>.json`` and ``<name>.md`` and returns the Markdown.

Two kinds of checks:

* *targets* (the issue's goals on this 2-core machine): a miss prints ``MISSED ...`` but
  never fails the run;
* *gross regressions*: ratios measured in the same run (speed-up over scipy, parallel
  speed-up, ...) or functional facts (``dytem --version`` must not import numba); a
  breach makes ``run.py`` exit non-zero. Never an absolute time.
"""

from __future__ import annotations

import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"

try:  # running from a checkout without `pip install -e .`
    import dytem_fast  # noqa: F401
except ImportError:  # pragma: no cover
    sys.path.insert(0, str(ROOT))


def subprocess_env(**extra) -> dict:
    """Environment for child interpreters: the checkout importable, plus ``extra``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.update({k: str(v) for k, v in extra.items()})
    return env


def run_python(code: str, *, env: dict | None = None, timeout: float = 600,
               args: tuple = ()) -> tuple[float, subprocess.CompletedProcess]:
    """Run ``code`` in a fresh interpreter; returns (wall seconds, completed process)."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *args, "-c", code], capture_output=True, text=True,
                          env=env or subprocess_env(), timeout=timeout, cwd=ROOT)
    return time.perf_counter() - t0, proc


def last_json_line(proc: subprocess.CompletedProcess) -> dict:
    """The last stdout line that parses as a JSON object (children report that way)."""
    for line in reversed(proc.stdout.strip().splitlines()):
        try:
            out = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(out, dict):
            return out
    raise RuntimeError(f"child produced no JSON (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n"
                       f"{proc.stderr[-4000:]}")


# ------------------------------------------------------------------ machine
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def machine() -> dict:
    import numba
    import numpy
    info = {
        "cpu": _cpu_model(),
        "logical_cpus": os.cpu_count(),
        "available_cores": available_cores(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": numba.__version__,
        "numba_num_threads": numba.config.NUMBA_NUM_THREADS,
        "numba_threading_layer": numba.config.THREADING_LAYER,
    }
    try:
        info["load_average_1min"] = round(os.getloadavg()[0], 2)
    except OSError:
        pass
    try:
        import scipy
        info["scipy"] = scipy.__version__
    except ImportError:
        info["scipy"] = None
    try:
        mem = Path("/proc/meminfo").read_text().split("\n", 1)[0].split()[1]
        info["memory_gib"] = round(int(mem) / 2**20, 1)
    except (OSError, IndexError, ValueError):
        pass
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, cwd=ROOT, timeout=10)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, cwd=ROOT, timeout=10)
        if rev.returncode == 0:
            info["git"] = rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return info


def machine_line(info: dict) -> str:
    return (f"{info['cpu']}, {info['available_cores']} cores available "
            f"({info['logical_cpus']} logical), Python {info['python']}, numpy {info['numpy']}, "
            f"numba {info['numba']} ({info['numba_num_threads']} threads), "
            f"scipy {info.get('scipy')}, git {info.get('git', '?')}, "
            f"load average {info.get('load_average_1min', '?')} at start")


# ------------------------------------------------------------------ timing
def best_of(fn, repeat: int = 3, min_time: float = 0.0,
            clock=time.perf_counter) -> tuple[float, object]:
    """(best seconds of ``repeat`` calls by ``clock``, wall time unless told, result of
    the last call). When a call is faster than ``min_time``, it is repeated in a loop and
    the mean per call is taken."""
    best = math.inf
    out = None
    for _ in range(max(1, repeat)):
        n = 0
        t0 = clock()
        while True:
            out = fn()
            n += 1
            dt = clock() - t0
            if dt >= min_time:
                break
        best = min(best, dt / n)
    return best, out


def median(values):
    return statistics.median(values) if values else math.nan


# ------------------------------------------------------------------ formatting
def fmt(v, digits: int = 3) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}".replace(",", " ") if abs(v) >= 10000 else str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        if v == 0:
            return "0"
        a = abs(v)
        if a >= 1e5 or a < 1e-3:
            return f"{v:.{digits - 1}e}"
        if a >= 100:
            return f"{v:.0f}"
        return f"{v:.{digits}g}"
    return str(v)


def md_table(rows: list[dict], columns: list[str] | None = None) -> str:
    if not rows:
        return "(no rows)\n"
    columns = columns or list(rows[0])
    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        out.append("| " + " | ".join(fmt(r.get(c)) for c in columns) + " |")
    return "\n".join(out) + "\n"


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):
        try:
            v = v.item()
        except (ValueError, AttributeError):
            return str(v)
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    return str(v)


# ------------------------------------------------------------------ reports
@dataclass
class Check:
    name: str
    value: float
    goal: str
    met: bool
    gross: bool = False  # a gross regression (fails CI)
    detail: str = ""

    def line(self) -> str:
        if self.gross:
            tag = "REGRESSION"
        else:
            tag = "met" if self.met else "MISSED"
        return f"{tag:10s} {self.name}: {fmt(self.value)} (goal {self.goal}){' - ' + self.detail if self.detail else ''}"


@dataclass
class Report:
    name: str
    title: str
    quick: bool
    tables: list = field(default_factory=list)  # (caption, rows, columns)
    notes: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    data: dict = field(default_factory=dict)  # anything else worth keeping in the JSON
    seconds: float = 0.0

    def table(self, caption: str, rows: list[dict], columns: list[str] | None = None):
        self.tables.append((caption, rows, columns or (list(rows[0]) if rows else [])))

    def note(self, text: str):
        self.notes.append(text)

    def target(self, name: str, value: float, goal: float, *, higher: bool = True,
               unit: str = "", gross: float | None = None, detail: str = "") -> Check:
        """A target (goal) and optionally a gross-regression threshold on the same value."""
        ok = (value >= goal) if higher else (value <= goal)
        if isinstance(value, float) and math.isnan(value):
            ok = False
        rel = ">=" if higher else "<="
        c = Check(name, value, f"{rel} {fmt(goal)}{unit}", bool(ok), detail=detail)
        self.checks.append(c)
        if gross is not None:
            bad = (value < gross) if higher else (value > gross)
            if isinstance(value, float) and math.isnan(value):
                bad = True
            c.detail = (c.detail + "; " if c.detail else "") + f"gross-regression limit {rel} {fmt(gross)}{unit}"
            if bad:
                self.checks.append(Check(name, value, f"{rel} {fmt(gross)}{unit} (gross)", False,
                                         gross=True, detail="gross regression"))
        return c

    def require(self, name: str, ok: bool, detail: str = ""):
        """A functional requirement: failing it is a gross regression."""
        self.checks.append(Check(name, float(ok), "true", bool(ok), gross=not ok, detail=detail))

    @property
    def missed(self):
        return [c for c in self.checks if not c.met and not c.gross]

    @property
    def regressions(self):
        return [c for c in self.checks if c.gross]

    def markdown(self, info: dict) -> str:
        out = [f"## {self.title}\n", f"Machine: {machine_line(info)}. "
               f"Mode: {'quick' if self.quick else 'full'}; took {self.seconds:.1f} s.\n"]
        for caption, rows, cols in self.tables:
            out.append(f"**{caption}**\n\n" + md_table(rows, cols))
        if self.checks:
            out.append("**Checks**\n\n```\n" + "\n".join(c.line() for c in self.checks) + "\n```\n")
        if self.notes:
            out.append("\n".join(f"- {n}" for n in self.notes) + "\n")
        return "\n".join(out)

    def write(self, info: dict | None = None) -> str:
        info = info or machine()
        RESULTS.mkdir(parents=True, exist_ok=True)
        md = self.markdown(info)
        (RESULTS / f"{self.name}.md").write_text(md)
        payload = {
            "benchmark": self.name, "title": self.title, "quick": self.quick,
            "seconds": self.seconds, "machine": info,
            "tables": [{"caption": c, "columns": cols, "rows": rows} for c, rows, cols in self.tables],
            "checks": [c.__dict__ for c in self.checks], "notes": self.notes, "data": self.data,
        }
        (RESULTS / f"{self.name}.json").write_text(json.dumps(_jsonable(payload), indent=1))
        return md


def standalone(main):
    """``python benchmarks/bench_x.py [--quick]``: run one benchmark, print, exit code."""
    quick = "--quick" in sys.argv[1:]
    t0 = time.perf_counter()
    rep = main(quick)
    rep.seconds = time.perf_counter() - t0
    print(rep.write())
    sys.exit(1 if rep.regressions else 0)


# ------------------------------------------------------------------ kernel timing
class KernelTimer:
    """Context manager timing every ``kernel.driver.run_point`` call made by ``simulate`` (the
    module attribute is wrapped, whatever its signature), so the kernel's own time can be
    separated from simulate()'s Python set-up and DataFrame building. ``clock``: wall
    time by default; ``time.thread_time`` gives the CPU seconds of the thread that runs the
    kernel (robust on a loaded machine)."""

    def __init__(self, clock=time.perf_counter):
        self.seconds = 0.0
        self.calls = 0
        self._clock = clock

    def __enter__(self):
        from dytem_fast.kernel import driver

        self._mod = driver
        self._orig = driver.run_point
        orig = self._orig

        clock = self._clock

        def timed(*args, **kwargs):
            t0 = clock()
            out = orig(*args, **kwargs)
            self.seconds += clock() - t0
            self.calls += 1
            return out

        driver.run_point = timed
        return self

    def __exit__(self, *exc):
        self._mod.run_point = self._orig
        return False
