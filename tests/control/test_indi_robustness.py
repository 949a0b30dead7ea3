"""INDI's robustness, flown on the paper's manoeuvre with actuators: the errors it cannot see
(ghat2 of either sign, delay, actuator bandwidth) and the force-model errors of its outer loop,
each through run inputs (no recompilation).

The bounds are the lag argument of ``test_indi.py``: between the desired and the achieved
angular acceleration sit the rate-command filter (2 zeta / wn), the derivative filter (1 / wf)
and the actuator (tau), so the tracking error is at most that lag times max|x1c_ddot| / k1. With
ghat2 = (1 + e) g2 the incremental step achieves only 1 / (1 + e) of the asked increment, so the
filter's lag becomes (1 + e) / wf (the pointwise identity is in ``test_cfb_indi_identities``).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
from flightctl.control.registry import make
from flightctl.model.actuators import Actuators
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.sensors import SensorLevels, Sensors
from flightctl.sim.simulate import execute, setup_run, to_trajectory
from flightctl.uncertainty.modeling_error import CONTROL_DERIVATIVES, ModelingError


def _ghat2_error(e: float) -> ModelingError:
    """Every control derivative of the controller's model in error by the factor e."""
    return ModelingError(
        tuple(e if n in CONTROL_DERIVATIVES else 0.0 for n in MOMENT_COEFFICIENTS), f"g2 {e:+g}"
    )


def _fly(error=None, tau_s=None, delay_steps=None):
    """The paper's manoeuvre with INDI and actuators; the actuators' time constant is a run
    input (the compiled run is the same for every tau)."""
    kw = {}
    if delay_steps is not None:
        kw = dict(sensors=Sensors(delay_steps=delay_steps), sensor_levels=SensorLevels.quiet())
    cfg = ClosedLoopConfig(controller=make("indi"), actuators=Actuators(), **kw)
    setup = setup_run(cfg, paper_scenario(), error)
    if tau_s is not None:
        setup = replace(setup, params=replace(setup.params, actuator_tau_s=tau_s))
    zs, outs, _ = execute(cfg, setup, True)
    return cfg, to_trajectory(cfg, setup, zs, outs)


def _lag_bound(cfg, traj, e=0.0, tau_s=None):
    g = cfg.controller.gains
    tau = Actuators().time_constant_s if tau_s is None else tau_s
    lag = 2 * g.zeta_x2 / g.omega_x2 + (1.0 + e) / g.omega_f + tau
    x1d_ddot = np.gradient(traj.reference_rates, traj.time_s, axis=0)
    return lag * np.max(np.linalg.norm(x1d_ddot, axis=1)) / g.k1


def _worst(traj):
    return float(np.max(np.abs(traj.tracking_error)))


def test_ghat2_errors_of_either_sign_stay_within_the_scaled_lag():
    """Under-estimated (e < 0: a faster rate loop) INDI tracks better, over-estimated (e > 0)
    worse, monotonically in e, and every run within its lag bound with (1 + e) / wf."""
    errors = (-0.4, -0.2, 0.0, 0.5, 1.0, 2.0, 4.0)
    worst = []
    for e in errors:
        cfg, traj = _fly(_ghat2_error(e))
        assert not traj.diverged, (e, traj.reason)
        worst.append(_worst(traj))
        assert worst[-1] <= _lag_bound(cfg, traj, e), (e, np.degrees(worst[-1]))
    assert all(b > a for a, b in zip(worst, worst[1:])), np.degrees(worst)
    assert worst[-1] > 2.5 * worst[2] and worst[0] < 0.85 * worst[2]  # the error really acts


def test_a_slower_actuator_grows_the_error_within_the_lag_bound():
    taus = (0.025, 0.0495, 0.1, 0.2)
    worst = []
    for tau in taus:
        cfg, traj = _fly(tau_s=tau)
        assert not traj.diverged, (tau, traj.reason)
        worst.append(_worst(traj))
        assert worst[-1] <= _lag_bound(cfg, traj, tau_s=tau), (tau, np.degrees(worst[-1]))
    assert all(b > a for a, b in zip(worst, worst[1:])), np.degrees(worst)
    assert worst[-1] > 2 * worst[0]


def test_an_under_estimated_ghat2_eats_the_delay_margin():
    """With 60 ms of delay both fly; at 80 ms the exact ghat2 still flies, while an
    effectiveness under-estimated by 40 % (rate-loop gain 1 / 0.6) loses the aircraft; an
    over-estimated one (e = 1, gain halved) keeps flying, slower."""
    for e in (-0.4, 0.0, 1.0):
        assert not _fly(_ghat2_error(e), delay_steps=12)[1].diverged, e
    assert not _fly(_ghat2_error(0.0), delay_steps=16)[1].diverged
    assert not _fly(_ghat2_error(1.0), delay_steps=16)[1].diverged
    assert _fly(_ghat2_error(-0.4), delay_steps=16)[1].diverged


# -- force-model errors: the outer loop's ----------------------------------------------------------
def _force_error(cx=0.0, cy=0.0, cz=0.0, thrust=0.0) -> ModelingError:
    zero = (0.0,) * len(MOMENT_COEFFICIENTS)
    return ModelingError(zero, "forces", (cx, cy, cz, thrust))


def _f1_error():
    """(x, force factors) -> fhat1 - f1: the outer loop's force term with the controller's
    force model in error (Cx, Cy, Cz scaled, thrust scaled) minus the exact one."""
    plant = F16(params=f16_params(inertia_constants="exact"))
    x, f = ca.SX.sym("x", NX), ca.SX.sym("f", 4)
    model = with_moment_error(plant, ca.DM.zeros(len(MOMENT_COEFFICIENTS)), f[:3])
    hat = split_terms(model, x, (1 + f[3]) * plant.thrust(x)).f1
    return ca.Function("df1", [x, f], [hat - split_terms(plant, x, plant.thrust(x)).f1])


@pytest.mark.parametrize(
    "forces",
    [dict(cz=0.1), dict(cz=-0.1), dict(cx=0.2), dict(cx=0.2, cy=0.2, cz=0.2, thrust=0.1)],
    ids=["Cz+10%", "Cz-10%", "Cx+20%", "all"],
)
def test_a_force_model_error_offsets_alpha_as_the_outer_loop_predicts(forces):
    """INDI's rate loop never sees the force model, but its outer loop is backstepping's first
    step on it: with x2 following alpha1, z1' = -K1 z1 - (fhat1 - f1), so while the reference
    holds (6 to 9.5 s of the paper's manoeuvre, in the 50-deg bank) alpha settles off the
    reference by -(fhat1 - f1)_alpha / k1, the force error computed here from the affine split
    along the flown states. Measured against the exact-model run, within 5 %."""
    err = _force_error(**forces)
    cfg, traj = _fly(err)
    _, exact = _fly()
    assert not traj.diverged, traj.reason
    hold = (traj.time_s > 6.0) & (traj.time_s < 9.5)
    measured = np.mean(traj.tracking_error[hold, 0]) - np.mean(exact.tracking_error[hold, 0])
    df1 = _f1_error()
    predicted = -np.mean([float(df1(s, err.forces)[0]) for s in traj.states[hold]])
    predicted /= cfg.controller.gains.k1
    assert abs(measured / predicted - 1.0) < 0.05, np.degrees([measured, predicted])
    assert abs(np.degrees(predicted)) > 0.004  # the error really acts


def test_force_errors_are_checked():
    with pytest.raises(ValueError, match="force factor for Cz is -1: use -1 < e"):
        _force_error(cz=-1.0)
    with pytest.raises(ValueError, match="needs 4 factors"):
        ModelingError((0.0,) * len(MOMENT_COEFFICIENTS), "f", (0.1, 0.1))
    assert "forces" in _force_error(thrust=0.1).to_dict()
    assert "forces" not in _force_error().to_dict()
