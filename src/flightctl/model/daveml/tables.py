"""Table lookups of DAVE-ML functions as CasADi expressions.

Gridded tables are interpolated multilinearly (``flightctl.model.aero.lookup.lookup_nd``, which
continues the end segments); each axis then applies its ``independentVarRef`` rules first:

* ``min`` / ``max`` attributes clamp the input to that range;
* ``extrapolate``: "neither" (the default) holds the table at its end breakpoints, "min" lets
  the end segment continue below the first breakpoint, "max" above the last, "both" both ways;
* ``interpolate``: "linear" (the default); "floor", "ceiling" and "discrete" (nearest
  breakpoint) snap the input to a breakpoint first, so the lookup returns that node's value.
  Spline interpolation is refused (one line).

Ungridded tables (scattered points) are interpolated linearly over a Delaunay triangulation of
the points (each input scaled to the points' range first, as NASA's and DSTO's DAVE-ML tools
do); outside the convex hull the simplex least outside is continued linearly. A single input
is a sorted 1-D table.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from flightctl.model.aero.lookup import lookup_nd

EXTRAPOLATE = ("neither", "min", "max", "both")
"""the ``extrapolate`` values of DAVE-ML"""
INTERPOLATE = ("linear", "floor", "ceiling", "discrete")
"""the ``interpolate`` values this reader supports"""


@dataclass(frozen=True)
class AxisRule:
    """How one input of a table function is treated before the lookup."""

    extrapolate: str = "neither"
    """"neither", "min", "max" or "both" (see the module docstring)"""
    interpolate: str = "linear"
    """"linear", "floor", "ceiling" or "discrete"""
    lo: float | None = None
    """the ``min`` attribute: the input is clamped from below to it [the input's unit]"""
    hi: float | None = None
    """the ``max`` attribute: the input is clamped from above to it [the input's unit]"""


def _prepare(x, xs: np.ndarray, rule: AxisRule):
    """The input after the axis rules: clamped, snapped, held at the ends."""
    if rule.lo is not None:
        x = ca.fmax(x, rule.lo)
    if rule.hi is not None:
        x = ca.fmin(x, rule.hi)
    if rule.extrapolate in ("neither", "max"):
        x = ca.fmax(x, xs[0])
    if rule.extrapolate in ("neither", "min"):
        x = ca.fmin(x, xs[-1])
    if rule.interpolate == "linear":
        return x
    # Snap to a breakpoint: x0 + sum of the widths of the cells passed.
    snapped = float(xs[0])
    for a, b in zip(xs[:-1], xs[1:]):
        if rule.interpolate == "floor":
            passed = x >= b
        elif rule.interpolate == "ceiling":
            passed = x > a
        else:
            passed = x >= 0.5 * (a + b)
        snapped = snapped + float(b - a) * passed
    return snapped


def gridded(inputs, breakpoints, data, rules):
    """The table ``data`` (shape: one axis per breakpoint set) at ``inputs``."""
    xs = [np.asarray(b, dtype=float) for b in breakpoints]
    prepared = [_prepare(x, b, r) for x, b, r in zip(inputs, xs, rules)]
    return lookup_nd(prepared, xs, data)


def ungridded(inputs, points: np.ndarray, rules):
    """Linear interpolation of scattered ``points`` (rows: the inputs' values, then the value)."""
    pts = np.asarray(points, dtype=float)
    k = pts.shape[1] - 1
    coords, values = pts[:, :k], pts[:, k]
    clamped = []
    for x, r in zip(inputs, rules):
        if r.lo is not None:
            x = ca.fmax(x, r.lo)
        if r.hi is not None:
            x = ca.fmin(x, r.hi)
        clamped.append(x)
    if k == 1:
        order = np.argsort(coords[:, 0])
        return gridded(clamped, [coords[order, 0]], values[order], [AxisRule("both")])
    from scipy.spatial import Delaunay  # SciPy is a dependency; loaded only for these tables

    lo, span = coords.min(axis=0), np.ptp(coords, axis=0)
    span[span == 0] = 1.0
    tri = Delaunay((coords - lo) / span)
    u = [(x - float(lo[i])) / float(span[i]) for i, x in enumerate(clamped)]
    best = best_value = None
    for s, simplex in enumerate(tri.simplices):
        t = tri.transform[s]  # barycentric: b = T (u - r), last weight 1 - sum
        lam = [sum(float(t[i, j]) * (u[j] - float(t[k, j])) for j in range(k)) for i in range(k)]
        lam.append(1.0 - _sum(lam))
        value = _sum([lam[i] * float(values[simplex[i]]) for i in range(k + 1)])
        worst = lam[0]
        for b in lam[1:]:
            worst = ca.fmin(worst, b)
        if best is None:
            best, best_value = worst, value
        else:
            better = worst > best
            best_value = ca.if_else(better, value, best_value)
            best = ca.fmax(best, worst)
    return best_value


def _sum(terms):
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out
