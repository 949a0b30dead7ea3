"""Exact sensitivities of a run: the reverse-mode gradient equals central differences, the
compiled function equals the virtual machine, and the cost equals the same cost computed in
NumPy from the flown trajectory."""

import casadi as ca
import numpy as np
import pytest

from flightctl.control.registry import make, tracking_names
from flightctl.metrics.effort import rms_surface_rate_dps
from flightctl.model.actuators import Actuators
from flightctl.model.state import X
from flightctl.sim import compile as compile_mod
from flightctl.sim.closed_loop import (
    ClosedLoopConfig,
    Layout,
    build_step,
    filter_coefficients,
    n_run_params,
    param_slices,
)
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.sensitivity import (
    OUTPUTS,
    VALUE_NAMES,
    CostWeights,
    _cost_update,
    _final_values,
    cost_states_initial,
    evaluate,
    trajectory_values,
)
from flightctl.sim.simulate import setup_run, simulate
from flightctl.uncertainty.modeling_error import paper
from tests.control._policy import random_policy

RTOL_FD = 1e-5
"""the issue's tolerance: gradient against central differences, relative"""
FD_STEP_REL = 1e-6
"""central-difference step, relative to the gain. The cost of a run is smooth only piecewise:
the autothrottle's anti-windup switch (the throttle reaches 0 in the paper's descent) and the
surface clip act at whole steps, so a step that moves a switch by one sample sees a small jump
(at 1e-4 it does on the 20 s run: d cost / d filter_omega_rps off by 3.5e-4). At 1e-6 no
switch moves, truncation is ~1e-12 and rounding ~1e-10 relative."""
FD_STEP_REL_BY_GAIN = {"eps": 1e-4}
"""gains whose effect on the run is too small for FD_STEP_REL. The robust term's eps (0.001
rad/s^2) moves the outputs by about 1e-5 of themselves per unit of relative change (adaptive
CFB's 20 s run: d ln deflection / d ln eps = -1.2e-5), so a 1e-6 step changes them by ~1e-11
relative, and the 20 s run's own rounding (~11 eps of the output, past the 10 eps the noise
term allows) is a 2e-4 error of the central difference (-0.0011643048 where forward-mode AD of
the same run, an independent method, gives -0.0011645364 and reverse mode -0.0011645364). At
1e-4 the central difference is -0.0011645373 (Richardson over 1e-4 and 3e-4: -0.0011645372),
truncation ~1e-10 relative, and no switch moves (cost, effort and deflection within 8e-7)."""
SHORT_S = 3.0
"""the default suite flies 3 s of the paper's manoeuvre (the bank step at 1 s included)"""
WEIGHTS = CostWeights(smooth_max_per_deg=0.5)
"""every term of the cost switched on"""

HANDFUL = {
    "backstepping": ("k1", "k2", "filter_omega_rps", "filter_zeta"),
    "adaptive": ("k1", "k2", "kappa", "gamma_w", "eps", "filter_omega_rps"),
    "two-timescale": ("k1", "k2", "filter_omega_rps"),
    "gcas": ("k_de_alpha", "k_de_xi_nz", "k_da_p", "k_dr_r", "filter_omega_rps"),
}
"""a handful of gains per controller (another registered controller: its own gains and the
filter's omega)"""


POLICY_SEED = 4
"""the random network of policy-residual's run (a learned residual on backstepping)"""


def _setup(name, duration_s, tmp_path=None):
    options = {}
    if name == "policy-residual":  # its residual is a network of a file: a random one
        options["weights"] = str(random_policy(tmp_path / "policy.npz", seed=POLICY_SEED))
    ctrl = make(name, **options)
    # a controller that reads the surface positions flies with the actuator model
    act = Actuators() if getattr(ctrl, "requires_actuators", False) else None
    cfg = ClosedLoopConfig(controller=ctrl, actuators=act)
    return cfg, setup_run(cfg, paper_scenario(), paper(), duration_s=duration_s)


def _check_against_central_differences(cfg, setup, gains, compiled):
    p = setup.params.vector()
    sl = param_slices(cfg)["gains"]
    all_names = cfg.gain_names()
    res = evaluate(cfg, setup.z0, setup.commands, p, WEIGHTS, OUTPUTS, compiled=compiled)
    bad = []
    for g in gains:
        i = all_names.index(g)
        h = FD_STEP_REL_BY_GAIN.get(g, FD_STEP_REL) * abs(p[sl][i])
        plus, minus = p.copy(), p.copy()
        plus[sl.start + i] += h
        minus[sl.start + i] -= h
        fp = evaluate(cfg, setup.z0, setup.commands, plus, WEIGHTS, OUTPUTS, compiled=compiled)
        fm = evaluate(cfg, setup.z0, setup.commands, minus, WEIGHTS, OUTPUTS, compiled=compiled)
        for out in OUTPUTS:
            fd = (fp.values[out][0] - fm.values[out][0]) / (2 * h)
            ad = res.gradients[out][0][i]
            rel = abs(ad - fd) / abs(fd)
            # the central difference's own rounding error, ~eps |f| / h: it dominates for a
            # derivative that is tiny next to its output (d deflection / d eps ~ 4e-4)
            fd_noise = 10 * np.finfo(float).eps * abs(res.values[out][0]) / h
            if not abs(ad - fd) <= RTOL_FD * abs(fd) + fd_noise:
                bad.append(
                    f"d {out} / d {g}: reverse mode {ad:.10g}, central differences {fd:.10g} (rel {rel:.1e})"
                )
    return bad


@pytest.mark.parametrize("name", tracking_names())
def test_gradient_equals_central_differences_for_every_controller(name, tmp_path):
    cfg, setup = _setup(name, SHORT_S, tmp_path)
    gains = HANDFUL.get(name) or (*cfg.controller.gains.names(), "filter_omega_rps")
    bad = _check_against_central_differences(cfg, setup, gains, compiled=False)
    assert not bad, f"{name}:\n" + "\n".join(bad)


@pytest.mark.slow
@pytest.mark.parametrize("name", tracking_names())
def test_gradient_of_the_20s_paper_run_equals_central_differences_compiled(name, tmp_path):
    cfg, setup = _setup(name, None, tmp_path)
    gains = (*cfg.controller.gains.names(), "filter_omega_rps", "filter_zeta")
    bad = _check_against_central_differences(cfg, setup, gains, compiled=True)
    assert not bad, f"{name}:\n" + "\n".join(bad)


def _forward_mode(cfg, setup, directions):
    """d values / d params along ``directions`` (n_params x k) by CasADi's forward mode through
    the run rolled with ``mapaccum``: an engine independent of the adjoint's ``fold``."""
    cfg = cfg.structure()
    steps = setup.commands.shape[1]
    nz, c0 = Layout.of(cfg).size, cost_states_initial()
    step = build_step(cfg)
    zc = ca.SX.sym("zc", nz + c0.size)
    r = ca.SX.sym("r", step.size1_in(1))
    pe = ca.SX.sym("pe", step.size1_in(2))
    z_next, outs = step(zc[:nz], r, pe)
    c_next = _cost_update(cfg, WEIGHTS, steps, zc[:nz], z_next, outs[0:3], zc[nz:])
    g = ca.Function("g", [zc, r, pe], [ca.vertcat(z_next, c_next)])
    p_sx = ca.SX.sym("p", n_run_params(cfg))
    coeffs = ca.Function("coeffs", [p_sx], [filter_coefficients(cfg, p_sx)])
    z0, cmds = ca.MX.sym("z0", nz), ca.MX.sym("r", *setup.commands.shape)
    params, d = ca.MX.sym("p", p_sx.numel()), ca.MX.sym("d", p_sx.numel(), directions.shape[1])
    p_ext = ca.repmat(ca.vertcat(params, coeffs(params)), 1, steps)
    zcs = g.mapaccum("roll", steps)(ca.vertcat(z0, ca.DM(c0)), cmds, p_ext)
    vals = _final_values(WEIGHTS, steps, zcs[nz:, steps - 1])
    f = ca.Function("fwd", [z0, cmds, params, d], [ca.jtimes(vals, params, d)])
    return np.array(f(setup.z0, setup.commands, setup.params.vector(), directions))


@pytest.mark.parametrize("name", ["backstepping", "adaptive", "command-filtered-adaptive"])
def test_reverse_mode_equals_forward_mode(name):
    """The adjoint's gradient equals forward-mode AD of the same run (to rounding, unlike
    central differences): the second method at the exactness that a tiny derivative such as d
    deflection / d eps needs."""
    cfg, setup = _setup(name, 1.0)
    res = evaluate(
        cfg, setup.z0, setup.commands, setup.params.vector(), WEIGHTS, OUTPUTS, compiled=False
    )
    sl = param_slices(cfg)["gains"]
    directions = np.eye(n_run_params(cfg.structure()))[:, sl]
    fwd = _forward_mode(cfg, setup, directions)
    for out in OUTPUTS:
        np.testing.assert_allclose(
            res.gradients[out][0],
            fwd[VALUE_NAMES.index(out)],
            rtol=1e-9,
            atol=1e-15,
            err_msg=f"{name}: d {out} / d gains",
        )


@pytest.mark.parametrize("name", ["adaptive", "command-filtered-adaptive"])
def test_a_trimmed_start_has_a_rate_gradient_with_the_robust_term(name):
    """At a trimmed start the body rates are zero, where the robust term's norms have no
    derivative: the gradient is finite (before: sqrt's 0/0 made d cost / d z0 NaN in p, q, r),
    and for the adaptive law it is the mean of the two sides, as central differences are (the
    next test)."""
    cfg, setup = _setup(name, 0.5)
    p = setup.params.vector()
    res = evaluate(cfg, setup.z0, setup.commands, p, WEIGHTS, ("cost",), compiled=False)
    grad = res.state_gradients["cost"][0]
    assert np.all(np.isfinite(grad)), np.flatnonzero(~np.isfinite(grad))
    if name != "adaptive":
        # adaptive CFB: its cost has a kink in q at the trim, and the gradient is the derivative
        # of one side, not the central differences' mean of both (the next test)
        return
    bad = _z0_against_central_differences(cfg, setup, res, [(i, 1e-6) for i in (X.P, X.Q, X.R)])
    assert not bad, "\n".join(bad)


KINK_STEP = 2e-6
"""step of the one-sided differences across the trimmed start's kink (second order: each side
from f(0), f(+-h), f(+-2h)); their truncation is ~1e-8 of the derivative here, the run's
rounding ~1e-9"""


def _one_sided_derivatives(cfg, setup, i, h):
    """(left, right) derivatives of the cost in z0[i] by second-order one-sided differences,
    and the central difference at step h/2."""
    p = setup.params.vector()

    def cost(d):
        z = setup.z0.copy()
        z[i] += d
        return evaluate(cfg, z, setup.commands, p, WEIGHTS, ("cost",), compiled=False).values[
            "cost"
        ][0]

    f0 = cost(0.0)
    right = (-3 * f0 + 4 * cost(h) - cost(2 * h)) / (2 * h)
    left = (3 * f0 - 4 * cost(-h) + cost(-2 * h)) / (2 * h)
    central = (cost(h / 2) - cost(-h / 2)) / h
    return left, right, central


@pytest.mark.parametrize(
    "name, side", [("adaptive", "mean"), ("command-filtered-adaptive", "right")]
)
def test_the_robust_term_puts_a_kink_at_a_trimmed_start_and_the_gradient_takes_a_side(name, side):
    """The robust term's gain xi = k_v (Z_M + |Zhat|) (|x1| + |x2|) (Eq. 61) has a kink where the
    body rates x2 are zero, and it reaches the run wherever the signal it multiplies is not zero
    there. At a trimmed start the cost is then not differentiable in the initial rates: the
    left and right derivatives in q differ, central differences give their mean, and the exact
    gradient gives the derivative that the norm's value at the point selects. The adaptive law's
    signal z2 is non-zero at t = 0, where the rates are exactly 0 and the norm's derivative is
    taken as 0: the mean. Adaptive CFB's v2 is 0 at t = 0 (the filters start at the trim) but
    not after the first step, when the rates are still the trim's rounding residual (the
    surfaces lag u0 by the second-order filter): there the norm's derivative is x2 / |x2|, the
    residual's direction, and along q it is +1: the right side. (The gains' gradient has no
    such kink: no gain moves the rates off their residual at those steps.)"""
    cfg, setup = _setup(name, 0.5)
    p = setup.params.vector()
    res = evaluate(cfg, setup.z0, setup.commands, p, WEIGHTS, ("cost",), compiled=False)
    ad = res.state_gradients["cost"][0][X.Q]
    left, right, central = _one_sided_derivatives(cfg, setup, X.Q, KINK_STEP)
    numbers = f"gradient {ad:.10g}, left {left:.10g}, right {right:.10g}, central {central:.10g}"
    # a kink: the sides differ (0.011 % of the derivative for the adaptive law, 0.059 % for
    # adaptive CFB), far beyond the differences' own error
    assert abs(right - left) > 5e-5 * abs(ad), numbers
    # central differences average the two sides
    assert central == pytest.approx((left + right) / 2, rel=1e-6), numbers
    # the exact gradient is the derivative of one side (or, for a norm at exactly 0, the mean)
    want = {"mean": (left + right) / 2, "right": right, "left": left}[side]
    assert ad == pytest.approx(want, rel=1e-6), numbers
    if name == "command-filtered-adaptive":
        # the side is the residual's: after the first step the rates are at rounding level and
        # q > 0 dominates them, while the compensated error the robust term acts on is not 0
        traj = simulate(cfg, modeling_error=paper(), duration_s=0.01, compiled=False)
        rates = traj.states[1, [X.P, X.Q, X.R]]
        assert np.all(np.abs(rates) < 1e-15) and rates[1] > 1e3 * max(abs(rates[0]), abs(rates[2]))
        assert traj.diagnostics["lyapunov_compensated"][1] > 1e-8


def test_compiled_function_equals_the_virtual_machine():
    if compile_mod.c_compiler() is None:
        pytest.skip("no C compiler")
    # the default weights: the function the tuning tests compile (one compilation for both)
    cfg, setup = _setup("backstepping", SHORT_S)
    p = setup.params.vector()
    w = CostWeights()
    c = evaluate(cfg, setup.z0, setup.commands, p, w, OUTPUTS, compiled=True)
    v = evaluate(cfg, setup.z0, setup.commands, p, w, OUTPUTS, compiled=False)
    for k in VALUE_NAMES:
        np.testing.assert_allclose(c.values[k], v.values[k], rtol=1e-10, atol=1e-14, err_msg=k)
    for k in OUTPUTS:
        np.testing.assert_allclose(c.gradients[k], v.gradients[k], rtol=1e-9, atol=1e-14, err_msg=k)


@pytest.mark.parametrize("name", ["backstepping", "adaptive"])
def test_cost_equals_the_numpy_cost_of_the_flown_trajectory(name):
    cfg = ClosedLoopConfig(controller=make(name)).with_gains({"k2": 12.0})
    setup = setup_run(cfg, paper_scenario(), paper(), duration_s=SHORT_S)
    res = evaluate(cfg, setup.z0, setup.commands, setup.params.vector(), WEIGHTS, compiled=False)
    traj = simulate(cfg, modeling_error=paper(), duration_s=SHORT_S, compiled=False)
    want = trajectory_values(traj, WEIGHTS)
    bad = [
        f"{k}: compiled cost {res.values[k][0]:.12g}, NumPy {want[k]:.12g}"
        for k in VALUE_NAMES
        if not np.isclose(res.values[k][0], want[k], rtol=1e-9, atol=1e-13)
    ]
    assert not bad, "\n".join(bad)
    # the effort is exactly the effort metric of the README's fair comparison
    assert res.values["rms_surface_rate_dps"][0] == pytest.approx(
        rms_surface_rate_dps(traj), rel=1e-12
    )
    # and the smooth deflection bound is an upper bound of the exact largest deflection
    assert want["smooth_max_deflection_frac"] >= want["max_deflection_frac"]


def test_a_batch_of_runs_on_threads_equals_the_runs_one_by_one():
    cfg, setup = _setup("backstepping", 1.0)
    p = setup.params.vector()
    ps = np.column_stack([p, p, p])
    sl = param_slices(cfg)["gains"]
    ps[sl.start + 1, 1] = 12.0  # k2 of run 1
    ps[sl.start, 2] = 4.0  # k1 of run 2
    z0s = np.column_stack([setup.z0] * 3)
    cmds = np.hstack([setup.commands] * 3)
    batch = evaluate(cfg, z0s, cmds, ps, WEIGHTS, workers=2, compiled=False)
    for i in range(3):
        one = evaluate(cfg, setup.z0, setup.commands, ps[:, i], WEIGHTS, compiled=False)
        for k in OUTPUTS:
            np.testing.assert_array_equal(batch.gradients[k][i], one.gradients[k][0], err_msg=k)
            np.testing.assert_array_equal(batch.values[k][i], one.values[k][0], err_msg=k)
    assert batch.values["cost"][1] != batch.values["cost"][0]


def test_the_cost_gradient_alone_equals_its_row_of_the_full_jacobian():
    cfg, setup = _setup("backstepping", 1.0)
    p = setup.params.vector()
    full = evaluate(cfg, setup.z0, setup.commands, p, WEIGHTS, OUTPUTS, compiled=False)
    cost = evaluate(cfg, setup.z0, setup.commands, p, WEIGHTS, ("cost",), compiled=False)
    np.testing.assert_allclose(cost.gradients["cost"], full.gradients["cost"], rtol=1e-12)
    assert set(cost.gradients) == {"cost"}


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"rate_per_dps2": -1.0}, "rate_per_dps2 must be a finite number >= 0"),
        ({"limit_power": 3}, "limit_power must be an even whole number"),
        ({"error_per_deg2": (1.0, 1.0)}, "error_per_deg2 needs 3 finite weights"),
        ({"deflection_beta": 0.0}, "deflection_beta must be a positive number"),
    ],
)
def test_bad_cost_weights_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CostWeights(**kwargs)


def test_unknown_output_is_refused():
    cfg, setup = _setup("backstepping", 1.0)
    with pytest.raises(ValueError, match="choose one or more distinct of cost, effort, deflection"):
        evaluate(cfg, setup.z0, setup.commands, setup.params.vector(), outputs=("torque",))


def test_initial_state_gradient_equals_central_differences():
    """d cost / d z0 (the plant's initial airspeed, alpha, bank and roll rate) against central
    differences of the cost, on the short paper run with the modeling error. (Not the
    altitude: the run starts at 10,000 ft, a breakpoint of the thrust tables, where the
    derivative is one-sided.)"""
    cfg, setup = _setup("backstepping", SHORT_S)
    res = evaluate(
        cfg, setup.z0, setup.commands, setup.params.vector(), WEIGHTS, ("cost",), compiled=False
    )
    steps = ((0, 1e-4), (1, 1e-6), (3, 1e-6), (6, 1e-6))  # vt, alpha, phi, p
    bad = _z0_against_central_differences(cfg, setup, res, steps)
    assert not bad, "\n".join(bad)


def _z0_against_central_differences(cfg, setup, res, steps) -> list[str]:
    """The components (index, step) of d cost / d z0 in ``res`` that central differences of
    the cost do not confirm."""
    p = setup.params.vector()
    bad = []
    for i, h in steps:
        plus, minus = setup.z0.copy(), setup.z0.copy()
        plus[i] += h
        minus[i] -= h
        fp = evaluate(cfg, plus, setup.commands, p, WEIGHTS, ("cost",), compiled=False)
        fm = evaluate(cfg, minus, setup.commands, p, WEIGHTS, ("cost",), compiled=False)
        fd = (fp.values["cost"][0] - fm.values["cost"][0]) / (2 * h)
        ad = res.state_gradients["cost"][0][i]
        noise = 10 * np.finfo(float).eps * abs(res.values["cost"][0]) / h
        if not abs(ad - fd) <= RTOL_FD * abs(fd) + noise:
            bad.append(f"d cost / d z0[{i}]: reverse mode {ad:.10g}, central differences {fd:.10g}")
    return bad
