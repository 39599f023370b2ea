"""Run-up / run-down sweeps (``march`` in [settings], :mod:`dytem_fast.runup`) through the
store (issue 13): chunked into parts of whole chains, resumable, on threads and on Dask,
with the rows of the in-memory ``sweep(march=...)`` bit for bit, in its order."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dytem_fast import store, sweep
from dytem_fast.backends.jobs import MarchJob, job_of
from dytem_fast.config import load_sweep
from dytem_fast.results import read_results
from dytem_fast.storage.estimate import estimate, memory_estimate
from dytem_fast.storage.layout import MANIFEST, staging_dir
from dytem_fast.storage.manifest import validate_manifest
from dytem_fast.storage.parts import part_ok
from dytem_fast.storage.verify import verify
from dytem_fast.store import ConfirmationRequired, run_sweep

from store_checks import ctrl_c_then_resume, data_digest
from test_store import Interrupt, interrupt_after

#: System B across its 7600 rpm peak, two mesh damping ratios (two variants), up and
#: down: four chains of five speeds (about 0.1 s a point on one thread)
CHAINS = """
title = "run-up and run-down through the store"
output = "{out}"
rpm = {{ start = 7500, stop = 7700, step = 50 }}
[settings]
march = "both"
settle_cycles = 30
record_cycles = 12
poincare = 12
[vary]
mesh_damping_ratio = [0.05, 0.08]
[[case]]
name = "B"
system = "ozguven1991-B"
"""
N_RPM, N_CHAINS = 5, 4
N_ROWS = N_RPM * N_CHAINS


def write(tmp_path, name="chains", march="both"):
    out = tmp_path / f"{name}.parquet"
    path = tmp_path / f"{name}.toml"
    path.write_text(CHAINS.format(out=out.as_posix()).replace('"both"', f'"{march}"'))
    return path, out


def in_memory(path):
    spec = load_sweep(path)
    return sweep(spec.systems, spec.rpm, vary=spec.vary, method=spec.methods, model=spec.models,
                 march=spec.march, threads=2, **spec.settings)


def assert_same_rows(got, ref):
    """Every column of ``ref``, in order, with the same type and the same bits (NaN
    payloads and the Poincare lists included)."""
    assert list(got.columns) == list(ref.columns)
    for col in ref.columns:
        a, b = got[col], ref[col]
        assert str(a.dtype) == str(b.dtype), col
        if a.dtype.kind == "f":
            assert a.to_numpy().tobytes() == b.to_numpy().tobytes(), col
        elif col.startswith("poincare_"):
            assert all(np.asarray(u).tobytes() == np.asarray(v).tobytes() for u, v in zip(a, b)), col
        else:
            assert a.equals(b), col


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """(sweep file, output) of an uninterrupted run on two threads, a chain a part."""
    path, out = write(tmp_path_factory.mktemp("uninterrupted"))
    s = run_sweep(path, threads=2, chunk_points=N_RPM)
    assert (s.chunks, s.computed, s.points, s.failed) == (N_CHAINS, N_CHAINS, N_ROWS, 0)
    return path, out


def test_rows_equal_the_in_memory_march_bit_for_bit(uninterrupted):
    """The store's rows are those of sweep(march=...), in its order (every up chain, then
    every down chain), with a leading `point` column: the row of the run."""
    path, out = uninterrupted
    df = read_results(out)
    np.testing.assert_array_equal(df["point"], np.arange(N_ROWS))
    ref = in_memory(path)
    assert_same_rows(df.drop(columns="point"), ref)
    assert list(df["branch"].astype(str)) == ["up"] * 10 + ["down"] * 10
    assert list(df["rpm"][:5]) == [7500.0, 7550.0, 7600.0, 7650.0, 7700.0]
    assert list(df["rpm"][10:15]) == [7700.0, 7650.0, 7600.0, 7550.0, 7500.0]
    assert df.attrs["units"]["branch"] == "-" and df.attrs["settings"]["march"] == "both"
    from dytem_fast.results import read_metadata

    assert read_metadata(out)["march"] == "both"
    assert verify(out) == []


def test_a_chain_starts_from_its_first_speed_whatever_chunk_runs_it(uninterrupted, tmp_path):
    """Two chunkings (two chains a part, all four in one) give the same file bits as a
    chain a part; a run-down alone gives the down chains of "both"."""
    for chunk, parts in ((7, 2), (N_ROWS, 1)):  # 7: rounded up to whole chains
        path, out = write(tmp_path, f"c{chunk}")
        s = run_sweep(path, threads=2, chunk_points=chunk)
        assert s.chunks == parts
        assert data_digest(out) == data_digest(uninterrupted[1])
    path, out = write(tmp_path, "down", march="down")
    run_sweep(path, threads=2)
    down = read_results(out)
    both = read_results(uninterrupted[1])
    assert_same_rows(down.drop(columns="point"),
                     both[both["branch"] == "down"].drop(columns="point").reset_index(drop=True))


def test_dataset_layout_holds_the_same_rows(uninterrupted, tmp_path):
    path, out = write(tmp_path)
    s = run_sweep(path, threads=2, chunk_points=N_RPM, layout="dataset")
    assert s.layout == "dataset" and out.is_dir() and verify(out) == []
    assert_same_rows(read_results(out), read_results(uninterrupted[1]))


def test_in_process_interrupt_keeps_whole_chains_and_resume_is_bit_identical(tmp_path, uninterrupted):
    path, out = write(tmp_path)
    with pytest.raises(Interrupt):  # in the third chain
        run_sweep(path, threads=1, chunk_points=N_RPM, progress=interrupt_after(2 * N_RPM + 2))
    staging = staging_dir(out)
    parts = sorted(staging.glob("part-*.parquet"))
    assert len(parts) == 2 and not out.exists()
    plan = validate_manifest(json.loads((staging / MANIFEST).read_text()))
    assert plan.points == N_ROWS and all(part_ok(p, plan, k) for k, p in enumerate(parts))
    s = run_sweep(path, threads=2, resume=True)
    assert s.skipped == 2 and s.computed == N_CHAINS - 2
    assert data_digest(out) == data_digest(uninterrupted[1])


def _ctrl_c_then_resume(tmp_path, extra: list[str]):
    """Ctrl-C once a part is written, then `--resume` (:func:`store_checks.ctrl_c_then_resume`):
    the output."""
    path, out = write(tmp_path)
    stdout = ctrl_c_then_resume(path, staging_dir(out), N_CHAINS, N_RPM, extra)
    assert f"{N_ROWS} points (march both" in stdout and "B down:" in stdout
    return out


def test_ctrl_c_and_resume_on_threads_is_bit_identical(tmp_path, uninterrupted):
    out = _ctrl_c_then_resume(tmp_path, ["--threads", "1"])
    assert data_digest(out) == data_digest(uninterrupted[1])


def test_ctrl_c_and_resume_on_a_local_cluster_is_bit_identical(tmp_path, uninterrupted):
    pytest.importorskip("distributed")
    out = _ctrl_c_then_resume(tmp_path, ["--scheduler", "local:2"])
    assert data_digest(out) == data_digest(uninterrupted[1])


def test_the_confirmation_limit_counts_chains_times_speeds(tmp_path):
    """10 grid points run as 20 (up and down): above a limit of 10 they need confirming,
    and the estimate counts 20."""
    path, _ = write(tmp_path)
    seen = []
    with pytest.raises(ConfirmationRequired):
        run_sweep(path, threads=8, limit=N_ROWS - 1, confirm=lambda est: seen.append(est) or False)
    assert seen[0].points == N_ROWS and seen[0].cores == N_CHAINS  # a core per chain at most
    assert store.run_points(load_sweep(path)) == N_ROWS == 2 * load_sweep(path).n_points
    spec = load_sweep(path)  # the memory of the run's 20 points, not of the grid's 10
    assert seen[0].memory_bytes == memory_estimate(spec, N_CHAINS, points=N_ROWS)
    assert memory_estimate(spec, N_CHAINS, points=N_ROWS) > memory_estimate(spec, N_CHAINS)


def test_the_estimate_of_a_poincare_sweep_is_timed(tmp_path):
    """The timed estimate of a sweep with Poincare samples (a grid here, no march) runs:
    its sample records 4 cycles, fewer than the samples, so it is timed without them."""
    path, _ = write(tmp_path)
    path.write_text(path.read_text().replace('march = "both"\n', ""))
    seen = []
    with pytest.raises(ConfirmationRequired):
        run_sweep(path, threads=1, limit=1, confirm=lambda est: seen.append(est) or False)
    assert seen[0].points == N_ROWS // 2 and seen[0].seconds > 0
    est = estimate(load_sweep(path), cores=1)  # the library's estimate, called directly
    assert est.points == N_ROWS // 2 and est.seconds > 0


def test_a_chunk_is_whole_chains(tmp_path):
    path, _ = write(tmp_path)
    grid, job = job_of(load_sweep(path))
    assert isinstance(job, MarchJob) and grid.size == N_ROWS and job.line_points == N_RPM
    with pytest.raises(RuntimeError, match="whole chains"):
        job.compute(grid.subset(np.arange(3, 8)), np.arange(3, 8), threads=1, categories={})
