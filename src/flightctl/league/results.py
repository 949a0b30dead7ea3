"""League results: per cell the fronts, the equal-effort comparisons and the verdicts.

Per cell (scenario x condition) and entry (``flightctl.league.fronts``): the front (one point
per aggressiveness s: failures with their Clopper-Pearson interval, effort, metric and
limit-time share), its values at the cell's effort levels with their bootstrap intervals, and
the failures over all its runs there (by kind and first reason; the entry **fails the cell**
when every point of its family fails). The paired comparisons of every pair of entries at every
level are the league's family of tests: their p-values are adjusted by **Holm's** step-down
method over all of them (the family-wise error rate is 1 - confidence, 5 % by default), and a
comparison is **decided** (a win of the lower value) when its adjusted p-value is below that
rate and its interval excludes zero; otherwise it is a **tie**, reported as a tie. A pair whose
level lies at the edge of a front is not compared there.

With a failures axis, a cell's ``scenario`` names its failure case ("paper [elevator-50]") and
``by_failure`` sums, per failure case and controller, the runs and the failed runs over the
case's flown cells: which controllers survive which failures.

Each cell that was judged carries its ``feasibility`` (``flightctl.sim.feasibility``: what its
task demands of any aircraft: alpha, Nz, roll acceleration, speed and altitude of the ideal
flight); ``infeasible_cells`` lists the cells no aircraft could fly, with the reasons (not
flown, counted against no controller). A run whose speed the shared autothrottle lost
(``speed_lost_to_autothrottle``) is not a failure of its controller; the fronts count them.

A cell's **primary level** is the reference entry's effort at its own gains (the middle common
level when the reference has none there): its **winner** is the entry that wins every
comparison there; the cell is "decided" (a winner), "partly decided" (some comparisons decided,
no winner), "tied" (none decided) or "no comparison" (fewer than two entries with a value).
A cell with no comparison there is judged on its pair levels (``flightctl.league.fronts``):
"partly decided" when one of their comparisons is decided, "tied" when all tie. The ranking's
wins, losses and ties count the comparisons at the primary and the pair levels.
The cell's sentences say what it supports ("indi better than backstepping at equal effort
(12.3 deg/s): rms_norm_error_deg lower by 0.21 +- 0.05 deg").

The values at the entries' own gains (s = 1) are kept beside them (``own_gains``), so that
league.md can say plainly where the equal-effort verdict contradicts the own-gains ranking.

``write_results`` writes league.json and league.md; the figures are ``league.figures``'.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from flightctl.campaigns.grid import FLOWN, INFEASIBLE, Grid
from flightctl.campaigns.stats import finite_or_none, holm
from flightctl.control import registry
from flightctl.io import json_safe, json_text, write_atomic
from flightctl.league.fronts import EFFORT, FAIL, Judge, cell_fronts

CELL_VERDICTS = ("decided", "partly decided", "tied", "no comparison")
"""what a flown cell's primary level decides"""


def unit_of(metric: str) -> str:
    """The unit a metric's name carries (``_deg`` -> deg, ``_s`` -> s, ``_pct`` -> %)."""
    for suffix, unit in (("_deg", "deg"), ("_dps", "deg/s"), ("_pct", "%"), ("_s", "s")):
        if metric.endswith(suffix):
            return unit
    return ""


def judge_of(spec) -> Judge:
    """The verdict settings of a league spec."""
    return Judge(
        metric=spec.report_metric,
        statistic=spec.report_statistic,
        reference=spec.reference,
        levels=spec.effort_levels,
        bootstrap=spec.bootstrap,
        confidence=spec.confidence,
        max_failure_rate=spec.max_failure_rate,
        seed=spec.seed,
    )


def verdict_of(cmp: dict, alpha: float) -> str:
    """ "a", "b" (the entry with the lower value wins), "tie", or "edge" (not compared)."""
    if cmp.get("edge"):
        return "edge"
    lo, hi = cmp["ci"]
    if cmp["p_holm"] < alpha and (hi < 0 or lo > 0):
        return "a" if cmp["difference"] < 0 else "b"
    return "tie"


def level_label(level: dict) -> str:
    """A level's kind in words ("reference", "common", "pair a-b")."""
    if level["kind"] == "pair":
        return f"pair {level['pair'][0]}-{level['pair'][1]}"
    return level["kind"]


def _primary(levels: list[dict]) -> int | None:
    """The level a cell's winner is decided at: the reference's effort, else the middle common
    level (a pair level compares two entries only: it decides no cell)."""
    if levels and levels[0]["kind"] == "reference":
        return 0
    common = [i for i, lv in enumerate(levels) if lv["kind"] == "common"]
    return common[len(common) // 2] if common else None


def _own_gains(fronts: dict, controllers: list[str]) -> dict:
    """Each entry's point at s = 1 (its own gains) and the best of them (the old ranking)."""
    out, values = {}, {}
    for c in controllers:
        own = [p for p in fronts[c]["points"] if p["s"] == 1.0]
        if not own:
            continue
        p = own[0]
        out[c] = {
            "value": p["metric"],
            "effort": p["effort"],
            "failure_share": p["failure_share"],
            "failure_share_cp": p["failure_share_cp"],
            "fails": p["failures"] == FAIL,
        }
        if p["failures"] != FAIL and p["metric"] is not None:
            values[c] = p["metric"]
    return {"controllers": out, "best": min(values, key=values.get) if values else None}


def _effort_range(front: dict) -> tuple[float, float] | None:
    """(lowest, highest) effort of an entry's front [deg/s] (None: no front)."""
    e = [front["points"][j]["effort"] for j in front["working"]]
    return (min(e), max(e)) if e else None


def _sentences(cell: dict, controllers: list[str], metric: str, confidence: float) -> list[str]:
    """What the cell supports, in words: the decided comparisons at its primary level and at
    its pair levels, then the entries that fail it, then the ties, then the pairs whose fronts
    never meet (no equal-effort comparison can be made)."""
    unit = unit_of(metric)
    out, ties = [], []
    compared = set()
    for cmp in cell["comparisons"]:
        if not _judged(cell, cmp):
            continue
        lv = cell["levels"][cmp["level"]]
        compared.add(frozenset((cmp["a"], cmp["b"])))
        where = f"at equal effort ({lv['effort']:.3g} deg/s RMS surface rate)"
        lo, hi = cmp["ci"]
        if cmp["verdict"] == "tie":
            # the interval is of this one comparison; the verdict also needs the p-value
            # adjusted for all of them (Holm), which an interval excluding zero can miss
            ties.append(
                f"{cmp['a']} and {cmp['b']} tie {where}: difference "
                f"{cmp['difference']:+.2g} {unit}, {100 * confidence:g} % interval "
                f"{lo:+.2g} to {hi:+.2g}, Holm-adjusted p {cmp['p_holm']:.2g}"
            )
            continue
        win, lose = (cmp["a"], cmp["b"]) if cmp["verdict"] == "a" else (cmp["b"], cmp["a"])
        out.append(
            f"{win} better than {lose} {where}: {metric} lower by "
            f"{abs(cmp['difference']):.2g} +- {(hi - lo) / 2:.2g} {unit}"
        )
    for c in controllers:
        f = cell["controllers"][c]
        if f["fails_cell"]:
            lo, hi = f["failure_share_cp"]
            first = next(iter(f["failure_reasons"]), "")
            out.append(
                f"{c} fails the cell at every point of its family: {100 * f['failure_share']:.0f} "
                f"% of its runs fail ({100 * lo:.0f} to {100 * hi:.0f} %), most often {first}"
            )
    apart = []
    for i, a in enumerate(controllers):
        for b in controllers[i + 1 :]:
            ra, rb = (_effort_range(cell["controllers"][c]) for c in (a, b))
            if ra is None or rb is None or max(ra[0], rb[0]) < min(ra[1], rb[1]):
                continue
            if frozenset((a, b)) in compared:
                continue
            apart.append(
                f"{a} and {b} cannot be compared at equal effort: their fronts do not meet "
                f"({a} {ra[0]:.3g} to {ra[1]:.3g} deg/s, {b} {rb[0]:.3g} to {rb[1]:.3g} deg/s)"
            )
    return out + ties + apart


def compute_results(df, grid: Grid) -> dict:
    """The results dict of a league's metrics table (see the module docstring)."""
    spec = grid.spec
    judge = judge_of(spec)
    controllers = list(spec.controllers)
    alpha = 1.0 - judge.confidence
    cells, failed_cells, infeasible_cells = [], [], []
    for cell in grid.cells:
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
            "status": cell.status,
            "flown": cell.status == FLOWN,
            "infeasible": cell.status == INFEASIBLE,
        }
        if cell.feasibility is not None:
            entry["feasibility"] = cell.feasibility.to_dict()
        if cell.status != FLOWN:
            entry["reason"] = cell.reason
            cells.append(entry)
            record = {"scenario": cell.label, "condition": c.key, "reason": cell.reason}
            if cell.status == INFEASIBLE:
                reasons = list(cell.feasibility.reasons) if cell.feasibility else [cell.reason]
                infeasible_cells.append({**record, "reasons": reasons})
            else:
                failed_cells.append(
                    {**record, "controller": "all", "failure_share": None,
                     "reasons": [f"not flown: {cell.reason}"]}
                )  # fmt: skip
            continue
        judged = cell_fronts(df[df["cell"] == cell.index], controllers, judge, cell.index)
        entry.update(
            alpha_trim_deg=finite_or_none(cell.alpha_trim_deg),
            controllers=judged["fronts"],
            levels=judged["levels"],
            comparisons=judged["comparisons"],
            primary_level=_primary(judged["levels"]),
            own_gains=_own_gains(judged["fronts"], controllers),
        )
        for ctrl in controllers:
            f = judged["fronts"][ctrl]
            if f["fails_cell"]:
                failed_cells.append(
                    {
                        "scenario": cell.label,
                        "condition": c.key,
                        "controller": ctrl,
                        "failure_share": f["failure_share"],
                        "failure_share_cp": f["failure_share_cp"],
                        "reasons": [f"{r} ({k})" for r, k in f["failure_reasons"].items()],
                    }
                )
        cells.append(entry)
    flown = [e for e in cells if e["flown"]]
    # Holm over every comparison of the league: one family.
    every = [cmp for e in flown for cmp in e["comparisons"]]
    tested = [cmp for cmp in every if not cmp.get("edge")]
    adjusted = holm([cmp["p"] for cmp in tested])
    for cmp, p in zip(tested, adjusted):
        cmp["p_holm"] = float(p)
    for cmp in every:
        cmp["verdict"] = verdict_of(cmp, alpha)
    laws = {e.label: registry.make(e.type, **dict(e.options)) for e in grid.experiment.entries}
    for e in flown:
        _decide(e, controllers)
        e["sentences"] = _sentences(e, controllers, judge.metric, judge.confidence)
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
            "scenarios": [spec.scenario_name(s) for s in spec.scenarios],
            "conditions": [c.key for c in spec.conditions()],
            "points": list(spec.points),
            "robustness": {c.label: c.to_dict() for c in spec.cases if c.label},
            "failures": list(spec.failures),
            "fingerprint": grid.fingerprint,
            "max_failure_rate": spec.max_failure_rate,
        },
        "report": {
            "metric": judge.metric,
            "statistic": judge.statistic,
            "effort": EFFORT,
            "reference": judge.reference,
            "effort_levels": judge.levels,
            "bootstrap": judge.bootstrap,
            "confidence": judge.confidence,
            "over": "samples that did not diverge; comparisons on the samples both entries "
            "completed at every point of their fronts",
            "interval": "percentile bootstrap, samples resampled jointly (paired)",
            "p_value": "two-sided, normal approximation to the bootstrap distribution",
            "failure_interval": "Clopper-Pearson",
            "correction": f"Holm over all {len(tested)} comparisons of the league (family-wise "
            f"error rate {100 * alpha:g} %)",
            "comparisons": len(tested),
        },
        "overall": {
            c: {**adaptation(laws[c]), **rec} for c, rec in _overall(cells, controllers).items()
        },
        "cells_summary": _cells_summary(cells),
        "by_failure": by_failure,
        "cells": cells,
        "failed_cells": failed_cells,
        "infeasible_cells": infeasible_cells,
    }


def _judged(e: dict, cmp: dict) -> bool:
    """A comparison that counts in the cell's verdict and the ranking: at its primary level or
    at a pair level, not at a front's edge."""
    return cmp["verdict"] != "edge" and (
        cmp["level"] == e["primary_level"] or e["levels"][cmp["level"]]["kind"] == "pair"
    )


def _decide(e: dict, controllers: list[str]) -> None:
    """The cell's winner and verdict at its primary level (module docstring); a cell with no
    comparison there is judged on its pair levels: "partly decided" when one of them is
    decided, "tied" when all tie (a pair level names no winner)."""
    p = e["primary_level"]
    e["winner"], e["verdict"] = None, "no comparison"
    pairs = [
        cmp for cmp in e["comparisons"]
        if _judged(e, cmp) and e["levels"][cmp["level"]]["kind"] == "pair"
    ]  # fmt: skip
    valued = [] if p is None else [
        c for c in controllers
        if (lv := e["controllers"][c]["levels"][p]) is not None and not lv["edge"]
    ]  # fmt: skip
    here = [cmp for cmp in e["comparisons"] if cmp["level"] == p and cmp["verdict"] != "edge"]
    if len(valued) < 2 or not here:
        if pairs:
            decided = any(cmp["verdict"] in ("a", "b") for cmp in pairs)
            e["verdict"] = "partly decided" if decided else "tied"
        return
    beats = {c: set() for c in controllers}
    for cmp in here:
        if cmp["verdict"] == "a":
            beats[cmp["a"]].add(cmp["b"])
        elif cmp["verdict"] == "b":
            beats[cmp["b"]].add(cmp["a"])
    winners = [c for c in valued if beats[c] >= set(valued) - {c}]
    if winners:
        e["winner"], e["verdict"] = winners[0], "decided"
    elif any(cmp["verdict"] in ("a", "b") for cmp in here + pairs):
        e["verdict"] = "partly decided"
    else:
        e["verdict"] = "tied"


def adaptation(law) -> dict:
    """Whether a league entry's law learns online (``adapts``) and, if its options protect the
    learning from the surfaces' saturation and lag, how (``saturation_protection``; None: not
    protected). The paper's adaptive law has none by default: it can wind up."""
    protected = law.protects_adaptation()
    return {
        "adapts": law.adapts,
        "saturation_protection": law.saturation_protection if protected else None,
    }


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


def _overall(cells: list[dict], controllers: list[str]) -> dict:
    """Per entry over the flown cells: cells won at the primary level, cells failed, and its
    comparisons there won, lost and tied; beside them its record at its own gains."""
    flown = [e for e in cells if e["flown"]]
    out = {}
    for c in controllers:
        rec = {"wins": 0, "losses": 0, "ties": 0}
        for e in flown:
            for cmp in e["comparisons"]:
                if not _judged(e, cmp) or c not in (cmp["a"], cmp["b"]):
                    continue
                side = "a" if cmp["a"] == c else "b"
                if cmp["verdict"] == "tie":
                    rec["ties"] += 1
                elif cmp["verdict"] == side:
                    rec["wins"] += 1
                elif cmp["verdict"] in ("a", "b"):
                    rec["losses"] += 1
        own = [e["own_gains"]["controllers"].get(c) for e in flown]
        values = np.array([o["value"] if o and o["value"] is not None else math.nan for o in own])
        out[c] = {
            "cells_flown": len(flown),
            "cells_won": sum(e["winner"] == c for e in flown),
            "cells_failed": sum(e["controllers"][c]["fails_cell"] for e in flown),
            **rec,
            "runs": int(sum(e["controllers"][c]["runs"] for e in flown)),
            "runs_failed": int(sum(e["controllers"][c]["failed"] for e in flown)),
            "own_gains": {
                "cells_best": sum(e["own_gains"]["best"] == c for e in flown),
                "median_value": finite_or_none(np.nanmedian(values))
                if np.isfinite(values).any()
                else None,
            },
        }
    return out


def _cells_summary(cells: list[dict]) -> dict:
    flown = [e for e in cells if e["flown"]]
    return {
        "cells": len(cells),
        "flown": len(flown),
        "infeasible": sum(e["infeasible"] for e in cells),
        "not_flown": sum(not e["flown"] and not e["infeasible"] for e in cells),
        **{v.replace(" ", "_"): sum(e["verdict"] == v for e in flown) for v in CELL_VERDICTS},
        "own_gains_contradicted": sum(
            e["verdict"] != "no comparison" and e["winner"] != e["own_gains"]["best"] for e in flown
        ),
    }


# ----------------------------------------------------------------------------- Markdown
def _fmt(v, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def _pct(share, cp) -> str:
    if share is None:
        return "-"
    return f"{100 * share:.0f} % ({100 * cp[0]:.0f}-{100 * cp[1]:.0f})"


def league_markdown(results: dict) -> str:
    """league.md text: the verdicts, the ranking, every cell's fronts, values, comparisons and
    failures, the infeasible tasks, and where equal effort contradicts the own-gains ranking."""
    lg, rep = results["league"], results["report"]
    ctrls = lg["controllers"]
    unit = unit_of(rep["metric"])
    summ = results["cells_summary"]
    conf = 100 * rep["confidence"]
    lines = [f"# League {lg['name']}".rstrip(), ""]
    cases = lg.get("failures", ["nominal"])
    axis = f"{len(cases)} failure cases x " if cases != ["nominal"] else ""
    lines.append(
        f"{len(ctrls)} controllers x {len(lg['scenarios'])} scenarios x {axis}"
        f"{len(lg['conditions'])} flight conditions x {len(lg['points'])} points of each "
        f"controller's bandwidth family (s = {', '.join(f'{p:.3g}' for p in lg['points'])}) x "
        f"{lg['samples']} samples (seed {lg['seed']}); every sample is the same sampled "
        "uncertainty in every cell, for every controller and at every point (paired)."
    )
    lines.append("")
    lines.append(
        f"Controllers are compared at equal effort ({rep['effort']}, the RMS surface rate), "
        f"never only at their own gains: the {rep['statistic']} of `{rep['metric']}` "
        "(lower is better) is read off each controller's front at the reference "
        f"({rep['reference']})'s effort at its own gains and at {rep['effort_levels']} common "
        "effort levels. A comparison is a win when its Holm-adjusted p-value is below "
        f"{100 - conf:g} % and its {conf:g} % bootstrap interval excludes zero, else a tie. "
        f"Correction: {rep['correction']}. A point of a front fails when its failure share's "
        f"Clopper-Pearson interval lies above {100 * lg['max_failure_rate']:g} %; a controller "
        "fails a cell when every point of its family fails."
    )
    lines += [
        "",
        "## Verdicts",
        "",
        f"{summ['flown']} of {summ['cells']} cells flown ({summ['infeasible']} infeasible "
        f"tasks, {summ['not_flown']} not flown): {summ['decided']} decided, "
        f"{summ['partly_decided']} partly decided, {summ['tied']} tied, "
        f"{summ['no_comparison']} without a comparison.",
        "",
        "| controller | cells won | wins | losses | ties | cells failed | runs failed | "
        "best at own gains | adapts |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    overall = results["overall"]
    for c in sorted(ctrls, key=lambda c: (-overall[c]["cells_won"], -overall[c]["wins"])):
        o = overall[c]
        lines.append(
            f"| {c} | {o['cells_won']} / {o['cells_flown']} | {o['wins']} | {o['losses']} | "
            f"{o['ties']} | {o['cells_failed']} | {o['runs_failed']} / {o['runs']} | "
            f"{o['own_gains']['cells_best']} | {_adapts(o)} |"
        )
    lines += [
        "",
        "(wins, losses, ties: pairwise at each cell's primary level and its pair levels; best "
        "at own gains: the "
        "cells where it had the lowest value at s = 1, the old ranking; adapts: whether the "
        "law learns online, and whether its learning is protected from the surfaces' "
        "saturation and lag: an unprotected network can learn a saturated surface as model "
        "error and wind up)",
        "",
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
    lines += ["", "## Cells"]
    for e in results["cells"]:
        lines += ["", f"### {e['scenario']} at {e['condition_label']}", ""]
        if not e["flown"]:
            what = "Infeasible task" if e["infeasible"] else "Not flown"
            lines.append(f"{what}: {e['reason']}. Counted against no controller.")
            continue
        winner = f"winner **{e['winner']}**" if e["winner"] else "no winner"
        lines.append(f"Verdict: {e['verdict']} ({winner}).")
        lines += [""] + [f"- {s}" for s in e["sentences"]] if e["sentences"] else []
        lines += [
            "",
            "| level | effort [deg/s] | " + " | ".join(ctrls) + " |",
            "|---|---|" + "---|" * len(ctrls),
        ]
        for i, lv in enumerate(e["levels"]):
            vals = []
            for c in ctrls:
                v = e["controllers"][c]["levels"][i]
                if v is None:
                    vals.append("-")
                    continue
                ci = v["ci"]
                text = f"{v['value']:.3g} [{_fmt(ci[0])}, {_fmt(ci[1])}] (s {_fmt(v['s'], 2)})"
                vals.append(text + (" edge" if v["edge"] else ""))
            mark = " (primary)" if i == e["primary_level"] else ""
            head = f"| {level_label(lv)}{mark} | {lv['effort']:.3g} | "
            lines.append(head + " | ".join(vals) + " |")
        lines += [
            "",
            "| front point s | " + " | ".join(ctrls) + " |",
            "|---|" + "---|" * len(ctrls),
        ]
        for j, s in enumerate(lg["points"]):
            vals = []
            for c in ctrls:
                pts = e["controllers"][c]["points"]
                p = pts[j] if j < len(pts) else None
                if p is None:
                    vals.append("-")
                    continue
                fail = " FAIL" if p["failures"] == FAIL else ""
                failed = _pct(p["failure_share"], p["failure_share_cp"])
                vals.append(
                    f"{_fmt(p['metric'])} {unit} at {_fmt(p['effort'])} deg/s, limits "
                    f"{_fmt(p['limit_share'], 2)}, failed {failed}{fail}"
                )
            lines.append(f"| {s:.3g} | " + " | ".join(vals) + " |")
    lines += ["", "## Failures", ""]
    if not results["failed_cells"]:
        lines.append("No controller fails a cell at every point of its family.")
    for f in results["failed_cells"]:
        if f["controller"] == "all":
            lines.append(f"- {f['scenario']} at {f['condition']}: {f['reasons'][0]}")
            continue
        lines.append(
            f"- {f['scenario']} at {f['condition']}, {f['controller']}: "
            f"{_pct(f['failure_share'], f['failure_share_cp'])} of its runs fail; "
            + "; ".join(f["reasons"][:3])
        )
    lines += ["", "## Infeasible tasks", ""]
    if not results["infeasible_cells"]:
        lines.append("None judged infeasible.")
    for f in results["infeasible_cells"]:
        lines.append(f"- {f['scenario']} at {f['condition']}: {f['reason']}")
    lines += ["", "## Equal effort against own gains", ""]
    diff = [
        e for e in results["cells"]
        if e["flown"] and e["verdict"] != "no comparison" and e["winner"] != e["own_gains"]["best"]
    ]  # fmt: skip
    if not diff:
        lines.append("Every cell's equal-effort verdict names its own-gains best.")
    for e in diff:
        verdict = f"{e['winner']} wins" if e["winner"] else f"the cell is {e['verdict']}"
        lines.append(
            f"- {e['scenario']} at {e['condition_label']}: at own gains "
            f"{e['own_gains']['best'] or 'no controller'} was best; at equal effort {verdict}."
        )
    if "tuning" in results:
        lines += tuning_markdown(results["tuning"])
    lines += [
        "",
        "Figures: figures/heatmap.png, figures/fronts/. Every number: league.json, "
        "metrics.parquet.",
        "",
    ]
    return "\n".join(lines)


TUNING_RECORDS = Path("tuning") / "tuned.json"
"""a tuned league's tuning records (``flightctl.tuning.fronts``), relative to its folder"""


def tuning_summary(doc: dict) -> dict:
    """What league.json and league.md say of a tuned league's tuning (``doc``: its
    tuned.json): the settings, and per entry the points tuned, those that kept the family's
    gains (with the reason), the SLSQP iterations used of the budget and how many points used
    it all, the median and the worst relative change of the training objective, the wall
    time."""
    entries: dict = {}
    for r in doc["entries"]:
        e = entries.setdefault(
            r["label"],
            {"points": 0, "tuned": 0, "family": [], "iterations": 0, "iteration_budget": 0,
             "points_at_budget": 0, "changes": [], "wall_s": 0.0},
        )  # fmt: skip
        e["wall_s"] += float(r["wall_s"])
        for p in r["points"]:
            e["points"] += 1
            e["iterations"] += int(p["iterations"])
            e["iteration_budget"] += int(p["max_iter"])
            e["points_at_budget"] += int(p["iterations"]) >= int(p["max_iter"])
            if p["tuned"]:
                e["tuned"] += 1
                e["changes"].append(p["objective_final"] / p["objective_start"] - 1)
            else:
                e["family"].append(
                    f"{r['scenario']} at {r['condition']}, s = {p['s']:g}: {p['reason']}"
                )
    for e in entries.values():
        ch = e.pop("changes")
        e["objective_change_median"] = float(np.median(ch)) if ch else None
        e["objective_change_worst"] = float(max(ch)) if ch else None
    return {
        "samples": doc["samples"],
        "training_start": doc["training_start"],
        "max_iter": doc["max_iter"],
        "objective": doc["objective"],
        "budget": "each point's: the family point's RMS surface rate on the training samples",
        "entries": entries,
    }


def tuning_markdown(t: dict) -> list[str]:
    """league.md's section on a tuned league's fronts."""
    lines = [
        "",
        "## Tuned fronts",
        "",
        f"Every front point is `tune`'s gains at the family point's effort: in each cell, on "
        f"{t['samples']} training samples (indices {t['training_start']} on, disjoint from the "
        f"evaluation samples), objective {t['objective']}, at most {t['max_iter']} SLSQP "
        "iterations per point, starting from the family's gains at s with their RMS surface "
        "rate there as the budget. s names the budget; the values 'at own gains' are those of "
        "the point tuned at the own gains' effort. Gains: tuning/cellK/LABEL/sS/gains.toml.",
        "",
        "| controller | points tuned | iterations used / budget | points that used it all | "
        "training objective change (median, worst) | wall time [s] |",
        "|---|---|---|---|---|---|",
    ]
    for c, e in t["entries"].items():
        med, worst = e["objective_change_median"], e["objective_change_worst"]
        change = "-" if med is None else f"{100 * med:+.1f} %, {100 * worst:+.1f} %"
        lines.append(
            f"| {c} | {e['tuned']} / {e['points']} | {e['iterations']} / "
            f"{e['iteration_budget']} | {e['points_at_budget']} | {change} | {e['wall_s']:.1f} |"
        )
    family = [(c, f) for c, e in t["entries"].items() for f in e["family"]]
    if family:
        lines += ["", "Points that kept the family's gains, and why:", ""]
        lines += [f"- {c}, {f}" for c, f in family]
    return lines


def write_results(out: str | Path, df, grid: Grid) -> dict:
    """Write league.json and league.md into ``out``; returns the results (with a tuned
    league's ``tuning``: ``tuning_summary`` of its records)."""
    out = Path(out)
    results = compute_results(df, grid)
    if grid.experiment.tuned:
        results["tuning"] = tuning_summary(json.loads((out / TUNING_RECORDS).read_text()))
    results = json_safe(results)
    write_atomic(out / "league.json", json_text(results))
    write_atomic(out / "league.md", league_markdown(results))
    return results


__all__ = [
    "adaptation",
    "CELL_VERDICTS",
    "compute_results",
    "judge_of",
    "league_markdown",
    "tuning_markdown",
    "tuning_summary",
    "unit_of",
    "verdict_of",
    "write_results",
]
