"""Ablations of Theorem 2 do what they say, and effort matching meets its target."""

import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.metrics.effort import match_backstepping_effort, rms_surface_rate_dps
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, setup_run, simulate
from flightctl.uncertainty.modeling_error import paper

DURATION = 4.0


def _weights(**options):
    cfg = ClosedLoopConfig(controller=make("adaptive", **options))
    setup = setup_run(cfg, paper_scenario(), paper(), DURATION)
    zs, _, _ = execute(cfg, setup)
    return cfg, zs[Layout.of(cfg).controller, :], setup


def test_network_off_keeps_the_weights_at_their_initial_values():
    cfg, w, setup = _weights(network=False)
    np.testing.assert_array_equal(
        w, np.repeat(setup.z0[Layout.of(cfg).controller][:, None], w.shape[1], 1)
    )


def test_frozen_v_adapts_w_only():
    cfg, w, setup = _weights(adapt_v=False)
    n_w = np.prod(cfg.controller.shapes[0])
    v0 = setup.z0[Layout.of(cfg).controller][n_w:]
    np.testing.assert_array_equal(w[n_w:], np.repeat(v0[:, None], w.shape[1], 1))
    assert np.max(np.abs(w[:n_w])) > 1e-3


def test_sigma_modification_bounds_the_weights():
    """Without the leakage term kappa the weights grow beyond the sigma-modified ones."""
    _, w_on, _ = _weights()
    _, w_off, _ = _weights(sigma_modification=False)
    assert np.linalg.norm(w_off[:, -1]) > 1.3 * np.linalg.norm(w_on[:, -1])


def test_robust_term_off_changes_the_command():
    a = simulate(
        ClosedLoopConfig(controller=make("adaptive")), modeling_error=paper(), duration_s=2.0
    )
    b = simulate(
        ClosedLoopConfig(controller=make("adaptive", robust_term=False)),
        modeling_error=paper(),
        duration_s=2.0,
    )
    assert np.max(np.abs(a.deflections - b.deflections)) > 1e-5


def test_rms_surface_rate_is_the_rms_of_the_command_differences():
    traj = simulate(ClosedLoopConfig(), duration_s=2.0)
    d = traj.deflections
    manual = np.sqrt(
        sum(((d[k + 1, j] - d[k, j]) / 0.005) ** 2 for k in range(len(d) - 1) for j in range(3))
        / (3 * (len(d) - 1))
    )
    assert rms_surface_rate_dps(traj) == pytest.approx(np.degrees(manual), rel=1e-12)


def test_effort_matching_meets_its_target_and_raises_k2():
    target = 3.0
    m = match_backstepping_effort(target, ClosedLoopConfig(), modeling_error=paper(), rtol=1e-3)
    assert abs(m.effort_dps - target) <= 1e-3 * target
    assert m.k2 > 8.0  # the paper's backstepping uses less effort (2.46 deg/s) than the target
    assert rms_surface_rate_dps(m.trajectory) == pytest.approx(m.effort_dps)
    with pytest.raises(ValueError, match="outside it"):
        match_backstepping_effort(1e6, ClosedLoopConfig(), modeling_error=paper())
