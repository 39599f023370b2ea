"""simulate()'s fixed cost per call (issue 14): what it remembers between calls (the
validated Settings by argument, the kernel inputs by system) and the history table built
from its blocks. Each remembered or faster path is compared with the plain one it stands
for: same values to the bit, same errors, nothing shared that a caller could change."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from dytem_fast import api, simulate
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import RUN_SETTINGS, Settings
from dytem_fast.presets import ozguven1991
from dytem_fast.simulation import (HISTORY_UNITS, _INPUTS, history_frame,
                                   history_frame_by_columns, point_inputs)

SHORT = dict(settle_cycles=2, record_cycles=1)


def bits(x: float) -> bytes:
    return np.float64(x).tobytes()


def same_metrics(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for key in a:
        x, y = a[key], b[key]
        assert type(x) is type(y), key
        if isinstance(x, float):
            assert bits(x) == bits(y) or (math.isnan(x) and math.isnan(y)), (key, x, y)
        else:
            assert x == y, key


# ----------------------------------------------------------------- settings by argument
def test_settings_are_remembered_by_value_and_type():
    api._SETTINGS.clear()
    a = simulate(ozguven1991("C"), 9000, **SHORT, history=False).settings
    b = simulate(ozguven1991("C"), 9000, **SHORT, history=False).settings
    assert a is b  # validated once
    assert a == Settings(**SHORT)
    # equal values of other types are other keys, and keep their type
    c = simulate(ozguven1991("C"), 9000, **SHORT, rtol=np.float64(1e-6), history=False).settings
    assert c is not a and type(c.rtol) is np.float64 and type(a.rtol) is float
    d = simulate(ozguven1991("C"), 9000, settle_cycles=np.int64(2), record_cycles=1,
                 history=False).settings
    assert type(d.settle_cycles) is np.int64


def test_bad_settings_raise_every_time_and_are_not_remembered():
    api._SETTINGS.clear()
    for _ in range(2):
        with pytest.raises(ValidationError) as exc:
            simulate(ozguven1991("C"), 9000, settle_cycles=True, record_cycles=1)
        assert exc.value.key == "settle_cycles"
    with pytest.raises(ValidationError):  # 1 is valid, True is not: not the same key
        simulate(ozguven1991("C"), 9000, settle_cycles=2, record_cycles=1, locate_switches=1)
    assert not api._SETTINGS


def test_unhashable_arguments_are_validated_as_given():
    with pytest.raises(ValidationError) as exc:
        simulate(ozguven1991("C"), 9000, settle_cycles=[2], record_cycles=1)
    assert exc.value.key == "settle_cycles"


def test_settings_memo_is_bounded():
    defaults = {o.name: o.default for o in RUN_SETTINGS if o.name in api._SIMULATE_SETTINGS}
    api._SETTINGS.clear()
    for n in range(api._SETTINGS_KEPT + 5):
        assert api._point_settings({**defaults, "settle_cycles": n}).settle_cycles == n
    assert 0 < len(api._SETTINGS) <= api._SETTINGS_KEPT


# ----------------------------------------------------------------- kernel inputs by system
@pytest.mark.parametrize("kw", [{}, dict(model="dyte"), dict(method="approximate"),
                                dict(start="transient"), dict(model="dytem-qs")])
def test_point_inputs_are_the_packed_inputs(kw):
    system = ozguven1991("A" if kw.get("model") == "dytem-qs" else "C")
    settings = Settings(**SHORT, **kw)
    for _ in range(2):  # computed, then remembered
        base, y0, tables = point_inputs(system, settings)
        for rpm in (4000.0, 12345.0):
            p = base.copy()
            p[L.P_FMESH] = system.mesh_frequency(rpm)
            assert p.tobytes() == params_vector(system, rpm, settings).tobytes()
        assert y0.tobytes() == initial_state(system, settings).tobytes()
        for got, want in zip(tables, table_arrays(system.mesh)):
            assert np.asarray(got).tobytes() == np.asarray(want).tobytes()
    assert not base.flags.writeable and not y0.flags.writeable
    assert system in _INPUTS


def test_remembered_inputs_give_the_first_calls_results():
    system = ozguven1991("D")
    _INPUTS.pop(system, None)
    first = simulate(system, 11000, **SHORT)
    again = simulate(system, 11000, **SHORT)
    same_metrics(first.metrics, again.metrics)
    assert first.history_array.tobytes() == again.history_array.tobytes()
    # another system (a replaced field) has its own inputs
    other = system.replace(backlash=2 * system.backlash)
    r = simulate(other, 11000, **SHORT)
    assert point_inputs(other, r.settings)[0][L.P_B] == 2 * system.backlash


def test_inputs_are_dropped_with_their_system():
    import gc
    import weakref

    system = ozguven1991("E")
    simulate(system, 9000, **SHORT, history=False)
    assert system in _INPUTS
    gone = weakref.ref(system)
    del system
    gc.collect()
    assert gone() is None  # the memo does not keep it alive
    assert all(key is not None for key in _INPUTS.keys())


# ----------------------------------------------------------------- the history table
@pytest.mark.parametrize("rows", [0, 1, 50, 1000])
def test_history_frame_equals_the_dict_constructor(rows):
    rng = np.random.default_rng(rows)
    hist = rng.normal(size=(rows + 7, L.N_HIST))
    hist[:, list(HISTORY_UNITS).index("regime")] = rng.integers(-1, 3, rows + 7)
    a, b = history_frame(hist, rows), history_frame_by_columns(hist, rows)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert list(a.dtypes) == list(b.dtypes) and a.attrs == b.attrs
    assert type(a.index) is type(b.index) and a.columns.dtype == b.columns.dtype
    for name in HISTORY_UNITS:  # its own copy of the data
        assert not np.shares_memory(a[name].to_numpy(), hist)


def test_history_frames_do_not_share_what_a_caller_may_change():
    r = simulate(ozguven1991("C"), 12000, **SHORT)
    s = simulate(ozguven1991("C"), 12000, **SHORT)
    a, b = r.history, s.history
    a.columns.name = "mine"
    a.attrs["units"]["time"] = "h"
    a.loc[0, "time"] = -1.0
    assert b.columns.name is None and b.attrs["units"]["time"] == "s"
    assert b.loc[0, "time"] == r.history_array[0, 0] != -1.0
    assert history_frame(r.history_array, 5).columns.name is None


def test_history_without_the_block_constructor(monkeypatch):
    """pandas < 3.0 has no pandas.api.internals.create_dataframe_from_blocks: the table
    is then the dict-of-columns constructor's, the same frame."""
    from dytem_fast import simulation

    r = simulate(ozguven1991("C"), 12000, **SHORT)
    fast = history_frame(r.history_array, r.history_array.shape[0])
    monkeypatch.setattr(simulation, "_from_blocks", None)
    s = simulate(ozguven1991("C"), 12000, **SHORT)
    pd.testing.assert_frame_equal(s.history, fast, check_exact=True)
    assert s.history.attrs == fast.attrs
