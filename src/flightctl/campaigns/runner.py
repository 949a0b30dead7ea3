"""Campaign runner: plan, fly the chunks, save each one, assemble, summarise.

``run_campaign`` checks everything that can refuse the run before the first write (the spec's
plan, the output folder, the backend), takes the folder (``flightctl.io.OutputFolder``: locked,
one writer at a time, the second refused naming the first's PID; checked again under the lock;
campaign.json written first, before spec.toml and the chunks), then flies the missing chunks
(``batch.compute_chunk``: locally on CasADi threads, or as Dask tasks, ``dask_backend``),
writes each finished chunk atomically with its checksum (``chunks``), so that an interrupted
campaign continues with ``resume=True`` recomputing only the chunks that are missing, fail
their checksum or hold other samples, assembles ``metrics.parquet`` from the chunks in order
(identical to an uninterrupted run) and writes the summary (``results``). campaign.json says
"running" while it runs, then "complete", or "interrupted" / "failed" with the reason. Figures
are the report layer's: pass ``figures=flightctl.report.campaign.write_figures``.

pandas and pyarrow (the optional ``campaign`` extra) are needed when a campaign runs.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from flightctl.campaigns import dask_backend
from flightctl.campaigns.batch import BatchCache, compute_chunk, plan_memory, warm
from flightctl.campaigns.chunks import assemble, finished_chunks, remove_partial, write_chunk
from flightctl.campaigns.manifest import (
    INTEGRITY,
    MANIFEST,
    SPEC_FILE,
    VERSIONS_FILE,
    check_out_dir,
    versions,
    write_json,
)
from flightctl.campaigns.plan import Plan, prepare
from flightctl.campaigns.results import summary_meta, write_summary
from flightctl.campaigns.spec import CampaignSpec
from flightctl.display import html_table, record_rows
from flightctl.io import OutputFolder, check_output_folder, interrupt_behind, write_checked
from flightctl.memory import MemoryEstimate, check_memory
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
    notes: tuple[str, ...] = ()
    """what the run noticed on the way (damaged chunks recomputed, a stale lock taken over)"""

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
            "notes": list(self.notes),
            "summary": self.summary,
        }

    def _repr_html_(self) -> str:
        """A notebook's view: the folder, the runs and chunks, the timings and notes."""
        return html_table("CampaignResult", record_rows(self.to_dict()))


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
    notice: Callable[[str], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
    max_memory_gb: float | None = None,
) -> CampaignResult:
    """Run (or resume) a campaign into folder ``out``; see the module docstring.

    ``backend`` "local" (CasADi threads, ``workers`` of them) or "dask" (``dask_local`` local
    workers, or the cluster at ``scheduler``; ``workers`` threads per task). ``progress(done,
    total, runs_done)`` is called after every chunk; ``on_chunk(k)`` after chunk ``k`` is saved;
    ``figures(out, metrics)`` once the summary is written (``metrics``: the pandas table), for
    example ``flightctl.report.campaign.write_figures``; None: no figures. ``notice(text)``
    hears of a damaged chunk that is recomputed and of a stale lock taken over (also in
    ``CampaignResult.notes``). Another process writing ``out`` is a ``FolderBusy``
    (``ValueError``) naming its PID. ``stop_requested()`` is True once the caller was asked to
    stop (a signal): the run stops after the chunk in hand (``KeyboardInterrupt``), and an
    exception raised meanwhile counts as the interruption (status "interrupted").
    A campaign whose memory estimate (``campaign_memory``) exceeds the available memory or the
    budget ``max_memory_gb`` (default ``$FLIGHTCTL_MAX_MEMORY_GB``) is refused before any work
    (``flightctl.memory.MemoryBudgetError``, a ``ValueError``).
    """
    require("pandas", "pyarrow")
    check("workers", workers, Interval(int, 1, None))
    check("backend", backend, Options(BACKENDS))
    t0 = time.perf_counter()
    out = Path(out)
    notes: list[str] = []

    def note(text: str) -> None:
        notes.append(text)
        if notice:
            notice(text)

    fingerprint = spec.fingerprint()
    check_out_dir(out, spec, fingerprint, resume)
    try:
        check_output_folder(out)
    except ValueError as exc:
        raise ValueError(f"out: {exc}") from None
    plan = prepare(spec, fingerprint=fingerprint)  # validates everything before any write
    check_memory(campaign_memory(plan, backend, dask_local, scheduler), max_memory_gb)
    timings = {"prepare_s": time.perf_counter() - t0}
    # Everything that can refuse the run does so before the first write.
    cluster = client = None
    if backend == "dask":
        client, cluster = dask_backend.open_cluster(dask_local, scheduler, dask_processes)
    fields = {
        "fingerprint": fingerprint,
        "name": spec.name,
        "runs": spec.runs,
        "controllers": list(spec.controllers),
        "chunks": len(plan.chunks),
        "integrity": INTEGRITY,
        "build": spec.build_info(),
    }
    try:
        with OutputFolder(
            out,
            "campaign",
            manifest=MANIFEST,
            check=lambda: _check_again(out, spec, fingerprint, resume, note),
            fields=fields,
            discard=False,  # the finished chunks are kept for --resume
            notice=note,
            stop_requested=stop_requested,
            lock_command=f"campaign run {spec.name}",
        ) as folder:
            done = finished_chunks(out, plan, note) if resume else set()
            write_checked(out / SPEC_FILE, spec.to_toml().encode())
            if not (out / VERSIONS_FILE).exists():  # what made the first chunks
                write_json(out / VERSIONS_FILE, versions())
            remove_partial(out)
            pending, build = _fly(
                plan,
                out,
                done,
                workers,
                backend,
                client,
                cluster,
                progress,
                on_chunk,
                timings,
                stop_requested,
            )
            client = cluster = None  # the stream closed them
            t_out = time.perf_counter()
            df = assemble(out, plan)
            timings["assemble_s"] = time.perf_counter() - t_out
            t_out = time.perf_counter()
            summary = write_summary(out, df, meta=summary_meta(spec, fingerprint))
            if figures:
                figures(out, df)
            timings["summary_and_figures_s"] = time.perf_counter() - t_out
            wall = time.perf_counter() - t0
            folder.finish(
                wall_time_s=wall,
                build_time_s=build,
                timings_s=timings,
                chunks_computed=len(pending),
                chunks_reused=len(done),
                backend=backend,
                workers=workers,
                **({"notes": notes} if notes else {}),
            )
    except BaseException as exc:
        _close(client, cluster)
        # Ctrl-C or SIGTERM raised while CasADi called back into Python can arrive wrapped in
        # a SystemError ("... returned a result with an exception set"): unwrap it.
        interrupt = _interrupt_of(exc)
        if interrupt is not None and interrupt is not exc:
            raise interrupt from None
        raise
    runs_reused = sum(plan.chunks[k][1] - plan.chunks[k][0] for k in done)
    return CampaignResult(
        out=out,
        runs=spec.runs,
        controllers=spec.controllers,
        chunks_total=len(plan.chunks),
        chunks_computed=len(pending),
        chunks_reused=len(done),
        wall_time_s=wall,
        build_time_s=build,
        summary=summary,
        runs_computed=spec.runs - runs_reused,
        timings_s=timings,
        notes=tuple(notes),
    )


def campaign_memory(
    plan: Plan, backend: str = "local", dask_local: int | None = None, scheduler: str | None = None
) -> MemoryEstimate:
    """The memory a campaign's plan needs on this machine (``batch.plan_memory``): its chunks in
    this process, or in each worker of a local Dask cluster. A remote cluster's workers are
    their own (Dask's memory limits): here, only the results are held (small)."""
    fix = (
        f"lower campaign.chunk_runs (now {plan.spec.chunk_runs}) or the steps of a run "
        "(scenario.duration_s, a larger plant.dt_s)"
    )
    return plan_memory(plan, fix, backend, dask_local, scheduler)


def _check_again(out: Path, spec, fingerprint: str, resume: bool, note) -> None:
    """Under the lock, the folder's check again (another writer may have made a campaign there
    meanwhile); a resume of a folder with no manifest is told (its chunks are verified one by
    one)."""
    check_out_dir(out, spec, fingerprint, resume)
    if resume and not (out / MANIFEST).exists():
        note(f"{out} has no {MANIFEST} (stopped before it was written): resuming from its chunks")


_interrupt_of = interrupt_behind
"""the interrupt behind an exception (``flightctl.io.interrupt_behind``)"""


def _close(client, cluster) -> None:
    for thing in (client, cluster):
        if thing is not None:
            try:
                thing.close()
            except Exception:  # closing a broken cluster: nothing more to do
                pass


def _fly(
    plan, out, done, workers, backend, client, cluster, progress, on_chunk, timings, stop_requested
):
    """Fly and save the chunks not in ``done``; (pending chunk indices, build time [s])."""
    pending = [k for k in range(len(plan.chunks)) if k not in done]
    total = len(plan.chunks)
    runs_done = sum(plan.chunks[k][1] - plan.chunks[k][0] for k in done)
    if progress:
        progress(len(done), total, runs_done)
    build = 0.0
    if not pending:  # nothing left to fly: release the cluster
        _close(client, cluster)
        return pending, build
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
            write_chunk(out, k, columns, plan.fingerprint)
            finished += 1
            runs_done += plan.chunks[k][1] - plan.chunks[k][0]
            if progress:
                progress(finished, total, runs_done)
            if on_chunk:
                on_chunk(k)
            if stop_requested and stop_requested():  # a signal whose exception was lost
                raise KeyboardInterrupt()
    finally:
        close = getattr(stream, "close", None)
        if close:
            close()
    timings["build_s"] = build
    timings["compute_s"] = time.perf_counter() - t_compute
    return pending, build


__all__ = ["BACKENDS", "CampaignResult", "campaign_memory", "local_chunks", "run_campaign"]
