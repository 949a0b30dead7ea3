"""Campaign subcommands: ``campaign example``, ``check``, ``run`` and ``summarize``.

Thin: parse the flags, load and validate the spec (one-line error, exit 2, nothing written),
call ``flightctl.campaigns.runner.run_campaign`` / ``flightctl.report.campaign.summarize``, print
the answer. The library names a bad value by its field (``campaign.runs``, ``workers``); the
errors of the fields that are flags here are reported under the flag's name (``FLAGS``). A
progress bar goes to stderr only when stderr is a terminal, and is erased before the result or
an error. Notes of the library (a damaged chunk recomputed, a stale lock taken over) are lines
``flightctl campaign run: note: ...`` on stderr.

The library is imported inside the handlers (start-up time: see ``flightctl.commands``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from flightctl.commands import (
    UsageError,
    check_out_folder,
    emit_json,
    load_spec_arg,
    positive_int,
    print_example,
)
from flightctl.commands.experiment import RUN_FLAGS, add_run_flags, fly
from flightctl.io import json_safe

FLAGS = {"campaign.runs": "--runs", **RUN_FLAGS}
"""library field -> the flag of ``campaign run`` that sets it"""


def build(name: str, p) -> None:
    """Fill in the parser of the ``campaign`` group."""
    p.description = (
        "Monte Carlo robustness campaigns: many closed-loop flights under sampled model "
        "errors. 'campaign example' prints a spec that runs as it is; 'campaign check' "
        "validates a spec without flying; 'campaign run' flies it into a folder (one writer "
        "at a time; every chunk checksummed; --resume continues); 'campaign summarize' "
        "verifies the folder and rebuilds its summary and figures."
    )
    sub = p.add_subparsers(
        dest="campaign_command", required=True, parser_class=type(p), metavar="SUBCOMMAND"
    )
    ex = sub.add_parser(
        "example",
        help="print a commented example spec that runs as it is",
        description="Print a commented campaign spec (TOML) that runs as it is: save it, edit "
        "it, run it with 'flightctl campaign run FILE.toml --out DIR'.",
    )
    ex.add_argument(
        "--json",
        action="store_true",
        help="print {text, spec}: the spec's text and its tables as JSON",
    )
    ex.set_defaults(handler=_example)

    chk = sub.add_parser(
        "check",
        help="validate a spec and show the plan, without flying or writing anything",
        description="Validate a campaign spec as 'campaign run' does (every key, the trim, "
        "the command envelope, the memory it needs) and show what it would fly; nothing is "
        "flown or written. Exit code 0 for a valid spec, 2 otherwise.",
    )
    chk.add_argument("spec", help="campaign spec (.toml); see 'flightctl campaign example'")
    chk.add_argument(
        "--runs", type=positive_int, help="number of samples (overrides campaign.runs)"
    )
    chk.add_argument("--json", action="store_true", help="machine-readable plan on stdout")
    chk.set_defaults(handler=_check)

    run = sub.add_parser(
        "run",
        help="run (or --resume) a campaign from a TOML spec",
        description="Fly a campaign into --out: a new or empty folder (or, with --resume, "
        "the folder of an interrupted campaign of the same spec and code). The folder is "
        "locked while the campaign writes; chunks carry checksums, and a damaged chunk is "
        "named and recomputed on --resume.",
    )
    run.add_argument("spec", help="campaign spec (.toml); see 'flightctl campaign example'")
    run.add_argument("--out", required=True, help="output folder (new or empty; never overwritten)")
    run.add_argument(
        "--runs", type=positive_int, help="number of samples (overrides campaign.runs)"
    )
    add_run_flags(run, "campaign")
    run.add_argument(
        "--no-figures",
        action="store_true",
        help="skip the figures ('campaign summarize' draws them later)",
    )
    run.add_argument(
        "--acmi-samples",
        type=int,
        default=0,
        metavar="K",
        help="after the campaign, re-fly its K worst runs (diverged first, earliest first; "
        "then the largest max |tracking error| over alpha, beta, phi) and write each as a "
        "Tacview replay DIR/acmi/<sample>_<controller>.acmi (default 0: none)",
    )
    run.set_defaults(handler=_run)

    summ = sub.add_parser(
        "summarize",
        help="verify a campaign folder and rebuild summary.json, summary.md and the figures",
        description="Verify the checksums of a finished campaign folder (every chunk and "
        "metrics.parquet; a damaged file is named in one line, exit code 1) and rebuild "
        "summary.json, summary.md, the figures and report.html (interactive, offline) from "
        "its metrics.parquet.",
    )
    summ.add_argument("dir", help="campaign folder")
    summ.add_argument("--json", action="store_true", help="print summary.json on stdout")
    summ.add_argument("--no-figures", action="store_true", help="skip the figures and report.html")
    summ.set_defaults(handler=_summarize)


def _example(args) -> int:
    from flightctl.campaigns.spec import example_spec

    return print_example(example_spec(), "campaign_example.toml", args.json)


def _load(args):
    """The spec of ``args.spec`` (with ``--runs``), validated; one-line errors."""
    from flightctl.campaigns.spec import load_spec

    runs = args.runs
    return load_spec_arg(
        args.spec,
        "spec",
        load_spec,
        "flightctl campaign example",
        FLAGS,
        None if runs is None else (lambda spec: spec.with_runs(runs)),
    )


def _check(args) -> int:
    from flightctl.campaigns.plan import prepare
    from flightctl.campaigns.runner import available_cores, campaign_memory
    from flightctl.campaigns.sampling import varying_columns
    from flightctl.memory import check_memory, gb

    spec = _load(args)
    plan = prepare(spec)
    at_once = min(available_cores(), len(plan.chunks))  # 'campaign run' flies them so
    memory = campaign_memory(plan, workers=at_once)
    check_memory(memory)
    steps = {c: s.steps for c, s in plan.setups.items()}
    report = {
        "valid": True,
        "name": spec.name,
        "samples": spec.runs,
        "controllers": list(spec.controllers),
        "runs": spec.runs * len(spec.controllers),
        "chunks": len(plan.chunks),
        "chunk_runs": spec.chunk_runs,
        "steps_per_run": steps,
        "dt_s": spec.dt_s,
        "varying_parameters": varying_columns(spec),
        "fingerprint": plan.fingerprint,
        "memory_bytes": memory.total,
    }
    if args.json:
        emit_json(report)
        return 0
    print(
        f"{args.spec}: valid. {spec.runs} samples x {len(spec.controllers)} controllers "
        f"({', '.join(spec.controllers)}) in {len(plan.chunks)} chunks of up to "
        f"{spec.chunk_runs}; {max(steps.values())} steps of {spec.dt_s * 1e3:g} ms per run"
    )
    varying = report["varying_parameters"]
    print(f"  varying: {', '.join(varying) if varying else 'nothing (every sample is nominal)'}")
    at = "one chunk at a time" if at_once == 1 else f"{at_once} chunks at a time"
    print(f"  memory: about {gb(memory.total)} at the peak (local run, {at})")
    return 0


def _run(args) -> int:
    from flightctl.optional import require

    spec = _load(args)
    total_runs = spec.runs * len(spec.controllers)
    if not 0 <= args.acmi_samples <= total_runs:
        raise UsageError(
            f"--acmi-samples must be 0..{total_runs} (the campaign's {spec.runs} samples x "
            f"{len(spec.controllers)} controllers), got {args.acmi_samples}"
        )
    # The folder: writable; new or empty, or (--resume) the campaign's: the library's check
    # (``campaigns.manifest.check_out_dir``) refuses it before any work, naming what it holds.
    check_out_folder(args.out, "--out")
    if args.acmi_samples:  # the replays' folder too, before the campaign is flown
        check_out_folder(Path(args.out) / "acmi", "--acmi-samples (its folder DIR/acmi)")
    require("pandas", "pyarrow")
    from flightctl.campaigns.runner import run_campaign
    from flightctl.report.campaign import write_figures

    resume = f"flightctl campaign run {args.spec} --out {args.out} --resume" + (
        f" --runs {args.runs}" if args.runs else ""
    )

    def run(**backend):
        figures = None if args.no_figures else write_figures
        return run_campaign(spec, args.out, figures=figures, **backend)

    res, code = fly(args, "campaign run", "campaign", run, FLAGS, resume)
    if res is None:
        return code
    replays = _write_replays(spec, res.out, args.acmi_samples) if args.acmi_samples else []
    if args.json:
        emit_json(json_safe({**res.to_dict(), "acmi": replays}))
        return 0
    _print_result(res)
    if replays:
        what = "the worst run" if len(replays) == 1 else f"the {len(replays)} worst runs"
        print(f"replays (Tacview ACMI) of {what} in {res.out}/acmi/:")
        for r in replays:
            print(f"  {r['file']}: {r['why']}")
    return 0


def _write_replays(spec, out, k: int) -> list[dict]:
    """Re-fly the ``k`` worst runs of the finished campaign in ``out`` and write each as
    ``out/acmi/<sample>_<controller>.acmi`` (under the folder's lock); what was written."""
    import pandas as pd

    from flightctl.campaigns.manifest import METRICS_FILE
    from flightctl.campaigns.plan import prepare
    from flightctl.campaigns.replay import refly, worst_runs
    from flightctl.io import FolderLock
    from flightctl.report.acmi import write_acmi

    metrics = pd.read_parquet(out / METRICS_FILE)
    plan = prepare(spec)
    written = []
    with FolderLock(out, command=f"campaign run {spec.name} (replays)"):
        for sample, controller in worst_runs(metrics, k, spec.controllers):
            traj = refly(plan, sample, controller)
            name = f"{sample}_{controller}.acmi"
            write_acmi(
                out / "acmi" / name,
                [(traj, f"{controller} #{sample}")],
                title=f"campaign {spec.name}: sample {sample}, {controller}",
            )
            row = metrics[(metrics["sample"] == sample) & (metrics["controller"] == controller)]
            errors = {
                c: float(row[f"max_abs_error_{c}_deg"].iloc[0]) for c in ("alpha", "beta", "phi")
            }
            why = (
                traj.reason
                if traj.diverged
                else "max |error| " + ", ".join(f"{c} {v:.3g} deg" for c, v in errors.items())
            )
            written.append(
                {"file": f"acmi/{name}", "sample": sample, "controller": controller, "why": why}
            )
    return written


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


def _pct(v) -> str:
    return "-" if v is None else f"{100 * v:.1f}"


def _print_summary(summary: dict) -> None:
    for c, s in summary["controllers"].items():
        lo, hi = s["divergence_rate_wilson95"]
        m = s["metrics"]

        def q(name, m=m):
            v = m[name]
            return "-" if v["median"] is None else f"{v['median']:.3g}/{v['p95']:.3g}"

        print(
            f"  {c:14s} diverged {s['diverged']}/{s['runs']} "
            f"({_pct(s['divergence_rate'])} %, 95 % CI {_pct(lo)}-{_pct(hi)} %); "
            f"max error median/p95 [deg]: alpha {q('max_abs_error_alpha_deg')}, "
            f"beta {q('max_abs_error_beta_deg')}, phi {q('max_abs_error_phi_deg')}"
        )
    for note in summary.get("notes", []):
        print(f"  note: {note}")


def _summarize(args) -> int:
    from flightctl.optional import require

    require("pandas", "pyarrow")
    from flightctl.report.campaign import summarize

    def note(text: str) -> None:
        print(f"flightctl campaign summarize: note: {text}", file=sys.stderr, flush=True)

    summary = summarize(args.dir, figures=not args.no_figures, notice=note)
    if args.json:
        emit_json(json_safe(summary))
        return 0
    _print_summary(summary)
    print(
        f"verified and rebuilt {args.dir}/summary.json, summary.md"
        + ("" if args.no_figures else ", figures/ and report.html")
    )
    return 0
