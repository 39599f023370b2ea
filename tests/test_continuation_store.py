"""Sweeps by shooting and continuation through the store (issue 13): chunked into tasks
of whole speed lines, written part by part, resumable, on threads and on Dask, with the
rows of :func:`dytem_fast.continuation.continuation_sweep` bit for bit."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dytem_fast import store
from dytem_fast.config import load_sweep
from dytem_fast.continuation import continuation_sweep
from dytem_fast.results import read_results
from dytem_fast.storage.parts import part_ok
from dytem_fast.store import run_sweep

from store_checks import ctrl_c_then_resume, data_digest
from test_store import Interrupt, interrupt_after

#: six lines (damping ratios) of five speeds across System A's fold (DYTE: about 0.5 s a
#: line on one thread), up and down with the middle orbit; a part is one line
LINES = """
title = "continuation through the store"
output = "{out}"
rpm = {{ start = 9400, stop = 10200, step = 200 }}
[settings]
start = "shooting"
direction = "both"
model = "dyte"
[settings.shooting]
tol = 1e-7
[vary]
mesh_damping_ratio = [0.05, 0.06, 0.07, 0.08, 0.09, 0.10]
[[case]]
name = "A"
system = "ozguven1991-A"
"""
N_RPM, N_LINES = 5, 6


def write(tmp_path, name="lines"):
    out = tmp_path / f"{name}.parquet"
    path = tmp_path / f"{name}.toml"
    path.write_text(LINES.format(out=out.as_posix()))
    return path, out


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """(sweep file, output) of an uninterrupted run on two threads, a line a part."""
    path, out = write(tmp_path_factory.mktemp("uninterrupted"))
    s = run_sweep(path, threads=2, chunk_points=N_RPM)
    assert s.chunks == N_LINES and s.computed == N_LINES and s.failed == 0
    return path, out


def test_rows_equal_the_continuation_sweep_bit_for_bit(uninterrupted):
    path, out = uninterrupted
    spec = load_sweep(path)
    cont = spec.continuation
    ref = continuation_sweep(spec.systems, spec.rpm, vary=spec.vary, direction=cont["direction"],
                             method=spec.methods, model=spec.models, middle=cont["middle"],
                             segments=cont["segments"], shooting=cont["shooting"], threads=2,
                             **spec.settings)
    df = read_results(out)
    # a row per branch and point, in grid order; `point` is the grid row
    assert df["point"].is_monotonic_increasing and set(df["point"]) == set(range(N_RPM * N_LINES))
    assert (df["branch"].astype(str) == "middle").any()
    got = df.drop(columns="point")
    assert list(got.columns) == list(ref.columns)
    for col in ref.columns:
        a, b = got[col], ref[col]
        assert str(a.dtype) == str(b.dtype), col
        if a.dtype.kind == "f":
            assert a.to_numpy().tobytes() == b.to_numpy().tobytes(), col  # NaN positions too
        else:
            assert a.equals(b), col
    assert df.attrs["jump_speeds"] == ref.attrs["jump_speeds"] and ref.attrs["jump_speeds"]
    assert df.attrs["branch_ends"] == ref.attrs["branch_ends"] and ref.attrs["branch_ends"]
    assert df.attrs["settings"]["direction"] == "both"
    assert store.verify(out) == []


def test_in_process_interrupt_keeps_whole_lines_and_resume_is_bit_identical(tmp_path, uninterrupted):
    path, out = write(tmp_path)
    with pytest.raises(Interrupt):  # in the third line (points count once both branches pass)
        run_sweep(path, threads=1, chunk_points=N_RPM, progress=interrupt_after(2 * N_RPM + 2))
    staging = store.staging_dir(out)
    parts = sorted(staging.glob("part-*.parquet"))
    assert len(parts) == 2 and not out.exists()
    plan = store.validate_manifest(json.loads((staging / store.MANIFEST).read_text()))
    assert plan.kind == "continuation" and all(part_ok(p, plan, k) for k, p in enumerate(parts))
    s = run_sweep(path, threads=2, resume=True)
    assert s.skipped == 2 and s.computed == N_LINES - 2
    assert data_digest(out) == data_digest(uninterrupted[1])
    assert read_results(out).attrs["jump_speeds"] == read_results(uninterrupted[1]).attrs["jump_speeds"]


def _ctrl_c_then_resume(tmp_path, extra: list[str]):
    """Ctrl-C once a part is written, then `--resume` (:func:`store_checks.ctrl_c_then_resume`):
    the output."""
    path, out = write(tmp_path)
    stdout = ctrl_c_then_resume(path, store.staging_dir(out), N_LINES, N_RPM, extra)
    assert "jump: A, up branch 9800 rpm" in stdout
    return out


def test_ctrl_c_and_resume_on_threads_is_bit_identical(tmp_path, uninterrupted):
    out = _ctrl_c_then_resume(tmp_path, ["--threads", "1"])
    assert data_digest(out) == data_digest(uninterrupted[1])


def test_ctrl_c_and_resume_on_a_local_cluster_is_bit_identical(tmp_path, uninterrupted):
    pytest.importorskip("distributed")
    out = _ctrl_c_then_resume(tmp_path, ["--scheduler", "local:2"])
    assert data_digest(out) == data_digest(uninterrupted[1])
    df, ref = read_results(out), read_results(uninterrupted[1])
    assert df.attrs["branch_ends"] == ref.attrs["branch_ends"]
    np.testing.assert_array_equal(df["point"], ref["point"])


def test_any_chunking_gives_the_same_rows(tmp_path, uninterrupted):
    path, out = write(tmp_path)
    s = run_sweep(path, threads=2, chunk_points=7)  # rounded up to whole lines: two a part
    assert s.chunks == 3
    assert data_digest(out) == data_digest(uninterrupted[1])
