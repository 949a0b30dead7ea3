"""flightctl in a Jupyter notebook, executed cell by cell in a real IPython kernel (nbclient):
a controller class defined in a cell, then the cell edited and run again, flies its new law
(recompiled, no "registered already"); figures and results display themselves; the user's
matplotlib backend is left alone.

The reference for the redefined law is a second kernel that only ever saw the edited cell:
the re-run must give the same numbers, and numbers different from the first law's."""

from __future__ import annotations

import json

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

LAW = """
import casadi as ca
from dataclasses import dataclass, field
from flightctl import (
    Controller, ControlOutput, GainSet, X, gain, register_controller, solve3, split_terms
)

@dataclass(frozen=True)
class InversionGains(GainSet):
    k_att: float = gain(2.5, "1/s", "attitude error -> body-rate request")

@register_controller
@dataclass(frozen=True)
class Inversion(Controller):
    name = "nb-inversion"
    description = "dynamic inversion defined in a notebook cell"
    gains: InversionGains = field(default_factory=InversionGains)

    def law(self, ctx, state, gains):
        x = ctx.x
        x1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])
        x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
        m = split_terms(ctx.model, x, ctx.thrust)
        x2_request = solve3(m.g1, ctx.ref.x1d_dot - gains.k_att * (x1 - ctx.ref.x1d) - m.f1 - m.f1g)
        u = solve3(m.g2, -RATE * (x2 - x2_request) - m.f2 - m.f2a @ x2)
        return ControlOutput(u=u)
"""

FLY = """
from flightctl import ClosedLoopConfig, controller, simulate, summary
t = simulate(ClosedLoopConfig(controller=controller("nb-inversion")), duration_s=1.0)
print("SUMMARY", json.dumps(summary(t)["max_abs_error_deg"]))
"""


def _cell(code: str):
    return nbformat.v4.new_code_cell(code)


def _run(cells: list[str], tmp_path):
    nb = nbformat.v4.new_notebook(cells=[_cell(c) for c in cells])
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError (with the traceback) if a cell fails
    return nb


def _printed(cell, tag: str) -> list[str]:
    text = "".join(o.get("text", "") for o in cell.outputs if o.output_type == "stream")
    return [line.split(" ", 1)[1] for line in text.splitlines() if line.startswith(tag + " ")]


def test_a_notebook_redefines_a_controller_and_shows_figures_and_results(tmp_path):
    setup = "import json, matplotlib\nBACKEND = matplotlib.get_backend()\nRATE = 8.0"
    edited = "RATE = 3.0  # the cell edited: a softer rate loop, in the law itself"
    nb = _run(
        [
            setup,
            LAW,
            FLY,
            edited + "\n" + LAW,  # the same cell run again, edited
            FLY,
            "from flightctl.plots.response import plot_response\nplot_response([t])",
            "t",
            "from flightctl import F16, TrimCondition, linearize, trim\n"
            "res = trim(F16(), TrimCondition(speed_fps=500.0, altitude_ft=10000.0))\nres",
            "linearize(F16(), res.state, res.input)",
            "print('BACKEND', BACKEND == matplotlib.get_backend(), matplotlib.get_backend())",
        ],
        tmp_path,
    )
    cells = nb.cells
    assert not [o for c in cells for o in c.outputs if o.output_type == "error"]
    first = json.loads(_printed(cells[2], "SUMMARY")[0])
    second = json.loads(_printed(cells[4], "SUMMARY")[0])
    fresh = _run([setup, edited + "\n" + LAW, FLY], tmp_path)
    reference = json.loads(_printed(fresh.cells[2], "SUMMARY")[0])
    assert second == reference  # the edited law was compiled anew, not the first one reused
    assert abs(second["phi"] - first["phi"]) > 1e-3 * max(abs(first["phi"]), 1e-6)

    def shown(cell) -> dict:
        (out,) = [o for o in cell.outputs if o.output_type == "execute_result"]
        return out["data"]

    figure = shown(cells[5])
    assert "image/png" in figure  # the figure shows itself inline
    assert "Trajectory" in shown(cells[6])["text/html"]
    assert "nb-inversion" in shown(cells[6])["text/html"]
    assert "TrimResult" in shown(cells[7])["text/html"]
    assert "LinearModel" in shown(cells[8])["text/html"]
    assert _printed(cells[9], "BACKEND")[0].startswith("True")
