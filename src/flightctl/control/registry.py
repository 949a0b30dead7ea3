"""The one list of controllers: name -> controller class.

The CLI, the campaign and league specs and the reports read controller names from here and
nowhere else. Adding a controller is one module (a frozen dataclass deriving from
``flightctl.control.base.Controller``) and one line::

    from flightctl.control.registry import register
    register(MyController)

``make(name, **options)`` builds a controller from its name and structural options (strings from
the CLI or TOML are parsed into the options' types here, once).
"""

from __future__ import annotations

import importlib
import typing
from dataclasses import fields

from flightctl.options import Option

_REGISTRY: dict[str, object] = {
    "backstepping": "flightctl.control.backstepping:Backstepping",
    "adaptive": "flightctl.control.neural:Adaptive",
    "two-timescale": "flightctl.control.two_timescale:TwoTimescale",
    "command-filtered": "flightctl.control.command_filtered:CommandFilteredBackstepping",
    "indi": "flightctl.control.indi:INDI",
    "command-filtered-adaptive": (
        "flightctl.control.command_filtered_adaptive:CommandFilteredAdaptive"
    ),
    "gcas": "flightctl.control.gcas:Gcas",
    "nesc-autopilot": "flightctl.control.nesc:NescAutopilot",
    "nesc-gnc": "flightctl.control.nesc:NescGnc",
}
"""name -> controller class, or "module:Class" for the built-ins: listing the names (CLI help,
spec checks) must not import CasADi, so a built-in is loaded on first use."""


def register(cls=None, replace: bool = False):
    """Add ``cls`` (a ``Controller`` subclass) under ``cls.name``; returns ``cls``. Usable as a
    class decorator, ``@register`` or ``@register(replace=True)``.

    A name taken by another class is an error unless ``replace``: a notebook cell run again
    defines a new class, and ``replace=True`` registers it in place of the old one (its runs
    are compiled anew: a compiled run is keyed by the law's expression graph)."""
    if cls is None:
        return lambda c: register(c, replace=replace)
    base = importlib.import_module("flightctl.control.base")
    if not (isinstance(cls, type) and issubclass(cls, base.Controller)):
        raise TypeError(f"{cls!r} is not a Controller subclass")
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not name:
        raise ValueError(f"{cls.__name__} needs a class attribute name = '...'")
    if name in _REGISTRY and _REGISTRY[name] is not cls and not replace:
        raise ValueError(
            f"a controller named {name!r} is registered already: choose another name, or "
            "register(..., replace=True) to replace it (a class defined again in a notebook)"
        )
    _REGISTRY[name] = cls
    return cls


def unregister(name: str) -> None:
    """Remove ``name`` (for tests and plugins that register temporarily)."""
    _REGISTRY.pop(name, None)


def names() -> tuple[str, ...]:
    """Registered controller names, in registration order."""
    return tuple(_REGISTRY)


def tracking_names() -> tuple[str, ...]:
    """Registered controllers that track the filtered alpha, beta, phi reference (the paper's
    task, scored by campaigns, the league and tuning), in registration order."""
    return tuple(n for n in names() if controller_class(n).tracks_commands)


def controller_class(name: str):
    """The class registered as ``name``; a one-line ``ValueError`` that lists the names."""
    try:
        entry = _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}: use one of {', '.join(names())}") from None
    if isinstance(entry, str):
        module, cls = entry.split(":")
        entry = _REGISTRY[name] = getattr(importlib.import_module(module), cls)
    return entry


def _parse(cls, option: str, value):
    hint = typing.get_type_hints(cls)[option]
    if isinstance(hint, type) and issubclass(hint, Option):
        return hint.parse(value, f"{cls.name} option {option}")
    if hint is bool:
        if isinstance(value, bool):
            return value
        if value in ("true", "false"):
            return value == "true"
        raise ValueError(f"{cls.name} option {option} must be true or false, got {value!r}")
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            raise ValueError(f"{cls.name} option {option} must be a whole number, got {value!r}")
        try:
            return int(value)
        except ValueError:
            raise ValueError(
                f"{cls.name} option {option} must be a whole number, got {value!r}"
            ) from None
    if hint is float:
        try:
            return float(value)
        except (TypeError, ValueError):
            raise ValueError(
                f"{cls.name} option {option} must be a number, got {value!r}"
            ) from None
    return value


def parse_option(name: str, option: str, value):
    """The value of structural option ``option`` of controller ``name`` given as ``value`` (a
    CLI or TOML string, or already typed), as the controller takes it; a one-line
    ``ValueError`` naming the option otherwise."""
    cls = controller_class(name)
    if option not in cls.option_names():
        raise ValueError(f"controller {name!r} has no option {option}")
    return _parse(cls, option, value)


def make(name: str, gains=None, **options):
    """The controller ``name`` with structural ``options`` and optional gains (a mapping of
    gain name -> value, or a gain set); unknown options are an error that lists the known."""
    cls = controller_class(name)
    known = cls.option_names()
    unknown = [k for k in options if k not in known]
    if unknown:
        accepted = ", ".join(known) or "none"
        raise ValueError(
            f"controller {name!r} has no option(s) {', '.join(unknown)}; accepted: {accepted}"
        )
    ctrl = cls(**{k: _parse(cls, k, v) for k, v in options.items()})
    if gains is None:
        return ctrl
    if hasattr(gains, "as_dict"):
        gains = gains.as_dict()
    return ctrl.with_gains(**gains)


def describe() -> list[dict]:
    """name, description, whether it adapts and how its adaptation is protected from the
    surfaces' saturation, gains (with unit, default, interval), options and bandwidth family
    (the gains that scale with the aggressiveness s, and why) of every controller."""
    out = []
    for name in names():
        cls = controller_class(name)
        default = cls()
        out.append(
            {
                "name": name,
                "description": cls.description,
                "adapts": cls.adapts,
                "saturation_protection": cls.saturation_protection,
                "gains": {
                    g: {"default": v, "unit": s.unit, "interval": s.interval(), "doc": s.doc}
                    for (g, v), s in zip(
                        default.gains.as_dict().items(), default.gains.specs().values(), strict=True
                    )
                },
                "options": {
                    f.name: str(getattr(default, f.name)) for f in fields(cls) if f.name != "gains"
                },
                "family": {
                    "scaled": list(cls.bandwidth_gains),
                    "rule": "at aggressiveness s each scaled gain is s times its value; the "
                    "others keep theirs",
                    "why": cls.family_doc,
                },
            }
        )
    return out
