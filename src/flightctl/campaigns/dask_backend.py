"""Dask backend: chunks as tasks on a ``LocalCluster`` or an existing cluster.

Every task computes one chunk with ``runner.compute_chunk``: the worker prepares the plan once
per process (trim, structures) and builds or loads the same compiled run function (the disk
cache of ``flightctl.sim.compile``; a worker on another machine compiles it once). Results come
back to the client, which writes each chunk atomically as it arrives, so the numbers and the
files are identical to the local backend; a lost worker's task is retried by Dask, and a lost
client continues with ``--resume``.

Requires ``dask[distributed]`` (the optional ``campaign`` extra), imported only here. Workers of
a remote cluster need flightctl (and a C compiler, or they fall back to the CasADi VM).
"""

from __future__ import annotations

import threading
from collections.abc import Iterable, Iterator

_PLANS: dict = {}
_PLAN_LOCK = threading.Lock()


def check_dask_args(dask_local: int | None, scheduler: str | None) -> None:
    """One-line ``ValueError`` for bad backend options or a missing dask."""
    if (dask_local is None) == (scheduler is None):
        raise ValueError(
            "the dask backend needs exactly one of --dask-local K or --scheduler ADDRESS"
        )
    if dask_local is not None and (
        isinstance(dask_local, bool) or not isinstance(dask_local, int) or dask_local < 1
    ):
        raise ValueError(f"--dask-local must be a positive number of workers, got {dask_local!r}")
    if scheduler is not None and (not isinstance(scheduler, str) or not scheduler.strip()):
        raise ValueError("--scheduler needs an address such as tcp://10.0.0.5:8786")
    try:
        import dask.distributed  # noqa: F401
    except ModuleNotFoundError:
        raise ValueError(
            "the dask backend needs dask[distributed] (the optional 'campaign' "
            "extra): pip install 'flightctl[campaign]'"
        ) from None


def _worker_plan(spec, scenario, fingerprint):
    from flightctl.campaigns.runner import prepare

    with _PLAN_LOCK:
        plan = _PLANS.get(fingerprint)
        if plan is None:
            plan = prepare(spec, scenario=scenario, fingerprint=fingerprint)
            _PLANS[fingerprint] = plan
        return plan


def _task(spec, scenario, fingerprint, k, workers):
    """A Dask task: chunk ``k``'s columns."""
    from flightctl.campaigns.runner import compute_chunk
    from flightctl.sim.compile import source_digest

    plan = _worker_plan(spec, scenario, fingerprint)
    return k, compute_chunk(plan, k, workers), source_digest()


def open_cluster(
    dask_local: int | None = None, scheduler: str | None = None, processes: bool = True
):
    """(client, cluster or None), connected before anything is written; one-line errors."""
    import logging

    from dask.distributed import Client, LocalCluster

    check_dask_args(dask_local, scheduler)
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
                f"--dask-local {dask_local}: cannot start a cluster ({exc})"
            ) from None
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"--scheduler {scheduler}: cannot connect ({exc})") from None


def dask_chunks(
    plan, pending: Iterable[int], workers: int, client, cluster=None
) -> Iterator[tuple[int, dict]]:
    """Yield ``(k, columns)`` as the chunks finish on the cluster (any order); closes the
    client (and the cluster) at the end."""
    import uuid

    from dask.distributed import as_completed

    from flightctl.sim.compile import source_digest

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
        mine = source_digest()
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


__all__ = ["check_dask_args", "dask_chunks", "open_cluster"]
