"""Numerical checks of Lemma 1 and Assumptions 5, 6 and 7 of Lee & Kim (2001), Sec. III.

The quantities come from the affine split (``flightctl.analysis.affine``), evaluated numerically
by ONE CasADi function of ``(x[13], thrust, u_surfaces[3])`` (``assumption_function``), mapped
over many points; the 2-norms and singular values are then taken in NumPy (batched SVD).

    Lemma 1        g1(alpha, beta, phi, theta) invertible:
                   det g1 = -(c_a + t_th (s_a c_ph + t_b s_ph)) stays away from zero
                   (threshold ``MIN_ABS_DET_G1``, the simulation's).
    Assumption 5   c1 = c_g1a c_g1^-1 < 1, with c_g1a >= ||g1a||_2 (Eq. 20) and
                   c_g1^-1 >= ||g1^-1||_2 (Eq. 19) bounds over the set. ``max_c1`` is the paper's
                   constant: sup ||g1a|| times sup ||g1^-1|| over the set, which is the smallest
                   valid c1 on that set. The pointwise max of ||g1a|| ||g1^-1|| (<= max_c1;
                   0.0899 along the manoeuvre, docs/theory/assumptions.md) is reported as
                   ``max_c1_pointwise``.
                   The paper says c1 < 0.13 for its model (``PAPER_CLAIM_C1``).
    Assumption 6   g2(alpha, beta) invertible: its smallest singular value sigma_min(g2) > 0 and
                   its inverse condition number sigma_min/sigma_max >= ``MIN_G2_INV_COND``.
    Assumption 7   h1 = 0 is a modelling simplification; its size is measured along a run, with
                   the actual deflections u, against x1_dot's other terms
                   rest = f1 + (g1 + g1a) x2 + f1g:
                   * ``h1u_ratio`` = ||h1 u|| / ||rest|| (requested ratio). Near an equilibrium
                     x1_dot = rest + h1 u ~ 0, so this ratio is ~1 by construction (at trim the
                     rest balances the trim elevator's lift exactly) and says little;
                   * ``h1u_term_ratio`` = ||h1 u|| / (||f1|| + ||(g1 + g1a) x2|| + ||f1g||), the
                     size next to the terms themselves; the holds flag uses this one
                     (max below ``MAX_H1U_TERM_RATIO``);
                   * ||h1 u|| in deg/s.

Two evaluation sets:

(a) a run: ``check_trajectory(plant, traj)`` takes any trajectory-like record (``time_s``,
    ``states``, ``surfaces``, ``diverged``, ``reason``) and evaluates every sample, with the
    actual surface positions for h1 u. Flying the paper's manoeuvre for it is the simulation
    layer's job (``flightctl.sim.manoeuvre.check_manoeuvre``);
(b) an envelope grid (``EnvelopeGrid``, ``check_envelope``): alpha x beta x theta x phi at the
    scenario's airspeed and altitude, p = q = r = 0, trim power and trim thrust, u = 0 (h1 u is
    then zero, so only max ||h1||_2 is reported, for information). Lemma 1 is also checked for
    *all* phi in closed form: min over phi of |det g1| = c_a - |t_th| sqrt(s_a^2 + t_b^2) (when
    positive), and each (alpha, beta, theta) point is additionally evaluated at that worst bank
    angle. The envelope result gives the worst values on the box and the largest theta_m (for
    the box's alpha, beta) at which Lemma 1 (closed form) and Assumption 5 (c1 < 1, and
    c1 < 0.13; on the theta grid) hold.

Both sets together, with the text and JSON of ``flightctl check-assumptions``:
``flightctl.report.assumptions`` (``check_assumptions``, ``AssumptionReport``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from flightctl.analysis.affine import split_terms
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.dynamics import F16
from flightctl.model.state import NX, X
from flightctl.units import DEG_PER_RAD as DEG

PAPER_CLAIM_C1 = 0.13
"""the paper's value of c_g1a c_g1^-1 for its aerodynamic model (Sec. III, after Assumption 5)"""
MIN_ABS_DET_G1 = 1e-3
"""Lemma 1: |det g1| below this counts as singular (the simulation's divergence threshold)"""
MIN_G2_INV_COND = 1e-4
"""Assumption 6: sigma_min(g2) / sigma_max(g2) below this counts as singular"""
MAX_H1U_TERM_RATIO = 0.1
"""Assumption 7: ||h1 u|| up to this fraction of the other terms' sizes counts as negligible"""
DEFAULT_PHI_DEG = (-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0)
MAX_GRID_POINTS = 2_000_000
MIN_GRID_STEP_DEG = 0.01
"""finest envelope grid spacing accepted [deg]"""


# ----------------------------------------------------------------------------- the function
@lru_cache(maxsize=8)
def assumption_function(plant: F16) -> ca.Function:
    """``(x[13], thrust, u[3]) -> (det_g1, g1, g1a, g2, h1, h1u, rest, f1, g1x2, f1g)``.

    ``rest`` = f1 + (g1 + g1a) x2 + f1g (x1_dot without h1 u), ``g1x2`` = (g1 + g1a) x2. Matrices
    are 3x3, vectors 3x1. Norms are left to NumPy (see ``evaluate_points``).
    """
    x = ca.SX.sym("x", NX)
    thrust = ca.SX.sym("thrust")
    u = ca.SX.sym("u", 3)
    sp = split_terms(plant, x, thrust)
    x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
    g1x2 = (sp.g1 + sp.g1a) @ x2
    rest = sp.f1 + g1x2 + sp.f1g
    return ca.Function(
        "assumption_terms",
        [x, thrust, u],
        [ca.det(sp.g1), sp.g1, sp.g1a, sp.g2, sp.h1, sp.h1 @ u, rest, sp.f1, g1x2, sp.f1g],
        ["x", "thrust", "u"],
        ["det_g1", "g1", "g1a", "g2", "h1", "h1u", "rest", "f1", "g1x2", "f1g"],
    )


@lru_cache(maxsize=8)
def _thrust_function(plant: F16) -> ca.Function:
    x = ca.SX.sym("x", NX)
    return ca.Function("thrust", [x], [plant.thrust(x)])


@dataclass(frozen=True)
class PointValues:
    """The assumption quantities at N points (NumPy arrays, first axis = point)."""

    det_g1: np.ndarray
    norm_g1: np.ndarray
    norm_g1inv: np.ndarray
    """||g1^-1||_2 = 1 / sigma_min(g1)"""
    norm_g1a: np.ndarray
    sigma_g2: np.ndarray
    """singular values of g2, (N, 3), descending"""
    norm_h1: np.ndarray
    h1u: np.ndarray
    """(N, 3) [rad/s]"""
    rest: np.ndarray
    """f1 + (g1 + g1a) x2 + f1g, (N, 3) [rad/s]"""
    norm_f1: np.ndarray
    norm_g1x2: np.ndarray
    norm_f1g: np.ndarray
    g2: np.ndarray
    """(N, 3, 3)"""

    @property
    def c1(self) -> np.ndarray:
        return self.norm_g1a * self.norm_g1inv

    @property
    def h1u_norm(self) -> np.ndarray:
        return np.linalg.norm(self.h1u, axis=1)

    @property
    def h1u_ratio(self) -> np.ndarray:
        """||h1 u|| / ||f1 + (g1 + g1a) x2 + f1g||"""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.h1u_norm / np.linalg.norm(self.rest, axis=1)

    @property
    def h1u_term_ratio(self) -> np.ndarray:
        """||h1 u|| / (||f1|| + ||(g1 + g1a) x2|| + ||f1g||)"""
        with np.errstate(divide="ignore", invalid="ignore"):
            return self.h1u_norm / (self.norm_f1 + self.norm_g1x2 + self.norm_f1g)


def _stack(a, n: int, rows: int, cols: int) -> np.ndarray:
    """A mapped output (rows x cols*n, horizontally concatenated) as (n, rows, cols)."""
    return np.asarray(a, dtype=float).reshape(rows, n, cols).transpose(1, 0, 2)


def evaluate_points(plant: F16, states, thrust, surfaces, chunk: int = 200_000) -> PointValues:
    """The quantities at the rows of ``states`` (N, 13) with ``thrust`` (N,) or scalar [lbf] and
    ``surfaces`` (N, 3) [rad]. Mapped CasADi evaluation, batched SVDs in NumPy."""
    states = np.atleast_2d(np.asarray(states, dtype=float))
    n = states.shape[0]
    thrust = np.broadcast_to(np.asarray(thrust, dtype=float), (n,))
    surfaces = np.broadcast_to(np.asarray(surfaces, dtype=float), (n, 3))
    fun = assumption_function(plant)
    parts: list[list[np.ndarray]] = []
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        m = hi - lo
        out = fun.map(m)(states[lo:hi].T, thrust[lo:hi][None, :], surfaces[lo:hi].T)
        shapes = [(1, 1), (3, 3), (3, 3), (3, 3), (3, 3), (3, 1), (3, 1), (3, 1), (3, 1), (3, 1)]
        parts.append([_stack(o, m, r, c) for o, (r, c) in zip(out, shapes)])
    det, g1, g1a, g2, h1, h1u, rest, f1, g1x2, f1g = (np.concatenate(p) for p in zip(*parts))
    sv_g1 = np.linalg.svd(g1, compute_uv=False)
    with np.errstate(divide="ignore"):
        g1inv = 1.0 / sv_g1[:, -1]  # inf where g1 is singular

    def vec(a):
        return a[:, :, 0]

    return PointValues(
        det_g1=det[:, 0, 0],
        norm_g1=sv_g1[:, 0],
        norm_g1inv=g1inv,
        norm_g1a=np.linalg.svd(g1a, compute_uv=False)[:, 0],
        sigma_g2=np.linalg.svd(g2, compute_uv=False),
        norm_h1=np.linalg.svd(h1, compute_uv=False)[:, 0],
        h1u=vec(h1u),
        rest=vec(rest),
        norm_f1=np.linalg.norm(vec(f1), axis=1),
        norm_g1x2=np.linalg.norm(vec(g1x2), axis=1),
        norm_f1g=np.linalg.norm(vec(f1g), axis=1),
        g2=g2,
    )


def det_g1_closed_form(alpha, beta, phi, theta):
    """det g1 = -(c_a + t_th (s_a c_ph + t_b s_ph)) (docs/theory/derivations.md)."""
    return -(
        np.cos(alpha) + np.tan(theta) * (np.sin(alpha) * np.cos(phi) + np.tan(beta) * np.sin(phi))
    )


def min_abs_det_g1_all_phi(alpha, beta, theta):
    """min over every bank angle of |det g1|: c_a - |t_th| sqrt(s_a^2 + t_b^2), or 0 when that is
    negative (then some phi makes g1 singular). Valid for c_a > 0 (|alpha| < 90 deg)."""
    m = np.cos(alpha) - np.abs(np.tan(theta)) * np.hypot(np.sin(alpha), np.tan(beta))
    return np.maximum(m, 0.0)


def worst_phi(alpha, beta, theta):
    """The bank angle that minimises |det g1| at (alpha, beta, theta)."""
    base = np.arctan2(np.tan(beta), np.sin(alpha))  # maximises s_a c_ph + t_b s_ph
    return np.where(np.tan(theta) > 0, base + np.pi, base)


def theta_max_lemma1(alpha, beta, min_abs_det: float = MIN_ABS_DET_G1):
    """Largest theta_m [rad] with min over phi of |det g1| >= ``min_abs_det`` at (alpha, beta)."""
    num = np.cos(alpha) - min_abs_det
    den = np.hypot(np.sin(alpha), np.tan(beta))
    return np.where(den > 0, np.arctan2(num, den), np.pi / 2)


# ----------------------------------------------------------------------------- evaluation sets
def _at(state, **extra) -> dict:
    d = {
        "alpha_deg": float(state[X.ALPHA] * DEG),
        "beta_deg": float(state[X.BETA] * DEG),
        "phi_deg": float(state[X.PHI] * DEG),
        "theta_deg": float(state[X.THETA] * DEG),
    }
    d.update({k: float(v) for k, v in extra.items()})
    return d


def _rms(a) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a**2))) if a.size else float("nan")


@dataclass(frozen=True)
class ManoeuvreCheck:
    """The assumptions along a simulated run (every sample)."""

    samples: int
    duration_s: float
    diverged: bool
    reason: str
    visited: dict
    """ranges of alpha, beta, phi, theta [deg] the run visits"""
    min_abs_det_g1: float
    min_abs_det_g1_at: dict
    det_g1_range: tuple[float, float]
    sup_norm_g1a: float
    sup_norm_g1inv: float
    max_c1: float
    """sup ||g1a|| * sup ||g1^-1|| along the run (the paper's c_g1a c_g1^-1)"""
    max_c1_pointwise: float
    max_c1_pointwise_at: dict
    min_sigma_g2: float
    min_sigma_g2_at: dict
    min_inv_cond_g2: float
    max_h1u_ratio: float
    rms_h1u_ratio: float
    max_h1u_term_ratio: float
    rms_h1u_term_ratio: float
    max_h1u_deg_s: float
    rms_h1u_deg_s: float
    max_rest_deg_s: float
    """largest ||f1 + (g1 + g1a) x2 + f1g|| [deg/s], for scale"""
    holds: dict

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__}
        d["det_g1_range"] = list(self.det_g1_range)
        return d


@dataclass(frozen=True)
class EnvelopeGrid:
    """The (alpha, beta, theta, phi) grid of the envelope check, in degrees.

    Axes include both ends; the spacing is at most ``step_deg`` (the count is rounded up).
    theta spans [-theta_max_deg, theta_max_deg]. phi takes ``phi_deg`` plus, at every
    (alpha, beta, theta), the bank angle that minimises |det g1| (``worst_phi``).
    """

    alpha_deg: tuple[float, float] = (-10.0, 45.0)
    beta_deg: tuple[float, float] = (-30.0, 30.0)
    theta_max_deg: float = 30.0
    step_deg: float = 2.5
    phi_deg: tuple[float, ...] = DEFAULT_PHI_DEG

    @staticmethod
    def _axis(lo: float, hi: float, step: float) -> np.ndarray:
        return np.linspace(lo, hi, EnvelopeGrid._count(lo, hi, step))

    def axes_deg(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """alpha, beta and theta axes [deg]"""
        return (
            self._axis(*self.alpha_deg, self.step_deg),
            self._axis(*self.beta_deg, self.step_deg),
            self._axis(-self.theta_max_deg, self.theta_max_deg, self.step_deg),
        )

    @staticmethod
    def _count(lo: float, hi: float, step: float) -> int:
        return 1 if hi <= lo else int(math.ceil((hi - lo) / step - 1e-9)) + 1

    def size(self) -> int:
        """number of grid points (computed without building the grid)"""
        t = self.theta_max_deg
        return (
            self._count(*self.alpha_deg, self.step_deg)
            * self._count(*self.beta_deg, self.step_deg)
            * self._count(-t, t, self.step_deg)
            * (len(self.phi_deg) + 1)
        )

    def to_dict(self) -> dict:
        t = self.theta_max_deg
        shape = [
            self._count(*self.alpha_deg, self.step_deg),
            self._count(*self.beta_deg, self.step_deg),
            self._count(-t, t, self.step_deg),
            len(self.phi_deg) + 1,
        ]
        return {
            "alpha_deg": list(self.alpha_deg),
            "beta_deg": list(self.beta_deg),
            "theta_max_deg": self.theta_max_deg,
            "step_deg": self.step_deg,
            "phi_deg": list(self.phi_deg) + ["worst-case phi per point"],
            "shape": shape,
            "points": self.size(),
        }


@dataclass(frozen=True)
class EnvelopeCheck:
    """Worst values of the assumptions on an envelope box."""

    grid: EnvelopeGrid
    speed_fps: float
    altitude_ft: float
    thrust_lbf: float
    min_abs_det_g1: float
    """min over the grid points (including each point's worst phi)"""
    min_abs_det_g1_at: dict
    min_abs_det_g1_all_phi: float
    """closed form, min over the (alpha, beta, theta) grid and every phi"""
    theta_m_lemma1_deg: float
    """largest theta_m for which Lemma 1 holds on the box's (alpha, beta) for every phi"""
    sup_norm_g1a: float
    sup_norm_g1inv: float
    max_c1: float
    max_c1_pointwise: float
    max_c1_pointwise_at: dict
    theta_m_c1_below_1_deg: float | None
    """largest theta level of the grid with c1 (sup * sup on |theta| <= level) < 1"""
    theta_m_c1_below_claim_deg: float | None
    """the same with c1 < 0.13"""
    c1_by_theta_m: dict
    min_sigma_g2: float
    min_sigma_g2_at: dict
    min_inv_cond_g2: float
    max_norm_h1: float
    """max ||h1||_2 [1/s = (deg/s) per deg of deflection] (u = 0 on the grid: h1 u is zero)"""
    holds: dict

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k != "grid"}
        d["grid"] = self.grid.to_dict()
        return d


def _holds(min_det, c1, inv_cond, h1_term_ratio=None) -> dict:
    return {
        "lemma1": bool(min_det >= MIN_ABS_DET_G1),
        "assumption5": bool(c1 < 1.0),
        "assumption5_paper_claim": bool(c1 < PAPER_CLAIM_C1),
        "assumption6": bool(inv_cond >= MIN_G2_INV_COND),
        "assumption7": None if h1_term_ratio is None else bool(h1_term_ratio < MAX_H1U_TERM_RATIO),
    }


def check_trajectory(plant: F16, traj) -> ManoeuvreCheck:
    """The assumptions at every sample of a ``Trajectory`` (actual surface positions for h1 u)."""
    if len(traj.time_s) == 0:
        raise RuntimeError(f"the run has no sample to check ({traj.reason or 'empty'})")
    states = np.asarray(traj.states, dtype=float)
    thrust = np.asarray(_thrust_function(plant).map(states.shape[0])(states.T)).ravel()
    v = evaluate_points(plant, states, thrust, np.asarray(traj.surfaces, dtype=float))
    t = np.asarray(traj.time_s, dtype=float)
    k_det = int(np.argmin(np.abs(v.det_g1)))
    c1 = v.c1
    k_c1 = int(np.argmax(c1))
    smin = v.sigma_g2[:, -1]
    k_g2 = int(np.argmin(smin))
    max_c1 = float(v.norm_g1a.max() * v.norm_g1inv.max())
    ratio, term = v.h1u_ratio, v.h1u_term_ratio
    sign_change = bool(np.any(np.sign(v.det_g1) != np.sign(v.det_g1[0])))
    min_det = 0.0 if sign_change else float(np.abs(v.det_g1).min())
    ang = {
        n: (float(states[:, i].min() * DEG), float(states[:, i].max() * DEG))
        for n, i in (
            ("alpha_deg", X.ALPHA),
            ("beta_deg", X.BETA),
            ("phi_deg", X.PHI),
            ("theta_deg", X.THETA),
        )
    }
    max_term = float(np.nanmax(term))
    inv_cond = float(np.min(smin / v.sigma_g2[:, 0]))
    return ManoeuvreCheck(
        samples=int(states.shape[0]),
        duration_s=float(t[-1] - t[0]),
        diverged=bool(traj.diverged),
        reason=str(traj.reason),
        visited=ang,
        min_abs_det_g1=min_det,
        min_abs_det_g1_at=_at(states[k_det], time_s=t[k_det]),
        det_g1_range=(float(v.det_g1.min()), float(v.det_g1.max())),
        sup_norm_g1a=float(v.norm_g1a.max()),
        sup_norm_g1inv=float(v.norm_g1inv.max()),
        max_c1=max_c1,
        max_c1_pointwise=float(c1[k_c1]),
        max_c1_pointwise_at=_at(states[k_c1], time_s=t[k_c1]),
        min_sigma_g2=float(smin[k_g2]),
        min_sigma_g2_at=_at(states[k_g2], time_s=t[k_g2]),
        min_inv_cond_g2=inv_cond,
        max_h1u_ratio=float(np.nanmax(ratio)),
        rms_h1u_ratio=_rms(ratio),
        max_h1u_term_ratio=max_term,
        rms_h1u_term_ratio=_rms(term),
        max_h1u_deg_s=float(v.h1u_norm.max() * DEG),
        rms_h1u_deg_s=_rms(v.h1u_norm) * DEG,
        max_rest_deg_s=float(np.linalg.norm(v.rest, axis=1).max() * DEG),
        holds=_holds(min_det, max_c1, inv_cond, max_term),
    )


def check_envelope(
    plant: F16,
    grid: EnvelopeGrid | None = None,
    speed_fps: float = 500.0,
    altitude_ft: float = 10_000.0,
) -> EnvelopeCheck:
    """The assumptions on ``grid`` at airspeed ``speed_fps`` and ``altitude_ft``, p = q = r = 0,
    trim power and trim thrust (level trim at that condition), u = 0."""
    grid = grid or EnvelopeGrid()
    if grid.size() > MAX_GRID_POINTS:
        raise ValueError(
            f"envelope grid of {grid.size()} points is too large "
            f"(at most {MAX_GRID_POINTS}); use a coarser step"
        )
    res = trim(plant, TrimCondition(speed_fps, altitude_ft))
    if not res.converged:
        raise ValueError(f"no level trim at {speed_fps} ft/s, {altitude_ft} ft: {res.message}")
    power = float(res.state[X.POWER])
    thrust = float(_thrust_function(plant)(res.state))

    a_deg, b_deg, t_deg = grid.axes_deg()
    a, b, t = np.meshgrid(np.radians(a_deg), np.radians(b_deg), np.radians(t_deg), indexing="ij")
    phis = np.radians(np.asarray(grid.phi_deg, dtype=float))
    ph = np.concatenate(
        [np.broadcast_to(phis, a.shape + phis.shape), worst_phi(a, b, t)[..., None]], axis=-1
    )  # (na, nb, nt, nphi + 1)
    shape = ph.shape

    def rep(q):
        return np.broadcast_to(q[..., None], shape).ravel()

    n = int(np.prod(shape))
    states = np.zeros((n, NX))
    states[:, X.VT] = speed_fps
    states[:, X.ALT] = altitude_ft
    states[:, X.POWER] = power
    states[:, X.ALPHA], states[:, X.BETA], states[:, X.THETA] = rep(a), rep(b), rep(t)
    states[:, X.PHI] = ph.ravel()
    v = evaluate_points(plant, states, thrust, np.zeros(3))

    absdet = np.abs(v.det_g1)
    k_det = int(np.argmin(absdet))
    all_phi = float(min_abs_det_g1_all_phi(a, b, t).min())
    theta_m_l1 = float(
        theta_max_lemma1(np.radians(a_deg)[:, None], np.radians(b_deg)[None, :]).min() * DEG
    )
    c1 = v.c1
    k_c1 = int(np.argmax(c1))
    smin = v.sigma_g2[:, -1]
    k_g2 = int(np.argmin(smin))
    g1a_sup = float(v.norm_g1a.max())
    # c1 on nested boxes |theta| <= level (g1a does not depend on theta or phi)
    g1inv_by_theta = v.norm_g1inv.reshape(shape).max(axis=(0, 1, 3))  # per theta sample
    levels = np.unique(np.abs(t_deg))
    c1_levels = {
        float(lv): g1a_sup * float(g1inv_by_theta[np.abs(t_deg) <= lv + 1e-9].max())
        for lv in levels
    }

    def largest(limit):
        # nested boxes: c1 does not decrease with the level, so keep the last passing one
        passing = [float(lv) for lv in levels if c1_levels[float(lv)] < limit]
        return max(passing) if passing else None

    max_c1 = g1a_sup * float(v.norm_g1inv.max())
    min_det = min(float(absdet.min()), all_phi)
    inv_cond = float(np.min(smin / v.sigma_g2[:, 0]))
    return EnvelopeCheck(
        grid=grid,
        speed_fps=float(speed_fps),
        altitude_ft=float(altitude_ft),
        thrust_lbf=thrust,
        min_abs_det_g1=float(absdet[k_det]),
        min_abs_det_g1_at=_at(states[k_det]),
        min_abs_det_g1_all_phi=all_phi,
        theta_m_lemma1_deg=theta_m_l1,
        sup_norm_g1a=g1a_sup,
        sup_norm_g1inv=float(v.norm_g1inv.max()),
        max_c1=max_c1,
        max_c1_pointwise=float(c1[k_c1]),
        max_c1_pointwise_at=_at(states[k_c1]),
        theta_m_c1_below_1_deg=largest(1.0),
        theta_m_c1_below_claim_deg=largest(PAPER_CLAIM_C1),
        c1_by_theta_m={f"{k:g}": val for k, val in c1_levels.items()},
        min_sigma_g2=float(smin[k_g2]),
        min_sigma_g2_at={
            k: val for k, val in _at(states[k_g2]).items() if k in ("alpha_deg", "beta_deg")
        },  # g2 depends on alpha, beta only
        min_inv_cond_g2=inv_cond,
        max_norm_h1=float(v.norm_h1.max()),
        holds=_holds(min_det, max_c1, inv_cond),
    )
