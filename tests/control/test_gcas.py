"""AeroBench's GCAS autopilot and LQR: the published scenario reproduced, the automaton's
transitions on constructed states and at the right instants, the LQR law by hand, and the
tracked Nz against the equations of motion written out here."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from flightctl.cli import main
from flightctl.control import aerobench_lqr as L
from flightctl.control import gcas as G
from flightctl.control.registry import make
from flightctl.data import load
from flightctl.metrics.modes import mode_changes
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import INITIAL_STATE_KEYS, InitialState, scenario
from flightctl.sim.simulate import loop_config, simulate

PUBLISHED = load("aerobench_gcas")["published_scenario"]["result_table_model"]
TOL_ALT_FT = 0.1
"""the published lowest altitude is printed to 0.1 ft. Ours is 406.955 ft, AeroBench's own
code gives 406.928 ft (read at the same 1/30-s instants): the 0.027 ft are AeroBench's
mistyped idle-thrust entry (-170 for -710 lbf at 10,000 ft, Mach 0.6), which moves its run by
exactly that much when corrected (checked by patching its table at run time)"""
TOL_T_S = 0.005
"""the published times are rounded to 0.01 s; the instants are multiples of 1/30 s"""
RAD = math.pi / 180


def _state(**kw) -> np.ndarray:
    x = np.zeros(NX)
    x[X.VT], x[X.ALT], x[X.POWER] = 540.0, 800.0, 9.0
    for k, v in kw.items():
        x[getattr(X, k.upper())] = v
    return x


def _transition(mode: G.GcasMode, x, t=0.0, t_pull=0.0):
    new, tp = G.transition(
        ca.DM(mode.code), ca.DM(x), ca.DM(t), ca.DM(t_pull), lambda t, t0: t >= t0 + 2.0
    )
    return G.GcasMode.names()[int(new)], float(tp)


# ----------------------------------------------------------------------------- the automaton
@pytest.mark.parametrize(
    ("mode", "state", "expected"),
    [
        # standby arms when the nose is low and it is below the flight deck
        (G.GcasMode.STANDBY, {"theta": -0.2, "alpha": 0.05, "alt": 999.0}, "roll"),
        (G.GcasMode.STANDBY, {"theta": -0.2, "alpha": 0.05, "alt": 1000.0}, "standby"),
        (G.GcasMode.STANDBY, {"theta": 0.2, "alpha": 0.05, "alt": 500.0}, "standby"),
        # nose-level test wraps theta - alpha to the nearest multiple of 2 pi
        (G.GcasMode.STANDBY, {"theta": 0.1 + 2 * math.pi, "alpha": 0.05, "alt": 500.0}, "standby"),
        # roll -> pull with the wings level (|phi_w| < 5 deg) and the roll rate low (< 10 deg/s)
        (G.GcasMode.ROLL, {"phi": 4.9 * RAD, "p": 9.9 * RAD}, "pull"),
        (G.GcasMode.ROLL, {"phi": 2 * math.pi - 4.9 * RAD, "p": -9.9 * RAD}, "pull"),
        (G.GcasMode.ROLL, {"phi": 5.1 * RAD, "p": 0.0}, "roll"),
        (G.GcasMode.ROLL, {"phi": 0.0, "p": 10.1 * RAD}, "roll"),
        # the nose-level test is on theta - alpha: 0.03 - 0.05 is low (theta + alpha is not)
        (G.GcasMode.STANDBY, {"theta": 0.03, "alpha": 0.05, "alt": 500.0}, "roll"),
        # on the boundaries: theta = alpha is not nose high; |phi_w| = 5 deg is not level,
        # |p| = 10 deg/s not slow
        (G.GcasMode.STANDBY, {"theta": 0.05, "alpha": 0.05, "alt": 500.0}, "roll"),
        (G.GcasMode.ROLL, {"phi": G.WINGS_LEVEL_RAD}, "roll"),
        (G.GcasMode.ROLL, {"p": -G.ROLL_RATE_LOW_RPS}, "roll"),
        # pull -> standby once the nose is high and the pull has lasted 2 s
        (G.GcasMode.PULL, {"theta": 0.2, "alpha": 0.05}, "pull"),  # t = 0 < 2
    ],
)
def test_transitions_on_constructed_states(mode, state, expected):
    assert _transition(mode, _state(**state))[0] == expected


def test_pull_ends_after_two_seconds_with_the_nose_high_only():
    high, low = _state(theta=0.2, alpha=0.05), _state(theta=-0.2, alpha=0.05)
    assert _transition(G.GcasMode.PULL, high, t=2.5, t_pull=0.5)[0] == "standby"
    assert _transition(G.GcasMode.PULL, high, t=2.49, t_pull=0.5)[0] == "pull"
    assert _transition(G.GcasMode.PULL, low, t=9.0, t_pull=0.5)[0] == "pull"
    # one transition per instant: standby -> roll does not go on to pull at the same instant
    level_low = _state(theta=-0.2, alpha=0.05, alt=500.0)
    assert _transition(G.GcasMode.STANDBY, level_low)[0] == "roll"
    # entering the pull records its start time
    assert _transition(G.GcasMode.ROLL, _state(), t=1.25) == ("pull", 1.25)


def test_references_of_each_mode():
    x = _state(phi=0.3 + 2 * math.pi, p=0.1)
    for mode, nz, ps in (
        (G.GcasMode.STANDBY, 0.0, 0.0),
        (G.GcasMode.ROLL, 0.0, -4 * 0.3 - 2 * 0.1),
        (G.GcasMode.PULL, 5.0, 0.0),
    ):
        r = G.references(ca.DM(mode.code), ca.DM(x))
        assert float(r.nz_g) == pytest.approx(nz) and float(r.ps_rps) == pytest.approx(ps)
        assert float(r.ny_r) == 0.0 and float(r.throttle) == 0.0


def _gcas_loop(**options) -> ClosedLoopConfig:
    return loop_config(replace(scenario("aerobench-gcas").loop, options=tuple(options.items())))


def _fly(x0, duration_s=3.0, **options):
    sc = scenario("aerobench-gcas")
    v = dict(zip(INITIAL_STATE_KEYS, InitialState.from_state(x0).values, strict=True))
    sc = replace(
        sc,
        duration_s=duration_s,
        initial_state=InitialState(tuple(v[k] for k in INITIAL_STATE_KEYS)),
    )
    cfg = _gcas_loop(**options)
    return cfg, simulate(cfg, sc)


def test_a_standby_start_arms_at_the_first_instant_below_the_flight_deck():
    """Nose down at 1,100 ft: standby until the first 1/30-s instant whose state is below
    1,000 ft (found here from the recorded altitudes), then roll at that instant."""
    x0 = _state(theta=-0.4, alpha=0.04, alt=1100.0)
    cfg, traj = _fly(x0, 2.0, initial_mode="standby")
    changes = mode_changes(traj, cfg.controller)
    first_below = traj.time_s[np.flatnonzero(traj.states[:, X.ALT] < 1000.0)[0]]
    assert changes[0][1:] == ("standby", "roll")
    assert changes[0].time_s == pytest.approx(first_below, abs=1e-12)
    assert first_below > 0.1  # it did wait


def test_accumulated_and_exact_clocks_end_the_pull_where_aerobench_and_arithmetic_say():
    """Banked with the nose high: roll, then pull at some instant k0; the nose stays high, so
    the pull ends at the first instant k with t_k >= t_k0 + 2: t_k by repeated float addition
    of 1/30 (computed here in Python, as AeroBench forms its times) or k - k0 >= 60 counted."""
    acc = [0.0]
    for _ in range(200):
        acc.append(acc[-1] + 1 / 30)
    # the published run's pull begins at instant 33 (1.1 s): AeroBench's sums then end it at
    # instant 94 (3.133 s), not 93, because acc[93] = 3.0999999999999988 < acc[33] + 2
    assert next(k for k in range(33, 200) if acc[k] >= acc[33] + 2) == 94
    x0 = _state(phi=-0.5, theta=0.3, alpha=0.04, alt=3000.0)
    for clock in ("accumulated", "exact"):
        cfg, traj = _fly(x0, 4.5, initial_mode="roll", clock=clock)
        changes = mode_changes(traj, cfg.controller)
        assert [c[1:] for c in changes] == [("roll", "pull"), ("pull", "standby")], changes
        k0 = round(changes[0].time_s * 30)
        if clock == "accumulated":
            k = next(k for k in range(k0, 200) if acc[k] >= acc[k0] + 2)
        else:
            k = k0 + 60
        assert changes[1].time_s == pytest.approx(k / 30, abs=1e-9), clock


# ----------------------------------------------------------------------------- the LQR
def test_lqr_surfaces_by_hand():
    """At the operating point with zero integrators: the operating point's surfaces; a
    perturbation of alpha and p and an Nz integral move them by -K times it (K from the data
    file). The law reads only the state and the model of its context."""
    lqr, gains = L.AeroBenchLqr(), L.AeroBenchLqrGains()
    k = load("aerobench_gcas")["lqr"]
    cfg = _gcas_loop()
    model = F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere)
    refs = L.InnerReferences(0.0, 0.0, 0.0, 0.0)
    ctx = SimpleNamespace(x=ca.DM(_state(alpha=L.ALPHA_EQ_RAD)), model=model)
    out = lqr.law(ctx, ca.DM.zeros(3), gains, refs)
    np.testing.assert_allclose(np.degrees(np.array(out.u).ravel()), L.U_EQ_DEG, atol=1e-12)
    assert float(out.throttle) == L.THROTTLE_EQ
    ctx = SimpleNamespace(x=ca.DM(_state(alpha=L.ALPHA_EQ_RAD + 0.01, p=0.02)), model=model)
    out = lqr.law(ctx, ca.DM([0.1, 0.0, 0.0]), gains, refs)
    de = k["u_eq"]["elevator_deg"] - (k["k_long"][0] * 0.01 + k["k_long"][2] * 0.1)
    da = -(k["k_lat"][0][1] * 0.02)
    dr = -(k["k_lat"][1][1] * 0.02)
    np.testing.assert_allclose(np.degrees(np.array(out.u).ravel()), [de, da, dr], rtol=1e-12)
    # the integrators' rates: the tracked outputs minus the references
    assert float(out.integrator_rate[0]) == pytest.approx(float(out.nz_g))
    ps = 0.02 * math.cos(0.01)  # AeroBench's roll rate, with the perturbation alpha
    assert float(out.ps_rps) == pytest.approx(ps, rel=1e-12)


def test_lqr_law_by_hand_in_every_gain_and_integrator():
    """Every entry of K (from the data file): u = u_eq - K x_ctrl with all eight controller
    states perturbed (small enough that no surface reaches a limit); the integrators' rates
    are the tracked outputs minus non-zero references, Nz and Ny from the accelerometer at the
    commanded surfaces, ps with the perturbation angle and Ny_r = Ny + r."""
    from flightctl.analysis.accelerations import accelerometer
    from flightctl.model.actuators import surface_limits_rad

    k = load("aerobench_gcas")["lqr"]
    gain = np.zeros((3, 8))
    gain[0, :3], gain[1, 3:], gain[2, 3:] = k["k_long"], k["k_lat"][0], k["k_lat"][1]
    d_alpha, beta, p, q, r = 0.004, 0.003, 0.01, -0.008, 0.006
    xi = np.array([0.02, -0.01, 0.015])
    x = _state(alpha=L.ALPHA_EQ_RAD + d_alpha, beta=beta, p=p, q=q, r=r)
    want_deg = np.array(L.U_EQ_DEG) - gain @ [d_alpha, q, xi[0], beta, p, r, xi[1], xi[2]]
    assert np.all(np.abs(np.radians(want_deg)) < 0.5 * np.asarray(surface_limits_rad()))
    model = F16(aero=_gcas_loop().model_aero, atmosphere=_gcas_loop().atmosphere)
    refs = L.InnerReferences(2.0, 0.3, -0.05, 0.0)
    out = L.AeroBenchLqr().law(
        SimpleNamespace(x=ca.DM(x), model=model), ca.DM(xi), L.AeroBenchLqrGains(), refs
    )
    np.testing.assert_allclose(np.degrees(np.array(out.u).ravel()), want_deg, rtol=1e-12)
    u4 = ca.DM(np.r_[L.THROTTLE_EQ, np.radians(want_deg)])
    nz, ny = (float(v) for v in accelerometer(model, ca.DM(x), u4, L.STATION_FT))
    ps = p * math.cos(d_alpha) + r * math.sin(d_alpha)
    np.testing.assert_allclose(
        np.array(out.integrator_rate).ravel(), [nz - 2.0, ps - 0.3, ny + r + 0.05], rtol=1e-10
    )
    tracked = [float(v) for v in (out.nz_g, out.ps_rps, out.ny_r)]
    np.testing.assert_allclose(tracked, [nz, ps, ny + r], rtol=1e-10)


def test_tracked_nz_is_the_truths_accelerometer():
    """Along the published run, the LQR's Nz (the diagnostic nz_g) against -(a_z - 15 qdot)/g
    - 1 with a_z from the kinematics of the truth's state derivative (w_dot - q u + p v - g
    cos(theta) cos(phi)): no aerodynamic coefficient on this side."""
    sc = scenario("aerobench-gcas")
    cfg = loop_config(sc.loop)
    traj = simulate(cfg, sc)
    truth = F16(
        aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=f16_params(inertia_constants="exact")
    )
    f = truth.derivative_function.map(len(traj.time_s))
    xd = np.array(f(traj.states.T, np.column_stack([traj.throttle, traj.surfaces]).T)).T
    s = traj.states
    vt, a, b = s[:, X.VT], s[:, X.ALPHA], s[:, X.BETA]
    w_dot = (
        xd[:, X.VT] * np.sin(a) * np.cos(b)
        + vt * np.cos(a) * np.cos(b) * xd[:, X.ALPHA]
        - vt * np.sin(a) * np.sin(b) * xd[:, X.BETA]
    )
    uu, vv, g = vt * np.cos(a) * np.cos(b), vt * np.sin(b), truth.params.g_ft_s2
    a_z = w_dot - s[:, X.Q] * uu + s[:, X.P] * vv - g * np.cos(s[:, X.THETA]) * np.cos(s[:, X.PHI])
    kin = -(a_z - 15.0 * xd[:, X.Q]) / g - 1.0
    nz = traj.diagnostics["nz_g"]
    # the recorded diagnostic belongs to the first RK4 stage of each step, at the sample
    assert np.ptp(nz) > 4.0  # the pull reaches about 5 g
    np.testing.assert_allclose(nz[:-1], kin[:-1], atol=1e-6)


# ----------------------------------------------------------------------------- reproduction
def test_the_published_scenario_is_reproduced(capsys):
    """``flightctl simulate --scenario aerobench-gcas``: the lowest altitude and its time, and
    the roll -> pull and pull -> standby times, against the published table-model result."""
    assert main(["simulate", "--scenario", "aerobench-gcas", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["controller"] == "gcas" and not s["diverged"]
    assert s["min_altitude_ft"] == pytest.approx(PUBLISHED["min_altitude_ft"], abs=TOL_ALT_FT)
    assert s["min_altitude_s"] == pytest.approx(PUBLISHED["min_altitude_time_s"], abs=TOL_T_S)
    changes = [(c["before"], c["after"], c["time_s"]) for c in s["mode_changes"]]
    assert [c[:2] for c in changes] == [("roll", "pull"), ("pull", "standby")]
    assert changes[0][2] == pytest.approx(PUBLISHED["roll_to_pull_s"], abs=TOL_T_S)
    assert changes[1][2] == pytest.approx(PUBLISHED["pull_to_standby_s"], abs=TOL_T_S)
    assert s["envelope"]["passed"]


def test_the_exact_clock_ends_the_published_pull_at_3_10_s():
    sc = scenario("aerobench-gcas")
    cfg = _gcas_loop(inner="lqr", initial_mode="roll", clock="exact")
    traj = simulate(cfg, sc)
    changes = mode_changes(traj, cfg.controller)
    assert changes[1].time_s == pytest.approx(3.1, abs=1e-9)


def test_the_step_may_be_finer_than_the_instants():
    """1/300-s steps (ten per instant): the same modes at the same instants and the lowest
    altitude within 0.001 ft of the 1/30-s run (RK4 converged at the benchmark's step)."""
    sc = scenario("aerobench-gcas")
    coarse = simulate(loop_config(sc.loop), sc)
    fine_cfg = replace(loop_config(sc.loop), dt_s=1 / 300)
    fine = simulate(fine_cfg, sc)
    assert [c[1:] for c in mode_changes(fine, fine_cfg.controller)] == [
        c[1:] for c in mode_changes(coarse, fine_cfg.controller)
    ]
    assert [c.time_s for c in mode_changes(fine, fine_cfg.controller)] == pytest.approx(
        [c.time_s for c in mode_changes(coarse, fine_cfg.controller)], abs=1e-9
    )
    assert np.min(fine.states[::10, X.ALT]) == pytest.approx(
        np.min(coarse.states[:, X.ALT]), abs=1e-3
    )


def test_gcas_options_and_refusals():
    assert make("gcas").inner == "lqr" and make("gcas").commands_throttle
    with pytest.raises(ValueError, match="cannot be gcas"):
        make("gcas", inner="gcas")
    with pytest.raises(ValueError, match="unknown controller"):
        make("gcas", inner="lqg")
    with pytest.raises(ValueError, match="speed mode 'controller'"):
        ClosedLoopConfig(controller=make("backstepping"), speed_mode="controller")
    assert make("gcas", inner="indi").requires_actuators
    assert "lyapunov_v1" in make("gcas", inner="backstepping").diagnostic_names


def test_alpha_for_nz_solves_the_erred_models_nz_with_the_run_inputs_in_it():
    """Over an attitude loop the GCAS asks the controller's model for the alpha of an Nz: its
    Newton step must keep the model's run inputs (a force-model error of the run: the closed
    loop's symbols) in its expression. Checked against the residual Nz of the erred model
    evaluated here at the returned alpha, for errors of Cz of either sign. The Nz is that of
    the surfaces' positions, not of the last command (different symbols and values here: with
    actuators they differ)."""
    from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
    from flightctl.control.base import ControlContext, Reference

    plant = F16(params=f16_params(inertia_constants="exact"))
    f = ca.SX.sym("f", 3)
    model = with_moment_error(plant, ca.DM.zeros(len(MOMENT_COEFFICIENTS)), f)
    x, u, nz = ca.SX.sym("x", NX), ca.SX.sym("u", 3), ca.SX.sym("nz")
    u_cmd = ca.SX.sym("u_prev", 3)
    ctx = ControlContext(
        model=model, x=x, thrust=plant.thrust(x), ref=Reference(ca.SX.zeros(3), ca.SX.zeros(3), ca.SX.zeros(3)),
        u_prev=u_cmd, surfaces=u, period_s=0.01, actuated=True,
    )  # fmt: skip
    alpha = ca.Function("alpha", [x, u, u_cmd, nz, f], [G.alpha_for_nz(ctx, nz)])
    x0 = _state(vt=540.0, alt=3600.0, alpha=0.04, theta=-0.5)
    u0 = np.array([-0.02, 0.0, 0.0])
    cmd = np.array([-0.3, 0.1, -0.1])  # where the surfaces are going, not where they are
    for cz_err in (-0.1, 0.0, 0.15):
        errs = np.array([0.0, 0.0, cz_err])
        a = float(alpha(x0, u0, cmd, 3.0, errs))
        xa = np.array(x0, copy=True)
        xa[X.ALPHA] = a
        erred = with_moment_error(plant, np.zeros(len(MOMENT_COEFFICIENTS)), errs)
        co = erred.coefficients(ca.DM(xa), ca.DM(np.r_[0.0, u0]))
        p = plant.params
        qs = float(plant.air_data(xa[X.VT], xa[X.ALT]).qbar) * p.s_ft2
        n = -qs * float(co.cz) / (p.mass_slug * p.g_ft_s2) - 1.0
        assert abs(n - 3.0) < 1e-3, (cz_err, n)
    assert float(alpha(x0, u0, cmd, 3.0, [0, 0, 0.15])) < float(
        alpha(x0, u0, cmd, 3.0, [0, 0, -0.1])
    )


def test_the_loop_over_an_attitude_controller_builds_with_the_run_inputs():
    """The closed-loop step of the GCAS over backstepping and over INDI builds (no free
    symbols: the controller's force model holds the run's force factors)."""
    from flightctl.sim.closed_loop import build_step

    loop = scenario("aerobench-gcas").loop
    for inner in ("backstepping", "indi"):
        spec = replace(loop, options=(("inner", inner),), actuators=inner == "indi")
        assert build_step(loop_config(spec)).n_in() == 3


def test_over_an_attitude_loop_the_bank_command_is_the_nearest_wings_level():
    """Over an attitude controller the automaton's roll is a bank command: the multiple of
    2 pi nearest the bank in roll and pull, the bank itself in standby (no command)."""
    from flightctl.control.base import ControlContext, Reference

    gc = make("gcas", inner="backstepping")
    plant = F16(params=f16_params(inertia_constants="exact"))
    x, u, z = ca.SX.sym("x", NX), ca.SX.sym("u", 3), ca.SX.sym("z", gc.state_size())
    zero = ca.SX.zeros(3)
    ctx = ControlContext(
        model=plant, x=x, thrust=plant.thrust(x), ref=Reference(zero, zero, zero), u_prev=u,
        surfaces=u, period_s=0.01,
    )  # fmt: skip
    phi_cmd = ca.Function(
        "phi_cmd", [x, u, z], [gc.law(ctx, z, gc.gains).diagnostics["phi_cmd_rad"]]
    )
    u0 = np.array([-0.02, 0.0, 0.0])
    for phi in (0.3, 2 * math.pi - 0.2, -2 * math.pi + 0.4, 4.0):
        level = 2 * math.pi * round(phi / (2 * math.pi))
        for mode, want in ((G.GcasMode.STANDBY, phi), (G.GcasMode.ROLL, level),
                           (G.GcasMode.PULL, level)):  # fmt: skip
            z0 = gc.initial_state(_state(phi=phi), u0)
            z0[G.D_MODE] = mode.code
            got = float(phi_cmd(_state(phi=phi), u0, z0))
            assert got == pytest.approx(want, abs=1e-12), (phi, mode)


def _discrete_update(gc, step_s):
    """``gc.discrete_update`` as a function of (x, z) at the step ``step_s``."""
    from flightctl.control.base import ControlContext, Reference

    plant = F16(params=f16_params(inertia_constants="exact"))
    x, u, z = ca.SX.sym("x", NX), ca.SX.sym("u", 3), ca.SX.sym("z", gc.state_size())
    zero = ca.SX.zeros(3)
    ctx = ControlContext(
        model=plant, x=x, thrust=plant.thrust(x), ref=Reference(zero, zero, zero), u_prev=u,
        surfaces=u, period_s=step_s,
    )  # fmt: skip
    return ca.Function("update", [x, z], [gc.discrete_update(ctx, z, gc.gains, step_s)])


@pytest.mark.parametrize("clock", ["accumulated", "exact"])
@pytest.mark.parametrize("per_instant", [1, 10])
@pytest.mark.parametrize(("k_pull", "k_end_accumulated"), [(33, 94), (21, 81)])
def test_the_mode_update_steps_the_clock_and_changes_mode_at_the_instants_only(
    clock, per_instant, k_pull, k_end_accumulated
):
    """The update evaluated step by step (no compilation), banked until instant k_pull and
    level after, nose high: roll -> pull at k_pull and pull -> standby at the first instant k
    with t_k >= t_pull + 2, t_k formed here in Python: by repeated float addition of 1/30 for
    the accumulated clock (from instant 33, as the published run, the sums end it at 94, not 93;
    from 21, t_81 = t_21 + 2 exactly and it ends at 81), k - k_pull >= 60 for the exact. With ten
    steps per instant the mode changes only at the instants' steps. The clock, the pull's
    start, the step's time and the inner loop's state are each checked at every step."""
    gc = make("gcas", initial_mode="roll", clock=clock)
    step_s = 1 / (30 * per_instant)
    update = _discrete_update(gc, step_s)
    banked, level = _state(phi=0.5, theta=0.3, alpha=0.04), _state(theta=0.3, alpha=0.04)
    acc = [0.0]
    for _ in range(120):
        acc.append(acc[-1] + 1 / 30)
    if clock == "accumulated":
        k_end = next(k for k in range(k_pull, 121) if acc[k] >= acc[k_pull] + 2)
        assert k_end == k_end_accumulated
        pull_start = acc[k_pull]  # the clock's reading at the pull's instant
    else:
        k_end, pull_start = k_pull + 60, float(k_pull)
    z = gc.initial_state(banked, None)
    inner = np.array([0.3, -0.2, 0.7])
    z[G.N_DISCRETE :] = inner
    t_now, mode = 0.0, "roll"
    for n in range(100 * per_instant):
        k, at = divmod(n, per_instant)
        x = level if k >= k_pull else banked
        z = np.array(update(x, z)).ravel()
        t_now += step_s
        if at == 0:  # the update at instant k
            if k == k_pull:
                mode = "pull"
            elif k == k_end:
                mode = "standby"
        assert G.GcasMode.names()[round(z[G.D_MODE])] == mode, (n, k)
        clock_next = acc[k + 1] if clock == "accumulated" else k + 1
        assert z[G.D_CLOCK] == pytest.approx(clock_next, abs=1e-12), n
        want_pull = 0.0 if n < k_pull * per_instant else pull_start
        assert z[G.D_T_PULL] == pytest.approx(want_pull, abs=1e-12), n
        assert z[G.D_TIME] == pytest.approx(t_now, abs=1e-12)
        np.testing.assert_array_equal(z[G.N_DISCRETE :], inner)


def test_a_step_longer_than_the_mode_period_is_refused():
    with pytest.raises(ValueError, match="every 1/30 s: a step of 0.04 s is longer"):
        _discrete_update(make("gcas"), 0.04)
    _discrete_update(make("gcas"), 1 / 30)  # the period itself is admitted


def test_over_its_lqr_the_autopilot_flies_the_lqr_on_the_modes_references():
    """The law of the GCAS over AeroBench's LQR, by hand: u = u_eq - K x_ctrl (K from the data
    file) with the integrators from the controller's state after the four discrete entries;
    the throttle the operating point's; the discrete entries' rates zero and the integrators'
    the tracked outputs minus the mode's references (pull: Nz 5 g; roll: ps = -4 phi - 2 p),
    Nz and Ny from the accelerometer; the diagnostics the mode, Nz, ps and their references."""
    from flightctl.analysis.accelerations import accelerometer

    k = load("aerobench_gcas")["lqr"]
    gain = np.zeros((3, 8))
    gain[0, :3], gain[1, 3:], gain[2, 3:] = k["k_long"], k["k_lat"][0], k["k_lat"][1]
    gc = make("gcas")
    model = F16(aero=_gcas_loop().model_aero, atmosphere=_gcas_loop().atmosphere)
    d_alpha, beta, p, q, r, phi = 0.004, 0.003, 0.01, -0.008, 0.006, 0.05
    x = _state(alpha=L.ALPHA_EQ_RAD + d_alpha, beta=beta, p=p, q=q, r=r, phi=phi)
    xi = np.array([0.02, -0.01, 0.015])
    want_deg = np.array(L.U_EQ_DEG) - gain @ [d_alpha, q, xi[0], beta, p, r, xi[1], xi[2]]
    u4 = ca.DM(np.r_[L.THROTTLE_EQ, np.radians(want_deg)])
    nz, ny = (float(v) for v in accelerometer(model, ca.DM(x), u4, L.STATION_FT))
    ps = p * math.cos(d_alpha) + r * math.sin(d_alpha)
    for mode, nz_ref, ps_ref in ((G.GcasMode.PULL, 5.0, 0.0),
                                 (G.GcasMode.ROLL, 0.0, -4 * phi - 2 * p)):  # fmt: skip
        z = ca.DM(np.r_[mode.code, 0.4, 0.2, 0.5, xi])
        out = gc.law(SimpleNamespace(x=ca.DM(x), model=model), z, gc.gains)
        np.testing.assert_allclose(np.degrees(np.array(out.u).ravel()), want_deg, rtol=1e-12)
        assert float(out.throttle) == L.THROTTLE_EQ
        np.testing.assert_allclose(
            np.array(ca.evalf(out.state_rate)).ravel(),  # SX: its zeros are symbolic
            [0.0, 0.0, 0.0, 0.0, nz - nz_ref, ps - ps_ref, ny + r],
            rtol=1e-10, atol=1e-15,
        )  # fmt: skip
        diag = {n: float(v) for n, v in out.diagnostics.items()}
        assert set(diag) == set(gc.diagnostic_names)
        assert diag["gcas_mode"] == mode.code and diag["nz_ref_g"] == nz_ref
        assert diag["nz_g"] == pytest.approx(nz, rel=1e-10)
        assert diag["ps_rps"] == pytest.approx(ps, rel=1e-12)
        assert diag["ps_ref_rps"] == pytest.approx(ps_ref, rel=1e-12)


def test_the_state_holds_the_mode_the_clock_the_filter_and_the_inner_loop():
    """Sizes: 4 discrete entries + 3 LQR integrators, or + 9 filter states + the attitude
    controller's own. The initial state: the initial mode's code and a zero clock; over an
    attitude loop the filter starts at the initial alpha, beta, phi with zero derivatives and
    the inner controller's state follows (zero filter without an initial state)."""
    assert make("gcas").state_size() == 7
    assert make("gcas", inner="backstepping").state_size() == 4 + 9
    indi = make("gcas", inner="indi", initial_mode="pull")
    assert indi.state_size() == 4 + 9 + indi.inner_controller.state_size() == 25
    for mode in G.GcasMode:
        z = make("gcas", initial_mode=mode.value).initial_state(_state(), None)
        np.testing.assert_array_equal(z, [mode.code, 0, 0, 0, 0, 0, 0])
    x0 = _state(alpha=0.07, beta=-0.02, phi=0.4, p=0.1, q=0.2, r=0.3)
    u0 = np.array([-0.03, 0.01, 0.02])
    z = indi.initial_state(x0, u0)
    assert z[G.D_MODE] == G.GcasMode.PULL.code and not np.any(z[1:4])
    np.testing.assert_array_equal(
        z[4:13].reshape(3, 3, order="F"), [[0.07, -0.02, 0.4], [0, 0, 0], [0, 0, 0]]
    )
    np.testing.assert_array_equal(z[13:], indi.inner_controller.initial_state(x0, u0))
    assert np.any(z[13:] != 0)
    assert not np.any(indi.initial_state(None, None)[4:13])


@pytest.mark.parametrize("inner", ["backstepping", "indi"])
def test_over_an_attitude_loop_the_filter_feeds_the_inner_law_its_reference(inner):
    """Over an attitude controller, evaluated without compiling in the pull and the roll: the
    command filter's rates by hand (zeta 1: x''' = w^3 (c - x) - 3 w^2 x' - 3 w x'', per
    channel, c = the alpha and bank commands and zero sideslip), the inner law given the
    filter's rows as its reference and derivatives and its own part of the state (its
    command, and its state rate after the discrete entries' zeros and the filter's), the
    operating point's throttle, and Nz the accelerometer's at the pilot station under the
    commanded surfaces."""
    from flightctl.analysis.accelerations import accelerometer
    from flightctl.control.base import ControlContext, Reference

    gc = make("gcas", inner=inner)
    w = gc.filter_omega_rps
    plant = F16(params=f16_params(inertia_constants="exact"))
    x, u, s = ca.SX.sym("x", NX), ca.SX.sym("u", 3), ca.SX.sym("s", 3)
    z = ca.SX.sym("z", gc.state_size())
    zero = ca.SX.zeros(3)
    ctx = ControlContext(
        model=plant, x=x, thrust=plant.thrust(x), ref=Reference(zero, zero, zero), u_prev=u,
        surfaces=s, period_s=0.01, actuated=gc.requires_actuators,
    )  # fmt: skip
    out = gc.law(ctx, z, gc.gains)
    names = list(out.diagnostics)
    law = ca.Function("law", [x, u, s, z], [out.u, out.throttle, out.state_rate,
                                           *out.diagnostics.values()])  # fmt: skip
    rng = np.random.default_rng(3)
    x0 = _state(alpha=0.06, beta=0.01, phi=0.4, theta=-0.3, p=0.05, q=0.02, r=-0.01, alt=900.0)
    u0, s0 = np.array([-0.03, 0.01, 0.0]), np.array([-0.02, 0.005, 0.002])
    xf = np.array([[0.05, 0.02, 0.3], [0.01, -0.02, 0.2], [-0.1, 0.05, 0.4]])  # rows x, x', x''
    inner_state = rng.normal(0.0, 0.05, gc.inner_controller.state_size())
    for mode in (G.GcasMode.PULL, G.GcasMode.ROLL):
        z0 = np.r_[mode.code, 0.4, 0.2, 0.5, xf.ravel(order="F"), inner_state]
        got = law(x0, u0, s0, z0)
        diag = dict(zip(names, (float(v) for v in got[3:]), strict=True))
        assert set(diag) == set(gc.diagnostic_names)
        cmd = np.array([diag["alpha_cmd_rad"], 0.0, diag["phi_cmd_rad"]])
        xf_dot = np.vstack([xf[1], xf[2], w**3 * (cmd - xf[0]) - 3 * w**2 * xf[1] - 3 * w * xf[2]])
        # the inner law on the filter's rows, evaluated on its own
        ictx = ControlContext(
            model=plant, x=x, thrust=plant.thrust(x),
            ref=Reference(ca.DM(xf[0]), ca.DM(xf[1]), ca.DM(xf[2])), u_prev=u, surfaces=s,
            period_s=0.01, actuated=gc.requires_actuators,
        )  # fmt: skip
        iz = ca.SX.sym("iz", len(inner_state))
        iout = gc.inner_controller.law(ictx, iz, gc.gains)
        rate = iout.state_rate if iout.state_rate is not None else ca.SX(0, 1)
        ilaw = ca.Function("inner", [x, u, s, iz], [iout.u, rate])
        want_u, want_rate = (np.array(v).ravel() for v in ilaw(x0, u0, s0, inner_state))
        np.testing.assert_allclose(np.array(got[0]).ravel(), want_u, rtol=1e-12, atol=1e-15)
        assert float(got[1]) == L.THROTTLE_EQ
        np.testing.assert_allclose(
            np.array(got[2]).ravel(), np.r_[0, 0, 0, 0, xf_dot.ravel(order="F"), want_rate],
            rtol=1e-12, atol=1e-12,
        )  # fmt: skip
        u4 = ca.DM(np.r_[L.THROTTLE_EQ, want_u])
        nz = float(accelerometer(plant, ca.DM(x0), u4, L.STATION_FT)[0])
        assert diag["nz_g"] == pytest.approx(nz, rel=1e-12)
        assert diag["nz_ref_g"] == (5.0 if mode is G.GcasMode.PULL else 0.0)
        assert diag["gcas_mode"] == mode.code


def test_the_lqrs_roll_rate_angle_and_station_options():
    """``roll_rate_angle = "alpha"`` tracks the stability-axis roll rate p cos(alpha) +
    r sin(alpha) (AeroBench's perturbation form uses alpha - alpha_eq); the options are parsed
    from their names, the station stored as a float; a bad angle or station is one line."""
    x = _state(alpha=0.3, p=0.2, r=-0.1)
    ctx = SimpleNamespace(x=ca.DM(x), model=F16(aero=_gcas_loop().model_aero))
    u = ca.DM([-0.01, 0.0, 0.0])
    for angle, a in (("alpha", 0.3), ("perturbation", 0.3 - L.ALPHA_EQ_RAD)):
        lqr = L.AeroBenchLqr(roll_rate_angle=angle)
        assert lqr.roll_rate_angle is L.RollRateAngle(angle)
        _, ps, _ = L.tracked_outputs(ctx, u, 0.5, lqr.station_ft, lqr.roll_rate_angle)
        assert float(ps) == pytest.approx(0.2 * math.cos(a) - 0.1 * math.sin(a), rel=1e-14)
    station = L.AeroBenchLqr(station_ft=10)
    assert type(station.station_ft) is float and station.station_ft == 10.0
    assert L.AeroBenchLqr.state_size() == 3
    bad = [
        ({"roll_rate_angle": "x"}, "unknown roll-rate angle 'x': use one of perturbation, alpha"),
        ({"station_ft": "a"}, "station_ft must be a number of feet, got 'a'"),
        ({"station_ft": math.nan}, "station_ft must be a number of feet, got nan"),
        ({"station_ft": True}, "station_ft must be a number of feet, got True"),
    ]
    for kw, message in bad:
        with pytest.raises(ValueError) as exc:
            L.AeroBenchLqr(**kw)
        assert str(exc.value) == message


def test_the_gcas_options_are_parsed_passed_on_and_refused_in_one_line():
    """Built directly (not by ``make``): the mode and clock parsed from their names, the
    LQR's options passed to it, and each bad option refused with its whole message."""
    from flightctl.control.indi import INDIGains

    g = G.Gcas(initial_mode="pull", clock="exact", roll_rate_angle="alpha", station_ft=10.0)
    assert g.initial_mode is G.GcasMode.PULL and g.clock is G.Clock.EXACT
    assert g._lqr == L.AeroBenchLqr(station_ft=10.0, roll_rate_angle="alpha")
    bad = [
        ({"initial_mode": "x"}, "unknown GCAS mode 'x': use one of standby, roll, pull"),
        ({"clock": "y"}, "unknown GCAS clock 'y': use one of accumulated, exact"),
        ({"inner": 3}, "gcas option inner must be a controller name, got 3"),
        ({"inner": "gcas"}, "gcas option inner cannot be gcas itself"),
        ({"gains": INDIGains()}, "gcas over lqr takes AeroBenchLqrGains, got INDIGains"),
        ({"inner": "indi", "gains": L.AeroBenchLqrGains()},
         "gcas over indi takes INDIGains, got AeroBenchLqrGains"),
    ]  # fmt: skip
    for kw, message in bad:
        with pytest.raises(ValueError) as exc:
            G.Gcas(**kw)
        assert str(exc.value) == message
    assert G.Gcas(inner="indi", gains=INDIGains(k2=12.0)).gains.k2 == 12.0


def test_with_a_step_that_does_not_divide_the_period_the_mode_changes_within_half_a_step():
    """Steps of 1/78 s (2.6 per instant): the update at instant k happens at the first step
    boundary n with n / 78 >= k / 30 - 1 / 156 (found here in Python), so the roll -> pull of
    instant 4 (10.4 steps) is taken at step 10, not 11."""
    gc = make("gcas", initial_mode="roll", clock="exact")
    step_s = 1 / 78
    update = _discrete_update(gc, step_s)
    banked, level = _state(phi=0.5, theta=0.3, alpha=0.04), _state(theta=0.3, alpha=0.04)
    boundary = [next(n for n in range(100) if n * step_s >= k / 30 - step_s / 2) for k in range(6)]
    assert boundary[4] == 10
    z = gc.initial_state(banked, None)
    for n in range(14):
        x = level if n >= boundary[4] else banked
        z = np.array(update(x, z)).ravel()
        assert G.GcasMode.names()[round(z[G.D_MODE])] == ("pull" if n >= 10 else "roll"), n


def test_over_a_stateless_users_law_without_a_state_rate_the_gcas_state_has_no_inner_part():
    """A user's attitude law with no state leaves ``state_rate`` None (the ControlOutput
    default; no shipped controller does): the GCAS's state rate is then its discrete entries'
    zeros and the filter's rates alone, 4 + 9 entries."""
    from dataclasses import dataclass as _dataclass

    from flightctl.control.base import ControlContext, Controller, ControlOutput, Reference
    from flightctl.control.hold import NoGains
    from flightctl.control.registry import register, unregister

    @_dataclass(frozen=True)
    class Elevator(Controller):
        name = "test-gcas-elevator"
        description = "elevator from the alpha reference's error, no state"
        gains: NoGains = NoGains()

        def state_size(self) -> int:
            return 0

        def law(self, ctx, state, gains):
            return ControlOutput(u=ca.vertcat(-(ctx.ref.x1d[0] - ctx.x[X.ALPHA]), 0.0, 0.0))

    register(Elevator)
    try:
        gc = G.Gcas(inner=Elevator.name)
        assert gc.state_size() == 13
        plant = F16(params=f16_params(inertia_constants="exact"))
        x, u, z = ca.SX.sym("x", NX), ca.SX.sym("u", 3), ca.SX.sym("z", 13)
        zero = ca.SX.zeros(3)
        ctx = ControlContext(
            model=plant, x=x, thrust=plant.thrust(x), ref=Reference(zero, zero, zero), u_prev=u,
            surfaces=u, period_s=0.01,
        )  # fmt: skip
        out = gc.law(ctx, z, gc.gains)
        assert out.state_rate.shape == (13, 1)
        xf = np.array([[0.05, 0.02, 0.3], [0.01, -0.02, 0.2], [-0.1, 0.05, 0.4]])
        z0 = np.r_[G.GcasMode.STANDBY.code, 0.0, 0.0, 0.0, xf.ravel(order="F")]
        f = ca.Function("f", [x, u, z], [out.state_rate, out.diagnostics["phi_cmd_rad"]])
        x0 = _state(phi=0.3)
        rate, phi_cmd = (np.array(v).ravel() for v in f(x0, np.zeros(3), z0))
        w = gc.filter_omega_rps
        a_cmd = float(ca.evalf(ca.substitute(out.diagnostics["alpha_cmd_rad"],
                                             ca.vertcat(x, u, z), ca.DM(np.r_[x0, 0, 0, 0, z0]))))  # fmt: skip
        # the filter's commands: standby holds the bank (phi itself, not the code's output);
        # the alpha of the nz reference is alpha_for_nz's (its own test above)
        assert phi_cmd[0] == x0[X.PHI]
        cmd = np.array([a_cmd, 0.0, x0[X.PHI]])
        xf_dot = np.vstack([xf[1], xf[2], w**3 * (cmd - xf[0]) - 3 * w**2 * xf[1] - 3 * w * xf[2]])
        np.testing.assert_allclose(rate, np.r_[0, 0, 0, 0, xf_dot.ravel(order="F")], rtol=1e-12)
    finally:
        unregister(Elevator.name)
