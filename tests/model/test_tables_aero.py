"""Tests of the Stevens & Lewis table aerodynamics (``flightctl.model.aero.tables``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from flightctl.data import load
from flightctl.model.aero.tables import TableAero

_CASES_FILE = Path(__file__).resolve().parents[1] / "data" / "verification_cases.json"
_SECTION = json.loads(_CASES_FILE.read_text(encoding="utf-8"))[
    "d_table_aero_coefficient_check_cases_garza_morelli"
]
CASES = {case["name"]: case for case in _SECTION["cases"]}

SL = load("stevens_lewis")
GEOM = SL["mass_and_geometry"]
B, CBAR, XCGR = GEOM["b_ft"], GEOM["cbar_ft"], GEOM["xcgr"]

# The DAVE-ML outputs are printed to ~1e-8..1e-14 but come from Morelli's MATLAB; an independent
# implementation reproduces them to <= 5.3e-7, so 1e-6 (the tolerance stated with the cases).
TOL_DAVEML = 1e-6
# Expected book-minus-EAM difference of Cl in 'Skewed inputs' (older vs newer CL table at
# alpha = 16.2 deg), as recorded in the section note; checked to its printed digits.
SKEWED_CL_BOOK_SHIFT = -0.00179
TOL_SKEWED_SHIFT = 5e-6
# Pure float arithmetic versus the same expression graph evaluated by CasADi.
TOL_NUMERIC = 1e-12

COEFFS = ("CX", "CY", "CZ", "Cl", "Cm", "Cn")


def _evaluate(model: TableAero, inputs: dict) -> dict[str, float]:
    """Coefficients for a check-case ``inputs`` record (degrees converted to rad here)."""
    rad = math.radians
    out = model.coefficients(
        rad(inputs["alpha_deg"]),
        rad(inputs["beta_deg"]),
        inputs["p_rad_s"],
        inputs["q_rad_s"],
        inputs["r_rad_s"],
        inputs["VT_ft_s"],
        rad(inputs["el_deg"]),
        rad(inputs["ail_deg"]),
        rad(inputs["rdr_deg"]),
        inputs["xcg"],
        B,
        CBAR,
    )
    return dict(zip(COEFFS, (float(c) for c in out), strict=True))


def test_case_count():
    assert len(CASES) == 17


@pytest.mark.parametrize("name", sorted(CASES))
def test_daveml_check_cases_eam(name):
    case = CASES[name]
    got = _evaluate(TableAero(variant="eam"), case["inputs"])
    for coeff, expected in case["outputs"].items():
        assert got[coeff] == pytest.approx(expected, abs=TOL_DAVEML), (
            f"{name}: {coeff} = {got[coeff]!r}, DAVE-ML gives {expected!r}"
        )


@pytest.mark.parametrize("name", sorted(CASES))
def test_daveml_check_cases_book(name):
    """The book tables agree too, except Cl of 'Skewed inputs' (the CL table revision)."""
    case = CASES[name]
    got = _evaluate(TableAero(variant="book"), case["inputs"])
    for coeff, expected in case["outputs"].items():
        if name == "Skewed inputs" and coeff == "Cl":
            shift = got[coeff] - expected
            assert shift == pytest.approx(SKEWED_CL_BOOK_SHIFT, abs=TOL_SKEWED_SHIFT), (
                f"{name}: book Cl - DAVE-ML Cl = {shift!r}, expected about {SKEWED_CL_BOOK_SHIFT}"
            )
        else:
            assert got[coeff] == pytest.approx(expected, abs=TOL_DAVEML), (
                f"{name}: {coeff} = {got[coeff]!r} (book tables), DAVE-ML gives {expected!r}"
            )


def test_unknown_variant_rejected():
    with pytest.raises(ValueError, match="variant"):
        TableAero(variant="hifi")


def test_ranges_and_name():
    model = TableAero()
    assert model.name == "tables"
    assert model.alpha_range_rad == pytest.approx((math.radians(-10), math.radians(45)))
    assert model.beta_range_rad == pytest.approx((math.radians(-30), math.radians(30)))


def _continuation(alphas, values, alpha_deg):
    """Straight continuation of the end segment of ``values(alphas)`` to ``alpha_deg``."""
    if alpha_deg > alphas[-1]:
        (x0, x1), (y0, y1) = alphas[-2:], values[-2:]
    else:
        (x0, x1), (y0, y1) = alphas[:2], values[:2]
    return y0 + (y1 - y0) * (alpha_deg - x0) / (x1 - x0)


@pytest.mark.parametrize("alpha_deg", [-17.5, -12.0, 47.0, 55.0])
def test_alpha_extrapolation_continues_end_segment(alpha_deg):
    aero = SL["aero_tables"]
    alphas = aero["CX"]["col_breakpoints_alpha_deg"]
    row_el0 = aero["CX"]["row_breakpoints_de_deg"].index(0)
    row_b10 = aero["CL"]["row_breakpoints_abs_beta_deg"].index(10)
    expected = {
        "CX": _continuation(alphas, aero["CX"]["data"][row_el0], alpha_deg),
        "CZ": _continuation(alphas, aero["CZ"]["CZ0"], alpha_deg),
        "Cm": _continuation(alphas, aero["CM"]["data"][row_el0], alpha_deg),
        "Cl": _continuation(alphas, aero["CL"]["data"][row_b10], alpha_deg),
        "Cn": _continuation(alphas, aero["CN"]["data"][row_b10], alpha_deg),
    }
    model = TableAero(variant="book")
    a = math.radians(alpha_deg)
    # beta = 0 for the longitudinal terms; beta = +10 deg (a CL/CN breakpoint) for Cl and Cn.
    # xcg = xcgr and zero rates remove the c.g. and damping terms.
    lon = model.coefficients(a, 0.0, 0.0, 0.0, 0.0, 500.0, 0.0, 0.0, 0.0, XCGR, B, CBAR)
    lat = model.coefficients(
        a, math.radians(10), 0.0, 0.0, 0.0, 500.0, 0.0, 0.0, 0.0, XCGR, B, CBAR
    )
    got = {"CX": lon.cx, "CZ": lon.cz, "Cm": lon.cm, "Cl": lat.cl, "Cn": lat.cn}
    for coeff, value in expected.items():
        assert float(got[coeff]) == pytest.approx(value, abs=TOL_NUMERIC), (
            f"{coeff} at alpha = {alpha_deg} deg is not the linear continuation"
        )


@pytest.mark.parametrize("variant", ["book", "eam"])
def test_numeric_and_symbolic_agree(variant):
    model = TableAero(variant=variant)
    names = ("alpha", "beta", "p", "q", "r", "vt", "de", "da", "dr", "xcg")
    syms = [ca.SX.sym(n) for n in names]
    out = model.coefficients(*syms, B, CBAR)
    fun = ca.Function("table_aero", syms, [ca.vertcat(*out)])
    rng = np.random.default_rng(1538)
    deg = np.radians
    for _ in range(25):
        point = [
            deg(rng.uniform(-15.0, 50.0)),  # alpha, including both extrapolated ends
            deg(rng.uniform(-35.0, 35.0)),  # beta
            rng.uniform(-2.0, 2.0),  # p
            rng.uniform(-1.0, 1.0),  # q
            rng.uniform(-1.0, 1.0),  # r
            rng.uniform(150.0, 900.0),  # vt
            deg(rng.uniform(-26.0, 26.0)),  # de
            deg(rng.uniform(-21.5, 21.5)),  # da
            deg(rng.uniform(-30.0, 30.0)),  # dr
            rng.uniform(0.2, 0.4),  # xcg
        ]
        numeric = np.array([float(c) for c in model.coefficients(*point, B, CBAR)])
        symbolic = np.asarray(fun(*point)).ravel()
        np.testing.assert_allclose(symbolic, numeric, rtol=0, atol=TOL_NUMERIC)


@pytest.mark.parametrize("variant", ["book", "eam"])
@pytest.mark.parametrize("alpha_deg", [-12.0, 0.0, 7.3, 28.6, 47.0])
def test_symmetric_flight_has_no_lateral_coefficients(variant, alpha_deg):
    model = TableAero(variant=variant)
    # beta = p = r = da = dr = 0; nonzero q, de and an off-reference c.g.
    out = model.coefficients(
        alpha=math.radians(alpha_deg),
        beta=0.0,
        p=0.0,
        q=0.4,
        r=0.0,
        vt=500.0,
        de=math.radians(-3.0),
        da=0.0,
        dr=0.0,
        xcg=0.3,
        b=B,
        cbar=CBAR,
    )
    for coeff, value in zip(("cy", "cl", "cn"), (out.cy, out.cl, out.cn), strict=True):
        assert float(value) == 0.0, f"{coeff} = {float(value)!r} in symmetric flight"
