"""A league cell on NASA's DAVE-ML F-16 over the round Earth at a c.g. other than its nominal
(25 %): trimmed there on the round Earth, flown from that trim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightctl.league import plan as league_plan
from flightctl.league.spec import from_text
from flightctl.model.state import X
from flightctl.sim.closed_loop import Layout, measured_function

SPEC = """
[league]
name = "nesc"
samples = 1
seed = 1
chunk_runs = 1
controllers = ["backstepping"]
scenarios = ["paper"]
duration_s = 0.5

[plant]
plant = "nesc"

[conditions]
speed_fps = [565.0]
altitude_ft = [10000.0]
xcg = [0.25, 0.3]
"""


def test_a_round_plant_cell_trims_at_its_own_cg():
    spec = from_text(SPEC, "nesc.toml")
    lp = league_plan.prepare(spec)
    cells = {c.condition.xcg: c for c in lp.cells}
    assert all(c.ok for c in cells.values()), [c.reason for c in cells.values()]
    nominal, aft = cells[0.25].plan, cells[0.3].plan
    assert nominal.nominal_plant[-1] == 0.25 and aft.nominal_plant[-1] == 0.3
    s0, s1 = nominal.setups["backstepping"], aft.setups["backstepping"]
    assert s0.trim_raw is not None and s1.trim_raw is not None
    # an aft c.g. trims at another pitch attitude and elevator
    assert abs(math.degrees(s1.trim_state[X.THETA] - s0.trim_state[X.THETA])) > 1e-3
    assert abs(s1.trim_input[1] - s0.trim_input[1]) > 1e-4
    # and the run starts at that trim's raw state
    cfg = nominal.configs["backstepping"]
    lay = Layout.of(cfg)
    seen = np.asarray(measured_function(cfg)(s1.z0[lay.plant], s1.trim_input[0], [])).ravel()
    assert seen[: X.ALT] == pytest.approx(s1.trim_state[: X.ALT], abs=1e-9)
