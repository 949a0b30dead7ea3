"""The aerodynamics of a DAVE-ML model as an ``AeroModel`` (default: NASA's F-16 check-case file).

The DAVE-ML file gives body-axis coefficients about its moment reference center (MRC) from the
S-119 standard inputs (true airspeed, alpha, beta, body rates, surface deflections). This
module binds those inputs to the plant's (``PORTS``: units converted, signs checked against
the file's declarations) and moves the moments from the MRC to the actual c.g., as the flat-
and round-Earth equations expect:

    Cm(cg) = Cm(mrc) + (x_mrc - x_cg) Cz,      Cn(cg) = Cn(mrc) - (x_mrc - x_cg) (cbar / b) Cy

(x in fractions of the mean chord, positive aft). NASA's F-16 (``F16_aero.dml``) is Garza &
Morelli's table model of Nguyen's TP-1538 data with its MRC at 35 % of the chord; its tables
hold their end values outside the data ("extrapolate neither"), unlike the Stevens & Lewis
Fortran (``TableAero``), which continues the end segments.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import ClassVar

import casadi as ca

from flightctl.model.aero.base import AeroCoefficients
from flightctl.model.daveml import (
    DaveModel,
    Port,
    UnitError,
    load_shipped,
    port_factor,
    read,
    shipped,
)

ANU = ("aircraft nose up", "ANU", "nose up")
AND = ("aircraft nose down", "AND", "nose down")
ANR = ("aircraft nose right", "ANR", "nose right")
ANL = ("aircraft nose left", "ANL", "nose left")
RWD = ("right wing down", "RWD")
LWD = ("left wing down", "LWD", "left roll")
INPUTS = (
    Port("trueAirspeed", "ft_s"),
    Port("angleOfAttack", "rad", ANU, AND),
    Port("angleOfSideslip", "rad", ("wind in right ear", "ANL", "RT"), ("wind in left ear",)),
    Port("bodyAngularRate_Roll", "rad_s", RWD, ("left wing down", "LWD")),
    Port("bodyAngularRate_Pitch", "rad_s", ANU, AND),
    Port("bodyAngularRate_Yaw", "rad_s", ANR, ANL),
    Port("elevatorDeflection", "rad", ("trailing edge down", "TED"), ("trailing edge up", "TEU")),
    Port("aileronDeflection", "rad", ("left roll", "LWD"), ("right roll", "RWD")),
    Port("rudderDeflection", "rad", ("TEL", "trailing edge left"), ("TER", "trailing edge right")),
)
"""the model's inputs (name, the plant's unit, the plant's sign convention and its opposite):
airspeed first, then alpha, beta, p, q, r and the three surfaces"""
OUTPUTS = (
    Port("aeroBodyForceCoefficient_X", "nd", ("FWD", "forward"), ("AFT", "aft")),
    Port("aeroBodyForceCoefficient_Y", "nd", ("RIGHT", "RT"), ("LEFT", "LT")),
    Port("aeroBodyForceCoefficient_Z", "nd", ("DOWN", "DWN"), ("UP",)),
    Port("aeroBodyMomentCoefficient_Roll", "nd", RWD, LWD),
    Port("aeroBodyMomentCoefficient_Pitch", "nd", ANU, AND),
    Port("aeroBodyMomentCoefficient_Yaw", "nd", ANR, ANL),
)
"""the model's outputs, in ``AeroCoefficients`` order, with the plant's conventions"""
GEOMETRY = (
    Port("referenceWingArea", "ft2"),
    Port("referenceWingSpan", "ft"),
    Port("referenceWingChord", "ft"),
)
"""the reference geometry the model declares (S, b, cbar)"""


@cache
def _bound(path: str) -> tuple[DaveModel, tuple[float, ...], tuple[float, ...]]:
    """The model at ``path`` ("" the shipped F-16) and its input and output factors."""
    model = load_shipped("F16_aero") if not path else read(path)
    for port in (*INPUTS, *OUTPUTS, *GEOMETRY):
        try:
            model.variable(port.name)
        except ValueError:
            raise UnitError(
                f"{model.source}: has no variableDef named {port.name!r}, which an aero model "
                "bound to the plant needs (AIAA S-119 names)"
            ) from None
    return (
        model,
        tuple(port_factor(model, p) for p in INPUTS),
        tuple(1.0 / port_factor(model, p) for p in OUTPUTS),
    )


def _digest(path: str) -> str:
    target = shipped("F16_aero") if not path else Path(path)
    try:
        return hashlib.sha256(target.read_bytes()).hexdigest()[:16]
    except OSError as exc:
        raise ValueError(f"DAVE-ML aero file {path!r} cannot be read ({exc})") from None


@dataclass(frozen=True)
class DaveMLAero:
    """An ``AeroModel`` read from a DAVE-ML file (default: NASA's F-16, ``F16_aero.dml``)."""

    path: str = ""
    """the DAVE-ML file ("" the shipped ``F16_aero.dml``)"""
    mrc_xcg: float = 0.35
    """the file's moment reference center [fraction of cbar, aft of the leading edge]"""
    digest: str = field(default="", compare=True)
    """SHA-256 prefix of the file (filled in): the compile cache key follows the content"""

    name: ClassVar[str] = "daveml"

    def __post_init__(self) -> None:
        if not self.digest:
            object.__setattr__(self, "digest", _digest(self.path))
        _bound(self.path)  # a file that cannot be bound fails here, in one line

    @property
    def model(self) -> DaveModel:
        """the parsed DAVE-ML model"""
        return _bound(self.path)[0]

    def _range(self, port: Port) -> tuple[float, float]:
        model, factors, _ = _bound(self.path)
        vid = model.var_id(port.name)
        k = factors[INPUTS.index(port)]
        lo = hi = None
        for fn in model.functions.values():
            for inp, axis in zip(fn.inputs, fn.breakpoints):
                if inp == vid:
                    lo = axis[0] if lo is None else min(lo, axis[0])
                    hi = axis[-1] if hi is None else max(hi, axis[-1])
        if lo is None:
            return (-float("inf"), float("inf"))
        return tuple(sorted((lo / k, hi / k)))

    @property
    def alpha_range_rad(self) -> tuple[float, float]:
        """alpha range of the file's tables [rad]; outside it the tables hold their ends"""
        return self._range(INPUTS[1])

    @property
    def beta_range_rad(self) -> tuple[float, float]:
        """beta range of the file's tables [rad]"""
        return self._range(INPUTS[2])

    def geometry(self) -> tuple[float, float, float]:
        """(S [ft^2], b [ft], cbar [ft]) declared by the file."""
        model = self.model
        out = model.symbolic({}, [p.name for p in GEOMETRY])
        return tuple(float(out[model.var_id(p.name)]) for p in GEOMETRY)

    def coefficients(
        self, alpha, beta, p, q, r, vt, de, da, dr, xcg: float, b: float, cbar: float
    ) -> AeroCoefficients:
        """Body-axis coefficients about the actual c.g. (``AeroModel``): alpha, beta, de, da,
        dr [rad]; p, q, r [rad/s]; vt [ft/s]; xcg [fraction of cbar]; b, cbar [ft]."""
        model, k_in, k_out = _bound(self.path)
        values = (vt, alpha, beta, p, q, r, de, da, dr)
        given = {port.name: k * v for port, k, v in zip(INPUTS, k_in, values)}
        res = model.symbolic(given, [port.name for port in OUTPUTS])
        cx, cy, cz, cl, cm, cn = (
            k * res[model.var_id(port.name)] for port, k in zip(OUTPUTS, k_out)
        )
        dx = self.mrc_xcg - xcg
        cm = cm + dx * cz
        cn = cn - dx * (cbar / b) * cy
        if not isinstance(cx, (ca.SX, ca.MX)) and not any(
            isinstance(v, (ca.SX, ca.MX)) for v in (cy, cz, cl, cm, cn)
        ):
            cx, cy, cz, cl, cm, cn = (ca.DM(v) for v in (cx, cy, cz, cl, cm, cn))
        return AeroCoefficients(cx, cy, cz, cl, cm, cn)
