"""Wind in the equations of motion: the air-relative formulation against an independent one
that carries the inertial velocity, the trim in a wind, and the drift with the air mass.

The second formulation is written here from first principles: body-axis inertial velocity as
the state, the aerodynamics evaluated at the velocity relative to the local air (inertial
velocity less the wind rotated into the body axes), no wind derivative anywhere. Integrated by
SciPy's solve_ivp at tight tolerances, it must fly the same trajectory as the plant's
air-relative equations, whose only wind terms are the navigation and C_bn dW/dh h_dot.
"""

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.dynamics import F16, AirMotion, state_derivative
from flightctl.model.engine import power_rate, tgear
from flightctl.model.params import f16_params
from flightctl.model.state import STATE_NAMES, X
from flightctl.model.wind import Shear, Wind, wind_ned, wind_profile
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import CommandStep, Scenario
from flightctl.sim.simulate import simulate

PLANT = F16(params=f16_params(inertia_constants="exact"))
WIND = Wind(
    speed_fps=40.0,
    from_rad=math.radians(230.0),
    shear=Shear.LINEAR,
    gradient_fps_per_ft=0.012,
    reference_altitude_ft=10000.0,
)
"""a strong linear shear (12 ft/s per 1000 ft) from the south-west"""


def _wind_here(h):
    """The test's own wind: W(h) = 40 + 0.012 (h - 10000) ft/s from 230 deg (NED)."""
    w = 40.0 + 0.012 * (h - 10000.0)
    d = math.radians(230.0)
    return ca.vertcat(-w * math.cos(d), -w * math.sin(d), 0.0)


def _c_nb(phi, theta, psi):
    cf, sf, ct, st, cp, sp = (
        ca.cos(phi),
        ca.sin(phi),
        ca.cos(theta),
        ca.sin(theta),
        ca.cos(psi),
        ca.sin(psi),
    )
    return ca.vertcat(
        ca.horzcat(ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        ca.horzcat(ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        ca.horzcat(-st, sf * ct, cf * ct),
    )


def _inertial(y, u, plant=PLANT):
    """d/dt of [u, v, w (inertial, body axes), phi, theta, psi, p, q, r, N, E, h, power]."""
    ub, vb, wb, phi, theta, psi, p, q, r, h, power = (
        y[i] for i in (0, 1, 2, 3, 4, 5, 6, 7, 8, 11, 12)
    )
    pp = plant.params
    c_nb = _c_nb(phi, theta, psi)
    air = ca.vertcat(ub, vb, wb) - c_nb.T @ _wind_here(h)
    vt = ca.norm_2(air)
    alpha = ca.atan2(air[2], air[0])
    beta = ca.asin(air[1] / vt)
    data = plant.air_data(vt, h)
    co = plant.aero.coefficients(
        alpha, beta, p, q, r, vt, u[1], u[2], u[3], pp.xcg, pp.b_ft, pp.cbar_ft
    )
    qs = data.qbar * pp.s_ft2
    thrust = plant.engine.thrust(power, h, data.mach)
    m, g = pp.mass_slug, pp.g_ft_s2
    ax, ay, az = (qs * co.cx + thrust) / m, qs * co.cy / m, qs * co.cz / m
    st, ct, sf, cf = ca.sin(theta), ca.cos(theta), ca.sin(phi), ca.cos(phi)
    du = r * vb - q * wb - g * st + ax
    dv = p * wb - r * ub + g * ct * sf + ay
    dw = q * ub - p * vb + g * ct * cf + az
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = pp.c
    hx = pp.hx_slug_ft2_s
    roll, pitch, yaw = qs * pp.b_ft * co.cl, qs * pp.cbar_ft * co.cm, qs * pp.b_ft * co.cn
    dp = (c2 * p + c1 * r + c4 * hx) * q + c3 * roll + c4 * yaw
    dq = (c5 * p - c7 * hx) * r + c6 * (r * r - p * p) + c7 * pitch
    dr = (c8 * p - c2 * r + c9 * hx) * q + c4 * roll + c9 * yaw
    dphi = p + ca.tan(theta) * (q * sf + r * cf)
    dtheta = q * cf - r * sf
    dpsi = (q * sf + r * cf) / ct
    ned = c_nb @ ca.vertcat(ub, vb, wb)
    dpow = power_rate(power, tgear(u[0]))
    return ca.vertcat(du, dv, dw, dphi, dtheta, dpsi, dp, dq, dr, ned[0], ned[1], -ned[2], dpow)


def _function(rates) -> ca.Function:
    y, u = ca.SX.sym("y", 13), ca.SX.sym("u", 4)
    f = ca.Function("f", [y, u], [rates(y, u)])
    return lambda yy, uu: np.asarray(f(yy, uu)).ravel()


INERTIAL = _function(_inertial)


def _air(x, u, shear=True):
    w, dw = wind_ned(WIND.shear, WIND.vector(), x[X.ALT])
    return state_derivative(
        x, u, PLANT, AirMotion(wind_ned=w, wind_ned_per_ft=dw if shear else None)
    )


AIR = _function(_air)
AIR_NO_SHEAR = _function(lambda x, u: _air(x, u, shear=False))


def _air_state_of(y):
    """The air-relative 13 states of an inertial-formulation state."""
    c_nb = np.asarray(ca.DM(_c_nb(*y[3:6])))
    air = y[:3] - c_nb.T @ np.asarray(ca.DM(_wind_here(y[11]))).ravel()
    vt = np.linalg.norm(air)
    return np.array([vt, math.atan2(air[2], air[0]), math.asin(air[1] / vt), *y[3:13]])


def _inertial_state_of(x):
    c_nb = np.asarray(ca.DM(_c_nb(*x[3:6])))
    vt, a, b = x[X.VT], x[X.ALPHA], x[X.BETA]
    v_air = vt * np.array([math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b)])
    return np.concatenate([v_air + c_nb.T @ np.asarray(ca.DM(_wind_here(x[X.ALT]))).ravel(), x[3:]])


def test_the_air_relative_equations_fly_as_the_inertial_ones_through_a_shear():
    res = trim(PLANT, TrimCondition(500.0, 10000.0))
    x0 = res.state.copy()
    x0[X.BETA], x0[X.P] = 0.03, 0.05  # a disturbed start: sideslip and a roll
    u = res.input + np.array([0.15, -0.03, 0.004, -0.002])  # climb through the shear, rolling
    y0 = _inertial_state_of(x0)
    tol = dict(rtol=1e-12, atol=1e-10, method="DOP853")
    t_end = 6.0
    ref = solve_ivp(lambda t, y: INERTIAL(y, u), (0, t_end), y0, **tol)
    got = solve_ivp(lambda t, x: AIR(x, u), (0, t_end), x0, **tol)
    want = _air_state_of(ref.y[:, -1])
    climb = want[X.ALT] - x0[X.ALT]
    assert climb > 200.0, "the check needs a climb through the shear"
    # integration-level agreement: 1e-6 ft/s, ft, percent; 1e-8 rad, rad/s
    scale = np.array([1, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 1, 1, 1, 1]) * 1e-6
    err = np.abs(got.y[:, -1] - want)
    names = STATE_NAMES
    bad = {n: f"{e:.2e}" for n, e, s in zip(names, err, scale) if e > s}
    assert not bad, bad
    # and without the shear term the air-relative airspeed would be off by feet per second
    no_shear = solve_ivp(lambda t, x: AIR_NO_SHEAR(x, u), (0, t_end), x0, **tol)
    assert abs(no_shear.y[X.VT, -1] - want[X.VT]) > 0.5


def test_a_level_trim_is_the_still_air_trim_and_a_climb_through_a_shear_is_not():
    level = TrimCondition(500.0, 10000.0)
    still = trim(PLANT, level)
    for wind in (Wind(speed_fps=60.0, from_rad=1.0), WIND):
        windy = trim(PLANT, level, wind=wind)
        assert windy.converged
        np.testing.assert_allclose(windy.state, still.state, atol=1e-9)
        np.testing.assert_allclose(windy.input, still.input, atol=1e-9)
    climb = TrimCondition(500.0, 10000.0, climb_rad=math.radians(8.0))
    still_climb = trim(PLANT, climb)
    windy_climb = trim(PLANT, climb, wind=WIND)
    assert windy_climb.converged
    # steady relative to the air: in the inertial formulation, the air-relative velocity's
    # body-axis derivative V_dot - C_bn dW/dh h_dot (no rotation in a wings-level climb) is 0

    def air_acceleration(res):
        x, u = res.state, res.input
        c_nb = np.asarray(ca.DM(_c_nb(*x[3:6])))
        dy = INERTIAL(_inertial_state_of(x), u)
        wind = [np.asarray(ca.DM(_wind_here(x[X.ALT] + d))).ravel() for d in (1.0, -1.0)]
        return dy[:3] - c_nb.T @ ((wind[0] - wind[1]) / 2.0) * dy[11]

    assert np.max(np.abs(air_acceleration(windy_climb))) < 1e-7
    assert np.max(np.abs(air_acceleration(still_climb))) > 0.1
    assert abs(windy_climb.state[X.ALPHA] - still_climb.state[X.ALPHA]) > 1e-4


def test_a_trimmed_aircraft_drifts_with_the_air_mass_and_keeps_its_trim():
    hold = Scenario("hold", 500.0, 10000.0, 10.0, (CommandStep(0.0, "trim", 0.0, 0.0),))
    still = simulate(ClosedLoopConfig(), hold)
    wind = Wind(speed_fps=60.0, from_rad=math.radians(45.0))
    windy = simulate(ClosedLoopConfig(wind=wind), hold)
    t = windy.time_s
    w_n, w_e = -60.0 * math.cos(math.radians(45.0)), -60.0 * math.sin(math.radians(45.0))
    np.testing.assert_allclose(
        windy.states[:, X.NORTH] - still.states[:, X.NORTH], w_n * t, atol=1e-8
    )
    np.testing.assert_allclose(
        windy.states[:, X.EAST] - still.states[:, X.EAST], w_e * t, atol=1e-8
    )
    for s in (X.VT, X.ALPHA, X.BETA):
        # the air-relative motion is the still-air one, number for number, and stays at trim
        np.testing.assert_array_equal(windy.states[:, s], still.states[:, s])
    # (the closed loop holding its trim settles by a fraction of a ft/s and of a tenth of a deg)
    assert np.max(np.abs(windy.states[:, X.VT] - 500.0)) < 0.5
    assert (
        np.max(np.abs(windy.states[:, [X.ALPHA, X.BETA]] - windy.states[0, [X.ALPHA, X.BETA]]))
        < 2e-3
    )
    np.testing.assert_allclose(windy.air_velocity_ned[:, :2], [[w_n, w_e]] * len(t), atol=1e-12)


def test_the_profiles_follow_their_formulas():
    params = np.array([30.0, 0.0, 0.002, 1000.0, 2.0])
    w, dw = wind_profile(Shear.LINEAR, params, 3000.0)
    assert float(w) == pytest.approx(34.0) and float(dw) == pytest.approx(0.002)
    w, dw = wind_profile(Shear.LOG, params, 200.0)  # MIL-F-8785C: W20 ln(h/z0)/ln(20/z0)
    assert float(w) == pytest.approx(30.0 * math.log(100.0) / math.log(10.0))
    assert float(dw) == pytest.approx(30.0 / (200.0 * math.log(10.0)))
    assert float(wind_profile(Shear.LOG, params, 1.0)[0]) == 0.0
    ned, _ = wind_ned(Shear.NONE, np.array([10.0, math.radians(270.0), 0, 0, 2.0]), 0.0)
    np.testing.assert_allclose(np.asarray(ned).ravel(), [0.0, 10.0, 0.0], atol=1e-12)  # toward east
    with pytest.raises(ValueError, match="speed_fps = -1.0 must be >= 0"):
        Wind(speed_fps=-1.0)
