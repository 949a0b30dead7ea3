"""``F16TrackEnv``: one F-16 tracking alpha, beta and phi commands (``gymnasium.Env``).

The task (action, observation, reward, termination) is ``flightctl.envs.task``; the episodes
come from a source (``flightctl.envs.episodes``: a fixed scenario, a campaign or a league
spec), drawn at every reset from the environment's generator, so ``reset(seed=s)`` fixes the
whole sequence of episodes. ``reset(options={"pick": ...})`` flies a chosen episode (the
source's ``pick``: ``(sample,)`` for a campaign, ``(cell, sample)`` for a league).

``render_mode="acmi"`` records the episode at the agent's sample instants and ``render()``
writes it as a Tacview ACMI file (``flightctl.report.acmi``) to ``acmi_path``.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from flightctl.envs.episodes import EpisodeSource, FixedSource
from flightctl.envs.fleet import Fleet
from flightctl.envs.kernel import CODES
from flightctl.envs.recording import Recorder
from flightctl.envs.task import OBS_NAMES, EnvTask


def spaces(task: EnvTask) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    """(observation space, action space) of one aircraft."""
    obs = gym.spaces.Box(-np.inf, np.inf, (len(OBS_NAMES),), np.float64)
    act = gym.spaces.Box(-1.0, 1.0, (3,), np.float64)
    return obs, act


def make_task(source: EpisodeSource, controller: str, task: EnvTask | None, **task_kw) -> EnvTask:
    """The task of an environment: ``task`` as given, else the source's loop of ``controller``
    with the ``task_kw`` options of ``EnvTask``."""
    if task is not None:
        if task_kw:
            raise ValueError("give either task or its options, not both")
        return task
    return EnvTask(loop=source.loop(controller), **task_kw)


class F16TrackEnv(gym.Env):
    """One aircraft (module docstring). ``source``: an ``EpisodeSource`` (default: the paper's
    scenario, exact model); ``controller``: the base controller's registered name (or a league
    entry's label); further keywords are ``EnvTask``'s (action, residual_scale_deg,
    agent_steps, track_weight, effort_weight, failure_penalty)."""

    metadata = {"render_modes": ["acmi"], "render_fps": 50}

    def __init__(
        self,
        source: EpisodeSource | None = None,
        controller: str = "backstepping",
        task: EnvTask | None = None,
        render_mode: str | None = None,
        acmi_path: str | Path = "flightctl-episode.acmi",
        **task_kw,
    ):
        if render_mode not in (None, "acmi"):
            raise ValueError(f"render_mode {render_mode!r}: use None or 'acmi'")
        self.source = source if source is not None else FixedSource()
        self.task = make_task(self.source, controller, task, **task_kw)
        self.fleet = Fleet(self.task, self.source, 1, workers=1)
        self.observation_space, self.action_space = spaces(self.task)
        self.render_mode = render_mode
        self.acmi_path = Path(acmi_path)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.task.agent_dt_s)}
        self._over = True
        self._recorder = Recorder(self.fleet) if render_mode == "acmi" else None
        f = self.fleet
        self._a, self._clock, self._info, self._obs = f.A[0], f.CLOCK[0], f.INFO[0], f.OBS[0]
        self._k = float(self.task.agent_steps)
        self._evaluate = f.evaluate

    @property
    def episode(self):
        """the episode in flight (``flightctl.envs.episodes.Episode``)"""
        return self.fleet.episodes[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        pick = (options or {}).get("pick")
        if pick is None:
            pick = self.source.pick(self.np_random)
        self.fleet.load([0], self.source.episodes([tuple(pick)]))
        self.fleet.call()  # todo 0: the observation of the initial state
        self._clock[1] = self._k
        self._over = False
        if self._recorder is not None:
            self._recorder.start(0)
        return self._obs.copy(), {}

    def step(self, action):
        if self._over:
            raise RuntimeError("the episode is over: call reset() before step()")
        self._a[:] = action
        self._evaluate()
        reward, code, truncated = self._info.tolist()[:3]
        terminated = code > 0
        truncated = truncated > 0
        self._over = terminated or truncated
        if self._recorder is not None:
            self._recorder.record(0)
        info = {"reason": CODES[int(code)]} if terminated else {}
        return self._obs.copy(), reward, terminated, truncated, info

    def render(self):
        """Write the episode so far to ``acmi_path`` (Tacview ACMI); returns the path."""
        if self._recorder is None:
            return None
        return self._recorder.write(0, self.acmi_path)


__all__ = ["F16TrackEnv", "make_task", "spaces"]
