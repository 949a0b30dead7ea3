"""The 3-D flight-path figure: what it draws, where, and that it stays off pyplot."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flightctl.model.state import X
from flightctl.plots.flightpath import body_axes_ned, plot_flightpath
from flightctl.plots.response import figure_png
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import simulate


@pytest.fixture(scope="module")
def turn():
    return simulate(ClosedLoopConfig(), scenario("coordinated-turn"))


@pytest.mark.parametrize(
    "phi, theta, psi, nose, wing",
    [
        (0, 0, 0, (1, 0, 0), (0, 1, 0)),  # level, heading north: right wing points east
        (0, 0, 90, (0, 1, 0), (-1, 0, 0)),  # heading east: right wing points south
        (0, 30, 0, (math.cos(math.pi / 6), 0, -0.5), (0, 1, 0)),  # nose up = up is -down
        (90, 0, 0, (1, 0, 0), (0, 0, 1)),  # banked right 90 deg: right wing points down
    ],
)
def test_body_axes_of_known_attitudes(phi, theta, psi, nose, wing):
    bx, by, bz = body_axes_ned(*np.radians([phi, theta, psi]))
    assert bx == pytest.approx(nose, abs=1e-12)
    assert by == pytest.approx(wing, abs=1e-12)
    assert np.cross(bx, by) == pytest.approx(bz, abs=1e-12)  # right-handed, orthonormal


def test_path_ground_track_and_attitude_symbols(turn):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    fig = plot_flightpath([(turn, "turn", "-")], title="turn", marker_every_s=5.0)
    assert plt.get_fignums() == before  # its own canvas, not a pyplot figure
    (ax,) = fig.axes
    lines = ax.get_lines()
    path = lines[0]
    east, north, alt = path.get_data_3d()
    assert east == pytest.approx(turn.states[:, X.EAST])
    assert north == pytest.approx(turn.states[:, X.NORTH])
    assert alt == pytest.approx(turn.states[:, X.ALT])
    track = lines[1]
    te, tn, tz = track.get_data_3d()
    assert te == pytest.approx(east) and tn == pytest.approx(north)
    assert np.all(tz == tz[0]) and tz[0] <= alt.min()  # on the floor of the box
    # every 5 s of 20: 5 symbols of 3 segments (wings, fuselage, fin)
    symbols = lines[2:]
    assert len(symbols) == 15
    # the fuselage of the symbol at 10 s points along the velocity's heading (beta ~ 0)
    k = 2000
    fus = symbols[3 * 2 + 1].get_data_3d()
    tail = np.array([c[0] for c in fus])
    tip = np.array([c[1] for c in fus])
    xlim, ylim, zlim = ax.get_xlim(), ax.get_ylim(), ax.get_zlim()
    box = ax.get_box_aspect()
    span = np.array([np.ptp(xlim), np.ptp(ylim), np.ptp(zlim)])
    seen = (tip - tail) / span * box  # as drawn: equal length on every axis of the box
    heading = math.degrees(math.atan2(seen[0], seen[1]))
    assert heading == pytest.approx(math.degrees(turn.states[k, X.PSI]), abs=0.5)
    climb = math.degrees(math.atan2(seen[2], math.hypot(seen[0], seen[1])))
    assert climb == pytest.approx(math.degrees(turn.states[k, X.THETA]), abs=0.5)
    png = figure_png(fig)
    assert png.startswith(b"\x89PNG\r\n\x1a\n") and len(png) > 20_000
    assert figure_png(ax) == png == fig._repr_png_()  # axes or figure; as a notebook shows it


def test_diverged_run_is_marked(turn):
    n = 900
    short = replace(
        turn,
        time_s=turn.time_s[:n],
        states=turn.states[:n],
        diverged=True,
        reason="test",
    )
    (ax,) = plot_flightpath([short, turn]).axes
    crosses = [c for c in ax.collections if len(c.get_offsets()) == 1]
    assert len(crosses) >= 3  # two starts and the diverged end
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["backstepping"] * 2


def test_into_axes_of_ones_own():
    from matplotlib.figure import Figure

    fig = Figure()
    ax = fig.add_subplot(projection="3d")
    t = simulate(ClosedLoopConfig(), scenario("coordinated-turn"), duration_s=1.0)
    assert plot_flightpath([t], ax=ax) is fig
    assert len(ax.get_lines()) == 2 + 3  # path, track, one symbol (at t = 0)


def test_bad_input():
    with pytest.raises(ValueError, match="at least one"):
        plot_flightpath([])
