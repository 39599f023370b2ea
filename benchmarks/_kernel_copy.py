"""A copy of the kernel package with source edits, for the benchmarks' what-if builds
(bench_kernel) and baselines (bench_poincare): the package itself is untouched.

The kernel is split over several modules (dytem_fast/kernel/: jit, layout, rhs, step,
output, events, driver, blocks; dopri5 re-exports them), and an edit names the file it applies
to. Numba's cache does not follow edits across modules, so a copy is either compiled
without the cache or lives in a folder named by the hash of its edited source.
"""

from __future__ import annotations

import hashlib
import importlib
import re
import sys
from pathlib import Path

from dytem_fast.kernel import dopri5 as K

SOURCE = Path(K.__file__).parent
#: the kernel's files a copy takes (the packing layer above it is not part of the copy)
FILES = ("__init__.py", "dopri5.py", "jit.py", "layout.py", "tableau.py", "rhs.py", "step.py",
         "output.py", "events.py", "driver.py", "blocks.py")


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
    and import its ``dopri5`` (the kernel's names, as ``dytem_fast.kernel.dopri5``)."""
    pkg = Path(root) / name
    if not (pkg / "dopri5.py").is_file():
        pkg.mkdir(parents=True, exist_ok=True)
        for fname, text in texts.items():
            if fname != "dopri5.py":
                (pkg / fname).write_text(text)
        (pkg / "dopri5.py").write_text(texts["dopri5.py"])  # written last: a complete copy
    if str(root) not in sys.path:
        sys.path.insert(0, str(root))
    return importlib.import_module(f"{name}.dopri5")


def unload(root: Path, name: str) -> None:
    if str(root) in sys.path:
        sys.path.remove(str(root))
    for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
        del sys.modules[key]

