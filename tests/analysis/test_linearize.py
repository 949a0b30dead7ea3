"""Tests of the exact linearisation (``flightctl.analysis.linearize``): A, B, C, D against central
differences of the plant, and the python-control conversion."""

from __future__ import annotations

import dataclasses
import functools
import json

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.linearize import LinearModel, check_outputs, linearize, outputs
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.aero.tables import TableAero
from flightctl.model.dynamics import F16
from flightctl.model.state import INPUT_NAMES, NU, NX, STATE_NAMES, U, X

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
        u[[U.AILERON, U.RUDDER]] = (0.01, -0.015)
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


# ----------------------------------------------------------------------------- save and load
def _assert_same_model(got: LinearModel, want: LinearModel) -> None:
    """Every field equal, exactly (arrays with shape and dtype); names the field that differs."""
    for f in dataclasses.fields(LinearModel):
        g, w = getattr(got, f.name), getattr(want, f.name)
        if isinstance(w, np.ndarray):
            assert isinstance(g, np.ndarray) and g.dtype == w.dtype, f.name
            assert g.shape == w.shape and np.array_equal(g, w), f.name
        else:
            assert type(g) is type(w) and g == w, f.name
    assert got == want


@pytest.fixture(scope="module")
def lin_model():
    plant, x, u = _plant_and_point("morelli")
    lin = linearize(plant, x, u, output_names=("nz", "alpha", "q"))
    trim_record = {"converged": True, "residual": 1.5e-16, "condition": {"kind": "level"}}
    return dataclasses.replace(lin, meta={"trim": trim_record})


@pytest.mark.parametrize("suffix", [".npz", ".json"])
@pytest.mark.parametrize("n_outputs", [3, 0])
def test_save_load_round_trip(tmp_path, lin_model, suffix, n_outputs):
    lin = lin_model
    if n_outputs == 0:
        lin = dataclasses.replace(
            lin, c=lin.c[:0], d=lin.d[:0], output_names=(), output_units=(), meta={}
        )
    path = tmp_path / f"lin{suffix}"
    lin.save(path)
    _assert_same_model(LinearModel.load(path), lin)
    assert not [p.name for p in tmp_path.iterdir() if p.name != path.name]  # no temporary left


def test_saved_files_keep_their_layout(tmp_path, lin_model):
    """The layout that ``flightctl linearize --out`` has always written (README)."""
    lin_model.save(tmp_path / "lin.npz")
    lin_model.save(tmp_path / "lin.json")
    with np.load(tmp_path / "lin.npz", allow_pickle=False) as npz:
        assert {"A", "B", "C", "D", "x0", "u0", "state_names", "output_units"} <= set(npz.files)
        assert np.array_equal(npz["A"], lin_model.a)
        assert list(npz["output_names"]) == ["nz", "alpha", "q"]
        assert json.loads(str(npz["trim"])) == lin_model.meta["trim"]
    record = json.loads((tmp_path / "lin.json").read_text())
    assert record["A"] == lin_model.a.tolist() and record["trim"] == lin_model.meta["trim"]
    assert record["state_names"] == list(STATE_NAMES)


def test_save_and_load_reject_bad_files(tmp_path, lin_model):
    with pytest.raises(ValueError, match=r"\.npz or \.json"):
        lin_model.save(tmp_path / "lin.mat")
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="not found"):
        LinearModel.load(tmp_path / "missing.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="junk.npz"):
        LinearModel.load(tmp_path / "junk.npz")
    (tmp_path / "other.json").write_text(json.dumps({"A": [[1.0]]}))
    with pytest.raises(ValueError, match="not a linear model"):
        LinearModel.load(tmp_path / "other.json")
    record = lin_model.to_dict()
    record["B"] = record["B"][:-1]
    (tmp_path / "short.json").write_text(json.dumps(record))
    with pytest.raises(ValueError, match="B has"):
        LinearModel.load(tmp_path / "short.json")
    with pytest.raises(ValueError, match="reserved"):
        dataclasses.replace(lin_model, meta={"A": 1})


def test_check_outputs_names_the_unknown_output():
    assert check_outputs(["nz", "alpha"]) == ("nz", "alpha")
    with pytest.raises(ValueError, match="'gload'.*nz, ny"):
        check_outputs(["nz", "gload"])


def test_the_docs_names_of_the_matrices_and_the_operating_point():
    """A, B, C, D and x0, u0 as the docs and the saved files name them (issue 17 item 9)."""
    from flightctl.analysis.trim import TrimCondition, trim
    from flightctl.model.dynamics import F16

    plant = F16()
    res = trim(plant, TrimCondition(500.0, 10000.0))
    assert res.x0 is res.state and res.u0 is res.input
    lin = linearize(plant, res.x0, res.u0)
    for upper, lower in zip("ABCD", "abcd"):
        assert getattr(lin, upper) is getattr(lin, lower)
    assert lin.A.shape == (13, 13) and lin.B.shape == (13, 4)
