"""Checks shared by the store tests of the sweep kinds (test_continuation_store,
test_march_store): the data checksum of a merged output, and Ctrl-C as a terminal sends
it, then ``--resume``."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq

from dytem_fast.results import table_digest


def data_digest(path) -> str:
    """The data checksum the store recorded for the merged table (every column's values,
    NaN positions and types), checked against the data themselves."""
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"dytem_fast"])
    assert table_digest(table)[0] == meta["data_sha256"]
    return meta["data_sha256"]


def ctrl_c_then_resume(path: Path, staging: Path, parts_total: int, chunk_points: int,
                       extra: list[str]) -> str:
    """`dytem sweep PATH` in its own session, SIGINT to its process group once a part is
    in ``staging``, then the same command with ``--resume``: checks the interrupted run
    said how to resume and kept 1 to parts_total - 1 parts, and that the resumed run
    reused them; returns the resumed run's stdout."""
    cmd = [sys.executable, "-m", "dytem_fast.cli", "sweep", str(path), "--chunk-points",
           str(chunk_points), *extra]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(staging.glob("part-*.parquet")) and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err and "--resume" in err
    parts = list(staging.glob("part-*.parquet"))
    assert 1 <= len(parts) < parts_total, "the sweep ended before the signal"
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert f"{len(parts)} of {parts_total} parts were already done" in res.stdout
    return res.stdout
