"""Morelli (1998) global polynomial F-16 aerodynamics (the model the paper uses).

E. A. Morelli, "Global Nonlinear Parametric Modeling with Application to F-16 Aerodynamics",
ACC 1998. Coefficients (Morelli Table 3, letters a..s) and term structure (Table 2) are read from
``flightctl/data/morelli_1998.json``. Everything is in radians; rates enter nondimensionally as
p b/2V, q cbar/2V, r b/2V. The model already contains the rate and control terms: the Stevens &
Lewis damping table must not be added on top (trap 9 of the reference README).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from flightctl.data import load
from flightctl.model.aero.base import AeroCoefficients

VARIABLES = ("alpha", "beta", "de", "da", "dr")
"""the variables a Morelli polynomial may depend on (all in rad)"""


def _monomial(text: str, values: dict):
    """Evaluate a term such as ``alpha^2*beta`` or ``alpha*(1-beta^2)`` on ``values``."""
    result = 1.0
    for factor in text.split("*"):
        factor = factor.strip()
        if factor == "1":
            continue
        if factor == "(1-beta^2)":
            result = result * (1.0 - values["beta"] ** 2)
            continue
        name, _, power = factor.partition("^")
        if name not in values:
            raise ValueError(f"unknown variable {name!r} in Morelli term {text!r}")
        result = result * values[name] ** (int(power) if power else 1)
    return result


@cache
def _polynomials() -> dict[str, tuple[tuple[float, str], ...]]:
    """component name -> ((coefficient, monomial), ...) from the data file."""
    data = load("morelli_1998")
    out = {}
    for poly in data["polynomials"]:
        coeffs = data["coefficients"][poly["letter"]]
        out[poly["component"]] = tuple(
            (float(coeffs[t["coefficient"]]), t["multiplies"]) for t in poly["terms"]
        )
    return out


def component(name: str, alpha=0.0, beta=0.0, de=0.0, da=0.0, dr=0.0):
    """One Morelli polynomial, e.g. ``component("Clp", alpha)`` or ``component("Cm0", a, de=de)``.

    Names are those of the data file: Cx0, Cxq, Cy0, Cyp, Cyr, Cz0, Czq, Cl0, Clp, Clr, Clda,
    Cldr, Cm0, Cmq, Cn0, Cnp, Cnr, Cnda, Cndr.
    """
    polys = _polynomials()
    if name not in polys:
        raise ValueError(f"unknown Morelli component {name!r}; known: {', '.join(polys)}")
    values = {"alpha": alpha, "beta": beta, "de": de, "da": da, "dr": dr}
    return sum(c * _monomial(m, values) for c, m in polys[name])


@dataclass(frozen=True)
class MorelliAero:
    """Morelli (1998) polynomial aerodynamics; moments about ``xcg`` via Morelli's c.g. term."""

    name: str = "morelli"

    @property
    def alpha_range_rad(self) -> tuple[float, float]:
        """fit range of the model in alpha [rad] (Morelli Table 1: -10..45 deg)"""
        r = load("morelli_1998")["valid_ranges"]
        return tuple(r["alpha_rad"])

    @property
    def beta_range_rad(self) -> tuple[float, float]:
        """fit range of the model in beta [rad] (Morelli Table 1: -30..30 deg)"""
        r = load("morelli_1998")["valid_ranges"]
        return tuple(r["beta_rad"])

    @property
    def xcg_ref(self) -> float:
        """reference c.g. of the fitted moments [fraction of cbar]"""
        return float(load("morelli_1998")["units_and_conventions"]["xcgref"])

    def coefficients(self, alpha, beta, p, q, r, vt, de, da, dr, xcg, b, cbar):
        """Body-axis coefficients about ``xcg``; angles in rad, rates in rad/s, vt in ft/s."""
        phat = p * b / (2.0 * vt)
        qhat = q * cbar / (2.0 * vt)
        rhat = r * b / (2.0 * vt)
        a, s = alpha, beta

        def c(name, **kw):
            return component(name, alpha=a, beta=s, **kw)

        cx = c("Cx0", de=de) + c("Cxq") * qhat
        cy = c("Cy0", da=da, dr=dr) + c("Cyp") * phat + c("Cyr") * rhat
        cz = c("Cz0", de=de) + c("Czq") * qhat
        cl = c("Cl0") + c("Clp") * phat + c("Clr") * rhat + c("Clda") * da + c("Cldr") * dr
        cm = c("Cm0", de=de) + c("Cmq") * qhat
        cn = c("Cn0") + c("Cnp") * phat + c("Cnr") * rhat + c("Cnda") * da + c("Cndr") * dr
        # Morelli's c.g. correction uses the total force coefficients.
        dx = self.xcg_ref - xcg
        cm = cm + cz * dx
        cn = cn - cy * dx * cbar / b
        return AeroCoefficients(cx, cy, cz, cl, cm, cn)
