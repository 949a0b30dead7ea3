"""Lyapunov monitoring along a run, against independent computations of the same quantities."""

import numpy as np
import pytest

from flightctl.analysis.assumptions import check_trajectory
from flightctl.control.registry import make
from flightctl.metrics.lyapunov import along, lyapunov_report
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.manoeuvre import manoeuvre_plant
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import contraction_radius, paper


@pytest.fixture(scope="module")
def adaptive_table1():
    cfg = ClosedLoopConfig(controller=make("adaptive"))
    return cfg, simulate(cfg, modeling_error=paper(), duration_s=12.0)


def test_contraction_radius_at_the_trim_sample_equals_the_trim_computation(adaptive_table1):
    cfg, traj = adaptive_table1
    a = along(cfg, traj, paper(), every=50)
    assert a.rho[0] == pytest.approx(contraction_radius(paper().e), rel=1e-6)
    # Along the manoeuvre it moves, and the report gives its largest value.
    report = lyapunov_report(cfg, traj, paper(), every=50)
    assert report["contraction_rho_max"] == pytest.approx(a.rho.max())
    assert report["contraction_rho_max"] > a.rho[0]


def test_exact_model_has_zero_contraction_radius(adaptive_table1):
    cfg, _ = adaptive_table1
    traj = simulate(cfg, duration_s=3.0)
    assert lyapunov_report(cfg, traj, None, every=20)["contraction_rho_max"] < 1e-12


def test_c1_equals_the_assumption_check_of_the_same_run():
    cfg = ClosedLoopConfig()
    traj = simulate(cfg)
    report = lyapunov_report(cfg, traj)
    check = check_trajectory(manoeuvre_plant(cfg), traj)
    assert report["c1"] == pytest.approx(check.max_c1, rel=1e-9)


def test_theorem1_residual_set_with_the_exact_model():
    """Exact model, backstepping: V1 decreases wherever it exceeds the Eq. 40 threshold."""
    cfg = ClosedLoopConfig(speed_mode="frozen_v", control_mode="continuous")
    traj = simulate(cfg)
    d1 = lyapunov_report(cfg, traj)["d1"]
    assert d1["radius_sq"] == pytest.approx(2 * d1["v1_threshold"])
    assert d1["v1_decreasing_outside"] == 1.0


def test_d2_reports_its_constants_from_the_gains(adaptive_table1):
    cfg, traj = adaptive_table1
    g = cfg.controller.gains
    d2 = lyapunov_report(cfg, traj, paper(), every=20)["d2"]
    assert d2["C1"] == pytest.approx(np.sqrt(10) * g.z_m)
    assert d2["C2"] == pytest.approx(g.z_m / 2)
    assert d2["k2_kappa_condition"] == (g.k2 * g.kappa > 4 * (g.z_m / 2) ** 2)
    assert 0.0 <= d2["fraction_certainly_inside"] <= 1.0
    # V2 with the ideal weights at zero is V1 plus the weights' part: never below V1.
    v1, v2 = traj.diagnostics["lyapunov_v1"], traj.diagnostics["lyapunov_v2"]
    assert np.all(v2 >= v1)
