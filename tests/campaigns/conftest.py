"""Shared small campaign specs for the campaign tests (short flights, few samples)."""

from __future__ import annotations

import pytest

SMALL_SPEC = """\
[campaign]
name = "small"
runs = 8
seed = 7
controllers = ["backstepping", "adaptive"]
chunk_runs = 3

[scenario]
source = "paper"
duration_s = 2.0

[plant]
aero = "morelli"

[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }
xcg_shift_cbar = { distribution = "uniform", low = -0.02, high = 0.02 }
alpha0_deg = { distribution = "normal", std = 0.5 }
p0_dps = { distribution = "normal", std = 2.0 }
elevator_loss_rel = { distribution = "uniform", low = 0.0, high = 0.3 }
phi_step_scale = { distribution = "uniform", low = 0.5, high = 1.2 }

[uncertainty.moment_factors]
distribution = "table1"
scale = 0.8
signs = "random"
magnitude = "uniform"
"""


@pytest.fixture
def small_text() -> str:
    return SMALL_SPEC


@pytest.fixture
def small_spec():
    from flightctl.campaigns.spec import from_text

    return from_text(SMALL_SPEC, "small.toml")
