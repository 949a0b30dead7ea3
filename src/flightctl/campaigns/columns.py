"""The columns of a campaign's metrics table (``metrics.parquet``) after the sampled parameters.

Per run: the summary metrics of ``flightctl.metrics.tracking.summary``, flattened to one column
each (``metric_row``), then the contraction radius of the sample's moment factors. The sampled
parameters before them are ``flightctl.campaigns.sampling.PARAM_COLUMNS``.
"""

from __future__ import annotations

import math

CHANNELS = ("alpha", "beta", "phi")
"""tracked channels"""
SURFACES = ("elevator", "aileron", "rudder")

ERROR_METRICS = tuple(f"max_abs_error_{c}_deg" for c in CHANNELS)
"""max |tracking error| per channel [deg]"""
RMS_METRICS = tuple(f"rms_error_{c}_deg" for c in CHANNELS)
DEFLECTION_METRICS = tuple(f"max_abs_deflection_{s}_deg" for s in SURFACES)
"""max |surface deflection| [deg]"""
SUMMARY_METRICS = ERROR_METRICS + DEFLECTION_METRICS
"""the metrics whose quantiles the campaign summary reports"""

METRIC_COLUMNS = (
    *ERROR_METRICS,
    *RMS_METRICS,
    *DEFLECTION_METRICS,
    "diverged",
    "diverged_at_s",
    "reason",
    "steps",
    "final_time_s",
    "max_weight_norm",
    "min_speed_fps",
    "rms_surface_rate_dps",
    "contraction_rho_max",
    "d1_fraction_inside",
    "d2_fraction_inside",
)
"""per-run metrics (``flightctl.metrics.tracking.summary``, flattened, and the Lyapunov
monitors of ``flightctl.metrics.lyapunov.lyapunov_report``: the largest rho(I - ghat2^-1 g2)
along the run, the fraction of samples in D1 and certainly in D2), after the parameters"""
LYAPUNOV_COLUMNS = METRIC_COLUMNS[-3:]
"""the Lyapunov monitors among the metrics"""
LYAPUNOV_EVERY = 40
"""campaigns monitor the Lyapunov quantities at every 40th sample (0.2 s at 5 ms)"""
POINT_COLUMN = "point"
"""the column of a run's front point: the aggressiveness s of its loop's bandwidth family at
which it flew (1: the loop's own gains; ``flightctl.control.base.Controller.family_gains``)"""
CONTRACTION_COLUMN = "contraction_rho_trim"
"""rho(I - ghat2^-1 g2) of the sample's moment factors at the paper's trim (the contraction
condition of docs/theory/derivations.md: below 1 the u-dependent part of the modeling error is a
contraction)"""


def metric_row(summary: dict, lyapunov: dict | None = None) -> dict:
    """The ``METRIC_COLUMNS`` of one run from its ``metrics.tracking.summary`` and
    ``metrics.lyapunov.lyapunov_report`` (None or absent -> nan)."""
    ly = lyapunov or {}
    out = {
        "contraction_rho_max": ly.get("contraction_rho_max"),
        "d1_fraction_inside": ly.get("d1", {}).get("fraction_inside"),
        "d2_fraction_inside": ly.get("d2", {}).get("fraction_certainly_inside"),
    }
    for c in CHANNELS:
        out[f"max_abs_error_{c}_deg"] = summary["max_abs_error_deg"][c]
    for c in CHANNELS:
        out[f"rms_error_{c}_deg"] = summary["rms_error_deg"][c]
    for s in SURFACES:
        out[f"max_abs_deflection_{s}_deg"] = summary["max_abs_deflection_deg"][s]
    out["diverged"] = bool(summary["diverged"])
    out["diverged_at_s"] = (
        math.nan if summary["diverged_at_s"] is None else float(summary["diverged_at_s"])
    )
    out["reason"] = summary["reason"]
    out["steps"] = int(summary["steps"])
    for k in ("final_time_s", "max_weight_norm", "min_speed_fps", "rms_surface_rate_dps"):
        out[k] = math.nan if summary[k] is None else float(summary[k])
    return {k: (math.nan if v is None else v) for k, v in out.items()}


__all__ = [
    "CONTRACTION_COLUMN",
    "DEFLECTION_METRICS",
    "ERROR_METRICS",
    "LYAPUNOV_COLUMNS",
    "LYAPUNOV_EVERY",
    "METRIC_COLUMNS",
    "POINT_COLUMN",
    "SUMMARY_METRICS",
    "metric_row",
]
