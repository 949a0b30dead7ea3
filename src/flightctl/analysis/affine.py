"""The paper's affine split of the F-16 equations (Eqs. 10-15; docs/theory/derivations.md).

    x1_dot = f1 + g1 x2 + g1a x2 + h1 u + f1g         x1 = [alpha, beta, phi]
    x2_dot = f2 + f2a x2 + g2 u                       x2 = [p, q, r],  u = [de, da, dr]
    x3_dot = f3 x2                                    x3 = [theta, psi]

with f2a carrying the corrected b^2 and cbar^2 factors. The coefficient functions are derived
from the aero model (``flightctl.analysis.components``), optionally with the controller's
moment coefficients scaled by a modeling error. Two deliberate extensions of the printed
equations keep the split exact for the Stevens & Lewis plant: f2 includes the engine's gyroscopic
terms (hx), and every moment function includes the c.g. correction. The remainder left out is
Morelli's non-affine elevator terms (a2 de^2 in Cx0; m4 de^2 + m6 de^3 + m7 alpha de^2 in Cm0).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from flightctl.analysis.components import components, scale_moments
from flightctl.model.dynamics import F16
from flightctl.model.state import X


@dataclass(frozen=True)
class AffineSplit:
    """The terms of Eqs. 13-15 at one state (CasADi expressions or DM)."""

    f1: object
    """static aerodynamic forces plus thrust in x1_dot [rad/s], 3x1"""
    g1: object
    """kinematic matrix of x2 in x1_dot, 3x3"""
    g1a: object
    """rate-dependent force terms in x1_dot, 3x3"""
    h1: object
    """control-surface force terms in x1_dot [1/s per rad], 3x3"""
    f1g: object
    """gravity in x1_dot [rad/s], 3x1"""
    f2: object
    """inertial coupling, gyroscopic and static moments in x2_dot [rad/s^2], 3x1"""
    f2a: object
    """rate damping in x2_dot [1/s], 3x3"""
    g2: object
    """control effectiveness in x2_dot [rad/s^2 per rad], 3x3"""
    f3: object
    """kinematics of theta, psi, 2x3"""


def split_terms(plant: F16, x, thrust, moment_factors=None) -> AffineSplit:
    """The affine split of ``plant`` at state ``x`` (13) with engine thrust ``thrust`` [lbf].

    ``plant`` is the model split: the controller's model (``ControlContext.model``) carries its
    modeling error in its aerodynamics (``analysis.components.with_moment_error``), so its split
    is the erroneous one. ``moment_factors``: 13 further relative errors e_j (Table 1 order, any
    indexable, may be symbolic), for analyses that start from an exact model: the moment
    functions become (1 + e_j) C_j. None: the plant's own functions.
    """
    prm = plant.params
    m, s, b, cbar, g = prm.mass_slug, prm.s_ft2, prm.b_ft, prm.cbar_ft, prm.g_ft_s2
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = prm.c
    vt, alpha, beta = x[X.VT], x[X.ALPHA], x[X.BETA]
    phi, theta = x[X.PHI], x[X.THETA]
    p, q, r = x[X.P], x[X.Q], x[X.R]
    rho = plant.atmosphere.density(x[X.ALT])
    qbar = 0.5 * rho * vt**2
    k = components(plant.aero, alpha, beta, b, cbar, prm.xcg)
    if moment_factors is not None:
        k = scale_moments(k, moment_factors)

    sa, ca_, sb, cb, tb = ca.sin(alpha), ca.cos(alpha), ca.sin(beta), ca.cos(beta), ca.tan(beta)
    sph, cph, sth, cth, tth = ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta), ca.tan(theta)
    qs = qbar * s
    xf = thrust + qs * k["Cx"]
    zf, yf = qs * k["Cz"], qs * k["Cy"]

    f1 = ca.vertcat((-sa * xf + ca_ * zf) / cb, -ca_ * sb * xf + cb * yf - sa * sb * zf, 0) / (
        m * vt
    )
    g1 = ca.vertcat(
        ca.horzcat(-ca_ * tb, 1, -sa * tb),
        ca.horzcat(sa, 0, -ca_),
        ca.horzcat(1, sph * tth, cph * tth),
    )
    ka = rho * s / (4 * m)
    g1a = ka * ca.vertcat(
        ca.horzcat(0, cbar * (-sa * k["Cxq"] + ca_ * k["Czq"]) / cb, 0),
        ca.horzcat(
            b * cb * k["Cyp"], -cbar * sb * (ca_ * k["Cxq"] + sa * k["Czq"]), b * cb * k["Cyr"]
        ),
        ca.horzcat(0, 0, 0),
    )
    f1g = (
        g
        / vt
        * ca.vertcat(
            (sa * sth + ca_ * cph * cth) / cb,
            ca_ * sb * sth + cb * sph * cth - sa * sb * cph * cth,
            0,
        )
    )
    kh = rho * vt * s / (2 * m)
    h1 = kh * ca.vertcat(
        ca.horzcat((-sa * k["Cxde"] + ca_ * k["Czde"]) / cb, 0, 0),
        ca.horzcat(-sb * (ca_ * k["Cxde"] + sa * k["Czde"]), cb * k["Cyda"], cb * k["Cydr"]),
        ca.horzcat(0, 0, 0),
    )

    hx = prm.hx_slug_ft2_s
    f2 = ca.vertcat(
        c2 * p * q + c1 * q * r + c4 * hx * q,
        c5 * p * r - c6 * (p * p - r * r) - c7 * hx * r,
        -c2 * q * r + c8 * p * q + c9 * hx * q,
    )
    f2 = f2 + qs * ca.vertcat(
        b * (c3 * k["Cl"] + c4 * k["Cn"]), cbar * c7 * k["Cm"], b * (c4 * k["Cl"] + c9 * k["Cn"])
    )
    kd = rho * vt * s / 4
    f2a = kd * ca.vertcat(
        ca.horzcat(
            b**2 * (c3 * k["Clp"] + c4 * k["Cnp"]), 0, b**2 * (c3 * k["Clr"] + c4 * k["Cnr"])
        ),
        ca.horzcat(0, cbar**2 * c7 * k["Cmq"], 0),
        ca.horzcat(
            b**2 * (c4 * k["Clp"] + c9 * k["Cnp"]), 0, b**2 * (c4 * k["Clr"] + c9 * k["Cnr"])
        ),
    )
    g2 = qs * ca.vertcat(
        ca.horzcat(0, b * (c3 * k["Clda"] + c4 * k["Cnda"]), b * (c3 * k["Cldr"] + c4 * k["Cndr"])),
        ca.horzcat(cbar * c7 * k["Cmde"], 0, 0),
        ca.horzcat(0, b * (c4 * k["Clda"] + c9 * k["Cnda"]), b * (c4 * k["Cldr"] + c9 * k["Cndr"])),
    )
    f3 = ca.vertcat(ca.horzcat(0, cph, -sph), ca.horzcat(0, sph / cth, cph / cth))
    return AffineSplit(f1=f1, g1=g1, g1a=g1a, h1=h1, f1g=f1g, f2=f2, f2a=f2a, g2=g2, f3=f3)


def recompose(split: AffineSplit, x, u_surfaces):
    """x1_dot, x2_dot, x3_dot from the split (with h1 u), for checking against the plant."""
    x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
    x1_dot = split.f1 + (split.g1 + split.g1a) @ x2 + split.h1 @ u_surfaces + split.f1g
    x2_dot = split.f2 + split.f2a @ x2 + split.g2 @ u_surfaces
    return x1_dot, x2_dot, split.f3 @ x2
