"""Units and sign conventions of DAVE-ML variables, and the checks at a model's boundary.

DAVE-ML (AIAA S-119) writes units as short strings ("ft_s", "deg", "rad_s", "slugft2", "nd",
"pct") and signs as free text ("trailing edge down", "+TED", "right wing down"). A model is
bound to the plant through ``Port``s: each port names a standard variable, the unit the plant
gives or expects it in, and the sign conventions that mean the plant's convention (or its
opposite). Binding converts the value into the model's declared unit and flips the sign when
the model declares the opposite convention; a unit of another dimension, an unknown unit or a
sign that is neither convention is a one-line error naming the variable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flightctl.units import FPS_PER_KT, FT_PER_M, LBF_PER_N, SLUG_PER_KG

UNITS: dict[str, tuple[str, float]] = {
    "": ("1", 1.0),
    "nd": ("1", 1.0),
    "frac": ("1", 1.0),
    "pct": ("1", 0.01),
    "ft": ("length", 1.0),
    "m": ("length", FT_PER_M),
    "ft2": ("area", 1.0),
    "ft_s": ("speed", 1.0),
    "m_s": ("speed", FT_PER_M),
    "kt": ("speed", FPS_PER_KT),
    "nmi_h": ("speed", FPS_PER_KT),
    "ft_s2": ("acceleration", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "rad": ("angle", 1.0),
    "deg_s": ("angular rate", math.pi / 180.0),
    "rad_s": ("angular rate", 1.0),
    "lbf": ("force", 1.0),
    "lb": ("force", 1.0),
    "N": ("force", LBF_PER_N),
    "ftlbf": ("moment", 1.0),
    "lbfft": ("moment", 1.0),
    "Nm": ("moment", LBF_PER_N * FT_PER_M),
    "slug": ("mass", 1.0),
    "kg": ("mass", SLUG_PER_KG),
    "slugft2": ("inertia", 1.0),
    "kgm2": ("inertia", SLUG_PER_KG * FT_PER_M**2),
    "slug_ft3": ("density", 1.0),
    "lbf_ft2": ("pressure", 1.0),
    "dgR": ("temperature", 1.0),
    "R": ("temperature", 1.0),
    "K": ("temperature", 1.8),
}
"""DAVE-ML unit -> (dimension, factor to the package unit of that dimension): ft, ft/s, rad,
rad/s, lbf, slug, degrees Rankine; "pct" is a fraction times 100"""


class UnitError(ValueError):
    """A unit or sign at a model's boundary that cannot be converted (one line)."""


def unit_factor(unit: str, where: str) -> tuple[str, float]:
    """(dimension, factor to the package unit) of a DAVE-ML unit string."""
    try:
        return UNITS[unit.strip()]
    except KeyError:
        raise UnitError(
            f"{where}: unknown unit {unit!r} (known: {', '.join(sorted(k for k in UNITS if k))})"
        ) from None


def conversion(from_unit: str, to_unit: str, where: str) -> float:
    """The factor that turns a value in ``from_unit`` into ``to_unit`` (same dimension)."""
    dim_a, fa = unit_factor(from_unit, where)
    dim_b, fb = unit_factor(to_unit, where)
    if dim_a != dim_b:
        raise UnitError(
            f"{where}: unit {to_unit!r} ({dim_b}) cannot hold a value in {from_unit!r} ({dim_a})"
        )
    return fa / fb


def _norm(sign: str) -> str:
    return " ".join(sign.replace("+", " ").split()).lower()


@dataclass(frozen=True)
class Port:
    """One boundary variable of a DAVE-ML model as the plant sees it."""

    name: str
    """the variable's name in the model (an AIAA S-119 standard name, e.g. "angleOfAttack")"""
    unit: str
    """the unit the plant gives (input) or expects (output) the value in, DAVE-ML spelling"""
    signs: tuple[str, ...] = ()
    """sign declarations that mean the plant's convention ("+" and case ignored); empty: any"""
    opposite: tuple[str, ...] = ()
    """sign declarations of the opposite convention (the value is negated)"""

    def factor(self, declared_unit: str, declared_sign: str | None, where: str) -> float:
        """The factor from the plant's value to the model's (input direction)."""
        k = conversion(self.unit, declared_unit, where)
        if declared_sign is None or not (self.signs or self.opposite):
            return k
        sign = _norm(declared_sign)
        if sign in {_norm(s) for s in self.signs}:
            return k
        if sign in {_norm(s) for s in self.opposite}:
            return -k
        accepted = ", ".join(repr(s) for s in (*self.signs, *self.opposite))
        raise UnitError(
            f"{where}: sign {declared_sign!r} is not a known convention for {self.name} "
            f"(accepted: {accepted})"
        )
