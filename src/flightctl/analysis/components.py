"""The aerodynamic model split into the paper's coefficient functions (Eqs. 10-11).

Every coefficient the affine split needs is *derived* from the aero model, not retyped: the
static parts are the model at zero rates and deflections, the rate and control derivatives are
CasADi Jacobians of the model there. For the Morelli polynomials this is exact for every term that
is affine in the rates and deflections (all of them, except Morelli's de^2 and de^3 terms of Cx0
and Cm0, which the controller neglects as the paper does: theory note Sec. 1.4).
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

import casadi as ca

MOMENT_COEFFICIENTS = (
    "Cl",
    "Clp",
    "Clr",
    "Clda",
    "Cldr",
    "Cm",
    "Cmq",
    "Cmde",
    "Cn",
    "Cnp",
    "Cnr",
    "Cnda",
    "Cndr",
)
"""the 13 moment functions of the controller's model, in the order of Table 1's rows"""

FORCE_COEFFICIENTS = ("Cx", "Cxde", "Cxq", "Cy", "Cyda", "Cydr", "Cyp", "Cyr", "Cz", "Czde", "Czq")
"""the force functions (exact in the controller)"""

ALPHA_ONLY = (
    "Clp",
    "Clr",
    "Cmq",
    "Cnp",
    "Cnr",
    "Cm",
    "Cmde",
    "Cxq",
    "Czq",
    "Cyp",
    "Cyr",
    "Cx",
    "Cxde",
    "Czde",
)
"""functions of alpha alone in the Morelli model (the rest also depend on beta)"""


@cache
def component_function(aero, b: float, cbar: float, xcg: float) -> ca.Function:
    """``f(alpha, beta) -> the 24 coefficient functions`` (order: FORCE + MOMENT names).

    The nondimensional rates are differentiated through a unit airspeed trick: with
    vt = 1 and the rates scaled as p = 2 phat / b, the model's rate terms are exactly the
    derivatives with respect to phat, qhat, rhat.
    """
    alpha, beta = ca.SX.sym("alpha"), ca.SX.sym("beta")
    rates = ca.SX.sym("rates", 3)  # phat, qhat, rhat
    defl = ca.SX.sym("defl", 3)  # de, da, dr
    vt = 1.0
    p, q, r = 2.0 * vt * rates[0] / b, 2.0 * vt * rates[1] / cbar, 2.0 * vt * rates[2] / b
    co = aero.coefficients(alpha, beta, p, q, r, vt, defl[0], defl[1], defl[2], xcg, b, cbar)

    def at_zero(expr):
        return ca.substitute([expr], [rates, defl], [ca.DM.zeros(3), ca.DM.zeros(3)])[0]

    def d(expr, var, i):
        return at_zero(ca.jacobian(expr, var)[i])

    forces = {
        "Cx": at_zero(co.cx),
        "Cxde": d(co.cx, defl, 0),
        "Cxq": d(co.cx, rates, 1),
        "Cy": at_zero(co.cy),
        "Cyda": d(co.cy, defl, 1),
        "Cydr": d(co.cy, defl, 2),
        "Cyp": d(co.cy, rates, 0),
        "Cyr": d(co.cy, rates, 2),
        "Cz": at_zero(co.cz),
        "Czde": d(co.cz, defl, 0),
        "Czq": d(co.cz, rates, 1),
    }
    moments = {
        "Cl": at_zero(co.cl),
        "Clp": d(co.cl, rates, 0),
        "Clr": d(co.cl, rates, 2),
        "Clda": d(co.cl, defl, 1),
        "Cldr": d(co.cl, defl, 2),
        "Cm": at_zero(co.cm),
        "Cmq": d(co.cm, rates, 1),
        "Cmde": d(co.cm, defl, 0),
        "Cn": at_zero(co.cn),
        "Cnp": d(co.cn, rates, 0),
        "Cnr": d(co.cn, rates, 2),
        "Cnda": d(co.cn, defl, 1),
        "Cndr": d(co.cn, defl, 2),
    }
    names = FORCE_COEFFICIENTS + MOMENT_COEFFICIENTS
    exprs = [forces[n] if n in forces else moments[n] for n in names]
    return ca.Function("aero_components", [alpha, beta], exprs, ["alpha", "beta"], list(names))


def components(aero, alpha, beta, b: float, cbar: float, xcg: float) -> dict:
    """All coefficient functions at (alpha, beta) [rad], by name (see ``component_function``)."""
    fun = component_function(aero, float(b), float(cbar), float(xcg))
    return fun.call({"alpha": alpha, "beta": beta})


def scale_moments(components: Mapping, factors) -> dict:
    """Copy of ``components`` with the 13 moment entries multiplied by (1 + factors[j]).

    ``components`` is the dict of ``component_function(...).call(...)`` (values SX, MX, DM or
    floats); ``factors`` is any indexable of 13 relative factors [-], numbers or CasADi symbols
    (for example an SX 13-vector that is an input of a compiled function). Not validated here.
    """
    n = factors.numel() if hasattr(factors, "numel") else len(factors)
    if n != len(MOMENT_COEFFICIENTS):
        names = ", ".join(MOMENT_COEFFICIENTS)
        raise ValueError(f"need {len(MOMENT_COEFFICIENTS)} factors ({names}), got {n}")
    missing = [m for m in MOMENT_COEFFICIENTS if m not in components]
    if missing:
        raise KeyError(f"components lack the moment entries {', '.join(missing)}")
    out = dict(components)
    for j, m in enumerate(MOMENT_COEFFICIENTS):
        out[m] = components[m] * (1 + factors[j])
    return out
