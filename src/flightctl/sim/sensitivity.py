"""Exact sensitivities of a closed-loop run: a smooth cost and its gradient w.r.t. the gains.

The cost of a run (``CostWeights``; e = x1 - x1d in deg, u the surface commands, T = N dt)::

    J = sum_c w_c mean_k e_c^2                          (weighted mean squared tracking error)
      + w_rate  mean_{k,s} (du_s/dt)^2                  (squared surface-command rate, deg/s)
      + w_limit mean_k sum_s (u_s / u_s,max)^p           (smooth penalty near the position limits)
      + w_max   sqrt( MLSE_beta_e(w_c e_c^2) )           (optional smooth max of the error, deg)

with MLSE_b(x) = (1/b) log mean exp(b x) over the steps and channels: a smooth maximum between
the mean and the max of x that tends to the max as b grows (at most log(count)/b below it).

The constraint values of a tuning come with it: ``effort`` = mean square surface-command rate
[(deg/s)^2] (its root is exactly ``metrics.effort.rms_surface_rate_dps``), and ``deflection`` =
LSE_beta_d((u_s / u_s,max)^2) with LSE_b(x) = (1/b) log sum exp(b x): a smooth upper bound (at
most log(count)/b above it) of the largest squared deflection as a fraction of the limit, so
``deflection <= 1`` means that no surface is held at its limit.

The cost is accumulated along the run as extra states (sums, running log-sum-exps, exact maxima
for the report), so the run with its cost is one rolled step ``G``. The gradient is reverse-mode
AD written out: the run is rolled forward with ``mapaccum`` (all states kept), then the adjoint
of ``G`` (``jtimes`` of the step's SX expressions, transposed, one column per differentiated
output; ``cse`` applied) is rolled backward over the stored states with ``fold`` (only the final
adjoint is kept), the adjoint of the parameters accumulated on the way, and the filter's
discretisation is chained in at the end. (CasADi's own reverse mode through the nested
``mapaccum`` re-runs the forward pass at every nesting level; this runs it once: the gradient
of the cost alone costs about 3.7 runs.) The whole function is generated to C and cached like
the run (``compile_cached``), keyed by the structure, the steps, the weights and the outputs.

``sensitivity_function(cfg, steps, weights, outputs)`` returns
``f(z0, R[3 x steps], params) -> (values[len(VALUE_NAMES)], jacobian[len(outputs) x n_gains],
jacobian_z0[len(outputs) x nz])``, with the inputs of ``simulate.run_function``, the gains in
``ClosedLoopConfig.gain_names`` order and the initial closed-loop state in ``Layout`` order;
``evaluate`` is the NumPy front end for one run or a batch. ``adjoint_run`` is the same engine
for any quantity accumulated along a run (falsification's robustness: ``flightctl.falsify``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl.model.actuators import surface_limits_rad
from flightctl.model.state import X
from flightctl.sim.closed_loop import (
    N_FILTER_COEFFS,
    ClosedLoopConfig,
    Layout,
    build_step,
    filter_coefficients,
    n_run_params,
    param_slices,
)
from flightctl.sim.compile import CompileInfo, call_numpy, compile_cached, memo
from flightctl.sim.simulate import estimate_memory_bytes
from flightctl.units import DEG_PER_RAD as DEG

OUTPUTS = ("cost", "effort", "deflection")
"""the differentiable outputs: J, mean square surface rate [(deg/s)^2], smooth max of
(u / u_max)^2 [-]"""

VALUE_NAMES = (
    "cost",
    "effort",
    "deflection",
    "error_term",
    "rate_term",
    "limit_term",
    "smooth_max_error_deg",
    "ms_error_alpha_deg2",
    "ms_error_beta_deg2",
    "ms_error_phi_deg2",
    "max_abs_error_alpha_deg",
    "max_abs_error_beta_deg",
    "max_abs_error_phi_deg",
    "rms_surface_rate_dps",
    "max_deflection_frac",
    "smooth_max_deflection_frac",
)
"""what ``values`` holds, in order (the three ``OUTPUTS`` first; the exact maxima are reported,
not differentiated)"""

_LSE_START = -700.0
"""initial value of a running log-sum-exp (exp(-700) ~ 1e-304: an empty sum, without -inf)"""

# cost states, accumulated along the run
_C_E2 = slice(0, 3)  # mean over the steps of e_c^2 [deg^2], c = alpha, beta, phi
_C_RATE = 3  # mean over steps and surfaces of (du/dt)^2 [(deg/s)^2] (metric convention)
_C_LIMIT = 4  # mean over steps of sum_s (u_s/u_max)^p
_C_LSE_E = 5  # running log sum exp(beta_e w_c e_c^2)
_C_LSE_D = 6  # running log sum exp(beta_d (u_s/u_max)^2)
_C_DEFL = 7  # exact max |u_s| / u_max
_C_EMAX = slice(8, 11)  # exact max |e_c| [deg]
_C_STARTED = 11  # 0 at the first step, then 1 (the first command has no predecessor)
N_COST_STATES = 12


@dataclass(frozen=True)
class CostWeights:
    """Weights of the run cost (module docstring). Plain numbers, units in the names."""

    error_per_deg2: tuple[float, float, float] = (1.0, 1.0, 1.0)
    """w_c: weights of the mean squared alpha, beta, phi errors [1/deg^2]"""
    rate_per_dps2: float = 1e-3
    """w_rate: weight of the mean squared surface-command rate [1/(deg/s)^2]"""
    limit: float = 1.0
    """w_limit: weight of the limit penalty mean sum (u/u_max)^p [-]"""
    limit_power: int = 8
    """p: even power of the limit penalty (small far from the limits, 1 at a limit)"""
    smooth_max_per_deg: float = 0.0
    """w_max: weight of the smooth max of the weighted error [1/deg]; 0: off"""
    smooth_max_beta_per_deg2: float = 10.0
    """beta_e: sharpness of the smooth max of w_c e_c^2 [1/deg^2]"""
    deflection_beta: float = 400.0
    """beta_d: sharpness of the smooth max of (u/u_max)^2 (upper bound within log(3N)/beta_d)"""

    def __post_init__(self) -> None:
        w = tuple(float(v) for v in self.error_per_deg2)
        if len(w) != 3 or not all(math.isfinite(v) and v >= 0 for v in w):
            raise ValueError(
                f"error_per_deg2 needs 3 finite weights >= 0, got {self.error_per_deg2}"
            )
        object.__setattr__(self, "error_per_deg2", w)
        for name in ("rate_per_dps2", "limit", "smooth_max_per_deg"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        for name in ("smooth_max_beta_per_deg2", "deflection_beta"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")
            object.__setattr__(self, name, float(v))
        p = self.limit_power
        if isinstance(p, bool) or int(p) != p or p < 2 or p % 2:
            raise ValueError(f"limit_power must be an even whole number >= 2, got {p!r}")
        object.__setattr__(self, "limit_power", int(p))

    def to_dict(self) -> dict:
        return {
            "error_per_deg2": list(self.error_per_deg2),
            "rate_per_dps2": self.rate_per_dps2,
            "limit": self.limit,
            "limit_power": self.limit_power,
            "smooth_max_per_deg": self.smooth_max_per_deg,
            "smooth_max_beta_per_deg2": self.smooth_max_beta_per_deg2,
            "deflection_beta": self.deflection_beta,
        }


def _logaddexp(terms):
    """log(sum exp(terms)), stable (the max is taken out; its derivative cancels exactly)."""
    m = terms[0]
    for t in terms[1:]:
        m = ca.fmax(m, t)
    return m + ca.log(sum(ca.exp(t - m) for t in terms))


def cost_states_initial() -> np.ndarray:
    """The cost states at t = 0."""
    c = np.zeros(N_COST_STATES)
    c[_C_LSE_E] = c[_C_LSE_D] = _LSE_START
    return c


def _cost_update(cfg: ClosedLoopConfig, weights: CostWeights, steps: int, z, z_next, u, c):
    """The cost states after one step: ``z`` -> ``z_next`` under surface command ``u``."""
    lay = Layout.of(cfg)
    lim = surface_limits_rad()
    f0 = lay.filter.start
    x1 = [z_next[X.ALPHA], z_next[X.BETA], z_next[X.PHI]]
    e = [(x1[j] - z_next[f0 + 3 * j]) * DEG for j in range(3)]
    w = weights.error_per_deg2
    inv_n = 1.0 / steps
    u_prev = z[lay.u_last]
    rate = [(u[s] - u_prev[s]) * (DEG / cfg.dt_s) for s in range(3)]
    ratio = [u[s] / lim[s] for s in range(3)]
    started = c[_C_STARTED]
    out = [c[i] + inv_n * e[i] ** 2 for i in range(3)]
    out.append(c[_C_RATE] + started * sum(r**2 for r in rate) * (inv_n / 3.0))
    out.append(c[_C_LIMIT] + inv_n * sum(q**weights.limit_power for q in ratio))
    be, bd = weights.smooth_max_beta_per_deg2, weights.deflection_beta
    out.append(_logaddexp([c[_C_LSE_E], *[be * w[j] * e[j] ** 2 for j in range(3)]]))
    out.append(_logaddexp([c[_C_LSE_D], *[bd * q**2 for q in ratio]]))
    defl = c[_C_DEFL]
    for q in ratio:
        defl = ca.fmax(defl, ca.fabs(q))
    out.append(defl)
    out += [ca.fmax(c[8 + j], ca.fabs(e[j])) for j in range(3)]
    out.append(ca.SX(1.0))
    return ca.vertcat(*out)


def _final_values(weights: CostWeights, steps: int, c):
    """``VALUE_NAMES`` from the final cost states (SX)."""
    w = weights.error_per_deg2
    err = sum(w[j] * c[j] for j in range(3))
    rate = weights.rate_per_dps2 * c[_C_RATE]
    limit = weights.limit * c[_C_LIMIT]
    # the mean-normalised log-sum-exp: between the mean and the max of w_c e_c^2, -> max as
    # beta grows (a lower bound: no bias from the number of samples)
    smax = ca.sqrt(
        ca.fmax(c[_C_LSE_E] - math.log(3 * steps), 0.0) / weights.smooth_max_beta_per_deg2
    )
    cost = (
        err
        + rate
        + limit
        + (weights.smooth_max_per_deg * smax if weights.smooth_max_per_deg else 0)
    )
    dsq = c[_C_LSE_D] / weights.deflection_beta
    return ca.vertcat(
        cost,
        c[_C_RATE],
        dsq,
        err,
        rate,
        limit,
        smax,
        c[0],
        c[1],
        c[2],
        c[8],
        c[9],
        c[10],
        ca.sqrt(c[_C_RATE]),
        c[_C_DEFL],
        ca.sqrt(ca.fmax(dsq, 0.0)),
    )


def _check_outputs(outputs) -> tuple[str, ...]:
    outputs = tuple(outputs)
    bad = [o for o in outputs if o not in OUTPUTS]
    if bad or not outputs or len(set(outputs)) != len(outputs):
        raise ValueError(
            f"outputs {outputs!r}: choose one or more distinct of {', '.join(OUTPUTS)}"
        )
    return outputs


def adjoint_run(
    cfg: ClosedLoopConfig, steps: int, accumulate, c0, final, rows, name: str = "run_sensitivity"
) -> ca.Function:
    """A run with quantities accumulated along it, and the reverse-mode derivatives of some of
    its final values w.r.t. the gains and the initial state (the engine of this module).

    ``accumulate(z, z_next, outputs, c) -> c_next`` (SX) updates the accumulated states ``c``
    (``c0`` at t = 0, a vector) over one step ``z -> z_next`` with the step's ``outputs``;
    ``final(z_N, c_N) -> values`` (SX vector) reads the last state; ``rows`` index the values
    to differentiate. Returns the uncompiled MX function
    ``f(z0, R, params) -> (values, d values[rows] / d gains, d values[rows] / d z0)``."""
    steps = int(steps)
    if steps < 1:
        raise ValueError(f"steps = {steps} must be at least 1")
    cfg = cfg.structure()
    lay = Layout.of(cfg)
    c0 = np.asarray(c0, dtype=float).ravel()
    nz, nc = lay.size, c0.size
    nzc = nz + nc
    n_p = n_run_params(cfg)
    n_pe = n_p + N_FILTER_COEFFS
    gains_sl = param_slices(cfg)["gains"]
    n_g = gains_sl.stop - gains_sl.start
    if gains_sl.stop != n_p:
        raise ValueError("the gains must be the last run parameters (closed_loop layout)")
    # differentiated: the gains and the filter coefficients after them (the end of params_ext)
    n_ps = n_pe - gains_sl.start
    rows = list(rows)
    k = len(rows)

    # One step of the run with its accumulation: G(zc, r, params_ext) -> zc_next.
    step = build_step(cfg)
    n_r = step.size1_in(1)  # the commands (and whatever else the loop takes per step)
    zc = ca.SX.sym("zc", nzc)
    r = ca.SX.sym("r", n_r)
    pe = ca.SX.sym("params", n_pe)
    z, c = zc[:nz], zc[nz:]
    z_next, outs = step(z, r, pe)
    zc_next = ca.vertcat(z_next, accumulate(z, z_next, outs, c))
    g_step = ca.Function(f"{name}_step", [zc, r, pe], [ca.cse(zc_next)])

    # Its adjoint: acc = [vec(zbar) (nzc x k); vec(pbar) (n_ps x k)] at step k+1 -> at step k.
    zbar = ca.SX.sym("zbar", nzc, k)
    pbar = ca.SX.sym("pbar", n_ps, k)
    v = ca.jtimes(zc_next, ca.vertcat(zc, pe[gains_sl.start :]), zbar, True)
    acc = ca.vertcat(ca.vec(zbar), ca.vec(pbar))
    acc_prev = ca.vertcat(ca.vec(v[:nzc, :]), ca.vec(pbar + v[nzc:, :]))
    b_step = ca.Function(f"{name}_adjoint", [acc, zc, r, pe], [ca.cse(acc_prev)])

    # Final values and their sensitivity to the final state (plant and accumulated).
    zf = ca.SX.sym("z_last", nz)
    cf = ca.SX.sym("c", nc)
    vals = final(zf, cf)
    fin = ca.Function(
        f"{name}_values", [zf, cf], [vals, ca.jacobian(vals[rows], ca.vertcat(zf, cf))]
    )
    # The filter's discretisation as a function of the gains (chained in at the end).
    p_sx = ca.SX.sym("p", n_p)
    coeffs = filter_coefficients(cfg, p_sx)
    coeff_fn = ca.Function(
        f"{name}_filter_jac", [p_sx], [coeffs, ca.jacobian(coeffs, p_sx[gains_sl])]
    )

    z0 = ca.MX.sym("z0", nz)
    cmds = ca.MX.sym("r", n_r, steps)
    params = ca.MX.sym("params", n_p)
    coef, coef_jac = coeff_fn(params)
    p_ext = ca.repmat(ca.vertcat(params, coef), 1, steps)
    zc0 = ca.vertcat(z0, ca.DM(c0))
    zcs = g_step.mapaccum(f"{name}_forward", steps)(zc0, cmds, p_ext)
    values, seed = fin(zcs[:nz, steps - 1], zcs[nz:, steps - 1])
    acc_n = ca.vertcat(ca.vec(seed.T), ca.MX.zeros(n_ps * k, 1))
    states_in = ca.horzcat(zc0, zcs[:, : steps - 1])  # the input state of each step
    acc_0 = b_step.fold(steps)(acc_n, states_in[:, ::-1], cmds[:, ::-1], p_ext)
    zb = ca.reshape(acc_0[: nzc * k], nzc, k)
    pb = ca.reshape(acc_0[nzc * k :], n_ps, k)
    gbar = pb[:n_g, :] + coef_jac.T @ pb[n_g:, :]
    return ca.Function(
        name,
        [z0, cmds, params],
        [values, gbar.T, zb[:nz, :].T],
        ["z0", "r", "params"],
        ["values", "jacobian", "jacobian_z0"],
    )


def build_sensitivity(
    cfg: ClosedLoopConfig, steps: int, weights: CostWeights, outputs=OUTPUTS
) -> ca.Function:
    """The (uncompiled) MX function of ``sensitivity_function``."""
    outputs = _check_outputs(outputs)
    steps = int(steps)
    structure = cfg.structure()

    def accumulate(z, z_next, outs, c):
        return _cost_update(structure, weights, steps, z, z_next, outs[0:3], c)

    def final(z_last, c):
        return _final_values(weights, steps, c)

    return adjoint_run(
        structure,
        steps,
        accumulate,
        cost_states_initial(),
        final,
        [OUTPUTS.index(o) for o in outputs],
    )


_FUNCTIONS: dict = memo()


def sensitivity_function(
    cfg: ClosedLoopConfig,
    steps: int,
    weights: CostWeights | None = None,
    outputs=OUTPUTS,
    compiled: bool = True,
) -> tuple[ca.Function, CompileInfo]:
    """``f(z0, R, params) -> (values, jacobian, jacobian_z0)``: ``values`` as ``VALUE_NAMES``;
    ``jacobian`` (len(outputs) x n_gains) the derivatives of ``outputs`` w.r.t. the gains
    (``cfg.gain_names()`` order), ``jacobian_z0`` (len(outputs) x nz) w.r.t. the initial
    closed-loop state. Built once per structure, steps, weights and outputs; compiled and
    disk-cached like the run."""
    weights = weights or CostWeights()
    outputs = _check_outputs(outputs)
    structure = cfg.structure()
    key = (structure, int(steps), weights, outputs, compiled)
    if key in _FUNCTIONS:
        return _FUNCTIONS[key]
    description = (
        f"{structure!r}|steps={int(steps)}|weights={weights!r}|outputs={outputs}|sensitivity-v3"
    )

    def build() -> ca.Function:
        return build_sensitivity(structure, steps, weights, outputs)

    if compiled:
        fun, info = compile_cached(
            "run_sensitivity",
            description,
            build,
            code_of=structure,
            graph=lambda: build_step(structure),
        )
    else:
        fun, info = build(), CompileInfo("vm", False)
    _FUNCTIONS[key] = (fun, info)
    return fun, info


@dataclass(frozen=True)
class Sensitivity:
    """Values and gradients of one or more runs."""

    values: dict[str, np.ndarray]
    """``VALUE_NAMES`` -> one value per run"""
    gradients: dict[str, np.ndarray]
    """each differentiated output -> (runs, n_gains) derivatives w.r.t. the gains"""
    gain_names: tuple[str, ...] = field(default=())
    state_gradients: dict[str, np.ndarray] = field(default_factory=dict)
    """each differentiated output -> (runs, nz) derivatives w.r.t. the initial closed-loop
    state (``Layout`` order: the plant's 13 states first)"""

    def gradient(self, output: str = "cost", run: int = 0) -> dict[str, float]:
        """gain name -> d output / d gain of one run."""
        return dict(zip(self.gain_names, self.gradients[output][run].tolist(), strict=True))


class _Batched:
    """A sensitivity function mapped over n runs on threads (built once per n and workers)."""

    def __init__(self) -> None:
        self._cache: dict = {}

    def get(self, fun: ca.Function, n: int, workers: int) -> ca.Function:
        key = (id(fun), n, workers)
        if key not in self._cache:
            self._cache[key] = (fun, fun.map(n, "thread", workers) if n > 1 else fun)
        return self._cache[key][1]


_BATCHED = _Batched()


SENSITIVITY_BYTES_PER_INPUT = 60.0
"""memory of evaluating runs side by side per number of their per-step inputs [bytes]: the
flattened copy CasADi reads, the dense sparsity patterns the batched function keeps, and
building them (measured 48 bytes: 800 runs of 600 steps)"""
SENSITIVITY_WORK_PER_STATE = 9.0
"""numbers per step and run state a thread's work vector holds (the forward pass's states,
kept for the adjoint, and their reversed copies; measured 6.1 to 8.4)"""
SENSITIVITY_WORK_PER_PARAM = 2.0
"""... and per step and run parameter (the parameters repeated over the steps, and reversed)"""
SENSITIVITY_COMPILE_FACTOR = 5.0
"""compiling the gradient: this many times the estimate of compiling the run (the adjoint
step's code is larger than the step's; measured, this process and gcc: 288 MB for backstepping,
403 MB for the adaptive law, 4.1 and 4.5 times their runs')"""


def sensitivity_memory_bytes(cfg: ClosedLoopConfig, steps: int, runs: int, workers: int) -> dict:
    """Memory [bytes] of ``evaluate`` on ``runs`` runs of ``steps`` steps on ``workers``
    threads: ``inputs`` (the per-step inputs side by side), ``work`` (each thread's work
    vector: the forward pass is kept for the adjoint) and ``compile`` (building the gradient)."""
    nzc = Layout.of(cfg).size + N_COST_STATES
    n_pe = n_run_params(cfg) + N_FILTER_COEFFS
    per_step = SENSITIVITY_WORK_PER_STATE * nzc + SENSITIVITY_WORK_PER_PARAM * n_pe
    return {
        "inputs": SENSITIVITY_BYTES_PER_INPUT * cfg.n_step_inputs * float(steps) * runs,
        "work": 8.0 * per_step * float(steps) * max(1, min(int(workers), runs)),
        "compile": SENSITIVITY_COMPILE_FACTOR * estimate_memory_bytes(cfg, 1)["compile"],
    }


def evaluate(
    cfg: ClosedLoopConfig,
    z0s,
    commands,
    params,
    weights: CostWeights | None = None,
    outputs=OUTPUTS,
    workers: int = 1,
    compiled: bool = True,
) -> Sensitivity:
    """Values and gain gradients of runs.

    ``z0s`` (nz x n or nz), ``commands`` (r x steps, or r x n*steps for n runs side by side; r
    = 3 commands, or the loop's ``n_step_inputs``),
    ``params`` (n_params x n or n_params, ``RunParams.vector`` layout: the gains are the loop's
    ``gain_names``). ``workers`` CasADi threads when n > 1."""
    outputs = _check_outputs(outputs)
    z0s = np.asarray(z0s, dtype=float)
    z0s = z0s[:, None] if z0s.ndim == 1 else z0s
    params = np.asarray(params, dtype=float)
    params = params[:, None] if params.ndim == 1 else params
    n = z0s.shape[1]
    commands = np.asarray(commands, dtype=float)
    if params.shape[1] != n:
        raise ValueError(f"{n} initial states but {params.shape[1]} parameter vectors")
    if commands.ndim != 2 or commands.shape[1] % n:
        raise ValueError(f"commands must be (inputs x (runs * steps)), got {commands.shape}")
    steps = commands.shape[1] // n
    fun, _ = sensitivity_function(cfg, steps, weights, outputs, compiled)
    if commands.shape[0] != fun.size1_in(1):
        raise ValueError(
            f"the run takes {fun.size1_in(1)} inputs per step, the commands have "
            f"{commands.shape[0]} rows"
        )
    if z0s.shape[0] != fun.size1_in(0) or params.shape[0] != fun.size1_in(2):
        raise ValueError(
            f"the run takes {fun.size1_in(0)} states and {fun.size1_in(2)} parameters, got "
            f"{z0s.shape[0]} and {params.shape[0]}: made for another controller?"
        )
    batched = _BATCHED.get(fun, n, max(1, int(workers)))
    vals, jac, jac_z0 = call_numpy(batched, (z0s, commands, params))
    jac = jac.reshape(len(outputs), n, -1)  # the map puts run i's (k x n_g) block i-th
    jac_z0 = jac_z0.reshape(len(outputs), n, -1)
    return Sensitivity(
        values={name: vals[i].copy() for i, name in enumerate(VALUE_NAMES)},
        gradients={o: jac[i].copy() for i, o in enumerate(outputs)},
        gain_names=cfg.gain_names(),
        state_gradients={o: jac_z0[i].copy() for i, o in enumerate(outputs)},
    )


def trajectory_values(traj, weights: CostWeights | None = None) -> dict[str, float]:
    """``VALUE_NAMES`` of a flown ``Trajectory``, computed in NumPy from its arrays (the same
    definitions as the compiled cost; a check of it, and the cost of validation runs). A
    trajectory cut by a divergence gives NaN everywhere."""
    weights = weights or CostWeights()
    if traj.diverged or len(traj.time_s) < 2:
        return dict.fromkeys(VALUE_NAMES, math.nan)
    n = len(traj.time_s) - 1
    dt = float(traj.time_s[1] - traj.time_s[0])
    e = (traj.tracking_error * DEG)[1:]  # after each step
    u = traj.deflections[:-1]  # the command applied over each step
    lim = np.asarray(surface_limits_rad())
    ratio = u / lim
    w = np.asarray(weights.error_per_deg2)
    ms = np.mean(e**2, axis=0)
    rate = np.sum((np.diff(u, axis=0) * (DEG / dt)) ** 2) / (3.0 * n)
    limit = np.mean(np.sum(ratio**weights.limit_power, axis=1))
    be, bd = weights.smooth_max_beta_per_deg2, weights.deflection_beta
    lse_e = np.logaddexp.reduce(np.append((be * w * e**2).ravel(), _LSE_START))
    lse_d = np.logaddexp.reduce(np.append((bd * ratio**2).ravel(), _LSE_START))
    smax = math.sqrt(max(lse_e - math.log(3 * n), 0.0) / be)
    err = float(np.dot(w, ms))
    cost = err + weights.rate_per_dps2 * rate + weights.limit * limit
    cost += weights.smooth_max_per_deg * smax
    dsq = lse_d / bd
    vals = [
        cost,
        rate,
        dsq,
        err,
        weights.rate_per_dps2 * rate,
        weights.limit * limit,
        smax,
        *ms,
        *np.max(np.abs(e), axis=0),
        math.sqrt(rate),
        float(np.max(np.abs(ratio))),
        math.sqrt(max(dsq, 0.0)),
    ]
    return dict(zip(VALUE_NAMES, (float(v) for v in vals), strict=True))


__all__ = [
    "N_COST_STATES",
    "OUTPUTS",
    "VALUE_NAMES",
    "CostWeights",
    "Sensitivity",
    "adjoint_run",
    "build_sensitivity",
    "cost_states_initial",
    "evaluate",
    "sensitivity_memory_bytes",
    "sensitivity_function",
    "trajectory_values",
]
