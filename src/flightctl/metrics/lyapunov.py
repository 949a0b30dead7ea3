"""Lyapunov monitoring along a run: V1, V2, the residual sets D1 and D2, the contraction radius.

What the proofs of Theorems 1 and 2 promise, checked on the flown trajectory (paper Eqs. 34-42
and 71-80; the constants of Lemma 2 as reconstructed in docs/theory/derivations.md, the network):

* **D1** (Eq. 42): with c1 = c_g1a c_g1^-1 (Assumption 5) and c2 = c_f1 + c_f1g + c_x1d_dot, the
  sups taken along the run, mu1 = min((k1/2)(1 - c1), k2), Eq. 40 gives V1_dot < 0 whenever
  V1 > c1^2 c2^2 / (4 mu1 k1 (1 - c1)), and D1 = {|z1|^2 + |z2|^2 <= c1^2 c2^2 /
  (2 mu1 k1 (1 - c1))}. The theorem holds for the exact model (and neglects h1 u, V_dot).
* **D2** (Eq. 80), adaptive controller: C1 = eps_N + sqrt(N2) Z_M, C2 = (Z_M/2)(1 + b0) (theory
  note Sec. 4; eps_N, unknown, is taken as 0, so C5 and D2 are the smallest the theory allows),
  C5 = c1^2 c2^2 / (2 k1 (1 - c1)) + C1^2/(2 k2) + kappa Z_M^2/2 + eps, mu2 = min((k1/2)(1 - c1),
  k2/4, (kappa/4) min(gamma_w, gamma_v)), needing k2 kappa > 4 C2^2. V2 needs the ideal weights,
  which nobody knows: the recorded V2 takes them as zero, and membership of D2 is decided with
  |Z-tilde| <= |Z-hat| + Z_M ("certainly inside") and |Z-tilde| >= |Z-hat| - Z_M ("certainly
  outside"); in between it is undetermined.
* **Contraction radius** rho(I - ghat2^-1 g2) at every sample (docs/theory/derivations.md, the
  contraction condition): below 1 the u-dependent part of the modeling error is a contraction,
  the regime in which the adaptive argument applies with the network's inputs including u; its
  maximum along the run is reported.

Rates of V are differences of the recorded values over the sample times.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.analysis.components import MOMENT_COEFFICIENTS, with_moment_error
from flightctl.control.backstepping import virtual_control
from flightctl.model.actuators import surface_limits_rad
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import NX, X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.trajectory import Trajectory
from flightctl.uncertainty.modeling_error import ModelingError


@dataclass(frozen=True)
class Along:
    """Per-sample quantities of the proofs along a run (rows: samples)."""

    time_s: np.ndarray
    z_sq: np.ndarray
    """|z1|^2 + |z2|^2"""
    g1a_norm: np.ndarray
    g1inv_norm: np.ndarray
    f1_norm: np.ndarray
    f1g_norm: np.ndarray
    x1d_dot_norm: np.ndarray
    rho: np.ndarray
    """rho(I - ghat2^-1 g2)"""


@lru_cache(maxsize=16)
def _pointwise(cfg: ClosedLoopConfig) -> ca.Function:
    """Built once per structure (``cfg.structure()``): the SX graph takes ~0.1 s to build."""
    model = F16(
        aero=cfg.model_aero, atmosphere=cfg.atmosphere, params=f16_params(inertia_constants="exact")
    )
    truth = F16(
        aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=f16_params(inertia_constants="exact")
    )
    x = ca.SX.sym("x", NX)
    x1d, x1d_dot = ca.SX.sym("x1d", 3), ca.SX.sym("x1d_dot", 3)
    k1 = ca.SX.sym("k1")
    factors = ca.SX.sym("factors", len(MOMENT_COEFFICIENTS))
    thrust = model.thrust(x)
    x2d, sp = virtual_control(model, x, thrust, x1d, x1d_dot, k1)
    z1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI]) - x1d
    z2 = ca.vertcat(x[X.P], x[X.Q], x[X.R]) - x2d
    # ghat2 of the controller's model as the loop builds it (its moments in error)
    g2hat = split_terms(with_moment_error(model, factors), x, thrust).g2
    g2 = split_terms(truth, x, truth.thrust(x)).g2
    outs = [
        ca.sumsqr(z1) + ca.sumsqr(z2),
        ca.vec(sp.g1a),
        ca.vec(sp.g1),
        ca.norm_2(sp.f1),
        ca.norm_2(sp.f1g),
        ca.vec(g2hat),
        ca.vec(g2),
    ]
    return ca.Function("lyapunov_pointwise", [x, x1d, x1d_dot, k1, factors], outs)


@lru_cache(maxsize=32)
def _mapped(cfg: ClosedLoopConfig, n: int) -> ca.Function:
    return _pointwise(cfg).map(n)


def along(
    cfg: ClosedLoopConfig,
    traj: Trajectory,
    modeling_error: ModelingError | None = None,
    every: int = 1,
) -> Along:
    """The proofs' per-sample quantities at every ``every``-th sample of ``traj``."""
    idx = np.arange(0, len(traj.time_s), max(1, int(every)))
    n = len(idx)
    gains = cfg.controller.gains
    k1 = float(gains.k1) if "k1" in gains.names() else 3.0
    e = np.zeros(len(MOMENT_COEFFICIENTS)) if modeling_error is None else modeling_error.as_array()
    fun = _mapped(cfg.structure(), n)
    res = fun(
        traj.states[idx].T,
        traj.references[idx].T,
        traj.reference_rates[idx].T,
        k1,
        np.repeat(e[:, None], n, axis=1),
    )
    res = [np.asarray(r) for r in res]
    g1a = res[1].T.reshape(n, 3, 3, order="F")
    g1 = res[2].T.reshape(n, 3, 3, order="F")
    g2hat = res[5].T.reshape(n, 3, 3, order="F")
    g2 = res[6].T.reshape(n, 3, 3, order="F")
    rho = np.array(
        [
            np.max(np.abs(np.linalg.eigvals(np.eye(3) - np.linalg.solve(gh, gt))))
            for gh, gt in zip(g2hat, g2, strict=True)
        ]
    )
    return Along(
        time_s=traj.time_s[idx],
        z_sq=res[0].ravel(),
        g1a_norm=np.linalg.norm(g1a, 2, axis=(1, 2)),
        g1inv_norm=1.0 / np.linalg.svd(g1, compute_uv=False)[:, -1],
        f1_norm=res[3].ravel(),
        f1g_norm=res[4].ravel(),
        x1d_dot_norm=np.linalg.norm(traj.reference_rates[idx], axis=1),
        rho=rho,
    )


def _ratio(num: float, den: float) -> float:
    """``num / den`` with the limit where ``den`` underflowed to zero (a gain of 1e-300 is
    admissible: the set it bounds is then unbounded, +inf, not a ZeroDivisionError). Products
    here are written ``x * x``, not ``x**2``: a float power overflows to an ``OverflowError``,
    a product to inf."""
    if den != 0.0:
        return num / den
    return math.inf if num > 0 else (0.0 if num == 0 else -math.inf)


def _rate(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    return np.gradient(v, t) if len(v) > 2 else np.zeros_like(v)


def lyapunov_report(
    cfg: ClosedLoopConfig,
    traj: Trajectory,
    modeling_error: ModelingError | None = None,
    every: int = 1,
) -> dict:
    """V1, V2, D1, D2 and the contraction radius along ``traj`` (JSON-ready; module docstring)."""
    if len(traj.time_s) < 3:
        return {"samples": len(traj.time_s), "note": "too few samples to monitor"}
    a = along(cfg, traj, modeling_error, every)
    idx = np.arange(0, len(traj.time_s), max(1, int(every)))
    gains = cfg.controller.gains
    names = gains.names()
    k1 = float(gains.k1) if "k1" in names else math.nan
    k2 = float(gains.k2) if "k2" in names else math.nan
    c1 = float(a.g1a_norm.max() * a.g1inv_norm.max())
    c2 = float(a.f1_norm.max() + a.f1g_norm.max() + a.x1d_dot_norm.max())
    k_rho = int(np.argmax(a.rho))
    out: dict = {
        "samples": int(len(idx)),
        "contraction_rho_max": float(a.rho[k_rho]),
        "contraction_rho_max_at_s": float(a.time_s[k_rho]),
        "contraction_below_1": bool(a.rho.max() < 1.0),
        "c1": c1,
        "c2": c2,
        "assumption5_c1_below_1": c1 < 1.0,
    }
    if "lyapunov_v1" in traj.diagnostics and c1 < 1.0 and math.isfinite(k1):
        v1 = traj.diagnostics["lyapunov_v1"][idx]
        mu1 = min(0.5 * k1 * (1 - c1), k2)
        r1 = _ratio((c1 * c2) * (c1 * c2), 2 * mu1 * k1 * (1 - c1))
        threshold = r1 / 2  # Eq. 40: V1_dot < 0 when V1 > c1^2 c2^2 / (4 mu1 k1 (1 - c1))
        outside = v1 > threshold
        v1_dot = _rate(v1, a.time_s)
        out["d1"] = {
            "mu1": mu1,
            "radius_sq": r1,
            "v1_threshold": threshold,
            "fraction_inside": float(np.mean(a.z_sq <= r1)),
            "samples_outside": int(outside.sum()),
            "v1_decreasing_outside": float(np.mean(v1_dot[outside] < 0)) if outside.any() else 1.0,
            "v1_max": float(v1.max()),
        }
    if "lyapunov_v2" in traj.diagnostics:
        out["d2"] = _d2(cfg, traj, idx, a, c1, c2, k1, k2)
    return out


def _d2(cfg, traj, idx, a: Along, c1, c2, k1, k2) -> dict:
    g = cfg.controller.gains
    ctrl = cfg.controller
    n2 = int(getattr(ctrl, "hidden", 0))
    b0 = float(np.linalg.norm(surface_limits_rad())) if getattr(ctrl, "n_inputs", 6) > 6 else 0.0
    c_1 = math.sqrt(n2) * g.z_m  # eps_N := 0
    c_2 = 0.5 * g.z_m * (1 + b0)
    c5 = (
        _ratio((c1 * c2) * (c1 * c2), 2 * k1 * (1 - c1))
        + _ratio(c_1 * c_1, 2 * k2)
        + g.kappa * g.z_m * g.z_m / 2
        + g.eps
    )
    mu2 = min(0.5 * k1 * (1 - c1), k2 / 4, g.kappa / 4 * min(g.gamma_w, g.gamma_v))
    radius = _ratio(c5, mu2)
    zhat = traj.diagnostics["weight_norm"][idx]
    gmax = max(g.gamma_w, g.gamma_v)
    inside = a.z_sq + (zhat + g.z_m) ** 2 / gmax <= radius
    outside = a.z_sq + np.maximum(zhat - g.z_m, 0.0) ** 2 / gmax > radius
    v2 = traj.diagnostics["lyapunov_v2"][idx]
    return {
        "C1": c_1,
        "C2": c_2,
        "C5": c5,
        "mu2": mu2,
        "radius": radius,
        "k2_kappa_condition": bool(k2 * g.kappa > 4 * c_2 * c_2),
        "fraction_certainly_inside": float(np.mean(inside)),
        "fraction_certainly_outside": float(np.mean(outside)),
        "v2_max_ideal_zero": float(v2.max()),
        "v2_final_ideal_zero": float(v2[-1]),
        "assumptions": "eps_N = 0 (unknown), b0 = |u_max| with u in the inputs else 0",
    }


__all__ = ["Along", "along", "lyapunov_report"]
