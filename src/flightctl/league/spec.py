"""League specs: a TOML file, validated into a frozen ``LeagueSpec``.

A league flies every controller of the spec through every scenario at every point of a
flight-condition grid, under sampled uncertainty, and ranks them per cell (scenario x
condition, and x failure case when the spec has a ``failures`` axis). The tables of a spec::

    [league]        name, samples (per cell; each flown by every controller), seed, chunk_runs,
                    controllers (registry names, or labels defined in [controller.LABEL]),
                    scenarios (library names, see ``flightctl scenarios``, or .toml files),
                    duration_s (optional: every scenario cut or stretched to it),
                    alpha_relative_to_trim (scenarios whose numeric alpha commands are
                    re-based at each condition's trim), max_failure_rate, failures (the
                    failure cases every scenario is flown with: "nominal", no failure, and
                    names of ``failure_cases.toml`` or of [failure_cases.NAME] tables)
    [conditions]    speed_fps, altitude_ft, xcg: lists; the grid is every combination
    [plant]         as a campaign's (aero, actuators, dt_s, control_mode, speed_mode), except
                    that actuators default to true (INDI needs them)
    [uncertainty]   as a campaign's: the distributions of model error, truth and actuators
    [gains]         as a campaign's: fixed or sampled gains of every controller that has them
    [sensors]       as a campaign's: delay, filter, noise and bias of the measurements every
                    controller reads (absent: exact states); the same in every cell, and a
                    sample's noise and levels the same in every cell and for every controller
    [wind], [turbulence], [gusts.NAME], [failures.NAME]
                    as a campaign's: the air and the failures of every cell (a scenario's own
                    tables fly where the spec has none)
    [failure_cases.NAME.FAILURE]
                    a failure case of league.failures: a [failures] table of its own (the
                    shipped cases: elevator-50, elevator-25, aileron-stuck, rudder-lost)
    [controller.LABEL]  type (a registered controller; default LABEL), options (structural;
                    a file's relative to the spec, ``Controller.file_options``), gains_file
                    (a ``flightctl tune`` gains.toml, relative to the spec), gains
                    (numbers; over the file's): one entry of ``league.controllers``
    [report]        metric and statistic of the heat map and the ranking
    [robustness.LABEL]  one case of the robustness axis (``flightctl.league.cases``): a fixed
                    force-model error, ghat2 error, actuator time constant or sensor delay;
                    every scenario is flown at every condition in every case

The failure cases are an axis of the grid added on the campaign spec's own [failures] table:
a cell's campaign spec is the template with the case's failures (the shipped cases are
``flightctl/league/failure_cases.toml``). The [plant], [uncertainty], [gains], [sensors] and
environment tables are validated by the campaign spec's own code
(``flightctl.campaigns.spec.from_dict``), with the same keys and messages. Every key is declared
once (``LEAGUE_KEYS``, ``CONDITION_KEYS``, ``CONTROLLER_KEYS``, ``REPORT_KEYS``) and a
bad value is one line in the form of ``flightctl.validation``, before anything is run or
written::

    league.samples must be an int in [1, 10000000]; got 0.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, replace
from importlib import resources
from pathlib import Path

import tomli_w

from flightctl.campaigns import spec as campaign_spec
from flightctl.campaigns.columns import DEFLECTION_METRICS, ERROR_METRICS, RMS_METRICS
from flightctl.campaigns.environment_spec import parse_tables, table_value
from flightctl.campaigns.grid import NO_FAILURE, Entry, Experiment
from flightctl.campaigns.plan import Condition
from flightctl.campaigns.spec import CampaignSpec
from flightctl.control import registry
from flightctl.control.base import Controller
from flightctl.control.gain_file import read_gains
from flightctl.control.guidance import EVERY_LOOP
from flightctl.io import load_spec_file, parse_toml, sha256_file, spec_from_text
from flightctl.league.cases import NOMINAL, Case, parse_cases
from flightctl.metrics.tracking import CHANNELS
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.environment import TABLE_KEYS, EnvironmentSpec, TableSpec
from flightctl.sim.scenario import MAX_SPEED_FPS, Scenario, library_scenarios, load_scenario
from flightctl.sim.scenario import scenario as load_named_scenario
from flightctl.validation import (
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

DEFAULT_CHUNK_RUNS = 25
DEFAULT_POINTS = tuple(float(2.0 ** (k / 2)) for k in range(-2, 3))
"""the front points of a league: the aggressiveness s = 0.5, 0.707, 1, 1.414, 2 of every
entry's bandwidth family, equally spaced in log s (so that the s-grid of an entry entered at
s = 2 of another's family shares three points with it)"""
MAX_POINT = 10.0
"""the largest aggressiveness a front point may have (gains ten times their own)"""
DEFAULT_TUNE_SAMPLES = 8
"""training samples per cell of a tuned league"""
DEFAULT_TUNE_ITER = 10
"""SLSQP iterations per front point and entry of a tuned league"""
MAX_TUNE_SAMPLES = 1000
MAX_TUNE_ITER = 1000
MAX_ALTITUDE_FT = 100_000.0
"""highest condition altitude [ft] (the US-1976 model ends at 104,987 ft)"""
STATISTICS = ("median", "mean", "p95")
"""how a cell's runs are summarised into one number (p95: the 95th percentile)"""

REPORT_METRICS = (
    "rms_norm_error_deg",
    "max_norm_error_deg",
    *ERROR_METRICS,
    *RMS_METRICS,
    *DEFLECTION_METRICS,
    "rms_surface_rate_dps",
    *(f"overshoot_{c}_pct" for c in CHANNELS),
    *(f"settling_{c}_s" for c in CHANNELS),
    "time_at_limit_s",
    "time_at_rate_limit_s",
    "time_at_position_limit_s",
)
"""per-run metrics a league can rank by (lower is better for each)"""

_POSITIVE = Interval(float, 0, None, closed="neither")
_NAMES = String(what="a name")

LEAGUE_KEYS = {
    "name": Key(String(), "league"),
    "samples": Key(Interval(int, 1, campaign_spec.MAX_RUNS)),
    "seed": Key(Interval(int, 0, campaign_spec.MAX_SEED)),
    "chunk_runs": Key(Interval(int, 1, campaign_spec.MAX_CHUNK_RUNS), DEFAULT_CHUNK_RUNS),
    "controllers": Key(ListOf(_NAMES)),
    "scenarios": Key(ListOf(_NAMES)),
    "duration_s": Key(_POSITIVE, None),
    "alpha_relative_to_trim": Key(ListOf(_NAMES, min_len=0), []),
    "failures": Key(ListOf(_NAMES), [NO_FAILURE]),
    "max_failure_rate": Key(Interval(float, 0.0, 1.0, closed="left"), 0.05),
    "points": Key(
        ListOf(Interval(float, 0, MAX_POINT, closed="right"), unique=True), list(DEFAULT_POINTS)
    ),
    "tune": Key(Boolean(), False),
    "tune_samples": Key(Interval(int, 1, MAX_TUNE_SAMPLES), None),
    "tune_max_iter": Key(Interval(int, 1, MAX_TUNE_ITER), None),
}
"""[league]: who flies what, how many samples per cell, at which front points (the
aggressiveness s of every entry's bandwidth family), when a controller fails (the failure
share whose Clopper-Pearson interval lies above ``max_failure_rate``), and whether the front
points are tuned (``tune``: ``flightctl.tuning.fronts``, on ``tune_samples`` training samples
per cell with ``tune_max_iter`` SLSQP iterations per point and entry)"""

CONDITION_KEYS = {
    "speed_fps": Key(
        ListOf(Interval(float, 0, MAX_SPEED_FPS, closed="right")), [350.0, 500.0, 800.0]
    ),
    "altitude_ft": Key(ListOf(Interval(float, 0, MAX_ALTITUDE_FT)), [5000.0, 25000.0]),
    "xcg": Key(ListOf(Interval(float, 0, 1, closed="neither")), [0.35]),
}
"""[conditions]: the grid (every combination) of trim airspeed [ft/s], altitude [ft] and the
truth's c.g. [fraction of the mean chord]"""

CONTROLLER_KEYS = {
    "type": Key(Options(lambda: registry.tracking_names()), None),
    "options": Key(Table(), {}),
    "gains_file": Key(String(".toml", "a .toml gain file"), None),
    "gains": Key(Table(), {}),
    "tune_max_iter": Key(Interval(int, 1, MAX_TUNE_ITER), None),
}
"""[controller.LABEL]: a league entry's controller, structural options and gains, and its own
SLSQP iterations per front point in a tuned league (over ``league.tune_max_iter``)"""

REPORT_KEYS = {
    "metric": Key(Options(REPORT_METRICS), "rms_norm_error_deg"),
    "statistic": Key(Options(STATISTICS[:2]), "median"),
    "reference": Key(_NAMES, None),
    "effort_levels": Key(Interval(int, 0, 9), 3),
    "bootstrap": Key(Interval(int, 200, 100_000), 2000),
    "confidence": Key(Interval(float, 0.5, 1.0, closed="neither"), 0.95),
}
"""[report]: the metric and statistic (median or mean over a cell's samples) of the fronts and
the verdicts, the reference entry whose effort at its own gains is every cell's first level of
comparison (default: the first entry), the number of common effort levels besides it, the
bootstrap replicates and the confidence of the intervals. None of them changes a flown number:
a finished league is re-judged with other values by resuming it."""

TOP_KEYS = {
    "league": Key(Table()),
    "conditions": Key(Table(), {}),
    "plant": Key(Table(), {}),
    "uncertainty": Key(Table(), {}),
    "gains": Key(Table(), {}),
    "sensors": Key(Table(), None),
    **TABLE_KEYS,
    "failure_cases": Key(Table("a table of named failure cases ([failure_cases.NAME])"), {}),
    "failure": Key(Table(), {}),
    "controller": Key(Table(), {}),
    "report": Key(Table(), {}),
    "robustness": Key(Table(), {}),
}
"""the tables of a league spec"""


@dataclass(frozen=True)
class LeagueSpec:
    """A validated league spec (see the module docstring and ``example_spec()``)."""

    name: str
    samples: int
    seed: int
    entries: tuple[Entry, ...]
    scenarios: tuple[str, ...]
    """library names or absolute paths of scenario files"""
    template: CampaignSpec
    """the campaign spec every cell shares: seed, samples (as runs), chunk_runs, plant,
    uncertainty, [gains] and [sensors] (its controllers: the entries' registered types)"""
    speeds_fps: tuple[float, ...] = (350.0, 500.0, 800.0)
    altitudes_ft: tuple[float, ...] = (5000.0, 25000.0)
    xcgs: tuple[float, ...] = (0.35,)
    chunk_runs: int = DEFAULT_CHUNK_RUNS
    duration_s: float | None = None
    alpha_relative_to_trim: tuple[str, ...] = ()
    max_failure_rate: float = 0.05
    """a controller fails at a front point when its failure share's interval lies above this"""
    report_metric: str = "rms_norm_error_deg"
    report_statistic: str = "median"
    points: tuple[float, ...] = DEFAULT_POINTS
    """the aggressiveness s at which every entry flies every sample"""
    reference: str = ""
    """the entry whose effort at its own gains is each cell's first comparison level"""
    effort_levels: int = 3
    """common effort levels compared besides the reference's"""
    bootstrap: int = 2000
    """bootstrap replicates of every interval"""
    confidence: float = 0.95
    """confidence of every interval, and 1 - the family-wise error rate of the verdicts"""
    cases: tuple[Case, ...] = (NOMINAL,)
    """the robustness axis ([robustness.LABEL] tables, in file order; one nominal case
    without)"""
    failures: tuple[str, ...] = (NO_FAILURE,)
    """the failure cases of the grid (``NO_FAILURE``: none)"""
    failure_cases: tuple[tuple[str, tuple[TableSpec, ...]], ...] = ()
    """name -> the [failures] tables of every case of ``failures`` but the nominal one"""
    tune: bool = False
    """every entry's front points are tuned at the family's effort (``flightctl.tuning.fronts``)"""
    tune_samples: int = DEFAULT_TUNE_SAMPLES
    """training samples per cell of a tuned league (disjoint from the evaluation samples)"""
    tune_max_iter: int = DEFAULT_TUNE_ITER
    """SLSQP iterations per front point and entry of a tuned league"""

    @property
    def controllers(self) -> tuple[str, ...]:
        """the entries' labels, in order"""
        return tuple(e.label for e in self.entries)

    def conditions(self) -> tuple[Condition, ...]:
        """The grid: altitude-major, then speed, then c.g., then robustness case."""
        return tuple(
            Condition(v, h, cg, case.label)
            for h in self.altitudes_ft
            for v in self.speeds_fps
            for cg in self.xcgs
            for case in self.cases
        )

    def case(self, label: str) -> Case:
        """The robustness case named ``label`` ("" : the nominal case of a league without)."""
        return next(c for c in self.cases if c.label == label)

    def scenario(self, source: str) -> Scenario:
        """The scenario of ``scenarios`` entry ``source``."""
        return load_named_scenario(source)

    def scenario_name(self, source: str) -> str:
        """The name a scenario entry is reported under (its ``name``)."""
        return self.scenario(source).name

    def case_template(self, failure: str) -> CampaignSpec:
        """The campaign spec of the cells of failure case ``failure``: the template with the
        case's failures (the nominal case: the template's own)."""
        if failure == NO_FAILURE:
            return self.template
        env = replace(self.template.environment, failures=dict(self.failure_cases)[failure])
        return replace(self.template, environment=env)

    def configs(
        self, case: Case = NOMINAL, template: CampaignSpec | None = None
    ) -> dict[str, ClosedLoopConfig]:
        """label -> closed loop (plant options of [plant], the entry's options and gains) of
        ``template`` (default: the league's; a failure case's: ``case_template``) with the
        sensors' delay of robustness case ``case``."""
        template = case.template(self.template if template is None else template)
        return {e.label: e.config(template) for e in self.entries}

    def experiment(self) -> Experiment:
        """The league as the engine's grid (``flightctl.campaigns.grid``), its robustness cases
        among the conditions (``Experiment.cases``), its failure cases an axis
        (``Experiment.failures``)."""
        return Experiment(
            spec=self,
            template=self.template,
            entries=self.entries,
            scenarios=self.scenarios,
            conditions=self.conditions(),
            points=self.points,
            duration_s=self.duration_s,
            alpha_relative_to_trim=self.alpha_relative_to_trim,
            cases=self.cases,
            failures=tuple((f, self.case_template(f)) for f in self.failures),
        )

    def with_tuning(
        self, tune: bool = False, samples: int | None = None, max_iter: int | None = None
    ) -> LeagueSpec:
        """The spec with its front points tuned (``tune``; already so when the spec says so)
        and ``league.tune_samples`` / ``tune_max_iter`` replaced (checked like the TOML
        keys, and refused without tuning)."""
        on = self.tune or bool(tune)
        for key, value in (("tune_samples", samples), ("tune_max_iter", max_iter)):
            if value is not None:
                check(f"league.{key}", value, LEAGUE_KEYS[key].constraint)
                if not on:
                    fail(f"league.{key}", "given only with league.tune = true", show(value))
        if on and not self.tune:
            _check_tunable(self.entries, self.template)
        return replace(
            self,
            tune=on,
            tune_samples=self.tune_samples if samples is None else int(samples),
            tune_max_iter=self.tune_max_iter if max_iter is None else int(max_iter),
        )

    def with_samples(self, samples: int) -> LeagueSpec:
        """The spec with ``league.samples`` replaced (checked like the TOML key)."""
        n = check("league.samples", samples, LEAGUE_KEYS["samples"].constraint)
        return replace(self, samples=n, template=replace(self.template, runs=n))

    # -- files and fingerprint ---------------------------------------------------------------
    def to_dict(self) -> dict:
        """The spec as a plain dict (the TOML structure, defaults filled in)."""
        camp = self.template.to_dict()
        league = {
            "name": self.name,
            "samples": self.samples,
            "seed": self.seed,
            "chunk_runs": self.chunk_runs,
            "controllers": list(self.controllers),
            "scenarios": list(self.scenarios),
            "alpha_relative_to_trim": list(self.alpha_relative_to_trim),
            "max_failure_rate": self.max_failure_rate,
            "points": list(self.points),
        }
        if self.tune:  # only then: the fingerprint of a family league stays what it was
            league.update(
                tune=True, tune_samples=self.tune_samples, tune_max_iter=self.tune_max_iter
            )
        if self.duration_s is not None:
            league["duration_s"] = self.duration_s
        if self.failures != (NO_FAILURE,):
            league["failures"] = list(self.failures)
        controllers = {e.label: e.to_dict() for e in self.entries if e.to_dict()}
        failure_cases = {
            name: EnvironmentSpec(failures=tables).to_dict(table_value)["failures"]
            for name, tables in self.failure_cases
        }
        return {
            "league": league,
            "conditions": {
                "speed_fps": list(self.speeds_fps),
                "altitude_ft": list(self.altitudes_ft),
                "xcg": list(self.xcgs),
            },
            "plant": camp["plant"],
            "uncertainty": camp["uncertainty"],
            **({"gains": camp["gains"]} if "gains" in camp else {}),
            **({"sensors": camp["sensors"]} if "sensors" in camp else {}),
            **{t: camp[t] for t in TABLE_KEYS if t in camp},
            **({"failure_cases": failure_cases} if failure_cases else {}),
            **({"failure": camp["failure"]} if "failure" in camp else {}),
            **({"controller": controllers} if controllers else {}),
            "report": {
                "metric": self.report_metric,
                "statistic": self.report_statistic,
                "reference": self.reference,
                "effort_levels": self.effort_levels,
                "bootstrap": self.bootstrap,
                "confidence": self.confidence,
            },
            **(
                {"robustness": {c.label: c.to_dict() for c in self.cases}}
                if self.cases != (NOMINAL,)
                else {}
            ),
        }

    def to_toml(self) -> str:
        """The spec as TOML text that ``from_text`` reads back to an equal spec."""
        return "# flightctl league spec (as run)\n\n" + tomli_w.dumps(self.to_dict())

    def build_info(self) -> dict:
        """What besides the spec determines the numbers (the campaign's ``build_info``, with
        the entries' own loops)."""
        return campaign_spec.build_info(self.configs())

    def fingerprint(self) -> str:
        """A hash of everything that determines the results: the spec, the scenarios' data,
        the gain files' gains, the files an entry's options name (``Controller.file_options``:
        a policy's weights), the flightctl source and the numerical libraries."""
        doc = self.to_dict()
        doc["league"] = {k: v for k, v in doc["league"].items() if k != "name"}
        doc.pop("report")  # the report does not change a number of metrics.parquet
        doc["scenario_data"] = [asdict(self.scenario(s)) for s in self.scenarios]
        doc["file_gains"] = {e.label: dict(e.file_gains) for e in self.entries}
        doc["option_files"] = {e.label: _option_files(e) for e in self.entries}
        doc["build"] = self.build_info()
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _option_files(entry: Entry) -> dict[str, str]:
    """option -> SHA-256 of the file it names, for the entry's ``Controller.file_options``.
    Hashed as it is, in blocks: the controller, made as the spec was read, checked the file
    with its own size limit (a policy's is larger than ``read_bytes``' default for specs)."""
    opts = dict(entry.options)
    names = registry.controller_class(entry.type).file_options
    return {n: sha256_file(opts[n]) for n in names if opts.get(n)}


# ----------------------------------------------------------------------------- parsing
def _scenario_source(where: str, name: str, base_dir: Path | None) -> str:
    """A library name as it is; a .toml file resolved (relative to the spec) and validated."""
    if not name.endswith(".toml"):
        library = library_scenarios()
        if name not in library:
            fail(where, f"a library scenario ({', '.join(library)}) or a .toml file", show(name))
        return name
    path = Path(name)
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.is_file():
        fail(where, "a library scenario or a readable .toml file", f"{show(name)} (no such file)")
    if load_scenario(path).loop is not None:  # one-line ValueError naming the file
        fail(where, "a scenario without [scenario.loop] (a league flies its own controllers)",
             show(name))  # fmt: skip
    return str(path.resolve())


def _entry(label: str, table, base_dir: Path | None) -> tuple[Entry, Controller]:
    """The entry of [controller.LABEL] and its controller (made once, to check it)."""
    where = f"controller.{label}"
    t = check_table(where, table if table is not None else {}, CONTROLLER_KEYS)
    ctype = t["type"] or label
    if ctype not in registry.tracking_names():
        fail(
            f"league.controllers[{label}]" if table is None else f"{where}.type",
            f"a registered controller that tracks the alpha, beta, phi reference "
            f"({', '.join(registry.tracking_names())}) or a label with a "
            "[controller.LABEL] table giving its type",
            show(ctype),
        )
    gains_file, file_gains = None, ()
    if t["gains_file"] is not None:
        path = Path(t["gains_file"])
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        gf = read_gains(path)  # one-line ValueError naming the file
        if gf.controller is not None and gf.controller != ctype:
            fail(f"{where}.gains_file", f"a gain file made for {ctype}", f"one for {gf.controller}")
        gains_file, file_gains = str(path.resolve()), tuple(sorted(gf.gains.items()))
    inline = []
    for name, value in t["gains"].items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            fail(f"{where}.gains.{name}", "a number", show(value))
        inline.append((name, float(value)))
    options = dict(t["options"])
    for name in registry.controller_class(ctype).file_options:
        path = options.get(name)
        if not isinstance(path, str) or not path:
            fail(f"{where}.options.{name}", f"the file {ctype} needs", show(path))
        if base_dir is not None and not Path(path).is_absolute():
            options[name] = str((base_dir / path).resolve())
    entry = Entry(
        label=label,
        type=ctype,
        options=tuple(sorted(options.items())),
        gains=tuple(inline),
        gains_file=gains_file,
        file_gains=file_gains,
        tune_max_iter=t["tune_max_iter"],
    )
    try:
        ctrl = registry.make(ctype, **dict(entry.options))
    except (ValueError, TypeError) as exc:
        fail(f"{where}.options", f"options of {ctype}", f"{show(t['options'])} ({exc})")
    if entry.all_gains():
        try:
            # With actuators: a loop's gains do not depend on them, and INDI refuses a loop
            # without (whether the league has them is [plant]'s check, below); with every
            # outer loop, so that the guidance's gains are known names.
            loop = ClosedLoopConfig(controller=ctrl, actuators=Actuators(), guidance=EVERY_LOOP)
            loop.with_gains(entry.all_gains())
        except ValueError as exc:
            fail(f"{where}.gains", f"gains of {ctype}", str(exc))
    return entry, ctrl


def from_dict(doc: dict, base_dir: Path | None = None) -> LeagueSpec:
    """Validate a parsed TOML document into a ``LeagueSpec``."""
    top = check_table("", doc, TOP_KEYS)
    lg = check_table("league", top["league"], LEAGUE_KEYS)
    cond = check_table("conditions", top["conditions"], CONDITION_KEYS)
    rep = check_table("report", top["report"], REPORT_KEYS)
    tables = top["controller"]
    unused = [k for k in tables if k not in lg["controllers"]]
    if unused:
        fail("controller", "tables of entries of league.controllers", f"[controller.{unused[0]}]")
    made = [_entry(c, tables.get(c), base_dir) for c in lg["controllers"]]
    entries = tuple(entry for entry, _ in made)
    scenarios = tuple(
        _scenario_source(f"league.scenarios[{i}]", s, base_dir)
        for i, s in enumerate(lg["scenarios"])
    )
    names = [load_named_scenario(s).name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        fail("league.scenarios", "scenarios of distinct names", f"{dup[0]} twice")
    relative = tuple(lg["alpha_relative_to_trim"])
    for s in relative:
        if s not in lg["scenarios"] and s not in names:
            fail("league.alpha_relative_to_trim", "entries of league.scenarios", show(s))
    plant = {"actuators": True, **top["plant"]}
    types = list(dict.fromkeys(e.type for e in entries))
    camp_doc = {
        "campaign": {
            "name": lg["name"],
            "runs": lg["samples"],
            "seed": lg["seed"],
            "controllers": types,
            "chunk_runs": lg["chunk_runs"],
        },
        "plant": plant,
        "uncertainty": top["uncertainty"],
        "gains": top["gains"],
        **({"sensors": top["sensors"]} if top["sensors"] is not None else {}),
        **{t: top[t] for t in TABLE_KEYS if top[t] is not None},
        "failure": top["failure"],
    }
    template = campaign_spec.from_dict(camp_doc, base_dir)
    failures, failure_cases = _failure_cases(lg["failures"], top["failure_cases"], top["failures"])
    for name, tables in failure_cases:
        # each case is checked as the campaign spec's own [failures] table would be
        case_doc = {
            **camp_doc,
            "failures": EnvironmentSpec(failures=tables).to_dict(table_value)["failures"],
        }
        try:
            campaign_spec.from_dict(case_doc, base_dir)
        except ValueError as exc:
            raise ValueError(f"failure case {name}: {exc}") from None
    needs = [e.label for e, ctrl in made if ctrl.requires_actuators]
    if needs and not template.actuators:
        fail("plant.actuators", f"true: {needs[0]} reads the surfaces' positions", "false")
    cases = parse_cases(top["robustness"], template.actuators, template.sensors is not None)
    points = tuple(sorted(float(p) for p in lg["points"]))
    if points != (1.0,):
        bare = [e for e, ctrl in made if not ctrl.bandwidth_gains]
        if bare:
            fail(
                "league.points",
                f"[1.0] while {bare[0].label} ({bare[0].type}) declares no bandwidth family "
                "(Controller.bandwidth_gains)",
                show(list(lg["points"])),
            )
    for key in ("tune_samples", "tune_max_iter"):
        if lg[key] is not None and not lg["tune"]:
            fail(f"league.{key}", "given only with league.tune = true", show(lg[key]))
    own = [e for e in entries if e.tune_max_iter is not None]
    if own and not lg["tune"]:
        fail(f"controller.{own[0].label}.tune_max_iter", "given only with league.tune = true",
             show(own[0].tune_max_iter))  # fmt: skip
    if lg["tune"]:
        _check_tunable(entries, template)
    reference = rep["reference"] if rep["reference"] is not None else entries[0].label
    if reference not in lg["controllers"]:
        fail("report.reference", "an entry of league.controllers", show(reference))
    return LeagueSpec(
        name=lg["name"],
        samples=lg["samples"],
        seed=lg["seed"],
        entries=entries,
        scenarios=scenarios,
        template=template,
        speeds_fps=tuple(cond["speed_fps"]),
        altitudes_ft=tuple(cond["altitude_ft"]),
        xcgs=tuple(cond["xcg"]),
        chunk_runs=lg["chunk_runs"],
        duration_s=lg["duration_s"],
        alpha_relative_to_trim=tuple(
            s if s in lg["scenarios"] else scenarios[names.index(s)] for s in relative
        ),
        max_failure_rate=lg["max_failure_rate"],
        report_metric=rep["metric"],
        report_statistic=rep["statistic"],
        cases=cases,
        failures=failures,
        failure_cases=failure_cases,
        points=points,
        reference=reference,
        effort_levels=rep["effort_levels"],
        bootstrap=rep["bootstrap"],
        confidence=rep["confidence"],
        tune=lg["tune"],
        tune_samples=lg["tune_samples"] or DEFAULT_TUNE_SAMPLES,
        tune_max_iter=lg["tune_max_iter"] or DEFAULT_TUNE_ITER,
    )


def _check_tunable(entries, template: CampaignSpec) -> None:
    """A league whose front points ``tune`` can find: no sampled [gains] (the tuning chooses
    the gains) and every entry with gains of its own to tune (one-line ``ParameterError``)."""
    sampled = [n for n, d in template.gains if d.varies()]
    if sampled:
        fail(
            f"gains.{sampled[0]}",
            "a fixed number in a league with league.tune = true (the tuning chooses the gains)",
            "a distribution",
        )
    for e in entries:
        if not registry.make(e.type, **dict(e.options)).gains.names():
            fail(
                "league.tune",
                f"false while {e.label} ({e.type}) has no gains of its own for tune to tune",
                "true",
            )


def library_failure_cases() -> dict[str, dict]:
    """The shipped failure cases: name -> its [failures] table (``failure_cases.toml``)."""
    text = resources.files("flightctl.league").joinpath("failure_cases.toml").read_text("utf-8")
    return parse_toml(text, "failure_cases.toml")


def _failure_cases(names, defined: dict, failures_table) -> tuple:
    """(the cases of league.failures, (name, tables) of each but the nominal one)."""
    if failures_table is not None and tuple(names) != (NO_FAILURE,):
        fail(
            "league.failures",
            '["nominal"] when the spec has a [failures] table (give the failures either as '
            "that table, for every cell, or as failure cases)",
            show(list(names)),
        )
    library = library_failure_cases()
    cases = []
    for name in names:
        if name == NO_FAILURE:
            continue
        if name in defined:
            table, where = defined[name], f"failure_cases.{name}"
        elif name in library:
            table, where = library[name], f"failure case {name}"
        else:
            fail(
                "league.failures",
                f'"{NO_FAILURE}", a shipped failure case ({", ".join(library)}) or a '
                "[failure_cases.NAME] table",
                show(name),
            )
        try:
            tables = parse_tables({"failures": table}).failures
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        cases.append((name, tables))
    unused = [n for n in defined if n not in names]
    if unused:
        fail("failure_cases", "cases named in league.failures", f"[failure_cases.{unused[0]}]")
    return tuple(names), tuple(cases)


def from_text(text: str, source: str = "spec", base_dir: Path | None = None) -> LeagueSpec:
    """Parse and validate TOML text; errors start with ``source``."""
    return spec_from_text(text, source, base_dir, from_dict)


def load_spec(path: str | Path) -> LeagueSpec:
    """Read a league spec file (relative scenario and gain files are relative to its folder)."""
    return load_spec_file(path, "league spec", from_text)


def example_spec() -> str:
    """The default league, commented: a spec that runs as it is (``flightctl league
    example``; the file ``flightctl/league/default_league.toml``)."""
    return resources.files("flightctl.league").joinpath("default_league.toml").read_text("utf-8")


__all__ = [
    "CONDITION_KEYS",
    "CONTROLLER_KEYS",
    "DEFAULT_POINTS",
    "DEFAULT_TUNE_ITER",
    "DEFAULT_TUNE_SAMPLES",
    "LEAGUE_KEYS",
    "REPORT_KEYS",
    "REPORT_METRICS",
    "STATISTICS",
    "TOP_KEYS",
    "LeagueSpec",
    "example_spec",
    "from_dict",
    "library_failure_cases",
    "from_text",
    "load_spec",
]
