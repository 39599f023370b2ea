"""Issue 15's cases: the output path never destroys a user's files, every failure is one
``error:`` line (exit 2), cost limits, plausibility, provenance, Ctrl-C in a long point.

Each test reproduces one report of the issue and checks the outcome against the files
on disk (what is left, what was written, with which mode), not against our own code.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from dytem_fast import results, store
from dytem_fast.cli import app
from dytem_fast.config import load_sweep
from dytem_fast.errors import ValidationError, printable
from dytem_fast.results import META_KEY, read_results
from dytem_fast.storage.layout import MARKER
from dytem_fast.store import run_sweep

runner = CliRunner()

SWEEP = textwrap.dedent("""
    title = {title}
    output = "{out}"
    rpm = {rpm}
    [settings]
    settle_cycles = {settle}
    record_cycles = 2
    points_per_cycle = 10
    {extra}
    [[case]]
    name = "C"
    system = "{system}"
""")


def sweep_file(folder: Path, *, out="res.parquet", title='"t"', rpm="[8000.0, 9000.0, 10000.0]",
               settle=2, extra="", system="ozguven1991-C", name="s.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(SWEEP.format(out=out, title=title, rpm=rpm, settle=settle, extra=extra,
                                 system=system))
    return path


def one_error_line(res, *words) -> str:
    """Exit 2, no traceback, exactly one `error:` line, naming every word."""
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    others = [ln for ln in res.stderr.splitlines() if not ln.startswith(("error:", "warning:"))]
    assert len(errors) == 1 and not others, res.stderr
    for w in words:
        assert w in errors[0], errors[0]
    return errors[0]


def tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


# ------------------------------------------------------------------ output paths
@pytest.mark.parametrize("layout", ["file", "dataset"])
def test_an_existing_folder_of_the_user_is_never_replaced(tmp_path, layout):
    path = sweep_file(tmp_path)
    victim = tmp_path / "victim.parquet"
    (victim / "photos").mkdir(parents=True)
    (victim / "photos" / "a.jpg").write_bytes(b"\xff\xd8 my photo")
    before = tree(victim)
    res = runner.invoke(app, ["sweep", str(path), "-o", str(victim), "--layout", layout])
    one_error_line(res, str(victim), "--force")
    assert tree(victim) == before
    res = runner.invoke(app, ["sweep", str(path), "-o", str(victim), "--layout", layout, "--force"])
    assert res.exit_code == 0, res.output
    assert len(read_results(victim)) == 3 and not (victim / "photos").exists()


def test_an_existing_file_of_another_kind_is_refused(tmp_path):
    path = sweep_file(tmp_path)
    victim = tmp_path / "notes.parquet"
    victim.write_text("my notes")
    one_error_line(runner.invoke(app, ["sweep", str(path), "-o", str(victim)]), "not a dytem_fast")
    assert victim.read_text() == "my notes"
    # a results file of ours is replaced as before
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "ok.parquet")])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "ok.parquet")])
    assert res.exit_code == 0, res.output


def test_a_foreign_staging_folder_is_refused(tmp_path):
    path = sweep_file(tmp_path)
    staging = tmp_path / "res.parquet.parts"
    staging.mkdir()
    (staging / "mine.txt").write_text("keep")
    one_error_line(runner.invoke(app, ["sweep", str(path)]), "res.parquet.parts")
    assert (staging / "mine.txt").read_text() == "keep"


def test_the_package_removes_only_its_own_files(tmp_path):
    """A file the user drops into the staging folder survives the merge (the folder is
    left with it and a note)."""
    path = sweep_file(tmp_path)
    spec = load_sweep(path)
    staging = store.staging_dir(spec.output)
    calls = []

    def progress(done, total):
        if done and not calls:
            calls.append(1)
            (staging / "notes.txt").write_text("mine")

    notes = []
    run_sweep(spec, threads=1, chunk_points=1, progress=progress, notify=notes.append)
    assert (staging / "notes.txt").read_text() == "mine"
    assert any("did not write" in n for n in notes)
    assert sorted(p.name for p in staging.iterdir()) == [MARKER, "notes.txt"]


@pytest.mark.parametrize("out", ["/tmp/dytem-elsewhere-{pid}/photos.parquet", "../../x.parquet",
                                 "../outside.parquet"])
def test_a_sweep_file_cannot_write_outside_its_folder_or_the_current_one(tmp_path, monkeypatch, out):
    out = out.format(pid=os.getpid())
    work = tmp_path / "work"
    path = sweep_file(work / "sweeps", out=out)
    monkeypatch.chdir(work / "sweeps")
    res = runner.invoke(app, ["sweep", str(path)])
    one_error_line(res, "outside", "--allow-outside")
    assert not list(tmp_path.parent.glob("x.parquet*")) and not (work / "outside.parquet").exists()


def test_allow_outside_still_protects_an_existing_tree(tmp_path, monkeypatch):
    elsewhere = tmp_path / "elsewhere"
    photos = elsewhere / "photos.parquet"
    (photos / "2024").mkdir(parents=True)
    (photos / "2024" / "x.jpg").write_bytes(b"jpg")
    path = sweep_file(tmp_path / "work", out=photos.as_posix())
    monkeypatch.chdir(tmp_path / "work")
    one_error_line(runner.invoke(app, ["sweep", str(path), "--allow-outside"]), "--force")
    assert (photos / "2024" / "x.jpg").read_bytes() == b"jpg"
    other = elsewhere / "new.parquet"
    path = sweep_file(tmp_path / "work", out=other.as_posix())
    assert runner.invoke(app, ["sweep", str(path), "--allow-outside"]).exit_code == 0
    assert len(read_results(other)) == 3


def test_relative_output_resolves_against_the_sweep_files_folder(tmp_path, monkeypatch):
    path = sweep_file(tmp_path / "study", out="results/r.parquet")
    monkeypatch.chdir(tmp_path)  # not the sweep file's folder
    res = runner.invoke(app, ["sweep", "study/s.toml"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "study" / "results" / "r.parquet").is_file()
    assert not (tmp_path / "results").exists()
    assert load_sweep(path).output == (tmp_path / "study" / "results" / "r.parquet")


@pytest.mark.parametrize("mask", [0o022, 0o002, 0o077])
def test_results_honour_the_umask(tmp_path, mask):
    path = sweep_file(tmp_path)
    old = os.umask(mask)
    try:
        run_sweep(path, tmp_path / "f.parquet", threads=1)
        run_sweep(path, tmp_path / "d.parquet", threads=1, layout="dataset", chunk_points=1)
    finally:
        os.umask(old)
    want = 0o666 & ~mask
    assert stat.S_IMODE((tmp_path / "f.parquet").stat().st_mode) == want
    for p in (tmp_path / "d.parquet").iterdir():
        assert stat.S_IMODE(p.stat().st_mode) == want, p.name


# --------------------------------------------------------------- one-line errors
@pytest.mark.parametrize("target, word", [
    ("/proc/dytem-test.parquet", "/proc"),
    ("/sys/dytem-test.parquet", "/sys"),
    ("{tmp}/afile/x.parquet", "afile"),
    ("{tmp}/" + "n" * 300 + ".parquet", "nnnn"),
])
def test_os_errors_are_one_line(tmp_path, target, word):
    (tmp_path / "afile").write_text("a regular file")
    path = sweep_file(tmp_path)
    res = runner.invoke(app, ["sweep", str(path), "-o", target.format(tmp=tmp_path)])
    one_error_line(res, word)


def test_a_read_only_output_folder_is_one_line(tmp_path, monkeypatch):
    """EROFS/EACCES as a read-only mount gives them (as root, chmod cannot make one)."""
    path = sweep_file(tmp_path)

    def refuse(*a, **k):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(tmp_path / "ro"))

    monkeypatch.setattr(Path, "mkdir", refuse)
    one_error_line(runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "ro" / "x.parquet")]),
                   "Read-only file system", str(tmp_path / "ro"))


def test_a_full_disk_keeps_the_parts_and_gives_the_resume_hint(tmp_path, monkeypatch):
    path = sweep_file(tmp_path)
    real = results.write_bytes_atomic  # the parts' writer (the store encodes them as bytes)
    count = [0]

    def full_after_two(data, p):
        count[0] += 1
        if count[0] > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(p))
        return real(data, p)

    monkeypatch.setattr(results, "write_bytes_atomic", full_after_two)
    res = runner.invoke(app, ["sweep", str(path), "--chunk-points", "1"])
    line = one_error_line(res, "No space left on device", "--resume", "2 complete parts")
    assert "res.parquet.parts" in line
    monkeypatch.setattr(results, "write_bytes_atomic", real)
    res = runner.invoke(app, ["sweep", str(path), "--resume"])
    assert res.exit_code == 0 and "2 of 3 parts were already done" in res.output, res.output


def test_non_utf8_sweep_file_and_nul_in_output(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'title = "\xff\xfe"\n')
    one_error_line(runner.invoke(app, ["sweep", str(bad)]), "UTF-8")
    nul = sweep_file(tmp_path, out="a\\u0000b.parquet", name="nul.toml")
    one_error_line(runner.invoke(app, ["sweep", str(nul)]), "output", "control characters")


def test_duplicate_speeds_in_a_sweep_by_shooting(tmp_path):
    path = sweep_file(tmp_path, rpm="[9000.0, 9000.0, 9100.0]",
                      extra='start = "shooting"\ndirection = "up"')
    one_error_line(runner.invoke(app, ["sweep", str(path)]), "rpm", "distinct")


@pytest.mark.parametrize("addr, words", [
    ("tls://10.0.0.1:8786", ["--tls-ca-file"]),
    ("ws://host:8786", ["scheduler", "tcp://"]),
    ("tcp://host:99999", ["port"]),
    ("local:0", ["local:N"]),
])
def test_scheduler_addresses(tmp_path, addr, words):
    path = sweep_file(tmp_path)
    one_error_line(runner.invoke(app, ["sweep", str(path), "--scheduler", addr]), *words)


def test_tls_options_without_tls_are_refused(tmp_path):
    path = sweep_file(tmp_path)
    one_error_line(runner.invoke(app, ["sweep", str(path), "--tls-cert", str(path)]), "--tls-cert")


def test_a_system_path_to_another_toml_file_echoes_nothing_of_it(tmp_path):
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "secrets.toml").write_text('api_token = "s3cr3t-value"\n')
    path = sweep_file(tmp_path / "work", system="../other/secrets.toml")
    line = one_error_line(runner.invoke(app, ["sweep", str(path)]), "not a system file")
    assert "s3cr3t" not in line and "api_token" not in line


def test_control_characters_in_a_title_are_escaped(tmp_path):
    path = sweep_file(tmp_path, title='"A\\nerror: forged line\\u001b[31m"')
    res = runner.invoke(app, ["sweep", str(path)])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert not any(ln.startswith("error: forged") for ln in lines)
    assert any(ln.startswith("A\\nerror: forged line\\x1b[31m: 3 points") for ln in lines), lines
    assert printable("a\tb\x7f") == "a\\tb\\x7f" and printable("µm ok") == "µm ok"


def test_an_internal_error_is_one_line_with_exit_3(tmp_path, monkeypatch):
    import dytem_fast.store as st

    path = sweep_file(tmp_path)
    monkeypatch.setattr(st, "job_of", lambda spec: 1 / 0)  # the grid and its job (issue 13)
    res = runner.invoke(app, ["sweep", str(path)])
    assert res.exit_code == 3 and "Traceback" not in res.output
    assert res.stderr.splitlines()[-1].startswith("error: internal error (ZeroDivisionError")


# ------------------------------------------------------------------- cost limits
@pytest.mark.parametrize("key, value", [("settle_cycles", 10**9), ("record_cycles", 10**8),
                                        ("points_per_cycle", 10**9), ("substeps", 10**6)])
def test_per_point_cost_has_upper_bounds(tmp_path, key, value):
    path = sweep_file(tmp_path, extra=f"{key} = {value}", settle=2 if key != "settle_cycles" else 3)
    text = path.read_text()
    if key == "settle_cycles":
        text = text.replace("settle_cycles = 3\n", "")
    if key == "record_cycles":
        text = text.replace("record_cycles = 2\n", "")
    if key == "points_per_cycle":
        text = text.replace("points_per_cycle = 10\n", "")
    path.write_text(text)
    one_error_line(runner.invoke(app, ["sweep", str(path)]), key, "<=")


def test_large_per_point_work_needs_confirmation(tmp_path):
    """4 points of 3000 cycles are the work of 100 points of 120: above a limit of 50
    points they ask, with an estimate that counts the cycles."""
    path = sweep_file(tmp_path, rpm="[8000.0, 9000.0, 10000.0, 11000.0]", settle=2998)
    spec = load_sweep(path)
    assert store.work_units(spec) == pytest.approx(4 * 3000 / 120)
    with pytest.raises(store.ConfirmationRequired) as err:
        run_sweep(spec, limit=50)
    msg = str(err.value)
    assert "4 points" in msg and "3000 mesh cycles" in msg and "memory" in msg and "--yes" in msg
    assert not spec.output.exists()


def test_ctrl_c_inside_one_long_point_is_honoured_at_once(tmp_path):
    """One point of 1e5 mesh cycles (about 10 s): SIGINT half a second into it ends the
    run within a second, writes nothing of that point, keeps the parts before it."""
    from dytem_fast.options import Settings
    from dytem_fast.sweeper import build_grid, run_grid

    path = sweep_file(tmp_path, rpm="[9000.0, 9100.0]", settle=100_000)
    spec = load_sweep(path)
    short = Settings(settle_cycles=1, record_cycles=1)
    run_grid(build_grid(spec.systems, spec.rpm[:1], settings=short), threads=1)  # kernel loaded
    sent = []

    def progress(done, total):
        if not sent:
            sent.append(time.perf_counter())
            threading.Timer(0.5, lambda: (sent.append(time.perf_counter()),
                                          os.kill(os.getpid(), signal.SIGINT))).start()

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, threads=1, chunk_points=1, progress=progress)
    stopped = time.perf_counter()
    # generous: the machine may be loaded (the kernel polls the flag every 256 steps)
    assert len(sent) == 2 and stopped - sent[1] < 5.0, (stopped - sent[1], stopped - t0)
    staging = store.staging_dir(spec.output)
    assert not list(staging.glob("part-*.parquet")) and not spec.output.exists()



def _run_and_interrupt(args: list[str], tmp_path: Path) -> tuple[subprocess.CompletedProcess, float]:
    """``dytem ARGS`` in a subprocess, SIGINT one second after its heading line (printed
    just before the kernel call): (the finished process, seconds from the signal to its end)."""
    from dytem_fast import simulate
    from dytem_fast.presets import preset

    simulate(preset("ozguven1991-C"), 9000, settle_cycles=1, record_cycles=1, history=False)
    proc = subprocess.Popen([sys.executable, "-m", "dytem_fast.cli", *args], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        heading = proc.stdout.readline()
        assert "rev/min" in heading, heading + proc.stderr.read()
        time.sleep(1.0)  # into the kernel call (kernel loaded from the cache above)
        assert proc.poll() is None, "the point ended before the signal: make it longer"
        sent = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
        took = time.perf_counter() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return subprocess.CompletedProcess(args, proc.returncode, heading + out, err), took


def test_ctrl_c_inside_one_long_dytem_run_point_exits_130_at_once(tmp_path):
    """`dytem run` of one point of 1e5 mesh cycles (many seconds): SIGINT ends it within
    seconds (generous: a loaded machine), exit 130, one line, no traceback, nothing
    written."""
    out = tmp_path / "h.parquet"
    args = ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "100000", "-o", str(out)]
    proc, took = _run_and_interrupt(args, tmp_path)
    assert proc.returncode == 130, (proc.stdout, proc.stderr)
    assert proc.stderr.splitlines() == ["interrupted"], proc.stderr
    assert took < 5.0, took
    assert not out.exists() and list(tmp_path.iterdir()) == []



def test_interruptible_sets_the_stop_flag_and_reraises():
    """The helper behind simulate and the shooting driver: the call runs in a worker
    thread; SIGINT to the process sets its stop flag, the call returns, the caller gets
    the KeyboardInterrupt; a result and an exception of the call reach the caller."""
    from dytem_fast.interrupt import interruptible

    seen = []

    def wait_for_stop(stop):
        while not stop[0]:
            time.sleep(0.001)
        seen.append(int(stop[0]))
        return "stopped"

    threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    with pytest.raises(KeyboardInterrupt):
        interruptible(wait_for_stop)
    assert seen == [1]
    assert interruptible(lambda stop: int(stop[0]) + 41) == 41
    with pytest.raises(ZeroDivisionError):
        interruptible(lambda stop: 1 / 0)



def test_ctrl_c_stops_a_long_kernel_run_in_a_pool_thread_and_the_flag_is_cleared():
    """A kernel call outside the main thread (the continuation's branch and Jacobian pools)
    reads the pool flag: Ctrl-C in the waiting main thread (_parallel) sets it, so a long
    run in a pool thread (a branch's time-marching fallback) ends with INTERRUPTED instead
    of holding the shutdown; the flag is clear again once the pools have ended."""
    from dytem_fast import interrupt
    from dytem_fast.continuation import _parallel

    statuses = []

    def branch(item, fd_pool):
        def long_run(stop):
            t0 = time.perf_counter()
            while not stop[0] and time.perf_counter() - t0 < 60:  # a 60 s kernel run
                time.sleep(0.001)
            return "interrupted" if stop[0] else "ran to the end"
        statuses.append(interrupt.interruptible(long_run))
        return item

    threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        _parallel(branch, [1, 2], threads=2, stop=threading.Event())
    assert time.perf_counter() - t0 < 10.0
    assert statuses == ["interrupted", "interrupted"]
    assert interrupt._POOL_STOP[0] == 0  # later pool calls run again
    assert _parallel(lambda item, pool: interrupt.interruptible(lambda stop: int(stop[0]) + item),
                     [1, 2], threads=2) == [1, 2]


def test_ctrl_c_in_a_continuation_sweep_on_two_threads_ends_at_the_next_point():
    """A sweep by shooting on 2 threads runs its branches in a pool: Ctrl-C used to wait
    for every branch to reach the end of the sweep (the pool's shutdown). 12000 speeds
    (the whole sweep: about 9 s on 2 loaded cores); SIGINT half a second after the first point
    ends it within seconds (generous: a loaded machine)."""
    from dytem_fast.continuation import continuation_sweep
    from dytem_fast.presets import preset

    sent = []

    def progress(done, total):
        if done == 1 and not sent:
            sent.append(time.perf_counter())
            threading.Timer(0.5, lambda: (sent.append(time.perf_counter()),
                                          os.kill(os.getpid(), signal.SIGINT))).start()

    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        continuation_sweep({"C": preset("ozguven1991-C")}, np.linspace(6000, 14000, 12000), threads=2,
                           settle_cycles=100, record_cycles=5, progress=progress)
    stopped = time.perf_counter()
    assert len(sent) == 2 and stopped - sent[1] < 5.0, (stopped - sent[1], stopped - t0)


# ------------------------------------------------------------------ plausibility
@pytest.mark.parametrize("override, key", [
    ("teeth_pinion = 1000000000000000000", "teeth_pinion"),
    ("tip_relief = 1.0", "tip_relief_pinion"),
    ("backlash = 0.1", "backlash"),
    ("bearing_stiffness = 1.0", "bearing_stiffness_pinion"),
    ("mesh_damping_ratio = 50.0", "mesh_damping_ratio"),
])
def test_values_far_outside_any_gear_drive_are_errors(tmp_path, override, key):
    system = tmp_path / "sys.toml"
    if "tip_relief" in override:  # a geometry mesh: the Table 1 pair (module 4 mm)
        kubo = Path(__file__).parents[1].joinpath("sweeps", "kubo_gears.toml").read_text()
        system.write_text(kubo.replace("[gears]", override + "\n[gears]"))
    else:
        system.write_text('preset = "ozguven1991-C"\n' + override + "\n")
    res = runner.invoke(app, ["modes", str(system)])
    one_error_line(res, key)


def test_an_unusual_value_is_a_warning_line(tmp_path):
    system = tmp_path / "sys.toml"
    system.write_text('preset = "ozguven1991-C"\nbacklash = 0.005\n')
    res = runner.invoke(app, ["modes", str(system)])
    assert res.exit_code == 0, res.output
    warn = [ln for ln in res.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warn) == 1 and "backlash" in warn[0] and "mm" in warn[0], res.stderr


def _kubo_with(tmp_path: Path, tables: str) -> Path:
    """The Table 1 pair (module 4 mm, z 25/25, d 100 mm) with extra [gears.*] tables."""
    kubo = Path(__file__).parents[1].joinpath("sweeps", "kubo_gears.toml").read_text()
    system = tmp_path / "sys.toml"
    system.write_text(kubo + "\n" + textwrap.dedent(tables))
    return system


ROOT = """
    [gears.modifications.pinion_root]
    amount = "{amount}"
    start_diameter = "96 mm"
    shape = "{shape}"
"""


@pytest.mark.parametrize("tables, key", [
    (ROOT.format(amount="1 mm", shape="linear"), "modifications.pinion_root.amount"),
    (ROOT.format(amount="0.5 mm", shape="parabolic"), "modifications.pinion_root.amount"),
    (ROOT.replace("pinion_root", "gear_root").format(amount="1 mm", shape="linear"),
     "modifications.gear_root.amount"),
    ("[gears.modifications.gear]\namount = \"0.5 mm\"\nstart_diameter = \"104 mm\"\n"
     "shape = \"parabolic\"\n", "tip_relief_gear"),
    ("[gears.errors]\npitch_error1 = " + str([0.0] * 24 + [0.001]) + "\n", "errors.pitch_error1"),
    ("[gears.errors]\npitch_error2 = " + str([0.0] * 24 + [-0.001]) + "\n", "errors.pitch_error2"),
    ("[gears.errors]\nrunout1 = \"1.2 mm\"\n", "errors.runout1"),
    ("[gears.errors]\nprofile_slope2 = \"-0.5 mm\"\n", "errors.profile_slope2"),
])
def test_modification_and_error_amounts_far_outside_any_gear_are_errors(tmp_path, tables, key):
    """Module 4 mm: reliefs above 0.4 mm, pitch errors and profile slopes above 0.4 mm,
    a runout above the 1 mm bottom clearance are refused, naming the key (a bare number
    is metres: 0.001 is a millimetre)."""
    one_error_line(runner.invoke(app, ["modes", str(_kubo_with(tmp_path, tables))]), key, "module")


@pytest.mark.parametrize("tables, key", [
    (ROOT.format(amount="0.2 mm", shape="linear"), "modifications.pinion_root.amount"),
    ("[gears.errors]\npitch_error1 = " + str([0.0] * 24 + [150e-6]) + "\n", "errors.pitch_error1"),
    ("[gears.errors]\nrunout2 = \"0.3 mm\"\n", "errors.runout2"),
    ("[gears.errors]\nprofile_slope1 = \"100 um\"\n", "errors.profile_slope1"),
])
def test_legal_but_implausible_modifications_and_errors_are_one_warning(tmp_path, tables, key):
    """Above 0.03 module (reliefs) or the ISO 1328-1 class 11 tolerance (errors; for
    m 4 mm, d 100 mm: f_p 49 um, f_Ha 45 um, F_r 148 um), below the error bounds."""
    res = runner.invoke(app, ["modes", str(_kubo_with(tmp_path, tables))])
    assert res.exit_code == 0, res.output
    warn = [ln for ln in res.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warn) == 1 and key in warn[0], res.stderr


def test_usual_modifications_and_errors_give_no_word(tmp_path):
    """Class-6-sized errors and a 20 um parabolic relief: no warning, no error."""
    tables = ROOT.format(amount="20 um", shape="parabolic") + \
        "[gears.errors]\npitch_error1 = " + str([0.0, 5e-6] * 12 + [0.0]) + \
        "\nrunout1 = \"10 um\"\nprofile_slope2 = \"-5 um\"\n"
    res = runner.invoke(app, ["modes", str(_kubo_with(tmp_path, tables))])
    assert res.exit_code == 0 and "warning" not in res.stderr, res.output


def test_iso1328_tolerances_by_hand():
    """ISO 1328-1:2013 formulas, class 5 (step 1) and 11 (step 8), m 4 mm, d 100 mm."""
    from dytem_fast.plausibility import iso1328_tolerances

    t5 = iso1328_tolerances(4e-3, 0.1, grade=5)
    assert t5["f_p"] == pytest.approx((0.1 + 1.6 + 5) * 1e-6)
    assert t5["f_Ha"] == pytest.approx((1.6 + 0.1 + 4) * 1e-6)
    assert t5["F_p"] == pytest.approx((0.2 + 0.55 * 10 + 2.8 + 12) * 1e-6)
    assert t5["F_r"] == pytest.approx(0.9 * t5["F_p"])
    assert iso1328_tolerances(4e-3, 0.1)["f_p"] == pytest.approx(8 * t5["f_p"])


# -------------------------------------------------------------------- provenance
def test_results_hold_their_provenance(tmp_path):
    (tmp_path / "sys.toml").write_text('preset = "ozguven1991-C"\nbearing_damping = 150.0\n')
    path = sweep_file(tmp_path, system="sys.toml")
    run_sweep(path, threads=1)
    meta = json.loads(pq.read_schema(tmp_path / "res.parquet").metadata[META_KEY])
    prov = meta["provenance"]
    import numba
    import platform

    assert prov["numba"] == numba.__version__ and prov["numpy"] == np.__version__
    assert prov["python"] == platform.python_version() and prov["cpu_count"] == os.cpu_count()
    assert prov["pyarrow"] and prov["cpu"]
    sysmeta = meta["systems"]["C"]
    assert sysmeta["text"] == (tmp_path / "sys.toml").read_text()
    assert sysmeta["w0"] == pytest.approx(load_sweep(path).systems["C"].static_load, rel=1e-15)


# ------------------------------------------------------------------------ verify
def test_dytem_verify(tmp_path):
    path = sweep_file(tmp_path)
    run_sweep(path, threads=1, chunk_points=1, layout="dataset")
    out = tmp_path / "res.parquet"
    res = runner.invoke(app, ["verify", str(out)])
    assert res.exit_code == 0 and "ok" in res.output, res.output
    part = sorted(out.glob("part-*.parquet"))[1]
    data = bytearray(part.read_bytes())
    data[len(data) // 3] ^= 0x10
    part.write_bytes(bytes(data))
    res = runner.invoke(app, ["verify", str(out)])
    assert res.exit_code == 1 and part.name in res.output, res.output
    one_error_line(runner.invoke(app, ["verify", str(tmp_path / "nothing.parquet")]), "not found")
