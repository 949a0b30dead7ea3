"""Stevens & Lewis / NASA TP-1538 low-fidelity F-16 aerodynamics from the published tables.

All numbers come from ``flightctl/data/stevens_lewis.json`` (key ``aero_tables``); the build-up
follows its ``force_moment_buildup_in_words``. The tables take angles in degrees, so the radian
inputs are converted here with ``flightctl.units.rad2deg`` (180/pi; see ``coefficients``).
Lookups are the piecewise-linear CasADi expressions of ``lookup.py`` (linear extrapolation beyond
the breakpoints, as in the book's Fortran), so the same code runs on floats and on ``SX``/``MX``.

Three table variants:

* ``"book"``: the ``data`` / ``value_used`` entries, which reproduce S&L Table 3.5-2;
* ``"eam"``: E. A. Morelli's MATLAB / NASA DAVE-ML variant (the older CL table and the
  ``alternative`` values of DLDR, DNDA and the two disputed DAMP entries), which reproduces the
  17 DAVE-ML check cases;
* ``"aerobench"``: the transcription AeroBench flies (its ``stevens`` option): the older CL
  table, the ``alternative`` CZ0 at alpha = 5 and 20 deg (found only in the AeroBench lineage)
  and the ``alternative`` DNDA entry; DLDR and DAMP as the book. (AeroBench's idle-thrust typo
  is the engine's, not the aero tables': it changes the published GCAS run's lowest altitude by
  0.03 ft and is not reproduced.)
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import cache
from typing import ClassVar

import casadi as ca
import numpy as np

from flightctl.data import load
from flightctl.model.aero.base import AeroCoefficients
from flightctl.model.aero.lookup import lookup_1d, lookup_2d
from flightctl.units import deg2rad, rad2deg

VARIANTS = ("book", "eam", "aerobench")
"""allowed values of ``TableAero.variant``"""

_DATA = load("stevens_lewis")
_AERO = _DATA["aero_tables"]
# Constants of the CY and CZ formulas and the table normalisations (structured copies of the
# "description" texts in the data file).
_CY = _AERO["CY"]["coefficients_per_deg"]
_CZ = _AERO["CZ"]["elevator_term"]
_FULL = _AERO["full_deflections_deg"]
_ALPHA_DEG = tuple(_AERO["CX"]["col_breakpoints_alpha_deg"])
_BETA_DEG = tuple(_AERO["DLDA"]["row_breakpoints_beta_deg"])


def _set_alternative(table: np.ndarray, variant: dict, row_pattern: str, row_labels) -> None:
    """Put ``variant["alternative"]`` into ``table`` at the place named by ``variant["entry"]``.

    The entry text names the row (matched by ``row_pattern`` against ``row_labels``) and the
    alpha column, e.g. "beta=-10, alpha=30" or "Cmq at alpha=-5 (...)". The value found there
    must equal ``value_used``, which guards against a misread entry.
    """
    entry = variant["entry"]
    row, col = re.search(row_pattern, entry), re.search(r"alpha=(-?\d+)", entry)
    labels = [str(x) for x in row_labels]
    if row is None or col is None or row.group(1) not in labels:
        raise ValueError(f"cannot locate table variant entry {entry!r}")
    i, j = labels.index(row.group(1)), _ALPHA_DEG.index(int(col.group(1)))
    if not np.isclose(table[i, j], variant["value_used"]):
        raise ValueError(f"variant entry {entry!r} does not hold value_used")
    table[i, j] = variant["alternative"]


@cache
def _tables(variant: str) -> dict[str, np.ndarray]:
    """NumPy copies of the aero tables for ``variant`` (built once per variant)."""
    t = {k: np.array(_AERO[k]["data"], dtype=float) for k in ("CX", "CM", "CN", "DLDA", "DNDR")}
    t["CZ0"] = np.array(_AERO["CZ"]["CZ0"], dtype=float)
    for k in ("CL", "DLDR", "DNDA", "DAMP"):
        t[k] = np.array(_AERO[k]["data"], dtype=float)
    if variant in ("eam", "aerobench"):
        t["CL"] = np.array(_AERO["CL"]["variant_older"]["data"], dtype=float)
    if variant == "aerobench":
        for v in _AERO["DNDA"]["variants"]:
            _set_alternative(t["DNDA"], v, r"beta=(-?\d+)", _BETA_DEG)
        cz0 = _AERO["CZ"]["variants"][0]
        alphas = [int(a) for a in re.findall(r"alpha=(-?\d+)", cz0["entry"])]
        for a, used, alt in zip(alphas, cz0["value_used"], cz0["alternative"], strict=True):
            j = _ALPHA_DEG.index(a)
            if not np.isclose(t["CZ0"][j], used):
                raise ValueError(f"variant entry {cz0['entry']!r} does not hold value_used")
            t["CZ0"][j] = alt
    if variant == "eam":
        for k in ("DLDR", "DNDA"):
            for v in _AERO[k]["variants"]:
                _set_alternative(t[k], v, r"beta=(-?\d+)", _BETA_DEG)
        damp = _AERO["DAMP"]
        for v in damp["variants"]:
            _set_alternative(t["DAMP"], v, r"^(\w+) at", damp["row_names"])
    for a in t.values():
        a.flags.writeable = False
    return t


@dataclass(frozen=True)
class TableAero:
    """Stevens & Lewis table aerodynamics (``AeroModel``), ``variant`` "book" or "eam"."""

    variant: str = "book"
    """"book" (reproduces S&L Table 3.5-2), "eam" (Morelli's MATLAB / DAVE-ML tables) or
    "aerobench" (the transcription AeroBench flies; module docstring)"""

    name: ClassVar[str] = "tables"
    alpha_range_rad: ClassVar[tuple[float, float]] = (
        deg2rad(min(_ALPHA_DEG)),
        deg2rad(max(_ALPHA_DEG)),
    )
    """alpha range of the tables, -10..45 deg [rad]; outside it results are extrapolated"""
    beta_range_rad: ClassVar[tuple[float, float]] = (
        deg2rad(min(_BETA_DEG)),
        deg2rad(max(_BETA_DEG)),
    )
    """beta range of the tables, -30..30 deg [rad]"""
    xcgr: ClassVar[float] = _DATA["mass_and_geometry"]["xcgr"]
    """reference c.g. of the moment tables [fraction of cbar]"""

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"unknown TableAero variant {self.variant!r}; use one of {VARIANTS}")

    def coefficients(
        self, alpha, beta, p, q, r, vt, de, da, dr, xcg: float, b: float, cbar: float
    ) -> AeroCoefficients:
        """Body-axis coefficients about the actual c.g.

        alpha, beta, de, da, dr [rad]; p, q, r [rad/s]; vt [ft/s]; xcg [fraction of cbar];
        b, cbar [ft]. Floats, NumPy values or CasADi ``SX``/``MX`` (float inputs give 1x1
        ``casadi.DM`` results). Degrees are formed with 180/pi: the DAVE-ML check cases are
        given in degrees, and 180/pi inverts the test's pi/180 exactly, whereas the Fortran
        RTOD = 57.29578 would add a relative error of 8.5e-9 (below every printed digit).
        """
        t = _tables(self.variant)
        a_deg, b_deg = rad2deg(alpha), rad2deg(beta)
        el, ail, rdr = rad2deg(de), rad2deg(da), rad2deg(dr)
        dail, drdr = ail / _FULL["aileron"], rdr / _FULL["rudder"]
        alphas, betas = _ALPHA_DEG, _BETA_DEG
        els = _AERO["CX"]["row_breakpoints_de_deg"]
        abs_betas = _AERO["CL"]["row_breakpoints_abs_beta_deg"]

        cx = lookup_2d(el, a_deg, els, alphas, t["CX"])
        cy = (
            _CY["beta_deg"] * b_deg + _CY["per_full_aileron"] * dail + _CY["per_full_rudder"] * drdr
        )
        cz = lookup_1d(a_deg, alphas, t["CZ0"]) * (1 - (b_deg / _CZ["beta_scale_deg"]) ** 2)
        cz = cz + _CZ["per_full_elevator"] * el / _FULL["elevator"]
        s_beta, abs_beta = ca.sign(b_deg), ca.fabs(b_deg)
        cl = (
            s_beta * lookup_2d(abs_beta, a_deg, abs_betas, alphas, t["CL"])
            + lookup_2d(b_deg, a_deg, betas, alphas, t["DLDA"]) * dail
            + lookup_2d(b_deg, a_deg, betas, alphas, t["DLDR"]) * drdr
        )
        cm = lookup_2d(el, a_deg, els, alphas, t["CM"])
        cn = (
            s_beta * lookup_2d(abs_beta, a_deg, abs_betas, alphas, t["CN"])
            + lookup_2d(b_deg, a_deg, betas, alphas, t["DNDA"]) * dail
            + lookup_2d(b_deg, a_deg, betas, alphas, t["DNDR"]) * drdr
        )

        # Damping (rates in rad/s), then the c.g. shift with the total CZ and CY.
        d = {
            k: lookup_1d(a_deg, alphas, row)
            for k, row in zip(_AERO["DAMP"]["row_names"], t["DAMP"], strict=True)
        }
        cq = cbar * q / (2 * vt)
        b2v = b / (2 * vt)
        cx = cx + cq * d["CXq"]
        cy = cy + b2v * (d["CYr"] * r + d["CYp"] * p)
        cz = cz + cq * d["CZq"]
        cl = cl + b2v * (d["Clr"] * r + d["Clp"] * p)
        cm = cm + cq * d["Cmq"] + cz * (self.xcgr - xcg)
        cn = cn + b2v * (d["Cnr"] * r + d["Cnp"] * p) - cy * (self.xcgr - xcg) * cbar / b
        return AeroCoefficients(cx, cy, cz, cl, cm, cn)
