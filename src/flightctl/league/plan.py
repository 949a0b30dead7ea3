"""Planning a league: its grid of cells, each a campaign plan trimmed at its condition.

``prepare(spec)`` is ``flightctl.campaigns.grid.prepare`` of the league's experiment
(``LeagueSpec.experiment``): every scenario at every point of the flight-condition grid, each
cell trimmed afresh (``flightctl.campaigns.plan.cell_plan``), every entry at every front point,
the chunks numbered across the cells (scenario-major, then condition). Every cell shares the
league's closed loops, so the [sensors] structure is every cell's, and a sample's model errors,
sensor levels and noise seed come from the league's seed and the sample's index alone: the same
in every cell (common random numbers). In a robustness case (``flightctl.league.cases``,
``Experiment.cases``) a cell's campaign spec is the template with the case's fixed ghat2
factors and actuator time constant, its loops have the case's sensor delay, and its nominal runs
the case's force-model errors, which every sample's parameters keep. A cell that cannot be
flown is kept with the reason
(status "not flown"), one whose task no aircraft could fly as an "infeasible task"; neither has
chunks.
"""

from __future__ import annotations

from flightctl.campaigns.grid import Grid
from flightctl.campaigns.grid import prepare as prepare_grid
from flightctl.league.spec import LeagueSpec


def prepare(spec: LeagueSpec, fingerprint: str | None = None) -> Grid:
    """The league's grid (see the module docstring)."""
    return prepare_grid(spec.experiment(), fingerprint=fingerprint)


__all__ = ["prepare"]
