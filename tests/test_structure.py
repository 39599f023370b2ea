"""The package's shape, read from its source (issue 13): imports go down the layer map,
no import circle of any length, ``config`` and ``dytem --version`` import no numba, no
module over 500 lines and no function over 80 lines, and no module that imports a name it
does not use (a re-export shim: callers import a name from the module that defines it).

Imports are read with :mod:`ast` from every ``dytem_fast`` file, those inside functions
(the lazy ones) included, relative imports resolved; an edge goes to the module named
(``from .mesh import table`` is an edge to ``mesh.table``), not to the packages around
it. Module names below are relative to ``dytem_fast`` (``mesh.table``, ``__init__`` for
the package itself).

Violations that exist today in code owned by other parts of issue 13 are listed in
:data:`KNOWN_VIOLATIONS`. A listed violation that no longer occurs fails the test too, so
the list can only shrink: remove its line when the code is fixed.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = ROOT / "dytem_fast"

#: Layer of each module (lower number = lower layer; a module may import from its own
#: layer or lower ones). A key naming a package (``mesh``, ``kernel``, ``backends``,
#: ``plots``) covers every module in it; a new top-level module must be added here.
LAYERS = {
    # 1 ground
    "__init__": 1,  # only __version__ and names resolved lazily by string (importlib)
    "errors": 1, "units": 1, "interrupt": 1, "ownership": 1,
    # 2 mesh tables, in steps of their own: tooth -> geometry -> stiffness, stress -> STE
    # -> sampled curves -> table -> build (bodies needs nothing of the others); a new
    # mesh module falls under "mesh", the top step
    "mesh.tooth": 2.0, "mesh.bodies": 2.0, "mesh.geometry": 2.1, "mesh.stiffness": 2.2,
    "mesh.stress": 2.2, "mesh.ste": 2.3, "mesh.curves": 2.4, "mesh.table": 2.5, "mesh.build": 2.6,
    "mesh": 2.7,
    # 3 the model
    "system": 3, "plausibility": 3, "presets": 3, "modes": 3, "iso6336": 3, "campbell": 3,
    "spectra": 3,
    # 4 settings, names, parsing, result files
    "options": 4, "schema": 4, "config": 4, "system_file": 4, "results": 4,
    # 5 the Dormand-Prince kernel and its inputs/outputs
    "kernel": 5,
    "kernel.layout": 4,  # the kernel's codes and array layouts: plain Python, no numba
    # 6 one operating point
    "simulation": 6, "periodmap": 6, "shooting": 6, "response": 6,
    # 7 many points
    "sweeper": 7, "sweep_table": 7, "runup": 7, "continuation": 7, "branches": 7,
    "arclength": 7, "bifurcations": 7,
    # 8 the public entry points
    "api": 8,
    # 9 where sweeps run and land
    "backends": 9, "storage": 9, "store": 9,
    # 10 reports and the command line
    "summary": 10, "plots": 10, "cli": 10, "cli_common": 10, "cli_inspect": 10,
    "cli_results": 10,
}

MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80
#: the kernel's stepping loop reads as one piece (it calls named helpers for the step,
#: the controller, breakpoints, switches and output), so it may be longer
STEPPING_LOOP = {"kernel.driver.march"}
MAX_STEPPING_LOOP_LINES = 170

#: Violations accepted on purpose, one line each, in the test's own words
#: ("long function: kernel.output.record", "circle: a -> b", "upward: a -> b"). Empty:
#: the package meets every rule. A listed violation that no longer occurs fails the test
#: too (it names the stale line), so the list can only shrink.
KNOWN_VIOLATIONS: set[str] = {
    # names imported only to be read from there, in modules of other parts of issue 13
    "re-export: arclength.BRANCH_END_KINDS", "re-export: arclength.COMPLEX_TOL",
    "re-export: arclength.interpolate_crossing",
    "re-export: cli.EXIT_BUG", "re-export: cli.EXIT_OK",
    "re-export: config.GEAR_DEFINED", "re-export: config.MESH_KINDS",
    "re-export: config.SYSTEM_TABLES", "re-export: config.gear_system_fields",
    "re-export: config.load_mesh", "re-export: config.load_mesh_and_system",
    "re-export: config.system_from_mapping",
    "re-export: continuation.DIRECTIONS", "re-export: continuation.COEXIST_TOLERANCE",
    "re-export: continuation.END_POINTS", "re-export: continuation.END_REFINE",
    "re-export: continuation.JUMP_AMPLITUDE", "re-export: continuation.JUMP_CONTRAST",
    "re-export: continuation.JUMP_TOLERANCE",
    "re-export: plots._common.GRID_COLUMNS",
    "re-export: schema.N_RED", "re-export: schema.PC_HEAD", "re-export: schema.PC_UNIT",
    "re-export: schema.PC_VALUES",
}


# --------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class Import:
    source: str  # importing module
    target: str  # imported module
    line: int

    def __str__(self) -> str:
        return f"{module_path(self.source)}:{self.line} imports {self.target}"


def module_names(package_dir: Path) -> dict[str, Path]:
    """Module name (relative to the package, ``__init__`` for the root) -> file."""
    names = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = list(path.relative_to(package_dir).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts.pop()
        names[".".join(parts)] = path
    return names


def module_path(name: str) -> str:
    """The file of a module of dytem_fast, relative to the repository (for messages)."""
    if name == "__init__":
        return "dytem_fast/__init__.py"
    rel = name.replace(".", "/")
    return f"dytem_fast/{rel}/__init__.py" if (PACKAGE_DIR / rel).is_dir() else f"dytem_fast/{rel}.py"


def _package_of(name: str, path: Path) -> list[str]:
    """The package a module's relative imports start from (as name parts)."""
    if name == "__init__":
        return []
    parts = name.split(".")
    return parts if path.name == "__init__.py" else parts[:-1]


def _resolve(dotted: list[str], known: dict) -> str | None:
    """Module name of ``dotted`` (parts below the package), or None if not in it."""
    name = ".".join(dotted) if dotted else "__init__"
    return name if name in known else None


def imports_of(name: str, path: Path, known: dict, package: str = "dytem_fast") -> list[Import]:
    """Every import of the package's own modules in one file, at any depth of its tree."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == package:
                    targets.append(parts[1:])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = _package_of(name, path)
                base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
                parts = base + (node.module.split(".") if node.module else [])
            elif node.module and node.module.split(".")[0] == package:
                parts = node.module.split(".")[1:]
            else:
                continue
            for alias in node.names:  # ``from . import table`` names a module
                sub = _resolve(parts + [alias.name], known)
                targets.append(sub.split(".") if sub else parts)
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None))
              == "import_module" and node.args and isinstance(node.args[0], ast.Constant)
              and str(node.args[0].value).split(".")[0] == package):
            targets.append(str(node.args[0].value).split(".")[1:])
        for parts in targets:
            target = _resolve(parts, known)
            while target is None and parts:  # ``from .x import name``: x itself
                parts = parts[:-1]
                target = _resolve(parts, known)
            if target is not None and target != name:
                found.append(Import(name, target, node.lineno))
    return sorted(set(found), key=lambda e: (e.line, e.target))  # one edge per line and module


def import_graph(package_dir: Path = PACKAGE_DIR, package: str = "dytem_fast") -> list[Import]:
    known = module_names(package_dir)
    return [imp for name, path in known.items() for imp in imports_of(name, path, known, package)]


def layer_of(name: str) -> float | None:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        key = ".".join(parts[:i])
        if key in LAYERS:
            return LAYERS[key]
    return None


def circles(edges: list[Import]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    graph: dict[str, set] = {}
    for e in edges:
        graph.setdefault(e.source, set()).add(e.target)
        graph.setdefault(e.target, set())
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(out)


def circle_path(component: list[str], edges: list[Import]) -> list[Import]:
    """One closed chain of imports through a component, for the message."""
    inside = set(component)
    nxt: dict[str, list[Import]] = {}
    for e in edges:
        if e.source in inside and e.target in inside:
            nxt.setdefault(e.source, []).append(e)
    start, seen, chain = component[0], {}, []
    v = start
    while v not in seen:  # follow edges until a module repeats: that part is a circle
        seen[v] = len(chain)
        e = min(nxt[v], key=lambda e: (e.target != start, e.target))
        chain.append(e)
        v = e.target
    return chain[seen[v]:]


def long_functions(name: str, path: Path) -> list[tuple[str, int, int]]:
    """(qualified name, first line, lines) of every function: def line to last line,
    the docstring not counted."""
    tree = ast.parse(path.read_text(), str(path))
    out = []

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                qual = f"{prefix}.{child.name}"
                lines = child.end_lineno - child.lineno + 1
                doc = child.body[0] if child.body else None
                if isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant) \
                        and isinstance(doc.value.value, str):
                    lines -= doc.end_lineno - doc.lineno + 1
                out.append((qual, child.lineno, lines))
                visit(child, qual)
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}.{child.name}")
            else:
                visit(child, prefix)

    visit(tree, name)
    return out


# ------------------------------------------------------------------------ the rules
def circle_violations(edges) -> dict[str, str]:
    """One entry per import that lies on a circle (both ends in one strongly connected
    component), so that breaking a circle only removes entries."""
    found = {}
    for comp in circles(edges):
        chain = "import circle: " + "; ".join(str(e) for e in circle_path(comp, edges))
        inside = set(comp)
        for e in edges:
            if e.source in inside and e.target in inside:
                found[f"circle: {e.source} -> {e.target}"] = f"{e}, on the {chain}"
    return found


def upward_violations(edges) -> dict[str, str]:
    found = {}
    for e in edges:
        src, dst = layer_of(e.source), layer_of(e.target)
        if src is not None and dst is not None and dst > src:
            key = f"upward: {e.source} -> {e.target}"
            detail = f"{e} (layer {src} imports layer {dst})"
            found[key] = found[key] + "; " + detail if key in found else detail
    return found


def length_violations(known: dict) -> dict[str, str]:
    found = {}
    for name, path in known.items():
        n = len(path.read_text().splitlines())
        if n > MAX_MODULE_LINES:
            found[f"long module: {name}"] = f"{module_path(name)} has {n} lines (> {MAX_MODULE_LINES})"
        for qual, line, lines in long_functions(name, path):
            limit = MAX_STEPPING_LOOP_LINES if qual in STEPPING_LOOP else MAX_FUNCTION_LINES
            if lines > limit:
                found[f"long function: {qual}"] = (f"{module_path(name)}:{line} {qual.split('.')[-1]} has "
                                                   f"{lines} lines without its docstring (> {limit})")
    return found


def unused_imports(name: str, path: Path) -> list[tuple[str, int]]:
    """(name, line) of every name a module imports at its top level and never reads: a
    re-export (the shims of issue 13: ``kernel/dopri5.py``, the ``noqa: F401`` blocks of
    ``kernel/pack.py`` and ``store.py``) or a dead import. A package's ``__init__`` is
    its public face and may name what its modules define."""
    if path.name == "__init__.py":
        return []
    tree = ast.parse(path.read_text(), str(path))
    bound = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.module != "__future__":
            bound.update({a.asname or a.name: node.lineno for a in node.names if a.name != "*"})
        elif isinstance(node, ast.Import):
            bound.update({(a.asname or a.name).split(".")[0]: node.lineno for a in node.names})
    read = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
    return [(n, line) for n, line in bound.items() if n not in read]


def reexport_violations(known: dict) -> dict[str, str]:
    return {f"re-export: {name}.{n}": f"{module_path(name)}:{line} imports {n} and never uses it"
            for name, path in known.items() for n, line in unused_imports(name, path)}


def _check(rule: str, found: dict[str, str]) -> None:
    """Fail on a violation not in KNOWN_VIOLATIONS and on a listed one that is gone."""
    known = {k for k in KNOWN_VIOLATIONS if k.startswith(rule)}
    new = sorted(set(found) - known)
    stale = sorted(known - set(found))
    msg = [f"{found[k]}\n    (rule '{rule}'; fix it, do not list it)" for k in new]
    msg += [f"KNOWN_VIOLATIONS lists {k!r}, which no longer occurs: remove that line" for k in stale]
    assert not msg, "\n".join(msg)


# ------------------------------------------------------------------------ the tests
@pytest.fixture(scope="module")
def edges():
    return import_graph()


def test_every_module_has_a_layer():
    missing = [name for name in module_names(PACKAGE_DIR) if layer_of(name) is None]
    assert not missing, (f"modules not in the layer map: {missing}; add each to LAYERS in "
                         f"tests/test_structure.py (and to README 'How it is built')")


def test_no_import_circle(edges):
    _check("circle:", circle_violations(edges))


def test_no_upward_import(edges):
    _check("upward:", upward_violations(edges))


def test_no_long_module_or_function():
    found = length_violations(module_names(PACKAGE_DIR))
    _check("long module:", {k: v for k, v in found.items() if k.startswith("long module:")})
    _check("long function:", {k: v for k, v in found.items() if k.startswith("long function:")})


def test_no_module_reexports_names_it_does_not_use():
    assert not (PACKAGE_DIR / "kernel" / "dopri5.py").exists(), "the kernel facade is back"
    _check("re-export:", reexport_violations(module_names(PACKAGE_DIR)))


def _imports_numba(code: str) -> bool:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code) + "\nprint('numba' in sys.modules)"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1] == "True"


def test_config_loads_every_sweep_file_without_numba():
    """Parsing (TOML -> systems and sweep specs) needs no compiler."""
    found = {}
    if _imports_numba("""
            import sys, tomllib
            from pathlib import Path
            from dytem_fast import config
            paths = sorted(Path("sweeps").glob("*.toml"))
            assert len(paths) >= 10, paths
            for path in paths:  # sweep files have [[case]]; the others are system or gear files
                if "case" in tomllib.loads(path.read_text()):
                    config.load_sweep(path)
                else:
                    config.load_mesh_and_system(path)
            """):
        found["numba: config"] = "loading every sweeps/*.toml with dytem_fast.config imports numba"
    _check("numba: config", found)


def test_version_imports_no_numba():
    found = {}
    if _imports_numba("""
            import sys
            from dytem_fast import cli
            sys.argv = ["dytem", "--version"]
            try:
                cli.main()
            except SystemExit:
                pass
            """):
        found["numba: dytem --version"] = "dytem --version imports numba"
    _check("numba: dytem --version", found)


# ------------------------------------------------------- the checks themselves work
def _package(tmp_path, files: dict) -> Path:
    pkg = tmp_path / "pkg"
    for rel, text in files.items():
        path = pkg / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return pkg


def test_reader_finds_imports_inside_functions_and_resolves_relative_ones(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "",
        "a.py": "def f():\n    from .sub import b\n",
        "sub/__init__.py": "from .b import thing\n",
        "sub/b.py": "from ..c import x\nimport pkg.a\n",
        "c.py": "import importlib\nimportlib.import_module('pkg.sub.b')\n",
    })
    got = {(e.source, e.target) for e in import_graph(pkg, "pkg")}
    assert got == {("a", "sub.b"), ("sub", "sub.b"), ("sub.b", "c"), ("sub.b", "a"), ("c", "sub.b")}


def test_circles_of_any_length_are_found(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "", "a.py": "from . import b\n", "b.py": "from . import c\n",
        "c.py": "def late():\n    from .a import name\n", "d.py": "from . import a\n",
    })
    edges = import_graph(pkg, "pkg")
    assert circles(edges) == [["a", "b", "c"]]
    assert sorted(circle_violations(edges)) == ["circle: a -> b", "circle: b -> c", "circle: c -> a"]
    assert [(e.source, e.target) for e in circle_path(["a", "b", "c"], edges)] == [
        ("a", "b"), ("b", "c"), ("c", "a")]


def test_upward_imports_and_stale_entries_are_reported(monkeypatch):
    edges = [Import("mesh.table", "kernel.pack", 12), Import("cli", "errors", 3)]
    found = upward_violations(edges)
    assert list(found) == ["upward: mesh.table -> kernel.pack"]
    assert "dytem_fast/mesh/table.py:12" in found["upward: mesh.table -> kernel.pack"]
    with pytest.raises(AssertionError, match="mesh/table.py:12"):
        _check("upward:", found)
    monkeypatch.setattr(sys.modules[__name__], "KNOWN_VIOLATIONS", {"upward: a -> b"})
    with pytest.raises(AssertionError, match="no longer occurs"):
        _check("upward:", {})


def test_function_length_skips_the_docstring(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    pkg = _package(tmp_path, {"m.py": 'class C:\n    def f(self):\n        """Doc\n\n        more."""\n'
                                      + textwrap.indent(body, "    ") + "\n"})
    [(qual, line, lines)] = long_functions("m", pkg / "m.py")
    assert (qual, line, lines) == ("m.C.f", 2, MAX_FUNCTION_LINES + 1)


def test_unused_imports_are_found_outside_package_inits(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "from .a import f\n",
        "a.py": "from __future__ import annotations\nimport os\nfrom math import pi, tau  # noqa: F401\n"
                "from typing import Any\n\ndef f(x: Any):\n    return os.sep, pi\n",
    })
    assert unused_imports("a", pkg / "a.py") == [("tau", 3)]
    assert unused_imports("__init__", pkg / "__init__.py") == []
