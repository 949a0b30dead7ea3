"""NASA's F-16 check cases (TM-2015-218675, cases 11 to 16): their definitions and their flight.

A case file (TOML; the eight F-16 cases ship in ``flightctl/data/checkcases``) gives where and
how fast the F-16 starts, the control law and its switches, the autopilot's command steps and
the duration::

    [case]
    id = "13p1"                     # NASA's case number ("13p1" = 13.1)
    title = "Subsonic altitude change"
    reference = "Atmos_13p1"        # prefix of NASA's reference files (Atmos_13p1_sim_05.csv)
    duration_s = 20.0
    controller = "nesc-autopilot"   # F16_control.dml; "nesc-gnc": F16_gnc.dml
    options = { sas = true, autopilot = true }

    [case.start]                    # the trim: level, wings level, still air
    lat_deg = 36.019166667
    lon_deg = -75.674444444
    altitude_ft = 10013.0
    v_north_fps = 400.0             # velocity relative to the Earth
    v_east_fps = 400.0

    [[case.step]]                   # from time_s on, added to the trim's hold commands
    time_s = 5.0
    delta_altitude_ft = 100.0

``fly`` trims NASA's DAVE-ML F-16 on the rotating WGS-84 Earth at the start, flies the case with
the compiled closed loop (the law evaluated continuously, RK4 at ``dt_s``) and returns the run
with its outputs under NASA's column names (``NESC_COLUMNS``) every ``output_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from flightctl.control.registry import make
from flightctl.io import parse_toml, read_toml
from flightctl.model.round_earth import RX, RoundEarthF16
from flightctl.model.state import U
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.modes import SpeedMode
from flightctl.sim.plants import PlantKind, Site
from flightctl.sim.scenario import CommandStep, Scenario
from flightctl.sim.simulate import check_memory, execute, setup_run, to_trajectory, truth_plant
from flightctl.sim.trajectory import Trajectory
from flightctl.units import FPS_PER_KT, PA_PER_PSF
from flightctl.validation import names_text, show

CASES_FOLDER = "checkcases"
"""folder of ``flightctl/data`` holding the shipped case files, ``case_ID.toml``"""
STEP_KEYS = {
    "delta_keas_kt": "keas_cmd_kt",
    "delta_altitude_ft": "altitude_cmd_ft",
    "delta_course_deg": "course_cmd_deg",
    "lateral_offset_ft": "lateral_offset_shift_ft",
}
"""a step's keys -> the controller command they change"""
OPTIONS = ("sas", "autopilot", "course_track", "circle_pole", "trim_engaged")
"""the control laws' switches a case may set"""
NESC_COLUMNS = (
    "eiPosition_ft_X", "eiPosition_ft_Y", "eiPosition_ft_Z",
    "gePosition_ft_X", "gePosition_ft_Y", "gePosition_ft_Z",
    "eiVelocity_ft_s_X", "eiVelocity_ft_s_Y", "eiVelocity_ft_s_Z",
    "feVelocity_ft_s_X", "feVelocity_ft_s_Y", "feVelocity_ft_s_Z",
    "altitudeMsl_ft", "longitude_deg", "latitude_deg", "localGravity_ft_s2",
    "eulerAngle_deg_Yaw", "eulerAngle_deg_Pitch", "eulerAngle_deg_Roll",
    "bodyAngularRateWrtEi_deg_s_Roll", "bodyAngularRateWrtEi_deg_s_Pitch",
    "bodyAngularRateWrtEi_deg_s_Yaw", "altitudeRateWrtMsl_ft_min",
    "speedOfSound_ft_s", "airDensity_slug_ft3", "ambientPressure_lbf_ft2",
    "ambientTemperature_dgR",
    "aero_bodyForce_lbf_X", "aero_bodyForce_lbf_Y", "aero_bodyForce_lbf_Z",
    "aero_bodyMoment_ftlbf_L", "aero_bodyMoment_ftlbf_M", "aero_bodyMoment_ftlbf_N",
    "mach", "dynamicPressure_lbf_ft2", "trueAirspeed_nmi_h",
)  # fmt: skip
"""the output columns of NASA's check-case files (after ``time``), in their units: ECI and
ECEF position, ECI and Earth-relative (NED) velocity, geodetic position, gravitation, Euler
angles relative to NED, body rates w.r.t. inertial space, air data, aerodynamic forces and
moments (about the c.g.), Mach, dynamic pressure and true airspeed [kt]"""


@dataclass(frozen=True)
class CaseStep:
    """A step of the autopilot's commands, held from ``time_s`` to the end."""

    time_s: float
    """when the step happens [s]"""
    deltas: dict = field(default_factory=dict)
    """command name (``STEP_KEYS`` values) -> change from the trim's hold value"""


@dataclass(frozen=True)
class CheckCase:
    """One of NASA's F-16 check cases."""

    id: str
    """NASA's case number, "13p1" for 13.1"""
    title: str
    """what the case checks"""
    reference: str
    """prefix of NASA's reference files ("Atmos_11": Atmos_11_sim_NN.csv)"""
    duration_s: float
    """length of the run [s]"""
    controller: str
    """"nesc-autopilot" or "nesc-gnc\""""
    options: dict
    """the control law's switches (``OPTIONS``)"""
    lat_deg: float
    """start latitude [deg] (geodetic)"""
    lon_deg: float
    """start longitude [deg]"""
    altitude_ft: float
    """start altitude above the WGS-84 ellipsoid [ft]"""
    v_north_fps: float
    """start velocity relative to the Earth, north [ft/s]"""
    v_east_fps: float
    """start velocity relative to the Earth, east [ft/s]"""
    steps: tuple[CaseStep, ...] = ()
    """the command steps"""
    dt_s: float = 0.01
    """the integration step [s]"""
    output_s: float = 0.1
    """the output interval [s] (NASA's files: 0.1 s)"""
    notes: str = ""
    """where the definition comes from"""

    @property
    def number(self) -> str:
        """the case's number as the TM writes it ("13.1" for id "13p1")"""
        return self.id.replace("p", ".")

    @property
    def speed_fps(self) -> float:
        """start speed relative to the Earth = true airspeed in still air [ft/s]"""
        return math.hypot(self.v_north_fps, self.v_east_fps)

    @property
    def course_deg(self) -> float:
        """start course = heading [deg]"""
        return math.degrees(math.atan2(self.v_east_fps, self.v_north_fps))

    def config(self) -> ClosedLoopConfig:
        """The closed loop that flies the case."""
        return ClosedLoopConfig(
            controller=make(self.controller, **self.options),
            plant=PlantKind.NESC,
            site=Site(self.lat_deg, self.lon_deg, self.course_deg),
            dt_s=self.dt_s,
            control_mode="continuous",
            speed_mode=SpeedMode.CONTROLLER,  # NASA's autopilot holds the airspeed itself
        )


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where} must be a finite number, got {show(value)}")
    return float(value)


def case_from_dict(data: dict, source: str) -> CheckCase:
    """Validate a parsed case file (``{"case": {...}}``) into a ``CheckCase``."""
    if set(data) != {"case"} or not isinstance(data["case"], dict):
        raise ValueError(f"{source}: expected one [case] table")
    c = data["case"]
    top = {"id", "title", "reference", "duration_s", "controller", "options", "start", "step",
           "dt_s", "output_s", "notes"}  # fmt: skip
    unknown = set(c) - top
    if unknown:
        raise ValueError(
            f"{source}: unknown key(s) {names_text(sorted(unknown))} in [case]; "
            f"allowed: {', '.join(sorted(top))}"
        )
    for k in ("id", "reference", "duration_s", "controller", "start"):
        if k not in c:
            raise ValueError(f"{source}: [case] needs {k}")
    for k in ("id", "title", "reference", "controller", "notes"):
        if k in c and not isinstance(c[k], str):
            raise ValueError(f"{source}: case.{k} must be a string, got {show(c[k])}")
    if c["controller"] not in ("nesc-autopilot", "nesc-gnc"):
        raise ValueError(
            f"{source}: case.controller must be nesc-autopilot or nesc-gnc, "
            f"got {show(c['controller'])}"
        )
    options = c.get("options", {})
    if not isinstance(options, dict) or set(options) - set(OPTIONS):
        raise ValueError(f"{source}: case.options may hold {', '.join(OPTIONS)} (true/false)")
    if any(not isinstance(v, bool) for v in options.values()):
        raise ValueError(f"{source}: case.options values must be true or false")
    start = c["start"]
    keys = ("lat_deg", "lon_deg", "altitude_ft", "v_north_fps", "v_east_fps")
    if not isinstance(start, dict) or set(start) != set(keys):
        raise ValueError(f"{source}: [case.start] needs exactly {', '.join(keys)}")
    st = {k: _number(start[k], f"{source}: case.start.{k}") for k in keys}
    duration = _number(c["duration_s"], f"{source}: case.duration_s")
    if duration <= 0:
        raise ValueError(f"{source}: case.duration_s must be positive")
    steps = []
    for i, s in enumerate(c.get("step", [])):
        where = f"{source}: case.step[{i}]"
        if not isinstance(s, dict) or "time_s" not in s:
            raise ValueError(f"{where} must be a table with time_s")
        bad = set(s) - {"time_s", *STEP_KEYS}
        if bad:
            raise ValueError(
                f"{where}: unknown key(s) {names_text(sorted(bad))}; allowed: time_s, "
                f"{', '.join(STEP_KEYS)}"
            )
        t = _number(s["time_s"], f"{where}.time_s")
        if not 0.0 <= t < duration:
            raise ValueError(f"{where}.time_s = {t:g} must lie in [0, duration_s)")
        deltas = {STEP_KEYS[k]: _number(v, f"{where}.{k}") for k, v in s.items() if k != "time_s"}
        steps.append(CaseStep(t, deltas))
    case = CheckCase(
        id=c["id"],
        title=c.get("title", ""),
        reference=c["reference"],
        duration_s=duration,
        controller=c["controller"],
        options=dict(options),
        steps=tuple(steps),
        dt_s=_number(c.get("dt_s", 0.01), f"{source}: case.dt_s"),
        output_s=_number(c.get("output_s", 0.1), f"{source}: case.output_s"),
        notes=c.get("notes", ""),
        **st,
    )
    every = case.output_s / case.dt_s
    if abs(every - round(every)) > 1e-9 or round(every) < 1:
        raise ValueError(f"{source}: case.output_s must be a whole number of steps dt_s")
    names = case.config().controller.command_names
    for i, s in enumerate(case.steps):
        missing = [k for k in s.deltas if k not in names]
        if missing:
            raise ValueError(
                f"{source}: case.step[{i}] changes {', '.join(missing)}, which "
                f"{case.controller} does not take"
            )
    return case


def shipped_cases() -> dict[str, str]:
    """case id -> the text of its shipped case file (``flightctl/data/checkcases``)."""
    folder = resources.files("flightctl.data").joinpath(CASES_FOLDER)
    out = {}
    for f in sorted(folder.iterdir(), key=lambda f: f.name):
        if f.name.endswith(".toml"):
            out[f.name.removeprefix("case_").removesuffix(".toml")] = f.read_text("utf-8")
    return out


def load_case(name_or_path: str) -> CheckCase:
    """A shipped case by its id ("11", "13p1", also "13.1") or a case file (``.toml``)."""
    text = str(name_or_path)
    if text.endswith(".toml"):
        return case_from_dict(read_toml(Path(text), "case file"), text)
    key = text.replace(".", "p")
    cases = shipped_cases()
    if key not in cases:
        ids = ", ".join(k.replace("p", ".") for k in cases)
        raise ValueError(f"unknown check case {text!r}: use one of {ids} or a .toml case file")
    return case_from_dict(parse_toml(cases[key], f"case_{key}.toml"), f"case_{key}.toml")


@dataclass(frozen=True)
class CaseRun:
    """A flown case: the closed-loop run and its outputs under NASA's column names."""

    case: CheckCase
    """the case flown"""
    trajectory: Trajectory
    """the run (13-state equivalents in ``states``, the round-Earth states in ``raw_states``)"""
    columns: dict
    """"time" and every ``NESC_COLUMNS`` name -> values every ``output_s``"""
    trim: dict = field(default_factory=dict)
    """the trim: pitch [deg], throttle, elevator [deg], stick and throttle positions"""


def fly(case: CheckCase, compiled: bool = True) -> CaseRun:
    """Trim and fly ``case``; outputs every ``case.output_s`` under NASA's names."""
    cfg = case.config()
    scen = Scenario(
        name=f"case {case.id}",
        speed_fps=case.speed_fps,
        altitude_ft=case.altitude_ft,
        duration_s=case.duration_s,
        commands=(CommandStep(0.0, "trim", 0.0, 0.0),),
    )
    setup = setup_run(cfg, scen)
    # Before anything is built: a run too long for the memory (a case file can ask for hours).
    check_memory(cfg, setup.steps, files=True, fix="use a shorter case.duration_s or larger dt_s")
    cmds = setup.controller_commands.copy()
    names = cfg.controller.command_names
    t = np.arange(setup.steps) * cfg.dt_s
    for s in case.steps:
        on = t >= s.time_s - 1e-9 * max(1.0, s.time_s)
        for name, delta in s.deltas.items():
            cmds[names.index(name), on] += delta
    setup = replace(setup, controller_commands=cmds)
    zs, outs, wall = execute(cfg, setup, compiled)
    traj = replace(to_trajectory(cfg, setup, zs, outs), wall_time_s=wall)
    every = int(round(case.output_s / case.dt_s))
    hold = dict(zip(names, setup.controller_commands[:, 0].tolist()))
    trim = {
        "pitch_deg": math.degrees(float(setup.trim_state[4])),
        "throttle": float(setup.trim_input[U.THROTTLE]),
        "elevator_deg": math.degrees(float(setup.trim_input[U.ELEVATOR])),
        "stick_trim": hold.get("stick_trim"),
        "throttle_trim": hold.get("throttle_trim"),
        "keas_kt": hold.get("keas_cmd_kt"),
    }
    return CaseRun(case, traj, nesc_columns(truth_plant(cfg), traj, every), trim)


def nesc_columns(plant: RoundEarthF16, traj: Trajectory, every: int = 1) -> dict:
    """``time`` and ``NESC_COLUMNS`` of a round-Earth run, every ``every`` samples."""
    if traj.raw_states is None:
        raise ValueError("NASA's outputs need a round-Earth run (raw_states)")
    idx = np.arange(0, len(traj.time_s), every)
    x = traj.raw_states[idx]
    u = np.column_stack([traj.throttle[idx], traj.surfaces[idx]])
    fun = _outputs_function(plant).map(len(idx))
    vals = np.asarray(fun(x.T, u.T), dtype=float)
    out = {"time": traj.time_s[idx]}
    out.update({name: vals[i] for i, name in enumerate(NESC_COLUMNS)})
    return out


def _outputs_function(plant: RoundEarthF16) -> ca.Function:
    x = ca.SX.sym("x", plant.n_states)
    u = ca.SX.sym("u", len(U))
    kin = plant.kinematics(x)
    force, moment, _, (rho, a, qbar) = plant.forces_moments(x, u, kin)
    temp_k, pres_pa = plant.atmosphere.temperature_pressure(kin.alt)
    g = plant.earth.gravitation(x[RX.PX], x[RX.PY], x[RX.PZ])
    deg = 180.0 / math.pi
    phi, theta, psi = kin.euler
    cols = [
        x[RX.PX], x[RX.PY], x[RX.PZ], *plant.ecef(x),
        x[RX.VX], x[RX.VY], x[RX.VZ], kin.v_ned[0], kin.v_ned[1], kin.v_ned[2],
        kin.alt, kin.lon * deg, kin.lat * deg, ca.sqrt(g[0] ** 2 + g[1] ** 2 + g[2] ** 2),
        psi * deg, theta * deg, phi * deg,
        x[RX.P] * deg, x[RX.Q] * deg, x[RX.R] * deg, -60.0 * kin.v_ned[2],
        a, rho, pres_pa / PA_PER_PSF, 1.8 * temp_k,
        force[0], force[1], force[2], moment[0], moment[1], moment[2],
        kin.vt / a, qbar, kin.vt / FPS_PER_KT,
    ]  # fmt: skip
    return ca.Function("nesc_outputs", [x, u], [ca.vertcat(*cols)])
