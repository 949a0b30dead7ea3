"""report.html of a league folder: the verdicts, and per cell its sentences, fronts and values.

One self-contained page (``flightctl.report.html``: plotly.js inline, offline): the verdict
table of the league (from league.json's records, never re-typed), then per flown cell what it
supports in words, its interactive front figure (``flightctl.plots.interactive.front_figure``;
the PNG of the same figure is ``figures/fronts/``), its values at every effort level with their
intervals and its comparisons with their Holm-adjusted p-values; the infeasible and unflown
cells with their reasons. ``write_report(DIR, metrics, results)`` writes it atomically (the
``report`` hook of ``flightctl.league.runner.run_league``).
"""

from __future__ import annotations

from pathlib import Path

from flightctl.io import write_atomic
from flightctl.league.results import level_label
from flightctl.plots.interactive import front_figure
from flightctl.report.html import REPORT_FILE, _esc, document, figure_div, table


def _num(v, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def league_page(results: dict) -> str:
    """The page's text (see the module docstring)."""
    lg, rep, summ = results["league"], results["report"], results["cells_summary"]
    ctrls = lg["controllers"]
    parts = [
        f"<p>{len(ctrls)} controllers x {len(lg['scenarios'])} scenarios x "
        f"{len(lg['conditions'])} conditions x {len(lg['points'])} front points x "
        f"{lg['samples']} samples. Compared at equal effort ({_esc(rep['effort'])}) along "
        f"each controller's front; {_esc(rep['correction'])}.</p>",
        f"<p>{summ['flown']} of {summ['cells']} cells flown ({summ['infeasible']} infeasible "
        f"tasks): {summ['decided']} decided, {summ['partly_decided']} partly decided, "
        f"{summ['tied']} tied, {summ['no_comparison']} without a comparison.</p>",
        "<h2>Verdicts</h2>",
    ]
    overall = results["overall"]
    rows = [
        (
            c,
            f"{o['cells_won']} / {o['cells_flown']}",
            o["wins"],
            o["losses"],
            o["ties"],
            o["cells_failed"],
            f"{o['runs_failed']} / {o['runs']}",
            o["own_gains"]["cells_best"],
        )
        for c, o in overall.items()
    ]
    parts.append(
        table(
            (
                "controller",
                "cells won",
                "wins",
                "losses",
                "ties",
                "cells failed",
                "runs failed",
                "best at own gains",
            ),
            rows,
            [("",) + ("num",) * 7] * len(rows),
        )  # fmt: skip
    )
    for e in results["cells"]:
        parts.append(f"<h2>{_esc(e['scenario'])} at {_esc(e['condition_label'])}</h2>")
        if not e["flown"]:
            what = "Infeasible task" if e["infeasible"] else "Not flown"
            parts.append(f"<p>{what}: {_esc(e['reason'])}. Counted against no controller.</p>")
            continue
        winner = f"winner {e['winner']}" if e["winner"] else "no winner"
        parts.append(f"<p>Verdict: {_esc(e['verdict'])} ({_esc(winner)}).</p>")
        if e["sentences"]:
            parts.append("<ul>" + "".join(f"<li>{_esc(s)}</li>" for s in e["sentences"]) + "</ul>")
        parts.append(figure_div(front_figure(results, e), f"fronts-{e['cell']}"))
        rows = []
        for i, lv in enumerate(e["levels"]):
            row = [level_label(lv) + (" (primary)" if i == e["primary_level"] else ""),
                   _num(lv["effort"])]  # fmt: skip
            for c in ctrls:
                v = e["controllers"][c]["levels"][i]
                row.append(
                    "-" if v is None
                    else f"{v['value']:.3g} [{_num(v['ci'][0])}, {_num(v['ci'][1])}]"
                )  # fmt: skip
            rows.append(row)
        parts.append(table(["level", "effort [deg/s]", *ctrls], rows))
        rows = [
            (
                cmp["a"], cmp["b"], level_label(e["levels"][cmp["level"]]),
                _num(cmp["difference"]),
                "-" if cmp.get("edge") else f"[{_num(cmp['ci'][0])}, {_num(cmp['ci'][1])}]",
                "-" if cmp.get("edge") else f"{cmp['p_holm']:.2g}",
                cmp["verdict"],
            )
            for cmp in e["comparisons"]
        ]  # fmt: skip
        if rows:
            parts.append(table(("a", "b", "level", "a - b", "interval", "Holm p", "verdict"), rows))
    parts.append(
        "<p>Zoom by dragging, double-click to reset; hover for s and the failure share. The "
        "same numbers are in league.md and league.json.</p>"
    )
    return document(f"League {lg['name']}", parts)


def write_report(out: str | Path, df, results: dict) -> Path:
    """Write report.html into league folder ``out`` (``df``, the metrics table, is unused:
    every number comes from ``results``)."""
    path = Path(out) / REPORT_FILE
    write_atomic(path, league_page(results))
    return path


__all__ = ["league_page", "write_report"]
