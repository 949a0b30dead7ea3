"""The search methods of a falsification, each counted in simulations and seconds.

Every method minimises the robustness rho(u) over the unit box (``flightctl.falsify.problem``)
and stops at its budget of simulations, or (``stop_at_violation``) at its first violation,
rho <= 0:

* ``uniform``: independent uniform samples (NumPy's generator, seeded): the only method whose
  samples support a probability statement (``clopper_pearson_upper``).
* ``sobol``: a scrambled Sobol' sequence (SciPy's ``qmc.Sobol``), the box covered evenly.
* ``nelder-mead``: SciPy's Nelder-Mead with the box as bounds, from a random point of the
  box's middle half (seeded) with a simplex a quarter of the box wide, restarted from random
  points when it converges: a black-box local optimiser.
* ``differential-evolution``: SciPy's differential evolution on the box (no polishing): a
  black-box global optimiser.
* ``gradient``: descents on rho with its exact gradient (the compiled run's adjoint,
  ``flightctl.falsify.robustness``), restarted from the best of a few Sobol' samples. A step
  goes towards the linear model's zero, u - 1.1 rho g / |g|^2 (at most half the box), projected
  onto the box (the components that push against a bound dropped), and is accepted only if
  rho decreases there; otherwise it is halved (up to ``LINE_SEARCH_HALVINGS`` times). That is
  how the piecewise smoothness is handled. The gradient is exact inside a region where the
  mode sequence, the clipped surfaces and the lowest sample do not change, and the robustness
  itself decides every step, so a jump across a mode switch is never taken on trust. The
  jumps matter: on the ARCH-COMP box the roll ends one 1/30-s instant later as the bank grows,
  the pull starts later and rho drops by about 20 ft, while inside each region more bank
  *raises* rho a little, so the local slope points away from the violations (a sawtooth).
  When the line search fails the descent therefore probes each coordinate a step of
  ``PROBE_STEPS`` of the box either way (across the jumps), repeats the first move that lowers
  rho, twice as long each time, while it keeps lowering it, and goes on from there; when none
  does, the descent ends and the next restart begins. Each evaluation (the run and its
  adjoint) counts as one simulation; the seconds say what the adjoint costs.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import optimize
from scipy.stats import beta, qmc

from flightctl.falsify.problem import Counter, Problem

LINE_SEARCH_HALVINGS = 4
"""how often a rejected gradient step is halved before the descent ends"""
OVERSHOOT = 1.1
"""the gradient step aims 10 % past the linear model's zero crossing"""
MAX_STEP = 0.5
"""longest gradient step, in units of the box"""
PROBE_STEPS = (0.05, 0.2)
"""the steps (in units of the box) tried along each coordinate when the gradient's line
search fails: long enough to cross a jump of the robustness"""
CONFIDENCE = 0.95
"""of the Clopper-Pearson bound (one-sided)"""


class Stop(Exception):
    """The method's budget is spent or (stop_at_violation) a violation was found."""


@dataclass
class MethodResult:
    """The outcome of one method."""

    method: str
    counter: Counter = field(default_factory=Counter)
    best_u: np.ndarray | None = None
    """the point of the lowest robustness found (unit coordinates)"""
    best: float = math.inf
    """its robustness"""
    violations: int = 0
    """evaluations that violated the requirement"""
    failures: int = 0
    """evaluations without a robustness (a non-finite run)"""
    values: list = field(default_factory=list)
    """every evaluation's robustness, in order"""

    def to_dict(self, problem: Problem) -> dict:
        c = asdict(self.counter)
        return {
            "method": self.method,
            **c,
            "violations": self.violations,
            "failures": self.failures,
            "best_robustness": self.best if math.isfinite(self.best) else None,
            "best_point": problem.values(self.best_u) if self.best_u is not None else None,
        }


class Tracker:
    """Counts a method's simulations and keeps its best point (raises ``Stop``)."""

    def __init__(self, problem: Problem, name: str, budget: int, stop_at_violation: bool):
        self.problem = problem
        self.result = MethodResult(name)
        self.budget = budget
        self.stop_at_violation = stop_at_violation
        self._t0 = time.perf_counter()

    def _record(self, u, value: float) -> None:
        r, c = self.result, self.result.counter
        if c.simulations >= self.budget:
            raise Stop
        c.simulations += 1
        r.values.append(value)
        if math.isnan(value):
            r.failures += 1
        elif value < r.best:
            r.best, r.best_u = value, np.array(u, dtype=float)
        if value <= 0.0:
            r.violations += 1
            if c.first_violation is None:
                c.first_violation = c.simulations
            if self.stop_at_violation:
                raise Stop
        if c.simulations >= self.budget:
            raise Stop

    def value(self, u) -> float:
        """rho at ``u`` (one simulation)."""
        if self.result.counter.simulations >= self.budget:
            raise Stop
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        value = float(self.problem.robustness_many(u[None, :])[0])
        self._record(u, value)
        return value

    def gradient(self, u) -> tuple[float, np.ndarray]:
        """(rho, d rho / d u) at ``u`` (one simulation, with its adjoint)."""
        if self.result.counter.simulations >= self.budget:
            raise Stop
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        value, grad = self.problem.gradient(u)
        self.result.counter.gradients += 1
        self._record(u, value)
        return value, grad

    def finish(self) -> MethodResult:
        self.result.counter.seconds = time.perf_counter() - self._t0
        return self.result


def _objective(tracker: Tracker):
    def f(u) -> float:
        value = tracker.value(u)
        return 1e300 if math.isnan(value) else value  # a failed run is never a minimum

    return f


def uniform(tracker: Tracker, d: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for u in rng.random((tracker.budget, d)):
        tracker.value(u)


def _sobol(d: int, n: int, seed: int) -> np.ndarray:
    m = max(0, math.ceil(math.log2(max(n, 1))))
    return qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]


def sobol(tracker: Tracker, d: int, seed: int) -> None:
    for u in _sobol(d, tracker.budget, seed):
        tracker.value(u)


def nelder_mead(tracker: Tracker, d: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    start = 0.25 + 0.5 * rng.random(d)  # inside the box's middle half: the simplex fits
    simplex = np.vstack([start, start + 0.25 * np.eye(d)])
    while True:  # restarted from a random point when it converges within the budget
        optimize.minimize(
            _objective(tracker),
            simplex[0],
            method="Nelder-Mead",
            bounds=[(0.0, 1.0)] * d,
            options={"initial_simplex": simplex, "maxfev": tracker.budget, "xatol": 1e-4,
                     "fatol": 1e-3},
        )  # fmt: skip
        start = rng.random(d)
        simplex = np.vstack([start, np.clip(start + 0.25 * np.eye(d), 0.0, 1.0)])


def differential_evolution(tracker: Tracker, d: int, seed: int) -> None:
    while True:  # a new population when it converges within the budget
        optimize.differential_evolution(
            _objective(tracker),
            [(0.0, 1.0)] * d,
            seed=seed + tracker.result.counter.simulations,
            polish=False,
            maxiter=10**6,
            tol=0.0,
            atol=1e-6,
            init="sobol",
        )


def _free(g: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The gradient without the components that push against a bound of the box."""
    g = g.copy()
    g[((u <= 0.0) & (g > 0.0)) | ((u >= 1.0) & (g < 0.0))] = 0.0
    return g


def _probe(tracker: Tracker, u, rho):
    """Steps across the jumps: each coordinate moved by ``PROBE_STEPS`` of the box either way;
    the first move that lowers rho is repeated, twice as long each time, while it keeps
    lowering it. The last point, its rho and gradient, or None."""
    for size in PROBE_STEPS:
        for i in range(len(u)):
            for sign in (1.0, -1.0):
                found, step = None, size
                while True:
                    trial = u.copy()
                    trial[i] = min(1.0, max(0.0, trial[i] + sign * step))
                    if trial[i] == u[i]:
                        break
                    rho_t, g_t = tracker.gradient(trial)
                    if not (math.isfinite(rho_t) and rho_t < rho):
                        break
                    u, rho, found, step = trial, rho_t, (trial, rho_t, g_t), 2 * step
                if found is not None:
                    return found
    return None


def gradient(tracker: Tracker, d: int, seed: int, starts: int, restarts: int, iterations: int):
    seeds = _sobol(d, starts, seed + 1)
    values = [tracker.value(u) for u in seeds]
    order = [i for i in np.argsort(values) if math.isfinite(values[i])][:restarts]
    for i in order:
        u = seeds[i]
        rho, g = tracker.gradient(u)
        for _ in range(iterations):
            if not math.isfinite(rho) or rho <= 0.0:  # (stop_at_violation is off)
                break
            gf = _free(g, u)
            norm2 = float(gf @ gf)
            accepted = False
            if norm2 > 0.0:
                step = OVERSHOOT * rho / norm2 * gf
                length = math.sqrt(float(step @ step))
                if length > MAX_STEP:
                    step *= MAX_STEP / length
                for _ in range(LINE_SEARCH_HALVINGS):
                    trial = np.clip(u - step, 0.0, 1.0)
                    rho_t, g_t = tracker.gradient(trial)
                    if math.isfinite(rho_t) and rho_t < rho:
                        u, rho, g, accepted = trial, rho_t, g_t, True
                        break
                    step = step / 2
            if not accepted:
                # the local slope led nowhere: a mode switch's jump (or a bound) is in the
                # way; step across it, or end this descent
                found = _probe(tracker, u, rho)
                if found is None:
                    break
                u, rho, g = found


def run_method(name: str, problem: Problem, spec) -> MethodResult:
    """One method of ``spec`` on ``problem``."""
    tracker = Tracker(problem, name, spec.budget, spec.stop_at_violation)
    d, seed = problem.dimension, spec.seed
    try:
        if name == "uniform":
            uniform(tracker, d, seed)
        elif name == "sobol":
            sobol(tracker, d, seed)
        elif name == "nelder-mead":
            nelder_mead(tracker, d, seed)
        elif name == "differential-evolution":
            differential_evolution(tracker, d, seed)
        elif name == "gradient":
            gradient(tracker, d, seed, spec.starts, spec.restarts, spec.max_iterations)
        else:
            raise ValueError(f"unknown falsification method {name!r}")
    except Stop:
        pass
    return tracker.finish()


def clopper_pearson_upper(failures: int, runs: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided Clopper-Pearson upper bound of a failure probability from ``failures``
    among ``runs`` independent samples (1 when every run failed)."""
    if runs <= 0:
        return 1.0
    if failures >= runs:
        return 1.0
    return float(beta.ppf(confidence, failures + 1, runs - failures))


__all__ = [
    "CONFIDENCE",
    "MethodResult",
    "Stop",
    "Tracker",
    "clopper_pearson_upper",
    "run_method",
]
