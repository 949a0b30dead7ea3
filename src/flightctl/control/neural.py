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

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.control.backstepping import lyapunov_v1, pseudo_control, terms_of
from flightctl.control.base import ControlContext, Controller, ControlOutput
from flightctl.control.gains import GainSet, gain
from flightctl.control.linalg import solve3
from flightctl.options import Option


class AdaptiveForm(Option):
    """Which consistent (or the printed) version of Theorem 2 (module docstring)."""

    R1 = "R1"
    R2 = "R2"
    LITERAL = "literal"


class NetworkInputs(Option):
    """The network's input vector x0 (theory note Sec. 4)."""

    STATES = "states"
    """x0 = [alpha, beta, phi, p, q, r] (N1 = 6)"""
    STATES_U = "states+u"
    """x0 = [alpha, beta, phi, p, q, r, de, da, dr] with the previous deflections (N1 = 9)"""


@dataclass(frozen=True)
class AdaptiveGains(GainSet):
    """Numeric design parameters of Theorem 2 (the paper's values by default)."""

    k1: float = gain(3.0, "1/s", "outer (x1) error gain")
    """outer (x1) error gain [1/s]"""
    k2: float = gain(8.0, "1/s", "inner (x2) error gain")
    """inner (x2) error gain [1/s]"""
    kappa: float = gain(0.2, "-", "sigma-modification gain")
    """sigma-modification gain [-]"""
    k_v: float = gain(0.153, "-", "robust-term gain of Eq. 61")
    """robust-term gain k_v of Eq. 61"""
    eps: float = gain(0.001, "rad/s^2", "epsilon of Eq. 60")
    """epsilon of Eq. 60"""
    z_m: float = gain(0.6142, "-", "bound on the ideal weights (Frobenius norm)")
    """Z_M: bound on the ideal weights (Frobenius norm)"""
    gamma_w: float = gain(30.0, "-", "adaptation gain of W")
    """adaptation gain of W"""
    gamma_v: float = gain(30.0, "-", "adaptation gain of V")
    """adaptation gain of V"""


def weight_shapes(hidden: int, n_inputs: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """(shape of W, shape of V) for N2 = ``hidden`` units and N1 = ``n_inputs`` inputs."""
    return (hidden + 1, 3), (n_inputs + 1, hidden)


def unpack(weights, shapes):
    """(W, V) as matrices from the flat weight vector (column-major, as CasADi reshapes)."""
    (wr, wc), (vr, vc) = shapes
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


def robust_term(signal, x1, x2, w, v, gains):
    """v of Eqs. 60-61 acting against ``signal`` (z2 in R1/literal, s in R2)."""
    zhat = ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v))
    xi = gains.k_v * (gains.z_m + zhat) * (ca.norm_2(x1) + ca.norm_2(x2))
    return -signal * xi**2 / (ca.norm_2(signal) * xi + gains.eps)


def weight_rates(
    signal, x_nn, w, v, sigma, sigma_p, gains, scale=1.0, kappa=None, adapt_v: bool = True
):
    """d/dt of (W, V), Eqs. 69-70 (transpose restored), flattened like the weights; times
    ``scale`` (the control period gives the forward-Euler step with one product per weight).
    ``kappa`` overrides the gains' (0: no sigma-modification); ``adapt_v=False`` freezes V."""
    kappa = gains.kappa if kappa is None else kappa
    w_dot = -(scale * gains.gamma_w) * ((sigma - sigma_p @ (v.T @ x_nn)) @ signal.T + kappa * w)
    if adapt_v:
        v_dot = -(scale * gains.gamma_v) * (x_nn @ (sigma_p.T @ w @ signal).T + kappa * v)
    else:
        v_dot = ca.SX.zeros(v.shape)
    return ca.vertcat(ca.vec(w_dot), ca.vec(v_dot))


@dataclass(frozen=True)
class Adaptive(Controller):
    """Theorem 2: backstepping plus a neural network, robust term and adaptive laws."""

    name = "adaptive"
    description = "neural-network adaptive backstepping of Theorem 2 (R1 form by default)"
    diagnostic_names = ("lyapunov_v1", "lyapunov_v2", "weight_norm")

    gains: AdaptiveGains = field(default_factory=AdaptiveGains)
    form: AdaptiveForm = AdaptiveForm.R1
    """R1 (default), R2 or the literal printed laws (see the module docstring)"""
    inputs: NetworkInputs = NetworkInputs.STATES
    """the network's inputs"""
    hidden: int = 10
    """N2: hidden units"""
    seed: int = 0
    """seed of the initial hidden-layer weights V(0) ~ U(-init_range, init_range)"""
    init_range: float = 0.1
    """half-width of the uniform initial V(0)"""
    include_vdot_term: bool = False
    """add -(dx2d/dV) V_dot to A-hat (the paper neglects it, Assumption 2)"""
    # Ablations (issue: what each part of Theorem 2 contributes); all on is the paper's law.
    network: bool = True
    """False: no network output and no adaptation (the weights stay at W(0), V(0))"""
    robust_term: bool = True
    """False: v = 0 (Eqs. 60-61 switched off)"""
    adapt_v: bool = True
    """False: the hidden layer V-hat frozen at V(0) (only W-hat adapts)"""
    sigma_modification: bool = True
    """False: kappa = 0 in the adaptive laws (69)-(70)"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "form", AdaptiveForm.parse(self.form, "adaptive form"))
        object.__setattr__(self, "inputs", NetworkInputs.parse(self.inputs, "network inputs"))
        if isinstance(self.hidden, bool) or int(self.hidden) != self.hidden or self.hidden < 1:
            raise ValueError(f"hidden = {self.hidden}: the network needs at least one hidden unit")
        if not (np.isfinite(self.init_range) and self.init_range >= 0):
            raise ValueError(f"init_range = {self.init_range} must be a non-negative number")

    @property
    def n_inputs(self) -> int:
        """N1"""
        return 6 if self.inputs is NetworkInputs.STATES else 9

    @property
    def shapes(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """(shape of W, shape of V)"""
        return weight_shapes(self.hidden, self.n_inputs)

    def state_size(self) -> int:
        (wr, wc), (vr, vc) = self.shapes
        return wr * wc + vr * vc

    def initial_state(self) -> np.ndarray:
        """Flattened [vec(W); vec(V)] at t = 0: W = 0, V ~ U(-r, r) from ``seed``.

        V(0) = 0 would give every hidden unit the same update forever (symmetry)."""
        (wr, wc), (vr, vc) = self.shapes
        rng = np.random.default_rng(self.seed)
        v0 = rng.uniform(-self.init_range, self.init_range, size=(vr, vc))
        return np.concatenate([np.zeros(wr * wc), v0.ravel(order="F")])

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        terms = terms_of(ctx, gains.k1, self.include_vdot_term)
        u, rates, zhat, _ = adaptive_law(self, terms, state, gains, ctx.u_prev, ctx.period_s)
        w, v = unpack(state, self.shapes)
        v1 = lyapunov_v1(terms)
        return ControlOutput(
            u=u,
            state_rate=rates[0],
            state_step=rates[1],
            diagnostics={
                "lyapunov_v1": v1,
                "lyapunov_v2": v1 + lyapunov_v2_weights(w, v, gains),
                "weight_norm": zhat,
            },
        )


def lyapunov_v2_weights(w, v, gains):
    """The weight part of V2 (Eq. 71), tr(Wt^T Wt)/(2 gamma_w) + tr(Vt^T Vt)/(2 gamma_v), with the
    unknown ideal weights taken as zero (Wt = -W-hat): the only computable choice; the residual
    set D2 is then checked with |Z-tilde| bounded by |Z-hat| +- Z_M (flightctl.metrics.lyapunov)."""
    return ca.sumsqr(w) / (2 * gains.gamma_w) + ca.sumsqr(v) / (2 * gains.gamma_v)


def adaptive_law(
    ctrl: Adaptive, terms, weights, gains: AdaptiveGains, u_prev=None, period_s: float | None = None
):
    """(u [de, da, dr] before saturation, weight rates, ||Zhat||_F, NN output in rad/s^2).

    ``terms`` are the backstepping terms with the modeled moments (A-hat, ghat2). With
    ``period_s`` the weight rates are the pair (rates, forward-Euler step over the period)."""
    sp = terms.split
    w, v = unpack(weights, ctrl.shapes)
    x0 = ca.vertcat(terms.x1, terms.x2)
    if ctrl.inputs is NetworkInputs.STATES_U:
        x0 = ca.vertcat(x0, u_prev)
    x_nn = ca.vertcat(1.0, x0)
    nu_nn, sigma, sigma_p = network(w, v, x_nn)
    if not ctrl.network:
        nu_nn = ca.SX.zeros(3)
    nu_c = pseudo_control(terms, gains.k2)
    if ctrl.form is AdaptiveForm.R1:
        signal = terms.z2
    elif ctrl.form is AdaptiveForm.R2:
        signal = sp.g2.T @ terms.z2
    else:
        signal = terms.z2
    rob = robust_term(signal, terms.x1, terms.x2, w, v, gains)
    if not ctrl.robust_term:
        rob = ca.SX.zeros(3)
    if ctrl.form is AdaptiveForm.R1:
        u = solve3(sp.g2, nu_c + nu_nn + rob)
        nn_accel = nu_nn
    else:
        u = solve3(sp.g2, nu_c) + nu_nn + rob
        nn_accel = sp.g2 @ nu_nn
    kappa = None if ctrl.sigma_modification else 0.0

    def rates_for(scale):
        if not ctrl.network:
            return ca.SX.zeros(weights.numel())
        return weight_rates(
            signal, x_nn, w, v, sigma, sigma_p, gains, scale, kappa=kappa, adapt_v=ctrl.adapt_v
        )

    rates = rates_for(1.0)
    if period_s is not None:
        rates = (rates, rates_for(period_s))
    zhat = ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v))
    return u, rates, zhat, nn_accel
