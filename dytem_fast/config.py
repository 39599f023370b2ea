"""TOML files: gear systems and sweeps. Plain numbers are SI; strings carry units.

System file (every key optional when ``preset`` is given)::

    preset = "ozguven1991-C"          # start from a preset ...
    name = "C, stiffer bearings"
    bearing_stiffness = "2e7 lbf/in"   # ... and override (names: system.OVERRIDES)
    [mesh]                             # optional: replace the mesh excitation
    kind = "rectangular"               # rectangular | sinusoid | file | geometry
    mean_stiffness = "1.477e6 lbf/in"
    contact_ratio = 1.56

Sweep file::

    title = "Bearing stiffness study"
    output = "results/bearings.parquet"
    rpm = { start = 4000, stop = 16000, step = 250 }   # or a list
    [settings]                          # solver settings, as simulate()
    settle_cycles = 100
    # start = "shooting": periodic steady states (dytem_fast.continuation), with
    # direction = "up" | "down" | "both" | "none", middle = true, segments = 4
    # (speed segments per branch run in parallel; default automatic), and a
    # [settings.shooting] table of dytem_fast.options.ShootingOptions (tol = 1e-6, ...)
    # poincare = 256, max_period = 8: Poincare samples and response type (issue 12);
    # march = "up" | "down" | "both": time-marched run-up / run-down (dytem_fast.runup)
    [[case]]                            # one or more systems
    name = "C"
    system = "ozguven1991-C"            # preset name or system file (relative path)
    model = "dytem"                     # or "dyte"
    set = { bearing_damping = "100 lbf*s/in" }   # inline overrides
    [vary]                              # Cartesian product with rpm
    bearing_stiffness = { start = 1e8, stop = 1e10, num = 5, spacing = "log" }
    # parameters varied together: names joined by "+", a list of value lists
    "shaft_stiffness_pinion+shaft_stiffness_gear" = [[1920.7, 3389.5], [19207, 33895]]

Unknown keys are errors; every error names the key, the value and the rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ValidationError
from .options import CONTINUATION_KEYS, SETTING_NAMES, Settings, check_continuation, check_march
from .schema import METHODS, MODELS
# the system files (re-exported: config is the one module to load any TOML file from)
from .system_file import (GEAR_DEFINED, MESH_KINDS, SYSTEM_TABLES,  # noqa: F401
                          check_both_and_one_agree, gear_system_fields, load_mesh,
                          load_mesh_and_system, load_system, read_toml, system_from_mapping)
from .units import to_si

#: the [settings] keys of the run settings (dytem_fast.options.RUN_SETTINGS)
SETTINGS_KEYS = SETTING_NAMES
#: [settings] key of a time-marched run-up / run-down (issue 12, dytem_fast.runup)
MARCH_KEY = "march"
#: the grid-size limit above which the CLI asks for --yes
MAX_POINTS_WITHOUT_CONFIRMATION = 100_000
#: grids above this are refused (the flattened grid needs ~0.5 kB a point)
MAX_POINTS = 20_000_000


# ------------------------------------------------------------------------- sweeps
@dataclass
class SweepSpec:
    """A parsed, validated sweep file."""

    path: Path
    text: str
    title: str
    output: Path
    systems: dict
    models: dict
    methods: dict
    rpm: np.ndarray
    vary: dict
    settings: dict = field(default_factory=dict)
    #: issue 7: {"direction", "middle", "segments", "shooting"} of a sweep by shooting (settings.start
    #: = "shooting"), run by dytem_fast.continuation.continuation_sweep; None otherwise
    continuation: dict | None = None
    #: case name -> {"system_file", "text"} of the cases given by a system file (provenance)
    system_sources: dict = field(default_factory=dict)
    #: issue 12: "up", "down" or "both" for a time-marched run-up / run-down
    #: (dytem_fast.runup); None otherwise
    march: str | None = None

    @property
    def n_points(self) -> int:
        """Points of the grid: systems x rpm x the product of the vary lists."""
        n = len(self.systems) * self.rpm.size
        for vals in self.vary.values():
            n *= len(vals)
        return n


def _values(key: str, spec, unit: str) -> list:
    """A list of values from a list or {start, stop, step} / {start, stop, num, spacing}."""
    if isinstance(spec, list):
        if not spec:
            raise ValidationError(key, spec, "needs at least one value")
        return [to_si(v, unit, key) for v in spec]
    if isinstance(spec, dict):
        unknown = set(spec) - {"start", "stop", "step", "num", "spacing"}
        if unknown:
            raise ValidationError(f"{key}.{sorted(unknown)[0]}", spec[sorted(unknown)[0]],
                                  "unknown key; known: start, stop, step, num, spacing")
        for k in ("start", "stop"):
            if k not in spec:
                raise ValidationError(f"{key}.{k}", None, "missing")
        start = to_si(spec["start"], unit, f"{key}.start")
        stop = to_si(spec["stop"], unit, f"{key}.stop")
        if "step" in spec:
            step = to_si(spec["step"], unit, f"{key}.step")
            if step <= 0:
                raise ValidationError(f"{key}.step", spec["step"], "must be > 0")
            if stop < start:
                raise ValidationError(f"{key}.stop", spec["stop"], "must be >= start")
            count = math.floor((stop - start) / step + 1e-9) + 1
            if count > 10_000_000:
                raise ValidationError(f"{key}.step", spec["step"], f"gives {count} values; at most 1e7")
            return list(start + step * np.arange(count))
        num = spec.get("num")
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ValidationError(f"{key}.num", num, "must be a whole number >= 1 (or give step)")
        if num > 10_000_000:
            raise ValidationError(f"{key}.num", num, "at most 1e7 values")
        spacing = spec.get("spacing", "linear")
        if spacing == "log":
            if start <= 0 or stop <= 0:
                raise ValidationError(f"{key}.start", spec["start"], "log spacing needs start, stop > 0")
            return list(np.geomspace(start, stop, num))
        if spacing != "linear":
            raise ValidationError(f"{key}.spacing", spacing, "must be 'linear' or 'log'")
        return list(np.linspace(start, stop, num))
    return [to_si(spec, unit, key)]


def load_sweep(path: str | Path) -> SweepSpec:
    """Parse and validate a sweep file (nothing is computed)."""
    path = Path(path)
    data, text = read_toml(path)
    known = {"title", "output", "rpm", "settings", "case", "vary"}
    for key in data:
        if key not in known:
            raise ValidationError(key, data[key], f"unknown key; known: {', '.join(sorted(known))}")
    title = str(data.get("title", path.stem))
    output = _output_path(data, path)
    rpm = _speeds(data)
    settings = _settings_table(data)
    systems, models, methods, sources = _cases(data.get("case"), settings, path)
    vary = _vary(data.get("vary", {}), len(systems) * rpm.size)
    continuation = _continuation_settings(settings)  # issue 7; None: a time-marching sweep
    if continuation is not None and np.unique(rpm).size != rpm.size:  # continuation steps along speed
        raise ValidationError("rpm", data["rpm"], "a sweep by shooting needs distinct speeds "
                                                  "(a speed given twice)")
    march = _march_setting(settings, continuation, rpm, data.get("rpm"))
    for key in ("poincare", "max_period"):
        if continuation is not None and key in settings:  # issue 12: time marching only
            raise ValidationError(f"settings.{key}", settings[key], 'needs a time-marching sweep '
                                  '(a sweep by shooting, start = "shooting" or a direction, has '
                                  'no Poincare samples)')
    run_settings = {k: v for k, v in settings.items()
                    if k not in ("model", "method", MARCH_KEY) + CONTINUATION_KEYS}
    if continuation is not None:
        run_settings["start"] = "shooting"
    spec = SweepSpec(path, text, title, output, systems, models, methods, rpm, vary, run_settings,
                     continuation, sources, march)
    Settings(**run_settings)
    _check_varied_values(systems, vary)
    return spec


def _output_path(data: dict, path: Path) -> Path:
    """The ``output`` key: a .parquet path, relative to the sweep file's folder."""
    output = data.get("output", f"results/{path.stem}.parquet")
    if not isinstance(output, str) or not output.endswith(".parquet"):
        raise ValidationError("output", output, "must be the path of a .parquet results file")
    _check_path_text("output", output)
    output = Path(output)
    if not output.is_absolute():  # like every path in a sweep file: from the file's folder
        output = path.absolute().parent / output
    return output


def _speeds(data: dict) -> np.ndarray:
    """The ``rpm`` key: pinion speeds (rev/min), each finite and > 0."""
    if "rpm" not in data:
        raise ValidationError("rpm", None, "missing: pinion speeds as a list or {start, stop, step}")
    rpm = np.array(_values("rpm", data["rpm"], ""), dtype=float)
    if np.any(~np.isfinite(rpm)) or np.any(rpm <= 0):
        raise ValidationError("rpm", data["rpm"], "every speed must be a finite number > 0 (rev/min)")
    return rpm


def _settings_table(data: dict) -> dict:
    """The [settings] table: known keys only (run settings, continuation options, march)."""
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise ValidationError("settings", settings, "must be a table")
    known = SETTINGS_KEYS + CONTINUATION_KEYS + (MARCH_KEY,)
    for key in settings:
        if key not in known:
            raise ValidationError(f"settings.{key}", settings[key],
                                  f"unknown key; known: {', '.join(known)}")
        if isinstance(settings[key], bool) and key not in ("locate_switches", "breakpoints", "middle"):
            raise ValidationError(f"settings.{key}", settings[key], "must be a number or a name, not true/false")
    return settings


def _cases(cases, settings: dict, path: Path) -> tuple[dict, dict, dict, dict]:
    """The [[case]] tables: (systems, models, methods, sources), each keyed by case name."""
    if not isinstance(cases, list) or not cases:
        raise ValidationError("case", cases, "needs at least one [[case]] with a system")
    systems, models, methods, sources = {}, {}, {}, {}
    for i, case in enumerate(cases):
        where = f"case[{i}]"
        system = _case_system(case, where, path)
        name = str(case.get("name", case["system"]))
        if name in systems:
            raise ValidationError(f"{where}.name", name, "two cases have the same name")
        systems[name] = system.replace(name=name)
        if str(case["system"]).endswith(".toml"):  # provenance: the system file's own text
            src = path.parent / str(case["system"])
            sources[name] = {"system_file": str(case["system"]), "text": src.read_bytes().decode("utf-8")}
        models[name] = case.get("model", settings.get("model", "dytem"))
        methods[name] = case.get("method", settings.get("method", "ste"))
        for what, val, allowed in (("model", models[name], tuple(MODELS)),
                                   ("method", methods[name], tuple(METHODS))):
            if not isinstance(val, str) or val not in allowed:
                raise ValidationError(f"{where}.{what}" if what in case else f"settings.{what}", val,
                                      f"must be one of {', '.join(allowed)}")
    return systems, models, methods, sources


def _case_system(case, where: str, path: Path):
    """The system of one [[case]]: its preset or file, with its ``set`` overrides."""
    from .system import OVERRIDES

    if not isinstance(case, dict):
        raise ValidationError(where, case, "must be a table")
    unknown = set(case) - {"name", "system", "model", "method", "set"}
    if unknown:
        k = sorted(unknown)[0]
        raise ValidationError(f"{where}.{k}", case[k], "unknown key; known: name, system, model, method, set")
    if "system" not in case:
        raise ValidationError(f"{where}.system", None, "missing: a preset name or a system file")
    if isinstance(case["system"], str):
        _check_path_text(f"{where}.system", case["system"])
    system = load_system(case["system"], path.parent, key=f"{where}.system")
    if "set" in case:
        if not isinstance(case["set"], dict):
            raise ValidationError(f"{where}.set", case["set"], "must be a table of overrides")
        for k in case["set"]:
            if k not in OVERRIDES:
                raise ValidationError(f"{where}.set.{k}", case["set"][k],
                                      f"unknown parameter; known: {', '.join(sorted(OVERRIDES))}")
        check_both_and_one_agree(case["set"], f"{where}.set.")
        system = system.replace(**case["set"])
    return system


def _vary(raw_vary, n_base: int) -> dict:
    """The [vary] table: parameter (or "a+b" varied together) -> SI values; ``n_base``:
    the points before varying (cases x speeds), for the grid-size limit."""
    from .system import OVERRIDES

    vary = {}
    if not isinstance(raw_vary, dict):
        raise ValidationError("vary", raw_vary, "must be a table parameter = values")
    for key, spec in raw_vary.items():
        check_grid_size(n_base * math.prod(len(v) for v in vary.values()))
        names = key.split("+")
        for name in names:
            if name not in OVERRIDES:
                raise ValidationError(f"vary.{key}", spec, f"unknown parameter {name!r}; known: {', '.join(sorted(OVERRIDES))}")
        if len(names) == 1:
            vary[key] = _values(f"vary.{key}", spec, OVERRIDES[key][0])
            continue
        if not isinstance(spec, list) or not spec:
            raise ValidationError(f"vary.{key}", spec, f"parameters varied together need a list of [{', '.join(names)}] values")
        rows = []
        for row in spec:
            if not isinstance(row, list) or len(row) != len(names):
                raise ValidationError(f"vary.{key}", row, f"each entry must list {len(names)} values, one per parameter")
            rows.append(tuple(to_si(v, OVERRIDES[n][0], f"vary.{key}") for n, v in zip(names, row)))
        vary[key] = rows
    check_grid_size(n_base * math.prod(len(v) for v in vary.values()))
    return vary


def _check_varied_values(systems: dict, vary: dict) -> None:
    """Each varied value applied to each case (each value once, not every grid variant:
    build_grid checks every point before any work, and 10^6-point grids load fast)."""
    for sys_ in systems.values():
        for key, vals in vary.items():
            names = key.split("+")
            for val in _some_values(vals):
                sys_.replace(**dict(zip(names, val if len(names) > 1 else (val,))))


def _check_path_text(key: str, value: str) -> None:
    """A path from a file: no NUL or other control characters, no part longer than a file
    system allows (255 bytes)."""
    if any(ord(c) < 32 or ord(c) == 127 for c in value):
        raise ValidationError(key, value, "a path cannot hold control characters")
    if any(len(part.encode("utf-8", "surrogatepass")) > 255 for part in Path(value).parts):
        raise ValidationError(key, value, "a file or folder name is longer than 255 bytes")


def check_grid_size(n: int) -> None:
    """A grid of ``n`` points is allowed (at most MAX_POINTS), else a ValidationError."""
    if n > MAX_POINTS:
        raise ValidationError("grid", n, f"points (cases x rpm x vary): more than {MAX_POINTS:.0e} in "
                                         "one sweep file; split it (e.g. one file per case)")




def _some_values(vals: list) -> list:
    """The values of a varied key that load_sweep checks: all up to 100, else the first
    and last 50 and the extremes (the rules are bounds, so the extremes decide)."""
    if len(vals) <= 100:
        return vals
    out = list(vals[:50]) + list(vals[-50:])
    if not isinstance(vals[0], tuple):
        out += [min(vals), max(vals)]
    return out


def _march_setting(settings: dict, continuation, rpm: np.ndarray, rpm_spec) -> str | None:
    """The ``march`` key of [settings] (issue 12), validated: None when absent."""
    if MARCH_KEY not in settings:
        return None
    march = settings[MARCH_KEY]
    if continuation is not None:
        raise ValidationError(f"settings.{MARCH_KEY}", march, "is a time-marched run-up / run-down; "
                              'a sweep by shooting (start = "shooting", direction) continues '
                              "along speed already")
    try:
        check_march(march, rpm)
    except ValidationError as exc:
        key = f"settings.{MARCH_KEY}" if exc.key == MARCH_KEY else exc.key
        raise ValidationError(key, march if exc.key == MARCH_KEY else rpm_spec, exc.rule) from None
    return march


def _continuation_settings(settings: dict) -> dict | None:
    """The continuation part of a sweep file's [settings] (issue 7), validated: None for a
    time-marching sweep; else {"direction", "middle", "segments", "shooting"} (``start = "shooting"``
    without a direction: every speed shot on its own, direction "none")."""
    given = [k for k in CONTINUATION_KEYS if k in settings]
    start = settings.get("start")
    if start != "shooting":
        if given and start is not None:
            raise ValidationError(f"settings.{given[0]}", settings[given[0]],
                                  f'needs start = "shooting" (start is {start!r})')
        if not given:
            return None
    return check_continuation(settings.get("direction", "none"), settings.get("middle", True),
                              settings.get("segments"), settings.get("shooting", {}),
                              prefix="settings.")
