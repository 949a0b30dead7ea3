"""The affine split (Eqs. 13-15) recomposes the plant's derivatives."""

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.affine import recompose, split_terms
from flightctl.data import load
from flightctl.model import F16
from flightctl.model.aero.tables import TableAero
from flightctl.model.state import X

EXACT = 1e-12  # recomposition is algebraically exact: only rounding is left


def _random_states(n, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.array(
            [
                rng.uniform(300, 800),
                rng.uniform(-0.15, 0.7),
                rng.uniform(-0.4, 0.4),
                rng.uniform(-1.2, 1.2),
                rng.uniform(-0.8, 0.8),
                rng.uniform(-3, 3),
                rng.uniform(-1, 1),
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
                0.0,
                0.0,
                rng.uniform(1000, 40000),
                rng.uniform(10, 90),
            ]
        )
        u = np.array([rng.uniform(0, 1), 0.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4)])
        yield x, u


@pytest.mark.parametrize("plant", [F16(), F16(aero=TableAero())], ids=["morelli", "tables"])
def test_split_recomposes_plant_with_zero_elevator(plant):
    for x, u in _random_states(20):
        x1_dot, x2_dot, x3_dot = recompose(
            split_terms(plant, ca.DM(x), plant.thrust(x)), ca.DM(x), ca.DM(u[1:])
        )
        d = plant.derivative(x, u)
        for name, got, want in (
            ("x1_dot", x1_dot, d[[X.ALPHA, X.BETA, X.PHI]]),
            ("x2_dot", x2_dot, d[[X.P, X.Q, X.R]]),
            ("x3_dot", x3_dot, d[[X.THETA, X.PSI]]),
        ):
            np.testing.assert_allclose(
                np.asarray(got).ravel(), want, rtol=EXACT, atol=EXACT, err_msg=f"{name} at x={x}"
            )


def test_elevator_remainder_is_morellis_non_affine_terms():
    """With de != 0 the only difference is a2 de^2 (Cx0) and m4 de^2 + m6 de^3 + m7 a de^2
    (Cm0), computed here from the published coefficients."""
    plant = F16()
    c = load("morelli_1998")["coefficients"]
    p = plant.params
    for x, u in _random_states(10, seed=3):
        u[1] = np.radians(15.0)
        de, a = u[1], x[X.ALPHA]
        _, x2_dot, _ = recompose(
            split_terms(plant, ca.DM(x), plant.thrust(x)), ca.DM(x), ca.DM(u[1:])
        )
        d = plant.derivative(x, u)
        qbar = 0.5 * float(plant.atmosphere.density(x[X.ALT])) * x[X.VT] ** 2
        dcm = c["m"]["m4"] * de**2 + c["m"]["m6"] * de**3 + c["m"]["m7"] * a * de**2
        c7 = p.c[6]
        q_dot_rest = qbar * p.s_ft2 * p.cbar_ft * c7 * dcm
        assert d[X.Q] - float(x2_dot[1]) == pytest.approx(q_dot_rest, rel=1e-9, abs=1e-12)


def test_g2_at_the_paper_trim_matches_the_theory_note():
    from flightctl.analysis.trim import TrimCondition, trim

    plant = F16()
    res = trim(plant, TrimCondition(500.0, 10000.0))
    g2 = np.asarray(split_terms(plant, ca.DM(res.state), plant.thrust(res.state)).g2)
    # theory.md Sec. 1: g2 ~ [[0, -30.8, 5.0], [-8.06, 0, 0], [0, -1.45, -2.47]] (3 digits).
    expected = np.array([[0, -30.8, 5.0], [-8.06, 0, 0], [0, -1.45, -2.47]])
    np.testing.assert_allclose(g2, expected, atol=0.05)


def test_elevator_column_of_h1_with_morellis_x_force_remainder():
    """With de != 0, x1_dot from the split (h1 u included) misses only Morelli's a2 de^2 term of
    Cx0, which enters alpha_dot and beta_dot through -sin(a)/(m V cos b) and -cos(a) sin(b)/(m V)
    (Eqs. 2-3); computed here from the published coefficient."""
    plant = F16()
    a2 = load("morelli_1998")["coefficients"]["a"]["a2"]
    p = plant.params
    for x, u in _random_states(10, seed=5):
        u[1] = np.radians(-12.0)
        x1_dot, _, _ = recompose(
            split_terms(plant, ca.DM(x), plant.thrust(x)), ca.DM(x), ca.DM(u[1:])
        )
        d = plant.derivative(x, u)
        alpha, beta, vt = x[X.ALPHA], x[X.BETA], x[X.VT]
        qs = 0.5 * float(plant.atmosphere.density(x[X.ALT])) * vt**2 * p.s_ft2
        fx = qs * a2 * u[1] ** 2
        expect = np.array(
            [
                -np.sin(alpha) * fx / (p.mass_slug * vt * np.cos(beta)),
                -np.cos(alpha) * np.sin(beta) * fx / (p.mass_slug * vt),
                0.0,
            ]
        )
        got = d[[X.ALPHA, X.BETA, X.PHI]] - np.asarray(x1_dot).ravel()
        np.testing.assert_allclose(got, expect, rtol=1e-8, atol=1e-13)
