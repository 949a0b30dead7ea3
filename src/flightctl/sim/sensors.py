"""Sensors between the plant and the controller: noise, bias, a transport delay, a filter.

The controller reads a measured vector y instead of the plant's state: the 13 plant states and
the three surfaces' positions (INDI needs those),

    y_k = [x_k; surfaces_k] + bias + (N / sqrt(dt)) n_k,

delayed by ``delay_steps`` whole steps (a shift register in the closed-loop state), optionally
through a first-order filter yf' = (y - yf) / tau (exact over a step). The noise is white, given
by its spectral density N per channel group (``GROUPS``), in units per root hertz: N^2 is the
two-sided power spectral density (the one-sided PSD is 2 N^2, flat up to the Nyquist frequency),
so a sample, the noise averaged over a step dt, has the standard deviation N / sqrt(dt), and a
change of step leaves the noise's spectrum where it was. (A datasheet's one-sided density ND,
with sigma = ND sqrt(fs / 2), is N = ND / sqrt(2).) n_k is standard normal, one value per step
and channel, drawn in NumPy from the run's seed and passed to the compiled run as an input
sequence beside the commands, so runs stay deterministic and another noise level needs no
compilation: the densities and biases are run parameters. Position, altitude and engine power
are measured exactly (density 0). The structure (delay, filter on or off) is compile-time.

Sensors need sampled-data control: a measurement exists at the sample instants only.

Typical levels for a fighter's sensors (defaults of the league, stated as typical, not
published constants; docs/howto/actuators-sensors.md), given as the one sigma of a 5-ms
sample: body rates 0.1 deg/s plus a bias of 0.05 deg/s, attitude 0.05 deg, alpha and beta 0.1
to 0.2 deg, airspeed 1 ft/s, surfaces 0.05 deg; as densities, those sigmas times sqrt(0.005 s)
(0.1 deg/s per sample is 0.00707 deg/s/sqrt(Hz)), so 5-ms runs fly the noise they flew when the
levels were per-sample sigmas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import casadi as ca
import numpy as np

from flightctl.model.state import NX, X

N_MEASURED = NX + 3
"""the 13 plant states and the three surfaces' positions"""

GROUPS = {
    "rates": (X.P, X.Q, X.R),
    "attitude": (X.PHI, X.THETA, X.PSI),
    "air_angles": (X.ALPHA, X.BETA),
    "airspeed": (X.VT,),
    "surfaces": (NX, NX + 1, NX + 2),
}
"""channel groups sharing a standard deviation and a bias (indices into y)"""


LEVELS_STEP_S = 0.005
"""the step at which the league's typical levels were one-sigma samples [s]: the default
densities are those sigmas times sqrt(LEVELS_STEP_S)"""


def density_of_sigma(sigma: float, dt_s: float = LEVELS_STEP_S) -> float:
    """The spectral density [unit/sqrt(Hz)] of white noise whose samples over steps of ``dt_s``
    have the standard deviation ``sigma`` (module docstring)."""
    return sigma * math.sqrt(dt_s)


def sigma_of_density(density: float, dt_s: float) -> float:
    """The standard deviation of a sample over a step ``dt_s`` [s] of white noise of spectral
    density ``density`` [unit/sqrt(Hz)]."""
    return density / math.sqrt(dt_s)


@dataclass(frozen=True)
class SensorLevels:
    """The numbers of the sensor model (run parameters), SI units (rad, rad/s, ft/s). The
    defaults are the league's typical levels (module docstring)."""

    noise_rates: float = density_of_sigma(math.radians(0.1))
    """white noise of p, q, r: spectral density [rad/s/sqrt(Hz)] (N, two-sided PSD N^2)"""
    noise_attitude: float = density_of_sigma(math.radians(0.05))
    """... of phi, theta, psi [rad/sqrt(Hz)]"""
    noise_air_angles: float = density_of_sigma(math.radians(0.15))
    """... of alpha, beta [rad/sqrt(Hz)]"""
    noise_airspeed: float = density_of_sigma(1.0)
    """... of the airspeed [ft/s/sqrt(Hz)]"""
    noise_surfaces: float = density_of_sigma(math.radians(0.05))
    """... of the surfaces' positions [rad/sqrt(Hz)]"""
    bias_rates: float = math.radians(0.05)
    """constant bias of each of p, q, r [rad/s]"""
    bias_attitude: float = 0.0
    bias_air_angles: float = 0.0
    bias_airspeed: float = 0.0
    bias_surfaces: float = 0.0
    tau_s: float = 0.02
    """time constant of the first-order filter [s] (used when the structure has a filter)"""

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"sensors.{f.name} must be a finite number, got {v!r}")
            if f.name.startswith("noise_") and v < 0:
                raise ValueError(f"sensors.{f.name} = {v} must be >= 0")
        if not self.tau_s > 0:
            raise ValueError(f"sensors.tau_s = {self.tau_s} must be a positive number of seconds")

    def vector(self) -> np.ndarray:
        """[density per group, bias per group, tau] in ``GROUPS`` order (the run
        parameters)."""
        return np.array(
            [getattr(self, f"noise_{g}") for g in GROUPS]
            + [getattr(self, f"bias_{g}") for g in GROUPS]
            + [self.tau_s],
            dtype=float,
        )

    @staticmethod
    def quiet() -> SensorLevels:
        """No noise and no bias (delay and filter only)."""
        return SensorLevels(**{f"{k}_{g}": 0.0 for g in GROUPS for k in ("noise", "bias")})


N_SENSOR_PARAMS = 2 * len(GROUPS) + 1


NOISE_STREAM = 0x5E05
"""the stream key of the sensors' noise (and of a campaign's noise seeds), beside the
samples' uniforms and the named streams"""

MAX_DELAY_STEPS = 200
"""longest transport delay of ``Sensors`` [steps]"""


@dataclass(frozen=True)
class Sensors:
    """The structure of the sensor model: what changes the compiled function."""

    delay_steps: int = 0
    """transport delay of every measured channel [whole RK4 steps]"""
    filtered: bool = False
    """a first-order filter on every measured channel"""

    def __post_init__(self) -> None:
        d = self.delay_steps
        if isinstance(d, bool) or int(d) != d or d < 0:
            raise ValueError(f"sensors.delay_steps = {d!r} must be a whole number >= 0")
        if d > MAX_DELAY_STEPS:
            raise ValueError(f"sensors.delay_steps = {d} is more than {MAX_DELAY_STEPS} steps")

    @property
    def n_states(self) -> int:
        """closed-loop states of the delay register and the filter"""
        return N_MEASURED * (self.delay_steps + (1 if self.filtered else 0))


def _scales(params, dt: float):
    """(standard deviation of a sample over ``dt`` per channel, bias per channel, tau)
    expressions from the sensor parameters (densities, biases, tau)."""
    std = ca.SX.zeros(N_MEASURED)
    bias = ca.SX.zeros(N_MEASURED)
    n = len(GROUPS)
    for i, idx in enumerate(GROUPS.values()):
        for j in idx:
            std[j] = params[i] / math.sqrt(dt)
            bias[j] = params[n + i]
    return std, bias, params[2 * n]


def measure(sensors: Sensors, params, dt: float, truth, noise, memory):
    """(measured y at this step, the sensor memory's next value).

    ``truth`` = [x; surfaces] (16), ``noise`` the step's standard normals (16), ``memory`` the
    delay register (oldest first) followed by the filter state; a sample over the step ``dt``
    [s] has the standard deviation density / sqrt(dt)."""
    std, bias, tau = _scales(params, dt)
    y = truth + bias + std * noise
    d = sensors.delay_steps
    reg = memory[: N_MEASURED * d]
    parts = []
    if d:
        used = reg[:N_MEASURED]
        parts.append(ca.vertcat(reg[N_MEASURED:], y))
    else:
        used = y
    if sensors.filtered:
        yf = memory[N_MEASURED * d :]
        a = ca.exp(-dt / tau)
        used = a * yf + (1 - a) * used
        parts.append(used)
    nxt = ca.vertcat(*parts) if parts else ca.SX(0, 1)
    return used, nxt


def initial_memory(sensors: Sensors, truth0: np.ndarray) -> np.ndarray:
    """The register and the filter at rest on the initial (noise-free) measurement."""
    return np.tile(
        np.asarray(truth0, dtype=float), sensors.delay_steps + (1 if sensors.filtered else 0)
    )


def draw_noise(seed: int, steps: int, sample: int = 0) -> np.ndarray:
    """Standard normal noise, N_MEASURED x steps, from (seed, sample) alone: the same on any
    worker or backend."""
    rng = np.random.default_rng([int(seed), int(sample), NOISE_STREAM])
    # step-major: the noise of step k does not depend on the length of the run
    return rng.standard_normal((steps, N_MEASURED)).T


__all__ = [
    "GROUPS",
    "LEVELS_STEP_S",
    "MAX_DELAY_STEPS",
    "N_MEASURED",
    "N_SENSOR_PARAMS",
    "NOISE_STREAM",
    "SensorLevels",
    "Sensors",
    "density_of_sigma",
    "draw_noise",
    "initial_memory",
    "measure",
    "sigma_of_density",
]
