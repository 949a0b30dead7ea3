"""Names, units and indices of the plant state and input (Stevens & Lewis order)."""

from __future__ import annotations

from enum import IntEnum


class X(IntEnum):
    """Index of each of the 13 plant states."""

    VT = 0
    ALPHA = 1
    BETA = 2
    PHI = 3
    THETA = 4
    PSI = 5
    P = 6
    Q = 7
    R = 8
    NORTH = 9
    EAST = 10
    ALT = 11
    POWER = 12


class U(IntEnum):
    """Index of each of the 4 plant inputs."""

    THROTTLE = 0
    ELEVATOR = 1
    AILERON = 2
    RUDDER = 3


STATE_NAMES = (
    "vt",
    "alpha",
    "beta",
    "phi",
    "theta",
    "psi",
    "p",
    "q",
    "r",
    "north",
    "east",
    "alt",
    "power",
)
STATE_UNITS = (
    "ft/s",
    "rad",
    "rad",
    "rad",
    "rad",
    "rad",
    "rad/s",
    "rad/s",
    "rad/s",
    "ft",
    "ft",
    "ft",
    "percent",
)
INPUT_NAMES = ("throttle", "elevator", "aileron", "rudder")
INPUT_UNITS = ("1", "rad", "rad", "rad")
NX = len(STATE_NAMES)
NU = len(INPUT_NAMES)
