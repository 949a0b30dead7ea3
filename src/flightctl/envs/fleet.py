"""N aircraft in flat buffers, stepped by one call of the compiled kernel.

A ``Fleet`` owns one row per aircraft of each of the kernel's inputs and outputs
(``flightctl.envs.kernel``): state, action, the episode's commands and noise, run parameters,
clock and task; they are handed to CasADi's evaluation buffer once, so a step is: write the
actions, one call (``Function.map(n, "thread", workers)`` of the kernel: no Python loop over
the aircraft), advance the clocks. Loading a new episode into some rows writes those rows only;
the other aircraft are not touched, and the next call observes the new ones (``todo`` 0) while
it steps the rest.
"""

from __future__ import annotations

import os

import numpy as np

from flightctl.envs.compiled import coefficients_function, kernel, mapped
from flightctl.envs.episodes import Episode, EpisodeSource
from flightctl.envs.kernel import INFO_NAMES, TASK_NAMES
from flightctl.envs.task import EnvTask
from flightctl.memory import MemoryEstimate, check_memory
from flightctl.sim.closed_loop import Layout
from flightctl.sim.sensors import N_MEASURED

STEP_BYTES = 8.0
"""one float64 [bytes]"""


def default_workers(n: int) -> int:
    """CasADi threads for ``n`` aircraft: one per core (at most n)."""
    return max(1, min(int(n), os.cpu_count() or 1))


class Fleet:
    """The buffers and the compiled step of ``n`` aircraft flying ``task`` on ``source``'s
    episodes (``source`` is bound to the task's loop here)."""

    def __init__(
        self,
        task: EnvTask,
        source: EpisodeSource,
        n: int,
        workers: int | None = None,
        max_memory_gb: float | None = None,
    ):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"num_envs = {n!r} must be a whole number >= 1")
        n = int(n)
        self.task, self.source, self.n = task, source, n
        cfg = task.loop
        source.bind(cfg)
        s = source.max_steps
        self.k = task.agent_steps
        lay = Layout.of(cfg)
        self.layout = lay
        self.nm = N_MEASURED if cfg.sensors is not None else 0
        check_memory(
            MemoryEstimate(
                what=f"{n} environments",
                parts=(
                    (f"{n} episodes' commands of {s} steps", STEP_BYTES * n * 3 * s),
                    ("their sensor noise", STEP_BYTES * n * self.nm * s),
                ),
                fix="use fewer environments, shorter episodes or no sensor noise",
            ),
            max_memory_gb,
        )
        fun = kernel(task, s)
        self.workers = default_workers(n) if workers is None else max(1, int(workers))
        self.fun = mapped(fun, n, self.workers)
        self.coeffs = coefficients_function(cfg)
        self.max_steps = s
        self.Z = np.zeros((n, lay.size))
        self.A = np.zeros((n, 3))
        self.CMD = np.zeros((n, 3 * s))
        self.NOISE = np.zeros((n, max(self.nm, 1) * s))
        self.P = np.zeros((n, fun.size1_in(4)))
        self.CLOCK = np.zeros((n, 2))
        self.TASK = np.zeros((n, len(TASK_NAMES)))
        self.OBS = np.zeros((n, fun.size1_out(1)))
        self.INFO = np.zeros((n, len(INFO_NAMES)))
        self.STEPS = np.zeros(n)
        """each aircraft's episode length [plant steps]"""
        self.episodes: list[Episode | None] = [None] * n
        buf, self._evaluate = self.fun.buffer()
        for i, a in enumerate((self.Z, self.A, self.CMD, self.NOISE, self.P, self.CLOCK,
                               self.TASK)):  # fmt: skip
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate((self.Z, self.OBS, self.INFO, self.CLOCK)):
            buf.set_res(i, memoryview(a))
        self._buf = buf  # the buffer only points at the arrays above: keep both alive
        self.evaluate = self._evaluate
        """one call of the kernel over every aircraft (``call``)"""

    def load(self, rows, episodes) -> None:
        """Start ``episodes`` in ``rows`` (the next call observes them: ``todo`` 0)."""
        for i, ep in zip(rows, episodes, strict=True):
            if ep.steps % self.k:
                raise ValueError(
                    f"an episode of {ep.steps} plant steps is not a whole number of agent "
                    f"steps of {self.k}: choose agent_steps dividing it"
                )
            p = ep.params.vector()
            self.Z[i] = ep.z0
            self.CMD[i, : 3 * ep.steps] = ep.commands.ravel()
            self.CMD[i, 3 * ep.steps :] = np.tile(ep.commands[-1], self.max_steps - ep.steps)
            if self.nm:
                self.NOISE[i, : self.nm * ep.steps] = ep.noise.ravel()
            self.P[i, : p.size] = p
            self.P[i, p.size :] = np.asarray(self.coeffs(p)).ravel()
            self.TASK[i] = self.task.task_vector(ep.steps)
            self.CLOCK[i] = (0.0, 0.0)
            self.STEPS[i] = ep.steps
            self.episodes[i] = ep

    def call(self) -> None:
        """One call of the kernel over every aircraft (the clocks advance in place)."""
        self._evaluate()


__all__ = ["Fleet", "default_workers"]
