"""Episodes flown through an environment by a controller alone or by a policy: reference returns.

``evaluate`` flies chosen episodes (the source's picks: held-out samples) in one native vector
environment, each to its end, with a policy's actions or none (the residual 0: the base
controller alone, ``simulate``'s run number for number), and gives per episode the return and
the league's metrics recovered from the reward's parts: over an episode that is not
terminated, the tracking part sums to ``track_weight * rms_norm_error_deg^2`` and the effort
part to ``effort_weight * rms_surface_rate_dps^2`` (``flightctl.envs.task``). The returns of
the league's controllers are what a policy's returns compare with, in the same units.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from flightctl.control.registry import make
from flightctl.envs.episodes import EpisodeSource, FixedSource, LeagueSource
from flightctl.envs.kernel import CODES, INFO_NAMES
from flightctl.envs.task import EnvTask
from flightctl.envs.vector import F16TrackVectorEnv

_TRACK, _EFFORT = INFO_NAMES.index("track_cost"), INFO_NAMES.index("effort_cost")


@dataclass(frozen=True)
class EpisodeResult:
    """One episode flown to its end."""

    pick: tuple
    """what the episode was (the source's pick)"""
    episode_return: float
    """sum of the rewards"""
    terminated: bool
    reason: str
    """the termination's code name (``flightctl.envs.kernel.CODES``; "" when truncated)"""
    rms_error_deg: float
    """RMS over the episode of |x1 - x1d| [deg] (NaN when terminated)"""
    rms_rate_dps: float
    """RMS surface-command rate [deg/s] (the project's effort measure; NaN when terminated)"""
    steps: int
    """agent steps flown"""


def evaluate(
    source: EpisodeSource,
    picks: Sequence[tuple] | int,
    controller: str = "backstepping",
    policy: Callable[[np.ndarray], np.ndarray] | None = None,
    workers: int | None = None,
    **task_kw,
) -> list[EpisodeResult]:
    """Fly ``picks`` (one episode each, all at once; a number: that many ``held_out_picks``)
    with ``controller`` as the base and ``policy(observations) -> actions`` (None: the base
    alone); ``task_kw`` as ``F16TrackEnv``'s (or ``task``)."""
    count = picks if isinstance(picks, int) else len(picks)
    if count < 1:
        raise ValueError("evaluate needs at least one episode to fly")
    env = F16TrackVectorEnv(count, source, controller, workers=workers, **task_kw)
    task = env.task
    if isinstance(picks, int):
        picks = held_out_picks(env.source, count)
    picks = [tuple(p) for p in picks]
    obs, _ = env.reset(seed=0, options={"picks": picks})
    n = len(picks)
    total = np.zeros(n)
    track = np.zeros(n)
    effort = np.zeros(n)
    steps = np.zeros(n, dtype=int)
    done = np.zeros(n, dtype=bool)
    terminated = np.zeros(n, dtype=bool)
    reasons = [""] * n
    zeros = np.zeros((n, 3))
    while not done.all():
        actions = zeros if policy is None else np.asarray(policy(obs), dtype=float)
        obs, reward, term, trunc, _ = env.step(actions)
        live = ~done
        info = env.fleet.INFO
        total[live] += reward[live]
        track[live] += info[live, _TRACK]
        effort[live] += info[live, _EFFORT]
        steps[live] += 1
        for i in np.flatnonzero(live & term):
            terminated[i] = True
            reasons[i] = CODES[int(info[i, 1])]
        done |= term | trunc
    out = []
    for i, p in enumerate(picks):
        bad = terminated[i]
        out.append(
            EpisodeResult(
                pick=p,
                episode_return=float(total[i]),
                terminated=bool(bad),
                reason=reasons[i],
                rms_error_deg=math.nan if bad else _rms(track[i], task.track_weight),
                rms_rate_dps=math.nan if bad else _rms(effort[i], task.effort_weight),
                steps=int(steps[i]),
            )
        )
    return out


def _rms(weighted_sum: float, weight: float) -> float:
    return math.sqrt(weighted_sum / weight) if weight > 0 else math.nan


def held_out_picks(source: EpisodeSource, count: int) -> list[tuple]:
    """The first ``count`` episodes a campaign or league of the source's spec flies (samples
    0, 1, ...; a league's cells in turn): outside the training range (``TRAINING_START``).
    A league source must be bound (by an environment built on it)."""
    if count < 1:
        raise ValueError(f"episodes = {count} must be >= 1")
    if isinstance(source, FixedSource):
        return [()] * count
    if isinstance(source, LeagueSource):
        if not source.cells:
            raise ValueError("bind the league source (an environment of it) first")
        cells = len(source.cells)
        return [(i % cells, i // cells) for i in range(count)]
    return [(i,) for i in range(count)]


def summary(results: Sequence[EpisodeResult]) -> dict:
    """Mean return (and its standard deviation), mean metrics over the episodes that were not
    terminated, and the terminations."""
    rets = np.array([r.episode_return for r in results])
    good = [r for r in results if not r.terminated]
    return {
        "episodes": len(results),
        "mean_return": float(rets.mean()),
        "std_return": float(rets.std(ddof=1)) if len(rets) > 1 else 0.0,
        "terminated": len(results) - len(good),
        "mean_rms_error_deg": float(np.mean([r.rms_error_deg for r in good])) if good else None,
        "mean_rms_rate_dps": float(np.mean([r.rms_rate_dps for r in good])) if good else None,
    }


def backstepping_frontier(
    source: EpisodeSource, picks: Sequence[tuple] | int, k2_values: Sequence[float], **task_kw
) -> list[tuple[float, dict]]:
    """Backstepping alone (its k1 kept) at each inner gain of ``k2_values`` on ``picks``:
    ``(k2, summary)`` pairs, the effort rising with k2 (the project's equal-effort yardstick,
    ``flightctl.metrics.effort``; gains are inputs of the kernel: one compilation)."""
    base = source.loop("backstepping")
    k1 = float(base.controller.gains.k1)
    out = []
    for k2 in k2_values:
        loop = replace(base, controller=make("backstepping", gains={"k1": k1, "k2": float(k2)}))
        res = evaluate(source, picks, "backstepping", task=EnvTask(loop=loop, **task_kw))
        out.append((float(k2), summary(res)))
    return out


def error_at_effort(frontier: Sequence[tuple[float, dict]], effort_dps: float) -> float:
    """Backstepping's mean RMS tracking error [deg] at the mean RMS surface rate
    ``effort_dps`` [deg/s], interpolated (in log effort) along ``frontier``; NaN outside it."""
    pts = sorted(
        (s["mean_rms_rate_dps"], s["mean_rms_error_deg"])
        for _, s in frontier
        if s["mean_rms_rate_dps"] is not None and s["terminated"] == 0
    )
    if len(pts) < 2 or not pts[0][0] <= effort_dps <= pts[-1][0]:
        return math.nan
    rate, err = np.array(pts).T
    return float(np.interp(math.log(effort_dps), np.log(rate), err))


__all__ = [
    "EpisodeResult",
    "backstepping_frontier",
    "error_at_effort",
    "evaluate",
    "held_out_picks",
    "summary",
]
