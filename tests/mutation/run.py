"""Mutation testing: apply each mutant of tests/mutation/mutants.py in a temporary copy of
the repository, run its checks there, and report which mutants the tests kill.

    python tests/mutation/run.py                 # every mutant (about 10-20 minutes)
    python tests/mutation/run.py --only ID ...   # some
    python tests/mutation/run.py --list          # the mutants, nothing run
    python tests/mutation/run.py --confirm-survivors   # rerun survivors on the whole suite

The working tree is never modified: the package, tests, benchmarks, sweeps and
pyproject.toml are copied to a temporary folder (with the Numba cache files and their
modification times, so only a mutated kernel recompiles), each mutant is written into
the copy, its checks run with the copy first on PYTHONPATH, and the file is restored.
Before any mutant the checks run unmutated and must pass (else the report would be
meaningless). A mutant whose original snippet does not occur exactly once stops the
run with an error (the code moved on: update the snippet).

A mutant is *killed* when its checks fail (a failing test, a crash, a benchmark's gross
regression, or its timeout). The report (``--report``, default
tests/mutation/REPORT.md) lists every mutant, killed or survived, with the score.
Not part of the default test run: pytest collects only ``test_*.py`` files.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))

from mutants import MUTANTS, Mutant  # noqa: E402

COPY = ("dytem_fast", "tests", "benchmarks", "sweeps", "pyproject.toml")
TIMEOUT_S = 900


def make_copy(dest: Path) -> None:
    for name in COPY:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, copy_function=shutil.copy2,
                            ignore=shutil.ignore_patterns("results", ".pytest_cache"))
        else:
            shutil.copy2(src, dest / name)


def check_snippets(mutants: list[Mutant]) -> list[str]:
    errors = []
    for m in mutants:
        text = (ROOT / m.file).read_text()
        n = text.count(m.original)
        if n != 1:
            errors.append(f"{m.id}: the original snippet occurs {n} times in {m.file} "
                          f"(expected once): {m.original!r}")
        if m.original == m.replacement:
            errors.append(f"{m.id}: replacement equals the original")
        if not m.checks and not m.cmd:
            errors.append(f"{m.id}: no checks")
    return errors


def command_of(m: Mutant | None, checks=None, cmd=None) -> list[str]:
    checks = checks if checks is not None else m.checks
    cmd = cmd if cmd is not None else m.cmd
    if cmd:
        return [sys.executable if c == "python" else c for c in cmd]
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *checks]


def run_checks(copy: Path, argv: list[str], env_extra: dict, full: bool = False):
    """(passed, last line of output (or all of it with ``full``), seconds)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(copy), *filter(None, [env.get("PYTHONPATH")])])
    env.pop("DYTEM_BOUNDSCHECK", None)
    env.update(env_extra)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(argv, cwd=copy, env=env, capture_output=True, text=True,
                              timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return False, f"timeout after {TIMEOUT_S} s", time.perf_counter() - t0
    out = (proc.stdout + proc.stderr).strip().splitlines()
    tail = out[-1] if out else ""
    if full:
        tail = "\n".join(out)
    if proc.returncode < 0:
        tail = f"killed by signal {-proc.returncode} (crash)"
    return proc.returncode == 0, tail, time.perf_counter() - t0


def sanity(copy: Path) -> None:
    """The copy, not the editable install, must be what the checks import."""
    ok, tail, _ = run_checks(copy, [sys.executable, "-c",
                                    "import dytem_fast, sys; print(dytem_fast.__file__)"], {})
    if not ok or not tail.startswith(str(copy)):
        sys.exit(f"error: the checks would not import the copy ({tail})")


def confirm(copy: Path, m: Mutant, path: Path, original: str, stat) -> tuple[bool, str]:
    """Run a survivor against the whole suite. A failure counts as a kill only if the
    failing tests fail again with the mutant and pass without it (a test that fails on
    a loaded machine either way is flaky, not a kill)."""
    def mutated(argv):
        path.write_text(original.replace(m.original, m.replacement, 1))
        try:
            return run_checks(copy, argv, m.env, full=True)
        finally:
            path.write_text(original)
            os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))

    ok, out, _ = mutated(command_of(None, checks=["-rf"], cmd=()))
    last = out.splitlines()[-1] if out else ""
    if ok:
        return False, last
    failed = [ln.split()[1] for ln in out.splitlines() if ln.startswith("FAILED ")]
    if not failed:
        return True, last
    again, _, _ = mutated(command_of(None, checks=failed, cmd=()))
    clean, _, _ = run_checks(copy, command_of(None, checks=failed, cmd=()), m.env)
    if not again and clean:
        return True, f"{last} ({', '.join(failed)})"
    return False, f"{last}; flaky, not a kill: {', '.join(failed)} " \
                  f"({'passes' if again else 'fails'} with the mutant on a rerun, " \
                  f"{'passes' if clean else 'fails'} without it)"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="mutant ids")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--confirm-survivors", action="store_true",
                    help="rerun each survivor against the whole default test suite")
    ap.add_argument("--report", default=str(HERE / "REPORT.md"), help="Markdown report path")
    args = ap.parse_args(argv)
    mutants = MUTANTS
    if args.only:
        unknown = set(args.only) - {m.id for m in MUTANTS}
        if unknown:
            sys.exit(f"error: unknown mutant ids: {', '.join(sorted(unknown))}")
        mutants = [m for m in MUTANTS if m.id in args.only]
    if len({m.id for m in MUTANTS}) != len(MUTANTS):
        sys.exit("error: duplicate mutant ids")
    errors = check_snippets(mutants)
    if errors:
        print("error: mutants that no longer match the code:", *errors, sep="\n  ", file=sys.stderr)
        return 2
    if args.list:
        for m in mutants:
            print(f"{m.id:28s} {m.file:30s} {m.description}")
        return 0

    # SIGTERM as an exception: the check in flight is killed and the copy removed
    signal.signal(signal.SIGTERM, lambda *_: sys.exit("stopped by SIGTERM"))
    results = []
    t_all = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dytem-mutation-") as tmp:
        copy = Path(tmp)
        make_copy(copy)
        sanity(copy)
        # the kernel's Numba cache as built for the unmutated code: put back after each
        # kernel mutant (whose compile rewrites the cache index), so the next checks load
        # it instead of compiling again
        cache = copy / "dytem_fast" / "kernel" / "__pycache__"
        pristine = copy.parent / (copy.name + "-kernel-cache")
        # the checks must pass before any mutation
        baselines = {}
        for m in mutants:
            key = (tuple(command_of(m)), tuple(sorted(m.env.items())))
            if key in baselines:
                continue
            ok, tail, dt = run_checks(copy, command_of(m), m.env)
            print(f"baseline {' '.join(command_of(m)[1:])} {dict(m.env) or ''}: "
                  f"{'pass' if ok else 'FAIL'} ({dt:.0f} s) {tail}", flush=True)
            if not ok:
                print(f"error: the checks of {m.id} fail without a mutation", file=sys.stderr)
                return 2
            baselines[key] = dt
        if cache.is_dir():
            shutil.copytree(cache, pristine, copy_function=shutil.copy2, dirs_exist_ok=True)
        for i, m in enumerate(mutants, 1):
            path = copy / m.file
            original = path.read_text()
            stat = path.stat()
            path.write_text(original.replace(m.original, m.replacement, 1))
            try:
                ok, tail, dt = run_checks(copy, command_of(m), m.env)
            finally:
                path.write_text(original)
                os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # the cache is valid again
            killed = not ok
            row = {"id": m.id, "file": m.file, "description": m.description, "killed": killed,
                   "seconds": dt, "by": tail, "checks": " ".join(m.checks) or " ".join(m.cmd)}
            if not killed and args.confirm_survivors:
                killed, note = confirm(copy, m, path, original, stat)
                row["by"] += f" | whole suite: {note}"
                row["killed"] = killed
            if m.file.startswith("dytem_fast/kernel/") and pristine.is_dir():
                shutil.rmtree(cache, ignore_errors=True)
                shutil.copytree(pristine, cache, copy_function=shutil.copy2)
            results.append(row)
            print(f"[{i}/{len(mutants)}] {'KILLED  ' if killed else 'SURVIVED'} {m.id} "
                  f"({dt:.0f} s): {tail}", flush=True)
        shutil.rmtree(pristine, ignore_errors=True)
    killed = sum(r["killed"] for r in results)
    score = killed / len(results) if results else float("nan")
    lines = ["# Mutation testing report", "",
             f"`python tests/mutation/run.py{' --only ' + ' '.join(args.only) if args.only else ''}"
             f"{' --confirm-survivors' if args.confirm_survivors else ''}`: "
             f"{len(results)} mutants, {killed} killed, {len(results) - killed} survived, "
             f"score {100 * score:.0f} % ({time.perf_counter() - t_all:.0f} s).", "",
             "| mutant | file | bug | result | checks | seconds | last line |", "|---|---|---|---|---|---|---|"]
    for r in results:
        by = r["by"].replace("|", "/")
        lines.append(f"| {r['id']} | {r['file']} | {r['description']} | "
                     f"{'killed' if r['killed'] else '**survived**'} | {r['checks']} | "
                     f"{r['seconds']:.0f} | {by} |")
    text = "\n".join(lines) + "\n"
    Path(args.report).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
