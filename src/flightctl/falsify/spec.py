"""Falsification specs: a TOML file, validated into a frozen ``FalsifySpec``.

A spec names the scenario that gives the loop and the initial state outside the box, the
requirement, the box of initial states to search, the methods and their budgets::

    [falsify]
    scenario = "aerobench-gcas"     # a scenario with [scenario.loop] and an initial state
    duration_s = 15.0                # the requirement's horizon [s]
    methods = ["uniform", "sobol", "nelder-mead", "differential-evolution", "gradient"]
    budget = 500                     # simulations per method at most
    stop_at_violation = true         # each method stops at its first violation
    seed = 0
    controller_options = {}          # overrides of the scenario loop's controller options

    [requirement]
    kind = "altitude"                # or "envelope"
    floor_ft = 0.0

    [box]                            # initial-state keys: [low, high] or a fixed number
    alt_ft = 4040.0
    phi_deg = [36.0, 51.0]

    [gradient]
    starts = 16                      # Sobol' samples the descents may start from
    restarts = 4                     # descents, from the best of them
    max_iterations = 30

    [landscape]
    axes = ["phi_deg", "theta_deg"]
    points = 21

``example_spec()`` is the ARCH-COMP falsification instance "F16" (``flightctl falsify
example``; the file ``flightctl/data/falsify_example.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import tomli_w

from flightctl.io import parse_toml, read_text
from flightctl.sim.scenario import (
    INITIAL_STATE_KEYS,
    REQUIREMENT_KEYS,
    Requirement,
    benchmark_scenarios,
    library_scenarios,
)
from flightctl.validation import (
    AnyOf,
    Boolean,
    Interval,
    Key,
    ListOf,
    Options,
    String,
    Table,
    check,
    check_table,
    fail,
    show,
)

METHODS = ("uniform", "sobol", "nelder-mead", "differential-evolution", "gradient")
"""the search methods, in the order they run"""
MAX_BUDGET = 1_000_000
MAX_POINTS = 101

FALSIFY_KEYS = {
    "name": Key(String(), "falsify"),
    "scenario": Key(
        AnyOf(
            Options(lambda: (*library_scenarios(), *benchmark_scenarios())),
            String(".toml", "a .toml file"),
        ),
        "aerobench-gcas",
    ),
    "duration_s": Key(Interval(float, 0, 600, closed="right"), None),
    "methods": Key(ListOf(Options(METHODS)), list(METHODS)),
    "budget": Key(Interval(int, 1, MAX_BUDGET), 500),
    "stop_at_violation": Key(Boolean(), True),
    "seed": Key(Interval(int, 0, 2**63 - 1), 0),
    "controller_options": Key(Table(), {}),
}
"""[falsify]: what to search and how much"""

GRADIENT_KEYS = {
    "starts": Key(Interval(int, 1, 4096), 16),
    "restarts": Key(Interval(int, 1, 256), 4),
    "max_iterations": Key(Interval(int, 1, 10_000), 30),
}
"""[gradient]: the descents' starting points (Sobol' samples, counted), how many descents
start from the best of them, and their iterations"""

LANDSCAPE_KEYS = {
    "axes": Key(ListOf(Options(INITIAL_STATE_KEYS)), None),
    "points": Key(Interval(int, 2, MAX_POINTS), 21),
}
"""[landscape]: the robustness over a grid of two box axes (default: the first two)"""

TOP_KEYS = {
    "falsify": Key(Table(), {}),
    "requirement": Key(Table(), {}),
    "box": Key(Table()),
    "gradient": Key(Table(), {}),
    "landscape": Key(Table(), {}),
}


@dataclass(frozen=True)
class FalsifySpec:
    """A validated falsification spec (module docstring)."""

    name: str
    scenario: str
    """a scenario's name or the path of its file (absolute once loaded from a file)"""
    duration_s: float | None
    """the horizon [s] (None: the scenario's duration)"""
    methods: tuple[str, ...]
    budget: int
    """simulations per method at most"""
    stop_at_violation: bool
    seed: int
    requirement: Requirement
    ranges: tuple[tuple[str, float, float], ...]
    """the box: (initial-state key, low, high), in the file's units"""
    fixed: tuple[tuple[str, float], ...]
    """initial-state keys set to a number for every run"""
    controller_options: tuple[tuple[str, object], ...] = ()
    starts: int = 16
    restarts: int = 4
    max_iterations: int = 30
    landscape_axes: tuple[str, str] | None = None
    landscape_points: int = 21

    def to_dict(self) -> dict:
        """The spec as the TOML structure (defaults filled in)."""
        box = {k: [lo, hi] for k, lo, hi in self.ranges}
        box.update({k: v for k, v in self.fixed})
        out = {
            "falsify": {
                "name": self.name,
                "scenario": self.scenario,
                "methods": list(self.methods),
                "budget": self.budget,
                "stop_at_violation": self.stop_at_violation,
                "seed": self.seed,
                "controller_options": dict(self.controller_options),
            },
            "requirement": self.requirement.to_dict(),
            "box": box,
            "gradient": {
                "starts": self.starts,
                "restarts": self.restarts,
                "max_iterations": self.max_iterations,
            },
            "landscape": {
                **({"axes": list(self.landscape_axes)} if self.landscape_axes else {}),
                "points": self.landscape_points,
            },
        }
        if self.duration_s is not None:
            out["falsify"]["duration_s"] = self.duration_s
        return out

    def to_toml(self) -> str:
        return "# flightctl falsify spec (as run)\n\n" + tomli_w.dumps(self.to_dict())

    def axes_of_landscape(self) -> tuple[str, str] | None:
        """The landscape's two axes (the first two of the box by default; None for a box
        with one range)."""
        if self.landscape_axes is not None:
            return self.landscape_axes
        names = [k for k, _, _ in self.ranges]
        return (names[0], names[1]) if len(names) > 1 else None


def _box(table: dict) -> tuple[tuple, tuple]:
    unknown = [k for k in table if k not in INITIAL_STATE_KEYS]
    if unknown:
        fail(
            f"box.{unknown[0]}",
            f"an initial-state key ({', '.join(INITIAL_STATE_KEYS)})",
            show(unknown[0]),
        )
    ranges, fixed = [], []
    number = Interval(float, None, None)
    for key in INITIAL_STATE_KEYS:  # the state's order, whatever the file's
        if key not in table:
            continue
        value = table[key]
        where = f"box.{key}"
        if isinstance(value, list):
            if len(value) != 2:
                fail(where, "[low, high] or a number", show(value))
            lo, hi = (check(where, v, number) for v in value)
            if not lo < hi:
                fail(where, "[low, high] with low < high", show(value))
            ranges.append((key, lo, hi))
        else:
            fixed.append((key, check(where, value, number)))
    if not ranges:
        fail("box", "a table with at least one [low, high] range", show(table))
    return tuple(ranges), tuple(fixed)


def from_dict(doc: dict, base_dir: Path | None = None) -> FalsifySpec:
    """Validate a parsed spec (one-line ``ParameterError`` naming the key)."""
    top = check_table("", doc, TOP_KEYS)
    f = check_table("falsify", top["falsify"], FALSIFY_KEYS)
    req = check_table("requirement", top["requirement"], REQUIREMENT_KEYS)
    grad = check_table("gradient", top["gradient"], GRADIENT_KEYS)
    land = check_table("landscape", top["landscape"], LANDSCAPE_KEYS)
    ranges, fixed = _box(top["box"])
    source = f["scenario"]
    if source.endswith(".toml"):
        path = Path(source)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            fail("falsify.scenario", "a scenario name or a readable .toml file", show(source))
        source = str(path.resolve())
    axes = land["axes"]
    if axes is not None:
        varied = [k for k, _, _ in ranges]
        if len(axes) != 2 or any(a not in varied for a in axes) or axes[0] == axes[1]:
            fail(
                "landscape.axes",
                f"two different ranges of the box ({', '.join(varied)})",
                show(axes),
            )
        axes = (axes[0], axes[1])
    for k, v in f["controller_options"].items():
        if not isinstance(v, (str, bool, int, float)):
            fail(f"falsify.controller_options.{k}", "a string, number or true/false", show(v))
    return FalsifySpec(
        name=f["name"],
        scenario=source,
        duration_s=f["duration_s"],
        methods=tuple(dict.fromkeys(f["methods"])),
        budget=f["budget"],
        stop_at_violation=f["stop_at_violation"],
        seed=f["seed"],
        requirement=Requirement(**req),
        ranges=ranges,
        fixed=fixed,
        controller_options=tuple(f["controller_options"].items()),
        starts=grad["starts"],
        restarts=grad["restarts"],
        max_iterations=grad["max_iterations"],
        landscape_axes=axes,
        landscape_points=land["points"],
    )


def from_text(text: str, source: str = "spec", base_dir: Path | None = None) -> FalsifySpec:
    """A spec from TOML text (``source`` names it in errors; relative scenario paths are
    relative to ``base_dir``)."""
    return from_dict(parse_toml(text, source), base_dir)


def load_spec(path: str | Path) -> FalsifySpec:
    """A spec from a TOML file (relative scenario paths are relative to the file)."""
    path = Path(path)
    return from_text(read_text(path, "falsify spec"), str(path), path.parent)


def example_spec() -> str:
    """The ARCH-COMP F16 instance, commented (``flightctl/data/falsify_example.toml``)."""
    return (
        resources.files("flightctl.data")
        .joinpath("falsify_example.toml")
        .read_text(encoding="utf-8")
    )


__all__ = [
    "FALSIFY_KEYS",
    "GRADIENT_KEYS",
    "LANDSCAPE_KEYS",
    "METHODS",
    "FalsifySpec",
    "example_spec",
    "from_dict",
    "from_text",
    "load_spec",
]
