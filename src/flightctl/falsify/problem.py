"""A falsification problem: the box of initial states, the runs and their robustness.

Points of the box are handled in unit coordinates u in [0, 1]^d (u = 0 the low end of each
range, 1 the high end). A point's run is exactly the run of the scenario it stands for
(``scenario_at``: the base scenario with the box's values in its [scenario.initial_state] and
the requirement recorded): the same initial closed-loop state, commands and parameters as
``flightctl.sim.simulate.setup_run`` makes from that scenario, flown by the same compiled
function, so that ``flightctl simulate`` replays a point's robustness to the last bit.

Runs are flown many at once (the compiled run mapped over threads); a gradient comes from the
compiled robustness function (``flightctl.falsify.robustness``), chained from the initial
closed-loop state to the box's units (deg -> rad where the key is in degrees) and to the unit
coordinates.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from flightctl.falsify.robustness import robustness_function
from flightctl.falsify.spec import FalsifySpec
from flightctl.metrics.requirements import robustness
from flightctl.model.state import X
from flightctl.sim.closed_loop import initial_state
from flightctl.sim.compile import call_numpy
from flightctl.sim.scenario import INITIAL_STATE_KEYS, InitialState, Scenario, scenario
from flightctl.sim.simulate import (
    BLOCK_STEPS,
    RunSetup,
    check_memory,
    execute,
    loop_config,
    run_function,
    setup_run,
    to_trajectory,
)
from flightctl.units import RAD_PER_DEG

_ANGLE_SUFFIXES = ("_deg", "_dps")


@dataclass
class Counter:
    """Simulations and seconds spent by one method."""

    simulations: int = 0
    """runs flown (a gradient evaluation is one run forward and its adjoint: counted once)"""
    gradients: int = 0
    """of them, evaluations with the gradient"""
    seconds: float = 0.0
    first_violation: int | None = None
    """the simulation (1-based, in the method's order) that first violated the requirement"""


class Problem:
    """The runs of a ``FalsifySpec`` (module docstring)."""

    def __init__(
        self, spec: FalsifySpec, compiled: bool = True, gradient_compiled: bool | None = None
    ):
        base = scenario(spec.scenario)
        if base.loop is None:
            raise ValueError(
                f"falsify.scenario {spec.scenario!r} has no [scenario.loop]: a falsification "
                "flies the loop its scenario states (e.g. aerobench-gcas)"
            )
        if base.environment:
            tables = ", ".join(f"[{name}]" for name in base.environment.to_dict())
            raise ValueError(
                f"falsify.scenario {spec.scenario!r} has {tables}: a falsification flies still "
                "air without failures (remove the tables, or vary them in a campaign)"
            )
        loop = base.loop
        if spec.controller_options:
            loop = replace(
                loop, options=tuple({**dict(loop.options), **dict(spec.controller_options)}.items())
            )
        base = replace(
            base,
            loop=loop,
            duration_s=spec.duration_s if spec.duration_s is not None else base.duration_s,
            requirement=spec.requirement,
        )
        self.spec = spec
        self.cfg = loop_config(loop)
        template = setup_run(self.cfg, base)
        # before anything is built (a run is flown at a time, its outputs kept while judged)
        check_memory(
            self.cfg,
            template.steps,
            fix="use a shorter falsify.duration_s or a larger step in the scenario's loop",
        )
        if template.steps > BLOCK_STEPS:
            raise ValueError(
                f"falsify flies runs of at most {BLOCK_STEPS} steps; {template.steps} steps of "
                f"{self.cfg.dt_s:g} s: use a shorter duration or a larger step"
            )
        if base.initial_state is None:  # the trim is the state outside the box
            base = replace(base, initial_state=InitialState.from_state(template.trim_state))
        self.base: Scenario = base
        self.template: RunSetup = template
        self.names = tuple(k for k, _, _ in spec.ranges)
        self.low = np.array([lo for _, lo, _ in spec.ranges])
        self.high = np.array([hi for _, _, hi in spec.ranges])
        self._fixed = dict(spec.fixed)
        self.compiled = compiled
        self.gradient_compiled = compiled if gradient_compiled is None else gradient_compiled
        self._run, _ = run_function(self.cfg, template.steps, compiled)
        self._buffer = None
        self._params = template.params.vector()
        self._inputs = template.step_inputs()
        # d z0 / d x0: the controller's and the loop's initial states copy entries of the
        # plant's (filters start at x1(0), INDI at the rates): a unit step gives it exactly.
        x0 = self.base.initial_state.state()
        z_ref = self._z0(x0)
        self._dz_dx = np.column_stack(
            [self._z0(x0 + np.eye(len(x0))[i]) - z_ref for i in range(len(x0))]
        )

    # -- points ------------------------------------------------------------------------
    @property
    def dimension(self) -> int:
        return len(self.names)

    def values(self, u) -> dict[str, float]:
        """The initial state (file units, every key) at unit coordinates ``u``."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        out = self.base.initial_state.to_dict()
        out.update(self._fixed)
        for name, lo, hi, ui in zip(self.names, self.low, self.high, u, strict=True):
            out[name] = float(lo + ui * (hi - lo))
        return out

    def scenario_at(self, u) -> Scenario:
        """The scenario of a point: the base with the point's initial state (replayable)."""
        v = self.values(u)
        return replace(
            self.base, initial_state=InitialState(tuple(v[k] for k in INITIAL_STATE_KEYS))
        )

    def _z0(self, x0) -> np.ndarray:
        t = self.template
        return initial_state(self.cfg, x0, t.trim_input[1:], float(t.trim_input[0]))

    def setup_at(self, u) -> RunSetup:
        """``setup_run`` of ``scenario_at(u)`` (the same numbers, without trimming again)."""
        return replace(self.template, z0=self._z0(self.scenario_at(u).initial_state.state()))

    # -- runs ----------------------------------------------------------------------------
    def robustness_many(self, points) -> np.ndarray:
        """The robustness of each row of ``points`` (unit coordinates), one run after the
        other through one evaluation buffer of the compiled run (``execute``'s function: the
        same numbers; measured, a thread map of the runs is slower on a busy 2-core machine)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        return np.array([self._robustness(u) for u in points])

    def _robustness(self, u) -> float:
        if self._buffer is None:
            steps = self.template.steps
            self._zs = np.empty((steps, self._run.size1_out(0)))
            self._outs = np.empty((steps, self._run.size1_out(1)))
            # CasADi is column-major: C-order (steps, k) arrays are its k x steps matrices
            self._cmds = np.ascontiguousarray(self._inputs.T)
            self._p = np.ascontiguousarray(self._params)
            buf, evaluate = self._run.buffer()
            buf.set_arg(1, memoryview(self._cmds))
            buf.set_arg(2, memoryview(self._p))
            buf.set_res(0, memoryview(self._zs))
            buf.set_res(1, memoryview(self._outs))
            self._buffer = (buf, evaluate)
        buf, evaluate = self._buffer
        setup = self.setup_at(u)
        z0 = np.ascontiguousarray(setup.z0, dtype=float)
        buf.set_arg(0, memoryview(z0))
        evaluate()
        return self._judge(setup, self._zs.T, self._outs.T)

    def _judge(self, setup: RunSetup, zs: np.ndarray, outs: np.ndarray) -> float:
        req = self.spec.requirement
        if req.kind == "altitude":
            # min over the uncut trajectory's altitudes (its states are z0, then zs)
            plant = np.column_stack([setup.z0[: X.POWER + 1], zs[: X.POWER + 1]])
            if not np.all(np.isfinite(plant)):
                return math.nan
            return float(np.min(plant[X.ALT]) - req.floor_ft)
        traj = to_trajectory(self.cfg, setup, zs, outs, cut=False)
        return robustness(req, self.cfg, traj, setup.params)

    def replay(self, sc: Scenario) -> tuple[float, object]:
        """(robustness, uncut trajectory) of ``sc`` flown as ``flightctl simulate`` flies it."""
        setup = setup_run(loop_config(sc.loop), sc)
        zs, outs, _ = execute(self.cfg, setup, self.compiled)
        traj = to_trajectory(self.cfg, setup, zs, outs, cut=False)
        return robustness(sc.requirement, self.cfg, traj, setup.params), traj

    def trajectory(self, u, cut: bool = True):
        """The trajectory of a point (cut at the ground, as ``simulate`` reports it)."""
        setup = self.setup_at(u)
        zs, outs, _ = execute(self.cfg, setup, self.compiled)
        return to_trajectory(self.cfg, setup, zs, outs, cut=cut)

    # -- gradients -----------------------------------------------------------------------
    def gradient(self, u) -> tuple[float, np.ndarray]:
        """(robustness, d robustness / d u) at a point, from the compiled run's adjoint (the
        robustness here is the compiled function's: equal to ``robustness_many``'s up to the
        rounding of a differently generated function)."""
        fun, _ = robustness_function(
            self.cfg, self.template.steps, self.spec.requirement, self.gradient_compiled
        )
        setup = self.setup_at(u)
        value, _, jz = call_numpy(fun, (setup.z0, self._inputs, self._params))
        d_x = jz.ravel() @ self._dz_dx  # d rho / d x0 (rad, rad/s, ft, ...)
        grad = np.empty(self.dimension)
        for i, name in enumerate(self.names):
            scale = RAD_PER_DEG if name.endswith(_ANGLE_SUFFIXES) else 1.0
            grad[i] = d_x[INITIAL_STATE_KEYS.index(name)] * scale * (self.high[i] - self.low[i])
        return float(value.ravel()[0]), grad

    def warm_up(self) -> float:
        """Build (or load) the compiled functions before anything is timed [s]."""
        t0 = time.perf_counter()
        self.robustness_many(np.full((1, self.dimension), 0.5))
        if "gradient" in self.spec.methods:
            self.gradient(np.full(self.dimension, 0.5))
        return time.perf_counter() - t0


__all__ = ["Counter", "Problem"]
