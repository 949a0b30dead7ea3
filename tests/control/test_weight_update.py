"""R2 explained and made usable: the adaptation loop's speed, and an update stable at 5 ms."""

import casadi as ca
import numpy as np
import pytest

from flightctl.control.neural import (
    AdaptiveGains,
    implicit_weight_step,
    network,
    weight_rates,
)
from flightctl.control.registry import make
from flightctl.metrics.adaptation import adaptation_loop
from flightctl.metrics.tracking import summary
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper

TRACKING_DEG = 0.5


def _run(**options):
    cfg = ClosedLoopConfig(controller=make("adaptive", **options))
    return cfg, simulate(cfg, modeling_error=paper())


@pytest.fixture(scope="module")
def r2_euler():
    return _run(form="R2")


@pytest.fixture(scope="module")
def r2_implicit():
    return _run(form="R2", update="implicit")


def test_sampled_r2_with_the_implicit_update_tracks_under_the_table1_error(r2_implicit):
    _, traj = r2_implicit
    s = summary(traj)
    assert not s["diverged"], s["reason"]
    for ch, err in s["max_abs_error_deg"].items():
        assert err < TRACKING_DEG, f"{ch}: {err:.3f} deg"
    # ... without riding the position limits (forward Euler saturates all three surfaces).
    limits = {"elevator": 25.0, "aileron": 21.5, "rudder": 30.0}
    for surf, d in s["max_abs_deflection_deg"].items():
        assert d < 0.8 * limits[surf], (surf, d)


def test_forward_euler_r2_at_5_ms_rides_the_limits_and_its_loop_says_why(r2_euler):
    cfg, traj = r2_euler
    s = summary(traj)
    assert s["max_abs_deflection_deg"]["aileron"] == pytest.approx(21.5)
    loop = adaptation_loop(cfg, traj, paper(), every=20)
    assert not loop["stable_euler"] and loop["h_lambda_over_k2"] > 1.0
    assert loop["max_stable_period_euler_s"] < cfg.control_period_s


def test_r1_loop_is_slow_and_stable_at_5_ms():
    cfg, traj = _run()
    loop = adaptation_loop(cfg, traj, paper(), every=20)
    assert loop["stable_euler"] and loop["omega_h"] < 0.1
    assert not loop["negative_eigenvalue"]


def test_the_literal_form_has_an_unstable_loop_at_any_step():
    cfg = ClosedLoopConfig(controller=make("adaptive", form="literal"))
    traj = simulate(cfg, modeling_error=paper(), duration_s=0.8)
    loop = adaptation_loop(cfg, traj, paper(), every=5)
    assert loop["negative_eigenvalue"] and loop["max_stable_period_symplectic_s"] == 0.0


def test_the_implicit_step_is_euler_to_first_order_in_the_period():
    """For a small period the implicit step equals h times the rates of Eqs. 69-70 to O(h^2)."""
    rng = np.random.default_rng(4)
    n1, n2 = 6, 4
    w = ca.SX(rng.normal(0, 0.3, (n2 + 1, 3)))
    v = ca.SX(rng.normal(0, 0.3, (n1 + 1, n2)))
    x_nn = ca.SX(np.r_[1.0, rng.normal(0, 0.3, n1)])
    z2 = ca.SX(rng.normal(0, 0.1, 3))
    g2 = ca.SX(rng.normal(0, 10.0, (3, 3)))
    gains = AdaptiveGains()
    _, sigma, sigma_p = network(w, v, x_nn)
    rates = np.asarray(ca.evalf(weight_rates(z2, x_nn, w, v, sigma, sigma_p, gains))).ravel()
    errs = []
    for h in (1e-4, 1e-5):
        step = np.asarray(
            ca.evalf(implicit_weight_step(z2, x_nn, w, v, sigma, sigma_p, gains, h, None, g2))
        ).ravel()
        errs.append(np.max(np.abs(step / h - rates)) / np.max(np.abs(rates)))
    assert errs[1] < 0.2 * errs[0]  # the difference shrinks with h (first order)
    assert errs[1] < 1e-2


def test_states_plus_u_inputs_track_under_the_table1_error():
    _, traj = _run(inputs="states+u")
    s = summary(traj)
    assert not s["diverged"]
    assert s["max_abs_error_deg"]["phi"] < 3.0 and s["max_abs_error_deg"]["alpha"] < 0.6
    # the input weights on u are really there and adapt
    assert traj.controller_state.shape[1] == (10 + 1) * 3 + (9 + 1) * 10
