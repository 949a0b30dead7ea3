"""Gymnasium environments of the F-16 on the compiled closed loop (``flightctl.envs``).

Importing this package registers the environments with Gymnasium (``ENVIRONMENTS``)::

    import gymnasium as gym
    import flightctl.envs  # noqa: F401  (registers flightctl/...)

    env = gym.make("flightctl/F16Track-v0")                     # one aircraft
    envs = gym.make_vec("flightctl/F16Track-v0", num_envs=64,   # 64 in one compiled call
                        vectorization_mode="vector_entry_point")

Every environment takes the keywords of ``make_env`` (a spec file, the base controller, the
action mode, the agent's step, the reward's weights, ...). The task is
``flightctl.envs.task``, the episodes ``flightctl.envs.episodes``, the compiled step
``flightctl.envs.kernel``; ``F16TrackEnv`` and ``F16TrackVectorEnv`` are the single and the
native vector environment. Needs the optional ``envs`` extra (gymnasium).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from flightctl.optional import require

require("gymnasium", extra="envs", purpose="the reinforcement-learning environments")

import gymnasium as gym  # noqa: E402

from flightctl.campaigns.spec import from_text as campaign_from_text  # noqa: E402
from flightctl.envs.episodes import (  # noqa: E402
    MAX_SAMPLE,
    TRAINING_START,
    CampaignSource,
    EpisodeSource,
    FixedSource,
    LeagueSource,
    source_from_file,
)
from flightctl.envs.single import F16TrackEnv  # noqa: E402
from flightctl.envs.task import EnvTask  # noqa: E402
from flightctl.envs.vector import F16TrackVectorEnv  # noqa: E402
from flightctl.league.spec import example_spec as league_example  # noqa: E402
from flightctl.league.spec import from_text as league_from_text  # noqa: E402
from flightctl.uncertainty.modeling_error import paper as paper_error  # noqa: E402

DEFAULT_SPEC = "f16track.toml"
"""the shipped campaign spec of ``flightctl/F16Track-v0`` (in ``flightctl/data``)"""


def default_spec_text() -> str:
    """The text of ``DEFAULT_SPEC``."""
    return resources.files("flightctl.data").joinpath(DEFAULT_SPEC).read_text("utf-8")


def make_source(
    spec: str | Path | None = None,
    scenario: str | None = None,
    modeling_error: str | None = None,
    samples=(TRAINING_START, MAX_SAMPLE),
) -> EpisodeSource:
    """The episodes of an environment: a campaign or league ``spec`` (a file, or "default" /
    "league" for the shipped ones), else the fixed ``scenario`` (a library name or a file; default
    the paper's) with ``modeling_error`` ("paper": Table 1, None: exact)."""
    if spec is not None and (scenario is not None or modeling_error is not None):
        raise ValueError("give a spec or a scenario (and modeling error), not both")
    if spec == "default":
        return CampaignSource(campaign_from_text(default_spec_text(), DEFAULT_SPEC), samples)
    if spec == "league":
        return LeagueSource(league_from_text(league_example(), "default_league.toml"), samples)
    if spec is not None:
        return source_from_file(spec, samples)
    if modeling_error not in (None, "paper", "none"):
        raise ValueError(f"modeling_error {modeling_error!r}: use 'paper' (Table 1) or 'none'")
    error = paper_error() if modeling_error == "paper" else None
    return FixedSource(scenario, error)


def _split(kwargs: dict) -> tuple[EpisodeSource, dict]:
    if "source" in kwargs:
        return kwargs.pop("source"), kwargs
    keys = ("spec", "scenario", "modeling_error", "samples")
    return make_source(**{k: kwargs.pop(k) for k in keys if k in kwargs}), kwargs


def make_env(**kwargs) -> F16TrackEnv:
    """``F16TrackEnv`` from ``make_source``'s keywords (spec, scenario, modeling_error,
    samples) or a ``source``, and ``F16TrackEnv``'s own (controller, task options,
    render_mode, acmi_path)."""
    source, rest = _split(kwargs)
    return F16TrackEnv(source=source, **rest)


def make_vector_env(num_envs: int, **kwargs) -> F16TrackVectorEnv:
    """``F16TrackVectorEnv`` of ``num_envs`` aircraft (keywords as ``make_env``, with workers
    and autoreset_mode)."""
    source, rest = _split(kwargs)
    return F16TrackVectorEnv(num_envs, source=source, **rest)


ENVIRONMENTS = {
    "flightctl/F16Track-v0": (
        {"spec": "default"},
        "the paper's manoeuvre, Table 1 sized model errors and dispersions drawn at each reset "
        "(flightctl/data/f16track.toml)",
    ),
    "flightctl/F16TrackPaper-v0": (
        {"modeling_error": "paper"},
        "the paper's manoeuvre under its Table 1 error, the same run every episode",
    ),
    "flightctl/F16TrackLeague-v0": (
        {"spec": "league"},
        "the default league's scenarios, flight conditions, uncertainty and sensors",
    ),
}
"""id -> (its keywords of ``make_env``, what it is)"""

for _id, (_kw, _) in ENVIRONMENTS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="flightctl.envs:make_env",
            vector_entry_point="flightctl.envs:make_vector_env",
            kwargs=dict(_kw),
        )

__all__ = [
    "DEFAULT_SPEC",
    "ENVIRONMENTS",
    "CampaignSource",
    "EnvTask",
    "EpisodeSource",
    "F16TrackEnv",
    "F16TrackVectorEnv",
    "FixedSource",
    "LeagueSource",
    "default_spec_text",
    "make_env",
    "make_source",
    "make_vector_env",
]
