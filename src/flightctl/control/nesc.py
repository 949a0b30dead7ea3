"""NASA's F-16 control laws of the check cases, read from their DAVE-ML files.

``F16_control.dml`` (``NescAutopilot``, "nesc-autopilot") is a stability augmentation system
of two LQR state-feedback matrices (airspeed, alpha, q, theta to stick and throttle; phi, beta,
p, r to lateral stick and pedal) with an altitude, airspeed (KEAS), heading and course
autopilot on top; ``F16_gnc.dml`` (``NescGnc``, "nesc-gnc") replaces the heading autopilot by a
navigator that flies to and circles (3 nmi, counter-clockwise) the North Pole or the equator /
date-line intersection. Both are static maps from the measured state and their commands to the
surfaces and the power lever angle: the law is the compiled DAVE-ML file, bound to the plant's
units and signs (``flightctl.model.daveml.Port``).

The autopilot's course mode (``course_track``) integrates the cross-track deviation of the
ground track from the base course (the navigation sensor of case 13.4), a state of the
controller; the other cases fly with zero deviation (heading hold). The trimmed stick and
throttle positions, inputs of the files, are per-step commands (``command_names``) computed by
inverting the law at the trim (``command_defaults``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cache
from typing import ClassVar

import casadi as ca
import numpy as np

from flightctl.control.base import ControlContext, Controller, ControlOutput, empty_state
from flightctl.control.gains import GainSet
from flightctl.model.daveml import DaveModel, Port, load_shipped, port_factor
from flightctl.model.dynamics import F16
from flightctl.model.state import X
from flightctl.units import FPS_PER_KT, RAD_PER_DEG

ANU, RWD, ANR = ("+ANU", "ANU"), ("+RWD", "RWD"), ("+ANR", "ANR")
# F16_control.dml and F16_gnc.dml write "+CCFN" for the base course although their descriptions
# and the package README say "clockwise from north"; the tables' use of it is clockwise.
CWFN = ("+CWFN", "CWFN", "+CCFN")
COMMON_IN = {
    "pilot_throttle": Port("pilotControl_throttle", "frac"),
    "pilot_long": Port("pilotControl_long", "frac", ("+AFT",), ("+FWD",)),
    "pilot_lat": Port("pilotControl_lat", "frac", RWD, ("+LWD",)),
    "pilot_yaw": Port("pilotControl_yaw", "frac", ANR, ("+ANL",)),
    "sas": Port("stabilityAugmentationOn_disc", "nd"),
    "autopilot": Port("autopilotOn_disc", "nd"),
    "keas_cmd": Port("equivalentAirspeedCommand", "ft_s"),
    "alt_cmd": Port("altitudeMslCommand", "ft"),
    "alt": Port("altitudeMsl", "ft"),
    "keas": Port("equivalentAirspeed", "ft_s"),
    "alpha": Port("angleOfAttack", "rad"),
    "beta": Port("angleOfSideslip", "rad", ("+RT",), ("+LT",)),
    "phi": Port("eulerAngle_Roll", "rad", RWD, ("+LWD",)),
    "theta": Port("eulerAngle_Pitch", "rad", ANU, ("+AND",)),
    "psi": Port("eulerAngle_Yaw", "rad", CWFN, ()),
    "p": Port("bodyAngularRate_Roll", "rad_s", RWD, ("+LWD",)),
    "q": Port("bodyAngularRate_Pitch", "rad_s", ANU, ("+AND",)),
    "r": Port("bodyAngularRate_Yaw", "rad_s", ANR, ("+ANL",)),
    "throttle_trim": Port("trimmedPilotControl_throttle", "frac"),
    "stick_trim": Port("trimmedPilotControl_long", "frac", ("+AFT",), ("+FWD",)),
}
"""the inputs both laws share: our name -> the file's variable, unit and sign"""
AUTOPILOT_IN = {
    "lateral_offset": Port("lateralDeviationError", "ft", ("+RT",), ("+LT",)),
    "course_cmd": Port("trueBaseCourseCommand", "rad", CWFN, ()),
}
"""the inputs of F16_control.dml only"""
GNC_IN = {
    "circle_pole": Port("selectCircumnavigator_disc", "nd"),
    "lat": Port("geLatitude", "rad", ("+N",), ("+S",)),
    "lon": Port("geLongitude", "rad", ("+E",), ("+W",)),
}
"""the inputs of F16_gnc.dml only"""
OUTPUTS = (
    Port("elevatorDeflection", "rad", ("trailing edge down", "+TED"), ("+TEU",)),
    Port("aileronDeflection", "rad", ("left roll", "+LWD"), ("+RWD",)),
    Port("rudderDeflection", "rad", ("TEL", "+TEL"), ("+TER",)),
    Port("powerLeverAngle", "frac", ("+INCR",), ()),
)
"""elevator, aileron, rudder [rad] and the throttle (power lever angle as a fraction)"""


@dataclass(frozen=True)
class NoGains(GainSet):
    """A law with no gains of its own (the files' LQR gains are constants of the file)."""


@cache
def _bound(file: str, inputs: tuple[str, ...]) -> tuple[DaveModel, dict, tuple]:
    model = load_shipped(file)
    ports = {**COMMON_IN, **AUTOPILOT_IN, **GNC_IN}

    k_in = {k: port_factor(model, ports[k]) for k in inputs}
    k_out = tuple(1.0 / port_factor(model, p) for p in OUTPUTS)
    return model, k_in, k_out


def _law(file: str, values: dict):
    """(surfaces [de, da, dr] 3x1 [rad], throttle) of the file at our named ``values``."""
    model, k_in, k_out = _bound(file, tuple(sorted(values)))
    ports = {**COMMON_IN, **AUTOPILOT_IN, **GNC_IN}
    given = {ports[k].name: k_in[k] * v for k, v in values.items()}
    res = model.symbolic(given, [p.name for p in OUTPUTS])
    de, da, dr, thr = (k * res[model.var_id(p.name)] for p, k in zip(OUTPUTS, k_out))
    return ca.vertcat(de, da, dr), thr


def _ground_velocity(ctx: ControlContext):
    """Velocity over the ground in NED [ft/s]: the plant's on a round Earth, else the air
    velocity of the measured state rotated into NED (still air)."""
    if ctx.navigation is not None:
        return ctx.navigation[2]
    x = ctx.x
    vt, a, b = x[X.VT], x[X.ALPHA], x[X.BETA]
    body = ca.vertcat(vt * ca.cos(a) * ca.cos(b), vt * ca.sin(b), vt * ca.sin(a) * ca.cos(b))
    cf, sf = ca.cos(x[X.PHI]), ca.sin(x[X.PHI])
    ct, st = ca.cos(x[X.THETA]), ca.sin(x[X.THETA])
    cp, sp = ca.cos(x[X.PSI]), ca.sin(x[X.PSI])
    c_nb = ca.vertcat(
        ca.horzcat(ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp),
        ca.horzcat(ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp),
        ca.horzcat(-st, sf * ct, cf * ct),
    )
    return c_nb @ body


def _feedback(ctx: ControlContext, commands: dict, sas: bool, autopilot: bool) -> dict:
    """The inputs both files read, from the measured state and the commands."""
    x = ctx.x
    atm = ctx.model.atmosphere
    keas = x[X.VT] * ca.sqrt(atm.density(x[X.ALT]) / atm.density(0.0))
    return {
        "pilot_throttle": 0.0,
        "pilot_long": 0.0,
        "pilot_lat": 0.0,
        "pilot_yaw": 0.0,
        "sas": 1.0 if sas else 0.0,
        "autopilot": 1.0 if autopilot else 0.0,
        "alt": x[X.ALT],
        "keas": keas,
        "alpha": x[X.ALPHA],
        "beta": x[X.BETA],
        "phi": x[X.PHI],
        "theta": x[X.THETA],
        "psi": x[X.PSI],
        "p": x[X.P],
        "q": x[X.Q],
        "r": x[X.R],
        **commands,
    }


def _trim_positions(file: str, ctx_values: dict, throttle0: float, de0: float) -> tuple:
    """(throttle_trim, stick_trim) that make the law at ``ctx_values`` give ``throttle0`` and
    elevator ``de0`` [rad]: Newton's method on the compiled law (linear near the trim)."""
    z = ca.SX.sym("z", 2)
    values = {**ctx_values, "throttle_trim": z[0], "stick_trim": z[1]}
    u, thr = _law(file, values)
    res = ca.vertcat(thr - throttle0, u[0] - de0)
    f = ca.Function("trim_positions", [z], [res, ca.jacobian(res, z)])
    zk = np.array([throttle0, 0.0])
    for _ in range(20):
        r, j = (np.asarray(v, dtype=float) for v in f(zk))
        if np.max(np.abs(r)) < 1e-12:
            return float(zk[0]), float(zk[1])
        if abs(np.linalg.det(j)) < 1e-12:
            break
        zk = zk - np.linalg.solve(j, r.ravel())
    raise ValueError(
        f"{file}: no stick and throttle positions give the trim (elevator "
        f"{np.degrees(de0):.2f} deg, throttle {throttle0:.3f}) with the law engaged: it "
        "saturates so far from its design point (10,013 ft, 287.8 KEAS); trim with it "
        "disengaged (option trim_engaged false)"
    )


def _keas(x0, model: F16) -> float:
    """Equivalent airspeed [ft/s] of the state ``x0`` in the model's atmosphere."""
    atm = model.atmosphere
    return float(x0[X.VT] * np.sqrt(float(atm.density(x0[X.ALT]) / atm.density(0.0))))


def _numeric_context(x0, model: F16) -> ControlContext:
    return ControlContext(
        model=model, x=ca.DM(np.asarray(x0, dtype=float)), thrust=0.0, ref=None, u_prev=None,
        surfaces=None, period_s=0.0,
    )  # fmt: skip


@dataclass(frozen=True)
class NescAutopilot(Controller):
    """F16_control.dml: LQR SAS with the altitude, KEAS, heading and course autopilot."""

    name = "nesc-autopilot"
    description = (
        "NASA's F16_control.dml (DAVE-ML): LQR stability augmentation and an altitude, "
        "airspeed and heading/course autopilot (the NESC check cases 11-13)"
    )
    commands_throttle: ClassVar[bool] = True
    tracks_commands: ClassVar[bool] = False
    command_names: ClassVar[tuple[str, ...]] = (
        "keas_cmd_kt",
        "altitude_cmd_ft",
        "course_cmd_deg",
        "lateral_offset_shift_ft",
        "throttle_trim",
        "stick_trim",
    )

    sas: bool = True
    """stability augmentation on (stabilityAugmentationOn_disc)"""
    autopilot: bool = True
    """the autopilot on (autopilotOn_disc; forces the SAS on)"""
    course_track: bool = False
    """integrate the cross-track deviation from the base course and steer onto it (the
    navigation input of case 13.4); False: heading hold, zero deviation"""
    trim_engaged: bool = True
    """find the trimmed stick and throttle positions with the law as engaged, so that the run
    starts in equilibrium of the closed loop; False: with SAS and autopilot off (the package
    README's recipe), so an engaged SAS starts from the offset between its design point
    (alpha = theta = 2.654 deg) and the actual trim"""
    gains: NoGains = field(default_factory=NoGains)

    def state_size(self) -> int:
        return 1 if self.course_track else 0

    def _values(self, ctx: ControlContext, state) -> dict:
        c = ctx.commands
        offset = c[3] + (state[0] if self.course_track else 0.0)
        return _feedback(
            ctx,
            {
                "keas_cmd": c[0] * FPS_PER_KT,
                "alt_cmd": c[1],
                "course_cmd": c[2] * RAD_PER_DEG,
                "lateral_offset": offset,
                "throttle_trim": c[4],
                "stick_trim": c[5],
            },
            self.sas,
            self.autopilot,
        )

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        u, thr = _law("F16_control", self._values(ctx, state))
        rate = empty_state()
        if self.course_track:
            v = _ground_velocity(ctx)
            chi = ctx.commands[2] * RAD_PER_DEG
            # cross-track rate = ground speed x sin(track - base course), positive right
            rate = ca.vertcat(v[1] * ca.cos(chi) - v[0] * ca.sin(chi))
        return ControlOutput(u=u, state_rate=rate, diagnostics={}, throttle=thr)

    def command_defaults(self, x0, u0, throttle0, model) -> np.ndarray:
        """Hold the trim: its KEAS, altitude and ground track, no offset, and the stick and
        throttle positions that give the trimmed elevator and throttle with the SAS off."""
        ctx = _numeric_context(x0, model)
        keas = _keas(x0, model)
        v = np.asarray(ca.DM(_ground_velocity(ctx)), dtype=float).ravel()
        course = float(np.arctan2(v[1], v[0]))
        values = _feedback(
            ctx,
            {"keas_cmd": keas, "alt_cmd": float(x0[X.ALT]), "course_cmd": course,
             "lateral_offset": 0.0},
            self.sas and self.trim_engaged,
            self.autopilot and self.trim_engaged,
        )  # fmt: skip
        thr, stick = _trim_positions("F16_control", values, throttle0, float(u0[0]))
        return np.array([keas / FPS_PER_KT, float(x0[X.ALT]), np.degrees(course), 0.0, thr, stick])


@dataclass(frozen=True)
class NescGnc(Controller):
    """F16_gnc.dml: the SAS and autopilot of F16_control.dml steered by a navigator that
    circles the North Pole or the equator / date-line intersection."""

    name = "nesc-gnc"
    description = (
        "NASA's F16_gnc.dml (DAVE-ML): LQR SAS and autopilot with a navigator that circles "
        "the North Pole or the equator/date line (the NESC check cases 15 and 16)"
    )
    commands_throttle: ClassVar[bool] = True
    tracks_commands: ClassVar[bool] = False
    requires_navigation: ClassVar[bool] = True
    command_names: ClassVar[tuple[str, ...]] = (
        "keas_cmd_kt",
        "altitude_cmd_ft",
        "throttle_trim",
        "stick_trim",
    )

    sas: bool = True
    """stability augmentation on"""
    autopilot: bool = True
    """the autopilot (and its navigator) on"""
    circle_pole: bool = True
    """circle the North Pole (True) or the equator / date-line intersection (False)"""
    gains: NoGains = field(default_factory=NoGains)

    def _values(self, ctx: ControlContext, lat, lon) -> dict:
        c = ctx.commands
        return _feedback(
            ctx,
            {
                "keas_cmd": c[0] * FPS_PER_KT,
                "alt_cmd": c[1],
                "throttle_trim": c[2],
                "stick_trim": c[3],
                "circle_pole": 1.0 if self.circle_pole else 0.0,
                "lat": lat,
                "lon": lon,
            },
            self.sas,
            self.autopilot,
        )

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        if ctx.navigation is None:
            raise ValueError("nesc-gnc needs the latitude and longitude of a round-Earth plant")
        lat, lon, _ = ctx.navigation
        u, thr = _law("F16_gnc", self._values(ctx, lat, lon))
        return ControlOutput(u=u, state_rate=empty_state(), diagnostics={}, throttle=thr)

    def command_defaults(self, x0, u0, throttle0, model) -> np.ndarray:
        """Hold the trim's KEAS and altitude with the stick and throttle positions trimmed
        with SAS and autopilot off (the package README's recipe; the navigator turns away
        from the trim at once anyway)."""
        ctx = _numeric_context(x0, model)
        keas = _keas(x0, model)
        values = _feedback(
            ctx,
            {"keas_cmd": keas, "alt_cmd": float(x0[X.ALT]), "circle_pole": 0.0, "lat": 0.0,
             "lon": 0.0},
            False,
            False,
        )  # fmt: skip
        thr, stick = _trim_positions("F16_gnc", values, throttle0, float(u0[0]))
        return np.array([keas / FPS_PER_KT, float(x0[X.ALT]), thr, stick])
