"""The closed-loop identities of the proofs of Theorems 1 and 2 (docs/theory/derivations.md; docs/theory/theorem2.md), as tests.

Every expected value here is computed independently of the law under test:

* z1, x2d (Eq. 28) and z2 are written out below from the derivations, on top of the affine split
  (``split_terms``) only, with CasADi's generic ``solve`` (the library uses its own adjugate
  ``solve3``);
* z1_dot and z2_dot come from automatic differentiation (``jtimes``) of those z's along the model
  rates, with the law's command u: x1_dot = f1 + (g1 + g1a) x2 + f1g (h1 u neglected, Assumption
  7), x2_dot = f2 + f2a x2 + g2 u, theta_dot = f3 x2, V, altitude and power held (Assumption 2),
  the filter's x1d and x1d_dot moving with x1d_dot and x1d_ddot;
* the network, robust term and weight rates of Theorem 2 are recomputed in NumPy (Eqs. 46-47,
  60-61, 69-70); the trace identity (R1, Eq. 75) uses random matrices and NumPy for its expected
  side (Eqs. 50-51, 76).

The identities hold pointwise, so the states are sampled from the paper's scenario (flown with a
freshly built, uncompiled closed loop: no C compilation and no in-process cache, so a mutant of the
law is what flies) and from perturbations of them, where z1 and z2 are large.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import with_moment_error
from flightctl.control.backstepping import (
    Backstepping,
    BacksteppingGains,
    backstepping_terms,
    lyapunov_v1,
)
from flightctl.control.base import (
    ControlContext,
    Controller,
    ControlOutput,
    Reference,
    empty_state,
)
from flightctl.control.gains import GainSet, gain
from flightctl.control.linalg import solve3
from flightctl.control.neural import Adaptive, AdaptiveGains, network, robust_term, weight_rates
from flightctl.control.registry import make
from flightctl.control.two_timescale import TwoTimescale
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.aero.tables import TableAero
from flightctl.model.atmosphere import StevensLewisADC
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, run_step
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.sensors import SensorLevels, Sensors
from flightctl.sim.simulate import setup_run
from flightctl.uncertainty.modeling_error import paper

RTOL = 1e-9
"""identities hold to rounding: residual <= RTOL * (the largest term of the identity)"""
I1 = [X.ALPHA, X.BETA, X.PHI]
I2 = [X.P, X.Q, X.R]
SAMPLE_TIMES = (0.0, 0.5, 1.0, 1.05, 1.3, 2.0, 3.5, 6.0, 9.995, 10.0, 10.25, 11.0, 14.0, 19.995)
"""through both command steps (1 s and 10 s) and the settled parts"""
N_PERTURBED = 12
"""off-trajectory points per run (filter and rates perturbed: large z1 and z2)"""


def _plant() -> F16:
    """The model the closed loop gives its controller (Morelli, US 1976, exact inertia
    constants), and the nominal truth."""
    return F16(params=f16_params(inertia_constants="exact"))


# -- flying the paper's scenario, uncompiled ------------------------------------------------------
@dataclass(frozen=True)
class Run:
    cfg: ClosedLoopConfig
    z: np.ndarray
    """closed-loop states, (nz, steps + 1)"""
    out: np.ndarray
    """per-step outputs, (nout, steps): column k belongs to z[:, k]"""
    throttle: float
    factors: np.ndarray

    def column(self, name):
        return self.out[self.cfg.output_names().index(name)]


def fly(cfg: ClosedLoopConfig, modeling_error=None) -> Run:
    setup = setup_run(cfg, paper_scenario(), modeling_error)
    roll = run_step(cfg).mapaccum("roll", setup.steps)
    params = np.asarray(setup.params.vector())
    zs, outs = roll(setup.z0, setup.commands, np.repeat(params[:, None], setup.steps, 1))
    z = np.column_stack([setup.z0, np.asarray(zs)])
    factors = np.asarray(setup.params.moment_factors, float)
    return Run(cfg, z, np.asarray(outs), setup.params.throttle_trim, factors)


def sample_points(run: Run, seed: int):
    """(k, plant x, filter state) at SAMPLE_TIMES, then perturbed copies (k = None)."""
    lay = Layout.of(run.cfg)
    ks = [int(round(t / run.cfg.dt_s)) for t in SAMPLE_TIMES]
    pts = [(k, run.z[lay.plant, k], run.z[lay.filter, k]) for k in ks]
    rng = np.random.default_rng(seed)
    for i in range(N_PERTURBED):
        _, x, xf = pts[i % len(ks)]
        x, xf = x.copy(), xf.copy()
        x[I2] += rng.normal(0.0, 0.15, 3)
        xf += rng.normal(0.0, 1.0, 9) * np.tile([0.05, 0.2, 0.5], 3)
        pts.append((None, x, xf))
    return pts


@pytest.fixture(scope="module")
def bs_run() -> Run:
    cfg = ClosedLoopConfig(
        controller=make("backstepping"), control_mode="continuous", speed_mode="frozen_v"
    )
    return fly(cfg)


@pytest.fixture(scope="module")
def adaptive_run() -> Run:
    cfg = ClosedLoopConfig(
        controller=make("adaptive"), control_mode="continuous", speed_mode="frozen_v"
    )
    return fly(cfg, paper())


# -- the independent side -------------------------------------------------------------------------
def channels(xf):
    """x1d, x1d_dot, x1d_ddot from the filter state (closed_loop layout: per channel
    [x, x_dot, x_ddot], channels alpha, beta, phi)."""
    return xf[0::3], xf[1::3], xf[2::3]


def z_of(plant: F16, x, xf, k1, thrust=None):
    """(z1, x2d, z2, split): Sec. 2 steps 2-4, from the affine split alone."""
    x1d, x1d_dot, _ = channels(xf)
    sp = split_terms(plant, x, plant.thrust(x) if thrust is None else thrust)
    z1 = x[I1] - x1d
    x2d = ca.solve(sp.g1, -k1 * z1 - sp.f1 - sp.f1g + x1d_dot)  # Eq. 28
    return z1, x2d, x[I2] - x2d, sp


def model_rates(sp, x, xf, u):
    """d/dt of (x, filter) along the model with command u (h1 u, V, h, power neglected)."""
    x2 = x[I2]
    xdot = ca.SX.zeros(NX)
    xdot[I1] = sp.f1 + (sp.g1 + sp.g1a) @ x2 + sp.f1g
    xdot[I2] = sp.f2 + sp.f2a @ x2 + sp.g2 @ u
    x3dot = sp.f3 @ x2
    xdot[X.THETA], xdot[X.PSI] = x3dot[0], x3dot[1]
    return xdot, filter_rates(xf)


def filter_rates(xf):
    _, x1d_dot, x1d_ddot = channels(xf)
    fdot = ca.SX.zeros(9)
    fdot[0::3], fdot[1::3] = x1d_dot, x1d_ddot  # x1d_ddot's own rate: z does not depend on it
    return fdot


def context(plant, x, xf, factors, u_prev, period, surfaces=None, forces=None, actuated=False):
    """The law's context with the model in error by ``factors`` (13 moment factors) and
    ``forces`` (Cx, Cy, Cz and thrust factors; None: exact forces)."""
    force = None if forces is None else ca.DM(forces[:3])
    scale = 1.0 if forces is None else 1.0 + forces[3]
    kw = dict(
        model=with_moment_error(plant, ca.DM(factors), force),
        x=x,
        thrust=scale * plant.thrust(x),
        ref=Reference(*channels(xf)),
        u_prev=u_prev,
        period_s=period,
        actuated=actuated,
    )
    if "surfaces" in {f.name for f in fields(ControlContext)}:  # the surfaces' positions
        kw["surfaces"] = u_prev if surfaces is None else surfaces
    return ControlContext(**kw)


def theorem1_function(ctrl, period=0.005, v_moves=False):
    """f(x, xf) -> (z1, z2, z1_dot, z2_dot, identity residuals, scales, u, the law's z1/z2/V1,
    z2_dot along the true plant), Theorem 1 along the model with ``ctrl``'s command.
    ``v_moves``: V moves at the model's V_dot (Eq. 1 with the surfaces' forces neglected),
    the model of ``include_vdot_term``."""
    plant = _plant()
    k1, k2 = ctrl.gains.k1, ctrl.gains.k2
    x, xf = ca.SX.sym("x", NX), ca.SX.sym("xf", 9)
    thr = ca.SX.sym("throttle")
    # thrust enters x2d through f1; with V moving it is held, as the law's partials are (the
    # thrust's Mach dependence times V_dot is neglected with the V_dot term, docs/theory/derivations.md)
    t_held = ca.SX.sym("thrust")
    z1, x2d, z2, sp = z_of(plant, x, xf, k1, t_held if v_moves else None)
    out = ctrl.law(context(plant, x, xf, np.zeros(13), ca.DM.zeros(3), period), empty_state(),
                   ctrl.gains)  # fmt: skip
    u = out.u
    xdot, fdot = model_rates(sp, x, xf, u)
    if v_moves:
        xdot[X.VT] = plant.derivative(x, ca.DM.zeros(4))[X.VT]
    xs, rates = ca.vertcat(x, xf), ca.vertcat(xdot, fdot)
    z1_dot = ca.jtimes(z1, xs, rates)
    z2_dot = ca.jtimes(z2, xs, rates)
    cross = (sp.g1 + sp.g1a).T @ z1
    res2 = z2_dot - (-k2 * z2 - cross)
    res1 = z1_dot - (-k1 * z1 + sp.g1 @ z2 + sp.g1a @ x[I2])
    # the scale of each identity: its largest term
    x2d_dot = ca.jtimes(x2d, xs, rates)
    scale2 = ca.mmax(ca.fabs(ca.vertcat(xdot[I2], x2d_dot, k2 * z2, cross)))
    scale1 = ca.mmax(ca.fabs(ca.vertcat(xdot[I1], filter_rates(xf)[0::3], k1 * z1, sp.g1 @ z2)))
    # the truth: the full plant (h1 u, Morelli's non-affine de terms, altitude and power rates),
    # with V_dot = 0 as in the frozen-V loop
    xdot_true = plant.derivative(x, ca.vertcat(thr, u))
    xdot_true[X.VT] = 0.0
    z2_dot_true = ca.jtimes(z2, xs, ca.vertcat(xdot_true, fdot))
    jx = ca.jacobian(z2, x)
    gap = xdot_true - xdot
    h1u = sp.h1 @ u
    parts = ca.horzcat(
        jx[:, I1] @ h1u,  # the surfaces' force terms (Assumption 7)
        jx[:, I1] @ (gap[I1] - h1u),  # Morelli's a2 de^2 in Cx
        gap[I2],  # Morelli's m4 de^2 + m6 de^3 + m7 alpha de^2 in Cm
        jx[:, X.ALT] * gap[X.ALT] + jx[:, X.POWER] * gap[X.POWER],  # rho(h), thrust(power)
    )
    diag = out.diagnostics or {}
    v1 = diag.get("lyapunov_v1", ca.SX(np.nan))
    outs = [z1, z2, res1, res2, scale1, scale2, u, v1, z2_dot_true - z2_dot, parts, xdot_true,
            ca.norm_fro(jx[:, I1]) * ca.norm_2(h1u)]  # fmt: skip
    if v_moves:  # the held thrust is the engine's at this state
        outs = ca.substitute(outs, [t_held], [plant.thrust(x)])
    return ca.Function(
        "theorem1",
        [x, xf, thr],
        outs,
    )


def _at(idx, vals):
    v = ca.SX.zeros(NX)
    v[idx] = vals
    return v


def evaluate(fn, pts, throttle):
    rows = []
    for k, x, xf in pts:
        vals = [np.asarray(o, float).ravel() for o in fn(x, xf, throttle)]
        rows.append((k, *vals))
    return rows


# -- Theorem 1 ------------------------------------------------------------------------------------
def test_theorem1_z2_and_z1_identities_along_the_paper_run(bs_run):
    """z2_dot = -k2 z2 - (g1 + g1a)^T z1 and z1_dot = -k1 z1 + g1 z2 + g1a x2 (Sec. 2)."""
    ctrl = bs_run.cfg.controller
    fn = theorem1_function(ctrl)
    lim = surface_limits_rad()
    rows = evaluate(fn, sample_points(bs_run, seed=1), bs_run.throttle)
    max_cross = 0.0
    for k, z1, z2, res1, res2, s1, s2, u, v1, *_ in rows:
        where = f"sample k={k}"
        assert np.max(np.abs(res2)) <= RTOL * s2[0], (where, res2, s2)
        assert np.max(np.abs(res1)) <= RTOL * s1[0], (where, res1, s1)
        assert v1[0] == pytest.approx(0.5 * (z1 @ z1 + z2 @ z2), rel=1e-12, abs=1e-300), where
        if k is not None:
            # on the run, the applied command is the law's (the clip is not reached) ...
            assert np.all(np.abs(u) < lim), where
            np.testing.assert_allclose(
                [bs_run.column(n)[k] for n in ("de_cmd", "da_cmd", "dr_cmd")],
                u,
                rtol=1e-12,
                atol=1e-15,
                err_msg=where,
            )
            # ... and the recorded V1 is the one of these z's
            assert bs_run.column("lyapunov_v1")[k] == pytest.approx(v1[0], rel=1e-12)
        max_cross = max(max_cross, np.max(np.abs(z1)))
    # The run exercises the identity: z1 and z2 are not zero at the samples.
    assert max_cross > 1e-2


def test_the_library_z1_z2_x2d_are_eq28(bs_run):
    plant = _plant()
    k1 = BacksteppingGains().k1
    for k, x, xf in sample_points(bs_run, seed=2):
        x1d, x1d_dot, x1d_ddot = channels(xf)
        thrust = plant.thrust(x)
        terms = backstepping_terms(plant, ca.DM(x), thrust, (ca.DM(x1d), ca.DM(x1d_dot),
                                   ca.DM(x1d_ddot)), k1)  # fmt: skip
        z1, x2d, z2, _ = z_of(plant, ca.DM(x), ca.DM(xf), k1)
        for name, got, want in (
            ("z1", terms.z1, z1),
            ("x2d", terms.x2d, x2d),
            ("z2", terms.z2, z2),
        ):
            np.testing.assert_allclose(
                np.asarray(got).ravel(), np.asarray(want).ravel(), rtol=1e-12, atol=1e-14,
                err_msg=f"{name} at k={k}",
            )  # fmt: skip
        np.testing.assert_allclose(np.asarray(terms.x1).ravel(), x[I1], rtol=0, atol=0)
        np.testing.assert_allclose(np.asarray(terms.x2).ravel(), x[I2], rtol=0, atol=0)
        v1 = float(lyapunov_v1(terms))
        assert v1 == pytest.approx(0.5 * float(ca.sumsqr(z1) + ca.sumsqr(z2)), rel=1e-12)


def test_the_true_plant_differs_from_the_model_by_the_neglected_terms_only(bs_run):
    """Along the truth, z2_dot differs from the model's only by what Theorem 1 neglects, and
    that is small: the surfaces' force terms h1 u (Assumption 7) through dz2/dx1 = -dx2d/dx1,
    Morelli's non-affine elevator terms (docs/theory/derivations.md, the affine split) and the altitude and power rates
    (V_dot is zero in the frozen-V loop; x2d does not depend on psi or the position). Because
    the exact-model law tracks closely, these neglected terms are what is left of z2_dot
    (a few 1e-3 rad/s^2), so they bound the tracking error, not the identity."""
    fn = theorem1_function(bs_run.cfg.controller)
    rows = evaluate(fn, [p for p in sample_points(bs_run, seed=3) if p[0] is not None],
                    bs_run.throttle)  # fmt: skip
    for k, *_, diff, parts, xdot_true, h1u_bound in rows:
        parts = parts.reshape(3, 4)
        # the recorded x1 rates are the truth's
        rec = [bs_run.column(n)[k] for n in ("alpha_dot", "beta_dot", "phi_dot")]
        np.testing.assert_allclose(rec, xdot_true[I1], rtol=1e-10, atol=1e-13)
        # nothing else differs: the difference is the sum of the named neglected pieces
        np.testing.assert_allclose(diff, parts.sum(axis=1), rtol=1e-9, atol=1e-15)
        h1u, cx_rest, cm_rest, alt_power = (np.max(np.abs(parts[:, j])) for j in range(4))
        assert h1u <= h1u_bound[0] * (1 + 1e-12) + 1e-15  # <= |dx2d/dx1|_F |h1 u|
        assert h1u <= 2e-2  # rad/s^2: h1 u ~ 1e-3 rad/s (the elevator's lift on alpha_dot)
        assert cx_rest <= 1e-2 * h1u  # Cx's de^2 term is tiny next to h1 u
        assert cm_rest <= 5e-3  # rad/s^2: Cm's non-affine remainder, ~1e-4 in Cm near trim
        assert alt_power <= 2e-3  # rad/s^2
        assert np.max(np.abs(diff)) <= 2.5e-2, (k, diff)


def test_the_vdot_option_makes_the_identity_exact_with_v_moving(bs_run):
    """With ``include_vdot_term`` the law adds -(dx2d/dV) V_dot, V_dot of Eq. 1 along the model
    (surface forces neglected): the identity then holds with V moving at that rate."""
    ctrl = Backstepping(include_vdot_term=True)
    fn = theorem1_function(ctrl, v_moves=True)
    rows = evaluate(fn, sample_points(bs_run, seed=8), bs_run.throttle)
    for k, _, _, _, res2, _, s2, *_ in rows:
        assert np.max(np.abs(res2)) <= RTOL * s2[0], (k, res2, s2)
    # and the plain law does not satisfy it: the term is not negligible at these points
    plain = theorem1_function(Backstepping(), v_moves=True)
    worst = max(np.max(np.abs(r[4])) / r[6][0] for r in evaluate(plain, sample_points(bs_run, 8),
                                                                bs_run.throttle))  # fmt: skip
    assert worst > 1e3 * RTOL


# -- the identity test has power: laws with a piece missing fail it --------------------------------
@dataclass(frozen=True)
class _NoCrossTerm(Backstepping):
    """Eq. 27 without the cross term -(g1 + g1a)^T z1."""

    name = "test-no-cross-term"

    def law(self, ctx, state, gains):
        t = backstepping_terms(ctx.model, ctx.x, ctx.thrust, ctx.ref, gains.k1)
        return ControlOutput(u=solve3(t.split.g2, -gains.k2 * t.z2 - t.a), state_rate=empty_state())


@dataclass(frozen=True)
class _NoG1aInCross(Backstepping):
    """Eq. 27 with -g1^T z1 only (the g1a part of the cross term dropped)."""

    name = "test-no-g1a-cross"

    def law(self, ctx, state, gains):
        t = backstepping_terms(ctx.model, ctx.x, ctx.thrust, ctx.ref, gains.k1)
        nu = -gains.k2 * t.z2 - t.split.g1.T @ t.z1 - t.a
        return ControlOutput(u=solve3(t.split.g2, nu), state_rate=empty_state())


@dataclass(frozen=True)
class _NoReferenceAcceleration(Backstepping):
    """A of Eq. 29 without its -g1^-1 x1d_ddot feed-forward."""

    name = "test-no-x1d-ddot"

    def law(self, ctx, state, gains):
        ref = Reference(ctx.ref.x1d, ctx.ref.x1d_dot, ca.DM.zeros(3))
        t = backstepping_terms(ctx.model, ctx.x, ctx.thrust, ref, gains.k1)
        nu = -gains.k2 * t.z2 - (t.split.g1 + t.split.g1a).T @ t.z1 - t.a
        return ControlOutput(u=solve3(t.split.g2, nu), state_rate=empty_state())


@pytest.mark.parametrize(
    "ctrl",
    [_NoCrossTerm(), _NoG1aInCross(), _NoReferenceAcceleration(), TwoTimescale(),
     Backstepping(include_vdot_term=True)],
    ids=lambda c: type(c).__name__ + ("+vdot" if getattr(c, "include_vdot_term", False) else ""),
)  # fmt: skip
def test_the_identity_fails_for_a_law_with_a_piece_missing(bs_run, ctrl):
    """The z2 identity has the power to reject each of these laws (the two-timescale law has no
    x2d_dot feed-forward and no cross term; the V_dot term is not part of Theorem 1's model)."""
    fn = theorem1_function(ctrl)
    rows = evaluate(fn, sample_points(bs_run, seed=4), bs_run.throttle)
    worst = max(np.max(np.abs(r[4])) / r[6][0] for r in rows)
    assert worst > 1e3 * RTOL, worst


# -- Theorem 2 (R1, R2, literal) along the run with the Table 1 error -----------------------------
def logistic(t):
    return 1.0 / (1.0 + np.exp(-t))


def np_network(w, v, x_nn):
    """(W^T sigma, sigma, sigma') of Eqs. 46-47 in NumPy."""
    s = logistic(v.T @ x_nn)
    sigma = np.concatenate([[1.0], s])
    sigma_p = np.vstack([np.zeros((1, s.size)), np.diag(s * (1 - s))])
    return w.T @ sigma, sigma, sigma_p


def np_robust(signal, x1, x2, w, v, g: AdaptiveGains):
    """v of Eqs. 60-61 in NumPy."""
    zhat = np.sqrt(np.sum(w**2) + np.sum(v**2))
    xi = g.k_v * (g.z_m + zhat) * (np.linalg.norm(x1) + np.linalg.norm(x2))
    return -signal * xi**2 / (np.linalg.norm(signal) * xi + g.eps)


def np_weight_rates(signal, x_nn, w, v, g: AdaptiveGains, kappa=None, adapt_v=True):
    """Eqs. 69-70 (transpose restored), NumPy."""
    kappa = g.kappa if kappa is None else kappa
    _, sigma, sp = np_network(w, v, x_nn)
    w_dot = -g.gamma_w * (np.outer(sigma - sp @ (v.T @ x_nn), signal) + kappa * w)
    v_dot = -g.gamma_v * (np.outer(x_nn, sp.T @ w @ signal) + kappa * v)
    if not adapt_v:
        v_dot = np.zeros_like(v)
    return w_dot, v_dot


def split_numbers(plant, x, factors=None):
    sp = split_terms(plant, ca.DM(x), plant.thrust(ca.DM(x)), factors)
    return {k: np.asarray(getattr(sp, k), float) for k in ("g1", "g1a", "f2", "f2a", "g2")}


def theorem2_function(ctrl: Adaptive, factors, period=0.005):
    """f(x, xf, weights, u_prev, surfaces) -> (z1, z2, z2_dot along the truth, u, state rate,
    state step) with ``ctrl``'s command and the truth's exact affine split (the previous
    command and the surfaces' positions are different symbols: a law that reads one for the
    other fails)."""
    plant = _plant()
    x, xf = ca.SX.sym("x", NX), ca.SX.sym("xf", 9)
    wts, u_prev = ca.SX.sym("w", ctrl.state_size()), ca.SX.sym("u_prev", 3)
    surf = ca.SX.sym("surfaces", 3)
    z1, _, z2, sp = z_of(plant, x, xf, ctrl.gains.k1)
    out = ctrl.law(context(plant, x, xf, factors, u_prev, period, surf), wts, ctrl.gains)
    xdot, fdot = model_rates(sp, x, xf, out.u)  # the truth's affine split: exact moments
    z2_dot = ca.jtimes(z2, ca.vertcat(x, xf), ca.vertcat(xdot, fdot))
    step = out.state_step if out.state_step is not None else period * out.state_rate
    return ca.Function(
        "theorem2", [x, xf, wts, u_prev, surf], [z1, z2, z2_dot, out.u, out.state_rate, step]
    )


def expected_theorem2(
    ctrl: Adaptive, x, weights, u_prev, z1, z2, u, factors, options=None, surfaces=None
):
    """(z2_dot, vec of the weight rates) from docs/theory/theorem2.md, in NumPy, for ``ctrl.form``:

    R1:      z2_dot = -k2 z2 - (g1+g1a)^T z1 + nu + v(z2) - Delta2,  rates with z2
    R2:      z2_dot = -k2 z2 - (g1+g1a)^T z1 + ghat2 (nu + v(s)) - Delta2, s = ghat2^T z2
    literal: z2_dot = -k2 z2 - (g1+g1a)^T z1 + ghat2 (nu + v(z2)) - Delta2, rates with z2
    Delta2 = (fhat2 - f2) + (fhat2a - f2a) x2 + (ghat2 - g2) u (Sec. 3.2 step 1)."""
    options = options or {}
    g = ctrl.gains
    plant = _plant()
    true, hat = split_numbers(plant, x), split_numbers(plant, x, ca.DM(factors))
    x1, x2 = x[I1], x[I2]
    (wr, wc), (vr, vc) = ctrl.shapes
    w = weights[: wr * wc].reshape(wr, wc, order="F")
    v = weights[wr * wc :].reshape(vr, vc, order="F")
    extra = {"states": [], "states+u": [u_prev], "states+surfaces": [surfaces]}
    x0 = np.concatenate([x1, x2] + extra[ctrl.inputs.value])
    x_nn = np.concatenate([[1.0], x0])
    nu, _, _ = np_network(w, v, x_nn)
    form = str(ctrl.form.value)
    signal = hat["g2"].T @ z2 if form == "R2" else z2
    rob = np_robust(signal, x1, x2, w, v, g)
    if not options.get("network", True):
        nu = np.zeros(3)
    if not options.get("robust_term", True):
        rob = np.zeros(3)
    delta2 = (hat["f2"] - true["f2"]).ravel() + (hat["f2a"] - true["f2a"]) @ x2
    delta2 = delta2 + (hat["g2"] - true["g2"]) @ u
    base = -g.k2 * z2 - (true["g1"] + true["g1a"]).T @ z1
    added = nu + rob if form == "R1" else hat["g2"] @ (nu + rob)
    kappa = None if options.get("sigma_modification", True) else 0.0
    w_dot, v_dot = np_weight_rates(
        signal, x_nn, w, v, g, kappa=kappa, adapt_v=options.get("adapt_v", True)
    )
    rates = np.concatenate([w_dot.ravel(order="F"), v_dot.ravel(order="F")])
    if not options.get("network", True):
        rates = np.zeros_like(rates)
    return base + added - delta2, rates, base, added


def _random_weights(ctrl: Adaptive, rng, scale=0.3):
    (wr, wc), _ = ctrl.shapes
    wts = ctrl.initial_state().copy()
    wts[: wr * wc] = rng.normal(0.0, scale, wr * wc)
    wts[wr * wc :] += rng.normal(0.0, scale, wts.size - wr * wc)
    return wts


_FORMS = [
    ({}, "R1 along the run"),
    ({"form": "R2"}, "R2"),
    ({"form": "literal"}, "literal"),
    ({"inputs": "states+u"}, "R1, states+u"),
    ({"inputs": "states+surfaces"}, "R1, states+surfaces"),
    ({"hidden": 4, "form": "R2", "inputs": "states+u"}, "R2, states+u, N2=4"),
]
_ABLATIONS = [{"network": False}, {"robust_term": False}, {"adapt_v": False},
              {"sigma_modification": False}]  # fmt: skip


@pytest.mark.parametrize(
    "options", [o for o, _ in _FORMS] + _ABLATIONS, ids=[i for _, i in _FORMS] + [
        next(iter(o)) + "=off" for o in _ABLATIONS]
)  # fmt: skip
def test_theorem2_closed_loop_identity_and_weight_rates(adaptive_run, options):
    """With the Table 1 error, along the truth:
    z2_dot = -k2 z2 - (g1 + g1a)^T z1 + (NN + robust term in acceleration units) - Delta2,
    and the law's weight rates are Eqs. 69-70; forms R1, R2, literal, both input sets, the
    ablations."""
    structural = {k: v for k, v in options.items() if k in ("form", "inputs", "hidden")}
    ablation = {k: v for k, v in options.items() if k not in structural}
    ctrl = make("adaptive", **options).with_gains(**_T2_GAINS)
    worst, n_checked = _theorem2_residuals(ctrl, adaptive_run, ablation, on_run=not structural)
    assert worst <= RTOL, worst
    assert n_checked == len(SAMPLE_TIMES) + N_PERTURBED


_T2_GAINS = dict(kappa=0.35, k_v=0.2, eps=0.002, z_m=0.7, gamma_w=21.0, gamma_v=37.0, k2=9.0,
                 k1=2.5)  # fmt: skip


def _theorem2_residuals(ctrl, adaptive_run, ablation=None, on_run=False):
    """(largest relative residual of the z2_dot identity, points checked); the weight rates and
    steps are asserted to be Eqs. 69-70 on the way."""
    lay = Layout.of(adaptive_run.cfg)
    fn = theorem2_function(ctrl, adaptive_run.factors)
    rng = np.random.default_rng(5)
    n_checked, worst = 0, 0.0
    for k, x, xf in sample_points(adaptive_run, seed=6):
        if on_run and k is not None:
            wts = adaptive_run.z[lay.controller, k]
            u_prev = adaptive_run.z[lay.u_last, k]
        else:
            wts, u_prev = _random_weights(ctrl, rng), rng.normal(0.0, 0.05, 3)
        surf = u_prev + rng.normal(0.0, 0.02, 3)  # an actuator's lag: not the last command
        z1, z2, z2_dot, u, rate, step = (np.asarray(o, float).ravel()
                                         for o in fn(x, xf, wts, u_prev, surf))  # fmt: skip
        want, want_rates, base, added = expected_theorem2(
            ctrl, x, wts, u_prev, z1, z2, u, adaptive_run.factors, ablation, surf
        )
        scale = max(np.max(np.abs(z2_dot)), np.max(np.abs(base)), np.max(np.abs(added)))
        worst = max(worst, np.max(np.abs(z2_dot - want)) / scale)
        np.testing.assert_allclose(
            rate, want_rates, rtol=1e-10, atol=1e-12 * np.max(np.abs(want_rates) + 1e-300)
        )
        np.testing.assert_allclose(step, 0.005 * rate, rtol=1e-12, atol=1e-300)
        n_checked += 1
    return worst, n_checked


@dataclass(frozen=True)
class _InputsSwapped(Adaptive):
    """The mutant the shared symbol hid: the network reads the surfaces' positions where its
    inputs say the last command (and the reverse)."""

    def law(self, ctx, state, gains):
        return super().law(replace(ctx, u_prev=ctx.surfaces, surfaces=ctx.u_prev), state, gains)


@pytest.mark.parametrize("inputs", ["states+u", "states+surfaces"])
def test_a_law_reading_the_surfaces_for_the_last_command_fails_the_identity(adaptive_run, inputs):
    ctrl = make("adaptive", inputs=inputs).with_gains(**_T2_GAINS)
    assert _theorem2_residuals(ctrl, adaptive_run)[0] <= RTOL
    wrong = _InputsSwapped(inputs=inputs, gains=ctrl.gains)
    with pytest.raises(AssertionError):  # the weight rates or the identity
        assert _theorem2_residuals(wrong, adaptive_run)[0] <= RTOL


def test_adaptive_run_records_its_law(adaptive_run):
    """The loop applies the law's u and reports the weights' norm (continuous R1)."""
    cfg = adaptive_run.cfg
    ctrl, lay = cfg.controller, Layout.of(cfg)
    fn = theorem2_function(ctrl, adaptive_run.factors)
    for t in SAMPLE_TIMES[:-1]:
        k = int(round(t / cfg.dt_s))
        x, xf = adaptive_run.z[lay.plant, k], adaptive_run.z[lay.filter, k]
        wts, u_prev = adaptive_run.z[lay.controller, k], adaptive_run.z[lay.u_last, k]
        out = fn(x, xf, wts, u_prev, u_prev)  # no actuators: the surfaces are the last command
        _, _, _, u, rate, _ = (np.asarray(o, float).ravel() for o in out)
        np.testing.assert_allclose(
            [adaptive_run.column(n)[k] for n in ("de_cmd", "da_cmd", "dr_cmd")], u, rtol=1e-11,
            atol=1e-14,
        )  # fmt: skip
        (wr, wc), (vr, vc) = ctrl.shapes
        w = wts[: wr * wc].reshape(wr, wc, order="F")
        v = wts[wr * wc :].reshape(vr, vc, order="F")
        want = np.sqrt(np.sum(w**2) + np.sum(v**2))
        assert adaptive_run.column("weight_norm")[k] == pytest.approx(want, rel=1e-12)
    # the network learns along the run (the weights move away from W(0) = 0)
    assert np.max(np.abs(adaptive_run.z[lay.controller, -1][:33])) > 1e-3


# -- R1: the trace cancellation of Eq. 75 on random matrices --------------------------------------
N1, N2, N3 = 4, 5, 3


def _random_problem(rng):
    g = AdaptiveGains(
        k1=rng.uniform(1, 5), k2=rng.uniform(2, 12), kappa=rng.uniform(0.05, 0.5),
        k_v=rng.uniform(0.05, 0.3), eps=rng.uniform(1e-3, 1e-1), z_m=rng.uniform(0.3, 1.0),
        gamma_w=rng.uniform(5, 40), gamma_v=rng.uniform(5, 40),
    )  # fmt: skip
    p = {
        "W": rng.normal(0, 0.5, (N2 + 1, N3)),
        "V": rng.normal(0, 0.5, (N1 + 1, N2)),
        "What": rng.normal(0, 0.5, (N2 + 1, N3)),
        "Vhat": rng.normal(0, 0.5, (N1 + 1, N2)),
        "z1": rng.normal(0, 0.3, 3),
        "z2": rng.normal(0, 0.3, 3),
        "x2d": rng.normal(0, 0.3, 3),
        "g1": rng.normal(0, 1, (3, 3)),
        "g1a": rng.normal(0, 0.1, (3, 3)),
        "x1": rng.normal(0, 0.3, 3),
        "x_nn": np.concatenate([[1.0], rng.normal(0, 0.5, N1)]),
        "eps_nn": rng.normal(0, 0.05, 3),
    }
    return g, p


def _lhs_pieces(g, p):
    """dV2/dt along the R1 closed loop by AD, split as V2 = V_z + V_W + V_V (Eq. 71), with the
    library's network, robust term and weight rates."""
    W, V = ca.DM(p["W"]), ca.DM(p["V"])
    z1, z2 = ca.SX.sym("z1", 3), ca.SX.sym("z2", 3)
    wh, vh = ca.SX.sym("wh", *p["What"].shape), ca.SX.sym("vh", *p["Vhat"].shape)
    x_nn, x2d = ca.DM(p["x_nn"]), ca.DM(p["x2d"])
    g1, g1a = ca.DM(p["g1"]), ca.DM(p["g1a"])
    x2 = x2d + z2
    nu, sigma, sigma_p = network(wh, vh, x_nn)
    delta2 = network(W, V, x_nn)[0] + ca.DM(p["eps_nn"])  # ideal net (Eq. 48)
    rob = robust_term(z2, ca.DM(p["x1"]), x2, wh, vh, g)
    z1_dot = -g.k1 * z1 + g1 @ z2 + g1a @ x2
    z2_dot = -g.k2 * z2 - (g1 + g1a).T @ z1 + nu + rob - delta2
    rates = weight_rates(z2, x_nn, wh, vh, sigma, sigma_p, g)
    wt, vt = W - wh, V - vh
    v_z = 0.5 * (ca.sumsqr(z1) + ca.sumsqr(z2))
    v_w = ca.trace(wt.T @ wt) / (2 * g.gamma_w)
    v_v = ca.trace(vt.T @ vt) / (2 * g.gamma_v)
    xs = ca.vertcat(z1, z2, ca.vec(wh), ca.vec(vh))
    xdot = ca.vertcat(z1_dot, z2_dot, rates)
    outs = [ca.jtimes(v, xs, xdot) for v in (v_z, v_w, v_v)] + [nu, rob]
    f = ca.Function("v2dot", [z1, z2, wh, vh], outs)
    vals = f(p["z1"], p["z2"], p["What"], p["Vhat"])
    return [float(v) for v in vals[:3]], np.asarray(vals[3]).ravel(), np.asarray(vals[4]).ravel()


def _rhs_pieces(g, p):
    """The same pieces from Eqs. 50-51 and 69-70, and Eq. 76, in NumPy."""
    W, V, Wh, Vh = p["W"], p["V"], p["What"], p["Vhat"]
    z1, z2, x2d, x_nn = p["z1"], p["z2"], p["x2d"], p["x_nn"]
    g1, g1a = p["g1"], p["g1a"]
    Wt, Vt = W - Wh, V - Vh
    x2 = x2d + z2
    s_hat = logistic(Vh.T @ x_nn)
    sigma_hat = np.concatenate([[1.0], s_hat])
    sp_hat = np.vstack([np.zeros((1, N2)), np.diag(s_hat * (1 - s_hat))])
    sigma_true = np.concatenate([[1.0], logistic(V.T @ x_nn)])
    o2 = sigma_true - sigma_hat - sp_hat @ Vt.T @ x_nn  # O(Vt^T x)^2 of Eq. 49
    w = -(Wt.T @ sp_hat @ V.T @ x_nn + W.T @ o2 + p["eps_nn"])  # Eq. 51
    v = np_robust(z2, p["x1"], x2, Wh, Vh, g)
    nu = Wh.T @ sigma_hat
    delta2 = W.T @ sigma_true + p["eps_nn"]
    # Eq. 50: nu - Delta2 = -Wt^T (sigma_hat - sigma_hat' Vhat^T x) - What^T sigma_hat' Vt^T x + w
    a = sigma_hat - sp_hat @ Vh.T @ x_nn
    eq50 = -Wt.T @ a - Wh.T @ sp_hat @ Vt.T @ x_nn + w
    assert np.allclose(nu - delta2, eq50, rtol=1e-12, atol=1e-12)  # the algebra of Eq. 50
    # d/dt of the pieces with What_dot, Vhat_dot of Eqs. 69-70 (Wt_dot = -What_dot)
    wdot, vdot = np_weight_rates(z2, x_nn, Wh, Vh, g)
    d_vw = -np.trace(Wt.T @ wdot) / g.gamma_w
    d_vv = -np.trace(Vt.T @ vdot) / g.gamma_v
    d_vz = z1 @ (-g.k1 * z1 + g1 @ z2 + g1a @ x2) + z2 @ (
        -g.k2 * z2 - (g1 + g1a).T @ z1 + nu + v - delta2
    )
    # the cancellations of Eq. 75, written with the traces
    tr_w = np.trace(Wt.T @ np.outer(a, z2)) + g.kappa * np.trace(Wt.T @ Wh)
    tr_v = np.trace(Vt.T @ np.outer(x_nn, sp_hat.T @ Wh @ z2)) + g.kappa * np.trace(Vt.T @ Vh)
    eq76 = (
        -g.k1 * z1 @ z1 + z1 @ g1a @ x2d - g.k2 * z2 @ z2
        + g.kappa * (np.trace(Wt.T @ Wh) + np.trace(Vt.T @ Vh))  # tr(Zt^T Zhat), Z = diag(W, V)
        + z2 @ (w + v)
    )  # fmt: skip
    return (d_vz, d_vw, d_vv), (tr_w, tr_v), eq76, nu, v


@pytest.mark.parametrize("seed", range(25))
def test_r1_trace_cancellation_eq75_gives_eq76(seed):
    rng = np.random.default_rng(100 + seed)
    g, p = _random_problem(rng)
    (lz, lw, lv), nu_lib, v_lib = _lhs_pieces(g, p)
    (rz, rw, rv), (tr_w, tr_v), eq76, nu, v = _rhs_pieces(g, p)
    scale = max(abs(lz), abs(lw), abs(lv), abs(eq76), 1e-12)
    tol = RTOL * scale
    np.testing.assert_allclose(nu_lib, nu, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(v_lib, v, rtol=1e-12, atol=1e-15)
    # term by term: the weight terms of V2_dot are the traces of Eq. 75 ...
    assert abs(lw - rw) <= tol and abs(lw - tr_w) <= tol
    assert abs(lv - rv) <= tol and abs(lv - tr_v) <= tol
    assert abs(lz - rz) <= tol
    # ... and their sum with the z terms is Eq. 76
    assert abs((lz + lw + lv) - eq76) <= tol, (lz + lw + lv, eq76)
    # the identity is not vacuous: the trace terms do not vanish on their own
    assert abs(lw) > 1e-6 and abs(lv) > 1e-6


def test_r1_cancellation_fails_without_the_sigma_prime_term_of_eq69():
    """The cancellation needs Eq. 69's -sigma' Vhat^T x term: a W law without it leaves a trace
    term behind and misses Eq. 76 (the check has power)."""
    rng = np.random.default_rng(7)
    g, p = _random_problem(rng)
    (lz, lw, lv), _, _ = _lhs_pieces(g, p)
    _, _, eq76, _, _ = _rhs_pieces(g, p)
    Wh, Vh, x_nn, z2 = p["What"], p["Vhat"], p["x_nn"], p["z2"]
    Wt = p["W"] - Wh
    s_hat = logistic(Vh.T @ x_nn)
    sigma_hat = np.concatenate([[1.0], s_hat])
    wdot_bad = -g.gamma_w * (np.outer(sigma_hat, z2) + g.kappa * Wh)  # no sigma' Vhat^T x term
    d_vw_bad = -np.trace(Wt.T @ wdot_bad) / g.gamma_w
    assert abs((lz + d_vw_bad + lv) - eq76) > 1e-6 * max(abs(eq76), 1.0)


def test_gains_of_the_proof_are_the_papers():
    """The identities above run with the paper's structure: k1 = 3, k2 = 8 (Theorem 1)."""
    g = BacksteppingGains()
    assert (g.k1, g.k2) == (3.0, 8.0)
    a = AdaptiveGains()
    assert (a.k1, a.k2, a.kappa, a.k_v, a.eps, a.z_m, a.gamma_w, a.gamma_v) == (
        3.0, 8.0, 0.2, 0.153, 0.001, 0.6142, 30.0, 30.0)  # fmt: skip
    assert replace(Adaptive(), hidden=10).shapes == ((11, 3), (7, 10))


# -- the closed-loop assembly: one step by hand ---------------------------------------------------
def np_filter_step(xf, r, omega, zeta, dt):
    """The command filter over dt with r held (docs/theory/derivations.md, the command filter), by SciPy's expm."""
    from scipy.linalg import expm

    a = np.array([[0, 1, 0], [0, 0, 1], [-(omega**3), -(2 * zeta + 1) * omega**2,
                  -(2 * zeta + 1) * omega]])  # fmt: skip
    m = np.zeros((4, 4))
    m[:3, :3], m[:3, 3] = a, [0.0, 0.0, omega**3]
    e = expm(m * dt)
    xs = xf.reshape(3, 3, order="F")
    return (e[:3, :3] @ xs + np.outer(e[:3, 3], r)).ravel(order="F")


def np_autothrottle(kp, ki, v_ref, vt, integral, trim):
    err = v_ref - vt
    raw = trim + kp * err + ki * integral
    saturated = (raw >= 1.0 and err > 0) or (raw <= 0.0 and err < 0)
    return min(max(raw, 0.0), 1.0), 0.0 if saturated else err


def law_function(ctrl, factors, period, plant, forces=None, actuated=False):
    """(x, xf, state, u_prev, surfaces) -> (u, state rate, state step): the law as a black
    box."""
    x, xf = ca.SX.sym("x", NX), ca.SX.sym("xf", 9)
    st, u_prev = ca.SX.sym("s", ctrl.state_size()), ca.SX.sym("u_prev", 3)
    surf = ca.SX.sym("surfaces", 3)
    ctx = context(plant, x, xf, factors, u_prev, period, surf, forces, actuated)
    out = ctrl.law(ctx, st, ctrl.gains)
    step = out.state_step if out.state_step is not None else period * out.state_rate
    f = ca.Function("law", [x, xf, st, u_prev, surf], [out.u, out.state_rate, step])
    return lambda *a: [np.asarray(o, float).ravel() for o in f(*a)]


SENSOR_GROUPS = {
    "rates": [X.P, X.Q, X.R],
    "attitude": [X.PHI, X.THETA, X.PSI],
    "air_angles": [X.ALPHA, X.BETA],
    "airspeed": [X.VT],
    "surfaces": [13, 14, 15],
}
"""channel groups of the sensor model (module docstring of flightctl.sim.sensors)"""  # fmt: skip


def np_measure(sensors, levels, dt, truth16, noise, memory):
    """y = [x; surfaces] + bias + (N / sqrt(dt)) n, N the noise density, delayed by whole
    steps, then a first-order filter (exact over a step): (what the controller sees, the
    sensor memory's next value)."""
    std, bias = np.zeros(16), np.zeros(16)
    for i, idx in enumerate(SENSOR_GROUPS.values()):
        std[idx], bias[idx] = levels[i] / np.sqrt(dt), levels[len(SENSOR_GROUPS) + i]
    tau = levels[2 * len(SENSOR_GROUPS)]
    y = truth16 + bias + std * noise
    d = sensors.delay_steps
    used, nxt = y, []
    if d:
        used = memory[:16]  # the oldest entry of the register
        nxt.append(np.concatenate([memory[16 : 16 * d], y]))
    if sensors.filtered:
        a = np.exp(-dt / tau)
        used = a * memory[16 * d :] + (1 - a) * used
        nxt.append(used)
    return used, np.concatenate(nxt) if nxt else np.zeros(0)


def reference_step(cfg: ClosedLoopConfig, z, r, rp, truth: F16, noise=None):
    """One closed-loop step of ``cfg`` from ``z`` written out from the module docstring of
    ``closed_loop``: RK4 of the truth (V_dot = 0 when frozen), the filter exact at t, t + dt/2,
    t + dt, the law inside every stage (continuous) or at phase 0 and held (sampled), through
    the sensors if any."""
    lay, dt = Layout.of(cfg), cfg.dt_s
    ctrl = cfg.controller
    period = dt * cfg.control_period_steps
    law = law_function(ctrl, np.asarray(rp.moment_factors), period, loop_model(cfg),
                       np.asarray(rp.force_factors), cfg.actuators is not None)  # fmt: skip
    g = dict(zip(cfg.gain_names(), rp.gains, strict=True))
    om, ze = g["filter_omega_rps"], g["filter_zeta"]
    xf0 = z[lay.filter]
    filt = [xf0, np_filter_step(xf0, r, om, ze, dt / 2), np_filter_step(xf0, r, om, ze, dt)]
    lim = np.asarray(surface_limits_rad())
    u_last = z[lay.u_last]
    eff = np.asarray(rp.effectiveness)

    def control(x, xf, st, integral, surfaces):
        u, rate, step = law(x, xf, st, u_last, surfaces)
        u = np.clip(u, -lim, lim) if cfg.clip_surfaces else u
        if str(cfg.speed_mode.value) == "autothrottle":
            thr, idot = np_autothrottle(g["autothrottle_kp_per_fps"],
                                        g["autothrottle_ki_per_fps_s"], rp.v_ref_fps, x[X.VT],
                                        integral, rp.throttle_trim)  # fmt: skip
        else:
            thr, idot = rp.throttle_trim, 0.0
        return u, thr, rate, step, idot

    tau = rp.actuator_tau_s
    rate_lim = None if cfg.actuators is None else np.asarray(cfg.actuators.rate_limits_rps)

    def plant_rate(zz, u, thr):
        """d/dt of [plant; actuators] with the command u held (module docstring of actuators:
        d(delta)/dt = clip((clip(cmd, +-pos) - delta) / tau, +-rate))."""
        x = zz[pl]
        surf = u if cfg.actuators is None else zz[ac]
        xd = np.asarray(truth.derivative(ca.DM(x), ca.DM([thr, *(eff * surf)])), float).ravel()
        if str(cfg.speed_mode.value) == "frozen_v":
            xd[X.VT] = 0.0
        d = np.zeros_like(zz)
        d[pl] = xd
        if cfg.actuators is not None:
            d[ac] = np.clip((np.clip(u, -lim, lim) - zz[ac]) / tau, -rate_lim, rate_lim)
        return d, xd

    pl, ac, cs, it = lay.plant, lay.actuators, lay.controller, lay.integral
    zn = z.copy()
    if str(cfg.control_mode.value) == "continuous":

        def f(zz, stage):
            surf = zz[ac] if cfg.actuators is not None else u_last
            u, thr, rate, _, idot = control(zz[pl], filt[stage], zz[cs], zz[it][0], surf)
            d, xd = plant_rate(zz, u, thr)
            d[cs], d[it] = rate, idot
            return d, u, thr, xd

        k1, u, thr, xd = f(z, 0)
        seen = z[pl]
        k2 = f(z + dt / 2 * k1, 1)[0]
        k3 = f(z + dt / 2 * k2, 1)[0]
        k4 = f(z + dt * k3, 2)[0]
        zn = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        zn[lay.phase] = z[lay.phase]
    else:
        phase = z[lay.phase][0]
        surf = z[ac] if cfg.actuators is not None else u_last
        seen = z[pl]
        if cfg.sensors is not None:
            used, memory = np_measure(
                cfg.sensors,
                np.asarray(rp.sensor_levels),
                dt,
                np.concatenate([z[pl], surf]),
                noise,
                z[lay.sensors],
            )
            seen, surf = used[:13], used[13:]  # fmt: skip
        u, thr, rate, step, idot = control(seen, xf0, z[cs], z[it][0], surf)
        if phase >= 0.5:
            u, thr = u_last, z[lay.throttle_held][0]
        k1, xd = plant_rate(z, u, thr)
        k2 = plant_rate(z + dt / 2 * k1, u, thr)[0]
        k3 = plant_rate(z + dt / 2 * k2, u, thr)[0]
        k4 = plant_rate(z + dt * k3, u, thr)[0]
        zn = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        zn[cs], zn[it] = z[cs], z[it]
        if phase < 0.5:
            zn[cs] = z[cs] + step
            zn[it] = z[it] + period * idot
        zn[lay.phase] = 0.0 if phase + 1 >= cfg.control_period_steps else phase + 1
        if cfg.sensors is not None:
            zn[lay.sensors] = memory
    zn[lay.filter] = filt[2]
    zn[lay.u_last] = u
    zn[lay.throttle_held] = thr
    return zn, u, thr, xd, seen


def loop_model(cfg: ClosedLoopConfig) -> F16:
    """The controller's model of a loop: its model aero and atmosphere, nominal parameters."""
    return F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere,
               params=f16_params(inertia_constants="exact"))  # fmt: skip


def _np_det_g1(x):
    a, b, ph, th = x[X.ALPHA], x[X.BETA], x[X.PHI], x[X.THETA]
    return -(np.cos(a) + np.tan(th) * (np.sin(a) * np.cos(ph) + np.tan(b) * np.sin(ph)))


@dataclass(frozen=True)
class _EchoGains(GainSet):
    k: float = gain(0.5, "-", "echo gain")


@dataclass(frozen=True)
class _Echo(Controller):
    """A law that reads what the paper's laws do not: the surfaces' positions, the previous
    command and an initial state taken from x0 and u0 (the loop must pass all three)."""

    name = "test-echo"
    diagnostic_names = ("echo",)
    gains: _EchoGains = field(default_factory=_EchoGains)

    def state_size(self):
        return 2

    def initial_state(self, x0=None, u0=None):
        return np.zeros(2) if x0 is None or u0 is None else np.array([x0[X.ALPHA], u0[1]])

    def law(self, ctx, state, gains):
        x1 = ca.vertcat(ctx.x[X.ALPHA], ctx.x[X.BETA], ctx.x[X.PHI])
        u = gains.k * ctx.surfaces + 0.1 * (x1 - ctx.ref.x1d) + 0.01 * state[0] - 0.2 * ctx.u_prev
        rate = ca.vertcat(ctx.surfaces[0] - state[0], ctx.u_prev[2] + 0.5 * state[1])
        return ControlOutput(u=u, state_rate=rate, diagnostics={"echo": ctx.surfaces[1]})


_STEP_CASES = {
    "backstepping continuous frozen_v": (dict(controller="backstepping",
        control_mode="continuous", speed_mode="frozen_v"), {}),
    "adaptive continuous autothrottle": (dict(controller="adaptive", control_mode="continuous"),
        {"effectiveness": (0.8, 1.1, 0.9)}),
    "adaptive sampled/2 phase 0": (dict(controller="adaptive", control_period_steps=2), {}),
    "adaptive sampled/2 phase 1": (dict(controller="adaptive", control_period_steps=2),
        {"phase": 1.0}),
    "adaptive states+u sampled": (dict(controller=("adaptive", {"inputs": "states+u"})), {}),
    "adaptive states+u continuous": (dict(controller=("adaptive", {"inputs": "states+u",
        "form": "R2"}), control_mode="continuous"), {}),
    "backstepping sampled, force-model error": (dict(controller="backstepping"),
        {"forces": (0.1, -0.15, 0.08, 0.06)}),
    "adaptive hedged sampled actuators, force-model error": (dict(controller=("adaptive",
        {"protection": "hedged"}), actuators=Actuators()), {"forces": (-0.1, 0.1, -0.05, -0.04)}),
    "two-timescale sampled fixed throttle": (dict(controller="two-timescale",
        speed_mode="fixed_throttle"), {"plant": (620.0, 9000.0, 60000.0, 61000.0, 900.0, 0.3)}),
    "backstepping sampled actuators": (dict(controller="backstepping", actuators=Actuators(),
        speed_mode="frozen_v"), {"tau": 0.06}),
    "adaptive continuous actuators": (dict(controller="adaptive", actuators=Actuators(),
        control_mode="continuous"), {"tau": 0.04, "effectiveness": (1.2, 0.7, 1.0)}),
    "backstepping table truth, S&L atmosphere": (dict(controller="backstepping",
        plant_aero=TableAero(), atmosphere=StevensLewisADC()), {}),
    "two-timescale continuous, table model": (dict(controller="two-timescale",
        model_aero=TableAero(), control_mode="continuous"), {}),
    "echo continuous actuators": (dict(controller=_Echo(), actuators=Actuators(),
        control_mode="continuous"), {}),
    "echo sampled": (dict(controller=_Echo()), {}),
    "echo continuous": (dict(controller=_Echo(), control_mode="continuous"), {}),
    "echo sampled actuators, sensors with delay and filter": (dict(controller=_Echo(),
        actuators=Actuators(), sensors=Sensors(delay_steps=2, filtered=True),
        sensor_levels=SensorLevels(noise_rates=0.01, noise_attitude=0.002, noise_air_angles=0.003,
            noise_airspeed=2.0, noise_surfaces=0.004, bias_rates=0.001, bias_attitude=-0.002,
            bias_air_angles=0.0005, bias_airspeed=-1.5, bias_surfaces=0.003, tau_s=0.03)), {}),
    "adaptive sampled/2, plain sensors": (dict(controller="adaptive", control_period_steps=2,
        actuators=Actuators(), sensors=Sensors()), {}),
}  # fmt: skip


@pytest.mark.parametrize("case", list(_STEP_CASES))
def test_one_closed_loop_step_against_the_loop_written_by_hand(adaptive_run, case):
    from flightctl.sim.closed_loop import RunParams

    kwargs, extra = _STEP_CASES[case]
    kwargs = dict(kwargs)
    name = kwargs.pop("controller")
    if isinstance(name, tuple):
        ctrl = make(name[0], **name[1])
    else:
        ctrl = make(name) if isinstance(name, str) else name
    if "k2" in ctrl.gains.names():
        ctrl = ctrl.with_gains(k2=9.5)
    cfg = ClosedLoopConfig(controller=ctrl, **kwargs)
    cfg = cfg.with_gains(
        {
            "filter_omega_rps": 3.7,
            "filter_zeta": 0.9,
            "autothrottle_kp_per_fps": 0.03,
            "autothrottle_ki_per_fps_s": 0.008,
        }
    )
    lay = Layout.of(cfg)
    src = adaptive_run
    slay = Layout.of(src.cfg)
    k = int(round(1.3 / cfg.dt_s))
    z = np.zeros(lay.size)
    z[lay.plant] = src.z[slay.plant, k]
    z[lay.plant][X.VT] = 493.0  # off the reference: the autothrottle acts
    z[lay.filter] = src.z[slay.filter, k]
    if lay.controller.stop - lay.controller.start == slay.controller.stop - slay.controller.start:
        z[lay.controller] = src.z[slay.controller, k]
    elif isinstance(ctrl, Adaptive):
        z[lay.controller] = _random_weights(ctrl, np.random.default_rng(9))
    else:
        z[lay.controller] = np.random.default_rng(9).normal(0.0, 0.1, ctrl.state_size())
    z[lay.integral] = 3.0
    z[lay.u_last] = src.z[slay.u_last, k] + 0.01
    z[lay.throttle_held] = 0.21
    z[lay.phase] = extra.get("phase", 0.0)
    if cfg.actuators is not None:
        z[lay.actuators] = z[lay.u_last] + [0.002, 0.3, -0.004]  # aileron: rate-limited
    r = np.radians([8.0, 1.0, 30.0])
    plant_params = extra.get("plant", ())
    sensor = {}
    if cfg.sensors is not None:
        sensor["sensor_levels"] = tuple(cfg.sensor_levels.vector())
        n_mem = lay.sensors.stop - lay.sensors.start
        z[lay.sensors] = np.random.default_rng(12).normal(0.0, 0.02, n_mem) + np.tile(
            np.concatenate([z[lay.plant], z[lay.actuators]]), n_mem // 16
        )
    rp = RunParams(v_ref_fps=500.0, throttle_trim=src.throttle, gains=tuple(cfg.gain_vector()),
                   moment_factors=tuple(src.factors), plant_params=plant_params,
                   effectiveness=extra.get("effectiveness", (1.0, 1.0, 1.0)),
                   actuator_tau_s=extra.get("tau", 0.05),
                   force_factors=extra.get("forces", (0.0,) * 4), **sensor)  # fmt: skip
    truth = F16(aero=cfg.plant_aero, atmosphere=cfg.atmosphere,
                params=f16_params(inertia_constants="exact"))  # fmt: skip
    if plant_params:
        names = ("mass_slug", "ixx_slug_ft2", "iyy_slug_ft2", "izz_slug_ft2", "ixz_slug_ft2", "xcg")
        truth = replace(truth, params=replace(truth.params, **dict(zip(names, plant_params))))
    noise = np.random.default_rng(11).normal(0.0, 1.0, 16) if cfg.sensors is not None else None
    want, u, thr, xd, seen = reference_step(cfg, z, r, rp, truth, noise)
    r_in = r if noise is None else np.concatenate([r, noise])
    zn, out = run_step(cfg)(z, r_in, rp.vector())
    zn, out = np.asarray(zn, float).ravel(), np.asarray(out, float).ravel()
    names = ["plant", "filter", "controller", "integral", "u_last", "throttle_held", "phase"]
    for name in names + (["actuators"] if cfg.actuators else []) + (["sensors"] if cfg.sensors
                                                                   else []):  # fmt: skip
        sl = getattr(lay, name)
        np.testing.assert_allclose(zn[sl], want[sl], rtol=1e-10, atol=1e-12, err_msg=name)
    # outputs: surfaces, throttle, det g1 (Lemma 1), the g2 ratio, x1 rates, diagnostics
    o = dict(zip(cfg.output_names(), out, strict=True))
    np.testing.assert_allclose([o["de_cmd"], o["da_cmd"], o["dr_cmd"]], u, rtol=1e-12, atol=1e-15)
    assert o["throttle"] == pytest.approx(thr, rel=1e-12)
    # the monitors are evaluated at what the controller sees (the measured state)
    assert o["det_g1"] == pytest.approx(_np_det_g1(seen), rel=1e-12)
    # the g2 monitor is the controller's model's (modeled moments, nominal parameters)
    g2 = split_numbers(loop_model(cfg), seen, ca.DM(rp.moment_factors))["g2"]
    ratio = abs(np.linalg.det(g2)) / np.prod(np.linalg.norm(g2, axis=0))
    assert o["g2_ratio"] == pytest.approx(ratio, rel=1e-10)
    np.testing.assert_allclose([o["alpha_dot"], o["beta_dot"], o["phi_dot"]], xd[I1], rtol=1e-10)
    if "weight_norm" in o:  # the weights lead the state (a hedge's xi follows them)
        n_w = getattr(cfg.controller, "n_weights", lay.controller.stop - lay.controller.start)
        weights = z[lay.controller][:n_w]
        assert o["weight_norm"] == pytest.approx(np.linalg.norm(weights), rel=1e-12)
    if "echo" in o:  # the surfaces' positions the law was given
        assert o["echo"] == pytest.approx(_echo_seen_surfaces(cfg, z, lay, rp, noise)[1], rel=1e-12)


def _echo_seen_surfaces(cfg, z, lay, rp, noise):
    surf = z[lay.actuators] if cfg.actuators is not None else z[lay.u_last]
    if cfg.sensors is not None:
        used, _ = np_measure(
            cfg.sensors,
            np.asarray(rp.sensor_levels),
            cfg.dt_s,
            np.concatenate([z[lay.plant], surf]),
            noise,
            z[lay.sensors],
        )
        surf = used[13:]  # fmt: skip
    return surf


def test_a_law_with_bad_outputs_is_refused_when_the_loop_is_built():
    from flightctl.sim.closed_loop import build_step

    @dataclass(frozen=True)
    class BadU(Backstepping):
        name = "test-bad-u"

        def law(self, ctx, state, gains):
            out = super().law(ctx, state, gains)
            return replace(out, u=out.u[:2])

    @dataclass(frozen=True)
    class BadDiag(Backstepping):
        name = "test-bad-diag"

        def law(self, ctx, state, gains):
            return replace(super().law(ctx, state, gains), diagnostics={"other": ca.SX(0)})

    @dataclass(frozen=True)
    class BadRate(Backstepping):
        name = "test-bad-rate"

        def law(self, ctx, state, gains):
            return replace(super().law(ctx, state, gains), state_rate=ca.SX.zeros(2))

    @dataclass(frozen=True)
    class NoneRate(Backstepping):
        name = "test-none-rate"

        def law(self, ctx, state, gains):
            return replace(super().law(ctx, state, gains), state_rate=None)

    @dataclass(frozen=True)
    class RowRate(Backstepping):
        """A law with two states, its rate given as a row: the loop takes it as a column."""

        name = "test-row-rate"

        def state_size(self):
            return 2

        def law(self, ctx, state, gains):
            out = super().law(ctx, state, gains)
            return replace(out, state_rate=ca.horzcat(ctx.x[X.ALPHA], 2.0 * state[1]))

    # a static law may leave state_rate out, and a row rate is taken as a column
    z = np.zeros(Layout.of(ClosedLoopConfig()).size)
    z[X.VT], z[X.ALT], z[X.POWER] = 500.0, 10000.0, 13.0
    r, p = np.zeros(3), ClosedLoopConfig().gain_vector()
    from flightctl.sim.closed_loop import RunParams

    rp = RunParams(v_ref_fps=500.0, throttle_trim=0.1, gains=tuple(p)).vector()
    want = np.asarray(run_step(ClosedLoopConfig())(z, r, rp)[0]).ravel()
    got = np.asarray(run_step(ClosedLoopConfig(controller=NoneRate()))(z, r, rp)[0]).ravel()
    np.testing.assert_array_equal(got, want)
    cfg = ClosedLoopConfig(controller=RowRate(), control_mode="continuous")
    lay = Layout.of(cfg)
    z2 = np.zeros(lay.size)
    z2[lay.plant] = z[:13]
    z2[lay.controller] = [0.0, 1.0]
    zn = np.asarray(run_step(cfg)(z2, r, rp)[0]).ravel()
    assert zn[lay.controller][1] == pytest.approx(np.exp(2.0 * cfg.dt_s), rel=1e-9)  # RK4 of e^2t

    with pytest.raises(ValueError, match="'test-bad-u': law must return u of shape 3x1"):
        build_step(ClosedLoopConfig(controller=BadU()))
    with pytest.raises(ValueError, match=r"'test-bad-diag': law reports diagnostics \['other'\], "
                       r"declared \['lyapunov_v1'\]"):  # fmt: skip
        build_step(ClosedLoopConfig(controller=BadDiag()))
    with pytest.raises(ValueError, match="'test-bad-rate': state_rate has 2 entries, "
                       "state_size.. is 0"):  # fmt: skip
        build_step(ClosedLoopConfig(controller=BadRate()))


@pytest.mark.parametrize("with_actuators", [False, True])
def test_layout_and_initial_state_are_the_documented_ones(with_actuators):
    """Module docstring of closed_loop: plant (13) | actuators (3) | filter (9, per channel
    [x1d, x1d_dot, x1d_ddot]) | controller | integral | last command (3) | throttle | phase."""
    from flightctl.sim.closed_loop import initial_state

    ctrl = Adaptive(hidden=2)
    cfg = ClosedLoopConfig(controller=ctrl, actuators=Actuators() if with_actuators else None)
    lay = Layout.of(cfg)
    na = 3 if with_actuators else 0
    n = ctrl.state_size()
    want = {
        "plant": (0, 13), "actuators": (13, 13 + na), "filter": (13 + na, 22 + na),
        "controller": (22 + na, 22 + na + n), "integral": (22 + na + n, 23 + na + n),
        "u_last": (23 + na + n, 26 + na + n), "throttle_held": (26 + na + n, 27 + na + n),
        "phase": (27 + na + n, 28 + na + n),
    }  # fmt: skip
    for name, (a, b) in want.items():
        sl = getattr(lay, name)
        assert (sl.start, sl.stop) == (a, b), name
    assert lay.size == 28 + na + n
    if hasattr(lay, "sensors"):  # no sensors: an empty slice at the end
        assert (lay.sensors.start, lay.sensors.stop) == (lay.size, lay.size)
    x0 = np.arange(1.0, 14.0) / 10
    u0 = np.array([-0.03, 0.01, 0.02])
    z0 = initial_state(cfg, x0, u0, 0.42)
    assert z0.shape == (lay.size,)
    np.testing.assert_array_equal(z0[lay.plant], x0)
    np.testing.assert_array_equal(z0[lay.actuators], u0 if with_actuators else [])
    filt = np.zeros(9)
    filt[0::3] = x0[I1]  # at rest on x1(0)
    np.testing.assert_array_equal(z0[lay.filter], filt)
    np.testing.assert_array_equal(z0[lay.controller], ctrl.initial_state())
    np.testing.assert_array_equal(z0[lay.integral], 0.0)
    np.testing.assert_array_equal(z0[lay.u_last], u0)
    np.testing.assert_array_equal(z0[lay.throttle_held], 0.42)
    np.testing.assert_array_equal(z0[lay.phase], 0.0)
    assert initial_state(cfg, x0, u0)[lay.throttle_held][0] == 0.0


@pytest.mark.parametrize("sensors", [Sensors(), Sensors(delay_steps=3, filtered=True)])
def test_initial_state_passes_x0_u0_to_the_law_and_rests_the_sensors(sensors):
    from flightctl.sim.closed_loop import initial_state

    cfg = ClosedLoopConfig(controller=_Echo(), actuators=Actuators(), sensors=sensors)
    lay = Layout.of(cfg)
    x0 = np.arange(1.0, 14.0) / 10
    u0 = np.array([-0.03, 0.01, 0.02])
    z0 = initial_state(cfg, x0, u0, 0.3)
    np.testing.assert_array_equal(z0[lay.controller], [x0[X.ALPHA], u0[1]])
    n = sensors.delay_steps + int(sensors.filtered)
    assert lay.sensors.stop - lay.sensors.start == 16 * n and lay.size == lay.sensors.stop
    np.testing.assert_array_equal(z0[lay.sensors], np.tile(np.concatenate([x0, u0]), n))


def test_the_run_starts_from_the_trim(bs_run):
    """The paper's run starts trimmed: filter at rest on the trimmed x1, the trim deflections as
    the last command, and the closed loop keeps alpha on the trim value until the step."""
    lay = Layout.of(bs_run.cfg)
    z0 = bs_run.z[:, 0]
    x0 = z0[lay.plant]
    np.testing.assert_array_equal(z0[lay.filter][0::3], x0[I1])
    np.testing.assert_array_equal(z0[lay.filter][1::3], 0.0)
    assert np.degrees(x0[X.ALPHA]) == pytest.approx(2.659, abs=2e-3)
    np.testing.assert_allclose(np.degrees(z0[lay.u_last]), [-1.7, 0, 0], atol=0.05)
    k1s = int(round(1.0 / bs_run.cfg.dt_s))
    assert np.max(np.abs(bs_run.z[X.ALPHA, :k1s] - x0[X.ALPHA])) < np.radians(0.1)
