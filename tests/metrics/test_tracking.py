"""Tests of the run summary (``flightctl.metrics.tracking.summary``) against numbers worked out
by hand on a small made-up run."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from flightctl.metrics.tracking import summary
from flightctl.model.state import NX, X


def _run(n: int = 5):
    """A run of ``n`` samples whose every channel is a different, known ramp."""
    t = np.linspace(0.0, 0.4, n)
    states = np.zeros((n, NX))
    states[:, X.VT] = 500.0 - 10.0 * np.arange(n)  # min 460 ft/s at the last sample
    states[:, X.ALT] = 10_000.0  # larger than vt: a positional slip would show
    states[:, X.POWER] = 20.0
    err = np.radians(np.array([1.0, -2.0, 0.5]))[None, :] * np.linspace(0, 1, n)[:, None]
    defl = np.radians(np.array([-3.0, 4.0, 1.0]))[None, :] * np.ones((n, 1))
    return SimpleNamespace(
        time_s=t,
        states=states,
        tracking_error=err,
        deflections=defl,
        weight_norm=np.linspace(0.0, 2.0, n),
        controller="backstepping",
        diverged=False,
        diverged_at_s=None,
        reason="",
    )


def test_summary_of_a_known_run():
    s = summary(_run(), wall_time_s=0.25)
    assert s["min_speed_fps"] == 460.0, "min_speed_fps must come from the vt state"
    assert s["max_abs_error_deg"] == pytest.approx({"alpha": 1.0, "beta": 2.0, "phi": 0.5})
    # rms of a ramp 0..a over 5 equal steps: a sqrt(mean(k^2)/16), k = 0..4 -> a sqrt(30/80)
    rms = math.sqrt(30.0 / 80.0)
    assert s["rms_error_deg"] == pytest.approx({"alpha": rms, "beta": 2 * rms, "phi": rms / 2})
    assert s["max_abs_deflection_deg"] == pytest.approx(
        {"elevator": 3.0, "aileron": 4.0, "rudder": 1.0}
    )
    assert s["steps"] == 4 and s["final_time_s"] == pytest.approx(0.4)
    assert s["max_weight_norm"] == 2.0 and s["wall_time_s"] == 0.25


def test_summary_of_an_empty_run():
    run = _run(0)
    s = summary(run)
    assert s["min_speed_fps"] is None and s["steps"] == 0 and s["final_time_s"] == 0.0
    assert set(s["rms_error_deg"].values()) == {None}
    assert "wall_time_s" not in s
