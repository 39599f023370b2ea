"""The parts of a sweep: what identifies a sweep (its content hash), the schema and run
metadata written once (``_common_metadata``), and the checks every part passes before
it is kept or merged (:func:`check_part`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from ..backends.jobs import GridJob, job_of, part_frame, points_match
from .layout import COMMON, Damaged, MANIFEST, Plan


def grid_of(spec):
    """The flattened grid of a sweep spec (validates everything)."""
    return job_of(spec)[0]


def hashed_settings(settings) -> dict:
    """The settings that enter the content hash: all of them, less the Poincare settings
    (issue 12) where they are at their defaults (off), so that the hashes of sweeps from
    before them, which cannot ask for Poincare samples, do not change."""
    d = dataclasses.asdict(settings)
    for key, default in (("poincare", 0), ("max_period", 8)):
        if d.get(key) == default:
            d.pop(key)
    return d


def content_hash(text: str, grid) -> str:
    """sha256 over the sweep text, the version, the settings and every kernel input.

    A grid of :func:`~dytem_fast.sweeper.build_grid` (a LazyGrid) is hashed by its spec,
    without building its variants (issue 17): every case's own kernel inputs (its
    system, mesh table, model and method: ``LazyGrid.case_digest``), the varied
    parameters and their values (as given and in SI), the speeds and the label columns;
    every variant's inputs are a function of these and of the version. A Grid built
    whole is hashed by its arrays (the hash before issue 17)."""
    from .. import __version__

    h = hashlib.sha256()
    if hasattr(grid, "case_digest"):
        h.update(f"dytem_fast-store-3-spec\0{__version__}\0".encode())
        h.update(text.encode())
        h.update(json.dumps(hashed_settings(grid.settings), sort_keys=True, default=str).encode())
        for name in grid.names:
            h.update(f"case\0{name}\0{grid.case_digest(name)}\0".encode())
        for names_, vals in grid.groups:
            si = [[grid.si_values({n: v[j]})[n] for j, n in enumerate(names_)] for v in vals]
            h.update(repr((names_, vals, si)).encode())
        h.update(f"rpm{grid.rpm.shape}".encode())
        h.update(np.ascontiguousarray(grid.rpm).tobytes())
        h.update(",".join(grid.label_names()).encode())
        return h.hexdigest()
    import pandas as pd

    # the salt of store format 2, kept: the hash names the sweep, not the file layout
    h.update(f"dytem_fast-store-2\0{__version__}\0".encode())
    h.update(text.encode())
    h.update(json.dumps(hashed_settings(grid.settings), sort_keys=True, default=str).encode())
    for arr in (grid.variant, grid.fmesh, grid.vparams, grid.vy0s, grid.vtable_id, grid.vw0,
                grid.vstatic, grid.vomega, *grid.tables):
        a = np.ascontiguousarray(np.asarray(arr))
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    h.update(",".join(map(str, grid.labels.columns)).encode())
    h.update(pd.util.hash_pandas_object(grid.labels, index=False).to_numpy().tobytes())
    return h.hexdigest()


def chunk_frame(grid, rows: np.ndarray, red: np.ndarray, status: np.ndarray, categories: dict):
    """The result rows of one chunk, typed exactly as results_frame of the whole grid,
    with a leading ``point`` column (grid row number)."""
    return part_frame(grid.chunk(rows), rows, red, status, categories)


def common_table(grid, categories: dict, meta: dict, job=None):
    """The 0-row table of ``_common_metadata``: the parts' schema with pandas' column
    types (from a chunk of no rows of ``job``, by default a time-marching grid: the same
    code types every part) and ``meta``, the run's metadata (units, sweep text,
    settings, provenance...)."""
    import pyarrow as pa

    from ..results import _metadata, with_metadata
    from ..sweeper import LIST_COLUMNS

    df = (job or GridJob()).empty_frame(grid, categories)
    plain = df.copy(deep=False)
    plain.attrs = {}
    table = pa.Table.from_pandas(plain, preserve_index=False)
    # list columns (the Poincare samples, issue 12) of no rows are typed null by pyarrow;
    # the parts' type is list<double>
    for i, field in enumerate(table.schema):
        if field.name in LIST_COLUMNS and pa.types.is_null(field.type):
            table = table.set_column(i, pa.field(field.name, pa.list_(pa.float64())),
                                     pa.array([], pa.list_(pa.float64())))
    return with_metadata(table, _metadata(df, meta.pop("sweep"), meta.pop("settings"), meta))


def _categories(grid) -> dict:
    """Categories of the label columns as results_frame gives them for the whole grid,
    so that every part has the same schema (of a lazy grid: without its labels)."""
    if hasattr(grid, "label_categories"):
        return grid.label_categories()
    return {col: grid.labels[col].astype("category").cat.categories
            for col in ("system", "model", "method")}


def file_sha256(path: Path) -> tuple[str, int]:
    """(SHA-256 hex, size in bytes) of a file's bytes."""
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)
            size += len(block)
    return h.hexdigest(), size


def _read_checked(path: Path, entry: dict | None = None):
    """(table, metadata) of a Parquet file whose data matches its own checksum (and its
    bytes the manifest's ``entry`` where one is given); raises :class:`Damaged` naming
    what is wrong."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..results import COLUMN_DIGESTS_KEY, DIGEST_KEY, META_DIGEST_KEY, META_KEY, meta_digest, table_digest

    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise Damaged("is missing") from None
    if entry is not None:
        if len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
            raise Damaged("its bytes differ from the checksum in _manifest.json")
    try:
        table = pq.read_table(pa.BufferReader(data))
        meta = json.loads(table.schema.metadata[META_KEY])
        if not isinstance(meta, dict):
            raise TypeError("metadata is not a JSON object")
    except Exception as exc:  # any damage: pyarrow, JSON, a missing key
        raise Damaged(f"is not a readable dytem_fast Parquet file ({type(exc).__name__})") from None
    expected = meta.get(DIGEST_KEY)
    if not isinstance(expected, str):
        raise Damaged("has no data checksum (written by dytem_fast < 0.2?)")
    if meta.get(META_DIGEST_KEY) != meta_digest(meta):
        raise Damaged("its dytem_fast metadata differ from their checksum")
    digest, columns = table_digest(table)
    if digest != expected:
        want = meta.get(COLUMN_DIGESTS_KEY) if isinstance(meta.get(COLUMN_DIGESTS_KEY), dict) else {}
        bad = [c for c, d in columns.items() if want.get(c) != d] or ["?"]
        raise Damaged(f"its data differ from its checksum (column{'s' if len(bad) > 1 else ''} "
                      f"{', '.join(bad[:4])})")
    return table, meta


def check_part(path: Path, plan: Plan, i: int, entry: dict | None = None, schema=None):
    """The table of part ``i`` if it passes every check, else raise :class:`Damaged`:
    its bytes match the manifest's checksum (where the manifest has one), its data its
    own checksum, its metadata this plan (run key, chunk), its columns the ``schema``
    of _common_metadata (where given: store format 3) and its rows the chunk's grid
    rows."""
    table, meta = _read_checked(path, entry)
    if meta.get("run_key") != plan.key or meta.get("chunk") != i:
        raise Damaged("belongs to another run or chunk")
    if schema is not None and not table.schema.equals(schema, check_metadata=False):
        theirs = dict(zip(table.schema.names, table.schema.types))
        bad = [n for n, t in zip(schema.names, schema.types) if theirs.get(n) != t] or \
            sorted(set(theirs) - set(schema.names)) or ["?"]
        raise Damaged(f"its columns differ from {COMMON} (column {bad[0]})")
    rows = plan.rows(i)
    if "point" not in table.column_names or \
            not points_match(table.column("point").to_numpy(), rows, plan.kind):
        raise Damaged(f"does not hold grid rows {rows[0] if rows.size else 0}-"
                      f"{rows[-1] if rows.size else 0}")
    return table


def part_ok(path: Path, plan: Plan, i: int, entry: dict | None = None) -> bool:
    """Whether part ``i`` passes :func:`check_part`."""
    try:
        check_part(path, plan, i, entry)
    except Damaged:
        return False
    return True


# ----------------------------------------------------------------- the manifest
def _entry(path: Path, rows: int) -> dict:
    sha, size = file_sha256(path)
    return {"sha256": sha, "bytes": size, "rows": int(rows)}


def write_common(staging: Path, table) -> dict:
    """Write ``_common_metadata`` (atomically); returns its manifest entry."""
    from ..results import write_atomic

    path = write_atomic(table, staging / COMMON)
    sha, size = file_sha256(path)
    return {"sha256": sha, "bytes": size}


def read_common(folder: Path, entry: dict | None):
    """(schema, run metadata) of a folder's ``_common_metadata``, checked against the
    manifest's ``entry`` and its own metadata checksum; raises :class:`Damaged`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..results import META_KEY

    path = folder / COMMON
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise Damaged(f"{COMMON} is missing") from None
    if entry is None or len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise Damaged(f"{COMMON}: its bytes differ from the checksum in {MANIFEST}")
    try:
        schema = pq.read_schema(pa.BufferReader(data))
        meta = json.loads(schema.metadata[META_KEY])
    except Exception as exc:
        raise Damaged(f"{COMMON} is not a readable dytem_fast Parquet file ({type(exc).__name__})") from None
    if not isinstance(meta, dict) or not _meta_intact(meta) or "meta_sha256" not in meta:
        raise Damaged(f"{COMMON}: its dytem_fast metadata differ from their checksum")
    return schema, meta


def _part_rows(data: bytes) -> int:
    """Rows of a part's Parquet bytes (from its footer)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    return int(pq.ParquetFile(pa.BufferReader(data)).metadata.num_rows)


def _meta_intact(meta: dict) -> bool:
    from ..results import META_DIGEST_KEY, meta_digest

    return META_DIGEST_KEY not in meta or meta[META_DIGEST_KEY] == meta_digest(meta)


def _systems_provenance(spec) -> dict:
    """Per case: the static mesh load W0 and, for a system file, its path and text."""
    out = {}
    sources = getattr(spec, "system_sources", {}) or {}
    for name, sys_ in spec.systems.items():
        entry = {"w0": float(sys_.static_load)}
        if name in sources:
            entry.update(sources[name])
        out[name] = entry
    return out
