"""Tests of the performance metrics (``flightctl.metrics.performance``) against cases worked out
by hand, closed forms, and (for the load factor) the equations of motion."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightctl.metrics import envelope as E
from flightctl.metrics import performance as P
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig, nominal_plant_params
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import setup_run, simulate
from flightctl.sim.trajectory import Trajectory

DT = 0.005
RAD = math.pi / 180.0


def _trajectory(t, y_deg, cmd_deg, channel: int = 0, surfaces=None, states=None, **kw):
    """A made-up run: ``y_deg`` and ``cmd_deg`` in ``channel`` (0 alpha, 1 beta, 2 phi)."""
    n = len(t)
    x = np.zeros((n, NX)) if states is None else states
    if states is None:
        x[:, X.VT] = 500.0
        x[:, X.ALT] = 10_000.0
    x[:, X.ALPHA + channel] = np.radians(y_deg)
    cmds = np.zeros((n, 3))
    cmds[:, channel] = np.radians(cmd_deg)
    surf = np.zeros((n, 3)) if surfaces is None else surfaces
    return Trajectory(
        time_s=np.asarray(t, dtype=float),
        states=x,
        commands=cmds,
        references=cmds.copy(),
        reference_rates=np.zeros((n, 3)),
        deflections=surf.copy(),
        surfaces=surf,
        throttle=np.zeros(n),
        diagnostics={},
        det_g1=np.ones(n),
        g2_ratio=np.ones(n),
        x1_dot=np.zeros((n, 3)),
        **kw,
    )


# ----------------------------------------------------------------------------- step response
def test_overshoot_and_settling_of_a_hand_made_response():
    # Command 0 -> 10 deg at t = 1 s. The angle rises linearly to 12 deg at t = 2 s, falls
    # linearly to 10.4 deg at t = 3 s and stays there: overshoot 2/10 = 20 %. The 5 % band is
    # +-0.5 deg; the fall crosses 10.5 deg at t = 2 + 1.5/1.6 = 2.9375 s, so the first sample
    # inside for good is t = 2.94 s (5-ms samples) and the settling time 2.94 - 1 = 1.94 s.
    t = np.arange(0, 801) * DT  # 0..4 s
    cmd = np.where(t >= 1.0, 10.0, 0.0)
    y = np.interp(t, [0.0, 1.0, 2.0, 3.0, 4.0], [0.0, 0.0, 12.0, 10.4, 10.4])
    (s,) = P.step_response(t, np.radians(y), np.radians(cmd), "alpha")
    assert s.time_s == pytest.approx(1.0) and s.size_deg == pytest.approx(10.0)
    assert s.overshoot == pytest.approx(0.20, abs=1e-12)
    assert s.settling_time_s == pytest.approx(1.94, abs=1e-9)


def test_first_order_response_settles_at_tau_ln20_without_overshoot():
    tau, t0, d = 0.4, 0.5, -8.0
    t = np.arange(0, 1201) * DT
    cmd = np.where(t >= t0, d, 0.0)
    y = np.where(t >= t0, d * (1.0 - np.exp(-(t - t0) / tau)), 0.0)
    (s,) = P.step_response(t, np.radians(y), np.radians(cmd))
    assert s.overshoot == 0.0
    # |y - d| = |d| exp(-(t - t0)/tau) <= 0.05 |d|  <=>  t - t0 >= tau ln 20 (to the next sample)
    assert tau * math.log(20.0) <= s.settling_time_s <= tau * math.log(20.0) + DT


def test_second_order_overshoot_is_the_closed_form():
    zeta, wn, t0 = 0.5, 4.0, 0.2
    t = np.arange(0, 2001) * 0.001
    tau = np.clip(t - t0, 0.0, None)
    wd = wn * math.sqrt(1 - zeta**2)
    step = 1 - np.exp(-zeta * wn * tau) * (
        np.cos(wd * tau) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tau)
    )
    cmd = np.where(t >= t0, 5.0, 0.0)
    (s,) = P.step_response(t, np.radians(5.0 * step), np.radians(cmd))
    assert s.overshoot == pytest.approx(
        math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-4
    )


def test_unsettled_small_and_successive_steps():
    t = np.arange(0, 601) * DT  # 0..3 s
    # Steps: +10 at 0.5 s (window to 1.5 s), +0.2 at 1.5 s (below MIN_STEP_DEG: ignored, but it
    # ends the first window), -10.2 at 2.0 s (never reached: unsettled).
    cmd = np.select([t < 0.5, t < 1.5, t < 2.0], [0.0, 10.0, 10.2], 0.0)
    y = np.select([t < 0.6, t < 2.0], [0.0, 10.0], 5.0)  # jumps to 10 at 0.6 s; 5 after 2 s
    steps = P.step_response(t, np.radians(y), np.radians(cmd))
    assert [s.size_deg for s in steps] == pytest.approx([10.0, -10.2])
    assert steps[0].settling_time_s == pytest.approx(0.1, abs=1e-9)
    assert steps[1].settling_time_s == math.inf
    assert steps[1].overshoot == 0.0
    m = P.performance(_trajectory(t, y, cmd), np.ones(len(t)))
    assert m["unsettled_steps"] == 1 and m["settling_alpha_s"] == math.inf
    assert m["overshoot_alpha_pct"] == pytest.approx(0.0)
    assert math.isnan(m["overshoot_phi_pct"]) and math.isnan(m["settling_beta_s"])


def test_tracking_norms_by_hand():
    t = np.array([0.0, 0.1])
    traj = _trajectory(t, [3.0, 0.0], [0.0, 4.0])  # errors 3 and -4 deg in alpha
    m = P.tracking_norms(traj)
    assert m["max_norm_error_deg"] == pytest.approx(4.0)
    assert m["rms_norm_error_deg"] == pytest.approx(math.sqrt((9 + 16) / 2))


# ----------------------------------------------------------------------------- effort
def test_time_at_the_rate_and_position_limits():
    act = Actuators()
    rate = act.rate_limits_rps[1]  # aileron
    lim = surface_limits_rad()[1]
    n = 11
    t = np.arange(n) * DT
    s = np.zeros((n, 3))
    # Steps 0..2 at the full rate, step 3 at 98 % of it (below the 1 % tolerance), then 0 ..
    for k in range(3):
        s[k + 1, 1] = s[k, 1] + rate * DT
    s[4, 1] = s[3, 1] + 0.98 * rate * DT
    s[5:, 1] = s[4, 1]
    # .. and the elevator parked at 99.6 % of its limit from sample 8 on (inside the 0.5 %).
    s[8:, 0] = 0.996 * surface_limits_rad()[0]
    assert lim > 0
    m = P.time_at_limits(t, s, act)
    # Rate: the aileron's steps 0, 1, 2 and the elevator's jump to its limit over step 7 -> 8
    # (far above its rate limit). Position: the steps ending at samples 8, 9, 10.
    assert m["time_at_rate_limit_s"] == pytest.approx(4 * DT)
    assert m["time_at_position_limit_s"] == pytest.approx(3 * DT)
    assert m["time_at_limit_s"] == pytest.approx(6 * DT)  # steps 0, 1, 2, 7, 8, 9


# ----------------------------------------------------------------------------- failures
# (the envelope itself: tests/metrics/test_envelope.py)
def _states(n=5):
    x = np.zeros((n, NX))
    x[:, X.VT] = 500.0
    x[:, X.ALT] = 5000.0
    x[:, X.ALPHA] = 5 * RAD
    return x


def test_failure_is_whichever_came_first():
    t = np.arange(5) * 0.1
    base = _trajectory(t, [5.0] * 5, [5.0] * 5, states=_states())
    nz = np.array([1.0, 1.0, 9.5, 1.0, 1.0])
    late = replace(base, diverged=True, diverged_at_s=0.4, reason="diverged at t = 0.400 s: x")
    early = replace(base, diverged=True, diverged_at_s=0.1, reason="diverged at t = 0.100 s: y")
    assert P.performance(late, nz)["failure"].startswith("left the flight envelope at t = 0.200")
    assert P.performance(early, nz)["failure"] == early.reason
    ok = P.performance(base, np.ones(5))
    assert not ok["failed"] and ok["failure"] == "" and ok["envelope_ok"]
    assert list(ok) == list(P.PERFORMANCE_COLUMNS)


def test_speed_lost_to_a_shared_autothrottle_is_not_the_controllers():
    """The speed floor broken first, with the shared autothrottle: reported, not a failure of
    the controller; the same run of a controller that owns its throttle fails; a run whose
    first violation is another limit fails either way."""
    t = np.arange(6) * 0.1
    x = _states(6)
    x[3:, X.VT] = 280.0  # the floor broken at 0.3 s
    run = _trajectory(t, [5.0] * 6, [5.0] * 6, states=x)
    nz = np.ones(6)
    shared = P.performance(run, nz, shared_throttle=True)
    assert shared["speed_lost_to_autothrottle"] and not shared["failed"]
    assert shared["failure"].startswith("speed lost to the shared autothrottle: left the flight")
    owned = P.performance(run, nz, shared_throttle=False)
    assert owned["failed"] and not owned["speed_lost_to_autothrottle"]
    nz_first = nz.copy()
    nz_first[2] = -2.5  # Nz broken before the speed
    other = P.performance(run, nz_first, shared_throttle=True)
    assert other["failed"] and not other["speed_lost_to_autothrottle"]
    early = replace(run, diverged=True, diverged_at_s=0.1, reason="diverged at t = 0.100 s: y")
    assert P.performance(early, nz, shared_throttle=True)["failed"]


def test_run_performance_uses_the_runs_truth():
    """The same trajectory judged with a heavier truth: the envelope's signals are the truth's,
    so Nz (pilot station, zero in 1-g flight) changes as the equations say: the aerodynamic
    specific force halves with twice the mass and the pitch acceleration does not change."""
    cfg = ClosedLoopConfig(actuators=Actuators())
    sc = scenario("paper")
    traj = simulate(cfg, sc, duration_s=2.0)
    params = setup_run(cfg, sc, duration_s=2.0).params
    m0 = P.run_performance(cfg, traj, params)
    heavy = replace(params, plant_params=(2 * f16_params().mass_slug, *nominal_plant_params()[1:]))
    m1 = P.run_performance(cfg, traj, heavy)
    nz0, _ = E.envelope_signals(cfg.plant_aero, cfg.atmosphere, traj.states, traj.surfaces)
    nz1, _ = E.envelope_signals(
        cfg.plant_aero, cfg.atmosphere, traj.states, traj.surfaces, heavy.plant_params
    )
    truth = F16(aero=cfg.plant_aero, params=f16_params(inertia_constants="exact"))
    xd = np.array(
        truth.derivative_function.map(len(traj.time_s))(
            traj.states.T, np.column_stack([traj.throttle, traj.surfaces]).T
        )
    ).T
    pitch = E.STATION_FT * xd[:, X.Q] / truth.params.g_ft_s2
    np.testing.assert_allclose(nz1 + 1 - pitch, (nz0 + 1 - pitch) / 2, rtol=1e-10, atol=1e-12)
    assert m0["nz_max_g"] == pytest.approx(float(np.max(nz0)), rel=1e-15)
    assert m1["nz_max_g"] == pytest.approx(float(np.max(nz1)), rel=1e-15)
    assert m0["envelope_ok"] and not m0["failed"]
    assert m0["max_abs_roll_accel_dps2"] > 0
