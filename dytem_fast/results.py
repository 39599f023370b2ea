"""Parquet results: typed columns, units and provenance in the file metadata, atomic writes.

A results file is a Parquet file (or a folder of Parquet parts, a dataset) whose schema
metadata key ``dytem_fast`` holds JSON::

    {"version": "0.1.0", "units": {column: unit}, "sweep": "<sweep file text>",
     "settings": {...}, "created": "2026-12-12T23:59:00Z"}

pandas, polars, DuckDB and pyarrow read the columns directly; :func:`read_results`
also restores ``DataFrame.attrs["units"]``, ``["sweep"]`` and ``["settings"]``.
Writes go to a temporary file in the same folder and are moved into place with
``os.replace``, so a crash never leaves a half-written file under the final name.
"""

from __future__ import annotations

import json
import os
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import pandas as pd

from . import __version__
from .errors import ValidationError

META_KEY = b"dytem_fast"


def _metadata(df: pd.DataFrame, sweep_text: str | None, settings: dict | None,
              extra: dict | None) -> bytes:
    meta = {
        "version": __version__,
        "units": dict(df.attrs.get("units", {})),
        "sweep": sweep_text if sweep_text is not None else df.attrs.get("sweep"),
        "settings": settings if settings is not None else df.attrs.get("settings", {}),
        "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
    }
    if extra:
        meta.update(extra)
    return json.dumps(meta, default=str).encode()


def to_table(df: pd.DataFrame, sweep_text: str | None = None, settings: dict | None = None,
             extra: dict | None = None):
    """The DataFrame as a pyarrow Table with the package metadata attached."""
    import pyarrow as pa

    plain = df.copy()
    plain.attrs = {}
    table = pa.Table.from_pandas(plain, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[META_KEY] = _metadata(df, sweep_text, settings, extra)
    return table.replace_schema_metadata(meta)


def write_atomic(table, path: str | Path) -> Path:
    """Write a pyarrow Table to ``path`` through a temporary file and ``os.replace``."""
    import pyarrow.parquet as pq

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_results(df: pd.DataFrame, path: str | Path, *, sweep_text: str | None = None,
                  settings: dict | None = None) -> Path:
    """Write a result table to one Parquet file, atomically, with units and provenance."""
    path = Path(path)
    if path.suffix != ".parquet":
        raise ValidationError("output", str(path), "results are written as a .parquet file")
    return write_atomic(to_table(df, sweep_text, settings), path)


def read_metadata(path: str | Path) -> dict:
    """The ``dytem_fast`` metadata of a results file or dataset folder ({} if none)."""
    import pyarrow.parquet as pq

    path = Path(path)
    files = sorted(path.glob("*.parquet")) if path.is_dir() else [path]
    if not files:
        return {}
    raw = (pq.read_schema(files[0]).metadata or {}).get(META_KEY)
    return json.loads(raw) if raw else {}


def read_results(path: str | Path) -> pd.DataFrame:
    """Read a results file (or a dataset folder of parts) into a DataFrame with
    ``attrs["units"]``, ``attrs["sweep"]`` and ``attrs["settings"]``."""
    import pyarrow.dataset as ds

    path = Path(path)
    if not path.exists():
        raise ValidationError("results", str(path), "file not found")
    if path.is_dir():
        files = sorted(str(p) for p in path.glob("*.parquet"))
        if not files:
            raise ValidationError("results", str(path), "folder holds no .parquet part")
        df = ds.dataset(files, format="parquet").to_table().to_pandas()
    else:
        try:
            df = ds.dataset(str(path), format="parquet").to_table().to_pandas()
        except Exception as exc:
            raise ValidationError("results", str(path), f"is not a readable Parquet file ({exc})") from None
    meta = read_metadata(path)
    df.attrs["units"] = meta.get("units", {})
    df.attrs["sweep"] = meta.get("sweep")
    df.attrs["settings"] = meta.get("settings", {})
    df.attrs["version"] = meta.get("version")
    df.attrs["results_path"] = str(path)
    for key in ("content_hash", "sweep_path"):  # provenance of figures (dytem_fast.plots)
        if meta.get(key):
            df.attrs[key] = meta[key]
    if "jump_speeds" in meta:  # continuation sweeps (dytem_fast.continuation)
        df.attrs["jump_speeds"] = meta["jump_speeds"]
    return df
