"""The flattened grid of a sweep: :class:`Grid`, built whole (every variant's kernel
inputs), and :class:`LazyGrid` (issue 17), the sweep's spec and its variant index, whose
chunks build only the variants they use, by the same code, so that their inputs are
the whole grid's bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd

from ..errors import ValidationError
from ..kernel.layout import P_FMESH
from ..kernel.pack import (check_quasi_static, initial_state, params_vector, static_maxima,
                           table_arrays)
from ..modes import natural_frequencies
from ..options import Settings
from ..system import GearSystem, field_unit

@dataclass
class Grid:
    """The flattened grid, compact: the kernel's inputs once per system *variant* (one
    system and one combination of the varied parameters), and per point only the
    variant's index, the mesh frequency and the row labels. Per-point parameter rows are
    made inside the kernel's block driver, so the grid costs about 16 B a point plus its
    labels, whatever the size of the parameter vector.
    """

    labels: pd.DataFrame  # system, model, method, varied parameters, rpm, mesh_frequency
    variant: np.ndarray  # (n,) int64: the point's row in the v* arrays
    fmesh: np.ndarray  # (n,) mesh frequency (Hz): the only kernel input that varies with speed
    vparams: np.ndarray  # (nv, N_PARAMS), P_FMESH = that of the variant's first speed
    vy0s: np.ndarray  # (nv, 12) initial states
    vtable_id: np.ndarray  # (nv,) mesh table of the variant
    vw0: np.ndarray  # (nv,) static loads (N)
    vstatic: np.ndarray  # (nv, 3) static maxima per unit load
    vomega: np.ndarray  # (nv,) highest natural frequency of the variant (rad/s)
    tables: tuple  # concatenated mesh tables for run_block
    settings: Settings
    viso: tuple = ()  # (nv,) dytem_fast.iso6336.IsoView of each variant, or None

    @property
    def size(self) -> int:
        return int(self.variant.shape[0])

    def point_params(self, i: int) -> np.ndarray:
        """The kernel's parameter vector of point ``i`` (a new array)."""
        p = self.vparams[self.variant[i]].copy()
        p[P_FMESH] = self.fmesh[i]
        return p

    def y0(self, i: int) -> np.ndarray:
        return self.vy0s[self.variant[i]]

    def table_of(self, i: int) -> int:
        return int(self.vtable_id[self.variant[i]])

    def table(self, i: int) -> tuple:
        """The :func:`~dytem_fast.kernel.pack.table_arrays` tuple of point ``i``'s mesh,
        sliced from the concatenated tables (as the kernel's block driver does)."""
        (km_all, xs_all, tab_off, tab_n, periods, interps, bp_all, bp_off, bp_n, eng_all,
         eng_off, eng_n, eps_all) = self.tables
        tb = self.table_of(i)
        o, nt = tab_off[tb], tab_n[tb]
        bo, eo, ne = bp_off[tb], eng_off[tb], eng_n[tb]
        return (km_all[o:o + nt], xs_all[o:o + nt], float(periods[tb]), int(interps[tb]),
                bp_all[bo:bo + bp_n[tb]], eng_all[0, eo:eo + ne], eng_all[1, eo:eo + ne],
                eng_all[2, eo:eo + ne], float(eps_all[tb]))

    @property
    def w0(self) -> np.ndarray:
        """(n,) static load of every point (N)."""
        return self.vw0[self.variant]

    @property
    def static(self) -> np.ndarray:
        """(n, 3) static maxima per unit load of every point."""
        return self.vstatic[self.variant]

    @property
    def periods(self) -> np.ndarray:
        """(n,) period of every point's mesh table (mesh cycles)."""
        return np.asarray(self.tables[4], dtype=float)[self.vtable_id[self.variant]]

    def subset(self, rows, labels: bool = True) -> "Grid":
        """The grid restricted to ``rows``: point j is this grid's point rows[j], with the
        same variants, tables and settings (the kernel sees identical inputs). ``labels``
        False leaves the row labels out (enough for :func:`run_grid`)."""
        rows = np.asarray(rows, dtype=np.int64)
        keep = labels and self.labels is not None
        labels = self.labels.iloc[rows].reset_index(drop=True) if keep else None
        return dataclasses.replace(self, labels=labels, variant=self.variant[rows],
                                   fmesh=self.fmesh[rows])

    def chunk(self, rows, labels: bool = True) -> "Grid":
        """The grid of ``rows`` with only the variants those rows use (renumbered in
        order), for a task's payload: its size follows the chunk, not the grid (a chunk
        of 1000 points of a 1e5-variant grid carries about 10 variants, not 1e5). The
        mesh tables and their numbering are kept whole (they travel once per worker),
        and the kernel reads every point's inputs by its variant index, so it sees the
        same bytes as in the whole grid (results equal bit for bit). ``labels`` False
        leaves the row labels out."""
        rows = np.asarray(rows, dtype=np.int64)
        if rows.size == 0:  # the rows of no point (a schema): every variant, as subset
            return self.subset(rows, labels=labels)
        used, local = np.unique(self.variant[rows], return_inverse=True)
        keep = labels and self.labels is not None
        labels = self.labels.iloc[rows].reset_index(drop=True) if keep else None
        return dataclasses.replace(
            self, labels=labels, variant=local.astype(np.int64).reshape(-1), fmesh=self.fmesh[rows],
            vparams=self.vparams[used], vy0s=self.vy0s[used], vtable_id=self.vtable_id[used],
            vw0=self.vw0[used], vstatic=self.vstatic[used], vomega=self.vomega[used],
            viso=tuple(self.viso[v] for v in used) if len(self.viso) else ())

    def cost(self) -> np.ndarray:
        """Relative cost estimate per point, for scheduling only: the simulated time span
        (1/f_mesh per cycle) times omega_max^0.7 (an explicit solver's steps grow with
        the stiffest mode; the exponent fits the measured step counts of systems A-E)."""
        return self.vomega[self.variant] ** 0.7 / self.fmesh

def _variant_inputs(name: str, sys_: GearSystem, run_set: Settings, settings: Settings,
                    rpm_arr: np.ndarray, check: bool = True) -> tuple:
    """A variant's kernel inputs, the same code for a grid built whole and a chunk:
    (omega_max, params, y0, w0, static maxima, ISO view, mesh frequencies)."""
    from ..iso6336 import iso_view

    mesh = sys_.mesh
    if run_set.model == "dyte":
        omega = math.sqrt(sys_.mesh.mean_stiffness / sys_.mesh_mass)
    else:
        omega = float(natural_frequencies(sys_)[-1])
    if check:
        check_quasi_static(sys_, float(rpm_arr.max()), run_set)
    params = params_vector(sys_, float(rpm_arr[0]), run_set)
    y0 = initial_state(sys_, run_set)
    static = static_maxima(mesh, settings.points_per_cycle)
    if check:
        check_poincare_window(mesh.period, settings)
    f = sys_.teeth_pinion * rpm_arr / 60.0  # GearSystem.mesh_frequency, vectorised
    return omega, params, y0, sys_.static_load, static, iso_view(sys_), f


#: mesh rebuilds of the lazy grid's chunks, per case content digest and per distinct set
#: of mesh-rebuilding values (see _variant): equal tables are built once per process (a
#: Dask worker builds each of its chunks' meshes once, whatever the number of tasks)
_MESH_CACHE: dict = {}
_MESH_CACHE_MAX = 256


def _rebuilt_of(digest: str) -> dict:
    if digest not in _MESH_CACHE and len(_MESH_CACHE) >= _MESH_CACHE_MAX:
        _MESH_CACHE.clear()
    return _MESH_CACHE.setdefault(digest, {})


class LazyGrid:
    """A sweep's grid as its spec and its variant index (issue 17): the cases, the varied
    groups, the speeds and the settings; no variant's arrays until they are asked for.

    Variant ``v`` is case ``v // C`` with combination ``v % C`` of the varied values
    (``itertools.product`` order, C combinations), and point ``i`` is variant ``i // R``
    at speed ``i % R`` (R speeds): the order of the grid built whole. :meth:`chunk` builds
    only the variants of its rows, by the same code as the whole grid
    (:func:`_variant_inputs`), so a chunk's kernel inputs are those of the whole grid
    bit for bit (its mesh tables are its own, renumbered: the kernel reads a table by
    its offsets). Any other attribute (``labels``, ``vparams``, ``subset``, ``cost``...)
    is that of the :class:`Grid` built whole, made once on first use
    (:meth:`materialize`): the in-memory sweep, continuation planning and the estimate
    see the grid as before.
    """

    def __init__(self, systems: dict, names: list, models: dict, methods: dict,
                 rpm: np.ndarray, groups: list, settings: Settings):
        self.systems = {n: systems[n] for n in names}
        self.names = list(names)
        self.models, self.methods = dict(models), dict(methods)
        self.rpm = np.asarray(rpm, dtype=float)
        self.groups = groups
        self.settings = settings
        self.radix = [len(vals) for _, vals in groups]
        self.combos = int(np.prod(self.radix, dtype=np.int64)) if groups else 1
        self._grid = None
        self._digests = None

    # ---- the index
    @property
    def n_variants(self) -> int:
        return len(self.names) * self.combos

    @property
    def size(self) -> int:
        return self.n_variants * int(self.rpm.size)

    @property
    def materialized(self) -> bool:
        return self._grid is not None

    def run_settings(self, name: str) -> Settings:
        return Settings(**{**self.settings.__dict__, "model": self.models[name],
                           "method": self.methods[name]})

    def changes(self, v: int) -> tuple[str, dict]:
        """(case name, {parameter: value}) of variant ``v``."""
        case, k = divmod(int(v), self.combos)
        digits = []
        for r in reversed(self.radix):  # product order: the last group varies fastest
            k, d = divmod(k, r)
            digits.append(d)
        digits.reverse()
        changes = {n: val for (names_, vals), d in zip(self.groups, digits)
                   for n, val in zip(names_, vals[d])}
        return self.names[case], changes

    def si_values(self, changes: dict) -> dict:
        from ..units import to_si

        return {k: to_si(v, field_unit(k), f"vary.{k}") for k, v in changes.items()}

    # ---- built whole
    def materialize(self) -> "Grid":
        """The grid built whole (every variant, in order), once."""
        if self._grid is None:
            self._grid = self._build(range(self.n_variants), {}, check=True, whole=True)[0]
        return self._grid

    def __getattr__(self, name):
        if name.startswith("_"):  # pickling, copying: no grid build
            raise AttributeError(name)
        return getattr(self.materialize(), name)

    def __getstate__(self):  # a task carries the spec, never a grid built whole
        return {**self.__dict__, "_grid": None}

    def __setstate__(self, state):
        self.__dict__.update(state)

    # ---- a chunk
    def chunk(self, rows, labels: bool = True) -> "Grid":
        """The grid of ``rows`` with only the variants those rows use (renumbered in
        order): on a grid built whole, :meth:`Grid.chunk`; else only those variants are
        built (and their meshes, each distinct one once per process)."""
        rows = np.asarray(rows, dtype=np.int64).reshape(-1)
        if self._grid is not None:
            return self._grid.chunk(rows, labels=labels)
        nr = int(self.rpm.size)
        vs = rows // nr
        used, local = np.unique(vs, return_inverse=True)
        if used.size == 0:  # the rows of no point (the schema): variant 0's columns
            sub, lab = self._build([0], None, check=False)
            return dataclasses.replace(sub, labels=lab.iloc[[]].reset_index(drop=True) if labels else None,
                                       variant=np.zeros(0, np.int64), fmesh=np.zeros(0))
        sub, lab = self._build(used, "cache", check=True)  # the checks of the whole build
        local = local.astype(np.int64).reshape(-1)
        at = local * nr + rows % nr  # the rows among those of the chunk's variants
        return dataclasses.replace(sub, labels=lab.iloc[at].reset_index(drop=True) if labels else None,
                                   variant=local, fmesh=sub.fmesh[at])

    def _build(self, variants, rebuilt, *, check: bool, whole: bool = False):
        """(the Grid of ``variants``, every speed of each, in order; its labels).
        ``rebuilt``: {} (one build: the meshes of this call), "cache" (the process's
        mesh cache) or None (no cache)."""
        fmesh, vparams, vy0s, vtable, vw0, vstatic, vomega, viso = ([] for _ in range(8))
        vsystem, vsi = [], []
        tables: list = []
        table_index: dict[int, int] = {}
        per_case: dict = {}
        for v in variants:
            name, changes = self.changes(v)
            if rebuilt == "cache":
                memo = _rebuilt_of(self.case_digest(name))
            elif rebuilt is None:
                memo = {}
            else:
                memo = per_case.setdefault(name, {})
            run_set = self.run_settings(name)
            sys_ = _variant(self.systems[name], changes, memo)
            si = self.si_values(changes)
            mesh = sys_.mesh
            if id(mesh) not in table_index:
                table_index[id(mesh)] = len(tables)
                tables.append(mesh)
            omega, params, y0, w0, static, iso, f = _variant_inputs(
                name, sys_, run_set, self.settings, self.rpm, check=check)
            vomega.append(omega); vparams.append(params); vy0s.append(y0)
            vtable.append(table_index[id(mesh)]); vw0.append(w0); vstatic.append(static)
            viso.append(iso); fmesh.append(f); vsystem.append(name); vsi.append(si)
        nv, nr = len(vparams), int(self.rpm.size)
        # a chunk's varied columns typed as the whole grid's (numpy infers a type from
        # the values it is given: those of a few variants may type otherwise)
        labels = _labels(vsystem, vsi, self.models, self.methods, self.rpm, fmesh,
                         None if whole else self._label_dtypes())
        grid = Grid(labels, np.repeat(np.arange(nv, dtype=np.int64), nr), np.concatenate(fmesh),
                    np.array(vparams), np.array(vy0s), np.array(vtable, dtype=np.int64),
                    np.array(vw0), np.array(vstatic, dtype=float), np.array(vomega),
                    _concat_tables(tables), self.settings, tuple(viso))
        return grid, labels

    def _label_dtypes(self) -> dict:
        """The dtype of every varied column in the grid built whole (numpy's type of all
        its values), so that a chunk's columns are typed as the whole grid's."""
        out = {}
        for names_, vals in self.groups:
            for j, n in enumerate(names_):
                out[n] = np.array([self.si_values({n: val[j]})[n] for val in vals]).dtype
        return out

    # ---- checks, identity, scheduling
    def validate(self) -> None:
        """Without building every variant: each varied value applied alone to every
        case, and the first and last variant of every case built and checked whole
        (the checks of the grid built whole; a combination that only fails together is
        reported by the chunk that builds it)."""
        for c, name in enumerate(self.names):
            base = self.systems[name]
            for names_, vals in self.groups:
                for val in vals:
                    changes = dict(zip(names_, val))
                    self.si_values(changes)
                    _variant(base, changes, {})
            first = c * self.combos
            self._build(sorted({first, first + self.combos - 1}), {}, check=True)

    def case_digest(self, name: str) -> str:
        """SHA-256 of a case's own kernel inputs (its system unvaried, at its settings):
        its model, method and every input the grid built whole derives from it."""
        if self._digests is None:
            self._digests = {}
        if name not in self._digests:
            import hashlib

            sys_ = self.systems[name]
            run_set = self.run_settings(name)
            h = hashlib.sha256(f"{name}\0{run_set.model}\0{run_set.method}\0".encode())
            omega, params, y0, w0, static, _, f = _variant_inputs(
                name, sys_, run_set, self.settings, self.rpm, check=False)
            # how its mesh is rebuilt matters only where a varied key rebuilds it
            rebuilds = any(n in MESH_KEYS for names_, _ in self.groups for n in names_)
            rebuild = getattr(sys_.mesh, "rebuild", None) if rebuilds else None
            for a in (np.array([omega, w0]), params, y0, static, f, *table_arrays(sys_.mesh)):
                a = np.ascontiguousarray(np.asarray(a))
                h.update(f"{a.dtype.str}{a.shape}".encode())
                h.update(a.tobytes())
            if rebuild is not None:
                h.update(f"rebuild\0{rebuild.name}\0".encode())
                h.update(json.dumps(_canonical(rebuild.options), sort_keys=True).encode())
            self._digests[name] = h.hexdigest()
        return self._digests[name]

    def label_categories(self) -> dict:
        """Categories of the text label columns as the whole grid's labels give them."""
        lab = _labels(self.names, [{} for _ in self.names], self.models, self.methods,
                      self.rpm[:1], [np.zeros(1) for _ in self.names])
        return {col: lab[col].astype("category").cat.categories for col in ("system", "model", "method")}

    def label_names(self) -> list[str]:
        return ["system", "model", "method", *(n for names_, _ in self.groups for n in names_),
                "rpm", "mesh_frequency"]

    def rows_cost(self, rows) -> float:
        """A scheduling estimate of the cost of ``rows`` without building their
        variants: Grid.cost of each case's unvaried system (the varied values' effect
        on the step count is ignored; the order of tasks only)."""
        if self._grid is not None:
            return float(self._grid.cost()[np.asarray(rows)].sum())
        if "_cost" not in self.__dict__:
            self._cost = np.array([[self._case_cost(n, f) for f in self.rpm] for n in self.names])
        rows = np.asarray(rows, dtype=np.int64)
        nr = int(self.rpm.size)
        case = rows // nr // self.combos
        return float(self._cost[case, rows % nr].sum())

    def _case_cost(self, name: str, rpm: float) -> float:
        if "_omega" not in self.__dict__:
            self._omega = {}
        if name not in self._omega:
            self._omega[name] = _variant_inputs(name, self.systems[name], self.run_settings(name),
                                                self.settings, self.rpm[:1], check=False)[0]
        return self._omega[name] ** 0.7 / (self.systems[name].teeth_pinion * rpm / 60.0)


def excitation_period_cycles(period: float) -> int:
    """The Poincare sampling interval of a mesh table of ``period`` mesh cycles: the
    table period where it is a whole number of cycles (the hunting period), else one
    mesh cycle (the rule of output.sample_poincare)."""
    from ..shooting import table_period_cycles

    return table_period_cycles(period) or 1


def check_poincare_window(period: float, settings: Settings) -> None:
    """The recording window must hold ``poincare`` excitation periods."""
    n = excitation_period_cycles(period)
    if settings.poincare * n > settings.record_cycles:
        raise ValidationError("poincare", settings.poincare, f"x the excitation period ({n} mesh "
                              f"cycles: the mesh table's period) must be <= record_cycles "
                              f"({settings.record_cycles})")


#: varied keys that rebuild the mesh table (GearSystem.replace): the variants of a case
#: that agree on these share one mesh, built once
MESH_KEYS = ("drive_torque", "load_torque", "base_radius_pinion", "mesh_stiffness", "tip_relief",
             "tip_relief_pinion", "tip_relief_gear")


def _canonical(value):
    """A JSON-able form of a mesh rebuild's options that names their content: arrays by
    their digest (their repr elides long arrays), dataclasses field by field."""
    import hashlib

    if isinstance(value, np.ndarray):
        a = np.ascontiguousarray(value)
        return f"array {a.dtype.str}{a.shape} {hashlib.sha256(a.tobytes()).hexdigest()}"
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__qualname__,
                **{f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if isinstance(value, (bool, int, str)) or value is None:
        return value
    if isinstance(value, float):
        return repr(value)
    return repr(value)


def _variant(base: GearSystem, changes: dict, rebuilt: dict) -> GearSystem:
    """``base.replace(**changes)``, with the mesh-rebuilding changes (MESH_KEYS) applied
    first and memoised in ``rebuilt``: a mesh rebuild (7 ms at a new drive torque) is
    made once per distinct set of those values, not once per variant. The same fields
    and the same mesh table as one ``replace`` call: the other keys leave the mesh as it
    is (GearSystem.replace rebuilds it only for these)."""
    if not changes:
        return base
    first = {k: v for k, v in changes.items() if k in MESH_KEYS}
    rest = {k: v for k, v in changes.items() if k not in MESH_KEYS}
    if not first:
        return base.replace(**rest)
    key = tuple(sorted((k, repr(v)) for k, v in first.items()))
    mid = rebuilt.get(key)
    if mid is None:
        mid = rebuilt[key] = base.replace(**first)
    return mid.replace(**rest) if rest else mid


def _labels(vsystem: list, vsi: list, models: dict, methods: dict, rpm: np.ndarray,
            fmesh: list, dtypes: dict | None = None) -> pd.DataFrame:
    """The row labels of the grid, built column by column once (one small DataFrame per
    variant cost 4 ms of pandas construction each): system, model, method, the varied
    values (SI), rpm, mesh frequency; the same columns and dtypes as a concat of the
    per-variant frames. ``dtypes``: the varied columns' types (those of the whole grid,
    for the labels of a few of its variants)."""
    nr = rpm.size
    systems = np.repeat(np.array(vsystem, dtype=object), nr)
    cols: dict = {"system": pd.array(systems, dtype="str"),
                  "model": pd.array(np.array([models[n] for n in systems[::nr]], dtype=object).repeat(nr), dtype="str"),
                  "method": pd.array(np.array([methods[n] for n in systems[::nr]], dtype=object).repeat(nr), dtype="str")}
    for key in (vsi[0] if vsi else {}):
        dt = None if dtypes is None else dtypes.get(key)
        cols[key] = np.repeat(np.array([v[key] for v in vsi], dtype=dt), nr)
    cols["rpm"] = np.tile(rpm, len(vsystem))
    cols["mesh_frequency"] = np.concatenate(fmesh) if fmesh else np.zeros(0)
    return pd.DataFrame(cols)


def _concat_tables(tables):
    km, xs, bp, eng = [], [], [], []
    tab_off, tab_n, periods, interps, bp_off, bp_n, eng_off, eng_n, eps = ([] for _ in range(9))
    o = bo = eo = 0
    for mesh in tables:
        k, x, period, interp, bps, share, s1, s2, e = table_arrays(mesh)
        km.append(k); xs.append(x); bp.append(bps); eng.append(np.vstack([share, s1, s2]))
        tab_off.append(o); tab_n.append(k.size); o += k.size
        bp_off.append(bo); bp_n.append(bps.size); bo += bps.size
        eng_off.append(eo); eng_n.append(share.size); eo += share.size
        periods.append(period); interps.append(interp); eps.append(e)
    i64 = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
    return (np.concatenate(km), np.concatenate(xs), i64(tab_off), i64(tab_n), np.array(periods),
            i64(interps), np.concatenate(bp) if bp else np.zeros(0), i64(bp_off), i64(bp_n),
            np.ascontiguousarray(np.hstack(eng)), i64(eng_off), i64(eng_n), np.array(eps))
