"""The plant seam of the closed loop (``flightctl.sim.plants``): the paper's controllers flying
the round-Earth plants, the 13-state equivalent they read, and the choices refused."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightctl.control.nesc import NescAutopilot
from flightctl.model.atmosphere import StevensLewisADC
from flightctl.model.round_earth import RX
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, initial_state, measured_function
from flightctl.sim.plants import PlantKind, Site
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, setup_run, simulate, to_trajectory, trim_point

SHORT_S = 3.0


def _fly(cfg, duration=SHORT_S):
    return simulate(cfg, paper_scenario(), duration_s=duration, compiled=False)


@pytest.mark.parametrize("plant", ["flat", "round-earth", "nesc"])
def test_the_declared_state_size_is_the_plants(plant):
    from flightctl.sim.plants import plant_interface

    cfg = ClosedLoopConfig(plant=plant)
    assert cfg.n_plant_states == plant_interface(cfg._truth()).n_states


def test_the_flat_plant_keeps_the_13_state_loop():
    cfg = ClosedLoopConfig()
    assert cfg.plant is PlantKind.FLAT and cfg.n_plant_states == NX
    lay = Layout.of(cfg)
    assert lay.plant == slice(0, NX)
    traj = _fly(cfg, 0.5)
    assert traj.raw_states is None and traj.plant == "flat"


def test_the_same_f16_flies_alike_over_the_round_and_the_flat_earth():
    """Over 3 s the Earth's rotation and curvature barely move the paper's run: backstepping
    flies the round-Earth F-16 (the same aero, engine and mass) as the flat-Earth one."""
    flat = _fly(ClosedLoopConfig())
    cfg = ClosedLoopConfig(plant="round-earth")
    rnd = _fly(cfg)
    assert not rnd.diverged, rnd.reason
    assert rnd.raw_states.shape == (len(rnd.time_s), cfg.n_plant_states) == (601, 15)
    d = np.degrees(np.abs(rnd.x1 - flat.x1)).max(axis=0)
    assert d.max() < 0.05, d
    assert d.max() > 1e-6  # and it is another model


@pytest.mark.parametrize("plant", ["round-earth", "nesc"])
def test_backstepping_tracks_the_paper_commands_on_a_round_earth_plant(plant):
    cfg = ClosedLoopConfig(plant=plant)
    traj = _fly(cfg)
    assert not traj.diverged, traj.reason
    # the paper's first command steps alpha at 1 s; 2 s later backstepping is on it (on the
    # nesc plant up to the mismatch of its Morelli model against the DAVE-ML F-16 at 25 % c.g.)
    err = np.degrees(np.abs(traj.tracking_error[-1]))
    assert err.max() < (0.5 if plant == "round-earth" else 2.0), err
    # the 13-state vector is the raw state's equivalent
    meas = measured_function(cfg)
    k = len(traj.time_s) // 2
    thr = traj.throttle[k - 1]
    assert np.asarray(meas(traj.raw_states[k], thr, [])).ravel()[:12] == pytest.approx(
        traj.states[k][:12], abs=1e-9
    )


def test_the_reported_x1_rates_are_the_rates_of_the_13_state_vector():
    """alpha_dot, beta_dot, phi_dot come from d/dt of the measured vector (a directional
    derivative of the raw state's rates): they match central differences of the samples."""
    cfg = ClosedLoopConfig(plant="nesc")
    traj = _fly(cfg, 2.0)
    dt = cfg.dt_s
    x1 = traj.x1
    fd = (x1[2:] - x1[:-2]) / (2 * dt)
    assert traj.x1_dot[1:-1] == pytest.approx(fd, abs=2e-3)
    assert np.abs(traj.x1_dot[1:-1, 0]).max() > 0.05  # it moves


def test_round_earth_and_flat_earth_trims_of_the_same_f16_nearly_agree():
    """The same F-16 over the round Earth: the centripetal relief of flying over a curved
    Earth at 500 ft/s and the geometric altitude shift the trim by a hair, not more."""
    flat = trim_point(ClosedLoopConfig(), 500.0, 10000.0)
    rnd = trim_point(ClosedLoopConfig(plant="round-earth"), 500.0, 10000.0)
    assert rnd.raw is not None and flat.raw is None
    d_alpha = math.degrees(rnd.state[X.ALPHA] - flat.state[X.ALPHA])
    assert 1e-4 < abs(d_alpha) < 0.05
    assert rnd.input[0] == pytest.approx(flat.input[0], rel=0.02)


def test_a_perturbed_initial_state_of_a_round_plant_is_built_from_the_13_vector():
    cfg = ClosedLoopConfig(plant="nesc")
    tp = trim_point(cfg, 500.0, 10000.0)
    z_trim = initial_state(cfg, tp.state, tp.input[1:], float(tp.input[0]), raw=tp.raw)
    lay = Layout.of(cfg)
    assert np.array_equal(z_trim[lay.plant], tp.raw)
    x0 = tp.state.copy()
    x0[X.BETA] += math.radians(2.0)
    x0[X.P] += 0.1
    z = initial_state(cfg, x0, tp.input[1:], float(tp.input[0]), raw=tp.raw)
    seen = np.asarray(measured_function(cfg)(z[lay.plant], float(tp.input[0]), [])).ravel()
    assert seen[:9] == pytest.approx(x0[:9], abs=1e-12)
    assert seen[9:12] == pytest.approx(x0[9:12], abs=1e-6)  # ft, from 2e7-ft ECI numbers
    assert z[lay.plant][RX.PX : RX.PZ + 1] == pytest.approx(tp.raw[RX.PX : RX.PZ + 1])


def test_the_nesc_autopilot_flies_the_flat_earth_f16_too():
    """F16_control.dml holds the flat-Earth F-16's trim (its own airspeed, altitude, heading)."""
    cfg = ClosedLoopConfig(
        controller=NescAutopilot(), control_mode="continuous", speed_mode="controller"
    )
    traj = _fly(cfg, 10.0)
    assert not traj.diverged, traj.reason
    assert np.ptp(traj.states[:, X.ALT]) < 20.0
    assert np.ptp(traj.states[:, X.VT]) < 5.0


def test_autopilot_commands_are_per_step_inputs():
    cfg = ClosedLoopConfig(
        controller=NescAutopilot(), plant="nesc", control_mode="continuous", speed_mode="controller"
    )
    assert cfg.n_step_inputs == 3 + 6
    design = replace(paper_scenario(), speed_fps=math.hypot(400, 400), altitude_ft=10013.0)
    setup = setup_run(cfg, design, duration_s=8.0)
    assert setup.step_inputs().shape == (9, setup.steps)
    cmds = setup.controller_commands.copy()
    t = np.arange(setup.steps) * cfg.dt_s
    cmds[1, t >= 1.0] += 200.0  # altitude command +200 ft at 1 s
    climb = replace(setup, controller_commands=cmds)
    zs, outs, _ = execute(cfg, climb, compiled=False)
    traj = to_trajectory(cfg, climb, zs, outs)
    assert not traj.diverged, traj.reason
    assert traj.states[-1, X.ALT] - traj.states[0, X.ALT] > 100.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"controller": "nesc-gnc"}, "needs a round-Earth plant"),
        ({"plant": "nesc", "speed_mode": "frozen_v"}, "frozen_v exists on the flat Earth only"),
        ({"plant": "nesc", "plant_aero": "tables"}, "plant nesc flies the DAVE-ML"),
        ({"plant": "round-earth", "atmosphere": StevensLewisADC()}, "US-1976 atmosphere"),
        ({"plant": "mars"}, "unknown plant 'mars'"),
        ({"speed_mode": "controller"}, "needs a controller that commands the throttle"),
    ],
)
def test_bad_plant_choices_are_refused_in_one_line(kwargs, message):
    if kwargs.get("plant_aero") == "tables":
        from flightctl.model.aero import TableAero

        kwargs = {**kwargs, "plant_aero": TableAero()}
    with pytest.raises(ValueError) as err:
        ClosedLoopConfig(**kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_site_is_ignored_on_the_flat_earth_and_kept_on_a_round_one():
    site = Site(10.0, 20.0, 90.0)
    assert ClosedLoopConfig(site=site).site == Site()
    assert ClosedLoopConfig(plant="nesc", site=site).site == site
    with pytest.raises(ValueError, match="site.lat_deg = 95"):
        Site(95.0, 0.0, 0.0)
