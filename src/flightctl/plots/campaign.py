"""Figures of a campaign: error CDFs per controller, and error against the factor that matters.

Each function takes the metrics table (a pandas DataFrame, one row per sample and controller)
and an optional array of Axes, and returns the Figure. Without Axes the figure is a
``flightctl.figure.Figure`` (matplotlib's on its own Agg canvas): no pyplot state and no backend
switch, so drawing works the same in a script, a notebook (where it shows itself) or a worker.
``save_figures`` writes both as PNG.

Degenerate tables are results too, and the figures say what they lack: an axis with no
completed run says so in its middle ("every run diverged"), an axis whose values are not all
positive is drawn on a linear scale instead of a log scale, and a panel with too few samples
for a rank correlation says that instead of a correlation.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib import ticker

from flightctl.campaigns.columns import CHANNELS, SURFACES
from flightctl.campaigns.stats import (
    most_influential,
    pooled_most_influential,
    varying_parameters,
)
from flightctl.figure import Figure
from flightctl.io import write_atomic

_LABEL = {"alpha": r"$\alpha$", "beta": r"$\beta$", "phi": r"$\phi$"}

CDF_FILE = "error_cdf.png"
FACTOR_FILE = "error_vs_factor.png"
DPI = 110


def _figure(axes, rows: int, cols: int, figsize: tuple[float, float]):
    """(figure, axes): a new constrained-layout figure, or the figure of the given axes."""
    if axes is None:
        fig = Figure(figsize=figsize, layout="constrained")
        return fig, fig.subplots(rows, cols)
    return np.ravel(axes)[0].figure, axes


def _readable_log(axis) -> None:
    """Log-axis ticks at 1, 2, 5 x 10^k labelled as plain numbers: the default minor labels
    overlap when the data span less than a decade."""
    axis.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
    axis.set_minor_formatter(ticker.NullFormatter())


def _ecdf(v: np.ndarray):
    v = np.sort(v[np.isfinite(v)])
    return v, np.arange(1, v.size + 1) / max(v.size, 1)


def _finite(values) -> np.ndarray:
    v = np.asarray(values, dtype=float).ravel()
    return v[np.isfinite(v)]


def _scale(axis_name: str, ax, values: np.ndarray) -> None:
    """Log scale (1, 2, 5 ticks) when every value is positive and there is one; else linear
    (a log axis of no data, or of zeros, cannot be drawn)."""
    if values.size and np.all(values > 0):
        getattr(ax, f"set_{axis_name}scale")("log")
        _readable_log(getattr(ax, f"{axis_name}axis"))


def _empty(ax, text: str) -> None:
    """Say in the middle of ``ax`` why it shows nothing."""
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=9, wrap=True)
    ax.set_xticks([])
    ax.set_yticks([])


def _no_runs_text(df) -> str:
    n = len(df)
    return "no runs" if n == 0 else f"every run diverged ({n} of {n}): no errors to show"


def error_cdfs(df, axes=None):
    """Empirical CDFs of the max tracking errors (top) and max deflections (bottom) per
    controller, over the runs that did not diverge."""
    fig, axes = _figure(axes, 2, 3, (12, 6.5))
    axes = np.asarray(axes).reshape(2, 3)
    ctrls = list(dict.fromkeys(df["controller"]))
    good = df[~df["diverged"].astype(bool)]
    drawn = False
    for c in ctrls:
        d = good[good["controller"] == c]
        n_div = int(((df["controller"] == c) & df["diverged"].astype(bool)).sum())
        label = f"{c} ({n_div} of {n_div + len(d)} diverged)"
        for j, ch in enumerate(CHANNELS):
            x, y = _ecdf(d[f"max_abs_error_{ch}_deg"].to_numpy(float))
            if x.size:
                axes[0, j].step(x, y, where="post", label=label if j == 0 else None)
                drawn = True
            elif j == 0:  # in the legend all the same: "c (n of n diverged)"
                axes[0, j].plot([], [], label=label)
        for j, s in enumerate(SURFACES):
            x, y = _ecdf(d[f"max_abs_deflection_{s}_deg"].to_numpy(float))
            if x.size:
                axes[1, j].step(x, y, where="post", label=c)
    for row, names in (
        (0, [f"max_abs_error_{ch}_deg" for ch in CHANNELS]),
        (1, [f"max_abs_deflection_{s}_deg" for s in SURFACES]),
    ):
        for j, metric in enumerate(names):
            ax = axes[row, j]
            values = _finite(good[metric]) if len(good) else np.array([])
            if row == 0:
                ch = CHANNELS[j]
                ax.set_xlabel(f"max |{_LABEL[ch]} - {_LABEL[ch]}$_d$| [deg]")
            else:
                ax.set_xlabel(f"max |{SURFACES[j]} deflection| [deg]")
            ax.set_ylabel("fraction of runs")
            if not values.size:
                _empty(ax, _no_runs_text(df) if not len(good) else "no finite values")
                continue
            if row == 0:
                _scale("x", ax, values)
            ax.grid(True, which="both", alpha=0.3)
    if drawn:
        axes[0, 0].legend(fontsize=8, loc="lower right")
    title = "Campaign: max tracking errors and deflections (runs that did not diverge)"
    if len(df) and not len(good):
        title += f": all {len(df)} runs diverged"
    fig.suptitle(title)
    return fig


def error_vs_factor(df, axes=None):
    """Each max tracking error against the sampled parameter most rank-correlated with it
    (pooled over controllers), one colour per controller."""
    fig, axes = _figure(axes, 1, 3, (12, 3.8))
    axes = np.ravel(axes)
    good = df[~df["diverged"].astype(bool)]
    params = varying_parameters(df)
    ctrls = list(dict.fromkeys(df["controller"]))
    for j, ch in enumerate(CHANNELS):
        ax = axes[j]
        metric = f"max_abs_error_{ch}_deg"
        best = pooled_most_influential(good, params, metric, ctrls)
        ax.set_ylabel(f"max |{_LABEL[ch]} - {_LABEL[ch]}$_d$| [deg]")
        values = _finite(good[metric]) if len(good) else np.array([])
        if not values.size:
            _empty(ax, _no_runs_text(df) if not len(good) else "no finite errors")
            continue
        completed = good["sample"].nunique()
        if completed == 1:
            _empty(ax, "a single completed sample: nothing to plot it against")
            continue
        if best is None:
            _empty(ax, "no sampled parameter varies")
            continue
        few = completed < 3
        for c in ctrls:
            d = good[good["controller"] == c]
            _, rho = most_influential(d, metric, [best]) if len(d) >= 3 else (None, np.nan)
            ax.scatter(
                d[best],
                d[metric],
                s=6 if not few else 20,
                alpha=0.5,
                label=f"{c} (rho = {rho:+.2f})" if np.isfinite(rho) else c,
            )
        _scale("y", ax, values)
        ax.set_xlabel(best)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, markerscale=2)
        if few:
            ax.set_title("fewer than 3 completed samples: no rank correlation", fontsize=8)
    title = "Max tracking error against the most rank-correlated sampled parameter"
    if len(df) and not len(good):
        title += f": all {len(df)} runs diverged"
    fig.suptitle(title)
    return fig


def save_figures(df, folder: str | Path) -> list[Path]:
    """Write error_cdf.png and error_vs_factor.png into ``folder`` (atomically)."""
    folder = Path(folder)
    paths = []
    for name, fig in ((CDF_FILE, error_cdfs(df)), (FACTOR_FILE, error_vs_factor(df))):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=DPI)
        write_atomic(folder / name, buf.getvalue())
        paths.append(folder / name)
    return paths


__all__ = ["error_cdfs", "error_vs_factor", "save_figures"]
