"""Campaign runner: batched compiled runs, chunk by chunk, never losing finished work.

One structure (``ClosedLoopConfig``) per controller of the spec; its whole run is the compiled
function of ``flightctl.sim.simulate.run_function``, wrapped to return only the rows the metrics
need and batched with ``Function.map(n, "thread", workers)`` (cached per structure, chunk size and
worker count). Samples ``[k * chunk_runs, (k + 1) * chunk_runs)`` form chunk ``k``; each sample
is flown by every controller. A finished chunk is written atomically as Parquet under
``DIR/chunks/`` (tagged with the spec's fingerprint), so an interrupted campaign continues with
``resume=True``, recomputing only the chunks that are missing; ``metrics.parquet`` is then
assembled from the chunks in order, identical to an uninterrupted run.

pandas and pyarrow (the optional ``campaign`` extra) are imported only when a campaign runs.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from flightctl.campaigns.sampling import IC_COLUMNS, PLANT_COLUMNS, draw, scaled_commands
from flightctl.campaigns.spec import CampaignSpec, load_spec
from flightctl.uncertainty.modeling_error import MOMENT_COEFFICIENTS, contraction_radius
from flightctl.units import RAD_PER_DEG as DEG

CHUNK_DIR = "chunks"
FINGERPRINT_KEY = b"flightctl_campaign_fingerprint"

METRIC_COLUMNS = (
    *(f"max_abs_error_{c}_deg" for c in ("alpha", "beta", "phi")),
    *(f"rms_error_{c}_deg" for c in ("alpha", "beta", "phi")),
    *(f"max_abs_deflection_{s}_deg" for s in ("elevator", "aileron", "rudder")),
    "diverged",
    "diverged_at_s",
    "reason",
    "steps",
    "final_time_s",
    "max_weight_norm",
    "min_speed_fps",
)
"""per-run metrics (``flightctl.metrics.tracking.summary``, flattened), after the parameters"""
CONTRACTION_COLUMN = "contraction_rho_trim"
"""rho(I - ghat2^-1 g2) of the sample's moment factors at the paper's trim (theory note
Sec. 3.2 (a): below 1 the u-dependent part of the modeling error is a contraction)"""


def require_extra() -> None:
    """Raise a one-line ``ValueError`` unless pandas and pyarrow are importable."""
    missing = []
    for mod in ("pandas", "pyarrow"):
        try:
            __import__(mod)
        except ModuleNotFoundError:
            missing.append(mod)
    if missing:
        raise ValueError(
            f"campaigns need {' and '.join(missing)} (the optional 'campaign' "
            "extra): pip install 'flightctl[campaign]'"
        )


# ----------------------------------------------------------------------------- plan
@dataclass
class Plan:
    """Everything a process needs to compute any chunk of a campaign."""

    spec: CampaignSpec
    scenario: object
    configs: dict
    """controller -> ClosedLoopConfig (one structure each)"""
    setups: dict
    """controller -> nominal RunSetup (trim, commands, steps)"""
    nominal_plant: tuple
    fingerprint: str
    chunks: list = field(default_factory=list)
    """[(start, stop)) sample ranges"""

    def chunk_samples(self, k: int) -> range:
        start, stop = self.chunks[k]
        return range(start, stop)


def configs_of(spec: CampaignSpec) -> dict:
    """controller -> ClosedLoopConfig for the spec's plant options."""
    from flightctl.model.actuators import Actuators
    from flightctl.model.aero import aero_model
    from flightctl.sim.closed_loop import ClosedLoopConfig

    aero = aero_model(spec.aero)
    act = Actuators() if spec.actuators else None
    return {
        c: ClosedLoopConfig(
            controller=c,
            plant_aero=aero,
            actuators=act,
            dt_s=spec.dt_s,
            control_mode=spec.control_mode,
            speed_mode=spec.speed_mode,
        )
        for c in spec.controllers
    }


def prepare(spec: CampaignSpec, scenario=None, fingerprint: str | None = None) -> Plan:
    """Trim, lay out the nominal runs and check the sampled commands stay in the envelope."""
    from flightctl.sim.closed_loop import nominal_plant_params
    from flightctl.sim.scenario import scenario as load_scenario
    from flightctl.sim.simulate import setup_run

    scen = scenario if scenario is not None else load_scenario(spec.scenario_source)
    configs = configs_of(spec)
    setups = {c: setup_run(cfg, scen, duration_s=spec.duration_s) for c, cfg in configs.items()}
    any_cfg = next(iter(configs.values()))
    base = next(iter(setups.values()))
    _check_command_envelope(spec, any_cfg, base)
    n, m = spec.runs, spec.chunk_runs
    chunks = [(s, min(s + m, n)) for s in range(0, n, m)]
    return Plan(
        spec=spec,
        scenario=scen,
        configs=configs,
        setups=setups,
        nominal_plant=nominal_plant_params(),
        fingerprint=fingerprint or spec.fingerprint(),
        chunks=chunks,
    )


def _check_command_envelope(spec: CampaignSpec, cfg, setup) -> None:
    from flightctl.model.state import X

    a_lo, a_hi = cfg.plant_aero.alpha_range_rad
    trim_alpha = float(setup.trim_state[X.ALPHA])
    for s in spec.scalar("alpha_step_scale").support():
        cmd = scaled_commands(setup.commands, trim_alpha, s, 1.0)[0]
        if cmd.min() < a_lo or cmd.max() > a_hi:
            raise ValueError(
                f"uncertainty.alpha_step_scale: at scale {s:g} the alpha command "
                f"reaches {cmd.min() / DEG:.1f}..{cmd.max() / DEG:.1f} deg, outside "
                f"the model envelope ({a_lo / DEG:.0f} to {a_hi / DEG:.0f} deg)"
            )
    for s in spec.scalar("phi_step_scale").support():
        cmd = scaled_commands(setup.commands, trim_alpha, 1.0, s)[2]
        if np.max(np.abs(cmd)) >= math.radians(90.0):
            raise ValueError(
                f"uncertainty.phi_step_scale: at scale {s:g} the bank-angle "
                f"command reaches {np.max(np.abs(cmd)) / DEG:.0f} deg; keep it "
                "within +-90 deg"
            )


# ----------------------------------------------------------------------------- batched runs
_BATCHED: dict = {}
_LOCK = threading.RLock()


def batched_run(cfg, steps: int, n: int, workers: int):
    """``f(Z0[nz x n], R[3 x n*steps], P[np x n]) -> (Z[keep x n*steps], OUT[nout x n*steps])``.

    Built from the compiled, disk-cached run of the structure; ``keep`` = plant, actuator and
    filter rows (all the metrics need). Cached per (structure, steps, n, workers).
    """
    import casadi as ca

    from flightctl.sim.closed_loop import N_RUN_PARAMS, Layout
    from flightctl.sim.simulate import run_function

    key = (cfg, steps, n, workers)
    with _LOCK:
        if key in _BATCHED:
            return _BATCHED[key]
        run, _ = run_function(cfg, steps)
        lay = Layout.of(cfg)
        keep = lay.filter.stop
        z0 = ca.MX.sym("z0", lay.size)
        r = ca.MX.sym("R", 3, steps)
        p = ca.MX.sym("P", N_RUN_PARAMS)
        zs, outs = run(z0, r, p)
        slim = ca.Function("campaign_run", [z0, r, p], [zs[:keep, :], outs])
        fun = slim.map(n, "thread", max(1, int(workers))) if n > 1 else slim
        _BATCHED[key] = fun
        return fun


def call_numpy(fun, args) -> list[np.ndarray]:
    """Evaluate ``fun`` on dense NumPy arrays through CasADi's zero-copy buffer interface.

    (Much faster than ``fun(*args)`` for large outputs: no DM conversion on the way in or out;
    the numbers are identical.)
    """
    buf, evaluate = fun.buffer()
    keep = []
    for i, a in enumerate(args):
        flat = np.ascontiguousarray(np.asarray(a, dtype=float).ravel(order="F"))
        if flat.size != fun.nnz_in(i):
            raise ValueError(
                f"input {i} of {fun.name()} has {flat.size} numbers, expected {fun.nnz_in(i)}"
            )
        keep.append(flat)
        buf.set_arg(i, memoryview(flat))
    res = [np.empty(fun.nnz_out(i)) for i in range(fun.n_out())]
    for i, r in enumerate(res):
        buf.set_res(i, memoryview(r))
    evaluate()
    return [r.reshape(fun.size_out(i), order="F") for i, r in enumerate(res)]


def warm(plan: Plan, workers: int) -> float:
    """Build (or load) every batched function the plan needs; returns the time taken [s]."""
    t0 = time.perf_counter()
    sizes = sorted({stop - start for start, stop in plan.chunks})
    for c, cfg in plan.configs.items():
        for n in sizes:
            batched_run(cfg, plan.setups[c].steps, n, workers)
    return time.perf_counter() - t0


def run_inputs(plan: Plan, controller: str, cols: dict) -> tuple:
    """(Z0, R, P, per-sample (z0, commands, RunParams)) of a structure for sampled ``cols``."""
    from flightctl.model.state import X
    from flightctl.sim.closed_loop import RunParams, initial_state

    cfg, base = plan.configs[controller], plan.setups[controller]
    n = len(cols["sample"])
    trim_alpha = float(base.trim_state[X.ALPHA])
    z0s, rs, ps, per = [], [], [], []
    for i in range(n):
        x0 = np.array(base.trim_state, dtype=float, copy=True)
        for col, idx in zip(IC_COLUMNS, (X.ALPHA, X.BETA, X.PHI, X.P, X.Q, X.R)):
            x0[idx] += cols[col][i] * DEG
        z0 = initial_state(cfg, x0, base.trim_input[1:], float(base.trim_input[0]))
        cmds = scaled_commands(
            base.commands, trim_alpha, cols["alpha_step_scale"][i], cols["phi_step_scale"][i]
        )
        params = RunParams(
            v_ref_fps=base.params.v_ref_fps,
            throttle_trim=base.params.throttle_trim,
            moment_factors=tuple(float(cols[f"factor_{m}"][i]) for m in MOMENT_COEFFICIENTS),
            plant_params=tuple(float(cols[c][i]) for c in PLANT_COLUMNS),
            actuator_tau_s=float(cols["actuator_tau_s"][i]),
            effectiveness=tuple(
                float(cols[c][i])
                for c in ("elevator_effectiveness", "aileron_effectiveness", "rudder_effectiveness")
            ),
        )
        z0s.append(z0)
        rs.append(cmds)
        ps.append(params.vector())
        per.append((z0, cmds, params))
    return np.column_stack(z0s), np.hstack(rs), np.column_stack(ps), per


def _metrics(summary: dict) -> dict:
    out = {}
    for c in ("alpha", "beta", "phi"):
        out[f"max_abs_error_{c}_deg"] = summary["max_abs_error_deg"][c]
    for c in ("alpha", "beta", "phi"):
        out[f"rms_error_{c}_deg"] = summary["rms_error_deg"][c]
    for s in ("elevator", "aileron", "rudder"):
        out[f"max_abs_deflection_{s}_deg"] = summary["max_abs_deflection_deg"][s]
    out["diverged"] = bool(summary["diverged"])
    out["diverged_at_s"] = (
        math.nan if summary["diverged_at_s"] is None else float(summary["diverged_at_s"])
    )
    out["reason"] = summary["reason"]
    out["steps"] = int(summary["steps"])
    for k in ("final_time_s", "max_weight_norm", "min_speed_fps"):
        out[k] = math.nan if summary[k] is None else float(summary[k])
    return {k: (math.nan if v is None else v) for k, v in out.items()}


def compute_chunk(plan: Plan, k: int, workers: int = 1) -> dict:
    """Fly chunk ``k`` with every controller: columns (lists), rows sample-major."""
    from flightctl.metrics.tracking import summary
    from flightctl.sim.closed_loop import Layout
    from flightctl.sim.simulate import to_trajectory

    samples = plan.chunk_samples(k)
    cols = draw(plan.spec, samples, plan.nominal_plant)
    n = len(samples)
    per_ctrl = {}
    for c, cfg in plan.configs.items():
        base = plan.setups[c]
        steps = base.steps
        z0s, rs, ps, per = run_inputs(plan, c, cols)
        fun = batched_run(cfg, steps, n, workers)
        zs, outs = call_numpy(fun, (z0s, rs, ps))
        keep = Layout.of(cfg).filter.stop
        rows = []
        for i, (z0, cmds, params) in enumerate(per):
            sl = slice(i * steps, (i + 1) * steps)
            setup = replace(base, z0=z0[:keep], commands=cmds, params=params)
            traj = to_trajectory(cfg, setup, zs[:, sl], outs[:, sl])
            rows.append(_metrics(summary(traj)))
        per_ctrl[c] = rows
    out: dict = {"sample": [], "controller": []}
    names = [k_ for k_ in cols if k_ != "sample"]
    for name in names:
        out[name] = []
    for name in METRIC_COLUMNS:
        out[name] = []
    out[CONTRACTION_COLUMN] = []
    rho = [
        contraction_radius([cols[f"factor_{m}"][i] for m in MOMENT_COEFFICIENTS]) for i in range(n)
    ]
    for i in range(n):
        for c in plan.configs:
            out["sample"].append(int(cols["sample"][i]))
            out["controller"].append(c)
            for name in names:
                out[name].append(float(cols[name][i]))
            for name in METRIC_COLUMNS:
                out[name].append(per_ctrl[c][i][name])
            out[CONTRACTION_COLUMN].append(rho[i])
    return out


# ----------------------------------------------------------------------------- backends
def local_chunks(
    plan: Plan, pending: Iterable[int], workers: int = 1
) -> Iterator[tuple[int, dict]]:
    """Compute ``pending`` chunks in this process (CasADi threads), in order."""
    for k in pending:
        yield k, compute_chunk(plan, k, workers)


# ----------------------------------------------------------------------------- files
def chunk_path(out: Path, k: int) -> Path:
    return Path(out) / CHUNK_DIR / f"chunk-{k:05d}.parquet"


def _table(columns: dict, fingerprint: str):
    import pyarrow as pa

    from flightctl.campaigns.sampling import PARAM_COLUMNS

    fields = [pa.field("sample", pa.int64()), pa.field("controller", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in PARAM_COLUMNS]
    types = {"diverged": pa.bool_(), "reason": pa.string(), "steps": pa.int64()}
    fields += [pa.field(c, types.get(c, pa.float64())) for c in METRIC_COLUMNS]
    fields.append(pa.field(CONTRACTION_COLUMN, pa.float64()))
    schema = pa.schema(fields, metadata={FINGERPRINT_KEY: fingerprint.encode()})
    return pa.table({f.name: pa.array(columns[f.name], type=f.type) for f in fields}, schema=schema)


def _parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def write_chunk(out: Path, k: int, columns: dict, fingerprint: str) -> Path:
    """Write chunk ``k`` atomically (readers see no file or the whole file)."""
    from flightctl.io import write_atomic

    path = chunk_path(out, k)
    write_atomic(path, _parquet_bytes(_table(columns, fingerprint)))
    return path


def finished_chunks(out: Path, plan: Plan) -> set[int]:
    """Indices of the chunk files that are complete and belong to this plan."""
    import pyarrow.parquet as pq

    done = set()
    for k, (start, stop) in enumerate(plan.chunks):
        path = chunk_path(out, k)
        if not path.exists():
            continue
        try:
            meta = pq.read_schema(path).metadata or {}
            rows = pq.read_metadata(path).num_rows
        except Exception:  # unreadable: recompute it
            continue
        if meta.get(FINGERPRINT_KEY, b"").decode() != plan.fingerprint:
            raise ValueError(
                f"{path} belongs to a different campaign spec; use a fresh --out folder"
            )
        if rows == (stop - start) * len(plan.configs):
            done.add(k)
    return done


def assemble(out: Path, plan: Plan):
    """metrics.parquet from the chunk files, in chunk order (a pandas DataFrame)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from flightctl.io import write_atomic

    tables = [pq.read_table(chunk_path(out, k)) for k in range(len(plan.chunks))]
    table = pa.concat_tables(tables)
    table = table.replace_schema_metadata({FINGERPRINT_KEY: plan.fingerprint.encode()})
    write_atomic(Path(out) / "metrics.parquet", _parquet_bytes(table))
    return table.to_pandas()


MANIFEST = "campaign.json"


def _spec_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    keys = sorted(set(a) | set(b))
    out = []
    for k in keys:
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _spec_diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


def check_out_dir(out: Path, spec: CampaignSpec, fingerprint: str, resume: bool) -> None:
    """Refuse to overwrite a campaign, or to resume one from a different spec (ValueError)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a folder")
    manifest = out / MANIFEST
    holds = any((out / n).exists() for n in (MANIFEST, "spec.toml", CHUNK_DIR, "metrics.parquet"))
    if not resume:
        if holds:
            raise ValueError(
                f"{out} already holds a campaign; continue it with --resume or "
                "choose another --out folder"
            )
        return
    if not manifest.exists():
        raise ValueError(
            f"--resume: {out} holds no campaign to resume (no {MANIFEST}); run "
            "without --resume to start one"
        )
    try:
        old = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"--resume: cannot read {manifest}: {exc}") from None
    if old.get("fingerprint") != fingerprint:
        diff = []
        try:
            diff = _spec_diff(load_spec(out / "spec.toml").to_dict(), spec.to_dict())
        except ValueError:
            pass
        what = f" (differs in {', '.join(diff)})" if diff else ""
        raise ValueError(
            f"--resume: {out} holds a campaign from a different spec{what}; "
            "resume it with the spec it was started with, or use another --out"
        )


def versions() -> dict:
    """Versions of Python, the platform and the packages a campaign uses."""
    import platform
    import sys
    from importlib import metadata

    out = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
    }
    import flightctl

    out["flightctl"] = flightctl.__version__
    for pkg in (
        "casadi",
        "numpy",
        "scipy",
        "pandas",
        "pyarrow",
        "dask",
        "distributed",
        "matplotlib",
    ):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    from flightctl.sim.compile import c_compiler

    out["c_compiler"] = c_compiler()
    return out


@dataclass
class CampaignResult:
    """What ``run_campaign`` did."""

    out: Path
    runs: int
    controllers: tuple
    chunks_total: int
    chunks_computed: int
    chunks_reused: int
    wall_time_s: float
    build_time_s: float
    summary: dict
    runs_computed: int = 0
    timings_s: dict = field(default_factory=dict)
    """samples flown in this call (each by every controller)"""

    def to_dict(self) -> dict:
        flown = self.runs_computed * len(self.controllers)
        return {
            "out": str(self.out),
            "runs": self.runs,
            "controllers": list(self.controllers),
            "chunks_total": self.chunks_total,
            "chunks_computed": self.chunks_computed,
            "chunks_reused": self.chunks_reused,
            "wall_time_s": self.wall_time_s,
            "build_time_s": self.build_time_s,
            "runs_computed": self.runs_computed,
            "timings_s": self.timings_s,
            "runs_per_s": (flown / self.wall_time_s if flown and self.wall_time_s else None),
            "summary": self.summary,
        }


def run_campaign(
    spec: CampaignSpec,
    out: str | Path,
    workers: int = 1,
    resume: bool = False,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
    dask_processes: bool = True,
    progress: Callable[[int, int, int], None] | None = None,
    on_chunk: Callable[[int], None] | None = None,
    figures: bool = True,
) -> CampaignResult:
    """Run (or resume) a campaign into folder ``out``; see the module docstring.

    ``backend`` "local" (CasADi threads, ``workers`` of them) or "dask" (``dask_local`` local
    workers, or the cluster at ``scheduler``; ``workers`` threads per task). ``progress(done,
    total, runs_done)`` is called after every chunk; ``on_chunk(k)`` after chunk ``k`` is saved.
    """
    from flightctl.campaigns import results
    from flightctl.io import write_atomic

    require_extra()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be a positive integer, got {workers!r}")
    t0 = time.perf_counter()
    out = Path(out)
    fingerprint = spec.fingerprint()
    check_out_dir(out, spec, fingerprint, resume)
    plan = prepare(spec, fingerprint=fingerprint)  # validates everything before any write
    timings = {"prepare_s": time.perf_counter() - t0}
    if backend not in ("local", "dask"):
        raise ValueError(f"unknown backend {backend!r}: use 'local' or 'dask'")
    # Everything that can refuse the run does so before the first write.
    done = finished_chunks(out, plan) if resume else set()
    cluster = client = None
    if backend == "dask":
        from flightctl.campaigns.dask_backend import open_cluster

        client, cluster = open_cluster(dask_local, scheduler, dask_processes)

    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_atomic(out / "spec.toml", spec.to_toml())
    manifest = {
        "fingerprint": fingerprint,
        "name": spec.name,
        "runs": spec.runs,
        "controllers": list(spec.controllers),
        "chunks": len(plan.chunks),
        "status": "running",
    }
    write_atomic(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    if not (out / "versions.json").exists():  # the record of what made the first chunks
        write_atomic(out / "versions.json", json.dumps(versions(), indent=2) + "\n")
    for stale in (out / CHUNK_DIR).glob(".chunk-*.tmp") if (out / CHUNK_DIR).exists() else ():
        stale.unlink(missing_ok=True)

    pending = [k for k in range(len(plan.chunks)) if k not in done]
    total = len(plan.chunks)
    runs_done = sum(plan.chunks[k][1] - plan.chunks[k][0] for k in done)
    runs_reused = runs_done
    if progress:
        progress(len(done), total, runs_done)
    build = 0.0
    if client is not None and not pending:  # nothing left to fly: release the cluster
        client.close()
        if cluster is not None:
            cluster.close()
    if pending:
        if backend == "local":
            build = warm(plan, workers)
            stream = local_chunks(plan, pending, workers)
        else:
            from flightctl.campaigns.dask_backend import dask_chunks

            stream = dask_chunks(plan, pending, workers, client, cluster)
        finished = len(done)
        t_compute = time.perf_counter()
        try:
            for k, columns in stream:
                write_chunk(out, k, columns, fingerprint)
                finished += 1
                runs_done += plan.chunks[k][1] - plan.chunks[k][0]
                if progress:
                    progress(finished, total, runs_done)
                if on_chunk:
                    on_chunk(k)
        finally:
            close = getattr(stream, "close", None)
            if close:
                close()
        timings["build_s"] = build
        timings["compute_s"] = time.perf_counter() - t_compute
    t_out = time.perf_counter()
    df = assemble(out, plan)
    timings["assemble_s"] = time.perf_counter() - t_out
    t_out = time.perf_counter()
    summary = results.write_summary(out, df, spec, figures=figures)
    timings["summary_and_figures_s"] = time.perf_counter() - t_out
    wall = time.perf_counter() - t0
    manifest.update(
        status="complete",
        wall_time_s=wall,
        build_time_s=build,
        timings_s=timings,
        chunks_computed=len(pending),
        chunks_reused=len(done),
        backend=backend,
        workers=workers,
    )
    write_atomic(out / MANIFEST, json.dumps(manifest, indent=2) + "\n")
    return CampaignResult(
        out=out,
        runs=spec.runs,
        controllers=spec.controllers,
        chunks_total=total,
        chunks_computed=len(pending),
        chunks_reused=len(done),
        wall_time_s=wall,
        build_time_s=build,
        summary=summary,
        runs_computed=spec.runs - runs_reused,
        timings_s=timings,
    )


__all__ = [
    "CampaignResult",
    "METRIC_COLUMNS",
    "Plan",
    "assemble",
    "batched_run",
    "compute_chunk",
    "prepare",
    "run_campaign",
]
