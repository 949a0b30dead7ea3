"""What every aerodynamic model provides.

An aero model maps the air-relative state and the surface deflections to the six body-axis
coefficients about the actual c.g. Models are plain objects whose ``coefficients`` method works
on floats, NumPy arrays and CasADi ``SX``/``MX`` expressions alike, so the same code serves
numeric evaluation, symbolic differentiation and code generation.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol


class AeroCoefficients(NamedTuple):
    """Total nondimensional coefficients, body axes, about the actual c.g."""

    cx: object
    """X force, positive forward"""
    cy: object
    """Y force, positive right"""
    cz: object
    """Z force, positive down"""
    cl: object
    """rolling moment, positive right wing down"""
    cm: object
    """pitching moment, positive nose up"""
    cn: object
    """yawing moment, positive nose right"""


class AeroModel(Protocol):
    """Protocol of an aerodynamic model (see ``MorelliAero`` and ``TableAero``)."""

    name: str
    """short name used at the CLI and in reports ("morelli", "tables")"""
    alpha_range_rad: tuple[float, float]
    """angle-of-attack range of the underlying data [rad]; outside it results are extrapolated"""
    beta_range_rad: tuple[float, float]
    """sideslip range of the underlying data [rad]"""

    def coefficients(
        self, alpha, beta, p, q, r, vt, de, da, dr, xcg: float, b: float, cbar: float
    ) -> AeroCoefficients:
        """Coefficients at alpha, beta [rad], body rates p, q, r [rad/s], airspeed vt [ft/s],
        deflections de, da, dr [rad] and c.g. ``xcg`` [fraction of cbar]; span ``b`` and chord
        ``cbar`` [ft] make the rates nondimensional."""
        ...
