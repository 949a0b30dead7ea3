"""Requirements over a whole run and their robustness (the signed distance to violation).

``altitude``: alt > floor at every sample; robustness = min_k alt_k - floor [ft].
``envelope``: inside AeroBench's envelope (``flightctl.metrics.envelope``, its floor at the
requirement's floor) at every sample; robustness = the envelope's (the smallest margin over
its limit's width, [-]).

A run violates its requirement when the robustness is <= 0 (a run that touches the floor
violates it, as AeroBench's envelope counts). The robustness is judged on the whole run: a
trajectory of the run that is not cut at the ground (``to_trajectory(..., cut=False)``), so
that a run that goes below the floor keeps its lowest sample. A run whose states become
non-finite has no robustness (NaN): a numerical failure, not a verdict.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from flightctl.metrics.envelope import AEROBENCH, run_envelope
from flightctl.model.state import X
from flightctl.sim.scenario import Requirement
from flightctl.sim.trajectory import Trajectory


def robustness(requirement: Requirement, cfg, traj: Trajectory, params=None) -> float:
    """The robustness of ``traj`` (a run of the loop ``cfg`` with run parameters ``params``)
    for ``requirement`` (module docstring); NaN when the run has non-finite states."""
    if not len(traj.time_s) or not np.all(np.isfinite(traj.states)):
        return math.nan
    if requirement.kind == "altitude":
        return float(np.min(traj.states[:, X.ALT]) - requirement.floor_ft)
    envelope = replace(AEROBENCH, min_altitude_ft=requirement.floor_ft)
    return float(run_envelope(cfg, traj, params, envelope).robustness)


def violated(value: float) -> bool:
    """A robustness that says the requirement is violated (NaN: no verdict, False)."""
    return bool(value <= 0.0)


__all__ = ["Requirement", "robustness", "violated"]
