"""The output folder of ``flightctl checkcase``: our run, the deviations, the figures.

``write_checkcase`` takes the folder as every command does (``flightctl.io.OutputFolder``:
its lock, the owner check, the ``run.json`` manifest listing each file before it is written,
atomic writes) and writes:

* ``run.csv``: our run every 0.1 s under NASA's column names (``time`` first);
* ``deviations.md``: per channel the largest deviation from each reference, when it happens,
  the tolerance then, and whether the channel is within tolerance throughout;
* ``checkcase.json``: the same, with the case, the trim and the verdict, machine-readable;
* ``fig_*.png``: our run over the references with the differences and the tolerance band per
  group of channels, and the ground track.

A run out of tolerance is a finished run (its verdict is the result); the folder is
"complete". An earlier checkcase run in the folder is replaced.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from flightctl.io import OutputFolder, json_text
from flightctl.metrics.checkcase import FLOORS, TIMING_S, Comparison
from flightctl.plots.checkcase import GROUPS, figure_bytes, plot_ground_track, plot_group
from flightctl.sim.checkcase import NESC_COLUMNS, CaseRun

RUN_FILE = "run.csv"
TABLE_FILE = "deviations.md"
JSON_FILE = "checkcase.json"
FIGURE_PREFIX = "fig_"


def run_csv(run: CaseRun) -> str:
    """Our run as CSV text under NASA's column names."""
    names = ["time", *NESC_COLUMNS]
    data = np.column_stack([run.columns[n] for n in names])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.12g")
    return buf.getvalue()


def _g(x: float) -> str:
    return f"{x:.4g}"


def deviations_table(run: CaseRun, comparison: Comparison | None) -> str:
    """The Markdown report: the case, the trim, and the largest deviation per channel against
    each reference."""
    case = run.case
    tr = run.trim
    lines = [
        f"# NASA F-16 check case {case.number}: {case.title}",
        "",
        f"{case.notes}",
        "",
        f"Trim: pitch {tr['pitch_deg']:.6f} deg, elevator {tr['elevator_deg']:.4f} deg, "
        f"throttle {tr['throttle']:.6f}; {tr['keas_kt']:.4f} KEAS. Flown {case.duration_s:g} s "
        f"with RK4 at {case.dt_s:g} s (control law evaluated in every stage).",
        "",
    ]
    traj = run.trajectory
    if traj.diverged:
        lines += [f"**The run failed:** {traj.reason}", ""]
    if comparison is None:
        lines += ["No reference simulations were given: nothing compared.", ""]
        return "\n".join(lines)
    verdict = "PASS" if comparison.passed and not traj.diverged else "FAIL"
    refs = comparison.references
    lines += [
        f"**{verdict}** against {', '.join(refs)} over {comparison.span_s:g} s: tolerance = "
        f"the spread of the references (over +-{TIMING_S * 1e3:g} ms) plus the floor.",
        "",
        "Largest |flightctl - reference| per channel (time of the largest deviation; the "
        "tolerance then). A mark x: out of tolerance at some time.",
        "",
        "| channel | floor | " + " | ".join(refs) + " |",
        "|---|---:|" + "---:|" * len(refs),
    ]
    by = {(r.channel, r.reference): r for r in comparison.results}
    for ch in FLOORS:
        if not any((ch, ref) in by for ref in refs):
            continue
        cells = []
        for ref in refs:
            r = by.get((ch, ref))
            if r is None:
                cells.append("-")
                continue
            mark = "" if r.passed else " x"
            cells.append(
                f"{_g(r.max_deviation)} @ {r.at_s:g} s (tol {_g(r.tolerance_there)}){mark}"
            )
        lines.append(f"| `{ch}` | {FLOORS[ch][0]:g} {FLOORS[ch][1]} | " + " | ".join(cells) + " |")
    lines.append("")
    failures = comparison.failures()
    if failures:
        lines.append("Out of tolerance:")
        for r in failures:
            lines.append(
                f"- `{r.channel}` against {r.reference}: {r.worst_ratio:.2f} x the tolerance "
                f"at {r.worst_ratio_s:g} s"
            )
        lines.append("")
    return "\n".join(lines)


def summary(run: CaseRun, comparison: Comparison | None) -> dict:
    """The machine-readable verdict."""
    traj = run.trajectory
    out = {
        "case": run.case.id,
        "title": run.case.title,
        "duration_s": run.case.duration_s,
        "dt_s": run.case.dt_s,
        "trim": run.trim,
        "diverged": traj.diverged,
        "reason": traj.reason,
        "wall_time_s": traj.wall_time_s,
        "compared": comparison is not None,
    }
    if comparison is not None:
        out.update(
            passed=comparison.passed and not traj.diverged,
            references=list(comparison.references),
            timing_s=TIMING_S,
            floors={k: v[0] for k, v in FLOORS.items()},
            results=[
                {
                    "channel": r.channel,
                    "reference": r.reference,
                    "max_deviation": r.max_deviation,
                    "at_s": r.at_s,
                    "tolerance_there": r.tolerance_there,
                    "worst_ratio": r.worst_ratio,
                    "worst_ratio_s": r.worst_ratio_s,
                    "passed": r.passed,
                }
                for r in comparison.results
            ],
        )
    else:
        out["passed"] = not traj.diverged
    return out


def write_checkcase(
    out: str | Path, run: CaseRun, comparison: Comparison | None, references=(), figures=True
) -> dict:
    """Write the folder ``out`` (see the module docstring); returns ``summary``."""
    out = Path(out)
    result = summary(run, comparison)
    pngs = {}
    if figures:  # drawn before the folder is taken: a failed drawing leaves it as it was
        title = f"NASA case {run.case.number}"
        for group in GROUPS:
            fig = plot_group(run.columns, list(references), group, f"{title}: {group}")
            pngs[f"{FIGURE_PREFIX}{group}.png"] = figure_bytes(fig)
        fig = plot_ground_track(run.columns, list(references), f"{title}: ground track")
        pngs[f"{FIGURE_PREFIX}ground_track.png"] = figure_bytes(fig)
    with OutputFolder(out, "checkcase", replace=True, lock_command=f"checkcase {run.case.id}") as f:
        f.write(RUN_FILE, run_csv(run))
        f.write(TABLE_FILE, deviations_table(run, comparison))
        f.write(JSON_FILE, json_text(result))
        for name, data in pngs.items():
            f.write(name, data)
        f.finish(case=run.case.id, passed=result["passed"])
    return result
