"""Train a residual PPO policy on top of backstepping and compare it with the adaptive law.

The environment is ``flightctl/F16Track-v0``: the paper's manoeuvre (20 s, 500 ft/s,
10,000 ft) with the controller's moment model in error by Table 1 sized factors of random sign
drawn at every reset, plus small dispersions (``flightctl/data/f16track.toml``). The policy
adds a residual of at most 5 deg per surface to backstepping's command every 20 ms. PPO
(stable-baselines3, the ``rl`` extra) trains on samples 1,000,000 and up for a wall-clock
budget; the evaluation flies the first ``--eval`` samples of the spec's campaign (held out),
deterministically, and the same samples with backstepping alone, the adaptive law alone and
backstepping at a sweep of its inner gain k2. Controllers are compared at equal effort (the
RMS surface-command rate of ``flightctl.metrics.effort``): each one's RMS tracking error
against backstepping's at the same effort, interpolated on the k2 sweep.

Run: ``python examples/train_residual_ppo.py [--minutes 10] [--out result.json]`` (needs
``pip install 'flightctl[rl]'``). ``FLIGHTCTL_EXAMPLE_QUICK=1`` (the tests) trains a few
thousand steps and evaluates 2 samples.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from flightctl.envs import make_source
from flightctl.envs.baselines import (
    backstepping_frontier,
    error_at_effort,
    evaluate,
    summary,
)
from flightctl.envs.sb3 import SB3VecEnv
from flightctl.io import json_text, write_atomic

QUICK = os.environ.get("FLIGHTCTL_EXAMPLE_QUICK") == "1"


class WallClock(BaseCallback):
    """Stops training after ``seconds`` of wall time."""

    def __init__(self, seconds: float):
        super().__init__()
        self.seconds = seconds
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        return time.perf_counter() - self.start < self.seconds


def train(minutes: float, n_envs: int, seed: int):
    source = make_source(spec="default")
    venv = SB3VecEnv(n_envs, seed=seed, source=source, controller="backstepping")
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=64 if QUICK else 512,
        batch_size=256 if QUICK else 2048,
        n_epochs=2 if QUICK else 5,
        learning_rate=1e-4,
        gamma=0.99,
        gae_lambda=0.95,
        # start close to backstepping alone: a small exploration noise on the residual (a
        # wider one, log std -1.5, and state-dependent noise were worse: docs/tutorials/rl.md)
        policy_kwargs={"net_arch": [64, 64], "log_std_init": -3.5},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    t0 = time.perf_counter()
    budget = 2048 if QUICK else 10**9
    model.learn(total_timesteps=budget, callback=WallClock(minutes * 60.0))
    wall = time.perf_counter() - t0
    return model, source, {"timesteps": int(model.num_timesteps), "wall_s": wall,
                           "steps_per_s": model.num_timesteps / wall}  # fmt: skip


def compare(model, source, n_eval: int, k2_values) -> dict:
    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    rows = {
        "ppo residual + backstepping": summary(evaluate(source, n_eval, "backstepping", policy)),
        "backstepping": summary(evaluate(source, n_eval, "backstepping")),
        "adaptive": summary(evaluate(source, n_eval, "adaptive")),
    }
    frontier = backstepping_frontier(source, n_eval, k2_values)
    for r in rows.values():
        eff = r["mean_rms_rate_dps"]
        ref = error_at_effort(frontier, eff) if eff is not None else math.nan
        r["backstepping_error_at_equal_effort_deg"] = ref
        r["error_vs_backstepping_at_equal_effort"] = (
            r["mean_rms_error_deg"] / ref if r["mean_rms_error_deg"] and ref == ref else math.nan
        )
    return {"controllers": rows, "frontier": [{"k2": k, **s} for k, s in frontier]}


def f(v, spec: str = ".3f") -> str:
    """A number of the table ("-" for none or NaN)."""
    return "-" if v is None or v != v else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=0.2 if QUICK else 10.0)
    ap.add_argument("--envs", type=int, default=4 if QUICK else 32)
    ap.add_argument("--eval", type=int, default=2 if QUICK else 32, help="held-out samples")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1, help="PyTorch threads")
    ap.add_argument("--out", default=None, help="write the result as JSON here")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    model, source, training = train(args.minutes, args.envs, args.seed)
    k2_values = (4.0, 8.0, 32.0) if QUICK else tuple(np.geomspace(4.0, 64.0, 9))
    result = {"training": training, **compare(model, source, args.eval, k2_values)}
    t = training
    print(f"trained {t['timesteps']:,} steps in {t['wall_s']:.0f} s ({t['steps_per_s']:.0f}/s)")
    print(f"{args.eval} held-out samples of flightctl/F16Track-v0:")
    print(
        f"  {'':<30}{'return':>9}{'rms err':>9}{'rms rate':>10}{'bs @ eq. effort':>17}{'ratio':>7}"
    )
    for name, r in result["controllers"].items():
        print(
            f"  {name:<30}{r['mean_return']:>9.3f}{f(r['mean_rms_error_deg']):>9}"
            f"{f(r['mean_rms_rate_dps']):>10}{f(r['backstepping_error_at_equal_effort_deg']):>17}"
            f"{f(r['error_vs_backstepping_at_equal_effort'], '.2f'):>7}"
            f"  ({r['terminated']} terminated)"
        )
    if args.out:
        write_atomic(args.out, json_text(result).encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
