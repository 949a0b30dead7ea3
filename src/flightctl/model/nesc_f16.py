"""The F-16 of NASA's check cases, from its DAVE-ML files: mass properties and propulsion.

``F16_inertia.dml`` gives the mass, the inertia and the c.g. relative to the moment reference
center (35 % of the chord) for a c.g. input in percent of the chord (25 % in every case of
TM-2015-218675); ``F16_prop.dml`` gives the thrust along body x from the power lever angle
(0-100, 50 = military power), the altitude and the Mach number, with no engine lag (unlike the
Stevens & Lewis engine, whose power follows the throttle through a first-order lag). The
aerodynamics are ``flightctl.model.aero.daveml.DaveMLAero``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.daveml import DaveModel, Port, load_shipped, port_factor, read
from flightctl.model.engine import Engine, power_rate, tgear
from flightctl.model.params import F16Params

NESC_XCG = 0.25
"""the c.g. of every F-16 check case [fraction of cbar] (the package README: 25 %)"""

INERTIA_IN = Port("vrsPositionOfCM", "frac", ("+AFT", "AFT"), ("FWD",))
INERTIA_OUT = (
    Port("totalMass", "slug"),
    Port("bodyMomentOfInertia_Roll", "slugft2"),
    Port("bodyMomentOfInertia_Pitch", "slugft2"),
    Port("bodyMomentOfInertia_Yaw", "slugft2"),
    Port("bodyProductOfInertia_ZX", "slugft2"),
    Port("bodyPositionOfCmWrtMrc_X", "ft", ("FWD",), ("AFT",)),
)
"""mass, Ixx, Iyy, Izz, Ixz and the c.g. ahead of the moment reference center"""
PROP_IN = (
    Port("powerLeverAngle", "frac"),
    Port("altitudeMSL", "ft"),
    Port("mach", "nd"),
)
"""power lever angle (a fraction of full travel: 0.5 = military power), altitude, Mach"""
PROP_OUT = Port("thrustBodyForce_X", "lbf", ("FWD",), ("AFT",))
"""the thrust along body x [lbf], positive forward"""


@cache
def mass_properties(xcg: float = NESC_XCG, path: str = "") -> dict[str, float]:
    """mass [slug], ixx, iyy, izz, ixz [slug ft^2] and dx_cg_fwd_ft (the c.g. ahead of the
    moment reference center [ft]) of ``F16_inertia.dml`` (or the file at ``path``) at ``xcg``."""
    model = load_shipped("F16_inertia") if not path else read(path)
    given = {INERTIA_IN.name: xcg * port_factor(model, INERTIA_IN)}
    res = model.symbolic(given, [p.name for p in INERTIA_OUT])
    keys = ("mass", "ixx", "iyy", "izz", "ixz", "dx_cg_fwd_ft")
    return {
        k: float(res[model.var_id(p.name)]) / port_factor(model, p)
        for k, p in zip(keys, INERTIA_OUT)
    }


def nesc_params(xcg: float = NESC_XCG, g_ft_s2: float = 32.174) -> F16Params:
    """The check cases' F-16 as an ``F16Params`` (exact inertia constants, no engine angular
    momentum); ``g_ft_s2`` is used by the flat-Earth equations only (the round Earth computes
    J2 gravitation)."""
    mp = mass_properties(xcg)
    s, b, cbar = DaveMLAero().geometry()
    return F16Params(
        mass_slug=mp["mass"],
        ixx_slug_ft2=mp["ixx"],
        iyy_slug_ft2=mp["iyy"],
        izz_slug_ft2=mp["izz"],
        ixz_slug_ft2=mp["ixz"],
        hx_slug_ft2_s=0.0,
        s_ft2=s,
        b_ft=b,
        cbar_ft=cbar,
        xcg=xcg,
        xcgr=DaveMLAero().mrc_xcg,
        g_ft_s2=g_ft_s2,
        inertia_constants="exact",
    )


@cache
def _prop(path: str) -> tuple[DaveModel, tuple[float, ...], float]:
    model = load_shipped("F16_prop") if not path else read(path)
    return model, tuple(port_factor(model, p) for p in PROP_IN), 1.0 / port_factor(model, PROP_OUT)


@dataclass(frozen=True)
class DaveMLPropulsion:
    """Thrust of ``F16_prop.dml`` (or the file at ``path``) set directly by the throttle (no
    lag): power lever angle = 100 x throttle [percent]."""

    path: str = ""
    """the DAVE-ML file ("" the shipped ``F16_prop.dml``)"""

    n_states: int = 0
    """no engine state"""

    def thrust(self, state, throttle, alt_ft, mach):
        """Thrust [lbf] along body x at ``throttle`` (0..1), altitude [ft] and Mach number."""
        model, k_in, k_out = _prop(self.path)
        given = {p.name: k * v for p, k, v in zip(PROP_IN, k_in, (throttle, alt_ft, mach))}
        return k_out * model.symbolic(given, [PROP_OUT.name])[model.var_id(PROP_OUT.name)]

    def rates(self, state, throttle):
        """no engine state: an empty rate"""
        return []

    def power(self, state, throttle):
        """the power lever angle [percent]: 100 x throttle"""
        return 100.0 * throttle


@dataclass(frozen=True)
class LaggedEngine:
    """The Stevens & Lewis engine (``flightctl.model.engine``): its power [percent] is a state
    that follows the throttle gearing through the first-order lag."""

    engine: Engine = Engine()
    """the thrust tables"""

    n_states: int = 1
    """the power state"""

    def thrust(self, state, throttle, alt_ft, mach):
        """Thrust [lbf] at the power state, altitude [ft] and Mach number."""
        return self.engine.thrust(state[0], alt_ft, mach)

    def rates(self, state, throttle):
        """d(power)/dt [percent/s]"""
        return [power_rate(state[0], tgear(throttle))]

    def power(self, state, throttle):
        """the power state [percent]"""
        return state[0]
