"""Can any aircraft fly this task? A check of a scenario at a flight condition before flying it.

A league cell (a scenario at a flight condition) whose commands no aircraft could follow inside
the flight envelope measures the envelope, not the controllers. ``check_task`` finds such cells
before a run is flown, from the task alone: it flies the commands, through the command filter
and the scenario's outer loops (``flightctl.control.guidance``), on a point mass that tracks the
filtered alpha, beta and bank exactly (a perfect inner loop) and whose speed is held by an ideal
throttle law (the thrust that holds the airspeed, within the engine's idle to maximum and
through the engine's own power lag), and reports every demand of that ideal flight the envelope
forbids:

* **trim**: the condition trims (else nothing can be judged);
* **alpha** demanded by the filtered reference (or the outer loops) outside the limits, or the
  outer loops asking for more lift than the model gives below its alpha limit (the alpha
  command held at the guidance's limit);
* **load factor** on the envelope's scale (``flightctl.metrics.envelope``: AeroBench's, at the
  pilot station 15 ft ahead of the c.g., zero in 1-g flight): Nz = n - 1 + l q'/g, with
  n = -qbar S cz(alpha) / (m g) the body-axis load factor at the c.g. (1 g in level flight,
  ``nz_cg_g``) and q' taken as the filtered alpha reference's second derivative (the pitch
  acceleration a perfect inner loop needs; the flight path's own curvature rate is left out),
  outside [nz_min, nz_max] (with its sign: the paper's -2-deg command at 800 ft/s and 5,000 ft
  asks for Nz below -2 g);
* **roll acceleration**: the filtered bank command's second derivative against the roll
  acceleration full aileron gives at that instant's dynamic pressure and alpha (a 120-deg bank
  reversal through the 3-rad/s filter asks for 0.2306 omega^2 x 120 deg = 249 deg/s^2);
* **airspeed**: the lowest speed of the ideal flight below the floor (a speed the ideal throttle
  law cannot keep even at full thrust);
* **altitude**: the ideal flight reaching the floor (commands that fly into the ground), and the
  pitch attitude passing +-85 deg (the Euler singularity margin of the runs).

The point mass (wind axes, coordinated: sideslip as commanded, bank about the velocity vector
taken as the bank command)::

    V'     = (T cos(alpha) - D) / m - g sin(gamma)
    gamma' = ((L + T sin(alpha)) cos(phi) - m g cos(gamma)) / (m V)
    chi'   = (L + T sin(alpha)) sin(phi) / (m V cos(gamma))
    h'     = V sin(gamma)

with L, D of the truth's aerodynamics at the reference alpha, zero body rates and the trim's
surfaces, and T the engine's thrust at its power state, which follows (through the Stevens &
Lewis power lag) the power whose thrust holds V' = k_V (V_ref - V), k_V = ``SPEED_HOLD_PER_S``,
within idle to maximum afterburner. It is integrated by RK4 at the run's step with the commands
held over each step, as the closed loop holds them, so a task judged feasible is one an ideal
inner loop and an ideal throttle law fly inside the limits; a real controller adds its own
transients on top (which are the controller's, and count against it), and a real autothrottle
its own lag (which a league reports apart).

``check_task`` is pure and cheap (one CasADi function per structure on the virtual machine, a
fraction of a second per cell): the league runs it on every cell before flying.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from flightctl.control.guidance import ALPHA_MARGIN_RAD, Guidance, guidance_commands
from flightctl.data import load
from flightctl.model.actuators import surface_limits_rad
from flightctl.model.dynamics import F16
from flightctl.model.engine import power_rate
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import N_CHANNELS, N_FILTER, ClosedLoopConfig
from flightctl.sim.scenario import Scenario
from flightctl.sim.simulate import MAX_ABS_THETA_RAD, for_scenario, trim_point
from flightctl.units import DEG_PER_RAD as DEG

FULL_POWER_PERCENT = 100.0
"""the engine's power state at maximum afterburner (``flightctl.model.engine``)"""
MIL_POWER_PERCENT = 50.0
"""the power state at military thrust (the end of the dry range)"""
SPEED_HOLD_PER_S = 1.0
"""k_V: the ideal throttle law's speed-error rate [1/s]"""
IDEAL_FLIGHT = (
    "alpha_deg",
    "bank_accel_dps2",
    "nz_g",
    "nz_cg_g",
    "roll_accel_available_dps2",
    "speed_fps",
    "altitude_ft",
    "theta_deg",
    "alpha_at_limit",
    "heading_deg",
    "flight_path_deg",
)
"""the series of ``ideal_flight`` (at the start of each step): the alpha reference, the bank
reference's second derivative, the load factor on the envelope's scale and at the c.g. (1 g in
level flight), full aileron's roll acceleration, airspeed,
altitude, pitch attitude, whether the outer loop's alpha command sits at its limit (1/0),
heading and flight-path angle"""
N_OUT = len(IDEAL_FLIGHT)
_ENVELOPE = load("aerobench_gcas")["envelope_v1"]
STATION_FT: float = load("aerobench_gcas")["lqr"]["accelerometer_station_ft"]
"""where the envelope's Nz is measured, ahead of the c.g. [ft] (``flightctl.metrics.envelope``)"""


@dataclass(frozen=True)
class TaskLimits:
    """The envelope a task must stay inside (defaults: AeroBench's, as every run is checked:
    ``flightctl.metrics.envelope.AEROBENCH``)."""

    nz_min_g: float = _ENVELOPE["nz_g"][0]
    """lowest normal load factor on the envelope's scale (pilot station, 0 in 1-g flight) [g]"""
    nz_max_g: float = _ENVELOPE["nz_g"][1]
    """highest normal load factor, same scale [g]"""
    alpha_min_deg: float = _ENVELOPE["alpha_deg"][0]
    alpha_max_deg: float = _ENVELOPE["alpha_deg"][1]
    speed_min_fps: float = _ENVELOPE["vt_fps"][0]
    """lowest true airspeed [ft/s]"""
    min_altitude_ft: float = _ENVELOPE["altitude_ft"][0]
    """the ground [ft]"""


@dataclass(frozen=True)
class Feasibility:
    """The outcome of ``check_task``: what the ideal flight of the task demands."""

    feasible: bool
    reasons: tuple[str, ...]
    """every limit the task breaks, in words with its number, sign and time ("" when none)"""
    trimmed: bool = True
    alpha_min_deg: float = math.nan
    """lowest alpha the reference (or the outer loops) demands [deg]"""
    alpha_max_deg: float = math.nan
    nz_min_g: float = math.nan
    """lowest load factor of the ideal flight, on the envelope's scale (``TaskLimits``) [g]"""
    nz_max_g: float = math.nan
    roll_accel_demanded_dps2: float = math.nan
    """largest |second derivative of the filtered bank command| [deg/s^2]"""
    roll_accel_available_dps2: float = math.nan
    """full aileron's roll acceleration at the instant of the largest demand-to-available
    ratio [deg/s^2]"""
    speed_min_fps: float = math.nan
    """lowest airspeed of the ideal flight [ft/s]"""
    speed_end_fps: float = math.nan
    """airspeed at the end [ft/s]"""
    altitude_min_ft: float = math.nan
    altitude_change_max_ft: float = math.nan
    """largest |h - h(0)| of the ideal flight [ft]"""

    @property
    def reason(self) -> str:
        """the reasons joined into one line ("" when feasible)"""
        return "; ".join(self.reasons)

    def to_dict(self) -> dict:
        out = asdict(self)
        out["reasons"] = list(self.reasons)
        return out


def _truth(cfg: ClosedLoopConfig, xcg: float | None) -> F16:
    params = f16_params(inertia_constants="exact")
    if xcg is not None:
        params = replace(params, xcg=float(xcg))
    return F16(aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=params)


@lru_cache(maxsize=64)
def _rollout(plant: F16, guidance: Guidance | None, dt: float, steps: int) -> ca.Function:
    """``f(s0[5 + 9], R[(3 + n_mission) x steps], p) -> OUT[len(IDEAL_FLIGHT) x steps]``: the
    ideal flight (module docstring) in SI-free internal units (rad, rad/s^2). State [V, gamma,
    chi, h, power, filter (9)]; ``p`` = [Phi (9), Gamma (3), surfaces (3), V_ref, guidance
    gains]; outputs per step (at its start) in ``IDEAL_FLIGHT`` order."""
    n_m = guidance.n_mission if guidance is not None else 0
    n_g = len(guidance.gain_names()) if guidance is not None else 0
    n_s = 5 + N_FILTER
    s = ca.SX.sym("s", n_s)
    r_in = ca.SX.sym("r", N_CHANNELS + n_m)
    p = ca.SX.sym("p", 9 + 3 + 3 + 1 + n_g)
    phi_m = ca.reshape(p[:9], 3, 3)
    gam_m = p[9:12]
    surf = p[12:15]
    v_ref = p[15]
    pp = plant.params
    g, m = pp.g_ft_s2, pp.mass_slug
    vt, gamma, chi, h, power = s[0], s[1], s[2], s[3], s[4]
    xf = ca.reshape(s[5:], 3, N_CHANNELS)  # column j: channel j's [x, x_dot, x_ddot]
    alpha, beta, bank = xf[0, 0], xf[0, 1], xf[0, 2]

    # the 13-state of the ideal flight: the pitch attitude of its flight path at this alpha
    a_ = ca.cos(alpha) * ca.cos(beta)
    b_ = ca.sin(beta) * ca.sin(bank) + ca.cos(beta) * ca.sin(alpha) * ca.cos(bank)
    rad = ca.sqrt(a_**2 + b_**2)
    theta = ca.atan2(b_, a_) + ca.asin(ca.fmin(ca.fmax(ca.sin(gamma) / rad, -1.0), 1.0))
    x = ca.SX.zeros(NX)
    x[X.VT], x[X.ALPHA], x[X.BETA], x[X.PHI], x[X.THETA] = vt, alpha, beta, bank, theta
    x[X.PSI], x[X.ALT], x[X.POWER] = chi, h, power

    r = r_in[:N_CHANNELS]
    at_limit = ca.SX(0.0)
    if guidance is not None:
        gains = type(guidance.gains).symbolic(p[16:])
        r = guidance_commands(guidance, gains, plant, x, surf, r_in[N_CHANNELS:], r, alpha)
        if guidance.vertical is not None:
            lo, hi = plant.aero.alpha_range_rad
            edge = ca.logic_or(
                r[0] <= lo + ALPHA_MARGIN_RAD + 1e-9, r[0] >= hi - ALPHA_MARGIN_RAD - 1e-9
            )
            at_limit = ca.if_else(edge, 1.0, 0.0)
    xf_next = phi_m @ xf + gam_m @ r.T

    def forces(vt_, h_):
        air = plant.air_data(vt_, h_)
        qs = air.qbar * pp.s_ft2
        co = plant.aero.coefficients(
            alpha, beta, 0.0, 0.0, 0.0, vt_, surf[0], surf[1], surf[2], pp.xcg, pp.b_ft,
            pp.cbar_ft,
        )  # fmt: skip
        lift = qs * (co.cx * ca.sin(alpha) - co.cz * ca.cos(alpha))
        drag = -qs * (co.cx * ca.cos(alpha) + co.cz * ca.sin(alpha))
        return lift, drag, qs, co, air.mach

    def rates(y):
        vt_, gamma_, h_, power_ = y[0], y[1], y[3], y[4]
        lift, drag, _, _, mach = forces(vt_, h_)
        thrust = plant.engine.thrust(power_, h_, mach)
        # the ideal throttle law: the power whose thrust holds V' = k_V (V_ref - V)
        need = drag + m * g * ca.sin(gamma_) + m * SPEED_HOLD_PER_S * (v_ref - vt_)
        need = need / ca.cos(alpha)
        t_idle = plant.engine.thrust(0.0, h_, mach)
        t_mil = plant.engine.thrust(MIL_POWER_PERCENT, h_, mach)
        t_max = plant.engine.thrust(FULL_POWER_PERCENT, h_, mach)
        span = MIL_POWER_PERCENT
        dry = span * (need - t_idle) / (t_mil - t_idle)
        wet = span + span * (need - t_mil) / (t_max - t_mil)
        wanted = ca.fmin(ca.fmax(ca.if_else(need < t_mil, dry, wet), 0.0), FULL_POWER_PERCENT)
        normal = lift + thrust * ca.sin(alpha)
        return ca.vertcat(
            (thrust * ca.cos(alpha) - drag) / m - g * ca.sin(gamma_),
            (normal * ca.cos(bank) - m * g * ca.cos(gamma_)) / (m * vt_),
            normal * ca.sin(bank) / (m * vt_ * ca.cos(gamma_)),
            vt_ * ca.sin(gamma_),
            power_rate(power_, wanted),
        )

    y = s[:5]
    k1 = rates(y)
    k2 = rates(y + dt / 2 * k1)
    k3 = rates(y + dt / 2 * k2)
    k4 = rates(y + dt * k3)
    y_next = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    _, _, qs, co, _ = forces(vt, h)
    nz_cg = -qs * co.cz / (m * g)
    nz = nz_cg - 1.0 + STATION_FT * xf[2, 0] / g
    # full aileron's roll acceleration (its rolling and yawing moments through the inertia)
    full = plant.aero.coefficients(
        alpha, beta, 0.0, 0.0, 0.0, vt, surf[0], surface_limits_rad()[1], surf[2],
        pp.xcg, pp.b_ft, pp.cbar_ft,
    )  # fmt: skip
    level = plant.aero.coefficients(
        alpha, beta, 0.0, 0.0, 0.0, vt, surf[0], 0.0, surf[2], pp.xcg, pp.b_ft, pp.cbar_ft
    )
    c = pp.c
    qsb = qs * pp.b_ft
    available = ca.fabs(c[2] * qsb * (full.cl - level.cl) + c[3] * qsb * (full.cn - level.cn))
    out = ca.vertcat(alpha, xf[2, 2], nz, nz_cg, available, vt, h, theta, at_limit, chi, gamma)
    # accumulate [state; outputs of the state before]: column k holds step k's outputs
    sa = ca.SX.sym("sa", n_s + N_OUT)
    step = ca.Function(
        "ideal_flight_step", [s, r_in, p], [ca.vertcat(y_next, ca.vec(xf_next)), out]
    )
    zs, outs = step(sa[:n_s], r_in, p)
    acc = ca.Function("ideal_flight", [sa, r_in, p], [ca.vertcat(zs, outs)])
    rolled = acc.mapaccum("ideal_flight_run", steps)
    s0 = ca.MX.sym("s0", n_s)
    big_r = ca.MX.sym("R", r_in.numel(), steps)
    p_mx = ca.MX.sym("p", p.numel())
    res = rolled(ca.vertcat(s0, ca.MX.zeros(N_OUT)), big_r, ca.repmat(p_mx, 1, steps))
    return ca.Function("ideal_flight", [s0, big_r, p_mx], [res[n_s:, :]])


def _trim(cfg: ClosedLoopConfig, condition):
    """The truth's trim at the condition (at its c.g. when it gives one), disk-cached."""
    xcg = getattr(condition, "xcg", None)
    res = trim_point(cfg, condition.speed_fps, condition.altitude_ft, xcg)
    return res.state, res.input


def ideal_flight(
    plant: ClosedLoopConfig,
    scenario: Scenario,
    condition,
    commands: np.ndarray | None = None,
    duration_s: float | None = None,
) -> dict[str, np.ndarray]:
    """The ideal flight of ``scenario`` at ``condition`` (module docstring): ``time_s`` and
    the ``IDEAL_FLIGHT`` series, degrees where the names say so. ``ValueError`` (one line)
    when the condition does not trim. Arguments as ``check_task``'s."""
    cfg = for_scenario(plant, scenario)
    x0, u0 = _trim(cfg, condition)
    duration = scenario.duration_s if duration_s is None else float(duration_s)
    steps = int(round(duration / cfg.dt_s))
    if commands is None:
        commands = scenario.command_history(cfg.dt_s, steps, float(x0[X.ALPHA]))
    commands = np.asarray(commands, dtype=float)
    steps = commands.shape[1]
    rows = [commands]
    if cfg.guidance is not None:
        rows.append(scenario.mission_history(cfg.dt_s, steps, float(x0[X.ALT]), float(x0[X.PSI])))
    truth = _truth(cfg, getattr(condition, "xcg", None))
    fun = _rollout(truth, cfg.guidance.structure() if cfg.guidance else None, cfg.dt_s, steps)
    phi_m, gam_m = cfg.command_filter.discretize(cfg.dt_s)
    params = np.concatenate(
        [
            phi_m.ravel(order="F"),
            gam_m.ravel(),
            u0[1:],
            [condition.speed_fps],
            cfg.guidance.gains.vector() if cfg.guidance is not None else [],
        ]
    )
    xf0 = np.zeros((3, N_CHANNELS))
    xf0[0, :] = [x0[X.ALPHA], x0[X.BETA], x0[X.PHI]]
    gamma0 = 0.0  # the trim is level
    s0 = np.concatenate(
        [[x0[X.VT], gamma0, x0[X.PSI], x0[X.ALT], x0[X.POWER]], xf0.ravel(order="F")]
    )
    out = np.asarray(fun(s0, np.vstack(rows), params))
    series = dict(zip(IDEAL_FLIGHT, out, strict=True))
    for name in ("alpha_deg", "bank_accel_dps2", "roll_accel_available_dps2", "theta_deg",
                 "heading_deg", "flight_path_deg"):  # fmt: skip
        series[name] = series[name] * DEG
    return {"time_s": np.arange(steps) * cfg.dt_s, **series}


def check_task(
    plant: ClosedLoopConfig,
    scenario: Scenario,
    condition,
    limits: TaskLimits | None = None,
    commands: np.ndarray | None = None,
    duration_s: float | None = None,
) -> Feasibility:
    """Judge ``scenario`` flown at ``condition`` (anything with ``speed_fps`` and
    ``altitude_ft``, and optionally ``xcg``) against ``limits`` before flying it (module
    docstring). ``plant``: the closed loop whose truth, step, command filter and outer-loop
    gains the task is flown with (its controller plays no part). ``commands``: the alpha, beta,
    phi commands [rad] (3 x steps) when the caller moved them (a league's alpha relative to the
    trim); default the scenario's at the condition's trim."""
    limits = limits or TaskLimits()
    try:
        flight = ideal_flight(plant, scenario, condition, commands, duration_s)
    except ValueError as exc:
        why = str(exc).split("does not trim: ", 1)[-1]
        where = f"{condition.speed_fps:g} ft/s, {condition.altitude_ft:g} ft"
        return Feasibility(False, (f"the condition ({where}) does not trim: {why}",), False)
    guidance = for_scenario(plant, scenario).guidance
    return _judge(flight, guidance, limits)


def _judge(flight: dict, guidance: Guidance | None, limits: TaskLimits) -> Feasibility:
    t = flight["time_s"]
    names = ("alpha_deg", "bank_accel_dps2", "nz_g", "roll_accel_available_dps2", "speed_fps",
             "altitude_ft", "theta_deg", "alpha_at_limit")  # fmt: skip
    a_deg, bank_acc, nz, avail, vt, h, theta, sat = (flight[n] for n in names)
    h0 = float(h[0])
    reasons = []

    def first(mask):
        idx = np.flatnonzero(mask)
        return int(idx[0]) if idx.size else None

    finite = np.all(np.isfinite(np.vstack([flight[n] for n in IDEAL_FLIGHT])), axis=0)
    k = first(~finite)
    if k is not None:  # the ideal flight itself broke down (e.g. the speed went to zero)
        reasons.append(f"the ideal flight of the task breaks down at t = {t[k]:.2f} s")
        t, a_deg, bank_acc, nz, avail, vt, h, theta, sat = (
            a[:k] for a in (t, a_deg, bank_acc, nz, avail, vt, h, theta, sat)
        )
    if t.size == 0:
        return Feasibility(False, tuple(reasons))
    ratio = np.abs(bank_acc) / np.maximum(avail, 1e-12)
    worst = int(np.argmax(ratio))
    checks = (
        (a_deg < limits.alpha_min_deg, lambda i: (
            f"alpha {a_deg[i]:.1f} deg demanded at t = {t[i]:.2f} s, below "
            f"{limits.alpha_min_deg:g} deg")),
        (a_deg > limits.alpha_max_deg, lambda i: (
            f"alpha {a_deg[i]:.1f} deg demanded at t = {t[i]:.2f} s, above "
            f"{limits.alpha_max_deg:g} deg")),
        (sat > 0.5, lambda i: (
            f"the {guidance.vertical} loop asks for more lift than the aircraft has inside "
            f"the model's alpha range at t = {t[i]:.2f} s (its alpha command at the limit, the "
            f"reference at {a_deg[i]:.1f} deg, {vt[i]:.0f} ft/s)")),
        (nz < limits.nz_min_g, lambda i: (
            f"Nz {nz[i]:.3f} g at t = {t[i]:.2f} s, below {limits.nz_min_g:g} g (alpha "
            f"{a_deg[i]:.1f} deg at {vt[i]:.0f} ft/s)")),
        (nz > limits.nz_max_g, lambda i: (
            f"Nz {nz[i]:.3f} g at t = {t[i]:.2f} s, above {limits.nz_max_g:g} g (alpha "
            f"{a_deg[i]:.1f} deg at {vt[i]:.0f} ft/s)")),
        (np.abs(bank_acc) > avail, lambda i: (
            f"roll acceleration {abs(bank_acc[worst]):.0f} deg/s^2 demanded at t = "
            f"{t[worst]:.2f} s, {avail[worst]:.0f} available (full aileron)")),
        (vt < limits.speed_min_fps, lambda i: (
            f"airspeed falls to {np.min(vt):.0f} ft/s by t = {t[int(np.argmin(vt))]:.2f} s "
            f"with an ideal throttle law, below {limits.speed_min_fps:g} ft/s")),
        (h <= limits.min_altitude_ft, lambda i: (
            f"the commands fly into the ground at t = {t[i]:.2f} s (altitude "
            f"{limits.min_altitude_ft:g} ft)")),
        (np.abs(theta) > MAX_ABS_THETA_RAD * DEG, lambda i: (
            f"pitch attitude {theta[i]:.0f} deg at t = {t[i]:.2f} s, past "
            f"+-{MAX_ABS_THETA_RAD * DEG:.0f} deg (the runs' Euler-angle margin)")),
    )  # fmt: skip
    for mask, text in checks:
        i = first(mask)
        if i is not None:
            reasons.append(text(i))
    return Feasibility(
        feasible=not reasons,
        reasons=tuple(reasons),
        alpha_min_deg=float(np.min(a_deg)),
        alpha_max_deg=float(np.max(a_deg)),
        nz_min_g=float(np.min(nz)),
        nz_max_g=float(np.max(nz)),
        roll_accel_demanded_dps2=float(np.max(np.abs(bank_acc))),
        roll_accel_available_dps2=float(avail[worst]),
        speed_min_fps=float(np.min(vt)),
        speed_end_fps=float(vt[-1]),
        altitude_min_ft=float(np.min(h)),
        altitude_change_max_ft=float(np.max(np.abs(h - h0))),
    )


__all__ = [
    "FULL_POWER_PERCENT",
    "IDEAL_FLIGHT",
    "SPEED_HOLD_PER_S",
    "Feasibility",
    "TaskLimits",
    "check_task",
    "ideal_flight",
]
