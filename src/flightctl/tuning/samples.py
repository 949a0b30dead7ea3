"""Training and validation samples of a tuning: runs drawn from a campaign spec's uncertainty.

Sample ``i`` of seed ``s`` is the campaign's sample ``i`` of seed ``s``
(``flightctl.campaigns.sampling.draw``: the same numbers as ``flightctl campaign run`` and
``flightctl league``), flown in a cell of the experiment engine (``flightctl.campaigns.plan
.cell_plan``: the spec's scenario at its own condition, or at a league's) and turned into the
inputs of one structure's compiled run by ``flightctl.campaigns.batch.run_inputs``. The
training set and the validation set differ by their seed only.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flightctl.campaigns.batch import batch_memory, run_inputs
from flightctl.campaigns.plan import Condition, cell_plan, loop_config
from flightctl.campaigns.sampling import draw, varying_columns
from flightctl.campaigns.spec import CampaignSpec, from_text, load_spec
from flightctl.memory import MemoryEstimate
from flightctl.sim.closed_loop import ClosedLoopConfig, param_slices
from flightctl.sim.scenario import scenario as load_scenario
from flightctl.sim.sensitivity import sensitivity_memory_bytes
from flightctl.sim.simulate import RunSetup
from flightctl.validation import fail

TABLE1_SPEC = """\
# The Table 1 campaign (examples/campaign_table1.toml): each of the 13 moment-coefficient
# errors of random size up to its Table 1 value, a random sign wherever the negative value is
# admissible; the truth nominal; the paper's commands.
[campaign]
name = "table1-random"
runs = 1000
seed = 2001
controllers = ["backstepping", "adaptive"]
chunk_runs = 50

[scenario]
source = "paper"

[plant]
aero = "morelli"
actuators = false
dt_s = 0.005
control_mode = "sampled"
speed_mode = "autothrottle"

[uncertainty.moment_factors]
distribution = "table1"
scale = 1.0
signs = "random"
magnitude = "uniform"
"""
"""the default spec of a tuning: the README's Table-1 campaign"""


def tuning_spec(source: str = "table1") -> CampaignSpec:
    """``"table1"`` (the built-in Table-1 campaign) or the path of a campaign spec (.toml)."""
    if source == "table1":
        return from_text(TABLE1_SPEC, "table1")
    if not str(source).endswith(".toml"):
        raise ValueError(f"spec {source!r} must be table1 or a campaign spec .toml file")
    return load_spec(source)


@dataclass(frozen=True)
class SampleSet:
    """The inputs of n runs of one structure (the gains rows hold the config's gains)."""

    seed: int
    """the campaign seed the samples were drawn with"""
    indices: tuple[int, ...]
    """sample indices"""
    z0s: np.ndarray
    """initial closed-loop states, nz x n"""
    commands: np.ndarray
    """per-step inputs of the runs side by side, (3 + the sensors' noise rows) x (n * steps):
    the commands, then (with [sensors]) each run's noise"""
    params: np.ndarray
    """run parameters, n_params x n (``RunParams.vector`` layout)"""
    steps: int
    base: RunSetup
    """the nominal run (trim, commands, steps) the samples perturb"""
    columns: dict
    """the sampled parameters (``flightctl.campaigns.sampling.draw``)"""

    @property
    def size(self) -> int:
        return len(self.indices)

    def params_with(self, cfg: ClosedLoopConfig, gain_vector) -> np.ndarray:
        """``params`` with every run's gains replaced by ``gain_vector`` (``gain_names``
        order)."""
        p = np.array(self.params, dtype=float, copy=True)
        sl = param_slices(cfg)["gains"]
        p[sl, :] = np.asarray(gain_vector, dtype=float)[:, None]
        return p

    def run_inputs(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z0, per-step inputs (commands, then any noise rows) x steps, params) of run ``i``."""
        sl = slice(i * self.steps, (i + 1) * self.steps)
        return self.z0s[:, i], self.commands[:, sl], self.params[:, i]


def check_spec_for_tuning(spec: CampaignSpec) -> None:
    """A spec a tuning can use: some uncertainty to sample, and no sampled gains (the gains are
    what the tuning chooses). ``ParameterError`` naming the table otherwise."""
    sampled_gains = [n for n, d in spec.gains if d.varies()]
    if sampled_gains:
        fail(
            f"gains.{sampled_gains[0]}",
            "a fixed number in a spec used for tuning (the tuning chooses the gains)",
            "a distribution",
        )
    varying = [c for c in varying_columns(spec) if not c.startswith("gain_")]
    if not varying:
        fail(
            "uncertainty",
            "at least one sampled quantity (a tuning over samples needs a modeling error or "
            "a dispersion to sample)",
            "a spec without uncertainty",
        )


def draw_samples(
    spec: CampaignSpec,
    cfg: ClosedLoopConfig,
    n: int,
    seed: int | None = None,
    start: int = 0,
    condition: Condition | None = None,
) -> SampleSet:
    """Samples ``start .. start + n - 1`` of the spec's uncertainty with ``seed`` (default: the
    spec's), as inputs of ``cfg``'s compiled run with ``cfg``'s gains: the cell of the
    experiment engine (``flightctl.campaigns.plan.cell_plan``) of the spec's scenario at
    ``condition`` (default: the scenario's own)."""
    if int(n) < 1:
        raise ValueError(f"need at least one sample, got {n}")
    seed = spec.seed if seed is None else int(seed)
    spec = replace(spec, seed=seed)
    scen = load_scenario(spec.scenario_source)
    name = cfg.controller.name
    condition = condition or Condition.of(scen, cfg)
    plan = cell_plan(spec, {name: cfg}, scen, condition, "tuning", spec.duration_s)
    setup = plan.setups[name]
    indices = tuple(range(int(start), int(start) + int(n)))
    cols = draw(spec, indices, plan.nominal_plant)
    z0s, rs, ps, _ = run_inputs(plan, name, cols)
    # The spec's fixed [gains] are the caller's business (start values); every run here flies
    # the config's gains.
    sample_set = SampleSet(
        seed=seed,
        indices=indices,
        z0s=z0s,
        commands=rs,
        params=ps,
        steps=setup.steps,
        base=setup,
        columns=cols,
    )
    return replace(sample_set, params=sample_set.params_with(cfg, cfg.gain_vector()))


SAMPLE_BYTES_PER_INPUT = 10.0
"""memory a sample set holds per number of its per-step inputs [bytes] (8-byte floats, and a
margin)"""


def tuning_memory(
    cfg: ClosedLoopConfig,
    steps: int,
    train: int,
    validation: int,
    workers: int,
    fix: str,
    chunk: int = 50,
) -> MemoryEstimate:
    """The memory of a tuning of ``cfg`` on ``train`` training and ``validation`` validation
    samples of ``steps`` steps (``workers`` threads): both sample sets held, and the largest of
    drawing one, the gradient over the training set (``sim.sensitivity``) and the validation
    runs (chunks of ``chunk``, as a campaign's: ``campaigns.batch.batch_memory``)."""
    per_sample = SAMPLE_BYTES_PER_INPUT * cfg.n_step_inputs * float(steps)
    sens = sensitivity_memory_bytes(cfg, steps, train, workers)
    sizes = {min(chunk, validation)} | ({validation % chunk} if validation > chunk else set())
    val = batch_memory("", [[(cfg, steps)]], sizes - {0}, "").total
    peak = max(per_sample * max(train, validation), sens["inputs"] + sens["work"], val)
    return MemoryEstimate(
        what="this tuning",
        parts=(
            (f"{train} + {validation} samples of {steps} steps", per_sample * (train + validation)),
            ("the gradients or the validation runs", peak),
            ("compiling the gradient", sens["compile"]),
        ),
        fix=fix,
    )


__all__ = [
    "TABLE1_SPEC",
    "SampleSet",
    "check_spec_for_tuning",
    "draw_samples",
    "loop_config",
    "tuning_memory",
    "tuning_spec",
]
