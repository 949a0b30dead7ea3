"""Subcommand groups of the ``flightctl`` CLI (one module per group)."""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path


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


def write_atomic(path: Path | str, data: bytes | str) -> None:
    """Write a file so that readers see either the old or the whole new content."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        # mkstemp creates the file 0600; give it the permissions an ordinary open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
