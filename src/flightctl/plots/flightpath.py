"""A 3-D flight-path figure: north, east and altitude of one or more runs.

Each path is drawn in 3-D (east to the right, north into the page, altitude up) with its ground
track projected on the floor of the box (dashed) and, every ``marker_every_s``, a small
aircraft symbol showing the attitude: a line along the body x axis (nose, with a dot at its
tip), a line along the body y axis (wings) and a short fin up the body -z axis at the tail,
rotated by the Euler angles (psi, theta, phi) of Stevens & Lewis (3-2-1: yaw, then pitch, then
roll). East and north share one scale; the altitude is stretched only when the climb is small
(``MIN_BOX_RATIO``), and the symbols are drawn undistorted. Like ``plots.response``, a new
figure is a ``matplotlib.figure.Figure`` on its own Agg canvas, never a pyplot figure; pass
``ax`` (a ``projection="3d"`` axes) to draw into a figure of your own.
"""

from __future__ import annotations

import numpy as np

import flightctl.figure as flightctl_figure
from flightctl.model.state import X
from flightctl.sim.trajectory import Trajectory

SYMBOL_FRACTION = 0.07
"""half-span of an attitude symbol, as a fraction of the box's largest side"""
MIN_BOX_RATIO = 0.25
"""no side of the box is drawn shorter than this fraction of the longest (a level or a straight
flight would otherwise collapse it to a plane); such a side is stretched, the symbols are not"""


def body_axes_ned(phi, theta, psi) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors of the body x, y, z axes in north-east-down coordinates (3-2-1 Euler
    angles [rad]); each has shape (..., 3)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    cp, sp = np.cos(psi), np.sin(psi)
    # columns of the body-to-NED rotation C = Rz(psi) Ry(theta) Rx(phi)
    bx = np.stack([ct * cp, ct * sp, -st], axis=-1)
    by = np.stack([sf * st * cp - cf * sp, sf * st * sp + cf * cp, sf * ct], axis=-1)
    bz = np.stack([cf * st * cp + sf * sp, cf * st * sp - sf * cp, cf * ct], axis=-1)
    return bx, by, bz


def _axes():
    fig = flightctl_figure.Figure(figsize=(9, 7.5))
    return fig, fig.add_subplot(projection="3d")


def plot_flightpath(runs, ax=None, title: str | None = None, marker_every_s: float = 2.0):
    """Draw the 3-D paths of ``runs``: a sequence of (Trajectory, label, matplotlib line style),
    or Trajectory objects. Returns the figure (its 3-D axes: ``fig.axes[0]``); into ``ax`` (3-D
    axes of your own) when given, whose figure is returned."""
    runs = [(r, r.controller, "-") if isinstance(r, Trajectory) else r for r in runs]
    if not runs:
        raise ValueError("plot_flightpath needs at least one trajectory")
    if not marker_every_s > 0:
        raise ValueError(f"marker_every_s = {marker_every_s} must be positive")
    fig = None
    if ax is None:
        fig, ax = _axes()
    paths = [(t.states[:, X.NORTH], t.states[:, X.EAST], t.states[:, X.ALT]) for t, _, _ in runs]
    pts = [np.column_stack([e, n, h]) for n, e, h in paths if len(n)]
    every = np.concatenate(pts) if pts else np.zeros((1, 3))
    lo, hi = every.min(axis=0), every.max(axis=0)
    span = np.maximum(hi - lo, 1.0)
    lo, hi = lo - 0.05 * span, hi + 0.05 * span  # a margin, so that the box is known exactly
    span = hi - lo
    floor = float(lo[2])
    if fig is not None:
        # One scale for east and north; altitude stretched only as far as needed to be seen.
        box = np.maximum(span / span[:2].max(), MIN_BOX_RATIO)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(box))
        # from behind the start, looking north-east: wings read as wings, not as posts
        ax.view_init(elev=22.0, azim=-125.0)
    else:
        box = span / span.max()
    # Symbol vectors in data units that have the same length on screen along every axis.
    to_data = SYMBOL_FRACTION * span / box
    for (traj, label, style), (n, e, h) in zip(runs, paths):
        if not len(n):
            continue
        (line,) = ax.plot(e, n, h, style, linewidth=1.6, label=label)
        color = line.get_color()
        ax.plot(e, n, np.full_like(h, floor), "--", color=color, linewidth=0.9, alpha=0.6)
        ax.scatter([e[0]], [n[0]], [h[0]], color=color, marker="o", s=25)
        if traj.diverged:
            ax.scatter([e[-1]], [n[-1]], [h[-1]], color="r", marker="x", s=60)
        t = traj.time_s
        marks = np.unique(np.searchsorted(t, np.arange(0.0, t[-1] + 1e-9, marker_every_s)))
        marks = marks[marks < len(t)]
        st = traj.states[marks]
        bx, by, bz = body_axes_ned(st[:, X.PHI], st[:, X.THETA], st[:, X.PSI])
        for k, nose, wing, down in zip(marks, bx, by, bz):
            p = np.array([e[k], n[k], h[k]])

            def plot_vec(v):  # NED -> (east, north, up) plot coordinates
                return np.array([v[1], v[0], -v[2]]) * to_data

            nose_v, wing_v, fin_v = plot_vec(nose), plot_vec(wing), -0.4 * plot_vec(down)
            tail = p - 0.5 * nose_v
            ax.plot(*np.column_stack([p - wing_v, p + wing_v]), color=color, linewidth=1.8)
            ax.plot(*np.column_stack([tail, p + nose_v]), color=color, linewidth=1.2)
            ax.plot(*np.column_stack([tail, tail + fin_v]), color=color, linewidth=1.2)
            ax.scatter(*(p + nose_v), color=color, s=6)
    ax.set_xlabel("east [ft]")
    ax.set_ylabel("north [ft]")
    ax.set_zlabel("altitude [ft]")
    ax.legend(loc="upper left", fontsize=8)
    if fig is not None:
        if title:
            ax.set_title(
                f"{title}\n(ground track dashed; attitude every {marker_every_s:g} s)", fontsize=10
            )
        fig.tight_layout()
    return ax.figure


__all__ = ["body_axes_ned", "plot_flightpath"]
