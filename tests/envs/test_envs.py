"""The reinforcement-learning environments (flightctl.envs), without torch.

References: ``simulate`` (the residual 0 flies the base controller's run number for number),
the league's metrics computed from that run (the return), Gymnasium's own checker and its
reference ``SyncVectorEnv`` of single environments (the native vector environment must equal
it step for step, autoresets included), the envelope monitor ``flightctl.metrics.envelope``
evaluated on the recorded states (the termination), and pyacmi reading the rendered file.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from gymnasium.vector import AutoresetMode, SyncVectorEnv  # noqa: E402
from pyacmi import Acmi  # noqa: E402

import flightctl.envs as envs  # noqa: E402
from flightctl.campaigns.spec import from_text  # noqa: E402
from flightctl.control.registry import make  # noqa: E402
from flightctl.envs import CampaignSource, F16TrackEnv, F16TrackVectorEnv, FixedSource  # noqa: E402
from flightctl.envs.kernel import CODES  # noqa: E402
from flightctl.envs.task import OBS_NAMES, OBS_SCALES, EnvTask  # noqa: E402
from flightctl.metrics.envelope import envelope_check, envelope_signals  # noqa: E402
from flightctl.metrics.tracking import rms_surface_rate_dps  # noqa: E402
from flightctl.model.actuators import Actuators  # noqa: E402
from flightctl.model.state import X  # noqa: E402
from flightctl.model.turbulence import Turbulence  # noqa: E402
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout  # noqa: E402
from flightctl.sim.compile import call_numpy  # noqa: E402
from flightctl.sim.scenario import paper_scenario  # noqa: E402
from flightctl.sim.sensors import SensorLevels, Sensors, draw_noise, sigma_of_density  # noqa: E402
from flightctl.sim.simulate import run_function, setup_run, simulate  # noqa: E402
from flightctl.uncertainty.modeling_error import paper  # noqa: E402
from flightctl.units import DEG_PER_RAD as DEG  # noqa: E402
from tests.envs._campaigns import short_campaign  # noqa: E402

SHORT = 0.4  # s: 80 plant steps, 20 agent steps


def campaign_source(duration_s: float = SHORT, samples=(100, 200)):
    return CampaignSource(from_text(short_campaign(duration_s), "short.toml"), samples)


def fly(env, actions, seed=None):
    obs, _ = env.reset(seed=seed)
    out = [(obs, 0.0, False, False)]
    for a in actions:
        obs, r, te, tr, _ = env.step(a)
        out.append((obs, r, te, tr))
        if te or tr:
            break
    return out


# ----------------------------------------------------------------- simulate, number for number
@pytest.fixture(scope="module")
def paper_env():
    return F16TrackEnv(FixedSource(modeling_error=paper()), "backstepping")


def test_residual_zero_reproduces_simulate_exactly(paper_env):
    env = paper_env
    lay = Layout.of(env.task.loop)
    env.reset(seed=0)
    states, rewards = [env.fleet.Z[0, lay.plant].copy()], []
    while True:
        _, r, te, tr, _ = env.step(np.zeros(3))
        states.append(env.fleet.Z[0, lay.plant].copy())
        rewards.append(r)
        if te or tr:
            break
    assert tr and not te and len(rewards) == 1000
    base = ClosedLoopConfig(controller=make("backstepping"))
    traj = simulate(base, modeling_error=paper())
    np.testing.assert_array_equal(np.array(states), traj.states[::4])
    # minus the return is the league's weighted metrics of that run, computed from simulate's
    # trajectory (rms_norm_error_deg over every sample, rms_surface_rate_dps)
    e2 = np.mean(np.sum((traj.tracking_error * DEG) ** 2, axis=1))
    rate2 = rms_surface_rate_dps(traj) ** 2
    want = -(env.task.track_weight * e2 + env.task.effort_weight * rate2)
    assert sum(rewards) == pytest.approx(want, rel=1e-12)
    assert rate2 > 1.0 and e2 > 0.5  # both terms count


def test_residual_zero_with_actuators_and_sensors_through_the_adaptive_law():
    """Measured observations: the sensors' noise of the episode is simulate's."""
    loop = ClosedLoopConfig(
        controller=make("adaptive"), actuators=Actuators(), sensors=Sensors(delay_steps=2)
    )
    source = FixedSource(modeling_error=paper(), duration_s=1.0, noise_seed=5, loop=loop)
    env = F16TrackEnv(source, "adaptive", agent_steps=5)
    lay = Layout.of(env.task.loop)
    env.reset(seed=1)
    zs, obs = [env.fleet.Z[0].copy()], []
    for _ in range(40):
        obs.append(env.step(np.zeros(3))[0])
        zs.append(env.fleet.Z[0].copy())
    traj = simulate(replace(loop, controller=make("adaptive")), modeling_error=paper(),
                    duration_s=1.0, noise_seed=5)  # fmt: skip
    np.testing.assert_array_equal(np.array(zs)[:, lay.plant], traj.states[::5])
    # the observation is the measurement the law reads at the next sample: with a delay of
    # two steps, the truth two samples before plus the bias and the noise drawn for that step
    levels = SensorLevels()
    noise = draw_noise(5, 200)
    k = 50  # after 10 agent steps
    sigma = sigma_of_density(levels.noise_rates, loop.dt_s)  # the density's 5-ms sample sigma
    want = traj.states[k - 2, X.Q] + levels.bias_rates + sigma * noise[X.Q, k - 2]
    got = obs[9][OBS_NAMES.index("q")] * OBS_SCALES[OBS_NAMES.index("q")]
    assert got == pytest.approx(want, rel=1e-12)
    assert abs(got - traj.states[k, X.Q]) > 1e-6


def test_a_residual_is_the_per_step_input_of_simulates_loop(paper_env):
    """A held action flies the run of simulate's compiled loop whose residual input is the
    clipped action times the scale; at the first sample the command moves by it exactly."""
    env = paper_env
    lay = Layout.of(env.task.loop)
    action = np.array([0.5, -2.0, 0.25])  # -2 is clipped to -1
    env.reset(seed=0)
    zs = [env.fleet.Z[0].copy()]
    for _ in range(5):
        env.step(action)
        zs.append(env.fleet.Z[0].copy())
    cfg = env.task.loop
    setup = setup_run(cfg, paper_scenario(), paper())
    n = 20
    scale = np.radians(env.task.residual_scale_deg)
    residual = np.tile((np.clip(action, -1, 1) * scale)[:, None], (1, n))
    run, _ = run_function(cfg, n)
    cmds = setup.commands[:, :n]
    z_res, out_res = call_numpy(run, (setup.z0, np.vstack([cmds, residual]), setup.params.vector()))
    z_0, out_0 = call_numpy(run, (setup.z0, np.vstack([cmds, 0 * residual]), setup.params.vector()))
    np.testing.assert_allclose(np.array(zs)[1:], z_res[:, 3::4].T, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(
        out_res[:3, 0] - out_0[:3, 0],
        [0.5 * scale[0], -scale[1], 0.25 * scale[2]],
        rtol=0,
        atol=1e-15,
    )
    assert not np.allclose(z_res[lay.plant, -1], z_0[lay.plant, -1])


def test_surfaces_mode_holds_the_trim_at_action_zero():
    env = F16TrackEnv(FixedSource(duration_s=SHORT), action="surfaces")
    lay = Layout.of(env.task.loop)
    env.reset(seed=0)
    trim = env.episode.z0[lay.u_last].copy()
    env.step(np.zeros(3))
    np.testing.assert_array_equal(env.fleet.Z[0, lay.u_last], trim)
    # command = trim + action x the position limit, clipped at the limit
    lim = math.radians(25.0)
    env.step(np.array([1.0, 0.0, 0.0]))
    assert env.fleet.Z[0, lay.u_last][0] == pytest.approx(trim[0] + lim, abs=1e-15)
    env.step(np.array([-1.0, 0.0, 0.0]))  # past the limit: clipped
    assert env.fleet.Z[0, lay.u_last][0] == -lim


# ---------------------------------------------------------------------------- Gymnasium's API
def test_gymnasium_checker_passes_for_the_single_environment():
    env = F16TrackEnv(campaign_source())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    other = [str(w.message) for w in caught if "infinity" not in str(w.message)]
    assert other == []


def test_registered_ids_make_single_and_vector_environments():
    assert set(envs.ENVIRONMENTS) <= set(gym.registry)
    env = gym.make("flightctl/F16TrackPaper-v0")
    assert isinstance(env.unwrapped, F16TrackEnv)
    vec = gym.make_vec("flightctl/F16TrackPaper-v0", num_envs=3,
                       vectorization_mode="vector_entry_point")  # fmt: skip
    assert isinstance(vec, F16TrackVectorEnv) and vec.num_envs == 3
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (3, len(OBS_NAMES))


def test_seeding_gives_identical_trajectories_and_seeds_differ():
    env = F16TrackEnv(campaign_source())
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (20, 3))
    a = fly(env, actions, seed=11)
    meta_a = dict(env.episode.meta)
    b = fly(env, actions, seed=11)
    assert env.episode.meta == meta_a
    for (oa, ra, *_), (ob, rb, *_) in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb
    fly(env, actions, seed=12)
    assert env.episode.meta["sample"] != meta_a["sample"]
    # a second reset without a seed goes on with the generator: another episode
    env.reset(seed=11)
    env.reset()
    assert env.episode.meta["sample"] != meta_a["sample"]


def _terminating_kwargs():
    # a residual as large as the elevator's range: random actions leave the envelope at once
    return {"residual_scale_deg": (25.0, 20.0, 20.0)}


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_equals_n_single_envs_step_for_step(mode):
    n = 4
    kw = _terminating_kwargs()
    vec = F16TrackVectorEnv(n, campaign_source(), workers=2, autoreset_mode=mode, **kw)
    ref = SyncVectorEnv(
        [lambda: F16TrackEnv(campaign_source(), **kw) for _ in range(n)], autoreset_mode=mode
    )
    rng = np.random.default_rng(3)
    o1, i1 = vec.reset(seed=21)
    o2, i2 = ref.reset(seed=21)
    np.testing.assert_array_equal(o1, o2)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(60):
        a = rng.uniform(-1, 1, (n, 3)) * rng.uniform(0, 1, (n, 1)) ** 3
        r1 = vec.step(a)
        r2 = ref.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert set(r1[4]) == set(r2[4])
        for key in r1[4]:
            if key == "final_obs":
                for u, v in zip(r1[4][key], r2[4][key], strict=True):
                    assert (u is None and v is None) or np.array_equal(u, v)
            elif key == "final_info":
                assert r1[4][key].keys() == r2[4][key].keys()
                for k2 in r1[4][key]:
                    np.testing.assert_array_equal(r1[4][key][k2], r2[4][key][k2])
            else:
                np.testing.assert_array_equal(r1[4][key], r2[4][key])
        ends["terminated"] += int(r1[2].sum())
        ends["truncated"] += int(r1[3].sum())
    assert ends["terminated"] > 0 and ends["truncated"] > 0  # both kinds of autoreset flown


def test_vector_env_passes_the_checker_of_each_space():
    vec = F16TrackVectorEnv(3, campaign_source(), workers=1)
    obs, info = vec.reset(seed=0)
    assert vec.observation_space.contains(obs) and info == {}
    obs, r, te, tr, _ = vec.step(vec.action_space.sample())
    assert vec.observation_space.contains(obs)
    assert r.dtype == np.float64 and te.dtype == bool and tr.dtype == bool
    assert vec.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP


# ------------------------------------------------------- rewards, terminations, truncations
def test_truncation_at_the_scenarios_end():
    env = F16TrackEnv(FixedSource(duration_s=SHORT))
    out = fly(env, [np.zeros(3)] * 100, seed=0)
    assert len(out) == 1 + 20  # 80 plant steps / 4
    assert out[-1][3] and not out[-1][2]
    assert not any(tr for *_, tr in out[:-1])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_envelope_termination_matches_the_monitor_at_the_agents_instants(tmp_path):
    # full nose-up elevator held from the trim (surfaces mode: command = trim - 25 deg, clipped)
    env = F16TrackEnv(FixedSource(duration_s=2.0), action="surfaces", render_mode="acmi",
                      acmi_path=tmp_path / "pull.acmi")  # fmt: skip
    k = env.task.agent_steps
    env.reset(seed=0)
    rewards = []
    while True:
        _, r, te, tr, info = env.step(np.array([-1.0, 0.0, 0.0]))
        rewards.append(r)
        if te or tr:
            break
    assert te and info["reason"].startswith("envelope:")
    # Independently: the same run through simulate's compiled loop with the residual as its
    # per-step input, every sample checked by the envelope monitor (NumPy, metrics.envelope);
    # the kernel checks the last sample of each agent step.
    cfg = env.task.loop
    setup = setup_run(cfg, paper_scenario(), None, 2.0)
    n = setup.steps
    residual = np.tile([[-math.radians(25.0)], [0.0], [0.0]], (1, n))
    run, _ = run_function(cfg, n)
    zs, outs = call_numpy(run, (setup.z0, np.vstack([setup.commands, residual]),
                                setup.params.vector()))  # fmt: skip
    lay = Layout.of(cfg)
    states = np.column_stack([setup.z0, zs])[lay.plant].T[:n]  # samples 0..n-1
    surfaces = outs[:3].T  # without actuators: the command applied at each sample
    nz, roll = envelope_signals(cfg.plant_aero, cfg.atmosphere, states, surfaces)
    instants = np.arange(k - 1, n, k)
    first = None
    for j, s in enumerate(instants):
        res = envelope_check(np.array([0.0]), states[s : s + 1], nz[s : s + 1],
                             roll_accel=roll[s : s + 1])  # fmt: skip
        if not res.passed:
            first = (j, res.limits_violated)
            break
    assert first is not None and len(rewards) == first[0] + 1
    assert info["reason"] == f"envelope:{first[1][0]}"
    # the reward of each step from the same run: the league's cost terms over its plant steps,
    # the penalty in the last one only
    t = env.task
    flown = zs[:, : len(rewards) * k]  # the loop flies on past the end; not compared
    x1 = flown[[X.ALPHA, X.BETA, X.PHI]]
    x1d = flown[lay.filter][[0, 3, 6]]
    e2 = np.sum((x1 - x1d) ** 2, axis=0) * DEG**2
    u = outs[:3, : len(rewards) * k]
    du2 = np.r_[0.0, np.sum(np.diff(u, axis=1) ** 2, axis=0)] * DEG**2
    for j, r in enumerate(rewards):
        kk = slice(j * k, (j + 1) * k)
        want = -(t.track_weight * e2[kk].sum() / (n + 1)
                 + t.effort_weight * du2[kk].sum() / (3 * n * cfg.dt_s**2))  # fmt: skip
        if j == len(rewards) - 1:
            want -= t.failure_penalty
        assert r == pytest.approx(want, rel=1e-9)
    # the rendered episode: one sample per agent step, read back by an independent parser
    traj = env._recorder.trajectory(0)
    assert len(traj.time_s) == len(rewards) + 1 and traj.diverged
    np.testing.assert_array_equal(traj.states[1], zs[lay.plant, k - 1])
    path = env.render()
    acmi = Acmi()
    acmi.load_acmi(str(path))
    assert list(acmi.objects) == ["1"]
    assert acmi.objects["1"].removed_at == pytest.approx(traj.time_s[-1])


def test_divergence_terminates_with_its_reason():
    env = F16TrackEnv(FixedSource(duration_s=SHORT))
    env.reset(seed=0)
    ep = env.episode
    slow = ep.z0.copy()
    slow[X.VT] = 90.0  # below simulate's 100 ft/s
    env.fleet.load([0], [replace(ep, z0=slow)])
    env.fleet.call()
    env._clock[1] = env.task.agent_steps
    _, r, te, tr, info = env.step(np.zeros(3))
    assert te and not tr and info["reason"] == "diverged:speed"
    assert env.fleet.INFO[0, 3] == 1  # stopped after the first plant step
    assert r < -env.task.failure_penalty


def test_codes_name_every_check():
    assert CODES[0] == "running" and len(set(CODES)) == len(CODES)


def test_bad_task_options_are_one_line_errors():
    with pytest.raises(ValueError, match="agent_steps"):
        EnvTask(agent_steps=0)
    with pytest.raises(ValueError, match="action"):
        EnvTask(action="torque")
    with pytest.raises(ValueError, match="control periods"):
        EnvTask(loop=ClosedLoopConfig(control_period_steps=3), agent_steps=4)
    with pytest.raises(ValueError, match="effort_weight"):
        EnvTask(effort_weight=-1.0)
    with pytest.raises(ValueError, match="flat-Earth"):
        EnvTask(loop=ClosedLoopConfig(plant="round-earth"))
    with pytest.raises(ValueError, match="still air without failures"):
        EnvTask(loop=ClosedLoopConfig(turbulence=Turbulence()))
