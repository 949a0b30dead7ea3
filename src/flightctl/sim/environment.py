"""The ``[wind]``, ``[turbulence]``, ``[gusts.NAME]`` and ``[failures.NAME]`` tables: what the
air and the failures do to a flight.

The same tables, with the same keys and messages, are read from a scenario file (numbers only),
from a file given to ``flightctl simulate`` (``--wind``, ``--turbulence``, ``--gusts``,
``--failures``) and from campaign and league specs, where every number may instead be a
distribution (``flightctl.campaigns.environment_spec``). Plain numbers carry their unit in their
name; every key is declared once (``WIND_KEYS`` ... ``FAILURE_KEYS``, each a structure part,
compile-time, and numbers, run inputs)::

    [wind]                  # a steady wind, optionally sheared (flightctl.model.wind)
    speed_fps = 40.0
    from_deg = 270.0        # where it blows from, clockwise from north
    shear = "linear"        # "none", "linear" (gradient about an altitude) or "log" (MIL-F-8785C)
    shear_fps_per_kft = 2.0
    reference_altitude_ft = 10000.0

    [turbulence]            # Dryden, MIL-F-8785C (flightctl.model.turbulence)
    level = "moderate"      # "light", "moderate", "severe"
    form = "dryden"         # or "von-karman" (a rational approximation)
    scale = 1.0             # factor on the level's intensities

    [gusts.updraft]         # a discrete 1-cosine gust (flightctl.model.gust); any name
    axis = "w"
    amplitude_fps = -30.0   # negative w: up
    length_ft = 400.0
    start_s = 5.0
    shape = "pulse"         # "ramp" (the standard's) or "pulse"

    [failures.stab]         # a failure at a time (flightctl.sim.faults); any name
    surface = "elevator"    # or sensor = "q" (a channel of the measured vector)
    kind = "loss"           # surfaces: loss, stuck, float, slow; sensors: bias, stuck, dropout
    time_s = 5.0
    loss_rel = 0.5

A table of a campaign or league spec replaces the scenario's table of the same name (the
scenario's gusts or failures as a whole).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.gust import AXES, SHAPES, Gust
from flightctl.model.turbulence import FORMS, LEVELS, Turbulence
from flightctl.model.wind import Shear, Wind
from flightctl.sim.faults import (
    SENSOR_CHANNELS,
    SENSOR_KINDS,
    SURFACE_KINDS,
    SURFACES,
    Failures,
    SensorFault,
    SurfaceFailure,
)
from flightctl.units import RAD_PER_DEG as DEG
from flightctl.validation import (
    MISSING,
    Interval,
    Key,
    Options,
    String,
    Table,
    check,
    check_table,
    fail,
    show,
)


class Quantity(NamedTuple):
    """A number of a table: fixed, or (campaign and league specs) sampled."""

    to_si: float
    """factor from the key's unit to the SI unit of the record's field"""
    default: object
    """value when the key is left out [key's unit]; ``MISSING``: required; None: the key is
    optional and its absence means something (a stuck surface's position: where it is)"""
    domain: Interval
    """the values a number or a distribution may give [key's unit]"""
    meaning: str


def _q(lo, hi, closed="both") -> Interval:
    return Interval(float, lo, hi, closed=closed)


MAX_WIND_FPS = 300.0
"""the strongest wind or gust accepted [ft/s] (about 180 kt: beyond any mean wind, catching a
value in knots or m/s given as ft/s only in the other direction)"""

WIND_KEYS = {"shear": Key(Options(Shear.names()), "none")}
"""[wind]: the structure (the profile with altitude)"""
WIND_QUANTITIES = {
    "speed_fps": Quantity(
        1.0,
        0.0,
        _q(0, MAX_WIND_FPS),
        "wind speed (at the reference altitude "
        "with a linear shear, at 20 ft with a log profile) [ft/s]",
    ),
    "from_deg": Quantity(
        DEG, 0.0, _q(-360, 360), "where the wind blows from, clockwise from north [deg]"
    ),
    "shear_fps_per_kft": Quantity(
        1e-3,
        0.0,
        _q(-100, 100),
        "linear shear: change of the wind speed per 1000 ft of altitude [ft/s per 1000 ft]",
    ),
    "reference_altitude_ft": Quantity(
        1.0, 0.0, _q(0, 100000), "linear shear: the altitude where the wind is speed_fps [ft]"
    ),
    "roughness_ft": Quantity(
        1.0,
        Wind().roughness_ft,
        _q(0, 100, "right"),
        "log profile: the roughness height z0 [ft] (MIL-F-8785C: 2, or 0.15 on approach)",
    ),
}
"""[wind]: the numbers"""
_WIND_ONLY = {
    "shear_fps_per_kft": "linear",
    "reference_altitude_ft": "linear",
    "roughness_ft": "log",
}

TURBULENCE_KEYS = {
    "level": Key(Options(LEVELS), "moderate"),
    "form": Key(Options(FORMS), "dryden"),
}
TURBULENCE_QUANTITIES = {
    "scale": Quantity(1.0, 1.0, _q(0, 10), "factor on the level's intensities [-]"),
}

GUST_KEYS = {"axis": Key(Options(AXES)), "shape": Key(Options(SHAPES), "ramp")}
GUST_QUANTITIES = {
    "amplitude_fps": Quantity(
        1.0,
        MISSING,
        _q(-MAX_WIND_FPS, MAX_WIND_FPS),
        "the gust's amplitude v_m along its axis [ft/s]",
    ),
    "length_ft": Quantity(
        1.0, MISSING, _q(0, 100000, "right"), "d_m, the distance over which it builds up [ft]"
    ),
    "start_s": Quantity(1.0, 0.0, _q(0, 1e6), "when the aircraft enters it [s]"),
}

BIAS_UNITS = {"deg": DEG, "dps": DEG, "fps": 1.0, "ft": 1.0, "pct": 1.0}
"""the unit of a sensor bias key ``bias_<unit>`` -> factor to SI"""
_CHANNEL_UNIT = {
    **{c: "deg" for c in ("alpha", "beta", "phi", "theta", "psi", *SURFACES)},
    **{c: "dps" for c in ("p", "q", "r")},
    "vt": "fps",
    "north": "ft",
    "east": "ft",
    "alt": "ft",
    "power": "pct",
}

FAILURE_KEYS = {
    "surface": Key(Options(SURFACES), None),
    "sensor": Key(Options(SENSOR_CHANNELS), None),
    "kind": Key(Options((*SURFACE_KINDS, *(k for k in SENSOR_KINDS if k != "stuck")))),
}
"""[failures.NAME]: what fails (a surface or a sensor channel) and how"""
FAILURE_QUANTITIES = {
    "time_s": Quantity(1.0, 0.0, _q(0, 1e6), "when it happens [s]"),
    "loss_rel": Quantity(
        1.0, 1.0, _q(0, 1), "loss: the fraction of the surface's effectiveness lost (1: lost)"
    ),
    "position_deg": Quantity(
        DEG,
        None,
        _q(-30, 30),
        "stuck: the position it holds [deg]; left out: where it is at the failure",
    ),
    "rate_limit_rel": Quantity(
        1.0, 1.0, _q(0, 1, "right"), "slow: the fraction of its rate limit that remains"
    ),
    "bandwidth_rel": Quantity(
        1.0, 1.0, _q(0, 1, "right"), "slow: the fraction of its bandwidth that remains"
    ),
    "float_tau_s": Quantity(
        1.0,
        Actuators().time_constant_s,
        _q(0, 1, "right"),
        "float: time constant of the surface trailing into the flow [s]",
    ),
    "duration_s": Quantity(
        1.0,
        None,
        _q(0, 1e6, "right"),
        "dropout: how long the channel reads zero [s]; left out: to the end",
    ),
    **{
        f"bias_{u}": Quantity(f, 0.0, _q(-1000, 1000), f"bias: the offset added [{u}]")
        for u, f in BIAS_UNITS.items()
    },
}
"""[failures.NAME]: the numbers (each applies to some kinds only: ``KIND_QUANTITIES``)"""
KIND_QUANTITIES = {
    "loss": ("loss_rel",),
    "stuck": ("position_deg",),
    "float": ("float_tau_s",),
    "slow": ("rate_limit_rel", "bandwidth_rel"),
    "bias": tuple(f"bias_{u}" for u in BIAS_UNITS),
    "dropout": ("duration_s",),
}
"""the numbers of each kind besides ``time_s``"""

TABLE_KEYS = {
    "wind": Key(Table(), None),
    "turbulence": Key(Table(), None),
    "gusts": Key(Table("a table of named gust tables ([gusts.NAME])"), None),
    "failures": Key(Table("a table of named failure tables ([failures.NAME])"), None),
}
"""the environment's tables among a document's top-level tables"""
_NAME = String(what="a name of letters, digits, - and _")


@dataclass(frozen=True)
class TableSpec:
    """One validated table: its structure and its numbers (floats, or distributions)."""

    name: str
    """the sub-table's name ([gusts.NAME], [failures.NAME]); "" for [wind] and [turbulence]"""
    structure: tuple[tuple[str, object], ...]
    values: tuple[tuple[str, object], ...]
    """key -> number [key's unit] or (campaign and league specs) a distribution"""

    def get(self, key: str, default=None):
        return dict(self.structure).get(key, default)

    def value(self, key: str):
        return dict(self.values)[key]


@dataclass(frozen=True)
class EnvironmentSpec:
    """The four tables of a document (each absent: None or empty)."""

    wind: TableSpec | None = None
    turbulence: TableSpec | None = None
    gusts: tuple[TableSpec, ...] = ()
    failures: tuple[TableSpec, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.wind or self.turbulence or self.gusts or self.failures)

    def tables(self) -> list[tuple[str, TableSpec]]:
        """(column prefix, table) of every table given."""
        out = []
        if self.wind is not None:
            out.append(("wind_", self.wind))
        if self.turbulence is not None:
            out.append(("turbulence_", self.turbulence))
        out += [(f"gust_{t.name}_", t) for t in self.gusts]
        out += [(f"failure_{t.name}_", t) for t in self.failures]
        return out

    def quantities(self) -> list[tuple[str, object]]:
        """(column name, value) of every number: ``wind_speed_fps``, ``turbulence_scale``,
        ``gust_<name>_<key>``, ``failure_<name>_<key>`` (the column a campaign records)."""
        return [(prefix + k, v) for prefix, t in self.tables() for k, v in t.values]

    def map_values(self, fn: Callable[[str, object], object]) -> EnvironmentSpec:
        """The spec with every number replaced by ``fn(column, value)``."""

        def one(prefix, t):
            return replace(t, values=tuple((k, fn(prefix + k, v)) for k, v in t.values))

        return EnvironmentSpec(
            wind=None if self.wind is None else one("wind_", self.wind),
            turbulence=None if self.turbulence is None else one("turbulence_", self.turbulence),
            gusts=tuple(one(f"gust_{t.name}_", t) for t in self.gusts),
            failures=tuple(one(f"failure_{t.name}_", t) for t in self.failures),
        )

    def over(self, base: EnvironmentSpec) -> EnvironmentSpec:
        """This spec's tables, and ``base``'s where this one has none."""
        return EnvironmentSpec(
            wind=self.wind if self.wind is not None else base.wind,
            turbulence=self.turbulence if self.turbulence is not None else base.turbulence,
            gusts=self.gusts or base.gusts,
            failures=self.failures or base.failures,
        )

    def to_dict(self, value: Callable[[object], object] = float) -> dict:
        """The tables as TOML data (``value`` writes a number: a distribution's dict)."""

        def table(t):
            out = {k: v for k, v in t.structure if v is not None}
            out.update({k: value(v) for k, v in t.values})
            return out

        out: dict = {}
        if self.wind is not None:
            out["wind"] = table(self.wind)
        if self.turbulence is not None:
            out["turbulence"] = table(self.turbulence)
        if self.gusts:
            out["gusts"] = {t.name: table(t) for t in self.gusts}
        if self.failures:
            out["failures"] = {t.name: table(t) for t in self.failures}
        return out


Number = Callable[[str, object, Quantity], object]
"""how a number of a table is read: (where, raw value, its declaration) -> value"""


def fixed_number(where: str, raw, q: Quantity) -> float:
    """A plain number inside the quantity's domain (scenario files, ``simulate``'s files)."""
    if isinstance(raw, dict):
        fail(
            where,
            f"{q.domain.describe()} (distributions belong in a campaign or league spec)",
            "a distribution table",
        )
    return check(where, raw, q.domain)


def _numbers(where: str, table: dict, quantities: dict, allowed, number: Number) -> tuple:
    out = []
    for key in allowed:
        q = quantities[key]
        if key in table:
            out.append((key, number(f"{where}.{key}", table[key], q)))
        elif q.default is MISSING:
            fail(f"{where}.{key}", f"given ({q.meaning})", "nothing")
        elif q.default is not None:
            out.append((key, number(f"{where}.{key}", q.default, q)))
    return tuple(out)


def _split(where: str, table, structure: dict, quantities: dict) -> tuple[dict, dict]:
    """(structure values, raw numbers) of a table, unknown keys refused."""
    if not isinstance(table, dict):
        fail(where, "a table", show(table))
    keys = {**structure, **{k: Key(Table(), None) for k in quantities}}
    unknown = [k for k in table if k not in keys]
    if unknown:
        check_table(where, {k: table[k] for k in unknown}, keys)  # one message naming them
    st = check_table(where, {k: v for k, v in table.items() if k in structure}, structure)
    return st, {k: v for k, v in table.items() if k in quantities}


def _wind(table, number: Number) -> TableSpec:
    st, raw = _split("wind", table, WIND_KEYS, WIND_QUANTITIES)
    for key, shear in _WIND_ONLY.items():
        if key in raw and st["shear"] != shear:
            fail("wind.shear", f'"{shear}" when wind.{key} is given', show(st["shear"]))
    allowed = [k for k in WIND_QUANTITIES if _WIND_ONLY.get(k, st["shear"]) == st["shear"]]
    return TableSpec(
        "", (("shear", st["shear"]),), _numbers("wind", raw, WIND_QUANTITIES, allowed, number)
    )


def _turbulence(table, number: Number) -> TableSpec:
    st, raw = _split("turbulence", table, TURBULENCE_KEYS, TURBULENCE_QUANTITIES)
    values = _numbers("turbulence", raw, TURBULENCE_QUANTITIES, TURBULENCE_QUANTITIES, number)
    return TableSpec("", (("level", st["level"]), ("form", st["form"])), values)


def _named(where: str, table) -> dict:
    if not isinstance(table, dict) or not table:
        fail(where, f"named tables ([{where}.NAME], one per entry)", show(table))
    for name, sub in table.items():
        if not _NAME.accepts(name) or not all(c.isalnum() or c in "-_" for c in name):
            fail(f"{where}.{name}", _NAME.describe(), show(name))
        if not isinstance(sub, dict):
            fail(f"{where}.{name}", f"a table (the keys of a [{where}.NAME] table)", show(sub))
    return table


def _gust(name: str, table, number: Number) -> TableSpec:
    where = f"gusts.{name}"
    st, raw = _split(where, table, GUST_KEYS, GUST_QUANTITIES)
    values = _numbers(where, raw, GUST_QUANTITIES, GUST_QUANTITIES, number)
    return TableSpec(name, (("axis", st["axis"]), ("shape", st["shape"])), values)


def _failure(name: str, table, number: Number) -> TableSpec:
    where = f"failures.{name}"
    st, raw = _split(where, table, FAILURE_KEYS, FAILURE_QUANTITIES)
    surface, sensor, kind = st["surface"], st["sensor"], st["kind"]
    if (surface is None) == (sensor is None):
        fail(where, "a table with one of surface or sensor", "both" if surface else "neither")
    if surface is not None and kind not in SURFACE_KINDS:
        fail(f"{where}.kind", f"a surface failure ({', '.join(SURFACE_KINDS)})", show(kind))
    if sensor is not None and kind not in SENSOR_KINDS:
        fail(f"{where}.kind", f"a sensor fault ({', '.join(SENSOR_KINDS)})", show(kind))
    allowed = ["time_s", *KIND_QUANTITIES[kind]]
    if kind == "stuck" and sensor is not None:
        allowed = ["time_s"]
    if kind == "bias":
        unit = _CHANNEL_UNIT[sensor]
        allowed = ["time_s", f"bias_{unit}"]
    wrong = [k for k in raw if k not in allowed]
    if wrong:
        fail(
            f"{where}.{wrong[0]}",
            f"one of the keys of a {kind} "
            f"{'failure' if surface else 'fault'} ({', '.join(allowed)})",
            "given",
        )
    values = _numbers(where, raw, FAILURE_QUANTITIES, allowed, number)
    structure = (("surface", surface), ("sensor", sensor), ("kind", kind))
    return TableSpec(name, structure, values)


def parse_environment(doc: dict, number: Number = fixed_number) -> EnvironmentSpec:
    """The environment's tables of a parsed document (its other tables are the caller's);
    ``number`` reads each number (default: plain numbers only)."""
    wind = _wind(doc["wind"], number) if doc.get("wind") is not None else None
    turb = doc.get("turbulence")
    turbulence = _turbulence(turb, number) if turb is not None else None
    gusts = (
        tuple(_gust(n, t, number) for n, t in _named("gusts", doc["gusts"]).items())
        if (doc.get("gusts") is not None)
        else ()
    )
    failures = ()
    if doc.get("failures") is not None:
        failures = tuple(
            _failure(n, t, number) for n, t in _named("failures", doc["failures"]).items()
        )
        hit = [t.get("surface") for t in failures if t.get("surface")]
        twice = sorted({s for s in hit if hit.count(s) > 1})
        if twice:
            fail("failures", "one failure per surface", f"two of the {twice[0]}")
        for t in failures:
            s = t.get("surface")
            if s is not None and "position_deg" in dict(t.values):
                _check_position(f"failures.{t.name}.position_deg", s, t.value("position_deg"))
    return EnvironmentSpec(wind, turbulence, gusts, failures)


def _check_position(where: str, surface: str, value) -> None:
    lim = math.degrees(surface_limits_rad()[SURFACES.index(surface)])
    span = value.support() if hasattr(value, "support") else (value, value)
    for v in span:
        if abs(v) > lim:
            fail(where, f"a position within the {surface}'s limits (+-{lim:g} deg)", f"{v:g}")


@dataclass(frozen=True)
class Environment:
    """The records of one flight's tables (``ClosedLoopConfig``'s wind, turbulence, gusts and
    failures)."""

    wind: Wind | None = None
    turbulence: Turbulence | None = None
    gusts: tuple[Gust, ...] = ()
    failures: Failures | None = None


def _si(quantities: dict, t: TableSpec) -> dict:
    return {k: float(v) * quantities[k].to_si for k, v in t.values}


def environment(spec: EnvironmentSpec) -> Environment:
    """The records of a spec whose numbers are plain numbers (one flight)."""
    wind = None
    if spec.wind is not None:
        v = _si(WIND_QUANTITIES, spec.wind)
        wind = Wind(
            speed_fps=v["speed_fps"],
            from_rad=v["from_deg"],
            shear=spec.wind.get("shear"),
            gradient_fps_per_ft=v.get("shear_fps_per_kft", 0.0),
            reference_altitude_ft=v.get("reference_altitude_ft", 0.0),
            roughness_ft=v.get("roughness_ft", Wind().roughness_ft),
        )
    turbulence = None
    if spec.turbulence is not None:
        turbulence = Turbulence(
            level=spec.turbulence.get("level"),
            form=spec.turbulence.get("form"),
            scale=_si(TURBULENCE_QUANTITIES, spec.turbulence)["scale"],
        )
    gusts = []
    for t in spec.gusts:
        v = _si(GUST_QUANTITIES, t)
        gusts.append(
            Gust(
                axis=t.get("axis"),
                shape=t.get("shape"),
                amplitude_fps=v["amplitude_fps"],
                length_ft=v["length_ft"],
                start_s=v["start_s"],
            )
        )
    surfaces, sensors = [], []
    for t in spec.failures:
        v = _si(FAILURE_QUANTITIES, t)
        kind = t.get("kind")
        if t.get("surface") is not None:
            kw = {
                k: v[q]
                for k, q in (
                    ("loss_rel", "loss_rel"),
                    ("rate_limit_rel", "rate_limit_rel"),
                    ("bandwidth_rel", "bandwidth_rel"),
                    ("float_tau_s", "float_tau_s"),
                    ("position_rad", "position_deg"),
                )
                if q in v
            }
            surfaces.append((t.name, SurfaceFailure(t.get("surface"), kind, v["time_s"], **kw)))
        else:
            bias = next((v[k] for k in v if k.startswith("bias_")), 0.0)
            sensors.append(
                (
                    t.name,
                    SensorFault(
                        t.get("sensor"), kind, v["time_s"], bias, v.get("duration_s", math.inf)
                    ),
                )
            )
    failures = Failures(tuple(surfaces), tuple(sensors)) if surfaces or sensors else None
    return Environment(wind, turbulence, tuple(gusts), failures)


def laid_out(cfg, env: Environment):
    """``cfg``'s structure flown with ``env``'s numbers: what ``cfg`` has and ``env`` lacks is
    idle (still air, no gusts, failures that never happen), so a loop compiled for several
    environments flies each (``ValueError`` when ``env`` does not fit the structure)."""
    wind = env.wind
    if cfg.wind is None and wind is not None:
        raise ValueError("the loop has no wind")
    if cfg.wind is not None:
        if wind is None:
            wind = Wind(shear=cfg.wind.shear)
        elif wind.shear is not cfg.wind.shear:
            raise ValueError(f"the loop's wind shear is {cfg.wind.shear}, not {wind.shear}")
    if not cfg.gusting and (env.turbulence is not None or env.gusts):
        raise ValueError("the loop has no gusts")
    failures = None
    if cfg.failures is not None:
        failures = (env.failures or Failures()).laid_out(cfg.failures)
    elif env.failures:
        raise ValueError("the loop has no failures")
    return replace(cfg, wind=wind, turbulence=env.turbulence, gusts=env.gusts, failures=failures)


def with_environment(cfg, env: Environment, override: bool = True):
    """``cfg`` (a ``ClosedLoopConfig``) with ``env``'s records: all of them (``override``), or
    only where ``cfg`` has none."""
    changes = {}
    for name in ("wind", "turbulence", "failures"):
        value = getattr(env, name)
        if value is not None and (override or getattr(cfg, name) is None):
            changes[name] = value
    if env.gusts and (override or not cfg.gusts):
        changes["gusts"] = env.gusts
    return replace(cfg, **changes) if changes else cfg


__all__ = [
    "BIAS_UNITS",
    "FAILURE_KEYS",
    "FAILURE_QUANTITIES",
    "GUST_KEYS",
    "GUST_QUANTITIES",
    "KIND_QUANTITIES",
    "TABLE_KEYS",
    "TURBULENCE_KEYS",
    "TURBULENCE_QUANTITIES",
    "WIND_KEYS",
    "WIND_QUANTITIES",
    "Environment",
    "EnvironmentSpec",
    "Quantity",
    "TableSpec",
    "environment",
    "fixed_number",
    "laid_out",
    "parse_environment",
    "with_environment",
]
