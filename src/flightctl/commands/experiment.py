"""What the commands that fly an experiment share: ``campaign run`` and ``league``.

``add_run_flags`` adds their flags (``--workers``, default every core this process may use;
``--dask-local`` or ``--scheduler``; ``--resume``; ``--json``); ``fly`` runs the library's
runner with a progress bar on stderr (only on a terminal and without ``--json``), its notes as
lines ``flightctl <command>: note: ...``, and a stop signal reported in one line that says how
to continue (exit code 128 + the signal). The library is imported inside (start-up time).
"""

from __future__ import annotations

import sys

from flightctl.commands import (
    UsageError,
    flag_error,
    interrupt_for,
    positive_int,
    stop_requested,
    stopped,
)

RUN_FLAGS = {
    "workers": "--workers",
    "dask_local": "--dask-local",
    "scheduler": "--scheduler",
    "out": "--out",
}
"""library field -> the flag that sets it, for every command that flies an experiment"""


def add_run_flags(p, what: str) -> None:
    """The flags of a command that flies an experiment (``what``: "campaign", "league")."""
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="chunks flown at once, one CasADi thread each (default: every core this process "
        "may use; with Dask: CasADi threads per task)",
    )
    backend = p.add_mutually_exclusive_group()
    backend.add_argument(
        "--dask-local",
        type=positive_int,
        metavar="K",
        help="run on a Dask LocalCluster of K worker processes",
    )
    backend.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster at ADDRESS (e.g. tcp://host:8786)",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help=f"continue an interrupted {what} in --out (same spec)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable result on stdout")


def fly(args, command: str, what: str, run, flags: dict, resume: str):
    """``run(**backend arguments)`` with the progress bar and the signals handled: (result,
    None), or (None, exit code) when a stop signal ended it (its finished chunks kept; the line
    says to continue with ``resume``). ``command`` names the notes ("campaign run"), ``what``
    the stopped run ("campaign"); the library's errors about a field of ``flags`` are reported
    under the flag's name."""
    from flightctl.campaigns.runner import available_cores
    from flightctl.progress import ChunkProgress
    from flightctl.validation import ParameterError

    if args.scheduler is not None and not args.scheduler.strip():
        raise UsageError("--scheduler must be an address such as tcp://10.0.0.5:8786; got ''")
    backend = "dask" if (args.dask_local is not None or args.scheduler is not None) else "local"
    progress = ChunkProgress(what, active=not args.json)

    def note(text: str) -> None:
        progress.erase()
        print(f"flightctl {command}: note: {text}", file=sys.stderr, flush=True)

    try:
        res = run(
            workers=available_cores() if args.workers is None else args.workers,
            resume=args.resume,
            backend=backend,
            dask_local=args.dask_local,
            scheduler=args.scheduler,
            progress=progress,
            notice=note,
            stop_requested=stop_requested,
        )
    except BaseException as exc:
        progress.erase()
        signum = interrupt_for(exc)  # Ctrl-C or SIGTERM, however it surfaced
        if signum is None:
            if isinstance(exc, ParameterError):
                raise flag_error(exc, flags) from None
            raise
        return None, stopped(signum, what, args.out, resume)
    progress.close()
    return res, None


__all__ = ["RUN_FLAGS", "add_run_flags", "fly"]
