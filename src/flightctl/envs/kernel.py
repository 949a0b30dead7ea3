"""The agent's step as one compiled C function: K closed-loop steps, the reward, the checks.

``kernel(z, action, cmds, noise, params_ext, clock, task) -> (z_next, obs, info, clock_next)``
for one
aircraft (all inputs and outputs dense columns):

* ``z`` the closed-loop state (``flightctl.sim.closed_loop.Layout``), ``action`` the agent's
  normalised action (3, clipped to [-1, 1] here), ``cmds`` the episode's commands (3 per plant
  step, step-major), ``noise`` the episode's sensor noise (``N_MEASURED`` per step; one unused
  number without sensors), ``params_ext`` the run's parameters followed by the command filter's
  discretisation (``closed_loop.filter_coefficients``), ``clock`` = [plant steps flown in the
  episode, plant steps to fly now (K, or 0: observe only)], ``task`` = ``TASK_NAMES``;
* the action times ``task``'s scales is the residual row of the per-step input
  (``ClosedLoopConfig.surface_residual``), held over the K steps;
* after every plant step: the tracking and effort sums of the reward and the divergence checks
  of ``flightctl.sim.simulate`` (``DIVERGENCE``), and at the agent's sample instant the flight
  envelope (``envelope``: Nz and the roll acceleration, with the state-only limits);
* ``z_next`` may be the same buffer as ``z`` (the state is copied into the work vector first),
  and ``clock_next`` (the clock advanced by the steps flown) the same as ``clock``;
  ``obs`` is ``observe(z_next, next command, next noise, params_ext, clock)``, ``info`` =
  ``INFO_NAMES``.

The C is generated around CasADi's code of the closed-loop step, as ``flightctl.sim.rolled``
does for a whole run, and carries CasADi's external-function interface, so that
``Function.map(n, "thread", workers)`` steps n aircraft in one call on threads.
"""

from __future__ import annotations

import casadi as ca

from flightctl.model.state import X
from flightctl.sim.closed_loop import N_SURFACES, ClosedLoopConfig, Layout, param_slices
from flightctl.sim.rolled import _work, external_interface
from flightctl.sim.sensors import N_MEASURED
from flightctl.sim.simulate import (
    ENVELOPE_MARGIN_RAD,
    MAX_ABS_THETA_RAD,
    MIN_ABS_DET_G1,
    MIN_G2_RATIO,
    MIN_SPEED_FPS,
)
from flightctl.units import DEG_PER_RAD as DEG

TASK_NAMES = (
    "scale_de_rad",
    "scale_da_rad",
    "scale_dr_rad",
    "track_weight",
    "effort_weight",
    "failure_penalty",
    "episode_steps",
)
"""the ``task`` input: action scales [rad per unit action], the reward's weights, the penalty of
a terminated episode and the episode's length [plant steps] (``flightctl.envs.task``)"""

INFO_NAMES = (
    "reward",
    "code",
    "truncated",
    "steps",
    "track_cost",
    "effort_cost",
    "nz_g",
    "roll_accel_rps2",
)
"""the ``info`` output: the step's reward, its termination code (``CODES``; 0 running), 1 when
the episode reached its end without terminating (else 0), the plant steps flown (fewer than K
when it terminated), the two parts of the cost (reward =
-(track_cost + effort_cost) - failure penalty), and the envelope's Nz [g] and roll acceleration
[rad/s^2] at the sample instant"""

DIVERGENCE = (
    "nan",
    "alpha_model",
    "beta_model",
    "speed",
    "theta",
    "altitude_zero",
    "g1",
    "g2",
)
"""divergence checks after every plant step, in ``flightctl.sim.simulate._first_failure``'s
order: NaN or Inf in the state or the outputs, alpha or beta beyond the aerodynamic model's
range (with ``ENVELOPE_MARGIN_RAD``), airspeed below ``MIN_SPEED_FPS``, |theta| above
``MAX_ABS_THETA_RAD``, altitude below 0, |det g1| below ``MIN_ABS_DET_G1``, the g2 ratio below
``MIN_G2_RATIO``"""

ENVELOPE_LIMITS = ("altitude", "nz", "alpha", "beta", "airspeed", "roll_accel")
"""the flight envelope's limits, checked at every sample instant of the agent"""

CODES = ("running", *(f"diverged:{d}" for d in DIVERGENCE),
         *(f"envelope:{e}" for e in ENVELOPE_LIMITS))  # fmt: skip
"""termination code -> its name (``info["code"]``)"""


def _c(v: float) -> str:
    return repr(float(v))


def kernel_source(
    name: str,
    cfg: ClosedLoopConfig,
    step: ca.Function,
    observe: ca.Function,
    envelope: ca.Function,
    envelope_limits: dict,
    agent_steps: int,
    max_steps: int,
) -> str:
    """C source of the kernel ``name`` (module docstring) for loop ``cfg``, its step
    ``step(z, r, params_ext)`` (``closed_loop.build_step`` of a loop with ``surface_residual``),
    ``observe(z, r_next, noise_next, params_ext, clock) -> obs``, ``envelope(x, surfaces,
    plant_params, effectiveness) -> [nz_g, roll_accel_rps2]``, the envelope's limits
    (``envelope_limits``: altitude_ft, nz_g, alpha_deg, beta_deg, vt_fps, roll_accel_dps2, each a
    (low, high) pair), K = ``agent_steps`` plant steps per call and episodes of at most
    ``max_steps`` plant steps."""
    if not cfg.surface_residual:
        raise ValueError("the kernel needs a loop with surface_residual = True")
    lay = Layout.of(cfg)
    rows = cfg.step_input_rows()
    nz, nr = lay.size, cfg.n_step_inputs
    nm = N_MEASURED if cfg.sensors is not None else 0
    n_noise = max(nm, 1) * max_steps
    nobs = observe.size1_out(0)
    npe = step.size1_in(2)
    nout = step.size1_out(1)
    funs = [step, observe, envelope]
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for f in funs:
        gen.add(f)
    sa, sr, siw, sw = (max(s) for s in zip(*(_work(f) for f in funs), strict=True))
    sl = param_slices(cfg)
    a_lo, a_hi = cfg.plant_aero.alpha_range_rad
    b_lo, b_hi = cfg.plant_aero.beta_range_rad
    m = ENVELOPE_MARGIN_RAD
    fa, fb, fp = lay.filter.start, lay.filter.start + 3, lay.filter.start + 6
    lim = envelope_limits
    per_deg = 1.0 / DEG
    work = 3 * nz + nr + nout + 2 + sw
    sp = {
        "z": nz, "action": 3, "cmds": 3 * max_steps, "noise": n_noise, "params": npe,
        "clock": 2, "task": len(TASK_NAMES), "z_next": nz, "obs": nobs, "info": len(INFO_NAMES),
        "clock_next": 2,
    }  # fmt: skip
    names_in = ("z", "action", "cmds", "noise", "params", "clock", "task")
    names_out = ("z_next", "obs", "info", "clock_next")
    sp_c = "\n".join(
        f"static const casadi_int ek_sp_{k}[3] = {{{n}, 1, 1}};" for k, n in sp.items()
    )

    n_div = len(DIVERGENCE)
    driver = f"""
/* flightctl.envs.kernel: {name} = {agent_steps} steps of {step.name()}, reward and checks. */
#include <math.h>
{sp_c}

static int ek_diverged(const casadi_real* z, const casadi_real* out) {{
  casadi_int i;
  for (i = 0; i < {nz}; ++i) if (!isfinite(z[i])) return 1;
  for (i = 0; i < {nout}; ++i) if (!isfinite(out[i])) return 1;
  if (z[{X.ALPHA}] < {_c(a_lo - m)} || z[{X.ALPHA}] > {_c(a_hi + m)}) return 2;
  if (z[{X.BETA}] < {_c(b_lo - m)} || z[{X.BETA}] > {_c(b_hi + m)}) return 3;
  if (z[{X.VT}] < {_c(MIN_SPEED_FPS)}) return 4;
  if (fabs(z[{X.THETA}]) > {_c(MAX_ABS_THETA_RAD)}) return 5;
  if (z[{X.ALT}] < 0.0) return 6;
  if (fabs(out[4]) < {_c(MIN_ABS_DET_G1)}) return 7;
  if (out[5] < {_c(MIN_G2_RATIO)}) return 8;
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
                                casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sarg = arg + 7;
  casadi_real** sres = res + 4;
  casadi_real* zc = w;                 /* the state at the current sample */
  casadi_real* zn = w + {nz};          /* the state after the step */
  casadi_real* zp = w + {2 * nz};      /* the state at the sample before */
  casadi_real* r = w + {3 * nz};
  casadi_real* out = r + {nr};
  casadi_real* ev = out + {nout};
  casadi_real* sw = ev + 2;
  const casadi_real* task = arg[6];
  casadi_real *tmp, a, track = 0, effort = 0, d, reward;
  casadi_int i, j, k0, todo, kk, flown = 0, code = 0, total;
  for (i = 0; i < {nz}; ++i) zc[i] = arg[0][i];
  for (i = 0; i < {nout}; ++i) out[i] = 0;
  k0 = (casadi_int)arg[5][0];
  todo = (casadi_int)arg[5][1];
  total = (casadi_int)task[6];
  for (i = 0; i < 3; ++i) {{
    a = arg[1] ? arg[1][i] : 0;
    a = a > 1 ? 1 : (a < -1 ? -1 : a);
    r[{rows["residual"].start} + i] = a * task[i];
  }}
  for (j = 0; j < todo && k0 + j < {max_steps}; ++j) {{
    kk = k0 + j;
    for (i = 0; i < 3; ++i) r[{rows["commands"].start} + i] = arg[2][3 * kk + i];
    for (i = 0; i < {nm}; ++i) r[{rows["noise"].start} + i] = arg[3][{nm} * kk + i];
    sarg[0] = zc; sarg[1] = r; sarg[2] = arg[4];
    sres[0] = zn; sres[1] = out;
    if ({step.name()}(sarg, sres, iw, sw, 0)) return 1;
    ++flown;
    /* the run's metrics: |x1 - x1d|^2 at the new sample, the command's rate but at sample 0 */
    d = zn[{X.ALPHA}] - zn[{fa}]; track += d * d;
    d = zn[{X.BETA}] - zn[{fb}]; track += d * d;
    d = zn[{X.PHI}] - zn[{fp}]; track += d * d;
    if (kk > 0) for (i = 0; i < {N_SURFACES}; ++i) {{
      d = out[i] - zc[{lay.u_last.start} + i]; effort += d * d;
    }}
    code = ek_diverged(zn, out);
    tmp = zp; zp = zc; zc = zn; zn = tmp;
    if (code) break;
  }}
  ev[0] = 0; ev[1] = 0;
  if (flown > 0 && !code) {{
    /* the envelope at the last sample flown over (its state and the surfaces' positions) */
    sarg[0] = zp; sarg[1] = {
        "zp + " + str(lay.actuators.start) if cfg.actuators is not None else "out"
    };
    sarg[2] = arg[4] + {sl["plant_params"].start}; sarg[3] = arg[4] + {sl["effectiveness"].start};
    sres[0] = ev;
    if ({envelope.name()}(sarg, sres, iw, sw, 0)) return 1;
    if (zp[{X.ALT}] <= {_c(lim["altitude_ft"][0])} || zp[{X.ALT}] > {_c(lim["altitude_ft"][1])})
      code = {n_div + 1};
    else if (!(ev[0] >= {_c(lim["nz_g"][0])} && ev[0] <= {_c(lim["nz_g"][1])})) code = {n_div + 2};
    else if (zp[{X.ALPHA}] < {_c(lim["alpha_deg"][0] * per_deg)}
             || zp[{X.ALPHA}] > {_c(lim["alpha_deg"][1] * per_deg)}) code = {n_div + 3};
    else if (fabs(zp[{X.BETA}]) > {_c(lim["beta_deg"][1] * per_deg)}) code = {n_div + 4};
    else if (zp[{X.VT}] < {_c(lim["vt_fps"][0])} || zp[{X.VT}] > {_c(lim["vt_fps"][1])})
      code = {n_div + 5};
    else if (!(fabs(ev[1]) <= {_c(lim["roll_accel_dps2"][1] * per_deg)})) code = {n_div + 6};
  }}
  if (res[0]) for (i = 0; i < {nz}; ++i) res[0][i] = zc[i];
  kk = k0 + flown;
  if (res[1]) {{
    /* what the controller reads at the next sample: the next command and noise */
    casadi_int kn = kk < {max_steps} ? kk : {max_steps - 1};
    casadi_real clk[2];
    for (i = 0; i < 3; ++i) r[{rows["commands"].start} + i] = arg[2][3 * kn + i];
    clk[0] = (casadi_real)kk; clk[1] = (casadi_real)total;
    sarg[0] = zc; sarg[1] = r; sarg[2] = arg[3] + {nm} * kn; sarg[3] = arg[4]; sarg[4] = clk;
    sres[0] = res[1];
    if ({observe.name()}(sarg, sres, iw, sw, 0)) return 1;
  }}
  track *= {_c(DEG * DEG)} / (total + 1.0);
  effort *= {_c(DEG * DEG / (cfg.dt_s * cfg.dt_s * 3.0))} / (total > 0 ? total : 1);
  track *= task[3];
  effort *= task[4];
  reward = -(track + effort) - (code ? task[5] : 0.0);
  if (res[2]) {{
    res[2][0] = reward; res[2][1] = (casadi_real)code;
    res[2][2] = (!code && kk >= total) ? 1.0 : 0.0; res[2][3] = (casadi_real)flown;
    res[2][4] = track; res[2][5] = effort; res[2][6] = ev[0]; res[2][7] = ev[1];
  }}
  if (res[3]) {{ res[3][0] = (casadi_real)kk; res[3][1] = (casadi_real)todo; }}
  return 0;
}}

"""
    work_sizes = (len(names_in) + max(sa, 5), len(names_out) + max(sr, 3), siw, work)
    interface = external_interface(name, names_in, names_out, "ek_sp_", work_sizes)
    return gen.dump() + driver + interface


__all__ = ["CODES", "DIVERGENCE", "ENVELOPE_LIMITS", "INFO_NAMES", "TASK_NAMES", "kernel_source"]
