"""Issue 17: the grid of a large design sweep, built fast and the same bits.

build_grid builds the row labels column by column and each distinct mesh rebuild once
(MESH_KEYS memo); checked here against the straightforward construction (one
``replace`` per variant, one labels frame per variant, concatenated)."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.presets import ozguven1991
from dytem_fast.sweeper import build_grid
from dytem_fast.system import field_unit
from dytem_fast.units import to_si

SYSTEMS = {"C": ozguven1991("C"), "A": ozguven1991("A")}
VARY = {"drive_torque": [150.0, 200.0], "bearing_stiffness": [4e8, 8e8, 1.6e9],
        "backlash+mesh_damping_ratio": [(0.0, 0.05), (1e-4, 0.1)]}
RPM = [6000.0, 9000.0, 12000.0]


def straightforward():
    """(labels, systems) of every variant, as build_grid made them before issue 17."""
    groups = [(tuple(k.split("+")), [v if isinstance(v, tuple) else (v,) for v in vals])
              for k, vals in VARY.items()]
    parts, systems = [], []
    rpm = np.asarray(RPM)
    for name, base in SYSTEMS.items():
        for combo in itertools.product(*(vals for _, vals in groups)):
            changes = {n: v for (names, _), vals in zip(groups, combo) for n, v in zip(names, vals)}
            sys_ = base.replace(**changes)
            si = {k: to_si(v, field_unit(k), k) for k, v in changes.items()}
            parts.append(pd.DataFrame({"system": name, "model": "dytem", "method": "ste", **si,
                                       "rpm": rpm, "mesh_frequency": sys_.teeth_pinion * rpm / 60.0}))
            systems.append(sys_)
    return pd.concat(parts, ignore_index=True), systems


@pytest.fixture(scope="module")
def grids():
    settings = Settings()
    return build_grid(SYSTEMS, RPM, vary=VARY, settings=settings), straightforward(), settings


def test_labels_equal_one_frame_per_variant(grids):
    grid, (labels, _), _ = grids
    pd.testing.assert_frame_equal(grid.labels, labels, check_exact=True)
    assert grid.labels.dtypes.equals(labels.dtypes)


def test_memoised_mesh_rebuilds_give_the_same_kernel_inputs(grids):
    grid, (_, systems), settings = grids
    assert len(systems) == grid.vparams.shape[0] == 24
    km_all = grid.tables[0]
    for v, sys_ in enumerate(systems):
        assert np.array_equal(grid.vparams[v], params_vector(sys_, RPM[0], settings))
        assert np.array_equal(grid.vy0s[v], initial_state(sys_, settings))
        assert grid.vw0[v] == sys_.static_load
        i = v * len(RPM)
        k, x, *_ = table_arrays(sys_.mesh)
        got = grid.table(i)
        assert np.array_equal(got[0], k) and np.array_equal(got[1], x)
    # 2 cases x 2 drive torques: four rebuilt meshes, each built (and stored) once
    assert grid.tables[2].size == 4 and km_all.size == 4 * k.size
