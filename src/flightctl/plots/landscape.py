"""The robustness landscape of a falsification: rho over a grid of two initial-state axes."""

from __future__ import annotations

import numpy as np


def plot_landscape(
    x, y, rho, xlabel: str, ylabel: str, best=None, ax=None, title: str | None = None,
    unit: str = "",
):  # fmt: skip
    """``rho`` (len(y) x len(x)) over the grid ``x`` (columns) by ``y`` (rows), its zero level
    (the border of the violations) drawn black and ``best`` (x, y) marked; returns the axes (a
    new figure on its own Agg canvas unless ``ax`` is given)."""
    if ax is None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(7, 5.5))
        FigureCanvasAgg(fig)
        ax = fig.subplots()
    rho = np.asarray(rho, dtype=float)
    finite = rho[np.isfinite(rho)]
    both = finite.size and np.min(finite) < 0 < np.max(finite)
    if both:  # violations and not: a diverging scale centred on the border
        span = float(np.max(np.abs(finite)))
        scale = {"cmap": "RdBu", "vmin": -span, "vmax": span}
    else:  # one side only: the landscape's own range
        scale = {"cmap": "viridis"}
    mesh = ax.pcolormesh(x, y, rho, shading="nearest", rasterized=True, **scale)
    ax.figure.colorbar(mesh, ax=ax, label=f"robustness{f' [{unit}]' if unit else ''}")
    if both:
        ax.contour(x, y, rho, levels=[0.0], colors="k", linewidths=1.5)
    if best is not None:
        ax.plot(best[0], best[1], "k*", markersize=12, label="best point")
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.figure.tight_layout()
    return ax


__all__ = ["plot_landscape"]
