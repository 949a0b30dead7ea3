"""Reference returns (flightctl.envs.baselines), ``flightctl envs`` and the stable-baselines3
adapter (skipped without the ``rl`` extra).

References: the league's metrics computed from ``simulate``'s trajectory of the same run, an
interpolation done by hand, and the native vector environment in same-step mode.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode  # noqa: E402

from flightctl.campaigns.spec import from_text  # noqa: E402
from flightctl.envs import CampaignSource, F16TrackVectorEnv, FixedSource  # noqa: E402
from flightctl.envs.baselines import (  # noqa: E402
    error_at_effort,
    evaluate,
    held_out_picks,
    summary,
)
from flightctl.metrics.tracking import rms_surface_rate_dps  # noqa: E402
from flightctl.sim.closed_loop import ClosedLoopConfig  # noqa: E402
from flightctl.sim.simulate import simulate  # noqa: E402
from flightctl.uncertainty.modeling_error import paper  # noqa: E402
from flightctl.units import DEG_PER_RAD as DEG  # noqa: E402
from tests.envs._campaigns import short_campaign  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SHORT_SPEC = short_campaign()


def test_a_controllers_return_holds_the_leagues_metrics_of_its_simulate_run():
    res = evaluate(FixedSource(modeling_error=paper()), 1, "backstepping")
    (r,) = res
    traj = simulate(ClosedLoopConfig(controller="backstepping"), modeling_error=paper())
    err = math.sqrt(np.mean(np.sum((traj.tracking_error * DEG) ** 2, axis=1)))
    assert not r.terminated and r.steps == 1000 and r.pick == ()
    assert r.rms_error_deg == pytest.approx(err, rel=1e-10)
    assert r.rms_rate_dps == pytest.approx(rms_surface_rate_dps(traj), rel=1e-10)
    assert r.episode_return == pytest.approx(-(err**2 + 0.1 * r.rms_rate_dps**2), rel=1e-10)
    s = summary(res)
    assert s["episodes"] == 1 and s["terminated"] == 0 and s["std_return"] == 0.0


def test_a_terminated_episode_has_no_metrics_and_counts_in_the_summary():
    src = FixedSource(duration_s=2.0)  # full nose-up elevator held from the trim
    res = evaluate(src, [(), ()], "backstepping", policy=lambda o: [[-1.0, 0, 0]] * 2,
                   action="surfaces")  # fmt: skip
    assert all(r.terminated and r.reason.startswith(("envelope:", "diverged:")) for r in res)
    assert all(math.isnan(r.rms_error_deg) and math.isnan(r.rms_rate_dps) for r in res)
    s = summary(res)
    assert s["terminated"] == 2 and s["mean_rms_error_deg"] is None


def test_held_out_picks_are_the_campaigns_first_samples():
    src = CampaignSource(from_text(SHORT_SPEC, "short.toml"))
    assert held_out_picks(src, 3) == [(0,), (1,), (2,)]
    assert src.samples[0] >= 1_000_000  # training draws elsewhere
    with pytest.raises(ValueError, match="episodes"):
        held_out_picks(src, 0)


def test_error_at_effort_interpolates_in_log_effort():
    frontier = [
        (4.0, {"mean_rms_rate_dps": 1.0, "mean_rms_error_deg": 2.0, "terminated": 0}),
        (8.0, {"mean_rms_rate_dps": 4.0, "mean_rms_error_deg": 1.0, "terminated": 0}),
        (16.0, {"mean_rms_rate_dps": 9.0, "mean_rms_error_deg": 0.5, "terminated": 1}),
    ]
    # halfway in log between 1 and 4 deg/s is 2 deg/s: halfway between the errors
    assert error_at_effort(frontier, 2.0) == pytest.approx(1.5, rel=1e-12)
    assert math.isnan(error_at_effort(frontier, 6.0))  # the terminated point is not used
    assert math.isnan(error_at_effort(frontier, 0.5))


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    res = subprocess.run([sys.executable, "-m", "flightctl.cli", *args], capture_output=True,
                         text=True, env=env, timeout=600)  # fmt: skip
    return res.returncode, res.stdout, res.stderr


def test_envs_command_lists_and_refuses_an_unknown_env_in_one_line():
    import flightctl.envs as envs

    code, out, _ = _cli("envs", "--list-only", "--json")
    assert code == 0
    assert [e["id"] for e in json.loads(out)["environments"]] == list(envs.ENVIRONMENTS)
    code, _, err = _cli("envs", "--env", "flightctl/Nope-v0")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "F16Track-v0" in err
    code, _, err = _cli("envs", "--controllers", "nonesuch")
    assert code == 2 and "registered" in err


def test_sb3_adapter_is_the_same_step_vector_env():
    pytest.importorskip("stable_baselines3")
    from flightctl.envs.sb3 import SB3VecEnv

    kw = {"residual_scale_deg": (25.0, 20.0, 20.0)}
    src = lambda: CampaignSource(from_text(SHORT_SPEC, "short.toml"), (100, 200))  # noqa: E731
    sb3 = SB3VecEnv(3, seed=5, source=src(), **kw)
    ref = F16TrackVectorEnv(3, src(), autoreset_mode=AutoresetMode.SAME_STEP, **kw)
    np.testing.assert_array_equal(sb3.reset(), ref.reset(seed=5)[0])
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(45):
        a = rng.uniform(-1, 1, (3, 3)) * 0.3
        sb3.step_async(a)
        obs, rew, dones, infos = sb3.step_wait()
        o2, r2, te, tr, i2 = ref.step(a)
        np.testing.assert_array_equal(obs, o2)
        np.testing.assert_array_equal(rew, r2.astype(np.float32))
        np.testing.assert_array_equal(dones, te | tr)
        for i in np.flatnonzero(dones):
            ends += 1
            np.testing.assert_array_equal(infos[i]["terminal_observation"], i2["final_obs"][i])
            assert infos[i]["TimeLimit.truncated"] == bool(tr[i] and not te[i])
    assert ends >= 3
