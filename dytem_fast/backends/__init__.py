"""Where the chunks of a sweep run: a :class:`~dytem_fast.backends.base.Backend` runs
chunk tasks (:mod:`dytem_fast.backends.jobs`) and hands each finished part's Parquet
bytes back to :func:`dytem_fast.store.run_sweep`, which writes them.

* :mod:`~dytem_fast.backends.threads`: this machine's threads (the default);
* :mod:`~dytem_fast.backends.dask`: a Dask cluster (``--scheduler``).

:func:`connect` picks one from the ``scheduler`` argument."""

from __future__ import annotations

from .base import Backend, IncompleteSweep

__all__ = ["Backend", "IncompleteSweep", "connect"]


def connect(scheduler: str | None, *, security: dict | None = None, notify=None) -> Backend:
    """The backend of ``scheduler``: None for local threads, else a Dask scheduler
    (``local``, ``local:N``, ``tcp://HOST:PORT``, ``tls://HOST:PORT``)."""
    if scheduler is None:
        from .threads import ThreadBackend

        return ThreadBackend()
    from . import dask

    return dask.connect(scheduler, security=security, notify=notify)
