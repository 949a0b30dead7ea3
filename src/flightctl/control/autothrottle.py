"""A simple airspeed-hold autothrottle (docs/theory/derivations.md, constant airspeed).

The paper's controller commands the three surfaces only and assumes constant V (Assumption 2).
A PI loop on airspeed keeps that assumption approximately true in the full 6-DOF plant:
throttle = throttle_trim + kp (V_ref - V) + ki * integral(V_ref - V), limited to 0..1, with the
integrator frozen while the throttle is saturated (anti-windup).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from flightctl.control.gains import GainSet, gain


@dataclass(frozen=True)
class Autothrottle(GainSet):
    """PI airspeed hold (its gains are run inputs, like the controller's)."""

    kp_per_fps: float = gain(0.02, "1/(ft/s)", "proportional gain", lo_open=False)
    """proportional gain [throttle per ft/s]"""
    ki_per_fps_s: float = gain(0.005, "1/ft", "integral gain", lo_open=False)
    """integral gain [throttle per ft]"""


def autothrottle_law(gains: Autothrottle, v_ref, vt, integral, throttle_trim):
    """(throttle in 0..1, d(integral)/dt [ft/s]); ``gains`` may hold expressions."""
    err = v_ref - vt
    raw = throttle_trim + gains.kp_per_fps * err + gains.ki_per_fps_s * integral
    throttle = ca.fmin(ca.fmax(raw, 0.0), 1.0)
    saturated = ca.logic_or(ca.logic_and(raw >= 1.0, err > 0), ca.logic_and(raw <= 0.0, err < 0))
    return throttle, ca.if_else(saturated, 0.0, err)
