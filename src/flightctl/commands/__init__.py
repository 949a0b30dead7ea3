"""Subcommand groups of the ``flightctl`` CLI (one module per group)."""

from __future__ import annotations

import json
import sys

from flightctl.io import write_atomic

__all__ = ["GROUPS", "UsageError", "emit_json", "write_atomic"]


class UsageError(Exception):
    """Bad input at the CLI: reported in one line with exit code 2."""


def GROUPS():
    """The register functions of every subcommand group, imported lazily."""
    from flightctl.commands import plant

    groups = [plant.register]
    for name in ("control", "assumptions", "campaign"):
        try:
            module = __import__(f"flightctl.commands.{name}", fromlist=["register"])
        except ModuleNotFoundError as exc:
            if exc.name != f"flightctl.commands.{name}":
                raise
            continue
        groups.append(module.register)
    return groups


def emit_json(obj) -> None:
    """Write ``obj`` as JSON on stdout."""
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
