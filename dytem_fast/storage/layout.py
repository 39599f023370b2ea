"""What a sweep's store is made of: the file names, the store format, the plan that cuts
a grid into chunks (:class:`Plan`) and the chunk sizes, with no I/O (the layout on
disk is described in :mod:`dytem_fast.store`)."""

from __future__ import annotations

import functools
import hashlib
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np



FORMAT = 3  # 3: run metadata once in _common_metadata, parts carry only their identity


#: the store formats whose finished outputs are read and verified (2: every part carried
#: the run's metadata and pandas' column types)
READ_FORMATS = (2, 3)


#: how often the manifest is rewritten while parts arrive, s (and once at the end): a
#: part written since is found by its name and verified by its own checksum on resume.
#: Every rewrite writes every part's entry (25 ms for 4600 parts): at 1 s it was most of
#: the client's CPU per task of a long cluster run (issue 17)
MANIFEST_SAVE_S = 5.0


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

    @functools.cached_property
    def key(self) -> str:
        """16 hex digits of the content hash and the chunk size (computed once: every
        part name holds it, a few a part on the client's loop)."""
        raw = f"{self.content_hash}:{self.chunk_points}".encode()
        return hashlib.sha256(raw).hexdigest()[:16]

    def rows(self, i: int) -> np.ndarray:
        return np.arange(i * self.chunk_points, min((i + 1) * self.chunk_points, self.points),
                         dtype=np.int64)

    def span(self, i: int) -> tuple[int, int]:
        """(first, end) grid rows of chunk ``i``: ``rows(i)`` without the array."""
        return i * self.chunk_points, min((i + 1) * self.chunk_points, self.points)

    def part_name(self, i: int) -> str:
        return f"part-{i:06d}-{self.key}.parquet"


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


#: single-core seconds of work (at REFERENCE_POINT_S a reference point) that a chunk on
#: local threads holds at least: each chunk costs a fixed time (its tail, where threads
#: wait for the last block, and its part written, read back, checked and merged), about
#: 30 ms on the 2-core machine: 0.19 s of the 0.78 s that bench_scale's 2000-point grid
#: took through run_sweep in four chunks of 500 points, 0.08 s in one. Not more: a
#: Ctrl-C loses the chunk in flight (the main job, 726 points, stays two chunks)
LOCAL_CHUNK_S = 2.0


def local_chunk_points(points: int, point_s: float) -> int:
    """Points per chunk on local threads: :func:`default_chunk_points`, but at least
    LOCAL_CHUNK_S single-core seconds of work at ``point_s`` seconds a point (the
    reference estimate from the sweep's work units, not a timing, so that a fresh run's
    chunking is a function of the sweep alone), and at most 20000 points."""
    by_time = math.ceil(LOCAL_CHUNK_S / point_s) if point_s > 0.0 else 0
    return int(max(default_chunk_points(points), min(20_000, by_time)))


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


# --------------------------------------------------------------------- the parts
def staging_dir(output: Path) -> Path:
    return output.with_name(output.name + ".parts")


def part_identity(plan: "Plan") -> dict:
    """What a part of ``plan`` carries as metadata besides its data checksums (plus its
    ``chunk``): the store format and the run it belongs to."""
    return {"store_format": FORMAT, "content_hash": plan.content_hash, "run_key": plan.key,
            "chunks": plan.chunks, "chunk_points": plan.chunk_points, "points": plan.points}


class Damaged(Exception):
    """A part or output that fails a check; the message says what is wrong."""


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)
