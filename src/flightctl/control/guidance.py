"""Outer loops shared by every controller: mission commands turned into alpha, beta, phi commands.

The controllers of flightctl track commanded angles (alpha, beta, phi). A mission asks for more
than angles: hold the altitude through a roll, turn to a heading, pull a load factor. The
guidance sits between the mission and the command filter, inside the compiled step, and is the
same for every controller (so a league compares the inner loops, not the outer ones). Which
loops run is structure (``Guidance.vertical``, ``Guidance.lateral``); their gains
(``GuidanceGains``) are run inputs like the controller's, and the mission commands are per-step
inputs (one row per loop, ``Guidance.mission_names``).

**Vertical loop** (the alpha command), one of:

* ``altitude``: a commanded altitude h_c [ft]; climb-rate command hdot_c = k_h (h_c - h),
  flight-path command gamma_c = asin(hdot_c / V) within +-gamma_max;
* ``flight_path``: a commanded flight-path angle gamma_c [rad];
* ``load_factor``: a commanded load factor n_c [g] (the manoeuvre sized in load factor instead
  of angle of attack: the same n at every flight condition).

The altitude and flight-path loops ask for the load factor of a coordinated, banked flight path
(the lift that holds gamma in a bank phi_c, and a first-order flight-path response)::

    n = (cos gamma + (V / g) k_gamma (gamma_c - gamma)) / cos phi_c

so a level turn needs no altitude error to pull its 1/cos(phi). phi_c is the bank *command*
(the scenario's or the heading loop's), not the measured bank: the alpha and bank commands then
enter the command filter together and their references move together (a bank reversal from +60
to -60 deg keeps the alpha of 2 g, instead of chasing 1/cos of a bank passing through zero a
filter lag behind). The load factor, within [n_min, n_max], is turned into the angle of attack
that gives it with the controller's model (its forces: the modeling errors of flightctl are in
the moments only): the lift coefficient C_L,req = (n m g - T sin alpha) / (qbar S) and one
Newton step of C_L from the filter's alpha reference alpha_d, alpha_c = alpha_d + (C_L,req -
C_L(alpha_d)) / C_L,alpha(alpha_d), with C_L = cx sin(alpha) - cz cos(alpha) and its exact
derivative, at the measured airspeed, altitude, rates and surfaces. For a lift linear in alpha
this is the alpha of the required lift whatever alpha_d, and starting from the reference keeps
a controller's own tracking error out of the outer loop (it acts through the flight path only).
The command is kept inside the aerodynamic model's alpha range.

**Lateral loop**: ``heading``, a commanded heading psi_c [rad]; the bank of a coordinated turn at
the turn rate k_psi (psi_c - psi) (error wrapped to +-pi), tan(phi_c) = V psidot_c / g, within
+-phi_max. Without it the scenario's bank command goes to the filter as it is. The sideslip
command is always the scenario's (zero in a coordinated turn).

Gains (defaults): k_gamma = 0.6 1/s keeps the flight-path loop a factor 5 below the command
filter's 3 rad/s (the inner loops' bandwidth: phase margin about 60 deg with the filter's lag),
k_h = 0.2 1/s a factor 3 below k_gamma, k_psi = 0.3 1/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca

from flightctl.control.gains import GainSet, gain
from flightctl.model.dynamics import F16
from flightctl.model.state import X
from flightctl.options import Option


class VerticalLoop(Option):
    """The loop that sets the alpha command."""

    ALTITUDE = "altitude"
    """hold a commanded altitude"""
    FLIGHT_PATH = "flight_path"
    """hold a commanded flight-path angle"""
    LOAD_FACTOR = "load_factor"
    """fly a commanded load factor"""


class LateralLoop(Option):
    """The loop that sets the bank command."""

    HEADING = "heading"
    """turn to and hold a commanded heading"""


LOOP_NAMES = (*VerticalLoop.names(), *LateralLoop.names())
"""every loop a scenario may name"""

MISSION_ROWS = {
    VerticalLoop.ALTITUDE: "altitude_cmd_ft",
    VerticalLoop.FLIGHT_PATH: "flight_path_cmd_rad",
    VerticalLoop.LOAD_FACTOR: "load_factor_cmd_g",
    LateralLoop.HEADING: "heading_cmd_rad",
}
"""the per-step mission input each loop reads"""

ALPHA_MARGIN_RAD = math.radians(2.0)
"""the alpha command stays this far inside the aerodynamic model's alpha range"""
MIN_LIFT_SLOPE_PER_RAD = 0.5
"""floor of C_L,alpha in the Newton step (the slope falls towards zero near the stall)"""
MIN_COS_BANK = 0.05
"""floor of cos(phi) in the load factor of a banked flight path (phi near 90 deg)"""


@dataclass(frozen=True)
class GuidanceGains(GainSet):
    """Gains and limits of the outer loops (module docstring), run inputs."""

    altitude_per_s: float = gain(0.2, "1/s", "altitude loop: climb-rate command per ft of error")
    """k_h: commanded climb rate per foot of altitude error [1/s]"""
    max_flight_path_rad: float = gain(
        0.2, "rad", "altitude loop: largest flight-path command", hi=math.pi / 2
    )
    """gamma_max: largest |flight-path command| of the altitude loop [rad]"""
    flight_path_per_s: float = gain(0.6, "1/s", "flight-path loop: rate per rad of error")
    """k_gamma: commanded flight-path rate per radian of flight-path error [1/s]"""
    max_load_factor_g: float = gain(7.0, "g", "largest load factor the vertical loop asks for")
    """n_max: largest load factor the vertical loop commands [g]"""
    min_load_factor_g: float = gain(
        -1.0, "g", "smallest load factor the vertical loop asks for", lo=-10.0, hi=1.0
    )
    """n_min: smallest load factor the vertical loop commands [g]"""
    heading_per_s: float = gain(0.3, "1/s", "heading loop: turn rate per rad of error")
    """k_psi: commanded turn rate per radian of heading error [1/s]"""
    max_bank_rad: float = gain(
        math.radians(60.0), "rad", "heading loop: largest bank command", hi=math.radians(85.0)
    )
    """phi_max: largest |bank command| of the heading loop [rad]"""


GAIN_PREFIX = "guidance_"
"""the guidance's gains are named ``guidance_<field>`` in a loop's gain vector"""


@dataclass(frozen=True)
class Guidance:
    """Which outer loops run (structure) and their gains (run inputs)."""

    vertical: VerticalLoop | None = None
    """the loop that sets the alpha command (None: the scenario's alpha command)"""
    lateral: LateralLoop | None = None
    """the loop that sets the bank command (None: the scenario's bank command)"""
    gains: GuidanceGains = field(default_factory=GuidanceGains)

    def __post_init__(self) -> None:
        if self.vertical is not None:
            object.__setattr__(self, "vertical", VerticalLoop.parse(self.vertical, "loop"))
        if self.lateral is not None:
            object.__setattr__(self, "lateral", LateralLoop.parse(self.lateral, "loop"))
        if self.vertical is None and self.lateral is None:
            raise ValueError("a guidance needs at least one loop (use None for no guidance)")
        if not isinstance(self.gains, GuidanceGains):
            raise ValueError(f"guidance gains must be GuidanceGains, got {self.gains!r}")
        if self.gains.min_load_factor_g >= self.gains.max_load_factor_g:
            raise ValueError(
                f"guidance min_load_factor_g = {self.gains.min_load_factor_g:g} must be below "
                f"max_load_factor_g = {self.gains.max_load_factor_g:g}"
            )

    @staticmethod
    def of_loops(loops) -> Guidance | None:
        """The guidance of a scenario's ``loops`` (names of ``LOOP_NAMES``; at most one
        vertical and one lateral loop); None for no loop."""
        vertical = [n for n in loops if n in VerticalLoop.names()]
        lateral = [n for n in loops if n in LateralLoop.names()]
        unknown = [n for n in loops if n not in LOOP_NAMES]
        if unknown:
            raise ValueError(f"unknown loop {unknown[0]!r}: use {', '.join(LOOP_NAMES)}")
        if len(vertical) > 1 or len(lateral) > 1:
            raise ValueError(
                "at most one vertical loop (altitude, flight_path, load_factor) and one "
                f"lateral loop (heading), got {', '.join(loops)}"
            )
        if not vertical and not lateral:
            return None
        return Guidance(
            vertical=vertical[0] if vertical else None, lateral=lateral[0] if lateral else None
        )

    def loops(self) -> tuple[str, ...]:
        """The loops' names (vertical first)."""
        return tuple(str(v) for v in (self.vertical, self.lateral) if v is not None)

    def mission_names(self) -> tuple[str, ...]:
        """The per-step mission inputs, in row order (vertical first)."""
        return tuple(MISSION_ROWS[v] for v in (self.vertical, self.lateral) if v is not None)

    @property
    def n_mission(self) -> int:
        return len(self.mission_names())

    def structure(self) -> Guidance:
        """The loops with default gains (the part that decides the compiled function)."""
        return replace(self, gains=GuidanceGains())

    def gain_names(self) -> tuple[str, ...]:
        return tuple(f"{GAIN_PREFIX}{n}" for n in GuidanceGains.names())

    def with_gains(self, values: dict) -> Guidance:
        """A copy with some gains replaced (names without the ``guidance_`` prefix)."""
        return replace(self, gains=self.gains.updated(values))


EVERY_LOOP = Guidance(vertical=VerticalLoop.ALTITUDE, lateral=LateralLoop.HEADING)
"""a guidance with a loop of each kind: its gains are every guidance's (the names do not depend
on the loops), so a spec's ``guidance_*`` gains are checked on it before the scenarios decide
which loops fly"""


def flight_path_angle(x):
    """gamma [rad] of the 13-state ``x``: sin(gamma) = hdot / V."""
    ca_, cb = ca.cos(x[X.ALPHA]), ca.cos(x[X.BETA])
    sa, sb = ca.sin(x[X.ALPHA]), ca.sin(x[X.BETA])
    sth, cth = ca.sin(x[X.THETA]), ca.cos(x[X.THETA])
    sph, cph = ca.sin(x[X.PHI]), ca.cos(x[X.PHI])
    s = ca_ * cb * sth - (sb * sph + cb * sa * cph) * cth
    return ca.asin(ca.fmin(ca.fmax(s, -1.0), 1.0))


def lift_coefficient(model: F16, x, surfaces, alpha):
    """C_L = cx sin(alpha) - cz cos(alpha) of the model at state ``x`` with alpha replaced by
    ``alpha`` (the other states and the surfaces [de, da, dr] as they are)."""
    p = model.params
    co = model.aero.coefficients(
        alpha, x[X.BETA], x[X.P], x[X.Q], x[X.R], x[X.VT],
        surfaces[0], surfaces[1], surfaces[2], p.xcg, p.b_ft, p.cbar_ft,
    )  # fmt: skip
    return co.cx * ca.sin(alpha) - co.cz * ca.cos(alpha)


def alpha_for_load_factor(model: F16, x, surfaces, n, alpha_ref):
    """The alpha command that gives load factor ``n`` [g] (module docstring: one Newton step
    of the model's lift from the reference ``alpha_ref``), inside the model's alpha range."""
    a = ca.SX.sym("alpha_guidance")
    cl_a = lift_coefficient(model, x, surfaces, a)
    slope_a = ca.jacobian(cl_a, a)
    cl, slope = ca.substitute([cl_a, slope_a], [a], [alpha_ref])
    p = model.params
    air = model.air_data(x[X.VT], x[X.ALT])
    thrust = model.thrust(x)
    cl_req = (n * p.mass_slug * p.g_ft_s2 - thrust * ca.sin(alpha_ref)) / (air.qbar * p.s_ft2)
    cmd = alpha_ref + (cl_req - cl) / ca.fmax(slope, MIN_LIFT_SLOPE_PER_RAD)
    lo, hi = model.aero.alpha_range_rad
    return ca.fmin(ca.fmax(cmd, lo + ALPHA_MARGIN_RAD), hi - ALPHA_MARGIN_RAD)


def load_factor_command(guidance: Guidance, gains: GuidanceGains, x, mission_row, bank, g: float):
    """The vertical loop's load factor [g] (altitude, flight-path or load-factor loop) in a
    bank command ``bank`` [rad], within [n_min, n_max]."""
    loop = guidance.vertical
    if loop is VerticalLoop.LOAD_FACTOR:
        n = mission_row
    else:
        gamma = flight_path_angle(x)
        vt = x[X.VT]
        if loop is VerticalLoop.ALTITUDE:
            climb = gains.altitude_per_s * (mission_row - x[X.ALT])
            s_max = ca.sin(gains.max_flight_path_rad)
            gamma_c = ca.asin(ca.fmin(ca.fmax(climb / vt, -s_max), s_max))
        else:
            gamma_c = mission_row
        cos_bank = ca.fmax(ca.cos(bank), MIN_COS_BANK)
        n = (ca.cos(gamma) + vt / g * gains.flight_path_per_s * (gamma_c - gamma)) / cos_bank
    return ca.fmin(ca.fmax(n, gains.min_load_factor_g), gains.max_load_factor_g)


def bank_command(gains: GuidanceGains, x, heading_cmd, g: float):
    """The heading loop's bank command [rad]: a coordinated turn at k_psi times the heading
    error (wrapped to +-pi), within +-phi_max."""
    err = heading_cmd - x[X.PSI]
    err = ca.atan2(ca.sin(err), ca.cos(err))
    bank = ca.atan(x[X.VT] * gains.heading_per_s * err / g)
    return ca.fmin(ca.fmax(bank, -gains.max_bank_rad), gains.max_bank_rad)


def guidance_commands(guidance: Guidance, gains: GuidanceGains, model: F16, x, surfaces,
                      mission, r, alpha_ref):  # fmt: skip
    """The commands [alpha, beta, phi] (3x1) to the command filter: the scenario's ``r`` with
    the channels the loops own replaced. ``x`` is the measured 13-state, ``surfaces`` the
    surfaces' positions, ``mission`` the step's mission inputs (``mission_names`` order),
    ``alpha_ref`` the filter's alpha reference; ``gains`` may hold expressions."""
    g = model.params.g_ft_s2
    alpha, beta, phi = r[0], r[1], r[2]
    if guidance.lateral is LateralLoop.HEADING:
        phi = bank_command(gains, x, mission[guidance.n_mission - 1], g)
    if guidance.vertical is not None:
        n = load_factor_command(guidance, gains, x, mission[0], phi, g)
        alpha = alpha_for_load_factor(model, x, surfaces, n, alpha_ref)
    return ca.vertcat(alpha, beta, phi)


__all__ = [
    "EVERY_LOOP",
    "GAIN_PREFIX",
    "LOOP_NAMES",
    "MISSION_ROWS",
    "Guidance",
    "GuidanceGains",
    "LateralLoop",
    "VerticalLoop",
    "alpha_for_load_factor",
    "bank_command",
    "flight_path_angle",
    "guidance_commands",
    "lift_coefficient",
    "load_factor_command",
]
