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

Saturation protection (``protection = "hedged"``; the paper's law has none and stays the
default). Trained by z2, the network learns everything z2 holds, the surfaces' saturation and
lag included: a saturated surface leaves z2 large, the weights grow to push harder, the surface
cannot respond, and they grow on (in bank reversals at 350 ft/s with actuators, |W-hat| jumps
from 0.49 to 56-79 at the first saturation). Pseudo-control hedging (Johnson and Calise, JGCD
26(6), 2003) moves the reference by the pseudo-control the surfaces did not deliver, so that the
error the network is trained by does not see it; written in the error coordinates of Theorem 2,
as the compensating signals of command-filtered backstepping (Farrell et al. 2009):

    xi1' = -k1 xi1 + (g1 + g1a) xi2
    xi2' = -k2 xi2 - (g1 + g1a)^T xi1 + ghat2 (u_s - u),     v1 = z1 - xi1,  v2 = z2 - xi2

with u the law's command and u_s the surfaces that act (the actuators' measured positions, or
without actuators the command clipped at the position limits). The weights and the robust term
use v2 where the paper's law uses z2 (R2: s = ghat2^T v2); the tracking law itself is
unchanged. Along the truth, with Delta2 taken at u_s,

    v1' = -k1 v1 + (g1 + g1a) v2 + g1a x2d,   v2' = -k2 v2 - (g1 + g1a)^T v1 + nu_ad + v - Delta2

(R1), which is Theorem 2's closed loop with z replaced by v: its proof carries over word for
word, whatever the surfaces do. xi is a stable linear system (the coupling is skew) driven only
by the undelivered acceleration, zero while the surfaces follow the command; so the hedged law
is the paper's law exactly when nothing saturates and there are no actuators.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.control.backstepping import lyapunov_v1, pseudo_control, terms_of
from flightctl.control.base import ControlContext, Controller, ControlOutput
from flightctl.control.gains import GainSet, gain
from flightctl.control.linalg import solve3
from flightctl.model.actuators import surface_limits_rad
from flightctl.options import Option


class AdaptiveForm(Option):
    """Which consistent (or the printed) version of Theorem 2 (module docstring)."""

    R1 = "R1"
    R2 = "R2"
    LITERAL = "literal"


class NetworkInputs(Option):
    """The network's input vector x0 (docs/theory/derivations.md, the network)."""

    STATES = "states"
    """x0 = [alpha, beta, phi, p, q, r] (N1 = 6)"""
    STATES_U = "states+u"
    """x0 = [alpha, beta, phi, p, q, r, de, da, dr] with the previous command (N1 = 9)"""
    STATES_SURFACES = "states+surfaces"
    """x0 = [alpha, beta, phi, p, q, r, de, da, dr] with the surfaces' measured positions (the
    deflections that act, so that a control-derivative error (ghat2 - g2) u_s is a function of
    the input; N1 = 9; without actuators they are the previous command)"""


def network_input(inputs: NetworkInputs, x1, x2, u_prev, surfaces):
    """x_nn = [1; x0] for the network's ``inputs`` (``u_prev``: the previous command,
    ``surfaces``: the surfaces' measured positions)."""
    extra = {
        NetworkInputs.STATES: [],
        NetworkInputs.STATES_U: [u_prev],
        NetworkInputs.STATES_SURFACES: [surfaces],
    }[inputs]
    return ca.vertcat(1.0, x1, x2, *extra)


class SaturationProtection(Option):
    """How the adaptation is kept from learning the surfaces' saturation and lag."""

    NONE = "none"
    """the paper's law: trained by z2, whatever the surfaces do (the default)"""
    HEDGED = "hedged"
    """pseudo-control hedging written as compensating signals: trained by v2 = z2 - xi2, with
    xi driven by the angular acceleration the surfaces did not deliver (module docstring)"""


class WeightUpdate(Option):
    """How sampled-data control advances the weights over one control period."""

    EULER = "euler"
    """forward Euler of Eqs. 69-70, the command made with the weights before the step (the
    default, as in docs/theory/derivations.md, the network). The network's output then lags
    its update by a sample: the adaptation loop is stable only while h |eig(B K S^T)| < k2
    (``flightctl.metrics.adaptation``), which R2 at 5 ms breaks"""
    SYMPLECTIC = "symplectic"
    """forward Euler, the command made with the advanced weights (stable while the loop's
    omega h < 2)"""
    IMPLICIT = "implicit"
    """as symplectic, with the step implicit in the tuning signal: it uses the signal the
    step itself will produce, predicted with the controller's model
    (``implicit_weight_step``)"""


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
    """(W, V) as matrices from the flat weight vector (column-major, as CasADi reshapes); any
    states after the weights are ignored."""
    (wr, wc), (vr, vc) = shapes
    w = ca.reshape(weights[: wr * wc], wr, wc)
    v = ca.reshape(weights[wr * wc : wr * wc + vr * vc], vr, vc)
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


def _root(sq):
    """sqrt(sq) for sq >= 0, whose derivative at sq = 0 is 0 where sqrt's is 0/0 = NaN (with
    sqrt, d cost / d z0 of a trimmed start was NaN in the adaptive run's adjoint and forward
    mode). A norm at zero has no derivative. The signal's norm enters the robust term times
    the signal, so the term has one there; the rates' norm in xi does not where the signal is
    not zero (the adaptive law's z2 at a trimmed start): there the 0 taken is the mean of each
    rate's two one-sided derivatives (a kink of the law, docs/reference/limitations.md)."""
    pos = sq > 0
    return ca.if_else(pos, ca.sqrt(ca.if_else(pos, sq, 1.0)), 0.0)


def robust_term(signal, x1, x2, w, v, gains):
    """v of Eqs. 60-61 acting against ``signal`` (z2 in R1/literal, s in R2)."""
    zhat = _root(ca.sumsqr(w) + ca.sumsqr(v))
    xi = gains.k_v * (gains.z_m + zhat) * (_root(ca.sumsqr(x1)) + _root(ca.sumsqr(x2)))
    return -signal * xi**2 / (_root(ca.sumsqr(signal)) * xi + gains.eps)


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
    adapts = True
    saturation_protection = 'pseudo-control hedging, as an option (protection = "hedged")'
    bandwidth_gains = ("k1", "k2")
    family_doc = (
        "the backstepping part's error rates, as backstepping's; the adaptation gains, the "
        "sigma-modification and the robust term keep theirs (they are not bandwidths of the "
        "error dynamics: scaling them would change what the network learns, not how fast errors "
        "decay)"
    )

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
    update: WeightUpdate = WeightUpdate.EULER
    """sampled-data control: how the weights advance over a control period"""
    protection: SaturationProtection = SaturationProtection.NONE
    """saturation protection of the adaptation: none (the paper's law) or pseudo-control
    hedging (module docstring)"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "form", AdaptiveForm.parse(self.form, "adaptive form"))
        object.__setattr__(
            self, "protection", SaturationProtection.parse(self.protection, "protection")
        )
        object.__setattr__(self, "inputs", NetworkInputs.parse(self.inputs, "network inputs"))
        object.__setattr__(self, "update", WeightUpdate.parse(self.update, "weight update"))
        if isinstance(self.hidden, bool) or int(self.hidden) != self.hidden or self.hidden < 1:
            raise ValueError(f"hidden = {self.hidden}: the network needs at least one hidden unit")
        if not (np.isfinite(self.init_range) and self.init_range >= 0):
            raise ValueError(f"init_range = {self.init_range} must be a non-negative number")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            # NumPy's own message ("expected non-negative integer") would name no option
            raise ValueError(f"seed = {self.seed} must be a whole number >= 0")

    @property
    def n_inputs(self) -> int:
        """N1"""
        return 6 if self.inputs is NetworkInputs.STATES else 9

    @property
    def shapes(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """(shape of W, shape of V)"""
        return weight_shapes(self.hidden, self.n_inputs)

    @property
    def n_weights(self) -> int:
        """entries of W and V (the state's first part; the hedge's xi1, xi2 follow)"""
        (wr, wc), (vr, vc) = self.shapes
        return wr * wc + vr * vc

    @property
    def hedged(self) -> bool:
        return self.protection is SaturationProtection.HEDGED

    def protects_adaptation(self) -> bool:
        return self.hedged

    def state_size(self) -> int:
        return self.n_weights + (6 if self.hedged else 0)

    def initial_state(self, x0=None, u0=None) -> np.ndarray:
        """Flattened [vec(W); vec(V)] at t = 0: W = 0, V ~ U(-r, r) from ``seed`` (then
        xi1 = xi2 = 0 when hedged).

        V(0) = 0 would give every hidden unit the same update forever (symmetry)."""
        (wr, wc), (vr, vc) = self.shapes
        rng = np.random.default_rng(self.seed)
        v0 = rng.uniform(-self.init_range, self.init_range, size=(vr, vc))
        return np.concatenate(
            [np.zeros(wr * wc), v0.ravel(order="F"), np.zeros(self.state_size() - self.n_weights)]
        )

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        terms = terms_of(ctx, gains.k1, self.include_vdot_term)
        weights = state[: self.n_weights]
        xi1 = xi2 = None
        if self.hedged:
            xi1, xi2 = state[self.n_weights : self.n_weights + 3], state[self.n_weights + 3 :]
        u, rates, zhat, _ = adaptive_law(
            self, terms, weights, gains, ctx.u_prev, ctx.period_s, ctx.surfaces, xi2
        )
        w, v = unpack(weights, self.shapes)
        v1 = lyapunov_v1(terms)
        lyap = v1
        rate, step = rates
        if self.hedged:
            xi_dot = hedge_rates(terms, xi1, xi2, u, ctx, gains.k1, gains.k2)
            rate = ca.vertcat(rate, xi_dot)
            step = ca.vertcat(step, ctx.period_s * xi_dot)
            lyap = 0.5 * (ca.sumsqr(terms.z1 - xi1) + ca.sumsqr(terms.z2 - xi2))
        return ControlOutput(
            u=u,
            state_rate=rate,
            state_step=step,
            diagnostics={
                "lyapunov_v1": v1,
                "lyapunov_v2": lyap + lyapunov_v2_weights(w, v, gains),
                "weight_norm": zhat,
            },
        )


def hedge_rates(terms, xi1, xi2, u, ctx: ControlContext, k1, k2):
    """(xi1', xi2') of the hedge: the nominal error dynamics of Theorem 1 driven by the
    angular acceleration the surfaces did not deliver, ghat2 (u_s - u), u_s the surfaces that
    act (the actuators' measured positions, or without actuators the command clipped at the
    position limits, as the loop clips it)."""
    sp = terms.split
    g1h = sp.g1 + sp.g1a
    if ctx.actuated:
        acting = ctx.surfaces
    else:
        lim = ca.DM(surface_limits_rad())
        acting = ca.fmin(ca.fmax(u, -lim), lim)
    xi1_dot = -k1 * xi1 + g1h @ xi2
    xi2_dot = -k2 * xi2 - g1h.T @ xi1 + sp.g2 @ (acting - u)
    return ca.vertcat(xi1_dot, xi2_dot)


def adaptation_gain(x_nn, w, v, sigma, sigma_p, gains, adapt_v: bool = True):
    """K of the adaptation loop: d(NN output)/dt = -K s - (leakage) for the laws (69)-(70) at
    frozen sigma; K = gamma_w (a^T sigma) I + gamma_v |x_nn|^2 W^T sigma' sigma'^T W, with
    a = sigma - sigma' V^T x_nn (3x3)."""
    a = sigma - sigma_p @ (v.T @ x_nn)
    k = gains.gamma_w * (a.T @ sigma) * ca.SX.eye(3)
    if adapt_v:
        m = sigma_p.T @ w
        k = k + gains.gamma_v * ca.sumsqr(x_nn) * (m.T @ m)
    return k


def implicit_weight_step(
    signal, x_nn, w, v, sigma, sigma_p, gains, period_s, s_map, b_map, kappa=None, adapt_v=True
):
    """The weights' change over one control period, implicit in the tuning signal.

    Over a period h the network output changes by dy and moves z2 by h B dy (B = I when the
    output is an angular acceleration, R1; the model's g2 when it is a deflection), so the
    signal s = S^T z2 becomes s + h S^T B dy. Using that new signal in (69)-(70) and solving the
    linear equation for dy, (I + h^2 K S^T B) dy = -h (K s + c), gives a step that cannot
    overshoot however fast the adaptation loop is (K from ``adaptation_gain``, c the leakage).
    ``s_map``/``b_map`` None mean the identity."""
    kappa = gains.kappa if kappa is None else kappa
    h = period_s
    k = adaptation_gain(x_nn, w, v, sigma, sigma_p, gains, adapt_v)
    leak = gains.gamma_w * (w.T @ sigma)
    if adapt_v:
        leak = leak + gains.gamma_v * (w.T @ sigma_p @ (v.T @ x_nn))
    leak = kappa * leak
    st = ca.SX.eye(3) if s_map is None else s_map.T
    b = ca.SX.eye(3) if b_map is None else b_map
    dy = solve3(ca.SX.eye(3) + h * h * (k @ st @ b), -h * (k @ signal + leak))
    s_next = signal + h * (st @ b @ dy)
    return weight_rates(s_next, x_nn, w, v, sigma, sigma_p, gains, h, kappa=kappa, adapt_v=adapt_v)


def lyapunov_v2_weights(w, v, gains):
    """The weight part of V2 (Eq. 71), tr(Wt^T Wt)/(2 gamma_w) + tr(Vt^T Vt)/(2 gamma_v), with the
    unknown ideal weights taken as zero (Wt = -W-hat): the only computable choice; the residual
    set D2 is then checked with |Z-tilde| bounded by |Z-hat| +- Z_M (flightctl.metrics.lyapunov)."""
    return ca.sumsqr(w) / (2 * gains.gamma_w) + ca.sumsqr(v) / (2 * gains.gamma_v)


def adaptive_law(
    ctrl: Adaptive,
    terms,
    weights,
    gains: AdaptiveGains,
    u_prev=None,
    period_s: float | None = None,
    surfaces=None,
    xi2=None,
):
    """(u [de, da, dr] before saturation, weight rates, ||Zhat||_F, NN output in rad/s^2).

    ``terms`` are the backstepping terms with the modeled moments (A-hat, ghat2); ``u_prev`` and
    ``surfaces`` the previous command and the surfaces' positions (network inputs); ``xi2`` the
    hedge's compensating signal (the tuning error is then v2 = z2 - xi2). With ``period_s``
    (sampled-data control) the weight rates are the pair (rates, the weights' change over the
    period, as ``ctrl.update`` says)."""
    sp = terms.split
    w, v = unpack(weights, ctrl.shapes)
    x_nn = network_input(ctrl.inputs, terms.x1, terms.x2, u_prev, surfaces)
    nu_nn, sigma, sigma_p = network(w, v, x_nn)
    error = terms.z2 if xi2 is None else terms.z2 - xi2
    if ctrl.form is AdaptiveForm.R2:
        signal = sp.g2.T @ error
    else:
        signal = error
    kappa = None if ctrl.sigma_modification else 0.0

    def rates_for(scale):
        if not ctrl.network:
            return ca.SX.zeros(weights.numel())
        return weight_rates(
            signal, x_nn, w, v, sigma, sigma_p, gains, scale, kappa=kappa, adapt_v=ctrl.adapt_v
        )

    rates = rates_for(1.0)
    w_cmd, v_cmd = w, v
    if period_s is not None:
        if ctrl.update is WeightUpdate.IMPLICIT and ctrl.network:
            # s = S^T z2 (S = ghat2 in R2) and the output's effect B on z2_dot (ghat2 when the
            # output is a deflection: R2 and the literal form).
            s_map = sp.g2 if ctrl.form is AdaptiveForm.R2 else None
            b_map = None if ctrl.form is AdaptiveForm.R1 else sp.g2
            step = implicit_weight_step(
                signal,
                x_nn,
                w,
                v,
                sigma,
                sigma_p,
                gains,
                period_s,
                s_map,
                b_map,
                kappa,
                ctrl.adapt_v,
            )
        else:
            step = rates_for(period_s)
        if ctrl.update is not WeightUpdate.EULER:
            # Advance the weights first and command with the advanced ones: the network's
            # output then acts in the period its update was made for (no sample of delay).
            w_cmd, v_cmd = unpack(weights + step, ctrl.shapes)
            nu_nn = network(w_cmd, v_cmd, x_nn)[0]
        rates = (rates, step)
    if not ctrl.network:
        nu_nn = ca.SX.zeros(3)
    rob = robust_term(signal, terms.x1, terms.x2, w_cmd, v_cmd, gains)
    if not ctrl.robust_term:
        rob = ca.SX.zeros(3)
    nu_c = pseudo_control(terms, gains.k2)
    if ctrl.form is AdaptiveForm.R1:
        u = solve3(sp.g2, nu_c + nu_nn + rob)
        nn_accel = nu_nn
    else:
        u = solve3(sp.g2, nu_c) + nu_nn + rob
        nn_accel = sp.g2 @ nu_nn
    zhat = ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v))
    return u, rates, zhat, nn_accel
