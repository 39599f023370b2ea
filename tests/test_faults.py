"""Fault injection: damaged parts, manifests and finished outputs never give a silently
wrong table.

Every case starts from the files of a real run of a small sweep (10 points, 5 parts),
damages them (a random bit flipped, the file cut at a random length, a file deleted or
replaced), then resumes. The outcome must be the table of a clean run, bit for bit (the
damage was found and the rows recomputed, or it did not touch the data), or a
ValidationError (a one-line error of the CLI). The reference is a clean run of the same
sweep made once, and :func:`dytem_fast.store.verify` is checked against it: whenever it
finds nothing wrong, the file reads as the clean table.
"""

from __future__ import annotations

import json
import random
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from dytem_fast import store
from dytem_fast.config import load_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.results import META_KEY, read_results, to_table, write_atomic
from dytem_fast.storage.layout import COMMON
from dytem_fast.storage.parts import _read_checked
from dytem_fast.store import run_sweep

SMALL = textwrap.dedent("""
    title = "small"
    output = "small.parquet"
    rpm = {{ start = 8000, stop = 12500, num = 10 }}
    [settings]
    settle_cycles = 2
    record_cycles = 2
    points_per_cycle = 10
    [[case]]
    name = "C"
    system = "ozguven1991-C"
""")
CHUNK = 2  # 10 points: 5 parts


def same_table(a: pd.DataFrame, b: pd.DataFrame) -> None:
    """Same columns, dtypes and values, bit for bit."""
    a, b = a.reset_index(drop=True), b.reset_index(drop=True)
    assert list(a.columns) == list(b.columns)
    assert a.dtypes.astype(str).tolist() == b.dtypes.astype(str).tolist()
    for col in a.columns:
        x, y = a[col].to_numpy(), b[col].to_numpy()
        if x.dtype.kind in "fiub":
            assert x.tobytes() == y.tobytes(), col
        else:
            assert [str(v) for v in x] == [str(v) for v in y], col


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """A clean run: the sweep file, its spec, the finished file, a finished dataset
    (its folder is the staging folder of an interrupted run renamed) and the table."""
    root = tmp_path_factory.mktemp("faults")
    sweep = root / "small.toml"
    sweep.write_text(SMALL.format())
    spec = load_sweep(sweep)
    run_sweep(spec, root / "clean.parquet", chunk_points=CHUNK, threads=1)
    run_sweep(spec, root / "clean_ds.parquet", chunk_points=CHUNK, threads=1, layout="dataset")
    clean = read_results(root / "clean.parquet")
    same_table(read_results(root / "clean_ds.parquet"), clean)
    return {"root": root, "spec": spec, "file": root / "clean.parquet",
            "dataset": root / "clean_ds.parquet", "clean": clean}


def staged(base, folder: Path) -> Path:
    """An interrupted run's staging folder in ``folder`` (all parts done), from the clean
    dataset; returns the output path it belongs to."""
    out = folder / "out.parquet"
    staging = store.staging_dir(out)
    shutil.copytree(base["dataset"], staging)
    m = json.loads((staging / store.MANIFEST).read_text())
    m.pop("complete")
    (staging / store.MANIFEST).write_text(json.dumps(m))
    return out


def flip_bit(path: Path, rng: random.Random) -> None:
    data = bytearray(path.read_bytes())
    i = rng.randrange(len(data))
    data[i] ^= 1 << rng.randrange(8)
    path.write_bytes(bytes(data))


def truncate(path: Path, rng: random.Random) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: rng.randrange(len(data))])


def damage(path: Path, rng: random.Random) -> str:
    how = rng.choice(["flip", "flip", "flip", "truncate"])
    (flip_bit if how == "flip" else truncate)(path, rng)
    return how


def outcome(base, out: Path, *, layout: str) -> str:
    """Resume into ``out``: 'ok' (the table equals the clean one) or 'error' (a
    ValidationError); anything else fails the test."""
    notes = []
    try:
        run_sweep(base["spec"], out, resume=True, threads=1, layout=layout, notify=notes.append)
    except ValidationError as exc:
        assert "\n" not in str(exc)
        return "error"
    same_table(read_results(out), base["clean"])
    assert store.verify(out) == []
    return "ok"


CASES = 102  # per kind (3 seeds of 34); three kinds: 306 cases, about a minute on 2 cores


@pytest.mark.parametrize("seed", range(3))
def test_damaged_staged_parts_and_manifest(base, tmp_path, seed):
    """A bit flipped or a cut in a staged part or the manifest: the part is recomputed
    (or the manifest rebuilt) and the final table is the clean one, or a one-line error."""
    rng = random.Random(1000 + seed)
    results = {"ok": 0, "error": 0}
    for case in range(CASES // 3):
        folder = tmp_path / f"c{case}"
        folder.mkdir()
        out = staged(base, folder)
        staging = store.staging_dir(out)
        files = sorted(staging.glob("part-*.parquet")) + [staging / store.MANIFEST]
        victims = rng.sample(files, rng.choice([1, 1, 2]))
        for v in victims:
            damage(v, rng)
        results[outcome(base, out, layout="file")] += 1
        shutil.rmtree(folder)
    print("staged parts and manifest:", results)
    assert results["ok"] >= CASES // 3 * 0.8, results  # most damage is repaired, not refused


@pytest.mark.parametrize("seed", range(3))
def test_damaged_finished_file(base, tmp_path, seed):
    """A bit flipped or a cut in a finished file: verify finds it or it changed nothing;
    a resume repairs it from the rows that still match their part checksums."""
    rng = random.Random(2000 + seed)
    results = {"ok": 0, "error": 0}
    for case in range(CASES // 3):
        folder = tmp_path / f"c{case}"
        folder.mkdir()
        out = folder / "out.parquet"
        shutil.copy(base["file"], out)
        damage(out, rng)
        try:
            problems = store.verify(out)
        except ValidationError:
            problems = ["unreadable"]
        if not problems:  # the flip hit bytes that hold no data: the table is unchanged
            same_table(read_results(out), base["clean"])
        results[outcome(base, out, layout="file")] += 1
        shutil.rmtree(folder)
    print("finished file:", results)
    # a cut file has lost its footer (and with it the proof that it is ours): refused
    assert results["ok"] >= CASES // 3 * 0.5, results


@pytest.mark.parametrize("seed", range(3))
def test_damaged_finished_dataset(base, tmp_path, seed):
    """A part of a finished dataset flipped, cut or deleted, or its manifest damaged: a
    resume repairs the dataset."""
    rng = random.Random(3000 + seed)
    results = {"ok": 0, "error": 0}
    for case in range(CASES // 3):
        folder = tmp_path / f"c{case}"
        folder.mkdir()
        out = folder / "out.parquet"
        shutil.copytree(base["dataset"], out)
        files = sorted(out.glob("part-*.parquet")) + [out / store.MANIFEST]
        victim = rng.choice(files)
        if rng.random() < 0.2:
            victim.unlink()
        else:
            damage(victim, rng)
        assert store.verify(out) or victim.name == store.MANIFEST  # a JSON flip can be a no-op
        results[outcome(base, out, layout="dataset")] += 1
        shutil.rmtree(folder)
    print("finished dataset:", results)
    assert results["ok"] >= CASES // 3 * 0.8, results


# ------------------------------------------------------------- the cases
def _rewrite_part(path: Path, change) -> None:
    """Rewrite a part with a changed column, its dytem_fast metadata kept as it was."""
    table = pq.read_table(path)
    meta = table.schema.metadata
    df = table.to_pandas()
    change(df)
    new = to_table(df).replace_schema_metadata(meta)
    write_atomic(new, path)


@pytest.mark.parametrize("change", [
    lambda df: df.__setitem__("df_pinion", -df["df_pinion"]),            # a sign bit
    lambda df: df.__setitem__("df_pinion", df["df_pinion"] * 1.01),      # x 1.01, metadata kept
    lambda df: df.__setitem__("max_mesh_force", df["max_mesh_force"] + 1),
    lambda df: df.__setitem__("rpm", df["rpm"][::-1].to_numpy()),
])
def test_a_changed_part_with_its_metadata_kept_is_recomputed(base, tmp_path, change):
    out = staged(base, tmp_path)
    part = sorted(store.staging_dir(out).glob("part-*.parquet"))[2]
    _rewrite_part(part, change)
    notes = []
    s = run_sweep(base["spec"], out, resume=True, threads=1, notify=notes.append)
    assert s.computed == 1 and s.skipped == 4
    assert any(part.name in n and "recomputed" in n for n in notes), notes
    same_table(read_results(out), base["clean"])


def test_a_part_whose_point_column_is_flipped_is_recomputed(base, tmp_path):
    out = staged(base, tmp_path)
    part = sorted(store.staging_dir(out).glob("part-*.parquet"))[1]
    table = pq.read_table(part)
    # a part that verifies by its own checksum but holds other rows (copied from chunk 1
    # to 3 with the name changed) is not trusted either
    other = store.staging_dir(out) / sorted(p.name for p in store.staging_dir(out).glob("part-*"))[3]
    other.write_bytes(part.read_bytes())
    s = run_sweep(base["spec"], out, resume=True, threads=1)
    assert s.computed == 1
    same_table(read_results(out), base["clean"])
    assert table.num_rows == CHUNK


@pytest.mark.parametrize("value", ["ten", 0, [2], -5, 2.0, True, None])
def test_a_bad_manifest_is_rebuilt_and_keeps_the_good_parts(base, tmp_path, value):
    out = staged(base, tmp_path)
    mpath = store.staging_dir(out) / store.MANIFEST
    m = json.loads(mpath.read_text())
    m["chunk_points"] = value
    mpath.write_text(json.dumps(m))
    notes = []
    s = run_sweep(base["spec"], out, resume=True, threads=1, notify=notes.append)
    assert (s.computed, s.skipped) == (0, 5), "the good parts were thrown away"
    assert any("_manifest.json" in n and "chunk_points" in n for n in notes), notes
    same_table(read_results(out), base["clean"])


def test_validate_manifest_names_the_key(base):
    m = json.loads((base["dataset"] / store.MANIFEST).read_text())
    plan = store.validate_manifest(m)
    assert (plan.points, plan.chunk_points, plan.chunks) == (10, CHUNK, 5)
    for key, value, word in (("chunk_points", "ten", "chunk_points"), ("points", -1, "points"),
                             ("format", 99, "format"), ("chunks", 4, "chunks"),
                             ("run_key", "x", "run_key"), ("surprise", 1, "unknown key")):
        with pytest.raises(store.Damaged, match=word):
            store.validate_manifest({**m, key: value})
    bad_parts = {**m, "parts": {k: {**v, "sha256": "zz"} for k, v in m["parts"].items()}}
    with pytest.raises(store.Damaged, match="parts"):
        store.validate_manifest(bad_parts)


def test_resume_of_a_finished_file_with_a_flipped_value_repairs_it(base, tmp_path):
    out = tmp_path / "out.parquet"
    table = pq.read_table(base["file"])
    df = table.to_pandas()
    df.loc[7, "df_pinion"] = -df.loc[7, "df_pinion"]
    write_atomic(to_table(df).replace_schema_metadata(table.schema.metadata), out)
    problems = store.verify(out)
    assert problems and "df_pinion" in problems[0]
    notes = []
    s = run_sweep(base["spec"], out, resume=True, threads=1, notify=notes.append)
    assert s.computed == 1 and s.skipped == 4  # only the chunk of row 7
    assert notes and "repairing" in notes[0]
    same_table(read_results(out), base["clean"])


def test_a_dataset_missing_a_part_is_not_complete(base, tmp_path):
    out = tmp_path / "out.parquet"
    shutil.copytree(base["dataset"], out)
    gone = sorted(out.glob("part-*.parquet"))[3]
    gone.unlink()
    assert any(gone.name in p and "missing" in p for p in store.verify(out))
    s = run_sweep(base["spec"], out, resume=True, threads=1)  # the layout it was written in
    assert s.points == 10 and s.computed == 1 and out.is_dir()
    same_table(read_results(out), base["clean"])


def test_a_truncated_dataset_part_is_recomputed(base, tmp_path):
    out = tmp_path / "out.parquet"
    shutil.copytree(base["dataset"], out)
    part = sorted(out.glob("part-*.parquet"))[0]
    part.write_bytes(part.read_bytes()[:100])
    s = run_sweep(base["spec"], out, resume=True, threads=1, layout="dataset")
    assert s.computed == 1
    same_table(read_results(out), base["clean"])


def test_verify_reports_a_damaged_statistic(base, tmp_path):
    """Parquet min/max statistics that disagree with the data (readers skip row groups
    by them) are found, though the data themselves are intact."""
    out = tmp_path / "out.parquet"
    table = pq.read_table(base["file"])
    meta = table.schema.metadata
    # write the same data with a forged statistic: the data checksum still matches
    import pyarrow as pa

    pq.write_table(table, out)
    data = bytearray(out.read_bytes())
    md = pq.read_metadata(out)
    col = [md.row_group(0).column(j) for j in range(md.num_columns)
           if md.row_group(0).column(j).path_in_schema == "rpm"][0]
    lo = np.float64(col.statistics.min).tobytes()
    at = data.rfind(lo)  # the footer's copy of the minimum
    assert at > 0
    data[at: at + 8] = np.float64(col.statistics.min - 1000).tobytes()
    out.write_bytes(bytes(data))
    assert pa.Table.equals(pq.read_table(out).replace_schema_metadata(meta), table)
    problems = store.verify(out)
    assert any("statistics of column rpm" in p for p in problems), problems


def test_verify_of_a_clean_output(base):
    assert store.verify(base["file"]) == [] and store.verify(base["dataset"]) == []
    meta = json.loads(pq.read_schema(base["file"]).metadata[META_KEY])
    assert len(meta["part_sha256"]) == 5 and meta["data_sha256"]


def test_a_manifest_whose_content_hash_is_damaged_is_rebuilt(base, tmp_path):
    """Not "the sweep changed": every part, verified, says it is this sweep's."""
    out = staged(base, tmp_path)
    mpath = store.staging_dir(out) / store.MANIFEST
    m = json.loads(mpath.read_text())
    m["content_hash"] = m["content_hash"][:-1] + ("0" if m["content_hash"][-1] != "0" else "1")
    mpath.write_text(json.dumps(m))
    notes = []
    s = run_sweep(base["spec"], out, resume=True, threads=1, notify=notes.append)
    assert (s.computed, s.skipped) == (0, 5) and len(notes) == 1 and "content_hash" in notes[0]
    same_table(read_results(out), base["clean"])


def test_reading_a_damaged_file_is_an_error_not_a_wrong_value(base, tmp_path):
    """`dytem peaks` / `plot` / read_results check the data checksum first."""
    from typer.testing import CliRunner

    from dytem_fast.cli import app

    out = tmp_path / "out.parquet"
    table = pq.read_table(base["file"])
    df = table.to_pandas()
    df.loc[3, "df_pinion"] *= 1.01
    write_atomic(to_table(df).replace_schema_metadata(table.schema.metadata), out)
    with pytest.raises(ValidationError, match="checksum"):
        read_results(out)
    assert read_results(out, verify=False).loc[3, "df_pinion"] == df.loc[3, "df_pinion"]
    res = CliRunner().invoke(app, ["peaks", str(out)])
    assert res.exit_code == 2 and res.stderr.startswith("error: results") and "Traceback" not in res.output
    assert len(res.stderr.splitlines()) == 1


# ------------------------------------------- issue 17: metadata once, streamed merge
def test_a_part_whose_columns_differ_from_the_common_metadata_is_recomputed(base, tmp_path):
    """A part carries only its identity and checksums; its column types are those of
    _common_metadata. A part rewritten with another type (its own checksums and the
    manifest's made to match) is still caught, by the common schema, and recomputed."""
    import pyarrow as pa

    from dytem_fast.results import COLUMN_DIGESTS_KEY, DIGEST_KEY, META_DIGEST_KEY, with_metadata

    out = staged(base, tmp_path)
    staging = store.staging_dir(out)
    part = sorted(staging.glob("part-*.parquet"))[2]
    table = pq.read_table(part)
    meta = json.loads(table.schema.metadata[META_KEY])
    ident = {k: v for k, v in meta.items() if k not in (DIGEST_KEY, COLUMN_DIGESTS_KEY, META_DIGEST_KEY)}
    i = table.schema.get_field_index("df_pinion")
    forged = table.set_column(i, "df_pinion", table.column(i).cast(pa.float32()))
    write_atomic(with_metadata(forged.replace_schema_metadata(None), ident), part)
    _read_checked(part)  # its own checksums pass
    m = json.loads((staging / store.MANIFEST).read_text())
    m["parts"][part.name] = store._entry(part, CHUNK)  # and the manifest's
    (staging / store.MANIFEST).write_text(json.dumps(m))
    notes = []
    s = run_sweep(base["spec"], out, resume=True, threads=1, notify=notes.append)
    assert (s.computed, s.skipped) == (1, 4)
    assert any(part.name in n and "_common_metadata" in n and "df_pinion" in n for n in notes), notes
    same_table(read_results(out), base["clean"])


def test_a_truncated_staged_part_is_recomputed(base, tmp_path):
    out = staged(base, tmp_path)
    part = sorted(store.staging_dir(out).glob("part-*.parquet"))[3]
    part.write_bytes(part.read_bytes()[: len(part.read_bytes()) // 2])
    s = run_sweep(base["spec"], out, resume=True, threads=1)
    assert (s.computed, s.skipped) == (1, 4)
    same_table(read_results(out), base["clean"])


def test_a_damaged_common_metadata_of_a_dataset_is_found_and_repaired(base, tmp_path):
    out = tmp_path / "out.parquet"
    shutil.copytree(base["dataset"], out)
    common = out / COMMON
    data = bytearray(common.read_bytes())
    data[len(data) // 2] ^= 0x10
    common.write_bytes(bytes(data))
    problems = store.verify(out)
    assert any("_common_metadata" in p for p in problems), problems
    s = run_sweep(base["spec"], out, resume=True, threads=1)
    assert s.computed == 0 and out.is_dir() and store.verify(out) == []
    same_table(read_results(out), base["clean"])


def test_a_crash_during_the_merge_leaves_the_parts_and_no_output(base, tmp_path, monkeypatch):
    """The merge streams the parts into a temporary file: a crash (here Ctrl-C) in the
    middle of it leaves no output, no half file, and every part; a resume merges them."""
    out = staged(base, tmp_path)
    staging = store.staging_dir(out)
    before = {p.name: p.read_bytes() for p in staging.glob("part-*.parquet")}
    real = pq.ParquetWriter.write_table

    def crash(self, *a, **k):
        real(self, *a, **k)
        raise KeyboardInterrupt

    monkeypatch.setattr(pq.ParquetWriter, "write_table", crash)
    with pytest.raises(KeyboardInterrupt):
        run_sweep(base["spec"], out, resume=True, threads=1)
    monkeypatch.undo()
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [staging.name]  # no temporary beside it
    assert {p.name: p.read_bytes() for p in staging.glob("part-*.parquet")} == before
    s = run_sweep(base["spec"], out, resume=True, threads=1)
    assert (s.computed, s.skipped) == (0, 5)
    same_table(read_results(out), base["clean"])


def test_a_staged_run_of_store_format_2_is_refused_naming_the_folder_and_the_rule(base, tmp_path):
    out = staged(base, tmp_path)
    staging = store.staging_dir(out)
    mpath = staging / store.MANIFEST
    m = json.loads(mpath.read_text())
    mpath.write_text(json.dumps({**m, "format": 2}))
    with pytest.raises(ValidationError, match="store format 2") as err:
        run_sweep(base["spec"], out, resume=True, threads=1)
    assert err.value.key == "resume" and str(staging) in str(err.value)
    assert len(list(staging.glob("part-*.parquet"))) == 5  # nothing lost
    mpath.unlink()  # without a manifest: the parts say which format they are
    for p in staging.glob("part-*.parquet"):
        table = pq.read_table(p)
        meta = json.loads(table.schema.metadata[META_KEY])
        meta.pop("store_format")
        from dytem_fast.results import with_metadata

        write_atomic(with_metadata(table.replace_schema_metadata(None),
                                   {k: v for k, v in meta.items() if not k.endswith("sha256")}), p)
    with pytest.raises(ValidationError, match="store format 2"):
        run_sweep(base["spec"], out, resume=True, threads=1)


@pytest.mark.parametrize("seed", range(2))
def test_bits_flipped_in_the_common_metadata_of_a_dataset(base, tmp_path, seed):
    """Wherever the flip lands in _common_metadata, verify finds it and a resume repairs
    the dataset from its parts (none recomputed)."""
    rng = random.Random(4000 + seed)
    for case in range(8):
        out = tmp_path / f"c{case}" / "out.parquet"
        shutil.copytree(base["dataset"], out)
        flip_bit(out / COMMON, rng)
        assert any("_common_metadata" in p for p in store.verify(out))
        s = run_sweep(base["spec"], out, resume=True, threads=1)
        assert s.computed == 0 and store.verify(out) == []
        same_table(read_results(out), base["clean"])


def test_reading_a_dataset_with_a_damaged_common_metadata_is_an_error(base, tmp_path):
    out = tmp_path / "out.parquet"
    shutil.copytree(base["dataset"], out)
    flip_bit(out / COMMON, random.Random(5))
    with pytest.raises(ValidationError, match="_common_metadata"):
        read_results(out)
