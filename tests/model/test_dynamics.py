"""Tests of the 6-DOF equations (``flightctl.model.dynamics``) against published numbers and
physical properties: Stevens & Lewis Table 3.5-2, symmetric flight, numeric == symbolic ==
compiled, the Morelli c.g. term, the atmospheres and the engine at the check case."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flightctl.model.aero.morelli import MorelliAero, component
from flightctl.model.aero.tables import TableAero
from flightctl.model.atmosphere import US1976, StevensLewisADC
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.params import f16_params
from flightctl.model.state import NX, STATE_NAMES, X
from flightctl.sim.compile import compile_function

_CASES = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "verification_cases.json").read_text(
        encoding="utf-8"
    )
)
CHECK = _CASES["a_state_derivative_check_case"]

# Table 3.5-2 is printed to 7 significant digits and reproduced with the book's rounded c1..c9
# and 1/m = 1.57e-3 to max |error| 1.9e-5 (reference README, "suggested_test_tolerance").
ABS_TABLE_3_5_2 = 1e-4
# With the exact inertia formulas p_dot moves by 2.5e-3 (relative 2e-4): README suggests 3e-4.
REL_TABLE_3_5_2_EXACT = 3e-4
# Lateral derivatives of a symmetric state are exactly zero up to float round-off of O(1e-16)
# terms such as sin(0) * (...); 1e-12 leaves room for the sums of a few such terms.
ABS_SYMMETRIC = 1e-12
# NumPy path vs CasADi SX virtual machine vs generated C: the same operations in a possibly
# different order, so agreement to a few ulps of the largest entry (|xdot| <= ~500).
REL_SAME_GRAPH = 1e-12
# US-1976 density at 10,000 ft printed as 0.0017553 and adc as 0.0017578: half a unit in the
# last printed digit.
ABS_DENSITY = 5e-8
# Thrust at the check case printed as 15912.06 lbf: half a unit in the last digit.
ABS_THRUST = 5e-3

_PUBLISHED_KEYS = (
    "VT_ft_s_dot",
    "alpha_rad_dot",
    "beta_rad_dot",
    "phi_rad_dot",
    "theta_rad_dot",
    "psi_rad_dot",
    "P_rad_s_dot",
    "Q_rad_s_dot",
    "R_rad_s_dot",
    "north_ft_dot",
    "east_ft_dot",
    "altitude_ft_dot",
    "power_percent_dot",
)
_STATE_KEYS = (
    "VT_ft_s",
    "alpha_rad",
    "beta_rad",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "P_rad_s",
    "Q_rad_s",
    "R_rad_s",
    "north_ft",
    "east_ft",
    "altitude_ft",
    "power_percent",
)


def _check_case():
    x = np.array([CHECK["state"][k] for k in _STATE_KEYS])
    c = CHECK["control"]
    u = np.array(
        [
            c["throttle"],
            math.radians(c["elevator_deg"]),
            math.radians(c["aileron_deg"]),
            math.radians(c["rudder_deg"]),
        ]
    )
    published = np.array([CHECK["published_state_derivatives"][k] for k in _PUBLISHED_KEYS])
    return x, u, published


def _book_plant(inertia_constants="rounded") -> F16:
    return F16(
        aero=TableAero(),
        atmosphere=StevensLewisADC(),
        params=f16_params(xcg=CHECK["xcg"], inertia_constants=inertia_constants),
    )


def _differences(got, expected, ok) -> list[str]:
    return [
        f"{n}: got {g:.8g}, published {e:.8g}"
        for n, g, e, good in zip(STATE_NAMES, got, expected, ok, strict=True)
        if not good
    ]


def test_table_3_5_2_all_13_derivatives():
    x, u, published = _check_case()
    got = state_derivative(x, u, _book_plant())
    ok = np.abs(got - published) <= ABS_TABLE_3_5_2
    assert ok.all(), "Table 3.5-2 differs: " + "; ".join(_differences(got, published, ok))


def test_table_3_5_2_exact_inertia_relative():
    x, u, published = _check_case()
    got = state_derivative(x, u, _book_plant("exact"))
    ok = np.abs(got - published) <= REL_TABLE_3_5_2_EXACT * np.abs(published)
    assert ok.all(), "exact inertia: " + "; ".join(_differences(got, published, ok))
    # And the exact constants do change p_dot by the amount the reference README records.
    sens = CHECK["reproduction_conditions_found"]["sensitivities_computed_here"][0]
    assert got[X.P] == pytest.approx(sens["pdot"], abs=ABS_TABLE_3_5_2)


def test_check_case_air_data_and_engine():
    x, _, _ = _check_case()
    aux = CHECK["auxiliary_values"]
    plant = _book_plant()
    air = plant.air_data(x[X.VT], x[X.ALT])
    assert float(air.mach) == pytest.approx(aux["mach"], abs=5e-7), "Mach"
    assert float(air.qbar) == pytest.approx(aux["qbar_psf"], abs=5e-5), "qbar"
    assert float(plant.thrust(x)) == pytest.approx(aux["thrust_lbf"], abs=ABS_THRUST), "thrust"
    thrust = float(plant.engine.thrust(x[X.POWER], x[X.ALT], aux["mach"]))
    assert thrust == pytest.approx(aux["thrust_lbf"], abs=ABS_THRUST), "engine.thrust"


def test_atmosphere_density_at_10000_ft():
    assert float(US1976().density(10000.0)) == pytest.approx(0.0017553, abs=ABS_DENSITY), "us76"
    assert float(StevensLewisADC().density(10000.0)) == pytest.approx(0.0017578, abs=ABS_DENSITY), (
        "adc"
    )


PLANTS = {"morelli": F16(), "tables": F16(aero=TableAero())}
LATERAL = (X.BETA, X.PHI, X.PSI, X.P, X.R, X.EAST)


def _symmetric_state(q: float) -> tuple[np.ndarray, np.ndarray]:
    x = np.zeros(NX)
    x[[X.VT, X.ALPHA, X.THETA, X.Q, X.ALT, X.POWER]] = (420.0, 0.12, 0.2, q, 8000.0, 40.0)
    u = np.array([0.4, -0.03, 0.0, 0.0])
    return x, u


@pytest.mark.parametrize("aero", sorted(PLANTS))
def test_symmetric_flight_has_no_lateral_motion(aero):
    """beta = phi = psi = p = r = 0 and no aileron/rudder: the lateral derivatives vanish."""
    x, u = _symmetric_state(q=0.0)
    xdot = state_derivative(x, u, PLANTS[aero])
    bad = [f"{STATE_NAMES[i]}_dot = {xdot[i]:.3g}" for i in LATERAL if abs(xdot[i]) > ABS_SYMMETRIC]
    assert not bad, f"{aero}: lateral derivatives of symmetric flight: {', '.join(bad)}"


@pytest.mark.parametrize("aero", sorted(PLANTS))
def test_symmetric_pitching_flight_only_engine_gyroscopics(aero):
    """With q != 0 the engine's angular momentum hx couples into p_dot = c4 hx q and
    r_dot = c9 hx q (Stevens & Lewis); with hx = 0 the lateral derivatives vanish again."""
    x, u = _symmetric_state(q=0.1)
    plant = PLANTS[aero]
    xdot = state_derivative(x, u, plant)
    c = plant.params.c
    hx = plant.params.hx_slug_ft2_s
    assert xdot[X.P] == pytest.approx(c[3] * hx * x[X.Q], rel=1e-12), f"{aero}: p_dot"
    assert xdot[X.R] == pytest.approx(c[8] * hx * x[X.Q], rel=1e-12), f"{aero}: r_dot"
    no_hx = F16(aero=plant.aero, params=plant.params.with_(hx_slug_ft2_s=0.0))
    xdot = state_derivative(x, u, no_hx)
    bad = [f"{STATE_NAMES[i]}_dot = {xdot[i]:.3g}" for i in LATERAL if abs(xdot[i]) > ABS_SYMMETRIC]
    assert not bad, f"{aero}, hx = 0: lateral derivatives: {', '.join(bad)}"


def _sample_states(n: int = 5):
    rng = np.random.default_rng(20240602)
    x0, u0, _ = _check_case()
    for _ in range(n):
        x = x0 * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, NX))
        u = u0 * (1.0 + 0.2 * rng.uniform(-1.0, 1.0, 4))
        yield x, u
    yield x0, u0


def _assert_same(a, b, what):
    scale = max(1.0, float(np.max(np.abs(b))))
    ok = np.abs(np.asarray(a) - np.asarray(b)) <= REL_SAME_GRAPH * scale
    assert ok.all(), f"{what} differ in " + ", ".join(
        f"{n} ({x:.17g} vs {y:.17g})"
        for n, x, y, good in zip(STATE_NAMES, a, b, ok, strict=True)
        if not good
    )


@pytest.mark.parametrize("aero", sorted(PLANTS))
def test_numeric_equals_symbolic(aero):
    plant = PLANTS[aero]
    f = plant.derivative_function
    for x, u in _sample_states():
        _assert_same(
            state_derivative(x, u, plant),
            np.asarray(f(x, u)).ravel(),
            f"{aero}: NumPy path and SX function",
        )


@pytest.mark.parametrize("aero", sorted(PLANTS))
def test_compiled_equals_virtual_machine(aero, tmp_path, monkeypatch):
    monkeypatch.setenv("FLIGHTCTL_CACHE_DIR", str(tmp_path))
    f = PLANTS[aero].derivative_function
    compiled, info = compile_function(f)
    if info.backend != "compiled":
        pytest.skip("no C compiler: compile_function fell back to the virtual machine")
    for x, u in _sample_states():
        _assert_same(
            np.asarray(compiled(x, u)).ravel(),
            np.asarray(f(x, u)).ravel(),
            f"{aero}: compiled and VM",
        )


@pytest.mark.parametrize("xcg", [0.25, 0.30, 0.40])
def test_morelli_cg_shift(xcg):
    """Cm(xcg) = Cm(ref) + Cz (0.35 - xcg), Cn(xcg) = Cn(ref) - Cy (0.35 - xcg) cbar/b, with the
    reference-c.g. values built from Morelli's polynomials directly."""
    p = f16_params()
    alpha, beta, de, da, dr = 0.15, 0.05, -0.04, 0.03, -0.02
    pr, qr, rr, vt = 0.2, 0.1, -0.1, 450.0
    qhat = qr * p.cbar_ft / (2 * vt)
    phat, rhat = pr * p.b_ft / (2 * vt), rr * p.b_ft / (2 * vt)
    kw = {"alpha": alpha, "beta": beta}
    cm_ref = component("Cm0", de=de, **kw) + component("Cmq", **kw) * qhat
    cn_ref = (
        component("Cn0", **kw)
        + component("Cnp", **kw) * phat
        + component("Cnr", **kw) * rhat
        + component("Cnda", **kw) * da
        + component("Cndr", **kw) * dr
    )
    cz = component("Cz0", de=de, **kw) + component("Czq", **kw) * qhat
    cy = (
        component("Cy0", da=da, dr=dr, **kw)
        + component("Cyp", **kw) * phat
        + component("Cyr", **kw) * rhat
    )
    co = MorelliAero().coefficients(alpha, beta, pr, qr, rr, vt, de, da, dr, xcg, p.b_ft, p.cbar_ft)
    assert float(co.cz) == pytest.approx(cz, rel=1e-12), "Cz"
    assert float(co.cy) == pytest.approx(cy, rel=1e-12), "Cy"
    assert float(co.cm) == pytest.approx(cm_ref + cz * (0.35 - xcg), rel=1e-12), "Cm"
    assert float(co.cn) == pytest.approx(
        cn_ref - cy * (0.35 - xcg) * p.cbar_ft / p.b_ft, rel=1e-12
    ), "Cn"
