"""Sensors between plant and controller: exact when quiet, deterministic noise, real delay."""

import casadi as ca
import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, build_step
from flightctl.sim.sensors import N_MEASURED, SensorLevels, Sensors, draw_noise
from flightctl.sim.simulate import simulate


def _indi(**sensor_options):
    return ClosedLoopConfig(
        controller=make("indi"),
        actuators=Actuators(),
        sensors=Sensors(**sensor_options),
        sensor_levels=SensorLevels.quiet(),
    )


def test_quiet_sensors_reproduce_the_noiseless_run_exactly():
    plain = simulate(
        ClosedLoopConfig(controller=make("indi"), actuators=Actuators()), duration_s=6.0
    )
    quiet = simulate(_indi(), duration_s=6.0, noise_seed=3)
    np.testing.assert_array_equal(plain.states, quiet.states)


def test_the_same_seed_gives_the_same_noise_and_another_seed_other_noise():
    cfg = ClosedLoopConfig(controller=make("backstepping"), sensors=Sensors())
    a = simulate(cfg, duration_s=2.0, noise_seed=11)
    b = simulate(cfg, duration_s=2.0, noise_seed=11)
    c = simulate(cfg, duration_s=2.0, noise_seed=12)
    np.testing.assert_array_equal(a.states, b.states)
    assert np.max(np.abs(a.deflections - c.deflections)) > 0
    # the noise depends on (seed, sample) alone, not on what was drawn before
    np.testing.assert_array_equal(draw_noise(5, 100, 7), draw_noise(5, 300, 7)[:, :100])


def test_with_a_delay_the_controller_sees_only_the_delayed_measurement():
    cfg = ClosedLoopConfig(controller=make("backstepping"), sensors=Sensors(delay_steps=3))
    step, lay = build_step(cfg), Layout.of(cfg)
    z = ca.SX.sym("z", lay.size)
    r = ca.SX.sym("r", cfg.n_step_inputs)
    p = ca.SX.sym("p", step.size1_in(2))
    _, out = step(z, r, p)
    u = out[0:3]
    oldest = z[lay.sensors][:N_MEASURED]
    assert ca.depends_on(u, oldest)
    assert not ca.depends_on(u, z[lay.plant])  # the current state reaches it 3 steps later
    assert not ca.depends_on(u, z[lay.sensors][N_MEASURED:])


def test_indi_degrades_as_the_delay_grows():
    """Between u and the measured angular acceleration sits the delay: beyond a few steps the
    incremental inversion acts on stale increments and its error grows until it diverges."""
    delays = (8, 12, 16, 20)
    errors = [
        np.max(np.abs(simulate(_indi(delay_steps=d), duration_s=12.0).tracking_error))
        for d in delays
    ]
    assert all(b > a for a, b in zip(errors, errors[1:])), np.degrees(errors)
    assert errors[-1] > 5 * errors[0]
    assert simulate(_indi(delay_steps=24), duration_s=12.0).diverged


def test_sensors_need_sampled_control():
    with pytest.raises(ValueError, match="sensors need sampled-data control"):
        ClosedLoopConfig(sensors=Sensors(), control_mode="continuous")
    with pytest.raises(ValueError, match="delay_steps"):
        Sensors(delay_steps=-1)
    with pytest.raises(ValueError, match="noise_rates"):
        SensorLevels(noise_rates=-1.0)
