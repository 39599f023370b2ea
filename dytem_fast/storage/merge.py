"""The end of a run and the repair of a finished output: the parts merged into one
file (streamed, one part in memory) or the staging folder renamed into a dataset, and
a damaged output cut back into the parts that still verify."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from pathlib import Path
from typing import Callable

import numpy as np

from ..backends.base import IncompleteSweep
from ..backends.jobs import GridJob, points_match
from ..config import MAX_POINTS
from ..errors import ValidationError
from .folders import _is_ours, _mark, _move_aside, _remove, _remove_ours, _remove_replaced, check_output
from .layout import Damaged, FORMAT, LOCK, MANIFEST, MARKER, MERGE_ROW_GROUP, Plan, _is_int, part_identity
from .manifest import _read_manifest, _write_json_atomic
from .parts import _entry, _meta_intact, check_part


# ------------------------------------------------------------------- the merge
def _final_meta(plan: Plan, layout: str, common_meta: dict, part_digests: list,
                joined: dict | None = None) -> dict:
    """The merged file's metadata: the run's (``common_meta``), its identity, the parts'
    data checksums and what ``joined`` adds (joined from the parts' metadata: a
    continuation's jump speeds and branch ends)."""
    from ..results import COLUMN_DIGESTS_KEY, DIGEST_KEY

    drop = ("chunk", DIGEST_KEY, COLUMN_DIGESTS_KEY, "meta_sha256")
    meta = {k: v for k, v in common_meta.items() if not k.startswith("_") and k not in drop}
    meta.update(joined or {})
    meta.update(content_hash=plan.content_hash, run_key=plan.key, chunks=plan.chunks,
                chunk_points=plan.chunk_points, points=plan.points, layout=layout,
                part_sha256=part_digests, store_format=FORMAT)
    return meta


def _part_table(staging: Path, plan: Plan, i: int, entries: dict, save: Callable, schema, *,
                full: bool):
    """Part ``i`` for the merge: every check of :func:`check_part` (``full``, the first
    pass), else its bytes against the manifest's checksum (the later passes: the same
    bytes). A part that fails is removed and the run stops with the --resume hint."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    name = plan.part_name(i)
    try:
        if full:
            return check_part(staging / name, plan, i, entries.get(name), schema)
        entry = entries.get(name)
        data = (staging / name).read_bytes()
        if entry is None or len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
            raise Damaged("its bytes differ from the checksum in _manifest.json")
        return pq.read_table(pa.BufferReader(data))
    except (Damaged, OSError) as exc:
        _remove(staging / name)
        entries.pop(name, None)
        save(True)
        why = exc if isinstance(exc, Damaged) else f"cannot be read ({exc})"
        raise IncompleteSweep(f"part {name} {why} at the merge; it was removed: rerun with "
                              "--resume to compute it") from None


def _merge(staging: Path, tmp: Path, plan: Plan, entries: dict, save: Callable, schema,
           common_meta: dict, job=None) -> None:
    """The parts merged into one Parquet file ``tmp``, streamed: one part in memory at a
    time beside the writer's row group. Three passes over the parts: (1) each checked in full and
    its null masks taken, (2) the values hashed (the data checksum of the merged table,
    :class:`~dytem_fast.results.StreamDigest`, equal to ``table_digest`` of it), (3) each
    written as a row group under the metadata that carries that checksum."""
    import pyarrow.parquet as pq

    from ..results import COLUMN_DIGESTS_KEY, DIGEST_KEY, META_DIGEST_KEY, META_KEY, StreamDigest, meta_digest

    pandas_meta = {k: v for k, v in (schema.metadata or {}).items() if k != META_KEY}
    plain = schema.remove_metadata().with_metadata(pandas_meta)
    stream = StreamDigest(plain)  # the rows of the parts (a continuation: rows per branch)
    digests, metas = [], []
    for i in range(plan.chunks):
        table = _part_table(staging, plan, i, entries, save, schema, full=True)
        metas.append(json.loads(table.schema.metadata[META_KEY]))
        digests.append(metas[-1][DIGEST_KEY])
        stream.masks(table)
        del table
    for i in range(plan.chunks):
        stream.values(_part_table(staging, plan, i, entries, save, schema, full=False))
    digest, columns = stream.result()
    joined = (job or GridJob()).joined_meta(metas)
    body = json.loads(json.dumps({**_final_meta(plan, "file", common_meta, digests, joined),
                                  DIGEST_KEY: digest, COLUMN_DIGESTS_KEY: columns}, default=str))
    body[META_DIGEST_KEY] = meta_digest(body)
    final = plain.with_metadata({**pandas_meta, META_KEY: json.dumps(body).encode()})
    import pyarrow as pa

    with open(tmp, "wb") as fh:
        with pq.ParquetWriter(fh, final) as writer:
            group, rows = [], 0

            def flush():
                writer.write_table(pa.concat_tables(group), row_group_size=max(1, rows))
                group.clear()

            for i in range(plan.chunks):  # parts gathered into row groups of MERGE_ROW_GROUP rows
                group.append(_part_table(staging, plan, i, entries, save, schema, full=False))
                rows += group[-1].num_rows
                if rows >= MERGE_ROW_GROUP:
                    flush()
                    rows = 0
            if group:
                flush()
        fh.flush()
        os.fsync(fh.fileno())


def _finalize(staging: Path, output: Path, plan: Plan, layout: str, entries: dict,
              save: Callable, force: bool, common: tuple, job=None) -> list[str]:
    """Move the complete set of parts to the output path: merged into one file, or the
    folder renamed. The previous output is replaced only once the new one is complete.
    Returns notes for the user (a staging folder that held foreign files)."""
    schema, common_meta = common
    check_output(output, force=force)  # again: the path may have changed while we ran
    notes = []
    if layout == "file":
        tmp = output.with_name(f".{output.name}.merge-{os.getpid()}.parquet.tmp")
        trash = None
        try:
            _merge(staging, tmp, plan, entries, save, schema, common_meta, job)
            trash = _move_aside(output) if output.is_dir() or output.is_symlink() else None
            os.replace(tmp, output)
        finally:
            _remove(tmp)
        _remove_replaced(trash, force)
        if not _remove_ours(staging):
            notes.append(f"{staging} holds files dytem_fast did not write; they were left there")
    else:
        for i in range(plan.chunks):  # each checked again right before it becomes the output
            _part_table(staging, plan, i, entries, save, schema, full=True)
        manifest = _read_manifest(staging) or {}
        _write_json_atomic({**manifest, "complete": True}, staging / MANIFEST)
        with contextlib.suppress(FileNotFoundError):
            (staging / LOCK).unlink()
        trash = _move_aside(output)
        os.rename(staging, output)
        _remove_replaced(trash, force)
    return notes


def _output_state(output: Path) -> dict | None:
    """The metadata of a finished output (file or dataset folder), or None. A dataset
    whose _common_metadata cannot be read is described by its manifest (the run it
    belongs to), so that a resume repairs it rather than starting over."""
    from ..results import read_metadata

    if not output.exists():
        return None
    try:
        meta = read_metadata(output)
        if not output.is_dir() or _meta_intact(meta):
            return meta
    except Exception:
        if not output.is_dir():
            return None
    raw = _read_manifest(output)
    if raw is None or raw.get("format") != FORMAT:
        return None
    return {k: raw[k] for k in ("content_hash", "chunks", "chunk_points", "points") if k in raw} | \
        {"store_format": FORMAT}


def _tally(output: Path) -> tuple[int, int, int, list]:
    """(rows, failed, unsettled, first failures) of a finished output, streamed: one file
    at a time (each opened and closed on its own: a dataset of every part kept its
    fragments' footers and its read-ahead buffers, +330 MB at the end of a run of 2500
    parts, about 1 GB at 1e7 rows in 8190 parts: issue 17), one record batch of a few
    columns at a time, counted by pyarrow (only a batch's failed rows, at most five,
    become a DataFrame)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    files = sorted(output.glob("*.parquet")) if output.is_dir() else [output]
    cols = ["point", "system", "rpm", "status", "message", "settled"]
    rows = failed = unsettled = 0
    failures: list = []
    for path in files:
        with pq.ParquetFile(path) as pf:
            for batch in pf.iter_batches(batch_size=MERGE_ROW_GROUP, columns=cols, use_threads=False):
                if not batch.num_rows:
                    continue
                rows += batch.num_rows
                # as the rows' strings: a missing status is not "ok"; a missing settled
                # flag is not settled
                bad = pc.fill_null(pc.not_equal(batch.column("status").cast(pa.string()), "ok"), True)
                n_bad = pc.sum(bad).as_py() or 0
                failed += n_bad
                unsettled += batch.num_rows - (pc.sum(pc.fill_null(batch.column("settled"), False)).as_py() or 0)
                if n_bad and len(failures) < 5:  # only a batch that has some
                    df = batch.filter(bad).slice(0, 5 - len(failures)).to_pandas()
                    failures += [{"point": int(r.point), "system": str(r.system), "rpm": float(r.rpm),
                                  "status": str(r.status), "message": str(r.message)}
                                 for r in df.itertuples()]
    return rows, failed, unsettled, failures


def _unpack(out: Path, staging: Path, prior: dict, n: int, chash: str, force: bool,
            kind: str = "grid") -> None:
    """Turn a damaged finished output back into a staging folder of the parts that still
    verify, so that the resume recomputes only the others. A dataset folder is the
    staging folder renamed; a file is cut into its chunks, each kept if its rows match
    the data checksum the merge recorded for that part."""
    import pyarrow.parquet as pq

    from ..results import META_KEY, with_metadata, write_atomic

    if out.is_dir():
        if not _is_ours(out) and not force:
            raise ValidationError("output", str(out), f"is a folder without the {MARKER} marker; "
                                  "it is not repaired (--force: replace it)")
        os.rename(out, staging)
        return
    staging.mkdir(parents=True, exist_ok=True)
    _mark(staging)
    cp, digests = prior.get("chunk_points"), prior.get("part_sha256")
    if not _is_int(cp) or not 1 <= cp <= MAX_POINTS or not isinstance(digests, list):
        return  # nothing to cut by: everything is recomputed
    plan = Plan(n, cp, chash, kind)
    if len(digests) != plan.chunks:
        return
    try:
        table = pq.read_table(out)
    except Exception:
        return
    from ..results import table_digest

    # the parts' checksums of store format 3 cover their data alone; those of format 2
    # also pandas' metadata, which its parts carried
    pandas_meta = None if prior.get("store_format") == FORMAT else \
        {k: v for k, v in (table.schema.metadata or {}).items() if k != META_KEY}
    identity = part_identity(plan)
    entries = {}
    try:
        points = table.column("point").to_numpy()
    except KeyError:
        return
    for i in range(plan.chunks):
        rows = plan.rows(i)
        if rows.size == 0:
            continue
        # the chunk's rows: those of its grid points (a row each, or one per branch)
        lo = int(np.searchsorted(points, rows[0], side="left"))
        hi = int(np.searchsorted(points, rows[-1], side="right"))
        sl = table.slice(int(lo), int(hi - lo)).replace_schema_metadata(pandas_meta)
        if table_digest(sl)[0] != digests[i] or \
                not points_match(sl.column("point").to_numpy(), rows, kind):
            continue
        path = staging / plan.part_name(i)
        write_atomic(with_metadata(sl.replace_schema_metadata(None), {**identity, "chunk": i}), path)
        entries[path.name] = _entry(path, sl.num_rows)
    _write_json_atomic({"format": FORMAT, "content_hash": chash, "run_key": plan.key, "points": n,
                        "chunk_points": cp, "chunks": plan.chunks, "parts": entries,
                        **({} if kind == "grid" else {"kind": kind})},
                       staging / MANIFEST)
