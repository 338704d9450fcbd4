"""Angle units. steerlab keeps steering angles in degrees; losses may work in radians."""

from __future__ import annotations

import math

from steerlab.errors import check_choice

UNITS = ("rad", "deg")
DEG_PER_RAD = 180.0 / math.pi


def degrees_to(unit: str) -> float:
    """Factor that converts degrees into ``unit`` ("rad" or "deg")."""
    check_choice("unit", unit, UNITS)
    return 1.0 if unit == "deg" else 1.0 / DEG_PER_RAD
