"""What one chunk of a sweep computes, the same on a local thread and on a Dask worker:
the chunk's rows of the results table and the Parquet bytes of its part.

Three kinds of sweep, one chunk protocol (:class:`GridJob`, :class:`ContinuationJob`,
:class:`MarchJob`):

* ``GridJob``: a time-marching grid, one row per grid point
  (:func:`dytem_fast.sweeper.run_grid`, :func:`dytem_fast.sweeper.results_frame`);
* ``ContinuationJob``: a sweep by shooting, continued along speed
  (:func:`dytem_fast.continuation.sweep_lines`); a chunk is a run of whole *lines*
  (one system variant, every speed: ``chunk_points`` is a multiple of the speeds per
  line), and a line has a row per branch at each speed (up, down, middle), so a part
  holds several rows per grid point. Every line is swept on its own, so a chunk's rows
  are those the whole sweep gives for its lines, bit for bit, whatever the chunking.
  The jump speeds and branch ends of a chunk's lines travel in its part's metadata and
  are joined, in grid order, into the merged file's metadata.

* ``MarchJob``: a time-marched run-up / run-down (:mod:`dytem_fast.runup`); its grid
  has a point per row of the run (a "both" sweep visits every speed twice), so it is
  stored as a grid; a chunk is a run of whole *chains* (one system variant, every
  speed, one direction), each chain run on its own from its first speed, so a chunk's
  rows are those of the whole sweep, bit for bit, whatever the chunking.

Each part has a leading ``point`` column (int64, the grid row of the row).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

#: part metadata of a continuation chunk that the merge joins into the file's metadata
CONTINUATION_LISTS = ("jump_speeds", "branch_ends")


def _with_point(df, points: np.ndarray, categories: dict):
    """``df`` with its label columns typed by the whole grid's ``categories`` and a
    leading ``point`` column (every part then has the same schema)."""
    for col, cats in categories.items():
        df[col] = df[col].cat.set_categories(cats)
    units = dict(df.attrs.get("units", {}))
    df.insert(0, "point", np.asarray(points, dtype=np.int64))
    df.attrs["units"] = {"point": "-", **units}
    return df


def part_frame(sub, rows: np.ndarray, red: np.ndarray, status: np.ndarray, categories: dict):
    """The result rows of a time-marching chunk from its own grid ``sub`` (its point j
    is grid row rows[j]), typed exactly as results_frame of the whole grid, with a
    leading ``point`` column."""
    from ..sweeper import results_frame

    df = results_frame(sub, red, status)
    if len(df) != rows.size:
        raise RuntimeError(f"chunk of {rows.size} points returned {len(df)} rows")
    return _with_point(df, rows, categories)


def encode_part(df, identity: dict) -> bytes:
    """The Parquet bytes of a part: its columns, and as metadata only ``identity`` and
    the data checksums (no pandas metadata: the column types are in _common_metadata)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..results import with_metadata

    table = pa.Table.from_pandas(df, preserve_index=False).replace_schema_metadata(None)
    sink = pa.BufferOutputStream()
    pq.write_table(with_metadata(table, identity), sink)
    return sink.getvalue().to_pybytes()


def _ticks(on_points: Callable[[int], None] | None, per_point: int = 1):
    """A ``progress(done, total)`` callback that reports points done since the last call
    to ``on_points`` (``per_point`` ticks a point)."""
    if on_points is None:
        return None
    last = [0]

    def prog(done, total):
        pts = done // per_point
        on_points(pts - last[0])
        last[0] = pts

    return prog


@dataclass(frozen=True)
class GridJob:
    """A time-marching grid: one row per grid point."""

    kind: str = "grid"

    def chunk_grid(self, grid, rows: np.ndarray):
        """The grid a thread or a worker computes chunk ``rows`` from: only the variants
        of those rows (of a lazy grid: built now, from the spec)."""
        return grid.chunk(rows)

    def compute(self, sub, rows: np.ndarray, *, threads: int, categories: dict,
                stop: threading.Event | None = None, stop_flag: np.ndarray | None = None,
                on_points: Callable[[int], None] | None = None):
        """(the chunk's rows, extra part metadata), or None where it was interrupted."""
        from ..sweeper import run_grid

        red, status = run_grid(sub, threads=threads, progress=_ticks(on_points), stop=stop,
                               stop_flag=stop_flag)
        if stop is not None and (stop.is_set() or (status < 0).any()):
            return None
        return part_frame(sub, rows, red, status, categories), {}

    def empty_frame(self, grid, categories: dict):
        """The rows of no point: the schema of every part."""
        none = np.zeros(0, dtype=np.int64)
        return part_frame(grid.chunk(none), none,
                          np.zeros((0, grid.settings.reduction_size)), none, categories)

    def run_meta(self, settings: dict, given: dict) -> tuple[dict, dict]:
        """(the settings written to the file, extra run metadata); ``settings``: all the
        run's settings, ``given``: those the sweep file gave."""
        return settings, {}

    def joined_meta(self, part_metas: list[dict]) -> dict:
        """Run metadata joined from the parts' metadata (in chunk order)."""
        return {}


@dataclass(frozen=True)
class ContinuationJob:
    """A sweep by shooting and continuation: ``run`` is the
    :class:`~dytem_fast.continuation.ContinuationRun` without its grid (what a task
    carries), ``options`` the sweep file's continuation settings (direction, middle,
    segments, shooting), written to the file's metadata."""

    run: object
    options: dict = field(default_factory=dict)
    kind: str = "continuation"

    @classmethod
    def of(cls, run, options: dict) -> "ContinuationJob":
        return cls(replace(run, grid=None), dict(options))

    @property
    def line_points(self) -> int:
        """Grid points of a line: a chunk holds a whole number of lines."""
        return int(self.run.n_rpm)

    def chunk_grid(self, grid, rows: np.ndarray):
        return grid.chunk(rows)

    def compute(self, sub, rows: np.ndarray, *, threads: int, categories: dict,
                stop: threading.Event | None = None, stop_flag: np.ndarray | None = None,
                on_points: Callable[[int], None] | None = None):
        from ..continuation import sweep_lines

        per_point = len(self.run.directions)
        df = sweep_lines(self.run, sub, threads=threads, stop=stop,
                         progress=_ticks(on_points, per_point))
        if stop is not None and stop.is_set():
            return None
        extra = {key: df.attrs[key] for key in CONTINUATION_LISTS}
        points = rows[0] + np.asarray(df.attrs["grid_rows"], dtype=np.int64)
        df.attrs = {"units": df.attrs["units"]}  # the rest is in memory only, or in extra
        return _with_point(df, points, categories), extra

    def empty_frame(self, grid, categories: dict):
        from ..continuation import empty_frame

        return _with_point(empty_frame(grid), np.zeros(0, np.int64), categories)

    def run_meta(self, settings: dict, given: dict) -> tuple[dict, dict]:
        # as dytem sweep wrote them before the store ran continuation sweeps
        return {**given, **self.options}, {"continuation": self.options}

    def joined_meta(self, part_metas: list[dict]) -> dict:
        return {key: [e for m in part_metas for e in m.get(key, [])] for key in CONTINUATION_LISTS}


def job_of(spec):
    """(the grid, the job) of a sweep spec (validates everything)."""
    if spec.continuation is not None:
        from ..continuation import plan_continuation

        cont = spec.continuation
        settings = dict(spec.settings)
        run = plan_continuation(spec.systems, spec.rpm, vary=spec.vary, method=spec.methods,
                                model=spec.models, direction=cont["direction"],
                                middle=cont["middle"], segments=cont["segments"],
                                shooting=cont["shooting"], **settings)
        return run.grid, ContinuationJob.of(run, cont)
    from ..sweeper import build_grid
    from ..options import Settings

    if spec.march is not None:  # issue 12: a run-up / run-down, in whole chains
        from ..runup import plan_march

        grid, chains = plan_march(spec.systems, spec.rpm, spec.march, vary=spec.vary,
                                  settings=Settings(**spec.settings), method=spec.methods,
                                  model=spec.models)
        return grid, MarchJob(chains, spec.march)

    grid = build_grid(spec.systems, spec.rpm, vary=spec.vary, settings=Settings(**spec.settings),
                      method=spec.methods, model=spec.models)
    return grid, GridJob()


def points_match(points: np.ndarray, rows: np.ndarray, kind: str) -> bool:
    """Whether a part's ``point`` column holds the grid rows ``rows`` as its kind of
    sweep does: each once, in order (a grid), or each at least once, in order (a
    continuation: a row per branch)."""
    points = np.asarray(points)
    if kind != "continuation":
        return bool(np.array_equal(points, rows))
    return bool(points.size >= rows.size and np.all(np.diff(points) >= 0)
                and np.array_equal(np.unique(points), rows))


@dataclass(frozen=True)
class MarchJob:
    """A time-marched run-up / run-down: ``chains`` (:class:`dytem_fast.runup.Chains`)
    says how the grid's points (a point per row, in the run's order) form chains;
    ``march`` is the sweep file's setting, written to the file's metadata. Its parts are
    those of a grid (a row per point: ``kind`` "grid"), its chunks whole chains."""

    chains: object
    march: str
    kind: str = "grid"

    @property
    def line_points(self) -> int:
        """Points of a chain: a chunk holds a whole number of chains."""
        return int(self.chains.n_rpm)

    def chunk_grid(self, grid, rows: np.ndarray):
        return grid.subset(rows)

    def compute(self, sub, rows: np.ndarray, *, threads: int, categories: dict,
                stop: threading.Event | None = None, stop_flag: np.ndarray | None = None,
                on_points: Callable[[int], None] | None = None):
        from ..runup import run_chains

        if rows.size % self.line_points or rows.size and rows[0] % self.line_points:
            raise RuntimeError(f"chunk of points {rows[0]}-{rows[-1]} is not whole chains of "
                               f"{self.line_points}")
        red, status = run_chains(sub, self.line_points, threads=threads,
                                 progress=_ticks(on_points), stop=stop, stop_flag=stop_flag)
        if stop is not None and (stop.is_set() or (status < 0).any()):
            return None
        return self._frame(sub, rows, red, status, categories), {}

    def _frame(self, sub, rows, red, status, categories: dict):
        from ..runup import march_frame

        df = march_frame(sub, red, status, self.chains.branch(rows))
        if len(df) != rows.size:
            raise RuntimeError(f"chunk of {rows.size} points returned {len(df)} rows")
        return _with_point(df, rows, categories)

    def empty_frame(self, grid, categories: dict):
        none = np.zeros(0, dtype=np.int64)
        return self._frame(grid.subset(none), none, np.zeros((0, grid.settings.reduction_size)),
                           none, categories)

    def run_meta(self, settings: dict, given: dict) -> tuple[dict, dict]:
        return {**settings, "march": self.march}, {"march": self.march}

    def joined_meta(self, part_metas: list[dict]) -> dict:
        return {}
