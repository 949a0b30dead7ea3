"""flightctl: nonlinear and adaptive flight control on the F-16 benchmark.

The public API in one place. Importing it has no side effects (nothing is compiled or written)
and is cheap: the names below are imported on first use.

    >>> from flightctl import ClosedLoopConfig, controller, paper_modeling_error, simulate
    >>> cfg = ClosedLoopConfig(controller=controller("adaptive", gains={"k2": 10.0}))
    >>> traj = simulate(cfg, modeling_error=paper_modeling_error())

Type checkers and IDEs see every name through the ``TYPE_CHECKING`` imports below; at run time
the same names are loaded on first use (``import flightctl`` stays cheap).
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

try:
    __version__ = version("flightctl")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

LAYERS = (
    (
        "units",
        "plugins",
        "io",
        "memory",
        "data",
        "options",
        "optional",
        "validation",
        "progress",
        "figure",
        "display",
    ),
    ("model",),
    ("analysis",),
    ("uncertainty",),
    ("control",),
    ("sim",),
    ("metrics",),
    ("campaigns",),
    ("league",),
    ("tuning",),
    ("plots",),
    ("report",),
    ("falsify",),
    ("envs",),
    ("commands", "cli"),
)
"""The package's layers, lowest first: a module imports only from its own layer or a lower one
(``tests/test_layers.py`` enforces it). Base modules (units, file I/O, data, option and
validation helpers) -> the plant model -> its analysis (trim, linearisation, the affine split,
the assumption checks) -> modeling errors -> controllers -> the closed-loop simulation ->
metrics -> campaigns -> plots -> reports -> falsification -> the reinforcement-learning
environments -> the command line."""


if TYPE_CHECKING:
    from flightctl.analysis.affine import AffineSplit as AffineSplit
    from flightctl.analysis.affine import split_terms as split_terms
    from flightctl.analysis.linearize import LinearModel as LinearModel
    from flightctl.analysis.linearize import linearize as linearize
    from flightctl.analysis.trim import TrimCondition as TrimCondition
    from flightctl.analysis.trim import TrimResult as TrimResult
    from flightctl.analysis.trim import trim as trim
    from flightctl.control.autothrottle import Autothrottle as Autothrottle
    from flightctl.control.backstepping import Backstepping as Backstepping
    from flightctl.control.backstepping import BacksteppingGains as BacksteppingGains
    from flightctl.control.base import ControlContext as ControlContext
    from flightctl.control.base import Controller as Controller
    from flightctl.control.base import ControlOutput as ControlOutput
    from flightctl.control.base import Reference as Reference
    from flightctl.control.command_filter import CommandFilter as CommandFilter
    from flightctl.control.gain_file import read_gains as read_gains
    from flightctl.control.gain_file import write_gains as write_gains
    from flightctl.control.gains import GainSet as GainSet
    from flightctl.control.gains import gain as gain
    from flightctl.control.linalg import solve3 as solve3
    from flightctl.control.neural import Adaptive as Adaptive
    from flightctl.control.neural import AdaptiveForm as AdaptiveForm
    from flightctl.control.neural import AdaptiveGains as AdaptiveGains
    from flightctl.control.neural import NetworkInputs as NetworkInputs
    from flightctl.control.registry import make as controller
    from flightctl.control.registry import names as controller_names
    from flightctl.control.registry import register as register_controller
    from flightctl.control.two_timescale import TwoTimescale as TwoTimescale
    from flightctl.metrics.tracking import summary as summary
    from flightctl.model.actuators import Actuators as Actuators
    from flightctl.model.aero.morelli import MorelliAero as MorelliAero
    from flightctl.model.aero.tables import TableAero as TableAero
    from flightctl.model.atmosphere import US1976 as US1976
    from flightctl.model.atmosphere import StevensLewisADC as StevensLewisADC
    from flightctl.model.dynamics import F16 as F16
    from flightctl.model.gust import Gust as Gust
    from flightctl.model.params import f16_params as f16_params
    from flightctl.model.state import U as U
    from flightctl.model.state import X as X
    from flightctl.model.turbulence import Turbulence as Turbulence
    from flightctl.model.wind import Wind as Wind
    from flightctl.report.assumptions import check_assumptions as check_assumptions
    from flightctl.report.reproduce import reproduce as reproduce
    from flightctl.sim.closed_loop import ClosedLoopConfig as ClosedLoopConfig
    from flightctl.sim.faults import Failures as Failures
    from flightctl.sim.faults import SensorFault as SensorFault
    from flightctl.sim.faults import SurfaceFailure as SurfaceFailure
    from flightctl.sim.modes import ControlMode as ControlMode
    from flightctl.sim.modes import SpeedMode as SpeedMode
    from flightctl.sim.scenario import Scenario as Scenario
    from flightctl.sim.scenario import load_scenario as load_scenario
    from flightctl.sim.scenario import paper_scenario as paper_scenario
    from flightctl.sim.simulate import simulate as simulate
    from flightctl.sim.trajectory import Trajectory as Trajectory
    from flightctl.uncertainty.modeling_error import ModelingError as ModelingError
    from flightctl.uncertainty.modeling_error import paper as paper_modeling_error

_API = {
    "Actuators": "flightctl.model.actuators",
    "Adaptive": "flightctl.control.neural",
    "AffineSplit": "flightctl.analysis.affine",
    "AdaptiveForm": "flightctl.control.neural",
    "AdaptiveGains": "flightctl.control.neural",
    "Autothrottle": "flightctl.control.autothrottle",
    "Backstepping": "flightctl.control.backstepping",
    "BacksteppingGains": "flightctl.control.backstepping",
    "ClosedLoopConfig": "flightctl.sim.closed_loop",
    "CommandFilter": "flightctl.control.command_filter",
    "ControlContext": "flightctl.control.base",
    "ControlMode": "flightctl.sim.modes",
    "ControlOutput": "flightctl.control.base",
    "Controller": "flightctl.control.base",
    "F16": "flightctl.model.dynamics",
    "Failures": "flightctl.sim.faults",
    "GainSet": "flightctl.control.gains",
    "Gust": "flightctl.model.gust",
    "LinearModel": "flightctl.analysis.linearize",
    "ModelingError": "flightctl.uncertainty.modeling_error",
    "MorelliAero": "flightctl.model.aero.morelli",
    "NetworkInputs": "flightctl.control.neural",
    "Reference": "flightctl.control.base",
    "Scenario": "flightctl.sim.scenario",
    "SensorFault": "flightctl.sim.faults",
    "SpeedMode": "flightctl.sim.modes",
    "StevensLewisADC": "flightctl.model.atmosphere",
    "SurfaceFailure": "flightctl.sim.faults",
    "TableAero": "flightctl.model.aero.tables",
    "Trajectory": "flightctl.sim.trajectory",
    "TrimCondition": "flightctl.analysis.trim",
    "TrimResult": "flightctl.analysis.trim",
    "Turbulence": "flightctl.model.turbulence",
    "TwoTimescale": "flightctl.control.two_timescale",
    "U": "flightctl.model.state",
    "US1976": "flightctl.model.atmosphere",
    "Wind": "flightctl.model.wind",
    "X": "flightctl.model.state",
    "check_assumptions": "flightctl.report.assumptions",
    "f16_params": "flightctl.model.params",
    "gain": "flightctl.control.gains",
    "linearize": "flightctl.analysis.linearize",
    "load_scenario": "flightctl.sim.scenario",
    "paper_scenario": "flightctl.sim.scenario",
    "read_gains": "flightctl.control.gain_file",
    "reproduce": "flightctl.report.reproduce",
    "simulate": "flightctl.sim.simulate",
    "solve3": "flightctl.control.linalg",
    "split_terms": "flightctl.analysis.affine",
    "summary": "flightctl.metrics.tracking",
    "trim": "flightctl.analysis.trim",
    "write_gains": "flightctl.control.gain_file",
}
_RENAMED = {
    "controller": ("flightctl.control.registry", "make"),
    "controller_names": ("flightctl.control.registry", "names"),
    "paper_modeling_error": ("flightctl.uncertainty.modeling_error", "paper"),
    "register_controller": ("flightctl.control.registry", "register"),
}

__all__ = [
    "Actuators",
    "Adaptive",
    "AffineSplit",
    "AdaptiveForm",
    "AdaptiveGains",
    "Autothrottle",
    "Backstepping",
    "BacksteppingGains",
    "ClosedLoopConfig",
    "CommandFilter",
    "ControlContext",
    "ControlMode",
    "ControlOutput",
    "Controller",
    "F16",
    "Failures",
    "GainSet",
    "Gust",
    "LAYERS",
    "LinearModel",
    "ModelingError",
    "MorelliAero",
    "NetworkInputs",
    "Reference",
    "Scenario",
    "SensorFault",
    "SpeedMode",
    "StevensLewisADC",
    "SurfaceFailure",
    "TableAero",
    "Trajectory",
    "TrimCondition",
    "TrimResult",
    "Turbulence",
    "TwoTimescale",
    "U",
    "US1976",
    "Wind",
    "X",
    "__version__",
    "check_assumptions",
    "controller",
    "controller_names",
    "f16_params",
    "gain",
    "linearize",
    "load_scenario",
    "paper_modeling_error",
    "paper_scenario",
    "read_gains",
    "register_controller",
    "reproduce",
    "simulate",
    "solve3",
    "split_terms",
    "summary",
    "trim",
    "write_gains",
]


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name]), name)
    if name in _RENAMED:
        module, attr = _RENAMED[name]
        return getattr(import_module(module), attr)
    raise AttributeError(f"module 'flightctl' has no attribute {name!r}")


def __dir__():
    return __all__
