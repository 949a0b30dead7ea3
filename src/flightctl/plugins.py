"""Code of the user's that flightctl loads: ``--import MODULE`` and installed plugin packages.

Two ways for a controller of your own to reach the command line, campaign and league specs and
the workers of a Dask cluster:

* **An installed package** declares its controllers under the entry-point group
  ``flightctl.controllers`` (``ENTRY_POINT_GROUP``), one entry per controller, its name the
  controller's registry name and its value the class (``"my_package.laws:MyController"``) or a
  module whose import registers it. The registry lists them without importing them
  (``entry_points``) and imports one when it is first flown, in any process of the same
  environment: a Dask worker too.
* **A script or module** named by ``--import MODULE`` (every command that flies has the flag):
  a module name importable from the current folder or the installed packages, as
  ``python -m`` finds it, or the path of a ``.py`` file. ``import_user_module`` imports it once
  and records it (``imported``); its classes then travel by value to Dask workers, which need
  no copy of the file, and ``flightctl.io.OutputFolder`` lists it in the folder's manifest.

A base module: it imports nothing from flightctl.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import importlib.util
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

ENTRY_POINT_GROUP = "flightctl.controllers"
"""the entry-point group of plugin controllers (``[project.entry-points."flightctl.controllers"]``
in a package's ``pyproject.toml``)"""


@dataclass(frozen=True)
class UserModule:
    """A module imported by ``--import`` (``import_user_module``)."""

    name: str
    """its name in ``sys.modules`` (a script's: the file's stem)"""
    path: str | None
    """the absolute path of the script, None for a module imported by name"""

    def to_dict(self) -> dict:
        """JSON-ready record (an output folder's manifest lists it)."""
        return {"module": self.name, "path": self.path}


_IMPORTED: dict[str, UserModule] = {}
"""what ``import_user_module`` imported in this process, by the text it was given"""


def _first_line(exc: BaseException) -> str:
    text = (str(exc).strip().splitlines() or [""])[0]
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _is_script(text: str) -> bool:
    return text.endswith(".py") or os.sep in text or (os.altsep or os.sep) in text


def import_user_module(text: str, flag: str = "--import") -> ModuleType:
    """The module ``text`` names (a module name, or the path of a ``.py`` file), imported once.

    A module that is not found, a file that is missing or not ``.py``, and a module whose import
    raises are one-line ``ValueError``s that start with ``flag`` (the command line reports them
    with exit code 2)."""
    text = str(text).strip()
    if not text:
        raise ValueError(f"{flag} needs a module name or the path of a .py file")
    if text in _IMPORTED:
        return sys.modules[_IMPORTED[text].name]
    if _is_script(text):
        module, record = _import_script(text, flag)
    else:
        module, record = _import_by_name(text, flag)
    _IMPORTED[text] = record
    return module


def _import_script(text: str, flag: str) -> tuple[ModuleType, UserModule]:
    path = Path(text).expanduser().resolve()
    if path.suffix != ".py":
        raise ValueError(f"{flag} {text}: a script must be a .py file")
    if not path.is_file():
        raise ValueError(f"{flag} {text}: no such file")
    name = path.stem
    if not name.isidentifier():
        raise ValueError(
            f"{flag} {text}: {name!r} is not a valid module name (rename the file, e.g. "
            f"{name.replace('-', '_')}.py)"
        )
    known = sys.modules.get(name)
    if known is not None:
        where = getattr(known, "__file__", None)
        if where is not None and Path(where).resolve() == path:
            return known, UserModule(name, str(path))
        raise ValueError(
            f"{flag} {text}: a module named {name!r} is imported already"
            f"{f' from {where}' if where else ''}: rename the file"
        )
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    # In sys.modules before it runs: dataclasses (and pickling) look the module up by name.
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:
        del sys.modules[name]
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise ValueError(f"{flag} {text}: importing it raised {_first_line(exc)}") from None
    return module, UserModule(name, str(path))


def _import_by_name(text: str, flag: str) -> tuple[ModuleType, UserModule]:
    # As `python -m` does: the current folder is searched first.
    cwd = os.getcwd()
    added = cwd not in sys.path and "" not in sys.path
    if added:
        sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(text)
    except ModuleNotFoundError as exc:
        if exc.name is not None and text.startswith(exc.name):
            raise ValueError(
                f"{flag} {text}: no module named {exc.name!r} in the current folder or the "
                "installed packages (a script is given by its path, e.g. ./my_controller.py)"
            ) from None
        raise ValueError(f"{flag} {text}: importing it raised {_first_line(exc)}") from None
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as exc:
        raise ValueError(f"{flag} {text}: importing it raised {_first_line(exc)}") from None
    finally:
        if added:
            sys.path.remove(cwd)
    return module, UserModule(text, None)


def imported() -> tuple[UserModule, ...]:
    """The modules ``import_user_module`` imported in this process, in order."""
    return tuple(_IMPORTED.values())


def user_module_names() -> frozenset[str]:
    """``sys.modules`` names of the imported modules (their classes travel by value)."""
    return frozenset(m.name for m in _IMPORTED.values())


def entry_points(group: str = ENTRY_POINT_GROUP) -> list[importlib.metadata.EntryPoint]:
    """The installed entry points of ``group``, without importing them (duplicates of one name
    by one distribution counted once)."""
    seen: dict[str, importlib.metadata.EntryPoint] = {}
    for ep in importlib.metadata.entry_points(group=group):
        seen.setdefault(ep.name, ep)
    return list(seen.values())


def distribution_of(ep: importlib.metadata.EntryPoint) -> str:
    """The name of the package that declares ``ep`` ("an installed package" when unknown)."""
    dist = getattr(ep, "dist", None)
    name = getattr(dist, "name", None) if dist is not None else None
    return f"package {name}" if name else "an installed package"


__all__ = [
    "ENTRY_POINT_GROUP",
    "UserModule",
    "distribution_of",
    "entry_points",
    "import_user_module",
    "imported",
    "user_module_names",
]
