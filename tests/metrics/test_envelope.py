"""Tests of AeroBench's envelope monitor (``flightctl.metrics.envelope``): each limit on made-up
states, and the signals (Nz on AeroBench's scale, the roll acceleration) against the equations
of motion written out independently here (trims, a flown run)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightctl.analysis.trim import TrimCondition, trim
from flightctl.metrics import envelope as E
from flightctl.model.actuators import Actuators
from flightctl.model.aero import MorelliAero, TableAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig, nominal_plant_params
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import simulate

RAD = math.pi / 180.0
ABS_NZ_TRIM = 1e-9
"""g: a converged trim satisfies the force equations to 1e-8 ft/s^2 (RESIDUAL_TOL)"""
ABS_NZ_RUN = 2e-6
"""g: the same forces on both sides; the difference is rounding in the two formulas"""
REL_ROLL_FD = 2e-3
"""the roll acceleration against central differences of ps over 5-ms steps: O(dt^2) error of
the difference quotient on a run that rolls at up to 100 deg/s^2"""


def _states(n=5):
    x = np.zeros((n, NX))
    x[:, X.VT] = 500.0
    x[:, X.ALT] = 5000.0
    x[:, X.ALPHA] = 5 * RAD
    return x


@pytest.mark.parametrize(
    ("what", "index", "value", "nz", "roll"),
    [
        ("altitude", X.ALT, 0.0, 0.0, 0.0),
        ("altitude", X.ALT, 45001.0, 0.0, 0.0),
        ("airspeed", X.VT, 299.0, 0.0, 0.0),
        ("airspeed", X.VT, 2501.0, 0.0, 0.0),
        ("alpha", X.ALPHA, 45.5 * RAD, 0.0, 0.0),
        ("alpha", X.ALPHA, -10.5 * RAD, 0.0, 0.0),
        ("beta", X.BETA, -30.5 * RAD, 0.0, 0.0),
        ("nz", None, None, 9.01, 0.0),
        ("nz", None, None, -2.01, 0.0),
        ("roll_accel", None, None, 0.0, 501 * RAD),
        ("roll_accel", None, None, 0.0, -501 * RAD),
    ],
)
def test_each_envelope_limit(what, index, value, nz, roll):
    t = np.arange(5) * 0.1
    x = _states()
    nzs, rolls = np.zeros(5), np.zeros(5)
    if index is None:
        nzs[3], rolls[3] = nz, roll
    else:
        x[3, index] = value
    res = E.envelope_check(t, x, nzs, roll_accel=rolls)
    assert not res.passed and res.limits_violated == (what,)
    assert res.violation_s == pytest.approx(0.3) and res.violation.startswith("at t = 0.300 s")
    assert res.margins[what] <= 0 and res.robustness <= 0  # the floor itself fails
    assert all(m > 0 for k, m in res.margins.items() if k != what)


def test_envelope_limits_are_inclusive_and_the_first_violation_is_named():
    t = np.arange(5) * 0.1
    x = _states()
    x[1, X.VT], x[2, X.ALPHA], x[3, X.BETA] = 300.0, 45 * RAD, -30 * RAD
    roll = np.array([0.0, 499.9 * RAD, -499.9 * RAD, 0.0, 0.0])
    res = E.envelope_check(t, x, np.array([9.0, -2.0, 0.0, 0.0, 0.0]), roll_accel=roll)
    assert res.passed and res.robustness == 0.0  # on the nz and airspeed limits
    x[4, X.VT], x[2, X.BETA] = 250.0, 31 * RAD
    res = E.envelope_check(t, x, np.zeros(5))
    assert res.limits_violated == ("beta", "airspeed") and "beta = +31.0 deg" in res.violation
    assert "roll_accel" not in res.margins  # not given: not checked


def test_margins_and_robustness_by_hand():
    t = np.arange(3) * 0.1
    x = _states(3)
    x[:, X.ALT] = [3000.0, 1000.0, 2000.0]
    res = E.envelope_check(t, x, np.array([0.0, 5.0, 1.0]), roll_accel=np.array([0, 0, 0.5]))
    assert res.margins["altitude"] == 1000.0
    assert res.margins["nz"] == 2.0  # 0 + 2 at the first sample
    assert res.margins["roll_accel"] == pytest.approx(500 - 0.5 / RAD)
    expected = min(1000.0 / 45000.0, 2.0 / 11.0, 15.0 / 55.0, 30.0 / 60.0, 200.0 / 2200.0)
    assert res.robustness == pytest.approx(expected)


# ----------------------------------------------------------------------------- signals
def _truth(aero=None, **params):
    return F16(
        aero=aero or MorelliAero(), params=replace(f16_params(inertia_constants="exact"), **params)
    )


@pytest.mark.parametrize("aero", [MorelliAero(), TableAero()], ids=["morelli", "tables"])
def test_nz_in_level_trim_is_cos_theta_minus_one(aero):
    # Steady, wings level, no rates, qdot = 0: the body-z force equation leaves
    # -qS Cz = m g cos(theta), and AeroBench's scale subtracts the 1 g.
    res = trim(_truth(aero), TrimCondition(500.0, 10_000.0))
    nz, roll = E.envelope_signals(aero, US1976(), res.state[None, :], res.input[None, 1:])
    assert nz[0] == pytest.approx(math.cos(res.state[X.THETA]) - 1.0, abs=ABS_NZ_TRIM)
    assert roll[0] == pytest.approx(0.0, abs=1e-9)


def test_nz_in_a_turn_trim_from_the_force_equation():
    res = trim(_truth(), TrimCondition(600.0, 5000.0, turn_rate_rps=0.15))
    x = res.state
    vt, a, b = x[X.VT], x[X.ALPHA], x[X.BETA]
    u, v = vt * math.cos(a) * math.cos(b), vt * math.sin(b)
    g = f16_params().g_ft_s2
    # 0 = w_dot = q u - p v + g cos(theta) cos(phi) + az, qdot = 0  ->  Nz = -az/g - 1
    expected = (x[X.Q] * u - x[X.P] * v) / g + math.cos(x[X.THETA]) * math.cos(x[X.PHI]) - 1
    nz, _ = E.envelope_signals(MorelliAero(), US1976(), x[None, :], res.input[None, 1:])
    assert expected > 0.5  # a real turn, not level flight
    assert nz[0] == pytest.approx(expected, abs=ABS_NZ_TRIM)


def test_signals_along_a_run_match_the_equations_of_motion():
    """Along a flown run with a heavier truth and a weaker elevator: Nz against
    -(w_dot - q u + p v - g cos(theta) cos(phi) - 15 qdot) / g - 1 with w_dot from the truth's
    state derivative (vt_dot, alpha_dot, beta_dot), and the roll acceleration against central
    differences of p cos(alpha) + r sin(alpha) along the run."""
    cfg = ClosedLoopConfig(actuators=Actuators())
    traj = simulate(cfg, scenario("paper"), duration_s=4.0)
    mass = 1.1 * f16_params().mass_slug
    eff = (0.8, 1.0, 1.0)
    pp = (mass, *nominal_plant_params()[1:])
    nz, roll = E.envelope_signals(
        cfg.plant_aero, cfg.atmosphere, traj.states, traj.surfaces, pp, eff
    )
    truth = _truth(mass_slug=mass)
    f = truth.derivative_function.map(len(traj.time_s))
    u = np.column_stack([traj.throttle, traj.surfaces * np.asarray(eff)])
    xd = np.array(f(traj.states.T, u.T)).T
    s = traj.states
    vt, a, b = s[:, X.VT], s[:, X.ALPHA], s[:, X.BETA]
    w_dot = (
        xd[:, X.VT] * np.sin(a) * np.cos(b)
        + vt * np.cos(a) * np.cos(b) * xd[:, X.ALPHA]
        - vt * np.sin(a) * np.sin(b) * xd[:, X.BETA]
    )
    uu, vv = vt * np.cos(a) * np.cos(b), vt * np.sin(b)
    g = truth.params.g_ft_s2
    a_z = w_dot - s[:, X.Q] * uu + s[:, X.P] * vv - g * np.cos(s[:, X.THETA]) * np.cos(s[:, X.PHI])
    kin = -(a_z - 15.0 * xd[:, X.Q]) / g - 1.0
    assert np.ptp(nz) > 1.0  # the run pulls g
    worst = int(np.argmax(np.abs(nz - kin)))
    assert abs(nz[worst] - kin[worst]) < ABS_NZ_RUN, f"Nz differs at t = {traj.time_s[worst]} s"
    ps = s[:, X.P] * np.cos(a) + s[:, X.R] * np.sin(a)
    fd = (ps[2:] - ps[:-2]) / (traj.time_s[2:] - traj.time_s[:-2])
    scale = np.max(np.abs(roll))
    assert scale > 1.0  # it rolls (rad/s^2)
    # the surfaces are actuator states (smooth), so the difference quotient is a fair check
    np.testing.assert_allclose(roll[1:-1], fd, atol=REL_ROLL_FD * scale)


def test_the_signals_function_compiles_once_for_any_run_length():
    n0 = len(E._FUNCTIONS)
    for n in (1, 7, E.SIGNAL_BLOCK, E.SIGNAL_BLOCK + 1, 3 * E.SIGNAL_BLOCK - 5):
        x = np.tile(_states(1), (n, 1))
        nz, roll = E.envelope_signals(MorelliAero(), US1976(), x, np.zeros((n, 3)))
        assert nz.shape == roll.shape == (n,)
    assert len(E._FUNCTIONS) <= n0 + 1
