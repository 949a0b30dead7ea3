"""An episode recorded at the agent's sample instants, as a ``Trajectory`` and a Tacview file.

The kernel keeps only the current state; for ``render`` the environment copies the state of
an aircraft after every agent step (what the kernel returns: plant, filter, last command,
throttle) and wraps the copies as a ``flightctl.sim.trajectory.Trajectory`` sampled every agent
step. The monitors the kernel does not return (det g1, the g2 ratio, the x1 rates) are NaN in
it: not recorded, not zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from flightctl.envs.kernel import CODES
from flightctl.report.acmi import write_acmi
from flightctl.sim.trajectory import Trajectory


class Recorder:
    """The recorded states of a fleet's aircraft (``start`` at a reset, ``record`` per step)."""

    def __init__(self, fleet):
        self.fleet = fleet
        self.rows: dict[int, list[np.ndarray]] = {}
        self.codes: dict[int, int] = {}

    def start(self, i: int) -> None:
        self.rows[i] = [self.fleet.Z[i].copy()]
        self.codes[i] = 0

    def record(self, i: int) -> None:
        self.rows[i].append(self.fleet.Z[i].copy())
        self.codes[i] = int(self.fleet.INFO[i, 1])

    def trajectory(self, i: int) -> Trajectory:
        """Aircraft ``i``'s episode so far, one sample per agent step."""
        f, lay = self.fleet, self.fleet.layout
        z = np.array(self.rows[i])
        n = len(z)
        ep = f.episodes[i]
        k = np.minimum(np.arange(n) * f.k, ep.steps - 1)
        filt = z[:, lay.filter].reshape(n, 3, 3, order="F")
        u = z[:, lay.u_last]
        surfaces = z[:, lay.actuators] if f.task.loop.actuators is not None else u
        nan = np.full(n, np.nan)
        code = self.codes[i]
        dt = f.task.agent_dt_s
        return Trajectory(
            time_s=np.arange(n) * dt,
            states=z[:, lay.plant],
            commands=ep.commands[k],
            references=filt[:, 0, :],
            reference_rates=filt[:, 1, :],
            deflections=u,
            surfaces=surfaces,
            throttle=z[:, lay.throttle_held.start],
            diagnostics={},
            det_g1=nan,
            g2_ratio=nan.copy(),
            x1_dot=np.full((n, 3), np.nan),
            controller=f.task.loop.controller.name,
            diverged=code > 0,
            diverged_at_s=(n - 1) * dt if code else None,
            reason=CODES[code] if code else "",
            meta=dict(ep.meta),
        )

    def write(self, i: int, path: Path) -> Path:
        """The episode as a Tacview ACMI file at ``path`` (atomically)."""
        traj = self.trajectory(i)
        label = f"{traj.controller} + policy"
        return write_acmi(path, [(traj, label)], title=f"flightctl.envs: {traj.meta}")


__all__ = ["Recorder"]
