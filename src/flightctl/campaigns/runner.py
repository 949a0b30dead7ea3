"""Campaign runner: plan, fly the chunks, save each one, assemble, summarise.

``run_campaign`` checks everything that can refuse the run before the first write (the spec's
plan, the output folder, the backend), then flies the missing chunks (``batch.compute_chunk``:
locally on CasADi threads, or as Dask tasks, ``dask_backend``), writes each finished chunk
atomically (``chunks``), so that an interrupted campaign continues with ``resume=True``
recomputing only the chunks that are missing, assembles ``metrics.parquet`` from the chunks in
order (identical to an uninterrupted run) and writes the summary (``results``). Figures are the
report layer's: pass ``figures=flightctl.report.campaign.write_figures``.

pandas and pyarrow (the optional ``campaign`` extra) are needed when a campaign runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from flightctl.campaigns import dask_backend
from flightctl.campaigns.batch import BatchCache, compute_chunk, warm
from flightctl.campaigns.chunks import assemble, finished_chunks, remove_partial, write_chunk
from flightctl.campaigns.manifest import (
    MANIFEST,
    SPEC_FILE,
    VERSIONS_FILE,
    check_out_dir,
    versions,
    write_json,
)
from flightctl.campaigns.plan import Plan, prepare
from flightctl.campaigns.results import write_summary
from flightctl.campaigns.spec import CampaignSpec
from flightctl.io import write_atomic
from flightctl.optional import require
from flightctl.validation import Interval, Options, check

BACKENDS = ("local", "dask")


def local_chunks(
    plan: Plan, pending: Iterable[int], workers: int, cache: BatchCache
) -> Iterator[tuple[int, dict]]:
    """Compute ``pending`` chunks in this process (CasADi threads), in order."""
    for k in pending:
        yield k, compute_chunk(plan, k, workers, cache)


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
    """samples flown in this call (each by every controller)"""
    timings_s: dict = field(default_factory=dict)
    """wall time of each phase [s]: prepare, build, compute, assemble, summary and figures"""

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
    figures: Callable[[Path, object], object] | None = None,
) -> CampaignResult:
    """Run (or resume) a campaign into folder ``out``; see the module docstring.

    ``backend`` "local" (CasADi threads, ``workers`` of them) or "dask" (``dask_local`` local
    workers, or the cluster at ``scheduler``; ``workers`` threads per task). ``progress(done,
    total, runs_done)`` is called after every chunk; ``on_chunk(k)`` after chunk ``k`` is saved;
    ``figures(out, metrics)`` once the summary is written (``metrics``: the pandas table), for
    example ``flightctl.report.campaign.write_figures``; None: no figures.
    """
    require("pandas", "pyarrow")
    check("workers", workers, Interval(int, 1, None))
    check("backend", backend, Options(BACKENDS))
    t0 = time.perf_counter()
    out = Path(out)
    fingerprint = spec.fingerprint()
    check_out_dir(out, spec, fingerprint, resume)
    plan = prepare(spec, fingerprint=fingerprint)  # validates everything before any write
    timings = {"prepare_s": time.perf_counter() - t0}
    # Everything that can refuse the run does so before the first write.
    done = finished_chunks(out, plan) if resume else set()
    cluster = client = None
    if backend == "dask":
        client, cluster = dask_backend.open_cluster(dask_local, scheduler, dask_processes)

    out.mkdir(parents=True, exist_ok=True)
    if not resume:
        write_atomic(out / SPEC_FILE, spec.to_toml())
    manifest = {
        "fingerprint": fingerprint,
        "name": spec.name,
        "runs": spec.runs,
        "controllers": list(spec.controllers),
        "chunks": len(plan.chunks),
        "status": "running",
    }
    write_json(out / MANIFEST, manifest)
    if not (out / VERSIONS_FILE).exists():  # the record of what made the first chunks
        write_json(out / VERSIONS_FILE, versions())
    remove_partial(out)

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
            cache = BatchCache()
            build = warm(plan, workers, cache)
            stream = local_chunks(plan, pending, workers, cache)
        else:
            stream = dask_backend.dask_chunks(plan, pending, workers, client, cluster)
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
    summary = write_summary(out, df, spec)
    if figures:
        figures(out, df)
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
    write_json(out / MANIFEST, manifest)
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


__all__ = ["BACKENDS", "CampaignResult", "local_chunks", "run_campaign"]
