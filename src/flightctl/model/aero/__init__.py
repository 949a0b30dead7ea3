"""Aerodynamic models of the F-16: Morelli (1998) polynomials and Stevens & Lewis tables."""

from flightctl.model.aero.base import AeroCoefficients, AeroModel
from flightctl.model.aero.morelli import MorelliAero

__all__ = ["AeroCoefficients", "AeroModel", "MorelliAero", "aero_model"]


def aero_model(name: str) -> AeroModel:
    """The aero model called ``name`` at the CLI: "morelli" or "tables"."""
    if name == "morelli":
        return MorelliAero()
    if name == "tables":
        from flightctl.model.aero.tables import TableAero

        return TableAero()
    raise ValueError(f"unknown aero model {name!r}: use 'morelli' or 'tables'")
