"""The README's 1,000-sample Table-1 campaign, end to end (slow: about 20 s on 2 cores)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_table1_campaign_adaptive_beats_backstepping(tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    res = subprocess.run(
        [sys.executable, "-m", "flightctl.cli", "campaign", "run",
         str(ROOT / "examples" / "campaign_table1.toml"), "--out", str(tmp_path / "c"),
         "--workers", "2", "--json"],
        capture_output=True, text=True, env=env, timeout=1200,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    text = json.dumps(summary)
    assert "backstepping" in text and "adaptive" in text
    import pandas as pd

    m = pd.read_parquet(tmp_path / "c" / "metrics.parquet")
    assert len(m) == 2000 and m.groupby("controller").size().tolist() == [1000, 1000]
    assert not m["diverged"].any(), m.loc[m["diverged"], "reason"].unique()
    med = m.groupby("controller")["max_abs_error_phi_deg"].median()
    # The paper's claim, over 1,000 random Table-1-sized errors instead of one.
    assert med["adaptive"] < 0.6 * med["backstepping"], med
    # Paired per sample: the adaptive law wins on the bank angle in the large majority.
    wide = m.pivot(index="sample", columns="controller", values="max_abs_error_phi_deg")
    assert (wide["adaptive"] < wide["backstepping"]).mean() > 0.9
