"""Atmosphere models: U.S. Standard Atmosphere 1976 (default) and the Stevens & Lewis ``adc`` law.

Both give density [slug/ft^3] and speed of sound [ft/s] as functions of altitude [ft] and work on
floats and CasADi expressions. The paper's trim (alpha = 2.659 deg at 500 ft/s, 10,000 ft) needs
the US-1976 density; ``adc`` gives 2.6525 deg.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from flightctl.data import load


def _us76_layers() -> list[tuple[float, float, float, float]]:
    """(base altitude [m], lapse [K/m], base temperature [K], base pressure [Pa]) per layer."""
    d = load("us1976")
    g0, gas = d["g0_m_s2"], d["gas_constant_J_kg_K"]
    t0, p0 = d["sea_level_temperature_K"], d["sea_level_pressure_Pa"]
    out = []
    layers = d["layers"]
    for i, layer in enumerate(layers):
        out.append((layer["base_m"], layer["lapse_K_m"], t0, p0))
        top = layers[i + 1]["base_m"] if i + 1 < len(layers) else d["top_m"]
        dz = top - layer["base_m"]
        p0 = _layer_pressure(p0, t0, layer["lapse_K_m"], dz, g0, gas)
        t0 = t0 + layer["lapse_K_m"] * dz
    return out


def _layer_pressure(p0, t0, lapse, dz, g0, gas):
    if lapse == 0.0:
        return p0 * ca.exp(-g0 * dz / (gas * t0))
    return p0 * ((t0 + lapse * dz) / t0) ** (-g0 / (gas * lapse))


@dataclass(frozen=True)
class US1976:
    """U.S. Standard Atmosphere 1976, troposphere and stratosphere up to 32 km (104,987 ft).

    The standard's layers are in geopotential altitude. ``geometric=False`` (the default, the
    paper's runs) reads the altitude given as geopotential; ``geometric=True`` converts a
    geometric altitude z first, H = r0 z / (r0 + z) with the standard's r0 = 6,356,766 m (the
    round-Earth plant of NASA's check cases: 1.5 m lower at 10,013 ft, 0.01 K warmer)."""

    name: str = "us76"
    geometric: bool = False
    """the altitude argument is geometric (True) or geopotential (False)"""

    @property
    def altitude_range_ft(self) -> tuple[float, float]:
        """altitudes the model covers [ft]"""
        d = load("us1976")
        return (0.0, d["top_m"] * d["ft_per_m"])

    def temperature_pressure(self, alt_ft):
        """static temperature [K] and pressure [Pa] at altitude ``alt_ft`` [ft]"""
        d = load("us1976")
        g0, gas = d["g0_m_s2"], d["gas_constant_J_kg_K"]
        h = alt_ft / d["ft_per_m"]
        if self.geometric:
            r0 = d["earth_radius_m"]
            h = r0 * h / (r0 + h)
        layers = _us76_layers()
        temp = pres = None
        # Build from the top layer down so that the lowest matching layer wins.
        for i in reversed(range(len(layers))):
            base, lapse, t0, p0 = layers[i]
            t_here = t0 + lapse * (h - base)
            p_here = _layer_pressure(p0, t0, lapse, h - base, g0, gas)
            if temp is None:
                temp, pres = t_here, p_here
            else:
                upper = layers[i + 1][0]
                temp = ca.if_else(h < upper, t_here, temp)
                pres = ca.if_else(h < upper, p_here, pres)
        return temp, pres

    def density(self, alt_ft):
        """air density [slug/ft^3] at altitude ``alt_ft`` [ft]"""
        d = load("us1976")
        temp, pres = self.temperature_pressure(alt_ft)
        return pres / (d["gas_constant_J_kg_K"] * temp) / d["kg_m3_per_slug_ft3"]

    def speed_of_sound(self, alt_ft):
        """speed of sound [ft/s] at altitude ``alt_ft`` [ft]"""
        d = load("us1976")
        temp, _ = self.temperature_pressure(alt_ft)
        return ca.sqrt(d["gamma"] * d["gas_constant_J_kg_K"] * temp) * d["ft_per_m"]


@dataclass(frozen=True)
class StevensLewisADC:
    """The Stevens & Lewis ``adc`` law: the tropospheric density law at every altitude, with the
    temperature frozen at 390 R above 35,000 ft (as in the book's Fortran)."""

    name: str = "stevens-lewis"

    @property
    def altitude_range_ft(self) -> tuple[float, float]:
        """altitudes where the law is used [ft]; the engine data end at 50,000 ft and thrust is
        extrapolated above"""
        return (0.0, 100000.0)

    @staticmethod
    def _constants() -> dict:
        return load("stevens_lewis")["atmosphere_adc"]

    def density(self, alt_ft):
        """air density [slug/ft^3] at altitude ``alt_ft`` [ft]"""
        adc = self._constants()
        k = adc["constants"]
        tfac = 1.0 - k["tfac_per_ft"] * alt_ft
        return adc["rho0_slug_ft3"] * tfac ** k["density_exponent"]

    def speed_of_sound(self, alt_ft):
        """speed of sound [ft/s] at altitude ``alt_ft`` [ft]"""
        k = self._constants()["constants"]
        tfac = 1.0 - k["tfac_per_ft"] * alt_ft
        temp = ca.if_else(
            alt_ft >= k["tropopause_ft"],
            k["tropopause_temperature_R"],
            k["sea_level_temperature_R"] * tfac,
        )
        return ca.sqrt(k["gamma"] * k["gas_constant_ft_lbf_slug_R"] * temp)


ATMOSPHERES = {"us76": US1976(), "stevens-lewis": StevensLewisADC()}
"""Atmosphere models by their CLI name."""
