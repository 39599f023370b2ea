"""Bad input never crashes: property tests (hypothesis) over system and sweep TOML files.

Random invalid values (negative, zero, NaN, inf, wrong types, wrong units, garbage
strings), unknown keys, missing keys and huge grids always give a ValidationError whose
key names what the user wrote, and the CLI exits 2 with that message and no traceback.
Every base file is first checked to be valid, so an error can only come from the mutation.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from dytem_fast.cli import app
from dytem_fast import config
from dytem_fast.config import MAX_POINTS, MAX_POINTS_WITHOUT_CONFIRMATION, load_sweep, load_system
from dytem_fast.errors import ValidationError
from dytem_fast.presets import preset
from dytem_fast.system import _FIELDS, OVERRIDES

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])
runner = CliRunner()


# ------------------------------------------------------------------ TOML writing
def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k, ensure_ascii=False)


def toml_doc(top: dict, tables: dict | None = None, arrays: dict | None = None) -> str:
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in top.items()]
    for name, body in (tables or {}).items():
        lines.append(f"[{name}]")
        lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in body.items()]
    for name, items in (arrays or {}).items():
        for body in items:
            lines.append(f"[[{name}]]")
            lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------- bad values
def rule_of(name: str) -> str:
    """The rule of an override name: pos, nonneg or int (mesh overrides: pos / nonneg)."""
    if name == "mesh_stiffness":
        return "pos"
    if name.startswith("tip_relief"):
        return "nonneg"
    targets = OVERRIDES[name][1]
    return _FIELDS[targets[0]][1].rstrip("?")


def unit_of(name: str) -> str:
    return OVERRIDES[name][0]


ALWAYS_BAD = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, True, False, [], [1.0], {}, {"a": 1},
                     "", "   ", "nan", "inf m", "abc", "1 N/m; 2", "1,5", "3 kg*s", "9**9**9",
                     "(2**99)**99", "1/0", "1e999", "--", "1 m +", "2**100000"]),
    st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=12).map(lambda s: "@" + s),
    st.lists(st.floats(), min_size=1, max_size=3),
)


def bad_value(name: str):
    """Values that break the rule of ``name`` whatever its unit."""
    rule, unit = rule_of(name), unit_of(name)
    if rule == "int":
        num = st.one_of(st.integers(max_value=0, min_value=-2**62),
                        st.floats(allow_nan=False, allow_infinity=False).filter(lambda x: not x.is_integer()))
        return st.one_of(ALWAYS_BAD, num, num.map(str))
    if rule == "pos":
        num = st.one_of(st.floats(max_value=0.0), st.integers(max_value=0, min_value=-2**62))
    else:  # nonneg
        num = st.one_of(st.floats(max_value=0.0, exclude_max=True),
                        st.integers(max_value=-1, min_value=-2**62))
    with_unit = num.filter(lambda x: math.isfinite(x)).map(lambda x: f"{x!r} {unit}".strip())
    return st.one_of(ALWAYS_BAD, num, with_unit)


NAMES = sorted(n for n in OVERRIDES if n != "load_torque")
bad_override = st.sampled_from(NAMES).flatmap(lambda n: st.tuples(st.just(n), bad_value(n)))
IDENT = st.from_regex(r"[a-z][a-z0-9_]{0,15}", fullmatch=True)


def raises_naming(func, key: str) -> ValidationError:
    """func() raises ValidationError whose key contains the leaf of ``key``."""
    with pytest.raises(ValidationError) as err:
        func()
    leaf = key.rsplit(".", 1)[-1]
    assert leaf in err.value.key, (key, str(err.value))
    assert str(err.value).startswith(f"{err.value.key} = ")
    return err.value


# --------------------------------------------------------------- system files
def write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def test_valid_base_system_loads(tmp_path):
    assert load_system(write(tmp_path, "s.toml", toml_doc({"preset": "ozguven1991-C", "backlash": "0.1 mm"})))
    assert load_system(write(tmp_path, "f.toml", toml_doc(FULL_SYSTEM, {"mesh": FULL_MESH})))


@SETTINGS
@given(kv=bad_override)
def test_bad_override_value_in_a_system_file(tmp_path, kv):
    key, value = kv
    path = write(tmp_path, "s.toml", toml_doc({"preset": "ozguven1991-C", key: value}))
    raises_naming(lambda: load_system(path), key)


@settings(max_examples=20, deadline=None)
@given(value=bad_value("load_torque"))
def test_bad_load_torque(value):
    with pytest.raises(ValidationError) as err:
        preset("ozguven1991-C").replace(load_torque=value)
    assert err.value.key == "load_torque"


KNOWN_SYSTEM = {"preset", "name", "mesh", "gears", "iso", *OVERRIDES}


@SETTINGS
@given(key=IDENT.filter(lambda k: k not in KNOWN_SYSTEM), value=st.one_of(st.integers(), st.text(max_size=5)))
def test_unknown_key_in_a_system_file(tmp_path, key, value):
    path = write(tmp_path, "s.toml", toml_doc({"preset": "ozguven1991-C", key: value}))
    err = raises_naming(lambda: load_system(path), key)
    assert err.key == key and "unknown key" in err.rule


_C = preset("ozguven1991-C")
FULL_SYSTEM = {f: getattr(_C, f) for f in _FIELDS if getattr(_C, f) is not None}
FULL_MESH = {"kind": "rectangular", "mean_stiffness": _C.mesh.mean_stiffness, "contact_ratio": 1.56}
REQUIRED = sorted(f for f, (_, rule) in _FIELDS.items() if not rule.endswith("?")
                  and f not in ("shaft_damping_ratio", "mesh_damping_ratio", "backlash"))


@SETTINGS
@given(drop=st.sets(st.sampled_from(REQUIRED), min_size=1))
def test_missing_keys_of_a_system_without_preset(tmp_path, drop):
    top = {k: v for k, v in FULL_SYSTEM.items() if k not in drop}
    path = write(tmp_path, "s.toml", toml_doc(top, {"mesh": FULL_MESH}))
    with pytest.raises(ValidationError) as err:
        load_system(path)
    assert err.value.key in drop and "missing" in err.value.rule


MESH_BAD = st.one_of(
    st.tuples(st.just("mesh.kind"), st.one_of(ALWAYS_BAD, IDENT.filter(lambda k: k not in
                                                                      ("rectangular", "sinusoid", "file", "geometry")))),
    st.tuples(st.just("mesh.mean_stiffness"), bad_value("mesh_stiffness")),
    st.tuples(st.just("mesh.contact_ratio"), st.one_of(ALWAYS_BAD, st.floats(max_value=1.0, exclude_max=True),
                                                       st.floats(min_value=2.0, exclude_min=True))),
    st.tuples(st.just("mesh.stiffness_ratio"), st.one_of(ALWAYS_BAD, st.floats(max_value=0.0))),
    st.tuples(st.just("mesh.samples"), st.one_of(ALWAYS_BAD, st.integers(max_value=7, min_value=-2**62),
                                                 st.integers(min_value=10**6 + 1, max_value=2**62),
                                                 st.floats().filter(lambda x: not float(x).is_integer()))),
    st.tuples(IDENT.filter(lambda k: k not in FULL_MESH and k not in ("stiffness_ratio", "stress_pinion",
                                                                        "stress_gear"))
              .map(lambda k: "mesh." + k), st.integers()),
)


MESH_BAD = st.one_of(
    MESH_BAD,
    st.tuples(st.just("mesh.path"), st.one_of(ALWAYS_BAD, st.integers(), st.sampled_from(
        ["nope.csv", "s.toml", "bad.csv", "bad.parquet", ".", "x.txt"]))),
    st.tuples(st.just("mesh.interpolation"), st.one_of(ALWAYS_BAD, st.integers(), IDENT.filter(
        lambda k: k not in ("linear", "step", "previous", "cubic", "nearest")))),
)


@SETTINGS
@given(kv=MESH_BAD)
def test_bad_mesh_table(tmp_path, kv):
    key, value = kv
    mesh = dict(FULL_MESH)
    if key == "mesh.samples":
        mesh = {"kind": "sinusoid", "mean_stiffness": _C.mesh.mean_stiffness, "stiffness_amplitude": 0.2}
    if key in ("mesh.path", "mesh.interpolation"):
        (tmp_path / "bad.csv").write_text("position,mesh_stiffness\n0,1e8\nx,y\n")
        (tmp_path / "bad.parquet").write_bytes(b"PAR1 not really")
        _C.mesh.write(tmp_path / "good.csv")
        mesh = {"kind": "file", "path": "good.csv"}
    mesh[key.split(".", 1)[1]] = value
    path = write(tmp_path, "s.toml", toml_doc(FULL_SYSTEM, {"mesh": mesh}))
    raises_naming(lambda: load_system(path), key)


KUBO = {"z1": 25, "z2": 25, "module": "4 mm", "face_width": "15 mm", "pressure_angle": "20 deg",
        "tip_diameter1": "108 mm", "tip_diameter2": "108 mm", "centre_distance": "100 mm"}
POSITIVE_GEAR_KEYS = ("z1", "z2", "module", "face_width", "tip_diameter1", "tip_diameter2", "centre_distance")


@SETTINGS
@given(key=st.sampled_from(sorted(KUBO)), data=st.data())
def test_bad_gear_table(tmp_path, key, data):
    bad = ALWAYS_BAD
    if key in POSITIVE_GEAR_KEYS:
        bad = st.one_of(bad, st.integers(max_value=0, min_value=-2**62), st.floats(max_value=0.0))
    value = data.draw(bad)
    path = write(tmp_path, "g.toml", toml_doc({"preset": "ozguven1991-C"}, {"gears": {**KUBO, key: value}}))
    raises_naming(lambda: load_system(path), key)


def test_valid_gear_table(tmp_path):
    path = write(tmp_path, "g.toml", toml_doc({"preset": "ozguven1991-C"}, {"gears": KUBO}))
    assert load_system(path).mesh.rebuild.name == "from_geometry"


# ---------------------------------------------------------------- sweep files
BASE_SWEEP = dict(title="t", output="out.parquet", rpm=[8000.0, 9000.0])
BASE_SETTINGS = {"settle_cycles": 2, "record_cycles": 1}
BASE_CASE = {"name": "C", "system": "ozguven1991-C"}


def sweep_doc(top=None, settings_=None, case=None, vary=None, drop=()) -> str:
    top = {**BASE_SWEEP, **(top or {})}
    tables = {"settings": {**BASE_SETTINGS, **(settings_ or {})}}
    if vary:
        tables["vary"] = vary
    for k in drop:
        top.pop(k, None)
    cases = [] if "case" in drop else [{**BASE_CASE, **(case or {})}]
    return toml_doc(top, tables, {"case": cases})


def test_valid_base_sweep_loads(tmp_path):
    spec = load_sweep(write(tmp_path, "w.toml", sweep_doc(vary={"backlash": [0.0, 1e-4]})))
    assert spec.n_points == 4


BAD_SETTINGS = st.one_of(
    st.tuples(st.sampled_from(["settle_cycles", "record_cycles", "points_per_cycle", "substeps",
                               "max_steps"]),
              st.one_of(ALWAYS_BAD, st.booleans(), st.integers(max_value=-1, min_value=-2**62),
                        st.floats().filter(lambda x: not float(x).is_integer()))),
    st.tuples(st.sampled_from(["rtol", "atol", "max_step"]),
              st.one_of(ALWAYS_BAD, st.floats(max_value=0.0), st.integers(max_value=0))),
    st.tuples(st.sampled_from(["method", "model", "start", "solver"]),
              st.one_of(st.integers(), st.floats(), IDENT.filter(lambda k: k not in (
                  "ste", "approximate", "dytem", "dyte", "steady", "transient", "adaptive", "fixed",
                  "shooting")))),
    st.tuples(st.sampled_from(["locate_switches", "breakpoints"]),
              st.one_of(st.integers(), st.floats(), st.text(max_size=4), st.lists(st.booleans()))),
)

BAD_RPM = st.one_of(
    ALWAYS_BAD.filter(lambda v: not (isinstance(v, list) and v and all(
        isinstance(x, float) and math.isfinite(x) and x > 0 for x in v))),
    st.floats(max_value=0.0),
    st.lists(st.one_of(st.floats(max_value=0.0), st.sampled_from([math.nan, math.inf, "x"])), min_size=1, max_size=3)
    .map(lambda v: [9000.0] + v),
    st.fixed_dictionaries({"start": st.floats(max_value=0.0), "stop": st.just(9000.0), "num": st.just(3)}),
    st.fixed_dictionaries({"start": st.just(1000.0), "stop": st.just(9000.0),
                           "step": st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(1e-6))}),
    st.fixed_dictionaries({"start": st.just(1000.0), "stop": st.just(9000.0),
                           "num": st.one_of(st.integers(max_value=0), st.floats(), st.text(max_size=3),
                                            st.integers(min_value=10**7 + 1, max_value=2**62))}),
    st.fixed_dictionaries({"start": st.just(1000.0), "stop": st.just(9000.0), "num": st.just(3),
                           "spacing": st.text(max_size=6).filter(lambda s: s not in ("linear", "log"))}),
    st.fixed_dictionaries({"start": st.just(1000.0)}),
    st.fixed_dictionaries({"start": st.just(1000.0), "stop": st.just(9000.0), "num": st.just(3)},
                          optional={"colour": st.integers()}).filter(lambda d: "colour" in d),
)


@pytest.mark.parametrize("key", ["settle_cycles", "record_cycles", "points_per_cycle", "substeps",
                                 "max_steps", "rtol", "atol", "max_step"])
@pytest.mark.parametrize("value", [True, False])
def test_true_false_is_not_a_number_in_settings(tmp_path, key, value):
    path = write(tmp_path, "w.toml", sweep_doc(settings_={key: value}))
    raises_naming(lambda: load_sweep(path), key)


def sweep_mutation():
    """(key the error must name, sweep text)."""
    return st.one_of(
        BAD_SETTINGS.map(lambda kv: (kv[0], sweep_doc(settings_={kv[0]: kv[1]}))),
        BAD_RPM.map(lambda v: ("rpm", sweep_doc(top={"rpm": v}))),
        bad_override.map(lambda kv: (kv[0], sweep_doc(vary={kv[0]: [kv[1]]}))),
        bad_override.map(lambda kv: (kv[0], sweep_doc(case={"set": {kv[0]: kv[1]}}))),
        IDENT.filter(lambda k: k not in OVERRIDES).map(
            lambda k: (f"vary.{k}", sweep_doc(vary={k: [1.0]}))),
        IDENT.filter(lambda k: k not in OVERRIDES).map(
            lambda k: (f"case[0].set.{k}", sweep_doc(case={"set": {k: 1.0}}))),
        IDENT.filter(lambda k: k not in ("title", "output", "rpm", "settings", "case", "vary",
                                         "shooting", "continuation")).map(
            lambda k: (k, sweep_doc(top={k: 1}))),
        IDENT.filter(lambda k: k not in config.SETTINGS_KEYS + getattr(config, "CONTINUATION_KEYS", ())).map(
            lambda k: (f"settings.{k}", sweep_doc(settings_={k: 1}))),
        IDENT.filter(lambda k: k not in ("name", "system", "model", "method", "set")).map(
            lambda k: (f"case[0].{k}", sweep_doc(case={k: 1}))),
        st.sampled_from(["rpm", "case"]).map(lambda k: (k, sweep_doc(drop=(k,)))),
        st.one_of(ALWAYS_BAD, IDENT).map(lambda v: ("case[0].system", sweep_doc(case={"system": v}))),
        st.one_of(ALWAYS_BAD, IDENT).filter(lambda v: v not in ("dytem", "dyte")).map(
            lambda v: ("model", sweep_doc(case={"model": v}))),
        st.one_of(ALWAYS_BAD, IDENT).filter(lambda v: v not in ("ste", "approximate")).map(
            lambda v: ("method", sweep_doc(case={"method": v}))),
        st.sampled_from([1, 2.5, True, [1], {"a": 1}, "x.csv", ""]).map(
            lambda v: ("output", sweep_doc(top={"output": v}))),
        st.sampled_from([1, True, "x", [1, 2]]).map(lambda v: ("settings", toml_doc(
            {**BASE_SWEEP, "settings": v}, None, {"case": [BASE_CASE]}))),
        st.sampled_from([1, "x", [1, 2]]).map(lambda v: ("vary", sweep_doc(top={"vary": v}))),
    )


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=sweep_mutation())
def test_bad_sweep_file(tmp_path, case):
    key, text = case
    path = write(tmp_path, "w.toml", text)
    from dytem_fast.store import run_sweep

    # load_sweep may accept what only the grid or the run can check (the output path):
    # run_sweep validates everything before any work, so nothing here may be computed
    raises_naming(lambda: run_sweep(path, tmp_path / "never.parquet" if key != "output" else None,
                                    threads=1), key)
    assert not (tmp_path / "never.parquet").exists()


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=sweep_mutation())
def test_cli_exits_2_with_the_message(tmp_path, case):
    key, text = case
    path = write(tmp_path, "w.toml", text)
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "never.parquet")]
                        if key != "output" else ["sweep", str(path)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output, res.output  # (the line below reads (A and B) or C)
    assert "Traceback" not in res.output and res.exception is None or isinstance(res.exception, SystemExit)
    line = [ln for ln in res.output.splitlines() if ln.startswith("error: ")]
    assert line and key.rsplit(".", 1)[-1] in line[0].split(" = ")[0], res.output


# ----------------------------------------------------------------- huge grids
@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(nums=st.lists(st.integers(min_value=1, max_value=10**6), min_size=1, max_size=4))
def test_huge_grids_are_refused_or_need_confirmation(tmp_path, monkeypatch, nums):
    from dytem_fast import store, sweeper

    keys = ["bearing_stiffness", "shaft_stiffness", "backlash", "bearing_damping"]
    scale = {"bearing_stiffness": 1e8, "backlash": 1e-5}  # values of a gear drive (plausibility.py)
    vary = {k: {"start": (1.0 if k != "backlash" else 0.0) * scale.get(k, 1.0),
                "stop": 2.0 * scale.get(k, 1.0), "num": n} for k, n in zip(keys, nums)}
    path = write(tmp_path, "w.toml", sweep_doc(vary=vary))
    n = 2 * math.prod(nums)
    built = []  # sizes of the grids built: the refusal must not build the full grid
    real_build = sweeper.build_grid

    def recording_build(*args, **kwargs):
        grid = real_build(*args, **kwargs)
        built.append(grid.size)
        return grid

    monkeypatch.setattr(sweeper, "build_grid", recording_build)
    if n > MAX_POINTS:
        raises_naming(lambda: load_sweep(path), "grid")
    elif n > MAX_POINTS_WITHOUT_CONFIRMATION:
        err = raises_naming(lambda: store.run_sweep(path, tmp_path / "never.parquet", threads=1), "grid")
        assert isinstance(err, store.ConfirmationRequired)
        assert f"{n} points" in str(err) and "about" in str(err) and "--yes" in str(err)
        assert not (tmp_path / "never.parquet").exists()
    else:
        assert load_sweep(path).n_points == n
    # refused quickly: only the estimate's reduced sample grid was built, never the full one
    assert all(size <= 1000 for size in built), built


def test_cli_huge_grid_asks_for_yes_with_points_and_time(tmp_path):
    path = write(tmp_path, "w.toml", sweep_doc(top={"rpm": {"start": 1000.0, "stop": 9000.0, "num": 200_001}}))
    proc = subprocess.run([sys.executable, "-m", "dytem_fast.cli", "sweep", str(path)],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "error: grid = 200001: 200001 points, about " in proc.stderr and "--yes" in proc.stderr


@pytest.mark.parametrize("text, key", [
    ('preset = "ozguven1991-C"\nbearing_stiffness = nan\n', "bearing_stiffness"),
    ('preset = "ozguven1991-C"\nteeth_pinion = -3\n', "teeth_pinion"),
    ('preset = "ozguven1991-C"\nbacklash = "9**9**9 m"\n', "backlash"),
    ('preset = "ozguven1991-C"\n[mesh]\nkind = "sinusoid"\nmean_stiffness = 1e8\nsamples = inf\n', "mesh.samples"),
])
def test_cli_subprocess_system_file(tmp_path, text, key):
    path = write(tmp_path, "s.toml", text)
    proc = subprocess.run([sys.executable, "-m", "dytem_fast.cli", "modes", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith(f"error: {key}"), proc.stderr


# ---------------------------------------------- valid but extreme: no hang or crash
@settings(max_examples=25, deadline=None, derandomize=True)
@given(changes=st.fixed_dictionaries({}, optional={
    "bearing_stiffness": st.floats(1e3, 1e14), "bearing_damping": st.floats(0, 1e8),
    "shaft_stiffness": st.floats(1e-2, 1e10), "backlash": st.floats(0, 1e-2),
    "mesh_damping_ratio": st.floats(0, 10), "drive_torque": st.floats(1e-3, 1e5),
    "inertia_load": st.floats(1e-8, 1e3), "mass_gear": st.floats(1e-4, 1e4)}),
    rpm=st.floats(1.0, 1e6))
def test_extreme_valid_input_runs_to_a_status(changes, rpm):
    """Every run has a step budget: stiff, undamped, violent systems end with a status."""
    from dytem_fast.api import sweep

    system = preset("ozguven1991-C").replace(**changes)
    t0 = time.perf_counter()
    df = sweep(system, [rpm], settle_cycles=2, record_cycles=1, max_steps=20_000, threads=1)
    assert time.perf_counter() - t0 < 120  # a hang, not a slow machine: the first example compiles
    assert len(df) == 1 and df["status"].iloc[0] in ("ok", "max_steps", "step_underflow", "non_finite")
