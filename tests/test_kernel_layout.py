"""The kernel's named structures (kernel/layout.py), its one set of compiled argument
types, and the cache-stamp rule that keeps Numba's cache coherent across its modules."""

from __future__ import annotations


import numpy as np

from dytem_fast import simulate, sweep
from dytem_fast.kernel import blocks, driver, jit, layout as L, rhs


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


def test_cache_stamp_is_one_digest_of_every_kernel_module(tmp_path):
    """An edit of any kernel module changes the stamp every cached kernel function is
    checked against (numba's own stamp hashes only the defining file: a cached driver
    would keep an edited rhs.py's old code inlined)."""
    for name in jit.KERNEL_FILES:
        (tmp_path / name).write_text(f"# {name}\n")
    before = jit.kernel_digest(tmp_path)
    assert jit.kernel_digest(tmp_path) == before
    for name in jit.KERNEL_FILES:
        f = tmp_path / name
        text = f.read_text()
        f.write_text(text + "x = 1\n")
        assert jit.kernel_digest(tmp_path) != before, name
        f.write_text(text)
        assert jit.kernel_digest(tmp_path) == before, name


def test_kernel_functions_are_cached_by_the_kernel_locator():
    from numba.core.caching import CacheImpl

    assert jit.install_locators()
    assert jit.install_locators()  # idempotent: installed once
    kernel_locators = [c for c in CacheImpl._locator_classes if c.__name__.startswith("Kernel")]
    assert len(kernel_locators) == 3
    for fn in (driver.march, driver.run_point_as, blocks.run_block_dytem_ste, rhs.rhs):
        locator = fn._cache._impl.locator
        assert type(locator).__name__.startswith("Kernel"), fn
        assert locator.get_source_stamp() == ("dytem_fast.kernel", jit.kernel_digest())
    # a function outside the kernel keeps numba's own locator
    assert CacheImpl._locator_classes[0].from_function(test_kernel_functions_are_cached_by_the_kernel_locator,
                                                       __file__) is None


def test_block_driver_reads_its_inputs_by_name(presets):
    """run_block takes the grid's tables and the run settings as two named tuples: a
    sweep's rows equal those of the block driver called with them directly, and inputs
    of other integer widths or writable tables reach the same compiled driver (the
    entry casts them to the one set of types)."""
    from dytem_fast.kernel.pack import run_controls
    from dytem_fast.options import Settings
    from dytem_fast.sweeper import build_grid, run_grid

    s = Settings(settle_cycles=2, record_cycles=2)
    grid = build_grid({"A": presets["A"], "C": presets["C"]}, [7000.0, 9500.0], settings=s)
    ref, ref_status = run_grid(grid, threads=1)
    tables = L.GridTables(grid.variant, grid.fmesh, grid.vparams, grid.vy0s, grid.vtable_id,
                          *grid.tables)
    controls = run_controls(s)
    assert controls.hmax_cycles == s.max_step and controls.n_record == 2
    assert tables.km_all.flags.writeable
    odd = controls._replace(n_settle=np.int32(2), ppc=np.int16(s.points_per_cycle),
                            rtol=np.float64(s.rtol))
    for c in (controls, odd):
        red = np.full((grid.size, s.reduction_size), np.nan)
        status = np.full(grid.size, -1, dtype=np.int64)
        blocks.run_block(np.arange(grid.size)[::-1].copy(), tables, c, red, status, L.NO_STOP)
        assert np.array_equal(status, ref_status) and np.array_equal(red, ref, equal_nan=True)
    assert len(blocks.run_block_dytem_ste.signatures) == 1
