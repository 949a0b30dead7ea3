"""A short Table-1 campaign for the tuning tests (3 s of the paper's manoeuvre, the bank step at
1 s included), its training samples, and the loop of a controller flying it."""

from __future__ import annotations

import pytest

SHORT_SPEC = """\
[campaign]
name = "table1-short"
runs = 4
seed = 2001
controllers = ["backstepping"]

[scenario]
source = "paper"
duration_s = 3.0

[plant]
aero = "morelli"

[uncertainty.moment_factors]
distribution = "table1"
scale = 1.0
signs = "random"
magnitude = "uniform"
"""

NO_UNCERTAINTY_SPEC = """\
[campaign]
name = "nominal"
runs = 4
seed = 1
controllers = ["backstepping"]

[scenario]
source = "paper"
duration_s = 3.0
"""


@pytest.fixture(scope="session")
def short_spec():
    from flightctl.campaigns.spec import from_text

    return from_text(SHORT_SPEC, "short.toml")


@pytest.fixture
def no_uncertainty_text() -> str:
    return NO_UNCERTAINTY_SPEC


@pytest.fixture
def spec_file(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text(SHORT_SPEC)
    return path
