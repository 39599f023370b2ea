"""The kernel's compile options, and the rule that keeps Numba's on-disk cache coherent
across the kernel's modules.

Numba keys a cached function on the modification time of the file that defines it, not
on the files of the functions it calls (NUMERICS.md): an edit of ``rhs.py`` alone
would leave the cached driver in ``driver.py`` running the old right-hand side. So,
before any kernel function is compiled or loaded from the cache, every kernel module is
given the newest modification time among them (:func:`sync_cache_stamps`): an edit of one
invalidates the cache of all, as when they were one file.
"""

from __future__ import annotations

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


def sync_cache_stamps(folder: Path = Path(__file__).resolve().parent) -> None:
    """Give every module of :data:`KERNEL_FILES` the newest modification time among them, so
    that Numba's cache of each is invalidated by an edit of any (see the module
    docstring). Nothing to do in a clean install; a read-only install is left as it is
    (its files do not change)."""
    files = [folder / name for name in KERNEL_FILES]
    try:
        stamps = [f.stat().st_mtime_ns for f in files]
        newest = max(stamps)
        for f, st in zip(files, stamps):
            if st != newest:
                os.utime(f, ns=(newest, newest))
    except OSError:
        pass


sync_cache_stamps()
