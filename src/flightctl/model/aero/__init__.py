"""Aerodynamic models of the F-16: Morelli (1998) polynomials, Stevens & Lewis tables and the
DAVE-ML model of NASA's check cases."""

from flightctl.model.aero.base import AeroCoefficients, AeroModel
from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.aero.tables import TableAero

__all__ = [
    "AERO_MODELS",
    "AeroCoefficients",
    "AeroModel",
    "DaveMLAero",
    "MorelliAero",
    "TableAero",
    "aero_model",
]

AERO_MODELS = ("morelli", "tables", "tables-aerobench", "daveml")
"""the names of the aero models at the CLI and in TOML (the one list of them):
"tables-aerobench" is the table transcription AeroBench flies (``TableAero("aerobench")``),
"daveml" NASA's DAVE-ML F-16 of the check cases"""


def aero_model(name) -> AeroModel:
    """The aero model called ``name`` (``AERO_MODELS``); a model object passes through."""
    if hasattr(name, "coefficients"):
        return name
    if name == "morelli":
        return MorelliAero()
    if name == "tables":
        return TableAero()
    if name == "tables-aerobench":
        return TableAero("aerobench")
    if name == "daveml":
        return DaveMLAero()
    raise ValueError(f"unknown aero model {name!r}: use one of {', '.join(AERO_MODELS)}")
