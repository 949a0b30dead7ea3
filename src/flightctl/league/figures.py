"""The league's heat map: controllers against scenario x condition, coloured by a metric.

A ``flightctl.figure.Figure`` (matplotlib's, drawn on its own Agg canvas): no pyplot state and
no backend switch (the user's backend is untouched), shown inline in a notebook. Each column is
a cell (scenario, condition), grouped by scenario; each row a controller; the colour is the
cell's value (the report statistic of the report metric, log scale when every value is
positive). A controller that fails a cell is hatched and marked with its failure rate; a cell
that could not be flown is grey with "not flown" (or "infeasible task"); the best of each cell
is outlined.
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
DPI = 110


def heatmap(results: dict, ax=None):
    """The heat map of a league's results (``league.results.compute_results``); returns the
    Figure (drawn into ``ax`` when given)."""
    ctrls = results["league"]["controllers"]
    cells = results["cells"]
    rep = results["report"]
    values = np.full((len(ctrls), len(cells)), np.nan)
    for j, e in enumerate(cells):
        if e["flown"]:
            for i, c in enumerate(ctrls):
                v = e["controllers"][c]["value"]
                values[i, j] = np.nan if v is None else v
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
                rate = s["failure_rate"]
                label = "fail" if rate is None else f"{100 * rate:.0f}%"
                ax.text(j, i, label, ha="center", va="center", fontsize=6, color="#b00020",
                        fontweight="bold")  # fmt: skip
            else:
                if c == e["best"]:
                    ax.add_patch(Rectangle((j - 0.48, i - 0.48), 0.96, 0.96, fill=False,
                                           edgecolor="black", linewidth=1.5))  # fmt: skip
                if np.isfinite(values[i, j]):
                    dark = norm is not None and norm(values[i, j]) > 0.6
                    ax.text(j, i, f"{values[i, j]:.2g}", ha="center", va="center", fontsize=5.5,
                            color="white" if dark else "black")  # fmt: skip
    ax.set_yticks(range(len(ctrls)), ctrls, fontsize=8)
    ax.set_xticks(
        range(len(cells)),
        [e["condition_label"].replace(" ft/s, ", " ft/s\n").replace(", xcg", "\nxcg")
         for e in cells],
        fontsize=5.5,
    )  # fmt: skip
    # Scenario groups: a separator between them and each name above its columns.
    top = ax.get_xaxis_transform()
    start = 0
    for j in range(1, len(cells) + 1):
        if j == len(cells) or cells[j]["scenario"] != cells[start]["scenario"]:
            ax.text((start + j - 1) / 2, 1.02, cells[start]["scenario"], transform=top,
                    ha="center", va="bottom", fontsize=8, fontweight="bold")  # fmt: skip
            if j < len(cells):
                ax.axvline(j - 0.5, color="white", linewidth=3)
            start = j
    if norm is not None:
        bar = fig.colorbar(image, ax=ax, fraction=0.025, pad=0.01)
        bar.set_label(f"{rep['statistic']} {rep['metric']}", fontsize=7)
        bar.ax.tick_params(labelsize=6, which="both")
        if isinstance(norm, colors.LogNorm):  # ticks at 1, 2, 5 x 10^k, plain numbers
            bar.ax.yaxis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
            bar.ax.yaxis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            bar.ax.yaxis.set_minor_formatter(ticker.NullFormatter())
    fig.suptitle(
        f"League {results['league']['name']}: {rep['statistic']} {rep['metric']} per cell "
        "(lower is better)\noutlined: the best of the cell; hatched red: the controller fails "
        "the cell (its failure rate)",
        fontsize=8,
    )
    return fig


def write_heatmap(out: str | Path, results: dict) -> Path:
    """Write ``figures/heatmap.png`` into the league folder ``out`` (atomically)."""
    fig = heatmap(results)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)  # on the figure's own Agg canvas
    path = Path(out) / "figures" / HEATMAP_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, buf.getvalue())
    return path


__all__ = ["HEATMAP_FILE", "heatmap", "write_heatmap"]
