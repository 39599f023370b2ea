"""The examples in the package's docstrings run, in CI, with the rest of ``pytest -q``
(pytest does not collect doctests by default, and ``--doctest-modules`` would also import
the helper scripts under tests/mutation). Every module with a ``>>>`` example is found
by reading the source, so a new example runs without being listed here."""

from __future__ import annotations

import doctest
import importlib
import types
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "dytem_fast"


def modules_with_examples() -> list[str]:
    names = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if ">>> " in path.read_text():
            parts = path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts
            names.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return names


def run_examples(module: types.ModuleType) -> doctest.TestResults:
    return doctest.testmod(module, report=True, optionflags=doctest.ELLIPSIS)


def test_presets_has_examples():
    assert "dytem_fast.presets" in modules_with_examples()


@pytest.mark.parametrize("name", modules_with_examples())
def test_docstring_examples_pass(name):
    result = run_examples(importlib.import_module(name))
    assert result.attempted > 0, f"{name}: no example found"
    assert result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed (output above)"


def test_a_wrong_example_fails():
    """The runner really compares outputs: a module whose example is wrong fails."""
    wrong = types.ModuleType("wrong")
    wrong.__doc__ = ">>> 1 + 1\n3\n"
    result = run_examples(wrong)
    assert (result.attempted, result.failed) == (1, 1)
