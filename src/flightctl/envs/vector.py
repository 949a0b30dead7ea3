"""``F16TrackVectorEnv``: N aircraft in one compiled call (``gymnasium.vector.VectorEnv``).

Every ``step`` is one call of the kernel mapped over the N aircraft on CasADi threads
(``flightctl.envs.fleet``): no Python loop over the environments and no compilation after the
first. Sub-environment i is ``F16TrackEnv`` seeded with ``seed + i`` (as Gymnasium's
``SyncVectorEnv`` seeds its copies), so the vector environment equals N single ones step for
step.

Autoreset (``autoreset_mode``): ``NEXT_STEP`` (Gymnasium's default) resets an environment that
ended at the next ``step``, whose action it ignores (reward 0, not terminated, not
truncated), within the same call that steps the others; ``SAME_STEP`` resets it within the
step that ended it (its last observation in ``infos["final_obs"]``, its info in
``infos["final_info"]``), at the cost of a second, observation-only call. Either way only the
rows of the environments that reset are written.
"""

from __future__ import annotations

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from flightctl.envs.episodes import EpisodeSource, FixedSource
from flightctl.envs.fleet import Fleet
from flightctl.envs.kernel import CODES
from flightctl.envs.single import make_task, spaces
from flightctl.envs.task import EnvTask


class F16TrackVectorEnv(VectorEnv):
    """N aircraft (module docstring); the arguments are ``F16TrackEnv``'s, with ``num_envs``,
    ``workers`` (CasADi threads; default one per core) and ``autoreset_mode``."""

    def __init__(
        self,
        num_envs: int,
        source: EpisodeSource | None = None,
        controller: str = "backstepping",
        task: EnvTask | None = None,
        workers: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **task_kw,
    ):
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError("autoreset_mode must be next-step or same-step")
        self.source = source if source is not None else FixedSource()
        self.task = make_task(self.source, controller, task, **task_kw)
        self.fleet = Fleet(self.task, self.source, num_envs, workers)
        self.num_envs = self.fleet.n
        self.single_observation_space, self.single_action_space = spaces(self.task)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._k = float(self.task.agent_steps)

    def _load(self, rows, options: dict | None = None) -> None:
        picks = (options or {}).get("picks")
        if picks is None:
            picks = [self.source.pick(self._rngs[i]) for i in rows]
        else:
            picks = [tuple(picks[i]) for i in rows]
        self.fleet.load(rows, self.source.episodes(picks))

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every environment: ``seed`` an int (environment i gets ``seed + i``), a list
        of N seeds, or None; ``options={"picks": [...]}`` flies chosen episodes (one ``pick``
        of the source per environment)."""
        super().reset(seed=seed)
        if seed is None or isinstance(seed, int):
            seeds = [None if seed is None else seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset needs {self.num_envs} seeds, got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        rows = np.arange(self.num_envs)
        self._load(rows, options)
        self.fleet.call()  # todo 0 everywhere: the initial observations
        self._autoreset[:] = False
        return self.fleet.OBS.copy(), {}

    def step(self, actions):
        if not self._rngs:
            raise RuntimeError("call reset() before step()")
        f = self.fleet
        same_step = self.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
        again = np.flatnonzero(self._autoreset)
        if again.size:
            self._load(again)
        f.A[:] = actions
        f.CLOCK[:, 1] = self._k
        f.CLOCK[again, 1] = 0.0
        f.call()
        rewards = f.INFO[:, 0].copy()
        codes = f.INFO[:, 1].astype(np.int64)
        terminated = codes > 0
        truncated = f.INFO[:, 2] > 0
        if again.size:
            rewards[again] = 0.0
            terminated[again] = False
            truncated[again] = False
        done = terminated | truncated
        infos: dict = {}
        if terminated.any():
            reasons = np.full(self.num_envs, None, dtype=object)
            for i in np.flatnonzero(terminated):
                reasons[i] = CODES[codes[i]]
            infos = {"reason": reasons, "_reason": terminated.copy()}
        if same_step and done.any():
            ended = np.flatnonzero(done)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in ended:
                final_obs[i] = f.OBS[i].copy()
            infos = {"final_obs": final_obs, "_final_obs": done.copy(),
                     "final_info": infos, "_final_info": done.copy()}  # fmt: skip
            self._load(ended)
            f.CLOCK[:, 1] = 0.0
            f.call()  # the new episodes' first observations (the others observe again)
            self._autoreset[:] = False
        else:
            self._autoreset = done
        return f.OBS.copy(), rewards, terminated, truncated, infos


__all__ = ["F16TrackVectorEnv"]
