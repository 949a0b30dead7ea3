"""The two-timescale baseline of the paper's Fig. 1.

Outer loop: x2d by inverting Eq. 13 (the same x2d as Eq. 28). Inner loop: invert Eq. 14 so that
x2 follows x2d at rate k2, u = g2^-1 [-k2 (x2 - x2d) - f2 - f2a x2]. Unlike Theorem 1 it has no
x2d_dot feed-forward and no cross term -(g1 + g1a)^T z1: it relies on p, q, r being much faster
than alpha, beta, phi.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from flightctl.analysis.affine import split_terms
from flightctl.control.backstepping import BacksteppingGains, virtual_control
from flightctl.control.base import ControlContext, Controller, ControlOutput, empty_state
from flightctl.control.linalg import solve3
from flightctl.model.state import X


def two_timescale_law(plant, x, thrust, ref, k1, k2):
    """(u [de, da, dr], z1, z2, the affine split of ``plant``, the controller's model)."""
    x1d, x1d_dot, _ = ref
    x2d, _ = virtual_control(plant, x, thrust, x1d, x1d_dot, k1)
    sp = split_terms(plant, x, thrust)
    x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
    z1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI]) - x1d
    z2 = x2 - x2d
    u = solve3(sp.g2, -k2 * z2 - sp.f2 - sp.f2a @ x2)
    return u, z1, z2, sp


@dataclass(frozen=True)
class TwoTimescale(Controller):
    """Fig. 1: separate dynamic inversions of the slow (x1) and fast (x2) loops."""

    name = "two-timescale"
    description = "two-timescale dynamic inversion of the paper's Fig. 1 (a baseline)"
    diagnostic_names = ("lyapunov_v1",)
    bandwidth_gains = ("k1", "k2")
    family_doc = "the rates of the outer (x1) and inner (x2) inversions, as backstepping's"

    gains: BacksteppingGains = field(default_factory=BacksteppingGains)

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        u, z1, z2, _ = two_timescale_law(ctx.model, ctx.x, ctx.thrust, ctx.ref, gains.k1, gains.k2)
        return ControlOutput(
            u=u,
            state_rate=empty_state(),
            diagnostics={"lyapunov_v1": 0.5 * (ca.sumsqr(z1) + ca.sumsqr(z2))},
        )
