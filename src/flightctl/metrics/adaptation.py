"""The adaptation loop of Theorem 2 along a run: how fast it is, and the largest stable step.

At frozen sigma the laws (69)-(70) move the network's output y as dy/dt = -K s - (leakage), with
K = gamma_w (a^T sigma) I + gamma_v |x_nn|^2 W^T sigma' sigma'^T W (``neural.adaptation_gain``)
and s the tuning signal (z2 in R1 and the literal form, ghat2^T z2 in R2); the output moves z2
as dz2/dt = ... + B y (B = g2 ghat2^-1 in R1, where y is an angular acceleration; the truth's g2
in R2 and the literal form, where it is a deflection). So z2'' = -M z2 + ..., M = B K S^T
(S = I, or ghat2 in R2): an oscillator of angular frequency omega = sqrt(|eig M|), damped by k2.

Sampled with period h:

* forward Euler with the command made from the weights before the update (``WeightUpdate.EULER``,
  the default) puts a sample of delay in the loop; per mode the update matrix
  [[1 - h k2, h], [-h lambda, 1]] is stable only while h lambda < k2;
* the weights advanced first (``SYMPLECTIC``) remove the delay: stable while omega h < 2;
* ``IMPLICIT`` solves the step for the signal it produces and has no such limit.

An eigenvalue of M with a negative real part (the literal form: B K S^T = g2 K is not positive)
makes the loop unstable at any step: the printed law trains each output on the wrong axis.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
from flightctl.control.neural import (
    Adaptive,
    AdaptiveForm,
    NetworkInputs,
    adaptation_gain,
    network,
    unpack,
)
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.trajectory import Trajectory
from flightctl.uncertainty.modeling_error import ModelingError


def _loop_matrix(cfg: ClosedLoopConfig) -> ca.Function:
    ctrl: Adaptive = cfg.controller
    params = f16_params(inertia_constants="exact")
    model = F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=params)
    truth = F16(aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=params)
    x = ca.SX.sym("x", NX)
    weights = ca.SX.sym("weights", ctrl.state_size())
    u_prev = ca.SX.sym("u_prev", 3)
    factors = ca.SX.sym("factors", len(MOMENT_COEFFICIENTS))
    w, v = unpack(weights, ctrl.shapes)
    x0 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI], x[X.P], x[X.Q], x[X.R])
    if ctrl.inputs is not NetworkInputs.STATES:
        # the trajectory's previous commands: what states+u saw, and the surfaces'
        # positions of states+surfaces without actuators (with actuators, their lagged value)
        x0 = ca.vertcat(x0, u_prev)
    x_nn = ca.vertcat(1.0, x0)
    _, sigma, sigma_p = network(w, v, x_nn)
    gains = type(ctrl.gains).symbolic(ca.SX.sym("g", len(ctrl.gains.names())))
    k = adaptation_gain(x_nn, w, v, sigma, sigma_p, gains, ctrl.adapt_v)
    # ghat2 of the controller's model as the loop builds it (its moments in error)
    g2hat = split_terms(with_moment_error(model, factors), x, model.thrust(x)).g2
    g2 = split_terms(truth, x, truth.thrust(x)).g2
    if ctrl.form is AdaptiveForm.R1:
        m = g2 @ ca.solve(g2hat, k)
    elif ctrl.form is AdaptiveForm.R2:
        m = g2 @ k @ g2hat.T
    else:
        m = g2 @ k
    gvec = ca.vertcat(*[getattr(gains, n) for n in ctrl.gains.names()])
    return ca.Function("adaptation_loop", [x, weights, u_prev, factors, gvec], [ca.vec(m)])


def adaptation_loop(
    cfg: ClosedLoopConfig,
    traj: Trajectory,
    modeling_error: ModelingError | None = None,
    every: int = 1,
) -> dict:
    """The loop's frequency along ``traj`` and the largest stable control periods (JSON-ready).

    Needs an adaptive controller and the run's weights (``traj.controller_state``)."""
    ctrl = cfg.controller
    if not isinstance(ctrl, Adaptive):
        raise ValueError(f"controller {ctrl.name!r} has no adaptation loop")
    if traj.controller_state is None or len(traj.time_s) == 0:
        raise ValueError("the trajectory does not hold the network weights")
    idx = np.arange(0, len(traj.time_s), max(1, int(every)))
    n = len(idx)
    e = np.zeros(len(MOMENT_COEFFICIENTS)) if modeling_error is None else modeling_error.as_array()
    fun = _loop_matrix(cfg.structure()).map(n)
    m = np.asarray(
        fun(
            traj.states[idx].T,
            traj.controller_state[idx].T,
            traj.deflections[np.maximum(idx - 1, 0)].T,
            np.repeat(e[:, None], n, axis=1),
            np.repeat(ctrl.gains.vector()[:, None], n, axis=1),
        )
    ).T.reshape(n, 3, 3, order="F")
    eig = np.linalg.eigvals(m)
    lam = np.max(np.abs(eig), axis=1)
    k_worst = int(np.argmax(lam))
    lam_max = float(lam[k_worst])
    omega = math.sqrt(lam_max)
    k2 = float(ctrl.gains.k2)
    h = cfg.control_period_s
    unstable = bool(np.any(eig.real < -1e-9 * np.maximum(lam[:, None], 1.0)))
    return {
        "eig_max_1_per_s2": lam_max,
        "at_s": float(traj.time_s[idx][k_worst]),
        "omega_rad_s": omega,
        "control_period_s": h,
        "omega_h": omega * h,
        "h_lambda_over_k2": h * lam_max / k2,
        "max_stable_period_euler_s": math.inf
        if unstable is False and lam_max == 0
        else k2 / lam_max,
        "max_stable_period_symplectic_s": 0.0 if unstable else (2.0 / omega if omega else math.inf),
        "negative_eigenvalue": unstable,
        "stable_euler": (not unstable) and h * lam_max < k2,
        "stable_symplectic": (not unstable) and omega * h < 2.0,
    }


__all__ = ["adaptation_loop"]
