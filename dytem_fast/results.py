"""Parquet results: typed columns, units and provenance in the file metadata, atomic writes.

A results file is a Parquet file (or a folder of Parquet parts, a dataset) whose schema
metadata key ``dytem_fast`` holds JSON::

    {"version": "0.1.0", "units": {column: unit}, "sweep": "<sweep file text>",
     "settings": {...}, "created": "2026-12-12T23:59:00Z"}

In a dataset folder written by ``dytem sweep`` (store format 3) that JSON and pandas'
column types are in its ``_common_metadata`` file, once, and each part carries only its
identity and data checksums (:mod:`dytem_fast.store`).

pandas, polars, DuckDB and pyarrow read the columns directly; :func:`read_results`
also restores ``DataFrame.attrs["units"]``, ``["sweep"]`` and ``["settings"]``.
Writes go to a temporary file in the same folder and are moved into place with
``os.replace``, so a crash never leaves a half-written file under the final name.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from . import __version__
from .errors import ValidationError

META_KEY = b"dytem_fast"
#: the metadata keys of the data checksum (see :func:`table_digest`) and of the
#: metadata's own checksum (see :func:`meta_digest`)
DIGEST_KEY, COLUMN_DIGESTS_KEY, META_DIGEST_KEY = "data_sha256", "column_sha256", "meta_sha256"
#: the file of a dataset folder that holds its schema (with pandas' column types) and the
#: run's metadata, once for all parts (the Parquet convention; readers of the folder skip
#: names that start with "_")
COMMON_METADATA = "_common_metadata"


def meta_digest(meta: dict) -> str:
    """SHA-256 of the dytem_fast metadata (less this digest), as JSON with sorted keys:
    units, settings, the sweep text and the run key must not change unseen either."""
    body = {k: v for k, v in meta.items() if k != META_DIGEST_KEY}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode()).hexdigest()


def provenance() -> dict:
    """Versions and machine of this run (package, numba, numpy, pyarrow, pandas, Python,
    CPU, cores). Versions come from the installed distributions, so numba is not imported."""
    from importlib import metadata

    def version(dist: str) -> str | None:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return None

    return {"dytem_fast": __version__, "numba": version("numba"), "numpy": version("numpy"),
            "pyarrow": version("pyarrow"), "pandas": version("pandas"),
            "python": platform.python_version(), "platform": platform.platform(),
            "machine": platform.machine(), "cpu": _cpu_name(), "cpu_count": os.cpu_count(),
            "cores_available": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
            else os.cpu_count()}


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def table_digest(table) -> tuple[str, dict]:
    """SHA-256 of a table's data, and one per column (hex, first 16 digits each).

    The digest depends on the column names, their logical types and the values only: a
    dictionary (categorical) column hashes its decoded values, numbers their bytes as
    stored (so -0.0, NaN payloads and a flipped bit all count), missing values their
    mask. So a file cut into parts, or parts merged, keep the digest of their rows, and
    a part can be checked against the same rows of the merged file. The schema metadata
    other than our own (pandas' column types, which ``to_pandas`` obeys) count too."""
    import pyarrow as pa
    import pyarrow.compute as pc

    total = hashlib.sha256()
    for key, value in sorted((table.schema.metadata or {}).items()):
        if key != META_KEY:  # pandas' metadata: how readers rebuild dtypes and index
            total.update(b"%d:%s=%d:%s;" % (len(key), key, len(value), value))
    columns = {}
    for name, col in zip(table.column_names, table.columns):
        h = hashlib.sha256()
        typ = col.type.value_type if pa.types.is_dictionary(col.type) else col.type
        # large_string and string (pandas writes one, Parquet reads back the other) are one type
        # a list's item field is named "item" by pandas and "element" by Parquet readers
        tname = (f"list<{typ.value_type}>" if pa.types.is_list(typ) or pa.types.is_large_list(typ)
                 else str(typ)).replace('large_', '')
        h.update(f"{name}\0{tname}\0{len(col)}\0".encode())
        arr = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
        if pa.types.is_dictionary(arr.type):
            arr = arr.dictionary_decode()
        mask = np.asarray(arr.is_null())
        h.update(np.packbits(mask).tobytes())
        if pa.types.is_list(typ) or pa.types.is_large_list(typ):
            # list columns (issue 12: the Poincare samples of a point): the list lengths
            # and the values as stored (nulls inside the lists by their mask)
            offsets = np.asarray(arr.offsets, dtype=np.int64)
            h.update(np.diff(offsets).tobytes())
            values = arr.flatten()
            vmask = np.asarray(values.is_null())
            h.update(np.packbits(vmask).tobytes())
            filled = values if not vmask.any() else pc.fill_null(values, pa.scalar(0, values.type))
            h.update(np.ascontiguousarray(filled.to_numpy(zero_copy_only=False)).tobytes())
        elif pa.types.is_string(typ) or pa.types.is_large_string(typ):
            vals = pc.fill_null(arr, "").to_pylist()
            h.update("\0".join(vals).encode("utf-8", "surrogatepass"))
        else:
            # a boolean column with nulls (``stable`` of continuation rows without an
            # orbit) cannot take the scalar 0: fill it with False
            fill = pa.scalar(False if pa.types.is_boolean(typ) else 0, typ)
            filled = arr if not mask.any() else pc.fill_null(arr, fill)
            h.update(np.ascontiguousarray(filled.to_numpy(zero_copy_only=False)).tobytes())
        columns[name] = h.hexdigest()[:16]
        total.update(f"{name}={columns[name]};".encode())
    return total.hexdigest(), columns


def _column_header(name: str, typ, rows: int) -> bytes:
    import pyarrow as pa

    typ = typ.value_type if pa.types.is_dictionary(typ) else typ
    # as table_digest: a list's item field name ("item", "element") does not count
    tname = f"list<{typ.value_type}>" if _is_list(typ) else str(typ)
    return f"{name}\0{tname.replace('large_', '')}\0{rows}\0".encode()


def _plain(col):
    """A column as one decoded array (dictionaries decoded)."""
    import pyarrow as pa

    arr = col.combine_chunks() if col.num_chunks != 1 else col.chunk(0)
    return arr.dictionary_decode() if pa.types.is_dictionary(arr.type) else arr


def _value_bytes(arr) -> bytes:
    """The values of a decoded array as :func:`table_digest` hashes them (nulls filled),
    strings without their separators."""
    import pyarrow as pa
    import pyarrow.compute as pc

    typ = arr.type
    if pa.types.is_string(typ) or pa.types.is_large_string(typ):
        return "\0".join(pc.fill_null(arr, "").to_pylist()).encode("utf-8", "surrogatepass")
    if _is_list(typ):  # the items (their lengths and null mask are hashed before: StreamDigest)
        return _value_bytes(arr.flatten())
    fill = pa.scalar(False if pa.types.is_boolean(typ) else 0, typ)
    filled = pc.fill_null(arr, fill) if arr.null_count else arr
    return np.ascontiguousarray(filled.to_numpy(zero_copy_only=False)).tobytes()


def _is_list(typ) -> bool:
    import pyarrow as pa

    return pa.types.is_list(typ) or pa.types.is_large_list(typ)


class StreamDigest:
    """:func:`table_digest` of the concatenation of tables seen one at a time (a merge
    that holds one part in memory): the same digest, bit for bit, as of the merged table.

    A column's hash takes its null mask before its values, so the tables are passed
    twice: :meth:`masks` with each table in order (only the masks of columns that hold
    nulls are kept: one byte a row), then :meth:`values` with each again in the same
    order; :meth:`result` gives (digest, per-column digests)."""

    def __init__(self, schema, rows: int | None = None):
        self.schema = schema
        self.rows = None if rows is None else int(rows)  # None: the rows the masks saw
        self._seen = 0
        self._masks: dict[str, list] = {name: [] for name in schema.names}
        self._nulls = {name: False for name in schema.names}
        self._hashers = None
        self._first = {name: True for name in schema.names}
        self._lists: dict[str, list] = {}  # list columns: (lengths, item mask) per table

    def masks(self, table) -> None:
        self._seen += table.num_rows
        for name in table.column_names:
            col = table.column(name)
            if col.null_count:
                self._nulls[name] = True
                self._masks[name].append(np.asarray(_plain(col).is_null()))
            else:
                self._masks[name].append(len(col))
            if _is_list(col.type):  # table_digest hashes all lengths, then the items' mask
                arr = _plain(col)
                items = arr.flatten()
                self._lists.setdefault(name, []).append(
                    (np.diff(np.asarray(arr.offsets, dtype=np.int64)),
                     np.asarray(items.is_null()) if items.null_count else len(items)))

    def _start(self) -> None:
        if self.rows is None:
            self.rows = self._seen
        self._hashers = {}
        for field in self.schema:
            h = hashlib.sha256(_column_header(field.name, field.type, self.rows))
            parts = self._masks.pop(field.name)
            if self._nulls[field.name]:
                mask = np.concatenate([m if isinstance(m, np.ndarray) else np.zeros(m, bool)
                                       for m in parts])
            else:
                mask = np.zeros(self.rows, bool)
            h.update(np.packbits(mask).tobytes())
            if _is_list(field.type):
                parts = self._lists.pop(field.name, [])
                h.update(np.concatenate([n for n, _ in parts] or [np.zeros(0, np.int64)]).tobytes())
                vmask = np.concatenate([m if isinstance(m, np.ndarray) else np.zeros(m, bool)
                                        for _, m in parts] or [np.zeros(0, bool)])
                h.update(np.packbits(vmask).tobytes())
            self._hashers[field.name] = h

    def values(self, table) -> None:
        import pyarrow as pa

        if self._hashers is None:
            self._start()
        for field in self.schema:
            arr = _plain(table.column(field.name))
            data = _value_bytes(arr)
            is_str = pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type)
            if is_str and not self._first[field.name]:
                data = b"\0" + data  # the separator between the tables' strings
            self._first[field.name] = False
            self._hashers[field.name].update(data)

    def result(self) -> tuple[str, dict]:
        if self._hashers is None:
            self._start()
        total = hashlib.sha256()
        for key, value in sorted((self.schema.metadata or {}).items()):
            if key != META_KEY:
                total.update(b"%d:%s=%d:%s;" % (len(key), key, len(value), value))
        columns = {}
        for name in self.schema.names:
            columns[name] = self._hashers[name].hexdigest()[:16]
            total.update(f"{name}={columns[name]};".encode())
        return total.hexdigest(), columns


def _metadata(df: pd.DataFrame, sweep_text: str | None, settings: dict | None,
              extra: dict | None) -> dict:
    meta = {
        "version": __version__,
        "units": dict(df.attrs.get("units", {})),
        "sweep": sweep_text if sweep_text is not None else df.attrs.get("sweep"),
        "settings": settings if settings is not None else df.attrs.get("settings", {}),
        "created": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "provenance": provenance(),
    }
    if extra:
        meta.update(extra)
    return meta


def with_metadata(table, meta: dict):
    """``table`` with ``meta`` (plus the data checksums of the table and the metadata's
    own checksum) as its dytem_fast metadata."""
    digest, columns = table_digest(table)
    body = json.loads(json.dumps({**meta, DIGEST_KEY: digest, COLUMN_DIGESTS_KEY: columns},
                                 default=str))  # as a reader will parse it
    body[META_DIGEST_KEY] = meta_digest(body)
    schema_meta = dict(table.schema.metadata or {})
    schema_meta[META_KEY] = json.dumps(body).encode()
    return table.replace_schema_metadata(schema_meta)


def to_table(df: pd.DataFrame, sweep_text: str | None = None, settings: dict | None = None,
             extra: dict | None = None):
    """The DataFrame as a pyarrow Table with the package metadata attached (units, the
    sweep text, the settings, provenance and the data checksums)."""
    import pyarrow as pa

    plain = df.copy()
    plain.attrs = {}
    table = pa.Table.from_pandas(plain, preserve_index=False)
    return with_metadata(table, _metadata(df, sweep_text, settings, extra))


def create_file(path: Path, prefix: str, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new file beside ``path`` (mode 0666 less the umask, unlike ``mkstemp``'s 0600,
    so colleagues on a shared disk can read the results where the umask lets them)."""
    for _ in range(100):
        tmp = path.with_name(f"{prefix}{os.getpid()}.{os.urandom(4).hex()}{suffix}")
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"cannot create a temporary file beside {path}")


def _replace_atomic(path: Path, write: Callable) -> Path:
    """Call ``write(fh)`` on a new temporary file beside ``path``, flush it to disk and
    ``os.replace`` it onto ``path`` (so a power cut leaves the old file or the new one);
    the temporary file is removed where anything fails."""
    fd, tmp = create_file(path, f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_atomic(table, path: str | Path) -> Path:
    """Write a pyarrow Table to ``path`` (its folder created) through a temporary file
    and ``os.replace`` (:func:`_replace_atomic`)."""
    import pyarrow.parquet as pq

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return _replace_atomic(path, lambda fh: pq.write_table(table, fh))


def write_bytes_atomic(data: bytes, path: str | Path) -> Path:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``, as
    :func:`write_atomic` does for a table."""
    return _replace_atomic(Path(path), lambda fh: fh.write(data))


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
    if path.is_dir() and (path / COMMON_METADATA).is_file():  # a dataset of store format 3
        files = [path / COMMON_METADATA]
    else:  # a file, or a dataset whose every part carries the metadata (store format 2)
        files = sorted(path.glob("*.parquet")) if path.is_dir() else [path]
    if not files:
        return {}
    raw = (pq.read_schema(files[0]).metadata or {}).get(META_KEY)
    return json.loads(raw) if raw else {}


def common_schema(folder: Path):
    """The schema (with pandas' column types) of a dataset folder's ``_common_metadata``,
    or None where it has none (parts of store format 2 carry it themselves)."""
    import pyarrow.parquet as pq

    common = Path(folder) / COMMON_METADATA
    if not common.is_file():
        return None
    try:
        return pq.read_schema(common)
    except Exception as exc:
        raise ValidationError("results", str(common), f"is not a readable Parquet file ({exc})") from None


def _check_data(path: Path) -> None:
    """Raise if a file's data differ from the checksum in its own metadata (files
    without one, from before checksums, are read as they are)."""
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {}).get(META_KEY, b"{}"))
    except Exception as exc:
        raise ValidationError("results", str(path), f"is not a readable Parquet file ({exc})") from None
    want = meta.get(DIGEST_KEY) if isinstance(meta, dict) else None
    if want is not None and table_digest(table)[0] != want:
        raise ValidationError("results", str(path), "its data differ from their checksum (a damaged "
                              "file; `dytem verify` names the column, `dytem sweep SWEEP --resume` "
                              "repairs it)")


def _check_common(folder: Path) -> None:
    """Raise if a dataset's _common_metadata differs from its checksum in the folder's
    _manifest.json (its pandas column types are not covered by any other checksum)."""
    common = folder / COMMON_METADATA
    try:
        entry = json.loads((folder / "_manifest.json").read_text(encoding="utf-8"))["common"]
        ok = hashlib.sha256(common.read_bytes()).hexdigest() == entry["sha256"]
    except Exception:
        ok = False
    if not ok:
        raise ValidationError("results", str(common), "differs from its checksum in _manifest.json "
                              "(a damaged dataset; `dytem verify` names what is wrong, `dytem sweep "
                              "SWEEP --resume` repairs it)")


def read_results(path: str | Path, *, verify: bool = True) -> pd.DataFrame:
    """Read a results file (or a dataset folder of parts) into a DataFrame with
    ``attrs["units"]``, ``attrs["sweep"]`` and ``attrs["settings"]``. ``verify``: check
    each file's data against its checksum first (a damaged file is an error, never a
    silently wrong value)."""
    import pyarrow.dataset as ds

    path = Path(path)
    if not path.exists():
        raise ValidationError("results", str(path), "file not found")
    if path.is_dir():
        files = sorted(str(p) for p in path.glob("*.parquet"))
        if not files:
            raise ValidationError("results", str(path), "folder holds no .parquet part")
        for f in files if verify else ():
            _check_data(Path(f))
        # the parts carry only their identity; the column types pandas restores come
        # from _common_metadata
        schema = common_schema(path)
        if verify and schema is not None:
            _check_common(path)
        df = ds.dataset(files, format="parquet", schema=schema).to_table().to_pandas()
    else:
        if verify:
            _check_data(path)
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
    if "branch_ends" in meta:  # ... and how their branches end (issue 12)
        df.attrs["branch_ends"] = meta["branch_ends"]
    return df
