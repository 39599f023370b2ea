"""The kernel's named structures (kernel/layout.py), its one set of compiled argument
types, and the cache-stamp rule that keeps Numba's cache coherent across its modules."""

from __future__ import annotations

import os

import numpy as np

from dytem_fast import simulate, sweep
from dytem_fast.kernel import blocks, driver, jit, layout as L


def test_every_slot_has_one_name():
    assert len(L.PARAMS) == L.N_PARAMS and len(set(L.PARAMS)) == L.N_PARAMS and all(L.PARAMS)
    assert len(L.HISTORY) == L.N_HIST and len(set(L.HISTORY)) == L.N_HIST and all(L.HISTORY)
    assert len(L.REDUCTIONS) == L.N_RED and len(set(L.REDUCTIONS)) == L.N_RED
    assert L.PARAMS[L.P_W0] == "w0" and L.HISTORY[L.H_W] == "w"
    assert L.REDUCTIONS[L.R_STEPS] == "steps" and L.REDUCTIONS[L.R_Y_END + 11] == "y_end_11"
    assert L.REDUCTION_DTYPE.itemsize == 8 * L.N_RED


def test_reductions_view_reads_the_offsets():
    red = np.arange(L.N_RED + 12, dtype=float) * 0.5  # with order sums after the fixed part
    rec = L.reductions(red)
    assert rec["max_w"] == red[L.R_MAX_W] and rec["steps"] == red[L.R_STEPS]
    assert np.array_equal(rec["y_end"], red[L.R_Y_END:L.R_Y_END + 12])
    rows = np.stack([red, red + 1.0])
    assert np.array_equal(L.reductions(rows)["n"], rows[:, L.R_N])


def test_a_real_run_through_the_names(presets):
    r = simulate(presets["C"], 9000.0, settle_cycles=2, record_cycles=2, history=False)
    assert r.metrics["steps"] > 0  # the metrics come from the same offsets (pack.py)


def test_one_signature_per_entry(presets):
    """simulate() (read-only mesh tables) and a sweep (views of concatenated tables) reach
    the same compiled driver: one signature per entry, not one per caller's array types."""
    simulate(presets["A"], 9000.0, settle_cycles=1, record_cycles=1, history=False)
    sweep({"A": presets["A"]}, [9000.0], settle_cycles=1, record_cycles=1, threads=1)
    assert len(driver.run_point_dytem_ste.signatures) == 1
    assert len(blocks.run_block_dytem_ste.signatures) == 1
    specs = [sig[0] for sig in driver.run_point_as.signatures]
    assert len(specs) == len(set(specs))  # one compile per specialisation


def test_cache_stamps_follow_the_newest_module(tmp_path):
    for i, name in enumerate(jit.KERNEL_FILES):
        f = tmp_path / name
        f.write_text("")
        os.utime(f, ns=(10**18 + i, 10**18 + i))
    jit.sync_cache_stamps(tmp_path)
    stamps = {(tmp_path / n).stat().st_mtime_ns for n in jit.KERNEL_FILES}
    assert stamps == {10**18 + len(jit.KERNEL_FILES) - 1}
