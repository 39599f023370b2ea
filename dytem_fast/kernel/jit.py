"""The kernel's compile options, and the rule that keeps Numba's on-disk cache coherent
across the kernel's modules.

Numba keys a cached function on the file that defines it (numba 0.68: a SHA-256 of that
file's text; older releases: its modification time and size), not on the files of the
functions it calls and inlines (NUMERICS.md): an edit of ``rhs.py`` alone would leave the
cached driver in ``driver.py`` running the old right-hand side, in a developer's tree or
after an in-place upgrade. So every kernel function is cached by :class:`KernelLocator`s,
whose source stamp is one digest of all the kernel's modules (:func:`kernel_digest`): an
edit of any one invalidates the cache of all, as when they were one file. Nothing is
written to the source files.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

# fastmath off: it drops NaN checks. error_model="numpy": a division by zero gives inf/nan
# (caught as status NON_FINITE) instead of raising, as a kernel must, and lets LLVM inline
# the small helpers (measured 2.1-2.3x faster whole runs, bit-identical results).
# The drivers that allocate (run_point_as, the block drivers) use JIT_ALLOC, Numba's
# reference-counted runtime (NRT). Every other kernel function only reads and writes
# arrays it is given, so it is compiled without NRT (Numba's internal flag ``_nrt``): no
# atomic reference-count increments and decrements around array arguments, views and
# calls, about 40 a step before (issue 14). Measured 1.6-1.7x faster whole runs than the
# same source with NRT in every function, bit-identical results
# (benchmarks/bench_kernel.py, full mode, what-if "NRT everywhere"). A function compiled
# so cannot allocate: Numba refuses to compile np.empty & co. there, so the rule is
# checked at compile time.
JIT_ALLOC = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")
JIT = dict(JIT_ALLOC, _nrt=False)
#: DYTEM_BOUNDSCHECK=1: every array index checked (an IndexError instead of silent heap
#: corruption; the CI runs the kernel tests so, .ci/run). Numba's on-disk cache does not
#: key on the flag, so the checked kernel is never cached: it cannot be loaded by, or
#: replace, the unchecked one.
BOUNDSCHECK = os.environ.get("DYTEM_BOUNDSCHECK", "") == "1"
if BOUNDSCHECK:
    JIT_ALLOC.update(cache=False, boundscheck=True)
    JIT.update(cache=False, boundscheck=True)

#: the kernel modules whose code or constants the jitted functions compile in (Numba
#: freezes module-level constants such as the layouts and the tableau)
KERNEL_FILES = ("jit.py", "layout.py", "tableau.py", "rhs.py", "step.py", "output.py",
                "events.py", "driver.py", "blocks.py")
_FOLDER = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def _digest(folder: Path, stats: tuple) -> str:
    h = hashlib.sha256()
    for name in KERNEL_FILES:
        h.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    return h.hexdigest()


def kernel_digest(folder: Path = _FOLDER) -> str:
    """SHA-256 of the text of every module of :data:`KERNEL_FILES` in ``folder`` (re-read
    when a file's modification time or size changes, as numba re-hashes its own)."""
    stats = tuple((st.st_mtime_ns, st.st_size)
                  for st in ((folder / name).stat() for name in KERNEL_FILES))
    return _digest(folder, stats)


def _kernel_locator(base):
    """``base`` (one of numba's source-file locators) with the kernel digest as its
    source stamp, for the functions defined in this folder only."""

    class KernelLocator(base):
        def get_source_stamp(self):
            try:
                return "dytem_fast.kernel", kernel_digest()
            except OSError:  # a kernel module unreadable: numba's stamp of this file alone
                return super().get_source_stamp()

        @classmethod
        def from_function(cls, py_func, py_file):
            if Path(py_file).resolve().parent != _FOLDER:
                return None
            return super().from_function(py_func, py_file)

    KernelLocator.__name__ = KernelLocator.__qualname__ = f"Kernel{base.__name__}"
    return KernelLocator


def install_locators() -> bool:
    """Put the kernel's locators ahead of numba's own (same order: NUMBA_CACHE_DIR, the
    in-tree __pycache__, the user-wide cache), once; False where this numba has no
    such hook (then its own stamps apply)."""
    try:
        from numba.core import caching
        impl, bases = caching.CacheImpl, (caching.UserProvidedCacheLocator,
                                          caching.InTreeCacheLocator,
                                          caching.UserWideCacheLocator)
        classes = impl._locator_classes
    except (ImportError, AttributeError):
        return False
    if not any(getattr(c, "__name__", "").startswith("Kernel") for c in classes):
        classes[0:0] = [_kernel_locator(b) for b in bases]
    return True


install_locators()
