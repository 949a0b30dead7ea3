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

Two optional tables make a scenario that flies from a given state with a given loop (the
AeroBench GCAS scenario, a falsification counterexample); without commands the commands hold
(trim alpha, zero beta and bank)::

    [scenario.initial_state]   # the plant at t = 0 instead of the trim (all 13 states)
    vt_fps = 540.0
    alpha_deg = 2.1215
    beta_deg = 0.0
    phi_deg = -22.5
    theta_deg = -27.0
    psi_deg = 0.0
    p_dps = 0.0
    q_dps = 0.0
    r_dps = 0.0
    north_ft = 0.0
    east_ft = 0.0
    alt_ft = 1000.0
    power_pct = 9.0

    [scenario.requirement]     # optional: what the run must satisfy (simulate judges it)
    kind = "altitude"          # "altitude" > floor_ft at every sample, or "envelope"
    floor_ft = 0.0

    [scenario.loop]            # the closed loop it is flown with (simulate's flags override)
    controller = "gcas"
    options = { initial_mode = "roll" }     # the controller's structural options
    gains = {}                              # any of the loop's gains
    plant_aero = "tables-aerobench"
    model_aero = "tables-aerobench"
    atmosphere = "stevens-lewis"
    actuators = false
    speed_mode = "controller"
    control_mode = "continuous"
    dt_s = 0.03333333333333333

With an initial state the trim at (speed_fps, altitude_ft) still gives the initial surfaces,
the trim throttle and the autothrottle's reference; the plant starts from the given state.

A scenario may also carry the air it is flown in and its failures: the ``[wind]``,
``[turbulence]``, ``[gusts.NAME]`` and ``[failures.NAME]`` tables of
``flightctl.sim.environment``, with numbers (a campaign or league spec may sample them; its
tables replace the scenario's).

A scenario may fly outer loops (``flightctl.control.guidance``), shared by every controller:
``loops = ["altitude"]`` (or ``"flight_path"``, ``"load_factor"``: the alpha command comes from
the loop) and/or ``"heading"`` (the bank command comes from the loop). A channel a loop owns is
not commanded in the steps (no ``alpha_deg`` with a vertical loop, no ``phi_deg`` with the
heading loop); the steps give the loop's mission command instead, each optional::

    altitude_change_ft = 0.0    # altitude loop: altitude above the start's [ft] (default 0)
    flight_path_deg = 0.0       # flight_path loop: flight-path angle [deg] (default 0)
    load_factor_g = 1.0         # load_factor loop: load factor [g] (default 1)
    heading_change_deg = 0.0    # heading loop: heading from the start's [deg] (default 0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path

import numpy as np

from flightctl.control.guidance import Guidance, LateralLoop, VerticalLoop
from flightctl.control.registry import names as controller_names
from flightctl.io import parse_toml, read_toml
from flightctl.model.aero import AERO_MODELS
from flightctl.model.atmosphere import ATMOSPHERES
from flightctl.sim.environment import TABLE_KEYS, EnvironmentSpec, parse_environment
from flightctl.sim.modes import ControlMode, SpeedMode
from flightctl.validation import (
    Boolean,
    Interval,
    Key,
    Options,
    ParameterError,
    Table,
    check_table,
    fail,
    names_text,
    show,
)

_TOP_KEYS = {"name": str, "speed_fps": float, "altitude_ft": float, "duration_s": float}
_CMD_KEYS = ("time_s", "alpha_deg", "beta_deg", "phi_deg")
MISSION_KEYS = {
    VerticalLoop.ALTITUDE: ("altitude_change_ft", 0.0),
    VerticalLoop.FLIGHT_PATH: ("flight_path_deg", 0.0),
    VerticalLoop.LOAD_FACTOR: ("load_factor_g", 1.0),
    LateralLoop.HEADING: ("heading_change_deg", 0.0),
}
"""loop -> (the command-step key of its mission command, its default)"""

MAX_SPEED_FPS = 3000.0
"""fastest trim airspeed accepted [ft/s] (about Mach 2.7 at sea level): far beyond the
subsonic F-16 data already, and short of where the trim's dynamic pressure overflows"""


@dataclass(frozen=True)
class CommandStep:
    """Commands that hold from ``time_s`` until the next step."""

    time_s: float
    alpha_deg: float | str | None
    """alpha command [deg], or "trim"; None when a vertical loop sets it"""
    beta_deg: float
    phi_deg: float | None
    """bank command [deg]; None when the heading loop sets it"""
    mission: tuple[tuple[str, float], ...] = ()
    """the loops' mission commands of this step (``MISSION_KEYS`` key -> value)"""


INITIAL_STATE_KEYS = (
    "vt_fps",
    "alpha_deg",
    "beta_deg",
    "phi_deg",
    "theta_deg",
    "psi_deg",
    "p_dps",
    "q_dps",
    "r_dps",
    "north_ft",
    "east_ft",
    "alt_ft",
    "power_pct",
)
"""the keys of [scenario.initial_state], in the plant's state order (``flightctl.model.state``)"""
_ANGLE = ("_deg", "_dps")

_FINITE = Interval(float, None, None)
LOOP_KEYS = {
    "controller": Key(Options(controller_names)),
    "options": Key(Table(), {}),
    "gains": Key(Table(), {}),
    "plant_aero": Key(Options(AERO_MODELS), "morelli"),
    "model_aero": Key(Options(AERO_MODELS), "morelli"),
    "atmosphere": Key(Options(tuple(ATMOSPHERES)), "us76"),
    "actuators": Key(Boolean(), False),
    "speed_mode": Key(Options(SpeedMode.names()), SpeedMode.AUTOTHROTTLE.value),
    "control_mode": Key(Options(ControlMode.names()), ControlMode.SAMPLED.value),
    "dt_s": Key(Interval(float, 0, 0.05, closed="right"), 0.005),
}
"""[scenario.loop]: the closed loop a scenario is flown with (``ClosedLoopConfig``'s names)"""


@dataclass(frozen=True)
class InitialState:
    """The plant's state at t = 0 in the scenario file's units (``INITIAL_STATE_KEYS``)."""

    values: tuple[float, ...]
    """the 13 states: ft/s, deg, deg/s, ft and percent (power), as written"""

    def __post_init__(self) -> None:
        if len(self.values) != len(INITIAL_STATE_KEYS):
            raise ValueError(f"an initial state needs {len(INITIAL_STATE_KEYS)} values")
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        if not all(math.isfinite(v) for v in self.values):
            raise ValueError("the initial state must hold finite numbers")
        if self.values[0] <= 0:
            raise ValueError(f"initial_state.vt_fps = {self.values[0]:g} must be positive")

    @staticmethod
    def from_state(x) -> InitialState:
        """From a plant state (13, rad and rad/s inside)."""
        return InitialState(
            tuple(
                math.degrees(float(v)) if k.endswith(_ANGLE) else float(v)
                for k, v in zip(INITIAL_STATE_KEYS, x, strict=True)
            )
        )

    def state(self) -> np.ndarray:
        """The plant state (13, Stevens & Lewis order, rad and rad/s)."""
        return np.array(
            [
                math.radians(v) if k.endswith(_ANGLE) else v
                for k, v in zip(INITIAL_STATE_KEYS, self.values, strict=True)
            ]
        )

    def to_dict(self) -> dict:
        return dict(zip(INITIAL_STATE_KEYS, self.values, strict=True))


@dataclass(frozen=True)
class LoopSpec:
    """The closed loop of [scenario.loop] (validated names and numbers; ``LOOP_KEYS``)."""

    controller: str
    options: tuple[tuple[str, object], ...] = ()
    """the controller's structural options (name, value as written)"""
    gains: tuple[tuple[str, float], ...] = ()
    """gains of the loop (name, value); the others keep their defaults"""
    plant_aero: str = "morelli"
    model_aero: str = "morelli"
    atmosphere: str = "us76"
    actuators: bool = False
    speed_mode: str = SpeedMode.AUTOTHROTTLE.value
    control_mode: str = ControlMode.SAMPLED.value
    dt_s: float = 0.005
    """RK4 step [s]"""

    def to_dict(self) -> dict:
        return {
            "controller": self.controller,
            "options": dict(self.options),
            "gains": dict(self.gains),
            "plant_aero": self.plant_aero,
            "model_aero": self.model_aero,
            "atmosphere": self.atmosphere,
            "actuators": self.actuators,
            "speed_mode": self.speed_mode,
            "control_mode": self.control_mode,
            "dt_s": self.dt_s,
        }


REQUIREMENT_KINDS = ("altitude", "envelope")
"""what a requirement asks: "altitude" > floor_ft at every sample, or "envelope": inside
AeroBench's envelope (``flightctl.metrics.envelope``, its floor at floor_ft) at every sample"""
REQUIREMENT_KEYS = {
    "kind": Key(Options(REQUIREMENT_KINDS), "altitude"),
    "floor_ft": Key(_FINITE, 0.0),
}
"""[scenario.requirement]: what the run must satisfy over [0, duration] (falsification)"""


@dataclass(frozen=True)
class Requirement:
    """A requirement over the whole run (``flightctl.metrics.requirements`` judges it)."""

    kind: str = "altitude"
    """``REQUIREMENT_KINDS``"""
    floor_ft: float = 0.0
    """the altitude the run must stay above [ft]"""

    def __post_init__(self) -> None:
        if self.kind not in REQUIREMENT_KINDS:
            raise ValueError(
                f"unknown requirement {self.kind!r}: use one of {', '.join(REQUIREMENT_KINDS)}"
            )
        if not math.isfinite(self.floor_ft):
            raise ValueError(f"requirement floor_ft = {self.floor_ft} must be finite")

    def to_dict(self) -> dict:
        return {"kind": self.kind, "floor_ft": self.floor_ft}


@dataclass(frozen=True)
class Scenario:
    """A flight condition and a piecewise-constant command history (optionally an initial
    state and the loop that flies it)."""

    name: str
    speed_fps: float
    altitude_ft: float
    duration_s: float
    commands: tuple[CommandStep, ...] = (CommandStep(0.0, "trim", 0.0, 0.0),)
    loops: tuple[str, ...] = ()
    """the outer loops it flies (``flightctl.control.guidance.LOOP_NAMES``)"""
    initial_state: InitialState | None = None
    """the plant at t = 0 (None: the trim at speed_fps, altitude_ft)"""
    loop: LoopSpec | None = None
    """the closed loop the scenario is flown with (None: the caller's)"""
    requirement: Requirement | None = None
    """what the run must satisfy (a falsification's counterexample records it; None: none)"""
    environment: EnvironmentSpec = EnvironmentSpec()
    """its [wind], [turbulence], [gusts.NAME] and [failures.NAME] tables (numbers only)"""

    def __post_init__(self) -> None:
        object.__setattr__(self, "loops", tuple(self.loops))
        guidance = Guidance.of_loops(self.loops)  # ValueError for unknown or clashing loops
        owns_alpha = guidance is not None and guidance.vertical is not None
        owns_phi = guidance is not None and guidance.lateral is not None
        for c in self.commands:
            if (c.alpha_deg is None) != owns_alpha or (c.phi_deg is None) != owns_phi:
                raise ValueError(
                    f"scenario command at time_s = {c.time_s:g}: alpha_deg is given unless a "
                    "vertical loop sets it, phi_deg unless the heading loop sets it"
                )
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

    def guidance(self) -> Guidance | None:
        """The outer loops of the scenario with default gains (None: it flies none)."""
        return Guidance.of_loops(self.loops)

    def _on(self, dt: float, steps: int):
        t = np.arange(steps) * dt
        for c in self.commands:
            # Round to the step grid so a step at 1 s falls exactly on a sample instant.
            yield c, t >= c.time_s - 1e-9 * max(1.0, c.time_s)

    def command_history(self, dt: float, steps: int, alpha_trim_rad: float) -> np.ndarray:
        """Commands [alpha, beta, phi] in rad at t_k = k dt, k = 0..steps-1 (3 x steps). A
        channel a loop sets holds its trim value (alpha) or zero (phi): the loop's output
        replaces it in the run."""
        out = np.zeros((3, steps))
        for c, on in self._on(dt, steps):
            alpha = alpha_trim_rad if c.alpha_deg in ("trim", None) else math.radians(c.alpha_deg)
            phi = 0.0 if c.phi_deg is None else math.radians(c.phi_deg)
            out[:, on] = np.array([[alpha], [math.radians(c.beta_deg)], [phi]])
        return out

    def mission_history(
        self, dt: float, steps: int, altitude0_ft: float, heading0_rad: float
    ) -> np.ndarray:
        """The loops' mission commands at t_k (``Guidance.mission_names`` rows x steps): the
        altitude [ft] and heading [rad] relative to the start's ``altitude0_ft`` and
        ``heading0_rad``, the flight-path angle [rad], the load factor [g]."""
        guidance = self.guidance()
        loops = () if guidance is None else [v for v in (guidance.vertical, guidance.lateral) if v]
        out = np.zeros((len(loops), steps))
        for c, on in self._on(dt, steps):
            given = dict(c.mission)
            for row, loop in enumerate(loops):
                key, default = MISSION_KEYS[loop]
                v = float(given.get(key, default))
                if loop is VerticalLoop.ALTITUDE:
                    v += altitude0_ft
                elif loop is VerticalLoop.FLIGHT_PATH:
                    v = math.radians(v)
                elif loop is LateralLoop.HEADING:
                    v = heading0_rad + math.radians(v)
                out[row, on] = v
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


def _initial_state(table, where: str) -> InitialState:
    keys = {k: Key(_FINITE) for k in INITIAL_STATE_KEYS}
    t = check_table(where, table, keys)
    try:
        return InitialState(tuple(t[k] for k in INITIAL_STATE_KEYS))
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def _loop(table, where: str) -> LoopSpec:
    t = check_table(where, table, LOOP_KEYS)
    options = []
    for k, v in t["options"].items():
        if not isinstance(v, (str, bool, int, float)):
            fail(f"{where}.options.{k}", "a string, number or true/false", show(v))
        options.append((k, v))
    gains = []
    for k, v in t["gains"].items():
        gains.append((k, _check_number(v, f"{where}.gains.{k}")))
    return LoopSpec(
        **{k: v for k, v in t.items() if k not in ("options", "gains")},
        options=tuple(options),
        gains=tuple(gains),
    )


def scenario_from_dict(data: dict, source: str = "scenario") -> Scenario:
    """Validate a parsed TOML document (``{"scenario": {...}}``) into a ``Scenario``."""
    tables = set(data) - {"scenario"} - set(TABLE_KEYS)
    if "scenario" not in data or tables:
        extra = names_text(sorted(tables)) or "(none)"
        raise ValueError(
            f"{source}: expected one [scenario] table (and optionally "
            f"{', '.join(f'[{t}]' for t in TABLE_KEYS)}); found keys {extra}"
        )
    try:
        env = parse_environment(data)
    except ParameterError as exc:
        raise ValueError(f"{source}: {exc}") from None
    sc = data["scenario"]
    if not isinstance(sc, dict):
        raise ValueError(
            f"{source}: scenario must be a table ([scenario] with name, speed_fps, ...), "
            f"got {show(sc)}"
        )
    allowed = set(_TOP_KEYS) | {"command", "loops", "initial_state", "loop", "requirement"}
    unknown = set(sc) - allowed
    if unknown:
        raise ValueError(
            f"{source}: unknown key(s) {names_text(sorted(unknown))} in [scenario]; "
            f"allowed: {', '.join(sorted(allowed))}"
        )
    extra = {}
    try:
        if "initial_state" in sc:
            extra["initial_state"] = _initial_state(sc["initial_state"], "scenario.initial_state")
        if "loop" in sc:
            extra["loop"] = _loop(sc["loop"], "scenario.loop")
        if "requirement" in sc:
            t = check_table("scenario.requirement", sc["requirement"], REQUIREMENT_KEYS)
            extra["requirement"] = Requirement(**t)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    if "command" not in sc and ("initial_state" in extra or "loop" in extra):
        sc = {**sc, "command": [{"time_s": 0.0, "alpha_deg": "trim", "beta_deg": 0.0,
                                 "phi_deg": 0.0}]}  # fmt: skip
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
    loops = sc.get("loops", [])
    if not isinstance(loops, list) or not all(isinstance(n, str) for n in loops):
        raise ValueError(
            f"{source}: scenario.loops must be a list of loop names, got {show(loops)}"
        )
    try:
        guidance = Guidance.of_loops(loops)
    except ValueError as exc:
        raise ValueError(f"{source}: scenario.loops: {exc}") from None
    owned = [] if guidance is None else [v for v in (guidance.vertical, guidance.lateral) if v]
    keys = [k for k in _CMD_KEYS if not (
        (k == "alpha_deg" and guidance is not None and guidance.vertical is not None)
        or (k == "phi_deg" and guidance is not None and guidance.lateral is not None)
    )]  # fmt: skip
    mission_keys = [MISSION_KEYS[v][0] for v in owned]
    steps = []
    for i, c in enumerate(sc["command"]):
        where = f"{source}: scenario.command[{i}]"
        if not isinstance(c, dict):
            raise ValueError(f"{where} must be a table")
        for k, loop in (("alpha_deg", "a vertical loop"), ("phi_deg", "the heading loop")):
            if k in c and k not in keys:
                raise ValueError(f"{where}: {k} is set by {loop} of scenario.loops: remove it")
        unknown = set(c) - set(keys) - set(mission_keys)
        missing = [k for k in keys if k not in c]
        if unknown:
            raise ValueError(
                f"{where}: unknown key(s) {names_text(sorted(unknown))}; "
                f"allowed: {', '.join([*keys, *mission_keys])}"
            )
        if missing:
            raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
        alpha = c.get("alpha_deg")
        if alpha is not None and alpha != "trim":
            alpha = _check_number(alpha, f'{where}.alpha_deg (a number or "trim")')
        mission = tuple((k, _check_number(c[k], f"{where}.{k}")) for k in mission_keys if k in c)
        steps.append(
            CommandStep(
                time_s=_check_number(c["time_s"], f"{where}.time_s"),
                alpha_deg=alpha,
                beta_deg=_check_number(c["beta_deg"], f"{where}.beta_deg"),
                phi_deg=_check_number(c["phi_deg"], f"{where}.phi_deg") if "phi_deg" in c else None,
                mission=mission,
            )
        )
    try:
        return Scenario(commands=tuple(steps), loops=tuple(loops), environment=env, **top, **extra)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def scenario_to_dict(sc: Scenario) -> dict:
    """The TOML structure of ``sc`` (``scenario_from_dict`` reads it back to an equal one;
    floats are written exactly)."""
    out: dict = {
        "name": sc.name,
        "speed_fps": sc.speed_fps,
        "altitude_ft": sc.altitude_ft,
        "duration_s": sc.duration_s,
    }
    if sc.initial_state is not None:
        out["initial_state"] = sc.initial_state.to_dict()
    if sc.loop is not None:
        out["loop"] = sc.loop.to_dict()
    if sc.requirement is not None:
        out["requirement"] = sc.requirement.to_dict()
    if sc.loops:
        out["loops"] = list(sc.loops)
    out["command"] = [_command_dict(c) for c in sc.commands]
    return {"scenario": out, **sc.environment.to_dict()}


def _command_dict(c: CommandStep) -> dict:
    """A command step's TOML table: a channel an outer loop owns (None) is left out, the
    loops' mission commands follow."""
    out = {"time_s": c.time_s, "alpha_deg": c.alpha_deg, "beta_deg": c.beta_deg,
           "phi_deg": c.phi_deg}  # fmt: skip
    return {**{k: v for k, v in out.items() if v is not None}, **dict(c.mission)}


def load_scenario(path: str | Path) -> Scenario:
    """A scenario from a TOML file (format in the module docstring)."""
    return scenario_from_dict(read_toml(path, "scenario file"), str(path))


@lru_cache(maxsize=1)
def paper_scenario() -> Scenario:
    """The paper's Sec. V commands at 500 ft/s, 10,000 ft (parsed once: a ``Scenario`` is
    immutable)."""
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


BENCHMARK_FOLDER = "benchmark_scenarios"
"""folder of ``flightctl/data`` holding benchmark scenarios that fly their own loop from a
given state ([scenario.loop], [scenario.initial_state]; AeroBench's GCAS): accepted by name like
the library's, listed by ``flightctl scenarios``, and not flown by leagues"""


def benchmark_scenarios() -> dict[str, str]:
    """The shipped benchmark scenarios: name -> the text of its TOML file, by name."""
    folder = resources.files("flightctl.data").joinpath(BENCHMARK_FOLDER)
    files = [f for f in folder.iterdir() if f.name.endswith(".toml")]
    return {f.name.removesuffix(".toml"): f.read_text("utf-8") for f in sorted(files, key=str)}


def scenario(name_or_path: str) -> Scenario:
    """A scenario by name (``library_scenarios``: "paper", "bank-to-bank", ...;
    ``benchmark_scenarios``: "aerobench-gcas") or a TOML file path."""
    if name_or_path == "paper":
        return paper_scenario()
    if not str(name_or_path).endswith(".toml"):
        library = library_scenarios()
        folder = LIBRARY_FOLDER
        if name_or_path not in library:
            library, folder = benchmark_scenarios(), BENCHMARK_FOLDER
        if name_or_path not in library:
            known = [*library_scenarios(), *benchmark_scenarios()]
            raise ValueError(
                f"unknown scenario {name_or_path!r}: use one of {', '.join(known)} or a .toml file"
            )
        source = f"{folder}/{name_or_path}.toml"
        return scenario_from_dict(parse_toml(library[name_or_path], source), source)
    return load_scenario(name_or_path)
