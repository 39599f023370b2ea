"""What is ours: the only files and folders a sweep removes or replaces are those
dytem_fast wrote (a marker file in its folders, dytem_fast metadata in its files)."""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from pathlib import Path

from ..errors import ValidationError
from .layout import COMMON, LOCK, MANIFEST, MARKER, MARKER_TEXT, staging_dir


# --------------------------------------------- what is ours: the only things removed
def _is_ours(folder: Path) -> bool:
    """A folder dytem_fast created (it holds the marker file)."""
    try:
        return (not folder.is_symlink() and folder.is_dir()
                and (folder / MARKER).read_text(encoding="utf-8", errors="replace").startswith("dytem_fast"))
    except OSError:
        return False


def _mark(folder: Path) -> None:
    if not (folder / MARKER).is_file():
        (folder / MARKER).write_text(MARKER_TEXT, encoding="utf-8")


def _is_results_file(path: Path) -> bool:
    """A regular Parquet file with dytem_fast metadata (a results file of this package)."""
    import pyarrow.parquet as pq

    from ..results import META_KEY

    try:
        return path.is_file() and not path.is_symlink() and \
            META_KEY in (pq.read_schema(path).metadata or {})
    except Exception:
        return False


def _own_entries(folder: Path) -> list[Path]:
    """The files in one of our folders that dytem_fast writes (and so may remove)."""
    names = {MANIFEST, LOCK, MARKER, COMMON}
    return [p for p in folder.iterdir()
            if (p.name in names or (p.name.startswith("part-") and p.name.endswith(".parquet"))
                or (p.name.startswith(".") and p.name.endswith(".tmp")))
            and (p.is_file() or p.is_symlink())]


def _remove_ours(folder: Path, *, force: bool = False) -> bool:
    """Remove one of our folders: only the files dytem_fast writes, then the folder if
    that emptied it (True); anything else in it is left where it is (False). With
    ``force`` (the user asked to replace what is there), the whole tree."""
    if force and not _is_ours(folder):
        shutil.rmtree(folder, ignore_errors=True)
        return not folder.exists()
    if not _is_ours(folder):
        return False
    for p in _own_entries(folder):
        if p.name != MARKER:
            _remove(p)
    try:
        (folder / MARKER).unlink()
        folder.rmdir()
    except OSError:
        _mark(folder)  # foreign files are left: keep the marker so we can finish later
        return False
    return True


def check_output(out: Path, *, force: bool = False) -> None:
    """Refuse an output path whose present content dytem_fast did not write: an existing
    file that is not a dytem_fast results file, a folder without our marker, a symbolic
    link, or a staging folder that is not ours. ``force``: replace them anyway."""
    if out.is_symlink() and not force:
        raise ValidationError("output", str(out), "is a symbolic link; give the real path, or "
                              "--force to replace the link")
    if out.is_dir():
        if not force and not _is_ours(out):
            raise ValidationError("output", str(out), "is an existing folder not written by dytem "
                                  f"sweep (no {MARKER} marker in it); choose another output, or "
                                  "--force to replace it and everything in it")
    elif out.exists() and not force and not _is_results_file(out):
        raise ValidationError("output", str(out), "is an existing file that is not a dytem_fast "
                              "results file (or is damaged); choose another output, or --force "
                              "to replace it")
    staging = staging_dir(out)
    if (staging.exists() or staging.is_symlink()) and not force and not _is_ours(staging):
        raise ValidationError("output", str(staging), "exists and was not created by dytem sweep "
                              "(its parts are staged there); remove or rename it, or --force")


def _move_aside(path: Path) -> Path | None:
    if not path.exists() and not path.is_symlink():
        return None
    trash = path.with_name(f".{path.name}.old-{os.getpid()}-{time.time_ns()}")
    os.rename(path, trash)
    return trash


def _remove(path: Path | None) -> None:
    """Remove a file (or link) that dytem_fast wrote."""
    if path is None:
        return
    with contextlib.suppress(FileNotFoundError):
        path.unlink()


def _remove_replaced(trash: Path | None, force: bool) -> None:
    """Remove a previous output moved aside (checked by check_output: ours, or forced)."""
    if trash is None:
        return
    if trash.is_dir() and not trash.is_symlink():
        _remove_ours(trash, force=force)
    else:
        _remove(trash)


def check_inside(out: Path, sweep_path: Path) -> None:
    """A sweep file's ``output`` must lie in the sweep file's folder or the current folder
    (or below them): a sweep file from elsewhere cannot write into the user's other
    directories. The real paths count (``..`` and symbolic links resolved)."""
    target = Path(os.path.realpath(out))
    roots = [Path(os.path.realpath(Path(sweep_path).absolute().parent)), Path(os.path.realpath(Path.cwd()))]
    if not any(target == r or r in target.parents for r in roots):
        raise ValidationError("output", str(out), "lies outside the sweep file's folder and the "
                              "current folder; give it with -o, or pass --allow-outside")
