"""Command-filtered backstepping: tracking bounded by its filters' lag, limits by construction."""

import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.metrics.tracking import summary
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario_from_dict
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper


def test_tracks_the_paper_manoeuvre_within_the_lag_of_its_rate_filter():
    """The compensating signals carry the filters' lag: x2c trails alpha1 by about
    2 zeta / wn, which leaves |z1| <= (2 zeta / wn) max|x1c_ddot| / k1 (here 1.7 deg for the
    50-deg bank). The compensated errors v, which the Lyapunov function governs, stay far below."""
    cfg = ClosedLoopConfig(controller=make("command-filtered"))
    traj = simulate(cfg)
    assert not traj.diverged, traj.reason
    g = cfg.controller.gains
    x1d_ddot = np.gradient(traj.reference_rates, traj.time_s, axis=0)
    bound = 2 * g.zeta_x2 / g.omega_x2 * np.max(np.linalg.norm(x1d_ddot, axis=1)) / g.k1
    err = np.max(np.abs(traj.tracking_error))
    assert err <= bound, (np.degrees(err), np.degrees(bound))
    assert np.degrees(bound) < 2.5  # the bound itself is a useful one
    v_norm = np.sqrt(2 * traj.diagnostics["lyapunov_compensated"].max())
    assert v_norm < 0.2 * err


HARSH = {
    "scenario": {
        "name": "harsh",
        "speed_fps": 500.0,
        "altitude_ft": 10000.0,
        "duration_s": 6.0,
        "command": [
            {"time_s": 0.0, "alpha_deg": "trim", "beta_deg": 0.0, "phi_deg": 0.0},
            {"time_s": 0.5, "alpha_deg": 15.0, "beta_deg": 0.0, "phi_deg": 80.0},
            {"time_s": 3.0, "alpha_deg": 0.0, "beta_deg": 0.0, "phi_deg": -80.0},
        ],
    }
}
"""a 160-deg bank reversal while pulling 15 deg of alpha: the surfaces saturate for seconds"""


@pytest.mark.parametrize("error", [None, "paper"])
def test_commanded_surface_rate_never_exceeds_the_actuator_limit(error):
    harsh = scenario_from_dict(HARSH)
    act = Actuators()
    cfg = ClosedLoopConfig(controller=make("command-filtered"), actuators=act)
    traj = simulate(cfg, harsh, paper() if error else None)
    rates = np.abs(np.diff(traj.deflections, axis=0)) / cfg.dt_s
    limit = np.asarray(act.rate_limits_rps)
    assert np.all(rates <= limit * (1 + 1e-9)), np.degrees(rates.max(axis=0))
    # The limits are really reached in this manoeuvre (otherwise the test shows nothing).
    assert np.any(rates.max(axis=0) > 0.9 * limit)


def test_with_the_table1_error_it_flies_but_degrades_like_backstepping():
    bs = summary(simulate(ClosedLoopConfig(), modeling_error=paper()))
    cf = summary(
        simulate(ClosedLoopConfig(controller=make("command-filtered")), modeling_error=paper())
    )
    assert not cf["diverged"]
    assert (
        cf["max_abs_error_deg"]["phi"]
        > 2
        * summary(simulate(ClosedLoopConfig(controller=make("command-filtered"))))[
            "max_abs_error_deg"
        ]["phi"]
    )
    assert bs["max_abs_error_deg"]["phi"] > 1.0
