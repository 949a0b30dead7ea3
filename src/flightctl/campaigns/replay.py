"""Re-flying single runs of a campaign: the worst runs, as full trajectories.

A campaign keeps only each run's metrics. Every run is reproducible from the spec alone: a
sample's parameters are drawn from the spec's seed and the sample's index
(``sampling.draw``), laid out as that structure's inputs (``batch.run_inputs``) and flown by
the same compiled run function (``simulate.execute``), so a re-flown run has the very metrics
the campaign recorded for it.

``worst_runs`` ranks the runs of a metrics table: diverged runs first (earliest divergence
first), then by the largest of the three max |tracking errors| (alpha, beta, phi) [deg],
largest first; ties go to the lower sample, then the controller's order in the spec.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from flightctl.campaigns.batch import run_inputs, sample_rows
from flightctl.campaigns.columns import ERROR_METRICS
from flightctl.campaigns.plan import Plan
from flightctl.campaigns.sampling import draw, sample_noise
from flightctl.sim.simulate import execute, to_trajectory
from flightctl.sim.trajectory import Trajectory

RANKING = (
    "diverged runs first (earliest divergence first), then the largest max |tracking error| "
    "over alpha, beta and phi [deg], largest first"
)
"""how ``worst_runs`` orders the runs (for reports and the CLI's help)"""


def worst_runs(metrics, k: int, controllers: tuple | list | None = None) -> list[tuple[int, str]]:
    """The ``k`` worst (sample, controller) runs of a campaign's metrics table (a pandas
    DataFrame or a dict of columns), worst first (see the module docstring)."""
    cols = {c: list(metrics[c]) for c in ("sample", "controller", "diverged", "diverged_at_s")}
    errors = [list(metrics[c]) for c in ERROR_METRICS]
    n = len(cols["sample"])
    if not (isinstance(k, (int, np.integer)) and 0 <= k <= n):
        raise ValueError(f"the number of runs to re-fly must be 0..{n}, got {k}")
    order = list(controllers) if controllers else sorted(set(cols["controller"]))

    def key(i: int):
        div = bool(cols["diverged"][i])
        at = cols["diverged_at_s"][i]
        at = math.inf if at is None or not math.isfinite(float(at)) else float(at)
        worst = max(
            (float(e[i]) for e in errors if e[i] is not None and math.isfinite(float(e[i]))),
            default=math.inf,  # no finite error: nothing good to say about the run
        )
        rank = (0, at) if div else (1, -worst)
        return (*rank, int(cols["sample"][i]), order.index(cols["controller"][i]))

    ranked = sorted(range(n), key=key)[:k]
    return [(int(cols["sample"][i]), str(cols["controller"][i])) for i in ranked]


def refly(plan: Plan, sample: int, controller: str) -> Trajectory:
    """The full trajectory of run (``sample``, ``controller``) of the campaign of ``plan``."""
    if controller not in plan.configs:
        raise ValueError(
            f"controller {controller!r} is not in this campaign ({', '.join(plan.configs)})"
        )
    if not (0 <= int(sample) < plan.spec.runs):
        raise ValueError(f"sample {sample} is not in this campaign (0..{plan.spec.runs - 1})")
    cols = draw(plan.spec, [int(sample)], plan.nominal_plant)
    cfg = plan.configs[controller]
    # the sample's own noise (from its noise seed) and air, exactly as the campaign flew it
    noise = sample_noise(cols, plan.setups[controller].steps) if cfg.sensors else None
    _, _, _, per = run_inputs(plan, controller, cols, noise)
    z0, cmds, params = per[0]
    gusts, clock, _, _ = sample_rows(plan, controller, cols, 0)
    setup = replace(
        plan.setups[controller],
        z0=z0,
        commands=cmds,
        params=params,
        noise=noise[0] if noise is not None else None,
        gusts=gusts,
        clock=clock,
    )
    zs, outs, wall = execute(cfg, setup)
    traj = to_trajectory(cfg, setup, zs, outs)
    meta = {**traj.meta, "campaign": plan.spec.name, "sample": int(sample)}
    return replace(traj, wall_time_s=wall, meta=meta)


__all__ = ["RANKING", "refly", "worst_runs"]
