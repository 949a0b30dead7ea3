"""One closed-loop step (plant + command filter + controller + autothrottle), as CasADi SX.

Closed-loop state, in order (see ``Layout``):
    plant x (13 on the flat Earth; the round-Earth state otherwise, ``flightctl.sim.plants``)
    | actuator positions (3, with actuators) | filter state (9: per channel
    [x1d, x1d_dot, x1d_ddot], channels alpha, beta, phi) | controller state (its
    ``state_size()``) | autothrottle integral (1) | last surface command (3) | held throttle (1)
    | control phase (1) | sensor memory (with sensors) | failures' latched values (with
    failures that hold a value) | a learned policy's held residual (3) and plant steps flown
    (1) (with a ``Controller.residual_policy``)

Per-run numbers are inputs, never baked-in constants, so one compilation serves a whole campaign:
the per-step inputs (``step_input_rows``: the commands r_k, then, when the loop has them, the
sensors' standard normals, the gusts and the clock of the failures) and the run parameters
(``RunParams``: airspeed reference, trim throttle, the 13 modeling-error factors and the force
model's 4, plant mass/inertia/c.g., actuator lag and effectiveness, the sensors' levels, the
wind, the failures' numbers, and every gain of the loop: the controller's, the command filter's
omega and zeta, the autothrottle's). Only structure is compile-time: the controller's type and
options, the actuators on or off, the control mode, the step, the sensors' delay and filter, the
wind's shear profile, whether gusts blow (turbulence or discrete gusts: ``gusting``) and which
failures of which kind can happen.

The air mass: the plant's vt, alpha, beta are relative to the mean wind (``flightctl.model.
dynamics``; over the round Earth the 13-state vector's, its raw states being inertial:
``flightctl.sim.plants.RoundPlant``); the gusts of a step (held over it) act on the
aerodynamics, and the controller's air-data channels (vt, alpha, beta) read the local flow,
gusts included, as vanes and pitot tubes do, while its rate gyros read the body rates. A
loop with wind or gusts has six more outputs (``AIR_OUTPUTS``: the air mass's velocity at the
aircraft and the air data).

Control is either continuous (the controller inside every RK4 stage, its state integrated with
the plant) or sampled-data (controller evaluated at the start of each control period and held,
zero-order hold; its state advanced by ``Controller.sampled_increment``, forward Euler by default).
The command filter is propagated exactly (zero-order hold on r) at the RK4 stage times.

A controller with a learned residual policy (``Controller.residual_policy``,
``flightctl.control.policy``) has the policy evaluated by the loop, not by its law: at every
agent's step (the policy's ``agent_steps`` plant steps, counted from the run's start) the loop
computes the observation of ``flightctl.sim.observation`` (the environments' own, with the
run's length as a run parameter for its time fraction) and holds the residual until the next;
the residual is added to the law's command where an environment adds its action. The control
period cannot hold it: it decimates the base law too, which an environment runs every control
period whatever its agent's step, so the held residual and the step count are states of their
own (``Layout.policy``), zero-order held like the surface command.

The loop knows no controller by name: it calls the ``Controller`` interface. It knows no plant
either: it calls the plant interface of ``flightctl.sim.plants`` (rates of the raw state, and
the 13-state equivalent the controller, the sensors and the checks read).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
from flightctl.control.autothrottle import Autothrottle, autothrottle_law
from flightctl.control.backstepping import Backstepping
from flightctl.control.base import ControlContext, Controller, ControlOutput, Reference
from flightctl.control.command_filter import CommandFilter
from flightctl.control.gains import check_gain
from flightctl.control.guidance import GAIN_PREFIX as GUIDANCE_PREFIX
from flightctl.control.guidance import Guidance, guidance_commands
from flightctl.control.registry import make as make_controller
from flightctl.control.schedule import GainSchedule, from_flat, is_schedule_name, scheduled_gains
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.aero.base import AeroModel
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import F16, AirMotion, air_relative
from flightctl.model.gust import Gust
from flightctl.model.round_earth import dcm_from_euler
from flightctl.model.state import NX, X
from flightctl.model.turbulence import Turbulence
from flightctl.model.wind import N_WIND_PARAMS, Wind, wind_ned
from flightctl.sim import faults
from flightctl.sim.faults import Failures, FailureState
from flightctl.sim.modes import ControlMode, SpeedMode
from flightctl.sim.observation import OBS_NAMES, OBS_SCALES, observation
from flightctl.sim.plants import (
    PlantKind,
    Site,
    nominal_params,
    plant_aero_of,
    plant_interface,
    plant_state_size,
    round_atmosphere,
    truth_of,
)
from flightctl.sim.sensors import (
    N_MEASURED,
    N_SENSOR_PARAMS,
    SensorLevels,
    Sensors,
    initial_memory,
    measure,
)

N_SURFACES = 3
"""elevator, aileron, rudder"""
N_FORCE_FACTORS = 4
"""the controller's force-model errors: Cx, Cy, Cz and thrust"""
N_CHANNELS = 3
"""tracked channels alpha, beta, phi"""
N_FILTER = 3 * N_CHANNELS
"""command-filter states: [x1d, x1d_dot, x1d_ddot] per channel"""
FILTER_GAINS = ("filter_omega_rps", "filter_zeta")
"""the command filter's gains as named in a loop's gain vector"""
AUTOTHROTTLE_GAINS = ("autothrottle_kp_per_fps", "autothrottle_ki_per_fps_s")
"""the autothrottle's gains as named in a loop's gain vector"""


@dataclass(frozen=True)
class ClosedLoopConfig:
    """A closed loop: its structure (what changes the compiled function) and its gains (inputs
    of the compiled function: any gains share one compilation, see ``structure``)."""

    controller: Controller = field(default_factory=Backstepping)
    """the controller (``flightctl.control.registry``); a registered name is parsed once"""
    plant_aero: AeroModel = field(default_factory=MorelliAero)
    """the truth's aerodynamics (Morelli; TableAero for a realistic mismatch)"""
    model_aero: AeroModel = field(default_factory=MorelliAero)
    """the controller's aerodynamics (the paper's: Morelli) before the run's modeling error,
    which the loop applies (``with_moment_error``) before the law sees the model"""
    atmosphere: object = field(default_factory=US1976)
    """density model of truth and controller"""
    command_filter: CommandFilter = field(default_factory=CommandFilter)
    """the reference filter (its omega and zeta are gains of the run)"""
    speed_mode: SpeedMode = SpeedMode.AUTOTHROTTLE
    """how airspeed is held"""
    autothrottle: Autothrottle = field(default_factory=Autothrottle)
    """the autothrottle's gains (used with ``SpeedMode.AUTOTHROTTLE``)"""
    actuators: Actuators | None = None
    """first-order surface actuators with limits; None: surfaces follow the command"""
    dt_s: float = 0.005
    """RK4 step [s]"""
    control_mode: ControlMode = ControlMode.SAMPLED
    """sampled: controller at the start of each control period, held (ZOH); continuous:
    inside every RK4 stage"""
    control_period_steps: int = 1
    """sampled mode: the controller runs every this many RK4 steps (zero-order hold between)"""
    clip_surfaces: bool = True
    """saturate surface commands at the position limits (a safety net)"""
    sensors: Sensors | None = None
    """sensors between plant and controller (noise, bias, delay, filter); None: the controller
    reads the plant's state exactly"""
    sensor_levels: SensorLevels = field(default_factory=SensorLevels)
    """the sensors' noise levels, biases and filter time constant (run inputs, like gains)"""
    plant: PlantKind = PlantKind.FLAT
    """the truth's equations of motion and vehicle (``flightctl.sim.plants``)"""
    site: Site = field(default_factory=Site)
    """where a round-Earth flight starts (ignored on the flat Earth)"""
    surface_residual: bool = False
    """a per-step input of three rows (``step_input_rows()["residual"]``, [de, da, dr] [rad])
    added to the controller's surface command before the position clip: the action of a
    residual reinforcement-learning policy (``flightctl.envs``); zeros fly the controller
    alone, number for number"""
    wind: Wind | None = None
    """the air mass's mean motion (its shear profile is structure, its numbers run inputs);
    None: still air"""
    turbulence: Turbulence | None = None
    """Dryden turbulence (drawn per run from its seed: per-step inputs); None: none"""
    gusts: tuple[Gust, ...] = ()
    """discrete 1-cosine gusts (per-step inputs, added to the turbulence)"""
    failures: Failures | None = None
    """failures at a time (which and of what kind is structure, the numbers run inputs)"""
    guidance: Guidance | None = None
    """outer loops between the mission commands and the command filter
    (``flightctl.control.guidance``); None: the scenario's angle commands go to the filter"""
    schedule: GainSchedule | None = None
    """controller gains scheduled over the measured dynamic pressure (and Mach)
    (``flightctl.control.schedule``); None: fixed gains"""

    def __post_init__(self) -> None:
        if isinstance(self.controller, str):
            object.__setattr__(self, "controller", make_controller(self.controller))
        if not isinstance(self.controller, Controller):
            raise ValueError(f"controller must be a Controller, got {self.controller!r}")
        object.__setattr__(self, "plant", PlantKind.parse(self.plant, "plant"))
        if not isinstance(self.site, Site):
            raise ValueError(f"site must be a Site, got {self.site!r}")
        if self.plant is not PlantKind.FLAT:
            object.__setattr__(self, "plant_aero", plant_aero_of(self.plant, self.plant_aero))
            object.__setattr__(self, "atmosphere", round_atmosphere(self.atmosphere))
        elif self.site != Site():
            object.__setattr__(self, "site", Site())  # one compiled function for the flat Earth
        if self.controller.requires_navigation and self.plant is PlantKind.FLAT:
            raise ValueError(
                f"controller {self.controller.name} navigates by latitude and longitude and "
                "needs a round-Earth plant (plant round-earth or nesc)"
            )
        if self.controller.requires_actuators and self.actuators is None:
            raise ValueError(
                f"controller {self.controller.name} reads the surfaces' positions and needs the "
                "actuator model: turn actuators on (--actuators, plant.actuators = true)"
            )
        object.__setattr__(self, "speed_mode", SpeedMode.parse(self.speed_mode, "speed mode"))
        if self.speed_mode is SpeedMode.CONTROLLER and not self.controller.commands_throttle:
            raise ValueError(
                f"speed mode 'controller' needs a controller that commands the throttle; "
                f"{self.controller.name} does not: use speed mode autothrottle or fixed_throttle"
            )
        if self.speed_mode is SpeedMode.FROZEN_V and self.plant is not PlantKind.FLAT:
            raise ValueError("speed mode frozen_v exists on the flat Earth only (plant flat)")
        object.__setattr__(
            self, "control_mode", ControlMode.parse(self.control_mode, "control mode")
        )
        if (
            isinstance(self.control_period_steps, bool)
            or int(self.control_period_steps) != self.control_period_steps
            or self.control_period_steps < 1
        ):
            raise ValueError("control_period_steps must be a whole number >= 1")
        if self.control_mode is ControlMode.CONTINUOUS and self.control_period_steps != 1:
            raise ValueError(
                "continuous control has no control period: use control_mode "
                "'sampled' for a slower controller"
            )
        if not (self.dt_s > 0 and np.isfinite(self.dt_s)):
            raise ValueError(f"dt_s = {self.dt_s} must be a positive number of seconds")
        self.command_filter.check_step(self.dt_s)
        if self.sensors is not None and self.control_mode is ControlMode.CONTINUOUS:
            raise ValueError(
                "sensors need sampled-data control (a measurement exists at the sample "
                "instants only): use control_mode 'sampled'"
            )
        object.__setattr__(self, "gusts", tuple(self.gusts))
        if any(not isinstance(g, Gust) for g in self.gusts):
            raise ValueError("gusts must be flightctl.model.gust.Gust records")
        if self.failures is not None and not self.failures:
            object.__setattr__(self, "failures", None)
        if self.failures is not None:
            if self.control_mode is ControlMode.CONTINUOUS:
                raise ValueError(
                    "failures need sampled-data control (a failure's latched values exist at "
                    "the sample instants only): use control_mode 'sampled'"
                )
            slow = self.failures.needs_actuators()
            if slow and self.actuators is None:
                raise ValueError(
                    f"failure {slow[0]!r} slows an actuator: turn actuators on "
                    "(--actuators, plant.actuators = true)"
                )
        if self.guidance is not None and not isinstance(self.guidance, Guidance):
            raise ValueError(f"guidance must be a Guidance or None, got {self.guidance!r}")
        if self.schedule is not None:
            self._check_schedule()
        if self.controller.residual_policy() is not None:
            self._check_policy()

    def _check_policy(self) -> None:
        """A learned policy flies the loop it was trained in: the environments' (the flat
        Earth in still air without failures, the alpha, beta, phi commands), at its plant
        step, its agent's step a whole number of control periods, and reads the observation
        it was trained on."""
        policy = self.controller.residual_policy()
        name = self.controller.name
        if self.plant is not PlantKind.FLAT:
            raise ValueError(f"controller {name}: a learned policy flies the flat-Earth plant only")
        if self.air_moving or self.failures is not None or self.guidance is not None:
            raise ValueError(
                f"controller {name}: a learned policy observes what flightctl.envs observes, "
                "still air without failures or outer loops: remove [wind], [turbulence], "
                "[gusts], [failures] and the scenario's loops"
            )
        if self.n_commands:
            raise ValueError(
                f"controller {name}: its base reads its own per-step commands; a learned "
                "policy needs a base that tracks alpha, beta and phi"
            )
        if abs(self.dt_s - policy.dt_s) > 1e-12 * policy.dt_s:
            raise ValueError(
                f"controller {name}: the policy was trained at a step of {policy.dt_s} s, the "
                f"loop's is {self.dt_s} s: fly it at dt_s = {policy.dt_s}"
            )
        if self.control_mode is ControlMode.SAMPLED and (
            policy.agent_steps % self.control_period_steps
        ):
            raise ValueError(
                f"controller {name}: the policy's step of {policy.agent_steps} plant steps is "
                f"not a whole number of control periods of {self.control_period_steps} steps"
            )
        if policy.obs_names != OBS_NAMES or not np.array_equal(policy.obs_scales, OBS_SCALES):
            raise ValueError(
                f"controller {name}: the policy file reads another observation than "
                "flightctl.sim.observation's (its obs_names or obs_scales differ): export it "
                "again from a policy trained on this version"
            )

    def _check_schedule(self) -> None:
        """Every scheduled gain is one of the controller's, every value admissible for it."""
        if not isinstance(self.schedule, GainSchedule):
            raise ValueError(f"schedule must be a GainSchedule or None, got {self.schedule!r}")
        specs = self.controller.gains.specs()
        for g in self.schedule.gains:
            if g not in specs:
                raise ValueError(
                    f"schedule gain {g} is not a gain of controller {self.controller.name!r} "
                    f"(only the controller's gains can be scheduled: {', '.join(specs)})"
                )
            for name, v in zip(self.schedule.value_names(g), self.schedule.table(g).ravel()):
                check_gain(f"gains.{name}", specs[g], float(v))

    @property
    def control_period_s(self) -> float:
        """time between two evaluations of the controller [s] (the step when continuous)"""
        return self.control_period_steps * self.dt_s

    # -- gains -------------------------------------------------------------------------------
    def gain_names(self) -> tuple[str, ...]:
        """Every gain of the loop, in the order of the run's gain vector: the controller's, the
        filter's, the autothrottle's, then the guidance's and the schedule's when the loop has
        them (a scheduled gain's own entry stays, unread)."""
        return (
            *self.controller.gains.names(),
            *FILTER_GAINS,
            *AUTOTHROTTLE_GAINS,
            *(self.guidance.gain_names() if self.guidance is not None else ()),
            *(self.schedule.names() if self.schedule is not None else ()),
        )

    def gain_vector(self) -> np.ndarray:
        """The loop's gains as the compiled run takes them (``gain_names`` order)."""
        return np.concatenate(
            [
                self.controller.gains.vector(),
                self.command_filter.vector(),
                self.autothrottle.vector(),
                self.guidance.gains.vector() if self.guidance is not None else [],
                self.schedule.vector() if self.schedule is not None else [],
            ]
        )

    def gains(self) -> dict[str, float]:
        """gain name -> value."""
        return dict(zip(self.gain_names(), self.gain_vector().tolist(), strict=True))

    def with_gains(self, values) -> ClosedLoopConfig:
        """A copy with some gains replaced ({name: value}); unknown names are an error that
        lists the loop's gains, out-of-range values an error naming the gain."""
        values = dict(values)
        sched = {k: v for k, v in values.items() if is_schedule_name(k)}
        values = {k: v for k, v in values.items() if k not in sched}
        unknown = [k for k in values if k not in self.gain_names()]
        if unknown:
            raise ValueError(
                f"unknown gain(s) {', '.join(unknown)} for controller "
                f"{self.controller.name!r}; accepted: {', '.join(self.gain_names())}"
            )
        ctrl = {k: v for k, v in values.items() if k in self.controller.gains.names()}
        filt = {k[len("filter_") :]: v for k, v in values.items() if k in FILTER_GAINS}
        thr = {k[len("autothrottle_") :]: v for k, v in values.items() if k in AUTOTHROTTLE_GAINS}
        guid = {
            k[len(GUIDANCE_PREFIX) :]: v
            for k, v in values.items()
            if self.guidance is not None and k in self.guidance.gain_names()
        }
        schedule = self.schedule
        if sched:
            # a partial change of this schedule's numbers, or a whole (new) schedule
            if schedule is not None and set(sched) <= set(schedule.names()):
                schedule = schedule.updated(sched)
            else:
                schedule = from_flat(sched)
        return replace(
            self,
            controller=self.controller.with_gains(**ctrl),
            command_filter=self.command_filter.updated(filt, prefix="filter_"),
            autothrottle=self.autothrottle.updated(thr, prefix="autothrottle_"),
            guidance=self.guidance.with_gains(guid) if self.guidance is not None else None,
            schedule=schedule,
        )

    def with_gain_vector(self, vector) -> ClosedLoopConfig:
        """A copy with every gain from a vector in ``gain_names`` order (checked)."""
        vector = np.asarray(vector, dtype=float).ravel()
        if vector.size != len(self.gain_names()):
            raise ValueError(f"need {len(self.gain_names())} gains, got {vector.size}")
        return self.with_gains(dict(zip(self.gain_names(), vector.tolist(), strict=True)))

    def structure(self) -> ClosedLoopConfig:
        """This config with every gain at its default: the key of the compiled function."""
        return replace(
            self,
            controller=self.controller.structure(),
            command_filter=CommandFilter(),
            autothrottle=Autothrottle(),
            sensor_levels=SensorLevels(),
            wind=None if self.wind is None else self.wind.structure(),
            turbulence=Turbulence() if self.gusting else None,
            gusts=(),
            failures=None if self.failures is None else self.failures.structure(),
            guidance=self.guidance.structure() if self.guidance is not None else None,
            schedule=self.schedule.structure() if self.schedule is not None else None,
        )

    @property
    def gusting(self) -> bool:
        """gust inputs in every step (turbulence or discrete gusts)"""
        return self.turbulence is not None or bool(self.gusts)

    @property
    def air_moving(self) -> bool:
        """wind or gusts: the air mass moves (``AIR_OUTPUTS`` are recorded)"""
        return self.wind is not None or self.gusting

    def step_input_rows(self) -> dict[str, slice]:
        """The rows of the per-step input: ``commands`` (3), ``controller_commands`` (the
        controller's own, its ``command_names``), ``mission`` (the outer loops' mission
        commands, ``Guidance.mission_names``), ``noise`` (the sensors' standard normals),
        ``gusts`` (u, v, w [ft/s] in body axes, p, q, r [rad/s], held over the step),
        ``clock`` (the step's start time [s], read by the failures only) and ``residual``
        (surface-command residual [rad], ``surface_residual``, last); a loop without them has
        an empty slice there."""
        return _slices(
            (
                ("commands", N_CHANNELS),
                ("controller_commands", self.n_commands),
                ("mission", self.guidance.n_mission if self.guidance is not None else 0),
                ("noise", N_MEASURED if self.sensors is not None else 0),
                ("gusts", N_GUST_ROWS if self.gusting else 0),
                ("clock", 1 if self.failures is not None else 0),
                ("residual", N_SURFACES if self.surface_residual else 0),
            )
        )

    @property
    def n_commands(self) -> int:
        """the controller's own per-step inputs (its ``command_names``)"""
        return len(self.controller.command_names)

    @property
    def n_step_inputs(self) -> int:
        """rows of the per-step input (``step_input_rows``)"""
        return self.step_input_rows()["residual"].stop

    @property
    def n_plant_states(self) -> int:
        """length of the plant's raw state (13 on the flat Earth)"""
        return plant_state_size(self.plant)

    def _truth(self):
        return truth_of(
            self.plant, self.plant_aero, self.atmosphere, nominal_params(self.plant), self.site
        )

    def output_names(self) -> tuple[str, ...]:
        """Per-step outputs of the compiled step, in order."""
        air = AIR_OUTPUTS if self.air_moving else ()
        failed = SURFACE_OUTPUTS if self.failures is not None else ()
        guided = GUIDANCE_OUTPUTS if self.guidance is not None else ()
        flown = FLOWN_AIR_OUTPUTS if self.air_moving else ()
        lost = LOSS_OUTPUTS if self.failures is not None else ()
        return (
            *LOOP_OUTPUTS, *self.controller.diagnostic_names, *air, *failed, *guided, *flown,
            *lost,
        )  # fmt: skip


PLANT_PARAM_NAMES = (
    "mass_slug",
    "ixx_slug_ft2",
    "iyy_slug_ft2",
    "izz_slug_ft2",
    "ixz_slug_ft2",
    "xcg",
)
"""the truth's parameters a run can perturb, in the order of the run's plant parameters"""


def nominal_plant_params(plant: PlantKind = PlantKind.FLAT) -> tuple:
    """(mass, Ixx, Iyy, Izz, Ixz, xcg) of the nominal truth of a plant kind."""
    p = nominal_params(plant)
    return tuple(float(getattr(p, n)) for n in PLANT_PARAM_NAMES)


@dataclass(frozen=True)
class RunParams:
    """Numbers of one run that are inputs of the compiled function."""

    v_ref_fps: float
    """airspeed reference of the autothrottle [ft/s]"""
    throttle_trim: float
    """trim throttle (0..1)"""
    gains: tuple
    """every gain of the loop (``ClosedLoopConfig.gain_names`` order)"""
    moment_factors: tuple = (0.0,) * len(MOMENT_COEFFICIENTS)
    """13 relative errors of the controller's moment model (Table 1 order)"""
    plant_params: tuple = ()
    """(mass, Ixx, Iyy, Izz, Ixz, xcg) of the truth; empty: the flat Earth's nominal (a run on
    another plant gives its own, ``nominal_plant_params(plant)``)"""
    actuator_tau_s: float = field(default_factory=lambda: Actuators().time_constant_s)
    """actuator time constant [s] (used with actuators only)"""
    effectiveness: tuple = (1.0, 1.0, 1.0)
    """multipliers of the truth's (elevator, aileron, rudder) effectiveness"""
    sensor_levels: tuple = ()
    """``SensorLevels.vector()`` when the loop has sensors, else empty"""
    force_factors: tuple = (0.0,) * N_FORCE_FACTORS
    """relative errors of the controller's force model: its Cx, Cy, Cz and thrust (zero: exact,
    as in Table 1; ``flightctl.uncertainty.modeling_error.FORCE_ERRORS``)"""
    wind: tuple = ()
    """``Wind.vector()`` when the loop has wind, else empty"""
    failures: tuple = ()
    """``Failures.vector()`` when the loop has failures, else empty"""
    episode_steps: tuple = ()
    """(the run's length [plant steps],) when the controller has a learned policy (the
    observation's time fraction, ``flightctl.sim.observation``), else empty"""

    def __post_init__(self) -> None:
        for name, want in (
            ("moment_factors", (len(MOMENT_COEFFICIENTS),)),
            ("force_factors", (N_FORCE_FACTORS,)),
            ("plant_params", (0, len(PLANT_PARAM_NAMES))),
            ("effectiveness", (N_SURFACES,)),
        ):
            got = len(getattr(self, name))
            if got not in want:
                raise ValueError(
                    f"RunParams.{name} needs {' or '.join(map(str, want))} values, got {got}"
                )

    def vector(self) -> np.ndarray:
        """The params input of the compiled run (layout ``param_slices``)."""
        plant = self.plant_params or nominal_plant_params()
        return np.concatenate(
            [
                [self.v_ref_fps, self.throttle_trim],
                self.moment_factors,
                plant,
                [self.actuator_tau_s],
                self.effectiveness,
                self.force_factors,
                self.sensor_levels,
                self.wind,
                self.failures,
                self.episode_steps,
                self.gains,
            ]
        ).astype(float)


def _slices(sizes, start: int = 0) -> dict[str, slice]:
    out, i = {}, start
    for name, n in sizes:
        out[name] = slice(i, i + n)
        i += n
    return out


PARAM_SLICES = _slices(
    (
        ("v_ref", 1),
        ("throttle_trim", 1),
        ("moment_factors", 13),
        ("plant_params", len(PLANT_PARAM_NAMES)),
        ("actuator_tau", 1),
        ("effectiveness", N_SURFACES),
        ("force_factors", N_FORCE_FACTORS),
    )
)
"""where each run parameter but the gains sits in the params input of the compiled run"""
N_FIXED_PARAMS = max(sl.stop for sl in PARAM_SLICES.values())
"""run parameters before the gains"""


def param_slices(cfg: ClosedLoopConfig) -> dict[str, slice]:
    """``PARAM_SLICES`` plus ``"sensors"``, ``"wind"``, ``"failures"``, ``"episode"`` (empty
    without them) and ``"gains"``: the layout of a config's params input."""
    tail = _slices(
        (
            ("sensors", N_SENSOR_PARAMS if cfg.sensors is not None else 0),
            ("wind", N_WIND_PARAMS if cfg.wind is not None else 0),
            ("failures", cfg.failures.size if cfg.failures is not None else 0),
            ("episode", 1 if cfg.controller.residual_policy() is not None else 0),
            ("gains", len(cfg.gain_names())),
        ),
        start=N_FIXED_PARAMS,
    )
    return {**PARAM_SLICES, **tail}


def n_run_params(cfg: ClosedLoopConfig) -> int:
    """Size of the params input of a config's compiled run."""
    return param_slices(cfg)["gains"].stop


N_POLICY_STATES = N_SURFACES + 1
"""a learned policy's loop states: its held residual and the plant steps flown"""
N_FILTER_COEFFS = 2 * (N_FILTER // N_CHANNELS) ** 2 + 2 * (N_FILTER // N_CHANNELS)
"""the discretised filter (Phi, Gamma) over half a step and a whole step, appended to the step's
params by the run (computed once per run from the filter's gains)"""


@dataclass(frozen=True)
class Layout:
    """Slices of the closed-loop state."""

    plant: slice
    actuators: slice
    filter: slice
    controller: slice
    """the controller's internal state (network weights, integrators, ...)"""
    integral: slice
    """autothrottle integral"""
    u_last: slice
    throttle_held: slice
    phase: slice
    """steps since the last control sample (sampled-data control)"""
    sensors: slice
    """the sensors' delay register and filter state"""
    failures: slice
    """the failures' latched values (``Failures.latches``)"""
    policy: slice
    """a learned policy's held residual [de, da, dr] [rad] and the plant steps flown (empty
    without ``Controller.residual_policy``)"""
    size: int

    @staticmethod
    def of(cfg: ClosedLoopConfig) -> Layout:
        sl = _slices(
            (
                ("plant", cfg.n_plant_states),
                ("actuators", N_SURFACES if cfg.actuators is not None else 0),
                ("filter", N_FILTER),
                ("controller", cfg.controller.state_size()),
                ("integral", 1),
                ("u_last", N_SURFACES),
                ("throttle_held", 1),
                ("phase", 1),
                ("sensors", cfg.sensors.n_states if cfg.sensors is not None else 0),
                ("failures", len(_latches(cfg))),
                ("policy", N_POLICY_STATES if cfg.controller.residual_policy() else 0),
            )
        )
        return Layout(size=sl["policy"].stop, **sl)


def _latches(cfg: ClosedLoopConfig) -> tuple[str, ...]:
    return () if cfg.failures is None else cfg.failures.latches(cfg.actuators is not None)


LOOP_OUTPUTS = (
    "de_cmd",
    "da_cmd",
    "dr_cmd",
    "throttle",
    "det_g1",
    "g2_ratio",
    "alpha_dot",
    "beta_dot",
    "phi_dot",
)
"""per-step outputs every loop has (the controller's diagnostics follow)"""
AIR_OUTPUTS = (
    "wind_north_fps",
    "wind_east_fps",
    "wind_down_fps",
    "vt_air_fps",
    "alpha_air",
    "beta_air",
)
"""outputs of a loop with wind or gusts, after the diagnostics: the air mass's velocity at the
aircraft, mean wind and gusts (north, east, down) [ft/s], and the airspeed [ft/s], alpha and
beta [rad] relative to it"""
SURFACE_OUTPUTS = ("elevator_position", "aileron_position", "rudder_position")
"""outputs of a loop with failures: the surfaces' positions the plant sees at the start of the
step [rad] (a stuck or floating surface's, not the command; with actuators, a surface stuck at
a given position is there from its first step on, before the actuator's state is)"""
FLOWN_AIR_OUTPUTS = tuple(
    f"flown_{part}_{axis}{unit}"
    for part, axes, unit in (
        ("wind", ("north", "east", "down"), "_fps"),
        ("shear", ("north", "east", "down"), "_per_s"),
        ("gust", ("u", "v", "w"), "_fps"),
        ("gust", ("p", "q", "r"), "_rps"),
    )
    for axis in axes
)
"""outputs of a loop with wind or gusts, after the guidance's: the air mass's motion that the
plant's aerodynamics flew in over the step (``flightctl.model.dynamics.AirMotion.vector``: the
mean wind (north, east, down) [ft/s] and its change per foot of altitude [1/s] at the start of
the step, the step's gusts (u, v, w) in body axes [ft/s] and rates (p, q, r) [rad/s]; zero where
the loop has none), the record the envelope's Nz and roll acceleration are computed with
(``flightctl.metrics.envelope``)"""
LOSS_OUTPUTS = ("elevator_loss", "aileron_loss", "rudder_loss")
"""outputs of a loop with failures, last: the lost fraction of each surface's effectiveness
over the step (``flightctl.sim.faults.surface_loss``; 0: intact)"""
N_GUST_ROWS = 6
"""gust inputs per step: u, v, w [ft/s] (body axes) and p, q, r [rad/s]"""
GUIDANCE_OUTPUTS = ("alpha_command", "beta_command", "phi_command")
"""outputs of a loop with guidance, after the diagnostics: the commands the outer loops gave
the command filter over the step [rad]"""


def _hadamard_ratio(m):
    """|det M| / prod(column norms): 1 for orthogonal columns, 0 when singular."""
    cols = [ca.norm_2(m[:, j]) for j in range(3)]
    return ca.fabs(ca.det(m)) / (cols[0] * cols[1] * cols[2] + 1e-300)


class _Model:
    """The controller's model and the truth plant for a config (SX symbols for run params)."""

    def __init__(self, cfg: ClosedLoopConfig, params):
        self.cfg = cfg
        sl = param_slices(cfg)
        base = nominal_params(PlantKind.FLAT)
        plant_params = params[sl["plant_params"]]
        truth_params = replace(
            nominal_params(cfg.plant),
            **{n: plant_params[i] for i, n in enumerate(PLANT_PARAM_NAMES)},
        )
        self.wind = params[sl["wind"]]
        self.truth = truth_of(cfg.plant, cfg.plant_aero, cfg.atmosphere, truth_params, cfg.site)
        self.plant = plant_interface(self.truth, self.mean_wind if cfg.wind is not None else None)
        """the truth behind the plant interface (``flightctl.sim.plants``)"""
        self.v_ref = params[sl["v_ref"]]
        self.throttle_trim = params[sl["throttle_trim"]]
        # The controller's model: its moment functions in error by the run's factors. The law
        # sees only this model (ControlContext.model), never the exact one.
        forces = params[sl["force_factors"]]
        self.model = with_moment_error(
            F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=base),
            params[sl["moment_factors"]],
            forces[:3],
        )
        self.thrust_scale = 1 + forces[3]
        self.tau = params[sl["actuator_tau"]]
        self.eff = params[sl["effectiveness"]]
        self.failures = params[sl["failures"]]
        gains = params[sl["gains"]]
        n_ctrl = len(cfg.controller.gains.names())
        self.ctrl_gains = type(cfg.controller.gains).symbolic(gains[:n_ctrl])
        self.throttle_gains = Autothrottle.symbolic(gains[n_ctrl + len(FILTER_GAINS) :])
        rest = n_ctrl + len(FILTER_GAINS) + len(AUTOTHROTTLE_GAINS)
        self.guidance_gains = None
        if cfg.guidance is not None:
            self.guidance_gains = type(cfg.guidance.gains).symbolic(gains[rest:])
            rest += len(cfg.guidance.gain_names())
        self.schedule_vector = gains[rest:] if cfg.schedule is not None else None

    def mean_wind(self, alt):
        """the run's mean wind (north, east, down) [ft/s] at altitude ``alt`` [ft]"""
        return wind_ned(self.cfg.wind.shear, self.wind, alt)[0]

    def controller_gains(self, x):
        """The controller's gains at measured state ``x``: the run's, with the scheduled ones
        interpolated at the measured dynamic pressure and Mach."""
        cfg = self.cfg
        if cfg.schedule is None:
            return self.ctrl_gains
        air = self.model.air_data(x[X.VT], x[X.ALT])
        at = scheduled_gains(cfg.schedule, self.schedule_vector, air.qbar, air.mach)
        values = [at.get(n, getattr(self.ctrl_gains, n)) for n in cfg.controller.gains.names()]
        return type(cfg.controller.gains).symbolic(values)


def _context(m: _Model, x, ref, u_last, surfaces, commands=None, nav=None) -> ControlContext:
    """What the controller may read at an instant: ``x`` is the 13-state (measured) vector,
    ``commands`` the controller's own inputs, ``nav`` the round-Earth navigation
    (``ControlContext.navigation``)."""
    # The controller knows the engine model (in error by the run's thrust factor): thrust from
    # the measured power state.
    return ControlContext(
        model=m.model,
        x=x,
        thrust=m.thrust_scale * m.model.thrust(x),
        ref=Reference(*ref),
        u_prev=u_last,
        surfaces=surfaces,
        period_s=m.cfg.control_period_s,
        actuated=m.cfg.actuators is not None,
        commands=commands if m.cfg.n_commands else None,
        navigation=nav,
    )


def _discrete(m: _Model, x, ref, cstate, u_last, surfaces, commands=None, nav=None):
    """The controller's state after its discrete update at the start of a step (None: the
    controller has none)."""
    ctx = _context(m, x, ref, u_last, surfaces, commands, nav)
    new = m.cfg.controller.discrete_update(ctx, cstate, m.controller_gains(x), m.cfg.dt_s)
    if new is None:
        return None
    if new.numel() != cstate.numel():
        raise ValueError(
            f"controller {m.cfg.controller.name!r}: discrete_update returns {new.numel()} "
            f"entries, state_size() is {cstate.numel()}"
        )
    return ca.reshape(new, cstate.numel(), 1)


def _control(
    m: _Model, x, ref, cstate, integral, u_last, surfaces, commands=None, nav=None, residual=None
):
    """(surface command, throttle, controller output, integral rate, diagnostics) at an instant
    (``_context`` says what ``x``, ``commands`` and ``nav`` are; ``residual``: added to the law's
    surface command before the clip)."""
    cfg = m.cfg
    ctx = _context(m, x, ref, u_last, surfaces, commands, nav)
    thrust = ctx.thrust
    out = cfg.controller.law(ctx, cstate, m.controller_gains(x))
    out = _checked(cfg.controller, out)
    u = out.u if residual is None else out.u + residual
    if cfg.clip_surfaces:
        lim = surface_limits_rad()
        u = ca.vertcat(*[ca.fmin(ca.fmax(u[i], -lim[i]), lim[i]) for i in range(N_SURFACES)])
    if cfg.speed_mode is SpeedMode.AUTOTHROTTLE:
        throttle, int_dot = autothrottle_law(
            m.throttle_gains, m.v_ref, x[X.VT], integral, m.throttle_trim
        )
    elif cfg.speed_mode is SpeedMode.CONTROLLER:
        throttle, int_dot = ca.fmin(ca.fmax(out.throttle, 0.0), 1.0), ca.SX(0.0)
    else:
        throttle, int_dot = m.throttle_trim, ca.SX(0.0)
    # Lemma 1 and Assumption 6 monitors: the model's g1 and (modeled) g2 at the measured state.
    split = split_terms(m.model, x, thrust)
    diag = ca.vertcat(
        ca.det(split.g1),
        _hadamard_ratio(split.g2),
        *[out.diagnostics[n] for n in cfg.controller.diagnostic_names],
    )
    return u, throttle, out, int_dot, diag


def _checked(ctrl: Controller, out: ControlOutput) -> ControlOutput:
    """The law's output with its shapes checked against the controller's declarations."""
    name = ctrl.name
    if not hasattr(out.u, "shape") or tuple(out.u.shape) != (N_SURFACES, 1):
        raise ValueError(f"controller {name!r}: law must return u of shape 3x1")
    if ctrl.commands_throttle and (
        out.throttle is None or not hasattr(out.throttle, "numel") or out.throttle.numel() != 1
    ):
        raise ValueError(f"controller {name!r}: commands the throttle but returns no scalar")
    rate = out.state_rate if out.state_rate is not None else ca.SX(0, 1)
    if rate.numel() != ctrl.state_size():
        raise ValueError(
            f"controller {name!r}: state_rate has {rate.numel()} entries, "
            f"state_size() is {ctrl.state_size()}"
        )
    diags = out.diagnostics or {}
    if set(diags) != set(ctrl.diagnostic_names):
        raise ValueError(
            f"controller {name!r}: law reports diagnostics {sorted(diags)}, "
            f"declared {list(ctrl.diagnostic_names)}"
        )
    return replace(out, state_rate=ca.reshape(rate, rate.numel(), 1), diagnostics=diags)


def _air_motion(m: _Model, alt, gust) -> AirMotion | None:
    """The air mass's motion at altitude ``alt`` [ft] with the step's gusts (None: still
    air)."""
    cfg = m.cfg
    if not cfg.air_moving:
        return None
    wind = shear = None
    if cfg.wind is not None:
        wind, shear = wind_ned(cfg.wind.shear, m.wind, alt)
        if cfg.wind.shear.value == "none":
            shear = None
    return AirMotion(
        wind_ned=wind,
        wind_ned_per_ft=shear,
        gust_body=None if gust is None else gust[:3],
        gust_rates=None if gust is None else gust[3:],
    )


def _sensed(m: _Model, x, gust):
    """The state as the controller's sensors see it: with gusts, the air-data channels read the
    local flow (vanes and pitot), the others the state."""
    if gust is None:
        return x
    vt, alpha, beta, *_ = air_relative(x, _air_motion(m, x[X.ALT], gust))
    seen = ca.SX(x)
    seen[X.VT], seen[X.ALPHA], seen[X.BETA] = vt, alpha, beta
    return seen


def _surfaces(m: _Model, x, act, u_cmd, air, fs: FailureState | None, throttle=None):
    """(the surfaces' positions the plant sees, the actuators' rates) for a held command, with
    the failures of ``fs`` (``x`` the plant's raw state, ``throttle`` the one applied)."""
    cfg = m.cfg
    if fs is not None:
        # a floating surface trails in the flow of the 13-state vector (the raw state itself
        # on the flat Earth)
        _, air_alpha, air_beta, *_ = air_relative(m.plant.measured(x, throttle), air)
    if cfg.actuators is not None:
        act_dot = cfg.actuators.rates(act, u_cmd, m.tau)
        if fs is None:
            return act, act_dot
        return faults.failed_actuators(
            fs, act, act_dot, u_cmd, m.tau, cfg.actuators, air_alpha, air_beta
        )
    if fs is None:
        return u_cmd, ca.SX(0, 1)
    return faults.failed_surfaces(fs, u_cmd, air_alpha, air_beta), ca.SX(0, 1)


def _plant_rates(m: _Model, x, act, u_cmd, throttle, gust=None, fs: FailureState | None = None):
    """d/dt of the plant and actuator states for a surface command held constant, in the
    step's gusts and with the failures of ``fs``."""
    cfg = m.cfg
    air = _air_motion(m, m.plant.altitude(x), gust)
    surf, act_dot = _surfaces(m, x, act, u_cmd, air, fs, throttle)
    u_plant = ca.vertcat(throttle, m.eff[0] * surf[0], m.eff[1] * surf[1], m.eff[2] * surf[2])
    loss = faults.surface_loss(fs) if fs is not None else None
    if air is None and loss is None:
        xdot = m.plant.derivative(x, u_plant)
    else:
        xdot = m.plant.derivative(x, u_plant, air, loss)
    if cfg.speed_mode is SpeedMode.FROZEN_V:
        xdot[X.VT] = 0.0
    return xdot, act_dot


def filter_coefficients(cfg: ClosedLoopConfig, params):
    """The filter's (Phi, Gamma) over dt/2 and dt from the gains in ``params``, flattened
    (the tail the run appends to each step's params)."""
    gains = params[param_slices(cfg)["gains"]]
    n_ctrl = len(cfg.controller.gains.names())
    omega, zeta = gains[n_ctrl], gains[n_ctrl + 1]
    parts = []
    for dt in (cfg.dt_s / 2, cfg.dt_s):
        phi, gam = CommandFilter.discretize_expr(omega, zeta, dt)
        parts += [ca.vec(phi), gam]
    return ca.vertcat(*parts)


def build_step(cfg: ClosedLoopConfig, sample: bool | None = None) -> ca.Function:
    """``step(z, r, params_ext) -> (z_next, outputs)``: one RK4 step of ``dt_s``.

    ``params_ext`` is the run's params followed by ``filter_coefficients`` (``run_step`` below
    wraps this for callers that have only the params).

    Sampled-data control with a control period of several steps: ``sample`` None decides from
    the control phase in ``z`` whether the step is a sample instant (both branches computed);
    True or False builds the step of a sample instant (``closed_loop_sample_step``) or of a step
    in between (``closed_loop_hold_step``: no new control, no update of the controller's state;
    its diagnostics are still evaluated), for a caller that reads the phase itself. Each is the
    step of None at such a step, number for number."""
    lay = Layout.of(cfg)
    name = "closed_loop_step"
    n_hold = cfg.control_period_steps
    if sample is not None:
        if cfg.control_mode is not ControlMode.SAMPLED or n_hold < 2:
            raise ValueError("only sampled-data control with a period of 2+ steps has holds")
        name = "closed_loop_sample_step" if sample else "closed_loop_hold_step"
    z_in = ca.SX.sym("z", lay.size)
    z = z_in
    r_in = ca.SX.sym("r", cfg.n_step_inputs)
    rows = cfg.step_input_rows()
    r = r_in[rows["commands"]]
    residual = r_in[rows["residual"]] if cfg.surface_residual else None
    policy = cfg.controller.residual_policy()
    gust = r_in[rows["gusts"]] if cfg.gusting else None
    n_p = n_run_params(cfg)
    params_ext = ca.SX.sym("params", n_p + N_FILTER_COEFFS)
    params = params_ext[:n_p]
    coeffs = params_ext[n_p:]
    m = _Model(cfg, params)
    dt = cfg.dt_s
    fs = None
    if cfg.failures is not None:
        fs = FailureState(
            cfg.failures,
            m.failures,
            r_in[rows["clock"]][0],
            z[lay.failures],
            cfg.actuators is not None,
        )

    # What the loop measures at the start of the step: the state (or the sensors' reading of
    # it) and the surfaces' positions; the guidance and a sampled controller read it.
    u_last = z[lay.u_last]
    cmd_in = r_in[rows["controller_commands"]]
    noise_in = r_in[rows["noise"]]
    # the 13-state vector (air-relative where the air moves)
    x_seen = _sensed(m, m.plant.measured(z[lay.plant], z[lay.throttle_held]), gust)
    surfaces_seen = z[lay.actuators] if cfg.actuators is not None else u_last
    if cfg.sensors is not None:
        y, memory_next = measure(
            cfg.sensors,
            params[param_slices(cfg)["sensors"]],
            dt,
            ca.vertcat(x_seen, surfaces_seen),
            noise_in,
            z[lay.sensors],
        )
        x_seen, surfaces_seen = y[:NX], y[NX:]
    if fs is not None and cfg.failures.sensors:
        y = faults.faulty_measurement(fs, ca.vertcat(x_seen, surfaces_seen))
        x_seen, surfaces_seen = y[:NX], y[NX:]
    if cfg.guidance is not None:
        # the outer loops turn the mission into the filter's commands, held over the step
        r = guidance_commands(
            cfg.guidance, m.guidance_gains, m.model, x_seen, surfaces_seen,
            r_in[rows["mission"]], r, z[lay.filter.start],
        )  # fmt: skip

    k = N_FILTER // N_CHANNELS
    phi_h, gam_h = ca.reshape(coeffs[: k * k], k, k), coeffs[k * k : k * k + k]
    off = k * k + k
    phi_f, gam_f = ca.reshape(coeffs[off : off + k * k], k, k), coeffs[off + k * k :]
    xf = ca.reshape(z[lay.filter], k, N_CHANNELS)  # column j = channel j's [x, x_dot, x_ddot]

    def filter_at(phi, gam):
        return phi @ xf + gam @ r.T

    filt = {0: xf, 1: filter_at(phi_h, gam_h), 2: filter_at(phi_f, gam_f)}

    def ref_of(f):
        return (f[0, :].T, f[1, :].T, f[2, :].T)

    def discrete(x_seen, surfaces, nav):
        # The controller's discrete update (a hybrid automaton's mode) from the state at the
        # start of the step, before anything else of the step reads the controller's state.
        new = _discrete(
            m, x_seen, ref_of(filt[0]), z[lay.controller], u_last, surfaces, cmd_in, nav
        )
        if new is None:
            return z
        return ca.vertcat(z[: lay.controller.start], new, z[lay.controller.stop :])

    no_filter_rate = ca.SX.zeros(N_FILTER)
    no_hold_rate = ca.SX.zeros(lay.sensors.start - lay.u_last.start)
    no_sensor_rate = ca.SX.zeros(lay.size - lay.sensors.start)
    if policy is not None:
        # the policy's residual: new at its agent's sample instants, held in between
        flown = z[lay.policy][N_SURFACES]
        clock = ca.vertcat(flown, params[param_slices(cfg)["episode"]])
        obs = observation(cfg, lay, param_slices(cfg), z, r_in, noise_in, params_ext, clock)
        held_residual = ca.if_else(
            ca.fmod(flown, policy.agent_steps) == 0,
            policy.residual_expr(obs),
            z[lay.policy][:N_SURFACES],
        )
        residual = held_residual if residual is None else residual + held_residual

    def seen(x_raw, zz):
        """the 13-state vector of the plant's raw state (the state itself on the flat Earth)"""
        return m.plant.measured(x_raw, zz[lay.throttle_held])

    def rates(zz, stage, held=None):
        x = zz[lay.plant]
        act = zz[lay.actuators]
        if held is None:
            u, thr, out, int_dot, diag = _control(
                m,
                _sensed(m, seen(x, zz), gust),
                ref_of(filt[stage]),
                zz[lay.controller],
                zz[lay.integral],
                u_last,
                act if cfg.actuators is not None else u_last,
                cmd_in,
                m.plant.navigation(x),
                residual=residual,
            )
        else:
            u, thr, out, int_dot, diag = held
        xdot, act_dot = _plant_rates(m, x, act, u, thr, gust, fs)
        parts = [
            xdot,
            act_dot,
            no_filter_rate,
            out.state_rate,
            int_dot,
            no_hold_rate,
            no_sensor_rate,
        ]
        return ca.vertcat(*parts), (u, thr, diag, xdot)

    if cfg.control_mode is ControlMode.CONTINUOUS:
        z = discrete(
            _sensed(m, seen(z[lay.plant], z), gust),
            z[lay.actuators] if cfg.actuators is not None else u_last,
            m.plant.navigation(z[lay.plant]),
        )
        k1, info = rates(z, 0)
        k2, _ = rates(z + dt / 2 * k1, 1)
        k3, _ = rates(z + dt / 2 * k2, 1)
        k4, _ = rates(z + dt * k3, 2)
        z_next = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    else:
        # Sampled data: a new control every ``control_period_steps`` steps, held in between.
        phase = z[lay.phase]
        # A known phase (a controller every step samples every step) is a constant condition:
        # it folds the branch not taken away (adaptive law: 4 % of the step's instructions at
        # every step, 30 % between samples; x + 0 is x, so the same numbers).
        if sample is None:
            sample = phase < 0.5 if n_hold > 1 else ca.SX(1.0)
        else:
            sample = ca.SX(1.0 if sample else 0.0)
        cstate = z[lay.controller]
        z = discrete(x_seen, surfaces_seen, m.plant.navigation(z[lay.plant]))
        cstate = z[lay.controller]
        u_new, thr_new, out_h, int_dot_h, diag_h = _control(
            m,
            x_seen,
            ref_of(filt[0]),
            cstate,
            z[lay.integral],
            u_last,
            surfaces_seen,
            cmd_in,
            m.plant.navigation(z[lay.plant]),
            residual=residual,
        )
        u_h = ca.if_else(sample, u_new, u_last)
        thr_h = ca.if_else(sample, thr_new, z[lay.throttle_held])
        # The controller's own state is held by the loop: it has no rate inside the RK4 stages.
        out_held = replace(out_h, state_rate=ca.SX.zeros(out_h.state_rate.shape))
        held = (u_h, thr_h, out_held, ca.SX(0.0), diag_h)
        k1, info = rates(z, 0, held)
        k2, _ = rates(z + dt / 2 * k1, 1, held)
        k3, _ = rates(z + dt / 2 * k2, 1, held)
        k4, _ = rates(z + dt * k3, 2, held)
        z_next = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # The controller's state and the integral: updated once per control period, at the
        # sample instants (forward Euler unless the controller says otherwise).
        period = cfg.control_period_s
        if lay.controller.stop > lay.controller.start:
            step = cfg.controller.sampled_increment(cstate, out_h, period)
            z_next[lay.controller] = cstate + ca.if_else(sample, step, ca.SX.zeros(step.shape))
        z_next[lay.integral] = z[lay.integral] + ca.if_else(sample, period * int_dot_h, 0.0)
        z_next[lay.phase] = ca.if_else(phase + 1 >= n_hold, 0.0, phase + 1)
        if cfg.sensors is not None:
            z_next[lay.sensors] = memory_next
        if fs is not None:
            if cfg.actuators is not None:
                z_next[lay.actuators] = faults.stuck_given_reset(fs, z_next[lay.actuators])
            if lay.failures.stop > lay.failures.start:
                z_next[lay.failures] = fs.memory_vector()
    u, thr, diag, xdot = info
    if policy is not None:
        z_next[lay.policy] = ca.vertcat(held_residual, flown + 1)
    x1_rates = m.plant.measured_rates(z[lay.plant], z[lay.throttle_held], xdot)
    z_next[lay.filter] = ca.vec(filt[2])
    z_next[lay.u_last] = u
    z_next[lay.throttle_held] = thr
    # output_names(): surfaces, throttle, det_g1, g2_ratio, x1 rates, controller diagnostics
    outputs = ca.vertcat(
        u, thr, diag[:2], x1_rates[X.ALPHA], x1_rates[X.BETA], x1_rates[X.PHI], diag[2:]
    )
    x0 = z[lay.plant]
    air0 = _air_motion(m, m.plant.altitude(x0), gust)
    if cfg.air_moving:
        outputs = ca.vertcat(outputs, _air_outputs(seen(x0, z), air0))
    if cfg.failures is not None:
        # where the plant's surfaces are at the start of the step (stuck or floating)
        surf, _ = _surfaces(m, x0, z[lay.actuators], u, air0, fs, thr)
        outputs = ca.vertcat(outputs, surf)
    if cfg.guidance is not None:
        outputs = ca.vertcat(outputs, r)
    # What the plant flew in and with over the step, beyond its state and surfaces: the
    # envelope's Nz and roll acceleration are the plant's with these (FLOWN_AIR_OUTPUTS).
    if cfg.air_moving:
        outputs = ca.vertcat(outputs, air0.vector())
    if fs is not None:
        lost = faults.surface_loss(fs)
        outputs = ca.vertcat(outputs, *(0.0 if v is None else v for v in lost))
    # Common-subexpression elimination across the controller, the plant and the RK4 stages
    # (the affine split and the plant share the aero polynomials).
    both = ca.cse(ca.vertcat(z_next, outputs))
    z_next, outputs = both[: lay.size], both[lay.size :]
    return ca.Function(
        name,
        [z_in, r_in, params_ext],
        [z_next, outputs],
        ["z", "r", "params"],
        ["z_next", "outputs"],
    )


def _air_outputs(x, air: AirMotion):
    """``AIR_OUTPUTS`` at the start of the step (``x`` the 13-state vector, ``air`` the air
    mass's motion at it)."""
    moving = ca.SX.zeros(3) if air.wind_ned is None else air.wind_ned
    if air.gust_body is not None:
        moving = moving + dcm_from_euler(x[X.PHI], x[X.THETA], x[X.PSI]).T @ air.gust_body
    vt, alpha, beta, *_ = air_relative(x, air)
    return ca.vertcat(moving, vt, alpha, beta)


def run_step(cfg: ClosedLoopConfig) -> ca.Function:
    """``step(z, r, params) -> (z_next, outputs)`` taking the run's params alone (the filter
    coefficients computed inside): for tests and one-step evaluations."""
    step = build_step(cfg)
    z = ca.SX.sym("z", step.size1_in(0))
    r = ca.SX.sym("r", cfg.n_step_inputs)
    p = ca.SX.sym("params", n_run_params(cfg))
    zn, out = step(z, r, ca.vertcat(p, filter_coefficients(cfg, p)))
    return ca.Function(
        "closed_loop_step_p", [z, r, p], [zn, out], ["z", "r", "params"], ["z_next", "outputs"]
    )


def initial_state(
    cfg: ClosedLoopConfig,
    x0: np.ndarray,
    u0_surfaces: np.ndarray,
    throttle0: float = 0.0,
    raw: np.ndarray | None = None,
    wind=None,
) -> np.ndarray:
    """Closed-loop state at t = 0: the plant at the 13-state ``x0`` (on a round-Earth plant
    ``raw`` is the trimmed raw state: its position, and the state itself when ``x0`` is its
    13-state equivalent in the run's wind ``wind``, ``Wind.vector()`` numbers, None: the
    loop's), filter at rest on x1(0), the controller's initial state."""
    lay = Layout.of(cfg)
    z = np.zeros(lay.size)
    x0 = np.asarray(x0, dtype=float)
    if cfg.plant is PlantKind.FLAT:
        z[lay.plant] = x0
    else:
        if raw is None:
            raise ValueError("a round-Earth plant's initial state needs the trimmed raw state")
        raw = np.asarray(raw, dtype=float)
        w = wind_vector(cfg, wind)
        seen = np.asarray(measured_function(cfg)(raw, throttle0, w), dtype=float).ravel()
        same = np.allclose(seen, x0, rtol=0.0, atol=1e-12)
        if not same:
            at = mean_wind_at(cfg, w, float(x0[X.ALT])) if cfg.wind is not None else None
            raw = plant_interface(cfg._truth()).raw_from_measured(x0, raw, at)
        z[lay.plant] = raw
    if cfg.actuators is not None:
        z[lay.actuators] = u0_surfaces
    xf = np.zeros((N_FILTER // N_CHANNELS, N_CHANNELS))
    xf[0, :] = [x0[X.ALPHA], x0[X.BETA], x0[X.PHI]]
    z[lay.filter] = xf.ravel(order="F")
    z[lay.controller] = cfg.controller.initial_state(x0, u0_surfaces)
    z[lay.u_last] = u0_surfaces
    z[lay.throttle_held] = throttle0
    if cfg.sensors is not None:
        z[lay.sensors] = initial_memory(cfg.sensors, np.concatenate([x0, u0_surfaces]))
    if cfg.failures is not None:
        z[lay.failures] = faults.initial_latches(
            cfg.failures, cfg.actuators is not None, x0, u0_surfaces
        )
    return z


def wind_vector(cfg: ClosedLoopConfig, wind=None) -> np.ndarray:
    """The wind's run parameters (``Wind.vector()``) of a run: ``wind``, or the loop's when
    None (empty for a loop in still air)."""
    if cfg.wind is None:
        return np.zeros(0)
    w = cfg.wind.vector() if wind is None or not len(wind) else np.asarray(wind, dtype=float)
    if w.shape != (N_WIND_PARAMS,):
        raise ValueError(f"a wind has {N_WIND_PARAMS} run parameters, got {w.shape}")
    return w


def mean_wind_at(cfg: ClosedLoopConfig, wind, alt_ft: float) -> np.ndarray:
    """The mean wind (north, east, down) [ft/s] at altitude ``alt_ft`` of a loop's wind
    profile with the run parameters ``wind`` (``wind_vector``)."""
    w, _ = wind_ned(cfg.wind.shear, ca.DM(wind_vector(cfg, wind)), ca.DM(float(alt_ft)))
    return np.asarray(ca.DM(w), dtype=float).ravel()


def measured_function(cfg: ClosedLoopConfig) -> ca.Function:
    """``m(x_raw, throttle, wind) -> x13``: the 13-state equivalent of the nominal truth's raw
    state, relative to the mean wind of the run parameters ``wind`` (``wind_vector``: empty
    for a loop in still air) (the identity on the flat Earth). One function per truth and
    wind profile: the wind's numbers are its input (a campaign trims each sample in its own)."""
    return _measured_function(
        ClosedLoopConfig(
            plant_aero=cfg.plant_aero,
            atmosphere=cfg.atmosphere,
            plant=cfg.plant,
            site=cfg.site,
            wind=None if cfg.wind is None else cfg.wind.structure(),
        )
    )


@lru_cache(maxsize=16)
def _measured_function(cfg: ClosedLoopConfig) -> ca.Function:
    x = ca.SX.sym("x", plant_state_size(cfg.plant))
    thr = ca.SX.sym("throttle")
    w = ca.SX.sym("wind", N_WIND_PARAMS if cfg.wind is not None else 0)
    mean = None
    if cfg.wind is not None:

        def mean(alt):
            return wind_ned(cfg.wind.shear, w, alt)[0]

    truth = plant_interface(cfg._truth(), mean)
    return ca.Function(
        "measured", [x, thr, w], [truth.measured(x, thr)], ["x", "throttle", "wind"], ["x13"]
    )
