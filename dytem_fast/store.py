"""Chunked, resumable sweeps written as Parquet parts: the one entry point of ``dytem sweep``.

:func:`run_sweep` cuts the grid into *chunks* of consecutive grid rows, runs them on
local threads or on a Dask cluster (:mod:`dytem_fast.distributed`), and writes every
finished chunk at once as its own Parquet part, so that a crash, a killed worker or
Ctrl-C loses at most the chunks in flight, and ``resume=True`` computes only the
missing ones.

On-disk layout, for an output path ``results/x.parquet``:

* while running, the parts live in the staging folder ``results/x.parquet.parts/``::

      _manifest.json                       content hash, chunk size, chunk count, version,
                                           the checksum of every part and of _common_metadata
      _common_metadata                     the schema (pandas' column types) and the run's
                                           dytem_fast metadata, once (a Parquet file of 0 rows)
      part-000000-<key>.parquet            grid rows [0, chunk_points)
      part-000001-<key>.parquet            ...

  ``<key>`` (16 hex digits) is derived from the sweep's content hash and the chunk size,
  so a part name says which sweep and which rows it holds. Each part is written to a
  hidden temporary name and moved into place with ``os.replace``: a part under its final
  name is always complete. A part carries only what identifies it (store format 3):
  ``store_format``, ``content_hash``, ``run_key``, ``chunk``, ``chunks``,
  ``chunk_points``, ``points`` and its data checksums; the units, the sweep text, the
  settings, the provenance and the pandas column types are written once, in
  ``_common_metadata``, and every part's columns must match its schema. (Store format
  2, before issue 17, repeated all of it in every part: about 16 kB a part. Its
  finished outputs are read and verified as before; an interrupted run of it is not
  resumed by this version, which says so.)
* when every chunk is done, the result is moved to the output path: one Parquet file
  (``layout="file"``; the default up to :data:`SINGLE_FILE_MAX_POINTS` points, what
  ``dytem sweep`` always wrote) or the staging folder itself renamed to
  ``results/x.parquet/`` (``layout="dataset"``; the default above), a Parquet dataset
  that pandas, pyarrow, polars and DuckDB read as one table. Either way the rows carry a
  ``point`` column (int64, the grid row number) and are in grid order;
  :func:`dytem_fast.results.read_results` reads both.

The *content hash* covers the sweep file text, the package version, the run settings
and the flattened grid itself (every kernel input: parameters, initial states, mesh
tables, row labels), so a system file named by the sweep that changed also counts as a
changed sweep. A resume of a changed sweep is refused.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import re
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .backends.base import IncompleteSweep  # noqa: F401  (raised here; moved to backends.base)
from .backends.jobs import GridJob, encode_part, job_of, part_frame, points_match  # noqa: F401
from .config import MAX_POINTS, _check_grid_size  # grids above MAX_POINTS are refused
from .errors import ValidationError

FORMAT = 3  # 3: run metadata once in _common_metadata, parts carry only their identity
#: the store formats whose finished outputs are read and verified (2: every part carried
#: the run's metadata and pandas' column types)
READ_FORMATS = (2, 3)
#: how often the manifest is rewritten while parts arrive, s (and once at the end): a
#: part written since is found by its name and verified by its own checksum on resume
MANIFEST_SAVE_S = 1.0
#: rows of a row group of a merged file (the merge holds one row group and one part)
MERGE_ROW_GROUP = 65_536
MANIFEST = "_manifest.json"
COMMON = "_common_metadata"  # results.COMMON_METADATA (not imported: results imports pandas)
LOCK = "_lock"
#: the file that marks a staging or dataset folder as written by dytem_fast: only a
#: folder holding it is ever emptied or removed, and only of the names below
MARKER = "_dytem_fast"
MARKER_TEXT = "dytem_fast sweep folder: written by `dytem sweep`; removed by it when done\n"
_SHA = re.compile(r"[0-9a-f]{64}")
MANIFEST_KEYS = {"format", "content_hash", "run_key", "points", "chunk_points", "chunks", "parts",
                 "complete", "sweep_path", "title", "created", "common", "kind"}
#: the kinds of sweep (``kind`` in the manifest; absent: "grid")
KINDS = ("grid", "continuation")
#: the default layout is one file up to this many points, a dataset folder above
SINGLE_FILE_MAX_POINTS = 250_000
LAYOUTS = ("auto", "file", "dataset")


# ------------------------------------------------------------------------- types
@dataclass
class SweepSummary:
    """What :func:`run_sweep` did."""

    path: Path  # the output: a .parquet file or a dataset folder
    points: int  # rows of the final result (the grid size)
    failed: int  # rows whose status is not ok
    computed: int  # chunks computed by this call
    skipped: int  # chunks found complete on disk (resume)
    wall_s: float
    unsettled: int = 0
    chunks: int = 0
    layout: str = "file"
    content_hash: str = ""
    backend: str = "threads"
    failures: list = field(default_factory=list)  # up to 5 failed rows: dicts


@dataclass
class Estimate:
    """How long a grid is expected to take (cost model calibrated on a few timed points)."""

    points: int
    seconds: float  # for the points still to compute
    cores: int
    per_point_s: float  # mean single-core time of a point
    todo: int | None = None  # points still to compute (a resume); None: all of them
    memory_bytes: float = 0.0  # peak memory of the run, about
    cycles: int = 0  # mesh cycles per point (settle + record)

    def __str__(self) -> str:
        left = "" if self.todo is None or self.todo == self.points else \
            f" ({self.points - self.todo} already done, {self.todo} to compute)"
        per = f" of {self.cycles} mesh cycles" if self.cycles else ""
        mem = f", about {_size(self.memory_bytes)} of memory" if self.memory_bytes else ""
        return (f"{self.points} points{left}, about {_duration(self.seconds)} on {self.cores} "
                f"core{'s' if self.cores != 1 else ''} "
                f"({self.per_point_s * 1e3:.3g} ms per point{per} and core){mem}")


def _size(b: float) -> str:
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{b:.0f} B"


#: the work of one point of the paper's settings (100 + 20 cycles, 50 points a cycle):
#: the unit of the confirmation limit, so that 1000 points of 12 000 cycles ask as
#: 100 000 ordinary points do
REFERENCE_CYCLES, REFERENCE_PPC = 120, 50


def work_units(spec) -> float:
    """The grid's work in points of the paper's settings: points x cycles x the output
    density (above 50 points a cycle) x the fixed solver's substeps (above 8)."""
    st = settings_of(spec)
    per = (st.total_cycles / REFERENCE_CYCLES) * max(1.0, st.points_per_cycle / REFERENCE_PPC)
    if st.solver == "fixed":
        per *= max(1.0, st.substeps / 8)
    return spec.n_points * per


def memory_estimate(spec, threads: int) -> float:
    """Bytes a run needs, about: the flattened grid (0.5 kB a point), the results of the
    chunks in flight (0.4 kB a point, twice), the kernel's per-thread buffers."""
    st = settings_of(spec)
    n = spec.n_points
    per_thread = 6 * st.points_per_cycle * 8 + 64e3
    return n * 0.5e3 + 2 * default_chunk_points(n) * 0.4e3 + threads * per_thread + 200e6


class ConfirmationRequired(ValidationError):
    """A grid above the size limit was not confirmed."""


@dataclass(frozen=True)
class Plan:
    """How the grid is cut: chunk i holds grid rows [i*chunk_points, (i+1)*chunk_points)."""

    points: int
    chunk_points: int
    content_hash: str
    #: "grid": a row per grid point; "continuation": a row per branch at each point
    #: (:mod:`dytem_fast.backends.jobs`)
    kind: str = "grid"

    @property
    def chunks(self) -> int:
        return max(1, math.ceil(self.points / self.chunk_points))

    @property
    def key(self) -> str:
        raw = f"{self.content_hash}:{self.chunk_points}".encode()
        return hashlib.sha256(raw).hexdigest()[:16]

    def rows(self, i: int) -> np.ndarray:
        return np.arange(i * self.chunk_points, min((i + 1) * self.chunk_points, self.points),
                         dtype=np.int64)

    def part_name(self, i: int) -> str:
        return f"part-{i:06d}-{self.key}.parquet"


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.1f} days"


# ------------------------------------------------------------------ grid helpers
def settings_of(spec):
    from .kernel.pack import Settings

    return Settings(**spec.settings)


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
    """sha256 over the sweep text, the version, the settings and every kernel input."""
    import pandas as pd

    from . import __version__

    h = hashlib.sha256()
    # the salt of store format 2, kept: the hash names the sweep, not the file layout, so
    # that a finished output of format 2 is still recognised as this sweep's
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


def default_chunk_points(points: int) -> int:
    """About 256 chunks, each of 500 to 20000 points: a chunk runs for seconds to a
    minute on a worker, and a part is 0.1-5 MB."""
    return int(min(20_000, max(500, math.ceil(points / 256))))


#: seconds a Dask task should run (long enough that the client's and the scheduler's
#: cost per task, about a millisecond each, stays below 1 %; short enough that a lost
#: worker or the last wave costs little)
TASK_TARGET_S = 5.0
#: at most this many parts (a dataset of more files is slow to list and to query)
MAX_PARTS = 8192
#: single-core seconds of one point of REFERENCE_CYCLES mesh cycles (System C, 2.3 ms at
#: 50 + 10 cycles on the machine of issue 17): the task size where no estimate was timed
REFERENCE_POINT_S = 4.6e-3


def cluster_chunk_points(points: int, slots: int, point_s: float, *, threads_per_task: int = 1,
                         target_s: float = TASK_TARGET_S, max_parts: int = MAX_PARTS) -> int:
    """Points per chunk (one Dask task, one part) on a cluster of ``slots`` Dask threads,
    each task running on ``threads_per_task`` cores, a point taking ``point_s``
    single-core seconds: a task of about ``target_s``, but at least two tasks per slot
    (the last wave is then at most half the run), and never more than ``max_parts``
    parts. A rule of the cluster's size, not of the grid's shape."""
    by_time = target_s * max(1, threads_per_task) / max(point_s, 1e-9)
    by_slots = math.ceil(points / (2 * max(1, slots)))
    cp = max(1.0, min(by_time, by_slots), math.ceil(points / max_parts))
    return int(min(points, math.ceil(cp)))


# ----------------------------------------------------------------- the estimate
def _sample_indices(n: int, m: int) -> list[int]:
    return sorted(set(int(round(x)) for x in np.linspace(0, n - 1, min(n, m))))


def estimate(spec, *, cores: int, sample_points: int = 6, todo: int | None = None) -> Estimate:
    """Time a few points of a reduced grid (every system, a few speeds and values of
    each varied parameter) on one thread and extrapolate with ``Grid.cost``; builds no
    full grid, so it is quick for 10^6-point sweeps. ``todo``: the points still to
    compute (a resume), by default all."""
    from .sweeper import build_grid, run_grid

    n = spec.n_points
    per_key = 3
    while True:
        vary = {k: [v[i] for i in _sample_indices(len(v), per_key)] for k, v in spec.vary.items()}
        size = len(spec.systems) * min(5, spec.rpm.size) * int(np.prod([len(v) for v in vary.values()] or [1]))
        if size <= 600 or per_key == 1:
            break
        per_key -= 1
    rpm = spec.rpm[_sample_indices(spec.rpm.size, 5)]
    full = settings_of(spec)
    # the sample runs at most 20 + 4 cycles (points of 10^5 cycles would take the
    # estimate itself hours); the time scales with the cycles run
    sample = dataclasses.replace(full, settle_cycles=min(full.settle_cycles, 20),
                                 record_cycles=min(full.record_cycles, 4), max_steps=None)
    if sample.start == "shooting":  # timed by marching the same cycles: a rough proxy of
        sample = dataclasses.replace(sample, start="steady")  # a continued point (n + 3 periods)
    scale = full.total_cycles / sample.total_cycles
    grid = build_grid(spec.systems, rpm, vary=vary, settings=sample,
                      method=spec.methods, model=spec.models)
    cost = grid.cost()
    order = np.argsort(cost)
    pick = order[_sample_indices(grid.size, sample_points)]
    run_grid(grid.subset(pick[:1], labels=False), threads=1)  # loads the compiled kernel
    t0 = time.perf_counter()
    run_grid(grid.subset(pick, labels=False), threads=1)
    dt = time.perf_counter() - t0
    per_cost = dt / float(cost[pick].sum())
    per_point = per_cost * float(cost.mean()) * scale
    cores = max(1, int(cores))
    left = n if todo is None else int(todo)
    return Estimate(points=n, seconds=per_point * left / cores, cores=cores,
                    per_point_s=per_point, todo=todo, memory_bytes=memory_estimate(spec, cores),
                    cycles=full.total_cycles)


def _points_done(out: Path, n: int) -> int:
    """Points in the parts an interrupted run of ``out`` left (by name: the full check is
    made when the run starts), for the estimate of a resume; 0 without such a run."""
    staging = staging_dir(out)
    manifest = _read_manifest(staging) if staging.is_dir() else None
    if manifest is None:
        return 0
    try:
        plan = Plan(n, int(manifest["chunk_points"]), str(manifest["content_hash"]))
    except (KeyError, TypeError, ValueError):
        return 0
    names = {p.name for p in _parts_in(staging)}
    cp = plan.chunk_points
    return sum(min(cp, n - i * cp) for i in range(plan.chunks) if plan.part_name(i) in names)


# --------------------------------------------------------------------- the parts
def staging_dir(output: Path) -> Path:
    return output.with_name(output.name + ".parts")


def chunk_frame(grid, rows: np.ndarray, red: np.ndarray, status: np.ndarray, categories: dict):
    """The result rows of one chunk, typed exactly as results_frame of the whole grid,
    with a leading ``point`` column (grid row number)."""
    return part_frame(grid.subset(rows), rows, red, status, categories)


def part_identity(plan: "Plan") -> dict:
    """What a part of ``plan`` carries as metadata besides its data checksums (plus its
    ``chunk``): the store format and the run it belongs to."""
    return {"store_format": FORMAT, "content_hash": plan.content_hash, "run_key": plan.key,
            "chunks": plan.chunks, "chunk_points": plan.chunk_points, "points": plan.points}


def common_table(grid, categories: dict, meta: dict, job=None):
    """The 0-row table of ``_common_metadata``: the parts' schema with pandas' column
    types (from a chunk of no rows of ``job``, by default a time-marching grid: the same
    code types every part) and ``meta``, the run's metadata (units, sweep text,
    settings, provenance...)."""
    import pyarrow as pa

    from .results import _metadata, with_metadata
    from .sweeper import LIST_COLUMNS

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
    so that every part has the same schema."""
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

    from .results import COLUMN_DIGESTS_KEY, DIGEST_KEY, META_DIGEST_KEY, META_KEY, meta_digest, table_digest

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


class Damaged(Exception):
    """A part or output that fails a check; the message says what is wrong."""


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


def _write_json_atomic(obj: dict, path: Path) -> None:
    from .results import create_file

    fd, tmp = create_file(path, f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(json.dumps(obj, indent=1, sort_keys=True))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _read_manifest(folder: Path) -> dict | None:
    """The parsed manifest (not yet validated), or None where it is missing or is not
    JSON."""
    try:
        data = json.loads((folder / MANIFEST).read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def validate_manifest(m, points: int | None = None, content_hash: str | None = None) -> Plan:
    """The plan a manifest describes, checked as strictly as a sweep file; raises
    :class:`Damaged` naming the first key that is wrong. ``points`` and
    ``content_hash``: what this run expects."""
    if not isinstance(m, dict):
        raise Damaged("_manifest.json is not a JSON object")
    unknown = sorted(set(m) - MANIFEST_KEYS)
    if unknown:
        raise Damaged(f"_manifest.json: {unknown[0]}: unknown key")

    def bad(key, rule):
        return Damaged(f"_manifest.json: {key} = {m.get(key)!r}: {rule}")

    if m.get("format") not in READ_FORMATS or isinstance(m.get("format"), bool):
        raise bad("format", f"must be {FORMAT} (or {READ_FORMATS[0]}, read only)")
    if not isinstance(m.get("content_hash"), str) or not _SHA.fullmatch(m["content_hash"]):
        raise bad("content_hash", "must be 64 hex digits")
    if content_hash is not None and m["content_hash"] != content_hash:
        raise bad("content_hash", f"must be this sweep's ({content_hash[:12]}...)")
    if not _is_int(m.get("points")) or not 1 <= m["points"] <= MAX_POINTS:
        raise bad("points", f"must be a whole number from 1 to {MAX_POINTS}")
    if points is not None and m["points"] != points:
        raise bad("points", f"must be this sweep's {points}")
    if not _is_int(m.get("chunk_points")) or not 1 <= m["chunk_points"] <= MAX_POINTS:
        raise bad("chunk_points", f"must be a whole number from 1 to {MAX_POINTS}")
    if m.get("kind", "grid") not in KINDS:
        raise bad("kind", f"must be one of {', '.join(KINDS)}")
    plan = Plan(m["points"], m["chunk_points"], m["content_hash"], m.get("kind", "grid"))
    if m.get("chunks") != plan.chunks or isinstance(m.get("chunks"), bool):
        raise bad("chunks", f"must be {plan.chunks} (points / chunk_points)")
    if m.get("run_key") != plan.key:
        raise bad("run_key", f"must be {plan.key} (from content_hash and chunk_points)")
    if not isinstance(m.get("complete", False), bool):
        raise bad("complete", "must be true or false")
    parts = m.get("parts", {})
    if not isinstance(parts, dict):
        raise bad("parts", "must be a table of part name -> checksums")
    names = {plan.part_name(i): i for i in range(plan.chunks)}
    for name, e in parts.items():
        if name not in names:
            raise Damaged(f"_manifest.json: parts.{name}: not a part of this run")
        if not isinstance(e, dict) or set(e) != {"sha256", "bytes", "rows"} or \
                not isinstance(e["sha256"], str) or not _SHA.fullmatch(e["sha256"]) or \
                not _is_int(e["bytes"]) or e["bytes"] < 8 or not _rows_ok(e["rows"], plan, names[name]):
            raise Damaged(f"_manifest.json: parts.{name} = {e!r}: must be {{sha256 (64 hex digits), "
                          "bytes, rows (of the chunk)}")
    for key in ("sweep_path", "title", "created"):
        if key in m and not isinstance(m[key], str):
            raise bad(key, "must be a string")
    common = m.get("common")
    if common is not None and (not isinstance(common, dict) or set(common) != {"sha256", "bytes"}
                               or not isinstance(common["sha256"], str)
                               or not _SHA.fullmatch(common["sha256"]) or not _is_int(common["bytes"])):
        raise bad("common", f"must be {{sha256 (64 hex digits), bytes}} of {COMMON}")
    return plan


def _rows_ok(rows, plan: Plan, i: int) -> bool:
    """A manifest's row count of part ``i``: the chunk's points (a grid), at least them
    (a continuation: a row per branch)."""
    want = plan.rows(i).size
    return _is_int(rows) and (rows == want if plan.kind == "grid" else rows >= want)


def _parts_in(folder: Path) -> list[Path]:
    return sorted(folder.glob("part-*.parquet"))


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive lock on the staging folder (released when the process dies)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    fh = open(folder / LOCK, "w")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValidationError("output", str(folder), "another dytem sweep is writing this "
                                  "output now (its lock is held); wait for it or stop it") from None
        fh.write(f"{os.uname().nodename} {os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()


# --------------------------------------------- what is ours: the only things removed
def _is_ours(folder: Path) -> bool:
    """A folder dytem_fast created (it holds the marker file)."""
    try:
        return (not folder.is_symlink() and folder.is_dir()
                and (folder / MARKER).read_text(encoding="utf-8", errors="replace").startswith("dytem_fast"))
    except OSError:
        return False


def _mark(folder: Path) -> None:
    if not (folder / MARKER).is_file():
        (folder / MARKER).write_text(MARKER_TEXT, encoding="utf-8")


def _is_results_file(path: Path) -> bool:
    """A regular Parquet file with dytem_fast metadata (a results file of this package)."""
    import pyarrow.parquet as pq

    from .results import META_KEY

    try:
        return path.is_file() and not path.is_symlink() and \
            META_KEY in (pq.read_schema(path).metadata or {})
    except Exception:
        return False


def _own_entries(folder: Path) -> list[Path]:
    """The files in one of our folders that dytem_fast writes (and so may remove)."""
    names = {MANIFEST, LOCK, MARKER, COMMON}
    return [p for p in folder.iterdir()
            if (p.name in names or (p.name.startswith("part-") and p.name.endswith(".parquet"))
                or (p.name.startswith(".") and p.name.endswith(".tmp")))
            and (p.is_file() or p.is_symlink())]


def _remove_ours(folder: Path, *, force: bool = False) -> bool:
    """Remove one of our folders: only the files dytem_fast writes, then the folder if
    that emptied it (True); anything else in it is left where it is (False). With
    ``force`` (the user asked to replace what is there), the whole tree."""
    if force and not _is_ours(folder):
        shutil.rmtree(folder, ignore_errors=True)
        return not folder.exists()
    if not _is_ours(folder):
        return False
    for p in _own_entries(folder):
        if p.name != MARKER:
            _remove(p)
    try:
        (folder / MARKER).unlink()
        folder.rmdir()
    except OSError:
        _mark(folder)  # foreign files are left: keep the marker so we can finish later
        return False
    return True


def check_output(out: Path, *, force: bool = False) -> None:
    """Refuse an output path whose present content dytem_fast did not write: an existing
    file that is not a dytem_fast results file, a folder without our marker, a symbolic
    link, or a staging folder that is not ours. ``force``: replace them anyway."""
    if out.is_symlink() and not force:
        raise ValidationError("output", str(out), "is a symbolic link; give the real path, or "
                              "--force to replace the link")
    if out.is_dir():
        if not force and not _is_ours(out):
            raise ValidationError("output", str(out), "is an existing folder not written by dytem "
                                  f"sweep (no {MARKER} marker in it); choose another output, or "
                                  "--force to replace it and everything in it")
    elif out.exists() and not force and not _is_results_file(out):
        raise ValidationError("output", str(out), "is an existing file that is not a dytem_fast "
                              "results file (or is damaged); choose another output, or --force "
                              "to replace it")
    staging = staging_dir(out)
    if (staging.exists() or staging.is_symlink()) and not force and not _is_ours(staging):
        raise ValidationError("output", str(staging), "exists and was not created by dytem sweep "
                              "(its parts are staged there); remove or rename it, or --force")


def _move_aside(path: Path) -> Path | None:
    if not path.exists() and not path.is_symlink():
        return None
    trash = path.with_name(f".{path.name}.old-{os.getpid()}-{time.time_ns()}")
    os.rename(path, trash)
    return trash


def _remove(path: Path | None) -> None:
    """Remove a file (or link) that dytem_fast wrote."""
    if path is None:
        return
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


def _remove_replaced(trash: Path | None, force: bool) -> None:
    """Remove a previous output moved aside (checked by check_output: ours, or forced)."""
    if trash is None:
        return
    if trash.is_dir() and not trash.is_symlink():
        _remove_ours(trash, force=force)
    else:
        _remove(trash)


# ----------------------------------------------------------------- the manifest
def _entry(path: Path, rows: int) -> dict:
    sha, size = file_sha256(path)
    return {"sha256": sha, "bytes": size, "rows": int(rows)}


def _plan_from_parts(staging: Path, n: int, chash: str, kind: str = "grid") -> Plan | None:
    """The plan of an interrupted run whose manifest is damaged, from the first part that
    passes its own data checksum and was written by this sweep; refuses parts of another
    sweep as a changed manifest would be."""
    other = None
    for p in _parts_in(staging):
        try:
            _, meta = _read_checked(p)
        except Damaged:
            continue
        if meta.get("store_format") != FORMAT:
            raise _old_format(staging)
        cp = meta.get("chunk_points")
        if meta.get("content_hash") == chash and _is_int(cp) and 1 <= cp <= MAX_POINTS:
            return Plan(n, cp, chash, kind)
        other = meta.get("content_hash")
    if other is not None:
        raise ValidationError("resume", str(staging), "the sweep changed since the interrupted run "
                              "(its parts have another content hash); restore it, or delete that "
                              "folder to start over")
    return None


def _old_format(folder: Path) -> ValidationError:
    return ValidationError("resume", str(folder), "holds parts of dytem_fast's store format 2 (each "
                           "part carrying the whole run's metadata), which this version does not "
                           f"resume: it writes format {FORMAT} (the metadata once, in {COMMON}); finish "
                           "that run with the version that started it, or delete the folder to "
                           "start over")


# ------------------------------------------------------------------- the merge
def _final_meta(plan: Plan, layout: str, common_meta: dict, part_digests: list,
                joined: dict | None = None) -> dict:
    """The merged file's metadata: the run's (``common_meta``), its identity, the parts'
    data checksums and what ``joined`` adds (joined from the parts' metadata: a
    continuation's jump speeds and branch ends)."""
    from .results import COLUMN_DIGESTS_KEY, DIGEST_KEY

    drop = ("chunk", DIGEST_KEY, COLUMN_DIGESTS_KEY, "meta_sha256")
    meta = {k: v for k, v in common_meta.items() if not k.startswith("_") and k not in drop}
    meta.update(joined or {})
    meta.update(content_hash=plan.content_hash, run_key=plan.key, chunks=plan.chunks,
                chunk_points=plan.chunk_points, points=plan.points, layout=layout,
                part_sha256=part_digests, store_format=FORMAT)
    return meta


def write_common(staging: Path, table) -> dict:
    """Write ``_common_metadata`` (atomically); returns its manifest entry."""
    from .results import write_atomic

    path = write_atomic(table, staging / COMMON)
    sha, size = file_sha256(path)
    return {"sha256": sha, "bytes": size}


def read_common(folder: Path, entry: dict | None):
    """(schema, run metadata) of a folder's ``_common_metadata``, checked against the
    manifest's ``entry`` and its own metadata checksum; raises :class:`Damaged`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .results import META_KEY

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

    from .results import COLUMN_DIGESTS_KEY, DIGEST_KEY, META_DIGEST_KEY, META_KEY, StreamDigest, meta_digest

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
    from .results import read_metadata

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
    """(rows, failed, unsettled, first failures) of a finished output, streamed by
    record batch (a few columns of one batch in memory at a time)."""
    import pyarrow.dataset as ds

    src = sorted(str(p) for p in output.glob("*.parquet")) if output.is_dir() else str(output)
    cols = ["point", "system", "rpm", "status", "message", "settled"]
    rows = failed = unsettled = 0
    failures: list = []
    for batch in ds.dataset(src, format="parquet").to_batches(columns=cols, use_threads=False):
        if not batch.num_rows:
            continue
        df = batch.to_pandas()
        rows += len(df)
        bad = df[df["status"].astype(str) != "ok"]
        failed += len(bad)
        unsettled += int((~df["settled"].astype(bool)).sum())
        failures += [{"point": int(r.point), "system": str(r.system), "rpm": float(r.rpm),
                      "status": str(r.status), "message": str(r.message)}
                     for r in bad.head(5 - len(failures)).itertuples()] if len(failures) < 5 else []
    return rows, failed, unsettled, failures


# ------------------------------------------------------------------- entry point
def run_sweep(spec, output: str | Path | None = None, *, threads: int | None = None,
              scheduler: str | None = None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None,
              chunk_points: int | None = None, layout: str = "auto",
              confirm: Callable[[Estimate], bool] | None = None,
              limit: int | None = None, force: bool = False, allow_outside: bool = False,
              notify: Callable[[str], None] | None = None,
              security: dict | None = None) -> SweepSummary:
    """Run a sweep (a :class:`~dytem_fast.config.SweepSpec` or a sweep file path) into
    Parquet parts and move the result to ``output`` (default: the spec's ``output``).

    threads: local threads; on Dask, threads per task (default: the worker's cores
      divided by the Dask threads on its host, or ``DYTEM_THREADS`` / ``NUMBA_NUM_THREADS``
      in the worker's environment).
    scheduler: None (local threads), ``"local"`` / ``"local:N"`` (a LocalCluster of N
      worker processes) or a Dask scheduler address ``"tcp://host:8786"``.
    resume: finish an interrupted run from its staging folder (only missing or broken
      parts are computed); refused if the sweep's content changed. Without it, a staging
      folder left by an interrupted run is refused rather than overwritten.
    progress: ``(points_done, points_total)``, called as points finish (resumed parts
      count as done from the start).
    chunk_points: grid rows per part (default :func:`default_chunk_points`, on Dask at
      most a quarter of the points per Dask thread; a resumed run keeps the chunking it
      started with).
    layout: ``"file"``, ``"dataset"`` or ``"auto"`` (file up to SINGLE_FILE_MAX_POINTS).
    confirm: called with an :class:`Estimate` when the grid exceeds ``limit`` (default
      config.MAX_POINTS_WITHOUT_CONFIRMATION); it returns True to go on. Without it, or if
      it returns False, :class:`ConfirmationRequired` (a ValidationError) is raised.
    force: replace an existing output (file or folder) that dytem_fast did not write;
      without it such a path is refused (:func:`check_output`).
    allow_outside: let the spec's own ``output`` lie outside the sweep file's folder and
      the current folder (an ``output`` argument is the caller's choice and always allowed).
    notify: called with a line for the user: a damaged part recomputed, a damaged
      manifest rebuilt, a finished output repaired.
    security: for a ``tls://`` scheduler, {"tls_ca_file", "tls_client_cert",
      "tls_client_key"} (paths of PEM files), as distributed.Security takes them.
    """
    from .config import MAX_POINTS_WITHOUT_CONFIRMATION, SweepSpec, load_sweep

    t_start = time.perf_counter()
    notify = notify or (lambda line: None)
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    out = Path(output) if output is not None else Path(spec.output)
    if out.suffix != ".parquet":
        raise ValidationError("output", str(out), "results are written as a .parquet file (or dataset folder)")
    # the real folder: "a/../b" must not create "a" on the way (mkdir of the parents)
    out = Path(os.path.realpath(out.absolute().parent)) / out.name
    if output is None and not allow_outside:
        check_inside(out, spec.path)
    check_output(out, force=force)
    if layout not in LAYOUTS:
        raise ValidationError("layout", layout, f"must be one of {', '.join(LAYOUTS)}")
    if chunk_points is not None and (isinstance(chunk_points, bool) or not isinstance(chunk_points, (int, np.integer))
                                     or chunk_points < 1):
        raise ValidationError("chunk_points", chunk_points, "must be a whole number >= 1")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1):
        raise ValidationError("threads", threads, "must be a whole number >= 1")
    n = spec.n_points
    _check_grid_size(n)  # the rule of load_sweep (a spec may also be built in code)
    limit = MAX_POINTS_WITHOUT_CONFIRMATION if limit is None else int(limit)

    if spec.continuation is not None and layout == "dataset":
        raise ValidationError("layout", layout, 'a sweep by shooting (start = "shooting") is '
                              "written as one file (its rows are few): file or auto")
    from .backends import connect

    backend = connect(scheduler, security=security, notify=notify)
    try:
        est = None
        if n > limit or work_units(spec) > limit:  # many points, or few of much work each
            cores = threads or backend.cores() if scheduler is None else backend.cores()
            est = estimate(spec, cores=cores, todo=n - _points_done(out, n) if resume else None)
            if confirm is None or not confirm(est):
                raise ConfirmationRequired(
                    "grid", n, f"{est}; above the limit of {limit} points (of {REFERENCE_CYCLES} "
                               "mesh cycles each) without confirmation (pass --yes to start)")
        grid, job = job_of(spec)
        chunk_points = _chunk_points(spec, job, backend, scheduler, threads, est, chunk_points)
        summary = _execute(spec, grid, job, out, backend, threads, resume, progress, chunk_points,
                           layout, force, notify)
    finally:
        backend.close()
    summary.wall_s = time.perf_counter() - t_start
    return summary


def _chunk_points(spec, job, backend, scheduler, threads, est, chunk_points) -> int | None:
    """Grid points per chunk: as given, else on a cluster from its size and the task time
    (None: the local default). A continuation's chunk is a whole number of lines (the
    given size rounded up; on a cluster, one line a task: each line is sequential along
    speed)."""
    n = spec.n_points
    line = getattr(job, "line_points", None)
    if line is not None:
        if chunk_points is None:
            lines = 1 if scheduler is not None else _lines_per_chunk(job)
            return min(n, line * lines)
        return min(n, line * math.ceil(int(chunk_points) / line))
    if scheduler is None or chunk_points is not None:
        return chunk_points
    point_s = est.per_point_s if est is not None else REFERENCE_POINT_S * work_units(spec) / max(1, n)
    slots = backend.slots()
    per_task = max(1, backend.cores() // slots) if threads is None else int(threads)
    return cluster_chunk_points(n, slots, point_s, threads_per_task=per_task)


def _lines_per_chunk(job) -> int:
    """Lines of a continuation chunk on local threads: enough branch tasks to keep the
    cores busy (continuation.SEGMENT_TASKS), a function of the grid only."""
    from .continuation import SEGMENT_TASKS

    per_line = len(job.run.directions) * job.run.segments
    return max(1, math.ceil(SEGMENT_TASKS / per_line))


def _execute(spec, grid, job, out: Path, backend, threads, resume: bool, progress, chunk_points,
             layout: str, force: bool, notify: Callable[[str], None]) -> SweepSummary:
    from .results import write_bytes_atomic

    n = grid.size
    settings, run_extra = job.run_meta(dict(grid.settings.__dict__), dict(spec.settings))
    chash = content_hash(spec.text, grid)
    staging = staging_dir(out)
    if resume and not staging.exists():
        prior = _output_state(out)
        if prior and not _meta_intact(prior):  # cannot say which sweep: computed anew
            notify(f"{out}: its dytem_fast metadata fail their checksum; recomputing it")
            prior = None
        if prior and prior.get("content_hash") is not None:
            if out.is_dir() and prior.get("store_format") != FORMAT and prior["content_hash"] == chash \
                    and verify(out, points=n, content_hash=chash):
                raise _old_format(out)  # a damaged dataset of format 2: not repaired in place
            if prior["content_hash"] != chash:
                raise ValidationError("resume", str(spec.path), f"{out} was written by a different "
                                      f"sweep (content hash {str(prior['content_hash'])[:12]} != "
                                      f"{chash[:12]}); run without --resume to replace it")
            problems = verify(out, points=n, content_hash=chash)
            if not problems:  # complete and intact: nothing to do
                rows, failed, unsettled, failures = _tally(out)
                chunks = int(prior.get("chunks", 1))
                return SweepSummary(out, rows, failed, 0, chunks, 0.0, unsettled, chunks,
                                    prior.get("layout", "file"), chash, "none", failures)
            notify(f"{out}: {problems[0]}{f' (and {len(problems) - 1} more)' if len(problems) > 1 else ''}; "
                   "repairing it: what verifies is kept, the rest recomputed")
            if layout == "auto":  # repaired in the layout it was written in
                layout = "dataset" if out.is_dir() else "file"
            _unpack(out, staging, prior, n, chash, force, job.kind)
    if (staging.exists() or staging.is_symlink()) and not _is_ours(staging):
        if not force:  # check_output refused it already; kept for library callers
            raise ValidationError("output", str(staging), "exists and was not created by dytem sweep")
        _remove_ours(staging, force=True) if staging.is_dir() and not staging.is_symlink() else staging.unlink()
    staging.mkdir(parents=True, exist_ok=True)
    _mark(staging)
    with _locked(staging):
        raw = _read_manifest(staging)
        parts = _parts_in(staging)
        if parts and not resume:
            total = raw.get("chunks", "?") if isinstance(raw, dict) else "?"
            raise ValidationError("output", str(out), f"an interrupted run of this output exists in "
                                  f"{staging} ({len(parts)} of {total} parts); "
                                  "rerun with --resume to finish it, or delete that folder to start over")
        if resume and parts and isinstance(raw, dict) and raw.get("format") == 2:
            raise _old_format(staging)
        plan, entries = None, {}
        if resume and raw is not None:
            if isinstance(raw.get("content_hash"), str) and raw["content_hash"] != chash and \
                    parts and _plan_from_parts(staging, n, chash) is not None:
                # the parts (each verified) are this sweep's: the manifest is what changed
                notify(f"{staging / MANIFEST} is damaged (content_hash differs from its parts'); "
                       "rebuilt from the parts that verify")
                raw = {}
            if isinstance(raw.get("content_hash"), str) and raw["content_hash"] != chash:
                raise ValidationError("resume", str(spec.path), "the sweep changed since the interrupted "
                                      f"run in {staging} (content hash {chash[:12]} != "
                                      f"{str(raw.get('content_hash'))[:12]}: the sweep file, a system "
                                      "file it names, or the dytem_fast version differs); restore it, or "
                                      "delete that folder to start over")
            try:
                plan = validate_manifest(raw, n, chash)
                entries = dict(raw.get("parts", {}))
            except Damaged as exc:
                if parts and raw:  # ({} : already reported above)
                    notify(f"{staging / MANIFEST} is damaged ({exc}); rebuilt from the parts that verify")
        if plan is None and resume and parts:
            plan = _plan_from_parts(staging, n, chash, job.kind)
        if plan is None:  # a fresh start (a folder without parts holds nothing to keep)
            plan = Plan(n, int(chunk_points or default_chunk_points(n)), chash, job.kind)
        manifest = {"format": FORMAT, "content_hash": chash, "run_key": plan.key, "points": n,
                    "chunk_points": plan.chunk_points, "chunks": plan.chunks,
                    **({} if job.kind == "grid" else {"kind": job.kind}),
                    "sweep_path": str(spec.path), "title": str(spec.title),
                    "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "parts": entries}
        lock = threading.Lock()
        saved = [-math.inf]

        def save(now: bool = False) -> None:
            """The manifest, at most every MANIFEST_SAVE_S (a part written since is
            found by name and verified by its own checksum on resume); ``now``: at once."""
            with lock:
                if now or time.monotonic() - saved[0] >= MANIFEST_SAVE_S:
                    _write_json_atomic(manifest, staging / MANIFEST)
                    saved[0] = time.monotonic()

        if layout == "auto":
            layout = "file" if n <= SINGLE_FILE_MAX_POINTS or job.kind != "grid" else "dataset"
        for tmp in staging.glob(".*.tmp"):  # left by a killed writer
            _remove(tmp)
        expected = {plan.part_name(i) for i in range(plan.chunks)}
        for p in _parts_in(staging):  # a part of another chunking cannot be trusted
            if p.name not in expected:
                _remove(p)
        for name in list(entries):
            if name not in expected:
                entries.pop(name)
        cats = _categories(grid)
        # the schema and the run's metadata, once (rewritten by every start: they are this
        # sweep's, whose content hash the parts carry)
        common = common_table(grid, cats, {
            "sweep": spec.text, "settings": settings, "systems": _systems_provenance(spec),
            **part_identity(plan), "sweep_path": str(spec.path), "title": str(spec.title),
            **run_extra}, job)
        manifest["common"] = write_common(staging, common)
        schema, _ = read_common(staging, manifest["common"])  # as read back (dictionaries: int32)
        todo, skipped = [], 0
        for i in range(plan.chunks):
            name = plan.part_name(i)
            p = staging / name
            if not p.exists():
                entries.pop(name, None)
                todo.append(i)
                continue
            try:
                table = check_part(p, plan, i, entries.get(name), schema)
            except Damaged as exc:
                notify(f"part {name} {exc}: recomputed")
                _remove(p)
                entries.pop(name, None)
                todo.append(i)
                continue
            if name not in entries:  # written just before a kill, or the manifest was rebuilt
                entries[name] = _entry(p, table.num_rows)
            skipped += 1
        save(True)
        done_points = [n - sum(plan.rows(i).size for i in todo)]

        def on_points(k: int) -> None:
            if k and progress is not None:
                with lock:
                    done_points[0] += k
                    progress(done_points[0], n)

        computed = [0]
        identity = part_identity(plan)

        def on_part(i: int, data: bytes) -> None:
            """Store the Parquet bytes of part ``i`` (encoded here or on a worker)."""
            path = write_bytes_atomic(data, staging / plan.part_name(i))
            entry = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
                     "rows": _part_rows(data)}
            with lock:
                entries[path.name] = entry
            save()
            computed[0] += 1

        if progress is not None:
            progress(done_points[0], n)
        name = "none"
        try:
            if todo:
                backend.run(job, grid, plan, todo, threads=threads, on_part=on_part,
                            on_points=on_points, categories=cats, identity=identity)
                name = backend.name
        finally:  # the parts written, also those of an interrupted run
            save(True)
        missing = [i for i in range(plan.chunks) if not (staging / plan.part_name(i)).exists()]
        if missing:
            raise IncompleteSweep(f"{len(missing)} of {plan.chunks} parts were not written (first: "
                                  f"chunk {missing[0]}); rerun with --resume to compute them")
        for note in _finalize(staging, out, plan, layout, entries, save, force,
                              (schema, json.loads(schema.metadata[b"dytem_fast"])), job):
            notify(note)
    rows, failed, unsettled, failures = _tally(out)
    return SweepSummary(out, rows, failed, computed[0], skipped, 0.0, unsettled, plan.chunks,
                        layout, chash, name, failures)


def _part_rows(data: bytes) -> int:
    """Rows of a part's Parquet bytes (from its footer)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    return int(pq.ParquetFile(pa.BufferReader(data)).metadata.num_rows)


def _meta_intact(meta: dict) -> bool:
    from .results import META_DIGEST_KEY, meta_digest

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


def _unpack(out: Path, staging: Path, prior: dict, n: int, chash: str, force: bool,
            kind: str = "grid") -> None:
    """Turn a damaged finished output back into a staging folder of the parts that still
    verify, so that the resume recomputes only the others. A dataset folder is the
    staging folder renamed; a file is cut into its chunks, each kept if its rows match
    the data checksum the merge recorded for that part."""
    import pyarrow.parquet as pq

    from .results import META_KEY, with_metadata, write_atomic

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
    from .results import table_digest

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


# ------------------------------------------------------------------ verification
def verify(path: str | Path, *, points: int | None = None,
           content_hash: str | None = None) -> list[str]:
    """What is wrong with a results file or dataset folder ([] if nothing): each part's
    bytes against the manifest, each file's data against its own checksum and its
    column statistics against its data, the rows against the grid (every point once,
    in order), and the dataset's parts against its manifest. ``points`` and
    ``content_hash``: what the sweep expects (a resume), else what the output says."""
    path = Path(path)
    if not path.exists():
        raise ValidationError("results", str(path), "file not found")
    if path.is_dir():
        return _verify_dataset(path, points, content_hash)
    return _verify_file(path, points, content_hash)


def _verify_file(path: Path, points, chash) -> list[str]:
    try:
        table, meta = _read_checked(path)
    except Damaged as exc:
        return [f"{path.name} {exc}"]
    problems = _check_statistics(path)
    if chash is not None and meta.get("content_hash") != chash:
        problems.append(f"{path.name} was written by another sweep")
    want = points if points is not None else meta.get("points")
    kind = "continuation" if "continuation" in meta else "grid"
    if _is_int(want) and "point" in table.column_names:
        if not points_match(table.column("point").to_numpy(), np.arange(want), kind):
            problems.append(f"{path.name} holds {table.num_rows} rows, not the grid's {want} in order")
    elif _is_int(want) and table.num_rows != want:
        problems.append(f"{path.name} holds {table.num_rows} rows, not {want}")
    return problems


def _check_statistics(path: Path) -> list[str]:
    """Row-group min/max statistics that disagree with the data (readers such as DuckDB
    skip row groups by them, so a damaged statistic gives wrong answers)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    out = []
    for g in range(pf.metadata.num_row_groups):
        rg = pf.metadata.row_group(g)
        table = None
        for j in range(rg.num_columns):
            try:  # a flipped bit in the footer can leave a column's record unreadable
                col = rg.column(j)
                st, name = col.statistics, col.path_in_schema
                if st is not None and st.has_min_max:
                    st.min, st.max  # noqa: B018  (decoded here, compared below)
            except Exception as exc:
                out.append(f"{path.name}: the footer's record of column {j} in row group {g} is "
                           f"damaged ({type(exc).__name__})")
                continue
            if st is None or not st.has_min_max or name not in pf.schema_arrow.names:
                continue
            if table is None:
                try:
                    table = pf.read_row_group(g)
                except Exception as exc:
                    out.append(f"{path.name}: row group {g} cannot be read ({type(exc).__name__})")
                    break
            arr = table.column(name)
            if arr.null_count == len(arr):
                continue
            try:
                mm = pc.min_max(arr.cast(arr.type.value_type) if hasattr(arr.type, "value_type") else arr)
                lo, hi = mm["min"].as_py(), mm["max"].as_py()
            except Exception:
                continue
            if isinstance(lo, (int, float)) and not isinstance(lo, bool) and (st.min != lo or st.max != hi):
                out.append(f"{path.name}: the statistics of column {name} in row group "
                           f"{g} disagree with its data")
    return out


def _verify_dataset(folder: Path, points, chash) -> list[str]:
    problems = []
    if not _is_ours(folder):
        problems.append(f"{folder} has no {MARKER} marker (not written by dytem sweep)")
    raw = _read_manifest(folder)
    try:
        plan = validate_manifest(raw, points, chash)
    except Damaged as exc:
        return problems + [str(exc) if raw is not None else "_manifest.json is missing or not JSON"]
    if not raw.get("complete"):
        problems.append("_manifest.json does not mark the dataset complete (an interrupted run: "
                        "dytem sweep --resume)")
    entries = raw.get("parts", {})
    schema = None
    if raw.get("format") == FORMAT:  # the schema and metadata of every part, once
        try:
            schema, meta = read_common(folder, raw.get("common"))
        except Damaged as exc:
            problems.append(str(exc))
        else:
            if meta.get("run_key") != plan.key:
                problems.append(f"{COMMON} belongs to another run")
    expected = {plan.part_name(i) for i in range(plan.chunks)}
    for p in _parts_in(folder):
        if p.name not in expected:
            problems.append(f"{p.name} is not a part of this run (readers of the folder would read it)")
    for i in range(plan.chunks):
        name = plan.part_name(i)
        if name not in entries:
            problems.append(f"{name} has no checksum in _manifest.json" if (folder / name).exists()
                            else f"{name} is missing")
            continue
        try:
            check_part(folder / name, plan, i, entries[name], schema)
        except Damaged as exc:
            problems.append(f"{name} {exc}")
            continue
        problems += _check_statistics(folder / name)
    return problems


def check_inside(out: Path, sweep_path: Path) -> None:
    """A sweep file's ``output`` must lie in the sweep file's folder or the current folder
    (or below them): a sweep file from elsewhere cannot write into the user's other
    directories. The real paths count (``..`` and symbolic links resolved)."""
    target = Path(os.path.realpath(out))
    roots = [Path(os.path.realpath(Path(sweep_path).absolute().parent)), Path(os.path.realpath(Path.cwd()))]
    if not any(target == r or r in target.parents for r in roots):
        raise ValidationError("output", str(out), "lies outside the sweep file's folder and the "
                              "current folder; give it with -o, or pass --allow-outside")


def iter_parts(path: str | Path) -> Iterable[Path]:
    """The part files of a dataset folder (or staging folder), in grid order."""
    return _parts_in(Path(path))
