"""The lazy grid (issue 17): the client holds the sweep's spec and the variant index, a
chunk builds only its variants, and every result equals that of the grid built whole,
bit for bit, for any chunking, backend and resume.

The reference is independent of the lazy code: the grid built whole (``eager=True``, the
build of every variant in order, as before issue 17) and the in-memory ``sweep()``; the
variant order is checked against ``itertools.product`` of the varied values.
"""

from __future__ import annotations

import itertools
import pickle

import numpy as np
import pandas as pd
import pytest

from dytem_fast import store, sweeper
from dytem_fast.storage.layout import staging_dir
from dytem_fast.storage.parts import content_hash, grid_of
from dytem_fast.storage.verify import verify
from dytem_fast.config import load_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.options import Settings
from dytem_fast.presets import ozguven1991
from dytem_fast.results import read_results
from dytem_fast.sweep_table import results_frame
from dytem_fast.sweeper import build_grid, run_grid

from test_faults import same_table

RPM = [6000.0, 9000.0, 12000.0]
SETTINGS = Settings(settle_cycles=3, record_cycles=2, points_per_cycle=10)


def _vary(c):
    # a mesh-rebuilding key (drive_torque: two meshes per case), a key of two parameters
    # varied together, and an integer-valued list (typed as the whole grid's column)
    return {"drive_torque": [0.8 * c.drive_torque, c.drive_torque],
            "backlash": [0, 1e-4, 2e-4],
            "bearing_stiffness+shaft_stiffness_pinion": [(4e8, 1e5), (4e9, 2e5)]}


@pytest.fixture(scope="module")
def grids():
    c, d = ozguven1991("C"), ozguven1991("D")
    systems = {"C": c, "D": d}
    kw = dict(vary=_vary(c), settings=SETTINGS, model={"C": "dytem", "D": "dyte"})
    whole = build_grid(systems, RPM, eager=True, **kw)
    lazy = build_grid(systems, RPM, eager=False, **kw)
    return whole, lazy


def _same_grid(a, b) -> None:
    pd.testing.assert_frame_equal(a.labels, b.labels, check_exact=True)
    for key in ("variant", "fmesh", "vparams", "vy0s", "vw0", "vstatic", "vomega"):
        x, y = getattr(a, key), getattr(b, key)
        assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), key
    for j in range(a.size):  # the same mesh table of every point, whatever its number
        for x, y in zip(a.table(j), b.table(j)):
            assert np.array_equal(np.asarray(x), np.asarray(y)), j


def test_the_variant_index_is_the_product_order(grids):
    whole, lazy = grids
    assert not lazy.materialized and lazy.size == whole.labels.shape[0] == 2 * 12 * 3
    combos = list(itertools.product(*_vary(ozguven1991("C")).values()))
    for v in range(lazy.n_variants):
        name, changes = lazy.changes(v)
        assert name == ["C", "D"][v // 12]
        dt, bl, (kb, ks) = combos[v % 12]
        assert changes == {"drive_torque": dt, "backlash": bl, "bearing_stiffness": kb,
                           "shaft_stiffness_pinion": ks}


@pytest.mark.parametrize("rows", [np.arange(0, 5), np.arange(4, 31), np.arange(70, 72),
                                  np.arange(72), np.array([1, 2, 40, 41, 42])])
def test_a_chunk_built_alone_has_the_whole_grids_inputs_and_results(grids, rows):
    whole, lazy = grids
    a, b = whole.chunk(rows), lazy.chunk(rows)
    assert not lazy.materialized
    _same_grid(a, b)
    ra, rb = run_grid(a, threads=1), run_grid(b, threads=2)
    assert ra[0].tobytes() == rb[0].tobytes() and ra[1].tobytes() == rb[1].tobytes()
    same_table(results_frame(a, *ra), results_frame(b, *rb))
    # and the whole grid's own point inputs
    for j, i in enumerate(rows):
        assert np.array_equal(b.point_params(j), whole.point_params(i))


def test_the_schema_chunk_and_the_categories_match_the_whole_grid(grids):
    whole, lazy = grids
    none = np.zeros(0, np.int64)
    a, b = whole.subset(none), lazy.chunk(none)
    assert b.size == 0 and list(a.labels.columns) == list(b.labels.columns)
    assert a.labels.dtypes.tolist() == b.labels.dtypes.tolist()
    cats = {c: whole.labels[c].astype("category").cat.categories for c in ("system", "model", "method")}
    got = lazy.label_categories()
    for col, idx in cats.items():
        assert idx.equals(got[col]) and idx.dtype == got[col].dtype
    assert lazy.label_names() == list(whole.labels.columns)


def test_the_content_hash_is_the_same_built_whole_or_lazily_and_builds_nothing(grids):
    whole, lazy = grids
    assert content_hash("t", lazy) == content_hash("t", whole)
    assert not lazy.materialized
    # a varied value, as given, changes it
    c = ozguven1991("C")
    other = build_grid({"C": c, "D": ozguven1991("D")}, RPM, eager=False, settings=SETTINGS,
                       model={"C": "dytem", "D": "dyte"}, vary={**_vary(c), "backlash": [0, 1e-4, 2.000001e-4]})
    assert content_hash("t", other) != content_hash("t", lazy)


def test_a_pickled_grid_carries_the_spec_not_the_grid_built_whole(grids):
    whole, _ = grids
    blob = pickle.dumps(whole)  # built whole on the client: the arrays stay there
    back = pickle.loads(blob)
    assert not back.materialized
    _same_grid(whole.chunk(np.arange(10, 20)), back.chunk(np.arange(10, 20)))


def test_a_big_grid_is_ready_without_building_its_variants():
    """10^5 variants x 100 speeds: built lazily, its spec a few kB, any chunk's rows the
    product order's values."""
    c = ozguven1991("C")
    keys = [("bearing_stiffness", 4e7, 4e9), ("shaft_stiffness_pinion", 1e4, 1e6),
            ("shaft_stiffness_gear", 1e4, 1e6), ("backlash", 0.0, 2e-4),
            ("mesh_damping_ratio", 0.02, 0.2)]
    vary = {k: list(np.linspace(lo, hi, 10)) for k, lo, hi in keys}
    rpm = np.linspace(4000, 16000, 100)
    grid = build_grid(c, rpm, vary=vary, settings=SETTINGS)
    assert not grid.materialized and grid.size == 10 ** 7
    assert len(pickle.dumps(grid)) < 200_000
    rows = np.arange(10 ** 7 - 150, 10 ** 7 - 30)
    sub = grid.chunk(rows)
    assert not grid.materialized and sub.vparams.shape[0] == 2 and sub.size == rows.size
    v = rows // 100
    digits = np.stack([(v // 10 ** (4 - k)) % 10 for k in range(5)])
    for k, (key, _, _) in enumerate(keys):
        assert np.array_equal(sub.labels[key].to_numpy(), np.asarray(vary[key])[digits[k]])
    assert np.array_equal(sub.labels["rpm"].to_numpy(), rpm[rows % 100])
    # the same inputs as those variants built alone, whole
    alone = build_grid(c, rpm, vary={k: [vary[k][d] for d in sorted(set(digits[i]))]
                                     for i, (k, _, _) in enumerate(keys)}, settings=SETTINGS)
    assert np.array_equal(np.unique(sub.vparams, axis=0), np.unique(alone.vparams, axis=0))


def test_a_big_grid_with_a_bad_varied_value_is_refused_before_any_work():
    c = ozguven1991("C")
    vary = {"bearing_stiffness": list(np.linspace(4e7, 4e9, 100)) + [-1.0],
            "backlash": list(np.linspace(0, 1e-4, 50))}
    with pytest.raises(ValidationError, match="bearing_stiffness"):
        build_grid(c, RPM, vary=vary, settings=SETTINGS)
    assert 101 * 50 > sweeper.EAGER_VARIANTS


SWEEP = """
title = "lazy"
output = "lazy.parquet"
rpm = [7000, 11000, 14500]
[settings]
settle_cycles = 3
record_cycles = 2
points_per_cycle = 10
[[case]]
name = "C"
system = "ozguven1991-C"
[[case]]
name = "A"
system = "ozguven1991-A"
[vary]
drive_torque = [100.0, 130.0]
backlash = [0.0, 1e-4, 2e-4]
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("lazy")
    path = root / "lazy.toml"
    path.write_text(SWEEP)
    spec = load_sweep(path)
    import dytem_fast

    ref = dytem_fast.sweep(spec.systems, spec.rpm, vary=spec.vary, threads=2, **spec.settings)
    return path, spec, ref


@pytest.mark.parametrize("chunk,threads", [(2, 1), (5, 2), (17, 1), (36, 2)])
def test_a_lazy_store_run_on_threads_equals_the_in_memory_sweep(sweep_file, tmp_path, monkeypatch,
                                                                 chunk, threads):
    path, spec, ref = sweep_file
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 0)  # every grid lazy
    s = store.run_sweep(spec, tmp_path / "o.parquet", chunk_points=chunk, threads=threads)
    assert s.chunks == -(-36 // chunk)
    got = read_results(tmp_path / "o.parquet").drop(columns="point")
    same_table(got, ref)
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 10 ** 6)  # built whole: the same hash
    assert content_hash(spec.text, grid_of(spec)) == s.content_hash


def test_a_lazy_run_interrupted_damaged_and_resumed_equals_the_clean_one(sweep_file, tmp_path,
                                                                        monkeypatch):
    """The storage paths with a lazy grid: an interrupted run, a part damaged meanwhile
    and a resume built whole (so a resume across the threshold) give the clean table."""
    from test_store import Interrupt, interrupt_after

    path, spec, ref = sweep_file
    out = tmp_path / "o.parquet"
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 0)
    with pytest.raises(Interrupt):
        store.run_sweep(spec, out, chunk_points=4, threads=1, progress=interrupt_after(12))
    parts = sorted(staging_dir(out).glob("part-*.parquet"))
    assert parts
    data = bytearray(parts[0].read_bytes())
    data[len(data) // 2] ^= 0x10
    parts[0].write_bytes(bytes(data))
    notes: list = []
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 10 ** 6)
    s = store.run_sweep(spec, out, chunk_points=4, threads=2, resume=True, notify=notes.append)
    assert s.skipped >= 1 and any("recomputed" in n for n in notes)
    same_table(read_results(out).drop(columns="point"), ref)
    assert not verify(out)


def test_a_lazy_grid_on_a_local_cluster_equals_threads(sweep_file, tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    path, spec, ref = sweep_file
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 0)
    store.run_sweep(spec, tmp_path / "d.parquet", chunk_points=7, scheduler="local:2")
    same_table(read_results(tmp_path / "d.parquet").drop(columns="point"), ref)


# Variant 1 of 4 (bearing 2e10 N/m with a 50 kg pinion) fails the quasi-static model's
# rule only in that combination: each value alone, and the first and last variants,
# pass the checks made when a lazy grid is built.
BAD_TOGETHER = """
title = "together"
output = "t.parquet"
rpm = [2000]
[settings]
settle_cycles = 2
record_cycles = 2
points_per_cycle = 10
[[case]]
name = "C"
system = "ozguven1991-C"
model = "dytem-qs"
[vary]
bearing_stiffness = [2e10, 1e12]
mass_pinion = [0.9386798369211133, 50.0]
"""


@pytest.fixture
def bad_together(tmp_path, monkeypatch):
    path = tmp_path / "t.toml"
    path.write_text(BAD_TOGETHER)
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 0)
    return load_sweep(path)


def test_a_combination_failing_only_together_is_refused_when_built_whole(bad_together, monkeypatch):
    monkeypatch.setattr(sweeper, "EAGER_VARIANTS", 10)
    with pytest.raises(ValidationError, match="quasi-static"):
        grid_of(bad_together)


def test_a_combination_failing_only_together_stops_a_lazy_run_on_threads(bad_together, tmp_path):
    out = tmp_path / "t.parquet"
    with pytest.raises(ValidationError, match="quasi-static"):
        store.run_sweep(bad_together, out, chunk_points=1, threads=1)
    staged = sorted(p.name for p in staging_dir(out).glob("part-*.parquet"))
    assert [n[:11] for n in staged] == ["part-000000"] and not out.exists()


def test_a_combination_failing_only_together_fails_its_task_on_a_cluster(bad_together, tmp_path):
    pytest.importorskip("distributed")
    from dytem_fast.backends.base import IncompleteSweep

    out = tmp_path / "t.parquet"
    with pytest.raises(IncompleteSweep, match=r"1 chunk\(s\) failed on the cluster; first: chunk 1 "
                                              r"\(grid points 1-1\): ValidationError"):
        store.run_sweep(bad_together, out, chunk_points=1, scheduler="local:2")
    staged = sorted(p.name[:11] for p in staging_dir(out).glob("part-*.parquet"))
    assert staged == ["part-000000", "part-000002", "part-000003"] and not out.exists()
