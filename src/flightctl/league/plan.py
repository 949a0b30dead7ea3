"""Planning a league: a fresh trim and a campaign plan per cell, and the chunks.

A cell is one scenario at one point of the flight-condition grid, with one failure case
(``LeagueSpec.failures``; "nominal" in a league without the axis). ``prepare(spec)`` builds each
cell's campaign ``Plan`` (``flightctl.campaigns.plan.Plan``): the scenario with the condition's
airspeed and altitude, every controller's nominal run trimmed there (``setup_run``; at a c.g.
other than the nominal the truth is trimmed at that c.g.), the nominal truth of the cell (its
c.g.) and the cell's chunks, so that ``flightctl.campaigns.batch.compute_chunk`` flies a cell's
chunk exactly as it flies a campaign's. Every cell shares the spec's closed loops, so the
[sensors] structure is every cell's, and the template campaign spec draws a sample's sensor
levels and noise seed from the league's seed and the sample's index alone: the same in every
cell (common random numbers, like the model errors). A cell that cannot be flown (the condition
does not trim, the commands leave the aerodynamic model's envelope there, or the sampled command
scales would) is kept as a failed cell with the reason; it has no chunks. So is a cell whose
task no aircraft could fly (``flightctl.sim.feasibility.check_task`` on its nominal commands,
against the league's envelope): an "infeasible task", with the reason, counted against no
controller. A scenario that flies outer loops (``Scenario.loops``) is flown by every entry
with those loops (the same guidance and gains for every controller). In a robustness case
(``flightctl.league.cases``) a cell's campaign spec is the template with the case's fixed ghat2
factors and actuator time constant, its loops have the case's sensor delay, and its nominal runs
the case's force-model errors, which every sample's parameters keep.

A cell's plan has its own campaign spec (``LeagueSpec.case_template``: the case's failures, and
the scenario's wind, turbulence and gusts where the spec has none). Its closed loops are the
league's: compiled once per controller for the union of every cell's structure (``_union``: the
wind's shear, gusts if any cell has some, every failure of every case), each cell flying its own
numbers on it with the rest idle (``flightctl.sim.environment.laid_out``: still air, zero gusts,
failures that never happen, which changes no number of a run, bit for bit). Only cases that
fail one surface in different ways (or winds of different shears) compile per cell.

The chunks of the league are numbered across the cells (scenario-major, then failure case, then
condition):
chunk k holds samples ``chunks[k]`` of cell ``chunk_cells[k]``. ``LeaguePlan`` has the
attributes ``flightctl.campaigns.chunks`` reads of a plan (``chunks``, ``configs``,
``fingerprint``), so the chunk files, their checksums, the resume and ``metrics.parquet`` are
the campaign's own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightctl.campaigns.environment_spec import (
    TURBULENCE_SEED_COLUMN,
    effective,
    structure_environment,
)
from flightctl.campaigns.plan import Plan, check_command_envelope
from flightctl.league.spec import NO_FAILURE, Condition, LeagueSpec
from flightctl.metrics.envelope import AEROBENCH
from flightctl.model.state import X
from flightctl.model.turbulence import Turbulence
from flightctl.model.wind import Wind
from flightctl.sim.closed_loop import (
    PLANT_PARAM_NAMES,
    ClosedLoopConfig,
    nominal_plant_params,
)
from flightctl.sim.environment import Environment, with_environment
from flightctl.sim.faults import Failures
from flightctl.sim.feasibility import Feasibility, TaskLimits, check_task
from flightctl.sim.scenario import Scenario
from flightctl.sim.simulate import (
    RunSetup,
    at_cg,
    check_commands,
    for_scenario,
    setup_run,
    trim_point,
)

NOMINAL_XCG = nominal_plant_params()[PLANT_PARAM_NAMES.index("xcg")]
"""the flat-Earth F-16's nominal c.g. (a plant kind's own: ``nominal_xcg``)"""


def nominal_xcg(cfg: ClosedLoopConfig) -> float:
    """The nominal c.g. of a config's truth [fraction of cbar]."""
    return nominal_plant_params(cfg.plant)[PLANT_PARAM_NAMES.index("xcg")]


"""the nominal c.g. (the controllers' model keeps it at every condition)"""


@dataclass(frozen=True)
class Cell:
    """One scenario at one flight condition."""

    index: int
    scenario: str
    """the scenario's name"""
    source: str
    """its entry in ``league.scenarios`` (a library name or a file)"""
    condition: Condition
    plan: Plan | None
    """the cell's campaign plan; None when the cell cannot be flown"""
    failure_case: str = NO_FAILURE
    """the cell's failure case (``LeagueSpec.failures``)"""
    reason: str = ""
    """why the cell cannot be flown ("" when it can)"""
    alpha_trim_deg: float = math.nan
    feasibility: Feasibility | None = None
    """what the cell's task demands of any aircraft (None when it was not judged: the cell
    could not be laid out)"""

    @property
    def ok(self) -> bool:
        return self.plan is not None

    @property
    def label(self) -> str:
        """the scenario, with the failure case when it is not the nominal one"""
        if self.failure_case == NO_FAILURE:
            return self.scenario
        return f"{self.scenario} [{self.failure_case}]"

    @property
    def infeasible(self) -> bool:
        """no aircraft could fly the cell's task (``flightctl.sim.feasibility``)"""
        return self.feasibility is not None and not self.feasibility.feasible


@dataclass(frozen=True)
class LeaguePlan:
    """Everything a process needs to compute any chunk of a league."""

    spec: LeagueSpec
    cells: tuple[Cell, ...]
    configs: dict[str, ClosedLoopConfig]
    """label -> closed loop (one structure each; a robustness case's delay gives its cells'
    plans loops of their own)"""
    fingerprint: str
    chunks: tuple[tuple[int, int], ...]
    """[start, stop) sample range of each chunk"""
    chunk_cells: tuple[int, ...]
    """the cell of each chunk"""
    chunk_local: tuple[int, ...]
    """the index of each chunk among its cell's chunks"""
    environment_columns: tuple[str, ...] = ()
    """every cell's environment columns (``flightctl.campaigns.sampling.draw_environment``),
    so that every chunk has them all (NaN where a cell has no such number)"""

    def chunk_samples(self, k: int) -> range:
        start, stop = self.chunks[k]
        return range(start, stop)


def cell_setup(
    cfg: ClosedLoopConfig,
    scen: Scenario,
    condition: Condition,
    duration_s: float | None = None,
    alpha_shift_rad: float | None = None,
) -> RunSetup:
    """The nominal run of ``cfg`` flying ``scen`` at ``condition``: trimmed there (the truth at
    the condition's c.g.). ``alpha_shift_rad`` given: the scenario's alpha commands re-based,
    ``alpha_trim(condition) + (command - alpha_trim(file))`` with ``alpha_shift_rad`` the
    file's trim alpha. ``ValueError`` (one line) when the cell cannot be flown."""
    at = replace(scen, speed_fps=condition.speed_fps, altitude_ft=condition.altitude_ft)
    cfg = for_scenario(cfg, at)
    setup = setup_run(cfg, at, duration_s=duration_s)  # validates; trims the nominal truth
    if condition.xcg != nominal_xcg(cfg):
        setup = at_cg(cfg, at, setup, condition.xcg)
    if alpha_shift_rad is not None:
        alpha = float(setup.trim_state[X.ALPHA])
        cmds = np.array(at.command_history(cfg.dt_s, setup.steps, alpha_shift_rad), copy=True)
        cmds[0] += alpha - alpha_shift_rad
        setup = replace(setup, commands=cmds)
    check_commands(cfg, setup.commands)
    return setup


def file_trim_alpha(cfg: ClosedLoopConfig, scen: Scenario) -> float:
    """The trim alpha [rad] of the nominal truth at the scenario file's own condition."""
    try:  # the nominal c.g.: the disk-cached trim every nominal run uses
        res = trim_point(cfg, scen.speed_fps, scen.altitude_ft)
    except ValueError:
        raise ValueError(
            f"scenario {scen.name} does not trim at its own condition ({scen.speed_fps:g} ft/s, "
            f"{scen.altitude_ft:g} ft): its alpha commands cannot be taken relative to the trim"
        ) from None
    return float(res.state[X.ALPHA])


def _cell_plan(spec: LeagueSpec, template, configs, scen: Scenario, cond: Condition,
               fingerprint: str, shift) -> Plan:  # fmt: skip
    case = spec.case(cond.case)
    template = case.template(template)  # the failure case's, with the robustness case's
    configs = {c: for_scenario(cfg, scen) for c, cfg in configs.items()}
    setups = {}
    for c, cfg in configs.items():
        setup = cell_setup(cfg, scen, cond, spec.duration_s, shift)
        setups[c] = replace(setup, params=replace(setup.params, force_factors=case.force_factors))
    first = next(iter(configs))
    check_command_envelope(template, configs[first], setups[first])
    nominal = list(nominal_plant_params(configs[first].plant))
    nominal[PLANT_PARAM_NAMES.index("xcg")] = cond.xcg
    n, m = spec.samples, spec.chunk_runs
    return Plan(
        spec=template,
        scenario=replace(scen, speed_fps=cond.speed_fps, altitude_ft=cond.altitude_ft),
        configs=configs,
        setups=setups,
        nominal_plant=tuple(nominal),
        fingerprint=fingerprint,
        chunks=tuple((s, min(s + m, n)) for s in range(0, n, m)),
    )


def _templates(spec: LeagueSpec) -> dict:
    """(scenario entry, failure case) -> the cells' campaign spec."""
    out = {}
    for source in spec.scenarios:
        scen = spec.scenario(source)
        for failure in spec.failures:
            t = spec.case_template(failure)
            out[source, failure] = replace(
                t, environment=effective(t.environment, scen.environment)
            )
    return out


def _union(templates) -> Environment | None:
    """One environment structure for every template (None when two cannot share one)."""
    envs = [structure_environment(t.environment) for t in templates]
    shears = {e.wind.shear for e in envs if e.wind is not None}
    if len(shears) > 1:
        return None
    try:
        failures = Failures.union(e.failures for e in envs)
    except ValueError:
        return None
    gusting = any(e.turbulence is not None or e.gusts for e in envs)
    return Environment(
        wind=Wind(shear=next(iter(shears))) if shears else None,
        turbulence=Turbulence() if gusting else None,
        failures=failures,
    )


def task_limits(spec: LeagueSpec) -> TaskLimits:
    """The envelope a league's tasks are judged against: the one its runs are checked
    against (``flightctl.metrics.envelope.AEROBENCH``)."""
    env = AEROBENCH
    return TaskLimits(
        nz_min_g=env.nz_min_g,
        nz_max_g=env.nz_max_g,
        alpha_min_deg=env.alpha_min_deg,
        alpha_max_deg=env.alpha_max_deg,
        speed_min_fps=env.speed_min_fps,
        min_altitude_ft=env.min_altitude_ft,
    )


def cell_feasibility(spec: LeagueSpec, plan: Plan, cond: Condition) -> Feasibility:
    """``check_task`` of a laid-out cell: its scenario at its condition, with the nominal
    commands every entry flies (the first entry's loop, with the fixed numbers of [gains]: the
    task does not depend on the controller, but on the filter's and the outer loops' gains)."""
    first = next(iter(plan.configs))
    cfg = plan.configs[first]
    fixed = {n: d.value for n, d in spec.template.gains if not d.varies()}
    fixed = {n: v for n, v in fixed.items() if n in cfg.gain_names()}
    return check_task(
        cfg.with_gains(fixed) if fixed else cfg,
        plan.scenario,
        cond,
        task_limits(spec),
        commands=plan.setups[first].commands,
    )


def prepare(spec: LeagueSpec, fingerprint: str | None = None) -> LeaguePlan:
    """Trim every cell, lay out its nominal runs and number the chunks (see the module
    docstring); cells that cannot be flown are kept with the reason."""
    fingerprint = fingerprint or spec.fingerprint()
    templates = _templates(spec)
    union = _union(templates.values())
    configs = spec.configs()
    if union is not None:
        configs = {label: with_environment(cfg, union) for label, cfg in configs.items()}
    # the loops of each robustness case on the union's structure: the league's own, but for a
    # case that changes the sensors' delay (a structure: loops of its own)
    by_case = {}
    for case in spec.cases:
        if union is None:
            by_case[case.label] = None
        elif case.delay_steps is None:
            by_case[case.label] = configs
        else:
            by_case[case.label] = {
                label: with_environment(cfg, union) for label, cfg in spec.configs(case).items()
            }
    first_cfg = next(iter(configs.values()))
    cells, chunks, chunk_cells, chunk_local = [], [], [], []
    judged: dict = {}
    for source in spec.scenarios:
        scen = spec.scenario(source)
        shift = file_trim_alpha(first_cfg, scen) if source in spec.alpha_relative_to_trim else None
        for failure in spec.failures:
            template = templates[source, failure]
            for cond in spec.conditions():
                index = len(cells)
                cell_configs = by_case[cond.case]
                if cell_configs is None:
                    cell_configs = spec.configs(spec.case(cond.case), template)
                try:
                    plan = _cell_plan(spec, template, cell_configs, scen, cond, fingerprint, shift)
                except ValueError as exc:  # includes ParameterError (sampled command scales)
                    cells.append(Cell(index, scen.name, source, cond, None, failure, str(exc)))
                    continue
                alpha = next(iter(plan.setups.values())).meta.get("alpha_trim_deg", math.nan)
                # the task is the same in every failure and robustness case: judged once
                key = (source, cond.speed_fps, cond.altitude_ft, cond.xcg)
                if key not in judged:
                    judged[key] = cell_feasibility(spec, plan, cond)
                feas = judged[key]
                if not feas.feasible:
                    reason = f"infeasible task: {feas.reason}"
                    cells.append(
                        Cell(index, scen.name, source, cond, None, failure, reason, alpha, feas)
                    )
                    continue
                cells.append(
                    Cell(index, scen.name, source, cond, plan, failure, "", float(alpha), feas)
                )
                for j, rng in enumerate(plan.chunks):
                    chunks.append(rng)
                    chunk_cells.append(index)
                    chunk_local.append(j)
    env_columns: dict[str, None] = {}
    for cell in cells:
        if cell.ok:
            env = cell.plan.spec.environment
            env_columns.update(dict.fromkeys(name for name, _ in env.quantities()))
            if env.turbulence is not None:
                env_columns[TURBULENCE_SEED_COLUMN] = None
    return LeaguePlan(
        environment_columns=tuple(env_columns),
        spec=spec,
        cells=tuple(cells),
        configs=configs,
        fingerprint=fingerprint,
        chunks=tuple(chunks),
        chunk_cells=tuple(chunk_cells),
        chunk_local=tuple(chunk_local),
    )


__all__ = [
    "NOMINAL_XCG",
    "Cell",
    "LeaguePlan",
    "cell_feasibility",
    "cell_setup",
    "file_trim_alpha",
    "nominal_xcg",
    "prepare",
    "task_limits",
]
