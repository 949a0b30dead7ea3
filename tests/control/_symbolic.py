"""The symbols and the ``ControlContext`` a control law is evaluated on in the identity tests.

The previous command ``u_prev`` and the surfaces' positions ``surfaces`` are different symbols
(and the random points give them different values): bound to one symbol, a law that reads the
surfaces where it should read the last command (or the reverse) passes every identity.
"""

from __future__ import annotations

from typing import NamedTuple

import casadi as ca

from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
from flightctl.control.base import ControlContext, Reference
from flightctl.model.state import NX


class LawSymbols(NamedTuple):
    """The inputs of a law evaluated symbolically, in the order of ``args``."""

    x: ca.SX
    """measured plant state (13)"""
    state: ca.SX
    """the controller's internal state"""
    ref: ca.SX
    """[x1c, x1c_dot, x1c_ddot] (9)"""
    factors: ca.SX
    """the 13 relative errors of the controller's moment model (applied to the context's model,
    ``with_moment_error``)"""
    surfaces: ca.SX
    """the surfaces' (measured) positions (3)"""
    u_prev: ca.SX
    """the previous surface command (3)"""

    @property
    def args(self) -> list:
        return list(self)


def symbolic_context(ctrl, plant, actuated: bool = False) -> tuple[LawSymbols, ControlContext]:
    """Symbols and the ``ControlContext`` of ``ctrl``'s law on them (``actuated``: the loop has
    actuators, so ``surfaces`` are their positions)."""
    x = ca.SX.sym("x", NX)
    syms = LawSymbols(
        x=x,
        state=ca.SX.sym("s", ctrl.state_size()),
        ref=ca.SX.sym("ref", 9),
        factors=ca.SX.sym("fac", len(MOMENT_COEFFICIENTS)),
        surfaces=ca.SX.sym("surf", 3),
        u_prev=ca.SX.sym("u_prev", 3),
    )
    ref = syms.ref
    ctx = ControlContext(
        model=with_moment_error(plant, syms.factors),
        x=x,
        thrust=plant.thrust(x),
        ref=Reference(ref[0:3], ref[3:6], ref[6:9]),
        u_prev=syms.u_prev,
        surfaces=syms.surfaces,
        period_s=0.005,
        actuated=actuated,
    )
    return syms, ctx
