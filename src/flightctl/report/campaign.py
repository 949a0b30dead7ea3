"""The report of a campaign folder: summary.json, summary.md and the figures.

``write_figures(DIR, metrics)`` draws the campaign figures into DIR/figures (the ``figures``
hook of ``flightctl.campaigns.runner.run_campaign``); ``summarize(DIR)`` rebuilds the summary
and the figures of a finished campaign from its metrics.parquet (``flightctl campaign
summarize``).
"""

from __future__ import annotations

from pathlib import Path

from flightctl.campaigns.manifest import SPEC_FILE
from flightctl.campaigns.results import read_metrics, write_summary
from flightctl.campaigns.spec import load_spec
from flightctl.plots.campaign import save_figures

FIGURE_DIR = "figures"


def write_figures(out: str | Path, df) -> list[Path]:
    """Draw the campaign figures of metrics table ``df`` into ``out``/figures."""
    return save_figures(df, Path(out) / FIGURE_DIR)


def summarize(out: str | Path, figures: bool = True) -> dict:
    """Rebuild summary.json, summary.md and (``figures``) the figures of campaign folder
    ``out`` from its metrics.parquet; returns the summary."""
    out = Path(out)
    df = read_metrics(out)
    spec = None
    if (out / SPEC_FILE).exists():
        try:
            spec = load_spec(out / SPEC_FILE)
        except ValueError:  # a spec of other code: the summary goes without its metadata
            spec = None
    summary = write_summary(out, df, spec)
    if figures:
        write_figures(out, df)
    return summary


__all__ = ["FIGURE_DIR", "summarize", "write_figures"]
