"""The controller's model under a modeling error (``ScaledMomentsAero``, ``with_moment_error``):
its coefficients recompose the scaled moment functions, and no public attribute leads back to
the exact aerodynamics."""

from dataclasses import fields

import casadi as ca
import numpy as np
import pytest

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import (
    FORCE_COEFFICIENTS,
    MOMENT_COEFFICIENTS,
    ScaledMomentsAero,
    component_function,
    with_moment_error,
)
from flightctl.control.base import ControlContext
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import X

PAR = f16_params(inertia_constants="exact")
E = tuple(np.linspace(-0.45, 0.6, len(MOMENT_COEFFICIENTS)))
"""a distinct factor per moment function, so a factor applied to the wrong one shows"""
X0 = np.array([480.0, 0.21, 0.05, 0.3, 0.15, 0.1, 0.4, -0.3, 0.2, 0.0, 0.0, 12000.0, 40.0])
U0 = np.array([0.6, -0.05, 0.08, -0.04])


def _plant() -> F16:
    return F16(params=PAR)


def test_its_derived_functions_are_the_exact_ones_scaled():
    """component_function differentiates the wrapper's *totals* (the generic path): it must
    give back (1 + e_j) C_j for the moments and C_j for the forces, at every (alpha, beta)."""
    exact = component_function(MorelliAero(), PAR.b_ft, PAR.cbar_ft, PAR.xcg)
    derived = component_function(
        ScaledMomentsAero(MorelliAero(), E), PAR.b_ft, PAR.cbar_ft, PAR.xcg
    )
    for a in np.radians([-8.0, 0.0, 7.5, 21.0, 40.0]):
        for b in np.radians([-20.0, 0.0, 11.0]):
            want = exact.call({"alpha": a, "beta": b})
            got = derived.call({"alpha": a, "beta": b})
            for j, m in enumerate(MOMENT_COEFFICIENTS):
                assert float(got[m]) == pytest.approx(
                    (1 + E[j]) * float(want[m]), rel=1e-12, abs=1e-15
                ), m
            for f in FORCE_COEFFICIENTS:
                assert float(got[f]) == float(want[f]), f


def test_its_split_is_the_split_with_the_factors_bit_for_bit():
    plant = _plant()
    x = ca.DM(X0)
    thrust = plant.thrust(x)
    got = split_terms(with_moment_error(plant, E), x, thrust)
    want = split_terms(plant, x, thrust, E)
    for f in fields(got):
        np.testing.assert_array_equal(
            np.asarray(getattr(got, f.name)), np.asarray(getattr(want, f.name)), f.name
        )


def test_its_state_derivative_has_the_error_in_the_moments_only():
    plant = _plant()
    exact = np.asarray(plant.derivative(ca.DM(X0), ca.DM(U0))).ravel()
    erroneous = np.asarray(with_moment_error(plant, E).derivative(ca.DM(X0), ca.DM(U0))).ravel()
    forces = [X.VT, X.ALPHA, X.BETA]
    np.testing.assert_array_equal(erroneous[forces], exact[forces])
    assert np.all(np.abs(erroneous[[X.P, X.Q, X.R]] - exact[[X.P, X.Q, X.R]]) > 1e-3)
    none = np.asarray(with_moment_error(plant, (0.0,) * 13).derivative(ca.DM(X0), ca.DM(U0)))
    np.testing.assert_array_equal(none.ravel(), exact)


def test_pitch_moment_is_recomposed_from_its_scaled_components():
    """Cm_hat - Cm = e_Cm Cm(alpha) + e_Cmq Cmq qhat + e_Cmde Cmde de, the components taken
    from the exact model: only the pitch factors move Cm."""
    e = np.zeros(13)
    i = {m: MOMENT_COEFFICIENTS.index(m) for m in ("Cm", "Cmq", "Cmde")}
    e[i["Cm"]], e[i["Cmq"]], e[i["Cmde"]] = 0.3, -0.2, 0.25
    a, b, p, q, r, vt, de, da, dr = 0.2, 0.03, 0.4, -0.3, 0.2, 480.0, -0.05, 0.08, -0.04
    args = (a, b, p, q, r, vt, de, da, dr, PAR.xcg, PAR.b_ft, PAR.cbar_ft)
    exact = MorelliAero().coefficients(*args)
    hat = ScaledMomentsAero(MorelliAero(), tuple(e)).coefficients(*args)
    k = component_function(MorelliAero(), PAR.b_ft, PAR.cbar_ft, PAR.xcg).call(
        {"alpha": a, "beta": b}
    )
    qhat = PAR.cbar_ft * q / (2 * vt)
    want = 0.3 * float(k["Cm"]) - 0.2 * float(k["Cmq"]) * qhat + 0.25 * float(k["Cmde"]) * de
    assert float(hat.cm) - float(exact.cm) == pytest.approx(want, rel=1e-10)
    assert float(hat.cl) == float(exact.cl) and float(hat.cn) == float(exact.cn)


def test_the_context_offers_no_way_back_to_the_exact_aero():
    names = {f.name for f in fields(ControlContext)}
    assert "moment_factors" not in names
    aero = with_moment_error(_plant(), E).aero
    public = [n for n in dir(aero) if not n.startswith("_")]
    assert sorted(public) == ["alpha_range_rad", "beta_range_rad", "coefficients", "name"]
    for n in public:
        value = getattr(aero, n)
        assert not hasattr(value, "coefficients") or value is aero, n


def test_wrong_factor_count_is_refused():
    with pytest.raises(ValueError, match="need 13 factors"):
        ScaledMomentsAero(MorelliAero(), (0.1,) * 12)
    sym = ca.SX.sym("c")
    with pytest.raises(ValueError, match="numeric span, chord and c.g., got the expression c"):
        ScaledMomentsAero(MorelliAero(), E).coefficients(0.1, 0, 0, 0, 0, 500, 0, 0, 0, sym, 30, 11)


FORCES = (0.15, -0.2, 0.1)
"""distinct errors of the controller's Cx, Cy, Cz"""


def test_a_force_error_scales_the_static_force_functions_and_their_totals():
    """Cx_hat = Cx + e_Cx Cx(alpha) (Cy, Cz alike), the moments untouched by it; the derived
    functions are the exact ones scaled (the generic path through the totals)."""
    a, b, p, q, r, vt, de, da, dr = 0.2, 0.03, 0.4, -0.3, 0.2, 480.0, -0.05, 0.08, -0.04
    args = (a, b, p, q, r, vt, de, da, dr, PAR.xcg, PAR.b_ft, PAR.cbar_ft)
    zero = (0.0,) * len(MOMENT_COEFFICIENTS)
    exact = MorelliAero().coefficients(*args)
    hat = ScaledMomentsAero(MorelliAero(), zero, FORCES).coefficients(*args)
    k = component_function(MorelliAero(), PAR.b_ft, PAR.cbar_ft, PAR.xcg).call(
        {"alpha": a, "beta": b}
    )
    for total, name, e in (("cx", "Cx", 0.15), ("cy", "Cy", -0.2), ("cz", "Cz", 0.1)):
        want = float(getattr(exact, total)) + e * float(k[name])
        assert float(getattr(hat, total)) == pytest.approx(want, rel=1e-12), name
    for total in ("cl", "cm", "cn"):
        assert float(getattr(hat, total)) == float(getattr(exact, total)), total
    scaled = component_function(ScaledMomentsAero(MorelliAero(), zero, FORCES), PAR.b_ft,
                                PAR.cbar_ft, PAR.xcg).call({"alpha": a, "beta": b})  # fmt: skip
    for name, e in zip(("Cx", "Cy", "Cz"), FORCES, strict=True):
        assert float(scaled[name]) == pytest.approx((1 + e) * float(k[name]), rel=1e-12), name


def test_with_a_force_error_the_split_moves_f1_only():
    """The model's f1 (the outer loops' force term) carries the force error exactly as the
    components scaled by hand give it; g2, f2 and f2a are untouched."""
    plant = _plant()
    x = ca.DM(X0)
    thrust = plant.thrust(x)
    zero = (0.0,) * len(MOMENT_COEFFICIENTS)
    got = split_terms(with_moment_error(plant, zero, FORCES), x, thrust)
    exact = split_terms(plant, x, thrust)
    for name in ("g1", "g1a", "f1g", "f2", "f2a", "g2", "f3"):
        np.testing.assert_array_equal(
            np.asarray(getattr(got, name)), np.asarray(getattr(exact, name)), name
        )
    k = component_function(MorelliAero(), PAR.b_ft, PAR.cbar_ft, PAR.xcg).call(
        {"alpha": X0[X.ALPHA], "beta": X0[X.BETA]}
    )
    rho = float(plant.atmosphere.density(X0[X.ALT]))
    qs = 0.5 * rho * X0[X.VT] ** 2 * PAR.s_ft2
    sa, ca_, sb, cb = (np.sin(X0[X.ALPHA]), np.cos(X0[X.ALPHA]), np.sin(X0[X.BETA]),
                       np.cos(X0[X.BETA]))  # fmt: skip
    dx, dy, dz = (qs * e * float(k[n]) for n, e in zip(("Cx", "Cy", "Cz"), FORCES, strict=True))
    mv = PAR.mass_slug * X0[X.VT]
    want = np.array([(-sa * dx + ca_ * dz) / cb, -ca_ * sb * dx + cb * dy - sa * sb * dz, 0.0]) / mv
    np.testing.assert_allclose(np.asarray(got.f1 - exact.f1).ravel(), want, rtol=1e-9, atol=1e-15)
    with pytest.raises(ValueError, match="need 3 force factors"):
        ScaledMomentsAero(MorelliAero(), zero, (0.1, 0.2))
