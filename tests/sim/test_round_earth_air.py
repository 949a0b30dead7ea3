"""Wind, turbulence and gusts on the round-Earth plants, whose states are inertial.

Checked against physics and second methods: a steady wind carries the trimmed aircraft with the
air mass (up to the Coriolis force of the changed ground speed, bounded here from its formula);
a gust in body axes is the wind that moves the air by as much (two code paths of the plant);
a gust rate equal to the body's rate relative to the Earth takes the aerodynamic damping away,
as the state without that rate does; the same gust moves the round- and the flat-Earth F-16
alike; the envelope's Nz in turbulence is the accelerometer of the run's own motion; and idle
wind, turbulence and gusts fly today's round-Earth run bit for bit.
"""

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.round_trim import RoundTrimCondition, trim_round
from flightctl.metrics.envelope import envelope_signals, run_signals
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.gust import Gust
from flightctl.model.round_earth import RX, dcm_from_euler
from flightctl.model.state import X
from flightctl.model.turbulence import Turbulence
from flightctl.model.wind import Wind
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, measured_function
from flightctl.sim.plants import PlantKind, Site, nominal_params, truth_of
from flightctl.sim.scenario import CommandStep, Scenario, scenario
from flightctl.sim.simulate import for_scenario, setup_run, simulate, with_scenario_environment

VM = {"compiled": False}
"""CasADi's virtual machine: the compiled run's numbers, no C build"""
HOLD = Scenario("hold", 500.0, 10000.0, 10.0, (CommandStep(0.0, "trim", 0.0, 0.0),))
"""the trim held for 10 s"""
ROUND = ClosedLoopConfig(plant="round-earth")
OMEGA = 7.2921150e-5
"""the Earth's rotation rate [rad/s] (WGS-84)"""


def _truth():
    kind = PlantKind.ROUND_EARTH
    return truth_of(kind, MorelliAero(), US1976(), nominal_params(kind), Site())


def _state(truth):
    """a state off trim, banked, pitched and rolling (power 40 %)"""
    return truth.state_from(
        math.radians(36.0), math.radians(-75.7), 9000.0, (400.0, 250.0, 10.0), (0.2, 0.1, 0.3),
        (0.2, 0.05, -0.04), 40.0,
    )  # fmt: skip


def test_an_idle_wind_flies_todays_round_earth_run_bit_for_bit_and_idle_gusts_to_rounding():
    still = simulate(ROUND, duration_s=2.0, **VM)
    calm = simulate(replace(ROUND, wind=Wind(speed_fps=0.0)), duration_s=2.0, **VM)
    np.testing.assert_array_equal(calm.raw_states, still.raw_states)
    np.testing.assert_array_equal(calm.states, still.states)
    np.testing.assert_array_equal(calm.surfaces, still.surfaces)
    # Gust inputs of zero: the same numbers to the last bits, not the same bits. CasADi
    # simplifies expressions as it builds them (sqrt(s)^2 to s, (x + y) - y to x): in still air
    # the controller's airspeed is the kinematics' sqrt, and its model's vt^2 becomes s; with
    # gusts it is vt + (vt_g - vt_0), which no rule simplifies, so vt^2 is rounded once more.
    # On the flat Earth the airspeed is a state in both loops, and the runs are bit for bit.
    # (4e-17 rad of elevator at most.)
    x = ca.SX.sym("x")
    assert str(ca.sqrt(x) ** 2) == "x"  # the simplification this rests on
    idle = replace(
        ROUND,
        wind=Wind(speed_fps=0.0),
        turbulence=Turbulence(scale=0.0),
        gusts=(Gust("w", 0.0, 100.0, 0.5),),
    )
    moving = simulate(idle, duration_s=2.0, **VM)
    np.testing.assert_allclose(moving.raw_states, still.raw_states, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(moving.states, still.states, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(moving.surfaces, still.surfaces, rtol=0, atol=1e-15)


def test_a_trimmed_aircraft_drifts_with_the_air_mass_over_the_round_earth():
    still = simulate(ROUND, HOLD, **VM)
    speed, frm = 60.0, math.radians(45.0)
    windy = simulate(replace(ROUND, wind=Wind(speed_fps=speed, from_rad=frm)), HOLD, **VM)
    assert not windy.diverged, windy.reason
    t = windy.time_s
    w_n, w_e = -speed * math.cos(frm), -speed * math.sin(frm)
    # The aircraft moves with the air; the states being inertial, the ground speed it gains
    # changes the Coriolis force, 2 omega x W: at most omega |W| t^2 of displacement.
    bound = OMEGA * speed * t**2 + 1e-6
    assert np.all(np.abs(windy.states[:, X.NORTH] - still.states[:, X.NORTH] - w_n * t) <= bound)
    assert np.all(np.abs(windy.states[:, X.EAST] - still.states[:, X.EAST] - w_e * t) <= bound)
    assert np.max(np.abs(windy.states[:, X.EAST] - still.states[:, X.EAST])) > 400.0
    # Its air data stay at the still-air run's (relative to the air mass), to the same
    # Coriolis share: 2 omega |W| is 0.009 ft/s^2, 0.1 ft/s over 10 s.
    assert np.max(np.abs(windy.states[:, X.VT] - still.states[:, X.VT])) < 2 * OMEGA * speed * 10
    for s in (X.ALPHA, X.BETA, X.PHI):
        assert np.max(np.abs(windy.states[:, s] - still.states[:, s])) < 1e-4, s
    np.testing.assert_allclose(windy.air_velocity_ned[:, :2], [[w_n, w_e]] * len(t), atol=1e-12)
    # The raw velocity over the Earth is the air velocity plus the wind at t = 0.
    truth = _truth()
    kin = truth.kinematics(ca.DM(windy.raw_states[0]))
    kin_still = truth.kinematics(ca.DM(still.raw_states[0]))
    np.testing.assert_allclose(
        np.asarray(kin.v_ned).ravel() - np.asarray(kin_still.v_ned).ravel(),
        [w_n, w_e, 0.0],
        atol=1e-6,
    )


def test_the_round_earth_trim_in_a_wind_holds_and_sits_in_the_air_mass():
    truth = _truth()
    wind = (-30.0, 25.0, 0.0)
    cond = RoundTrimCondition(36.0, -75.7, 10000.0, 500.0, 45.0, wind)
    res = trim_round(truth, cond)
    assert res.converged, res.message
    still = trim_round(truth, replace(cond, wind_ned_fps=(0.0, 0.0, 0.0)))
    # the air data are the heading's, the ground velocity the air's plus the wind
    x13 = np.asarray(truth.measured(ca.DM(res.state), res.input[0], ca.DM(wind))).ravel()
    assert x13[X.VT] == pytest.approx(500.0, abs=1e-9)
    assert abs(x13[X.BETA]) < 1e-12 and x13[X.PSI] == pytest.approx(math.radians(45.0))
    v_ned = np.asarray(truth.kinematics(ca.DM(res.state)).v_ned).ravel()
    np.testing.assert_allclose(v_ned, np.array(cond.v_air_ned_fps) + wind, atol=1e-9)
    # the wind moves the trim by the Coriolis force's share only
    assert abs(res.theta_rad - still.theta_rad) < 1e-5
    assert res.theta_rad != still.theta_rad


def test_a_body_gust_is_the_wind_that_moves_the_air_by_as_much():
    truth = _truth()
    x = _state(truth)
    u = np.array([0.4, math.radians(-2.0), math.radians(1.0), math.radians(-0.5)])
    g = np.array([12.0, -7.0, 9.0])
    with_gust = truth.derivative(x, u, gust=(ca.DM(g), ca.DM.zeros(3)))
    c_bn = np.asarray(truth.kinematics(ca.DM(x)).c_bn)
    as_wind = truth.derivative(x, u, wind_ned=ca.DM(c_bn.T @ g))
    np.testing.assert_allclose(with_gust, as_wind, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(with_gust - truth.derivative(x, u))) > 1e-2


def test_a_gust_rate_equal_to_the_bodys_takes_the_aero_damping_away():
    truth = _truth()
    x = _state(truth)
    u = np.array([0.4, math.radians(-2.0), math.radians(1.0), math.radians(-0.5)])
    kin = truth.kinematics(ca.DM(x))
    w_be = np.asarray(kin.w_be).ravel()
    # the same state turning with the Earth (no rate relative to it): no damping, as a gust
    # rate equal to the body's gives; its velocity relative to the air kept by the wind
    calm = np.array(x, copy=True)
    calm[RX.P : RX.R + 1] -= np.asarray(kin.c_bi @ ca.DM([0.0, 0.0, 0.0])).ravel() + w_be
    kin_calm = truth.kinematics(ca.DM(calm))
    assert np.max(np.abs(np.asarray(kin_calm.w_be))) < 1e-12
    f_gust = truth.forces_moments(ca.DM(x), ca.DM(u), kin, gust=(ca.DM.zeros(3), ca.DM(w_be)))
    f_calm = truth.forces_moments(ca.DM(calm), ca.DM(u), kin_calm)
    for a, b in zip(f_gust[:2], f_calm[:2]):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-9)
    moved = truth.forces_moments(ca.DM(x), ca.DM(u), kin)[1]
    assert np.max(np.abs(np.asarray(moved) - np.asarray(f_calm[1]))) > 10.0


def test_a_gust_moves_the_round_and_the_flat_earth_f16_alike():
    gust = (Gust("w", 20.0, 400.0, 1.0, shape="pulse"),)
    moved = {}
    for plant in ("flat", "round-earth"):
        cfg = ClosedLoopConfig(plant=plant)
        a = simulate(cfg, HOLD, duration_s=4.0, **VM)
        b = simulate(replace(cfg, gusts=gust), HOLD, duration_s=4.0, **VM)
        moved[plant] = b.states[:, [X.ALPHA, X.Q, X.VT]] - a.states[:, [X.ALPHA, X.Q, X.VT]]
    peak = np.max(np.abs(moved["flat"]), axis=0)
    assert peak[0] > math.radians(1.0)  # the gust does move alpha
    off = np.max(np.abs(moved["round-earth"] - moved["flat"]), axis=0)
    assert np.all(off < 0.01 * peak), (off, peak)


def test_in_moderate_turbulence_the_round_earth_nz_is_the_accelerometers():
    """The envelope reads the recorded air on the round Earth too: its Nz against the
    accelerometer of the 13-state motion, differenced (the second method of the flat-Earth
    test, tests/metrics/test_envelope_flown.py)."""
    sc = scenario("moderate-turbulence")
    cfg = for_scenario(with_scenario_environment(ROUND, sc), sc)
    traj = simulate(cfg, sc, duration_s=3.0, turbulence_seed=4, **VM)
    assert not traj.diverged, traj.reason
    assert np.any(traj.air_motion[:, 6:12])
    nz, _ = run_signals(cfg, traj, setup_run(cfg, sc, duration_s=3.0).params)
    s, dt, g = traj.states, cfg.dt_s, 32.17
    u = s[:, X.VT] * np.cos(s[:, X.ALPHA]) * np.cos(s[:, X.BETA])
    v = s[:, X.VT] * np.sin(s[:, X.BETA])
    w = s[:, X.VT] * np.sin(s[:, X.ALPHA]) * np.cos(s[:, X.BETA])

    def mid(a):
        return (a[1:] + a[:-1]) / 2

    a_z = (
        np.diff(w) / dt + mid(s[:, X.P]) * mid(v) - mid(s[:, X.Q]) * mid(u)
        - g * np.cos(mid(s[:, X.THETA])) * np.cos(mid(s[:, X.PHI]))
    )  # fmt: skip
    nz_fd = -(a_z - 15.0 * np.diff(s[:, X.Q]) / dt) / g - 1.0
    assert np.max(np.abs(nz_fd - mid(nz))) < 0.03
    still, _ = envelope_signals(cfg.plant_aero, cfg.atmosphere, traj.states, traj.surfaces)
    assert np.max(np.abs(still - nz)) > 0.1


def test_a_campaigns_samples_start_trimmed_in_their_own_wind(tmp_path):
    from flightctl.campaigns.batch import run_inputs
    from flightctl.campaigns.plan import prepare
    from flightctl.campaigns.sampling import draw
    from flightctl.campaigns.spec import from_text

    spec = from_text(
        """
[campaign]
name = "round-wind"
runs = 3
seed = 5
controllers = ["backstepping"]

[scenario]
duration_s = 1.0

[plant]
plant = "round-earth"

[wind]
speed_fps = {distribution = "uniform", low = 10.0, high = 50.0}
from_deg = {distribution = "uniform", low = 0.0, high = 360.0}
""",
        "spec.toml",
    )
    plan = prepare(spec)
    cols = draw(plan.spec, range(3), plan.nominal_plant)
    cfg = plan.configs["backstepping"]
    z0s, _, ps, per = run_inputs(plan, "backstepping", cols)
    lay = Layout.of(cfg)
    truth = _truth()
    for i, (z0, _, params) in enumerate(per):
        wind = np.array(params.wind)
        speed, frm = cols["wind_speed_fps"][i], math.radians(cols["wind_from_deg"][i])
        assert wind[0] == speed and wind[1] == pytest.approx(frm)
        raw = z0[lay.plant]
        x13 = np.asarray(measured_function(cfg)(raw, params.throttle_trim, wind)).ravel()
        assert x13[X.VT] == pytest.approx(plan.scenario.speed_fps, abs=1e-9)
        still = np.asarray(measured_function(cfg)(raw, params.throttle_trim, [0.0] * 5)).ravel()
        # over the Earth: the air velocity plus the sample's own wind
        v_ned = np.asarray(truth.kinematics(ca.DM(raw)).v_ned).ravel()
        c = dcm_from_euler(*x13[X.PHI : X.PSI + 1])
        air = np.asarray(c.T @ ca.DM([x13[X.VT] * math.cos(x13[X.ALPHA]), 0.0,
                                      x13[X.VT] * math.sin(x13[X.ALPHA])])).ravel()  # fmt: skip
        np.testing.assert_allclose(
            v_ned - air, [-speed * math.cos(frm), -speed * math.sin(frm), 0.0], atol=1e-6
        )
        assert abs(still[X.VT] - x13[X.VT]) > 1.0
