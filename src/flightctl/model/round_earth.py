"""Six-degree-of-freedom equations of motion over a round, rotating Earth, in inertial axes.

State (``RX``): ECI position [ft] and velocity [ft/s] of the c.g., the quaternion that rotates
ECI into body axes (scalar first), the body rates relative to inertial space [rad/s], the
Earth's rotation angle since t = 0 [rad] (ECEF = ECI turned by it about z), and the engine's
power [percent] when the propulsion has a state. Input: ``[throttle, elevator, aileron,
rudder]`` as on the flat Earth (``flightctl.model.state.U``).

    r' = v,   v' = C_ib F / m + g_J2(r),   q' = q (x) (0, w_bi) / 2 + k (1 - |q|^2) q,
    J w_bi' = M - w_bi x (J w_bi + h),   theta_E' = omega

The air-relative velocity is the velocity relative to the rotating Earth, v - omega x r, less
the mean wind at the aircraft (``wind_ned``: zero by default); the aero damping sees the body
rates relative to the Earth. The states being inertial, a wind's shear needs no term of its own:
the aerodynamics meet the wind of the altitude flown. Turbulence and discrete gusts (``gust``:
velocity g in body axes and rates p_g, q_g, r_g) are a part of the air mass that the 13-state
equivalent does not follow, as on the flat Earth: forces and moments are evaluated at the air
data of V_air - g and at the rates relative to the Earth less (p_g, q_g, r_g). Geodetic
latitude, longitude and altitude are WGS-84 (``flightctl.model.geodesy``); the atmosphere is
read at the geodetic altitude.

``measured`` gives the 13-state equivalent of the flat-Earth vector the controllers and metrics
read: airspeed, alpha, beta, Euler angles of the body relative to local NED, body rates
relative to NED (which obey the flat-Earth Euler kinematics), north and east of ``origin`` in
its tangent plane, altitude and power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property
from typing import NamedTuple

import casadi as ca
import numpy as np

from flightctl.model.aero.base import AeroModel
from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import lost_increments
from flightctl.model.geodesy import Earth, wgs84
from flightctl.model.nesc_f16 import DaveMLPropulsion, nesc_params
from flightctl.model.params import F16Params
from flightctl.model.state import NX, U

QUATERNION_GAIN = 1.0
"""k of the quaternion-norm correction [1/s]: the norm's error decays at this rate"""


class RX(IntEnum):
    """Index of each round-Earth state."""

    PX = 0
    PY = 1
    PZ = 2
    VX = 3
    VY = 4
    VZ = 5
    Q0 = 6
    Q1 = 7
    Q2 = 8
    Q3 = 9
    P = 10
    Q = 11
    R = 12
    EARTH_ANGLE = 13
    POWER = 14
    """present only when the propulsion has a state"""


RAW_NAMES = (
    "px_eci_ft", "py_eci_ft", "pz_eci_ft", "vx_eci_fps", "vy_eci_fps", "vz_eci_fps",
    "q0", "q1", "q2", "q3", "p_wrt_eci_rps", "q_wrt_eci_rps", "r_wrt_eci_rps",
    "earth_angle_rad", "power",
)  # fmt: skip
"""names (with units) of the round-Earth states, ``RX`` order"""


def _vec(*xs):
    return ca.vertcat(*xs)


def dcm_from_quaternion(q):
    """C_bi (ECI components -> body components) of the unit quaternion ``q`` (scalar first)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(q0**2 + q1**2 - q2**2 - q3**2, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2)),
        ca.horzcat(2 * (q1 * q2 - q0 * q3), q0**2 - q1**2 + q2**2 - q3**2, 2 * (q2 * q3 + q0 * q1)),
        ca.horzcat(2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), q0**2 - q1**2 - q2**2 + q3**2),
    )


def quaternion_from_dcm(c: np.ndarray) -> np.ndarray:
    """The unit quaternion (scalar first, q0 >= 0) of a rotation matrix (Shepperd's method)."""
    c = np.asarray(c, dtype=float)
    tr = np.trace(c)
    cands = np.array([1 + tr, 1 + 2 * c[0, 0] - tr, 1 + 2 * c[1, 1] - tr, 1 + 2 * c[2, 2] - tr])
    i = int(np.argmax(cands))
    q = np.empty(4)
    q[i] = 0.5 * math.sqrt(cands[i])
    f = 0.25 / q[i]
    if i == 0:
        q[1], q[2], q[3] = f * (c[1, 2] - c[2, 1]), f * (c[2, 0] - c[0, 2]), f * (c[0, 1] - c[1, 0])
    elif i == 1:
        q[0], q[2], q[3] = f * (c[1, 2] - c[2, 1]), f * (c[0, 1] + c[1, 0]), f * (c[2, 0] + c[0, 2])
    elif i == 2:
        q[0], q[1], q[3] = f * (c[2, 0] - c[0, 2]), f * (c[0, 1] + c[1, 0]), f * (c[1, 2] + c[2, 1])
    else:
        q[0], q[1], q[2] = f * (c[0, 1] - c[1, 0]), f * (c[2, 0] + c[0, 2]), f * (c[1, 2] + c[2, 1])
    return q if q[0] >= 0 else -q


def quaternion_from_euler(phi, theta, psi):
    """The quaternion (scalar first) of 3-2-1 Euler angles [rad]: ``dcm_from_quaternion`` of it
    is ``dcm_from_euler``."""
    cf, sf = ca.cos(phi / 2), ca.sin(phi / 2)
    ct, st = ca.cos(theta / 2), ca.sin(theta / 2)
    cp, sp = ca.cos(psi / 2), ca.sin(psi / 2)
    return ca.vertcat(
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


def quaternion_product(a, b):
    """Hamilton product a (x) b (scalar first); ``dcm_from_quaternion(a (x) b)`` is
    ``dcm_from_quaternion(b) @ dcm_from_quaternion(a)``: rotate by a, then by b."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    return ca.vertcat(
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


def dcm_from_euler(phi, theta, psi):
    """C_bn (NED components -> body components) of 3-2-1 Euler angles [rad]."""
    cf, sf = ca.cos(phi), ca.sin(phi)
    ct, st = ca.cos(theta), ca.sin(theta)
    cp, sp = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(ct * cp, ct * sp, -st),
        ca.horzcat(sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct),
        ca.horzcat(cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct),
    )


class Kinematics(NamedTuple):
    """Navigation and air-data quantities of a round-Earth state (expressions)."""

    lat: object
    """geodetic latitude [rad]"""
    lon: object
    """geographic longitude [rad], in (-pi, pi]"""
    alt: object
    """height above the WGS-84 ellipsoid [ft]"""
    c_bi: object
    """ECI -> body rotation"""
    c_ni: object
    """ECI -> local NED rotation"""
    c_bn: object
    """NED -> body rotation"""
    v_ned: object
    """velocity relative to the Earth in NED [ft/s]"""
    euler: tuple
    """(phi, theta, psi) of the body relative to NED [rad]"""
    w_bi: object
    """body rates relative to inertial space, body axes [rad/s]"""
    w_be: object
    """body rates relative to the Earth, body axes [rad/s]"""
    w_bn: object
    """body rates relative to local NED, body axes [rad/s]"""
    v_air_body: object
    """air-relative velocity in body axes [ft/s]"""
    vt: object
    """true airspeed [ft/s]"""
    alpha: object
    """angle of attack [rad]"""
    beta: object
    """sideslip [rad]"""


@dataclass(frozen=True)
class RoundEarthF16:
    """An F-16 over the rotating WGS-84 Earth (default: the DAVE-ML F-16 of NASA's cases)."""

    aero: AeroModel = field(default_factory=DaveMLAero)
    """aerodynamics (coefficients about the c.g.)"""
    params: F16Params = field(default_factory=nesc_params)
    """mass, inertia, geometry, c.g. and engine angular momentum (``g_ft_s2`` unused)"""
    propulsion: object = field(default_factory=DaveMLPropulsion)
    """thrust model: ``DaveMLPropulsion`` (no lag) or ``LaggedEngine`` (a power state)"""
    atmosphere: object = field(default_factory=lambda: US1976(geometric=True))
    """atmosphere, read at the geodetic altitude"""
    earth: Earth = field(default_factory=wgs84)
    """the ellipsoid, its rotation and J2 gravitation"""
    origin_deg: tuple[float, float] = (0.0, 0.0)
    """(latitude, longitude) [deg] of the tangent plane whose north and east ``measured``
    reports"""

    name = "round-earth"

    @cached_property
    def n_states(self) -> int:
        """length of the state vector"""
        return RX.EARTH_ANGLE + 1 + self.propulsion.n_states

    # -- kinematics -------------------------------------------------------------------------
    def kinematics(self, x, wind_ned=None) -> Kinematics:
        """Navigation and air data of state ``x`` (``wind_ned``: air velocity relative to the
        Earth in NED [ft/s], None for still air)."""
        e = self.earth
        r = x[RX.PX : RX.PZ + 1]
        v = x[RX.VX : RX.VZ + 1]
        q = x[RX.Q0 : RX.Q3 + 1]
        w_bi = x[RX.P : RX.R + 1]
        lat, lon_i, alt = e.ecef_to_geodetic(r[0], r[1], r[2])
        lon = ca.atan2(ca.sin(lon_i - x[RX.EARTH_ANGLE]), ca.cos(lon_i - x[RX.EARTH_ANGLE]))
        c_bi = dcm_from_quaternion(q / ca.norm_2(q))
        c_ni = e.ned_axes(lat, lon_i)
        c_bn = c_bi @ c_ni.T
        w_e = _vec(0.0, 0.0, e.omega_rad_s)
        v_rel = v - ca.cross(w_e, r)
        v_ned = c_ni @ v_rel
        v_air_ned = v_ned if wind_ned is None else v_ned - wind_ned
        v_air = c_bn @ v_air_ned
        # NED's rotation: the Earth's plus the transport rate of the velocity over the ellipsoid
        m_rad, n_rad = e.radii(lat)
        w_ne = _vec(
            v_ned[1] / (n_rad + alt),
            -v_ned[0] / (m_rad + alt),
            -v_ned[1] * ca.tan(lat) / (n_rad + alt),
        )
        w_ei_n = c_ni @ w_e
        w_be = w_bi - c_bi @ w_e
        w_bn = w_bi - c_bn @ (w_ei_n + w_ne)
        phi = ca.atan2(c_bn[1, 2], c_bn[2, 2])
        theta = -ca.asin(ca.fmin(ca.fmax(c_bn[0, 2], -1.0), 1.0))
        psi = ca.atan2(c_bn[0, 1], c_bn[0, 0])
        uu, vv, ww = v_air[0], v_air[1], v_air[2]
        vt = ca.sqrt(uu * uu + vv * vv + ww * ww)
        return Kinematics(
            lat=lat, lon=lon, alt=alt, c_bi=c_bi, c_ni=c_ni, c_bn=c_bn, v_ned=v_ned,
            euler=(phi, theta, psi), w_bi=w_bi, w_be=w_be, w_bn=w_bn, v_air_body=v_air,
            vt=vt, alpha=ca.atan2(ww, uu), beta=ca.asin(vv / vt),
        )  # fmt: skip

    # -- forces -----------------------------------------------------------------------------
    def forces_moments(self, x, u, kin: Kinematics, surface_loss=None, gust=None):
        """(aero force, aero moment about the c.g., thrust) in body axes [lbf, ft lbf, lbf],
        and the air data (rho [slug/ft^3], sound speed [ft/s], qbar [lbf/ft^2]); each surface's
        increment less its lost fraction ``surface_loss`` (None entries: intact,
        ``flightctl.model.dynamics.lost_increments``); in the gusts ``gust`` = (velocity (u, v,
        w) in body axes [ft/s], rates (p, q, r) [rad/s]) (None: none)."""
        p_ = self.params
        vt, alpha, beta = kin.vt, kin.alpha, kin.beta
        rates = kin.w_be
        if gust is not None:
            g_body, g_rates = gust
            ua, va, wa = (kin.v_air_body[i] - g_body[i] for i in range(3))
            vt = ca.sqrt(ua * ua + va * va + wa * wa)
            alpha, beta = ca.atan2(wa, ua), ca.asin(va / vt)
            rates = rates - _vec(*[g_rates[i] for i in range(3)])
        rho = self.atmosphere.density(kin.alt)
        a = self.atmosphere.speed_of_sound(kin.alt)
        qbar = 0.5 * rho * vt**2
        mach = vt / a

        def coefficients_at(surfaces):
            return self.aero.coefficients(
                alpha, beta, rates[0], rates[1], rates[2], vt,
                surfaces[0], surfaces[1], surfaces[2], p_.xcg, p_.b_ft, p_.cbar_ft,
            )  # fmt: skip

        surfaces = (u[U.ELEVATOR], u[U.AILERON], u[U.RUDDER])
        co = coefficients_at(surfaces)
        if surface_loss is not None and any(v is not None for v in surface_loss):
            co = lost_increments(co, surfaces, surface_loss, coefficients_at)
        qs = qbar * p_.s_ft2
        force = _vec(qs * co.cx, qs * co.cy, qs * co.cz)
        moment = _vec(qs * p_.b_ft * co.cl, qs * p_.cbar_ft * co.cm, qs * p_.b_ft * co.cn)
        thrust = self.propulsion.thrust(self._engine(x), u[U.THROTTLE], kin.alt, mach)
        return force, moment, thrust, (rho, a, qbar)

    def _engine(self, x):
        n = self.propulsion.n_states
        return [x[RX.POWER + i] for i in range(n)]

    # -- equations of motion ----------------------------------------------------------------
    def derivative(self, x, u, wind_ned=None, surface_loss=None, gust=None):
        """d/dt of the state; works on SX/MX and on NumPy vectors (then returns NumPy);
        ``wind_ned``: the mean wind at the aircraft (NED [ft/s]; None: still air);
        ``surface_loss``: the lost fraction of (elevator, aileron, rudder) effectiveness (None
        entries: intact) and ``gust`` the gusts' (velocity, rates) (``forces_moments``)."""
        symbolic = any(isinstance(v, (ca.SX, ca.MX)) for v in (x, u))
        if not symbolic:
            x, u = ca.DM(np.asarray(x, dtype=float)), ca.DM(np.asarray(u, dtype=float))
        kin = self.kinematics(x, wind_ned)
        force, moment, thrust, _ = self.forces_moments(x, u, kin, surface_loss, gust)
        out = ca.vertcat(
            self.rigid_body_rates(x, force + _vec(thrust, 0.0, 0.0), moment, kin.c_bi),
            *self.propulsion.rates(self._engine(x), u[U.THROTTLE]),
        )
        return out if symbolic else np.asarray(out, dtype=float).ravel()

    def rigid_body_rates(self, x, force, moment, c_bi=None):
        """d/dt of the rigid-body states (``RX.PX`` .. ``RX.EARTH_ANGLE``) under a body-axis
        force [lbf] and moment about the c.g. [ft lbf] besides gravitation."""
        p_ = self.params
        r = x[RX.PX : RX.PZ + 1]
        q = x[RX.Q0 : RX.Q3 + 1]
        if c_bi is None:
            c_bi = dcm_from_quaternion(q / ca.norm_2(q))
        gx, gy, gz = self.earth.gravitation(r[0], r[1], r[2])
        v_dot = c_bi.T @ force / p_.mass_slug + _vec(gx, gy, gz)
        p, qq, rr = x[RX.P], x[RX.Q], x[RX.R]
        c1, c2, c3, c4, c5, c6, c7, c8, c9 = p_.c
        hx = p_.hx_slug_ft2_s
        roll, pitch, yaw = moment[0], moment[1], moment[2]
        # Euler's equations for the rates relative to inertial space (S&L's c1..c9 form)
        p_dot = (c2 * p + c1 * rr + c4 * hx) * qq + c3 * roll + c4 * yaw
        q_dot = (c5 * p - c7 * hx) * rr + c6 * (rr * rr - p * p) + c7 * pitch
        r_dot = (c8 * p - c2 * rr + c9 * hx) * qq + c4 * roll + c9 * yaw
        omega = ca.vertcat(
            ca.horzcat(0.0, -p, -qq, -rr),
            ca.horzcat(p, 0.0, rr, -qq),
            ca.horzcat(qq, -rr, 0.0, p),
            ca.horzcat(rr, qq, -p, 0.0),
        )
        quat_dot = 0.5 * omega @ q + QUATERNION_GAIN * (1.0 - ca.sumsqr(q)) * q
        return ca.vertcat(
            x[RX.VX : RX.VZ + 1], v_dot, quat_dot, p_dot, q_dot, r_dot, self.earth.omega_rad_s
        )

    @cached_property
    def derivative_function(self) -> ca.Function:
        """``f(x, u) -> xdot`` as a CasADi SX function."""
        x = ca.SX.sym("x", self.n_states)
        u = ca.SX.sym("u", len(U))
        return ca.Function(
            "round_earth_xdot", [x, u], [self.derivative(x, u)], ["x", "u"], ["xdot"]
        )

    # -- what the controllers see -----------------------------------------------------------
    def measured(self, x, throttle, wind_ned=None):
        """The 13-state flat-Earth equivalent (``flightctl.model.state.X`` order) of ``x``;
        ``throttle`` is the throttle applied (the power entry of an engine without state)."""
        kin = self.kinematics(x, wind_ned)
        phi, theta, psi = kin.euler
        north, east = self.tangent_position(x)
        power = self.propulsion.power(self._engine(x), throttle)
        return ca.vertcat(
            kin.vt, kin.alpha, kin.beta, phi, theta, psi,
            kin.w_bn[0], kin.w_bn[1], kin.w_bn[2], north, east, kin.alt, power,
        )  # fmt: skip

    def ecef(self, x):
        """ECEF position [ft] of state ``x``."""
        th = x[RX.EARTH_ANGLE]
        c, s = ca.cos(th), ca.sin(th)
        px, py = x[RX.PX], x[RX.PY]
        return c * px + s * py, -s * px + c * py, x[RX.PZ]

    def tangent_position(self, x):
        """(north, east) [ft] of ``x`` in the tangent plane at ``origin_deg`` (height 0)."""
        lat0, lon0 = (math.radians(v) for v in self.origin_deg)
        o = ca.DM([float(v) for v in self.earth.geodetic_to_ecef(lat0, lon0, 0.0)])
        c = ca.DM(self.earth.ned_axes(lat0, lon0))
        d = _vec(*self.ecef(x)) - o
        return c[0, :] @ d, c[1, :] @ d

    # -- initial states ---------------------------------------------------------------------
    def state_expr(self, lat, lon, alt_ft, v_ned, euler, w_bn=(0.0, 0.0, 0.0), power=None):
        """The state at t = 0 (ECI = ECEF) of a geodetic position [rad, rad, ft], a velocity
        relative to the Earth in NED [ft/s], Euler angles relative to NED [rad] and body rates
        relative to NED [rad/s]; ``power`` [percent] for an engine with a state. Works on
        symbols (the round-Earth trim differentiates through it)."""
        e = self.earth
        r = _vec(*e.geodetic_to_ecef(lat, lon, alt_ft))
        c_ne = e.ned_axes(lat, lon)  # ECEF (= ECI at t = 0) -> NED
        v_ned = _vec(*[v_ned[i] for i in range(3)])
        w_e = _vec(0.0, 0.0, e.omega_rad_s)
        v = c_ne.T @ v_ned + ca.cross(w_e, r)
        q_bn = quaternion_from_euler(*euler)
        q_bi = quaternion_product(quaternion_from_euler(0.0, -lat - math.pi / 2, lon), q_bn)
        c_bn = dcm_from_euler(*euler)
        m_rad, n_rad = e.radii(lat)
        w_ne = _vec(
            v_ned[1] / (n_rad + alt_ft),
            -v_ned[0] / (m_rad + alt_ft),
            -v_ned[1] * ca.tan(lat) / (n_rad + alt_ft),
        )
        w_bi = _vec(*[w_bn[i] for i in range(3)]) + c_bn @ (c_ne @ w_e + w_ne)
        parts = [r, v, q_bi, w_bi, 0.0]
        if self.propulsion.n_states:
            if power is None:
                raise ValueError("an engine with a power state needs the initial power")
            parts.append(power)
        return ca.vertcat(*parts)

    def state_from(self, lat, lon, alt_ft, v_ned, euler, w_bn=(0.0, 0.0, 0.0), power=None):
        """``state_expr`` at numbers, as a NumPy vector."""
        return np.asarray(
            ca.DM(self.state_expr(lat, lon, alt_ft, v_ned, euler, w_bn, power)), dtype=float
        ).ravel()

    def state_from_measured(self, x13, lat, lon, wind_ned=None) -> np.ndarray:
        """The state at t = 0 at (``lat``, ``lon``) [rad] whose 13-state equivalent is ``x13``
        in the mean wind ``wind_ned`` (NED [ft/s] at the aircraft; None: still air): the
        velocity over the Earth is the air velocity of vt, alpha, beta plus the wind."""
        x13 = np.asarray(x13, dtype=float)
        vt, a, b = x13[0], x13[1], x13[2]
        euler = (x13[3], x13[4], x13[5])
        body = np.array([vt * np.cos(a) * np.cos(b), vt * np.sin(b), vt * np.sin(a) * np.cos(b)])
        c_bn = np.array(ca.DM(dcm_from_euler(*euler)))
        v_ned = c_bn.T @ body
        if wind_ned is not None:
            v_ned = v_ned + np.asarray(wind_ned, dtype=float).ravel()
        power = x13[12] if self.propulsion.n_states else None
        return self.state_from(lat, lon, x13[11], v_ned, euler, x13[6:9], power)


assert NX == 13  # the measured vector is the flat-Earth state
