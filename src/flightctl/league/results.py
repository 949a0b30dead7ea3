"""League results: per-cell statistics, paired comparisons, rankings and the failed cells.

For every cell (scenario x condition) and controller: the number of runs; how many failed (a
run fails when it diverged or left the flight envelope, ``flightctl.metrics.performance``) and
the failure rate with its 95 % Wilson interval; the controller **fails the cell** when its
failure rate exceeds ``league.max_failure_rate``; the failure reasons (counted, numbers
replaced by ``#``); and the median, mean and 95th percentile (numpy's linear interpolation) of
the metrics over the runs that did **not diverge** (a diverged run's metrics stop at the
divergence; a run that left the envelope was flown to the end and keeps its numbers). The
cell's **value** for a controller is the report statistic of the report metric; the **best**
controller of a cell has the lowest value among those that do not fail it. ``paired``:
``flightctl.campaigns.stats.paired_summary`` on the cell's samples that every controller
completed (the same sampled uncertainty flown by each).

Over the league, per controller: cells won, cells failed, the mean rank (by value within each
flown cell; a controller that fails a cell, or has no value in it, ranks last there) and the
median of its values. ``failed_cells`` lists every (cell, controller) that failed and every
cell that could not be flown, with the reasons; ``infeasible_cells`` every cell whose task no
aircraft could fly (``flightctl.sim.feasibility``: not flown, counted against no controller).
Each cell that was judged carries its ``feasibility`` (what its task demands: alpha, Nz, roll
acceleration, speed and altitude of the ideal flight).

With a failures axis, ``by_failure`` sums, per failure case and controller, the runs and the
failed runs over the case's flown cells: which controllers survive which failures.

``write_results`` writes league.json and league.md; the heat map is ``league.figures``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from flightctl.campaigns.stats import finite_or_none, paired_summary, wilson_interval
from flightctl.io import json_safe, json_text, write_atomic
from flightctl.league.plan import LeaguePlan

SUMMARY_METRICS = (
    "rms_norm_error_deg",
    "max_norm_error_deg",
    "max_abs_error_alpha_deg",
    "max_abs_error_beta_deg",
    "max_abs_error_phi_deg",
    "overshoot_alpha_pct",
    "overshoot_phi_pct",
    "settling_alpha_s",
    "settling_phi_s",
    "rms_surface_rate_dps",
    "time_at_limit_s",
    "nz_max_g",
    "min_speed_fps",
)
"""the metrics summarised per cell and controller (and the report metric)"""
PAIRED_METRICS = ("rms_norm_error_deg", "max_norm_error_deg", "rms_surface_rate_dps")
"""compared sample by sample per cell (and the report metric)"""


def _statistic(values: np.ndarray, statistic: str) -> float:
    v = values[~np.isnan(values)]
    if not v.size:
        return math.nan
    if statistic == "median":
        return float(np.median(v))
    if statistic == "mean":
        return float(np.mean(v))
    with np.errstate(invalid="ignore"):  # inf (a step that never settled) is a value here
        q = float(np.percentile(v, 95))
    return math.inf if math.isnan(q) else q


def _quantiles(values: np.ndarray) -> dict:
    return {s: finite_or_none(_statistic(values, s)) for s in ("median", "mean", "p95")}


_MEASURED = re.compile(r"[-+]?\d+\.\d+(?:e[-+]?\d+)?|(?<=fell to )\d+")
"""the measured values in a divergence reason (they vary from run to run; the limits they are
compared with do not)"""


def failure_key(row) -> str:
    """A failed run's reason with its measured values replaced by ``#`` (so that like reasons
    count together): "diverged: ..." or "left the envelope (the limits broken)"."""
    if row["diverged"]:
        return "diverged: " + _MEASURED.sub("#", str(row["reason"]).split(": ", 1)[-1])
    return f"left the envelope ({row['envelope_limits_violated']})"


def _measured(row) -> list[float]:
    if not row["diverged"]:
        return []
    return [float(v) for v in _MEASURED.findall(str(row["reason"]).split(": ", 1)[-1])]


def _with_ranges(key: str, values: list[list[float]]) -> str:
    """``key`` with each ``#`` replaced by the range its runs measured ("32.1 to 45.3", or the
    one value), so a reason reads "beta = 31.2 to 40.5 deg left ...", never "beta = # deg"."""
    columns = list(zip(*values)) if values and all(len(v) == key.count("#") for v in values) else []
    if not columns:
        return key
    parts = key.split("#")
    out = parts[0]
    for col, rest in zip(columns, parts[1:]):
        lo, hi = min(col), max(col)
        out += f"{lo:.4g}" if lo == hi else f"{lo:.4g} to {hi:.4g}"
        out += rest
    return out


def _cell_controller(d, statistic: str, metric: str, max_rate: float) -> dict:
    n = int(len(d))
    failed = d["failed"].astype(bool)
    diverged = d["diverged"].astype(bool)
    k = int(failed.sum())
    lo, hi = wilson_interval(k, n)
    good = d[~diverged]
    metrics = {
        m: _quantiles(good[m].to_numpy(dtype=float))
        for m in dict.fromkeys((metric, *SUMMARY_METRICS))
    }
    counts: dict[str, int] = {}
    measured: dict[str, list[list[float]]] = {}
    for _, row in d[failed].iterrows():
        key = failure_key(row)
        counts[key] = counts.get(key, 0) + 1
        measured.setdefault(key, []).append(_measured(row))
    reasons = {_with_ranges(k, measured[k]): n for k, n in counts.items()}
    rate = k / n if n else math.nan
    value = _statistic(good[metric].to_numpy(dtype=float), statistic)
    return {
        "runs": n,
        "failed": k,
        "diverged": int(diverged.sum()),
        "left_envelope": int((~d["envelope_ok"].astype(bool)).sum()),
        "speed_lost_to_autothrottle": int(d["speed_lost_to_autothrottle"].astype(bool).sum())
        if "speed_lost_to_autothrottle" in d
        else 0,
        "failure_rate": rate,
        "failure_rate_wilson95": [lo, hi],
        "fails_cell": bool(rate > max_rate) if n else True,
        "value": finite_or_none(value),
        "metrics": metrics,
        "failure_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
    }


def adaptation(law) -> dict:
    """Whether a league entry's law learns online (``adapts``) and, if its options protect the
    learning from the surfaces' saturation and lag, how (``saturation_protection``; None: not
    protected). The paper's adaptive law has none by default: it can wind up."""
    protected = law.protects_adaptation()
    return {
        "adapts": law.adapts,
        "saturation_protection": law.saturation_protection if protected else None,
    }


def compute_results(df, plan: LeaguePlan) -> dict:
    """The results dict of a league's metrics table (see the module docstring)."""
    spec = plan.spec
    metric, statistic = spec.report_metric, spec.report_statistic
    controllers = list(spec.controllers)
    paired_metrics = tuple(dict.fromkeys((metric, *PAIRED_METRICS)))
    cells, failed_cells, infeasible_cells = [], [], []
    for cell in plan.cells:
        c = cell.condition
        entry = {
            "cell": cell.index,
            "scenario": cell.label,
            "failure_case": cell.failure_case,
            "condition": c.key,
            "condition_label": c.label,
            "speed_fps": c.speed_fps,
            "altitude_ft": c.altitude_ft,
            "xcg": c.xcg,
            "case": c.case,
        }
        if cell.feasibility is not None:
            entry["feasibility"] = cell.feasibility.to_dict()
        if cell.infeasible:
            # no aircraft could fly it: reported, counted against no controller
            entry.update(flown=False, infeasible=True, reason=cell.reason)
            cells.append(entry)
            infeasible_cells.append(
                {"scenario": cell.scenario, "condition": c.key,
                 "reasons": list(cell.feasibility.reasons)}
            )  # fmt: skip
            continue
        if not cell.ok:
            entry.update(flown=False, infeasible=False, reason=cell.reason)
            cells.append(entry)
            failed_cells.append(
                {"scenario": cell.label, "condition": c.key, "controller": "all",
                 "failure_rate": None, "reasons": [f"not flown: {cell.reason}"]}
            )  # fmt: skip
            continue
        d = df[df["cell"] == cell.index]
        per = {
            ctrl: _cell_controller(
                d[d["controller"] == ctrl], statistic, metric, spec.max_failure_rate
            )
            for ctrl in controllers
        }
        ranked = sorted(
            (
                ctrl
                for ctrl in controllers
                if not per[ctrl]["fails_cell"] and per[ctrl]["value"] is not None
            ),
            key=lambda ctrl: per[ctrl]["value"],
        )
        for ctrl in controllers:
            per[ctrl]["rank"] = (ranked.index(ctrl) + 1) if ctrl in ranked else len(controllers)
            if per[ctrl]["fails_cell"]:
                s = per[ctrl]
                failed_cells.append(
                    {
                        "scenario": cell.label,
                        "condition": c.key,
                        "controller": ctrl,
                        "failure_rate": s["failure_rate"],
                        "reasons": [f"{r} ({k})" for r, k in s["failure_reasons"].items()],
                    }
                )
        entry.update(
            flown=True,
            infeasible=False,
            alpha_trim_deg=finite_or_none(cell.alpha_trim_deg),
            best=ranked[0] if ranked else None,
            controllers=per,
            paired=paired_summary(d, controllers, paired_metrics),
        )
        cells.append(entry)
    flown = [e for e in cells if e["flown"]]
    overall = {}
    for ctrl in controllers:
        values = [e["controllers"][ctrl]["value"] for e in flown]
        values = np.array([math.nan if v is None else v for v in values], dtype=float)
        overall[ctrl] = {
            **adaptation(plan.configs[ctrl].controller),
            "cells_flown": len(flown),
            "cells_won": sum(e["best"] == ctrl for e in flown),
            "cells_failed": sum(e["controllers"][ctrl]["fails_cell"] for e in flown),
            "mean_rank": finite_or_none(np.mean([e["controllers"][ctrl]["rank"] for e in flown]))
            if flown
            else None,
            "median_value": finite_or_none(_statistic(values, "median")),
            "runs": int(sum(e["controllers"][ctrl]["runs"] for e in flown)),
            "runs_failed": int(sum(e["controllers"][ctrl]["failed"] for e in flown)),
        }
    by_failure = {}
    for case in spec.failures:
        mine = [e for e in flown if e["failure_case"] == case]
        by_failure[case] = {
            ctrl: {
                "cells": len(mine),
                "cells_failed": sum(e["controllers"][ctrl]["fails_cell"] for e in mine),
                "runs": int(sum(e["controllers"][ctrl]["runs"] for e in mine)),
                "runs_failed": int(sum(e["controllers"][ctrl]["failed"] for e in mine)),
            }
            for ctrl in controllers
        }
    return {
        "league": {
            "name": spec.name,
            "samples": spec.samples,
            "seed": spec.seed,
            "controllers": controllers,
            "scenarios": [plan.spec.scenario_name(s) for s in spec.scenarios],
            "conditions": [c.key for c in spec.conditions()],
            "robustness": {c.label: c.to_dict() for c in spec.cases if c.label},
            "failures": list(spec.failures),
            "fingerprint": plan.fingerprint,
            "max_failure_rate": spec.max_failure_rate,
        },
        "report": {
            "metric": metric,
            "statistic": statistic,
            "over": "runs that did not diverge",
            "percentile_method": "numpy linear interpolation",
        },
        "overall": overall,
        "by_failure": by_failure,
        "cells": cells,
        "failed_cells": failed_cells,
        "infeasible_cells": infeasible_cells,
    }


def _fmt(v, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _case_text(case: dict) -> str:
    """A robustness case in words: ``force model Cx +0.2, Cz -0.15; ghat2_rel = -0.3``."""
    parts = []
    for key, value in case.items():
        if isinstance(value, dict):
            errs = ", ".join(f"{n} {v:+g}" for n, v in value.items() if v)
            parts.append(f"{key} {errs}")
        else:
            parts.append(f"{key} = {value:g}")
    return "; ".join(parts) or "nominal"


def _adapts(overall: dict) -> str:
    """The ranking's adapts column of one controller."""
    if not overall.get("adapts"):
        return "no"
    protection = overall.get("saturation_protection")
    return f"yes, protected: {protection}" if protection else "yes, unprotected"


def league_markdown(results: dict) -> str:
    """league.md text: the ranking, the table of cells, the failed cells, the paired
    comparisons."""
    lg, rep = results["league"], results["report"]
    ctrls = lg["controllers"]
    lines = [f"# League {lg['name']}".rstrip(), ""]
    cases = lg.get("failures", ["nominal"])
    axis = f"{len(cases)} failure cases x " if cases != ["nominal"] else ""
    lines.append(
        f"{len(ctrls)} controllers x {len(lg['scenarios'])} scenarios x {axis}"
        f"{len(lg['conditions'])} flight conditions x {lg['samples']} samples (seed "
        f"{lg['seed']}); every sample is the same sampled uncertainty in every cell and for "
        "every controller."
    )
    lines.append(
        f"Value of a cell: the {rep['statistic']} of `{rep['metric']}` over the runs that did "
        "not diverge (lower is better). A run fails when it diverges or leaves the AeroBench "
        "flight envelope; a controller fails a cell when more than "
        f"{100 * lg['max_failure_rate']:g} % of its runs there fail (marked FAIL with the "
        "failure rate). **Bold**: the best of the cell among those that do not fail it."
    )
    lines += [
        "",
        "## Ranking",
        "",
        "| controller | cells won | cells failed | mean rank | median value | runs failed | "
        "adapts |",
        "|---|---|---|---|---|---|---|",
    ]
    order = sorted(ctrls, key=lambda c: results["overall"][c]["mean_rank"] or math.inf)
    for c in order:
        o = results["overall"][c]
        lines.append(
            f"| {c} | {o['cells_won']} / {o['cells_flown']} | {o['cells_failed']} | "
            f"{_fmt(o['mean_rank'])} | {_fmt(o['median_value'])} | "
            f"{o['runs_failed']} / {o['runs']} | {_adapts(o)} |"
        )
    lines += [
        "",
        "Adapts: whether the law learns online, and whether its learning is protected from the "
        "surfaces' saturation and lag (an unprotected network can learn a saturated surface as "
        "model error and wind up).",
    ]
    if lg.get("robustness"):
        lines += ["", "Robustness cases (the end of a condition's label):", ""]
        lines += [f"- {label}: {_case_text(case)}" for label, case in lg["robustness"].items()]
    if axis:
        lines += [
            "",
            "## Failure cases: failed runs / runs (cells failed)",
            "",
            "| failure | " + " | ".join(ctrls) + " |",
            "|---|" + "---|" * len(ctrls),
        ]
        for case in cases:
            row = results["by_failure"][case]
            lines.append(
                f"| {case} | "
                + " | ".join(
                    f"{row[c]['runs_failed']} / {row[c]['runs']} ({row[c]['cells_failed']})"
                    for c in ctrls
                )
                + " |"
            )
    lines += [
        "",
        f"## Cells: {rep['statistic']} `{rep['metric']}`",
        "",
        "| scenario | condition | " + " | ".join(ctrls) + " | best |",
        "|---|---|" + "---|" * len(ctrls) + "---|",
    ]
    for e in results["cells"]:
        head = f"| {e['scenario']} | {e['condition_label']} |"
        if not e["flown"]:
            what = " infeasible task |" if e.get("infeasible") else " not flown |"
            lines.append(head + what * len(ctrls) + " - |")
            continue
        cells = []
        for c in ctrls:
            s = e["controllers"][c]
            text = _fmt(s["value"])
            if s["fails_cell"]:
                text = f"FAIL {100 * s['failure_rate']:.0f} % ({text})"
            elif c == e["best"]:
                text = f"**{text}**"
            cells.append(text)
        lines.append(head + " " + " | ".join(cells) + f" | {e['best'] or '-'} |")
    infeasible = results.get("infeasible_cells", [])
    if infeasible:
        lines += [
            "",
            "## Infeasible tasks",
            "",
            "Cells whose commands no aircraft could fly inside the envelope (an ideal inner loop "
            "and throttle flying the filtered commands: `flightctl.sim.feasibility`); not flown "
            "and counted against no controller.",
            "",
        ]
        for f in infeasible:
            lines.append(f"- {f['scenario']} at {f['condition']}: " + "; ".join(f["reasons"]))
    lines += ["", "## Failed cells", ""]
    if not results["failed_cells"]:
        lines.append("None: every controller passed every cell.")
    for f in results["failed_cells"]:
        rate = "" if f["failure_rate"] is None else f", {100 * f['failure_rate']:.0f} % of runs"
        lines.append(
            f"- {f['scenario']} at {f['condition']}, {f['controller']}{rate}: "
            + "; ".join(f["reasons"][:3])
            + (f"; and {len(f['reasons']) - 3} more" if len(f["reasons"]) > 3 else "")
        )
    lines += [
        "",
        f"## Paired: `{rep['metric']}`, on the samples every controller completed",
        "",
        "P(a < b): the fraction of those samples on which a's value is below b's, for the best "
        "of the cell against each other controller.",
        "",
        "| scenario | condition | samples | best | P(best < other) |",
        "|---|---|---|---|---|",
    ]
    for e in results["cells"]:
        if not e["flown"] or e["best"] is None:
            continue
        lower = e["paired"]["fraction_lower"]
        keys = {o: f"{e['best']} < {o}" for o in ctrls if o != e["best"]}
        pairs = [f"{o} {lower[k][rep['metric']]:.2f}" for o, k in keys.items() if k in lower]
        p = e["paired"]
        lines.append(
            f"| {e['scenario']} | {e['condition_label']} | {p['samples_all_completed']} | "
            f"{e['best']} | {', '.join(pairs) or '-'} |"
        )
    lines += ["", "Figure: figures/heatmap.png. Every number: league.json, metrics.parquet.", ""]
    return "\n".join(lines)


def write_results(out: str | Path, df, plan: LeaguePlan) -> dict:
    """Write league.json and league.md into ``out``; returns the results."""
    out = Path(out)
    results = json_safe(compute_results(df, plan))
    write_atomic(out / "league.json", json_text(results))
    write_atomic(out / "league.md", league_markdown(results))
    return results


__all__ = [
    "PAIRED_METRICS",
    "SUMMARY_METRICS",
    "adaptation",
    "compute_results",
    "failure_key",
    "league_markdown",
    "write_results",
]
