"""The aerodynamic model split into the paper's coefficient functions (Eqs. 10-11).

Every coefficient the affine split needs is *derived* from the aero model, not retyped: the
static parts are the model at zero rates and deflections, the rate and control derivatives are
CasADi Jacobians of the model there. For the Morelli polynomials this is exact for every term that
is affine in the rates and deflections (all of them, except Morelli's de^2 and de^3 terms of Cx0
and Cm0, which the controller neglects as the paper does).

``ScaledMomentsAero`` is the controller's aerodynamics under a modeling error (paper Table 1):
an aero model whose 13 moment functions are (1 + e_j) times another model's. ``with_moment_error``
makes the controller's ``F16`` from it; the closed loop hands a law only that model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from functools import cache

import casadi as ca

from flightctl.model.aero.base import AeroCoefficients
from flightctl.model.dynamics import F16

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
"""the force functions (exact in the controller unless a force-model error is given)"""

STATIC_FORCES = ("Cx", "Cy", "Cz")
"""the static force functions a force-model error scales (the f1 of the outer loop)"""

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
    """All coefficient functions at (alpha, beta) [rad], by name (see ``component_function``).

    For a ``ScaledMomentsAero`` they are the underlying model's with the 13 moment functions
    scaled (``scale_moments``): what ``component_function`` derives from its ``coefficients``,
    without building that second graph (and the same numbers to the last bit as scaling by hand).
    """
    b, cbar, xcg = _geometry(b, cbar, xcg)
    if isinstance(aero, ScaledMomentsAero):
        k = scale_moments(components(aero._exact, alpha, beta, b, cbar, xcg), aero._factors)
        if aero._forces is not None:
            for j, f in enumerate(STATIC_FORCES):
                k[f] = k[f] * (1 + aero._forces[j])
        return k
    return component_function(aero, b, cbar, xcg)(alpha=alpha, beta=beta)


def _geometry(b, cbar, xcg) -> tuple[float, float, float]:
    """(b, cbar, xcg) as numbers: the component functions are derived at a fixed geometry (and
    ``float`` of a CasADi symbol is a silent NaN)."""
    out = []
    for v in (b, cbar, xcg):
        if hasattr(v, "is_constant") and not v.is_constant():
            raise ValueError(
                "the coefficient functions need a numeric span, chord and c.g., got the "
                f"expression {str(v)[:60]}"
            )
        out.append(float(v))
    return tuple(out)


def _check_count(factors) -> None:
    n = factors.numel() if hasattr(factors, "numel") else len(factors)
    if n != len(MOMENT_COEFFICIENTS):
        names = ", ".join(MOMENT_COEFFICIENTS)
        raise ValueError(f"need {len(MOMENT_COEFFICIENTS)} factors ({names}), got {n}")


def scale_moments(components: Mapping, factors) -> dict:
    """Copy of ``components`` with the 13 moment entries multiplied by (1 + factors[j]).

    ``components`` is the dict of ``component_function(...).call(...)`` (values SX, MX, DM or
    floats); ``factors`` is any indexable of 13 relative factors [-], numbers or CasADi symbols
    (for example an SX 13-vector that is an input of a compiled function). Not validated here.
    """
    _check_count(factors)
    missing = [m for m in MOMENT_COEFFICIENTS if m not in components]
    if missing:
        raise KeyError(f"components lack the moment entries {', '.join(missing)}")
    out = dict(components)
    for j, m in enumerate(MOMENT_COEFFICIENTS):
        out[m] = components[m] * (1 + factors[j])
    return out


class ScaledMomentsAero:
    """The controller's aerodynamics under a modeling error: another aero model with each of its
    13 moment functions C_j (``MOMENT_COEFFICIENTS``: static Cl, Cm, Cn and the rate and control
    derivatives) scaled by (1 + e_j), the force functions exact (paper Table 1).

    ``coefficients`` recomposes the totals from the scaled functions,

        Cl_hat = Cl + e_Cl Cl(alpha, beta) + e_Clp Clp phat + e_Clr Clr rhat
                    + e_Clda Clda da + e_Cldr Cldr dr

    (Cm and Cn alike; phat = p b / (2 vt), qhat = q cbar / (2 vt), rhat = r b / (2 vt)), so every
    quantity computed from the model (its affine split, its state derivative) carries the error.
    What of a coefficient is not the sum of its components, Morelli's de^2 and de^3 terms of Cm
    (and a table's nonlinearity in de), keeps its exact value: the affine split, on which the
    laws are built, neglects it anyway. The factors may be numbers or CasADi expressions (an
    input of the compiled run).

    ``forces`` (optional): relative errors of the three static force functions Cx, Cy, Cz
    (``STATIC_FORCES``), which the outer loops' f1 is built from; they scale the functions and the
    totals alike (Cx_hat = Cx + e_Cx Cx(alpha), ...). None: the forces exact, as in Table 1.

    The exact model it wraps is deliberately no attribute of its interface: a law handed this
    model (``ControlContext.model``) cannot reach the truth's coefficients through it.
    """

    __slots__ = ("_exact", "_factors", "_forces")

    def __init__(self, aero, factors, forces=None) -> None:
        _check_count(factors)
        if forces is not None:
            n = forces.numel() if hasattr(forces, "numel") else len(forces)
            if n != len(STATIC_FORCES):
                raise ValueError(f"need {len(STATIC_FORCES)} force factors (Cx, Cy, Cz), got {n}")
        self._exact = aero
        self._factors = factors
        self._forces = forces

    @property
    def name(self) -> str:
        """the underlying model's name (the error changes no envelope nor data source)"""
        return self._exact.name

    @property
    def alpha_range_rad(self) -> tuple[float, float]:
        """the underlying model's alpha range [rad]"""
        return self._exact.alpha_range_rad

    @property
    def beta_range_rad(self) -> tuple[float, float]:
        """the underlying model's beta range [rad]"""
        return self._exact.beta_range_rad

    def __repr__(self) -> str:
        return f"ScaledMomentsAero({self._exact!r}, <{len(MOMENT_COEFFICIENTS)} factors>)"

    def coefficients(
        self, alpha, beta, p, q, r, vt, de, da, dr, xcg: float, b: float, cbar: float
    ) -> AeroCoefficients:
        """The underlying model's coefficients with the moment functions scaled (class doc)."""
        b, cbar, xcg = _geometry(b, cbar, xcg)
        co = self._exact.coefficients(alpha, beta, p, q, r, vt, de, da, dr, xcg, b, cbar)
        k = components(self._exact, alpha, beta, b, cbar, xcg)
        e = {m: self._factors[j] for j, m in enumerate(MOMENT_COEFFICIENTS)}
        ph, qh, rh = b * p / (2 * vt), cbar * q / (2 * vt), b * r / (2 * vt)

        def scaled(axis: str, terms) -> object:
            extra = e[axis] * k[axis]
            for name, var in terms:
                extra = extra + e[name] * k[name] * var
            return extra

        cl = co.cl + scaled("Cl", (("Clp", ph), ("Clr", rh), ("Clda", da), ("Cldr", dr)))
        cm = co.cm + scaled("Cm", (("Cmq", qh), ("Cmde", de)))
        cn = co.cn + scaled("Cn", (("Cnp", ph), ("Cnr", rh), ("Cnda", da), ("Cndr", dr)))
        cx, cy, cz = co.cx, co.cy, co.cz
        if self._forces is not None:
            cx = cx + self._forces[0] * k["Cx"]
            cy = cy + self._forces[1] * k["Cy"]
            cz = cz + self._forces[2] * k["Cz"]
        return AeroCoefficients(cx, cy, cz, cl, cm, cn)


def with_moment_error(model: F16, factors, forces=None) -> F16:
    """``model`` with its aerodynamics' 13 moment functions scaled by (1 + factors[j]) (Table 1
    order; numbers or CasADi expressions), and with ``forces`` its static force functions Cx, Cy,
    Cz by (1 + forces[j]): the controller's model under a modeling error."""
    return replace(model, aero=ScaledMomentsAero(model.aero, factors, forces))
