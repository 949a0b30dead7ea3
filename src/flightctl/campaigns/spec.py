"""Campaign specs: a TOML file, validated into a frozen ``CampaignSpec``.

A spec names the scenario, the controllers to compare (every sample is flown by every
controller), the plant options, the number of runs, the seed and the uncertainty to sample.
Plain numbers carry their unit in their name (``dt_s``, ``alpha0_deg``, ``mass_rel``). Every
uncertain quantity is a *distribution* inline table::

    { distribution = "fixed",   value = 0.0 }
    { distribution = "uniform", low = -0.1, high = 0.1 }
    { distribution = "normal",  mean = 0.0, std = 0.05, clip_sigma = 3.0 }   # truncated

and the 13 moment-coefficient factors also accept ``distribution = "table1"`` (Table 1
magnitudes, optionally scaled, with random or positive signs). ``example_spec()`` is a commented
spec that runs as it is (``flightctl campaign example``).

Validation raises ``ValueError`` with one line naming the key, before anything is run or written:
unknown keys, wrong types, a distribution outside its domain (negative standard deviation,
``low > high``, a factor range that flips a control derivative's sign, ...), actuator lag without
actuators.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from flightctl.io import parse_toml
from flightctl.uncertainty.modeling_error import (
    CONTROL_DERIVATIVES,
    MOMENT_COEFFICIENTS,
    check_factor,
)

CONTROLLERS = ("backstepping", "adaptive", "two-timescale")
AERO_CHOICES = ("morelli", "tables")
CONTROL_MODES = ("sampled", "continuous")
SPEED_MODES = ("autothrottle", "fixed_throttle", "frozen_v")
KINDS = ("fixed", "uniform", "normal")
FACTOR_KINDS = ("none", *KINDS, "table1")
SIGNS = ("random", "positive")
MAGNITUDES = ("exact", "uniform")

DEFAULT_CHUNK_RUNS = 50
MAX_RUNS = 10_000_000

# Scalar uncertainties: name -> (nominal value, domain (lo, hi, lo_open, hi_open), meaning).
SCALARS: dict[str, tuple[float, tuple[float, float, bool, bool], str]] = {
    "mass_rel": (0.0, (-0.5, 1.0, False, False), "truth mass = nominal * (1 + mass_rel)"),
    "inertia_rel": (
        0.0,
        (-0.5, 1.0, False, False),
        "Ixx, Iyy, Izz, Ixz of the truth each * (1 + d), d drawn independently",
    ),
    "xcg_shift_cbar": (
        0.0,
        (-0.1, 0.1, False, False),
        "truth c.g. = nominal xcg + shift [fraction of the mean chord]",
    ),
    "alpha0_deg": (0.0, (-5.0, 5.0, False, False), "initial alpha offset from trim [deg]"),
    "beta0_deg": (0.0, (-5.0, 5.0, False, False), "initial sideslip [deg]"),
    "phi0_deg": (0.0, (-10.0, 10.0, False, False), "initial bank angle [deg]"),
    "p0_dps": (0.0, (-20.0, 20.0, False, False), "initial roll rate [deg/s]"),
    "q0_dps": (0.0, (-20.0, 20.0, False, False), "initial pitch rate [deg/s]"),
    "r0_dps": (0.0, (-20.0, 20.0, False, False), "initial yaw rate [deg/s]"),
    "actuator_tau_s": (
        1.0 / 20.2,
        (0.0, 0.5, True, False),
        "actuator time constant [s] (needs plant.actuators = true)",
    ),
    "elevator_loss_rel": (0.0, (0.0, 1.0, False, True), "elevator effectiveness = 1 - loss"),
    "aileron_loss_rel": (0.0, (0.0, 1.0, False, True), "aileron effectiveness = 1 - loss"),
    "rudder_loss_rel": (0.0, (0.0, 1.0, False, True), "rudder effectiveness = 1 - loss"),
    "alpha_step_scale": (
        1.0,
        (0.0, 5.0, False, False),
        "alpha command = trim + scale * (scenario command - trim)",
    ),
    "phi_step_scale": (
        1.0,
        (0.0, 5.0, False, False),
        "bank-angle command = scale * scenario command",
    ),
}

_TOP = ("campaign", "scenario", "plant", "uncertainty")
_CAMPAIGN = ("name", "runs", "seed", "controllers", "chunk_runs")
_SCENARIO = ("source", "duration_s")
_PLANT = ("aero", "actuators", "dt_s", "control_mode", "speed_mode")
_FACTOR_KEYS = (
    "distribution",
    "value",
    "low",
    "high",
    "mean",
    "std",
    "clip_sigma",
    "scale",
    "signs",
    "magnitude",
)
_DIST_KEYS = {
    "fixed": ("value",),
    "uniform": ("low", "high"),
    "normal": ("mean", "std", "clip_sigma"),
    "none": (),
    "table1": ("scale", "signs", "magnitude"),
}
_REQUIRED = {
    "fixed": ("value",),
    "uniform": ("low", "high"),
    "normal": ("std",),
    "none": (),
    "table1": (),
}


def _keys(where: str, table, allowed, required=()) -> None:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    unknown = [k for k in table if k not in allowed]
    if unknown:
        raise ValueError(
            f"unknown key(s) {', '.join(map(repr, unknown))} in {where}; "
            f"accepted: {', '.join(allowed)}"
        )
    missing = [k for k in required if k not in table]
    if missing:
        raise ValueError(f"missing key(s) {', '.join(map(repr, missing))} in {where}")


def _num(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {value!r}")
    return float(value)


def _int(where: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where} must be an integer in {lo}..{hi}, got {value!r}")
    return int(value)


def _choice(where: str, value, choices) -> str:
    if value not in choices:
        raise ValueError(f"{where} = {value!r}: use one of {', '.join(choices)}")
    return value


@dataclass(frozen=True)
class Distribution:
    """One scalar distribution (the ``table1`` kind only for moment factors)."""

    kind: str
    """"fixed", "uniform", "normal" (truncated at ``clip_sigma``), "table1" or "none" """
    value: float = 0.0
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0
    clip_sigma: float = 3.0
    scale: float = 1.0
    """table1: magnitude = scale * Table-1 percent / 100"""
    signs: str = "random"
    """table1: "random" (+-1 with equal odds where the negative factor is admissible) or
    "positive" """
    magnitude: str = "exact"
    """table1: "exact" (the scaled Table-1 magnitude) or "uniform" (U(0, 1) times it)"""

    def support(self, table1_mag: float = 0.0, negative: bool = False) -> tuple[float, float]:
        """[lo, hi] of the values this distribution can produce."""
        if self.kind == "none":
            return 0.0, 0.0
        if self.kind == "fixed":
            return self.value, self.value
        if self.kind == "uniform":
            return self.low, self.high
        if self.kind == "normal":
            half = self.clip_sigma * self.std
            return self.mean - half, self.mean + half
        lo = 0.0 if self.magnitude == "uniform" else table1_mag
        return (-table1_mag if negative else lo), table1_mag

    def to_dict(self) -> dict:
        out = {"distribution": self.kind}
        for k in _DIST_KEYS[self.kind]:
            out[k] = getattr(self, k)
        return out

    def varies(self) -> bool:
        if self.kind in ("none", "fixed"):
            return False
        if self.kind == "uniform":
            return self.high > self.low
        if self.kind == "normal":
            return self.std > 0
        return True


def _distribution(where: str, table, kinds) -> Distribution:
    _keys(
        where,
        table,
        _FACTOR_KEYS
        if "table1" in kinds
        else ("distribution", "value", "low", "high", "mean", "std", "clip_sigma"),
        ("distribution",),
    )
    kind = _choice(f"{where}.distribution", table["distribution"], kinds)
    allowed = ("distribution", *_DIST_KEYS[kind])
    _keys(where, table, allowed, ("distribution", *_REQUIRED[kind]))
    vals: dict = {}
    for k in _DIST_KEYS[kind]:
        if k not in table:
            continue
        if k == "signs":
            vals[k] = _choice(f"{where}.signs", table[k], SIGNS)
        elif k == "magnitude":
            vals[k] = _choice(f"{where}.magnitude", table[k], MAGNITUDES)
        else:
            vals[k] = _num(f"{where}.{k}", table[k])
    d = Distribution(kind=kind, **vals)
    if kind == "uniform" and d.low > d.high:
        raise ValueError(
            f"{where}: low = {d.low} > high = {d.high}; a uniform range needs low <= high"
        )
    if kind == "normal":
        if d.std < 0:
            raise ValueError(
                f"{where}: std = {d.std} is negative; a standard deviation must be >= 0"
            )
        if not d.clip_sigma > 0:
            raise ValueError(
                f"{where}: clip_sigma = {d.clip_sigma} must be > 0 (the normal "
                "is truncated at mean +- clip_sigma * std)"
            )
    if kind == "table1" and not d.scale > 0:
        raise ValueError(f"{where}: scale = {d.scale} must be > 0")
    return d


def _check_domain(where: str, d: Distribution, domain) -> None:
    lo, hi = d.support()
    dlo, dhi, lo_open, hi_open = domain
    bad_lo = lo <= dlo if lo_open else lo < dlo
    bad_hi = hi >= dhi if hi_open else hi > dhi
    if bad_lo or bad_hi:
        rng = f"{'(' if lo_open else '['}{dlo:g}, {dhi:g}{')' if hi_open else ']'}"
        raise ValueError(
            f"{where}: the distribution can give {lo:g}..{hi:g}, outside the domain {rng}"
        )


@dataclass(frozen=True)
class FactorSpec:
    """How the 13 moment-coefficient factors e_j (relative, Table 1 order) are drawn."""

    default: Distribution = field(default_factory=lambda: Distribution("none"))
    overrides: tuple[tuple[str, Distribution], ...] = ()
    """(coefficient, distribution) pairs replacing ``default`` for that coefficient"""

    def of(self, name: str) -> Distribution:
        return dict(self.overrides).get(name, self.default)

    def table1_magnitude(self, name: str) -> float:
        """|e_j| of the table1 kind for ``name`` (0 for other kinds)."""
        d = self.of(name)
        if d.kind != "table1":
            return 0.0
        from flightctl.data import load

        return d.scale * float(load("lee_kim_2001_table1")["average_error_percent"][name]) / 100

    def random_sign(self, name: str) -> bool:
        """True when a table1 factor gets a random sign (its negative value is admissible)."""
        d = self.of(name)
        if d.kind != "table1" or d.signs != "random":
            return False
        try:
            check_factor(name, -self.table1_magnitude(name))
        except ValueError:
            return False
        return True

    def to_dict(self) -> dict:
        out = self.default.to_dict()
        for n, d in self.overrides:
            out[n] = d.to_dict()
        return out


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring and ``example_spec()``)."""

    name: str
    runs: int
    seed: int
    controllers: tuple[str, ...]
    chunk_runs: int = DEFAULT_CHUNK_RUNS
    scenario_source: str = "paper"
    """"paper" or the path of a scenario TOML file (absolute once loaded from a file)"""
    duration_s: float | None = None
    """override of the scenario's duration [s]"""
    aero: str = "morelli"
    actuators: bool = False
    dt_s: float = 0.005
    control_mode: str = "sampled"
    speed_mode: str = "autothrottle"
    factors: FactorSpec = field(default_factory=FactorSpec)
    scalars: tuple[tuple[str, Distribution], ...] = ()
    """(name, distribution) of the scalar uncertainties given in the spec (others nominal)"""

    def scalar(self, name: str) -> Distribution:
        given = dict(self.scalars)
        if name in given:
            return given[name]
        return Distribution("fixed", value=SCALARS[name][0])

    def with_runs(self, runs: int) -> CampaignSpec:
        from dataclasses import replace

        _int("--runs", runs, 1, MAX_RUNS)
        return replace(self, runs=int(runs))

    def to_dict(self) -> dict:
        """The spec as a plain dict (the TOML structure, defaults filled in)."""
        scen = {"source": self.scenario_source}
        if self.duration_s is not None:
            scen["duration_s"] = self.duration_s
        unc = {n: d.to_dict() for n, d in self.scalars}
        unc["moment_factors"] = self.factors.to_dict()
        return {
            "campaign": {
                "name": self.name,
                "runs": self.runs,
                "seed": self.seed,
                "controllers": list(self.controllers),
                "chunk_runs": self.chunk_runs,
            },
            "scenario": scen,
            "plant": {
                "aero": self.aero,
                "actuators": self.actuators,
                "dt_s": self.dt_s,
                "control_mode": self.control_mode,
                "speed_mode": self.speed_mode,
            },
            "uncertainty": unc,
        }

    def to_toml(self) -> str:
        """The spec as TOML text that ``from_text`` reads back to an equal spec."""
        return _dump_toml(self.to_dict())

    def fingerprint(self) -> str:
        """A hash of everything that determines the results: the spec, the scenario data, the
        flightctl source, the numerical libraries' versions and whether C is compiled."""
        from dataclasses import asdict

        from flightctl.sim.scenario import scenario

        doc = self.to_dict()
        doc["scenario"] = dict(doc["scenario"])
        doc["scenario"].pop("source")
        doc["scenario_data"] = asdict(scenario(self.scenario_source))
        doc["campaign"] = {k: v for k, v in doc["campaign"].items() if k != "name"}
        # The numbers also depend on the code and on how it was built: a resume after an
        # upgrade, or on a machine without a C compiler, must not mix old and new chunks.
        import casadi
        import numpy
        import scipy

        from flightctl.sim.compile import c_compiler, source_digest

        doc["build"] = {
            "flightctl_source": source_digest(),
            "casadi": casadi.__version__,
            "numpy": numpy.__version__,
            "scipy": scipy.__version__,
            "compiled": c_compiler() is not None,
        }
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def from_dict(doc: dict, base_dir: Path | None = None) -> CampaignSpec:
    """Validate a parsed TOML document into a ``CampaignSpec``."""
    _keys("the spec", doc, _TOP, ("campaign",))
    camp = doc["campaign"]
    _keys("[campaign]", camp, _CAMPAIGN, ("runs", "seed", "controllers"))
    name = camp.get("name", "campaign")
    if not isinstance(name, str) or not name:
        raise ValueError(f"campaign.name must be a non-empty string, got {name!r}")
    runs = _int("campaign.runs", camp["runs"], 1, MAX_RUNS)
    seed = _int("campaign.seed", camp["seed"], 0, 2**63 - 1)
    chunk = _int("campaign.chunk_runs", camp.get("chunk_runs", DEFAULT_CHUNK_RUNS), 1, 100_000)
    ctrls = camp["controllers"]
    if not isinstance(ctrls, list) or not ctrls:
        raise ValueError(
            'campaign.controllers must be a non-empty list, e.g. ["backstepping", "adaptive"]'
        )
    for c in ctrls:
        _choice("campaign.controllers entry", c, CONTROLLERS)
    if len(set(ctrls)) != len(ctrls):
        raise ValueError(f"campaign.controllers lists a controller twice: {ctrls}")

    scen = doc.get("scenario", {})
    _keys("[scenario]", scen, _SCENARIO)
    source = scen.get("source", "paper")
    if not isinstance(source, str) or not source:
        raise ValueError(f'scenario.source must be "paper" or a .toml path, got {source!r}')
    if source != "paper":
        if not source.endswith(".toml"):
            raise ValueError(f'scenario.source = {source!r}: use "paper" or a .toml file')
        p = Path(source)
        if not p.is_absolute() and base_dir is not None:
            p = base_dir / p
        from flightctl.sim.scenario import load_scenario

        load_scenario(p)  # validates (one-line ValueError)
        source = str(p.resolve())
    duration = scen.get("duration_s")
    if duration is not None:
        duration = _num("scenario.duration_s", duration)
        if not duration > 0:
            raise ValueError(f"scenario.duration_s = {duration} must be > 0")

    plant = doc.get("plant", {})
    _keys("[plant]", plant, _PLANT)
    aero = _choice("plant.aero", plant.get("aero", "morelli"), AERO_CHOICES)
    act = plant.get("actuators", False)
    if not isinstance(act, bool):
        raise ValueError(f"plant.actuators must be true or false, got {act!r}")
    dt = _num("plant.dt_s", plant.get("dt_s", 0.005))
    if not 0 < dt <= 0.05:
        raise ValueError(f"plant.dt_s = {dt} must be in (0, 0.05] s")
    cmode = _choice("plant.control_mode", plant.get("control_mode", "sampled"), CONTROL_MODES)
    smode = _choice("plant.speed_mode", plant.get("speed_mode", "autothrottle"), SPEED_MODES)

    unc = doc.get("uncertainty", {})
    _keys("[uncertainty]", unc, ("moment_factors", *SCALARS))
    factors = _factor_spec(unc.get("moment_factors", {"distribution": "none"}))
    scalars = []
    for n in SCALARS:
        if n in unc:
            where = f"uncertainty.{n}"
            d = _distribution(where, unc[n], KINDS)
            _check_domain(where, d, SCALARS[n][1])
            scalars.append((n, d))
    if not act and "actuator_tau_s" in unc:
        raise ValueError(
            "uncertainty.actuator_tau_s samples the actuator lag, which needs "
            "actuators in the plant: set plant.actuators = true"
        )
    return CampaignSpec(
        name=name,
        runs=runs,
        seed=seed,
        controllers=tuple(ctrls),
        chunk_runs=chunk,
        scenario_source=source,
        duration_s=duration,
        aero=aero,
        actuators=act,
        dt_s=dt,
        control_mode=cmode,
        speed_mode=smode,
        factors=factors,
        scalars=tuple(scalars),
    )


def _factor_spec(table) -> FactorSpec:
    where = "uncertainty.moment_factors"
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    per = {k: v for k, v in table.items() if k in MOMENT_COEFFICIENTS}
    rest = {k: v for k, v in table.items() if k not in MOMENT_COEFFICIENTS}
    if "distribution" not in rest:
        rest = {"distribution": "none", **rest}
    unknown = [k for k in rest if k not in _FACTOR_KEYS]
    if unknown:
        raise ValueError(
            f"unknown key(s) {', '.join(map(repr, unknown))} in [{where}]; "
            f"accepted: {', '.join(_FACTOR_KEYS)} and the coefficient names "
            f"{', '.join(MOMENT_COEFFICIENTS)}"
        )
    default = _distribution(f"[{where}]", rest, FACTOR_KINDS)
    overrides = tuple(
        (n, _distribution(f"{where}.{n}", per[n], FACTOR_KINDS))
        for n in MOMENT_COEFFICIENTS
        if n in per
    )
    spec = FactorSpec(default, overrides)
    for n in MOMENT_COEFFICIENTS:
        d = spec.of(n)
        lo, hi = d.support(spec.table1_magnitude(n), spec.random_sign(n))
        for v in (lo, hi):
            try:
                check_factor(n, v)
            except ValueError as exc:
                what = (
                    "a factor range that flips a control derivative's sign or violates "
                    f"e > -0.5 for {n}"
                    if n in CONTROL_DERIVATIVES
                    else f"a factor range that zeroes or flips {n}"
                )
                raise ValueError(
                    f"{where}: {what} (the distribution can give {v:g}): {exc}"
                ) from None
    return spec


def from_text(text: str, source: str = "spec", base_dir: Path | None = None) -> CampaignSpec:
    """Parse and validate TOML text; errors start with ``source``."""
    doc = parse_toml(text, source)
    try:
        return from_dict(doc, base_dir)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None


def load_spec(path: str | Path) -> CampaignSpec:
    """Read a spec file (a relative scenario path is taken relative to the spec's folder)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"cannot read campaign spec {path}: {exc.strerror}") from None
    return from_text(text, str(path), path.resolve().parent)


# ----------------------------------------------------------------------------- TOML writing
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _dump_toml(doc: dict) -> str:
    lines = ["# flightctl campaign spec (as run)"]
    for top in _TOP:
        table = copy.deepcopy(doc.get(top, {}))
        if top == "uncertainty":
            mf = table.pop("moment_factors", None)
            lines.append("\n[uncertainty]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
            if mf is not None:
                lines.append("\n[uncertainty.moment_factors]")
                lines += [f"{k} = {_toml_value(v)}" for k, v in mf.items()]
            continue
        lines.append(f"\n[{top}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- example
_EXAMPLE = """\
# flightctl campaign spec: Monte Carlo robustness of the paper's controllers.
# Run it with:  flightctl campaign run campaign.toml --out results/
# Plain numbers carry their unit in the name (_s, _deg, _dps, _rel = relative, 0.1 = 10 %).

[campaign]
name = "example"
runs = 200                 # samples; each sample is flown by every controller below
seed = 2001                # the samples follow from the seed alone (any chunking or backend)
controllers = ["backstepping", "adaptive"]    # also: "two-timescale"
chunk_runs = 25            # samples per chunk: the unit of work, of saving and of --resume

[scenario]
source = "paper"           # the paper's Sec. V commands, or a scenario .toml file
# duration_s = 20.0        # override the scenario's duration [s]

[plant]
aero = "morelli"           # truth aerodynamics: "morelli" (polynomials) or "tables" (S&L)
actuators = false          # first-order surface actuators (needed to sample actuator_tau_s)
dt_s = 0.005               # RK4 step [s]
control_mode = "sampled"   # "sampled" (zero-order hold) or "continuous"
speed_mode = "autothrottle"

# Uncertainty. Each entry is a distribution:
#   { distribution = "fixed", value = v }
#   { distribution = "uniform", low = a, high = b }
#   { distribution = "normal", mean = m, std = s, clip_sigma = 3.0 }   (truncated at +-3 std)
# Entries left out stay nominal.
[uncertainty]
mass_rel = { distribution = "normal", mean = 0.0, std = 0.02 }      # truth mass * (1 + d)
inertia_rel = { distribution = "uniform", low = -0.05, high = 0.05 } # each of Ixx..Ixz * (1 + d)
xcg_shift_cbar = { distribution = "uniform", low = -0.02, high = 0.02 }  # c.g. shift [cbar]
alpha0_deg = { distribution = "normal", std = 0.3 }    # initial-condition dispersion
beta0_deg = { distribution = "normal", std = 0.3 }
phi0_deg = { distribution = "normal", std = 1.0 }
p0_dps = { distribution = "normal", std = 1.0 }
q0_dps = { distribution = "normal", std = 0.5 }
r0_dps = { distribution = "normal", std = 0.5 }
elevator_loss_rel = { distribution = "uniform", low = 0.0, high = 0.2 }  # effectiveness 1 - loss
aileron_loss_rel = { distribution = "uniform", low = 0.0, high = 0.2 }
rudder_loss_rel = { distribution = "uniform", low = 0.0, high = 0.2 }
alpha_step_scale = { distribution = "uniform", low = 0.8, high = 1.1 }  # command amplitudes
phi_step_scale = { distribution = "uniform", low = 0.8, high = 1.2 }
# actuator_tau_s = { distribution = "uniform", low = 0.04, high = 0.08 }  # needs actuators

# The controller's moment model: Chat_j = (1 + e_j) C_j for the 13 coefficients of Table 1.
# distribution = "table1": |e_j| = scale * Table-1 percent / 100; signs = "random" draws +-1
# with equal odds wherever -|e_j| is admissible (e > -1; e > -0.5 for the control derivatives
# Clda, Cldr, Cmde, Cnda, Cndr) and keeps +1 elsewhere; magnitude = "uniform" draws
# |e_j| ~ U(0, 1) * that magnitude. Or a uniform/normal/fixed distribution of e for all 13,
# and per-coefficient overrides as sub-tables named after the coefficient.
[uncertainty.moment_factors]
distribution = "table1"
scale = 0.5
signs = "random"
magnitude = "uniform"

# [uncertainty.moment_factors.Cmde]
# distribution = "uniform"
# low = -0.3                # a range reaching -0.5 or below would be rejected
# high = 0.3
"""


def example_spec() -> str:
    """A commented spec that runs as it is (200 samples, backstepping and adaptive)."""
    return _EXAMPLE


__all__ = [
    "CampaignSpec",
    "Distribution",
    "FactorSpec",
    "SCALARS",
    "example_spec",
    "from_dict",
    "from_text",
    "load_spec",
]
