"""F-16 engine of Stevens & Lewis: throttle gearing, first-order power lag, thrust tables.

Power is the 13th state [percent, 0..100]; thrust [lbf] acts along body x through the c.g.
Thrust tables (idle, military, maximum) are interpolated in altitude and Mach with the book's
linear extrapolation above 50,000 ft and Mach 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from flightctl.data import load
from flightctl.model.aero.lookup import lookup_2d


def _engine() -> dict:
    return load("stevens_lewis")["engine"]


def tgear(throttle):
    """Commanded power [percent] for a throttle setting in 0..1 (afterburner above 0.77)."""
    k = _engine()["constants"]["tgear"]
    return ca.if_else(
        throttle <= k["breakpoint_throttle"],
        k["low_slope"] * throttle,
        k["high_slope"] * throttle + k["high_offset"],
    )


def throttle_for_power(power):
    """Inverse of ``tgear``: the throttle that commands ``power`` [percent]."""
    k = _engine()["constants"]["tgear"]
    knee = k["low_slope"] * k["breakpoint_throttle"]
    return ca.if_else(
        power <= knee, power / k["low_slope"], (power - k["high_offset"]) / k["high_slope"]
    )


def _rtau(dp):
    k = _engine()["constants"]["rtau"]
    return ca.if_else(
        dp <= k["low_dp"],
        k["rate_low_per_s"],
        ca.if_else(dp >= k["high_dp"], k["rate_high_per_s"], k["intercept"] + k["slope"] * dp),
    )


def power_rate(power, commanded_power):
    """d(power)/dt [percent/s] of the Stevens & Lewis power lag (``pdot``)."""
    k = _engine()["constants"]["pdot"]
    ab = k["afterburner_threshold_percent"]
    fast = k["fast_rate_per_s"]
    cmd_ab = commanded_power >= ab
    pow_ab = power >= ab
    # Crossing the afterburner threshold first drives power to an intermediate target.
    target = ca.if_else(
        cmd_ab,
        ca.if_else(pow_ab, commanded_power, k["target_when_lighting_percent"]),
        ca.if_else(pow_ab, k["target_when_cutting_percent"], commanded_power),
    )
    rate = ca.if_else(pow_ab, fast, _rtau(target - power))
    return rate * (target - power)


@dataclass(frozen=True)
class Engine:
    """The Stevens & Lewis F-16 engine (tables in ``flightctl/data/stevens_lewis.json``)."""

    def thrust(self, power, alt_ft, mach):
        """Thrust [lbf] at ``power`` [percent], altitude [ft] and Mach number."""
        tables = _engine()["thrust_tables"]
        alts, machs = tables["row_breakpoints_alt_ft"], tables["col_breakpoints_mach"]

        def level(name):
            return lookup_2d(alt_ft, mach, alts, machs, tables[name])

        t_idle, t_mil, t_max = level("idle"), level("mil"), level("max")
        span = _engine()["constants"]["power_interpolation_span_percent"]
        below = t_idle + (t_mil - t_idle) * power / span
        above = t_mil + (t_max - t_mil) * (power - span) / span
        return ca.if_else(power < span, below, above)
