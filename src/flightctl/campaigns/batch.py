"""Batched compiled runs: a chunk of samples flown by one structure in one call.

The whole run of a structure (``ClosedLoopConfig``) is the compiled, disk-cached function of
``flightctl.sim.simulate.run_function``; ``build_batched`` wraps it to return only the rows the
metrics need and maps it over the samples of a chunk with ``Function.map(n, "thread",
workers)``. A ``BatchCache`` holds the batched functions a process has built, one per
(structure, steps, chunk size, workers); whoever runs chunks owns one and passes it in
(``run_campaign`` one per call, a Dask worker one per plan).

``compute_chunk`` draws a chunk's samples, flies them with every controller of the plan and
returns the chunk's columns (``PARAM_COLUMNS``, then ``METRIC_COLUMNS``), rows sample-major.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from functools import partial

import casadi as ca
import numpy as np

from flightctl.campaigns.columns import (
    CONTRACTION_COLUMN,
    LYAPUNOV_EVERY,
    METRIC_COLUMNS,
    POINT_COLUMN,
    metric_row,
)
from flightctl.campaigns.environment_spec import TURBULENCE_SEED_COLUMN, sample_environment
from flightctl.campaigns.plan import OWN_GAINS, Plan
from flightctl.campaigns.sampling import (
    EFFECTIVENESS_COLUMNS,
    GAIN_PREFIX,
    IC_COLUMNS,
    NOISE_SEED_COLUMN,
    PLANT_COLUMNS,
    SENSOR_PREFIX,
    draw,
    sample_noise,
    scaled_commands,
)
from flightctl.campaigns.sensor_spec import LEVELS as SENSOR_LEVELS
from flightctl.campaigns.sensor_spec import sensor_levels
from flightctl.memory import MemoryEstimate
from flightctl.metrics.lyapunov import lyapunov_report
from flightctl.metrics.performance import run_performance
from flightctl.metrics.tracking import summary
from flightctl.model.state import X
from flightctl.sim.closed_loop import (
    N_GUST_ROWS,
    PLANT_PARAM_NAMES,
    ClosedLoopConfig,
    Layout,
    RunParams,
    initial_state,
)
from flightctl.sim.compile import SYMBOLIC, call_numpy
from flightctl.sim.environment import laid_out
from flightctl.sim.simulate import (
    TrimPoint,
    estimate_memory_bytes,
    failure_clock,
    gust_inputs,
    run_function,
    to_trajectory,
    trim_point,
)
from flightctl.uncertainty.modeling_error import (
    MOMENT_COEFFICIENTS,
    ModelingError,
    contraction_radius,
)
from flightctl.units import RAD_PER_DEG as DEG

IC_STATES = (X.ALPHA, X.BETA, X.PHI, X.P, X.Q, X.R)
"""the states the ``IC_COLUMNS`` offset, in their order"""
SEED_COLUMNS = (NOISE_SEED_COLUMN, TURBULENCE_SEED_COLUMN)
"""the columns that hold a sample's seeds (ints)"""

CHUNK_BYTES_PER_NUMBER = 10.0
"""memory per number of a chunk's batched run [bytes]: its outputs (the kept state and the
outputs of every step of every sample) and its per-step inputs twice (stacked, then flattened
for CasADi), each an 8-byte float, and the previous loop's outputs; the rest is margin (measured:
8.0 to 9.6 bytes)"""
RUN_BYTES_PER_VALUE = 13.0
"""memory of the run in hand per recorded number [bytes]: its trajectory and the metrics'
copies, one sample at a time (measured 10 bytes)"""
CHUNK_BYTES_BASE = 50e6
"""memory a chunk needs whatever its size [bytes]: the monitors' functions, the columns, the
loaded library, the chunk files and metrics.parquet (measured: 26 to 31 MB for a chunk, 63 MB
for a whole campaign of one run)"""
MAP_BYTES_PER_NUMBER = 10.0
"""memory a batched function keeps per number of its inputs and outputs [bytes]: CasADi's dense
sparsity patterns hold an 8-byte index per entry (measured 8.0; patterns of one shape are
shared by every function)"""
MAP_BUILD_BYTES_PER_NUMBER = 24.0
"""... and needs, while it is built, per number of its inputs and outputs on top of that
(measured 16.4 bytes: building the map of 100 runs of 4000 steps peaks at 371 MB, three times
what it keeps; this is what a campaign of large chunks needs most)"""
WORKER_PROCESS_BYTES = 300e6
"""a Dask worker process and its nanny before any chunk [bytes] (measured: 160 MB for the
worker with flightctl, pandas and pyarrow loaded)"""


def chunk_memory_bytes(runs, samples: int) -> float:
    """Memory [bytes] of flying one chunk of ``samples`` samples by each ``(loop, steps)`` of
    ``runs`` in turn (``compute_chunk``), its batched functions built: the batch of the loop in
    hand, the previous loop's outputs, the noise of every sample (with sensors), the run in
    hand's trajectory and ``CHUNK_BYTES_BASE``."""
    peak, previous, noise, per_run = 0.0, 0.0, {}, 0.0
    for cfg, steps in runs:
        values = Layout.of(cfg).filter.stop + len(cfg.output_names())
        outputs = float(samples) * steps * values
        inputs = float(samples) * steps * cfg.n_step_inputs
        peak = max(peak, outputs + 2 * inputs + previous)
        previous = outputs
        if cfg.sensors is not None:  # drawn once per run length, held for the whole chunk
            noise[steps] = float(samples) * steps * (cfg.n_step_inputs - 3)
        per_run = max(per_run, float(steps) * values)
    return (
        CHUNK_BYTES_PER_NUMBER * (peak + sum(noise.values()))
        + RUN_BYTES_PER_VALUE * per_run
        + CHUNK_BYTES_BASE
    )


def batched_memory_bytes(runs, sizes) -> tuple[float, float]:
    """(kept, building) [bytes] of the batched functions of ``runs`` (``(loop, steps)``) for
    chunks of each of ``sizes`` samples (``build_batched``; one sample needs no map): what their
    sparsity patterns keep (one per distinct shape), and the most that building one of them
    needs on top."""
    shapes, build = set(), 0.0
    for cfg, steps in runs:
        rows = (cfg.n_step_inputs, Layout.of(cfg).filter.stop, len(cfg.output_names()))
        for n in sizes:
            if n > 1:
                shapes.update((r, n * steps) for r in rows)
                build = max(build, MAP_BUILD_BYTES_PER_NUMBER * sum(rows) * n * steps)
    return MAP_BYTES_PER_NUMBER * sum(float(r) * c for r, c in shapes), build


def compile_memory_bytes(configs) -> float:
    """Memory [bytes] of compiling the largest of the loops ``configs`` (one at a time)."""
    return max((estimate_memory_bytes(cfg, 1)["compile"] for cfg in configs), default=0.0)


def batch_memory(
    what: str,
    cells,
    sizes,
    fix: str,
    concurrent: int = 1,
    processes: int = 0,
) -> MemoryEstimate:
    """The ``MemoryEstimate`` of flying chunks of ``sizes`` samples (every chunk size of the
    work), a chunk being one of ``cells``: each a list of the ``(loop, steps)`` that fly every
    sample of it (a campaign has one cell, a league one per scenario and condition; the largest
    counts). ``concurrent`` chunks at once in this process (threads), or one at a time in each
    of ``processes`` worker processes (a local Dask cluster), every process building or
    loading the functions itself. ``what`` and ``fix`` word the refusal (``flightctl.memory``).

    The peak: compiling the largest loop, the batched functions kept (``batched_memory_bytes``),
    and the larger of building one more and flying the chunks."""
    cells = [list(c) for c in cells]
    sizes = sorted(set(sizes))
    samples = max(sizes, default=0)
    chunk = max((chunk_memory_bytes(c, samples) for c in cells), default=0.0)
    kept, building = batched_memory_bytes([r for c in cells for r in c], sizes)
    building += CHUNK_BYTES_BASE if building else 0.0
    steps = max((s for c in cells for _, s in c), default=0)
    build = compile_memory_bytes({cfg.structure() for c in cells for cfg, _ in c})
    shape = f"{samples} samples x {steps} steps"
    if processes:
        k = int(processes)
        parts = (
            (f"{k} x (a chunk of {shape} or building its functions)", k * max(chunk, building)),
            (f"{k} x the batched functions", k * kept),
            (f"{k} worker processes", k * (WORKER_PROCESS_BYTES + build)),
        )
    else:
        k = max(1, int(concurrent))
        label = f"a chunk of {shape}" if k == 1 else f"{k} chunks at once of {shape}"
        parts = (
            (f"{label} (or building its functions)", max(k * chunk, building)),
            ("the batched functions", kept),
            ("compiling", build),
        )
    return MemoryEstimate(what=what, parts=parts, fix=fix)


def plans_memory(
    what: str,
    plans,
    fix: str,
    workers: int = 1,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
) -> MemoryEstimate:
    """``batch_memory`` of the cells ``plans`` (a campaign's one, a league's flown ones) on this
    machine, for a runner's backend: a chunk of each flown by every loop at every front point
    in one batched call, ``workers`` chunks at once here (and fewer --workers among the
    knobs), or one in each of the ``dask_local`` workers of a local Dask cluster. A remote
    cluster's workers are their own (Dask's memory limits): here only the results are held,
    small, so nothing. ``what`` and ``fix`` word the refusal."""
    if backend == "dask" and scheduler is not None:
        return MemoryEstimate(what=what, parts=(), fix=fix)
    cells = [[(cfg, p.setups[c].steps) for c, cfg in p.configs.items()] for p in plans]
    sizes = {(stop - start) * len(p.points) for p in plans for start, stop in p.chunks}
    processes = int(dask_local or 0) if backend == "dask" else 0
    if processes:
        fix += ", or use fewer Dask workers (--dask-local)"
        return batch_memory(what, cells, sizes, fix, processes=processes)
    concurrent = max(1, min(int(workers), sum(len(p.chunks) for p in plans)))
    more = ", or fewer --workers" if concurrent > 1 else ""
    return batch_memory(what, cells, sizes, fix + more, concurrent)


def build_batched(cfg: ClosedLoopConfig, steps: int, n: int, workers: int) -> ca.Function:
    """``f(Z0[nz x n], R[3 x n*steps], P[np x n]) -> (Z[keep x n*steps], OUT[nout x n*steps])``.

    The compiled, disk-cached run of the structure returning only ``keep`` = plant, actuator
    and filter rows (all the metrics need: the run writes no other row, so a chunk never holds
    the controller's state history); ``n`` runs on ``workers`` CasADi threads.
    """
    run, _ = run_function(cfg, steps, keep=Layout.of(cfg).filter.stop)
    return run.map(n, "thread", max(1, int(workers))) if n > 1 else run


class BatchCache:
    """The batched run functions built so far, one per (structure, steps, n, workers).

    Safe to share between threads: a function is built once, under ``SYMBOLIC`` (the one lock
    of every expression building: a lock of its own would not keep it from another cache's).
    """

    def __init__(self) -> None:
        self._functions: dict = {}

    def get(self, cfg: ClosedLoopConfig, steps: int, n: int, workers: int) -> ca.Function:
        """The batched run of ``build_batched``, built on first use."""
        key = (cfg.structure(), steps, n, workers)
        with SYMBOLIC:
            if key not in self._functions:
                self._functions[key] = build_batched(cfg, steps, n, workers)
            return self._functions[key]

    def __len__(self) -> int:
        return len(self._functions)


def warm(plan: Plan, workers: int, cache: BatchCache) -> float:
    """Build (or load) every batched function the plan needs; returns the time taken [s]."""
    t0 = time.perf_counter()
    sizes = sorted({(stop - start) * len(plan.points) for start, stop in plan.chunks})
    for c, cfg in plan.configs.items():
        for n in sizes:
            cache.get(cfg, plan.setups[c].steps, n, workers)
    return time.perf_counter() - t0


def sample_rows(plan: Plan, controller: str, cols: dict, i: int) -> tuple:
    """(gust rows, clock row, wind vector, failures vector) of row ``i`` of ``cols``: the
    sample's own wind, turbulence (from its seed, at the plan's condition), gusts and failures
    on the structure's loop (``environment.laid_out``: a league's loop may hold more than a
    cell flies); None / () for a loop without them."""
    cfg, base = plan.configs[controller], plan.setups[controller]
    env = plan.spec.environment
    if not (env or cfg.air_moving or cfg.failures is not None):
        return None, None, (), ()
    own = laid_out(cfg, sample_environment(env, cols, i))
    seed = int(cols[TURBULENCE_SEED_COLUMN][i]) if TURBULENCE_SEED_COLUMN in cols else 0
    scen = plan.scenario
    gusts = gust_inputs(own, scen.speed_fps, scen.altitude_ft, base.steps, seed)
    if cfg.gusting and gusts is None:
        gusts = np.zeros((N_GUST_ROWS, base.steps))
    return (
        gusts,
        failure_clock(cfg, base.steps),
        tuple(own.wind.vector()) if own.wind is not None else (),
        tuple(own.failures.vector()) if own.failures is not None else (),
    )


def run_inputs(
    plan: Plan, controller: str, cols: dict, noise: list | None = None, airs: list | None = None
) -> tuple:
    """(Z0, R, P, per-sample (z0, commands, RunParams)) of a structure for sampled ``cols``.

    A sample's rows of R are its commands stacked on, when the loop has them, its sensors'
    noise (``noise``: every sample's, as ``sampling.sample_noise`` draws them; drawn here when
    None), its gusts and its failures' clock (``sample_rows``; ``airs``: every sample's, drawn
    here when None); its P holds its sensor levels, wind and failures."""
    cfg, base = plan.configs[controller], plan.setups[controller]
    n = len(cols["sample"])
    sensing = cfg.sensors is not None
    if sensing and noise is None:
        noise = sample_noise(cols, base.steps)
    trim_alpha = float(base.trim_state[X.ALPHA])
    z0s, rs, ps, per = [], [], [], []
    for i in range(n):
        gusts, clock, wind, failures = (
            airs[i] if airs is not None else sample_rows(plan, controller, cols, i)
        )
        trim = _sample_trim(plan, controller, wind)
        x0 = np.array(trim.state, dtype=float, copy=True)
        for col, idx in zip(IC_COLUMNS, IC_STATES):
            x0[idx] += cols[col][i] * DEG
        z0 = initial_state(cfg, x0, trim.input[1:], float(trim.input[0]), trim.raw, wind)
        cmds, alpha = base.commands, trim_alpha
        if trim.raw is not base.trim_raw:  # trimmed in the sample's own wind
            alpha = float(trim.state[X.ALPHA])
            cmds = _commands_at(plan, controller, alpha)
        cmds = scaled_commands(cmds, alpha, cols["alpha_step_scale"][i], cols["phi_step_scale"][i])
        # The nominal run's parameters (airspeed reference, trim throttle, ...) with the
        # sample's modeling errors and truth.
        params: RunParams = replace(
            base.params,
            throttle_trim=float(trim.input[0]),
            moment_factors=tuple(float(cols[f"factor_{m}"][i]) for m in MOMENT_COEFFICIENTS),
            plant_params=tuple(float(cols[c][i]) for c in PLANT_COLUMNS),
            actuator_tau_s=float(cols["actuator_tau_s"][i]),
            effectiveness=tuple(float(cols[c][i]) for c in EFFECTIVENESS_COLUMNS),
            gains=_sample_gains(cfg, cols, i),
        )
        if sensing:
            levels = {k: cols[f"{SENSOR_PREFIX}{k}"][i] for k in SENSOR_LEVELS}
            params = replace(params, sensor_levels=tuple(sensor_levels(levels).vector()))
        params = replace(params, wind=wind, failures=failures)
        z0s.append(z0)
        rows = [cmds, base.controller_commands, base.mission, noise[i] if sensing else None]
        rows += [gusts, clock]
        rs.append(np.vstack([np.atleast_2d(r) for r in rows if r is not None]))
        ps.append(params.vector())
        per.append((z0, cmds, params))
    return np.column_stack(z0s), np.hstack(rs), np.column_stack(ps), per


def _sample_trim(plan: Plan, controller: str, wind: tuple) -> TrimPoint:
    """The trim a sample starts from: the nominal run's, or on a round-Earth plant, whose
    states are inertial, the truth trimmed in the sample's own wind (the trims' alphas differ
    by the Coriolis force's share; the commands that hold the trim's alpha follow it:
    ``_commands_at``)."""
    base = plan.setups[controller]
    nominal = TrimPoint(base.trim_state, base.trim_input, base.trim_raw)
    cfg = plan.configs[controller]
    if base.trim_raw is None or cfg.wind is None or tuple(wind) == tuple(base.params.wind):
        return nominal
    scen, xcg = plan.scenario, plan.nominal_plant[PLANT_PARAM_NAMES.index("xcg")]
    return trim_point(cfg, scen.speed_fps, scen.altitude_ft, xcg, wind)


def _commands_at(plan: Plan, controller: str, alpha_rad: float) -> np.ndarray:
    """The nominal run's commands with the entries that hold the trim's alpha (the scenario's
    "trim" commands and the channels a loop sets) moved to the trim alpha ``alpha_rad`` of a
    sample's own trim, as ``simulate`` of that sample's numbers lays them out."""
    base = plan.setups[controller]
    steps, dt = base.steps, plan.configs[controller].dt_s
    held = np.isnan(plan.scenario.command_history(dt, steps, math.nan)[0])
    out = np.array(base.commands, dtype=float, copy=True)
    out[0, held] = alpha_rad + (out[0, held] - float(base.trim_state[X.ALPHA]))
    return out


def _sample_gains(cfg: ClosedLoopConfig, cols: dict, i: int) -> tuple:
    """The gain vector of sample ``i``: the config's, with the spec's [gains] of this loop."""
    values = {
        n: float(cols[f"{GAIN_PREFIX}{n}"][i])
        for n in cfg.gain_names()
        if f"{GAIN_PREFIX}{n}" in cols
    }
    return tuple(cfg.with_gains(values).gain_vector()) if values else tuple(cfg.gain_vector())


def family_gains(cfg: ClosedLoopConfig, gains: tuple, s: float) -> tuple:
    """The loop's gain vector ``gains`` (``gain_names`` order) at aggressiveness ``s`` of its
    controller's bandwidth family (``Controller.family_gains``; s = 1: ``gains`` itself)."""
    if s == 1:
        return tuple(gains)
    named = dict(zip(cfg.gain_names(), gains, strict=True))
    return tuple(cfg.controller.family_gains(named, s).values())


def at_points(plan: Plan, controller: str, inputs: tuple) -> tuple:
    """``run_inputs`` of ``controller`` repeated at every front point of ``plan``: (Z0, R, P,
    per-run (z0, commands, RunParams)), runs sample-major then point, each point's gains those
    of the family at that aggressiveness, or the point's own (``Plan.point_gains``: a tuned
    front's, the same for every sample)."""
    z0s, rs, ps, per = inputs
    points = plan.points
    tuned = plan.point_gains.get(controller) or (None,) * len(points)
    if points == OWN_GAINS and tuned[0] is None:
        return inputs
    cfg, steps = plan.configs[controller], plan.setups[controller].steps
    n, k = z0s.shape[1], len(points)
    z0s = np.repeat(z0s, k, axis=1)
    rs = np.repeat(rs.reshape(rs.shape[0], n, steps), k, axis=1).reshape(rs.shape[0], -1)
    runs = [
        (z0, cmds, replace(params, gains=family_gains(cfg, params.gains, s) if g is None else g))
        for z0, cmds, params in per
        for s, g in zip(points, tuned, strict=True)
    ]
    return z0s, rs, np.column_stack([p.vector() for _, _, p in runs]), runs


def compute_chunk(
    plan: Plan, k: int, workers: int, cache: BatchCache, run_metrics=None, lyapunov: bool = True
) -> dict:
    """Fly chunk ``k`` with every controller at every front point: columns (lists), rows
    sample-major, then controller, then point (``point``: the aggressiveness s).

    ``run_metrics(cfg, traj, params) -> dict`` adds the columns it returns (the same names for
    every run) after ``METRIC_COLUMNS``; by default the performance metrics and the failure
    classification (``flightctl.metrics.performance.run_performance`` with the spec's tracking
    bounds). ``lyapunov=False`` leaves the Lyapunov monitors out (NaN; they cost more than the
    flight)."""
    if run_metrics is None:
        run_metrics = partial(run_performance, tracking=plan.spec.tracking)
    # Chunks fly on threads: everything here but the compiled flight may build expressions,
    # so it runs under SYMBOLIC; the flights (GIL released) overlap other chunks' Python.
    with SYMBOLIC:
        samples = plan.chunk_samples(k)
        cols = draw(plan.spec, samples, plan.nominal_plant)
    n, points = len(samples), plan.points
    per_ctrl, per_gains = {}, {}
    # Every controller flies a sample on the same noise and in the same air: drawn once per run
    # length (the controllers of a plan share one environment structure).
    noises: dict[int, list] = {}
    airs: dict[int, list] = {}
    for c, cfg in plan.configs.items():
        base = plan.setups[c]
        steps = base.steps
        noise = None
        if cfg.sensors is not None:
            if steps not in noises:
                noises[steps] = sample_noise(cols, steps)
            noise = noises[steps]
        with SYMBOLIC:
            if steps not in airs:
                airs[steps] = [sample_rows(plan, c, cols, i) for i in range(n)]
            z0s, rs, ps, per = at_points(plan, c, run_inputs(plan, c, cols, noise, airs[steps]))
            per_gains[c] = [p.gains for _, _, p in per]
            fly = cache.get(cfg, steps, len(per), workers)
        zs, outs = call_numpy(fly, (z0s, rs, ps))
        keep = Layout.of(cfg).filter.stop
        rows = []
        with SYMBOLIC:
            for r, (z0, cmds, params) in enumerate(per):
                sl = slice(r * steps, (r + 1) * steps)
                setup = replace(
                    base,
                    z0=z0[:keep],
                    commands=cmds,
                    params=params,
                    noise=None if noise is None else noise[r // len(points)],
                )
                traj = to_trajectory(cfg, setup, zs[:, sl], outs[:, sl])
                error = ModelingError(params.moment_factors)
                ly = lyapunov_report(cfg, traj, error, LYAPUNOV_EVERY) if lyapunov else None
                row = metric_row(summary(traj), ly)
                row.update(run_metrics(cfg, traj, params))
                rows.append(row)
        per_ctrl[c] = rows
    out: dict = {"sample": [], "controller": [], POINT_COLUMN: []}
    names = [k_ for k_ in cols if k_ != "sample" and not k_.startswith(GAIN_PREFIX)]
    # Every run records the gains it flew with (NaN for a gain its controller does not have).
    all_gains = sorted({g for cfg in plan.configs.values() for g in cfg.gain_names()})
    flown = {
        c: [dict(zip(cfg.gain_names(), g, strict=True)) for g in per_gains[c]]
        for c, cfg in plan.configs.items()
    }
    for name in names:
        out[name] = []
    first = next(iter(per_ctrl.values()))[0] if n else {}
    metric_names = (*METRIC_COLUMNS, *(m for m in first if m not in METRIC_COLUMNS))
    for name in metric_names:
        out[name] = []
    out[CONTRACTION_COLUMN] = []
    for g in all_gains:
        out[f"{GAIN_PREFIX}{g}"] = []
    with SYMBOLIC:
        rho = [
            contraction_radius([cols[f"factor_{m}"][i] for m in MOMENT_COEFFICIENTS])
            for i in range(n)
        ]
    for i in range(n):
        for c in plan.configs:
            for j, s in enumerate(points):
                r = i * len(points) + j
                out["sample"].append(int(cols["sample"][i]))
                out["controller"].append(c)
                out[POINT_COLUMN].append(float(s))
                for name in names:
                    v = cols[name][i]
                    out[name].append(int(v) if name in SEED_COLUMNS else float(v))
                for name in metric_names:
                    out[name].append(per_ctrl[c][r][name])
                out[CONTRACTION_COLUMN].append(rho[i])
                for g in all_gains:
                    out[f"{GAIN_PREFIX}{g}"].append(flown[c][r].get(g, math.nan))
    return out


__all__ = [
    "BatchCache",
    "batch_memory",
    "batched_memory_bytes",
    "chunk_memory_bytes",
    "compile_memory_bytes",
    "plans_memory",
    "build_batched",
    "call_numpy",
    "at_points",
    "compute_chunk",
    "family_gains",
    "run_inputs",
    "sample_rows",
    "warm",
]
