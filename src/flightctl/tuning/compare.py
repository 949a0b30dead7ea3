"""Paired comparisons on validation samples, and the fair comparison of two tuned controllers.

``paired(a, b, metric)`` compares two validations of the same samples run by run: only the
samples both completed count (a controller that diverges on the hard samples must not look
better), and the statistics are those of the per-sample pairs: the median and 95th percentile of
each, the median of the differences and of the ratios with 95 % bootstrap intervals (resampling
the pairs), the ratio of the 95th percentiles with its bootstrap interval, the fraction of
samples on which a is below b, and the Wilcoxon signed-rank test's p-value.

``fair_comparison`` tunes each controller on the same training samples under the same effort
bound and validates the tuned and the start gains on the same validation samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.stats import wilcoxon

from flightctl.campaigns.spec import CampaignSpec
from flightctl.sim.sensitivity import CostWeights
from flightctl.tuning.objective import Objective
from flightctl.tuning.problem import TuningFile, make_problem
from flightctl.tuning.samples import draw_samples, loop_config
from flightctl.tuning.solver import Evaluator, TuningResult, tune
from flightctl.tuning.validate import Validation, validate

BOOTSTRAP = 2000
"""bootstrap resamples of the paired intervals"""


def _boot(x, y, stat, n_boot: int, rng) -> tuple[float, float]:
    n = x.size
    if n < 2:
        return (math.nan, math.nan)
    idx = rng.integers(0, n, size=(n_boot, n))
    vals = np.array([stat(x[i], y[i]) for i in idx])
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return (math.nan, math.nan)
    return (float(np.quantile(vals, 0.025)), float(np.quantile(vals, 0.975)))


def paired(
    a: Validation, b: Validation, metric: str, n_boot: int = BOOTSTRAP, seed: int = 0
) -> dict:
    """Paired statistics of ``metric`` between validations ``a`` and ``b`` of the same samples."""
    if a.indices != b.indices or a.seed != b.seed:
        raise ValueError("a paired comparison needs the same validation samples (seed, indices)")
    both = a.completed() & b.completed()
    x = a.metrics[metric][both]
    y = b.metrics[metric][both]
    rng = np.random.default_rng(seed)
    out = {
        "metric": metric,
        "a": a.controller,
        "b": b.controller,
        "samples": int(both.sum()),
        "diverged_a": int(a.diverged.sum()),
        "diverged_b": int(b.diverged.sum()),
    }
    if not x.size:
        return out
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = x / y
    out.update(
        {
            "median_a": float(np.median(x)),
            "median_b": float(np.median(y)),
            "p95_a": float(np.quantile(x, 0.95)),
            "p95_b": float(np.quantile(y, 0.95)),
            "median_difference": float(np.median(x - y)),
            "median_difference_ci95": _boot(x, y, lambda u, v: np.median(u - v), n_boot, rng),
            "median_ratio": float(np.median(ratio)),
            "median_ratio_ci95": _boot(x, y, lambda u, v: np.median(u / v), n_boot, rng),
            "p95_ratio": float(np.quantile(x, 0.95) / np.quantile(y, 0.95)),
            "p95_ratio_ci95": _boot(
                x, y, lambda u, v: np.quantile(u, 0.95) / np.quantile(v, 0.95), n_boot, rng
            ),
            "fraction_a_lower": float(np.mean(x < y)),
            "wilcoxon_p": _wilcoxon(x, y),
        }
    )
    return out


def _wilcoxon(x, y) -> float:
    d = x - y
    if d.size < 2 or np.all(d == 0):
        return math.nan
    return float(wilcoxon(x, y).pvalue)


@dataclass(frozen=True)
class Arm:
    """One controller of a comparison: its tuning and its validations."""

    controller: str
    result: TuningResult
    before: Validation
    """the start gains on the validation samples"""
    after: Validation
    """the tuned gains on the validation samples"""


@dataclass(frozen=True)
class Comparison:
    """Controllers tuned on the same samples under the same effort bound."""

    arms: dict
    """controller -> Arm"""
    effort_limit_dps: float
    train_seed: int
    train_samples: int
    validation_seed: int
    validation_samples: int
    paired: dict = field(default_factory=dict)
    """metric -> paired(first tuned, second tuned)"""


def fair_comparison(
    spec: CampaignSpec,
    controllers=("backstepping", "adaptive"),
    samples: int = 64,
    validation_samples: int = 1000,
    validation_seed: int | None = None,
    objective: Objective | None = None,
    weights: CostWeights | None = None,
    effort_limit_dps: float | None = None,
    bounds: dict | None = None,
    max_iter: int = 30,
    workers: int = 2,
    metrics=("max_abs_error_phi_deg", "max_abs_error_alpha_deg", "max_abs_error_beta_deg"),
    progress=None,
) -> Comparison:
    """Tune each of ``controllers`` (start: the paper's gains) on the same ``samples`` training
    samples of ``spec`` under the same effort bound (default: the largest of their start
    efforts on the training set), then fly start and tuned gains on the same validation samples
    (seed ``validation_seed``, default the spec's + 1) and compare the tuned ones pairwise.
    ``bounds``: controller -> {gain: (low, high)} (default: each one's own gains, default
    bounds)."""
    if len(controllers) != 2:
        raise ValueError("a fair comparison is between two controllers")
    objective = objective or Objective()
    weights = weights or CostWeights()
    v_seed = spec.seed + 1 if validation_seed is None else int(validation_seed)
    cfgs = {c: loop_config(spec, c) for c in controllers}
    trains = {c: draw_samples(spec, cfg, samples) for c, cfg in cfgs.items()}
    problems = {
        c: make_problem(
            cfg,
            TuningFile(bounds=dict((bounds or {}).get(c, {}))),
            objective,
            max_iter,
            None,
            workers,
            weights,
        )
        for c, cfg in cfgs.items()
    }
    if effort_limit_dps is None:
        starts = []
        for c in controllers:
            ev = Evaluator(problems[c], trains[c])
            starts.append(ev.at(np.zeros(len(problems[c].tuned))).rms_rate_dps)
        effort_limit_dps = float(max(starts))
    arms = {}
    for c in controllers:
        prob = replace(problems[c], max_rms_surface_rate_dps=effort_limit_dps)
        res = tune(prob, trains[c], progress=(lambda r, c=c: progress(c, r)) if progress else None)
        val = draw_samples(spec, cfgs[c], validation_samples, seed=v_seed)
        before = validate(cfgs[c], val, weights, workers)
        after = validate(res.config(), val, weights, workers)
        arms[c] = Arm(controller=c, result=res, before=before, after=after)
    a, b = (arms[c].after for c in controllers)
    return Comparison(
        arms=arms,
        effort_limit_dps=effort_limit_dps,
        train_seed=spec.seed,
        train_samples=samples,
        validation_seed=v_seed,
        validation_samples=validation_samples,
        paired={m: paired(a, b, m) for m in (*metrics, "rms_surface_rate_dps")},
    )


__all__ = ["Arm", "BOOTSTRAP", "Comparison", "fair_comparison", "paired"]
