"""The F-16 plant: pure functions of (state, input, parameters)."""

from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import ATMOSPHERES, US1976, StevensLewisADC
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.params import F16Params, f16_params
from flightctl.model.state import INPUT_NAMES, INPUT_UNITS, STATE_NAMES, STATE_UNITS, U, X

__all__ = [
    "ATMOSPHERES",
    "F16",
    "F16Params",
    "INPUT_NAMES",
    "INPUT_UNITS",
    "MorelliAero",
    "STATE_NAMES",
    "STATE_UNITS",
    "StevensLewisADC",
    "U",
    "US1976",
    "X",
    "f16_params",
    "state_derivative",
]
