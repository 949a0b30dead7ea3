"""Control effort of a run, and backstepping matched to another controller's effort.

A controller beats another only at equal control effort (docs/results/fair-comparison.md).
The measure used here is the RMS surface-command rate: the root mean square over time and over
the three surfaces of d(command)/dt [deg/s], the differences of the commands held over each
step divided by the step. It charges what an actuator must deliver and what high gains cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightctl.control.registry import make
from flightctl.metrics.tracking import rms_surface_rate_dps
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import Scenario
from flightctl.sim.simulate import simulate
from flightctl.sim.trajectory import Trajectory
from flightctl.uncertainty.modeling_error import ModelingError
from flightctl.units import DEG_PER_RAD as DEG


def max_abs_deflection_deg(traj: Trajectory) -> float:
    """The largest |surface command| of the run [deg]."""
    return float(np.max(np.abs(traj.deflections)) * DEG) if len(traj.time_s) else math.nan


@dataclass(frozen=True)
class EffortMatch:
    """Backstepping with its k2 raised until its effort equals a target."""

    k2: float
    """the matched inner gain [1/s] (k1 kept)"""
    effort_dps: float
    """its RMS surface rate [deg/s]"""
    target_dps: float
    """the effort it was matched to [deg/s]"""
    trajectory: Trajectory
    iterations: int


def match_backstepping_effort(
    target_dps: float,
    base: ClosedLoopConfig,
    scenario: Scenario | None = None,
    modeling_error: ModelingError | None = None,
    k2_range: tuple[float, float] = (1.0, 200.0),
    rtol: float = 1e-3,
    max_iter: int = 40,
) -> EffortMatch:
    """Bisection on log k2 of backstepping (``base``'s other settings and k1) for an RMS surface
    rate equal to ``target_dps``; one compiled function serves every k2 (gains are inputs).

    Raises ``ValueError`` when the target is outside the effort reachable in ``k2_range``."""
    cfg0 = replace(base, controller=make("backstepping", gains={"k1": _k1(base)}))

    def fly(k2):
        traj = simulate(cfg0.with_gains({"k2": k2}), scenario, modeling_error)
        return traj, (math.inf if traj.diverged else rms_surface_rate_dps(traj))

    lo, hi = (math.log(k) for k in k2_range)
    t_lo, e_lo = fly(math.exp(lo))
    t_hi, e_hi = fly(math.exp(hi))
    if not (e_lo <= target_dps <= e_hi):
        raise ValueError(
            f"backstepping's RMS surface rate spans {e_lo:.3g}..{e_hi:.3g} deg/s for k2 in "
            f"{k2_range}; the target {target_dps:.3g} deg/s is outside it"
        )
    best = (math.exp(lo), e_lo, t_lo)
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is reported)
        mid = 0.5 * (lo + hi)
        traj, eff = fly(math.exp(mid))
        best = (math.exp(mid), eff, traj)
        if abs(eff - target_dps) <= rtol * target_dps:
            break
        if eff < target_dps:
            lo = mid
        else:
            hi = mid
    k2, eff, traj = best
    return EffortMatch(k2=k2, effort_dps=eff, target_dps=target_dps, trajectory=traj, iterations=it)


def _k1(cfg: ClosedLoopConfig) -> float:
    gains = cfg.controller.gains
    return float(gains.k1) if "k1" in gains.names() else 3.0
