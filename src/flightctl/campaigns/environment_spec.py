"""The ``[wind]``, ``[turbulence]``, ``[gusts.NAME]`` and ``[failures.NAME]`` tables of a campaign
or league spec: every number fixed or sampled.

The keys, units and structure are those of ``flightctl.sim.environment`` (scenario files and
``simulate``'s files read the same tables with numbers only); here each number may also be a
distribution table like an ``[uncertainty]`` entry, inside the key's domain. A spec's table
replaces the scenario's table of the same name; the scenario's tables fly otherwise
(``effective``).

Each number has a random stream of its own (``flightctl.campaigns.sampling.draw_environment``,
keyed by its column name) and every one is recorded as a column of metrics.parquet: ``wind_<key>``,
``turbulence_<key>``, ``gust_<name>_<key>`` and ``failure_<name>_<key>``, in the key's units.
With turbulence, sample ``i``'s white noise comes from one seed per sample (``turbulence_seed``,
from the campaign's seed and ``i`` alone: the same for every controller, on any worker or
backend), so ``simulate(..., turbulence_seed=that)`` flies the same air.
"""

from __future__ import annotations

from flightctl.campaigns.distributions import Distribution, quantity
from flightctl.sim.environment import (
    Environment,
    EnvironmentSpec,
    Quantity,
    environment,
    parse_environment,
)

TURBULENCE_SEED_COLUMN = "turbulence_seed"
"""metrics.parquet column of a sample's turbulence seed (an int; ``simulate(turbulence_seed=
...)``)"""


def _number(where: str, raw, q: Quantity) -> Distribution:
    return quantity(where, raw, q.domain)


def parse_tables(doc: dict) -> EnvironmentSpec:
    """The environment tables of a spec document, numbers fixed or sampled."""
    return parse_environment(doc, _number)


def lifted(env: EnvironmentSpec) -> EnvironmentSpec:
    """A spec of plain numbers (a scenario's tables) as fixed distributions."""
    return env.map_values(
        lambda _, v: v if isinstance(v, Distribution) else Distribution("fixed", value=float(v))
    )


def effective(spec_env: EnvironmentSpec, scenario_env: EnvironmentSpec) -> EnvironmentSpec:
    """The tables a campaign flies: the spec's, and the scenario's where the spec has none."""
    return spec_env.over(lifted(scenario_env))


def table_value(d: Distribution):
    """A number of a spec as TOML writes it back (a fixed value or the distribution table)."""
    return d.value if d.kind == "fixed" else d.to_dict()


def sample_environment(env: EnvironmentSpec, cols: dict, i: int) -> Environment:
    """The records (wind, turbulence, gusts, failures) of row ``i`` of drawn columns."""
    return environment(env.map_values(lambda name, _: float(cols[name][i])))


def structure_environment(env: EnvironmentSpec) -> Environment:
    """Records of the tables' structure (each number at the low end of its values): what a
    campaign's closed loop is compiled for."""
    return environment(env.map_values(lambda _, d: d.support()[0]))


def varying(env: EnvironmentSpec) -> list[str]:
    """The columns whose numbers vary (and the turbulence seed, with turbulence)."""
    out = [name for name, d in env.quantities() if d.varies()]
    if env.turbulence is not None:
        out.append(TURBULENCE_SEED_COLUMN)
    return out


__all__ = [
    "TURBULENCE_SEED_COLUMN",
    "effective",
    "lifted",
    "parse_tables",
    "sample_environment",
    "structure_environment",
    "table_value",
    "varying",
]
