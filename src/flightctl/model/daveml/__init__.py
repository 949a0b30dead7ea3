"""DAVE-ML (AIAA S-119) models compiled into the CasADi core.

``read(path)`` parses a file into a ``DaveModel`` whose variables are CasADi expressions of its
inputs (``reader``); ``run_checks`` runs the file's own check cases (``checkdata``); ``Port``
binds a model's standard variables to the plant's units and signs (``units``). The five
DAVE-ML files of NASA's F-16 check cases ship with the package (``shipped``).
"""

from __future__ import annotations

from functools import cache
from importlib import resources
from pathlib import Path

from flightctl.model.daveml.checkdata import CheckResult, run_checks
from flightctl.model.daveml.errors import DaveMLError
from flightctl.model.daveml.reader import DaveModel, parse, read
from flightctl.model.daveml.units import Port, UnitError

__all__ = [
    "SHIPPED",
    "CheckResult",
    "DaveMLError",
    "DaveModel",
    "Port",
    "UnitError",
    "load_shipped",
    "parse",
    "port_factor",
    "read",
    "run_checks",
    "shipped",
]

SHIPPED = ("F16_aero", "F16_prop", "F16_inertia", "F16_control", "F16_gnc")
"""the DAVE-ML files of NASA's F-16 check cases (TM-2015-218675) shipped in
``flightctl/data/daveml`` (gzip; provenance in ``PROVENANCE.md`` there)"""


def shipped(name: str) -> Path:
    """The path of a shipped DAVE-ML file (``SHIPPED`` names)."""
    if name not in SHIPPED:
        raise ValueError(f"no shipped DAVE-ML model {name!r}: use one of {', '.join(SHIPPED)}")
    root = resources.files("flightctl.data").joinpath("daveml")
    return Path(str(root.joinpath(f"{name}.dml.gz")))


@cache
def load_shipped(name: str) -> DaveModel:
    """The parsed shipped model ``name`` (parsed once per process)."""
    return read(shipped(name))


def port_factor(model: DaveModel, port: Port) -> float:
    """The factor from the plant's value of ``port`` to ``model``'s (input direction; an output
    is divided by it): its declared unit and sign convention (``Port.factor``)."""
    v = model.variable(port.name)
    return port.factor(v.units, v.sign, f"{model.source}: <variableDef varID='{v.var_id}'>")
