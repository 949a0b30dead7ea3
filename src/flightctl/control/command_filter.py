"""The paper's third-order linear command filter (theory note Sec. 5).

Per channel (alpha, beta, phi): x1d / r = w^3 / ((s + w)(s^2 + 2 zeta w s + w^2)). Its state
[x1d, x1d_dot, x1d_ddot] gives the reference and its first two derivatives directly, continuous
and bounded for step commands (Assumption 1). With zeta = 1 it is the triple pole w^3/(s + w)^3:
no overshoot. Discretised exactly for a command held over each interval (zero-order hold), so it
is exact when the command steps fall on sample instants.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


@dataclass(frozen=True)
class CommandFilter:
    """Third-order reference filter, the same for each of the three channels."""

    omega_rps: float = 3.0
    """w: bandwidth [rad/s] (default = k1, the designed z1 rate)"""
    zeta: float = 1.0
    """damping ratio of the second-order factor [-]"""

    def __post_init__(self) -> None:
        if not self.omega_rps > 0.0:
            raise ValueError(f"command filter omega_rps = {self.omega_rps} must be positive")
        if not self.zeta > 0.0:
            raise ValueError(f"command filter zeta = {self.zeta} must be positive")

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
        a, b = self.matrices()
        # Van Loan: expm of the augmented matrix gives both blocks without inverting A.
        m = np.zeros((4, 4))
        m[:3, :3], m[:3, 3:] = a, b
        e = expm(m * dt)
        return e[:3, :3], e[:3, 3:]

    def step_response(self, t, r0: float, r1: float, t_step: float) -> np.ndarray:
        """Closed-form response of x1d to a step r0 -> r1 at ``t_step`` (zeta = 1 only)."""
        if self.zeta != 1.0:
            raise ValueError("the closed-form step response is for zeta = 1")
        tau = np.maximum(np.asarray(t, float) - t_step, 0.0)
        wt = self.omega_rps * tau
        return r0 + (r1 - r0) * (1.0 - np.exp(-wt) * (1.0 + wt + wt**2 / 2.0))
