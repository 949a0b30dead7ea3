"""Dask backend: chunks as tasks on a ``LocalCluster`` or an existing cluster.

Every task computes one chunk with ``batch.compute_chunk``: the worker prepares the plan once
per process (trim, structures; ``worker_state``) and builds or loads the same compiled run
function (the disk cache of ``flightctl.sim.compile``; a worker on another machine compiles it
once). Results come back to the client, which writes each chunk atomically as it arrives, so the
numbers and the files are identical to the local backend; a lost worker's task is retried by
Dask, and a lost client continues with a resume.

Requires ``dask[distributed]`` (the optional ``campaign`` extra), imported inside the functions
that use it. Workers of a remote cluster need flightctl (and a C compiler, or they fall back to
the CasADi VM).
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Iterable, Iterator
from functools import lru_cache

import flightctl.sim.compile as sim_compile
from flightctl.campaigns.batch import BatchCache, compute_chunk
from flightctl.campaigns.plan import Plan, prepare
from flightctl.campaigns.spec import CampaignSpec
from flightctl.optional import require
from flightctl.sim.scenario import Scenario
from flightctl.validation import Interval, String, check, fail


def check_dask_args(dask_local: int | None, scheduler: str | None) -> None:
    """One-line ``ValueError`` for bad backend options or a missing dask."""
    if (dask_local is None) == (scheduler is None):
        fail(
            "dask_local, scheduler",
            "exactly one given (a local cluster, or the address of one)",
            "both" if dask_local is not None else "neither",
        )
    if dask_local is not None:
        check("dask_local", dask_local, Interval(int, 1, None))
    if scheduler is not None:
        check("scheduler", scheduler, String(what="an address such as tcp://10.0.0.5:8786"))
    require("dask.distributed", purpose="the dask backend")


@lru_cache(maxsize=4)
def worker_state(
    spec: CampaignSpec, scenario: Scenario, fingerprint: str
) -> tuple[Plan, BatchCache]:
    """The plan and the batched functions of a campaign in this worker process: prepared on
    the worker's first task of the campaign, reused by the next ones."""
    return prepare(spec, scenario=scenario, fingerprint=fingerprint), BatchCache()


def _task(spec, scenario, fingerprint, k, workers):
    """A Dask task: chunk ``k``'s columns."""
    plan, cache = worker_state(spec, scenario, fingerprint)
    return k, compute_chunk(plan, k, workers, cache), sim_compile.source_digest()


def open_cluster(
    dask_local: int | None = None, scheduler: str | None = None, processes: bool = True
):
    """(client, cluster or None), connected before anything is written; one-line errors."""
    check_dask_args(dask_local, scheduler)
    from dask.distributed import Client, LocalCluster

    if dask_local is not None:
        try:
            cluster = LocalCluster(
                n_workers=dask_local,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
        except Exception as exc:  # dask raises many kinds here; all mean "no cluster"
            raise RuntimeError(
                f"dask_local = {dask_local}: cannot start a cluster ({exc})"
            ) from None
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"scheduler {scheduler}: cannot connect ({exc})") from None


def dask_chunks(
    plan: Plan, pending: Iterable[int], workers: int, client, cluster=None
) -> Iterator[tuple[int, dict]]:
    """Yield ``(k, columns)`` as the chunks finish on the cluster (any order); closes the
    client (and the cluster) at the end."""
    from dask.distributed import as_completed

    pending = list(pending)
    futures = []
    run_id = uuid.uuid4().hex[:8]  # two identical campaigns on one scheduler must not collide
    try:
        spec_f, scen_f = client.scatter([plan.spec, plan.scenario], broadcast=True)
        futures = [
            client.submit(
                _task,
                spec_f,
                scen_f,
                plan.fingerprint,
                k,
                workers,
                key=f"flightctl-chunk-{plan.fingerprint}-{run_id}-{k}",
                pure=False,
            )
            for k in pending
        ]
        mine = sim_compile.source_digest()
        for fut in as_completed(futures):
            try:
                k, columns, digest = fut.result()
            except Exception as exc:  # KilledWorker, CancelledError, a task's own error
                raise RuntimeError(
                    f"a chunk failed on the cluster ({type(exc).__name__}: {exc}); finished "
                    "chunks are saved: continue with --resume"
                ) from None
            if digest != mine:
                raise RuntimeError(
                    f"a worker runs different flightctl code (source {digest}, client {mine}): "
                    "install the same version on every worker"
                )
            fut.release()
            yield k, columns
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["check_dask_args", "dask_chunks", "open_cluster", "worker_state"]
