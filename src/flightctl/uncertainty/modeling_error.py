"""Modeling error of the controller's aerodynamic moments (Table 1; docs/theory/derivations.md).

The truth (plant) keeps the nominal coefficient functions C_j. The controller's model uses

    Chat_j(alpha, beta) = (1 + e_j) C_j(alpha, beta),   j = the 13 ``MOMENT_COEFFICIENTS``,

with ``e_j`` a dimensionless relative factor (0.5 = +50 %); the force functions stay exact. The
"average error" of Table 1 is ``E_j = 100 sum|Chat_j - C_j| / sum|C_j|`` [percent] over the Morelli
fit grid, so scaling gives ``E_j = 100 |e_j|`` exactly. Table 1's numbers live in
``flightctl/data/lee_kim_2001_table1.json``, never in this module.

Custom sets are TOML files with one table (factors in relative units *or* in percent; omitted
coefficients default to 0)::

    [modeling_error]
    name = "pitch only"                   # optional
    factors = { Cm = 0.5, Cmde = -0.2 }   # or: percent = { Cm = 50, Cmde = -20 }
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import (
    ALPHA_ONLY,
    MOMENT_COEFFICIENTS,
    component_function,
    scale_moments,
)
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.data import load
from flightctl.io import read_toml
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.validation import names_text, show

CONTROL_DERIVATIVES = ("Clda", "Cldr", "Cmde", "Cnda", "Cndr")
"""control derivatives: their factors must keep ghat2 close enough to g2 (theory Sec. 6)"""

CONTROL_FACTOR_MIN = -0.5
"""control-derivative factors must be > this: at e <= -0.5, rho(I - ghat2^-1 g2) >= 1"""

MAX_FACTOR = 100.0
"""largest relative factor accepted (+10,000 %): beyond it the controller's model is not a
model of this aircraft, and factors such as 1e300 overflow the compiled run"""

PRESETS = ("none", "paper")
"""named sets accepted by ``preset`` (besides a path to a .toml file)"""

_TABLE1 = "lee_kim_2001_table1"
_NAMES = ", ".join(MOMENT_COEFFICIENTS)


def _check_number(name: str, value) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(
            f"factor for {name} must be a number, got {type(value).__name__} {show(value)}"
        )
    try:
        finite = math.isfinite(value)
    except OverflowError:  # an int too large for a float
        finite = False
    if not finite:
        raise ValueError(
            f"factor for {name} is {show(value)}; give a finite relative error (e.g. 0.5 for +50 %)"
        )


def check_factor(name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is an admissible relative factor [-] for ``name``."""
    if name not in MOMENT_COEFFICIENTS:
        raise ValueError(f"unknown moment coefficient {name!r}; accepted names: {_NAMES}")
    _check_number(name, value)
    if value <= -1.0:
        raise ValueError(
            f"factor for {name} is {value} <= -1: (1 + e) <= 0 zeroes or flips the "
            "coefficient; use e > -1 (e.g. -0.5 halves it)"
        )
    if value > MAX_FACTOR:
        raise ValueError(
            f"factor for {name} is {value:g} > {MAX_FACTOR:g} (more than +10,000 %): not a "
            f"modeling error of this aircraft; use -1 < e <= {MAX_FACTOR:g}"
        )
    if name in CONTROL_DERIVATIVES and value <= CONTROL_FACTOR_MIN:
        raise ValueError(
            f"factor for control derivative {name} is {value} <= "
            f"{CONTROL_FACTOR_MIN}: then rho(I - ghat2^-1 g2) >= 1 and the "
            "adaptive scheme loses its guarantee (theory Sec. 6); use "
            f"e > {CONTROL_FACTOR_MIN}, or a positive factor of any size"
        )


FORCE_ERRORS = ("Cx", "Cy", "Cz", "thrust")
"""what a force-model error scales: the controller's static force functions (the f1 of its outer
loop) and its engine model's thrust"""


def check_force_factor(name: str, value: float) -> None:
    """Raise ``ValueError`` unless ``value`` is an admissible relative error [-] of the
    controller's force model entry ``name`` (``FORCE_ERRORS``)."""
    _check_number(name, value)
    if not -1.0 < value <= MAX_FACTOR:
        raise ValueError(
            f"force factor for {name} is {value:g}: use -1 < e <= {MAX_FACTOR:g} ((1 + e) <= 0 "
            "would zero or flip the force)"
        )


@dataclass(frozen=True)
class ModelingError:
    """13 relative factors ``e`` [-] in Table 1 order: the controller uses (1 + e_j) C_j; and,
    beyond Table 1, relative errors of its force model."""

    e: tuple[float, ...]
    name: str = "custom"
    forces: tuple[float, ...] = (0.0,) * len(FORCE_ERRORS)
    """relative errors [-] of the controller's Cx, Cy, Cz (static functions) and thrust
    (``FORCE_ERRORS``): it uses (1 + e) times each; zero in the paper's scheme"""

    def __post_init__(self) -> None:
        for field_name, names, check, what in (
            ("e", MOMENT_COEFFICIENTS, check_factor, "a modeling error needs exactly"),
            ("forces", FORCE_ERRORS, check_force_factor, "a force-model error needs"),
        ):
            values = tuple(getattr(self, field_name))
            if len(values) != len(names):
                raise ValueError(
                    f"{what} {len(names)} factors in the order {', '.join(names)}; "
                    f"got {len(values)}"
                )
            for n, v in zip(names, values, strict=True):
                check(n, v)
            object.__setattr__(self, field_name, tuple(float(v) for v in values))
        if not isinstance(self.name, str):
            raise ValueError(f"modeling error name must be a string, got {self.name!r}")

    def as_array(self) -> np.ndarray:
        """the 13 factors e_j [-] as a float array (Table 1 order)"""
        return np.array(self.e, dtype=float)

    def scale(self, name: str) -> float:
        """the multiplier 1 + e_j [-] of coefficient ``name``"""
        if name not in MOMENT_COEFFICIENTS:
            raise ValueError(f"unknown moment coefficient {name!r}; accepted names: {_NAMES}")
        return 1.0 + self.e[MOMENT_COEFFICIENTS.index(name)]

    def to_dict(self) -> dict:
        """``{"name": ..., "factors": {coefficient: e_j}}`` (relative units, JSON-ready), with
        ``"forces"`` when the force model is in error"""
        out = {"name": self.name, "factors": dict(zip(MOMENT_COEFFICIENTS, self.e, strict=True))}
        if any(self.forces):
            out["forces"] = dict(zip(FORCE_ERRORS, self.forces, strict=True))
        return out

    @classmethod
    def from_mapping(
        cls, factors: Mapping[str, float], name: str = "custom", unit: str = "relative"
    ) -> ModelingError:
        """From ``{coefficient: value}``, ``unit`` "relative" or "percent"; missing names -> 0."""
        if unit not in ("relative", "percent"):
            raise ValueError(f"unit must be 'relative' or 'percent', got {unit!r}")
        unknown = [k for k in factors if k not in MOMENT_COEFFICIENTS]
        if unknown:
            raise ValueError(
                f"unknown coefficient name(s) {names_text(unknown, quote=True)}; "
                f"accepted names: {_NAMES}"
            )
        values = []
        for n in MOMENT_COEFFICIENTS:
            v = factors.get(n, 0.0)
            _check_number(n, v)  # bounds are checked in relative units by the constructor
            values.append(v / 100.0 if unit == "percent" else v)
        return cls(tuple(values), name)


def none() -> ModelingError:
    """the exact model: every factor zero"""
    return ModelingError((0.0,) * len(MOMENT_COEFFICIENTS), "none")


def paper() -> ModelingError:
    """Table 1 of the paper: e_j = s_j Table1_j / 100 with the signs s_j of the data file (+1)."""
    data = load(_TABLE1)
    pct, signs = data["average_error_percent"], data["signs"]
    return ModelingError(tuple(signs[n] * pct[n] / 100.0 for n in MOMENT_COEFFICIENTS), "paper")


def from_toml(path: str | Path) -> ModelingError:
    """Read a custom set from a TOML file (format in the module docstring)."""
    path = Path(path)
    doc = read_toml(path, "modeling-error file")
    where = f"{path}: "
    extra = [k for k in doc if k != "modeling_error"]
    if "modeling_error" not in doc or extra:
        raise ValueError(
            f"{where}expected exactly one table [modeling_error]"
            + (f", found unknown key(s) {names_text(extra, quote=True)}" if extra else "")
        )
    table = doc["modeling_error"]
    if not isinstance(table, dict):
        raise ValueError(f"{where}modeling_error must be a table, got {show(table)}")
    unknown = [k for k in table if k not in ("name", "factors", "percent")]
    if unknown:
        raise ValueError(
            f"{where}unknown key(s) {names_text(unknown, quote=True)} in "
            "[modeling_error]; accepted: name, factors, percent"
        )
    given = [k for k in ("factors", "percent") if k in table]
    if len(given) != 1:
        raise ValueError(
            f"{where}give exactly one of 'factors' (relative, 0.5 = +50 %) or "
            f"'percent' (50 = +50 %) in [modeling_error]; got {len(given)}"
        )
    key = given[0]
    if not isinstance(table[key], dict):
        raise ValueError(
            f"{where}modeling_error.{key} must be an inline table such as "
            f"{key} = {{ Cm = {0.5 if key == 'factors' else 50} }}"
        )
    name = table.get("name", path.stem)
    if not isinstance(name, str):
        raise ValueError(f"{where}modeling_error.name must be a string, got {show(name)}")
    try:
        return ModelingError.from_mapping(
            table[key], name, "relative" if key == "factors" else "percent"
        )
    except ValueError as exc:
        raise ValueError(f"{where}modeling_error.{key}: {exc}") from None


def preset(name_or_path: str | Path) -> ModelingError:
    """``"none"``, ``"paper"`` or the path of a .toml file (see ``from_toml``)."""
    if isinstance(name_or_path, str) and name_or_path.lower() in PRESETS:
        return none() if name_or_path.lower() == "none" else paper()
    if isinstance(name_or_path, Path) or str(name_or_path).lower().endswith(".toml"):
        return from_toml(name_or_path)
    raise ValueError(
        f"unknown modeling-error preset {name_or_path!r}; choose one of "
        f"{', '.join(PRESETS)} or the path of a .toml file"
    )


def perturbed_components(components: Mapping, error: ModelingError) -> dict:
    """The controller's coefficient functions: ``components`` with moments scaled by ``error``."""
    return scale_moments(components, error.e)


def fit_grid(grid_step_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(alpha, beta) grid axes [deg] of the Morelli fit domain (data file valid_ranges)."""
    ranges = load("morelli_1998")["valid_ranges"]
    axes = []
    for key in ("alpha_deg", "beta_deg"):
        lo, hi = ranges[key]
        count = (hi - lo) / grid_step_deg
        if grid_step_deg <= 0 or abs(count - round(count)) > 1e-9:
            raise ValueError(
                f"grid_step_deg = {grid_step_deg} must be > 0 and divide the "
                f"{key[:-4]} range {lo}..{hi} deg"
            )
        axes.append(np.linspace(lo, hi, int(round(count)) + 1))
    return axes[0], axes[1]


def evaluation_points(name: str, grid_step_deg: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Flattened (alpha, beta) points [deg] of G_j: alpha-only functions at beta = 0."""
    alpha, beta = fit_grid(grid_step_deg)
    if name in ALPHA_ONLY:
        return alpha, np.zeros_like(alpha)
    a, b = np.meshgrid(alpha, beta, indexing="ij")
    return a.ravel(), b.ravel()


def average_errors(
    error: ModelingError,
    aero=None,
    b: float | None = None,
    cbar: float | None = None,
    xcg: float | None = None,
    grid_step_deg: float = 1.0,
) -> dict[str, float]:
    """E_j = 100 sum|Chat_j - C_j| / sum|C_j| [percent] on G_j, for the 13 moment functions.

    Defaults: Morelli aero, the F-16 b [ft], cbar [ft] and reference xcg [fraction of cbar].
    """
    if aero is None:
        aero = MorelliAero()
    if b is None or cbar is None or xcg is None:
        par = f16_params()
        b = par.b_ft if b is None else b
        cbar = par.cbar_ft if cbar is None else cbar
        xcg = par.xcg if xcg is None else xcg
    fun = component_function(aero, float(b), float(cbar), float(xcg))
    out = {}
    for group in (
        tuple(n for n in MOMENT_COEFFICIENTS if n in ALPHA_ONLY),
        tuple(n for n in MOMENT_COEFFICIENTS if n not in ALPHA_ONLY),
    ):
        a_deg, b_deg = evaluation_points(group[0], grid_step_deg)
        vals = fun.map(a_deg.size).call(
            {"alpha": np.radians(a_deg)[None, :], "beta": np.radians(b_deg)[None, :]}
        )
        hat = perturbed_components(vals, error)
        for n in group:
            c, chat = np.asarray(vals[n]).ravel(), np.asarray(hat[n]).ravel()
            denom = np.abs(c).sum()
            out[n] = float(100.0 * np.abs(chat - c).sum() / denom) if denom > 0 else math.nan
    return {n: out[n] for n in MOMENT_COEFFICIENTS}


def table1_comparison(
    error: ModelingError | None = None, **kwargs
) -> list[tuple[str, float, float, float]]:
    """Rows (name, paper [%], ours [%], ours - paper [percentage points]) in Table 1 order.

    ``error`` defaults to the ``paper`` preset; ``kwargs`` go to ``average_errors``.
    """
    table = load(_TABLE1)["average_error_percent"]
    ours = average_errors(paper() if error is None else error, **kwargs)
    return [(n, float(table[n]), ours[n], ours[n] - float(table[n])) for n in MOMENT_COEFFICIENTS]


@cache
def _ghat2_function():
    """``f(factors[13]) -> (ghat2^-1 g2)`` at the paper's trim (Morelli, US-1976, 500 ft/s,
    10,000 ft), compiled once per process as a CasADi SX function."""
    plant = F16(params=f16_params(inertia_constants="exact"))
    res = trim(plant, TrimCondition(500.0, 10000.0))
    x = ca.DM(res.state)
    thrust = float(plant.thrust(res.state))
    factors = ca.SX.sym("e", len(MOMENT_COEFFICIENTS))
    g2 = split_terms(plant, x, thrust).g2
    ghat2 = split_terms(plant, x, thrust, factors).g2
    return ca.Function("ghat2_inv_g2", [factors], [ca.solve(ghat2, ca.SX(g2))])


def effectiveness_eigenvalues(factors) -> np.ndarray:
    """Eigenvalues of ghat2^-1 g2 at the paper's trim for 13 moment factors (Table 1 order).

    Theory note Sec. 3.2 (a): with the network at its ideal value the recursion
    u_k = ghat2^-1 [nu_c + Delta2(u_{k-1}) + v] contracts iff rho(I - ghat2^-1 g2) < 1, i.e. all
    these eigenvalues lie in the unit disc centred at 1. The per-coefficient rule e > -0.5 does
    not guarantee it when the aileron's roll and yaw effects are perturbed independently.
    """
    e = np.asarray(factors, dtype=float).ravel()
    if e.size != len(MOMENT_COEFFICIENTS):
        raise ValueError(f"need {len(MOMENT_COEFFICIENTS)} factors ({_NAMES}), got {e.size}")
    return np.linalg.eigvals(np.asarray(_ghat2_function()(e)))


def contraction_radius(factors) -> float:
    """rho(I - ghat2^-1 g2) at the paper's trim (< 1: the u-dependent error is contracting)."""
    return float(np.max(np.abs(1.0 - effectiveness_eigenvalues(factors))))
