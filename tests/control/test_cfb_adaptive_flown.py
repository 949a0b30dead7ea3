"""Constrained adaptive command-filtered backstepping flown (compiled runs; the identities are
in ``test_cfb_adaptive.py``, which compiles nothing):

* flown with the Table 1 error and actuators on it beats plain command-filtered backstepping by
  a margin computed from the sigma-modified network's quasi-static equilibrium, and the
  commanded surface rates never exceed the actuators' limits;
* the literature's back-off loses the harsh reversal, the rate filter fed alpha1 flies it;
* trained by z2 instead of v2 the same network feeds on the error the limits cause and the loop
  is lost on the paper's manoeuvre (the reason for v2);
* with xi2 driven by the measured surfaces the network does not learn the actuators' lag.
"""

from __future__ import annotations

import numpy as np

from flightctl.control.registry import make
from flightctl.model.actuators import Actuators
from flightctl.model.state import X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario_from_dict
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper
from tests.control.test_cfb_adaptive import N_CFB, NAME, _net, _TrainedByZ2, plant, trimmed
from tests.control.test_command_filtered import HARSH

__all__ = ["plant", "trimmed"]  # the fixtures, used by name


def _rms(e):
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


def test_with_the_table1_error_it_removes_most_of_the_error_plain_cfb_suffers(trimmed):
    """Margin. The part of the tracking error the model error causes is e(Table 1) - e(exact
    model) of plain CFB. At a quasi-static equilibrium of the sigma-modified output layer (frozen
    sigma, W' = 0: W = -a v2^T / kappa) a constant Delta2 leaves v2 = -Delta2 / (K2 + a^T sigma /
    kappa) instead of -Delta2 / K2: the fraction rho = K2 kappa / (K2 kappa + a^T sigma) remains,
    a = sigma - sigma' V^T x_nn at the initial weights and the trim. Transients and the
    coupling to v1 keep it from being reached, so the test asks for half of that reduction:
    ratio <= (1 + rho) / 2."""
    act = Actuators()
    cfb = ClosedLoopConfig(controller=make("command-filtered"), actuators=act)
    ad_ctrl = make(NAME)
    ad = ClosedLoopConfig(controller=ad_ctrl, actuators=act)
    exact = simulate(cfb).tracking_error
    plain = simulate(cfb, modeling_error=paper())
    adaptive = simulate(ad, modeling_error=paper())
    assert not plain.diverged and not adaptive.diverged, adaptive.reason
    ratio = _rms(adaptive.tracking_error - exact) / _rms(plain.tracking_error - exact)
    g = ad_ctrl.gains
    z0 = ad_ctrl.initial_state()
    v0 = z0[N_CFB + 11 * 3 :].reshape((10, 10), order="F")
    # the paper's trim, wings level, with the trim surfaces (states+surfaces)
    x_nn = np.r_[1.0, trimmed[0][X.ALPHA], np.zeros(5), trimmed[1]]
    _, sigma, sigma_p = _net(np.zeros((11, 3)), v0, x_nn)
    a_sigma = (sigma - sigma_p @ (v0.T @ x_nn)) @ sigma
    rho = g.k2 * g.kappa / (g.k2 * g.kappa + a_sigma)
    assert 0.2 < rho < 0.5  # the prediction is a real reduction, not a trivial bound
    assert ratio <= (1 + rho) / 2, (ratio, rho)
    # and in the plain figures: lower RMS and lower worst error on every channel
    assert _rms(adaptive.tracking_error) < _rms(plain.tracking_error)
    worst = np.max(np.abs(adaptive.tracking_error), axis=0)
    assert np.all(worst < np.max(np.abs(plain.tracking_error), axis=0)), np.degrees(worst)


def test_commanded_surface_rate_never_exceeds_the_actuator_limit():
    """Flown with the rate filter fed alpha1: the literature's back-off leaves the aerodynamic
    data in this manoeuvre (``test_the_back_off_loses_the_harsh_reversal``)."""
    act = Actuators()
    cfg = ClosedLoopConfig(controller=make(NAME, rate_filter_input="alpha1"), actuators=act)
    traj = simulate(cfg, scenario_from_dict(HARSH), paper())
    assert not traj.diverged, traj.reason
    rates = np.abs(np.diff(traj.deflections, axis=0)) / cfg.dt_s
    limit = np.asarray(act.rate_limits_rps)
    assert np.all(rates <= limit * (1 + 1e-9)), np.degrees(rates.max(axis=0))
    assert np.any(rates.max(axis=0) > 0.9 * limit)  # the limits are really reached
    # the network is working hard meanwhile: the limits hold whatever it outputs
    assert traj.diagnostics["weight_norm"].max() > 2 * traj.diagnostics["weight_norm"][0]


def test_the_back_off_loses_the_harsh_reversal():
    """A finding, kept as a test: with the rate command backing off by the filter's part of
    xi2 (Farrell et al.'s form, the default), the sustained saturation of the reversal grows xi
    until the compensated errors hide most of the true error, and alpha leaves the aerodynamic
    data (below -10 deg) after the reversal; fed alpha1 alone, the same law flies it."""
    act = Actuators()
    harsh = scenario_from_dict(HARSH)
    back_off = simulate(ClosedLoopConfig(controller=make(NAME), actuators=act), harsh)
    plain_input = make(NAME, rate_filter_input="alpha1")
    alpha1 = simulate(ClosedLoopConfig(controller=plain_input, actuators=act), harsh)
    assert back_off.diverged and "alpha" in back_off.reason, back_off.reason
    assert not alpha1.diverged, alpha1.reason


def test_trained_by_z2_the_network_fights_the_filters_and_the_loop_is_lost():
    """Why v2 and not z2: z2 = v2 + xi2 also holds the error the filters and limits cause, which
    the network's own output drives (a large u0 is cut by the limits, and xi2 grows with
    ghat2 (u - u0)). Trained by z2 the weights feed on that, and on the paper's manoeuvre with
    the exact model and actuators the loop is lost; trained by v2 the weights stay small."""
    act = Actuators()
    right = simulate(ClosedLoopConfig(controller=make(NAME), actuators=act))
    wrong = simulate(ClosedLoopConfig(controller=_TrainedByZ2(), actuators=act))
    assert not right.diverged, right.reason
    w_right = right.diagnostics["weight_norm"].max()
    w_wrong = np.nanmax(wrong.diagnostics["weight_norm"])
    assert w_wrong > 10 * w_right, (w_wrong, w_right, wrong.reason)


def test_with_the_measured_surfaces_the_network_does_not_learn_the_actuator_lag():
    """With the exact model there is nothing to learn. With xi2 driven by the measured surfaces
    v2 holds no actuator lag, so the network stays idle and the law flies as plain CFB does (to
    2 % of CFB's largest error); with xi2 driven by the surface filter's output (the earlier
    form) v2 holds the lag ghat2 (u_s - u), which the network learns as if it were model error,
    and its surface commands part from CFB's by degrees."""
    act = Actuators()

    def gap(xi2_surfaces):
        ad = make(NAME, xi2_surfaces=xi2_surfaces)
        cfb = make("command-filtered", xi2_surfaces=xi2_surfaces)
        a = simulate(ClosedLoopConfig(controller=ad, actuators=act))
        c = simulate(ClosedLoopConfig(controller=cfb, actuators=act))
        worst = np.max(np.abs(c.tracking_error))
        return np.max(np.abs(a.tracking_error - c.tracking_error)) / worst, np.max(
            np.abs(a.deflections - c.deflections)
        )

    e_measured, u_measured = gap("measured")
    e_filter, u_filter = gap("filter")
    assert e_measured < 0.02, e_measured
    assert e_filter > 10 * e_measured and u_filter > 10 * u_measured, (e_filter, u_filter)
