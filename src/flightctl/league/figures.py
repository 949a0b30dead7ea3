"""The league's figures: the heat map of the equal-effort values and one front figure per cell.

A ``flightctl.figure.Figure`` (matplotlib's, drawn on its own Agg canvas): no pyplot state and
no backend switch (the user's backend is untouched), shown inline in a notebook.

**Heat map**: each column a cell (scenario, condition), grouped by scenario; each row a
controller; the colour its value at the cell's primary level (the report statistic of the report
metric at the reference's effort, log scale when every value is positive). A controller that
fails a cell is hatched and marked with its failure share; a cell that was not flown is grey
with "not flown" or "infeasible task"; the cell's winner is outlined.

**Fronts** (``front_figure``, one per flown cell): the metric against the effort (RMS surface
rate) and against the limit-time share, one curve per controller through its front points in
order of s (open markers: points that fail), the cell's effort levels as vertical lines (the
primary one solid), and each controller's value at the primary level with its interval.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib import colormaps, colors, ticker
from matplotlib.patches import Rectangle

from flightctl.figure import Figure
from flightctl.io import write_atomic

HEATMAP_FILE = "heatmap.png"
FRONTS_DIR = "fronts"
DPI = 110
GROUP_CHARS_PER_COLUMN = 8
"""a scenario's name above its columns fits when it has at most this many characters per
column (8-point bold over a column of the map's width)"""


def heatmap(results: dict, ax=None):
    """The heat map of a league's results (``league.results.compute_results``); returns the
    Figure (drawn into ``ax`` when given)."""
    ctrls = results["league"]["controllers"]
    cells = results["cells"]
    rep = results["report"]
    values = np.full((len(ctrls), len(cells)), np.nan)
    for j, e in enumerate(cells):
        if e["flown"] and e["primary_level"] is not None:
            for i, c in enumerate(ctrls):
                v = e["controllers"][c]["levels"][e["primary_level"]]
                values[i, j] = np.nan if v is None or v["edge"] else v["value"]
    if ax is None:
        width = max(6.5, 0.45 * len(cells) + 3.0)
        fig = Figure(figsize=(width, 1.6 + 0.45 * len(ctrls) + 0.8), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    finite = values[np.isfinite(values)]
    norm = None
    if finite.size and np.all(finite > 0) and finite.max() > finite.min():
        norm = colors.LogNorm(vmin=finite.min(), vmax=finite.max())
    elif finite.size:
        norm = colors.Normalize(vmin=finite.min(), vmax=max(finite.max(), finite.min() + 1e-12))
    cmap = colormaps["viridis_r"].with_extremes(bad="#dddddd")  # low (good) values bright
    image = ax.imshow(np.ma.masked_invalid(values), aspect="auto", cmap=cmap, norm=norm)
    for j, e in enumerate(cells):
        if not e["flown"]:
            what = "infeasible task" if e.get("infeasible") else "not flown"
            ax.text(j, (len(ctrls) - 1) / 2, what, rotation=90, ha="center",
                    va="center", fontsize=6.5, color="#555555")  # fmt: skip
            continue
        for i, c in enumerate(ctrls):
            s = e["controllers"][c]
            if s["fails_cell"]:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, hatch="////",
                                       edgecolor="#b00020", linewidth=0))  # fmt: skip
                rate = s["failure_share"]
                label = "fail" if rate is None else f"{100 * rate:.0f}%"
                ax.text(j, i, label, ha="center", va="center", fontsize=6, color="#b00020",
                        fontweight="bold")  # fmt: skip
            else:
                if c == e["winner"]:
                    ax.add_patch(Rectangle((j - 0.48, i - 0.48), 0.96, 0.96, fill=False,
                                           edgecolor="black", linewidth=1.5))  # fmt: skip
                if np.isfinite(values[i, j]):
                    dark = norm is not None and norm(values[i, j]) > 0.6
                    ax.text(j, i, f"{values[i, j]:.2g}", ha="center", va="center", fontsize=5.5,
                            color="white" if dark else "black")  # fmt: skip
    ax.set_yticks(range(len(ctrls)), ctrls, fontsize=8)
    groups = []  # (first column, last column + 1) of each scenario's run of cells
    start = 0
    for j in range(1, len(cells) + 1):
        if j == len(cells) or cells[j]["scenario"] != cells[start]["scenario"]:
            groups.append((start, j))
            start = j
    # A scenario's name goes above its columns when it fits there (about 8 bold characters to
    # a column); else every column names its own scenario, turned up, under the map.
    fits = all(len(cells[a]["scenario"]) <= GROUP_CHARS_PER_COLUMN * (b - a) for a, b in groups)
    conditions = [
        e["condition_label"].replace(" ft/s, ", " ft/s\n").replace(", xcg", "\nxcg") for e in cells
    ]
    if fits:
        ax.set_xticks(range(len(cells)), conditions, fontsize=5.5)
    else:
        labels = [f"{e['scenario']}\n{c.replace(chr(10), ', ')}" for e, c in zip(cells, conditions)]
        ax.set_xticks(range(len(cells)), labels, fontsize=5.5, rotation=90)
    for a, b in groups:
        if fits:
            ax.text((a + b - 1) / 2, 1.02, cells[a]["scenario"], transform=ax.get_xaxis_transform(),
                    ha="center", va="bottom", fontsize=8, fontweight="bold")  # fmt: skip
        if b < len(cells):
            ax.axvline(b - 0.5, color="white", linewidth=3)
    if norm is not None:
        bar = fig.colorbar(image, ax=ax, fraction=0.025, pad=0.01)
        bar.set_label(f"{rep['statistic']} {rep['metric']}", fontsize=7)
        bar.ax.tick_params(labelsize=6, which="both")
        if isinstance(norm, colors.LogNorm):  # ticks at 1, 2, 5 x 10^k, plain numbers
            bar.ax.yaxis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            bar.ax.yaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            bar.ax.yaxis.set_minor_formatter(ticker.NullFormatter())
    fig.suptitle(
        f"League {results['league']['name']}: {rep['statistic']} {rep['metric']} at equal "
        f"effort (the {rep['reference']}'s at its own gains; lower is better)\noutlined: the "
        "cell's winner; hatched red: the controller fails the cell (its failure share)",
        fontsize=8,
    )
    return fig


COLORS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")


def front_figure(results: dict, cell: dict):
    """The fronts of one flown cell of ``results`` (module docstring); returns the Figure."""
    ctrls = results["league"]["controllers"]
    rep = results["report"]
    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    by_effort, by_share = fig.subplots(1, 2, sharey=True)
    p = cell["primary_level"]
    for i, lv in enumerate(cell["levels"]):
        by_effort.axvline(lv["effort"], color="#888888", linewidth=1.2 if i == p else 0.6,
                          linestyle="-" if i == p else "--", zorder=0)  # fmt: skip
    for k, c in enumerate(ctrls):
        f = cell["controllers"][c]
        color = COLORS[k % len(COLORS)]
        pts = [q for q in f["points"] if q["effort"] is not None and q["metric"] is not None]
        if not pts:
            continue
        for ax, key in ((by_effort, "effort"), (by_share, "limit_share")):
            xs = [q[key] for q in pts]
            ys = [q["metric"] for q in pts]
            ax.plot(xs, ys, color=color, linewidth=1.0, label=c if ax is by_effort else None)
            for q, x, y in zip(pts, xs, ys):
                failing = q["failures"] == "fails"
                ax.plot(x, y, "o", markersize=4 + 2 * (q["s"] == 1.0), color=color,
                        markerfacecolor="white" if failing else color)  # fmt: skip
        if p is not None and f["levels"][p] is not None:
            v = f["levels"][p]
            lo, hi = v["ci"]
            if lo is not None and hi is not None:
                by_effort.errorbar(cell["levels"][p]["effort"], v["value"],
                                   yerr=[[v["value"] - lo], [hi - v["value"]]], color=color,
                                   capsize=3, marker="s", markersize=3)  # fmt: skip
    unit = rep["metric"]
    by_effort.set_xscale("log")  # efforts of one cell span two decades (INDI's and CFB's)
    by_effort.set_xlabel(f"{rep['statistic']} RMS surface rate [deg/s], log scale", fontsize=8)
    by_share.set_xlabel(f"{rep['statistic']} share of time at a surface limit", fontsize=8)
    by_effort.set_ylabel(f"{rep['statistic']} {unit}", fontsize=8)
    for ax in (by_effort, by_share):
        ax.tick_params(labelsize=7)
        ax.grid(True, linewidth=0.3)
    by_effort.legend(fontsize=6.5, loc="best")
    winner = f"winner {cell['winner']}" if cell["winner"] else cell["verdict"]
    # two lines: on one, a long scenario name ran past the figure's left edge
    fig.suptitle(
        f"{cell['scenario']} at {cell['condition_label']}: {winner} at the solid level\n"
        f"fronts over s ({', '.join(f'{s:.3g}' for s in results['league']['points'])}; "
        "large marker: s = 1, open: the point fails)",
        fontsize=8,
    )
    return fig


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)  # on the figure's own Agg canvas
    return buf.getvalue()


def front_file(cell: dict) -> str:
    """``fronts/<cell>-<scenario>-<condition>.png``"""
    return f"{FRONTS_DIR}/{cell['cell']:03d}-{cell['scenario']}-{cell['condition']}.png"


def write_heatmap(out: str | Path, results: dict) -> Path:
    """Write ``figures/heatmap.png`` into the league folder ``out`` (atomically)."""
    path = Path(out) / "figures" / HEATMAP_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, _png(heatmap(results)))
    return path


def write_figures(out: str | Path, results: dict) -> list[Path]:
    """The heat map and every flown cell's front figure, into ``out``/figures."""
    paths = [write_heatmap(out, results)]
    for cell in results["cells"]:
        if cell["flown"]:
            path = Path(out) / "figures" / front_file(cell)
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(path, _png(front_figure(results, cell)))
            paths.append(path)
    return paths


__all__ = [
    "FRONTS_DIR",
    "HEATMAP_FILE",
    "front_figure",
    "front_file",
    "heatmap",
    "write_figures",
    "write_heatmap",
]
