"""Saturation protection of the adaptive laws: the identity of the adaptive controller's hedge.

The identity of the hedged law (``flightctl.control.neural``, ``protection = "hedged"``) is
checked pointwise with every expected value computed here: z1, x2d and z2 from the affine split
with CasADi's generic ``solve`` (Eq. 28), their rates by automatic differentiation along the
truth driven by the surfaces that act, the network, robust term and weight laws in NumPy
(Eqs. 46-47, 60-61, 69-70). No run is compiled here (the mutation tests' set); the flights are in
``test_saturation_flown.py``.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.components import with_moment_error
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.control.neural import Adaptive, SaturationProtection
from flightctl.control.registry import describe, make
from flightctl.model.actuators import surface_limits_rad
from flightctl.model.state import X
from flightctl.uncertainty.modeling_error import paper
from tests.control._symbolic import symbolic_context
from tests.control.test_proof_identities import (
    _plant,
    model_rates,
    np_network,
    np_robust,
    np_weight_rates,
    split_numbers,
    z_of,
)

I1 = [X.ALPHA, X.BETA, X.PHI]
I2 = [X.P, X.Q, X.R]
RTOL = 1e-9
N_POINTS = 20
GAINS = dict(k1=2.5, k2=9.0, kappa=0.35, k_v=0.2, eps=0.002, z_m=0.7, gamma_w=21.0, gamma_v=37.0)
"""away from the paper's values (gamma_w != gamma_v: a swap shows)"""
HIDDEN = 5


@pytest.fixture(scope="module")
def trimmed():
    res = trim(_plant(), TrimCondition(500.0, 10000.0))
    assert res.converged
    return np.asarray(res.state, float)


def _hedged(**options):
    return make("adaptive", protection="hedged", hidden=HIDDEN, **options).with_gains(**GAINS)


def _law_and_truth(ctrl, factors, actuated):
    """f(x, state, ref, surfaces, u_prev) -> (u, state rate, z1, z2, x2d, z1', z2') with the
    z's rates along the truth (exact moments) driven by the surfaces that act: the actuators'
    positions, or without actuators the command clipped at the position limits."""
    plant = _plant()
    syms, ctx = symbolic_context(ctrl, plant, actuated)
    ctx = replace(ctx, model=with_moment_error(plant, ca.DM(factors)))
    out = ctrl.law(ctx, syms.state, ctrl.gains)
    lim = ca.DM(surface_limits_rad())
    acting = syms.surfaces if actuated else ca.fmin(ca.fmax(out.u, -lim), lim)
    xf = ca.SX.zeros(9)  # the closed loop's filter layout: per channel [x, x_dot, x_ddot]
    xf[0::3], xf[1::3], xf[2::3] = syms.ref[0:3], syms.ref[3:6], syms.ref[6:9]
    z1, x2d, z2, sp = z_of(plant, syms.x, xf, ctrl.gains.k1)
    xdot, fdot = model_rates(sp, syms.x, xf, acting)
    both, rates = ca.vertcat(syms.x, syms.ref), ca.vertcat(xdot, fdot[0::3], fdot[1::3],
                                                           fdot[2::3])  # fmt: skip
    z1_dot = ca.jtimes(z1, both, rates)
    z2_dot = ca.jtimes(z2, both, rates)
    args = [syms.x, syms.state, syms.ref, syms.surfaces, syms.u_prev]
    return ca.Function("hedged", args, [out.u, out.state_rate, acting, z1, z2, x2d, z1_dot, z2_dot])


def _points(trimmed, ctrl, seed):
    rng = np.random.default_rng(seed)
    nw = ctrl.n_weights
    for _ in range(N_POINTS):
        x = trimmed.copy()
        x[I1] += rng.normal(0.0, np.radians([4.0, 2.0, 20.0]))
        x[I2] += rng.normal(0.0, 0.3, 3)
        st = ctrl.initial_state().copy()
        st[:nw] += rng.normal(0.0, 0.3, nw)
        st[nw:] = rng.normal(0.0, 0.1, 6)  # xi1, xi2
        ref = np.concatenate(
            [trimmed[I1] + rng.normal(0.0, 0.2, 3), rng.normal(0.0, 0.5, 3), rng.normal(0, 2, 3)]
        )
        surf = rng.normal(0.0, np.radians(10.0), 3)
        yield x, st, ref, surf, surf + rng.normal(0.0, np.radians(3.0), 3)


def _check_hedged_identity(ctrl, trimmed, actuated, seed=1):
    """The hedged law's closed loop is Theorem 2's with z replaced by v = z - xi (module
    docstring of ``flightctl.control.neural``); returns how often the clip was active."""
    g = ctrl.gains
    factors = np.asarray(paper().e, float)
    fn = _law_and_truth(ctrl, factors, actuated)
    nw = ctrl.n_weights
    (wr, wc), (vr, vc) = ctrl.shapes
    clipped = 0
    for x, st, ref, surf, u_prev in _points(trimmed, ctrl, seed):
        u, rate, acting, z1, z2, x2d, z1_dot, z2_dot = (
            np.asarray(o, float).ravel() for o in fn(x, st, ref, surf, u_prev)
        )
        true, hat = split_numbers(_plant(), x), split_numbers(_plant(), x, ca.DM(factors))
        gt = true["g1"] + true["g1a"]
        xi1, xi2 = st[nw : nw + 3], st[nw + 3 :]
        xi1_dot, xi2_dot = rate[nw : nw + 3], rate[nw + 3 :]
        # the hedge: the nominal error dynamics driven by the undelivered acceleration
        np.testing.assert_allclose(xi1_dot, -g.k1 * xi1 + gt @ xi2, rtol=1e-10, atol=1e-12)
        want_xi2 = -g.k2 * xi2 - gt.T @ xi1 + hat["g2"] @ (acting - u)
        np.testing.assert_allclose(xi2_dot, want_xi2, rtol=1e-10, atol=1e-12)
        v1, v2 = z1 - xi1, z2 - xi2
        w = st[: wr * wc].reshape(wr, wc, order="F")
        v = st[wr * wc : nw].reshape(vr, vc, order="F")
        x_nn = np.concatenate([[1.0], x[I1], x[I2]])
        nu, _, _ = np_network(w, v, x_nn)
        rob = np_robust(v2, x[I1], x[I2], w, v, g)
        delta2 = (hat["f2"] - true["f2"]).ravel() + (hat["f2a"] - true["f2a"]) @ x[I2]
        delta2 = delta2 + (hat["g2"] - true["g2"]) @ acting
        v1_dot, v2_dot = z1_dot - xi1_dot, z2_dot - xi2_dot
        want1 = -g.k1 * v1 + gt @ v2 + true["g1a"] @ x2d
        want2 = -g.k2 * v2 - gt.T @ v1 + nu + rob - delta2
        s1 = max(np.max(np.abs(z1_dot)), np.max(np.abs(xi1_dot)), np.max(np.abs(want1)))
        s2 = max(np.max(np.abs(z2_dot)), np.max(np.abs(xi2_dot)), np.max(np.abs(delta2)))
        assert np.max(np.abs(v1_dot - want1)) <= RTOL * s1, (v1_dot, want1)
        assert np.max(np.abs(v2_dot - want2)) <= RTOL * s2, (v2_dot, want2)
        # the weights are trained by v2 (Eqs. 69-70 with z2 replaced by v2)
        w_dot, v_dot = np_weight_rates(v2, x_nn, w, v, g)
        want_w = np.concatenate([w_dot.ravel(order="F"), v_dot.ravel(order="F")])
        np.testing.assert_allclose(rate[:nw], want_w, rtol=1e-10, atol=1e-12)
        clipped += int(np.any(acting != u))
    return clipped


@pytest.mark.parametrize("actuated", [True, False], ids=["actuators", "no-actuators"])
def test_the_hedged_law_is_theorem_2_in_the_compensated_errors(trimmed, actuated):
    clipped = _check_hedged_identity(_hedged(), trimmed, actuated)
    assert clipped > 0  # the undelivered acceleration is really in play


@pytest.mark.parametrize("wrong", ["trained by z2", "xi2 not driven", "coupling dropped"])
def test_the_identity_rejects_a_wrong_hedge(trimmed, monkeypatch, wrong):
    from flightctl.control import neural

    hedge = neural.hedge_rates
    if wrong == "trained by z2":
        monkeypatch.setattr(neural, "adaptive_law", _without_xi(neural.adaptive_law))
    elif wrong == "xi2 not driven":

        def undriven(terms, xi1, xi2, u, ctx, k1, k2):
            return hedge(terms, xi1, xi2, u, replace(ctx, actuated=True, surfaces=u), k1, k2)

        monkeypatch.setattr(neural, "hedge_rates", undriven)
    else:

        def uncoupled(terms, xi1, xi2, u, ctx, k1, k2):
            rates = hedge(terms, xi1, xi2, u, ctx, k1, k2)
            g1h = terms.split.g1 + terms.split.g1a
            return rates - ca.vertcat(g1h @ xi2, -g1h.T @ xi1)

        monkeypatch.setattr(neural, "hedge_rates", uncoupled)
    with pytest.raises(AssertionError):
        _check_hedged_identity(_hedged(), trimmed, actuated=True)


def _without_xi(law):
    def wrapped(*args, **kwargs):
        args = list(args)
        if len(args) > 7:
            args[7] = None
        kwargs.pop("xi2", None)
        return law(*args, **kwargs)

    return wrapped


def test_the_state_and_the_registry_say_which_laws_protect_their_adaptation():
    ctrl = make("adaptive", protection="hedged")
    assert ctrl.state_size() == make("adaptive").state_size() + 6
    z0 = ctrl.initial_state()
    np.testing.assert_array_equal(z0[: ctrl.n_weights], make("adaptive").initial_state())
    np.testing.assert_array_equal(z0[ctrl.n_weights :], 0.0)
    assert not make("adaptive").protects_adaptation() and ctrl.protects_adaptation()
    assert make("command-filtered-adaptive").protects_adaptation()
    for name in ("backstepping", "command-filtered", "indi", "two-timescale"):
        assert not make(name).adapts and not make(name).protects_adaptation()
    # a law that names a protection but does not adapt has nothing to protect
    assert not type(
        "Named", (type(make("backstepping")),), {"saturation_protection": "x"}
    )().protects_adaptation()
    entries = {d["name"]: d for d in describe()}
    assert entries["adaptive"]["adapts"] and "hedg" in entries["adaptive"]["saturation_protection"]
    assert entries["command-filtered-adaptive"]["saturation_protection"]
    assert entries["backstepping"]["saturation_protection"] == ""
    with pytest.raises(ValueError, match="unknown adaptive option protection 'pch': use one of"):
        make("adaptive", protection="pch")
    # constructed directly (a string from a spec), the class parses it itself
    assert Adaptive(protection="hedged").protection is SaturationProtection.HEDGED
    with pytest.raises(ValueError, match="^unknown protection 'pch': use one of none, hedged"):
        Adaptive(protection="pch")


@pytest.mark.parametrize("update", ["euler", "implicit"])
def test_the_hedge_is_stepped_and_monitored_in_the_compensated_errors(trimmed, update):
    """Sampled control steps xi by one Euler step of its rate (whatever the weights' update),
    and the hedged law's Lyapunov monitor is Theorem 2's V2 in v = z - xi: 0.5 (|z1 - xi1|^2 +
    |z2 - xi2|^2) plus the weights' part, with z from the affine split (``z_of``)."""
    from flightctl.control.neural import lyapunov_v2_weights, unpack

    ctrl = _hedged(update=update)
    plant = _plant()
    syms, ctx = symbolic_context(ctrl, plant, True)
    ctx = replace(ctx, model=with_moment_error(plant, ca.DM(np.asarray(paper().e, float))))
    out = ctrl.law(ctx, syms.state, ctrl.gains)
    xf = ca.SX.zeros(9)
    xf[0::3], xf[1::3], xf[2::3] = syms.ref[0:3], syms.ref[3:6], syms.ref[6:9]
    z1, _, z2, _ = z_of(plant, syms.x, xf, ctrl.gains.k1)
    nw = ctrl.n_weights
    xi1, xi2 = syms.state[nw : nw + 3], syms.state[nw + 3 :]
    w, v = unpack(syms.state[:nw], ctrl.shapes)
    v2 = 0.5 * (ca.sumsqr(z1 - xi1) + ca.sumsqr(z2 - xi2)) + lyapunov_v2_weights(w, v, ctrl.gains)
    args = [syms.x, syms.state, syms.ref, syms.surfaces, syms.u_prev]
    f = ca.Function(
        "f", args, [out.state_step[nw:], out.state_rate[nw:], out.diagnostics["lyapunov_v2"], v2]
    )
    for point in _points(trimmed, ctrl, seed=3):
        step, rate, lyap, want = (np.asarray(r, float).ravel() for r in f(*point))
        np.testing.assert_allclose(step, ctx.period_s * rate, rtol=1e-12, atol=1e-15)
        assert np.max(np.abs(rate)) > 1e-3  # xi really moves at these points
        np.testing.assert_allclose(lyap, want, rtol=1e-12)
