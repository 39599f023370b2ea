"""Fuzzing `dytem sweep`: a valid sweep file with one or two values replaced by hostile
ones (wrong types, huge and negative numbers, control characters, NUL, paths that climb
out, absolute paths, non-UTF-8 bytes) and hostile CLI options.

Whatever the input: the exit code is 0 (it ran), 1 (it ran, points failed) or 2 (bad
input, exactly one ``error:`` line and no traceback), never anything else; and no file
appears anywhere but at the output the run chose (in the sweep file's folder or the
current one), the sandbox around them is checked file by file.
"""

from __future__ import annotations

import os
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from dytem_fast.cli import app

runner = CliRunner()

BASE = {
    "title": '"fuzz"',
    "output": '"out.parquet"',
    "rpm": "[8000.0, 10000.0]",
    "settle_cycles": "1",
    "record_cycles": "1",
    "points_per_cycle": "8",
    "system": '"ozguven1991-C"',
    "backlash": '"0.05 mm"',
}
TOP, SETTINGS, CASE = ("title", "output", "rpm"), ("settle_cycles", "record_cycles", "points_per_cycle"), ("system",)

HOSTILE = st.sampled_from([
    '"../../escape.parquet"', '"/tmp/dytem-fuzz-abs/x.parquet"', '"a\\u0000b.parquet"',
    '"' + "x" * 300 + '.parquet"', '"sub/../../up.parquet"', '"."', '""', '"out.csv"',
    '"out.parquet/"', '"\\u001b[31mred"', '"line\\nbreak"', "-5", "0", "1e308", "-1e308",
    "1e9", "nan", "inf", "-inf", "true", "[]", "[1, 2, 3]", "[9000.0, 9000.0]", '{ a = 1 }',
    '"ten"', '"5 mm"', '"9**9**9 m"', '"1 parsec"', "1000000000000000000", "3.5",
    '"../other/pyproject.toml"', '"/etc/passwd"', '"/proc/self/environ"', '"ozguven1991-Z"',
    '{ start = 1, stop = 0, step = 1 }', '{ start = 8000, stop = 9000, num = -1 }',
])
CLI_HOSTILE = st.sampled_from([
    [], ["--threads", "0"], ["--threads", "-3"], ["--chunk-points", "0"], ["--layout", "zip"],
    ["--scheduler", "tls://10.0.0.1:1"], ["--scheduler", "ws://x:1"], ["--scheduler", "local:0"],
    ["-o", "/proc/x.parquet"], ["-o", "nofolder/../x.parquet"], ["-o", "nofolder/sub/../../y.parquet"], ["-o", "x.txt"],
    ["--resume"], ["--force"], ["--tls-key", "/nonexistent"], ["--chunk-points", "1"],
])


def sweep_text(values: dict) -> str:
    v = {**BASE, **values}
    top = "\n".join(f"{k} = {v[k]}" for k in TOP)
    sets = "\n".join(f"{k} = {v[k]}" for k in SETTINGS)
    return (f"{top}\n[settings]\n{sets}\n[[case]]\nname = \"C\"\nsystem = {v['system']}\n"
            f"set = {{ backlash = {v['backlash']} }}\n")


def snapshot(root: Path) -> set:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(changes=st.dictionaries(st.sampled_from(sorted(BASE)), HOSTILE, min_size=1, max_size=2),
       options=CLI_HOSTILE, raw_bytes=st.booleans())
def test_hostile_sweep_files_and_options(tmp_path_factory, changes, options, raw_bytes):
    root = tmp_path_factory.mktemp("fuzz")
    work = root / "work"
    (work / "sweeps").mkdir(parents=True)
    (root / "other").mkdir()
    (root / "other" / "pyproject.toml").write_text('[project]\nname = "secret"\n')
    path = work / "sweeps" / "s.toml"
    text = sweep_text(changes)
    path.write_bytes(text.encode() + (b"\n# \xff\xfe\n" if raw_bytes else b""))
    before = snapshot(root)
    old = os.getcwd()
    os.chdir(work)
    try:
        res = runner.invoke(app, ["sweep", str(path), *options])
    finally:
        os.chdir(old)
    assert res.exit_code in (0, 1, 2), (res.exit_code, res.output, text, options)
    assert "Traceback" not in res.output, (res.output, text, options)
    if res.exit_code == 2:
        errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
        assert len(errors) == 1, (res.stderr, text, options)
        others = [ln for ln in res.stderr.splitlines()
                  if not ln.startswith(("error:", "warning:", "note:"))]
        assert not others, (res.stderr, text, options)
    # nothing outside the sandbox's own folders, and inside them only results
    new = snapshot(root) - before
    for name in new:  # the sweep file's folder or the current one, results only
        assert name.startswith("work/"), (name, text, options)
        assert ".parquet" in name, (name, text, options)
    assert not Path("/tmp/dytem-fuzz-abs").exists()
    assert not (root / "escape.parquet").exists() and not (root.parent / "escape.parquet").exists()


def test_the_unchanged_base_runs(tmp_path, monkeypatch):
    """The fuzz base is a valid sweep: the examples that keep it valid really run."""
    (tmp_path / "sweeps").mkdir()
    path = tmp_path / "sweeps" / "s.toml"
    path.write_text(sweep_text({}))
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, ["sweep", str(path)])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "sweeps" / "out.parquet").is_file()
