"""Campaign specs: a TOML file, validated into a frozen ``CampaignSpec``.

A spec names the scenario, the controllers to compare (every sample is flown by every
controller), the plant options, the number of runs, the seed, the uncertainty to sample and,
optionally, the sensors between plant and controllers (``[sensors]``), the air and failures
of the flights (``[wind]``, ``[turbulence]``, ``[gusts.NAME]``, ``[failures.NAME]``:
``flightctl.campaigns.environment_spec``) and the tracking bounds whose excess is a failure of
the run (``[failure]``).
Plain numbers carry their unit in their name (``dt_s``, ``alpha0_deg``, ``mass_rel``). Every
uncertain quantity is a distribution (``flightctl.campaigns.distributions``), such as
``{ distribution = "normal", std = 0.05 }``. ``example_spec()`` is a commented spec that runs as
it is (``flightctl campaign example``; the file ``flightctl/data/campaign_example.toml``).

Every key is declared once, with its constraint (``TOP_KEYS``, ``CAMPAIGN_KEYS``,
``SCENARIO_KEYS``, ``PLANT_KEYS``, ``UNCERTAINTY_KEYS``, ``FAILURE_KEYS``; the distributions'
keys in ``distributions``, the sensors' in ``sensor_spec.SENSOR_KEYS``), and validation
(``flightctl.validation``) raises one line in one form, naming the key as ``table.key``, before
anything is run or written::

    campaign.runs must be an int in [1, 10000000]; got -3.

Checks across keys use the same form: ``low <= high``, a distribution outside its quantity's
domain, a factor range that flips a control derivative's sign, actuator lag without actuators.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import casadi
import numpy
import scipy
import tomli_w

import flightctl.sim.compile as sim_compile
from flightctl.campaigns.distributions import (
    DISTRIBUTION,
    KINDS,
    Distribution,
    FactorSpec,
    distribution_in,
    parse_distribution,
    parse_factor_spec,
)
from flightctl.campaigns.environment_spec import (
    effective,
    parse_tables,
    structure_environment,
    table_value,
)
from flightctl.campaigns.sensor_spec import SensorSpec, parse_sensors
from flightctl.control import registry
from flightctl.control.guidance import EVERY_LOOP
from flightctl.io import load_spec_file, spec_from_text
from flightctl.metrics.failure import NO_BOUNDS, TrackingBounds
from flightctl.metrics.tracking import CHANNELS
from flightctl.model.actuators import Actuators
from flightctl.model.aero import AERO_MODELS, aero_model
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.environment import TABLE_KEYS, EnvironmentSpec, with_environment
from flightctl.sim.modes import ControlMode, SpeedMode
from flightctl.sim.plants import PlantKind
from flightctl.sim.scenario import library_scenarios, load_scenario, scenario
from flightctl.sim.simulate import user_code_digest
from flightctl.validation import (
    MISSING,
    AnyOf,
    Boolean,
    Interval,
    Key,
    ListOf,
    Options,
    String,
    Table,
    check,
    check_table,
    fail,
    show,
)

CONTROL_MODES = ControlMode.names()
SPEED_MODES = SpeedMode.names()
DEFAULT_CHUNK_RUNS = 50
MAX_RUNS = 10_000_000
MAX_CHUNK_RUNS = 1_000
"""samples per chunk at most: a chunk is flown in one batched call that holds every run's
trajectory in memory (a 20-s adaptive run about 4 MB, so 1,000 samples about 4 GB); larger
chunks gain nothing (the batch is already long) and exhaust the memory"""
MAX_GAIN = 1e6
"""largest |gain| a [gains] entry may give: the controllers' own intervals are open above,
but a gain of 1e300 only overflows the compiled run"""
MAX_SEED = 2**63 - 1
MAX_DT_S = 0.05

_POSITIVE = Interval(float, 0, None, closed="neither")

# ----------------------------------------------------------------------------- declared keys
CAMPAIGN_KEYS = {
    "name": Key(String(), "campaign"),
    "runs": Key(Interval(int, 1, MAX_RUNS)),
    "seed": Key(Interval(int, 0, MAX_SEED)),
    "controllers": Key(ListOf(Options(lambda: registry.tracking_names()))),
    "chunk_runs": Key(Interval(int, 1, MAX_CHUNK_RUNS), DEFAULT_CHUNK_RUNS),
}
"""[campaign]: the samples and who flies them"""

SCENARIO_KEYS = {
    "source": Key(
        AnyOf(Options(lambda: tuple(library_scenarios())), String(".toml", "a .toml file")),
        "paper",
    ),
    "duration_s": Key(_POSITIVE, None),
}
"""[scenario]: a library scenario (``flightctl scenarios``: "paper", "bank-to-bank", ...) or a
scenario file; an optional duration override [s]"""

PLANT_KEYS = {
    "plant": Key(Options(PlantKind.names()), "flat"),
    "aero": Key(Options(AERO_MODELS), "morelli"),
    "actuators": Key(Boolean(), False),
    "dt_s": Key(Interval(float, 0, MAX_DT_S, closed="right"), 0.005),
    "control_mode": Key(Options(CONTROL_MODES), "sampled"),
    "speed_mode": Key(Options(SPEED_MODES), "autothrottle"),
}
"""[plant]: the truth's equations and vehicle (flat, round-earth or nesc:
``flightctl.sim.plants``), aerodynamics, actuators, RK4 step and loop modes"""


class Scalar(NamedTuple):
    """A scalar uncertainty of the spec."""

    nominal: float
    """its value when the spec leaves it out"""
    domain: Interval
    """the values a distribution of it may produce"""
    meaning: str


def _domain(lo: float, hi: float, closed: str = "both") -> Interval:
    return Interval(float, lo, hi, closed=closed)


SCALARS: dict[str, Scalar] = {
    "mass_rel": Scalar(0.0, _domain(-0.5, 1.0), "truth mass = nominal * (1 + mass_rel)"),
    "inertia_rel": Scalar(
        0.0,
        _domain(-0.5, 1.0),
        "Ixx, Iyy, Izz, Ixz of the truth each * (1 + d), d drawn independently",
    ),
    "xcg_shift_cbar": Scalar(
        0.0, _domain(-0.1, 0.1), "truth c.g. = nominal xcg + shift [fraction of the mean chord]"
    ),
    "alpha0_deg": Scalar(0.0, _domain(-5.0, 5.0), "initial alpha offset from trim [deg]"),
    "beta0_deg": Scalar(0.0, _domain(-5.0, 5.0), "initial sideslip [deg]"),
    "phi0_deg": Scalar(0.0, _domain(-10.0, 10.0), "initial bank angle [deg]"),
    "p0_dps": Scalar(0.0, _domain(-20.0, 20.0), "initial roll rate [deg/s]"),
    "q0_dps": Scalar(0.0, _domain(-20.0, 20.0), "initial pitch rate [deg/s]"),
    "r0_dps": Scalar(0.0, _domain(-20.0, 20.0), "initial yaw rate [deg/s]"),
    "actuator_tau_s": Scalar(
        1.0 / 20.2,
        _domain(0.0, 0.5, "right"),
        "actuator time constant [s] (needs plant.actuators = true)",
    ),
    "elevator_loss_rel": Scalar(
        0.0, _domain(0.0, 1.0, "left"), "elevator effectiveness = 1 - loss"
    ),
    "aileron_loss_rel": Scalar(0.0, _domain(0.0, 1.0, "left"), "aileron effectiveness = 1 - loss"),
    "rudder_loss_rel": Scalar(0.0, _domain(0.0, 1.0, "left"), "rudder effectiveness = 1 - loss"),
    "alpha_step_scale": Scalar(
        1.0, _domain(0.0, 5.0), "alpha command = trim + scale * (scenario command - trim)"
    ),
    "phi_step_scale": Scalar(
        1.0, _domain(0.0, 5.0), "bank-angle command = scale * scenario command"
    ),
}
"""the scalar uncertainties: name -> (nominal value, domain, meaning)"""

UNCERTAINTY_KEYS = {
    "moment_factors": Key(Table(), {}),
    **{name: Key(DISTRIBUTION, None) for name in SCALARS},
}
"""[uncertainty]: a distribution per scalar given (the others stay nominal) and the moment
factors (``moment_factors``: a distribution for all 13, and per-coefficient sub-tables)"""

FAILURE_KEYS = {
    f"max_error_{c}_deg": Key(Interval(float, 0, 180, closed="right"), None) for c in CHANNELS
}
"""[failure]: the tracking bound of each channel [deg]: a run whose |tracking error| (the plant's
angle minus the filtered reference) exceeds it fails, a tracking failure, reported apart from
divergence and envelope violations (``flightctl.metrics.failure``); absent: no bound"""

TOP_KEYS = {
    "campaign": Key(Table()),
    "scenario": Key(Table(), {}),
    "plant": Key(Table(), {}),
    "uncertainty": Key(Table(), {}),
    "gains": Key(Table(), {}),
    "sensors": Key(Table(), None),
    **TABLE_KEYS,
    "failure": Key(Table(), {}),
}
"""the tables of a spec ([sensors]: ``flightctl.campaigns.sensor_spec``, absent: no sensors;
[wind], [turbulence], [gusts], [failures]: ``flightctl.campaigns.environment_spec``, absent:
the scenario's, if any)"""


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec (see the module docstring and ``example_spec()``)."""

    name: str
    runs: int
    seed: int
    controllers: tuple[str, ...]
    chunk_runs: int = DEFAULT_CHUNK_RUNS
    scenario_source: str = "paper"
    """a library scenario's name or the path of a scenario TOML file (absolute once loaded
    from a file)"""
    duration_s: float | None = None
    """override of the scenario's duration [s]"""
    aero: str = "morelli"
    plant: str = "flat"
    """the truth's equations of motion and vehicle (``flightctl.sim.plants.PlantKind``)"""
    actuators: bool = False
    dt_s: float = 0.005
    control_mode: str = "sampled"
    speed_mode: str = "autothrottle"
    factors: FactorSpec = field(default_factory=FactorSpec)
    scalars: tuple[tuple[str, Distribution], ...] = ()
    """(name, distribution) of the scalar uncertainties given in the spec (others nominal)"""
    gains: tuple[tuple[str, Distribution], ...] = ()
    """(gain name, distribution) of the [gains] table: fixed or sampled gains of every
    controller that has that gain (``ClosedLoopConfig.gain_names``); the others keep theirs"""
    sensors: SensorSpec | None = None
    """the [sensors] table: every controller flies on measured states; None: exact states"""
    environment: EnvironmentSpec = EnvironmentSpec()
    """the [wind], [turbulence], [gusts.NAME] and [failures.NAME] tables (numbers fixed or
    distributions); a table absent here is the scenario's"""
    tracking: TrackingBounds = NO_BOUNDS
    """the [failure] table: the tracking bound of each channel (none by default)"""

    def scalar(self, name: str) -> Distribution:
        given = dict(self.scalars)
        if name in given:
            return given[name]
        return Distribution("fixed", value=SCALARS[name].nominal)

    def with_runs(self, runs: int) -> CampaignSpec:
        """The spec with ``campaign.runs`` replaced (checked like the TOML key)."""
        return replace(self, runs=check("campaign.runs", runs, CAMPAIGN_KEYS["runs"].constraint))

    def to_dict(self) -> dict:
        """The spec as a plain dict (the TOML structure, defaults filled in)."""
        scen = {"source": self.scenario_source}
        if self.duration_s is not None:
            scen["duration_s"] = self.duration_s
        unc = {n: d.to_dict() for n, d in self.scalars}
        unc["moment_factors"] = self.factors.to_dict()
        gains = {n: d.to_dict() for n, d in self.gains}
        return {
            **({"gains": gains} if gains else {}),
            "campaign": {
                "name": self.name,
                "runs": self.runs,
                "seed": self.seed,
                "controllers": list(self.controllers),
                "chunk_runs": self.chunk_runs,
            },
            "scenario": scen,
            "plant": {
                "plant": self.plant,
                "aero": self.aero,
                "actuators": self.actuators,
                "dt_s": self.dt_s,
                "control_mode": self.control_mode,
                "speed_mode": self.speed_mode,
            },
            "uncertainty": unc,
            **({"sensors": self.sensors.to_dict()} if self.sensors is not None else {}),
            **self.environment.to_dict(table_value),
            **({"failure": self.tracking.to_dict()} if self.tracking.given() else {}),
        }

    def to_toml(self) -> str:
        """The spec as TOML text that ``from_text`` reads back to an equal spec."""
        return "# flightctl campaign spec (as run)\n\n" + tomli_w.dumps(self.to_dict())

    def build_info(self) -> dict:
        """What besides the spec determines the numbers: the flightctl source, the numerical
        libraries' versions and whether C is compiled (part of ``fingerprint``; recorded in
        campaign.json, so that a refused resume can say what changed)."""
        return build_info(configs_of(self))

    def fingerprint(self) -> str:
        """A hash of everything that determines the results: the spec, the scenario data, the
        flightctl source, the numerical libraries' versions and whether C is compiled."""
        doc = self.to_dict()
        doc["scenario"] = dict(doc["scenario"])
        doc["scenario"].pop("source")
        doc["scenario_data"] = asdict(scenario(self.scenario_source))
        doc["campaign"] = {k: v for k, v in doc["campaign"].items() if k != "name"}
        # The numbers also depend on the code and on how it was built: a resume after an
        # upgrade, or on a machine without a C compiler, must not mix old and new chunks.
        doc["build"] = self.build_info()
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def loop_config(spec: CampaignSpec, controller) -> ClosedLoopConfig:
    """The closed loop of ``controller`` (a registered name or a ``Controller``) with the
    spec's plant options (plant, aero, actuators, step, modes, sensors) and the structure of the
    wind, turbulence, gusts and failures it flies (the spec's, and its scenario's where the
    spec has none; their numbers are each sample's)."""
    cfg = ClosedLoopConfig(
        controller=controller,
        plant_aero=aero_model(spec.aero),
        plant=spec.plant,
        actuators=Actuators() if spec.actuators else None,
        dt_s=spec.dt_s,
        control_mode=spec.control_mode,
        speed_mode=spec.speed_mode,
        sensors=spec.sensors.structure() if spec.sensors is not None else None,
    )
    env = effective(spec.environment, scenario(spec.scenario_source).environment)
    if not env:
        return cfg
    return with_environment(cfg, structure_environment(env))


def configs_of(spec: CampaignSpec) -> dict[str, ClosedLoopConfig]:
    """controller -> ClosedLoopConfig for the spec's plant options."""
    return {c: loop_config(spec, c) for c in spec.controllers}


def build_info(configs: dict[str, ClosedLoopConfig]) -> dict:
    """``CampaignSpec.build_info`` of the closed loops ``configs`` (label -> config) fly: a
    controller of the user's (``user_code_digest``) adds the hash of its law under
    ``user_code``, since flightctl's source digest does not cover it."""
    info = {
        "flightctl_source": sim_compile.source_digest(),
        "casadi": casadi.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "compiled": sim_compile.c_compiler() is not None,
    }
    user = {k: d for k, cfg in configs.items() if (d := user_code_digest(cfg)) is not None}
    if user:
        info["user_code"] = dict(sorted(user.items()))
    return info


# ----------------------------------------------------------------------------- parsing
def from_dict(doc: dict, base_dir: Path | None = None) -> CampaignSpec:
    """Validate a parsed TOML document into a ``CampaignSpec``."""
    top = check_table("", doc, TOP_KEYS)
    camp = check_table("campaign", top["campaign"], CAMPAIGN_KEYS)
    scen = check_table("scenario", top["scenario"], SCENARIO_KEYS)
    plant = check_table("plant", top["plant"], PLANT_KEYS)
    if plant["plant"] == "nesc" and plant["aero"] not in ("morelli", "daveml"):
        fail(
            "plant.aero",
            'left out (or "daveml"): plant "nesc" flies the DAVE-ML F-16\'s aerodynamics',
            show(plant["aero"]),
        )
    unc = check_table("uncertainty", top["uncertainty"], UNCERTAINTY_KEYS)
    bounds = check_table("failure", top["failure"], FAILURE_KEYS)

    source = scen["source"]
    if source not in library_scenarios():
        path = Path(source)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if load_scenario(path).loop is not None:  # validates the file (one-line errors)
            fail(
                "scenario.source",
                "a scenario without [scenario.loop] (a campaign flies its own controllers)",
                show(source),
            )
        source = str(path.resolve())

    scalars = []
    for name, scalar in SCALARS.items():
        if unc[name] is not None:
            d = distribution_in(f"uncertainty.{name}", unc[name], scalar.domain)
            scalars.append((name, d))
    if not plant["actuators"] and unc["actuator_tau_s"] is not None:
        fail(
            "plant.actuators",
            "true when uncertainty.actuator_tau_s is sampled (the lag of the actuators)",
            "false",
        )
    gains = _parse_gains(top["gains"], camp["controllers"], plant["dt_s"])
    sensors = None
    if top["sensors"] is not None:
        sensors = parse_sensors(top["sensors"], plant["control_mode"], plant["dt_s"])
    environment = parse_tables(top)
    if environment.failures and plant["control_mode"] != "sampled":
        fail(
            "plant.control_mode",
            '"sampled" with a [failures] table (a failure\'s latched values exist at the sample '
            "instants only)",
            f'"{plant["control_mode"]}"',
        )
    slow = [t.name for t in environment.failures if t.get("kind") == "slow"]
    if slow and not plant["actuators"]:
        fail("plant.actuators", f"true: failures.{slow[0]} slows an actuator", "false")
    return CampaignSpec(
        gains=gains,
        sensors=sensors,
        environment=environment,
        tracking=TrackingBounds(**{f"{c}_deg": bounds[f"max_error_{c}_deg"] for c in CHANNELS}),
        name=camp["name"],
        runs=camp["runs"],
        seed=camp["seed"],
        controllers=camp["controllers"],
        chunk_runs=camp["chunk_runs"],
        scenario_source=source,
        duration_s=scen["duration_s"],
        aero=plant["aero"],
        plant=plant["plant"],
        actuators=plant["actuators"],
        dt_s=plant["dt_s"],
        control_mode=plant["control_mode"],
        speed_mode=plant["speed_mode"],
        factors=parse_factor_spec(unc["moment_factors"]),
        scalars=tuple(scalars),
    )


def loop_gain_names(controllers) -> dict[str, tuple[str, ...]]:
    """controller -> the gains of its closed loop (``ClosedLoopConfig.gain_names``), the outer
    loops' ``guidance_*`` included (a scenario with loops flies them; one without has none)."""
    return {c: _checking_loop(c).gain_names() for c in controllers}


def _checking_loop(controller, dt_s: float | None = None) -> ClosedLoopConfig:
    # With actuators: a loop's gains do not depend on them, and INDI refuses a loop without.
    return ClosedLoopConfig(
        controller=controller,
        actuators=Actuators(),
        guidance=EVERY_LOOP,
        **({} if dt_s is None else {"dt_s": dt_s}),
    )


def _parse_gains(table: dict, controllers, dt_s: float) -> tuple[tuple[str, Distribution], ...]:
    """[gains]: name = number (fixed) or a distribution table; every name a gain of at least
    one controller, every value the distribution can give admissible for each of them."""
    owners = loop_gain_names(controllers)
    known = sorted({g for names in owners.values() for g in names})
    out = []
    for name, value in table.items():
        where = f"gains.{name}"
        if name not in known:
            fail(where, f"a gain of {', '.join(controllers)} ({', '.join(known)})", "unknown")
        if isinstance(value, dict):
            d = parse_distribution(where, value, KINDS, MISSING)
        else:
            number = check(where, value, Interval(float, None, None))
            d = Distribution("fixed", value=number)
        lo, hi = d.support()
        if max(abs(lo), abs(hi)) > MAX_GAIN:
            fail(
                where,
                f"values of magnitude at most {MAX_GAIN:g}",
                f"one that can give {hi:g}" if abs(hi) >= abs(lo) else f"one that can give {lo:g}",
            )
        for c in controllers:
            if name not in owners[c]:
                continue
            for v in d.support():
                try:
                    _checking_loop(c, dt_s).with_gains({name: float(v)})
                except ValueError as exc:
                    fail(where, f"values admissible for {c}", f"{v:g} ({exc})")
        out.append((name, d))
    return tuple(out)


def from_text(text: str, source: str = "spec", base_dir: Path | None = None) -> CampaignSpec:
    """Parse and validate TOML text; errors start with ``source``."""
    return spec_from_text(text, source, base_dir, from_dict)


def load_spec(path: str | Path) -> CampaignSpec:
    """Read a spec file (a relative scenario path is taken relative to the spec's folder)."""
    return load_spec_file(path, "campaign spec", from_text)


def example_spec() -> str:
    """A commented spec that runs as it is (200 samples, backstepping and adaptive): the data
    file ``flightctl/data/campaign_example.toml``."""
    return (
        resources.files("flightctl.data")
        .joinpath("campaign_example.toml")
        .read_text(encoding="utf-8")
    )


__all__ = [
    "CAMPAIGN_KEYS",
    "FAILURE_KEYS",
    "PLANT_KEYS",
    "SCALARS",
    "SCENARIO_KEYS",
    "TOP_KEYS",
    "UNCERTAINTY_KEYS",
    "CampaignSpec",
    "build_info",
    "configs_of",
    "loop_config",
    "Distribution",
    "FactorSpec",
    "example_spec",
    "from_dict",
    "from_text",
    "load_spec",
]
