"""A law that holds the surfaces where the run starts (the trim): the base of direct commands.

With the loop's surface residual (``ClosedLoopConfig.surface_residual``) the surface command is
this law's output plus the residual input, so an agent that commands the surfaces itself
(``flightctl.envs``, ``action = "surfaces"``) flies trim + its command. It is not registered:
it controls nothing, and the league and the campaigns have no use for it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.control.base import ControlContext, Controller, ControlOutput
from flightctl.control.gains import GainSet


@dataclass(frozen=True)
class NoGains(GainSet):
    """A law without gains."""


@dataclass(frozen=True)
class SurfaceHold(Controller):
    """u = the surfaces' positions at t = 0, held (its state, which never changes)."""

    name = "surface-hold"
    description = "holds the initial (trim) surface positions; the base of direct commands"

    gains: NoGains = field(default_factory=NoGains)

    def state_size(self) -> int:
        return 3

    def initial_state(self, x0=None, u0=None) -> np.ndarray:
        if u0 is None:
            raise ValueError("surface-hold starts from the initial surfaces: give u0")
        return np.asarray(u0, dtype=float).reshape(3).copy()

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        return ControlOutput(u=state, state_rate=ca.SX.zeros(3), diagnostics={})


__all__ = ["NoGains", "SurfaceHold"]
