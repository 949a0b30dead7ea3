"""Constrained adaptive command-filtered backstepping (``command-filtered-adaptive``).

The expected values are computed here in NumPy, from the affine split alone, independently of
the law under test (whose expressions are only evaluated):

* the Lyapunov identity of its stability statement: along x1' = f1 + f1g + ghat1 x2 and the
  truth's x2' = f2 + f2a x2 + g2 u (the controller's model in error by Delta2), with any ideal
  weights (W, V),
  V' = -K1 |v1|^2 - K2 |v2|^2 + v2^T (w + v) + kappa tr(Wt^T What) + kappa tr(Vt^T Vhat)
  where w is the approximation residual of Eq. 51 and v the robust term;
* the weight rates are laws 69-70 with the compensated error v2 = z2 - xi2 as the signal;
* the surface demand u0 is ghat2^-1 of the CFB bracket plus the network output and v;
* the identity check rejects a law trained by z2 instead of v2, a flipped weight law and one
  without its v2 term.

The flights (the margin over plain CFB with the Table 1 error, the rate limits, the harsh
reversal, z2 against v2, the actuator lag not learned) are in ``test_cfb_adaptive_flown.py``:
this module compiles nothing, so it belongs to ``bench/mutation.py``'s fast set.

The identities hold pointwise, so they are checked at random states, filter states, xi and
weights around a trim, with large errors and a network far from its initial weights.
"""

from __future__ import annotations

from dataclasses import replace
from importlib.resources import files

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import MOMENT_COEFFICIENTS
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.control.command_filtered_adaptive import CommandFilteredAdaptive
from flightctl.control.neural import NetworkInputs
from flightctl.control.registry import describe, make
from flightctl.io import parse_toml
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import X
from flightctl.uncertainty.modeling_error import paper
from tests.control._symbolic import symbolic_context

NAME = "command-filtered-adaptive"
I1 = [X.ALPHA, X.BETA, X.PHI]
I2 = [X.P, X.Q, X.R]
N_POINTS = 20
RTOL = 1e-9
"""an identity holds when its residual is below RTOL times its largest term"""
N_CFB = 21
"""filters (12), xi1, xi2 and the actuators' part of xi2 (9) precede the weights in the state
(the module's layout)"""
HIDDEN = 4

GAINS = {"k1": 2.5, "k2": 7.0, "omega_x2": 35.0, "zeta_x2": 0.8, "omega_u": 55.0, "zeta_u": 0.7,
         "kappa": 0.3, "k_v": 0.2, "eps": 0.01, "z_m": 0.5, "gamma_w": 20.0, "gamma_v": 45.0}  # fmt: skip
"""gains away from the defaults, gamma_w != gamma_v (a swap shows)"""


@pytest.fixture(scope="module")
def plant() -> F16:
    return F16(params=f16_params(inertia_constants="exact"))


@pytest.fixture(scope="module")
def trimmed(plant):
    res = trim(plant, TrimCondition(500.0, 10000.0))
    assert res.converged
    return np.asarray(res.state, float), np.asarray(res.input, float)[1:]


def _ctrl(**options):
    return make(NAME, gains=GAINS, hidden=HIDDEN, **options)


def _n_inputs(ctrl):
    return 6 if ctrl.inputs.value == "states" else 9


def law_function(ctrl, plant, actuated=True):
    """(x, state, ref[9], model factors[13], truth factors[13], surfaces[3], u_prev[3]) -> u,
    state rate, diagnostics, and the split terms of the model and of the truth."""
    syms, ctx = symbolic_context(ctrl, plant, actuated)
    x, st, ref, fac = syms.x, syms.state, syms.ref, syms.factors
    tru = ca.SX.sym("tru", len(MOMENT_COEFFICIENTS))
    out = ctrl.law(ctx, st, ctrl.gains)
    model = split_terms(plant, x, plant.thrust(x), fac)
    truth = split_terms(plant, x, plant.thrust(x), tru)
    terms = [model.f1, model.f1g, model.g1 + model.g1a, model.f2, model.f2a, model.g2]
    terms += [truth.f1, truth.f1g, truth.g1 + truth.g1a, truth.f2, truth.f2a, truth.g2]
    diag = [out.diagnostics[n] for n in ctrl.diagnostic_names]
    args = [x, st, ref, fac, tru, syms.surfaces, syms.u_prev]
    return ca.Function("law", args, [out.u, out.state_rate, *diag, *terms])


def _points(trimmed, ctrl, seed):
    """Random (x, controller state, ref, surfaces, u_prev, ideal W, ideal V) around the trim
    (the surfaces away from the previous command: an actuator's lag)."""
    x_trim = trimmed[0]
    rng = np.random.default_rng(seed)
    n1 = _n_inputs(ctrl)
    wshape, vshape = (HIDDEN + 1, 3), (n1 + 1, HIDDEN)
    for _ in range(N_POINTS):
        x = x_trim.copy()
        x[I1] += rng.normal(0.0, np.radians([4.0, 2.0, 30.0]))
        x[I2] += rng.normal(0.0, 0.3, 3)
        st = np.concatenate(
            [rng.normal(0.0, 0.2, N_CFB), rng.normal(0.0, 0.7, ctrl.state_size() - N_CFB)]
        )
        ref = np.concatenate(
            [x_trim[I1] + rng.normal(0.0, 0.2, 3), rng.normal(0.0, 0.5, 3), rng.normal(0, 2, 3)]
        )
        surf = rng.normal(0.0, np.radians(8.0), 3)
        up = surf + rng.normal(0.0, np.radians(3.0), 3)
        yield x, st, ref, surf, up, rng.normal(0.0, 0.5, wshape), rng.normal(0.0, 0.5, vshape)


def _num(fn, *args):
    return [np.asarray(o, float) for o in fn(*args)]


def _weights(st, n1):
    """(W-hat, V-hat) from the flat state, column-major (the adaptive controller's layout)."""
    nw = (HIDDEN + 1) * 3
    w = st[N_CFB : N_CFB + nw].reshape((HIDDEN + 1, 3), order="F")
    v = st[N_CFB + nw :].reshape((n1 + 1, HIDDEN), order="F")
    return w, v


def _net(w, v, x_nn):
    """Eqs. 46-47 in NumPy: output, sigma (with its bias 1) and sigma'."""
    s = 1.0 / (1.0 + np.exp(-(v.T @ x_nn)))
    sigma = np.r_[1.0, s]
    sigma_p = np.vstack([np.zeros((1, s.size)), np.diag(s * (1.0 - s))])
    return w.T @ sigma, sigma, sigma_p


def _robust(signal, x1, x2, w, v, g):
    """Eqs. 60-61."""
    xi = (
        g.k_v
        * (g.z_m + np.sqrt(np.sum(w**2) + np.sum(v**2)))
        * (np.linalg.norm(x1) + np.linalg.norm(x2))
    )
    return -signal * xi**2 / (np.linalg.norm(signal) * xi + g.eps)


def _sat(v, lim):
    return np.minimum(np.maximum(v, -lim), lim)


class _Point:
    """One evaluation of the law with everything the expected sides need, in NumPy."""

    def __init__(self, ctrl, fn, point, model_factors, truth_factors, actuated=True):
        x, st, ref, surf, up, self.w_ideal, self.v_ideal = point
        g = ctrl.gains
        out = _num(fn, x, st, ref, model_factors, truth_factors, surf, up)
        nd = len(ctrl.diagnostic_names)
        self.u, self.rate = out[0].ravel(), out[1].ravel()
        self.diag = dict(zip(ctrl.diagnostic_names, (d.item() for d in out[2 : 2 + nd])))
        model, truth = out[2 + nd : 8 + nd], out[8 + nd :]
        f1, f1g, self.g1h, f2m, f2am, self.g2m = model
        f1, f1g, f2m = f1.ravel(), f1g.ravel(), f2m.ravel()
        f2t, f2at, g2t = truth[3].ravel(), truth[4], truth[5]
        # the force model is exact: truth and model share step 1
        np.testing.assert_array_equal(truth[2], self.g1h)
        self.x1, self.x2 = x[I1], x[I2]
        self.q1x, self.q2x, self.q1u, self.q2u = st[0:3], st[3:6], st[6:9], st[9:12]
        self.xi1, self.xi2, self.xi2_act = st[12:15], st[15:18], st[18:21]
        z1 = self.x1 - ref[0:3]
        self.v1 = z1 - self.xi1
        self.z2 = self.x2 - self.q1x
        self.v2 = self.z2 - self.xi2
        n1 = _n_inputs(ctrl)
        self.w, self.v = _weights(st, n1)
        extra = {"states": [], "states+u": [up], "states+surfaces": [surf]}[ctrl.inputs.value]
        x0 = np.concatenate([self.x1, self.x2, *extra])
        self.x_nn = np.r_[1.0, x0]
        self.nu, self.sigma, self.sigma_p = _net(self.w, self.v, self.x_nn)
        self.rob = _robust(self.v2, self.x1, self.x2, self.w, self.v, g)
        self.alpha1 = np.linalg.solve(self.g1h, -g.k1 * z1 - f1 - f1g + ref[3:6])
        self.bracket = -g.k2 * self.z2 - f2m - f2am @ self.x2 + self.q2x - self.g1h.T @ self.v1
        # the model-minus-truth angular acceleration at the surfaces that act: the actuators'
        # positions, or without actuators the command (the surface filter's output)
        self.surfaces = surf if actuated else self.q1u
        u = self.surfaces
        self.delta2 = (f2m + f2am @ self.x2 + self.g2m @ u) - (f2t + f2at @ self.x2 + g2t @ u)
        self.x1_dot = f1 + f1g + self.g1h @ self.x2
        self.x2_dot = f2t + f2at @ self.x2 + g2t @ u
        self.ref_dot = ref[3:6]


def _check_lyapunov_identity(
    ctrl, plant, trimmed, model_factors, truth_factors, seed=3, actuated=True
):
    """The stability statement's V' identity and the error dynamics it rests on, at random
    points (``actuated``: the loop has actuators, the truth's surfaces are their positions);
    returns the largest |v2^T (nu - Delta2)| seen (to show the terms are not small)."""
    g = ctrl.gains
    fn = law_function(ctrl, plant, actuated)
    nw = (HIDDEN + 1) * 3
    largest = 0.0
    for point in _points(trimmed, ctrl, seed):
        p = _Point(ctrl, fn, point, model_factors, truth_factors, actuated)
        np.testing.assert_array_equal(p.u, p.q1u)  # the surfaces follow the filtered command
        xi1_dot, xi2_dot = p.rate[12:15], p.rate[15:18]
        w_dot = p.rate[N_CFB : N_CFB + nw].reshape(p.w.shape, order="F")
        v_dot = p.rate[N_CFB + nw :].reshape(p.v.shape, order="F")
        v1_dot = p.x1_dot - p.ref_dot - xi1_dot
        v2_dot = p.x2_dot - p.q2x - xi2_dot  # x2c' is the rate filter's second state
        r1 = v1_dot - (-g.k1 * p.v1 + p.g1h @ p.v2)
        r2 = v2_dot - (-g.k2 * p.v2 - p.g1h.T @ p.v1 + p.nu + p.rob - p.delta2)
        s1 = max(np.max(np.abs(p.x1_dot)), np.max(np.abs(xi1_dot)), np.max(np.abs(g.k1 * p.v1)))
        s2 = max(np.max(np.abs(p.x2_dot)), np.max(np.abs(xi2_dot)), np.max(np.abs(p.nu)),
                 np.max(np.abs(p.delta2)), np.max(np.abs(g.k2 * p.v2)))  # fmt: skip
        assert np.max(np.abs(r1)) <= RTOL * s1, (r1, s1)
        assert np.max(np.abs(r2)) <= RTOL * s2, (r2, s2)
        # V' with any ideal weights (Wt = W - What), and the residual w of Eqs. 50-51
        wt, vt = p.w_ideal - p.w, p.v_ideal - p.v
        a = p.sigma - p.sigma_p @ (p.v.T @ p.x_nn)
        resid = p.nu - p.delta2 + wt.T @ a + p.w.T @ p.sigma_p @ (vt.T @ p.x_nn)
        v_dot_total = (
            p.v1 @ v1_dot
            + p.v2 @ v2_dot
            - np.sum(wt * w_dot) / g.gamma_w
            - np.sum(vt * v_dot) / g.gamma_v
        )
        expected = (
            -g.k1 * p.v1 @ p.v1
            - g.k2 * p.v2 @ p.v2
            + p.v2 @ (resid + p.rob)
            + g.kappa * (np.sum(wt * p.w) + np.sum(vt * p.v))
        )
        scale = (
            max(s1, s2) * (np.linalg.norm(p.v1) + np.linalg.norm(p.v2))
            + np.sum(np.abs(wt * w_dot) / g.gamma_w)
            + np.sum(np.abs(vt * v_dot) / g.gamma_v)
        )
        assert abs(v_dot_total - expected) <= RTOL * scale, (v_dot_total, expected, scale)
        largest = max(largest, abs(p.v2 @ (p.nu - p.delta2)))
        # the monitored Lyapunov parts
        np.testing.assert_allclose(
            p.diag["lyapunov_compensated"], 0.5 * (p.v1 @ p.v1 + p.v2 @ p.v2), rtol=1e-12
        )
        np.testing.assert_allclose(
            p.diag["lyapunov_weights"],
            0.5 * (np.sum(p.w**2) / g.gamma_w + np.sum(p.v**2) / g.gamma_v),
            rtol=1e-12,
        )
        np.testing.assert_allclose(
            p.diag["weight_norm"], np.sqrt(np.sum(p.w**2) + np.sum(p.v**2)), rtol=1e-12
        )
    return largest


FACTORS = {
    "model-table1": (np.asarray(paper().e, float), np.zeros(len(MOMENT_COEFFICIENTS))),
    "truth-table1": (np.zeros(len(MOMENT_COEFFICIENTS)), np.asarray(paper().e, float)),
    "exact": (np.zeros(len(MOMENT_COEFFICIENTS)), np.zeros(len(MOMENT_COEFFICIENTS))),
}


@pytest.mark.parametrize("actuated", [True, False], ids=["actuators", "no-actuators"])
@pytest.mark.parametrize("inputs", ["states", "states+u", "states+surfaces"])
@pytest.mark.parametrize("case", list(FACTORS))
def test_the_lyapunov_derivative_is_the_stability_statements(
    plant, trimmed, case, inputs, actuated
):
    """With actuators the identity holds with Delta2 at the actuators' positions: the network's
    tuning signal v2 holds no actuator lag (xi2 is driven by the measured surfaces)."""
    ctrl = _ctrl(inputs=inputs)
    largest = _check_lyapunov_identity(ctrl, plant, trimmed, *FACTORS[case], actuated=actuated)
    assert largest > 1e-2  # the network and model-error terms really are in play


def test_the_network_sees_the_last_command_or_the_surfaces_as_its_inputs_say(plant, trimmed):
    """states+u feeds the previous command, states+surfaces the surfaces' positions: a law that
    reads one where the other is meant fails the identity (the two are different symbols)."""

    class _Swapped(CommandFilteredAdaptive):
        def adaptation(self, ctx, state, gains, x1, x2, v2):
            swapped = replace(ctx, u_prev=ctx.surfaces, surfaces=ctx.u_prev)
            return super().adaptation(swapped, state, gains, x1, x2, v2)

    for inputs in ("states+u", "states+surfaces"):
        ctrl = _ctrl(inputs=inputs)
        _check_lyapunov_identity(ctrl, plant, trimmed, *FACTORS["model-table1"])
        with pytest.raises(AssertionError):
            wrong = _Swapped(gains=ctrl.gains, hidden=HIDDEN, inputs=inputs)
            _check_lyapunov_identity(wrong, plant, trimmed, *FACTORS["model-table1"])


class _TrainedByZ2(CommandFilteredAdaptive):
    """A wrong law: the network trained (and its robust term driven) by z2 = v2 + xi2."""

    def adaptation(self, ctx, state, gains, x1, x2, v2):
        return super().adaptation(ctx, state, gains, x1, x2, v2 + state[15:18])


def _flipped(rates):
    return lambda *a, **k: -rates(*a, **k)


def _signal_dropped(rates):
    return lambda signal, *a, **k: rates(0.0 * signal, *a, **k)


@pytest.mark.parametrize("wrong", ["flipped sign", "v2 dropped", "z2 for v2"])
def test_the_identity_check_rejects_wrong_laws(plant, trimmed, monkeypatch, wrong):
    """The identity above can fail: a flipped weight law, a law without its v2 term, and one
    trained by the uncompensated z2 all break it."""
    from flightctl.control import command_filtered_adaptive as module

    ctrl = _ctrl()
    if wrong == "flipped sign":
        monkeypatch.setattr(module, "weight_rates", _flipped(module.weight_rates))
    elif wrong == "v2 dropped":
        monkeypatch.setattr(module, "weight_rates", _signal_dropped(module.weight_rates))
    else:
        ctrl = _TrainedByZ2(gains=ctrl.gains, hidden=HIDDEN)
    with pytest.raises(AssertionError):
        _check_lyapunov_identity(ctrl, plant, trimmed, *FACTORS["model-table1"])


@pytest.mark.parametrize(
    "options",
    [{}, {"inputs": "states+u"}, {"inputs": "states"}, {"adapt_v": False},
     {"sigma_modification": False}, {"robust_term": False}],
    ids=["default", "states+u", "states", "v-frozen", "no-sigma-mod", "no-robust"],
)  # fmt: skip
def test_weight_rates_and_surface_demand_are_the_laws_with_v2(plant, trimmed, options):
    ctrl = _ctrl(**options)
    g = ctrl.gains
    kappa = 0.0 if options.get("sigma_modification") is False else g.kappa
    fn = law_function(ctrl, plant)
    act = Actuators()
    mag_u, rate_u = np.asarray(surface_limits_rad()), np.asarray(act.rate_limits_rps)
    model, truth = FACTORS["model-table1"]
    for point in _points(trimmed, ctrl, seed=4):
        p = _Point(ctrl, fn, point, model, truth)
        # laws 69-70 with the compensated error v2 as the tuning signal
        a = p.sigma - p.sigma_p @ (p.v.T @ p.x_nn)
        w_dot = -g.gamma_w * (np.outer(a, p.v2) + kappa * p.w)
        v_dot = -g.gamma_v * (np.outer(p.x_nn, p.sigma_p.T @ p.w @ p.v2) + kappa * p.v)
        if options.get("adapt_v") is False:
            v_dot = np.zeros_like(p.v)
        expected = np.r_[w_dot.ravel(order="F"), v_dot.ravel(order="F")]
        np.testing.assert_allclose(p.rate[N_CFB:], expected, rtol=1e-9, atol=1e-12)
        # u0 = ghat2^-1 (CFB bracket + network + robust term) drives xi2 and the surface filter
        rob = np.zeros(3) if options.get("robust_term") is False else p.rob
        u0 = np.linalg.solve(p.g2m, p.bracket + p.nu + rob)
        xi2_dot = -g.k2 * p.xi2 + p.g2m @ (p.surfaces - u0)
        np.testing.assert_allclose(p.rate[15:18], xi2_dot, rtol=1e-9, atol=1e-9)
        demand = g.omega_u / (2 * g.zeta_u) * (_sat(u0, mag_u) - p.q1u)
        q2u_dot = 2 * g.zeta_u * g.omega_u * (_sat(demand, rate_u) - p.q2u)
        np.testing.assert_allclose(p.rate[6:12], np.r_[p.q2u, q2u_dot], rtol=1e-9, atol=1e-9)


def test_without_the_network_it_is_plain_command_filtered_backstepping(plant, trimmed):
    ctrl = _ctrl(network=False, robust_term=False)
    cfb = make(
        "command-filtered", gains={k: GAINS[k] for k in make("command-filtered").gains.names()}
    )
    fn = law_function(ctrl, plant)
    syms, ctx = symbolic_context(cfb, plant, actuated=True)
    out = cfb.law(ctx, syms.state, cfb.gains)
    plain = ca.Function("cfb", syms.args, [out.u, out.state_rate])
    model, truth = FACTORS["model-table1"]
    for x0, s0, r0, surf, u_prev, *_ in _points(trimmed, ctrl, seed=5):
        u, rate, *_ = _num(fn, x0, s0, r0, model, truth, surf, u_prev)
        u_c, rate_c = _num(plain, x0, s0[:N_CFB], r0, model, surf, u_prev)
        np.testing.assert_allclose(u, u_c, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(rate[:N_CFB], rate_c, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(rate[N_CFB:], 0.0)  # no adaptation


def test_initial_state_is_cfbs_filters_then_the_adaptive_controllers_weights(trimmed):
    x0, u0 = trimmed
    x0 = x0.copy()
    x0[I2] = [0.1, -0.05, 0.02]  # rolling, so that the rate filter's start is visible
    u0 = u0 + np.radians([1.0, -2.0, 0.5])
    ctrl = make(NAME, hidden=7, seed=11, init_range=0.3)
    assert ctrl.inputs is NetworkInputs.STATES_SURFACES  # the default: Delta2 is a function of it
    z = np.asarray(ctrl.initial_state(x0, u0), float)
    n_w, vshape = 8 * 3, (10, 7)
    assert z.shape == (ctrl.state_size(),) == (N_CFB + n_w + 70,)
    np.testing.assert_array_equal(z[0:3], x0[I2])  # the rate filter starts on the measured rates
    np.testing.assert_array_equal(z[6:9], u0)  # the surface filter on the surfaces
    assert np.all(z[np.r_[3:6, 9:21]] == 0.0)
    assert np.all(z[N_CFB : N_CFB + n_w] == 0.0)  # W(0) = 0
    v0 = np.random.default_rng(11).uniform(-0.3, 0.3, size=vshape)
    np.testing.assert_array_equal(z[N_CFB + n_w :], v0.ravel(order="F"))
    z9 = make(NAME, hidden=7, inputs="states+u").initial_state()
    assert z9.size == N_CFB + n_w + 10 * 7
    z6 = make(NAME, hidden=7, inputs="states").initial_state()
    assert z6.size == N_CFB + n_w + 7 * 7


def test_it_is_registered_with_both_parents_gains_and_checked_options():
    entry = {d["name"]: d for d in describe()}[NAME]
    for k in ("k1", "k2", "omega_x2", "zeta_x2", "omega_u", "zeta_u", "kappa", "k_v", "eps",
              "z_m", "gamma_w", "gamma_v"):  # fmt: skip
        assert k in entry["gains"], k
    assert entry["gains"]["gamma_w"]["default"] == 30.0  # Theorem 2's paper values
    assert entry["gains"]["omega_u"]["default"] == 60.0  # CFB's
    with pytest.raises(ValueError, match="hidden"):
        make(NAME, hidden=0)
    with pytest.raises(ValueError, match="init_range"):
        make(NAME, init_range=-1.0)
    with pytest.raises(ValueError, match="inputs 'rates'"):
        make(NAME, inputs="rates")
    with pytest.raises(ValueError, match="^unknown network inputs 'rates': use one of"):
        CommandFilteredAdaptive(inputs="rates")  # the class checks a direct construction too
    assert CommandFilteredAdaptive(inputs="states+u").inputs is NetworkInputs.STATES_U
    # in the default league, beside plain command-filtered backstepping
    default = files("flightctl.league").joinpath("default_league.toml").read_text()
    controllers = parse_toml(default, "default_league.toml")["league"]["controllers"]
    assert "command-filtered" in controllers and NAME in controllers
