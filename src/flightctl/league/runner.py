"""League runner: plan every cell, fly the chunks, save each one, assemble, rank, draw.

``run_league`` follows ``flightctl.campaigns.runner.run_campaign`` step by step, on the same
machinery: everything that can refuse the run does so before the first write (the spec, the
cells' trims, the output folder, the backend); the folder is taken
(``flightctl.io.OutputFolder``: locked, checked again under the lock, run.json written first);
the missing chunks are flown (``league.batch.compute_chunk``: locally, ``workers`` chunks at a
time, or as Dask tasks through ``campaigns.dask_backend.dask_chunks``, ``workers`` CasADi
threads per task); every finished chunk is written atomically with its checksum
(``campaigns.chunks.write_chunk``), so that an interrupted league continues with ``resume=True``
recomputing only the chunks that are missing, damaged or hold other rows;
``metrics.parquet`` is assembled from the chunks in order (identical to an uninterrupted run,
``campaigns.chunks.assemble``); then league.json, league.md and figures/heatmap.png. The
folder::

    DIR/run.json          the manifest: command "league", fingerprint, status, chunk counts,
                          timings
    DIR/spec.toml         the spec as run (defaults filled in, paths absolute; its checksum)
    DIR/versions.json     Python, platform and package versions of the first run
    DIR/chunks/           one Parquet file (and its .sha256) per finished chunk
    DIR/metrics.parquet   one row per sample, controller and cell
    DIR/league.json, league.md, figures/heatmap.png

run.json says "running" while it runs, then "complete", or "interrupted" / "failed" with the
reason. pandas and pyarrow (the optional ``campaign`` extra) are needed.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import flightctl.sim.compile as sim_compile
from flightctl.campaigns import dask_backend
from flightctl.campaigns.batch import BatchCache, machine_memory
from flightctl.campaigns.chunks import assemble, finished_chunks, remove_partial, write_chunk
from flightctl.campaigns.manifest import (
    CHUNK_DIR,
    INTEGRITY,
    METRICS_FILE,
    SPEC_FILE,
    VERSIONS_FILE,
    check_out_dir,
    versions,
    write_json,
)
from flightctl.campaigns.runner import BACKENDS, _close
from flightctl.display import html_table, record_rows
from flightctl.io import (
    RUN_MANIFEST,
    OutputFolder,
    check_output_folder,
    interrupt_behind,
    write_checked,
)
from flightctl.league.batch import compute_chunk, warm
from flightctl.league.figures import write_heatmap
from flightctl.league.plan import LeaguePlan, prepare
from flightctl.league.results import write_results
from flightctl.league.spec import LeagueSpec, load_spec
from flightctl.memory import MemoryEstimate, check_memory
from flightctl.optional import require
from flightctl.validation import Interval, Options, check

MANIFEST = RUN_MANIFEST
"""the league folder's manifest (run.json, as every command's but the campaign's)"""
RESULT_FILES = ("league.json", "league.md")


def holds_league(out: Path) -> bool:
    """Folder ``out`` holds (part of) a league (or a campaign: the same files)."""
    return any((Path(out) / n).exists() for n in (MANIFEST, SPEC_FILE, CHUNK_DIR, METRICS_FILE))


def check_league_dir(out: Path, spec: LeagueSpec, fingerprint: str, resume: bool) -> None:
    """Refuse to overwrite a league, or to resume one from a different spec or code (one-line
    ``ValueError`` naming what differs): the campaign's check, for a league."""
    check_out_dir(
        out,
        spec,
        fingerprint,
        resume,
        what="league",
        manifest_name=MANIFEST,
        load=load_spec,
        holds=holds_league,
    )


@dataclass
class LeagueResult:
    """What ``run_league`` did."""

    out: Path
    samples: int
    controllers: tuple
    cells: int
    cells_flown: int
    chunks_total: int
    chunks_computed: int
    chunks_reused: int
    runs_computed: int
    wall_time_s: float
    build_time_s: float
    results: dict
    timings_s: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {
            "out": str(self.out),
            "samples": self.samples,
            "controllers": list(self.controllers),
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
            "overall": self.results["overall"],
            "failed_cells": self.results["failed_cells"],
            "infeasible_cells": self.results.get("infeasible_cells", []),
        }

    def _repr_html_(self) -> str:
        """A notebook's view: the run's counts and timings, then each controller's standing
        (cells won, mean rank, runs failed), best mean rank first."""
        overall = self.results["overall"]
        order = sorted(overall, key=lambda c: overall[c]["mean_rank"] or float("inf"))
        standing = [
            (c, f"won {o['cells_won']} / {o['cells_flown']} cells, mean rank "
                f"{o['mean_rank'] if o['mean_rank'] is None else round(o['mean_rank'], 3)}, "
                f"{o['runs_failed']} / {o['runs']} runs failed")
            for c in order
            for o in (overall[c],)
        ]  # fmt: skip
        return html_table("LeagueResult", record_rows(self.to_dict()) + standing)


def local_chunks(
    plan: LeaguePlan, pending: Iterable[int], workers: int, cache: BatchCache
) -> Iterator[tuple[int, dict]]:
    """Compute ``pending`` chunks in this process: ``workers`` chunks at a time, each on one
    thread (CasADi releases the GIL while it flies, so one chunk's flights overlap another's
    metrics in Python; a chunk's numbers do not depend on it). Yields as they finish."""
    pending = list(pending)
    if workers == 1:
        for k in pending:
            yield k, compute_chunk(plan, k, 1, cache)
        return
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="flightctl-league")
    try:
        futures = {pool.submit(compute_chunk, plan, k, 1, cache): k for k in pending}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)  # the chunks in flight finish first


@lru_cache(maxsize=4)
def worker_state(spec: LeagueSpec, fingerprint: str) -> tuple[LeaguePlan, BatchCache]:
    """The plan and batched functions of a league in this (Dask worker) process: prepared on
    the worker's first task of the league, reused by the next ones."""
    return prepare(spec, fingerprint=fingerprint), BatchCache()


def league_task(spec: LeagueSpec, fingerprint: str, k: int, workers: int):
    """A Dask task: chunk ``k``'s columns and the worker's flightctl source digest."""
    plan, cache = worker_state(spec, fingerprint)
    return k, compute_chunk(plan, k, workers, cache), sim_compile.source_digest()


def run_league(
    spec: LeagueSpec,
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
    notice: Callable[[str], None] | None = None,
    stop_requested: Callable[[], bool] | None = None,
    max_memory_gb: float | None = None,
) -> LeagueResult:
    """Run (or resume) a league into folder ``out``; see the module docstring. The arguments
    are those of ``flightctl.campaigns.runner.run_campaign`` (``progress(done, total,
    samples_done)`` counts the samples of every cell, each flown by every controller);
    ``figures=False`` skips the heat map. A league whose memory estimate (``league_memory``)
    exceeds the available memory or ``max_memory_gb`` is refused before any work."""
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
    check_league_dir(out, spec, fingerprint, resume)
    try:
        check_output_folder(out)
    except ValueError as exc:
        raise ValueError(f"out: {exc}") from None
    plan = prepare(spec, fingerprint=fingerprint)  # trims every cell before any write
    if not plan.chunks:
        first = plan.cells[0]
        raise ValueError(
            f"no cell of the league can be flown (e.g. {first.scenario} at "
            f"{first.condition.label}: {first.reason})"
        )
    check_memory(league_memory(plan, workers, backend, dask_local, scheduler), max_memory_gb)
    timings = {"prepare_s": time.perf_counter() - t0}
    cluster = client = None
    if backend == "dask":
        client, cluster = dask_backend.open_cluster(dask_local, scheduler, dask_processes)
    fields = {
        "fingerprint": fingerprint,
        "name": spec.name,
        "samples": spec.samples,
        "controllers": list(spec.controllers),
        "cells": len(plan.cells),
        "cells_flown": sum(c.ok for c in plan.cells),
        "chunks": len(plan.chunks),
        "integrity": INTEGRITY,
        "build": spec.build_info(),
    }
    try:
        with OutputFolder(
            out,
            "league",
            manifest=MANIFEST,
            check=lambda: check_league_dir(out, spec, fingerprint, resume),
            fields=fields,
            discard=False,  # the finished chunks are kept for --resume
            notice=note,
            stop_requested=stop_requested,
            lock_command=f"league {spec.name}",
        ) as folder:
            done = finished_chunks(out, plan, note) if resume else set()
            write_checked(out / SPEC_FILE, spec.to_toml().encode())
            if not (out / VERSIONS_FILE).exists():
                write_json(out / VERSIONS_FILE, versions())
            remove_partial(out)
            pending, build = _fly(
                plan, out, done, workers, backend, client, cluster, progress, on_chunk,
                timings, stop_requested,
            )  # fmt: skip
            client = cluster = None  # the stream closed them
            t_out = time.perf_counter()
            df = assemble(out, plan)
            timings["assemble_s"] = time.perf_counter() - t_out
            t_out = time.perf_counter()
            results = write_results(out, df, plan)
            if figures:
                write_heatmap(out, results)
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
        interrupt = interrupt_behind(exc)
        if interrupt is not None and interrupt is not exc:
            raise interrupt from None
        raise
    runs = len(spec.controllers)
    computed = sum(plan.chunks[k][1] - plan.chunks[k][0] for k in pending) * runs
    return LeagueResult(
        out=out,
        samples=spec.samples,
        controllers=spec.controllers,
        cells=len(plan.cells),
        cells_flown=sum(c.ok for c in plan.cells),
        chunks_total=len(plan.chunks),
        chunks_computed=len(pending),
        chunks_reused=len(done),
        runs_computed=computed,
        wall_time_s=wall,
        build_time_s=build,
        results=results,
        timings_s=timings,
        notes=tuple(notes),
    )


def league_memory(
    plan: LeaguePlan,
    workers: int = 1,
    backend: str = "local",
    dask_local: int | None = None,
    scheduler: str | None = None,
) -> MemoryEstimate:
    """The memory a league's plan needs on this machine (``campaigns.batch.batch_memory``):
    ``workers`` chunks at once here (``local_chunks``), or one per worker of a local Dask
    cluster; a remote cluster's workers are their own."""
    fix = (
        f"lower league.chunk_runs (now {plan.spec.chunk_runs}) or the steps of a run "
        "(league.duration_s, a larger plant.dt_s)"
    )
    cells = [
        [(cfg, cell.plan.setups[c].steps) for c, cfg in cell.plan.configs.items()]
        for cell in plan.cells
        if cell.ok
    ]
    sizes = {stop - start for start, stop in plan.chunks}
    concurrent = min(int(workers), len(plan.chunks))
    return machine_memory(
        "this league", cells, sizes, fix, backend, dask_local, scheduler, concurrent,
        local_fix=", or fewer --workers",
    )  # fmt: skip


def _fly(plan, out, done, workers, backend, client, cluster, progress, on_chunk, timings,
         stop_requested):  # fmt: skip
    """Fly and save the chunks not in ``done``; (pending chunk indices, build time [s])."""
    pending = [k for k in range(len(plan.chunks)) if k not in done]
    total = len(plan.chunks)
    runs_done = sum(plan.chunks[k][1] - plan.chunks[k][0] for k in done)
    if progress:
        progress(len(done), total, runs_done)
    build = 0.0
    if not pending:
        _close(client, cluster)
        return pending, build
    if backend == "local":
        cache = BatchCache()
        build = warm(plan, 1, cache)  # one CasADi thread per chunk (``local_chunks``)
        stream = local_chunks(plan, pending, workers, cache)
    else:
        task = functools.partial(league_task, plan.spec, plan.fingerprint)
        stream = dask_backend.dask_chunks(plan, pending, workers, client, cluster, task=task)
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
            if stop_requested and stop_requested():
                raise KeyboardInterrupt()
    finally:
        close = getattr(stream, "close", None)
        if close:
            close()
    timings["build_s"] = build
    timings["compute_s"] = time.perf_counter() - t_compute
    return pending, build


__all__ = [
    "MANIFEST",
    "LeagueResult",
    "check_league_dir",
    "holds_league",
    "league_memory",
    "league_task",
    "local_chunks",
    "run_league",
    "worker_state",
]
