"""The mesh excitation table: mesh stiffness and loaded static transmission error.

A :class:`MeshTable` holds, over one period of ``period`` mesh cycles (one cycle for
perfect gears, the hunting period ``lcm(z1, z2)`` with tooth-to-tooth errors), uniform
samples of

* ``mesh_stiffness`` k_m(phi) (N/m), the sum of the stiffnesses of the pairs in contact;
* ``static_te`` x_s(phi) (m), the loaded static transmission error at ``static_load``;

and, for one tooth pair over its engagement 0 <= xi <= contact_ratio (mesh cycles),
uniform samples (end points included) of

* ``load_share`` s(xi) (-), the pair's share of the static mesh load;
* ``stress_pinion``, ``stress_gear`` sigma(xi) (Pa/N), root stress per unit tooth load.

Sample ``i`` of the period table sits at position ``phi_i = i * period / n``; the table
wraps around (the sample after the last is sample 0 of the next period).

Interpolation (MODEL.md section 6), used identically by the kernel and by
:meth:`MeshTable.evaluate`:

* ``"linear"``: straight lines between neighbouring samples (wrapping);
* ``"previous"``: sample ``i`` holds on ``[phi_i, phi_{i+1})`` (a step function). This
  represents the jumps of an ideal rectangular wave exactly; the positions where the
  value changes become the table's *breakpoints*, where the integrator ends a step and
  restarts (NUMERICS.md, "known breakpoints"). With ``"linear"`` the default
  breakpoints are the samples where the slope changes by more than 5 % of the table's
  range per sample (the two ends of a steep ramp, e.g. a tooth pair entering contact);
  the gentle kinks at the other samples are left to the error control.

The engagement curves are always interpolated linearly and are zero outside the
engagement.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import ValidationError
from .curves import geometry_curves

INTERPOLATIONS = ("linear", "previous")

#: Columns of the period table in CSV/Parquet files, with their units.
PERIOD_COLUMNS = {"position": "mesh cycles", "mesh_stiffness": "N/m", "static_te": "m"}
#: Columns of the engagement table in CSV/Parquet files, with their units.
ENGAGEMENT_COLUMNS = {"xi": "mesh cycles", "load_share": "-", "stress_pinion": "Pa/N",
                      "stress_gear": "Pa/N"}


def _finite_array(key: str, values, *, positive: bool = False, nonneg: bool = False) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(values, dtype=float).ravel())
    if arr.size == 0:
        raise ValidationError(key, "[]", "must hold at least one sample")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValidationError(key, float(arr[bad][0]), "every sample must be finite")
    if positive and (arr <= 0).any():
        raise ValidationError(key, float(arr[arr <= 0][0]), "every sample must be > 0")
    if nonneg and (arr < 0).any():
        raise ValidationError(key, float(arr[arr < 0][0]), "every sample must be >= 0")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Rebuild:
    """How a constructor builds a table again at another static load:
    ``rebuild(W0)`` is ``builder(static_load=W0, **options)``.

    ``builder`` is the constructor itself (a classmethod of :class:`MeshTable`), not its
    name, so the table needs no lookup and pickles (Dask ships tables) as a reference to
    it. Two rebuilds are equal when builder and options are (dict equality).
    """

    builder: Callable[..., "MeshTable"]
    options: dict

    @property
    def name(self) -> str:
        """The constructor's name: ``"from_geometry"``, ``"rectangular"``, ``"sinusoid"``."""
        return self.builder.__name__

    def __call__(self, static_load: float) -> "MeshTable":
        return self.builder(static_load=static_load, **self.options)

    def with_options(self, **changes) -> "Rebuild":
        """The same constructor with some options changed."""
        return Rebuild(self.builder, {**self.options, **changes})


@dataclass(frozen=True, eq=False)
class MeshTable:
    """Mesh stiffness and loaded STE over one period, plus one pair's engagement curves.

    Build it with one of the constructors (:meth:`from_arrays`, :meth:`rectangular`,
    :meth:`sinusoid`, :meth:`read`); they validate their input.
    """

    mesh_stiffness: np.ndarray  # (N/m), n samples over the period
    static_te: np.ndarray  # (m), n samples over the period
    period: float  # (mesh cycles)
    static_load: float  # (N), the load W0 at which static_te holds
    contact_ratio: float  # (-), engagement length of one pair in mesh cycles
    load_share: np.ndarray  # (-), m samples over [0, contact_ratio]
    stress_pinion: np.ndarray  # (Pa/N), m samples over [0, contact_ratio]
    stress_gear: np.ndarray  # (Pa/N), m samples over [0, contact_ratio]
    interpolation: str = "linear"
    breakpoints: np.ndarray = field(default_factory=lambda: np.zeros(0))  # (mesh cycles)
    source: str = "arrays"
    #: how to build the table again at another static load (None: bare arrays)
    rebuild: Rebuild | None = None

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_arrays(cls, position, mesh_stiffness, static_te, period: float = 1.0, *,
                    static_load: float, contact_ratio: float, load_share=None,
                    stress_pinion=None, stress_gear=None, interpolation: str = "linear",
                    breakpoints=None, source: str = "arrays", rebuild: Rebuild | None = None) -> "MeshTable":
        """Table from samples.

        ``position`` (mesh cycles) must be ``i * period / n`` for ``i = 0..n-1`` (uniform,
        starting at 0, the end point excluded: it is the next period's start).
        ``load_share`` defaults to the rectangular-wave share (1/2 where two pairs are in
        contact, 1 where one is), stresses default to 1 Pa/N (stress-based dynamic factors
        then equal force-based ones).  Engagement arrays are samples at
        ``xi_j = j * contact_ratio / (m - 1)``, end points included.
        """
        period = float(period)
        if not (math.isfinite(period) and period > 0):
            raise ValidationError("period", period, "must be a finite number > 0 (mesh cycles)")
        k = _finite_array("mesh_stiffness", mesh_stiffness, positive=True)
        xs = _finite_array("static_te", static_te)
        pos = _finite_array("position", position)
        if not (k.size == xs.size == pos.size):
            raise ValidationError("static_te", f"{xs.size} samples",
                                  f"position, mesh_stiffness and static_te must have the same "
                                  f"length ({pos.size}, {k.size}, {xs.size})")
        n = k.size
        expected = np.arange(n) * period / n
        if np.max(np.abs(pos - expected)) > 1e-9 * period:
            raise ValidationError("position", f"[{pos[0]}, ..., {pos[-1]}]",
                                  f"must be uniformly spaced over [0, {period}) with the end "
                                  f"point excluded, i.e. i*period/n")
        static_load = float(static_load)
        if not (math.isfinite(static_load) and static_load > 0):
            raise ValidationError("static_load", static_load, "must be a finite number > 0 (N)")
        eps = float(contact_ratio)
        if not (math.isfinite(eps) and eps >= 1.0):
            raise ValidationError("contact_ratio", eps, "must be a finite number >= 1")
        if interpolation not in INTERPOLATIONS:
            raise ValidationError("interpolation", interpolation, f"must be one of {INTERPOLATIONS}")
        if load_share is None:
            load_share = _rectangular_share(eps, 201)
        share = _finite_array("load_share", load_share, nonneg=True)
        if share.size < 2:
            raise ValidationError("load_share", share.size, "needs at least 2 samples")
        if np.any(share > 1 + 1e-9):
            raise ValidationError("load_share", float(share.max()), "a share must be <= 1")
        s1 = _finite_array("stress_pinion", np.ones(share.size) if stress_pinion is None else stress_pinion, nonneg=True)
        s2 = _finite_array("stress_gear", np.ones(share.size) if stress_gear is None else stress_gear, nonneg=True)
        for key, arr in (("stress_pinion", s1), ("stress_gear", s2)):
            if arr.size != share.size:
                raise ValidationError(key, f"{arr.size} samples",
                                      f"must have as many samples as load_share ({share.size})")
        if breakpoints is None:
            breakpoints = (_jump_positions(k, xs, period) if interpolation == "previous"
                           else _kink_positions(k, xs, period))
        bp = np.sort(np.asarray(breakpoints, dtype=float).ravel())
        if bp.size and (not np.all(np.isfinite(bp)) or bp[0] < 0 or bp[-1] >= period):
            raise ValidationError("breakpoints", bp.tolist(), f"must lie in [0, {period})")
        bp.setflags(write=False)
        return cls(k, xs, period, static_load, eps, share, s1, s2, interpolation, bp, source, rebuild)

    @classmethod
    def rectangular(cls, mean_stiffness: float, contact_ratio: float, stiffness_ratio: float = 2.0,
                    static_load: float = 1.0, *, stress_pinion: float = 1.0,
                    stress_gear: float = 1.0) -> "MeshTable":
        """Ideal rectangular stiffness wave of a perfect involute pair.

        Each mesh cycle starts with the double-contact zone of length ``contact_ratio - 1``
        followed by the single-contact zone. Double/single stiffness = ``stiffness_ratio``;
        the time mean of k_m is ``mean_stiffness`` (N/m), so the single-contact stiffness is
        ``k_s = mean / ((eps - 1)(ratio - 1) + 1)``. The STE of a perfect involute under
        ``static_load`` W0 (N) is ``x_s = W0 / k_m`` (MODEL.md eq. 12 with e_i = 0). Load
        share: 1/2 in double contact, 1 in single. Root stress per unit load is the
        constant ``stress_pinion``/``stress_gear`` (Pa/N).

        The table uses ``"previous"`` interpolation with a sample count ``n`` chosen so
        that the zone boundary ``eps - 1`` falls on a sample (exact where ``eps - 1`` is a
        fraction with denominator <= 20000; otherwise it is rounded to 1/20000 cycle).
        """
        for key, val in (("mean_stiffness", mean_stiffness), ("stiffness_ratio", stiffness_ratio),
                         ("static_load", static_load)):
            if not (math.isfinite(val) and val > 0):
                raise ValidationError(key, val, "must be a finite number > 0")
        eps = float(contact_ratio)
        if not (math.isfinite(eps) and 1.0 <= eps <= 2.0):
            raise ValidationError("contact_ratio", contact_ratio,
                                  "the rectangular wave needs 1 <= contact_ratio <= 2")
        n = _samples_for_fraction(eps - 1.0)
        nd = int(round((eps - 1.0) * n))
        ks = mean_stiffness / ((eps - 1.0) * (stiffness_ratio - 1.0) + 1.0)
        k = np.full(n, ks)
        k[:nd] = stiffness_ratio * ks
        xs = static_load / k
        m = 201
        kwargs = dict(mean_stiffness=mean_stiffness, contact_ratio=contact_ratio,
                      stiffness_ratio=stiffness_ratio, stress_pinion=stress_pinion,
                      stress_gear=stress_gear)
        return cls.from_arrays(np.arange(n) / n, k, xs, 1.0, static_load=static_load,
                               contact_ratio=eps, load_share=_rectangular_share(eps, m),
                               stress_pinion=np.full(m, float(stress_pinion)),
                               stress_gear=np.full(m, float(stress_gear)),
                               interpolation="previous", source="rectangular",
                               rebuild=Rebuild(cls.rectangular, kwargs))

    @classmethod
    def sinusoid(cls, mean_stiffness: float, static_load: float = 1.0, *,
                 stiffness_amplitude: float = 0.0, te_amplitude: float = 0.0,
                 te_phase: float = 0.0, contact_ratio: float = 1.5, samples: int = 512) -> "MeshTable":
        """Harmonic excitation at the mesh frequency, for studies and tests.

        ``k_m(phi) = mean * (1 + stiffness_amplitude * cos(2 pi phi))`` (relative amplitude,
        |a| < 1) and ``x_s(phi) = W0 / mean + te_amplitude * cos(2 pi phi + te_phase)``
        (m, rad). With ``stiffness_amplitude = 0`` this is the constant-stiffness system
        driven by a purely harmonic STE, which has an exact linear steady response.
        Linear interpolation over ``samples`` points per cycle.
        """
        if not (math.isfinite(mean_stiffness) and mean_stiffness > 0):
            raise ValidationError("mean_stiffness", mean_stiffness, "must be a finite number > 0")
        if not (math.isfinite(stiffness_amplitude) and abs(stiffness_amplitude) < 1):
            raise ValidationError("stiffness_amplitude", stiffness_amplitude, "must satisfy |a| < 1")
        samples = int(samples)
        if samples < 8:
            raise ValidationError("samples", samples, "must be >= 8")
        phi = np.arange(samples) / samples
        k = mean_stiffness * (1.0 + stiffness_amplitude * np.cos(2 * np.pi * phi))
        xs = static_load / mean_stiffness + te_amplitude * np.cos(2 * np.pi * phi + te_phase)
        kwargs = dict(mean_stiffness=mean_stiffness, stiffness_amplitude=stiffness_amplitude,
                      te_amplitude=te_amplitude, te_phase=te_phase, contact_ratio=contact_ratio,
                      samples=samples)
        return cls.from_arrays(phi, k, xs, 1.0, static_load=static_load,
                               contact_ratio=contact_ratio, interpolation="linear",
                               source="sinusoid", rebuild=Rebuild(cls.sinusoid, kwargs))

    @classmethod
    def from_geometry(cls, pair, static_load: float, **options) -> "MeshTable":
        """Table computed from gear geometry (tooth-pair stiffness by the potential-energy
        method, loaded STE with modifications and errors, ISO root stress): see
        :func:`dytem_fast.mesh.build.from_geometry` for the options and references."""
        c = geometry_curves(pair, static_load, **options)
        return cls.from_arrays(c.phi, c.mesh_stiffness, c.static_te, c.period, static_load=static_load,
                               contact_ratio=c.contact_ratio, load_share=c.load_share,
                               stress_pinion=c.stress_pinion, stress_gear=c.stress_gear, interpolation="linear",
                               source="geometry", rebuild=Rebuild(cls.from_geometry, c.options))

    # --------------------------------------------------------------------- derived
    @property
    def samples(self) -> int:
        return int(self.mesh_stiffness.size)

    @property
    def position(self) -> np.ndarray:
        """Sample positions (mesh cycles)."""
        return np.arange(self.samples) * self.period / self.samples

    @property
    def mean_stiffness(self) -> float:
        """Time mean of k_m over the period (N/m), exact for the table's interpolation."""
        return float(np.mean(self.mesh_stiffness))

    @functools.cached_property  # the table is immutable; 64 x samples evaluations
    def mean_compliance_stiffness(self) -> float:
        """1 / mean(1/k_m) (N/m): the approximate method's constant stiffness (MODEL.md eq. 22)."""
        if self.interpolation == "previous":
            return float(1.0 / np.mean(1.0 / self.mesh_stiffness))
        fine = self.evaluate(np.linspace(0, self.period, 64 * self.samples, endpoint=False))[0]
        return float(1.0 / np.mean(1.0 / fine))

    def evaluate(self, phi) -> tuple[np.ndarray, np.ndarray]:
        """k_m and x_s at positions ``phi`` (mesh cycles, any real), as the kernel sees them."""
        phi = np.asarray(phi, dtype=float)
        n = self.samples
        u = np.mod(phi, self.period) * (n / self.period)
        i = np.minimum(np.floor(u).astype(np.int64), n - 1)
        if self.interpolation == "previous":
            return self.mesh_stiffness[i], self.static_te[i]
        f = u - i
        j = (i + 1) % n
        k = self.mesh_stiffness[i] + f * (self.mesh_stiffness[j] - self.mesh_stiffness[i])
        x = self.static_te[i] + f * (self.static_te[j] - self.static_te[i])
        return k, x

    def engagement(self, xi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Load share, pinion and gear stress per unit load (Pa/N) at engagement positions xi."""
        xi = np.asarray(xi, dtype=float)
        grid = np.linspace(0.0, self.contact_ratio, self.load_share.size)
        inside = (xi >= 0) & (xi < self.contact_ratio)
        out = []
        for arr in (self.load_share, self.stress_pinion, self.stress_gear):
            out.append(np.where(inside, np.interp(xi, grid, arr), 0.0))
        return out[0], out[1], out[2]

    # ----------------------------------------------------------------- variations
    def at_load(self, static_load: float) -> "MeshTable":
        """The same gears at another static load W0 (N).

        Tables built by a constructor are rebuilt with the new load (the loaded STE of
        modified or erroneous gears is not proportional to load). A table given as bare
        arrays cannot be: asking for another load raises :class:`ValidationError`.
        """
        if math.isclose(static_load, self.static_load, rel_tol=1e-12):
            return self
        if self.rebuild is None:
            raise ValidationError("static_load", static_load,
                                  f"this mesh table ({self.source}) holds the STE at "
                                  f"{self.static_load:.6g} N only; rebuild it at the new load")
        return self.rebuild(static_load)

    def scaled(self, mean_stiffness: float) -> "MeshTable":
        """Stiffness scaled so that its time mean is ``mean_stiffness`` (N/m).

        The load-dependent part of the STE, W0/k_m, scales inversely; separations
        (errors, modifications) stay.
        """
        if not (math.isfinite(mean_stiffness) and mean_stiffness > 0):
            raise ValidationError("mesh_stiffness", mean_stiffness, "must be a finite number > 0 (N/m)")
        if self.rebuild is not None and "mean_stiffness" in self.rebuild.options:
            return self.rebuild.with_options(mean_stiffness=mean_stiffness)(self.static_load)
        f = mean_stiffness / self.mean_stiffness
        k = self.mesh_stiffness * f
        xs = self.static_te - self.static_load / self.mesh_stiffness + self.static_load / k
        return MeshTable.from_arrays(self.position, k, xs, self.period, static_load=self.static_load,
                                     contact_ratio=self.contact_ratio, load_share=self.load_share,
                                     stress_pinion=self.stress_pinion, stress_gear=self.stress_gear,
                                     interpolation=self.interpolation, breakpoints=self.breakpoints,
                                     source=f"{self.source} (scaled)")

    # ------------------------------------------------------------------------ files
    def write(self, path: str | Path) -> None:
        """Write to ``.csv`` (period table and a second file ``*_engagement.csv``) or
        ``.parquet`` (one file; the engagement table in the file metadata)."""
        import json

        import pandas as pd

        path = Path(path)
        period = pd.DataFrame({"position": self.position, "mesh_stiffness": self.mesh_stiffness,
                               "static_te": self.static_te})
        eng = pd.DataFrame({"xi": np.linspace(0, self.contact_ratio, self.load_share.size),
                            "load_share": self.load_share, "stress_pinion": self.stress_pinion,
                            "stress_gear": self.stress_gear})
        meta = {"period": self.period, "static_load": self.static_load,
                "contact_ratio": self.contact_ratio, "interpolation": self.interpolation,
                "breakpoints": self.breakpoints.tolist(), "source": self.source,
                "units": {**PERIOD_COLUMNS, **ENGAGEMENT_COLUMNS, "static_load": "N"}}
        if path.suffix == ".csv":
            header = "# dytem_fast mesh table " + json.dumps(meta) + "\n"
            path.write_text(header + period.to_csv(index=False))
            eng_path = path.with_name(path.stem + "_engagement.csv")
            eng_path.write_text(eng.to_csv(index=False))
        elif path.suffix == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.Table.from_pandas(period, preserve_index=False)
            meta["engagement"] = eng.to_dict(orient="list")
            table = table.replace_schema_metadata({b"dytem_fast.mesh": json.dumps(meta).encode()})
            pq.write_table(table, path)
        else:
            raise ValidationError("path", str(path), "mesh tables are written as .csv or .parquet")

    @classmethod
    def read(cls, path: str | Path, *, static_load: float | None = None,
             contact_ratio: float | None = None, interpolation: str | None = None) -> "MeshTable":
        """Read a table written by :meth:`write`, or a user's CSV/Parquet file.

        A user's file needs the columns ``position`` (mesh cycles), ``mesh_stiffness``
        (N/m) and ``static_te`` (m); the period is ``n * (position[1] - position[0])``.
        Keyword arguments give what the file does not carry (``static_load`` in N and
        ``contact_ratio`` are then required). An optional ``*_engagement.csv`` beside a
        CSV file gives ``xi, load_share, stress_pinion, stress_gear``.
        """
        import json

        import pandas as pd

        path = Path(path)
        if not path.exists():
            raise ValidationError("mesh_file", str(path), "file not found")
        meta: dict = {}
        eng = None
        if path.suffix == ".csv":
            first = path.read_text().split("\n", 1)[0]
            if first.startswith("# dytem_fast mesh table "):
                meta = json.loads(first[len("# dytem_fast mesh table "):])
            df = pd.read_csv(path, comment="#")
            eng_path = path.with_name(path.stem + "_engagement.csv")
            if eng_path.exists():
                eng = pd.read_csv(eng_path)
        elif path.suffix == ".parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            raw = (table.schema.metadata or {}).get(b"dytem_fast.mesh")
            if raw:
                meta = json.loads(raw)
                if "engagement" in meta:
                    eng = pd.DataFrame(meta["engagement"])
            df = table.to_pandas()
        else:
            raise ValidationError("mesh_file", str(path), "must be a .csv or .parquet file")
        missing = [c for c in PERIOD_COLUMNS if c not in df.columns]
        if missing:
            raise ValidationError("mesh_file", str(path), f"missing column(s) {missing}; "
                                  f"needs {list(PERIOD_COLUMNS)}")
        pos = df["position"].to_numpy(float)
        period = meta.get("period")
        if period is None:
            if pos.size < 2:
                raise ValidationError("mesh_file", str(path), "needs at least 2 rows")
            period = pos.size * (pos[1] - pos[0])
        load = static_load if static_load is not None else meta.get("static_load")
        eps = contact_ratio if contact_ratio is not None else meta.get("contact_ratio")
        if load is None:
            raise ValidationError("static_load", None, f"{path} does not say at which load its STE holds; give static_load (N)")
        if eps is None:
            raise ValidationError("contact_ratio", None, f"{path} does not give the contact ratio; give contact_ratio")
        kw = {}
        if eng is not None:
            kw = dict(load_share=eng["load_share"], stress_pinion=eng["stress_pinion"],
                      stress_gear=eng["stress_gear"])
        return cls.from_arrays(pos, df["mesh_stiffness"], df["static_te"], period,
                               static_load=load, contact_ratio=eps,
                               interpolation=interpolation or meta.get("interpolation", "linear"),
                               breakpoints=meta.get("breakpoints"),
                               source=meta.get("source", f"file {path.name}"), **kw)

    def __repr__(self) -> str:
        return (f"MeshTable({self.source}, {self.samples} samples over {self.period:g} cycle(s), "
                f"mean k_m {self.mean_stiffness:.4g} N/m, W0 {self.static_load:.4g} N, "
                f"contact ratio {self.contact_ratio:.4g}, {self.interpolation})")


def _rectangular_share(eps: float, m: int) -> np.ndarray:
    """Load share of one pair of an ideal rectangular wave: 1/2 in the double-contact zones
    [0, eps-1) and [1, eps), 1 in [eps-1, 1)."""
    xi = np.linspace(0.0, eps, m)
    return np.where((xi >= eps - 1.0) & (xi < 1.0), 1.0, 0.5) if eps > 1 else np.ones(m)


def _samples_for_fraction(frac: float, minimum: int = 50, limit: int = 20000) -> int:
    """Smallest n >= minimum with frac*n an integer (within 1e-9), else ``limit``."""
    for n in range(1, limit + 1):
        if abs(frac * n - round(frac * n)) < 1e-9 * max(1, n):
            return n * math.ceil(minimum / n)
    return limit


def _kink_positions(k: np.ndarray, xs: np.ndarray, period: float) -> np.ndarray:
    """Samples of a linear table where the slope changes by more than 5 % of the range
    of k or x_s per sample (wrapping), in mesh cycles."""
    n = k.size
    if n < 3:
        return np.zeros(0)
    mask = np.zeros(n, bool)
    for v in (k, xs):
        span = float(np.ptp(v))
        if span > 0:
            second = np.roll(v, -1) - 2 * v + np.roll(v, 1)
            mask |= np.abs(second) > 0.05 * span
    return np.nonzero(mask)[0] * period / n


def _jump_positions(k: np.ndarray, xs: np.ndarray, period: float) -> np.ndarray:
    """Positions where a step table changes value (wrapping), in mesh cycles."""
    n = k.size
    prev_k, prev_x = np.roll(k, 1), np.roll(xs, 1)
    jumps = np.nonzero((k != prev_k) | (xs != prev_x))[0]
    return jumps * period / n
