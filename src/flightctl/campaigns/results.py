"""Campaign results: the summary (JSON + Markdown) and figures, rebuilt from metrics.parquet.

Per controller: the number of runs, how many diverged, the divergence rate with its 95 % Wilson
score interval, and the median and 95th percentile (numpy's linear interpolation) of the max
tracking errors and max deflections over the runs that did *not* diverge (a diverged run's
metrics stop at the divergence and are not comparable), and, for each max tracking error, the
sampled parameter with the largest |Spearman rank correlation| with it.

``summarize(DIR)`` rebuilds summary.json, summary.md and the figures from DIR/metrics.parquet.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from flightctl.campaigns.sampling import PARAM_COLUMNS

Z95 = 1.959963984540054
"""two-sided 95 % standard-normal quantile"""

ERROR_METRICS = tuple(f"max_abs_error_{c}_deg" for c in ("alpha", "beta", "phi"))
DEFLECTION_METRICS = tuple(f"max_abs_deflection_{s}_deg" for s in ("elevator", "aileron", "rudder"))
SUMMARY_METRICS = ERROR_METRICS + DEFLECTION_METRICS


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (n > 0)."""
    if n <= 0:
        return (math.nan, math.nan)
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (max(0.0, centre - half), min(1.0, centre + half))


def varying_parameters(df) -> list[str]:
    """Sampled parameter columns that take more than one value in the table."""
    return [c for c in PARAM_COLUMNS if c in df and df[c].nunique() > 1]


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


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


def compute_summary(df, meta: dict | None = None) -> dict:
    """The summary dict of a metrics table (see the module docstring)."""
    params = varying_parameters(df)
    controllers = list(dict.fromkeys(df["controller"]))
    out = {
        "campaign": dict(meta or {}),
        "samples": int(df["sample"].nunique()),
        "quantiles_over": "runs that did not diverge",
        "percentile_method": "numpy linear interpolation",
        "varying_parameters": params,
        "controllers": {},
    }
    for c in controllers:
        d = df[df["controller"] == c]
        n = int(len(d))
        k = int(d["diverged"].sum())
        good = d[~d["diverged"].astype(bool)]
        lo, hi = wilson_interval(k, n)
        metrics = {}
        for m in SUMMARY_METRICS:
            v = good[m].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            metrics[m] = (
                {"median": _num(np.median(v)), "p95": _num(np.percentile(v, 95))}
                if v.size
                else {"median": None, "p95": None}
            )
        infl = {}
        for m in ERROR_METRICS:
            p, rho = most_influential(good, m, params) if len(good) >= 3 else (None, math.nan)
            infl[m] = {"parameter": p, "spearman": _num(rho) if p else None}
        reasons: dict[str, int] = {}
        for r in d.loc[d["diverged"].astype(bool), "reason"]:
            key = re.sub(r"[-+]?\d[\d.]*(e[-+]?\d+)?", "#", str(r).split(": ", 1)[-1])
            reasons[key] = reasons.get(key, 0) + 1
        out["controllers"][c] = {
            "runs": n,
            "diverged": k,
            "completed": n - k,
            "divergence_rate": k / n if n else None,
            "divergence_rate_wilson95": [lo, hi],
            "metrics": metrics,
            "most_influential": infl,
            "divergence_reasons": dict(sorted(reasons.items(), key=lambda kv: -kv[1])),
        }
    if "contraction_rho_trim" in df:
        rho = df.drop_duplicates("sample")["contraction_rho_trim"].to_numpy(dtype=float)
        out["contraction_rho_trim"] = {
            "max": _num(rho.max()) if rho.size else None,
            "samples_at_or_above_1": int((rho >= 1.0).sum()),
            "meaning": "rho(I - ghat2^-1 g2) at the paper's trim; below 1 the u-dependent part "
            "of the modeling error is a contraction (theory note Sec. 3.2 (a))",
        }
    out["paired"] = paired_summary(df, controllers)
    return out


def paired_summary(df, controllers: list) -> dict:
    """Controllers compared on the same samples: only the samples that every controller
    completed, so that a controller diverging on the hard samples does not look better."""
    ok = ~df["diverged"].astype(bool)
    per = df[ok].groupby("sample")["controller"].nunique()
    common = set(per[per == len(controllers)].index)
    d = df[df["sample"].isin(common)]
    out = {"samples_all_completed": len(common), "median": {}, "fraction_lower": {}}
    for m in ERROR_METRICS:
        wide = d.pivot(index="sample", columns="controller", values=m)
        out["median"][m] = {c: _num(wide[c].median()) if len(wide) else None for c in controllers}
        for a in controllers:
            for b in controllers:
                if a != b and len(wide):
                    key = f"{a} < {b}"
                    out["fraction_lower"].setdefault(key, {})[m] = float((wide[a] < wide[b]).mean())
    return out


def _fmt(v, digits=3):
    return "-" if v is None else f"{v:.{digits}g}"


def summary_markdown(summary: dict) -> str:
    """summary.md text."""
    camp = summary.get("campaign", {})
    ctrls = list(summary["controllers"])
    lines = [f"# Campaign {camp.get('name', '')}".rstrip(), ""]
    lines.append(
        f"{summary['samples']} samples, each flown by {', '.join(ctrls)}"
        + (f"; seed {camp['seed']}" if "seed" in camp else "")
        + "."
    )
    lines += [
        "",
        "## Divergence",
        "",
        "| controller | runs | diverged | rate | 95 % Wilson interval |",
        "|---|---|---|---|---|",
    ]
    for c, s in summary["controllers"].items():
        lo, hi = s["divergence_rate_wilson95"]
        lines.append(
            f"| {c} | {s['runs']} | {s['diverged']} | {100 * s['divergence_rate']:.1f} "
            f"% | {100 * lo:.1f} to {100 * hi:.1f} % |"
        )
    lines += [
        "",
        "## Max tracking errors and deflections (runs that did not diverge)",
        "",
        "| metric | " + " | ".join(f"{c} median | {c} p95" for c in ctrls) + " |",
        "|---|" + "---|---|" * len(ctrls),
    ]
    for m in SUMMARY_METRICS:
        cells = []
        for c in ctrls:
            q = summary["controllers"][c]["metrics"][m]
            cells += [_fmt(q["median"]), _fmt(q["p95"])]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Sampled parameter most rank-correlated with each max error",
        "",
        "| metric | " + " | ".join(ctrls) + " |",
        "|---|" + "---|" * len(ctrls),
    ]
    for m in ERROR_METRICS:
        cells = []
        for c in ctrls:
            i = summary["controllers"][c]["most_influential"][m]
            cells.append(
                "-" if i["parameter"] is None else f"{i['parameter']} (rho = {i['spearman']:+.2f})"
            )
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    reasons = {
        c: s["divergence_reasons"]
        for c, s in summary["controllers"].items()
        if s["divergence_reasons"]
    }
    rho = summary.get("contraction_rho_trim")
    if rho and rho["max"] is not None:
        lines += [
            "",
            f"Largest rho(I - ghat2^-1 g2) at the paper's trim over the samples: "
            f"{rho['max']:.3f} ({rho['samples_at_or_above_1']} samples at or above 1, where "
            "the u-dependent modeling error is no longer a contraction).",
        ]
    paired = summary.get("paired")
    if paired and len(ctrls) > 1:
        lines += [
            "",
            f"## Paired: the {paired['samples_all_completed']} samples every controller completed",
            "",
            "| metric | "
            + " | ".join(f"{c} median" for c in ctrls)
            + " | "
            + " | ".join(f"P({k})" for k in paired["fraction_lower"])
            + " |",
            "|---|" + "---|" * (len(ctrls) + len(paired["fraction_lower"])),
        ]
        for m in ERROR_METRICS:
            cells = [_fmt(paired["median"][m][c]) for c in ctrls]
            cells += [f"{paired['fraction_lower'][k][m]:.2f}" for k in paired["fraction_lower"]]
            lines.append(f"| {m} | " + " | ".join(cells) + " |")
    if reasons:
        lines += ["", "## Divergence reasons", ""]
        for c, r in reasons.items():
            lines.append(f"- {c}: " + "; ".join(f"{k} ({v})" for k, v in r.items()))
    lines += ["", "Figures: figures/error_cdf.png, figures/error_vs_factor.png.", ""]
    return "\n".join(lines)


def write_summary(out: str | Path, df, spec=None, figures: bool = True) -> dict:
    """Write summary.json, summary.md (and the figures) into ``out``; returns the summary."""
    from flightctl.io import write_atomic

    out = Path(out)
    meta = {}
    if spec is not None:
        meta = {
            "name": spec.name,
            "runs": spec.runs,
            "seed": spec.seed,
            "controllers": list(spec.controllers),
            "fingerprint": spec.fingerprint(),
        }
    summary = compute_summary(df, meta)
    write_atomic(out / "summary.json", json.dumps(summary, indent=2, allow_nan=False) + "\n")
    write_atomic(out / "summary.md", summary_markdown(summary))
    if figures:
        from flightctl.plots.campaign import save_figures

        save_figures(df, summary, out / "figures")
    return summary


def summarize(out: str | Path, figures: bool = True) -> dict:
    """Rebuild summary.json, summary.md and the figures of DIR from its metrics.parquet."""
    from flightctl.campaigns.runner import require_extra

    require_extra()
    import pandas as pd

    out = Path(out)
    path = out / "metrics.parquet"
    if not path.exists():
        raise ValueError(
            f"{out} holds no metrics.parquet (is it a finished campaign folder? "
            "an interrupted one continues with 'campaign run SPEC --out DIR "
            "--resume')"
        )
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several types
        raise ValueError(f"cannot read {path}: {exc}") from None
    missing = [c for c in ("sample", "controller", "diverged", *SUMMARY_METRICS) if c not in df]
    if missing:
        raise ValueError(f"{path} lacks the column(s) {', '.join(missing)}")
    spec = None
    if (out / "spec.toml").exists():
        from flightctl.campaigns.spec import load_spec

        try:
            spec = load_spec(out / "spec.toml")
        except ValueError:
            spec = None
    return write_summary(out, df, spec, figures=figures)


__all__ = ["compute_summary", "summarize", "summary_markdown", "wilson_interval", "write_summary"]
