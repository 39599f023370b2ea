"""Unit strings at the edge: plain numbers are SI, strings carry their unit.

``to_si("1.7e4 lbf*in/rad", "N*m/rad")`` -> 1920.74... . pint is imported on first use
only (it costs about half a second), so that ``dytem --version`` stays fast.
"""

from __future__ import annotations

import math
from functools import lru_cache

from .errors import ValidationError


@lru_cache(maxsize=1)
def _registry():
    import pint

    ureg = pint.UnitRegistry()
    return ureg


def to_si(value, unit: str, key: str = "value") -> float:
    """Convert a number (taken as SI) or a unit string to a float in ``unit``.

    Raises :class:`ValidationError` naming ``key`` when the string does not parse, its
    dimension does not match ``unit``, or the result is not finite. Booleans are refused.
    """
    if isinstance(value, bool):
        raise ValidationError(key, value, f"must be a number (SI, {unit}) or a string with a unit")
    if isinstance(value, (int, float)):
        out = float(value)
    elif isinstance(value, str):
        ureg = _registry()
        try:
            q = ureg.Quantity(value)
        except Exception as exc:  # pint raises several types for bad strings
            raise ValidationError(key, value, f"is not a quantity pint understands ({exc})") from None
        try:
            if isinstance(q, (int, float)) or q.dimensionless and unit in ("", "1", "-"):
                out = float(q.to("").magnitude) if hasattr(q, "to") else float(q)
            else:
                out = float(q.to(unit).magnitude)
        except Exception:
            raise ValidationError(key, value, f"must have the dimension of {unit}") from None
    else:
        raise ValidationError(key, value, f"must be a number (SI, {unit}) or a string with a unit")
    if not math.isfinite(out):
        raise ValidationError(key, value, "must be finite")
    return out
