"""Tacview ACMI 2.2 replays of closed-loop runs (text format, one object per aircraft).

A file opens in Tacview (or any ACMI 2.2 reader) as a 3-D replay: the header, the global object
0 (``ReferenceTime``, ``ReferenceLongitude``, ``ReferenceLatitude``, ``DataSource``, ``Title``),
then one time frame ``#t`` per recorded sample with, for each aircraft,

- ``T=lon|lat|alt|roll|pitch|yaw``: longitude and latitude as offsets from the reference [deg],
  altitude [m], bank phi, pitch theta and yaw psi (clockwise from true north) [deg];
- ``AOA``, ``AOS`` [deg], ``TAS`` [m/s], ``Throttle`` (0..1);
- the surfaces as ratios of their position limits (25, 21.5, 30 deg): ``Elevator`` =
  de / 25 deg (positive trailing edge down), ``AileronRight`` = da / 21.5 deg and
  ``AileronLeft`` = -da / 21.5 deg (each positive trailing edge down: a positive da, which rolls
  the aircraft left, lowers the right aileron), ``Rudder`` = dr / 30 deg (positive trailing edge
  left): Stevens & Lewis sign conventions. Without actuators a command beyond the limit gives a
  ratio beyond +-1.

Coordinates. The simulation is flat-earth: north, east [ft] from where the run starts, altitude
[ft] above sea level. They are placed around a stated reference point (``ReferencePoint``,
default ``DEFAULT_REFERENCE``: Edwards AFB, 34.9054 N 117.8839 W) by the local tangent-plane
approximation on the WGS-84 ellipsoid: lat = lat0 + north / M(lat0), lon = lon0 + east /
(N(lat0) cos lat0), with M and N the meridian and prime-vertical radii of curvature at the
reference latitude; altitude is written unchanged (metres MSL). ``geodetic_to_local`` inverts it
exactly. Against true geodesic distances the east coordinate is off by a relative
|north| tan(lat0) / M (the meridians converge): 0.055 % at the default reference for a run that
goes 5 km north (under 3 m over 5 km east); north distances are exact to second order, and the
altitude ignores the earth's curvature (d^2 / 2R: 2 m at 5 km), as the simulation does.

Wind. A run in moving air (``Trajectory.air_velocity_ned``: wind, turbulence or gusts) writes,
for each aircraft, ``AOA``, ``AOS`` and ``TAS`` relative to the whole air mass (what the vanes
and the pitot read), the air's velocity at the aircraft as ``WindSpeed`` [m/s, horizontal],
``WindDirection`` [deg, where it blows from] and ``WindVertical`` [m/s, up] (properties Tacview
keeps and shows in its raw telemetry), and a second object, the aircraft's **still-air track**
(``Misc+Minor``, grey, CallSign "<label> still air"): where the aircraft would be had the air not
moved, its position less the air's displacement integrated along the run (trapezoids). The two
tracks part at the wind's speed: the replay shows the drift.

A diverged run ends at its last good sample; the file then says why (an event) and removes the
aircraft. Frames are decimated to one every ``frame_s`` (default 0.05 s, 20 Hz) and the last
sample is always kept. The text is UTF-8 with a byte-order mark, as Tacview suggests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path

import numpy as np

from flightctl.io import write_atomic
from flightctl.model.actuators import surface_limits_rad
from flightctl.model.state import X
from flightctl.sim.trajectory import Trajectory
from flightctl.units import DEG_PER_RAD as DEG

M_PER_FT = 0.3048
"""international foot [m] (exact)"""
WGS84_A_M = 6378137.0
"""WGS-84 semi-major axis [m]"""
WGS84_F = 1.0 / 298.257223563
"""WGS-84 flattening"""
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)
"""WGS-84 first eccentricity squared"""

FILE_TYPE = "text/acmi/tacview"
FILE_VERSION = "2.2"
DEFAULT_FRAME_S = 0.05
"""default time between frames [s] (20 Hz: smooth in Tacview, 1/10 of the 5 ms samples)"""
DEFAULT_REFERENCE_TIME = "2001-06-01T19:00:00Z"
"""default ReferenceTime (UTC; local noon at the default reference point): the simulation has
no clock, so a fixed time keeps the file reproducible"""
AIRCRAFT_NAME = "F-16C"
"""the Name Tacview looks up in its object database (its F-16 3-D model)"""
AIRCRAFT_TYPE = "Air+FixedWing"
COLORS = ("Blue", "Red", "Green", "Orange", "Violet", "Cyan", "Yellow")
"""Tacview's predefined colours, one per aircraft in turn"""


@dataclass(frozen=True)
class ReferencePoint:
    """The geodetic point where the simulation's north = east = 0 is placed [deg]."""

    latitude_deg: float
    longitude_deg: float

    def __post_init__(self) -> None:
        lat, lon = self.latitude_deg, self.longitude_deg
        if not (math.isfinite(lat) and -89.0 <= lat <= 89.0):
            # cos(lat) -> 0 at the poles: the local east scale is undefined there
            raise ValueError(f"reference latitude {lat} deg must lie in -89..89 deg")
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            raise ValueError(f"reference longitude {lon} deg must lie in -180..180 deg")

    def radii_m(self) -> tuple[float, float]:
        """(M, N): meridian and prime-vertical radii of curvature of WGS-84 here [m]."""
        s = math.sin(math.radians(self.latitude_deg))
        w = 1.0 - WGS84_E2 * s * s
        return WGS84_A_M * (1.0 - WGS84_E2) / w**1.5, WGS84_A_M / math.sqrt(w)


DEFAULT_REFERENCE = ReferencePoint(latitude_deg=34.9054, longitude_deg=-117.8839)
"""Edwards AFB, California (the USAF flight-test centre)"""


def local_to_geodetic(north_m, east_m, reference: ReferencePoint = DEFAULT_REFERENCE):
    """(latitude, longitude) [deg] of local north, east offsets [m] (tangent-plane mapping)."""
    m, n = reference.radii_m()
    lat0 = math.radians(reference.latitude_deg)
    lat = reference.latitude_deg + np.degrees(np.asarray(north_m, dtype=float) / m)
    lon = reference.longitude_deg + np.degrees(
        np.asarray(east_m, dtype=float) / (n * math.cos(lat0))
    )
    return lat, lon


def geodetic_to_local(lat_deg, lon_deg, reference: ReferencePoint = DEFAULT_REFERENCE):
    """(north, east) [m] of a latitude, longitude [deg]: the inverse of ``local_to_geodetic``."""
    m, n = reference.radii_m()
    lat0 = math.radians(reference.latitude_deg)
    north = np.radians(np.asarray(lat_deg, dtype=float) - reference.latitude_deg) * m
    east = np.radians(np.asarray(lon_deg, dtype=float) - reference.longitude_deg) * (
        n * math.cos(lat0)
    )
    return north, east


def frame_indices(time_s: np.ndarray, frame_s: float) -> np.ndarray:
    """Indices of the samples recorded: the first at or after each multiple of ``frame_s``,
    and the last sample."""
    t = np.asarray(time_s, dtype=float)
    if t.size == 0:
        return np.zeros(0, dtype=int)
    targets = np.arange(0.0, t[-1] + frame_s, frame_s)
    # a sample a rounding error before its target counts as on it
    idx = np.searchsorted(t, targets - 1e-9 * max(1.0, float(t[-1])))
    idx = idx[idx < t.size]
    return np.unique(np.append(idx, t.size - 1))


def _displacement(time_s: np.ndarray, velocity_ned: np.ndarray) -> np.ndarray:
    """The air's displacement from t = 0 (north, east, up) [ft], trapezoids of its velocity."""
    v = np.asarray(velocity_ned, dtype=float) * np.array([1.0, 1.0, -1.0])
    steps = np.diff(np.asarray(time_s, dtype=float))[:, None] * (v[1:] + v[:-1]) / 2
    return np.vstack([np.zeros((1, 3)), np.cumsum(steps, axis=0)])


def _check_time(text: str) -> str:
    for fmt in ("%Y-%m-%dT%H:%M:%SZ", "%Y-%m-%dT%H:%M:%S.%fZ"):
        try:
            datetime.strptime(text, fmt)
            return text
        except (TypeError, ValueError):
            pass
    raise ValueError(
        f"reference time {text!r} must be UTC in ISO 8601, e.g. {DEFAULT_REFERENCE_TIME}"
    )


def _escape(text: str) -> str:
    """A text property value: a comma would end the property, a line end the record."""
    return " ".join(str(text).splitlines()).replace(",", "\\,")


def _num(x: float, digits: int) -> str:
    s = f"{x:.{digits}f}"
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _runs(runs) -> list[tuple[Trajectory, str]]:
    if isinstance(runs, Trajectory):
        runs = [runs]
    out = []
    for item in runs:
        traj, label = (item, "") if isinstance(item, Trajectory) else (item[0], item[1])
        if not isinstance(traj, Trajectory):
            raise TypeError("runs must be Trajectory objects or (Trajectory, label) pairs")
        out.append((traj, label or traj.controller or "aircraft"))
    if not out:
        raise ValueError("an ACMI file needs at least one trajectory")
    return out


def acmi_text(
    runs: Trajectory | Sequence,
    reference: ReferencePoint = DEFAULT_REFERENCE,
    reference_time: str = DEFAULT_REFERENCE_TIME,
    frame_s: float = DEFAULT_FRAME_S,
    title: str | None = None,
) -> str:
    """The ACMI 2.2 text of one or more runs (``Trajectory``, or (Trajectory, label) pairs;
    the label is the aircraft's CallSign, default its controller's name)."""
    pairs = _runs(runs)
    if not (isinstance(frame_s, (int, float)) and math.isfinite(frame_s) and frame_s > 0):
        raise ValueError(f"frame interval {frame_s} s must be a positive number of seconds")
    _check_time(reference_time)
    limits = surface_limits_rad()
    frames: dict[float, list[str]] = {}
    ghosts = 0
    for i, (traj, label) in enumerate(pairs):
        oid = f"{i + 1:x}"
        st = traj.states
        idx = frame_indices(traj.time_s, frame_s)
        if idx.size == 0:
            frames.setdefault(0.0, []).append(
                f"0,Event=Message|{oid}|{_escape(label)}: no valid sample ({_escape(traj.reason)})"
            )
            continue
        lat, lon = local_to_geodetic(
            st[idx, X.NORTH] * M_PER_FT, st[idx, X.EAST] * M_PER_FT, reference
        )
        dlat, dlon = lat - reference.latitude_deg, lon - reference.longitude_deg
        alt = st[idx, X.ALT] * M_PER_FT
        roll, pitch = st[idx, X.PHI] * DEG, st[idx, X.THETA] * DEG
        yaw = np.mod(st[idx, X.PSI] * DEG, 360.0)
        air = traj.air_data if traj.air_data is not None else st[:, [X.VT, X.ALPHA, X.BETA]]
        moving = traj.air_velocity_ned
        if moving is not None:
            ghosts += 1
            gid = f"{len(pairs) + ghosts:x}"
            drift = _displacement(traj.time_s, moving)[idx]
            glat, glon = local_to_geodetic(
                (st[idx, X.NORTH] - drift[:, 0]) * M_PER_FT,
                (st[idx, X.EAST] - drift[:, 1]) * M_PER_FT,
                reference,
            )
            galt = (st[idx, X.ALT] + drift[:, 2]) * M_PER_FT
        for j, k in enumerate(idx):
            t = float(traj.time_s[k])
            de, da, dr = (traj.surfaces[k, s] / limits[s] for s in range(3))
            props = [
                "T="
                + "|".join(
                    (
                        _num(dlon[j], 9),
                        _num(dlat[j], 9),
                        _num(alt[j], 3),
                        _num(roll[j], 4),
                        _num(pitch[j], 4),
                        _num(yaw[j], 4),
                    )
                ),
                f"AOA={_num(air[k, 1] * DEG, 4)}",
                f"AOS={_num(air[k, 2] * DEG, 4)}",
                f"TAS={_num(air[k, 0] * M_PER_FT, 3)}",
                f"Throttle={_num(traj.throttle[k], 5)}",
                f"Elevator={_num(de, 5)}",
                f"AileronLeft={_num(-da, 5)}",
                f"AileronRight={_num(da, 5)}",
                f"Rudder={_num(dr, 5)}",
            ]
            if j == 0:
                props += [
                    f"Name={AIRCRAFT_NAME}",
                    f"Type={AIRCRAFT_TYPE}",
                    f"CallSign={_escape(label)}",
                    f"Color={COLORS[i % len(COLORS)]}",
                ]
            if moving is not None:
                wn, we, wd = moving[k] * M_PER_FT
                props += [
                    f"WindSpeed={_num(math.hypot(wn, we), 3)}",
                    f"WindDirection={_num(math.degrees(math.atan2(-we, -wn)) % 360.0, 2)}",
                    f"WindVertical={_num(-wd, 3)}",
                ]
            lines = frames.setdefault(t, [])
            lines.append(f"{oid}," + ",".join(props))
            if moving is not None:
                pos = "|".join(
                    (
                        _num(glon[j] - reference.longitude_deg, 9),
                        _num(glat[j] - reference.latitude_deg, 9),
                        _num(galt[j], 3),
                    )
                )
                ghost = [f"T={pos}"]
                if j == 0:
                    ghost += [
                        "Name=still-air track",
                        "Type=Misc+Minor",
                        f"CallSign={_escape(label)} still air",
                        "Color=Grey",
                    ]
                lines.append(f"{gid}," + ",".join(ghost))
            if traj.diverged and k == idx[-1]:
                lines.append(f"0,Event=Message|{oid}|{_escape(label)}: {_escape(traj.reason)}")
                lines.append(f"-{oid}")
                if moving is not None:
                    lines.append(f"-{gid}")
    out = [
        f"FileType={FILE_TYPE}",
        f"FileVersion={FILE_VERSION}",
        f"0,ReferenceTime={reference_time}",
        f"0,ReferenceLongitude={_num(reference.longitude_deg, 9)}",
        f"0,ReferenceLatitude={_num(reference.latitude_deg, 9)}",
        "0,DataSource=flightctl (F-16 closed-loop simulation)",
    ]
    if title:
        out.append(f"0,Title={_escape(title)}")
    for t in sorted(frames):
        out.append(f"#{_num(t, 6)}")
        out += frames[t]
    return "\n".join(out) + "\n"


def write_acmi(
    path: str | Path,
    runs: Trajectory | Sequence,
    reference: ReferencePoint = DEFAULT_REFERENCE,
    reference_time: str = DEFAULT_REFERENCE_TIME,
    frame_s: float = DEFAULT_FRAME_S,
    title: str | None = None,
) -> Path:
    """Write ``acmi_text(...)`` to ``path`` atomically (UTF-8 with BOM); returns the path."""
    text = acmi_text(runs, reference, reference_time, frame_s, title)
    path = Path(path)
    write_atomic(path, text.encode("utf-8-sig"))
    return path


__all__ = [
    "DEFAULT_FRAME_S",
    "DEFAULT_REFERENCE",
    "DEFAULT_REFERENCE_TIME",
    "ReferencePoint",
    "acmi_text",
    "frame_indices",
    "geodetic_to_local",
    "local_to_geodetic",
    "write_acmi",
]
