"""The sampled curves of a mesh table computed from gear geometry.

:func:`geometry_curves` goes from a :class:`~.geometry.GearPair` (plus optional
modifications and gear errors) to the arrays a :class:`~.table.MeshTable` holds:
tooth-pair stiffness by the potential-energy method (:mod:`.stiffness`), loaded STE and
load sharing (:mod:`.ste`), root stress per unit load (:mod:`.stress`). It sits below
:mod:`.table` so that :meth:`MeshTable.from_geometry <.table.MeshTable.from_geometry>`
builds a table without importing anything above it; :func:`.build.from_geometry` is the
documented entry point.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import ValidationError
from .geometry import GearPair
from .ste import GearErrors, Modifications, engagement_load_share, loaded_ste
from .stress import engagement_stress


class GeometryCurves(NamedTuple):
    """The arrays of a geometry-based table and the options that made them."""

    phi: np.ndarray  # (mesh cycles) sample positions over the period
    mesh_stiffness: np.ndarray  # (N/m) loaded stiffness
    static_te: np.ndarray  # (m) loaded STE
    period: float  # (mesh cycles)
    contact_ratio: float  # (-)
    load_share: np.ndarray  # (-) over the engagement
    stress_pinion: np.ndarray  # (Pa/N) over the engagement
    stress_gear: np.ndarray  # (Pa/N) over the engagement
    #: every keyword of the computation except the static load, defaults filled in
    options: dict


def geometry_curves(pair: GearPair, static_load: float, *, modifications: Modifications | None = None,
                    errors: GearErrors | None = None, samples_per_cycle: int = 200,
                    engagement_samples: int = 201, n_points: int = 32,
                    plane_strain: bool = True) -> GeometryCurves:
    """The curves of :func:`.build.from_geometry` (see there for what each one is and the
    references), at the static load ``static_load`` W0 (N)."""
    if not isinstance(pair, GearPair):
        raise ValidationError("pair", type(pair).__name__, "must be a GearPair")
    if isinstance(engagement_samples, bool) or not isinstance(engagement_samples, (int, np.integer)) \
            or engagement_samples < 3:
        raise ValidationError("engagement_samples", engagement_samples, "must be an integer >= 3")
    result = loaded_ste(pair, static_load, modifications=modifications, errors=errors,
                        samples_per_cycle=samples_per_cycle, n_points=n_points, plane_strain=plane_strain)
    eps = pair.contact_ratio
    xi = np.arange(engagement_samples) * eps / (engagement_samples - 1)
    share = engagement_load_share(pair, static_load, xi, modifications=modifications,
                                  n_points=n_points, plane_strain=plane_strain)
    sigma1, sigma2 = engagement_stress(pair, xi)
    options = dict(pair=pair, modifications=modifications, errors=errors, samples_per_cycle=samples_per_cycle,
                   engagement_samples=engagement_samples, n_points=n_points, plane_strain=plane_strain)
    return GeometryCurves(result.phi, result.loaded_stiffness, result.static_te, float(result.period), eps,
                          share, sigma1, sigma2, options)
