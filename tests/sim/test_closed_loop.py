"""The paper's controllers flying the F-16 (issue 3's closed-loop tests)."""

import dataclasses
import math

import numpy as np
import pytest

from flightctl.analysis.affine import split_terms
from flightctl.control.backstepping import Backstepping
from flightctl.control.neural import Adaptive
from flightctl.metrics.tracking import summary
from flightctl.model.state import X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.modes import SpeedMode
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, setup_run, simulate, to_trajectory, truth_plant
from flightctl.uncertainty.modeling_error import paper

TRACKING_DEG = 0.5  # issue 3: max |alpha, beta, phi error| below 0.5 deg with the exact model
DEG = 180.0 / math.pi


@pytest.fixture(scope="module")
def table1():
    return paper()


@pytest.fixture(scope="module")
def runs(table1):
    out = {}
    for ctrl in ("backstepping", "adaptive"):
        cfg = ClosedLoopConfig(controller=ctrl)
        out[ctrl, "exact"] = simulate(cfg)
        out[ctrl, "table1"] = simulate(cfg, modeling_error=table1)
    return out


@pytest.mark.parametrize("ctrl", ["backstepping", "adaptive"])
def test_exact_model_tracks_the_paper_manoeuvre(runs, ctrl):
    s = summary(runs[ctrl, "exact"])
    assert not s["diverged"], s["reason"]
    assert s["final_time_s"] == pytest.approx(20.0)
    for ch, err in s["max_abs_error_deg"].items():
        assert err < TRACKING_DEG, f"{ctrl}: max |{ch} error| = {err:.3f} deg"
    # The manoeuvre really happened: the bank angle reached the 50-deg command.
    assert np.max(runs[ctrl, "exact"].x1[:, 2]) * DEG > 49.0


def test_adaptive_bank_error_clearly_below_backstepping_with_table1_error(runs):
    ad = summary(runs["adaptive", "table1"])
    bs = summary(runs["backstepping", "table1"])
    assert not ad["diverged"] and not bs["diverged"]
    # The paper's Fig. 4 claim; "clearly" = at most 70 % of the backstepping error.
    assert ad["max_abs_error_deg"]["phi"] < 0.7 * bs["max_abs_error_deg"]["phi"], (ad, bs)
    # ... and the error really degrades backstepping (otherwise the comparison is empty).
    assert (
        bs["max_abs_error_deg"]["phi"]
        > 2 * summary(runs["backstepping", "exact"])["max_abs_error_deg"]["phi"]
    )


@pytest.mark.parametrize("case", ["exact", "table1"])
def test_sigma_modification_leaks_the_weights_after_the_manoeuvre(runs, case):
    """The leakage kappa gamma = 6 1/s of Eqs. 69-70: once the commands are still (after about
    13 s) the weights decay below their initial norm. Without sigma-modification they cannot
    (no leakage: they stay at or above |Z(0)|; tests/control/test_ablations.py)."""
    w = runs["adaptive", case].weight_norm
    assert np.all(np.isfinite(w))
    assert w[-1] < 0.5 * w[0], (w[0], w[-1])


def test_literal_printed_theorem2_diverges_and_is_reported(table1):
    cfg = ClosedLoopConfig(controller=Adaptive(form="literal"))
    traj = simulate(cfg, modeling_error=table1)
    assert traj.diverged
    assert traj.diverged_at_s is not None and traj.diverged_at_s < 5.0
    assert "diverged at t =" in traj.reason
    # Nothing after the failure is returned as if it were a result.
    assert traj.time_s[-1] <= traj.diverged_at_s
    assert np.all(np.isfinite(traj.states))


def test_lyapunov_v1_decreases_outside_the_residual_set():
    """Eq. 40-42: with the exact model, V1_dot < 0 wherever V1 exceeds the residual bound.

    The run starts off-trim (alpha + 3 deg, p = 0.3 rad/s) so that V1 starts outside the set;
    frozen V and continuous control match the proof's assumptions. The h1 u term that the
    proof drops (Assumption 7) is kept in the plant, so it is added to c1 c2 as a measured
    disturbance bound. Morelli's non-affine elevator terms (also dropped by the controller,
    ~1e-4 in Cm) are not in the bound; they are far below the margins tested here."""
    cfg = ClosedLoopConfig(
        controller="backstepping", speed_mode="frozen_v", control_mode="continuous"
    )
    setup = setup_run(cfg, paper_scenario(), duration_s=20.0)
    z0 = setup.z0.copy()
    z0[X.ALPHA] += math.radians(3.0)
    z0[X.P] += 0.3
    setup = dataclasses.replace(setup, z0=z0)
    zs, outs, _ = execute(cfg, setup)
    traj = to_trajectory(cfg, setup, zs, outs)
    assert not traj.diverged
    plant = truth_plant(cfg)
    c_g1a = c_g1inv = c_f1 = c_f1g = c_h1u = 0.0
    for k in range(0, len(traj.time_s), 10):
        x = traj.states[k]
        sp = split_terms(plant, x, plant.thrust(x))
        g1, g1a = np.asarray(sp.g1), np.asarray(sp.g1a)
        c_g1a = max(c_g1a, np.linalg.norm(g1a, 2))
        c_g1inv = max(c_g1inv, np.linalg.norm(np.linalg.inv(g1), 2))
        c_f1 = max(c_f1, np.linalg.norm(np.asarray(sp.f1)))
        c_f1g = max(c_f1g, np.linalg.norm(np.asarray(sp.f1g)))
        c_h1u = max(c_h1u, np.linalg.norm(np.asarray(sp.h1) @ traj.deflections[k]))
    c_xd = np.max(np.linalg.norm(traj.reference_rates, axis=1))
    k1, k2 = cfg.controller.gains.k1, cfg.controller.gains.k2
    c1 = c_g1a * c_g1inv
    assert c1 < 1.0  # Assumption 5
    c2 = c_f1 + c_f1g + c_xd
    mu1 = min(k1 / 2 * (1 - c1), k2)
    bound = (c1 * c2 + c_h1u) ** 2 / (4 * mu1 * k1 * (1 - c1))
    v1 = traj.lyapunov
    v1_dot = np.gradient(v1, traj.time_s)
    outside = v1[1:-1] > bound
    assert outside.sum() > 20, "the test needs samples outside the residual set"
    assert np.all(v1_dot[1:-1][outside] < 0), np.max(v1_dot[1:-1][outside])


def test_compiled_run_equals_the_casadi_virtual_machine(table1):
    from flightctl.sim.compile import c_compiler

    if c_compiler() is None:
        pytest.skip("no C compiler: both paths would be the virtual machine")
    cfg = ClosedLoopConfig(controller="adaptive")
    setup = setup_run(cfg, paper_scenario(), table1, duration_s=4.0)
    zc, oc, _ = execute(cfg, setup, compiled=True)
    zv, ov, _ = execute(cfg, setup, compiled=False)
    np.testing.assert_allclose(zc, zv, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(oc, ov, rtol=1e-9, atol=1e-9)


def test_sampled_and_continuous_control_agree_closely():
    base = simulate(ClosedLoopConfig(), duration_s=12.0)
    cont = simulate(ClosedLoopConfig(control_mode="continuous"), duration_s=12.0)
    # Both discretisations of the same law at 5 ms: within a few hundredths of a degree.
    assert np.max(np.abs(base.x1 - cont.x1)) * DEG < 0.05


def test_two_timescale_baseline_flies_but_tracks_worse_than_backstepping(runs):
    traj = simulate(ClosedLoopConfig(controller="two-timescale"))
    s = summary(traj)
    assert not s["diverged"]
    bs = summary(runs["backstepping", "exact"])
    assert s["max_abs_error_deg"]["phi"] > bs["max_abs_error_deg"]["phi"]


def test_table_plant_is_a_realistic_mismatch_and_still_flies():
    from flightctl.model.aero.tables import TableAero

    traj = simulate(ClosedLoopConfig(controller="adaptive", plant_aero=TableAero()))
    assert not traj.diverged, traj.reason
    # The truth trims at its own alpha (tables: about 3.4 deg, Morelli 2.66) and the
    # controller, which only knows Morelli, still follows the commands within 1 deg (0.45 today).
    assert traj.meta["alpha_trim_deg"] > 3.0
    assert max(summary(traj)["max_abs_error_deg"].values()) < 1.0


def test_actuator_rates_saturate_and_positions_are_limited():
    from flightctl.model.actuators import Actuators, surface_limits_rad

    act = Actuators()
    lim = np.array(surface_limits_rad())
    # A huge command step: the lag alone would ask for ~1000 rad/s; the rate limit must bind.
    rates = np.asarray(act.rates(np.zeros(3), np.array([10.0, -10.0, 10.0]))).ravel()
    np.testing.assert_allclose(np.abs(rates), act.rate_limits_rps)
    assert np.sign(rates).tolist() == [1.0, -1.0, 1.0]
    # At the position limit a command beyond it gives no further motion.
    at_limit = np.asarray(act.rates(lim, 2 * lim)).ravel()
    np.testing.assert_allclose(at_limit, 0.0, atol=1e-15)
    # Small errors: first-order lag with the configured time constant.
    small = np.asarray(act.rates(np.zeros(3), np.full(3, 1e-3))).ravel()
    np.testing.assert_allclose(small, 1e-3 / act.time_constant_s)


def test_configured_actuator_lag_reaches_the_plant():
    from flightctl.model.actuators import Actuators

    fast = simulate(ClosedLoopConfig(actuators=Actuators()), duration_s=3.0)
    slow = simulate(ClosedLoopConfig(actuators=Actuators(time_constant_s=0.2)), duration_s=3.0)
    lag = np.max(np.abs(slow.deflections - slow.surfaces))
    assert lag > 2 * np.max(np.abs(fast.deflections - fast.surfaces))


def test_modeling_error_enters_only_the_controller_and_dispersions_only_the_truth():
    """Structural: the truth plant's rates do not depend on the 13 moment factors, and the
    controller's command does not depend on the truth's mass, inertia, c.g. or effectiveness."""
    import casadi as ca

    from flightctl.sim.closed_loop import PARAM_SLICES, Layout, build_step

    cfg = ClosedLoopConfig(controller="adaptive", control_mode="continuous")
    step = build_step(cfg)
    lay = Layout.of(cfg)
    z = ca.SX.sym("z", lay.size)
    r = ca.SX.sym("r", 3)
    p = ca.SX.sym("p", step.size1_in(2))
    z_next, out = step(z, r, p)
    factors = p[PARAM_SLICES["moment_factors"]]
    truth = ca.vertcat(p[PARAM_SLICES["plant_params"]], p[PARAM_SLICES["effectiveness"]])
    # Controller output at the start of the step (u_cmd) vs the truth's parameters.
    assert ca.depends_on(out[0:3], factors)
    assert not ca.depends_on(out[0:3], truth)
    # The plant's response from a given state and held command depends on the truth only.
    from flightctl.sim.closed_loop import _Model, _plant_rates

    m = _Model(cfg, p)
    xdot, _ = _plant_rates(m, z[lay.plant], z[lay.actuators], ca.SX.sym("u", 3), 0.2)
    assert ca.depends_on(xdot, truth)
    assert not ca.depends_on(xdot, factors)


def test_slower_control_rate_holds_the_command():
    cfg = ClosedLoopConfig(control_period_steps=4)
    traj = simulate(cfg, duration_s=3.0)
    assert not traj.diverged
    d = traj.deflections[:-1]
    # Within each period of 4 steps the command is constant; it changes between periods.
    blocks = d[: len(d) // 4 * 4].reshape(-1, 4, 3)
    np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1, :], 4, axis=1))
    assert np.any(np.diff(blocks[:, 0, 0]) != 0)
    # And it still tracks the paper's commands at 50 Hz.
    assert summary(simulate(cfg))["max_abs_error_deg"]["phi"] < TRACKING_DEG


@pytest.mark.parametrize(
    "cfg",
    [
        # R2's adaptation loop is fast (omega ~ 500 rad/s): sampled forward Euler at 5 ms
        # chatters (tests/control/test_weight_update.py); continuous control resolves it at the
        # same step, and so does the implicit weight update.
        ClosedLoopConfig(controller=Adaptive(form="R2"), control_mode="continuous"),
        ClosedLoopConfig(controller=Adaptive(form="R2", update="implicit")),
        ClosedLoopConfig(controller=Adaptive(inputs="states+u")),
        ClosedLoopConfig(controller=Backstepping(include_vdot_term=True)),
        ClosedLoopConfig(speed_mode="fixed_throttle"),
    ],
    ids=["R2-continuous", "R2-implicit", "states+u", "vdot-term", "fixed-throttle"],
)
def test_options_fly_the_paper_manoeuvre_with_the_exact_model(cfg):
    traj = simulate(cfg)
    s = summary(traj)
    assert not s["diverged"], s["reason"]
    for ch, err in s["max_abs_error_deg"].items():
        assert err < TRACKING_DEG, f"{ch}: {err:.3f} deg"
    if cfg.speed_mode is SpeedMode.FIXED_THROTTLE:
        # Theory note Sec. 7: with the throttle fixed, V falls well below 500 ft/s in 20 s.
        assert traj.states[-1, X.VT] < 450.0
