"""Failures at a time t: applied by the plant and the sensors, unknown to the controller.

Each failure takes effect at the first step that starts at or after its ``time_s`` and lasts to
the end (a sensor dropout, ``duration_s``). The controller is told nothing: it keeps its model,
and it sees a failure only through its measurements. The kinds, which surface or channel each
hits and whether a stuck surface holds its current or a given position are the structure
(compile-time); times, fractions, positions, factors and biases are run parameters.

Surfaces (``SurfaceFailure``):

* ``loss``: the surface keeps (1 - loss_rel) of its aerodynamic increment on every force and
  moment coefficient (``flightctl.model.dynamics``): 1 is a lost surface;
* ``stuck``: the surface holds its position at the failure (``position_rad`` None) or jumps to
  and holds a given one; a surface position transducer reads where it is;
* ``float``: the actuator lets go and the surface trails in the local flow, where its hinge
  moment vanishes. Without hinge-moment data for the F-16 it is modelled as a full trail of a
  surface hinged at its own aerodynamic centre, ignoring downwash, sidewash and the rates'
  contributions: the all-moving horizontal tail aligns with the flow at the aerodynamic alpha
  (de = -alpha), the rudder with the sideslip (dr = +beta), and the ailerons, which trail
  alike on both sides in symmetric flow, at no differential deflection (da = 0); it reaches that
  position through a first-order lag ``float_tau_s`` (with actuators; without them at once);
* ``slow``: the actuator keeps ``rate_limit_rel`` of its rate limit and ``bandwidth_rel`` of its
  bandwidth (its time constant divided by it); needs the actuator model.

Sensors (``SensorFault``, on the measured vector the controller reads, after the sensor model
of ``flightctl.sim.sensors`` if there is one, else on the exact state): ``bias`` adds a constant
from t on; ``stuck`` holds the last value read before t; ``dropout`` reads zero from t for
``duration_s`` (a lost signal: a law that divides by the airspeed fails, and is reported so).

Failures need sampled-data control: a latched value exists at the sample instants only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.state import STATE_NAMES

SURFACES = ("elevator", "aileron", "rudder")
SURFACE_KINDS = ("loss", "stuck", "float", "slow")
SENSOR_KINDS = ("bias", "stuck", "dropout")
SENSOR_CHANNELS = (*STATE_NAMES, *SURFACES)
"""the measured vector's channels, in its order (13 states, then the surfaces' positions)"""
N_FAILURE_PARAMS = 3
"""run parameters per failure: [time_s, a, b] (their meaning by kind: ``vector``)"""
ONSET_TOLERANCE = 1e-9
"""relative: a failure at t = k dt exactly starts at step k despite the rounding of k dt"""
NEVER_S = 1e12
"""the time of a failure that does not happen (``Failures.laid_out``) [s]"""


def _finite(where: str, v, allow_inf: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
        raise ValueError(f"{where} must be a number, got {v!r}")
    if not allow_inf and not math.isfinite(v):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _nominal_tau() -> float:
    return Actuators().time_constant_s


@dataclass(frozen=True)
class SurfaceFailure:
    """A failure of one control surface (see the module docstring)."""

    surface: str
    """"elevator", "aileron" or "rudder" """
    kind: str
    """"loss", "stuck", "float" or "slow" (compile-time)"""
    time_s: float = 0.0
    """when it happens [s]"""
    loss_rel: float = 1.0
    """loss: the fraction of the surface's aerodynamic increment lost (1: the surface is lost)"""
    position_rad: float | None = None
    """stuck: the position it holds [rad]; None: where it is at the failure (compile-time
    choice between the two)"""
    rate_limit_rel: float = 1.0
    """slow: the fraction of its rate limit that remains"""
    bandwidth_rel: float = 1.0
    """slow: the fraction of its bandwidth (1 / time constant) that remains"""
    float_tau_s: float = field(default_factory=_nominal_tau)
    """float: time constant of the surface trailing into the flow [s] (default: the actuator's)"""

    def __post_init__(self) -> None:
        where = f"failure of the {self.surface}"
        if self.surface not in SURFACES:
            raise ValueError(
                f"failure surface must be one of {', '.join(SURFACES)}, got {self.surface!r}"
            )
        if self.kind not in SURFACE_KINDS:
            raise ValueError(
                f"{where}: kind must be one of {', '.join(SURFACE_KINDS)}, got {self.kind!r}"
            )
        if _finite(f"{where}: time_s", self.time_s) < 0:
            raise ValueError(f"{where}: time_s = {self.time_s} must be >= 0")
        if not 0.0 <= _finite(f"{where}: loss_rel", self.loss_rel) <= 1.0:
            raise ValueError(f"{where}: loss_rel = {self.loss_rel} must lie in [0, 1]")
        for name in ("rate_limit_rel", "bandwidth_rel"):
            v = _finite(f"{where}: {name}", getattr(self, name))
            if not 0.0 < v <= 1.0:
                raise ValueError(f"{where}: {name} = {v} must lie in (0, 1]")
        if not _finite(f"{where}: float_tau_s", self.float_tau_s) > 0:
            raise ValueError(f"{where}: float_tau_s = {self.float_tau_s} must be positive")
        if self.position_rad is not None:
            lim = surface_limits_rad()[SURFACES.index(self.surface)]
            p = _finite(f"{where}: position", self.position_rad)
            if abs(p) > lim:
                raise ValueError(
                    f"{where}: the stuck position {math.degrees(p):g} deg is beyond the "
                    f"surface's limit of {math.degrees(lim):g} deg"
                )

    @property
    def index(self) -> int:
        return SURFACES.index(self.surface)

    @property
    def latched(self) -> bool:
        """stuck where it is: the position must be remembered (without actuators)"""
        return self.kind == "stuck" and self.position_rad is None

    def vector(self) -> tuple[float, float, float]:
        """[time_s, a, b]: loss (loss_rel, 0), stuck (position or 0, 0), float (float_tau_s, 0),
        slow (rate_limit_rel, bandwidth_rel)."""
        a, b = {
            "loss": (self.loss_rel, 0.0),
            "stuck": (self.position_rad or 0.0, 0.0),
            "float": (self.float_tau_s, 0.0),
            "slow": (self.rate_limit_rel, self.bandwidth_rel),
        }[self.kind]
        return (float(self.time_s), float(a), float(b))

    def structure(self) -> SurfaceFailure:
        return SurfaceFailure(
            self.surface, self.kind, position_rad=None if self.position_rad is None else 0.0
        )


@dataclass(frozen=True)
class SensorFault:
    """A fault of one measured channel (see the module docstring)."""

    channel: str
    """a name of ``SENSOR_CHANNELS`` ("q", "alpha", "vt", "elevator", ...)"""
    kind: str
    """"bias", "stuck" or "dropout" (compile-time)"""
    time_s: float = 0.0
    """when it happens [s]"""
    bias: float = 0.0
    """bias: the offset added, SI units of the channel (rad, rad/s, ft/s, ...)"""
    duration_s: float = math.inf
    """dropout: how long the channel reads zero [s]"""

    def __post_init__(self) -> None:
        where = f"fault of the {self.channel} sensor"
        if self.channel not in SENSOR_CHANNELS:
            raise ValueError(
                f"sensor fault channel must be one of {', '.join(SENSOR_CHANNELS)},"
                f" got {self.channel!r}"
            )
        if self.kind not in SENSOR_KINDS:
            raise ValueError(
                f"{where}: kind must be one of {', '.join(SENSOR_KINDS)}, got {self.kind!r}"
            )
        if _finite(f"{where}: time_s", self.time_s) < 0:
            raise ValueError(f"{where}: time_s = {self.time_s} must be >= 0")
        _finite(f"{where}: bias", self.bias)
        if not _finite(f"{where}: duration_s", self.duration_s, allow_inf=True) > 0:
            raise ValueError(f"{where}: duration_s = {self.duration_s} must be positive")

    @property
    def index(self) -> int:
        return SENSOR_CHANNELS.index(self.channel)

    def vector(self) -> tuple[float, float, float]:
        """[time_s, bias, duration_s]"""
        return (float(self.time_s), float(self.bias), float(self.duration_s))

    def structure(self) -> SensorFault:
        return SensorFault(self.channel, self.kind)


@dataclass(frozen=True)
class Failures:
    """Every failure of a run: named surface failures (one per surface at most) and named
    sensor faults, in the order of their run parameters."""

    surfaces: tuple[tuple[str, SurfaceFailure], ...] = ()
    sensors: tuple[tuple[str, SensorFault], ...] = ()

    def __post_init__(self) -> None:
        hit = [f.surface for _, f in self.surfaces]
        twice = sorted({s for s in hit if hit.count(s) > 1})
        if twice:
            raise ValueError(f"the {twice[0]} has two failures: give one per surface")
        names = [n for n, _ in (*self.surfaces, *self.sensors)]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"two failures are named {dup[0]!r}")

    def __bool__(self) -> bool:
        return bool(self.surfaces or self.sensors)

    @property
    def size(self) -> int:
        """run parameters of every failure"""
        return N_FAILURE_PARAMS * (len(self.surfaces) + len(self.sensors))

    def vector(self) -> np.ndarray:
        parts = [f.vector() for _, f in self.surfaces] + [f.vector() for _, f in self.sensors]
        return np.array([v for p in parts for v in p], dtype=float)

    def structure(self) -> Failures:
        return Failures(
            tuple((n, f.structure()) for n, f in self.surfaces),
            tuple((n, f.structure()) for n, f in self.sensors),
        )

    def with_vector(self, v) -> Failures:
        """These failures with the numbers of a ``vector()``-ordered ``v``."""
        v = [float(x) for x in v]
        surfaces, sensors, k = [], [], 0
        for n, f in self.surfaces:
            t, a, b = v[k : k + 3]
            k += 3
            changes = {
                "loss": {"loss_rel": a},
                "stuck": {} if f.position_rad is None else {"position_rad": a},
                "float": {"float_tau_s": a},
                "slow": {"rate_limit_rel": a, "bandwidth_rel": b},
            }[f.kind]
            surfaces.append((n, replace(f, time_s=t, **changes)))
        for n, f in self.sensors:
            t, a, b = v[k : k + 3]
            k += 3
            sensors.append((n, replace(f, time_s=t, bias=a, duration_s=b)))
        return Failures(tuple(surfaces), tuple(sensors))

    def laid_out(self, structure: Failures) -> Failures:
        """These failures on the (larger) ``structure``: each of its failures takes the numbers
        of this one's failure of the same surface and kind (sensor faults: channel and kind),
        and the others never happen (``NEVER_S``). ``ValueError`` if one of these has no place
        there."""
        mine_s = {(f.surface, f.kind, f.position_rad is None): f for _, f in self.surfaces}
        mine_f = {(f.channel, f.kind): f for _, f in self.sensors}
        surfaces = []
        for n, f in structure.surfaces:
            own = mine_s.pop((f.surface, f.kind, f.position_rad is None), None)
            surfaces.append((n, own if own is not None else replace(f, time_s=NEVER_S)))
        sensors = []
        for n, f in structure.sensors:
            own = mine_f.pop((f.channel, f.kind), None)
            sensors.append((n, own if own is not None else replace(f, time_s=NEVER_S)))
        if mine_s or mine_f:
            left = [*(f"{s} {k}" for s, k, _ in mine_s), *(f"{c} {k}" for c, k in mine_f)]
            raise ValueError(f"failure {left[0]} has no place in the loop's failures")
        return Failures(tuple(surfaces), tuple(sensors))

    @staticmethod
    def union(many) -> Failures | None:
        """One structure holding every failure of ``many`` (each a ``Failures`` or None): a
        surface failure per surface and kind, a sensor fault per channel and kind; None when
        none has a failure. ``ValueError`` when two ask different things of one surface."""
        surfaces: dict = {}
        sensors: dict = {}
        for fs in many:
            if fs is None:
                continue
            for n, f in fs.surfaces:
                key = f.surface
                s = f.structure()
                if key in surfaces and surfaces[key][1] != s:
                    raise ValueError(f"two failure cases fail the {key} differently")
                surfaces.setdefault(key, (n, s))
            for n, f in fs.sensors:
                sensors.setdefault((f.channel, f.kind), (n, f.structure()))
        if not surfaces and not sensors:
            return None
        names: set = set()
        out_s, out_f = [], []
        for n, f in surfaces.values():
            out_s.append((_fresh(n, names), f))
        for n, f in sensors.values():
            out_f.append((_fresh(n, names), f))
        return Failures(tuple(out_s), tuple(out_f))

    def latches(self, actuators: bool) -> tuple[str, ...]:
        """names of the failures that remember a value (closed-loop states, in order)"""
        out = [n for n, f in self.surfaces if f.latched and not actuators]
        out += [n for n, f in self.sensors if f.kind == "stuck"]
        return tuple(out)

    def needs_actuators(self) -> list[str]:
        return [n for n, f in self.surfaces if f.kind == "slow"]


def _fresh(name: str, taken: set) -> str:
    k, out = 1, name
    while out in taken:
        k += 1
        out = f"{name}-{k}"
    taken.add(out)
    return out


# ----------------------------------------------------------------------------- in the step
def _onset(t, t0):
    return t >= t0 - ONSET_TOLERANCE * (1.0 + ca.fabs(t0))


@dataclass
class FailureState:
    """The failures' symbols at one step: run parameters, the clock and the latched values."""

    failures: Failures
    params: object
    """the failures' run parameters (``Failures.vector`` layout)"""
    t: object
    """time at the start of the step [s]"""
    memory: object
    """the latched values (``Failures.latches`` order)"""
    actuators: bool
    memory_next: dict = field(default_factory=dict)
    """name -> the latch's next value (filled by the functions below)"""

    def _p(self, k: int):
        return self.params[N_FAILURE_PARAMS * k : N_FAILURE_PARAMS * (k + 1)]

    def _latch(self, name: str):
        return self.memory[self.failures.latches(self.actuators).index(name)]

    def surface_items(self):
        for k, (name, f) in enumerate(self.failures.surfaces):
            p = self._p(k)
            yield name, f, _onset(self.t, p[0]), p[1], p[2]

    def sensor_items(self):
        n = len(self.failures.surfaces)
        for k, (name, f) in enumerate(self.failures.sensors):
            p = self._p(n + k)
            yield name, f, _onset(self.t, p[0]), p

    def memory_vector(self):
        names = self.failures.latches(self.actuators)
        return ca.vertcat(*[self.memory_next[n] for n in names]) if names else ca.SX(0, 1)


def surface_loss(fs: FailureState) -> tuple:
    """(elevator, aileron, rudder) lost fractions for ``state_derivative`` (None: intact)."""
    out = [None, None, None]
    for _, f, on, a, _ in fs.surface_items():
        if f.kind == "loss":
            out[f.index] = ca.if_else(on, a, 0.0)
    return tuple(out)


def failed_surfaces(fs: FailureState, surf, air_alpha, air_beta):
    """The positions the plant sees, without actuators: ``surf`` (the commands) with the
    stuck and floating surfaces replaced; the latches of stuck surfaces updated."""
    out = [surf[i] for i in range(3)]
    for name, f, on, a, _ in fs.surface_items():
        i = f.index
        if f.kind == "stuck":
            if f.position_rad is None:
                held = fs._latch(name)
                fs.memory_next[name] = ca.if_else(on, held, surf[i])
            else:
                held = a
            out[i] = ca.if_else(on, held, surf[i])
        elif f.kind == "float":
            out[i] = ca.if_else(on, float_position(i, air_alpha, air_beta), surf[i])
    return ca.vertcat(*out)


def failed_actuators(
    fs: FailureState, act, act_dot, cmd, tau, actuators: Actuators, air_alpha, air_beta
):
    """(positions the plant sees, actuator rates) with actuators: stuck surfaces stop (a given
    position is taken at once), floating ones trail into the flow, slowed ones follow the
    command at their reduced rate limit and bandwidth."""
    pos = [act[i] for i in range(3)]
    rate = [act_dot[i] for i in range(3)]
    for _, f, on, a, b in fs.surface_items():
        i = f.index
        if f.kind == "stuck":
            rate[i] = ca.if_else(on, 0.0, act_dot[i])
            if f.position_rad is not None:
                pos[i] = ca.if_else(on, a, act[i])
        elif f.kind == "float":
            target = float_position(i, air_alpha, air_beta)
            rate[i] = ca.if_else(on, (target - act[i]) / a, act_dot[i])
        elif f.kind == "slow":
            slowed = actuators.surface_rate(
                i, act[i], cmd[i], tau / b, a * actuators.rate_limits_rps[i]
            )
            rate[i] = ca.if_else(on, slowed, act_dot[i])
    return ca.vertcat(*pos), ca.vertcat(*rate)


def stuck_given_reset(fs: FailureState, act_next):
    """The actuator states after the step: a surface stuck at a given position is there."""
    out = [act_next[i] for i in range(3)]
    for _, f, on, a, _ in fs.surface_items():
        if f.kind == "stuck" and f.position_rad is not None:
            out[f.index] = ca.if_else(on, a, act_next[f.index])
    return ca.vertcat(*out)


def float_position(i: int, air_alpha, air_beta):
    """Where a floating surface trails (module docstring), within its position limits."""
    lim = surface_limits_rad()[i]
    target = (-air_alpha, 0.0 * air_alpha, air_beta)[i]
    return ca.fmin(ca.fmax(target, -lim), lim)


def faulty_measurement(fs: FailureState, y):
    """The measured vector ``y`` (``SENSOR_CHANNELS``) with the sensor faults applied; the
    latches of stuck sensors updated."""
    out = [y[i] for i in range(y.numel())]
    for name, f, on, p in fs.sensor_items():
        i = f.index
        if f.kind == "bias":
            out[i] = out[i] + ca.if_else(on, p[1], 0.0)
        elif f.kind == "stuck":
            held = ca.if_else(on, fs._latch(name), out[i])
            fs.memory_next[name] = held
            out[i] = held
        else:
            lost = ca.logic_and(on, fs.t < p[0] + p[2])
            out[i] = ca.if_else(lost, 0.0, out[i])
    return ca.vertcat(*out)


def initial_latches(failures: Failures, actuators: bool, x0, surfaces0) -> np.ndarray:
    """The latches at t = 0: a stuck surface's latch holds the initial position, a stuck
    sensor's the initial (fault-free, noise-free) reading."""
    truth = np.concatenate([np.asarray(x0, float), np.asarray(surfaces0, float)])
    out = []
    for name in failures.latches(actuators):
        f = dict(failures.surfaces).get(name)
        if f is not None:
            out.append(float(surfaces0[f.index]))
        else:
            out.append(float(truth[dict(failures.sensors)[name].index]))
    return np.array(out, dtype=float)


__all__ = [
    "N_FAILURE_PARAMS",
    "SENSOR_CHANNELS",
    "SENSOR_KINDS",
    "SURFACES",
    "SURFACE_KINDS",
    "FailureState",
    "Failures",
    "SensorFault",
    "SurfaceFailure",
    "failed_actuators",
    "failed_surfaces",
    "faulty_measurement",
    "float_position",
    "initial_latches",
    "stuck_given_reset",
    "surface_loss",
]
