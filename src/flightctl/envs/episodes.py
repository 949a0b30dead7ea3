"""Where an environment's episodes come from: domain randomisation over a campaign or league.

An ``EpisodeSource`` gives the loop of a base controller and, at every reset, an episode: the
initial closed-loop state, the commands and the sensors' noise of every plant step, and the
run's parameters (modeling error, truth, actuators, gains, sensor levels). Three sources:

* ``FixedSource``: one scenario, one modeling error (``simulate``'s run, every time);
* ``CampaignSource``: a campaign spec; each episode is sample i of the campaign, the samples'
  numbers exactly as the campaign draws them (``flightctl.campaigns.sampling.draw``) and the
  run's inputs as it flies them (``flightctl.campaigns.batch.run_inputs``);
* ``LeagueSource``: a league spec; each episode is a cell (scenario x flight condition, from a
  fresh trim there) and a sample of the league's uncertainty, as the league flies it.

The episode's sample index (and cell) are drawn from the environment's generator
(``gymnasium.Env.np_random``) in ``samples`` = [start, stop): training on indices the league
does not fly (the default starts at ``TRAINING_START``) keeps the league's samples held out.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from flightctl.campaigns.batch import run_inputs
from flightctl.campaigns.plan import (
    Plan,
    cell_setup,
    check_command_envelope,
    file_trim_alpha,
    loop_config,
)
from flightctl.campaigns.sampling import draw, sample_noise
from flightctl.campaigns.spec import CampaignSpec
from flightctl.campaigns.spec import load_spec as load_campaign
from flightctl.control.registry import make
from flightctl.io import read_toml
from flightctl.league.spec import LeagueSpec
from flightctl.league.spec import load_spec as load_league
from flightctl.sim.closed_loop import (
    PLANT_PARAM_NAMES,
    ClosedLoopConfig,
    RunParams,
    nominal_plant_params,
)
from flightctl.sim.scenario import Scenario, paper_scenario
from flightctl.sim.scenario import scenario as load_scenario
from flightctl.sim.simulate import setup_run
from flightctl.uncertainty.modeling_error import ModelingError

TRAINING_START = 1_000_000
"""first sample index of a training environment's default range: a league or campaign of
fewer samples (they fly 0, 1, ...) never flies the samples a policy was trained on"""
MAX_SAMPLE = 2**31 - 1
"""the sample indices are below this"""


@dataclass(frozen=True)
class Episode:
    """The numbers of one episode (a run of the loop)."""

    z0: np.ndarray
    """initial closed-loop state"""
    commands: np.ndarray
    """(steps, 3) alpha, beta, phi commands [rad] of every plant step"""
    noise: np.ndarray | None
    """(steps, N_MEASURED) the sensors' standard normals (loops with sensors), else None"""
    params: RunParams
    steps: int
    """plant steps of the episode"""
    trim_state: np.ndarray
    """the trimmed plant state the episode starts from (before its initial offsets)"""
    meta: dict = field(default_factory=dict)
    """what was drawn: scenario, condition, sample index, cell"""


class EpisodeSource(ABC):
    """Episodes of one loop: ``bind(loop)`` once, then ``episodes(picks)``."""

    max_steps: int = 0
    """the longest episode [plant steps] (known after ``bind``)"""

    @abstractmethod
    def loop(self, controller: str) -> ClosedLoopConfig:
        """The closed loop of ``controller`` (a registered name, or an entry's label) with the
        source's plant options."""

    @abstractmethod
    def bind(self, loop: ClosedLoopConfig) -> None:
        """Lay out the nominal runs of ``loop`` (trims; refused in one line when they fail)."""

    @abstractmethod
    def pick(self, rng: np.random.Generator) -> tuple:
        """What an episode is (cell, sample), drawn from ``rng``."""

    @abstractmethod
    def episodes(self, picks) -> list[Episode]:
        """The episodes of ``picks`` (each from ``pick``), in order."""

    def describe(self) -> str:
        return type(self).__name__


class FixedSource(EpisodeSource):
    """The same run every episode: ``scenario`` (default the paper's) with ``modeling_error``
    (None: exact), as ``simulate`` flies it."""

    def __init__(
        self,
        scenario: Scenario | str | None = None,
        modeling_error: ModelingError | None = None,
        duration_s: float | None = None,
        noise_seed: int = 0,
        loop: ClosedLoopConfig | None = None,
    ):
        if isinstance(scenario, str):
            scenario = load_scenario(scenario)
        self.scenario = scenario or paper_scenario()
        self.modeling_error = modeling_error
        self.duration_s = duration_s
        self.noise_seed = int(noise_seed)
        self.base_loop = loop or ClosedLoopConfig()
        self._episode: Episode | None = None

    def loop(self, controller: str) -> ClosedLoopConfig:
        return replace(self.base_loop, controller=make(controller))

    def bind(self, loop: ClosedLoopConfig) -> None:
        setup = setup_run(loop, self.scenario, self.modeling_error, self.duration_s,
                          self.noise_seed)  # fmt: skip
        self.max_steps = setup.steps
        self._episode = Episode(
            z0=setup.z0,
            commands=np.ascontiguousarray(setup.commands.T),
            noise=None if setup.noise is None else np.ascontiguousarray(setup.noise.T),
            params=setup.params,
            steps=setup.steps,
            trim_state=setup.trim_state,
            meta={"scenario": self.scenario.name, "sample": -1},
        )

    def pick(self, rng: np.random.Generator) -> tuple:
        return ()

    def episodes(self, picks) -> list[Episode]:
        return [self._episode for _ in picks]

    def describe(self) -> str:
        err = "exact model" if self.modeling_error is None else "a modeling error"
        return f"scenario {self.scenario.name}, {err}"


def _check_range(samples) -> tuple[int, int]:
    lo, hi = (int(s) for s in samples)
    if not 0 <= lo < hi <= MAX_SAMPLE:
        raise ValueError(f"samples = {samples!r} must be [start, stop) with 0 <= start < stop")
    return lo, hi


def _episodes_of(plan: Plan, label: str, samples: list[int], meta: dict) -> list[Episode]:
    """The runs of ``samples`` of a campaign plan's loop ``label``, as the campaign flies them."""
    cols = draw(plan.spec, samples, plan.nominal_plant)
    cfg, base = plan.configs[label], plan.setups[label]
    noise = sample_noise(cols, base.steps) if cfg.sensors is not None else None
    *_, per = run_inputs(plan, label, cols, noise)
    out = []
    for i, (z0, cmds, params) in enumerate(per):
        out.append(
            Episode(
                z0=z0,
                commands=np.ascontiguousarray(cmds.T),
                noise=None if noise is None else np.ascontiguousarray(noise[i].T),
                params=params,
                steps=base.steps,
                trim_state=base.trim_state,
                meta={**meta, "sample": int(samples[i])},
            )
        )
    return out


class CampaignSource(EpisodeSource):
    """Samples of a campaign spec (a ``CampaignSpec`` or its TOML file): its scenario, plant
    options, uncertainty, [gains] and [sensors]."""

    def __init__(self, spec: CampaignSpec | str | Path, samples=(TRAINING_START, MAX_SAMPLE)):
        self.spec = spec if isinstance(spec, CampaignSpec) else load_campaign(spec)
        self.samples = _check_range(samples)
        self._plan: Plan | None = None
        self._label = ""

    def loop(self, controller: str) -> ClosedLoopConfig:
        return loop_config(self.spec, controller)

    def bind(self, loop: ClosedLoopConfig) -> None:
        scen = load_scenario(self.spec.scenario_source)
        setup = setup_run(loop, scen, duration_s=self.spec.duration_s)
        check_command_envelope(self.spec, loop, setup)
        self._label = loop.controller.name
        self._plan = Plan(
            spec=self.spec,
            scenario=scen,
            configs={self._label: loop},
            setups={self._label: setup},
            nominal_plant=nominal_plant_params(),
            fingerprint="",
        )
        self.max_steps = setup.steps

    def pick(self, rng: np.random.Generator) -> tuple:
        return (int(rng.integers(*self.samples)),)

    def episodes(self, picks) -> list[Episode]:
        samples = [p[0] for p in picks]
        meta = {"scenario": self._plan.scenario.name}
        return _episodes_of(self._plan, self._label, samples, meta) if samples else []

    def describe(self) -> str:
        return f"campaign {self.spec.name!r} (scenario {self.spec.scenario_source})"


class LeagueSource(EpisodeSource):
    """Cells and samples of a league spec (a ``LeagueSpec`` or its TOML file): each episode a
    scenario at a flight condition of the grid (drawn uniformly among the cells that can be
    flown) under a sample of the league's uncertainty."""

    def __init__(self, spec: LeagueSpec | str | Path, samples=(TRAINING_START, MAX_SAMPLE)):
        self.spec = spec if isinstance(spec, LeagueSpec) else load_league(spec)
        self.samples = _check_range(samples)
        self.cells: list[tuple[dict, Plan]] = []
        self._label = ""

    def loop(self, controller: str) -> ClosedLoopConfig:
        configs = self.spec.configs()
        if controller in configs:
            return configs[controller]
        return loop_config(self.spec.template, controller)

    def bind(self, loop: ClosedLoopConfig) -> None:
        spec = self.spec
        self._label = loop.controller.name
        self.cells, reasons = [], []
        for source in spec.scenarios:
            scen = spec.scenario(source)
            shift = file_trim_alpha(loop, scen) if source in spec.alpha_relative_to_trim else None
            for cond in spec.conditions():
                try:
                    setup = cell_setup(loop, scen, cond, spec.duration_s, shift)
                    check_command_envelope(spec.template, loop, setup)
                except ValueError as exc:
                    reasons.append(f"{scen.name} at {cond.label}: {exc}")
                    continue
                nominal = list(nominal_plant_params())
                nominal[PLANT_PARAM_NAMES.index("xcg")] = cond.xcg
                plan = Plan(
                    spec=spec.template,
                    scenario=replace(scen, speed_fps=cond.speed_fps, altitude_ft=cond.altitude_ft),
                    configs={self._label: loop},
                    setups={self._label: setup},
                    nominal_plant=tuple(nominal),
                    fingerprint="",
                )
                meta = {"scenario": scen.name, "condition": cond.key, "cell": len(self.cells)}
                self.cells.append((meta, plan))
        if not self.cells:
            raise ValueError(f"no cell of league {spec.name!r} can be flown: {reasons[0]}")
        self.max_steps = max(p.setups[self._label].steps for _, p in self.cells)

    def pick(self, rng: np.random.Generator) -> tuple:
        return int(rng.integers(len(self.cells))), int(rng.integers(*self.samples))

    def episodes(self, picks) -> list[Episode]:
        out: list[Episode | None] = [None] * len(picks)
        for c in sorted({p[0] for p in picks}):
            where = [i for i, p in enumerate(picks) if p[0] == c]
            meta, plan = self.cells[c]
            eps = _episodes_of(plan, self._label, [picks[i][1] for i in where], meta)
            for i, e in zip(where, eps, strict=True):
                out[i] = e
        return out

    def describe(self) -> str:
        return f"league {self.spec.name!r} ({len(self.cells)} cells)"


def source_from_file(path: str | Path, samples=(TRAINING_START, MAX_SAMPLE)) -> EpisodeSource:
    """The source of a campaign or league spec file (told apart by its [campaign] or [league]
    table)."""
    doc = read_toml(path, "spec file")
    if "league" in doc:
        return LeagueSource(load_league(path), samples)
    if "campaign" in doc:
        return CampaignSource(load_campaign(path), samples)
    raise ValueError(f"{path}: neither a campaign spec ([campaign]) nor a league spec ([league])")


__all__ = [
    "MAX_SAMPLE",
    "TRAINING_START",
    "CampaignSource",
    "Episode",
    "EpisodeSource",
    "FixedSource",
    "LeagueSource",
    "source_from_file",
]
