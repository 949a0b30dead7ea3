"""Tests of the exact linearisation (``flightctl.analysis.linearize``): A, B, C, D against central
differences of the plant, and the python-control conversion."""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.linearize import linearize, outputs
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.aero.tables import TableAero
from flightctl.model.dynamics import F16
from flightctl.model.state import INPUT_NAMES, NU, NX, STATE_NAMES, X

# Central differences with step h_j = H_REL * max(1, |z_j|): truncation error h^2 |f'''| / 6 is
# ~1e-12 for these smooth functions, round-off is eps * |f| / h ~ 2.2e-16 * 500 / 1e-6 ~ 1e-7
# (|f| <= ~500 ft/s for north_dot), so entries agree to ATOL_FD + RTOL_FD * |J|.
H_REL = 1e-6
ATOL_FD = 1e-6
RTOL_FD = 1e-6
# Kinks: 10,000 ft is a row of the engine's thrust tables (piecewise linear in altitude), so the
# plant is not differentiable in alt there. CasADi differentiates fmin/fmax at a tie as the mean
# of the two branches, so the "exact" alt column is the mean of the one-sided slopes, which is
# what a central difference gives too; test_kink_at_engine_altitude_row checks that it is a real
# kink. The table aero is taken off its breakpoints (see _plant_and_point).
KINK_COLUMN = "alt"
# A real kink: the one-sided slopes of vt_dot in alt differ by more than this [ft/s^2 per ft]
# (they are 3.7e-5 and -1.0e-5 at the paper trim), far above their O(h) truncation error.
KINK_MIN_JUMP = 1e-5
OUTPUTS = ("nz", "ny", "alpha", "q")


def _plant_and_point(aero: str):
    """The paper's trim (500 ft/s, 10,000 ft). For the tables a trim point has beta = 0, a
    breakpoint of the lateral tables, so they are linearised at the trim with a small sideslip
    and body rates added (any point will do: linearisation is not tied to equilibrium)."""
    plant = F16() if aero == "morelli" else F16(aero=TableAero())
    res = trim(plant, TrimCondition(500.0, 10000.0))
    assert res.converged, res.message
    x, u = res.state.copy(), res.input.copy()
    if aero == "tables":
        x[[X.BETA, X.P, X.R]] = (0.03, 0.05, -0.02)
        u[2:] = (0.01, -0.015)
    return plant, x, u


@functools.cache
def _plant_function(plant) -> ca.Function:
    """[f; y](x, u) as a CasADi function evaluated numerically (its numeric evaluation equals the
    NumPy path of ``state_derivative``: tests/model/test_dynamics.py)."""
    x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NU)
    y = ca.vertcat(plant.derivative(x, u), *outputs(plant, x, u, OUTPUTS))
    return ca.Function("f_and_y", [x, u], [y])


def _eval(plant, x, u):
    return np.asarray(_plant_function(plant)(x, u), dtype=float).ravel()


def _differences(plant, x, u, which):
    """(central, forward, backward) difference matrices of [f; y] in x or u."""
    z = x if which == "x" else u
    f0 = _eval(plant, x, u)
    cols = []
    for j in range(z.size):
        h = H_REL * max(1.0, abs(z[j]))
        zp, zm = z.copy(), z.copy()
        zp[j] += h
        zm[j] -= h
        fp = _eval(plant, zp, u) if which == "x" else _eval(plant, x, zp)
        fm = _eval(plant, zm, u) if which == "x" else _eval(plant, x, zm)
        cols.append(((fp - fm) / (2 * h), (fp - f0) / h, (f0 - fm) / h))
    return [np.column_stack([c[k] for c in cols]) for k in range(3)]


@pytest.mark.parametrize("aero", ["morelli", "tables"])
def test_jacobians_equal_central_differences(aero):
    plant, x, u = _plant_and_point(aero)
    lin = linearize(plant, x, u, output_names=OUTPUTS)
    rows = [f"{n}_dot" for n in STATE_NAMES] + list(OUTPUTS)
    for which, exact, names in (
        ("x", np.vstack([lin.a, lin.c]), STATE_NAMES),
        ("u", np.vstack([lin.b, lin.d]), INPUT_NAMES),
    ):
        central, _, _ = _differences(plant, x, u, which)
        bad = np.abs(exact - central) > ATOL_FD + RTOL_FD * np.abs(central)
        assert not bad.any(), f"{aero}: Jacobian differs from central differences in " + ", ".join(
            f"d{rows[i]}/d{names[j]} (exact {exact[i, j]:.10g}, FD {central[i, j]:.10g})"
            for i, j in zip(*np.nonzero(bad), strict=True)
        )


def test_kink_at_engine_altitude_row():
    """At 10,000 ft the thrust tables have a row: one-sided slopes differ, and the linearisation
    takes their mean (so it is not a one-sided derivative: a caveat for users)."""
    plant, x, u = _plant_and_point("morelli")
    lin = linearize(plant, x, u, output_names=OUTPUTS)
    _, fwd, bwd = _differences(plant, x, u, "x")
    j = STATE_NAMES.index(KINK_COLUMN)
    jump = abs(fwd[X.VT, j] - bwd[X.VT, j])
    assert jump > KINK_MIN_JUMP, f"no kink in vt_dot at the engine row: jump {jump:.3g}"
    mean = 0.5 * (fwd[X.VT, j] + bwd[X.VT, j])
    assert lin.a[X.VT, j] == pytest.approx(mean, rel=1e-4, abs=ATOL_FD), "dvt_dot/dalt"


def test_linear_model_metadata():
    plant, x, u = _plant_and_point("morelli")
    lin = linearize(plant, x, u, output_names=("nz", "alpha"))
    assert lin.a.shape == (13, 13) and lin.b.shape == (13, 4)
    assert lin.c.shape == (2, 13) and lin.d.shape == (2, 4)
    assert lin.state_names == STATE_NAMES and lin.input_names == INPUT_NAMES
    assert lin.output_units == ("g", "rad")
    # nz is about 1 g in level flight (lift = weight less the thrust component).
    assert float(outputs(plant, x, u, ["nz"])[0]) == pytest.approx(1.0, abs=0.01)
    assert np.array_equal(lin.c[1], np.eye(13)[X.ALPHA]), "alpha output row of C"
    d = lin.to_dict()
    assert np.allclose(np.array(d["A"]), lin.a) and d["output_names"] == ["nz", "alpha"]


def test_to_statespace_names():
    control = pytest.importorskip("control")
    plant, x, u = _plant_and_point("morelli")
    lin = linearize(plant, x, u, output_names=("nz", "q"))
    sys = lin.to_statespace()
    assert isinstance(sys, control.StateSpace)
    assert list(sys.state_labels) == list(STATE_NAMES)
    assert list(sys.input_labels) == list(INPUT_NAMES)
    assert list(sys.output_labels) == ["nz", "q"]
    assert np.allclose(sys.A, lin.a) and np.allclose(sys.B, lin.b)
    assert np.allclose(sys.C, lin.c) and np.allclose(sys.D, lin.d)
