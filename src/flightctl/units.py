"""Unit conversions at the edges of the package.

Inside flightctl every angle is in rad and every rate in rad/s; lengths in ft, mass in slug,
force in lbf (Stevens & Lewis units). Degrees appear only in tables, plots and the CLI.
"""

from __future__ import annotations

import math

DEG_PER_RAD = 180.0 / math.pi
RAD_PER_DEG = math.pi / 180.0
FT_PER_M = 1.0 / 0.3048
"""feet per metre (exact by definition of the international foot)"""
FPS_PER_KT = 1852.0 / 0.3048 / 3600.0
"""ft/s per knot (1852 m per nautical mile, exact)"""
LBF_PER_N = 1.0 / 4.4482216152605
"""pound-force per newton (exact by definition)"""
SLUG_PER_KG = 1.0 / 14.59390293720636
"""slugs per kilogram (1 slug = 1 lbf s^2/ft)"""
PA_PER_PSF = 4.4482216152605 / 0.09290304
"""pascal per lbf/ft^2 (exact)"""


def deg2rad(x):
    """Degrees to radians (works on floats, NumPy arrays and CasADi expressions)."""
    return x * RAD_PER_DEG


def rad2deg(x):
    """Radians to degrees (works on floats, NumPy arrays and CasADi expressions)."""
    return x * DEG_PER_RAD
