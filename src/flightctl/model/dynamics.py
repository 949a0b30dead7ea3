"""Flat-Earth six-degree-of-freedom F-16 equations (Stevens & Lewis subroutine F).

State ``[vt, alpha, beta, phi, theta, psi, p, q, r, north, east, alt, power]`` and input
``[throttle, elevator, aileron, rudder]`` (see ``flightctl.model.state``); the 12th state is
altitude, so its derivative is positive climbing. The translational equations are written in body
velocities u, v, w and converted to (vt, alpha, beta) rates, as in the book, which is what makes
the controller's affine split (written in the paper's form) an independent check of this file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from flightctl.model.aero.base import AeroModel
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.engine import Engine, power_rate, tgear
from flightctl.model.params import F16Params, f16_params
from flightctl.model.state import NU, NX, U, X


@dataclass(frozen=True)
class AirData:
    """Air data at the current state."""

    rho: object
    """density [slug/ft^3]"""
    mach: object
    """Mach number [-]"""
    qbar: object
    """dynamic pressure [lbf/ft^2]"""


@dataclass(frozen=True)
class F16:
    """The F-16 plant: aerodynamics, atmosphere, engine and rigid-body parameters.

    ``aero`` is ``MorelliAero()`` (the paper's) or ``TableAero()`` (Stevens & Lewis tables).
    """

    aero: AeroModel = field(default_factory=MorelliAero)
    atmosphere: object = field(default_factory=US1976)
    params: F16Params = field(default_factory=f16_params)
    engine: Engine = field(default_factory=Engine)

    def air_data(self, vt, alt) -> AirData:
        """Density, Mach number and dynamic pressure at airspeed ``vt`` [ft/s] and ``alt`` [ft]."""
        rho = self.atmosphere.density(alt)
        return AirData(
            rho=rho, mach=vt / self.atmosphere.speed_of_sound(alt), qbar=0.5 * rho * vt**2
        )

    def coefficients(self, x, u):
        """Aerodynamic coefficients (``AeroCoefficients``) at state ``x`` and input ``u``."""
        p = self.params
        return self.aero.coefficients(
            x[X.ALPHA], x[X.BETA], x[X.P], x[X.Q], x[X.R], x[X.VT],
            u[U.ELEVATOR], u[U.AILERON], u[U.RUDDER], p.xcg, p.b_ft, p.cbar_ft,
        )  # fmt: skip

    def thrust(self, x):
        """Engine thrust [lbf] at state ``x``."""
        air = self.air_data(x[X.VT], x[X.ALT])
        return self.engine.thrust(x[X.POWER], x[X.ALT], air.mach)

    def derivative(self, x, u):
        """Time derivative of the 13 states; works on CasADi SX/MX/DM and NumPy vectors."""
        return state_derivative(x, u, self)

    @cached_property
    def derivative_function(self) -> ca.Function:
        """``f(x[13], u[4]) -> xdot[13]`` as a CasADi SX function (evaluate, differentiate,
        generate C)."""
        x = ca.SX.sym("x", NX)
        u = ca.SX.sym("u", NU)
        return ca.Function("f16_xdot", [x, u], [state_derivative(x, u, self)], ["x", "u"], ["xdot"])


def state_derivative(x, u, plant: F16):
    """Stevens & Lewis flat-Earth equations of motion of the F-16."""
    p_ = plant.params
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = p_.c
    vt, alpha, beta = x[X.VT], x[X.ALPHA], x[X.BETA]
    phi, theta, psi = x[X.PHI], x[X.THETA], x[X.PSI]
    p, q, r = x[X.P], x[X.Q], x[X.R]
    alt, power = x[X.ALT], x[X.POWER]
    throttle = u[U.THROTTLE]

    air = plant.air_data(vt, alt)
    power_dot = power_rate(power, tgear(throttle))
    thrust = plant.engine.thrust(power, alt, air.mach)
    co = plant.coefficients(x, u)

    cbta = ca.cos(beta)
    uu = vt * ca.cos(alpha) * cbta
    vv = vt * ca.sin(beta)
    ww = vt * ca.sin(alpha) * cbta
    sth, cth = ca.sin(theta), ca.cos(theta)
    sph, cph = ca.sin(phi), ca.cos(phi)
    spsi, cpsi = ca.sin(psi), ca.cos(psi)
    qs = air.qbar * p_.s_ft2
    qsb = qs * p_.b_ft
    g = p_.g_ft_s2

    # Forces: aerodynamic plus thrust along body x.
    ax = (qs * co.cx + thrust) / p_.mass_slug
    ay = qs * co.cy / p_.mass_slug
    az = qs * co.cz / p_.mass_slug
    udot = r * vv - q * ww - g * sth + ax
    vdot = p * ww - r * uu + g * cth * sph + ay
    wdot = q * uu - p * vv + g * cth * cph + az
    dum = uu * uu + ww * ww
    vt_dot = (uu * udot + vv * vdot + ww * wdot) / vt
    alpha_dot = (uu * wdot - ww * udot) / dum
    beta_dot = (vt * vdot - vv * vt_dot) * cbta / dum

    # Kinematics.
    phi_dot = p + (sth / cth) * (q * sph + r * cph)
    theta_dot = q * cph - r * sph
    psi_dot = (q * sph + r * cph) / cth

    # Moments, with the engine's angular momentum hx along body x.
    hx = p_.hx_slug_ft2_s
    roll, pitch, yaw = qsb * co.cl, qs * p_.cbar_ft * co.cm, qsb * co.cn
    p_dot = (c2 * p + c1 * r + c4 * hx) * q + c3 * roll + c4 * yaw
    q_dot = (c5 * p - c7 * hx) * r + c6 * (r * r - p * p) + c7 * pitch
    r_dot = (c8 * p - c2 * r + c9 * hx) * q + c4 * roll + c9 * yaw

    # Navigation (north, east, altitude up).
    t1, t2, t3 = sph * cth, cph * sth, sph * spsi
    north_dot = uu * cth * cpsi + vv * (sph * cpsi * sth - cph * spsi) + ww * (t2 * cpsi + t3)
    east_dot = uu * cth * spsi + vv * (t3 * sth + cph * cpsi) + ww * (t2 * spsi - sph * cpsi)
    alt_dot = uu * sth - vv * t1 - ww * cph * cth

    out = [
        vt_dot,
        alpha_dot,
        beta_dot,
        phi_dot,
        theta_dot,
        psi_dot,
        p_dot,
        q_dot,
        r_dot,
        north_dot,
        east_dot,
        alt_dot,
        power_dot,
    ]
    if isinstance(x, (ca.SX, ca.MX)) or isinstance(u, (ca.SX, ca.MX)):
        return ca.vertcat(*out)
    return np.array([float(v) for v in out])
