"""The discrete gust of MIL-F-8785C (3.7.4): the "1-cosine" shape, along one body axis.

With x = V (t - start) the distance flown into the gust, d_m the gust length and v_m its
amplitude, the ramp of the standard is

    v(x) = 0                               x < 0
    v(x) = v_m / 2 (1 - cos(pi x / d_m))   0 <= x <= d_m
    v(x) = v_m                             x > d_m

(the gust builds up over d_m and then holds); ``shape = "pulse"`` is the full 1-cosine of length
2 d_m that returns to zero, which is the ramp followed by an opposite ramp d_m later (the two
halves are exactly v_m / 2 (1 - cos(pi x / d_m)) over 0 <= x <= 2 d_m). The gust velocity is a
motion of the air along the body axis named (u forward, v right, w down), so a positive w gust is
a downdraft. Several gusts add.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

AXES = ("u", "v", "w")
"""body axes a gust may act along"""
SHAPES = ("ramp", "pulse")


@dataclass(frozen=True)
class Gust:
    """One discrete 1-cosine gust (numbers of the run)."""

    axis: str
    """"u", "v" or "w": the body axis of the gust velocity"""
    amplitude_fps: float
    """v_m [ft/s] (either sign)"""
    length_ft: float
    """d_m: the distance over which the gust builds up [ft]"""
    start_s: float
    """when the aircraft enters the gust [s]"""
    shape: str = "ramp"
    """"ramp" (up and hold, the standard's) or "pulse" (up and back down over 2 d_m)"""

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ValueError(f"gust axis must be one of {', '.join(AXES)}, got {self.axis!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"gust shape must be one of {', '.join(SHAPES)}, got {self.shape!r}")
        for name in ("amplitude_fps", "length_ft", "start_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"gust {name} must be a finite number, got {v!r}")
        if not self.length_ft > 0:
            raise ValueError(f"gust length_ft = {self.length_ft} must be positive")
        if self.start_s < 0:
            raise ValueError(f"gust start_s = {self.start_s} must be >= 0")

    def velocity(self, time_s, speed_fps: float) -> np.ndarray:
        """The gust velocity [ft/s] at times ``time_s`` for an aircraft at ``speed_fps``."""
        x = speed_fps * (np.asarray(time_s, dtype=float) - self.start_s)
        v = _ramp(x, self.amplitude_fps, self.length_ft)
        if self.shape == "pulse":
            v = v - _ramp(x - self.length_ft, self.amplitude_fps, self.length_ft)
        return v


def _ramp(x: np.ndarray, vm: float, dm: float) -> np.ndarray:
    inside = 0.5 * vm * (1.0 - np.cos(math.pi * np.clip(x, 0.0, dm) / dm))
    return np.where(x < 0.0, 0.0, inside)


def gust_velocities(gusts, time_s, speed_fps: float) -> np.ndarray:
    """The sum of ``gusts`` along (u, v, w) at times ``time_s``: (3, len(time_s)) [ft/s]."""
    t = np.asarray(time_s, dtype=float)
    out = np.zeros((3, t.size))
    for g in gusts:
        out[AXES.index(g.axis)] += g.velocity(t, speed_fps)
    return out


__all__ = ["AXES", "SHAPES", "Gust", "gust_velocities"]
