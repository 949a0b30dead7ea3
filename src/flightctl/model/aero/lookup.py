"""Piecewise-linear table lookup written as CasADi expressions.

``casadi.interpolant`` cannot be evaluated on SX, and spline or clamping interpolants do not
reproduce the Stevens & Lewis numbers. The book's Fortran interpolates linearly between the
breakpoints and, outside them, extrapolates the end segment linearly (it clamps the cell index,
not the input). On numbers and symbols alike that function is written here in the "ramp" basis
of the piecewise-linear functions on the breakpoints x_0 < ... < x_{n-1}:

    1,  x - x_0,  (x - x_1)^+, ..., (x - x_{n-2})^+        ((y)^+ = max(y, 0))

    f(x) = v_0 + s_0 (x - x_0) + sum_{i=1}^{n-2} (s_i - s_{i-1}) (x - x_i)^+

with s_i the slope of segment i. Below x_0 every ramp is zero (the first segment continues);
above x_{n-1} the slope is s_{n-2} (the last segment continues): exactly the book's rule. A 2-D
table is the tensor product, f(r, c) = phi(r)^T C phi(c), with C computed once from the data.

Why this basis (issue 9, speed of the step): the earlier "hat" weights (the cardinal functions
of the breakpoints) cost two divisions, a min and a max per breakpoint; a ramp costs three
inline operations, and the coefficients (slopes and their changes) are constants, so a lookup
has no division at all. The engine's three thrust tables, looked up in every RK4 stage, were a
quarter of the instructions of the closed-loop step. The two forms are the same function; they
differ by rounding only (a few ulps of the largest term of the sum).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np


def _axis(breakpoints: Sequence[float]) -> np.ndarray:
    xs = np.asarray(breakpoints, dtype=float)
    if xs.ndim != 1 or xs.size < 2:
        raise ValueError("a table axis needs at least two breakpoints")
    if not np.all(np.diff(xs) > 0):
        raise ValueError("table breakpoints must increase strictly")
    return xs


def _ramp_basis(x, xs: np.ndarray) -> list:
    """[1, x - x_0, 2 (x - x_1)^+, ..., 2 (x - x_{n-2})^+] (the first entry is the number 1).

    A ramp is written y + |y| = 2 max(y, 0) (exact in floating point; ``_ramp_coefficients``
    halves its coefficients, also exactly): three inline operations in C, where ``fmax`` is a
    libm call and a select (``if_else``) would be copied into every product by CasADi's
    simplification of ``c * if_else(...)``."""
    ramps = []
    for xi in xs[1:-1]:
        y = x - xi
        ramps.append(y + ca.fabs(y))
    return [1.0, x - xs[0], *ramps]


def _ramp_coefficients(xs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Coefficients of ``values`` (along axis 0, one row per breakpoint) in ``_ramp_basis``:
    [v_0, s_0, (s_1 - s_0) / 2, ..., (s_{n-2} - s_{n-3}) / 2] (the ramps are doubled)."""
    h = np.diff(xs).reshape((-1,) + (1,) * (values.ndim - 1))
    slopes = np.diff(values, axis=0) / h
    return np.concatenate([values[:1], slopes[:1], 0.5 * np.diff(slopes, axis=0)], axis=0)


def _combine(coefficients, basis):
    """sum_k c_k basis_k, the constant first, exact zeros skipped (no operation for them)."""
    total = float(coefficients[0])
    for c, b in zip(coefficients[1:], basis[1:]):
        if c != 0.0:
            total = total + float(c) * b
    return total


def lookup_1d(x, breakpoints: Sequence[float], values: Sequence[float]):
    """Linear interpolation of ``values`` at ``x`` with linear extrapolation beyond the ends."""
    xs = _axis(breakpoints)
    vals = np.asarray(values, dtype=float)
    if vals.shape != xs.shape:
        raise ValueError("table values must match the breakpoints")
    coeffs = _ramp_coefficients(xs, vals)
    # + 0 * x: a symbolic (or DM) result even for a constant table
    return _combine(coeffs, _ramp_basis(x, xs)) + 0.0 * x


def lookup_2d(row, col, row_breakpoints, col_breakpoints, data):
    """Bilinear interpolation of ``data[row][col]`` with the book's linear extrapolation."""
    rs, cs = _axis(row_breakpoints), _axis(col_breakpoints)
    table = np.asarray(data, dtype=float)
    if table.shape != (rs.size, cs.size):
        raise ValueError(
            f"table shape {table.shape} does not match its breakpoints ({rs.size} x {cs.size})"
        )
    # C = A_r V A_c^T: the table in the ramp basis of both axes.
    coeffs = _ramp_coefficients(cs, _ramp_coefficients(rs, table).T).T
    col_basis = _ramp_basis(col, cs)
    inner = [_combine(c_row, col_basis) for c_row in coeffs]  # one 1-D lookup in col per row
    return _combine_terms(inner, _ramp_basis(row, rs)) + 0.0 * row + 0.0 * col


def _combine_terms(terms, basis):
    """sum_k terms_k basis_k (terms may be expressions), exact zero terms skipped."""
    total = terms[0]
    for t, b in zip(terms[1:], basis[1:]):
        if not (isinstance(t, float) and t == 0.0):
            total = total + t * b
    return total


def lookup_nd(point, axes, data):
    """Multilinear interpolation of the N-dimensional table ``data`` (axis k along breakpoints
    ``axes[k]``) at ``point`` (one value per axis), with the end segments continued linearly
    beyond the breakpoints: ``lookup_1d`` and ``lookup_2d`` for any number of axes.

    The table is transformed into the ramp basis along every axis once (constants), then
    contracted with the basis of each input, the last axis innermost. A caller that wants a
    table held at its ends clamps the inputs first (``flightctl.model.daveml.tables``)."""
    xs = [_axis(a) for a in axes]
    if len(point) != len(xs):
        raise ValueError(f"a table of {len(xs)} axes needs {len(xs)} inputs, got {len(point)}")
    table = np.asarray(data, dtype=float)
    if table.shape != tuple(x.size for x in xs):
        raise ValueError(
            f"table shape {table.shape} does not match its breakpoints "
            f"({' x '.join(str(x.size) for x in xs)})"
        )
    coeffs = table
    for k, x in enumerate(xs):
        coeffs = np.moveaxis(_ramp_coefficients(x, np.moveaxis(coeffs, k, 0)), 0, k)
    bases = [_ramp_basis(p, x) for p, x in zip(point, xs)]

    def contract(c, level):
        if level == len(xs) - 1:
            return _combine(c, bases[level])
        return _combine_terms([contract(row, level + 1) for row in c], bases[level])

    total = contract(coeffs, 0)
    for p in point:  # a symbolic (or DM) result even for a constant table
        total = total + 0.0 * p
    return total
