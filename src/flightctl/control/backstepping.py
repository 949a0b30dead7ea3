"""Backstepping controller of Theorem 1 (Eqs. 27-29; docs/theory/derivations.md).

    z1  = x1 - x1d
    x2d = g1^-1 [-k1 z1 - f1 - f1g + x1d_dot]                                   (28)
    z2  = x2 - x2d
    A   = f2 + f2a x2 - (dx2d/dx1) x1_dot_m - (dx2d/dx3) f3 x2
          - g1^-1 [k1 x1d_dot + x1d_ddot]                                       (29)
    u   = g2^-1 [-k2 z2 - g1a^T z1 - g1^T z1 - A]                               (27)

The partials of x2d are exact CasADi Jacobians at fixed (x1d, x1d_dot, V, T, k1). The term
(dx2d/dV) V_dot is neglected as in the paper unless ``include_vdot_term``. The same pieces serve
the adaptive controller (with the modeled f2, f2a, g2: Eqs. 43-44) and the two-timescale baseline.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from flightctl.analysis.affine import AffineSplit, split_terms
from flightctl.control.base import ControlContext, Controller, ControlOutput, empty_state
from flightctl.control.gains import GainSet, gain
from flightctl.control.linalg import solve3
from flightctl.model.dynamics import F16
from flightctl.model.state import NX, X


@dataclass(frozen=True)
class BacksteppingGains(GainSet):
    """Design parameters of Theorem 1 (the paper's values by default)."""

    k1: float = gain(3.0, "1/s", "outer (x1) error gain")
    """outer (x1) error gain [1/s]"""
    k2: float = gain(8.0, "1/s", "inner (x2) error gain")
    """inner (x2) error gain [1/s]"""


@dataclass(frozen=True)
class BacksteppingTerms:
    """Everything the laws of Theorems 1 and 2 need at one instant (CasADi expressions)."""

    split: AffineSplit
    """the affine split of the *controller's* model (its moments in error)"""
    z1: object
    z2: object
    x2d: object
    a: object
    """A of Eq. 29 (or A-hat of Eq. 44 with a modeling error)"""
    x1: object
    x2: object


def _x1(x):
    return ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])


def _x2(x):
    return ca.vertcat(x[X.P], x[X.Q], x[X.R])


def virtual_control(plant: F16, x, thrust, x1d, x1d_dot, k1):
    """x2d of Eq. 28 (force model only: untouched by a moment-model error, moved by a
    force-model error)."""
    sp = split_terms(plant, x, thrust)
    z1 = _x1(x) - x1d
    return solve3(sp.g1, -k1 * z1 - sp.f1 - sp.f1g + x1d_dot), sp


def backstepping_terms(
    plant: F16, x, thrust, ref, k1, include_vdot_term: bool = False
) -> BacksteppingTerms:
    """z1, z2, x2d and A (Eq. 29) along ``plant``: A-hat of Eq. 44 when ``plant`` is the
    controller's model in error (``ControlContext.model``).

    ``ref`` = (x1d, x1d_dot, x1d_ddot), each 3x1; ``k1`` a number or an expression.
    """
    x1d, x1d_dot, x1d_ddot = ref
    # x2d as a function of the attitude states, for exact partials at fixed commands, V, T and
    # k1. (The density's altitude dependence is held too: d x2d/dh h_dot is ~1e-3 rad/s^2.)
    xs = ca.SX.sym("x", NX)
    x1d_s, x1d_dot_s = ca.SX.sym("x1d", 3), ca.SX.sym("x1d_dot", 3)
    t_s, k1_s = ca.SX.sym("thrust"), ca.SX.sym("k1")
    x2d_s, sp_s = virtual_control(plant, xs, t_s, x1d_s, x1d_dot_s, k1_s)
    idx = [X.ALPHA, X.BETA, X.PHI, X.THETA, X.VT]
    jac = ca.jacobian(x2d_s, xs[idx])
    # x1_dot along the model, h1 u neglected (Assumption 7).
    x2_s = _x2(xs)
    x1_dot_m = sp_s.f1 + (sp_s.g1 + sp_s.g1a) @ x2_s + sp_s.f1g
    x3_dot = sp_s.f3 @ x2_s
    drift = jac[:, 0:3] @ x1_dot_m + jac[:, 3] * x3_dot[0]
    cmd_terms = solve3(sp_s.g1, k1_s * x1d_dot_s)
    outs = [x2d_s, drift, cmd_terms, jac[:, 4]]
    if include_vdot_term:
        outs.append(_vdot_model(plant, xs))
    inputs = [xs, t_s, x1d_s, x1d_dot_s, k1_s]
    # The model's own symbols (a force-model error given as run inputs) stay what they are: the
    # partials are taken at fixed commands, V, T and k1 only.
    own = ca.symvar(ca.veccat(*inputs))
    extra = [v for v in ca.symvar(ca.veccat(*outs)) if not any(ca.is_equal(v, o) for o in own)]
    fn = ca.Function("x2d_terms", inputs + extra, outs)
    res = fn(x, thrust, x1d, x1d_dot, k1, *extra)
    x2d, drift, cmd_k1 = res[0], res[1], res[2]

    sp = split_terms(plant, x, thrust)
    x2 = _x2(x)
    # -g1^-1 [k1 x1d_dot + x1d_ddot] of Eq. 29 (g1 is kinematics only).
    a = sp.f2 + sp.f2a @ x2 - drift - cmd_k1 - solve3(sp.g1, x1d_ddot)
    if include_vdot_term:
        a = a - res[3] * res[4]
    return BacksteppingTerms(split=sp, z1=_x1(x) - x1d, z2=x2 - x2d, x2d=x2d, a=a, x1=_x1(x), x2=x2)


def _vdot_model(plant: F16, x):
    """V_dot of Eq. 1 along the controller's model: thrust from the measured power state (the
    engine model is known), surface deflections' force terms neglected (Assumption 7)."""
    return plant.derivative(x, ca.vertcat(0.0, 0.0, 0.0, 0.0))[X.VT]


def pseudo_control(terms: BacksteppingTerms, k2):
    """nu_c = -k2 z2 - (g1a + g1)^T z1 - A: the angular acceleration Theorem 1 asks for."""
    sp = terms.split
    return -k2 * terms.z2 - (sp.g1a.T + sp.g1.T) @ terms.z1 - terms.a


def backstepping_law(terms: BacksteppingTerms, k2):
    """u of Eq. 27 (surfaces [de, da, dr] in rad), before any saturation."""
    return solve3(terms.split.g2, pseudo_control(terms, k2))


def lyapunov_v1(terms: BacksteppingTerms):
    """V1 = (|z1|^2 + |z2|^2)/2 of Eq. 34."""
    return 0.5 * (ca.sumsqr(terms.z1) + ca.sumsqr(terms.z2))


def terms_of(ctx: ControlContext, k1, include_vdot_term: bool = False) -> BacksteppingTerms:
    """``backstepping_terms`` at the closed loop's instant ``ctx``."""
    return backstepping_terms(ctx.model, ctx.x, ctx.thrust, ctx.ref, k1, include_vdot_term)


@dataclass(frozen=True)
class Backstepping(Controller):
    """Theorem 1: backstepping with the exact partials of x2d (Eqs. 27-29)."""

    name = "backstepping"
    description = "backstepping of Theorem 1 (Eqs. 27-29)"
    diagnostic_names = ("lyapunov_v1",)
    bandwidth_gains = ("k1", "k2")
    family_doc = (
        "k1 and k2 set the rates of the z1 and z2 error dynamics (V1_dot = -k1 |z1|^2 - k2 "
        "|z2|^2 for the exact model): s scales both, their ratio fixed"
    )

    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    include_vdot_term: bool = False
    """add -(dx2d/dV) V_dot to A (the paper neglects it, Assumption 2)"""

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        terms = terms_of(ctx, gains.k1, self.include_vdot_term)
        return ControlOutput(
            u=backstepping_law(terms, gains.k2),
            state_rate=empty_state(),
            diagnostics={"lyapunov_v1": lyapunov_v1(terms)},
        )
