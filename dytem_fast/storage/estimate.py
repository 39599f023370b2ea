"""How long and how much work a sweep is, before it runs: the confirmation limit's
work units, the memory estimate and the timed estimate (:class:`Estimate`)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ValidationError
from .layout import REFERENCE_POINT_S, Plan, local_chunk_points, staging_dir
from .manifest import _parts_in, _read_manifest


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


def memory_estimate(spec, threads: int, points: int | None = None) -> float:
    """Bytes a run needs, about: the grid where it is built whole (0.5 kB a point, up to
    sweeper.EAGER_VARIANTS variants; a larger grid is lazy: its chunks are built one at
    a time), the results of the chunk in flight (0.4 kB a point, twice; chunks as on
    local threads, storage.layout.local_chunk_points), the kernel's
    per-thread buffers. ``points``: the run's points where they are not the grid's (a
    run-up and run-down runs every grid point once per direction)."""
    from ..sweeper import EAGER_VARIANTS

    st = settings_of(spec)
    n = spec.n_points if points is None else int(points)
    variants = n / max(1, int(np.asarray(spec.rpm).size))
    grid = n * 0.5e3 if variants <= EAGER_VARIANTS else 0.0
    per_thread = 6 * st.points_per_cycle * 8 + 64e3
    chunk = local_chunk_points(n, REFERENCE_POINT_S * work_units(spec) / max(1, spec.n_points))
    return grid + 2 * chunk * 0.4e3 + threads * per_thread + 200e6


class ConfirmationRequired(ValidationError):
    """A grid above the size limit was not confirmed."""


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
    from ..options import Settings

    return Settings(**spec.settings)


# ----------------------------------------------------------------- the estimate
def _sample_indices(n: int, m: int) -> list[int]:
    return sorted(set(int(round(x)) for x in np.linspace(0, n - 1, min(n, m))))


def estimate(spec, *, cores: int, sample_points: int = 6, todo: int | None = None) -> Estimate:
    """Time a few points of a reduced grid (every system, a few speeds and values of
    each varied parameter) on one thread and extrapolate with ``Grid.cost``; builds no
    full grid, so it is quick for 10^6-point sweeps. ``todo``: the points still to
    compute (a resume), by default all."""
    from ..sweeper import build_grid, run_grid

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
    # estimate itself hours); the time scales with the cycles run. It is timed without
    # Poincare samples (they cost little, benchmarks/bench_poincare.py; 4 recorded cycles
    # could not hold them: a ValidationError)
    sample = dataclasses.replace(full, settle_cycles=min(full.settle_cycles, 20),
                                 record_cycles=min(full.record_cycles, 4), max_steps=None,
                                 poincare=0)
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
