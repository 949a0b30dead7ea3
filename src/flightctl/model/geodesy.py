"""WGS-84 geodesy and J2 gravitation, as CasADi expressions (ft, rad, s).

Frames: ECEF (Earth-centred, Earth-fixed: x through the Greenwich meridian on the equator, z
through the north pole); ECI (Earth-centred inertial), which coincides with ECEF at t = 0 and
about whose z axis ECEF turns at ``omega``; NED (north, east, down) at a point, down along the
ellipsoid normal (geodetic latitude). Everything works on floats, NumPy values and SX/MX.

``ecef_to_geodetic`` is the closed-form (non-iterative) solution of Heikkinen (1982) by way of
Ferrari's quartic, exact up to rounding everywhere outside a small sphere around the Earth's
centre (the tests check it against pymap3d to 1 mm and by round trips).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as ca

from flightctl.data import load


@dataclass(frozen=True)
class Earth:
    """A rotating ellipsoidal Earth with J2 gravitation (default: WGS-84), in ft and s."""

    a_ft: float
    """semi-major (equatorial) axis [ft]"""
    f: float
    """flattening [-]"""
    gm_ft3_s2: float
    """gravitational parameter GM [ft^3/s^2]"""
    omega_rad_s: float
    """rotation rate about the z axis [rad/s]"""
    j2: float
    """second zonal harmonic J2 [-] (0: a central field)"""

    @cached_property
    def b_ft(self) -> float:
        """semi-minor (polar) axis [ft]"""
        return self.a_ft * (1.0 - self.f)

    @cached_property
    def e2(self) -> float:
        """first eccentricity squared [-]"""
        return self.f * (2.0 - self.f)

    # -- positions --------------------------------------------------------------------------
    def radii(self, lat):
        """(M, N): meridian and prime-vertical radii of curvature at geodetic ``lat`` [ft]."""
        w2 = 1.0 - self.e2 * ca.sin(lat) ** 2
        n = self.a_ft / ca.sqrt(w2)
        return n * (1.0 - self.e2) / w2, n

    def geodetic_to_ecef(self, lat, lon, h):
        """ECEF position [ft] of geodetic latitude, longitude [rad] and height ``h`` [ft]."""
        _, n = self.radii(lat)
        cl = ca.cos(lat)
        return (
            (n + h) * cl * ca.cos(lon),
            (n + h) * cl * ca.sin(lon),
            (n * (1.0 - self.e2) + h) * ca.sin(lat),
        )

    def ecef_to_geodetic(self, x, y, z):
        """Geodetic (latitude [rad], longitude [rad], height [ft]) of an ECEF point [ft].

        Longitude is atan2(y, x); latitude and height depend on p = sqrt(x^2 + y^2) and z only,
        so the same call on ECI coordinates gives latitude, height and the inertial longitude."""
        a, b, e2 = self.a_ft, self.b_ft, self.e2
        ep2 = (a * a - b * b) / (b * b)
        p = ca.sqrt(x * x + y * y)
        big_f = 54.0 * b * b * z * z
        g = p * p + (1.0 - e2) * z * z - e2 * (a * a - b * b)
        c = e2 * e2 * big_f * p * p / (g * g * g)
        # sqrt(c^2 + 2c) = sqrt(c) sqrt(c + 2), sqrt(c) written with |z|: its derivative stays
        # finite on the equator (z = 0), where d sqrt(c)/dc is infinite
        sqrt_c = e2 * math.sqrt(54.0) * b * ca.fabs(z) * p / (g * ca.sqrt(g))
        s = (1.0 + c + sqrt_c * ca.sqrt(c + 2.0)) ** (1.0 / 3.0)
        k = s + 1.0 + 1.0 / s
        big_p = big_f / (3.0 * k * k * g * g)
        q = ca.sqrt(1.0 + 2.0 * e2 * e2 * big_p)
        r0 = -(big_p * e2 * p) / (1.0 + q) + ca.sqrt(
            0.5 * a * a * (1.0 + 1.0 / q)
            - big_p * (1.0 - e2) * z * z / (q * (1.0 + q))
            - 0.5 * big_p * p * p
        )
        t = p - e2 * r0
        u = ca.sqrt(t * t + z * z)
        v = ca.sqrt(t * t + (1.0 - e2) * z * z)
        z0 = b * b * z / (a * v)
        h = u * (1.0 - b * b / (a * v))
        lat = ca.atan2(z + ep2 * z0, p)
        return lat, ca.atan2(y, x), h

    # -- frames -----------------------------------------------------------------------------
    @staticmethod
    def ned_axes(lat, lon):
        """Rows: the north, east and down unit vectors at (``lat``, ``lon``) in the frame whose
        longitude ``lon`` is measured (ECEF with geographic, ECI with inertial longitude): the
        matrix that takes that frame's components into NED."""
        sl, cl = ca.sin(lat), ca.cos(lat)
        so, co = ca.sin(lon), ca.cos(lon)
        return ca.vertcat(
            ca.horzcat(-sl * co, -sl * so, cl),
            ca.horzcat(-so, co, 0.0),
            ca.horzcat(-cl * co, -cl * so, -sl),
        )

    # -- gravitation ------------------------------------------------------------------------
    def gravitation(self, x, y, z):
        """J2 gravitational acceleration [ft/s^2] at a point [ft] (ECI or ECEF: the field is
        symmetric about the z axis)."""
        r2 = x * x + y * y + z * z
        r = ca.sqrt(r2)
        k = 1.5 * self.j2 * self.a_ft**2 / r2
        zz = 5.0 * z * z / r2
        mu = -self.gm_ft3_s2 / (r2 * r)
        return (
            mu * x * (1.0 + k * (1.0 - zz)),
            mu * y * (1.0 + k * (1.0 - zz)),
            mu * z * (1.0 + k * (3.0 - zz)),
        )

    def potential(self, x, y, z):
        """Gravitational potential energy per unit mass [ft^2/s^2] of the J2 field (its
        gradient is ``-gravitation``)."""
        r2 = x * x + y * y + z * z
        r = ca.sqrt(r2)
        p2 = 0.5 * (3.0 * z * z / r2 - 1.0)
        return -self.gm_ft3_s2 / r * (1.0 - self.j2 * self.a_ft**2 / r2 * p2)


def wgs84() -> Earth:
    """The WGS-84 Earth (``flightctl/data/wgs84.json``: NIMA TR8350.2)."""
    d = load("wgs84")
    ft = d["ft_per_m"]
    return Earth(
        a_ft=d["semi_major_axis_m"] * ft,
        f=1.0 / d["inverse_flattening"],
        gm_ft3_s2=d["gm_m3_s2"] * ft**3,
        omega_rad_s=d["rotation_rate_rad_s"],
        j2=-math.sqrt(5.0) * d["normalized_c20"],
    )
