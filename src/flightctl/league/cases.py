"""The league's robustness axis: named cases, each flying every scenario at every flight
condition under one fixed perturbation of what the controllers know or of the loop.

A ``[robustness.LABEL]`` table of a league spec is one case (in file order; without any, the
league flies one nominal case and its cells are those of the grid alone). A cell is then a
scenario at a flight condition in a case, and the case's label ends the cell's condition key
(``V350-h5000-cg0.35-ghat2+50%``), so the results, the heat map and the resume treat it as one
more condition. The keys of a case (each optional; an empty table is the nominal case)::

    force_model_rel  { Cx, Cy, Cz, thrust }: relative errors of the controllers' force model,
                     its static force coefficients and its engine's thrust (the f1 of their
                     outer loops); the truth stays exact. Table 1 perturbs only moments.
    ghat2_rel        every control derivative of the controllers' model (Clda, Cldr, Cmde,
                     Cnda, Cndr: ghat2) in error by this factor, replacing their sampled factors
                     (the other factors keep [uncertainty]'s distribution); either sign, > -0.5
    actuator_tau_s   every run's actuator time constant [s] (bandwidth 1 / tau), replacing the
                     sampled one
    delay_steps      the sensors' transport delay [RK4 steps], replacing [sensors].delay_steps
                     (a structure: the controllers are compiled again for it)

A case changes only these: every sample keeps the uncertainty it has in every other case
(common random numbers across cases as across cells).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from flightctl.campaigns.distributions import Distribution, FactorSpec
from flightctl.campaigns.spec import CampaignSpec
from flightctl.sim.closed_loop import N_FORCE_FACTORS
from flightctl.sim.sensors import MAX_DELAY_STEPS
from flightctl.uncertainty.modeling_error import (
    CONTROL_DERIVATIVES,
    CONTROL_FACTOR_MIN,
    FORCE_ERRORS,
    MAX_FACTOR,
)
from flightctl.validation import Interval, Key, Table, check_table, fail, show

MAX_ACTUATOR_TAU_S = 1.0
"""slowest actuator a case may fly [s] (50 times the F-16's 1 / 20.2 s)"""

CASE_KEYS = {
    "force_model_rel": Key(Table(), {}),
    "ghat2_rel": Key(Interval(float, CONTROL_FACTOR_MIN, MAX_FACTOR, closed="right"), None),
    "actuator_tau_s": Key(Interval(float, 0.0, MAX_ACTUATOR_TAU_S, closed="right"), None),
    "delay_steps": Key(Interval(int, 0, MAX_DELAY_STEPS), None),
}
"""[robustness.LABEL]: one case of the robustness axis"""

FORCE_KEYS = {n: Key(Interval(float, -1.0, MAX_FACTOR, closed="right"), 0.0) for n in FORCE_ERRORS}
"""[robustness.LABEL.force_model_rel]: relative errors of the controllers' force model"""


@dataclass(frozen=True)
class Case:
    """One case of the robustness axis (the default: the nominal league, no label)."""

    label: str = ""
    """the case's name, the end of its cells' condition keys ("" for a league without cases)"""
    force_factors: tuple[float, ...] = (0.0,) * N_FORCE_FACTORS
    """relative errors [-] of the controllers' Cx, Cy, Cz and thrust (``RunParams``)"""
    ghat2_rel: float | None = None
    """relative error [-] of every control derivative of the controllers' model (None: as
    sampled)"""
    actuator_tau_s: float | None = None
    """every run's actuator time constant [s] (None: as sampled)"""
    delay_steps: int | None = None
    """the sensors' transport delay [RK4 steps] (None: [sensors]' own)"""

    def template(self, base: CampaignSpec) -> CampaignSpec:
        """``base`` (the league's campaign template) with this case's perturbations."""
        spec = base
        if self.ghat2_rel is not None:
            fixed = Distribution("fixed", value=self.ghat2_rel)
            others = tuple(
                (n, d) for n, d in spec.factors.overrides if n not in CONTROL_DERIVATIVES
            )
            factors = FactorSpec(
                spec.factors.default, others + tuple((n, fixed) for n in CONTROL_DERIVATIVES)
            )
            spec = replace(spec, factors=factors)
        if self.actuator_tau_s is not None:
            scalars = dict(spec.scalars)
            scalars["actuator_tau_s"] = Distribution("fixed", value=self.actuator_tau_s)
            spec = replace(spec, scalars=tuple(scalars.items()))
        if self.delay_steps is not None:
            assert spec.sensors is not None  # parse_cases refuses a delay without [sensors]
            spec = replace(spec, sensors=replace(spec.sensors, delay_steps=self.delay_steps))
        return spec

    def to_dict(self) -> dict:
        out: dict = {}
        if any(self.force_factors):
            out["force_model_rel"] = dict(zip(FORCE_ERRORS, self.force_factors, strict=True))
        for name in ("ghat2_rel", "actuator_tau_s", "delay_steps"):
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        return out


NOMINAL = Case()
"""the one case of a league without [robustness] tables"""


def parse_cases(tables: dict, actuators: bool, sensors: bool) -> tuple[Case, ...]:
    """The cases of a spec's [robustness] table (``actuators``, ``sensors``: whether the league
    has them, which a tau and a delay need)."""
    if not tables:
        return (NOMINAL,)
    cases = []
    for label, table in tables.items():
        where = f"robustness.{label}"
        if not label or any(ch.isspace() or ch in "/\\" for ch in label):
            fail(where, "a case label without spaces or slashes", show(label))
        t = check_table(where, table, CASE_KEYS)  # refuses a value that is not a table
        forces = check_table(f"{where}.force_model_rel", t["force_model_rel"], FORCE_KEYS)
        if t["actuator_tau_s"] is not None and not actuators:
            fail(f"{where}.actuator_tau_s", "a league with actuators (plant.actuators = true)",
                 "plant.actuators = false")  # fmt: skip
        if t["delay_steps"] is not None and not sensors:
            fail(f"{where}.delay_steps", "a league with a [sensors] table", "no [sensors]")
        cases.append(
            Case(
                label=label,
                force_factors=tuple(float(forces[n]) for n in FORCE_ERRORS),
                ghat2_rel=t["ghat2_rel"],
                actuator_tau_s=t["actuator_tau_s"],
                delay_steps=t["delay_steps"],
            )
        )
    return tuple(cases)


__all__ = ["CASE_KEYS", "FORCE_KEYS", "MAX_ACTUATOR_TAU_S", "NOMINAL", "Case", "parse_cases"]
