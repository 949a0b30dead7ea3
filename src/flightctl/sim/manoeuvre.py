"""The assumption checks of Lee & Kim (2001), Sec. III, along a simulated manoeuvre.

Flies a closed-loop run and hands its trajectory to ``flightctl.analysis.assumptions``
(``check_trajectory``), which evaluates Lemma 1 and Assumptions 5-7 at every sample. The
pointwise functions and the envelope check live there; the combined report and its text/JSON
live in ``flightctl.report.assumptions``.
"""

from __future__ import annotations

from flightctl.analysis.assumptions import ManoeuvreCheck, check_trajectory
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import Scenario
from flightctl.sim.simulate import simulate

__all__ = ["check_manoeuvre", "manoeuvre_plant"]


def manoeuvre_plant(cfg: ClosedLoopConfig | None = None) -> F16:
    """The controller's model of a closed-loop config (exact inertia constants)."""
    cfg = cfg or ClosedLoopConfig()
    return F16(
        aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=f16_params(inertia_constants="exact")
    )


def check_manoeuvre(
    cfg: ClosedLoopConfig | None = None, scenario: Scenario | None = None
) -> ManoeuvreCheck:
    """Fly ``scenario`` (default: the paper's) with ``cfg`` (default: backstepping, exact model)
    and check the assumptions along it, on the controller's model of ``cfg``."""
    cfg = cfg or ClosedLoopConfig()
    traj = simulate(cfg, scenario)
    return check_trajectory(manoeuvre_plant(cfg), traj)
