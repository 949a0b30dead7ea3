"""The plant seam of the closed loop: which equations of motion the truth flies.

A plant has a raw state (``n_states`` numbers), its rates ``derivative(x, u)`` for the input
``[throttle, elevator, aileron, rudder]``, and ``measured(x, throttle)``: the 13-state
flat-Earth equivalent (``flightctl.model.state.X``) that the controllers, the sensors, the
metrics and the divergence checks read. Three plants (``PlantKind``):

* ``flat``: the Stevens & Lewis flat-Earth F-16 of the paper (``flightctl.model.dynamics``),
  whose raw state *is* the 13-vector: ``measured`` is the identity, so the closed loop compiles
  to the same step as without the seam;
* ``round-earth``: the same F-16 (``plant_aero``, the Stevens & Lewis engine with its lag and
  mass properties) over the rotating WGS-84 Earth (``flightctl.model.round_earth``);
* ``nesc``: NASA's DAVE-ML F-16 of the check cases (aero, propulsion without lag, inertia at
  25 % c.g.) over the rotating WGS-84 Earth.

Round-Earth plants start at a ``Site`` (latitude, longitude and course), which is also the
origin of the tangent plane whose north and east the 13-vector reports; they read US-1976 at
the geodetic (geometric) altitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.nesc_f16 import DaveMLPropulsion, LaggedEngine, nesc_params
from flightctl.model.params import F16Params, f16_params
from flightctl.model.round_earth import RX, RoundEarthF16
from flightctl.model.state import NX, X
from flightctl.options import Option


class PlantKind(Option):
    """Which equations of motion and vehicle the truth flies."""

    FLAT = "flat"
    """the paper's Stevens & Lewis flat-Earth F-16 (default)"""
    ROUND_EARTH = "round-earth"
    """the same F-16 over the rotating WGS-84 Earth"""
    NESC = "nesc"
    """NASA's DAVE-ML F-16 of the check cases over the rotating WGS-84 Earth"""


@dataclass(frozen=True)
class Site:
    """Where a round-Earth flight starts (default: NASA's case 11 above First Flight airport,
    Kill Devil Hills, NC, heading north-east)."""

    lat_deg: float = 36.019166667
    """geodetic latitude [deg]"""
    lon_deg: float = -75.674444444
    """longitude [deg], east positive"""
    course_deg: float = 45.0
    """initial true heading [deg], clockwise from north: the course of the air velocity (over
    the Earth too in still air)"""

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "course_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"site.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"site.{name} must be finite, got {value!r}")
        if not -90.0 < self.lat_deg < 90.0:
            raise ValueError(f"site.lat_deg = {self.lat_deg} must lie strictly inside (-90, 90)")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ValueError(f"site.lon_deg = {self.lon_deg} must lie in [-180, 180]")


class FlatPlant:
    """The flat-Earth F-16 behind the plant interface (raw state = the 13-vector)."""

    def __init__(self, f16: F16):
        self.f16 = f16
        """the Stevens & Lewis plant"""
        self.n_states = NX

    def derivative(self, x, u, air=None, surface_loss=None):
        """``flightctl.model.dynamics.state_derivative`` (in the air mass's motion ``air``, with
        the lost surface fractions ``surface_loss``)"""
        return state_derivative(x, u, self.f16, air, surface_loss)

    def altitude(self, x):
        """the altitude state [ft]"""
        return x[X.ALT]

    def measured(self, x, throttle):
        """the state itself"""
        return x

    def measured_rates(self, x, throttle, xdot):
        """d/dt of ``measured``: the state's own rates"""
        return xdot

    def navigation(self, x):
        """no geodetic position on the flat Earth"""
        return None

    def raw_from_measured(self, x13, raw_ref, wind_ned=None):
        """the 13-vector itself (relative to the air mass, whatever its wind)"""
        return np.asarray(x13, dtype=float)


class RoundPlant:
    """A ``RoundEarthF16`` behind the plant interface, in the mean wind ``wind`` (a function
    of the geodetic altitude [ft] giving the wind in NED [ft/s]; None: still air). Its 13-state
    equivalent is relative to that wind, as the flat Earth's states are."""

    def __init__(self, plant: RoundEarthF16, wind=None):
        self.plant = plant
        """the round-Earth equations"""
        self.n_states = plant.n_states
        self.wind = wind
        """altitude [ft] -> mean wind (north, east, down) [ft/s], or None (still air)"""

    def _wind(self, x):
        return None if self.wind is None else self.wind(self.altitude(x))

    def derivative(self, x, u, air=None, surface_loss=None):
        """``RoundEarthF16.derivative`` in the plant's mean wind at ``x`` (the states being
        inertial, the shear acts through the wind at the altitude flown, not through a term of
        its own) and the gusts of the air mass's motion ``air`` (its mean wind is the plant's
        own, read here from ``wind`` as ``measured`` reads it), with the lost surface fractions
        ``surface_loss``"""
        gust = None
        if air is not None and (air.gust_body is not None or air.gust_rates is not None):
            zero = ca.SX.zeros(3)
            gust = (
                zero if air.gust_body is None else air.gust_body,
                zero if air.gust_rates is None else air.gust_rates,
            )
        return self.plant.derivative(x, u, self._wind(x), surface_loss, gust)

    def altitude(self, x):
        """the geodetic altitude [ft]"""
        return self.plant.kinematics(x).alt

    def measured(self, x, throttle):
        """``RoundEarthF16.measured`` in the mean wind"""
        return self.plant.measured(x, throttle, self._wind(x))

    def measured_rates(self, x, throttle, xdot):
        """d/dt of ``measured`` along ``xdot`` (a forward directional derivative)"""
        return ca.jtimes(self.measured(x, throttle), x, xdot)

    def navigation(self, x):
        """(latitude [rad], longitude [rad], velocity relative to the Earth in NED [ft/s])"""
        kin = self.plant.kinematics(x)
        return kin.lat, kin.lon, kin.v_ned

    def raw_from_measured(self, x13, raw_ref, wind_ned=None):
        """The raw state at t = 0 at ``raw_ref``'s latitude and longitude whose 13-state
        equivalent is ``x13`` in the mean wind ``wind_ned`` (NED [ft/s] at the aircraft; None:
        still air): a perturbed initial condition of a trimmed ``raw_ref``."""
        kin = self.plant.kinematics(ca.DM(np.asarray(raw_ref, dtype=float)))
        return self.plant.state_from_measured(x13, float(kin.lat), float(kin.lon), wind_ned)


def plant_state_size(kind: PlantKind) -> int:
    """Length of a plant kind's raw state: 13 on the flat Earth; the round Earth's rigid-body
    states and the Earth's angle, plus the power state of the Stevens & Lewis engine."""
    kind = PlantKind.parse(kind, "plant")
    if kind is PlantKind.FLAT:
        return NX
    return RX.EARTH_ANGLE + 1 + (1 if kind is PlantKind.ROUND_EARTH else 0)


def nominal_params(kind: PlantKind) -> F16Params:
    """The truth's nominal mass, inertia and c.g. (exact inertia constants)."""
    kind = PlantKind.parse(kind, "plant")
    return nesc_params() if kind is PlantKind.NESC else f16_params(inertia_constants="exact")


def round_atmosphere(atmosphere) -> US1976:
    """The atmosphere a round-Earth plant reads: US-1976 at geometric altitude."""
    if not isinstance(atmosphere, US1976):
        raise ValueError(
            "the round-Earth plants read the US-1976 atmosphere at geometric altitude: use "
            "atmosphere us76"
        )
    return replace(atmosphere, geometric=True)


def truth_of(kind: PlantKind, aero, atmosphere, params: F16Params, site: Site):
    """The truth plant object (``F16`` or ``RoundEarthF16``) of a plant kind."""
    kind = PlantKind.parse(kind, "plant")
    if kind is PlantKind.FLAT:
        return F16(aero=aero, atmosphere=atmosphere, params=params)
    return RoundEarthF16(
        aero=aero,
        params=params,
        propulsion=DaveMLPropulsion() if kind is PlantKind.NESC else LaggedEngine(),
        atmosphere=round_atmosphere(atmosphere),
        origin_deg=(site.lat_deg, site.lon_deg),
    )


def plant_interface(truth, wind=None):
    """The plant interface of a truth plant object (``wind``: a round-Earth plant's mean wind,
    ``RoundPlant``; the flat Earth's states are relative to the air mass, and need none)."""
    if isinstance(truth, RoundEarthF16):
        return RoundPlant(truth, wind)
    return FlatPlant(truth)


def plant_aero_of(kind: PlantKind, aero):
    """The truth's aerodynamics: the nesc plant flies the DAVE-ML file's (``aero`` must be
    that or the default Morelli model, which it replaces)."""
    kind = PlantKind.parse(kind, "plant")
    if kind is not PlantKind.NESC or isinstance(aero, DaveMLAero):
        return aero
    if aero != MorelliAero():
        raise ValueError(
            f"plant nesc flies the DAVE-ML F-16's aerodynamics; plant_aero {aero.name!r} "
            "cannot be combined with it (leave plant_aero at its default or give 'daveml')"
        )
    return DaveMLAero()
