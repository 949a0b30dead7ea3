"""The experiment runner: one for campaigns, leagues and every other grid of the engine.

``run_experiment`` flies an experiment (``flightctl.campaigns.grid``) into a folder:

1. everything that can refuse the run does so before the first write: the spec, the cells'
   trims and commands, the output folder (``check_out_dir``: another command's results, a
   finished run, a resume from another spec or code), the backend;
2. the folder is taken (``flightctl.io.OutputFolder``: locked, one writer at a time, the second
   refused naming the first's PID, also when step 1 found the first's folder half made
   (``flightctl.io.check_unlocked``); checked again under the lock; the manifest written first,
   status "running", before spec.toml and the chunks);
3. the missing chunks are flown (``grid.grid_chunk``: locally, ``workers`` chunks at a time on
   threads of their own, each with its share of ``workers`` CasADi threads; or as Dask tasks,
   ``dask_backend``, ``workers`` CasADi threads per task), each written atomically with its
   checksum as it finishes (``chunks``), so that an interrupted run continues with
   ``resume=True`` recomputing only the chunks that are missing, fail their checksum or hold
   other rows;
4. ``metrics.parquet`` is assembled from the chunks in order (identical to an uninterrupted
   run, whatever the chunking, the workers or the backend: a resumed league equals an
   uninterrupted one), then the kind's results are written (``results(out, metrics, grid)``:
   a campaign's summary, a league's verdicts) and its figures (``figures(out, metrics,
   results)``).

The manifest then says "complete", or "interrupted" / "failed" with the reason. What differs
between kinds is only what ``FolderKind`` says (the command and manifest name, how spec.toml is
read back, the result fields of ``ExperimentResult.to_dict``) and the results writer.
``run_campaign`` is the campaign's kind; the league's is ``flightctl.league.runner``. The
commands fly on every core this process may use by default (``available_cores``).

pandas and pyarrow (the optional ``campaign`` extra) are needed when an experiment runs.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from flightctl.campaigns import dask_backend
from flightctl.campaigns.batch import BatchCache, plans_memory
from flightctl.campaigns.chunks import assemble, finished_chunks, remove_partial, write_chunk
from flightctl.campaigns.grid import (
    Experiment,
    Grid,
    campaign_experiment,
    grid_chunk,
    prepare,
    warm,
)
from flightctl.campaigns.manifest import (
    INTEGRITY,
    MANIFEST,
    SPEC_FILE,
    VERSIONS_FILE,
    check_out_dir,
    versions,
    write_json,
)
from flightctl.campaigns.plan import Plan
from flightctl.campaigns.results import summary_meta, write_summary
from flightctl.campaigns.spec import CampaignSpec, load_spec
from flightctl.display import html_table, record_rows
from flightctl.io import (
    OutputFolder,
    check_output_folder,
    check_unlocked,
    interrupt_behind,
    write_checked,
)
from flightctl.memory import MemoryEstimate, check_memory
from flightctl.optional import require
from flightctl.validation import Interval, Options, check

BACKENDS = ("local", "dask")


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity; the machine's count where that is
    unknown): the default ``workers`` of every command that flies many runs."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # no affinity on this platform
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class FolderKind:
    """What kind of experiment a folder holds: how it is named, read back and reported."""

    command: str
    """the manifest's command ("campaign", "league"), named in refusals"""
    manifest: str
    """the manifest's file name"""
    load: Callable
    """reads the folder's spec.toml back (a resume names the keys that differ)"""
    result_fields: Callable[[dict], dict]
    """the fields of the results that ``ExperimentResult.to_dict`` shows"""
    table: str
    """the spec's table of its chunk_runs and duration_s ("campaign", "league"), named in a
    refusal for memory"""
    duration_table: str
    """the table of its duration_s ("scenario", "league")"""

    def memory_fix(self, spec) -> str:
        """What lowers the memory an experiment of this kind needs."""
        return (
            f"lower {self.table}.chunk_runs (now {spec.chunk_runs}) or the steps of a run "
            f"({self.duration_table}.duration_s, a larger plant.dt_s)"
        )


CAMPAIGN = FolderKind(
    "campaign", MANIFEST, load_spec, lambda results: {"summary": results}, "campaign", "scenario"
)
"""a campaign's folder: campaign.json, its summary"""


def campaign_memory(
    plan: Plan,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
    workers: int = 1,
) -> MemoryEstimate:
    """The memory a campaign's plan needs on this machine (``batch.plans_memory``): its chunks
    in this process, ``workers`` at once, or in each worker of a local Dask cluster. A remote
    cluster's workers are their own (Dask's memory limits): here, only the results are held
    (small)."""
    fix = CAMPAIGN.memory_fix(plan.spec)
    return plans_memory("this campaign", [plan], fix, workers, backend, dask_local, scheduler)


def grid_memory(
    grid: Grid,
    kind: FolderKind,
    workers: int = 1,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
) -> MemoryEstimate:
    """The memory an experiment's grid needs on this machine (``batch.plans_memory`` of its
    flown cells)."""
    plans = [c.plan for c in grid.cells if c.ok]
    fix = kind.memory_fix(grid.spec)
    what = f"this {kind.command}"
    return plans_memory(what, plans, fix, workers, backend, dask_local, scheduler)


@dataclass
class ExperimentResult:
    """What ``run_experiment`` did."""

    out: Path
    command: str
    """the kind ("campaign", "league")"""
    samples: int
    controllers: tuple
    points: tuple
    """the front points every entry flew"""
    cells: int
    cells_flown: int
    chunks_total: int
    chunks_computed: int
    chunks_reused: int
    runs_computed: int
    """runs flown in this call: samples x entries x points x cells"""
    wall_time_s: float
    build_time_s: float
    results: dict
    """the kind's results (a campaign's summary, a league's verdicts)"""
    fields: dict = field(default_factory=dict)
    """the results' fields ``to_dict`` shows (``FolderKind.result_fields``)"""
    timings_s: dict = field(default_factory=dict)
    """wall time of each phase [s]: prepare, build, compute, assemble, results and figures"""
    notes: tuple[str, ...] = ()
    """what the run noticed on the way (damaged chunks recomputed, a stale lock taken over)"""

    @property
    def runs(self) -> int:
        """the samples (a campaign's ``runs``)"""
        return self.samples

    @property
    def summary(self) -> dict:
        """a campaign's summary (``results``)"""
        return self.results

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "command": self.command,
            "runs": self.samples,
            "samples": self.samples,
            "controllers": list(self.controllers),
            "points": list(self.points),
            "cells": self.cells,
            "cells_flown": self.cells_flown,
            "chunks_total": self.chunks_total,
            "chunks_computed": self.chunks_computed,
            "chunks_reused": self.chunks_reused,
            "runs_computed": self.runs_computed,
            "wall_time_s": self.wall_time_s,
            "build_time_s": self.build_time_s,
            "runs_per_s": (
                self.runs_computed / self.wall_time_s
                if self.runs_computed and self.wall_time_s
                else None
            ),
            "timings_s": self.timings_s,
            "notes": list(self.notes),
            **self.fields,
        }

    def _repr_html_(self) -> str:
        """A notebook's view: the folder, the runs and chunks, the timings and notes."""
        return html_table(type(self).__name__, record_rows(self.to_dict()))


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
) -> ExperimentResult:
    """Run (or resume) a campaign into folder ``out``: ``run_experiment`` of its one-cell
    experiment, its summary (summary.json, summary.md) the results; ``figures(out, metrics)``
    (for example ``flightctl.report.campaign.write_figures``) draws its figures, None: none.
    The other arguments are ``run_experiment``'s."""

    def summarize(out_: Path, df, grid: Grid) -> dict:
        return write_summary(out_, df, meta=summary_meta(spec, grid.fingerprint))

    return run_experiment(
        campaign_experiment(spec),
        out,
        CAMPAIGN,
        summarize,
        figures=(lambda out_, df, _: figures(out_, df)) if figures else None,
        workers=workers,
        resume=resume,
        backend=backend,
        dask_local=dask_local,
        scheduler=scheduler,
        dask_processes=dask_processes,
        progress=progress,
        on_chunk=on_chunk,
        notice=notice,
        stop_requested=stop_requested,
        max_memory_gb=max_memory_gb,
    )


def run_experiment(
    experiment: Experiment,
    out: str | Path,
    kind: FolderKind,
    results: Callable[[Path, object, Grid], dict],
    figures: Callable[[Path, object, dict], object] | None = None,
    workers: int = 1,
    resume: bool = False,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
    dask_processes: bool = True,
    progress: Callable[[int, int, int], None] | None = None,
    on_chunk: Callable[[int], None] | None = None,
    notice: Callable[[str], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
    max_memory_gb: float | None = None,
    refine: Callable[[Grid, Path, Callable[[str], None]], Experiment] | None = None,
) -> ExperimentResult:
    """Run (or resume) ``experiment`` into folder ``out``; see the module docstring.

    ``backend`` "local" (``workers`` chunks at a time; the commands give ``available_cores()``)
    or "dask" (``dask_local`` local workers, or the cluster at ``scheduler``; ``workers``
    CasADi threads per task). ``progress(done, total, runs_done)`` is called after every
    chunk (``runs_done``: the samples done, each flown by every entry at every point);
    ``on_chunk(k)`` after chunk ``k`` is saved. ``notice(text)`` hears of a damaged chunk that
    is recomputed and of a stale lock taken over (also in ``ExperimentResult.notes``). Another
    process writing ``out`` is a ``FolderBusy`` (``ValueError``) naming its PID.
    ``stop_requested()`` is True once the caller was asked to stop (a signal): the run stops
    after the chunk in hand (``KeyboardInterrupt``), and an exception raised meanwhile counts
    as the interruption (status "interrupted"). An experiment whose memory estimate
    (``grid_memory``) exceeds the available memory or the budget ``max_memory_gb`` (default
    ``$FLIGHTCTL_MAX_MEMORY_GB``) is refused before any work
    (``flightctl.memory.MemoryBudgetError``, a ``ValueError``). ``refine(grid, out, notice)``
    (a league's tuned fronts: ``flightctl.tuning.fronts.tune_fronts``) runs once the folder
    is taken, before any chunk is looked at, and returns the experiment the chunks fly (its
    own fingerprint theirs; the manifest keeps the spec's, with which a resume is checked)."""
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

    spec = experiment.spec
    fingerprint = experiment.fingerprint()

    def check_folder() -> None:
        check_out_dir(
            out, spec, fingerprint, resume, what=kind.command, manifest_name=kind.manifest,
            load=kind.load,
        )  # fmt: skip

    # Before any work, outside the lock (a refused run leaves the folder as it was, a stale
    # lock too); a folder another writer is making is refused naming it. Again under the lock.
    check_unlocked(out, check_folder)
    try:
        check_output_folder(out)
    except ValueError as exc:
        raise ValueError(f"out: {exc}") from None
    grid = prepare(experiment, fingerprint=fingerprint)  # trims every cell before any write
    if not grid.chunks:
        first = grid.cells[0]
        raise ValueError(
            f"no cell of the {kind.command} can be flown (e.g. {first.scenario} at "
            f"{first.condition.label}: {first.reason})"
        )
    check_memory(grid_memory(grid, kind, workers, backend, dask_local, scheduler), max_memory_gb)
    timings = {"prepare_s": time.perf_counter() - t0}
    cluster = client = None
    if backend == "dask":
        client, cluster = dask_backend.open_cluster(dask_local, scheduler, dask_processes)
    flown = sum(c.ok for c in grid.cells)
    fields = {
        "fingerprint": fingerprint,
        "name": spec.name,
        "runs": experiment.samples,
        "samples": experiment.samples,
        "controllers": list(experiment.controllers),
        "points": list(experiment.points),
        "cells": len(grid.cells),
        "cells_flown": flown,
        "chunks": len(grid.chunks),
        "integrity": INTEGRITY,
        "build": spec.build_info(),
    }

    def check_again() -> None:
        # Under the lock: another writer may have made a run there meanwhile.
        check_folder()
        if resume and not (out / kind.manifest).exists():
            note(f"{out} has no {kind.manifest} (stopped before it was written): resuming from "
                 "its chunks")  # fmt: skip

    try:
        with OutputFolder(
            out,
            kind.command,
            manifest=kind.manifest,
            check=check_again,
            fields=fields,
            discard=False,  # the finished chunks are kept for --resume
            notice=note,
            stop_requested=stop_requested,
            lock_command=f"{kind.command} {spec.name}",
        ) as folder:
            if refine is not None:
                t_refine = time.perf_counter()
                experiment = refine(grid, out, note)
                grid = prepare(experiment, fingerprint=experiment.fingerprint())
                timings["refine_s"] = time.perf_counter() - t_refine
            done = finished_chunks(out, grid, note) if resume else set()
            write_checked(out / SPEC_FILE, spec.to_toml().encode())
            if not (out / VERSIONS_FILE).exists():  # what made the first chunks
                write_json(out / VERSIONS_FILE, versions())
            remove_partial(out)
            pending, build = _fly(
                grid, out, done, workers, backend, client, cluster, progress, on_chunk,
                timings, stop_requested,
            )  # fmt: skip
            client = cluster = None  # the stream closed them
            t_out = time.perf_counter()
            df = assemble(out, grid)
            timings["assemble_s"] = time.perf_counter() - t_out
            t_out = time.perf_counter()
            res = results(out, df, grid)
            if figures:
                figures(out, df, res)
            timings["results_and_figures_s"] = time.perf_counter() - t_out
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
        interrupt = interrupt_behind(exc)
        if interrupt is not None and interrupt is not exc:
            raise interrupt from None
        raise
    return ExperimentResult(
        out=out,
        command=kind.command,
        samples=experiment.samples,
        controllers=experiment.controllers,
        points=experiment.points,
        cells=len(grid.cells),
        cells_flown=flown,
        chunks_total=len(grid.chunks),
        chunks_computed=len(pending),
        chunks_reused=len(done),
        runs_computed=sum(grid.chunk_runs(k) for k in pending),
        wall_time_s=wall,
        build_time_s=build,
        results=res,
        fields=kind.result_fields(res),
        timings_s=timings,
        notes=tuple(notes),
    )


def _close(client, cluster) -> None:
    for thing in (client, cluster):
        if thing is not None:
            try:
                thing.close()
            except Exception:  # closing a broken cluster: nothing more to do
                pass


def local_chunks(
    grid: Grid, pending: Iterable[int], workers: int, cache: BatchCache, threads: int = 1
) -> Iterator[tuple[int, dict]]:
    """Compute ``pending`` chunks in this process: ``workers`` chunks at a time, each on a
    thread of its own with ``threads`` CasADi threads (CasADi releases the GIL while it flies,
    so one chunk's flights overlap another's metrics in Python; the Python around the flights
    runs under ``flightctl.sim.compile.SYMBOLIC``, one chunk at a time, since it may build
    expressions; a chunk's numbers do not depend on it). Yields as they finish."""
    pending = list(pending)
    if workers == 1:
        for k in pending:
            yield k, grid_chunk(grid, k, threads, cache)
        return
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="flightctl-chunk")
    try:
        futures = {pool.submit(grid_chunk, grid, k, threads, cache): k for k in pending}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # the chunks in flight finish first


def _samples(grid: Grid, chunks) -> int:
    return sum(grid.chunks[k][1] - grid.chunks[k][0] for k in chunks)


def _fly(grid, out, done, workers, backend, client, cluster, progress, on_chunk, timings,
         stop_requested):  # fmt: skip
    """Fly and save the chunks not in ``done``; (pending chunk indices, build time [s])."""
    pending = [k for k in range(len(grid.chunks)) if k not in done]
    total = len(grid.chunks)
    samples_done = _samples(grid, done)
    if progress:
        progress(len(done), total, samples_done)
    build = 0.0
    if not pending:  # nothing left to fly: release the cluster
        _close(client, cluster)
        return pending, build
    if backend == "local":
        # Fewer chunks than workers: the chunks share the workers as CasADi threads.
        concurrent = min(workers, len(pending))
        threads = max(1, workers // concurrent)
        cache = BatchCache()
        build = warm(grid, threads, cache)
        stream = local_chunks(grid, pending, concurrent, cache, threads)
    else:
        stream = dask_backend.dask_chunks(grid, pending, workers, client, cluster)
    finished = len(done)
    t_compute = time.perf_counter()
    try:
        for k, columns in stream:
            write_chunk(out, k, columns, grid.fingerprint)
            finished += 1
            samples_done += grid.chunks[k][1] - grid.chunks[k][0]
            if progress:
                progress(finished, total, samples_done)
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


__all__ = [
    "BACKENDS",
    "CAMPAIGN",
    "ExperimentResult",
    "FolderKind",
    "available_cores",
    "campaign_memory",
    "grid_memory",
    "local_chunks",
    "run_campaign",
    "run_experiment",
]
