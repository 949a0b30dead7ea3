"""The ``league`` command: ``flightctl league --spec LEAGUE.toml --out DIR`` and ``league
example``.

Thin: parse the flags, load and validate the spec (one-line error, exit 2, nothing written),
call ``flightctl.league.runner.run_league``, print the ranking. A progress bar goes to stderr
only when stderr is a terminal and ``--json`` is not given. The library is imported inside the
handlers (start-up time: see ``flightctl.commands``).
"""

from __future__ import annotations

import math
import sys

from flightctl.commands import (
    UsageError,
    check_out_folder,
    emit_json,
    flag_error,
    interrupt_for,
    load_spec_arg,
    positive_int,
    print_example,
    stop_requested,
    stopped,
)
from flightctl.io import json_safe
from flightctl.progress import ChunkProgress

FLAGS = {
    "league.samples": "--samples",
    "workers": "--workers",
    "dask_local": "--dask-local",
    "scheduler": "--scheduler",
    "out": "--out",
}
"""library field -> the flag that sets it"""


def build(name: str, p) -> None:
    """Fill in the parser of the ``league`` command."""
    p.description = (
        "The controller league: every controller of the spec flies every scenario at every "
        "point of a flight-condition grid, from a fresh trim, under sampled uncertainty, on "
        "the campaign machinery (same determinism, chunks, checksums, --resume and Dask "
        "backends). Writes league.md, league.json, figures/heatmap.png and metrics.parquet "
        "into --out. 'flightctl league example' prints the default league's spec."
    )
    p.add_argument(
        "action",
        nargs="?",
        choices=("example",),
        help="'example': print the default league's spec (TOML) and exit",
    )
    p.add_argument("--spec", help="league spec (.toml); see 'flightctl league example'")
    p.add_argument("--out", help="output folder (new or empty; never overwritten)")
    p.add_argument(
        "--samples", type=positive_int, help="samples per cell (overrides league.samples)"
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=1,
        help="CasADi threads per batch (default 1; with Dask: per task)",
    )
    backend = p.add_mutually_exclusive_group()
    backend.add_argument(
        "--dask-local",
        type=positive_int,
        metavar="K",
        help="run on a Dask LocalCluster of K worker processes",
    )
    backend.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on the Dask cluster at ADDRESS"
    )
    p.add_argument("--resume", action="store_true", help="continue an interrupted league in --out")
    p.add_argument("--no-figures", action="store_true", help="skip the heat map")
    p.add_argument("--json", action="store_true", help="machine-readable result on stdout")
    p.set_defaults(handler=_handle)


def _handle(args) -> int:
    if args.action == "example":
        extra = [f for f, v in (("--spec", args.spec), ("--out", args.out)) if v is not None]
        if extra:
            raise UsageError(f"'league example' takes no {' or '.join(extra)}")
        return _example(args)
    if args.spec is None or args.out is None:
        missing = " and ".join(
            f for f, v in (("--spec", args.spec), ("--out", args.out)) if v is None
        )
        raise UsageError(f"give {missing} (or 'flightctl league example' for a spec)")
    return _run(args)


def _example(args) -> int:
    from flightctl.league.spec import example_spec

    return print_example(example_spec(), "default_league.toml", args.json)


def _load(args):
    from flightctl.league.spec import load_spec

    samples = args.samples
    return load_spec_arg(
        args.spec,
        "--spec",
        load_spec,
        "flightctl league example",
        FLAGS,
        None if samples is None else (lambda spec: spec.with_samples(samples)),
    )


def _run(args) -> int:
    from flightctl.validation import ParameterError

    spec = _load(args)
    if args.scheduler is not None and not args.scheduler.strip():
        raise UsageError("--scheduler must be an address such as tcp://10.0.0.5:8786; got ''")
    # Writable; what it holds is the library's check (before any work, naming it).
    check_out_folder(args.out, "--out")
    from flightctl.optional import require

    require("pandas", "pyarrow")
    from flightctl.league.runner import run_league

    backend = "dask" if (args.dask_local is not None or args.scheduler is not None) else "local"
    progress = ChunkProgress("league", active=not args.json)

    def note(text: str) -> None:
        progress.erase()
        print(f"flightctl league: note: {text}", file=sys.stderr, flush=True)

    try:
        res = run_league(
            spec,
            args.out,
            workers=args.workers,
            resume=args.resume,
            backend=backend,
            dask_local=args.dask_local,
            scheduler=args.scheduler,
            progress=progress,
            figures=not args.no_figures,
            notice=note,
            stop_requested=stop_requested,
        )
    except BaseException as exc:
        progress.erase()
        signum = interrupt_for(exc)
        if signum is None:
            if isinstance(exc, ParameterError):
                raise flag_error(exc, FLAGS) from None
            raise
        resume = f"flightctl league --spec {args.spec} --out {args.out} --resume" + (
            f" --samples {args.samples}" if args.samples else ""
        )
        return stopped(signum, "league", args.out, resume)
    progress.close()
    if args.json:
        emit_json(json_safe(res.to_dict()))
        return 0
    _print(res)
    return 0


def _print(res) -> None:
    d = res.to_dict()
    rep = res.results["report"]
    rate = f", {d['runs_per_s']:.0f} runs/s" if d["runs_per_s"] else ""
    print(
        f"league: {len(res.controllers)} controllers x {res.cells} cells ({res.cells_flown} "
        f"flown) x {res.samples} samples in {res.wall_time_s:.1f} s ({res.chunks_computed} "
        f"chunks computed, {res.chunks_reused} reused{rate})"
    )
    print(f"  ranking by {rep['statistic']} {rep['metric']} (cells won / failed, mean rank):")
    overall = res.results["overall"]
    for c in sorted(overall, key=lambda c: overall[c]["mean_rank"] or math.inf):
        o = overall[c]
        rank = "-" if o["mean_rank"] is None else f"{o['mean_rank']:.2f}"
        print(
            f"    {c:18s} won {o['cells_won']:3d} / {o['cells_flown']}, failed "
            f"{o['cells_failed']:3d}, mean rank {rank}"
        )
    failed = res.results["failed_cells"]
    if failed:
        print(f"  {len(failed)} failed (cell, controller) pairs: see league.md")
    infeasible = res.results.get("infeasible_cells", [])
    if infeasible:
        print(f"  {len(infeasible)} infeasible tasks (no aircraft could fly them): see league.md")
    print(f"results in {res.out}/ (league.md, league.json, figures/heatmap.png, metrics.parquet)")
