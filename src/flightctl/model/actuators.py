"""Control-surface actuators: first-order lag with position and rate limits (optional).

d(delta)/dt = clip((clip(delta_cmd, +-pos_limit) - delta) / tau, +-rate_limit). The position
limit on the command keeps the state inside the limits (a first-order lag cannot overshoot).
Limits and the time constant (1/20.2 s, NASA TP-1538) come from the data file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca

from flightctl.data import load


def _data() -> dict:
    return load("stevens_lewis")["actuators"]


def surface_limits_rad() -> tuple[float, float, float]:
    """Position limits of (elevator, aileron, rudder) [rad]."""
    lim = load("stevens_lewis")["control_limits"]
    return tuple(math.radians(lim[k][1]) for k in ("elevator_deg", "aileron_deg", "rudder_deg"))


@dataclass(frozen=True)
class Actuators:
    """First-order surface actuators (elevator, aileron, rudder)."""

    time_constant_s: float = field(default_factory=lambda: 1.0 / _data()["bandwidth_rad_s"])
    """tau [s] (default 1/20.2 s)"""
    rate_limits_rps: tuple[float, float, float] = field(
        default_factory=lambda: tuple(
            math.radians(_data()["rate_limits_deg_s"][k]) for k in ("elevator", "aileron", "rudder")
        )
    )
    """rate limits of (elevator, aileron, rudder) [rad/s] (default 60, 80, 120 deg/s)"""

    def __post_init__(self) -> None:
        if not self.time_constant_s > 0:
            raise ValueError("actuator time constant must be positive")

    def rates(self, delta, delta_cmd, tau=None):
        """d(delta)/dt for the 3 surfaces; ``tau`` may override the time constant (symbolic)."""
        tau = self.time_constant_s if tau is None else tau
        return ca.vertcat(
            *[
                self.surface_rate(i, delta[i], delta_cmd[i], tau, self.rate_limits_rps[i])
                for i in range(3)
            ]
        )

    @staticmethod
    def surface_rate(i: int, delta, delta_cmd, tau, rate_limit):
        """d(delta)/dt of surface ``i`` (0 elevator, 1 aileron, 2 rudder) with time constant
        ``tau`` [s] and rate limit ``rate_limit`` [rad/s] (either may be symbolic: a slowed
        actuator)."""
        lim = surface_limits_rad()[i]
        cmd = ca.fmin(ca.fmax(delta_cmd, -lim), lim)
        rate = (cmd - delta) / tau
        return ca.fmin(ca.fmax(rate, -rate_limit), rate_limit)
