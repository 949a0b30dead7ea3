"""The air mass's mean motion: a horizontal steady wind and its shear with altitude.

The wind is given by its speed and the direction it blows **from** (the meteorological
convention: a wind from 270 deg blows toward the east), horizontal, in north-east-down axes:

    W_ned(h) = W(h) * (-cos psi_w, -sin psi_w, 0)

with one of three profiles W(h) (``Shear``; the profile is structure, its numbers run inputs):

* ``NONE``: W(h) = speed, the same at every altitude;
* ``LINEAR``: W(h) = speed + gradient * (h - h_ref), a wind gradient (it may pass through zero
  and reverse);
* ``LOG``: the logarithmic profile of MIL-F-8785C 3.7.3.3, W(h) = W20 ln(h / z0) / ln(20 ft /
  z0), with ``speed`` the wind at 20 ft and z0 the roughness height (2 ft, or 0.15 ft for
  approach and landing); the altitude is taken as height above a flat ground at 0 ft, and below
  z0 the wind is zero.

The plant's states stay relative to this air mass (``flightctl.model.dynamics``), so the
dynamics see the wind only through its rate of change along the flight path,
dW_ned/dt = dW_ned/dh * h_dot, and the position moves with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import casadi as ca
import numpy as np

from flightctl.data import load
from flightctl.options import Option

N_WIND_PARAMS = 5
"""run parameters of a wind: speed, from-direction, gradient, reference altitude, roughness"""


class Shear(Option):
    """The wind's profile with altitude (compile-time)."""

    NONE = "none"
    """the same wind at every altitude"""
    LINEAR = "linear"
    """a constant gradient about a reference altitude"""
    LOG = "log"
    """MIL-F-8785C's logarithmic profile near the ground"""


def _shear_data() -> dict:
    return load("mil_f_8785c")["wind_shear"]


@dataclass(frozen=True)
class Wind:
    """A steady horizontal wind (run inputs) and its shear profile (structure)."""

    speed_fps: float = 0.0
    """wind speed [ft/s]: at every altitude (NONE), at ``reference_altitude_ft`` (LINEAR), at
    20 ft (LOG)"""
    from_rad: float = 0.0
    """direction the wind blows from, clockwise from true north [rad]"""
    shear: Shear = Shear.NONE
    """the profile with altitude (compile-time)"""
    gradient_fps_per_ft: float = 0.0
    """LINEAR: change of the wind speed per foot of altitude [1/s]"""
    reference_altitude_ft: float = 0.0
    """LINEAR: the altitude where the wind is ``speed_fps`` [ft]"""
    roughness_ft: float = field(default_factory=lambda: _shear_data()["roughness_ft"]["other"])
    """LOG: the roughness height z0 [ft] (MIL-F-8785C: 2 ft, 0.15 ft on approach)"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "shear", Shear.parse(self.shear, "wind shear"))
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "shear":
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"wind.{f.name} must be a finite number, got {v!r}")
        if self.speed_fps < 0:
            raise ValueError(f"wind.speed_fps = {self.speed_fps} must be >= 0 (use from_rad)")
        if not self.roughness_ft > 0:
            raise ValueError(f"wind.roughness_ft = {self.roughness_ft} must be positive")

    def vector(self) -> np.ndarray:
        """The run parameters [speed, from, gradient, reference altitude, roughness]."""
        return np.array(
            [
                self.speed_fps,
                self.from_rad,
                self.gradient_fps_per_ft,
                self.reference_altitude_ft,
                self.roughness_ft,
            ],
            dtype=float,
        )

    def structure(self) -> Wind:
        """The compile-time part: the profile, every number at its default."""
        return Wind(shear=self.shear)

    def with_vector(self, v) -> Wind:
        """This wind's profile with the numbers of ``vector()``-ordered ``v``."""
        s, d, g, h, z = (float(x) for x in v)
        return replace(
            self,
            speed_fps=s,
            from_rad=d,
            gradient_fps_per_ft=g,
            reference_altitude_ft=h,
            roughness_ft=z,
        )


def wind_profile(shear: Shear, params, alt):
    """(W(h), dW/dh) [ft/s, 1/s] of the profile at altitude ``alt`` [ft]; ``params`` the run
    parameters of ``Wind.vector`` (CasADi or NumPy)."""
    speed, gradient, h_ref, z0 = params[0], params[2], params[3], params[4]
    shear = Shear.parse(shear, "wind shear")
    if shear is Shear.NONE:
        return speed, 0.0 * speed
    if shear is Shear.LINEAR:
        return speed + gradient * (alt - h_ref), gradient + 0.0 * alt
    h20 = _shear_data()["reference_height_ft"]
    above = alt > z0
    scale = speed / ca.log(h20 / z0)
    h = ca.fmax(alt, z0)
    return ca.if_else(above, scale * ca.log(h / z0), 0.0), ca.if_else(above, scale / h, 0.0)


def wind_ned(shear: Shear, params, alt):
    """(W_ned, dW_ned/dh) as 3-vectors (north, east, down) [ft/s, 1/s] at altitude ``alt``."""
    w, dw = wind_profile(shear, params, alt)
    to_n, to_e = -ca.cos(params[1]), -ca.sin(params[1])
    return ca.vertcat(w * to_n, w * to_e, 0.0), ca.vertcat(dw * to_n, dw * to_e, 0.0)


__all__ = ["N_WIND_PARAMS", "Shear", "Wind", "wind_ned", "wind_profile"]
