"""Validation: a loop with given gains flown on a sample set, one row of metrics per sample.

The runs are the campaign's (``flightctl.campaigns.batch.build_batched``: the compiled,
disk-cached run mapped over a chunk of samples on threads); each is checked for divergence and
summarised by the same ``to_trajectory`` and ``metrics.tracking.summary`` as any flightctl run,
plus its RMS surface rate (``metrics.effort``) and its cost (``sim.sensitivity``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flightctl.campaigns.batch import build_batched, call_numpy
from flightctl.metrics.effort import rms_surface_rate_dps
from flightctl.metrics.tracking import CHANNELS, SURFACES, summary
from flightctl.model.actuators import surface_limits_rad
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout
from flightctl.sim.sensitivity import CostWeights, trajectory_values
from flightctl.sim.simulate import to_trajectory
from flightctl.tuning.samples import SampleSet

CHUNK = 50
"""samples per batched call (memory: about 1 MB per sample of a 20 s run)"""

METRICS = (
    *(f"max_abs_error_{c}_deg" for c in CHANNELS),
    *(f"rms_error_{c}_deg" for c in CHANNELS),
    *(f"max_abs_deflection_{s}_deg" for s in SURFACES),
    "max_deflection_frac",
    "rms_surface_rate_dps",
    "cost",
)
"""per-sample metrics of a validation (NaN where the run diverged)"""


@dataclass(frozen=True)
class Validation:
    """A loop flown on a sample set."""

    controller: str
    gains: dict
    seed: int
    indices: tuple[int, ...]
    metrics: dict
    """``METRICS`` -> one value per sample"""
    diverged: np.ndarray
    """bool per sample"""
    reasons: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.indices)

    def completed(self) -> np.ndarray:
        return ~self.diverged

    def quantile(self, metric: str, q: float) -> float:
        v = self.metrics[metric][self.completed()]
        return float(np.quantile(v, q)) if v.size else math.nan

    def summary(self) -> dict:
        """median, p95 and max of every metric over the runs that did not diverge."""
        out = {
            "samples": self.size,
            "diverged": int(np.sum(self.diverged)),
            "seed": self.seed,
        }
        for m in METRICS:
            out[m] = {
                "median": self.quantile(m, 0.5),
                "p95": self.quantile(m, 0.95),
                "max": self.quantile(m, 1.0),
            }
        return out


def validate(
    cfg: ClosedLoopConfig,
    samples: SampleSet,
    weights: CostWeights | None = None,
    workers: int = 2,
) -> Validation:
    """Fly ``cfg`` (its gains) on every sample of ``samples``."""
    steps = samples.steps
    params_all = samples.params_with(cfg, cfg.gain_vector())
    keep = Layout.of(cfg).filter.stop
    inputs = cfg.step_input_rows()
    lim = np.asarray(surface_limits_rad())
    rows: dict[str, list] = {m: [] for m in METRICS}
    diverged, reasons = [], []
    n = samples.size
    batched: dict = {}
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        k = stop - start
        if k not in batched:
            batched[k] = build_batched(cfg, steps, k, workers)
        fun = batched[k]
        z0s = samples.z0s[:, start:stop]
        cmds = samples.commands[:, start * steps : stop * steps]
        ps = params_all[:, start:stop]
        zs, outs = call_numpy(fun, (z0s, cmds, ps))
        for i in range(k):
            sl = slice(i * steps, (i + 1) * steps)
            # the per-step input: the commands, the mission rows (outer loops), the noise rows
            setup = replace(
                samples.base,
                z0=z0s[:keep, i],
                commands=cmds[inputs["commands"], sl],
                mission=cmds[inputs["mission"], sl] if cfg.guidance is not None else None,
                noise=cmds[inputs["noise"], sl] if cfg.sensors is not None else None,
            )
            traj = to_trajectory(cfg, setup, zs[:, sl], outs[:, sl])
            s = summary(traj)
            vals = trajectory_values(traj, weights)
            bad = bool(traj.diverged)
            diverged.append(bad)
            reasons.append(traj.reason if bad else "")
            for c in CHANNELS:
                rows[f"max_abs_error_{c}_deg"].append(_num(s["max_abs_error_deg"][c], bad))
                rows[f"rms_error_{c}_deg"].append(_num(s["rms_error_deg"][c], bad))
            for name in SURFACES:
                rows[f"max_abs_deflection_{name}_deg"].append(
                    _num(s["max_abs_deflection_deg"][name], bad)
                )
            frac = np.max(np.abs(traj.deflections) / lim) if len(traj.time_s) else math.nan
            rows["max_deflection_frac"].append(_num(frac, bad))
            rows["rms_surface_rate_dps"].append(_num(rms_surface_rate_dps(traj), bad))
            rows["cost"].append(vals["cost"])
    return Validation(
        controller=cfg.controller.name,
        gains=cfg.gains(),
        seed=samples.seed,
        indices=samples.indices,
        metrics={m: np.asarray(v, dtype=float) for m, v in rows.items()},
        diverged=np.asarray(diverged, dtype=bool),
        reasons=tuple(reasons),
    )


def _num(v, diverged: bool) -> float:
    if diverged or v is None:
        return math.nan
    return float(v)


__all__ = ["CHUNK", "METRICS", "Validation", "validate"]
