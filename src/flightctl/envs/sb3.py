"""The native vector environment as a stable-baselines3 ``VecEnv`` (the ``rl`` extra).

stable-baselines3 steps its own vector-environment interface (done = terminated or truncated,
a list of info dicts, same-step autoreset with the last observation in
``info["terminal_observation"]`` and ``info["TimeLimit.truncated"]`` for bootstrapping).
``SB3VecEnv`` puts that interface on ``F16TrackVectorEnv`` in same-step mode: still one
compiled call for every aircraft per step.
"""

from __future__ import annotations

from flightctl.optional import require

require("stable_baselines3", extra="rl", purpose="training policies (stable-baselines3)")

import numpy as np  # noqa: E402
from gymnasium.vector import AutoresetMode  # noqa: E402
from stable_baselines3.common.vec_env.base_vec_env import VecEnv  # noqa: E402

from flightctl.envs.vector import F16TrackVectorEnv  # noqa: E402


class SB3VecEnv(VecEnv):
    """``F16TrackVectorEnv(num_envs, **kwargs)`` (same-step autoreset) for stable-baselines3."""

    def __init__(self, num_envs: int, seed: int = 0, **kwargs):
        kwargs["autoreset_mode"] = AutoresetMode.SAME_STEP
        self.env = F16TrackVectorEnv(num_envs, **kwargs)
        super().__init__(num_envs, self.env.single_observation_space, self.env.single_action_space)
        self._seed = int(seed)
        self._actions = np.zeros((num_envs, 3))

    def reset(self):
        obs, _ = self.env.reset(seed=self._seed)
        self._seed += self.num_envs  # a later reset draws other episodes
        return obs

    def step_async(self, actions) -> None:
        self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs, 3)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.env.step(self._actions)
        dones = terminated | truncated
        out = [{} for _ in range(self.num_envs)]
        if dones.any():
            final = infos["final_obs"]
            for i in np.flatnonzero(dones):
                out[i]["terminal_observation"] = final[i]
                out[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, out

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.env, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self.env, method_name)(*args, **kwargs)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)


__all__ = ["SB3VecEnv"]
