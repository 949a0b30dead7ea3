"""Summary metrics of a closed-loop run."""

from __future__ import annotations

import numpy as np

from flightctl.model.state import X
from flightctl.sim.trajectory import Trajectory
from flightctl.units import DEG_PER_RAD as DEG

CHANNELS = ("alpha", "beta", "phi")
SURFACES = ("elevator", "aileron", "rudder")


def rms_surface_rate_dps(traj: Trajectory) -> float:
    """RMS over time and surfaces of the surface-command rate [deg/s] (NaN for < 2 samples)."""
    if len(traj.time_s) < 2:
        return float("nan")
    rates = np.diff(traj.deflections, axis=0) / np.diff(traj.time_s)[:, None]
    return float(np.sqrt(np.mean(rates**2)) * DEG)


def summary(traj: Trajectory, wall_time_s: float | None = None) -> dict:
    """The run summary of the CLI and campaigns (degrees, JSON-ready)."""
    err = traj.tracking_error * DEG
    defl = traj.deflections * DEG
    good = len(traj.time_s) > 0
    out = {
        "controller": traj.controller,
        "diverged": bool(traj.diverged),
        "diverged_at_s": traj.diverged_at_s,
        "reason": traj.reason,
        "max_abs_error_deg": {
            c: float(np.max(np.abs(err[:, i]))) if good else None for i, c in enumerate(CHANNELS)
        },
        "rms_error_deg": {
            c: float(np.sqrt(np.mean(err[:, i] ** 2))) if good else None
            for i, c in enumerate(CHANNELS)
        },
        "max_abs_deflection_deg": {
            s: float(np.max(np.abs(defl[:, i]))) if good else None for i, s in enumerate(SURFACES)
        },
        "steps": int(max(len(traj.time_s) - 1, 0)),
        "final_time_s": float(traj.time_s[-1]) if good else 0.0,
        "max_weight_norm": float(np.max(traj.weight_norm)) if good else None,
        "min_speed_fps": float(np.min(traj.states[:, X.VT])) if good else None,
        "min_altitude_ft": float(np.min(traj.states[:, X.ALT])) if good else None,
        "min_altitude_s": float(traj.time_s[np.argmin(traj.states[:, X.ALT])]) if good else None,
        "rms_surface_rate_dps": rms_surface_rate_dps(traj) if good else None,
    }
    if wall_time_s is not None:
        out["wall_time_s"] = float(wall_time_s)
    return out
