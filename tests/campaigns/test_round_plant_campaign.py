"""A campaign on NASA's DAVE-ML F-16 over the round Earth (``[plant] plant = "nesc"``): the
samples disperse that plant's own mass properties and initial state, and the runs fly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flightctl.campaigns import plan, runner
from flightctl.campaigns.spec import from_text
from flightctl.model.nesc_f16 import mass_properties

pytest.importorskip("pyarrow")

SPEC = """\
[campaign]
name = "nesc"
runs = 3
seed = 3
controllers = ["backstepping"]
chunk_runs = 3

[scenario]
source = "paper"
duration_s = 1.5

[plant]
plant = "nesc"

[uncertainty]
mass_rel = { distribution = "uniform", low = -0.02, high = 0.02 }
xcg_shift_cbar = { distribution = "uniform", low = -0.01, high = 0.01 }
beta0_deg = { distribution = "normal", std = 1.0 }
"""


def test_a_campaign_flies_the_nesc_plant_and_disperses_its_own_nominal(tmp_path):
    import pandas as pd

    spec = from_text(SPEC, "nesc.toml")
    assert spec.plant == "nesc" and spec.to_dict()["plant"]["plant"] == "nesc"
    p = plan.prepare(spec)
    mp = mass_properties()
    assert p.nominal_plant[0] == mp["mass"] and p.nominal_plant[-1] == 0.25
    out = tmp_path / "camp"
    runner.run_campaign(spec, out, workers=1, figures=False)
    df = pd.read_parquet(Path(out) / "metrics.parquet")
    assert len(df) == 3 and not df["diverged"].any()
    # the truth's mass and c.g. are the DAVE-ML F-16's, dispersed
    assert np.all(np.abs(df["mass_slug"] / mp["mass"] - 1.0) <= 0.02 + 1e-12)
    assert np.all(np.abs(df["xcg"] - 0.25) <= 0.01 + 1e-12)


def test_a_campaign_refuses_the_nesc_autopilot():
    with pytest.raises(ValueError, match="campaign.controllers"):
        from_text(SPEC.replace('["backstepping"]', '["nesc-autopilot"]'), "bad.toml")


def test_a_campaign_refuses_other_aero_on_the_nesc_plant():
    with pytest.raises(ValueError, match="plant.aero must be left out"):
        from_text(SPEC.replace('plant = "nesc"', 'plant = "nesc"\naero = "tables"'), "bad.toml")
