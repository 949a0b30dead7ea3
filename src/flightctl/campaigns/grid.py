"""The experiment engine's grid: what campaigns, leagues and tunings fly.

An experiment (``Experiment``) is a grid of

- entries: a label, a registered controller, its structural options and gains (``Entry``);
- scenarios: library names or scenario files;
- flight conditions: airspeed, altitude and the truth's c.g. (``Condition``; none given: each
  scenario at its own condition);
- front points: the aggressiveness s of each entry's bandwidth family
  (``Controller.family_gains``; ``(1,)``: the entries' own gains);
- samples of the uncertainty: sample i is the same draw in every cell, for every entry and at
  every point (``flightctl.campaigns.sampling``: from the seed and the index alone), so that
  every comparison is paired.

A campaign is the one-cell grid (``campaign_experiment``: its scenario at its own condition, its
controllers at their own gains, with the Lyapunov monitors); a league the full grid
(``flightctl.league.spec.LeagueSpec.experiment``); a tuning draws its samples from a cell of one
(``flightctl.tuning.samples``). ``prepare`` lays out every cell (``flightctl.campaigns.plan``:
trims, nominal runs, chunks) and numbers the chunks across the cells, scenario-major, then
condition: chunk k holds samples ``chunks[k]`` of cell ``chunk_cells[k]``. ``grid_chunk`` flies
one (``flightctl.campaigns.batch.compute_chunk`` on the cell's plan, then the cell's columns),
and ``flightctl.campaigns.runner.run_experiment`` the whole grid into one folder, with one
manifest, one lock, one chunk format and one results table for every kind.

A cell's ``status``: "flown"; "not flown" (the condition does not trim, the commands leave the
aerodynamic model's envelope there, or the sampled command scales would: the reason is kept; a
campaign's one cell that cannot be flown is an error instead); or "infeasible task", when the
experiment's ``feasibility`` check (a function of the cell's plan and condition, returning
``(feasible, reason)``) says no aircraft could fly it: reported with the reason, flown by no
one and counted against no controller. Without a check (``feasibility=None``) no cell is
judged infeasible.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from flightctl.campaigns import batch
from flightctl.campaigns.batch import BatchCache
from flightctl.campaigns.plan import (
    OWN_GAINS,
    Condition,
    Plan,
    cell_plan,
    file_trim_alpha,
    loop_config,
)
from flightctl.campaigns.spec import CampaignSpec
from flightctl.control import registry
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario as load_scenario

FLOWN, NOT_FLOWN, INFEASIBLE = "flown", "not flown", "infeasible task"
CELL_STATUSES = (FLOWN, NOT_FLOWN, INFEASIBLE)
"""a cell's ``status``"""
CELL_COLUMNS = ("cell", "scenario", "condition", "speed_fps", "altitude_ft", "condition_xcg")
"""the columns that say which cell a row belongs to"""


@dataclass(frozen=True)
class Entry:
    """One contestant: a label, its registered controller, options and gains."""

    label: str
    type: str
    """the registered controller"""
    options: tuple[tuple[str, object], ...] = ()
    """its structural options"""
    gains: tuple[tuple[str, float], ...] = ()
    """the inline gains (over the file's)"""
    gains_file: str | None = None
    """absolute path of its gain file"""
    file_gains: tuple[tuple[str, float], ...] = ()
    """the gains read from ``gains_file``"""

    def all_gains(self) -> dict[str, float]:
        return {**dict(self.file_gains), **dict(self.gains)}

    def to_dict(self) -> dict:
        out: dict = {}
        if self.type != self.label:
            out["type"] = self.type
        if self.options:
            out["options"] = dict(self.options)
        if self.gains_file:
            out["gains_file"] = self.gains_file
        if self.gains:
            out["gains"] = dict(self.gains)
        return out

    def config(self, template: CampaignSpec) -> ClosedLoopConfig:
        """Its closed loop: the template's plant options, its options and gains."""
        cfg = loop_config(template, registry.make(self.type, **dict(self.options)))
        return cfg.with_gains(self.all_gains()) if self.all_gains() else cfg


@dataclass(frozen=True)
class Experiment:
    """A grid of entries x scenarios x conditions x points x samples (module docstring)."""

    spec: object
    """the spec it was read from (a campaign's or a league's: its ``to_toml``, ``to_dict``,
    ``fingerprint`` and ``build_info`` go into the folder)"""
    template: CampaignSpec
    """what every cell shares: samples (``runs``), seed, chunk_runs, plant, uncertainty,
    [gains], [sensors] and [failure]"""
    entries: tuple[Entry, ...]
    scenarios: tuple[str, ...]
    """library names or absolute paths of scenario files"""
    conditions: tuple[Condition, ...] = ()
    """the flight-condition grid (empty: every scenario at its own condition)"""
    points: tuple[float, ...] = OWN_GAINS
    """the aggressiveness s of every entry's bandwidth family at which each sample is flown"""
    duration_s: float | None = None
    """every scenario cut or stretched to this duration [s] (None: its own)"""
    alpha_relative_to_trim: tuple[str, ...] = ()
    """scenario entries whose numeric alpha commands are re-based on each cell's trim"""
    lyapunov: bool = False
    """record the Lyapunov monitors of every run (they cost more than the flight)"""
    strict: bool = False
    """a cell that cannot be flown is an error (a campaign's one cell), not a cell's reason"""
    feasibility: Callable | None = None
    """``feasibility(plan, condition) -> (feasible, reason)``: the task check (None: none)"""
    cases: tuple = ()
    """a league's robustness cases (``flightctl.league.cases.Case``: ``label``,
    ``template(spec)``, ``force_factors``): a condition's ``case`` names one, whose template
    (fixed ghat2 factors, actuator time constant, sensor delay) and force-model errors its
    cells fly; none: every cell flies the template as it is"""

    @property
    def samples(self) -> int:
        return self.template.runs

    @property
    def controllers(self) -> tuple[str, ...]:
        """the entries' labels, in order"""
        return tuple(e.label for e in self.entries)

    def configs(self) -> dict[str, ClosedLoopConfig]:
        """label -> closed loop (one structure each)"""
        return {e.label: e.config(self.template) for e in self.entries}

    def case(self, label: str):
        """The robustness case named ``label`` (None: no case, the template as it is)."""
        return next((c for c in self.cases if c.label == label), None)

    def fingerprint(self) -> str:
        return self.spec.fingerprint()


def campaign_experiment(spec: CampaignSpec) -> Experiment:
    """A campaign as an experiment: one cell (its scenario at its own condition), its
    controllers at their own gains, the Lyapunov monitors on."""
    return Experiment(
        spec=spec,
        template=spec,
        entries=tuple(Entry(c, c) for c in spec.controllers),
        scenarios=(spec.scenario_source,),
        duration_s=spec.duration_s,
        lyapunov=True,
        strict=True,
    )


@dataclass(frozen=True)
class Cell:
    """One scenario at one flight condition."""

    index: int
    scenario: str
    """the scenario's name"""
    source: str
    """its entry in the experiment's scenarios (a library name or a file)"""
    condition: Condition
    plan: Plan | None
    """the cell's plan; None when the cell is not flown"""
    status: str = FLOWN
    """one of ``CELL_STATUSES``"""
    reason: str = ""
    """why the cell is not flown ("" when it is)"""
    alpha_trim_deg: float = math.nan

    @property
    def ok(self) -> bool:
        return self.status == FLOWN


@dataclass(frozen=True)
class Grid:
    """Everything a process needs to compute any chunk of an experiment."""

    experiment: Experiment
    cells: tuple[Cell, ...]
    configs: dict[str, ClosedLoopConfig]
    """label -> closed loop (one structure each)"""
    fingerprint: str
    chunks: tuple[tuple[int, int], ...]
    """[start, stop) sample range of each chunk"""
    chunk_cells: tuple[int, ...]
    """the cell of each chunk"""
    chunk_local: tuple[int, ...]
    """the index of each chunk among its cell's chunks"""

    @property
    def spec(self):
        """the spec the experiment was read from"""
        return self.experiment.spec

    @property
    def points(self) -> tuple[float, ...]:
        return self.experiment.points

    def chunk_samples(self, k: int) -> range:
        start, stop = self.chunks[k]
        return range(start, stop)

    def chunk_runs(self, k: int) -> int:
        """the runs of chunk ``k``: its samples x entries x points"""
        start, stop = self.chunks[k]
        return (stop - start) * len(self.configs) * len(self.points)


def prepare(experiment: Experiment, fingerprint: str | None = None) -> Grid:
    """Lay out every cell, judge its task and number the chunks (module docstring)."""
    exp = experiment
    fingerprint = fingerprint or exp.fingerprint()
    configs = exp.configs()
    first_cfg = next(iter(configs.values()))
    by_case: dict[str, tuple] = {}

    def flown_as(cond: Condition) -> tuple:
        """(template, configs, force factors) of a cell's robustness case"""
        if cond.case not in by_case:
            case = exp.case(cond.case)
            if case is None:
                by_case[cond.case] = (exp.template, configs, None)
            else:
                template = case.template(exp.template)
                cfgs = {e.label: e.config(template) for e in exp.entries}
                by_case[cond.case] = (template, cfgs, case.force_factors)
        return by_case[cond.case]

    cells, chunks, chunk_cells, chunk_local = [], [], [], []
    for source in exp.scenarios:
        scen = load_scenario(source)
        shift = file_trim_alpha(first_cfg, scen) if source in exp.alpha_relative_to_trim else None
        for cond in exp.conditions or (Condition.of(scen, first_cfg),):
            index = len(cells)
            template, cfgs, forces = flown_as(cond)
            try:
                plan = cell_plan(
                    template, cfgs, scen, cond, fingerprint, exp.duration_s, shift, exp.points,
                    forces,
                )  # fmt: skip
            except ValueError as exc:  # includes ParameterError (sampled command scales)
                if exp.strict:
                    raise
                cells.append(Cell(index, scen.name, source, cond, None, NOT_FLOWN, str(exc)))
                continue
            alpha = float(next(iter(plan.setups.values())).meta.get("alpha_trim_deg", math.nan))
            if exp.feasibility is not None:
                feasible, why = exp.feasibility(plan, cond)
                if not feasible:
                    cells.append(Cell(index, scen.name, source, cond, None, INFEASIBLE, why, alpha))
                    continue
            cells.append(Cell(index, scen.name, source, cond, plan, FLOWN, "", alpha))
            for j, rng in enumerate(plan.chunks):
                chunks.append(rng)
                chunk_cells.append(index)
                chunk_local.append(j)
    return Grid(
        experiment=exp,
        cells=tuple(cells),
        configs=configs,
        fingerprint=fingerprint,
        chunks=tuple(chunks),
        chunk_cells=tuple(chunk_cells),
        chunk_local=tuple(chunk_local),
    )


def grid_chunk(grid: Grid, k: int, workers: int, cache: BatchCache) -> dict:
    """Chunk ``k`` of the grid: its cell's samples flown by every entry at every point
    (``flightctl.campaigns.batch.compute_chunk``), then the cell's columns (``CELL_COLUMNS``)."""
    cell = grid.cells[grid.chunk_cells[k]]
    cols = batch.compute_chunk(
        cell.plan, grid.chunk_local[k], workers, cache, lyapunov=grid.experiment.lyapunov
    )
    n = len(cols["sample"])
    c = cell.condition
    cols.update(
        cell=[cell.index] * n,
        scenario=[cell.scenario] * n,
        condition=[c.key] * n,
        speed_fps=[float(c.speed_fps)] * n,
        altitude_ft=[float(c.altitude_ft)] * n,
        condition_xcg=[float(c.xcg)] * n,
    )
    return cols


def warm(grid: Grid, workers: int, cache: BatchCache) -> float:
    """Build (or load) every batched function the grid needs; the time taken [s]."""
    t0 = time.perf_counter()
    for cell in grid.cells:
        if cell.ok:
            batch.warm(cell.plan, workers, cache)
    return time.perf_counter() - t0


__all__ = [
    "CELL_COLUMNS",
    "CELL_STATUSES",
    "FLOWN",
    "INFEASIBLE",
    "NOT_FLOWN",
    "Cell",
    "Entry",
    "Experiment",
    "Grid",
    "campaign_experiment",
    "grid_chunk",
    "prepare",
    "warm",
]
