"""Physical constants and unit conversions (SI throughout, degrees only for display)."""

from __future__ import annotations

import math

__all__ = ["DEG", "G0_MPS2", "deg2rad", "rad2deg"]

#: Standard gravity [m/s^2].
G0_MPS2: float = 9.80665
#: One degree in radians.
DEG: float = math.pi / 180.0


def deg2rad(angle_deg: float) -> float:
    """Convert an angle from degrees to radians."""
    return angle_deg * DEG


def rad2deg(angle_rad: float) -> float:
    """Convert an angle from radians to degrees."""
    return angle_rad / DEG
