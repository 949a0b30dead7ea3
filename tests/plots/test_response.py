"""Tests of the time-response figure (``flightctl.plots.response``): headless, and the user's
matplotlib backend and pyplot state are left alone."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

import numpy as np

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(n: int = 20):
    t = np.linspace(0.0, 1.0, n)
    ramp = np.linspace(0.0, 0.05, n)[:, None] * np.ones((1, 3))
    return SimpleNamespace(time_s=t, x1=ramp, surfaces=-ramp, references=ramp * 0.9, diverged=False)


def test_png_without_pyplot_and_without_a_backend_switch():
    # In a fresh interpreter: a backend chosen by the user beforehand must survive, and pyplot
    # must be neither imported nor given a figure.
    code = """
import sys
import matplotlib
matplotlib.use("svg")
from flightctl.plots import response
before = matplotlib.get_backend()
sys.modules.pop("matplotlib.pyplot", None)
fig = response.plot_response([(RUN, "run", "-")], title="t")
png = response.figure_png(fig)
assert png.startswith(PNG), png[:8]
assert fig._repr_png_() == png and fig.png() == png  # what a notebook displays
assert len(fig.axes) == 6
assert matplotlib.get_backend() == before == "svg", matplotlib.get_backend()
assert "matplotlib.pyplot" not in sys.modules
print("ok")
"""
    setup = (
        "import numpy as np\nfrom types import SimpleNamespace\n"
        f"PNG = {PNG_MAGIC!r}\n"
        "n = 20\nramp = np.linspace(0.0, 0.05, n)[:, None] * np.ones((1, 3))\n"
        "RUN = SimpleNamespace(time_s=np.linspace(0, 1, n), x1=ramp, surfaces=-ramp,"
        " references=0.9 * ramp, diverged=False)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", setup + code],
        capture_output=True,
        text=True,
        env={k: v for k, v in os.environ.items() if k != "MPLBACKEND"},
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_draws_into_axes_given_by_the_caller():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from flightctl.plots.response import figure_png, plot_response

    fig = Figure()
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2)
    assert plot_response([(_run(), "run", "-")], axes=axes) is fig
    assert all(len(ax.lines) >= 1 for ax in axes.ravel())
    assert len(axes[0, 0].lines) == 2  # the run and the filtered command
    assert figure_png(axes).startswith(PNG_MAGIC)


def test_returns_a_figure_whose_panels_are_the_papers():
    from flightctl.figure import Figure
    from flightctl.plots.response import PANELS, plot_response

    run = _run()
    fig = plot_response([(run, "run", "-")])
    assert isinstance(fig, Figure)
    assert [ax.get_ylabel() for ax in fig.axes] == [PANELS[i][3] for i in (0, 3, 1, 4, 2, 5)]
    np.testing.assert_allclose(fig.axes[0].lines[0].get_ydata(), np.degrees(run.x1[:, 0]))
    np.testing.assert_allclose(fig.axes[1].lines[0].get_ydata(), np.degrees(run.surfaces[:, 0]))
