"""Neural-network adaptive controller of Theorem 2, in the consistent form R1 by default.

Theory note Sec. 3-4. The network is the three-layer logistic net of Eqs. 45-47 written as
nu_ad = W^T sigma(V^T x_nn), x_nn = [1; x0], sigma(z) = [1; s(z)], with weights W ((N2+1) x 3)
and V ((N1+1) x N2) that are states of the closed loop. Forms:

* "R1" (default): NN output and robust term in angular-acceleration units, inside ghat2^-1:
  u = ghat2^-1 [nu_c + nu_ad + v]; laws (69)-(70) with z2 (transpose of (70) restored).
* "R2": (68) as printed, u = ghat2^-1 nu_c + nu_ad + v_s, with z2 replaced by s = ghat2^T z2 in
  (60), (69), (70).
* "literal": (68)-(70) exactly as printed (z2 as the tuning signal while the output is added in
  control units). Inconsistent (a g2 factor is dropped): kept as a documented negative example;
  with the Table 1 error it diverges.

nu_c = -k2 z2 - (g1 + g1a)^T z1 - A-hat is the backstepping pseudo-control with the modeled
moments (Eqs. 43-44).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from flightctl.control.linalg import solve3

FORMS = ("R1", "R2", "literal")


@dataclass(frozen=True)
class AdaptiveGains:
    """Design parameters of Theorem 2 (the paper's values by default)."""

    kappa: float = 0.2
    """sigma-modification gain [-]"""
    k_v: float = 0.153
    """robust-term gain k_v of Eq. 61"""
    eps: float = 0.001
    """epsilon of Eq. 60"""
    z_m: float = 0.6142
    """Z_M: bound on the ideal weights (Frobenius norm)"""
    gamma_w: float = 30.0
    """adaptation gain of W"""
    gamma_v: float = 30.0
    """adaptation gain of V"""
    hidden: int = 10
    """N2: hidden units"""
    inputs: str = "states"
    """"states": x0 = [alpha, beta, phi, p, q, r]; "states+u": also the previous deflections"""
    form: str = "R1"
    """"R1" (default), "R2" or "literal" (see the module docstring)"""
    seed: int = 0
    """seed of the initial hidden-layer weights V(0) ~ U(-0.1, 0.1)"""
    init_range: float = 0.1
    """half-width of the uniform initial V(0)"""

    def __post_init__(self) -> None:
        if self.form not in FORMS:
            raise ValueError(f"unknown adaptive form {self.form!r}: use one of {', '.join(FORMS)}")
        if self.inputs not in ("states", "states+u"):
            raise ValueError('adaptive inputs must be "states" or "states+u"')
        if self.hidden < 1:
            raise ValueError(f"hidden = {self.hidden}: the network needs at least one hidden unit")
        for name in ("kappa", "k_v", "eps", "z_m", "gamma_w", "gamma_v"):
            if not getattr(self, name) > 0:
                raise ValueError(f"adaptive gain {name} = {getattr(self, name)} must be positive")

    @property
    def n_inputs(self) -> int:
        """N1"""
        return 6 if self.inputs == "states" else 9

    @property
    def shapes(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """(shape of W, shape of V)"""
        return (self.hidden + 1, 3), (self.n_inputs + 1, self.hidden)

    @property
    def n_weights(self) -> int:
        (wr, wc), (vr, vc) = self.shapes
        return wr * wc + vr * vc

    def initial_weights(self) -> np.ndarray:
        """Flattened [vec(W); vec(V)] at t = 0: W = 0, V ~ U(-r, r) from ``seed``.

        V(0) = 0 would give every hidden unit the same update forever (symmetry)."""
        (wr, wc), (vr, vc) = self.shapes
        rng = np.random.default_rng(self.seed)
        v0 = rng.uniform(-self.init_range, self.init_range, size=(vr, vc))
        return np.concatenate([np.zeros(wr * wc), v0.ravel(order="F")])


def unpack(weights, gains: AdaptiveGains):
    """(W, V) as matrices from the flat weight vector (column-major, as CasADi reshapes)."""
    (wr, wc), (vr, vc) = gains.shapes
    w = ca.reshape(weights[: wr * wc], wr, wc)
    v = ca.reshape(weights[wr * wc :], vr, vc)
    return w, v


def _logistic(z):
    return 1.0 / (1.0 + ca.exp(-z))


def network(w, v, x_nn):
    """(output W^T sigma, sigma, sigma') at input x_nn (Eqs. 46-47)."""
    s = _logistic(v.T @ x_nn)
    sigma = ca.vertcat(1.0, s)
    n2 = s.shape[0]
    sigma_p = ca.vertcat(ca.DM.zeros(1, n2), ca.diag(s * (1.0 - s)))
    return w.T @ sigma, sigma, sigma_p


def robust_term(signal, x1, x2, w, v, gains: AdaptiveGains):
    """v of Eqs. 60-61 acting against ``signal`` (z2 in R1/literal, s in R2)."""
    zhat = ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v))
    xi = gains.k_v * (gains.z_m + zhat) * (ca.norm_2(x1) + ca.norm_2(x2))
    return -signal * xi**2 / (ca.norm_2(signal) * xi + gains.eps)


def weight_rates(signal, x_nn, w, v, sigma, sigma_p, gains: AdaptiveGains):
    """d/dt of (W, V), Eqs. 69-70 (transpose restored), flattened like the weights."""
    w_dot = -gains.gamma_w * ((sigma - sigma_p @ (v.T @ x_nn)) @ signal.T + gains.kappa * w)
    v_dot = -gains.gamma_v * (x_nn @ (sigma_p.T @ w @ signal).T + gains.kappa * v)
    return ca.vertcat(ca.vec(w_dot), ca.vec(v_dot))


def adaptive_law(terms, weights, gains: AdaptiveGains, k2: float, u_prev=None):
    """(u [de, da, dr] before saturation, weight rates, ||Zhat||_F, NN output in rad/s^2).

    ``terms`` are the backstepping terms with the modeled moments (A-hat, ghat2)."""
    sp = terms.split
    w, v = unpack(weights, gains)
    x0 = ca.vertcat(terms.x1, terms.x2)
    if gains.inputs == "states+u":
        x0 = ca.vertcat(x0, u_prev)
    x_nn = ca.vertcat(1.0, x0)
    nu_nn, sigma, sigma_p = network(w, v, x_nn)
    nu_c = -k2 * terms.z2 - (sp.g1.T + sp.g1a.T) @ terms.z1 - terms.a
    if gains.form == "R1":
        signal = terms.z2
        rob = robust_term(signal, terms.x1, terms.x2, w, v, gains)
        u = solve3(sp.g2, nu_c + nu_nn + rob)
        nn_accel = nu_nn
    else:
        signal = sp.g2.T @ terms.z2 if gains.form == "R2" else terms.z2
        rob = robust_term(signal, terms.x1, terms.x2, w, v, gains)
        u = solve3(sp.g2, nu_c) + nu_nn + rob
        nn_accel = sp.g2 @ nu_nn
    rates = weight_rates(signal, x_nn, w, v, sigma, sigma_p, gains)
    zhat = ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v))
    return u, rates, zhat, nn_accel
