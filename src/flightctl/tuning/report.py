"""What a tuning writes: gains.toml, history.csv, convergence.png, report.md, result.json.

The convergence figure is drawn on its own Agg canvas (``flightctl.figure.Figure``: the user's
pyplot backend and state are never touched). The files go into
a folder the tuning holds (``flightctl.io.OutputFolder``: locked, its manifest run.json saying
whether the run finished), each written atomically, gains.toml last: a run that stops on the
way (a full disk) leaves no gain file, and its other files are removed. A tuning in which no
iterate met the bounds writes no gains.toml at all: history.csv, convergence.png, result.json
and a report.md that says so, and run.json marks it "failed" with the reason.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import flightctl.figure as flightctl_figure
from flightctl.control.gain_file import gains_toml
from flightctl.io import OutputFolder, json_safe
from flightctl.tuning.compare import paired
from flightctl.tuning.solver import FEASIBILITY_TOL, TuningResult
from flightctl.tuning.validate import Validation

HISTORY_COLUMNS = (
    "iteration",
    "evaluations",
    "wall_s",
    "objective",
    "objective_rel",
    "grad_norm",
    "projected_grad_norm",
    "rms_rate_dps",
    "effort_limit_dps",
    "max_deflection_frac",
    "feasible",
)
"""history.csv: these columns, then one ``gain_<name>`` column per tuned gain"""

REPORT_METRICS = (
    ("max_abs_error_alpha_deg", "max abs alpha error [deg]"),
    ("max_abs_error_beta_deg", "max abs beta error [deg]"),
    ("max_abs_error_phi_deg", "max abs phi error [deg]"),
    ("rms_error_phi_deg", "rms phi error [deg]"),
    ("rms_surface_rate_dps", "RMS surface rate [deg/s]"),
    ("max_deflection_frac", "max abs deflection / limit"),
    ("cost", "cost J"),
)


def history_csv(result: TuningResult) -> str:
    """The iteration history as CSV text."""
    tuned = result.problem.tuned
    lines = [",".join((*HISTORY_COLUMNS, *(f"gain_{n}" for n in tuned)))]
    for h in result.history:
        cells = [_cell(h[c]) for c in HISTORY_COLUMNS]
        cells += [_cell(h["gains"][n]) for n in tuned]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def _cell(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def convergence_png(result: TuningResult) -> bytes:
    """The convergence figure (objective, gradient norm, effort against iteration) as PNG."""
    fig = flightctl_figure.Figure(figsize=(9.0, 3.2), dpi=100)
    h = result.history
    it = [r["iteration"] for r in h]
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.semilogy(it, [r["objective_rel"] for r in h], "o-", ms=3)
    ax1.set_xlabel("iteration")
    ax1.set_ylabel("objective / start")
    ax1.set_title(f"{result.problem.cfg.controller.name}: {result.problem.objective}")
    ax2.semilogy(
        it, [max(r["grad_norm"], 1e-300) for r in h], "o-", ms=3, color="C1", label="objective"
    )
    ax2.semilogy(
        it,
        [max(r["projected_grad_norm"], 1e-300) for r in h],
        "s--",
        ms=3,
        color="C3",
        label="projected on the active bounds",
    )
    ax2.set_xlabel("iteration")
    ax2.set_ylabel("|gradient| (log gains)")
    ax2.legend(fontsize=7)
    ax3.plot(it, [r["rms_rate_dps"] for r in h], "o-", ms=3, color="C2", label="training set")
    ax3.axhline(result.effort_limit_dps, color="k", ls="--", lw=1, label="bound")
    ax3.set_xlabel("iteration")
    ax3.set_ylabel("RMS surface rate [deg/s]")
    ax3.legend(fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _f(v, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{digits}g}"


def validation_table(before: Validation, after: Validation) -> str:
    """Median and 95th percentile of each metric, start against tuned gains (Markdown)."""
    lines = [
        "| metric | start median | tuned median | start p95 | tuned p95 |",
        "|---|---:|---:|---:|---:|",
    ]
    for key, label in REPORT_METRICS:
        lines.append(
            f"| {label} | {_f(before.quantile(key, 0.5))} | {_f(after.quantile(key, 0.5))} | "
            f"{_f(before.quantile(key, 0.95))} | {_f(after.quantile(key, 0.95))} |"
        )
    lines.append(
        f"| diverged runs | {int(before.diverged.sum())} of {before.size} | "
        f"{int(after.diverged.sum())} of {after.size} | | |"
    )
    return "\n".join(lines)


def paired_table(rows: list[dict], a_label: str, b_label: str) -> str:
    """Paired statistics (``compare.paired``) as a Markdown table."""
    lines = [
        f"| metric | samples | median {a_label} | median {b_label} | median ratio "
        f"{a_label}/{b_label} (95 % CI) | p95 ratio (95 % CI) | {a_label} lower on | "
        "Wilcoxon p |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if "median_a" not in r:
            continue
        lo, hi = r["median_ratio_ci95"]
        plo, phi = r["p95_ratio_ci95"]
        lines.append(
            f"| {r['metric']} | {r['samples']} | {_f(r['median_a'])} | {_f(r['median_b'])} | "
            f"{_f(r['median_ratio'], 4)} ({_f(lo, 4)}-{_f(hi, 4)}) | {_f(r['p95_ratio'], 4)} "
            f"({_f(plo, 4)}-{_f(phi, 4)}) | {100 * r['fraction_a_lower']:.1f} % | "
            f"{_f(r['wilcoxon_p'], 2)} |"
        )
    return "\n".join(lines)


def report_md(
    result: TuningResult,
    before: Validation,
    after: Validation,
    source: str,
    train_seed: int,
) -> str:
    """The tuning report (Markdown)."""
    p = result.problem
    name = p.cfg.controller.name
    lines = [
        f"# Tuning of `{name}`",
        "",
        f"Objective **{p.objective}** of the run cost over **{result.samples}** training samples "
        f"of `{source}` (seed {train_seed}); validation on **{before.size}** other samples "
        f"(seed {before.seed}). Solver: SciPy SLSQP with the exact gradients (reverse-mode AD "
        f"through the compiled run): {result.iterations} iterations, {result.evaluations} "
        f"evaluations of all training samples, {result.wall_s:.1f} s. {result.message}.",
        "",
        "## Constraints and cost",
        "",
        f"- Bound on the RMS surface-command rate over the training set: "
        f"**{result.effort_limit_dps:.4g} deg/s** (start {result.effort_start_dps:.4g}, "
        f"tuned {result.effort_final_dps:.6g}; met to a relative {FEASIBILITY_TOL:g}).",
        f"- Bound on the largest |deflection| / position limit on every training sample: "
        f"{p.max_deflection_frac:g} (on a smooth upper bound of it, met to a relative "
        f"{FEASIBILITY_TOL:g}); tuned: {result.deflection_final_frac:.3g}.",
        f"- Cost weights: `{json.dumps(p.weights.to_dict(), allow_nan=False)}`.",
        "",
        "## Gains",
        "",
        "| gain | start | tuned | bounds |",
        "|---|---:|---:|---|",
    ]
    bounds = dict(zip(p.tuned, zip(p.lower, p.upper)))
    for g in p.cfg.gain_names():
        b = bounds.get(g)
        btxt = f"[{b[0]:.4g}, {b[1]:.4g}]" if b else "fixed"
        lines.append(f"| {g} | {result.start_gains[g]:.6g} | {result.gains[g]:.6g} | {btxt} |")
    lines += [
        "",
        "## Training objective",
        "",
        f"{result.objective_start:.6g} at the start, {result.objective_final:.6g} tuned "
        f"({100 * (result.objective_final / result.objective_start - 1):+.1f} %).",
        "",
        "![convergence](convergence.png)",
        "",
        "## Validation: start against tuned gains",
        "",
        validation_table(before, after),
        "",
        "Paired, sample by sample (only samples both completed):",
        "",
        paired_table(
            [paired(after, before, m) for m, _ in REPORT_METRICS if m != "cost"]
            + [paired(after, before, "cost")],
            "tuned",
            "start",
        ),
        "",
        "Files: `gains.toml` (for `flightctl simulate --gains`, campaign specs), `history.csv` "
        "(objective, gradient norm, effort and gains per iteration), `convergence.png`, "
        "`result.json`.",
        "",
    ]
    return "\n".join(lines)


def infeasible_report_md(result: TuningResult, source: str, train_seed: int) -> str:
    """The report of a tuning in which no iterate met the bounds (Markdown)."""
    p = result.problem
    lines = [
        f"# Tuning of `{p.cfg.controller.name}`: no gains meet the bound",
        "",
        f"No gains meet the bound: {result.reason}. Nothing was written as tuned gains (no "
        f"`gains.toml`), and nothing was validated.",
        "",
        f"Objective **{p.objective}** over **{result.samples}** training samples of `{source}` "
        f"(seed {train_seed}); SciPy SLSQP: {result.iterations} iterations, "
        f"{result.evaluations} evaluations, {result.wall_s:.1f} s. {result.message}.",
        "",
        f"- Bound on the RMS surface-command rate over the training set: "
        f"{result.effort_limit_dps:.4g} deg/s; the start's {result.effort_start_dps:.4g}, the "
        f"lowest any iterate reached {result.effort_best_dps:.4g}.",
        f"- Bound on the largest |deflection| / position limit: {p.max_deflection_frac:g}.",
        "- What to try: a looser `--max-rms-surface-rate-dps`, more `--max-iter`, or start gains "
        "(`--gains`) nearer the bound.",
        "",
        "![convergence](convergence.png)",
        "",
        "Files: `history.csv` (every iterate, with `feasible`), `convergence.png`, `result.json`.",
        "",
    ]
    return "\n".join(lines)


def gains_file_text(result: TuningResult, source: str) -> str:
    """gains.toml: every gain of the loop after tuning (``flightctl simulate --gains``); its
    header states the effort and deflection the gains have on the training set, next to the
    bounds they meet."""
    if not result.feasible or result.gains is None:
        raise ValueError(f"no gains meet the bound: {result.reason}")
    p = result.problem
    comment = (
        f"flightctl tune: {p.cfg.controller.name}, objective {p.objective}, "
        f"{result.samples} training samples of {source};\n"
        f"RMS surface rate {result.effort_final_dps:.6g} deg/s over the training set (bound "
        f"{result.effort_limit_dps:.6g});\n"
        f"largest |deflection| / limit {result.deflection_final_frac:.4g} (bound "
        f"{p.max_deflection_frac:g})"
    )
    return gains_toml(result.gains, p.cfg.controller.name, comment)


def write_outputs(
    out: str | Path | OutputFolder,
    result: TuningResult,
    before: Validation | None,
    after: Validation | None,
    source: str,
    train_seed: int,
) -> list[Path]:
    """Write every output file of a tuning into ``out`` (an ``OutputFolder`` the caller holds,
    or a folder, then held for the writes: new, empty or an unfinished tuning's); returns the
    paths. gains.toml comes last, and only when an iterate met the bounds (``before`` and
    ``after`` are then the validations of the start and tuned gains); otherwise the folder's
    run is marked "failed" with the reason."""
    if not isinstance(out, OutputFolder):
        with OutputFolder(out, "tune") as folder:
            return write_outputs(folder, result, before, after, source, train_seed)
    doc = {
        **result.to_dict(),
        "history": result.history,
        "validation_start": before.summary() if before is not None else None,
        "validation_tuned": after.summary() if after is not None else None,
        "source": source,
        "train_seed": train_seed,
    }
    files = {
        "history.csv": history_csv(result),
        "convergence.png": convergence_png(result),
        "report.md": report_md(result, before, after, source, train_seed)
        if result.feasible
        else infeasible_report_md(result, source, train_seed),
        "result.json": json.dumps(json_safe(doc), indent=2, allow_nan=False) + "\n",
    }
    if result.feasible:
        files["gains.toml"] = gains_file_text(result, source)  # last: all or nothing
    paths = [out.write(name, data) for name, data in files.items()]
    if not result.feasible:
        out.fail(f"no gains meet the bound: {result.reason}")
    return paths


__all__ = [
    "HISTORY_COLUMNS",
    "convergence_png",
    "gains_file_text",
    "history_csv",
    "infeasible_report_md",
    "paired_table",
    "report_md",
    "validation_table",
    "write_outputs",
]
