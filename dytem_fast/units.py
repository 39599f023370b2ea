"""Unit strings at the edge: plain numbers are SI, strings carry their unit.

``to_si("1.7e4 lbf*in/rad", "N*m/rad")`` -> 1920.74... . pint is imported on first use
only (it costs about half a second), so that ``dytem --version`` stays fast.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

from .errors import ValidationError


@lru_cache(maxsize=1)
def _registry():
    import pint

    ureg = pint.UnitRegistry()
    return ureg


#: what a quantity string may hold: a number and unit names with * / ** ^ and parentheses
_QUANTITY_TEXT = re.compile(r"[\w\s.+\-*/^()%°µ]{1,100}")
#: a power: its exponent must be a short literal, not raised again (9**9**9 hangs pint)
_POWER = re.compile(r"(\*\*|\^)\s*(\(\s*)?[-+]?\d{1,2}(\.\d{1,3})?(?![\d.])(\s*\))?(?!\s*(\*\*|\^))")


def _check_quantity_text(value: str, unit: str, key: str) -> None:
    if not _QUANTITY_TEXT.fullmatch(value):
        example = f"1.5e9 {unit}" if unit not in ("", "1", "-") else "1.5"
        raise ValidationError(key, value, f"must be a number with a unit such as '{example}' (letters, "
                                          "digits, spaces, . + - * / ** ^ ( ); at most 100 characters)")
    rest = _POWER.sub(" ", value)
    if "**" in rest or "^" in rest or re.search(r"\)\s*(\*\*|\^)", value):
        raise ValidationError(key, value, "a power needs a short number as exponent (m**2, s^-1), "
                                          "not an expression")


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
        _check_quantity_text(value, unit, key)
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
