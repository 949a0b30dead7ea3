"""Trim on the round, rotating Earth: wings-level flight at an altitude, airspeed and course.

The aircraft is placed at a geodetic position with its velocity relative to the air mass level
and along the heading (sideslip zero), wings level and its attitude fixed relative to local NED
(body rates relative to NED zero); its velocity over the Earth is that plus the steady wind at
the aircraft (``RoundTrimCondition.wind_ned_fps``; in still air the course is the heading).
Pitch attitude, throttle and elevator are solved (Newton's method with CasADi's exact Jacobian)
so that

* the airspeed does not change (the acceleration along the air velocity, relative to the
  Earth, is zero: a steady wind at a constant altitude does not change along the path),
* the vertical velocity does not change (d V_down / dt = 0: the path follows the Earth's
  curvature, not a straight line),
* the pitch acceleration (relative to inertial space) is zero.

Over a rotating ellipsoid these are all a straight glide can hold: the Coriolis and transport
terms leave small lateral accelerations (the heading drifts as a great circle's does); they are
reported (``lateral``), not zeroed. This is the trim in which NASA's F-16 cases 11 to 13 start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from flightctl.model.engine import tgear
from flightctl.model.round_earth import RX, RoundEarthF16

RESIDUAL_TOL = 1e-9
"""largest |residual| of a converged trim [ft/s^2, rad/s^2]"""


@dataclass(frozen=True)
class RoundTrimCondition:
    """Where and how fast to trim."""

    lat_deg: float
    """geodetic latitude [deg]"""
    lon_deg: float
    """longitude [deg], east positive"""
    altitude_ft: float
    """height above the WGS-84 ellipsoid [ft]"""
    speed_fps: float
    """true airspeed [ft/s] (in still air the speed over the Earth)"""
    course_deg: float
    """true heading [deg], clockwise from north: the course of the air velocity (in still air
    the course over the Earth)"""
    wind_ned_fps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """the steady mean wind at the aircraft (north, east, down) [ft/s]"""

    def __post_init__(self) -> None:
        if not (self.speed_fps > 0 and math.isfinite(self.speed_fps)):
            raise ValueError(f"speed {self.speed_fps} ft/s must be positive")
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"latitude {self.lat_deg} deg must lie strictly inside (-90, 90)")
        wind = tuple(float(v) for v in self.wind_ned_fps)
        if len(wind) != 3 or not all(math.isfinite(v) for v in wind):
            raise ValueError(f"wind_ned_fps {self.wind_ned_fps!r} must be 3 finite numbers")
        object.__setattr__(self, "wind_ned_fps", wind)

    @property
    def v_air_ned_fps(self) -> tuple[float, float, float]:
        """the velocity relative to the air mass in NED [ft/s]"""
        c = math.radians(self.course_deg)
        return (self.speed_fps * math.cos(c), self.speed_fps * math.sin(c), 0.0)

    @property
    def v_ned_fps(self) -> tuple[float, float, float]:
        """the velocity relative to the Earth in NED [ft/s]: the air velocity plus the wind"""
        return tuple(a + w for a, w in zip(self.v_air_ned_fps, self.wind_ned_fps))


@dataclass(frozen=True)
class RoundTrimResult:
    """The outcome of a round-Earth trim (``state`` and ``input`` hold only if converged)."""

    converged: bool
    """the three residuals hold to ``RESIDUAL_TOL``"""
    residuals: dict
    """along-track [ft/s^2], vertical [ft/s^2] and pitch [rad/s^2] residuals"""
    lateral: dict
    """the accelerations the trim leaves: cross-track [ft/s^2], roll and yaw [rad/s^2]"""
    state: np.ndarray
    """the round-Earth state at t = 0 (``RX`` order)"""
    input: np.ndarray
    """[throttle (0..1), elevator, aileron, rudder (rad)]"""
    theta_rad: float
    """pitch attitude (= angle of attack: level flight, wings level) [rad]"""
    condition: RoundTrimCondition
    message: str = ""
    """why it failed (empty when converged)"""
    iterations: int = field(default=0)
    """Newton iterations taken"""


@lru_cache(maxsize=32)
def _residual_function(plant: RoundEarthF16, cond: RoundTrimCondition) -> ca.Function:
    """``f(z, wind) -> (residuals, lateral, x, u, d residuals / d z)`` at ``cond`` (its wind
    unread: an input, so that one function serves every wind)."""
    z = ca.SX.sym("z", 3)  # theta, throttle, elevator
    wind = ca.SX.sym("wind", 3)
    lat, lon = math.radians(cond.lat_deg), math.radians(cond.lon_deg)
    psi = math.radians(cond.course_deg)
    # an engine with a power state starts at the power its throttle commands
    power = tgear(z[1]) if plant.propulsion.n_states else None
    air = cond.v_air_ned_fps
    v_ned = [air[i] + wind[i] for i in range(3)]
    x = plant.state_expr(lat, lon, cond.altitude_ft, v_ned, (0.0, z[0], psi), power=power)
    u = ca.vertcat(z[1], z[2], 0.0, 0.0)
    xs = ca.SX.sym("xs", plant.n_states)
    v_ned_of = plant.kinematics(xs).v_ned
    xdot = plant.derivative(x, u, wind_ned=wind)
    v_dot = ca.substitute(ca.jacobian(v_ned_of, xs), xs, x) @ xdot
    vn, ve, _ = air
    along = (vn * v_dot[0] + ve * v_dot[1]) / cond.speed_fps
    cross = (-ve * v_dot[0] + vn * v_dot[1]) / cond.speed_fps
    res = ca.vertcat(along, v_dot[2], xdot[RX.Q])
    lateral = ca.vertcat(cross, xdot[RX.P], xdot[RX.R])
    jac = ca.jacobian(res, z)
    return ca.Function("round_trim", [z, wind], [res, lateral, x, u, jac])


def trim_round(
    plant: RoundEarthF16,
    cond: RoundTrimCondition,
    guess: tuple[float, float, float] = (math.radians(2.0), 0.2, math.radians(-2.0)),
    max_iter: int = 50,
) -> RoundTrimResult:
    """Trim ``plant`` at ``cond`` from ``guess`` = (theta [rad], throttle, elevator [rad])."""
    wind = ca.DM(cond.wind_ned_fps)
    fun = _residual_function(plant, replace(cond, wind_ned_fps=(0.0, 0.0, 0.0)))
    zk = np.array(guess, dtype=float)
    message = ""
    it = 0
    for it in range(1, max_iter + 1):
        out = fun(zk, wind)  # the residuals and their Jacobian in one evaluation
        r = np.asarray(out[0], dtype=float).ravel()
        if not np.all(np.isfinite(r)):
            message = f"the residual is not finite at iteration {it}"
            break
        if np.max(np.abs(r)) <= RESIDUAL_TOL * 1e-3:
            break
        try:
            step = np.linalg.solve(np.asarray(out[4], dtype=float), -r)
        except np.linalg.LinAlgError:
            message = f"singular trim Jacobian at iteration {it}"
            break
        zk = zk + step
        if np.max(np.abs(step)) < 1e-15:
            break
    res, lat, x, u = (np.asarray(v, dtype=float).ravel() for v in fun(zk, wind)[:4])
    worst = float(np.max(np.abs(res)))
    converged = not message and worst <= RESIDUAL_TOL and 0.0 <= zk[1] <= 1.0
    if not message and worst > RESIDUAL_TOL:
        message = f"no trim: largest residual {worst:.2e} after {it} iterations"
    elif not message and not 0.0 <= zk[1] <= 1.0:
        message = f"no trim within the throttle's range (throttle {zk[1]:.3f})"
    return RoundTrimResult(
        converged=converged,
        residuals=dict(zip(("along_fps2", "vertical_fps2", "pitch_rps2"), res.tolist())),
        lateral=dict(zip(("cross_fps2", "roll_rps2", "yaw_rps2"), lat.tolist())),
        state=x,
        input=u,
        theta_rad=float(zk[0]),
        condition=cond,
        message=message,
        iterations=it,
    )
