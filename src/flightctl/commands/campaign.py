"""Campaign subcommands: ``campaign example``, ``campaign run`` and ``campaign summarize``.

Thin: parse the flags, load and validate the spec (one-line error, exit 2, nothing written),
call ``flightctl.campaigns.runner.run_campaign`` / ``flightctl.report.campaign.summarize``, print
the answer. The library names a bad value by its field (``campaign.runs``, ``workers``); the
errors of the fields that are flags here are reported under the flag's name (``FLAGS``). A
progress bar goes to stderr only when stderr is a terminal.
"""

from __future__ import annotations

import argparse
import math
import sys
import time

from flightctl.campaigns.runner import run_campaign
from flightctl.campaigns.spec import example_spec, load_spec
from flightctl.commands import UsageError, emit_json
from flightctl.optional import require
from flightctl.report.campaign import summarize, write_figures
from flightctl.validation import ParameterError

FLAGS = {
    "campaign.runs": "--runs",
    "workers": "--workers",
    "dask_local": "--dask-local",
    "scheduler": "--scheduler",
    "out": "--out",
}
"""library field -> the flag of ``campaign run`` that sets it"""


def _positive_int(flag: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
        return value

    parse.__name__ = flag
    return parse


def register(subparsers) -> None:
    """Add the ``campaign`` group to the ``flightctl`` command line."""
    p = subparsers.add_parser(
        "campaign",
        help="Monte Carlo robustness campaigns",
        description="Monte Carlo robustness campaigns: many closed-loop "
        "flights under sampled model errors.",
    )
    sub = p.add_subparsers(
        dest="campaign_command", required=True, parser_class=subparsers._parser_class
    )
    ex = sub.add_parser("example", help="print a commented example spec that runs as it is")
    ex.set_defaults(handler=_example)

    run = sub.add_parser("run", help="run (or --resume) a campaign from a TOML spec")
    run.add_argument("spec", help="campaign spec (.toml); see 'flightctl campaign example'")
    run.add_argument("--out", required=True, help="output folder (created; never overwritten)")
    run.add_argument(
        "--runs", type=_positive_int("--runs"), help="number of samples (overrides campaign.runs)"
    )
    run.add_argument(
        "--workers",
        type=_positive_int("--workers"),
        default=1,
        help="CasADi threads per batch (default 1; with Dask: per task)",
    )
    backend = run.add_mutually_exclusive_group()
    backend.add_argument(
        "--dask-local",
        type=_positive_int("--dask-local"),
        metavar="K",
        help="run on a Dask LocalCluster of K worker processes",
    )
    backend.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on the Dask cluster at ADDRESS (e.g. tcp://host:8786)",
    )
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted campaign in --out (same spec)",
    )
    run.add_argument("--json", action="store_true", help="machine-readable result on stdout")
    run.set_defaults(handler=_run)

    summ = sub.add_parser(
        "summarize",
        help="rebuild summary.json, summary.md and the figures "
        "of a campaign folder from its metrics.parquet",
    )
    summ.add_argument("dir", help="campaign folder")
    summ.add_argument("--json", action="store_true", help="print summary.json on stdout")
    summ.add_argument("--no-figures", action="store_true", help="skip the figures")
    summ.set_defaults(handler=_summarize)


def _example(args) -> int:
    sys.stdout.write(example_spec())
    return 0


class _Progress:
    """A one-line progress bar on stderr (only when stderr is a terminal)."""

    def __init__(self, stream=None, width: int = 30):
        self.stream = stream or sys.stderr
        self.width = width
        self.t0 = time.perf_counter()
        self.start_runs: int | None = None
        self.active = hasattr(self.stream, "isatty") and self.stream.isatty()

    def __call__(self, done: int, total: int, runs: int) -> None:
        if not self.active:
            return
        if self.start_runs is None:
            self.start_runs, self.t0 = runs, time.perf_counter()
        frac = done / total if total else 1.0
        fill = int(round(self.width * frac))
        dt = time.perf_counter() - self.t0
        rate = (runs - self.start_runs) / dt if dt > 0 and runs > self.start_runs else 0.0
        eta = ""
        if 0 < frac < 1 and rate > 0 and done:
            left = (runs / frac - runs) / rate
            eta = f" ETA {left:4.0f} s"
        self.stream.write(
            f"\r[{'#' * fill}{'.' * (self.width - fill)}] {done}/{total} chunks, "
            f"{runs} samples, {rate:.0f} samples/s{eta}   "
        )
        self.stream.flush()

    def close(self) -> None:
        if self.active:
            self.stream.write("\n")
            self.stream.flush()


def _flag_error(exc: ParameterError) -> Exception:
    """``exc`` under the flag's name when its field is one of ``FLAGS``."""
    return UsageError(str(exc.renamed(FLAGS[exc.field]))) if exc.field in FLAGS else exc


def _run(args) -> int:
    if not str(args.spec).endswith(".toml"):
        raise UsageError(
            f"spec {args.spec!r} must be a .toml file (see 'flightctl campaign example')"
        )
    require("pandas", "pyarrow")
    spec = load_spec(args.spec)
    backend = "dask" if (args.dask_local or args.scheduler) else "local"
    progress = _Progress()
    try:
        if args.runs is not None:
            spec = spec.with_runs(args.runs)
        res = run_campaign(
            spec,
            args.out,
            workers=args.workers,
            resume=args.resume,
            backend=backend,
            dask_local=args.dask_local,
            scheduler=args.scheduler,
            progress=progress,
            figures=write_figures,
        )
    except ParameterError as exc:
        progress.close()
        raise _flag_error(exc) from None
    except KeyboardInterrupt:
        progress.close()
        print(
            f"flightctl campaign: interrupted; finished chunks are saved in {args.out}; "
            f"continue with: flightctl campaign run {args.spec} --out {args.out} --resume"
            + (f" --runs {args.runs}" if args.runs else ""),
            file=sys.stderr,
        )
        return 130
    progress.close()
    if args.json:
        emit_json(_clean(res.to_dict()))
        return 0
    _print_result(res)
    return 0


def _clean(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _print_result(res) -> None:
    d = res.to_dict()
    rate = f", {d['runs_per_s']:.1f} runs/s" if d["runs_per_s"] else ""
    print(
        f"campaign: {res.runs} samples x {len(res.controllers)} controllers in "
        f"{res.wall_time_s:.1f} s ({res.chunks_computed} chunks computed, "
        f"{res.chunks_reused} reused{rate})"
    )
    _print_summary(res.summary)
    print(f"results in {res.out}/ (metrics.parquet, summary.json, summary.md, figures/)")


def _print_summary(summary: dict) -> None:
    for c, s in summary["controllers"].items():
        lo, hi = s["divergence_rate_wilson95"]
        m = s["metrics"]

        def q(name, m=m):
            v = m[name]
            return "-" if v["median"] is None else f"{v['median']:.3g}/{v['p95']:.3g}"

        print(
            f"  {c:14s} diverged {s['diverged']}/{s['runs']} "
            f"({100 * s['divergence_rate']:.1f} %, 95 % CI {100 * lo:.1f}-{100 * hi:.1f} %); "
            f"max error median/p95 [deg]: alpha {q('max_abs_error_alpha_deg')}, "
            f"beta {q('max_abs_error_beta_deg')}, phi {q('max_abs_error_phi_deg')}"
        )


def _summarize(args) -> int:
    summary = summarize(args.dir, figures=not args.no_figures)
    if args.json:
        emit_json(_clean(summary))
        return 0
    _print_summary(summary)
    print(
        f"rebuilt {args.dir}/summary.json, summary.md"
        + ("" if args.no_figures else " and figures/")
    )
    return 0
