"""Piecewise-linear table lookup written as CasADi expressions.

``casadi.interpolant`` cannot be evaluated on SX, and spline or clamping interpolants do not
reproduce the Stevens & Lewis numbers. The book's Fortran interpolates linearly between uniform
breakpoints and, outside them, extrapolates the end segment linearly (it clamps the cell index,
not the input). Writing the result as a weighted sum of cardinal "hat" functions gives exactly that
rule, on numbers and symbols alike: inside the grid the weights are the usual linear-interpolation
weights; outside, the two end functions continue their end segments as straight lines.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np


def _cardinal_weights(x, breakpoints: Sequence[float]) -> list:
    """Weights L_i(x) with L_i(x_j) = delta_ij, piecewise linear, end segments extrapolated."""
    xs = np.asarray(breakpoints, dtype=float)
    n = xs.size
    if n < 2:
        raise ValueError("a table axis needs at least two breakpoints")
    h = np.diff(xs)
    if not np.all(h > 0):
        raise ValueError("table breakpoints must increase strictly")
    weights = []
    for i in range(n):
        if i == 0:
            # 1 at x0, 0 at x1, and continues the first segment below x0 (extrapolation).
            w = ca.fmax(0.0, (xs[1] - x) / h[0]) if n > 2 else (xs[1] - x) / h[0]
        elif i == n - 1:
            w = ca.fmax(0.0, (x - xs[n - 2]) / h[n - 2]) if n > 2 else (x - xs[0]) / h[0]
        else:
            rise = (x - xs[i - 1]) / h[i - 1]
            fall = (xs[i + 1] - x) / h[i]
            w = ca.fmax(0.0, ca.fmin(rise, fall))
            # The neighbours of an end breakpoint carry the extrapolated end segment too.
            if i == 1:
                w = ca.if_else(x < xs[0], rise, w)
            if i == n - 2:
                w = ca.if_else(x > xs[n - 1], fall, w)
        weights.append(w)
    return weights


def lookup_1d(x, breakpoints: Sequence[float], values: Sequence[float]):
    """Linear interpolation of ``values`` at ``x`` with linear extrapolation beyond the ends."""
    vals = np.asarray(values, dtype=float)
    if vals.shape != (len(breakpoints),):
        raise ValueError("table values must match the breakpoints")
    weights = _cardinal_weights(x, breakpoints)
    return sum(float(v) * w for v, w in zip(vals, weights) if v != 0.0) + 0.0 * x


def lookup_2d(row, col, row_breakpoints, col_breakpoints, data):
    """Bilinear interpolation of ``data[row][col]`` with the book's linear extrapolation."""
    table = np.asarray(data, dtype=float)
    if table.shape != (len(row_breakpoints), len(col_breakpoints)):
        raise ValueError(
            f"table shape {table.shape} does not match its breakpoints "
            f"({len(row_breakpoints)} x {len(col_breakpoints)})"
        )
    wr = _cardinal_weights(row, row_breakpoints)
    wc = _cardinal_weights(col, col_breakpoints)
    total = 0.0 * row + 0.0 * col
    for i, w_i in enumerate(wr):
        inner = sum(float(v) * w_j for v, w_j in zip(table[i], wc) if v != 0.0)
        if not isinstance(inner, (int, float)) or inner != 0:
            total = total + w_i * inner
    return total
