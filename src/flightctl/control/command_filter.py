"""The paper's third-order linear command filter (docs/theory/derivations.md, the command filter).

Per channel (alpha, beta, phi): x1d / r = w^3 / ((s + w)(s^2 + 2 zeta w s + w^2)). Its state
[x1d, x1d_dot, x1d_ddot] gives the reference and its first two derivatives directly, continuous
and bounded for step commands (Assumption 1). With zeta = 1 it is the triple pole w^3/(s + w)^3:
no overshoot. Discretised exactly for a command held over each interval (zero-order hold), so it
is exact when the command steps fall on sample instants.

Its omega and zeta are gains of the run (inputs of the compiled function), so the discretisation
is also written as CasADi expressions (``discretize_expr``): in time scaled by omega the filter
matrix depends on zeta alone, and its exponential over one step is a short Taylor series after
four squarings, exact to rounding for omega dt (2 zeta + 2) <= ``MAX_SCALED_STEP``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from flightctl.control.gains import GainSet, gain

MAX_SCALED_STEP = 4.0
"""largest omega dt (2 zeta + 2) for which ``discretize_expr`` is exact to rounding: a filter that
fast is not resolved by the step anyway"""
MIN_OMEGA_RPS = 1e-6
"""smallest bandwidth [rad/s] (a time constant of 11 days: a command that never arrives). The
discretisation scales the state by omega and omega^2; below about 1e-154 omega^2 underflows and
the filter's step is NaN, so the interval stops well above that"""
_SQUARINGS = 4
_TAYLOR_ORDER = 12


@dataclass(frozen=True)
class CommandFilter(GainSet):
    """Third-order reference filter, the same for each of the three channels."""

    omega_rps: float = gain(
        3.0, "rad/s", "bandwidth (default = k1, the designed z1 rate)", lo=MIN_OMEGA_RPS,
        lo_open=False,
    )  # fmt: skip
    """w: bandwidth [rad/s] (default = k1, the designed z1 rate); at least ``MIN_OMEGA_RPS``"""
    zeta: float = gain(1.0, "-", "damping ratio of the second-order factor")
    """damping ratio of the second-order factor [-]"""

    def check_step(self, dt: float) -> None:
        """Raise ``ValueError`` if the filter is too fast for steps of ``dt`` [s]."""
        scaled = self.omega_rps * dt * (2 * self.zeta + 2)
        if scaled > MAX_SCALED_STEP:
            raise ValueError(
                f"gains.filter_omega_rps = {self.omega_rps:g} with gains.filter_zeta = "
                f"{self.zeta:g} is too fast for dt = {dt:g} s (omega dt (2 zeta + 2) = "
                f"{scaled:.3g} > {MAX_SCALED_STEP:g}): use a smaller filter_omega_rps or a "
                "smaller step"
            )

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (A, B) of one channel, state [x, x_dot, x_ddot], input r."""
        w, z = self.omega_rps, self.zeta
        a = np.array(
            [
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
                [-(w**3), -(2 * z + 1) * w**2, -(2 * z + 1) * w],
            ]
        )
        b = np.array([[0.0], [0.0], [w**3]])
        return a, b

    def discretize(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order-hold (Phi, Gamma): x_{k+1} = Phi x_k + Gamma r_k over ``dt`` [s]."""
        from scipy.linalg import expm  # SciPy's linalg costs start-up time; only here

        a, b = self.matrices()
        # Van Loan: expm of the augmented matrix gives both blocks without inverting A.
        m = np.zeros((4, 4))
        m[:3, :3], m[:3, 3:] = a, b
        e = expm(m * dt)
        return e[:3, :3], e[:3, 3:]

    @staticmethod
    def discretize_expr(omega, zeta, dt: float):
        """(Phi, Gamma) of ``discretize`` as CasADi expressions of ``omega`` and ``zeta``."""
        # In scaled time tau = omega t with y = [x, x_dot/omega, x_ddot/omega^2] the filter is
        # y' = Abar(zeta) y + [0, 0, 1] r, so its step is expm of a small, well-scaled matrix.
        c = 2 * zeta + 1
        m = ca.SX.zeros(4, 4)
        m[0, 1], m[1, 2], m[2, 0], m[2, 1], m[2, 2], m[2, 3] = 1, 1, -1, -c, -c, 1
        m = m * (omega * dt / 2**_SQUARINGS)
        e, term = ca.SX.eye(4), ca.SX.eye(4)
        for k in range(1, _TAYLOR_ORDER + 1):
            term = term @ m / k
            e = e + term
        for _ in range(_SQUARINGS):
            e = e @ e
        d = ca.vertcat(1, omega, omega**2)
        phi = e[:3, :3] * (d @ (1 / d).T)
        gam = e[:3, 3] * d
        return phi, gam

    def step_response(self, t, r0: float, r1: float, t_step: float) -> np.ndarray:
        """Closed-form response of x1d to a step r0 -> r1 at ``t_step`` (zeta = 1 only)."""
        if self.zeta != 1.0:
            raise ValueError("the closed-form step response is for zeta = 1")
        tau = np.maximum(np.asarray(t, float) - t_step, 0.0)
        wt = self.omega_rps * tau
        return r0 + (r1 - r0) * (1.0 - np.exp(-wt) * (1.0 + wt + wt**2 / 2.0))
