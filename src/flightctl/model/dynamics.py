"""Flat-Earth six-degree-of-freedom F-16 equations (Stevens & Lewis subroutine F).

State ``[vt, alpha, beta, phi, theta, psi, p, q, r, north, east, alt, power]`` and input
``[throttle, elevator, aileron, rudder]`` (see ``flightctl.model.state``); the 12th state is
altitude, so its derivative is positive climbing. The translational equations are written in body
velocities u, v, w and converted to (vt, alpha, beta) rates, as in the book, which is what makes
the controller's affine split (written in the paper's form) an independent check of this file.

Wind (``AirMotion``). The states vt, alpha, beta are the velocity relative to the air mass's mean
motion W (a steady wind and its shear, ``flightctl.model.wind``), V_air = V_inertial - W, in body
axes. Differentiating in the body frame, the omega x W terms cancel and the translational
equations are the still-air ones less the wind's inertial acceleration C_bn dW_ned/dt, with
dW_ned/dt = dW_ned/dh * h_dot along the flight path; the position moves with V_air + W. So a
steady uniform wind changes only the navigation, and the equations without ``air`` are today's,
operation for operation. Turbulence and discrete gusts (velocity g in body axes, rates p_g, q_g,
r_g) are a part of the air mass that the states do not follow (they have no smooth derivative):
forces and moments are evaluated at the air data of V_air - g and at the rates p - p_g, q - q_g,
r - r_g, as in MIL-F-8785C.

Loss of control effectiveness (``surface_loss``): a surface that has lost the fraction l of its
effectiveness produces (1 - l) of its aerodynamic increment, C = C(delta) - l (C(delta) -
C(delta with that surface at 0)), on every force and moment coefficient.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from flightctl.model.aero.base import AeroCoefficients, AeroModel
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
class AirMotion:
    """The air mass's motion at the aircraft (each entry a 3-vector, or None for zero)."""

    wind_ned: object = None
    """mean wind (north, east, down) [ft/s]"""
    wind_ned_per_ft: object = None
    """its change per foot of altitude d(wind_ned)/dh [1/s] (the shear)"""
    gust_body: object = None
    """turbulence and discrete gusts (u, v, w) in body axes [ft/s]"""
    gust_rates: object = None
    """the turbulence's angular rates (p_g, q_g, r_g) [rad/s]"""

    def vector(self):
        """The four entries one after the other, zeros for None (``N_AIR_MOTION`` long): the
        record a run keeps of the air its plant flew in (``AirMotion.of_vector``)."""
        parts = (self.wind_ned, self.wind_ned_per_ft, self.gust_body, self.gust_rates)
        return ca.vertcat(*(ca.SX.zeros(3) if v is None else v for v in parts))

    @staticmethod
    def of_vector(v) -> AirMotion:
        """The motion of a ``vector()`` (every entry given; zeros change nothing, bit for bit:
        ``air_relative``)."""
        return AirMotion(v[0:3], v[3:6], v[6:9], v[9:12])


N_AIR_MOTION = 12
"""entries of ``AirMotion.vector``"""


def _body_velocity(x):
    cbta = ca.cos(x[X.BETA])
    vt = x[X.VT]
    return vt * ca.cos(x[X.ALPHA]) * cbta, vt * ca.sin(x[X.BETA]), vt * ca.sin(x[X.ALPHA]) * cbta


def air_relative(x, air: AirMotion | None):
    """(vt, alpha, beta, p, q, r) the aerodynamics see at state ``x``: relative to the whole air
    mass, gusts included (the states themselves without ``air.gust_body``)."""
    p, q, r = x[X.P], x[X.Q], x[X.R]
    if air is None or (air.gust_body is None and air.gust_rates is None):
        return x[X.VT], x[X.ALPHA], x[X.BETA], p, q, r
    vt, alpha, beta = x[X.VT], x[X.ALPHA], x[X.BETA]
    if air.gust_body is not None:
        # Written as changes of the states' air data, so that a zero gust changes nothing,
        # bit for bit (each difference is then exactly 0).
        # The angle changes come from one atan2 and one asin (the sine of a difference), not
        # two of each: transcendental functions are the costly part of the step.
        uu, vv, ww = _body_velocity(x)
        g = air.gust_body
        ua, va, wa = uu - g[0], vv - g[1], ww - g[2]
        xz_g, xz_0 = ua * ua + wa * wa, uu * uu + ww * ww
        vt_g, vt_0 = ca.sqrt(xz_g + va * va), ca.sqrt(xz_0 + vv * vv)
        alpha = alpha + ca.atan2(uu * wa - ww * ua, uu * ua + ww * wa)
        beta = beta + ca.asin((va * ca.sqrt(xz_0) - ca.sqrt(xz_g) * vv) / (vt_g * vt_0))
        vt = vt + (vt_g - vt_0)
    if air.gust_rates is not None:
        gr = air.gust_rates
        p, q, r = p - gr[0], q - gr[1], r - gr[2]
    return vt, alpha, beta, p, q, r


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
        surfaces = (u[U.ELEVATOR], u[U.AILERON], u[U.RUDDER])
        return _coefficients(self, air_relative(x, None), surfaces)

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


def lost_increments(co, surfaces, surface_loss, coefficients_at) -> AeroCoefficients:
    """The coefficients ``co`` at the surface positions ``surfaces`` with each surface's
    increment reduced by its lost fraction (``surface_loss``, None entries: intact), C =
    C(delta) - l (C(delta) - C(delta with that surface at 0)); ``coefficients_at(positions)``
    evaluates the aerodynamics at other positions (any plant's: flat or round Earth)."""
    out = list(co)
    for i, loss in enumerate(surface_loss):
        if loss is None:
            continue
        off = list(surfaces)
        off[i] = 0.0
        c0 = coefficients_at(off)
        out = [c - loss * (full - zero) for c, full, zero in zip(out, co, c0)]
    return AeroCoefficients(*out)


def _coefficients(plant: F16, air_state, surfaces):
    vt, alpha, beta, p, q, r = air_state
    pp = plant.params
    return plant.aero.coefficients(
        alpha, beta, p, q, r, vt, surfaces[0], surfaces[1], surfaces[2], pp.xcg, pp.b_ft, pp.cbar_ft
    )


def aerodynamics(x, u, plant: F16, air: AirMotion | None = None, surface_loss=None):
    """(air data, ``AeroCoefficients``) that the forces and moments of ``state_derivative`` are
    evaluated at: relative to the whole air mass ``air`` (gusts included), each surface's
    increment less its lost fraction ``surface_loss`` (module docstring). The accelerometer
    reads the same (``flightctl.analysis.accelerations``)."""
    air_state = air_relative(x, air)  # the states themselves without gusts
    data = plant.air_data(air_state[0], x[X.ALT])
    surfaces = (u[U.ELEVATOR], u[U.AILERON], u[U.RUDDER])
    co = _coefficients(plant, air_state, surfaces)
    if surface_loss is not None and any(v is not None for v in surface_loss):
        co = lost_increments(
            co, surfaces, surface_loss, lambda off: _coefficients(plant, air_state, off)
        )
    return data, co


def state_derivative(x, u, plant: F16, air: AirMotion | None = None, surface_loss=None):
    """Stevens & Lewis flat-Earth equations of motion of the F-16; ``air`` the air mass's
    motion, ``surface_loss`` the lost fraction of (elevator, aileron, rudder) effectiveness
    (None entries: intact), as in the module docstring. Without them, the book's equations,
    operation for operation."""
    p_ = plant.params
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = p_.c
    vt, alpha, beta = x[X.VT], x[X.ALPHA], x[X.BETA]
    phi, theta, psi = x[X.PHI], x[X.THETA], x[X.PSI]
    p, q, r = x[X.P], x[X.Q], x[X.R]
    alt, power = x[X.ALT], x[X.POWER]
    throttle = u[U.THROTTLE]

    data, co = aerodynamics(x, u, plant, air, surface_loss)
    power_dot = power_rate(power, tgear(throttle))
    thrust = plant.engine.thrust(power, alt, data.mach)

    cbta = ca.cos(beta)
    uu = vt * ca.cos(alpha) * cbta
    vv = vt * ca.sin(beta)
    ww = vt * ca.sin(alpha) * cbta
    sth, cth = ca.sin(theta), ca.cos(theta)
    sph, cph = ca.sin(phi), ca.cos(phi)
    spsi, cpsi = ca.sin(psi), ca.cos(psi)
    qs = data.qbar * p_.s_ft2
    qsb = qs * p_.b_ft
    g = p_.g_ft_s2
    t1, t2, t3 = sph * cth, cph * sth, sph * spsi

    # Navigation (north, east, altitude up), relative to the air mass.
    north_dot = uu * cth * cpsi + vv * (sph * cpsi * sth - cph * spsi) + ww * (t2 * cpsi + t3)
    east_dot = uu * cth * spsi + vv * (t3 * sth + cph * cpsi) + ww * (t2 * spsi - sph * cpsi)
    alt_dot = uu * sth - vv * t1 - ww * cph * cth
    if air is not None and air.wind_ned is not None:
        w = air.wind_ned
        north_dot, east_dot, alt_dot = north_dot + w[0], east_dot + w[1], alt_dot - w[2]

    # Forces: aerodynamic plus thrust along body x.
    ax = (qs * co.cx + thrust) / p_.mass_slug
    ay = qs * co.cy / p_.mass_slug
    az = qs * co.cz / p_.mass_slug
    udot = r * vv - q * ww - g * sth + ax
    vdot = p * ww - r * uu + g * cth * sph + ay
    wdot = q * uu - p * vv + g * cth * cph + az
    if air is not None and air.wind_ned_per_ft is not None:
        # The wind's inertial acceleration along the flight path, C_bn dW_ned/dh h_dot.
        a = [air.wind_ned_per_ft[i] * alt_dot for i in range(3)]
        udot = udot - (cth * cpsi * a[0] + cth * spsi * a[1] - sth * a[2])
        vdot = vdot - (
            (sph * sth * cpsi - cph * spsi) * a[0] + (t3 * sth + cph * cpsi) * a[1] + t1 * a[2]
        )
        wdot = wdot - ((t2 * cpsi + t3) * a[0] + (t2 * spsi - sph * cpsi) * a[1] + cph * cth * a[2])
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
