"""Chunked, resumable sweeps written as Parquet parts: the one entry point of ``dytem sweep``.

:func:`run_sweep` cuts the grid into *chunks* of consecutive grid rows, runs them on
local threads or on a Dask cluster (:mod:`dytem_fast.distributed`), and writes every
finished chunk at once as its own Parquet part, so that a crash, a killed worker or
Ctrl-C loses at most the chunks in flight, and ``resume=True`` computes only the
missing ones.

On-disk layout, for an output path ``results/x.parquet``:

* while running, the parts live in the staging folder ``results/x.parquet.parts/``::

      _manifest.json                       content hash, chunk size, chunk count, version
      part-000000-<key>.parquet            grid rows [0, chunk_points)
      part-000001-<key>.parquet            ...

  ``<key>`` (16 hex digits) is derived from the sweep's content hash and the chunk size,
  so a part name says which sweep and which rows it holds. Each part is written to a
  hidden temporary name and moved into place with ``os.replace``: a part under its final
  name is always complete. Every part carries the full ``dytem_fast`` metadata of
  :mod:`dytem_fast.results` (units, sweep text, settings, version) plus ``content_hash``,
  ``run_key``, ``chunk`` and ``chunks``.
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
import shutil
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .config import MAX_POINTS, _check_grid_size  # grids above MAX_POINTS are refused
from .errors import ValidationError

FORMAT = 1
MANIFEST = "_manifest.json"
LOCK = "_lock"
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

    def __str__(self) -> str:
        left = "" if self.todo is None or self.todo == self.points else \
            f" ({self.points - self.todo} already done, {self.todo} to compute)"
        return (f"{self.points} points{left}, about {_duration(self.seconds)} on {self.cores} "
                f"core{'s' if self.cores != 1 else ''} "
                f"({self.per_point_s * 1e3:.3g} ms per point and core)")


class ConfirmationRequired(ValidationError):
    """A grid above the size limit was not confirmed."""


class IncompleteSweep(RuntimeError):
    """Some chunks could not be computed (e.g. they failed on the cluster); every other
    chunk is written, and a run with ``resume=True`` computes the missing ones."""


@dataclass(frozen=True)
class Plan:
    """How the grid is cut: chunk i holds grid rows [i*chunk_points, (i+1)*chunk_points)."""

    points: int
    chunk_points: int
    content_hash: str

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
    from .sweeper import build_grid

    return build_grid(spec.systems, spec.rpm, vary=spec.vary, settings=settings_of(spec),
                      method=spec.methods, model=spec.models)


def content_hash(text: str, grid) -> str:
    """sha256 over the sweep text, the version, the settings and every kernel input."""
    import pandas as pd

    from . import __version__

    h = hashlib.sha256()
    h.update(f"dytem_fast-store-{FORMAT}\0{__version__}\0".encode())
    h.update(text.encode())
    h.update(json.dumps(dataclasses.asdict(grid.settings), sort_keys=True, default=str).encode())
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
    grid = build_grid(spec.systems, rpm, vary=vary, settings=settings_of(spec),
                      method=spec.methods, model=spec.models)
    cost = grid.cost()
    order = np.argsort(cost)
    pick = order[_sample_indices(grid.size, sample_points)]
    run_grid(grid.subset(pick[:1], labels=False), threads=1)  # loads the compiled kernel
    t0 = time.perf_counter()
    run_grid(grid.subset(pick, labels=False), threads=1)
    dt = time.perf_counter() - t0
    per_cost = dt / float(cost[pick].sum())
    per_point = per_cost * float(cost.mean())
    cores = max(1, int(cores))
    left = n if todo is None else int(todo)
    return Estimate(points=n, seconds=per_point * left / cores, cores=cores,
                    per_point_s=per_point, todo=todo)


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
    from .sweeper import results_frame

    df = results_frame(grid.subset(rows), red, status)
    if len(df) != rows.size:
        raise RuntimeError(f"chunk of {rows.size} points returned {len(df)} rows")
    for col, cats in categories.items():
        df[col] = df[col].cat.set_categories(cats)
    units = dict(df.attrs.get("units", {}))
    df.insert(0, "point", rows.astype(np.int64))
    df.attrs["units"] = {"point": "-", **units}
    return df


def _categories(grid) -> dict:
    """Categories of the label columns as results_frame gives them for the whole grid,
    so that every part has the same schema."""
    return {col: grid.labels[col].astype("category").cat.categories
            for col in ("system", "model", "method")}


def _part_meta(path: Path) -> dict | None:
    """The dytem_fast metadata and row count of a part, or None if it is not a complete,
    readable Parquet file."""
    import pyarrow.parquet as pq

    from .results import META_KEY

    try:
        md = pq.read_metadata(path)
        meta = json.loads((md.metadata or {}).get(META_KEY, b"{}"))
    except Exception:
        return None
    meta["_rows"] = md.num_rows
    return meta


def part_ok(path: Path, plan: Plan, i: int) -> bool:
    """A part is complete if its footer reads, it holds the chunk's row count and it was
    written by this plan (run key and chunk index in its metadata)."""
    meta = _part_meta(path)
    return (meta is not None and meta["_rows"] == plan.rows(i).size
            and meta.get("run_key") == plan.key and meta.get("chunk") == i)


def _write_json_atomic(obj: dict, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(obj, indent=1, sort_keys=True))
    os.replace(tmp, path)


def _read_manifest(folder: Path) -> dict | None:
    try:
        return json.loads((folder / MANIFEST).read_text())
    except (OSError, ValueError):
        return None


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


def _move_aside(path: Path) -> Path | None:
    if not path.exists() and not path.is_symlink():
        return None
    trash = path.with_name(f".{path.name}.old-{os.getpid()}-{time.time_ns()}")
    os.rename(path, trash)
    return trash


def _remove(path: Path | None) -> None:
    if path is None:
        return
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _final_meta(plan: Plan, layout: str, part_meta: dict) -> dict:
    meta = {k: v for k, v in part_meta.items() if not k.startswith("_") and k not in ("chunk",)}
    meta.update(content_hash=plan.content_hash, run_key=plan.key, chunks=plan.chunks,
                chunk_points=plan.chunk_points, points=plan.points, layout=layout)
    return meta


def _finalize(staging: Path, output: Path, plan: Plan, layout: str) -> None:
    """Move the complete set of parts to the output path: merged into one file, or the
    folder renamed. The previous output is replaced only once the new one is complete."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .results import META_KEY, write_atomic

    parts = [staging / plan.part_name(i) for i in range(plan.chunks)]
    if layout == "file":
        tables = [pq.read_table(p) for p in parts]
        schema_meta = dict(tables[0].schema.metadata or {})
        first = json.loads(schema_meta[META_KEY])
        schema_meta[META_KEY] = json.dumps(_final_meta(plan, "file", first), default=str).encode()
        table = pa.concat_tables([t.replace_schema_metadata(None) for t in tables])
        table = table.replace_schema_metadata(schema_meta)
        tmp = output.with_name(f".{output.name}.merge-{os.getpid()}.parquet.tmp")
        try:
            write_atomic(table, tmp)
            trash = _move_aside(output) if output.is_dir() else None
            os.replace(tmp, output)
        finally:
            _remove(tmp)
        _remove(trash)
        _remove(staging)
    else:
        _write_json_atomic({**_read_manifest(staging), "complete": True}, staging / MANIFEST)
        with contextlib.suppress(FileNotFoundError):
            (staging / LOCK).unlink()
        trash = _move_aside(output)
        os.rename(staging, output)
        _remove(trash)


def _output_state(output: Path) -> dict | None:
    """The metadata of a finished output (file or dataset folder), or None."""
    from .results import read_metadata

    if not output.exists():
        return None
    try:
        return read_metadata(output)
    except Exception:
        return None


def _tally(output: Path) -> tuple[int, int, int, list]:
    """(rows, failed, unsettled, first failures) of a finished output."""
    import pyarrow.dataset as ds

    src = sorted(str(p) for p in output.glob("*.parquet")) if output.is_dir() else str(output)
    cols = ["point", "system", "rpm", "status", "message", "settled"]
    df = ds.dataset(src, format="parquet").to_table(columns=cols).to_pandas()
    bad = df[df["status"].astype(str) != "ok"]
    failures = [{"point": int(r.point), "system": str(r.system), "rpm": float(r.rpm),
                 "status": str(r.status), "message": str(r.message)}
                for r in bad.head(5).itertuples()]
    return len(df), len(bad), int((~df["settled"].astype(bool)).sum()), failures


# ------------------------------------------------------------------ the backends
def _run_threads(grid, plan: Plan, todo: list[int], threads: int | None,
                 on_done: Callable, on_points: Callable[[int], None]) -> None:
    """Chunks one after the other, each on all threads (blocks of a chunk are shared
    dynamically, so the tail of a chunk is short). Runs in a helper thread; Ctrl-C in
    the main thread sets ``stop``: the blocks running finish, the rest of the chunk is
    skipped and not written."""
    from .sweeper import default_threads, run_grid

    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValidationError("threads", threads, "must be >= 1")
    stop = threading.Event()
    errors: list[BaseException] = []

    def loop():
        try:
            for i in todo:
                if stop.is_set():
                    return
                rows = plan.rows(i)
                sub = grid.subset(rows, labels=False)
                last = [0]

                def prog(done, total, last=last):
                    on_points(done - last[0])
                    last[0] = done

                red, status = run_grid(sub, threads=threads, progress=prog, stop=stop)
                if stop.is_set() or (status < 0).any():
                    return
                on_done(i, red, status)
        except BaseException as exc:  # re-raised in the main thread
            errors.append(exc)

    worker = threading.Thread(target=loop, name="dytem-sweep", daemon=True)
    worker.start()
    try:
        while worker.is_alive():
            worker.join(0.1)
    except BaseException:
        stop.set()
        worker.join()
        raise
    if errors:
        raise errors[0]


# ------------------------------------------------------------------- entry point
def run_sweep(spec, output: str | Path | None = None, *, threads: int | None = None,
              scheduler: str | None = None, resume: bool = False,
              progress: Callable[[int, int], None] | None = None,
              chunk_points: int | None = None, layout: str = "auto",
              confirm: Callable[[Estimate], bool] | None = None,
              limit: int | None = None) -> SweepSummary:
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
    """
    from .config import MAX_POINTS_WITHOUT_CONFIRMATION, SweepSpec, load_sweep

    t_start = time.perf_counter()
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    out = Path(output) if output is not None else Path(spec.output)
    if out.suffix != ".parquet":
        raise ValidationError("output", str(out), "results are written as a .parquet file (or dataset folder)")
    out = out.absolute()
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

    backend = None
    if scheduler is not None:
        from . import distributed as D

        backend = D.connect(scheduler)
    try:
        if n > limit:
            if backend is not None:
                cores = backend.cores()
            else:
                from .sweeper import default_threads

                cores = threads or default_threads()
            est = estimate(spec, cores=cores, todo=n - _points_done(out, n) if resume else None)
            if confirm is None or not confirm(est):
                raise ConfirmationRequired(
                    "grid", n, f"{est}; above the limit of {limit} points without confirmation "
                               "(pass --yes to start)")
        grid = grid_of(spec)
        if backend is not None and chunk_points is None:  # enough tasks for every Dask slot
            chunk_points = max(1, min(default_chunk_points(n), math.ceil(n / (4 * backend.slots()))))
        summary = _execute(spec, grid, out, backend, threads, resume, progress, chunk_points, layout)
    finally:
        if backend is not None:
            backend.close()
    summary.wall_s = time.perf_counter() - t_start
    return summary


def _execute(spec, grid, out: Path, backend, threads, resume: bool, progress, chunk_points,
             layout: str) -> SweepSummary:
    from .results import to_table, write_atomic

    n = grid.size
    settings = dict(grid.settings.__dict__)
    chash = content_hash(spec.text, grid)
    staging = staging_dir(out)
    if resume and not staging.is_dir():
        prior = _output_state(out)
        if prior and prior.get("content_hash") is not None:
            if prior["content_hash"] != chash:
                raise ValidationError("resume", str(spec.path), f"{out} was written by a different "
                                      f"sweep (content hash {str(prior['content_hash'])[:12]} != "
                                      f"{chash[:12]}); run without --resume to replace it")
            rows, failed, unsettled, failures = _tally(out)  # already complete: nothing to do
            chunks = int(prior.get("chunks", 1))
            return SweepSummary(out, rows, failed, 0, chunks, 0.0, unsettled, chunks,
                                prior.get("layout", "file"), chash, "none", failures)
    staging.mkdir(parents=True, exist_ok=True)
    with _locked(staging):
        manifest = _read_manifest(staging)
        parts = _parts_in(staging)
        if manifest is None and parts:
            raise ValidationError("output", str(staging), "holds parts but no readable _manifest.json; "
                                  "delete the folder to start over")
        if manifest is not None and parts and not resume:
            raise ValidationError("output", str(out), f"an interrupted run of this output exists in "
                                  f"{staging} ({len(parts)} of {manifest.get('chunks', '?')} parts); "
                                  "rerun with --resume to finish it, or delete that folder to start over")
        if manifest is not None and resume:
            if manifest.get("content_hash") != chash:
                raise ValidationError("resume", str(spec.path), "the sweep changed since the interrupted "
                                      f"run in {staging} (content hash {chash[:12]} != "
                                      f"{str(manifest.get('content_hash'))[:12]}: the sweep file, a system "
                                      "file it names, or the dytem_fast version differs); restore it, or "
                                      "delete that folder to start over")
            plan = Plan(n, int(manifest["chunk_points"]), chash)
        else:  # a fresh start (a folder without complete parts holds nothing to keep)
            plan = Plan(n, int(chunk_points or default_chunk_points(n)), chash)
            _write_json_atomic({"format": FORMAT, "content_hash": chash, "run_key": plan.key,
                                "points": n, "chunk_points": plan.chunk_points, "chunks": plan.chunks,
                                "sweep_path": str(spec.path), "title": spec.title,
                                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())},
                               staging / MANIFEST)
        if layout == "auto":
            layout = "file" if n <= SINGLE_FILE_MAX_POINTS else "dataset"
        for tmp in staging.glob(".*.tmp"):  # left by a killed writer
            _remove(tmp)
        expected = {plan.part_name(i) for i in range(plan.chunks)}
        for p in _parts_in(staging):  # a part of another chunking cannot be trusted
            if p.name not in expected:
                _remove(p)
        todo, skipped = [], 0
        for i in range(plan.chunks):
            p = staging / plan.part_name(i)
            if p.exists() and part_ok(p, plan, i):
                skipped += 1
            else:
                _remove(p)  # half written or foreign: recomputed
                todo.append(i)
        cats = _categories(grid)
        done_points = [n - sum(plan.rows(i).size for i in todo)]
        lock = threading.Lock()

        def on_points(k: int) -> None:
            if k and progress is not None:
                with lock:
                    done_points[0] += k
                    progress(done_points[0], n)

        computed = [0]

        def on_done(i: int, red, status) -> None:
            rows = plan.rows(i)
            df = chunk_frame(grid, rows, red, status, cats)
            extra = {"content_hash": plan.content_hash, "run_key": plan.key, "chunk": i,
                     "chunks": plan.chunks, "chunk_points": plan.chunk_points, "points": n,
                     "sweep_path": str(spec.path)}
            write_atomic(to_table(df, spec.text, settings, extra), staging / plan.part_name(i))
            computed[0] += 1

        if progress is not None:
            progress(done_points[0], n)
        name = "none"
        if todo and backend is None:
            _run_threads(grid, plan, todo, threads, on_done, on_points)
            name = "threads"
        elif todo:
            def on_chunk(i, red, status):
                on_done(i, red, status)
                on_points(plan.rows(i).size)

            backend.run(grid, plan, todo, threads=threads, on_done=on_chunk)
            name = backend.name
        missing = [i for i in range(plan.chunks) if not (staging / plan.part_name(i)).exists()]
        if missing:
            raise IncompleteSweep(f"{len(missing)} of {plan.chunks} parts were not written (first: "
                                  f"chunk {missing[0]}); rerun with --resume to compute them")
        _finalize(staging, out, plan, layout)
    rows, failed, unsettled, failures = _tally(out)
    return SweepSummary(out, rows, failed, computed[0], skipped, 0.0, unsettled, plan.chunks,
                        layout, chash, name, failures)


def iter_parts(path: str | Path) -> Iterable[Path]:
    """The part files of a dataset folder (or staging folder), in grid order."""
    return _parts_in(Path(path))
