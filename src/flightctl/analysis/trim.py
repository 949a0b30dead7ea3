"""Steady-flight trim of the F-16 (Stevens & Lewis Sec. 3.6).

Three conditions: wings-level flight at a climb angle, a steady coordinated turn at a turn rate,
and a steady pull-up at a pitch rate (instantaneously level). The unknowns (attitude, sideslip,
throttle, surfaces) are solved so that the six force and moment equations and the condition's
constraints hold. The residual is solved to machine precision by a bounded least-squares solve
with the exact CasADi Jacobian; a trim is reported as converged only when every equation holds
to ``tol``. Otherwise the result names the equations that are not satisfied and the variables
that sit at a bound.

In a wind (``wind``: ``flightctl.model.wind.Wind``) the states are relative to the air mass
and the equations carry the wind's rate of change along the flight path
(``flightctl.model.dynamics``). A horizontal wind changes along the path only through its shear
and the climb, so level flight and a steady turn trim as in still air; a climb or a descent
through a shear does not (the shear acts as a steady acceleration). The climb angle is the
flight path's relative to the air mass (the same as over the ground for a horizontal wind).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.data import load
from flightctl.display import html_table
from flightctl.model.dynamics import F16, AirMotion, state_derivative
from flightctl.model.engine import tgear
from flightctl.model.state import INPUT_NAMES, STATE_NAMES, U, X
from flightctl.model.wind import Shear, Wind, wind_ned

RESIDUAL_TOL = 1e-8
"""largest |equation residual| of a converged trim (rates in rad/s^2, ft/s^2)"""


@dataclass(frozen=True)
class TrimCondition:
    """What to trim for. At most one of climb, turn and pull-up is non-zero."""

    speed_fps: float
    """true airspeed [ft/s]"""
    altitude_ft: float
    """altitude [ft]"""
    climb_rad: float = 0.0
    """flight-path (climb) angle gamma [rad]"""
    turn_rate_rps: float = 0.0
    """turn rate psi_dot [rad/s], positive to the right"""
    pull_up_rate_rps: float = 0.0
    """pitch rate of a pull-up [rad/s] (instantaneously level flight)"""

    def __post_init__(self) -> None:
        if not (self.speed_fps > 0.0 and math.isfinite(self.speed_fps)):
            raise ValueError(f"speed {self.speed_fps} ft/s must be positive")
        if sum(v != 0.0 for v in (self.climb_rad, self.turn_rate_rps, self.pull_up_rate_rps)) > 1:
            raise ValueError("give at most one of climb angle, turn rate and pull-up rate")
        if abs(self.climb_rad) >= math.pi / 2:
            raise ValueError("the climb angle must lie strictly between -90 and 90 deg")

    @property
    def kind(self) -> str:
        """ "level", "climb", "turn" or "pull-up" """
        if self.turn_rate_rps != 0.0:
            return "turn"
        if self.pull_up_rate_rps != 0.0:
            return "pull-up"
        return "climb" if self.climb_rad != 0.0 else "level"


@dataclass(frozen=True)
class TrimResult:
    """The outcome of a trim. ``state`` and ``input`` are the solution only if ``converged``."""

    converged: bool
    """every equation holds to ``RESIDUAL_TOL``"""
    residual: float
    """largest |equation residual|"""
    residuals: dict
    """equation name -> residual"""
    state: np.ndarray
    """13 states, Stevens & Lewis order and units"""
    input: np.ndarray
    """[throttle, elevator, aileron, rudder] (0..1, rad)"""
    condition: TrimCondition
    at_bounds: tuple = ()
    """names of the unknowns that sit at a bound"""
    message: str = ""
    """why it failed, in one line (empty when converged)"""
    warnings: tuple = field(default=())
    """envelope notes (e.g. alpha outside the aero model's fit range)"""

    @property
    def x0(self) -> np.ndarray:
        """``state`` under the operating point's name of ``LinearModel`` and the docs"""
        return self.state

    @property
    def u0(self) -> np.ndarray:
        """``input`` under the operating point's name of ``LinearModel`` and the docs"""
        return self.input

    def _repr_html_(self) -> str:
        """A notebook's view: converged or why not, the residual, the trimmed state and input."""
        rows: list[tuple[str, object]] = [
            ("converged", self.converged),
            ("residual", self.residual),
        ]
        if self.message:
            rows.append(("message", self.message))
        rows += [(f"{n}", v) for n, v in self.state_dict().items()]
        rows += [(f"{n}", v) for n, v in self.input_dict().items()]
        rows += [("at bound", ", ".join(self.at_bounds))] if self.at_bounds else []
        rows += [("warning", w) for w in self.warnings]
        return html_table("TrimResult (Stevens & Lewis units, angles in rad)", rows)

    def state_dict(self) -> dict:
        return {n: float(v) for n, v in zip(STATE_NAMES, self.state)}

    def input_dict(self) -> dict:
        return {n: float(v) for n, v in zip(INPUT_NAMES, self.input)}


_UNKNOWNS = ("alpha", "beta", "phi", "theta", "throttle", "elevator", "aileron", "rudder")


def _assemble(z, cond: TrimCondition):
    """State and input from the unknowns z for the given condition (CasADi expressions)."""
    alpha, beta, phi, theta = z[0], z[1], z[2], z[3]
    throttle, de, da, dr = z[4], z[5], z[6], z[7]
    if cond.kind == "turn":
        w = cond.turn_rate_rps
        p = -w * ca.sin(theta)
        q = w * ca.sin(phi) * ca.cos(theta)
        r = w * ca.cos(phi) * ca.cos(theta)
    else:
        p, r = 0.0 * alpha, 0.0 * alpha
        q = cond.pull_up_rate_rps + 0.0 * alpha
    x = ca.vertcat(
        cond.speed_fps,
        alpha,
        beta,
        phi,
        theta,
        0.0,
        p,
        q,
        r,
        0.0,
        0.0,
        cond.altitude_ft,
        tgear(throttle),
    )
    u = ca.vertcat(throttle, de, da, dr)
    return x, u


def wind_air(wind: Wind | None, alt) -> AirMotion | None:
    """The air mass's motion of a steady ``wind`` at altitude ``alt`` (None: still air)."""
    if wind is None:
        return None
    w, dw = wind_ned(wind.shear, wind.vector(), alt)
    return AirMotion(wind_ned=w, wind_ned_per_ft=None if wind.shear is Shear.NONE else dw)


def _equations(plant: F16, cond: TrimCondition, wind: Wind | None = None):
    """(residual function of z, equation names)."""
    z = ca.SX.sym("z", len(_UNKNOWNS))
    x, u = _assemble(z, cond)
    if wind is None:
        xdot = plant.derivative(x, u)
    else:
        xdot = state_derivative(x, u, plant, wind_air(wind, cond.altitude_ft))
    eqs = [xdot[X.VT], xdot[X.ALPHA], xdot[X.BETA], xdot[X.P], xdot[X.Q], xdot[X.R]]
    names = ["vt_dot", "alpha_dot", "beta_dot", "p_dot", "q_dot", "r_dot"]
    # Flight path: sin(gamma) = h_dot / V.
    eqs.append(xdot[X.ALT] / cond.speed_fps - math.sin(cond.climb_rad))
    names.append("flight_path")
    if cond.kind == "turn":
        # Coordination: no aerodynamic side force (the ball is centred).
        co = plant.coefficients(x, u)
        eqs.append(co.cy)
        names.append("coordination")
    else:
        eqs.append(z[2])  # wings level
        names.append("wings_level")
    res = ca.vertcat(*eqs)
    return ca.Function("trim_residual", [z], [res, ca.jacobian(res, z)]), names


def _bounds(plant: F16):
    lim = load("stevens_lewis")["control_limits"]
    d2r = math.pi / 180.0
    lo = [
        plant.aero.alpha_range_rad[0] - 0.2,
        -0.5,
        -math.pi / 2 + 1e-3,
        -math.pi / 2 + 1e-3,
        lim["throttle"][0],
        lim["elevator_deg"][0] * d2r,
        lim["aileron_deg"][0] * d2r,
        lim["rudder_deg"][0] * d2r,
    ]
    hi = [
        plant.aero.alpha_range_rad[1] + 0.2,
        0.5,
        math.pi / 2 - 1e-3,
        math.pi / 2 - 1e-3,
        lim["throttle"][1],
        lim["elevator_deg"][1] * d2r,
        lim["aileron_deg"][1] * d2r,
        lim["rudder_deg"][1] * d2r,
    ]
    return np.array(lo), np.array(hi)


def trim(
    plant: F16, condition: TrimCondition, tol: float = RESIDUAL_TOL, wind: Wind | None = None
) -> TrimResult:
    """Trim ``plant`` at ``condition`` (in ``wind``, relative to the air mass); see the module
    docstring."""
    from scipy.optimize import least_squares  # SciPy costs ~0.3 s of start-up: only here

    lo_alt, hi_alt = plant.atmosphere.altitude_range_ft
    if not lo_alt <= condition.altitude_ft <= hi_alt:
        raise ValueError(
            f"altitude {condition.altitude_ft} ft is outside the {plant.atmosphere.name} "
            f"atmosphere ({lo_alt:g} to {hi_alt:.0f} ft)"
        )
    fun, names = _equations(plant, condition, wind)
    lo, hi = _bounds(plant)

    def residual(z):
        return np.asarray(fun(z)[0]).ravel()

    def jac(z):
        return np.asarray(fun(z)[1])

    best = None
    # A few starting points: the first one converges for ordinary conditions.
    for alpha0, throttle0 in ((0.05, 0.2), (0.2, 0.5), (0.4, 0.8), (-0.05, 0.1)):
        z0 = np.array([alpha0, 0.0, 0.0, alpha0 + condition.climb_rad, throttle0, -0.02, 0.0, 0.0])
        if condition.kind == "turn":
            g = plant.params.g_ft_s2
            z0[2] = math.atan(condition.turn_rate_rps * condition.speed_fps / g)
        z0 = np.clip(z0, lo + 1e-9, hi - 1e-9)
        sol = least_squares(
            residual,
            z0,
            jac=jac,
            bounds=(lo, hi),
            method="trf",
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
            max_nfev=500,
        )
        if best is None or np.max(np.abs(sol.fun)) < np.max(np.abs(best.fun)):
            best = sol
        if np.max(np.abs(sol.fun)) < tol:
            break

    z = best.x
    res = residual(z)
    worst = float(np.max(np.abs(res)))
    x, u = _assemble(ca.DM(z), condition)
    state, inp = np.asarray(x).ravel(), np.asarray(u).ravel()
    span = hi - lo
    at_bounds = tuple(
        n for n, v, a, b, s in zip(_UNKNOWNS, z, lo, hi, span) if min(v - a, b - v) < 1e-7 * s
    )
    converged = worst < tol
    message = ""
    if not converged:
        bad = [f"{n} = {r:.3g}" for n, r in zip(names, res) if abs(r) >= tol]
        message = "trim failed: equations not satisfied: " + ", ".join(bad)
        if at_bounds:
            message += "; at a bound: " + ", ".join(at_bounds)
    return TrimResult(
        converged=converged,
        residual=worst,
        residuals=dict(zip(names, map(float, res))),
        state=state,
        input=inp,
        condition=condition,
        at_bounds=at_bounds,
        message=message,
        warnings=tuple(envelope_warnings(plant, state, inp)),
    )


def envelope_warnings(plant: F16, x, u) -> list[str]:
    """Plain-language notes on where (x, u) leaves the data the model was built from."""
    notes = []
    a_lo, a_hi = plant.aero.alpha_range_rad
    b_lo, b_hi = plant.aero.beta_range_rad
    deg = 180.0 / math.pi
    if not a_lo <= x[X.ALPHA] <= a_hi:
        notes.append(
            f"alpha = {x[X.ALPHA] * deg:.2f} deg is outside the {plant.aero.name} "
            f"data ({a_lo * deg:.0f} to {a_hi * deg:.0f} deg): extrapolated"
        )
    if not b_lo <= x[X.BETA] <= b_hi:
        notes.append(
            f"beta = {x[X.BETA] * deg:.2f} deg is outside the {plant.aero.name} "
            f"data ({b_lo * deg:.0f} to {b_hi * deg:.0f} deg): extrapolated"
        )
    lo_alt, hi_alt = plant.atmosphere.altitude_range_ft
    if not lo_alt <= x[X.ALT] <= hi_alt:
        notes.append(
            f"altitude = {x[X.ALT]:.0f} ft is outside the {plant.atmosphere.name} "
            f"atmosphere ({lo_alt:g} to {hi_alt:.0f} ft)"
        )
    if x[X.VT] <= 0:
        notes.append(f"vt = {x[X.VT]} ft/s is not positive: the equations are singular")
    if abs(abs(x[X.THETA]) - math.pi / 2) < 1e-3:
        notes.append("theta is at +-90 deg: the Euler-angle kinematics are singular")
    lim = load("stevens_lewis")["control_limits"]
    for name, idx, key in (
        ("elevator", U.ELEVATOR, "elevator_deg"),
        ("aileron", U.AILERON, "aileron_deg"),
        ("rudder", U.RUDDER, "rudder_deg"),
    ):
        lo, hi = lim[key]
        if not lo <= u[idx] * deg <= hi:
            notes.append(f"{name} = {u[idx] * deg:.2f} deg is beyond its limit ({lo} to {hi} deg)")
    if not 0.0 <= u[U.THROTTLE] <= 1.0:
        notes.append(f"throttle = {u[U.THROTTLE]:.3f} is outside 0..1")
    return notes


__all__ = ["RESIDUAL_TOL", "TrimCondition", "TrimResult", "envelope_warnings", "trim"]
