"""The ``[sensors]`` table of a campaign or league spec: the sensor model every run flies with.

A spec with a ``[sensors]`` table flies every controller on measured states
(``flightctl.sim.sensors``); without it the controllers read the plant's state exactly. The
table holds

* the structure, one value for the whole campaign (it changes the compiled function):
  ``delay_steps`` (a transport delay of whole RK4 steps) and ``filtered`` (a first-order filter
  on every measured channel);
* the levels, each a number (fixed) or a distribution table like an ``[uncertainty]`` entry,
  in the units of its name (``LEVELS``): the white noise's spectral density
  ``noise_<group>_<unit>_rthz`` (per root hertz, ``flightctl.sim.sensors``: a sample over a
  step dt has the sigma density / sqrt(dt), so the step does not change the noise) and the
  constant bias ``bias_<group>_<unit>`` of each channel group, and the filter's time constant
  ``tau_s``. A level left out takes the league's typical value (``LEVELS``; the defaults of
  ``SensorLevels``). The earlier per-sample sigmas ``std_<group>_<unit>`` are refused with one
  line giving the density to write instead.

Each sampled level has a random stream of its own (``flightctl.campaigns.sampling``) and is
recorded as the column ``sensor_<key>`` of metrics.parquet. The noise of sample ``i`` comes
from one seed per sample (``sampling.noise_seed``, the column ``sensor_noise_seed``), so
``simulate(..., noise_seed=that)`` flies the same run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from flightctl.campaigns.distributions import (
    DISTRIBUTION,
    Distribution,
    distribution_in,
)
from flightctl.sim.sensors import (
    LEVELS_STEP_S,
    MAX_DELAY_STEPS,
    SensorLevels,
    Sensors,
    density_of_sigma,
)
from flightctl.units import RAD_PER_DEG as DEG
from flightctl.validation import AnyOf, Boolean, Interval, Key, check_table, fail, show


class Level(NamedTuple):
    """One level of the sensor model as the spec gives it."""

    field: str
    """its ``SensorLevels`` field"""
    to_si: float
    """factor from the key's unit to the SI unit of the field (deg -> rad: pi / 180)"""
    default: float
    """value when the spec leaves the key out [key's unit]"""
    domain: Interval
    """the values a number or a distribution may give [key's unit]"""
    meaning: str


def _noise(field: str, sigma_5ms: float, hi: float, to_si: float, meaning: str) -> Level:
    """A noise density level in [0, ``hi``] whose default is the typical one-sigma
    ``sigma_5ms`` of a 5-ms sample (key units)."""
    return Level(field, to_si, density_of_sigma(sigma_5ms), _std(hi), meaning)


def _std(hi: float) -> Interval:
    return Interval(float, 0.0, hi)


def _bias(hi: float) -> Interval:
    return Interval(float, -hi, hi)


# The bounds only catch unit slips (a level in rad given as deg, a bias of a whole degree per
# second of a rate gyro): they are 35 to 140 times the league's typical levels.
LEVELS: dict[str, Level] = {
    "noise_rates_dps_rthz": _noise(
        "noise_rates", 0.1, 1.0, DEG, "noise density of p, q, r [deg/s/sqrt(Hz)]"
    ),
    "noise_attitude_deg_rthz": _noise(
        "noise_attitude", 0.05, 0.5, DEG, "noise density of phi, theta, psi [deg/sqrt(Hz)]"
    ),
    "noise_air_angles_deg_rthz": _noise(
        "noise_air_angles", 0.15, 0.5, DEG, "noise density of alpha, beta [deg/sqrt(Hz)] (vanes)"
    ),
    "noise_airspeed_fps_rthz": _noise(
        "noise_airspeed", 1.0, 5.0, 1.0, "noise density of VT [ft/s/sqrt(Hz)]"
    ),
    "noise_surfaces_deg_rthz": _noise(
        "noise_surfaces", 0.05, 0.5, DEG, "noise density of the surfaces' positions [deg/sqrt(Hz)]"
    ),
    "bias_rates_dps": Level("bias_rates", DEG, 0.05, _bias(10.0), "bias of p, q, r [deg/s]"),
    "bias_attitude_deg": Level("bias_attitude", DEG, 0.0, _bias(5.0), "bias of phi, theta, psi"),
    "bias_air_angles_deg": Level(
        "bias_air_angles", DEG, 0.0, _bias(5.0), "bias of alpha, beta [deg]"
    ),
    "bias_airspeed_fps": Level("bias_airspeed", 1.0, 0.0, _bias(50.0), "bias of VT [ft/s]"),
    "bias_surfaces_deg": Level(
        "bias_surfaces", DEG, 0.0, _bias(5.0), "bias of the surfaces' positions [deg]"
    ),
    "tau_s": Level(
        "tau_s",
        1.0,
        0.02,
        Interval(float, 0.0, 1.0, closed="right"),
        "time constant of the first-order filter [s] (needs filtered = true)",
    ),
}
"""key -> (SensorLevels field, unit factor, default, domain, meaning); a bias applies with the
same sign to every channel of its group. The noise defaults are the typical one-sigma levels of
a 5-ms sample as densities (0.1 deg/s is 0.1 sqrt(0.005) = 0.00707 deg/s/sqrt(Hz))"""

RENAMED = {name.replace("noise_", "std_").removesuffix("_rthz"): name for name in LEVELS
           if name.startswith("noise_")}  # fmt: skip
"""the earlier per-sample sigma keys -> the density keys that replace them"""

SENSOR_KEYS = {
    "delay_steps": Key(Interval(int, 0, MAX_DELAY_STEPS), 0),
    "filtered": Key(Boolean(), False),
    **{
        name: Key(AnyOf(level.domain, DISTRIBUTION), None if name == "tau_s" else level.default)
        for name, level in LEVELS.items()
    },
}
"""[sensors]: the structure (delay_steps, filtered) and a number or distribution per level
(``tau_s`` has no default here, so that giving it without a filter is refused; left out, it is
``LEVELS["tau_s"].default``)"""


@dataclass(frozen=True)
class SensorSpec:
    """A validated [sensors] table."""

    delay_steps: int = 0
    filtered: bool = False
    levels: tuple[tuple[str, Distribution], ...] = ()
    """(key, distribution) of every level in ``LEVELS`` order (the defaults as fixed values)"""

    def structure(self) -> Sensors:
        """The compile-time part (``ClosedLoopConfig.sensors``)."""
        return Sensors(delay_steps=self.delay_steps, filtered=self.filtered)

    def level(self, name: str) -> Distribution:
        return dict(self.levels)[name]

    def to_dict(self) -> dict:
        out: dict = {"delay_steps": self.delay_steps, "filtered": self.filtered}
        for name, d in self.levels:
            if name == "tau_s" and not self.filtered:
                continue  # no filter: the key is refused (and its default kept)
            out[name] = d.value if d.kind == "fixed" else d.to_dict()
        return out


def sensor_levels(values: dict[str, float]) -> SensorLevels:
    """The ``SensorLevels`` (SI) of one run from the values of every ``LEVELS`` key (the key's
    units)."""
    return SensorLevels(
        **{level.field: float(values[name]) * level.to_si for name, level in LEVELS.items()}
    )


def _refuse_per_sample_sigmas(table, dt_s: float) -> None:
    """One line for an earlier ``std_*`` key: the density key and value to give instead."""
    if not isinstance(table, dict):
        return
    for old, new in RENAMED.items():
        if old not in table:
            continue
        value = table[old]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            hint = f"{value:g} per {dt_s:g}-s sample is {new} = {density_of_sigma(value, dt_s):.6g}"
        else:
            hint = f"each value times sqrt(dt_s) = sqrt({dt_s:g})"
        fail(
            f"sensors.{old}",
            f"given as sensors.{new}, the noise's spectral density (a per-sample sigma changes "
            f"with the step; sigma = density / sqrt(dt_s)): {hint}",
            show(value),
        )


def parse_sensors(table: dict, control_mode: str, dt_s: float = LEVELS_STEP_S) -> SensorSpec:
    """Validate a [sensors] table (``control_mode``: the [plant]'s, sensors need "sampled";
    ``dt_s``: the run's step, for the message that converts an earlier per-sample sigma)."""
    _refuse_per_sample_sigmas(table, dt_s)
    t = check_table("sensors", table, SENSOR_KEYS)
    levels = []
    for name, level in LEVELS.items():
        where = f"sensors.{name}"
        value = t[name]
        if value is None:  # tau_s left out
            d = Distribution("fixed", value=level.default)
        elif isinstance(value, dict):
            d = distribution_in(where, value, level.domain)
        else:
            d = Distribution("fixed", value=float(value))
        levels.append((name, d))
    if not t["filtered"] and t["tau_s"] is not None:
        fail(
            "sensors.filtered",
            "true when sensors.tau_s is given (the time constant of the sensor filter)",
            "false",
        )
    if control_mode != "sampled":
        fail(
            "plant.control_mode",
            '"sampled" with a [sensors] table (a measurement exists at the sample instants only)',
            f'"{control_mode}"',
        )
    return SensorSpec(delay_steps=t["delay_steps"], filtered=t["filtered"], levels=tuple(levels))


__all__ = [
    "LEVELS",
    "MAX_DELAY_STEPS",
    "RENAMED",
    "SENSOR_KEYS",
    "Level",
    "SensorSpec",
    "parse_sensors",
    "sensor_levels",
]
