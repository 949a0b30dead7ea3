"""Closed-loop simulation: trim, build (once, compiled, cached), run, check, and wrap.

A whole run is one compiled function: the RK4 step of ``closed_loop.build_step`` generated to
C by CasADi and rolled over time by a C loop (``flightctl.sim.rolled``), compiled once per
structure (controller type and options, plant options, dt, number of steps), cached on disk.
Everything a campaign varies is an input, the gains included: ``ClosedLoopConfig.structure()``
is the key, so configs that differ only in their gains share one compiled function.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
import warnings
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import NamedTuple

import casadi as ca
import numpy as np

from flightctl.analysis.components import MOMENT_COEFFICIENTS
from flightctl.analysis.round_trim import RoundTrimCondition, trim_round
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.control.registry import make as make_controller
from flightctl.io import verify_checked, write_checked
from flightctl.memory import MemoryEstimate
from flightctl.memory import check_memory as check_estimate
from flightctl.model.actuators import Actuators
from flightctl.model.aero import aero_model
from flightctl.model.atmosphere import ATMOSPHERES
from flightctl.model.dynamics import F16
from flightctl.model.gust import gust_velocities
from flightctl.model.params import f16_params
from flightctl.model.state import NU, NX, X
from flightctl.model.turbulence import draw_gusts, field_at
from flightctl.sim.closed_loop import (
    AIR_OUTPUTS,
    FLOWN_AIR_OUTPUTS,
    LOSS_OUTPUTS,
    N_CHANNELS,
    N_GUST_ROWS,
    SURFACE_OUTPUTS,
    ClosedLoopConfig,
    Layout,
    RunParams,
    build_step,
    filter_coefficients,
    initial_state,
    mean_wind_at,
    measured_function,
    n_run_params,
    nominal_plant_params,
    wind_vector,
)
from flightctl.sim.closed_loop import N_FORCE_FACTORS as N_FORCE
from flightctl.sim.compile import (
    CompileInfo,
    cache_dir,
    compile_cached,
    function_key,
    memo,
    own_code,
    source_digest,
)
from flightctl.sim.environment import environment, with_environment
from flightctl.sim.modes import ControlMode
from flightctl.sim.plants import PlantKind, nominal_params, truth_of
from flightctl.sim.rolled import loop_mx, loop_source
from flightctl.sim.scenario import LoopSpec, Scenario, paper_scenario
from flightctl.sim.sensors import draw_noise
from flightctl.sim.trajectory import Trajectory
from flightctl.uncertainty.modeling_error import ModelingError
from flightctl.units import DEG_PER_RAD as DEG

# Divergence thresholds: beyond these the run's numbers no longer mean anything.
MIN_SPEED_FPS = 100.0
"""below this the aircraft is far outside the subsonic database and the trim regime"""
MAX_ABS_THETA_RAD = math.radians(85.0)
"""Assumption 4 / Euler-angle singularity margin"""
MIN_ABS_DET_G1 = 1e-3
"""Lemma 1: g1 is treated as singular below this"""
MIN_G2_RATIO = 1e-4
"""Assumption 6: g2 is treated as singular below this Hadamard ratio"""
ENVELOPE_MARGIN_RAD = math.radians(2.0)
"""how far alpha/beta may leave the aero data before a run counts as diverged"""
MAX_STEPS = 1_000_000
"""longest run accepted (memory grows with the steps: about 3.5 kB per step for the adaptive law,
``estimate_memory_bytes``)"""


@dataclass(frozen=True)
class RunSetup:
    """Everything numeric of one run: initial closed-loop state, commands and run parameters."""

    z0: np.ndarray
    commands: np.ndarray
    """3 x steps"""
    params: RunParams
    trim_state: np.ndarray
    """the trimmed state's 13-state vector"""
    trim_input: np.ndarray
    steps: int
    meta: dict = field(default_factory=dict)
    noise: np.ndarray | None = None
    """the sensors' standard normals, N_MEASURED x steps (loops with sensors only)"""
    controller_commands: np.ndarray | None = None
    """the controller's own commands (its ``command_names``) x steps; None when it has none"""
    mission: np.ndarray | None = None
    """the guidance's mission commands, ``Guidance.mission_names`` x steps (loops with
    guidance only)"""
    trim_raw: np.ndarray | None = None
    """the trimmed raw state of a round-Earth plant (None on the flat Earth)"""
    gusts: np.ndarray | None = None
    """the gusts of each step (turbulence and discrete gusts), 6 x steps: u, v, w [ft/s] in
    body axes, p, q, r [rad/s] (loops with gusts only)"""
    clock: np.ndarray | None = None
    """each step's start time [s], the failures' clock (loops with failures only)"""

    def step_inputs(self) -> np.ndarray:
        """The per-step input of the compiled run: the reference commands, the controller's
        own commands, the outer loops' mission commands, then the sensors' noise, the gusts and
        the clock (those the loop has; ``ClosedLoopConfig.step_input_rows``)."""
        parts = (
            self.commands, self.controller_commands, self.mission, self.noise, self.gusts,
            self.clock,
        )  # fmt: skip
        rows = [a for a in parts if a is not None]
        if len(rows) == 1:
            return self.commands
        return np.vstack([np.atleast_2d(a) for a in rows])


def truth_plant(cfg: ClosedLoopConfig):
    """The nominal truth plant of a config (exact inertia constants, as in the closed loop): an
    ``F16`` on the flat Earth, a ``RoundEarthF16`` otherwise."""
    return truth_of(cfg.plant, cfg.plant_aero, cfg.atmosphere, nominal_params(cfg.plant), cfg.site)


def controller_model(cfg: ClosedLoopConfig) -> F16:
    """The controller's model of a config (``ControlContext.model``) with nominal parameters."""
    return F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=nominal_params("flat"))


def _trim(cfg: ClosedLoopConfig, speed: float, alt: float, xcg: float | None) -> TrimPoint:
    params = nominal_params(cfg.plant)
    if xcg is not None:
        params = replace(params, xcg=xcg)
    truth = truth_of(cfg.plant, cfg.plant_aero, cfg.atmosphere, params, cfg.site)
    if cfg.plant is PlantKind.FLAT:
        res = trim(truth, TrimCondition(speed, alt))
        if not res.converged:
            raise ValueError(f"the scenario's initial condition does not trim: {res.message}")
        return TrimPoint(np.asarray(res.state, dtype=float), np.asarray(res.input, dtype=float))
    site = cfg.site
    # in a wind, trimmed in it: the aircraft's velocity over the Earth is its air velocity plus
    # the wind (the 13-state vector, relative to the air mass, barely moves with the wind)
    wind = wind_vector(cfg)
    at = tuple(mean_wind_at(cfg, wind, alt)) if cfg.wind is not None else (0.0, 0.0, 0.0)
    cond = RoundTrimCondition(site.lat_deg, site.lon_deg, alt, speed, site.course_deg, at)
    res = trim_round(truth, cond)
    if not res.converged:
        raise ValueError(f"the scenario's initial condition does not trim: {res.message}")
    x13 = np.asarray(measured_function(cfg)(res.state, res.input[0], wind), dtype=float).ravel()
    return TrimPoint(x13, np.asarray(res.input, dtype=float), np.asarray(res.state, dtype=float))


@lru_cache(maxsize=256)
def _trim_cached(cfg_key, speed, alt, xcg=None):
    """The trimmed state and input at (speed, alt) (and the truth's c.g. ``xcg``, None: the
    nominal), from the disk cache when a process has trimmed the same plant before (the
    solver and SciPy's optimize cost ~0.4 s of start-up); JSON keeps every float exactly."""
    cfg = cfg_key
    # A truth of the user's classes (aero, atmosphere) is keyed by its equations' graph too.
    code = "" if own_code(cfg) else f"|graph={function_key(truth_plant(cfg).derivative_function)}"
    at = f"{speed!r}|{alt!r}" + ("" if xcg is None else f"|xcg={xcg!r}")
    key = hashlib.sha256(f"{cfg!r}|{at}|{source_digest()}{code}".encode())
    key = key.hexdigest()[:20]
    path = cache_dir() / f"trim_{key}.json"
    cached = _read_trim(path)
    if cached is not None:
        return cached
    point = _trim(cfg, speed, alt, xcg)
    record = {"state": point.state.tolist(), "input": point.input.tolist()}
    if point.raw is not None:
        record["raw"] = point.raw.tolist()
    try:
        write_checked(path, json.dumps(record, allow_nan=False).encode())
    except (OSError, ValueError):
        pass  # a read-only cache (or a non-finite trim) only costs the next process the trim
    return point


def _read_trim(path) -> TrimPoint | None:
    """The trim cached in ``path`` if it matches its checksum and holds a finite state (13),
    input (4) and, for a round-Earth plant, raw state; else None (trimmed again and
    rewritten), with a warning when the file is there but fails its check."""
    if not path.exists():
        return None
    why = verify_checked(path)
    if why is None:
        try:
            rec = json.loads(path.read_bytes())
            raw = rec.get("raw")
            point = TrimPoint(
                np.array(rec["state"], dtype=float),
                np.array(rec["input"], dtype=float),
                None if raw is None else np.array(raw, dtype=float),
            )
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            why = "not a trim record"
        else:
            if (
                point.state.shape == (NX,)
                and point.input.shape == (NU,)
                and (point.raw is None or point.raw.ndim == 1)
                and all(np.all(np.isfinite(a)) for a in point if a is not None)
            ):
                return point
            why = "not a finite trim state and input"
    warnings.warn(
        f"flightctl: the cached trim {path.name} fails its check ({why}); trimming again",
        RuntimeWarning,
        stacklevel=4,
    )
    return None


class TrimPoint(NamedTuple):
    """A converged trim: the state (13) and the input [throttle, de, da, dr]; on a round-Earth
    plant also its raw state (``state`` is then the raw state's 13-state equivalent)."""

    state: np.ndarray
    input: np.ndarray
    raw: np.ndarray | None = None


def _factors(modeling_error) -> tuple[float, ...]:
    if modeling_error is None:
        return (0.0,) * len(MOMENT_COEFFICIENTS)
    if not isinstance(modeling_error, ModelingError):
        raise TypeError(
            "modeling_error must be a flightctl ModelingError (e.g. "
            "flightctl.uncertainty.modeling_error.paper()) or None"
        )
    return modeling_error.e


def for_scenario(cfg: ClosedLoopConfig, scenario: Scenario) -> ClosedLoopConfig:
    """``cfg`` with the outer loops the scenario flies (``Scenario.loops``): the guidance's
    gains are ``cfg``'s when it has the same loops, else the defaults; no loops, no guidance."""
    want = scenario.guidance()
    have = cfg.guidance
    if want is None:
        return replace(cfg, guidance=None) if have is not None else cfg
    if have is not None and have.structure() == want:
        return cfg
    gains = have.gains if have is not None else want.gains
    return replace(cfg, guidance=replace(want, gains=gains))


def setup_run(
    cfg: ClosedLoopConfig,
    scenario: Scenario,
    modeling_error: ModelingError | None = None,
    duration_s: float | None = None,
    noise_seed: int = 0,
    turbulence_seed: int = 0,
) -> RunSetup:
    """Trim the truth at the scenario's condition and lay out the inputs of a run (the gains,
    sensor levels, wind, gusts and failures are ``cfg``'s; the sensors' noise is drawn from
    ``noise_seed``, the turbulence from ``turbulence_seed``).

    A horizontal wind leaves the trim of the scenario's level flight as it is on the flat Earth
    (relative to the air mass, with or without shear: the wind does not change along a level
    path), so the trim is the still-air one; on the round Earth, whose states are inertial, the
    truth is trimmed in the wind (``flightctl.analysis.round_trim``)."""
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration {duration} s must be positive")
    steps = int(round(duration / cfg.dt_s))
    if steps < 1:
        raise ValueError(f"duration {duration} s is shorter than one step of {cfg.dt_s} s")
    if abs(steps * cfg.dt_s - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(
            f"duration {duration} s is not a whole number of steps of "
            f"{cfg.dt_s} s: choose a step that divides it"
        )
    if steps > MAX_STEPS:
        raise ValueError(
            f"{steps} steps exceed the limit of {MAX_STEPS}: use a larger step "
            "or a shorter duration"
        )
    if steps % cfg.control_period_steps:
        raise ValueError(
            f"{steps} steps are not a whole number of control periods of "
            f"{cfg.control_period_steps} steps"
        )
    lo, hi = cfg.atmosphere.altitude_range_ft
    if not lo <= scenario.altitude_ft <= hi:
        raise ValueError(
            f"scenario altitude {scenario.altitude_ft} ft is outside the "
            f"{cfg.atmosphere.name} atmosphere ({lo:g} to {hi:.0f} ft)"
        )
    _check_scenario_environment(cfg, scenario)
    want = scenario.guidance()
    have = cfg.guidance.structure() if cfg.guidance is not None else None
    if want != have:
        raise ValueError(
            f"scenario {scenario.name} flies the loops {list(scenario.loops)}, the closed loop "
            f"{list(cfg.guidance.loops()) if cfg.guidance else []}: give the loop the "
            "scenario's (flightctl.sim.simulate.for_scenario)"
        )
    res = _trim_cached(_trim_key(cfg), scenario.speed_fps, scenario.altitude_ft)
    cmds = scenario.command_history(cfg.dt_s, steps, float(res.state[X.ALPHA]))
    check_commands(cfg, cmds)
    x0 = res.state if scenario.initial_state is None else scenario.initial_state.state()
    mission = None
    if cfg.guidance is not None:
        # the mission is stated relative to where the flight starts
        mission = scenario.mission_history(cfg.dt_s, steps, float(x0[X.ALT]), float(x0[X.PSI]))
    z0 = initial_state(cfg, x0, res.input[1:], float(res.input[0]), raw=res.raw)
    tau = (cfg.actuators or Actuators()).time_constant_s
    params = RunParams(
        v_ref_fps=scenario.speed_fps,
        throttle_trim=float(res.input[0]),
        gains=tuple(cfg.gain_vector()),
        moment_factors=_factors(modeling_error),
        force_factors=modeling_error.forces if modeling_error is not None else (0.0,) * N_FORCE,
        plant_params=() if cfg.plant is PlantKind.FLAT else nominal_plant_params(cfg.plant),
        actuator_tau_s=tau,
        sensor_levels=tuple(cfg.sensor_levels.vector()) if cfg.sensors is not None else (),
        wind=tuple(cfg.wind.vector()) if cfg.wind is not None else (),
        failures=tuple(cfg.failures.vector()) if cfg.failures is not None else (),
        episode_steps=(float(steps),) if cfg.controller.residual_policy() is not None else (),
    )
    ctrl_cmds = None
    if cfg.n_commands:
        hold = cfg.controller.command_defaults(
            res.state, res.input[1:], float(res.input[0]), controller_model(cfg)
        )
        ctrl_cmds = np.repeat(np.asarray(hold, dtype=float).reshape(-1, 1), steps, axis=1)
    return RunSetup(
        noise=draw_noise(noise_seed, steps) if cfg.sensors is not None else None,
        gusts=gust_inputs(cfg, scenario.speed_fps, scenario.altitude_ft, steps, turbulence_seed),
        clock=failure_clock(cfg, steps),
        mission=mission,
        z0=z0,
        commands=cmds,
        params=params,
        trim_state=res.state,
        trim_input=res.input,
        steps=steps,
        meta={"alpha_trim_deg": float(res.state[X.ALPHA] * DEG)},
        controller_commands=ctrl_cmds,
        trim_raw=res.raw,
    )


def at_cg(cfg: ClosedLoopConfig, scenario: Scenario, setup: RunSetup, xcg: float) -> RunSetup:
    """``setup`` (``setup_run``'s of ``scenario``) with the truth trimmed at the c.g. ``xcg``
    [fraction of cbar] (``trim_point``): its initial state, trim throttle and alpha commands;
    the controller's model keeps the nominal c.g. The truth's parameters
    (``RunParams.plant_params``) are the caller's to set (a campaign's samples perturb them).
    One-line ``ValueError`` when the truth does not trim there."""
    try:
        res = trim_point(cfg, scenario.speed_fps, scenario.altitude_ft, xcg)
    except ValueError as exc:
        raise ValueError(f"does not trim at xcg {xcg:g}: {exc}") from None
    z0 = initial_state(cfg, res.state, res.input[1:], float(res.input[0]), raw=res.raw)
    alpha = float(res.state[X.ALPHA])
    return replace(
        setup,
        z0=z0,
        commands=scenario.command_history(cfg.dt_s, setup.steps, alpha),
        params=replace(setup.params, throttle_trim=float(res.input[0])),
        trim_state=res.state,
        trim_input=res.input,
        trim_raw=res.raw,
        meta={**setup.meta, "alpha_trim_deg": alpha * DEG},
    )


def loop_config(loop: LoopSpec) -> ClosedLoopConfig:
    """The closed loop of a scenario's [scenario.loop] table (one-line ``ValueError`` for an
    option or gain the controller does not have)."""
    cfg = ClosedLoopConfig(
        controller=make_controller(loop.controller, **dict(loop.options)),
        plant_aero=aero_model(loop.plant_aero),
        model_aero=aero_model(loop.model_aero),
        atmosphere=ATMOSPHERES[loop.atmosphere],
        actuators=Actuators() if loop.actuators else None,
        speed_mode=loop.speed_mode,
        control_mode=loop.control_mode,
        dt_s=loop.dt_s,
    )
    return cfg.with_gains(dict(loop.gains)) if loop.gains else cfg


def _check_scenario_environment(cfg: ClosedLoopConfig, scenario: Scenario) -> None:
    env = scenario.environment
    missing = [
        name
        for name, given, has in (
            ("wind", env.wind, cfg.wind),
            ("turbulence", env.turbulence, cfg.turbulence),
            ("gusts", env.gusts, cfg.gusts),
            ("failures", env.failures, cfg.failures),
        )
        if given and not has
    ]
    if missing:
        raise ValueError(
            f"scenario {scenario.name} has a [{missing[0]}] table that the loop does not fly: "
            "use simulate(), or with_scenario_environment(cfg, scenario) for the loop"
        )


def with_scenario_environment(cfg: ClosedLoopConfig, scenario: Scenario) -> ClosedLoopConfig:
    """``cfg`` with the scenario's wind, turbulence, gusts and failures where it has none."""
    if not scenario.environment:
        return cfg
    return with_environment(cfg, environment(scenario.environment), override=False)


_SPAN_FT = f16_params(inertia_constants="exact").b_ft
"""the wingspan that sets the rotary gusts' filters [ft]"""


def gust_inputs(
    cfg: ClosedLoopConfig,
    speed_fps: float,
    altitude_ft: float,
    steps: int,
    seed: int,
    sample: int = 0,
) -> np.ndarray | None:
    """The gust rows of a run (None for a loop without gusts): the turbulence of
    ``cfg.turbulence`` at the scenario's airspeed and altitude, drawn from (``seed``,
    ``sample``) (``flightctl.model.turbulence.draw_gusts``), plus the discrete gusts flown into
    at the scenario's airspeed."""
    if not cfg.gusting:
        return None
    if cfg.turbulence is not None and cfg.turbulence.scale > 0:
        field = field_at(cfg.turbulence, altitude_ft, speed_fps, _SPAN_FT)
        out = draw_gusts(field, cfg.dt_s, steps, seed, sample)  # a fresh array, ours to add to
    else:
        out = np.zeros((N_GUST_ROWS, steps))
    if cfg.gusts:
        out[:3] += gust_velocities(cfg.gusts, np.arange(steps) * cfg.dt_s, speed_fps)
    return out


def failure_clock(cfg: ClosedLoopConfig, steps: int) -> np.ndarray | None:
    """The failures' clock row (each step's start time) or None for a loop without failures."""
    return None if cfg.failures is None else np.arange(steps) * cfg.dt_s


def trim_point(
    cfg: ClosedLoopConfig,
    speed_fps: float,
    altitude_ft: float,
    xcg: float | None = None,
    wind=None,
) -> TrimPoint:
    """The truth of ``cfg`` (nominal, or with its c.g. at ``xcg``) trimmed at (speed,
    altitude), disk-cached (``ValueError`` when it does not trim); ``wind``: a run's own wind
    numbers (``Wind.vector()``, a sample's) in place of the loop's, which a round-Earth truth
    is trimmed in (kept in memory only: a campaign draws one per sample)."""
    xcg = None if xcg is None else float(xcg)
    key = _trim_key(cfg)
    if wind is not None and key.wind is not None:
        own = tuple(float(v) for v in wind_vector(cfg, wind))
        if own != tuple(cfg.wind.vector()):
            return _trim_in_wind(key, float(speed_fps), float(altitude_ft), xcg, own)
    return _trim_cached(key, float(speed_fps), float(altitude_ft), xcg)


@lru_cache(maxsize=4096)
def _trim_in_wind(key: ClosedLoopConfig, speed, alt, xcg, wind: tuple) -> TrimPoint:
    return _trim(replace(key, wind=key.wind.with_vector(wind)), speed, alt, xcg)


def _trim_key(cfg: ClosedLoopConfig) -> ClosedLoopConfig:
    # The trim depends only on the truth plant (and, on the round Earth, whose states are
    # inertial, on the wind); one key for every controller.
    return ClosedLoopConfig(
        plant_aero=cfg.plant_aero,
        atmosphere=cfg.atmosphere,
        dt_s=cfg.dt_s,
        plant=cfg.plant,
        site=cfg.site,
        wind=cfg.wind if cfg.plant is not PlantKind.FLAT else None,
    )


def check_commands(cfg: ClosedLoopConfig, cmds: np.ndarray) -> None:
    """Refuse (one-line ``ValueError``) commands outside the model's alpha/beta envelope or a
    bank command of 90 deg or more."""
    a_lo, a_hi = cfg.plant_aero.alpha_range_rad
    b_lo, b_hi = cfg.plant_aero.beta_range_rad
    amin, amax = cmds[0].min(), cmds[0].max()
    if amin < a_lo or amax > a_hi:
        raise ValueError(
            f"alpha command {amin * DEG:.1f}..{amax * DEG:.1f} deg leaves the "
            f"model's envelope ({a_lo * DEG:.0f} to {a_hi * DEG:.0f} deg)"
        )
    if cmds[1].min() < b_lo or cmds[1].max() > b_hi:
        raise ValueError(
            f"beta command leaves the model's envelope ({b_lo * DEG:.0f} to {b_hi * DEG:.0f} deg)"
        )
    if np.max(np.abs(cmds[2])) >= math.radians(90.0):
        raise ValueError("bank-angle command must stay within +-90 deg")


_RUNS: dict = memo()
"""(structure, steps, compiled, keep) -> (run function, CompileInfo), in this process"""


BLOCK_STEPS = 4000
"""a run longer than this is flown as successive blocks of this many steps, each a call of
one compiled function (``execute``): a long run compiles once per structure and block, not
once per length (CasADi's mapaccum, the virtual machine's run, costs time and memory that grow
faster than its length: 100,000 steps took 65 s and 5.8 GB to build), and the divergence
check between blocks stops a diverged run early. 4000 steps = the paper's 20 s at 5 ms."""

COMPILE_BYTES_BASE = 80e6
"""memory of building and compiling any run function [bytes] (measured, this process and gcc
together: 70 MB for backstepping, 28 states)"""
COMPILE_BYTES_PER_STATE = 290e3
"""... plus this per closed-loop state: the step's graph and gcc on its C grow with it
(measured with the adaptive law, N2 = 10 to 200: 90, 144, 288 and 573 MB at 131, 431, 1031 and
2031 states; this line is 1.1 to 1.35 times the measured)"""
RUN_BYTES_PER_VALUE = 20.0
"""memory of a run per recorded number (the state and outputs of every step): the outputs, the
trajectory built from them and the summaries' copies (measured 16 B, 8-byte floats)"""
RUN_BYTES_PER_STEP = 600.0
"""... plus this per step, whatever the law (the commands, the Lyapunov monitor; measured 465 B)"""
FILES_BYTES_PER_STEP = 1600.0
"""... plus this per step for ``simulate --out`` (the CSV text and the figure; measured 1.2 kB)"""


def estimate_memory_bytes(
    cfg: ClosedLoopConfig, steps: int, runs: int = 1, files: bool = False
) -> dict:
    """Memory a run (or ``runs`` runs at once) needs [bytes]: compiling its function
    (``compile``), and flying and summarising it (``run``: ``steps`` x (state + outputs)
    numbers per run, with ``files`` the CSV and figure of ``simulate --out``); ``total``."""
    nz = Layout.of(cfg).size
    n_out = len(cfg.output_names())
    steps = min(int(steps), MAX_STEPS)
    compile_bytes = COMPILE_BYTES_BASE + COMPILE_BYTES_PER_STATE * nz
    per_step = RUN_BYTES_PER_VALUE * (nz + n_out) + RUN_BYTES_PER_STEP
    per_step += FILES_BYTES_PER_STEP if files else 0.0
    run_bytes = per_step * steps * max(1, int(runs))
    return {"compile": compile_bytes, "run": run_bytes, "total": compile_bytes + run_bytes}


def memory_estimate(
    cfg: ClosedLoopConfig,
    steps: int,
    runs: int = 1,
    files: bool = False,
    fix: str = "use fewer steps (a shorter duration or a larger step), a smaller network or "
    "fewer runs at once",
) -> MemoryEstimate:
    """``estimate_memory_bytes`` as a ``flightctl.memory.MemoryEstimate`` (``fix``: what
    the refusal tells the user to lower)."""
    need = estimate_memory_bytes(cfg, steps, runs, files)
    return MemoryEstimate(
        what="this run" if runs == 1 else f"these {runs} runs",
        parts=(
            (f"compiling {Layout.of(cfg).size} states", need["compile"]),
            (f"{min(int(steps), MAX_STEPS)} steps", need["run"]),
        ),
        fix=fix,
    )


def check_memory(
    cfg: ClosedLoopConfig,
    steps: int,
    runs: int = 1,
    max_memory_gb: float | None = None,
    files: bool = False,
    fix: str | None = None,
) -> None:
    """Refuse (``flightctl.memory.MemoryBudgetError``, a one-line ``ValueError``), before
    anything is built, a run whose memory estimate exceeds the available memory or the budget
    ``max_memory_gb`` (default: ``$FLIGHTCTL_MAX_MEMORY_GB``, else none)."""
    kwargs = {} if fix is None else {"fix": fix}
    check_estimate(memory_estimate(cfg, steps, runs, files, **kwargs), max_memory_gb)


@lru_cache(maxsize=64)
def _user_code_digest(structure: ClosedLoopConfig) -> str | None:
    if own_code(structure):
        return None
    return function_key(build_step(structure))


def user_code_digest(cfg: ClosedLoopConfig) -> str | None:
    """None when flightctl's own source determines what ``cfg`` flies (``own_code``); else the
    hash of its closed-loop step's graph, which changes whenever the user's law (a controller or
    aero model in a script, a notebook or a plugin) does. Campaigns and leagues put it in their
    fingerprint, so resuming after an edit of the user's law is refused instead of mixing the
    old law's chunks with the new one's."""
    return _user_code_digest(_structure(cfg))


@lru_cache(maxsize=64)
def _structure(cfg: ClosedLoopConfig) -> ClosedLoopConfig:
    # structure() validates a new config (~50 us): a run of 4000 steps takes ~4 ms
    return cfg.structure()


def run_function(
    cfg: ClosedLoopConfig, steps: int, compiled: bool = True, keep: int | None = None
) -> tuple[ca.Function, CompileInfo]:
    """``run(z0, R[n_step_inputs x steps], params) -> (Z[keep x steps], OUT[nout x steps])``,
    built once per structure: the gains are in ``params`` (``RunParams.vector``). ``keep``: the
    first rows of the state to return (default: all).

    Compiled, it is the step rolled as one C loop (``flightctl.sim.rolled``); otherwise (or
    without a C compiler) the same function as a CasADi ``mapaccum`` on the virtual machine."""
    cfg = _structure(cfg)
    keep = Layout.of(cfg).size if keep is None else int(keep)
    key = (cfg, steps, compiled, keep)
    if key in _RUNS:
        fun, info = _RUNS[key]
        return fun, CompileInfo(info.backend, True, info.path)

    def coefficients() -> ca.Function:
        # The filter's discretisation depends on its gains only: computed once per run.
        p_sx = ca.SX.sym("p", n_run_params(cfg))
        return ca.Function("filter_coefficients", [p_sx], [filter_coefficients(cfg, p_sx)])

    steps_built: dict = {}

    def step(sample: bool | None = None) -> ca.Function:
        # built once: a user's law is hashed from its step, which a compilation then reuses
        if sample not in steps_built:
            steps_built[sample] = build_step(cfg, sample)
        return steps_built[sample]

    def build() -> ca.Function:
        return loop_mx("closed_loop_run", step(), coefficients(), steps, keep)

    def source() -> str:
        if cfg.control_mode is ControlMode.SAMPLED and cfg.control_period_steps > 1:
            # between two samples the loop takes the step that skips the control law
            hold = (step(sample=False), Layout.of(cfg).phase.start)
            return loop_source("closed_loop_run", step(True), coefficients(), steps, keep, hold)
        return loop_source("closed_loop_run", step(), coefficients(), steps, keep)

    if compiled:
        # A config of flightctl's own classes is keyed by its repr; one with a user's
        # controller (or aero) also by the hash of its step's graph (compile_cached).
        run, info = compile_cached(
            "closed_loop_run",
            f"{cfg!r}|steps={steps}|keep={keep}",
            build,
            source=source,
            code_of=cfg,
            graph=step,
        )
    else:
        run, info = build(), CompileInfo("vm", False)
    _RUNS[key] = (run, info)
    return run, info


def execute(cfg: ClosedLoopConfig, setup: RunSetup, compiled: bool = True) -> tuple:
    """Raw (Z, OUT) arrays of one run and its wall time [s].

    A run longer than ``BLOCK_STEPS`` is flown block by block with the one compiled function of
    ``BLOCK_STEPS`` steps, each block starting from the last state of the one before (the last
    block padded with its last command; the padding's samples are dropped)."""
    samples, outs, wall = _execute(cfg, setup, compiled)
    n = setup.steps
    return samples[1 : n + 1].T, outs[:n].T, wall


def _execute(cfg: ClosedLoopConfig, setup: RunSetup, compiled: bool = True) -> tuple:
    """``execute``'s run as (samples, outputs, wall time): the states of samples 0..n as rows
    (row 0 is ``setup.z0``) and the outputs of steps 0..n-1 as rows, each array with at least
    one row more than it holds (``to_trajectory``'s held last sample is written there)."""
    n = setup.steps
    block = n if n <= BLOCK_STEPS else BLOCK_STEPS
    run, _ = run_function(cfg, block, compiled)
    z0 = np.ascontiguousarray(setup.z0, dtype=float)
    params = np.ascontiguousarray(setup.params.vector())
    if params.size != run.size1_in(2):
        raise ValueError(
            f"the run takes {run.size1_in(2)} parameters, the setup has {params.size}: "
            "were the setup and the config made for different controllers?"
        )
    inputs = setup.step_inputs()
    if cfg.surface_residual:  # no residual: the controller alone
        inputs = np.vstack([inputs, np.zeros((cfg.n_step_inputs - inputs.shape[0], n))])
    if inputs.shape != (cfg.n_step_inputs, n):
        raise ValueError(
            f"the run takes {cfg.n_step_inputs} inputs per step for {n} steps, the setup has "
            f"{inputs.shape[0]} x {inputs.shape[1]}: were the setup and the config made with "
            "different sensors, gusts or failures?"
        )
    if z0.size != run.size1_in(0):
        raise ValueError(
            f"the run's state has {run.size1_in(0)} entries, the setup's has {z0.size}: "
            "were the setup and the config made for different controllers?"
        )
    n_blocks = -(-n // block)
    padded = n_blocks * block
    # CasADi is column-major: a C-order (steps, k) array is a k x steps matrix, so the
    # buffers below need no copies (a DM round trip costs ~1 ms per 26,000 numbers).
    cmds = np.empty((padded, inputs.shape[0]))
    cmds[:n] = inputs.T
    cmds[n:] = inputs[:, -1]
    # one buffer of rows for the states of every sample, the initial one first: the trajectory
    # is views of it (copying the adaptive law's state, ten times the plant's, cost 3 ms a run)
    samples = np.empty((padded + 1, run.size1_out(0)))
    samples[0] = z0[: samples.shape[1]]
    zs = samples[1:]
    outs = np.empty((padded + 1, run.size1_out(1)))
    buf, evaluate = run.buffer()
    buf.set_arg(2, memoryview(params))
    t0 = time.perf_counter()
    start = z0
    for k in range(n_blocks):
        rows = slice(k * block, (k + 1) * block)
        buf.set_arg(0, memoryview(start))
        buf.set_arg(1, memoryview(cmds[rows]))
        buf.set_res(0, memoryview(zs[rows]))
        buf.set_res(1, memoryview(outs[rows]))
        evaluate()
        start = np.ascontiguousarray(zs[(k + 1) * block - 1])
        if not np.all(np.isfinite(start)):
            break  # diverged: the rest would be NaN; to_trajectory cuts at the failure
    wall = time.perf_counter() - t0
    if k + 1 < n_blocks:
        zs[(k + 1) * block :] = np.nan
        outs[(k + 1) * block :] = np.nan
    return samples, outs, wall


def to_trajectory(
    cfg: ClosedLoopConfig, setup: RunSetup, zs: np.ndarray, outs: np.ndarray, cut: bool = True
) -> Trajectory:
    """Wrap raw arrays, find the first sample where the run stops meaning anything (``cut``
    False: keep every sample after it too, for a requirement judged over the whole run, such as
    a minimum altitude below the ground; ``diverged`` and ``reason`` still say what happened)."""
    n = setup.steps
    if setup.commands.shape != (N_CHANNELS, n):
        raise ValueError(
            f"the setup's commands are {setup.commands.shape[0]} x {setup.commands.shape[1]}, "
            f"expected {N_CHANNELS} x {n} (the sensors' noise rows belong in setup.noise)"
        )
    samples = np.empty((n + 1, zs.shape[0]))
    samples[0] = np.asarray(setup.z0)[: zs.shape[0]]
    samples[1:] = zs.T
    out = np.empty((n + 1, outs.shape[0]))
    out[:n] = outs.T
    return _trajectory(cfg, setup, samples, out, cut)


def _trajectory(
    cfg: ClosedLoopConfig, setup: RunSetup, z_all: np.ndarray, out: np.ndarray, cut: bool = True
) -> Trajectory:
    """``to_trajectory`` of ``_execute``'s rows (the trajectory's arrays are views of them;
    ``out``'s row n is overwritten with the held last command)."""
    lay = Layout.of(cfg)
    n = setup.steps
    z_all = z_all[: n + 1]  # (n+1, nz)
    out = out[: n + 1]  # (n+1, nout): output k belongs to sample k
    out[n] = out[n - 1]  # the last sample repeats the last command (held)
    o = {name: out[:, i] for i, name in enumerate(cfg.output_names())}
    raw = None
    states = z_all[:, lay.plant]
    if cfg.plant is not PlantKind.FLAT:
        raw = states
        # the 13-state vector as the controller saw it (with the throttle held then: the one
        # applied over the step before; a run that keeps only the plant rows has the outputs')
        k = lay.throttle_held.start
        if z_all.shape[1] > k:
            thr = z_all[:, k]
        else:
            # (the throttle held at t = 0 is the trim's: ``initial_state``)
            thr0 = setup.z0[k] if setup.z0.size > k else setup.params.throttle_trim
            thr = np.concatenate([[thr0], o["throttle"][:-1]])
        meas = measured_function(cfg).map(len(raw))
        wind = wind_vector(cfg, setup.params.wind).reshape(-1, 1)
        states = np.asarray(meas(raw.T, thr.reshape(1, -1), wind), dtype=float).T
    filt = z_all[:, lay.filter].reshape(n + 1, 3, 3, order="F")  # [k, derivative, channel]
    if cfg.failures is not None:  # where the plant's surfaces are (stuck, floating)
        surfaces = np.column_stack([o[n] for n in SURFACE_OUTPUTS])
        if cfg.actuators is not None:  # the last sample (no step after it): the actuators'
            surfaces[n] = z_all[n, lay.actuators]
    elif cfg.actuators is not None:
        surfaces = z_all[:, lay.actuators]
    else:
        surfaces = np.column_stack([o["de_cmd"], o["da_cmd"], o["dr_cmd"]])
    if cfg.guidance is not None:
        # the commands the filter got: the outer loops' output, not the scenario's rows
        given = np.vstack([o["alpha_command"], o["beta_command"], o["phi_command"]])
        cmds = given.T
    else:
        cmds = np.column_stack([setup.commands, setup.commands[:, -1:]]).T
    time_s = np.arange(n + 1) * cfg.dt_s
    bad_k, reason = _first_failure(cfg, states, out, o)
    # A failure at sample 0 (e.g. a NaN control at t = 0) leaves no sample worth keeping.
    stop = n + 1 if bad_k is None or not cut else bad_k

    def keep(a):
        return a[:stop]

    return Trajectory(
        time_s=keep(time_s),
        states=keep(states),
        commands=keep(cmds),
        references=keep(filt[:, 0, :]),
        reference_rates=keep(filt[:, 1, :]),
        deflections=keep(np.column_stack([o["de_cmd"], o["da_cmd"], o["dr_cmd"]])),
        surfaces=keep(surfaces),
        throttle=keep(o["throttle"]),
        diagnostics={n: keep(o[n]) for n in cfg.controller.diagnostic_names},
        controller_state=(
            keep(z_all[:, lay.controller]) if z_all.shape[1] >= lay.controller.stop else None
        ),
        det_g1=keep(o["det_g1"]),
        g2_ratio=keep(o["g2_ratio"]),
        x1_dot=keep(np.column_stack([o["alpha_dot"], o["beta_dot"], o["phi_dot"]])),
        air_velocity_ned=(
            keep(np.column_stack([o[n] for n in AIR_OUTPUTS[:3]])) if cfg.air_moving else None
        ),
        air_data=keep(np.column_stack([o[n] for n in AIR_OUTPUTS[3:]])) if cfg.air_moving else None,
        air_motion=(
            keep(np.column_stack([o[n] for n in FLOWN_AIR_OUTPUTS])) if cfg.air_moving else None
        ),
        surface_loss=(
            keep(np.column_stack([o[n] for n in LOSS_OUTPUTS]))
            if cfg.failures is not None
            else None
        ),
        controller=cfg.controller.name,
        raw_states=None if raw is None else keep(raw),
        plant=cfg.plant.value,
        diverged=bad_k is not None,
        diverged_at_s=None if bad_k is None else float(time_s[bad_k]),
        reason=reason,
        meta={**setup.meta, **_guided(cfg)},
    )


def _guided(cfg: ClosedLoopConfig) -> dict:
    """``guided_channels``: the channels whose commands the outer loops set (they vary at every
    step, so they have no command steps)."""
    g = cfg.guidance
    if g is None:
        return {}
    return {
        "guided_channels": [
            c for c, owned in (("alpha", g.vertical), ("phi", g.lateral)) if owned is not None
        ]
    }


def _first_failure(cfg: ClosedLoopConfig, states, out, o) -> tuple[int | None, str]:
    a_lo, a_hi = cfg.plant_aero.alpha_range_rad
    b_lo, b_hi = cfg.plant_aero.beta_range_rad
    m = ENVELOPE_MARGIN_RAD
    checks = [
        (
            ~np.all(np.isfinite(states), axis=1) | ~np.all(np.isfinite(out), axis=1),
            lambda k: "NaN or Inf in the state or the control",
        ),
        (
            (states[:, X.ALPHA] < a_lo - m) | (states[:, X.ALPHA] > a_hi + m),
            lambda k: (
                f"alpha = {states[k, X.ALPHA] * DEG:.1f} deg left the {cfg.plant_aero.name} "
                f"envelope ({a_lo * DEG:.0f} to {a_hi * DEG:.0f} deg)"
            ),
        ),
        (
            (states[:, X.BETA] < b_lo - m) | (states[:, X.BETA] > b_hi + m),
            lambda k: (
                f"beta = {states[k, X.BETA] * DEG:.1f} deg left the {cfg.plant_aero.name} "
                f"envelope ({b_lo * DEG:.0f} to {b_hi * DEG:.0f} deg)"
            ),
        ),
        (
            states[:, X.VT] < MIN_SPEED_FPS,
            lambda k: f"airspeed fell to {states[k, X.VT]:.0f} ft/s (< {MIN_SPEED_FPS:.0f})",
        ),
        (
            np.abs(states[:, X.THETA]) > MAX_ABS_THETA_RAD,
            lambda k: (
                f"pitch angle {states[k, X.THETA] * DEG:.1f} deg near +-90 deg (Assumption 4)"
            ),
        ),
        (states[:, X.ALT] < 0.0, lambda k: "altitude below zero"),
        (
            np.abs(o["det_g1"]) < MIN_ABS_DET_G1,
            lambda k: f"g1 near-singular (det g1 = {o['det_g1'][k]:.2e}, Lemma 1)",
        ),
        (
            o["g2_ratio"] < MIN_G2_RATIO,
            lambda k: f"g2 near-singular (ratio {o['g2_ratio'][k]:.2e}, Assumption 6)",
        ),
    ]
    first, why = None, ""
    for mask, msg in checks:
        idx = np.flatnonzero(mask)
        if idx.size and (first is None or idx[0] < first):
            first, why = int(idx[0]), msg(int(idx[0]))
    if first is not None:
        why = f"diverged at t = {first * cfg.dt_s:.3f} s: {why}"
    return first, why


def simulate(
    cfg: ClosedLoopConfig | None = None,
    scenario: Scenario | None = None,
    modeling_error: ModelingError | None = None,
    duration_s: float | None = None,
    compiled: bool = True,
    max_memory_gb: float | None = None,
    noise_seed: int = 0,
    turbulence_seed: int = 0,
) -> Trajectory:
    """Fly ``scenario`` (default: the paper's) with ``cfg`` (its controller and gains; None:
    the scenario's own loop if it has one, else the default loop) and the controller's moment
    model in error by ``modeling_error`` (None: exact); a ``Trajectory``.
    The scenario's own wind, turbulence, gusts and failures fly where ``cfg`` has none
    (``with_scenario_environment``); ``noise_seed`` and ``turbulence_seed`` draw the sensors'
    noise and the turbulence.

    A run whose memory estimate exceeds the available memory (or ``max_memory_gb``) is refused
    before anything is built (``check_memory``)."""
    scenario = scenario or paper_scenario()
    if cfg is None:
        cfg = loop_config(scenario.loop) if scenario.loop is not None else ClosedLoopConfig()
    cfg = for_scenario(with_scenario_environment(cfg, scenario), scenario)
    setup = setup_run(cfg, scenario, modeling_error, duration_s, noise_seed, turbulence_seed)
    check_memory(cfg, setup.steps, 1, max_memory_gb)
    samples, outs, wall = _execute(cfg, setup, compiled)
    return replace(_trajectory(cfg, setup, samples, outs), wall_time_s=wall)
