"""Campaign results: the summary (JSON + Markdown) of a metrics table, and reading one back.

Per controller: the number of runs, how many diverged, the divergence rate with its 95 % Wilson
score interval, and the median and 95th percentile (numpy's linear interpolation) of the max
tracking errors and max deflections over the runs that did *not* diverge (a diverged run's
metrics stop at the divergence and are not comparable), and, for each max tracking error, the
sampled parameter with the largest |Spearman rank correlation| with it (``stats``).

Degenerate campaigns are results: when every run of a controller diverged, when there is a
single sample (or fewer than three, too few for a rank correlation) or a single controller
(nothing to pair), the summary says so in ``notes`` (and summary.md under "Notes"), and the
numbers it cannot give are None (``-`` in summary.md).

``write_summary`` writes summary.json and summary.md; ``read_metrics`` reads DIR/metrics.parquet
back (one-line errors). The figures, and ``summarize`` that rebuilds everything of a folder, are
the report layer's (``flightctl.report.campaign``).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from flightctl.campaigns.columns import CONTRACTION_COLUMN, ERROR_METRICS, SUMMARY_METRICS
from flightctl.campaigns.manifest import METRICS_FILE
from flightctl.campaigns.spec import CampaignSpec
from flightctl.campaigns.stats import (
    finite_or_none,
    most_influential,
    paired_summary,
    varying_parameters,
    wilson_interval,
)
from flightctl.io import json_text, write_atomic
from flightctl.optional import require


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
                {
                    "median": finite_or_none(np.median(v)),
                    "p95": finite_or_none(np.percentile(v, 95)),
                }
                if v.size
                else {"median": None, "p95": None}
            )
        infl = {}
        for m in ERROR_METRICS:
            p, rho = most_influential(good, m, params) if len(good) >= 3 else (None, math.nan)
            infl[m] = {"parameter": p, "spearman": finite_or_none(rho) if p else None}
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
    if CONTRACTION_COLUMN in df:
        rho = df.drop_duplicates("sample")[CONTRACTION_COLUMN].to_numpy(dtype=float)
        out[CONTRACTION_COLUMN] = {
            "max": finite_or_none(rho.max()) if rho.size else None,
            "samples_at_or_above_1": int((rho >= 1.0).sum()),
            "meaning": "rho(I - ghat2^-1 g2) at the paper's trim; below 1 the u-dependent part "
            "of the modeling error is a contraction (docs/theory/derivations.md, the "
            "contraction condition)",
        }
    out["paired"] = paired_summary(df, controllers, ERROR_METRICS)
    out["notes"] = degenerate_notes(out)
    return out


def degenerate_notes(summary: dict) -> list[str]:
    """What a degenerate campaign's summary cannot show, in words (empty for a full one)."""
    notes = []
    ctrls = summary["controllers"]
    for c, s in ctrls.items():
        if s["runs"] and not s["completed"]:
            every = f"all {s['runs']} runs" if s["runs"] > 1 else "its only run"
            notes.append(
                f"{c}: {every} diverged (divergence rate 100 %): no error quantiles, "
                "correlations or error figures for it"
            )
    n = summary["samples"]
    if n == 1:
        notes.append("a single sample: the quantiles are that sample's values; no correlations")
    elif n < 3:
        notes.append(f"{n} samples: too few for rank correlations")
    elif not summary["varying_parameters"]:
        notes.append("no sampled parameter varies: no correlations")
    if len(ctrls) == 1:
        notes.append(f"a single controller ({next(iter(ctrls))}): no paired comparison")
    elif not summary["paired"]["samples_all_completed"]:
        notes.append("no sample was completed by every controller: no paired comparison")
    return notes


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
    if summary.get("notes"):
        lines += ["", "## Notes", ""] + [f"- {n}" for n in summary["notes"]]
    lines += [
        "",
        "## Divergence",
        "",
        "| controller | runs | diverged | rate | 95 % Wilson interval |",
        "|---|---|---|---|---|",
    ]
    for c, s in summary["controllers"].items():
        lo, hi = s["divergence_rate_wilson95"]
        rate = "-" if s["divergence_rate"] is None else f"{100 * s['divergence_rate']:.1f} %"
        ci = "-" if lo is None or hi is None else f"{100 * lo:.1f} to {100 * hi:.1f} %"
        lines.append(f"| {c} | {s['runs']} | {s['diverged']} | {rate} | {ci} |")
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


def summary_meta(spec: CampaignSpec, fingerprint: str | None = None) -> dict:
    """The ``campaign`` block of a summary: the spec's name, runs, seed and controllers, and the
    fingerprint of the results (``spec.fingerprint()`` when not given)."""
    return {
        "name": spec.name,
        "runs": spec.runs,
        "seed": spec.seed,
        "controllers": list(spec.controllers),
        "fingerprint": fingerprint or spec.fingerprint(),
    }


def write_summary(
    out: str | Path, df, spec: CampaignSpec | None = None, meta: dict | None = None
) -> dict:
    """Write summary.json and summary.md into ``out``; returns the summary. Its ``campaign``
    block is ``meta``, or ``summary_meta(spec)``, or empty."""
    out = Path(out)
    if meta is None:
        meta = summary_meta(spec) if spec is not None else {}
    summary = compute_summary(df, meta)
    write_atomic(out / "summary.json", json_text(summary))
    write_atomic(out / "summary.md", summary_markdown(summary))
    return summary


def read_metrics(out: str | Path):
    """DIR/metrics.parquet as a pandas DataFrame; one-line ``ValueError`` when the folder
    holds none, or a table without the columns the summary needs."""
    require("pandas", "pyarrow")
    import pandas as pd

    out = Path(out)
    path = out / METRICS_FILE
    if not path.exists():
        raise ValueError(
            f"{out} holds no {METRICS_FILE} (is it a finished campaign folder? "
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
    return df


__all__ = [
    "compute_summary",
    "degenerate_notes",
    "read_metrics",
    "summary_markdown",
    "summary_meta",
    "write_summary",
]
