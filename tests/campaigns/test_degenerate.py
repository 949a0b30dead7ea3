"""Degenerate campaigns are results (issue 9, item 2).

A campaign in which every run diverges (before: exit 2 "Data cannot be log-scaled ...",
campaign.json left "running"), one with a single sample, one with a single controller: each
gives summary.json, summary.md and the figures, which say what they cannot show, with exit 0.
The all-diverged case runs end to end through the CLI as a subprocess.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import warnings
from contextlib import redirect_stdout
from pathlib import Path

import numpy as np
import pytest

from flightctl.cli import main

pytest.importorskip("pyarrow")

SRC = Path(__file__).resolve().parents[2] / "src"
PNG = b"\x89PNG\r\n\x1a\n"

# The c.g. moved aft by 0.1 cbar (statically unstable), 1 % of the elevator left and gains that
# do nothing: alpha leaves the Morelli envelope at about 1.1 s in every run, either controller.
ALL_DIVERGE = """\
[campaign]
name = "all-diverged"
runs = 3
seed = 1
controllers = ["backstepping", "adaptive"]
chunk_runs = 2

[scenario]
duration_s = 2.0

[gains]
k1 = 1e-6
k2 = 1e-6

[uncertainty]
xcg_shift_cbar = { distribution = "fixed", value = 0.1 }
alpha0_deg = { distribution = "uniform", low = 4.0, high = 5.0 }
q0_dps = { distribution = "uniform", low = 19.0, high = 20.0 }
elevator_loss_rel = { distribution = "fixed", value = 0.99 }
"""

SINGLE = """\
[campaign]
name = "single"
runs = 1
seed = 4
controllers = ["backstepping"]

[scenario]
duration_s = 2.0

[uncertainty]
alpha0_deg = { distribution = "normal", std = 0.5 }
"""


def _texts(fig) -> str:
    return " ".join(t.get_text() for ax in fig.axes for t in ax.texts) + fig.get_suptitle()


def _figures_ok(out: Path) -> None:
    for name in ("error_cdf.png", "error_vs_factor.png"):
        assert (out / "figures" / name).read_bytes()[:8] == PNG, name


def test_all_diverged_campaign_is_a_result(tmp_path):
    spec = tmp_path / "all.toml"
    spec.write_text(ALL_DIVERGE)
    out = tmp_path / "out"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SRC), env.get("PYTHONPATH")]))
    res = subprocess.run(
        [sys.executable, "-m", "flightctl.cli", "campaign", "run", str(spec), "--out", str(out)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr
    assert "diverged 3/3 (100.0 %" in res.stdout
    assert json.loads((out / "campaign.json").read_text())["status"] == "complete"
    summary = json.loads((out / "summary.json").read_text())
    for c in ("backstepping", "adaptive"):
        s = summary["controllers"][c]
        assert s["diverged"] == s["runs"] == 3 and s["divergence_rate"] == 1.0
        assert s["metrics"]["max_abs_error_alpha_deg"] == {"median": None, "p95": None}
        assert any(n.startswith(f"{c}: all 3 runs diverged") for n in summary["notes"])
    assert summary["paired"]["samples_all_completed"] == 0
    md = (out / "summary.md").read_text()
    assert "## Notes" in md and "all 3 runs diverged" in md and "| 100.0 % |" in md
    _figures_ok(out)
    # the figures say so, and summarize rebuilds them the same way
    from flightctl.campaigns.results import read_metrics
    from flightctl.plots.campaign import error_cdfs, error_vs_factor

    df = read_metrics(out)
    for fig in (error_cdfs(df), error_vs_factor(df)):
        assert "every run diverged" in _texts(fig) and "all 6 runs diverged" in _texts(fig)
    with redirect_stdout(io.StringIO()):
        assert main(["campaign", "summarize", str(out)]) == 0


def test_single_sample_single_controller_is_a_result(tmp_path):
    spec = tmp_path / "single.toml"
    spec.write_text(SINGLE)
    out = tmp_path / "out"
    with redirect_stdout(io.StringIO()) as text:
        assert main(["campaign", "run", str(spec), "--out", str(out)]) == 0
    assert "a single sample" in text.getvalue()
    summary = json.loads((out / "summary.json").read_text())
    notes = " ".join(summary["notes"])
    assert "a single sample" in notes and "a single controller (backstepping)" in notes
    assert "a single sample" in (out / "summary.md").read_text()
    q = summary["controllers"]["backstepping"]["metrics"]["max_abs_error_alpha_deg"]
    assert q["median"] == q["p95"] > 0
    _figures_ok(out)
    from flightctl.campaigns.results import read_metrics
    from flightctl.plots.campaign import error_vs_factor

    assert "a single completed sample" in _texts(error_vs_factor(read_metrics(out)))


def test_figures_handle_zero_and_missing_errors(tmp_path):
    """Max errors of exactly 0 (a scenario without commands, nothing perturbed) and NaN: no
    log axis for them (before: "Data cannot be log-scaled because all values are <= 0")."""
    import pandas as pd

    from flightctl.campaigns.columns import DEFLECTION_METRICS, ERROR_METRICS
    from flightctl.plots.campaign import error_cdfs, save_figures

    n = 6
    df = pd.DataFrame(
        {
            "sample": np.repeat(np.arange(n // 2), 2),
            "controller": ["backstepping", "adaptive"] * (n // 2),
            "diverged": [False] * n,
            "alpha0_deg": np.linspace(-1, 1, n),
        }
    )
    for m in ERROR_METRICS:
        df[m] = 0.0
    for m in DEFLECTION_METRICS:
        df[m] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # before: "Data has no positive values ..." warnings
        paths = save_figures(df, tmp_path / "figures")
        cdf = error_cdfs(df)
    assert all(p.read_bytes()[:8] == PNG for p in paths)
    assert [ax.get_xscale() for ax in cdf.axes[:3]] == ["linear"] * 3
    assert "no finite values" in _texts(cdf)  # the deflection panels say why they are empty
