"""One closed-loop step (plant + command filter + controller + autothrottle), as CasADi SX.

Closed-loop state, in order (see ``Layout``):
    plant x (13) | actuator positions (3, with actuators) | filter state (9: per channel
    [x1d, x1d_dot, x1d_ddot], channels alpha, beta, phi) | NN weights (adaptive only) |
    autothrottle integral (1) | last surface command (3)

Per-run numbers are inputs, never baked-in constants, so one compilation serves a whole campaign:
    commands r_k (3 per step), and the run parameters ``RunParams`` (airspeed reference, trim
    throttle, the 13 modeling-error factors, plant mass/inertia/c.g., actuator lag and
    effectiveness).

Control is either continuous (the controller inside every RK4 stage, weights integrated with the
plant) or sampled-data (controller evaluated at the start of each step and held, zero-order
hold; weights advanced by forward Euler at the control rate). The command filter is propagated
exactly (zero-order hold on r) at the RK4 stage times.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from flightctl.control.autothrottle import Autothrottle
from flightctl.control.backstepping import (
    BacksteppingGains,
    backstepping_law,
    backstepping_terms,
    lyapunov_v1,
)
from flightctl.control.command_filter import CommandFilter
from flightctl.control.neural import AdaptiveGains, adaptive_law
from flightctl.control.two_timescale import two_timescale_law
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.model.aero.base import AeroModel
from flightctl.model.aero.morelli import MorelliAero
from flightctl.model.atmosphere import US1976
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X

CONTROLLERS = ("backstepping", "adaptive", "two-timescale")
SPEED_MODES = ("autothrottle", "fixed_throttle", "frozen_v")
CONTROL_MODES = ("continuous", "sampled")


@dataclass(frozen=True)
class ClosedLoopConfig:
    """The structure of a closed-loop run (what changes the compiled function)."""

    controller: str = "backstepping"
    """"backstepping" (Theorem 1), "adaptive" (Theorem 2) or "two-timescale" (Fig. 1)"""
    plant_aero: AeroModel = field(default_factory=MorelliAero)
    """the truth's aerodynamics (Morelli; TableAero for a realistic mismatch)"""
    model_aero: AeroModel = field(default_factory=MorelliAero)
    """the controller's aerodynamics (the paper's: Morelli), before the modeling error"""
    atmosphere: object = field(default_factory=US1976)
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    adaptive: AdaptiveGains = field(default_factory=AdaptiveGains)
    command_filter: CommandFilter = field(default_factory=CommandFilter)
    speed_mode: str = "autothrottle"
    autothrottle: Autothrottle = field(default_factory=Autothrottle)
    actuators: Actuators | None = None
    dt_s: float = 0.005
    """RK4 step [s]"""
    control_mode: str = "sampled"
    control_period_steps: int = 1
    """sampled mode: the controller runs every this many RK4 steps (zero-order hold between)"""
    """"sampled": controller at every step, held (ZOH); "continuous": inside every RK4 stage"""
    clip_surfaces: bool = True
    """saturate surface commands at the position limits (a safety net)"""

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"unknown controller {self.controller!r}: use one of {', '.join(CONTROLLERS)}"
            )
        if self.speed_mode not in SPEED_MODES:
            raise ValueError(
                f"unknown speed mode {self.speed_mode!r}: use one of {', '.join(SPEED_MODES)}"
            )
        if self.control_mode not in CONTROL_MODES:
            raise ValueError(
                f"unknown control mode {self.control_mode!r}: use one of {', '.join(CONTROL_MODES)}"
            )
        if (
            int(self.control_period_steps) != self.control_period_steps
            or self.control_period_steps < 1
        ):
            raise ValueError("control_period_steps must be a whole number >= 1")
        if self.control_mode == "continuous" and self.control_period_steps != 1:
            raise ValueError(
                "continuous control has no control period: use control_mode "
                "'sampled' for a slower controller"
            )
        if not (self.dt_s > 0 and np.isfinite(self.dt_s)):
            raise ValueError(f"dt_s = {self.dt_s} must be a positive number of seconds")


PLANT_PARAM_NAMES = (
    "mass_slug",
    "ixx_slug_ft2",
    "iyy_slug_ft2",
    "izz_slug_ft2",
    "ixz_slug_ft2",
    "xcg",
)


@dataclass(frozen=True)
class RunParams:
    """Numbers of one run that are inputs of the compiled function."""

    v_ref_fps: float
    throttle_trim: float
    moment_factors: tuple = (0.0,) * 13
    """13 relative errors of the controller's moment model (Table 1 order)"""
    plant_params: tuple = ()
    """(mass, Ixx, Iyy, Izz, Ixz, xcg) of the truth; empty: nominal"""
    actuator_tau_s: float = field(default_factory=lambda: Actuators().time_constant_s)
    """actuator time constant [s] (used with actuators only)"""
    effectiveness: tuple = (1.0, 1.0, 1.0)
    """multipliers of the truth's (elevator, aileron, rudder) effectiveness"""

    def __post_init__(self) -> None:
        for name, want in (
            ("moment_factors", (13,)),
            ("plant_params", (0, 6)),
            ("effectiveness", (3,)),
        ):
            got = len(getattr(self, name))
            if got not in want:
                raise ValueError(
                    f"RunParams.{name} needs {' or '.join(map(str, want))} values, got {got}"
                )

    def vector(self) -> np.ndarray:
        """The params input of the compiled run (layout ``PARAM_SLICES``)."""
        plant = self.plant_params or nominal_plant_params()
        vec = np.concatenate(
            [
                [self.v_ref_fps, self.throttle_trim],
                self.moment_factors,
                plant,
                [self.actuator_tau_s],
                self.effectiveness,
            ]
        ).astype(float)
        assert vec.size == N_RUN_PARAMS
        return vec


def _param_slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, n in (
        ("v_ref", 1),
        ("throttle_trim", 1),
        ("moment_factors", 13),
        ("plant_params", len(PLANT_PARAM_NAMES)),
        ("actuator_tau", 1),
        ("effectiveness", 3),
    ):
        out[name] = slice(i, i + n)
        i += n
    return out


PARAM_SLICES = _param_slices()
"""where each run parameter sits in the params input of the compiled run"""
N_RUN_PARAMS = max(sl.stop for sl in PARAM_SLICES.values())


def nominal_plant_params() -> tuple:
    p = f16_params(inertia_constants="exact")
    return tuple(float(getattr(p, n)) for n in PLANT_PARAM_NAMES)


@dataclass(frozen=True)
class Layout:
    """Slices of the closed-loop state."""

    plant: slice
    actuators: slice
    filter: slice
    weights: slice
    integral: slice
    u_last: slice
    throttle_held: slice
    phase: slice
    """steps since the last control sample (sampled-data control)"""
    size: int

    @staticmethod
    def of(cfg: ClosedLoopConfig) -> Layout:
        n_act = 3 if cfg.actuators is not None else 0
        n_w = cfg.adaptive.n_weights if cfg.controller == "adaptive" else 0
        sizes = [
            ("plant", NX),
            ("actuators", n_act),
            ("filter", 9),
            ("weights", n_w),
            ("integral", 1),
            ("u_last", 3),
            ("throttle_held", 1),
            ("phase", 1),
        ]
        out, i = {}, 0
        for name, n in sizes:
            out[name] = slice(i, i + n)
            i += n
        return Layout(size=i, **out)


OUTPUT_NAMES = (
    "de_cmd",
    "da_cmd",
    "dr_cmd",
    "throttle",
    "lyapunov",
    "weight_norm",
    "det_g1",
    "g2_ratio",
    "alpha_dot",
    "beta_dot",
    "phi_dot",
)
"""per-step outputs of the compiled step, in order"""


def _hadamard_ratio(m):
    """|det M| / prod(column norms): 1 for orthogonal columns, 0 when singular."""
    cols = [ca.norm_2(m[:, j]) for j in range(3)]
    return ca.fabs(ca.det(m)) / (cols[0] * cols[1] * cols[2] + 1e-300)


class _Model:
    """The controller's model and the truth plant for a config (SX symbols for run params)."""

    def __init__(self, cfg: ClosedLoopConfig, params):
        self.cfg = cfg
        base = f16_params(inertia_constants="exact")
        self.model = F16(aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=base)
        plant_params = params[PARAM_SLICES["plant_params"]]
        truth_params = replace(
            base, **{n: plant_params[i] for i, n in enumerate(PLANT_PARAM_NAMES)}
        )
        self.truth = F16(aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=truth_params)
        self.v_ref = params[PARAM_SLICES["v_ref"]]
        self.throttle_trim = params[PARAM_SLICES["throttle_trim"]]
        self.factors = params[PARAM_SLICES["moment_factors"]]
        self.tau = params[PARAM_SLICES["actuator_tau"]]
        self.eff = params[PARAM_SLICES["effectiveness"]]


def _control(m: _Model, x, ref, weights, integral, u_last):
    """Surface command, throttle, weight rates, integral rate and diagnostics at one instant."""
    cfg = m.cfg
    # The controller knows the engine model: thrust from the measured power state.
    thrust = m.model.thrust(x)
    factors = m.factors
    w_dot = ca.SX(0, 1)
    if cfg.controller == "two-timescale":
        u, z1, z2, split = two_timescale_law(m.model, x, thrust, ref, cfg.gains, factors)
        lyap = 0.5 * (ca.sumsqr(z1) + ca.sumsqr(z2))
        zhat = ca.SX(0.0)
    else:
        terms = backstepping_terms(m.model, x, thrust, ref, cfg.gains, factors)
        split = terms.split
        lyap = lyapunov_v1(terms)
        if cfg.controller == "backstepping":
            u = backstepping_law(terms, cfg.gains)
            zhat = ca.SX(0.0)
        else:
            u, w_dot, zhat, _ = adaptive_law(terms, weights, cfg.adaptive, cfg.gains.k2, u_last)
    if cfg.clip_surfaces:
        lim = surface_limits_rad()
        u = ca.vertcat(*[ca.fmin(ca.fmax(u[i], -lim[i]), lim[i]) for i in range(3)])
    if cfg.speed_mode == "autothrottle":
        throttle, int_dot = cfg.autothrottle.law(m.v_ref, x[X.VT], integral, m.throttle_trim)
    else:
        throttle, int_dot = m.throttle_trim, ca.SX(0.0)
    diag = ca.vertcat(lyap, zhat, ca.det(split.g1), _hadamard_ratio(split.g2))
    return u, throttle, w_dot, int_dot, diag


def _plant_rates(m: _Model, x, act, u_cmd, throttle):
    """d/dt of the plant and actuator states for a surface command held constant."""
    cfg = m.cfg
    if cfg.actuators is not None:
        surf = act
        act_dot = cfg.actuators.rates(act, u_cmd, m.tau)
    else:
        surf = u_cmd
        act_dot = ca.SX(0, 1)
    u_plant = ca.vertcat(throttle, m.eff[0] * surf[0], m.eff[1] * surf[1], m.eff[2] * surf[2])
    xdot = state_derivative(x, u_plant, m.truth)
    if cfg.speed_mode == "frozen_v":
        xdot[X.VT] = 0.0
    return xdot, act_dot


def build_step(cfg: ClosedLoopConfig) -> ca.Function:
    """``step(z, r, params) -> (z_next, outputs)``: one RK4 step of ``dt_s``."""
    lay = Layout.of(cfg)
    z = ca.SX.sym("z", lay.size)
    r = ca.SX.sym("r", 3)
    params = ca.SX.sym("params", N_RUN_PARAMS)
    m = _Model(cfg, params)
    dt = cfg.dt_s

    phi_h, gam_h = cfg.command_filter.discretize(dt / 2)
    phi_f, gam_f = cfg.command_filter.discretize(dt)
    xf = ca.reshape(z[lay.filter], 3, 3)  # column j = channel j's [x, x_dot, x_ddot]

    def filter_at(phi, gam):
        return ca.DM(phi) @ xf + ca.DM(gam) @ r.T

    filt = {0: xf, 1: filter_at(phi_h, gam_h), 2: filter_at(phi_f, gam_f)}

    def ref_of(f):
        return (f[0, :].T, f[1, :].T, f[2, :].T)

    u_last = z[lay.u_last]

    def rates(zz, stage, held=None):
        x = zz[lay.plant]
        act = zz[lay.actuators]
        if held is None:
            u, thr, w_dot, int_dot, diag = _control(
                m, x, ref_of(filt[stage]), zz[lay.weights], zz[lay.integral], u_last
            )
        else:
            u, thr, w_dot, int_dot, diag = held
        xdot, act_dot = _plant_rates(m, x, act, u, thr)
        parts = [xdot, act_dot, ca.DM.zeros(9), w_dot, int_dot, ca.DM.zeros(5)]
        return ca.vertcat(*parts), (u, thr, diag, xdot)

    if cfg.control_mode == "continuous":
        k1, info = rates(z, 0)
        k2, _ = rates(z + dt / 2 * k1, 1)
        k3, _ = rates(z + dt / 2 * k2, 1)
        k4, _ = rates(z + dt * k3, 2)
        z_next = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    else:
        # Sampled data: a new control every ``control_period_steps`` steps, held in between.
        n_hold = cfg.control_period_steps
        phase = z[lay.phase]
        sample = phase < 0.5
        u_new, thr_new, w_dot_h, int_dot_h, diag_h = _control(
            m, z[lay.plant], ref_of(filt[0]), z[lay.weights], z[lay.integral], u_last
        )
        u_h = ca.if_else(sample, u_new, u_last)
        thr_h = ca.if_else(sample, thr_new, z[lay.throttle_held])
        held = (u_h, thr_h, w_dot_h, int_dot_h, diag_h)
        k1, info = rates(z, 0, held)
        k2, _ = rates(z + dt / 2 * k1, 1, held)
        k3, _ = rates(z + dt / 2 * k2, 1, held)
        k4, _ = rates(z + dt * k3, 2, held)
        z_next = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        # Weights and the integral: forward Euler over the control period, at the sample
        # instants (theory note Sec. 4).
        period = n_hold * dt
        z_next[lay.weights] = z[lay.weights] + ca.if_else(
            sample, period * w_dot_h, ca.DM.zeros(w_dot_h.shape)
        )
        z_next[lay.integral] = z[lay.integral] + ca.if_else(sample, period * int_dot_h, 0.0)
        z_next[lay.phase] = ca.if_else(phase + 1 >= n_hold, 0.0, phase + 1)
    u, thr, diag, xdot = info
    z_next[lay.filter] = ca.vec(filt[2])
    z_next[lay.u_last] = u
    z_next[lay.throttle_held] = thr
    outputs = ca.vertcat(u, thr, diag, xdot[X.ALPHA], xdot[X.BETA], xdot[X.PHI])
    # Common-subexpression elimination across the controller, the plant and the RK4 stages
    # (the affine split and the plant share the aero polynomials).
    both = ca.cse(ca.vertcat(z_next, outputs))
    z_next, outputs = both[: lay.size], both[lay.size :]
    return ca.Function(
        "closed_loop_step",
        [z, r, params],
        [z_next, outputs],
        ["z", "r", "params"],
        ["z_next", "outputs"],
    )


def initial_state(
    cfg: ClosedLoopConfig, x0: np.ndarray, u0_surfaces: np.ndarray, throttle0: float = 0.0
) -> np.ndarray:
    """Closed-loop state at t = 0: trimmed plant, filter at rest on x1(0), initial weights."""
    lay = Layout.of(cfg)
    z = np.zeros(lay.size)
    z[lay.plant] = x0
    if cfg.actuators is not None:
        z[lay.actuators] = u0_surfaces
    xf = np.zeros((3, 3))
    xf[0, :] = [x0[X.ALPHA], x0[X.BETA], x0[X.PHI]]
    z[lay.filter] = xf.ravel(order="F")
    if cfg.controller == "adaptive":
        z[lay.weights] = cfg.adaptive.initial_weights()
    z[lay.u_last] = u0_surfaces
    z[lay.throttle_held] = throttle0
    return z
