"""DYTEM_BOUNDSCHECK=1 compiles the kernel with Numba's bounds checking (issue 16): an
index bug then fails with an IndexError instead of corrupting the heap (a record-window
bug once crashed the process). Checked in a fresh process, since the flag is read when
the kernel module is imported: the dense output written into a 5-element array (it
writes 12) must raise there; without the switch the kernel keeps its cached, unchecked
build (the flag off)."""

from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = """
import numpy as np
from dytem_fast.kernel import jit, step
print("boundscheck", jit.BOUNDSCHECK, jit.JIT.get("boundscheck", False), jit.JIT["cache"])
try:
    step.dense(0.5, 1e-3, np.zeros(12), np.zeros((7, 12)), np.empty(5))
except IndexError as exc:
    print("IndexError", exc)
"""


def _run(flag):
    env = dict(os.environ)
    env.pop("DYTEM_BOUNDSCHECK", None)
    if flag is not None:
        env["DYTEM_BOUNDSCHECK"] = flag
    return subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=300)


def test_bounds_checked_kernel_raises_index_error():
    res = _run("1")
    assert res.returncode == 0, res.stderr
    assert "boundscheck True True False" in res.stdout
    assert "IndexError" in res.stdout


def test_switch_off_by_default():
    from dytem_fast.kernel import jit

    if os.environ.get("DYTEM_BOUNDSCHECK") == "1":  # the CI's checked job
        assert jit.BOUNDSCHECK and jit.JIT["boundscheck"] and not jit.JIT["cache"]
        return
    assert not jit.BOUNDSCHECK and "boundscheck" not in jit.JIT and jit.JIT["cache"]
    res = subprocess.run([sys.executable, "-c", "from dytem_fast.kernel import jit; "
                          "print(jit.BOUNDSCHECK)"], env={**os.environ, "DYTEM_BOUNDSCHECK": "0"},
                         capture_output=True, text=True, timeout=120)
    assert res.stdout.strip() == "False", res.stderr
