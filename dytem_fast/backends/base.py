"""The contract between :func:`dytem_fast.store.run_sweep` and the machines that compute
its chunks, and the error both raise when chunks are missing."""

from __future__ import annotations

from typing import Callable, Protocol, runtime_checkable


class IncompleteSweep(RuntimeError):
    """Some chunks could not be computed (e.g. they failed on the cluster); every other
    chunk is written, and a run with ``resume=True`` computes the missing ones."""


@runtime_checkable
class Backend(Protocol):
    """Runs chunk tasks of a sweep and hands their parts back.

    ``name`` is reported in :class:`~dytem_fast.store.SweepSummary` (``"threads"``,
    ``"dask local:2"``...). ``cores()`` and ``slots()`` size the estimate and the
    chunks (cores of the machines; tasks that can run at once)."""

    name: str

    def cores(self) -> int: ...

    def slots(self) -> int: ...

    def run(self, job, grid, plan, todo: list[int], *, threads: int | None,
            on_part: Callable[[int, bytes], None], on_points: Callable[[int], None],
            categories: dict, identity: dict) -> None:
        """Compute the chunks ``todo`` of ``plan`` (each: ``job`` over the grid rows
        ``plan.rows(i)`` of ``grid``, encoded by
        :func:`~dytem_fast.backends.jobs.encode_part` with ``identity`` and the chunk
        number) and call ``on_part(i, parquet_bytes)`` as each finishes (from one thread
        at a time), ``on_points(k)`` as k more points are done. Ctrl-C (KeyboardInterrupt)
        ends the run with the parts finished so far handed over; chunks that fail raise
        :class:`IncompleteSweep` after all the others are done."""

    def close(self) -> None: ...
