"""Command scenarios: piecewise-constant alpha, beta, phi commands at a flight condition.

The paper's scenario (Sec. V) is shipped as ``flightctl/data/paper_scenario.toml``; the same
format is accepted from a user's file::

    [scenario]
    name = "paper"
    speed_fps = 500.0       # trim airspeed and the autothrottle's reference
    altitude_ft = 10000.0
    duration_s = 20.0

    [[scenario.command]]    # one table per step of the command, times increasing from 0
    time_s = 0.0
    alpha_deg = "trim"      # a number, or "trim" for the trimmed angle of attack
    beta_deg = 0.0
    phi_deg = 0.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from flightctl.io import parse_toml, read_toml
from flightctl.validation import names_text, show

_TOP_KEYS = {"name": str, "speed_fps": float, "altitude_ft": float, "duration_s": float}
_CMD_KEYS = ("time_s", "alpha_deg", "beta_deg", "phi_deg")

MAX_SPEED_FPS = 3000.0
"""fastest trim airspeed accepted [ft/s] (about Mach 2.7 at sea level): far beyond the
subsonic F-16 data already, and short of where the trim's dynamic pressure overflows"""


@dataclass(frozen=True)
class CommandStep:
    """Commands that hold from ``time_s`` until the next step."""

    time_s: float
    alpha_deg: float | str
    """alpha command [deg], or "trim" """
    beta_deg: float
    phi_deg: float


@dataclass(frozen=True)
class Scenario:
    """A flight condition and a piecewise-constant command history."""

    name: str
    speed_fps: float
    altitude_ft: float
    duration_s: float
    commands: tuple[CommandStep, ...]

    def __post_init__(self) -> None:
        if not (self.speed_fps > 0 and math.isfinite(self.speed_fps)):
            raise ValueError(f"scenario speed_fps = {self.speed_fps} must be positive")
        if self.speed_fps > MAX_SPEED_FPS:
            raise ValueError(
                f"scenario speed_fps = {self.speed_fps:g} is too fast for the F-16 model: "
                f"accepted 0 < speed_fps <= {MAX_SPEED_FPS:g}"
            )
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ValueError(f"scenario duration_s = {self.duration_s} must be positive")
        if not self.commands or self.commands[0].time_s != 0.0:
            raise ValueError("scenario commands must start with a step at time_s = 0")
        times = [c.time_s for c in self.commands]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError("scenario command times must increase strictly")
        late = [t for t in times if t >= self.duration_s]
        if late:
            raise ValueError(
                f"scenario command at time_s = {late[0]:g} is at or after the end of the "
                f"scenario (duration_s = {self.duration_s:g}): it would never be flown"
            )

    def command_history(self, dt: float, steps: int, alpha_trim_rad: float) -> np.ndarray:
        """Commands [alpha, beta, phi] in rad at t_k = k dt, k = 0..steps-1 (3 x steps)."""
        t = np.arange(steps) * dt
        out = np.zeros((3, steps))
        for c in self.commands:
            # Round to the step grid so a step at 1 s falls exactly on a sample instant.
            on = t >= c.time_s - 1e-9 * max(1.0, c.time_s)
            alpha = alpha_trim_rad if c.alpha_deg == "trim" else math.radians(c.alpha_deg)
            out[:, on] = np.array([[alpha], [math.radians(c.beta_deg)], [math.radians(c.phi_deg)]])
        return out


def _finite_number(value) -> bool:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond the floats (TOML allows any size here)
        return False


def _check_number(value, where: str) -> float:
    if not _finite_number(value):
        raise ValueError(f"{where} must be a finite number, got {show(value)}")
    return float(value)


def scenario_from_dict(data: dict, source: str = "scenario") -> Scenario:
    """Validate a parsed TOML document (``{"scenario": {...}}``) into a ``Scenario``."""
    if set(data) != {"scenario"}:
        extra = names_text(sorted(set(data) - {"scenario"})) or "(none)"
        raise ValueError(f"{source}: expected one [scenario] table; found keys {extra}")
    sc = data["scenario"]
    if not isinstance(sc, dict):
        raise ValueError(
            f"{source}: scenario must be a table ([scenario] with name, speed_fps, ...), "
            f"got {show(sc)}"
        )
    allowed = set(_TOP_KEYS) | {"command"}
    unknown = set(sc) - allowed
    if unknown:
        raise ValueError(
            f"{source}: unknown key(s) {names_text(sorted(unknown))} in [scenario]; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    missing = [k for k in (*_TOP_KEYS, "command") if k not in sc]
    if missing:
        raise ValueError(f"{source}: missing key(s) {', '.join(missing)} in [scenario]")
    if not isinstance(sc["name"], str):
        raise ValueError(f"{source}: scenario.name must be a string, got {show(sc['name'])}")
    top = {
        k: (sc[k] if k == "name" else _check_number(sc[k], f"{source}: scenario.{k}"))
        for k in _TOP_KEYS
    }
    if not isinstance(sc["command"], list) or not sc["command"]:
        raise ValueError(f"{source}: give at least one [[scenario.command]] table")
    steps = []
    for i, c in enumerate(sc["command"]):
        where = f"{source}: scenario.command[{i}]"
        if not isinstance(c, dict):
            raise ValueError(f"{where} must be a table")
        unknown = set(c) - set(_CMD_KEYS)
        missing = [k for k in _CMD_KEYS if k not in c]
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {names_text(sorted(unknown))}; "
                f"allowed: {', '.join(_CMD_KEYS)}"
            )
        if missing:
            raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
        alpha = c["alpha_deg"]
        if alpha != "trim":
            alpha = _check_number(alpha, f'{where}.alpha_deg (a number or "trim")')
        steps.append(
            CommandStep(
                time_s=_check_number(c["time_s"], f"{where}.time_s"),
                alpha_deg=alpha,
                beta_deg=_check_number(c["beta_deg"], f"{where}.beta_deg"),
                phi_deg=_check_number(c["phi_deg"], f"{where}.phi_deg"),
            )
        )
    try:
        return Scenario(commands=tuple(steps), **top)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """A scenario from a TOML file (format in the module docstring)."""
    return scenario_from_dict(read_toml(path, "scenario file"), str(path))


def paper_scenario() -> Scenario:
    """The paper's Sec. V commands at 500 ft/s, 10,000 ft."""
    text = resources.files("flightctl.data").joinpath("paper_scenario.toml").read_text("utf-8")
    return scenario_from_dict(parse_toml(text, "paper_scenario.toml"), "paper_scenario.toml")


LIBRARY_FOLDER = "scenarios"
"""folder of ``flightctl/data`` holding the shipped scenario library, one ``NAME.toml`` each
(``flightctl scenarios`` lists them; the paper's is ``paper_scenario.toml`` beside it)"""


def library_scenarios() -> dict[str, str]:
    """The shipped scenarios: name -> the text of its TOML file ("paper" first, then the files
    of ``flightctl/data/scenarios`` by name)."""
    data = resources.files("flightctl.data")
    out = {"paper": data.joinpath("paper_scenario.toml").read_text("utf-8")}
    files = [f for f in data.joinpath(LIBRARY_FOLDER).iterdir() if f.name.endswith(".toml")]
    for f in sorted(files, key=lambda f: f.name):
        out[f.name.removesuffix(".toml")] = f.read_text("utf-8")
    return out


def scenario(name_or_path: str) -> Scenario:
    """A scenario of the library by name (``library_scenarios``: "paper", "bank-to-bank", ...)
    or a TOML file path."""
    if name_or_path == "paper":
        return paper_scenario()
    if not str(name_or_path).endswith(".toml"):
        library = library_scenarios()
        if name_or_path not in library:
            raise ValueError(
                f"unknown scenario {name_or_path!r}: use one of {', '.join(library)} "
                "or a .toml file"
            )
        source = f"{LIBRARY_FOLDER}/{name_or_path}.toml"
        return scenario_from_dict(parse_toml(library[name_or_path], source), source)
    return load_scenario(name_or_path)
