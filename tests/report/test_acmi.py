"""Tacview ACMI replays, read back with an independent parser (pyacmi).

Positions are checked against the trajectory through an independent route: the geodetic
coordinates pyacmi reads are turned into east-north-up coordinates around the reference point
by the exact ECEF transformation of WGS-84 (written here), which agrees with the simulation's
flat-earth north/east to the second-order error the module states (about d^2 / R). Attitudes,
aerodynamic angles, speed and surfaces are compared sample by sample, and the 3-D path is
checked against kinematics: the velocity from the recorded positions equals the velocity that
TAS, AOA, AOS and the recorded attitude imply, the path length equals the integral of TAS
(no wind), and a wings-level flight tracks due north at yaw 0.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from pyacmi import Acmi

from flightctl.model.state import X
from flightctl.report.acmi import (
    DEFAULT_REFERENCE,
    ReferencePoint,
    acmi_text,
    frame_indices,
    local_to_geodetic,
    write_acmi,
)
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import simulate

FT = 0.3048  # m, international foot (exact)
A, F = 6378137.0, 1.0 / 298.257223563  # WGS-84
E2 = F * (2.0 - F)
LIMITS_DEG = {"Elevator": 25.0, "AileronRight": 21.5, "Rudder": 30.0}  # Stevens & Lewis limits


def _ecef(lat_deg, lon_deg, h_m):
    lat, lon = np.radians(lat_deg), np.radians(lon_deg)
    n = A / np.sqrt(1.0 - E2 * np.sin(lat) ** 2)
    return np.stack(
        [
            (n + h_m) * np.cos(lat) * np.cos(lon),
            (n + h_m) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - E2) + h_m) * np.sin(lat),
        ],
        axis=-1,
    )


def _enu(lat_deg, lon_deg, h_m, ref: ReferencePoint):
    """East, north, up [m] of geodetic points in the tangent frame at ``ref`` (height 0)."""
    d = _ecef(lat_deg, lon_deg, h_m) - _ecef(ref.latitude_deg, ref.longitude_deg, 0.0)
    la, lo = math.radians(ref.latitude_deg), math.radians(ref.longitude_deg)
    east = -math.sin(lo) * d[..., 0] + math.cos(lo) * d[..., 1]
    north = (
        -math.sin(la) * math.cos(lo) * d[..., 0]
        - math.sin(la) * math.sin(lo) * d[..., 1]
        + math.cos(la) * d[..., 2]
    )
    up = (
        math.cos(la) * math.cos(lo) * d[..., 0]
        + math.cos(la) * math.sin(lo) * d[..., 1]
        + math.sin(la) * d[..., 2]
    )
    return east, north, up


def _series(obj, field, times):
    return np.array([obj.get_value(field, t) for t in times], dtype=float)


@pytest.fixture(scope="module")
def turn():
    """The shipped coordinated turn (30 deg bank, altitude held), 20 s, backstepping."""
    return simulate(ClosedLoopConfig(), scenario("coordinated-turn"))


@pytest.fixture(scope="module")
def parsed(turn, tmp_path_factory):
    path = tmp_path_factory.mktemp("acmi") / "turn.acmi"
    write_acmi(path, [(turn, "turn, backstepping")], title="coordinated turn")
    acmi = Acmi()
    acmi.load_acmi(str(path))
    return path, acmi


def test_header_and_global_properties(parsed):
    path, acmi = parsed
    raw = path.read_bytes()
    assert raw.startswith(b"\xef\xbb\xbfFileType=text/acmi/tacview\nFileVersion=2.2\n")
    assert acmi.file_type == "text/acmi/tacview" and acmi.file_version == 2.2
    assert acmi.reference_latitude == pytest.approx(34.9054, abs=1e-12)
    assert acmi.reference_longitude == pytest.approx(-117.8839, abs=1e-12)
    assert acmi.reference_time.isoformat() == "2001-06-01T19:00:00"
    assert acmi.title == "coordinated turn"
    assert acmi.data_source.startswith("flightctl")
    assert not [p for p in path.parent.iterdir() if p.name.endswith(".tmp")]


def test_one_aircraft_with_name_type_and_callsign(parsed):
    _, acmi = parsed
    assert list(acmi.objects) == ["1"]
    obj = acmi.objects["1"]
    assert obj.name == "F-16C" and obj.tags == "Air+FixedWing"
    assert obj.get_value("CallSign") == "turn\\, backstepping"  # the comma escaped, as specified
    assert obj.removed_at is None  # the run completed


def test_frames_every_50_ms(parsed, turn):
    _, acmi = parsed
    assert len(turn.time_s) == 4001
    assert acmi.timeframes == pytest.approx(np.arange(401) * 0.05, abs=1e-9)


def test_positions_match_the_trajectory_within_the_stated_approximation(parsed, turn):
    _, acmi = parsed
    obj = acmi.objects["1"]
    times = np.array(acmi.timeframes)
    k = np.rint(times / 0.005).astype(int)
    lat, lon, alt = (_series(obj, f, times) for f in ("Latitude", "Longitude", "Altitude"))
    east, north, _ = _enu(lat, lon, np.zeros_like(lat), DEFAULT_REFERENCE)
    n_sim = turn.states[k, X.NORTH] * FT
    e_sim = turn.states[k, X.EAST] * FT
    assert np.abs(n_sim).max() > 2000.0 and np.abs(e_sim).max() > 600.0  # far enough to tell
    # The tangent plane (ENU) against the chart of meridian arcs and parallels, to second order
    # in the distance over the earth's radius R: the meridians converge (east off by
    # n e tan(lat0) / R) and a parallel curves away from the plane's east axis (north off by
    # e^2 tan(lat0) / 2R; the ellipsoid's varying meridian curvature adds under
    # 1.5 e2 sin cos n^2 / R < 0.005 n^2 / R); 10 % margin, and the print resolution (1 mm).
    tan0, r = math.tan(math.radians(DEFAULT_REFERENCE.latitude_deg)), 6.35e6
    assert np.all(np.abs(east - e_sim) <= 1.1 * np.abs(n_sim * e_sim) * tan0 / r + 1e-3)
    bound_n = 1.1 * e_sim**2 * tan0 / (2 * r) + 0.005 * n_sim**2 / r + 1e-3
    assert np.all(np.abs(north - n_sim) <= bound_n)
    # altitude is written unchanged, in metres (printed to the millimetre)
    assert np.max(np.abs(alt - turn.states[k, X.ALT] * FT)) <= 5e-4


def test_attitude_air_data_and_surfaces_match_the_trajectory(parsed, turn):
    _, acmi = parsed
    obj = acmi.objects["1"]
    times = np.array(acmi.timeframes)
    k = np.rint(times / 0.005).astype(int)
    st = turn.states[k]
    deg = np.degrees
    assert np.max(np.abs(_series(obj, "Roll", times) - deg(st[:, X.PHI]))) <= 6e-5
    assert np.max(np.abs(_series(obj, "Pitch", times) - deg(st[:, X.THETA]))) <= 6e-5
    yaw = _series(obj, "Yaw", times)
    assert np.all((0.0 <= yaw) & (yaw < 360.0))
    dyaw = (yaw - deg(st[:, X.PSI]) + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dyaw)) <= 6e-5
    assert deg(st[:, X.PSI]).max() > 25.0  # the turn really turns (to 29.7 deg)
    assert np.max(np.abs(_series(obj, "AOA", times) - deg(st[:, X.ALPHA]))) <= 6e-5
    assert np.max(np.abs(_series(obj, "AOS", times) - deg(st[:, X.BETA]))) <= 6e-5
    assert np.max(np.abs(_series(obj, "TAS", times) - st[:, X.VT] * FT)) <= 6e-4
    assert np.max(np.abs(_series(obj, "Throttle", times) - turn.throttle[k])) <= 6e-6
    surf = deg(turn.surfaces[k])
    for name, j, sign in (("Elevator", 0, 1), ("AileronRight", 1, 1), ("Rudder", 2, 1)):
        ratio = _series(obj, name, times)
        assert np.max(np.abs(ratio * LIMITS_DEG[name] - sign * surf[:, j])) <= 6e-6 * 30
    left = _series(obj, "AileronLeft", times)
    assert np.max(np.abs(left * 21.5 + surf[:, 1])) <= 6e-6 * 30
    assert np.max(np.abs(surf[:, 1])) > 0.5  # the ailerons moved (a sign error would show)


def _velocity_from_angles(tas, aoa, aos, roll, pitch, yaw):
    """NED velocity [m/s] of the wind-axis speed rotated by the 3-2-1 Euler angles [deg]."""
    a, b = np.radians(aoa), np.radians(aos)
    f, t, p = np.radians(roll), np.radians(pitch), np.radians(yaw)
    u, v, w = tas * np.cos(a) * np.cos(b), tas * np.sin(b), tas * np.sin(a) * np.cos(b)
    cf, sf, ct, st, cp, sp = np.cos(f), np.sin(f), np.cos(t), np.sin(t), np.cos(p), np.sin(p)
    vn = ct * cp * u + (sf * st * cp - cf * sp) * v + (cf * st * cp + sf * sp) * w
    ve = ct * sp * u + (sf * st * sp + cf * cp) * v + (cf * st * sp - sf * cp) * w
    vd = -st * u + sf * ct * v + cf * ct * w
    return np.stack([vn, ve, vd], axis=-1)


def test_the_3d_path_follows_the_recorded_attitude_and_airspeed(parsed):
    _, acmi = parsed
    obj = acmi.objects["1"]
    times = np.array(acmi.timeframes)
    lat, lon, alt = (_series(obj, f, times) for f in ("Latitude", "Longitude", "Altitude"))
    east, north, up = _enu(lat, lon, alt, DEFAULT_REFERENCE)
    pos = np.stack([north, east, -up], axis=-1)
    dt = np.diff(times)[0]
    v_path = (pos[2:] - pos[:-2]) / (2 * dt)  # central differences
    angles = [_series(obj, f, times)[1:-1] for f in ("TAS", "AOA", "AOS", "Roll", "Pitch", "Yaw")]
    v_air = _velocity_from_angles(*angles)
    err = np.linalg.norm(v_path - v_air, axis=1)
    # 1 % of the speed: central differences over 0.1 s of a 45 deg banked, 5 deg/s turn
    assert np.max(err) < 0.01 * np.min(angles[0])
    # the path's length is the integral of the true airspeed (no wind)
    length = np.sum(np.linalg.norm(np.diff(pos, axis=0), axis=1))
    tas = _series(obj, "TAS", times)
    assert length == pytest.approx(np.trapezoid(tas, times), rel=1e-3)


def test_wings_level_flight_tracks_north(parsed):
    _, acmi = parsed
    obj = acmi.objects["1"]
    times = np.array([t for t in acmi.timeframes if t <= 1.0])  # before the bank command
    lat, lon = _series(obj, "Latitude", times), _series(obj, "Longitude", times)
    east, north, _ = _enu(lat, lon, np.zeros_like(lat), DEFAULT_REFERENCE)
    bearing = math.degrees(math.atan2(east[-1] - east[0], north[-1] - north[0]))
    assert abs(bearing) < 0.01
    assert np.max(np.abs(_series(obj, "Yaw", times))) < 1e-3
    assert north[-1] - north[0] == pytest.approx(500 * FT, rel=2e-3)  # 1 s at 500 ft/s


def test_published_lengths_of_a_degree():
    # The series for the WGS-84 length of one degree (NGA; the "Latitude" and "Longitude"
    # articles): latitude 111132.92 - 559.82 cos 2p + 1.175 cos 4p - 0.0023 cos 6p m,
    # longitude 111412.84 cos p - 93.5 cos 3p + 0.118 cos 5p m (good to about 1e-5).
    for lat0 in (0.0, 34.9054, 45.0, 60.0):
        p = math.radians(lat0)
        dlat_m = 111132.92 - 559.82 * math.cos(2 * p) + 1.175 * math.cos(4 * p)
        dlat_m -= 0.0023 * math.cos(6 * p)
        dlon_m = 111412.84 * math.cos(p) - 93.5 * math.cos(3 * p) + 0.118 * math.cos(5 * p)
        ref = ReferencePoint(lat0, 10.0)
        lat, lon = local_to_geodetic(dlat_m, dlon_m, ref)
        assert lat - lat0 == pytest.approx(1.0, rel=1e-5)
        assert lon - 10.0 == pytest.approx(1.0, rel=1e-5)


def test_a_diverged_run_ends_with_an_event_and_is_removed(turn, tmp_path):
    stop = 1234
    cut = {
        f: getattr(turn, f)[:stop]
        for f in (
            "time_s",
            "states",
            "commands",
            "references",
            "reference_rates",
            "deflections",
            "surfaces",
            "throttle",
            "det_g1",
            "g2_ratio",
            "x1_dot",
        )
    }
    bad = replace(
        turn, **cut, diverged=True, diverged_at_s=6.17, reason="diverged at t = 6.170 s: test"
    )
    path = tmp_path / "bad.acmi"
    write_acmi(path, bad)
    acmi = Acmi()
    acmi.load_acmi(str(path))
    last = turn.time_s[stop - 1]
    assert acmi.timeframes[-1] == pytest.approx(last)
    assert acmi.objects["1"].removed_at == pytest.approx(last)
    text = path.read_text(encoding="utf-8-sig")
    assert "0,Event=Message|1|backstepping: diverged at t = 6.170 s: test" in text


def test_two_aircraft_are_two_objects(turn):
    other = replace(turn, states=turn.states.copy())
    other.states[:, X.EAST] += 1000.0
    text = acmi_text([(turn, "a"), (other, "b")], frame_s=1.0)
    first = [line for line in text.splitlines() if "Name=" in line]
    assert [line.split(",")[0] for line in first] == ["1", "2"]
    assert "Color=Blue" in first[0] and "Color=Red" in first[1]
    assert text.count("\n#") == 21  # 0..20 s, one frame a second


def test_decimation_keeps_the_last_sample():
    t = np.arange(0, 1001) * 0.005  # 5 s
    assert list(frame_indices(t, 0.05)) == list(range(0, 1001, 10))
    assert list(frame_indices(t, 0.3))[-2:] == [960, 1000]  # 4.8 s, then the end
    assert list(frame_indices(t, 0.001)) == list(range(1001))  # finer than the samples
    assert frame_indices(np.zeros(0), 0.05).size == 0


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"frame_s": 0.0}, "frame interval"),
        ({"frame_s": float("nan")}, "frame interval"),
        ({"reference_time": "2001-06-01 19:00"}, "reference time"),
    ],
)
def test_bad_options_are_refused(turn, kwargs, words):
    with pytest.raises(ValueError, match=words):
        acmi_text(turn, **kwargs)


def test_bad_reference_points_are_refused():
    with pytest.raises(ValueError, match="latitude"):
        ReferencePoint(90.0, 0.0)
    with pytest.raises(ValueError, match="longitude"):
        ReferencePoint(0.0, 181.0)


def test_no_trajectory_is_refused():
    with pytest.raises(ValueError, match="at least one"):
        acmi_text([])
