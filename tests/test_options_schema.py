"""The run settings are defined once (dytem_fast.options) and every spelling of them agrees;
schema's plain-int codes are the kernel's; configuration loads without numba."""

from __future__ import annotations

import dataclasses
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

from dytem_fast import config, options, schema
from dytem_fast.errors import ValidationError

ROOT = Path(__file__).resolve().parents[1]
TABLE = {o.name: o.default for o in options.RUN_SETTINGS}


def _keyword_defaults(func) -> dict:
    return {n: p.default for n, p in inspect.signature(func).parameters.items()
            if p.kind is p.KEYWORD_ONLY}


def test_settings_dataclass_is_the_table():
    fields = {f.name: f.default for f in dataclasses.fields(options.Settings)}
    assert fields == TABLE
    assert config.SETTINGS_KEYS == tuple(TABLE)


def test_simulate_and_sweep_take_every_setting_with_its_default():
    from dytem_fast import api

    sim = _keyword_defaults(api.simulate)
    assert {k: sim[k] for k in sim if k in TABLE} == {
        k: v for k, v in TABLE.items() if k not in options.SWEEP_ONLY_SETTINGS}
    assert set(options.SWEEP_ONLY_SETTINGS).isdisjoint(sim)
    swp = _keyword_defaults(api.sweep)
    assert {k: swp[k] for k in TABLE} == TABLE


def test_cli_run_options_match_the_table():
    from dytem_fast.cli import run

    given = {n: p.default.default for n, p in inspect.signature(run).parameters.items()
             if n in TABLE}
    assert given and all(given[k] == TABLE[k] for k in given), given


def test_shooting_options_dataclass_is_the_table():
    fields = {f.name: f.default for f in dataclasses.fields(options.ShootingOptions)}
    assert fields == {o.name: o.default for o in options.SHOOTING_OPTIONS}


@pytest.mark.parametrize("kw, key", [({"direction": "sideways"}, "settings.direction"),
                                     ({"middle": 1}, "settings.middle"),
                                     ({"segments": 0}, "settings.segments"),
                                     ({"shooting": {"tol": -1}}, "settings.shooting.tol"),
                                     ({"shooting": {"bogus": 1}}, "settings.shooting.bogus")])
def test_continuation_options_checked_in_one_place(kw, key):
    with pytest.raises(ValidationError) as err:
        options.check_continuation(**kw, prefix="settings.")
    assert err.value.key == key


def test_every_rule_names_key_value_and_rule():
    for opt in options.RUN_SETTINGS:
        with pytest.raises(ValidationError) as err:
            options.Settings(**{opt.name: "not a value"})
        assert err.value.key == opt.name and err.value.value == "not a value"


def test_schema_history_columns_are_the_kernels():
    """The history's column names (schema) index the kernel's history array (layout)."""
    from dytem_fast.kernel import layout

    h_names = ("H_TIME", "H_POS", "H_W", "H_TOOTH", "H_S1", "H_S2", "H_DTE", "H_Y1", "H_Y2",
               "H_FB1", "H_FB2", "H_T1", "H_T2", "H_REGIME", "H_KM", "H_XS")
    assert [getattr(layout, h) for h in h_names] == list(schema.HISTORY_INDEX.values())
    assert schema.N_HIST == layout.N_HIST
    assert schema.STATUS_NAMES[layout.OK] == "ok" and schema.MODELS["dyte"] == layout.MODEL_DYTE


def test_options_of_other_modules_are_the_same_objects_or_values():
    from dytem_fast import continuation, runup, shooting

    assert continuation.DIRECTIONS == options.DIRECTIONS and runup.MARCHES == options.MARCHES


def test_loading_every_sweep_file_imports_no_numba():
    code = (
        "import sys, pathlib\n"
        "from dytem_fast import config\n"
        "n = 0\n"
        f"for f in sorted(pathlib.Path({str(ROOT / 'sweeps')!r}).glob('*.toml')):\n"
        "    if '[[case]]' in f.read_text():\n"
        "        config.load_sweep(f); n += 1\n"
        "    else:\n"
        "        config.load_mesh_and_system(f)\n"
        "bad = [m for m in ('numba', 'dytem_fast.kernel.jit', 'dytem_fast.kernel.pack',\n"
        "                   'dytem_fast.shooting', 'dytem_fast.continuation', 'dytem_fast.runup')\n"
        "       if m in sys.modules]\n"
        "print(n, bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    n, bad = out.stdout.split(" ", 1)
    assert int(n) >= 8 and bad.strip() == "[]", out.stdout


def _imports(module: str) -> set[str]:
    """The dytem_fast modules (and numba) that ``module`` imports, anywhere in the file
    (imports inside functions too), as dotted names."""
    import ast

    path = ROOT / "dytem_fast" / (module.replace(".", "/") + ".py")
    package = ("dytem_fast." + module).rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rsplit(".", 1)[0]
            mod = (f"{base}.{node.module}" if node.module else base) if node.level else node.module
            found.add(mod)
            found.update(f"{mod}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    return found


@pytest.mark.parametrize("module, forbidden", [
    ("options", ("numba", "dytem_fast.kernel", "dytem_fast.shooting", "dytem_fast.sweeper")),
    ("schema", ("numba", "dytem_fast.kernel", "pandas")),
    ("config", ("numba", "dytem_fast.kernel", "dytem_fast.shooting", "dytem_fast.continuation",
                "dytem_fast.runup", "dytem_fast.sweeper")),
    ("system_file", ("numba", "dytem_fast.kernel", "dytem_fast.config")),
    ("modes", ("dytem_fast.kernel", "dytem_fast.shooting")),
    ("simulation", ("dytem_fast.shooting", "dytem_fast.plots", "dytem_fast.api",
                    "dytem_fast.sweeper", "dytem_fast.continuation")),
    ("periodmap", ("dytem_fast.shooting", "dytem_fast.plots", "dytem_fast.api",
                   "dytem_fast.sweeper", "dytem_fast.continuation")),
    ("shooting", ("dytem_fast.plots", "dytem_fast.api", "dytem_fast.sweeper",
                  "dytem_fast.continuation")),
    ("summary", ("dytem_fast.plots",)),
])
def test_imports_go_down(module, forbidden):
    # the kernel's layout (codes, array sizes) is plain Python, below the jitted kernel
    bad = sorted(m for m in _imports(module) if m.startswith(forbidden)
                 and not m.startswith("dytem_fast.kernel.layout"))
    assert not bad, f"{module} imports {bad}"


def test_import_scanner_sees_imports_inside_functions():
    assert "dytem_fast.shooting.simulate_shooting" in _imports("api")
    assert "dytem_fast.system.OVERRIDES" in _imports("config")  # inside load_sweep's helpers
    assert len(options.RUN_SETTINGS) == 17  # README "Options, names and the two entry points"
