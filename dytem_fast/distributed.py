"""moved to dytem_fast.backends.dask; kept for callers until issue 13 lands."""

from .backends.dask import *  # noqa: F401,F403
from .backends.dask import (DaskBackend as Backend, _chunk_task, _labels_frame,  # noqa: F401
                            connect, is_local_address, label_columns, parse_scheduler,
                            task_labels, task_threads, versions)
