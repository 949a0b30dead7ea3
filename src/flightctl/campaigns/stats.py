"""Statistics of a campaign's metrics table: proportions, rank correlations, paired comparisons.

Functions of a pandas DataFrame (one row per sample and controller) and of plain numbers; the
campaign summary and the campaign figures both use them. pandas (the optional ``campaign``
extra) is imported only where ranks are taken.
"""

from __future__ import annotations

import math

import numpy as np

from flightctl.campaigns.sampling import (
    NOISE_SEED_COLUMN,
    PARAM_COLUMNS,
    SENSOR_PREFIX,
)

Z95 = 1.959963984540054
"""two-sided 95 % standard-normal quantile"""


def finite_or_none(v) -> float | None:
    """``float(v)``, or None when it is not finite (JSON has no nan)."""
    v = float(v)
    return v if math.isfinite(v) else None


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (n > 0)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Clopper-Pearson ("exact") interval of a binomial proportion k/n (n > 0): the p at which
    seeing k or more failures (the lower bound), or k or fewer (the upper bound), has
    probability (1 - confidence) / 2; 0 and 1 at k = 0 and k = n. From the beta quantiles
    (scipy.stats.beta)."""
    from scipy.stats import beta

    if n <= 0:
        return (math.nan, math.nan)
    tail = (1.0 - confidence) / 2.0
    lo = 0.0 if k == 0 else float(beta.ppf(tail, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1.0 - tail, k + 1, n - k))
    return (lo, hi)


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjusted p-values (family-wise error control over all of them): the
    i-th smallest p times (m - i + 1), made non-decreasing in that order, capped at 1. NaN
    entries (no test) stay NaN and do not count in m."""
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    ok = np.flatnonzero(np.isfinite(p))
    m = len(ok)
    if not m:
        return out
    order = ok[np.argsort(p[ok], kind="stable")]
    scaled = np.minimum(1.0, p[order] * (m - np.arange(m)))
    out[order] = np.maximum.accumulate(scaled)
    return out


def varying_parameters(df) -> list[str]:
    """Sampled parameter columns that take more than one value in the table: the uncertainty,
    then the sampled sensor levels (a noise seed is an identity, not a level; gain columns are
    left out, since they also differ between controllers that are not sampled)."""
    extra = [c for c in df.columns if c.startswith(SENSOR_PREFIX) and c != NOISE_SEED_COLUMN]
    return [c for c in (*PARAM_COLUMNS, *extra) if c in df and df[c].nunique() > 1]


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman rank correlation (average ranks for ties); nan if either is constant."""
    import pandas as pd

    rx = pd.Series(x).rank().to_numpy()
    ry = pd.Series(y).rank().to_numpy()
    if len(rx) < 3 or np.std(rx) == 0 or np.std(ry) == 0:
        return math.nan
    return float(np.corrcoef(rx, ry)[0, 1])


def most_influential(df, metric: str, params: list[str]) -> tuple[str | None, float]:
    """The parameter of ``params`` with the largest |Spearman rho| with ``metric``."""
    best, rho_best = None, math.nan
    y = df[metric].to_numpy(dtype=float)
    ok = np.isfinite(y)
    for p in params:
        rho = spearman(df[p].to_numpy(dtype=float)[ok], y[ok])
        if math.isfinite(rho) and (best is None or abs(rho) > abs(rho_best)):
            best, rho_best = p, rho
    return best, rho_best


def pooled_most_influential(good, params: list[str], metric: str, controllers) -> str | None:
    """The parameter of ``params`` with the largest mean |Spearman rho| with ``metric`` over
    ``controllers``, each ranked on its own runs of ``good`` (a controller with fewer than 3
    runs counts 0): the parameter the error-vs-parameter figures show."""
    scores: dict[str, list[float]] = {}
    for c in controllers:
        d = good[good["controller"] == c]
        for p in params:
            _, rho = most_influential(d, metric, [p]) if len(d) >= 3 else (None, math.nan)
            scores.setdefault(p, []).append(abs(rho) if math.isfinite(rho) else 0.0)
    return max(scores, key=lambda p: np.mean(scores[p])) if scores else None


def paired_summary(df, controllers: list, metrics: tuple[str, ...]) -> dict:
    """Controllers compared on the same samples: only the samples that every controller
    completed, so that a controller diverging on the hard samples does not look better.

    Per metric: each controller's median, and for each ordered pair (a, b) the fraction of
    those samples on which a's value is below b's.
    """
    ok = ~df["diverged"].astype(bool)
    per = df[ok].groupby("sample")["controller"].nunique()
    common = set(per[per == len(controllers)].index)
    d = df[df["sample"].isin(common)]
    out = {"samples_all_completed": len(common), "median": {}, "fraction_lower": {}}
    for m in metrics:
        wide = d.pivot(index="sample", columns="controller", values=m)
        out["median"][m] = {
            c: finite_or_none(wide[c].median()) if len(wide) else None for c in controllers
        }
        for a in controllers:
            for b in controllers:
                if a != b and len(wide):
                    key = f"{a} < {b}"
                    out["fraction_lower"].setdefault(key, {})[m] = float((wide[a] < wide[b]).mean())
    return out


__all__ = [
    "Z95",
    "clopper_pearson",
    "holm",
    "most_influential",
    "pooled_most_influential",
    "paired_summary",
    "spearman",
    "varying_parameters",
    "wilson_interval",
]
