"""A copy of the kernel package with source edits, for the benchmarks' what-if builds
(bench_kernel) and baselines (bench_poincare): the package itself is untouched.

The kernel is split over several modules (dytem_fast/kernel/: jit, layout, rhs, step,
output, events, driver, blocks), and an edit names the file it applies to. Numba's cache
does not follow edits across modules, so a copy is either compiled without the cache or
lives in a folder named by the hash of its edited source.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import re
import sys
import tempfile
import types
from pathlib import Path

import dytem_fast.kernel

SOURCE = Path(dytem_fast.kernel.__file__).parent
#: the kernel's files a copy takes (the packing layer above it is not part of the copy)
FILES = ("__init__.py", "jit.py", "layout.py", "tableau.py", "rhs.py", "step.py", "output.py",
         "events.py", "driver.py", "blocks.py")


def edited_sources(edits, regex: bool = False) -> dict[str, str] | None:
    """{file: source} of the kernel with ``edits`` = ((file, old, new), ...) applied,
    each exactly once (``regex``: old is a multi-line regular expression); None when an
    edit does not apply (the source moved on)."""
    texts = {name: (SOURCE / name).read_text() for name in FILES}
    for name, old, new in edits:
        if regex:
            texts[name], n = re.subn(old, new, texts[name], count=1, flags=re.M)
        else:
            n = texts[name].count(old)
            texts[name] = texts[name].replace(old, new)
        if n != 1:
            return None
    return texts


def digest(texts: dict[str, str]) -> str:
    return hashlib.sha256("".join(texts[n] for n in FILES).encode()).hexdigest()[:12]


def load(texts: dict[str, str], root: Path, name: str):
    """Write ``texts`` as package ``name`` under ``root`` (unless a complete copy is there)
    and import it: its entries ``run_point`` (driver.py) and ``run_block`` (blocks.py),
    as attributes of a namespace whose ``__name__`` is ``<name>.copy``."""
    pkg = Path(root) / name
    if not (pkg / "__init__.py").is_file():
        pkg.mkdir(parents=True, exist_ok=True)
        for fname, text in texts.items():
            if fname != "__init__.py":
                (pkg / fname).write_text(text)
        (pkg / "__init__.py").write_text(texts["__init__.py"])  # written last: a complete copy
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    driver = importlib.import_module(f"{name}.driver")
    blocks = importlib.import_module(f"{name}.blocks")
    return types.SimpleNamespace(__name__=f"{name}.copy", run_point=driver.run_point,
                                 run_block=blocks.run_block)


def unload(root: Path, name: str) -> None:
    if str(root) in sys.path:
        sys.path.remove(str(root))
    for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
        del sys.modules[key]


@contextlib.contextmanager
def what_if(edits, name: str):
    """A copy of the kernel with the regular-expression ``edits`` ((file, pattern, repl),
    ...) applied, compiled without the cache, as package ``name`` in a temporary folder
    (:func:`load`); yields None where an edit does not apply. Unloaded at the end."""
    texts = edited_sources(edits, regex=True)
    if texts is None:
        yield None
        return
    texts["jit.py"] = texts["jit.py"].replace("cache=True", "cache=False")
    with tempfile.TemporaryDirectory(prefix=f"dytem-{name}-") as tmp:
        try:
            yield load(texts, Path(tmp), name)
        finally:
            unload(Path(tmp), name)
