"""Which bifurcation a branch of periodic orbits crosses between two orbits, read from
their Floquet multipliers: the test functions of a fold (a real multiplier +1), a period
doubling (-1) and a Neimark-Sacker bifurcation (a complex pair on the unit circle), and
the crossing interpolated between the two speeds (Kuznetsov, *Elements of Applied
Bifurcation Theory*, 3rd ed., Springer 2004, sections 10.2-10.3, test functions of
codimension-one bifurcations of cycles). Used by :mod:`dytem_fast.arclength` and
:mod:`dytem_fast.branches`."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


#: a multiplier is real when |Im mu| <= COMPLEX_TOL (the finite-difference Jacobian
#: gives real pairs an imaginary part at round-off)
COMPLEX_TOL = 1e-7


BRANCH_END_KINDS = ("fold", "branch-point", "period-doubling", "neimark-sacker")


@dataclasses.dataclass
class BranchEnd:
    """A bifurcation located on the arc: kind (BRANCH_END_KINDS), speed, arclength, the
    crossing multiplier at the located point, and the arc index after which it lies."""

    kind: str
    rpm: float
    s: float
    multiplier: complex
    after: int

    def as_dict(self) -> dict:
        return {"kind": self.kind, "rpm": float(self.rpm), "s": float(self.s),
                "multiplier_real": float(np.real(self.multiplier)),
                "multiplier_imag": float(np.imag(self.multiplier))}


# ---------------------------------------------------------------- test functions
def _reals(mu):
    return np.real(mu[np.abs(np.imag(mu)) <= COMPLEX_TOL])


def _fold_value(mu) -> float:
    """det(DG - I) = prod(mu_i - 1): changes sign only where a real multiplier crosses
    +1 (a complex pair contributes |mu - 1|^2 > 0, so two real multipliers merging into
    a pair do not trigger it)."""
    return float(np.real(np.prod(mu - 1.0)))


def _flip_value(mu) -> float:
    """prod(mu_i + 1): changes sign only where a real multiplier crosses -1."""
    return float(np.real(np.prod(mu + 1.0)))


def _torus_value(mu) -> float:
    """prod over pairs i < j of (mu_i mu_j - 1) (the bialternate-product test function
    of Neimark-Sacker points, Kuznetsov 2004 section 10.2): zero where a complex pair
    lies on the unit circle (mu mu* = 1); a sign change with a complex pair of modulus
    near 1 on both sides is a Neimark-Sacker crossing (else a neutral saddle, ignored)."""
    prod = mu[:, None] * mu[None, :] - 1.0
    iu = np.triu_indices(mu.size, 1)
    return float(np.real(np.prod(prod[iu])))


TESTS = {"fold": _fold_value, "period-doubling": _flip_value, "neimark-sacker": _torus_value}


def _crossing_multiplier(kind, mu):
    """The multiplier that crosses: the real one nearest +1 (fold) or -1 (period
    doubling), the complex one of modulus nearest 1 (Neimark-Sacker, upper half-plane)."""
    if kind in ("fold", "period-doubling"):
        target = 1.0 if kind == "fold" else -1.0
        r = _reals(mu)
        r = r[r * target > 0]
        return complex(r[np.argmin(np.abs(r - target))]) if r.size else complex(math.nan)
    c = mu[np.imag(mu) > COMPLEX_TOL]
    return complex(c[np.argmin(np.abs(np.abs(c) - 1.0))]) if c.size else complex(math.nan)


def _outside(mu, kind) -> int:
    """Multipliers outside the unit circle of one kind: positive real, negative real,
    complex."""
    real = np.abs(np.imag(mu)) <= COMPLEX_TOL
    sel = {"fold": real & (np.real(mu) > 0), "period-doubling": real & (np.real(mu) < 0),
           "neimark-sacker": ~real}[kind]
    return int(np.sum(np.abs(mu[sel]) > 1.0))


def crossing_kinds(mu_a, mu_b) -> list[str]:
    """Test functions that change sign between two multiplier sets (their kinds). A
    Neimark-Sacker sign change counts only where the number of complex multipliers
    outside the unit circle changes too (not at a neutral saddle mu1 mu2 = 1 of two real
    ones)."""
    kinds = []
    for kind, fn in TESTS.items():
        fa, fb = fn(mu_a), fn(mu_b)
        if not (np.isfinite(fa) and np.isfinite(fb) and (fa < 0) != (fb < 0)):
            continue
        if kind == "neimark-sacker" and _outside(mu_a, kind) == _outside(mu_b, kind):
            continue
        kinds.append(kind)
    return kinds



def interpolate_crossing(kind: str, rpm_a: float, mu_a, rpm_b: float, mu_b):
    """(speed, multiplier) of the crossing of ``kind`` between two orbits of one branch
    at speeds rpm_a and rpm_b, by linear interpolation of its test function; the
    multiplier is the crossing one of the orbit nearer the crossing."""
    fn = TESTS[kind]
    fa, fb = fn(mu_a), fn(mu_b)
    w = fa / (fa - fb)
    # the crossing multiplier of the side where it is nearest its critical value (a pair
    # can turn real between the two orbits, so the nearer side may have none)
    cands = [_crossing_multiplier(kind, mu) for mu in (mu_a, mu_b)]
    target = {"fold": lambda z: abs(z - 1.0), "period-doubling": lambda z: abs(z + 1.0),
              "neimark-sacker": lambda z: abs(abs(z) - 1.0)}[kind]
    dist = [target(z) if np.isfinite(z) else math.inf for z in cands]
    return float(rpm_a + w * (rpm_b - rpm_a)), cands[int(np.argmin(dist))]
