"""Time-response figures in the layout of the paper's Figs. 3 and 4 (x1 and u against time).

Headless and side-effect free: a new figure is a ``flightctl.figure.Figure`` (a matplotlib
``Figure`` on its own Agg canvas, never a pyplot figure), so drawing and saving work without a
display, the user's backend (and pyplot's list of open figures) is left as it was, and in a
notebook the returned figure shows itself. Pass ``axes`` to draw into a figure of your own
(pyplot, a GUI).
"""

from __future__ import annotations

import numpy as np

import flightctl.figure as flightctl_figure
from flightctl.sim.trajectory import Trajectory
from flightctl.units import DEG_PER_RAD as DEG

PANELS = (
    ("alpha", "x1", 0, r"$\alpha$ [deg]"),
    ("beta", "x1", 1, r"$\beta$ [deg]"),
    ("phi", "x1", 2, r"$\phi$ [deg]"),
    ("elevator", "u", 0, r"$\delta_e$ [deg]"),
    ("aileron", "u", 1, r"$\delta_a$ [deg]"),
    ("rudder", "u", 2, r"$\delta_r$ [deg]"),
)


def _figure():
    """A new 3 x 2 figure on an Agg canvas (no pyplot, no backend switch)."""
    # matplotlib (~0.5 s to import) is loaded when a figure is first drawn, not with this
    # module, which the CLI and flightctl.report import for runs that draw nothing.
    fig = flightctl_figure.Figure(figsize=(10, 8.5))
    axes = fig.subplots(3, 2, sharex=True)
    return fig, axes


def plot_response(
    runs, axes=None, title: str | None = None, command_from: Trajectory | None = None
):
    """Plot alpha, beta, phi (left) and de, da, dr (right) against time.

    ``runs``: sequence of (Trajectory, label, matplotlib line style), or Trajectory objects
    (labelled by their controller). The filtered command x1d of ``command_from`` (default: the
    first run) is drawn dotted. Returns the figure (``fig.axes``: the six panels, row by row);
    into ``axes`` (a 3 x 2 array of your own) when given, whose figure is returned.
    """
    runs = [(r, r.controller, "-") if isinstance(r, Trajectory) else r for r in runs]
    if not runs:
        raise ValueError("plot_response needs at least one trajectory")
    fig = None
    if axes is None:
        fig, axes = _figure()
    axes = np.asarray(axes)
    ref = command_from or runs[0][0]
    for (_name, kind, j, ylabel), ax in zip(PANELS, axes.T.ravel()):
        for traj, label, style in runs:
            y = traj.x1[:, j] if kind == "x1" else traj.surfaces[:, j]
            ax.plot(traj.time_s, y * DEG, style, label=label, linewidth=1.4)
            if traj.diverged and len(traj.time_s):
                ax.plot(traj.time_s[-1], y[-1] * DEG, "rx")
        if kind == "x1":
            ax.plot(
                ref.time_s,
                ref.references[:, j] * DEG,
                ":",
                color="k",
                label="command (filtered)",
                linewidth=1.4,
            )
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1, :]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if fig is not None:
        if title:
            fig.suptitle(title)
        fig.tight_layout()
    return axes.ravel()[0].figure


def figure_png(fig) -> bytes:
    """A figure as PNG bytes (for atomic writing): ``fig`` a figure, or axes of one.

    Figures made here belong to no pyplot state and need no closing; a pyplot figure passed in
    stays open (close it with ``plt.close``)."""

    if not hasattr(fig, "savefig"):  # axes (an array of them, or one)
        fig = np.asarray(fig, dtype=object).ravel()[0].figure
    return flightctl_figure.png_bytes(fig)
