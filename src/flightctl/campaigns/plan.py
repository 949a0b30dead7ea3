"""Planning a campaign: one structure per controller, the nominal runs and the chunks.

``prepare(spec)`` takes the scenario's wind, turbulence, gusts and failures where the spec has
none of its own (``environment_spec.effective``: the plan's spec holds the tables flown), trims
the truth, lays out each controller's nominal run (``RunSetup``: trim,
commands, steps), checks that the sampled command scales keep the commands inside the model's
envelope, and splits the samples into chunks: samples ``[k * chunk_runs, (k + 1) * chunk_runs)``
form chunk ``k``. A ``Plan`` holds everything a process needs to compute any chunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightctl.campaigns.environment_spec import effective
from flightctl.campaigns.sampling import scaled_commands
from flightctl.campaigns.spec import CampaignSpec, configs_of, loop_config
from flightctl.model.state import X
from flightctl.sim.closed_loop import ClosedLoopConfig, nominal_plant_params
from flightctl.sim.scenario import Scenario
from flightctl.sim.scenario import scenario as load_scenario
from flightctl.sim.simulate import RunSetup, for_scenario, setup_run
from flightctl.units import RAD_PER_DEG as DEG
from flightctl.validation import fail

MAX_BANK_COMMAND_RAD = math.radians(90.0)
"""a scaled bank-angle command must stay below this magnitude"""


@dataclass(frozen=True)
class Plan:
    """Everything a process needs to compute any chunk of a campaign."""

    spec: CampaignSpec
    scenario: Scenario
    configs: dict[str, ClosedLoopConfig]
    """controller -> its closed loop (one structure each)"""
    setups: dict[str, RunSetup]
    """controller -> its nominal run (trim, commands, steps)"""
    nominal_plant: tuple
    """(mass, Ixx, Iyy, Izz, Ixz, xcg) of the nominal truth"""
    fingerprint: str
    """``spec.fingerprint()``"""
    chunks: tuple[tuple[int, int], ...] = ()
    """[start, stop) sample range of each chunk"""

    def chunk_samples(self, k: int) -> range:
        start, stop = self.chunks[k]
        return range(start, stop)


def prepare(
    spec: CampaignSpec, scenario: Scenario | None = None, fingerprint: str | None = None
) -> Plan:
    """Trim, lay out the nominal runs and check the sampled commands stay in the envelope."""
    scen = scenario if scenario is not None else load_scenario(spec.scenario_source)
    fingerprint = fingerprint or spec.fingerprint()
    spec = replace(spec, environment=effective(spec.environment, scen.environment))
    configs = {c: for_scenario(cfg, scen) for c, cfg in configs_of(spec).items()}
    setups = {c: setup_run(cfg, scen, duration_s=spec.duration_s) for c, cfg in configs.items()}
    check_command_envelope(spec, next(iter(configs.values())), next(iter(setups.values())))
    n, m = spec.runs, spec.chunk_runs
    return Plan(
        spec=spec,
        scenario=scen,
        configs=configs,
        setups=setups,
        nominal_plant=nominal_plant_params(next(iter(configs.values())).plant),
        fingerprint=fingerprint,
        chunks=tuple((s, min(s + m, n)) for s in range(0, n, m)),
    )


def check_command_envelope(spec: CampaignSpec, cfg: ClosedLoopConfig, setup: RunSetup) -> None:
    """Refuse command scales that take the alpha command outside the aero model's envelope, or
    the bank-angle command to 90 deg (``ParameterError`` naming the uncertainty)."""
    a_lo, a_hi = cfg.plant_aero.alpha_range_rad
    trim_alpha = float(setup.trim_state[X.ALPHA])
    for s in spec.scalar("alpha_step_scale").support():
        cmd = scaled_commands(setup.commands, trim_alpha, s, 1.0)[0]
        if cmd.min() < a_lo or cmd.max() > a_hi:
            fail(
                "uncertainty.alpha_step_scale",
                "a distribution that keeps the alpha command inside the model envelope "
                f"({a_lo / DEG:.0f} to {a_hi / DEG:.0f} deg)",
                f"one that reaches {cmd.min() / DEG:.1f}..{cmd.max() / DEG:.1f} deg at scale {s:g}",
            )
    for s in spec.scalar("phi_step_scale").support():
        cmd = scaled_commands(setup.commands, trim_alpha, 1.0, s)[2]
        peak = float(np.max(np.abs(cmd)))
        if peak >= MAX_BANK_COMMAND_RAD:
            fail(
                "uncertainty.phi_step_scale",
                "a distribution that keeps the bank-angle command within +-90 deg",
                f"one that reaches {peak / DEG:.0f} deg at scale {s:g}",
            )


__all__ = [
    "Plan",
    "check_command_envelope",
    "configs_of",
    "loop_config",
    "prepare",
]
