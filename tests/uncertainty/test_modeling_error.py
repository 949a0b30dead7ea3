"""Tests of the controller modeling-error scheme (``flightctl.uncertainty.modeling_error``).

Expected numbers come from the paper's Table 1 (read straight from the JSON data file) or from
independent arithmetic on the nominal coefficient functions, never from the code under test.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.components import ALPHA_ONLY, MOMENT_COEFFICIENTS, component_function
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.params import f16_params
from flightctl.uncertainty import modeling_error as me

_DATA = Path(me.__file__).resolve().parents[1] / "data" / "lee_kim_2001_table1.json"
TABLE1 = json.loads(_DATA.read_text(encoding="utf-8"))["average_error_percent"]
# Theory note Sec. 6: |E_j - Table1_j| < 0.05 percentage points.
TOL_TABLE1_PP = 0.05
# Ratio of two doubles, each a few roundings from exact.
TOL_RATIO = 1e-12
# |C_j| above which the pointwise ratio is meaningful (theory Sec. 6).
C_MIN = 1e-9
# Same expression graph, symbolic factors substituted versus numeric factors.
TOL_SYMBOLIC = 1e-12

PAR = f16_params()
FUN = component_function(MorelliAero(), PAR.b_ft, PAR.cbar_ft, PAR.xcg)


def _grid_values():
    """Nominal C_j on the full 1-deg Morelli grid (alpha -10..45, beta -30..30 deg), by name."""
    a, b = np.meshgrid(np.arange(-10, 46), np.arange(-30, 31), indexing="ij")
    a, b = np.radians(a.ravel()), np.radians(b.ravel())
    return FUN.map(a.size).call({"alpha": a[None, :], "beta": b[None, :]})


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "set.toml"
    path.write_text(text, encoding="utf-8")
    return path


# --- Table 1 -------------------------------------------------------------------------------------


def test_table1_file_has_13_coefficients_in_order():
    assert tuple(TABLE1) == MOMENT_COEFFICIENTS


def test_paper_preset_reproduces_table1():
    errors = me.average_errors(me.paper())
    for name in MOMENT_COEFFICIENTS:
        assert abs(errors[name] - TABLE1[name]) < TOL_TABLE1_PP, name


def test_paper_factors_are_table1_over_100():
    for name, e in zip(MOMENT_COEFFICIENTS, me.paper().e, strict=True):
        assert e == pytest.approx(TABLE1[name] / 100.0, abs=1e-15)


def test_table1_comparison_rows():
    rows = me.table1_comparison()
    assert [r[0] for r in rows] == list(MOMENT_COEFFICIENTS)
    for name, paper_pct, ours, diff in rows:
        assert paper_pct == TABLE1[name]
        assert abs(diff) < TOL_TABLE1_PP and diff == pytest.approx(ours - paper_pct)


def test_no_error_gives_zero_average_error():
    assert all(v == 0.0 for v in me.average_errors(me.none()).values())


def test_pointwise_ratio_is_one_plus_e():
    values = _grid_values()
    hat = me.perturbed_components(values, me.paper())
    checked = 0
    for name in MOMENT_COEFFICIENTS:
        c, chat = np.asarray(values[name]).ravel(), np.asarray(hat[name]).ravel()
        mask = np.abs(c) > C_MIN
        expected = 1.0 + TABLE1[name] / 100.0
        np.testing.assert_allclose(chat[mask] / c[mask], expected, rtol=TOL_RATIO, err_msg=name)
        checked += int(mask.sum())
    assert checked > 1000


def test_forces_stay_exact():
    values = _grid_values()
    hat = me.perturbed_components(values, me.paper())
    for name in set(values) - set(MOMENT_COEFFICIENTS):
        np.testing.assert_array_equal(np.asarray(hat[name]), np.asarray(values[name]))


def test_average_errors_are_sum_normalised_absolute_errors_of_either_sign():
    """E_j of the code under test against 100 |e_j|: Chat - C = e C, so the sum-normalised mean
    absolute error is |e_j| whatever the sign of e_j or of C (a version without the absolute
    value, or normalised pointwise where C crosses zero, fails here)."""
    factors = {"Cl": -0.3, "Cm": 0.7, "Cmde": 0.2, "Cn": -0.45, "Clp": 0.1}
    got = me.average_errors(me.ModelingError.from_mapping(factors))
    for name in MOMENT_COEFFICIENTS:
        assert got[name] == pytest.approx(100.0 * abs(factors.get(name, 0.0)), abs=1e-9), name


def test_average_errors_use_the_morelli_fit_grid():
    """G_j: alpha -10..45 deg (56 points) and, for (alpha, beta) functions, beta -30..30 deg."""
    a, b = me.evaluation_points("Clp")
    assert a.size == 56 and a.min() == -10 and a.max() == 45 and np.all(b == 0)
    a, b = me.evaluation_points("Cl")
    assert a.size == 56 * 61 and b.min() == -30 and b.max() == 30


# --- grid ----------------------------------------------------------------------------------------


def test_grid_definition():
    alpha, beta = me.fit_grid()
    assert alpha.size == 56 and beta.size == 61
    np.testing.assert_array_equal(alpha, np.arange(-10.0, 46.0))
    np.testing.assert_array_equal(beta, np.arange(-30.0, 31.0))


@pytest.mark.parametrize("name", MOMENT_COEFFICIENTS)
def test_evaluation_points(name):
    a, b = me.evaluation_points(name)
    if name in ALPHA_ONLY:
        assert a.size == 56 and np.all(b == 0.0)
    else:
        assert a.size == 56 * 61
        assert len(set(zip(a.tolist(), b.tolist(), strict=True))) == 56 * 61


def test_grid_step_must_divide_range():
    with pytest.raises(ValueError, match="divide"):
        me.fit_grid(0.7)


# --- validation ----------------------------------------------------------------------------------


def _with(name: str, value: float) -> tuple[float, ...]:
    e = [0.0] * 13
    e[MOMENT_COEFFICIENTS.index(name)] = value
    return tuple(e)


@pytest.mark.parametrize("name", me.CONTROL_DERIVATIVES)
@pytest.mark.parametrize("value", [-0.6, -0.5, -1.0, -1.5])
def test_control_derivative_factor_rejected(name, value):
    with pytest.raises(ValueError, match=name):
        me.ModelingError(_with(name, value))


@pytest.mark.parametrize("name", me.CONTROL_DERIVATIVES)
def test_control_derivative_factor_accepted(name):
    assert me.ModelingError(_with(name, -0.4)).scale(name) == pytest.approx(0.6)
    assert me.ModelingError(_with(name, 3.0)).scale(name) == pytest.approx(4.0)


def test_other_coefficients_may_shrink_but_not_flip():
    assert me.ModelingError(_with("Clp", -0.9)).scale("Clp") == pytest.approx(0.1)
    with pytest.raises(ValueError, match="flips"):
        me.ModelingError(_with("Cm", -1.0))


@pytest.mark.parametrize("bad", [(0.0,) * 12, (0.0,) * 14])
def test_wrong_length(bad):
    with pytest.raises(ValueError, match="exactly 13"):
        me.ModelingError(bad)


@pytest.mark.parametrize("value", [math.nan, math.inf])
def test_non_finite_factor(value):
    with pytest.raises(ValueError, match="finite"):
        me.ModelingError(_with("Cn", value))


def test_accessors():
    err = me.ModelingError(_with("Cnr", 0.25), "x")
    assert err.as_array()[MOMENT_COEFFICIENTS.index("Cnr")] == 0.25
    assert err.to_dict() == {
        "name": "x",
        "factors": dict(zip(MOMENT_COEFFICIENTS, _with("Cnr", 0.25), strict=True)),
    }
    with pytest.raises(ValueError, match="accepted names"):
        err.scale("Cx")


# --- TOML ----------------------------------------------------------------------------------------


def test_toml_factors(tmp_path):
    text = '[modeling_error]\nname = "pitch"\nfactors = { Cm = 0.5, Cmde = -0.2 }\n'
    err = me.from_toml(_write(tmp_path, text))
    expected = dict.fromkeys(MOMENT_COEFFICIENTS, 0.0) | {"Cm": 0.5, "Cmde": -0.2}
    assert err.name == "pitch"
    assert err.to_dict()["factors"] == expected


def test_toml_percent_and_default_name(tmp_path):
    err = me.from_toml(_write(tmp_path, "[modeling_error]\npercent = { Cndr = 50 }\n"))
    assert err.name == "set" and err.e == _with("Cndr", 0.5)


def test_preset_dispatch(tmp_path):
    path = _write(tmp_path, "[modeling_error]\npercent = { Cl = 10 }\n")
    assert me.preset(path).e == _with("Cl", 0.1)
    assert me.preset(str(path)).e == _with("Cl", 0.1)
    assert me.preset("none") == me.none()
    assert me.preset("paper") == me.paper()
    with pytest.raises(ValueError, match="none, paper"):
        me.preset("table1")


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("[modeling_error]\nfactors = { Cx = 0.1 }\n", "'Cx'.*accepted names: Cl, Clp"),
        ("[modeling_error]\nfactor = { Cl = 0.1 }\n", "'factor'.*accepted: name, factors, percent"),
        ("[modeling_error]\nfactors = { Cl = 0.1 }\n[other]\nx = 1\n", "'other'"),
        ("[modeling_error]\nfactors = { Cl = 'big' }\n", "Cl must be a number, got str"),
        ("[modeling_error]\nfactors = { Cl = true }\n", "Cl must be a number, got bool"),
        ("[modeling_error]\nfactors = 0.5\n", "inline table"),
        ("[modeling_error]\nname = 3\nfactors = { Cl = 0.1 }\n", "name must be a string"),
        ("[modeling_error]\nfactors = { Cl = nan }\n", "Cl is nan.*finite"),
        ("[modeling_error]\npercent = { Cm = inf }\n", "Cm is inf.*finite"),
        ("[modeling_error]\npercent = { Cmde = -60 }\n", "Cmde.*-0.6.*rho"),
        ("[modeling_error]\nfactors = { Cl = 0.1 }\npercent = { Cl = 10 }\n", "exactly one of"),
        ("[modeling_error]\nname = 'x'\n", "exactly one of"),
        ("name = 'x'\n", r"\[modeling_error\]"),
        ("[modeling_error\n", "not valid TOML"),
    ],
)
def test_toml_errors(tmp_path, text, pattern):
    path = _write(tmp_path, text)
    with pytest.raises(ValueError, match=pattern) as info:
        me.from_toml(path)
    assert str(path) in str(info.value)


def test_toml_missing_file(tmp_path):
    with pytest.raises(ValueError, match="not found"):
        me.preset(tmp_path / "absent.toml")


# --- symbolic factors ----------------------------------------------------------------------------


def test_symbolic_factors_agree_with_numeric():
    alpha, beta, e = ca.SX.sym("alpha"), ca.SX.sym("beta"), ca.SX.sym("e", 13)
    sym = me.scale_moments(FUN.call({"alpha": alpha, "beta": beta}), e)
    f = ca.Function("hat", [alpha, beta, e], [sym[n] for n in MOMENT_COEFFICIENTS])
    err = me.ModelingError(tuple(np.linspace(-0.4, 2.0, 13)), "ramp")
    for a_deg, b_deg in [(-10.0, -30.0), (5.0, 7.0), (24.9, 0.0), (45.0, 30.0)]:
        a, b = math.radians(a_deg), math.radians(b_deg)
        numeric = me.perturbed_components(FUN.call({"alpha": a, "beta": b}), err)
        got = f(a, b, err.as_array())
        for j, n in enumerate(MOMENT_COEFFICIENTS):
            assert float(got[j]) == pytest.approx(
                float(numeric[n]), rel=TOL_SYMBOLIC, abs=TOL_SYMBOLIC
            )


def test_scale_moments_checks_length_and_keys():
    values = FUN.call({"alpha": 0.1, "beta": 0.0})
    with pytest.raises(ValueError, match="13"):
        me.scale_moments(values, ca.SX.sym("e", 12))
    with pytest.raises(KeyError, match="Cl"):
        me.scale_moments({"Cx": 1.0}, [0.0] * 13)


def test_effectiveness_eigenvalues_of_the_paper_preset_match_the_theory_note():
    """Theory note Sec. 3.2 (a): with all control derivatives over-estimated (Table 1),
    eig(ghat2^-1 g2) at trim is {0.33, 0.40, 0.41}, so the recursion contracts."""
    from flightctl.uncertainty.modeling_error import (
        contraction_radius,
        effectiveness_eigenvalues,
        paper,
    )

    eig = np.sort(np.real(effectiveness_eigenvalues(paper().as_array())))
    np.testing.assert_allclose(eig, [0.33, 0.40, 0.41], atol=0.005)  # printed to 2 digits
    # The radius recomputed from its definition with the affine split at the trim, in NumPy.
    import casadi as ca

    from flightctl.analysis.affine import split_terms
    from flightctl.analysis.trim import TrimCondition, trim
    from flightctl.model.dynamics import F16
    from flightctl.model.params import f16_params

    plant = F16(params=f16_params(inertia_constants="exact"))
    x = trim(plant, TrimCondition(500.0, 10000.0)).state
    thrust = float(plant.thrust(x))
    g2 = np.asarray(split_terms(plant, ca.DM(x), thrust).g2)
    g2hat = np.asarray(split_terms(plant, ca.DM(x), thrust, paper().e).g2)
    rho = np.max(np.abs(np.linalg.eigvals(np.eye(3) - np.linalg.solve(g2hat, g2))))
    assert contraction_radius(paper().as_array()) == pytest.approx(rho, rel=1e-9)
    # The exact model: ghat2 = g2, every eigenvalue 1, radius 0.
    assert contraction_radius(np.zeros(13)) == pytest.approx(0.0, abs=1e-12)
    # Pitch is decoupled at trim (g2 has one elevator entry): its eigenvalue is 1 / (1 + e_Cmde).
    e = np.zeros(13)
    e[7] = 1.5
    assert np.any(np.isclose(np.real(effectiveness_eigenvalues(e)), 1 / 2.5))
