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

    plan = _worker_plan(spec, scenario, fingerprint)
    return k, compute_chunk(plan, k, workers)


def dask_chunks(
    plan,
    pending: Iterable[int],
    workers: int = 1,
    dask_local: int | None = None,
    scheduler: str | None = None,
    processes: bool = True,
) -> Iterator[tuple[int, dict]]:
    """Yield ``(k, columns)`` as the chunks finish on the cluster (any order)."""
    import logging

    from dask.distributed import Client, LocalCluster, as_completed

    check_dask_args(dask_local, scheduler)
    pending = list(pending)
    cluster = None
    if dask_local is not None:
        cluster = LocalCluster(
            n_workers=dask_local,
            threads_per_worker=1,
            processes=processes,
            dashboard_address=None,
            silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    else:
        try:
            client = Client(scheduler, timeout="10s")
        except OSError as exc:
            raise ValueError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    futures = []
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
                key=f"flightctl-chunk-{plan.fingerprint}-{k}",
                pure=False,
            )
            for k in pending
        ]
        for fut in as_completed(futures):
            k, columns = fut.result()
            fut.release()
            yield k, columns
    finally:
        for f in futures:
            f.cancel()
        client.close()
        if cluster is not None:
            cluster.close()


__all__ = ["check_dask_args", "dask_chunks"]
