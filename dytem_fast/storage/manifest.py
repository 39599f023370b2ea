"""The staging folder's ``_manifest.json`` (the plan and every part's checksum),
checked as strictly as a sweep file, and the folder's lock."""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Iterable

from ..config import MAX_POINTS
from ..errors import ValidationError
from .layout import COMMON, Damaged, FORMAT, KINDS, LOCK, MANIFEST, MANIFEST_KEYS, Plan, READ_FORMATS, _SHA, _is_int
from .parts import _read_checked


#: a manifest of more parts than this is written without indentation: json's indented
#: output is made by its pure-Python encoder (30 ms of 48 ms for a manifest of 4600
#: parts, rewritten every MANIFEST_SAVE_S while parts arrive: a large share of the
#: client's time per task on a cluster, issue 17); compact, by the C encoder, the
#: rewrite takes half the time. Readers parse either.
INDENT_MAX_PARTS = 1000


def _write_json_atomic(obj: dict, path: Path) -> None:
    from ..results import create_file

    big = len(obj.get("parts", ())) > INDENT_MAX_PARTS
    text = json.dumps(obj, sort_keys=True, separators=(",", ":")) if big else \
        json.dumps(obj, indent=1, sort_keys=True)
    fd, tmp = create_file(path, f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _read_manifest(folder: Path) -> dict | None:
    """The parsed manifest (not yet validated), or None where it is missing or is not
    JSON."""
    try:
        data = json.loads((folder / MANIFEST).read_bytes().decode("utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def validate_manifest(m, points: int | None = None, content_hash: str | None = None) -> Plan:
    """The plan a manifest describes, checked as strictly as a sweep file; raises
    :class:`Damaged` naming the first key that is wrong. ``points`` and
    ``content_hash``: what this run expects."""
    if not isinstance(m, dict):
        raise Damaged("_manifest.json is not a JSON object")
    unknown = sorted(set(m) - MANIFEST_KEYS)
    if unknown:
        raise Damaged(f"_manifest.json: {unknown[0]}: unknown key")

    def bad(key, rule):
        return Damaged(f"_manifest.json: {key} = {m.get(key)!r}: {rule}")

    if m.get("format") not in READ_FORMATS or isinstance(m.get("format"), bool):
        raise bad("format", f"must be {FORMAT} (or {READ_FORMATS[0]}, read only)")
    if not isinstance(m.get("content_hash"), str) or not _SHA.fullmatch(m["content_hash"]):
        raise bad("content_hash", "must be 64 hex digits")
    if content_hash is not None and m["content_hash"] != content_hash:
        raise bad("content_hash", f"must be this sweep's ({content_hash[:12]}...)")
    if not _is_int(m.get("points")) or not 1 <= m["points"] <= MAX_POINTS:
        raise bad("points", f"must be a whole number from 1 to {MAX_POINTS}")
    if points is not None and m["points"] != points:
        raise bad("points", f"must be this sweep's {points}")
    if not _is_int(m.get("chunk_points")) or not 1 <= m["chunk_points"] <= MAX_POINTS:
        raise bad("chunk_points", f"must be a whole number from 1 to {MAX_POINTS}")
    if m.get("kind", "grid") not in KINDS:
        raise bad("kind", f"must be one of {', '.join(KINDS)}")
    plan = Plan(m["points"], m["chunk_points"], m["content_hash"], m.get("kind", "grid"))
    if m.get("chunks") != plan.chunks or isinstance(m.get("chunks"), bool):
        raise bad("chunks", f"must be {plan.chunks} (points / chunk_points)")
    if m.get("run_key") != plan.key:
        raise bad("run_key", f"must be {plan.key} (from content_hash and chunk_points)")
    if not isinstance(m.get("complete", False), bool):
        raise bad("complete", "must be true or false")
    parts = m.get("parts", {})
    if not isinstance(parts, dict):
        raise bad("parts", "must be a table of part name -> checksums")
    names = {plan.part_name(i): i for i in range(plan.chunks)}
    for name, e in parts.items():
        if name not in names:
            raise Damaged(f"_manifest.json: parts.{name}: not a part of this run")
        if not isinstance(e, dict) or set(e) != {"sha256", "bytes", "rows"} or \
                not isinstance(e["sha256"], str) or not _SHA.fullmatch(e["sha256"]) or \
                not _is_int(e["bytes"]) or e["bytes"] < 8 or not _rows_ok(e["rows"], plan, names[name]):
            raise Damaged(f"_manifest.json: parts.{name} = {e!r}: must be {{sha256 (64 hex digits), "
                          "bytes, rows (of the chunk)}")
    for key in ("sweep_path", "title", "created"):
        if key in m and not isinstance(m[key], str):
            raise bad(key, "must be a string")
    common = m.get("common")
    if common is not None and (not isinstance(common, dict) or set(common) != {"sha256", "bytes"}
                               or not isinstance(common["sha256"], str)
                               or not _SHA.fullmatch(common["sha256"]) or not _is_int(common["bytes"])):
        raise bad("common", f"must be {{sha256 (64 hex digits), bytes}} of {COMMON}")
    return plan


def _rows_ok(rows, plan: Plan, i: int) -> bool:
    """A manifest's row count of part ``i``: the chunk's points (a grid), at least them
    (a continuation: a row per branch)."""
    want = plan.rows(i).size
    return _is_int(rows) and (rows == want if plan.kind == "grid" else rows >= want)


def _parts_in(folder: Path) -> list[Path]:
    return sorted(folder.glob("part-*.parquet"))


@contextlib.contextmanager
def _locked(folder: Path):
    """An exclusive lock on the staging folder (released when the process dies)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock
        yield
        return
    fh = open(folder / LOCK, "w")
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ValidationError("output", str(folder), "another dytem sweep is writing this "
                                  "output now (its lock is held); wait for it or stop it") from None
        fh.write(f"{os.uname().nodename} {os.getpid()}\n")
        fh.flush()
        yield
    finally:
        fh.close()


def _plan_from_parts(staging: Path, n: int, chash: str, kind: str = "grid") -> Plan | None:
    """The plan of an interrupted run whose manifest is damaged, from the first part that
    passes its own data checksum and was written by this sweep; refuses parts of another
    sweep as a changed manifest would be."""
    other = None
    for p in _parts_in(staging):
        try:
            _, meta = _read_checked(p)
        except Damaged:
            continue
        if meta.get("store_format") != FORMAT:
            raise _old_format(staging)
        cp = meta.get("chunk_points")
        if meta.get("content_hash") == chash and _is_int(cp) and 1 <= cp <= MAX_POINTS:
            return Plan(n, cp, chash, kind)
        other = meta.get("content_hash")
    if other is not None:
        raise ValidationError("resume", str(staging), "the sweep changed since the interrupted run "
                              "(its parts have another content hash); restore it, or delete that "
                              "folder to start over")
    return None


def _old_format(folder: Path) -> ValidationError:
    return ValidationError("resume", str(folder), "holds parts of dytem_fast's store format 2 (each "
                           "part carrying the whole run's metadata), which this version does not "
                           f"resume: it writes format {FORMAT} (the metadata once, in {COMMON}); finish "
                           "that run with the version that started it, or delete the folder to "
                           "start over")


def iter_parts(path: str | Path) -> Iterable[Path]:
    """The part files of a dataset folder (or staging folder), in grid order."""
    return _parts_in(Path(path))
