"""INDI: only ghat2 of the model matters, it needs actuators, and it tracks within its lags."""

import numpy as np
import pytest

from flightctl.analysis.components import MOMENT_COEFFICIENTS
from flightctl.control.registry import make
from flightctl.metrics.tracking import summary
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import CONTROL_DERIVATIVES, ModelingError, paper


def _f2_part_of_table1() -> ModelingError:
    e = dict(zip(MOMENT_COEFFICIENTS, paper().e, strict=True))
    return ModelingError(
        tuple(0.0 if n in CONTROL_DERIVATIVES else v for n, v in e.items()), "Table 1, f2 part"
    )


@pytest.fixture(scope="module")
def cfg():
    return ClosedLoopConfig(controller=make("indi"), actuators=Actuators())


def test_indi_ignores_the_f2_part_of_the_table1_error(cfg):
    exact = simulate(cfg)
    f2 = simulate(cfg, modeling_error=_f2_part_of_table1())
    change = np.max(np.abs(f2.tracking_error)) - np.max(np.abs(exact.tracking_error))
    # ... while the same error moves backstepping's largest error by more than 1 deg.
    bs_cfg = ClosedLoopConfig(actuators=Actuators())
    bs_change = np.max(
        np.abs(simulate(bs_cfg, modeling_error=_f2_part_of_table1()).tracking_error)
    ) - np.max(np.abs(simulate(bs_cfg).tracking_error))
    assert abs(change) < 1e-9 * max(1.0, np.max(np.abs(exact.tracking_error)))
    assert np.degrees(bs_change) > 0.5


def test_indi_tracks_the_paper_manoeuvre_within_its_lags(cfg):
    """Between the desired and the achieved angular acceleration sit the rate-command filter
    (2 zeta / wn), the derivative filter (1/wf) and the actuator (tau): the tracking error is at
    most that total lag times max|x1c_ddot| / k1."""
    traj = simulate(cfg)
    assert not traj.diverged, traj.reason
    g = cfg.controller.gains
    lag = 2 * g.zeta_x2 / g.omega_x2 + 1 / g.omega_f + Actuators().time_constant_s
    x1d_ddot = np.gradient(traj.reference_rates, traj.time_s, axis=0)
    bound = lag * np.max(np.linalg.norm(x1d_ddot, axis=1)) / g.k1
    assert np.max(np.abs(traj.tracking_error)) <= bound
    assert np.degrees(bound) < 5.0


def test_indi_without_actuators_is_refused_in_one_line():
    with pytest.raises(ValueError, match="needs the actuator model"):
        ClosedLoopConfig(controller=make("indi"))


def test_control_derivative_errors_do_reach_indi(cfg):
    full = summary(simulate(cfg, modeling_error=paper()))
    exact = summary(simulate(cfg))
    assert full["max_abs_error_deg"]["phi"] > exact["max_abs_error_deg"]["phi"] + 0.5
