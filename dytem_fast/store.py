"""Chunked, resumable sweeps written as Parquet parts: the one entry point of ``dytem sweep``.

:func:`run_sweep` cuts the grid into *chunks* of consecutive grid rows, runs them on
local threads or on a Dask cluster (:mod:`dytem_fast.backends.dask`), and writes every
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
  ``point`` column (int64, the grid row number; of a run-up / run-down, the row of the
  run: chains x speeds, :mod:`dytem_fast.runup`) and are in grid order;
  :func:`dytem_fast.results.read_results` reads both.

The *content hash* covers the sweep file text, the package version, the run settings
and what the grid is built from (every case's own kernel inputs: its system, mesh table,
model and method; the varied parameters and their values; the speeds and the labels:
:func:`dytem_fast.storage.parts.content_hash`), so a system file named by the sweep that
changed also counts as a changed sweep. A resume of a changed sweep is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Callable

import numpy as np

from .backends.base import IncompleteSweep
from .backends.jobs import job_of
from .config import check_grid_size
from .errors import ValidationError
from .storage.layout import (Damaged, FORMAT, LAYOUTS, MANIFEST, MANIFEST_SAVE_S, Plan,
                             REFERENCE_POINT_S, SINGLE_FILE_MAX_POINTS, SweepSummary,
                             cluster_chunk_points, default_chunk_points, local_chunk_points,
                             part_identity, staging_dir)
from .storage.folders import _is_ours, _mark, _remove, _remove_ours, check_inside, check_output
from .storage.parts import (_categories, _entry, _meta_intact, _part_rows, _systems_provenance,
                            check_part, common_table, content_hash, read_common, write_common)
from .storage.manifest import (_locked, _old_format, _parts_in, _plan_from_parts, _read_manifest,
                               _write_json_atomic, validate_manifest)
from .storage.estimate import (ConfirmationRequired, Estimate, REFERENCE_CYCLES, _points_done,
                               estimate, memory_estimate, work_units)
from .storage.merge import _finalize, _output_state, _tally, _unpack
from .storage.verify import verify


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
    chunk_points: grid rows per part (default: on local threads
      :func:`~dytem_fast.storage.layout.local_chunk_points`, 1/256 of the grid but at
      least about 2 s of reference work; on Dask at most a quarter of the points per Dask
      thread; a continuation's or run-up's whole lines; a resumed run keeps the chunking
      it started with).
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
    out = _output_path(spec, output, allow_outside, force)
    _check_options(spec, layout, chunk_points, threads)
    n = run_points(spec)
    work = work_units(spec) * (n // spec.n_points)  # a run-up and run-down: twice the grid's
    limit = MAX_POINTS_WITHOUT_CONFIRMATION if limit is None else int(limit)
    from .backends import connect

    backend = connect(scheduler, security=security, notify=notify)
    try:
        est = None
        if n > limit or work > limit:  # many points, or few of much work each
            cores = threads or backend.cores() if scheduler is None else backend.cores()
            est = _estimate(spec, n, cores, n - _points_done(out, n) if resume else None)
            if confirm is None or not confirm(est):
                raise ConfirmationRequired(
                    "grid", n, f"{est}; above the limit of {limit} points (of {REFERENCE_CYCLES} "
                               "mesh cycles each) without confirmation (pass --yes to start)")
        grid, job = job_of(spec)
        chunk_points = _chunk_points(n, job, backend, scheduler, threads, est, chunk_points, work)
        summary = _execute(spec, grid, job, out, backend, threads, resume, progress, chunk_points,
                           layout, force, notify)
    finally:
        backend.close()
    summary.wall_s = time.perf_counter() - t_start
    return summary


def run_points(spec) -> int:
    """The points a sweep runs, what the confirmation limit counts and the store chunks:
    the grid's, or for a run-up / run-down its chains x speeds (a "both" sweep runs
    every speed twice)."""
    if spec.march is None:
        return spec.n_points
    from .options import check_march

    return spec.n_points * len(check_march(spec.march, spec.rpm))


def _estimate(spec, n: int, cores: int, todo: int | None) -> Estimate:
    """The timed estimate of the sweep's ``n`` points (:func:`estimate` times the grid's
    points; a run-up / run-down runs each of them once per direction, on at most one
    core per chain)."""
    if n == spec.n_points:
        return estimate(spec, cores=cores, todo=todo)
    chains = n // spec.rpm.size
    est = estimate(spec, cores=min(cores, chains), todo=todo)
    left = n if todo is None else todo
    return dataclasses.replace(est, points=n, seconds=est.per_point_s * left / est.cores,
                               memory_bytes=memory_estimate(spec, est.cores, points=n))


def _output_path(spec, output, allow_outside: bool, force: bool) -> Path:
    """The output path, checked: a .parquet name in a real folder, inside the sweep
    file's folder or the current one (where the sweep file names it), and ours to replace."""
    out = Path(output) if output is not None else Path(spec.output)
    if out.suffix != ".parquet":
        raise ValidationError("output", str(out), "results are written as a .parquet file (or dataset folder)")
    # the real folder: "a/../b" must not create "a" on the way (mkdir of the parents)
    out = Path(os.path.realpath(out.absolute().parent)) / out.name
    if output is None and not allow_outside:
        check_inside(out, spec.path)
    check_output(out, force=force)
    return out


def _check_options(spec, layout: str, chunk_points, threads) -> None:
    if layout not in LAYOUTS:
        raise ValidationError("layout", layout, f"must be one of {', '.join(LAYOUTS)}")
    if spec.continuation is not None and layout == "dataset":
        raise ValidationError("layout", layout, 'a sweep by shooting (start = "shooting") is '
                              "written as one file (its rows are few): file or auto")
    if chunk_points is not None and (isinstance(chunk_points, bool) or not isinstance(chunk_points, (int, np.integer))
                                     or chunk_points < 1):
        raise ValidationError("chunk_points", chunk_points, "must be a whole number >= 1")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1):
        raise ValidationError("threads", threads, "must be a whole number >= 1")
    check_grid_size(spec.n_points)  # the rule of load_sweep (a spec may also be built in code)


def _chunk_points(n: int, job, backend, scheduler, threads, est, chunk_points,
                  work: float) -> int:
    """Points per chunk of a run of ``n`` points (``work``: their work units): as given,
    else on local threads :func:`local_chunk_points`, on a cluster from its size and the
    task time. A continuation's chunk is a whole number of lines, a run-up / run-down's
    of chains (the given size rounded up; on a cluster, one line a task: each line is
    sequential along speed)."""
    line = getattr(job, "line_points", None)
    if line is not None:
        if chunk_points is None:
            lines = 1 if scheduler is not None else _lines_per_chunk(job, threads or backend.cores())
            return min(n, line * lines)
        return min(n, line * math.ceil(int(chunk_points) / line))
    if chunk_points is not None:
        return chunk_points
    reference_s = REFERENCE_POINT_S * work / max(1, n)  # a point's single-core seconds
    if scheduler is None:
        return local_chunk_points(n, reference_s)
    point_s = est.per_point_s if est is not None else reference_s
    slots = backend.slots()
    per_task = max(1, backend.cores() // slots) if threads is None else int(threads)
    return cluster_chunk_points(n, slots, point_s, threads_per_task=per_task)


def _lines_per_chunk(job, threads: int) -> int:
    """Lines of a chunk on local threads. A continuation: enough branch tasks to keep the
    cores busy (continuation.SEGMENT_TASKS), a function of the grid only. A run-up /
    run-down: a chain per thread (a chain runs on one; the rows do not depend on the
    chunking, and a resume keeps the chunking it started with)."""
    if hasattr(job, "chains"):  # a run-up / run-down (MarchJob): its chains are its lines
        return max(1, int(threads))
    from .continuation import SEGMENT_TASKS

    per_line = len(job.run.directions) * job.run.segments
    return max(1, math.ceil(SEGMENT_TASKS / per_line))


def _execute(spec, grid, job, out: Path, backend, threads, resume: bool, progress, chunk_points,
             layout: str, force: bool, notify: Callable[[str], None]) -> SweepSummary:
    """The run proper: the staging folder, the plan, the parts still to compute (on
    ``backend``), the merge."""
    n = grid.size
    chash = content_hash(spec.text, grid)
    staging = staging_dir(out)
    if resume and not staging.exists():
        done = _resume_output(spec, out, staging, n, chash, force, notify, job.kind)
        if isinstance(done, SweepSummary):
            return done
        if done is not None and layout == "auto":  # repaired in the layout it was written in
            layout = done
    _open_staging(staging, force)
    with _locked(staging):
        plan, entries = _plan_of(spec, out, staging, resume, n, chash, chunk_points, job.kind, notify)
        if layout == "auto":
            layout = "file" if n <= SINGLE_FILE_MAX_POINTS or job.kind != "grid" else "dataset"
        book = _Book(staging, plan, entries, progress, {
            "format": FORMAT, "content_hash": chash, "run_key": plan.key, "points": n,
            "chunk_points": plan.chunk_points, "chunks": plan.chunks,
            **({} if job.kind == "grid" else {"kind": job.kind}),
            "sweep_path": str(spec.path), "title": str(spec.title),
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "parts": entries})
        _drop_strays(staging, plan, entries)
        cats = _categories(grid)
        schema = _write_common(spec, grid, job, plan, cats, book)
        todo, skipped = _todo(staging, plan, entries, schema, notify)
        book.save(True)
        name = _compute(book, backend, job, grid, todo, threads, cats)
        for note in _finalize(staging, out, plan, layout, entries, book.save, force,
                              (schema, json.loads(schema.metadata[b"dytem_fast"])), job):
            notify(note)
    rows, failed, unsettled, failures = _tally(out)
    return SweepSummary(out, rows, failed, book.computed, skipped, 0.0, unsettled, plan.chunks,
                        layout, chash, name, failures)


def _resume_output(spec, out: Path, staging: Path, n: int, chash: str, force: bool,
                   notify: Callable[[str], None], kind: str):
    """A resume without a staging folder: the finished output's summary where it is
    complete and intact (nothing to do); else, where it is this sweep's but damaged, it
    is cut back into a staging folder of the parts that verify and the layout it was
    written in is returned; None where there is nothing to keep."""
    prior = _output_state(out)
    if prior and not _meta_intact(prior):  # cannot say which sweep: computed anew
        notify(f"{out}: its dytem_fast metadata fail their checksum; recomputing it")
        prior = None
    if not prior or prior.get("content_hash") is None:
        return None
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
    layout = "dataset" if out.is_dir() else "file"
    _unpack(out, staging, prior, n, chash, force, kind)
    return layout


def _open_staging(staging: Path, force: bool) -> None:
    """The staging folder, created and marked as ours (a foreign one replaced with
    ``force`` only)."""
    if (staging.exists() or staging.is_symlink()) and not _is_ours(staging):
        if not force:  # check_output refused it already; kept for library callers
            raise ValidationError("output", str(staging), "exists and was not created by dytem sweep")
        _remove_ours(staging, force=True) if staging.is_dir() and not staging.is_symlink() else staging.unlink()
    staging.mkdir(parents=True, exist_ok=True)
    _mark(staging)


def _plan_of(spec, out: Path, staging: Path, resume: bool, n: int, chash: str, chunk_points,
             kind: str, notify: Callable[[str], None]) -> tuple[Plan, dict]:
    """(the plan, the manifest's part entries) of this run: an interrupted run's (a
    resume; refused where the sweep changed), rebuilt from its parts where its manifest
    is damaged, else a fresh one."""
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
        plan = _plan_from_parts(staging, n, chash, kind)
    if plan is None:  # a fresh start (a folder without parts holds nothing to keep)
        plan = Plan(n, int(chunk_points or default_chunk_points(n)), chash, kind)
    return plan, entries


class _Book:
    """The bookkeeping of a run: the manifest (saved at most every MANIFEST_SAVE_S), the
    parts as they arrive, the points done. Called from the backend's threads."""

    def __init__(self, staging: Path, plan: Plan, entries: dict, progress, manifest: dict):
        self.staging, self.plan, self.entries, self.manifest = staging, plan, entries, manifest
        self.progress = progress
        self.lock = threading.Lock()
        self.saved = -math.inf
        self.computed = 0
        self.done_points = 0

    def save(self, now: bool = False) -> None:
        """The manifest, at most every MANIFEST_SAVE_S (a part written since is found by
        name and verified by its own checksum on resume); ``now``: at once."""
        with self.lock:
            if now or time.monotonic() - self.saved >= MANIFEST_SAVE_S:
                _write_json_atomic(self.manifest, self.staging / MANIFEST)
                self.saved = time.monotonic()

    def on_points(self, k: int) -> None:
        if k and self.progress is not None:
            with self.lock:
                self.done_points += k
                self.progress(self.done_points, self.plan.points)

    def on_part(self, i: int, data: bytes) -> None:
        """Store the Parquet bytes of part ``i`` (encoded here or on a worker)."""
        from .results import write_bytes_atomic

        path = write_bytes_atomic(data, self.staging / self.plan.part_name(i))
        entry = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data),
                 "rows": self._rows(i, data)}
        with self.lock:
            self.entries[path.name] = entry
        self.save()
        self.computed += 1

    def _rows(self, i: int, data: bytes) -> int:
        """The manifest's row count of part ``i``: a grid's is its chunk's points, as the
        manifest's check requires (the part's own rows are checked against its grid
        rows before it is kept or merged, :func:`check_part`), so its footer is not
        parsed on the client's loop (0.3-0.9 ms a part, issue 17); a continuation's (a
        row per branch) is read from the footer."""
        if self.plan.kind == "grid":
            first, end = self.plan.span(i)
            return end - first
        return _part_rows(data)


def _drop_strays(staging: Path, plan: Plan, entries: dict) -> None:
    """Remove what a killed writer left (temporary files) and the parts of another
    chunking (they cannot be trusted), and forget their entries."""
    for tmp in staging.glob(".*.tmp"):
        _remove(tmp)
    expected = {plan.part_name(i) for i in range(plan.chunks)}
    for p in _parts_in(staging):
        if p.name not in expected:
            _remove(p)
    for name in list(entries):
        if name not in expected:
            entries.pop(name)


def _write_common(spec, grid, job, plan: Plan, cats: dict, book: _Book):
    """Write the schema and the run's metadata, once (rewritten by every start: they are
    this sweep's, whose content hash the parts carry); returns the schema as read back
    (dictionaries: int32)."""
    settings, run_extra = job.run_meta(dict(grid.settings.__dict__), dict(spec.settings))
    common = common_table(grid, cats, {
        "sweep": spec.text, "settings": settings, "systems": _systems_provenance(spec),
        **part_identity(plan), "sweep_path": str(spec.path), "title": str(spec.title),
        **run_extra}, job)
    book.manifest["common"] = write_common(book.staging, common)
    schema, _ = read_common(book.staging, book.manifest["common"])
    return schema


def _todo(staging: Path, plan: Plan, entries: dict, schema,
          notify: Callable[[str], None]) -> tuple[list[int], int]:
    """(the chunks to compute, the chunks kept): a part on disk is kept where it passes
    every check (:func:`check_part`), else removed and recomputed."""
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
    return todo, skipped


def _compute(book: _Book, backend, job, grid, todo: list[int], threads, cats: dict) -> str:
    """Run the chunks ``todo`` on ``backend``; returns its name ("none": nothing to
    compute). Raises :class:`IncompleteSweep` where a part is missing after it."""
    plan = book.plan
    book.done_points = plan.points - sum(plan.rows(i).size for i in todo)
    if book.progress is not None:
        book.progress(book.done_points, plan.points)
    name = "none"
    try:
        if todo:
            backend.run(job, grid, plan, todo, threads=threads, on_part=book.on_part,
                        on_points=book.on_points, categories=cats, identity=part_identity(plan))
            name = backend.name
    finally:  # the parts written, also those of an interrupted run
        book.save(True)
    missing = [i for i in range(plan.chunks) if not (book.staging / plan.part_name(i)).exists()]
    if missing:
        raise IncompleteSweep(f"{len(missing)} of {plan.chunks} parts were not written (first: "
                              f"chunk {missing[0]}); rerun with --resume to compute them")
    return name
