"""Small dense linear algebra written out for CasADi SX.

``casadi.solve`` on symbolic matrices builds a QR factorisation with square roots; for the 3x3
systems of the control laws the adjugate formula is exact, shorter and divides once.
"""

from __future__ import annotations

import casadi as ca


def solve3(a, b):
    """x with a x = b for a 3x3 ``a`` (b: 3 x k), by the adjugate: x = adj(a) b / det(a)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    adj = ca.vertcat(
        ca.horzcat(c00, c10, c20), ca.horzcat(c01, c11, c21), ca.horzcat(c02, c12, c22)
    )
    return (adj @ b) / det
