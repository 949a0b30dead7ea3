"""The package's layers: a module imports only from its own or a lower layer, with no cycles.

The order (lowest first) is written down in ``flightctl/__init__.py`` and the README."""

import ast
from pathlib import Path

import flightctl

SRC = Path(flightctl.__file__).parent
LAYERS = flightctl.LAYERS


LAZY_COMMANDS = ("flightctl.cli", "flightctl.commands")
"""the command line imports the library inside its handlers: ``flightctl --help`` and each
subcommand must load only what they use (start-up time)"""
LAZY_IMPORTS = {}
"""(module, imported module) -> why it is imported inside a function"""


def _module(path: Path) -> str:
    return ".".join(("flightctl", *path.relative_to(SRC).with_suffix("").parts)).removesuffix(
        ".__init__"
    )


def _layer(module: str) -> int:
    parts = module.split(".")
    for i, members in enumerate(LAYERS):
        if parts[1] in members if len(parts) > 1 else module == "flightctl":
            return i
    raise AssertionError(f"{module} belongs to no layer: add it to flightctl.LAYERS")


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported flightctl module, line, at module level) of every import in ``path``."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    top |= {id(n) for node in tree.body if isinstance(node, ast.If) for n in node.body}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("flightctl"):
            out.append((node.module, node.lineno, id(node) in top))
        elif isinstance(node, ast.Import):
            out += [
                (a.name, node.lineno, id(node) in top)
                for a in node.names
                if a.name.startswith("flightctl")
            ]
    return out


def _modules():
    return {_module(p): p for p in sorted(SRC.rglob("*.py"))}


def test_every_import_goes_down_the_layers():
    bad = []
    for mod, path in _modules().items():
        if mod == "flightctl":
            continue
        for target, line, _ in _imports(path):
            if target == "flightctl" and not mod.startswith(LAZY_COMMANDS):
                bad.append(f"{path.name}:{line} imports the package root")
            elif target == "flightctl":
                continue
            elif _layer(target) > _layer(mod):
                bad.append(f"{mod}:{line} imports {target} (a higher layer)")
    assert not bad, "\n".join(bad)


def test_no_import_cycles_between_modules():
    mods = _modules()
    graph = {m: {t for t, _, _ in _imports(p) if t in mods and t != m} for m, p in mods.items()}
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        for t in graph[m]:
            if state.get(t) == "open":
                cycles.append(" -> ".join([*stack[stack.index(t) :], t]))
            elif t not in state:
                visit(t, [*stack, t])
        state[m] = "done"

    for m in graph:
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_in_package_imports_are_at_the_top_of_the_module():
    """Imports inside functions are for optional dependencies and start-up time only; the
    allowed exceptions are listed with their reason."""
    allowed = LAZY_IMPORTS
    bad = []
    for mod, path in _modules().items():
        for target, line, at_top in _imports(path):
            if mod == "flightctl" or mod.startswith(LAZY_COMMANDS):
                continue
            if not at_top and (mod, target) not in allowed:
                bad.append(f"{mod}:{line} imports {target} inside a function")
    assert not bad, "\n".join(bad)
