"""Mass, inertia and geometry of the F-16 (Stevens & Lewis / NASA TP-1538), as one record.

Everything a Monte Carlo run may perturb lives here, apart from the state, so that it can become
an input of a compiled function. Numbers come from ``flightctl/data/stevens_lewis.json``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from flightctl.data import load


@dataclass(frozen=True)
class F16Params:
    """Rigid-body and reference-geometry parameters of the F-16.

    The defaults reproduce the published Stevens & Lewis numbers: 1/m = 1.57e-3 slug^-1 and the
    book's rounded inertia constants c1..c9 (``inertia_constants="rounded"``). With
    ``inertia_constants="exact"`` c1..c9 are computed from Ixx, Iyy, Izz, Ixz instead.
    """

    mass_slug: float
    """m: aircraft mass [slug]"""
    ixx_slug_ft2: float
    """Ixx: roll moment of inertia [slug ft^2], body axes"""
    iyy_slug_ft2: float
    """Iyy: pitch moment of inertia [slug ft^2], body axes"""
    izz_slug_ft2: float
    """Izz: yaw moment of inertia [slug ft^2], body axes"""
    ixz_slug_ft2: float
    """Ixz: product of inertia [slug ft^2], body axes"""
    hx_slug_ft2_s: float
    """hx: engine angular momentum along body x [slug ft^2/s]"""
    s_ft2: float
    """S: wing reference area [ft^2]"""
    b_ft: float
    """b: wing span [ft]"""
    cbar_ft: float
    """cbar: mean aerodynamic chord [ft]"""
    xcg: float
    """xcg: c.g. position [fraction of cbar], positive aft"""
    xcgr: float
    """xcgr: reference c.g. of the aero data [fraction of cbar]"""
    g_ft_s2: float
    """g: gravitational acceleration [ft/s^2]"""
    inertia_constants: str = "rounded"
    """"rounded" (the book's printed c1..c9) or "exact" (computed from the inertias)"""

    def __post_init__(self) -> None:
        if not isinstance(self.xcg, (int, float)):
            return  # symbolic parameters (inputs of a compiled function) are not checked here
        if not 0.0 < self.xcg < 1.0:
            raise ValueError(f"xcg = {self.xcg} is outside (0, 1): give it as a fraction of cbar")
        if self.mass_slug <= 0.0:
            raise ValueError(f"mass_slug = {self.mass_slug} must be positive")
        if self.inertia_constants not in ("rounded", "exact"):
            raise ValueError('inertia_constants must be "rounded" or "exact"')

    @property
    def c(self) -> tuple[float, ...]:
        """Stevens & Lewis inertia constants (c1, ..., c9); the paper calls them I1..I9."""
        if self.inertia_constants == "rounded":
            return tuple(_book()["inertia_constants_c1_c9"]["values"])
        ixx, iyy, izz, ixz = (
            self.ixx_slug_ft2,
            self.iyy_slug_ft2,
            self.izz_slug_ft2,
            self.ixz_slug_ft2,
        )
        gam = ixx * izz - ixz**2
        return (
            ((iyy - izz) * izz - ixz**2) / gam,
            (ixx - iyy + izz) * ixz / gam,
            izz / gam,
            ixz / gam,
            (izz - ixx) / iyy,
            ixz / iyy,
            1.0 / iyy,
            (ixx * (ixx - iyy) + ixz**2) / gam,
            ixx / gam,
        )

    def with_(self, **changes) -> F16Params:
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)


def _book() -> dict:
    return load("stevens_lewis")["mass_and_geometry"]


def f16_params(xcg: float | None = None, inertia_constants: str = "rounded") -> F16Params:
    """The F-16 of Stevens & Lewis, with the c.g. at ``xcg`` (default: the reference 0.35)."""
    book = _book()
    return F16Params(
        mass_slug=book["mass_used_by_published_tables_slug"],
        ixx_slug_ft2=book["Ixx_slug_ft2"],
        iyy_slug_ft2=book["Iyy_slug_ft2"],
        izz_slug_ft2=book["Izz_slug_ft2"],
        ixz_slug_ft2=book["Ixz_slug_ft2"],
        hx_slug_ft2_s=book["hx_slug_ft2_per_s"],
        s_ft2=book["S_ft2"],
        b_ft=book["b_ft"],
        cbar_ft=book["cbar_ft"],
        xcg=book["xcgr"] if xcg is None else float(xcg),
        xcgr=book["xcgr"],
        g_ft_s2=book["g_ft_s2"],
        inertia_constants=inertia_constants,
    )
