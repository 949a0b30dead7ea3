"""A tuning problem: which gains, within which bounds, under which constraints, with which cost.

The tuned gains are optimised as x = log(g / g_start): positive gains stay positive, and one
step means the same relative change for k1 = 3 and eps = 0.001. Constraints over the training
set (``flightctl.sim.sensitivity`` for the quantities):

* effort: the RMS surface-command rate over the training set (the root of the mean over the
  samples of each run's mean square rate) at most ``max_rms_surface_rate_dps`` (default: the
  start's), so that a tuned controller cannot win by using more control;
* deflection: on every training sample the smooth upper bound of the largest
  |deflection| / limit at most ``max_deflection_frac`` (default 1: no surface held at its limit).

A tuning file (``--bounds FILE.toml``) sets any of these::

    [bounds]                        # the gains to tune and their intervals (others fixed)
    k1 = [1.0, 10.0]
    k2 = [2.0, 60.0]

    [constraints]
    max_rms_surface_rate_dps = 3.5  # default: the start gains' effort on the training set
    max_deflection_frac = 1.0       # largest |deflection| / position limit

    [cost]                          # flightctl.sim.sensitivity.CostWeights
    smooth_max_per_deg = 0.5
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from flightctl.io import read_toml
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.sensitivity import CostWeights
from flightctl.tuning.objective import Objective

DEFAULT_BOUND_FACTOR = 10.0
"""default bounds of a tuned gain: [start / 10, start * 10] (within its admissible interval)"""


@dataclass(frozen=True)
class TuningProblem:
    """What to tune and how (checked by ``check``)."""

    cfg: ClosedLoopConfig
    """the closed loop with the start gains"""
    tuned: tuple[str, ...]
    """names of the tuned gains (``cfg.gain_names()`` order kept); the others stay fixed"""
    lower: tuple[float, ...]
    """lower bounds of the tuned gains"""
    upper: tuple[float, ...]
    """upper bounds of the tuned gains"""
    objective: Objective = field(default_factory=Objective)
    weights: CostWeights = field(default_factory=CostWeights)
    max_rms_surface_rate_dps: float | None = None
    """effort bound [deg/s]; None: the start's RMS surface rate over the training set"""
    max_deflection_frac: float = 1.0
    """largest |deflection| / position limit on every training sample"""
    max_iter: int = 30
    """SLSQP iterations"""
    workers: int = 2
    """CasADi threads over the samples"""

    @property
    def start(self) -> np.ndarray:
        g = self.cfg.gains()
        return np.array([g[n] for n in self.tuned])

    def gain_vector(self, tuned_values) -> np.ndarray:
        """The loop's whole gain vector with the tuned gains set to ``tuned_values``."""
        full = dict(self.cfg.gains())
        full.update(zip(self.tuned, np.asarray(tuned_values, dtype=float).tolist()))
        return np.array([full[n] for n in self.cfg.gain_names()])

    def tuned_index(self) -> np.ndarray:
        names = self.cfg.gain_names()
        return np.array([names.index(n) for n in self.tuned], dtype=int)

    @property
    def max_rms_rate_dps(self) -> float | None:
        """Deprecated name of ``max_rms_surface_rate_dps``."""
        warnings.warn(
            "TuningProblem.max_rms_rate_dps is deprecated: use max_rms_surface_rate_dps",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.max_rms_surface_rate_dps

    def check(self) -> TuningProblem:
        """Raise a one-line ``ValueError`` for an unknown gain, empty or inverted bounds, bounds
        outside a gain's admissible interval, bounds that exclude the start, or a bad
        constraint; return ``self``."""
        names = self.cfg.gain_names()
        if not self.tuned:
            raise ValueError("no gain to tune: name at least one in [bounds]")
        unknown = [n for n in self.tuned if n not in names]
        if unknown:
            raise ValueError(
                f"unknown gain(s) {', '.join(unknown)} for controller "
                f"{self.cfg.controller.name!r}; accepted: {', '.join(names)}"
            )
        if len(set(self.tuned)) != len(self.tuned):
            raise ValueError("a gain is named twice in the tuned gains")
        if len(self.lower) != len(self.tuned) or len(self.upper) != len(self.tuned):
            raise ValueError("one lower and one upper bound per tuned gain")
        start = self.cfg.gains()
        for n, lo, hi in zip(self.tuned, self.lower, self.upper):
            if not (math.isfinite(lo) and math.isfinite(hi)):
                raise ValueError(f"bounds.{n} = [{lo:g}, {hi:g}] must be finite")
            if not 0 < lo < hi:
                raise ValueError(
                    f"bounds.{n} = [{lo:g}, {hi:g}] must satisfy 0 < low < high (gains are "
                    "tuned in log scale)"
                )
            for v in (lo, hi):
                try:
                    self.cfg.with_gains({n: v})
                except ValueError as exc:
                    raise ValueError(f"bounds.{n} = [{lo:g}, {hi:g}]: {exc}") from None
            if not lo <= start[n] <= hi:
                raise ValueError(
                    f"bounds.{n} = [{lo:g}, {hi:g}] exclude the start value {start[n]:g}"
                )
        if self.max_rms_surface_rate_dps is not None and not (
            math.isfinite(self.max_rms_surface_rate_dps) and self.max_rms_surface_rate_dps > 0
        ):
            raise ValueError(
                f"max_rms_surface_rate_dps = {self.max_rms_surface_rate_dps} must be a positive "
                "number"
            )
        if not (0 < self.max_deflection_frac <= 1.0):
            raise ValueError(f"max_deflection_frac = {self.max_deflection_frac} must be in (0, 1]")
        if (
            isinstance(self.max_iter, bool)
            or int(self.max_iter) != self.max_iter
            or self.max_iter < 1
        ):
            raise ValueError(f"max_iter = {self.max_iter} must be a whole number >= 1")
        return self


def default_bounds(
    cfg: ClosedLoopConfig, names, factor: float = DEFAULT_BOUND_FACTOR
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """[start / factor, start * factor] for each gain, cut to its admissible interval."""
    specs = _specs(cfg)
    start = cfg.gains()
    lo, hi = [], []
    for n in names:
        s = specs[n]
        a, b = start[n] / factor, start[n] * factor
        if a <= s.lo:
            a = s.lo + 0.5 * (start[n] - s.lo) if s.lo > 0 else start[n] / factor
        if b >= s.hi:
            b = s.hi - 0.5 * (s.hi - start[n])
        lo.append(float(a))
        hi.append(float(b))
    return tuple(lo), tuple(hi)


def _specs(cfg: ClosedLoopConfig) -> dict:
    out = dict(cfg.controller.gains.specs())
    out.update({f"filter_{k}": v for k, v in cfg.command_filter.specs().items()})
    out.update({f"autothrottle_{k}": v for k, v in cfg.autothrottle.specs().items()})
    if cfg.guidance is not None:
        out.update({f"guidance_{k}": v for k, v in cfg.guidance.gains.specs().items()})
    if cfg.schedule is not None:
        # a scheduled value has its gain's interval
        for g in cfg.schedule.gains:
            out.update(dict.fromkeys(cfg.schedule.value_names(g), out[g]))
    return out


def default_tuned(cfg: ClosedLoopConfig) -> tuple[str, ...]:
    """The gains a tuning tunes when none are named: the controller's, or, with a schedule,
    the schedule's values (not its breakpoints) and the controller gains it does not
    schedule."""
    if cfg.schedule is None:
        return tuple(cfg.controller.gains.names())
    own = [g for g in cfg.controller.gains.names() if g not in cfg.schedule.gains]
    return (*own, *cfg.schedule.value_names())


@dataclass(frozen=True)
class TuningFile:
    """The contents of a tuning file (module docstring)."""

    bounds: dict
    """gain -> (low, high)"""
    max_rms_surface_rate_dps: float | None = None
    """[constraints] max_rms_surface_rate_dps [deg/s]; None: not in the file"""
    max_deflection_frac: float | None = None
    cost: dict = field(default_factory=dict)
    """CostWeights fields"""


_COST_KEYS = tuple(f.name for f in fields(CostWeights))
_CONSTRAINT_KEYS = ("max_rms_surface_rate_dps", "max_deflection_frac")


def read_tuning_file(path: str | Path) -> TuningFile:
    """Parse a tuning file; one-line ``ValueError`` naming the key on bad input."""
    doc = read_toml(path, "bounds file")
    src = str(path)
    unknown = [k for k in doc if k not in ("bounds", "constraints", "cost")]
    if unknown:
        raise ValueError(
            f"{src}: unknown table(s) {', '.join(unknown)}; accepted: [bounds], [constraints], "
            "[cost]"
        )
    bounds = {}
    table = doc.get("bounds", {})
    if not isinstance(table, dict):
        raise ValueError(f"{src}: bounds must be a table of gain = [low, high]")
    for name, value in table.items():
        ok = (
            isinstance(value, list)
            and len(value) == 2
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        )
        if not ok:
            raise ValueError(
                f"{src}: bounds.{name} must be [low, high] (two numbers), got {value!r}"
            )
        bounds[name] = (float(value[0]), float(value[1]))
    cons = doc.get("constraints", {})
    if not isinstance(cons, dict):
        raise ValueError(f"{src}: constraints must be a table")
    bad = [k for k in cons if k not in _CONSTRAINT_KEYS]
    if bad:
        raise ValueError(
            f"{src}: unknown key(s) constraints.{', constraints.'.join(bad)}; accepted: "
            f"{', '.join(_CONSTRAINT_KEYS)}"
        )
    for k, v in cons.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{src}: constraints.{k} must be a positive number, got {v!r}")
    cost = doc.get("cost", {})
    if not isinstance(cost, dict):
        raise ValueError(f"{src}: cost must be a table")
    bad = [k for k in cost if k not in _COST_KEYS]
    if bad:
        raise ValueError(
            f"{src}: unknown key(s) cost.{', cost.'.join(bad)}; accepted: {', '.join(_COST_KEYS)}"
        )
    try:
        CostWeights(**cost)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{src}: cost: {exc}") from None
    return TuningFile(
        bounds=bounds,
        max_rms_surface_rate_dps=cons.get("max_rms_surface_rate_dps"),
        max_deflection_frac=cons.get("max_deflection_frac"),
        cost=dict(cost),
    )


def make_problem(
    cfg: ClosedLoopConfig,
    tuning_file: TuningFile | None = None,
    objective: Objective | None = None,
    max_iter: int = 30,
    max_rms_surface_rate_dps: float | None = None,
    workers: int = 2,
    weights: CostWeights | None = None,
    max_rms_rate_dps: float | None = None,
) -> TuningProblem:
    """A checked problem: the file's [bounds] gains (default: the controller's own gains with
    ``default_bounds``), its constraints and cost weights; explicit arguments win.
    ``max_rms_rate_dps`` is the deprecated name of ``max_rms_surface_rate_dps``."""
    if max_rms_rate_dps is not None:
        warnings.warn(
            "make_problem(max_rms_rate_dps=...) is deprecated: use max_rms_surface_rate_dps "
            "(the tuning file's key)",
            DeprecationWarning,
            stacklevel=2,
        )
        if max_rms_surface_rate_dps is None:
            max_rms_surface_rate_dps = max_rms_rate_dps
    tf = tuning_file or TuningFile(bounds={})
    names = cfg.gain_names()
    unknown = [n for n in tf.bounds if n not in names]
    if unknown:
        raise ValueError(
            f"bounds: unknown gain(s) {', '.join(unknown)} for controller "
            f"{cfg.controller.name!r}; accepted: {', '.join(names)}"
        )
    if tf.bounds:
        tuned = tuple(n for n in names if n in tf.bounds)
        lower = tuple(tf.bounds[n][0] for n in tuned)
        upper = tuple(tf.bounds[n][1] for n in tuned)
    else:
        tuned = default_tuned(cfg)
        lower, upper = default_bounds(cfg, tuned)
    if weights is None:
        weights = CostWeights(**tf.cost) if tf.cost else CostWeights()
    return TuningProblem(
        cfg=cfg,
        tuned=tuned,
        lower=lower,
        upper=upper,
        objective=objective or Objective(),
        weights=weights,
        max_rms_surface_rate_dps=(
            max_rms_surface_rate_dps
            if max_rms_surface_rate_dps is not None
            else tf.max_rms_surface_rate_dps
        ),
        max_deflection_frac=(tf.max_deflection_frac if tf.max_deflection_frac is not None else 1.0),
        max_iter=max_iter,
        workers=workers,
    ).check()


__all__ = [
    "DEFAULT_BOUND_FACTOR",
    "TuningFile",
    "TuningProblem",
    "default_bounds",
    "default_tuned",
    "make_problem",
    "read_tuning_file",
]
