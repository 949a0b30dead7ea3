"""A league's chunk: a cell's samples flown by every controller on the campaign machinery.

``compute_chunk`` is ``flightctl.campaigns.batch.compute_chunk`` on the cell's campaign plan,
with ``flightctl.metrics.performance.run_performance`` as its per-run metrics, followed by the
cell's columns (``CELL_COLUMNS``). The batched run functions come from one
``flightctl.campaigns.batch.BatchCache`` shared by every cell: one per controller structure, run
length and chunk size, so a league of scenarios of one length compiles once per controller.
"""

from __future__ import annotations

import math
import time

from flightctl.campaigns import batch as campaign_batch
from flightctl.campaigns.batch import BatchCache
from flightctl.campaigns.environment_spec import TURBULENCE_SEED_COLUMN
from flightctl.campaigns.sampling import GAIN_PREFIX, turbulence_seed
from flightctl.league.plan import LeaguePlan
from flightctl.metrics.performance import run_performance

CELL_COLUMNS = (
    "cell",
    "scenario",
    "failure_case",
    "condition",
    "speed_fps",
    "altitude_ft",
    "condition_xcg",
)
"""the columns that say which cell a row belongs to"""


def compute_chunk(plan: LeaguePlan, k: int, workers: int, cache: BatchCache) -> dict:
    """Chunk ``k`` of the league: its cell's samples flown by every controller (columns,
    rows sample-major: the campaign's columns, the performance metrics, ``CELL_COLUMNS``)."""
    cell = plan.cells[plan.chunk_cells[k]]
    cols = campaign_batch.compute_chunk(
        cell.plan,
        plan.chunk_local[k],
        workers,
        cache,
        run_metrics=run_performance,
        lyapunov=False,
    )
    n = len(cols["sample"])
    for name in plan.environment_columns:  # the league's every column, in one order
        values = cols.pop(name, None)
        if values is None and name == TURBULENCE_SEED_COLUMN:
            values = [turbulence_seed(plan.spec.seed, s) for s in cols["sample"]]
        cols[name] = [math.nan] * n if values is None else values
    # every chunk of the league has the gain columns of every cell (a scenario's outer loops
    # add their gains), NaN where a cell's loops lack the gain, in one order
    flown = {k: cols.pop(k) for k in [k for k in cols if k.startswith(GAIN_PREFIX)]}
    for g in league_gains(plan):
        cols[f"{GAIN_PREFIX}{g}"] = flown.get(f"{GAIN_PREFIX}{g}", [math.nan] * n)
    c = cell.condition
    cols.update(
        cell=[cell.index] * n,
        scenario=[cell.scenario] * n,
        failure_case=[cell.failure_case] * n,
        condition=[c.key] * n,
        speed_fps=[float(c.speed_fps)] * n,
        altitude_ft=[float(c.altitude_ft)] * n,
        condition_xcg=[float(c.xcg)] * n,
    )
    return cols


def league_gains(plan: LeaguePlan) -> tuple[str, ...]:
    """Every gain any cell's loops fly, sorted (the gain columns of every chunk)."""
    return tuple(
        sorted(
            {
                g
                for cell in plan.cells
                if cell.ok
                for cfg in cell.plan.configs.values()
                for g in cfg.gain_names()
            }
        )
    )


def warm(plan: LeaguePlan, workers: int, cache: BatchCache) -> float:
    """Build (or load) every batched function the league needs; the time taken [s]."""
    t0 = time.perf_counter()
    for cell in plan.cells:
        if cell.ok:
            campaign_batch.warm(cell.plan, workers, cache)
    return time.perf_counter() - t0


__all__ = ["CELL_COLUMNS", "compute_chunk", "league_gains", "warm"]
