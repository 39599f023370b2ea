"""Which existing files dytem_fast may replace (issue 15: no path destroys a user's files).

Results files and folders are handled by :mod:`dytem_fast.store` (a marker folder file,
the results metadata). This module does the same for the other files the CLI writes:
figures (``dytem plot -o``, ``dytem mesh --plot``, ``dytem run --plot``), mesh tables
(``dytem mesh -o``, with the ``*_engagement.csv`` beside a CSV table) and the stiffness
report (``dytem mesh --report``). A figure carries :data:`FIGURE_CREATOR` in its own
metadata (PNG ``Software``, PDF/SVG/PS ``Creator``), a mesh table its header or Parquet
metadata. An existing path that is not recognised as one of ours is refused with a
ValidationError naming it, unless the user passes ``--force``. Only standard-library
imports: the check runs before any work.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from .errors import ValidationError

#: the creator written into every figure's metadata, and looked for before replacing one
FIGURE_CREATOR = "dytem_fast, with matplotlib"  # no brackets: PDF escapes them
#: figure formats whose metadata carry FIGURE_CREATOR, with the first bytes of such a file
FIGURE_MAGIC = {".png": (b"\x89PNG\r\n\x1a\n",), ".pdf": (b"%PDF-",),
                ".svg": (b"<?xml", b"<svg"), ".eps": (b"%!PS",), ".ps": (b"%!PS",)}
#: metadata key per format (matplotlib's savefig ``metadata``)
FIGURE_META_KEY = {".png": "Software", ".pdf": "Creator", ".svg": "Creator",
                   ".eps": "Creator", ".ps": "Creator"}
#: figures larger than this are not searched for the creator (never ours: ours are small)
MAX_FIGURE_BYTES = 64 * 2**20
#: the header line of the engagement CSV written beside a CSV mesh table
ENGAGEMENT_HEADER = "xi,load_share,stress_pinion,stress_gear"


def figure_metadata(path: Path) -> dict | None:
    """savefig's ``metadata`` for ``path``: the creator mark (None: a format without it)."""
    key = FIGURE_META_KEY.get(Path(path).suffix.lower())
    return None if key is None else {key: FIGURE_CREATOR}


def _regular(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def is_own_figure(path: Path) -> bool:
    """A figure dytem_fast wrote: a regular file of a marked format that starts as that
    format does and holds the creator mark (PDF keeps it in its Info dictionary near the
    end, so the whole file, at most MAX_FIGURE_BYTES, is searched)."""
    magic = FIGURE_MAGIC.get(path.suffix.lower())
    try:
        if magic is None or not _regular(path) or path.stat().st_size > MAX_FIGURE_BYTES:
            return False
        data = path.read_bytes()
    except OSError:
        return False
    return data.startswith(magic) and FIGURE_CREATOR.encode() in data


def is_own_mesh_table(path: Path) -> bool:
    """A mesh table of :meth:`dytem_fast.mesh.table.MeshTable.write`: a CSV whose first
    line is its header, or a Parquet file with its ``dytem_fast.mesh`` metadata."""
    if not _regular(path):
        return False
    try:
        if path.suffix == ".csv":
            with path.open("rb") as fh:
                return fh.readline().startswith(b"# dytem_fast mesh table ")
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            return b"dytem_fast.mesh" in (pq.read_schema(path).metadata or {})
    except Exception:  # unreadable or not Parquet: not ours
        return False
    return False


def is_own_engagement_csv(path: Path) -> bool:
    """The ``*_engagement.csv`` written beside a CSV mesh table."""
    try:
        with path.open("rb") as fh:
            return _regular(path) and fh.readline().rstrip(b"\r\n") == ENGAGEMENT_HEADER.encode()
    except OSError:
        return False


def is_own_report(path: Path) -> bool:
    """A stiffness report of ``dytem mesh --report``: a JSON object with its keys."""
    try:
        if not _regular(path) or path.stat().st_size > MAX_FIGURE_BYTES:
            return False
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(data, dict) and "single_pair_max [N/m]" in data


def check_replaceable(path: Path | None, key: str, what: str, is_ours: Callable[[Path], bool],
                      force: bool) -> None:
    """Refuse to write ``path`` over something dytem_fast did not write: an existing
    folder always, a symbolic link (also a dangling one) or a file not recognised by
    ``is_ours`` unless ``force``; a ValidationError naming ``key`` and the path, raised
    before anything is written."""
    if path is None or not (path.exists() or path.is_symlink()):
        return
    if path.is_dir() and not path.is_symlink():  # never removed, even with --force
        raise ValidationError(key, str(path), "is an existing folder; choose another path")
    if not force and not is_ours(path):
        raise ValidationError(key, str(path), f"exists and is not {what} dytem_fast wrote; "
                              "choose another path, or --force to replace it")


def figure_formats() -> dict:
    """The figure file suffixes matplotlib writes (``.png`` -> its description)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return {f".{k}": v for k, v in FigureCanvasBase.get_supported_filetypes().items()}


def check_figure_output(path: Path | None, key: str, force: bool) -> None:
    """A figure path before any work: its suffix names a format matplotlib writes (else
    matplotlib would fail after the run, or add ``.png`` to a name without a suffix and
    so write a file other than the one checked here), and it replaces nothing that is
    not ours (:func:`check_replaceable`)."""
    if path is None:
        return
    formats = figure_formats()
    if path.suffix.lower() not in formats:
        raise ValidationError(key, str(path), "needs the suffix of a figure format: "
                              + ", ".join(sorted(formats)))
    check_replaceable(path, key, "a figure", is_own_figure, force)
