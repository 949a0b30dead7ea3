"""Theorem 1 pieces: exact partials of x2d and the closed-loop identity of the proof."""

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.control.backstepping import (
    BacksteppingGains,
    backstepping_terms,
    virtual_control,
)
from flightctl.model import F16
from flightctl.model.state import X

FD_STEP = 1e-6
FD_TOL = 1e-7  # central differences: truncation ~ h^2 * |x2d'''|, rounding ~ eps / h


def _state():
    return np.array([500.0, 0.12, 0.03, 0.6, 0.08, 0.2, 0.2, 0.05, 0.1, 0, 0, 10000.0, 30.0])


def test_x2d_partials_match_central_differences():
    plant = F16()
    x0 = _state()
    x1d, x1d_dot = ca.DM([0.1, 0.0, 0.5]), ca.DM([0.02, 0.0, 0.3])
    thrust = float(plant.thrust(x0))
    xs = ca.SX.sym("x", 13)
    x2d, _ = virtual_control(plant, xs, thrust, x1d, x1d_dot, 3.0)
    idx = [X.ALPHA, X.BETA, X.PHI, X.THETA]
    jac = ca.Function("j", [xs], [ca.jacobian(x2d, xs[idx])])(x0)
    f = ca.Function("f", [xs], [x2d])
    for col, i in enumerate(idx):
        xp, xm = x0.copy(), x0.copy()
        xp[i] += FD_STEP
        xm[i] -= FD_STEP
        fd = (np.asarray(f(xp)) - np.asarray(f(xm))).ravel() / (2 * FD_STEP)
        np.testing.assert_allclose(
            np.asarray(jac)[:, col], fd, atol=FD_TOL, err_msg=f"d x2d / d state[{i}]"
        )


def test_x2d_inverts_eq13_so_z1_dynamics_are_minus_k1_z1():
    """With x2 = x2d and g1a, h1 removed, Eq. 25 gives z1_dot = -k1 z1 (definition of x2d)."""
    plant = F16()
    x0 = _state()
    x1d, x1d_dot = ca.DM([0.1, 0.0, 0.5]), ca.DM([0.02, 0.0, 0.3])
    thrust = float(plant.thrust(x0))
    x2d, sp = virtual_control(plant, ca.DM(x0), thrust, x1d, x1d_dot, 3.0)
    z1 = ca.DM(x0[[X.ALPHA, X.BETA, X.PHI]]) - x1d
    z1_dot = sp.f1 + sp.g1 @ x2d + sp.f1g - x1d_dot
    np.testing.assert_allclose(
        np.asarray(z1_dot).ravel(), np.asarray(-3.0 * z1).ravel(), atol=1e-12
    )


def test_eq29_A_equals_f2_plus_f2a_x2_minus_x2d_dot_along_the_model():
    """A of Eq. 29 against a central difference of x2d(t) along the model's flow
    (x1 moves with f1 + (g1 + g1a) x2 + f1g, theta with f3, the commands with the filter
    derivatives; V and T held, as the paper neglects them): checks every sign of Eq. 29."""
    plant = F16()
    x0 = _state()
    gains = BacksteppingGains()
    x1d, x1d_dot, x1d_ddot = (
        np.array([0.1, 0.0, 0.5]),
        np.array([0.02, 0.0, 0.3]),
        np.array([0.05, 0.01, -0.2]),
    )
    thrust = float(plant.thrust(x0))
    terms = backstepping_terms(
        plant, ca.DM(x0), thrust, (ca.DM(x1d), ca.DM(x1d_dot), ca.DM(x1d_ddot)), gains.k1
    )
    sp = split_terms(plant, ca.DM(x0), thrust)
    x2 = ca.DM(x0[[X.P, X.Q, X.R]])
    x1_dot = np.asarray(sp.f1 + (sp.g1 + sp.g1a) @ x2 + sp.f1g).ravel()
    theta_dot = float((sp.f3 @ x2)[0])

    def x2d_at(h):
        x = x0.copy()
        x[[X.ALPHA, X.BETA, X.PHI]] += h * x1_dot
        x[X.THETA] += h * theta_dot
        val, _ = virtual_control(
            plant,
            ca.DM(x),
            thrust,
            ca.DM(x1d + h * x1d_dot),
            ca.DM(x1d_dot + h * x1d_ddot),
            gains.k1,
        )
        return np.asarray(val).ravel()

    h = 1e-5
    x2d_dot = (x2d_at(h) - x2d_at(-h)) / (2 * h)
    a_fd = np.asarray(sp.f2 + sp.f2a @ x2).ravel() - x2d_dot
    np.testing.assert_allclose(np.asarray(terms.a).ravel(), a_fd, atol=1e-6, err_msg="A of Eq. 29")
