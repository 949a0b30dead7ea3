"""Wind, turbulence, gusts and failures in the closed loop: today's run when they are idle, the
failures' effects exactly as specified, the gusts' shape, and one-line refusals."""

import functools
import math
from dataclasses import replace

import numpy as np
import pytest
import tomli_w

from flightctl.control.registry import make
from flightctl.io import parse_toml
from flightctl.metrics.envelope import run_signals
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.gust import Gust, gust_velocities
from flightctl.model.params import f16_params
from flightctl.model.round_earth import RX
from flightctl.model.state import X
from flightctl.model.turbulence import Turbulence
from flightctl.model.wind import Shear, Wind
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, RunParams, run_step
from flightctl.sim.environment import environment, parse_environment
from flightctl.sim.faults import NEVER_S, Failures, SensorFault, SurfaceFailure
from flightctl.sim.plants import PlantKind, Site, nominal_params, truth_of
from flightctl.sim.scenario import paper_scenario, scenario_from_dict, scenario_to_dict
from flightctl.sim.sensors import SensorLevels, Sensors
from flightctl.sim.simulate import setup_run, simulate
from flightctl.validation import ParameterError

SURFACE = {"elevator": 0, "aileron": 1, "rudder": 2}
VM = {"compiled": False}
"""short runs on CasADi's virtual machine: the same numbers as the compiled run (a tested
property of flightctl.sim.rolled), without a C compilation per structure"""


def _fail(surface, kind, t=1.0, **kw):
    return Failures(((surface, SurfaceFailure(surface, kind, t, **kw)),))


def test_idle_wind_turbulence_gusts_and_failures_fly_todays_run_bit_for_bit():
    """Every table present, every number idle: zero wind with a zero shear, turbulence scaled
    to zero, a gust of zero amplitude, a loss of nothing and a stuck surface that never sticks,
    with actuators and sensors: the same numbers as the loop without them."""
    base = ClosedLoopConfig(
        controller=make("indi"),
        actuators=Actuators(),
        sensors=Sensors(delay_steps=1),
        sensor_levels=SensorLevels.quiet(),
    )
    idle = replace(
        base,
        wind=Wind(shear=Shear.LINEAR, reference_altitude_ft=10000.0),
        turbulence=Turbulence("severe", 0.0),
        gusts=(Gust("w", 0.0, 300.0, 1.0),),
        failures=Failures(
            (
                ("e", SurfaceFailure("elevator", "loss", 1.0, loss_rel=0.0)),
                ("a", SurfaceFailure("aileron", "stuck", NEVER_S)),
            ),
            (("q", SensorFault("q", "bias", 1.0, bias=0.0)),),
        ),
    )
    a = simulate(base, duration_s=4.0)
    b = simulate(idle, duration_s=4.0)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.deflections, b.deflections)
    np.testing.assert_array_equal(a.surfaces, b.surfaces)
    assert b.air_velocity_ned is not None and not np.any(b.air_velocity_ned)
    # the envelope's Nz and roll acceleration, computed with the (idle) air and losses flown
    assert not np.any(b.air_motion) and not np.any(b.surface_loss)
    for one, two in zip(run_signals(base, a), run_signals(idle, b), strict=True):
        np.testing.assert_array_equal(one, two)


@pytest.mark.parametrize("actuators", [None, Actuators()], ids=["commands", "actuators"])
@pytest.mark.parametrize("position", [None, math.radians(-3.0)], ids=["current", "given"])
def test_a_stuck_surface_holds_its_position_exactly(actuators, position):
    cfg = ClosedLoopConfig(
        actuators=actuators, failures=_fail("aileron", "stuck", 2.0, position_rad=position)
    )
    traj = simulate(cfg, duration_s=5.0, **VM)
    k = int(np.searchsorted(traj.time_s, 2.0 - 1e-9))
    held = traj.surfaces[k + 1 :, 1]
    assert np.all(held == held[0]), "the stuck aileron moved"
    if position is None:
        # where it was when it stuck: the position the plant had at the failure
        assert held[0] == traj.surfaces[k if actuators else k - 1, 1]
    else:
        assert held[0] == position
    free = simulate(replace(cfg, failures=None), duration_s=5.0, **VM)
    assert np.ptp(free.surfaces[k + 1 :, 1]) > 1e-3  # it would have moved
    np.testing.assert_array_equal(traj.states[: k + 1], free.states[: k + 1])  # nothing before t


def _half_loss_inputs(surface: str):
    """(inputs, the same with ``surface`` at zero, a half loss of it, its index)."""
    u = np.array([0.3, math.radians(-4.0), math.radians(5.0), math.radians(-6.0)])
    i = SURFACE[surface]
    off = u.copy()
    off[1 + i] = 0.0
    loss = [None, None, None]
    loss[i] = 0.5
    return u, off, tuple(loss), i


@pytest.mark.parametrize("surface, moment", [("elevator", X.Q), ("aileron", X.P), ("rudder", X.R)])
def test_a_half_loss_halves_the_surfaces_aerodynamic_increment(surface, moment):
    plant = F16(params=f16_params(inertia_constants="exact"))
    x = np.array([480.0, 0.08, 0.03, 0.2, 0.1, 0.3, 0.2, 0.05, -0.04, 0, 0, 9000.0, 40.0])
    u, off, loss, i = _half_loss_inputs(surface)
    full, zero = state_derivative(x, u, plant), state_derivative(x, off, plant)
    half = state_derivative(x, u, plant, surface_loss=loss)
    # the moment's rate is affine in the moment coefficients: half the increment exactly
    assert half[moment] - zero[moment] == pytest.approx(
        0.5 * (full[moment] - zero[moment]), rel=1e-12
    )
    np.testing.assert_allclose(half - zero, 0.5 * (full - zero), rtol=1e-9, atol=1e-12)
    assert abs(full[moment] - zero[moment]) > 1e-3  # the surface does move that moment
    lost = state_derivative(x, u, plant, surface_loss=tuple(1.0 if v else None for v in loss))
    np.testing.assert_allclose(lost, zero, rtol=1e-12, atol=1e-14)


def test_a_loss_strikes_at_its_time_and_not_before():
    cfg = ClosedLoopConfig(failures=_fail("elevator", "loss", 3.0, loss_rel=0.75))
    hit = simulate(cfg, duration_s=6.0, **VM)
    free = simulate(ClosedLoopConfig(), duration_s=6.0, **VM)
    k = int(np.searchsorted(hit.time_s, 3.0 - 1e-9))
    np.testing.assert_array_equal(hit.states[: k + 1], free.states[: k + 1])
    assert np.max(np.abs(hit.states[k + 2 :, X.Q] - free.states[k + 2 :, X.Q])) > 1e-4


def test_a_floating_surface_trails_in_the_local_flow():
    """Without actuators the floating tail is at -alpha of the air (the rudder at +beta) from
    the failure on; with actuators it reaches it through the float lag."""
    cfg = ClosedLoopConfig(
        failures=Failures(
            (
                ("e", SurfaceFailure("elevator", "float", 1.0)),
                ("r", SurfaceFailure("rudder", "float", 1.0)),
            )
        )
    )
    traj = simulate(cfg, duration_s=3.0, **VM)
    k = int(np.searchsorted(traj.time_s, 1.0 - 1e-9))
    lim = surface_limits_rad()
    np.testing.assert_array_equal(
        traj.surfaces[k:-1, 0],
        np.clip(-traj.air_data[k:-1, 1], -lim[0], lim[0])
        if traj.air_data is not None
        else np.clip(-traj.states[k:-1, X.ALPHA], -lim[0], lim[0]),
    )
    np.testing.assert_array_equal(
        traj.surfaces[k:-1, 2], np.clip(traj.states[k:-1, X.BETA], -lim[2], lim[2])
    )
    tau = 0.2
    cfg = ClosedLoopConfig(
        actuators=Actuators(), failures=_fail("elevator", "float", 1.0, float_tau_s=tau)
    )
    act = simulate(cfg, duration_s=3.0, **VM)
    late = act.time_s > 1.0 + 5 * tau
    # a first-order lag behind -alpha: within what alpha moves over a few lags
    gap = act.surfaces[late, 0] + act.states[late, X.ALPHA]
    assert np.max(np.abs(gap)) < 5 * tau * np.max(
        np.abs(np.gradient(act.states[:, X.ALPHA], act.time_s))
    )


def test_a_slowed_actuator_moves_within_its_reduced_rate_limit():
    cfg = ClosedLoopConfig(
        actuators=Actuators(),
        failures=_fail("aileron", "slow", 1.0, rate_limit_rel=0.25, bandwidth_rel=0.5),
    )
    traj = simulate(cfg, paper_scenario(), duration_s=4.0, **VM)
    free = simulate(replace(cfg, failures=None), duration_s=4.0, **VM)
    limit = 0.25 * Actuators().rate_limits_rps[1]
    after = traj.time_s[1:] > 1.0 + 1e-9
    rate = np.abs(np.diff(traj.surfaces[:, 1]) / np.diff(traj.time_s))
    assert np.max(rate[after]) <= limit * (1 + 1e-9)
    assert np.max(np.abs(np.diff(free.surfaces[:, 1]) / np.diff(free.time_s))[after]) > limit


@functools.lru_cache(maxsize=8)
def _step(cfg):
    return run_step(cfg), setup_run(cfg, paper_scenario(), duration_s=1.0)


def _control_at(cfg, q, t):
    """The surface command of one step at the trim with pitch rate ``q`` at time ``t``."""
    step, setup = _step(cfg)
    z = setup.z0.copy()
    z[Layout.of(cfg).plant][X.Q] = q
    r = np.concatenate([setup.commands[:, 0], [t]])
    _, out = step(z, r, setup.params.vector())
    return np.asarray(out[:3]).ravel()


def test_sensor_faults_change_what_the_controller_reads():
    plain = ClosedLoopConfig(failures=Failures((), (("n", SensorFault("q", "bias", NEVER_S)),)))
    bias = ClosedLoopConfig(
        failures=Failures((), (("b", SensorFault("q", "bias", 1.0, bias=0.02)),))
    )
    # a bias: the controller reads q + bias from the failure on, q before it
    np.testing.assert_array_equal(_control_at(bias, 0.01, 2.0), _control_at(plain, 0.03, 2.0))
    np.testing.assert_array_equal(_control_at(bias, 0.01, 0.5), _control_at(plain, 0.01, 0.5))
    # a dropout reads zero while it lasts
    drop = ClosedLoopConfig(
        failures=Failures((), (("d", SensorFault("q", "dropout", 1.0, duration_s=0.5)),))
    )
    np.testing.assert_array_equal(_control_at(drop, 0.03, 1.2), _control_at(plain, 0.0, 1.2))
    np.testing.assert_array_equal(_control_at(drop, 0.03, 1.6), _control_at(plain, 0.03, 1.6))
    # a stuck sensor: after the failure the true q no longer reaches the controller
    stuck = ClosedLoopConfig(failures=Failures((), (("s", SensorFault("q", "stuck", 1.0)),)))
    np.testing.assert_array_equal(_control_at(stuck, 0.01, 2.0), _control_at(stuck, 0.05, 2.0))
    assert np.any(_control_at(stuck, 0.01, 0.5) != _control_at(stuck, 0.05, 0.5))


def test_the_one_minus_cosine_gust_has_the_standards_shape_and_peak():
    v, dm, vm, t0 = 500.0, 250.0, -12.0, 1.0
    t = np.linspace(0.0, 4.0, 4001)
    x = v * (t - t0)
    ramp = np.where(x < 0, 0.0, np.where(x <= dm, vm / 2 * (1 - np.cos(np.pi * x / dm)), vm))
    np.testing.assert_allclose(Gust("w", vm, dm, t0).velocity(t, v), ramp, atol=1e-12)
    pulse = np.where((x < 0) | (x > 2 * dm), 0.0, vm / 2 * (1 - np.cos(np.pi * x / dm)))
    got = Gust("w", vm, dm, t0, "pulse").velocity(t, v)
    np.testing.assert_allclose(got, pulse, atol=1e-12)
    assert got.min() == pytest.approx(vm) and t[got.argmin()] == pytest.approx(
        t0 + dm / v, abs=1e-3
    )
    # in a run: the gust rows are the formula, along their axis only
    cfg = ClosedLoopConfig(gusts=(Gust("w", vm, dm, t0, "pulse"),))
    setup = setup_run(cfg, paper_scenario(), duration_s=4.0)
    np.testing.assert_allclose(
        setup.gusts[2],
        Gust("w", vm, dm, t0, "pulse").velocity(np.arange(setup.steps) * cfg.dt_s, 500.0),
    )
    assert not np.any(setup.gusts[[0, 1, 3, 4, 5]])
    np.testing.assert_allclose(gust_velocities(cfg.gusts, t, v)[2], pulse, atol=1e-12)


def test_a_vertical_gust_changes_the_aerodynamic_alpha_and_not_the_states():
    cfg = ClosedLoopConfig(gusts=(Gust("w", 20.0, 100.0, 0.0),))
    traj = simulate(cfg, duration_s=0.5, **VM)
    # at t = 0.2 s the 20-ft/s downdraft is fully on: alpha of the air is less by about
    # atan(20 / 500) than the state's (the gust w is along body z; alpha ~ 2.7 deg)
    k = 40
    x = traj.states[k]
    uu, ww = (
        x[X.VT] * math.cos(x[X.ALPHA]) * math.cos(x[X.BETA]),
        x[X.VT] * math.sin(x[X.ALPHA]) * math.cos(x[X.BETA]),
    )
    assert traj.air_data[k, 1] == pytest.approx(math.atan2(ww - 20.0, uu), abs=1e-12)


def test_environment_tables_are_refused_in_one_line():
    bad = [
        (
            {"wind": {"speed_fps": 10, "shear_fps_per_kft": 2}},
            'wind.shear must be "linear" when wind.shear_fps_per_kft is given',
        ),
        ({"wind": {"speed": 10}}, "unknown key(s) 'speed'"),
        ({"turbulence": {"level": "strong"}}, "turbulence.level must be one of"),
        ({"turbulence": {"form": "kolmogorov"}}, "turbulence.form must be one of"),
        ({"gusts": {"g": {"axis": "w", "amplitude_fps": 5}}}, "gusts.g.length_ft must be given"),
        (
            {"failures": {"f": {"surface": "elevator", "kind": "loss", "bias_dps": 1}}},
            "failures.f.bias_dps must be one of the keys of a loss failure",
        ),
        (
            {"failures": {"f": {"sensor": "q", "kind": "bias", "bias_deg": 1}}},
            "failures.f.bias_deg must be one of the keys of a bias fault (time_s, bias_dps)",
        ),
        (
            {"failures": {"f": {"surface": "elevator", "sensor": "q", "kind": "loss"}}},
            "failures.f must be a table with one of surface or sensor; got both",
        ),
        (
            {
                "failures": {
                    "a": {"surface": "rudder", "kind": "loss"},
                    "b": {"surface": "rudder", "kind": "float"},
                }
            },
            "failures must be one failure per surface; got two of the rudder",
        ),
        (
            {"failures": {"f": {"surface": "aileron", "kind": "stuck", "position_deg": 25}}},
            "within the aileron's limits (+-21.5 deg)",
        ),
        (
            {"wind": {"speed_fps": {"distribution": "uniform", "low": 0, "high": 5}}},
            "distributions belong in a campaign or league spec",
        ),
    ]
    for doc, message in bad:
        with pytest.raises(ParameterError) as info:
            parse_environment(doc)
        assert message in str(info.value), (doc, str(info.value))
        assert "\n" not in str(info.value)


def test_a_scenario_file_carries_its_air_and_failures():
    doc = {
        "scenario": {
            "name": "gusty",
            "speed_fps": 500.0,
            "altitude_ft": 10000.0,
            "duration_s": 2.0,
            "command": [{"time_s": 0.0, "alpha_deg": "trim", "beta_deg": 0.0, "phi_deg": 0.0}],
        },
        "wind": {"speed_fps": 30.0, "from_deg": 90.0},
        "gusts": {"up": {"axis": "w", "amplitude_fps": -10.0, "length_ft": 200.0, "start_s": 0.5}},
    }
    sc = scenario_from_dict(doc, "gusty.toml")
    # written back (a falsification's counterexample, a campaign's scenario) it reads the same
    again = tomli_w.dumps(scenario_to_dict(sc))
    assert scenario_from_dict(parse_toml(again, "again"), "again") == sc
    env = environment(sc.environment)
    assert env.wind.speed_fps == 30.0 and env.wind.from_rad == pytest.approx(math.pi / 2)
    assert env.gusts == (Gust("w", -10.0, 200.0, 0.5),)
    traj = simulate(ClosedLoopConfig(), sc, **VM)
    assert traj.states[-1, X.EAST] < -59.0  # blown west at 30 ft/s for 2 s
    with pytest.raises(
        ValueError, match=r"scenario gusty has a \[wind\] table that the loop does not fly"
    ):
        setup_run(ClosedLoopConfig(), sc)
    with pytest.raises(ValueError, match="gusty.toml: failures.f.kind must be"):
        scenario_from_dict(
            {**doc, "failures": {"f": {"surface": "rudder", "kind": "melt"}}}, "gusty.toml"
        )


def test_failures_need_sampled_control_and_a_slowed_actuator_needs_actuators():
    with pytest.raises(ValueError, match="failures need sampled-data control"):
        ClosedLoopConfig(control_mode="continuous", failures=_fail("rudder", "loss"))
    with pytest.raises(ValueError, match="slows an actuator: turn actuators on"):
        ClosedLoopConfig(failures=_fail("rudder", "slow", rate_limit_rel=0.5))
    with pytest.raises(ValueError, match="the rudder has two failures"):
        Failures(
            (("a", SurfaceFailure("rudder", "loss")), ("b", SurfaceFailure("rudder", "stuck")))
        )


def test_run_params_lay_out_wind_and_failures_before_the_gains():
    cfg = ClosedLoopConfig(
        wind=Wind(speed_fps=5.0), failures=_fail("rudder", "loss", 2.0, loss_rel=0.5)
    )
    p = RunParams(
        v_ref_fps=500.0,
        throttle_trim=0.1,
        gains=tuple(cfg.gain_vector()),
        wind=tuple(cfg.wind.vector()),
        failures=tuple(cfg.failures.vector()),
    ).vector()
    from flightctl.sim.closed_loop import param_slices

    sl = param_slices(cfg)
    np.testing.assert_array_equal(p[sl["wind"]], cfg.wind.vector())
    np.testing.assert_array_equal(p[sl["failures"]], [2.0, 0.5, 0.0])
    np.testing.assert_array_equal(p[sl["gains"]], cfg.gain_vector())
    assert cfg.step_input_rows()["clock"] == slice(3, 4)


def test_a_falsification_refuses_a_scenario_with_air_or_failures(tmp_path):
    from flightctl.falsify.problem import Problem
    from flightctl.falsify.spec import example_spec, from_text
    from flightctl.sim.scenario import scenario

    doc = scenario_to_dict(scenario("aerobench-gcas"))
    doc["wind"] = {"speed_fps": 20.0, "from_deg": 0.0}
    path = tmp_path / "windy-gcas.toml"
    path.write_text(tomli_w.dumps(doc))
    spec = from_text(example_spec().replace('"aerobench-gcas"', f'"{path}"'), "spec.toml")
    with pytest.raises(ValueError, match=r"has \[wind\]: a falsification flies still air"):
        Problem(spec)


@pytest.mark.parametrize("surface", ["elevator", "aileron", "rudder"])
def test_a_half_loss_halves_the_surfaces_increment_on_the_round_earth_too(surface):
    kind = PlantKind.ROUND_EARTH
    truth = truth_of(kind, MorelliAero(), US1976(), nominal_params(kind), Site())
    x = truth.state_from(
        math.radians(36.0), math.radians(-75.7), 9000.0, (400.0, 250.0, 10.0), (0.2, 0.1, 0.3),
        (0.2, 0.05, -0.04), 40.0,
    )  # fmt: skip
    u, off, loss, i = _half_loss_inputs(surface)
    full, zero = truth.derivative(x, u), truth.derivative(x, off)
    half = truth.derivative(x, u, surface_loss=loss)
    # the rates are affine in the force and moment coefficients: half the increment exactly
    np.testing.assert_allclose(half - zero, 0.5 * (full - zero), rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(full - zero)[RX.P : RX.R + 1]) > 1e-3  # the surface does move
    lost = truth.derivative(x, u, surface_loss=tuple(1.0 if v else None for v in loss))
    np.testing.assert_allclose(lost, zero, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(truth.derivative(x, u, surface_loss=(None,) * 3), full)


def test_failures_fly_the_round_earth_plant():
    """Idle failures: the run of today bit for bit; a stuck aileron holds its position exactly
    and a lost fraction of the tail is the plant's from its time on."""
    base = ClosedLoopConfig(plant="round-earth")
    idle = replace(
        base,
        failures=Failures(
            (
                ("e", SurfaceFailure("elevator", "loss", 1.0, loss_rel=0.0)),
                ("a", SurfaceFailure("aileron", "stuck", NEVER_S)),
            )
        ),
    )
    a = simulate(base, duration_s=2.0, **VM)
    b = simulate(idle, duration_s=2.0, **VM)
    np.testing.assert_array_equal(a.raw_states, b.raw_states)
    np.testing.assert_array_equal(a.surfaces, b.surfaces)
    failing = replace(
        base,
        failures=Failures(
            (
                ("e", SurfaceFailure("elevator", "loss", 0.5, loss_rel=0.75)),
                ("a", SurfaceFailure("aileron", "stuck", 1.0, position_rad=math.radians(2.0))),
            )
        ),
    )
    c = simulate(failing, duration_s=2.0, **VM)
    k = int(round(1.0 / failing.dt_s))
    np.testing.assert_array_equal(c.surfaces[k:, 1], math.radians(2.0))
    h = int(round(0.5 / failing.dt_s))
    np.testing.assert_array_equal(
        c.surface_loss[:, 0], np.where(np.arange(len(c.time_s)) >= h, 0.75, 0.0)
    )
    np.testing.assert_array_equal(c.raw_states[: h + 1], a.raw_states[: h + 1])
    assert np.max(np.abs(c.states[h + 20 :, X.Q] - a.states[h + 20 :, X.Q])) > 1e-3
    nz, _ = run_signals(failing, c)
    assert np.all(np.isfinite(nz))
