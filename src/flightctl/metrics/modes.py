"""The mode history of a hybrid controller's run (the GCAS automaton's, ...)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flightctl.control.base import Controller
from flightctl.sim.trajectory import Trajectory


class ModeChange(NamedTuple):
    """One transition of the recorded mode."""

    time_s: float
    """the sample at which the new mode is first recorded [s] (the instant of the update)"""
    before: str
    after: str


def mode_history(traj: Trajectory, controller: Controller) -> tuple[str, ...]:
    """The mode at every sample of ``traj`` (empty for a controller without modes)."""
    name = controller.mode_diagnostic
    if name is None or name not in traj.diagnostics:
        return ()
    codes = np.rint(traj.diagnostics[name]).astype(int)
    return tuple(controller.mode_names[c] for c in codes)


def mode_changes(traj: Trajectory, controller: Controller) -> list[ModeChange]:
    """Every change of the recorded mode along ``traj``, in time order."""
    modes = mode_history(traj, controller)
    return [
        ModeChange(float(traj.time_s[k]), modes[k - 1], modes[k])
        for k in range(1, len(modes))
        if modes[k] != modes[k - 1]
    ]


__all__ = ["ModeChange", "mode_changes", "mode_history"]
