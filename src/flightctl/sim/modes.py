"""Options of the closed loop: how airspeed is held and how the controller is sampled."""

from __future__ import annotations

from flightctl.options import Option


class SpeedMode(Option):
    """How the airspeed is handled (docs/theory/derivations.md, constant airspeed)."""

    AUTOTHROTTLE = "autothrottle"
    """a PI autothrottle holds the scenario's airspeed (default)"""
    FIXED_THROTTLE = "fixed_throttle"
    """the throttle stays at its trim value (the paper's "three controls only")"""
    FROZEN_V = "frozen_v"
    """V_dot := 0 (Assumption 2 made exact; unphysical)"""
    CONTROLLER = "controller"
    """the controller commands the throttle (one whose ``commands_throttle`` is set, such as
    AeroBench's GCAS autopilot); the loop applies it, clipped to 0..1"""


class ControlMode(Option):
    """When the controller is evaluated."""

    SAMPLED = "sampled"
    """at the start of each control period, held over it (zero-order hold); default"""
    CONTINUOUS = "continuous"
    """inside every RK4 stage, its internal state integrated with the plant"""
