"""Unit conversions at the edges of the package.

Inside flightctl every angle is in rad and every rate in rad/s; lengths in ft, mass in slug,
force in lbf (Stevens & Lewis units). Degrees appear only in tables, plots and the CLI.
"""

from __future__ import annotations

import math

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0


def deg2rad(x):
    """Degrees to radians (works on floats, NumPy arrays and CasADi expressions)."""
    return x * RAD_PER_DEG


def rad2deg(x):
    """Radians to degrees (works on floats, NumPy arrays and CasADi expressions)."""
    return x * DEG_PER_RAD
