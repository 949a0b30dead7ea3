"""The public API: every name in ``__all__`` imports, and type checkers see the same names."""

import ast
import importlib
from pathlib import Path

import flightctl


def test_every_public_name_imports():
    for name in flightctl.__all__:
        assert getattr(flightctl, name) is not None, name


def test_type_checkers_see_exactly_the_public_names():
    tree = ast.parse(Path(flightctl.__file__).read_text())
    block = next(
        n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test)
    )
    seen = {a.asname for node in block.body for a in node.names}
    assert seen == set(flightctl.__all__) - {"__version__", "LAYERS"}


def test_the_names_are_the_objects_of_their_modules():
    for name, module in flightctl._API.items():
        assert getattr(flightctl, name) is getattr(importlib.import_module(module), name)


def test_version_comes_from_the_package_metadata():
    from importlib.metadata import version

    assert flightctl.__version__ == version("flightctl")


def test_all_lists_the_api_tables():
    assert sorted(flightctl.__all__) == sorted(
        [*flightctl._API, *flightctl._RENAMED, "LAYERS", "__version__"]
    )
