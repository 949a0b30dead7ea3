"""Tests of the round, rotating Earth: WGS-84 geodesy against pymap3d, J2 gravitation, the
inertial equations of motion (rest on the rotating Earth, energy in free fall), the initial
state and trim against NASA's check-case data."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pymap3d
import pytest

from flightctl.analysis.round_trim import RoundTrimCondition, trim_round
from flightctl.model.atmosphere import US1976
from flightctl.model.geodesy import wgs84
from flightctl.model.round_earth import RX, RoundEarthF16

FT_PER_M = 1.0 / 0.3048
MM = 1e-3 * FT_PER_M
"""1 mm in ft: the geodesy's tolerance against the independent library"""
EARTH = wgs84()
KFFA = (36.019166667, -75.674444444)
"""case 11's start above First Flight airport, 36 deg 01' 09" N, 75 deg 40' 28" W [deg]"""

# NASA's SIM 05 of case 11 at t = 0 (Atmos_11_sim_05.csv, TM-2015-218675 Vol. II data)
SIM05_ECI_FT = (4194654.423716988, -1.6425671671266142e7, 1.2243132354871515e7)
SIM05_ECI_FPS = (1527.1397089346187, 632.7597153499491, 323.5281289205246)
SIM05_RATES_DPS = (0.002533320382709163, -0.003939291659912435, -0.003138617072930523)
SIM05_GRAVITY = 32.188575449192165
SIM05_TEMPERATURE_R = 482.9791755286174
# printed trims: SIM 04 and SIM 05 pitch at t = 0 [deg]
TRIM_THETA_DEG = {
    11: (2.63872639635, 2.6389261150480663),
    12: (-0.741575148285, -0.7415762204654732),
}


def _points(n, seed=0, top_ft=3e5):
    rng = np.random.default_rng(seed)
    lat = rng.uniform(-90, 90, n)
    lat[:4] = (89.99, -89.99, 0.0, 89.95)  # near the poles and on the equator
    lon = rng.uniform(-180, 180, n)
    h = rng.uniform(-1000, top_ft, n)  # ft: below sea level up to the edge of space
    return lat, lon, h


def test_geodetic_to_ecef_agrees_with_pymap3d_to_a_millimetre():
    for lat, lon, h in zip(*_points(300)):
        ours = np.array(
            [float(v) for v in EARTH.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)]
        )
        ref = np.array(pymap3d.geodetic2ecef(lat, lon, h / FT_PER_M)) * FT_PER_M
        assert np.linalg.norm(ours - ref) < MM, (lat, lon, h)


def test_ecef_to_geodetic_agrees_with_pymap3d_and_round_trips():
    """To 1 mm up to 91 km (pymap3d's iteration itself drifts to a few mm by 600 km, where the
    closed form still round-trips to 1e-6 ft: tested below)."""
    for lat, lon, h in zip(*_points(300, seed=1)):
        x, y, z = (np.array(pymap3d.geodetic2ecef(lat, lon, h / FT_PER_M)) * FT_PER_M).tolist()
        la, lo, hh = (float(v) for v in EARTH.ecef_to_geodetic(x, y, z))
        rlat, rlon, rh = pymap3d.ecef2geodetic(x / FT_PER_M, y / FT_PER_M, z / FT_PER_M)
        # angles to 1 mm along the surface
        assert abs(la - math.radians(rlat)) * EARTH.a_ft < MM, (lat, lon, h)
        dlon = math.remainder(lo - math.radians(rlon), 2 * math.pi)
        assert abs(dlon) * EARTH.a_ft * math.cos(la) < MM, (lat, lon, h)
        assert abs(hh - rh * FT_PER_M) < MM, (lat, lon, h)
        back = np.array([float(v) for v in EARTH.geodetic_to_ecef(la, lo, hh)])
        assert np.linalg.norm(back - np.array([x, y, z])) < 1e-6, "round trip"


def test_geodesy_round_trips_to_orbit():
    for lat, lon, h in zip(*_points(300, seed=4, top_ft=2e6)):
        p = EARTH.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)
        la, lo, hh = (float(v) for v in EARTH.ecef_to_geodetic(*p))
        assert abs(la - math.radians(lat)) * EARTH.a_ft < 1e-6
        assert abs(math.remainder(lo - math.radians(lon), 2 * math.pi)) * EARTH.a_ft < 1e-6
        assert abs(hh - h) < 1e-6


def test_ned_axes_agree_with_pymap3d():
    lat, lon = 36.0, -75.7
    d = np.array([1000.0, -2000.0, 500.0])  # an ECEF displacement [m]
    n, e, dn = pymap3d.ecef2ned(
        *(np.array(pymap3d.geodetic2ecef(lat, lon, 0.0)) + d), lat, lon, 0.0
    )
    ours = np.array(ca.DM(EARTH.ned_axes(math.radians(lat), math.radians(lon)))) @ d
    assert ours == pytest.approx([n, e, dn], abs=1e-9)


def test_gravitation_is_minus_the_gradient_of_the_potential():
    r = ca.SX.sym("r", 3)
    grad = ca.Function("g", [r], [ca.gradient(EARTH.potential(r[0], r[1], r[2]), r)])
    for lat, lon, h in zip(*_points(20, seed=2)):
        p = [float(v) for v in EARTH.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)]
        g = np.array([float(v) for v in EARTH.gravitation(*p)])
        assert g == pytest.approx(-np.array(grad(p)).ravel(), rel=1e-12)


def test_gravity_and_atmosphere_at_case_11_start_match_nasa():
    lat, lon = (math.radians(v) for v in KFFA)
    g = np.array([float(v) for v in EARTH.gravitation(*EARTH.geodetic_to_ecef(lat, lon, 10013.0))])
    assert np.linalg.norm(g) == pytest.approx(SIM05_GRAVITY, abs=1e-9)
    t, _ = US1976(geometric=True).temperature_pressure(10013.0)
    assert float(t) * 1.8 == pytest.approx(SIM05_TEMPERATURE_R, abs=1e-6)
    # the paper's atmosphere reads the altitude as geopotential and stays as it was
    t_geo, _ = US1976().temperature_pressure(10013.0)
    assert float(t_geo) == pytest.approx(288.15 - 0.0065 * 10013.0 * 0.3048, abs=1e-9)


def _rk4(f, x, dt, steps):
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_a_body_at_rest_on_the_rotating_earth_stays_at_rest():
    """Held by the force that cancels gravitation less the centripetal acceleration (and the
    gyroscopic moment of its rotation with the Earth), a body at rest relative to the Earth
    stays there: position, Earth-relative velocity and attitude relative to NED do not move in
    an hour (the Earth turns by 15 deg meanwhile)."""
    plant = RoundEarthF16(origin_deg=KFFA)
    lat, lon = (math.radians(v) for v in KFFA)
    x0 = plant.state_from(lat, lon, 1000.0, (0.0, 0.0, 0.0), (0.1, 0.05, 1.0))
    xs = ca.SX.sym("x", plant.n_states)
    kin = plant.kinematics(xs)
    r = xs[RX.PX : RX.PZ + 1]
    w = ca.DM([0.0, 0.0, EARTH.omega_rad_s])
    centripetal = ca.cross(w, ca.cross(w, r))
    g = ca.vertcat(*EARTH.gravitation(r[0], r[1], r[2]))
    support = kin.c_bi @ (centripetal - g) * plant.params.mass_slug
    # ... and the moment that keeps it turning with the Earth about a non-principal axis
    p_ = plant.params
    inertia = ca.DM(
        [
            [p_.ixx_slug_ft2, 0, -p_.ixz_slug_ft2],
            [0, p_.iyy_slug_ft2, 0],
            [-p_.ixz_slug_ft2, 0, p_.izz_slug_ft2],
        ]
    )
    w_bi = xs[RX.P : RX.R + 1]
    hold = ca.cross(w_bi, inertia @ w_bi)
    f = ca.Function("f", [xs], [plant.rigid_body_rates(xs, support, hold)])
    meas = ca.Function("m", [xs], [plant.measured(xs, 0.0)])
    x1 = _rk4(lambda x: np.array(f(x)).ravel(), x0, 1.0, 3600)
    m0, m1 = np.array(meas(x0)).ravel(), np.array(meas(x1)).ravel()
    assert x1[RX.EARTH_ANGLE] == pytest.approx(3600 * EARTH.omega_rad_s)
    assert np.linalg.norm(x1[:3] - x0[:3]) > 1e6  # it moved through inertial space
    assert abs(m1[0]) < 1e-6  # no velocity relative to the Earth [ft/s]
    assert np.abs(m1[9:12] - m0[9:12]).max() < 1e-4  # north, east, altitude [ft]
    assert np.abs(m1[3:6] - m0[3:6]).max() < 1e-10  # Euler angles relative to NED [rad]
    assert np.abs(m1[6:9]).max() < 1e-12  # body rates relative to NED [rad/s]


def test_free_fall_in_j2_gravitation_conserves_energy_and_polar_angular_momentum():
    plant = RoundEarthF16()
    # a low, slightly eccentric orbit (the circular speed there is about 25,000 ft/s)
    x0 = plant.state_from(
        math.radians(40.0), math.radians(10.0), 1e6, (3000.0, 24000.0, -500.0), (0, 0, 0)
    )
    xs = ca.SX.sym("x", plant.n_states)
    f = ca.Function("f", [xs], [plant.rigid_body_rates(xs, ca.DM.zeros(3), ca.DM.zeros(3))])

    def energy(x):
        return 0.5 * float(np.dot(x[3:6], x[3:6])) + float(EARTH.potential(*x[:3]))

    def hz(x):
        return x[0] * x[4] - x[1] * x[3]

    x1 = _rk4(lambda x: np.array(f(x)).ravel(), x0, 0.5, 2000)  # 1000 s, a third of an orbit
    assert np.linalg.norm(x1[:3] - x0[:3]) > 1e7
    assert abs(energy(x1) - energy(x0)) < 1e-10 * abs(energy(x0))
    assert abs(hz(x1) - hz(x0)) < 1e-10 * abs(hz(x0))
    # J2 makes the field non-central: the other momentum components are not conserved
    hx0 = x0[1] * x0[5] - x0[2] * x0[4]
    hx1 = x1[1] * x1[5] - x1[2] * x1[4]
    assert abs(hx1 - hx0) > 1e-6 * abs(hx0)


def test_initial_state_of_case_11_matches_nasa():
    plant = RoundEarthF16()
    lat, lon = (math.radians(v) for v in KFFA)
    theta = math.radians(TRIM_THETA_DEG[11][1])
    x0 = plant.state_from(lat, lon, 10013.0, (400.0, 400.0, 0.0), (0.0, theta, math.radians(45)))
    assert x0[:3] == pytest.approx(SIM05_ECI_FT, abs=1e-3)
    assert x0[3:6] == pytest.approx(SIM05_ECI_FPS, abs=1e-6)
    assert np.degrees(x0[RX.P : RX.R + 1]) == pytest.approx(SIM05_RATES_DPS, abs=1e-11)


def test_measured_state_reads_back_the_initial_condition():
    plant = RoundEarthF16(origin_deg=KFFA)
    lat, lon = (math.radians(v) for v in KFFA)
    euler = (math.radians(10.0), math.radians(3.0), math.radians(45.0))
    x0 = plant.state_from(lat, lon, 10013.0, (400.0, 400.0, 0.0), euler, (0.01, -0.02, 0.03))
    m = np.array(ca.DM(plant.measured(ca.DM(x0), 0.3))).ravel()
    assert m[0] == pytest.approx(math.hypot(400, 400), abs=1e-9)
    assert m[3:6] == pytest.approx(euler, abs=1e-12)
    assert m[6:9] == pytest.approx((0.01, -0.02, 0.03), abs=1e-14)
    assert m[9:11] == pytest.approx((0.0, 0.0), abs=1e-6)
    assert m[11] == pytest.approx(10013.0, abs=1e-6)
    assert m[12] == pytest.approx(30.0)  # power lever angle of the DAVE-ML engine [percent]


@pytest.mark.parametrize(
    "case, alt, speed", [(11, 10013.0, math.hypot(400, 400)), (12, 30013.0, 2000.0)]
)
def test_round_earth_trim_matches_nasa(case, alt, speed):
    res = trim_round(RoundEarthF16(), RoundTrimCondition(*KFFA, alt, speed, 45.0))
    assert res.converged, res.message
    lo, hi = sorted(TRIM_THETA_DEG[case])
    # within the two NASA simulations' spread, widened by the 1e-4 deg they print to
    assert lo - 1e-4 <= math.degrees(res.theta_rad) <= hi + 1e-4
    xdot = RoundEarthF16().derivative(res.state, res.input)
    assert abs(xdot[RX.Q]) < 1e-12
