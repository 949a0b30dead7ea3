"""Dask backend: chunks as tasks on a ``LocalCluster`` or an existing cluster.

Every task computes one chunk with ``grid.grid_chunk``: the worker prepares the grid once per
process (trims, structures; ``worker_state``) and builds or loads the same compiled run
function (the disk cache of ``flightctl.sim.compile``; a worker on another machine compiles it
once). Results come back to the client, which writes each chunk atomically as it arrives, so the
numbers and the files are identical to the local backend; a lost worker's task is retried by
Dask, and a lost client continues with a resume.

The experiment travels inside each task (it is small), not as scattered data: when
every worker is lost at once, the nannies of a ``LocalCluster`` restart them and the tasks are
retried, with nothing the cluster could lose. A failure Dask does not recover from is one
``RuntimeError`` line that says to resume. The workers of a ``LocalCluster`` ignore SIGINT: a
Ctrl-C stops the client (one line, the workers are shut down with the cluster) instead of
printing every worker's traceback.

Controllers of your own need nothing on the workers beyond what the client has: a plugin
package's (``flightctl.controllers`` entry points) is found by the worker in its own
environment, and a class registered at run time (by a script, an ``--import``-ed module, a
notebook) travels with each task, pickled by value, and is registered on the worker before
the chunk is flown (``with_controllers``): no ``--preload``.

Requires ``dask[distributed]`` (the optional ``campaign`` extra), imported inside the functions
that use it. Workers of a remote cluster need flightctl (and a C compiler, or they fall back to
the CasADi VM).
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import threading
import uuid
from collections.abc import Iterable, Iterator
from functools import lru_cache

import flightctl.sim.compile as sim_compile
from flightctl.campaigns.batch import BatchCache
from flightctl.campaigns.grid import Experiment, Grid, grid_chunk, prepare
from flightctl.control.registry import adopt, run_time_classes
from flightctl.optional import require
from flightctl.plugins import user_module_names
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
def worker_state(experiment: Experiment, fingerprint: str) -> tuple[Grid, BatchCache]:
    """The grid and the batched functions of an experiment in this worker process: prepared on
    the worker's first task of the experiment, reused by the next ones."""
    return prepare(experiment, fingerprint=fingerprint), BatchCache()


def grid_task(experiment: Experiment, fingerprint: str, k: int, workers: int):
    """A Dask task: chunk ``k``'s columns and the worker's flightctl source digest."""
    grid, cache = worker_state(experiment, fingerprint)
    return k, grid_chunk(grid, k, workers, cache), sim_compile.source_digest()


def with_controllers(classes: bytes, task, *args):
    """A Dask task: ``task(*args)`` after registering ``classes`` (``shipped_controllers``: the
    client's run-time controller classes, pickled) in the worker's registry."""
    import cloudpickle

    adopt(cloudpickle.loads(classes))
    return task(*args)


def shipped_controllers(grid) -> bytes:
    """The controller classes of ``grid`` that a worker cannot find by itself (registered at
    run time in the client), pickled by cloudpickle: by value for a class of ``__main__`` (a
    notebook, a script) or of a module of ``--import``, which a worker cannot import; by
    reference for the others."""
    import cloudpickle

    classes = run_time_classes(cfg.controller.name for cfg in grid.configs.values())
    modules = [sys.modules[n] for n in user_module_names() if n in sys.modules]
    for module in modules:
        cloudpickle.register_pickle_by_value(module)
    try:
        # Pickled here, not by Dask: Dask falls back to cloudpickle only for __main__ objects.
        return cloudpickle.dumps(classes)
    finally:
        for module in modules:
            cloudpickle.unregister_pickle_by_value(module)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored meanwhile (in the main thread): processes started now inherit it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _first_line(exc: BaseException, limit: int = 200) -> str:
    text = (str(exc).strip().splitlines() or [""])[0]
    text = text if len(text) <= limit else text[: limit - 3] + "..."
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def open_cluster(
    dask_local: int | None = None, scheduler: str | None = None, processes: bool = True
):
    """(client, cluster or None), connected before anything is written; one-line errors."""
    check_dask_args(dask_local, scheduler)
    from dask.distributed import Client, LocalCluster

    if dask_local is not None:
        try:
            with _sigint_ignored():  # the worker processes inherit SIG_IGN (see above)
                cluster = LocalCluster(
                    n_workers=dask_local,
                    threads_per_worker=1,
                    processes=processes,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,
                )
        except Exception as exc:  # dask raises many kinds here; all mean "no cluster"
            raise RuntimeError(
                f"dask_local = {dask_local}: cannot start a cluster ({_first_line(exc)})"
            ) from None
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, ValueError, TypeError) as exc:
        raise ValueError(f"scheduler {scheduler}: cannot connect ({exc})") from None


def dask_chunks(
    grid: Grid, pending: Iterable[int], workers: int, client, cluster=None
) -> Iterator[tuple[int, dict]]:
    """Yield ``(k, columns)`` as the chunks of ``grid`` finish on the cluster (any order);
    closes the client (and the cluster) at the end."""
    from dask.distributed import as_completed

    pending = list(pending)
    futures = []
    run_id = uuid.uuid4().hex[:8]  # two identical campaigns on one scheduler must not collide
    try:
        try:
            # The experiment goes with each task (small), not scattered: a cluster that loses
            # every worker at once restarts them and loses nothing (module docstring).
            classes = shipped_controllers(grid)
            futures = [
                client.submit(
                    with_controllers,
                    classes,
                    grid_task,
                    grid.experiment,
                    grid.fingerprint,
                    k,
                    workers,
                    key=f"flightctl-chunk-{grid.fingerprint}-{run_id}-{k}",
                    pure=False,
                )
                for k in pending
            ]
            finished = iter(as_completed(futures))
        except Exception as exc:  # the scheduler went away, ...
            raise RuntimeError(
                f"the cluster failed ({_first_line(exc)}); finished chunks are saved: "
                "continue with --resume"
            ) from None
        mine = sim_compile.source_digest()
        while True:
            try:
                fut = next(finished)
                k, columns, digest = fut.result()
            except StopIteration:
                break
            except Exception as exc:  # KilledWorker, CancelledError, a task's own error
                raise RuntimeError(
                    f"a chunk failed on the cluster ({_first_line(exc)}); finished "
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


__all__ = [
    "check_dask_args",
    "dask_chunks",
    "grid_task",
    "open_cluster",
    "shipped_controllers",
    "with_controllers",
    "worker_state",
]
