"""Gain files: the gains of a closed loop as TOML, read by ``simulate --gains``, campaign and
league specs, and written by ``flightctl tune``::

    # optional: the controller the gains were made for (a check, not a choice)
    controller = "adaptive"

    [gains]            # any subset of the loop's gains; the others keep their defaults
    k1 = 3.0
    k2 = 8.0
    filter_omega_rps = 3.0

Names are those of ``ClosedLoopConfig.gain_names()`` (``flightctl controllers`` lists every
controller's, with units and admissible intervals).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import tomli_w

from flightctl.io import read_toml, write_atomic


@dataclass(frozen=True)
class GainFile:
    """The contents of a gain file."""

    gains: dict
    """gain name -> value"""
    controller: str | None = None
    """the controller they were made for, if the file says"""


def gains_from_dict(doc: dict, source: str = "gains") -> GainFile:
    """Check a parsed gain document (``{"gains": {...}, "controller": ...}``)."""
    unknown = [k for k in doc if k not in ("gains", "controller")]
    if unknown:
        raise ValueError(
            f"{source}: unknown key(s) {', '.join(unknown)}; accepted: controller, [gains]"
        )
    table = doc.get("gains")
    if not isinstance(table, dict) or not table:
        raise ValueError(f"{source}: needs a [gains] table with at least one gain")
    out = {}
    for name, value in table.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{source}: gains.{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{source}: gains.{name} must be finite, got {value!r}")
        out[name] = float(value)
    ctrl = doc.get("controller")
    if ctrl is not None and not isinstance(ctrl, str):
        raise ValueError(f"{source}: controller must be a name (a string), got {ctrl!r}")
    return GainFile(gains=out, controller=ctrl)


def read_gains(path: str | Path) -> GainFile:
    """A gain file (format in the module docstring); one-line ``ValueError`` on bad input."""
    return gains_from_dict(read_toml(path, "gain file"), str(path))


def gains_toml(gains: dict, controller: str | None = None, comment: str = "") -> str:
    """The text of a gain file."""
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    doc = {"controller": controller} if controller else {}
    doc["gains"] = {k: float(v) for k, v in gains.items()}
    return head + tomli_w.dumps(doc)


def write_gains(path: str | Path, gains: dict, controller: str | None = None, comment: str = ""):
    """Write a gain file atomically."""
    write_atomic(path, gains_toml(gains, controller, comment))
