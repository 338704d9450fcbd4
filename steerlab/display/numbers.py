"""How steerlab writes a number for people, in one place: ``-`` for a value that is not known
(None, NaN, infinite), a fixed number of decimals with an optional sign, a fraction as a
percentage, an interval. The console tables, the report's tables and the drive's table use it."""

from __future__ import annotations

import math
from typing import Any

#: what a table shows for a value that is not known
UNKNOWN = "-"


def is_known(value: Any) -> bool:
    """A finite number (not None, NaN or infinite)."""
    return isinstance(value, int | float) and math.isfinite(value)


def number(value: Any, digits: int = 2, sign: bool = False) -> str:
    """``value`` with ``digits`` decimals (``sign``: always with its sign), or ``UNKNOWN``."""
    if not is_known(value):
        return UNKNOWN
    return f"{value:+.{digits}f}" if sign else f"{value:.{digits}f}"


def percent(fraction: Any, digits: int = 1) -> str:
    """A fraction as a percentage (``0.5`` -> ``50.0%``), or ``UNKNOWN``."""
    return f"{100 * fraction:.{digits}f}%" if is_known(fraction) else UNKNOWN


def interval(bounds: Any, digits: int = 2, sign: bool = True) -> str:
    """``[lo, hi]`` (signed by default), or ``UNKNOWN`` unless both bounds are known."""
    if bounds is None or not all(is_known(b) for b in bounds):
        return UNKNOWN
    lo, hi = (number(b, digits, sign) for b in bounds)
    return f"[{lo}, {hi}]"


def formatted(value: Any, form: str) -> str:
    """``form.format(value)`` (``"{:.1%}"``), or ``UNKNOWN``."""
    return form.format(value) if is_known(value) else UNKNOWN
