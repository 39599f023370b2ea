"""Issue 5: the paper-reproduction main job, ``dytem sweep sweeps/ozguven1991.toml``,
as a subprocess (results written to a temporary folder), against its 60 s target.
Full mode only (it is the real job, not seconds)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time

import _common as C

TARGET_S = 60.0


def main(quick: bool = False) -> C.Report:
    rep = C.Report("paper", "Paper reproduction job (sweeps/ozguven1991.toml)", quick)
    spec = C.ROOT / "sweeps" / "ozguven1991.toml"
    if quick:
        rep.note("skipped in quick mode (the full job takes tens of seconds)")
        return rep
    exe = shutil.which("dytem")
    cmd = [exe] if exe else [sys.executable, "-c", "from dytem_fast.cli import main; main()"]
    with tempfile.TemporaryDirectory(prefix="dytem-paper-") as tmp:
        out = f"{tmp}/ozguven1991.parquet"
        t0 = time.perf_counter()
        proc = subprocess.run([*cmd, "sweep", str(spec), "-o", out, "--yes"], capture_output=True,
                              text=True, env=C.subprocess_env(), cwd=C.ROOT, timeout=1800)
        wall = time.perf_counter() - t0
        rows = None
        try:
            import pandas as pd
            df = pd.read_parquet(out)
            rows = len(df)
            bad = int((df["status"].astype(str) != "ok").sum()) if "status" in df else None
        except Exception as exc:  # the output layout may differ (dataset folder, ...)
            bad = None
            rep.note(f"could not read the results back: {type(exc).__name__}: {exc}")
    rep.table("`dytem sweep sweeps/ozguven1991.toml`", [{
        "command": " ".join(["dytem" if exe else "python -c main()", "sweep", spec.name, "-o tmp", "--yes"]),
        "exit": proc.returncode, "wall s": wall, "points": rows, "failed points": bad,
        "points / s": rows / wall if rows else None}])
    if proc.returncode != 0:
        rep.note("stderr tail: " + proc.stderr.strip()[-600:].replace("\n", " | "))
    rep.require("paper job exits 0", proc.returncode == 0)
    rep.require("paper job: every point ok", bad == 0)
    rep.target("paper job wall time", wall, TARGET_S, higher=False, unit=" s")
    return rep


if __name__ == "__main__":
    C.standalone(main)
