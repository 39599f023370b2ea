"""``dytem verify``: what is wrong with a results file or dataset folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..backends.jobs import points_match
from ..errors import ValidationError
from .folders import _is_ours
from .layout import COMMON, Damaged, FORMAT, MARKER, _is_int
from .manifest import _parts_in, _read_manifest, validate_manifest
from .parts import _read_checked, check_part, read_common


# ------------------------------------------------------------------ verification
def verify(path: str | Path, *, points: int | None = None,
           content_hash: str | None = None) -> list[str]:
    """What is wrong with a results file or dataset folder ([] if nothing): each part's
    bytes against the manifest, each file's data against its own checksum and its
    column statistics against its data, the rows against the grid (every point once,
    in order), and the dataset's parts against its manifest. ``points`` and
    ``content_hash``: what the sweep expects (a resume), else what the output says."""
    path = Path(path)
    if not path.exists():
        raise ValidationError("results", str(path), "file not found")
    if path.is_dir():
        return _verify_dataset(path, points, content_hash)
    return _verify_file(path, points, content_hash)


def _verify_file(path: Path, points, chash) -> list[str]:
    try:
        table, meta = _read_checked(path)
    except Damaged as exc:
        return [f"{path.name} {exc}"]
    problems = _check_statistics(path)
    if chash is not None and meta.get("content_hash") != chash:
        problems.append(f"{path.name} was written by another sweep")
    want = points if points is not None else meta.get("points")
    kind = "continuation" if "continuation" in meta else "grid"
    if _is_int(want) and "point" in table.column_names:
        if not points_match(table.column("point").to_numpy(), np.arange(want), kind):
            problems.append(f"{path.name} holds {table.num_rows} rows, not the grid's {want} in order")
    elif _is_int(want) and table.num_rows != want:
        problems.append(f"{path.name} holds {table.num_rows} rows, not {want}")
    return problems


def _check_statistics(path: Path) -> list[str]:
    """Row-group min/max statistics that disagree with the data (readers such as DuckDB
    skip row groups by them, so a damaged statistic gives wrong answers)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    pf = pq.ParquetFile(path)
    out = []
    for g in range(pf.metadata.num_row_groups):
        rg = pf.metadata.row_group(g)
        table = None
        for j in range(rg.num_columns):
            try:  # a flipped bit in the footer can leave a column's record unreadable
                col = rg.column(j)
                st, name = col.statistics, col.path_in_schema
                if st is not None and st.has_min_max:
                    st.min, st.max  # noqa: B018  (decoded here, compared below)
            except Exception as exc:
                out.append(f"{path.name}: the footer's record of column {j} in row group {g} is "
                           f"damaged ({type(exc).__name__})")
                continue
            if st is None or not st.has_min_max or name not in pf.schema_arrow.names:
                continue
            if table is None:
                try:
                    table = pf.read_row_group(g)
                except Exception as exc:
                    out.append(f"{path.name}: row group {g} cannot be read ({type(exc).__name__})")
                    break
            arr = table.column(name)
            if arr.null_count == len(arr):
                continue
            try:
                mm = pc.min_max(arr.cast(arr.type.value_type) if hasattr(arr.type, "value_type") else arr)
                lo, hi = mm["min"].as_py(), mm["max"].as_py()
            except Exception:
                continue
            if isinstance(lo, (int, float)) and not isinstance(lo, bool) and (st.min != lo or st.max != hi):
                out.append(f"{path.name}: the statistics of column {name} in row group "
                           f"{g} disagree with its data")
    return out


def _verify_dataset(folder: Path, points, chash) -> list[str]:
    problems = []
    if not _is_ours(folder):
        problems.append(f"{folder} has no {MARKER} marker (not written by dytem sweep)")
    raw = _read_manifest(folder)
    try:
        plan = validate_manifest(raw, points, chash)
    except Damaged as exc:
        return problems + [str(exc) if raw is not None else "_manifest.json is missing or not JSON"]
    if not raw.get("complete"):
        problems.append("_manifest.json does not mark the dataset complete (an interrupted run: "
                        "dytem sweep --resume)")
    entries = raw.get("parts", {})
    schema = None
    if raw.get("format") == FORMAT:  # the schema and metadata of every part, once
        try:
            schema, meta = read_common(folder, raw.get("common"))
        except Damaged as exc:
            problems.append(str(exc))
        else:
            if meta.get("run_key") != plan.key:
                problems.append(f"{COMMON} belongs to another run")
    expected = {plan.part_name(i) for i in range(plan.chunks)}
    for p in _parts_in(folder):
        if p.name not in expected:
            problems.append(f"{p.name} is not a part of this run (readers of the folder would read it)")
    for i in range(plan.chunks):
        name = plan.part_name(i)
        if name not in entries:
            problems.append(f"{name} has no checksum in _manifest.json" if (folder / name).exists()
                            else f"{name} is missing")
            continue
        try:
            check_part(folder / name, plan, i, entries[name], schema)
        except Damaged as exc:
            problems.append(f"{name} {exc}")
            continue
        problems += _check_statistics(folder / name)
    return problems
