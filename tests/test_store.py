"""Chunked sweeps into Parquet parts: identical to one run, resumable, nothing lost.

The reference is always a single, unchunked run_grid of the whole grid (results_frame),
so the chunked writer is compared with the plain sweeper, not with itself."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as pads
import pyarrow.parquet as pq
import pytest

from dytem_fast.config import load_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.results import read_metadata, read_results
from dytem_fast import store
from dytem_fast.storage.layout import COMMON, MAX_PARTS
from dytem_fast.storage.parts import grid_of, part_ok
from dytem_fast.store import ConfirmationRequired, run_sweep
from dytem_fast.sweeper import results_frame, run_grid

TINY = textwrap.dedent("""
    title = "tiny"
    output = "{out}"
    rpm = {{ start = 6000, stop = 12000, num = 6 }}
    [settings]
    settle_cycles = {settle}
    record_cycles = 2
    [[case]]
    name = "C"
    system = "ozguven1991-C"
    [[case]]
    name = "D-DYTE"
    system = "ozguven1991-D"
    model = "dyte"
    [vary]
    backlash = [0.0, 1e-4]
""")  # 2 systems x 2 backlash x 6 speeds = 24 points


def write_sweep(folder: Path, settle: int = 5, name: str = "tiny", template: str = TINY) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(template.format(out=(folder / f"{name}.parquet").as_posix(), settle=settle))
    return path


def reference(path: Path) -> pd.DataFrame:
    """One unchunked run of the whole grid, with the grid row number as `point`."""
    spec = load_sweep(path)
    grid = grid_of(spec)
    red, status = run_grid(grid, threads=2)
    df = results_frame(grid, red, status)
    df.insert(0, "point", np.arange(grid.size, dtype=np.int64))
    return df


def same_rows(a: pd.DataFrame, b: pd.DataFrame) -> None:
    a = a.reset_index(drop=True)
    b = b.reset_index(drop=True)
    assert list(a.columns) == list(b.columns)
    num = a.select_dtypes("number").columns
    for col in num:  # bit for bit
        x, y = a[col].to_numpy(), b[col].to_numpy()
        bad = np.flatnonzero(~((x == y) | (np.isnan(x) & np.isnan(y)) if x.dtype.kind == "f" else x == y))
        assert not bad.size, f"{col}: rows {bad.tolist()[:5]} differ: {x[bad[:3]]} != {y[bad[:3]]}"
    for col in a.columns.difference(num):
        assert a[col].astype(str).tolist() == b[col].astype(str).tolist(), col


@pytest.fixture
def tiny(tmp_path):
    return write_sweep(tmp_path)


def test_chunked_file_equals_one_run(tiny):
    s = run_sweep(tiny, chunk_points=5, threads=2)
    assert (s.points, s.chunks, s.computed, s.skipped, s.layout) == (24, 5, 5, 0, "file")
    assert s.path.is_file() and not store.staging_dir(s.path).exists()
    df = read_results(s.path)
    ref = reference(tiny)
    same_rows(df, ref)
    assert df.dtypes.equals(ref.dtypes)  # categories and dtypes as results_frame
    assert df.attrs["sweep"] == tiny.read_text() and df.attrs["units"]["point"] == "-"
    meta = json.loads(pq.read_schema(s.path).metadata[b"dytem_fast"])
    assert meta["content_hash"] == s.content_hash and meta["points"] == 24


def test_dataset_layout_reads_as_one_table(tiny):
    s = run_sweep(tiny, chunk_points=7, threads=1, layout="dataset")
    assert s.path.is_dir() and s.layout == "dataset"
    parts = sorted(s.path.glob("*.parquet"))
    assert [p.name for p in parts] == [f"part-{i:06d}-{store.Plan(24, 7, s.content_hash).key}.parquet"
                                       for i in range(4)]
    ref = reference(tiny)
    same_rows(read_results(s.path), ref)
    # the package metadata once, in _common_metadata; every part only what identifies it
    common = json.loads(pq.read_schema(s.path / COMMON).metadata[b"dytem_fast"])
    assert common["sweep"] == tiny.read_text() and common["units"]["point"] == "-"
    assert read_metadata(s.path)["sweep"] == tiny.read_text()
    for i, p in enumerate(parts):
        schema = pq.read_schema(p)
        meta = json.loads(schema.metadata[b"dytem_fast"])
        assert set(schema.metadata) == {b"dytem_fast"}  # no pandas metadata either
        assert meta["chunk"] == i and meta["run_key"] == common["run_key"] and meta["store_format"] == 3
        assert "sweep" not in meta and "units" not in meta and "provenance" not in meta
        assert len(json.dumps(meta)) < 4000  # its checksums (one per column); not ~16 kB
    # pandas and pyarrow read the folder as one table (the manifest is ignored: "_" prefix)
    by_pandas = pd.read_parquet(s.path).sort_values("point")
    same_rows(by_pandas, ref)
    assert pads.dataset(s.path, format="parquet").count_rows() == 24
    duckdb = pytest.importorskip("duckdb")
    n = duckdb.sql(f"select count(*), count(distinct point) from '{s.path}/*.parquet'").fetchall()[0]
    assert n == (24, 24)


def test_polars_reads_the_dataset(tiny):
    pl = pytest.importorskip("polars")
    s = run_sweep(tiny, chunk_points=10, threads=1, layout="dataset")
    df = pl.read_parquet(str(s.path / "*.parquet"))
    assert df.height == 24 and df["point"].to_list() == list(range(24))


def test_default_chunking_and_layout():
    assert store.default_chunk_points(24) == 500
    assert store.default_chunk_points(1_000_000) == 3907
    assert store.default_chunk_points(10_000_000) == 20_000


def test_local_chunks_hold_seconds_of_work(tmp_path):
    """On local threads a chunk holds at least LOCAL_CHUNK_S single-core seconds of
    reference work (a part's fixed cost is then a small share of it), at most 20000
    points, never fewer than the default; a run without chunk_points uses it, from the
    sweep's work units (so a small grid is one part)."""
    from dytem_fast.storage.layout import LOCAL_CHUNK_S, local_chunk_points

    assert LOCAL_CHUNK_S == 2.0
    # bench_scale's small grid (2000 points of 20 + 4 cycles: 0.2 reference points of
    # 120 cycles each, 0.92 ms): one chunk; the main job (726 points of 120 cycles,
    # 4.6 ms each): the default, two chunks
    assert local_chunk_points(2000, 0.2 * 4.6e-3) == 2174
    assert local_chunk_points(726, 4.6e-3) == 500
    assert local_chunk_points(1_000_000, 1e-2) == 3907  # heavy points: the default
    assert local_chunk_points(10_000_000, 1e-5) == 20_000
    assert local_chunk_points(24, 0.0) == 500
    path = write_sweep(tmp_path, settle=2, template=TINY.replace("num = 6 ", "num = 150 "))
    spec = load_sweep(path)
    assert spec.n_points == 600 and store.default_chunk_points(600) == 500  # two chunks before
    s = run_sweep(spec, threads=1)
    assert s.chunks == 1 and s.points == 600


class Interrupt(Exception):
    pass


def interrupt_after(points: int):
    def progress(done, total):
        if done >= points:
            raise Interrupt
    return progress


def test_resume_computes_only_missing_parts(tiny):
    out = tiny.with_suffix(".parquet")
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(9))
    staging = store.staging_dir(out)
    parts = sorted(staging.glob("part-*.parquet"))
    assert 1 <= len(parts) < 6 and not out.exists()
    # without --resume the interrupted run is not thrown away
    with pytest.raises(ValidationError, match="--resume"):
        run_sweep(tiny, chunk_points=4, threads=1)
    s = run_sweep(tiny, chunk_points=999, threads=2, resume=True)  # keeps the run's chunking
    assert s.chunks == 6 and s.skipped == len(parts) and s.computed == 6 - len(parts)
    same_rows(read_results(out), reference(tiny))
    assert not staging.exists()
    # resuming a finished output computes nothing
    again = run_sweep(tiny, resume=True)
    assert (again.computed, again.points) == (0, 24)


def test_broken_parts_are_detected_and_recomputed(tiny):
    out = tiny.with_suffix(".parquet")
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(20))
    staging = store.staging_dir(out)
    parts = sorted(staging.glob("part-*.parquet"))
    assert len(parts) >= 4
    data = parts[1].read_bytes()
    parts[1].write_bytes(data[: len(data) // 2])  # half written (footer missing)
    os.unlink(parts[2])
    (staging / f".{parts[3].name}.x1y2.tmp").write_bytes(b"PAR1 junk")  # a killed writer's temp
    plan = store.Plan(24, 4, json.loads((staging / "_manifest.json").read_text())["content_hash"])
    assert not part_ok(parts[1], plan, 1) and part_ok(parts[0], plan, 0)
    assert not part_ok(parts[0], plan, 1)  # wrong chunk index
    s = run_sweep(tiny, threads=1, resume=True)
    assert s.computed == 6 - len(parts) + 2
    same_rows(read_results(out), reference(tiny))


def test_resume_removes_temporaries_and_foreign_parts_in_a_dataset(tiny):
    """The dataset layout keeps the staging folder as the output, so what resume leaves
    there is what readers see: a killed writer's temporary and a part of another chunking
    (another run key, same chunk index) must be gone, the rest must be this run's parts."""
    out = tiny.with_suffix(".parquet")
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, layout="dataset", progress=interrupt_after(9))
    staging = store.staging_dir(out)
    parts = sorted(staging.glob("part-*.parquet"))
    chash = json.loads((staging / "_manifest.json").read_text())["content_hash"]
    (staging / f".{parts[0].name}.a1b2.tmp").write_bytes(b"PAR1 junk")
    foreign = staging / store.Plan(24, 3, chash).part_name(5)
    foreign.write_bytes(parts[0].read_bytes())
    run_sweep(tiny, threads=1, resume=True, layout="dataset")
    assert out.is_dir()
    names = sorted(p.name for p in out.iterdir())
    plan = store.Plan(24, 4, chash)
    # the parts, the manifest, the common metadata and the marker of a folder dytem_fast
    # wrote (readers skip "_" files)
    assert names == sorted([plan.part_name(i) for i in range(6)]
                           + ["_manifest.json", "_dytem_fast", "_common_metadata"]), names
    same_rows(read_results(out), reference(tiny))


def test_changed_sweep_is_refused_for_resume(tiny, tmp_path):
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(5))
    tiny.write_text(tiny.read_text().replace("num = 6", "num = 7"))
    with pytest.raises(ValidationError, match="the sweep changed") as err:
        run_sweep(tiny, resume=True)
    assert err.value.key == "resume" and "content hash" in str(err.value)
    # a finished output of another sweep is refused too
    other = write_sweep(tmp_path, name="other")
    run_sweep(other, threads=1)
    other.write_text(other.read_text().replace("num = 6", "num = 5"))
    with pytest.raises(ValidationError, match="different sweep"):
        run_sweep(other, resume=True)
    assert run_sweep(other, threads=1).points == 20  # without --resume: replaced


def test_a_system_file_change_changes_the_hash(tmp_path):
    (tmp_path / "sys.toml").write_text('preset = "ozguven1991-C"\nbearing_damping = 100.0\n')
    sweep = TINY.replace('system = "ozguven1991-C"', 'system = "sys.toml"')
    path = write_sweep(tmp_path, template=sweep)
    h1 = store.content_hash(path.read_text(), grid_of(load_sweep(path)))
    (tmp_path / "sys.toml").write_text('preset = "ozguven1991-C"\nbearing_damping = 200.0\n')
    h2 = store.content_hash(path.read_text(), grid_of(load_sweep(path)))
    assert h1 != h2


def test_a_second_writer_is_refused(tiny):
    out = tiny.with_suffix(".parquet")
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(5))
    with store._locked(store.staging_dir(out)):
        with pytest.raises(ValidationError, match="another dytem sweep"):
            run_sweep(tiny, resume=True)


def test_output_kind_can_change_between_runs(tiny):
    out = tiny.with_suffix(".parquet")
    run_sweep(tiny, chunk_points=10, layout="dataset")
    assert out.is_dir()
    run_sweep(tiny, chunk_points=10, layout="file")
    assert out.is_file()
    run_sweep(tiny, chunk_points=10, layout="dataset")
    assert out.is_dir() and len(read_results(out)) == 24
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".")]


def test_large_grid_needs_confirmation_and_gives_an_estimate(tiny):
    with pytest.raises(ConfirmationRequired) as err:
        run_sweep(tiny, limit=10)
    msg = str(err.value)
    assert err.value.key == "grid" and "24 points" in msg and "about" in msg and "--yes" in msg
    seen = []
    s = run_sweep(tiny, limit=10, confirm=lambda est: seen.append(est) or True, threads=1)
    assert s.points == 24 and seen[0].points == 24 and seen[0].seconds > 0
    with pytest.raises(ConfirmationRequired):
        run_sweep(tiny, limit=10, confirm=lambda est: False)


def test_the_estimate_of_a_resume_counts_only_the_points_left(tiny):
    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(8))
    done = 4 * len(list(store.staging_dir(tiny.with_suffix(".parquet")).glob("part-*.parquet")))
    assert 4 <= done < 24
    seen = []
    s = run_sweep(tiny, limit=10, resume=True, confirm=lambda est: seen.append(est) or True, threads=1)
    assert s.skipped * 4 == done and seen[0].points == 24 and seen[0].todo == 24 - done
    assert f"{done} already done, {24 - done} to compute" in str(seen[0])
    full = store.estimate(load_sweep(tiny), cores=1)
    assert full.todo is None and "already done" not in str(full)


def test_estimate_is_in_the_right_range(tmp_path):
    path = write_sweep(tmp_path, settle=60)
    spec = load_sweep(path)
    est = store.estimate(spec, cores=1)
    t0 = time.perf_counter()
    run_grid(grid_of(spec), threads=1)
    wall = time.perf_counter() - t0
    # the estimate is for planning (it is printed before a long run): within a factor 8,
    # wide enough for a loaded CI machine, narrow enough to catch a wrong cost model
    assert wall / 8 < est.seconds < wall * 8


def test_bad_arguments(tiny):
    for kw, key in ((dict(layout="zip"), "layout"), (dict(chunk_points=0), "chunk_points"),
                    (dict(threads=0), "threads"), (dict(output="x.csv"), "output"),
                    (dict(scheduler="nowhere"), "scheduler"), (dict(scheduler="local:0"), "scheduler")):
        with pytest.raises(ValidationError) as err:
            run_sweep(tiny, **kw)
        assert err.value.key == key


# ------------------------------------------------------------ Ctrl-C of the CLI
def test_sigint_leaves_complete_parts_and_resume_finishes(tmp_path):
    # 96 points of ~25 ms on one thread, 4 points a part: ~0.1 s a part, ~2.5 s in all
    path = write_sweep(tmp_path, settle=150,
                       template=TINY.replace("num = 6", "num = 24"))
    out = path.with_suffix(".parquet")
    staging = store.staging_dir(out)
    cmd = [sys.executable, "-m", "dytem_fast.cli", "sweep", str(path), "--threads", "1",
           "--chunk-points", "4"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 60
    while len(list(staging.glob("part-*.parquet"))) < 2 and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err and "--resume" in err
    manifest = json.loads((staging / "_manifest.json").read_text())
    plan = store.Plan(96, 4, manifest["content_hash"])
    parts = sorted(staging.glob("part-*.parquet"))
    assert 2 <= len(parts) < 24, "the sweep ended before the signal"
    assert all(part_ok(p, plan, int(p.name[5:11])) for p in parts)
    assert not list(staging.glob(".*.tmp"))
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    assert f"{len(parts)} of 24 parts were already done" in res.stdout
    df = read_results(out)
    assert df["point"].tolist() == list(range(96))
    same_rows(df, reference(path))


def test_cli_resume_of_a_changed_sweep_exits_2(tiny):
    from typer.testing import CliRunner

    from dytem_fast.cli import app

    with pytest.raises(Interrupt):
        run_sweep(tiny, chunk_points=4, threads=1, progress=interrupt_after(5))
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(tiny)])
    assert res.exit_code == 2 and "--resume" in res.output and "Traceback" not in res.output
    tiny.write_text(tiny.read_text().replace("num = 6", "num = 7"))
    res = runner.invoke(app, ["sweep", str(tiny), "--resume"])
    assert res.exit_code == 2 and "error: resume" in res.output and "content hash" in res.output


def test_cli_confirmation_above_the_limit(tiny, monkeypatch):
    from typer.testing import CliRunner

    from dytem_fast import config
    from dytem_fast.cli import app

    monkeypatch.setattr(config, "MAX_POINTS_WITHOUT_CONFIRMATION", 10)
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(tiny)])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert "error: grid = 24: 24 points, about " in res.output and "--yes" in res.output
    assert not tiny.with_suffix(".parquet").exists()
    res = runner.invoke(app, ["sweep", str(tiny), "--yes"])
    assert res.exit_code == 0, res.output
    assert "24 points, about " in res.output and len(read_results(tiny.with_suffix(".parquet"))) == 24


@pytest.mark.parametrize("cuts", [[1], [3, 4], [1, 1, 1, 9], [13]])
def test_streamed_digest_equals_the_digest_of_the_merged_table(cuts):
    """StreamDigest over parts of any sizes (masks not on byte boundaries, strings across
    parts, nulls in one part only, dictionaries, list columns) gives table_digest of the
    whole."""
    import pyarrow as pa

    from dytem_fast.results import StreamDigest, table_digest

    n = 14
    rng = np.random.default_rng(3)
    x = rng.normal(size=n)
    x[[2, 11]] = np.nan
    df = pd.DataFrame({"point": np.arange(n), "x": x, "ok": rng.random(n) > 0.5,
                       "system": pd.Categorical(["a", "b"] * 7, categories=["b", "a"]),
                       "message": pd.array([f"m{i}" if i % 5 else None for i in range(n)], dtype="string")})
    table = pa.Table.from_pandas(df, preserve_index=False)
    # a list column as the Poincare samples (issue 12): lengths, a null row, a null item
    samples = [list(rng.normal(size=i % 4)) if i != 6 else None for i in range(n)]
    samples[10][1] = None
    table = table.append_column("poincare_dte", pa.array(samples, pa.list_(pa.float64())))
    bounds = np.cumsum([0, *cuts, n - sum(cuts)])
    parts = [table.slice(int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    stream = StreamDigest(table.schema, n)
    for p in parts:
        stream.masks(p)
    for p in parts:
        stream.values(p)
    assert stream.result() == table_digest(table)


def test_cluster_chunking_follows_the_cluster_and_the_task_time():
    cp = store.cluster_chunk_points
    # 1e7 points of 2.3 ms on 100 x 32 threads: two tasks per thread (3.6 s each), not
    # the 5 s of the target, which would leave a last wave of a third of the slots
    assert cp(10 ** 7, 3200, 2.3e-3) == 1563
    assert cp(10 ** 6, 16, 2.3e-3) == math.ceil(5.0 / 2.3e-3)  # a task of about 5 s
    assert cp(10 ** 6, 16, 2.3e-3, threads_per_task=4) == math.ceil(4 * 5.0 / 2.3e-3)
    assert cp(24, 2, 2e-3) == 6  # small sweeps: two tasks per slot
    assert cp(2 * 10 ** 7, 3200, 1e-4, max_parts=1000) == 20_000  # the cap on parts
    assert math.ceil(10 ** 7 / cp(10 ** 7, 10 ** 5, 2.3e-3)) <= MAX_PARTS
    assert cp(5, 64, 1.0) == 1


def _tally_by_pandas(output):
    """The closing tally as the whole table in pandas says it (the reference)."""
    df = read_results(output) if output.is_dir() else pd.read_parquet(output)
    bad = df[df["status"].astype(str) != "ok"]
    failures = [{"point": int(r.point), "system": str(r.system), "rpm": float(r.rpm),
                 "status": str(r.status), "message": str(r.message)} for r in bad.head(5).itertuples()]
    return len(df), len(bad), int((~df["settled"].astype(bool)).sum()), failures


@pytest.mark.parametrize("layout", ["file", "dataset"])
def test_streamed_tally_equals_the_whole_table(tmp_path, layout):
    """Issue 17: the closing tally, streamed file by file and batch by batch in pyarrow,
    counts what the whole table in pandas counts: rows, failed (a missing status too),
    unsettled, and the first five failures in grid order, across parts."""
    import pyarrow as pa

    from dytem_fast.storage.merge import _tally

    rng = np.random.default_rng(17)
    n = 3000
    status = rng.choice(["ok", "ok", "ok", "max_steps", "diverged"], n).astype(object)
    status[[5, 2500]] = None
    cats = pa.array(status).dictionary_encode()
    table = pa.table({"point": np.arange(n, dtype=np.int64),
                      "system": pa.array(["C"] * n).dictionary_encode(),
                      "rpm": rng.uniform(4000, 16000, n),
                      "status": cats,
                      "message": [f"m{i}" if s not in ("ok", None) else "" for i, s in enumerate(status)],
                      "settled": rng.random(n) > 0.3})
    if layout == "file":
        out = tmp_path / "t.parquet"
        pq.write_table(table, out, row_group_size=700)
    else:
        out = tmp_path / "t"
        out.mkdir()
        for k, lo in enumerate(range(0, n, 1100)):
            pq.write_table(table.slice(lo, 1100), out / f"part-{k:06d}-x.parquet", row_group_size=400)
    got = _tally(out)
    assert got == _tally_by_pandas(out)
    assert got[1] > 5 and got[3][0]["point"] == min(i for i, s in enumerate(status) if s != "ok")


def test_part_rows_in_the_manifest_equal_the_footers(tiny):
    """The manifest's row count of a grid's part is its chunk's points (not read from the
    part's footer on the client's loop, issue 17): what every footer says, the last
    (short) chunk included."""
    s = run_sweep(tiny, chunk_points=7, threads=1, layout="dataset")
    entries = json.loads((s.path / "_manifest.json").read_text())["parts"]
    assert len(entries) == s.chunks == 4
    for name, e in entries.items():
        assert e["rows"] == pq.ParquetFile(s.path / name).metadata.num_rows
    assert sorted(e["rows"] for e in entries.values()) == [3, 7, 7, 7]
