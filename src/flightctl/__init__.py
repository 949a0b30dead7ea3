"""flightctl: nonlinear and adaptive flight control on the F-16 benchmark.

The public API in one place. Importing it has no side effects (nothing is compiled or written)
and is cheap: the names below are imported on first use.

    >>> from flightctl import ClosedLoopConfig, simulate, paper_modeling_error
    >>> traj = simulate(ClosedLoopConfig(controller="adaptive"),
    ...                 moment_factors=paper_modeling_error().as_array())
"""

from importlib import import_module

__version__ = "0.1.0"

_API = {
    "Actuators": "flightctl.model.actuators",
    "AdaptiveGains": "flightctl.control.neural",
    "BacksteppingGains": "flightctl.control.backstepping",
    "ClosedLoopConfig": "flightctl.sim.closed_loop",
    "CommandFilter": "flightctl.control.command_filter",
    "F16": "flightctl.model.dynamics",
    "LinearModel": "flightctl.analysis.linearize",
    "ModelingError": "flightctl.uncertainty.modeling_error",
    "MorelliAero": "flightctl.model.aero.morelli",
    "Scenario": "flightctl.sim.scenario",
    "StevensLewisADC": "flightctl.model.atmosphere",
    "TableAero": "flightctl.model.aero.tables",
    "Trajectory": "flightctl.sim.trajectory",
    "TrimCondition": "flightctl.analysis.trim",
    "TrimResult": "flightctl.analysis.trim",
    "US1976": "flightctl.model.atmosphere",
    "check_assumptions": "flightctl.report.assumptions",
    "f16_params": "flightctl.model.params",
    "linearize": "flightctl.analysis.linearize",
    "load_scenario": "flightctl.sim.scenario",
    "paper_scenario": "flightctl.sim.scenario",
    "simulate": "flightctl.sim.simulate",
    "summary": "flightctl.metrics.tracking",
    "trim": "flightctl.analysis.trim",
}
_RENAMED = {"paper_modeling_error": ("flightctl.uncertainty.modeling_error", "paper")}

__all__ = sorted([*_API, *_RENAMED, "__version__"])


def __getattr__(name: str):
    if name in _API:
        return getattr(import_module(_API[name]), name)
    if name in _RENAMED:
        module, attr = _RENAMED[name]
        return getattr(import_module(module), attr)
    raise AttributeError(f"module 'flightctl' has no attribute {name!r}")


def __dir__():
    return __all__
