"""Constrained adaptive command-filtered backstepping: command-filtered backstepping whose
moment-model error is learned online (in the spirit of Sonneveldt, Chu and Mulder, "Nonlinear
flight control design using constrained adaptive backstepping", JGCD 30(2), 2007, on the
command filters of Farrell, Polycarpou, Sharma and Dong, IEEE TAC 54(6), 2009).

Design. The two backstepping steps, the magnitude- and rate-limited filters and the compensating
signals xi are exactly those of ``flightctl.control.command_filtered`` (its docstring). What is
added is an estimate of the controller's angular-acceleration error

    Delta2(x, u_s) = (fhat2 + fhat2a x2 + ghat2 u_s) - (f2 + f2a x2 + g2 u_s)  (model - truth)

at the surfaces u_s that act (the actuators' positions when the loop has actuators)

by the single-hidden-layer network of the adaptive controller (``flightctl.control.neural``,
Eqs. 46-47), nu_ad = What^T sigma(Vhat^T x_nn), plus its robust term v (Eqs. 60-61), both in
angular-acceleration units inside the surface demand (as in R1, docs/theory/theorem2.md):

    u0 = ghat2^-1 (-K2 z2 - fhat2 - fhat2a x2 + x2c_dot - ghat1^T v1 + nu_ad + v)

u0 still passes through the surface filter, so the commanded surfaces respect the position and
rate limits by construction, whatever the network outputs. The weights are trained by the
compensated error v2 = z2 - xi2, not by z2 (laws 69-70 with z2 replaced by v2):

    What' = -gamma_w [ (sigma - sigma' Vhat^T x_nn) v2^T + kappa What ]
    Vhat' = -gamma_v [ x_nn (sigma'^T What v2)^T + kappa Vhat ]

z2 = x2 - x2c also holds what the surface filter and the actuators cause (the surfaces lagging
u0, or cut by a position or rate limit); xi2 is driven by exactly that, ghat2 (u_s - u0) with
the measured surfaces (``xi2_surfaces = "measured"``, the default), so v2 keeps only the part
the model error causes: the network learns neither the limits nor the actuators' lag. Trained
by z2 it fights the limits (its own large output is cut by the limits, which grows z2, which
trains it further; the tests show that loop being lost on the paper's manoeuvre); with xi2
driven by the surface filter's output (``xi2_surfaces = "filter"``, the earlier form) v2 holds
the actuators' lag ghat2 (u_s - u), which the network then learns as if it were model error.

The network's inputs default to "states+surfaces": the attitude, rates and the surfaces'
measured positions, so that the control-derivative part of Table 1's error, (ghat2 - g2) u_s,
is a function of the input and the ideal weights of (ii) below exist. Flown on the paper's
manoeuvre, "states", "states+u" and "states+surfaces" track alike to 0.01 deg (the network's
weights on the deflections stay small under the sigma-modification).

Stability (what is proven, in our words). Assume (i) the force model is exact and h1 u and V'
are neglected (as in Theorems 1 and 2), (ii) on a compact set of x_nn there are ideal weights
(W, V), |diag(W, V)|_F <= Z_M, with Delta2 = W^T sigma(V^T x_nn) + eps_nn, |eps_nn| <= eps_N
(with control-derivative errors Delta2 depends on u_s: the "states+surfaces" inputs hold it;
with "states" that part is counted in eps_nn), (iii) u_s is the surfaces' true position (no
sensor error). Then along the closed loop, for any filter states, whether or not a limit is
active and however the actuators lag,

    v1' = -K1 v1 + ghat1 v2,   v2' = -K2 v2 - ghat1^T v1 + nu_ad + v - Delta2,

and with V = |v1|^2/2 + |v2|^2/2 + tr(Wt^T Wt)/(2 gamma_w) + tr(Vt^T Vt)/(2 gamma_v),
Wt = W - What, Vt = V - Vhat,

    V' = -K1 |v1|^2 - K2 |v2|^2 + v2^T (w + v) + kappa tr(Wt^T What) + kappa tr(Vt^T Vhat)

exactly, w being the network's approximation residual of Eq. 51 (Theorem 2's z1^T g1a x2d term
does not appear: ghat1 includes g1a). The bounds of Lemmas 2-3 (docs/theory/derivations.md, the
network; with k_v >= max(C3, C4)) then give, as in Theorem 2, that v1, v2 and the weight errors
are uniformly ultimately bounded while x_nn stays in the compact set of (ii) (k2 kappa > 4
C2^2); the residual set shrinks with larger gamma and smaller eps, not with K1, K2 alone. Not
proven: a bound on the true errors z = v + xi while a limit is active. xi is the output of a
stable linear cascade (-K1, -K2) driven by the filters' and the actuators' lag and the limits,
so once the limits release it decays to the small residual their finite bandwidth leaves; while
a surface saturates xi (hence z) may grow. The guarantee is that neither the tracking law (on v)
nor the adaptation is corrupted meanwhile.

With ``network = False`` (and no robust term) the law is plain command-filtered backstepping.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.control.base import ControlContext
from flightctl.control.command_filtered import CommandFilteredBackstepping, CommandFilteredGains
from flightctl.control.neural import (
    Adaptive,
    AdaptiveGains,
    NetworkInputs,
    lyapunov_v2_weights,
    network,
    network_input,
    robust_term,
    unpack,
    weight_rates,
)

CFB_STATES = CommandFilteredBackstepping().state_size()
"""the command-filtered backstepping part of the internal state (filters and xi); the network
weights follow"""


@dataclass(frozen=True)
class CommandFilteredAdaptiveGains(AdaptiveGains, CommandFilteredGains):
    """Gains of both parents: K1, K2 and the filters' (command-filtered backstepping), and the
    network's adaptation gains, sigma-modification and robust term (Theorem 2's, paper values)."""


@dataclass(frozen=True)
class CommandFilteredAdaptive(CommandFilteredBackstepping):
    """Command-filtered backstepping plus a network trained by the compensated error v2."""

    name = "command-filtered-adaptive"
    description = (
        "constrained adaptive command-filtered backstepping: network trained by compensated "
        "errors (Sonneveldt et al. 2007)"
    )
    diagnostic_names = ("lyapunov_compensated", "xi_norm", "lyapunov_weights", "weight_norm")
    """V = lyapunov_compensated + lyapunov_weights, the ideal weights taken as zero (the only
    computable choice, as for the adaptive controller's lyapunov_v2)"""
    adapts = True
    saturation_protection = (
        "command-filter compensation: trained by the compensated error v2 (Farrell et al. 2009)"
    )
    bandwidth_gains = CommandFilteredBackstepping.bandwidth_gains
    family_doc = (
        "command-filtered backstepping's family; the network's gains keep theirs (as the "
        "adaptive controller's)"
    )

    gains: CommandFilteredAdaptiveGains = field(default_factory=CommandFilteredAdaptiveGains)
    inputs: NetworkInputs = NetworkInputs.STATES_SURFACES
    """the network's inputs (states and the surfaces' positions by default; states; or states
    and the previous surface command)"""
    hidden: int = 10
    """N2: hidden units"""
    seed: int = 0
    """seed of the initial hidden-layer weights V(0) ~ U(-init_range, init_range)"""
    init_range: float = 0.1
    """half-width of the uniform initial V(0)"""
    network: bool = True
    """False: no network output and no adaptation"""
    robust_term: bool = True
    """False: v = 0 (Eqs. 60-61 switched off)"""
    adapt_v: bool = True
    """False: the hidden layer V-hat frozen at V(0)"""
    sigma_modification: bool = True
    """False: kappa = 0 in the weight laws"""

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "inputs", NetworkInputs.parse(self.inputs, "network inputs"))
        self._net()  # checks hidden and init_range with the adaptive controller's messages

    def _net(self) -> Adaptive:
        """The adaptive controller with this network: its shapes and initial weights."""
        return Adaptive(
            inputs=self.inputs, hidden=self.hidden, seed=self.seed, init_range=self.init_range
        )

    def state_size(self) -> int:
        return CFB_STATES + self._net().state_size()

    def initial_state(self, x0=None, u0=None) -> np.ndarray:
        """The filters and xi as command-filtered backstepping starts them, then W = 0 and
        V ~ U(-r, r) from ``seed`` as the adaptive controller starts them."""
        filters = super().initial_state(x0, u0)
        return np.concatenate([filters, self._net().initial_state()])

    def adaptation(self, ctx: ControlContext, state, gains, x1, x2, v2):
        weights = state[CFB_STATES:]
        w, v = unpack(weights, self._net().shapes)
        x_nn = network_input(self.inputs, x1, x2, ctx.u_prev, ctx.surfaces)
        nu_nn, sigma, sigma_p = network(w, v, x_nn)
        if self.network:
            kappa = None if self.sigma_modification else 0.0
            rates = weight_rates(
                v2, x_nn, w, v, sigma, sigma_p, gains, kappa=kappa, adapt_v=self.adapt_v
            )
        else:
            nu_nn, rates = ca.SX.zeros(3), ca.SX.zeros(weights.numel())
        rob = robust_term(v2, x1, x2, w, v, gains) if self.robust_term else ca.SX.zeros(3)
        diag = {
            "lyapunov_weights": lyapunov_v2_weights(w, v, gains),
            "weight_norm": ca.sqrt(ca.sumsqr(w) + ca.sumsqr(v)),
        }
        return nu_nn + rob, rates, diag
